shadow_lib = static_library('mirage_shadow', 'shd.c', dependencies: [ray_dep, core_dep])
shadow_dep = declare_dependency(link_with: shadow_lib,
  include_directories: include_directories('.'), dependencies: [ray_dep])
