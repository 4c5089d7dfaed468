/* The worker daemon against hostile peers (DESIGN §5): mirage-worker
 * (MIRAGE_WORKER_BIN) is started on a loopback port and driven over plain
 * blocking sockets with frames built by net_proto/net_auth. Each case --
 * a wrong key, another major version, a truncated frame, an oversized
 * length, random bytes, a silent peer, a connect storm, a replayed
 * handshake, a reflected proof, an engine gone mid-level, a level larger
 * than the cache -- checks what the peer is answered, that the daemon logs
 * one line for it naming the peer, and that a healthy engine is still
 * served afterwards: handshake, level transfer, READY, one tile traced and
 * its blob read back against the same request. */
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <arpa/inet.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/time.h>
#include <sys/syscall.h>
#include <sys/wait.h>
#include <dirent.h>
#include <unistd.h>

#include "core.h"
#include "core_math.h"
#include "lvl.h"
#include "net_auth.h"
#include "net_kernel.h"
#include "net_pack.h"
#include "net_proto.h"
#include "ray.h"
#include "t.h"
#include "vob.h"
#include "worker/wrk.h"

extern char **environ;

#define MAX_CONNS 16
#define RECV_TIMEOUT_MS 5000

/* ---- shared state ----------------------------------------------------------------- */
typedef struct daemon_t {
    pid_t pid;
    int port;
    char log[512], ready[512];
} daemon_t;

typedef struct level_t {
    scn_scene *s;
    net_pack pack;
} level_t;

static struct {
    char dir[256];
    const char *bin;
    char key_path[512];
    uint8_t key[NET_KEY_BYTES], wrong[NET_KEY_BYTES];
    net_kernel kernel;
    level_t cornell, funhouse, good;
    vob_request req;     /* a real request of the cornell box, from its camera */
    vob_request big;     /* one tile of it whose result is about 2 MB (spacing 64, every cell refined) */
    uint32_t tile;       /* one of its tiles that meets the portal */
    uint8_t *blob;       /* that tile traced here (the worker's must match it bit for bit) */
    size_t blob_len;
    uint64_t rays;       /* its ray casts */
    daemon_t main, small; /* the small one: --cache-mb 1 */
    daemon_t pool, cache; /* a fresh one for the handshake pool; one with a --cache-dir */
    const net_kernel *hello_kernel; /* what cli_hello offers (NULL: g.kernel) */
    bool quick;          /* a sanitizer build (MIRAGE_QUICK): slower, and more memory per allocation */
    bool ready;
} g;

static double now_ms(void) { return (double)core_time_ns() * 1e-6; }

static void load_level(const char *name, level_t *out)
{
    char path[SCN_PATH_MAX], err[1024];
    if (lvl_resolve(name, path, sizeof path, err, sizeof err)) T_FAIL("%s", err);
    if (lvl_load(path, &out->s, err, sizeof err)) T_FAIL("%s", err);
    if (net_pack_level(out->s, &out->pack, err, sizeof err)) T_FAIL("%s", err);
}

/* A daemon on a loopback port; extra: more arguments (NULL-terminated, or NULL). */
static void spawn_daemon(daemon_t *d, const char *tag, const char *const *extra)
{
    snprintf(d->log, sizeof d->log, "%s/%s.log", g.dir, tag);
    snprintf(d->ready, sizeof d->ready, "%s/%s.port", g.dir, tag);
    unlink(d->ready);
    char conns[16];
    snprintf(conns, sizeof conns, "%d", MAX_CONNS);
    const char *argv[24] = { g.bin, "--listen", "127.0.0.1:0", "--ready-file", d->ready, "--key-file", g.key_path,
                             "--max-conns", conns, "--threads", "2" };
    int argc = 11;
    for (int i = 0; extra && extra[i] && argc < 23; i++) argv[argc++] = extra[i];
    argv[argc] = NULL;
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, d->log, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    int rc = posix_spawn(&d->pid, g.bin, &fa, NULL, (char *const *)argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc) T_FAIL("posix_spawn %s: %s", g.bin, strerror(rc));
    // The port, once it listens (an ASan build starts slowly).
    double t0 = now_ms();
    while (now_ms() - t0 < 20000) {
        int status;
        if (waitpid(d->pid, &status, WNOHANG) == d->pid) {
            d->pid = 0;
            T_FAIL("the daemon exited at start (status 0x%x); see %s", status, d->log);
        }
        FILE *f = fopen(d->ready, "r");
        if (f) {
            int port = 0;
            bool ok = fscanf(f, "%d", &port) == 1 && port > 0;
            fclose(f);
            if (ok) {
                d->port = port;
                return;
            }
        }
        core_sleep_ms(20);
    }
    T_FAIL("the daemon wrote no port within 20 s");
}

static void daemon_alive(daemon_t *d)
{
    int status;
    T_ASSERT(d->pid > 0);
    if (waitpid(d->pid, &status, WNOHANG) == d->pid) {
        d->pid = 0;
        T_FAIL("the daemon died (status 0x%x)", status);
    }
}

/* Everything once: keys, levels, the kernel, the request, the daemon. */
static void setup(void)
{
    if (g.ready) return;
    signal(SIGPIPE, SIG_IGN);
    g.bin = getenv("MIRAGE_WORKER_BIN");
    if (!g.bin || !g.bin[0]) T_SKIP("MIRAGE_WORKER_BIN is not set");
    const char *tmp = getenv("TMPDIR");
    snprintf(g.dir, sizeof g.dir, "%s/mirage-net-worker-XXXXXX", tmp && tmp[0] ? tmp : "/tmp");
    if (!mkdtemp(g.dir)) T_FAIL("mkdtemp: %s", strerror(errno));
    setenv("TMPDIR", g.dir, 1); // the daemons' scratch folders go here too
    T_ASSERT_EQ(net_crypto_init(), CORE_OK);
    snprintf(g.key_path, sizeof g.key_path, "%s/key", g.dir);
    char err[512];
    T_ASSERT_EQ(net_key_new(g.key_path, err, sizeof err), CORE_OK);
    T_ASSERT_EQ(net_key_read(g.key_path, g.key, err, sizeof err), CORE_OK);
    randombytes_buf(g.wrong, sizeof g.wrong);
    T_ASSERT_EQ(net_kernel_local(ray_isa_best(), &g.kernel, err, sizeof err), CORE_OK);
    load_level("cornell-sphere", &g.cornell);
    load_level("funhouse", &g.funhouse);
    T_ASSERT(g.cornell.pack.size < (1u << 20));
    T_ASSERT(g.funhouse.pack.size > (1u << 20));
    T_ASSERT_EQ(g.cornell.s->mover_count, 0);
    T_ASSERT(g.cornell.s->portal_count > 0);

    // The request a renderer would make for the box's first portal at 96x96.
    const scn_camera *cam = scn_find_camera(g.cornell.s, "front");
    T_ASSERT(cam != NULL);
    scn_view v;
    scn_camera_view(cam, 0, &v);
    mat4 proj, view, vp;
    core_perspective(v.fov_deg, 1, CORE_NEAR, CORE_FAR, proj);
    core_look_at(v.eye, v.at, v.up, view);
    glm_mat4_mul(proj, view, vp);
    g.req = (vob_request){ .id = 77, .window = 1, .scene_hash = g.cornell.s->content_hash, .portal = 0,
                           .x0 = 0, .y0 = 0, .x1 = 96, .y1 = 96, .width = 96, .height = 96, .spacing = 2,
                           .tolerance = 0.5f, .depth = g.cornell.s->max_depth, .method = VOB_MIRAGE };
    memcpy(g.req.eye, v.eye, sizeof g.req.eye);
    memcpy(g.req.viewproj, vp, sizeof g.req.viewproj);
    T_ASSERT_EQ(vob_request_check(g.cornell.s, &g.req, err, sizeof err), CORE_OK);
    T_ASSERT(vob_tile_count(&g.req) > 0);
    // The first tile of the first portal that it meets, traced here as the
    // worker will (one thread's world at the same ISA).
    ray_thread_init();
    ray_world *rw;
    T_ASSERT_EQ(ray_world_create_isa(g.cornell.s, 1, ray_isa_best(), &rw, err, sizeof err), CORE_OK);
    scn_pose pose;
    scn_pose_init(&pose, g.cornell.s);
    ray_world_set_pose(rw, &pose);
    uint32_t *tri_portal = vob_tri_portals(g.cornell.s);
    vob_ctx vc = { .scene = g.cornell.s, .rays = rw, .pose = &pose, .tri_portal = tri_portal };
    for (uint32_t p = 0; p < g.cornell.s->portal_count && !g.blob; p++) {
        g.req.portal = p;
        for (uint32_t t = 0; t < vob_tile_count(&g.req) && !g.blob; t++) {
            vob_tile tile;
            vob_trace_tile(&vc, &g.req, t, &tile);
            if (tile.cells) {
                g.tile = t;
                g.blob_len = vob_tile_blob_size(&tile);
                g.rays = tile.rays;
                g.blob = core_malloc(g.blob_len);
                vob_tile_write(&tile, g.blob);
                printf("# portal %u tile %u: %u cells, %llu rays, %zu bytes\n", p, t, tile.cells,
                       (unsigned long long)tile.rays, g.blob_len);
            }
            vob_tile_release(&tile);
        }
    }
    T_ASSERT(g.blob != NULL);

    // The big tile: one tile over a 96x96 window whose 64-pixel cells are
    // every one traced again at one ray per pixel.
    g.big = g.req;
    g.big.spacing = 64;
    size_t big = 0;
    for (uint32_t p = 0; p < g.cornell.s->portal_count; p++) {
        vob_request r = g.big;
        r.portal = p;
        T_ASSERT_EQ(vob_request_check(g.cornell.s, &r, err, sizeof err), CORE_OK);
        T_ASSERT_EQ(vob_tile_count(&r), 1);
        vob_tile tile;
        vob_trace_tile(&vc, &r, 0, &tile);
        if (vob_tile_blob_size(&tile) > big) {
            big = vob_tile_blob_size(&tile);
            g.big.portal = p;
        }
        vob_tile_release(&tile);
    }
    printf("# the big tile: portal %u, %zu bytes\n", g.big.portal, big);
    T_ASSERT(big > (1u << 20));
    core_free(tri_portal);
    scn_pose_deinit(&pose);
    ray_world_destroy(rw);
    char good[SCN_PATH_MAX];
    snprintf(good, sizeof good, "%s/tests/data/levels/good/good.json", MIRAGE_SOURCE_DIR);
    if (lvl_load(good, &g.good.s, err, sizeof err)) T_FAIL("%s", err);
    if (net_pack_level(g.good.s, &g.good.pack, err, sizeof err)) T_FAIL("%s", err);
    g.quick = getenv("MIRAGE_QUICK") && !strcmp(getenv("MIRAGE_QUICK"), "1");

    spawn_daemon(&g.main, "main", NULL);
    g.ready = true;
}

/* ---- the log ---------------------------------------------------------------------- */
/* Lines of the log naming peer (followed by ' ' or ':'), into out (joined). */
static int peer_lines(const daemon_t *d, const char *peer, char *out, size_t out_size, bool skip_connected)
{
    size_t size = 0;
    int e = 0;
    char *text = core_read_file(d->log, &size, &e);
    int n = 0;
    size_t used = 0;
    if (out_size) out[0] = 0;
    if (!text) return 0;
    size_t plen = strlen(peer);
    for (char *line = text, *next; line && *line; line = next) {
        next = strchr(line, '\n');
        if (next) *next++ = 0;
        const char *at = strstr(line, peer);
        if (!at || (at[plen] != ' ' && at[plen] != ':')) continue;
        if (skip_connected && !strcmp(at + plen, " connected")) continue;
        n++;
        int k = snprintf(out + used, out_size - used, "%s%s", used ? " | " : "", line);
        if (k > 0 && used + (size_t)k < out_size) used += (size_t)k;
    }
    core_free(text);
    return n;
}

/* Waits (5 s at most) for a line about peer holding what; the lines about
 * peer (besides its "connected") into buf, joined; their count. */
static int wait_log(const daemon_t *d, const char *peer, const char *what, char *buf, size_t buf_size)
{
    int n = 0;
    double t0 = now_ms();
    while (now_ms() - t0 < 5000) {
        n = peer_lines(d, peer, buf, buf_size, true);
        if (n && strstr(buf, what)) break;
        core_sleep_ms(10);
    }
    if (!strstr(buf, what)) T_FAIL("no log line about %s says \"%s\" (got: %s)", peer, what, buf[0] ? buf : "nothing");
    core_sleep_ms(30); // a line more, if there is one, would come at once
    return peer_lines(d, peer, buf, buf_size, true);
}

/* Waits for the one line about peer (besides its "connected") holding what;
 * returns it in line. */
static void expect_log(const daemon_t *d, const char *peer, const char *what, char *line, size_t line_size)
{
    char buf[4096];
    int n = wait_log(d, peer, what, buf, sizeof buf);
    if (n != 1) T_FAIL("%d log lines about %s, not one: %s", n, peer, buf);
    printf("# log: %s\n", buf);
    if (line) snprintf(line, line_size, "%s", buf);
}

/* ---- a blocking client ------------------------------------------------------------- */
typedef struct cli {
    int fd;
    char peer[64];          /* "127.0.0.1:PORT", as the worker names this side */
    net_handshake hs;
    net_stream st;
    bool secure;
    uint8_t *rec;           /* what was sent, while recording */
    size_t rec_len, rec_cap;
    bool recording;
    uint8_t worker_auth[NET_LENGTH_BYTES + NET_HEADER_BYTES + 64]; /* the worker's AUTH frame as received */
    size_t worker_auth_len;
} cli;

typedef struct frame {
    net_header h;
    uint8_t *raw;           /* the frame as on the wire, length prefix included */
    size_t raw_len;
    uint8_t *body;          /* header and payload, opened */
    size_t body_len;
    const uint8_t *p;       /* the payload */
    size_t n;
} frame;

enum { RD_OK = 0, RD_EOF = -1, RD_TIMEOUT = -2, RD_RESET = -3, RD_BAD = -4 };

static void frame_free(frame *f)
{
    free(f->raw);
    free(f->body);
    memset(f, 0, sizeof *f);
}

static void set_timeout(int fd, int ms)
{
    struct timeval tv = { ms / 1000, (ms % 1000) * 1000 };
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
}

static int dial(int port, char *peer, size_t peer_size)
{
    int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (fd < 0) T_FAIL("socket: %s", strerror(errno));
    struct sockaddr_in a = { .sin_family = AF_INET, .sin_port = htons((uint16_t)port) };
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (connect(fd, (struct sockaddr *)&a, sizeof a)) T_FAIL("connect to port %d: %s", port, strerror(errno));
    int one = 1;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
    set_timeout(fd, RECV_TIMEOUT_MS);
    struct sockaddr_in me;
    socklen_t len = sizeof me;
    getsockname(fd, (struct sockaddr *)&me, &len);
    snprintf(peer, peer_size, "127.0.0.1:%d", ntohs(me.sin_port));
    return fd;
}

static void cli_open(cli *c, const daemon_t *d)
{
    memset(c, 0, sizeof *c);
    c->fd = dial(d->port, c->peer, sizeof c->peer);
}

static void cli_close(cli *c)
{
    if (c->fd >= 0) close(c->fd);
    c->fd = -1;
    free(c->rec);
    c->rec = NULL;
    net_hs_wipe(&c->hs);
}

/* Sends n bytes; false when the peer has gone (EPIPE, ECONNRESET). */
static bool send_all(int fd, const void *p, size_t n)
{
    const uint8_t *b = p;
    while (n) {
        ssize_t k = send(fd, b, n, MSG_NOSIGNAL);
        if (k < 0 && errno == EINTR) continue;
        if (k <= 0) return false;
        b += k;
        n -= (size_t)k;
    }
    return true;
}

static int recv_all(int fd, void *p, size_t n)
{
    uint8_t *b = p;
    while (n) {
        ssize_t k = recv(fd, b, n, 0);
        if (k < 0 && errno == EINTR) continue;
        if (k == 0) return RD_EOF;
        if (k < 0) return errno == EAGAIN || errno == EWOULDBLOCK ? RD_TIMEOUT : RD_RESET;
        b += k;
        n -= (size_t)k;
    }
    return RD_OK;
}

static void raw_send(cli *c, const void *p, size_t n)
{
    if (c->recording) {
        c->rec = core_grow(c->rec, 1, c->rec_len + n, &c->rec_cap);
        memcpy(c->rec + c->rec_len, p, n);
        c->rec_len += n;
    }
    if (!send_all(c->fd, p, n)) T_FAIL("send to the worker: %s", strerror(errno));
}

/* One frame: header and payload, sealed once the handshake is done. */
static void cli_send(cli *c, uint16_t type, uint64_t id, const uint8_t *p, size_t n)
{
    size_t body = NET_HEADER_BYTES + n, wire = body + (c->secure ? NET_STREAM_ABYTES : 0);
    uint8_t *plain = malloc(body), *f = malloc(NET_LENGTH_BYTES + wire);
    net_header_write(plain, type, id);
    if (n) memcpy(plain + NET_HEADER_BYTES, p, n);
    net_length_write(f, (uint32_t)wire);
    if (c->secure) net_stream_seal(&c->st, plain, body, f + NET_LENGTH_BYTES); // never over its input
    else memcpy(f + NET_LENGTH_BYTES, plain, body);
    raw_send(c, f, NET_LENGTH_BYTES + wire);
    free(plain);
    free(f);
}

/* Reads one frame, the length checked before anything is allocated. */
static int cli_read(cli *c, frame *f)
{
    memset(f, 0, sizeof *f);
    uint8_t lb[NET_LENGTH_BYTES];
    int rc = recv_all(c->fd, lb, sizeof lb);
    if (rc) return rc;
    uint32_t len;
    char err[256];
    if (net_length_read(lb, &len, err, sizeof err)) {
        printf("# the worker sent %s\n", err);
        return RD_BAD;
    }
    f->raw_len = NET_LENGTH_BYTES + len;
    f->raw = malloc(f->raw_len);
    memcpy(f->raw, lb, sizeof lb);
    rc = recv_all(c->fd, f->raw + NET_LENGTH_BYTES, len);
    if (rc) {
        frame_free(f);
        return rc;
    }
    f->body = malloc(len);
    f->body_len = len;
    if (c->secure) {
        if (net_stream_open(&c->st, f->raw + NET_LENGTH_BYTES, len, f->body)) {
            printf("# a frame from the worker does not open\n");
            frame_free(f);
            return RD_BAD;
        }
        f->body_len -= NET_STREAM_ABYTES;
    } else {
        memcpy(f->body, f->raw + NET_LENGTH_BYTES, len);
    }
    if (net_header_read(f->body, f->body_len, &f->h, err, sizeof err)) {
        printf("# the worker's frame: %s\n", err);
        frame_free(f);
        return RD_BAD;
    }
    f->p = f->body + NET_HEADER_BYTES;
    f->n = f->body_len - NET_HEADER_BYTES;
    return RD_OK;
}

/* The next frame, which must be of type want (an ERROR instead fails with its text). */
static void cli_expect(cli *c, uint16_t want, frame *f)
{
    int rc = cli_read(c, f);
    if (rc) T_FAIL("waiting for %s: read %d", net_type_name(want), rc);
    if (f->h.type == NET_ERROR && want != NET_ERROR) {
        net_text_msg m;
        char err[256];
        if (net_text_read(f->p, f->n, &m, err, sizeof err)) snprintf(m.text, sizeof m.text, "(%.150s)", err);
        T_FAIL("waiting for %s: the worker's error %u: %s", net_type_name(want), m.code, m.text);
    }
    if (f->h.type != want) T_FAIL("waiting for %s: got %s", net_type_name(want), net_type_name(f->h.type));
}

/* An ERROR frame of code, its text into text. */
static void cli_expect_error(cli *c, uint32_t code, char *text, size_t text_size)
{
    frame f;
    cli_expect(c, NET_ERROR, &f);
    net_text_msg m;
    char err[256];
    if (net_text_read(f.p, f.n, &m, err, sizeof err)) T_FAIL("the worker's error frame: %s", err);
    frame_free(&f);
    printf("# the worker answered error %u: %s\n", m.code, m.text);
    T_ASSERT_EQ(m.code, code);
    snprintf(text, text_size, "%s", m.text);
}

/* Reads (and drops) until the worker closes: true within max_ms, with the
 * time it took into *took_ms. */
static bool cli_closed_within(cli *c, int max_ms, double *took_ms)
{
    set_timeout(c->fd, max_ms);
    double t0 = now_ms();
    uint8_t buf[4096];
    for (;;) {
        ssize_t k = recv(c->fd, buf, sizeof buf, 0);
        if (k > 0) continue;
        if (k < 0 && errno == EINTR) continue;
        if (took_ms) *took_ms = now_ms() - t0;
        if (k == 0 || (k < 0 && errno == ECONNRESET)) return true;
        return false; // timeout
    }
}

/* The engine's HELLO (recorded if recording); its body goes into the transcript. */
static void cli_hello(cli *c, const uint8_t key[NET_KEY_BYTES], int major)
{
    net_hs_init(&c->hs, NET_ROLE_ENGINE, key);
    net_hello m = { .role = NET_ROLE_ENGINE, .kernel = g.hello_kernel ? *g.hello_kernel : g.kernel };
    memcpy(m.pk, c->hs.pk, 32);
    memcpy(m.nonce, c->hs.nonce, 32);
    snprintf(m.name, sizeof m.name, "test_net_worker");
    uint8_t f[NET_LENGTH_BYTES + NET_HEADER_BYTES + 512];
    uint8_t *body = f + NET_LENGTH_BYTES;
    net_writer w = { body + NET_HEADER_BYTES, f + sizeof f, false };
    net_hello_write(&w, &m);
    T_ASSERT(!w.failed);
    size_t len = (size_t)(w.p - body);
    // The header by hand: another major where asked.
    net_writer hw = { body, body + NET_HEADER_BYTES, false };
    net_put(&hw, NET_MAGIC, 4);
    net_put(&hw, (uint64_t)major, 1);
    net_put(&hw, NET_MINOR, 1);
    net_put(&hw, NET_HELLO, 2);
    net_put(&hw, 0, 8);
    net_length_write(f, (uint32_t)len);
    net_hs_absorb(&c->hs, body, len);
    raw_send(c, f, NET_LENGTH_BYTES + len);
}

/* The worker's HELLO and AUTH: keys derived; 0 or CORE_EINVAL when its proof fails. */
static int cli_worker_reply(cli *c)
{
    frame f;
    cli_expect(c, NET_HELLO, &f);
    net_hello wh;
    char err[256];
    if (net_hello_read(f.p, f.n, &wh, err, sizeof err)) T_FAIL("the worker's hello: %s", err);
    T_ASSERT_EQ(wh.role, NET_ROLE_WORKER);
    if (net_kernel_compare(&g.kernel, &wh.kernel, err, sizeof err)) T_FAIL("kernels: %s", err);
    net_hs_absorb(&c->hs, f.body, f.body_len);
    frame_free(&f);
    T_ASSERT_EQ(net_hs_derive(&c->hs, wh.pk), CORE_OK);
    cli_expect(c, NET_AUTH, &f);
    T_ASSERT(f.raw_len <= sizeof c->worker_auth);
    memcpy(c->worker_auth, f.raw, f.raw_len);
    c->worker_auth_len = f.raw_len;
    net_auth_msg a;
    if (net_auth_read(f.p, f.n, &a, err, sizeof err)) T_FAIL("the worker's auth: %s", err);
    frame_free(&f);
    return net_hs_verify(&c->hs, &c->st, &a);
}

/* The engine's AUTH (its proof, whatever key it holds); sealed from here on. */
static void cli_auth(cli *c)
{
    net_auth_msg a;
    net_hs_proof(&c->hs, &c->st, &a);
    uint8_t buf[64];
    net_writer w = { buf, buf + sizeof buf, false };
    net_auth_write(&w, &a);
    cli_send(c, NET_AUTH, 0, buf, (size_t)(w.p - buf));
    c->secure = true;
}

static void cli_handshake(cli *c)
{
    cli_hello(c, g.key, NET_MAJOR);
    T_ASSERT_EQ(cli_worker_reply(c), CORE_OK);
    cli_auth(c);
}

static void cli_ping(cli *c)
{
    cli_send(c, NET_PING, 9, NULL, 0);
    frame f;
    cli_expect(c, NET_PONG, &f);
    net_pong p;
    char err[256];
    T_ASSERT_EQ(f.h.id, 9);
    if (net_pong_read(f.p, f.n, &p, err, sizeof err)) T_FAIL("pong: %s", err);
    frame_free(&f);
}

static void cli_scene_have(cli *c, const level_t *lv)
{
    net_scene_have m = { .bytes = lv->pack.size, .content_hash = lv->s->content_hash };
    memcpy(m.hash, lv->pack.hash, NET_HASH_BYTES);
    uint8_t buf[64];
    net_writer w = { buf, buf + sizeof buf, false };
    net_scene_have_write(&w, &m);
    cli_send(c, NET_SCENE_HAVE, 0, buf, (size_t)(w.p - buf));
}

/* Chunks [from, to) of a level's pack (NET_CHUNK_BYTES each). */
static void cli_chunks(cli *c, const level_t *lv, size_t from, size_t to)
{
    uint8_t *buf = malloc(NET_HASH_BYTES + 12 + NET_CHUNK_BYTES);
    for (size_t i = from; i < to; i++) {
        size_t off = i * NET_CHUNK_BYTES, n = CORE_MIN((size_t)NET_CHUNK_BYTES, lv->pack.size - off);
        net_scene_chunk m = { .offset = off, .data = lv->pack.bytes + off, .len = (uint32_t)n };
        memcpy(m.hash, lv->pack.hash, NET_HASH_BYTES);
        net_writer w = { buf, buf + NET_HASH_BYTES + 12 + NET_CHUNK_BYTES, false };
        net_scene_chunk_write(&w, &m);
        T_ASSERT(!w.failed);
        cli_send(c, NET_SCENE_CHUNK, 0, buf, (size_t)(w.p - buf));
    }
    free(buf);
}

static size_t chunk_count(const level_t *lv) { return (lv->pack.size + NET_CHUNK_BYTES - 1) / NET_CHUNK_BYTES; }

/* SCENE_HAVE, the level sent if the worker needs it, READY. */
static void cli_level(cli *c, const level_t *lv, bool *sent)
{
    cli_scene_have(c, lv);
    frame f;
    int rc = cli_read(c, &f);
    if (rc) T_FAIL("after scene-have: read %d", rc);
    if (f.h.type == NET_SCENE_NEED) {
        net_scene_ref r;
        char err[256];
        T_ASSERT_EQ(net_scene_ref_read(f.p, f.n, &r, err, sizeof err), CORE_OK);
        T_ASSERT(!memcmp(r.hash, lv->pack.hash, NET_HASH_BYTES));
        frame_free(&f);
        cli_chunks(c, lv, 0, chunk_count(lv));
        if (sent) *sent = true;
        cli_expect(c, NET_SCENE_READY, &f);
    } else if (f.h.type != NET_SCENE_READY) {
        T_FAIL("after scene-have: %s", net_type_name(f.h.type));
    }
    net_scene_ref r;
    char err[256];
    T_ASSERT_EQ(net_scene_ref_read(f.p, f.n, &r, err, sizeof err), CORE_OK);
    T_ASSERT(!memcmp(r.hash, lv->pack.hash, NET_HASH_BYTES));
    frame_free(&f);
}

/* One real tile of the box: traced at the worker, its blob read back. */
static void cli_tile(cli *c)
{
    const uint32_t tile = g.tile;
    net_tile_request m = { .attempt = 3, .epoch = 1, .tile = tile, .deadline_ms = 5000, .req = g.req,
                           .pose_time = 0, .pose_version = 1, .mover_count = 0 };
    memcpy(m.scene, g.cornell.pack.hash, NET_HASH_BYTES);
    uint8_t buf[1024];
    net_writer w = { buf, buf + sizeof buf, false };
    net_tile_request_write(&w, &m, NULL);
    T_ASSERT(!w.failed);
    cli_send(c, NET_TILE_REQUEST, g.req.id, buf, (size_t)(w.p - buf));
    frame f;
    cli_expect(c, NET_TILE_RESULT, &f);
    T_ASSERT_EQ(f.h.id, g.req.id);
    net_tile_result res;
    char err[256];
    if (net_tile_result_read(f.p, f.n, &res, err, sizeof err)) T_FAIL("tile-result: %s", err);
    T_ASSERT_EQ(res.attempt, 3);
    T_ASSERT_EQ(res.tile, tile);
    T_ASSERT_EQ(res.rays, g.rays);
    vob_tile t;
    if (vob_tile_read(g.cornell.s, &g.req, tile, res.blob, res.len, &t, err, sizeof err))
        T_FAIL("the tile's blob (%u bytes): %s", res.len, err);
    T_ASSERT(t.cells > 0);
    vob_tile_release(&t);
    // Kernels that agree give tiles that agree, bit for bit.
    T_ASSERT_EQ(res.len, g.blob_len);
    T_ASSERT(!memcmp(res.blob, g.blob, g.blob_len));
    frame_free(&f);
}

/* A healthy engine is served in full, and the daemon is alive. */
static void healthy(daemon_t *d)
{
    daemon_alive(d);
    static bool first = true;
    double t0 = now_ms();
    cli c;
    cli_open(&c, d);
    cli_handshake(&c);
    cli_ping(&c);
    if (first) printf("# first handshake %.1f ms (the worker traces its test tile)\n", now_ms() - t0);
    first = false;
    bool sent = false;
    cli_level(&c, &g.cornell, &sent);
    cli_tile(&c);
    cli_ping(&c);
    cli_close(&c);
    char line[4096];
    // Its lines: authenticated, maybe the level's, then disconnected.
    wait_log(d, c.peer, "disconnected", line, sizeof line);
    T_ASSERT_STR_CONTAINS(line, "authenticated");
    T_ASSERT_STR_CONTAINS(line, "disconnected");
    daemon_alive(d);
}

/* ---- the cases --------------------------------------------------------------------- */
static int run_wait(const char *const argv[], const char *err_path)
{
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, err_path, O_WRONLY | O_CREAT | O_TRUNC, 0600);
    pid_t pid;
    int rc = posix_spawn(&pid, argv[0], &fa, NULL, (char *const *)argv, environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc) T_FAIL("posix_spawn: %s", strerror(rc));
    // A daemon that should have refused to start and did not is ended.
    int status;
    double t0 = now_ms();
    pid_t r;
    while ((r = waitpid(pid, &status, WNOHANG)) == 0 && now_ms() - t0 < 20000) core_sleep_ms(10);
    if (r == 0) {
        kill(pid, SIGKILL);
        waitpid(pid, &status, 0);
        T_FAIL("%s still ran after 20 s (expected to exit at once)", argv[0]);
    }
    T_ASSERT_EQ(r, pid);
    T_ASSERT(WIFEXITED(status));
    return WEXITSTATUS(status);
}

/* The one line a program wrote to err_path (it must be one), into line. */
static void one_line(const char *err_path, char *line, size_t line_size)
{
    size_t size = 0;
    int e = 0;
    char *text = core_read_file(err_path, &size, &e);
    T_ASSERT(text != NULL);
    int lines = 0;
    for (size_t i = 0; i < size; i++) lines += text[i] == '\n';
    printf("# %s", text);
    snprintf(line, line_size, "%s", text);
    core_free(text);
    T_ASSERT_EQ(lines, 1);
}

/* The stream: frames of many sizes sealed and opened in order, both ways;
 * a damaged one, or one out of order, does not open. */
T_TEST(stream_frames_round_trip_and_damaged_ones_do_not_open)
{
    T_ASSERT_EQ(net_crypto_init(), CORE_OK);
    uint8_t psk[NET_KEY_BYTES] = { 1, 2, 3 };
    net_handshake e, w;
    net_hs_init(&e, NET_ROLE_ENGINE, psk);
    net_hs_init(&w, NET_ROLE_WORKER, psk);
    uint8_t he[40] = { 'e' }, hw[40] = { 'w' };
    net_hs_absorb(&e, he, sizeof he), net_hs_absorb(&e, hw, sizeof hw);
    net_hs_absorb(&w, he, sizeof he), net_hs_absorb(&w, hw, sizeof hw);
    T_ASSERT_EQ(net_hs_derive(&e, w.pk), CORE_OK);
    T_ASSERT_EQ(net_hs_derive(&w, e.pk), CORE_OK);
    net_stream se, sw;
    net_auth_msg ae, aw;
    net_hs_proof(&e, &se, &ae);
    net_hs_proof(&w, &sw, &aw);
    T_ASSERT_EQ(net_hs_verify(&e, &se, &aw), CORE_OK);
    T_ASSERT_EQ(net_hs_verify(&w, &sw, &ae), CORE_OK);
    T_ASSERT_EQ(net_hs_verify(&w, &sw, &aw), CORE_EINVAL); // reflected
    static uint8_t msg[4000], buf[4000 + NET_STREAM_ABYTES], out[4000], other[4000 + NET_STREAM_ABYTES];
    for (size_t n = 1; n <= 3000; n = n * 3 + 1) {
        for (size_t i = 0; i < n; i++) msg[i] = (uint8_t)(i * 31 + n);
        net_stream_seal(&se, msg, n, buf);
        T_ASSERT_EQ(net_stream_open(&sw, buf, n + NET_STREAM_ABYTES, out), CORE_OK);
        T_ASSERT(!memcmp(out, msg, n));
        net_stream_seal(&sw, msg, n, buf);
        T_ASSERT_EQ(net_stream_open(&se, buf, n + NET_STREAM_ABYTES, out), CORE_OK);
        T_ASSERT(!memcmp(out, msg, n));
    }
    net_stream_seal(&se, msg, 100, buf);
    buf[50] ^= 4;
    T_ASSERT_EQ(net_stream_open(&sw, buf, 100 + NET_STREAM_ABYTES, out), CORE_EINVAL);
    net_hs_wipe(&e);
    net_hs_wipe(&w);
    // Out of order: the second frame first.
    net_hs_init(&e, NET_ROLE_ENGINE, psk);
    net_hs_init(&w, NET_ROLE_WORKER, psk);
    net_hs_absorb(&e, he, sizeof he), net_hs_absorb(&e, hw, sizeof hw);
    net_hs_absorb(&w, he, sizeof he), net_hs_absorb(&w, hw, sizeof hw);
    T_ASSERT_EQ(net_hs_derive(&e, w.pk), CORE_OK);
    T_ASSERT_EQ(net_hs_derive(&w, e.pk), CORE_OK);
    net_hs_proof(&e, &se, &ae);
    T_ASSERT_EQ(net_hs_verify(&w, &sw, &ae), CORE_OK);
    net_stream_seal(&se, msg, 100, buf);
    net_stream_seal(&se, msg, 100, other);
    T_ASSERT_EQ(net_stream_open(&sw, other, 100 + NET_STREAM_ABYTES, out), CORE_EINVAL);
    net_hs_wipe(&e);
    net_hs_wipe(&w);
}

T_TEST(key_files_new_is_0600_hex_and_a_readable_one_is_refused)
{
    setup();
    char path[600], errp[600];
    snprintf(path, sizeof path, "%s/new.key", g.dir);
    snprintf(errp, sizeof errp, "%s/key.err", g.dir);
    const char *mk[] = { g.bin, "--new-key", path, NULL };
    T_ASSERT_EQ(run_wait(mk, errp), 0);
    struct stat sb;
    T_ASSERT_EQ(stat(path, &sb), 0);
    T_ASSERT_EQ(sb.st_mode & 07777, 0600);
    size_t size;
    int e;
    char *text = core_read_file(path, &size, &e);
    T_ASSERT(text != NULL);
    T_ASSERT_EQ(size, 65);
    for (int i = 0; i < 64; i++) T_ASSERT(strchr("0123456789abcdef", text[i]) && text[i]);
    T_ASSERT_EQ(text[64], '\n');
    core_free(text);
    // --new-key does not replace a key.
    T_ASSERT_EQ(run_wait(mk, errp), 1);

    T_ASSERT_EQ(chmod(path, 0644), 0);
    const char *run[] = { g.bin, "--listen", "127.0.0.1:0", "--key-file", path, NULL };
    T_ASSERT_EQ(run_wait(run, errp), 1);
    text = core_read_file(errp, &size, &e);
    T_ASSERT(text != NULL);
    int lines = 0;
    for (size_t i = 0; i < size; i++) lines += text[i] == '\n';
    printf("# %s", text);
    T_ASSERT_EQ(lines, 1);
    T_ASSERT_STR_CONTAINS(text, "too open");
    core_free(text);
}

T_TEST(a_healthy_engine_is_served)
{
    setup();
    healthy(&g.main);
}

T_TEST(c01_wrong_key_is_refused_by_both_sides)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    cli_hello(&c, g.wrong, NET_MAJOR);
    // The engine finds the worker's proof wrong...
    T_ASSERT_EQ(cli_worker_reply(&c), CORE_EINVAL);
    // ... and the worker the engine's (sent anyway).
    net_auth_msg a;
    net_hs_proof(&c.hs, &c.st, &a);
    uint8_t buf[64];
    net_writer w = { buf, buf + sizeof buf, false };
    net_auth_write(&w, &a);
    cli_send(&c, NET_AUTH, 0, buf, (size_t)(w.p - buf));
    char text[256];
    cli_expect_error(&c, NET_ERR_AUTH, text, sizeof text);
    T_ASSERT_STR_CONTAINS(text, "wrong key");
    T_ASSERT(cli_closed_within(&c, 3000, NULL));
    cli_close(&c);
    expect_log(&g.main, c.peer, "refused: wrong key", NULL, 0);
    healthy(&g.main);
}

T_TEST(c02_another_major_version_is_answered_with_both_versions)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    cli_hello(&c, g.key, 2);
    char text[256];
    cli_expect_error(&c, NET_ERR_VERSION, text, sizeof text);
    T_ASSERT_STR_CONTAINS(text, "2.0");
    T_ASSERT_STR_CONTAINS(text, "1.0");
    T_ASSERT(cli_closed_within(&c, 3000, NULL));
    cli_close(&c);
    expect_log(&g.main, c.peer, "closed during the handshake: protocol 2.0, this side speaks 1.0", NULL, 0);
    healthy(&g.main);
}

T_TEST(c03_a_truncated_frame_then_close)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    uint8_t b[NET_LENGTH_BYTES + 10], h[NET_HEADER_BYTES];
    net_length_write(b, 100);
    net_header_write(h, NET_HELLO, 0);
    memcpy(b + NET_LENGTH_BYTES, h, 10); // a hello's first 10 bytes of 100
    raw_send(&c, b, sizeof b);
    shutdown(c.fd, SHUT_WR);
    T_ASSERT(cli_closed_within(&c, 3000, NULL));
    cli_close(&c);
    expect_log(&g.main, c.peer, "closed during the handshake: closed by the peer 10 bytes into a frame of 100", NULL, 0);
    healthy(&g.main);
}

static long rss_kb(pid_t pid)
{
    char path[64], line[256];
    snprintf(path, sizeof path, "/proc/%d/status", (int)pid);
    FILE *f = fopen(path, "r");
    long kb = -1;
    while (f && fgets(line, sizeof line, f))
        if (sscanf(line, "VmRSS: %ld", &kb) == 1) break;
    if (f) fclose(f);
    return kb;
}

T_TEST(c04_an_oversized_length_is_closed_without_allocating)
{
    setup();
    long before = rss_kb(g.main.pid);
    cli c;
    cli_open(&c, &g.main);
    uint8_t b[NET_LENGTH_BYTES];
    net_length_write(b, 0xFFFFFFF0u);
    raw_send(&c, b, sizeof b);
    T_ASSERT(cli_closed_within(&c, 3000, NULL));
    cli_close(&c);
    expect_log(&g.main, c.peer, "frame length 4294967280 outside", NULL, 0);
    long after = rss_kb(g.main.pid);
    printf("# worker RSS %ld kB before, %ld kB after\n", before, after);
    T_ASSERT(after - before < 16 * 1024);
    healthy(&g.main);
}

static uint64_t rng_state;
static uint32_t rng(void)
{
    rng_state = rng_state * 6364136223846793005ull + 1442695040888963407ull;
    return (uint32_t)(rng_state >> 33);
}

T_TEST(c05_random_bytes)
{
    setup();
    // Random from the first byte (a wild length), then a valid length with random bytes behind it.
    for (int round = 0; round < 2; round++) {
        rng_state = 0x5eed0000u + (uint64_t)round;
        uint8_t b[4096];
        for (size_t i = 0; i < sizeof b; i++) b[i] = (uint8_t)rng();
        if (round == 1) net_length_write(b, 1000);
        cli c;
        cli_open(&c, &g.main);
        if (!send_all(c.fd, b, sizeof b)) printf("# the worker closed while the bytes went\n");
        T_ASSERT(cli_closed_within(&c, 3000, NULL));
        cli_close(&c);
        expect_log(&g.main, c.peer, round ? "not a Mirage frame" : "frame length", NULL, 0);
    }
    healthy(&g.main);
}

T_TEST(c06_a_silent_peer_is_closed_after_the_handshake_deadline)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    double took = 0;
    // The 2 s deadline is a timer: its upper bound leaves a sanitized daemon
    // on a loaded machine four times the room.
    T_ASSERT(cli_closed_within(&c, g.quick ? 20000 : 6000, &took));
    printf("# closed after %.0f ms\n", took);
    T_ASSERT(took >= 1500 && took <= (g.quick ? 10000 : 4000));
    cli_close(&c);
    expect_log(&g.main, c.peer, "no handshake within 2000 ms", NULL, 0);
    healthy(&g.main);
}

/* Lines of d's log holding what (any peer). */
static int log_count(const daemon_t *d, const char *what)
{
    size_t size = 0;
    int e = 0, n = 0;
    char *text = core_read_file(d->log, &size, &e);
    for (const char *p = text; p && (p = strstr(p, what)); p += strlen(what)) n++;
    core_free(text);
    return n;
}

/* 200 connections at once, none authenticated: none is answered busy
 * (--max-conns counts engines), the handshake pool holds the newest and
 * evicts the oldest, in one line for the whole burst; every one is closed. */
T_TEST(c07_a_connect_storm_is_bounded_by_the_handshake_pool)
{
    setup();
    enum { N = 200 };
    static cli cs[N];
    int lines_before = log_count(&g.main, "evicted:");
    double t0 = now_ms();
    for (int i = 0; i < N; i++) cli_open(&cs[i], &g.main);
    double opened = now_ms() - t0;
    printf("# %d connections opened in %.0f ms\n", N, opened);
    // No connect waited for a SYN to be sent again (1 s): the listen backlog
    // held the burst (where the kernel allows a backlog that long).
    FILE *sm = fopen("/proc/sys/net/core/somaxconn", "r");
    int somaxconn = 0;
    if (sm && fscanf(sm, "%d", &somaxconn) != 1) somaxconn = 0;
    if (sm) fclose(sm);
    if (somaxconn >= 2 * N) T_ASSERT_LE(opened, 900);
    int busy = 0, closed = 0;
    for (int i = 0; i < N; i++) {
        frame f;
        set_timeout(cs[i].fd, 6000);
        int rc = cli_read(&cs[i], &f);
        if (rc == RD_OK) {
            busy += f.h.type == NET_ERROR;
            frame_free(&f);
            rc = cli_closed_within(&cs[i], 6000, NULL) ? RD_EOF : RD_TIMEOUT;
        }
        if (rc == RD_EOF || rc == RD_RESET) closed++;
    }
    printf("# %d connections: %d answered, %d closed in all %.0f ms after the first opened\n", N, busy, closed,
           now_ms() - t0);
    T_ASSERT_EQ(closed, N);
    T_ASSERT_EQ(busy, 0);
    // Each line comes before its close: the log is whole. The newest stayed
    // until their handshake deadline, the rest were evicted, one line for all.
    int timed_out = 0, named = 0;
    for (int i = 0; i < N; i++) {
        char line[1024];
        int n = peer_lines(&g.main, cs[i].peer, line, sizeof line, true);
        T_ASSERT_LE(n, 1);
        timed_out += strstr(line, "refused: no handshake within") != NULL;
        named += strstr(line, "evicted:") != NULL;
        if (n && (i == 0 || i == N - 1)) printf("# log: %s\n", line);
    }
    printf("# %d timed out, %d evicted (%d named)\n", timed_out, N - timed_out, named);
    T_ASSERT_EQ(log_count(&g.main, "evicted:") - lines_before, 1);
    T_ASSERT_EQ(named, 1);
    // The pool's worth, the newest, stayed to their deadline (more, had the
    // daemon been too slow to accept the burst within one).
    T_ASSERT(timed_out >= WRK_HANDSHAKE_POOL && timed_out < N);
    if (opened < 1000 && !g.quick) T_ASSERT_EQ(timed_out, WRK_HANDSHAKE_POOL);
    for (int i = 0; i < N; i++) cli_close(&cs[i]);
    healthy(&g.main);
}

/* --max-conns engines authenticated: the next is answered busy; one gone,
 * the next is served. */
T_TEST(c07b_busy_only_when_the_authenticated_engines_are_at_max_conns)
{
    setup();
    // One whose handshake ends after theirs: refused then, sealed.
    cli late;
    cli_open(&late, &g.main);
    cli_hello(&late, g.key, NET_MAJOR);
    T_ASSERT_EQ(cli_worker_reply(&late), CORE_OK);
    static cli es[MAX_CONNS];
    for (int i = 0; i < MAX_CONNS; i++) {
        cli_open(&es[i], &g.main);
        cli_handshake(&es[i]);
        cli_ping(&es[i]);
    }
    // What the next one is answered, read before anything is asserted, so
    // that a failure leaves no engine to make the later cases busy.
    cli c;
    cli_open(&c, &g.main);
    frame f;
    int rc = cli_read(&c, &f);
    net_text_msg m = { 0 };
    char err[256];
    bool busy = rc == RD_OK && f.h.type == NET_ERROR && !net_text_read(f.p, f.n, &m, err, sizeof err) &&
                m.code == NET_ERR_BUSY;
    if (rc == RD_OK) frame_free(&f);
    bool closed = cli_closed_within(&c, 3000, NULL);
    cli_close(&c);
    cli_auth(&late);
    int late_rc = cli_read(&late, &f); // sealed: read with the stream
    net_text_msg lm = { 0 };
    bool late_busy = late_rc == RD_OK && f.h.type == NET_ERROR && !net_text_read(f.p, f.n, &lm, err, sizeof err) &&
                     lm.code == NET_ERR_BUSY;
    if (late_rc == RD_OK) frame_free(&f);
    cli_close(&late);
    for (int i = 1; i < MAX_CONNS; i++) cli_close(&es[i]);
    printf("# the next one: read %d, error %u: %s\n", rc, m.code, m.text);
    printf("# the one authenticated after them: read %d, error %u: %s\n", late_rc, lm.code, lm.text);
    T_ASSERT(busy);
    T_ASSERT_STR_CONTAINS(m.text, "too many engines");
    T_ASSERT(closed);
    T_ASSERT(late_busy);
    expect_log(&g.main, c.peer, "refused: too many engines", NULL, 0);
    expect_log(&g.main, late.peer, "refused: too many engines", NULL, 0);
    // One gone (the rest closed above): the next is served.
    cli_close(&es[0]);
    char line[4096];
    wait_log(&g.main, es[0].peer, "disconnected", line, sizeof line);
    healthy(&g.main);
}

/* Idle sockets past --max-conns (a peer without the key holding them open)
 * lock no engine out; past the pool, the oldest are evicted (one line) and
 * an engine is still served. On a daemon of its own (the line's rate). */
T_TEST(c13_idle_sockets_do_not_lock_engines_out)
{
    setup();
    spawn_daemon(&g.pool, "pool", NULL);
    enum { IDLE = 2 * MAX_CONNS + 8, MORE = WRK_HANDSHAKE_POOL + 8 };
    _Static_assert(IDLE > 32 && IDLE < WRK_HANDSHAKE_POOL, "more idle sockets than --max-conns, fewer than the pool");
    static cli idle[MORE];
    for (int i = 0; i < IDLE; i++) cli_open(&idle[i], &g.pool);
    double t0 = now_ms();
    healthy(&g.pool);
    printf("# served in %.0f ms beside %d idle sockets (--max-conns %d)\n", now_ms() - t0, IDLE, MAX_CONNS);
    for (int i = 0; i < IDLE; i++) cli_close(&idle[i]);
    // Past the pool: the first ones go, the newest stay.
    for (int i = 0; i < MORE; i++) cli_open(&idle[i], &g.pool);
    for (int i = 0; i < MORE - WRK_HANDSHAKE_POOL; i++) T_ASSERT(cli_closed_within(&idle[i], 3000, NULL));
    char line[1024];
    T_ASSERT_EQ(peer_lines(&g.pool, idle[0].peer, line, sizeof line, true), 1);
    printf("# log: %s\n", line);
    T_ASSERT_STR_CONTAINS(line, "evicted:");
    T_ASSERT_EQ(log_count(&g.pool, "evicted:"), 1);
    healthy(&g.pool);
    for (int i = 0; i < MORE; i++) cli_close(&idle[i]);
}

/* A length that fits a frame but not a handshake's, before the hello: closed
 * at once (not at the handshake's deadline), the reason logged. */
T_TEST(c14_a_long_frame_before_the_handshake_is_closed_at_once)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    uint8_t b[NET_LENGTH_BYTES];
    net_length_write(b, NET_MAX_PLAIN_FRAME + 1);
    raw_send(&c, b, sizeof b);
    double took = 0;
    T_ASSERT(cli_closed_within(&c, 6000, &took));
    printf("# closed after %.0f ms\n", took);
    cli_close(&c);
    char says[160];
    snprintf(says, sizeof says, "closed during the handshake: frame length %u before the handshake ended",
             NET_MAX_PLAIN_FRAME + 1);
    expect_log(&g.main, c.peer, says, NULL, 0);
    healthy(&g.main);
}

/* An engine that asks for large tiles and reads none of the results: the
 * worker stops reading it past its high-water mark, closes it past the cap,
 * and its memory stays within the cap and what tracing holds; the next
 * engine is served. */
T_TEST(c15_an_engine_that_stops_reading_is_paused_then_closed)
{
    setup();
    long before = rss_kb(g.main.pid);
    cli c;
    cli_open(&c, &g.main);
    int small = 64 << 10;
    setsockopt(c.fd, SOL_SOCKET, SO_RCVBUF, &small, sizeof small); // little for the kernel to hold for it
    cli_handshake(&c);
    cli_level(&c, &g.cornell, NULL);
    enum { TILES = 96 }; // about 190 MB of results: more than any cap
    for (uint32_t i = 0; i < TILES; i++) {
        net_tile_request m = { .attempt = i + 1, .epoch = 1, .tile = 0, .deadline_ms = 5000, .req = g.big,
                               .pose_version = 1 };
        memcpy(m.scene, g.cornell.pack.hash, NET_HASH_BYTES);
        uint8_t buf[1024];
        net_writer w = { buf, buf + sizeof buf, false };
        net_tile_request_write(&w, &m, NULL);
        cli_send(&c, NET_TILE_REQUEST, g.big.id, buf, (size_t)(w.p - buf));
    }
    // Read nothing; watch the worker's memory until it has closed us.
    long peak = before;
    char line[4096] = "";
    double t0 = now_ms();
    while (now_ms() - t0 < 60000) {
        long kb = rss_kb(g.main.pid);
        if (kb > peak) peak = kb;
        if (peer_lines(&g.main, c.peer, line, sizeof line, true) && strstr(line, "disconnected")) break;
        core_sleep_ms(5);
    }
    printf("# log: %s\n", line);
    printf("# worker RSS %ld kB before, %ld kB at most (%.1f s)\n", before, peak, (now_ms() - t0) / 1e3);
    const char *paused = strstr(line, "MiB queued for it: its requests wait");
    const char *closed = strstr(line, "disconnected: ");
    T_ASSERT(paused != NULL);
    T_ASSERT(closed != NULL);
    T_ASSERT(paused < closed);
    char cap[64];
    snprintf(cap, sizeof cap, "more than %u MiB", WRK_QUEUE_MAX >> 20);
    // A sanitizer's tracing may be too slow to reach the cap within the
    // 5 s an engine may leave its window shut: then TCP_USER_TIMEOUT (a
    // zero window counts) or the idle check closes it first, also bounded.
    bool slow = g.quick && (strstr(closed, "connection timed out") || strstr(closed, "read none of"));
    if (slow) printf("# closed before the cap (sanitizer build): %s\n", closed);
    else T_ASSERT_STR_CONTAINS(closed, cap);
    // A sanitizer's quarantine (ASan: 256 MiB) and shadow keep freed memory resident.
    long bound_kb = (96 + (g.quick ? 512 : 0)) * 1024L;
    T_ASSERT_LE(peak - before, bound_kb);
    cli_close(&c);
    healthy(&g.main);
}

/* The row of /proc/net/tcp for a connection from local port lport to
 * rport on 127.0.0.1: its timer (tr: 2 is keepalive) and inode. */
static bool tcp_row(int lport, int rport, int *timer, unsigned long *inode)
{
    FILE *f = fopen("/proc/net/tcp", "r");
    char line[512];
    bool found = false;
    while (f && !found && fgets(line, sizeof line, f)) {
        unsigned la, lp, ra, rp, st, tr;
        unsigned long ino;
        if (sscanf(line, " %*d: %x:%x %x:%x %x %*x:%*x %x:%*x %*x %*u %*d %lu", &la, &lp, &ra, &rp, &st, &tr, &ino) == 7 &&
            (int)lp == lport && (int)rp == rport) {
            *timer = (int)tr;
            *inode = ino;
            found = true;
        }
    }
    if (f) fclose(f);
    return found;
}

/* TCP_USER_TIMEOUT of the daemon's socket of that inode (pidfd_getfd), or -1. */
static int user_timeout_of(pid_t pid, unsigned long inode)
{
#if defined(SYS_pidfd_open) && defined(SYS_pidfd_getfd)
    char dir[64], want[64];
    snprintf(dir, sizeof dir, "/proc/%d/fd", (int)pid);
    snprintf(want, sizeof want, "socket:[%lu]", inode);
    DIR *d = opendir(dir);
    int ms = -1;
    for (struct dirent *e; d && ms < 0 && (e = readdir(d));) {
        char p[320], link[64] = "";
        snprintf(p, sizeof p, "%s/%s", dir, e->d_name);
        ssize_t n = readlink(p, link, sizeof link - 1);
        if (n <= 0 || (link[n] = 0, strcmp(link, want))) continue;
        int pfd = (int)syscall(SYS_pidfd_open, pid, 0);
        int fd = pfd >= 0 ? (int)syscall(SYS_pidfd_getfd, pfd, atoi(e->d_name), 0) : -1;
        unsigned v = 0;
        socklen_t len = sizeof v;
        if (fd >= 0 && getsockopt(fd, IPPROTO_TCP, TCP_USER_TIMEOUT, &v, &len) == 0) ms = (int)v;
        else printf("# pidfd_getfd: %s\n", strerror(errno));
        if (fd >= 0) close(fd);
        if (pfd >= 0) close(pfd);
    }
    if (d) closedir(d);
    return ms;
#else
    (void)pid, (void)inode;
    return -1;
#endif
}

/* An authenticated engine that goes silent is closed after WRK_IDLE_MS, not
 * before; the worker's socket has keepalive and TCP_USER_TIMEOUT on. */
T_TEST(c16_a_silent_authenticated_engine_is_closed_after_the_idle_timeout)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    cli_handshake(&c);
    cli_ping(&c);
    double t_ping = now_ms(); // the worker heard the ping a round trip before this
    int myport = atoi(strrchr(c.peer, ':') + 1), timer = -1;
    unsigned long inode = 0;
    // An idle socket with keepalive has that timer armed (the ping's
    // retransmission timer may still be, for a moment).
    for (int i = 0; i < 100 && timer != 2; i++) {
        T_ASSERT(tcp_row(g.main.port, myport, &timer, &inode));
        if (timer != 2) core_sleep_ms(10);
    }
    printf("# the worker's socket: timer %d (2: keepalive), inode %lu\n", timer, inode);
    T_ASSERT_EQ(timer, 2);
    int ms = user_timeout_of(g.main.pid, inode);
    if (geteuid() == 0) T_ASSERT_EQ(ms, WRK_IDLE_MS); // pidfd_getfd needs to be let into the daemon
    else printf("# not root: TCP_USER_TIMEOUT read as %d (-1: not readable)\n", ms);
    T_ASSERT(cli_closed_within(&c, 3 * WRK_IDLE_MS * (g.quick ? 2 : 1), NULL));
    double took = now_ms() - t_ping;
    printf("# closed %.0f ms after its last ping\n", took);
    T_ASSERT(took >= WRK_IDLE_MS - 50);
    cli_close(&c);
    char says[80];
    snprintf(says, sizeof says, "disconnected: nothing heard for %d ms", WRK_IDLE_MS);
    char line[4096];
    T_ASSERT_EQ(wait_log(&g.main, c.peer, says, line, sizeof line), 2); // authenticated, disconnected
    healthy(&g.main);
}

/* mkdir -p-less helpers for the cache case. */
static void make_dir(const char *p, mode_t mode)
{
    if (mkdir(p, mode) || chmod(p, mode)) T_FAIL("mkdir %s: %s", p, strerror(errno));
}

static void write_file(const char *p, const char *text)
{
    FILE *f = fopen(p, "w");
    T_ASSERT(f != NULL);
    fputs(text, f);
    fclose(f);
}

/* The entries of a folder, as "a,b,c" sorted; their count. */
static int entries(const char *dir, char *out, size_t out_size)
{
    char cmd[700];
    snprintf(cmd, sizeof cmd, "ls -A '%s' | paste -sd, -", dir);
    FILE *p = popen(cmd, "r");
    out[0] = 0;
    if (p && !fgets(out, (int)out_size, p)) out[0] = 0;
    if (p) pclose(p);
    out[strcspn(out, "\n")] = 0;
    int n = out[0] ? 1 : 0;
    for (const char *c = out; *c; c++) n += *c == ',';
    return n;
}

static void level_path(const char *cache, const level_t *lv, char *out, size_t out_size)
{
    char hex[2 * NET_HASH_BYTES + 1];
    sodium_bin2hex(hex, sizeof hex, lv->pack.hash, NET_HASH_BYTES);
    snprintf(out, out_size, "%s/%s", cache, hex);
}

/* A cache folder others may write in, or another user's, is refused at
 * start; a link planted at <cache>/<hash> is left alone (the level loaded
 * elsewhere, nothing written or removed through it), and neither it nor a
 * link planted inside a level's folder is followed by eviction. */
T_TEST(c17_the_cache_folder_is_the_workers_own)
{
    setup();
    char open_dir[600], err_path[600], line[1024];
    snprintf(open_dir, sizeof open_dir, "%s/cache-open", g.dir);
    snprintf(err_path, sizeof err_path, "%s/cache.err", g.dir);
    make_dir(open_dir, 0777);
    const char *run[] = { g.bin, "--listen", "127.0.0.1:0", "--key-file", g.key_path, "--cache-dir", open_dir, NULL };
    T_ASSERT_EQ(run_wait(run, err_path), 1);
    one_line(err_path, line, sizeof line);
    T_ASSERT_STR_CONTAINS(line, open_dir);
    T_ASSERT_STR_CONTAINS(line, "group or others");
    if (geteuid() == 0) {
        T_ASSERT_EQ(chmod(open_dir, 0700), 0);
        T_ASSERT_EQ(chown(open_dir, 65534, 65534), 0);
        T_ASSERT_EQ(run_wait(run, err_path), 1);
        one_line(err_path, line, sizeof line);
        T_ASSERT_STR_CONTAINS(line, "owned by uid 65534");
    } else {
        printf("# not root: a folder of another uid cannot be made here; the mode case above is checked\n");
    }

    char cache[600], victim[600], victim2[600], p[700];
    snprintf(cache, sizeof cache, "%s/cache", g.dir);
    snprintf(victim, sizeof victim, "%s/victim", g.dir);
    snprintf(victim2, sizeof victim2, "%s/victim2", g.dir);
    make_dir(cache, 0700);
    make_dir(victim, 0755);
    make_dir(victim2, 0755);
    snprintf(p, sizeof p, "%s/keep", victim);
    write_file(p, "mine\n");
    snprintf(p, sizeof p, "%s/keep2", victim2);
    write_file(p, "mine too\n");
    char planted[700];
    level_path(cache, &g.cornell, planted, sizeof planted);
    T_ASSERT_EQ(symlink(victim, planted), 0);
    spawn_daemon(&g.cache, "cache", (const char *[]){ "--cache-dir", cache, "--cache-mb", "1", NULL });

    // The box: sent (the link is not a level held), loaded elsewhere, served.
    cli c;
    cli_open(&c, &g.cache);
    cli_handshake(&c);
    bool sent = false;
    cli_level(&c, &g.cornell, &sent);
    T_ASSERT(sent);
    cli_tile(&c);
    cli_close(&c);
    T_ASSERT_EQ(log_count(&g.cache, "is not a folder of this worker's own"), 1);
    char list[512];
    T_ASSERT_EQ(entries(victim, list, sizeof list), 1);
    T_ASSERT_STR_CONTAINS(list, "keep");
    struct stat sb;
    T_ASSERT_EQ(lstat(planted, &sb), 0);
    T_ASSERT(S_ISLNK(sb.st_mode));

    // A second level, held in a folder of the worker's own; a link planted in it.
    cli_open(&c, &g.cache);
    cli_handshake(&c);
    cli_level(&c, &g.good, NULL);
    cli_close(&c);
    char held[700], inside[800];
    level_path(cache, &g.good, held, sizeof held);
    T_ASSERT_EQ(lstat(held, &sb), 0);
    T_ASSERT(S_ISDIR(sb.st_mode));
    snprintf(inside, sizeof inside, "%s/evil", held);
    T_ASSERT_EQ(symlink(victim2, inside), 0);

    // A pack as large as the cache evicts both (it is no level: refused after).
    level_t junk = { 0 };
    junk.pack.size = 1u << 20;
    junk.pack.bytes = malloc(junk.pack.size);
    for (size_t i = 0; i < junk.pack.size; i++) junk.pack.bytes[i] = (uint8_t)rng();
    net_pack_hash(junk.pack.bytes, junk.pack.size, junk.pack.hash);
    scn_scene fake = { .content_hash = 1 };
    junk.s = &fake;
    cli_open(&c, &g.cache);
    cli_handshake(&c);
    cli_scene_have(&c, &junk);
    frame f;
    cli_expect(&c, NET_SCENE_NEED, &f);
    frame_free(&f);
    cli_chunks(&c, &junk, 0, chunk_count(&junk));
    char text[256];
    cli_expect_error(&c, NET_ERR_SCENE, text, sizeof text);
    cli_close(&c);
    free(junk.pack.bytes);
    T_ASSERT_EQ(log_count(&g.cache, "dropped from the cache"), 2);
    T_ASSERT(lstat(held, &sb) != 0); // the held level's folder is gone, and only it
    T_ASSERT_EQ(entries(victim2, list, sizeof list), 1);
    T_ASSERT_STR_CONTAINS(list, "keep2");
    T_ASSERT_EQ(entries(victim, list, sizeof list), 1);
    T_ASSERT_EQ(lstat(planted, &sb), 0);
    T_ASSERT(S_ISLNK(sb.st_mode));
    healthy(&g.cache);
    T_ASSERT_EQ(entries(victim, list, sizeof list), 1);
}

/* A key file of another user (but root) is refused, though its mode is 0600. */
T_TEST(c18_a_key_owned_by_another_user_is_refused)
{
    setup();
    char path[600], err_path[600], line[1024];
    snprintf(path, sizeof path, "%s/other.key", g.dir);
    snprintf(err_path, sizeof err_path, "%s/other.err", g.dir);
    char errbuf[512];
    T_ASSERT_EQ(net_key_new(path, errbuf, sizeof errbuf), CORE_OK);
    if (geteuid() != 0) {
        printf("# not root: no file of another uid can be made here; checked that one's own 0600 key is read\n");
        uint8_t k[NET_KEY_BYTES];
        T_ASSERT_EQ(net_key_read(path, k, errbuf, sizeof errbuf), CORE_OK);
        return;
    }
    T_ASSERT_EQ(chown(path, 65534, 65534), 0);
    const char *run[] = { g.bin, "--listen", "127.0.0.1:0", "--key-file", path, NULL };
    T_ASSERT_EQ(run_wait(run, err_path), 1);
    one_line(err_path, line, sizeof line);
    T_ASSERT_STR_CONTAINS(line, "owned by uid 65534");
    // Root's own key (the one the daemons here run with) is accepted.
    struct stat sb;
    T_ASSERT_EQ(stat(g.key_path, &sb), 0);
    T_ASSERT_EQ(sb.st_uid, 0);
    daemon_alive(&g.main);
}

/* An engine of another kernel is refused once it is authenticated, sealed:
 * the refusal is the worker's word, which the engine may take for good. */
T_TEST(c19_another_kernel_is_refused_after_authentication)
{
    setup();
    net_kernel other = g.kernel;
    other.trace_version ^= 1;
    g.hello_kernel = &other;
    cli c;
    cli_open(&c, &g.main);
    cli_hello(&c, g.key, NET_MAJOR);
    g.hello_kernel = NULL;
    T_ASSERT_EQ(cli_worker_reply(&c), CORE_OK);
    cli_auth(&c);
    char text[256];
    cli_expect_error(&c, NET_ERR_KERNEL, text, sizeof text); // sealed: read with the stream
    T_ASSERT_STR_CONTAINS(text, "kernels differ");
    T_ASSERT(cli_closed_within(&c, 3000, NULL));
    cli_close(&c);
    expect_log(&g.main, c.peer, "refused: kernels differ", NULL, 0);
    healthy(&g.main);
}

T_TEST(c08_a_replayed_handshake_is_refused)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    c.recording = true;
    cli_handshake(&c);
    c.recording = false;
    cli_ping(&c);
    uint8_t *rec = c.rec;
    size_t rec_len = c.rec_len;
    c.rec = NULL;
    cli_close(&c);

    cli r;
    cli_open(&r, &g.main);
    raw_send(&r, rec, rec_len);
    free(rec);
    // A fresh hello and proof from the worker, and the recorded proof fails.
    frame f;
    cli_expect(&r, NET_HELLO, &f);
    frame_free(&f);
    cli_expect(&r, NET_AUTH, &f);
    frame_free(&f);
    char text[256];
    cli_expect_error(&r, NET_ERR_AUTH, text, sizeof text);
    T_ASSERT(cli_closed_within(&r, 3000, NULL));
    cli_close(&r);
    expect_log(&g.main, r.peer, "refused: wrong key", NULL, 0);
    healthy(&g.main);
}

T_TEST(c09_a_reflected_proof_is_refused)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    cli_hello(&c, g.key, NET_MAJOR);
    T_ASSERT_EQ(cli_worker_reply(&c), CORE_OK);
    raw_send(&c, c.worker_auth, c.worker_auth_len); // the worker's own proof, back at it
    char text[256];
    cli_expect_error(&c, NET_ERR_AUTH, text, sizeof text);
    T_ASSERT(cli_closed_within(&c, 3000, NULL));
    cli_close(&c);
    expect_log(&g.main, c.peer, "refused: wrong key", NULL, 0);
    healthy(&g.main);
}

T_TEST(c10_an_engine_gone_mid_level)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    cli_handshake(&c);
    cli_scene_have(&c, &g.funhouse);
    frame f;
    cli_expect(&c, NET_SCENE_NEED, &f);
    frame_free(&f);
    size_t n = chunk_count(&g.funhouse);
    T_ASSERT(n >= 4);
    cli_chunks(&c, &g.funhouse, 0, n / 2);
    cli_close(&c);
    char line[4096];
    T_ASSERT_EQ(wait_log(&g.main, c.peer, "disconnected", line, sizeof line), 2); // authenticated, disconnected
    char says[128];
    snprintf(says, sizeof says, "dropped: %.2f of %.2f MB received", (double)(n / 2 * NET_CHUNK_BYTES) / 1e6,
             (double)g.funhouse.pack.size / 1e6);
    T_ASSERT_STR_CONTAINS(line, says);
    printf("# log: %s\n", line);
    // Half a level is not a level: the next engine is asked for all of it.
    cli e;
    cli_open(&e, &g.main);
    cli_handshake(&e);
    cli_scene_have(&e, &g.funhouse);
    cli_expect(&e, NET_SCENE_NEED, &f);
    frame_free(&f);
    cli_close(&e);
    healthy(&g.main);
}

T_TEST(c11_a_level_larger_than_the_cache)
{
    setup();
    spawn_daemon(&g.small, "small", (const char *[]){ "--cache-mb", "1", NULL });
    cli c;
    cli_open(&c, &g.small);
    cli_handshake(&c);
    cli_scene_have(&c, &g.funhouse);
    char text[256];
    cli_expect_error(&c, NET_ERR_SCENE, text, sizeof text);
    T_ASSERT_STR_CONTAINS(text, "larger than the worker's cache");
    cli_ping(&c); // still usable
    net_scene_have empty = { .content_hash = 1 };
    uint8_t buf[64];
    net_writer w = { buf, buf + sizeof buf, false };
    net_scene_have_write(&w, &empty);
    cli_send(&c, NET_SCENE_HAVE, 0, buf, (size_t)(w.p - buf));
    cli_expect_error(&c, NET_ERR_SCENE, text, sizeof text);
    T_ASSERT_STR_CONTAINS(text, "an empty pack");
    cli_ping(&c);
    cli_level(&c, &g.cornell, NULL);
    cli_close(&c);
    char line[4096];
    wait_log(&g.small, c.peer, "disconnected", line, sizeof line);
    printf("# log: %s\n", line);
    T_ASSERT_STR_CONTAINS(line, "larger than the cache (1 MB)");
    healthy(&g.small);
}

/* After the handshake: a frame that does not authenticate, and one that
 * does but is malformed. */
T_TEST(c12_a_forged_and_a_malformed_frame_after_the_handshake)
{
    setup();
    cli c;
    cli_open(&c, &g.main);
    cli_handshake(&c);
    uint8_t f[NET_LENGTH_BYTES + NET_HEADER_BYTES + NET_STREAM_ABYTES], h[NET_HEADER_BYTES];
    net_length_write(f, NET_HEADER_BYTES + NET_STREAM_ABYTES);
    net_header_write(h, NET_PING, 1);
    net_stream_seal(&c.st, h, sizeof h, f + NET_LENGTH_BYTES);
    f[NET_LENGTH_BYTES + 5] ^= 1; // one bit on the way
    raw_send(&c, f, sizeof f);
    T_ASSERT(cli_closed_within(&c, 3000, NULL));
    cli_close(&c);
    char line[4096];
    T_ASSERT_EQ(wait_log(&g.main, c.peer, "disconnected: a frame that does not authenticate", line, sizeof line), 2);
    printf("# log: %s\n", line);

    cli_open(&c, &g.main);
    cli_handshake(&c);
    uint8_t short_have[8] = { 0 };
    cli_send(&c, NET_SCENE_HAVE, 0, short_have, sizeof short_have);
    char text[256];
    cli_expect_error(&c, NET_ERR_PROTOCOL, text, sizeof text);
    T_ASSERT_STR_CONTAINS(text, "scene-have");
    T_ASSERT(cli_closed_within(&c, 3000, NULL));
    cli_close(&c);
    T_ASSERT_EQ(wait_log(&g.main, c.peer, "refused: scene-have", line, sizeof line), 2); // authenticated, refused
    printf("# log: %s\n", line);
    healthy(&g.main);
}

T_TEST(handshake_time_over_20)
{
    setup();
    double sum = 0;
    for (int i = 0; i < 20; i++) {
        cli c;
        double t0 = now_ms();
        cli_open(&c, &g.main);
        cli_handshake(&c);
        cli_ping(&c); // the worker answers only an engine it authenticated
        sum += now_ms() - t0;
        cli_close(&c);
    }
    printf("# handshake %.1f ms\n", sum / 20);
    healthy(&g.main);
}

static void stop(daemon_t *d)
{
    if (d->pid <= 0) return;
    daemon_alive(d);
    kill(d->pid, SIGTERM);
    int status = 0;
    double t0 = now_ms();
    pid_t r = 0;
    while ((r = waitpid(d->pid, &status, WNOHANG)) == 0 && now_ms() - t0 < 10000) core_sleep_ms(10);
    if (r == 0) {
        kill(d->pid, SIGKILL);
        waitpid(d->pid, &status, 0);
        d->pid = 0;
        T_FAIL("the daemon did not stop within 10 s of SIGTERM");
    }
    d->pid = 0;
    T_ASSERT(WIFEXITED(status));
    T_ASSERT_EQ(WEXITSTATUS(status), 0);
}

T_TEST(the_daemons_stop_cleanly_on_sigterm)
{
    setup();
    stop(&g.small);
    stop(&g.pool);
    stop(&g.cache);
    stop(&g.main);
    // Their scratch folders are gone with them.
    char cmd[600];
    snprintf(cmd, sizeof cmd, "ls -d %s/mirage-worker-* >/dev/null 2>&1", g.dir);
    T_ASSERT(system(cmd) != 0);
}

int main(int argc, char **argv)
{
    int rc = t_main(argc, argv);
    // A failed case, or one run alone, may leave a daemon: it goes with the test.
    daemon_t *ds[] = { &g.small, &g.main, &g.pool, &g.cache };
    for (int i = 0; i < 4; i++)
        if (ds[i]->pid > 0) {
            kill(ds[i]->pid, SIGKILL);
            waitpid(ds[i]->pid, NULL, 0);
        }
    // The folder (keys, logs) is kept after a failure, or when asked.
    if (g.dir[0] && (rc || getenv("MIRAGE_TEST_KEEP"))) {
        printf("# kept %s\n", g.dir);
    } else if (g.dir[0]) {
        char cmd[600];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", g.dir);
        if (system(cmd)) printf("# could not remove %s\n", g.dir);
    }
    return rc;
}
