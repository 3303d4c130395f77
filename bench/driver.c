/* The driver of `make bench` (called by bench/run): times `bond simulate` against the
 * hand-written programs of bench/ in the same run and prints ratios, so the numbers mean the
 * same on any machine; checks that every program's answer is right.
 *
 *   build/bench/driver --bond BOND --bench-dir DIR --sizes N,N,... [--reps R] [--timings]
 *                      [--snake-reps R] [--columns] [--fig4 FILE]
 *
 * DIR holds the programs (chain, snakeboard) and the generated chain_N.xml; outputs go there
 * too. For each N the runs are interleaved (bond, hand, hand, bond, bond, ...) so that a machine
 * that slows down part way slows both alike and neither always runs first, and each figure is the
 * median of R runs (default 3; for the snakeboard, whose runs take some 50 ms and are easily
 * disturbed, of 9). A run is fork + exec + wait4: its wall time, and its max RSS from the kernel's
 * rusage (no /usr/bin/time needed).
 *
 * Checks: the chain.md checksums of the state at t = 10 from bond's CSV and from the hand
 * program, against chain.md's exact values; the snakeboard's CSV header and final row, bond's
 * against the hand program's. A wrong answer fails the bench (exit 1); a missed speed or memory
 * target is reported ("not met") and does not.
 */
#define _DEFAULT_SOURCE /* wait4 (BSD, not POSIX) */
#include <ctype.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/resource.h>
#include <sys/time.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define MAX_SIZES 8
#define MAX_REPS  15
#define MAX_ARGS  32

/* The relative deviation from chain.md's exact checksums beyond which the answer is wrong.
 * chain.md expects 1e-7 .. 1e-5 at rtol 1e-6 / atol 1e-8 (IDA's global error is a modest
 * multiple of rtol on this mildly damped, non-stiff problem; measured: 3.5e-6 on q_N at N = 10,
 * at most 7e-7 from N = 100 on). 1e-4 leaves 10x room over the spec's worst expectation, so a
 * solver that takes different, equally valid steps does not fail, while an error in the
 * equations does: a wrong parameter, sign or orientation in every stage, or at either end,
 * moves p_1, q_N, sum_p or H by far more than 1e-4. (One wrong stage among N moves H and wsum
 * by only ~1/N; the generator writes every stage alike, so such a bug shows at N = 1000.) */
#define CHECKSUM_TOLERANCE 1e-4

/* bond's and the hand program's final rows of the snakeboard solve the same equations with
 * the same IDA settings at rtol 1e-10: they agree to ~1e-15 today; any equation error shows up
 * far above 1e-7 (relative to max(1, |value|)). */
#define SNAKE_TOLERANCE 1e-7

/* The stages `bond simulate --timings` reports ("timing load 0.123456 s"); the first four are
 * the front end. */
enum {
    STAGE_LOAD,
    STAGE_CAUSALITY,
    STAGE_EQUATIONS,
    STAGE_COMPILE,
    STAGE_SIMULATE,
    STAGE_OUTPUT,
    STAGE_FREE,
    STAGE_TOTAL,
    N_STAGES
};
static const char *const stage_names[N_STAGES] = {"load",     "causality", "equations", "compile",
                                                  "simulate", "output",    "free",      "total"};

enum { SUM_P, SUM_Q, ENERGY, WSUM, P_1, Q_N, N_CHECKSUMS };
static const char *const checksum_names[N_CHECKSUMS] = {"sum_p", "sum_q", "H",
                                                        "wsum",  "p_1",   "q_N"};

/* chain.md's table: exact values (matrix exponential) at t = 10. */
static const struct {
    long n;
    double value[N_CHECKSUMS];
} reference[] = {
    {10,
     {1.71490181335087, 5.36534324419633, 1.88874917674854, 26.3145545084792, 0.134807178174023,
      0.124849512478785}},
    {100,
     {1.73272956013434, 45.8848511056788, 11.1728022763383, 188.662248253897, 0.127770468642847,
      0.0989934599255872}},
    {1000,
     {1.73272956013439, 450.884851105679, 102.501026318969, 1809.56377968346, 0.127770468642847,
      0.0989934599255874}},
    {10000,
     {1.73272956013405, 4500.88485110568, 1015.78326674528, 18008.6695294475, 0.127770468642847,
      0.0989934599255873}},
    {100000,
     {1.73272956013407, 45000.8848511057, 10148.6056710084, 180009.024212223, 0.127770468642848,
      0.0989934599255872}},
    {1000000,
     {1.73272956013594, 450000.884851106, 101476.829713640, 1800009.03542952, 0.127770468642847,
      0.0989934599255873}},
};

typedef struct {
    double seconds, cpu_seconds; /* wall; user + system */
    long max_rss_kib;
    int ok; /* exited with status 0 */
} RunResult;

typedef struct {
    const char *bond, *dir, *fig4;
    long sizes[MAX_SIZES];
    int n_sizes, reps, snake_reps, timings, columns;
} Options;

static int failures; /* wrong answers and failed runs: the exit status */

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Runs argv with stdout and stderr into the given files (NULL: /dev/null); the time from fork
 * to the end of wait4 and the child's max RSS. */
static RunResult run_command(char *const argv[], const char *out_path, const char *err_path)
{
    RunResult result = {0, 0, 0, 0};
    fflush(stdout);
    double start = now();
    pid_t pid = fork();
    if (pid < 0) {
        fprintf(stderr, "driver: fork: %s\n", strerror(errno));
        return result;
    }
    if (pid == 0) {
        int out = open(out_path ? out_path : "/dev/null", O_WRONLY | O_CREAT | O_TRUNC, 0644);
        int err = open(err_path ? err_path : "/dev/null", O_WRONLY | O_CREAT | O_TRUNC, 0644);
        if (out < 0 || err < 0 || dup2(out, STDOUT_FILENO) < 0 || dup2(err, STDERR_FILENO) < 0)
            _exit(126);
        close(out);
        close(err);
        execv(argv[0], argv);
        fprintf(stderr, "driver: exec %s: %s\n", argv[0], strerror(errno));
        _exit(127);
    }
    int status = 0;
    struct rusage usage;
    memset(&usage, 0, sizeof usage);
    while (wait4(pid, &status, 0, &usage) < 0) {
        if (errno != EINTR) {
            fprintf(stderr, "driver: wait4: %s\n", strerror(errno));
            return result;
        }
    }
    result.seconds = now() - start;
    result.cpu_seconds = (double)usage.ru_utime.tv_sec + 1e-6 * (double)usage.ru_utime.tv_usec +
                         (double)usage.ru_stime.tv_sec + 1e-6 * (double)usage.ru_stime.tv_usec;
    result.max_rss_kib = usage.ru_maxrss; /* Linux: kilobytes */
    result.ok = WIFEXITED(status) && WEXITSTATUS(status) == 0;
    return result;
}

/* The whole of a file, NUL-terminated; NULL if it cannot be read. Caller frees. */
static char *read_file(const char *path, size_t *length)
{
    FILE *file = fopen(path, "rb");
    if (!file) return NULL;
    size_t cap = 1 << 16, used = 0;
    char *text = malloc(cap);
    while (text) {
        used += fread(text + used, 1, cap - used - 1, file);
        if (used < cap - 1) break;
        char *grown = realloc(text, cap *= 2);
        if (!grown) free(text);
        text = grown;
    }
    fclose(file);
    if (!text) return NULL;
    text[used] = '\0';
    if (length) *length = used;
    return text;
}

static void print_file(const char *path, const char *indent)
{
    char *text = read_file(path, NULL);
    if (!text) return;
    for (char *line = strtok(text, "\n"); line; line = strtok(NULL, "\n"))
        printf("%s%s\n", indent, line);
    free(text);
}

static int compare_doubles(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double median(const double *values, int count)
{
    double sorted[MAX_REPS];
    int n = 0;
    for (int i = 0; i < count; i++)
        if (!isnan(values[i])) sorted[n++] = values[i];
    if (n == 0) return NAN;
    qsort(sorted, (size_t)n, sizeof sorted[0], compare_doubles);
    return n % 2 ? sorted[n / 2] : (sorted[n / 2 - 1] + sorted[n / 2]) / 2;
}

/* The first number after the word `name` (bounded by non-identifier characters) in text,
 * skipping separators such as ':', '=' and spaces; "ms" after it converts to seconds. The
 * format of `bond simulate --timings` is read leniently: one stage per line or all on one. */
static double find_seconds(const char *text, const char *name)
{
    size_t length = strlen(name);
    for (const char *at = strstr(text, name); at; at = strstr(at + 1, name)) {
        int bounded_before = at == text || !(isalnum((unsigned char)at[-1]) || at[-1] == '_');
        int bounded_after = !(isalnum((unsigned char)at[length]) || at[length] == '_');
        if (!bounded_before || !bounded_after) continue;
        const char *p = at + length;
        while (*p == ' ' || *p == '\t' || *p == ':' || *p == '=') p++;
        char *end = NULL;
        double value = strtod(p, &end);
        if (end == p) continue;
        while (*end == ' ') end++;
        if (end[0] == 'm' && end[1] == 's')
            value /= 1000;
        else if (strncmp(end, "us", 2) == 0 || strncmp(end, "\xc2\xb5s", 3) == 0)
            value /= 1e6;
        return value;
    }
    return NAN;
}

/* IDA's step count from `bond simulate --stats` ("steps  212") or a hand program ("steps 212"). */
static long find_steps(const char *path)
{
    char *text = read_file(path, NULL);
    if (!text) return -1;
    double steps = find_seconds(text, "steps");
    free(text);
    return isnan(steps) ? -1 : (long)steps;
}

/* ---- Checksums ------------------------------------------------------------------------------ */

static void checksums_of(long n, const double *p, const double *q, double *sum)
{
    memset(sum, 0, N_CHECKSUMS * sizeof(double));
    for (long k = 1; k <= n; k++) {
        sum[SUM_P] += p[k];
        sum[SUM_Q] += q[k];
        sum[ENERGY] += p[k] * p[k] / 2 + q[k] * q[k] / 2; /* L = C = 1 */
        sum[WSUM] += (double)(k % 7 + 1) * (p[k] + q[k]);
    }
    sum[P_1] = p[1];
    sum[Q_N] = q[n];
}

/* The checksums of the last row of bond's CSV, by column name (p_k, q_k); 0 on success. */
static int checksums_from_csv(const char *path, long n, double *sum)
{
    size_t length = 0;
    char *text = read_file(path, &length);
    if (!text) {
        fprintf(stderr, "driver: cannot read %s\n", path);
        return -1;
    }
    long *column_of_p = calloc((size_t)n + 1, sizeof(long));
    long *column_of_q = calloc((size_t)n + 1, sizeof(long));
    double *p = calloc((size_t)n + 1, sizeof(double)), *q = calloc((size_t)n + 1, sizeof(double));
    int status = -1;
    if (!column_of_p || !column_of_q || !p || !q) goto done;
    char *header_end = strchr(text, '\n');
    if (!header_end) goto done;
    *header_end = '\0';
    /* the last row: the last non-empty line */
    char *last = text + length;
    while (last > header_end && (last[-1] == '\n' || last[-1] == '\r')) *--last = '\0';
    while (last > header_end + 1 && last[-1] != '\n') last--;
    if (last <= header_end) goto done;
    long n_columns = 0;
    for (char *name = text;; n_columns++) {
        char *comma = strchr(name, ',');
        if (comma) *comma = '\0';
        char *end = NULL;
        if ((name[0] == 'p' || name[0] == 'q') && name[1] == '_') {
            long k = strtol(name + 2, &end, 10);
            if (end && *end == '\0' && k >= 1 && k <= n)
                (name[0] == 'p' ? column_of_p : column_of_q)[k] = n_columns + 1;
        }
        if (!comma) break;
        name = comma + 1;
    }
    n_columns++;
    double *row = malloc((size_t)n_columns * sizeof(double));
    if (!row) goto done;
    char *at = last;
    for (long c = 0; c < n_columns; c++) {
        char *end = NULL;
        row[c] = strtod(at, &end);
        if (end == at) {
            fprintf(stderr, "driver: %s: the last row has fewer numbers than the header\n", path);
            free(row);
            goto done;
        }
        at = *end == ',' ? end + 1 : end;
    }
    status = 0;
    for (long k = 1; k <= n; k++) {
        if (!column_of_p[k] || !column_of_q[k]) {
            fprintf(stderr, "driver: %s: no column p_%ld or q_%ld\n", path, k, k);
            status = -1;
            break;
        }
        p[k] = row[column_of_p[k] - 1];
        q[k] = row[column_of_q[k] - 1];
    }
    if (status == 0) checksums_of(n, p, q, sum);
    free(row);
done:
    if (status != 0 && !column_of_p) fprintf(stderr, "driver: out of memory\n");
    free(text);
    free(column_of_p);
    free(column_of_q);
    free(p);
    free(q);
    return status;
}

/* The checksums a hand program printed ("sum_p 1.73..." lines); 0 on success. */
static int checksums_from_output(const char *path, double *sum)
{
    char *text = read_file(path, NULL);
    if (!text) return -1;
    int status = 0;
    for (int i = 0; i < N_CHECKSUMS; i++) {
        sum[i] = find_seconds(text, checksum_names[i]);
        if (isnan(sum[i])) status = -1;
    }
    free(text);
    return status;
}

static const double *reference_for(long n)
{
    for (size_t i = 0; i < sizeof reference / sizeof reference[0]; i++)
        if (reference[i].n == n) return reference[i].value;
    return NULL;
}

/* One line of the checksum table; counts a failure when a deviation is beyond tolerance. */
static void print_checksums(long n, const char *program, int have, const double *sum)
{
    const double *exact = reference_for(n);
    printf("  %8ld  %-5s", n, program);
    if (!have) {
        printf("  no result: FAILED\n");
        failures++;
        return;
    }
    if (!exact) {
        printf("  (no reference value for this N)\n");
        return;
    }
    double worst = 0;
    for (int i = 0; i < N_CHECKSUMS; i++) {
        double deviation = fabs(sum[i] - exact[i]) / fabs(exact[i]);
        if (!(deviation <= worst)) worst = deviation; /* NaN sticks */
        printf("  %8.1e", deviation);
    }
    int ok = worst <= CHECKSUM_TOLERANCE;
    printf("  %8.1e  %s\n", worst, ok ? "ok" : "WRONG");
    if (!ok) failures++;
}

/* ---- The chain ------------------------------------------------------------------------------ */

typedef struct {
    RunResult bond[MAX_REPS], hand[MAX_REPS];
    double stage[N_STAGES][MAX_REPS];
    double bond_seconds, hand_seconds, bond_cpu, hand_cpu, bond_mib, hand_mib;
    double stage_seconds[N_STAGES];
    long bond_steps, hand_steps;
    int have_bond_sums, have_hand_sums;
    double bond_sum[N_CHECKSUMS], hand_sum[N_CHECKSUMS];
} ChainResult;

static double median_seconds(const RunResult *runs, int count)
{
    double values[MAX_REPS];
    for (int i = 0; i < count; i++) values[i] = runs[i].ok ? runs[i].seconds : NAN;
    return median(values, count);
}

static double median_cpu(const RunResult *runs, int count)
{
    double values[MAX_REPS];
    for (int i = 0; i < count; i++) values[i] = runs[i].ok ? runs[i].cpu_seconds : NAN;
    return median(values, count);
}

static double median_mib(const RunResult *runs, int count)
{
    double values[MAX_REPS];
    for (int i = 0; i < count; i++)
        values[i] = runs[i].ok ? (double)runs[i].max_rss_kib / 1024 : NAN;
    return median(values, count);
}

static void run_chain(const Options *options, long n, ChainResult *result)
{
    char xml[1024], csv[1024], bond_err[1024], hand_out[1024], hand_path[1024], n_text[32];
    snprintf(xml, sizeof xml, "%s/chain_%ld.xml", options->dir, n);
    snprintf(csv, sizeof csv, "%s/chain_%ld_bond.csv", options->dir, n);
    snprintf(bond_err, sizeof bond_err, "%s/chain_%ld_bond.err", options->dir, n);
    snprintf(hand_out, sizeof hand_out, "%s/chain_%ld_hand.out", options->dir, n);
    snprintf(hand_path, sizeof hand_path, "%s/chain", options->dir);
    snprintf(n_text, sizeof n_text, "%ld", n);
    char *bond_argv[MAX_ARGS];
    int a = 0;
    bond_argv[a++] = (char *)options->bond;
    bond_argv[a++] = "simulate";
    bond_argv[a++] = xml;
    bond_argv[a++] = "-t";
    bond_argv[a++] = "10";
    bond_argv[a++] = "--dt";
    bond_argv[a++] = "10";
    bond_argv[a++] = "--rtol";
    bond_argv[a++] = "1e-6";
    bond_argv[a++] = "--atol";
    bond_argv[a++] = "1e-8";
    bond_argv[a++] = "--linear-solver";
    bond_argv[a++] = "klu";
    bond_argv[a++] = "-q";
    bond_argv[a++] = "--stats";
    if (options->columns) {
        bond_argv[a++] = "--columns";
        bond_argv[a++] = "p_*,q_*";
    }
    if (options->timings) bond_argv[a++] = "--timings";
    bond_argv[a++] = "-o";
    bond_argv[a++] = csv;
    bond_argv[a] = NULL;
    char *hand_argv[] = {hand_path, n_text, NULL};

    memset(result, 0, sizeof *result);
    for (int rep = 0; rep < options->reps; rep++) {
        /* bond first in even runs, the hand program first in odd ones */
        printf("    N = %ld, run %d of %d:", n, rep + 1, options->reps);
        for (int turn = 0; turn < 2; turn++) {
            if ((turn + rep) % 2 == 0) {
                result->bond[rep] = run_command(bond_argv, NULL, bond_err);
                printf(" bond %.3f s", result->bond[rep].seconds);
            } else {
                result->hand[rep] = run_command(hand_argv, hand_out, NULL);
                printf(" hand %.3f s", result->hand[rep].seconds);
            }
        }
        printf("\n");
        if (!result->bond[rep].ok) {
            printf("    bond failed; its stderr (%s):\n", bond_err);
            print_file(bond_err, "      ");
        }
        if (!result->hand[rep].ok) printf("    the hand-written chain failed\n");
        char *err = read_file(bond_err, NULL);
        for (int s = 0; s < N_STAGES; s++) {
            char key[32];
            snprintf(key, sizeof key, "timing %s", stage_names[s]);
            result->stage[s][rep] = NAN;
            if (err && options->timings) {
                result->stage[s][rep] = find_seconds(err, key);
                if (isnan(result->stage[s][rep]))
                    result->stage[s][rep] = find_seconds(err, stage_names[s]);
            }
        }
        free(err);
    }
    result->bond_seconds = median_seconds(result->bond, options->reps);
    result->hand_seconds = median_seconds(result->hand, options->reps);
    result->bond_cpu = median_cpu(result->bond, options->reps);
    result->hand_cpu = median_cpu(result->hand, options->reps);
    result->bond_mib = median_mib(result->bond, options->reps);
    result->hand_mib = median_mib(result->hand, options->reps);
    for (int s = 0; s < N_STAGES; s++)
        result->stage_seconds[s] = median(result->stage[s], options->reps);
    result->bond_steps = find_steps(bond_err);
    result->hand_steps = find_steps(hand_out);
    for (int rep = 0; rep < options->reps; rep++) {
        if (!result->bond[rep].ok) failures++;
        if (!result->hand[rep].ok) failures++;
    }
    /* the checksums of the last runs (every run computes the same) */
    result->have_bond_sums =
        result->bond[options->reps - 1].ok && checksums_from_csv(csv, n, result->bond_sum) == 0;
    result->have_hand_sums = result->hand[options->reps - 1].ok &&
                             checksums_from_output(hand_out, result->hand_sum) == 0;
}

/* load + causality + equations + compile */
static double front_end(const ChainResult *r)
{
    return r->stage_seconds[STAGE_LOAD] + r->stage_seconds[STAGE_CAUSALITY] +
           r->stage_seconds[STAGE_EQUATIONS] + r->stage_seconds[STAGE_COMPILE];
}

static const char *verdict(int met)
{
    return met ? "met" : "NOT MET";
}

/* ---- The snakeboard ------------------------------------------------------------------------ */

/* The last non-empty line of a CSV file and its header, split into numbers; counts. */
static int last_row(const char *path, char *header, size_t header_size, double *row, int max)
{
    size_t length = 0;
    char *text = read_file(path, &length);
    if (!text) return -1;
    char *newline = strchr(text, '\n');
    if (!newline) {
        free(text);
        return -1;
    }
    snprintf(header, header_size, "%.*s", (int)(newline - text), text);
    char *end_of_text = text + length;
    while (end_of_text > newline && (end_of_text[-1] == '\n' || end_of_text[-1] == '\r'))
        *--end_of_text = '\0';
    char *line = end_of_text;
    while (line > newline + 1 && line[-1] != '\n') line--;
    int count = 0;
    for (char *at = line; count < max && *at;) {
        char *end = NULL;
        row[count++] = strtod(at, &end);
        if (end == at) break;
        at = *end == ',' ? end + 1 : end;
    }
    free(text);
    return count;
}

/* Splits a CSV header in place into at most max names; returns the count. */
static int split_names(char *header, char **names, int max)
{
    int count = 0;
    for (char *name = header; name && count < max;) {
        char *comma = strchr(name, ',');
        names[count++] = name;
        if (comma) *comma = '\0';
        name = comma ? comma + 1 : NULL;
    }
    return count;
}

static int files_identical(const char *a, const char *b)
{
    size_t la = 0, lb = 0;
    char *ta = read_file(a, &la), *tb = read_file(b, &lb);
    int same = ta && tb && la == lb && memcmp(ta, tb, la) == 0;
    free(ta);
    free(tb);
    return same;
}

static void run_snakeboard(const Options *options)
{
    char bond_csv[1024], hand_csv[1024], hand_path[1024];
    snprintf(bond_csv, sizeof bond_csv, "%s/fig4_bond.csv", options->dir);
    snprintf(hand_csv, sizeof hand_csv, "%s/fig4_hand.csv", options->dir);
    snprintf(hand_path, sizeof hand_path, "%s/snakeboard", options->dir);
    char *bond_argv[] = {(char *)options->bond,
                         "simulate",
                         (char *)options->fig4,
                         "-t",
                         "30",
                         "--rtol",
                         "1e-10",
                         "--dt",
                         "0.01",
                         "-o",
                         bond_csv,
                         NULL};
    char *hand_argv[] = {hand_path, "-o", hand_csv, NULL};
    RunResult bond[MAX_REPS], hand[MAX_REPS];
    for (int rep = 0; rep < options->snake_reps; rep++) {
        if (rep % 2) hand[rep] = run_command(hand_argv, NULL, NULL);
        bond[rep] = run_command(bond_argv, NULL, NULL);
        if (rep % 2 == 0) hand[rep] = run_command(hand_argv, NULL, NULL);
        if (!bond[rep].ok || !hand[rep].ok) failures++;
    }
    double bond_s = median_seconds(bond, options->snake_reps),
           hand_s = median_seconds(hand, options->snake_reps);
    double bond_mib = median_mib(bond, options->snake_reps),
           hand_mib = median_mib(hand, options->snake_reps);
    printf("\nSnakeboard (%s -t 30 --rtol 1e-10 --dt 0.01 -o FILE, 3001 rows), median of %d "
           "interleaved runs\n",
           options->fig4, options->snake_reps);
    printf("  %-10s %10s %10s %8s   %-16s %9s %9s\n", "", "bond s", "hand s", "ratio", "target",
           "bond MiB", "hand MiB");
    double ratio = bond_s / hand_s;
    printf("  %-10s %10.4f %10.4f %7.2fx   <= 1.2x %-8s %9.1f %9.1f\n", "fig4", bond_s, hand_s,
           ratio, verdict(ratio <= 1.2), bond_mib, hand_mib);

    char header_bond[4096], header_hand[4096];
    double row_bond[64], row_hand[64];
    int nb = last_row(bond_csv, header_bond, sizeof header_bond, row_bond, 64);
    int nh = last_row(hand_csv, header_hand, sizeof header_hand, row_hand, 64);
    if (nb <= 0 || nh <= 0) {
        printf("  final row: cannot read the CSVs: FAILED\n");
        failures++;
        return;
    }
    /* Compared column by name: a different column order is a difference of output, reported,
     * not a wrong answer. */
    char *names_bond[64], *names_hand[64], bond_columns[4096];
    snprintf(bond_columns, sizeof bond_columns, "%s", header_bond);
    int cb = split_names(header_bond, names_bond, 64),
        ch = split_names(header_hand, names_hand, 64);
    double worst = 0;
    int missing = 0, same_order = cb == ch;
    const char *worst_name = "";
    for (int h = 0; h < ch && h < nh; h++) {
        int found = -1;
        for (int c = 0; c < cb && c < nb; c++)
            if (strcmp(names_bond[c], names_hand[h]) == 0) found = c;
        if (found != h) same_order = 0;
        if (found < 0) {
            printf("  bond's CSV has no column '%s'\n", names_hand[h]);
            missing++;
            continue;
        }
        double deviation = fabs(row_bond[found] - row_hand[h]) / fmax(1.0, fabs(row_hand[h]));
        if (!(deviation <= worst)) worst = deviation, worst_name = names_hand[h];
    }
    int ok = !missing && cb == ch && worst <= SNAKE_TOLERANCE;
    printf("  final row (t = %g): max deviation %.1e relative to max(1, |value|) (%s; "
           "tolerance %.0e): %s\n",
           row_hand[0], worst, worst_name, SNAKE_TOLERANCE, ok ? "ok" : "WRONG");
    printf("  the same columns (%d) in the same order: %s; files byte-identical: %s\n", ch,
           same_order ? "yes" : "NO", files_identical(bond_csv, hand_csv) ? "yes" : "no");
    if (!same_order) printf("    bond's columns: %s\n", bond_columns);
    if (!ok) failures++;
}

/* ---- Main ----------------------------------------------------------------------------------- */

static int parse_sizes(const char *text, Options *options)
{
    options->n_sizes = 0;
    for (const char *at = text; *at;) {
        char *end = NULL;
        double value = strtod(at, &end); /* accepts 1e5 too */
        if (end == at || value < 1 || value > 1e8 || options->n_sizes == MAX_SIZES) return -1;
        options->sizes[options->n_sizes++] = (long)value;
        at = *end == ',' ? end + 1 : end;
        if (end == at && *at) return -1;
    }
    return options->n_sizes > 0 ? 0 : -1;
}

static int usage(const char *program)
{
    fprintf(stderr,
            "usage: %s --bond BOND --bench-dir DIR --sizes N,N,... [--reps R] [--snake-reps R] "
            "[--timings] "
            "[--columns] [--fig4 FILE]\n",
            program);
    return 2;
}

int main(int argc, char **argv)
{
    Options options = {NULL, NULL, NULL, {0}, 0, 3, 9, 0, 0};
    for (int i = 1; i < argc; i++) {
        const char *arg = argv[i];
        const char *value = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(arg, "--bond") == 0 && value)
            options.bond = argv[++i];
        else if (strcmp(arg, "--bench-dir") == 0 && value)
            options.dir = argv[++i];
        else if (strcmp(arg, "--fig4") == 0 && value)
            options.fig4 = argv[++i];
        else if (strcmp(arg, "--sizes") == 0 && value) {
            if (parse_sizes(argv[++i], &options) < 0) return usage(argv[0]);
        } else if (strcmp(arg, "--reps") == 0 && value) {
            options.reps = atoi(argv[++i]);
            if (options.reps < 1 || options.reps > MAX_REPS) return usage(argv[0]);
        } else if (strcmp(arg, "--snake-reps") == 0 && value) {
            options.snake_reps = atoi(argv[++i]);
            if (options.snake_reps < 1 || options.snake_reps > MAX_REPS) return usage(argv[0]);
        } else if (strcmp(arg, "--timings") == 0)
            options.timings = 1;
        else if (strcmp(arg, "--columns") == 0)
            options.columns = 1;
        else
            return usage(argv[0]);
    }
    if (!options.bond || !options.dir || options.n_sizes == 0) return usage(argv[0]);
    setvbuf(stdout, NULL, _IOLBF, 0);

    ChainResult results[MAX_SIZES];
    printf("Chain (chain.md): bond simulate chain_N.xml -t 10 --dt 10 --rtol 1e-6 --atol 1e-8 "
           "--linear-solver klu%s%s vs bench/chain N (hand-written C, IDA + KLU)\n",
           options.columns ? " --columns 'p_*,q_*'" : "",
           options.timings ? " --timings" : " (no --timings in this bond: no stage times)");
    for (int i = 0; i < options.n_sizes; i++) run_chain(&options, options.sizes[i], &results[i]);

    printf("\nEnd to end, median of %d interleaved runs (whole process: fork, exec, wait4; "
           "cpu = user + system)\n",
           options.reps);
    printf("  %8s %9s %9s %7s  %-16s %9s %9s %9s %7s  %-14s %11s\n", "N", "bond s", "hand s",
           "ratio", "target", "cpu ratio", "bond MiB", "hand MiB", "ratio", "target", "steps b/h");
    for (int i = 0; i < options.n_sizes; i++) {
        const ChainResult *r = &results[i];
        const long n = options.sizes[i];
        double ratio = r->bond_seconds / r->hand_seconds, mem_ratio = r->bond_mib / r->hand_mib;
        char time_target[32] = "", mem_target[32] = "";
        if (n >= 100000) {
            snprintf(time_target, sizeof time_target, "<= 1.1x %s", verdict(ratio <= 1.1));
            snprintf(mem_target, sizeof mem_target, "<= 2x %s", verdict(mem_ratio <= 2));
        }
        printf("  %8ld %9.3f %9.3f %6.2fx  %-16s %8.2fx %9.1f %9.1f %6.2fx  %-14s %5ld/%-5ld\n", n,
               r->bond_seconds, r->hand_seconds, ratio, time_target, r->bond_cpu / r->hand_cpu,
               r->bond_mib, r->hand_mib, mem_ratio, mem_target, r->bond_steps, r->hand_steps);
        if (n >= 1000000)
            printf("  %8s bond end to end %.1f s (target < 30 s: %s), max RSS %.0f MiB (target "
                   "< 1024 MiB: %s)\n",
                   "", r->bond_seconds, verdict(r->bond_seconds < 30), r->bond_mib,
                   verdict(r->bond_mib < 1024));
    }

    if (!options.timings) {
        printf("\nbond's stages: this bond has no --timings option (no stage times)\n");
        goto checksums;
    }
    /* the front end (load .. compile), then the rest */
    static const int order[] = {STAGE_LOAD,     STAGE_CAUSALITY, STAGE_EQUATIONS, STAGE_COMPILE, -1,
                                STAGE_SIMULATE, STAGE_OUTPUT,    STAGE_FREE,      STAGE_TOTAL};
    const int n_order = (int)(sizeof order / sizeof order[0]);
    printf("\nbond's stages (wall s, median of %d, from --timings; front = load + causality + "
           "equations + compile)\n",
           options.reps);
    printf("  %8s", "N");
    for (int j = 0; j < n_order; j++)
        printf(" %9s", order[j] < 0 ? "front" : stage_names[order[j]]);
    printf("\n");
    for (int i = 0; i < options.n_sizes; i++) {
        const ChainResult *r = &results[i];
        printf("  %8ld", options.sizes[i]);
        for (int j = 0; j < n_order; j++) {
            double value = order[j] < 0 ? front_end(r) : r->stage_seconds[order[j]];
            if (isnan(value))
                printf(" %9s", "n/a");
            else
                printf(" %9.4f", value);
        }
        if (options.sizes[i] >= 1000000) printf("   front < 3 s: %s", verdict(front_end(r) < 3));
        printf("\n");
        if (i == 0 || options.sizes[i] != 10 * options.sizes[i - 1]) continue;
        /* growth per x10 of N: the target is <= 11x for each front-end stage from 1e4 on */
        const ChainResult *before = &results[i - 1];
        int all_met = 1;
        printf("  %8s", "x10:");
        for (int j = 0; j < n_order; j++) {
            double growth = order[j] < 0
                                ? front_end(r) / front_end(before)
                                : r->stage_seconds[order[j]] / before->stage_seconds[order[j]];
            if (isnan(growth) || isinf(growth))
                printf(" %9s", "n/a");
            else
                printf(" %8.1fx", growth);
            if (order[j] >= 0 && order[j] <= STAGE_COMPILE && !(growth <= 11)) all_met = 0;
        }
        if (options.sizes[i - 1] >= 10000)
            printf("   each front-end stage <= 11x: %s", verdict(all_met));
        printf("\n");
    }

checksums:
    printf("\nChecksums at t = 10: relative deviation from chain.md's exact values (fail beyond "
           "%.0e)\n",
           CHECKSUM_TOLERANCE);
    printf("  %8s  %-5s", "N", "prog");
    for (int c = 0; c < N_CHECKSUMS; c++) printf("  %8s", checksum_names[c]);
    printf("  %8s\n", "max");
    for (int i = 0; i < options.n_sizes; i++) {
        print_checksums(options.sizes[i], "bond", results[i].have_bond_sums, results[i].bond_sum);
        print_checksums(options.sizes[i], "hand", results[i].have_hand_sums, results[i].hand_sum);
    }

    if (options.fig4) run_snakeboard(&options);

    if (failures)
        printf("\nbench: FAILED (%d wrong answer%s or failed run%s)\n", failures,
               failures == 1 ? "" : "s", failures == 1 ? "" : "s");
    else
        printf("\nbench: all answers right (speed and memory targets are reported above, not "
               "enforced)\n");
    return failures ? 1 : 0;
}
