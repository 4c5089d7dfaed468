/* libFuzzer target: the level loader (engine/level: lvl_load, the JSON, the
 * OBJ/MTL pre-scan and tinyobjloader behind obj_shim, the texture; then
 * engine/scene's scn_finalize).
 *
 * Input: a whole level in the part format of fuzz_parts.h, its parts split
 * by the line "--mirage-part--" (FUZZ_PART_SEP, newlines around it): the
 * level JSON, the OBJ, the MTL, then the texture's bytes (a PNG; it takes
 * the rest of the input). A part the input does not reach is written as an
 * empty file. Inputs over 64 KiB (FUZZ_PART_MAX_INPUT) are skipped: a level
 * may ask for 8 Mi triangles (LVL_MAX_TRIANGLES), and small inputs keep each
 * iteration fast and far within libFuzzer's 2 GB rss limit (libFuzzer's own
 * default -max_len, 4096 bytes with these seeds, keeps what it makes smaller
 * still; the cap holds for inputs given to it, and for any -max_len).
 *
 * Each iteration writes the parts under fixed names (level.json, level.obj,
 * level.mtl, t.png) into one private folder made once per process (mkdtemp
 * under /dev/shm when it exists, else $TMPDIR or /tmp; removed at exit, left
 * behind only by a crash) and loads FOLDER/level.json. The loader must never
 * crash, leak or read out of bounds. A level it accepts must hold: every
 * index (loaded and regrouped) below vertex_count, every triangle's
 * material below material_count and object below object_count, every
 * material's texture -1 or below texture_count, every vertex finite, and
 * `files` naming FOLDER/level.json first and nothing outside the folder;
 * abort() when not. Then scn_destroy.
 *
 * The loader's messages (core_log) go to a sink that drops them, after
 * being formatted (DEBUG too), so that formatting them is fuzzed as well. */
#include <limits.h>
#include <math.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "fuzz_parts.h"
#include "lvl.h"

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static char g_dir[256];                  /* the private folder */
static char g_real[PATH_MAX];            /* its real path: what the loader lists the files it names by */
static char g_json[sizeof g_dir + 16];   /* g_dir/level.json */

static void remove_dir(void) { fuzz_parts_dir_remove(g_dir); }

static void drop_line(core_log_level level, const char *module, const char *message, void *user)
{
    (void)level, (void)module, (void)message, (void)user;
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc, (void)argv;
    char err[512];
    if (fuzz_parts_dir_create(g_dir, sizeof g_dir, err, sizeof err)) {
        fprintf(stderr, "fuzz_level: %s\n", err);
        exit(1);
    }
    atexit(remove_dir);
    if (!realpath(g_dir, g_real)) {
        fprintf(stderr, "fuzz_level: %s: cannot resolve\n", g_dir);
        exit(1);
    }
    snprintf(g_json, sizeof g_json, "%s/%s", g_dir, fuzz_part_name[FUZZ_PART_JSON]);
    core_log_set_level(CORE_LOG_DEBUG);
    core_log_set_sink(drop_line, NULL);
    return 0;
}

static _Noreturn void broken(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static _Noreturn void broken(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("fuzz_level: a level loaded, but ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    abort();
}

static bool finite3(const float *v) { return isfinite(v[0]) && isfinite(v[1]) && isfinite(v[2]); }

static void check_scene(const scn_scene *s)
{
    if (!s->finalized) broken("is not finalised");
    uint32_t n = s->vertex_count;
    for (size_t i = 0; i < (size_t)s->tri_count * 3; i++) {
        if (s->indices[i] >= n) broken("index %zu is %u, of %u vertices", i, s->indices[i], n);
        if (s->draw_indices[i] >= n) broken("draw index %zu is %u, of %u vertices", i, s->draw_indices[i], n);
    }
    for (uint32_t t = 0; t < s->tri_count; t++) {
        if (s->tri_material[t] >= s->material_count)
            broken("triangle %u has material %u, of %u", t, s->tri_material[t], s->material_count);
        if (s->tri_object[t] >= s->object_count)
            broken("triangle %u has object %u, of %u", t, s->tri_object[t], s->object_count);
    }
    for (uint32_t m = 0; m < s->material_count; m++) {
        int32_t tex = s->materials[m].texture;
        if (tex < -1 || (tex >= 0 && (uint32_t)tex >= s->texture_count))
            broken("material %u has texture %d, of %u", m, tex, s->texture_count);
    }
    for (uint32_t v = 0; v < n; v++) {
        const scn_vertex *x = &s->vertices[v];
        if (!finite3(x->pos) || !finite3(x->normal) || !isfinite(x->uv[0]) || !isfinite(x->uv[1]))
            broken("vertex %u is not finite", v);
    }
    if (!s->file_count || strcmp(s->files[0], g_json) != 0)
        broken("its first file is %s, not %s", s->file_count ? s->files[0] : "(none)", g_json);
    // The JSON as named; every file the level names by its real path, in the folder.
    size_t dir_len = strlen(g_real);
    for (uint32_t f = 1; f < s->file_count; f++) {
        const char *p = s->files[f];
        if (strncmp(p, g_real, dir_len) != 0 || p[dir_len] != '/' || strchr(p + dir_len + 1, '/'))
            broken("it read %s, outside %s", p, g_real);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > FUZZ_PART_MAX_INPUT) return 0;
    fuzz_part parts[FUZZ_PART_COUNT];
    fuzz_parts_split(data, size, parts);
    char err[1024];
    if (fuzz_parts_write(g_dir, parts, err, sizeof err)) {
        fprintf(stderr, "fuzz_level: cannot write the level: %s\n", err);
        abort();
    }
    scn_scene *s = NULL;
    if (lvl_load(g_json, &s, err, sizeof err) == CORE_OK) {
        check_scene(s);
        scn_destroy(s);
    } else if (s) {
        fprintf(stderr, "fuzz_level: lvl_load failed (%s) but gave a scene\n", err);
        abort();
    }
    return 0;
}
