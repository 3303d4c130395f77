/* sweep_run.c: one run of a sweep on a worker's own graph, system and model. A worker (a
 * thread, or an MPI rank) loads the file and compiles it once, with runtime parameters
 * (bg_model_compile_runtime); each run sets the swept values (bg_model_set_param, no compile)
 * and simulates, the metrics fed row by row. A swept parameter that is derived (a part's
 * parameter a composite sets from its own) cannot be set: then each run compiles the system
 * with the run's values instead, as an override replaces the derivation. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "sweep.h"

struct SweepWorker {
    const SweepSetup *setup;
    BgGraph *graph;
    BgSystem *system;
    int n_params; /* the graph's, for the metrics */
    const char **param_names;
    double *param_values;
    SweepMetrics *metrics;
    BgModel *model;      /* runtime parameters, kept across runs; NULL: a compile per run */
    BgSetting *settings; /* the fixed ones, then the run's */
    const char **exprs;
    double *metric_values;
};

void sweep_worker_free(SweepWorker *w)
{
    if (!w) return;
    sweep_metrics_free(w->metrics);
    bg_model_free(w->model);
    bg_system_free(w->system);
    bg_graph_free(w->graph);
    free(w->param_names);
    free(w->param_values);
    free(w->settings);
    free(w->exprs);
    free(w->metric_values);
    free(w);
}

/* The first error of diags, one line, into out. */
static void first_error(const BgDiags *diags, char *out, size_t size)
{
    snprintf(out, size, "failed (no reason given)");
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        if (diag->severity != BG_ERROR) continue;
        bg_diag_format(diag, out, size);
        for (char *c = out; *c; c++)
            if (*c == '\n' || *c == '\r') *c = ' ';
        return;
    }
}

/* The model of run index (-1: the file's values with the fixed settings). NULL with diags. */
static BgModel *compile_run(SweepWorker *w, long index, BgDiags *diags)
{
    const SweepSetup *s = w->setup;
    int n = s->n_fixed;
    for (int k = 0; k < s->n_fixed; k++) {
        w->settings[k] = s->fixed[k];
        w->exprs[k] = s->fixed_exprs ? s->fixed_exprs[k] : NULL;
    }
    if (index >= 0)
        for (int k = 0; k < s->plan->n_params; k++, n++) {
            w->settings[n] = (BgSetting){s->plan->names[k],
                                         s->plan->values[index * s->plan->n_params + k]};
            w->exprs[n] = NULL;
        }
    return index < 0 ? bg_model_compile_runtime(w->system, w->settings, w->exprs, n, NULL, 0, diags)
                     : bg_model_compile_with(w->system, w->settings, w->exprs, n, NULL, 0, diags);
}

SweepWorker *sweep_worker_new(const SweepSetup *setup, int print_diags, char *why,
                              size_t why_size)
{
    SweepWorker *w = calloc(1, sizeof *w);
    BgDiags *diags = bg_diags_new();
    if (!w || !diags) {
        free(w);
        bg_diags_free(diags);
        snprintf(why, why_size, "out of memory");
        return NULL;
    }
    w->setup = setup;
    BgModel *model = NULL;
    w->graph = cli_load_graph(setup->path, diags);
    w->system = w->graph ? bg_system_build(w->graph, diags) : NULL;
    int n_settings = setup->n_fixed + setup->plan->n_params;
    w->settings = calloc((size_t)n_settings + 1, sizeof *w->settings);
    w->exprs = calloc((size_t)n_settings + 1, sizeof *w->exprs);
    w->metric_values = calloc((size_t)setup->n_metrics + 1, sizeof(double));
    if (w->system && w->settings && w->exprs && w->metric_values) {
        w->n_params = bg_graph_n_params(w->graph);
        w->param_names = calloc((size_t)w->n_params + 1, sizeof *w->param_names);
        w->param_values = calloc((size_t)w->n_params + 1, sizeof(double));
        for (int p = 0; w->param_names && p < w->n_params; p++)
            w->param_names[p] = bg_graph_param_name(w->graph, p);
        /* the file's values: the names checked, and the metrics compiled for its columns */
        model = w->param_names && w->param_values ? compile_run(w, -1, diags) : NULL;
    }
    if (!model) {
        first_error(diags, why, why_size);
        if (!w->system && bg_diags_count(diags) == 0) snprintf(why, why_size, "out of memory");
        if (print_diags) cli_print_diags(diags);
        bg_diags_free(diags);
        sweep_worker_free(w);
        return NULL;
    }
    int settable = 1;
    for (int k = 0; k < setup->plan->n_params; k++) {
        double value;
        if (bg_model_param(model, setup->plan->names[k], &value) < 0) {
            snprintf(why, why_size, "'%s' is not a parameter of %s", setup->plan->names[k],
                     cli_display_name(setup->path));
            bg_model_free(model);
            bg_diags_free(diags);
            sweep_worker_free(w);
            return NULL;
        }
        for (int p = 0; p < bg_model_n_params(model); p++)
            if (strcmp(bg_model_param_name(model, p), setup->plan->names[k]) == 0 &&
                bg_model_param_derived(model, p) == 1)
                settable = 0;
    }
    if (print_diags) cli_print_diags(diags); /* the file's warnings, once */
    w->metrics = sweep_metrics_new(setup->metric_texts, setup->n_metrics, model, w->param_names,
                                   w->n_params, why, why_size);
    if (settable) w->model = model;
    else bg_model_free(model);
    bg_diags_free(diags);
    if (!w->metrics) {
        sweep_worker_free(w);
        return NULL;
    }
    return w;
}

const SweepMetrics *sweep_worker_metrics(const SweepWorker *w)
{
    return w->metrics;
}

static int on_row(void *user, const double *row, int n_columns)
{
    (void)n_columns;
    sweep_metrics_row(user, row);
    return 0;
}

int sweep_worker_run(SweepWorker *w, long index, SweepResult *result)
{
    const SweepSetup *s = w->setup;
    double started = cli_now_seconds();
    result->ok = 0;
    result->steps = 0;
    result->error = NULL;
    for (int k = 0; k < s->n_metrics; k++) result->metrics[k] = NAN;
    BgDiags *diags = bg_diags_new();
    if (!diags) return -1;
    BgModel *model = w->model;
    if (model) {
        for (int k = 0; k < s->plan->n_params && model; k++)
            if (bg_model_set_param(model, s->plan->names[k],
                                   s->plan->values[index * s->plan->n_params + k], diags) < 0)
                model = NULL;
    } else {
        model = compile_run(w, index, diags);
    }
    char error[1024] = "";
    if (model) {
        for (int p = 0; p < w->n_params; p++)
            if (bg_model_param(model, w->param_names[p], &w->param_values[p]) < 0)
                w->param_values[p] = NAN;
        sweep_metrics_start(w->metrics, w->param_values);
        BgSimOptions options = s->sim;
        options.on_row = on_row;
        options.on_progress = NULL;
        options.user = w->metrics;
        BgSimStats stats = {0};
        BgStatus status = bg_simulate(model, &options, &stats, diags);
        result->steps = stats.steps;
        result->ok = status == BG_OK;
        if (result->ok) sweep_metrics_finish(w->metrics, result->metrics);
        else first_error(diags, error, sizeof error);
        if (model != w->model) bg_model_free(model);
    } else {
        first_error(diags, error, sizeof error);
    }
    bg_diags_free(diags);
    result->seconds = cli_now_seconds() - started;
    if (!result->ok && !(result->error = strdup(error))) return -1;
    return 0;
}
