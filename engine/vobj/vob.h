/* vob: optical-mapping virtual objects for curved mirrors and glass.
 *
 * A request asks for the virtual object of one portal seen in one window:
 * the portal's screen rectangle at one node of the portal tree (the camera,
 * or a view already reflected by planar mirrors), from that node's eye.
 * Eye rays on a regular grid of pixel centres over the window are traced
 * (Embree, through trc) from the eye through the portal and on through any
 * number of mirrors and glass up to the depth budget, to the diffuse surface
 * they reach. Each becomes a *virtual vertex* on the first segment's
 * extension at the total path length (PAPER.md §1.1), carrying the real
 * surface's position, normal, uv and material so that the raster shades it
 * where it really is, plus the path's weight (Ks, Tf, Fresnel) and the own
 * colour of the mirrors it passed.
 *
 * Two placements make a mesh of those vertices:
 *  - VOB_MIRAGE (default): the ray grid itself. A cell of four neighbouring
 *    rays on one sheet (same surface, same path, no depth jump, no fold)
 *    becomes two triangles; a torn cell is split into four quadrants, each
 *    carrying its nearest ray, so the mesh covers the window without cracks
 *    and never stretches a triangle across a discontinuity.
 *  - VOB_PAPER: the paper exactly. Each hit is assigned to the nearest
 *    vertex of the triangle it hit; the closest hit wins; triangles of the
 *    real mesh whose three vertices all got a virtual position are drawn in
 *    the real connectivity (the paper is silent on the others: they are left
 *    out).
 *
 * Where a cell is torn and the grid is coarser than a pixel, the tile traces
 * the cell's pixel-centre rays too and adds the cell again at one ray per
 * pixel, drawn over the coarse version (which fills any crack where a fine
 * cell meets a coarse one): density goes where the mapping needs it. A
 * cell is never refined for its texture: the raster mipmaps textures, and
 * a smooth cell's interpolated uv gives the sampler the derivatives its
 * receiver really has on screen.
 *
 * A request's casts are bounded: each of its tiles may spend max_rays /
 * tile count casts (VOB_MAX_RAYS at most), its grid first; a torn cell
 * whose refinement would not fit, at the mean cost of the tile's grid paths,
 * stays coarse (a "coarsened" cell) instead of the request growing. The
 * decision is the tile's own, so the mesh does not depend on who traced
 * which tile.
 *
 * Work is cut into tiles of 8 x 8 cells (PAPER.md §2's task unit of 8 x 8
 * rays; a tile traces the 9 x 9 rays at its cells' corners, sharing its last
 * row and column with the next tiles). A tile's result is its hits and its
 * piece of the mesh; assembly puts a request's tiles together and gives the
 * same mesh whoever traced them (local threads today, worker daemons next).
 * Requests, tiles and results are plain data, no pointers into the engine,
 * so that they can cross a network.
 *
 * Threads: vob_trace_tile and vob_assemble run on any thread (a context may
 * be shared, its pose must not change meanwhile). vob_system_* are for the
 * thread that owns the system, except where noted.
 */
#ifndef MIRAGE_VOB_H
#define MIRAGE_VOB_H

#include <stdbool.h>
#include <stdint.h>

#include "ray.h"
#include "scn.h"

#define VOB_TILE 8                 /* grid cells per tile side */
#define VOB_MAX_RAYS (1u << 24)    /* casts per request, refinement included, at most (see above) */
#define VOB_MAX_GRID (1u << 18)    /* grid rays per request, at most (vob_request_check) */
#define VOB_MAX_SPACING 64         /* pixels between grid rays, at most */
#define VOB_MIN_WEIGHT (1.0f / 256) /* a Fresnel branch weighing less in the pixel is not traced */

typedef enum vob_method { VOB_MIRAGE, VOB_PAPER } vob_method;

/* Which continuation a glass portal's virtual object follows at the portal
 * itself: the transmitted light, or (lit only) the Fresnel reflection. */
typedef enum vob_layer { VOB_LAYER_MAIN, VOB_LAYER_REFLECTION } vob_layer;

typedef struct vob_request {
    uint64_t id;
    uint64_t window;              /* the window's key (node path and portal) */
    uint64_t scene_hash;          /* scn_scene.content_hash */
    uint64_t pose_version;
    uint32_t portal;              /* scn_scene.portals index */
    float eye[3];                 /* the node's eye, real-space */
    float viewproj[16];           /* the node's view-projection (reflections included) */
    float clip_plane[4];          /* the node's clip plane (0 = none): rays start beyond it */
    int32_t x0, y0, x1, y1;       /* the window in pixels */
    uint32_t width, height;       /* the target */
    uint32_t spacing;             /* pixels between grid rays (>= 1) */
    uint32_t max_rays;            /* casts it may spend, refinement included (0: VOB_MAX_RAYS, the most) */
    int32_t depth;                /* specular events allowed, the portal's own included */
    bool lit;                     /* lit weights (Fresnel) or unlit (Tf only) */
    bool shadows;                 /* lit only: shadow rays decide which lights reach each hit */
    vob_method method;
    vob_layer layer;
} vob_request;

/* The grid of a request: nx x ny rays at pixel centres
 * (x0 + 0.5 + i * spacing, y0 + 0.5 + j * spacing), (nx - 1) x (ny - 1) cells. */
void vob_grid_size(const vob_request *r, uint32_t *nx, uint32_t *ny);
/* Tiles of VOB_TILE x VOB_TILE cells over the grid. */
uint32_t vob_tile_count(const vob_request *r);
/* Whether a request may be traced for scene s: a window of at least one
 * pixel inside its target, a portal of the scene, finite eye, matrix and
 * clip plane, spacing 1..VOB_MAX_SPACING, at most VOB_MAX_GRID grid rays,
 * max_rays at most VOB_MAX_RAYS, depth 0..SCN_MAX_DEPTH, known method and
 * layer. Returns 0, or CORE_EINVAL
 * with the first problem in err. Requests may come from anywhere (a
 * network): nothing else is traced. */
int vob_request_check(const scn_scene *s, const vob_request *r, char *err, size_t err_size);

typedef enum vob_status {
    VOB_OUTSIDE,                  /* the ray does not meet the portal first */
    VOB_SURFACE,                  /* it reaches a surface (diffuse, or a portal cut by the depth limit) */
    VOB_BACKGROUND,               /* it leaves the level */
} vob_status;

/* One traced ray. */
typedef struct vob_hit {
    uint8_t status;
    uint8_t events;               /* specular events along the path */
    uint16_t rays;                /* ray casts it took: eye, bounces, shadow and Fresnel branches */
    uint32_t tri;                 /* the receiver triangle (loaded order) */
    uint32_t material;
    uint32_t signature;           /* hash of the path's sequence of portals and events */
    float length;                 /* total path length */
    float dir[3];                 /* the first segment's direction (unit) */
    float pos[3];                 /* the receiver point, real-space */
    float normal[3];              /* its shading normal */
    float uv[2];
    float bary[2];                /* barycentrics of the receiver triangle's vertices 1 and 2 */
    float to_viewer[3];           /* unit, from the receiver back along the last segment */
    float weight[3];              /* what the receiver's shading is multiplied by */
    float add[3];                 /* the own colours of the mirrors passed (linear) */
    uint64_t lights;              /* bit i: light i reaches the receiver point (all set without shadows) */
} vob_hit;

#define VOB_TILE_RAYS ((VOB_TILE + 1) * (VOB_TILE + 1))

typedef struct vob_vertex vob_vertex;

typedef struct vob_tile {
    uint64_t request;
    uint32_t index;               /* tile number, row-major over the grid's tiles */
    uint32_t i0, j0;              /* its first cell (= first corner ray) in the grid */
    uint32_t ni, nj;              /* corner rays traced across and down (<= VOB_TILE + 1) */
    uint64_t rays;                /* ray casts it took */
    uint32_t paths;               /* paths traced: its grid rays, then refinement's */
    uint32_t cells, torn_cells;   /* cells that meet the portal; of those, torn */
    uint32_t refined_cells;       /* torn cells traced again at one ray per pixel */
    uint32_t coarsened_cells;     /* torn cells left coarse: refinement would exceed the tile's casts */
    vob_hit hits[VOB_TILE_RAYS];  /* row-major, ni x nj used */
    /* Its piece of the mesh (Mirage's placement), indexed: distinct vertices,
     * the first edge_vertices of them on the tile's border (where the next
     * tile holds the same rays), then coarse_count indices of the coarse
     * cells' triangles followed by fine_count of the refined cells' (drawn
     * over them). malloc'd. */
    vob_vertex *vertices;
    uint32_t *indices;
    uint32_t vertex_count, edge_vertices, coarse_count, fine_count;
} vob_tile;

/* Frees a tile's mesh (not the tile). */
void vob_tile_release(vob_tile *t);

/* A vertex of a virtual object, as the raster draws it (92 bytes). */
struct vob_vertex {
    float vpos[3];                /* virtual position: eye + dir * length */
    float rpos[3];                /* real position (lighting) */
    float normal[3];
    float uv[2];
    uint32_t material;            /* scn material, or the scene's material_count for the background */
    float to_viewer[3];
    float weight[3];
    float add[3];
    uint32_t lights[2];           /* vob_hit.lights, low word first */
};
_Static_assert(sizeof(struct vob_vertex) == 92, "vob_vertex: 23 words, no padding (meshes compare them bytewise)");

typedef struct vob_result {
    uint64_t request, window, pose_version;
    vob_request req;              /* what it answers */
    vob_vertex *vertices;         /* distinct vertices */
    uint32_t *indices;            /* triangle list over them, in drawing order */
    uint32_t vertex_count, index_count;
    uint64_t rays;                /* ray casts spent */
    uint32_t paths;               /* paths traced (grid and refinement) */
    uint32_t grid_rays;           /* eye rays of the grid */
    uint32_t torn_cells, cells;   /* cells split into quadrants, all cells */
    uint32_t refined_cells, coarsened_cells;
    double trace_ms, assemble_ms;
} vob_result;

void vob_result_free(vob_result *r); /* NULL is a no-op */
/* Bytes of its vertex and index arrays (what the GPU holds of it). */
uint64_t vob_result_bytes(const vob_result *r);

/* ---- the work itself (any thread) -------------------------------------------------- */
typedef struct vob_ctx {
    const scn_scene *scene;
    const ray_world *rays;        /* posed at the request's pose */
    const scn_pose *pose;
    const uint32_t *tri_portal;   /* per triangle: its portal + 1, 0 for none (vob_tri_portals) */
} vob_ctx;

/* Per scene triangle, the portal it belongs to plus one (0: none). Caller frees. */
uint32_t *vob_tri_portals(const scn_scene *s);

/* Traces tile `index` of a checked request (vob_request_check) and, for
 * Mirage's placement, builds its cells' mesh (release it with
 * vob_tile_release). */
void vob_trace_tile(const vob_ctx *c, const vob_request *r, uint32_t index, vob_tile *out);
/* Traces one grid ray (exposed for tests). */
void vob_trace_ray(const vob_ctx *c, const vob_request *r, float px, float py, vob_hit *out, uint64_t *rays);

/* Builds the virtual object from all of a request's tiles (tiles[i].index == i);
 * the tiles keep their own memory. Returns a result the caller frees with
 * vob_result_free. */
vob_result *vob_assemble(const vob_ctx *c, const vob_request *r, const vob_tile *tiles, uint32_t tile_count);

/* ---- local worker threads ------------------------------------------------------------- */
typedef struct vob_system vob_system;

typedef struct vob_system_desc {
    uint32_t threads;             /* 0: as many as the machine has, minus one for the render thread */
    uint32_t queue;               /* requests in flight, at most (0: 16) */
    uint32_t results;             /* finished results held for the poller, at most (0: 2 * queue + 2) */
} vob_system_desc;

/* The system owns its own ray world (posed per request) and threads. */
int vob_system_create(const scn_scene *s, const vob_system_desc *d, vob_system **out, char *err, size_t err_size);
void vob_system_destroy(vob_system *v);
/* Hands a request over (copied, with the pose). Returns 0; CORE_EINVAL
 * (with vob_request_check's reason in err, which may be NULL) for a request
 * that may not be traced; CORE_EAGAIN when the queue is full or a worker
 * holds its lock this instant: it never waits. Render thread. */
int vob_system_submit(vob_system *v, const vob_request *r, const scn_pose *pose, char *err, size_t err_size);
/* The next finished result, or NULL (also when the result queue's lock is
 * held this instant). Never waits. Render thread. */
vob_result *vob_system_poll(vob_system *v);
/* Requests whose results were dropped (the result queue was full) since
 * the last call: up to max ids into ids, their count returned (0 also when
 * the lock is held this instant). Each was submitted and will never be
 * answered: ask again. Render thread. */
uint32_t vob_system_lost(vob_system *v, uint64_t *ids, uint32_t max);
/* Results dropped so far, in all (any thread; takes the lock). */
uint64_t vob_system_lost_total(vob_system *v);
/* Waits until nothing is queued or in flight (mirage render). */
void vob_system_drain(vob_system *v);
uint32_t vob_system_threads(const vob_system *v);

#endif
