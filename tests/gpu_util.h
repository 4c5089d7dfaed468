/* gpu_util: what the GPU frame tests share -- one Vulkan system with the
 * validation layer required, a render helper, image comparisons, and a small
 * scene builder that writes geometry through an optional rigid transform.
 * Nothing here uses the renderer's reflection or stencil code. */
#ifndef MIRAGE_GPU_UTIL_H
#define MIRAGE_GPU_UTIL_H

#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "core_math.h"
#include "rdr.h"
#include "scn.h"
#include "t.h"

#include <stb_image.h>
#include <stb_image_write.h>

/* Whether this run is CI (CI set, not empty or "0"): skips become failures. */
static inline bool gpu_in_ci(void)
{
    const char *ci = getenv("CI");
    return ci && *ci && strcmp(ci, "0") != 0;
}

static rdr_system *g_sys;
static bool g_sys_tried;

/* The test's Vulkan system: validation required. No device: a skip locally,
 * a failure in CI (CI=true). */
static inline rdr_system *gpu_sys(void)
{
    if (!g_sys_tried) {
        g_sys_tried = true;
        rdr_system_create(&(rdr_init){ .validation = true, .require_validation = true }, &g_sys);
    }
    if (!g_sys) {
        if (gpu_in_ci()) T_FAIL("no Vulkan device with the validation layer (CI: a failure)");
        T_SKIP("no Vulkan device with the validation layer");
    }
    return g_sys;
}

static inline void gpu_assert_no_validation_messages(void)
{
    uint32_t n = 0;
    T_ASSERT(rdr_system_validation(g_sys, &n));
    T_ASSERT_EQ(n, 0);
}

/* The end of a GPU test program, given t_main's status: the validation
 * layer must have loaded and said nothing over the whole run; the device is
 * destroyed unless a test failed (a failed test leaves its GPU objects
 * behind, and destroying the device would bury the failure under the
 * layer's leak reports). */
static inline int gpu_finish(int rc)
{
    if (!g_sys) return rc;
    uint32_t n = 0;
    bool loaded = rdr_system_validation(g_sys, &n);
    printf("# validation layer %s, %u message(s)\n", loaded ? "loaded" : "NOT loaded", n);
    if (!loaded || n) rc = 1;
    if (rc == 0) rdr_system_destroy(g_sys);
    return rc;
}

typedef struct img {
    uint32_t w, h;
    uint8_t *px; /* RGBA, top row first */
} img;

/* With MIRAGE_TEST_DUMP=DIR set, frame tests write what they compare there. */
static inline void img_dump(const img *i, const char *name)
{
    const char *dir = getenv("MIRAGE_TEST_DUMP");
    if (!dir || !*dir) return;
    char path[1024];
    snprintf(path, sizeof path, "%s/%s.png", dir, name);
    stbi_write_png(path, (int)i->w, (int)i->h, 4, i->px, (int)i->w * 4);
}

static inline void img_free(img *i)
{
    core_free(i->px);
    i->px = NULL;
}

typedef struct gpu_ctx {
    rdr_world *world;
    rdr_offscreen *off;
    uint32_t w, h;
    scn_pose pose;
    const scn_scene *scene;
} gpu_ctx;

static inline void gpu_ctx_begin(gpu_ctx *c, const scn_scene *s, uint32_t w, uint32_t h, uint32_t aa)
{
    memset(c, 0, sizeof *c);
    rdr_system *sys = gpu_sys();
    T_ASSERT_EQ(rdr_world_create(sys, s, &c->world), CORE_OK);
    T_ASSERT_EQ(rdr_offscreen_create(sys, w, h, aa, &c->off), CORE_OK);
    c->w = w;
    c->h = h;
    c->scene = s;
    scn_pose_init(&c->pose, s);
}

static inline img gpu_ctx_render(gpu_ctx *c, const scn_view *v, rdr_settings set, rdr_stats *st)
{
    img out = { c->w, c->h, core_malloc((size_t)c->w * c->h * 4) };
    rdr_stats local;
    T_ASSERT_EQ(rdr_offscreen_render(c->off, c->world, v, &c->pose, &set, out.px, st ? st : &local), CORE_OK);
    return out;
}

static inline void gpu_ctx_end(gpu_ctx *c)
{
    rdr_offscreen_destroy(c->off);
    rdr_world_destroy(c->world);
    scn_pose_deinit(&c->pose);
    memset(c, 0, sizeof *c);
}

static inline scn_view view_of(float ex, float ey, float ez, float ax, float ay, float az, float fov)
{
    scn_view v = { .eye = { ex, ey, ez }, .at = { ax, ay, az }, .up = { 0, 1, 0 }, .fov_deg = fov };
    return v;
}

/* ---- comparing images --------------------------------------------------------- */
typedef struct img_diff {
    double mean_abs;         /* mean |a - b| over all channels, in levels */
    double frac_over;        /* fraction of pixels with some channel off by more than the threshold */
    uint32_t max_abs;
} img_diff;

static inline img_diff img_compare(const img *a, const img *b, uint32_t threshold)
{
    img_diff d = { 0, 0, 0 };
    size_t n = (size_t)a->w * a->h, over = 0;
    uint64_t sum = 0;
    for (size_t i = 0; i < n; i++) {
        uint32_t m = 0;
        for (int k = 0; k < 3; k++) {
            uint32_t e = (uint32_t)abs((int)a->px[i * 4 + k] - (int)b->px[i * 4 + k]);
            sum += e;
            if (e > m) m = e;
        }
        if (m > threshold) over++;
        if (m > d.max_abs) d.max_abs = m;
    }
    d.mean_abs = (double)sum / (double)(n * 3);
    d.frac_over = (double)over / (double)n;
    return d;
}

static inline double img_psnr(const img *a, const img *b)
{
    double se = 0;
    size_t n = (size_t)a->w * a->h;
    for (size_t i = 0; i < n; i++)
        for (int k = 0; k < 3; k++) {
            double e = (double)a->px[i * 4 + k] - (double)b->px[i * 4 + k];
            se += e * e;
        }
    double mse = se / (double)(n * 3);
    return mse <= 0 ? 99.0 : 10.0 * log10(255.0 * 255.0 / mse);
}

/* Pixels that are neither black nor one flat colour: a frame test must see something. */
static inline uint32_t img_distinct_colours(const img *a, uint32_t cap)
{
    uint32_t seen[64], n = 0;
    for (size_t i = 0; i < (size_t)a->w * a->h && n < cap && n < 64; i++) {
        uint32_t c = (uint32_t)a->px[i * 4] | (uint32_t)a->px[i * 4 + 1] << 8 | (uint32_t)a->px[i * 4 + 2] << 16;
        bool found = false;
        for (uint32_t k = 0; k < n; k++) found |= seen[k] == c;
        if (!found) seen[n++] = c;
    }
    return n;
}

/* ---- building scenes ------------------------------------------------------------ */
typedef struct bld {
    scn_scene *s;
    mat4 xf;          /* local -> world */
    float zs, zo;     /* local z -> zs * z + zo before xf (mirror images of a room) */
} bld;

static inline void bld_init(bld *b, scn_scene *s)
{
    b->s = s;
    glm_mat4_identity(b->xf);
    b->zs = 1;
    b->zo = 0;
}

static inline uint32_t bld_mat(bld *b, const char *name, scn_mat_kind kind, float r, float g, float bl, float ks)
{
    scn_material m = { .kind = kind, .kd = { r, g, bl }, .ks = { ks, ks, ks }, .ns = 10, .ni = 1.5f,
                       .tf = { 1, 1, 1 }, .texture = -1 };
    snprintf(m.name, sizeof m.name, "%s", name);
    return scn_add_material(b->s, &m);
}

static inline uint32_t bld_vertex(bld *b, float x, float y, float z)
{
    vec3 p = { x, y, b->zs * z + b->zo }, q;
    glm_mat4_mulv3(b->xf, p, 1.0f, q);
    scn_vertex v = { .pos = { q[0], q[1], q[2] }, .normal = { 0, 1, 0 } };
    return scn_add_vertex(b->s, &v);
}

static inline void bld_tri(bld *b, uint32_t mat, uint32_t obj, const float *p0, const float *p1, const float *p2)
{
    uint32_t a = bld_vertex(b, p0[0], p0[1], p0[2]), c = bld_vertex(b, p1[0], p1[1], p1[2]),
             d = bld_vertex(b, p2[0], p2[1], p2[2]);
    // Facet normal, in world space.
    vec3 e1, e2, n;
    glm_vec3_sub(b->s->vertices[c].pos, b->s->vertices[a].pos, e1);
    glm_vec3_sub(b->s->vertices[d].pos, b->s->vertices[a].pos, e2);
    glm_vec3_cross(e1, e2, n);
    glm_vec3_normalize(n);
    memcpy(b->s->vertices[a].normal, n, sizeof n);
    memcpy(b->s->vertices[c].normal, n, sizeof n);
    memcpy(b->s->vertices[d].normal, n, sizeof n);
    scn_add_triangle(b->s, a, c, d, mat, obj);
}

static inline void bld_quad(bld *b, uint32_t mat, uint32_t obj, const float *p0, const float *p1,
                            const float *p2, const float *p3)
{
    bld_tri(b, mat, obj, p0, p1, p2);
    bld_tri(b, mat, obj, p0, p2, p3);
}

static inline void bld_box(bld *b, uint32_t mat, uint32_t obj, float x0, float y0, float z0, float x1, float y1,
                           float z1)
{
    float p[8][3] = { { x0, y0, z0 }, { x1, y0, z0 }, { x1, y1, z0 }, { x0, y1, z0 },
                      { x0, y0, z1 }, { x1, y0, z1 }, { x1, y1, z1 }, { x0, y1, z1 } };
    bld_quad(b, mat, obj, p[0], p[1], p[2], p[3]);
    bld_quad(b, mat, obj, p[5], p[4], p[7], p[6]);
    bld_quad(b, mat, obj, p[4], p[0], p[3], p[7]);
    bld_quad(b, mat, obj, p[1], p[5], p[6], p[2]);
    bld_quad(b, mat, obj, p[3], p[2], p[6], p[7]);
    bld_quad(b, mat, obj, p[4], p[5], p[1], p[0]);
}

/* A regular polygon (n sides, radius r, centre (cx, cy)) in the plane z. */
static inline void bld_polygon(bld *b, uint32_t mat, uint32_t obj, int n, float cx, float cy, float r, float z)
{
    float c[3] = { cx, cy, z };
    for (int i = 0; i < n; i++) {
        float a0 = 2 * GLM_PIf * (float)i / (float)n, a1 = 2 * GLM_PIf * (float)(i + 1) / (float)n;
        float p0[3] = { cx + r * cosf(a0), cy + r * sinf(a0), z }, p1[3] = { cx + r * cosf(a1), cy + r * sinf(a1), z };
        bld_tri(b, mat, obj, c, p0, p1);
    }
}

/* The rectangle [x0,x1] x [y0,y1] in plane z with a regular-polygon hole:
 * between each hole edge and the rectangle, a convex fan. */
static inline void bld_ring(bld *b, uint32_t mat, uint32_t obj, float x0, float y0, float x1, float y1, int n,
                            float cx, float cy, float r, float z)
{
    for (int i = 0; i < n; i++) {
        float a[2] = { 2 * GLM_PIf * (float)i / (float)n, 2 * GLM_PIf * (float)(i + 1) / (float)n };
        float P[2][3], Q[2][3];
        for (int k = 0; k < 2; k++) {
            float dx = cosf(a[k]), dy = sinf(a[k]);
            P[k][0] = cx + r * dx;
            P[k][1] = cy + r * dy;
            P[k][2] = z;
            // Where the ray from the centre leaves the rectangle.
            float t = INFINITY;
            if (dx > 1e-6f) t = fminf(t, (x1 - cx) / dx);
            if (dx < -1e-6f) t = fminf(t, (x0 - cx) / dx);
            if (dy > 1e-6f) t = fminf(t, (y1 - cy) / dy);
            if (dy < -1e-6f) t = fminf(t, (y0 - cy) / dy);
            Q[k][0] = cx + t * dx;
            Q[k][1] = cy + t * dy;
            Q[k][2] = z;
        }
        // Outline: P0, P1, Q1, rectangle corners between the two rays (from ray 1 back to ray 0), Q0.
        float poly[8][3];
        int m = 0;
        memcpy(poly[m++], P[0], sizeof P[0]);
        memcpy(poly[m++], P[1], sizeof P[1]);
        memcpy(poly[m++], Q[1], sizeof Q[1]);
        float corners[4][2] = { { x1, y1 }, { x0, y1 }, { x0, y0 }, { x1, y0 } };
        float ang1 = a[1], ang0 = a[0];
        // Corners whose angle lies strictly between ang0 and ang1, in decreasing angle order.
        float ca[4];
        for (int k = 0; k < 4; k++) {
            ca[k] = atan2f(corners[k][1] - cy, corners[k][0] - cx);
            if (ca[k] < 0) ca[k] += 2 * GLM_PIf;
        }
        for (int pass = 0; pass < 4; pass++) {
            int best = -1;
            for (int k = 0; k < 4; k++) {
                if (!(ca[k] > ang0 && ca[k] < ang1)) continue;
                if (best < 0 || ca[k] > ca[best]) best = k;
            }
            if (best < 0) break;
            poly[m][0] = corners[best][0];
            poly[m][1] = corners[best][1];
            poly[m][2] = z;
            m++;
            ang1 = ca[best];
        }
        memcpy(poly[m++], Q[0], sizeof Q[0]);
        for (int k = 1; k + 1 < m; k++) bld_tri(b, mat, obj, poly[0], poly[k], poly[k + 1]);
    }
}

#endif
