/* sweep_plan.c: the runs of a sweep: a grid, random samples (uniform or a Latin hypercube), or
 * the rows of a CSV. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "csv.h"
#include "sweep.h"

/* The axes as given, before sweep_plan_finish crosses or samples them: kept in the plan's
 * values as (lo, hi, n) triples until then. */
typedef struct {
    double lo, hi;
    long n; /* grid points; 0 for a random axis */
} Axis;

void sweep_plan_free(SweepPlan *plan)
{
    for (int k = 0; plan->names && k < plan->n_params; k++) free(plan->names[k]);
    free(plan->names);
    free(plan->values);
    memset(plan, 0, sizeof *plan);
}

/* Appends a parameter name (NAME of NAME=...) and its axis. 0, or -1 after a message. */
static int add_axis(SweepPlan *plan, const char *option, const char *text, Axis axis)
{
    const char *equals = strchr(text, '=');
    size_t length = equals ? (size_t)(equals - text) : 0;
    if (length == 0) return cli_usage_error("sweep", "%s '%s': expected NAME=...", option, text);
    for (int k = 0; k < plan->n_params; k++)
        if (strlen(plan->names[k]) == length && strncmp(plan->names[k], text, length) == 0)
            return cli_usage_error("sweep", "%s: parameter '%.*s' is swept twice", option,
                                   (int)length, text);
    char **names = realloc(plan->names, ((size_t)plan->n_params + 1) * sizeof *names);
    if (names) plan->names = names;
    double *values = realloc(plan->values, ((size_t)plan->n_params + 1) * sizeof(Axis));
    if (values) plan->values = values;
    char *name = names && values ? malloc(length + 1) : NULL;
    if (!name) {
        cli_message("out of memory");
        return -1;
    }
    memcpy(name, text, length);
    name[length] = '\0';
    plan->names[plan->n_params] = name;
    ((Axis *)plan->values)[plan->n_params++] = axis;
    return 0;
}

/* "LO:HI" or "LO:HI:N" after the '=' of text: the numbers. 0, or -1 after a usage error. */
static int parse_range(const char *option, const char *text, int with_count, Axis *axis)
{
    const char *equals = strchr(text, '=');
    char buf[256];
    if (!equals || strlen(equals + 1) >= sizeof buf)
        return cli_usage_error("sweep", "%s '%s': expected NAME=LO:HI%s", option, text,
                               with_count ? ":N" : "");
    strcpy(buf, equals + 1);
    char *parts[3] = {buf, NULL, NULL};
    int n_parts = 1;
    for (char *c = buf; *c; c++)
        if (*c == ':') {
            *c = '\0';
            if (n_parts < 3) parts[n_parts] = c + 1;
            n_parts++;
        }
    if (n_parts != (with_count ? 3 : 2) || cli_parse_number(parts[0], &axis->lo) < 0 ||
        cli_parse_number(parts[1], &axis->hi) < 0)
        return cli_usage_error("sweep", "%s '%s': expected NAME=LO:HI%s with numbers", option,
                               text, with_count ? ":N" : "");
    axis->n = 0;
    if (with_count) {
        double n = 0;
        if (cli_parse_number(parts[2], &n) < 0 || n < 1 || n > 1e7 || n != floor(n))
            return cli_usage_error("sweep", "%s '%s': N must be a whole number from 1 to 1e7",
                                   option, text);
        axis->n = (long)n;
    }
    return 0;
}

int sweep_plan_add_grid(SweepPlan *plan, const char *text)
{
    Axis axis;
    if (parse_range("--grid", text, 1, &axis) < 0) return -1;
    return add_axis(plan, "--grid", text, axis);
}

int sweep_plan_add_random(SweepPlan *plan, const char *text)
{
    Axis axis;
    if (parse_range("--random", text, 0, &axis) < 0) return -1;
    return add_axis(plan, "--random", text, axis);
}

/* xorshift64*: a stream fixed by its seed, the same on every machine. */
static uint64_t next_random(uint64_t *state)
{
    uint64_t x = *state;
    x ^= x >> 12;
    x ^= x << 25;
    x ^= x >> 27;
    *state = x;
    return x * UINT64_C(2685821657736338717);
}

/* A number in [0, 1), from the top 53 bits. */
static double uniform01(uint64_t *state)
{
    return (double)(next_random(state) >> 11) * 0x1.0p-53;
}

int sweep_plan_finish(SweepPlan *plan, long samples, uint64_t seed, int latin)
{
    int n = plan->n_params;
    if (n == 0) return cli_usage_error("sweep", "nothing to sweep: give --grid, --random or --from");
    Axis *axes = (Axis *)plan->values;
    int grid = 0, random = 0;
    for (int k = 0; k < n; k++) {
        if (axes[k].n > 0) grid++;
        else random++;
    }
    if (grid && random) return cli_usage_error("sweep", "--grid and --random do not mix");
    long n_runs = 1;
    if (grid) {
        for (int k = 0; k < n; k++) {
            if (n_runs > 100000000L / axes[k].n)
                return cli_usage_error("sweep", "the grid has more than 1e8 runs");
            n_runs *= axes[k].n;
        }
    } else {
        if (samples < 1) return cli_usage_error("sweep", "--random needs --samples N (N >= 1)");
        n_runs = samples;
    }
    double *values = malloc((size_t)n_runs * (size_t)n * sizeof(double) + sizeof(double));
    long *order = latin ? malloc((size_t)n_runs * sizeof(long)) : NULL;
    if (!values || (latin && !order)) {
        free(values);
        free(order);
        cli_message("out of memory");
        return -1;
    }
    uint64_t state = seed ? seed : UINT64_C(0x9e3779b97f4a7c15);
    if (grid) {
        for (long r = 0; r < n_runs; r++) {
            long rest = r;
            for (int k = n - 1; k >= 0; k--) { /* the last axis fastest */
                long i = rest % axes[k].n;
                rest /= axes[k].n;
                double step = axes[k].n > 1 ? (axes[k].hi - axes[k].lo) / (double)(axes[k].n - 1) : 0;
                /* the last point exactly HI, not LO + (N-1) step rounded */
                values[r * n + k] = i == axes[k].n - 1 && axes[k].n > 1 ? axes[k].hi
                                                                         : axes[k].lo + (double)i * step;
            }
        }
    } else if (latin) {
        for (int k = 0; k < n; k++) {
            for (long r = 0; r < n_runs; r++) order[r] = r;
            for (long r = n_runs - 1; r > 0; r--) { /* Fisher-Yates */
                long j = (long)(next_random(&state) % (uint64_t)(r + 1));
                long swap = order[r];
                order[r] = order[j];
                order[j] = swap;
            }
            for (long r = 0; r < n_runs; r++)
                values[r * n + k] = axes[k].lo + (axes[k].hi - axes[k].lo) *
                                                     ((double)order[r] + uniform01(&state)) /
                                                     (double)n_runs;
        }
    } else {
        for (long r = 0; r < n_runs; r++)
            for (int k = 0; k < n; k++)
                values[r * n + k] = axes[k].lo + (axes[k].hi - axes[k].lo) * uniform01(&state);
    }
    free(order);
    free(plan->values);
    plan->values = values;
    plan->n_runs = n_runs;
    plan->random = random > 0;
    return 0;
}

int sweep_plan_from_csv(SweepPlan *plan, const char *path)
{
    CsvTable table = {0};
    int status = -1;
    if (csv_table_read(path, &table) < 0) goto done;
    plan->names = calloc((size_t)table.n_columns + 1, sizeof *plan->names);
    plan->values = malloc(table.n_rows * (size_t)table.n_columns * sizeof(double) + sizeof(double));
    if (!plan->names || !plan->values) {
        cli_message("out of memory");
        goto done;
    }
    for (int c = 0; c < table.n_columns; c++) {
        if (!(plan->names[c] = strdup(table.names[c]))) {
            cli_message("out of memory");
            goto done;
        }
        plan->n_params = c + 1;
    }
    memcpy(plan->values, table.rows, table.n_rows * (size_t)table.n_columns * sizeof(double));
    plan->n_runs = (long)table.n_rows;
    status = 0;
done:
    csv_table_free(&table);
    return status;
}
