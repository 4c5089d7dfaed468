/* net_sched: the cluster client's bookkeeping of one worker, with no I/O
 * and no clock of its own (every call that needs the time is given it), so
 * that its rules are tested on a simulated clock (tests/test_net_sched.c).
 *
 * It keeps the tiles in flight at the worker, each keyed by (request, tile,
 * attempt): a result is the tile's completion, and one that matches no
 * tile in flight (a duplicate, a late answer to an attempt given up, a tile
 * never asked for) is dropped. It says when a worker is lost (silent for
 * timeout_ms, or a tile out past deadline_ms), when bad results drop it,
 * which results are spot-checked (the connection's first spot_first, then
 * one in spot_every) and how long to wait before trying it again: doubling
 * from a first wait up to a cap, each of its own kind (net_backoff_kind):
 * a worker that could not be reached, one that said it is busy, one whose
 * handshake failed before it was authenticated, one dropped for bad or
 * mismatching results.
 *
 * The client (net_client.c) does what it says: it closes the connection,
 * hands the tiles net_sched_lose gives back to the system, arms the retry
 * timer. One worker's net_sched is used by one thread. */
#ifndef MIRAGE_NET_SCHED_H
#define MIRAGE_NET_SCHED_H

#include <stdbool.h>
#include <stdint.h>

#include "vob.h"

typedef struct net_sched_rules {
    uint32_t timeout_ms;          /* heard nothing from this long: lost (0: 1000) */
    uint32_t deadline_ms;         /* a tile unanswered this long: lost (0: 5000) */
    uint32_t bad_max;             /* bad results on a connection before it is dropped (0: 3) */
    uint32_t spot_first;          /* a connection's first results spot-checked (0: 8) */
    uint32_t spot_every;          /* then one result in this many (0: 64) */
    uint32_t retry_first_ms;      /* back-off after a refused connection (0: 100), doubling... */
    uint32_t retry_max_ms;        /* ...up to this (0: 1000) */
    uint32_t busy_first_ms;       /* back-off after the worker said it is busy (0: 250)... */
    uint32_t busy_max_ms;         /* ...up to this (0: 2000) */
    uint32_t refused_first_ms;    /* back-off after a handshake that failed before authentication (0: 1000)... */
    uint32_t refused_max_ms;      /* ...up to this (0: 8000) */
    uint32_t faulty_first_ms;     /* back-off after bad results or a failed spot check (0: 2000)... */
    uint32_t faulty_max_ms;       /* ...up to this (0: 8000) */
} net_sched_rules;

/* Why the next try waits: each kind has its own first wait and cap. */
typedef enum net_backoff_kind {
    NET_BACKOFF_RETRY,            /* not reached, or the connection ended: retry_first_ms.. retry_max_ms */
    NET_BACKOFF_BUSY,             /* the worker said it is busy (at its --max-conns): busy_* */
    NET_BACKOFF_REFUSED,          /* the handshake failed before the worker was authenticated: refused_* */
    NET_BACKOFF_FAULTY,           /* dropped for bad results or a failed spot check: faulty_* */
} net_backoff_kind;

typedef struct net_flight {
    uint64_t request;
    uint32_t tile, attempt;
    uint64_t sent_ns;
    vob_request req;              /* what its result must answer */
    double cost;                  /* the rays it is expected to take */
} net_flight;

typedef enum net_sched_verdict {
    NET_SCHED_OK,
    NET_SCHED_SILENT,             /* nothing heard for timeout_ms */
    NET_SCHED_LATE,               /* a tile out past deadline_ms */
} net_sched_verdict;

typedef struct net_sched {
    net_sched_rules rules;        /* resolved: no zero left */
    net_flight *flight;
    uint32_t count, window, cap;  /* in flight, at most (the credit window), room in flight */
    uint64_t heard_ns;            /* the last frame from it */
    uint32_t backoff_ms;          /* the next retry's wait; 0 once it was ready */
    bool faulty;                  /* dropped for bad results or a spot check: the longer back-off */
    net_backoff_kind next;        /* the next back-off's kind, when not faulty (net_sched_refused) */
    uint32_t bad;                 /* bad results on this connection */
    uint64_t results;             /* good results on this connection (which are spot-checked) */
    uint64_t tiles, bad_total, reissued; /* in all */
} net_sched;

/* rules may be NULL (every default); a zero field takes its default. */
void net_sched_init(net_sched *s, const net_sched_rules *rules);
void net_sched_free(net_sched *s);

/* A connection is made: its counts start again, it counts as heard now. */
void net_sched_connected(net_sched *s, uint64_t now_ns);
/* It is ready to trace, window tiles at a time: the back-off starts again. */
void net_sched_ready(net_sched *s, uint32_t window);
/* A frame came from it. */
void net_sched_heard(net_sched *s, uint64_t now_ns);

/* The tiles it may have in flight from now on (a window smaller than the
 * tiles out lets them drain). */
void net_sched_set_window(net_sched *s, uint32_t window);
bool net_sched_has_room(const net_sched *s);
/* A tile sent (has_room must be true). */
void net_sched_sent(net_sched *s, const net_flight *f);
/* The tile in flight a result or error names (attempt 0: any attempt), or
 * -1: not asked for, or answered already (a duplicate), or given up (a
 * late answer). */
int net_sched_find(const net_sched *s, uint64_t request, uint32_t tile, uint32_t attempt);

/* Tile i answered with a good result: it leaves the flight. Returns
 * whether that result is to be spot-checked. */
bool net_sched_answered(net_sched *s, uint32_t i);
/* Tile i answered with a bad result: it leaves the flight (the caller hands
 * it back). Returns true when the worker is to be dropped (bad_max on this
 * connection; it is faulty then). */
bool net_sched_bad(net_sched *s, uint32_t i);
/* Tile i could not be traced there (the worker said so): it leaves the
 * flight, to be traced elsewhere. Counts nothing against the worker. */
void net_sched_unable(net_sched *s, uint32_t i);
/* A spot check of one of its results failed: faulty. */
void net_sched_mismatch(net_sched *s);

/* Whether it is lost at now_ns; a LATE verdict names the tile in *late.
 * While a level is being sent to it (sending), its pongs may wait behind
 * the level's chunks: silence does not count then. */
net_sched_verdict net_sched_check(const net_sched *s, uint64_t now_ns, bool sending, uint32_t *late);
/* A cancel went to the worker for every request older than `request`
 * (those are over: their tiles were done elsewhere): their tiles still
 * waiting there are dropped unanswered, so they leave the flight. Returns
 * how many. */
uint32_t net_sched_cancel_older(net_sched *s, uint64_t request);
/* The connection is gone: every tile in flight leaves it, each handed to
 * give (NULL: none) and counted re-issued; their count returned. */
uint32_t net_sched_lose(net_sched *s, void (*give)(void *user, const net_flight *f), void *user);
/* The connection ended for a reason of this kind (BUSY or REFUSED): the
 * next back-off is of that kind (a faulty worker's stays the longest). */
void net_sched_refused(net_sched *s, net_backoff_kind kind);
/* The kind the next net_sched_backoff waits for. */
net_backoff_kind net_sched_backoff_kind(const net_sched *s);
/* The wait before the next try, in ms: the kind's first wait at least (the
 * wait before it, when longer: kinds do not reset each other), each call
 * doubling the next one up to the kind's cap. The kind reverts to RETRY
 * unless faulty. */
uint32_t net_sched_backoff(net_sched *s);

#endif
