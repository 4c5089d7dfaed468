/* trc: surfaces, the shading model, specular events, the Whitted reference. */
#include "trc.h"

#include <math.h>
#include <stdatomic.h>
#include <string.h>
#include <threads.h>
#include <unistd.h>

#include "core.h"
#include "core_math.h"

static _Thread_local uint64_t t_rays; /* rays cast by this thread */

uint64_t trc_thread_rays(void) { return t_rays; }

/* ---- surfaces ------------------------------------------------------------------ */
bool trc_hit(const trc_ctx *c, const float org[3], const float dir[3], float tmin, float tmax, trc_surface *out)
{
    ray_hit h;
    t_rays++;
    if (!ray_cast(c->rays, org, dir, tmin, tmax, &h)) return false;
    const scn_scene *s = c->scene;
    const uint32_t *ix = &s->indices[h.tri * 3];
    float b0 = 1.0f - h.u - h.v, b1 = h.u, b2 = h.v;
    out->tri = h.tri;
    out->material = s->tri_material[h.tri];
    out->object = h.object;
    out->t = h.t;
    for (int k = 0; k < 3; k++) out->pos[k] = org[k] + dir[k] * h.t;
    memcpy(out->ng, h.ng, sizeof out->ng);
    const scn_vertex *v0 = &s->vertices[ix[0]], *v1 = &s->vertices[ix[1]], *v2 = &s->vertices[ix[2]];
    for (int k = 0; k < 2; k++) out->uv[k] = b0 * v0->uv[k] + b1 * v1->uv[k] + b2 * v2->uv[k];
    if (s->materials[out->material].smooth) {
        vec3 n;
        for (int k = 0; k < 3; k++) n[k] = b0 * v0->normal[k] + b1 * v1->normal[k] + b2 * v2->normal[k];
        int32_t mover = s->objects[h.object].mover;
        if (mover >= 0) {
            vec3 r;
            glm_mat4_mulv3((vec4 *)c->pose->matrix[mover], n, 0.0f, r);
            glm_vec3_copy(r, n);
        }
        float len = glm_vec3_norm(n);
        if (len > 1e-12f) glm_vec3_scale(n, 1.0f / len, n);
        else glm_vec3_copy(out->ng, n);
        memcpy(out->ns, n, sizeof out->ns);
    } else {
        memcpy(out->ns, out->ng, sizeof out->ns);
    }
    return true;
}

/* ---- textures -------------------------------------------------------------------- */
void trc_texture(const scn_scene *s, int layer, float u, float v, bool srgb, float out[3])
{
    const scn_texture_array *ta = &s->texarray;
    int n = (int)ta->size;
    // Vulkan's bilinear filter: texel centres at (i + 0.5) / n, repeat wrapping.
    float x = u * (float)n - 0.5f, y = v * (float)n - 0.5f;
    float fx = floorf(x), fy = floorf(y);
    float ax = x - fx, ay = y - fy;
    int x0 = (int)fx, y0 = (int)fy;
    size_t base = (size_t)layer * n * n * 4;
    float acc[3] = { 0, 0, 0 };
    for (int j = 0; j < 2; j++)
        for (int i = 0; i < 2; i++) {
            int xi = ((x0 + i) % n + n) % n, yj = ((y0 + j) % n + n) % n;
            float w = (i ? ax : 1 - ax) * (j ? ay : 1 - ay);
            size_t t = base + ((size_t)yj * n + xi) * 4;
            // The 16-bit copies the raster samples: decoded (lit) or stored (unlit).
            const uint16_t *src = srgb ? ta->linear : ta->stored;
            for (int k = 0; k < 3; k++) acc[k] += w * ((float)src[t + k] / 65535.0f);
        }
    memcpy(out, acc, sizeof acc);
}

void trc_albedo(const trc_ctx *c, const trc_surface *s, float out[3])
{
    const scn_material *m = &c->scene->materials[s->material];
    memcpy(out, m->kd, 3 * sizeof(float));
    if (m->texture >= 0) {
        float t[3];
        trc_texture(c->scene, m->texture, s->uv[0], s->uv[1], c->lit, t);
        for (int k = 0; k < 3; k++) out[k] *= t[k];
    }
}

/* ---- shading (shaders/scene.frag, line for line) ------------------------------------ */
static bool light_visible(const trc_ctx *c, const float p[3], const float side_n[3], const float lp[3])
{
    float org[3], d[3];
    for (int k = 0; k < 3; k++) org[k] = p[k] + side_n[k] * TRC_EPS;
    glm_vec3_sub((float *)lp, org, d);
    float dist = glm_vec3_norm(d);
    if (dist <= TRC_EPS) return true;
    glm_vec3_scale(d, 1.0f / dist, d);
    t_rays++;
    return !ray_occluded(c->rays, org, d, 0.0f, dist - TRC_EPS);
}

uint64_t trc_reaches(const trc_ctx *c, const trc_surface *s, const float to_viewer[3])
{
    if (!c->lit || !c->shadows) return ~0ull;
    if (c->lights) return c->lights(c->lights_user, s);
    const scn_scene *sc = c->scene;
    vec3 N, side;
    glm_vec3_copy((float *)s->ns, N);
    if (glm_vec3_dot(N, (float *)to_viewer) < 0) glm_vec3_negate(N);
    glm_vec3_copy((float *)s->ng, side);
    if (glm_vec3_dot(side, (float *)to_viewer) < 0) glm_vec3_negate(side);
    uint64_t mask = ~0ull;
    uint32_t nl = CORE_MIN(sc->light_count, 64u);
    for (uint32_t i = 0; i < nl; i++) {
        vec3 Lv;
        glm_vec3_sub((float *)sc->lights[i].position, (float *)s->pos, Lv);
        if (glm_vec3_dot(N, Lv) <= 0) continue;
        if (!light_visible(c, s->pos, side, sc->lights[i].position)) mask &= ~(1ull << i);
    }
    return mask;
}

void trc_shade(const trc_ctx *c, const trc_surface *s, const float to_viewer[3], float out[3])
{
    const scn_scene *sc = c->scene;
    const scn_material *m = &sc->materials[s->material];
    float kd[3];
    trc_albedo(c, s, kd);
    if (!c->lit) {
        memcpy(out, kd, sizeof kd);
        return;
    }
    vec3 N, V;
    glm_vec3_copy((float *)s->ns, N);
    glm_vec3_copy((float *)to_viewer, V);
    if (glm_vec3_dot(N, V) < 0) glm_vec3_negate(N);
    // The side the viewer is on, for shadow-ray origins.
    vec3 side;
    glm_vec3_copy((float *)s->ng, side);
    if (glm_vec3_dot(side, V) < 0) glm_vec3_negate(side);
    bool highlight = m->kind == SCN_MAT_DIFFUSE && fmaxf(m->ks[0], fmaxf(m->ks[1], m->ks[2])) > 0;
    vec3 diffuse = { 0, 0, 0 }, specular = { 0, 0, 0 };
    uint32_t nl = CORE_MIN(sc->light_count, (uint32_t)SCN_MAX_LIGHTS);
    uint64_t known = c->shadows && c->lights ? c->lights(c->lights_user, s) : 0;
    for (uint32_t i = 0; i < nl; i++) {
        const scn_light *l = &sc->lights[i];
        vec3 Lv;
        glm_vec3_sub((float *)l->position, (float *)s->pos, Lv);
        float inv = 1.0f / sqrtf(fmaxf(glm_vec3_dot(Lv, Lv), 1e-8f));
        float ndl = glm_vec3_dot(N, Lv) * inv;
        if (ndl <= 0) continue; // contributes nothing in either term
        if (c->shadows && (c->lights ? !(known >> i & 1) : !light_visible(c, s->pos, side, l->position))) continue;
        float w = inv * inv;
        for (int k = 0; k < 3; k++) diffuse[k] += l->color[k] * l->intensity * (ndl * w);
        if (highlight) {
            vec3 L, H;
            glm_vec3_scale(Lv, inv, L);
            glm_vec3_add(L, V, H);
            glm_vec3_normalize(H);
            float sp = powf(fmaxf(glm_vec3_dot(N, H), 0.0f), m->ns);
            for (int k = 0; k < 3; k++) specular[k] += l->color[k] * l->intensity * (sp * w);
        }
    }
    for (int k = 0; k < 3; k++)
        out[k] = sc->ambient[k] * kd[k] + m->ke[k] + kd[k] * diffuse[k] + (highlight ? m->ks[k] * specular[k] : 0);
}

/* ---- specular events ------------------------------------------------------------------ */
/* n oriented against d (n . d < 0). */
static void facing(const float n[3], const float d[3], float out[3])
{
    float s = glm_vec3_dot((float *)n, (float *)d) > 0 ? -1.0f : 1.0f;
    for (int k = 0; k < 3; k++) out[k] = n[k] * s;
}

static void offset(const float p[3], const float n[3], float scale, float out[3])
{
    for (int k = 0; k < 3; k++) out[k] = p[k] + n[k] * scale;
}

void trc_reflect(const trc_surface *s, const float dir[3], trc_bounce *out)
{
    float n[3], g[3];
    facing(s->ns, dir, n);
    facing(s->ng, dir, g);
    float dn = glm_vec3_dot((float *)dir, n);
    for (int k = 0; k < 3; k++) out->dir[k] = dir[k] - 2 * dn * n[k];
    // An interpolated normal may send the ray into the surface: use the facet.
    if (glm_vec3_dot(out->dir, g) <= 0) {
        float dg = glm_vec3_dot((float *)dir, g);
        for (int k = 0; k < 3; k++) out->dir[k] = dir[k] - 2 * dg * g[k];
    }
    glm_vec3_normalize(out->dir);
    offset(s->pos, g, TRC_EPS, out->org);
    out->reflected = true;
    out->total = false;
    out->fresnel = 1;
}

static float glass_ior(const trc_ctx *c, const trc_surface *s)
{
    float ni = c->scene->materials[s->material].ni;
    return ni > 1.0f ? ni : 1.5f;
}

void trc_refract(const trc_ctx *c, const trc_surface *s, const float dir[3], trc_bounce *out)
{
    bool entering = glm_vec3_dot((float *)dir, (float *)s->ng) < 0;
    float ni = glass_ior(c, s);
    float n1 = entering ? 1.0f : ni, n2 = entering ? ni : 1.0f;
    float n[3], g[3];
    facing(s->ns, dir, n);
    facing(s->ng, dir, g);
    float eta = n1 / n2;
    float cosi = -glm_vec3_dot((float *)dir, n);
    float k = 1.0f - eta * eta * (1.0f - cosi * cosi);
    if (k < 0) {
        trc_reflect(s, dir, out);
        out->total = true;
        out->fresnel = 1;
        return;
    }
    float cost = sqrtf(k);
    for (int i = 0; i < 3; i++) out->dir[i] = eta * dir[i] + (eta * cosi - cost) * n[i];
    glm_vec3_normalize(out->dir);
    // An interpolated normal may keep the ray on this side: refract by the facet.
    if (glm_vec3_dot(out->dir, g) >= 0) {
        float cg = -glm_vec3_dot((float *)dir, g);
        float kg = 1.0f - eta * eta * (1.0f - cg * cg);
        if (kg < 0) {
            trc_reflect(s, dir, out);
            out->total = true;
            out->fresnel = 1;
            return;
        }
        cost = sqrtf(kg);
        cosi = cg;
        for (int i = 0; i < 3; i++) out->dir[i] = eta * dir[i] + (eta * cg - cost) * g[i];
        glm_vec3_normalize(out->dir);
    }
    offset(s->pos, g, -TRC_EPS, out->org);
    float r0 = (n1 - n2) / (n1 + n2);
    r0 *= r0;
    // Schlick with the cosine on the thinner side (the transmitted one inside glass).
    float cc = n1 <= n2 ? cosi : cost;
    float m = 1.0f - cc;
    out->fresnel = r0 + (1.0f - r0) * m * m * m * m * m;
    out->reflected = false;
    out->total = false;
}

void trc_glass_reflect(const trc_ctx *c, const trc_surface *s, const float dir[3], trc_bounce *out)
{
    trc_bounce refr;
    trc_refract(c, s, dir, &refr);
    trc_reflect(s, dir, out);
    out->fresnel = refr.fresnel;
    out->total = refr.total;
}

/* ---- cameras ----------------------------------------------------------------------------- */
void trc_primary(const scn_view *v, uint32_t width, uint32_t height, float px, float py, float org[3],
                 float dir[3], float *tnear)
{
    vec3 f, r, u;
    glm_vec3_sub((float *)v->at, (float *)v->eye, f);
    glm_vec3_normalize(f);
    glm_vec3_cross(f, (float *)v->up, r);
    glm_vec3_normalize(r);
    glm_vec3_cross(r, f, u);
    float th = tanf(glm_rad(v->fov_deg) * 0.5f), aspect = (float)width / (float)height;
    float x = (2.0f * px / (float)width - 1.0f) * th * aspect;
    float y = (1.0f - 2.0f * py / (float)height) * th;
    for (int k = 0; k < 3; k++) dir[k] = f[k] + x * r[k] + y * u[k];
    glm_vec3_normalize(dir);
    memcpy(org, v->eye, 3 * sizeof(float));
    *tnear = CORE_NEAR / glm_vec3_dot(dir, f);
}

/* ---- Whitted radiance ------------------------------------------------------------------------ */
static void background(const trc_ctx *c, float out[3]) { memcpy(out, c->scene->background, 3 * sizeof(float)); }

static float max3(const float v[3]) { return fmaxf(v[0], fmaxf(v[1], v[2])); }

/* weight: what the caller multiplies the result by; a branch whose weight
 * would fall below the context's min_weight is left out. */
static void radiance(const trc_ctx *c, const float org[3], const float dir[3], float tmin, float tnear, int events,
                     float weight, float out[3])
{
    trc_surface s;
    float t0 = tmin;
    for (;;) {
        if (!trc_hit(c, org, dir, t0, TRC_FAR, &s)) {
            background(c, out);
            return;
        }
        // The raster clips ordinary surfaces at the near plane but draws
        // portals with depth clamp: do the same to the first segment.
        if (s.t < tnear && c->scene->materials[s.material].kind == SCN_MAT_DIFFUSE) {
            t0 = s.t + TRC_EPS;
            continue;
        }
        break;
    }
    const scn_material *m = &c->scene->materials[s.material];
    float to_viewer[3] = { -dir[0], -dir[1], -dir[2] };
    if (m->kind == SCN_MAT_DIFFUSE) {
        trc_shade(c, &s, to_viewer, out);
        return;
    }
    if (m->kind == SCN_MAT_MIRROR) {
        float own[3];
        trc_shade(c, &s, to_viewer, own);
        for (int k = 0; k < 3; k++) out[k] = (1 - m->ks[k]) * own[k];
        float w = weight * max3(m->ks);
        if (events >= c->max_depth || w < c->min_weight) return;
        trc_bounce b;
        trc_reflect(&s, dir, &b);
        float r[3];
        radiance(c, b.org, b.dir, 0, 0, events + 1, w, r);
        for (int k = 0; k < 3; k++) out[k] += m->ks[k] * r[k];
        return;
    }
    // Glass: nothing of its own.
    memset(out, 0, 3 * sizeof(float));
    if (events >= c->max_depth) return;
    trc_bounce t;
    trc_refract(c, &s, dir, &t);
    float r[3], wt = t.total ? 1.0f : c->lit ? 1.0f - t.fresnel : 1.0f;
    float w = weight * wt * (t.total ? 1.0f : max3(m->tf));
    if (w >= c->min_weight) {
        radiance(c, t.org, t.dir, 0, 0, events + 1, w, r);
        if (t.total) {
            memcpy(out, r, sizeof r);
            return;
        }
        for (int k = 0; k < 3; k++) out[k] = wt * m->tf[k] * r[k];
    }
    if (!c->lit || t.total || weight * t.fresnel < c->min_weight) return;
    trc_bounce b;
    trc_reflect(&s, dir, &b);
    radiance(c, b.org, b.dir, 0, 0, events + 1, weight * t.fresnel, r);
    for (int k = 0; k < 3; k++) out[k] += t.fresnel * r[k];
}

void trc_radiance(const trc_ctx *c, const float org[3], const float dir[3], float tmin, int events, float weight,
                  float out[3])
{
    radiance(c, org, dir, tmin, 0, events, weight, out);
}

/* ---- the reference renderer ---------------------------------------------------------------------- */
float trc_encode_float(float linear, bool lit)
{
    float v = isfinite(linear) ? CORE_CLAMP(linear, 0.0f, 1.0f) : 0.0f;
    if (lit) v = v <= 0.0031308f ? v * 12.92f : 1.055f * powf(v, 1.0f / 2.4f) - 0.055f;
    return v;
}

uint8_t trc_encode(float linear, bool lit) { return (uint8_t)lrintf(trc_encode_float(linear, lit) * 255.0f); }

/* The hardest kind of portal a pixel's centre ray passes on its main path
 * (reflections, refractions, total reflections) before it reaches a surface:
 * 0 none, 85 planar mirrors only, 170 a curved mirror, 255 glass. */
static uint8_t mask_value(const trc_ctx *c, const scn_view *v, const trc_image_desc *d, uint32_t x, uint32_t y)
{
    float org[3], dir[3], tnear;
    trc_primary(v, d->width, d->height, (float)x + 0.5f, (float)y + 0.5f, org, dir, &tnear);
    trc_surface s;
    float t0 = 0;
    uint8_t value = 0;
    for (int events = 0; events <= c->max_depth;) {
        if (!trc_hit(c, org, dir, t0, TRC_FAR, &s)) break;
        scn_mat_kind kind = c->scene->materials[s.material].kind;
        if (events == 0 && s.t < tnear && kind == SCN_MAT_DIFFUSE) {
            t0 = s.t + TRC_EPS;
            continue;
        }
        if (kind == SCN_MAT_DIFFUSE) break;
        uint8_t here = 255;
        if (kind == SCN_MAT_MIRROR) {
            here = 170;
            for (uint32_t p = 0; p < c->scene->portal_count; p++) {
                const scn_portal *po = &c->scene->portals[p];
                if (po->material == s.material && po->object == s.object && po->planar) here = 85;
            }
        }
        if (here > value) value = here;
        trc_bounce b;
        if (kind == SCN_MAT_MIRROR) trc_reflect(&s, dir, &b);
        else trc_refract(c, &s, dir, &b);
        memcpy(org, b.org, sizeof org);
        memcpy(dir, b.dir, sizeof dir);
        t0 = 0;
        events++;
    }
    return value;
}

typedef struct render_job {
    const trc_ctx *c;
    const scn_view *v;
    const trc_image_desc *d;
    uint32_t thread, threads;
    uint64_t rays;
    uint64_t class_pixels[4], class_rays[4];
} render_job;

static int render_rows(void *arg)
{
    render_job *j = arg;
    ray_thread_init();
    t_rays = 0;
    const trc_image_desc *d = j->d;
    uint32_t aa = d->aa ? d->aa : 1;
    float inv = 1.0f / (float)(aa * aa);
    uint64_t mask_rays = 0;
    for (uint32_t y = j->thread; y < d->height; y += j->threads) {
        for (uint32_t x = 0; x < d->width; x++) {
            uint64_t r0 = t_rays;
            float sum[3] = { 0, 0, 0 };
            for (uint32_t sy = 0; sy < aa; sy++)
                for (uint32_t sx = 0; sx < aa; sx++) {
                    float org[3], dir[3], tnear, col[3];
                    float px = (float)x + ((float)sx + 0.5f) / (float)aa, py = (float)y + ((float)sy + 0.5f) / (float)aa;
                    trc_primary(j->v, d->width, d->height, px, py, org, dir, &tnear);
                    radiance(j->c, org, dir, 0, tnear, 0, 1.0f, col);
                    for (int k = 0; k < 3; k++) sum[k] += col[k];
                }
            size_t i = (size_t)y * d->width + x;
            if (d->rgba) {
                for (int k = 0; k < 3; k++) d->rgba[i * 4 + k] = trc_encode(sum[k] * inv, j->c->lit);
                d->rgba[i * 4 + 3] = 255;
            }
            if (d->rgb)
                for (int k = 0; k < 3; k++) d->rgb[i * 3 + k] = trc_encode_float(sum[k] * inv, j->c->lit);
            if (d->portal_mask) {
                uint64_t pixel_rays = t_rays - r0, m0 = t_rays;
                uint8_t m = mask_value(j->c, j->v, d, x, y);
                d->portal_mask[i] = m;
                mask_rays += t_rays - m0;
                j->class_pixels[m / 85]++;
                j->class_rays[m / 85] += pixel_rays;
            }
        }
    }
    j->rays = t_rays - mask_rays;
    return 0;
}

int trc_render(const trc_ctx *c, const scn_view *v, const trc_image_desc *d, trc_image_stats *stats)
{
    uint64_t t0 = core_time_ns();
    uint32_t threads = d->threads;
    if (!threads) threads = core_cpu_count();
    threads = CORE_CLAMP(threads, 1u, 64u);
    render_job jobs[64];
    thrd_t th[64];
    for (uint32_t i = 0; i < threads; i++) {
        jobs[i] = (render_job){ .c = c, .v = v, .d = d, .thread = i, .threads = threads };
        if (i > 0 && thrd_create(&th[i], render_rows, &jobs[i]) != thrd_success) core_panic("cannot start a thread");
    }
    render_rows(&jobs[0]);
    trc_image_stats st = { 0 };
    for (uint32_t i = 0; i < threads; i++) {
        if (i > 0) thrd_join(th[i], NULL);
        st.rays += jobs[i].rays;
        for (int k = 0; k < 4; k++) {
            st.class_pixels[k] += jobs[i].class_pixels[k];
            st.class_rays[k] += jobs[i].class_rays[k];
        }
    }
    st.ms = (double)(core_time_ns() - t0) * 1e-6;
    if (stats) *stats = st;
    return CORE_OK;
}
