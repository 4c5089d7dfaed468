/* wrk: the mirage-worker daemon (DESIGN §1, §5). It computes virtual-object
 * tiles for any engine that proves the pre-shared key: one libuv loop owns
 * every socket, levels and the log; tracing threads take tiles from the
 * connections' queues in turn (so that engines share the worker fairly),
 * and hand results back through a locked list and uv_async_send.
 *
 * Bounded: at most max_conns authenticated engines, each with at most
 * WRK_MAX_QUEUED tiles waiting, one frame in its read buffer and
 * WRK_QUEUE_MAX bytes queued for it; apart from them at most
 * WRK_HANDSHAKE_POOL connections handshaking, each with one plain frame
 * (NET_MAX_PLAIN_FRAME) at most, a new one past them evicting the oldest
 * (so that idle sockets of a peer without the key never lock engines out:
 * it must open them faster than WRK_HANDSHAKE_MS closes them, and the next
 * engine evicts one of its own). A level is received only when it fits the
 * cache, which keeps the most recently used levels within cache_mb (in
 * cache_dir, or in memory when none is given).
 *
 * The cache folder is the worker's own: one not owned by its effective uid,
 * or writable by group or others, is refused at start. An entry
 * <cache_dir>/<hash> that is not a real folder of the worker's own (lstat: a
 * link is never followed) is left alone, and that level is loaded in the
 * worker's private temporary folder instead; nothing is ever removed
 * through a symbolic link. */
#ifndef MIRAGE_WRK_H
#define MIRAGE_WRK_H

#include <stdbool.h>
#include <stdint.h>

#define WRK_MAX_QUEUED 256        /* tiles waiting per connection, at most */
#define WRK_DEFAULT_CONNS 32
#define WRK_HANDSHAKE_MS 2000     /* a peer that has not authenticated by then is closed */
#define WRK_BACKLOG 1024          /* connections the kernel holds until they are accepted (and refused past max_conns) */
#define WRK_SUMMARY_MS 10000      /* the periodic summary line */
/* Connections handshaking at once, apart from the authenticated ones: an
 * engine's handshake takes a round trip or two, so 64 leave room for a burst
 * of engines starting together, at a few KiB each. */
#define WRK_HANDSHAKE_POOL 64
#define WRK_EVICT_LOG_MS 10000    /* evictions from the pool: one line this often at most */
/* An authenticated engine heard nothing from this long is closed: it pings
 * every 250 ms (20 pings), and one sending a level sends its chunks. */
#define WRK_IDLE_MS 5000
#define WRK_IDLE_CHECK_MS 250
/* Bytes queued for an engine: above QUEUE_HIGH its requests are not read
 * (its results wait for it to read them: an engine that stops reading
 * cannot grow the worker at tracing speed), below QUEUE_LOW they are read
 * again, past QUEUE_MAX it is closed. A result is tens of KiB, a few MiB
 * for a tile of large cells; the 256 tiles of a queue already taken keep
 * coming after the pause, so the cap leaves room for some of those. */
#define WRK_QUEUE_HIGH (4u << 20)
#define WRK_QUEUE_LOW (1u << 20)
#define WRK_QUEUE_MAX (32u << 20)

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
