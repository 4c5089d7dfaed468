core_lib = static_library('mirage_core', 'core.c', 'core_queue.c',
  dependencies: [m_dep, thread_dep, cglm_dep])
core_dep = declare_dependency(link_with: core_lib,
  include_directories: include_directories('.'),
  dependencies: [m_dep, thread_dep, cglm_dep])
# JSON files out (--stats, benchmarks): cJSON behind one writer.
core_json_lib = static_library('mirage_core_json', 'core_json.c', dependencies: [core_dep, cjson_dep])
core_json_dep = declare_dependency(link_with: core_json_lib,
  include_directories: include_directories('.'), dependencies: [core_dep, cjson_dep])
