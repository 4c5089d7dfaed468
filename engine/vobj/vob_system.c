/* vob_system: local worker threads -- workers that happen to be in-process.
 *
 * Requests wait in a FIFO. Workers take the oldest, pose the system's own ray
 * world for it (only while no tile of another pose is being traced), share
 * its tiles among themselves, and the one that finishes the last tile
 * assembles the mesh and pushes the result. The render thread only copies a
 * request in and pops results out: it never waits on a worker. A result that
 * finds the result queue full is freed and its request reported lost
 * (vob_system_lost), so that whoever asked can ask again. Only
 * vob_system_drain (sync mode) and vob_system_lost_total may block the
 * caller, and they count it (core_lock).
 */
#include <stdatomic.h>
#include <string.h>
#include <threads.h>
#include <unistd.h>

#include "core.h"
#include "vob.h"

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

    /* the request being traced */
    bool active;
    vob_request cur;
    vob_tile *tiles;
    uint32_t tile_count, next_tile, tiles_done;
    uint64_t started_ns;
    uint32_t assembling;

    core_queue *results;
    uint64_t *lost;               /* requests whose result was dropped, not yet taken */
    uint32_t lost_count, lost_cap;
    uint64_t lost_total;
    thrd_t *threads;
    uint32_t thread_count;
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

static int worker(void *arg)
{
    vob_system *v = arg;
    ray_thread_init();
    mtx_lock(&v->mtx);
    while (!v->stop) {
        if (v->active && v->next_tile < v->tile_count) {
            uint32_t idx = v->next_tile++;
            vob_request req = v->cur;
            vob_tile *tile = &v->tiles[idx];
            mtx_unlock(&v->mtx);
            vob_trace_tile(&v->ctx, &req, idx, tile);
            vob_mesh_tile(&v->ctx, &req, tile);
            mtx_lock(&v->mtx);
            if (++v->tiles_done == v->tile_count) {
                vob_tile *tiles = v->tiles;
                uint32_t n = v->tile_count;
                uint64_t started = v->started_ns;
                v->active = false;
                v->tiles = NULL;
                v->assembling++;
                mtx_unlock(&v->mtx);
                uint64_t t1 = core_time_ns();
                vob_result *res = vob_assemble(&v->ctx, &req, tiles, n);
                res->trace_ms = (double)(t1 - started) * 1e-6;
                for (uint32_t i = 0; i < n; i++) vob_tile_release(&tiles[i]);
                core_free(tiles);
                deliver(v, res);
                mtx_lock(&v->mtx);
                v->assembling--;
                cnd_broadcast(&v->cnd);
            }
            continue;
        }
        if (!v->active && v->queue_count > 0 && v->assembling == 0) {
            // Nothing of the previous request is in use: take up a new
            // classification, pose the ray world for this one.
            vob_shadow *sh = atomic_exchange(&v->incoming, NULL);
            if (sh) {
                vob_shadow_free(v->shadow);
                v->shadow = sh;
                v->ctx.shadow = sh;
            }
            pending *p = &v->queue[v->queue_head];
            v->queue_head = (v->queue_head + 1) % v->queue_cap;
            v->queue_count--;
            if (p->version != v->pose.version) {
                memcpy(v->pose.matrix, p->matrix, sizeof(float) * 16 * v->pose.mover_count);
                v->pose.version = p->version;
                v->pose.time = p->time;
                ray_world_set_pose(v->rays, &v->pose);
            }
            v->cur = p->req;
            v->tile_count = vob_tile_count(&v->cur);
            v->tiles = core_malloc((v->tile_count ? v->tile_count : 1) * sizeof *v->tiles);
            v->next_tile = v->tiles_done = 0;
            v->started_ns = core_time_ns();
            v->active = true;
            CORE_ASSERT(v->tile_count > 0); // vob_request_check: a window of a pixel at least
            cnd_broadcast(&v->cnd);
            continue;
        }
        cnd_wait(&v->cnd, &v->mtx);
    }
    mtx_unlock(&v->mtx);
    return 0;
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
    uint32_t n = d ? d->threads : 0;
    if (!n) n = core_cpu_count() > 1 ? core_cpu_count() - 1 : 1;
    v->thread_count = CORE_MIN(n, 64u);
    v->threads = core_calloc(v->thread_count, sizeof *v->threads);
    for (uint32_t i = 0; i < v->thread_count; i++)
        if (thrd_create(&v->threads[i], worker, v) != thrd_success) core_panic("cannot start a worker thread");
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
    void *item;
    while (core_queue_try_pop(v->results, &item)) vob_result_free(item);
    core_queue_destroy(v->results);
    core_free(v->lost);
    for (uint32_t i = 0; i < v->queue_cap; i++) core_free(v->queue[i].matrix);
    core_free(v->queue);
    if (v->tiles)
        for (uint32_t i = 0; i < v->tiles_done; i++) vob_tile_release(&v->tiles[i]);
    core_free(v->tiles);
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
    while (v->queue_count > 0 || v->active || v->assembling > 0) core_cnd_wait(&v->cnd, &v->mtx);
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
