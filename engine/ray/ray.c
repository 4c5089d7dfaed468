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

int ray_world_create(const scn_scene *s, unsigned threads, ray_world **out, char *err, size_t err_size)
{
    *out = NULL;
    ray_world *w = core_calloc(1, sizeof *w);
    w->scene = s;
    char cfg[64];
    snprintf(cfg, sizeof cfg, threads ? "threads=%u" : "", threads);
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

bool ray_cast(const ray_world *w, const float org[3], const float dir[3], float tmin, float tmax,
              ray_hit *hit)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRayHit rh;
    fill_ray(&rh.ray, org, dir, tmin, tmax);
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(w->top, &ctx, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    unsigned top_geom = rh.hit.instID[0] != RTC_INVALID_GEOMETRY_ID ? rh.hit.instID[0] : rh.hit.geomID;
    const ray_group *g = &w->groups[w->group_of_geom[top_geom]];
    hit->t = rh.ray.tfar;
    hit->tri = g->tri_of_prim[rh.hit.primID];
    hit->object = w->scene->tri_object[hit->tri];
    hit->u = rh.hit.u;
    hit->v = rh.hit.v;
    vec3 n = { rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z };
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
    return true;
}

bool ray_occluded(const ray_world *w, const float org[3], const float dir[3], float tmin, float tmax)
{
    struct RTCIntersectContext ctx;
    rtcInitIntersectContext(&ctx);
    struct RTCRay r;
    fill_ray(&r, org, dir, tmin, tmax);
    rtcOccluded1(w->top, &ctx, &r);
    return r.tfar < 0; // Embree sets tfar to -inf on a hit
}
