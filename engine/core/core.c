/* core: errors, logging, allocation, files, time, progress bar. */
#include "core.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <threads.h>
#include <time.h>
#include <unistd.h>
#ifdef __linux__
#include <sys/syscall.h>
#endif

/* ---- errors ---------------------------------------------------------------- */
const char *core_strerror(int err)
{
    switch (err) {
    case CORE_OK: return "success";
#define CORE_X(name, text) case CORE_##name: return text;
        CORE_ERRNO_MAP(CORE_X)
#undef CORE_X
    default: return "unknown error";
    }
}

/* ---- logging ----------------------------------------------------------------- */
static core_log_level g_level = CORE_LOG_INFO;
static core_log_sink g_sink;
static void *g_sink_user;
static mtx_t g_log_mtx;
static once_flag g_log_once = ONCE_FLAG_INIT;

static void log_init(void) { mtx_init(&g_log_mtx, mtx_plain); }

const char *core_log_level_name(core_log_level level)
{
    static const char *names[] = { "error", "warn", "info", "debug" };
    return (unsigned)level < CORE_COUNTOF(names) ? names[level] : "?";
}

void core_log_set_level(core_log_level level) { g_level = level; }
core_log_level core_log_get_level(void) { return g_level; }

void core_log_set_sink(core_log_sink sink, void *user)
{
    call_once(&g_log_once, log_init);
    core_lock(&g_log_mtx);
    g_sink = sink;
    g_sink_user = user;
    mtx_unlock(&g_log_mtx);
}

void core_logv(core_log_level level, const char *module, const char *fmt, va_list ap)
{
    if (level > g_level) return;
    call_once(&g_log_once, log_init);
    char msg[1024];
    vsnprintf(msg, sizeof msg, fmt, ap);
    core_lock(&g_log_mtx);
    if (g_sink) {
        g_sink(level, module, msg, g_sink_user);
    } else {
        fprintf(stderr, "%-5s %s: %s\n", core_log_level_name(level), module, msg);
        fflush(stderr);
    }
    mtx_unlock(&g_log_mtx);
}

void core_log(core_log_level level, const char *module, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    core_logv(level, module, fmt, ap);
    va_end(ap);
}

/* ---- assertions and allocation ------------------------------------------------ */
void core__assert_fail(const char *expr, const char *file, int line)
{
    fprintf(stderr, "%s:%d: assertion failed: %s\n", file, line, expr);
    abort();
}

void core_panic(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("fatal: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    abort();
}

void *core_malloc(size_t size)
{
    void *p = malloc(size ? size : 1);
    if (!p) core_panic("out of memory allocating %zu bytes", size);
    return p;
}

void *core_calloc(size_t count, size_t size)
{
    void *p = calloc(count ? count : 1, size ? size : 1);
    if (!p) core_panic("out of memory allocating %zu x %zu bytes", count, size);
    return p;
}

void *core_realloc(void *ptr, size_t size)
{
    void *p = realloc(ptr, size ? size : 1);
    if (!p) core_panic("out of memory reallocating %zu bytes", size);
    return p;
}

char *core_strdup(const char *s)
{
    size_t n = strlen(s) + 1;
    return memcpy(core_malloc(n), s, n);
}

void *core_try_alloc(size_t count, size_t size)
{
    if (size && count > SIZE_MAX / size) return NULL;
    size_t bytes = count * size;
    return malloc(bytes ? bytes : 1);
}

void core_free(void *ptr) { free(ptr); }

void *core_grow(void *ptr, size_t elem_size, size_t need, size_t *cap)
{
    if (need <= *cap) return ptr;
    size_t n = *cap ? *cap : 16;
    while (n < need) {
        if (n > SIZE_MAX / 2 / elem_size) core_panic("array of %zu elements too large", need);
        n *= 2;
    }
    *cap = n;
    return core_realloc(ptr, n * elem_size);
}

char *core_fmt(char *buf, size_t size, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(buf, size, fmt, ap);
    va_end(ap);
    return buf;
}

/* ---- files ------------------------------------------------------------------- */
char *core_read_file(const char *path, size_t *size, int *err)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        if (err) *err = errno == ENOENT ? CORE_ENOENT : CORE_EIO;
        return NULL;
    }
    size_t cap = 1 << 16, n = 0;
    char *buf = core_malloc(cap);
    for (;;) {
        if (cap - n < 2) {
            if (cap > ((size_t)1 << 31)) { // 2 GiB: no level file is that big
                free(buf);
                fclose(f);
                if (err) *err = CORE_ERANGE;
                return NULL;
            }
            cap *= 2;
            buf = core_realloc(buf, cap);
        }
        size_t got = fread(buf + n, 1, cap - n - 1, f);
        n += got;
        if (got == 0) break;
    }
    bool bad = ferror(f);
    fclose(f);
    if (bad) {
        free(buf);
        if (err) *err = CORE_EIO;
        return NULL;
    }
    buf[n] = '\0';
    if (size) *size = n;
    return buf;
}

void core_path_dir(const char *path, char *out, size_t size)
{
    const char *slash = strrchr(path, '/');
    if (!slash) {
        snprintf(out, size, ".");
    } else if (slash == path) {
        snprintf(out, size, "/");
    } else {
        snprintf(out, size, "%.*s", (int)(slash - path), path);
    }
}

void core_path_join(const char *dir, const char *rel, char *out, size_t size)
{
    if (rel[0] == '/' || !dir[0] || strcmp(dir, ".") == 0)
        snprintf(out, size, "%s", rel);
    else
        snprintf(out, size, "%s/%s", dir, rel);
}

/* ---- string map --------------------------------------------------------------- */
static uint64_t str_hash(const char *key, size_t n)
{
    uint64_t h = 1469598103934665603ull; // FNV-1a
    for (size_t i = 0; i < n; i++) h = (h ^ (unsigned char)key[i]) * 1099511628211ull;
    return h ^ (h >> 32);
}

/* The slot holding key, or the empty slot where it would go. */
static size_t strmap_slot(const core_strmap *m, const char *key, size_t n)
{
    size_t i = (size_t)str_hash(key, n) & m->mask;
    while (m->keys[i] && !(m->lens[i] == n && memcmp(m->keys[i], key, n) == 0)) i = (i + 1) & m->mask;
    return i;
}

uint32_t core_strmap_get(const core_strmap *m, const char *key, size_t n)
{
    if (!m->keys) return CORE_STRMAP_NONE;
    size_t i = strmap_slot(m, key, n);
    return m->keys[i] ? m->vals[i] : CORE_STRMAP_NONE;
}

static void strmap_grow(core_strmap *m)
{
    core_strmap old = *m;
    size_t slots = old.keys ? (old.mask + 1) * 2 : 16;
    m->keys = core_calloc(slots, sizeof *m->keys);
    m->lens = core_malloc(slots * sizeof *m->lens);
    m->vals = core_malloc(slots * sizeof *m->vals);
    m->mask = slots - 1;
    for (size_t i = 0; old.keys && i <= old.mask; i++) {
        if (!old.keys[i]) continue;
        size_t j = strmap_slot(m, old.keys[i], old.lens[i]);
        m->keys[j] = old.keys[i];
        m->lens[j] = old.lens[i];
        m->vals[j] = old.vals[i];
    }
    core_free(old.keys);
    core_free(old.lens);
    core_free(old.vals);
}

uint32_t core_strmap_put(core_strmap *m, const char *key, size_t n, uint32_t val)
{
    CORE_ASSERT(n < UINT32_MAX);
    if (!m->keys || (m->count + 1) * 2 > m->mask + 1) strmap_grow(m); // at most half full
    size_t i = strmap_slot(m, key, n);
    if (m->keys[i]) return m->vals[i];
    char *k = core_malloc(n + 1);
    memcpy(k, key, n);
    k[n] = '\0';
    m->keys[i] = k;
    m->lens[i] = (uint32_t)n;
    m->vals[i] = val;
    m->count++;
    return val;
}

void core_strmap_free(core_strmap *m)
{
    for (size_t i = 0; m->keys && i <= m->mask; i++) core_free(m->keys[i]);
    core_free(m->keys);
    core_free(m->lens);
    core_free(m->vals);
    *m = (core_strmap){ 0 };
}

/* ---- time ------------------------------------------------------------------ */
uint64_t core_time_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

double core_time_s(void) { return (double)core_time_ns() * 1e-9; }

uint32_t core_cpu_count(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n > 0 ? (uint32_t)n : 1u;
}

void core_sleep_ms(unsigned ms)
{
    struct timespec ts = { .tv_sec = ms / 1000, .tv_nsec = (long)(ms % 1000) * 1000000L };
    while (nanosleep(&ts, &ts) != 0 && errno == EINTR) {
    }
}

void core_sleep_until_ns(uint64_t t)
{
    struct timespec ts = { .tv_sec = (time_t)(t / 1000000000ull), .tv_nsec = (long)(t % 1000000000ull) };
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, NULL) == EINTR) {
    }
}

void core_thread_background(void)
{
#ifdef __linux__
    // Linux keeps a nice value per thread: the thread id names this one alone.
    (void)setpriority(PRIO_PROCESS, (id_t)syscall(SYS_gettid), 19);
#endif
}

/* ---- counted waits ------------------------------------------------------------- */
static _Thread_local core_waits t_waits;

core_waits core_waits_get(void) { return t_waits; }

void core_wait_note(uint64_t ns)
{
    t_waits.count++;
    t_waits.ns += ns;
}

void core_lock(mtx_t *m)
{
    if (mtx_trylock(m) == thrd_success) return;
    uint64_t t0 = core_time_ns();
    mtx_lock(m);
    core_wait_note(core_time_ns() - t0);
}

void core_cnd_wait(cnd_t *c, mtx_t *m)
{
    uint64_t t0 = core_time_ns();
    cnd_wait(c, m);
    core_wait_note(core_time_ns() - t0);
}

int core_cnd_wait_until(cnd_t *c, mtx_t *m, uint64_t until_ns)
{
    uint64_t now = core_time_ns();
    if (until_ns <= now) return thrd_timedout;
    // cnd_timedwait takes a TIME_UTC instant: the time left, from the wall clock's now.
    struct timespec ts;
    timespec_get(&ts, TIME_UTC);
    uint64_t left = until_ns - now;
    ts.tv_sec += (time_t)(left / 1000000000);
    ts.tv_nsec += (long)(left % 1000000000);
    if (ts.tv_nsec >= 1000000000) {
        ts.tv_sec++;
        ts.tv_nsec -= 1000000000;
    }
    return cnd_timedwait(c, m, &ts);
}

/* ---- progress bar ------------------------------------------------------------- */
static void progress_draw(core_progress *p, bool final)
{
    const int width = 30;
    double frac = p->total ? (double)p->done / (double)p->total : 1.0;
    if (frac > 1.0) frac = 1.0;
    int fill = (int)(frac * width + 0.5);
    char bar[64];
    for (int i = 0; i < width; i++) bar[i] = i < fill ? '#' : '.';
    bar[width] = '\0';
    double el = (double)(core_time_ns() - p->start_ns) * 1e-9;
    fprintf(stderr, "\r%s [%s] %3d%% %llu/%llu %.1fs%s", p->label, bar, (int)(frac * 100),
            (unsigned long long)p->done, (unsigned long long)p->total, el, final ? "\n" : "");
    fflush(stderr);
}

void core_progress_begin(core_progress *p, const char *label, uint64_t total)
{
    *p = (core_progress){ .label = label, .total = total, .start_ns = core_time_ns() };
}

void core_progress_step(core_progress *p, uint64_t done)
{
    p->done = done;
    if (!isatty(STDERR_FILENO)) return;
    uint64_t now = core_time_ns();
    if (!p->shown && now - p->start_ns < 1000000000ull) return;
    if (p->shown && now - p->last_draw_ns < 100000000ull && done < p->total) return;
    p->shown = true;
    p->last_draw_ns = now;
    progress_draw(p, false);
}

void core_progress_end(core_progress *p)
{
    if (p->shown) {
        p->done = p->total;
        progress_draw(p, true);
    }
    p->shown = false;
}
