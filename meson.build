project('mirage', ['c', 'cpp'],
  version: '0.1.0',
  license: 'MIT',
  meson_version: '>=1.0.0',
  default_options: ['c_std=c11', 'cpp_std=c++17', 'warning_level=3',
                    'buildtype=debugoptimized', 'b_ndebug=if-release'])

cc = meson.get_compiler('c')
cxx = meson.get_compiler('cpp')

add_project_arguments('-D_POSIX_C_SOURCE=200809L', '-D_DEFAULT_SOURCE',
                      '-DMIRAGE_SOURCE_DIR="' + meson.project_source_root() + '"',
                      language: ['c', 'cpp'])
add_project_arguments(cc.get_supported_arguments(
  '-Wshadow', '-Wstrict-prototypes', '-Wmissing-prototypes', '-Wno-unused-parameter',
  '-Wvla', '-Wpointer-arith', '-Wno-pedantic', '-fno-strict-aliasing'), language: 'c')
add_project_arguments(cxx.get_supported_arguments('-Wno-unused-parameter'), language: 'cpp')
if get_option('b_sanitize') != 'none'
  add_project_arguments('-DMIRAGE_SANITIZE=1', language: ['c', 'cpp'])
endif
if get_option('b_sanitize').contains('thread')
  add_project_arguments('-DMIRAGE_TSAN=1', language: ['c', 'cpp'])
endif
# The libFuzzer tree (meson_options.txt): coverage instrumentation for every
# library, so that the fuzzer sees the paths it takes in them; tests/fuzz adds
# libFuzzer itself (-fsanitize=fuzzer) to its targets.
if get_option('fuzz')
  if cc.get_id() != 'clang' or cxx.get_id() != 'clang'
    error('-Dfuzz=true needs clang: configure with CC=clang CXX=clang++')
  endif
  if not get_option('b_sanitize').contains('address')
    error('-Dfuzz=true needs -Db_sanitize=address,undefined -Db_lundef=false')
  endif
  add_project_arguments('-fsanitize=fuzzer-no-link', language: ['c', 'cpp'])
endif

# ---- dependencies (all Debian 12 packages) -------------------------------------
m_dep = cc.find_library('m')
thread_dep = dependency('threads')
dl_dep = cc.find_library('dl')
cglm_dep = dependency('cglm').partial_dependency(compile_args: true, includes: true)
cjson_dep = dependency('libcjson')
stb_dep = dependency('stb')
tobj_dep = dependency('tinyobjloader')
embree_dep = cc.find_library('embree3', has_headers: ['embree3/rtcore.h'])
vulkan_dep = dependency('vulkan', version: '>=1.3')
sdl2_dep = dependency('sdl2')
uv_dep = dependency('libuv')
sodium_dep = dependency('libsodium')
glslang = find_program('glslangValidator')

subdir('shaders')
subdir('engine')
subdir('net')
subdir('engine/app')
subdir('tools')
subdir('tests')
