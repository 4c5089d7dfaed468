/* gpu_swapchain: the window's images. Surface formats are sRGB so that the
 * lit output is encoded by the hardware, exactly as the offscreen path. */
#include <string.h>

#include "core.h"
#include "gpu.h"

static void destroy_views(gpu_device *dev, gpu_swapchain *sc)
{
    for (uint32_t i = 0; i < sc->image_count; i++) {
        if (sc->views[i]) vkDestroyImageView(dev->device, sc->views[i], NULL);
        if (sc->rendered[i]) vkDestroySemaphore(dev->device, sc->rendered[i], NULL);
        sc->views[i] = VK_NULL_HANDLE;
        sc->rendered[i] = VK_NULL_HANDLE;
    }
}

bool gpu_swapchain_extent(const VkSurfaceCapabilitiesKHR *caps, uint32_t width, uint32_t height, VkExtent2D *out)
{
    VkExtent2D ext = caps->currentExtent;
    if (ext.width == UINT32_MAX) { // the surface takes the swapchain's size
        ext.width = CORE_CLAMP(width, caps->minImageExtent.width, caps->maxImageExtent.width);
        ext.height = CORE_CLAMP(height, caps->minImageExtent.height, caps->maxImageExtent.height);
    }
    if (!width || !height || !ext.width || !ext.height) ext = (VkExtent2D){ 0, 0 };
    *out = ext;
    return ext.width != 0;
}

/* No swapchain: the window has no area. sc->swapchain stays null until a
 * build with an extent. */
static void drop(gpu_device *dev, gpu_swapchain *sc)
{
    destroy_views(dev, sc);
    if (sc->swapchain) vkDestroySwapchainKHR(dev->device, sc->swapchain, NULL);
    sc->swapchain = VK_NULL_HANDLE;
    sc->image_count = 0;
    sc->extent = (VkExtent2D){ 0, 0 };
}

static int build(gpu_device *dev, gpu_swapchain *sc, uint32_t width, uint32_t height)
{
    VkSurfaceCapabilitiesKHR caps;
    GPU_CHECK(vkGetPhysicalDeviceSurfaceCapabilitiesKHR(dev->physical, sc->surface, &caps));
    VkExtent2D ext;
    if (!gpu_swapchain_extent(&caps, width, height, &ext)) { // minimised, or asked for 0 x 0
        drop(dev, sc);
        return CORE_OK;
    }
    uint32_t nfmt = 0;
    vkGetPhysicalDeviceSurfaceFormatsKHR(dev->physical, sc->surface, &nfmt, NULL);
    VkSurfaceFormatKHR fmts[64];
    nfmt = CORE_MIN(nfmt, 64u);
    vkGetPhysicalDeviceSurfaceFormatsKHR(dev->physical, sc->surface, &nfmt, fmts);
    VkSurfaceFormatKHR chosen = nfmt ? fmts[0] : (VkSurfaceFormatKHR){ VK_FORMAT_B8G8R8A8_SRGB, 0 };
    for (uint32_t i = 0; i < nfmt; i++)
        if (fmts[i].format == VK_FORMAT_B8G8R8A8_SRGB || fmts[i].format == VK_FORMAT_R8G8B8A8_SRGB) {
            chosen = fmts[i];
            break;
        }
    uint32_t nmode = 0;
    vkGetPhysicalDeviceSurfacePresentModesKHR(dev->physical, sc->surface, &nmode, NULL);
    VkPresentModeKHR modes[16];
    nmode = CORE_MIN(nmode, 16u);
    vkGetPhysicalDeviceSurfacePresentModesKHR(dev->physical, sc->surface, &nmode, modes);
    VkPresentModeKHR mode = VK_PRESENT_MODE_FIFO_KHR;
    if (!sc->vsync)
        for (uint32_t i = 0; i < nmode; i++)
            if (modes[i] == VK_PRESENT_MODE_MAILBOX_KHR || modes[i] == VK_PRESENT_MODE_IMMEDIATE_KHR)
                mode = modes[i];
    uint32_t count = CORE_MAX(caps.minImageCount, 3u);
    if (caps.maxImageCount) count = CORE_MIN(count, caps.maxImageCount);
    count = CORE_MIN(count, 8u);
    VkSwapchainKHR old = sc->swapchain;
    GPU_CHECK(vkCreateSwapchainKHR(dev->device,
                                   &(VkSwapchainCreateInfoKHR){
                                       .sType = VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR,
                                       .surface = sc->surface,
                                       .minImageCount = count,
                                       .imageFormat = chosen.format,
                                       .imageColorSpace = chosen.colorSpace,
                                       .imageExtent = ext,
                                       .imageArrayLayers = 1,
                                       .imageUsage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT |
                                                     VK_IMAGE_USAGE_TRANSFER_SRC_BIT,
                                       .imageSharingMode = VK_SHARING_MODE_EXCLUSIVE,
                                       .preTransform = caps.currentTransform,
                                       .compositeAlpha = VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR,
                                       .presentMode = mode,
                                       .clipped = VK_TRUE,
                                       .oldSwapchain = old,
                                   },
                                   NULL, &sc->swapchain));
    if (old) vkDestroySwapchainKHR(dev->device, old, NULL);
    sc->format = chosen.format;
    sc->extent = ext;
    uint32_t n = 0;
    GPU_CHECK(vkGetSwapchainImagesKHR(dev->device, sc->swapchain, &n, NULL));
    n = CORE_MIN(n, 8u);
    GPU_CHECK(vkGetSwapchainImagesKHR(dev->device, sc->swapchain, &n, sc->images));
    sc->image_count = n;
    for (uint32_t i = 0; i < n; i++) {
        GPU_CHECK(vkCreateImageView(dev->device,
                                    &(VkImageViewCreateInfo){
                                        .sType = VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO,
                                        .image = sc->images[i],
                                        .viewType = VK_IMAGE_VIEW_TYPE_2D,
                                        .format = sc->format,
                                        .subresourceRange = { VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1 },
                                    },
                                    NULL, &sc->views[i]));
        GPU_CHECK(vkCreateSemaphore(dev->device,
                                    &(VkSemaphoreCreateInfo){ .sType = VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO },
                                    NULL, &sc->rendered[i]));
    }
    return CORE_OK;
}

int gpu_swapchain_create(gpu_device *dev, VkSurfaceKHR surface, uint32_t width, uint32_t height,
                         bool vsync, gpu_swapchain *out)
{
    memset(out, 0, sizeof *out);
    VkBool32 ok = VK_FALSE;
    vkGetPhysicalDeviceSurfaceSupportKHR(dev->physical, dev->queue_family, surface, &ok);
    if (!ok) {
        core_log(CORE_LOG_ERROR, "gpu", "%s cannot present to this window", dev->name);
        vkDestroySurfaceKHR(dev->instance, surface, NULL);
        return CORE_ENODEV;
    }
    out->surface = surface;
    out->vsync = vsync;
    return build(dev, out, width, height);
}

int gpu_swapchain_resize(gpu_device *dev, gpu_swapchain *sc, uint32_t width, uint32_t height)
{
    // Resize only, never in the steady loop (and counted). Without a
    // swapchain there is nothing in flight to wait for.
    if (sc->swapchain) gpu_device_wait_idle(dev);
    destroy_views(dev, sc);
    return build(dev, sc, width, height);
}

void gpu_swapchain_destroy(gpu_device *dev, gpu_swapchain *sc)
{
    if (!sc) return;
    destroy_views(dev, sc);
    if (sc->swapchain) vkDestroySwapchainKHR(dev->device, sc->swapchain, NULL);
    if (sc->surface) vkDestroySurfaceKHR(dev->instance, sc->surface, NULL);
    memset(sc, 0, sizeof *sc);
}
