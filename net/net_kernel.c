/* net_kernel: the fingerprint and its fixed test tile (see net_kernel.h). */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <sodium.h>

#include "core.h"
#include "core_math.h"
#include "net_kernel.h"
#include "ray.h"

/* The compiler and the flags that change floating-point results. */
static void fp_flags(char *out, size_t n)
{
    snprintf(out, n, "gcc%d.%d"
#ifdef __FAST_MATH__
             " fast-math"
#endif
#ifdef __FMA__
             " fma"
#endif
#ifdef __AVX__
             " avx"
#endif
#ifdef __SSE2__
             " sse2"
#endif
             " eval%d",
#ifdef __GNUC__
             __GNUC__, __GNUC_MINOR__,
#else
             0, 0,
#endif
             (int)FLT_EVAL_METHOD);
}

static uint32_t vtx(scn_scene *s, float x, float y, float z, float nx, float ny, float nz, float u, float v)
{
    return scn_add_vertex(s, &(scn_vertex){ .pos = { x, y, z }, .normal = { nx, ny, nz }, .uv = { u, v } });
}

static void quad(scn_scene *s, uint32_t mat, uint32_t obj, const float p[4][3], const float n[3])
{
    uint32_t ix[4];
    for (int i = 0; i < 4; i++) ix[i] = vtx(s, p[i][0], p[i][1], p[i][2], n[0], n[1], n[2], (float)(i & 1), (float)(i >> 1));
    scn_add_triangle(s, ix[0], ix[1], ix[2], mat, obj);
    scn_add_triangle(s, ix[1], ix[3], ix[2], mat, obj);
}

/* A concave cylindrical mirror (smooth normals: a curved portal) facing the
 * eye, in a room of diffuse walls, one light. */
static scn_scene *test_scene(char *err, size_t err_size)
{
    scn_scene *s = scn_create();
    uint32_t mirror = scn_add_material(s, &(scn_material){ .name = "mirror", .kind = SCN_MAT_MIRROR, .ks = { 0.9f, 0.85f, 0.8f },
                                                            .texture = -1, .smooth = true, .ni = 1.5f, .tf = { 1, 1, 1 } });
    uint32_t wall = scn_add_material(s, &(scn_material){ .name = "wall", .kd = { 0.6f, 0.5f, 0.4f }, .ks = { 0.2f, 0.2f, 0.2f },
                                                          .ns = 20, .texture = -1, .ni = 1.5f, .tf = { 1, 1, 1 } });
    uint32_t om = scn_add_object(s, "mirror"), ow = scn_add_object(s, "room");
    const int seg = 8;
    for (int i = 0; i < seg; i++) {
        float a0 = -0.6f + 1.2f * (float)i / seg, a1 = -0.6f + 1.2f * (float)(i + 1) / seg;
        float x0 = 1.5f * sinf(a0), z0 = -3 + 1.5f * (1 - cosf(a0)), x1 = 1.5f * sinf(a1), z1 = -3 + 1.5f * (1 - cosf(a1));
        uint32_t q[4] = { vtx(s, x0, -1, z0, -sinf(a0), 0, cosf(a0), 0, 0), vtx(s, x1, -1, z1, -sinf(a1), 0, cosf(a1), 0, 0),
                          vtx(s, x0, 1, z0, -sinf(a0), 0, cosf(a0), 0, 0), vtx(s, x1, 1, z1, -sinf(a1), 0, cosf(a1), 0, 0) };
        scn_add_triangle(s, q[0], q[1], q[2], mirror, om);
        scn_add_triangle(s, q[1], q[3], q[2], mirror, om);
    }
    const float floor_[4][3] = { { -4, -1.5f, 4 }, { 4, -1.5f, 4 }, { -4, -1.5f, -4 }, { 4, -1.5f, -4 } };
    const float back[4][3] = { { -4, -1.5f, 3 }, { 4, -1.5f, 3 }, { -4, 3, 3 }, { 4, 3, 3 } };
    const float left[4][3] = { { -3, -1.5f, -4 }, { -3, -1.5f, 4 }, { -3, 3, -4 }, { -3, 3, 4 } };
    quad(s, wall, ow, floor_, (float[3]){ 0, 1, 0 });
    quad(s, wall, ow, back, (float[3]){ 0, 0, -1 });
    quad(s, wall, ow, left, (float[3]){ 1, 0, 0 });
    scn_add_light(s, &(scn_light){ .position = { 1, 2, 1 }, .color = { 1, 1, 1 }, .intensity = 4 });
    if (scn_finalize(s, err, err_size)) {
        scn_destroy(s);
        return NULL;
    }
    return s;
}

int net_kernel_local(const char *isa, net_kernel *out, char *err, size_t err_size)
{
    memset(out, 0, sizeof *out);
    out->trace_version = NET_TRACE_VERSION;
    out->blob_format = 1;
    snprintf(out->embree, sizeof out->embree, "%s", ray_embree_version());
    fp_flags(out->fp, sizeof out->fp);
    snprintf(out->isa, sizeof out->isa, "%s", isa);
    scn_scene *s = test_scene(err, err_size);
    if (!s) return CORE_EINVAL;
    ray_world *rw;
    int rc = ray_world_create_isa(s, 1, isa, &rw, err, err_size);
    if (rc) {
        scn_destroy(s);
        return rc;
    }
    scn_pose pose;
    scn_pose_init(&pose, s);
    ray_world_set_pose(rw, &pose);
    uint32_t *tri_portal = vob_tri_portals(s);
    vob_ctx c = { .scene = s, .rays = rw, .pose = &pose, .tri_portal = tri_portal };
    mat4 proj, view, vp;
    core_perspective(60, 1, CORE_NEAR, CORE_FAR, proj);
    core_look_at((vec3){ 0.3f, 0.2f, 1 }, (vec3){ 0, 0, -3 }, (vec3){ 0, 1, 0 }, view);
    glm_mat4_mul(proj, view, vp);
    vob_request r = { .id = 1, .window = 1, .scene_hash = s->content_hash, .portal = 0, .eye = { 0.3f, 0.2f, 1 },
                      .x0 = 8, .y0 = 8, .x1 = 40, .y1 = 40, .width = 48, .height = 48, .spacing = 2,
                      .depth = 3, .lit = true, .shadows = true, .method = VOB_MIRAGE };
    memcpy(r.viewproj, vp, sizeof r.viewproj);
    char why[256];
    CORE_ASSERT(s->portal_count == 1 && vob_request_check(s, &r, why, sizeof why) == CORE_OK);
    ray_thread_init();
    vob_tile t;
    vob_trace_tile(&c, &r, 0, &t);
    size_t n = vob_tile_blob_size(&t);
    uint8_t *blob = core_malloc(n);
    vob_tile_write(&t, blob);
    uint8_t h[8];
    crypto_generichash(h, sizeof h, blob, n, NULL, 0);
    for (int i = 0; i < 8; i++) out->test_tile |= (uint64_t)h[i] << (8 * i);
    core_free(blob);
    vob_tile_release(&t);
    core_free(tri_portal);
    scn_pose_deinit(&pose);
    ray_world_destroy(rw);
    scn_destroy(s);
    return CORE_OK;
}

int net_kernel_compare(const net_kernel *a, const net_kernel *b, char *err, size_t err_size)
{
    if (a->trace_version != b->trace_version || a->blob_format != b->blob_format)
        snprintf(err, err_size, "tracing code %u (tiles %u) here, %u (tiles %u) there", a->trace_version,
                 a->blob_format, b->trace_version, b->blob_format);
    else if (strcmp(a->embree, b->embree))
        snprintf(err, err_size, "Embree %s here, %s there", a->embree, b->embree);
    else if (strcmp(a->fp, b->fp))
        snprintf(err, err_size, "floating point \"%s\" here, \"%s\" there", a->fp, b->fp);
    else if (strcmp(a->isa, b->isa))
        snprintf(err, err_size, "ISA %s here, %s there", a->isa, b->isa);
    else if (a->test_tile != b->test_tile)
        snprintf(err, err_size, "the test tile hashes %016llx here, %016llx there", (unsigned long long)a->test_tile,
                 (unsigned long long)b->test_tile);
    else return CORE_OK;
    return CORE_EINVAL;
}
