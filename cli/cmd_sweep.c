/* bond sweep FILE: a parameter study. The runs of a plan (sweep_plan.c), each on a worker's own
 * model (sweep_run.c), on threads here or on MPI ranks in bond-mpi (sweep_mpi.c); one row per
 * run in the table, in input order.
 *
 * The table: run (from 1), the swept parameters, the metrics, status (ok or failed), IDA's
 * steps, and a failed run's error (a quoted field). Written to a file (-o), each run's row is
 * appended as soon as it is done, in the order the runs end, so that a sweep stopped part way
 * keeps every finished run (--resume reads them back and runs the rest); at the end the file is
 * rewritten in input order, through a temporary file and a rename. On standard output the rows
 * come in input order. */
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "cli.h"
#include "csv.h"
#include "plot.h"
#include "sweep.h"

const char cmd_sweep_usage[] =
    "Usage: bond sweep FILE -t T (--grid NAME=LO:HI:N... | --random NAME=LO:HI... --samples N\n"
    "                  | --from CSV) [--metric NAME=EXPR]... [OPTION]...\n"
    "\n"
    "Simulates FILE once per set of parameter values and writes one row per run: run, the swept\n"
    "parameters, the metrics, status (ok or failed), IDA's steps and a failed run's error. A run\n"
    "that fails is a row, not a failed sweep. The runs share nothing: the table is the same for\n"
    "any -j, and the same as bond-mpi's under mpirun.\n"
    "\n"
    "The runs:\n"
    "      --grid NAME=LO:HI:N   N values from LO to HI (both included); several --grid are\n"
    "                            crossed, the first varying slowest\n"
    "      --random NAME=LO:HI   uniform on [LO, HI], --samples N runs (several --random: one\n"
    "                            value of each per run)\n"
    "      --samples N           the number of random runs\n"
    "      --seed S              the random stream (default 1; the same S gives the same runs)\n"
    "      --latin               a Latin hypercube: each range cut into N strata, one run in each\n"
    "      --from CSV            one run per row of CSV, its header naming the parameters\n"
    "\n"
    "The metrics (repeatable), over the rows of each run (every --dt):\n"
    "      --metric NAME=EXPR    an expression of numbers, the parameters and aggregates of\n"
    "                            the columns (t, the states, signals, outputs, H, P_supply,\n"
    "                            P_diss, E_err): final(e), initial(e), max(e), min(e), mean(e)\n"
    "                            (the time average), integral(e) (trapezoidal, over t), at(T, e)\n"
    "                            (linear between rows); e.g. --metric \"d=sqrt(final(x)^2 +\n"
    "                            final(y)^2)\" --metric \"peak=max(abs(y1))\"\n"
    "\n"
    "Options:\n"
    "  -t, --t-end T             end time of every run (required, > 0)\n"
    "      --dt DT               output interval (default T/100): the rows the metrics read\n"
    "      --rtol R, --atol A    IDA's tolerances (defaults 1e-8, 1e-10)\n"
    "  -p, --param NAME=EXPR     a parameter set for every run (repeatable; not a swept one)\n"
    "  -j, --jobs N              runs at once, on threads (default: the number of cores)\n"
    "  -o, --output FILE         write the table to FILE (default standard output)\n"
    "      --resume              FILE holds the rows of an earlier run of the same sweep: keep\n"
    "                            them and run the others\n"
    "      --plot OUT            draw the first metric over the swept parameter (a line) or the\n"
    "                            two swept parameters (a map) into OUT.svg, .png or .pdf\n"
    "  -q, --quiet               no progress line on stderr\n"
    "  -h, --help                show this help\n"
    "\n"
    "A progress line (runs done, failed, time left) is shown when stderr is a terminal.\n"
    "Exit status: 0 when the table is written (whatever the runs did), 1 bad input, 2 bad\n"
    "usage.\n";

const SweepMpi *sweep_mpi = NULL;

enum {
    KEY_DT = 1000,
    KEY_RTOL,
    KEY_ATOL,
    KEY_GRID,
    KEY_RANDOM,
    KEY_SAMPLES,
    KEY_SEED,
    KEY_LATIN,
    KEY_FROM,
    KEY_METRIC,
    KEY_RESUME,
    KEY_PLOT
};

typedef struct {
    const char *path, *output, *plot, *from;
    double t_end, dt, rtol, atol;
    long samples;
    uint64_t seed;
    int latin, resume, quiet, jobs, help;
    BgSetting *fixed;
    const char **fixed_exprs;
    int n_fixed;
    const char **metrics;
    int n_metrics;
    SweepPlan plan;
} SweepArgs;

static void args_free(SweepArgs *a)
{
    for (int k = 0; k < a->n_fixed; k++) free((char *)a->fixed[k].name);
    free(a->fixed);
    free(a->fixed_exprs);
    free(a->metrics);
    sweep_plan_free(&a->plan);
}

static int grow(void *array, int n, size_t size)
{
    void **p = array;
    void *grown = realloc(*p, ((size_t)n + 1) * size);
    if (!grown) return cli_message("out of memory"), -1;
    *p = grown;
    return 0;
}

static int parse_args(int argc, char **argv, SweepArgs *a)
{
    static const CliOption options[] = {
        {'t', 't', "t-end", 1},          {KEY_DT, 0, "dt", 1},
        {KEY_RTOL, 0, "rtol", 1},        {KEY_ATOL, 0, "atol", 1},
        {'p', 'p', "param", 1},          {KEY_GRID, 0, "grid", 1},
        {KEY_RANDOM, 0, "random", 1},    {KEY_SAMPLES, 0, "samples", 1},
        {KEY_SEED, 0, "seed", 1},        {KEY_LATIN, 0, "latin", 0},
        {KEY_FROM, 0, "from", 1},        {KEY_METRIC, 0, "metric", 1},
        {'j', 'j', "jobs", 1},           {'o', 'o', "output", 1},
        {KEY_RESUME, 0, "resume", 0},    {KEY_PLOT, 0, "plot", 1},
        {'q', 'q', "quiet", 0},          {'h', 'h', "help", 0},
        {0, 0, NULL, 0}};
    CliParser parser = {"sweep", argc, argv, 1, 0};
    const char *value;
    int key, random_axes = 0;
    a->rtol = 1e-8;
    a->atol = 1e-10;
    a->seed = 1;
    long cores = sysconf(_SC_NPROCESSORS_ONLN);
    a->jobs = cores > 0 ? (int)cores : 1;
    while ((key = cli_next_option(&parser, options, &value)) > CLI_OPT_END) {
        double number = 0;
        switch (key) {
        case CLI_OPT_OPERAND:
            if (a->path) return cli_usage_error("sweep", "one FILE only (got '%s' too)", value);
            a->path = value;
            break;
        case 't':
            if (cli_parse_positive("sweep", "-t", value, &a->t_end) < 0) return -1;
            break;
        case KEY_DT:
            if (cli_parse_positive("sweep", "--dt", value, &a->dt) < 0) return -1;
            break;
        case KEY_RTOL:
            if (cli_parse_positive("sweep", "--rtol", value, &a->rtol) < 0) return -1;
            break;
        case KEY_ATOL:
            if (cli_parse_positive("sweep", "--atol", value, &a->atol) < 0) return -1;
            break;
        case 'p': {
            size_t length;
            const char *expr;
            if (cli_parse_setting("sweep", "-p", value, &length, &number, &expr) < 0) return -1;
            if (grow(&a->fixed, a->n_fixed, sizeof *a->fixed) < 0 ||
                grow(&a->fixed_exprs, a->n_fixed, sizeof *a->fixed_exprs) < 0)
                return -1;
            char *name = strndup(value, length);
            if (!name) return cli_message("out of memory"), -1;
            a->fixed[a->n_fixed] = (BgSetting){name, number};
            a->fixed_exprs[a->n_fixed++] = expr;
            break;
        }
        case KEY_GRID:
            if (sweep_plan_add_grid(&a->plan, value) < 0) return -1;
            break;
        case KEY_RANDOM:
            if (sweep_plan_add_random(&a->plan, value) < 0) return -1;
            random_axes++;
            break;
        case KEY_SAMPLES:
            if (cli_parse_bounded("sweep", "--samples", value, 1, 1e8, &number) < 0) return -1;
            if (number != floor(number))
                return cli_usage_error("sweep", "--samples: '%s' is not a whole number", value);
            a->samples = (long)number;
            break;
        case KEY_SEED:
            if (cli_parse_bounded("sweep", "--seed", value, 0, 9007199254740992.0, &number) < 0)
                return -1;
            if (number != floor(number))
                return cli_usage_error("sweep", "--seed: '%s' is not a whole number", value);
            a->seed = (uint64_t)number;
            break;
        case KEY_LATIN: a->latin = 1; break;
        case KEY_FROM: a->from = value; break;
        case KEY_METRIC:
            if (!strchr(value, '=') || value[0] == '=')
                return cli_usage_error("sweep", "--metric '%s': expected NAME=EXPR", value);
            if (grow(&a->metrics, a->n_metrics, sizeof *a->metrics) < 0) return -1;
            a->metrics[a->n_metrics++] = value;
            break;
        case 'j':
            if (cli_parse_bounded("sweep", "-j", value, 1, 4096, &number) < 0) return -1;
            if (number != floor(number))
                return cli_usage_error("sweep", "-j: '%s' is not a whole number", value);
            a->jobs = (int)number;
            break;
        case 'o': a->output = value; break;
        case KEY_RESUME: a->resume = 1; break;
        case KEY_PLOT: a->plot = value; break;
        case 'q': a->quiet = 1; break;
        case 'h': a->help = 1; return 0;
        }
    }
    if (key < 0) return -1;
    if (!a->path) return cli_usage_error("sweep", "missing FILE");
    if (strcmp(a->path, "-") == 0) /* every worker reads the file itself */
        return cli_usage_error("sweep", "FILE must be a file, not standard input");
    if (!(a->t_end > 0)) return cli_usage_error("sweep", "missing -t T (the end time)");
    if (a->resume && (!a->output || strcmp(a->output, "-") == 0))
        return cli_usage_error("sweep", "--resume needs -o FILE (the table to go on with)");
    if (a->plot && plot_format_of_path(a->plot) < 0)
        return cli_usage_error("sweep", "--plot %s: the file must end in .svg, .png or .pdf",
                               a->plot);
    if (a->from) {
        if (a->plan.n_params > 0)
            return cli_usage_error("sweep", "--from and --grid/--random do not mix");
        if (sweep_plan_from_csv(&a->plan, a->from) < 0) return -1;
    } else {
        if (random_axes == 0 && (a->samples || a->latin))
            return cli_usage_error("sweep", "--samples and --latin go with --random");
        if (sweep_plan_finish(&a->plan, a->samples, a->seed, a->latin) < 0) return -1;
    }
    for (int k = 0; k < a->n_fixed; k++)
        for (int j = 0; j < a->plan.n_params; j++)
            if (strcmp(a->fixed[k].name, a->plan.names[j]) == 0)
                return cli_usage_error("sweep", "'%s' is both set (-p) and swept", a->plan.names[j]);
    return 0;
}

/* ---- The table ---- */

static void add_text(char **text, size_t *length, size_t *capacity, const char *more, int *failed)
{
    size_t n = strlen(more);
    if (*failed) return;
    if (*length + n + 1 > *capacity) {
        size_t grown = *capacity ? *capacity : 256;
        while (grown < *length + n + 1) grown *= 2;
        char *bigger = realloc(*text, grown);
        if (!bigger) {
            *failed = 1;
            return;
        }
        *text = bigger, *capacity = grown;
    }
    memcpy(*text + *length, more, n + 1);
    *length += n;
}

/* A number as bond simulate writes them; NaN as "nan". */
static void add_number(char **text, size_t *length, size_t *capacity, double x, int *failed)
{
    char number[CSV_NUMBER_MAX];
    csv_format_double(number, x);
    add_text(text, length, capacity, number, failed);
}

char *sweep_format_row(const SweepSetup *setup, long index, const SweepResult *result)
{
    char *text = NULL, buf[64];
    size_t length = 0, capacity = 0;
    int failed = 0;
    snprintf(buf, sizeof buf, "%ld", index + 1);
    add_text(&text, &length, &capacity, buf, &failed);
    for (int k = 0; k < setup->plan->n_params; k++) {
        add_text(&text, &length, &capacity, ",", &failed);
        add_number(&text, &length, &capacity, setup->plan->values[index * setup->plan->n_params + k],
                   &failed);
    }
    for (int k = 0; k < setup->n_metrics; k++) {
        add_text(&text, &length, &capacity, ",", &failed);
        add_number(&text, &length, &capacity, result->metrics[k], &failed);
    }
    snprintf(buf, sizeof buf, ",%s,%ld,", result->ok ? "ok" : "failed", result->steps);
    add_text(&text, &length, &capacity, buf, &failed);
    if (result->error) { /* quoted, its quotes doubled */
        add_text(&text, &length, &capacity, "\"", &failed);
        for (const char *c = result->error; *c; c++) {
            char one[3] = {*c, *c == '"' ? '"' : '\0', '\0'};
            add_text(&text, &length, &capacity, one, &failed);
        }
        add_text(&text, &length, &capacity, "\"", &failed);
    }
    if (failed) {
        free(text);
        return NULL;
    }
    return text;
}

/* The header line (no newline), malloc'd. */
static char *format_header(const SweepSetup *setup)
{
    char *text = NULL;
    size_t length = 0, capacity = 0;
    int failed = 0;
    add_text(&text, &length, &capacity, "run", &failed);
    for (int k = 0; k < setup->plan->n_params; k++) {
        add_text(&text, &length, &capacity, ",", &failed);
        add_text(&text, &length, &capacity, setup->plan->names[k], &failed);
    }
    for (int k = 0; k < setup->n_metrics; k++) {
        const char *equals = strchr(setup->metric_texts[k], '=');
        char name[256];
        snprintf(name, sizeof name, ",%.*s", (int)(equals - setup->metric_texts[k]),
                 setup->metric_texts[k]);
        add_text(&text, &length, &capacity, name, &failed);
    }
    add_text(&text, &length, &capacity, ",status,steps,error", &failed);
    if (failed) {
        free(text);
        return NULL;
    }
    return text;
}

/* ---- Where the rows go ---- */

typedef struct {
    const SweepSetup *setup;
    long n_runs;
    char **rows;          /* per run: its row, once known (resumed or done) */
    unsigned char *okay;  /* per run: 1 if it reached t_end */
    long n_known, n_failed, n_resumed;
    FILE *out;            /* the table as it grows: appended rows (a file) or in order (stdout) */
    int to_stdout;
    int in_order;         /* the rows written in input order as they come: stdout, a pipe */
    long next_in_order;   /* stdout: the next run to write */
    const char *path;
    double started;
    int progress;
    int write_failed;
} Sink;

static void show_progress(Sink *sink, int last)
{
    if (!sink->progress) return;
    long done = sink->n_known - sink->n_resumed, to_do = sink->n_runs - sink->n_resumed;
    double elapsed = cli_now_seconds() - sink->started;
    char left[64] = "";
    if (done > 0 && done < to_do) {
        double seconds = elapsed / (double)done * (double)(to_do - done);
        snprintf(left, sizeof left, ", %.0f:%02.0f left", floor(seconds / 60),
                 fmod(floor(seconds), 60));
    }
    fprintf(stderr, "\rsweep: %ld/%ld runs, %ld failed%s   %s", done, to_do, sink->n_failed, left,
            last ? "\n" : "");
}

/* Takes a finished run's row (the sink frees it). 0, or -1 when the table cannot be written. */
static int deliver(void *user, long index, char *row, int ok)
{
    Sink *sink = user;
    if (!row) return cli_message("out of memory"), -1;
    sink->rows[index] = row;
    sink->okay[index] = (unsigned char)ok;
    sink->n_known++;
    sink->n_failed += !ok;
    if (sink->in_order) {
        while (sink->next_in_order < sink->n_runs && sink->rows[sink->next_in_order])
            if (fprintf(sink->out, "%s\n", sink->rows[sink->next_in_order++]) < 0)
                sink->write_failed = 1;
    } else if (fprintf(sink->out, "%s\n", row) < 0) {
        sink->write_failed = 1;
    }
    if (fflush(sink->out) != 0) sink->write_failed = 1;
    show_progress(sink, 0);
    if (sink->write_failed) {
        cli_message("cannot write the table%s%s: %s", sink->to_stdout ? "" : " to ",
                    sink->to_stdout ? "" : sink->path, strerror(errno));
        return -1;
    }
    return 0;
}

/* --resume: the rows of path that belong to this sweep (its header, a run number in range);
 * a last line cut short is dropped. 0, or -1 after the message. */
static int read_resumed(Sink *sink, const char *header)
{
    FILE *in = fopen(sink->path, "r");
    if (!in) {
        cli_message("--resume: cannot read %s: %s", sink->path, strerror(errno));
        return -1;
    }
    char *line = NULL;
    size_t capacity = 0;
    ssize_t n;
    long line_number = 0;
    int status = 0;
    while (status == 0 && (n = getline(&line, &capacity, in)) > 0) {
        line_number++;
        int whole = line[n - 1] == '\n';
        if (whole) line[--n] = '\0';
        if (line_number == 1) {
            if (strcmp(line, header) != 0) {
                fprintf(stderr, "%s:1: error: --resume: the header is not this sweep's (%s)\n",
                        sink->path, header);
                status = -1;
            }
            continue;
        }
        if (!whole) break; /* cut short by the stop */
        char *end;
        long run = strtol(line, &end, 10);
        if (end == line || *end != ',' || run < 1 || run > sink->n_runs) {
            fprintf(stderr, "%s:%ld: error: --resume: not a row of this sweep\n", sink->path,
                    line_number);
            status = -1;
            break;
        }
        if (sink->rows[run - 1]) continue; /* a run written twice: the first */
        if (!(sink->rows[run - 1] = strdup(line))) {
            cli_message("out of memory");
            status = -1;
            break;
        }
        sink->okay[run - 1] = strstr(line, ",ok,") != NULL;
        sink->n_known++;
        sink->n_resumed++;
    }
    free(line);
    fclose(in);
    return status;
}

/* The finished table in input order: path written through path.tmp and a rename. */
static int write_in_order(Sink *sink, const char *header)
{
    size_t size = strlen(sink->path) + 8;
    char *temporary = malloc(size);
    if (!temporary) return cli_message("out of memory"), -1;
    snprintf(temporary, size, "%s.tmp", sink->path);
    FILE *out = fopen(temporary, "w");
    int failed = !out || fprintf(out, "%s\n", header) < 0;
    for (long r = 0; r < sink->n_runs && !failed; r++)
        failed = sink->rows[r] && fprintf(out, "%s\n", sink->rows[r]) < 0;
    if (out) failed |= fclose(out) != 0;
    if (!failed) failed = rename(temporary, sink->path) != 0;
    if (failed) {
        cli_message("cannot write %s: %s (the rows so far are in it, in the order they ended)",
                    sink->path, strerror(errno));
        remove(temporary);
    }
    free(temporary);
    return failed ? -1 : 0;
}

/* ---- Threads ---- */

typedef struct {
    const SweepSchedule *schedule;
    pthread_mutex_t lock;
    pthread_cond_t finished; /* a run is done, or a worker stopped */
    long next;               /* the next run to hand out */
    long *done;              /* the runs done, in the order they ended */
    char **rows;
    unsigned char *ok;
    long n_done, n_taken;
    int workers_running, fatal;
    char why[512];
} Threads;

static void *thread_main(void *arg)
{
    Threads *th = arg;
    const SweepSchedule *schedule = th->schedule;
    const SweepSetup *setup = schedule->setup;
    char why[512];
    SweepWorker *worker = sweep_worker_new(setup, 0, why, sizeof why);
    double *metrics = calloc((size_t)setup->n_metrics + 1, sizeof(double));
    int fatal = !worker || !metrics;
    for (;;) {
        pthread_mutex_lock(&th->lock);
        long index = -1;
        while (!fatal && !th->fatal && th->next < setup->plan->n_runs) {
            long r = th->next++;
            if (!schedule->skip || !schedule->skip[r]) {
                index = r;
                break;
            }
        }
        pthread_mutex_unlock(&th->lock);
        if (index < 0) break;
        SweepResult result = {.metrics = metrics};
        char *row = NULL;
        if (sweep_worker_run(worker, index, &result) < 0 ||
            !(row = sweep_format_row(setup, index, &result))) {
            snprintf(why, sizeof why, "out of memory");
            fatal = 1;
        }
        free(result.error);
        pthread_mutex_lock(&th->lock);
        if (row) {
            th->rows[index] = row;
            th->ok[index] = (unsigned char)result.ok;
            th->done[th->n_done++] = index;
        }
        pthread_cond_signal(&th->finished);
        pthread_mutex_unlock(&th->lock);
        if (fatal) break;
    }
    pthread_mutex_lock(&th->lock);
    if (fatal && !th->fatal) {
        th->fatal = 1;
        snprintf(th->why, sizeof th->why, "%s", why);
    }
    th->workers_running--;
    pthread_cond_signal(&th->finished);
    pthread_mutex_unlock(&th->lock);
    free(metrics);
    sweep_worker_free(worker);
    return NULL;
}

static int run_on_threads(SweepSchedule *schedule)
{
    const SweepSetup *setup = schedule->setup;
    long n_runs = setup->plan->n_runs, to_do = 0;
    for (long r = 0; r < n_runs; r++) to_do += !schedule->skip || !schedule->skip[r];
    int n_threads = schedule->jobs < to_do ? schedule->jobs : (int)to_do;
    if (n_threads == 0) return 0;
    Threads th = {.schedule = schedule};
    th.done = malloc((size_t)n_runs * sizeof *th.done);
    th.rows = calloc((size_t)n_runs, sizeof *th.rows);
    th.ok = calloc((size_t)n_runs, 1);
    pthread_t *threads = calloc((size_t)n_threads, sizeof *threads);
    if (!th.done || !th.rows || !th.ok || !threads) {
        free(th.done), free(th.rows), free(th.ok), free(threads);
        snprintf(schedule->why, sizeof schedule->why, "out of memory");
        return -1;
    }
    pthread_mutex_init(&th.lock, NULL);
    pthread_cond_init(&th.finished, NULL);
    int started = 0;
    pthread_mutex_lock(&th.lock);
    for (; started < n_threads; started++) {
        if (pthread_create(&threads[started], NULL, thread_main, &th) != 0) break;
        th.workers_running++;
    }
    int status = started > 0 ? 0 : -1;
    if (started == 0) snprintf(schedule->why, sizeof schedule->why, "cannot start a thread");
    long delivered = 0;
    while (status == 0) {
        while (delivered == th.n_done && th.workers_running > 0)
            pthread_cond_wait(&th.finished, &th.lock);
        if (delivered == th.n_done) break; /* every worker has stopped */
        long index = th.done[delivered++];
        char *row = th.rows[index];
        th.rows[index] = NULL;
        pthread_mutex_unlock(&th.lock);
        int failed = schedule->deliver(schedule->user, index, row, th.ok[index]) < 0;
        pthread_mutex_lock(&th.lock);
        if (failed) {
            th.fatal = 1; /* the workers stop after their run */
            status = -1;
            snprintf(schedule->why, sizeof schedule->why, "the table cannot be written");
        }
    }
    if (status == 0 && th.fatal) {
        status = -1;
        snprintf(schedule->why, sizeof schedule->why, "%s", th.why);
    }
    pthread_mutex_unlock(&th.lock);
    for (int k = 0; k < started; k++) pthread_join(threads[k], NULL);
    for (long r = 0; r < n_runs; r++) free(th.rows[r]);
    pthread_mutex_destroy(&th.lock);
    pthread_cond_destroy(&th.finished);
    free(th.done), free(th.rows), free(th.ok), free(threads);
    return status;
}

/* ---- The command ---- */

int cmd_sweep(int argc, char **argv)
{
    SweepArgs args = {0};
    if (parse_args(argc, argv, &args) < 0) {
        args_free(&args);
        return CLI_EXIT_USAGE;
    }
    if (args.help) {
        args_free(&args);
        return cli_print_usage(cmd_sweep_usage);
    }
    SweepSetup setup = {.path = args.path, .fixed = args.fixed, .fixed_exprs = args.fixed_exprs,
                        .n_fixed = args.n_fixed, .plan = &args.plan,
                        .metric_texts = args.metrics, .n_metrics = args.n_metrics};
    bg_sim_options_init(&setup.sim);
    setup.sim.t_end = args.t_end;
    setup.sim.dt = args.dt;
    setup.sim.rtol = args.rtol;
    setup.sim.atol = args.atol;
    int status = CLI_EXIT_INPUT;
    char why[512] = "";
    char *header = NULL;
    Sink sink = {.setup = &setup, .n_runs = args.plan.n_runs, .path = args.output};
    sink.rows = calloc((size_t)sink.n_runs + 1, sizeof *sink.rows);
    sink.okay = calloc((size_t)sink.n_runs + 1, 1);
    unsigned char *skip = calloc((size_t)sink.n_runs + 1, 1);
    int on_mpi = sweep_mpi && sweep_mpi->size() > 1;
    int rank_writes = !on_mpi || sweep_mpi->rank() == 0;
    /* the file, the names and the metrics checked once, before any run (and its warnings
     * printed once, by the rank that writes) */
    SweepWorker *first = sweep_worker_new(&setup, rank_writes, why, sizeof why);
    if (!first) {
        if (rank_writes) cli_message("%s", why);
        goto done;
    }
    sweep_worker_free(first);
    header = format_header(&setup);
    if (!sink.rows || !sink.okay || !skip || !header) {
        cli_message("out of memory");
        goto done;
    }
    SweepSchedule schedule = {&setup, skip, args.jobs, deliver, &sink, ""};
    if (rank_writes) {
        if (args.resume && read_resumed(&sink, header) < 0) goto done;
        for (long r = 0; r < sink.n_runs; r++) skip[r] = sink.rows[r] != NULL;
        sink.to_stdout = !args.output || strcmp(args.output, "-") == 0;
        struct stat info;
        if (sink.to_stdout) {
            sink.out = stdout;
        } else if (cli_same_file(args.output, args.path)) {
            cli_message("-o %s would overwrite the model", args.output);
            goto done;
        } else {
            sink.out = fopen(args.output, args.resume ? "a" : "w");
            if (!sink.out) {
                cli_message("cannot write %s: %s", args.output, strerror(errno));
                goto done;
            }
            /* a pipe or a device (-o /dev/null) gets the rows in order, and is not renamed
             * over at the end */
            if (fstat(fileno(sink.out), &info) == 0 && !S_ISREG(info.st_mode)) {
                if (args.resume) {
                    cli_message("--resume: %s is not a regular file", args.output);
                    goto done;
                }
                sink.in_order = 1;
            }
        }
        sink.in_order |= sink.to_stdout;
        if ((!args.resume || sink.to_stdout) && fprintf(sink.out, "%s\n", header) < 0) {
            cli_message("cannot write the table: %s", strerror(errno));
            goto done;
        }
        sink.started = cli_now_seconds();
        sink.progress = !args.quiet && isatty(2) && !(sink.to_stdout && isatty(1));
    }
    int ran = on_mpi ? sweep_mpi->distribute(&schedule) : run_on_threads(&schedule);
    if (!rank_writes) { /* an MPI worker rank: the table is rank 0's */
        status = ran < 0 ? CLI_EXIT_INPUT : CLI_EXIT_OK;
        if (ran < 0) cli_message("%s", schedule.why);
        goto done;
    }
    show_progress(&sink, 1);
    if (ran < 0) {
        cli_message("%s", schedule.why);
        goto done;
    }
    if (!sink.to_stdout) {
        if (fclose(sink.out) != 0) {
            sink.out = NULL;
            cli_message("cannot write %s: %s", args.output, strerror(errno));
            goto done;
        }
        sink.out = NULL;
        if (!sink.in_order && write_in_order(&sink, header) < 0) goto done;
    }
    if (args.plot && sweep_plot(&setup, sink.rows, sink.okay, args.plot) < 0) goto done;
    status = sink.to_stdout ? cli_finish_stdout(CLI_EXIT_OK) : CLI_EXIT_OK;
done:
    if (sink.out && sink.out != stdout) fclose(sink.out);
    for (long r = 0; sink.rows && r < sink.n_runs; r++) free(sink.rows[r]);
    free(sink.rows);
    free(sink.okay);
    free(skip);
    free(header);
    args_free(&args);
    return status;
}
