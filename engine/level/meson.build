# obj_shim.cpp is the only C++ in Mirage: tinyobjloader behind a C API.
obj_shim_lib = static_library('mirage_obj_shim', 'obj_shim.cpp',
  dependencies: [tobj_dep])
level_lib = static_library('mirage_level', 'lvl.c', 'lvl_json.c', 'lvl_obj.c',
  link_with: obj_shim_lib,
  dependencies: [scene_dep, cjson_dep, stb_dep])
level_dep = declare_dependency(link_with: [level_lib, obj_shim_lib],
  include_directories: include_directories('.'),
  dependencies: [scene_dep, cjson_dep, stb_dep, tobj_dep])
