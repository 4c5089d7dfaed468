/* vob_assemble: a request's traced tiles -> a virtual object mesh.
 *
 * Mirage's placement (the ray grid): a cell of four neighbouring rays that
 * lie on one sheet becomes two triangles whose vertices are the hits
 * themselves -- no snapping, nothing unreached, nothing at the origin. A cell
 * is torn when its corners differ in status (portal missed, surface, sky),
 * in the path they took (signature), in the receiving object or material,
 * when their path lengths jump, when the receiver's normal turns sharply,
 * when a different set of lights reaches them (a shadow edge),
 * or when the receiver-space winding of its two triangles disagrees (a fold
 * of a concave mirror, where one receiver point has several images). A torn
 * cell becomes four quadrants, each carrying the ray of its own corner (or
 * the nearest corner that met the portal), so the sheets meet without cracks
 * and no triangle is stretched across a discontinuity. Torn cells are traced
 * again at one ray per pixel (vob__tile_mesh), within the tile's casts.
 * Textures are the sampler's business: a minified texture is mipmapped by
 * the raster, never refined with rays.
 *
 * Meshes are indexed: a vertex that several triangles share (a grid ray's,
 * used by up to four cells) is stored once per tile.
 *
 * The paper's placement: each hit goes to the nearest vertex of its receiver
 * triangle, the closest hit wins, and the receiver triangles whose three
 * vertices were all reached are drawn in their own connectivity.
 */
#include <math.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "vob.h"
#include "vob_local.h"

#define DEPTH_JUMP 0.05f   /* relative path-length difference that tears a cell */
#define CREASE_COS 0.7f    /* receiver normals turning more than ~45 degrees tear a cell */

void vob_result_free(vob_result *r)
{
    if (!r) return;
    core_free(r->vertices);
    core_free(r->indices);
    core_free(r);
}

uint64_t vob_result_bytes(const vob_result *r)
{
    return (uint64_t)r->vertex_count * sizeof(vob_vertex) + (uint64_t)r->index_count * sizeof(uint32_t);
}

static bool vertex_ok(const vob_vertex *v)
{
    return core_vec3_finite(v->vpos) && core_vec3_finite(v->rpos) && core_vec3_finite(v->normal) &&
           core_finite_n(v->uv, 2) && core_vec3_finite(v->to_viewer) && core_vec3_finite(v->weight) &&
           core_vec3_finite(v->add);
}

/* An indexed mesh under construction: distinct vertices (found again by
 * their bytes) and two index lists, the coarse cells' and the fine ones'. */
enum { PART_COARSE, PART_FINE };
#define NO_VERTEX UINT32_MAX

typedef struct mesh {
    vob_vertex *v;
    size_t count, cap;
    uint8_t *edge;                /* per vertex: it lies on the tile's border (NULL: not kept) */
    size_t edge_cap;
    float ex0, ex1, ey0, ey1;     /* the tile's border, pixel coordinates */
    uint32_t *slot;               /* open addressing: vertex index + 1, 0 empty */
    size_t slots;                 /* a power of two, at least twice count */
    uint32_t *idx[2];
    size_t icount[2], icap[2];
} mesh;

static void mesh_free(mesh *m)
{
    core_free(m->v);
    core_free(m->edge);
    core_free(m->slot);
    core_free(m->idx[0]);
    core_free(m->idx[1]);
    memset(m, 0, sizeof *m);
}

static uint32_t vertex_hash(const vob_vertex *v)
{
    const uint32_t *w = (const uint32_t *)v;
    uint32_t h = 2166136261u;
    for (size_t i = 0; i < sizeof *v / 4; i++) h = (h ^ w[i]) * 16777619u;
    return h ^ (h >> 15);
}

static void mesh_rehash(mesh *m)
{
    core_free(m->slot);
    m->slots = m->slots ? m->slots * 2 : 256;
    m->slot = core_calloc(m->slots, sizeof *m->slot);
    for (size_t i = 0; i < m->count; i++) {
        size_t h = vertex_hash(&m->v[i]) & (m->slots - 1);
        while (m->slot[h]) h = (h + 1) & (m->slots - 1);
        m->slot[h] = (uint32_t)i + 1;
    }
}

/* Room for n vertices without growing or rehashing. */
static void mesh_reserve(mesh *m, size_t n)
{
    m->v = core_grow(m->v, sizeof *m->v, n ? n : 1, &m->cap);
    size_t want = 256;
    while (want < 2 * n) want *= 2;
    if (want <= m->slots) return;
    m->slots = want / 2; // mesh_rehash doubles it
    mesh_rehash(m);
}

/* The index of vertex v in the mesh (added if new), or NO_VERTEX when it is
 * not finite: every virtual vertex is finite. */
static uint32_t mesh_vertex(mesh *m, const vob_vertex *v)
{
    if (!vertex_ok(v)) return NO_VERTEX;
    if (2 * (m->count + 1) > m->slots) mesh_rehash(m);
    size_t h = vertex_hash(v) & (m->slots - 1);
    for (; m->slot[h]; h = (h + 1) & (m->slots - 1))
        if (!memcmp(&m->v[m->slot[h] - 1], v, sizeof *v)) return m->slot[h] - 1;
    m->v = core_grow(m->v, sizeof *m->v, m->count + 1, &m->cap);
    m->v[m->count] = *v;
    m->slot[h] = (uint32_t)m->count + 1;
    return (uint32_t)m->count++;
}

/* A triangle; one with a non-finite vertex is dropped. */
static void mesh_tri(mesh *m, int part, uint32_t a, uint32_t b, uint32_t c)
{
    if (a == NO_VERTEX || b == NO_VERTEX || c == NO_VERTEX) return;
    m->idx[part] = core_grow(m->idx[part], sizeof(uint32_t), m->icount[part] + 3, &m->icap[part]);
    uint32_t *o = m->idx[part] + m->icount[part];
    o[0] = a;
    o[1] = b;
    o[2] = c;
    m->icount[part] += 3;
}

/* Two triangles over four vertices, (0 1 2) and (0 2 3), at screen
 * positions (px, py): those on the tile's border are marked, since the next
 * tile holds the same rays there. */
static void mesh_quad(mesh *m, int part, const vob_vertex v[4], const float px[4], const float py[4])
{
    uint32_t i[4];
    for (int k = 0; k < 4; k++) {
        i[k] = mesh_vertex(m, &v[k]);
        if (i[k] == NO_VERTEX) continue;
        m->edge = core_grow(m->edge, 1, m->count, &m->edge_cap);
        if (i[k] + 1 == m->count) m->edge[i[k]] = 0; // new
        m->edge[i[k]] |= px[k] == m->ex0 || px[k] == m->ex1 || py[k] == m->ey0 || py[k] == m->ey1;
    }
    mesh_tri(m, part, i[0], i[1], i[2]);
    mesh_tri(m, part, i[0], i[2], i[3]);
}

/* A vertex drawn at virtual position eye + dir * length with hit h's attributes. */
static void vertex_of(const vob_request *r, const vob_hit *h, const float dir[3], vob_vertex *out)
{
    for (int k = 0; k < 3; k++) out->vpos[k] = r->eye[k] + dir[k] * h->length;
    memcpy(out->rpos, h->pos, sizeof out->rpos);
    memcpy(out->normal, h->normal, sizeof out->normal);
    memcpy(out->uv, h->uv, sizeof out->uv);
    out->material = h->material;
    memcpy(out->to_viewer, h->to_viewer, sizeof out->to_viewer);
    memcpy(out->weight, h->weight, sizeof out->weight);
    memcpy(out->add, h->add, sizeof out->add);
    out->lights[0] = (uint32_t)h->lights;
    out->lights[1] = (uint32_t)(h->lights >> 32);
}

/* Whether two hits lie on one sheet. */
static bool same_sheet(const vob_scene_info *si, const vob_hit *a, const vob_hit *b)
{
    if (a->status != b->status || a->signature != b->signature) return false;
    if (a->status == VOB_BACKGROUND) return true;
    if (a->lights != b->lights) return false; // a shadow edge runs through: refined to the pixel
    if (a->material != b->material || si->tri_object[a->tri] != si->tri_object[b->tri]) return false;
    float lo = fminf(a->length, b->length), hi = fmaxf(a->length, b->length);
    if (hi - lo > DEPTH_JUMP * lo) return false;
    return glm_vec3_dot((float *)a->normal, (float *)b->normal) >= CREASE_COS;
}

/* Receiver-space winding of (a, b, c) about the receiver normal. */
static float winding(const vob_hit *a, const vob_hit *b, const vob_hit *c)
{
    vec3 e1, e2, n;
    glm_vec3_sub((float *)b->pos, (float *)a->pos, e1);
    glm_vec3_sub((float *)c->pos, (float *)a->pos, e2);
    glm_vec3_cross(e1, e2, n);
    return glm_vec3_dot(n, (float *)a->normal);
}

typedef enum cell_kind { CELL_EMPTY, CELL_SMOOTH, CELL_TORN } cell_kind;

/* A cell, corners counter-clockwise on screen: q[0] at (x, y), q[1] at
 * (x + s, y), q[2] at (x + s, y + s), q[3] at (x, y + s). */
static cell_kind classify(const vob_scene_info *si, const vob_hit *const q[4])
{
    int inside = 0;
    for (int k = 0; k < 4; k++) inside += q[k]->status != VOB_OUTSIDE;
    if (inside == 0) return CELL_EMPTY;
    if (inside < 4) return CELL_TORN;
    for (int k = 1; k < 4; k++)
        if (!same_sheet(si, q[0], q[k])) return CELL_TORN;
    if (q[0]->status == VOB_SURFACE) {
        float w1 = winding(q[0], q[1], q[2]), w2 = winding(q[0], q[2], q[3]);
        if ((w1 > 0 && w2 < 0) || (w1 < 0 && w2 > 0)) return CELL_TORN; // a fold runs through the cell
    }
    return CELL_SMOOTH;
}

/* Two triangles whose vertices are the four rays (cell corners (x, y), s pixels apart). */
static void emit_smooth(const vob_request *r, const vob_hit *const q[4], float x, float y, float s, mesh *m,
                        int part)
{
    vob_vertex v[4];
    const float px[4] = { x, x + s, x + s, x }, py[4] = { y, y, y + s, y + s };
    for (int k = 0; k < 4; k++) vertex_of(r, q[k], q[k]->dir, &v[k]);
    mesh_quad(m, part, v, px, py);
}

/* A quad of screen positions (px, py) all showing hit `own`. */
static void emit_flat(const vob_request *r, const float inv[16], const vob_hit *own, const float px[4],
                      const float py[4], mesh *m, int part)
{
    vob_vertex v[4];
    for (int k = 0; k < 4; k++) {
        float d[3];
        vob__direction(r, inv, px[k], py[k], d);
        vertex_of(r, own, d, &v[k]);
    }
    mesh_quad(m, part, v, px, py);
}

/* Four quadrants, each of one ray: its corner's, or the nearest that met the portal. */
static void emit_quadrants(const vob_request *r, const float inv[16], const vob_hit *const q[4], float x, float y,
                           float s, mesh *m, int part)
{
    const float px[4] = { x, x + s, x + s, x }, py[4] = { y, y, y + s, y + s };
    float cx = x + s * 0.5f, cy = y + s * 0.5f;
    for (int k = 0; k < 4; k++) {
        const vob_hit *own = q[k];
        if (own->status == VOB_OUTSIDE) {
            const int order[3] = { (k + 1) % 4, (k + 3) % 4, (k + 2) % 4 };
            for (int o = 0; o < 3 && own->status == VOB_OUTSIDE; o++) own = q[order[o]];
        }
        int kn = (k + 1) % 4, kp = (k + 3) % 4;
        float qx[4] = { px[k], (px[k] + px[kn]) * 0.5f, cx, (px[k] + px[kp]) * 0.5f };
        float qy[4] = { py[k], (py[k] + py[kn]) * 0.5f, cy, (py[k] + py[kp]) * 0.5f };
        emit_flat(r, inv, own, qx, qy, m, part);
    }
}

static void emit_cell(const vob_request *r, const float inv[16], const vob_hit *const q[4], cell_kind kind, float x,
                      float y, float s, mesh *m, int part)
{
    if (kind == CELL_TORN) emit_quadrants(r, inv, q, x, y, s, m, part);
    else if (kind != CELL_EMPTY) emit_smooth(r, q, x, y, s, m, part);
}

#define SKIRT_PX (1.0f / 64.0f)

/* A refined cell's border, from corner a to corner b (pixel coordinates, a
 * border of one fine cell), given a skirt just outside it (ox, oy: the
 * outward axis). A pixel centre on the border is one of the corners, so
 * whichever of the fine cell and its skirt covers it shows that corner's ray
 * exactly, and the coarse cell beneath never shows there -- rounding in the
 * rasteriser's edge rules would otherwise hand some border pixels to it,
 * with the quadrant colours of a torn cell. Corners on one sheet share one
 * quad; across a tear each corner gets the sliver on its side of the
 * half-way point, carrying its own ray (or its neighbour's where it missed
 * the portal). */
static void emit_skirt(const vob_scene_info *si, const vob_request *r, const float inv[16], const vob_hit *ha,
                       const vob_hit *hb, float ax, float ay, float bx, float by, float ox, float oy, mesh *m)
{
    const float dx = ox * SKIRT_PX, dy = oy * SKIRT_PX;
    if (ha->status != VOB_OUTSIDE && same_sheet(si, ha, hb)) {
        const float px[4] = { ax, bx, bx + dx, ax + dx }, py[4] = { ay, by, by + dy, ay + dy };
        const vob_hit *own[4] = { ha, hb, hb, ha };
        vob_vertex v[4];
        for (int k = 0; k < 4; k++) {
            float d[3];
            vob__direction(r, inv, px[k], py[k], d);
            vertex_of(r, own[k], d, &v[k]);
        }
        mesh_quad(m, PART_FINE, v, px, py);
        return;
    }
    float mx = (ax + bx) * 0.5f, my = (ay + by) * 0.5f;
    const float end[2][2] = { { ax, ay }, { bx, by } };
    const vob_hit *h[2] = { ha, hb };
    for (int e = 0; e < 2; e++) {
        const vob_hit *own = h[e]->status == VOB_OUTSIDE ? h[1 - e] : h[e];
        if (own->status == VOB_OUTSIDE) continue;
        float px[4] = { end[e][0], mx, mx + dx, end[e][0] + dx };
        float py[4] = { end[e][1], my, my + dy, end[e][1] + dy };
        emit_flat(r, inv, own, px, py, m, PART_FINE);
    }
}

/* The casts each tile of a request may spend, its grid's included. */
static uint64_t tile_budget(const vob_request *r)
{
    uint32_t n = vob_tile_count(r), all = r->max_rays ? CORE_MIN(r->max_rays, VOB_MAX_RAYS) : VOB_MAX_RAYS;
    return n ? CORE_MAX(all / n, 1u) : all;
}

/* Which torn cells are traced again at one ray per pixel: in row-major
 * order while the tile's casts allow, each refinement costing its new paths
 * at the mean casts of the tile's grid paths so far. */
static void choose_refined(const vob_request *r, vob_tile *t, const cell_kind kinds[VOB_TILE][VOB_TILE],
                           bool refined[VOB_TILE][VOB_TILE])
{
    uint32_t s = r->spacing ? r->spacing : 1;
    uint64_t budget = tile_budget(r), spent = t->rays;
    double per_path = t->paths ? (double)t->rays / (double)t->paths : 1.0;
    uint64_t cost = (uint64_t)ceil(per_path * (double)((s + 1) * (s + 1) - 4));
    memset(refined, 0, sizeof(bool) * VOB_TILE * VOB_TILE);
    for (uint32_t j = 0; j + 1 < t->nj; j++)
        for (uint32_t i = 0; i + 1 < t->ni; i++) {
            if (s == 1 || kinds[j][i] != CELL_TORN) continue;
            if (spent + cost > budget) {
                t->coarsened_cells++;
                continue;
            }
            refined[j][i] = true;
            spent += cost;
        }
}

/* The tile's rays at one per pixel, traced once each: a ray on the border
 * of two refined cells serves both, a grid corner is the grid's own. */
typedef struct fine_grid {
    uint32_t fw, fh, s;           /* (ni - 1) s + 1 by (nj - 1) s + 1 rays, s pixels per grid cell */
    vob_hit *hits;
    uint8_t *traced;
} fine_grid;

static const vob_hit *fine_at(const vob_ctx *c, const vob_request *r, const float inv[16], vob_tile *t,
                              fine_grid *f, uint32_t a, uint32_t b)
{
    if (a % f->s == 0 && b % f->s == 0) return &t->hits[(b / f->s) * (VOB_TILE + 1) + a / f->s];
    if (!f->hits) {
        f->hits = core_malloc((size_t)f->fw * f->fh * sizeof *f->hits);
        f->traced = core_calloc((size_t)f->fw * f->fh, 1);
    }
    size_t k = (size_t)b * f->fw + a;
    if (!f->traced[k]) {
        float x = (float)r->x0 + 0.5f + (float)(t->i0 * f->s + a), y = (float)r->y0 + 0.5f + (float)(t->j0 * f->s + b);
        vob__trace_at(c, r, inv, x, y, &f->hits[k], &t->rays);
        f->traced[k] = 1;
        t->paths++;
    }
    return &f->hits[k];
}

void vob__tile_mesh(const vob_ctx *c, const vob_request *r, const float inv[16], vob_tile *t)
{
    vob_scene_info si = { .scene = c->scene, .tri_object = c->scene->tri_object };
    uint32_t s = r->spacing ? r->spacing : 1;
    mesh m = { 0 };
    m.ex0 = (float)r->x0 + 0.5f + (float)(t->i0 * s);
    m.ex1 = m.ex0 + (float)((t->ni - 1) * s);
    m.ey0 = (float)r->y0 + 0.5f + (float)(t->j0 * s);
    m.ey1 = m.ey0 + (float)((t->nj - 1) * s);
    // Torn cells again at one ray per pixel.
    fine_grid fg = { .fw = (t->ni - 1) * s + 1, .fh = (t->nj - 1) * s + 1, .s = s };
    const uint32_t w = VOB_TILE + 1;
    cell_kind kinds[VOB_TILE][VOB_TILE];
    bool refined[VOB_TILE][VOB_TILE];
    for (uint32_t j = 0; j + 1 < t->nj; j++)
        for (uint32_t i = 0; i + 1 < t->ni; i++) {
            const vob_hit *q[4] = { &t->hits[j * w + i], &t->hits[j * w + i + 1], &t->hits[(j + 1) * w + i + 1],
                                    &t->hits[(j + 1) * w + i] };
            kinds[j][i] = classify(&si, q);
        }
    choose_refined(r, t, kinds, refined);
    for (uint32_t j = 0; j + 1 < t->nj; j++)
        for (uint32_t i = 0; i + 1 < t->ni; i++) {
            const vob_hit *q[4] = { &t->hits[j * w + i], &t->hits[j * w + i + 1], &t->hits[(j + 1) * w + i + 1],
                                    &t->hits[(j + 1) * w + i] };
            float x = (float)r->x0 + 0.5f + (float)((t->i0 + i) * s);
            float y = (float)r->y0 + 0.5f + (float)((t->j0 + j) * s);
            cell_kind kind = kinds[j][i];
            if (kind == CELL_EMPTY) continue; // wholly outside the portal
            t->cells++;
            if (kind == CELL_TORN) t->torn_cells++;
            bool refine = refined[j][i];
            // A layer added on top (glass's reflection) must not hold a refined
            // cell twice: there the coarse version is left out.
            if (!(refine && r->layer == VOB_LAYER_REFLECTION))
                emit_cell(r, inv, q, kind, x, y, (float)s, &m, PART_COARSE);
            if (!refine) continue;
            t->refined_cells++;
            for (uint32_t b = 0; b < s; b++)
                for (uint32_t a = 0; a < s; a++) {
                    uint32_t fa = i * s + a, fb = j * s + b;
                    const vob_hit *sq[4] = { fine_at(c, r, inv, t, &fg, fa, fb), fine_at(c, r, inv, t, &fg, fa + 1, fb),
                                             fine_at(c, r, inv, t, &fg, fa + 1, fb + 1),
                                             fine_at(c, r, inv, t, &fg, fa, fb + 1) };
                    float fx = x + (float)a, fy = y + (float)b;
                    emit_cell(r, inv, sq, classify(&si, sq), fx, fy, 1.0f, &m, PART_FINE);
                    // The main layer's refined cell lies over its coarse one:
                    // skirts round its border (an added layer has no coarse
                    // cell beneath, and must not cover a pixel twice). A side
                    // shared with another refined cell of the tile needs none:
                    // the two fine meshes meet there vertex for vertex, so the
                    // rasteriser gives each border pixel to one of them.
                    if (r->layer == VOB_LAYER_REFLECTION) continue;
                    if (a == 0 && !(i > 0 && refined[j][i - 1]))
                        emit_skirt(&si, r, inv, sq[0], sq[3], fx, fy, fx, fy + 1, -1, 0, &m);
                    if (a + 1 == s && !(i + 2 < t->ni && refined[j][i + 1]))
                        emit_skirt(&si, r, inv, sq[1], sq[2], fx + 1, fy, fx + 1, fy + 1, 1, 0, &m);
                    if (b == 0 && !(j > 0 && refined[j - 1][i]))
                        emit_skirt(&si, r, inv, sq[0], sq[1], fx, fy, fx + 1, fy, 0, -1, &m);
                    if (b + 1 == s && !(j + 2 < t->nj && refined[j + 1][i]))
                        emit_skirt(&si, r, inv, sq[3], sq[2], fx, fy + 1, fx + 1, fy + 1, 0, 1, &m);
                }
        }
    core_free(fg.hits);
    core_free(fg.traced);
    // The vertices on the tile's border first (assembly looks for them in
    // the other tiles), then one index array: the coarse triangles, then the
    // fine ones over them.
    uint32_t *order = core_malloc((m.count ? m.count : 1) * sizeof *order);
    t->vertices = core_malloc((m.count ? m.count : 1) * sizeof *t->vertices);
    t->vertex_count = (uint32_t)m.count;
    t->edge_vertices = 0;
    uint32_t next = 0;
    for (int pass = 0; pass < 2; pass++)
        for (size_t k = 0; k < m.count; k++)
            if (m.edge[k] == !pass) {
                order[k] = next++;
                t->vertices[order[k]] = m.v[k];
                t->edge_vertices += !pass;
            }
    size_t nc = m.icount[PART_COARSE], nf = m.icount[PART_FINE];
    t->indices = core_malloc((nc + nf ? nc + nf : 1) * sizeof *t->indices);
    for (size_t k = 0; k < nc; k++) t->indices[k] = order[m.idx[PART_COARSE][k]];
    for (size_t k = 0; k < nf; k++) t->indices[nc + k] = order[m.idx[PART_FINE][k]];
    t->coarse_count = (uint32_t)nc;
    t->fine_count = (uint32_t)nf;
    core_free(order);
    mesh_free(&m);
}

void vob_tile_release(vob_tile *t)
{
    core_free(t->vertices);
    core_free(t->indices);
    t->vertices = NULL;
    t->indices = NULL;
    t->vertex_count = t->edge_vertices = t->coarse_count = t->fine_count = 0;
}

typedef struct vertex_claim {
    float dist2;            /* squared distance of the winning hit to the vertex; < 0: unclaimed */
    const vob_hit *hit;
} vertex_claim;

static void assemble_paper(const vob_ctx *c, const vob_request *r, const vob_hit *grid, uint32_t n, mesh *m)
{
    const scn_scene *s = c->scene;
    vertex_claim *claim = core_malloc((s->vertex_count ? s->vertex_count : 1) * sizeof *claim);
    for (uint32_t i = 0; i < s->vertex_count; i++) claim[i].dist2 = -1;
    uint8_t *reached = core_calloc(s->tri_count ? s->tri_count : 1, 1);
    for (uint32_t i = 0; i < n; i++) {
        const vob_hit *h = &grid[i];
        if (h->status != VOB_SURFACE) continue;
        // The nearest vertex of the hit triangle; the closest hit wins.
        float b[3] = { 1.0f - h->bary[0] - h->bary[1], h->bary[0], h->bary[1] };
        int k = b[0] >= b[1] && b[0] >= b[2] ? 0 : b[1] >= b[2] ? 1 : 2;
        uint32_t v = s->indices[h->tri * 3 + k];
        vec3 p;
        glm_vec3_copy((float *)s->vertices[v].pos, p);
        int32_t mover = s->objects[s->tri_object[h->tri]].mover;
        if (mover >= 0) glm_mat4_mulv3((vec4 *)c->pose->matrix[mover], p, 1.0f, p);
        float d2 = glm_vec3_distance2(p, (float *)h->pos);
        if (claim[v].dist2 < 0 || d2 < claim[v].dist2) {
            claim[v].dist2 = d2;
            claim[v].hit = h;
        }
        reached[h->tri] = 1;
    }
    // Triangles of every object the rays reached, drawn where all three vertices have a place.
    uint8_t *obj_hit = core_calloc(s->object_count ? s->object_count : 1, 1);
    for (uint32_t t = 0; t < s->tri_count; t++)
        if (reached[t]) obj_hit[s->tri_object[t]] = 1;
    for (uint32_t t = 0; t < s->tri_count; t++) {
        if (!obj_hit[s->tri_object[t]]) continue;
        const uint32_t *ix = &s->indices[t * 3];
        if (claim[ix[0]].dist2 < 0 || claim[ix[1]].dist2 < 0 || claim[ix[2]].dist2 < 0) continue;
        int32_t mover = s->objects[s->tri_object[t]].mover;
        vob_vertex v[3];
        for (int k = 0; k < 3; k++) {
            const vob_hit *h = claim[ix[k]].hit;
            const scn_vertex *sv = &s->vertices[ix[k]];
            vertex_of(r, h, h->dir, &v[k]);
            // The real vertex, not the hit: the paper moves the mesh vertex.
            glm_vec3_copy((float *)sv->pos, v[k].rpos);
            glm_vec3_copy((float *)sv->normal, v[k].normal);
            if (mover >= 0) {
                glm_mat4_mulv3((vec4 *)c->pose->matrix[mover], v[k].rpos, 1.0f, v[k].rpos);
                glm_mat4_mulv3((vec4 *)c->pose->matrix[mover], v[k].normal, 0.0f, v[k].normal);
            }
            memcpy(v[k].uv, sv->uv, sizeof v[k].uv);
            v[k].material = s->tri_material[t];
        }
        mesh_tri(m, PART_COARSE, mesh_vertex(m, &v[0]), mesh_vertex(m, &v[1]), mesh_vertex(m, &v[2]));
    }
    core_free(obj_hit);
    core_free(reached);
    core_free(claim);
}

vob_result *vob_assemble(const vob_ctx *c, const vob_request *r, const vob_tile *tiles, uint32_t tile_count)
{
    uint64_t t0 = core_time_ns();
    uint32_t nx, ny;
    vob_grid_size(r, &nx, &ny);
    vob_result *res = core_calloc(1, sizeof *res);
    res->request = r->id;
    res->window = r->window;
    res->pose_version = r->pose_version;
    res->req = *r;
    res->grid_rays = nx * ny;
    for (uint32_t t = 0; t < tile_count; t++) {
        const vob_tile *tile = &tiles[t];
        CORE_ASSERT(tile->index == t);
        res->rays += tile->rays;
        res->paths += tile->paths;
        res->cells += tile->cells;
        res->torn_cells += tile->torn_cells;
        res->refined_cells += tile->refined_cells;
        res->coarsened_cells += tile->coarsened_cells;
    }
    if (r->method == VOB_PAPER) {
        // All distinct grid rays (tiles share their last row and column).
        vob_hit *grid = core_malloc((size_t)nx * ny * sizeof *grid);
        for (uint32_t t = 0; t < tile_count; t++) {
            const vob_tile *tile = &tiles[t];
            for (uint32_t j = 0; j < tile->nj; j++)
                for (uint32_t i = 0; i < tile->ni; i++)
                    grid[(tile->j0 + j) * nx + tile->i0 + i] = tile->hits[j * (VOB_TILE + 1) + i];
        }
        mesh m = { 0 };
        assemble_paper(c, r, grid, tile_count ? nx * ny : 0, &m);
        core_free(grid);
        res->vertices = m.v;
        res->vertex_count = (uint32_t)m.count;
        res->indices = m.idx[PART_COARSE];
        res->index_count = (uint32_t)m.icount[PART_COARSE];
        m.v = NULL;
        m.idx[PART_COARSE] = NULL;
        mesh_free(&m);
    } else {
        // All the tiles' vertices in one array. A ray on the border between
        // two tiles is traced by both, bit for bit alike: the vertices on a
        // tile's border are stored once (the rest are its own). Then every
        // coarse piece, then the fine ones drawn over them.
        size_t ni = 0, nv = 0, ne = 0;
        uint32_t *base = core_malloc((tile_count ? tile_count : 1) * sizeof *base);
        for (uint32_t t = 0; t < tile_count; t++) {
            ni += tiles[t].coarse_count + tiles[t].fine_count;
            base[t] = (uint32_t)nv;
            nv += tiles[t].vertex_count;
            ne += tiles[t].edge_vertices;
        }
        mesh m = { 0 };
        mesh_reserve(&m, ne);
        m.v = core_grow(m.v, sizeof *m.v, nv ? nv : 1, &m.cap);
        uint32_t *remap = core_malloc((nv ? nv : 1) * sizeof *remap);
        for (uint32_t t = 0; t < tile_count; t++) {
            const vob_tile *tile = &tiles[t];
            for (uint32_t k = 0; k < tile->edge_vertices; k++) remap[base[t] + k] = mesh_vertex(&m, &tile->vertices[k]);
        }
        for (uint32_t t = 0; t < tile_count; t++) {
            const vob_tile *tile = &tiles[t];
            uint32_t own = tile->vertex_count - tile->edge_vertices;
            if (own) memcpy(m.v + m.count, tile->vertices + tile->edge_vertices, own * sizeof *m.v);
            for (uint32_t k = 0; k < own; k++) remap[base[t] + tile->edge_vertices + k] = (uint32_t)(m.count + k);
            m.count += own;
        }
        res->indices = core_malloc((ni ? ni : 1) * sizeof *res->indices);
        for (int pass = 0; pass < 2; pass++)
            for (uint32_t t = 0; t < tile_count; t++) {
                const vob_tile *tile = &tiles[t];
                uint32_t from = pass ? tile->coarse_count : 0;
                uint32_t n = pass ? tile->fine_count : tile->coarse_count;
                for (uint32_t k = 0; k < n; k++)
                    res->indices[res->index_count++] = remap[base[t] + tile->indices[from + k]];
            }
        core_free(base);
        core_free(remap);
        res->vertices = m.v;
        res->vertex_count = (uint32_t)m.count;
        m.v = NULL;
        mesh_free(&m);
    }
    res->assemble_ms = (double)(core_time_ns() - t0) * 1e-6;
    return res;
}
