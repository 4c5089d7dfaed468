/* lvl: a level file -> a finalised scene; LEVEL arguments -> paths.
 *
 * lvl_load reads the JSON (lvl_json.c), loads the mesh it names (lvl_obj.c,
 * which pre-scans OBJ/MTL for file:line errors and hands the text to
 * tinyobjloader through obj_shim), checks what needs both (movers name
 * objects of the mesh), then finalises. Every failure frees everything and
 * leaves one line in err. Any thread; no global state.
 */
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <locale.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <threads.h>
#include <unistd.h>

#include "lvl.h"
#include "lvl_local.h"

#ifndef MIRAGE_SOURCE_DIR
#define MIRAGE_SOURCE_DIR ""
#endif

/* ---- shared helpers ------------------------------------------------------------ */
int lvl__fail(char *err, size_t err_size, int code, const char *fmt, ...)
{
    if (err && err_size) {
        va_list ap;
        va_start(ap, fmt);
        vsnprintf(err, err_size, fmt, ap);
        va_end(ap);
    }
    return code;
}

void lvl__printable(char *s)
{
    for (; *s; s++)
        if ((unsigned char)*s < 32 || *s == 127) *s = '?';
}

void lvl__strerror(int errnum, char *out, size_t size)
{
    // XSI strerror_r (we build with _POSIX_C_SOURCE=200809L): thread-safe.
    if (strerror_r(errnum, out, size) != 0) snprintf(out, size, "error %d", errnum);
}

int lvl__line_at(const char *text, size_t off)
{
    int line = 1;
    for (size_t i = 0; i < off && text[i]; i++)
        if (text[i] == '\n') line++;
    return line;
}

/* The load this thread runs (lvl_load: one at a time per thread): the scene
 * whose files it notes, and the real path of the level's folder, inside
 * which every file the level names must lie. */
typedef struct load_state {
    scn_scene *scene;
    char root[PATH_MAX];
    size_t root_len;
    core_strmap noted;       /* paths in scene->files */
} load_state;
static _Thread_local load_state *current;

static int note_file(const char *path, char *reason, size_t reason_size)
{
    load_state *ls = current;
    size_t n = strlen(path);
    if (core_strmap_get(&ls->noted, path, n) != CORE_STRMAP_NONE) return CORE_OK;
    scn_scene *s = ls->scene;
    if (s->file_count >= LVL_MAX_FILES) {
        snprintf(reason, reason_size, "the level reads more than %u files", LVL_MAX_FILES);
        return CORE_ERANGE;
    }
    core_strmap_put(&ls->noted, path, n, s->file_count);
    size_t cap = s->file_count; // doubled whenever full (a power of two): linear in the files read
    if ((cap & (cap - 1)) == 0) s->files = core_realloc(s->files, (cap ? cap * 2 : 1) * sizeof *s->files);
    s->files[s->file_count++] = core_strdup(path);
    return CORE_OK;
}

static int read_file(const char *path, char **text, size_t *len, char *reason, size_t reason_size);

int lvl__read_file(const char *path, char **text, size_t *len, char *reason, size_t reason_size)
{
    int rc = read_file(path, text, len, reason, reason_size);
    if (rc == CORE_OK && current && (rc = note_file(path, reason, reason_size))) {
        core_free(*text);
        *text = NULL;
        *len = 0;
    }
    return rc;
}

static int errno_code(int e) { return e == ENOENT || e == ENOTDIR ? CORE_ENOENT : CORE_EIO; }

/* Regular files only: a FIFO, a device or /dev/stdin would block a loading
 * thread for good (O_NONBLOCK keeps even the open from waiting on a FIFO). */
static int read_file(const char *path, char **text, size_t *len, char *reason, size_t reason_size)
{
    *text = NULL;
    *len = 0;
    int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd < 0) {
        int e = errno;
        lvl__strerror(e, reason, reason_size);
        return errno_code(e);
    }
    struct stat st;
    int rc = CORE_OK;
    char *buf = NULL;
    if (fstat(fd, &st) != 0) {
        lvl__strerror(errno, reason, reason_size);
        rc = CORE_EIO;
    } else if (!S_ISREG(st.st_mode)) {
        snprintf(reason, reason_size, "not a regular file");
        rc = CORE_EIO;
    } else if ((uint64_t)st.st_size > LVL_MAX_FILE_BYTES) {
        snprintf(reason, reason_size, "file too large (%llu bytes, the limit is %u MiB)",
                 (unsigned long long)st.st_size, LVL_MAX_FILE_BYTES >> 20);
        rc = CORE_ERANGE;
    } else if (!(buf = core_try_alloc((size_t)st.st_size + 1, 1))) {
        snprintf(reason, reason_size, "out of memory reading %llu bytes", (unsigned long long)st.st_size);
        rc = CORE_ENOMEM;
    }
    // Read what fstat saw; a file that grows meanwhile is cut there.
    size_t n = 0, want = rc ? 0 : (size_t)st.st_size;
    while (!rc && n < want) {
        ssize_t got = read(fd, buf + n, want - n);
        if (got < 0 && errno == EINTR) continue;
        if (got < 0) {
            lvl__strerror(errno, reason, reason_size);
            rc = CORE_EIO;
        }
        if (got <= 0) break;
        n += (size_t)got;
    }
    close(fd);
    if (rc) {
        core_free(buf);
        return rc;
    }
    buf[n] = '\0';
    *text = buf;
    *len = n;
    return CORE_OK;
}

static bool inside_root(const load_state *ls, const char *real)
{
    if (ls->root_len == 1) return real[0] == '/'; // the level lies in "/"
    return strncmp(real, ls->root, ls->root_len) == 0 && real[ls->root_len] == '/';
}

int lvl__resolve(const char *dir, const char *rel, char *shown, size_t shown_size, char *real,
                 size_t real_size, char *reason, size_t reason_size)
{
    const load_state *ls = current;
    CORE_ASSERT(ls);
    shown[0] = real[0] = '\0';
    if (!rel[0]) {
        snprintf(reason, reason_size, "an empty file name");
        return CORE_EINVAL;
    }
    if (strlen(dir) + 1 + strlen(rel) >= shown_size) {
        snprintf(reason, reason_size, "path longer than %zu bytes", shown_size - 1);
        return CORE_ERANGE;
    }
    core_path_join(dir, rel, shown, shown_size);
    if (rel[0] == '/') {
        snprintf(reason, reason_size,
                 "an absolute path (a level names only files inside its own folder, %s)", ls->root);
        return CORE_EINVAL;
    }
    char *r = realpath(shown, NULL);
    if (!r) {
        int e = errno;
        lvl__strerror(e, reason, reason_size);
        return errno_code(e);
    }
    int rc = CORE_OK;
    if (!inside_root(ls, r)) {
        snprintf(reason, reason_size, "outside the level's folder %s (it resolves to %s)", ls->root, r);
        rc = CORE_EINVAL;
    } else if (strlen(r) >= real_size) {
        snprintf(reason, reason_size, "real path longer than %zu bytes", real_size - 1);
        rc = CORE_ERANGE;
    } else {
        snprintf(real, real_size, "%s", r);
    }
    free(r);
    return rc;
}

/* ---- lvl_load ---------------------------------------------------------------------- */
/* The file's base name without ".json": the level's name when it gives none. */
static void base_name(const char *path, char *out, size_t size)
{
    const char *b = strrchr(path, '/');
    b = b ? b + 1 : path;
    size_t n = strlen(b);
    if (n > 5 && strcmp(b + n - 5, ".json") == 0) n -= 5;
    if (n >= size) n = size - 1;
    memcpy(out, b, n);
    out[n] = '\0';
}

static int check_movers(const scn_scene *s, const char *path, const lvl__json_info *info,
                        char *err, size_t err_size)
{
    for (uint32_t m = 0; m < s->mover_count; m++) {
        const char *name = s->movers[m].object;
        bool found = false;
        for (uint32_t o = 0; o < s->object_count && !found; o++)
            found = strcmp(s->objects[o].name, name) == 0;
        if (!found)
            return lvl__fail(err, err_size, CORE_EINVAL,
                             "%s:%d: mover object \"%s\" is not an object (o) or group (g) "
                             "with faces in %s",
                             path, info->mover_lines[m], name, info->mesh);
        for (uint32_t k = 0; k < m; k++)
            if (strcmp(s->movers[k].object, name) == 0)
                return lvl__fail(err, err_size, CORE_EINVAL,
                                 "%s:%d: object \"%s\" already has a mover (line %d)", path,
                                 info->mover_lines[m], name, info->mover_lines[k]);
    }
    return CORE_OK;
}

static int load(const char *path, scn_scene **out, char *err, size_t err_size);

// Numbers in level files are C-locale ("0.5"): strtod and printf here must not
// follow a setlocale() of the application, so loading runs under a C
// LC_NUMERIC for this thread only.
static locale_t g_c_numeric;
static once_flag g_c_numeric_once = ONCE_FLAG_INIT;
static void c_numeric_init(void) { g_c_numeric = newlocale(LC_NUMERIC_MASK, "C", (locale_t)0); }

int lvl_load(const char *path, scn_scene **out, char *err, size_t err_size)
{
    call_once(&g_c_numeric_once, c_numeric_init);
    locale_t old = g_c_numeric ? uselocale(g_c_numeric) : (locale_t)0;
    int rc = load(path, out, err, err_size);
    if (g_c_numeric) uselocale(old);
    if (err && err_size) lvl__printable(err);
    return rc;
}

static int load(const char *path, scn_scene **out, char *err, size_t err_size)
{
    char local_err[8];
    if (!err || !err_size) {
        err = local_err;
        err_size = sizeof local_err;
    }
    err[0] = '\0';
    *out = NULL;
    if (!path || !path[0]) return lvl__fail(err, err_size, CORE_EINVAL, "no level path given");
    if (strlen(path) >= SCN_PATH_MAX)
        return lvl__fail(err, err_size, CORE_ERANGE, "%.*s...: level path longer than %d bytes",
                         60, path, SCN_PATH_MAX - 1);

    char reason[256];
    char *text = NULL;
    size_t len = 0;
    int rc = read_file(path, &text, &len, reason, sizeof reason);
    if (rc) return lvl__fail(err, err_size, rc, "%s: cannot open level: %s", path, reason);

    scn_scene *s = scn_create();
    load_state ls = { .scene = s };
    current = &ls;
    lvl__json_info info = { .mesh_line = 0 };
    char dir[SCN_PATH_MAX], mesh[SCN_PATH_MAX], real[PATH_MAX], ref[SCN_PATH_MAX + 16];
    core_path_dir(path, dir, sizeof dir);
    // The level's folder, real: every file it names must lie inside it.
    char *root = realpath(dir, NULL);
    if (!root || strlen(root) >= sizeof ls.root) {
        rc = lvl__fail(err, err_size, CORE_EIO, "%s: cannot resolve the level's folder: %s", path,
                       root ? "path too long" : strerror(errno));
        free(root);
        core_free(text);
        goto fail;
    }
    snprintf(ls.root, sizeof ls.root, "%s", root);
    ls.root_len = strlen(root);
    free(root);
    note_file(path, reason, sizeof reason);
    snprintf(s->path, sizeof s->path, "%s", path);
    rc = lvl__json_load(path, text, len, s, &info, err, err_size);
    core_free(text);
    if (rc) goto fail;
    if (!s->name[0]) base_name(path, s->name, sizeof s->name);

    snprintf(ref, sizeof ref, "%s:%d", path, info.mesh_line);
    rc = lvl__resolve(dir, info.mesh, mesh, sizeof mesh, real, sizeof real, reason, sizeof reason);
    if (rc) {
        lvl__fail(err, err_size, rc, "%s: cannot open mesh \"%s\": %s", ref, mesh[0] ? mesh : info.mesh,
                  reason);
        goto fail;
    }
    rc = lvl__obj_load(s, mesh, real, ref, err, err_size);
    if (rc) goto fail;
    rc = check_movers(s, path, &info, err, err_size);
    if (rc) goto fail;
    rc = scn_finalize(s, err, err_size);
    if (rc) goto fail;
    lvl__json_info_free(&info);
    core_strmap_free(&ls.noted);
    current = NULL;
    *out = s;
    return CORE_OK;

fail:
    core_strmap_free(&ls.noted);
    current = NULL;
    if (!err[0]) lvl__fail(err, err_size, rc, "%s: %s", path, core_strerror(rc));
    lvl__json_info_free(&info);
    scn_destroy(s);
    return rc < 0 ? rc : CORE_EINVAL;
}

/* ---- lvl_resolve ------------------------------------------------------------------- */
static bool is_file(const char *path)
{
    struct stat st;
    return stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

static bool is_bare_name(const char *arg)
{
    size_t n = strlen(arg);
    return !strchr(arg, '/') && !(n >= 5 && strcmp(arg + n - 5, ".json") == 0);
}

static int resolve_name(const char *name, const char *from, char *out, size_t out_size, char *err,
                        size_t err_size)
{
    if (strcmp(name, ".") == 0 || strcmp(name, "..") == 0)
        return lvl__fail(err, err_size, CORE_EINVAL, "%s: not a level name", name);
    char rel[SCN_PATH_MAX];
    if ((size_t)snprintf(rel, sizeof rel, "levels/%s/%s.json", name, name) >= sizeof rel)
        return lvl__fail(err, err_size, CORE_ERANGE, "%.40s...: level name too long", name);
    char src[SCN_PATH_MAX] = "";
    if (MIRAGE_SOURCE_DIR[0])
        if ((size_t)snprintf(src, sizeof src, "%s/%s", MIRAGE_SOURCE_DIR, rel) >= sizeof src)
            src[0] = '\0';
    const char *found = is_file(rel) ? rel : (src[0] && is_file(src)) ? src : NULL;
    if (!found) {
        if (src[0])
            return lvl__fail(err, err_size, CORE_ENOENT,
                             "%s%s: no such level (looked for %s here and in %s)", from, name, rel,
                             MIRAGE_SOURCE_DIR);
        return lvl__fail(err, err_size, CORE_ENOENT, "%s%s: no such level (looked for %s)", from,
                         name, rel);
    }
    if ((size_t)snprintf(out, out_size, "%s", found) >= out_size)
        return lvl__fail(err, err_size, CORE_ERANGE, "%s: path too long", found);
    return CORE_OK;
}

/* The NAME in levels/default: here, else in the source tree. */
static int read_default(char *name, size_t size, char *from, size_t from_size, char *err,
                        size_t err_size)
{
    const char *rel = "levels/default";
    char src[SCN_PATH_MAX] = "";
    if (MIRAGE_SOURCE_DIR[0]) snprintf(src, sizeof src, "%s/%s", MIRAGE_SOURCE_DIR, rel);
    const char *path = is_file(rel) ? rel : (src[0] && is_file(src)) ? src : NULL;
    if (!path)
        return lvl__fail(err, err_size, CORE_ENOENT,
                         "%s: no level given and no default level (looked here%s%s)", rel,
                         src[0] ? " and in " : "", src[0] ? MIRAGE_SOURCE_DIR : "");
    char *text = NULL, reason[256];
    size_t len = 0;
    int rc = lvl__read_file(path, &text, &len, reason, sizeof reason);
    if (rc) return lvl__fail(err, err_size, rc, "%s: cannot open: %s", path, reason);
    const char *b = text, *e = text + len;
    while (b < e && (*b == ' ' || *b == '\t' || *b == '\r' || *b == '\n')) b++;
    while (e > b && (e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\r' || e[-1] == '\n')) e--;
    size_t n = (size_t)(e - b);
    bool ok = n > 0 && n < size && !memchr(b, '\n', n) && !memchr(b, '\0', n);
    if (ok) {
        memcpy(name, b, n);
        name[n] = '\0';
        ok = is_bare_name(name) && !strpbrk(name, " \t\r");
    }
    core_free(text);
    if (!ok)
        return lvl__fail(err, err_size, CORE_EINVAL,
                         "%s:1: expected one level name (as in levels/NAME/NAME.json)", path);
    snprintf(from, from_size, "%s: ", path);
    return CORE_OK;
}

static int resolve(const char *arg, char *out, size_t out_size, char *err, size_t err_size);

int lvl_resolve(const char *arg, char *out, size_t out_size, char *err, size_t err_size)
{
    int rc = resolve(arg, out, out_size, err, err_size);
    if (err && err_size) lvl__printable(err);
    return rc;
}

static int resolve(const char *arg, char *out, size_t out_size, char *err, size_t err_size)
{
    char local_err[8];
    if (!err || !err_size) {
        err = local_err;
        err_size = sizeof local_err;
    }
    err[0] = '\0';
    if (out_size) out[0] = '\0';
    char name[SCN_NAME_MAX * 2], from[SCN_PATH_MAX + 8] = "";
    if (!arg || !arg[0]) {
        int rc = read_default(name, sizeof name, from, sizeof from, err, err_size);
        if (rc) return rc;
        arg = name;
    } else if (!is_bare_name(arg)) {
        if ((size_t)snprintf(out, out_size, "%s", arg) >= out_size)
            return lvl__fail(err, err_size, CORE_ERANGE, "%.60s...: path too long", arg);
        return CORE_OK;
    }
    return resolve_name(arg, from, out, out_size, err, err_size);
}
