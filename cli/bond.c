/* bond: the command-line face of libbond. It loads a bond-graph file and runs the stages the
 * command asks for (check, equations, simulate, render), or prints the schema of the file
 * format.
 *
 * This is the only part of the toolkit that prints or exits. Diagnostics collected by the
 * library go to stderr as "file:line: error: message [stage]"; results go to stdout or to the
 * -o file. Exit status: 0 success, 1 bad input (the file, the model, a solver failure, an
 * unwritable output), 2 bad usage (unknown option, missing or malformed argument). */
#define _POSIX_C_SOURCE 200809L

#include <ctype.h>
#if defined(__GLIBC__) || defined(__linux__)
#include <malloc.h>
#endif
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "../render/plugin.h"
#include "bond.h"
#include "config.h" /* BG_PLUGIN_DIR, written by the Makefile */
#include "csv.h"

enum { EXIT_OK = 0, EXIT_INPUT = 1, EXIT_USAGE = 2 };
/* Returned by argument parsers after printing a help text: the command then exits 0. */
enum { HELP_SHOWN = -1 };

#if defined(__GNUC__)
#define PRINTF_LIKE(f, a) __attribute__((format(printf, f, a)))
#else
#define PRINTF_LIKE(f, a)
#endif

/* ---- Usage texts --------------------------------------------------------------------------- */

static const char main_usage[] =
    "Usage: bond COMMAND [OPTION]... [FILE]\n"
    "       bond --help | --version\n"
    "\n"
    "Checks, derives the equations of, simulates and draws bond graphs written in XML\n"
    "(the format: docs/format.md, or `bond schema`).\n"
    "\n"
    "Commands:\n"
    "  check FILE            assign causality; report states, derivative causality,\n"
    "                        algebraic loops and conflicts\n"
    "  equations FILE        print the state equations (--latex for LaTeX)\n"
    "  simulate FILE -t T    simulate from t = 0 to T and write CSV\n"
    "  render FILE           draw the bond graph through Graphviz (SVG, PNG, PDF or DOT)\n"
    "  schema                print the RELAX NG schema of the file format\n"
    "  help [COMMAND]        show this help, or the help of COMMAND\n"
    "\n"
    "FILE may be - for standard input. Run 'bond COMMAND --help' for a command's options.\n"
    "Exit status: 0 success, 1 bad input (file, model or solver failure), 2 bad usage.\n";

static const char check_usage[] =
    "Usage: bond check FILE [--timings]\n"
    "\n"
    "Loads FILE, assigns causality and builds the state equations. Prints the causality\n"
    "report (states, storage elements in derivative causality, algebraic loops, conflicts)\n"
    "on stdout and every diagnostic on stderr as \"file:line: error: message [stage]\".\n"
    "\n"
    "Options:\n"
    "      --timings   print each stage's wall time on stderr (\"timing STAGE SECONDS s\")\n"
    "  -h, --help      show this help\n"
    "\n"
    "Exit status: 0 when there is no error, 1 when there is one, 2 on bad usage.\n";

static const char equations_usage[] =
    "Usage: bond equations FILE [--latex] [--timings]\n"
    "\n"
    "Loads FILE, assigns causality and prints the state equations: one line per state\n"
    "derivative, then one per output.\n"
    "\n"
    "Options:\n"
    "      --latex     print LaTeX instead of plain text\n"
    "      --timings   print each stage's wall time on stderr (\"timing STAGE SECONDS s\")\n"
    "  -h, --help      show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input, 2 bad usage.\n";

static const char simulate_usage[] =
    "Usage: bond simulate FILE -t T [OPTION]...\n"
    "\n"
    "Simulates FILE from t = 0 to T with IDA (SUNDIALS) and writes CSV: a header of column\n"
    "names (t, the states, the signals and outputs, H), then one row per output time, each\n"
    "number with the fewest digits that read back as the same double (0.3, 1e-05). Rows are\n"
    "buffered and written out at least once a second and always at the end, whole rows only:\n"
    "a run that fails part way leaves a valid CSV up to the failure. A model of more than\n"
    "1000 columns writes only t, its signals and outputs (or its first 10 states) and H,\n"
    "unless --columns or --all-columns is given, and says what it left out.\n"
    "\n"
    "Options:\n"
    "  -t, --t-end T            end time (required, > 0)\n"
    "      --dt DT              output interval (> 0; default T/100)\n"
    "  -p, --param NAME=VALUE   set parameter NAME to the number VALUE (repeatable)\n"
    "      --init STATE=VALUE   set the initial value of state STATE (repeatable)\n"
    "      --rtol R             relative tolerance (> 0; default 1e-8)\n"
    "      --atol A             absolute tolerance (> 0; default 1e-10)\n"
    "      --linear-solver S    auto, dense or klu (default auto)\n"
    "  -o, --output FILE        write the CSV to FILE instead of stdout\n"
    "      --columns PATTERN,...  write only t and the columns matching the patterns\n"
    "                           (names or globs such as p_*, in the order given; repeatable)\n"
    "      --all-columns        write every column, however many\n"
    "  -q, --quiet              no progress line on stderr\n"
    "      --stats              print the solver's counters on stderr at the end\n"
    "      --timings            print each stage's wall time on stderr at the end, one line\n"
    "                           per stage: \"timing STAGE SECONDS s\", then the peak memory\n"
    "                           at the end of each: \"memory STAGE peak MIB MiB\"\n"
    "  -h, --help               show this help\n"
    "\n"
    "A progress line is shown when stderr is a terminal (and the CSV does not go to it).\n"
    "Exit status: 0 success, 1 bad input or solver failure, 2 bad usage.\n";

static const char render_usage[] =
    "Usage: bond render FILE [-o OUT] [-T svg|png|pdf|dot] [--no-causality] [--dpi DPI]\n"
    "\n"
    "Draws FILE through Graphviz (in-process) the way bond-graph papers do: elements as their\n"
    "text (\"I :: ½α1²\", \"MTF : −sin(φ)/β\", \"0\", or the element's label), bonds as half\n"
    "arrows at the end that receives power with the causal stroke of the automatic causality,\n"
    "modulations as dashed arrows, the instances of a composed graph as clusters. A graph that\n"
    "is not causal is drawn without strokes and its conflicts in red; its causality problems\n"
    "are printed as warnings.\n"
    "\n"
    "Options:\n"
    "  -o, --output FILE    write to FILE instead of standard output\n"
    "  -T, --format F       svg, png, pdf or dot (the graph given to Graphviz, before layout);\n"
    "                       default: from the extension of FILE (.svg .png .pdf .dot .gv),\n"
    "                       else svg\n"
    "      --no-causality   draw the bonds without causal strokes (no causality is run)\n"
    "      --dpi DPI        resolution of PNG output (> 0; default 96)\n"
    "  -h, --help           show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input or an output that cannot be written, 2 bad usage.\n";

static const char schema_usage[] =
    "Usage: bond schema\n"
    "\n"
    "Prints the RELAX NG schema that the loader validates bond-graph files against\n"
    "(docs/bondgraph.rng is a copy).\n"
    "\n"
    "Options:\n"
    "  -h, --help    show this help\n";

/* ---- Messages ------------------------------------------------------------------------------ */

static void message(const char *fmt, ...) PRINTF_LIKE(1, 2);
static int usage_error(const char *command, const char *fmt, ...) PRINTF_LIKE(2, 3);

static void message(const char *fmt, ...)
{
    va_list args;
    fputs("bond: ", stderr);
    va_start(args, fmt);
    vfprintf(stderr, fmt, args);
    va_end(args);
    fputc('\n', stderr);
}

/* Reports bad usage of a command and returns the usage exit status. */
static int usage_error(const char *command, const char *fmt, ...)
{
    va_list args;
    fprintf(stderr, "bond %s: ", command);
    va_start(args, fmt);
    vfprintf(stderr, fmt, args);
    va_end(args);
    fprintf(stderr, "\nTry 'bond %s --help'.\n", command);
    return EXIT_USAGE;
}

static void print_diags(const BgDiags *diags)
{
    char line[1024];
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        int length = bg_diag_format(diag, line, sizeof line);
        if (length < 0) continue;
        if ((size_t)length < sizeof line) {
            fprintf(stderr, "%s\n", line);
            continue;
        }
        char *long_line = malloc((size_t)length + 1);
        if (long_line) {
            bg_diag_format(diag, long_line, (size_t)length + 1);
            fprintf(stderr, "%s\n", long_line);
            free(long_line);
        } else {
            fprintf(stderr, "%s...\n", line);
        }
    }
}

/* Prints the diagnostics; when a stage failed without saying why, says so in general terms. */
static void print_failure(const BgDiags *diags, const char *file, const char *what)
{
    print_diags(diags);
    if (bg_diags_errors(diags) == 0) message("%s: %s failed", file, what);
}

/* Flushes stdout and reports a write error (a full disk, a closed pipe) as bad input. */
static int finish_stdout(int status)
{
    if (fflush(stdout) != 0 || ferror(stdout)) {
        message("cannot write standard output: %s", strerror(errno));
        return EXIT_INPUT;
    }
    return status;
}

/* ---- Stage timings and the end of the process ---------------------------------------------- */

static double now_seconds(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + (double)now.tv_nsec * 1e-9;
}

/* --timings: each stage's wall time, one line per stage reached, "timing STAGE SECONDS s",
 * then "timing total SECONDS s" (from the start of main). */
typedef enum {
    STAGE_LOAD,
    STAGE_CAUSALITY,
    STAGE_EQUATIONS,
    STAGE_COMPILE,
    STAGE_SIMULATE, /* the solver, without the time spent writing rows */
    STAGE_OUTPUT,   /* formatting and writing the results */
    STAGE_FREE,
    N_STAGES
} Stage;

static const char *const stage_names[N_STAGES] = {"load",     "causality", "equations", "compile",
                                                  "simulate", "output",    "free"};
static int timings_on;
static double stage_seconds[N_STAGES];
static char stage_reached[N_STAGES];

static long stage_peak_kib[N_STAGES];

/* The process's peak resident size so far (VmHWM), in KiB; 0 where /proc is not there. */
static long peak_rss_kib(void)
{
    FILE *status = fopen("/proc/self/status", "r");
    if (!status) return 0;
    char line[256];
    long kib = 0;
    while (fgets(line, sizeof line, status))
        if (strncmp(line, "VmHWM:", 6) == 0) {
            kib = strtol(line + 6, NULL, 10);
            break;
        }
    fclose(status);
    return kib;
}

static void timing_add(Stage stage, double seconds)
{
    stage_seconds[stage] += seconds;
    stage_reached[stage] = 1;
    if (timings_on) stage_peak_kib[stage] = peak_rss_kib();
}

/* Adds the time since started to stage; returns now, the start of the next stage. */
static double stage_done(Stage stage, double started)
{
    double now = now_seconds();
    timing_add(stage, now - started);
    return now;
}

static void print_timings(double main_started)
{
    if (!timings_on) return;
    for (int stage = 0; stage < N_STAGES; stage++)
        if (stage_reached[stage])
            fprintf(stderr, "timing %s %.6f s\n", stage_names[stage], stage_seconds[stage]);
    fprintf(stderr, "timing total %.6f s\n", now_seconds() - main_started);
    /* Peak memory at the end of each stage: which stage raised it. */
    for (int stage = 0; stage < N_STAGES; stage++)
        if (stage_reached[stage] && stage_peak_kib[stage] > 0)
            fprintf(stderr, "memory %s peak %.1f MiB\n", stage_names[stage],
                    (double)stage_peak_kib[stage] / 1024.0);
}

/* Whether the CLI frees its graph, system and model before it exits. It does not by default:
 * the exit frees them at once, while freeing 10^6 objects one by one takes seconds. It does
 * under the sanitizers and valgrind, and with BG_FREE_AT_EXIT=1, so that leak checkers see
 * every allocation freed. */
#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define BG_ALWAYS_FREE 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__)
#define BG_ALWAYS_FREE 1
#endif

/* Each stage frees its working arrays, but glibc keeps freed heap memory for the process;
 * handing it back between stages keeps a big model's peak to what the stages hold. */
static void release_free_memory(void)
{
#if defined(__GLIBC__)
    malloc_trim(0);
#endif
}

static int free_at_exit(void)
{
#ifdef BG_ALWAYS_FREE
    return 1;
#else
    const char *env = getenv("BG_FREE_AT_EXIT");
    if (env && *env && strcmp(env, "0") != 0) return 1;
    const char *preload = getenv("LD_PRELOAD"); /* valgrind preloads its vgpreload_*.so */
    return preload && strstr(preload, "vgpreload") != NULL;
#endif
}

/* ---- Option parsing ------------------------------------------------------------------------ */

typedef struct {
    int key;         /* returned by next_option */
    char short_name; /* 0 if none */
    const char *long_name;
    int takes_value;
} OptionSpec;

typedef struct {
    const char *command;
    int argc;
    char **argv;
    int next;          /* index of the next argument */
    int operands_only; /* after "--" */
} Parser;

enum { OPT_END = -1, OPT_OPERAND = 0, OPT_BAD = -2 };

/* Returns the key of the next option (its value in *value when it takes one), OPT_OPERAND
 * with the operand in *value, OPT_END after the last argument, or OPT_BAD after printing a
 * usage error. Long options take "--name VALUE" or "--name=VALUE"; short ones "-x VALUE" or
 * "-xVALUE". */
static int next_option(Parser *parser, const OptionSpec *specs, const char **value)
{
    *value = NULL;
    if (parser->next >= parser->argc) return OPT_END;
    const char *arg = parser->argv[parser->next++];
    if (parser->operands_only || arg[0] != '-' || arg[1] == '\0') {
        *value = arg;
        return OPT_OPERAND;
    }
    if (strcmp(arg, "--") == 0) {
        parser->operands_only = 1;
        return next_option(parser, specs, value);
    }

    const OptionSpec *spec = NULL;
    const char *inline_value = NULL;
    if (arg[1] == '-') {
        const char *name = arg + 2;
        size_t length = strcspn(name, "=");
        for (const OptionSpec *s = specs; s->key; s++)
            if (s->long_name && strlen(s->long_name) == length &&
                strncmp(s->long_name, name, length) == 0)
                spec = s;
        if (spec && name[length] == '=') {
            if (!spec->takes_value) {
                usage_error(parser->command, "option '--%s' takes no value", spec->long_name);
                return OPT_BAD;
            }
            inline_value = name + length + 1;
        }
    } else {
        for (const OptionSpec *s = specs; s->key; s++)
            if (s->short_name && s->short_name == arg[1]) spec = s;
        if (spec && arg[2] != '\0') {
            if (!spec->takes_value)
                spec = NULL; /* "-qx": not an option we know */
            else
                inline_value = arg + 2;
        }
    }
    if (!spec) {
        usage_error(parser->command, "unknown option '%s'", arg);
        return OPT_BAD;
    }
    if (spec->takes_value) {
        if (!inline_value) {
            if (parser->next >= parser->argc) {
                usage_error(parser->command, "option '%s' needs a value", arg);
                return OPT_BAD;
            }
            inline_value = parser->argv[parser->next++];
        }
        *value = inline_value;
    }
    return spec->key;
}

/* Parses a whole, finite number (no leading blanks, nothing after it). 0 or -1. */
static int parse_number(const char *text, double *number)
{
    if (!*text || isspace((unsigned char)*text)) return -1;
    char *end;
    errno = 0;
    double parsed = strtod(text, &end);
    if (*end != '\0' || !isfinite(parsed)) return -1;
    *number = parsed;
    return 0;
}

/* A number option that must be > 0. Returns 0, or the usage exit status after the message. */
static int parse_positive(const char *command, const char *option, const char *text, double *number)
{
    if (parse_number(text, number) < 0)
        return usage_error(command, "%s: '%s' is not a number", option, text);
    if (!(*number > 0)) return usage_error(command, "%s: '%s' must be > 0", option, text);
    return 0;
}

/* NAME=VALUE overrides, with their names copied. */
typedef struct {
    BgSetting *items;
    int count;
} Settings;

static void settings_free(Settings *settings)
{
    for (int i = 0; i < settings->count; i++) free((char *)settings->items[i].name);
    free(settings->items);
    settings->items = NULL;
    settings->count = 0;
}

/* Adds "NAME=VALUE" (items has room: the caller sized it by the argument count). Returns 0,
 * EXIT_USAGE after a usage message, or EXIT_INPUT when out of memory. */
static int settings_add(Settings *settings, const char *command, const char *option,
                        const char *text)
{
    const char *equals = strchr(text, '=');
    if (!equals || equals == text)
        return usage_error(command, "%s: expected NAME=VALUE, got '%s'", option, text);
    double value;
    if (parse_number(equals + 1, &value) < 0)
        return usage_error(command, "%s: '%s' is not a number in '%s'", option, equals + 1, text);
    size_t length = (size_t)(equals - text);
    char *name = malloc(length + 1);
    if (!name) {
        message("out of memory");
        return EXIT_INPUT;
    }
    memcpy(name, text, length);
    name[length] = '\0';
    settings->items[settings->count].name = name;
    settings->items[settings->count].value = value;
    settings->count++;
    return 0;
}

/* ---- Loading ------------------------------------------------------------------------------- */

/* Loads path, or standard input when path is "-". NULL with the reasons in diags (or printed,
 * for a failure to read standard input). */
static BgGraph *load_graph(const char *path, BgDiags *diags)
{
    if (strcmp(path, "-") != 0) return bg_graph_load(path, diags);

    size_t length = 0, capacity = 65536;
    char *text = malloc(capacity);
    while (text) {
        length += fread(text + length, 1, capacity - length, stdin);
        if (length < capacity) break;
        char *grown = capacity <= SIZE_MAX / 2 ? realloc(text, capacity * 2) : NULL;
        if (!grown) {
            free(text);
            text = NULL;
            break;
        }
        text = grown;
        capacity *= 2;
    }
    if (!text || ferror(stdin)) {
        message(text ? "cannot read standard input: %s" : "out of memory", strerror(errno));
        free(text);
        return NULL;
    }
    BgGraph *graph = bg_graph_load_memory(text, length, "<stdin>", diags);
    free(text);
    return graph;
}

static const char *display_name(const char *path)
{
    return strcmp(path, "-") == 0 ? "<stdin>" : path;
}

/* Parses the arguments of a command that takes FILE and flags only. Returns 0 with *path
 * set, HELP_SHOWN, or an exit status. */
static int parse_file_command(int argc, char **argv, const char *usage, const OptionSpec *specs,
                              int *latex, const char **path)
{
    Parser parser = {argv[0], argc, argv, 1, 0};
    const char *value;
    int key;
    *path = NULL;
    while ((key = next_option(&parser, specs, &value)) != OPT_END) {
        switch (key) {
        case OPT_BAD: return EXIT_USAGE;
        case 'h': fputs(usage, stdout); return finish_stdout(EXIT_OK) ? EXIT_INPUT : HELP_SHOWN;
        case 'L':
            if (latex) *latex = 1;
            break;
        case 'M': timings_on = 1; break;
        case OPT_OPERAND:
            if (*path) return usage_error(argv[0], "unexpected argument '%s'", value);
            *path = value;
            break;
        }
    }
    if (!*path) return usage_error(argv[0], "missing FILE");
    return 0;
}

/* ---- check --------------------------------------------------------------------------------- */

static int cmd_check(int argc, char **argv)
{
    static const OptionSpec specs[] = {
        {'h', 'h', "help", 0}, {'M', 0, "timings", 0}, {0, 0, NULL, 0}};
    const char *path;
    int status = parse_file_command(argc, argv, check_usage, specs, NULL, &path);
    if (status) return status == HELP_SHOWN ? EXIT_OK : status;

    BgDiags *diags = bg_diags_new();
    if (!diags) {
        message("out of memory");
        return EXIT_INPUT;
    }
    int failed = 1;
    BgSystem *system = NULL;
    double start = now_seconds();
    BgGraph *graph = load_graph(path, diags);
    start = stage_done(STAGE_LOAD, start);
    if (graph) {
        BgStatus causality = bg_graph_assign_causality(graph, diags);
        start = stage_done(STAGE_CAUSALITY, start);
        char *report = bg_graph_causality_report(graph);
        if (report) {
            fputs(report, stdout);
            if (*report && report[strlen(report) - 1] != '\n') fputc('\n', stdout);
            bg_free(report);
        } else {
            message("out of memory");
        }
        start = stage_done(STAGE_OUTPUT, start);
        /* With causal problems the equations cannot be built: asking would only repeat them. */
        if (causality == BG_OK) {
            system = bg_system_build(graph, diags);
            failed = !system || !report;
            start = stage_done(STAGE_EQUATIONS, start);
        }
    }
    if (failed)
        print_failure(diags, display_name(path), "check");
    else
        print_diags(diags);
    if (bg_diags_errors(diags) > 0) failed = 1;
    status = finish_stdout(failed ? EXIT_INPUT : EXIT_OK);
    start = stage_done(STAGE_OUTPUT, start);
    if (free_at_exit()) {
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    stage_done(STAGE_FREE, start);
    return status;
}

/* ---- equations ----------------------------------------------------------------------------- */

static int cmd_equations(int argc, char **argv)
{
    static const OptionSpec specs[] = {
        {'h', 'h', "help", 0}, {'L', 0, "latex", 0}, {'M', 0, "timings", 0}, {0, 0, NULL, 0}};
    const char *path;
    int latex = 0;
    int status = parse_file_command(argc, argv, equations_usage, specs, &latex, &path);
    if (status) return status == HELP_SHOWN ? EXIT_OK : status;

    BgDiags *diags = bg_diags_new();
    if (!diags) {
        message("out of memory");
        return EXIT_INPUT;
    }
    int failed = 1;
    BgSystem *system = NULL;
    double start = now_seconds();
    BgGraph *graph = load_graph(path, diags);
    start = stage_done(STAGE_LOAD, start);
    if (graph) {
        bg_graph_assign_causality(graph, diags);
        start = stage_done(STAGE_CAUSALITY, start);
        system = bg_system_build(graph, diags);
        start = stage_done(STAGE_EQUATIONS, start);
    }
    if (system) {
        char *text = bg_system_print(system, latex);
        if (text) {
            fputs(text, stdout);
            if (*text && text[strlen(text) - 1] != '\n') fputc('\n', stdout);
            bg_free(text);
            failed = 0;
        } else {
            message("out of memory");
        }
    }
    if (failed)
        print_failure(diags, display_name(path), "equations");
    else
        print_diags(diags);
    if (bg_diags_errors(diags) > 0) failed = 1;
    status = finish_stdout(failed ? EXIT_INPUT : EXIT_OK);
    start = stage_done(STAGE_OUTPUT, start);
    if (free_at_exit()) {
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    stage_done(STAGE_FREE, start);
    return status;
}

/* ---- simulate ------------------------------------------------------------------------------ */

/* What the row and progress callbacks of one run share. */
typedef struct {
    CsvWriter writer;
    const int *columns; /* the chosen columns of a row, n_chosen of them */
    int n_chosen;
    const char *out_name; /* for messages */
    int show_progress;
    struct timespec last_progress;
    int progress_width;    /* characters of the progress line now on screen; 0 if none */
    double output_seconds; /* spent in write_row */
} RunOutput;

static int write_row(void *user, const double *row, int n_columns)
{
    RunOutput *run = user;
    (void)n_columns;
    double start = now_seconds();
    int failed = csv_writer_row(&run->writer, row, run->columns, run->n_chosen) < 0;
    run->output_seconds += now_seconds() - start;
    return failed;
}

static double seconds_between(const struct timespec *from, const struct timespec *to)
{
    return (double)(to->tv_sec - from->tv_sec) + (double)(to->tv_nsec - from->tv_nsec) * 1e-9;
}

static void show_progress(void *user, double t, double t_end)
{
    RunOutput *run = user;
    if (!run->show_progress) return;
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    if (seconds_between(&run->last_progress, &now) < 0.1) return; /* at most ~10 a second */
    run->last_progress = now;
    char text[96];
    int width = snprintf(text, sizeof text, "t = %.6g / %g", t, t_end);
    if (width < 0) return;
    if (width >= (int)sizeof text) width = (int)sizeof text - 1;
    int pad = run->progress_width > width ? run->progress_width - width : 0;
    fprintf(stderr, "\r%s%*s", text, pad, "");
    run->progress_width = width + pad;
}

static void clear_progress(RunOutput *run)
{
    if (run->progress_width > 0) fprintf(stderr, "\r%*s\r", run->progress_width, "");
    run->progress_width = 0;
}

static void print_stats(const BgSimStats *stats)
{
    fprintf(stderr,
            "t reached             %.17g\n"
            "rows                  %ld\n"
            "steps                 %ld\n"
            "residual evaluations  %ld\n"
            "Jacobian evaluations  %ld\n"
            "error test failures   %ld\n"
            "convergence failures  %ld\n",
            stats->t_reached, stats->rows, stats->steps, stats->residual_evals,
            stats->jacobian_evals, stats->error_test_failures, stats->convergence_failures);
}

typedef struct {
    const char *path;
    const char *output; /* NULL: stdout */
    BgSimOptions options;
    int have_t_end, quiet, stats, all_columns;
    Settings params, inits;
    const char **column_patterns; /* the values of --columns, n_column_patterns of them */
    int n_column_patterns;
} SimulateArgs;

enum {
    KEY_DT = 1000,
    KEY_INIT,
    KEY_RTOL,
    KEY_ATOL,
    KEY_LINSOL,
    KEY_STATS,
    KEY_COLUMNS,
    KEY_ALL_COLUMNS,
    KEY_TIMINGS
};

/* Returns 0, HELP_SHOWN, or an exit status. */
static int parse_simulate(int argc, char **argv, SimulateArgs *args)
{
    static const OptionSpec specs[] = {
        {'t', 't', "t-end", 1},
        {KEY_DT, 0, "dt", 1},
        {'p', 'p', "param", 1},
        {KEY_INIT, 0, "init", 1},
        {KEY_RTOL, 0, "rtol", 1},
        {KEY_ATOL, 0, "atol", 1},
        {KEY_LINSOL, 0, "linear-solver", 1},
        {'o', 'o', "output", 1},
        {KEY_COLUMNS, 0, "columns", 1},
        {KEY_ALL_COLUMNS, 0, "all-columns", 0},
        {'q', 'q', "quiet", 0},
        {KEY_STATS, 0, "stats", 0},
        {KEY_TIMINGS, 0, "timings", 0},
        {'h', 'h', "help", 0},
        {0, 0, NULL, 0},
    };
    const char *command = argv[0];
    Parser parser = {command, argc, argv, 1, 0};
    const char *value;
    int key, status = 0;
    while (status == 0 && (key = next_option(&parser, specs, &value)) != OPT_END) {
        switch (key) {
        case OPT_BAD: return EXIT_USAGE;
        case 'h':
            fputs(simulate_usage, stdout);
            return finish_stdout(EXIT_OK) ? EXIT_INPUT : HELP_SHOWN;
        case OPT_OPERAND:
            if (args->path) return usage_error(command, "unexpected argument '%s'", value);
            args->path = value;
            break;
        case 't':
            status = parse_positive(command, "-t", value, &args->options.t_end);
            args->have_t_end = 1;
            break;
        case KEY_DT: status = parse_positive(command, "--dt", value, &args->options.dt); break;
        case KEY_RTOL:
            status = parse_positive(command, "--rtol", value, &args->options.rtol);
            break;
        case KEY_ATOL:
            status = parse_positive(command, "--atol", value, &args->options.atol);
            break;
        case KEY_LINSOL:
            if (strcmp(value, "auto") == 0)
                args->options.linear_solver = BG_LINSOL_AUTO;
            else if (strcmp(value, "dense") == 0)
                args->options.linear_solver = BG_LINSOL_DENSE;
            else if (strcmp(value, "klu") == 0)
                args->options.linear_solver = BG_LINSOL_KLU;
            else
                status =
                    usage_error(command, "--linear-solver: '%s' is not auto, dense or klu", value);
            break;
        case 'p': status = settings_add(&args->params, command, "-p", value); break;
        case KEY_INIT: status = settings_add(&args->inits, command, "--init", value); break;
        case 'o': args->output = value; break;
        case KEY_COLUMNS: args->column_patterns[args->n_column_patterns++] = value; break;
        case KEY_ALL_COLUMNS: args->all_columns = 1; break;
        case 'q': args->quiet = 1; break;
        case KEY_STATS: args->stats = 1; break;
        case KEY_TIMINGS: timings_on = 1; break;
        }
    }
    if (status) return status;
    if (!args->path) return usage_error(command, "missing FILE");
    if (!args->have_t_end) return usage_error(command, "missing -t T (the end time)");
    if (args->output && !*args->output) return usage_error(command, "-o: empty file name");
    if (args->all_columns && args->n_column_patterns)
        return usage_error(command, "--columns and --all-columns exclude each other");
    return 0;
}

/* Chooses the columns (n_columns entries of room in columns). Returns 0 or an exit status
 * after the message. */
static int choose_columns(const BgModel *model, const SimulateArgs *args, int *columns,
                          int *n_chosen)
{
    int n_columns = bg_model_n_columns(model);
    const char **names = malloc((size_t)n_columns * sizeof *names);
    if (!names) {
        message("out of memory");
        return EXIT_INPUT;
    }
    for (int i = 0; i < n_columns; i++) names[i] = bg_model_column_name(model, i);
    CsvColumns all = {names, n_columns, bg_model_n_states(model)};
    int status = 0;
    if (args->n_column_patterns) {
        char bad[256];
        int result = csv_choose_columns(&all, args->column_patterns, args->n_column_patterns,
                                        columns, n_chosen, bad, sizeof bad);
        if (result == -2) {
            message("out of memory");
            status = EXIT_INPUT;
        } else if (result < 0) {
            status = usage_error("simulate",
                                 *bad ? "--columns: '%s' matches no column of %s"
                                      : "--columns: an empty pattern%s (in %s)",
                                 bad, display_name(args->path));
        }
    } else if (args->all_columns) {
        for (int i = 0; i < n_columns; i++) columns[i] = i;
        *n_chosen = n_columns;
    } else {
        csv_default_columns(&all, columns, n_chosen);
        if (*n_chosen < n_columns) {
            int n_states = all.n_states, n_signals = n_columns - 2 - n_states;
            int states_kept = n_signals > 0 ? 0 : *n_chosen - 2;
            message("%s: %d columns (more than %d): writing t, %s and H only; %d states and %d "
                    "signals and outputs left out (--all-columns writes every column, "
                    "--columns PATTERN,... chooses them)",
                    display_name(args->path), n_columns, CSV_LARGE_MODEL,
                    n_signals > 0 ? "the signals and outputs" : "the first states",
                    n_states - states_kept, n_signals - (n_signals > 0 ? *n_chosen - 2 : 0));
        }
    }
    free(names);
    return status;
}

/* Writes the header and runs the simulation into the file descriptor out. Returns the exit
 * status. */
static int run_simulation(const BgModel *model, SimulateArgs *args, int out, const int *columns,
                          int n_chosen, BgDiags *diags)
{
    RunOutput run;
    memset(&run, 0, sizeof run);
    run.columns = columns;
    run.n_chosen = n_chosen;
    run.out_name = args->output ? args->output : "standard output";
    /* A progress line on the terminal the CSV is written to would garble it. */
    run.show_progress =
        !args->quiet && isatty(STDERR_FILENO) && (args->output || !isatty(STDOUT_FILENO));
    clock_gettime(CLOCK_MONOTONIC, &run.last_progress);
    if (csv_writer_init(&run.writer, out) < 0) {
        message("out of memory");
        return EXIT_INPUT;
    }

    double start = now_seconds();
    int n_columns = bg_model_n_columns(model);
    const char **names = malloc((size_t)n_columns * sizeof *names);
    if (names) {
        for (int i = 0; i < n_columns; i++) names[i] = bg_model_column_name(model, i);
        csv_writer_header(&run.writer, names, columns, n_chosen);
        free(names);
    } else {
        run.writer.write_errno = ENOMEM;
    }
    run.output_seconds = now_seconds() - start;

    BgSimStats stats;
    memset(&stats, 0, sizeof stats);
    BgStatus result = BG_ERR_IO;
    if (!run.writer.write_errno) {
        BgSimOptions options = args->options;
        options.on_row = write_row;
        options.on_progress = show_progress;
        options.user = &run;
        double output_before = run.output_seconds;
        start = now_seconds();
        result = bg_simulate(model, &options, &stats, diags);
        timing_add(STAGE_SIMULATE, now_seconds() - start - (run.output_seconds - output_before));
    }
    /* Whatever happened, the rows so far go out: the buffer holds whole rows only. */
    start = now_seconds();
    csv_writer_flush(&run.writer);
    run.output_seconds += now_seconds() - start;
    timing_add(STAGE_OUTPUT, run.output_seconds);
    clear_progress(&run);

    int write_errno = run.writer.write_errno;
    csv_writer_free(&run.writer);
    if (write_errno) message("cannot write %s: %s", run.out_name, strerror(write_errno));
    print_diags(diags);
    if (result != BG_OK && !write_errno && bg_diags_errors(diags) == 0)
        message("%s: simulation failed: %s", display_name(args->path), bg_status_message(result));
    if (args->stats) print_stats(&stats);
    int succeeded = result == BG_OK && !write_errno && bg_diags_errors(diags) == 0;
    return succeeded ? EXIT_OK : EXIT_INPUT;
}

static int cmd_simulate(int argc, char **argv)
{
    SimulateArgs args;
    memset(&args, 0, sizeof args);
    bg_sim_options_init(&args.options);
    /* Every -p, --init and --columns takes two arguments or one: argc bounds their number. */
    args.params.items = calloc((size_t)argc, sizeof *args.params.items);
    args.inits.items = calloc((size_t)argc, sizeof *args.inits.items);
    args.column_patterns = calloc((size_t)argc, sizeof *args.column_patterns);
    int *columns = NULL;
    int status = EXIT_INPUT;
    if (!args.params.items || !args.inits.items || !args.column_patterns) {
        message("out of memory");
        goto done;
    }
    status = parse_simulate(argc, argv, &args);
    if (status) {
        if (status == HELP_SHOWN) status = EXIT_OK;
        goto done;
    }

    status = EXIT_INPUT;
    BgGraph *graph = NULL;
    BgSystem *system = NULL;
    BgModel *model = NULL;
    BgDiags *diags = bg_diags_new();
    if (!diags) {
        message("out of memory");
        goto free_model;
    }
    double start = now_seconds();
    graph = load_graph(args.path, diags);
    start = stage_done(STAGE_LOAD, start);
    if (graph) {
        bg_graph_assign_causality(graph, diags);
        start = stage_done(STAGE_CAUSALITY, start);
        system = bg_system_build(graph, diags);
        start = stage_done(STAGE_EQUATIONS, start);
    }
    if (system) {
        release_free_memory();
        model = bg_model_compile(system, args.params.items, args.params.count, args.inits.items,
                                 args.inits.count, diags);
        /* The model keeps what the run needs: the equations and the graph go before the
         * solver takes its memory, which then comes from theirs. */
        bg_system_free(system);
        bg_graph_free(graph);
        system = NULL;
        graph = NULL;
        release_free_memory();
        stage_done(STAGE_COMPILE, start);
    }
    if (!model) {
        print_failure(diags, display_name(args.path), "loading the model");
        goto free_model;
    }

    columns = malloc((size_t)bg_model_n_columns(model) * sizeof *columns);
    int n_chosen = 0;
    if (!columns) {
        message("out of memory");
        goto free_model;
    }
    status = choose_columns(model, &args, columns, &n_chosen);
    if (status) goto free_model;

    /* Written in place, not through a temporary file: a run that fails part way leaves the
     * rows it reached. */
    status = EXIT_INPUT;
    int out = args.output ? open(args.output, O_WRONLY | O_CREAT | O_TRUNC, 0666) : STDOUT_FILENO;
    if (out < 0) {
        message("cannot write %s: %s", args.output, strerror(errno));
        goto free_model;
    }
    status = run_simulation(model, &args, out, columns, n_chosen, diags);
    if (out != STDOUT_FILENO && close(out) != 0 && status == EXIT_OK) {
        message("cannot write %s: %s", args.output, strerror(errno));
        status = EXIT_INPUT;
    }

free_model:
    start = now_seconds();
    if (free_at_exit()) {
        bg_model_free(model);
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    stage_done(STAGE_FREE, start);
done:
    free(columns);
    free(args.column_patterns);
    settings_free(&args.params);
    settings_free(&args.inits);
    return status;
}

/* ---- render -------------------------------------------------------------------------------- */

/* The format named by -T, or by the extension of the output file; -1 if none. */
static int render_format_named(const char *name)
{
    static const struct {
        const char *name;
        BgRenderFormat format;
    } names[] = {{"svg", BG_RENDER_SVG},
                 {"png", BG_RENDER_PNG},
                 {"pdf", BG_RENDER_PDF},
                 {"dot", BG_RENDER_DOT},
                 {"gv", BG_RENDER_DOT}};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (strcmp(names[i].name, name) == 0) return (int)names[i].format;
    return -1;
}

/* The render stage lives in a plugin (render/plugin.h), so that the other commands do not
 * load Graphviz: next to this program (the build tree), else in the installed
 * BG_PLUGIN_DIR. NULL after a message when neither loads. Never closed: Graphviz keeps a
 * context for the process. */
static const BgRenderPlugin *load_render_plugin(void)
{
    char path[4096 + sizeof BG_RENDER_PLUGIN_FILE];
    void *handle = NULL;
    char error[1024] = "";
    ssize_t length = readlink("/proc/self/exe", path, 4096);
    if (length > 0 && length < 4096) {
        path[length] = '\0';
        char *slash = strrchr(path, '/');
        if (slash) {
            strcpy(slash + 1, BG_RENDER_PLUGIN_FILE);
            if (access(path, F_OK) == 0) {
                handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
                if (!handle) snprintf(error, sizeof error, "%s", dlerror());
            }
        }
    }
    if (!handle) {
        handle = dlopen(BG_PLUGIN_DIR "/" BG_RENDER_PLUGIN_FILE, RTLD_NOW | RTLD_LOCAL);
        if (!handle && !*error) snprintf(error, sizeof error, "%s", dlerror());
    }
    if (!handle) {
        message("cannot load the renderer: %s", error);
        return NULL;
    }
    const BgRenderPlugin *plugin = dlsym(handle, BG_RENDER_PLUGIN_SYMBOL);
    if (!plugin || !plugin->version || strcmp(plugin->version, BG_VERSION) != 0) {
        message("cannot load the renderer: %s is not the plugin of libbond %s",
                BG_RENDER_PLUGIN_FILE, BG_VERSION);
        return NULL;
    }
    return plugin;
}

enum { KEY_NO_CAUSALITY = 2000, KEY_DPI };

static int cmd_render(int argc, char **argv)
{
    static const OptionSpec specs[] = {
        {'o', 'o', "output", 1}, {'T', 'T', "format", 1}, {KEY_NO_CAUSALITY, 0, "no-causality", 0},
        {KEY_DPI, 0, "dpi", 1},  {'h', 'h', "help", 0},   {0, 0, NULL, 0},
    };
    const char *command = argv[0];
    Parser parser = {command, argc, argv, 1, 0};
    const char *value, *path = NULL, *output = NULL;
    int key, format = -1, status = 0, no_causality = 0;
    double dpi = 0;
    while (status == 0 && (key = next_option(&parser, specs, &value)) != OPT_END) {
        switch (key) {
        case OPT_BAD: return EXIT_USAGE;
        case 'h': fputs(render_usage, stdout); return finish_stdout(EXIT_OK);
        case OPT_OPERAND:
            if (path) return usage_error(command, "unexpected argument '%s'", value);
            path = value;
            break;
        case 'o': output = value; break;
        case 'T':
            format = render_format_named(value);
            if (format < 0)
                return usage_error(command, "-T: '%s' is not svg, png, pdf or dot", value);
            break;
        case KEY_NO_CAUSALITY: no_causality = 1; break;
        case KEY_DPI: status = parse_positive(command, "--dpi", value, &dpi); break;
        }
    }
    if (status) return status;
    if (!path) return usage_error(command, "missing FILE");
    if (output && !*output) return usage_error(command, "-o: empty file name");
    if (format < 0 && output) {
        const char *extension = strrchr(output, '.');
        if (extension && !strchr(extension, '/')) format = render_format_named(extension + 1);
    }

    const BgRenderPlugin *plugin = load_render_plugin();
    if (!plugin) return EXIT_INPUT;
    BgRenderOptions options;
    plugin->options_init(&options);
    options.format = format < 0 ? BG_RENDER_SVG : (BgRenderFormat)format;
    if (no_causality) options.show_causality = 0;
    if (dpi > 0) options.dpi = dpi;

    BgDiags *diags = bg_diags_new();
    if (!diags) {
        message("out of memory");
        return EXIT_INPUT;
    }
    status = EXIT_INPUT;
    BgGraph *graph = load_graph(path, diags);
    if (graph && output) {
        if (plugin->render_file(graph, &options, output, diags) == BG_OK) status = EXIT_OK;
    } else if (graph) {
        char *data;
        size_t length;
        if (plugin->render_memory(graph, &options, &data, &length, diags) == BG_OK) {
            if (fwrite(data, 1, length, stdout) == length) status = EXIT_OK;
            bg_free(data);
            status = finish_stdout(status);
        }
    }
    if (status == EXIT_OK)
        print_diags(diags);
    else
        print_failure(diags, display_name(path), "render");
    if (free_at_exit()) {
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    return status;
}

/* ---- schema -------------------------------------------------------------------------------- */

static int cmd_schema(int argc, char **argv)
{
    static const OptionSpec specs[] = {{'h', 'h', "help", 0}, {0, 0, NULL, 0}};
    Parser parser = {argv[0], argc, argv, 1, 0};
    const char *value;
    int key;
    while ((key = next_option(&parser, specs, &value)) != OPT_END) {
        if (key == OPT_BAD) return EXIT_USAGE;
        if (key == 'h') {
            fputs(schema_usage, stdout);
            return finish_stdout(EXIT_OK);
        }
        return usage_error(argv[0], "unexpected argument '%s'", value);
    }
    char *schema = bg_schema_text();
    if (!schema) {
        message("out of memory");
        return EXIT_INPUT;
    }
    fputs(schema, stdout);
    bg_free(schema);
    return finish_stdout(EXIT_OK);
}

/* ---- main ---------------------------------------------------------------------------------- */

typedef struct {
    const char *name;
    const char *usage;
    int (*run)(int argc, char **argv); /* argv[0] is the command's name */
} Command;

static const Command commands[] = {
    {"check", check_usage, cmd_check},          {"equations", equations_usage, cmd_equations},
    {"simulate", simulate_usage, cmd_simulate}, {"render", render_usage, cmd_render},
    {"schema", schema_usage, cmd_schema},
};

static const Command *find_command(const char *name)
{
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        if (strcmp(commands[i].name, name) == 0) return &commands[i];
    return NULL;
}

int main(int argc, char **argv)
{
    double main_started = now_seconds();
    if (argc < 2) {
        fputs(main_usage, stderr);
        return EXIT_USAGE;
    }
    const char *first = argv[1];
    if (strcmp(first, "--help") == 0 || strcmp(first, "-h") == 0) {
        fputs(main_usage, stdout);
        return finish_stdout(EXIT_OK);
    }
    if (strcmp(first, "--version") == 0 || strcmp(first, "-V") == 0) {
        printf("bond (libbond) %s\n", BG_VERSION);
        return finish_stdout(EXIT_OK);
    }
    if (strcmp(first, "help") == 0) {
        if (argc < 3) {
            fputs(main_usage, stdout);
            return finish_stdout(EXIT_OK);
        }
        const Command *command = find_command(argv[2]);
        if (!command) {
            message("unknown command '%s'\nTry 'bond --help'.", argv[2]);
            return EXIT_USAGE;
        }
        fputs(command->usage, stdout);
        return finish_stdout(EXIT_OK);
    }
    const Command *command = find_command(first);
    if (!command) {
        message(first[0] == '-' ? "unknown option '%s'\nTry 'bond --help'."
                                : "unknown command '%s'\nTry 'bond --help'.",
                first);
        return EXIT_USAGE;
    }
    int status = command->run(argc - 1, argv + 1);
    print_timings(main_started);
    return status;
}
