/* vob_system: local worker threads -- workers that happen to be in-process.
 *
 * Requests wait in a FIFO. Workers take the oldest up, pose the system's
 * own ray world for it (only while no request of another pose is being
 * traced), share its tiles among themselves, and the one that finishes the
 * last tile assembles the mesh and pushes the result. Up to VOB_ACTIVE
 * requests of one pose are traced at once: the next is taken up as soon as
 * every tile of those before it is handed out, so that a request's last
 * tiles, still out, leave no thread or worker idle. A request's tiles go
 * out dearest first, by what the tiles of its window cost the last time.
 * The render thread only copies a request in and pops results out: it
 * never waits on a worker. A result that finds the result queue full is
 * freed and its request reported lost (vob_system_lost), so that whoever
 * asked can ask again. Tiles may also be claimed by the cluster client
 * (vob_system_take_tile) and come back as blobs, which these threads read
 * and mesh like their own; the blobs picked for a spot check go to one
 * low-priority thread of their own, which traces the tile too and compares
 * (whatever the thread count: a spot check never takes a tracing thread
 * from the frame's tiles). Only vob_system_drain (sync mode) and
 * vob_system_lost_total may block the caller, and they count it
 * (core_lock).
 */
#include <math.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <threads.h>
#include <time.h>
#include <unistd.h>

#include "core.h"
#include "vob.h"

enum { TILE_FREE, TILE_LOCAL, TILE_REMOTE, TILE_BLOB, TILE_DONE };

/* A blob handed back for a tile of the request being traced. */
typedef struct received {
    uint64_t request;
    uint32_t index, source;
    bool spot;
    size_t len;
    struct received *next;
    uint8_t bytes[];
} received;

/* What a window's tiles cost the last time it was traced: the rays each
 * tile of its grid took. The next request of the window hands its tiles
 * out dearest first by it (a view moves a little between requests), so
 * that the request does not end waiting on one dear tile taken last. */
#define COST_MAPS 32
typedef struct cost_map {
    uint64_t window, used;        /* used: the last request that took it up (0: the slot is empty) */
    uint32_t layer;
    int32_t x0, y0;
    uint32_t spacing, tx, ty;     /* the grid measured: its origin, spacing and tiles across and down */
    uint32_t *rays;               /* tx * ty */
} cost_map;

/* A request being traced: its tiles and where each one is. */
#define VOB_ACTIVE 4              /* requests traced at once, at most (one pose) */
#define MAX_LOADS 64              /* workers' loads kept for the tail rule */
#define TAIL_RECHECK_NS 2000000   /* a thread the tail rule kept off a tile looks again after this */
typedef struct active {
    vob_request req;
    vob_tile *tiles;
    uint8_t *state;               /* per tile: TILE_FREE, _LOCAL, _REMOTE, _BLOB, _DONE */
    uint32_t *source;             /* per tile: the worker whose blob it is (0: traced here) */
    uint8_t *holders;             /* per TILE_REMOTE tile: the workers that hold it (2: hedged) */
    uint32_t *order, *rank;       /* the tiles, dearest first (by the window's cost map); each tile's place */
    uint32_t *cost;               /* per tile: its predicted rays (the cost map's; 0: none) */
    uint64_t bad_sources;         /* bit s - 1: source s failed a spot check in this request */
    uint32_t tile_count, next_tile, tiles_done, free_tiles; /* next_tile: a place in order */
    uint64_t free_cost;           /* the free tiles' costs, summed */
    uint64_t started_ns;
    bool shareable;               /* its tiles may be handed out (vob_system_take_tile) */
} active;

typedef struct pending {
    vob_request req;
    double time;
    uint64_t version;
    float (*matrix)[16];
} pending;

struct vob_system {
    const scn_scene *scene;
    ray_world *rays;
    scn_pose pose;
    uint32_t *tri_portal;
    vob_ctx ctx;
    vob_shadow *shadow;           /* the classification the workers use (ctx.shadow) */
    _Atomic(vob_shadow *) incoming; /* handed over, not yet taken up */

    mtx_t mtx;
    cnd_t cnd;
    bool stop;
    pending *queue;
    uint32_t queue_cap, queue_head, queue_count;

    /* the requests being traced, oldest first */
    active *act[VOB_ACTIVE];
    uint32_t active_count;
    uint32_t assembling;

    /* tiles traced elsewhere */
    received *blobs;              /* blobs waiting to be read, oldest first */
    received *spot_blobs;         /* blobs to be spot-checked (the spot thread's), oldest first */
    uint32_t remote_workers;
    bool remote_only;
    double pace;                  /* rays per second, all tracing threads together (0: unpaced) */
    void (*listener)(void *user);
    void *listener_user;
    uint64_t local_tiles, refused_blobs, spot_checked, spot_failed, hedged;
    void (*mismatch)(void *user, uint32_t source);
    void *mismatch_user;

    core_queue *results;
    uint64_t *lost;               /* requests whose result was dropped, not yet taken */
    uint32_t lost_count, lost_cap;
    uint64_t lost_total;
    thrd_t *threads;
    uint32_t thread_count;
    thrd_t spot_thread;
    cost_map costs[COST_MAPS];
    uint64_t cost_clock;
    /* the local threads as one more worker (the tail rule) */
    vob_load loads[MAX_LOADS];    /* the ready workers' (vob_system_set_loads) */
    uint32_t load_count;
    uint64_t local_rays;          /* traced by these threads, over local_busy_s */
    double local_busy_s, local_backlog;
};

/* Hands a result over, or (queue full) frees it and notes its request lost.
 * Called without the lock. */
static void deliver(vob_system *v, vob_result *res)
{
    if (core_queue_push(v->results, res) == CORE_OK) return;
    uint64_t id = res->request;
    vob_result_free(res);
    mtx_lock(&v->mtx);
    if (v->lost_count == v->lost_cap) {
        // Never more than the requests in flight: grow rather than lose the note.
        size_t cap = v->lost_cap;
        v->lost = core_grow(v->lost, sizeof *v->lost, v->lost_count + 1, &cap);
        v->lost_cap = (uint32_t)cap;
    }
    v->lost[v->lost_count++] = id;
    v->lost_total++;
    mtx_unlock(&v->mtx);
}

/* The place in a's order of its next free tile from the hint on, or tile_count. */
static uint32_t next_free(active *a)
{
    while (a->next_tile < a->tile_count && a->state[a->order[a->next_tile]] != TILE_FREE) a->next_tile++;
    return a->next_tile;
}

static bool has_free(active *a) { return next_free(a) < a->tile_count; }

/* Claims a's next free tile (has_free found one). */
static uint32_t claim(active *a, uint8_t state)
{
    uint32_t idx = a->order[a->next_tile++];
    a->state[idx] = state;
    a->free_tiles--;
    a->free_cost -= a->cost[idx];
    return idx;
}

/* The request being traced with this id, or NULL (finished, or never). */
static active *find_active(vob_system *v, uint64_t id)
{
    for (uint32_t i = 0; i < v->active_count; i++)
        if (v->act[i]->req.id == id) return v->act[i];
    return NULL;
}

static cost_map *find_costs(vob_system *v, const vob_request *r)
{
    for (int i = 0; i < COST_MAPS; i++)
        if (v->costs[i].used && v->costs[i].window == r->window && v->costs[i].layer == (uint32_t)r->layer)
            return &v->costs[i];
    return NULL;
}

static void tile_grid(const vob_request *r, uint32_t *tx, uint32_t *ty)
{
    uint32_t nx, ny;
    vob_grid_size(r, &nx, &ny);
    *tx = (nx - 1 + VOB_TILE - 1) / VOB_TILE;
    *ty = (ny - 1 + VOB_TILE - 1) / VOB_TILE;
}

/* The finished request's tiles' rays into its window's cost map (lock held). */
static void note_costs(vob_system *v, const vob_request *r, const vob_tile *tiles, uint32_t n)
{
    cost_map *m = find_costs(v, r);
    if (!m) { // the slot used longest ago
        m = &v->costs[0];
        for (int i = 1; i < COST_MAPS; i++)
            if (v->costs[i].used < m->used) m = &v->costs[i];
    }
    m->window = r->window;
    m->layer = (uint32_t)r->layer;
    m->used = ++v->cost_clock;
    m->x0 = r->x0;
    m->y0 = r->y0;
    m->spacing = r->spacing;
    tile_grid(r, &m->tx, &m->ty);
    CORE_ASSERT(m->tx * m->ty == n);
    m->rays = core_realloc(m->rays, n * sizeof *m->rays);
    for (uint32_t i = 0; i < n; i++) m->rays[i] = (uint32_t)CORE_MIN(tiles[i].rays, (uint64_t)UINT32_MAX);
}

typedef struct tile_cost {
    uint32_t cost, index;
} tile_cost;

static int dearest_first(const void *a, const void *b)
{
    const tile_cost *x = a, *y = b;
    if (x->cost != y->cost) return x->cost > y->cost ? -1 : 1;
    return (x->index > y->index) - (x->index < y->index);
}

/* a's order and rank: its tiles dearest first by the cost of the measured
 * tile under each one's centre (in index order without a map, and for
 * ties). Lock held. */
static void order_tiles(vob_system *v, active *a)
{
    uint32_t n = a->tile_count;
    for (uint32_t i = 0; i < n; i++) a->order[i] = i;
    const cost_map *m = find_costs(v, &a->req);
    if (m) {
        tile_cost *tc = core_malloc(n * sizeof *tc);
        uint32_t tx, ty;
        tile_grid(&a->req, &tx, &ty);
        double cell = (double)a->req.spacing * VOB_TILE, mcell = (double)m->spacing * VOB_TILE;
        for (uint32_t i = 0; i < n; i++) {
            double px = a->req.x0 + ((i % tx) + 0.5) * cell, py = a->req.y0 + ((i / tx) + 0.5) * cell;
            double mx = CORE_CLAMP(floor((px - m->x0) / mcell), 0.0, (double)m->tx - 1);
            double my = CORE_CLAMP(floor((py - m->y0) / mcell), 0.0, (double)m->ty - 1);
            tc[i] = (tile_cost){ m->rays[(uint32_t)my * m->tx + (uint32_t)mx], i };
            a->cost[i] = tc[i].cost;
        }
        qsort(tc, n, sizeof *tc, dearest_first);
        for (uint32_t i = 0; i < n; i++) a->order[i] = tc[i].index;
        core_free(tc);
    }
    for (uint32_t k = 0; k < n; k++) {
        a->rank[a->order[k]] = k;
        a->free_cost += a->cost[k];
    }
}

/* A request taken up: its tiles, every one free, in order (lock held). */
static active *active_new(vob_system *v, const vob_request *r)
{
    active *a = core_calloc(1, sizeof *a);
    a->req = *r;
    a->tile_count = vob_tile_count(r);
    CORE_ASSERT(a->tile_count > 0); // vob_request_check: a window of a pixel at least
    uint32_t n = a->tile_count;
    a->tiles = core_malloc(n * sizeof *a->tiles);
    a->state = core_calloc(n, 1);
    a->source = core_calloc(n, sizeof *a->source);
    a->holders = core_calloc(n, 1);
    a->order = core_malloc(n * sizeof *a->order);
    a->rank = core_malloc(n * sizeof *a->rank);
    a->cost = core_calloc(n, sizeof *a->cost);
    a->free_tiles = n;
    a->started_ns = core_time_ns();
    // Lights from the classification are this machine's alone.
    a->shareable = !(r->lit && r->shadows && r->shadow_version);
    order_tiles(v, a);
    return a;
}

/* Frees a and its tiles (its traced ones released when `release`). */
static void active_free(active *a, bool release)
{
    if (release)
        for (uint32_t i = 0; i < a->tile_count; i++)
            if (a->state[i] == TILE_DONE) vob_tile_release(&a->tiles[i]);
    core_free(a->tiles);
    core_free(a->state);
    core_free(a->source);
    core_free(a->holders);
    core_free(a->order);
    core_free(a->rank);
    core_free(a->cost);
    core_free(a);
}

/* Tile i is to be traced again, here or elsewhere (lock held). */
static void free_tile(active *a, uint32_t i)
{
    a->state[i] = TILE_FREE;
    a->source[i] = 0;
    a->holders[i] = 0;
    a->free_tiles++;
    a->free_cost += a->cost[i];
    if (a->rank[i] < a->next_tile) a->next_tile = a->rank[i];
}

/* The client's wake-up, called with the lock held (it only signals its
 * loop), so that once vob_system_set_listener(NULL) returns no call is left
 * running. */
static void notify(vob_system *v)
{
    if (v->listener) v->listener(v->listener_user);
}

static void free_blobs(received **list)
{
    for (received *b = *list, *next; b; b = next) {
        next = b->next;
        core_free(b);
    }
    *list = NULL;
}

/* Drops the blobs of request `id` from a list (of tiles traced here meanwhile). */
static void drop_blobs(received **list, uint64_t id)
{
    while (*list)
        if ((*list)->request == id) {
            received *b = *list;
            *list = b->next;
            core_free(b);
        } else {
            list = &(*list)->next;
        }
}

/* A tile of a is done (lock held): the last one assembles the result, the
 * lock let go meanwhile. */
static void tile_done(vob_system *v, active *a)
{
    if (++a->tiles_done < a->tile_count) return;
    uint32_t k = 0;
    while (v->act[k] != a) k++;
    memmove(&v->act[k], &v->act[k + 1], (v->active_count - k - 1) * sizeof *v->act);
    v->active_count--;
    note_costs(v, &a->req, a->tiles, a->tile_count);
    drop_blobs(&v->blobs, a->req.id);
    drop_blobs(&v->spot_blobs, a->req.id);
    v->assembling++;
    cnd_broadcast(&v->cnd); // the next request may be taken up
    mtx_unlock(&v->mtx);
    uint64_t t1 = core_time_ns();
    vob_result *res = vob_assemble(&v->ctx, &a->req, a->tiles, a->tile_count);
    res->trace_ms = (double)(t1 - a->started_ns) * 1e-6;
    active_free(a, true);
    deliver(v, res);
    mtx_lock(&v->mtx);
    v->assembling--;
    cnd_broadcast(&v->cnd);
}

/* Whether tile t written as a blob is exactly blob. */
static bool same_blob(const vob_tile *t, const uint8_t *blob, size_t len)
{
    size_t n = vob_tile_blob_size(t);
    if (n != len) return false;
    uint8_t *mine = core_malloc(n);
    vob_tile_write(t, mine);
    bool same = memcmp(mine, blob, n) == 0;
    core_free(mine);
    return same;
}

static uint64_t source_bit(uint32_t source) { return source >= 1 && source <= 64 ? 1ull << (source - 1) : 0; }

/* A spot check of a tile of a failed (lock held): every other tile of that
 * source in the request is traced again here, and the mismatch listener
 * hears of it. */
static void distrust(vob_system *v, active *a, uint32_t source, uint32_t except)
{
    a->bad_sources |= source_bit(source);
    for (uint32_t i = 0; i < a->tile_count; i++) {
        if (i == except || a->source[i] != source) continue;
        if (a->state[i] == TILE_DONE) {
            vob_tile_release(&a->tiles[i]);
            a->tiles_done--;
        }
        // A blob of it still queued is dropped when its turn comes (state FREE).
        if (a->state[i] == TILE_DONE || a->state[i] == TILE_BLOB) free_tile(a, i);
    }
    v->spot_failed++;
    // Under the lock, as notify: the listener only flags and signals.
    if (v->mismatch) v->mismatch(v->mismatch_user, source);
    cnd_broadcast(&v->cnd);
}

/* Reads and meshes a blob into a (lock not held); one that fails is traced
 * here, and a spot-checked one is traced here too and compared. Returns
 * false when the spot check failed (the tile holds the local trace then). */
static bool take_blob(vob_system *v, active *a, received *b)
{
    const vob_request *req = &a->req;
    vob_tile *tile = &a->tiles[b->index];
    char err[256];
    bool refused = vob_tile_read(v->scene, req, b->index, b->bytes, b->len, tile, err, sizeof err) != CORE_OK;
    bool same = true;
    if (refused) {
        core_log(CORE_LOG_WARN, "vob", "a worker's tile %u refused (traced here): %s", b->index, err);
        vob_trace_tile(&v->ctx, req, b->index, tile);
    } else if (b->spot) {
        vob_tile mine;
        vob_trace_tile(&v->ctx, req, b->index, &mine);
        same = same_blob(&mine, b->bytes, b->len);
        if (!same) {
            core_log(CORE_LOG_WARN, "vob", "worker %u's tile %u differs from the same tile traced here", b->source,
                     b->index);
            vob_tile_release(tile);
            *tile = mine;
        } else {
            vob_tile_release(&mine);
        }
    }
    vob_mesh_tile(&v->ctx, req, tile);
    mtx_lock(&v->mtx);
    v->refused_blobs += refused;
    v->local_tiles += refused || !same;
    v->spot_checked += b->spot && !refused;
    mtx_unlock(&v->mtx);
    return same;
}

/* Reads, checks and meshes a blob the list gave up (lock held, let go
 * meanwhile), or drops it: of a request finished meanwhile, or of a source
 * that failed a spot check meanwhile (its tile is traced here then). */
static void use_blob(vob_system *v, received *b)
{
    uint32_t idx = b->index, source = b->source;
    active *a = find_active(v, b->request);
    if (!a) { // of a request finished meanwhile
        core_free(b);
        return;
    }
    if (a->state[idx] != TILE_BLOB || (a->bad_sources & source_bit(source))) {
        if (a->state[idx] == TILE_BLOB) free_tile(a, idx);
        cnd_broadcast(&v->cnd);
        core_free(b);
        return;
    }
    a->state[idx] = TILE_LOCAL; // being read: nobody else touches it (a lives on meanwhile)
    mtx_unlock(&v->mtx);
    bool trusted = take_blob(v, a, b);
    core_free(b);
    mtx_lock(&v->mtx);
    if (trusted && (a->bad_sources & source_bit(source))) {
        // Found faulty while this one was read: not to be trusted either.
        vob_tile_release(&a->tiles[idx]);
        free_tile(a, idx);
        cnd_broadcast(&v->cnd);
        return;
    }
    a->state[idx] = TILE_DONE;
    a->source[idx] = trusted ? source : 0;
    if (!trusted) distrust(v, a, source, idx);
    tile_done(v, a);
}

/* use_blob on the oldest blob of a list (not empty; lock held). */
static void use_next_blob(vob_system *v, received **list)
{
    received *b = *list;
    *list = b->next;
    use_blob(v, b);
}

/* With a pace, when a tile of `rays` begun at t0 may be done: rays /
 * (pace / threads) seconds on, each thread keeping its share of the rate on
 * a clock of its own (*paced) that runs on from its last tile's end while
 * it has been busy since (a late wake-up is made up by the next tile). */
static uint64_t paced_until(const vob_system *v, uint64_t rays, uint64_t t0, uint64_t *paced)
{
    uint64_t start = t0 < *paced + 2000000 ? *paced : t0; // busy on, or idle in between (no credit)
    *paced = start + (uint64_t)((double)rays / (v->pace / v->thread_count) * 1e9);
    return *paced;
}

/* The spot thread: spot-checked blobs only, at a low priority. */
static int spot_worker(void *arg)
{
    vob_system *v = arg;
    // Linux: a thread's nice value is its own (best effort: none is fine).
    (void)setpriority(PRIO_PROCESS, (id_t)syscall(SYS_gettid), 10);
    ray_thread_init();
    mtx_lock(&v->mtx);
    while (!v->stop) {
        if (v->spot_blobs) {
            use_next_blob(v, &v->spot_blobs);
            continue;
        }
        cnd_wait(&v->cnd, &v->mtx);
    }
    mtx_unlock(&v->mtx);
    return 0;
}

bool vob_tail_take(vob_load self, double next, double left, const vob_load *others, uint32_t count)
{
    if (!(self.rays_per_s > 0)) return true; // not measured yet
    double eta = (self.backlog_rays + next) / self.rays_per_s, best = eta;
    double rate = self.rays_per_s, work = left + self.backlog_rays;
    for (uint32_t i = 0; i < count; i++) {
        const vob_load *o = &others[i];
        if (!(o->rays_per_s > 0)) continue;
        rate += o->rays_per_s;
        work += o->backlog_rays;
        best = CORE_MIN(best, (o->backlog_rays + next) / o->rays_per_s);
    }
    return eta <= CORE_MAX(work / rate, best);
}

/* The local threads' rate together, measured (0: not yet). */
static double local_rate(const vob_system *v)
{
    return v->local_busy_s > 0 ? (double)v->local_rays / v->local_busy_s * v->thread_count : 0;
}

/* The tail rule for an idle local thread and a's next free tile (lock
 * held), against the workers' loads and the other local threads. */
static bool local_may_take(const vob_system *v, const active *a)
{
    double rate = local_rate(v), next = a->cost[a->order[a->next_tile]], left = 0;
    if (!a->shareable || !v->remote_workers || !v->load_count || rate <= 0 || next <= 0) return true;
    for (uint32_t i = 0; i < v->active_count; i++)
        if (v->act[i]->shareable) left += (double)v->act[i]->free_cost;
    vob_load others[MAX_LOADS + 1];
    memcpy(others, v->loads, v->load_count * sizeof *others);
    uint32_t n = v->load_count;
    if (v->thread_count > 1) // the other local threads, as one
        others[n++] = (vob_load){ rate * (v->thread_count - 1) / v->thread_count, v->local_backlog };
    return vob_tail_take((vob_load){ rate / v->thread_count, 0 }, next, left, others, n);
}

/* The oldest request being traced with a free tile this system's threads
 * may trace, or NULL. remote_only: they trace while no worker can (none
 * connected, or one failed a spot check in that request). A shared tile
 * the tail rule leaves to a worker sets *kept. */
static active *local_work(vob_system *v, bool *kept)
{
    *kept = false;
    for (uint32_t i = 0; i < v->active_count; i++) {
        active *a = v->act[i];
        bool may = !(v->remote_only && v->remote_workers > 0 && a->shareable && !a->bad_sources);
        if (!may || !has_free(a)) continue;
        if (local_may_take(v, a)) return a;
        *kept = true;
    }
    return NULL;
}

/* Whether the next queued request may be taken up now (lock held). With
 * none being traced, once nothing of the last is in use (a new pose or
 * classification may be set up). Beside others, only when every one of
 * theirs is handed out already (the oldest first), there is room, and it
 * needs neither: same pose, no classification waiting, so that workers
 * start on it while the others' last tiles are out. */
static bool may_take_up(vob_system *v)
{
    if (!v->queue_count || v->active_count == VOB_ACTIVE) return false;
    if (!v->active_count) return v->assembling == 0;
    for (uint32_t i = 0; i < v->active_count; i++)
        if (has_free(v->act[i])) return false;
    const pending *p = &v->queue[v->queue_head];
    return p->version == v->pose.version && atomic_load(&v->incoming) == NULL;
}

/* Takes up the next queued request (may_take_up said so; lock held). */
static void take_up(vob_system *v)
{
    if (!v->active_count) {
        // Nothing of the previous request is in use: take up a new
        // classification, pose the ray world for this one.
        vob_shadow *sh = atomic_exchange(&v->incoming, NULL);
        if (sh) {
            vob_shadow_free(v->shadow);
            v->shadow = sh;
            v->ctx.shadow = sh;
        }
    }
    pending *p = &v->queue[v->queue_head];
    v->queue_head = (v->queue_head + 1) % v->queue_cap;
    v->queue_count--;
    if (p->version != v->pose.version) {
        CORE_ASSERT(!v->active_count);
        memcpy(v->pose.matrix, p->matrix, sizeof(float) * 16 * v->pose.mover_count);
        v->pose.version = p->version;
        v->pose.time = p->time;
        ray_world_set_pose(v->rays, &v->pose);
    }
    active *a = active_new(v, &p->req);
    v->act[v->active_count++] = a;
    cnd_broadcast(&v->cnd);
    if (a->shareable && v->remote_workers > 0) notify(v);
}

/* A local thread is through tile idx of a, begun at t0 (lock held). */
static void local_done(vob_system *v, active *a, uint32_t idx, uint64_t t0)
{
    a->state[idx] = TILE_DONE;
    v->local_tiles++;
    v->local_backlog = CORE_MAX(0.0, v->local_backlog - (double)a->cost[idx]);
    v->local_rays += a->tiles[idx].rays;
    v->local_busy_s += (double)(core_time_ns() - t0) * 1e-9;
}

static int worker(void *arg)
{
    vob_system *v = arg;
    ray_thread_init();
    // Paced, a traced tile is held until its time, the thread reading
    // blobs meanwhile (a pace slows tracing, not the meshing of others' tiles).
    active *held = NULL;
    uint32_t held_tile = 0;
    uint64_t held_until = 0, held_t0 = 0, paced = 0;
    bool kept = false;
    mtx_lock(&v->mtx);
    while (!v->stop) {
        if (v->blobs) {
            use_next_blob(v, &v->blobs);
            continue;
        }
        if (held) {
            if (core_time_ns() < held_until) {
                core_cnd_wait_until(&v->cnd, &v->mtx, held_until);
                continue;
            }
            active *a = held;
            local_done(v, a, held_tile, held_t0);
            held = NULL;
            tile_done(v, a);
            continue;
        }
        active *a = local_work(v, &kept);
        if (a) {
            uint32_t idx = claim(a, TILE_LOCAL);
            vob_tile *tile = &a->tiles[idx];
            v->local_backlog += (double)a->cost[idx];
            mtx_unlock(&v->mtx);
            uint64_t t0 = core_time_ns();
            vob_trace_tile(&v->ctx, &a->req, idx, tile);
            vob_mesh_tile(&v->ctx, &a->req, tile);
            mtx_lock(&v->mtx);
            if (v->pace > 0) {
                held = a;
                held_tile = idx;
                held_t0 = t0;
                held_until = paced_until(v, tile->rays, t0, &paced);
                continue;
            }
            local_done(v, a, idx, t0);
            tile_done(v, a);
            continue;
        }
        if (may_take_up(v)) {
            take_up(v);
            continue;
        }
        // A tile the tail rule left to a worker: look again shortly, the
        // loads may have changed (nothing signals that).
        if (kept) core_cnd_wait_until(&v->cnd, &v->mtx, core_time_ns() + TAIL_RECHECK_NS);
        else cnd_wait(&v->cnd, &v->mtx);
    }
    if (held) vob_tile_release(&held->tiles[held_tile]); // stopped while it waited for its time
    mtx_unlock(&v->mtx);
    return 0;
}

/* Tile idx of a, as a worker is to trace it (lock held). */
static void remote_tile(const vob_system *v, const active *a, uint32_t idx, vob_remote_tile *out)
{
    out->req = a->req;
    out->index = idx;
    out->cost = a->cost[idx];
    out->oldest = v->act[0]->req.id;
    out->pose_time = v->pose.time;
    out->pose_version = v->pose.version;
    out->mover_count = v->pose.mover_count;
    memcpy(out->matrices, v->pose.matrix, sizeof(float) * 16 * v->pose.mover_count);
}

/* The oldest request being traced whose next free tile `source` may take, or NULL. */
static active *remote_work(vob_system *v, uint32_t source)
{
    for (uint32_t i = 0; i < v->active_count; i++) {
        active *a = v->act[i];
        if (a->shareable && !(a->bad_sources & source_bit(source)) && has_free(a)) return a;
    }
    return NULL;
}

bool vob_system_take_tile(vob_system *v, uint32_t source, vob_remote_tile *out)
{
    mtx_lock(&v->mtx);
    active *a = remote_work(v, source);
    if (a) {
        uint32_t idx = claim(a, TILE_REMOTE);
        a->holders[idx] = 1;
        remote_tile(v, a, idx, out);
        if (!a->free_tiles && v->queue_count) cnd_broadcast(&v->cnd); // the next may be taken up
    }
    mtx_unlock(&v->mtx);
    return a != NULL;
}

bool vob_system_hedge_tile(vob_system *v, uint64_t request, uint32_t index, uint32_t source, vob_remote_tile *out)
{
    mtx_lock(&v->mtx);
    active *a = find_active(v, request);
    bool got = a && index < a->tile_count && a->state[index] == TILE_REMOTE && a->holders[index] == 1 &&
               !(a->bad_sources & source_bit(source));
    if (got) {
        a->holders[index] = 2;
        v->hedged++;
        remote_tile(v, a, index, out);
    }
    mtx_unlock(&v->mtx);
    return got;
}

void vob_system_put_tile(vob_system *v, uint64_t request, uint32_t index, const uint8_t *blob, size_t len,
                         uint32_t source, bool spot)
{
    received *b = core_malloc(sizeof *b + len);
    b->request = request;
    b->index = index;
    b->source = source;
    b->spot = spot;
    b->len = len;
    b->next = NULL;
    memcpy(b->bytes, blob, len);
    mtx_lock(&v->mtx);
    active *a = find_active(v, request);
    if (!a || index >= a->tile_count || a->state[index] != TILE_REMOTE) {
        mtx_unlock(&v->mtx);
        core_free(b);
        return;
    }
    if (a->bad_sources & source_bit(source)) { // failed a spot check in this request: traced here
        free_tile(a, index);
        cnd_broadcast(&v->cnd);
        mtx_unlock(&v->mtx);
        core_free(b);
        return;
    }
    a->state[index] = TILE_BLOB;
    a->source[index] = source;
    received **p = spot ? &v->spot_blobs : &v->blobs;
    while (*p) p = &(*p)->next;
    *p = b;
    cnd_broadcast(&v->cnd);
    mtx_unlock(&v->mtx);
}

void vob_system_set_loads(vob_system *v, const vob_load *loads, uint32_t count)
{
    mtx_lock(&v->mtx);
    v->load_count = CORE_MIN(count, (uint32_t)MAX_LOADS);
    memcpy(v->loads, loads, v->load_count * sizeof *loads);
    mtx_unlock(&v->mtx);
}

uint32_t vob_system_free_tiles(vob_system *v, uint64_t *cost, uint32_t *next, vob_load *local)
{
    mtx_lock(&v->mtx);
    if (local) {
        bool may = !(v->remote_only && v->remote_workers > 0);
        *local = (vob_load){ may ? local_rate(v) : 0, v->local_backlog };
    }
    uint32_t n = 0;
    bool first = true;
    *cost = 0;
    *next = 0;
    for (uint32_t i = 0; i < v->active_count; i++) {
        active *a = v->act[i];
        if (!a->shareable || !has_free(a)) continue;
        if (first) *next = a->cost[a->order[a->next_tile]];
        first = false;
        n += a->free_tiles;
        *cost += a->free_cost;
    }
    mtx_unlock(&v->mtx);
    return n;
}

void vob_system_return_tile(vob_system *v, uint64_t request, uint32_t index)
{
    mtx_lock(&v->mtx);
    active *a = find_active(v, request);
    // A hedged tile stays out while its other holder has it.
    if (a && index < a->tile_count && a->state[index] == TILE_REMOTE && --a->holders[index] == 0) {
        free_tile(a, index);
        cnd_broadcast(&v->cnd);
    }
    mtx_unlock(&v->mtx);
}

void vob_system_set_remote(vob_system *v, uint32_t workers)
{
    mtx_lock(&v->mtx);
    v->remote_workers = workers;
    cnd_broadcast(&v->cnd);
    bool free = false;
    for (uint32_t i = 0; i < v->active_count; i++) free |= v->act[i]->shareable && v->act[i]->free_tiles > 0;
    if (workers > 0 && free) notify(v);
    mtx_unlock(&v->mtx);
}

void vob_system_set_listener(vob_system *v, void (*fn)(void *user), void *user)
{
    mtx_lock(&v->mtx);
    v->listener = fn;
    v->listener_user = user;
    mtx_unlock(&v->mtx);
}

void vob_system_set_mismatch_listener(vob_system *v, void (*fn)(void *user, uint32_t source), void *user)
{
    mtx_lock(&v->mtx);
    v->mismatch = fn;
    v->mismatch_user = user;
    mtx_unlock(&v->mtx);
}

static vob_system_counts counts(const vob_system *v) // lock held
{
    return (vob_system_counts){ .local_tiles = v->local_tiles, .refused_blobs = v->refused_blobs,
                                .spot_checks = v->spot_checked, .spot_check_failures = v->spot_failed,
                                .hedged = v->hedged };
}

vob_system_counts vob_system_get_counts(vob_system *v)
{
    mtx_lock(&v->mtx);
    vob_system_counts c = counts(v);
    mtx_unlock(&v->mtx);
    return c;
}

bool vob_system_try_counts(vob_system *v, vob_system_counts *out)
{
    if (mtx_trylock(&v->mtx) != thrd_success) return false;
    *out = counts(v);
    mtx_unlock(&v->mtx);
    return true;
}

int vob_system_create(const scn_scene *s, const vob_system_desc *d, vob_system **out, char *err, size_t err_size)
{
    *out = NULL;
    vob_system *v = core_calloc(1, sizeof *v);
    v->scene = s;
    unsigned embree_threads = 1;
    if (ray_world_create(s, embree_threads, &v->rays, err, err_size)) {
        core_free(v);
        return CORE_EEMBREE;
    }
    scn_pose_init(&v->pose, s);
    ray_world_set_pose(v->rays, &v->pose);
    v->pose.version = 0; // no request's pose yet: the first one is applied whatever its version
    v->tri_portal = vob_tri_portals(s);
    v->ctx = (vob_ctx){ .scene = s, .rays = v->rays, .pose = &v->pose, .tri_portal = v->tri_portal };
    mtx_init(&v->mtx, mtx_plain);
    cnd_init(&v->cnd);
    v->queue_cap = d && d->queue ? d->queue : 16;
    v->queue = core_calloc(v->queue_cap, sizeof *v->queue);
    for (uint32_t i = 0; i < v->queue_cap; i++)
        v->queue[i].matrix = core_calloc(s->mover_count ? s->mover_count : 1, sizeof(float) * 16);
    v->results = core_queue_create(d && d->results ? d->results : v->queue_cap * 2 + 2);
    v->remote_only = d && d->remote_only;
    v->pace = d ? d->pace : 0;
    uint32_t n = d ? d->threads : 0;
    if (!n) n = core_cpu_count() > 1 ? core_cpu_count() - 1 : 1;
    v->thread_count = CORE_MIN(n, 64u);
    v->threads = core_calloc(v->thread_count, sizeof *v->threads);
    for (uint32_t i = 0; i < v->thread_count; i++)
        if (thrd_create(&v->threads[i], worker, v) != thrd_success) core_panic("cannot start a worker thread");
    if (thrd_create(&v->spot_thread, spot_worker, v) != thrd_success) core_panic("cannot start the spot-check thread");
    *out = v;
    return CORE_OK;
}

void vob_system_destroy(vob_system *v)
{
    if (!v) return;
    mtx_lock(&v->mtx);
    v->stop = true;
    cnd_broadcast(&v->cnd);
    mtx_unlock(&v->mtx);
    for (uint32_t i = 0; i < v->thread_count; i++) thrd_join(v->threads[i], NULL);
    thrd_join(v->spot_thread, NULL);
    void *item;
    while (core_queue_try_pop(v->results, &item)) vob_result_free(item);
    core_queue_destroy(v->results);
    core_free(v->lost);
    for (uint32_t i = 0; i < v->queue_cap; i++) core_free(v->queue[i].matrix);
    core_free(v->queue);
    for (uint32_t i = 0; i < v->active_count; i++) active_free(v->act[i], true);
    for (int i = 0; i < COST_MAPS; i++) core_free(v->costs[i].rays);
    free_blobs(&v->blobs);
    free_blobs(&v->spot_blobs);
    core_free(v->threads);
    core_free(v->tri_portal);
    vob_shadow_free(v->shadow);
    vob_shadow_free(atomic_load(&v->incoming));
    scn_pose_deinit(&v->pose);
    ray_world_destroy(v->rays);
    mtx_destroy(&v->mtx);
    cnd_destroy(&v->cnd);
    core_free(v);
}

int vob_system_submit(vob_system *v, const vob_request *r, const scn_pose *pose, char *err, size_t err_size)
{
    char buf[256];
    if (vob_request_check(v->scene, r, err ? err : buf, err ? err_size : sizeof buf)) return CORE_EINVAL;
    // The render thread never waits on a worker: a held lock is a full queue.
    if (mtx_trylock(&v->mtx) != thrd_success) return CORE_EAGAIN;
    if (v->queue_count == v->queue_cap) {
        mtx_unlock(&v->mtx);
        return CORE_EAGAIN;
    }
    pending *p = &v->queue[(v->queue_head + v->queue_count) % v->queue_cap];
    p->req = *r;
    p->version = pose->version;
    p->time = pose->time;
    memcpy(p->matrix, pose->matrix, sizeof(float) * 16 * pose->mover_count);
    v->queue_count++;
    cnd_broadcast(&v->cnd);
    mtx_unlock(&v->mtx);
    return CORE_OK;
}

vob_result *vob_system_poll(vob_system *v)
{
    void *item;
    return core_queue_pop_nowait(v->results, &item) ? item : NULL;
}

void vob_system_drain(vob_system *v)
{
    // The one place the render thread waits for regeneration (sync mode):
    // counted as a wait like any other (core_lock).
    core_lock(&v->mtx);
    while (v->queue_count > 0 || v->active_count > 0 || v->assembling > 0) core_cnd_wait(&v->cnd, &v->mtx);
    mtx_unlock(&v->mtx);
}

uint32_t vob_system_lost(vob_system *v, uint64_t *ids, uint32_t max)
{
    if (mtx_trylock(&v->mtx) != thrd_success) return 0;
    uint32_t n = CORE_MIN(max, v->lost_count);
    if (n == 0) {
        mtx_unlock(&v->mtx);
        return 0;
    }
    memcpy(ids, v->lost, n * sizeof *ids);
    memmove(v->lost, v->lost + n, (v->lost_count - n) * sizeof *v->lost);
    v->lost_count -= n;
    mtx_unlock(&v->mtx);
    return n;
}

uint64_t vob_system_lost_total(vob_system *v)
{
    core_lock(&v->mtx);
    uint64_t n = v->lost_total;
    mtx_unlock(&v->mtx);
    return n;
}

void vob_system_set_shadow(vob_system *v, vob_shadow *sh)
{
    vob_shadow_free(atomic_exchange(&v->incoming, sh)); // never taken up: nobody reads it
}

uint32_t vob_system_threads(const vob_system *v) { return v->thread_count; }
