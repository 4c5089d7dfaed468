# GLSL -> SPIR-V at build time, embedded as uint32_t arrays (one header per
# shader, named after it: scene.vert -> scene_vert.h, const uint32_t scene_vert[]).
# Included headers are tracked through glslang's depfile.
shader_sources = ['scene.vert', 'scene.frag', 'depth_far.frag', 'vobj.vert', 'vobj.frag',
                  'overlay.vert', 'overlay.frag']
shader_headers = []
shader_spv = []
foreach s : shader_sources
  var = s.replace('.', '_')
  shader_headers += custom_target(var,
    input: s, output: var + '.h', depfile: var + '.d',
    command: [glslang, '--quiet', '--target-env', 'vulkan1.3', '-I' + meson.current_source_dir(),
              '--vn', var, '--depfile', '@DEPFILE@', '-o', '@OUTPUT@', '@INPUT@'])
  shader_spv += custom_target(var + '_spv',
    input: s, output: var + '.spv', depfile: var + '_spv.d',
    command: [glslang, '--quiet', '--target-env', 'vulkan1.3', '-I' + meson.current_source_dir(),
              '--depfile', '@DEPFILE@', '-o', '@OUTPUT@', '@INPUT@'])
endforeach
shaders_dep = declare_dependency(sources: shader_headers,
  include_directories: include_directories('.'))
