core_lib = static_library('mirage_core', 'core.c', 'core_queue.c',
  dependencies: [m_dep, thread_dep, cglm_dep])
core_dep = declare_dependency(link_with: core_lib,
  include_directories: include_directories('.'),
  dependencies: [m_dep, thread_dep, cglm_dep])
