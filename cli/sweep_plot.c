/* sweep_plot.c: `bond sweep --plot OUT`: the first metric over the swept parameters, with the
 * plotting of `bond plot` (plot.c). One parameter: a line (a grid) or marks (samples). Two: a
 * heat map, on the grid's own points, or for samples on a 20 x 20 grid of cells, each the mean
 * of the runs in it. More than two: marks over the first. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "plot.h"
#include "sweep.h"

enum { SAMPLE_CELLS = 20 };

/* Field k of a table row, as a number (NaN when it is not one). */
static double field_number(const char *row, int k)
{
    for (int i = 0; i < k && row; i++) {
        row = strchr(row, ',');
        if (row) row++;
    }
    if (!row) return NAN;
    char *end;
    double v = strtod(row, &end);
    return end == row || (*end && *end != ',') ? NAN : v;
}

static int compare_doubles(const void *a, const void *b)
{
    double p = *(const double *)a, q = *(const double *)b;
    return (p > q) - (p < q);
}

/* The distinct values of v (n), sorted, into out; their count. */
static int distinct(const double *v, long n, double *out)
{
    memcpy(out, v, (size_t)n * sizeof *v);
    qsort(out, (size_t)n, sizeof *out, compare_doubles);
    int m = 0;
    for (long i = 0; i < n; i++)
        if (m == 0 || out[i] != out[m - 1]) out[m++] = out[i];
    return m;
}

/* 1 if v[0 .. n) are evenly spaced (to rounding). */
static int evenly_spaced(const double *v, int n)
{
    if (n < 3) return 1;
    double step = (v[n - 1] - v[0]) / (n - 1);
    for (int i = 1; i < n; i++)
        if (fabs(v[i] - v[0] - i * step) > 1e-9 * (fabs(v[0]) + fabs(v[n - 1]) + fabs(step)))
            return 0;
    return 1;
}

static int index_of(const double *v, int n, double x)
{
    for (int i = 0; i < n; i++)
        if (v[i] == x) return i;
    return -1;
}

int sweep_plot(const SweepSetup *setup, char *const *rows, const unsigned char *ok,
               const char *path)
{
    const SweepPlan *plan = setup->plan;
    if (setup->n_metrics == 0) {
        cli_message("--plot: no --metric to draw");
        return -1;
    }
    long n = plan->n_runs;
    int np = plan->n_params;
    const char *metric = setup->metric_texts[0];
    char metric_name[256];
    snprintf(metric_name, sizeof metric_name, "%.*s", (int)(strchr(metric, '=') - metric), metric);
    double *x = malloc((size_t)n * sizeof *x + 8), *y = malloc((size_t)n * sizeof *y + 8);
    double *z = malloc((size_t)n * sizeof *z + 8);
    double *xs = malloc((size_t)n * sizeof *xs + 8), *ys = malloc((size_t)n * sizeof *ys + 8);
    PlotFigure *figure = plot_figure_new();
    int status = -1;
    if (!x || !y || !z || !xs || !ys || !figure) {
        cli_message("out of memory");
        goto done;
    }
    long m = 0; /* the runs that ended well */
    for (long r = 0; r < n; r++) {
        if (!rows[r] || !ok[r]) continue;
        x[m] = plan->values[r * np];
        y[m] = np > 1 ? plan->values[r * np + 1] : 0;
        z[m] = field_number(rows[r], 1 + np);
        m++;
    }
    char *x_label = plot_name_label(plan->names[0], NULL);
    char *y_label = plot_name_label(np > 1 ? plan->names[1] : metric_name, NULL);
    char *z_label = plot_name_label(metric_name, NULL);
    int panel = x_label && y_label && z_label ? plot_add_panel(figure, NULL, x_label, y_label, 0) : -1;
    int failed = panel < 0;
    if (!failed && np == 2 && m > 0) {
        int nx = distinct(x, m, xs), ny = distinct(y, m, ys);
        int grid = (long)nx * ny == m && evenly_spaced(xs, nx) && evenly_spaced(ys, ny);
        double *cells = NULL, *counts = NULL;
        if (!grid) { /* samples: the mean of each of SAMPLE_CELLS^2 cells */
            double x0 = xs[0], x1 = xs[nx - 1], y0 = ys[0], y1 = ys[ny - 1];
            nx = ny = SAMPLE_CELLS;
            for (int i = 0; i < nx; i++) xs[i] = x0 + (x1 - x0) * (i + 0.5) / nx;
            for (int j = 0; j < ny; j++) ys[j] = y0 + (y1 - y0) * (j + 0.5) / ny;
            cells = calloc((size_t)nx * ny, sizeof *cells);
            counts = calloc((size_t)nx * ny, sizeof *counts);
            failed = !cells || !counts;
            for (long k = 0; k < m && !failed; k++) {
                int i = x1 > x0 ? (int)((x[k] - x0) / (x1 - x0) * nx) : 0;
                int j = y1 > y0 ? (int)((y[k] - y0) / (y1 - y0) * ny) : 0;
                i = i < 0 ? 0 : i >= nx ? nx - 1 : i;
                j = j < 0 ? 0 : j >= ny ? ny - 1 : j;
                if (isfinite(z[k])) cells[i * ny + j] += z[k], counts[i * ny + j]++;
            }
            for (int k = 0; k < nx * ny && !failed; k++)
                cells[k] = counts[k] > 0 ? cells[k] / counts[k] : NAN;
        } else {
            cells = malloc((size_t)nx * ny * sizeof *cells);
            failed = !cells;
            for (int k = 0; k < nx * ny && !failed; k++) cells[k] = NAN;
            for (long k = 0; k < m && !failed; k++)
                cells[index_of(xs, nx, x[k]) * ny + index_of(ys, ny, y[k])] = z[k];
        }
        if (!failed) failed = plot_set_map(figure, panel, xs, nx, ys, ny, cells, z_label) < 0;
        free(cells);
        free(counts);
    } else if (!failed) {
        /* a line through a grid's points in order of x; marks for samples or more axes */
        int line = np == 1 && !plan->random;
        if (line) {
            long *order = malloc((size_t)(m ? m : 1) * sizeof *order);
            failed = !order;
            for (long k = 0; k < m && !failed; k++) order[k] = k;
            for (long k = 1; k < m && !failed; k++) /* insertion: a grid is sorted already */
                for (long j = k; j > 0 && x[order[j - 1]] > x[order[j]]; j--) {
                    long swap = order[j];
                    order[j] = order[j - 1];
                    order[j - 1] = swap;
                }
            for (long k = 0; k < m && !failed; k++) xs[k] = x[order[k]], ys[k] = z[order[k]];
            free(order);
        } else {
            memcpy(xs, x, (size_t)m * sizeof *xs);
            memcpy(ys, z, (size_t)m * sizeof *ys);
        }
        if (!failed)
            failed = plot_add_series(figure, panel, NULL, xs, ys, (size_t)m,
                                     line ? PLOT_LINE : PLOT_CROSSES) < 0;
    }
    free(x_label);
    free(y_label);
    free(z_label);
    if (failed) {
        cli_message("out of memory");
        goto done;
    }
    char error[512];
    if (plot_write_file(figure, path, (PlotFormat)plot_format_of_path(path), error, sizeof error) < 0) {
        cli_message("--plot %s: %s", path, error);
        goto done;
    }
    status = 0;
done:
    free(x), free(y), free(z), free(xs), free(ys);
    plot_figure_free(figure);
    return status;
}
