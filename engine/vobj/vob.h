/* vob: optical-mapping virtual objects for curved mirrors and glass.
 *
 * A request asks for the virtual object of one portal seen in one window:
 * the portal's screen rectangle at one node of the portal tree (the camera,
 * or a view already reflected by planar mirrors), from that node's eye.
 * Eye rays on a regular grid of pixel centres over the window are traced
 * (Embree, through trc) from the eye through the portal and on through any
 * number of mirrors and glass up to the depth budget, to the diffuse surface
 * they reach. Each becomes a *virtual vertex* on the first segment's
 * extension at the total path length (PAPER.md §1.1). It refers to the
 * real surface it reached (triangle and barycentrics: the raster fetches
 * its position, normal, uv and material and shades it where it really is)
 * and carries what the path knows: the path's weight (Ks, Tf, Fresnel), the
 * own colour of the mirrors it passed, the last segment's direction and the
 * lights that reach it (vob_vertex, 32 bytes).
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
 * Density follows the error (the tolerance, tau pixels). The grid is a
 * lattice of rays `spacing` pixels apart (2 by default: a receiver whose
 * image is 2 pixels wide or more always holds a lattice ray, so nothing of
 * that size falls between rays unnoticed). Meshing then makes cells as
 * large as the error allows: a square of 2^k lattice cells (up to a tile)
 * becomes one cell of two triangles when every lattice ray inside it lies on
 * the cell's sheet, its receiver point is within tau pixels on screen of the
 * point the cell's triangles show there (the receiver-space difference
 * mapped through the cell's screen-space Jacobian), and its path length
 * within the depth-jump bound of theirs. The other way, a lattice cell is
 * traced again at one ray per pixel (refined) where it is torn, or where its
 * 2 x 2 parent's error, a quarter of it predicted per halving, would still
 * exceed tau; refinement stops at one ray per pixel. Coarse cells of
 * every size tile the window with no overlap (their corners are pixel
 * centres, which the rasteriser snaps exactly, so a corner on a larger
 * neighbour's edge lies on it); a refined cell's one-pixel cells are drawn
 * over its coarse version, with slivers along its border, so that every
 * pixel centre in it shows its own ray. Tolerance 0 is the fixed grid (no
 * merging, refinement where torn only). A cell is
 * never refined for its texture: the raster mipmaps textures, and a smooth
 * cell's interpolated uv gives the sampler the derivatives its receiver
 * really has on screen.
 *
 * The work is a line, trace -> hits -> mesh: a tile traces its lattice rays,
 * decides from them (vob_cell.c, pure) which cells to refine and traces
 * those rays too, and ends as plain hits (vob_tile_write makes them one
 * flat blob, the form a worker PC sends). Meshing (vob_mesh_tile) is a pure
 * function of a tile's hits, and assembly of a request's meshed tiles, so
 * the mesh is the same whoever traced them.
 *
 * A request's casts are bounded: each of its tiles may spend max_rays /
 * tile count casts (VOB_MAX_RAYS at most), its lattice first; a cell whose
 * refinement would not fit, at the mean cost of the tile's lattice paths,
 * stays coarse (a "coarsened" cell) instead of the request growing. The
 * decision is the tile's own.
 *
 * Lights: a lit request with shadows takes each hit's lights from the
 * classified lit and shadow piece (engine/shadow) that contains it, when
 * the context holds the classification the request names (shadow_version);
 * otherwise it casts shadow rays. The result says which it did. Both agree
 * except on receivers whose cutting was capped; the pieces also agree with
 * the world the raster draws.
 *
 * Work is cut into tiles of 8 x 8 lattice cells (PAPER.md §2's task unit of
 * 8 x 8 rays; a tile traces the 9 x 9 rays at its cells' corners, sharing
 * its last row and column with the next tiles).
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
#define VOB_DEFAULT_TOLERANCE 0.0f /* tau by default: the fixed lattice (README: merging measured) */
#define VOB_MAX_TOLERANCE 64.0f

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
    uint32_t spacing;             /* pixels between lattice rays (>= 1) */
    float tolerance;              /* tau: screen error in pixels a cell may show (0: the fixed grid) */
    uint64_t shadow_version;      /* the classification its lights come from (vob_shadow_version; 0: shadow rays) */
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
/* The inverse of a request's view-projection, into inv (a cglm mat4: 16-byte
 * aligned). The request may sit anywhere (a network buffer). */
void vob_request_inverse(const vob_request *r, float inv[16]);
/* The eye ray of screen position (px, py) of a request, inv its inverse: the
 * unit direction from its eye, and where the ray may start (beyond the
 * node's clip plane). Any thread. */
void vob_request_ray(const vob_request *r, const float inv[16], float px, float py, float dir[3], float *tmin);
/* Tiles of VOB_TILE x VOB_TILE cells over the grid. */
uint32_t vob_tile_count(const vob_request *r);
/* Whether a request may be traced for scene s: a window of at least one
 * pixel inside its target, a portal of the scene, finite eye, matrix and
 * clip plane, spacing 1..VOB_MAX_SPACING, tolerance 0..VOB_MAX_TOLERANCE,
 * a window at most VOB_MAX_WINDOW pixels wide and high,
 * at most VOB_MAX_GRID grid rays,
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

/* A refinement ray of a tile, at fine position (a, b): pixel
 * (x0 + 0.5 + i0 * spacing + a, y0 + 0.5 + j0 * spacing + b). */
typedef struct vob_fine_hit {
    uint16_t a, b;
    vob_hit hit;
} vob_fine_hit;

typedef struct vob_vertex vob_vertex;

typedef struct vob_tile {
    uint64_t request;
    uint32_t index;               /* tile number, row-major over the grid's tiles */
    uint32_t i0, j0;              /* its first cell (= first corner ray) in the grid */
    uint32_t ni, nj;              /* corner rays traced across and down (<= VOB_TILE + 1) */
    uint64_t rays;                /* ray casts it took */
    uint32_t paths;               /* paths traced: its lattice rays, then refinement's */
    uint32_t cells, torn_cells;   /* lattice cells that meet the portal; of those, torn */
    uint32_t refined_cells;       /* cells traced again at one ray per pixel */
    uint32_t coarsened_cells;     /* cells left coarse: refinement would exceed the tile's casts */
    uint64_t refined;             /* bit j * VOB_TILE + i: cell (i, j) is refined */
    bool shadow_pieces;           /* lights came from the classification, not shadow rays */
    vob_hit hits[VOB_TILE_RAYS];  /* the lattice, row-major, ni x nj used */
    vob_fine_hit *fine;           /* the refined cells' other rays, row-major by (b, a); malloc'd */
    uint32_t fine_count;
    /* Its piece of the mesh (Mirage's placement; vob_mesh_tile), indexed:
     * distinct vertices, the first edge_vertices of them on the tile's
     * border (where the next tile holds the same rays), then index_count
     * indices of its triangles, those from over_first on drawn over every
     * tile's others (refined cells' border slivers). leaves: the cells drawn (merged, lattice,
     * refined or quadrants); dropped: triangles left out for a non-finite
     * vertex (none, ever, from a sound tracer). malloc'd. */
    vob_vertex *vertices;
    uint32_t *indices;
    uint32_t vertex_count, edge_vertices, index_count, over_first, leaves, dropped;
} vob_tile;

/* Frees a tile's refinement hits and mesh (not the tile). */
void vob_tile_release(vob_tile *t);

/* A vertex of a virtual object, as the raster draws it: 32 bytes. It
 * refers to its receiver (triangle and barycentrics: the vertex shader
 * fetches the real position, normal, uv and material from the scene's
 * buffers and poses them) and carries only what the path knows: where on
 * screen it is and how far along its eye ray, the last segment's direction
 * (highlights), the path's weight and own colour, and the lights. */
#define VOB_SKY UINT32_MAX        /* vob_vertex.tri of a ray that left the level */
#define VOB_SUBPIXEL 4            /* vob_vertex.x, y: steps per pixel (shaders: SH_VOB_SUBPIXEL) */
#define VOB_MAX_WINDOW 16000      /* pixels a window spans at most (x, y fit 16 bits) */
struct vob_vertex {
    uint16_t x, y;                /* screen position minus the window's corner (x0, y0), 1/4 pixel */
    float length;                 /* along the eye ray through (x, y): the virtual position */
    uint32_t tri;                 /* the receiver triangle (loaded order), or VOB_SKY */
    uint16_t bary[2];             /* its barycentrics of vertices 1 and 2, unorm16 */
    int16_t to_viewer[2];         /* unit, octahedral, snorm16 */
    uint32_t weight;              /* rgb 10:10:10 unorm, red lowest */
    uint32_t add;                 /* rgb 9:9:9 with a shared 5-bit exponent (E5B9G9R9), red lowest */
    uint32_t lights;              /* the first 32 lights' bits; lights past them reach every vertex */
};
_Static_assert(sizeof(struct vob_vertex) == 32, "vob_vertex: 8 words, no padding (meshes compare them bytewise)");

/* A vertex unpacked (tests, tools): its screen position, virtual position
 * (from request r's eye and view-projection), receiver and carried values. */
typedef struct vob_vertex_info {
    float px, py, vpos[3], length;
    uint32_t tri;
    float bary[2], to_viewer[3], weight[3], add[3];
    uint32_t lights;
} vob_vertex_info;
void vob_vertex_decode(const vob_request *r, const vob_vertex *v, vob_vertex_info *out);

/* A run of a virtual object's triangles over at most VOB_CHUNK_VERTICES
 * vertices from base_vertex on, with 16-bit indices: base_count from
 * first_index on, then over_count drawn only after every chunk's base. */
#define VOB_CHUNK_VERTICES 65536
typedef struct vob_chunk {
    uint32_t base_vertex, first_index, base_count, over_count;
} vob_chunk;

typedef struct vob_result {
    uint64_t request, window, pose_version;
    vob_request req;              /* what it answers */
    /* Its mesh: vertices, distinct within a chunk (a chunk's own block),
     * and the chunks' triangle lists, each indexed from its base vertex.
     * Drawing order: every chunk's base part, then every chunk's over part. */
    vob_vertex *vertices;
    uint16_t *indices;
    vob_chunk *chunks;
    uint32_t vertex_count, index_count, chunk_count;
    uint64_t rays;                /* ray casts spent */
    uint32_t paths;               /* paths traced (grid and refinement) */
    uint32_t grid_rays;           /* eye rays of the grid */
    uint32_t torn_cells, cells;   /* cells split into quadrants, all cells */
    uint32_t refined_cells, coarsened_cells;
    uint32_t leaves;              /* cells drawn, after merging and refinement */
    uint32_t dropped;             /* triangles left out for a non-finite vertex */
    bool shadow_pieces;           /* its lights came from the classification (every tile) */
    double trace_ms, assemble_ms;
} vob_result;

void vob_result_free(vob_result *r); /* NULL is a no-op */
/* Bytes of its vertex and index arrays (what the GPU holds of it; the
 * chunks stay on the CPU, draw parameters). */
uint64_t vob_result_bytes(const vob_result *r);

/* ---- the work itself (any thread) -------------------------------------------------- */
typedef struct vob_ctx {
    const scn_scene *scene;
    const ray_world *rays;        /* posed at the request's pose */
    const scn_pose *pose;
    const uint32_t *tri_portal;   /* per triangle: its portal + 1, 0 for none (vob_tri_portals) */
    const struct vob_shadow *shadow; /* the classification held (may be NULL) */
} vob_ctx;

/* Per scene triangle, the portal it belongs to plus one (0: none). Caller frees. */
uint32_t *vob_tri_portals(const scn_scene *s);

/* Traces tile `index` of a checked request (vob_request_check): its
 * lattice and (Mirage's placement) its refined cells' rays. Release it with
 * vob_tile_release. */
void vob_trace_tile(const vob_ctx *c, const vob_request *r, uint32_t index, vob_tile *out);
/* Builds a traced tile's piece of the mesh from its hits alone (Mirage's
 * placement; nothing for the paper's). Pure: no rays. */
void vob_mesh_tile(const vob_ctx *c, const vob_request *r, vob_tile *t);
/* Traces one grid ray (exposed for tests). */
void vob_trace_ray(const vob_ctx *c, const vob_request *r, float px, float py, vob_hit *out, uint64_t *rays);

/* Builds the virtual object from all of a request's meshed tiles (tiles[i].index == i);
 * the tiles keep their own memory. Returns a result the caller frees with
 * vob_result_free. */
vob_result *vob_assemble(const vob_ctx *c, const vob_request *r, const vob_tile *tiles, uint32_t tile_count);

/* ---- a tile as bytes (what a worker PC sends back) ---------------------------------
 * Little-endian, no pointers: a header (magic, format version, the tile's
 * place and counts), the lattice hits, the refinement hits, and a 64-bit
 * checksum of all before it. The mesh is not sent: it follows from the hits. */
size_t vob_tile_blob_size(const vob_tile *t);
/* Writes t into buf (vob_tile_blob_size bytes at least); returns the bytes written. */
size_t vob_tile_write(const vob_tile *t, uint8_t *buf);
/* Reads a blob answering tile `index` of request r (checked) for scene s: 0 and *out
 * (release it with vob_tile_release), or CORE_EINVAL with the first problem
 * in err for a blob that is truncated, corrupted (checksum), of another
 * format, request or tile, or whose hits could not come from a tracer
 * (statuses, counts, fine positions outside refined cells, non-finite
 * numbers). Nothing is kept of a refused blob. */
int vob_tile_read(const scn_scene *s, const vob_request *r, uint32_t index, const uint8_t *buf, size_t len,
                  vob_tile *out, char *err, size_t err_size);

/* ---- lights from the shadow classification -----------------------------------------
 * A lookup of the lit and shadow pieces (shd_mesh) by receiver triangle and
 * barycentrics. Immutable once made, so any thread may read it. */
typedef struct vob_shadow vob_shadow;
struct shd_mesh;
/* NULL for a NULL mesh. The version is a hash of the pieces and their lights
 * (and the pose they were classified at): equal versions, equal lookups. */
vob_shadow *vob_shadow_create(const scn_scene *s, const struct shd_mesh *m);
void vob_shadow_free(vob_shadow *sh); /* NULL is a no-op */
uint64_t vob_shadow_version(const vob_shadow *sh);
uint64_t vob_shadow_pose(const vob_shadow *sh);
/* The lights of the piece of triangle tri (loaded order) holding barycentrics (b1, b2). */
uint64_t vob_shadow_lights(const vob_shadow *sh, uint32_t tri, float b1, float b2);

/* ---- local worker threads ------------------------------------------------------------- */
typedef struct vob_system vob_system;

typedef struct vob_system_desc {
    uint32_t threads;             /* 0: as many as the machine has, minus one for the render thread */
    uint32_t queue;               /* requests in flight, at most (0: 16) */
    uint32_t results;             /* finished results held for the poller, at most (0: 2 * queue + 2) */
    bool remote_only;             /* while a worker PC is connected, local threads trace no tile */
    double pace;                  /* rays per second the tracing threads keep to, together (0: as fast
                                     as they can); what the cluster benchmark paces them to */
} vob_system_desc;

/* The system owns its own ray world (posed per request) and threads: the
 * tracing threads, and one low-priority thread for spot checks (below). */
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
/* Hands the system a classification (owned by it from now on; NULL: none)
 * for the requests that name its version; the workers take it up between
 * requests. Never waits. Render thread. */
void vob_system_set_shadow(vob_system *v, vob_shadow *sh);
/* ---- tiles traced elsewhere (the cluster client, net/) -----------------------------
 * A client on another thread claims tiles of the request being traced,
 * has them traced by worker PCs and hands their blobs back; the system's
 * own threads read them (vob_tile_read: a blob that fails is traced here
 * instead), mesh and assemble as for their own tiles, so the result is the
 * same whoever traced what. Requests whose lights come from the shadow
 * classification are never handed out (the workers do not hold it). These
 * may block briefly on the system's lock: never the render thread's. */
typedef struct vob_remote_tile {
    vob_request req;
    uint32_t index;
    double pose_time;
    uint64_t pose_version;
    uint32_t mover_count;
    float *matrices;              /* mover_count * 16, the caller's (vob_system_take_tile fills it) */
    uint32_t cost;                /* rays the tile under it took the last time its window was traced
                                     (0: not known) */
    uint64_t oldest;              /* the oldest request still traced: every older one is over */
} vob_remote_tile;
/* Claims the next unclaimed tile of the request being traced for worker
 * `source` into *out (out->matrices must hold the scene's movers): true,
 * or false when there is none to hand out (or source failed a spot check
 * in this request). */
bool vob_system_take_tile(vob_system *v, uint32_t source, vob_remote_tile *out);
/* A claimed tile's blob (copied), from worker `source` (1 and up). A blob
 * for a request no longer traced is ignored. With `spot`, the tile is also
 * traced here, on the spot-check thread, and the two compared bit for bit
 * before it counts as done (so the request waits for the check); on
 * a mismatch the local tile is used, every tile of that source in the
 * request is traced again here, and the mismatch listener hears the source. */
void vob_system_put_tile(vob_system *v, uint64_t request, uint32_t index, const uint8_t *blob, size_t len,
                         uint32_t source, bool spot);
/* Calls fn(user, source) (on a system thread, with the lock held, as the
 * listener above) when a spot check of source's tile failed. */
void vob_system_set_mismatch_listener(vob_system *v, void (*fn)(void *user, uint32_t source), void *user);

/* Claims a tile another worker holds already, for `source` to trace too
 * (a straggler's tile onto idle capacity): true when tile `index` of
 * `request` is still out at one worker only. The first blob put wins; the
 * other is ignored. */
bool vob_system_hedge_tile(vob_system *v, uint64_t request, uint32_t index, uint32_t source, vob_remote_tile *out);
/* A worker's load as the scheduler weighs it: its rays per second while
 * busy (0: not measured) and the rays of the tiles it holds, expected. */
typedef struct vob_load {
    double rays_per_s, backlog_rays;
} vob_load;

/* Tiles of the request being traced not yet claimed by anyone (0 when
 * none is being traced or its tiles may not be handed out); *cost gets
 * their costs' sum and *next the next one's (as vob_remote_tile.cost; 0
 * not known). Tiles are handed out dearest first by those costs. local
 * (may be NULL) gets this system's own threads as one more worker: their
 * rate together, measured while they trace shared tiles (0 while none
 * may), and the rays of the tiles they hold. */
uint32_t vob_system_free_tiles(vob_system *v, uint64_t *cost, uint32_t *next, vob_load *local);

/* Mirage's tail rule: a worker of load `self` takes a tile expected to
 * take `next` rays only if it would be through its own work and that tile
 * by the time all workers together are through all there is (`left` free
 * rays, and every backlog), or before any of the `count` others could be
 * through that tile; so that at a request's end the last tiles go to the
 * fastest, not to whoever asks first. True while self is not measured. */
bool vob_tail_take(vob_load self, double next, double left, const vob_load *others, uint32_t count);

/* The ready workers' loads, as the cluster client last saw them (after
 * each change): this system's threads weigh each shared tile against them
 * by the tail rule, as one more worker. count 0: none (no rule). */
void vob_system_set_loads(vob_system *v, const vob_load *loads, uint32_t count);
/* Gives a claimed tile back untraced: the system's threads trace it (a
 * hedged tile once neither holder has it). */
void vob_system_return_tile(vob_system *v, uint64_t request, uint32_t index);
/* How many worker PCs can take tiles now; with the desc's remote_only,
 * local threads trace nothing while that is above 0. */
void vob_system_set_remote(vob_system *v, uint32_t workers);
/* Calls fn(user) (on any thread, with the system's lock held: fn must only
 * signal, never call back in) whenever tiles become claimable: the
 * client's wake-up. Once it returns with fn NULL, no call is running. */
void vob_system_set_listener(vob_system *v, void (*fn)(void *user), void *user);
/* What the cluster's tiles came to so far (any thread; takes the lock). */
typedef struct vob_system_counts {
    uint64_t local_tiles;         /* traced by the system's own threads (refused and distrusted blobs included) */
    uint64_t refused_blobs;       /* blobs vob_tile_read refused */
    uint64_t spot_checks, spot_check_failures;
    uint64_t hedged;              /* tiles claimed a second time (vob_system_hedge_tile) */
} vob_system_counts;
vob_system_counts vob_system_get_counts(vob_system *v);
/* The same without waiting (the render thread): false, and out untouched,
 * when a worker holds the system's lock this instant. */
bool vob_system_try_counts(vob_system *v, vob_system_counts *out);

/* Waits until nothing is queued or in flight (mirage render). */
void vob_system_drain(vob_system *v);
uint32_t vob_system_threads(const vob_system *v);

#endif
