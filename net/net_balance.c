/* net_balance: how much work each worker is given (see net_balance.h). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "core.h"
#include "net_balance.h"

void net_perf_index_add(net_perf_index *p, uint64_t n, double t)
{
    if (n == 0 || !(t >= 0)) return; // nothing traced, or no time to go by
    p->t_per_ray = (p->t_per_ray * (double)p->rays + t) / (double)(p->rays + n);
    p->rays += n;
}

uint32_t net_paper_tasks(const net_perf_index *nodes, uint32_t count, uint32_t i)
{
    double sum = 0;
    uint32_t measured = 0;
    for (uint32_t j = 0; j < count; j++)
        if (nodes[j].t_per_ray > 0) {
            sum += nodes[j].t_per_ray;
            measured++;
        }
    if (measured == 0 || nodes[i].t_per_ray <= 0) return 1;
    double m = floor(sum / measured / nodes[i].t_per_ray);
    return m < 1 ? 1 : m > 1e6 ? 1000000 : (uint32_t)m;
}

uint32_t net_credit_window(uint32_t threads, double rays_per_s, double rtt_s, double tile_rays, uint32_t max)
{
    double w = 2.0 * threads;
    if (rays_per_s > 0 && tile_rays > 0 && rtt_s >= 0) w = threads + ceil(rays_per_s * rtt_s / tile_rays);
    if (!(w >= 1)) w = 1;
    return w > max ? max : (uint32_t)w;
}

/* The tracing in a busy spell from since_ns to now_ns (net_rate). */
static double spell(const net_rate *r, uint64_t since_ns, uint64_t now_ns)
{
    double s = now_ns > since_ns ? (double)(now_ns - since_ns) * 1e-9 : 0;
    return s - fmin(r->rtt_s > 0 ? r->rtt_s : 0, 0.9 * s);
}

void net_rate_busy(net_rate *r, bool busy, uint64_t now_ns)
{
    if (busy && !r->busy_since_ns) r->busy_since_ns = now_ns ? now_ns : 1;
    if (!busy && r->busy_since_ns) {
        r->busy_s += spell(r, r->busy_since_ns, now_ns);
        r->busy_since_ns = 0;
    }
}

void net_rate_rays(net_rate *r, uint64_t rays) { r->rays += rays; }

double net_rate_get(const net_rate *r, uint64_t now_ns)
{
    double s = r->busy_s;
    if (r->busy_since_ns) s += spell(r, r->busy_since_ns, now_ns);
    return s > 0 && r->rays ? (double)r->rays / s : 0;
}

void net_times_add(net_times *t, double seconds)
{
    t->v[t->next] = seconds;
    t->next = (t->next + 1) % NET_TIMES;
    if (t->count < NET_TIMES) t->count++;
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

double net_times_median(const net_times *t)
{
    if (t->count < NET_TIMES_MIN) return 0;
    double v[NET_TIMES];
    memcpy(v, t->v, t->count * sizeof *v);
    qsort(v, t->count, sizeof *v, by_value);
    return t->count % 2 ? v[t->count / 2] : 0.5 * (v[t->count / 2 - 1] + v[t->count / 2]);
}

bool net_straggler(const net_times *t, double out_s)
{
    double m = net_times_median(t);
    return m > 0 && out_s > 1.5 * m;
}
