/* bench_kit: what the benchmarks share: a level loaded with the
 * renderer's lists of mirrors and curved portals, the requests the renderer
 * would submit for a view, quantiles and small timing helpers. */
#ifndef MIRAGE_BENCH_KIT_H
#define MIRAGE_BENCH_KIT_H

#include <stdbool.h>
#include <stdint.h>

#include "rdr_portal.h"
#include "scn.h"
#include "vob.h"

extern float bench_tolerance;     /* requests' tolerance (--tolerance; VOB_DEFAULT_TOLERANCE) */

/* A level, with the renderer's lists of mirrors and curved portals. */
typedef struct bench_level {
    char name[64];
    scn_scene *s;
    scn_pose pose;
    ray_world *rays;          /* Embree, one thread: part 1 */
    uint32_t *tri_portal;
    vob_ctx ctx;
    rdr_mirror *mirrors;
    float *mirror_tris;
    uint32_t mirror_count;
    rdr_curved *curved;
    uint32_t curved_count;
    rdr_tree *tree;
    vob_shadow *shadow;       /* the classification at the pose */
    double shadow_ms;         /* its time, on one thread */
} bench_level;

/* Loads a level by name (lvl_resolve), its shadow classification at the
 * pose on one thread. Returns 0, or 1 with one line on stderr. */
int bench_level_load(bench_level *L, const char *name);
void bench_level_free(bench_level *L);
/* The requests the renderer would submit for this view (rdr_draw.c's tree,
 * rdr_vobj.c's rdr__vo_request), with ids from *next_id. Returns the count;
 * *windows gets the curved-portal windows. */
uint32_t bench_view_requests(bench_level *L, const scn_view *v, uint32_t width, uint32_t height, bool lit, bool shadows,
                             uint64_t *next_id, vob_request *out, uint32_t max, uint32_t *windows);

/* One step of a camera path: the requests of its view. */
#define BENCH_MAX_REQ 64
typedef struct bench_step {
    _Alignas(16) vob_request req[BENCH_MAX_REQ];
    uint32_t nreq;
} bench_step;

typedef struct bench_path_info {
    uint64_t requests, pixels;    /* requests of every step, and their windows' pixels */
    uint32_t steps_with_windows;
} bench_path_info;

/* A camera's path as `steps` views evenly over its duration (the first
 * only, for one step), each view's requests (lit, shadows off: shareable
 * with workers), ids from *next_id. Free with core_free. */
bench_step *bench_path(bench_level *L, const scn_camera *cam, uint32_t steps, uint32_t width, uint32_t height, bool lit,
                       uint64_t *next_id, bench_path_info *info);

/* What bench_run_path saw: lat (room for every request, filled from
 * lat_count 0) gets each request's submit -> result in ms; step_s (room
 * for every step, or NULL) each step's seconds. */
#define BENCH_AT_MS 20              /* how far into its step bench_path_run.at is called */
typedef struct bench_path_run {
    double *lat;
    size_t lat_count;
    double *step_s;
    uint64_t requests, rays, vertices;
    double assemble_ms;           /* the results' assembly, summed: the engine's serial part */
    uint64_t digest;              /* of every result's mesh, whoever traced it (bench_result_digest) */
    /* Optional: at(at_ctx) is called once BENCH_AT_MS into step at_step,
     * its tiles out at the workers, at_s seconds into the path (a fault
     * injected halfway). */
    void (*at)(void *ctx);
    void *at_ctx;
    uint32_t at_step;
    double at_s;
} bench_path_run;

/* A result's mesh (vertices, indices, chunks) hashed with its place k in
 * the path: equal meshes give equal digests, whichever order they land in. */
uint64_t bench_result_digest(const vob_result *r, uint64_t k);

/* Submits every step's requests and polls until they have all landed (a
 * full queue is retried while results are taken), then the next step.
 * Returns the seconds taken. */
double bench_run_path(vob_system *sys, const bench_step *steps, uint32_t nsteps, const scn_pose *pose,
                      bench_path_run *out);

/* The q-quantile of v (sorted in place; 0 for none). */
double bench_quantile(double *v, size_t n, double q);
double bench_ms_since(uint64_t t0_ns);
void bench_sleep_us(long us);

#endif
