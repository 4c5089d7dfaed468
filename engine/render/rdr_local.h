/* rdr_local: the renderer's private types, shared by its files. */
#ifndef MIRAGE_RDR_LOCAL_H
#define MIRAGE_RDR_LOCAL_H

#include <stdint.h>

#include "gpu.h"
#include "rdr.h"
#include "rdr_portal.h"
#include "scn.h"

#include "shared/mirage_shared.h"

_Static_assert(sizeof(sh_pass) == 96, "sh_pass layout");
_Static_assert(sizeof(sh_material) == 64, "sh_material layout");
_Static_assert(sizeof(sh_light) == 32, "sh_light layout");
_Static_assert(sizeof(sh_frame) == 48 + 32 * SH_MAX_LIGHTS, "sh_frame layout");
_Static_assert(sizeof(sh_receiver_vertex) == 32, "sh_receiver_vertex layout");
_Static_assert(VOB_SUBPIXEL == SH_VOB_SUBPIXEL, "a virtual vertex's screen position: one scale for C and GLSL");
_Static_assert(sizeof(sh_vobj_draw) == 112, "sh_vobj_draw layout (push constants: at most 128 bytes)");
_Static_assert(RDR_TREE_MAX == RDR_MAX_NODES, "tree size");

/* Where frames are drawn before their final 8-bit encoding: linear light,
 * unclamped, so that no level of mirrors rounds or clips what the next one
 * blends (the reference tracer does neither). */
#define RDR_HDR_FORMAT VK_FORMAT_R16G16B16A16_SFLOAT

/* The GPU vertex: a scene vertex plus its polygon's material and the lights
 * that reach it (bit i of the 64-bit mask, low word first). */
typedef struct rdr_vertex {
    float pos[3];
    float normal[3];
    float uv[2];
    uint32_t material;
    uint32_t lights[2];
} rdr_vertex;
_Static_assert(sizeof(rdr_vertex) == 44, "rdr_vertex layout");

typedef struct rdr_draw_pc {
    uint32_t pass, instance, mode, pad;
} rdr_draw_pc;

struct rdr_system {
    gpu_device *dev;
    float anisotropy;      /* the filtered sampler's (1: none), resolved at create */
};

enum rdr_pipe {
    PIPE_SCENE,          /* ordinary shading, stencil == level */
    PIPE_MIRROR_LIMIT,   /* (1 - Ks) * own, opaque: depth limit or cut node */
    PIPE_MIRROR_MARK,    /* stencil level -> level + 1 where the mirror is visible */
    PIPE_MIRROR_FAR,     /* depth -> far inside the new window */
    PIPE_MIRROR_RESOLVE, /* blend own by (1 - Ks) over the reflection; depth back; stencil - 1 */
    PIPE_VOBJ,           /* a virtual object, replacing what the window holds */
    PIPE_VOBJ_ADD,       /* a virtual object added on top (glass's Fresnel reflection) */
    PIPE_OVERLAY,
    PIPE_COUNT
};

/* Pipelines for one colour format and shading mode. */
typedef struct rdr_pipes {
    VkFormat format;
    bool unlit;
    VkPipeline pipe[PIPE_COUNT];
} rdr_pipes;

/* Kinds of portal, for the pixel counts of level-1 windows. */
enum { RDR_PORTAL_PLANAR = 1, RDR_PORTAL_CURVED, RDR_PORTAL_GLASS };

/* Per frame-in-flight buffers of a target. */
typedef struct rdr_slot {
    gpu_buffer passes;     /* sh_pass[RDR_MAX_NODES] */
    gpu_buffer instances;  /* mat4[1 + movers] */
    gpu_buffer frame;      /* sh_frame */
    gpu_buffer overlay;    /* overlay vertices */
    VkDescriptorSet set[2];/* lit, unlit (texture view differs) */
    VkQueryPool queries;   /* occlusion, one per node */
    uint32_t query_count;  /* used last time this slot was recorded */
    uint8_t query_level1[RDR_MAX_NODES];  /* a level-1 window's kind of portal (RDR_PORTAL_*), 0 for deeper */
    uint64_t query_window[RDR_MAX_NODES]; /* a curved-portal window's key, or 0 */
    bool queries_pending;
    uint32_t aa2;          /* samples per pixel of that frame */
    const rdr_world *world;
    bool exact_textures;   /* its descriptor sets sample textures with the exact sampler */
} rdr_slot;

/* The virtual object of one window (node path + portal), one per layer. */
typedef struct rdr_vo_entry {
    uint64_t window;
    struct {
        gpu_buffer buf;          /* its vertices, then its indices */
        uint32_t vertex_count, index_count;
        vob_chunk *chunks;       /* the draws (malloc'd), chunk_count of them */
        uint32_t chunk_count;
        VkDeviceSize index_offset;
        bool valid;
        vob_request req;         /* what the shown mesh answers */
        uint64_t inflight;       /* request id in flight, 0 none */
        uint64_t shown_id;
        uint64_t submit_ns, submit_frame;
    } layer[2];
    uint64_t last_used;          /* frame serial */
    bool hidden;                 /* its window marked no pixel in the last frame measured */
    bool refused;                /* a request of it was refused (logged once) */
} rdr_vo_entry;

struct rdr_world {
    rdr_system *sys;
    const scn_scene *scene;
    gpu_buffer vertices, indices, materials;
    gpu_buffer receiver_vertices, receiver_tris; /* the scene's triangles for virtual objects' receivers */
    /* the world's triangles as drawn: the scene's, or its shadow pieces */
    uint32_t *first_piece;     /* draw triangle -> first piece triangle; NULL: identity */
    uint32_t geometry_tris;
    uint64_t geometry_pose;
    bool geometry_shadowed;
    rdr_geometry *geometry_pending; /* swapped in at the next frame */
    gpu_image textures;        /* stored values, RGBA16 UNORM (unlit) */
    gpu_image textures_linear; /* decoded to linear, RGBA16 UNORM (lit) */
    VkSampler sampler[2];      /* filtered (mipmaps, anisotropy), exact (bilinear level 0) */
    VkDescriptorSetLayout set_layout;
    VkPipelineLayout layout, overlay_layout;
    VkDescriptorPool pool;
    VkShaderModule vs, fs, fs_far, vs_overlay, fs_overlay;
    rdr_pipes pipes[4];
    uint32_t pipes_count;
    /* planar mirrors, world space, rebuilt when the pose changes */
    rdr_mirror *mirrors;
    float *mirror_tris;
    uint32_t mirror_count;
    uint64_t mirror_pose_version;
    int32_t *mirror_of_portal;  /* portal -> mirror index or -1 */
    rdr_tree *tree;
    /* curved portals (curved mirrors and all glass), posed bounds */
    rdr_curved *curved;
    uint32_t curved_count;
    int32_t *curved_of_portal;  /* portal -> curved index or -1 */
    /* virtual objects */
    rdr_vobj_desc vo;
    rdr_vo_entry *vo_entries;
    uint32_t vo_count, vo_cap;
    /* Results taken from the system, oldest first, waiting for the upload
     * budget; the first may be part-copied into `vo_upload`. */
    vob_result **vo_pending;
    uint32_t vo_pending_count, vo_pending_cap;
    gpu_buffer vo_upload;       /* the first pending result's new buffer (0: not started) */
    uint64_t vo_upload_done;    /* bytes of it copied so far */
    uint64_t vo_next_id, frame_serial;
    uint64_t vo_shadow_version; /* of the pieces the workers hold (0: none) */
    double last_latency_ms;
    uint32_t last_latency_frames;
    VkShaderModule vs_vobj, fs_vobj;
};

typedef struct rdr_target {
    VkImage color;
    VkImageView color_view;
    VkFormat color_format;
    VkImage depth;
    VkImageView depth_view;
    uint32_t width, height;
} rdr_target;

/* rdr_world.c */
const rdr_pipes *rdr__pipes(rdr_world *w, VkFormat format, bool unlit);
/* exact_textures: the slot samples textures at level 0 (supersampled frames). */
int rdr__slot_init(rdr_world *w, rdr_slot *s, bool exact_textures);
void rdr__slot_deinit(rdr_world *w, rdr_slot *s);

/* Swaps in a pending geometry (frames: where the replaced buffers wait). */
void rdr__geometry_swap(rdr_world *w, gpu_frames *frames, rdr_stats *stats);

/* rdr_draw.c: records the whole frame's rendering (begin..end rendering).
 * frames is the target's frames in flight (for retiring replaced buffers). */
void rdr__record(rdr_world *w, rdr_slot *slot, gpu_frames *frames, VkCommandBuffer cmd, const rdr_target *t,
                 const scn_view *view, const scn_pose *pose, const rdr_settings *settings,
                 const rdr_overlay *overlay, rdr_stats *stats);

/* rdr_vobj.c: virtual objects of curved-portal windows. */
/* Takes landed results into GPU buffers (within the upload budget). */
void rdr__vo_pump(rdr_world *w, gpu_frames *frames, rdr_stats *stats);
/* Asks for the virtual objects the tree's VOBJ windows lack or have stale. */
void rdr__vo_request(rdr_world *w, const rdr_target *t, const scn_pose *pose, const rdr_settings *settings,
                     rdr_stats *stats);
/* The entry of a window, or NULL. */
rdr_vo_entry *rdr__vo_find(rdr_world *w, uint64_t window);
/* Frees entries no window used for a while. */
void rdr__vo_evict(rdr_world *w, gpu_frames *frames);
void rdr__vo_destroy_all(rdr_world *w);
/* Reads the slot's occlusion queries (after its fence) into stats. */
void rdr__slot_collect(rdr_world *w, rdr_slot *slot, rdr_stats *stats);

#endif
