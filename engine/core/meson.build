core_src = ['core.c', 'core_queue.c']
# ThreadSanitizer does not see glibc's C11 threads: in a -Db_sanitize=thread
# tree, thrd_create, mtx_lock and the rest over pthreads, which it does
# (core_tsan.c), in place of libc's in every program linking the core.
if get_option('b_sanitize').contains('thread')
  core_src += 'core_tsan.c'
endif
core_lib = static_library('mirage_core', core_src,
  dependencies: [m_dep, thread_dep, cglm_dep])
core_dep = declare_dependency(link_with: core_lib,
  include_directories: include_directories('.'),
  dependencies: [m_dep, thread_dep, cglm_dep])
# JSON files out (--stats, benchmarks): cJSON behind one writer.
core_json_lib = static_library('mirage_core_json', 'core_json.c', dependencies: [core_dep, cjson_dep])
core_json_dep = declare_dependency(link_with: core_json_lib,
  include_directories: include_directories('.'), dependencies: [core_dep, cjson_dep])
