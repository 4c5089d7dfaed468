/* vob_local: what the virtual-object files share privately. */
#ifndef MIRAGE_VOB_LOCAL_H
#define MIRAGE_VOB_LOCAL_H

#include "vob.h"

#define VOB_DEPTH_JUMP 0.05f  /* relative path-length difference that tears a cell */
#define VOB_CREASE_COS 0.7f   /* receiver normals turning more than ~45 degrees tear a cell */
#define VOB_COLOUR_ERROR (1.0f / 128) /* a merged cell's interpolated weight or own colour may be off by this */
#define VOB_TURN_COS 0.9995f  /* ... and its last segment's direction by ~1.8 degrees (highlights) */

typedef enum vob_cell_kind { VOB_CELL_EMPTY, VOB_CELL_SMOOTH, VOB_CELL_TORN } vob_cell_kind;


/* ---- cells (vob_cell.c): pure functions of hits, shared by tracing (which
 * cells to refine) and meshing (which cells to draw how) ---- */

/* Whether two hits lie on one sheet. */
bool vob__same_sheet(const scn_scene *s, const vob_hit *a, const vob_hit *b);
/* A cell, corners counter-clockwise on screen: q[0] at (x, y), q[1] at
 * (x + L, y), q[2] at (x + L, y + L), q[3] at (x, y + L). */
vob_cell_kind vob__classify(const scn_scene *s, const vob_hit *const q[4]);

/* A smooth cell's two triangles (q0 q1 q2) and (q0 q2 q3) as a map from
 * cell position (u, v) in [0, 1]^2 to receiver point and path length. */
typedef struct vob_fit {
    const vob_hit *q[4];
    float size;                   /* pixels across */
    float ju[3], jv[3];           /* receiver-space change per pixel across and down */
    float inv[3];                 /* the inverse of [ju jv]^T [ju jv]: a, b, c of [[a b] [b c]] */
    float area;                   /* receiver area per pixel, |ju x jv| */
    bool surface, ok;             /* surface: receiver points to compare; ok: a mapping to invert */
    bool highlights;              /* lit, and the receiver has highlights: the last direction matters */
    bool colour;                  /* weigh what the path carries (weight, own colour, direction) too */
} vob_fit;
void vob__fit(const scn_scene *s, const vob_hit *const q[4], float size, bool lit, bool colour, vob_fit *f);
/* The screen error in pixels of showing hit h at (u, v) through the fit:
 * INFINITY where h is on another surface, its path length or normal are not
 * what the cell interpolates there (nor, with f->colour, its weight, own
 * colour or last direction), or the mapping has no inverse (a fold). */
float vob__fit_error(const scn_scene *s, const vob_fit *f, float u, float v, const vob_hit *h);

/* ---- an indexed mesh under construction (vob_mesh.c): distinct vertices,
 * found again by their bytes, and one index list ---- */
#define VOB_NO_VERTEX UINT32_MAX
typedef struct vob_mesh {
    vob_vertex *v;
    size_t count, cap;
    uint8_t *edge;                /* per vertex: it lies on the tile's border */
    size_t edge_cap;
    float ex0, ex1, ey0, ey1;     /* the tile's border, pixel coordinates */
    uint32_t *slot;               /* open addressing: vertex index + 1, 0 empty */
    size_t slots;                 /* a power of two, at least twice count */
    uint32_t *idx[2];             /* VOB_PART_BASE, then VOB_PART_OVER drawn over it */
    size_t icount[2], icap[2];
    uint32_t dropped;             /* triangles left out for a non-finite vertex */
} vob_mesh;
void vob__mesh_free(vob_mesh *m);
/* Room for n vertices without growing or rehashing. */
void vob__mesh_reserve(vob_mesh *m, size_t n);
/* The index of v in the mesh (added if new), or VOB_NO_VERTEX when it is
 * not finite: every virtual vertex is finite. */
uint32_t vob__mesh_vertex(vob_mesh *m, const vob_vertex *v);
enum { VOB_PART_BASE, VOB_PART_OVER };
/* A triangle; one with a non-finite vertex is dropped. */
void vob__mesh_tri(vob_mesh *m, int part, uint32_t a, uint32_t b, uint32_t c);
/* The vertex of hit h drawn at screen position (px, py), at h's path
 * length along that pixel's eye ray (a NaN length: h is not finite). */
void vob__vertex_of(const vob_request *r, const vob_hit *h, float px, float py, vob_vertex *out);

#endif
