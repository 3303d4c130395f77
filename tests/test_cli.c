/* The bond command seen from outside: exit codes (0 good, 1 bad input, 2 bad usage), help
 * texts, the CSV it writes (header, numbers that round-trip, values against the analytic RC
 * decay) and a run that fails part way (x' = x^2, x(0) = 1 blows up at t = 1), which must exit
 * 1, say how far it got, and leave a CSV of complete rows.
 *
 * Runs the binary named by BG_BOND (the Makefile sets it) on small models written to a fresh
 * directory under /tmp. */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <libxml/parser.h>
#include <libxml/tree.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

void suite_cli(void);

static const char *bond_path;
static char work_dir[64];
static char stdout_path[128], stderr_path[128]; /* where run_bond keeps the output */

/* RC decay: a C (capacitance 1, charge q, q(0) = 1) discharging through R = R1 across a
 * 0-junction; q(t) = q(0) exp(-t / (R1 C)) and H = q^2 / 2. */
static const char rc_model[] = "<?xml version=\"1.0\"?>\n"
                               "<bondgraph name=\"rc\">\n"
                               "  <parameter name=\"R1\" value=\"1\"/>\n"
                               "  <parameter name=\"C1\" value=\"1\"/>\n"
                               "  <zero id=\"j\"/>\n"
                               "  <C id=\"cap\" capacitance=\"C1\" state=\"q\" init=\"1\"/>\n"
                               "  <R id=\"res\" resistance=\"R1\"/>\n"
                               "  <bond id=\"b1\" from=\"j\" to=\"cap\"/>\n"
                               "  <bond id=\"b2\" from=\"j\" to=\"res\"/>\n"
                               "</bondgraph>\n";

/* The RC circuit plus an integral x' = x^2, x(0) = 1: x = 1 / (1 - t), infinite at t = 1. */
static const char blowup_model[] = "<?xml version=\"1.0\"?>\n"
                                   "<bondgraph name=\"blowup\">\n"
                                   "  <zero id=\"j\"/>\n"
                                   "  <C id=\"cap\" capacitance=\"1\" state=\"q\" init=\"1\"/>\n"
                                   "  <R id=\"res\" resistance=\"1\"/>\n"
                                   "  <bond id=\"b1\" from=\"j\" to=\"cap\"/>\n"
                                   "  <bond id=\"b2\" from=\"j\" to=\"res\"/>\n"
                                   "  <integral name=\"x\" rate=\"x^2\" init=\"1\"/>\n"
                                   "</bondgraph>\n";

/* A bond to an element that does not exist: an error at line 5. */
static const char unknown_element_model[] = "<?xml version=\"1.0\"?>\n"
                                            "<bondgraph name=\"bad\">\n"
                                            "  <zero id=\"j\"/>\n"
                                            "  <R id=\"res\" resistance=\"1\"/>\n"
                                            "  <bond id=\"b1\" from=\"j\" to=\"I9\"/>\n"
                                            "</bondgraph>\n";

static const char malformed_model[] =
    "<?xml version=\"1.0\"?>\n<bondgraph name=\"x\">\n<zero id=\n";

/* A path in the test directory; a static buffer, 8 rotating: copy what must last. */
static const char *in_dir(const char *name)
{
    static char buffers[8][256];
    static int next;
    char *buf = buffers[next++ % 8];
    snprintf(buf, sizeof buffers[0], "%s/%s", work_dir, name);
    return buf;
}

static void write_file(const char *name, const char *text)
{
    FILE *file = fopen(in_dir(name), "w");
    if (!file) {
        th_fail(__FILE__, __LINE__, "cannot write %s", in_dir(name));
        return;
    }
    fputs(text, file);
    fclose(file);
}


/* Output of the last run. */
static char *out_text, *err_text;

/* Runs `bond ARGS` (ARGS as the shell reads them, with standard input from input, or
 * /dev/null); keeps its stdout and stderr in out_text and err_text. Returns the exit status,
 * or -1 when it did not exit normally (a crash). */
static int run_bond(const char *input, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static int run_bond(const char *input, const char *fmt, ...)
{
    char args[2048], command[4096];
    va_list list;
    va_start(list, fmt);
    vsnprintf(args, sizeof args, fmt, list);
    va_end(list);
    snprintf(command, sizeof command, "'%s' %s <'%s' >'%s' 2>'%s'", bond_path, args,
             input ? input : "/dev/null", stdout_path, stderr_path);
    int status = system(command);
    free(out_text);
    free(err_text);
    out_text = read_whole_file(stdout_path, NULL);
    err_text = read_whole_file(stderr_path, NULL);
    if (!out_text) out_text = calloc(1, 1);
    if (!err_text) err_text = calloc(1, 1);
    if (status == -1 || !WIFEXITED(status)) return -1;
    return WEXITSTATUS(status);
}

#define CHECK_EXIT(expected, ...)                                                                  \
    do {                                                                                           \
        int exit_code_ = run_bond(NULL, __VA_ARGS__);                                              \
        CHECK_MSG(exit_code_ == (expected), "bond %s: exit %d, expected %d; stderr: %s",           \
                  #__VA_ARGS__, exit_code_, (expected), err_text ? err_text : "");                 \
    } while (0)

static int contains(const char *text, const char *part)
{
    return text && strstr(text, part) != NULL;
}

/* ---- CSV ----------------------------------------------------------------------------------- */

typedef struct {
    int n_columns, n_rows;
    char **names;   /* n_columns */
    double *values; /* n_rows * n_columns */
    int complete;   /* every row has n_columns fields, ends in '\n', and each number is written
                       with as few digits as read back as it (shortest_digits) */
    char problem[256];
} Csv;

static void csv_free(Csv *csv)
{
    for (int i = 0; i < csv->n_columns; i++) free(csv->names[i]);
    free(csv->names);
    free(csv->values);
    memset(csv, 0, sizeof *csv);
}

static int csv_column(const Csv *csv, const char *name)
{
    for (int i = 0; i < csv->n_columns; i++)
        if (strcmp(csv->names[i], name) == 0) return i;
    return -1;
}

static double csv_at(const Csv *csv, int row, int column)
{
    return csv->values[(size_t)row * (size_t)csv->n_columns + (size_t)column];
}

/* The significant digits of the number text[0 .. length): from the first nonzero digit to the
 * last, before any exponent ("0.0300" and "3e-2" have 1; "0" has 1). */
static int significant_digits(const char *text, size_t length)
{
    int first = -1, last = -1, position = 0;
    for (size_t i = 0; i < length && text[i] != 'e' && text[i] != 'E'; i++) {
        if (text[i] < '0' || text[i] > '9') continue;
        if (text[i] != '0') {
            if (first < 0) first = position;
            last = position;
        }
        position++;
    }
    return first < 0 ? 1 : last - first + 1;
}

/* The fewest significant digits ("%.*g" precision) with which value reads back as itself. */
static int shortest_digits(double value)
{
    for (int precision = 1; precision < 17; precision++) {
        char printed[64];
        snprintf(printed, sizeof printed, "%.*g", precision, value);
        if (strtod(printed, NULL) == value) return precision;
    }
    return 17;
}

/* Parses CSV text; returns 0, or -1 with the reason in csv->problem. */
static int csv_parse(const char *text, Csv *csv)
{
    memset(csv, 0, sizeof *csv);
    const char *line_end = strchr(text, '\n');
    if (!line_end) {
        snprintf(csv->problem, sizeof csv->problem, "no header line");
        return -1;
    }
    csv->n_columns = 1;
    for (const char *p = text; p < line_end; p++)
        if (*p == ',') csv->n_columns++;
    csv->names = calloc((size_t)csv->n_columns, sizeof *csv->names);
    const char *start = text;
    for (int i = 0; i < csv->n_columns; i++) {
        size_t length = strcspn(start, ",\n");
        csv->names[i] = malloc(length + 1);
        memcpy(csv->names[i], start, length);
        csv->names[i][length] = '\0';
        start += length + 1;
    }

    int capacity = 16;
    csv->values = malloc((size_t)capacity * (size_t)csv->n_columns * sizeof *csv->values);
    csv->complete = 1;
    for (const char *line = line_end + 1; *line; csv->n_rows++) {
        if (csv->n_rows == capacity) {
            capacity *= 2;
            csv->values = realloc(csv->values,
                                  (size_t)capacity * (size_t)csv->n_columns * sizeof *csv->values);
        }
        const char *p = line;
        for (int i = 0; i < csv->n_columns; i++) {
            char *end;
            double value = strtod(p, &end);
            char expected_sep = i + 1 < csv->n_columns ? ',' : '\n';
            size_t length = (size_t)(end - p);
            if (end == p || *end != expected_sep || !isfinite(value) ||
                significant_digits(p, length) != shortest_digits(value)) {
                if (csv->complete)
                    snprintf(csv->problem, sizeof csv->problem,
                             "row %d, column %d: '%.40s' is not a shortest round-trip number "
                             "ending in '%s'",
                             csv->n_rows + 1, i + 1, p, expected_sep == ',' ? "," : "\\n");
                csv->complete = 0;
            }
            csv->values[(size_t)csv->n_rows * (size_t)csv->n_columns + (size_t)i] = value;
            p = *end ? end + 1 : end;
            if (!*end && i + 1 < csv->n_columns) break;
        }
        const char *next = strchr(line, '\n');
        if (!next) {
            if (csv->complete)
                snprintf(csv->problem, sizeof csv->problem, "row %d does not end in a newline",
                         csv->n_rows + 1);
            csv->complete = 0;
            csv->n_rows++;
            break;
        }
        line = next + 1;
    }
    return csv->complete ? 0 : -1;
}

/* ---- The checks ---------------------------------------------------------------------------- */

static void check_usage(void)
{
    CHECK_EXIT(0, "--help");
    CHECK_MSG(contains(out_text, "Usage: bond"), "bond --help printed: %s", out_text);
    CHECK_EXIT(0, "--version");
    CHECK_MSG(contains(out_text, BG_VERSION), "bond --version printed: %s", out_text);
    static const char *const commands[] = {"check", "equations", "simulate", "schema"};
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++) {
        CHECK_EXIT(0, "%s --help", commands[i]);
        char expected[64];
        snprintf(expected, sizeof expected, "Usage: bond %s", commands[i]);
        CHECK_MSG(contains(out_text, expected), "bond %s --help printed: %s", commands[i],
                  out_text);
        CHECK_EXIT(0, "help %s", commands[i]);
        CHECK_MSG(contains(out_text, expected), "bond help %s printed: %s", commands[i], out_text);
    }

    const char *rc = in_dir("rc.xml");
    CHECK_EXIT(2, "%s", "");
    CHECK_MSG(contains(err_text, "Usage"), "bond without arguments said: %s", err_text);
    CHECK_EXIT(2, "frobnicate");
    CHECK_EXIT(2, "--frobnicate");
    CHECK_EXIT(2, "check");
    CHECK_EXIT(2, "check '%s' '%s'", rc, rc);
    CHECK_EXIT(2, "check --bogus '%s'", rc);
    CHECK_EXIT(2, "equations '%s' --latex=yes", rc);
    CHECK_EXIT(2, "schema extra");
    CHECK_EXIT(2, "simulate '%s'", rc); /* no -t */
    CHECK_MSG(contains(err_text, "-t"), "missing -t said: %s", err_text);
    CHECK_MSG(contains(err_text, "--help"), "a usage error should point to --help: %s", err_text);
    CHECK_EXIT(2, "simulate -t 1"); /* no FILE */
    CHECK_EXIT(2, "simulate '%s' -t abc", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1x", rc);
    CHECK_EXIT(2, "simulate '%s' -t ''", rc);
    CHECK_EXIT(2, "simulate '%s' -t inf", rc);
    CHECK_EXIT(2, "simulate '%s' -t nan", rc);
    CHECK_EXIT(2, "simulate '%s' -t -1", rc);
    CHECK_EXIT(2, "simulate '%s' -t 0", rc);
    CHECK_EXIT(2, "simulate '%s' -t", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 --dt zero", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 --rtol -1e-6", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 --bogus", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 -p R1", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 -p =2", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 -p R1=", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 --init q=2*R1", rc); /* states take numbers only */
    CHECK_EXIT(2, "simulate '%s' -t 1 --init q", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 --linear-solver lu", rc);
    CHECK_EXIT(2, "simulate '%s' -t 1 -qx", rc);
    /* issue 12, item 8: bounds, the file's own number syntax, and no -o over the model */
    CHECK_EXIT(2, "simulate '%s' -t 5e-324", rc);
    CHECK_MSG(contains(err_text, "out of range"), "-t 5e-324 said: %s", err_text);
    CHECK_EXIT(2, "simulate '%s' -t 1 --rtol 1e300", rc);
    CHECK_EXIT(2, "simulate '%s' -t 0x10", rc);
    CHECK_EXIT(1, "simulate '%s' -t 1 -p R1=0x10 -q -o /dev/null", rc); /* no hex in expressions */
    CHECK_MSG(contains(err_text, "'0x10'"), "-p R1=0x10 said: %s", err_text);
    CHECK_EXIT(2, "render '%s' --dpi 1e9 -o '%s'", rc, in_dir("big.png"));
    CHECK_MSG(contains(err_text, "--dpi") && contains(err_text, "out of range"),
              "--dpi 1e9 said: %s", err_text);
    char *model_before = read_whole_file(rc, NULL);
    CHECK_EXIT(2, "simulate '%s' -t 1 -o '%s'", rc, rc);
    CHECK_MSG(contains(err_text, "is the model itself"), "-o over the model said: %s", err_text);
    CHECK_EXIT(2, "render '%s' -o '%s'", rc, rc);
    char *model_after = read_whole_file(rc, NULL);
    CHECK(model_before && model_after && strcmp(model_before, model_after) == 0);
    free(model_before);
    free(model_after);
}

static void check_bad_input(void)
{
    CHECK_EXIT(1, "check '%s'", in_dir("no-such-file.xml"));
    CHECK_MSG(contains(err_text, "no-such-file.xml"), "missing file said: %s", err_text);
    CHECK_EXIT(1, "simulate '%s' -t 1", in_dir("no-such-file.xml"));
    CHECK_EXIT(1, "equations '%s'", in_dir("malformed.xml"));
    CHECK_MSG(contains(err_text, "malformed.xml"), "malformed XML said: %s", err_text);

    CHECK_EXIT(1, "check '%s'", in_dir("unknown.xml"));
    char where[300];
    snprintf(where, sizeof where, "%s:5: error:", in_dir("unknown.xml"));
    CHECK_MSG(contains(err_text, where), "expected \"%s\" in: %s", where, err_text);
    CHECK_MSG(contains(err_text, "I9"), "the error should name I9: %s", err_text);

    /* Unknown names in overrides are errors of the input, not of usage. */
    CHECK_EXIT(1, "simulate '%s' -t 1 -q -p nosuchparam=1", in_dir("rc.xml"));
    CHECK_EXIT(1, "simulate '%s' -t 1 -q --init nosuchstate=1", in_dir("rc.xml"));
    /* -p takes an expression of the parameters; an unknown name in it is the model's */
    CHECK_EXIT(1, "simulate '%s' -t 1 -q -p R1=two", in_dir("rc.xml"));
    CHECK_MSG(contains(err_text, "parameter 'R1' = 'two': unknown parameter 'two'"),
              "-p R1=two said: %s", err_text);
    CHECK_EXIT(1, "simulate '%s' -t 1 -q -p R2=1", in_dir("rc.xml"));
    CHECK_MSG(contains(err_text, "unknown parameter 'R2' (did you mean 'R1'?); the parameters "
                                 "are R1, C1"),
              "-p R2=1 said: %s", err_text);
    /* An output that cannot be written. */
    CHECK_EXIT(1, "simulate '%s' -t 1 -q -o '%s'", in_dir("rc.xml"), in_dir("no-such-dir/out.csv"));
}

static void check_commands(void)
{
    const char *rc = in_dir("rc.xml");
    CHECK_EXIT(0, "check '%s'", rc);
    CHECK_MSG(*out_text != '\0', "bond check printed no causality report");
    CHECK_EXIT(0, "equations '%s'", rc);
    CHECK_MSG(contains(out_text, "q"), "equations do not mention the state q: %s", out_text);
    CHECK_EXIT(0, "equations --latex '%s'", rc);
    CHECK_MSG(*out_text != '\0', "bond equations --latex printed nothing");
    CHECK_EXIT(0, "schema");
    CHECK_MSG(contains(out_text, "grammar"), "bond schema printed no RELAX NG grammar");

    /* FILE "-" reads standard input. */
    int exit_code = run_bond(rc, "check -");
    CHECK_MSG(exit_code == 0, "bond check - < rc.xml: exit %d; stderr: %s", exit_code, err_text);
    /* The library reads it (bg_graph_load_stream) and names it <stdin> in its diagnostics. */
    exit_code = run_bond("/dev/null", "check -");
    CHECK_MSG(exit_code == 1 && contains(err_text, "<stdin>: error: malformed XML: the document "
                                                   "is empty [load]"),
              "bond check - < /dev/null: exit %d; stderr: %s", exit_code, err_text);
    /* an endless input ends at its first bytes that are no XML, not after reading gigabytes */
    exit_code = run_bond("/dev/zero", "check -");
    CHECK_MSG(exit_code == 1 && contains(err_text, "<stdin>:1: error: malformed XML"),
              "bond check - < /dev/zero: exit %d; stderr: %s", exit_code, err_text);
    exit_code = run_bond("/", "equations -");
    CHECK_MSG(exit_code == 1 && contains(err_text, "<stdin>: error: cannot read file: "),
              "bond equations - < /: exit %d; stderr: %s", exit_code, err_text);
}

/* Reads and parses a CSV file of the test directory; fails the check when it is not one. */
static int load_csv(const char *text, const char *what, Csv *csv)
{
    if (!text) {
        th_fail(__FILE__, __LINE__, "%s: no CSV written", what);
        memset(csv, 0, sizeof *csv);
        return -1;
    }
    int result = csv_parse(text, csv);
    CHECK_MSG(result == 0, "%s: bad CSV: %s", what, csv->problem);
    return result;
}

static void check_simulate(void)
{
    const char *rc = in_dir("rc.xml");
    const char *csv_path = in_dir("rc.csv");

    /* Stderr is not a terminal here: no progress line, and the model gives no warnings. */
    CHECK_EXIT(0, "simulate '%s' -t 1 --dt 0.1 -o '%s'", rc, csv_path);
    CHECK_MSG(*err_text == '\0', "simulate printed on stderr: %s", err_text);
    char *text = read_whole_file(csv_path, NULL);
    Csv csv;
    if (load_csv(text, "rc.csv", &csv) == 0) {
        CHECK(csv.n_columns >= 3);
        CHECK_STR(csv.names[0], "t");
        /* the row ends with H and the energy audit */
        CHECK(csv.n_columns >= 5 && strcmp(csv.names[csv.n_columns - 4], "H") == 0 &&
              strcmp(csv.names[csv.n_columns - 3], "P_supply") == 0 &&
              strcmp(csv.names[csv.n_columns - 2], "P_diss") == 0 &&
              strcmp(csv.names[csv.n_columns - 1], "E_err") == 0);
        CHECK_MSG(strncmp(text, "t,", 2) == 0, "header does not start with \"t,\"");
        int q = csv_column(&csv, "q"), h = csv_column(&csv, "H");
        int supply = csv_column(&csv, "P_supply"), diss = csv_column(&csv, "P_diss");
        int error = csv_column(&csv, "E_err");
        CHECK_MSG(q > 0 && h > 0 && supply > 0 && diss > 0 && error > 0, "columns missing");
        CHECK_MSG(csv.n_rows == 11, "%d rows for t = 0, 0.1, ..., 1; expected 11", csv.n_rows);
        for (int r = 0; q > 0 && h > 0 && supply > 0 && r < csv.n_rows; r++) {
            double t = csv_at(&csv, r, 0), charge = csv_at(&csv, r, q);
            CHECK_NEAR(t, 0.1 * r, 1e-12);
            CHECK_NEAR(charge, exp(-t), 1e-6);
            CHECK_NEAR(csv_at(&csv, r, h), 0.5 * charge * charge, 1e-12);
            /* C = 1 discharging through R = 1: no source, R takes (q/C)^2/R; the stored energy
             * lost is what R took, to the solver's tolerance (rtol 1e-8: 100 times that) */
            CHECK(csv_at(&csv, r, supply) == 0);
            CHECK_NEAR(csv_at(&csv, r, diss), charge * charge, 1e-12);
            CHECK_NEAR(csv_at(&csv, r, error), 0, 1e-6);
        }
        CHECK(error > 0 && csv_at(&csv, 0, error) == 0);
    }
    csv_free(&csv);
    free(text);

    /* The same to stdout, with a parameter and an initial value changed: q = 2 exp(-t/2). */
    CHECK_EXIT(0, "simulate '%s' -t 2 --dt 0.5 -p R1=2 --init q=2 --rtol 1e-10 --atol 1e-12", rc);
    if (load_csv(out_text, "stdout", &csv) == 0) {
        int q = csv_column(&csv, "q");
        CHECK_MSG(q > 0 && csv.n_rows == 5, "columns: q at %d, %d rows", q, csv.n_rows);
        for (int r = 0; q > 0 && r < csv.n_rows; r++)
            CHECK_NEAR(csv_at(&csv, r, q), 2 * exp(-csv_at(&csv, r, 0) / 2), 1e-7);
    }
    csv_free(&csv);

    /* -p NAME=EXPR: R1 = 4*C1/2 = 2 (C1 = 1), the same run */
    CHECK_EXIT(0, "simulate '%s' -t 2 --dt 0.5 -p 'R1=4*C1/2' --init q=2 --rtol 1e-10", rc);
    if (load_csv(out_text, "stdout", &csv) == 0) {
        int q = csv_column(&csv, "q");
        CHECK_MSG(q > 0 && csv.n_rows == 5, "columns: q at %d, %d rows", q, csv.n_rows);
        for (int r = 0; q > 0 && r < csv.n_rows; r++)
            CHECK_NEAR(csv_at(&csv, r, q), 2 * exp(-csv_at(&csv, r, 0) / 2), 1e-7);
    }
    csv_free(&csv);

    /* Every linear solver gives the same answer. */
    static const char *const solvers[] = {"auto", "dense", "klu"};
    for (size_t i = 0; i < sizeof solvers / sizeof solvers[0]; i++) {
        CHECK_EXIT(0, "simulate '%s' -t 1 --dt 1 --linear-solver=%s", rc, solvers[i]);
        if (load_csv(out_text, solvers[i], &csv) == 0 && csv.n_rows == 2) {
            int q = csv_column(&csv, "q");
            if (q > 0) CHECK_NEAR(csv_at(&csv, 1, q), exp(-1.0), 1e-6);
        }
        csv_free(&csv);
    }

    CHECK_EXIT(0, "simulate '%s' -t 1 -q --stats -o '%s'", rc, csv_path);
    CHECK_MSG(contains(err_text, "steps"), "--stats printed: %s", err_text);
    CHECK_MSG(contains(err_text, "energy error") && contains(err_text, "of max |H|"),
              "--stats gives no energy error: %s", err_text);
    /* bond equilibrium: one line per state */
    const char *msd = th_path("tests/models/msd.xml");
    CHECK_EXIT(0, "equilibrium '%s'", msd);
    CHECK_MSG(contains(out_text, "x = 0.125\n") && contains(out_text, "p = 0\n") &&
                  contains(out_text, "max |rate| = "),
              "equilibrium printed: %s", out_text);
    CHECK_EXIT(1, "equilibrium '%s'", th_path("tests/models/derivative_chain.xml"));
    CHECK_MSG(contains(err_text, "equilibrium: "), "no reason given: %s", err_text);
    CHECK_EXIT(2, "equilibrium '%s' --at-time x", msd);
    /* bond linearize: A, then the eigenvalues with wn and zeta */
    CHECK_EXIT(0, "linearize '%s'", th_path("tests/models/msd.xml"));
    CHECK_MSG(contains(out_text, "p: -0.2 -8\n") && contains(out_text, "x: 0.5 0\n") &&
                  contains(out_text, "eigenvalues") && contains(out_text, "(2, 0.0"),
              "linearize printed: %s", out_text);
    /* with k = 3 m = 6 (m = 2) by expression: dp/dt = -k x - ... */
    CHECK_EXIT(0, "linearize '%s' -p 'k=3*m'", th_path("tests/models/msd.xml"));
    CHECK_MSG(contains(out_text, "p: -0.2 -6\n"), "linearize -p k=3*m printed: %s", out_text);
    /* --power: a column per element, between the signals and H */
    CHECK_EXIT(0, "simulate '%s' -t 1 -q --power -o '%s'", rc, csv_path);
    char *power_text = read_whole_file(csv_path, NULL);
    CHECK_MSG(power_text && contains(power_text, ",P_") && strstr(power_text, ",P_") < strstr(power_text, ",H,"),
              "--power wrote no P_ column before H: %.200s", power_text ? power_text : "");
    free(power_text);
}

/* Finds "t = NUMBER" or "t=NUMBER" in text; returns 0 with the number, or -1. */
static int find_time(const char *text, double *t)
{
    for (const char *p = text; p && (p = strchr(p, 't')) != NULL; p++) {
        if (p > text && (p[-1] == '_' || (p[-1] >= 'a' && p[-1] <= 'z') ||
                         (p[-1] >= 'A' && p[-1] <= 'Z') || (p[-1] >= '0' && p[-1] <= '9')))
            continue;
        const char *q = p + 1;
        while (*q == ' ') q++;
        if (*q != '=') continue;
        q++;
        char *end;
        double value = strtod(q, &end);
        if (end != q) {
            *t = value;
            return 0;
        }
    }
    return -1;
}

static void check_failure_part_way(void)
{
    const char *model = in_dir("blowup.xml"), *csv_path = in_dir("blowup.csv");
    CHECK_EXIT(1, "simulate '%s' -t 2 -o '%s'", model, csv_path);
    CHECK_MSG(contains(err_text, "error"), "the failure printed no error: %s", err_text);
    double t_reached = -1;
    CHECK_MSG(find_time(err_text, &t_reached) == 0 && t_reached > 0.5 && t_reached < 1.01,
              "the error should say the time reached (t = ... near 1): %s", err_text);

    char *text = read_whole_file(csv_path, NULL);
    Csv csv;
    if (load_csv(text, "blowup.csv", &csv) == 0) {
        int x = csv_column(&csv, "x");
        CHECK_MSG(x > 0, "no column x");
        CHECK_MSG(csv.n_rows >= 10, "only %d rows before the blow-up", csv.n_rows);
        double last_t = csv.n_rows ? csv_at(&csv, csv.n_rows - 1, 0) : -1;
        CHECK_MSG(last_t < 1.01, "last row at t = %.17g, past the blow-up at 1", last_t);
        for (int r = 1; r < csv.n_rows; r++) CHECK(csv_at(&csv, r, 0) > csv_at(&csv, r - 1, 0));
        for (int r = 0; x > 0 && r < csv.n_rows; r++) {
            double t = csv_at(&csv, r, 0);
            if (t < 0.9) CHECK_NEAR(csv_at(&csv, r, x) * (1 - t), 1.0, 1e-5);
        }
    }
    csv_free(&csv);
    free(text);
}

/* An RC circuit with a signal 1/(1 - t): inf at t = 1 exactly, the fifth row at dt = 0.25. */
static const char late_inf_model[] = "<?xml version=\"1.0\"?>\n"
                                     "<bondgraph name=\"late_inf\">\n"
                                     "  <zero id=\"j\"/>\n"
                                     "  <C id=\"cap\" capacitance=\"1\" state=\"q\" init=\"1\"/>\n"
                                     "  <R id=\"res\" resistance=\"1\"/>\n"
                                     "  <bond id=\"b1\" from=\"j\" to=\"cap\"/>\n"
                                     "  <bond id=\"b2\" from=\"j\" to=\"res\"/>\n"
                                     "  <signal name=\"s\" value=\"1/(1 - t)\"/>\n"
                                     "</bondgraph>\n";

/* A value that is not finite stops the run: exit 1, the quantity named at its file:line with
 * the time, and a CSV of the rows before it, each finite. */
static void check_not_finite_stops(void)
{
    write_file("late_inf.xml", late_inf_model);
    const char *model = in_dir("late_inf.xml"), *csv_path = in_dir("late_inf.csv");
    CHECK_EXIT(1, "simulate '%s' -t 2 --dt 0.25 -o '%s'", model, csv_path);
    char expected[300];
    snprintf(expected, sizeof expected, "%s:8: error: signal 's' is inf at t = 1", model);
    CHECK_MSG(contains(err_text, expected), "expected \"%s\" in: %s", expected, err_text);
    CHECK_MSG(!contains(err_text, "warning"), "a warning besides the error: %s", err_text);
    char *text = read_whole_file(csv_path, NULL);
    Csv csv;
    if (load_csv(text, "late_inf.csv", &csv) == 0) {
        CHECK_MSG(csv.n_rows == 4, "%d rows, expected those at t = 0, 0.25, 0.5, 0.75", csv.n_rows);
        int finite = 1;
        for (int r = 0; r < csv.n_rows; r++)
            for (int c = 0; c < csv.n_columns; c++) finite &= isfinite(csv_at(&csv, r, c)) != 0;
        CHECK_MSG(finite, "the CSV holds a value that is not finite");
        if (csv.n_rows == 4) CHECK(csv_at(&csv, 3, 0) == 0.75);
    }
    csv_free(&csv);
    free(text);
}

/* The header line of the CSV in text (a static copy), or "" without one. */
static const char *header_of(const char *text)
{
    static char header[16384];
    size_t length = text ? strcspn(text, "\n") : 0;
    if (length >= sizeof header) length = sizeof header - 1;
    if (text) memcpy(header, text, length);
    header[length] = '\0';
    return header;
}

/* The RC circuit with an output and a signal, and integrals: n_integrals states x_1 ... */
static void write_wide_model(const char *name, int n_integrals, int with_output)
{
    FILE *file = fopen(in_dir(name), "w");
    if (!file) {
        th_fail(__FILE__, __LINE__, "cannot write %s", in_dir(name));
        return;
    }
    fputs("<?xml version=\"1.0\"?>\n<bondgraph name=\"wide\">\n"
          "  <zero id=\"j\"/>\n"
          "  <C id=\"cap\" capacitance=\"1\" state=\"q\" init=\"1\"/>\n"
          "  <R id=\"res\" resistance=\"1\"/>\n"
          "  <bond id=\"b1\" from=\"j\" to=\"cap\"/>\n"
          "  <bond id=\"b2\" from=\"j\" to=\"res\"/>\n",
          file);
    if (with_output) fputs("  <output name=\"current\" value=\"flow(b2)\"/>\n", file);
    for (int i = 1; i <= n_integrals; i++)
        fprintf(file, "  <integral name=\"x_%d\" rate=\"-x_%d\" init=\"%d\"/>\n", i, i, i);
    fputs("</bondgraph>\n", file);
    fclose(file);
}

/* --columns, --all-columns, the default for very large models, --timings. */
static void check_columns_and_timings(void)
{
    const char *wide = in_dir("wide.xml");
    write_wide_model("wide.xml", 3, 1);

    CHECK_EXIT(0, "simulate '%s' -t 1 --dt 0.5 --columns 'x_*'", wide);
    CHECK_STR(header_of(out_text), "t,x_1,x_2,x_3");
    /* Patterns in the order given, each column once, t first even when named. */
    CHECK_EXIT(0, "simulate '%s' -t 1 --dt 0.5 --columns H,x_2 --columns 'x_[23],t,q'", wide);
    CHECK_STR(header_of(out_text), "t,H,x_2,x_3,q");
    Csv csv;
    if (load_csv(out_text, "--columns", &csv) == 0) {
        CHECK(csv.n_rows == 3);
        for (int r = 0; r < csv.n_rows; r++) {
            double t = csv_at(&csv, r, 0);
            CHECK_NEAR(csv_at(&csv, r, 2), 2 * exp(-t), 1e-6);
            CHECK_NEAR(csv_at(&csv, r, 4), exp(-t), 1e-6);
        }
    }
    csv_free(&csv);
    /* A pattern that matches nothing is bad usage, and is named. */
    CHECK_EXIT(2, "simulate '%s' -t 1 --columns 'x_1,y_*'", wide);
    CHECK_MSG(contains(err_text, "'y_*'"), "the unmatched pattern is not named: %s", err_text);
    CHECK_EXIT(2, "simulate '%s' -t 1 --columns 'x_1,'", wide);
    CHECK_EXIT(2, "simulate '%s' -t 1 --columns x_1 --all-columns", wide);
    CHECK_EXIT(0, "simulate '%s' -t 1 --all-columns", wide);
    CHECK_STR(header_of(out_text), "t,q,x_1,x_2,x_3,current,H,P_supply,P_diss,E_err");
    CHECK_MSG(*err_text == '\0', "a small model printed on stderr: %s", err_text);

    /* More than 1000 columns: t, the outputs, H and the audit, and stderr says what was left
     * out. */
    write_wide_model("wide.xml", 1200, 1);
    CHECK_EXIT(0, "simulate '%s' -t 1 --dt 1", wide);
    CHECK_STR(header_of(out_text), "t,current,H,P_supply,P_diss,E_err");
    CHECK_MSG(contains(err_text, "1201 states") && contains(err_text, "--all-columns") &&
                  contains(err_text, "--columns"),
              "the left-out columns are not explained: %s", err_text);
    CHECK_EXIT(0, "simulate '%s' -t 1 --dt 1 --all-columns", wide);
    CHECK(strlen(header_of(out_text)) > 1200 * 4);
    CHECK_EXIT(0, "simulate '%s' -t 1 --dt 1 --columns 'x_12?0'", wide);
    CHECK_STR(header_of(out_text), "t,x_1200");
    /* Without outputs: t, the first few states, H and the audit. */
    write_wide_model("wide.xml", 1200, 0);
    CHECK_EXIT(0, "simulate '%s' -t 1 --dt 1", wide);
    CHECK_STR(header_of(out_text), "t,q,x_1,x_2,x_3,x_4,x_5,x_6,x_7,x_8,x_9,H,P_supply,P_diss,E_err");

    /* --timings: one "timing STAGE SECONDS s" line per stage on stderr. */
    const char *rc = in_dir("rc.xml");
    CHECK_EXIT(0, "simulate '%s' -t 1 --timings -o '%s'", rc, in_dir("timed.csv"));
    static const char *const stages[] = {"load",     "causality", "equations", "compile",
                                         "simulate", "output",    "free",      "total"};
    for (size_t i = 0; i < sizeof stages / sizeof stages[0]; i++) {
        char line[64];
        snprintf(line, sizeof line, "timing %s ", stages[i]);
        const char *at = strstr(err_text, line);
        char *end = NULL;
        double seconds = at ? strtod(at + strlen(line), &end) : -1;
        CHECK_MSG(at && end && strncmp(end, " s\n", 3) == 0 && seconds >= 0 && seconds < 60,
                  "no line \"timing %s SECONDS s\": %s", stages[i], err_text);
    }
    CHECK_EXIT(0, "check '%s' --timings", rc);
    CHECK_MSG(contains(err_text, "timing load ") && contains(err_text, "timing total "),
              "bond check --timings: %s", err_text);
}

/* ---- bond linearize ------------------------------------------------------------------------ */


/* The chain of chain.md with 3 stages: its last capacitor's charge lags the source by six
 * poles' worth of phase, -540 degrees at high frequency. */
static void write_chain3(const char *name)
{
    char text[8192];
    size_t used = (size_t)snprintf(
        text, sizeof text,
        "<bondgraph><parameter name=\"L\" value=\"1\"/><parameter name=\"R\" value=\"0.5\"/>"
        "<parameter name=\"C\" value=\"1\"/><Se id=\"Se\" effort=\"1\"/>"
        "<R id=\"RL\" resistance=\"1\"/><bond id=\"s\" from=\"Se\" to=\"J1_1\"/>"
        "<bond id=\"l\" from=\"J0_3\" to=\"RL\"/>\n");
    for (int k = 1; k <= 3; k++) {
        used += (size_t)snprintf(
            text + used, sizeof text - used,
            "<one id=\"J1_%d\"/><I id=\"I_%d\" inertance=\"L\" state=\"p_%d\"/>"
            "<R id=\"R_%d\" resistance=\"R\"/><zero id=\"J0_%d\"/>"
            "<C id=\"C_%d\" capacitance=\"C\" state=\"q_%d\"/>"
            "<bond id=\"i%d\" from=\"J1_%d\" to=\"I_%d\"/><bond id=\"r%d\" from=\"J1_%d\" "
            "to=\"R_%d\"/><bond id=\"j%d\" from=\"J1_%d\" to=\"J0_%d\"/>"
            "<bond id=\"c%d\" from=\"J0_%d\" to=\"C_%d\"/>\n",
            k, k, k, k, k, k, k, k, k, k, k, k, k, k, k, k, k, k, k);
        if (k < 3)
            used +=
                (size_t)snprintf(text + used, sizeof text - used,
                                 "<bond id=\"n%d\" from=\"J0_%d\" to=\"J1_%d\"/>\n", k, k, k + 1);
    }
    snprintf(text + used, sizeof text - used, "</bondgraph>\n");
    write_file(name, text);
}

static void check_linearize(void)
{
    const char *msd = th_path("tests/models/msd.xml"), *rlc = th_path("tests/models/rlc.xml");
    /* text: A, B, C, D with their names */
    CHECK_EXIT(0, "linearize '%s'", msd);
    CHECK_MSG(contains(out_text, "B (rows: d(STATE)/dt; columns: force)\np: 1\nx: 0\n") &&
                  contains(out_text, "C (rows: OUTPUT; columns: p x)\nvelocity: 0.5 0\n") &&
                  contains(out_text, "D (rows: OUTPUT; columns: force)\nvelocity: 0\n") &&
                  contains(out_text, "operating point: t = 0; p = 0.3, x = 0.1\n"),
              "linearize printed: %s", out_text);
    /* JSON: valid, with the matrices as arrays of rows */
    CHECK_EXIT(0, "linearize '%s' --json", msd);
    CHECK_MSG(json_valid(out_text), "not JSON: %s", out_text);
    CHECK_MSG(contains(out_text, "\"A\": [[-0.2, -8], [0.5, 0]]") &&
                  contains(out_text, "\"B\": [[1], [0]]") &&
                  contains(out_text, "\"C\": [[0.5, 0]]") && contains(out_text, "\"D\": [[0]]") &&
                  contains(out_text, "\"states\": [\"p\", \"x\"]") &&
                  contains(out_text, "\"inputs\": [\"force\"]") &&
                  contains(out_text, "\"outputs\": [\"velocity\"]") &&
                  contains(out_text, "\"eigenvalues\": [{\"re\": "),
              "linearize --json printed: %s", out_text);
    /* Fig. 4 has no input: B is rows of nothing, and a sqrt at 0 gives a null, still JSON */
    CHECK_EXIT(0, "linearize '%s' -p phi0=0 --format json", th_path("graphs/fig4.xml"));
    CHECK_MSG(json_valid(out_text) && contains(out_text, "\"inputs\": []") &&
                  contains(out_text, "\"B\": [[], [], ") && contains(out_text, "null"),
              "linearize fig4 --json printed: %s", out_text);
    /* Octave */
    CHECK_EXIT(0, "linearize '%s' --format octave", msd);
    CHECK_MSG(contains(out_text, "\nA = [-0.2, -8; 0.5, 0];\n") &&
                  contains(out_text, "\nB = [1; 0];\n") &&
                  contains(out_text, "\nC = [0.5, 0];\n") && contains(out_text, "\nD = [0];\n") &&
                  contains(out_text, "\nstates = {'p', 'x'};\n") &&
                  contains(out_text, "\ninputs = {'force'};\n") &&
                  contains(out_text, "\noutputs = {'velocity'};\n"),
              "linearize --format octave printed: %s", out_text);
    /* --tf: I/V = 2 s / (s^2 + 24 s + 100) */
    CHECK_EXIT(0, "linearize '%s' --tf --output current", rlc);
    CHECK_MSG(contains(out_text, "transfer function current/source, degree 2") &&
                  contains(out_text, "\nnum: 0 2 0\nden: 1 24 100\n"),
              "linearize --tf printed: %s", out_text);
    /* --bode: the header, and the row at 1 Hz against the closed form of I/V */
    CHECK_EXIT(0, "linearize '%s' --bode --freq 1:10:3", rlc);
    CHECK_MSG(contains(out_text, "f_Hz,omega,mag_dB(current/source),phase_deg(current/source),"
                                 "mag_dB(v_cap/source),phase_deg(v_cap/source)\n"),
              "linearize --bode header: %s", out_text);
    Csv csv;
    if (csv_parse(out_text, &csv) == 0 && csv.n_rows == 3 && csv.n_columns == 6) {
        double w = 2 * M_PI, q_re = 100 - w * w, q_im = 24 * w;
        CHECK_NEAR(csv_at(&csv, 0, 0), 1, 0);
        CHECK_NEAR(csv_at(&csv, 1, 0), sqrt(10), 1e-14 * sqrt(10)); /* log-spaced */
        CHECK_NEAR(csv_at(&csv, 0, 1), w, 1e-15 * w);
        /* printed in round-trip digits: only the arithmetic's rounding, 1e-12 */
        CHECK_NEAR(csv_at(&csv, 0, 2), 20 * log10(2 * w / hypot(q_re, q_im)), 1e-12);
        CHECK_NEAR(csv_at(&csv, 0, 3), 90 - atan2(q_im, q_re) * 180 / M_PI, 1e-12);
    } else {
        CHECK_MSG(0, "linearize --bode: %d rows, %d columns: %s", csv.n_rows, csv.n_columns,
                  out_text);
    }
    csv_free(&csv);
    /* the phase is continuous: the chain's six poles take it past -180 without a jump */
    write_chain3("chain3.xml");
    CHECK_EXIT(0, "linearize '%s' --bode --freq 0.01:10:200 --output q_3", in_dir("chain3.xml"));
    if (csv_parse(out_text, &csv) == 0 && csv.n_rows == 200 && csv.n_columns == 4) {
        double largest_step = 0;
        for (int r = 1; r < csv.n_rows; r++)
            largest_step = fmax(largest_step, fabs(csv_at(&csv, r, 3) - csv_at(&csv, r - 1, 3)));
        CHECK_MSG(largest_step < 20, "the phase jumps by %g degrees", largest_step);
        CHECK_MSG(csv_at(&csv, csv.n_rows - 1, 3) < -400, "phase at 10 Hz: %g",
                  csv_at(&csv, csv.n_rows - 1, 3));
    } else {
        CHECK_MSG(0, "chain --bode: %s %s", out_text, err_text);
    }
    csv_free(&csv);
    /* a DAE says what it eliminated */
    write_file("rcnl.xml",
               "<bondgraph><Se id=\"source\" effort=\"4\"/><one id=\"loop\"/>"
               "<R id=\"res\" effort=\"f + f^3\"/><C id=\"cap\" capacitance=\"0.5\" state=\"q\" "
               "init=\"1\"/><bond id=\"b1\" from=\"source\" to=\"loop\"/><bond id=\"b2\" "
               "from=\"loop\" to=\"res\"/><bond id=\"b3\" from=\"loop\" to=\"cap\"/>"
               "<output name=\"current\" value=\"flow(b2)\"/></bondgraph>\n");
    CHECK_EXIT(0, "linearize '%s'", in_dir("rcnl.xml"));
    CHECK_MSG(contains(out_text, "eliminated 1 algebraic unknown: flow(b2)\n") &&
                  contains(out_text, "q: -0.5\n"),
              "linearize of a DAE printed: %s", out_text);
    /* --at-time: the state a run reaches, as bond simulate writes it */
    CHECK_EXIT(0, "linearize '%s' --at-time 1 --json", msd);
    char *json = strdup(out_text);
    CHECK_EXIT(0, "simulate '%s' -t 1 --dt 1", msd);
    if (csv_parse(out_text, &csv) == 0 && csv.n_rows == 2 && json) {
        const char *at = strstr(json, "\"operating_point\": {\"p\": ");
        double p = at ? strtod(at + strlen("\"operating_point\": {\"p\": "), NULL) : NAN;
        CHECK_NEAR(p, csv_at(&csv, 1, csv_column(&csv, "p")), 0);
        CHECK(fabs(p - 0.3) > 0.01);
        CHECK(contains(json, "\"t\": 1,"));
    } else {
        CHECK_MSG(0, "simulate -t 1 --dt 1: %s", out_text);
    }
    csv_free(&csv);
    free(json);
    /* usage errors */
    CHECK_EXIT(2, "linearize '%s' --tf", rlc);
    CHECK_MSG(contains(err_text, "--tf needs exactly one input and one output; there are 1 and 2"),
              "--tf with two outputs: %s", err_text);
    CHECK_EXIT(2, "linearize '%s' --tf --output current --input source --input source", rlc);
    CHECK_MSG(contains(err_text, "there are 2 and 1"), "--tf with two inputs: %s", err_text);
    CHECK_EXIT(2, "linearize '%s' --bode --freq 10:1", rlc);
    CHECK_MSG(contains(err_text, "--freq: expected FMIN:FMAX[:N]"), "bad --freq: %s", err_text);
    CHECK_EXIT(2, "linearize '%s' --bode --freq 1:10:0", rlc);
    CHECK_EXIT(2, "linearize '%s' --bode --freq 0:10", rlc);
    CHECK_EXIT(2, "linearize '%s' --bode --freq x", rlc);
    CHECK_EXIT(2, "linearize '%s' --freq 1:10", rlc);
    CHECK_EXIT(2, "linearize '%s' --format matlab", rlc);
    CHECK_EXIT(2, "linearize '%s' --bode --json", rlc);
    CHECK_EXIT(2, "linearize '%s' --at-time -1", rlc);
    CHECK_EXIT(1, "linearize '%s' --input nosuch", rlc);
    CHECK_MSG(contains(err_text, "no input 'nosuch'") && contains(err_text, "'source'"),
              "unknown --input: %s", err_text);
    CHECK_EXIT(1, "linearize '%s' --output nosuch", rlc);
    CHECK_MSG(contains(err_text, "no output 'nosuch'"), "unknown --output: %s", err_text);
}

/* ---- Plots -------------------------------------------------------------------------------- */

/* What an SVG of `bond plot` holds: its text (each <text> element's, one a line), its data
 * lines (polylines of more than two points in a colour other than the ink, the grid and the
 * background: the legend's samples have two), and the first and last point of the first. */
typedef struct {
    int parsed;
    char texts[8192];
    int n_lines;
    double first[2], last[2]; /* of the first data line */
} SvgSummary;

static void summarize_node(xmlNode *node, SvgSummary *summary)
{
    for (; node; node = node->next) {
        if (node->type != XML_ELEMENT_NODE) continue;
        const char *name = (const char *)node->name;
        if (strcmp(name, "text") == 0) {
            xmlChar *content = xmlNodeGetContent(node);
            size_t used = strlen(summary->texts);
            if (content)
                snprintf(summary->texts + used, sizeof summary->texts - used, "%s\n",
                         (const char *)content);
            xmlFree(content);
            continue;
        }
        if (strcmp(name, "polyline") == 0) {
            xmlChar *stroke = xmlGetProp(node, (const xmlChar *)"stroke");
            xmlChar *points = xmlGetProp(node, (const xmlChar *)"points");
            int data = stroke && points && strcmp((const char *)stroke, "#000000") != 0 &&
                       strcmp((const char *)stroke, "#DDDDDD") != 0 &&
                       strcmp((const char *)stroke, "#FFFFFF") != 0;
            int n_points = 0;
            double x = 0, y = 0;
            for (const char *p = points ? (const char *)points : ""; data && *p;) {
                char *end;
                double px = strtod(p, &end);
                if (end == p || *end != ',') break;
                double py = strtod(end + 1, &end);
                if (n_points == 0 && summary->n_lines == 0)
                    summary->first[0] = px, summary->first[1] = py;
                x = px, y = py;
                n_points++;
                p = end;
                while (*p == ' ' || *p == '\n') p++;
            }
            if (data && n_points > 2) {
                if (summary->n_lines == 0) summary->last[0] = x, summary->last[1] = y;
                summary->n_lines++;
            }
            xmlFree(stroke);
            xmlFree(points);
        }
        summarize_node(node->children, summary);
    }
}

static SvgSummary summarize_svg(const char *path)
{
    SvgSummary summary;
    memset(&summary, 0, sizeof summary);
    xmlDocPtr doc =
        xmlReadFile(path, NULL, XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING);
    if (!doc) return summary;
    summary.parsed = 1;
    summarize_node(xmlDocGetRootElement(doc), &summary);
    xmlFreeDoc(doc);
    return summary;
}

/* The width and height in a PNG's IHDR; 0 if the file is no PNG. */
static int png_size(const char *path, unsigned *width, unsigned *height)
{
    static const unsigned char signature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    unsigned char head[24];
    FILE *file = fopen(path, "rb");
    size_t n = file ? fread(head, 1, sizeof head, file) : 0;
    if (file) fclose(file);
    if (n < sizeof head || memcmp(head, signature, 8) != 0 || memcmp(head + 12, "IHDR", 4) != 0)
        return 0;
    *width =
        (unsigned)head[16] << 24 | (unsigned)head[17] << 16 | (unsigned)head[18] << 8 | head[19];
    *height =
        (unsigned)head[20] << 24 | (unsigned)head[21] << 16 | (unsigned)head[22] << 8 | head[23];
    return 1;
}

/* A known CSV: alpha1 = sin t, k_w = cos t and the circle (x, y) = (cos t, sin t) over one
 * turn, H = 1 and the audit. */
static void write_plot_csv(void)
{
    char text[16384];
    size_t used = (size_t)snprintf(text, sizeof text, "t,alpha1,k_w,x,y,H,P_supply,P_diss,E_err\n");
    for (int i = 0; i <= 60; i++) {
        double t = 2 * M_PI * i / 60;
        used += (size_t)snprintf(text + used, sizeof text - used,
                                 "%.17g,%.17g,%.17g,%.17g,%.17g,1,0,0,0\n", t, sin(t), cos(t),
                                 cos(t), sin(t));
    }
    write_file("plot.csv", text);
}

static void check_plot(void)
{
    write_plot_csv();
    const char *csv = in_dir("plot.csv");
    char svg[256];
    snprintf(svg, sizeof svg, "%s", in_dir("plot.svg"));

    /* the default: every column but t and the audit in one panel, H in another */
    CHECK_EXIT(0, "plot '%s' -o '%s'", csv, svg);
    SvgSummary summary = summarize_svg(svg);
    CHECK_MSG(summary.parsed, "bond plot: %s does not parse as XML", svg);
    CHECK_MSG(summary.n_lines == 5, "bond plot: %d data lines, expected 5 (alpha1, k_w, x, y; H)",
              summary.n_lines);
    /* the drawings' names: alpha1 as α1, k_w as k with the subscript w */
    CHECK_MSG(contains(summary.texts, "α1\n") && contains(summary.texts, "kw\n") &&
                  contains(summary.texts, "\nt\n") && contains(summary.texts, "\nH\n"),
              "bond plot: labels and legend: %s", summary.texts);
    CHECK_MSG(!contains(summary.texts, "supply") && !contains(summary.texts, "err"),
              "bond plot: the audit is drawn by default: %s", summary.texts);
    /* against t the first line starts at the left and ends at the right */
    CHECK_MSG(summary.last[0] - summary.first[0] > 300, "bond plot: first line from %g to %g",
              summary.first[0], summary.last[0]);

    /* a phase portrait: y against x is the circle, back where it began */
    CHECK_EXIT(0, "plot '%s' y --x x -o '%s'", csv, svg);
    summary = summarize_svg(svg);
    CHECK_MSG(summary.n_lines == 1, "bond plot --x: %d data lines", summary.n_lines);
    CHECK_MSG(fabs(summary.last[0] - summary.first[0]) < 1 &&
                  fabs(summary.last[1] - summary.first[1]) < 1 &&
                  contains(summary.texts, "\nx\n") && contains(summary.texts, "\ny\n"),
              "bond plot --x x y: from (%g, %g) to (%g, %g); labels %s", summary.first[0],
              summary.first[1], summary.last[0], summary.last[1], summary.texts);

    /* panels of names and globs */
    CHECK_EXIT(0, "plot '%s' --panel 'alpha1,k_*' --panel H,E_err -o '%s'", csv, svg);
    summary = summarize_svg(svg);
    CHECK_MSG(summary.n_lines == 4 && contains(summary.texts, "α1, kw\n") &&
                  contains(summary.texts, "H, Eerr\n"),
              "bond plot --panel: %d data lines; labels %s", summary.n_lines, summary.texts);

    /* -o -: the SVG text (plot_svg_string) on standard output, the same drawing */
    CHECK_EXIT(0, "plot '%s' --panel 'alpha1,k_*' --panel H,E_err -o -", csv);
    SvgSummary piped = summarize_svg(stdout_path);
    CHECK_MSG(piped.parsed && piped.n_lines == 4 && strcmp(piped.texts, summary.texts) == 0,
              "bond plot -o -: %d lines; %s", piped.n_lines, piped.texts);
    CHECK_EXIT(2, "plot '%s' t --x t -o '%s'", csv, svg);
    CHECK_MSG(contains(err_text, "nothing to draw against t"), "a panel of the x column: %s",
              err_text);

    /* PNG at the size asked; PDF */
    unsigned width = 0, height = 0;
    CHECK_EXIT(0, "plot '%s' -o '%s' --size 640x480", csv, in_dir("plot.png"));
    CHECK_MSG(png_size(in_dir("plot.png"), &width, &height) && width == 640 && height == 480,
              "bond plot -o .png: %ux%u", width, height);
    /* written under a temporary name, then given the mode of any new file */
    struct stat status;
    mode_t mask = umask(0);
    umask(mask);
    CHECK_MSG(stat(in_dir("plot.png"), &status) == 0 && (status.st_mode & 0777) == (0666 & ~mask),
              "bond plot -o .png: mode %o", (unsigned)(status.st_mode & 0777));
    CHECK_EXIT(0, "plot '%s' x -o '%s'", csv, in_dir("plot.pdf"));
    char *pdf = read_whole_file(in_dir("plot.pdf"), NULL);
    CHECK_MSG(pdf && strncmp(pdf, "%PDF-", 5) == 0, "bond plot -o .pdf: no PDF");
    free(pdf);

    /* bad usage: exit 2, naming what is wrong, and no picture of another format */
    CHECK_EXIT(2, "plot '%s' nosuch -o '%s'", csv, svg);
    CHECK_MSG(contains(err_text, "no column 'nosuch'"), "unknown column: %s", err_text);
    CHECK_EXIT(2, "plot '%s' --panel x,'q_*' -o '%s'", csv, svg);
    CHECK_MSG(contains(err_text, "'q_*'"), "unknown glob: %s", err_text);
    CHECK_EXIT(2, "plot '%s' --x nosuch -o '%s'", csv, svg);
    CHECK_MSG(contains(err_text, "'nosuch'"), "unknown --x: %s", err_text);
    CHECK_EXIT(2, "plot '%s' -o '%s'", csv, in_dir("plot.jpg"));
    CHECK_MSG(contains(err_text, "plot.jpg: unknown extension"), "-o .jpg: %s", err_text);
    CHECK_MSG(access(in_dir("plot.jpg"), F_OK) != 0, "-o .jpg wrote a file");
    CHECK_EXIT(2, "plot '%s'", csv);
    CHECK_EXIT(2, "simulate '%s' -t 1 -q -o /dev/null --plot '%s'", in_dir("rc.xml"),
               in_dir("sim.jpg"));
    CHECK_MSG(contains(err_text, "sim.jpg"), "simulate --plot .jpg: %s", err_text);
    CHECK_EXIT(2, "linearize '%s' --plot '%s'", th_path("tests/models/rlc.xml"), in_dir("lin.gif"));

    /* bad input: exit 1 with file:line */
    write_file("empty.csv", "");
    CHECK_EXIT(1, "plot '%s' -o '%s'", in_dir("empty.csv"), svg);
    CHECK_MSG(contains(err_text, "empty.csv:1: error:"), "empty CSV: %s", err_text);
    write_file("bad.csv", "t,x\n0,1\n1,zz\n");
    CHECK_EXIT(1, "plot '%s' -o '%s'", in_dir("bad.csv"), svg);
    CHECK_MSG(contains(err_text, "bad.csv:3: error:") && contains(err_text, "'zz'"),
              "malformed CSV: %s", err_text);
    write_file("short.csv", "t,x\n0,1\n1\n");
    CHECK_EXIT(1, "plot '%s' -o '%s'", in_dir("short.csv"), svg);
    CHECK_MSG(contains(err_text, "short.csv:3: error:"), "short row: %s", err_text);
    CHECK_EXIT(1, "plot '%s' -o '%s'", in_dir("nosuch.csv"), svg);

    /* simulate --plot: the states and H, with the model's units */
    CHECK_EXIT(0, "simulate '%s' -t 2 -q -o '%s' --plot '%s'", th_path("tests/models/rlc.xml"),
               in_dir("rlc.csv"), svg);
    summary = summarize_svg(svg);
    CHECK_MSG(summary.n_lines == 3 && contains(summary.texts, "t [s]\n") &&
                  contains(summary.texts, "H [J]\n") && contains(summary.texts, "λ\n"),
              "simulate --plot: %d data lines (lambda, q; H); labels %s", summary.n_lines,
              summary.texts);
    CHECK_EXIT(0, "plot '%s' --model '%s' -o '%s'", in_dir("rlc.csv"),
               th_path("tests/models/rlc.xml"), svg);
    summary = summarize_svg(svg);
    CHECK_MSG(summary.n_lines == 3 && contains(summary.texts, "t [s]\n") &&
                  !contains(summary.texts, "current"),
              "plot --model: the states and H only, with units: %d lines; %s", summary.n_lines,
              summary.texts);

    /* linearize: the Bode plot (two pairs in two panels) and the pole-zero map */
    CHECK_EXIT(0, "linearize '%s' --bode --plot '%s'", th_path("tests/models/rlc.xml"), svg);
    summary = summarize_svg(svg);
    CHECK_MSG(contains(out_text, "f_Hz,omega"), "linearize --bode --plot: no CSV: %s", out_text);
    CHECK_MSG(summary.n_lines == 4 && contains(summary.texts, "|G| [dB]\n") &&
                  contains(summary.texts, "phase [°]\n") && contains(summary.texts, "f [Hz]\n"),
              "linearize --bode --plot: %d data lines; labels %s", summary.n_lines, summary.texts);
    CHECK_EXIT(0, "linearize '%s' --output current --plot '%s'", th_path("tests/models/rlc.xml"),
               svg);
    summary = summarize_svg(svg);
    /* two poles (s = -12 +- sqrt(44)) and the zero of current/source at s = 0, each a mark,
     * and one more of each in the legend */
    int crosses = 0, circles = 0;
    for (const char *p = summary.texts; (p = strstr(p, "×")); p++) crosses++;
    for (const char *p = summary.texts; (p = strstr(p, "○")); p++) circles++;
    CHECK_MSG(crosses == 3 && circles == 2 && contains(summary.texts, "Re(s) [1/s]\n") &&
                  contains(summary.texts, "zeros of current/source\n"),
              "linearize --plot: %d crosses, %d circles; labels %s", crosses, circles,
              summary.texts);
    CHECK_EXIT(2, "linearize '%s' --tf --output current --plot '%s'",
               th_path("tests/models/rlc.xml"), svg);
}

void suite_cli(void)
{
    bond_path = getenv("BG_BOND");
    if (!bond_path || !*bond_path) {
        th_fail(__FILE__, __LINE__, "BG_BOND is not set: run the tests with `make check`");
        return;
    }
    if (access(bond_path, X_OK) != 0) {
        th_fail(__FILE__, __LINE__, "BG_BOND=%s is not an executable", bond_path);
        return;
    }
    snprintf(work_dir, sizeof work_dir, "/tmp/bond-cli-XXXXXX");
    if (!mkdtemp(work_dir)) {
        th_fail(__FILE__, __LINE__, "cannot make a temporary directory");
        return;
    }
    snprintf(stdout_path, sizeof stdout_path, "%s/stdout", work_dir);
    snprintf(stderr_path, sizeof stderr_path, "%s/stderr", work_dir);
    write_file("rc.xml", rc_model);
    write_file("blowup.xml", blowup_model);
    write_file("unknown.xml", unknown_element_model);
    write_file("malformed.xml", malformed_model);

    check_usage();
    check_bad_input();
    check_commands();
    check_simulate();
    check_failure_part_way();
    check_not_finite_stops();
    check_columns_and_timings();
    check_linearize();
    check_plot();

    free(out_text);
    free(err_text);
    out_text = err_text = NULL;
    char command[128];
    snprintf(command, sizeof command, "rm -rf '%s'", work_dir);
    if (system(command) != 0) th_fail(__FILE__, __LINE__, "cannot remove %s", work_dir);
}
