/* core: the layer every other module stands on.
 *
 * Error codes, logging to a pluggable sink, allocation that aborts on
 * impossible sizes, assertions, time, a terminal progress bar and a bounded
 * multi-producer queue. No module below core; nothing here knows of Vulkan,
 * Embree, libuv or SDL. Every function is safe to call from any thread unless
 * its comment says otherwise.
 */
#ifndef MIRAGE_CORE_H
#define MIRAGE_CORE_H

#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <threads.h>

#define MIRAGE_VERSION "0.1.0"

/* ---- errors ---------------------------------------------------------------
 * Runtime failures are negative CORE_E* values; 0 is success. */
#define CORE_ERRNO_MAP(X)                                   \
    X(ENOMEM, "out of memory")                              \
    X(EIO, "input/output error")                            \
    X(ENOENT, "no such file")                               \
    X(EPARSE, "parse error")                                \
    X(EINVAL, "invalid argument")                           \
    X(ERANGE, "value out of range")                         \
    X(EAGAIN, "resource temporarily unavailable")           \
    X(ENODEV, "no suitable device")                         \
    X(EVULKAN, "Vulkan error")                              \
    X(EEMBREE, "Embree error")                              \
    X(EUSAGE, "usage error")                                \
    X(ECLOSED, "closed")

enum core_errno {
    CORE_OK = 0,
#define CORE_X(name, text) CORE_##name,
    CORE__EFIRST = -100,
    CORE_ERRNO_MAP(CORE_X)
#undef CORE_X
};

/* A static string for an error code; "unknown error" for anything else. */
const char *core_strerror(int err);

/* ---- logging ----------------------------------------------------------------
 * Lines look like "warn  level: message": the level padded to five columns,
 * the module, the text. The default sink writes to stderr. */
typedef enum core_log_level {
    CORE_LOG_ERROR,
    CORE_LOG_WARN,
    CORE_LOG_INFO,
    CORE_LOG_DEBUG,
} core_log_level;

typedef void (*core_log_sink)(core_log_level level, const char *module,
                              const char *message, void *user);

void core_log(core_log_level level, const char *module, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));
void core_logv(core_log_level level, const char *module, const char *fmt, va_list ap);
/* Lines above `level` are dropped (default CORE_LOG_INFO). */
void core_log_set_level(core_log_level level);
core_log_level core_log_get_level(void);
/* Replace the sink (NULL restores stderr). Tests use this to capture lines. */
void core_log_set_sink(core_log_sink sink, void *user);
const char *core_log_level_name(core_log_level level);

/* ---- assertions and allocation ------------------------------------------- */
#define CORE_ASSERT(cond)                                                      \
    do {                                                                       \
        if (!(cond)) core__assert_fail(#cond, __FILE__, __LINE__);             \
    } while (0)
_Noreturn void core__assert_fail(const char *expr, const char *file, int line);
_Noreturn void core_panic(const char *fmt, ...) __attribute__((format(printf, 1, 2)));

/* Small allocations: abort with the size in the message on failure. */
void *core_malloc(size_t size);
void *core_calloc(size_t count, size_t size);
void *core_realloc(void *ptr, size_t size);
char *core_strdup(const char *s);
/* User-sized allocations: NULL on failure (or when count*size overflows). */
void *core_try_alloc(size_t count, size_t size);
void core_free(void *ptr);

#define CORE_COUNTOF(a) (sizeof(a) / sizeof((a)[0]))
#define CORE_MIN(a, b) ((a) < (b) ? (a) : (b))
#define CORE_MAX(a, b) ((a) > (b) ? (a) : (b))
#define CORE_CLAMP(x, lo, hi) CORE_MIN(CORE_MAX(x, lo), hi)

/* Grow a dynamic array so that `need` elements fit; *cap is updated. */
void *core_grow(void *ptr, size_t elem_size, size_t need, size_t *cap);

/* snprintf into a fixed buffer, always terminated; returns the buffer. */
char *core_fmt(char *buf, size_t size, const char *fmt, ...)
    __attribute__((format(printf, 3, 4)));

/* ---- files ---------------------------------------------------------------- */
/* Read a whole file (NUL-terminated). On failure returns NULL and sets *err. */
char *core_read_file(const char *path, size_t *size, int *err);
/* The folder part of a path ("a/b/c.json" -> "a/b", "c.json" -> "."). */
void core_path_dir(const char *path, char *out, size_t size);
/* dir + "/" + rel, unless rel is absolute: lexical only (no "..", links or
 * folders checked; engine/level confines a level's paths to its folder). */
void core_path_join(const char *dir, const char *rel, char *out, size_t size);

/* ---- string map ----------------------------------------------------------------
 * Strings (any bytes, copied in) to uint32 values, open addressing: what a
 * parser dedups names with in linear time. Not thread-safe; zero-initialise. */
typedef struct core_strmap {
    char **keys;             /* NUL-terminated copies; NULL = empty slot */
    uint32_t *lens, *vals;
    size_t mask, count;      /* mask + 1 slots (a power of two), count used */
} core_strmap;
#define CORE_STRMAP_NONE UINT32_MAX
/* The value stored for the n bytes at key, or CORE_STRMAP_NONE. */
uint32_t core_strmap_get(const core_strmap *m, const char *key, size_t n);
/* Stores key -> val unless key is there; returns the value now held for it
 * (val, or the earlier one). */
uint32_t core_strmap_put(core_strmap *m, const char *key, size_t n, uint32_t val);
void core_strmap_free(core_strmap *m);

/* ---- time ------------------------------------------------------------------ */
uint64_t core_time_ns(void); /* monotonic */
uint32_t core_cpu_count(void); /* processors online, at least 1 */
double core_time_s(void);
void core_sleep_ms(unsigned ms);
/* Sleeps until the core_time_ns() instant t (at once when it has passed). */
void core_sleep_until_ns(uint64_t t);
/* Marks the calling thread as background work (the walkthrough's shadow
 * updates): the scheduler gives it the CPU time frames leave. On Linux the thread alone
 * gets nice 19; elsewhere, and where the system refuses, nothing changes. */
void core_thread_background(void);

/* ---- counted waits -----------------------------------------------------------
 * The render thread must block on nothing but its own frame fence, the
 * swapchain's acquire and present. Every other place where a thread could
 * block goes through these, so that a wait is counted, not assumed away:
 * each thread keeps its own totals (thread-local), and the walkthrough
 * compares the render thread's before and after each frame (frames_waited
 * in `mirage walk --stats`). A wait at load or teardown falls outside every
 * frame and counts for none. */
typedef struct core_waits {
    uint64_t count;            /* times the calling thread blocked */
    uint64_t ns;               /* time it spent blocked, nanoseconds */
} core_waits;
/* The calling thread's totals so far. Any thread. */
core_waits core_waits_get(void);
/* Counts one wait of ns on the calling thread (a fence that was not yet
 * signalled, a device drained): the caller found it would block. Any thread. */
void core_wait_note(uint64_t ns);
/* Locks m: at once when it is free; when another thread holds it, counts
 * a wait on the calling thread and blocks until it has it. Any thread. */
void core_lock(mtx_t *m);
/* cnd_wait(c, m) (m held) that counts a wait on the calling thread. */
void core_cnd_wait(cnd_t *c, mtx_t *m);
/* cnd_timedwait(c, m) (m held) until the core_time_ns() instant until_ns,
 * not counted: thrd_success when signalled, thrd_timedout when the instant
 * has passed (at once, if it had). */
int core_cnd_wait_until(cnd_t *c, mtx_t *m, uint64_t until_ns);

/* ---- progress bar -----------------------------------------------------------
 * Shown on stderr only when it is a terminal and the job has run for over a
 * second. One bar at a time; call from one thread. */
typedef struct core_progress {
    const char *label;
    uint64_t total, done;
    uint64_t start_ns, last_draw_ns;
    bool shown;
} core_progress;
void core_progress_begin(core_progress *p, const char *label, uint64_t total);
void core_progress_step(core_progress *p, uint64_t done);
void core_progress_end(core_progress *p);

/* ---- bounded queue ------------------------------------------------------------
 * A ring of pointers guarded by a mutex. Push hands the item over; a full
 * queue returns CORE_EAGAIN and never blocks. Any thread. */
typedef struct core_queue core_queue;
core_queue *core_queue_create(uint32_t capacity);
void core_queue_destroy(core_queue *q);
int core_queue_push(core_queue *q, void *item);
/* Returns true and stores the oldest item, or false when empty. */
bool core_queue_try_pop(core_queue *q, void **item);
/* The same, but also false (at once) when another thread holds the lock:
 * for the render thread, which must never wait on a lock. */
bool core_queue_pop_nowait(core_queue *q, void **item);
/* Waits up to timeout_ms (0 = do not wait) for an item. Worker threads only:
 * the render thread never calls this with a non-zero timeout. */
bool core_queue_pop_wait(core_queue *q, void **item, unsigned timeout_ms);
/* Wakes every waiter; later pops return false once the queue is empty. */
void core_queue_close(core_queue *q);
uint32_t core_queue_count(core_queue *q);

#endif
