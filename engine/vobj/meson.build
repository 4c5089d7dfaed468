vobj_lib = static_library('mirage_vobj', 'vob_trace.c', 'vob_assemble.c', 'vob_system.c',
  dependencies: [trace_dep, core_dep])
vobj_dep = declare_dependency(link_with: vobj_lib,
  include_directories: include_directories('.'), dependencies: [trace_dep])
