/* gpu_device: instance, validation messenger, device selection, queue. */
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#if MIRAGE_SANITIZE
#include <dlfcn.h>
#endif

#include "core.h"
#include "gpu.h"

static atomic_uint g_validation_count;

uint32_t gpu_validation_count(void) { return atomic_load(&g_validation_count); }

const char *gpu_result_name(VkResult r)
{
    switch (r) {
#define R(x) case x: return #x;
        R(VK_SUCCESS) R(VK_NOT_READY) R(VK_TIMEOUT) R(VK_EVENT_SET) R(VK_EVENT_RESET)
        R(VK_INCOMPLETE) R(VK_ERROR_OUT_OF_HOST_MEMORY) R(VK_ERROR_OUT_OF_DEVICE_MEMORY)
        R(VK_ERROR_INITIALIZATION_FAILED) R(VK_ERROR_DEVICE_LOST) R(VK_ERROR_MEMORY_MAP_FAILED)
        R(VK_ERROR_LAYER_NOT_PRESENT) R(VK_ERROR_EXTENSION_NOT_PRESENT)
        R(VK_ERROR_FEATURE_NOT_PRESENT) R(VK_ERROR_INCOMPATIBLE_DRIVER)
        R(VK_ERROR_TOO_MANY_OBJECTS) R(VK_ERROR_FORMAT_NOT_SUPPORTED) R(VK_ERROR_SURFACE_LOST_KHR)
        R(VK_ERROR_NATIVE_WINDOW_IN_USE_KHR) R(VK_SUBOPTIMAL_KHR) R(VK_ERROR_OUT_OF_DATE_KHR)
#undef R
    default: return "VK_ERROR_(unknown)";
    }
}

void gpu__check_fail(const char *file, int line, const char *call, VkResult r)
{
    core_panic("%s:%d: %s -> %s", file, line, call, gpu_result_name(r));
}

/* ---- test only: planted leaks ---------------------------------------------------------
 * MIRAGE_TEST_PLANT_LEAK is for tests/test_lsan.py, never for users, and
 * exists only in sanitizer builds. It plants a leak of Mirage's own on a
 * path through the validation layer, to show that LeakSanitizer, with
 * tests/lsan.supp, reports it:
 *   callback  the messenger also takes INFO messages, and debug_cb copies
 *             the first message of the layer's own (its INFO status message
 *             in vkCreateInstance; the layer is debug_cb's caller) to the
 *             heap and drops the copy;
 *   buffer    gpu_device_create makes a VkBuffer that is never destroyed
 *             (the layer reports it at vkDestroyDevice, too). */
enum { PLANT_NONE, PLANT_CALLBACK, PLANT_BUFFER };

static int plant_leak(void)
{
#if MIRAGE_SANITIZE
    const char *e = getenv("MIRAGE_TEST_PLANT_LEAK");
    if (e && !strcmp(e, "callback")) return PLANT_CALLBACK;
    if (e && !strcmp(e, "buffer")) return PLANT_BUFFER;
#endif
    return PLANT_NONE;
}

static atomic_int g_plant;
static void *volatile g_planted; // the one pointer to the planted block, cleared at once

static VKAPI_ATTR VkBool32 VKAPI_CALL debug_cb(VkDebugUtilsMessageSeverityFlagBitsEXT sev,
                                               VkDebugUtilsMessageTypeFlagsEXT type,
                                               const VkDebugUtilsMessengerCallbackDataEXT *data,
                                               void *user)
{
    (void)user;
    if (atomic_load(&g_plant) == PLANT_CALLBACK && (type & VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT)) {
        atomic_store(&g_plant, PLANT_NONE);
        g_planted = core_strdup(data->pMessage ? data->pMessage : "");
        g_planted = NULL;
    }
    if (sev & (VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT |
               VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT)) {
        atomic_fetch_add(&g_validation_count, 1);
        core_log(CORE_LOG_ERROR, "gpu", "validation: %s",
                 data->pMessage ? data->pMessage : "(no message)");
    }
    return VK_FALSE;
}

static bool has_layer(const char *name)
{
    uint32_t n = 0;
    vkEnumerateInstanceLayerProperties(&n, NULL);
    VkLayerProperties *props = core_calloc(n ? n : 1, sizeof *props);
    vkEnumerateInstanceLayerProperties(&n, props);
    bool found = false;
    for (uint32_t i = 0; i < n; i++)
        if (strcmp(props[i].layerName, name) == 0) found = true;
    core_free(props);
    return found;
}

static int device_score(VkPhysicalDevice pd, const char *want)
{
    VkPhysicalDeviceProperties p;
    vkGetPhysicalDeviceProperties(pd, &p);
    if (p.apiVersion < VK_API_VERSION_1_3) return -1;
    VkPhysicalDeviceVulkan13Features f13 = { .sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES };
    VkPhysicalDeviceFeatures2 f2 = { .sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2, .pNext = &f13 };
    vkGetPhysicalDeviceFeatures2(pd, &f2);
    if (!f13.dynamicRendering || !f13.synchronization2 || !f2.features.depthClamp ||
        !f2.features.shaderClipDistance)
        return -1;
    if (want && *want) return strstr(p.deviceName, want) ? 100 : -1;
    switch (p.deviceType) {
    case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 4;
    case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 3;
    case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
    case VK_PHYSICAL_DEVICE_TYPE_CPU: return 1;
    default: return 0;
    }
}

static void pin_library(const char *name)
{
#if MIRAGE_SANITIZE
    // The loader dlcloses drivers and layers at vkDestroyInstance, after which
    // LeakSanitizer cannot attribute their allocations. Keep them mapped.
    dlopen(name, RTLD_LAZY | RTLD_NOLOAD | RTLD_NODELETE);
#else
    (void)name;
#endif
}

int gpu_device_create(const gpu_desc *desc, gpu_device **out)
{
    *out = NULL;
    gpu_device *dev = core_calloc(1, sizeof *dev);
    const char *layers[1];
    uint32_t layer_count = 0;
    if (desc->validation) {
        if (has_layer("VK_LAYER_KHRONOS_validation")) {
            layers[layer_count++] = "VK_LAYER_KHRONOS_validation";
        } else if (desc->require_validation) {
            core_log(CORE_LOG_ERROR, "gpu",
                     "validation was asked for but VK_LAYER_KHRONOS_validation is not installed "
                     "(apt-get install vulkan-validationlayers)");
            core_free(dev);
            return CORE_ENODEV;
        } else {
            core_log(CORE_LOG_WARN, "gpu", "VK_LAYER_KHRONOS_validation not found; running without");
        }
    }
    const char *exts[16];
    uint32_t ext_count = 0;
    for (uint32_t i = 0; i < desc->instance_extension_count && ext_count < 15; i++)
        exts[ext_count++] = desc->instance_extensions[i];
    if (layer_count) exts[ext_count++] = VK_EXT_DEBUG_UTILS_EXTENSION_NAME;

    int plant = plant_leak();
    if (plant != PLANT_NONE)
        core_log(CORE_LOG_WARN, "gpu", "MIRAGE_TEST_PLANT_LEAK=%s: a leak is planted on purpose",
                 plant == PLANT_CALLBACK ? "callback" : "buffer");
    atomic_store(&g_plant, plant);
    VkDebugUtilsMessengerCreateInfoEXT dbg = {
        .sType = VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT,
        .messageSeverity = VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT |
                           VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT |
                           (plant == PLANT_CALLBACK ? VK_DEBUG_UTILS_MESSAGE_SEVERITY_INFO_BIT_EXT : 0),
        .messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT |
                       VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                       VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT,
        .pfnUserCallback = debug_cb,
    };
    VkInstanceCreateInfo ici = {
        .sType = VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO,
        .pNext = layer_count ? &dbg : NULL,
        .pApplicationInfo = &(VkApplicationInfo){
            .sType = VK_STRUCTURE_TYPE_APPLICATION_INFO,
            .pApplicationName = "Mirage",
            .applicationVersion = VK_MAKE_API_VERSION(0, 0, 1, 0),
            .pEngineName = "Mirage",
            .apiVersion = VK_API_VERSION_1_3,
        },
        .enabledLayerCount = layer_count,
        .ppEnabledLayerNames = layers,
        .enabledExtensionCount = ext_count,
        .ppEnabledExtensionNames = exts,
    };
    VkResult r = vkCreateInstance(&ici, NULL, &dev->instance);
    if (r != VK_SUCCESS) {
        core_log(CORE_LOG_ERROR, "gpu",
                 "cannot create a Vulkan 1.3 instance (%s): install a Vulkan driver, e.g. "
                 "apt-get install mesa-vulkan-drivers",
                 gpu_result_name(r));
        core_free(dev);
        return CORE_ENODEV;
    }
    pin_library("libvulkan_lvp.so");
    if (layer_count) {
        pin_library("libVkLayer_khronos_validation.so");
        PFN_vkCreateDebugUtilsMessengerEXT create =
            (PFN_vkCreateDebugUtilsMessengerEXT)vkGetInstanceProcAddr(dev->instance,
                                                                      "vkCreateDebugUtilsMessengerEXT");
        if (create) GPU_CHECK(create(dev->instance, &dbg, NULL, &dev->messenger));
        dev->validation = true;
    }

    uint32_t n = 0;
    vkEnumeratePhysicalDevices(dev->instance, &n, NULL);
    VkPhysicalDevice *pds = core_calloc(n ? n : 1, sizeof *pds);
    vkEnumeratePhysicalDevices(dev->instance, &n, pds);
    const char *want = getenv("MIRAGE_GPU");
    int best = -1;
    for (uint32_t i = 0; i < n; i++) {
        int s = device_score(pds[i], want);
        if (s > best) {
            best = s;
            dev->physical = pds[i];
        }
    }
    core_free(pds);
    if (best < 0) {
        core_log(CORE_LOG_ERROR, "gpu",
                 "no Vulkan 1.3 device with dynamic rendering, synchronization2, depth clamp and "
                 "clip distances%s%s (for software rendering: apt-get install mesa-vulkan-drivers)",
                 want ? " matching MIRAGE_GPU=" : "", want ? want : "");
        gpu_device_destroy(dev);
        return CORE_ENODEV;
    }
    vkGetPhysicalDeviceProperties(dev->physical, &dev->props);
    vkGetPhysicalDeviceMemoryProperties(dev->physical, &dev->memprops);
    snprintf(dev->name, sizeof dev->name, "%s", dev->props.deviceName);

    uint32_t qn = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(dev->physical, &qn, NULL);
    VkQueueFamilyProperties *qf = core_calloc(qn ? qn : 1, sizeof *qf);
    vkGetPhysicalDeviceQueueFamilyProperties(dev->physical, &qn, qf);
    dev->queue_family = UINT32_MAX;
    for (uint32_t i = 0; i < qn; i++)
        if ((qf[i].queueFlags & VK_QUEUE_GRAPHICS_BIT) && dev->queue_family == UINT32_MAX)
            dev->queue_family = i;
    core_free(qf);
    if (dev->queue_family == UINT32_MAX) {
        core_log(CORE_LOG_ERROR, "gpu", "%s has no graphics queue", dev->name);
        gpu_device_destroy(dev);
        return CORE_ENODEV;
    }

    dev->depth_format = VK_FORMAT_UNDEFINED;
    VkFormat cands[] = { VK_FORMAT_D32_SFLOAT_S8_UINT, VK_FORMAT_D24_UNORM_S8_UINT };
    for (size_t i = 0; i < CORE_COUNTOF(cands) && !dev->depth_format; i++) {
        VkFormatProperties fp;
        vkGetPhysicalDeviceFormatProperties(dev->physical, cands[i], &fp);
        if (fp.optimalTilingFeatures & VK_FORMAT_FEATURE_DEPTH_STENCIL_ATTACHMENT_BIT)
            dev->depth_format = cands[i];
    }
    if (!dev->depth_format) {
        core_log(CORE_LOG_ERROR, "gpu", "%s offers no depth-stencil format", dev->name);
        gpu_device_destroy(dev);
        return CORE_ENODEV;
    }

    const char *dev_exts[1];
    uint32_t dev_ext_count = 0;
    if (desc->want_swapchain) {
        dev_exts[dev_ext_count++] = VK_KHR_SWAPCHAIN_EXTENSION_NAME;
        dev->has_swapchain = true;
    }
    VkPhysicalDeviceFeatures have;
    vkGetPhysicalDeviceFeatures(dev->physical, &have);
    dev->precise_occlusion = have.occlusionQueryPrecise;
    dev->max_anisotropy = have.samplerAnisotropy ? dev->props.limits.maxSamplerAnisotropy : 0.0f;
    VkPhysicalDeviceVulkan13Features f13 = {
        .sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_VULKAN_1_3_FEATURES,
        .dynamicRendering = VK_TRUE,
        .synchronization2 = VK_TRUE,
    };
    VkPhysicalDeviceFeatures2 f2 = {
        .sType = VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_FEATURES_2,
        .pNext = &f13,
        .features = { .depthClamp = VK_TRUE, .shaderClipDistance = VK_TRUE,
                      .occlusionQueryPrecise = have.occlusionQueryPrecise,
                      .samplerAnisotropy = have.samplerAnisotropy },
    };
    float prio = 1.0f;
    VkDeviceCreateInfo dci = {
        .sType = VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO,
        .pNext = &f2,
        .queueCreateInfoCount = 1,
        .pQueueCreateInfos = &(VkDeviceQueueCreateInfo){
            .sType = VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO,
            .queueFamilyIndex = dev->queue_family,
            .queueCount = 1,
            .pQueuePriorities = &prio,
        },
        .enabledExtensionCount = dev_ext_count,
        .ppEnabledExtensionNames = dev_exts,
    };
    r = vkCreateDevice(dev->physical, &dci, NULL, &dev->device);
    if (r != VK_SUCCESS) {
        core_log(CORE_LOG_ERROR, "gpu", "cannot create a device on %s (%s)", dev->name,
                 gpu_result_name(r));
        gpu_device_destroy(dev);
        return CORE_ENODEV;
    }
    vkGetDeviceQueue(dev->device, dev->queue_family, 0, &dev->queue);
    GPU_CHECK(vkCreateCommandPool(dev->device,
                                  &(VkCommandPoolCreateInfo){
                                      .sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO,
                                      .flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT,
                                      .queueFamilyIndex = dev->queue_family,
                                  },
                                  NULL, &dev->oneshot_pool));
    if (plant == PLANT_BUFFER) {
        VkBuffer lost;
        GPU_CHECK(vkCreateBuffer(dev->device,
                                 &(VkBufferCreateInfo){ .sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO,
                                                        .size = 256,
                                                        .usage = VK_BUFFER_USAGE_TRANSFER_DST_BIT },
                                 NULL, &lost));
    }
    core_log(CORE_LOG_DEBUG, "gpu", "device %s%s", dev->name,
             dev->validation ? ", validation on" : "");
    *out = dev;
    return CORE_OK;
}

void gpu_device_destroy(gpu_device *dev)
{
    if (!dev) return;
    if (dev->device) {
        vkDeviceWaitIdle(dev->device);
        if (dev->oneshot_pool) vkDestroyCommandPool(dev->device, dev->oneshot_pool, NULL);
        vkDestroyDevice(dev->device, NULL);
    }
    if (dev->messenger) {
        PFN_vkDestroyDebugUtilsMessengerEXT destroy =
            (PFN_vkDestroyDebugUtilsMessengerEXT)vkGetInstanceProcAddr(dev->instance,
                                                                       "vkDestroyDebugUtilsMessengerEXT");
        if (destroy) destroy(dev->instance, dev->messenger, NULL);
    }
    if (dev->instance) vkDestroyInstance(dev->instance, NULL);
    core_free(dev);
}

/* ---- one-shot submissions --------------------------------------------------------- */
VkCommandBuffer gpu_oneshot_begin(gpu_device *dev)
{
    VkCommandBuffer cmd;
    GPU_CHECK(vkAllocateCommandBuffers(dev->device,
                                       &(VkCommandBufferAllocateInfo){
                                           .sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO,
                                           .commandPool = dev->oneshot_pool,
                                           .level = VK_COMMAND_BUFFER_LEVEL_PRIMARY,
                                           .commandBufferCount = 1,
                                       },
                                       &cmd));
    GPU_CHECK(vkBeginCommandBuffer(cmd, &(VkCommandBufferBeginInfo){
                                            .sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO,
                                            .flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT,
                                        }));
    return cmd;
}

int gpu_oneshot_end(gpu_device *dev, VkCommandBuffer cmd)
{
    GPU_CHECK(vkEndCommandBuffer(cmd));
    VkFence fence;
    GPU_CHECK(vkCreateFence(dev->device, &(VkFenceCreateInfo){ .sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO },
                            NULL, &fence));
    GPU_CHECK(vkQueueSubmit2(dev->queue, 1,
                             &(VkSubmitInfo2){
                                 .sType = VK_STRUCTURE_TYPE_SUBMIT_INFO_2,
                                 .commandBufferInfoCount = 1,
                                 .pCommandBufferInfos = &(VkCommandBufferSubmitInfo){
                                     .sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_SUBMIT_INFO,
                                     .commandBuffer = cmd,
                                 },
                             },
                             fence));
    gpu_fence_wait(dev, fence);
    vkDestroyFence(dev->device, fence, NULL);
    vkFreeCommandBuffers(dev->device, dev->oneshot_pool, 1, &cmd);
    return CORE_OK;
}

void gpu_fence_wait(gpu_device *dev, VkFence fence)
{
    VkResult r = vkGetFenceStatus(dev->device, fence);
    if (r == VK_SUCCESS) return;
    if (r != VK_NOT_READY) gpu__check_fail(__FILE__, __LINE__, "vkGetFenceStatus", r);
    uint64_t t0 = core_time_ns();
    GPU_CHECK(vkWaitForFences(dev->device, 1, &fence, VK_TRUE, UINT64_MAX));
    core_wait_note(core_time_ns() - t0);
}

void gpu_device_wait_idle(gpu_device *dev)
{
    uint64_t t0 = core_time_ns();
    GPU_CHECK(vkDeviceWaitIdle(dev->device));
    core_wait_note(core_time_ns() - t0);
}

void gpu_image_barrier(VkCommandBuffer cmd, VkImage image, VkImageAspectFlags aspect,
                       VkImageLayout from, VkImageLayout to,
                       VkPipelineStageFlags2 src_stage, VkAccessFlags2 src_access,
                       VkPipelineStageFlags2 dst_stage, VkAccessFlags2 dst_access)
{
    vkCmdPipelineBarrier2(cmd, &(VkDependencyInfo){
                                   .sType = VK_STRUCTURE_TYPE_DEPENDENCY_INFO,
                                   .imageMemoryBarrierCount = 1,
                                   .pImageMemoryBarriers = &(VkImageMemoryBarrier2){
                                       .sType = VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER_2,
                                       .srcStageMask = src_stage,
                                       .srcAccessMask = src_access,
                                       .dstStageMask = dst_stage,
                                       .dstAccessMask = dst_access,
                                       .oldLayout = from,
                                       .newLayout = to,
                                       .srcQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED,
                                       .dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED,
                                       .image = image,
                                       .subresourceRange = { aspect, 0, VK_REMAINING_MIP_LEVELS, 0,
                                                             VK_REMAINING_ARRAY_LAYERS },
                                   },
                               });
}

VkShaderModule gpu_shader_create(gpu_device *dev, const uint32_t *code, size_t bytes)
{
    VkShaderModule m;
    GPU_CHECK(vkCreateShaderModule(dev->device,
                                   &(VkShaderModuleCreateInfo){
                                       .sType = VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO,
                                       .codeSize = bytes,
                                       .pCode = code,
                                   },
                                   NULL, &m));
    return m;
}
