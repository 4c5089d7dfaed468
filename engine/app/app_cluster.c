/* app_cluster: --workers and --key-file on mirage render and walk. */
#include <stdio.h>
#include <string.h>

#include "app.h"
#include "core.h"
#include "core_json.h"
#include "net.h"

static const char **option_field(app_cluster_opts *o, const char *a)
{
    return !strcmp(a, "--workers") ? &o->workers : !strcmp(a, "--key-file") ? &o->key_file
           : !strcmp(a, "--scheduler") ? &o->scheduler : NULL;
}

bool app_cluster_is_option(const char *a) { return option_field(&(app_cluster_opts){ 0 }, a) != NULL; }

void app_cluster_set(app_cluster_opts *o, const char *a, const char *v)
{
    const char **to = option_field(o, a);
    if (to) *to = v;
}

bool app_cluster_check(const app_cluster_opts *o, bool threads_zero)
{
    if (o->workers && !o->key_file) {
        fprintf(stderr, "mirage --workers: --key-file FILE is required (the workers' pre-shared key)\n");
        return false;
    }
    if (o->key_file && !o->workers) {
        fprintf(stderr, "mirage --key-file: only with --workers\n");
        return false;
    }
    if (o->scheduler && !o->workers) {
        fprintf(stderr, "mirage --scheduler: only with --workers\n");
        return false;
    }
    net_scheduler sch;
    if (o->scheduler && !net_scheduler_parse(o->scheduler, &sch)) {
        fprintf(stderr, "mirage --scheduler: \"%s\" is neither mirage nor paper\n", o->scheduler);
        return false;
    }
    if (threads_zero && !o->workers) {
        fprintf(stderr, "mirage --threads: 0 only with --workers (local threads while no worker is connected)\n");
        return false;
    }
    return true;
}

int app_cluster_start(vob_system *v, const scn_scene *s, const app_cluster_opts *o, net_client **out)
{
    *out = NULL;
    if (!o->workers) return APP_EXIT_OK;
    net_client_desc d = { .workers = o->workers, .key_file = o->key_file, .scene = s, .system = v };
    if (o->scheduler) net_scheduler_parse(o->scheduler, &d.scheduler); // checked by app_cluster_check
    char err[512];
    int rc = net_client_start(&d, out, err, sizeof err);
    if (rc) {
        fprintf(stderr, rc == CORE_EUSAGE ? "mirage %s\n" : "%s\n", err);
        return rc == CORE_EUSAGE ? APP_EXIT_USAGE : APP_EXIT_FAIL;
    }
    return APP_EXIT_OK;
}

void app_cluster_json(cJSON *j, net_client *c, vob_system *v)
{
    if (!v) return;
    vob_system_counts counts = vob_system_get_counts(v);
    core_json_count(j, "local_tiles", counts.local_tiles);
    if (!c) return;
    core_json_count(j, "spot_checks", counts.spot_checks);
    core_json_count(j, "spot_check_failures", counts.spot_check_failures);
    net_worker_stats st[64];
    uint32_t n = CORE_MIN(net_client_stats(c, st, 64), 64u);
    cJSON *arr = cJSON_AddArrayToObject(j, "workers");
    for (uint32_t i = 0; i < n; i++) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "address", st[i].address);
        cJSON_AddStringToObject(o, "state", st[i].state);
        core_json_count(o, "tiles", st[i].tiles);
        core_json_count(o, "rays", st[i].rays);
        core_json_count(o, "bytes_in", st[i].bytes_in);
        core_json_count(o, "bytes_out", st[i].bytes_out);
        core_json_count(o, "reissued", st[i].reissued);
        core_json_real(o, "perf_index", st[i].perf_index, 1);
        core_json_real(o, "handshake_ms", st[i].handshake_ms, 3);
        core_json_real(o, "level_ms", st[i].level_ms, 3);
        core_json_count(o, "level_bytes", st[i].level_bytes);
        core_json_count(o, "setup_bytes", st[i].setup_bytes);
        core_json_count(o, "bad_results", st[i].bad_results);
        core_json_count(o, "in_flight", st[i].in_flight);
        core_json_count(o, "queued", st[i].queued);
        core_json_real(o, "rtt_ms", st[i].rtt_ms, 3);
        cJSON_AddItemToArray(arr, o);
    }
}
