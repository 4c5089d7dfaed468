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
bool app_write_png(const char *path, const uint8_t *rgba, uint32_t w, uint32_t h);
/* Three float channels (top row first) as a PFM file. */
bool app_write_pfm(const char *path, const float *rgb, uint32_t w, uint32_t h);
/* The same for one 8-bit channel. */
bool app_write_gray_png(const char *path, const uint8_t *gray, uint32_t w, uint32_t h);

/* Starts the local virtual-object workers for a world (threads 0: the
 * default) and connects them; sync makes every frame wait for current
 * objects (mirage render). Returns NULL with one line on stderr on failure. */
vob_system *app_vobj_start(rdr_world *w, const scn_scene *s, uint32_t threads, uint32_t spacing, bool sync);

/* Loads the level named on the command line (NULL = default) or prints its
 * one error line; returns NULL on failure. */
scn_scene *app_load_level(const char *arg);

#endif
