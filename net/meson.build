# The cluster (DESIGN §5): the wire format (pure), and later the libuv
# connections, the engine's client and the worker daemon. uv.h and sodium.h
# only here.
net_proto_lib = static_library('mirage_net_proto', 'net_proto.c', dependencies: [vobj_dep, core_dep])
net_proto_dep = declare_dependency(link_with: net_proto_lib,
  include_directories: include_directories('.'), dependencies: [vobj_dep])
