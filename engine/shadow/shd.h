/* shd: lit and shadow polygons (PAPER.md §1.3), for the raster.
 *
 * For every light and every triangle of the scene at a pose, the parts of
 * the triangle the light sees are found exactly, in two steps:
 *  - split, as the Atherton-Weiler-Greenberg polygon shadow algorithm does:
 *    a shadow's edge on a receiver can only be the projection, from the
 *    light onto the receiver's plane, of an occluder's silhouette edge (an
 *    edge where the light passes from one side of the surface to the other,
 *    or an open edge). The receiver is cut along every such projected edge
 *    that crosses it (occluders are gathered with a bounding-volume
 *    hierarchy, as the paper speeds AWG up with a BSP tree);
 *  - classify, as the paper's simplified method does: each convex piece is
 *    lit or in shadow as a whole, and one ray from its centre to the light
 *    tells which.
 * The result is a mesh of convex pieces, fan-triangulated, each carrying the
 * set of lights that reach it; a shadow piece is drawn with those lights
 * switched off (ambient only for them). Shadow edges are polygon edges: on
 * screen they lie where the reference's shadow rays put them.
 *
 * Vertices on a shared edge are inserted into every piece along it, on both
 * sides, so the pieces of a triangle and of its neighbours meet without
 * T-junction cracks.
 *
 * Occluders are all triangles, mirrors and glass included (the reference's
 * shadow rays stop at them too). Only the first SHD_MAX_LIGHTS lights are
 * classified; lights past them reach everything.
 *
 * Threads: shd_compute runs on any thread; the scene is only read.
 */
#ifndef MIRAGE_SHD_H
#define MIRAGE_SHD_H

#include <stdbool.h>
#include <stdint.h>

#include "ray.h"
#include "scn.h"

#define SHD_MAX_LIGHTS 64

/* The scene's triangles cut into lit and shadow pieces, in draw order
 * (scn_scene.draw_indices): the pieces of draw triangle t are
 * [first_piece[t], first_piece[t + 1]). */
typedef struct shd_mesh {
    scn_vertex *vertices;        /* object space (movers at rest), like the scene's */
    uint32_t vertex_count;
    uint32_t *indices;           /* 3 per piece triangle */
    uint32_t *tri_source;        /* per piece triangle: its scene triangle (loaded order) */
    uint64_t *tri_lights;        /* per piece triangle: bit i set when light i reaches it */
    uint32_t tri_count;
    uint32_t *first_piece;       /* scn tri_count + 1 entries, over draw order */
    uint64_t pose_version;       /* the pose it was computed for */
} shd_mesh;

typedef struct shd_stats {
    uint32_t receivers;          /* triangles classified (per light, summed) */
    uint32_t lit, shadowed, split; /* receivers wholly lit, wholly in shadow, cut */
    uint64_t silhouette_edges;   /* over all lights */
    uint64_t occluder_tests;     /* silhouette edges projected onto receivers */
    uint64_t rays;               /* pieces asked about */
    uint32_t capped;             /* receivers whose cutting hit the piece limit */
    uint32_t reclassified;       /* triangles classified this time (shd_update: those a mover touched) */
    double ms;
} shd_stats;

/* Classifies every triangle at the pose on `threads` threads (0: one); rays
 * is a ray world posed alike. Returns 0; out owns its arrays (shd_mesh_free). */
int shd_compute(const scn_scene *s, const scn_pose *pose, const ray_world *rays, uint32_t threads, shd_mesh *out,
                shd_stats *stats);

/* The same, kept up to date as movers move: a state remembers every
 * triangle's pieces and the pose they were found at, and shd_update
 * classifies again only the triangles of movers that moved and the
 * receivers whose volume towards some light a moved mover's box meets,
 * before or after (PAPER §1.3: shadows are regenerated with the movers).
 * The mesh it gives is always whole. One thread uses a state at a time;
 * the scene must outlive it. */
typedef struct shd_state shd_state;
shd_state *shd_state_create(const scn_scene *s);
int shd_update(shd_state *st, const scn_pose *pose, const ray_world *rays, uint32_t threads, shd_mesh *out,
               shd_stats *stats);
void shd_state_destroy(shd_state *st);
void shd_mesh_free(shd_mesh *m);

/* The mesh of a scene without shadows: every triangle one piece, reached by
 * every light. */
void shd_unshadowed(const scn_scene *s, shd_mesh *out);

#endif
