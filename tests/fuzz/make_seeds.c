/* The fuzz targets' seed corpus (tests/fuzz/corpus), and its check.
 *
 *   make_seeds write DIR        DIR/frame/: one frame of every message type (and a
 *                               few variants), made by the net_*_write functions;
 *                               DIR/tile/: the blobs of the fixed request's tiles
 *                               (fuzz_scene.h), traced by vob_trace_tile and written
 *                               by vob_tile_write, each after its selector byte;
 *                               DIR/level/: the repository's small levels (level_folders)
 *                               in fuzz_level's part format (fuzz_parts.h)
 *   make_seeds check-frame DIR  every file of DIR is a whole frame net_frame_check takes
 *   make_seeds check-tile DIR   every file of DIR is a blob vob_tile_read takes (as
 *                               fuzz_tile reads it)
 *   make_seeds check-level DIR  every file of DIR is a level lvl_load takes (as
 *                               fuzz_level writes it out)
 *
 * The checks run in ./dev.sh test: a corpus that no longer decodes (a new
 * blob format, another scene, another level format) is said so, instead of
 * the fuzzer quietly starting from inputs refused at their first field. Then
 * write it again. */
#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include <cjson/cJSON.h>

#include "core.h"
#include "fuzz_parts.h"
#include "fuzz_scene.h"
#include "lvl.h"
#include "net_proto.h"
#include "ray.h"

static int write_file(const char *dir, const char *name, const uint8_t *p, size_t n)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(p, 1, n, f) != n || fclose(f)) {
        fprintf(stderr, "make_seeds: %s: %s\n", path, strerror(errno));
        return 1;
    }
    return 0;
}

static uint8_t *read_file(const char *path, size_t *n)
{
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    size_t cap = 1 << 16, len = 0;
    uint8_t *p = core_malloc(cap);
    for (size_t got; (got = fread(p + len, 1, cap - len, f)) > 0;)
        if ((len += got) == cap) p = core_realloc(p, cap *= 2);
    fclose(f);
    *n = len;
    return p;
}

/* ---- frames ------------------------------------------------------------------------ */
static uint8_t frame_buf[NET_LENGTH_BYTES + NET_HEADER_BYTES + (1u << 20)];

/* A writer over the payload of the frame being made. */
static net_writer payload(void)
{
    uint8_t *p = frame_buf + NET_LENGTH_BYTES + NET_HEADER_BYTES;
    return (net_writer){ p, frame_buf + sizeof frame_buf, false };
}

/* The frame whose payload w wrote: length, header (of protocol minor `minor`),
 * payload, into DIR/name. */
static int frame_minor(const char *dir, const char *name, uint16_t type, uint64_t id, const net_writer *w,
                       uint8_t minor)
{
    uint8_t *start = frame_buf + NET_LENGTH_BYTES + NET_HEADER_BYTES;
    if (w->failed) {
        fprintf(stderr, "make_seeds: %s: payload too long\n", name);
        return 1;
    }
    uint32_t len = (uint32_t)(NET_HEADER_BYTES + (size_t)(w->p - start));
    net_length_write(frame_buf, len);
    net_header_write(frame_buf + NET_LENGTH_BYTES, type, id);
    frame_buf[NET_LENGTH_BYTES + 5] = minor;
    return write_file(dir, name, frame_buf, NET_LENGTH_BYTES + len);
}

static int frame(const char *dir, const char *name, uint16_t type, uint64_t id, const net_writer *w)
{
    return frame_minor(dir, name, type, id, w, NET_MINOR);
}

static void fill(uint8_t *p, size_t n, uint8_t from)
{
    for (size_t i = 0; i < n; i++) p[i] = (uint8_t)(from + i);
}

static int write_frames(const char *dir, const fuzz_scene *fs, const uint8_t *blob, size_t blob_len, uint32_t blob_tile,
                        uint64_t blob_rays)
{
    int bad = 0;
    net_writer w;
    net_hello hello = { .role = 0, .threads = 0, .name = "mirage 0.1.0",
                        .kernel = { .trace_version = 1, .blob_format = 1, .embree = "3.13.5",
                                    .fp = "-O2 -fno-fast-math", .isa = "avx2", .test_tile = 0x0123456789abcdefull } };
    fill(hello.pk, sizeof hello.pk, 1);
    fill(hello.nonce, sizeof hello.nonce, 101);
    w = payload(), net_hello_write(&w, &hello), bad |= frame(dir, "hello-engine", NET_HELLO, 0, &w);
    hello.role = 1, hello.threads = 15;
    snprintf(hello.name, sizeof hello.name, "mirage-worker 0.1.0");
    w = payload(), net_hello_write(&w, &hello);
    // A later minor's hello: its new fields at the end, its minor in the header.
    net_put(&w, 0xfeedu, 4);
    bad |= frame_minor(dir, "hello-worker-next-minor", NET_HELLO, 0, &w, NET_MINOR + 1);
    net_auth_msg auth;
    fill(auth.mac, sizeof auth.mac, 7);
    fill(auth.header, sizeof auth.header, 200);
    w = payload(), net_auth_write(&w, &auth), bad |= frame(dir, "auth", NET_AUTH, 0, &w);
    net_text_msg text = { .code = NET_ERR_VERSION, .text = "protocol 2.0, this side speaks 1.0" };
    w = payload(), net_text_write(&w, &text), bad |= frame(dir, "error", NET_ERROR, 0, &w);
    text = (net_text_msg){ .code = 0, .text = "worker shutting down" };
    w = payload(), net_text_write(&w, &text), bad |= frame(dir, "bye", NET_BYE, 0, &w);
    w = payload(), bad |= frame(dir, "ping", NET_PING, 41, &w);
    net_pong pong = { .queued = 12, .threads = 15 };
    w = payload(), net_pong_write(&w, &pong), bad |= frame(dir, "pong", NET_PONG, 41, &w);
    net_scene_have have = { .bytes = 180000, .content_hash = fs->s->content_hash };
    fill(have.hash, sizeof have.hash, 33);
    w = payload(), net_scene_have_write(&w, &have), bad |= frame(dir, "scene-have", NET_SCENE_HAVE, 2, &w);
    net_scene_ref ref;
    memcpy(ref.hash, have.hash, sizeof ref.hash);
    w = payload(), net_scene_ref_write(&w, &ref), bad |= frame(dir, "scene-need", NET_SCENE_NEED, 2, &w);
    w = payload(), net_scene_ref_write(&w, &ref), bad |= frame(dir, "scene-ready", NET_SCENE_READY, 2, &w);
    static const char piece[] = "{\n  \"name\": \"Cornell box with spheres\",\n  \"mesh\": \"CornellBox-Sphere.obj\",\n";
    net_scene_chunk chunk = { .offset = 0, .data = (const uint8_t *)piece, .len = (uint32_t)strlen(piece) };
    memcpy(chunk.hash, have.hash, sizeof chunk.hash);
    w = payload(), net_scene_chunk_write(&w, &chunk), bad |= frame(dir, "scene-chunk", NET_SCENE_CHUNK, 2, &w);
    net_tile_request tr = { .attempt = 1, .epoch = 5, .tile = blob_tile, .deadline_ms = 250, .req = fs->req,
                            .pose_time = 1.25, .pose_version = 9, .mover_count = 0 };
    memcpy(tr.scene, have.hash, sizeof tr.scene);
    w = payload(), net_tile_request_write(&w, &tr, NULL), bad |= frame(dir, "tile-request", NET_TILE_REQUEST, 1000, &w);
    float movers[2 * 16];
    for (int m = 0; m < 2; m++)
        for (int k = 0; k < 16; k++) movers[m * 16 + k] = k % 5 == 0 ? 1.0f : k == 12 ? 0.5f * (float)(m + 1) : 0.0f;
    tr.mover_count = 2, tr.attempt = 2;
    w = payload(), net_tile_request_write(&w, &tr, movers);
    bad |= frame(dir, "tile-request-movers", NET_TILE_REQUEST, 1001, &w);
    net_tile_result res = { .attempt = 1, .tile = blob_tile, .rays = blob_rays, .blob = blob, .len = (uint32_t)blob_len };
    w = payload(), net_tile_result_write(&w, &res), bad |= frame(dir, "tile-result", NET_TILE_RESULT, 1000, &w);
    net_cancel cancel = { .epoch = 6 };
    w = payload(), net_cancel_write(&w, &cancel), bad |= frame(dir, "cancel", NET_CANCEL, 0, &w);
    return bad;
}

/* ---- levels ------------------------------------------------------------------------ */
/* The folders (under the source tree) whose levels (every *.json) are seeds;
 * a name ending in '*' stands for every folder it begins. */
static const char *const level_folders[] = {
    "tests/data/levels/good",
    "tests/data/levels/optics_*",
    "tests/data/levels/minified",
    "levels/cornell-sphere",
};

typedef struct buf {
    char *p;
    size_t n, cap;
} buf;

static void put(buf *b, const void *p, size_t n)
{
    b->p = core_grow(b->p, 1, b->n + n + 1, &b->cap);
    if (n) memcpy(b->p + b->n, p, n);
    b->n += n;
    b->p[b->n] = '\0';
}

static void put_str(buf *b, const char *s) { put(b, s, strlen(s)); }

/* The blank-separated words of line[0..n) after its first (keyword), up to a
 * word starting with '#'; one call per word, from *pos. */
static bool next_word(const char *line, size_t n, size_t *pos, const char **w, size_t *len)
{
    size_t i = *pos;
    while (i < n && (line[i] == ' ' || line[i] == '\t')) i++;
    if (i >= n || line[i] == '#') return false;
    size_t b = i;
    while (i < n && line[i] != ' ' && line[i] != '\t') i++;
    *w = line + b, *len = i - b, *pos = i;
    return true;
}

/* The text of an OBJ or MTL file with the fixed names (fuzz_parts.h): its
 * comment lines dropped (smaller), every line starting with `keyword` written as
 * `keyword fixed`, the file named by each (the last word; relative to dir)
 * added to names (mtllib) or only the first kept (map_Kd: at most one texture). */
static void rewrite(const char *text, size_t len, const char *keyword, const char *fixed, const char *dir,
                    char (*names)[SCN_PATH_MAX], size_t *count, size_t max, buf *out)
{
    for (size_t at = 0; at < len;) {
        size_t e = at;
        while (e < len && text[e] != '\n') e++;
        const char *line = text + at;
        size_t n = e - at, pos = 0, wlen;
        const char *w;
        at = e + 1;
        if (!next_word(line, n, &pos, &w, &wlen)) {
            bool comment = pos < n && line[pos] == '#';
            if (!comment) put(out, line, n), put_str(out, "\n");
            continue;
        }
        if (wlen != strlen(keyword) || memcmp(w, keyword, wlen) != 0) {
            put(out, line, n), put_str(out, "\n");
            continue;
        }
        // mtllib names every word; map_Kd's options come first, the file last.
        const char *name = NULL;
        size_t name_len = 0;
        while (next_word(line, n, &pos, &w, &wlen)) {
            name = w, name_len = wlen;
            if (strcmp(keyword, "mtllib") != 0) continue;
            char rel[SCN_PATH_MAX], path[SCN_PATH_MAX];
            snprintf(rel, sizeof rel, "%.*s", (int)name_len, name);
            core_path_join(dir, rel, path, sizeof path);
            bool seen = false;
            for (size_t i = 0; i < *count && !seen; i++) seen = !strcmp(names[i], path);
            if (!seen && *count < max) snprintf(names[(*count)++], SCN_PATH_MAX, "%s", path);
        }
        if (name && strcmp(keyword, "mtllib") != 0 && *count == 0) {
            char rel[SCN_PATH_MAX];
            snprintf(rel, sizeof rel, "%.*s", (int)name_len, name);
            core_path_join(dir, rel, names[(*count)++], SCN_PATH_MAX);
        }
        put_str(out, keyword), put_str(out, " "), put_str(out, fixed), put_str(out, "\n");
    }
}

#define MAX_MTLS 8

/* The level at path, in the part format, into out; 0, or 1 with a line in err. */
static int pack_level(const char *path, buf *out, char *err, size_t err_size)
{
    size_t n;
    uint8_t *text = read_file(path, &n);
    if (!text) return snprintf(err, err_size, "%s: %s", path, strerror(errno)), 1;
    cJSON *root = cJSON_ParseWithLength((const char *)text, n);
    core_free(text);
    const cJSON *mesh = cJSON_GetObjectItemCaseSensitive(root, "mesh");
    if (!cJSON_IsString(mesh)) {
        cJSON_Delete(root);
        return snprintf(err, err_size, "%s: not JSON with a \"mesh\" string", path), 1;
    }
    char dir[SCN_PATH_MAX], obj_path[SCN_PATH_MAX];
    core_path_dir(path, dir, sizeof dir);
    core_path_join(dir, mesh->valuestring, obj_path, sizeof obj_path);
    cJSON_ReplaceItemInObjectCaseSensitive(root, "mesh", cJSON_CreateString(fuzz_part_name[FUZZ_PART_OBJ]));
    char *json = cJSON_PrintUnformatted(root);
    cJSON_Delete(root);
    put_str(out, json);
    cJSON_free(json);
    put_str(out, FUZZ_PART_SEP);

    text = read_file(obj_path, &n);
    if (!text) return snprintf(err, err_size, "%s: %s", obj_path, strerror(errno)), 1;
    char mtls[MAX_MTLS][SCN_PATH_MAX], tex[1][SCN_PATH_MAX];
    size_t mtl_count = 0, tex_count = 0;
    core_path_dir(obj_path, dir, sizeof dir);
    rewrite((const char *)text, n, "mtllib", fuzz_part_name[FUZZ_PART_MTL], dir, mtls, &mtl_count, MAX_MTLS, out);
    core_free(text);
    put_str(out, FUZZ_PART_SEP);

    // Every MTL file of the OBJ in the one MTL part, one after the other.
    for (size_t i = 0; i < mtl_count; i++) {
        text = read_file(mtls[i], &n);
        if (!text) return snprintf(err, err_size, "%s: %s", mtls[i], strerror(errno)), 1;
        core_path_dir(mtls[i], dir, sizeof dir);
        rewrite((const char *)text, n, "map_Kd", fuzz_part_name[FUZZ_PART_PNG], dir, tex, &tex_count, 1, out);
        core_free(text);
    }
    if (tex_count) {
        text = read_file(tex[0], &n);
        if (!text) return snprintf(err, err_size, "%s: %s", tex[0], strerror(errno)), 1;
        put_str(out, FUZZ_PART_SEP);
        put(out, text, n);
        core_free(text);
    }
    return 0;
}

static bool level_ok(const fuzz_scene *fs, const uint8_t *p, size_t n, char *err, size_t err_size);

static int cmp_str(const void *a, const void *b) { return strcmp(*(char *const *)a, *(char *const *)b); }

/* The *.json files (or, with a trailing '*', those of every folder so
 * begun, each its NAME/NAME.json) of one level_folders entry, sorted. */
static size_t level_files(const char *folder, char ***out)
{
    char path[1024];
    size_t n = 0, cap = 0;
    char **files = NULL;
    size_t len = strlen(folder);
    bool glob = len && folder[len - 1] == '*';
    char parent[512], prefix[128];
    if (glob) {
        char dir[512];
        snprintf(dir, sizeof dir, "%.*s", (int)(len - 1), folder);
        core_path_dir(dir, parent, sizeof parent);
        const char *slash = strrchr(dir, '/');
        snprintf(prefix, sizeof prefix, "%s", slash ? slash + 1 : dir);
    } else {
        snprintf(parent, sizeof parent, "%s", folder);
    }
    snprintf(path, sizeof path, "%s/%s", MIRAGE_SOURCE_DIR, parent);
    DIR *d = opendir(path);
    for (struct dirent *e; d && (e = readdir(d));) {
        size_t k = strlen(e->d_name);
        char rel[1024];
        if (glob) {
            if (strncmp(e->d_name, prefix, strlen(prefix)) != 0) continue;
            snprintf(rel, sizeof rel, "%s/%s/%s/%s.json", MIRAGE_SOURCE_DIR, parent, e->d_name, e->d_name);
        } else {
            if (k <= 5 || strcmp(e->d_name + k - 5, ".json") != 0) continue;
            snprintf(rel, sizeof rel, "%s/%s/%s", MIRAGE_SOURCE_DIR, parent, e->d_name);
        }
        files = core_grow(files, sizeof *files, n + 1, &cap);
        files[n++] = core_strdup(rel);
    }
    if (d) closedir(d);
    qsort(files, n, sizeof *files, cmp_str);
    *out = files;
    return n;
}

static int write_levels(const char *root)
{
    char dir[1024], err[1024];
    snprintf(dir, sizeof dir, "%s/level", root);
    mkdir(dir, 0777);
    int bad = 0;
    unsigned seeds = 0, skipped = 0;
    size_t bytes = 0;
    for (size_t f = 0; f < CORE_COUNTOF(level_folders); f++) {
        char **files;
        size_t count = level_files(level_folders[f], &files);
        if (!count) {
            fprintf(stderr, "make_seeds: %s/%s: no levels\n", MIRAGE_SOURCE_DIR, level_folders[f]);
            bad = 1;
        }
        for (size_t i = 0; i < count; i++) {
            char name[256];
            const char *b = strrchr(files[i], '/');
            snprintf(name, sizeof name, "%.*s", (int)(strlen(b + 1) - 5), b + 1);
            buf out = { 0 };
            if (pack_level(files[i], &out, err, sizeof err)) {
                fprintf(stderr, "make_seeds: %s\n", err);
                bad = 1;
            } else if (out.n > FUZZ_PART_MAX_INPUT) {
                printf("make_seeds: level %s: %zu bytes, over fuzz_level's %u KiB: skipped\n", name, out.n,
                       FUZZ_PART_MAX_INPUT >> 10);
                skipped++;
            } else if (!level_ok(NULL, (const uint8_t *)out.p, out.n, err, sizeof err)) {
                fprintf(stderr, "make_seeds: level %s, packed, does not load: %s\n", name, err);
                bad = 1;
            } else {
                bad |= write_file(dir, name, (const uint8_t *)out.p, out.n);
                seeds++;
                bytes += out.n;
            }
            core_free(out.p);
            core_free(files[i]);
        }
        core_free(files);
    }
    printf("make_seeds: %u levels (%u skipped), %zu bytes, in %s\n", seeds, skipped, bytes, dir);
    return bad;
}

/* ---- tiles ------------------------------------------------------------------------- */
static int write_all(const char *root)
{
    char err[1024], dir[1024];
    fuzz_scene fs;
    if (fuzz_scene_load(&fs, err, sizeof err)) {
        fprintf(stderr, "make_seeds: %s\n", err);
        return 1;
    }
    ray_world *rw;
    if (ray_world_create(fs.s, 0, &rw, err, sizeof err)) {
        fprintf(stderr, "make_seeds: %s\n", err);
        return 1;
    }
    scn_pose pose;
    scn_pose_init(&pose, fs.s);
    ray_world_set_pose(rw, &pose);
    ray_thread_init();
    uint32_t *tri_portal = vob_tri_portals(fs.s);
    vob_ctx c = { .scene = fs.s, .rays = rw, .pose = &pose, .tri_portal = tri_portal };
    int bad = 0;
    mkdir(root, 0777);
    snprintf(dir, sizeof dir, "%s/tile", root);
    mkdir(dir, 0777);
    // The smallest blob with refinement rays also goes into a TILE_RESULT frame.
    uint8_t *small = NULL;
    size_t small_len = 0;
    uint32_t small_tile = 0, fine_tiles = 0;
    uint64_t small_rays = 0;
    size_t bytes = 0;
    for (uint32_t i = 0; i < fs.tiles; i++) {
        vob_tile t;
        vob_trace_tile(&c, &fs.req, i, &t);
        size_t n = vob_tile_blob_size(&t);
        uint8_t *b = core_malloc(1 + n);
        b[0] = (uint8_t)i; // the selector: this tile, the checksum as written
        vob_tile_write(&t, b + 1);
        char name[64];
        snprintf(name, sizeof name, "tile-%02u", i);
        bad |= write_file(dir, name, b, 1 + n);
        bytes += 1 + n;
        fine_tiles += t.fine_count > 0;
        if (t.fine_count && (!small || n < small_len)) {
            core_free(small);
            small = core_malloc(n);
            memcpy(small, b + 1, n);
            small_len = n, small_tile = i, small_rays = t.rays;
        }
        core_free(b);
        vob_tile_release(&t);
    }
    printf("make_seeds: %u tiles (%u with refinement rays), %zu bytes, in %s\n", fs.tiles, fine_tiles, bytes, dir);
    if (fs.tiles > 127) {
        fprintf(stderr, "make_seeds: %u tiles: more than a selector byte names\n", fs.tiles);
        bad = 1;
    }
    snprintf(dir, sizeof dir, "%s/frame", root);
    mkdir(dir, 0777);
    bad |= write_frames(dir, &fs, small, small_len, small_tile, small_rays);
    core_free(small);
    core_free(tri_portal);
    scn_pose_deinit(&pose);
    ray_world_destroy(rw);
    fuzz_scene_free(&fs);
    bad |= write_levels(root);
    return bad;
}

/* ---- checks ------------------------------------------------------------------------ */
static bool frame_ok(const fuzz_scene *fs, const uint8_t *p, size_t n, char *err, size_t err_size)
{
    (void)fs;
    uint32_t len;
    if (n < NET_LENGTH_BYTES) {
        snprintf(err, err_size, "shorter than a length prefix");
        return false;
    }
    if (net_length_read(p, &len, err, err_size)) return false;
    if (len != n - NET_LENGTH_BYTES) {
        snprintf(err, err_size, "length prefix %u, %zu bytes follow", len, n - NET_LENGTH_BYTES);
        return false;
    }
    return net_frame_check(p + NET_LENGTH_BYTES, len, err, err_size) == CORE_OK;
}

static bool tile_ok(const fuzz_scene *fs, const uint8_t *p, size_t n, char *err, size_t err_size)
{
    if (n < 1 || (p[0] & 0x80)) {
        snprintf(err, err_size, "no selector byte, or one with its top bit set");
        return false;
    }
    vob_tile t;
    if (vob_tile_read(fs->s, &fs->req, p[0] % fs->tiles, p + 1, n - 1, &t, err, err_size)) return false;
    vob_tile_release(&t);
    return true;
}

/* As fuzz_level loads it: written out into a folder of its own, then lvl_load. */
static bool level_ok(const fuzz_scene *fs, const uint8_t *p, size_t n, char *err, size_t err_size)
{
    (void)fs;
    char dir[256], json[300];
    fuzz_part parts[FUZZ_PART_COUNT];
    fuzz_parts_split(p, n, parts);
    if (n > FUZZ_PART_MAX_INPUT) {
        snprintf(err, err_size, "%zu bytes, over fuzz_level's %u KiB", n, FUZZ_PART_MAX_INPUT >> 10);
        return false;
    }
    if (fuzz_parts_dir_create(dir, sizeof dir, err, err_size)) return false;
    scn_scene *s = NULL;
    bool ok = !fuzz_parts_write(dir, parts, err, err_size);
    snprintf(json, sizeof json, "%s/%s", dir, fuzz_part_name[FUZZ_PART_JSON]);
    if (ok) ok = lvl_load(json, &s, err, err_size) == CORE_OK;
    scn_destroy(s);
    fuzz_parts_dir_remove(dir);
    return ok;
}

static int check(const char *dir, bool (*ok)(const fuzz_scene *, const uint8_t *, size_t, char *, size_t), bool scene)
{
    char err[1024];
    fuzz_scene fs = { 0 };
    if (scene && fuzz_scene_load(&fs, err, sizeof err)) {
        fprintf(stderr, "make_seeds: %s\n", err);
        return 1;
    }
    DIR *d = opendir(dir);
    if (!d) {
        fprintf(stderr, "make_seeds: %s: %s\n", dir, strerror(errno));
        return 1;
    }
    unsigned seeds = 0, refused = 0;
    for (struct dirent *e; (e = readdir(d));) {
        if (e->d_name[0] == '.') continue;
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, e->d_name);
        size_t n;
        uint8_t *p = read_file(path, &n);
        seeds++;
        if (!p || !ok(&fs, p, n, err, sizeof err)) {
            fprintf(stderr, "make_seeds: %s: refused: %s (write the corpus again: make_seeds write tests/fuzz/corpus)\n",
                    path, p ? err : strerror(errno));
            refused++;
        }
        core_free(p);
    }
    closedir(d);
    if (scene) fuzz_scene_free(&fs);
    if (!seeds) fprintf(stderr, "make_seeds: %s: no seeds\n", dir);
    else if (!refused) printf("make_seeds: %s: %u seeds, all accepted\n", dir, seeds);
    return !seeds || refused;
}

int main(int argc, char **argv)
{
    if (argc == 3 && !strcmp(argv[1], "write")) return write_all(argv[2]);
    if (argc == 3 && !strcmp(argv[1], "check-frame")) return check(argv[2], frame_ok, false);
    if (argc == 3 && !strcmp(argv[1], "check-tile")) return check(argv[2], tile_ok, true);
    if (argc == 3 && !strcmp(argv[1], "check-level")) return check(argv[2], level_ok, false);
    fprintf(stderr, "usage: make_seeds write DIR | check-frame DIR | check-tile DIR | check-level DIR\n");
    return 2;
}
