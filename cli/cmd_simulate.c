/* bond simulate FILE -t T: compiles the model with the numbers of -p and --init, runs IDA and
 * writes the rows as CSV, with a progress line, --stats and --timings on stderr. */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "cli.h"
#include "csv.h"

const char cmd_simulate_usage[] =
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
 * CLI_EXIT_USAGE after a usage message, or CLI_EXIT_INPUT when out of memory. */
static int settings_add(Settings *settings, const char *command, const char *option,
                        const char *text)
{
    const char *equals = strchr(text, '=');
    if (!equals || equals == text)
        return cli_usage_error(command, "%s: expected NAME=VALUE, got '%s'", option, text);
    double value;
    if (cli_parse_number(equals + 1, &value) < 0)
        return cli_usage_error(command, "%s: '%s' is not a number in '%s'", option, equals + 1,
                               text);
    size_t length = (size_t)(equals - text);
    char *name = malloc(length + 1);
    if (!name) {
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }
    memcpy(name, text, length);
    name[length] = '\0';
    settings->items[settings->count].name = name;
    settings->items[settings->count].value = value;
    settings->count++;
    return 0;
}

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
    double start = cli_now_seconds();
    int failed = csv_writer_row(&run->writer, row, run->columns, run->n_chosen) < 0;
    run->output_seconds += cli_now_seconds() - start;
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

/* Returns 0, CLI_HELP_SHOWN, or an exit status. */
static int parse_simulate(int argc, char **argv, SimulateArgs *args)
{
    static const CliOption specs[] = {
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
    CliParser parser = {command, argc, argv, 1, 0};
    const char *value;
    int key, status = 0;
    while (status == 0 && (key = cli_next_option(&parser, specs, &value)) != CLI_OPT_END) {
        switch (key) {
        case CLI_OPT_BAD: return CLI_EXIT_USAGE;
        case 'h':
            fputs(cmd_simulate_usage, stdout);
            return cli_finish_stdout(CLI_EXIT_OK) ? CLI_EXIT_INPUT : CLI_HELP_SHOWN;
        case CLI_OPT_OPERAND:
            if (args->path) return cli_usage_error(command, "unexpected argument '%s'", value);
            args->path = value;
            break;
        case 't':
            status = cli_parse_positive(command, "-t", value, &args->options.t_end);
            args->have_t_end = 1;
            break;
        case KEY_DT: status = cli_parse_positive(command, "--dt", value, &args->options.dt); break;
        case KEY_RTOL:
            status = cli_parse_positive(command, "--rtol", value, &args->options.rtol);
            break;
        case KEY_ATOL:
            status = cli_parse_positive(command, "--atol", value, &args->options.atol);
            break;
        case KEY_LINSOL:
            if (strcmp(value, "auto") == 0)
                args->options.linear_solver = BG_LINSOL_AUTO;
            else if (strcmp(value, "dense") == 0)
                args->options.linear_solver = BG_LINSOL_DENSE;
            else if (strcmp(value, "klu") == 0)
                args->options.linear_solver = BG_LINSOL_KLU;
            else
                status = cli_usage_error(command, "--linear-solver: '%s' is not auto, dense or klu",
                                         value);
            break;
        case 'p': status = settings_add(&args->params, command, "-p", value); break;
        case KEY_INIT: status = settings_add(&args->inits, command, "--init", value); break;
        case 'o': args->output = value; break;
        case KEY_COLUMNS: args->column_patterns[args->n_column_patterns++] = value; break;
        case KEY_ALL_COLUMNS: args->all_columns = 1; break;
        case 'q': args->quiet = 1; break;
        case KEY_STATS: args->stats = 1; break;
        case KEY_TIMINGS: cli_timings_enable(); break;
        }
    }
    if (status) return status;
    if (!args->path) return cli_usage_error(command, "missing FILE");
    if (!args->have_t_end) return cli_usage_error(command, "missing -t T (the end time)");
    if (args->output && !*args->output) return cli_usage_error(command, "-o: empty file name");
    if (args->all_columns && args->n_column_patterns)
        return cli_usage_error(command, "--columns and --all-columns exclude each other");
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
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }
    for (int i = 0; i < n_columns; i++) names[i] = bg_model_column_name(model, i);
    CsvColumns all = {names, n_columns, bg_model_n_states(model)};
    int status = 0;
    if (args->n_column_patterns) {
        char bad[256];
        int result = csv_choose_columns(&all, args->column_patterns, args->n_column_patterns,
                                        columns, n_chosen, bad, sizeof bad);
        if (result == -2) {
            cli_message("out of memory");
            status = CLI_EXIT_INPUT;
        } else if (result < 0) {
            status = cli_usage_error("simulate",
                                     *bad ? "--columns: '%s' matches no column of %s"
                                          : "--columns: an empty pattern%s (in %s)",
                                     bad, cli_display_name(args->path));
        }
    } else if (args->all_columns) {
        for (int i = 0; i < n_columns; i++) columns[i] = i;
        *n_chosen = n_columns;
    } else {
        csv_default_columns(&all, columns, n_chosen);
        if (*n_chosen < n_columns) {
            int n_states = all.n_states, n_signals = n_columns - 2 - n_states;
            int states_kept = n_signals > 0 ? 0 : *n_chosen - 2;
            cli_message("%s: %d columns (more than %d): writing t, %s and H only; %d states and %d "
                        "signals and outputs left out (--all-columns writes every column, "
                        "--columns PATTERN,... chooses them)",
                        cli_display_name(args->path), n_columns, CSV_LARGE_MODEL,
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
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }

    double start = cli_now_seconds();
    int n_columns = bg_model_n_columns(model);
    const char **names = malloc((size_t)n_columns * sizeof *names);
    if (names) {
        for (int i = 0; i < n_columns; i++) names[i] = bg_model_column_name(model, i);
        csv_writer_header(&run.writer, names, columns, n_chosen);
        free(names);
    } else {
        run.writer.write_errno = ENOMEM;
    }
    run.output_seconds = cli_now_seconds() - start;

    BgSimStats stats;
    memset(&stats, 0, sizeof stats);
    BgStatus result = BG_ERR_IO;
    if (!run.writer.write_errno) {
        BgSimOptions options = args->options;
        options.on_row = write_row;
        options.on_progress = show_progress;
        options.user = &run;
        double output_before = run.output_seconds;
        start = cli_now_seconds();
        result = bg_simulate(model, &options, &stats, diags);
        cli_timing_add(CLI_STAGE_SIMULATE,
                       cli_now_seconds() - start - (run.output_seconds - output_before));
    }
    /* Whatever happened, the rows so far go out: the buffer holds whole rows only. */
    start = cli_now_seconds();
    csv_writer_flush(&run.writer);
    run.output_seconds += cli_now_seconds() - start;
    cli_timing_add(CLI_STAGE_OUTPUT, run.output_seconds);
    clear_progress(&run);

    int write_errno = run.writer.write_errno;
    csv_writer_free(&run.writer);
    if (write_errno) cli_message("cannot write %s: %s", run.out_name, strerror(write_errno));
    cli_print_diags(diags);
    if (result != BG_OK && !write_errno && bg_diags_errors(diags) == 0)
        cli_message("%s: simulation failed: %s", cli_display_name(args->path),
                    bg_status_message(result));
    if (args->stats) print_stats(&stats);
    int succeeded = result == BG_OK && !write_errno && bg_diags_errors(diags) == 0;
    return succeeded ? CLI_EXIT_OK : CLI_EXIT_INPUT;
}

int cmd_simulate(int argc, char **argv)
{
    SimulateArgs args;
    memset(&args, 0, sizeof args);
    bg_sim_options_init(&args.options);
    /* Every -p, --init and --columns takes two arguments or one: argc bounds their number. */
    args.params.items = calloc((size_t)argc, sizeof *args.params.items);
    args.inits.items = calloc((size_t)argc, sizeof *args.inits.items);
    args.column_patterns = calloc((size_t)argc, sizeof *args.column_patterns);
    int *columns = NULL;
    int status = CLI_EXIT_INPUT;
    if (!args.params.items || !args.inits.items || !args.column_patterns) {
        cli_message("out of memory");
        goto done;
    }
    status = parse_simulate(argc, argv, &args);
    if (status) {
        if (status == CLI_HELP_SHOWN) status = CLI_EXIT_OK;
        goto done;
    }

    status = CLI_EXIT_INPUT;
    BgGraph *graph = NULL;
    BgSystem *system = NULL;
    BgModel *model = NULL;
    BgDiags *diags = bg_diags_new();
    if (!diags) {
        cli_message("out of memory");
        goto free_model;
    }
    double start = cli_now_seconds();
    graph = cli_load_graph(args.path, diags);
    start = cli_stage_done(CLI_STAGE_LOAD, start);
    if (graph) {
        bg_graph_assign_causality(graph, diags);
        start = cli_stage_done(CLI_STAGE_CAUSALITY, start);
        system = bg_system_build(graph, diags);
        start = cli_stage_done(CLI_STAGE_EQUATIONS, start);
    }
    if (system) {
        cli_release_free_memory();
        model = bg_model_compile(system, args.params.items, args.params.count, args.inits.items,
                                 args.inits.count, diags);
        /* The model keeps what the run needs: the equations and the graph go before the
         * solver takes its memory, which then comes from theirs. */
        bg_system_free(system);
        bg_graph_free(graph);
        system = NULL;
        graph = NULL;
        cli_release_free_memory();
        cli_stage_done(CLI_STAGE_COMPILE, start);
    }
    if (!model) {
        cli_print_failure(diags, cli_display_name(args.path), "loading the model");
        goto free_model;
    }

    columns = malloc((size_t)bg_model_n_columns(model) * sizeof *columns);
    int n_chosen = 0;
    if (!columns) {
        cli_message("out of memory");
        goto free_model;
    }
    status = choose_columns(model, &args, columns, &n_chosen);
    if (status) goto free_model;

    /* Written in place, not through a temporary file: a run that fails part way leaves the
     * rows it reached. */
    status = CLI_EXIT_INPUT;
    int out = args.output ? open(args.output, O_WRONLY | O_CREAT | O_TRUNC, 0666) : STDOUT_FILENO;
    if (out < 0) {
        cli_message("cannot write %s: %s", args.output, strerror(errno));
        goto free_model;
    }
    status = run_simulation(model, &args, out, columns, n_chosen, diags);
    if (out != STDOUT_FILENO && close(out) != 0 && status == CLI_EXIT_OK) {
        cli_message("cannot write %s: %s", args.output, strerror(errno));
        status = CLI_EXIT_INPUT;
    }

free_model:
    start = cli_now_seconds();
    if (cli_free_at_exit()) {
        bg_model_free(model);
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    cli_stage_done(CLI_STAGE_FREE, start);
done:
    free(columns);
    free(args.column_patterns);
    settings_free(&args.params);
    settings_free(&args.inits);
    return status;
}
