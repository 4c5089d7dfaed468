/* net: the engine's cluster client (DESIGN §3, §5). A libuv loop on its own
 * thread connects to mirage-worker daemons, proves the pre-shared key,
 * sends the level a worker lacks, and keeps every ready worker fed with
 * tiles claimed from the virtual-object system (vob_system_take_tile); the
 * blobs that come back go to the system (vob_system_put_tile), whose own
 * threads read, mesh and assemble them as they do local tiles. The render
 * thread never calls in here but for start, stop and stats.
 *
 * A worker that closes or says bye gives its tiles back to the system at
 * once; one that cannot connect is tried again every second. One that
 * refuses the key, runs another kernel or cannot take the level is given
 * up, with one line saying why. Starting a client sets SIGPIPE to be
 * ignored (a write to a worker that has gone is then an error, not the
 * engine's end). */
#ifndef MIRAGE_NET_H
#define MIRAGE_NET_H

#include <stdbool.h>
#include <stdint.h>

#include "scn.h"
#include "vob.h"

typedef struct net_client net_client;

typedef struct net_client_desc {
    const char *workers;          /* "HOST:PORT,HOST:PORT,..." */
    const char *key_file;
    const scn_scene *scene;       /* loaded from files (its pack is sent to workers that lack it) */
    vob_system *system;
    uint32_t ping_ms;             /* ping every ready worker this often (0: 250) */
    uint32_t timeout_ms;          /* a worker heard nothing from this long is let go (0: 1000) */
} net_client_desc;

/* Parses the list, reads the key and the level's files, starts the loop
 * thread. Returns 0, CORE_EUSAGE for a list or option that is wrong, or
 * CORE_EINVAL/EIO for a file, with one line in err (the option or file
 * named); nothing is left running then. */
int net_client_start(const net_client_desc *d, net_client **out, char *err, size_t err_size);
void net_client_stop(net_client *c); /* NULL is a no-op; bye to every worker */
/* Waits until every worker is ready or given up, at most timeout_ms
 * (mirage render, before its first frame). Returns the workers ready. */
uint32_t net_client_wait(net_client *c, unsigned timeout_ms);

typedef struct net_worker_stats {
    char address[64];
    char state[24];               /* connecting, handshake, level, ready, retrying, refused */
    uint64_t tiles, rays, bytes_in, bytes_out, reissued;
    double perf_index;            /* rays per second it traced while ready */
    double handshake_ms;          /* connected -> authenticated, the last time */
    double level_ms;              /* authenticated -> ready (the level sent or found held), the last time */
    uint64_t level_bytes;         /* level bytes sent to it, in all */
    uint64_t setup_bytes;         /* bytes both ways before it was ready (handshakes, levels), in all */
    uint64_t bad_results;         /* results refused (each counts against it; BAD_RESULTS_MAX drop it) */
    uint32_t in_flight;           /* tiles sent to it and not yet answered, now */
    uint32_t queued;              /* tiles waiting there (for every engine), at its last pong */
    double rtt_ms;                /* ping to pong, the last one (0: none yet) */
} net_worker_stats;
/* Up to max workers' stats into out; returns how many workers there are.
 * Any thread (it may wait for the network thread's copy, briefly). */
uint32_t net_client_stats(net_client *c, net_worker_stats *out, uint32_t max);
/* The same without waiting (the render thread's F1 overlay): false, and
 * out untouched, when the network thread is writing the copy this instant. */
bool net_client_stats_try(net_client *c, net_worker_stats *out, uint32_t max, uint32_t *count);

#endif
