/* net_sched: one worker's bookkeeping (see net_sched.h). */
#include <string.h>

#include "core.h"
#include "net_sched.h"

static uint32_t or_default(uint32_t v, uint32_t d) { return v ? v : d; }

void net_sched_init(net_sched *s, const net_sched_rules *rules)
{
    net_sched_rules r = rules ? *rules : (net_sched_rules){ 0 };
    *s = (net_sched){ 0 };
    s->rules = (net_sched_rules){
        .timeout_ms = or_default(r.timeout_ms, 1000),
        .deadline_ms = or_default(r.deadline_ms, 5000),
        .bad_max = or_default(r.bad_max, 3),
        .spot_first = or_default(r.spot_first, 8),
        .spot_every = or_default(r.spot_every, 64),
        .retry_first_ms = or_default(r.retry_first_ms, 100),
        .retry_max_ms = or_default(r.retry_max_ms, 1000),
        .busy_first_ms = or_default(r.busy_first_ms, 250),
        .busy_max_ms = or_default(r.busy_max_ms, 2000),
        .refused_first_ms = or_default(r.refused_first_ms, 1000),
        .refused_max_ms = or_default(r.refused_max_ms, 8000),
        .faulty_first_ms = or_default(r.faulty_first_ms, 2000),
        .faulty_max_ms = or_default(r.faulty_max_ms, 8000),
    };
}

void net_sched_free(net_sched *s)
{
    core_free(s->flight);
    s->flight = NULL;
    s->count = s->window = s->cap = 0;
}

void net_sched_connected(net_sched *s, uint64_t now_ns)
{
    s->heard_ns = now_ns;
    s->bad = 0;
    s->results = 0;
}

void net_sched_ready(net_sched *s, uint32_t window)
{
    CORE_ASSERT(s->count == 0); // a new connection's flight starts empty
    net_sched_set_window(s, window);
    s->backoff_ms = 0;
    s->faulty = false;
    s->next = NET_BACKOFF_RETRY;
}

void net_sched_heard(net_sched *s, uint64_t now_ns) { s->heard_ns = now_ns; }

void net_sched_set_window(net_sched *s, uint32_t window)
{
    if (window > s->cap) {
        s->flight = core_realloc(s->flight, window * sizeof *s->flight);
        s->cap = window;
    }
    s->window = window;
}

bool net_sched_has_room(const net_sched *s) { return s->count < s->window; }

void net_sched_sent(net_sched *s, const net_flight *f)
{
    CORE_ASSERT(s->count < s->window && s->count < s->cap);
    s->flight[s->count++] = *f;
}

int net_sched_find(const net_sched *s, uint64_t request, uint32_t tile, uint32_t attempt)
{
    for (uint32_t i = 0; i < s->count; i++)
        if (s->flight[i].request == request && s->flight[i].tile == tile && (!attempt || s->flight[i].attempt == attempt))
            return (int)i;
    return -1;
}

static void leave(net_sched *s, uint32_t i)
{
    CORE_ASSERT(i < s->count);
    s->flight[i] = s->flight[--s->count];
}

bool net_sched_answered(net_sched *s, uint32_t i)
{
    leave(s, i);
    bool spot = s->results < s->rules.spot_first || s->results % s->rules.spot_every == 0;
    s->results++;
    s->tiles++;
    return spot;
}

bool net_sched_bad(net_sched *s, uint32_t i)
{
    leave(s, i);
    s->reissued++;
    s->bad++;
    s->bad_total++;
    if (s->bad < s->rules.bad_max) return false;
    s->faulty = true;
    return true;
}

void net_sched_unable(net_sched *s, uint32_t i)
{
    leave(s, i);
    s->reissued++;
}

void net_sched_mismatch(net_sched *s)
{
    s->bad_total++;
    s->faulty = true;
}

/* More than ms from then to now (a then after now is no time at all). */
static bool past(uint64_t now_ns, uint64_t then_ns, uint32_t ms)
{
    return now_ns > then_ns && now_ns - then_ns > (uint64_t)ms * 1000000;
}

net_sched_verdict net_sched_check(const net_sched *s, uint64_t now_ns, bool sending, uint32_t *late)
{
    if (!sending && past(now_ns, s->heard_ns, s->rules.timeout_ms)) return NET_SCHED_SILENT;
    for (uint32_t i = 0; i < s->count; i++)
        if (past(now_ns, s->flight[i].sent_ns, s->rules.deadline_ms)) {
            if (late) *late = s->flight[i].tile;
            return NET_SCHED_LATE;
        }
    return NET_SCHED_OK;
}

uint32_t net_sched_cancel_older(net_sched *s, uint64_t request)
{
    uint32_t n = 0;
    for (uint32_t i = 0; i < s->count;)
        if (s->flight[i].request < request) {
            leave(s, i);
            n++;
        } else {
            i++;
        }
    return n;
}

uint32_t net_sched_lose(net_sched *s, void (*give)(void *user, const net_flight *f), void *user)
{
    uint32_t n = s->count;
    for (uint32_t i = 0; i < n; i++)
        if (give) give(user, &s->flight[i]);
    s->reissued += n;
    s->count = 0;
    return n;
}

void net_sched_refused(net_sched *s, net_backoff_kind kind) { s->next = kind; }

net_backoff_kind net_sched_backoff_kind(const net_sched *s) { return s->faulty ? NET_BACKOFF_FAULTY : s->next; }

uint32_t net_sched_backoff(net_sched *s)
{
    const net_sched_rules *r = &s->rules;
    uint32_t first = r->retry_first_ms, cap = r->retry_max_ms;
    switch (net_sched_backoff_kind(s)) {
    case NET_BACKOFF_RETRY: break;
    case NET_BACKOFF_BUSY: first = r->busy_first_ms, cap = r->busy_max_ms; break;
    case NET_BACKOFF_REFUSED: first = r->refused_first_ms, cap = r->refused_max_ms; break;
    case NET_BACKOFF_FAULTY: first = r->faulty_first_ms, cap = r->faulty_max_ms; break;
    }
    uint32_t wait = CORE_MIN(CORE_MAX(s->backoff_ms, first), cap);
    s->backoff_ms = (uint32_t)CORE_MIN((uint64_t)wait * 2, (uint64_t)cap);
    s->next = NET_BACKOFF_RETRY;
    return wait;
}
