/* net_balance: how much work each worker is given. Pure arithmetic on
 * measured figures (tests/test_net_balance.c): the paper's performance
 * index and task sizes (PAPER.md §2, formulas (1) and (2), with the two
 * fixes below), and Mirage's credit window and straggler threshold. */
#ifndef MIRAGE_NET_BALANCE_H
#define MIRAGE_NET_BALANCE_H

#include <stdbool.h>
#include <stdint.h>

/* A node's performance index T_i: its mean response time per ray, over
 * the N_i rays it has traced. */
typedef struct net_perf_index {
    double t_per_ray;             /* T_i, seconds (0: not measured yet) */
    uint64_t rays;                /* N_i */
} net_perf_index;

/* Formula (1), after a task of n rays that took t seconds. As printed,
 *     T_i(k+1) = T_i(k) · N_i / (N_i + n_i) + t_i / n_i,
 * its second term is not weighted, so T_i grows with every task and a fast
 * node comes to look slow; the weighted mean it describes is
 *     T_i(k+1) = (T_i(k) · N_i + t_i) / (N_i + n_i),
 * which is what this computes. */
void net_perf_index_add(net_perf_index *p, uint64_t n, double t);

/* Formula (2): the tasks (of 8 x 8 rays' tiles) node i is given next:
 *     M_i = floor((Σ_j T_j / N) / T_i) · Task   if N != 0,
 *     M_i = 1 · Task                           if N = 0,
 * N the nodes with T_j != 0. As printed it gives 0 to a node slower than
 * the mean, which would then never be measured again; this gives
 * max(1, ...). A node not measured yet (T_i = 0) is given 1. Returns M_i
 * in tasks. */
uint32_t net_paper_tasks(const net_perf_index *nodes, uint32_t count, uint32_t i);

/* Mirage's credit window: the tiles kept in flight at a worker. Its threads
 * busy, plus what it finishes during one round trip (so that the next tile
 * is there as one is done, the latency hidden), and no more: threads +
 * ceil(rays_per_s · rtt_s / tile_rays), within [1, max]. Nothing measured
 * yet (rays_per_s or tile_rays 0): 2 · threads, within the same bounds. */
uint32_t net_credit_window(uint32_t threads, double rays_per_s, double rtt_s, double tile_rays, uint32_t max);

/* A worker's throughput while it has work: rays over the time during which
 * it had tiles in flight (idle time, waiting for tiles, does not count),
 * less one round trip a busy spell: its first tile reached the worker half
 * a round trip after it was sent, and its last result left the worker half
 * a round trip before it came, and neither half was tracing (at most 90 %
 * of a spell is taken off: a round trip measured long does not make the
 * worker look boundlessly fast). Without that, a worker whose window is
 * too small to hide the round trip looks slower than it is, and the window
 * sized from its rate stays too small. */
typedef struct net_rate {
    uint64_t busy_since_ns;       /* 0: idle */
    double busy_s;
    uint64_t rays;
    double rtt_s;                 /* the round trip, kept up to date by the caller */
} net_rate;

/* Its tiles in flight went from none to some (busy) or back (idle) at now_ns. */
void net_rate_busy(net_rate *r, bool busy, uint64_t now_ns);
void net_rate_rays(net_rate *r, uint64_t rays);
/* Rays per second while busy, up to now_ns; 0 while nothing is measured. */
double net_rate_get(const net_rate *r, uint64_t now_ns);

/* A worker's last tiles' response times (sent -> result), for their median. */
#define NET_TIMES 31
#define NET_TIMES_MIN 4           /* results before there is a median to judge by */
typedef struct net_times {
    double v[NET_TIMES];
    uint32_t count, next;
} net_times;

void net_times_add(net_times *t, double seconds);
/* The median of the times held; 0 while fewer than NET_TIMES_MIN. */
double net_times_median(const net_times *t);
/* Whether a tile out for out_s seconds is a straggler: out longer than
 * 1.5 x its worker's median (never while there is no median). Its tile is
 * then re-issued onto idle capacity, the first result winning. */
bool net_straggler(const net_times *t, double out_s);

#endif
