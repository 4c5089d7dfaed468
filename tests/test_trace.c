/* The reference tracer: analytic cases (a hit at a known point, the primary
 * rays against the raster's projection, Snell's law through a slab, total
 * internal reflection past the critical angle, Schlick at normal incidence). */
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "analytic.h"
#include "t.h"
#include "trc.h"

static uint32_t vtx(scn_scene *s, float x, float y, float z, float nx, float ny, float nz)
{
    scn_vertex v = { .pos = { x, y, z }, .normal = { nx, ny, nz } };
    return scn_add_vertex(s, &v);
}

/* An axis-aligned box of one material, faces wound outwards. */
static void box(scn_scene *s, uint32_t mat, uint32_t obj, const float lo[3], const float hi[3])
{
    float p[8][3];
    for (int i = 0; i < 8; i++) {
        p[i][0] = (i & 1) ? hi[0] : lo[0];
        p[i][1] = (i & 2) ? hi[1] : lo[1];
        p[i][2] = (i & 4) ? hi[2] : lo[2];
    }
    const int f[6][4] = { { 0, 2, 3, 1 }, { 4, 5, 7, 6 }, { 0, 1, 5, 4 }, { 2, 6, 7, 3 }, { 0, 4, 6, 2 }, { 1, 3, 7, 5 } };
    const float n[6][3] = { { 0, 0, -1 }, { 0, 0, 1 }, { 0, -1, 0 }, { 0, 1, 0 }, { -1, 0, 0 }, { 1, 0, 0 } };
    for (int k = 0; k < 6; k++) {
        uint32_t ix[4];
        for (int j = 0; j < 4; j++) ix[j] = vtx(s, p[f[k][j]][0], p[f[k][j]][1], p[f[k][j]][2], n[k][0], n[k][1], n[k][2]);
        scn_add_triangle(s, ix[0], ix[1], ix[2], mat, obj);
        scn_add_triangle(s, ix[0], ix[2], ix[3], mat, obj);
    }
}

typedef struct world {
    scn_scene *s;
    ray_world *rays;
    scn_pose pose;
    trc_ctx ctx;
} world;

static void world_finish(world *w, bool lit)
{
    char err[256];
    CORE_ASSERT(scn_finalize(w->s, err, sizeof err) == CORE_OK);
    CORE_ASSERT(ray_world_create(w->s, 1, &w->rays, err, sizeof err) == CORE_OK);
    scn_pose_init(&w->pose, w->s);
    ray_thread_init();
    w->ctx = (trc_ctx){ .scene = w->s, .rays = w->rays, .pose = &w->pose, .lit = lit, .max_depth = 4 };
}

static void world_free(world *w)
{
    scn_pose_deinit(&w->pose);
    ray_world_destroy(w->rays);
    scn_destroy(w->s);
}

/* A glass slab 0.1 m thick (z in [-1.1, -1.0]) in front of a wall at z = -3. */
static void slab_world(world *w, float ni)
{
    w->s = scn_create();
    uint32_t glass = scn_add_material(w->s, &(scn_material){ .name = "glass", .kind = SCN_MAT_GLASS, .ni = ni,
                                                              .tf = { 1, 1, 1 }, .texture = -1 });
    uint32_t wall = scn_add_material(w->s, &(scn_material){ .name = "wall", .kd = { 0.5f, 0.5f, 0.5f }, .texture = -1 });
    box(w->s, glass, scn_add_object(w->s, "slab"), (float[3]){ -40, -40, -1.1f }, (float[3]){ 40, 40, -1.0f });
    box(w->s, wall, scn_add_object(w->s, "wall"), (float[3]){ -50, -50, -3.1f }, (float[3]){ 50, 50, -3.0f });
    world_finish(w, false);
}

T_TEST(a_primary_ray_hits_the_point_it_aims_at)
{
    world w;
    slab_world(&w, 1.5f);
    scn_view v = { .eye = { 0, 0, 0 }, .at = { 0, 0, -1 }, .up = { 0, 1, 0 }, .fov_deg = 60 };
    float org[3], dir[3], tnear;
    trc_primary(&v, 101, 101, 50.5f, 50.5f, org, dir, &tnear); // the centre of the middle pixel
    T_ASSERT_NEAR(dir[2], -1, 1e-6);
    T_ASSERT_NEAR(tnear, CORE_NEAR, 1e-7);
    trc_surface s;
    T_ASSERT(trc_hit(&w.ctx, org, dir, 0, TRC_FAR, &s));
    T_ASSERT_NEAR(s.t, 1.0, 1e-5);
    T_ASSERT_NEAR(s.pos[2], -1.0, 1e-5);
    T_ASSERT_EQ(w.s->materials[s.material].kind, SCN_MAT_GLASS);
    T_ASSERT_NEAR(s.ng[2], 1, 1e-6); // the slab's outward face
    world_free(&w);
}

T_TEST(primary_rays_land_on_their_pixels_under_the_raster_projection)
{
    scn_view v = { .eye = { 1, 2, 3 }, .at = { -2, 1.5f, -4 }, .up = { 0, 1, 0 }, .fov_deg = 50 };
    mat4 proj, view, vp;
    core_perspective(v.fov_deg, 320.0f / 200.0f, CORE_NEAR, CORE_FAR, proj);
    core_look_at(v.eye, v.at, v.up, view);
    glm_mat4_mul(proj, view, vp);
    const float px[4][2] = { { 0.5f, 0.5f }, { 319.5f, 0.5f }, { 160.5f, 100.5f }, { 17.25f, 188.75f } };
    for (int i = 0; i < 4; i++) {
        float org[3], dir[3], tn;
        trc_primary(&v, 320, 200, px[i][0], px[i][1], org, dir, &tn);
        vec4 p = { org[0] + 5 * dir[0], org[1] + 5 * dir[1], org[2] + 5 * dir[2], 1 }, c;
        glm_mat4_mulv(vp, p, c);
        T_ASSERT_NEAR((c[0] / c[3] * 0.5f + 0.5f) * 320, px[i][0], 1e-3);
        T_ASSERT_NEAR((c[1] / c[3] * 0.5f + 0.5f) * 200, px[i][1], 1e-3);
        // The near plane cuts the ray where the view depth is CORE_NEAR.
        vec4 q = { org[0] + tn * dir[0], org[1] + tn * dir[1], org[2] + tn * dir[2], 1 }, e;
        glm_mat4_mulv(view, q, e);
        T_ASSERT_NEAR(-e[2], CORE_NEAR, 1e-6);
    }
}

T_TEST(snell_through_a_slab_bends_and_shifts_the_ray_in_parallel)
{
    const float ni = 1.5f, thick = 0.1f;
    world w;
    slab_world(&w, ni);
    for (int deg = 0; deg <= 80; deg += 20) {
        float a = glm_rad((float)deg);
        float org[3] = { 0, 0, 0 }, dir[3] = { sinf(a), 0, -cosf(a) };
        trc_surface s1, s2;
        T_ASSERT(trc_hit(&w.ctx, org, dir, 0, TRC_FAR, &s1));
        trc_bounce in, out;
        trc_refract(&w.ctx, &s1, dir, &in);
        T_ASSERT(!in.reflected);
        // Snell: sin(theta1) = n sin(theta2).
        T_ASSERT_NEAR(sinf(a), ni * in.dir[0], 1e-5);
        T_ASSERT(trc_hit(&w.ctx, in.org, in.dir, 0, TRC_FAR, &s2));
        T_ASSERT_NEAR(s2.pos[2], -1.1, 1e-4);
        trc_refract(&w.ctx, &s2, in.dir, &out);
        T_ASSERT(!out.reflected);
        for (int k = 0; k < 3; k++) T_ASSERT_NEAR(out.dir[k], dir[k], 1e-5); // leaves parallel
        // The lateral shift: t sin(a - b) / cos(b).
        float b = asinf(sinf(a) / ni);
        float expect_x = tanf(a) * 1.0f + thick * tanf(b);
        T_ASSERT_NEAR(s2.pos[0], expect_x, 1e-4);
    }
    world_free(&w);
}

T_TEST(total_internal_reflection_beyond_the_critical_angle)
{
    const float ni = 1.5f;
    world w;
    slab_world(&w, ni);
    float crit = asinf(1.0f / ni); // 41.8 degrees
    // From inside the slab towards its front face (z = -1.0, normal +z).
    for (int k = -1; k <= 1; k += 2) {
        float a = crit + (float)k * glm_rad(2);
        float org[3] = { 0, 0, -1.05f }, dir[3] = { sinf(a), 0, cosf(a) };
        trc_surface s;
        T_ASSERT(trc_hit(&w.ctx, org, dir, 0, TRC_FAR, &s));
        trc_bounce b;
        trc_refract(&w.ctx, &s, dir, &b);
        if (k < 0) {
            T_ASSERT(!b.reflected && !b.total);
            T_ASSERT_NEAR(b.dir[0], ni * sinf(a), 1e-5);
            T_ASSERT(b.fresnel > 0 && b.fresnel < 1);
        } else {
            T_ASSERT(b.reflected && b.total);
            T_ASSERT_NEAR(b.fresnel, 1, 1e-9);
            T_ASSERT_NEAR(b.dir[0], dir[0], 1e-5);
            T_ASSERT_NEAR(b.dir[2], -dir[2], 1e-5);
        }
    }
    world_free(&w);
}

T_TEST(schlick_at_normal_incidence_is_the_reflectance_of_the_interface)
{
    world w;
    slab_world(&w, 1.5f);
    float org[3] = { 0, 0, 0 }, dir[3] = { 0, 0, -1 };
    trc_surface s;
    T_ASSERT(trc_hit(&w.ctx, org, dir, 0, TRC_FAR, &s));
    trc_bounce b;
    trc_refract(&w.ctx, &s, dir, &b);
    T_ASSERT_NEAR(b.fresnel, 0.04, 1e-6); // ((1.5 - 1) / (1.5 + 1))^2
    world_free(&w);
}

/* The slab seen straight on, lit: at each interface Schlick's F0 = 0.04
 * reflects and (1 - F0) Tf goes through, the reflections inside the slab
 * bouncing between its faces until the depth limit cuts them (glass there:
 * black). This file's own recursion over the three kinds of hit a ray along
 * the axis can make. */
typedef struct slab_light {
    double f, t[3], wall[3], bg[3];
    int depth;
} slab_light;

static double slab_front_out(const slab_light *L, int k, int events);
static double slab_back_in(const slab_light *L, int k, int events);
/* The front face from inside, going out: through to the background, or back. */
static double slab_front_in(const slab_light *L, int k, int events)
{
    return events >= L->depth ? 0 : L->t[k] * L->bg[k] + L->f * slab_back_in(L, k, events + 1);
}
/* The back face from inside: through to the wall, or back to the front. */
static double slab_back_in(const slab_light *L, int k, int events)
{
    return events >= L->depth ? 0 : L->t[k] * L->wall[k] + L->f * slab_front_in(L, k, events + 1);
}
/* The front face from outside: the background by reflection, or into the slab. */
static double slab_front_out(const slab_light *L, int k, int events)
{
    return events >= L->depth ? 0 : L->f * L->bg[k] + L->t[k] * slab_back_in(L, k, events + 1);
}

T_TEST(unlit_glass_shows_tf_times_what_is_behind_and_lit_adds_the_reflection)
{
    world w;
    slab_world(&w, 1.5f);
    w.s->materials[0].tf[0] = 0.5f; // the slab tints red by half (scene not yet shared)
    float org[3] = { 0, 0, 0 }, dir[3] = { 0, 0, -1 }, c[3];
    trc_radiance(&w.ctx, org, dir, 0, 0, 1.0f, c);
    // Two interfaces: Tf twice. Behind: the wall's Kd 0.5.
    T_ASSERT_NEAR(c[0], 0.5 * 0.5 * 0.5, 1e-5);
    T_ASSERT_NEAR(c[1], 0.5, 1e-5);
    w.ctx.max_depth = 1; // the exit is cut: glass shows black
    trc_radiance(&w.ctx, org, dir, 0, 0, 1.0f, c);
    T_ASSERT_NEAR(c[1], 0, 1e-6);
    // Lit, with an ambient term to light the wall and a background to reflect.
    const float ambient[3] = { 0.3f, 0.6f, 0.9f }, bg[3] = { 0.2f, 0.4f, 0.6f };
    memcpy(w.s->ambient, ambient, sizeof ambient);
    memcpy(w.s->background, bg, sizeof bg);
    w.ctx.lit = true;
    double worst = 0, closest_wrong = INFINITY;
    for (int depth = 1; depth <= 5; depth++) {
        w.ctx.max_depth = depth;
        trc_radiance(&w.ctx, org, dir, 0, 0, 1.0f, c);
        slab_light L = { .f = 0.04, .depth = depth }; // ((1.5 - 1) / (1.5 + 1))^2
        slab_light W = L;
        W.f = (0.33 / 2.33) * (0.33 / 2.33); // what a wrong index (water's) would give
        for (int k = 0; k < 3; k++) {
            L.t[k] = (1 - L.f) * w.s->materials[0].tf[k];
            W.t[k] = (1 - W.f) * w.s->materials[0].tf[k];
            L.wall[k] = W.wall[k] = ambient[k] * 0.5; // ambient x Kd
            L.bg[k] = W.bg[k] = bg[k];
        }
        for (int k = 0; k < 3; k++) {
            double expect = slab_front_out(&L, k, 0);
            worst = fmax(worst, fabs(c[k] - expect));
            closest_wrong = fmin(closest_wrong, fabs(slab_front_out(&W, k, 0) - expect));
            T_ASSERT_NEAR(c[k], expect, 1e-5);
        }
    }
    printf("# lit slab, depth 1..5: worst |tracer - expected| %.2e; water's index would move a channel by %.2e at "
           "least\n", worst, closest_wrong);
    // Tolerance 1e-5 (measured 4e-8: float rounding), a 250th of what a
    // wrong index changes.
    T_ASSERT(closest_wrong > 1e-4);
    world_free(&w);
}

/* ---- analytic scenes (tests/analytic.h): expected pixels in closed form ---- */
/* The tracer's image of an analytic scene, before rounding (encoded). */
static float *an_trace(const an_scene *a, bool lit, int depth)
{
    char err[256];
    ray_world *rays = NULL;
    CORE_ASSERT(ray_world_create(a->s, 1, &rays, err, sizeof err) == CORE_OK);
    scn_pose pose;
    scn_pose_init(&pose, a->s);
    ray_thread_init();
    trc_ctx c = { .scene = a->s, .rays = rays, .pose = &pose, .lit = lit, .max_depth = depth };
    float *rgb = core_malloc((size_t)AN_W * AN_H * 3 * sizeof(float));
    trc_render(&c, &a->view, &(trc_image_desc){ .width = AN_W, .height = AN_H, .threads = 1, .rgb = rgb }, NULL);
    scn_pose_deinit(&pose);
    ray_world_destroy(rays);
    return rgb;
}

T_TEST(lit_glass_at_sixty_degrees_is_schlick_f_of_the_reflection_plus_the_rest_tf_times_the_refraction)
{
    an_scene a = an_glass_scene();
    float *lit = an_trace(&a, true, 1), *unlit = an_trace(&a, false, 1), *cut = an_trace(&a, true, 0);
    an_glass_report r = an_measure_glass(&a, lit, unlit, cut);
    an_glass_print("tracer", &r);
    T_ASSERT(r.judged > 20000);
    T_ASSERT(r.inc_min < 40 && r.inc_max > 65); // 60 degrees well inside
    // Tolerance 1e-5 encoded (measured 1.4e-7 lit, 0 unlit: float rounding),
    // a thousandth of the least that water's index (F0 0.020 for 0.040)
    // changes (0.018) or that leaving out a term does.
    T_ASSERT(r.closest_wrong > 0.01 && r.closest_missing > 0.01 && r.closest_no_one_minus_f > 0.01);
    T_ASSERT_LE(r.worst_lit, 1e-5);
    T_ASSERT_LE(r.worst_unlit, 1e-5);
    T_ASSERT_LE(r.worst_cut, 0); // the depth limit at the pane: black
    core_free(lit);
    core_free(unlit);
    core_free(cut);
    scn_destroy(a.s);
}

T_TEST(a_mirror_seen_in_a_mirror_shows_the_target_where_the_double_reflection_puts_it)
{
    an_scene a = an_chain_scene();
    for (int depth = 1; depth <= 2; depth++) {
        float *img = an_trace(&a, false, depth);
        an_chain_report r = an_measure_chain(&a, img, depth);
        an_chain_print("tracer", depth, &r);
        T_ASSERT(r.judged > 5000);
        // Tolerance 1e-5 (measured 4e-9 at depth 1, 2e-8 at 2: float
        // rounding); the smallest own share here, (1 - KsA) KdA = 0.01, is a
        // thousand times that.
        T_ASSERT_LE(r.worst, 1e-5);
        if (depth == 1) {
            T_ASSERT_EQ(r.measured, 0); // B at the depth limit shows its own share only
        } else {
            T_ASSERT(r.expected > 100);
            T_ASSERT_EQ(r.differ, 0); // measured 0: no pixel centre falls on the image's edge
            // The target is 0.5 m at 12 m (191 pixels): its centre projects
            // within a tenth of a pixel of its image's centroid (measured
            // 0.05 px each way; perspective).
            T_ASSERT_NEAR(r.cx, r.px, 0.1);
            T_ASSERT_NEAR(r.cy, r.py, 0.1);
        }
        core_free(img);
    }
    scn_destroy(a.s);
}

T_TEST(a_mirror_seen_through_glass_shows_tf_times_its_blend_unlit)
{
    an_scene a = an_mirror_glass_scene();
    for (int depth = 1; depth <= 2; depth++) {
        float *img = an_trace(&a, false, depth);
        an_mg_report r = an_measure_mirror_glass(&a, img, depth);
        printf("# tracer, mirror behind glass depth %d: %d pixels, worst |image - expected| %.2e\n", depth, r.judged,
               r.worst);
        T_ASSERT(r.judged > 5000);
        // Tolerance 1e-5 (measured 0: products of the same float constants);
        // the mirror's own share Tf (1 - Ks) Kd is 0.009 in blue.
        T_ASSERT(r.least_own > 1e-3);
        T_ASSERT_LE(r.worst, 1e-5);
        core_free(img);
    }
    scn_destroy(a.s);
}

T_TEST(a_blinn_phong_highlight_peaks_where_the_half_vector_is_the_normal)
{
    an_scene a = an_highlight_scene();
    float *img = an_trace(&a, true, 1);
    an_hl_report r = an_measure_highlight(&a, img);
    an_highlight_print("tracer", &r);
    T_ASSERT_EQ(r.bx, r.ex);
    T_ASSERT_EQ(r.by, r.ey);
    // The peak pixel holds the H = N point (measured 0.41 and 0.36 px from
    // its centre): at Ns = 1000 the 1 / d^2 and diffuse terms move the
    // maximum by less than a pixel.
    T_ASSERT_EQ(r.bx, (int)floor(r.hx));
    T_ASSERT_EQ(r.by, (int)floor(r.hy));
    // Tolerance 1e-4 encoded (measured 3.5e-5: float powf at Ns = 1000);
    // N.L at the peak is 0.74, so a highlight scaled by it, or normalised
    // by (Ns + 8) / 8 pi, is off by a tenth or more.
    T_ASSERT(r.ndl < 0.8);
    T_ASSERT_LE(r.worst, 1e-4);
    core_free(img);
    scn_destroy(a.s);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
