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
 * and no triangle is stretched across a discontinuity. Torn cells, and cells
 * whose texture is minified (more than a texel per pixel, where a grid of
 * interpolated rays would alias differently from rays at every pixel), are
 * traced again at one ray per pixel (vob__tile_mesh).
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
    core_free(r);
}

typedef struct mesh {
    vob_vertex *v;
    size_t count, cap;
} mesh;

static void emit(mesh *m, const vob_vertex *v)
{
    m->v = core_grow(m->v, sizeof *m->v, m->count + 1, &m->cap);
    m->v[m->count++] = *v;
}

static bool finite3(const float *v) { return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]); }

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

static bool vertex_ok(const vob_vertex *v)
{
    return finite3(v->vpos) && finite3(v->rpos) && finite3(v->normal) && isfinite(v->uv[0]) &&
           isfinite(v->uv[1]) && finite3(v->to_viewer) && finite3(v->weight) && finite3(v->add);
}

static void emit_tri(mesh *m, const vob_vertex *a, const vob_vertex *b, const vob_vertex *c)
{
    // Every virtual vertex is finite: a triangle with any that is not is dropped.
    if (!vertex_ok(a) || !vertex_ok(b) || !vertex_ok(c)) return;
    emit(m, a);
    emit(m, b);
    emit(m, c);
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

/* Whether a continuous cell of s pixels spans more than one texel per pixel
 * of its receiver's texture. */
static bool minified(const vob_scene_info *si, const vob_hit *const q[4], float s)
{
    if (q[0]->status != VOB_SURFACE) return false;
    const scn_material *m = &si->scene->materials[q[0]->material];
    if (m->texture < 0) return false;
    float texels = (float)si->scene->texarray.size, span = 0;
    for (int a = 0; a < 4; a++)
        for (int b = a + 1; b < 4; b++)
            span = fmaxf(span, fmaxf(fabsf(q[a]->uv[0] - q[b]->uv[0]), fabsf(q[a]->uv[1] - q[b]->uv[1])));
    return span * texels > s * 1.5f; // the diagonal is 1.4 s pixels
}

typedef enum cell_kind { CELL_EMPTY, CELL_SMOOTH, CELL_MINIFIED, CELL_TORN } cell_kind;

/* A cell, corners counter-clockwise on screen: q[0] at (x, y), q[1] at
 * (x + s, y), q[2] at (x + s, y + s), q[3] at (x, y + s). */
static cell_kind classify(const vob_scene_info *si, const vob_hit *const q[4], float s)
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
    return minified(si, q, s) ? CELL_MINIFIED : CELL_SMOOTH;
}

/* Two triangles whose vertices are the four rays. */
static void emit_smooth(const vob_request *r, const vob_hit *const q[4], mesh *m)
{
    vob_vertex v[4];
    for (int k = 0; k < 4; k++) vertex_of(r, q[k], q[k]->dir, &v[k]);
    emit_tri(m, &v[0], &v[1], &v[2]);
    emit_tri(m, &v[0], &v[2], &v[3]);
}

/* Four quadrants, each of one ray: its corner's, or the nearest that met the portal. */
static void emit_quadrants(const vob_request *r, const float inv[16], const vob_hit *const q[4], float x, float y,
                           float s, mesh *m)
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
        vob_vertex v[4];
        for (int e = 0; e < 4; e++) {
            float d[3];
            vob__direction(r, inv, qx[e], qy[e], d);
            vertex_of(r, own, d, &v[e]);
        }
        emit_tri(m, &v[0], &v[1], &v[2]);
        emit_tri(m, &v[0], &v[2], &v[3]);
    }
}

static void emit_cell(const vob_request *r, const float inv[16], const vob_hit *const q[4], cell_kind kind, float x,
                      float y, float s, mesh *m)
{
    if (kind == CELL_TORN) emit_quadrants(r, inv, q, x, y, s, m);
    else if (kind != CELL_EMPTY) emit_smooth(r, q, m);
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
        emit_tri(m, &v[0], &v[1], &v[2]);
        emit_tri(m, &v[0], &v[2], &v[3]);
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
        vob_vertex v[4];
        for (int k = 0; k < 4; k++) {
            float d[3];
            vob__direction(r, inv, px[k], py[k], d);
            vertex_of(r, own, d, &v[k]);
        }
        emit_tri(m, &v[0], &v[1], &v[2]);
        emit_tri(m, &v[0], &v[2], &v[3]);
    }
}

void vob__tile_mesh(const vob_ctx *c, const vob_request *r, const float inv[16], vob_tile *t)
{
    vob_scene_info si = { .scene = c->scene, .tri_object = c->scene->tri_object };
    uint32_t s = r->spacing ? r->spacing : 1;
    mesh coarse = { 0 }, fine = { 0 };
    // A torn cell again at one ray per pixel: (s + 1)^2 rays, its corners reused.
    vob_hit *sub = s > 1 ? core_malloc((size_t)(s + 1) * (s + 1) * sizeof *sub) : NULL;
    const uint32_t w = VOB_TILE + 1;
    cell_kind kinds[VOB_TILE][VOB_TILE];
    bool refined[VOB_TILE][VOB_TILE];
    for (uint32_t j = 0; j + 1 < t->nj; j++)
        for (uint32_t i = 0; i + 1 < t->ni; i++) {
            const vob_hit *q[4] = { &t->hits[j * w + i], &t->hits[j * w + i + 1], &t->hits[(j + 1) * w + i + 1],
                                    &t->hits[(j + 1) * w + i] };
            kinds[j][i] = classify(&si, q, (float)s);
            refined[j][i] = sub && (kinds[j][i] == CELL_TORN || kinds[j][i] == CELL_MINIFIED);
        }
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
            if (!(refine && r->layer == VOB_LAYER_REFLECTION)) emit_cell(r, inv, q, kind, x, y, (float)s, &coarse);
            if (!refine) continue;
            for (uint32_t b = 0; b <= s; b++)
                for (uint32_t a = 0; a <= s; a++) {
                    vob_hit *h = &sub[b * (s + 1) + a];
                    if ((a == 0 || a == s) && (b == 0 || b == s)) {
                        *h = *q[a == 0 ? (b == 0 ? 0 : 3) : (b == 0 ? 1 : 2)];
                    } else {
                        vob__trace_at(c, r, inv, x + (float)a, y + (float)b, h, &t->rays);
                    }
                }
            for (uint32_t b = 0; b < s; b++)
                for (uint32_t a = 0; a < s; a++) {
                    const vob_hit *sq[4] = { &sub[b * (s + 1) + a], &sub[b * (s + 1) + a + 1],
                                             &sub[(b + 1) * (s + 1) + a + 1], &sub[(b + 1) * (s + 1) + a] };
                    float fx = x + (float)a, fy = y + (float)b;
                    emit_cell(r, inv, sq, classify(&si, sq, 1.0f), fx, fy, 1.0f, &fine);
                    // The main layer's refined cell lies over its coarse one:
                    // skirts round its border (an added layer has no coarse
                    // cell beneath, and must not cover a pixel twice). A side
                    // shared with another refined cell of the tile needs none:
                    // the two fine meshes meet there vertex for vertex, so the
                    // rasteriser gives each border pixel to one of them.
                    if (r->layer == VOB_LAYER_REFLECTION) continue;
                    if (a == 0 && !(i > 0 && refined[j][i - 1]))
                        emit_skirt(&si, r, inv, sq[0], sq[3], fx, fy, fx, fy + 1, -1, 0, &fine);
                    if (a + 1 == s && !(i + 2 < t->ni && refined[j][i + 1]))
                        emit_skirt(&si, r, inv, sq[1], sq[2], fx + 1, fy, fx + 1, fy + 1, 1, 0, &fine);
                    if (b == 0 && !(j > 0 && refined[j - 1][i]))
                        emit_skirt(&si, r, inv, sq[0], sq[1], fx, fy, fx + 1, fy, 0, -1, &fine);
                    if (b + 1 == s && !(j + 2 < t->nj && refined[j + 1][i]))
                        emit_skirt(&si, r, inv, sq[3], sq[2], fx, fy + 1, fx + 1, fy + 1, 0, 1, &fine);
                }
        }
    core_free(sub);
    t->coarse = coarse.v;
    t->coarse_count = (uint32_t)coarse.count;
    t->fine = fine.v;
    t->fine_count = (uint32_t)fine.count;
}

void vob_tile_release(vob_tile *t)
{
    core_free(t->coarse);
    core_free(t->fine);
    t->coarse = t->fine = NULL;
    t->coarse_count = t->fine_count = 0;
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
        emit_tri(m, &v[0], &v[1], &v[2]);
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
    mesh m = { 0 };
    if (r->method == VOB_PAPER) {
        // All distinct grid rays (tiles share their last row and column).
        vob_hit *grid = core_malloc((size_t)nx * ny * sizeof *grid);
        for (uint32_t t = 0; t < tile_count; t++) {
            const vob_tile *tile = &tiles[t];
            CORE_ASSERT(tile->index == t);
            res->rays += tile->rays;
            for (uint32_t j = 0; j < tile->nj; j++)
                for (uint32_t i = 0; i < tile->ni; i++)
                    grid[(tile->j0 + j) * nx + tile->i0 + i] = tile->hits[j * (VOB_TILE + 1) + i];
        }
        assemble_paper(c, r, grid, tile_count ? nx * ny : 0, &m);
        core_free(grid);
    } else {
        // Every coarse piece first, then the fine ones drawn over them.
        size_t total = 0;
        for (uint32_t t = 0; t < tile_count; t++) total += tiles[t].coarse_count + tiles[t].fine_count;
        m.v = core_malloc((total ? total : 1) * sizeof *m.v);
        for (int pass = 0; pass < 2; pass++)
            for (uint32_t t = 0; t < tile_count; t++) {
                const vob_tile *tile = &tiles[t];
                CORE_ASSERT(tile->index == t);
                const vob_vertex *v = pass ? tile->fine : tile->coarse;
                uint32_t n = pass ? tile->fine_count : tile->coarse_count;
                if (n) memcpy(m.v + m.count, v, n * sizeof *v);
                m.count += n;
                if (!pass) {
                    res->rays += tile->rays;
                    res->cells += tile->cells;
                    res->torn_cells += tile->torn_cells;
                }
            }
    }
    res->vertices = m.v;
    res->vertex_count = (uint32_t)m.count;
    res->assemble_ms = (double)(core_time_ns() - t0) * 1e-6;
    return res;
}
