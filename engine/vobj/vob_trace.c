/* vob_trace: one eye ray through a portal, on to the surface it reaches. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "trc.h"
#include "vob.h"
#include "vob_local.h"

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
    if (r->portal >= s->portal_count)
        BAD("request %llu: portal %u of %u", (unsigned long long)r->id, r->portal, s->portal_count);
    if (!core_finite_n(r->eye, 3) || !core_finite_n(r->viewproj, 16) || !core_finite_n(r->clip_plane, 4))
        BAD("request %llu: eye, view-projection or clip plane not finite", (unsigned long long)r->id);
    if (r->spacing < 1 || r->spacing > VOB_MAX_SPACING)
        BAD("request %llu: spacing %u (1..%d)", (unsigned long long)r->id, r->spacing, VOB_MAX_SPACING);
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

static void trace(const vob_ctx *c, const trc_ctx *tc, const vob_request *r, const float dir0[3], float tmin,
                  float tnear, vob_hit *out)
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
            out->lights = trc_reaches(tc, &cur, tv);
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
            for (int k = 0; k < 3; k++) out->weight[k] *= b.fresnel;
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
        // Barycentrics of the receiver point, for the paper's nearest vertex.
        const uint32_t *ix = &s->indices[out->tri * 3];
        vec3 p[3];
        for (int k = 0; k < 3; k++) {
            glm_vec3_copy((float *)s->vertices[ix[k]].pos, p[k]);
            int32_t mover = s->objects[s->tri_object[out->tri]].mover;
            if (mover >= 0) glm_mat4_mulv3((vec4 *)c->pose->matrix[mover], p[k], 1.0f, p[k]);
        }
        vec3 e1, e2, q, n;
        glm_vec3_sub(p[1], p[0], e1);
        glm_vec3_sub(p[2], p[0], e2);
        glm_vec3_sub(out->pos, p[0], q);
        glm_vec3_cross(e1, e2, n);
        float nn = glm_vec3_dot(n, n);
        if (nn > 0) {
            vec3 t1, t2;
            glm_vec3_cross(q, e2, t1);
            glm_vec3_cross(e1, q, t2);
            out->bary[0] = glm_vec3_dot(t1, n) / nn;
            out->bary[1] = glm_vec3_dot(t2, n) / nn;
        }
    }
}

/* The inverse of a request's view-projection. The request may sit anywhere
 * (a network buffer): copy it into an aligned matrix before cglm sees it. */
static void viewproj_inverse(const vob_request *r, mat4 inv)
{
    mat4 vp;
    memcpy(vp, r->viewproj, sizeof vp);
    glm_mat4_inv(vp, inv);
}

static trc_ctx trace_ctx(const vob_ctx *c, const vob_request *r)
{
    return (trc_ctx){ .scene = c->scene, .rays = c->rays, .pose = c->pose, .lit = r->lit, .shadows = r->lit && r->shadows,
                      .max_depth = r->depth, .min_weight = VOB_MIN_WEIGHT };
}

void vob_trace_ray(const vob_ctx *c, const vob_request *r, float px, float py, vob_hit *out, uint64_t *rays)
{
    mat4 inv;
    viewproj_inverse(r, inv);
    float dir[3], tmin, tnear;
    primary(r, inv, px, py, dir, &tmin, &tnear);
    trc_ctx tc = trace_ctx(c, r);
    trace(c, &tc, r, dir, tmin, tnear, out);
    if (rays) *rays += out->rays;
}

void vob_trace_tile(const vob_ctx *c, const vob_request *r, uint32_t index, vob_tile *out)
{
    uint32_t nx, ny;
    vob_grid_size(r, &nx, &ny);
    uint32_t tx = (nx - 1 + VOB_TILE - 1) / VOB_TILE;
    mat4 inv;
    viewproj_inverse(r, inv);
    trc_ctx tc = trace_ctx(c, r);
    memset(out, 0, offsetof(vob_tile, hits));
    out->request = r->id;
    out->index = index;
    out->i0 = (index % tx) * VOB_TILE;
    out->j0 = (index / tx) * VOB_TILE;
    out->ni = CORE_MIN((uint32_t)VOB_TILE + 1, nx - out->i0);
    out->nj = CORE_MIN((uint32_t)VOB_TILE + 1, ny - out->j0);
    out->vertices = NULL;
    out->indices = NULL;
    uint32_t s = r->spacing ? r->spacing : 1;
    for (uint32_t j = 0; j < out->nj; j++)
        for (uint32_t i = 0; i < out->ni; i++) {
            vob_hit *h = &out->hits[j * (VOB_TILE + 1) + i];
            float px = (float)r->x0 + 0.5f + (float)((out->i0 + i) * s);
            float py = (float)r->y0 + 0.5f + (float)((out->j0 + j) * s);
            float dir[3], tmin, tnear;
            primary(r, inv, px, py, dir, &tmin, &tnear);
            trace(c, &tc, r, dir, tmin, tnear, h);
            out->rays += h->rays;
            out->paths++;
        }
    if (r->method == VOB_MIRAGE) vob__tile_mesh(c, r, (float *)inv, out);
}

/* Traces the ray of one screen position (refinement inside a tile). */
void vob__trace_at(const vob_ctx *c, const vob_request *r, const float inv[16], float px, float py, vob_hit *out,
                   uint64_t *rays)
{
    trc_ctx tc = trace_ctx(c, r);
    float dir[3], tmin, tnear;
    primary(r, (vec4 *)inv, px, py, dir, &tmin, &tnear);
    trace(c, &tc, r, dir, tmin, tnear, out);
    *rays += out->rays;
}

void vob__direction(const vob_request *r, const float inv[16], float px, float py, float dir[3])
{
    float tmin, tnear;
    primary(r, (vec4 *)inv, px, py, dir, &tmin, &tnear);
}
