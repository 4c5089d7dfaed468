/* mirage-bench-cluster: one configuration of the cluster, timed on a
 * camera path (tools/bench_cluster.py runs the table of them).
 *
 * The path's views (as mirage-bench-vobj's part 2: `--steps` views evenly
 * over the camera's path, each view's requests as the renderer builds them,
 * lit with shadows off so that workers may take every tile) are handed to a
 * vob_system of `--threads` local threads paced to `--pace` rays per second
 * together, with the workers of `--workers` beside them: a step's requests
 * are submitted and polled for until all have landed, then the next step's.
 * `--warmup` rounds (1) warm up (the workers load the level and pose it),
 * then `--rounds` rounds are timed. Per round: the seconds, the rays cast, each
 * request's submit -> result; the assembly time summed (the engine's own
 * serial part); the tiles done locally and by each worker.
 *
 * `--disturb PID:slow|kill` signals a worker halfway through the first
 * timed round (BENCH_AT_MS into its middle step, the step's tiles out at
 * the workers): SIGUSR1, which quarters a paced mirage-worker's rate, or
 * SIGKILL. `--verify` then traces the path once more on one local thread
 * alone and checks that every round's results were the same meshes (exit
 * status 1 when not).
 *
 * Prints one line, --json writes the figures. It never fails on time.
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench_kit.h"
#include "core.h"
#include "core_json.h"
#include "net.h"

#define MAX_WORKERS 64

static const char k_help[] =
    "usage: mirage-bench-cluster [--path LEVEL:CAMERA] [--steps N] [--size WxH] [--shading lit|unlit]\n"
    "                            [--rounds N] [--warmup N] [--threads N] [--pace RAYS_PER_S]\n"
    "                            [--workers HOST:PORT,... --key-file FILE] [--scheduler mirage|paper]\n"
    "                            [--disturb PID:slow|kill] [--verify] [--json FILE]\n"
    "Defaults: funhouse:tour, 30 steps, 640x360, unlit, 3 rounds after 1 warm-up round, 1 local thread,\n"
    "unpaced.\n"
    "--threads 0 (with --workers): local threads only while no worker is connected.\n";

typedef struct counts {
    uint64_t local_tiles;
    net_worker_stats w[MAX_WORKERS];
    uint32_t workers;
} counts;

static void take_counts(vob_system *v, net_client *c, counts *out)
{
    out->local_tiles = vob_system_get_counts(v).local_tiles;
    out->workers = c ? CORE_MIN(net_client_stats(c, out->w, MAX_WORKERS), (uint32_t)MAX_WORKERS) : 0;
}

typedef struct disturb {
    int pid, sig;
} disturb;

static void disturb_now(void *ctx)
{
    const disturb *d = ctx;
    if (kill(d->pid, d->sig)) fprintf(stderr, "mirage-bench-cluster: --disturb %d: cannot signal it\n", d->pid);
}

/* The path's results traced by one local thread alone: their digest. */
static uint64_t local_digest(const bench_level *L, const bench_step *path, uint32_t steps, size_t requests)
{
    vob_system *sys;
    char err[512];
    vob_system_desc sd = { .threads = 1 };
    if (vob_system_create(L->s, &sd, &sys, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", L->s->path, err);
        return 0;
    }
    double *lat = core_calloc(requests ? requests : 1, sizeof *lat);
    bench_path_run pr = { .lat = lat };
    bench_run_path(sys, path, steps, &L->pose, &pr);
    vob_system_destroy(sys);
    core_free(lat);
    return pr.digest;
}

static int usage(const char *what)
{
    fprintf(stderr, "mirage-bench-cluster: %s (see --help)\n", what);
    return 2;
}

int main(int argc, char **argv)
{
    const char *path_arg = "funhouse:tour", *workers = NULL, *key_file = NULL, *json = NULL;
    uint32_t steps = 30, width = 640, height = 360, threads = 1;
    int rounds = 3, warmup = 1;
    double pace = 0;
    bool lit = false, verify = false;
    disturb dist = { 0 };
    net_scheduler scheduler = NET_SCHEDULER_MIRAGE;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "-h") || !strcmp(a, "--help")) {
            fputs(k_help, stdout);
            return 0;
        }
        if (!strcmp(a, "--verify")) {
            verify = true;
            continue;
        }
        if (!v) return usage("an option without its value");
        i++;
        if (!strcmp(a, "--path")) path_arg = v;
        else if (!strcmp(a, "--steps")) steps = (uint32_t)atoi(v);
        else if (!strcmp(a, "--size")) {
            if (sscanf(v, "%ux%u", &width, &height) != 2 || !width || !height) return usage("--size: not WIDTHxHEIGHT");
        } else if (!strcmp(a, "--shading")) lit = !strcmp(v, "lit");
        else if (!strcmp(a, "--rounds")) rounds = atoi(v);
        else if (!strcmp(a, "--warmup")) warmup = atoi(v);
        else if (!strcmp(a, "--threads")) threads = (uint32_t)atoi(v);
        else if (!strcmp(a, "--pace")) pace = atof(v);
        else if (!strcmp(a, "--workers")) workers = v;
        else if (!strcmp(a, "--key-file")) key_file = v;
        else if (!strcmp(a, "--json")) json = v;
        else if (!strcmp(a, "--disturb")) {
            char how[8];
            bool known = sscanf(v, "%d:%7s", &dist.pid, how) == 2 && (!strcmp(how, "slow") || !strcmp(how, "kill"));
            if (!known || dist.pid <= 0) return usage("--disturb: not PID:slow or PID:kill");
            dist.sig = strcmp(how, "slow") ? SIGKILL : SIGUSR1;
        }
        else if (!strcmp(a, "--scheduler")) {
            if (!net_scheduler_parse(v, &scheduler)) return usage("--scheduler: mirage or paper");
        }
        else return usage("an unknown option");
    }
    if (steps < 1 || steps > 10000 || rounds < 1 || rounds > 100 || warmup < 0 || warmup > 10 || threads > 64 ||
        !(pace >= 0))
        return usage("--steps 1..10000, --rounds 1..100, --warmup 0..10, --threads 0..64, --pace >= 0");
    if (threads == 0 && !workers) return usage("--threads 0 only with --workers");
    if (!workers != !key_file) return usage("--workers and --key-file go together");
    char lname[64], cname[64];
    const char *colon = strchr(path_arg, ':');
    if (!colon || colon == path_arg || (size_t)(colon - path_arg) >= sizeof lname || strlen(colon + 1) >= sizeof cname)
        return usage("--path: not LEVEL:CAMERA");
    snprintf(lname, sizeof lname, "%.*s", (int)(colon - path_arg), path_arg);
    snprintf(cname, sizeof cname, "%s", colon + 1);

    ray_thread_init();
    static bench_level L;
    if (bench_level_load(&L, lname)) return 1;
    const scn_camera *cam = scn_find_camera(L.s, cname);
    if (!cam) {
        fprintf(stderr, "mirage-bench-cluster: %s has no camera \"%s\"\n", L.s->path, cname);
        bench_level_free(&L);
        return 2;
    }
    uint64_t next_id = 0;
    bench_path_info info;
    bench_step *path = bench_path(&L, cam, steps, width, height, lit, &next_id, &info);
    int rc = 1;
    char err[512];
    vob_system *sys = NULL;
    net_client *client = NULL;
    double *lat = core_calloc((size_t)(info.requests ? info.requests : 1) * (size_t)rounds, sizeof *lat);
    double *secs = core_calloc((size_t)rounds, sizeof *secs);
    double *step_s = core_calloc((size_t)steps * (size_t)rounds, sizeof *step_s);
    uint64_t *digests = core_calloc((size_t)(rounds + warmup), sizeof *digests);
    double disturb_at_s = -1;
    double assemble_ms = 0;
    uint64_t rays = 0;
    size_t lat_count = 0;
    cJSON *doc = cJSON_CreateObject();
    vob_system_desc sd = { .threads = threads ? threads : 1, .pace = pace, .remote_only = threads == 0 };
    if (vob_system_create(L.s, &sd, &sys, err, sizeof err)) {
        fprintf(stderr, "%s: %s\n", L.s->path, err);
        goto done;
    }
    uint32_t ready = 0;
    if (workers) {
        net_client_desc cd = { .workers = workers, .key_file = key_file, .scene = L.s, .system = sys,
                               .scheduler = scheduler };
        if (net_client_start(&cd, &client, err, sizeof err)) {
            fprintf(stderr, "mirage-bench-cluster %s\n", err);
            goto done;
        }
        ready = net_client_wait(client, 10000);
    }
    counts before, after;
    for (int r = -warmup; r < rounds; r++) {
        if (r == 0) take_counts(sys, client, &before);
        bench_path_run pr = { .lat = lat + lat_count, .step_s = r >= 0 ? step_s + (size_t)r * steps : NULL };
        if (r == 0 && dist.pid) pr = (bench_path_run){ .lat = pr.lat, .step_s = pr.step_s, .at = disturb_now,
                                                       .at_ctx = &dist, .at_step = steps / 2 };
        double sec = bench_run_path(sys, path, steps, &L.pose, &pr);
        digests[r + warmup] = pr.digest;
        if (r < 0) continue; // warming up: the workers take the level and its pose
        if (pr.at) disturb_at_s = pr.at_s;
        secs[r] = sec;
        lat_count += pr.lat_count;
        rays = pr.rays;
        assemble_ms += pr.assemble_ms;
    }
    take_counts(sys, client, &after);
    int identical = -1; // not checked
    if (verify) {
        uint64_t want = local_digest(&L, path, steps, info.requests);
        identical = want != 0;
        for (int r = 0; r < rounds + warmup; r++) identical &= digests[r] == want;
        printf("results %s one local thread's in every round\n", identical ? "identical to" : "DIFFER from");
    }
    double step_max = 0;
    for (size_t i = 0; i < (size_t)steps * (size_t)rounds; i++) step_max = CORE_MAX(step_max, step_s[i]);
    double step_med = bench_quantile(step_s, (size_t)steps * (size_t)rounds, 0.5);
    double sec_med = bench_quantile(secs, (size_t)rounds, 0.5);
    double lat_med = bench_quantile(lat, lat_count, 0.5), lat_p90 = bench_quantile(lat, lat_count, 0.9);
    uint64_t local = (after.local_tiles - before.local_tiles) / (uint64_t)rounds, remote = 0;
    for (uint32_t i = 0; i < after.workers; i++) remote += (after.w[i].tiles - before.w[i].tiles) / (uint64_t)rounds;
    printf("%s, %u steps, %ux%u, %llu requests, %llu rays a round; %u local thread%s%s, %u of %u workers ready: "
           "%.3f s (median of %d), %.2f Mrays/s, request median %.1f ms p90 %.1f ms, assembly %.0f ms a round, "
           "tiles %llu local %llu remote\n",
           path_arg, steps, width, height, (unsigned long long)info.requests, (unsigned long long)rays, sd.threads,
           sd.threads == 1 ? "" : "s", threads == 0 ? " (while no worker is connected)" : "", ready, after.workers,
           sec_med, rounds, (double)rays / (sec_med > 0 ? sec_med : 1) * 1e-6, lat_med, lat_p90,
           assemble_ms / rounds, (unsigned long long)local, (unsigned long long)remote);
    cJSON_AddStringToObject(doc, "path", path_arg);
    cJSON_AddStringToObject(doc, "scheduler", net_scheduler_name(scheduler));
    core_json_count(doc, "steps", steps);
    core_json_count(doc, "width", width);
    core_json_count(doc, "height", height);
    cJSON_AddStringToObject(doc, "shading", lit ? "lit" : "unlit");
    core_json_count(doc, "rounds", (uint64_t)rounds);
    core_json_count(doc, "requests", info.requests);
    core_json_count(doc, "rays", rays);
    core_json_real(doc, "seconds", sec_med, 4);
    cJSON *all = cJSON_AddArrayToObject(doc, "seconds_all");
    for (int r = 0; r < rounds; r++) cJSON_AddItemToArray(all, cJSON_CreateNumber(secs[r]));
    core_json_real(doc, "latency_ms_median", lat_med, 3);
    core_json_real(doc, "latency_ms_p90", lat_p90, 3);
    core_json_real(doc, "assemble_ms", assemble_ms / rounds, 3);
    core_json_real(doc, "step_median_s", step_med, 4);
    core_json_real(doc, "step_max_s", step_max, 4);
    if (dist.pid) {
        cJSON_AddStringToObject(doc, "disturb", dist.sig == SIGKILL ? "kill" : "slow");
        core_json_real(doc, "disturb_at_s", disturb_at_s, 4);
    }
    if (identical >= 0) cJSON_AddBoolToObject(doc, "identical", identical);
    cJSON *lo = cJSON_AddObjectToObject(doc, "local");
    core_json_count(lo, "threads", threads);
    core_json_real(lo, "pace", pace, 1);
    core_json_count(lo, "tiles", local);
    cJSON *ws = cJSON_AddArrayToObject(doc, "workers");
    for (uint32_t i = 0; i < after.workers; i++) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "address", after.w[i].address);
        cJSON_AddStringToObject(o, "state", after.w[i].state);
        core_json_count(o, "tiles", (after.w[i].tiles - before.w[i].tiles) / (uint64_t)rounds);
        core_json_count(o, "rays", (after.w[i].rays - before.w[i].rays) / (uint64_t)rounds);
        core_json_count(o, "reissued", after.w[i].reissued - before.w[i].reissued);
        core_json_count(o, "bytes_in", (after.w[i].bytes_in - before.w[i].bytes_in) / (uint64_t)rounds);
        core_json_count(o, "bytes_out", (after.w[i].bytes_out - before.w[i].bytes_out) / (uint64_t)rounds);
        core_json_real(o, "rtt_ms", after.w[i].rtt_ms, 3);
        core_json_count(o, "hedged", after.w[i].hedged - before.w[i].hedged);
        core_json_real(o, "busy_rate", after.w[i].busy_rate, 1);
        core_json_real(o, "t_per_ray_us", after.w[i].t_per_ray_us, 3);
        cJSON_AddItemToArray(ws, o);
    }
    rc = (json && core_json_write(json, doc) != CORE_OK) || identical == 0 ? 1 : 0;
done:
    net_client_stop(client);
    vob_system_destroy(sys);
    cJSON_Delete(doc);
    core_free(lat);
    core_free(secs);
    core_free(step_s);
    core_free(digests);
    core_free(path);
    bench_level_free(&L);
    return rc;
}
