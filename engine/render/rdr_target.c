/* rdr_target: the two places a frame goes, an offscreen image (read back for
 * PNGs, tests and benchmarks) and a window's swapchain. Both record through
 * rdr__record. */
#include <math.h>
#include <string.h>

#include "core.h"
#include "rdr_local.h"

/* ---- shared ---------------------------------------------------------------------- */
static int depth_image(gpu_device *dev, uint32_t w, uint32_t h, gpu_image *out)
{
    return gpu_image_create(dev,
                            &(gpu_image_desc){
                                .width = w,
                                .height = h,
                                .format = dev->depth_format,
                                .usage = VK_IMAGE_USAGE_DEPTH_STENCIL_ATTACHMENT_BIT,
                                .aspect = VK_IMAGE_ASPECT_DEPTH_BIT | VK_IMAGE_ASPECT_STENCIL_BIT,
                            },
                            out);
}

/* (Re)binds a slot to the world it is about to draw. Only after its fence. */
static int slot_for(rdr_world *w, rdr_slot *slot, bool exact_textures)
{
    if (slot->world == w && slot->exact_textures == exact_textures) return CORE_OK;
    if (slot->world) rdr__slot_deinit((rdr_world *)slot->world, slot);
    return rdr__slot_init(w, slot, exact_textures);
}

static void begin_attachments(VkCommandBuffer cmd, VkImage color, VkImage depth)
{
    gpu_image_barrier(cmd, color, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_UNDEFINED,
                      VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                      0, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                      VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT | VK_ACCESS_2_COLOR_ATTACHMENT_READ_BIT);
    gpu_image_barrier(cmd, depth, VK_IMAGE_ASPECT_DEPTH_BIT | VK_IMAGE_ASPECT_STENCIL_BIT,
                      VK_IMAGE_LAYOUT_UNDEFINED, VK_IMAGE_LAYOUT_DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
                      VK_PIPELINE_STAGE_2_EARLY_FRAGMENT_TESTS_BIT | VK_PIPELINE_STAGE_2_LATE_FRAGMENT_TESTS_BIT,
                      VK_ACCESS_2_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT,
                      VK_PIPELINE_STAGE_2_EARLY_FRAGMENT_TESTS_BIT | VK_PIPELINE_STAGE_2_LATE_FRAGMENT_TESTS_BIT,
                      VK_ACCESS_2_DEPTH_STENCIL_ATTACHMENT_WRITE_BIT | VK_ACCESS_2_DEPTH_STENCIL_ATTACHMENT_READ_BIT);
}

static void copy_to_buffer(VkCommandBuffer cmd, VkImage image, VkImageLayout after, uint32_t w, uint32_t h,
                           VkBuffer buf)
{
    gpu_image_barrier(cmd, image, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                      VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                      VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_COPY_BIT,
                      VK_ACCESS_2_TRANSFER_READ_BIT);
    vkCmdCopyImageToBuffer(cmd, image, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, buf, 1,
                           &(VkBufferImageCopy){
                               .imageSubresource = { VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1 },
                               .imageExtent = { w, h, 1 },
                           });
    vkCmdPipelineBarrier2(cmd, &(VkDependencyInfo){
                                   .sType = VK_STRUCTURE_TYPE_DEPENDENCY_INFO,
                                   .memoryBarrierCount = 1,
                                   .pMemoryBarriers = &(VkMemoryBarrier2){
                                       .sType = VK_STRUCTURE_TYPE_MEMORY_BARRIER_2,
                                       .srcStageMask = VK_PIPELINE_STAGE_2_COPY_BIT,
                                       .srcAccessMask = VK_ACCESS_2_TRANSFER_WRITE_BIT,
                                       .dstStageMask = VK_PIPELINE_STAGE_2_HOST_BIT,
                                       .dstAccessMask = VK_ACCESS_2_HOST_READ_BIT,
                                   },
                               });
    if (after != VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL)
        gpu_image_barrier(cmd, image, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, after,
                          VK_PIPELINE_STAGE_2_COPY_BIT, 0, VK_PIPELINE_STAGE_2_ALL_COMMANDS_BIT, 0);
}

/* ---- offscreen --------------------------------------------------------------------- */
struct rdr_offscreen {
    rdr_system *sys;
    uint32_t width, height, aa;
    gpu_image color;      /* R16G16B16A16_SFLOAT: linear, unclamped */
    gpu_image depth;
    gpu_buffer readback;
    gpu_frames frames;
    rdr_slot slots[GPU_FRAMES];
};

int rdr_offscreen_create(rdr_system *sys, uint32_t width, uint32_t height, uint32_t aa,
                         rdr_offscreen **out)
{
    *out = NULL;
    gpu_device *dev = sys->dev;
    if (aa < 1) aa = 1;
    uint32_t W = width * aa, H = height * aa;
    if (W > dev->props.limits.maxImageDimension2D || H > dev->props.limits.maxImageDimension2D) {
        core_log(CORE_LOG_ERROR, "render", "%ux%u x%u supersampling exceeds the device's %u pixels",
                 width, height, aa, dev->props.limits.maxImageDimension2D);
        return CORE_ERANGE;
    }
    rdr_offscreen *o = core_calloc(1, sizeof *o);
    o->sys = sys;
    o->width = width;
    o->height = height;
    o->aa = aa;
    int err = gpu_image_create(dev,
                               &(gpu_image_desc){
                                   .width = W,
                                   .height = H,
                                   // Half floats: what a mirror shows is stored unclamped and
                                   // unrounded, so blending it is not a second rounding.
                                   .format = RDR_HDR_FORMAT,
                                   .usage = VK_IMAGE_USAGE_COLOR_ATTACHMENT_BIT | VK_IMAGE_USAGE_TRANSFER_SRC_BIT,
                                   .aspect = VK_IMAGE_ASPECT_COLOR_BIT,
                               },
                               &o->color);
    if (!err) err = depth_image(dev, W, H, &o->depth);
    if (!err)
        err = gpu_buffer_create(dev, (VkDeviceSize)W * H * 8, VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                                GPU_MEM_READBACK, &o->readback);
    if (!err) err = gpu_frames_init(dev, &o->frames);
    if (err) {
        rdr_offscreen_destroy(o);
        return err;
    }
    *out = o;
    return CORE_OK;
}

void rdr_offscreen_destroy(rdr_offscreen *o)
{
    if (!o) return;
    gpu_device *dev = o->sys->dev;
    gpu_frames_deinit(dev, &o->frames);
    for (int i = 0; i < GPU_FRAMES; i++)
        if (o->slots[i].world) rdr__slot_deinit((rdr_world *)o->slots[i].world, &o->slots[i]);
    gpu_buffer_destroy(dev, &o->readback);
    gpu_image_destroy(dev, &o->depth);
    gpu_image_destroy(dev, &o->color);
    core_free(o);
}

static float half_to_float(uint16_t h)
{
    uint32_t sign = (uint32_t)(h >> 15) << 31, exp = (h >> 10) & 0x1f, man = h & 0x3ff, bits;
    if (exp == 0) {
        if (man == 0) {
            bits = sign;
        } else { // subnormal: normalise
            int e = -1;
            do {
                e++;
                man <<= 1;
            } while (!(man & 0x400));
            bits = sign | (uint32_t)(127 - 15 - e) << 23 | (man & 0x3ff) << 13;
        }
    } else if (exp == 31) {
        bits = sign | 0x7f800000u | man << 13;
    } else {
        bits = sign | (exp + 127 - 15) << 23 | man << 13;
    }
    float f;
    memcpy(&f, &bits, sizeof f);
    return f;
}

static float encode_float(float linear, bool srgb)
{
    float v = isfinite(linear) ? CORE_CLAMP(linear, 0.0f, 1.0f) : 0.0f;
    if (srgb) v = v <= 0.0031308f ? v * 12.92f : 1.055f * powf(v, 1.0f / 2.4f) - 0.055f;
    return v;
}

static uint8_t encode(float linear, bool srgb) { return (uint8_t)lrintf(encode_float(linear, srgb) * 255.0f); }

/* The box filter of aa x aa linear samples of channel c at pixel (x, y). */
static float box(const uint16_t *src, uint32_t w, uint32_t aa, uint32_t x, uint32_t y, int c)
{
    uint32_t W = w * aa;
    float sum = 0;
    for (uint32_t j = 0; j < aa; j++)
        for (uint32_t i = 0; i < aa; i++) sum += half_to_float(src[((size_t)(y * aa + j) * W + x * aa + i) * 4 + c]);
    return sum / (float)(aa * aa);
}

/* Linear half floats to 8 bits per channel, box-filtering aa x aa samples in
 * linear light: sRGB-encoded when lit, round(255 c) when unlit. */
static void resolve(const uint16_t *src, uint32_t w, uint32_t h, uint32_t aa, bool srgb, uint8_t *dst)
{
    for (uint32_t y = 0; y < h; y++)
        for (uint32_t x = 0; x < w; x++) {
            for (int c = 0; c < 3; c++) dst[((size_t)y * w + x) * 4 + c] = encode(box(src, w, aa, x, y, c), srgb);
            dst[((size_t)y * w + x) * 4 + 3] = 255;
        }
}

void rdr_offscreen_float(const rdr_offscreen *o, bool lit, float *rgb)
{
    for (uint32_t y = 0; y < o->height; y++)
        for (uint32_t x = 0; x < o->width; x++)
            for (int c = 0; c < 3; c++)
                rgb[((size_t)y * o->width + x) * 3 + c] =
                    encode_float(box(o->readback.mapped, o->width, o->aa, x, y, c), lit);
}

int rdr_offscreen_render(rdr_offscreen *o, rdr_world *w, const scn_view *view,
                         const scn_pose *pose, const rdr_settings *settings, uint8_t *rgba,
                         rdr_stats *stats)
{
    gpu_device *dev = o->sys->dev;
    gpu_frame *fr = gpu_frames_begin(dev, &o->frames);
    rdr_slot *slot = &o->slots[o->frames.index];
    // Supersampled frames integrate textures with their samples (see rdr_world.c).
    int err = slot_for(w, slot, o->aa > 1);
    if (err) return err;
    bool unlit = settings->shading == RDR_SHADING_UNLIT;
    uint32_t W = o->width * o->aa, H = o->height * o->aa;
    rdr_target t = {
        .color = o->color.image,
        .color_view = o->color.view,
        .color_format = RDR_HDR_FORMAT,
        .depth = o->depth.image,
        .depth_view = o->depth.view,
        .width = W,
        .height = H,
    };
    begin_attachments(fr->cmd, t.color, t.depth);
    rdr__record(w, slot, &o->frames, fr->cmd, &t, view, pose, settings, NULL, stats);
    slot->aa2 = o->aa * o->aa;
    if (rgba) copy_to_buffer(fr->cmd, t.color, VK_IMAGE_LAYOUT_TRANSFER_SRC_OPTIMAL, W, H, o->readback.buffer);
    uint64_t t0 = core_time_ns();
    gpu_frames_submit(dev, &o->frames, VK_NULL_HANDLE, VK_NULL_HANDLE);
    GPU_CHECK(vkWaitForFences(dev->device, 1, &fr->fence, VK_TRUE, UINT64_MAX));
    stats->gpu_ms = (double)(core_time_ns() - t0) * 1e-6;
    rdr__slot_collect(w, slot, stats);
    if (rgba) resolve(o->readback.mapped, o->width, o->height, o->aa, !unlit, rgba);
    gpu_frames_advance(&o->frames);
    return CORE_OK;
}

/* ---- window ---------------------------------------------------------------------------- */
struct rdr_window {
    rdr_system *sys;
    gpu_swapchain sc;
    gpu_image depth;
    gpu_frames frames;
    rdr_slot slots[GPU_FRAMES];
    gpu_buffer readback;
    uint32_t want_w, want_h;
    bool need_resize;
};

static int window_depth(rdr_window *win)
{
    gpu_image_destroy(win->sys->dev, &win->depth);
    if (!win->sc.swapchain) return CORE_OK; // no area: nothing to draw into
    return depth_image(win->sys->dev, win->sc.extent.width, win->sc.extent.height, &win->depth);
}

int rdr_window_create(rdr_system *sys, rdr_surface_fn make_surface, void *user, uint32_t width,
                      uint32_t height, bool vsync, rdr_window **out)
{
    *out = NULL;
    gpu_device *dev = sys->dev;
    uint64_t surface = 0;
    if (!dev->has_swapchain || !make_surface((void *)dev->instance, user, &surface)) {
        core_log(CORE_LOG_ERROR, "render", "cannot create a Vulkan surface for the window");
        return CORE_ENODEV;
    }
    rdr_window *win = core_calloc(1, sizeof *win);
    win->sys = sys;
    int err = gpu_swapchain_create(dev, (VkSurfaceKHR)(uintptr_t)surface, width, height, vsync, &win->sc);
    if (!err) err = window_depth(win);
    if (!err) err = gpu_frames_init(dev, &win->frames);
    if (err) {
        rdr_window_destroy(win);
        return err;
    }
    win->want_w = width;
    win->want_h = height;
    win->need_resize = !win->sc.swapchain; // no area yet: look again each frame
    *out = win;
    return CORE_OK;
}

void rdr_window_destroy(rdr_window *win)
{
    if (!win) return;
    gpu_device *dev = win->sys->dev;
    vkDeviceWaitIdle(dev->device); // teardown only
    gpu_frames_deinit(dev, &win->frames);
    for (int i = 0; i < GPU_FRAMES; i++)
        if (win->slots[i].world) rdr__slot_deinit((rdr_world *)win->slots[i].world, &win->slots[i]);
    gpu_buffer_destroy(dev, &win->readback);
    gpu_image_destroy(dev, &win->depth);
    gpu_swapchain_destroy(dev, &win->sc);
    core_free(win);
}

void rdr_window_resize(rdr_window *win, uint32_t width, uint32_t height)
{
    win->want_w = width;
    win->want_h = height;
    win->need_resize = true;
}

void rdr_window_size(const rdr_window *win, uint32_t *width, uint32_t *height)
{
    *width = win->sc.extent.width;
    *height = win->sc.extent.height;
}

int rdr_window_prepare(rdr_window *win)
{
    if (win->need_resize) {
        int err = gpu_swapchain_resize(win->sys->dev, &win->sc, win->want_w, win->want_h);
        if (!err) err = window_depth(win);
        if (err) return err;
        // Without a swapchain (no area) the next frame looks again: that
        // costs a query of the surface and no wait.
        win->need_resize = !win->sc.swapchain;
    }
    return win->sc.swapchain ? CORE_OK : CORE_EAGAIN;
}

int rdr_window_frame(rdr_window *win, rdr_world *w, const scn_view *view, const scn_pose *pose,
                     const rdr_settings *settings, const rdr_overlay *overlay,
                     uint8_t *screenshot, rdr_stats *stats)
{
    gpu_device *dev = win->sys->dev;
    // The screenshot's buffer was sized for the swapchain as it is: a caller
    // that takes one has prepared the window first.
    CORE_ASSERT(!screenshot || !win->need_resize);
    int perr = rdr_window_prepare(win);
    if (perr) return perr; // CORE_EAGAIN: no area, nothing drawn
    gpu_frame *fr = gpu_frames_begin(dev, &win->frames);
    rdr_slot *slot = &win->slots[win->frames.index];
    rdr_stats prev = { 0 };
    rdr__slot_collect(w, slot, &prev);
    int err = slot_for(w, slot, false);
    if (err) return err;

    uint32_t image = 0;
    VkResult r = vkAcquireNextImageKHR(dev->device, win->sc.swapchain, UINT64_MAX, fr->acquired,
                                       VK_NULL_HANDLE, &image);
    if (r == VK_ERROR_OUT_OF_DATE_KHR) {
        // Nothing was recorded that uses the image: end the empty buffer and retry next frame.
        GPU_CHECK(vkEndCommandBuffer(fr->cmd));
        win->need_resize = true;
        return CORE_EAGAIN;
    }
    if (r != VK_SUCCESS && r != VK_SUBOPTIMAL_KHR) gpu__check_fail(__FILE__, __LINE__, "vkAcquireNextImageKHR", r);

    rdr_target t = {
        .color = win->sc.images[image],
        .color_view = win->sc.views[image],
        .color_format = win->sc.format,
        .depth = win->depth.image,
        .depth_view = win->depth.view,
        .width = win->sc.extent.width,
        .height = win->sc.extent.height,
    };
    begin_attachments(fr->cmd, t.color, t.depth);
    rdr__record(w, slot, &win->frames, fr->cmd, &t, view, pose, settings, overlay, stats);
    slot->aa2 = 1;
    stats->portal_pixels = prev.portal_pixels;
    stats->portal_pixels_planar = prev.portal_pixels_planar;
    stats->portal_pixels_curved = prev.portal_pixels_curved;
    stats->portal_pixels_glass = prev.portal_pixels_glass;
    VkDeviceSize need = (VkDeviceSize)t.width * t.height * 4;
    if (screenshot && win->readback.size < need) {
        gpu_buffer_destroy(dev, &win->readback);
        if (gpu_buffer_create(dev, need, VK_BUFFER_USAGE_TRANSFER_DST_BIT, GPU_MEM_READBACK, &win->readback))
            screenshot = NULL;
    }
    if (screenshot) {
        copy_to_buffer(fr->cmd, t.color, VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, t.width, t.height, win->readback.buffer);
    } else {
        gpu_image_barrier(fr->cmd, t.color, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                          VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                          VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_NONE, 0);
    }
    VkSemaphore rendered = win->sc.rendered[image];
    gpu_frames_submit(dev, &win->frames, fr->acquired, rendered);
    r = vkQueuePresentKHR(dev->queue, &(VkPresentInfoKHR){
                                          .sType = VK_STRUCTURE_TYPE_PRESENT_INFO_KHR,
                                          .waitSemaphoreCount = 1,
                                          .pWaitSemaphores = &rendered,
                                          .swapchainCount = 1,
                                          .pSwapchains = &win->sc.swapchain,
                                          .pImageIndices = &image,
                                      });
    if (r == VK_ERROR_OUT_OF_DATE_KHR || r == VK_SUBOPTIMAL_KHR) win->need_resize = true;
    else if (r != VK_SUCCESS) gpu__check_fail(__FILE__, __LINE__, "vkQueuePresentKHR", r);
    if (screenshot) {
        // The one frame that waits for itself: the user asked for its pixels.
        // It is not the wait for a free slot, so it counts (core_waits).
        gpu_fence_wait(dev, fr->fence);
        const uint8_t *src = win->readback.mapped;
        bool bgra = win->sc.format == VK_FORMAT_B8G8R8A8_SRGB || win->sc.format == VK_FORMAT_B8G8R8A8_UNORM;
        for (size_t i = 0; i < (size_t)t.width * t.height; i++) {
            screenshot[i * 4 + 0] = src[i * 4 + (bgra ? 2 : 0)];
            screenshot[i * 4 + 1] = src[i * 4 + 1];
            screenshot[i * 4 + 2] = src[i * 4 + (bgra ? 0 : 2)];
            screenshot[i * 4 + 3] = 255;
        }
    }
    gpu_frames_advance(&win->frames);
    return CORE_OK;
}
