/* mirage-bench-shadows: what lit and shadow polygons (PAPER §1.3) cost,
 * measured side by side.
 *
 * For each level named (gallery funhouse atrium cornell-sphere by default),
 * at the pose of t = 0:
 *  1. classification: shd_compute of the whole scene (state creation,
 *     splitting, one ray per piece, the piece mesh), wall time on 1 thread
 *     and on all cores (core_cpu_count()), interleaved round by round; the
 *     median of each and the speed-up, with the scene's triangles, the
 *     piece triangles it gives and their ratio, the receivers (per light)
 *     wholly lit, wholly in shadow and split, and the rays asked. The two
 *     meshes are compared bit for bit (threads must not change the result);
 *  2. incremental update (levels with movers only): a kept state is
 *     classified at t = 0, then the movers advance by 1/30 s per step and
 *     shd_update runs on 1 thread (as the walkthrough's background thread
 *     does) after each ray_world_set_pose; the median update time, the
 *     median count of triangles classified again and their share of all,
 *     and the median update time as a ratio to a full 1-thread shd_compute;
 *  3. frame cost: headless frames (no read-back) at 1280x720, lit,
 *     --method vobj at the level's max_depth but without a virtual-object
 *     system (curved portals then show their own share only, as in
 *     mirage-bench-frames), on the level's first three cameras in sorted
 *     order, interleaving round by round (a) a world with the scene's own
 *     geometry and shadows off and (b) a world with the shadow pieces and
 *     shadows on: median frame time of each, b/a, and triangles drawn.
 *
 * As a yardstick for the speed-up, the machine's own is measured too: the
 * same fixed arithmetic on 1 thread and on every core at once (ideal: the
 * core count; shared or oversubscribed CPUs give less).
 *
 * Prints text tables; --json writes the same numbers. It never fails on time.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <threads.h>

#include "core.h"
#include "core_json.h"
#include "lvl.h"
#include "ray.h"
#include "rdr.h"
#include "shd.h"

#define MAX_LEVELS 16
#define MAX_CAMS 3
#define FRAME_WARMUP 1 /* interleaved rounds not counted, after each world's first frame */

static const char k_help[] =
    "usage: mirage-bench-shadows [LEVEL...] [--rounds N] [--steps K] [--size WxH] [--json FILE]\n"
    "What lit and shadow polygons cost, per level, at the pose of t = 0:\n"
    "  1. shd_compute of the whole scene on 1 thread and on all cores (median of N rounds);\n"
    "  2. levels with movers: shd_update on 1 thread over K steps of 1/30 s (median);\n"
    "  3. frame time, lit, --method vobj at the level's max_depth, no virtual-object system,\n"
    "     on the level's first 3 cameras (sorted): scene geometry with shadows off vs\n"
    "     shadow pieces with shadows on (median of N rounds, interleaved).\n"
    "Defaults: gallery funhouse atrium cornell-sphere, 3 rounds, 10 steps, 1280x720.\n"
    "--json FILE writes the same numbers as JSON. Never fails on time.\n";

typedef struct cls_result {
    uint32_t scene_tris, piece_tris, piece_vertices;
    shd_stats st;               /* of the last all-cores run */
    double ms1, msn;            /* medians */
    double min1, max1, minn, maxn;
    bool identical;             /* 1-thread and all-cores meshes agree bit for bit */
} cls_result;

typedef struct upd_result {
    bool has;                   /* the level has movers */
    uint32_t movers;
    double first_ms;            /* the state's first shd_update (everything, t = 0) */
    double med_ms, min_ms, max_ms;
    uint32_t med_reclassified, min_reclassified, max_reclassified;
    double share;               /* med_reclassified / scene triangles */
    double vs_full;             /* med_ms / cls ms1 */
} upd_result;

typedef struct frm_result {
    char camera[SCN_NAME_MAX];
    double ms[2], min[2], max[2]; /* a, b */
    uint64_t tris[2];           /* triangles drawn */
    uint32_t world_tris[2];     /* rdr_stats.world_triangles */
    bool shadowed[2];
    uint32_t views, curved;     /* portal nodes, curved-portal windows (b's) */
} frm_result;

typedef struct level_result {
    char name[SCN_NAME_MAX];    /* the level file's name, without .json */
    char title[SCN_NAME_MAX];   /* the scene's own name */
    int depth;
    uint32_t lights;
    cls_result cls;
    upd_result upd;
    frm_result frm[MAX_CAMS];
    int ncam;
} level_result;

typedef struct opts {
    const char *levels[MAX_LEVELS];
    int nlevels;
    int rounds, steps;
    uint32_t width, height;
    const char *json;
} opts;

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static int cmp_u32(const void *a, const void *b)
{
    uint32_t x = *(const uint32_t *)a, y = *(const uint32_t *)b;
    return x < y ? -1 : x > y;
}

/* Sorts v and gives its median (the upper one of an even count), min, max. */
static double median(double *v, int n, double *mn, double *mx)
{
    qsort(v, (size_t)n, sizeof *v, cmp_double);
    if (mn) *mn = v[0];
    if (mx) *mx = v[n - 1];
    return v[n / 2];
}

static double ms_since(uint64_t t0) { return (double)(core_time_ns() - t0) * 1e-6; }

/* A whole decimal number in [lo, hi], nothing after it. */
static bool parse_int(const char *s, long lo, long hi, long *out)
{
    if (!s || !*s) return false;
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || *end || v < lo || v > hi) return false;
    *out = v;
    return true;
}

static bool parse_size(const char *s, uint32_t *w, uint32_t *h)
{
    char buf[64];
    if (!s || strlen(s) >= sizeof buf) return false;
    snprintf(buf, sizeof buf, "%s", s);
    char *x = strchr(buf, 'x');
    if (!x) return false;
    *x = '\0';
    long a, b;
    if (!parse_int(buf, 1, 16384, &a) || !parse_int(x + 1, 1, 16384, &b)) return false;
    *w = (uint32_t)a;
    *h = (uint32_t)b;
    return true;
}

/* Returns -1 to go on, else the exit status. */
static int parse_args(int argc, char **argv, opts *o)
{
    static const char *const defaults[] = { "gallery", "funhouse", "atrium", "cornell-sphere" };
    *o = (opts){ .rounds = 3, .steps = 10, .width = 1280, .height = 720 };
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        bool has_value = i + 1 < argc;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            fputs(k_help, stdout);
            return 0;
        } else if (!strcmp(a, "--rounds") || !strcmp(a, "--steps") || !strcmp(a, "--size") ||
                   !strcmp(a, "--json")) {
            if (!has_value) {
                fprintf(stderr, "mirage-bench-shadows: %s needs a value (see --help)\n", a);
                return 2;
            }
            const char *v = argv[++i];
            long n;
            if (!strcmp(a, "--rounds")) {
                if (!parse_int(v, 1, 10000, &n)) {
                    fprintf(stderr, "mirage-bench-shadows --rounds: \"%s\" is not a whole number in 1..10000\n", v);
                    return 2;
                }
                o->rounds = (int)n;
            } else if (!strcmp(a, "--steps")) {
                if (!parse_int(v, 1, 10000, &n)) {
                    fprintf(stderr, "mirage-bench-shadows --steps: \"%s\" is not a whole number in 1..10000\n", v);
                    return 2;
                }
                o->steps = (int)n;
            } else if (!strcmp(a, "--size")) {
                if (!parse_size(v, &o->width, &o->height)) {
                    fprintf(stderr, "mirage-bench-shadows --size: \"%s\" is not WIDTHxHEIGHT (1..16384 each)\n", v);
                    return 2;
                }
            } else {
                o->json = v;
            }
        } else if (a[0] == '-') {
            fprintf(stderr, "mirage-bench-shadows: unknown option %s (see --help)\n", a);
            return 2;
        } else {
            if (o->nlevels == MAX_LEVELS) {
                fprintf(stderr, "mirage-bench-shadows: at most %d levels\n", MAX_LEVELS);
                return 2;
            }
            o->levels[o->nlevels++] = a;
        }
    }
    if (!o->nlevels)
        for (size_t k = 0; k < CORE_COUNTOF(defaults); k++) o->levels[o->nlevels++] = defaults[k];
    return -1;
}

/* ---- the machine's own speed-up ----------------------------------------------------- */
#define SPIN_ITERATIONS 40000000L

static int spin(void *arg)
{
    double x = 1.0;
    for (long i = 0; i < SPIN_ITERATIONS; i++) x = x * 1.0000001 + 1e-9; // a dependent chain: no memory, no SIMD
    *(double *)arg = x;
    return 0;
}

/* Runs SPIN_ITERATIONS on each of n threads at once (this one included); wall ms. */
static double spin_ms(uint32_t n)
{
    thrd_t th[64];
    double out[64];
    n = CORE_CLAMP(n, 1u, 64u);
    uint64_t t0 = core_time_ns();
    for (uint32_t i = 1; i < n; i++)
        if (thrd_create(&th[i], spin, &out[i]) != thrd_success) core_panic("cannot start a thread");
    spin(&out[0]);
    for (uint32_t i = 1; i < n; i++) thrd_join(th[i], NULL);
    return ms_since(t0);
}

/* Throughput of n threads against one: n * t(1) / t(n), medians of rounds. */
static double machine_speedup(uint32_t n, int rounds)
{
    double *t1 = core_calloc((size_t)rounds, sizeof *t1), *tn = core_calloc((size_t)rounds, sizeof *tn);
    for (int r = 0; r < rounds; r++) {
        t1[r] = spin_ms(1);
        tn[r] = spin_ms(n);
    }
    double m1 = median(t1, rounds, NULL, NULL), mn = median(tn, rounds, NULL, NULL);
    core_free(t1);
    core_free(tn);
    return mn > 0 ? (double)n * m1 / mn : 0;
}

/* ---- per level ------------------------------------------------------------------ */
typedef struct bench {
    const opts *o;
    rdr_system *sys;
    uint32_t threads;           /* all cores */
    double machine_speedup;     /* of the fixed arithmetic on all cores */
    core_progress prog;
    uint64_t done;
} bench;

static void step(bench *b)
{
    core_progress_step(&b->prog, ++b->done);
}

static bool meshes_equal(const shd_mesh *x, const shd_mesh *y, uint32_t scene_tris)
{
    return x->tri_count == y->tri_count && x->vertex_count == y->vertex_count &&
           !memcmp(x->vertices, y->vertices, (size_t)x->vertex_count * sizeof *x->vertices) &&
           !memcmp(x->indices, y->indices, (size_t)x->tri_count * 3 * sizeof *x->indices) &&
           !memcmp(x->tri_source, y->tri_source, (size_t)x->tri_count * sizeof *x->tri_source) &&
           !memcmp(x->tri_lights, y->tri_lights, (size_t)x->tri_count * sizeof *x->tri_lights) &&
           !memcmp(x->first_piece, y->first_piece, ((size_t)scene_tris + 1) * sizeof *x->first_piece);
}

/* Part 1. Leaves the all-cores mesh of the last round in *mesh. */
static void bench_classify(bench *b, const scn_scene *s, const scn_pose *pose, const ray_world *rw, cls_result *r,
                           shd_mesh *mesh)
{
    const int rounds = b->o->rounds;
    double *t1 = core_calloc((size_t)rounds, sizeof *t1), *tn = core_calloc((size_t)rounds, sizeof *tn);
    r->identical = true;
    memset(mesh, 0, sizeof *mesh);
    for (int k = 0; k < rounds; k++) {
        shd_mesh m1, mn;
        shd_stats st1, stn;
        uint64_t t0 = core_time_ns();
        shd_compute(s, pose, rw, 1, &m1, &st1);
        t1[k] = ms_since(t0);
        step(b);
        t0 = core_time_ns();
        shd_compute(s, pose, rw, b->threads, &mn, &stn);
        tn[k] = ms_since(t0);
        step(b);
        if (!meshes_equal(&m1, &mn, s->tri_count)) r->identical = false;
        shd_mesh_free(&m1);
        shd_mesh_free(mesh);
        *mesh = mn;
        r->st = stn;
    }
    r->scene_tris = s->tri_count;
    r->piece_tris = mesh->tri_count;
    r->piece_vertices = mesh->vertex_count;
    r->ms1 = median(t1, rounds, &r->min1, &r->max1);
    r->msn = median(tn, rounds, &r->minn, &r->maxn);
    core_free(t1);
    core_free(tn);
}

/* Part 2. Leaves the ray world posed at t = 0 again. */
static void bench_update(bench *b, const scn_scene *s, ray_world *rw, double full_ms, upd_result *r)
{
    r->movers = s->mover_count;
    r->has = s->mover_count > 0;
    if (!r->has) return;
    const int steps = b->o->steps;
    double *ms = core_calloc((size_t)steps, sizeof *ms);
    uint32_t *re = core_calloc((size_t)steps, sizeof *re);
    scn_pose pose;
    scn_pose_init(&pose, s);
    shd_state *state = shd_state_create(s);
    shd_mesh m;
    shd_stats st;
    scn_pose_at(&pose, s, 0.0);
    ray_world_set_pose(rw, &pose);
    uint64_t t0 = core_time_ns();
    shd_update(state, &pose, rw, 1, &m, &st);
    r->first_ms = ms_since(t0);
    shd_mesh_free(&m);
    step(b);
    for (int k = 0; k < steps; k++) {
        scn_pose_at(&pose, s, (double)(k + 1) / 30.0);
        ray_world_set_pose(rw, &pose);
        t0 = core_time_ns();
        shd_update(state, &pose, rw, 1, &m, &st);
        ms[k] = ms_since(t0);
        re[k] = st.reclassified;
        shd_mesh_free(&m);
        step(b);
    }
    shd_state_destroy(state);
    scn_pose_at(&pose, s, 0.0);
    ray_world_set_pose(rw, &pose);
    scn_pose_deinit(&pose);
    r->med_ms = median(ms, steps, &r->min_ms, &r->max_ms);
    qsort(re, (size_t)steps, sizeof *re, cmp_u32);
    r->med_reclassified = re[steps / 2];
    r->min_reclassified = re[0];
    r->max_reclassified = re[steps - 1];
    r->share = s->tri_count ? (double)r->med_reclassified / s->tri_count : 0;
    r->vs_full = full_ms > 0 ? r->med_ms / full_ms : 0;
    core_free(ms);
    core_free(re);
}

static const scn_scene *g_sort_scene; /* for cmp_camera (one thread) */
static int cmp_camera(const void *a, const void *b)
{
    return strcmp(g_sort_scene->cameras[*(const uint32_t *)a].name, g_sort_scene->cameras[*(const uint32_t *)b].name);
}

/* Part 3. The mesh stays the caller's (rdr_geometry_build copies it). */
static int bench_frames(bench *b, const scn_scene *s, const scn_pose *pose, const shd_mesh *mesh, level_result *lr)
{
    const int rounds = b->o->rounds;
    uint32_t *order = core_malloc((s->camera_count ? s->camera_count : 1) * sizeof *order);
    for (uint32_t i = 0; i < s->camera_count; i++) order[i] = i;
    g_sort_scene = s;
    qsort(order, s->camera_count, sizeof *order, cmp_camera);
    lr->ncam = (int)(s->camera_count < MAX_CAMS ? s->camera_count : MAX_CAMS);
    scn_view views[MAX_CAMS];
    for (int c = 0; c < lr->ncam; c++) {
        const scn_camera *cam = &s->cameras[order[c]];
        snprintf(lr->frm[c].camera, sizeof lr->frm[c].camera, "%s", cam->name);
        scn_camera_view(cam, 0, &views[c]);
    }
    core_free(order);
    if (!lr->ncam) return CORE_OK;
    // One world and one target per configuration: a target's per-frame
    // resources are bound to the world it last drew (and must go before it).
    rdr_world *w[2] = { NULL, NULL };
    rdr_offscreen *off[2] = { NULL, NULL };
    int rc = CORE_OK;
    for (int k = 0; k < 2 && rc == CORE_OK; k++) {
        rc = rdr_world_create(b->sys, s, &w[k]);
        if (rc == CORE_OK) rc = rdr_offscreen_create(b->sys, b->o->width, b->o->height, 1, &off[k]);
    }
    if (rc != CORE_OK) {
        for (int k = 0; k < 2; k++) rdr_offscreen_destroy(off[k]);
        for (int k = 0; k < 2; k++) rdr_world_destroy(w[k]);
        return rc;
    }
    rdr_settings set[2] = {
        { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_LIT, .depth = s->max_depth, .vobj = VOB_MIRAGE,
          .shadows = false },
        { .method = RDR_METHOD_VOBJ, .shading = RDR_SHADING_LIT, .depth = s->max_depth, .vobj = VOB_MIRAGE,
          .shadows = true },
    };
    // The shadow pieces go into world b at its next frame: a warm-up frame
    // swaps them in (world a gets its first frame too).
    rdr_world_set_geometry(w[1], rdr_geometry_build(s, mesh));
    for (int k = 0; k < 2 && rc == CORE_OK; k++) {
        rdr_stats st;
        rc = rdr_offscreen_render(off[k], w[k], &views[0], pose, &set[k], NULL, &st);
        if (k == 1 && rc == CORE_OK && (!st.geometry_swapped || !st.shadowed))
            fprintf(stderr, "mirage-bench-shadows: %s: the shadow pieces did not go in at the warm-up frame\n",
                    s->name);
    }
    double *ms = core_calloc((size_t)lr->ncam * 2 * (size_t)rounds, sizeof *ms);
    for (int r = -FRAME_WARMUP; r < rounds && rc == CORE_OK; r++) {
        for (int c = 0; c < lr->ncam && rc == CORE_OK; c++)
            for (int k = 0; k < 2 && rc == CORE_OK; k++) {
                rdr_stats st;
                uint64_t t0 = core_time_ns();
                rc = rdr_offscreen_render(off[k], w[k], &views[c], pose, &set[k], NULL, &st);
                double dt = ms_since(t0);
                if (r >= 0) ms[((size_t)c * 2 + (size_t)k) * (size_t)rounds + (size_t)r] = dt;
                frm_result *f = &lr->frm[c];
                f->tris[k] = st.triangles_drawn;
                f->world_tris[k] = st.world_triangles;
                f->shadowed[k] = st.shadowed;
                if (k == 1) {
                    f->views = st.portal_nodes;
                    f->curved = st.vobj_windows;
                }
            }
        step(b);
    }
    if (rc == CORE_OK)
        for (int c = 0; c < lr->ncam; c++)
            for (int k = 0; k < 2; k++) {
                frm_result *f = &lr->frm[c];
                f->ms[k] = median(&ms[((size_t)c * 2 + (size_t)k) * (size_t)rounds], rounds, &f->min[k], &f->max[k]);
            }
    core_free(ms);
    for (int k = 0; k < 2; k++) rdr_offscreen_destroy(off[k]);
    for (int k = 0; k < 2; k++) rdr_world_destroy(w[k]);
    return rc;
}

static int bench_level(bench *b, const char *path, level_result *lr)
{
    char err[1024];
    scn_scene *s = NULL;
    if (lvl_load(path, &s, err, sizeof err)) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    ray_world *rw = NULL;
    if (ray_world_create(s, 0, &rw, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", s->path, err);
        scn_destroy(s);
        return 1;
    }
    const char *base = strrchr(path, '/');
    base = base ? base + 1 : path;
    size_t len = strlen(base);
    if (len > 5 && !strcmp(base + len - 5, ".json")) len -= 5;
    snprintf(lr->name, sizeof lr->name, "%.*s", (int)len, base);
    snprintf(lr->title, sizeof lr->title, "%s", s->name);
    lr->depth = s->max_depth;
    lr->lights = s->light_count;
    const int rounds = b->o->rounds;
    uint32_t ncam = s->camera_count < MAX_CAMS ? s->camera_count : MAX_CAMS;
    uint64_t total = (uint64_t)rounds * 2 + (s->mover_count ? (uint64_t)b->o->steps + 1 : 0) +
                     (ncam ? (uint64_t)(rounds + FRAME_WARMUP) : 0);
    b->done = 0;
    core_progress_begin(&b->prog, lr->name, total);
    scn_pose pose;
    scn_pose_init(&pose, s); // t = 0
    ray_world_set_pose(rw, &pose);
    shd_mesh mesh;
    bench_classify(b, s, &pose, rw, &lr->cls, &mesh);
    bench_update(b, s, rw, lr->cls.ms1, &lr->upd);
    int rc = bench_frames(b, s, &pose, &mesh, lr) ? 1 : 0;
    core_progress_end(&b->prog);
    if (rc) fprintf(stderr, "mirage-bench-shadows: %s: rendering failed\n", s->path);
    shd_mesh_free(&mesh);
    scn_pose_deinit(&pose);
    ray_world_destroy(rw);
    scn_destroy(s);
    return rc;
}

/* ---- output --------------------------------------------------------------------- */
static void print_text(const bench *b, const level_result *lr, int n)
{
    const opts *o = b->o;
    printf("Mirage shadow benchmark: %d level(s), pose t = 0, %d rounds (median of each), %u cores, device %s\n", n,
           o->rounds, b->threads, rdr_system_device_name(b->sys));

    printf("\n1. Classification: shd_compute of the whole scene, wall time, 1 thread vs %u\n", b->threads);
    printf("%-15s %6s %10s %10s %6s %9s %8s %8s %8s %6s %10s %9s %9s %8s %5s\n", "level", "lights", "scene_tris",
           "piece_tris", "ratio", "receivers", "lit", "shadow", "split", "capped", "rays", "ms_1t", "ms_all",
           "speedup", "same");
    for (int i = 0; i < n; i++) {
        const cls_result *c = &lr[i].cls;
        printf("%-15s %6u %10u %10u %5.2fx %9u %8u %8u %8u %6u %10llu %9.1f %9.1f %7.2fx %5s\n", lr[i].name,
               lr[i].lights, c->scene_tris, c->piece_tris, c->scene_tris ? (double)c->piece_tris / c->scene_tris : 0,
               c->st.receivers, c->st.lit, c->st.shadowed, c->st.split, c->st.capped,
               (unsigned long long)c->st.rays, c->ms1, c->msn, c->msn > 0 ? c->ms1 / c->msn : 0,
               c->identical ? "yes" : "NO");
    }
    printf("(receivers: triangles classified, per light summed; same: 1-thread and %u-thread meshes bit for bit)\n",
           b->threads);
    printf("(yardstick: fixed arithmetic on %u threads runs %.2fx as fast as on 1 on this machine)\n", b->threads,
           b->machine_speedup);

    printf("\n2. Incremental update: shd_update on 1 thread, %d steps of 1/30 s after t = 0 (levels with movers)\n",
           o->steps);
    printf("%-15s %6s %9s %9s %9s %9s %12s %7s %10s\n", "level", "movers", "first_ms", "median_ms", "min_ms",
           "max_ms", "reclassified", "share", "vs_full_1t");
    int none = 0;
    for (int i = 0; i < n; i++) {
        const upd_result *u = &lr[i].upd;
        if (!u->has) {
            none++;
            continue;
        }
        printf("%-15s %6u %9.1f %9.2f %9.2f %9.2f %12u %6.1f%% %9.3fx\n", lr[i].name, u->movers, u->first_ms,
               u->med_ms, u->min_ms, u->max_ms, u->med_reclassified, 100.0 * u->share, u->vs_full);
    }
    if (none) {
        printf("no movers:");
        for (int i = 0; i < n; i++)
            if (!lr[i].upd.has) printf(" %s", lr[i].name);
        printf("\n");
    }
    printf("(first_ms: the state's first update, everything at t = 0; reclassified: median per step, share of the "
           "scene's triangles; vs_full_1t: median update / 1-thread shd_compute)\n");

    printf("\n3. Frame cost: %ux%u, lit, --method vobj at the level's max_depth, no read-back, %d rounds interleaved\n",
           o->width, o->height, o->rounds);
    printf("   No virtual-object system: curved portals show their own share only (as mirage-bench-frames).\n");
    printf("   a: scene geometry, shadows off; b: shadow pieces, shadows on.\n");
    printf("%-15s %-14s %5s %9s %9s %7s %11s %11s %10s %10s %6s %6s\n", "level", "camera", "depth", "a_ms", "b_ms",
           "b/a", "a_tris", "b_tris", "a_world", "b_world", "views", "curved");
    for (int i = 0; i < n; i++) {
        if (!lr[i].ncam) printf("%-15s (no cameras)\n", lr[i].name);
        for (int c = 0; c < lr[i].ncam; c++) {
            const frm_result *f = &lr[i].frm[c];
            printf("%-15s %-14s %5d %9.2f %9.2f %6.2fx %11llu %11llu %10u %10u %6u %6u%s\n", lr[i].name, f->camera,
                   lr[i].depth, f->ms[0], f->ms[1], f->ms[0] > 0 ? f->ms[1] / f->ms[0] : 0,
                   (unsigned long long)f->tris[0], (unsigned long long)f->tris[1], f->world_tris[0],
                   f->world_tris[1], f->views, f->curved, f->shadowed[1] && !f->shadowed[0] ? "" : "  (!shadowed)");
        }
    }
    printf("(tris: triangles drawn, all views; world: triangles in the world's buffers; views: portal views drawn; "
           "curved: curved-portal windows)\n");
}

static cJSON *json_doc(const bench *b, const level_result *lr, int n)
{
    const opts *o = b->o;
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "device", rdr_system_device_name(b->sys));
    core_json_count(doc, "pose_time", 0);
    core_json_count(doc, "rounds", (uint64_t)o->rounds);
    core_json_count(doc, "steps", (uint64_t)o->steps);
    core_json_real(doc, "step_seconds", 1.0 / 30.0, 6);
    core_json_count(doc, "threads", b->threads);
    core_json_real(doc, "machine_speedup", b->machine_speedup, 4);
    core_json_count(doc, "width", o->width);
    core_json_count(doc, "height", o->height);
    cJSON_AddStringToObject(doc, "shading", "lit");
    cJSON_AddStringToObject(doc, "method", "vobj");
    cJSON_AddBoolToObject(doc, "vobj_system", false);
    cJSON *levels = cJSON_AddArrayToObject(doc, "levels");
    for (int i = 0; i < n; i++) {
        const cls_result *c = &lr[i].cls;
        const upd_result *u = &lr[i].upd;
        cJSON *L = cJSON_CreateObject();
        cJSON_AddStringToObject(L, "level", lr[i].name);
        cJSON_AddStringToObject(L, "title", lr[i].title);
        core_json_count(L, "lights", lr[i].lights);
        cJSON_AddNumberToObject(L, "max_depth", lr[i].depth);
        cJSON *cl = cJSON_AddObjectToObject(L, "classification");
        core_json_count(cl, "scene_triangles", c->scene_tris);
        core_json_count(cl, "piece_triangles", c->piece_tris);
        core_json_count(cl, "piece_vertices", c->piece_vertices);
        core_json_real(cl, "ratio", c->scene_tris ? (double)c->piece_tris / c->scene_tris : 0, 4);
        core_json_count(cl, "receivers", c->st.receivers);
        core_json_count(cl, "lit", c->st.lit);
        core_json_count(cl, "shadowed", c->st.shadowed);
        core_json_count(cl, "split", c->st.split);
        core_json_count(cl, "capped", c->st.capped);
        core_json_count(cl, "silhouette_edges", c->st.silhouette_edges);
        core_json_count(cl, "occluder_tests", c->st.occluder_tests);
        core_json_count(cl, "rays", c->st.rays);
        core_json_real(cl, "ms_1_thread", c->ms1, 3);
        core_json_real(cl, "min_ms_1_thread", c->min1, 3);
        core_json_real(cl, "max_ms_1_thread", c->max1, 3);
        core_json_real(cl, "ms_all_threads", c->msn, 3);
        core_json_real(cl, "min_ms_all_threads", c->minn, 3);
        core_json_real(cl, "max_ms_all_threads", c->maxn, 3);
        core_json_real(cl, "speedup", c->msn > 0 ? c->ms1 / c->msn : 0, 4);
        cJSON_AddBoolToObject(cl, "identical", c->identical);
        if (u->has) {
            cJSON *up = cJSON_AddObjectToObject(L, "update");
            core_json_count(up, "movers", u->movers);
            core_json_count(up, "threads", 1);
            core_json_real(up, "first_ms", u->first_ms, 3);
            core_json_real(up, "median_ms", u->med_ms, 3);
            core_json_real(up, "min_ms", u->min_ms, 3);
            core_json_real(up, "max_ms", u->max_ms, 3);
            core_json_count(up, "median_reclassified", u->med_reclassified);
            core_json_count(up, "min_reclassified", u->min_reclassified);
            core_json_count(up, "max_reclassified", u->max_reclassified);
            core_json_real(up, "reclassified_share", u->share, 5);
            core_json_real(up, "ratio_to_full_1_thread", u->vs_full, 5);
        } else {
            cJSON_AddNullToObject(L, "update");
        }
        cJSON *frames = cJSON_AddArrayToObject(L, "frames");
        for (int k = 0; k < lr[i].ncam; k++) {
            const frm_result *fr = &lr[i].frm[k];
            cJSON *f = cJSON_CreateObject();
            cJSON_AddStringToObject(f, "camera", fr->camera);
            core_json_real(f, "a_median_ms", fr->ms[0], 3);
            core_json_real(f, "a_min_ms", fr->min[0], 3);
            core_json_real(f, "a_max_ms", fr->max[0], 3);
            core_json_real(f, "b_median_ms", fr->ms[1], 3);
            core_json_real(f, "b_min_ms", fr->min[1], 3);
            core_json_real(f, "b_max_ms", fr->max[1], 3);
            core_json_real(f, "ratio_b_to_a", fr->ms[0] > 0 ? fr->ms[1] / fr->ms[0] : 0, 4);
            core_json_count(f, "a_triangles", fr->tris[0]);
            core_json_count(f, "b_triangles", fr->tris[1]);
            core_json_count(f, "a_world_triangles", fr->world_tris[0]);
            core_json_count(f, "b_world_triangles", fr->world_tris[1]);
            cJSON_AddBoolToObject(f, "a_shadowed", fr->shadowed[0]);
            cJSON_AddBoolToObject(f, "b_shadowed", fr->shadowed[1]);
            core_json_count(f, "views", fr->views);
            core_json_count(f, "curved_windows", fr->curved);
            cJSON_AddItemToArray(frames, f);
        }
        cJSON_AddItemToArray(levels, L);
    }
    return doc;
}

int main(int argc, char **argv)
{
    opts o;
    int rc = parse_args(argc, argv, &o);
    if (rc >= 0) return rc;
    // Every level resolves before any work starts.
    char (*paths)[SCN_PATH_MAX] = core_calloc((size_t)o.nlevels, sizeof *paths);
    char err[1024];
    for (int i = 0; i < o.nlevels; i++)
        if (lvl_resolve(o.levels[i], paths[i], sizeof paths[i], err, sizeof err)) {
            fprintf(stderr, "%s\n", err);
            core_free(paths);
            return 2;
        }
    ray_thread_init();
    bench b = { .o = &o, .threads = core_cpu_count() };
    if (rdr_system_create(&(rdr_init){ 0 }, &b.sys)) {
        core_free(paths);
        return 1;
    }
    b.machine_speedup = machine_speedup(b.threads, o.rounds);
    level_result *lr = core_calloc((size_t)o.nlevels, sizeof *lr);
    int n = 0;
    rc = 0;
    for (; n < o.nlevels; n++)
        if ((rc = bench_level(&b, paths[n], &lr[n]))) break;
    if (!rc) {
        print_text(&b, lr, n);
        if (o.json) {
            cJSON *doc = json_doc(&b, lr, n);
            if (core_json_write(o.json, doc) != CORE_OK) rc = 1;
            cJSON_Delete(doc);
        }
    }
    core_free(lr);
    core_free(paths);
    rdr_system_destroy(b.sys);
    return rc;
}
