/* wrk: the worker daemon (see wrk.h). */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <threads.h>
#include <unistd.h>

#include <uv.h>

#include "core.h"
#include "lvl.h"
#include "net_auth.h"
#include "net_conn.h"
#include "net_kernel.h"
#include "net_pack.h"
#include "ray.h"
#include "wrk.h"

#define ISA_COUNT RAY_ISA_COUNT

static int isa_index(const char *isa)
{
    for (int i = 0; i < ISA_COUNT; i++)
        if (!strcmp(isa, ray_isa_name(i))) return i;
    return -1;
}

static void say(const char *fmt, ...) __attribute__((format(printf, 1, 2)));
static void say(const char *fmt, ...)
{
    char line[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    fprintf(stderr, "mirage-worker: %s\n", line);
}

/* MIRAGE_WORKER_FAULT (tests only): "garbage" damages every result's blob
 * (its framing intact), "wrong" traces from an eye a millimetre off (every
 * result well-formed and wrong), "mute" stops answering anything after
 * the handshake, "kernel" offers a kernel fingerprint of another tracing
 * code version (the engine finds it once the worker is authenticated). */
static const char *fault(void)
{
    const char *f = getenv("MIRAGE_WORKER_FAULT");
    return f ? f : "";
}

/* ---- levels --------------------------------------------------------------------------- */
typedef enum level_state { LEVEL_LOADING, LEVEL_READY, LEVEL_FAILED } level_state;

/* One ISA's ray world of a level; traced by several threads at one pose. */
typedef struct level_world {
    ray_world *rays;
    scn_pose pose;
    uint32_t users;               /* threads tracing in it now */
} level_world;

typedef struct level {
    uint8_t hash[NET_HASH_BYTES];
    char tag[13];                 /* the hash's first bytes, for logs */
    uint64_t bytes;               /* its pack's size: what the cache counts */
    level_state state;
    char error[256];
    scn_scene *scene;
    uint32_t *tri_portal;
    level_world worlds[ISA_COUNT];
    uint32_t isa_mask;            /* worlds that exist */
    uint32_t isa_building;        /* worlds being built */
    uint32_t refs;                /* connections and jobs using it */
    uint64_t used;                /* last use (a counter) */
    char dir[PATH_MAX];           /* its files (cache dir, or the private folder), or "" */
    bool scratch;                 /* dir is in the private folder: removed once loaded */
    struct level *next;
} level;

/* ---- connections ------------------------------------------------------------------------ */
typedef enum conn_state { CONN_HELLO, CONN_AUTH, CONN_READY } conn_state;

typedef struct job job;

typedef struct conn {
    net_conn net;
    struct wrk *w;
    uint64_t id;
    conn_state state;
    net_handshake hs;
    uv_timer_t timer;             /* the handshake's deadline, then the idle check */
    bool timer_closed, net_closed;
    bool refused;                 /* refuse() logged why it closes (or an eviction's line did) */
    bool paused_logged;           /* its first pause for a full queue was logged */
    char name[64];                /* the engine's program, from its hello */
    int isa;                      /* the ISA it asked for (-1: one not run here) */
    net_kernel engine_kernel;     /* its hello's, compared once it is authenticated */
    net_kernel kernel;            /* the one this worker offered it */
    /* a level being received */
    uint8_t *incoming;
    uint8_t in_hash[NET_HASH_BYTES];
    uint64_t in_bytes, in_got, in_content;
    double in_started;
    level *scene;                 /* the level its tiles are for (one at a time) */
    uint64_t scene_content;
    uint32_t queued;              /* its jobs waiting or being traced */
    uint64_t tiles;
    struct conn *next;
} conn;

struct job {
    uint64_t conn_id, id, epoch;
    uint32_t attempt, tile;
    vob_request req;
    level *lv;
    int isa;
    double pose_time;
    uint64_t pose_version;
    float *matrices;
    /* the answer */
    uint8_t *payload;             /* a TILE_RESULT's payload, or NULL with error set; a PONG's */
    size_t payload_len;
    char error[200];
    uint64_t rays, due_ns;
    bool pong;                    /* not a tile: a PONG held back by --delay-ms with the results */
    job *next;
};

/* A connection's queue in the pool (it outlives the connection while its
 * jobs are traced). */
typedef struct queue {
    uint64_t conn_id;
    job *head, *tail;
    uint32_t count;
    bool dead;
    struct queue *next;
} queue;

typedef struct wrk {
    const wrk_desc *d;
    uv_loop_t loop;
    uv_tcp_t server;
    uv_signal_t sigterm, sigint, sigusr1, sigusr2;
    uv_async_t wake;
    uv_timer_t summary, delay;
    uint8_t key[NET_KEY_BYTES];
    conn *conns;
    uint32_t conn_count;
    uint64_t next_conn;
    level *levels;
    uint64_t use_clock;
    net_kernel kernels[ISA_COUNT];
    uint32_t kernel_mask;
    bool stopping;
    char tmp_root[PATH_MAX];      /* the private folder (mkdtemp): levels without a cache folder of their own */
    uint64_t evict_logged_ns;     /* the last line about the handshake pool (0: none yet) */
    uint64_t evicted;             /* evictions since that line */

    /* the pool: under mtx */
    mtx_t mtx;
    cnd_t cnd;
    queue *queues, *cursor;
    job *done_head, *done_tail;
    bool pool_stop;
    thrd_t *threads;
    uint32_t thread_count;
    uint64_t rays_total, tiles_total;
    atomic_uint pace_div;         /* --pace over this: 4 more at each SIGUSR1, 1 again at SIGUSR2 */
    /* the loop's own */
    job *delayed_head, *delayed_tail;
    uint64_t summary_tiles, summary_rays;
    double summary_time;
    uint32_t summary_conns;
} wrk;

/* ---- the pool ---------------------------------------------------------------------------- */
static void job_free(job *j)
{
    if (!j) return;
    core_free(j->matrices);
    core_free(j->payload);
    core_free(j);
}

/* The next job a thread may trace (caller holds mtx): connections in turn,
 * a job whose world is at another pose waiting until that world is free. */
static job *take_job(wrk *w, level_world **out_world)
{
    queue *start = w->cursor ? w->cursor : w->queues;
    if (!start) return NULL;
    queue *q = start;
    do {
        if (q->head) {
            job *j = q->head;
            level_world *lw = &j->lv->worlds[j->isa];
            if (lw->users == 0 || lw->pose.version == j->pose_version) {
                q->head = j->next;
                if (!q->head) q->tail = NULL;
                q->count--;
                lw->users++;
                if (lw->pose.version != j->pose_version) {
                    memcpy(lw->pose.matrix, j->matrices, sizeof(float) * 16 * lw->pose.mover_count);
                    lw->pose.version = j->pose_version;
                    lw->pose.time = j->pose_time;
                    ray_world_set_pose(lw->rays, &lw->pose);
                }
                w->cursor = q->next ? q->next : w->queues;
                *out_world = lw;
                return j;
            }
        }
        q = q->next ? q->next : w->queues;
    } while (q != start);
    return NULL;
}

/* With --pace, the instant `rays` begun at t0 may be done: each thread
 * keeps its share of the rate on a clock of its own (*paced), which runs on
 * from the last tile's end while the thread has been busy since, so that a
 * sleep's overshoot is made up by the next tile rather than lost. */
static uint64_t pace_until(const wrk *w, uint64_t rays, uint64_t t0, uint64_t *paced)
{
    uint64_t start = t0 < *paced + 2000000 ? *paced : t0; // busy on, or idle in between (no credit)
    double pace = w->d->pace / atomic_load(&w->pace_div);
    *paced = start + (uint64_t)((double)rays / (pace / w->thread_count) * 1e9);
    return *paced;
}

static void trace_job(wrk *w, job *j, level_world *lw, uint64_t *paced)
{
    level *lv = j->lv;
    vob_ctx c = { .scene = lv->scene, .rays = lw->rays, .pose = &lw->pose, .tri_portal = lv->tri_portal };
    uint64_t t0 = core_time_ns();
    vob_tile t;
    vob_request req = j->req;
    if (!strcmp(fault(), "wrong")) req.eye[0] += 1e-3f; // well-formed, and wrong
    vob_trace_tile(&c, &req, j->tile, &t);
    size_t n = vob_tile_blob_size(&t);
    if (n + 64 > NET_MAX_FRAME) {
        snprintf(j->error, sizeof j->error, "tile %u: its result (%zu bytes) is larger than a frame", j->tile, n);
    } else {
        uint8_t *blob = core_malloc(n);
        vob_tile_write(&t, blob);
        net_tile_result m = { .attempt = j->attempt, .tile = j->tile, .rays = t.rays, .blob = blob, .len = (uint32_t)n };
        j->payload = core_malloc(20 + n);
        net_writer wr = { j->payload, j->payload + 20 + n, false };
        net_tile_result_write(&wr, &m);
        CORE_ASSERT(!wr.failed);
        j->payload_len = (size_t)(wr.p - j->payload);
        core_free(blob);
    }
    j->rays = t.rays;
    vob_tile_release(&t);
    if (w->d->pace > 0) core_sleep_until_ns(pace_until(w, j->rays, t0, paced));
}

/* SIGTERM, SIGINT, SIGUSR1 and SIGUSR2 are the loop thread's: every other
 * thread blocks them (the tracing threads, the libuv pool thread that
 * loads a level, and Embree's threads, which inherit the mask of the
 * thread that starts them: the loop thread blocks them too while it traces
 * the test tile, the first Embree device it makes), so that the kernel always delivers them where
 * libuv's handler answers at once. Under ThreadSanitizer a signal that
 * lands on a thread waiting inside an uninstrumented library (a TBB worker
 * asleep in a futex of its own) is only handled when that thread next calls
 * an intercepted function: a SIGTERM went unanswered for 20 s and more
 * (tests/test_net_faults.py's SIGSTOP case, build-tsan/). Returns the mask
 * it replaced (old may be NULL). */
static void leave_signals_to_the_loop(sigset_t *old)
{
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGUSR1);
    sigaddset(&set, SIGUSR2);
    pthread_sigmask(SIG_BLOCK, &set, old);
}

static int pool_thread(void *arg)
{
    wrk *w = arg;
    ray_thread_init();
    leave_signals_to_the_loop(NULL);
    uint64_t paced = 0; // --pace: this thread's clock (pace_until)
    mtx_lock(&w->mtx);
    while (!w->pool_stop) {
        level_world *lw = NULL;
        job *j = take_job(w, &lw);
        if (!j) {
            cnd_wait(&w->cnd, &w->mtx);
            continue;
        }
        mtx_unlock(&w->mtx);
        trace_job(w, j, lw, &paced);
        mtx_lock(&w->mtx);
        lw->users--;
        w->rays_total += j->rays;
        w->tiles_total++;
        j->next = NULL;
        if (w->done_tail) w->done_tail->next = j;
        else w->done_head = j;
        w->done_tail = j;
        cnd_broadcast(&w->cnd);
        uv_async_send(&w->wake);
    }
    mtx_unlock(&w->mtx);
    return 0;
}

static queue *queue_of(wrk *w, uint64_t conn_id)
{
    for (queue *q = w->queues; q; q = q->next)
        if (q->conn_id == conn_id) return q;
    return NULL;
}

/* ---- levels ------------------------------------------------------------------------------ */
static level *find_level(wrk *w, const uint8_t hash[NET_HASH_BYTES])
{
    for (level *l = w->levels; l; l = l->next)
        if (!memcmp(l->hash, hash, NET_HASH_BYTES)) return l;
    return NULL;
}

/* Removes name (in the folder parent) and everything in it, following no
 * symbolic link at any depth: a folder is only opened O_NOFOLLOW, and a
 * link is unlinked itself, never what it points at. Returns whether name
 * is gone. */
static bool remove_at(int parent, const char *name, int depth)
{
    int fd = openat(parent, name, O_RDONLY | O_DIRECTORY | O_NOFOLLOW | O_CLOEXEC);
    if (fd < 0) return unlinkat(parent, name, 0) == 0 || errno == ENOENT; // a file or a link
    DIR *d = depth < 64 ? fdopendir(fd) : NULL;
    if (!d) {
        close(fd);
        return false;
    }
    // Entries removed while the folder is read may hide others: read it
    // again while a pass removed anything.
    for (bool removed = true; removed;) {
        removed = false;
        rewinddir(d);
        for (struct dirent *e; (e = readdir(d));)
            if (strcmp(e->d_name, ".") && strcmp(e->d_name, "..")) removed |= remove_at(fd, e->d_name, depth + 1);
    }
    closedir(d);
    return unlinkat(parent, name, AT_REMOVEDIR) == 0;
}

static void remove_tree(const char *dir) { remove_at(AT_FDCWD, dir, 0); }

static void level_free(level *l)
{
    for (int i = 0; i < ISA_COUNT; i++)
        if (l->isa_mask & (1u << i)) {
            scn_pose_deinit(&l->worlds[i].pose);
            ray_world_destroy(l->worlds[i].rays);
        }
    core_free(l->tri_portal);
    scn_destroy(l->scene);
    core_free(l);
}

static uint64_t cache_bytes(const wrk *w) { return (uint64_t)w->d->cache_mb << 20; }

/* Forgets the least recently used levels nobody uses until `need` more bytes fit. */
static void make_room(wrk *w, uint64_t need)
{
    for (;;) {
        uint64_t held = 0;
        level *lru = NULL;
        for (level *l = w->levels; l; l = l->next) {
            held += l->bytes;
            if (l->refs == 0 && l->state != LEVEL_LOADING && (!lru || l->used < lru->used)) lru = l;
        }
        if (held + need <= cache_bytes(w) || !lru) return;
        say("level %s dropped from the cache (%.1f MB, least recently used)", lru->tag, (double)lru->bytes / 1e6);
        for (level **p = &w->levels; *p; p = &(*p)->next)
            if (*p == lru) {
                *p = lru->next;
                break;
            }
        if (lru->dir[0]) remove_tree(lru->dir);
        level_free(lru);
    }
}

typedef struct load_work {
    uv_work_t req;
    wrk *w;
    level *lv;
    uint8_t *pack;                /* NULL: load from lv->dir */
    uint64_t content;
    int isa;
    char error[512];
    bool dir_not_ours;            /* its folder could not be made: whatever is there is left alone */
} load_work;

static void send_ready(wrk *w, level *lv);

/* A thread of libuv's pool: the pack checked and unpacked, the level
 * loaded, a world built at the ISA asked. Nothing of the loop is touched. */
static void load_level(uv_work_t *req)
{
    load_work *lw = req->data;
    level *lv = lw->lv;
    char json[PATH_MAX] = "", err[512];
    leave_signals_to_the_loop(NULL);
    if (lw->pack) {
        uint8_t h[NET_HASH_BYTES];
        net_pack_hash(lw->pack, lv->bytes, h);
        if (memcmp(h, lv->hash, NET_HASH_BYTES)) {
            snprintf(lw->error, sizeof lw->error, "the level received does not hash to its name");
            return;
        }
        // A folder of its own: an entry already there (planted since it was
        // looked at) is not taken over.
        if (mkdir(lv->dir, 0700)) {
            snprintf(lw->error, sizeof lw->error, "%.300s: cannot make the level's folder: %s", lv->dir, strerror(errno));
            lw->dir_not_ours = true;
            return;
        }
        if (net_pack_unpack(lw->pack, lv->bytes, lv->dir, json, sizeof json, err, sizeof err)) {
            snprintf(lw->error, sizeof lw->error, "%s", err);
            return;
        }
        char mark[PATH_MAX + 16];
        snprintf(mark, sizeof mark, "%s/.json", lv->dir);
        FILE *f = fopen(mark, "w");
        if (f) {
            fprintf(f, "%s\n", json + strlen(lv->dir) + 1);
            fclose(f);
        }
    } else if (!lv->scene) {
        char mark[PATH_MAX + 16], rel[PATH_MAX - 80] = "";
        snprintf(mark, sizeof mark, "%s/.json", lv->dir);
        FILE *f = fopen(mark, "r");
        if (!f || !fgets(rel, sizeof rel, f)) {
            if (f) fclose(f);
            snprintf(lw->error, sizeof lw->error, "%.300s: not a complete level", lv->dir);
            return;
        }
        fclose(f);
        rel[strcspn(rel, "\n")] = 0;
        if ((size_t)snprintf(json, sizeof json, "%.3000s/%.1000s", lv->dir, rel) >= sizeof json) json[0] = 0;
    }
    if (!lv->scene) {
        scn_scene *s = NULL;
        if (lvl_load(json, &s, err, sizeof err)) {
            snprintf(lw->error, sizeof lw->error, "%s", err);
            return;
        }
        if (s->content_hash != lw->content) {
            snprintf(lw->error, sizeof lw->error, "the level loads as content %016llx, the engine's is %016llx",
                     (unsigned long long)s->content_hash, (unsigned long long)lw->content);
            scn_destroy(s);
            return;
        }
        lv->scene = s;
        lv->tri_portal = vob_tri_portals(s);
    }
    level_world *world = &lv->worlds[lw->isa];
    if (ray_world_create_isa(lv->scene, 1, ray_isa_name(lw->isa), &world->rays, err, sizeof err)) {
        snprintf(lw->error, sizeof lw->error, "%s", err);
        return;
    }
    scn_pose_init(&world->pose, lv->scene);
    world->pose.version = 0; // the first job poses it
}

static void start_load(wrk *w, level *lv, uint8_t *pack, uint64_t content, int isa);

static conn *conn_by_id(wrk *w, uint64_t id)
{
    for (conn *c = w->conns; c; c = c->next)
        if (c->id == id) return c;
    return NULL;
}

static void after_load(uv_work_t *req, int status)
{
    load_work *lw = req->data;
    wrk *w = lw->w;
    level *lv = lw->lv;
    lv->isa_building &= ~(1u << lw->isa);
    lv->refs--;
    core_free(lw->pack);
    bool failed = status != 0 || lw->error[0];
    if (failed && !lw->error[0]) snprintf(lw->error, sizeof lw->error, "loading cancelled");
    if (lw->dir_not_ours) lv->dir[0] = 0;
    if (!failed) {
        lv->isa_mask |= 1u << lw->isa;
        if (lv->state == LEVEL_LOADING) {
            lv->state = LEVEL_READY;
            say("level %s (%s) loaded: %u triangles, %u portals", lv->tag, lv->scene->name, lv->scene->tri_count,
                lv->scene->portal_count);
            // Without a cache folder of its own the level lives in memory only.
            if (lv->scratch && lv->dir[0]) {
                remove_tree(lv->dir);
                lv->dir[0] = 0;
            }
        }
        send_ready(w, lv);
    } else {
        say("level %s cannot be used: %s", lv->tag, lw->error);
        for (conn *c = w->conns; c; c = c->next)
            if (c->scene == lv) {
                net_conn_send_text(&c->net, NET_ERROR, NET_ERR_SCENE, "level %s: %s", lv->tag, lw->error);
                c->scene = NULL;
                lv->refs--;
            }
        if (lv->state == LEVEL_LOADING) {
            lv->state = LEVEL_FAILED;
            if (lv->dir[0]) remove_tree(lv->dir);
            lv->dir[0] = 0;
        }
        if (lv->refs == 0 && lv->state == LEVEL_FAILED) {
            for (level **p = &w->levels; *p; p = &(*p)->next)
                if (*p == lv) {
                    *p = lv->next;
                    break;
                }
            level_free(lv);
        }
    }
    core_free(lw);
}

static void start_load(wrk *w, level *lv, uint8_t *pack, uint64_t content, int isa)
{
    load_work *lw = core_calloc(1, sizeof *lw);
    lw->req.data = lw;
    lw->w = w;
    lw->lv = lv;
    lw->pack = pack;
    lw->content = content;
    lw->isa = isa;
    lv->isa_building |= 1u << isa;
    lv->refs++;
    uv_queue_work(&w->loop, &lw->req, load_level, after_load);
}

/* Every connection waiting for lv at an ISA it now holds hears READY; one
 * at an ISA it lacks gets that world built. */
static void send_ready(wrk *w, level *lv)
{
    for (conn *c = w->conns; c; c = c->next) {
        if (c->scene != lv || c->state != CONN_READY) continue;
        if (lv->isa_mask & (1u << c->isa)) {
            if (c->scene_content) {
                net_scene_ref m;
                memcpy(m.hash, lv->hash, NET_HASH_BYTES);
                uint8_t buf[NET_HASH_BYTES];
                net_writer wr = { buf, buf + sizeof buf, false };
                net_scene_ref_write(&wr, &m);
                net_conn_send(&c->net, NET_SCENE_READY, 0, buf, sizeof buf);
                c->scene_content = 0; // told
            }
        } else if (!(lv->isa_building & (1u << c->isa))) {
            start_load(w, lv, NULL, lv->scene->content_hash, c->isa);
        }
    }
}

/* ---- connections --------------------------------------------------------------------------- */
static void conn_maybe_free(conn *c)
{
    if (c->net_closed && c->timer_closed) core_free(c);
}

static void on_timer_closed(uv_handle_t *h)
{
    conn *c = h->data;
    c->timer_closed = true;
    conn_maybe_free(c);
}

static void on_net_closed(net_conn *nc)
{
    conn *c = nc->user;
    wrk *w = c->w;
    // One line per connection's end: refused ones were logged by refuse
    // (before or after the handshake); those net_conn closed before the
    // handshake ended (a frame too long, another major, bytes that are no
    // frame, a peer gone) and authenticated ones are logged here.
    if (c->refused) {
        // refuse() said why.
    } else if (c->state == CONN_READY && c->incoming) {
        char tag[13];
        net_hash_short(c->in_hash, tag);
        say("%s disconnected: %s (level %s dropped: %.2f of %.2f MB received)", c->net.peer, c->net.why, tag,
            (double)c->in_got / 1e6, (double)c->in_bytes / 1e6);
    } else if (c->state == CONN_READY) say("%s disconnected: %s", c->net.peer, c->net.why);
    else say("%s closed during the handshake: %s", c->net.peer, c->net.why);
    for (conn **p = &w->conns; *p; p = &(*p)->next)
        if (*p == c) {
            *p = c->next;
            break;
        }
    w->conn_count--;
    // Its waiting tiles go; those being traced are dropped when they finish.
    mtx_lock(&w->mtx);
    for (queue **p = &w->queues; *p; p = &(*p)->next) {
        queue *q = *p;
        if (q->conn_id != c->id) continue;
        for (job *j = q->head, *n; j; j = n) {
            n = j->next;
            j->lv->refs--;
            job_free(j);
        }
        *p = q->next;
        if (w->cursor == q) w->cursor = q->next;
        core_free(q);
        break;
    }
    mtx_unlock(&w->mtx);
    if (c->scene) c->scene->refs--;
    core_free(c->incoming);
    net_hs_wipe(&c->hs);
    c->net_closed = true;
    if (!uv_is_closing((uv_handle_t *)&c->timer)) uv_close((uv_handle_t *)&c->timer, on_timer_closed);
    conn_maybe_free(c);
}

static void refuse(conn *c, uint32_t code, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void refuse(conn *c, uint32_t code, const char *fmt, ...)
{
    char why[256];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    say("%s refused: %s", c->net.peer, why);
    c->refused = true;
    if (code) net_conn_send_text(&c->net, NET_ERROR, code, "%s", why);
    net_conn_close(&c->net, "%s", why);
}

static void on_handshake_timeout(uv_timer_t *t)
{
    conn *c = t->data;
    if (c->state != CONN_READY && !c->net.closing)
        refuse(c, 0, "no handshake within %d ms", WRK_HANDSHAKE_MS);
}

static const net_kernel *kernel_at(wrk *w, int isa)
{
    if (!(w->kernel_mask & (1u << isa))) {
        char err[256];
        sigset_t old;
        leave_signals_to_the_loop(&old); // for the Embree threads it may start; a signal meanwhile waits
        int rc = net_kernel_local(ray_isa_name(isa), &w->kernels[isa], err, sizeof err);
        pthread_sigmask(SIG_SETMASK, &old, NULL);
        if (rc) {
            say("the test tile at %s cannot be traced: %s", ray_isa_name(isa), err);
            return NULL;
        }
        w->kernel_mask |= 1u << isa;
    }
    return &w->kernels[isa];
}

static void on_hello(conn *c, const uint8_t *p, size_t n, const uint8_t *body, size_t body_len)
{
    wrk *w = c->w;
    net_hello m;
    char err[256];
    if (net_hello_read(p, n, &m, err, sizeof err)) return refuse(c, NET_ERR_PROTOCOL, "%s", err);
    if (m.role != NET_ROLE_ENGINE) return refuse(c, NET_ERR_PROTOCOL, "the peer is not an engine");
    snprintf(c->name, sizeof c->name, "%s", m.name);
    // Kernels are compared once the engine is authenticated (on_auth), so
    // that a refusal for them is sealed, the worker's word: an ISA not run
    // here is offered the best one's kernel meanwhile.
    c->engine_kernel = m.kernel;
    c->isa = isa_index(m.kernel.isa);
    if (c->isa >= 0 && !ray_isa_supported(m.kernel.isa)) c->isa = -1;
    int offered = c->isa >= 0 ? c->isa : isa_index(ray_isa_best());
    const net_kernel *k = offered >= 0 ? kernel_at(w, offered) : NULL;
    if (!k) return refuse(c, NET_ERR_KERNEL, "the test tile cannot be traced here");
    c->kernel = *k;
    if (!strcmp(fault(), "kernel")) c->kernel.trace_version ^= 1;
    net_hs_init(&c->hs, NET_ROLE_WORKER, w->key);
    net_hs_absorb(&c->hs, body, body_len);
    net_hello mine = { .role = NET_ROLE_WORKER, .kernel = c->kernel, .threads = w->thread_count };
    memcpy(mine.pk, c->hs.pk, 32);
    memcpy(mine.nonce, c->hs.nonce, 32);
    snprintf(mine.name, sizeof mine.name, "mirage-worker %s", MIRAGE_VERSION);
    uint8_t buf[NET_HEADER_BYTES + 512];
    net_writer wr = { buf + NET_HEADER_BYTES, buf + sizeof buf, false };
    net_hello_write(&wr, &mine);
    CORE_ASSERT(!wr.failed);
    net_header_write(buf, NET_HELLO, 0);
    size_t len = (size_t)(wr.p - buf);
    net_hs_absorb(&c->hs, buf, len);
    net_conn_send(&c->net, NET_HELLO, 0, buf + NET_HEADER_BYTES, len - NET_HEADER_BYTES);
    if (net_hs_derive(&c->hs, m.pk)) return refuse(c, NET_ERR_AUTH, "an ephemeral key crypto_kx refuses");
    net_auth_msg a;
    net_hs_proof(&c->hs, &c->net.stream, &a);
    uint8_t ab[64];
    net_writer aw = { ab, ab + sizeof ab, false };
    net_auth_write(&aw, &a);
    net_conn_send(&c->net, NET_AUTH, 0, ab, (size_t)(aw.p - ab));
    c->state = CONN_AUTH;
}

/* Authenticated engines (closing ones left out). */
static uint32_t engines_served(const wrk *w)
{
    uint32_t n = 0;
    for (const conn *c = w->conns; c; c = c->next) n += c->state == CONN_READY && !c->net.closing;
    return n;
}

/* Every WRK_IDLE_CHECK_MS once authenticated: an engine heard nothing from
 * for WRK_IDLE_MS is gone (its pings stopped: a hung or cut-off engine), as
 * is one whose requests are not read (its queue full) that has read none
 * of its results that long. Closed at once: such an engine would not read
 * a flush either. */
static void on_idle_check(uv_timer_t *t)
{
    conn *c = t->data;
    if (c->net.closing) return;
    uint64_t now = core_time_ns(), limit = (uint64_t)WRK_IDLE_MS * 1000000;
    if (c->net.paused && now - c->net.wrote_ns > limit)
        net_conn_abort(&c->net, "read none of the %.1f MiB queued for it in %d ms", (double)c->net.queued / (1 << 20),
                       WRK_IDLE_MS);
    else if (!c->net.paused && now - c->net.heard_ns > limit)
        net_conn_abort(&c->net, "nothing heard for %d ms", WRK_IDLE_MS);
}

/* Its requests are read no more while its queue is full (net_conn), and
 * again once it drained: the first pause is a line. */
static void on_flow(net_conn *nc, bool paused)
{
    conn *c = nc->user;
    if (!paused || c->paused_logged) return;
    c->paused_logged = true;
    say("%s: %.1f MiB queued for it: its requests wait until it has read all but %u MiB", nc->peer,
        (double)nc->queued / (1 << 20), WRK_QUEUE_LOW >> 20);
}

static void on_auth(conn *c, const uint8_t *p, size_t n)
{
    wrk *w = c->w;
    net_auth_msg a;
    char err[256];
    if (net_auth_read(p, n, &a, err, sizeof err)) return refuse(c, NET_ERR_PROTOCOL, "%s", err);
    if (net_hs_verify(&c->hs, &c->net.stream, &a))
        return refuse(c, NET_ERR_AUTH, "wrong key (the engine's proof of the key fails)");
    net_hs_wipe(&c->hs);
    c->net.secure = true; // refusals from here on are sealed
    uv_timer_stop(&c->timer);
    if (c->isa < 0)
        return refuse(c, NET_ERR_KERNEL, "the engine asks for ISA \"%s\", which this CPU does not run",
                      c->engine_kernel.isa);
    if (net_kernel_compare(&c->engine_kernel, &c->kernel, err, sizeof err))
        return refuse(c, NET_ERR_KERNEL, "kernels differ: %s", err);
    // Handshakes that ended together may take more than --max-conns.
    if (engines_served(w) >= w->d->max_conns)
        return refuse(c, NET_ERR_BUSY, "too many engines (--max-conns %u)", w->d->max_conns);
    c->state = CONN_READY;
    c->net.queue_high = WRK_QUEUE_HIGH;
    c->net.queue_low = WRK_QUEUE_LOW;
    c->net.queue_max = WRK_QUEUE_MAX;
    c->net.on_flow = on_flow;
    uv_timer_start(&c->timer, on_idle_check, WRK_IDLE_CHECK_MS, WRK_IDLE_CHECK_MS);
    say("%s authenticated (%s, %s)", c->net.peer, c->name, ray_isa_name(c->isa));
}

static void send_scene_ref(conn *c, uint16_t type, const uint8_t hash[NET_HASH_BYTES])
{
    net_conn_send(&c->net, type, 0, hash, NET_HASH_BYTES);
}

static void attach(conn *c, level *lv, uint64_t content)
{
    wrk *w = c->w;
    if (c->scene) c->scene->refs--;
    c->scene = lv;
    lv->refs++;
    lv->used = ++w->use_clock;
    c->scene_content = content; // not yet told READY
    if (lv->state == LEVEL_READY) {
        if (lv->scene->content_hash != content) {
            net_conn_send_text(&c->net, NET_ERROR, NET_ERR_SCENE, "level %s: its content differs from the engine's",
                               lv->tag);
            c->scene = NULL;
            lv->refs--;
            return;
        }
        send_ready(w, lv);
    }
}

/* A level's folder: <cache_dir>/<hash>, or in the private folder (scratch). */
static void level_dir(const wrk *w, const uint8_t hash[NET_HASH_BYTES], bool scratch, char *out, size_t out_size)
{
    char hex[2 * NET_HASH_BYTES + 1];
    sodium_bin2hex(hex, sizeof hex, hash, NET_HASH_BYTES);
    snprintf(out, out_size, "%.3000s/%s", scratch ? w->tmp_root : w->d->cache_dir, hex);
}

typedef enum cache_entry { ENTRY_NONE, ENTRY_LEVEL, ENTRY_PARTIAL, ENTRY_FOREIGN } cache_entry;

/* What a level's entry in the cache folder is, by lstat (a link is never
 * followed): nothing, a level held from an earlier run, a folder of the
 * worker's own that is not one (a run cut short), or something else --
 * a link, a file, another user's folder, one others may write in -- which
 * is not the worker's and is left alone. */
static cache_entry cache_entry_of(const char *dir)
{
    struct stat sb;
    if (lstat(dir, &sb)) return errno == ENOENT ? ENTRY_NONE : ENTRY_FOREIGN;
    if (!S_ISDIR(sb.st_mode) || sb.st_uid != geteuid() || (sb.st_mode & 022)) return ENTRY_FOREIGN;
    char mark[PATH_MAX + 8];
    snprintf(mark, sizeof mark, "%s/.json", dir);
    bool held = lstat(mark, &sb) == 0 && S_ISREG(sb.st_mode) && sb.st_uid == geteuid();
    return held ? ENTRY_LEVEL : ENTRY_PARTIAL;
}

static level *new_level(wrk *w, const uint8_t hash[NET_HASH_BYTES], uint64_t bytes, bool scratch)
{
    level *lv = core_calloc(1, sizeof *lv);
    memcpy(lv->hash, hash, NET_HASH_BYTES);
    net_hash_short(hash, lv->tag);
    lv->bytes = bytes;
    lv->state = LEVEL_LOADING;
    lv->scratch = scratch || !w->d->cache_dir;
    level_dir(w, hash, lv->scratch, lv->dir, sizeof lv->dir);
    lv->next = w->levels;
    w->levels = lv;
    return lv;
}

/* Where a level received goes: its cache entry, made afresh (a folder of
 * the worker's own left by a run cut short is removed first), or the
 * private folder when the entry is not the worker's (one line). Returns
 * whether it is the private folder. */
static bool receive_into_scratch(wrk *w, const uint8_t hash[NET_HASH_BYTES], const char *tag)
{
    if (!w->d->cache_dir) return true;
    char dir[PATH_MAX];
    level_dir(w, hash, false, dir, sizeof dir);
    cache_entry e = cache_entry_of(dir);
    if (e == ENTRY_PARTIAL || e == ENTRY_LEVEL) remove_tree(dir); // its own: a level not held, or one received again
    else if (e == ENTRY_FOREIGN)
        say("level %s: %s is not a folder of this worker's own (a link, a file, or another user's): left alone, the "
            "level is loaded in the private folder %s instead",
            tag, dir, w->tmp_root);
    return e == ENTRY_FOREIGN;
}

static void on_scene_have(conn *c, const uint8_t *p, size_t n)
{
    wrk *w = c->w;
    net_scene_have m;
    char err[256], tag[13];
    if (net_scene_have_read(p, n, &m, err, sizeof err)) return refuse(c, NET_ERR_PROTOCOL, "%s", err);
    net_hash_short(m.hash, tag);
    core_free(c->incoming);
    c->incoming = NULL;
    if (m.bytes == 0 || m.bytes > NET_PACK_MAX_BYTES) {
        say("%s: level %s (%llu bytes) refused: %s", c->net.peer, tag, (unsigned long long)m.bytes,
            m.bytes ? "larger than a level may be" : "an empty pack");
        net_conn_send_text(&c->net, NET_ERROR, NET_ERR_SCENE, "level %s: %s (%llu bytes)", tag,
                           m.bytes ? "larger than a level pack may be" : "an empty pack", (unsigned long long)m.bytes);
        return;
    }
    if (m.bytes > cache_bytes(w)) {
        say("%s: level %s (%.1f MB) refused: larger than the cache (%u MB)", c->net.peer, tag, (double)m.bytes / 1e6,
            w->d->cache_mb);
        net_conn_send_text(&c->net, NET_ERROR, NET_ERR_SCENE, "level %s (%.1f MB) is larger than the worker's cache (%u MB)",
                           tag, (double)m.bytes / 1e6, w->d->cache_mb);
        return;
    }
    level *lv = find_level(w, m.hash);
    if (lv) return attach(c, lv, m.content_hash);
    if (w->d->cache_dir) {
        // Held on disk from an earlier run, in a folder of the worker's own?
        char dir[PATH_MAX];
        level_dir(w, m.hash, false, dir, sizeof dir);
        if (cache_entry_of(dir) == ENTRY_LEVEL) {
            make_room(w, m.bytes);
            lv = new_level(w, m.hash, m.bytes, false);
            attach(c, lv, m.content_hash);
            start_load(w, lv, NULL, m.content_hash, c->isa);
            return;
        }
    }
    c->incoming = core_try_alloc(1, (size_t)m.bytes);
    if (!c->incoming) {
        net_conn_send_text(&c->net, NET_ERROR, NET_ERR_SCENE, "level %s: no memory for %.1f MB", tag, (double)m.bytes / 1e6);
        return;
    }
    memcpy(c->in_hash, m.hash, NET_HASH_BYTES);
    c->in_bytes = m.bytes;
    c->in_got = 0;
    c->in_content = m.content_hash;
    c->in_started = core_time_s();
    send_scene_ref(c, NET_SCENE_NEED, m.hash);
}

static void on_scene_chunk(conn *c, const uint8_t *p, size_t n)
{
    wrk *w = c->w;
    net_scene_chunk m;
    char err[256];
    if (net_scene_chunk_read(p, n, &m, err, sizeof err)) return refuse(c, NET_ERR_PROTOCOL, "%s", err);
    if (!c->incoming || memcmp(m.hash, c->in_hash, NET_HASH_BYTES) || m.offset != c->in_got ||
        m.len > c->in_bytes - c->in_got)
        return refuse(c, NET_ERR_PROTOCOL, "a level chunk that was not asked for");
    memcpy(c->incoming + c->in_got, m.data, m.len);
    c->in_got += m.len;
    if (c->in_got < c->in_bytes) return;
    uint8_t *pack = c->incoming;
    c->incoming = NULL;
    char tag[13];
    net_hash_short(c->in_hash, tag);
    say("%s: level %s received (%.2f MB in %.2f s)", c->net.peer, tag, (double)c->in_bytes / 1e6,
        core_time_s() - c->in_started);
    level *lv = find_level(w, c->in_hash);
    if (lv) { // another engine's copy landed first
        core_free(pack);
        return attach(c, lv, c->in_content);
    }
    make_room(w, c->in_bytes);
    lv = new_level(w, c->in_hash, c->in_bytes, receive_into_scratch(w, c->in_hash, tag));
    attach(c, lv, c->in_content);
    start_load(w, lv, pack, c->in_content, c->isa);
}

static void tile_error(conn *c, uint64_t id, uint32_t tile, const char *fmt, ...) __attribute__((format(printf, 4, 5)));
static void tile_error(conn *c, uint64_t id, uint32_t tile, const char *fmt, ...)
{
    net_text_msg m = { .code = NET_ERR_TILE };
    int k = snprintf(m.text, sizeof m.text, "tile %u: ", tile);
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(m.text + k, sizeof m.text - (size_t)k, fmt, ap);
    va_end(ap);
    uint8_t buf[8 + NET_TEXT_MAX];
    net_writer wr = { buf, buf + sizeof buf, false };
    net_text_write(&wr, &m);
    net_conn_send(&c->net, NET_ERROR, id, buf, (size_t)(wr.p - buf));
}

static void on_tile_request(conn *c, uint64_t id, const uint8_t *p, size_t n)
{
    wrk *w = c->w;
    net_tile_request m;
    char err[256];
    if (net_tile_request_read(p, n, &m, err, sizeof err)) return refuse(c, NET_ERR_PROTOCOL, "%s", err);
    level *lv = c->scene;
    if (!lv || lv->state != LEVEL_READY || !(lv->isa_mask & (1u << c->isa)) || memcmp(lv->hash, m.scene, NET_HASH_BYTES))
        return tile_error(c, id, m.tile, "its level is not loaded here");
    if (c->queued >= WRK_MAX_QUEUED)
        return refuse(c, NET_ERR_PROTOCOL, "more than %d tiles queued", WRK_MAX_QUEUED);
    if (vob_request_check(lv->scene, &m.req, err, sizeof err)) return tile_error(c, id, m.tile, "%s", err);
    if (m.req.lit && m.req.shadows && m.req.shadow_version)
        return tile_error(c, id, m.tile, "its lights come from a shadow classification this worker does not hold");
    if (m.tile >= vob_tile_count(&m.req)) return tile_error(c, id, m.tile, "no such tile in its request");
    if (m.mover_count != lv->scene->mover_count)
        return tile_error(c, id, m.tile, "%u mover matrices for %u movers", m.mover_count, lv->scene->mover_count);
    job *j = core_calloc(1, sizeof *j);
    j->conn_id = c->id;
    j->id = id;
    j->epoch = m.epoch;
    j->attempt = m.attempt;
    j->tile = m.tile;
    j->req = m.req;
    j->lv = lv;
    j->isa = c->isa;
    j->pose_time = m.pose_time;
    j->matrices = core_malloc(sizeof(float) * 16 * (m.mover_count ? m.mover_count : 1));
    net_tile_request_matrices(&m, j->matrices);
    // Engines number their poses each on their own: a world's pose is told
    // apart by its matrices (their bytes' hash), never 0 (a world not yet posed).
    uint8_t h[8];
    crypto_generichash(h, sizeof h, m.matrices, (size_t)m.mover_count * 64, NULL, 0);
    for (int i = 0; i < 8; i++) j->pose_version |= (uint64_t)h[i] << (8 * i);
    j->pose_version |= 1;
    lv->refs++;
    lv->used = ++w->use_clock;
    c->queued++;
    mtx_lock(&w->mtx);
    queue *q = queue_of(w, c->id);
    if (!q) {
        q = core_calloc(1, sizeof *q);
        q->conn_id = c->id;
        q->next = w->queues;
        w->queues = q;
    }
    if (q->tail) q->tail->next = j;
    else q->head = j;
    q->tail = j;
    q->count++;
    cnd_signal(&w->cnd);
    mtx_unlock(&w->mtx);
}

static void on_cancel(conn *c, const uint8_t *p, size_t n)
{
    wrk *w = c->w;
    net_cancel m;
    char err[256];
    if (net_cancel_read(p, n, &m, err, sizeof err)) return refuse(c, NET_ERR_PROTOCOL, "%s", err);
    mtx_lock(&w->mtx);
    queue *q = queue_of(w, c->id);
    job *dropped = NULL;
    if (q) {
        job **pp = &q->head;
        q->tail = NULL;
        while (*pp) {
            job *j = *pp;
            if (j->epoch < m.epoch) {
                *pp = j->next;
                q->count--;
                j->next = dropped;
                dropped = j;
            } else {
                q->tail = j;
                pp = &j->next;
            }
        }
    }
    mtx_unlock(&w->mtx);
    for (job *j = dropped, *nx; j; j = nx) {
        nx = j->next;
        c->queued--;
        j->lv->refs--;
        job_free(j);
    }
}

/* --delay-ms: replies wait in a queue of their own (results, below). */
static void hold_back(wrk *w, job *j, uint64_t now);
static void arm_delay(wrk *w);

static void on_frame(net_conn *nc, const net_header *h, const uint8_t *p, size_t n, const uint8_t *body, size_t len)
{
    conn *c = nc->user;
    switch (c->state) {
    case CONN_HELLO:
        if (h->type != NET_HELLO) return refuse(c, NET_ERR_PROTOCOL, "a %s frame before the hello", net_type_name(h->type));
        return on_hello(c, p, n, body, len);
    case CONN_AUTH:
        if (h->type != NET_AUTH) return refuse(c, NET_ERR_PROTOCOL, "a %s frame instead of the proof", net_type_name(h->type));
        return on_auth(c, p, n);
    case CONN_READY: break;
    }
    char err[256];
    switch (h->type) {
    case NET_PING: {
        if (!strcmp(fault(), "mute")) return;
        mtx_lock(&c->w->mtx);
        uint32_t queued = 0;
        for (queue *q = c->w->queues; q; q = q->next) queued += q->count;
        mtx_unlock(&c->w->mtx);
        net_pong m = { .queued = queued, .threads = c->w->thread_count };
        uint8_t buf[8];
        net_writer wr = { buf, buf + sizeof buf, false };
        net_pong_write(&wr, &m);
        if (!c->w->d->delay_ms) {
            net_conn_send(&c->net, NET_PONG, h->id, buf, sizeof buf);
            return;
        }
        // A slow network slows every reply: the engine's round trip sees it.
        job *j = core_calloc(1, sizeof *j);
        *j = (job){ .conn_id = c->id, .id = h->id, .pong = true, .payload = core_malloc(sizeof buf),
                    .payload_len = sizeof buf };
        memcpy(j->payload, buf, sizeof buf);
        hold_back(c->w, j, core_time_ns());
        arm_delay(c->w);
        return;
    }
    case NET_SCENE_HAVE: return on_scene_have(c, p, n);
    case NET_SCENE_CHUNK: return on_scene_chunk(c, p, n);
    case NET_TILE_REQUEST: return on_tile_request(c, h->id, p, n);
    case NET_CANCEL: return on_cancel(c, p, n);
    case NET_BYE: {
        net_text_msg m;
        if (net_text_read(p, n, &m, err, sizeof err)) snprintf(m.text, sizeof m.text, "?");
        net_conn_close(&c->net, "bye (%s)", m.text);
        return;
    }
    case NET_ERROR: {
        net_text_msg m;
        if (net_text_read(p, n, &m, err, sizeof err)) snprintf(m.text, sizeof m.text, "?");
        net_conn_close(&c->net, "the engine's error %u: %s", m.code, m.text);
        return;
    }
    default:
        net_conn_close(&c->net, "an unexpected %s frame", net_type_name(h->type));
    }
}

/* Room in the handshake pool for one more: at WRK_HANDSHAKE_POOL the
 * oldest handshaking connection goes (the list is newest first), with one
 * line per WRK_EVICT_LOG_MS at most, counting those not logged. */
static void make_handshake_room(wrk *w, const conn *newcomer)
{
    uint32_t n = 0;
    conn *oldest = NULL;
    for (conn *c = w->conns; c; c = c->next)
        if (c != newcomer && c->state != CONN_READY && !c->net.closing) {
            n++;
            oldest = c;
        }
    if (n < WRK_HANDSHAKE_POOL) return;
    w->evicted++;
    uint64_t now = core_time_ns();
    if (!w->evict_logged_ns || now - w->evict_logged_ns >= (uint64_t)WRK_EVICT_LOG_MS * 1000000) {
        say("%s evicted: %d connections handshaking at once, the most; the oldest goes (%llu evicted since the last "
            "such line, which comes every %d s at most)",
            oldest->net.peer, WRK_HANDSHAKE_POOL, (unsigned long long)w->evicted, WRK_EVICT_LOG_MS / 1000);
        w->evict_logged_ns = now;
        w->evicted = 0;
    }
    oldest->refused = true; // said above, or counted in the next such line
    net_conn_close(&oldest->net, "evicted from the handshake pool");
}

static void on_connection(uv_stream_t *server, int status)
{
    wrk *w = server->data;
    if (status < 0 || w->stopping) return;
    conn *c = core_calloc(1, sizeof *c);
    c->w = w;
    c->id = ++w->next_conn;
    net_conn_init(&c->net, &w->loop, on_frame, on_net_closed, c);
    uv_timer_init(&w->loop, &c->timer);
    c->timer.data = c;
    c->next = w->conns;
    w->conns = c;
    w->conn_count++;
    if (uv_accept(server, (uv_stream_t *)&c->net.tcp)) {
        net_conn_close(&c->net, "accept failed");
        return;
    }
    net_conn_start(&c->net);
    net_conn_keepalive(&c->net, WRK_IDLE_MS);
    // Busy only for engines: connections still handshaking are the pool's.
    if (engines_served(w) >= w->d->max_conns) {
        refuse(c, NET_ERR_BUSY, "too many engines (--max-conns %u)", w->d->max_conns);
        return;
    }
    make_handshake_room(w, c);
    say("%s connected", c->net.peer);
    uv_timer_start(&c->timer, on_handshake_timeout, WRK_HANDSHAKE_MS, 0);
}

/* ---- results, summary, stop ----------------------------------------------------------------- */
static void deliver(wrk *w, job *j)
{
    conn *c = conn_by_id(w, j->conn_id);
    if (j->pong) {
        if (c && c->state == CONN_READY && !c->net.closing)
            net_conn_send(&c->net, NET_PONG, j->id, j->payload, j->payload_len);
        job_free(j);
        return;
    }
    if (j->payload && !strcmp(fault(), "garbage") && j->payload_len > 64)
        for (size_t i = 40; i < j->payload_len; i += 97) j->payload[i] ^= 0x5a;
    if (c && c->state == CONN_READY && !c->net.closing && !strcmp(fault(), "mute")) {
        c->queued--;
    } else if (c && c->state == CONN_READY && !c->net.closing) {
        if (j->payload) net_conn_send(&c->net, NET_TILE_RESULT, j->id, j->payload, j->payload_len);
        else tile_error(c, j->id, j->tile, "%s", j->error);
        c->queued--;
        c->tiles++;
    }
    j->lv->refs--;
    job_free(j);
}

static void on_delay(uv_timer_t *t);

static void arm_delay(wrk *w)
{
    if (!w->delayed_head || w->stopping) return;
    uint64_t now = core_time_ns();
    uint64_t wait = w->delayed_head->due_ns > now ? (w->delayed_head->due_ns - now) / 1000000 + 1 : 0;
    uv_timer_start(&w->delay, on_delay, wait, 0);
}

/* Replies held back by --delay-ms go once they are due. */
static void on_delay(uv_timer_t *t)
{
    wrk *w = t->data;
    uint64_t now = core_time_ns();
    while (w->delayed_head && w->delayed_head->due_ns <= now) {
        job *j = w->delayed_head;
        w->delayed_head = j->next;
        if (!w->delayed_head) w->delayed_tail = NULL;
        deliver(w, j);
    }
    arm_delay(w);
}

/* A reply into the --delay-ms queue, due delay_ms after now. */
static void hold_back(wrk *w, job *j, uint64_t now)
{
    j->due_ns = now + (uint64_t)w->d->delay_ms * 1000000;
    if (w->delayed_tail) w->delayed_tail->next = j;
    else w->delayed_head = j;
    w->delayed_tail = j;
}

static void on_wake(uv_async_t *a)
{
    wrk *w = a->data;
    mtx_lock(&w->mtx);
    job *j = w->done_head;
    w->done_head = w->done_tail = NULL;
    mtx_unlock(&w->mtx);
    uint64_t now = core_time_ns();
    for (job *n; j; j = n) {
        n = j->next;
        j->next = NULL;
        w->summary_tiles++;
        w->summary_rays += j->rays;
        if (!w->d->delay_ms) {
            deliver(w, j);
            continue;
        }
        hold_back(w, j, now);
    }
    if (w->d->delay_ms) arm_delay(w);
}

static uint32_t engines(const wrk *w)
{
    uint32_t n = 0;
    for (const conn *c = w->conns; c; c = c->next) n += c->state == CONN_READY;
    return n;
}

static void on_summary(uv_timer_t *t)
{
    wrk *w = t->data;
    uint32_t n = engines(w);
    double now = core_time_s(), dt = now - w->summary_time;
    if (w->summary_tiles || n != w->summary_conns)
        say("%llu tiles, %.3g rays/s, %u engine%s", (unsigned long long)w->summary_tiles,
            dt > 0 ? (double)w->summary_rays / dt : 0.0, n, n == 1 ? "" : "s");
    w->summary_tiles = w->summary_rays = 0;
    w->summary_time = now;
    w->summary_conns = n;
}

static void on_any_closed(uv_handle_t *h) { (void)h; }

static void on_signal(uv_signal_t *s, int signum)
{
    wrk *w = s->data;
    if (w->stopping) return;
    w->stopping = true;
    uint32_t n = engines(w);
    say("%s: bye to %u engine%s", signum == SIGTERM ? "SIGTERM" : "SIGINT", n, n == 1 ? "" : "s");
    for (conn *c = w->conns; c; c = c->next) {
        if (c->state == CONN_READY) net_conn_send_text(&c->net, NET_BYE, 0, "the worker is stopping");
        net_conn_close(&c->net, "the worker is stopping");
    }
    uv_close((uv_handle_t *)&w->server, on_any_closed);
    uv_close((uv_handle_t *)&w->sigterm, on_any_closed);
    uv_close((uv_handle_t *)&w->sigint, on_any_closed);
    uv_close((uv_handle_t *)&w->sigusr1, on_any_closed);
    uv_close((uv_handle_t *)&w->sigusr2, on_any_closed);
    uv_close((uv_handle_t *)&w->summary, on_any_closed);
    uv_close((uv_handle_t *)&w->delay, on_any_closed);
    uv_close((uv_handle_t *)&w->wake, on_any_closed);
}

/* With --pace, SIGUSR1 slows the tracing to a quarter (a PC that has
 * become busy with something else: benchmarks, tests), SIGUSR2 restores it. */
static void on_pace_signal(uv_signal_t *s, int signum)
{
    wrk *w = s->data;
    if (!(w->d->pace > 0)) {
        say("%s: ignored (no --pace)", signum == SIGUSR1 ? "SIGUSR1" : "SIGUSR2");
        return;
    }
    unsigned div = signum == SIGUSR1 ? CORE_MIN(atomic_load(&w->pace_div) * 4u, 1u << 20) : 1u;
    atomic_store(&w->pace_div, div);
    say("%s: pace %.6g rays/s", signum == SIGUSR1 ? "SIGUSR1" : "SIGUSR2", w->d->pace / div);
}

static void watch_signal(wrk *w, uv_signal_t *h, uv_signal_cb cb, int signum)
{
    uv_signal_init(&w->loop, h);
    h->data = w;
    uv_signal_start(h, cb, signum);
}

/* "HOST:PORT" (an IPv6 host in brackets) into addr. */
static int parse_listen(const char *s, struct sockaddr_storage *addr)
{
    char host[128];
    const char *colon = strrchr(s, ':');
    if (!colon || colon == s || (size_t)(colon - s) >= sizeof host) return CORE_EINVAL;
    memcpy(host, s, (size_t)(colon - s));
    host[colon - s] = 0;
    char *end;
    long port = strtol(colon + 1, &end, 10);
    if (*end || end == colon + 1 || port < 0 || port > 65535) return CORE_EINVAL;
    if (host[0] == '[') {
        size_t n = strlen(host);
        if (n < 3 || host[n - 1] != ']') return CORE_EINVAL;
        host[n - 1] = 0;
        return uv_ip6_addr(host + 1, (int)port, (struct sockaddr_in6 *)addr) ? CORE_EINVAL : CORE_OK;
    }
    return uv_ip4_addr(host, (int)port, (struct sockaddr_in *)addr) ? CORE_EINVAL : CORE_OK;
}

/* The cache folder, made if need be (mode 0700), must be the worker's own:
 * a folder (stat: the path may be a link, as systemd's CacheDirectory= of a
 * DynamicUser= service is) owned by the effective uid that neither group
 * nor others may write in. 0, or CORE_EINVAL with one line in err. */
static int check_cache_dir(const char *dir, char *err, size_t err_size)
{
    struct stat sb;
    if (mkdir(dir, 0700) && errno != EEXIST) {
        snprintf(err, err_size, "%s: cannot make the cache folder: %s", dir, strerror(errno));
        return CORE_EIO;
    }
    if (stat(dir, &sb) || !S_ISDIR(sb.st_mode)) {
        snprintf(err, err_size, "%s: the cache folder is not a folder", dir);
        return CORE_EINVAL;
    }
    if (sb.st_uid != geteuid()) {
        snprintf(err, err_size, "%s: the cache folder is owned by uid %u, not by this user (uid %u): it must be the worker's own",
                 dir, (unsigned)sb.st_uid, (unsigned)geteuid());
        return CORE_EINVAL;
    }
    if (sb.st_mode & 022) {
        snprintf(err, err_size, "%s: the cache folder's mode %04o lets group or others write in it: it must be the worker's own (chmod 700)",
                 dir, (unsigned)(sb.st_mode & 07777));
        return CORE_EINVAL;
    }
    return CORE_OK;
}

int wrk_run(const wrk_desc *d)
{
    wrk *w = core_calloc(1, sizeof *w);
    w->d = d;
    char err[512];
    int status = 1;
    // A write to an engine that has gone is an error libuv reports, not a signal that ends the daemon.
    signal(SIGPIPE, SIG_IGN);
    if (net_crypto_init()) {
        say("libsodium cannot start");
        core_free(w);
        return 1;
    }
    if (net_key_read(d->key_file, w->key, err, sizeof err)) {
        fprintf(stderr, "%s\n", err);
        core_free(w);
        return 1;
    }
    struct sockaddr_storage addr;
    if (parse_listen(d->listen, &addr)) {
        fprintf(stderr, "mirage-worker --listen: \"%s\" is not HOST:PORT (an IP address and a port)\n", d->listen);
        core_free(w);
        return 2;
    }
    if (d->cache_dir && check_cache_dir(d->cache_dir, err, sizeof err)) {
        fprintf(stderr, "%s\n", err);
        core_free(w);
        return 1;
    }
    const char *tmp = getenv("TMPDIR");
    snprintf(w->tmp_root, sizeof w->tmp_root, "%s/mirage-worker-XXXXXX", tmp && tmp[0] ? tmp : "/tmp");
    if (!mkdtemp(w->tmp_root)) {
        fprintf(stderr, "%s: cannot make a scratch folder: %s\n", w->tmp_root, strerror(errno));
        core_free(w);
        return 1;
    }
    uv_loop_init(&w->loop);
    uv_tcp_init(&w->loop, &w->server);
    w->server.data = w;
    int rc = uv_tcp_bind(&w->server, (struct sockaddr *)&addr, 0);
    if (!rc) rc = uv_listen((uv_stream_t *)&w->server, WRK_BACKLOG, on_connection);
    if (rc) {
        fprintf(stderr, "mirage-worker --listen %s: %s\n", d->listen, uv_strerror(rc));
        uv_close((uv_handle_t *)&w->server, NULL);
        uv_run(&w->loop, UV_RUN_DEFAULT);
        uv_loop_close(&w->loop);
        rmdir(w->tmp_root);
        core_free(w);
        return 1;
    }
    struct sockaddr_storage bound;
    int blen = sizeof bound;
    uv_tcp_getsockname(&w->server, (struct sockaddr *)&bound, &blen);
    int port = ntohs(bound.ss_family == AF_INET6 ? ((struct sockaddr_in6 *)&bound)->sin6_port
                                                  : ((struct sockaddr_in *)&bound)->sin_port);
    mtx_init(&w->mtx, mtx_plain);
    cnd_init(&w->cnd);
    w->thread_count = d->threads ? d->threads : core_cpu_count();
    w->threads = core_calloc(w->thread_count, sizeof *w->threads);
    atomic_init(&w->pace_div, 1);
    for (uint32_t i = 0; i < w->thread_count; i++)
        if (thrd_create(&w->threads[i], pool_thread, w) != thrd_success) core_panic("cannot start a tracing thread");
    uv_async_init(&w->loop, &w->wake, on_wake);
    w->wake.data = w;
    uv_timer_init(&w->loop, &w->summary);
    w->summary.data = w;
    uv_timer_start(&w->summary, on_summary, WRK_SUMMARY_MS, WRK_SUMMARY_MS);
    uv_timer_init(&w->loop, &w->delay);
    w->delay.data = w;
    watch_signal(w, &w->sigterm, on_signal, SIGTERM);
    watch_signal(w, &w->sigint, on_signal, SIGINT);
    watch_signal(w, &w->sigusr1, on_pace_signal, SIGUSR1);
    watch_signal(w, &w->sigusr2, on_pace_signal, SIGUSR2);
    w->summary_time = core_time_s();
    char host[64];
    snprintf(host, sizeof host, "%.*s", (int)(strrchr(d->listen, ':') - d->listen), d->listen);
    say("listening on %s:%d (%u threads, ISA %s, cache %u MB %s%s)", host, port, w->thread_count, ray_isa_best(),
        d->cache_mb, d->cache_dir ? "in " : "in memory", d->cache_dir ? d->cache_dir : "");
    if (d->ready_file) {
        FILE *f = fopen(d->ready_file, "w");
        if (f) {
            fprintf(f, "%d\n", port);
            fclose(f);
        }
    }
    uv_run(&w->loop, UV_RUN_DEFAULT);
    // Stopped: the threads finish the tile they hold, the rest is dropped.
    mtx_lock(&w->mtx);
    w->pool_stop = true;
    cnd_broadcast(&w->cnd);
    mtx_unlock(&w->mtx);
    for (uint32_t i = 0; i < w->thread_count; i++) thrd_join(w->threads[i], NULL);
    uv_run(&w->loop, UV_RUN_DEFAULT); // loads still running finish
    for (job *j = w->done_head, *n; j; j = n) {
        n = j->next;
        j->lv->refs--;
        job_free(j);
    }
    for (job *j = w->delayed_head, *n; j; j = n) {
        n = j->next;
        if (j->lv) j->lv->refs--;
        job_free(j);
    }
    for (queue *q = w->queues, *n; q; q = n) {
        n = q->next;
        for (job *j = q->head, *nj; j; j = nj) {
            nj = j->next;
            job_free(j);
        }
        core_free(q);
    }
    for (level *l = w->levels, *n; l; l = n) {
        n = l->next;
        level_free(l);
    }
    remove_tree(w->tmp_root);
    status = uv_loop_close(&w->loop) == 0 ? 0 : 1;
    mtx_destroy(&w->mtx);
    cnd_destroy(&w->cnd);
    core_free(w->threads);
    sodium_memzero(w->key, sizeof w->key);
    core_free(w);
    return status;
}
