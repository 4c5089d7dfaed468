/* gpu: the Vulkan room. Device, memory, buffers and images, one-shot
 * submissions, swapchain, per-frame sync, deferred destruction.
 *
 * Only engine/gpu and engine/render include this header (it exposes Vk*
 * types); the rest of Mirage reaches the GPU through rdr.h. Vulkan 1.3 core:
 * dynamic rendering, synchronization2. Every Vk call that can fail goes
 * through GPU_CHECK (always on), except the results a call site expects
 * (SUBOPTIMAL, OUT_OF_DATE, TIMEOUT, NOT_READY), which it handles itself.
 *
 * Threads: everything here is for the render thread only, unless noted.
 */
#ifndef MIRAGE_GPU_H
#define MIRAGE_GPU_H

#include <stdbool.h>
#include <stdint.h>
#include <vulkan/vulkan.h>

#define GPU_FRAMES 2 /* frames in flight */

const char *gpu_result_name(VkResult r);
_Noreturn void gpu__check_fail(const char *file, int line, const char *call, VkResult r);
#define GPU_CHECK(call)                                                        \
    do {                                                                       \
        VkResult gpu_r_ = (call);                                              \
        if (gpu_r_ != VK_SUCCESS) gpu__check_fail(__FILE__, __LINE__, #call, gpu_r_); \
    } while (0)

typedef struct gpu_desc {
    bool validation;           /* enable VK_LAYER_KHRONOS_validation */
    bool require_validation;   /* fail device creation when the layer is missing */
    const char *const *instance_extensions; /* e.g. surface extensions from SDL */
    uint32_t instance_extension_count;
    bool want_swapchain;       /* enable VK_KHR_swapchain on the device */
} gpu_desc;

typedef struct gpu_device {
    VkInstance instance;
    VkDebugUtilsMessengerEXT messenger;
    VkPhysicalDevice physical;
    VkDevice device;
    VkQueue queue;
    uint32_t queue_family;
    VkCommandPool oneshot_pool;
    VkPhysicalDeviceProperties props;
    VkPhysicalDeviceMemoryProperties memprops;
    VkFormat depth_format;     /* D32_SFLOAT_S8_UINT or D24_UNORM_S8_UINT */
    bool validation;           /* the layer is loaded */
    bool has_swapchain;
    bool precise_occlusion;    /* occlusion queries count samples exactly */
    float max_anisotropy;      /* samplerAnisotropy enabled: its limit; 0 where the device has none */
    char name[256];
} gpu_device;

/* Creates instance, picks a device (discrete > integrated > virtual > CPU,
 * or MIRAGE_GPU=substring of the device name) with Vulkan 1.3, dynamic
 * rendering, synchronization2, depth clamp and clip distances. On failure
 * logs one actionable line and returns CORE_ENODEV (or CORE_EVULKAN). */
int gpu_device_create(const gpu_desc *desc, gpu_device **out);
void gpu_device_destroy(gpu_device *dev);

/* Validation messages of severity warning or error seen so far (any thread). */
uint32_t gpu_validation_count(void);

/* ---- memory ------------------------------------------------------------------ */
typedef struct gpu_buffer {
    VkBuffer buffer;
    VkDeviceMemory memory;
    VkDeviceSize size;
    void *mapped;              /* non-NULL when host visible (persistently mapped) */
} gpu_buffer;

typedef enum gpu_mem {
    GPU_MEM_DEVICE,            /* device local; filled with gpu_buffer_upload */
    GPU_MEM_HOST,              /* host visible + coherent, mapped */
    GPU_MEM_READBACK,          /* host visible, cached if possible, mapped */
} gpu_mem;

int gpu_buffer_create(gpu_device *dev, VkDeviceSize size, VkBufferUsageFlags usage, gpu_mem mem,
                      gpu_buffer *out);
void gpu_buffer_destroy(gpu_device *dev, gpu_buffer *b);
/* Fills a buffer at load time (maps it when host visible, else through a
 * staging buffer and a one-shot submit). Never in the frame loop. */
int gpu_buffer_upload(gpu_device *dev, gpu_buffer *b, const void *data, VkDeviceSize size);

typedef struct gpu_image {
    VkImage image;
    VkDeviceMemory memory;
    VkImageView view;          /* default view (format) */
    VkImageView view_alt;      /* second view (alt_format) when asked for */
    VkFormat format;
    uint32_t width, height, layers, levels;
} gpu_image;

typedef struct gpu_image_desc {
    uint32_t width, height, layers; /* layers 0 = 1 */
    uint32_t levels;                /* mip levels, 0 = 1 */
    VkFormat format;
    VkFormat alt_format;            /* 0 = none; else a mutable-format second view */
    VkImageUsageFlags usage;
    VkImageAspectFlags aspect;
    bool array_view;                /* view type 2D_ARRAY */
} gpu_image_desc;

int gpu_image_create(gpu_device *dev, const gpu_image_desc *desc, gpu_image *out);
void gpu_image_destroy(gpu_device *dev, gpu_image *img);
/* Uploads every layer and mip level of a colour image and leaves it in
 * SHADER_READ_ONLY_OPTIMAL. texels hold the levels one after the other
 * (level 0 of every layer, then level 1, ...), each tightly packed; size is
 * the whole, a multiple of the texel count. Load time only. */
int gpu_image_upload(gpu_device *dev, gpu_image *img, const void *texels, VkDeviceSize size);

/* ---- one-shot submissions (load time) ----------------------------------------- */
VkCommandBuffer gpu_oneshot_begin(gpu_device *dev);
int gpu_oneshot_end(gpu_device *dev, VkCommandBuffer cmd); /* submits and waits (gpu_fence_wait) */

/* ---- counted waits (core_waits) ---------------------------------------------------
 * Every wait on the GPU besides a frame slot's own (gpu_frames_begin) and the
 * swapchain's acquire and present goes through these, so that a frame that
 * makes one is counted on its thread (core_wait_note). */
/* Waits for fence: vkGetFenceStatus first; only when it has not signalled
 * yet does the wait count. */
void gpu_fence_wait(gpu_device *dev, VkFence fence);
/* vkDeviceWaitIdle, always counted (it drains every frame in flight). */
void gpu_device_wait_idle(gpu_device *dev);

/* ---- barriers (synchronization2) -------------------------------------------------- */
void gpu_image_barrier(VkCommandBuffer cmd, VkImage image, VkImageAspectFlags aspect,
                       VkImageLayout from, VkImageLayout to,
                       VkPipelineStageFlags2 src_stage, VkAccessFlags2 src_access,
                       VkPipelineStageFlags2 dst_stage, VkAccessFlags2 dst_access);

/* ---- shaders and pipelines ---------------------------------------------------------- */
VkShaderModule gpu_shader_create(gpu_device *dev, const uint32_t *code, size_t bytes);

/* ---- frames in flight --------------------------------------------------------------- */
typedef void (*gpu_destroy_fn)(gpu_device *dev, void *object);

typedef struct gpu_frame {
    VkCommandPool pool;
    VkCommandBuffer cmd;
    VkFence fence;
    VkSemaphore acquired;           /* swapchain use only: image acquired */
    uint64_t serial;                /* frame number last submitted on this slot */
    /* resources retired while this slot was recording; destroyed once its
     * fence has signalled again */
    struct { gpu_destroy_fn fn; void *object; } *retired;
    uint32_t retired_count, retired_cap;
} gpu_frame;

typedef struct gpu_frames {
    gpu_frame frame[GPU_FRAMES];
    uint32_t index;                 /* slot of the frame being recorded */
    uint64_t serial;
} gpu_frames;

int gpu_frames_init(gpu_device *dev, gpu_frames *f);
void gpu_frames_deinit(gpu_device *dev, gpu_frames *f);
/* Waits for the slot's previous use (its own fence only), destroys what was
 * retired on it, resets and begins its command buffer. */
gpu_frame *gpu_frames_begin(gpu_device *dev, gpu_frames *f);
/* Hands `object` to fn once the GPU can no longer be using it. */
void gpu_frames_retire(gpu_frames *f, gpu_destroy_fn fn, void *object);
/* Ends and submits the command buffer, signalling the frame's fence; waits
 * on `wait` (colour output stage) and signals `signal` when not null. */
int gpu_frames_submit(gpu_device *dev, gpu_frames *f, VkSemaphore wait, VkSemaphore signal);
void gpu_frames_advance(gpu_frames *f);

/* ---- swapchain -------------------------------------------------------------------------- */
typedef struct gpu_swapchain {
    VkSurfaceKHR surface;
    VkSwapchainKHR swapchain;
    VkFormat format;
    VkExtent2D extent;
    uint32_t image_count;
    VkImage images[8];
    VkImageView views[8];
    VkSemaphore rendered[8];      /* per image: safe to reuse once the image is acquired again */
    bool vsync;
} gpu_swapchain;

/* Takes ownership of surface. Prefers B8G8R8A8_SRGB/R8G8B8A8_SRGB, FIFO when vsync.
 * A window with no area makes no swapchain: asked for 0 in either dimension,
 * or given a 0 extent by the surface (a minimised window), create and resize
 * return CORE_OK with sc->swapchain null and sc->extent 0 x 0, and callers
 * skip their frames until a resize finds an extent. */
int gpu_swapchain_create(gpu_device *dev, VkSurfaceKHR surface, uint32_t width, uint32_t height,
                         bool vsync, gpu_swapchain *out);
/* Rebuilds for a new size (after waiting for the device when it had a
 * swapchain: resize only). */
int gpu_swapchain_resize(gpu_device *dev, gpu_swapchain *sc, uint32_t width, uint32_t height);
/* The extent a swapchain for a window of width x height takes: the surface's
 * current extent, or the size asked for clamped to the surface's limits where
 * the surface leaves it to the swapchain. False (and 0 x 0) when either is 0. */
bool gpu_swapchain_extent(const VkSurfaceCapabilitiesKHR *caps, uint32_t width, uint32_t height, VkExtent2D *out);
void gpu_swapchain_destroy(gpu_device *dev, gpu_swapchain *sc);

#endif
