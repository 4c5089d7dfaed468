# The cluster (DESIGN §5): the wire format and the client's bookkeeping
# (pure), the libuv connections, the engine's client and the worker daemon. uv.h and sodium.h
# only here.
net_proto_lib = static_library('mirage_net_proto', 'net_proto.c', 'net_sched.c', 'net_balance.c', dependencies: [vobj_dep, core_dep])
net_proto_dep = declare_dependency(link_with: net_proto_lib,
  include_directories: include_directories('.'), dependencies: [vobj_dep])
net_lib = static_library('mirage_net', 'net_auth.c', 'net_client.c', 'net_conn.c', 'net_kernel.c', 'net_pack.c',
  dependencies: [net_proto_dep, level_dep, sodium_dep, uv_dep, core_dep])
net_dep = declare_dependency(link_with: net_lib,
  include_directories: include_directories('.'), dependencies: [net_proto_dep, level_dep, sodium_dep, uv_dep])

mirage_worker_exe = executable('mirage-worker', 'worker/main.c', 'worker/wrk.c',
  dependencies: [net_dep, uv_dep, sodium_dep], install: true)
