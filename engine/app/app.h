/* app: the programs' front ends (mirage walk / render / check). Command
 * lines, PNG output, the walkthrough window and player movement. The app
 * reaches the GPU only through rdr.h and Embree only through ray.h.
 *
 * Exit status of every command: 0 success, 1 failure, 2 usage error
 * (APP_EXIT_*). Errors go to stderr, one line each, naming the option or file.
 */
#ifndef MIRAGE_APP_H
#define MIRAGE_APP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "rdr.h"
#include "scn.h"

enum { APP_EXIT_OK = 0, APP_EXIT_FAIL = 1, APP_EXIT_USAGE = 2 };

int app_render_main(int argc, char **argv);
int app_check_main(int argc, char **argv);
int app_walk_main(int argc, char **argv);

/* ---- command-line helpers (app_cli.c) -------------------------------------------
 * Each prints one line "mirage OPTION: problem" to stderr on failure and
 * returns false. */
bool app_parse_vec3(const char *opt, const char *s, float out[3]);
bool app_parse_int(const char *opt, const char *s, long lo, long hi, long *out);
bool app_parse_float(const char *opt, const char *s, double lo, double hi, double *out);
bool app_parse_size(const char *opt, const char *s, uint32_t *w, uint32_t *h);
/* The value after option argv[*i], advancing *i; NULL (with a message) if missing. */
const char *app_next_arg(int argc, char **argv, int *i);
/* --method vobj|flat, and raytrace where `raytrace` is given (set to
 * whether it was chosen); the other methods of DESIGN §1 are a usage error
 * saying they are not built yet. */
bool app_parse_method(const char *opt, const char *s, rdr_method *out, bool *raytrace);
/* --shading lit|unlit */
bool app_parse_shading(const char *opt, const char *s, rdr_shading *out);
/* on|off */
bool app_parse_on_off(const char *opt, const char *s, bool *out);
/* A printf pattern with exactly one integer conversion (%d, %04d, ...). */
bool app_check_frame_pattern(const char *opt, const char *pattern);

/* Validation from the environment: MIRAGE_VALIDATION=1 turns it on (tests),
 * and then the layer is required. */
bool app_validation_wanted(void);
/* At exit: when validation was on and reported anything, one error line and
 * false (the command must then exit 1). */
bool app_validation_clean(rdr_system *sys);

/* Writes an RGBA8 image (top row first) as PNG. Returns false with one
 * logged line on failure. */
/* Whether a file can be written at path (printf patterns allowed: only the
 * folder is looked at): its folder exists and takes files. When not, one
 * line "PATH: cannot write WHAT: reason" on stderr. Asked before the work,
 * so that a frame is not computed for nothing. */
bool app_output_writable(const char *path, const char *what);
bool app_write_png(const char *path, const uint8_t *rgba, uint32_t w, uint32_t h);
/* Three float channels (top row first) as a PFM file. */
bool app_write_pfm(const char *path, const float *rgb, uint32_t w, uint32_t h);
/* The same for one 8-bit channel. */
bool app_write_gray_png(const char *path, const uint8_t *gray, uint32_t w, uint32_t h);

/* How a world gets its virtual objects; zeros are the defaults. */
typedef struct app_vobj_desc {
    uint32_t threads;        /* local regeneration threads (0: all cores but one) */
    uint32_t spacing;        /* pixels between lattice rays, at least (0: 2) */
    float tolerance;         /* tau, pixels of screen error a cell may show (0: the fixed lattice) */
    bool sync;               /* every frame waits for current objects (mirage render) */
    bool frozen;             /* each window's object is made once and kept (benchmarks) */
    bool remote_only;        /* local threads trace nothing while a worker PC is connected (--threads 0) */
    double pace;             /* local threads' ray rate, in all (0: as fast as they can; benchmarks) */
} app_vobj_desc;
/* Starts the local virtual-object workers for a world and connects them.
 * Returns NULL with one line on stderr on failure. */
vob_system *app_vobj_start(rdr_world *w, const scn_scene *s, const app_vobj_desc *d);

/* ---- worker PCs (app_cluster.c) -------------------------------------------------
 * --workers HOST:PORT,..., --key-file FILE and --scheduler mirage|paper:
 * starts the cluster client
 * feeding v (*out stays NULL without --workers). Returns an APP_EXIT_*
 * status, with one line on stderr when it is not 0. Stop the client
 * (net_client_stop) before the system. */
typedef struct net_client net_client;
typedef struct cJSON cJSON;
typedef struct app_cluster_opts {
    const char *workers, *key_file, *scheduler; /* as given (NULL: not given) */
} app_cluster_opts;
/* Whether option `a` is --workers, --key-file or --scheduler; its value v into o. */
bool app_cluster_is_option(const char *a);
void app_cluster_set(app_cluster_opts *o, const char *a, const char *v);
/* The options' combinations (a usage error said in one line: false). */
bool app_cluster_check(const app_cluster_opts *o, bool threads_zero);
int app_cluster_start(vob_system *v, const scn_scene *s, const app_cluster_opts *o, net_client **out);
/* "local_tiles" and (with a client) "workers" into a --stats document. */
void app_cluster_json(cJSON *j, net_client *c, vob_system *v);

/* ---- shadows (app_shadow.c) ------------------------------------------------------
 * Keeps a world's lit and shadow polygons current as movers move. sync: each
 * app_shadows_update classifies at once when the pose changed; background:
 * on a thread of its own, the render thread never waiting (the world is drawn
 * unshadowed until the first classification lands; later updates run on one
 * thread at background priority). threads: for sync classification and the
 * first background one (0: one). Returns NULL with one line on stderr on
 * failure. */
typedef struct app_shadows app_shadows;
typedef struct app_shadow_stats {
    uint32_t classifications;  /* done so far */
    uint64_t pose_version;     /* of the geometry handed over last */
    uint32_t triangles;        /* piece triangles */
    uint32_t split;            /* receivers cut by a shadow edge (per light) */
    uint32_t capped;           /* receivers whose cutting hit the piece limit */
    uint32_t reclassified;     /* triangles classified again, last time */
    uint64_t rays;             /* rays asked, last classification */
    double classify_ms, total_ms; /* last classification; total includes the GPU vertex build */
} app_shadow_stats;
app_shadows *app_shadows_start(rdr_world *w, const scn_scene *s, uint32_t threads, bool background);
/* Render thread, every frame, with the frame's pose. */
void app_shadows_update(app_shadows *a, const scn_pose *pose);
/* The stats of the classification handed to the world last; false for NULL. */
bool app_shadows_stats(const app_shadows *a, app_shadow_stats *out);
void app_shadows_stop(app_shadows *a);

/* Loads the level named on the command line (NULL = default) or prints its
 * one error line; returns NULL on failure. */
scn_scene *app_load_level(const char *arg);

#endif
