/* wrk: the mirage-worker daemon (DESIGN §1, §5). It computes virtual-object
 * tiles for any engine that proves the pre-shared key: one libuv loop owns
 * every socket, levels and the log; tracing threads take tiles from the
 * connections' queues in turn (so that engines share the worker fairly),
 * and hand results back through a locked list and uv_async_send.
 *
 * Bounded: at most max_conns connections, each with at most
 * WRK_MAX_QUEUED tiles waiting and one frame in its read buffer; a level is
 * received only when it fits the cache, which keeps the most recently used
 * levels within cache_mb (in cache_dir, or in memory when none is given). */
#ifndef MIRAGE_WRK_H
#define MIRAGE_WRK_H

#include <stdbool.h>
#include <stdint.h>

#define WRK_MAX_QUEUED 256        /* tiles waiting per connection, at most */
#define WRK_DEFAULT_CONNS 32
#define WRK_HANDSHAKE_MS 2000     /* a peer that has not authenticated by then is closed */
#define WRK_BACKLOG 1024          /* connections the kernel holds until they are accepted (and refused past max_conns) */
#define WRK_SUMMARY_MS 10000      /* the periodic summary line */

typedef struct wrk_desc {
    const char *listen;           /* "HOST:PORT" */
    const char *key_file;
    uint32_t threads;             /* 0: every core */
    uint32_t cache_mb;            /* levels held, in all */
    const char *cache_dir;        /* NULL: in memory */
    double pace;                  /* rays per second, in all (0: as fast as it can) */
    uint32_t delay_ms;            /* each reply held back this long */
    uint32_t max_conns;
    const char *ready_file;       /* written with the port once listening (tests: port 0) */
} wrk_desc;

/* Runs the daemon until SIGTERM or SIGINT. Returns the exit status. */
int wrk_run(const wrk_desc *d);

#endif
