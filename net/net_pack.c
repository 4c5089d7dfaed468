/* net_pack: levels as packs (see net_pack.h). */
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <sodium.h>

#include "core.h"
#include "net_pack.h"

#define PACK_MAGIC 0x314b504du /* "MPK1" */

void net_pack_hash(const uint8_t *bytes, size_t size, uint8_t out[NET_HASH_BYTES])
{
    crypto_hash_sha256(out, bytes, size);
}

void net_hash_short(const uint8_t hash[NET_HASH_BYTES], char out[13])
{
    sodium_bin2hex(out, 13, hash, 6);
}

/* The length of the folder part of a canonical path ("/a/b/c.obj" -> 4). */
static size_t dir_len(const char *p)
{
    const char *s = strrchr(p, '/');
    return s ? (size_t)(s - p) : 0;
}

/* Each of the scene's files by its real path, every one a regular file
 * inside the level JSON's folder (files[0]'s): a level names nothing else
 * (engine/level), and a pack never carries anything else to the workers. */
static int real_files(const scn_scene *s, char **real, size_t *root, char *err, size_t err_size)
{
    for (uint32_t i = 0; i < s->file_count; i++) {
        real[i] = realpath(s->files[i], NULL);
        struct stat st;
        if (!real[i] || stat(real[i], &st) != 0) {
            snprintf(err, err_size, "%s: %s", s->files[i], strerror(errno));
            return CORE_EIO;
        }
        if (!S_ISREG(st.st_mode)) {
            snprintf(err, err_size, "%s: not a regular file", s->files[i]);
            return CORE_EIO;
        }
        if (i == 0) *root = dir_len(real[0]);
        bool inside = *root == 0 || (strncmp(real[i], real[0], *root) == 0 && real[i][*root] == '/');
        if (!inside) {
            snprintf(err, err_size, "%s: outside the level's folder %.*s: not packed", s->files[i], (int)*root,
                     real[0]);
            return CORE_EINVAL;
        }
    }
    return CORE_OK;
}

int net_pack_level(const scn_scene *s, net_pack *out, char *err, size_t err_size)
{
    memset(out, 0, sizeof *out);
    if (!s->file_count) {
        snprintf(err, err_size, "%s: the level was not loaded from files", s->path);
        return CORE_EINVAL;
    }
    char **real = core_calloc(s->file_count, sizeof *real);
    size_t root = 0;
    int rc = real_files(s, real, &root, err, err_size);
    net_writer w = { 0 };
    size_t cap = 0, used = 0;
    uint8_t *buf = NULL;
    for (uint32_t i = 0; i < s->file_count && !rc; i++) {
        size_t size = 0;
        int e = 0;
        char *data = core_read_file(real[i], &size, &e);
        if (!data) {
            snprintf(err, err_size, "%s: cannot read: %s", s->files[i], core_strerror(e));
            rc = CORE_EIO;
            break;
        }
        const char *rel = real[i] + root + 1; // past the root's '/'
        size_t need = used + 4 + 4 + 2 + strlen(rel) + 8 + size;
        buf = core_grow(buf, 1, need, &cap);
        w = (net_writer){ buf + used, buf + cap, false };
        if (i == 0) {
            net_put(&w, PACK_MAGIC, 4);
            net_put(&w, s->file_count, 4);
        }
        net_put_str(&w, rel, SCN_PATH_MAX);
        net_put(&w, size, 8);
        net_put_bytes(&w, data, size);
        core_free(data);
        used = (size_t)(w.p - buf);
    }
    for (uint32_t i = 0; i < s->file_count; i++) free(real[i]);
    core_free(real);
    if (rc) {
        core_free(buf);
        return rc;
    }
    out->bytes = buf;
    out->size = used;
    net_pack_hash(buf, used, out->hash);
    return CORE_OK;
}

/* A path a pack may hold: relative, components neither empty nor "." nor
 * "..", printable. */
static bool safe_path(const char *p)
{
    if (!p[0] || p[0] == '/') return false;
    for (const char *c = p; *c; c++)
        if ((unsigned char)*c < 0x20 || *c == 0x7f || *c == '\\') return false;
    const char *seg = p;
    for (;;) {
        const char *e = strchr(seg, '/');
        size_t n = e ? (size_t)(e - seg) : strlen(seg);
        if (n == 0 || (n == 1 && seg[0] == '.') || (n == 2 && seg[0] == '.' && seg[1] == '.')) return false;
        if (!e) return true;
        seg = e + 1;
    }
}

/* mkdir -p of path's folders below dir (path's own last component excluded). */
static int make_dirs(const char *full, size_t from)
{
    char tmp[PATH_MAX];
    snprintf(tmp, sizeof tmp, "%s", full);
    for (size_t i = from + 1; tmp[i]; i++) {
        if (tmp[i] != '/') continue;
        tmp[i] = 0;
        if (mkdir(tmp, 0700) && errno != EEXIST) return CORE_EIO;
        tmp[i] = '/';
    }
    return CORE_OK;
}

int net_pack_unpack(const uint8_t *bytes, size_t size, const char *dir, char *json, size_t json_size, char *err,
                    size_t err_size)
{
    net_reader r = { bytes, bytes + size, false };
    uint32_t magic = (uint32_t)net_get(&r, 4), count = (uint32_t)net_get(&r, 4);
    if (r.failed || magic != PACK_MAGIC || count == 0 || count > NET_PACK_MAX_FILES) {
        snprintf(err, err_size, "not a level pack");
        return CORE_EINVAL;
    }
    for (uint32_t i = 0; i < count; i++) {
        char rel[SCN_PATH_MAX];
        net_get_str(&r, rel, sizeof rel);
        uint64_t n = net_get(&r, 8);
        const uint8_t *data = n <= size ? net_get_span(&r, (size_t)n) : NULL;
        if (r.failed || !data) {
            snprintf(err, err_size, "level pack: file %u runs past the end", i);
            return CORE_EINVAL;
        }
        if (!safe_path(rel)) {
            snprintf(err, err_size, "level pack: file %u has a path that may not be written (\"%s\")", i, rel);
            return CORE_EINVAL;
        }
        char full[PATH_MAX];
        if ((size_t)snprintf(full, sizeof full, "%s/%s", dir, rel) >= sizeof full ||
            strlen(full) >= SCN_PATH_MAX) {
            snprintf(err, err_size, "level pack: path too long (\"%s\")", rel);
            return CORE_EINVAL;
        }
        if (make_dirs(full, strlen(dir))) {
            snprintf(err, err_size, "%s: cannot make its folder: %s", full, strerror(errno));
            return CORE_EIO;
        }
        FILE *f = fopen(full, "wbx");
        if (!f) {
            snprintf(err, err_size, "%s: cannot write: %s", full, strerror(errno));
            return CORE_EIO;
        }
        bool ok = fwrite(data, 1, (size_t)n, f) == n;
        ok = fclose(f) == 0 && ok;
        if (!ok) {
            snprintf(err, err_size, "%s: cannot write: %s", full, strerror(errno));
            return CORE_EIO;
        }
        if (i == 0) snprintf(json, json_size, "%s", full);
    }
    if (r.p != r.end) {
        snprintf(err, err_size, "level pack: %zu bytes after its last file", (size_t)(r.end - r.p));
        return CORE_EINVAL;
    }
    return CORE_OK;
}
