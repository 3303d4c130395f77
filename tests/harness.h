/* The test harness: suites are functions `void suite_NAME(void)` in tests/test_NAME.c; the
 * Makefile lists them into tests/suites.h, and tests/run.c calls each and prints
 * "N passed, N failed" as its last line. A check that fails prints file:line and what differed. */
#ifndef BG_HARNESS_H
#define BG_HARNESS_H

#include <math.h>
#include <stdio.h>

extern int th_passed, th_failed;
extern const char *th_suite;

void th_fail(const char *file, int line, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* Directory of the test data (tests/), from the environment BG_TEST_DIR or "tests". */
const char *th_dir(void);
/* Path under the repository root: th_path("graphs/fig2.xml"); static buffer, 8 rotating. */
const char *th_path(const char *relative);

#define CHECK(cond)                                                   \
    do {                                                              \
        if (cond) th_passed++;                                        \
        else th_fail(__FILE__, __LINE__, "check failed: %s", #cond);  \
    } while (0)

#define CHECK_MSG(cond, ...)                                          \
    do {                                                              \
        if (cond) th_passed++;                                        \
        else th_fail(__FILE__, __LINE__, __VA_ARGS__);                \
    } while (0)

/* |a - b| <= tol, and neither is NaN. */
#define CHECK_NEAR(a, b, tol)                                                          \
    do {                                                                               \
        double th_a_ = (a), th_b_ = (b), th_t_ = (tol);                                \
        if (fabs(th_a_ - th_b_) <= th_t_) th_passed++;                                 \
        else th_fail(__FILE__, __LINE__, "%s = %.17g, %s = %.17g, |diff| %.3g > %.3g", \
                     #a, th_a_, #b, th_b_, fabs(th_a_ - th_b_), th_t_);                \
    } while (0)

#define CHECK_STR(a, b)                                                                \
    do {                                                                               \
        const char *th_a_ = (a), *th_b_ = (b);                                         \
        if (th_a_ && th_b_ && strcmp(th_a_, th_b_) == 0) th_passed++;                  \
        else th_fail(__FILE__, __LINE__, "%s = \"%s\", expected \"%s\"", #a,           \
                     th_a_ ? th_a_ : "(null)", th_b_ ? th_b_ : "(null)");              \
    } while (0)

#endif
