/* mirage-bench-vobj: what virtual objects cost, measured side by side.
 *
 * Part 1, generation against raw Embree. For each named camera (funhouse
 * convex, concave, wavy; atrium sphere, glass_wall by default) the requests
 * are built as the renderer builds them (the portal tree of the camera's view
 * at 1280x720, one request per curved-portal window and layer: its screen
 * rectangle from its bounds, spacing 2 grown to VOB_MAX_GRID lattice rays
 * at most, the tolerance (--tolerance, default VOB_DEFAULT_TOLERANCE), depth
 * = the level's max_depth minus the window's level, lit, Mirage's
 * placement; lit with shadows takes its lights from the level's shadow
 * classification at the pose, computed once, its time printed).
 * Then, interleaved round by round, on this thread alone:
 *  - gen: the whole generation (every tile traced, then assembled);
 *  - ray_cast: exactly the rays the generation cast, replayed with ray_cast
 *    one by one (recorded once beforehand through ray.h's ray log: primary
 *    rays, the rays after every mirror and glass event, torn cells' per-pixel
 *    rays, glass's Fresnel reflections; tiles share their edge rays, and the
 *    generation casts those twice, so does the replay);
 *  - packets: the same rays in Embree packets of 16 (ray_cast_many), an upper
 *    bound for raw Embree on these rays.
 * "efficiency" = ray_cast time / gen time: the generation's ray casts per
 * second as a share of raw Embree's on the same rays (the target is 60 %).
 * Virtual vertices per second are given two ways: traced (one per eye ray,
 * i.e. per path: the virtual positions computed) and meshed (the triangle
 * list's vertices the raster draws, rdr_stats.virtual_vertices).
 *
 * Part 2, regeneration latency against worker threads. A vob_system of 1, 2,
 * ... workers gets the requests of a moving eye (the funhouse's tour camera,
 * 60 steps) step by step, like the renderer with one request in flight per
 * window: a step's requests are submitted, then polled for until all have
 * landed. Per request: submit -> result time (median, p90, max); per run:
 * requests and rays per second; speed-up against 1 thread. Configurations are
 * interleaved round by round.
 *
 * Part 3 (--part 3), request latency per camera on one thread: for each
 * case and each shading (lit with shadows off; lit with shadows, the lights
 * from the classification; the same with shadow rays instead; unlit),
 * the view's requests are submitted to a one-thread vob_system at once, as
 * the renderer submits a frame's, and polled for until all have landed;
 * rounds repeat it. Per request: submit -> result (median, p90, max over
 * every request of every round); per view: casts, paths, distinct vertices
 * and bytes of the results. tools/bench_vobj.py puts these beside what
 * `mirage render` and the reference cost for the same window pixels.
 *
 * Prints text, --json writes the same numbers. It never fails on time.
 */
#define _GNU_SOURCE /* RUSAGE_THREAD */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include "core.h"
#include "core_json.h"
#include "core_math.h"
#include "lvl.h"
#include "ray.h"
#include "rdr_portal.h"
#include "shd.h"
#include "trc.h"
#include "vob.h"
#include "bench_kit.h"

#define MAX_CASES 16
#define MAX_REQ BENCH_MAX_REQ
#define MAX_THREADS 8
static volatile double g_ref_sink; /* keeps the reference's radiance alive */

/* ---- part 1 ------------------------------------------------------------------------------- */
typedef struct gen_totals {
    uint64_t engine_rays;     /* vob_result.rays: the engine's own count */
    uint64_t grid_rays, vertices, cells, torn;
    double assemble_ms;       /* of the wall time: vob_assemble's */
    double user_ms, sys_ms;   /* CPU time of this thread (user, kernel: page faults) */
    double cpu_ms;            /* the same, precisely (CLOCK_THREAD_CPUTIME_ID) */
} gen_totals;

/* This thread's CPU time: immune to other processes taking the cores meanwhile. */
static double thread_cpu_now_ms(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e3 + (double)ts.tv_nsec * 1e-6;
}

static void thread_cpu_ms(double *user, double *sys)
{
    struct rusage ru;
    getrusage(RUSAGE_THREAD, &ru);
    *user = (double)ru.ru_utime.tv_sec * 1e3 + (double)ru.ru_utime.tv_usec * 1e-3;
    *sys = (double)ru.ru_stime.tv_sec * 1e3 + (double)ru.ru_stime.tv_usec * 1e-3;
}

/* One request's whole generation on this thread: every tile, then assembly. */
static vob_result *generate(const vob_ctx *c, const vob_request *r)
{
    uint32_t n = vob_tile_count(r);
    vob_tile *tiles = core_malloc((n ? n : 1) * sizeof *tiles);
    for (uint32_t i = 0; i < n; i++) {
        vob_trace_tile(c, r, i, &tiles[i]);
        vob_mesh_tile(c, r, &tiles[i]);
    }
    vob_result *res = vob_assemble(c, r, tiles, n);
    for (uint32_t i = 0; i < n; i++) vob_tile_release(&tiles[i]);
    core_free(tiles);
    return res;
}

static double time_generation(const vob_ctx *c, const vob_request *rq, uint32_t nreq, gen_totals *tot)
{
    memset(tot, 0, sizeof *tot);
    double ms = 0, u0, s0, u1, s1, c0 = thread_cpu_now_ms();
    thread_cpu_ms(&u0, &s0);
    for (uint32_t i = 0; i < nreq; i++) {
        uint64_t t0 = core_time_ns();
        vob_result *res = generate(c, &rq[i]);
        ms += bench_ms_since(t0);
        tot->assemble_ms += res->assemble_ms;
        tot->engine_rays += res->rays;
        tot->grid_rays += res->grid_rays;
        tot->vertices += res->vertex_count;
        tot->cells += res->cells;
        tot->torn += res->torn_cells;
        vob_result_free(res);
    }
    thread_cpu_ms(&u1, &s1);
    tot->user_ms = u1 - u0;
    tot->sys_ms = s1 - s0;
    tot->cpu_ms = thread_cpu_now_ms() - c0;
    return ms;
}

static volatile uint64_t g_sink; /* keeps the replayed casts' results alive */

static double time_raw(const ray_world *w, const ray_log *log, double *cpu_ms)
{
    double c0 = thread_cpu_now_ms();
    uint64_t t0 = core_time_ns(), hits = 0;
    ray_hit h;
    for (size_t i = 0; i < log->cast_count; i++) {
        const ray_query *q = &log->casts[i];
        if (ray_cast(w, q->org, q->dir, q->tmin, q->tmax, &h)) hits += h.tri;
    }
    for (size_t i = 0; i < log->occlusion_count; i++) {
        const ray_query *q = &log->occlusions[i];
        hits += ray_occluded(w, q->org, q->dir, q->tmin, q->tmax);
    }
    double ms = bench_ms_since(t0);
    *cpu_ms = thread_cpu_now_ms() - c0;
    g_sink += hits;
    return ms;
}

static double time_packets(const ray_world *w, const ray_log *log, ray_hit *hits)
{
    uint64_t t0 = core_time_ns();
    uint32_t found = ray_cast_many(w, log->casts, (uint32_t)log->cast_count, hits);
    for (size_t i = 0; i < log->occlusion_count; i++) {
        const ray_query *q = &log->occlusions[i];
        found += ray_occluded(w, q->org, q->dir, q->tmin, q->tmax);
    }
    double ms = bench_ms_since(t0);
    g_sink += found;
    return ms;
}

typedef struct bench_case {
    bench_level *L;
    char camera[64];
    scn_view view;
    // vob_trace_tile reads viewproj as cglm's mat4 (SSE loads): 16-byte aligned.
    _Alignas(16) vob_request req[MAX_REQ];
    uint32_t nreq, windows;
    uint64_t pixels;          /* window pixels, all requests */
    ray_log log;
    uint64_t eye_rays;        /* logged casts from a request's eye: one per path, i.e. per traced vertex */
    uint64_t packet_mismatch; /* rays whose ray_cast_many triangle differs from ray_cast's */
    gen_totals tot;
    double *gen_ms, *raw_ms, *pkt_ms, *asm_ms, *user_ms, *sys_ms, *gen_cpu, *raw_cpu; /* per round */
    double gen_med, raw_med, pkt_med, asm_med, user_med, sys_med, gen_cpu_med, raw_cpu_med;
} bench_case;

/* Records the case's rays once, and checks ray_cast_many against ray_cast on
 * them; *hits (*cap entries) grows to hold them. */
static void record_case(bench_case *bc, ray_hit **hits, size_t *cap)
{
    const vob_ctx *c = &bc->L->ctx;
    for (uint32_t i = 0; i < bc->nreq; i++) {
        size_t first = bc->log.cast_count;
        ray_log_attach(&bc->log);
        vob_result *res = generate(c, &bc->req[i]);
        ray_log_attach(NULL);
        vob_result_free(res);
        for (size_t k = first; k < bc->log.cast_count; k++)
            if (!memcmp(bc->log.casts[k].org, bc->req[i].eye, sizeof bc->req[i].eye)) bc->eye_rays++;
        bc->pixels += (uint64_t)(bc->req[i].x1 - bc->req[i].x0) * (uint64_t)(bc->req[i].y1 - bc->req[i].y0);
    }
    *hits = core_grow(*hits, sizeof **hits, bc->log.cast_count ? bc->log.cast_count : 1, cap);
    ray_cast_many(bc->L->rays, bc->log.casts, (uint32_t)bc->log.cast_count, *hits);
    for (size_t k = 0; k < bc->log.cast_count; k++) {
        const ray_query *q = &bc->log.casts[k];
        ray_hit h;
        uint32_t tri = ray_cast(bc->L->rays, q->org, q->dir, q->tmin, q->tmax, &h) ? h.tri : RAY_MISS;
        if (tri != (*hits)[k].tri) bc->packet_mismatch++;
    }
}

/* ---- part 2 ------------------------------------------------------------------------------- */
typedef struct thread_run {
    uint32_t threads;
    vob_system *sys;
    double *lat;              /* ms, every request of every round */
    size_t lat_count;
    double *seconds;          /* per round */
    uint64_t requests, rays, vertices; /* per round (the same every round) */
    double lat_med, lat_p90, lat_max, sec_med;
} thread_run;

static double run_path(thread_run *tr, const bench_step *steps, uint32_t nsteps, const scn_pose *pose)
{
    bench_path_run pr = { .lat = tr->lat + tr->lat_count };
    double sec = bench_run_path(tr->sys, steps, nsteps, pose, &pr);
    tr->lat_count += pr.lat_count;
    tr->requests = pr.requests;
    tr->rays = pr.rays;
    tr->vertices = pr.vertices;
    return sec;
}

/* ---- part 3 ------------------------------------------------------------------------------- */
typedef struct shading_cfg {
    const char *name;
    bool lit, shadows;
    bool rays;                  /* shadows from shadow rays: the request names no classification */
} shading_cfg;

static const shading_cfg k_shadings[] = { { "lit, shadows off", true, false, false },
                                          { "lit, shadows on", true, true, false },
                                          { "lit, shadow rays", true, true, true },
                                          { "unlit", false, false, false } };

typedef struct latency_row {
    const bench_case *bc;
    const shading_cfg *cfg;
    uint32_t requests;          /* per round */
    uint64_t casts, paths, vertices, triangles, bytes, refined, coarsened; /* per round */
    double med, p90, max, view_ms; /* submit -> result; a whole view's requests, median round */
    double ref_ms;              /* the reference tracer on the same window pixels, 1 sample each, median round */
    uint64_t ref_pixels;
} latency_row;

/* The window pixels of a request whose centre ray meets its portal first:
 * what the reference tracer computes for that window. dirs: 4 floats per
 * pixel (direction, tmin), malloc'd. */
static uint32_t window_pixels(const bench_level *L, const vob_request *r, float **dirs)
{
    mat4 inv;
    vob_request_inverse(r, (float *)inv);
    trc_ctx tc = { .scene = L->s, .rays = L->rays, .pose = &L->pose, .max_depth = r->depth };
    uint32_t n = 0, cap = (uint32_t)((r->x1 - r->x0) * (r->y1 - r->y0));
    *dirs = core_malloc((cap ? cap : 1) * 4 * sizeof **dirs);
    for (int32_t y = r->y0; y < r->y1; y++)
        for (int32_t x = r->x0; x < r->x1; x++) {
            float d[3], tmin;
            vob_request_ray(r, (float *)inv, (float)x + 0.5f, (float)y + 0.5f, d, &tmin);
            trc_surface hit;
            if (!trc_hit(&tc, r->eye, d, tmin, TRC_FAR, &hit) || L->tri_portal[hit.tri] != r->portal + 1) continue;
            float *o = *dirs + 4 * n++;
            o[0] = d[0], o[1] = d[1], o[2] = d[2], o[3] = tmin;
        }
    return n;
}

/* The reference (trc_radiance at one sample per pixel, as --method raytrace)
 * over the view's window pixels on this thread: ms, median of `rounds`. */
static double time_reference(const bench_level *L, const vob_request *req, uint32_t nreq, bool lit, bool shadows,
                             int rounds, uint64_t *pixels)
{
    float *dirs[MAX_REQ];
    uint32_t count[MAX_REQ];
    *pixels = 0;
    for (uint32_t i = 0; i < nreq; i++) {
        count[i] = req[i].layer == VOB_LAYER_MAIN ? window_pixels(L, &req[i], &dirs[i]) : 0;
        if (req[i].layer != VOB_LAYER_MAIN) dirs[i] = NULL;
        *pixels += count[i];
    }
    double ms[32];
    int nr = CORE_MIN(rounds, 32);
    for (int k = 0; k < nr; k++) {
        uint64_t t0 = core_time_ns();
        float sum = 0;
        for (uint32_t i = 0; i < nreq; i++) {
            trc_ctx tc = { .scene = L->s, .rays = L->rays, .pose = &L->pose, .lit = lit, .shadows = lit && shadows,
                           .max_depth = req[i].depth };
            for (uint32_t p = 0; p < count[i]; p++) {
                float rgb[3];
                trc_radiance(&tc, req[i].eye, dirs[i] + 4 * p, dirs[i][4 * p + 3], 0, 1.0f, rgb);
                sum += rgb[0];
            }
        }
        ms[k] = bench_ms_since(t0);
        g_ref_sink += (double)sum;
    }
    for (uint32_t i = 0; i < nreq; i++) core_free(dirs[i]);
    return bench_quantile(ms, (size_t)nr, 0.5);
}

/* The view's requests (already made for this shading) on a one-thread system,
 * all submitted at once, polled until every one has landed; `rounds` times
 * after one warm-up. */
static void run_latency(vob_system *sys, const scn_pose *pose, const vob_request *req, uint32_t nreq, int rounds,
                        latency_row *row)
{
    double *lat = core_calloc((size_t)nreq * (size_t)rounds + 1, sizeof *lat), *view = core_calloc((size_t)rounds, sizeof *view);
    size_t nl = 0;
    uint64_t sub_ns[MAX_REQ];
    row->requests = nreq;
    for (int r = -1; r < rounds; r++) {
        uint64_t t0 = core_time_ns();
        uint32_t sent = 0, got = 0;
        row->casts = row->paths = row->vertices = row->triangles = row->bytes = row->refined = row->coarsened = 0;
        while (got < nreq) {
            while (sent < nreq && vob_system_submit(sys, &req[sent], pose, NULL, 0) == CORE_OK)
                sub_ns[sent++] = core_time_ns();
            vob_result *res = vob_system_poll(sys);
            if (!res) {
                bench_sleep_us(100);
                continue;
            }
            uint64_t k = res->request - req[0].id;
            if (r >= 0 && k < sent) lat[nl++] = (double)(core_time_ns() - sub_ns[k]) * 1e-6;
            row->casts += res->rays;
            row->paths += res->paths;
            row->vertices += res->vertex_count;
            row->triangles += res->index_count / 3;
            row->bytes += vob_result_bytes(res);
            row->refined += res->refined_cells;
            row->coarsened += res->coarsened_cells;
            vob_result_free(res);
            got++;
        }
        if (r >= 0) view[r] = bench_ms_since(t0);
    }
    row->med = bench_quantile(lat, nl, 0.5);
    row->p90 = bench_quantile(lat, nl, 0.9);
    row->max = nl ? lat[nl - 1] : 0;
    row->view_ms = bench_quantile(view, (size_t)rounds, 0.5);
    core_free(lat);
    core_free(view);
}

/* ---- main --------------------------------------------------------------------------------- */
static const char k_help[] =
    "usage: mirage-bench-vobj [--case LEVEL:CAMERA]... [--part 1|2|3]... [--size WxH] [--rounds N]\n"
    "                         [--shading lit|unlit] [--threads 1,2,4] [--path LEVEL:CAMERA] [--steps N]\n"
    "                         [--path-rounds N] [--tolerance PX] [--json FILE]\n"
    "Part 1: virtual-object generation (one thread) against raw Embree casting the same rays.\n"
    "Part 2: submit->result latency and throughput of a vob_system per worker-thread count.\n"
    "Part 3: submit->result latency of each case's requests on one thread, lit with shadows off and on, unlit.\n"
    "Defaults: parts 1 and 2; funhouse:convex,concave,wavy and atrium:sphere,glass_wall; 1280x720;\n"
    "7 rounds; lit; threads 1,2,4; the path funhouse:tour in 60 steps, 3 rounds.\n";

static const char *const k_default_cases[] = { "funhouse:convex", "funhouse:concave", "funhouse:wavy",
                                               "atrium:sphere", "atrium:glass_wall" };

static bench_level *find_level(bench_level *levels, uint32_t *nlevels, const char *name)
{
    for (uint32_t i = 0; i < *nlevels; i++)
        if (!strcmp(levels[i].name, name)) return &levels[i];
    if (*nlevels >= MAX_CASES) return NULL;
    bench_level *L = &levels[*nlevels];
    if (bench_level_load(L, name)) {
        bench_level_free(L);
        return NULL;
    }
    (*nlevels)++;
    return L;
}

/* Splits "level:camera" into its parts. */
static bool split_case(const char *arg, char *lvl, size_t lsz, char *cam, size_t csz)
{
    const char *colon = strchr(arg, ':');
    if (!colon || colon == arg || !colon[1]) return false;
    snprintf(lvl, lsz, "%.*s", (int)(colon - arg), arg);
    snprintf(cam, csz, "%s", colon + 1);
    return true;
}

/* Option opt's "LEVEL:CAMERA": the level (loaded once) and its camera. Returns
 * 0, 1 (the level failed to load, said) or 2 (a usage error, said). */
static int resolve_case(bench_level *levels, uint32_t *nlevels, const char *opt, const char *arg, bench_level **L,
                        const scn_camera **cam, char *cname, size_t csz)
{
    char lname[64];
    if (!split_case(arg, lname, sizeof lname, cname, csz)) {
        fprintf(stderr, "mirage-bench-vobj %s: \"%s\" is not LEVEL:CAMERA\n", opt, arg);
        return 2;
    }
    if (!(*L = find_level(levels, nlevels, lname))) return 1;
    if (!(*cam = scn_find_camera((*L)->s, cname))) {
        fprintf(stderr, "mirage-bench-vobj: %s has no camera \"%s\"\n", (*L)->s->path, cname);
        return 2;
    }
    return 0;
}

static double ratio(double a, double b) { return b > 0 ? a / b : 0.0; }

/* Part 1's report, printed and into doc["generation"]. */
static void report_generation(bench_case *cases, uint32_t ncase, int rounds, cJSON *doc)
{
    printf("Part 1: one thread. gen = trace every tile + assemble; ray_cast = the same rays replayed one by one;\n"
           "packets = the same rays in packets of 16. efficiency = ray_cast time / gen time (target >= 60 %%).\n");
    printf("%-9s %-10s %3s %4s %9s %9s %8s %8s %8s %9s %9s %9s %9s %6s %6s\n", "level", "camera", "win", "req",
           "casts", "traced_vv", "gen_ms", "cast_ms", "pkt_ms", "Mcast/s", "raw_Mr/s", "Mvv/s", "Mmesh_v/s",
           "eff", "pkt");
    cJSON *gen = cJSON_AddObjectToObject(doc, "generation"), *jcases = cJSON_AddArrayToObject(gen, "cases");
    double sum_gen = 0, sum_raw = 0, sum_pkt = 0, sum_gen_cpu = 0, sum_raw_cpu = 0;
    uint64_t sum_casts = 0, sum_vv = 0, sum_mesh = 0, sum_grid = 0, sum_engine = 0, sum_mismatch = 0;
    for (uint32_t c = 0; c < ncase; c++) {
        bench_case *bc = &cases[c];
        bc->gen_med = bench_quantile(bc->gen_ms, (size_t)rounds, 0.5);
        bc->raw_med = bench_quantile(bc->raw_ms, (size_t)rounds, 0.5);
        bc->pkt_med = bench_quantile(bc->pkt_ms, (size_t)rounds, 0.5);
        bc->asm_med = bench_quantile(bc->asm_ms, (size_t)rounds, 0.5);
        bc->user_med = bench_quantile(bc->user_ms, (size_t)rounds, 0.5);
        bc->sys_med = bench_quantile(bc->sys_ms, (size_t)rounds, 0.5);
        bc->gen_cpu_med = bench_quantile(bc->gen_cpu, (size_t)rounds, 0.5);
        bc->raw_cpu_med = bench_quantile(bc->raw_cpu, (size_t)rounds, 0.5);
        uint64_t casts = bc->log.cast_count + bc->log.occlusion_count;
        double gen_s = bc->gen_med * 1e-3, raw_s = bc->raw_med * 1e-3, pkt_s = bc->pkt_med * 1e-3;
        double cast_rate = ratio((double)casts, gen_s), raw_rate = ratio((double)casts, raw_s);
        double pkt_rate = ratio((double)casts, pkt_s), vv_rate = ratio((double)bc->eye_rays, gen_s);
        double mesh_rate = ratio((double)bc->tot.vertices, gen_s), grid_rate = ratio((double)bc->tot.grid_rays, gen_s);
        double eff = ratio(bc->raw_med, bc->gen_med), eff_pkt = ratio(bc->pkt_med, bc->gen_med);
        printf("%-9s %-10s %3u %4u %9llu %9llu %8.2f %8.2f %8.2f %9.3f %9.3f %9.3f %9.3f %5.1f%% %5.1f%%\n",
               bc->L->name, bc->camera, bc->windows, bc->nreq, (unsigned long long)casts,
               (unsigned long long)bc->eye_rays, bc->gen_med, bc->raw_med, bc->pkt_med, cast_rate * 1e-6,
               raw_rate * 1e-6, vv_rate * 1e-6, mesh_rate * 1e-6, 100 * eff, 100 * eff_pkt);
        cJSON *j = cJSON_CreateObject();
        cJSON_AddStringToObject(j, "level", bc->L->name);
        cJSON_AddStringToObject(j, "camera", bc->camera);
        core_json_count(j, "windows", bc->windows);
        core_json_count(j, "requests", bc->nreq);
        core_json_count(j, "window_pixels", bc->pixels);
        core_json_count(j, "casts", bc->log.cast_count);
        core_json_count(j, "occlusion_casts", bc->log.occlusion_count);
        core_json_count(j, "engine_rays", bc->tot.engine_rays);
        core_json_count(j, "grid_rays", bc->tot.grid_rays);
        core_json_count(j, "traced_vertices", bc->eye_rays);
        core_json_count(j, "mesh_vertices", bc->tot.vertices);
        core_json_count(j, "cells", bc->tot.cells);
        core_json_count(j, "torn_cells", bc->tot.torn);
        core_json_real(j, "gen_ms", bc->gen_med, 3);
        core_json_real(j, "gen_ms_min", bc->gen_ms[0], 3);
        core_json_real(j, "gen_ms_max", bc->gen_ms[rounds - 1], 3);
        core_json_real(j, "ray_cast_ms", bc->raw_med, 3);
        core_json_real(j, "ray_cast_ms_min", bc->raw_ms[0], 3);
        core_json_real(j, "ray_cast_ms_max", bc->raw_ms[rounds - 1], 3);
        core_json_real(j, "packets_ms", bc->pkt_med, 3);
        core_json_real(j, "gen_casts_per_s", cast_rate, 0);
        core_json_real(j, "raw_rays_per_s", raw_rate, 0);
        core_json_real(j, "packet_rays_per_s", pkt_rate, 0);
        core_json_real(j, "grid_rays_per_s", grid_rate, 0);
        core_json_real(j, "traced_vertices_per_s", vv_rate, 0);
        core_json_real(j, "mesh_vertices_per_s", mesh_rate, 0);
        core_json_real(j, "efficiency", eff, 4);
        core_json_real(j, "efficiency_vs_packets", eff_pkt, 4);
        core_json_real(j, "traced_vertices_per_raw_ray", ratio(vv_rate, raw_rate), 4);
        core_json_count(j, "packet_mismatches", bc->packet_mismatch);
        core_json_real(j, "assemble_ms", bc->asm_med, 3);
        core_json_real(j, "gen_cpu_user_ms", bc->user_med, 3);
        core_json_real(j, "gen_cpu_sys_ms", bc->sys_med, 3);
        core_json_real(j, "gen_cpu_ms", bc->gen_cpu_med, 3);
        core_json_real(j, "ray_cast_cpu_ms", bc->raw_cpu_med, 3);
        core_json_real(j, "efficiency_cpu", ratio(bc->raw_cpu_med, bc->gen_cpu_med), 4);
        cJSON_AddItemToArray(jcases, j);
        sum_gen += bc->gen_med;
        sum_raw += bc->raw_med;
        sum_pkt += bc->pkt_med;
        sum_gen_cpu += bc->gen_cpu_med;
        sum_raw_cpu += bc->raw_cpu_med;
        sum_casts += casts;
        sum_vv += bc->eye_rays;
        sum_mesh += bc->tot.vertices;
        sum_grid += bc->tot.grid_rays;
        sum_engine += bc->tot.engine_rays;
        sum_mismatch += bc->packet_mismatch;
    }
    double gs = sum_gen * 1e-3, rs = sum_raw * 1e-3, ps = sum_pkt * 1e-3;
    double cast_rate = ratio((double)sum_casts, gs), raw_rate = ratio((double)sum_casts, rs);
    double pkt_rate = ratio((double)sum_casts, ps), vv_rate = ratio((double)sum_vv, gs);
    double mesh_rate = ratio((double)sum_mesh, gs);
    printf("%-9s %-10s %3s %4s %9llu %9llu %8.2f %8.2f %8.2f %9.3f %9.3f %9.3f %9.3f %5.1f%% %5.1f%%\n", "all", "",
           "", "", (unsigned long long)sum_casts, (unsigned long long)sum_vv, sum_gen, sum_raw, sum_pkt,
           cast_rate * 1e-6, raw_rate * 1e-6, vv_rate * 1e-6, mesh_rate * 1e-6, 100 * ratio(sum_raw, sum_gen),
           100 * ratio(sum_pkt, sum_gen));
    printf("All cases: %.3f M virtual vertices/s traced (%.3f M mesh vertices/s) against %.3f M raw Embree "
           "rays/s on the same rays (%.3f M/s in packets): one traced vertex per %.2f raw rays' time;\n"
           "generation casts at %.1f %% of raw ray_cast speed (target >= 60 %%), %.1f %% of packets. "
           "In thread CPU time (other processes' load left out): %.1f %%.\n"
           "Engine-counted rays %llu of %llu casts; %llu packet hits differ from ray_cast.\n",
           vv_rate * 1e-6, mesh_rate * 1e-6, raw_rate * 1e-6, pkt_rate * 1e-6, ratio(raw_rate, vv_rate),
           100 * ratio(sum_raw, sum_gen), 100 * ratio(sum_pkt, sum_gen), 100 * ratio(sum_raw_cpu, sum_gen_cpu),
           (unsigned long long)sum_engine, (unsigned long long)sum_casts, (unsigned long long)sum_mismatch);
    cJSON *t = cJSON_AddObjectToObject(gen, "total");
    core_json_count(t, "casts", sum_casts);
    core_json_count(t, "engine_rays", sum_engine);
    core_json_count(t, "grid_rays", sum_grid);
    core_json_count(t, "traced_vertices", sum_vv);
    core_json_count(t, "mesh_vertices", sum_mesh);
    core_json_real(t, "gen_ms", sum_gen, 3);
    core_json_real(t, "ray_cast_ms", sum_raw, 3);
    core_json_real(t, "packets_ms", sum_pkt, 3);
    core_json_real(t, "gen_casts_per_s", cast_rate, 0);
    core_json_real(t, "raw_rays_per_s", raw_rate, 0);
    core_json_real(t, "packet_rays_per_s", pkt_rate, 0);
    core_json_real(t, "traced_vertices_per_s", vv_rate, 0);
    core_json_real(t, "mesh_vertices_per_s", mesh_rate, 0);
    core_json_real(t, "efficiency", ratio(sum_raw, sum_gen), 4);
    core_json_real(t, "efficiency_vs_packets", ratio(sum_pkt, sum_gen), 4);
    core_json_real(t, "traced_vertices_per_raw_ray", ratio(vv_rate, raw_rate), 4);
    core_json_real(t, "gen_cpu_ms", sum_gen_cpu, 3);
    core_json_real(t, "ray_cast_cpu_ms", sum_raw_cpu, 3);
    core_json_real(t, "efficiency_cpu", ratio(sum_raw_cpu, sum_gen_cpu), 4);
    core_json_real(t, "target_efficiency", 0.6, 2);

    printf("\nWhere generation time goes (medians; user/sys: CPU time of the generating thread, sys mostly page\n"
           "faults of fresh buffers; eff_cpu = ray_cast CPU time / gen CPU time):\n");
    printf("%-9s %-10s %8s %9s %8s %8s %8s %9s %9s %9s %10s\n", "level", "camera", "gen_ms", "assem_ms", "user_ms",
           "sys_ms", "eff_cpu", "grid_rays", "cells", "torn", "mesh_verts");
    for (uint32_t c = 0; c < ncase; c++) {
        const bench_case *bc = &cases[c];
        printf("%-9s %-10s %8.2f %9.2f %8.1f %8.1f %7.1f%% %9llu %9llu %9llu %10llu\n", bc->L->name, bc->camera,
               bc->gen_med, bc->asm_med, bc->user_med, bc->sys_med, 100 * ratio(bc->raw_cpu_med, bc->gen_cpu_med),
               (unsigned long long)bc->tot.grid_rays, (unsigned long long)bc->tot.cells,
               (unsigned long long)bc->tot.torn, (unsigned long long)bc->tot.vertices);
    }
}

/* Part 2's report, printed and into doc["threads"]. */
static void report_threads(thread_run *runs, uint32_t nthreads, const bench_level *PL, const char *camera, uint32_t steps,
                           double dur, uint32_t steps_with_windows, uint64_t path_requests, uint64_t path_pixels,
                           int path_rounds, cJSON *doc)
{
    printf("\nPart 2: %s:%s, %u steps over %.1f s of the path (%u with curved windows), %llu requests "
           "(%.0f window pixels each on average), %d rounds; submit -> result per request; speed-up = 1-thread "
           "time / N-thread time.\n",
           PL->name, camera, steps, dur, steps_with_windows, (unsigned long long)path_requests,
           ratio((double)path_pixels, (double)path_requests), path_rounds);
    printf("%7s %9s %10s %8s %8s %8s %9s %10s %8s\n", "threads", "requests", "seconds", "med_ms", "p90_ms",
           "max_ms", "req/s", "Mrays/s", "speedup");
    cJSON *th = cJSON_AddObjectToObject(doc, "threads");
    cJSON_AddStringToObject(th, "level", PL->name);
    cJSON_AddStringToObject(th, "path", camera);
    core_json_count(th, "steps", steps);
    core_json_count(th, "rounds", (uint64_t)path_rounds);
    core_json_count(th, "requests_per_round", path_requests);
    cJSON *res = cJSON_AddArrayToObject(th, "results");
    double base_sec = 0, base_med = 0;
    for (uint32_t t = 0; t < nthreads; t++) {
        thread_run *tr = &runs[t];
        tr->lat_med = bench_quantile(tr->lat, tr->lat_count, 0.5);
        tr->lat_p90 = bench_quantile(tr->lat, tr->lat_count, 0.9);
        tr->lat_max = tr->lat_count ? tr->lat[tr->lat_count - 1] : 0;
        tr->sec_med = bench_quantile(tr->seconds, (size_t)path_rounds, 0.5);
        if (t == 0 || tr->threads == 1) {
            base_sec = tr->sec_med;
            base_med = tr->lat_med;
        }
    }
    for (uint32_t t = 0; t < nthreads; t++) {
        thread_run *tr = &runs[t];
        double speedup = ratio(base_sec, tr->sec_med), rps = ratio((double)tr->requests, tr->sec_med);
        double rays = ratio((double)tr->rays, tr->sec_med);
        printf("%7u %9llu %10.3f %8.2f %8.2f %8.2f %9.1f %10.3f %7.2fx\n", tr->threads,
               (unsigned long long)tr->requests, tr->sec_med, tr->lat_med, tr->lat_p90, tr->lat_max, rps,
               rays * 1e-6, speedup);
        cJSON *j = cJSON_CreateObject();
        core_json_count(j, "threads", tr->threads);
        core_json_count(j, "requests", tr->requests);
        core_json_count(j, "rays", tr->rays);
        core_json_count(j, "mesh_vertices", tr->vertices);
        core_json_real(j, "seconds", tr->sec_med, 4);
        core_json_real(j, "seconds_min", tr->seconds[0], 4);
        core_json_real(j, "seconds_max", tr->seconds[path_rounds - 1], 4);
        core_json_real(j, "latency_ms_median", tr->lat_med, 3);
        core_json_real(j, "latency_ms_p90", tr->lat_p90, 3);
        core_json_real(j, "latency_ms_max", tr->lat_max, 3);
        core_json_real(j, "requests_per_s", rps, 2);
        core_json_real(j, "rays_per_s", rays, 0);
        core_json_real(j, "speedup", speedup, 4);
        core_json_real(j, "latency_speedup", ratio(base_med, tr->lat_med), 4);
        cJSON_AddItemToArray(res, j);
    }
}

/* Part 3: every case in every shading on one thread; printed and into doc["latency"]. */
static void part_latency(bench_case *cases, uint32_t ncase, uint32_t width, uint32_t height, int rounds,
                         uint64_t *next_id, cJSON *doc)
{
    printf("\nPart 3: each view's requests submitted at once to a one-thread vob_system, %d rounds; submit -> "
           "result per request (median, p90, max), the whole view's (median); the results' casts, paths, "
           "distinct vertices, triangles and bytes; ref_ms: the reference tracer (trc_radiance, 1 sample per pixel) "
           "on this thread over the view's window pixels whose centre ray meets the portal (ref_px), right after "
           "the view's rounds, as many; gen/ref = view_ms / ref_ms (targets: lit with shadows <= 0.25, unlit <= 0.5).\n",
           rounds);
    printf("%-9s %-10s %-17s %4s %9s %8s %8s %8s %8s %8s %9s %9s %9s %9s %8s %9s %6s\n", "level", "camera", "shading",
           "req", "casts", "paths", "med_ms", "p90_ms", "max_ms", "view_ms", "vertices", "triangles", "MB", "coarsened",
           "ref_ms", "ref_px", "gen/ref");
    cJSON *arr = cJSON_AddArrayToObject(doc, "latency");
    vob_system *sys = NULL;
    const bench_level *sys_level = NULL;
    for (uint32_t c = 0; c < ncase; c++) {
        bench_case *bc = &cases[c];
        if (bc->L != sys_level) {
            vob_system_destroy(sys);
            char err[512];
            if (vob_system_create(bc->L->s, &(vob_system_desc){ .threads = 1 }, &sys, err, sizeof err)) {
                fprintf(stderr, "%s: %s\n", bc->L->s->path, err);
                return;
            }
            // The workers hold the same classification the requests name.
            shd_mesh sm;
            shd_stats ss;
            if (shd_compute(bc->L->s, &bc->L->pose, bc->L->rays, 1, &sm, &ss) == CORE_OK) {
                vob_system_set_shadow(sys, vob_shadow_create(bc->L->s, &sm));
                shd_mesh_free(&sm);
            }
            printf("%-9s shadow classification at the pose: %.1f ms on one thread\n", bc->L->name, bc->L->shadow_ms);
            sys_level = bc->L;
        }
        for (size_t k = 0; k < CORE_COUNTOF(k_shadings); k++) {
            const shading_cfg *cfg = &k_shadings[k];
            _Alignas(16) vob_request req[MAX_REQ];
            uint32_t windows, n = bench_view_requests(bc->L, &bc->view, width, height, cfg->lit, cfg->shadows, next_id,
                                                req, MAX_REQ, &windows);
            for (uint32_t i = 0; cfg->rays && i < n; i++) req[i].shadow_version = 0;
            latency_row row = { .bc = bc, .cfg = cfg };
            if (n) run_latency(sys, &bc->L->pose, req, n, rounds, &row);
            if (n) row.ref_ms = time_reference(bc->L, req, n, cfg->lit, cfg->shadows, rounds, &row.ref_pixels);
            printf("%-9s %-10s %-17s %4u %9llu %8llu %8.1f %8.1f %8.1f %8.1f %9llu %9llu %9.2f %9llu %8.1f %9llu %6.3f\n",
                   bc->L->name, bc->camera, cfg->name, n, (unsigned long long)row.casts, (unsigned long long)row.paths,
                   row.med, row.p90, row.max, row.view_ms, (unsigned long long)row.vertices,
                   (unsigned long long)row.triangles, (double)row.bytes / 1e6, (unsigned long long)row.coarsened,
                   row.ref_ms, (unsigned long long)row.ref_pixels, row.ref_ms > 0 ? row.view_ms / row.ref_ms : 0.0);
            cJSON *j = cJSON_CreateObject();
            cJSON_AddStringToObject(j, "level", bc->L->name);
            cJSON_AddStringToObject(j, "camera", bc->camera);
            cJSON_AddStringToObject(j, "shading", cfg->lit ? "lit" : "unlit");
            cJSON_AddBoolToObject(j, "shadows", cfg->shadows);
            cJSON_AddBoolToObject(j, "shadow_rays", cfg->rays);
            core_json_count(j, "requests", n);
            core_json_count(j, "casts", row.casts);
            core_json_count(j, "paths", row.paths);
            core_json_count(j, "vertices", row.vertices);
            core_json_count(j, "triangles", row.triangles);
            core_json_count(j, "bytes", row.bytes);
            core_json_count(j, "refined_cells", row.refined);
            core_json_count(j, "coarsened_cells", row.coarsened);
            core_json_real(j, "latency_ms_median", row.med, 3);
            core_json_real(j, "latency_ms_p90", row.p90, 3);
            core_json_real(j, "latency_ms_max", row.max, 3);
            core_json_real(j, "view_ms", row.view_ms, 3);
            core_json_real(j, "shadow_classification_ms", bc->L->shadow_ms, 3);
            core_json_real(j, "reference_ms", row.ref_ms, 3);
            core_json_count(j, "reference_pixels", row.ref_pixels);
            core_json_real(j, "tolerance_px", bench_tolerance, 3);
            cJSON_AddItemToArray(arr, j);
        }
    }
    vob_system_destroy(sys);
}

int main(int argc, char **argv)
{
    const char *case_args[MAX_CASES], *json = NULL, *path_arg = "funhouse:tour", *threads_arg = "1,2,4";
    uint32_t ncase_args = 0, width = 1280, height = 720, steps = 60;
    int rounds = 7, path_rounds = 3;
    bool lit = true, part[4] = { false }, parts_given = false;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            fputs(k_help, stdout);
            return 0;
        } else if (!strcmp(argv[i], "--case") && i + 1 < argc) {
            if (ncase_args < MAX_CASES) case_args[ncase_args++] = argv[++i];
        } else if (!strcmp(argv[i], "--part") && i + 1 < argc) {
            int p = atoi(argv[++i]);
            if (p < 1 || p > 3) {
                fprintf(stderr, "mirage-bench-vobj --part: 1, 2 or 3\n");
                return 2;
            }
            part[p] = parts_given = true;
        } else if (!strcmp(argv[i], "--size") && i + 1 < argc) {
            if (sscanf(argv[++i], "%ux%u", &width, &height) != 2 || !width || !height) {
                fprintf(stderr, "mirage-bench-vobj --size: \"%s\" is not WIDTHxHEIGHT\n", argv[i]);
                return 2;
            }
        } else if (!strcmp(argv[i], "--rounds") && i + 1 < argc) {
            rounds = atoi(argv[++i]);
        } else if (!strcmp(argv[i], "--path-rounds") && i + 1 < argc) {
            path_rounds = atoi(argv[++i]);
        } else if (!strcmp(argv[i], "--steps") && i + 1 < argc) {
            steps = (uint32_t)atoi(argv[++i]);
        } else if (!strcmp(argv[i], "--shading") && i + 1 < argc) {
            lit = strcmp(argv[++i], "unlit") != 0;
        } else if (!strcmp(argv[i], "--threads") && i + 1 < argc) {
            threads_arg = argv[++i];
        } else if (!strcmp(argv[i], "--path") && i + 1 < argc) {
            path_arg = argv[++i];
        } else if (!strcmp(argv[i], "--tolerance") && i + 1 < argc) {
            bench_tolerance = (float)atof(argv[++i]);
            if (!(bench_tolerance >= 0 && bench_tolerance <= VOB_MAX_TOLERANCE)) {
                fprintf(stderr, "mirage-bench-vobj --tolerance: 0..%g pixels\n", (double)VOB_MAX_TOLERANCE);
                return 2;
            }
        } else if (!strcmp(argv[i], "--json") && i + 1 < argc) {
            json = argv[++i];
        } else {
            fprintf(stderr, "mirage-bench-vobj: unknown option %s (see --help)\n", argv[i]);
            return 2;
        }
    }
    if (!parts_given) part[1] = part[2] = true;
    if (rounds < 1 || rounds > 1000 || path_rounds < 1 || path_rounds > 100 || steps < 1 || steps > 10000) {
        fprintf(stderr, "mirage-bench-vobj: --rounds 1..1000, --path-rounds 1..100, --steps 1..10000\n");
        return 2;
    }
    if (!ncase_args)
        for (size_t i = 0; i < CORE_COUNTOF(k_default_cases); i++) case_args[ncase_args++] = k_default_cases[i];
    uint32_t thread_counts[MAX_THREADS], nthreads = 0;
    {
        char buf[128];
        snprintf(buf, sizeof buf, "%s", threads_arg);
        for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok && nthreads < MAX_THREADS;
             tok = strtok_r(NULL, ",", &save)) {
            int t = atoi(tok);
            if (t < 1 || t > 64) {
                fprintf(stderr, "mirage-bench-vobj --threads: counts 1..64, comma-separated\n");
                return 2;
            }
            thread_counts[nthreads++] = (uint32_t)t;
        }
    }
    ray_thread_init();
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    double load[1] = { -1 }; // other work on the machine at the start skews every figure
    if (getloadavg(load, 1) != 1) load[0] = -1;

    static bench_level levels[MAX_CASES];
    uint32_t nlevels = 0;
    static bench_case cases[MAX_CASES];
    uint32_t ncase = 0;
    int rc = 1;
    uint64_t next_id = 0;
    ray_hit *hits = NULL;
    size_t hits_cap = 0;
    bench_step *path = NULL;
    thread_run runs[MAX_THREADS];
    memset(runs, 0, sizeof runs);
    cJSON *doc = cJSON_CreateObject();
    for (uint32_t i = 0; i < ncase_args; i++) {
        char cname[64];
        bench_level *L;
        const scn_camera *cam;
        if ((rc = resolve_case(levels, &nlevels, "--case", case_args[i], &L, &cam, cname, sizeof cname))) goto done;
        rc = 1;
        bench_case *bc = &cases[ncase++];
        bc->L = L;
        snprintf(bc->camera, sizeof bc->camera, "%s", cname);
        scn_view view;
        scn_camera_view(cam, 0, &view);
        bc->view = view;
        bc->nreq = bench_view_requests(L, &view, width, height, lit, false, &next_id, bc->req, MAX_REQ, &bc->windows);
        bc->gen_ms = core_calloc((size_t)rounds, sizeof(double));
        bc->raw_ms = core_calloc((size_t)rounds, sizeof(double));
        bc->pkt_ms = core_calloc((size_t)rounds, sizeof(double));
        bc->asm_ms = core_calloc((size_t)rounds, sizeof(double));
        bc->user_ms = core_calloc((size_t)rounds, sizeof(double));
        bc->sys_ms = core_calloc((size_t)rounds, sizeof(double));
        bc->gen_cpu = core_calloc((size_t)rounds, sizeof(double));
        bc->raw_cpu = core_calloc((size_t)rounds, sizeof(double));
    }
    printf("Mirage virtual-object benchmark: %ux%u, %s, Mirage placement, %d rounds (median of each), "
           "%ld cores, load average %.2f at the start\n",
           width, height, lit ? "lit" : "unlit", rounds, cores, load[0]);
    core_json_count(doc, "width", width);
    core_json_count(doc, "height", height);
    cJSON_AddStringToObject(doc, "shading", lit ? "lit" : "unlit");
    core_json_count(doc, "rounds", (uint64_t)rounds);
    core_json_count(doc, "cores", (uint64_t)cores);
    core_json_real(doc, "load_average_start", load[0], 2);

    core_progress prog;
    if (part[1]) {
        // Record each case's rays, then interleave gen / ray_cast / packets.
        core_progress_begin(&prog, "rays", (uint64_t)ncase);
        for (uint32_t c = 0; c < ncase; c++) {
            record_case(&cases[c], &hits, &hits_cap);
            core_progress_step(&prog, c + 1);
        }
        core_progress_end(&prog);
        const int warmup = 1;
        core_progress_begin(&prog, "part 1", (uint64_t)(rounds + warmup));
        for (int r = -warmup; r < rounds; r++) {
            for (uint32_t c = 0; c < ncase; c++) {
                bench_case *bc = &cases[c];
                // Rotate the order of the three each round so that none always goes first.
                for (int k = 0; k < 3; k++) {
                    int which = (k + (r + warmup)) % 3;
                    double ms, cpu = 0;
                    if (which == 0) ms = time_generation(&bc->L->ctx, bc->req, bc->nreq, &bc->tot);
                    else if (which == 1) ms = time_raw(bc->L->rays, &bc->log, &cpu);
                    else ms = time_packets(bc->L->rays, &bc->log, hits);
                    if (r < 0) continue;
                    (which == 0 ? bc->gen_ms : which == 1 ? bc->raw_ms : bc->pkt_ms)[r] = ms;
                    if (which == 0) {
                        bc->asm_ms[r] = bc->tot.assemble_ms;
                        bc->user_ms[r] = bc->tot.user_ms;
                        bc->sys_ms[r] = bc->tot.sys_ms;
                        bc->gen_cpu[r] = bc->tot.cpu_ms;
                    } else if (which == 1) {
                        bc->raw_cpu[r] = cpu;
                    }
                }
            }
            core_progress_step(&prog, (uint64_t)(r + warmup + 1));
        }
        core_progress_end(&prog);
        report_generation(cases, ncase, rounds, doc);
    }

    if (part[2]) {
        // A moving eye, one vob_system per thread count.
        char pc[64];
        bench_level *PL;
        const scn_camera *pcam;
        if ((rc = resolve_case(levels, &nlevels, "--path", path_arg, &PL, &pcam, pc, sizeof pc))) goto done;
        rc = 1;
        double dur = scn_camera_duration(pcam);
        bench_path_info info;
        path = bench_path(PL, pcam, steps, width, height, lit, &next_id, &info);
        uint64_t path_requests = info.requests, path_pixels = info.pixels;
        uint32_t steps_with_windows = info.steps_with_windows;
        for (uint32_t t = 0; t < nthreads; t++) {
            char err[512];
            runs[t].threads = thread_counts[t];
            if (vob_system_create(PL->s, &(vob_system_desc){ .threads = thread_counts[t] }, &runs[t].sys, err,
                                  sizeof err)) {
                fprintf(stderr, "%s: %s\n", PL->s->path, err);
                goto done;
            }
            runs[t].lat =
                core_calloc((size_t)(path_requests ? path_requests : 1) * (size_t)path_rounds, sizeof(double));
            runs[t].seconds = core_calloc((size_t)path_rounds, sizeof(double));
        }
        core_progress_begin(&prog, "part 2", (uint64_t)(path_rounds + 1));
        for (int r = -1; r < path_rounds; r++) {
            for (uint32_t k = 0; k < nthreads; k++) {
                thread_run *tr = &runs[(k + (uint32_t)(r + 1)) % nthreads];
                size_t keep = tr->lat_count;
                double sec = run_path(tr, path, steps, &PL->pose);
                if (r < 0) {
                    tr->lat_count = keep; // warm-up round: not counted
                    continue;
                }
                tr->seconds[r] = sec;
            }
            core_progress_step(&prog, (uint64_t)(r + 2));
        }
        core_progress_end(&prog);
        report_threads(runs, nthreads, PL, pc, steps, dur, steps_with_windows, path_requests, path_pixels,
                       path_rounds, doc);
    }

    if (part[3]) part_latency(cases, ncase, width, height, rounds, &next_id, doc);
    rc = 0;
    if (json && core_json_write(json, doc) != CORE_OK) rc = 1;
done:
    cJSON_Delete(doc);
    for (uint32_t t = 0; t < nthreads; t++) {
        vob_system_destroy(runs[t].sys);
        core_free(runs[t].lat);
        core_free(runs[t].seconds);
    }
    core_free(path);
    core_free(hits);
    for (uint32_t c = 0; c < ncase; c++) {
        core_free(cases[c].log.casts);
        core_free(cases[c].log.occlusions);
        core_free(cases[c].gen_ms);
        core_free(cases[c].raw_ms);
        core_free(cases[c].pkt_ms);
        core_free(cases[c].asm_ms);
        core_free(cases[c].user_ms);
        core_free(cases[c].sys_ms);
        core_free(cases[c].gen_cpu);
        core_free(cases[c].raw_cpu);
    }
    for (uint32_t i = 0; i < nlevels; i++) bench_level_free(&levels[i]);
    return rc;
}
