gpu_lib = static_library('mirage_gpu', 'gpu_device.c', 'gpu_memory.c', 'gpu_frame.c',
  'gpu_swapchain.c', dependencies: [core_dep, vulkan_dep, dl_dep])
gpu_dep = declare_dependency(link_with: gpu_lib,
  include_directories: include_directories('.'), dependencies: [core_dep, vulkan_dep, dl_dep])
