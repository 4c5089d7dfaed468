/* core: errors, logging sink, queue, counted waits, paths. */
#include <stdatomic.h>
#include <string.h>
#include <threads.h>

#include "core.h"
#include "t.h"

T_TEST(strerror_names_every_code)
{
    T_ASSERT_STR_CONTAINS(core_strerror(CORE_OK), "success");
    T_ASSERT_STR_CONTAINS(core_strerror(CORE_EPARSE), "parse");
    T_ASSERT_STR_CONTAINS(core_strerror(CORE_EAGAIN), "temporarily");
    T_ASSERT_STR_CONTAINS(core_strerror(12345), "unknown");
}

static char g_line[256];
static core_log_level g_lvl;
static void sink(core_log_level level, const char *module, const char *message, void *user)
{
    (void)user;
    g_lvl = level;
    snprintf(g_line, sizeof g_line, "%s|%s", module, message);
}

T_TEST(log_goes_to_sink_with_level_and_module)
{
    core_log_set_sink(sink, NULL);
    core_log(CORE_LOG_WARN, "level", "file.json:%d: odd", 7);
    core_log_set_sink(NULL, NULL);
    T_ASSERT_EQ(g_lvl, CORE_LOG_WARN);
    T_ASSERT(strcmp(g_line, "level|file.json:7: odd") == 0);
    T_ASSERT(strcmp(core_log_level_name(CORE_LOG_WARN), "warn") == 0);
}

T_TEST(log_drops_lines_above_the_level)
{
    g_line[0] = '\0';
    core_log_set_sink(sink, NULL);
    core_log(CORE_LOG_DEBUG, "x", "hidden");
    core_log_set_sink(NULL, NULL);
    T_ASSERT_EQ(g_line[0], '\0');
}

T_TEST(queue_push_when_full_returns_eagain)
{
    core_queue *q = core_queue_create(2);
    int a = 1, b = 2, c = 3;
    T_ASSERT_EQ(core_queue_push(q, &a), CORE_OK);
    T_ASSERT_EQ(core_queue_push(q, &b), CORE_OK);
    T_ASSERT_EQ(core_queue_push(q, &c), CORE_EAGAIN);
    void *out;
    T_ASSERT(core_queue_try_pop(q, &out) && out == &a);
    T_ASSERT_EQ(core_queue_push(q, &c), CORE_OK);
    T_ASSERT(core_queue_try_pop(q, &out) && out == &b);
    T_ASSERT(core_queue_try_pop(q, &out) && out == &c);
    T_ASSERT(!core_queue_try_pop(q, &out));
    core_queue_destroy(q);
}

T_TEST(queue_close_wakes_waiters_and_refuses_pushes)
{
    core_queue *q = core_queue_create(4);
    core_queue_close(q);
    void *out;
    uint64_t t0 = core_time_ns();
    T_ASSERT(!core_queue_pop_wait(q, &out, 60000));
    T_ASSERT((core_time_ns() - t0) < 30000000000ull); // did not wait out the timeout, however slow the machine
    int a;
    T_ASSERT_EQ(core_queue_push(q, &a), CORE_ECLOSED);
    core_queue_destroy(q);
}

T_TEST(queue_pop_nowait_takes_items_like_try_pop)
{
    core_queue *q = core_queue_create(2);
    int a = 1;
    void *out = NULL;
    T_ASSERT(!core_queue_pop_nowait(q, &out));
    T_ASSERT_EQ(core_queue_push(q, &a), CORE_OK);
    T_ASSERT(core_queue_pop_nowait(q, &out) && out == &a);
    core_queue_destroy(q);
}

typedef struct holder {
    mtx_t mtx;
    atomic_bool held;
} holder;

static int hold_30ms(void *arg)
{
    holder *h = arg;
    mtx_lock(&h->mtx);
    atomic_store(&h->held, true);
    core_sleep_ms(30);
    mtx_unlock(&h->mtx);
    return 0;
}

T_TEST(lock_counts_a_wait_only_when_another_thread_holds_the_mutex)
{
    holder h;
    T_ASSERT_EQ(mtx_init(&h.mtx, mtx_plain), thrd_success);
    atomic_init(&h.held, false);
    core_waits w0 = core_waits_get();
    core_lock(&h.mtx); // free: taken at once, no wait
    mtx_unlock(&h.mtx);
    T_ASSERT_EQ(core_waits_get().count, w0.count);
    thrd_t th;
    T_ASSERT_EQ(thrd_create(&th, hold_30ms, &h), thrd_success);
    while (!atomic_load(&h.held)) core_sleep_ms(1);
    core_lock(&h.mtx);
    mtx_unlock(&h.mtx);
    thrd_join(th, NULL);
    core_waits w1 = core_waits_get();
    T_ASSERT_EQ(w1.count, w0.count + 1);
    T_ASSERT(w1.ns - w0.ns >= 5000000ull); // the holder kept it 30 ms
    mtx_destroy(&h.mtx);
}

T_TEST(queue_pop_wait_counts_its_wait_for_an_item)
{
    core_queue *q = core_queue_create(2);
    int a = 1;
    void *out;
    core_waits w0 = core_waits_get();
    T_ASSERT_EQ(core_queue_push(q, &a), CORE_OK);
    T_ASSERT(core_queue_pop_wait(q, &out, 50) && out == &a); // an item: no wait
    T_ASSERT_EQ(core_waits_get().count, w0.count);
    T_ASSERT(!core_queue_pop_wait(q, &out, 20));
    T_ASSERT_EQ(core_waits_get().count, w0.count + 1);
    core_queue_destroy(q);
}

T_TEST(paths_join_relative_to_the_folder)
{
    char d[64], j[128];
    core_path_dir("levels/atrium/atrium.json", d, sizeof d);
    T_ASSERT(strcmp(d, "levels/atrium") == 0);
    core_path_dir("atrium.json", d, sizeof d);
    T_ASSERT(strcmp(d, ".") == 0);
    core_path_join("levels/atrium", "../shared/x.obj", j, sizeof j);
    T_ASSERT(strcmp(j, "levels/atrium/../shared/x.obj") == 0);
    core_path_join("levels/atrium", "/abs/x.obj", j, sizeof j);
    T_ASSERT(strcmp(j, "/abs/x.obj") == 0);
}

T_TEST(strmap_keeps_the_first_value_of_each_name)
{
    core_strmap m = { 0 };
    T_ASSERT_EQ(core_strmap_get(&m, "a", 1), CORE_STRMAP_NONE);
    char key[32];
    for (uint32_t i = 0; i < 20000; i++) {
        int n = snprintf(key, sizeof key, "name_%u", i);
        T_ASSERT_EQ(core_strmap_put(&m, key, (size_t)n, i), i);
    }
    T_ASSERT_EQ(m.count, 20000);
    T_ASSERT_EQ(core_strmap_put(&m, "name_7", 6, 99), 7); // already there: the first value stays
    T_ASSERT_EQ(core_strmap_get(&m, "name_19999", 10), 19999);
    T_ASSERT_EQ(core_strmap_get(&m, "name_1999", 9), 1999);
    T_ASSERT_EQ(core_strmap_get(&m, "name_20000", 10), CORE_STRMAP_NONE);
    // Bytes, not C strings: a prefix or an embedded NUL is another key.
    T_ASSERT_EQ(core_strmap_put(&m, "x\0y", 3, 5), 5);
    T_ASSERT_EQ(core_strmap_get(&m, "x", 1), CORE_STRMAP_NONE);
    T_ASSERT_EQ(core_strmap_get(&m, "x\0y", 3), 5);
    core_strmap_free(&m);
    T_ASSERT_EQ(core_strmap_get(&m, "name_7", 6), CORE_STRMAP_NONE);
}

T_TEST(try_alloc_refuses_overflowing_sizes)
{
    T_ASSERT(core_try_alloc(SIZE_MAX / 2, 4) == NULL);
    void *p = core_try_alloc(10, 10);
    T_ASSERT(p != NULL);
    core_free(p);
}

int main(int argc, char **argv) { return t_main(argc, argv); }
