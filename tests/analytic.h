/* analytic: small scenes of flat rectangles whose pixels DESIGN §1 fixes in
 * closed form, shared by the tracer's tests (test_trace.c) and the raster's
 * (test_analytic.c). Each scene is built here from a list of rectangles;
 * the expected value of a pixel is computed here, in double precision, from
 * that same list: the pixel's own ray (gluLookAt / gluPerspective, centres
 * at i + 0.5), its own reflections and refractions at the rectangles
 * (Snell, the mirror law) and the shading rules written out below. No trc_*,
 * vob_* or other engine optics function is called; the engine is only given
 * the triangles.
 *
 *  - glass: a single glass pane met at about 60 degrees, a wall behind it
 *    (what it refracts) and a wall beside it (what it reflects). Lit: F R +
 *    (1 - F) Tf T, F = F0 + (1 - F0)(1 - cos)^5, F0 = ((n - 1) / (n + 1))^2;
 *    unlit: Tf T; depth 0: black.
 *  - chain: mirror A seen by the eye reflects mirror B, which reflects a
 *    small target on a backdrop. Unlit: (1 - KsA) KdA + KsA ((1 - KsB) KdB +
 *    KsB target), and the target where the double reflection puts it.
 *  - mirror behind glass: the eye looks through a pane at a mirror that
 *    reflects a wall. Unlit: Tf ((1 - Ks) Kd + Ks wall).
 *  - highlight: a floor with Ks > 0 under one point light. Lit: ambient Kd +
 *    Kd I (N.L) / d^2 + Ks I (N.H)^Ns / d^2 where N.L > 0 (the unnormalised
 *    Blinn-Phong that shaders/shared/shade.glsl and trc_shade define), the
 *    brightest pixel where H = N.
 *
 * The an_measure_* functions compare an image (width AN_W x AN_H, 3 floats
 * a pixel, top row first, before rounding: sRGB-encoded when lit, linear
 * when unlit) with those expectations and report what they measured; each
 * renderer's test asserts its own tolerances on the report.
 *
 * Walls that must look uniform whatever point a ray reaches are lit by the
 * ambient term and Ke alone (no lights): their lit colour is ambient Kd +
 * Ke wherever they are hit.
 */
#ifndef MIRAGE_ANALYTIC_H
#define MIRAGE_ANALYTIC_H

#include <math.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "scn.h"

/* ---- vectors in double ------------------------------------------------------ */
typedef struct an_v3 {
    double x, y, z;
} an_v3;

static inline an_v3 an_v(double x, double y, double z) { return (an_v3){ x, y, z }; }
static inline an_v3 an_add(an_v3 a, an_v3 b) { return (an_v3){ a.x + b.x, a.y + b.y, a.z + b.z }; }
static inline an_v3 an_sub(an_v3 a, an_v3 b) { return (an_v3){ a.x - b.x, a.y - b.y, a.z - b.z }; }
static inline an_v3 an_mul(an_v3 a, double s) { return (an_v3){ a.x * s, a.y * s, a.z * s }; }
static inline an_v3 an_madd(an_v3 a, an_v3 d, double t) { return an_add(a, an_mul(d, t)); }
static inline double an_dot(an_v3 a, an_v3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static inline an_v3 an_cross(an_v3 a, an_v3 b)
{
    return (an_v3){ a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x };
}
static inline double an_len(an_v3 a) { return sqrt(an_dot(a, a)); }
static inline an_v3 an_unit(an_v3 a) { return an_mul(a, 1.0 / an_len(a)); }
/* d reflected about the plane of unit normal n. */
static inline an_v3 an_reflect(an_v3 d, an_v3 n) { return an_madd(d, n, -2.0 * an_dot(d, n)); }
/* Snell from index n1 into n2 at a plane of unit normal n (either side);
 * false beyond the critical angle. */
static inline bool an_refract(an_v3 d, an_v3 n, double n1, double n2, an_v3 *out)
{
    if (an_dot(d, n) > 0) n = an_mul(n, -1);
    double eta = n1 / n2, ci = -an_dot(d, n), k = 1.0 - eta * eta * (1.0 - ci * ci);
    if (k < 0) return false;
    *out = an_unit(an_madd(an_mul(d, eta), n, eta * ci - sqrt(k)));
    return true;
}

/* Schlick's reflectance from the cosine on the air side and the index. */
static inline double an_schlick(double cos_air, double ni)
{
    double f0 = (ni - 1) / (ni + 1);
    f0 *= f0;
    double m = 1 - cos_air;
    return f0 + (1 - f0) * m * m * m * m * m;
}

/* Linear to the sRGB curve (the lit output), clamped to [0, 1]. */
static inline double an_srgb(double c)
{
    c = c < 0 ? 0 : c > 1 ? 1 : c;
    return c <= 0.0031308 ? 12.92 * c : 1.055 * pow(c, 1 / 2.4) - 0.055;
}

/* ---- the camera: gluLookAt / gluPerspective, pixel centres at i + 0.5 ------- */
typedef struct an_cam {
    an_v3 eye, f, s, u; /* forward, right, up (orthonormal) */
    double th, aspect;  /* tan(fov / 2), width / height */
    int w, h;
} an_cam;

static inline an_cam an_camera(an_v3 eye, an_v3 at, double fov_deg, int w, int h)
{
    an_cam c = { .eye = eye, .w = w, .h = h };
    c.f = an_unit(an_sub(at, eye));
    c.s = an_unit(an_cross(c.f, an_v(0, 1, 0)));
    c.u = an_cross(c.s, c.f);
    c.th = tan(fov_deg * M_PI / 360.0);
    c.aspect = (double)w / (double)h;
    return c;
}

static inline scn_view an_view(const an_cam *c, an_v3 at, double fov_deg)
{
    return (scn_view){ .eye = { (float)c->eye.x, (float)c->eye.y, (float)c->eye.z },
                       .at = { (float)at.x, (float)at.y, (float)at.z },
                       .up = { 0, 1, 0 },
                       .fov_deg = (float)fov_deg };
}

/* The ray through pixel position (px, py) (pixel centres at i + 0.5). */
static inline an_v3 an_pixel_ray(const an_cam *c, double px, double py)
{
    double x = (2 * px / c->w - 1) * c->th * c->aspect, y = (1 - 2 * py / c->h) * c->th;
    return an_unit(an_add(c->f, an_add(an_mul(c->s, x), an_mul(c->u, y))));
}

/* Where a point lands on screen, in pixels (centre of pixel i at i + 0.5). */
static inline void an_project(const an_cam *c, an_v3 p, double *px, double *py)
{
    an_v3 d = an_sub(p, c->eye);
    double z = an_dot(d, c->f);
    *px = (an_dot(d, c->s) / (z * c->th * c->aspect) + 1) * 0.5 * c->w;
    *py = (1 - an_dot(d, c->u) / (z * c->th)) * 0.5 * c->h;
}

/* ---- rectangles -------------------------------------------------------------------- */
typedef struct an_rect {
    an_v3 c, u, v, n;   /* centre; in-plane unit axes; n = u x v */
    double hu, hv;      /* half sizes along u and v */
    uint32_t material;  /* in the scene built from it */
} an_rect;

/* A rectangle of centre c and unit normal n, its v axis as close to `up` as
 * the plane allows. */
static inline an_rect an_rect_make(an_v3 c, an_v3 n, an_v3 up, double hu, double hv, uint32_t material)
{
    an_rect r = { .c = c, .n = an_unit(n), .hu = hu, .hv = hv, .material = material };
    r.u = an_unit(an_cross(up, r.n));
    r.v = an_cross(r.n, r.u);
    return r;
}

/* Nearest positive hit of o + t d with the rectangle; margin > 0 demands the
 * point keep that far inside its edges, < 0 lets it that far outside. */
static inline bool an_rect_hit(const an_rect *r, an_v3 o, an_v3 d, double margin, double *t, an_v3 *p)
{
    double dn = an_dot(d, r->n);
    if (fabs(dn) < 1e-12) return false;
    double tt = an_dot(an_sub(r->c, o), r->n) / dn;
    if (tt <= 1e-9) return false;
    an_v3 q = an_madd(o, d, tt), e = an_sub(q, r->c);
    if (fabs(an_dot(e, r->u)) > r->hu - margin || fabs(an_dot(e, r->v)) > r->hv - margin) return false;
    *t = tt;
    *p = q;
    return true;
}

/* The rectangle a ray meets first: its index, or -1. With a margin, a ray
 * that passes within it of any rectangle's edge answers -2 (not judged). */
static inline int an_first(const an_rect *rs, int n, an_v3 o, an_v3 d, double margin, an_v3 *p)
{
    int best = -1;
    double bt = INFINITY;
    bool close = false;
    *p = an_v(0, 0, 0);
    for (int i = 0; i < n; i++) {
        double t;
        an_v3 q;
        if (an_rect_hit(&rs[i], o, d, -margin, &t, &q)) {
            if (t < bt) {
                bt = t;
                best = i;
                *p = q;
                close = !an_rect_hit(&rs[i], o, d, margin, &t, &q);
            }
        }
    }
    // A nearer edge grazed within the margin also makes the answer unsure.
    for (int i = 0; i < n && margin > 0; i++) {
        double t;
        an_v3 q;
        if (i != best && an_rect_hit(&rs[i], o, d, -margin, &t, &q) && t < bt + margin) close = true;
    }
    return close ? -2 : best;
}

/* The two triangles of a rectangle, wound so that the facet normal is r->n. */
static inline void an_rect_add(scn_scene *s, const an_rect *r, uint32_t object)
{
    uint32_t ix[4];
    const double cu[4] = { -1, 1, 1, -1 }, cv[4] = { -1, -1, 1, 1 };
    for (int k = 0; k < 4; k++) {
        an_v3 p = an_add(r->c, an_add(an_mul(r->u, cu[k] * r->hu), an_mul(r->v, cv[k] * r->hv)));
        scn_vertex v = { .pos = { (float)p.x, (float)p.y, (float)p.z },
                         .normal = { (float)r->n.x, (float)r->n.y, (float)r->n.z } };
        ix[k] = scn_add_vertex(s, &v);
    }
    scn_add_triangle(s, ix[0], ix[1], ix[2], r->material, object);
    scn_add_triangle(s, ix[0], ix[2], ix[3], r->material, object);
}

static inline uint32_t an_material(scn_scene *s, const char *name, scn_mat_kind kind, const float kd[3],
                                   const float ks[3], const float ke[3])
{
    scn_material m = { .kind = kind, .ni = 1.5f, .tf = { 1, 1, 1 }, .ns = 1, .texture = -1 };
    snprintf(m.name, sizeof m.name, "%s", name);
    m.illum = kind == SCN_MAT_MIRROR ? 3 : kind == SCN_MAT_GLASS ? 4 : 2;
    if (kd) memcpy(m.kd, kd, sizeof m.kd);
    if (ks) memcpy(m.ks, ks, sizeof m.ks);
    if (ke) memcpy(m.ke, ke, sizeof m.ke);
    return scn_add_material(s, &m);
}

/* Each rectangle its own object (a portal is one object's triangles). */
static inline scn_scene *an_scene_finish(scn_scene *s, const char *name, const an_rect *rs, int n)
{
    snprintf(s->path, sizeof s->path, "analytic-%s", name);
    for (int i = 0; i < n; i++) {
        char on[32];
        snprintf(on, sizeof on, "rect%d", i);
        an_rect_add(s, &rs[i], scn_add_object(s, on));
    }
    char err[256];
    if (scn_finalize(s, err, sizeof err) != 0) {
        fprintf(stderr, "%s\n", err);
        abort();
    }
    return s;
}

/* ---- the scenes ------------------------------------------------------------------------ */
#define AN_W 320
#define AN_H 240
#define AN_MARGIN 0.02 /* metres: rays this close to an edge are not judged */

typedef struct an_scene {
    scn_scene *s;
    an_rect r[8];
    int n;
    an_cam cam;
    scn_view view;
} an_scene;

static inline void an_set_view(an_scene *a, an_v3 eye, an_v3 at, double fov)
{
    a->cam = an_camera(eye, at, fov, AN_W, AN_H);
    a->view = an_view(&a->cam, at, fov);
}

/* Glass: rectangles 0 the pane, 1 the reflected wall, 2 the refracted one. */
#define AN_GLASS_NI 1.5
static const float an_glass_tf[3] = { 0.9f, 0.8f, 0.7f };
static const float an_glass_ambient = 0.5f;
static const float an_refl_kd[3] = { 0.6f, 0.4f, 0.1f }, an_refl_ke[3] = { 0.7f, 0.4f, 0.05f };
static const float an_back_kd[3] = { 0.2f, 0.2f, 0.6f }, an_back_ke[3] = { 0.0f, 0.2f, 0.3f };

static inline an_scene an_glass_scene(void)
{
    an_scene a = { .s = scn_create(), .n = 3 };
    scn_scene *s = a.s;
    uint32_t glass = an_material(s, "pane", SCN_MAT_GLASS, (float[3]){ 1, 0, 1 }, NULL, NULL);
    memcpy(s->materials[glass].tf, an_glass_tf, sizeof an_glass_tf);
    s->materials[glass].ni = (float)AN_GLASS_NI;
    uint32_t refl = an_material(s, "reflected", SCN_MAT_DIFFUSE, an_refl_kd, NULL, an_refl_ke);
    uint32_t back = an_material(s, "behind", SCN_MAT_DIFFUSE, an_back_kd, NULL, an_back_ke);
    const double deg = 60 * M_PI / 180;
    // The pane faces the eye at 60 degrees: what it reflects goes to +x.
    a.r[0] = an_rect_make(an_v(0, 0, -2), an_v(sin(deg), 0, cos(deg)), an_v(0, 1, 0), 1.0, 0.8, glass);
    a.r[1] = an_rect_make(an_v(3, 0, -3), an_v(-1, 0, 0), an_v(0, 1, 0), 4, 4, refl);
    a.r[2] = an_rect_make(an_v(-2, 0, -7), an_v(0, 0, 1), an_v(0, 1, 0), 5, 4, back);
    for (int k = 0; k < 3; k++) s->ambient[k] = an_glass_ambient;
    an_scene_finish(s, "glass", a.r, a.n);
    an_set_view(&a, an_v(0.1, 0.05, 0), an_v(0, 0, -2), 40);
    return a;
}

/* A diffuse surface's lit colour with no lights: ambient Kd + Ke. */
static inline double an_ambient_lit(const scn_scene *s, uint32_t material, int k)
{
    const scn_material *m = &s->materials[material];
    return s->ambient[k] * m->kd[k] + m->ke[k];
}

/* The pane's expected pixel: 1 and *out (linear) when the pixel's ray meets
 * the pane, is reflected onto rectangle 1 and refracted onto rectangle 2, all
 * clear of edges; *F the reflectance, *cos_out the air-side cosine. */
static inline bool an_glass_expect(const an_scene *a, int px, int py, bool lit, double ni, double out[3],
                                   double *F, double *cos_out)
{
    an_v3 d = an_pixel_ray(&a->cam, px + 0.5, py + 0.5), p, q;
    if (an_first(a->r, a->n, a->cam.eye, d, AN_MARGIN, &p) != 0) return false;
    an_v3 r = an_reflect(d, a->r[0].n), t;
    if (an_first(a->r, a->n, p, r, AN_MARGIN, &q) != 1) return false;
    if (!an_refract(d, a->r[0].n, 1.0, ni, &t) || an_first(a->r, a->n, p, t, AN_MARGIN, &q) != 2) return false;
    double c = fabs(an_dot(d, a->r[0].n));
    double f = an_schlick(c, ni);
    const scn_material *g = &a->s->materials[a->r[0].material];
    for (int k = 0; k < 3; k++) {
        if (lit)
            out[k] = f * an_ambient_lit(a->s, a->r[1].material, k) +
                     (1 - f) * g->tf[k] * an_ambient_lit(a->s, a->r[2].material, k);
        else
            out[k] = g->tf[k] * a->s->materials[a->r[2].material].kd[k];
    }
    if (F) *F = f;
    if (cos_out) *cos_out = c;
    return true;
}

/* Chain: 0 mirror A, 1 mirror B, 2 the target, 3 its backdrop. */
static const float an_ks_a[3] = { 0.9f, 0.8f, 0.7f }, an_kd_a[3] = { 0.1f, 0.3f, 0.2f };
static const float an_ks_b[3] = { 0.75f, 0.9f, 0.6f }, an_kd_b[3] = { 0.4f, 0.2f, 0.6f };
static const float an_target_kd[3] = { 1.0f, 0.9f, 0.2f }, an_backdrop_kd[3] = { 0.1f, 0.1f, 0.4f };
#define AN_TARGET_HALF 0.25

static inline an_scene an_chain_scene(void)
{
    an_scene a = { .s = scn_create(), .n = 4 };
    scn_scene *s = a.s;
    uint32_t ma = an_material(s, "mirror_a", SCN_MAT_MIRROR, an_kd_a, an_ks_a, NULL);
    uint32_t mb = an_material(s, "mirror_b", SCN_MAT_MIRROR, an_kd_b, an_ks_b, NULL);
    uint32_t tg = an_material(s, "target", SCN_MAT_DIFFUSE, an_target_kd, NULL, NULL);
    uint32_t bd = an_material(s, "backdrop", SCN_MAT_DIFFUSE, an_backdrop_kd, NULL, NULL);
    // A sends the eye's rays to +x, B sends them back to +z, a little
    // tilted each, so that the target's image moves both ways on screen.
    a.r[0] = an_rect_make(an_v(0, 0, -3), an_v(1, 0.05, 1), an_v(0, 1, 0), 0.8, 0.7, ma);
    a.r[1] = an_rect_make(an_v(3, 0.15, -3), an_v(-1, -0.04, 1), an_v(0, 1, 0), 0.9, 0.8, mb);
    a.r[2] = an_rect_make(an_v(2.85, 0.55, 3), an_v(0, 0, -1), an_v(0, 1, 0), AN_TARGET_HALF, AN_TARGET_HALF, tg);
    a.r[3] = an_rect_make(an_v(3, 0, 3.3), an_v(0, 0, -1), an_v(0, 1, 0), 6, 6, bd);
    an_scene_finish(s, "chain", a.r, a.n);
    an_set_view(&a, an_v(0, 0, 0), an_v(0.05, 0.02, -3), 40);
    return a;
}

/* What a pixel of the chain shows: 2 the target by A then B, 3 the backdrop
 * by A then B, 1 mirror B by A at the depth limit (depth 1), -1 anything
 * else, -2 too close to an edge to judge; *out its unlit value. */
static inline int an_chain_expect(const an_scene *a, double px, double py, int depth, double margin, double out[3])
{
    an_v3 d = an_pixel_ray(&a->cam, px, py), p, q, e;
    if (an_first(a->r, a->n, a->cam.eye, d, margin, &p) != 0) return -1;
    an_v3 d1 = an_reflect(d, a->r[0].n);
    int hb = an_first(a->r, a->n, p, d1, margin, &q);
    if (hb != 1) return hb == -2 ? -2 : -1;
    an_v3 d2 = an_reflect(d1, a->r[1].n);
    int ht = depth >= 2 ? an_first(a->r, a->n, q, d2, margin, &e) : 1;
    if (ht == -2) return -2;
    if (ht != 1 && ht != 2 && ht != 3) return -1;
    for (int k = 0; k < 3; k++) {
        double seen_in_b = ht == 1 ? 0 : ht == 2 ? an_target_kd[k] : an_backdrop_kd[k];
        double b = (1 - an_ks_b[k]) * an_kd_b[k] + an_ks_b[k] * seen_in_b;
        out[k] = (1 - an_ks_a[k]) * an_kd_a[k] + an_ks_a[k] * b;
    }
    return ht;
}

/* The target's centre seen by the eye through both mirrors: mirrored in B's
 * plane, then in A's. */
static inline an_v3 an_chain_virtual_target(const an_scene *a)
{
    an_v3 p = a->r[2].c;
    for (int m = 1; m >= 0; m--) p = an_madd(p, a->r[m].n, -2 * an_dot(an_sub(p, a->r[m].c), a->r[m].n));
    return p;
}

/* Mirror behind glass: 0 the pane, 1 the mirror, 2 the wall it reflects, 3 a
 * back wall for the rest. */
static const float an_mg_tf[3] = { 0.8f, 0.6f, 0.9f };
static const float an_mg_ks[3] = { 0.7f, 0.5f, 0.9f }, an_mg_kd[3] = { 0.2f, 0.9f, 0.1f };
static const float an_mg_wall[3] = { 0.9f, 0.3f, 0.5f };

static inline an_scene an_mirror_glass_scene(void)
{
    an_scene a = { .s = scn_create(), .n = 4 };
    scn_scene *s = a.s;
    uint32_t glass = an_material(s, "pane", SCN_MAT_GLASS, (float[3]){ 1, 0, 1 }, NULL, NULL);
    memcpy(s->materials[glass].tf, an_mg_tf, sizeof an_mg_tf);
    uint32_t mir = an_material(s, "mirror", SCN_MAT_MIRROR, an_mg_kd, an_mg_ks, NULL);
    uint32_t wall = an_material(s, "wall", SCN_MAT_DIFFUSE, an_mg_wall, NULL, NULL);
    uint32_t back = an_material(s, "back", SCN_MAT_DIFFUSE, (float[3]){ 0.1f, 0.1f, 0.1f }, NULL, NULL);
    const double deg = 25 * M_PI / 180;
    a.r[0] = an_rect_make(an_v(0, 0, -1), an_v(sin(deg), 0, cos(deg)), an_v(0, 1, 0), 0.7, 0.6, glass);
    a.r[1] = an_rect_make(an_v(-0.3, 0, -3.3), an_v(1, 0, 1), an_v(0, 1, 0), 1.2, 1.0, mir);
    a.r[2] = an_rect_make(an_v(3, 0, -2), an_v(-1, 0, 0), an_v(0, 1, 0), 4, 3, wall);
    a.r[3] = an_rect_make(an_v(0, 0, -8), an_v(0, 0, 1), an_v(0, 1, 0), 10, 6, back);
    an_scene_finish(s, "mirror-glass", a.r, a.n);
    an_set_view(&a, an_v(0, 0, 0), an_v(0, 0, -1), 40);
    return a;
}

/* A pixel through the pane onto the mirror and on to the wall: its unlit
 * value (depth 2), or the mirror's own share only (depth 1). */
static inline bool an_mirror_glass_expect(const an_scene *a, int px, int py, int depth, double out[3])
{
    an_v3 d = an_pixel_ray(&a->cam, px + 0.5, py + 0.5), p, q, e, t;
    if (an_first(a->r, a->n, a->cam.eye, d, AN_MARGIN, &p) != 0) return false;
    if (!an_refract(d, a->r[0].n, 1.0, a->s->materials[a->r[0].material].ni, &t)) return false;
    if (an_first(a->r, a->n, p, t, AN_MARGIN, &q) != 1) return false;
    an_v3 r = an_reflect(t, a->r[1].n);
    if (an_first(a->r, a->n, q, r, AN_MARGIN, &e) != 2) return false;
    for (int k = 0; k < 3; k++)
        out[k] = an_mg_tf[k] * ((1 - an_mg_ks[k]) * an_mg_kd[k] + (depth >= 2 ? an_mg_ks[k] * an_mg_wall[k] : 0));
    return true;
}

/* Highlight: 0 the floor y = 0, under one light. */
static const float an_hl_kd[3] = { 0.1f, 0.2f, 0.05f }, an_hl_ks[3] = { 0.5f, 0.4f, 0.3f };
#define AN_HL_NS 1000.0
#define AN_HL_AMBIENT 0.05
#define AN_HL_INTENSITY 12.0
static const double an_hl_light[3] = { 0.8, 2.5, -3.5 };
static const double an_hl_eye[3] = { 0, 1.5, 0 };

/* Where H = N on the floor: the eye mirrored below the floor, joined to the light. */
static inline an_v3 an_highlight_point(void)
{
    an_v3 l = an_v(an_hl_light[0], an_hl_light[1], an_hl_light[2]);
    an_v3 e = an_v(an_hl_eye[0], -an_hl_eye[1], an_hl_eye[2]);
    return an_madd(l, an_sub(e, l), l.y / (l.y - e.y));
}

static inline an_scene an_highlight_scene(void)
{
    an_scene a = { .s = scn_create(), .n = 1 };
    scn_scene *s = a.s;
    uint32_t floor = an_material(s, "floor", SCN_MAT_DIFFUSE, an_hl_kd, an_hl_ks, NULL);
    s->materials[floor].ns = (float)AN_HL_NS;
    a.r[0] = an_rect_make(an_v(0.5, 0, -2), an_v(0, 1, 0), an_v(0, 0, -1), 3, 3, floor);
    scn_add_light(s, &(scn_light){ .position = { (float)an_hl_light[0], (float)an_hl_light[1], (float)an_hl_light[2] },
                                   .color = { 1, 1, 1 },
                                   .intensity = (float)AN_HL_INTENSITY });
    for (int k = 0; k < 3; k++) s->ambient[k] = (float)AN_HL_AMBIENT;
    an_scene_finish(s, "highlight", a.r, a.n);
    // Aimed a little beside the highlight, so that it is not the centre pixel.
    an_v3 h = an_highlight_point();
    an_set_view(&a, an_v(an_hl_eye[0], an_hl_eye[1], an_hl_eye[2]), an_add(h, an_v(0.1, 0, 0.05)), 40);
    return a;
}

/* The floor's lit value at a pixel (linear), false where the pixel misses it. */
static inline bool an_highlight_expect(const an_scene *a, double px, double py, double out[3])
{
    an_v3 d = an_pixel_ray(&a->cam, px, py), p;
    if (an_first(a->r, a->n, a->cam.eye, d, 0, &p) != 0) return false;
    an_v3 N = an_v(0, 1, 0), V = an_mul(d, -1);
    an_v3 Lv = an_sub(an_v(an_hl_light[0], an_hl_light[1], an_hl_light[2]), p);
    double d2 = an_dot(Lv, Lv), ndl = an_dot(N, Lv) / sqrt(d2);
    an_v3 H = an_unit(an_add(an_unit(Lv), V));
    double sp = ndl > 0 ? pow(fmax(an_dot(N, H), 0), AN_HL_NS) : 0;
    for (int k = 0; k < 3; k++)
        out[k] = AN_HL_AMBIENT * an_hl_kd[k] + an_hl_kd[k] * AN_HL_INTENSITY * fmax(ndl, 0) / d2 +
                 an_hl_ks[k] * AN_HL_INTENSITY * sp / d2;
    return true;
}

/* ---- measuring an image against the expectations ------------------------------------ */
static inline const float *an_px(const float *img, int x, int y) { return &img[((size_t)y * AN_W + x) * 3]; }

typedef struct an_glass_report {
    int judged;                    /* pane pixels clear of every edge */
    double inc_min, inc_max;       /* their incidence, degrees */
    double worst_lit, worst_unlit, worst_cut; /* max |image - expected|, encoded */
    double closest_wrong;          /* the least change Ni = 1.33 would make to a judged pixel (lit, encoded) */
    double closest_missing;        /* the least change leaving out F R would make */
    double closest_no_one_minus_f; /* the least change F R + Tf T (no 1 - F) would make */
} an_glass_report;

/* lit: depth 1, lit; unlit: depth 1, unlit; cut: depth 0, lit. */
static inline an_glass_report an_measure_glass(const an_scene *a, const float *lit, const float *unlit,
                                               const float *cut)
{
    an_glass_report r = { .inc_min = 90, .closest_wrong = INFINITY, .closest_missing = INFINITY,
                          .closest_no_one_minus_f = INFINITY };
    const scn_material *g = &a->s->materials[a->r[0].material];
    for (int y = 0; y < AN_H; y++)
        for (int x = 0; x < AN_W; x++) {
            double e[3], u[3], w[3], F, c;
            if (!an_glass_expect(a, x, y, true, AN_GLASS_NI, e, &F, &c)) continue;
            an_glass_expect(a, x, y, false, AN_GLASS_NI, u, NULL, NULL);
            an_glass_expect(a, x, y, true, 1.33, w, NULL, NULL); // water's F0 (0.020) for glass's (0.040)
            r.judged++;
            double inc = acos(c) * 180 / M_PI;
            r.inc_min = fmin(r.inc_min, inc);
            r.inc_max = fmax(r.inc_max, inc);
            const float *pl = an_px(lit, x, y), *pu = an_px(unlit, x, y), *pc = an_px(cut, x, y);
            double wrong = 0, missing = 0, no_1mf = 0;
            for (int k = 0; k < 3; k++) {
                double T = g->tf[k] * an_ambient_lit(a->s, a->r[2].material, k);
                double R = an_ambient_lit(a->s, a->r[1].material, k);
                r.worst_lit = fmax(r.worst_lit, fabs(pl[k] - an_srgb(e[k])));
                r.worst_unlit = fmax(r.worst_unlit, fabs(pu[k] - u[k]));
                r.worst_cut = fmax(r.worst_cut, fabs(pc[k]));
                wrong = fmax(wrong, fabs(an_srgb(w[k]) - an_srgb(e[k])));
                missing = fmax(missing, fabs(an_srgb((1 - F) * T) - an_srgb(e[k])));
                no_1mf = fmax(no_1mf, fabs(an_srgb(F * R + T) - an_srgb(e[k])));
            }
            r.closest_wrong = fmin(r.closest_wrong, wrong);
            r.closest_missing = fmin(r.closest_missing, missing);
            r.closest_no_one_minus_f = fmin(r.closest_no_one_minus_f, no_1mf);
        }
    return r;
}

static inline void an_glass_print(const char *who, const an_glass_report *r)
{
    printf("# %s, glass pane: %d pixels at incidence %.1f..%.1f deg; worst |image - expected| lit %.2e, unlit %.2e, "
           "depth 0 %.2e; Ni 1.33 would move each by %.4f at least, no F R by %.4f, no (1 - F) by %.4f\n",
           who, r->judged, r->inc_min, r->inc_max, r->worst_lit, r->worst_unlit, r->worst_cut, r->closest_wrong,
           r->closest_missing, r->closest_no_one_minus_f);
}

typedef struct an_chain_report {
    int judged;                  /* pixels clear of edges whose path is A then B */
    double worst;                /* max |image - expected| over them */
    int measured, expected;      /* pixels showing the target (by colour) / whose own path reaches it */
    int differ;                  /* pixels where the two disagree */
    double cx, cy, ex, ey;       /* the centroids of both */
    double px, py;               /* the target's centre, mirrored in B then A, projected */
} an_chain_report;

/* An unlit image of the chain at `depth`. */
static inline an_chain_report an_measure_chain(const an_scene *a, const float *img, int depth)
{
    an_chain_report r = { 0 };
    double tv[3];
    // The target through both mirrors: (1 - KsA) KdA + KsA ((1 - KsB) KdB + KsB Kd).
    for (int k = 0; k < 3; k++)
        tv[k] = (1 - an_ks_a[k]) * an_kd_a[k] +
                an_ks_a[k] * ((1 - an_ks_b[k]) * an_kd_b[k] + an_ks_b[k] * an_target_kd[k]);
    for (int y = 0; y < AN_H; y++)
        for (int x = 0; x < AN_W; x++) {
            const float *p = an_px(img, x, y);
            double e[3];
            int what = an_chain_expect(a, x + 0.5, y + 0.5, depth, 0, e);
            bool shows = fabs(p[0] - tv[0]) < 0.02 && fabs(p[1] - tv[1]) < 0.02 && fabs(p[2] - tv[2]) < 0.02;
            if (shows) r.cx += x + 0.5, r.cy += y + 0.5, r.measured++;
            if (what == 2) r.ex += x + 0.5, r.ey += y + 0.5, r.expected++;
            if (shows != (what == 2)) r.differ++;
            if (an_chain_expect(a, x + 0.5, y + 0.5, depth, AN_MARGIN, e) < 1) continue;
            r.judged++;
            for (int k = 0; k < 3; k++) r.worst = fmax(r.worst, fabs(p[k] - e[k]));
        }
    if (r.measured) r.cx /= r.measured, r.cy /= r.measured;
    if (r.expected) r.ex /= r.expected, r.ey /= r.expected;
    an_project(&a->cam, an_chain_virtual_target(a), &r.px, &r.py);
    return r;
}

static inline void an_chain_print(const char *who, int depth, const an_chain_report *r)
{
    printf("# %s, mirror chain depth %d: %d pixels judged, worst |image - expected| %.2e; target pixels %d shown, %d "
           "expected, %d differ; centroid (%.3f, %.3f), expected (%.3f, %.3f), centre projected (%.3f, %.3f)\n",
           who, depth, r->judged, r->worst, r->measured, r->expected, r->differ, r->cx, r->cy, r->ex, r->ey, r->px,
           r->py);
}

typedef struct an_mg_report {
    int judged;
    double worst;
    double least_own;            /* the smallest own share Tf (1 - Ks) Kd of a channel */
} an_mg_report;

static inline an_mg_report an_measure_mirror_glass(const an_scene *a, const float *img, int depth)
{
    an_mg_report r = { .least_own = INFINITY };
    for (int k = 0; k < 3; k++) r.least_own = fmin(r.least_own, an_mg_tf[k] * (1 - an_mg_ks[k]) * an_mg_kd[k]);
    for (int y = 0; y < AN_H; y++)
        for (int x = 0; x < AN_W; x++) {
            double e[3];
            if (!an_mirror_glass_expect(a, x, y, depth, e)) continue;
            r.judged++;
            const float *p = an_px(img, x, y);
            for (int k = 0; k < 3; k++) r.worst = fmax(r.worst, fabs(p[k] - e[k]));
        }
    return r;
}

typedef struct an_hl_report {
    int bx, by;                  /* the image's brightest pixel (sum of channels) */
    int ex, ey;                  /* the expectation's */
    double hx, hy;               /* H = N projected */
    double value[3], expect[3];  /* at the brightest pixel, encoded */
    double worst;                /* max |image - expected| over the floor */
    double ndl;                  /* N.L at H = N */
} an_hl_report;

static inline an_hl_report an_measure_highlight(const an_scene *a, const float *img)
{
    an_hl_report r = { .bx = -1, .by = -1, .ex = -1, .ey = -1 };
    double best_m = -1, best_e = -1;
    for (int y = 0; y < AN_H; y++)
        for (int x = 0; x < AN_W; x++) {
            double e[3];
            if (!an_highlight_expect(a, x + 0.5, y + 0.5, e)) continue;
            const float *p = an_px(img, x, y);
            double sm = 0, se = 0;
            for (int k = 0; k < 3; k++) {
                r.worst = fmax(r.worst, fabs(p[k] - an_srgb(e[k])));
                sm += p[k];
                se += e[k];
            }
            if (sm > best_m) best_m = sm, r.bx = x, r.by = y;
            if (se > best_e) best_e = se, r.ex = x, r.ey = y;
        }
    an_v3 h = an_highlight_point(), lv = an_sub(an_v(an_hl_light[0], an_hl_light[1], an_hl_light[2]), h);
    an_project(&a->cam, h, &r.hx, &r.hy);
    r.ndl = lv.y / an_len(lv);
    double e[3];
    an_highlight_expect(a, r.bx + 0.5, r.by + 0.5, e);
    const float *p = an_px(img, r.bx, r.by);
    for (int k = 0; k < 3; k++) r.value[k] = p[k], r.expect[k] = an_srgb(e[k]);
    return r;
}

static inline void an_highlight_print(const char *who, const an_hl_report *r)
{
    printf("# %s, highlight: brightest pixel (%d, %d), expected (%d, %d), H = N at (%.3f, %.3f); there "
           "(%.5f %.5f %.5f), expected (%.5f %.5f %.5f); worst |image - expected| %.2e over the floor; "
           "N.L at H = N %.3f\n",
           who, r->bx, r->by, r->ex, r->ey, r->hx, r->hy, r->value[0], r->value[1], r->value[2], r->expect[0],
           r->expect[1], r->expect[2], r->worst, r->ndl);
}

#endif
