/* The swapchain asked for a window with no area (engine/gpu/gpu_swapchain.c).
 *
 * A swapchain of 0 x 0 must never be created: gpu_swapchain_create and
 * gpu_swapchain_resize leave sc->swapchain null until the extent is not 0,
 * and frames resume once it is. lavapipe (Mesa 22.3) offers no
 * VK_EXT_headless_surface, so the surface is a real one: an X window through
 * xcb, under Xvfb (tests/meson.build runs this under xvfb-run). The extent
 * rule itself, including the surfaces X11 never gives (a current extent of
 * 0 x 0, as a minimised window has on Windows; none at all, as on Wayland),
 * is tested on gpu_swapchain_extent alone and needs no display. The
 * renderer's window (rdr_window) created at 0 x 0 skips its frames, with no
 * wait, until it is given an area, and draws the gallery then.
 *
 * The gpu module's own test: it includes gpu.h and Vulkan, which
 * tests/check_layers.sh allows tests/test_gpu_*.c alone.
 */
#define VK_USE_PLATFORM_XCB_KHR
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "gpu.h"
#include "lvl.h"
#include "rdr.h"
#include "t.h"

static VkSurfaceCapabilitiesKHR caps_of(uint32_t cur_w, uint32_t cur_h, uint32_t min, uint32_t max)
{
    return (VkSurfaceCapabilitiesKHR){
        .currentExtent = { cur_w, cur_h },
        .minImageExtent = { min, min },
        .maxImageExtent = { max, max },
        .minImageCount = 2,
    };
}

T_TEST(extent_asked_for_0x0_is_none_whatever_the_surface_says)
{
    VkExtent2D e = { 7, 7 };
    VkSurfaceCapabilitiesKHR c = caps_of(640, 480, 1, 4096);
    T_ASSERT(!gpu_swapchain_extent(&c, 0, 0, &e));
    T_ASSERT_EQ(e.width, 0);
    T_ASSERT_EQ(e.height, 0);
    T_ASSERT(!gpu_swapchain_extent(&c, 0, 480, &e));
    T_ASSERT(!gpu_swapchain_extent(&c, 640, 0, &e));
    T_ASSERT(gpu_swapchain_extent(&c, 640, 480, &e));
    T_ASSERT_EQ(e.width, 640);
    T_ASSERT_EQ(e.height, 480);
    // The surface's size wins over the size asked for (X11, Windows).
    T_ASSERT(gpu_swapchain_extent(&c, 800, 600, &e));
    T_ASSERT_EQ(e.width, 640);
    T_ASSERT_EQ(e.height, 480);
}

T_TEST(extent_of_a_minimised_surface_is_none)
{
    VkExtent2D e = { 7, 7 };
    VkSurfaceCapabilitiesKHR c = caps_of(0, 0, 0, 0); // Windows' minimised window
    T_ASSERT(!gpu_swapchain_extent(&c, 640, 480, &e));
    T_ASSERT_EQ(e.width, 0);
    c = caps_of(0, 480, 0, 4096);
    T_ASSERT(!gpu_swapchain_extent(&c, 640, 480, &e));
    T_ASSERT_EQ(e.height, 0);
}

T_TEST(extent_left_to_the_swapchain_is_the_size_asked_clamped)
{
    VkExtent2D e;
    VkSurfaceCapabilitiesKHR c = caps_of(UINT32_MAX, UINT32_MAX, 1, 4096);
    T_ASSERT(gpu_swapchain_extent(&c, 1, 1, &e));
    T_ASSERT_EQ(e.width, 1);
    T_ASSERT_EQ(e.height, 1);
    T_ASSERT(gpu_swapchain_extent(&c, 5000, 50, &e));
    T_ASSERT_EQ(e.width, 4096);
    T_ASSERT_EQ(e.height, 50);
    // Clamped up to the minimum, 0 would become 1: it must stay none.
    T_ASSERT(!gpu_swapchain_extent(&c, 0, 0, &e));
    T_ASSERT(!gpu_swapchain_extent(&c, 300, 0, &e));
    c = caps_of(UINT32_MAX, UINT32_MAX, 0, 4096);
    T_ASSERT(!gpu_swapchain_extent(&c, 0, 200, &e));
}

/* ---- a real surface: an X window under Xvfb ------------------------------------------ */
typedef struct xwin {
    xcb_connection_t *conn;
    xcb_window_t win;
    gpu_device *dev;
    VkSurfaceKHR surface;
} xwin;

#define XW 64
#define XH 48

static xwin g_x;

static void x_open(void)
{
    const char *d = getenv("DISPLAY");
    if (!d || !*d) {
        const char *ci = getenv("CI");
        if (ci && *ci && strcmp(ci, "0") != 0) T_FAIL("no DISPLAY (CI: a failure; run under xvfb-run)");
        T_SKIP("no DISPLAY (run under xvfb-run)");
    }
    if (!g_x.conn) {
        g_x.conn = xcb_connect(NULL, NULL);
        if (xcb_connection_has_error(g_x.conn)) T_FAIL("cannot connect to the X server %s", d);
        xcb_screen_t *screen = xcb_setup_roots_iterator(xcb_get_setup(g_x.conn)).data;
        g_x.win = xcb_generate_id(g_x.conn);
        xcb_create_window(g_x.conn, XCB_COPY_FROM_PARENT, g_x.win, screen->root, 0, 0, XW, XH, 0,
                          XCB_WINDOW_CLASS_INPUT_OUTPUT, screen->root_visual, 0, NULL);
        xcb_map_window(g_x.conn, g_x.win);
        xcb_flush(g_x.conn);
        xcb_get_geometry_reply_t *g = xcb_get_geometry_reply(g_x.conn, xcb_get_geometry(g_x.conn, g_x.win), NULL);
        free(g); // a round trip: the window exists before the surface asks for its size
    }
    if (!g_x.dev) {
        const char *exts[] = { VK_KHR_SURFACE_EXTENSION_NAME, VK_KHR_XCB_SURFACE_EXTENSION_NAME };
        if (gpu_device_create(&(gpu_desc){ .validation = true, .require_validation = true,
                                           .instance_extensions = exts, .instance_extension_count = 2,
                                           .want_swapchain = true },
                              &g_x.dev))
            T_FAIL("no Vulkan device with the validation layer and a swapchain");
    }
}

static VkSurfaceKHR x_surface(void)
{
    VkSurfaceKHR s = VK_NULL_HANDLE;
    GPU_CHECK(vkCreateXcbSurfaceKHR(g_x.dev->instance,
                                    &(VkXcbSurfaceCreateInfoKHR){
                                        .sType = VK_STRUCTURE_TYPE_XCB_SURFACE_CREATE_INFO_KHR,
                                        .connection = g_x.conn,
                                        .window = g_x.win,
                                    },
                                    NULL, &s));
    return s;
}

/* One frame: acquire, clear, present. Returns the present's result. */
static VkResult frame(gpu_swapchain *sc, gpu_frames *frames)
{
    gpu_device *dev = g_x.dev;
    gpu_frame *fr = gpu_frames_begin(dev, frames);
    uint32_t image = 0;
    VkResult r = vkAcquireNextImageKHR(dev->device, sc->swapchain, UINT64_MAX, fr->acquired, VK_NULL_HANDLE, &image);
    if (r != VK_SUCCESS && r != VK_SUBOPTIMAL_KHR) {
        vkEndCommandBuffer(fr->cmd);
        return r;
    }
    VkImage img = sc->images[image];
    gpu_image_barrier(fr->cmd, img, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_UNDEFINED,
                      VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT, 0,
                      VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT, VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT);
    vkCmdBeginRendering(fr->cmd, &(VkRenderingInfo){
                                     .sType = VK_STRUCTURE_TYPE_RENDERING_INFO,
                                     .renderArea = { { 0, 0 }, sc->extent },
                                     .layerCount = 1,
                                     .colorAttachmentCount = 1,
                                     .pColorAttachments = &(VkRenderingAttachmentInfo){
                                         .sType = VK_STRUCTURE_TYPE_RENDERING_ATTACHMENT_INFO,
                                         .imageView = sc->views[image],
                                         .imageLayout = VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                                         .loadOp = VK_ATTACHMENT_LOAD_OP_CLEAR,
                                         .storeOp = VK_ATTACHMENT_STORE_OP_STORE,
                                         .clearValue = { .color = { { 0.2f, 0.4f, 0.6f, 1.0f } } },
                                     },
                                 });
    vkCmdEndRendering(fr->cmd);
    gpu_image_barrier(fr->cmd, img, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_COLOR_ATTACHMENT_OPTIMAL,
                      VK_IMAGE_LAYOUT_PRESENT_SRC_KHR, VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
                      VK_ACCESS_2_COLOR_ATTACHMENT_WRITE_BIT, VK_PIPELINE_STAGE_2_NONE, 0);
    gpu_frames_submit(dev, frames, fr->acquired, sc->rendered[image]);
    r = vkQueuePresentKHR(dev->queue, &(VkPresentInfoKHR){
                                          .sType = VK_STRUCTURE_TYPE_PRESENT_INFO_KHR,
                                          .waitSemaphoreCount = 1,
                                          .pWaitSemaphores = &sc->rendered[image],
                                          .swapchainCount = 1,
                                          .pSwapchains = &sc->swapchain,
                                          .pImageIndices = &image,
                                      });
    gpu_frames_advance(frames);
    return r;
}

static void assert_frames_draw(gpu_swapchain *sc, gpu_frames *frames)
{
    for (int i = 0; i < 3; i++) {
        VkResult r = frame(sc, frames);
        if (r != VK_SUCCESS && r != VK_SUBOPTIMAL_KHR) T_FAIL("frame %d after the resize: %s", i, gpu_result_name(r));
    }
}

T_TEST(swapchain_asked_for_0x0_is_not_created_and_frames_resume)
{
    x_open();
    gpu_device *dev = g_x.dev;
    uint32_t messages = gpu_validation_count();
    gpu_swapchain sc;
    T_ASSERT_EQ(gpu_swapchain_create(dev, x_surface(), 0, 0, true, &sc), CORE_OK);
    T_ASSERT(sc.swapchain == VK_NULL_HANDLE);
    T_ASSERT_EQ(sc.extent.width, 0);
    T_ASSERT_EQ(sc.image_count, 0);
    // Still no area: no swapchain, and no wait (nothing was in flight).
    core_waits before = core_waits_get();
    T_ASSERT_EQ(gpu_swapchain_resize(dev, &sc, 0, 0), CORE_OK);
    T_ASSERT_EQ(gpu_swapchain_resize(dev, &sc, XW, 0), CORE_OK);
    T_ASSERT(sc.swapchain == VK_NULL_HANDLE);
    T_ASSERT_EQ(core_waits_get().count, before.count);
    // An extent: the swapchain is made and frames are drawn.
    gpu_frames frames;
    T_ASSERT_EQ(gpu_frames_init(dev, &frames), CORE_OK);
    T_ASSERT_EQ(gpu_swapchain_resize(dev, &sc, XW, XH), CORE_OK);
    T_ASSERT(sc.swapchain != VK_NULL_HANDLE);
    T_ASSERT_EQ(sc.extent.width, XW);
    T_ASSERT_EQ(sc.extent.height, XH);
    T_ASSERT(sc.image_count >= 2);
    assert_frames_draw(&sc, &frames);
    // Back to no area with frames in flight: the device is drained (one
    // counted wait) and the swapchain goes; then it comes back again.
    before = core_waits_get();
    T_ASSERT_EQ(gpu_swapchain_resize(dev, &sc, 0, 0), CORE_OK);
    T_ASSERT_EQ(core_waits_get().count, before.count + 1);
    T_ASSERT(sc.swapchain == VK_NULL_HANDLE);
    T_ASSERT_EQ(sc.image_count, 0);
    T_ASSERT_EQ(gpu_swapchain_resize(dev, &sc, XW, XH), CORE_OK);
    T_ASSERT(sc.swapchain != VK_NULL_HANDLE);
    assert_frames_draw(&sc, &frames);
    gpu_device_wait_idle(dev);
    gpu_frames_deinit(dev, &frames);
    gpu_swapchain_destroy(dev, &sc);
    T_ASSERT(dev->validation);
    T_ASSERT_EQ(gpu_validation_count() - messages, 0);
}

T_TEST(swapchain_created_at_a_size_goes_and_comes_back_through_0x0_twice)
{
    x_open();
    gpu_device *dev = g_x.dev;
    uint32_t messages = gpu_validation_count();
    gpu_swapchain sc;
    gpu_frames frames;
    T_ASSERT_EQ(gpu_frames_init(dev, &frames), CORE_OK);
    T_ASSERT_EQ(gpu_swapchain_create(dev, x_surface(), XW, XH, false, &sc), CORE_OK);
    T_ASSERT(sc.swapchain != VK_NULL_HANDLE);
    assert_frames_draw(&sc, &frames);
    for (int k = 0; k < 2; k++) {
        T_ASSERT_EQ(gpu_swapchain_resize(dev, &sc, 0, XH), CORE_OK);
        T_ASSERT(sc.swapchain == VK_NULL_HANDLE);
        T_ASSERT_EQ(gpu_swapchain_resize(dev, &sc, XW, XH), CORE_OK);
        T_ASSERT(sc.swapchain != VK_NULL_HANDLE);
        assert_frames_draw(&sc, &frames);
    }
    gpu_device_wait_idle(dev);
    gpu_frames_deinit(dev, &frames);
    gpu_swapchain_destroy(dev, &sc);
    T_ASSERT_EQ(gpu_validation_count() - messages, 0);
}

static bool make_surface(void *instance, void *user, uint64_t *surface)
{
    (void)user;
    VkSurfaceKHR s = VK_NULL_HANDLE;
    if (vkCreateXcbSurfaceKHR((VkInstance)instance,
                              &(VkXcbSurfaceCreateInfoKHR){ .sType = VK_STRUCTURE_TYPE_XCB_SURFACE_CREATE_INFO_KHR,
                                                            .connection = g_x.conn,
                                                            .window = g_x.win },
                              NULL, &s) != VK_SUCCESS)
        return false;
    *surface = (uint64_t)(uintptr_t)s;
    return true;
}

/* Draws one frame of the gallery from its spawn; with rgba, reads it back. */
static int draw(rdr_window *win, rdr_world *world, const scn_scene *g, uint8_t *rgba)
{
    scn_view view;
    scn_pose pose;
    scn_spawn_view(g, &view);
    scn_pose_init(&pose, g);
    rdr_settings set = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_UNLIT, .depth = 2 };
    rdr_stats st;
    int err = rdr_window_frame(win, world, &view, &pose, &set, &(rdr_overlay){ .count = 0 }, rgba, &st);
    scn_pose_deinit(&pose);
    return err;
}

T_TEST(window_made_at_0x0_skips_frames_without_waiting_until_it_has_an_area)
{
    x_open();
    const char *exts[] = { VK_KHR_SURFACE_EXTENSION_NAME, VK_KHR_XCB_SURFACE_EXTENSION_NAME };
    rdr_system *sys = NULL;
    T_ASSERT_EQ(rdr_system_create(&(rdr_init){ .validation = true, .require_validation = true, .window = true,
                                               .instance_extensions = exts, .instance_extension_count = 2,
                                               .anisotropy = 1 },
                                  &sys),
                CORE_OK);
    char path[SCN_PATH_MAX], err[1024];
    scn_scene *g = NULL;
    T_ASSERT_EQ(lvl_resolve("gallery", path, sizeof path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(lvl_load(path, &g, err, sizeof err), CORE_OK);
    rdr_world *world = NULL;
    T_ASSERT_EQ(rdr_world_create(sys, g, &world), CORE_OK);
    uint32_t messages = 0, w = 1, h = 1;
    rdr_system_validation(sys, &messages);
    rdr_window *win = NULL;
    T_ASSERT_EQ(rdr_window_create(sys, make_surface, NULL, 0, 0, true, &win), CORE_OK);
    rdr_window_size(win, &w, &h);
    T_ASSERT_EQ(w, 0);
    T_ASSERT_EQ(h, 0);
    core_waits before = core_waits_get();
    for (int i = 0; i < 3; i++) {
        T_ASSERT_EQ(rdr_window_prepare(win), CORE_EAGAIN);
        T_ASSERT_EQ(draw(win, world, g, NULL), CORE_EAGAIN);
    }
    T_ASSERT_EQ(core_waits_get().count, before.count);
    // Given an area: the frames are drawn, and the first one waited for
    // nothing either (there was no swapchain to drain).
    rdr_window_resize(win, XW, XH);
    T_ASSERT_EQ(rdr_window_prepare(win), CORE_OK);
    T_ASSERT_EQ(core_waits_get().count, before.count);
    rdr_window_size(win, &w, &h);
    T_ASSERT_EQ(w, XW);
    T_ASSERT_EQ(h, XH);
    uint8_t *rgba = core_malloc((size_t)XW * XH * 4);
    for (int i = 0; i < 3; i++) T_ASSERT_EQ(draw(win, world, g, NULL), CORE_OK);
    T_ASSERT_EQ(draw(win, world, g, rgba), CORE_OK);
    uint32_t differ = 0;
    for (size_t i = 1; i < (size_t)XW * XH; i++) differ += memcmp(rgba + i * 4, rgba, 3) != 0;
    T_ASSERT(differ > (uint32_t)(XW * XH) / 4); // the gallery, not one colour
    // No area again, with frames in flight: one counted wait, then skips.
    before = core_waits_get();
    rdr_window_resize(win, 0, 0);
    T_ASSERT_EQ(draw(win, world, g, NULL), CORE_EAGAIN);
    T_ASSERT_EQ(draw(win, world, g, NULL), CORE_EAGAIN);
    T_ASSERT_EQ(core_waits_get().count, before.count + 1);
    rdr_window_resize(win, XW, XH);
    for (int i = 0; i < 3; i++) T_ASSERT_EQ(draw(win, world, g, NULL), CORE_OK);
    core_free(rgba);
    rdr_window_destroy(win);
    rdr_world_destroy(world);
    uint32_t now = 0;
    T_ASSERT(rdr_system_validation(sys, &now));
    T_ASSERT_EQ(now - messages, 0);
    rdr_system_destroy(sys);
    scn_destroy(g);
}

int main(int argc, char **argv)
{
    int rc = t_main(argc, argv);
    if (g_x.dev) {
        uint32_t n = gpu_validation_count();
        printf("# validation layer %s, %u message(s)\n", g_x.dev->validation ? "loaded" : "NOT loaded", n);
        if (!g_x.dev->validation || n) rc = 1;
        if (rc == 0) gpu_device_destroy(g_x.dev);
    }
    if (g_x.conn) xcb_disconnect(g_x.conn);
    return rc;
}
