/* Leak tests: nothing behind a mirror ever shows.
 *
 * A sentinel object is put behind every planar mirror (between the mirror
 * and its wall, or inside a closed box whose front face is the mirror). Each
 * pose is rendered twice, with the sentinel in two different colours; any
 * pixel that differs saw the sentinel -- directly, through a reflection, or
 * blended into one -- and fails the test. Poses include the eye a millimetre
 * from the mirror, grazing views along it, and deep recursion.
 */
#include <stdio.h>

#include "gpu_util.h"
#include "lvl.h"
#include "ray.h"

#define LW 200
#define LH 150

typedef struct pair {
    scn_scene *a, *b; /* sentinel magenta / green */
    gpu_ctx ca, cb;
} pair;

static void pair_begin(pair *p)
{
    gpu_ctx_begin(&p->ca, p->a, LW, LH, 1);
    gpu_ctx_begin(&p->cb, p->b, LW, LH, 1);
}

static void pair_end(pair *p)
{
    gpu_ctx_end(&p->ca);
    gpu_ctx_end(&p->cb);
    scn_destroy(p->a);
    scn_destroy(p->b);
}

/* Renders a pose both ways; returns the number of pixels that differ. */
static uint32_t leak_pixels(pair *p, const scn_view *v, int depth, const char *tag)
{
    rdr_settings set = { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_UNLIT, .depth = depth };
    img ia = gpu_ctx_render(&p->ca, v, set, NULL), ib = gpu_ctx_render(&p->cb, v, set, NULL);
    uint32_t n = 0;
    for (size_t i = 0; i < (size_t)LW * LH; i++)
        if (memcmp(&ia.px[i * 4], &ib.px[i * 4], 3) != 0) n++;
    if (n) {
        printf("# leak: %u pixels at %s, eye %.4f %.4f %.4f at %.4f %.4f %.4f\n", n, tag, (double)v->eye[0],
               (double)v->eye[1], (double)v->eye[2], (double)v->at[0], (double)v->at[1], (double)v->at[2]);
        img_dump(&ia, "leak_a");
        img_dump(&ib, "leak_b");
    }
    img_free(&ia);
    img_free(&ib);
    return n;
}

static uint32_t sentinel_material(scn_scene *s, int which)
{
    scn_material m = { .name = "sentinel", .kind = SCN_MAT_DIFFUSE, .texture = -1 };
    if (which == 0) {
        m.kd[0] = 1, m.kd[1] = 0, m.kd[2] = 1;
    } else {
        m.kd[0] = 0, m.kd[1] = 1, m.kd[2] = 0;
    }
    return scn_add_material(s, &m);
}

/* ---- the gallery, a sentinel behind each of its mirrors ------------------------- */
typedef struct mirror_frame {
    vec3 centre, n, u, v; /* n: unit normal towards the room; u, v: in-plane axes */
    float hu, hv;         /* half extents along u, v */
} mirror_frame;

static scn_scene *gallery_with_sentinels(const scn_scene *g, const mirror_frame *mf, uint32_t nm, int which)
{
    scn_scene *s = scn_copy_raw(g);
    uint32_t mat = sentinel_material(s, which);
    uint32_t obj = scn_add_object(s, "sentinels");
    for (uint32_t i = 0; i < nm; i++) {
        // 1 cm behind the mirror (the wall is 2 cm behind), 85 % of its size.
        vec3 c, du, dv, p[4];
        glm_vec3_copy((float *)mf[i].centre, c);
        glm_vec3_muladds((float *)mf[i].n, -0.01f, c);
        glm_vec3_scale((float *)mf[i].u, mf[i].hu * 0.85f, du);
        glm_vec3_scale((float *)mf[i].v, mf[i].hv * 0.85f, dv);
        for (int k = 0; k < 4; k++) {
            glm_vec3_copy(c, p[k]);
            glm_vec3_muladds(du, (k == 0 || k == 3) ? -1.0f : 1.0f, p[k]);
            glm_vec3_muladds(dv, k < 2 ? -1.0f : 1.0f, p[k]);
        }
        uint32_t ix[4];
        for (int k = 0; k < 4; k++) {
            scn_vertex sv = { .pos = { p[k][0], p[k][1], p[k][2] },
                              .normal = { mf[i].n[0], mf[i].n[1], mf[i].n[2] } };
            ix[k] = scn_add_vertex(s, &sv);
        }
        scn_add_triangle(s, ix[0], ix[1], ix[2], mat, obj);
        scn_add_triangle(s, ix[0], ix[2], ix[3], mat, obj);
    }
    char err[256];
    CORE_ASSERT(scn_finalize(s, err, sizeof err) == CORE_OK);
    return s;
}

T_TEST(no_sentinel_behind_any_gallery_mirror_shows_from_any_pose)
{
    gpu_sys();
    char path[SCN_PATH_MAX], err[1024];
    scn_scene *g = NULL;
    T_ASSERT_EQ(lvl_resolve("gallery", path, sizeof path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(lvl_load(path, &g, err, sizeof err), CORE_OK);
    ray_world *rw;
    T_ASSERT_EQ(ray_world_create(g, 1, &rw, err, sizeof err), CORE_OK);
    ray_thread_init();
    mirror_frame mf[16];
    uint32_t nm = 0;
    for (uint32_t i = 0; i < g->portal_count && nm < 16; i++) {
        const scn_portal *p = &g->portals[i];
        if (!scn_portal_is_planar_mirror(p)) continue;
        mirror_frame *f = &mf[nm++];
        vec3 n = { p->plane[0], p->plane[1], p->plane[2] };
        glm_vec3_add((float *)p->bmin, (float *)p->bmax, f->centre);
        glm_vec3_scale(f->centre, 0.5f, f->centre);
        // The wall side is the one with something within 5 cm.
        vec3 o;
        glm_vec3_copy(f->centre, o);
        glm_vec3_muladds(n, 1e-3f, o);
        ray_hit h;
        bool wall_ahead = ray_cast(rw, o, n, 0, 0.05f, &h);
        if (wall_ahead) glm_vec3_negate(n);
        glm_vec3_copy(n, f->n);
        // In-plane axes: vertical and horizontal for wall mirrors.
        vec3 up = { 0, 1, 0 };
        if (fabsf(n[1]) > 0.9f) glm_vec3_copy((vec3){ 1, 0, 0 }, up);
        glm_vec3_cross(up, n, f->u);
        glm_vec3_normalize(f->u);
        glm_vec3_cross(n, f->u, f->v);
        vec3 ext;
        glm_vec3_sub((float *)p->bmax, (float *)p->bmin, ext);
        f->hu = fabsf(glm_vec3_dot(ext, f->u)) * 0.5f;
        f->hv = fabsf(glm_vec3_dot(ext, f->v)) * 0.5f;
        T_ASSERT(f->hu > 0.1f && f->hv > 0.1f);
    }
    T_ASSERT(nm >= 4);
    ray_world_destroy(rw);

    pair pp = { .a = gallery_with_sentinels(g, mf, nm, 0), .b = gallery_with_sentinels(g, mf, nm, 1) };
    pair_begin(&pp);
    const float dists[] = { 0.001f, 0.004f, 0.03f, 0.4f, 1.2f };
    const float offs[][2] = { { 0, 0 }, { 0.4f, -0.35f } };
    uint32_t poses = 0, leaks = 0;
    for (uint32_t i = 0; i < nm; i++) {
        const mirror_frame *f = &mf[i];
        for (size_t di = 0; di < CORE_COUNTOF(dists); di++)
            for (size_t oi = 0; oi < CORE_COUNTOF(offs); oi++) {
                vec3 eye;
                glm_vec3_copy((float *)f->centre, eye);
                glm_vec3_muladds((float *)f->u, offs[oi][0] * f->hu, eye);
                glm_vec3_muladds((float *)f->v, offs[oi][1] * f->hv, eye);
                glm_vec3_muladds((float *)f->n, dists[di], eye);
                // Straight at the mirror, then grazing along it four ways (10 degrees).
                vec3 dirs[5];
                glm_vec3_negate_to((float *)f->n, dirs[0]);
                const float s10 = sinf(glm_rad(10)), c10 = cosf(glm_rad(10));
                for (int k = 0; k < 4; k++) {
                    const float *t = k < 2 ? f->u : f->v;
                    float sign = k % 2 ? -1.0f : 1.0f;
                    glm_vec3_scale((float *)t, sign * c10, dirs[k + 1]);
                    glm_vec3_muladds((float *)f->n, -s10, dirs[k + 1]);
                }
                for (int k = 0; k < 5; k++) {
                    scn_view v = { .up = { 0, 1, 0 }, .fov_deg = 70 };
                    glm_vec3_copy(eye, v.eye);
                    glm_vec3_add(eye, dirs[k], v.at);
                    if (fabsf(dirs[k][1]) > 0.99f) glm_vec3_copy((vec3){ 0, 0, 1 }, v.up);
                    char tag[96];
                    snprintf(tag, sizeof tag, "mirror %u dist %.3f off %zu dir %d", i, (double)dists[di], oi, k);
                    leaks += leak_pixels(&pp, &v, k == 0 && di == 3 ? 8 : 3, tag) ? 1 : 0;
                    poses++;
                }
            }
    }
    printf("# gallery: %u mirrors, %u poses, %u with sentinel pixels\n", nm, poses, leaks);
    T_ASSERT_EQ(leaks, 0);
    pair_end(&pp);
    scn_destroy(g);
    gpu_assert_no_validation_messages();
}

/* ---- mirror boxes: the mirror is the front face of a closed box ---------------- */
static scn_scene *boxes_scene(int which)
{
    scn_scene *s = scn_create();
    snprintf(s->path, sizeof s->path, "mirror-boxes");
    bld b;
    bld_init(&b, s);
    uint32_t wall = bld_mat(&b, "wall", SCN_MAT_DIFFUSE, 0.6f, 0.6f, 0.5f, 0);
    uint32_t floor = bld_mat(&b, "floor", SCN_MAT_DIFFUSE, 0.3f, 0.4f, 0.5f, 0);
    uint32_t side = bld_mat(&b, "side", SCN_MAT_DIFFUSE, 0.5f, 0.3f, 0.2f, 0);
    scn_material mm = { .name = "mirror", .kind = SCN_MAT_MIRROR, .kd = { 0.1f, 0.1f, 0.1f },
                        .ks = { 0.8f, 0.8f, 0.8f }, .texture = -1 };
    uint32_t mir = scn_add_material(s, &mm);
    uint32_t sent = sentinel_material(s, which);
    uint32_t room = scn_add_object(s, "room");
    bld_box(&b, wall, room, -6, 0, -6, 6, 3, 6);
    bld_quad(&b, floor, room, (float[3]){ -6, 0.001f, -6 }, (float[3]){ 6, 0.001f, -6 }, (float[3]){ 6, 0.001f, 6 },
             (float[3]){ -6, 0.001f, 6 });
    // Three boxes: two facing each other across the room, one at an angle.
    const float yaw[3] = { 0, 180, 35 };
    const float pos[3][3] = { { 0, 0.5f, -4 }, { 0.4f, 0.5f, 4 }, { -3.5f, 0.3f, 0 } };
    for (int k = 0; k < 3; k++) {
        glm_mat4_identity(b.xf);
        glm_translate(b.xf, (float *)pos[k]);
        glm_rotate(b.xf, glm_rad(yaw[k]), (vec3){ 0, 1, 0 });
        char name[32];
        snprintf(name, sizeof name, "mirror_%d", k);
        uint32_t mo = scn_add_object(s, name);
        snprintf(name, sizeof name, "box_%d", k);
        uint32_t bo = scn_add_object(s, name);
        // Box: x in [-1, 1], y in [0, 2], z in [-0.3, 0]; the front face z = 0 is the mirror.
        float p[8][3] = { { -1, 0, -0.3f }, { 1, 0, -0.3f }, { 1, 2, -0.3f }, { -1, 2, -0.3f },
                          { -1, 0, 0 },     { 1, 0, 0 },     { 1, 2, 0 },     { -1, 2, 0 } };
        bld_quad(&b, mir, mo, p[4], p[5], p[6], p[7]);
        bld_quad(&b, side, bo, p[0], p[1], p[2], p[3]);
        bld_quad(&b, side, bo, p[4], p[0], p[3], p[7]);
        bld_quad(&b, side, bo, p[1], p[5], p[6], p[2]);
        bld_quad(&b, side, bo, p[3], p[2], p[6], p[7]);
        bld_quad(&b, side, bo, p[4], p[5], p[1], p[0]);
        bld_box(&b, sent, bo, -0.8f, 0.2f, -0.2f, 0.8f, 1.8f, -0.05f);
    }
    char err[256];
    CORE_ASSERT(scn_finalize(s, err, sizeof err) == CORE_OK);
    return s;
}

static bool inside_a_box(const float e[3])
{
    const float yaw[3] = { 0, 180, 35 };
    const float pos[3][3] = { { 0, 0.5f, -4 }, { 0.4f, 0.5f, 4 }, { -3.5f, 0.3f, 0 } };
    for (int k = 0; k < 3; k++) {
        mat4 m, inv;
        glm_mat4_identity(m);
        glm_translate(m, (float *)pos[k]);
        glm_rotate(m, glm_rad(yaw[k]), (vec3){ 0, 1, 0 });
        glm_mat4_inv(m, inv);
        vec3 l;
        glm_mat4_mulv3(inv, (float *)e, 1, l);
        if (l[0] > -1.01f && l[0] < 1.01f && l[1] > -0.01f && l[1] < 2.01f && l[2] > -0.31f && l[2] < 0.0005f)
            return true;
    }
    return false;
}

T_TEST(no_sentinel_inside_a_mirror_box_shows_from_random_and_close_poses)
{
    gpu_sys();
    pair pp = { .a = boxes_scene(0), .b = boxes_scene(1) };
    pair_begin(&pp);
    uint32_t state = 12345, poses = 0, leaks = 0;
#define RND() ((state = state * 1664525u + 1013904223u), (float)(state >> 8) / 16777216.0f)
    while (poses < 120) {
        float e[3] = { -5.8f + 11.6f * RND(), 0.1f + 2.8f * RND(), -5.8f + 11.6f * RND() };
        if (inside_a_box(e)) continue;
        float a[3] = { -5 + 10 * RND(), 3 * RND(), -5 + 10 * RND() };
        scn_view v = view_of(e[0], e[1], e[2], a[0], a[1], a[2], 40 + 60 * RND());
        leaks += leak_pixels(&pp, &v, poses % 4 == 0 ? 8 : 3, "random") ? 1 : 0;
        poses++;
    }
    // Close to the first box's mirror (the plane z = -4, facing +z, y 0.5..2.5).
    const float close[][6] = {
        { 0, 1.5f, -3.999f, 0, 1.5f, -5 },          // a millimetre away, straight on
        { 0.9f, 2.4f, -3.9999f, -1, 1.7f, -4.1f },  // 0.1 mm, grazing across it
        { -0.5f, 1.0f, -3.999f, 3, 1.0f, -3.95f },  // grazing along it
        { 1.05f, 1.0f, -4.1f, -3, 1.0f, -4.08f },   // beside the box, along its side
    };
    for (size_t i = 0; i < CORE_COUNTOF(close); i++) {
        scn_view v = view_of(close[i][0], close[i][1], close[i][2], close[i][3], close[i][4], close[i][5], 70);
        leaks += leak_pixels(&pp, &v, 3, "close") ? 1 : 0;
        poses++;
    }
    printf("# mirror boxes: %u poses, %u with sentinel pixels\n", poses, leaks);
    T_ASSERT_EQ(leaks, 0);
    pair_end(&pp);
    gpu_assert_no_validation_messages();
}

int main(int argc, char **argv)
{
    int rc = t_main(argc, argv);
    // A failed test leaves its GPU objects behind: destroying the device then
    // would bury the failure under the layer's leak reports.
    if (g_sys && rc == 0) rdr_system_destroy(g_sys);
    return rc;
}
