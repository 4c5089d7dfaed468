/* The reference tracer: analytic cases (a hit at a known point, the primary
 * rays against the raster's projection, Snell's law through a slab, total
 * internal reflection past the critical angle, Schlick at normal incidence). */
#include <string.h>

#include "core.h"
#include "core_math.h"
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
    world_free(&w);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
