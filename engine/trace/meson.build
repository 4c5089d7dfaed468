trace_lib = static_library('mirage_trace', 'trc.c', dependencies: [ray_dep, core_dep])
trace_dep = declare_dependency(link_with: trace_lib,
  include_directories: include_directories('.'), dependencies: [ray_dep])
