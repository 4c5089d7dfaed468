/* core_queue: a bounded ring of pointers behind one mutex (redis bio.c style).
 * Push never blocks; a worker may wait for an item on the condition variable.
 * Every wait, for the lock or for an item, is counted (core_lock). */
#include "core.h"

#include <threads.h>
#include <time.h>

struct core_queue {
    mtx_t mtx;
    cnd_t cnd;
    void **items;
    uint32_t capacity, head, count;
    bool closed;
};

core_queue *core_queue_create(uint32_t capacity)
{
    CORE_ASSERT(capacity > 0);
    core_queue *q = core_calloc(1, sizeof *q);
    q->items = core_calloc(capacity, sizeof *q->items);
    q->capacity = capacity;
    mtx_init(&q->mtx, mtx_plain);
    cnd_init(&q->cnd);
    return q;
}

void core_queue_destroy(core_queue *q)
{
    if (!q) return;
    mtx_destroy(&q->mtx);
    cnd_destroy(&q->cnd);
    core_free(q->items);
    core_free(q);
}

int core_queue_push(core_queue *q, void *item)
{
    core_lock(&q->mtx);
    if (q->closed) {
        mtx_unlock(&q->mtx);
        return CORE_ECLOSED;
    }
    if (q->count == q->capacity) {
        mtx_unlock(&q->mtx);
        return CORE_EAGAIN;
    }
    q->items[(q->head + q->count) % q->capacity] = item;
    q->count++;
    cnd_signal(&q->cnd);
    mtx_unlock(&q->mtx);
    return CORE_OK;
}

static bool pop_locked(core_queue *q, void **item)
{
    if (q->count == 0) return false;
    *item = q->items[q->head];
    q->head = (q->head + 1) % q->capacity;
    q->count--;
    return true;
}

bool core_queue_try_pop(core_queue *q, void **item)
{
    core_lock(&q->mtx);
    bool ok = pop_locked(q, item);
    mtx_unlock(&q->mtx);
    return ok;
}

bool core_queue_pop_nowait(core_queue *q, void **item)
{
    if (mtx_trylock(&q->mtx) != thrd_success) return false;
    bool ok = pop_locked(q, item);
    mtx_unlock(&q->mtx);
    return ok;
}

bool core_queue_pop_wait(core_queue *q, void **item, unsigned timeout_ms)
{
    uint64_t until = core_time_ns() + (uint64_t)timeout_ms * 1000000;
    core_lock(&q->mtx);
    if (q->count == 0 && !q->closed && timeout_ms > 0) {
        uint64_t t0 = core_time_ns();
        while (q->count == 0 && !q->closed) {
            if (core_cnd_wait_until(&q->cnd, &q->mtx, until) != thrd_success) break;
        }
        core_wait_note(core_time_ns() - t0);
    }
    bool ok = pop_locked(q, item);
    mtx_unlock(&q->mtx);
    return ok;
}

void core_queue_close(core_queue *q)
{
    core_lock(&q->mtx);
    q->closed = true;
    cnd_broadcast(&q->cnd);
    mtx_unlock(&q->mtx);
}

uint32_t core_queue_count(core_queue *q)
{
    core_lock(&q->mtx);
    uint32_t n = q->count;
    mtx_unlock(&q->mtx);
    return n;
}
