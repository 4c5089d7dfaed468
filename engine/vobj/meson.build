vobj_lib = static_library('mirage_vobj', 'vob_cell.c', 'vob_trace.c', 'vob_mesh.c', 'vob_assemble.c',
  'vob_blob.c', 'vob_shadow.c', 'vob_system.c',
  dependencies: [trace_dep, shadow_dep, core_dep])
vobj_dep = declare_dependency(link_with: vobj_lib,
  include_directories: include_directories('.'), dependencies: [trace_dep, shadow_dep])
