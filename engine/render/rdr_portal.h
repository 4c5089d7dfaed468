/* rdr_portal: the portal tree, on the CPU, with no GPU types (unit-tested).
 *
 * Node 0 is the camera's view. Every other node is the world seen through one
 * planar mirror from its parent's (possibly already reflected) eye: view
 * matrix times the reflection about the mirror's world plane, clipped at that
 * plane, restricted to the mirror's screen rectangle within the parent's.
 * Nodes are built breadth-first, so when the budget (RDR_MAX_NODES or the
 * caller's limit) runs out, the shallow levels are complete and only the
 * deepest are cut; a cut mirror is drawn as its own (1 - Ks) share, as at the
 * depth limit.
 */
#ifndef MIRAGE_RDR_PORTAL_H
#define MIRAGE_RDR_PORTAL_H

#include <stdbool.h>
#include <stdint.h>

#include "core_math.h"

#define RDR_TREE_MAX 256 /* = RDR_MAX_NODES */

/* A planar mirror in world space this frame. */
typedef struct rdr_mirror {
    uint32_t portal;          /* index into scn_scene.portals */
    vec4 plane;               /* world plane, unit normal */
    const float *tris;        /* world-space triangles, 9 floats each */
    uint32_t tri_count;
    vec3 ks;                  /* reflectivity */
} rdr_mirror;

/* A portal drawn through a virtual object (a curved mirror, or glass): its
 * world-space bounds this frame. */
typedef struct rdr_curved {
    uint32_t portal;          /* index into scn_scene.portals */
    float bmin[3], bmax[3];
} rdr_curved;

typedef struct rdr_rect {
    int32_t x0, y0, x1, y1;   /* pixels, [x0, x1) x [y0, y1) */
} rdr_rect;

typedef enum rdr_node_kind {
    RDR_NODE_VIEW,            /* the camera, or a view through a planar mirror */
    RDR_NODE_VOBJ,            /* a window on a curved portal: a leaf drawn with a virtual object */
} rdr_node_kind;

typedef struct rdr_node {
    rdr_node_kind kind;
    int32_t parent;           /* -1 for the root */
    int32_t mirror;           /* VIEW: index into the mirror list (-1 for the root); VOBJ: -1 */
    int32_t curved;           /* VOBJ: index into the curved list; VIEW: -1 */
    uint64_t key;             /* VIEW: hash of the mirror path from the root; VOBJ: of that and the portal */
    uint32_t level;           /* 0 for the root = stencil value of its window */
    mat4 view, viewproj;      /* world -> eye / clip, reflections included */
    vec4 clip_plane;          /* world space; keep dot >= 0 (zero plane = none) */
    vec3 eye;                 /* this level's eye in world (real) coordinates */
    rdr_rect rect;            /* window on screen, within the parent's */
    uint32_t first_child, child_count; /* children are contiguous (VIEW nodes only) */
    bool flipped;             /* odd number of reflections: winding reversed */
} rdr_node;

typedef struct rdr_tree {
    rdr_node nodes[RDR_TREE_MAX];
    uint32_t count;
    bool truncated;           /* some visible mirror was not expanded */
} rdr_tree;

typedef struct rdr_tree_desc {
    vec3 eye, at, up;
    float fov_deg;
    uint32_t width, height;
    uint32_t max_depth;       /* levels below the root, 0..SCN_MAX_DEPTH */
    uint32_t max_nodes;       /* 0 = RDR_TREE_MAX */
    uint32_t min_pixels;      /* mirrors with a smaller window are not expanded (0 = 1) */
} rdr_tree_desc;

/* Builds the tree. Curved portals become VOBJ leaves of the views that see
 * them, as long as the view's level is below max_depth (at the limit they
 * are drawn as their own share, as planar mirrors are). */
void rdr_tree_build(rdr_tree *t, const rdr_tree_desc *d, const rdr_mirror *mirrors, uint32_t mirror_count,
                    const rdr_curved *curved, uint32_t curved_count);

/* The screen rectangle of mirror m seen from node n (clipped at n's clip
 * plane and just in front of its eye), within n's rect. Returns false when
 * it covers no pixel. Exposed for tests. */
bool rdr_mirror_rect(const rdr_node *n, const rdr_mirror *m, uint32_t width, uint32_t height,
                     rdr_rect *out);

/* The same for a world-space box (a curved portal's bounds). */
bool rdr_box_rect(const rdr_node *n, const float bmin[3], const float bmax[3], uint32_t width, uint32_t height,
                  rdr_rect *out);

/* The culling planes of node n in world space (left, right, top, bottom,
 * near, then its clip plane when it has one). Returns the count. */
uint32_t rdr_node_planes(const rdr_node *n, uint32_t width, uint32_t height, vec4 planes[6]);

/* Whether an axis-aligned box lies (at least partly) inside all planes. */
bool rdr_box_visible(const vec4 *planes, uint32_t count, const float bmin[3], const float bmax[3]);

#endif
