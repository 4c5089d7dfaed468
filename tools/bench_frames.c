/* mirage-bench-frames: what mirrors cost, measured side by side.
 *
 * For each named camera, renders the level headless (no read-back: the
 * frame a window would present) with --method flat and with mirrors at
 * several depths, interleaving the configurations round by round so that
 * machine noise hits all of them alike, and prints the median frame time of
 * each as a ratio to flat, with fps and triangles drawn; --json writes the
 * same numbers. It never fails on time.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "core_json.h"
#include "lvl.h"
#include "rdr.h"

#define MAX_CAMS 8
#define MAX_CFG 8

typedef struct cfg {
    const char *name;
    rdr_settings set;
} cfg;

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

static const char k_help[] =
    "usage: mirage-bench-frames [LEVEL] [--cameras a,b,c] [--size WxH] [--rounds N]\n"
    "                           [--shading lit|unlit] [--anisotropy N] [--json FILE]\n"
    "Median frame time (submit to fence, no read-back) of flat vs mirrors at depth 0, 1, 3.\n"
    "Defaults: gallery, cameras corridor,hall,grazing, 1280x720, 15 rounds, lit, the device's\n"
    "anisotropy (as mirage walk).\n";

int main(int argc, char **argv)
{
    const char *level = "gallery", *cams_arg = "corridor,hall,grazing", *json = NULL;
    uint32_t width = 1280, height = 720;
    int rounds = 15, anisotropy = 0;
    rdr_shading shading = RDR_SHADING_LIT;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "-h") || !strcmp(argv[i], "--help")) {
            fputs(k_help, stdout);
            return 0;
        } else if (!strcmp(argv[i], "--cameras") && i + 1 < argc) {
            cams_arg = argv[++i];
        } else if (!strcmp(argv[i], "--size") && i + 1 < argc) {
            if (sscanf(argv[++i], "%ux%u", &width, &height) != 2 || !width || !height) {
                fprintf(stderr, "mirage-bench-frames --size: \"%s\" is not WIDTHxHEIGHT\n", argv[i]);
                return 2;
            }
        } else if (!strcmp(argv[i], "--rounds") && i + 1 < argc) {
            rounds = atoi(argv[++i]);
            if (rounds < 1 || rounds > 10000) {
                fprintf(stderr, "mirage-bench-frames --rounds: 1..10000\n");
                return 2;
            }
        } else if (!strcmp(argv[i], "--shading") && i + 1 < argc) {
            i++;
            shading = !strcmp(argv[i], "unlit") ? RDR_SHADING_UNLIT : RDR_SHADING_LIT;
        } else if (!strcmp(argv[i], "--anisotropy") && i + 1 < argc) {
            anisotropy = atoi(argv[++i]);
            if (anisotropy < 1 || anisotropy > 16) {
                fprintf(stderr, "mirage-bench-frames --anisotropy: 1..16\n");
                return 2;
            }
        } else if (!strcmp(argv[i], "--json") && i + 1 < argc) {
            json = argv[++i];
        } else if (argv[i][0] == '-') {
            fprintf(stderr, "mirage-bench-frames: unknown option %s\n", argv[i]);
            return 2;
        } else {
            level = argv[i];
        }
    }
    char path[SCN_PATH_MAX], err[1024];
    scn_scene *s = NULL;
    if (lvl_resolve(level, path, sizeof path, err, sizeof err) || lvl_load(path, &s, err, sizeof err)) {
        fprintf(stderr, "%s\n", err);
        return 1;
    }
    const scn_camera *cams[MAX_CAMS];
    int ncam = 0;
    char buf[256];
    snprintf(buf, sizeof buf, "%s", cams_arg);
    for (char *save = NULL, *tok = strtok_r(buf, ",", &save); tok && ncam < MAX_CAMS;
         tok = strtok_r(NULL, ",", &save)) {
        cams[ncam] = scn_find_camera(s, tok);
        if (!cams[ncam]) {
            fprintf(stderr, "mirage-bench-frames: %s has no camera \"%s\"\n", s->path, tok);
            scn_destroy(s);
            return 2;
        }
        ncam++;
    }
    cfg cfgs[] = {
        { "flat", { .method = RDR_METHOD_FLAT, .shading = shading, .depth = 0 } },
        { "depth0", { .method = RDR_METHOD_VOBJ, .shading = shading, .depth = 0 } },
        { "depth1", { .method = RDR_METHOD_VOBJ, .shading = shading, .depth = 1 } },
        { "depth3", { .method = RDR_METHOD_VOBJ, .shading = shading, .depth = 3 } },
    };
    const int ncfg = (int)CORE_COUNTOF(cfgs);
    rdr_system *sys = NULL;
    rdr_world *w = NULL;
    rdr_offscreen *off = NULL;
    if (rdr_system_create(&(rdr_init){ .anisotropy = (uint32_t)anisotropy }, &sys) || rdr_world_create(sys, s, &w) ||
        rdr_offscreen_create(sys, width, height, 1, &off)) {
        rdr_offscreen_destroy(off);
        rdr_world_destroy(w);
        rdr_system_destroy(sys);
        scn_destroy(s);
        return 1;
    }
    scn_pose pose;
    scn_pose_init(&pose, s);
    double *ms = core_calloc((size_t)ncam * ncfg * rounds, sizeof(double));
    uint64_t tris[MAX_CAMS][MAX_CFG] = { { 0 } };
    uint32_t nodes[MAX_CAMS][MAX_CFG] = { { 0 } };
    const int warmup = 3;
    core_progress prog;
    core_progress_begin(&prog, "bench", (uint64_t)(rounds + warmup));
    for (int r = -warmup; r < rounds; r++) {
        for (int c = 0; c < ncam; c++) {
            scn_view view;
            scn_camera_view(cams[c], 0, &view);
            for (int k = 0; k < ncfg; k++) {
                rdr_stats st;
                uint64_t t0 = core_time_ns();
                rdr_offscreen_render(off, w, &view, &pose, &cfgs[k].set, NULL, &st);
                double dt = (double)(core_time_ns() - t0) * 1e-6;
                if (r >= 0) ms[((size_t)c * ncfg + k) * rounds + r] = dt;
                tris[c][k] = st.triangles_drawn;
                nodes[c][k] = st.portal_nodes;
            }
        }
        core_progress_step(&prog, (uint64_t)(r + warmup + 1));
    }
    core_progress_end(&prog);

    printf("Mirage frame benchmark: %s, %ux%u, %s, %d rounds (median of each), textures x%.0f anisotropic, "
           "device %s\n",
           s->name, width, height, shading == RDR_SHADING_LIT ? "lit" : "unlit", rounds,
           (double)rdr_system_anisotropy(sys), rdr_system_device_name(sys));
    printf("%-10s %-7s %10s %8s %9s %11s %6s\n", "camera", "config", "median_ms", "fps", "vs_flat",
           "triangles", "views");
    cJSON *doc = cJSON_CreateObject();
    cJSON_AddStringToObject(doc, "level", s->name);
    core_json_count(doc, "width", width);
    core_json_count(doc, "height", height);
    cJSON_AddStringToObject(doc, "shading", shading == RDR_SHADING_LIT ? "lit" : "unlit");
    core_json_count(doc, "rounds", (uint64_t)rounds);
    cJSON_AddStringToObject(doc, "device", rdr_system_device_name(sys));
    core_json_real(doc, "anisotropy", rdr_system_anisotropy(sys), 0);
    cJSON *results = cJSON_AddArrayToObject(doc, "results");
    for (int c = 0; c < ncam; c++) {
        double med[MAX_CFG];
        for (int k = 0; k < ncfg; k++) {
            double *v = &ms[((size_t)c * ncfg + k) * rounds];
            qsort(v, (size_t)rounds, sizeof *v, cmp_double);
            med[k] = v[rounds / 2];
        }
        for (int k = 0; k < ncfg; k++) {
            double *v = &ms[((size_t)c * ncfg + k) * rounds];
            printf("%-10s %-7s %10.2f %8.1f %8.2fx %11llu %6u\n", cams[c]->name, cfgs[k].name, med[k],
                   1000.0 / med[k], med[k] / med[0], (unsigned long long)tris[c][k], nodes[c][k]);
            cJSON *j = cJSON_CreateObject();
            cJSON_AddStringToObject(j, "camera", cams[c]->name);
            cJSON_AddStringToObject(j, "config", cfgs[k].name);
            core_json_real(j, "median_ms", med[k], 3);
            core_json_real(j, "min_ms", v[0], 3);
            core_json_real(j, "max_ms", v[rounds - 1], 3);
            core_json_real(j, "fps", 1000.0 / med[k], 2);
            core_json_real(j, "ratio_to_flat", med[k] / med[0], 4);
            core_json_count(j, "triangles", tris[c][k]);
            core_json_count(j, "views", nodes[c][k]);
            cJSON_AddItemToArray(results, j);
        }
    }
    int rc = json && core_json_write(json, doc) != CORE_OK ? 1 : 0;
    cJSON_Delete(doc);
    core_free(ms);
    scn_pose_deinit(&pose);
    rdr_offscreen_destroy(off);
    rdr_world_destroy(w);
    rdr_system_destroy(sys);
    scn_destroy(s);
    return rc;
}
