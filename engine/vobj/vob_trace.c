/* vob_trace: eye rays through a portal, on to the surfaces they reach; a
 * tile's lattice, then the rays of the cells it refines. Rays in, hits out:
 * meshing (vob_mesh.c) never calls back here. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "trc.h"
#include "vob.h"
#include "vob_local.h"
#include "shd.h"

#define BACKGROUND_DISTANCE 1000.0f /* metres beyond the last surface: a vertex for "the sky" */

uint32_t *vob_tri_portals(const scn_scene *s)
{
    uint32_t *tp = core_calloc(s->tri_count ? s->tri_count : 1, sizeof *tp);
    for (uint32_t p = 0; p < s->portal_count; p++) {
        const scn_portal *po = &s->portals[p];
        for (uint32_t i = 0; i < po->index_count / 3; i++) tp[s->draw_tri[po->first_index / 3 + i]] = p + 1;
    }
    return tp;
}

void vob_grid_size(const vob_request *r, uint32_t *nx, uint32_t *ny)
{
    uint32_t s = r->spacing ? r->spacing : 1;
    uint32_t w = (uint32_t)(r->x1 - r->x0), h = (uint32_t)(r->y1 - r->y0);
    *nx = (w + s - 1) / s + 1;
    *ny = (h + s - 1) / s + 1;
}

int vob_request_check(const scn_scene *s, const vob_request *r, char *err, size_t err_size)
{
#define BAD(...) do { snprintf(err, err_size, __VA_ARGS__); return CORE_EINVAL; } while (0)
    if (r->width == 0 || r->height == 0 || r->width > 65536 || r->height > 65536)
        BAD("request %llu: target %ux%u", (unsigned long long)r->id, r->width, r->height);
    if (r->x0 < 0 || r->y0 < 0 || r->x1 <= r->x0 || r->y1 <= r->y0 || (uint32_t)r->x1 > r->width ||
        (uint32_t)r->y1 > r->height)
        BAD("request %llu: window %d,%d..%d,%d is empty or outside the %ux%u target", (unsigned long long)r->id, r->x0,
            r->y0, r->x1, r->y1, r->width, r->height);
    if (r->x1 - r->x0 > VOB_MAX_WINDOW || r->y1 - r->y0 > VOB_MAX_WINDOW)
        BAD("request %llu: window %dx%d (at most %d pixels a side)", (unsigned long long)r->id, r->x1 - r->x0,
            r->y1 - r->y0, VOB_MAX_WINDOW);
    if (r->portal >= s->portal_count)
        BAD("request %llu: portal %u of %u", (unsigned long long)r->id, r->portal, s->portal_count);
    if (!core_finite_n(r->eye, 3) || !core_finite_n(r->viewproj, 16) || !core_finite_n(r->clip_plane, 4))
        BAD("request %llu: eye, view-projection or clip plane not finite", (unsigned long long)r->id);
    if (r->spacing < 1 || r->spacing > VOB_MAX_SPACING)
        BAD("request %llu: spacing %u (1..%d)", (unsigned long long)r->id, r->spacing, VOB_MAX_SPACING);
    if (!(r->tolerance >= 0 && r->tolerance <= VOB_MAX_TOLERANCE))
        BAD("request %llu: tolerance %g (0..%g pixels)", (unsigned long long)r->id, (double)r->tolerance,
            (double)VOB_MAX_TOLERANCE);
    if (r->max_rays > VOB_MAX_RAYS)
        BAD("request %llu: max_rays %u (at most %u)", (unsigned long long)r->id, r->max_rays, VOB_MAX_RAYS);
    if (r->depth < 0 || r->depth > SCN_MAX_DEPTH)
        BAD("request %llu: depth %d (0..%d)", (unsigned long long)r->id, r->depth, SCN_MAX_DEPTH);
    if ((unsigned)r->method > VOB_PAPER || (unsigned)r->layer > VOB_LAYER_REFLECTION)
        BAD("request %llu: method %d, layer %d", (unsigned long long)r->id, (int)r->method, (int)r->layer);
    uint32_t nx, ny;
    vob_grid_size(r, &nx, &ny);
    if ((uint64_t)nx * ny > VOB_MAX_GRID)
        BAD("request %llu: %ux%u grid rays (at most %u)", (unsigned long long)r->id, nx, ny, VOB_MAX_GRID);
    mat4 vp, inv;
    memcpy(vp, r->viewproj, sizeof vp);
    glm_mat4_inv(vp, inv);
    if (!core_finite_n((const float *)inv, 16) || fabsf(glm_mat4_det(vp)) < 1e-30f)
        BAD("request %llu: the view-projection has no inverse", (unsigned long long)r->id);
    return CORE_OK;
#undef BAD
}

uint32_t vob_tile_count(const vob_request *r)
{
    uint32_t nx, ny;
    vob_grid_size(r, &nx, &ny);
    if (nx < 2 || ny < 2) return 0;
    return ((nx - 1 + VOB_TILE - 1) / VOB_TILE) * ((ny - 1 + VOB_TILE - 1) / VOB_TILE);
}

static uint32_t hash_u32(uint32_t h, uint32_t v)
{
    for (int i = 0; i < 4; i++) h = (h ^ ((v >> (8 * i)) & 0xff)) * 16777619u;
    return h;
}

/* The ray of pixel position (px, py) from the request's eye: its direction,
 * where it may start (beyond the node's clip plane) and where the near plane
 * cuts it. */
static void primary(const vob_request *r, const mat4 inv, float px, float py, float dir[3], float *tmin,
                    float *tnear)
{
    float x = 2.0f * px / (float)r->width - 1.0f, y = 2.0f * py / (float)r->height - 1.0f;
    vec4 pn = { x, y, 1.0f, 1.0f }, wn; // reversed depth: z = 1 is the near plane
    glm_mat4_mulv((vec4 *)inv, pn, wn);
    vec3 p = { wn[0] / wn[3], wn[1] / wn[3], wn[2] / wn[3] };
    glm_vec3_sub(p, (float *)r->eye, dir);
    float tn = glm_vec3_norm(dir);
    glm_vec3_scale(dir, 1.0f / tn, dir);
    *tnear = tn;
    float t = 0;
    const float *cp = r->clip_plane;
    if (cp[0] != 0 || cp[1] != 0 || cp[2] != 0) {
        float d0 = core_plane_dist(cp, r->eye), dn = cp[0] * dir[0] + cp[1] * dir[1] + cp[2] * dir[2];
        if (d0 < 0 && dn > 0) t = fmaxf(t, -d0 / dn + TRC_EPS);
    }
    *tmin = t;
}

/* Barycentrics (of vertices 1 and 2) of point p on triangle tri at the pose. */
static void receiver_bary(const vob_ctx *c, uint32_t tri, const float p[3], float out[2])
{
    const scn_scene *s = c->scene;
    const uint32_t *ix = &s->indices[tri * 3];
    int32_t mover = s->objects[s->tri_object[tri]].mover;
    vec3 v[3];
    for (int k = 0; k < 3; k++) {
        glm_vec3_copy((float *)s->vertices[ix[k]].pos, v[k]);
        if (mover >= 0) glm_mat4_mulv3((vec4 *)c->pose->matrix[mover], v[k], 1.0f, v[k]);
    }
    vec3 e1, e2, q, n;
    glm_vec3_sub(v[1], v[0], e1);
    glm_vec3_sub(v[2], v[0], e2);
    glm_vec3_sub((float *)p, v[0], q);
    glm_vec3_cross(e1, e2, n);
    float nn = glm_vec3_dot(n, n);
    out[0] = out[1] = 0;
    if (nn > 0) {
        vec3 t1, t2;
        glm_vec3_cross(q, e2, t1);
        glm_vec3_cross(e1, q, t2);
        out[0] = glm_vec3_dot(t1, n) / nn;
        out[1] = glm_vec3_dot(t2, n) / nn;
    }
}

/* trc's lights without shadow rays, for the surfaces a path shades on its
 * way (later mirrors' own colour, glass's Fresnel branches): the piece that
 * holds the point. user: the vob_ctx, whose classification is the request's. */
static uint64_t piece_lights(const void *user, const trc_surface *sf)
{
    const vob_ctx *c = user;
    float b[2];
    receiver_bary(c, sf->tri, sf->pos, b);
    return vob_shadow_lights(c->shadow, sf->tri, b[0], b[1]);
}

/* One path. pieces: where the lights come from (NULL: shadow rays, as tc says). */
static void trace(const vob_ctx *c, const trc_ctx *tc, const vob_shadow *pieces, const vob_request *r,
                  const float dir0[3], float tmin, float tnear, vob_hit *out)
{
    memset(out, 0, sizeof *out);
    uint64_t rays0 = trc_thread_rays();
    out->lights = ~0ull;
    memcpy(out->dir, dir0, sizeof out->dir);
    out->weight[0] = out->weight[1] = out->weight[2] = 1.0f;
    const scn_scene *s = c->scene;
    trc_surface cur;
    float t0 = tmin;
    // The first surface must be the portal (ordinary surfaces nearer than the
    // near plane are clipped by the raster; the portal is depth-clamped).
    for (;;) {
        if (!trc_hit(tc, r->eye, dir0, t0, TRC_FAR, &cur)) {
            out->status = VOB_OUTSIDE;
            out->rays = (uint16_t)CORE_MIN(trc_thread_rays() - rays0, 65535u);
            return;
        }
        if (cur.t < tnear && s->materials[cur.material].kind == SCN_MAT_DIFFUSE) {
            t0 = cur.t + TRC_EPS;
            continue;
        }
        break;
    }
    if (c->tri_portal[cur.tri] != r->portal + 1) {
        out->status = VOB_OUTSIDE;
        out->rays = (uint16_t)CORE_MIN(trc_thread_rays() - rays0, 65535u);
        return;
    }
    float length = cur.t, d[3];
    memcpy(d, dir0, sizeof d);
    uint32_t sig = 2166136261u;
    int events = 0;
    for (;;) {
        const scn_material *m = &s->materials[cur.material];
        bool cut = m->kind != SCN_MAT_DIFFUSE && events >= r->depth;
        if (m->kind == SCN_MAT_DIFFUSE || cut) {
            if (cut) {
                // The depth limit shows the last portal's own share.
                for (int k = 0; k < 3; k++) out->weight[k] *= m->kind == SCN_MAT_MIRROR ? 1.0f - m->ks[k] : 0.0f;
            }
            out->status = VOB_SURFACE;
            float tv[3] = { -d[0], -d[1], -d[2] };
            if (!pieces) out->lights = trc_reaches(tc, &cur, tv);
            out->tri = cur.tri;
            out->material = cur.material;
            memcpy(out->pos, cur.pos, sizeof out->pos);
            memcpy(out->normal, cur.ns, sizeof out->normal);
            memcpy(out->uv, cur.uv, sizeof out->uv);
            break;
        }
        bool first = events == 0;
        trc_bounce b;
        if (m->kind == SCN_MAT_MIRROR) {
            // The portal's own share and Ks are blended by the raster's
            // resolve pass; later mirrors' are carried here.
            if (!first) {
                float own[3], tv[3] = { -d[0], -d[1], -d[2] };
                trc_shade(tc, &cur, tv, own);
                for (int k = 0; k < 3; k++) {
                    out->add[k] += out->weight[k] * (1 - m->ks[k]) * own[k];
                    out->weight[k] *= m->ks[k];
                }
            }
            trc_reflect(&cur, d, &b);
            sig = hash_u32(hash_u32(sig, c->tri_portal[cur.tri]), 1);
        } else if (first && r->layer == VOB_LAYER_REFLECTION) {
            trc_glass_reflect(tc, &cur, d, &b);
            // Past the critical angle the main layer carries the whole
            // reflection (trc_refract's total bounce, weight 1): this layer
            // adds nothing, or the portal would show it twice.
            float f = b.total ? 0.0f : b.fresnel;
            for (int k = 0; k < 3; k++) out->weight[k] *= f;
            sig = hash_u32(hash_u32(sig, c->tri_portal[cur.tri]), 2);
        } else {
            trc_refract(tc, &cur, d, &b);
            float branch = fmaxf(out->weight[0], fmaxf(out->weight[1], out->weight[2])) * b.fresnel;
            if (!b.total && r->lit && !first && events + 1 <= r->depth && branch >= tc->min_weight) {
                // Past the portal itself, glass's Fresnel reflection has no
                // sheet of its own: it is traced here and carried as colour.
                trc_bounce rb;
                trc_reflect(&cur, d, &rb);
                float rad[3];
                trc_radiance(tc, rb.org, rb.dir, 0, events + 1, branch, rad);
                for (int k = 0; k < 3; k++) out->add[k] += out->weight[k] * b.fresnel * rad[k];
            }
            if (!b.total) {
                float wt = r->lit ? 1.0f - b.fresnel : 1.0f;
                for (int k = 0; k < 3; k++) out->weight[k] *= wt * m->tf[k];
            }
            sig = hash_u32(hash_u32(sig, c->tri_portal[cur.tri]), b.total ? 3 : 4);
        }
        events++;
        memcpy(d, b.dir, sizeof d);
        if (!trc_hit(tc, b.org, d, 0, TRC_FAR, &cur)) {
            out->status = VOB_BACKGROUND;
            length += BACKGROUND_DISTANCE;
            out->material = s->material_count;
            break;
        }
        length += cur.t;
    }
    out->events = (uint8_t)events;
    out->rays = (uint16_t)CORE_MIN(trc_thread_rays() - rays0, 65535u);
    out->signature = sig;
    out->length = length;
    for (int k = 0; k < 3; k++) out->to_viewer[k] = -d[k];
    if (out->status == VOB_SURFACE) {
        receiver_bary(c, out->tri, out->pos, out->bary);
        if (pieces) out->lights = vob_shadow_lights(pieces, out->tri, out->bary[0], out->bary[1]);
    }
}

/* The request is copied into an aligned matrix before cglm sees it. */
void vob_request_inverse(const vob_request *r, float inv[16])
{
    mat4 vp, m;
    memcpy(vp, r->viewproj, sizeof vp);
    glm_mat4_inv(vp, m);
    memcpy(inv, m, sizeof m);
}

/* The classification a request's lights come from, or NULL for shadow rays. */
static const vob_shadow *pieces_for(const vob_ctx *c, const vob_request *r)
{
    if (!r->lit || !r->shadows || !r->shadow_version || !c->shadow) return NULL;
    return vob_shadow_version(c->shadow) == r->shadow_version ? c->shadow : NULL;
}

static trc_ctx trace_ctx(const vob_ctx *c, const vob_request *r)
{
    bool pieces = pieces_for(c, r) != NULL;
    return (trc_ctx){ .scene = c->scene, .rays = c->rays, .pose = c->pose, .lit = r->lit, .shadows = r->lit && r->shadows,
                      .max_depth = r->depth, .min_weight = VOB_MIN_WEIGHT, .lights = pieces ? piece_lights : NULL,
                      .lights_user = c };
}

void vob_trace_ray(const vob_ctx *c, const vob_request *r, float px, float py, vob_hit *out, uint64_t *rays)
{
    mat4 inv;
    vob_request_inverse(r, (float *)inv);
    float dir[3], tmin, tnear;
    primary(r, inv, px, py, dir, &tmin, &tnear);
    trc_ctx tc = trace_ctx(c, r);
    trace(c, &tc, pieces_for(c, r), r, dir, tmin, tnear, out);
    if (rays) *rays += out->rays;
}

/* A tile's tracing state: the request's constants, and the fine positions
 * traced so far (a ray on the border of two refined cells serves both). */
typedef struct tile_tracer {
    const vob_ctx *c;
    const vob_request *r;
    trc_ctx tc;
    const vob_shadow *pieces;
    mat4 inv;
    uint32_t s, fw, fh;           /* spacing; fine positions across and down */
    vob_tile *t;
    uint32_t *slot;               /* per fine position: its fine hit + 1, 0 untraced */
    size_t fine_cap;
} tile_tracer;

static void trace_at(tile_tracer *tt, float px, float py, vob_hit *out)
{
    float dir[3], tmin, tnear;
    primary(tt->r, tt->inv, px, py, dir, &tmin, &tnear);
    trace(tt->c, &tt->tc, tt->pieces, tt->r, dir, tmin, tnear, out);
    tt->t->rays += out->rays;
    tt->t->paths++;
}

/* The casts each tile of a request may spend, its lattice's included. */
static uint64_t tile_budget(const vob_request *r)
{
    uint32_t n = vob_tile_count(r), all = r->max_rays ? CORE_MIN(r->max_rays, VOB_MAX_RAYS) : VOB_MAX_RAYS;
    return n ? CORE_MAX(all / n, 1u) : all;
}

#define CELL(t, i, j) (&(t)->hits[(j) * (VOB_TILE + 1) + (i)])

/* Cells whose 2 x 2 parent's error, a quarter of it per halving, would
 * still exceed tau at their own size: density by error below the lattice. */
static void predicted_error(const vob_request *r, const vob_tile *t, const vob_cell_kind kinds[VOB_TILE][VOB_TILE],
                            const scn_scene *s, bool want[VOB_TILE][VOB_TILE])
{
    if (r->tolerance <= 0 || r->spacing < 2) return;
    for (uint32_t j = 0; j + 2 < t->nj; j += 2)
        for (uint32_t i = 0; i + 2 < t->ni; i += 2) {
            if (kinds[j][i] != VOB_CELL_SMOOTH || kinds[j][i + 1] != VOB_CELL_SMOOTH ||
                kinds[j + 1][i] != VOB_CELL_SMOOTH || kinds[j + 1][i + 1] != VOB_CELL_SMOOTH)
                continue;
            const vob_hit *q[4] = { CELL(t, i, j), CELL(t, i + 2, j), CELL(t, i + 2, j + 2), CELL(t, i, j + 2) };
            vob_fit f;
            // What the path carries asks for refinement only where halving a cell
            // leaves two pixels or more (supersampled targets, grown spacings):
            // at one or two pixels the colour's interpolation is finer than what
            // a refined cell's quadrants show.
            vob__fit(s, q, 2.0f * (float)r->spacing, r->lit, r->spacing >= 4, &f);
            float worst = 0;
            static const uint8_t mid[5][2] = { { 1, 0 }, { 0, 1 }, { 1, 1 }, { 2, 1 }, { 1, 2 } };
            for (int k = 0; k < 5; k++)
                worst = fmaxf(worst, vob__fit_error(s, &f, mid[k][0] * 0.5f, mid[k][1] * 0.5f,
                                                    CELL(t, i + mid[k][0], j + mid[k][1])));
            if (worst * 0.25f > r->tolerance)
                want[j][i] = want[j][i + 1] = want[j + 1][i] = want[j + 1][i + 1] = true;
        }
}

/* Which cells are traced again at one ray per pixel: the torn ones and
 * those the error asks for, in row-major order while the tile's casts
 * allow, each costing its new paths at the mean casts of the lattice's. */
static void choose_refined(const vob_ctx *c, const vob_request *r, vob_tile *t)
{
    uint32_t s = r->spacing;
    vob_cell_kind kinds[VOB_TILE][VOB_TILE];
    bool want[VOB_TILE][VOB_TILE] = { { false } };
    for (uint32_t j = 0; j + 1 < t->nj; j++)
        for (uint32_t i = 0; i + 1 < t->ni; i++) {
            const vob_hit *q[4] = { CELL(t, i, j), CELL(t, i + 1, j), CELL(t, i + 1, j + 1), CELL(t, i, j + 1) };
            kinds[j][i] = vob__classify(c->scene, q);
            t->cells += kinds[j][i] != VOB_CELL_EMPTY;
            t->torn_cells += kinds[j][i] == VOB_CELL_TORN;
            want[j][i] = kinds[j][i] == VOB_CELL_TORN;
        }
    predicted_error(r, t, kinds, c->scene, want);
    if (s == 1) return;
    uint64_t budget = tile_budget(r), spent = t->rays;
    double per_path = t->paths ? (double)t->rays / (double)t->paths : 1.0;
    uint64_t cost = (uint64_t)ceil(per_path * (double)((s + 1) * (s + 1) - 4));
    for (uint32_t j = 0; j + 1 < t->nj; j++)
        for (uint32_t i = 0; i + 1 < t->ni; i++) {
            if (!want[j][i]) continue;
            if (spent + cost > budget) {
                t->coarsened_cells++;
                continue;
            }
            t->refined |= 1ull << (j * VOB_TILE + i);
            t->refined_cells++;
            spent += cost;
        }
}

/* The ray at fine position (a, b), traced once. */
static void fine_ray(tile_tracer *tt, uint32_t a, uint32_t b)
{
    if (a % tt->s == 0 && b % tt->s == 0) return; // a lattice ray
    size_t k = (size_t)b * tt->fw + a;
    if (tt->slot[k]) return;
    vob_tile *t = tt->t;
    t->fine = core_grow(t->fine, sizeof *t->fine, t->fine_count + 1, &tt->fine_cap);
    vob_fine_hit *f = &t->fine[t->fine_count];
    f->a = (uint16_t)a;
    f->b = (uint16_t)b;
    float x = (float)tt->r->x0 + 0.5f + (float)(t->i0 * tt->s + a), y = (float)tt->r->y0 + 0.5f + (float)(t->j0 * tt->s + b);
    trace_at(tt, x, y, &f->hit);
    tt->slot[k] = ++t->fine_count;
}

static int fine_order(const void *x, const void *y)
{
    const vob_fine_hit *a = x, *b = y;
    uint32_t ka = (uint32_t)a->b << 16 | a->a, kb = (uint32_t)b->b << 16 | b->a;
    return ka < kb ? -1 : ka > kb;
}

void vob_trace_tile(const vob_ctx *c, const vob_request *r, uint32_t index, vob_tile *out)
{
    uint32_t nx, ny;
    vob_grid_size(r, &nx, &ny);
    uint32_t tx = (nx - 1 + VOB_TILE - 1) / VOB_TILE;
    memset(out, 0, offsetof(vob_tile, hits));
    out->fine = NULL;
    out->fine_count = 0;
    out->vertices = NULL;
    out->indices = NULL;
    out->vertex_count = out->edge_vertices = out->index_count = out->over_first = out->leaves = out->dropped = 0;
    out->request = r->id;
    out->index = index;
    out->i0 = (index % tx) * VOB_TILE;
    out->j0 = (index / tx) * VOB_TILE;
    out->ni = CORE_MIN((uint32_t)VOB_TILE + 1, nx - out->i0);
    out->nj = CORE_MIN((uint32_t)VOB_TILE + 1, ny - out->j0);
    tile_tracer tt = { .c = c, .r = r, .tc = trace_ctx(c, r), .pieces = pieces_for(c, r), .s = r->spacing, .t = out };
    vob_request_inverse(r, (float *)tt.inv);
    out->shadow_pieces = tt.pieces != NULL;
    for (uint32_t j = 0; j < out->nj; j++)
        for (uint32_t i = 0; i < out->ni; i++) {
            float px = (float)r->x0 + 0.5f + (float)((out->i0 + i) * tt.s);
            float py = (float)r->y0 + 0.5f + (float)((out->j0 + j) * tt.s);
            trace_at(&tt, px, py, CELL(out, i, j));
        }
    if (r->method != VOB_MIRAGE) return;
    choose_refined(c, r, out);
    if (!out->refined) return;
    tt.fw = (out->ni - 1) * tt.s + 1;
    tt.fh = (out->nj - 1) * tt.s + 1;
    tt.slot = core_calloc((size_t)tt.fw * tt.fh, sizeof *tt.slot);
    for (uint32_t j = 0; j + 1 < out->nj; j++)
        for (uint32_t i = 0; i + 1 < out->ni; i++) {
            if (!(out->refined >> (j * VOB_TILE + i) & 1)) continue;
            for (uint32_t b = 0; b <= tt.s; b++)
                for (uint32_t a = 0; a <= tt.s; a++) fine_ray(&tt, i * tt.s + a, j * tt.s + b);
        }
    core_free(tt.slot);
    qsort(out->fine, out->fine_count, sizeof *out->fine, fine_order);
}

void vob_request_ray(const vob_request *r, const float inv[16], float px, float py, float dir[3], float *tmin)
{
    float tnear;
    primary(r, (vec4 *)inv, px, py, dir, tmin, &tnear);
}
