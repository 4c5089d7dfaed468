/* The fuzz targets' seed corpus (tests/fuzz/corpus), and its check.
 *
 *   make_seeds write DIR        DIR/frame/: one frame of every message type (and a
 *                               few variants), made by the net_*_write functions;
 *                               DIR/tile/: the blobs of the fixed request's tiles
 *                               (fuzz_scene.h), traced by vob_trace_tile and written
 *                               by vob_tile_write, each after its selector byte
 *   make_seeds check-frame DIR  every file of DIR is a whole frame net_frame_check takes
 *   make_seeds check-tile DIR   every file of DIR is a blob vob_tile_read takes (as
 *                               fuzz_tile reads it)
 *
 * The checks run in ./dev.sh test: a corpus that no longer decodes (a new
 * blob format, another scene) is said so, instead of the fuzzer quietly
 * starting from inputs refused at their first field. Then write it again. */
#include <dirent.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "core.h"
#include "fuzz_scene.h"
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
    fprintf(stderr, "usage: make_seeds write DIR | check-frame DIR | check-tile DIR\n");
    return 2;
}
