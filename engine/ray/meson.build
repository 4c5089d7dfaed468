ray_lib = static_library('mirage_ray', 'ray.c', dependencies: [scene_dep, embree_dep])
ray_dep = declare_dependency(link_with: ray_lib,
  include_directories: include_directories('.'), dependencies: [scene_dep, embree_dep])
