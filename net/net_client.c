/* net_client: the engine's side of the cluster (see net.h). */
#include <signal.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <stdatomic.h>
#include <threads.h>

#include <uv.h>

#include "core.h"
#include "net.h"
#include "net_auth.h"
#include "net_balance.h"
#include "net_conn.h"
#include "net_kernel.h"
#include "net_pack.h"
#include "net_sched.h"
#include "ray.h"

/* The rules of net_sched (silence, deadlines, bad results, spot checks,
 * back-off) are its defaults but for the timeout (net_client_desc). */
#define CHECK_MS 50                /* how often silence and deadlines are looked at */
#define HEDGE_MS 5                 /* how often workers with room look for stragglers (mirage) */
#define MAX_WORKERS 64
#define WINDOW_PER_THREAD 2        /* tiles in flight per worker thread until its rate is measured */
#define WINDOW_MAX 256             /* tiles in flight at one worker, at most (its queue's bound) */
#define SEND_AHEAD (1u << 20)      /* level bytes queued on a socket, at most */

typedef enum wstate { W_IDLE, W_RESOLVING, W_CONNECTING, W_HELLO, W_AUTH, W_LEVEL, W_READY, W_RETRY, W_GIVEN_UP } wstate;
static const char *const state_names[] = { "idle", "connecting", "connecting", "handshake", "handshake",
                                           "level", "ready", "retrying", "refused" };

typedef struct worker {
    struct net_client *client;
    char address[64], host[64], port[8];
    wstate state;
    bool conn_live;                /* net is initialised and not yet closed */
    net_conn net;
    uv_connect_t connect;
    uv_getaddrinfo_t resolve;
    uv_timer_t retry;
    net_handshake hs;
    uint32_t threads;
    uint64_t sent;                 /* level bytes sent */
    bool sending;
    net_sched sched;               /* tiles in flight, silence, bad results, back-off */
    uint64_t rays, bytes_in, bytes_out;
    uint64_t cancelled;            /* a cancel went for every request older than this */
    double ready_since, ready_time;
    double connected_at, authenticated_at, handshake_ms, level_ms;
    uint64_t level_bytes, setup_bytes;
    bool logged_retry;
    net_kernel peer_kernel;        /* its hello's, compared once its proof covers that hello */
    bool failed;                   /* this connection's end was a failure already noted (note_failure) */
    char last_failure[240];        /* the last one logged: the same one again is not */
    net_backoff_kind retry_kind;   /* what the retry timer waits for (busy shows as such) */
    double rtt_ms;                 /* the last ping's round trip */
    net_rate rate;                 /* its throughput while busy */
    net_times times;               /* its last tiles' response times */
    double tile_rays;              /* rays per tile, a running mean */
    uint64_t hedged;               /* stragglers' tiles it took a second time */
    net_perf_index perf;           /* the paper's T_i */
    uint64_t task_sent_ns, task_rays; /* the paper's task out now */
    uint32_t queued;               /* its queue, at the last pong */
    atomic_bool mismatch;          /* a spot check failed (set by a system thread) */
} worker;

struct net_client {
    net_client_desc d;
    uv_loop_t loop;
    uv_async_t wake, stop;
    uv_timer_t ping, check, hedge;
    uv_check_t pump;
    thrd_t thread;
    uint8_t key[NET_KEY_BYTES];
    net_kernel kernel;
    net_pack pack;
    worker *workers;
    uint32_t worker_count;
    float *matrices;
    uint64_t attempt;
    bool stopping;
    mtx_t mtx;                     /* the stats copy and ready counts, for other threads */
    cnd_t cnd;
    net_worker_stats *stats;
    uint32_t settled;              /* workers ready or given up */
    uint32_t ready;
};

static void say(worker *w, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void say(worker *w, const char *fmt, ...)
{
    char line[400];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(line, sizeof line, fmt, ap);
    va_end(ap);
    fprintf(stderr, "mirage: worker %s: %s\n", w->address, line);
}

/* Copies what other threads may read (net_client_stats, net_client_wait). */
static void publish_stats(net_client *c, uint32_t ready, uint32_t settled)
{
    mtx_lock(&c->mtx);
    for (uint32_t i = 0; i < c->worker_count; i++) {
        worker *w = &c->workers[i];
        net_worker_stats *s = &c->stats[i];
        snprintf(s->address, sizeof s->address, "%s", w->address);
        // A worker retrying because it said it is busy shows so; "refused"
        // is only ever one given up after it was authenticated.
        bool busy = w->state == W_RETRY && w->retry_kind == NET_BACKOFF_BUSY;
        snprintf(s->state, sizeof s->state, "%s", busy ? "busy" : state_names[w->state]);
        s->tiles = w->sched.tiles;
        s->rays = w->rays;
        s->bytes_in = w->bytes_in + (w->conn_live ? w->net.bytes_in : 0);
        s->bytes_out = w->bytes_out + (w->conn_live ? w->net.bytes_out : 0);
        s->reissued = w->sched.reissued;
        double t = w->ready_time + (w->state == W_READY ? core_time_s() - w->ready_since : 0);
        s->perf_index = t > 0 ? (double)w->rays / t : 0;
        s->handshake_ms = w->handshake_ms;
        s->level_ms = w->level_ms;
        s->level_bytes = w->level_bytes;
        s->setup_bytes = w->setup_bytes;
        s->bad_results = w->sched.bad_total;
        s->in_flight = w->sched.count;
        s->queued = w->queued;
        s->rtt_ms = w->rtt_ms;
        s->hedged = w->hedged;
        s->busy_rate = net_rate_get(&w->rate, core_time_ns());
        s->t_per_ray_us = w->perf.t_per_ray * 1e6;
        s->window = w->sched.window;
    }
    c->ready = ready;
    c->settled = settled;
    cnd_broadcast(&c->cnd);
    mtx_unlock(&c->mtx);
}

/* After a worker's state changed: the system hears how many workers are
 * ready before anyone waiting for them does, so that a frame that starts
 * then already shares its tiles. */
static void publish(net_client *c)
{
    uint32_t ready = 0, settled = 0;
    for (uint32_t i = 0; i < c->worker_count; i++) {
        ready += c->workers[i].state == W_READY;
        settled += c->workers[i].state == W_READY || c->workers[i].state == W_GIVEN_UP;
    }
    vob_system_set_remote(c->d.system, ready);
    publish_stats(c, ready, settled);
}

static void start_connect(worker *w);

static void on_retry(uv_timer_t *t)
{
    worker *w = t->data;
    if (!w->client->stopping) start_connect(w);
}

/* Tries w again later: a growing back-off of the kind its last failure was
 * (net_sched: 1 s at most for a worker that could not be reached, 2 s for
 * one that said it is busy, 8 s for a failed handshake or bad results). */
static void schedule_retry(worker *w)
{
    w->state = W_RETRY;
    w->retry_kind = net_sched_backoff_kind(&w->sched);
    uv_timer_start(&w->retry, on_retry, net_sched_backoff(&w->sched), 0);
    publish(w->client);
}

/* The cap of a back-off kind's waits, for log lines. */
static double backoff_cap_s(const worker *w, net_backoff_kind kind)
{
    const net_sched_rules *r = &w->sched.rules;
    return (kind == NET_BACKOFF_BUSY ? r->busy_max_ms : r->refused_max_ms) / 1e3;
}

/* This connection ends in a failure that does not give the worker up:
 * before authentication nothing the peer says is the worker's word (anyone
 * who reaches its port can send a plain ERROR, a malformed or unexpected
 * frame, a proof that fails), and a busy worker may have room later. The
 * next wait is of that kind; one line, unless it says what the last one
 * logged said (a worker retried every few seconds logs once). */
static void note_failure(worker *w, net_backoff_kind kind, const char *why)
{
    w->failed = true;
    net_sched_refused(&w->sched, kind);
    if (!strcmp(why, w->last_failure)) return;
    snprintf(w->last_failure, sizeof w->last_failure, "%s", why);
    say(w, "%s (%s; trying again, at least every %.3g s)", why, w->net.secure ? "authenticated" : "not authenticated",
        backoff_cap_s(w, kind));
}

/* note_failure, and the connection closed. */
static void retry_later(worker *w, net_backoff_kind kind, const char *fmt, ...) __attribute__((format(printf, 3, 4)));
static void retry_later(worker *w, net_backoff_kind kind, const char *fmt, ...)
{
    char why[240];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    note_failure(w, kind, why);
    if (w->conn_live) net_conn_close(&w->net, "%s", why);
}

static void return_tile(void *system, const net_flight *f) { vob_system_return_tile(system, f->request, f->tile); }

/* Every tile in flight at w goes back to the system. */
static void give_back(worker *w)
{
    net_sched_lose(&w->sched, return_tile, w->client->d.system);
    net_rate_busy(&w->rate, false, core_time_ns());
}

static void on_conn_closed(net_conn *nc)
{
    worker *w = nc->user;
    net_client *c = w->client;
    w->conn_live = false;
    w->bytes_in += nc->bytes_in;
    w->bytes_out += nc->bytes_out;
    // Closed mid-handshake by net_conn or the peer (a frame too long for a
    // handshake, bytes that are no frame, silence, the peer gone): as a
    // refusal, retried.
    if ((w->state == W_HELLO || w->state == W_AUTH) && !w->failed && !c->stopping)
        note_failure(w, NET_BACKOFF_REFUSED, nc->why);
    if (w->state == W_READY) {
        w->ready_time += core_time_s() - w->ready_since;
        if (!c->stopping && !w->failed) say(w, "disconnected: %s", nc->why); // the engine's own end is no news
    }
    give_back(w);
    net_hs_wipe(&w->hs);
    if (w->state != W_GIVEN_UP && !c->stopping) schedule_retry(w);
    publish(c);
}

static void give_up(worker *w, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
static void give_up(worker *w, const char *fmt, ...)
{
    char why[300];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(why, sizeof why, fmt, ap);
    va_end(ap);
    say(w, "refused: %s", why);
    w->state = W_GIVEN_UP;
    if (w->conn_live) net_conn_close(&w->net, "%s", why);
    publish(w->client);
}

static void send_level_chunks(worker *w)
{
    net_client *c = w->client;
    while (w->sending && w->sent < c->pack.size && w->net.queued < SEND_AHEAD && !w->net.closing) {
        uint32_t n = (uint32_t)CORE_MIN((uint64_t)NET_CHUNK_BYTES, c->pack.size - w->sent);
        net_scene_chunk m = { .offset = w->sent, .data = c->pack.bytes + w->sent, .len = n };
        memcpy(m.hash, c->pack.hash, NET_HASH_BYTES);
        net_writer wr;
        uint8_t *f = net_conn_begin(&w->net, 48 + n, &wr);
        net_scene_chunk_write(&wr, &m);
        net_conn_finish(&w->net, f, &wr, NET_SCENE_CHUNK, 0);
        w->sent += n;
        w->level_bytes += n;
    }
    if (w->sent >= c->pack.size) w->sending = false;
}

/* Rays per tile, the cluster's running mean (a guess for a tile whose cost
 * is not known). */
static double mean_tile_rays(const net_client *c)
{
    double sum = 0;
    uint32_t n = 0;
    for (uint32_t i = 0; i < c->worker_count; i++)
        if (c->workers[i].tile_rays > 0) {
            sum += c->workers[i].tile_rays;
            n++;
        }
    return n ? sum / n : 0;
}

/* The rays a tile is expected to take: its cost, else the mean. */
static double expected_rays(const net_client *c, uint32_t cost) { return cost ? (double)cost : mean_tile_rays(c); }

static uint32_t source_of(const worker *w) { return (uint32_t)(w - w->client->workers) + 1; }

/* Sends tile t to w; false (the tile given back) when its connection
 * cannot take it. */
static bool send_tile(worker *w, const vob_remote_tile *t)
{
    net_client *c = w->client;
    if (t->oldest > w->cancelled) {
        // Every request older than the oldest one still traced is over:
        // whatever of theirs still waits there goes, unanswered (its tiles
        // were done elsewhere).
        if (w->cancelled) {
            uint8_t cb[8];
            net_writer cw = { cb, cb + sizeof cb, false };
            net_cancel_write(&cw, &(net_cancel){ .epoch = t->oldest });
            net_conn_send(&w->net, NET_CANCEL, 0, cb, sizeof cb);
            net_sched_cancel_older(&w->sched, t->oldest);
        }
        w->cancelled = t->oldest;
    }
    net_tile_request m = { .attempt = (uint32_t)++c->attempt, .epoch = t->req.id, .tile = t->index,
                           .deadline_ms = w->sched.rules.deadline_ms, .req = t->req, .pose_time = t->pose_time,
                           .pose_version = t->pose_version, .mover_count = t->mover_count };
    memcpy(m.scene, c->pack.hash, NET_HASH_BYTES);
    net_writer wr;
    uint8_t *f = net_conn_begin(&w->net, 512 + 64 * (size_t)t->mover_count, &wr);
    net_tile_request_write(&wr, &m, t->matrices);
    if (net_conn_finish(&w->net, f, &wr, NET_TILE_REQUEST, t->req.id)) {
        vob_system_return_tile(c->d.system, t->req.id, t->index);
        return false;
    }
    uint64_t now = core_time_ns();
    net_sched_sent(&w->sched, &(net_flight){ t->req.id, t->index, m.attempt, now, t->req,
                                             expected_rays(c, t->cost) });
    net_rate_busy(&w->rate, true, now);
    return true;
}


/* The paper's M_i for w: formula (2) over every worker's index. */
static uint32_t paper_task(worker *w)
{
    net_client *c = w->client;
    net_perf_index all[MAX_WORKERS];
    for (uint32_t i = 0; i < c->worker_count; i++) all[i] = c->workers[i].perf;
    return net_paper_tasks(all, c->worker_count, source_of(w) - 1);
}

/* The rays w has in flight, expected. */
static double backlog(const worker *w)
{
    double b = 0;
    for (uint32_t k = 0; k < w->sched.count; k++) b += w->sched.flight[k].cost;
    return b;
}

/* Mirage: a straggler's tile at another worker (out past 1.5 x that
 * worker's median response), taken a second time for w, which has a thread
 * idle, when w would be through it before the other is through its own
 * work. False when there is none to take. */
static bool hedge(worker *w, vob_remote_tile *t)
{
    net_client *c = w->client;
    uint64_t now = core_time_ns();
    double rate = net_rate_get(&w->rate, now), mine = backlog(w);
    if (w->sched.count >= w->threads || rate <= 0) return false;
    for (uint32_t i = 0; i < c->worker_count; i++) {
        worker *o = &c->workers[i];
        double orate = net_rate_get(&o->rate, now);
        if (o == w || o->state != W_READY || orate <= 0) continue;
        double theirs = backlog(o) / orate;
        for (uint32_t k = 0; k < o->sched.count; k++) {
            const net_flight *f = &o->sched.flight[k];
            if (net_straggler(&o->times, (double)(now - f->sent_ns) * 1e-9) && (mine + f->cost) / rate < theirs &&
                net_sched_find(&w->sched, f->request, f->tile, 0) < 0 &&
                vob_system_hedge_tile(c->d.system, f->request, f->tile, source_of(w), t))
                return true;
        }
    }
    return false;
}

/* Every ready worker's load (vob_tail_take), w's own left out if w is
 * given; into loads (room for MAX_WORKERS + 1). Returns how many. */
static uint32_t loads_of(const net_client *c, const worker *w, uint64_t now, vob_load *loads)
{
    uint32_t n = 0;
    for (uint32_t i = 0; i < c->worker_count; i++) {
        const worker *o = &c->workers[i];
        if (o != w && o->state == W_READY) loads[n++] = (vob_load){ net_rate_get(&o->rate, now), backlog(o) };
    }
    return n;
}

/* Mirage's tail rule (vob_tail_take) for w and the request's next free
 * tile (expected to take `next` rays, `left` for every free tile), against
 * the other workers and the engine's own threads as one more. */
static bool may_take(const worker *w, double next, double left, vob_load local)
{
    uint64_t now = core_time_ns();
    vob_load others[MAX_WORKERS + 1];
    uint32_t n = loads_of(w->client, w, now, others);
    others[n++] = local;
    return vob_tail_take((vob_load){ net_rate_get(&w->rate, now), backlog(w) }, next, left, others, n);
}

/* The workers' loads to the system, for its own threads' tail rule. */
static void publish_loads(net_client *c)
{
    if (c->d.scheduler != NET_SCHEDULER_MIRAGE) return;
    vob_load loads[MAX_WORKERS + 1];
    vob_system_set_loads(c->d.system, loads, loads_of(c, NULL, core_time_ns(), loads));
}

static void feed_tiles(worker *w)
{
    net_client *c = w->client;
    if (w->state != W_READY || w->net.closing) return;
    vob_remote_tile t = { .matrices = c->matrices };
    if (c->d.scheduler == NET_SCHEDULER_PAPER) {
        if (w->sched.count) return; // its task is not back yet
        net_sched_set_window(&w->sched, CORE_MIN(paper_task(w), (uint32_t)WINDOW_MAX));
        w->task_sent_ns = core_time_ns();
        w->task_rays = 0;
    } else {
        net_sched_set_window(&w->sched, net_credit_window(w->threads, net_rate_get(&w->rate, core_time_ns()),
                                                          w->rtt_ms * 1e-3, w->tile_rays, WINDOW_MAX));
    }
    bool mirage = c->d.scheduler == NET_SCHEDULER_MIRAGE;
    while (net_sched_has_room(&w->sched)) {
        if (mirage) {
            uint64_t cost;
            vob_load local;
            uint32_t next, free = vob_system_free_tiles(c->d.system, &cost, &next, &local);
            double mean = mean_tile_rays(c);
            if (!free || !may_take(w, next ? next : mean, cost ? (double)cost : free * mean, local)) break;
        }
        if (!vob_system_take_tile(c->d.system, source_of(w), &t) || !send_tile(w, &t)) return;
    }
    if (c->d.scheduler == NET_SCHEDULER_MIRAGE)
        while (net_sched_has_room(&w->sched) && hedge(w, &t)) {
            if (!send_tile(w, &t)) return;
            w->hedged++;
        }
}

/* w's window filled as far as its scheduler says, and the loads published. */
static void feed(worker *w)
{
    feed_tiles(w);
    publish_loads(w->client);
}

static void on_result(worker *w, uint64_t id, const uint8_t *p, size_t n)
{
    net_client *c = w->client;
    net_tile_result m;
    char err[256];
    if (net_tile_result_read(p, n, &m, err, sizeof err)) {
        net_conn_close(&w->net, "%s", err);
        return;
    }
    int i = net_sched_find(&w->sched, id, m.tile, m.attempt);
    if (i < 0) return; // not asked for, answered already, or asked again elsewhere: dropped
    // Checked here, against what was asked, so that a bad result counts
    // against its worker (the system checks again before it meshes).
    vob_tile check;
    if (vob_tile_read(c->d.scene, &w->sched.flight[i].req, m.tile, m.blob, m.len, &check, err, sizeof err)) {
        vob_system_return_tile(c->d.system, id, m.tile);
        say(w, "a bad result for tile %u (traced elsewhere): %s", m.tile, err);
        if (net_sched_bad(&w->sched, (uint32_t)i)) {
            net_conn_close(&w->net, "%u bad results", w->sched.bad);
            return;
        }
        feed(w);
        return;
    }
    vob_tile_release(&check);
    uint64_t now = core_time_ns();
    net_times_add(&w->times, (double)(now - w->sched.flight[i].sent_ns) * 1e-9);
    bool spot = net_sched_answered(&w->sched, (uint32_t)i);
    w->rays += m.rays;
    net_rate_rays(&w->rate, m.rays);
    if (!w->sched.count) net_rate_busy(&w->rate, false, now);
    w->tile_rays = w->tile_rays > 0 ? 0.9 * w->tile_rays + 0.1 * (double)m.rays : (double)m.rays;
    w->task_rays += m.rays;
    if (c->d.scheduler == NET_SCHEDULER_PAPER && !w->sched.count)
        net_perf_index_add(&w->perf, w->task_rays, (double)(now - w->task_sent_ns) * 1e-9); // formula (1)
    // Counted and published before the system has it: a frame that ends
    // with this tile reads stats that hold it.
    publish_stats(c, c->ready, c->settled);
    vob_system_put_tile(c->d.system, id, m.tile, m.blob, m.len, (uint32_t)(w - c->workers) + 1, spot);
    feed(w);
}

static void on_error_frame(worker *w, uint64_t id, const uint8_t *p, size_t n)
{
    net_text_msg m;
    char err[256];
    if (net_text_read(p, n, &m, err, sizeof err)) {
        net_conn_close(&w->net, "%s", err);
        return;
    }
    if (m.code == NET_ERR_TILE) {
        unsigned tile;
        int i = sscanf(m.text, "tile %u:", &tile) == 1 ? net_sched_find(&w->sched, id, tile, 0) : -1;
        if (i >= 0) {
            vob_system_return_tile(w->client->d.system, id, tile);
            net_sched_unable(&w->sched, (uint32_t)i);
            say(w, "%s (traced here instead)", m.text);
        }
        feed(w);
        return;
    }
    if (m.code == NET_ERR_BUSY) return retry_later(w, NET_BACKOFF_BUSY, "busy: %s", m.text);
    give_up(w, "%s", m.text); // authenticated: the worker's own word
}

/* A plain ERROR, before authentication: anyone may have sent it. */
static void on_plain_error(worker *w, const uint8_t *p, size_t n)
{
    net_text_msg m;
    char err[256];
    if (net_text_read(p, n, &m, err, sizeof err)) return retry_later(w, NET_BACKOFF_REFUSED, "%s", err);
    if (m.code == NET_ERR_BUSY) return retry_later(w, NET_BACKOFF_BUSY, "busy: %s", m.text);
    retry_later(w, NET_BACKOFF_REFUSED, "refused: %s", m.text);
}

static void on_hello(worker *w, const uint8_t *p, size_t n, const uint8_t *body, size_t len)
{
    net_hello m;
    char err[256];
    if (net_hello_read(p, n, &m, err, sizeof err)) return retry_later(w, NET_BACKOFF_REFUSED, "%s", err);
    if (m.role != NET_ROLE_WORKER) return retry_later(w, NET_BACKOFF_REFUSED, "the peer is not a worker");
    // Its kernel is the worker's word only once its proof, which covers this
    // hello, verifies (on_auth).
    w->peer_kernel = m.kernel;
    w->threads = CORE_CLAMP(m.threads, 1u, 256u);
    net_hs_absorb(&w->hs, body, len);
    if (net_hs_derive(&w->hs, m.pk)) return retry_later(w, NET_BACKOFF_REFUSED, "an ephemeral key crypto_kx refuses");
    w->state = W_AUTH;
}

static void on_auth(worker *w, const uint8_t *p, size_t n)
{
    net_client *c = w->client;
    net_auth_msg m;
    char err[256];
    if (net_auth_read(p, n, &m, err, sizeof err)) return retry_later(w, NET_BACKOFF_REFUSED, "%s", err);
    // Our proof goes even when theirs fails, so that the worker sees the
    // wrong key for itself and says so.
    net_auth_msg mine;
    net_hs_proof(&w->hs, &w->net.stream, &mine);
    uint8_t buf[64];
    net_writer wr = { buf, buf + sizeof buf, false };
    net_auth_write(&wr, &mine);
    net_conn_send(&w->net, NET_AUTH, 0, buf, (size_t)(wr.p - buf));
    if (net_hs_verify(&w->hs, &w->net.stream, &m))
        return retry_later(w, NET_BACKOFF_REFUSED,
                           "wrong key (the worker's proof of the key fails; is --key-file the worker's key?)");
    w->net.secure = true;
    net_hs_wipe(&w->hs);
    // Authenticated, and its hello with it: a kernel that differs is the
    // worker's, for good.
    if (net_kernel_compare(&c->kernel, &w->peer_kernel, err, sizeof err)) return give_up(w, "kernels differ: %s", err);
    w->authenticated_at = core_time_s();
    w->handshake_ms = (w->authenticated_at - w->connected_at) * 1e3;
    // The level: held there, or sent.
    net_scene_have h = { .bytes = c->pack.size, .content_hash = c->d.scene->content_hash };
    memcpy(h.hash, c->pack.hash, NET_HASH_BYTES);
    uint8_t hb[64];
    net_writer hw = { hb, hb + sizeof hb, false };
    net_scene_have_write(&hw, &h);
    net_conn_send(&w->net, NET_SCENE_HAVE, 0, hb, (size_t)(hw.p - hb));
    w->state = W_LEVEL;
    publish(c);
}

/* A frame before authentication (W_HELLO, W_AUTH): whatever goes wrong is
 * retried, never the worker given up. */
static void on_handshake_frame(worker *w, const net_header *h, const uint8_t *p, size_t n, const uint8_t *body,
                               size_t len)
{
    if (h->type == NET_ERROR) return on_plain_error(w, p, n);
    if (w->state == W_HELLO && h->type == NET_HELLO) return on_hello(w, p, n, body, len);
    if (w->state == W_AUTH && h->type == NET_AUTH) return on_auth(w, p, n);
    retry_later(w, NET_BACKOFF_REFUSED, "a %s frame instead of the %s", net_type_name(h->type),
                w->state == W_HELLO ? "hello" : "proof");
}

static void on_frame(net_conn *nc, const net_header *h, const uint8_t *p, size_t n, const uint8_t *body, size_t len)
{
    worker *w = nc->user;
    net_sched_heard(&w->sched, core_time_ns());
    if (!nc->secure) return on_handshake_frame(w, h, p, n, body, len);
    if (h->type == NET_ERROR) return on_error_frame(w, h->id, p, n);
    switch (h->type) {
    case NET_SCENE_NEED:
        if (w->state != W_LEVEL) break;
        w->sending = true;
        w->sent = 0;
        send_level_chunks(w);
        return;
    case NET_SCENE_READY:
        if (w->state != W_LEVEL) break;
        w->state = W_READY;
        w->ready_since = core_time_s();
        w->level_ms = (w->ready_since - w->authenticated_at) * 1e3;
        w->setup_bytes += w->net.bytes_in + w->net.bytes_out;
        net_sched_ready(&w->sched, WINDOW_PER_THREAD * w->threads);
        say(w, "ready (%u threads)", w->threads);
        w->last_failure[0] = 0; // a failure from now on is news
        publish(w->client);
        feed(w);
        return;
    case NET_TILE_RESULT:
        if (w->state != W_READY) break;
        return on_result(w, h->id, p, n);
    case NET_PONG: {
        // A ping's id is the time it was sent.
        net_pong m;
        char err[200];
        if (net_pong_read(p, n, &m, err, sizeof err)) {
            net_conn_close(&w->net, "%s", err);
            return;
        }
        uint64_t now = core_time_ns();
        if (h->id && h->id <= now) {
            w->rtt_ms = (double)(now - h->id) / 1e6;
            w->rate.rtt_s = w->rtt_ms * 1e-3;
        }
        w->queued = m.queued;
        return;
    }
    case NET_BYE: {
        net_text_msg m;
        char err[200];
        if (net_text_read(p, n, &m, err, sizeof err)) snprintf(m.text, sizeof m.text, "?");
        net_conn_close(&w->net, "bye (%s)", m.text);
        return;
    }
    default: break;
    }
    net_conn_close(&w->net, "an unexpected %s frame", net_type_name(h->type));
}

static void on_connected(uv_connect_t *req, int status)
{
    worker *w = req->data;
    net_client *c = w->client;
    if (status) {
        if (!w->logged_retry) say(w, "cannot connect: %s (trying again, at least every second)", uv_strerror(status));
        w->logged_retry = true;
        net_conn_close(&w->net, "%s", uv_strerror(status));
        return;
    }
    w->logged_retry = false;
    w->failed = false;
    w->connected_at = core_time_s();
    net_sched_connected(&w->sched, core_time_ns());
    net_conn_start(&w->net);
    net_conn_keepalive(&w->net, c->d.timeout_ms); // a cable pulled mid-write: the kernel gives up too
    snprintf(w->net.peer, sizeof w->net.peer, "%s", w->address);
    net_hs_init(&w->hs, NET_ROLE_ENGINE, c->key);
    net_hello m = { .role = NET_ROLE_ENGINE, .kernel = c->kernel };
    memcpy(m.pk, w->hs.pk, 32);
    memcpy(m.nonce, w->hs.nonce, 32);
    snprintf(m.name, sizeof m.name, "mirage %s", MIRAGE_VERSION);
    uint8_t buf[NET_HEADER_BYTES + 512];
    net_writer wr = { buf + NET_HEADER_BYTES, buf + sizeof buf, false };
    net_hello_write(&wr, &m);
    net_header_write(buf, NET_HELLO, 0);
    size_t len = (size_t)(wr.p - buf);
    net_hs_absorb(&w->hs, buf, len);
    net_conn_send(&w->net, NET_HELLO, 0, buf + NET_HEADER_BYTES, len - NET_HEADER_BYTES);
    w->state = W_HELLO;
    publish(c);
}

static void on_resolved(uv_getaddrinfo_t *req, int status, struct addrinfo *res)
{
    worker *w = req->data;
    net_client *c = w->client;
    if (c->stopping) {
        uv_freeaddrinfo(res);
        return;
    }
    if (status || !res) {
        if (!w->logged_retry)
            say(w, "cannot resolve %s: %s (trying again, at least every second)", w->host, uv_strerror(status));
        w->logged_retry = true;
        uv_freeaddrinfo(res);
        schedule_retry(w);
        return;
    }
    net_conn_init(&w->net, &c->loop, on_frame, on_conn_closed, w);
    w->conn_live = true;
    w->state = W_CONNECTING;
    w->connect.data = w;
    int rc = uv_tcp_connect(&w->connect, &w->net.tcp, res->ai_addr, on_connected);
    uv_freeaddrinfo(res);
    if (rc) net_conn_close(&w->net, "%s", uv_strerror(rc));
}

static void start_connect(worker *w)
{
    net_client *c = w->client;
    struct addrinfo hints = { .ai_family = AF_UNSPEC, .ai_socktype = SOCK_STREAM };
    w->state = W_RESOLVING;
    w->resolve.data = w;
    if (uv_getaddrinfo(&c->loop, &w->resolve, on_resolved, w->host, w->port, &hints)) schedule_retry(w);
}

static void on_wake(uv_async_t *a)
{
    net_client *c = a->data;
    for (uint32_t i = 0; i < c->worker_count; i++) {
        worker *w = &c->workers[i];
        if (atomic_exchange(&w->mismatch, false) && w->conn_live && !w->net.closing) {
            net_sched_mismatch(&w->sched);
            say(w, "a spot check failed: its tile differs from the same tile traced here (its tiles of the request traced here)");
            net_conn_close(&w->net, "a spot check failed");
        }
        feed(w);
    }
}

/* A system thread: a spot check of source's tile failed. */
static void on_mismatch(void *user, uint32_t source)
{
    net_client *c = user;
    if (source >= 1 && source <= c->worker_count) {
        atomic_store(&c->workers[source - 1].mismatch, true);
        uv_async_send(&c->wake);
    }
}

static void on_pump(uv_check_t *h)
{
    net_client *c = h->data;
    for (uint32_t i = 0; i < c->worker_count; i++)
        if (c->workers[i].sending && c->workers[i].conn_live) send_level_chunks(&c->workers[i]);
}

/* Every ping_ms: a ping to every worker past its handshake (its pong says
 * it is alive while it traces or loads a level). */
static void on_ping(uv_timer_t *t)
{
    net_client *c = t->data;
    for (uint32_t i = 0; i < c->worker_count; i++) {
        worker *w = &c->workers[i];
        if (w->conn_live && !w->net.closing && (w->state == W_READY || w->state == W_LEVEL))
            net_conn_send(&w->net, NET_PING, core_time_ns(), NULL, 0);
    }
    publish(c);
}

/* Every CHECK_MS: a worker heard nothing from for timeout_ms (dead, stopped,
 * cut off) or sitting on a tile past its deadline is let go, its tiles
 * re-issued. While a level is being sent, its chunks may hold the pongs up. */
static void on_check(uv_timer_t *t)
{
    net_client *c = t->data;
    uint64_t now = core_time_ns();
    for (uint32_t i = 0; i < c->worker_count; i++) {
        worker *w = &c->workers[i];
        if (!w->conn_live || w->net.closing || w->state < W_HELLO || w->state > W_READY) continue;
        uint32_t late = 0;
        switch (net_sched_check(&w->sched, now, w->sending, &late)) {
        case NET_SCHED_SILENT: net_conn_close(&w->net, "nothing heard for %u ms", w->sched.rules.timeout_ms); break;
        case NET_SCHED_LATE:
            net_conn_close(&w->net, "no result for tile %u within %u ms", late, w->sched.rules.deadline_ms);
            break;
        case NET_SCHED_OK: break;
        }
    }
}

/* Every HEDGE_MS (mirage): a worker with room looks for stragglers. */
static void on_hedge(uv_timer_t *t)
{
    net_client *c = t->data;
    for (uint32_t i = 0; i < c->worker_count; i++)
        if (net_sched_has_room(&c->workers[i].sched)) feed(&c->workers[i]);
}

static void on_closed_handle(uv_handle_t *h) { (void)h; }

static void on_stop(uv_async_t *a)
{
    net_client *c = a->data;
    c->stopping = true;
    for (uint32_t i = 0; i < c->worker_count; i++) {
        worker *w = &c->workers[i];
        if (w->conn_live) {
            if (w->state == W_READY || w->state == W_LEVEL) net_conn_send_text(&w->net, NET_BYE, 0, "the engine is stopping");
            net_conn_close(&w->net, "the engine is stopping");
        }
        uv_close((uv_handle_t *)&w->retry, on_closed_handle);
    }
    uv_close((uv_handle_t *)&c->wake, on_closed_handle);
    uv_close((uv_handle_t *)&c->stop, on_closed_handle);
    uv_close((uv_handle_t *)&c->ping, on_closed_handle);
    uv_close((uv_handle_t *)&c->check, on_closed_handle);
    uv_close((uv_handle_t *)&c->hedge, on_closed_handle);
    uv_close((uv_handle_t *)&c->pump, on_closed_handle);
}

bool net_scheduler_parse(const char *name, net_scheduler *out)
{
    if (!strcmp(name, "mirage")) *out = NET_SCHEDULER_MIRAGE;
    else if (!strcmp(name, "paper")) *out = NET_SCHEDULER_PAPER;
    else return false;
    return true;
}

const char *net_scheduler_name(net_scheduler s) { return s == NET_SCHEDULER_PAPER ? "paper" : "mirage"; }

static void wake_client(void *user) { uv_async_send(&((net_client *)user)->wake); }

static int loop_thread(void *arg)
{
    net_client *c = arg;
    uv_run(&c->loop, UV_RUN_DEFAULT);
    return 0;
}

/* "HOST:PORT" into w (an IPv6 host in brackets). */
static bool parse_address(const char *s, size_t n, worker *w)
{
    if (n == 0 || n >= sizeof w->address) return false;
    memcpy(w->address, s, n);
    w->address[n] = 0;
    char *colon = strrchr(w->address, ':');
    if (!colon || colon == w->address) return false;
    size_t hn = (size_t)(colon - w->address);
    const char *h = w->address;
    if (h[0] == '[') {
        if (hn < 3 || h[hn - 1] != ']') return false;
        h++;
        hn -= 2;
    }
    if (hn >= sizeof w->host) return false;
    memcpy(w->host, h, hn);
    w->host[hn] = 0;
    char *end;
    long port = strtol(colon + 1, &end, 10);
    if (*end || end == colon + 1 || port < 1 || port > 65535) return false;
    snprintf(w->port, sizeof w->port, "%ld", port);
    return true;
}

int net_client_start(const net_client_desc *d, net_client **out, char *err, size_t err_size)
{
    *out = NULL;
    if (net_crypto_init()) {
        snprintf(err, err_size, "--workers: libsodium cannot start");
        return CORE_EINVAL;
    }
    // A write to a worker that has gone is an error libuv reports, not a
    // signal that ends the engine (process-wide: nothing else here wants it).
    signal(SIGPIPE, SIG_IGN);
    net_client *c = core_calloc(1, sizeof *c);
    int rc = CORE_EINVAL;
    c->d = *d;
    if (!c->d.ping_ms) c->d.ping_ms = 250;
    if (!c->d.timeout_ms) c->d.timeout_ms = 1000;
    c->workers = core_calloc(MAX_WORKERS, sizeof *c->workers);
    for (const char *p = d->workers; *p;) {
        const char *e = strchr(p, ',');
        size_t n = e ? (size_t)(e - p) : strlen(p);
        if (c->worker_count == MAX_WORKERS) {
            snprintf(err, err_size, "--workers: more than %d workers", MAX_WORKERS);
            rc = CORE_EUSAGE;
            goto fail;
        }
        if (!parse_address(p, n, &c->workers[c->worker_count])) {
            snprintf(err, err_size, "--workers: \"%.*s\" is not HOST:PORT", (int)CORE_MIN(n, 80u), p);
            rc = CORE_EUSAGE;
            goto fail;
        }
        c->worker_count++;
        p += n + (e != NULL);
    }
    if (!c->worker_count) {
        snprintf(err, err_size, "--workers: no worker given");
        rc = CORE_EUSAGE;
        goto fail;
    }
    if (!d->key_file) {
        snprintf(err, err_size, "--workers: --key-file FILE is required (the workers' pre-shared key)");
        rc = CORE_EUSAGE;
        goto fail;
    }
    if ((rc = net_key_read(d->key_file, c->key, err, err_size))) goto fail;
    if ((rc = net_kernel_local(ray_isa_best(), &c->kernel, err, err_size))) goto fail;
    if ((rc = net_pack_level(d->scene, &c->pack, err, err_size))) goto fail;
    c->matrices = core_calloc(d->scene->mover_count ? d->scene->mover_count : 1, sizeof(float) * 16);
    c->stats = core_calloc(c->worker_count, sizeof *c->stats);
    mtx_init(&c->mtx, mtx_plain);
    cnd_init(&c->cnd);
    uv_loop_init(&c->loop);
    uv_async_init(&c->loop, &c->wake, on_wake);
    c->wake.data = c;
    uv_async_init(&c->loop, &c->stop, on_stop);
    c->stop.data = c;
    uv_timer_init(&c->loop, &c->ping);
    c->ping.data = c;
    uv_timer_start(&c->ping, on_ping, c->d.ping_ms, c->d.ping_ms);
    uv_timer_init(&c->loop, &c->check);
    c->check.data = c;
    uv_timer_start(&c->check, on_check, CHECK_MS, CHECK_MS);
    uv_timer_init(&c->loop, &c->hedge);
    c->hedge.data = c;
    if (c->d.scheduler == NET_SCHEDULER_MIRAGE) uv_timer_start(&c->hedge, on_hedge, HEDGE_MS, HEDGE_MS);
    uv_check_init(&c->loop, &c->pump);
    c->pump.data = c;
    uv_check_start(&c->pump, on_pump);
    for (uint32_t i = 0; i < c->worker_count; i++) {
        worker *w = &c->workers[i];
        w->client = c;
        net_sched_init(&w->sched, &(net_sched_rules){ .timeout_ms = c->d.timeout_ms });
        uv_timer_init(&c->loop, &w->retry);
        w->retry.data = w;
        start_connect(w);
    }
    publish(c);
    vob_system_set_listener(d->system, wake_client, c);
    vob_system_set_mismatch_listener(d->system, on_mismatch, c);
    if (thrd_create(&c->thread, loop_thread, c) != thrd_success) core_panic("cannot start the network thread");
    *out = c;
    return CORE_OK;

fail:
    sodium_memzero(c->key, sizeof c->key);
    core_free(c->pack.bytes);
    core_free(c->workers);
    core_free(c);
    return rc;
}

uint32_t net_client_wait(net_client *c, unsigned timeout_ms)
{
    uint64_t end = core_time_ns() + (uint64_t)timeout_ms * 1000000;
    mtx_lock(&c->mtx);
    while (c->settled < c->worker_count && core_cnd_wait_until(&c->cnd, &c->mtx, end) != thrd_timedout) {
    }
    uint32_t n = c->ready;
    mtx_unlock(&c->mtx);
    return n;
}

uint32_t net_client_stats(net_client *c, net_worker_stats *out, uint32_t max)
{
    mtx_lock(&c->mtx);
    memcpy(out, c->stats, CORE_MIN(max, c->worker_count) * sizeof *out);
    uint32_t n = c->worker_count;
    mtx_unlock(&c->mtx);
    return n;
}

bool net_client_stats_try(net_client *c, net_worker_stats *out, uint32_t max, uint32_t *count)
{
    if (mtx_trylock(&c->mtx) != thrd_success) return false;
    memcpy(out, c->stats, CORE_MIN(max, c->worker_count) * sizeof *out);
    *count = c->worker_count;
    mtx_unlock(&c->mtx);
    return true;
}

void net_client_stop(net_client *c)
{
    if (!c) return;
    vob_system_set_listener(c->d.system, NULL, NULL);
    vob_system_set_mismatch_listener(c->d.system, NULL, NULL);
    uv_async_send(&c->stop);
    thrd_join(c->thread, NULL);
    uv_run(&c->loop, UV_RUN_DEFAULT); // anything closing still
    uv_loop_close(&c->loop);
    vob_system_set_remote(c->d.system, 0);
    for (uint32_t i = 0; i < c->worker_count; i++) {
        give_back(&c->workers[i]);
        net_sched_free(&c->workers[i].sched);
    }
    mtx_destroy(&c->mtx);
    cnd_destroy(&c->cnd);
    sodium_memzero(c->key, sizeof c->key);
    core_free(c->pack.bytes);
    core_free(c->matrices);
    core_free(c->stats);
    core_free(c->workers);
    core_free(c);
}
