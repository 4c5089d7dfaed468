/* ray: the one Embree room. A ray world is a scene's triangles in Embree,
 * the static ones in one geometry, each mover's in an instance whose
 * transform follows the pose. Its small API serves collision (now), and
 * virtual objects, the reference tracer and shadows (they cast the same
 * rays).
 *
 * Threads: ray_cast / ray_occluded may be called from any number of threads
 * at once (call ray_thread_init first in each, for FTZ/DAZ), but never while
 * ray_world_set_pose runs; set_pose is for the thread that owns the world.
 */
#ifndef MIRAGE_RAY_H
#define MIRAGE_RAY_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "scn.h"

typedef struct ray_world ray_world;

typedef struct ray_hit {
    float t;            /* distance along the (unit) direction */
    uint32_t tri;       /* scene triangle, loaded order (scn_scene.indices / 3) */
    uint32_t object;    /* scn_scene.objects index */
    float u, v;         /* barycentrics of vertices 1 and 2 */
    float ng[3];        /* unit geometric normal, world space (Embree's winding) */
} ray_hit;

/* Builds the ray world (threads = Embree worker threads, 0 = its default)
 * on the ISA ray_isa_best names. Returns 0, or CORE_EEMBREE with one
 * message in err. */
int ray_world_create(const scn_scene *s, unsigned threads, ray_world **out, char *err, size_t err_size);
/* The same on a named ISA (ray_isa_supported), pinned with Embree's
 * "isa=" setting: Embree's results differ between ISAs, so that every
 * machine of a cluster traces on the one the engine runs. */
int ray_world_create_isa(const scn_scene *s, unsigned threads, const char *isa, ray_world **out, char *err,
                         size_t err_size);

/* ---- the ISA Embree runs ----------------------------------------------------------
 * Names as Embree's "isa=" takes them: "sse2", "sse4.2", "avx", "avx2",
 * "avx512". */
#define RAY_ISA_COUNT 5
/* Embree's ISAs by number, widest first (i < RAY_ISA_COUNT). */
const char *ray_isa_name(int i);
/* The widest this CPU runs (what Embree would choose unpinned). */
const char *ray_isa_best(void);
/* Whether this CPU runs isa (a known name). */
bool ray_isa_supported(const char *isa);
/* Embree's version, as its headers give it ("3.13.5"). */
const char *ray_embree_version(void);
void ray_world_destroy(ray_world *w);
/* Moves the movers' instances; a no-op when the pose version is unchanged. */
void ray_world_set_pose(ray_world *w, const scn_pose *pose);

/* Sets flush-to-zero / denormals-are-zero for this thread (Embree asks it). */
void ray_thread_init(void);

/* Nearest hit of org + t*dir, t in [tmin, tmax]; dir need not be unit (t is
 * then in units of |dir|). Returns false on a miss. */
bool ray_cast(const ray_world *w, const float org[3], const float dir[3], float tmin, float tmax,
              ray_hit *hit);
bool ray_occluded(const ray_world *w, const float org[3], const float dir[3], float tmin, float tmax);

/* ---- many rays at once, and a log of the rays cast (benchmarks) ---------------- */
#define RAY_MISS UINT32_MAX /* ray_hit.tri of a ray that hit nothing (ray_cast_many) */

/* One ray: org + t*dir, t in [tmin, tmax] (as ray_cast's arguments). */
typedef struct ray_query {
    float org[3], dir[3];
    float tmin, tmax;
} ray_query;

/* Casts n rays in Embree packets of 16 (rtcIntersect16; the rays need not be
 * coherent, but coherent ones go faster). hits[i] is what ray_cast gives for
 * q[i], or has tri == RAY_MISS (and nothing else set) on a miss. Returns the
 * number of hits. Same threads as ray_cast. */
uint32_t ray_cast_many(const ray_world *w, const ray_query *q, uint32_t n, ray_hit *hits);

/* A debug hook for benchmarks: while a log is attached to a thread, every
 * ray_cast and ray_occluded made on that thread (ray_cast_many's are not)
 * also appends its ray to the log's arrays, which grow as needed (free them
 * with core_free). Results are unchanged; with no log attached a cast costs
 * one thread-local test more. */
typedef struct ray_log {
    ray_query *casts;           /* ray_cast's rays, in the order cast */
    size_t cast_count, cast_cap;
    ray_query *occlusions;      /* ray_occluded's */
    size_t occlusion_count, occlusion_cap;
} ray_log;

/* Attaches log to the calling thread (NULL detaches). Any thread, its own log. */
void ray_log_attach(ray_log *log);

#endif
