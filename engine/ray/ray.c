/* ray: Embree scene construction and ray casts. */
#include "ray.h"

#include <math.h>
#include <pmmintrin.h>
#include <stdio.h>
#include <string.h>
#include <xmmintrin.h>

#include <embree3/rtcore.h>

#include "core.h"
#include "core_math.h"

/* A group of triangles moving together (the static world, or one mover). */
typedef struct ray_group {
    RTCScene scene;            /* the group's triangles, instanced in the top level */
    unsigned geom_id;          /* in the top-level scene */
    uint32_t *tri_of_prim;     /* primID -> scene triangle */
    int32_t mover;             /* -1 for the static group */
} ray_group;

struct ray_world {
    const scn_scene *scene;
    RTCDevice device;
    RTCScene top;
    ray_group *groups;         /* [0] static, [1 + m] mover m */
    uint32_t group_count;
    unsigned *group_of_geom;   /* top-level geomID -> group */
    uint64_t pose_version;
    char error[256];
};

static void on_error(void *user, enum RTCError code, const char *str)
{
    ray_world *w = user;
    if (!w->error[0]) snprintf(w->error, sizeof w->error, "Embree error %d: %s", (int)code, str ? str : "");
    core_log(CORE_LOG_ERROR, "ray", "Embree error %d: %s", (int)code, str ? str : "");
}

void ray_thread_init(void)
{
    _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
    _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
}

/* A triangle geometry of the scene triangles whose object belongs to `mover`. */
static RTCGeometry make_triangles(ray_world *w, int32_t mover, uint32_t **tri_of_prim, uint32_t *count)
{
    const scn_scene *s = w->scene;
    uint32_t n = 0;
    for (uint32_t t = 0; t < s->tri_count; t++)
        if (s->objects[s->tri_object[t]].mover == mover) n++;
    *count = n;
    if (n == 0) return NULL;
    RTCGeometry g = rtcNewGeometry(w->device, RTC_GEOMETRY_TYPE_TRIANGLE);
    // Embree reads vertices 16 bytes at a time: a float4 per vertex is safe.
    float *v = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 4 * sizeof(float),
                                       s->vertex_count);
    uint32_t *ix = rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                           3 * sizeof(uint32_t), n);
    if (!v || !ix) {
        rtcReleaseGeometry(g);
        return NULL;
    }
    for (uint32_t i = 0; i < s->vertex_count; i++) {
        memcpy(&v[i * 4], s->vertices[i].pos, 3 * sizeof(float));
        v[i * 4 + 3] = 0;
    }
    *tri_of_prim = core_malloc(n * sizeof(uint32_t));
    uint32_t k = 0;
    for (uint32_t t = 0; t < s->tri_count; t++) {
        if (s->objects[s->tri_object[t]].mover != mover) continue;
        memcpy(&ix[k * 3], &s->indices[t * 3], 3 * sizeof(uint32_t));
        (*tri_of_prim)[k++] = t;
    }
    rtcCommitGeometry(g);
    return g;
}

/* Embree's ISA names, widest first, and whether this CPU runs each. */
static const char *const isa_names[RAY_ISA_COUNT] = { "avx512", "avx2", "avx", "sse4.2", "sse2" };

const char *ray_isa_name(int i) { return isa_names[i]; }

bool ray_isa_supported(const char *isa)
{
    __builtin_cpu_init();
    if (!strcmp(isa, "avx512"))
        return __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512dq") &&
               __builtin_cpu_supports("avx512cd") && __builtin_cpu_supports("avx512bw") &&
               __builtin_cpu_supports("avx512vl");
    if (!strcmp(isa, "avx2"))
        return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2");
    if (!strcmp(isa, "avx")) return __builtin_cpu_supports("avx");
    if (!strcmp(isa, "sse4.2")) return __builtin_cpu_supports("sse4.2");
    return !strcmp(isa, "sse2");
}

/* Whether this Embree was built with AVX-512 (its 16-wide rays are native then). */
static bool embree_has_avx512(void)
{
    static _Atomic int known; // 0 not yet, 1 no, 2 yes
    if (!known) {
        RTCDevice d = rtcNewDevice("isa=avx512");
        bool yes = d && rtcGetDeviceProperty(d, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED);
        if (d) rtcReleaseDevice(d);
        known = yes ? 2 : 1;
    }
    return known == 2;
}

const char *ray_isa_best(void)
{
    for (size_t i = 0; i < CORE_COUNTOF(isa_names); i++)
        if (ray_isa_supported(isa_names[i]) && (i > 0 || embree_has_avx512())) return isa_names[i];
    return "sse2";
}

const char *ray_embree_version(void) { return RTC_VERSION_STRING; }

int ray_world_create(const scn_scene *s, unsigned threads, ray_world **out, char *err, size_t err_size)
{
    return ray_world_create_isa(s, threads, ray_isa_best(), out, err, err_size);
}

int ray_world_create_isa(const scn_scene *s, unsigned threads, const char *isa, ray_world **out, char *err,
                         size_t err_size)
{
    *out = NULL;
    if (!ray_isa_supported(isa)) {
        snprintf(err, err_size, "this CPU does not run Embree's ISA \"%s\"", isa);
        return CORE_EEMBREE;
    }
    ray_world *w = core_calloc(1, sizeof *w);
    w->scene = s;
    char cfg[64];
    if (threads) snprintf(cfg, sizeof cfg, "isa=%s,threads=%u", isa, threads);
    else snprintf(cfg, sizeof cfg, "isa=%s", isa);
    w->device = rtcNewDevice(cfg);
    if (!w->device) {
        snprintf(err, err_size, "cannot create an Embree device (error %d)", (int)rtcGetDeviceError(NULL));
        core_free(w);
        return CORE_EEMBREE;
    }
    rtcSetDeviceErrorFunction(w->device, on_error, w);
    w->top = rtcNewScene(w->device);
    rtcSetSceneFlags(w->top, RTC_SCENE_FLAG_DYNAMIC);
    rtcSetSceneBuildQuality(w->top, RTC_BUILD_QUALITY_LOW);
    w->group_count = 1 + s->mover_count;
    w->groups = core_calloc(w->group_count, sizeof *w->groups);
    w->group_of_geom = core_calloc(w->group_count, sizeof(unsigned));
    for (uint32_t gi = 0; gi < w->group_count; gi++) {
        ray_group *g = &w->groups[gi];
        g->mover = (int32_t)gi - 1;
        g->geom_id = RTC_INVALID_GEOMETRY_ID;
        uint32_t n;
        RTCGeometry tris = make_triangles(w, g->mover, &g->tri_of_prim, &n);
        if (!tris) continue;
        // Every group is an instance, the static one too: moving a door then
        // rebuilds a top level of a few instances, not the whole level's BVH.
        g->scene = rtcNewScene(w->device);
        rtcSetSceneBuildQuality(g->scene, RTC_BUILD_QUALITY_HIGH);
        rtcAttachGeometry(g->scene, tris);
        rtcCommitScene(g->scene);
        RTCGeometry inst = rtcNewGeometry(w->device, RTC_GEOMETRY_TYPE_INSTANCE);
        rtcSetGeometryInstancedScene(inst, g->scene);
        float id[16];
        glm_mat4_identity((vec4 *)id);
        rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, id);
        rtcCommitGeometry(inst);
        g->geom_id = rtcAttachGeometry(w->top, inst);
        rtcReleaseGeometry(inst);
        rtcReleaseGeometry(tris);
        if (g->geom_id < w->group_count) w->group_of_geom[g->geom_id] = gi;
    }
    rtcCommitScene(w->top);
    if (w->error[0]) {
        snprintf(err, err_size, "%s", w->error);
        ray_world_destroy(w);
        return CORE_EEMBREE;
    }
    w->pose_version = 0;
    *out = w;
    return CORE_OK;
}

void ray_world_destroy(ray_world *w)
{
    if (!w) return;
    for (uint32_t i = 0; i < w->group_count; i++) {
        if (w->groups[i].scene) rtcReleaseScene(w->groups[i].scene);
        core_free(w->groups[i].tri_of_prim);
    }
    if (w->top) rtcReleaseScene(w->top);
    if (w->device) rtcReleaseDevice(w->device);
    core_free(w->groups);
    core_free(w->group_of_geom);
    core_free(w);
}

void ray_world_set_pose(ray_world *w, const scn_pose *pose)
{
    if (pose->version == w->pose_version || w->scene->mover_count == 0) return;
    for (uint32_t gi = 1; gi < w->group_count; gi++) {
        ray_group *g = &w->groups[gi];
        if (g->geom_id == RTC_INVALID_GEOMETRY_ID) continue;
        RTCGeometry inst = rtcGetGeometry(w->top, g->geom_id);
        rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, pose->matrix[g->mover]);
        rtcCommitGeometry(inst);
    }
    rtcCommitScene(w->top);
    w->pose_version = pose->version;
}

static void fill_ray(struct RTCRay *r, const float org[3], const float dir[3], float tmin, float tmax)
{
    r->org_x = org[0];
    r->org_y = org[1];
    r->org_z = org[2];
    r->dir_x = dir[0];
    r->dir_y = dir[1];
    r->dir_z = dir[2];
    r->tnear = tmin;
    r->tfar = tmax;
    r->time = 0;
    r->mask = 0xffffffffu;
    r->id = 0;
    r->flags = 0;
}

static _Thread_local ray_log *t_log; /* ray_log_attach */

static void log_ray(ray_query **a, size_t *count, size_t *cap, const float org[3], const float dir[3], float tmin,
                    float tmax)
{
    *a = core_grow(*a, sizeof **a, *count + 1, cap);
    ray_query *q = &(*a)[(*count)++];
    memcpy(q->org, org, sizeof q->org);
    memcpy(q->dir, dir, sizeof q->dir);
    q->tmin = tmin;
    q->tmax = tmax;
}

void ray_log_attach(ray_log *log) { t_log = log; }

/* A hit as Embree reports it (instance, geometry, primitive, t, u, v, Ng) into ray_hit. */
static void finish_hit(const ray_world *w, unsigned inst_id, unsigned geom_id, unsigned prim_id, float t, float u,
                       float v, const float ng[3], ray_hit *hit)
{
    unsigned top_geom = inst_id != RTC_INVALID_GEOMETRY_ID ? inst_id : geom_id;
    const ray_group *g = &w->groups[w->group_of_geom[top_geom]];
    hit->t = t;
    hit->tri = g->tri_of_prim[prim_id];
    hit->object = w->scene->tri_object[hit->tri];
    hit->u = u;
    hit->v = v;
    vec3 n = { ng[0], ng[1], ng[2] };
    if (g->mover >= 0) {
        // Ng is in the instance's space: rotate it (movers are rigid).
        RTCGeometry inst = rtcGetGeometry(w->top, g->geom_id);
        float m[16];
        rtcGetGeometryTransform(inst, 0.0f, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, m);
        vec3 r;
        glm_mat4_mulv3((vec4 *)m, n, 0.0f, r);
        glm_vec3_copy(r, n);
    }
    glm_vec3_normalize(n);
    memcpy(hit->ng, n, sizeof n);
}

bool ray_cast(const ray_world *w, const float org[3], const float dir[3], float tmin, float tmax,
              ray_hit *hit)
{
    if (t_log) log_ray(&t_log->casts, &t_log->cast_count, &t_log->cast_cap, org, dir, tmin, tmax);
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRayHit rh;
    fill_ray(&rh.ray, org, dir, tmin, tmax);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(w->top, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    finish_hit(w, rh.hit.instID[0], rh.hit.geomID, rh.hit.primID, rh.ray.tfar, rh.hit.u, rh.hit.v,
               (const float[3]){ rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z }, hit);
    return true;
}

uint32_t ray_cast_many(const ray_world *w, const ray_query *q, uint32_t n, ray_hit *hits)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    uint32_t found = 0;
    for (uint32_t i0 = 0; i0 < n; i0 += 16) {
        _Alignas(64) struct RTCRayHit16 rh;
        _Alignas(64) int valid[16];
        uint32_t m = CORE_MIN(16u, n - i0);
        for (uint32_t k = 0; k < 16; k++) {
            const ray_query *r = &q[i0 + (k < m ? k : 0)];
            valid[k] = k < m ? -1 : 0;
            rh.ray.org_x[k] = r->org[0];
            rh.ray.org_y[k] = r->org[1];
            rh.ray.org_z[k] = r->org[2];
            rh.ray.dir_x[k] = r->dir[0];
            rh.ray.dir_y[k] = r->dir[1];
            rh.ray.dir_z[k] = r->dir[2];
            rh.ray.tnear[k] = r->tmin;
            rh.ray.tfar[k] = r->tmax;
            rh.ray.time[k] = 0;
            rh.ray.mask[k] = 0xffffffffu;
            rh.ray.id[k] = k;
            rh.ray.flags[k] = 0;
            rh.hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
            rh.hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
        }
        rtcIntersect16(valid, w->top, &ctx, &rh);
        for (uint32_t k = 0; k < m; k++) {
            ray_hit *h = &hits[i0 + k];
            if (rh.hit.geomID[k] == RTC_INVALID_GEOMETRY_ID) {
                h->tri = RAY_MISS;
                continue;
            }
            finish_hit(w, rh.hit.instID[0][k], rh.hit.geomID[k], rh.hit.primID[k], rh.ray.tfar[k], rh.hit.u[k],
                       rh.hit.v[k], (const float[3]){ rh.hit.Ng_x[k], rh.hit.Ng_y[k], rh.hit.Ng_z[k] }, h);
            found++;
        }
    }
    return found;
}

bool ray_occluded(const ray_world *w, const float org[3], const float dir[3], float tmin, float tmax)
{
    if (t_log) log_ray(&t_log->occlusions, &t_log->occlusion_count, &t_log->occlusion_cap, org, dir, tmin, tmax);
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay r;
    fill_ray(&r, org, dir, tmin, tmax);
    rtcOccluded1(w->top, &ctx, &r);
    return r.tfar < 0; // Embree sets tfar to -inf on a hit
}
