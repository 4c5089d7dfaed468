/* t.h: Mirage's test runner (TAP output), after libuv's task.h.
 *
 *   T_TEST(queue_push_when_full_returns_eagain) { ... T_ASSERT_EQ(a, b); }
 *   int main(int argc, char **argv) { return t_main(argc, argv); }
 *
 * Tests register themselves (constructor attribute) and run in file order.
 * A failed assertion prints both values with file:line and ends that test;
 * the others still run. T_SKIP("why") marks a test skipped. A test name on the
 * command line runs only that test.
 */
#ifndef MIRAGE_T_H
#define MIRAGE_T_H

#include <inttypes.h>
#include <math.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef void (*t_fn)(void);
typedef struct t_case { const char *name; t_fn fn; } t_case;

#define T_MAX_CASES 256
static t_case t__cases[T_MAX_CASES];
static int t__count;
static jmp_buf t__jmp;
static int t__failed_here;
static const char *t__skip_reason;

#define T_TEST(name)                                                          \
    static void t_##name(void);                                               \
    __attribute__((constructor)) static void t_reg_##name(void)               \
    {                                                                         \
        if (t__count < T_MAX_CASES) t__cases[t__count++] = (t_case){ #name, t_##name }; \
    }                                                                         \
    static void t_##name(void)

#define T_FAIL(...)                                                           \
    do {                                                                      \
        printf("# %s:%d: ", __FILE__, __LINE__);                              \
        printf(__VA_ARGS__);                                                  \
        printf("\n");                                                         \
        t__failed_here = 1;                                                   \
        longjmp(t__jmp, 1);                                                   \
    } while (0)

#define T_SKIP(reason)                                                        \
    do {                                                                      \
        t__skip_reason = (reason);                                            \
        longjmp(t__jmp, 1);                                                   \
    } while (0)

#define T_ASSERT(cond)                                                        \
    do {                                                                      \
        if (!(cond)) T_FAIL("assertion failed: %s", #cond);                   \
    } while (0)

#define T_ASSERT_EQ(a, b)                                                     \
    do {                                                                      \
        long long t_a_ = (long long)(a), t_b_ = (long long)(b);               \
        if (t_a_ != t_b_) T_FAIL("%s == %s: %lld != %lld", #a, #b, t_a_, t_b_); \
    } while (0)

#define T_ASSERT_NE(a, b)                                                     \
    do {                                                                      \
        long long t_a_ = (long long)(a), t_b_ = (long long)(b);               \
        if (t_a_ == t_b_) T_FAIL("%s != %s: both %lld", #a, #b, t_a_);        \
    } while (0)

#define T_ASSERT_LE(a, b)                                                     \
    do {                                                                      \
        double t_a_ = (double)(a), t_b_ = (double)(b);                        \
        if (!(t_a_ <= t_b_)) T_FAIL("%s <= %s: %g > %g", #a, #b, t_a_, t_b_); \
    } while (0)

#define T_ASSERT_NEAR(a, b, tol)                                              \
    do {                                                                      \
        double t_a_ = (double)(a), t_b_ = (double)(b), t_t_ = (double)(tol);  \
        if (!(fabs(t_a_ - t_b_) <= t_t_))                                     \
            T_FAIL("%s ~ %s: %.9g vs %.9g (tol %g)", #a, #b, t_a_, t_b_, t_t_); \
    } while (0)

#define T_ASSERT_STR_CONTAINS(hay, needle)                                    \
    do {                                                                      \
        const char *t_h_ = (hay), *t_n_ = (needle);                           \
        if (!t_h_ || !strstr(t_h_, t_n_))                                     \
            T_FAIL("\"%s\" does not contain \"%s\"", t_h_ ? t_h_ : "(null)", t_n_); \
    } while (0)

static inline int t_main(int argc, char **argv)
{
    setvbuf(stdout, NULL, _IOLBF, 0);
    int selected = 0;
    for (int i = 0; i < t__count; i++)
        if (argc < 2 || strcmp(argv[1], t__cases[i].name) == 0) selected++;
    printf("1..%d\n", selected);
    int n = 0, failed = 0;
    for (int i = 0; i < t__count; i++) {
        if (argc >= 2 && strcmp(argv[1], t__cases[i].name) != 0) continue;
        n++;
        t__failed_here = 0;
        t__skip_reason = NULL;
        if (setjmp(t__jmp) == 0) t__cases[i].fn();
        if (t__skip_reason)
            printf("ok %d - %s # SKIP %s\n", n, t__cases[i].name, t__skip_reason);
        else if (t__failed_here)
            printf("not ok %d - %s\n", n, t__cases[i].name), failed++;
        else
            printf("ok %d - %s\n", n, t__cases[i].name);
    }
    return failed ? 1 : 0;
}

#endif
