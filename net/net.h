/* net: the engine's cluster client (DESIGN §3, §5). A libuv loop on its own
 * thread connects to mirage-worker daemons, proves the pre-shared key,
 * sends the level a worker lacks, and keeps every ready worker fed with
 * tiles claimed from the virtual-object system (vob_system_take_tile); the
 * blobs that come back go to the system (vob_system_put_tile), whose own
 * threads read, mesh and assemble them as they do local tiles. The render
 * thread never calls in here but for start, stop and stats.
 *
 * A worker that closes or says bye gives its tiles back to the system at
 * once; one that cannot connect is tried again every second. Nothing that
 * happens before a worker is authenticated gives it up, since anyone who
 * reaches its port can say it: a plain ERROR, a malformed or unexpected
 * HELLO or AUTH, a proof that fails (a wrong key), a frame too long for a
 * handshake close the connection and the worker is tried again, at least
 * every 8 s (a busy one every 2 s), with one line each time the reason
 * changes. An authenticated worker that runs another kernel (its HELLO's,
 * which its proof covers) or says it cannot take the level is given up,
 * with one line saying why; one that says it is busy is tried again.
 * Starting a client sets SIGPIPE to be ignored (a write to a worker that
 * has gone is then an error, not the engine's end). */
#ifndef MIRAGE_NET_H
#define MIRAGE_NET_H

#include <stdbool.h>
#include <stdint.h>

#include "scn.h"
#include "vob.h"

typedef struct net_client net_client;

/* How tiles are handed to workers. */
typedef enum net_scheduler {
    /* Mirage: each worker keeps a credit window of tiles in flight, its
     * threads plus what it traces during one round trip (its measured
     * throughput and ping), and a worker with room left takes a straggler's
     * tile (out past 1.5 x that worker's median response time) a second
     * time, the first result winning. */
    NET_SCHEDULER_MIRAGE,
    /* The paper's (PAPER.md §2): a worker is given a task of M_i tiles by
     * formula (2) from every worker's performance index T_i (formula (1),
     * its mean response time per ray), the next task once the last is
     * back; the first task is one tile. */
    NET_SCHEDULER_PAPER,
} net_scheduler;
/* "mirage" or "paper" into *out: true, or false for another name. */
bool net_scheduler_parse(const char *name, net_scheduler *out);
const char *net_scheduler_name(net_scheduler s);

typedef struct net_client_desc {
    const char *workers;          /* "HOST:PORT,HOST:PORT,..." */
    const char *key_file;
    const scn_scene *scene;       /* loaded from files (its pack is sent to workers that lack it) */
    vob_system *system;
    uint32_t ping_ms;             /* ping every ready worker this often (0: 250) */
    uint32_t timeout_ms;          /* a worker heard nothing from this long is let go (0: 1000) */
    net_scheduler scheduler;      /* NET_SCHEDULER_MIRAGE (0) */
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
    char state[24];               /* connecting, handshake, level, ready, retrying, busy (retrying after
                                     the worker said so), refused (given up once authenticated) */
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
    uint64_t hedged;              /* stragglers' tiles it was given a second time (mirage) */
    double busy_rate;             /* rays per second while it had tiles in flight */
    double t_per_ray_us;          /* the paper's performance index T_i, in us per ray (paper) */
    uint32_t window;              /* its tiles in flight, at most, now */
} net_worker_stats;
/* Up to max workers' stats into out; returns how many workers there are.
 * Any thread (it may wait for the network thread's copy, briefly). */
uint32_t net_client_stats(net_client *c, net_worker_stats *out, uint32_t max);
/* The same without waiting (the render thread's F1 overlay): false, and
 * out untouched, when the network thread is writing the copy this instant. */
bool net_client_stats_try(net_client *c, net_worker_stats *out, uint32_t max, uint32_t *count);

#endif
