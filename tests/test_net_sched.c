/* net_sched: the cluster client's bookkeeping on a simulated clock. */
#include <string.h>

#include "net_sched.h"
#include "t.h"

#define MS 1000000ull

/* A worker connected and ready at t, window tiles at a time. */
static void ready(net_sched *s, uint64_t t, uint32_t window)
{
    net_sched_connected(s, t);
    net_sched_ready(s, window);
}

T_TEST(zero_rules_take_the_defaults)
{
    net_sched s;
    net_sched_init(&s, &(net_sched_rules){ .timeout_ms = 300 });
    T_ASSERT_EQ(s.rules.timeout_ms, 300);
    T_ASSERT_EQ(s.rules.deadline_ms, 5000);
    T_ASSERT_EQ(s.rules.bad_max, 3);
    T_ASSERT_EQ(s.rules.spot_first, 8);
    T_ASSERT_EQ(s.rules.spot_every, 64);
    T_ASSERT_EQ(s.rules.retry_max_ms, 1000);
    T_ASSERT_EQ(s.rules.faulty_max_ms, 8000);
    net_sched_free(&s);
    net_sched_init(&s, NULL);
    T_ASSERT_EQ(s.rules.timeout_ms, 1000);
    net_sched_free(&s);
}

T_TEST(a_worker_that_never_answers_is_lost_after_the_timeout_and_its_tiles_go_back)
{
    net_sched s;
    net_sched_init(&s, NULL);
    ready(&s, 0, 4);
    for (uint32_t i = 0; i < 4; i++) net_sched_sent(&s, &(net_flight){ .request = 7, .tile = i, .attempt = i + 1 });
    T_ASSERT(!net_sched_has_room(&s));
    T_ASSERT_EQ(net_sched_check(&s, 999 * MS, false, NULL), NET_SCHED_OK);
    T_ASSERT_EQ(net_sched_check(&s, 1000 * MS, false, NULL), NET_SCHED_OK);
    T_ASSERT_EQ(net_sched_check(&s, 1001 * MS, false, NULL), NET_SCHED_SILENT);
    T_ASSERT_EQ(net_sched_lose(&s, NULL, NULL), 4);
    T_ASSERT_EQ(s.count, 0);
    T_ASSERT_EQ(s.reissued, 4);
    T_ASSERT_EQ(s.tiles, 0);
    // Its answers, if any come, match nothing.
    T_ASSERT_EQ(net_sched_find(&s, 7, 2, 3), -1);
    net_sched_free(&s);
}

T_TEST(a_worker_that_pongs_but_sits_on_a_tile_is_lost_at_the_deadline)
{
    net_sched s;
    net_sched_init(&s, NULL);
    ready(&s, 0, 2);
    net_sched_sent(&s, &(net_flight){ .request = 1, .tile = 5, .attempt = 1, .sent_ns = 100 * MS });
    net_sched_sent(&s, &(net_flight){ .request = 1, .tile = 6, .attempt = 2, .sent_ns = 200 * MS });
    uint32_t late = 99;
    uint64_t t = 0;
    for (; t <= 5100 * MS; t += 250 * MS) { // pongs every 250 ms
        net_sched_heard(&s, t);
        T_ASSERT_EQ(net_sched_check(&s, t, false, &late), NET_SCHED_OK);
    }
    T_ASSERT_EQ(net_sched_check(&s, 5101 * MS, false, &late), NET_SCHED_LATE);
    T_ASSERT_EQ(late, 5);
    net_sched_free(&s);
}

T_TEST(silence_does_not_count_while_a_level_is_being_sent)
{
    net_sched s;
    net_sched_init(&s, NULL);
    net_sched_connected(&s, 0);
    T_ASSERT_EQ(net_sched_check(&s, 3000 * MS, true, NULL), NET_SCHED_OK);
    T_ASSERT_EQ(net_sched_check(&s, 3000 * MS, false, NULL), NET_SCHED_SILENT);
    net_sched_free(&s);
}

T_TEST(a_smaller_window_lets_the_tiles_out_drain)
{
    net_sched s;
    net_sched_init(&s, NULL);
    ready(&s, 0, 2);
    net_sched_set_window(&s, 6);
    for (uint32_t i = 0; i < 6; i++) net_sched_sent(&s, &(net_flight){ .request = 1, .tile = i, .attempt = i + 1 });
    T_ASSERT(!net_sched_has_room(&s));
    net_sched_set_window(&s, 3);
    for (uint32_t left = 6; left > 3; left--) {
        T_ASSERT(!net_sched_has_room(&s));
        net_sched_answered(&s, 0);
    }
    T_ASSERT(!net_sched_has_room(&s));
    net_sched_answered(&s, 0);
    T_ASSERT(net_sched_has_room(&s));
    T_ASSERT_EQ(s.cap, 6);
    net_sched_free(&s);
}

T_TEST(a_cancel_takes_the_older_requests_tiles_out_of_the_flight)
{
    net_sched s;
    net_sched_init(&s, NULL);
    ready(&s, 0, 6);
    const uint64_t req[] = { 3, 4, 3, 5, 4, 3 };
    for (uint32_t i = 0; i < 6; i++) net_sched_sent(&s, &(net_flight){ .request = req[i], .tile = i, .attempt = i + 1 });
    T_ASSERT_EQ(net_sched_cancel_older(&s, 5), 5);
    T_ASSERT_EQ(s.count, 1);
    T_ASSERT_EQ(s.flight[0].request, 5);
    T_ASSERT_EQ(s.reissued, 0); // nothing to trace again: those requests are over
    // Their answers, should one that was being traced come, match nothing.
    T_ASSERT_EQ(net_sched_find(&s, 4, 1, 2), -1);
    net_sched_free(&s);
}

T_TEST(a_worker_that_answers_twice_is_counted_once)
{
    net_sched s;
    net_sched_init(&s, NULL);
    ready(&s, 0, 2);
    net_sched_sent(&s, &(net_flight){ .request = 3, .tile = 9, .attempt = 11 });
    int i = net_sched_find(&s, 3, 9, 11);
    T_ASSERT_EQ(i, 0);
    net_sched_answered(&s, (uint32_t)i);
    T_ASSERT_EQ(net_sched_find(&s, 3, 9, 11), -1);
    T_ASSERT_EQ(s.tiles, 1);
    // Nor is a tile it was never sent, nor one of another request or attempt.
    net_sched_sent(&s, &(net_flight){ .request = 4, .tile = 1, .attempt = 12 });
    T_ASSERT_EQ(net_sched_find(&s, 4, 2, 12), -1);
    T_ASSERT_EQ(net_sched_find(&s, 3, 1, 12), -1);
    T_ASSERT_EQ(net_sched_find(&s, 4, 1, 13), -1);
    T_ASSERT_EQ(net_sched_find(&s, 4, 1, 0), 0); // an error names no attempt
    net_sched_free(&s);
}

T_TEST(three_bad_results_drop_a_worker_and_a_new_connection_starts_the_count_again)
{
    net_sched s;
    net_sched_init(&s, NULL);
    ready(&s, 0, 4);
    for (uint32_t i = 0; i < 4; i++) net_sched_sent(&s, &(net_flight){ .request = 1, .tile = i, .attempt = i + 1 });
    T_ASSERT(!net_sched_bad(&s, 0));
    T_ASSERT(!net_sched_bad(&s, 0));
    T_ASSERT(!s.faulty);
    T_ASSERT(net_sched_bad(&s, 0));
    T_ASSERT(s.faulty);
    T_ASSERT_EQ(s.bad_total, 3);
    T_ASSERT_EQ(s.reissued, 3);
    T_ASSERT_EQ(net_sched_lose(&s, NULL, NULL), 1);
    net_sched_connected(&s, 10 * MS);
    T_ASSERT_EQ(s.bad, 0);
    T_ASSERT_EQ(s.bad_total, 3);
    net_sched_free(&s);
}

T_TEST(a_tile_it_cannot_trace_goes_elsewhere_and_counts_nothing_against_it)
{
    net_sched s;
    net_sched_init(&s, NULL);
    ready(&s, 0, 1);
    net_sched_sent(&s, &(net_flight){ .request = 1, .tile = 0, .attempt = 1 });
    net_sched_unable(&s, 0);
    T_ASSERT_EQ(s.bad, 0);
    T_ASSERT(!s.faulty);
    T_ASSERT_EQ(s.reissued, 1);
    T_ASSERT(net_sched_has_room(&s));
    net_sched_free(&s);
}

T_TEST(back_off_doubles_to_one_second_for_a_refused_worker_and_to_eight_for_a_faulty_one)
{
    net_sched s;
    net_sched_init(&s, NULL);
    const uint32_t refused[] = { 100, 200, 400, 800, 1000, 1000 };
    for (size_t i = 0; i < sizeof refused / sizeof *refused; i++) T_ASSERT_EQ(net_sched_backoff(&s), refused[i]);
    ready(&s, 0, 1); // it came up: the back-off starts again
    T_ASSERT_EQ(net_sched_backoff(&s), 100);
    net_sched_mismatch(&s); // faulty: the longer back-off, whatever the count was
    const uint32_t faulty[] = { 2000, 4000, 8000, 8000 };
    for (size_t i = 0; i < sizeof faulty / sizeof *faulty; i++) T_ASSERT_EQ(net_sched_backoff(&s), faulty[i]);
    ready(&s, 0, 1);
    T_ASSERT(!s.faulty);
    T_ASSERT_EQ(net_sched_backoff(&s), 100);
    net_sched_free(&s);
}

T_TEST(a_busy_worker_waits_from_250_ms_to_2_s_and_a_failed_handshake_from_1_s_to_8_s)
{
    net_sched s;
    net_sched_init(&s, NULL);
    T_ASSERT_EQ(s.rules.busy_first_ms, 250);
    T_ASSERT_EQ(s.rules.refused_max_ms, 8000);
    const uint32_t busy[] = { 250, 500, 1000, 2000, 2000 };
    for (size_t i = 0; i < sizeof busy / sizeof *busy; i++) {
        net_sched_refused(&s, NET_BACKOFF_BUSY);
        T_ASSERT_EQ(net_sched_backoff_kind(&s), NET_BACKOFF_BUSY);
        T_ASSERT_EQ(net_sched_backoff(&s), busy[i]);
        T_ASSERT_EQ(net_sched_backoff_kind(&s), NET_BACKOFF_RETRY); // one refusal, one wait of its kind
    }
    ready(&s, 0, 1);
    const uint32_t refused[] = { 1000, 2000, 4000, 8000, 8000 };
    for (size_t i = 0; i < sizeof refused / sizeof *refused; i++) {
        net_sched_refused(&s, NET_BACKOFF_REFUSED);
        T_ASSERT_EQ(net_sched_backoff(&s), refused[i]);
    }
    // An unreachable worker after that waits at most its own cap, and a
    // busy one after a short wait starts from busy's first.
    T_ASSERT_EQ(net_sched_backoff(&s), 1000);
    ready(&s, 0, 1);
    T_ASSERT_EQ(net_sched_backoff(&s), 100);
    net_sched_refused(&s, NET_BACKOFF_BUSY);
    T_ASSERT_EQ(net_sched_backoff(&s), 250);
    // A faulty worker keeps the longest whatever it says next.
    net_sched_mismatch(&s);
    net_sched_refused(&s, NET_BACKOFF_BUSY);
    T_ASSERT_EQ(net_sched_backoff_kind(&s), NET_BACKOFF_FAULTY);
    T_ASSERT_EQ(net_sched_backoff(&s), 2000);
    net_sched_free(&s);
}

T_TEST(a_connections_first_eight_results_then_one_in_sixty_four_are_spot_checked)
{
    net_sched s;
    net_sched_init(&s, NULL);
    ready(&s, 0, 1);
    uint32_t checked = 0, first = 0;
    for (uint32_t i = 0; i < 1000; i++) {
        net_sched_sent(&s, &(net_flight){ .request = 1, .tile = i, .attempt = i + 1 });
        bool spot = net_sched_answered(&s, 0);
        checked += spot;
        if (i < 8) first += spot;
        if (i >= 8) T_ASSERT_EQ(spot, i % 64 == 0);
    }
    T_ASSERT_EQ(first, 8);
    T_ASSERT_EQ(checked, 8 + 15); // 64, 128, ..., 960
    // A new connection is checked from its first result again.
    net_sched_connected(&s, 0);
    net_sched_sent(&s, &(net_flight){ .request = 2, .tile = 0, .attempt = 2000 });
    T_ASSERT(net_sched_answered(&s, 0));
    net_sched_free(&s);
}

/* Two workers share 40 tiles on a simulated clock in 10 ms steps, as the
 * client feeds them: A never answers after its handshake, B answers each
 * tile 30 ms after it was sent and sends every fifth answer twice. Every
 * tile is done exactly once, A's tiles are re-issued when its silence runs
 * out, and nothing of A's or B's duplicates counts. */
typedef struct pool {
    uint8_t state[40];            /* 0 free, 1 out, 2 done */
    uint32_t done, attempt;
} pool;

static void back_to_pool(void *user, const net_flight *f) { ((pool *)user)->state[f->tile] = 0; }

static void feed(net_sched *s, pool *p, uint64_t now)
{
    for (uint32_t i = 0; i < 40 && net_sched_has_room(s); i++)
        if (p->state[i] == 0) {
            p->state[i] = 1;
            net_sched_sent(s, &(net_flight){ .request = 1, .tile = i, .attempt = ++p->attempt, .sent_ns = now });
        }
}

T_TEST(a_silent_worker_s_tiles_are_done_by_the_other_exactly_once)
{
    net_sched a, b;
    net_sched_init(&a, NULL);
    net_sched_init(&b, NULL);
    pool p = { 0 };
    ready(&a, 0, 8);
    ready(&b, 0, 2);
    feed(&a, &p, 0);
    feed(&b, &p, 0);
    T_ASSERT_EQ(a.count, 8);
    bool a_live = true;
    uint64_t lost_at = 0, t = 0;
    uint32_t dup_dropped = 0;
    for (; p.done < 40 && t < 10000 * MS; t += 10 * MS) {
        // B: every tile out 30 ms is answered (the fifth ones twice).
        for (uint32_t k = 0; k < b.count;) {
            net_flight f = b.flight[k];
            if (t - f.sent_ns < 30 * MS) {
                k++;
                continue;
            }
            net_sched_heard(&b, t);
            int i = net_sched_find(&b, f.request, f.tile, f.attempt);
            T_ASSERT(i >= 0);
            net_sched_answered(&b, (uint32_t)i);
            T_ASSERT_EQ(p.state[f.tile], 1);
            p.state[f.tile] = 2;
            p.done++;
            if (f.tile % 5 == 0) dup_dropped += net_sched_find(&b, f.request, f.tile, f.attempt) < 0;
        }
        feed(&b, &p, t);
        if (a_live && net_sched_check(&a, t, false, NULL) != NET_SCHED_OK) {
            T_ASSERT_EQ(net_sched_lose(&a, back_to_pool, &p), 8);
            a_live = false;
            lost_at = t;
            // Its answers to the attempts given up, were they to come now, match nothing.
            for (uint32_t i = 0; i < 8; i++) T_ASSERT_EQ(net_sched_find(&a, 1, i, i + 1), -1);
        }
    }
    T_ASSERT_EQ(p.done, 40);
    for (uint32_t i = 0; i < 40; i++) T_ASSERT_EQ(p.state[i], 2);
    T_ASSERT_EQ(b.tiles, 40);
    T_ASSERT_EQ(a.tiles, 0);
    T_ASSERT_EQ(a.reissued, 8);
    T_ASSERT_EQ(dup_dropped, 8); // tiles 0, 5, ..., 35
    // Lost once its second of silence was over, within one 10 ms step.
    T_ASSERT_LE(1000 * MS, lost_at);
    T_ASSERT_LE(lost_at, 1010 * MS);
    net_sched_free(&a);
    net_sched_free(&b);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
