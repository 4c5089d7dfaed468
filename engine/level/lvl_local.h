/* lvl_local: what the level module's files share; not part of its contract. */
#ifndef MIRAGE_LVL_LOCAL_H
#define MIRAGE_LVL_LOCAL_H

#include <stddef.h>
#include <stdint.h>

#include "core.h"
#include "lvl.h"
#include "scn.h"

/* What the JSON says that lvl.c still needs after lvl__json_load: the mesh
 * and, for the messages of checks that need the OBJ, lines in the JSON. */
typedef struct lvl__json_info {
    char mesh[SCN_PATH_MAX]; /* as written, relative to the level file */
    int mesh_line;
    int *mover_lines;        /* line of each mover's "object" key (scene order) */
} lvl__json_info;

/* Formats one message into err (never NULL, never truncated mid-UTF-8 on
 * purpose: it is a plain snprintf) and returns `code`. */
int lvl__fail(char *err, size_t err_size, int code, const char *fmt, ...)
    __attribute__((format(printf, 4, 5)));

/* Reads a whole regular file of at most LVL_MAX_FILE_BYTES, NUL-terminated,
 * into *text (core_free), and notes it in the loading scene's files. On
 * failure returns CORE_ENOENT / CORE_EIO / CORE_ERANGE / CORE_ENOMEM and
 * writes the reason alone ("No such file or directory", "not a regular
 * file", "file too large ...") into reason, for the caller's own message. */
int lvl__read_file(const char *path, char **text, size_t *len, char *reason, size_t reason_size);

/* Resolves the file name `rel`, written in a level file whose folder is
 * `dir`, for the load this thread runs: *shown = dir/rel as written (for
 * messages), *real = its real path (symlinks followed), which must lie
 * inside the level's folder. On failure returns CORE_EINVAL (an absolute
 * path, one outside the folder, an empty name), CORE_ENOENT / CORE_EIO (it
 * cannot be resolved) or CORE_ERANGE (too long), and writes the reason alone
 * into reason. Only during lvl_load. */
int lvl__resolve(const char *dir, const char *rel, char *shown, size_t shown_size, char *real,
                 size_t real_size, char *reason, size_t reason_size);

/* Replaces control characters (quoted user text may hold any byte) with
 * '?', so that a message stays one line. */
void lvl__printable(char *s);

/* The reason text for an errno value (thread-safe strerror). */
void lvl__strerror(int errnum, char *out, size_t size);

/* Line number (1-based) of byte offset `off` in text. */
int lvl__line_at(const char *text, size_t off);

/* Validates the level JSON (path names it in messages) and fills the
 * scene's lights, cameras, movers, spawn, ambient, background, max_depth and
 * name (when given), and *info. On failure returns CORE_EPARSE (syntax,
 * types, unknown keys), CORE_ERANGE (values out of range, too many entries)
 * or CORE_EINVAL (missing or contradictory keys) with one message;
 * info->mover_lines may be allocated either way: lvl__json_info_free. */
int lvl__json_load(const char *path, const char *text, size_t len, scn_scene *s,
                   lvl__json_info *info, char *err, size_t err_size);
void lvl__json_info_free(lvl__json_info *info);

/* Loads the OBJ at obj_path (its real path obj_real, from lvl__resolve) and
 * its MTL files and textures into the scene: materials, textures, objects,
 * vertices, triangles. `ref` ("level.json:3") is where the mesh was named,
 * for the message when it cannot be opened. Warnings go to core_log.
 * Returns 0 or a negative CORE_E* with one message. */
int lvl__obj_load(scn_scene *s, const char *obj_path, const char *obj_real, const char *ref,
                  char *err, size_t err_size);

#endif
