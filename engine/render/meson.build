render_lib = static_library('mirage_render', 'rdr_world.c', 'rdr_draw.c', 'rdr_target.c',
  'rdr_portal.c', 'rdr_vobj.c', dependencies: [gpu_dep, scene_dep, vobj_dep, shaders_dep, stb_dep,
    shadow_dep.partial_dependency(includes: true, compile_args: true)])
render_dep = declare_dependency(link_with: render_lib,
  include_directories: include_directories('.'), dependencies: [scene_dep, vobj_dep])
# The portal tree alone (no Vulkan), for unit tests.
portal_lib = static_library('mirage_portal', 'rdr_portal.c', dependencies: [core_dep])
portal_dep = declare_dependency(link_with: portal_lib,
  include_directories: include_directories('.'), dependencies: [core_dep])
