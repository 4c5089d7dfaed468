/* rdr: Mirage's renderer, as the application sees it (no Vulkan types).
 *
 * A rdr_system is the Vulkan device; a rdr_world is one scene's GPU copy
 * (geometry, materials, textures, pipelines); a target is an offscreen image
 * (headless, tests, `mirage render`) or a window's swapchain. Both targets
 * render through the same passes: the world at portal level 0, then for
 * every visible planar mirror the paper's stencil window (mark, clear depth,
 * draw the reflected world clipped at the mirror plane, blend by Ks),
 * recursing up to the depth limit.
 *
 * Threads: render thread only, one thread per system.
 */
#ifndef MIRAGE_RDR_H
#define MIRAGE_RDR_H

#include <stdbool.h>
#include <stdint.h>

#include "scn.h"
#include "vob.h"

#define RDR_MAX_NODES 256    /* portal-tree nodes (views) per frame */

typedef enum rdr_method {
    RDR_METHOD_VOBJ,         /* virtual objects in stencil portals (default) */
    RDR_METHOD_FLAT,         /* mirrors and glass drawn as ordinary surfaces */
} rdr_method;

typedef enum rdr_shading { RDR_SHADING_LIT, RDR_SHADING_UNLIT } rdr_shading;

typedef struct rdr_settings {
    rdr_method method;
    rdr_shading shading;
    int depth;               /* max specular events, 0..SCN_MAX_DEPTH */
    vob_method vobj;         /* placement for curved portals (VOB_MIRAGE default) */
    bool shadows;            /* lit: lights reach only the polygons (and virtual vertices) they
                              * light; the world's geometry must carry its pieces
                              * (rdr_world_set_geometry) for the world's own shadows */
} rdr_settings;

typedef struct rdr_stats {
    uint32_t portals_visible;  /* planar mirrors seen directly (level 1 windows) */
    uint32_t portal_nodes;     /* views drawn through portals, all levels */
    uint32_t portal_pixels;    /* pixels inside level-1 portal windows */
    uint32_t portal_pixels_planar, portal_pixels_curved, portal_pixels_glass; /* the same by portal kind */
    uint32_t depth_reached;    /* deepest level drawn */
    uint32_t draws;            /* draw calls */
    uint64_t triangles_drawn;
    uint32_t chunks_drawn, chunks_culled;
    bool truncated;            /* the portal tree hit RDR_MAX_NODES */
    double record_ms;          /* CPU: tree, culling, command recording */
    double gpu_ms;             /* submit to fence (offscreen) */
    /* virtual objects */
    uint32_t vobj_windows;     /* curved-portal windows drawn */
    uint32_t vobj_missing;     /* of those, windows with no virtual object yet */
    uint64_t virtual_vertices; /* vertices drawn this frame (index count of the triangle lists) */
    uint64_t vobj_vertices;    /* distinct vertices of the virtual objects drawn */
    uint64_t vobj_triangles;
    uint64_t vobj_bytes;       /* their vertex and index buffers, bytes */
    uint32_t vobj_layers;      /* virtual-object draws (a lit glass window has two layers) */
    uint64_t rays;             /* ray casts of the results that landed this frame */
    uint64_t paths;            /* paths those results traced (grid and refinement) */
    uint32_t refined_cells, coarsened_cells; /* of those results: torn cells refined, left coarse */
    uint32_t results;          /* results that landed this frame */
    uint32_t leaves;           /* of those results: cells drawn, after merging and refinement */
    uint32_t shadow_pieces_results; /* of those, results whose lights came from the classification */
    uint32_t lost;             /* requests whose results were dropped, asked again */
    uint64_t upload_bytes;     /* result bytes copied to the GPU this frame */
    uint32_t requests;         /* requests submitted this frame */
    uint32_t vobj_hidden;      /* stale windows not regenerated: their portal is hidden */
    uint32_t torn_cells, cells;/* of the results that landed */
    double regen_ms;           /* trace + assembly of the results that landed */
    double upload_ms;          /* CPU time copying them into GPU buffers */
    double latency_ms;         /* of the last result: eye moved -> geometry on screen */
    uint32_t latency_frames;
    bool waited;               /* the render thread waited for regeneration (sync mode only) */
    double handoff_ms;         /* time spent handing requests over and taking results (locks) */
    /* world geometry */
    uint32_t world_triangles;  /* in the buffers drawn (shadow pieces when shadowed) */
    float anisotropy;          /* of the textures' filtering in this frame (1: none; supersampled: 1) */
    bool shadowed;             /* the world carries lit/shadow pieces */
    uint64_t shadow_pose;      /* the pose version they were classified at */
    bool geometry_swapped;     /* new world geometry went in this frame */
} rdr_stats;

/* Where a world's virtual objects come from. */
typedef struct rdr_vobj_desc {
    vob_system *system;        /* NULL: curved portals show their own share only */
    uint32_t spacing;          /* pixels between lattice rays at least (0: 2) */
    float tolerance;           /* tau: screen error a cell may show, pixels (0: the fixed lattice) */
    uint32_t max_rays;         /* lattice rays per window (0: VOB_MAX_GRID); the spacing grows past it */
    bool sync;                 /* wait for current virtual objects every frame (mirage render) */
    bool frozen;               /* never replace a window's virtual object once it has one (benchmarks) */
    uint64_t upload_budget;    /* bytes of results copied to the GPU per frame at most (0: 32 MiB); a
                                * larger result is copied in slices over frames and swapped in whole */
} rdr_vobj_desc;

typedef struct rdr_init {
    bool validation;           /* VK_LAYER_KHRONOS_validation */
    bool require_validation;   /* fail when the layer is missing */
    const char *const *instance_extensions; /* window: from SDL */
    uint32_t instance_extension_count;
    bool window;               /* enable presentation */
    uint32_t anisotropy;       /* textures' anisotropic filtering, 1..16 (0: the device's most, 16 at
                                * the most; 1: none) */
} rdr_init;

typedef struct rdr_system rdr_system;
typedef struct rdr_world rdr_world;
typedef struct rdr_offscreen rdr_offscreen;
typedef struct rdr_window rdr_window;

/* Returns 0, or CORE_ENODEV with one actionable line logged. */
int rdr_system_create(const rdr_init *init, rdr_system **out);
void rdr_system_destroy(rdr_system *sys);
const char *rdr_system_device_name(const rdr_system *sys);
/* The anisotropy textures are filtered with (1: none), as resolved at create. */
float rdr_system_anisotropy(const rdr_system *sys);
/* Whether the validation layer is loaded; *messages gets the count of
 * warnings and errors it reported so far. */
bool rdr_system_validation(const rdr_system *sys, uint32_t *messages);

/* Uploads a finalised scene. The scene must outlive the world. */
int rdr_world_create(rdr_system *sys, const scn_scene *scene, rdr_world **out);
void rdr_world_destroy(rdr_world *w);
/* Connects the world to a source of virtual objects (which must outlive it). */
void rdr_world_set_vobj(rdr_world *w, const rdr_vobj_desc *d);

/* ---- world geometry, with shadows --------------------------------------------
 * The world's triangles as the GPU draws them: the scene's own (what a world
 * starts with: every light reaches everything), or its lit and shadow pieces
 * from shd_compute, each carrying the lights that reach it (PAPER §1.3).
 * Built on any thread, from a scene that outlives it; handed to a world,
 * which swaps it in at the start of its next frame (the buffers it replaces
 * are freed after their fence). */
typedef struct rdr_geometry rdr_geometry;
struct shd_mesh;
/* m NULL: the scene's own triangles. Any thread. */
rdr_geometry *rdr_geometry_build(const scn_scene *s, const struct shd_mesh *m);
void rdr_geometry_free(rdr_geometry *g);
/* Takes g; a pending geometry not yet drawn is dropped for it. */
void rdr_world_set_geometry(rdr_world *w, rdr_geometry *g);
bool rdr_world_geometry_pending(const rdr_world *w);

/* ---- offscreen -------------------------------------------------------------
 * Renders width x height, supersampled aa x aa (box filter in linear light)
 * when aa > 1. */
int rdr_offscreen_create(rdr_system *sys, uint32_t width, uint32_t height, uint32_t aa,
                         rdr_offscreen **out);
void rdr_offscreen_destroy(rdr_offscreen *o);
/* Renders one frame and waits for it. rgba (width*height*4, top row first)
 * may be NULL to skip the read-back (benchmarks). */
int rdr_offscreen_render(rdr_offscreen *o, rdr_world *w, const scn_view *view,
                         const scn_pose *pose, const rdr_settings *settings, uint8_t *rgba,
                         rdr_stats *stats);
/* The last frame read back (rgba was given), before its rounding to 8 bits:
 * width*height*3 floats in [0, 1], sRGB-encoded when lit, linear when unlit,
 * top row first. For comparisons free of rounding noise. */
void rdr_offscreen_float(const rdr_offscreen *o, bool lit, float *rgb);

/* ---- window ------------------------------------------------------------------ */
/* Creates the window surface: instance is a VkInstance, *surface receives a
 * VkSurfaceKHR. Returns true on success. */
typedef bool (*rdr_surface_fn)(void *instance, void *user, uint64_t *surface);

int rdr_window_create(rdr_system *sys, rdr_surface_fn make_surface, void *user, uint32_t width,
                      uint32_t height, bool vsync, rdr_window **out);
void rdr_window_destroy(rdr_window *win);
/* Asks for a new size, applied by the next rdr_window_prepare. 0 in either
 * dimension is a window with no area (minimised): frames are skipped. */
void rdr_window_resize(rdr_window *win, uint32_t width, uint32_t height);
/* The swapchain's size: what the next frame draws at once prepared
 * (0 x 0 while the window has no area). */
void rdr_window_size(const rdr_window *win, uint32_t *width, uint32_t *height);
/* Applies a pending resize (draining the device when there was a swapchain:
 * a counted wait). Returns CORE_OK when a frame can be drawn at
 * rdr_window_size, CORE_EAGAIN when the window has no area (a minimised
 * window, or one asked for 0 x 0: no swapchain exists until it has one). */
int rdr_window_prepare(rdr_window *win);

#define RDR_OVERLAY_MAX_LINES 24

typedef struct rdr_overlay {
    const char *lines[RDR_OVERLAY_MAX_LINES];
    uint32_t count;
} rdr_overlay;

/* Renders and presents one frame. Waits only on the fence of the frame
 * GPU_FRAMES back, and on acquire and present. When screenshot is non-NULL
 * (width*height*4 of rdr_window_size after rdr_window_prepare), the
 * presented image is also read back into it (that one frame waits for its
 * own fence); a resize drains the device. Those two waits, and any other,
 * count on the calling thread (core_waits). stats receives the counts of this
 * frame (portal_pixels: of the frame GPU_FRAMES back). Returns CORE_EAGAIN
 * when nothing was drawn: the window has no area, or its swapchain was out of
 * date (rebuilt by the next frame); the screenshot was not taken then. */
int rdr_window_frame(rdr_window *win, rdr_world *w, const scn_view *view, const scn_pose *pose,
                     const rdr_settings *settings, const rdr_overlay *overlay,
                     uint8_t *screenshot, rdr_stats *stats);

#endif
