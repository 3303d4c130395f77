/* The CLI's CSV writer (cli/csv.c): the fast shortest round-trip number formatter against its
 * definition (the smallest "%.*g" precision that strtod reads back) on doubles of every kind —
 * random bit patterns over the whole exponent range, subnormals, powers of two and their
 * neighbours, integers, short decimals, negative zero, inf and nan — the buffered writer (whole
 * rows, a failed write reported), and the choice of columns (--columns patterns, the default
 * for very large models).
 *
 * BG_CSV_SAMPLES sets how many random doubles of each kind are compared (default 10000; the
 * formatter was checked once with BG_CSV_SAMPLES=1500000: 1.2e7 random doubles, no
 * difference). */
#define _POSIX_C_SOURCE 200809L

#include <fcntl.h>
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../cli/csv.h"
#include "harness.h"

static uint64_t rng_state = 0x9e3779b97f4a7c15u;

static uint64_t next_random(void)
{
    /* xorshift64* */
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 0x2545f4914f6cdd1du;
}

static double from_bits(uint64_t bits)
{
    double x;
    memcpy(&x, &bits, sizeof x);
    return x;
}

static long mismatches, not_exact;

/* Compares the fast and the reference formatter on x, and that the text reads back as x
 * bit for bit (nan: as a nan). Reports only the first few failures. */
static void compare(double x)
{
    char fast[CSV_NUMBER_MAX], reference[CSV_NUMBER_MAX];
    csv_format_double(fast, x);
    csv_format_double_reference(reference, x);
    if (strcmp(fast, reference) != 0) {
        if (mismatches++ < 5)
            th_fail(__FILE__, __LINE__, "%a: fast \"%s\", reference \"%s\"", x, fast, reference);
        return;
    }
    double back = strtod(fast, NULL);
    /* bit for bit but for zero's sign, which is not written */
    int exact = isnan(x) ? isnan(back) : x == 0 ? back == 0 : memcmp(&back, &x, sizeof x) == 0;
    if (!exact && not_exact++ < 5)
        th_fail(__FILE__, __LINE__, "%a: \"%s\" reads back as %a", x, fast, back);
}

static void check_format(double x, const char *expected)
{
    char text[CSV_NUMBER_MAX];
    int length = csv_format_double(text, x);
    CHECK_STR(text, expected);
    CHECK((size_t)length == strlen(text));
}

static void test_known_numbers(void)
{
    check_format(0.3, "0.3");
    check_format(0.1 + 0.2, "0.30000000000000004");
    check_format(1.0 / 3.0, "0.3333333333333333");
    check_format(2.0 / 3.0, "0.6666666666666666");
    check_format(0.0, "0");
    check_format(-0.0, "0"); /* never "-0": the sign of a zero is no value a reader needs */
    check_format(1.0, "1");
    check_format(-2.5, "-2.5");
    check_format(100.0, "100");
    check_format(1e15, "1000000000000000");
    check_format(1e16, "1e+16");
    check_format(1234567890123456.7, "1234567890123456.8");
    check_format(20.0, "20");
    check_format(123456.0, "123456");
    check_format(1e21, "1e+21");
    check_format(1e-5, "1e-05");
    check_format(0.0001, "0.0001");
    check_format(0.01 * 3, "0.03");
    check_format(9007199254740993.0, "9007199254740992");
    check_format(DBL_MAX, "1.7976931348623157e+308");
    check_format(DBL_MIN, "2.2250738585072014e-308");
    check_format(5e-324, "5e-324");
    check_format(-4.9406564584124654e-324, "-5e-324");
    check_format(HUGE_VAL, "inf");
    check_format(-HUGE_VAL, "-inf");
    check_format(NAN, "nan");
    char text[CSV_NUMBER_MAX];
    csv_format_double(text, -2.2250738585072014e-308);
    CHECK(strlen(text) < CSV_NUMBER_MAX);
}

static void test_against_reference(void)
{
    const char *env = getenv("BG_CSV_SAMPLES");
    long samples = env && *env ? atol(env) : 10000;
    mismatches = not_exact = 0;

    double specials[] = {0.0,     -0.0,     HUGE_VAL, -HUGE_VAL,    NAN,         -NAN,
                         DBL_MAX, -DBL_MAX, DBL_MIN,  DBL_TRUE_MIN, DBL_EPSILON, 0.1,
                         0.2,     0.5,      1e23,     9.5,          0.95};
    for (size_t i = 0; i < sizeof specials / sizeof specials[0]; i++) compare(specials[i]);

    /* Powers of two over the whole range (subnormal ones too) and their neighbours: the
     * asymmetric rounding intervals. */
    for (int e = -1074; e <= 1023; e++) {
        double x = ldexp(1.0, e);
        compare(x);
        compare(-x);
        compare(nextafter(x, 0));
        compare(nextafter(x, HUGE_VAL));
    }
    /* Powers of ten and their neighbours. */
    for (int e = -323; e <= 308; e++) {
        char text[32];
        snprintf(text, sizeof text, "1e%d", e);
        double x = strtod(text, NULL);
        compare(x);
        compare(nextafter(x, 0));
        compare(nextafter(x, HUGE_VAL));
    }
    for (long i = 0; i < samples; i++) {
        uint64_t bits = next_random();
        compare(from_bits(bits));                       /* any double */
        compare(from_bits(bits & 0x800fffffffffffffu)); /* subnormal */
        compare(from_bits((bits & 0x000fffffffffffffu) | 0x3ff0000000000000u) - 1.0); /* [0, 1) */
        compare((double)(int64_t)(next_random() >> (next_random() % 64)));            /* integers */
        compare((double)(int64_t)(next_random() % 100001) / 100.0);                   /* t = k dt */
        compare((double)(int64_t)(next_random() % 100001) * 0.01);
        /* short decimals: few digits, any exponent */
        char text[40];
        snprintf(text, sizeof text, "%llue%d", (unsigned long long)(next_random() % 100000000000u),
                 (int)(next_random() % 600) - 300);
        compare(strtod(text, NULL));
        /* 16- and 17-digit decimals near the midpoints the rounding must not misjudge */
        snprintf(text, sizeof text, "%.16e", from_bits(bits >> 2));
        size_t length = strlen(text);
        char *e = strchr(text, 'e');
        if (e && e - text >= 3 && length < sizeof text) {
            e[-1] = '5';
            e[-2] = '0';
            compare(strtod(text, NULL));
        }
    }
    CHECK_MSG(mismatches == 0, "%ld doubles formatted unlike the reference", mismatches);
    CHECK_MSG(not_exact == 0, "%ld doubles do not read back", not_exact);
}

/* The writer into a pipe-less temporary file: whole rows, the header first, columns chosen. */
static void test_writer(void)
{
    char path[] = "/tmp/bg-csv-XXXXXX";
    int fd = mkstemp(path);
    if (fd < 0) {
        th_fail(__FILE__, __LINE__, "mkstemp failed");
        return;
    }
    CsvWriter writer;
    CHECK(csv_writer_init(&writer, fd) == 0);
    const char *names[] = {"t", "x", "y", "H"};
    int columns[] = {0, 2, 3};
    CHECK(csv_writer_header(&writer, names, columns, 3) == 0);
    double row[] = {0.5, 1.0, 0.1 + 0.2, -0.0};
    for (int i = 0; i < 3; i++) CHECK(csv_writer_row(&writer, row, columns, 3) == 0);
    CHECK(csv_writer_flush(&writer) == 0);
    csv_writer_free(&writer);
    close(fd);

    FILE *file = fopen(path, "r");
    char text[256] = "";
    size_t length = file ? fread(text, 1, sizeof text - 1, file) : 0;
    text[length] = '\0';
    if (file) fclose(file);
    unlink(path);
    CHECK_STR(text, "t,y,H\n0.5,0.30000000000000004,0\n0.5,0.30000000000000004,0\n"
                    "0.5,0.30000000000000004,0\n");

    /* A write that fails is reported and stays failed. */
    int full = open("/dev/full", O_WRONLY);
    if (full >= 0) {
        CHECK(csv_writer_init(&writer, full) == 0);
        CHECK(csv_writer_header(&writer, names, columns, 3) == -1);
        CHECK(writer.write_errno != 0);
        CHECK(csv_writer_row(&writer, row, columns, 3) == -1);
        csv_writer_free(&writer);
        close(full);
    }

    /* A row longer than the buffer grows it. */
    enum { WIDE = 100000 };
    int *wide_columns = malloc(WIDE * sizeof *wide_columns);
    double *wide_row = malloc(WIDE * sizeof *wide_row);
    int null_fd = open("/dev/null", O_WRONLY);
    if (wide_columns && wide_row && null_fd >= 0) {
        for (int i = 0; i < WIDE; i++) {
            wide_columns[i] = i;
            wide_row[i] = -1.0 / (i + 3.0);
        }
        CHECK(csv_writer_init(&writer, null_fd) == 0);
        for (int i = 0; i < 3; i++)
            CHECK(csv_writer_row(&writer, wide_row, wide_columns, WIDE) == 0);
        CHECK(csv_writer_flush(&writer) == 0);
        csv_writer_free(&writer);
    }
    if (null_fd >= 0) close(null_fd);
    free(wide_columns);
    free(wide_row);
}

static int chosen_are(const int *columns, int n, const char *expected, const char *const *names)
{
    char text[512] = "";
    for (int i = 0; i < n; i++) {
        if (i) strcat(text, ",");
        strcat(text, names[columns[i]]);
    }
    if (strcmp(text, expected) == 0) return 1;
    th_fail(__FILE__, __LINE__, "columns \"%s\", expected \"%s\"", text, expected);
    return 0;
}

static void test_columns(void)
{
    const char *names[] = {"t", "p_1", "p_2", "q_1", "board.x", "speed", "H"};
    CsvColumns model = {names, 7, 4};
    int columns[7], n, no_memory = 0;
    char bad[64];

    const char *one[] = {"p_*"};
    CHECK(csv_choose_columns(&model, one, 1, columns, &n, bad, sizeof bad, &no_memory) == 0);
    th_passed += chosen_are(columns, n, "t,p_1,p_2", names);

    const char *order[] = {"H,q_?", "t,board.*,p_2,p_*"};
    CHECK(csv_choose_columns(&model, order, 2, columns, &n, bad, sizeof bad, &no_memory) == 0);
    th_passed += chosen_are(columns, n, "t,H,q_1,board.x,p_2,p_1", names);

    const char *unknown[] = {"H", "speed,nothing_*"};
    CHECK(csv_choose_columns(&model, unknown, 2, columns, &n, bad, sizeof bad, &no_memory) == -1 && !no_memory);
    CHECK_STR(bad, "nothing_*");

    const char *empty[] = {"H,"};
    CHECK(csv_choose_columns(&model, empty, 1, columns, &n, bad, sizeof bad, &no_memory) == -1 && !no_memory);
    CHECK_STR(bad, "");

    csv_default_columns(&model, columns, &n);
    th_passed += chosen_are(columns, n, "t,p_1,p_2,q_1,board.x,speed,H", names);

    /* A very large model: t, its signals, H and the audit; without signals, t, the first states,
     * H and the audit. */
    enum { LARGE = CSV_LARGE_MODEL + 10 };
    const char **large = malloc(LARGE * sizeof *large);
    int *large_columns = malloc(LARGE * sizeof *large_columns);
    if (!large || !large_columns) {
        th_fail(__FILE__, __LINE__, "out of memory");
    } else {
        for (int i = 0; i < LARGE; i++) large[i] = "x";
        large[0] = "t";
        large[LARGE - 4] = "H";
        large[LARGE - 3] = "P_supply";
        large[LARGE - 2] = "P_diss";
        large[LARGE - 1] = "E_err";
        /* two signals before H: t, the two, H and the audit */
        CsvColumns with_signals = {large, LARGE, LARGE - 7};
        csv_default_columns(&with_signals, large_columns, &n);
        CHECK(n == 7);
        CHECK(large_columns[0] == 0 && large_columns[1] == LARGE - 6 &&
              large_columns[2] == LARGE - 5 && large_columns[3] == LARGE - 4 &&
              large_columns[6] == LARGE - 1);
        CsvColumns states_only = {large, LARGE, LARGE - 5};
        csv_default_columns(&states_only, large_columns, &n);
        CHECK(n == 1 + CSV_FEW_STATES + 4);
        CHECK(large_columns[1] == 1 && large_columns[n - 4] == LARGE - 4 &&
              large_columns[n - 1] == LARGE - 1);
    }
    free(large);
    free(large_columns);
}

void suite_csv(void)
{
    test_known_numbers();
    test_against_reference();
    test_writer();
    test_columns();
}
