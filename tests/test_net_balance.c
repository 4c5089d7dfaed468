/* net_balance: the paper's formulas (1) and (2) with their fixes, Mirage's
 * credit window and straggler threshold. */
#include "net_balance.h"
#include "t.h"

T_TEST(the_performance_index_is_the_weighted_mean_time_per_ray)
{
    net_perf_index p = { 0 };
    // Tasks of different sizes, every ray 2 us: the index stays 2 us (the
    // formula as printed would add t/n each time: 2, 3, 3.7, ... us).
    const uint64_t sizes[] = { 64, 81, 640, 17, 5000 };
    for (size_t i = 0; i < sizeof sizes / sizeof *sizes; i++) {
        net_perf_index_add(&p, sizes[i], (double)sizes[i] * 2e-6);
        T_ASSERT_NEAR(p.t_per_ray, 2e-6, 1e-15);
    }
    T_ASSERT_EQ(p.rays, 64 + 81 + 640 + 17 + 5000);
    // Then it slows to 6 us a ray for as many rays again: the mean is 4 us.
    net_perf_index_add(&p, p.rays, (double)p.rays * 6e-6);
    T_ASSERT_NEAR(p.t_per_ray, 4e-6, 1e-15);
    // Nothing traced, or a time that is no time, changes nothing.
    net_perf_index_add(&p, 0, 1.0);
    net_perf_index_add(&p, 10, NAN);
    net_perf_index_add(&p, 10, -1.0);
    T_ASSERT_NEAR(p.t_per_ray, 4e-6, 1e-15);
}

T_TEST(task_sizes_follow_formula_two_and_never_drop_to_zero)
{
    net_perf_index n[5] = { { 1e-6, 100 }, { 1e-6, 100 }, { 2e-6, 100 }, { 4e-6, 100 }, { 0, 0 } };
    // The mean over the four measured is 2 us a ray.
    T_ASSERT_EQ(net_paper_tasks(n, 5, 0), 2);
    T_ASSERT_EQ(net_paper_tasks(n, 5, 1), 2);
    T_ASSERT_EQ(net_paper_tasks(n, 5, 2), 1);
    T_ASSERT_EQ(net_paper_tasks(n, 5, 3), 1); // floor(0.5) = 0 as printed
    T_ASSERT_EQ(net_paper_tasks(n, 5, 4), 1); // not measured yet
    // Nobody measured (N = 0): one task each.
    net_perf_index none[3] = { 0 };
    for (uint32_t i = 0; i < 3; i++) T_ASSERT_EQ(net_paper_tasks(none, 3, i), 1);
    // A node eight times faster than the mean gets eight (values exact in binary).
    net_perf_index fast[3] = { { 0.125, 1 }, { 1.4375, 1 }, { 1.4375, 1 } };
    T_ASSERT_EQ(net_paper_tasks(fast, 3, 0), 8);
    T_ASSERT_EQ(net_paper_tasks(fast, 3, 1), 1);
}

T_TEST(the_credit_window_hides_one_round_trip_and_no_more)
{
    // Nothing measured: two tiles a thread.
    T_ASSERT_EQ(net_credit_window(4, 0, 0.010, 81, 64), 8);
    // 100 000 rays/s, tiles of 81 rays, a 10 ms round trip: 1000 rays come
    // back during one, 12.3 tiles: the threads' 2 and 13 more.
    T_ASSERT_EQ(net_credit_window(2, 1e5, 0.010, 81, 64), 15);
    // On loopback (no round trip to speak of): the threads alone.
    T_ASSERT_EQ(net_credit_window(2, 1e5, 0, 81, 64), 2);
    // Within its bounds.
    T_ASSERT_EQ(net_credit_window(2, 1e7, 0.050, 81, 64), 64);
    T_ASSERT_EQ(net_credit_window(0, 0, 0, 0, 64), 1);
    T_ASSERT_EQ(net_credit_window(2, 1e5, NAN, 81, 64), 4);
}

T_TEST(throughput_counts_busy_time_only)
{
    const uint64_t ms = 1000000;
    net_rate r = { 0 };
    T_ASSERT_EQ(net_rate_get(&r, 5 * ms), 0);
    net_rate_busy(&r, true, 100 * ms);
    net_rate_busy(&r, true, 120 * ms); // busy already: no change
    net_rate_rays(&r, 1000);
    net_rate_busy(&r, false, 200 * ms); // 100 ms busy, 1000 rays
    T_ASSERT_NEAR(net_rate_get(&r, 200 * ms), 10000, 1e-6);
    // Idle for a second: the rate stays.
    T_ASSERT_NEAR(net_rate_get(&r, 1200 * ms), 10000, 1e-6);
    net_rate_busy(&r, true, 1200 * ms);
    net_rate_rays(&r, 1000);
    // Busy again, 100 ms in: 2000 rays in 200 ms.
    T_ASSERT_NEAR(net_rate_get(&r, 1300 * ms), 10000, 1e-6);
    T_ASSERT_NEAR(net_rate_get(&r, 1400 * ms), 2000.0 / 0.3, 1e-6);
}

T_TEST(throughput_leaves_out_a_round_trip_a_busy_spell)
{
    const uint64_t ms = 1000000;
    // One tile at a time over a 50 ms round trip, each traced in 20 ms: a
    // spell is 70 ms, 20 of them tracing.
    net_rate r = { .rtt_s = 0.050 };
    for (uint64_t t = 0; t < 10; t++) {
        net_rate_busy(&r, true, (1 + 100 * t) * ms);
        net_rate_rays(&r, 400);
        net_rate_busy(&r, false, (71 + 100 * t) * ms);
    }
    T_ASSERT_NEAR(net_rate_get(&r, 2000 * ms), 400 / 0.020, 1e-6);
    // So its credit window covers the round trip: 1 + 20000 * 0.05 / 400.
    T_ASSERT_EQ(net_credit_window(1, net_rate_get(&r, 2000 * ms), r.rtt_s, 400, 64), 4);
    // A spell shorter than the round trip counts a tenth of itself.
    net_rate q = { .rtt_s = 0.050 };
    net_rate_busy(&q, true, 1 * ms);
    net_rate_rays(&q, 100);
    T_ASSERT_NEAR(net_rate_get(&q, 41 * ms), 100 / 0.004, 1e-6);
}

T_TEST(a_straggler_is_out_past_one_and_a_half_medians)
{
    net_times t = { 0 };
    T_ASSERT(!net_straggler(&t, 100.0)); // no median yet
    const double ms[] = { 10, 12, 8, 9, 11 };
    for (size_t i = 0; i < 3; i++) net_times_add(&t, ms[i] * 1e-3);
    T_ASSERT_EQ(net_times_median(&t), 0); // three results: not yet
    for (size_t i = 3; i < 5; i++) net_times_add(&t, ms[i] * 1e-3);
    T_ASSERT_NEAR(net_times_median(&t), 10e-3, 1e-12);
    T_ASSERT(!net_straggler(&t, 14e-3));
    T_ASSERT(net_straggler(&t, 16e-3));
    net_times_add(&t, 100e-3); // six: the mean of the middle two
    T_ASSERT_NEAR(net_times_median(&t), 10.5e-3, 1e-12);
    // Only the last NET_TIMES count: a worker that slowed to 40 ms.
    for (int i = 0; i < NET_TIMES; i++) net_times_add(&t, 40e-3);
    T_ASSERT_NEAR(net_times_median(&t), 40e-3, 1e-12);
    T_ASSERT(!net_straggler(&t, 55e-3));
    T_ASSERT(net_straggler(&t, 61e-3));
}

int main(int argc, char **argv) { return t_main(argc, argv); }
