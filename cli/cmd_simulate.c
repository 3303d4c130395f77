/* bond simulate FILE -t T: compiles the model with the numbers of -p and --init, runs IDA and
 * writes the rows as CSV, with a progress line, --stats and --timings on stderr. */
#include <float.h>
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "csv.h"
#include "plot.h"

const char cmd_simulate_usage[] =
    "Usage: bond simulate FILE -t T [OPTION]...\n"
    "\n"
    "Simulates FILE from t = 0 to T with IDA (SUNDIALS) and writes CSV: a header of column\n"
    "names (t, the states, the signals and outputs, H, then the energy audit: P_supply the\n"
    "power the sources deliver, P_diss the power the R elements dissipate, and E_err, H - H(0)\n"
    "minus the integral of P_supply - P_diss), then one row per output time, each number\n"
    "with the fewest digits that read back as the same double (0.3, 1e-05). Rows are\n"
    "buffered and written out at least once a second and always at the end, whole rows only:\n"
    "a run that fails part way leaves a valid CSV up to the failure. A model of more than\n"
    "1000 columns writes only t, its signals and outputs (or its first 10 states), H and the\n"
    "audit, unless --columns or --all-columns is given, and says what it left out.\n"
    "\n"
    "Options:\n"
    "  -t, --t-end T            end time (required, > 0)\n"
    "      --dt DT              output interval (> 0; default T/100)\n"
    "  -p, --param NAME=EXPR    set parameter NAME to a number or an expression of the\n"
    "                           parameters, e.g. -p k=2*m (repeatable)\n"
    "      --init STATE=VALUE   set the initial value of state STATE (repeatable)\n"
    "      --rtol R             relative tolerance (> 0; default 1e-8)\n"
    "      --atol A             absolute tolerance (> 0; default 1e-10)\n"
    "      --linear-solver S    auto, dense or klu (default auto)\n"
    "  -o, --output FILE        write the CSV to FILE instead of stdout\n"
    "      --columns PATTERN,...  write only t and the columns matching the patterns\n"
    "                           (names or globs such as p_*, in the order given; repeatable)\n"
    "      --all-columns        write every column, however many\n"
    "      --plot OUT           when the run ends, draw the states and H against t into\n"
    "                           OUT.svg, OUT.png or OUT.pdf (as `bond plot`; at most 20000\n"
    "                           rows of a longer run, evenly spaced, and the last)\n"
    "  -q, --quiet              no progress line on stderr\n"
    "      --power              add a column P_ID per element: the power it takes in (e*f\n"
    "                           over its bonds; a source's is minus what it delivers)\n"
    "      --bond-variables     add the columns e_ID and f_ID per bond: its effort and\n"
    "                           flow (e_ID * f_ID is the power it carries, tail to head)\n"
    "      --stats              print the solver's counters (steps, evaluations, failures,\n"
    "                           \"events\": the switching instants of if/step/sign/sat/\n"
    "                           pulse/table laws, each also a row) and the largest energy\n"
    "                           error (max |E_err|, and relative to max |H|) on stderr at\n"
    "                           the end\n"
    "      --timings            print each stage's wall time on stderr at the end, one line\n"
    "                           per stage: \"timing STAGE SECONDS s\", then the peak memory\n"
    "                           at the end of each: \"memory STAGE peak MIB MiB\"\n"
    "  -h, --help               show this help\n"
    "\n"
    "A progress line is shown when stderr is a terminal (and the CSV does not go to it).\n"
    "Exit status: 0 success, 1 bad input or solver failure, 2 bad usage.\n";

/* ---- Arguments ----------------------------------------------------------------------------- */

/* NAME=VALUE overrides. */
typedef struct {
    BgSetting *items;
    const char **exprs; /* -p only: per item, its expression or NULL (a number) */
    int count;
} Settings;

typedef struct {
    const char *path;
    const char *output; /* NULL: stdout */
    const char *plot;   /* --plot: the picture, or NULL */
    BgSimOptions options;
    int have_t_end, quiet, stats, all_columns, power, bond_variables;
    int help; /* -h: print the help, do nothing else */
    Settings params, inits;
    const char **column_patterns; /* the values of --columns, n_column_patterns of them */
    int n_column_patterns;
    char *names; /* the NAMEs of params and inits, one after the other, names_used bytes */
    size_t names_used;
} SimulateArgs;

/* Makes room for every -p, --init and --columns there can be, so that parsing allocates
 * nothing: each takes one or two arguments and each NAME is part of one, so the argument count
 * bounds their number and the arguments' length the names'. Returns 0, or -1 after "out of
 * memory". */
static int simulate_args_init(SimulateArgs *args, int argc, char **argv)
{
    memset(args, 0, sizeof *args);
    bg_sim_options_init(&args->options);
    size_t arguments_length = 0;
    for (int i = 0; i < argc; i++) arguments_length += strlen(argv[i]) + 1;
    args->params.items = calloc((size_t)argc, sizeof *args->params.items);
    args->inits.items = calloc((size_t)argc, sizeof *args->inits.items);
    args->params.exprs = calloc((size_t)argc + 1, sizeof *args->params.exprs);
    args->column_patterns = calloc((size_t)argc, sizeof *args->column_patterns);
    args->names = malloc(arguments_length);
    if (args->params.items && args->inits.items && args->params.exprs && args->column_patterns &&
        args->names)
        return 0;
    cli_message("out of memory");
    return -1;
}

static void simulate_args_free(SimulateArgs *args)
{
    free(args->params.items);
    free(args->inits.items);
    free(args->params.exprs);
    free(args->column_patterns);
    free(args->names);
}

/* Adds "NAME=VALUE" to settings, NAME copied into args->names. Returns 0, or -1 after a usage
 * error. */
static int add_setting(SimulateArgs *args, Settings *settings, const char *command,
                       const char *option, const char *text)
{
    size_t length;
    double value;
    const char *expr = NULL;
    if (cli_parse_setting(command, option, text, &length, &value,
                          settings->exprs ? &expr : NULL) < 0)
        return -1;
    char *name = args->names + args->names_used;
    memcpy(name, text, length);
    name[length] = '\0';
    args->names_used += length + 1;
    settings->items[settings->count].name = name;
    settings->items[settings->count].value = value;
    if (settings->exprs) settings->exprs[settings->count] = expr;
    settings->count++;
    return 0;
}

/* The solver named by --linear-solver; -1 if none. */
static int linear_solver_named(const char *name)
{
    static const struct {
        const char *name;
        BgLinearSolver solver;
    } names[] = {{"auto", BG_LINSOL_AUTO}, {"dense", BG_LINSOL_DENSE}, {"klu", BG_LINSOL_KLU}};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (strcmp(names[i].name, name) == 0) return (int)names[i].solver;
    return -1;
}

enum {
    KEY_DT = 1000,
    KEY_INIT,
    KEY_RTOL,
    KEY_ATOL,
    KEY_LINSOL,
    KEY_STATS,
    KEY_POWER,
    KEY_BOND_VARIABLES,
    KEY_COLUMNS,
    KEY_ALL_COLUMNS,
    KEY_TIMINGS,
    KEY_PLOT
};

static const CliOption simulate_options[] = {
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
    {KEY_POWER, 0, "power", 0},
    {KEY_BOND_VARIABLES, 0, "bond-variables", 0},
    {KEY_TIMINGS, 0, "timings", 0},
    {KEY_PLOT, 0, "plot", 1},
    {'h', 'h', "help", 0},
    {0, 0, NULL, 0},
};

/* Takes one argument: FILE, or an option other than -h with its value. Returns 0, or -1 after
 * a usage error. */
static int take_argument(SimulateArgs *args, const char *command, int key, const char *value)
{
    BgSimOptions *options = &args->options;
    switch (key) {
    case CLI_OPT_OPERAND:
        if (args->path) return cli_usage_error(command, "unexpected argument '%s'", value);
        args->path = value;
        return 0;
    case 't':
        args->have_t_end = 1;
        /* a subnormal end time is no interval IDA can step over */
        return cli_parse_bounded(command, "-t", value, DBL_MIN, DBL_MAX, &options->t_end);
    case KEY_DT: return cli_parse_positive(command, "--dt", value, &options->dt);
    /* a relative tolerance is at least the arithmetic's and at most 1 */
    case KEY_RTOL: return cli_parse_bounded(command, "--rtol", value, 1e-15, 1, &options->rtol);
    case KEY_ATOL: return cli_parse_positive(command, "--atol", value, &options->atol);
    case KEY_LINSOL: {
        int solver = linear_solver_named(value);
        if (solver < 0)
            return cli_usage_error(command, "--linear-solver: '%s' is not auto, dense or klu",
                                   value);
        options->linear_solver = (BgLinearSolver)solver;
        return 0;
    }
    case 'p': return add_setting(args, &args->params, command, "-p", value);
    case KEY_INIT: return add_setting(args, &args->inits, command, "--init", value);
    case 'o': args->output = value; return 0;
    case KEY_COLUMNS: args->column_patterns[args->n_column_patterns++] = value; return 0;
    case KEY_ALL_COLUMNS: args->all_columns = 1; return 0;
    case 'q': args->quiet = 1; return 0;
    case KEY_STATS: args->stats = 1; return 0;
    case KEY_POWER: args->power = 1; return 0;
    case KEY_BOND_VARIABLES: args->bond_variables = 1; return 0;
    case KEY_TIMINGS: cli_timings_enable(); return 0;
    case KEY_PLOT:
        if (plot_format_of_path(value) < 0)
            return cli_usage_error(
                command, "--plot %s: not .svg, .png or .pdf (the picture's format)", value);
        args->plot = value;
        return 0;
    }
    return 0;
}

/* Returns 0, or -1 after a usage error. */
static int parse_simulate(int argc, char **argv, SimulateArgs *args)
{
    const char *command = argv[0];
    CliParser parser = {command, argc, argv, 1, 0};
    const char *value;
    int key;
    while ((key = cli_next_option(&parser, simulate_options, &value)) != CLI_OPT_END) {
        if (key < 0) return -1;
        if (key == 'h') {
            args->help = 1;
            return 0;
        }
        if (take_argument(args, command, key, value) < 0) return -1;
    }
    if (!args->path) return cli_usage_error(command, "missing FILE");
    if (!args->have_t_end) return cli_usage_error(command, "missing -t T (the end time)");
    if (args->output && !*args->output) return cli_usage_error(command, "-o: empty file name");
    if (cli_same_file(args->output, args->path))
        return cli_usage_error(command, "-o '%s' is the model itself: it would be overwritten",
                               args->output);
    if (args->plot && (cli_same_file(args->plot, args->path) ||
                       (args->output && strcmp(args->plot, args->output) == 0)))
        return cli_usage_error(command, "--plot '%s' is the model or the CSV", args->plot);
    if (args->all_columns && args->n_column_patterns)
        return cli_usage_error(command, "--columns and --all-columns exclude each other");
    return 0;
}

/* ---- The model and its columns ------------------------------------------------------------- */

/* What the command has made, freed at its end. */
typedef struct {
    const SimulateArgs *args;
    BgDiags *diags;
    BgGraph *graph;   /* freed once the model is compiled */
    BgSystem *system; /* the same */
    BgModel *model;
    int *columns; /* the chosen columns of a row, n_chosen of them */
    int n_chosen;
    int exit_status; /* when a step fails: bad input, unless the step says otherwise */
    char **units;    /* --plot: per column of the model, its unit or NULL (the graph's) */
    int n_units;
} Simulation;

/* --plot: the units of the model's columns, taken before the graph goes. Without memory for
 * them the axes have none. */
static void keep_units(Simulation *sim)
{
    int n_columns = bg_model_n_columns(sim->model);
    sim->units = calloc((size_t)n_columns + 1, sizeof *sim->units);
    sim->n_units = sim->units ? n_columns : 0;
    for (int i = 0; sim->units && i < n_columns; i++) {
        char unit[128];
        if (bg_graph_unit(sim->graph, bg_model_column_name(sim->model, i), unit, sizeof unit) > 0 &&
            strcmp(unit, "1") != 0)
            sim->units[i] = strdup(unit);
    }
}

/* Load, causality, equations and compile, each timed. Returns 0, or -1 after the
 * diagnostics. */
static int compile_model(Simulation *sim)
{
    const SimulateArgs *args = sim->args;
    double start = cli_now_seconds();
    sim->graph = cli_load_graph(args->path, sim->diags);
    start = cli_stage_done(CLI_STAGE_LOAD, start);
    if (sim->graph) {
        bg_graph_assign_causality(sim->graph, sim->diags);
        start = cli_stage_done(CLI_STAGE_CAUSALITY, start);
        BgSystemOptions system_options;
        bg_system_options_init(&system_options);
        system_options.element_power = sim->args->power;
        system_options.bond_variables = sim->args->bond_variables;
        sim->system = bg_system_build_with(sim->graph, &system_options, sim->diags);
        start = cli_stage_done(CLI_STAGE_EQUATIONS, start);
    }
    if (sim->system) {
        cli_release_free_memory();
        sim->model = bg_model_compile_with(sim->system, args->params.items, args->params.exprs,
                                           args->params.count, args->inits.items,
                                           args->inits.count, sim->diags);
        if (sim->model && args->plot) keep_units(sim);
        /* The model keeps what the run needs: the equations and the graph go before the
         * solver takes its memory, which then comes from theirs. */
        bg_system_free(sim->system);
        bg_graph_free(sim->graph);
        sim->system = NULL;
        sim->graph = NULL;
        cli_release_free_memory();
        cli_stage_done(CLI_STAGE_COMPILE, start);
    }
    if (sim->model) return 0;
    cli_print_failure(sim->diags, cli_display_name(args->path), "loading the model");
    return -1;
}

/* The names of the model's columns (caller frees); NULL when out of memory. */
static const char **column_names(const BgModel *model)
{
    int n_columns = bg_model_n_columns(model);
    const char **names = malloc((size_t)n_columns * sizeof *names);
    if (names)
        for (int i = 0; i < n_columns; i++) names[i] = bg_model_column_name(model, i);
    return names;
}

/* --columns: t and what the patterns match. A pattern that matches nothing is bad usage.
 * Returns 0, or -1 after the message. */
static int choose_matching_columns(Simulation *sim, const CsvColumns *all)
{
    const SimulateArgs *args = sim->args;
    char bad[256];
    int no_memory = 0;
    if (csv_choose_columns(all, args->column_patterns, args->n_column_patterns, sim->columns,
                           &sim->n_chosen, bad, sizeof bad, &no_memory) == 0)
        return 0;
    if (no_memory) {
        cli_message("out of memory");
        return -1;
    }
    sim->exit_status = CLI_EXIT_USAGE;
    return cli_usage_error("simulate",
                           *bad ? "--columns: '%s' matches no column of %s"
                                : "--columns: an empty pattern%s (in %s)",
                           bad, cli_display_name(args->path));
}

/* A very large model's default: says what csv_default_columns left out. */
static void say_columns_left_out(const CsvColumns *all, int n_chosen, const char *path)
{
    int n_columns = all->n_names, n_states = all->n_states, fixed = 1 + CSV_ENERGY_COLUMNS;
    int n_signals = n_columns - fixed - n_states;
    int states_kept = n_signals > 0 ? 0 : n_chosen - fixed;
    cli_message("%s: %d columns (more than %d): writing t, %s, H and the energy audit only; %d "
                "states and %d signals and outputs left out (--all-columns writes every column, "
                "--columns PATTERN,... chooses them)",
                cli_display_name(path), n_columns, CSV_LARGE_MODEL,
                n_signals > 0 ? "the signals and outputs" : "the first states",
                n_states - states_kept, n_signals - (n_signals > 0 ? n_chosen - fixed : 0));
}

/* The columns to write: --columns, --all-columns or the default. Returns 0, or -1 after the
 * message. */
static int choose_columns(Simulation *sim)
{
    const SimulateArgs *args = sim->args;
    int n_columns = bg_model_n_columns(sim->model);
    sim->columns = malloc((size_t)n_columns * sizeof *sim->columns);
    const char **names = sim->columns ? column_names(sim->model) : NULL;
    if (!names) {
        cli_message("out of memory");
        return -1;
    }
    CsvColumns all = {names, n_columns, bg_model_n_states(sim->model)};
    int result = 0;
    if (args->n_column_patterns) {
        result = choose_matching_columns(sim, &all);
    } else if (args->all_columns) {
        for (int i = 0; i < n_columns; i++) sim->columns[i] = i;
        sim->n_chosen = n_columns;
    } else {
        csv_default_columns(&all, sim->columns, &sim->n_chosen);
        if (sim->n_chosen < n_columns) say_columns_left_out(&all, sim->n_chosen, args->path);
    }
    free(names);
    return result;
}

/* ---- The run ------------------------------------------------------------------------------- */

/* One run of the solver, shared with its row and progress callbacks. */
typedef struct {
    CsvWriter writer;
    const int *columns; /* the chosen columns of a row, n_chosen of them */
    int n_chosen;
    const char *out_name; /* for messages */
    int show_progress;
    double last_progress;  /* when the progress line was last drawn */
    int progress_width;    /* characters of the progress line now on screen; 0 if none */
    double output_seconds; /* spent writing the header and the rows */
    BgSimStats stats;
    BgStatus solved; /* what bg_simulate returned; BG_ERR_IO when the header failed first */
    /* --plot: the chosen columns of every stride-th row, at most PLOT_ROWS of them, and of
     * the last row */
    double *kept, *last;
    size_t n_kept, n_seen, stride;
    int keep_failed;
} Run;

/* The rows --plot keeps: more than a picture shows. When they are full every second one goes
 * and the stride doubles, so a run of any length costs the same. */
enum { PLOT_ROWS = 20000 };

static void keep_row(Run *run, const double *row)
{
    size_t width = (size_t)run->n_chosen;
    if (!run->kept) {
        run->kept = malloc(((size_t)PLOT_ROWS + 1) * width * sizeof *run->kept); /* + the last */
        run->last = malloc(width * sizeof *run->last);
        run->stride = 1;
        if (!run->kept || !run->last) {
            run->keep_failed = 1;
            return;
        }
    }
    for (size_t c = 0; c < width; c++) run->last[c] = row[run->columns[c]];
    if (run->n_seen++ % run->stride != 0) return;
    if (run->n_kept == PLOT_ROWS) {
        for (size_t r = 0; r < PLOT_ROWS / 2; r++)
            memcpy(run->kept + r * width, run->kept + 2 * r * width, width * sizeof *run->kept);
        run->n_kept = PLOT_ROWS / 2;
        run->stride *= 2;
        if ((run->n_seen - 1) % run->stride != 0) return;
    }
    memcpy(run->kept + run->n_kept++ * width, run->last, width * sizeof *run->kept);
}

static int write_row(void *user, const double *row, int n_columns)
{
    Run *run = user;
    (void)n_columns;
    double start = cli_now_seconds();
    int failed = csv_writer_row(&run->writer, row, run->columns, run->n_chosen) < 0;
    if (run->stride && !run->keep_failed) keep_row(run, row);
    run->output_seconds += cli_now_seconds() - start;
    return failed;
}

static void show_progress(void *user, double t, double t_end)
{
    Run *run = user;
    if (!run->show_progress) return;
    double now = cli_now_seconds();
    if (now - run->last_progress < 0.1) return; /* at most ~10 a second */
    run->last_progress = now;
    char text[96];
    int width = snprintf(text, sizeof text, "t = %.6g / %g", t, t_end);
    if (width < 0) return;
    if (width >= (int)sizeof text) width = (int)sizeof text - 1;
    int pad = run->progress_width > width ? run->progress_width - width : 0;
    fprintf(stderr, "\r%s%*s", text, pad, "");
    run->progress_width = width + pad;
}

static void clear_progress(Run *run)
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
            "convergence failures  %ld\n"
            "events                %ld\n",
            stats->t_reached, stats->rows, stats->steps, stats->residual_evals,
            stats->jacobian_evals, stats->error_test_failures, stats->convergence_failures,
            stats->n_events);
    /* the audit: how far the run's energy strayed from the power it was given, against H */
    fprintf(stderr, "energy error          %.3g (max |E_err|; %.3g of max |H|)\n",
            stats->max_energy_error,
            stats->max_energy > 0 ? stats->max_energy_error / stats->max_energy : 0.0);
}

/* Returns 0, or -1 after "out of memory". */
static int start_run(Run *run, const Simulation *sim, int out)
{
    const SimulateArgs *args = sim->args;
    memset(run, 0, sizeof *run);
    run->columns = sim->columns;
    run->n_chosen = sim->n_chosen;
    run->out_name = args->output ? args->output : "standard output";
    /* A progress line on the terminal the CSV is written to would garble it. */
    run->show_progress =
        !args->quiet && isatty(STDERR_FILENO) && (args->output || !isatty(STDOUT_FILENO));
    run->last_progress = cli_now_seconds();
    run->solved = BG_ERR_IO;
    run->stride = args->plot ? 1 : 0; /* 0: no rows kept */
    if (csv_writer_init(&run->writer, out) == 0) return 0;
    cli_message("out of memory");
    return -1;
}

/* The header, written out at once. A failure is the writer's (write_errno). */
static void write_header(Run *run, const BgModel *model)
{
    double start = cli_now_seconds();
    const char **names = column_names(model);
    if (names) {
        csv_writer_header(&run->writer, names, run->columns, run->n_chosen);
        free(names);
    } else {
        run->writer.write_errno = ENOMEM;
    }
    run->output_seconds = cli_now_seconds() - start;
}

/* IDA, with the rows going to the writer: the stage's time is the solver's, without theirs. */
static void solve(Run *run, const Simulation *sim)
{
    BgSimOptions options = sim->args->options;
    options.on_row = write_row;
    options.on_progress = show_progress;
    options.user = run;
    double output_before = run->output_seconds;
    double start = cli_now_seconds();
    run->solved = bg_simulate(sim->model, &options, &run->stats, sim->diags);
    cli_timing_add(CLI_STAGE_SIMULATE,
                   cli_now_seconds() - start - (run->output_seconds - output_before));
}

/* Whatever happened, the rows so far go out: the buffer holds whole rows only. */
static void end_run(Run *run)
{
    double start = cli_now_seconds();
    csv_writer_flush(&run->writer);
    run->output_seconds += cli_now_seconds() - start;
    cli_timing_add(CLI_STAGE_OUTPUT, run->output_seconds);
    clear_progress(run);
    csv_writer_free(&run->writer);
}

/* Says what went wrong, if anything, then --stats. Returns 0 when every row was written and
 * nothing failed, else -1. */
static int report_run(const Run *run, const Simulation *sim)
{
    int write_errno = run->writer.write_errno;
    if (write_errno) cli_message("cannot write %s: %s", run->out_name, strerror(write_errno));
    cli_print_diags(sim->diags);
    if (run->solved != BG_OK && !write_errno && bg_diags_errors(sim->diags) == 0)
        cli_message("%s: simulation failed: %s", cli_display_name(sim->args->path),
                    bg_status_message(run->solved));
    if (sim->args->stats) print_stats(&run->stats);
    return run->solved == BG_OK && !write_errno && bg_diags_errors(sim->diags) == 0 ? 0 : -1;
}

/* --plot: the states in one panel and H in another, of the columns written (or every column
 * written but t when they hold neither), from the rows kept. A run that failed part way is
 * drawn up to where it got. Returns 0, or -1 after the message. */
static int draw_plot(Run *run, const Simulation *sim)
{
    const char *plot = sim->args->plot;
    if (run->keep_failed) return cli_message("%s: out of memory for the rows to plot", plot), -1;
    if (run->n_seen == 0) return cli_message("%s: no rows to plot", plot), -1;
    size_t width = (size_t)run->n_chosen;
    if ((run->n_seen - 1) % run->stride != 0) /* the last row, unless it is kept already */
        memcpy(run->kept + run->n_kept++ * width, run->last, width * sizeof *run->kept);
    int n_states = bg_model_n_states(sim->model);
    const char **names = malloc(width * sizeof *names);
    const char **units = malloc(width * sizeof *units);
    int *states = malloc(width * sizeof *states), *energy = malloc(width * sizeof *energy);
    int n_in_states = 0, n_in_energy = 0, result = -1, no_memory = 1;
    PlotFigure *figure = NULL;
    if (!names || !units || !states || !energy) goto done;
    no_memory = 0;
    for (int c = 0; c < run->n_chosen; c++) {
        int column = run->columns[c];
        names[c] = bg_model_column_name(sim->model, column);
        units[c] = sim->units ? sim->units[column] : NULL;
        if (column >= 1 && column <= n_states) states[n_in_states++] = c;
        if (strcmp(names[c], "H") == 0) energy[n_in_energy++] = c;
    }
    if (n_in_states + n_in_energy == 0)
        for (int c = 1; c < run->n_chosen; c++) states[n_in_states++] = c;
    int *panels[2], sizes[2], n_panels = 0;
    if (n_in_states) panels[n_panels] = states, sizes[n_panels++] = n_in_states;
    if (n_in_energy) panels[n_panels] = energy, sizes[n_panels++] = n_in_energy;
    if (n_panels == 0) {
        cli_message("%s: no column to plot besides t", plot);
        goto done;
    }
    PlotTable table = {names, units, run->n_chosen, run->kept, run->n_kept};
    figure = plot_table_figure(&table, 0, panels, sizes, n_panels);
    no_memory = !figure;
    if (!figure) goto done;
    char error[600];
    double start = cli_now_seconds();
    result =
        plot_write_file(figure, plot, (PlotFormat)plot_format_of_path(plot), error, sizeof error);
    cli_timing_add(CLI_STAGE_OUTPUT, cli_now_seconds() - start);
    if (result < 0 || error[0]) cli_message("%s: %s", plot, error);
done:
    if (no_memory) cli_message("out of memory");
    plot_figure_free(figure);
    free(names);
    free(units);
    free(states);
    free(energy);
    return result;
}

/* Writes the header and runs the simulation into the file descriptor out, then --plot.
 * Returns 0, or -1 after the messages. */
static int run_simulation(const Simulation *sim, int out)
{
    Run run;
    if (start_run(&run, sim, out) < 0) return -1;
    write_header(&run, sim->model);
    if (!run.writer.write_errno) solve(&run, sim);
    end_run(&run);
    int result = report_run(&run, sim);
    if (sim->args->plot && !run.writer.write_errno && draw_plot(&run, sim) < 0) result = -1;
    free(run.kept);
    free(run.last);
    return result;
}

/* The CSV's file descriptor: stdout, or the -o file, created or truncated (written in place,
 * not through a temporary file: a run that fails part way leaves the rows it reached). -1
 * after the message. */
static int open_output(const char *output)
{
    if (!output) return STDOUT_FILENO;
    int out = open(output, O_WRONLY | O_CREAT | O_TRUNC, 0666);
    if (out < 0) cli_message("cannot write %s: %s", output, strerror(errno));
    return out;
}

/* Returns 0, or -1 after the messages. */
static int write_csv(const Simulation *sim)
{
    const char *output = sim->args->output;
    int out = open_output(output);
    if (out < 0) return -1;
    int result = run_simulation(sim, out);
    if (out != STDOUT_FILENO && close(out) != 0 && result == 0) {
        cli_message("cannot write %s: %s", output, strerror(errno));
        result = -1;
    }
    return result;
}

static void free_simulation(Simulation *sim)
{
    if (cli_free_at_exit()) {
        bg_model_free(sim->model);
        bg_system_free(sim->system);
        bg_graph_free(sim->graph);
        bg_diags_free(sim->diags);
    }
    free(sim->columns);
    for (int i = 0; i < sim->n_units; i++) free(sim->units[i]);
    free(sim->units);
}

/* Everything after the arguments. Returns the exit status. */
static int simulate(const SimulateArgs *args)
{
    Simulation sim = {args, bg_diags_new(), NULL, NULL, NULL, NULL, 0, CLI_EXIT_INPUT, NULL, 0};
    int succeeded = 0;
    if (!sim.diags)
        cli_message("out of memory");
    else if (compile_model(&sim) == 0 && choose_columns(&sim) == 0)
        succeeded = write_csv(&sim) == 0;
    double start = cli_now_seconds();
    free_simulation(&sim);
    cli_stage_done(CLI_STAGE_FREE, start);
    return succeeded ? CLI_EXIT_OK : sim.exit_status;
}

int cmd_simulate(int argc, char **argv)
{
    SimulateArgs args;
    int status = CLI_EXIT_INPUT;
    if (simulate_args_init(&args, argc, argv) == 0) {
        if (parse_simulate(argc, argv, &args) < 0)
            status = CLI_EXIT_USAGE;
        else if (args.help)
            status = cli_print_usage(cmd_simulate_usage);
        else
            status = simulate(&args);
    }
    simulate_args_free(&args);
    return status;
}
