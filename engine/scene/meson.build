scene_lib = static_library('mirage_scene', 'scn.c', 'scn_finalize.c', 'scn_pose.c',
  dependencies: [core_dep, stb_dep])
scene_dep = declare_dependency(link_with: scene_lib,
  include_directories: include_directories('.'), dependencies: [core_dep])
