/* What the files of `bond sweep` share: the plan of runs (sweep_plan.c), the metrics over a
 * trajectory (sweep_metric.c), one run on a worker's own model (sweep_run.c), and the table
 * (cmd_sweep.c writes it; sweep_mpi.c, in bond-mpi only, hands the runs to MPI ranks). Not
 * installed.
 *
 * A sweep is a list of runs, each a value per swept parameter, in input order (the grid's first
 * axis slowest; random samples in the order drawn; a CSV's rows). Each run's result is one row
 * of the table, the same whichever worker, thread or rank ran it: a run reads nothing but its
 * own values, and every worker holds its own graph, system and model. */
#ifndef BG_CLI_SWEEP_H
#define BG_CLI_SWEEP_H

#include <stddef.h>
#include <stdint.h>

#include "bond.h"

/* ---- The plan (sweep_plan.c) ---- */
typedef struct {
    int n_params;
    char **names;   /* the swept parameters, in the table's order */
    long n_runs;
    double *values; /* n_runs x n_params, run-major */
    int random;     /* 1: drawn (--random), not a grid or a CSV's rows */
} SweepPlan;

void sweep_plan_free(SweepPlan *plan);
/* Adds --grid NAME=LO:HI:N (N >= 1 points, LO and HI included; N = 1: LO). 0, or -1 after a
 * usage error. The Cartesian product is made by sweep_plan_finish_grid. */
int sweep_plan_add_grid(SweepPlan *plan, const char *text);
/* Adds --random NAME=LO:HI (uniform on [LO, HI]). 0, or -1 after a usage error. */
int sweep_plan_add_random(SweepPlan *plan, const char *text);
/* The runs: grid axes crossed (the first slowest), or samples runs of the random axes (a Latin
 * hypercube with latin: each axis cut into samples equal strata, one point in each, the strata
 * in a random order per axis), drawn from seed. A plan may not mix grid and random axes.
 * 0, or -1 after a usage error. */
int sweep_plan_finish(SweepPlan *plan, long samples, uint64_t seed, int latin);
/* --from CSV: a header of parameter names, then one run per row. 0, or -1 after the message
 * (file:line). */
int sweep_plan_from_csv(SweepPlan *plan, const char *path);

/* ---- The metrics (sweep_metric.c) ----
 * NAME=EXPR over the trajectory's rows: an expression of numbers, the run's parameters and
 * aggregates of the columns (t, the states, the signals and outputs, H, P_supply, P_diss,
 * E_err, and the parameters):
 *   final(e), initial(e)        e at the last row, at the first
 *   max(e), min(e)              over the rows (max(a, b) with two arguments is the pointwise
 *                               function, inside or outside an aggregate)
 *   mean(e)                     the time average: integral(e) / (t_last - t_first)
 *   integral(e)                 over t, by the trapezoidal rule on the rows
 *   at(T, e)                    e at time T, linear between the rows around it (NaN outside)
 * e is any expression of the columns; aggregates do not nest. */
typedef struct SweepMetrics SweepMetrics;

/* Compiles the metrics texts (each "NAME=EXPR") for a model's columns and the parameters
 * param_names. NULL with why: the metric and what is wrong. */
SweepMetrics *sweep_metrics_new(const char *const *texts, int n, const BgModel *model,
                                const char *const *param_names, int n_params, char *why,
                                size_t why_size);
void sweep_metrics_free(SweepMetrics *metrics);
int sweep_metrics_count(const SweepMetrics *metrics);
const char *sweep_metrics_name(const SweepMetrics *metrics, int k);
/* A run: start, then every row, then the values (one per metric: NaN where there were no
 * rows). params: the values of param_names for this run. */
void sweep_metrics_start(SweepMetrics *metrics, const double *params);
void sweep_metrics_row(SweepMetrics *metrics, const double *row);
void sweep_metrics_finish(SweepMetrics *metrics, double *values);

/* ---- One run (sweep_run.c) ---- */
typedef struct {
    const char *path;           /* the model file */
    const BgSetting *fixed;     /* -p NAME=VALUE for every run */
    const char *const *fixed_exprs;
    int n_fixed;
    const SweepPlan *plan;
    const char *const *metric_texts;
    int n_metrics;
    BgSimOptions sim; /* t_end, dt, tolerances (its callbacks are the worker's) */
} SweepSetup;

typedef struct {
    int ok;         /* 1: the run reached t_end */
    long steps;     /* IDA's */
    double seconds; /* wall time of the run */
    double *metrics; /* n_metrics numbers (NaN for a failed run's) */
    char *error;     /* a failed run's first error, one line; NULL when ok */
} SweepResult;

typedef struct SweepWorker SweepWorker;

/* A worker's own graph and system (loaded from setup->path), compiled once with the file's
 * values to check the swept names and compile the metrics (the diagnostics printed when
 * print_diags: the first worker's). NULL with why. */
SweepWorker *sweep_worker_new(const SweepSetup *setup, int print_diags, char *why,
                              size_t why_size);
void sweep_worker_free(SweepWorker *worker);
/* Run index of the plan into result (whose metrics array the caller gives). 0; -1 only when
 * out of memory (a run that fails is a result, not an error). */
int sweep_worker_run(SweepWorker *worker, long index, SweepResult *result);
/* The metrics' names, after the first run compiled them (NULL before). */
const SweepMetrics *sweep_worker_metrics(const SweepWorker *worker);

/* ---- Spreading the runs: threads (cmd_sweep.c), or MPI ranks (sweep_mpi.c) ---- */
typedef struct {
    const SweepSetup *setup;
    const unsigned char *skip; /* per run: 1 when its row is known already (--resume) */
    int jobs;                  /* threads */
    /* Takes run index's row (malloc'd; the callee frees it), on the calling thread of the
     * schedule (rank 0's): 0, or -1 to stop the sweep. */
    int (*deliver)(void *user, long index, char *row, int ok);
    void *user;
    char why[512]; /* why the sweep stopped, when it returns -1 */
} SweepSchedule;

/* bond-mpi's (sweep_mpi.c sets it before main, from a constructor); NULL in bond. */
typedef struct {
    int (*rank)(void); /* MPI_Init on the first call of either */
    int (*size)(void);
    /* Rank 0 hands the runs out one at a time to whichever rank asks (a long run holds up only
     * its rank) and delivers each row; the other ranks run what they are given. 0, or -1 with
     * schedule->why. */
    int (*distribute)(SweepSchedule *schedule);
} SweepMpi;
extern const SweepMpi *sweep_mpi;

/* ---- The table (cmd_sweep.c) and its plot (sweep_plot.c) ---- */
/* The row of run index (no newline), malloc'd: the run's number, its values, the metrics, the
 * status ("ok" or "failed"), the steps and the error (a quoted CSV field). */
char *sweep_format_row(const SweepSetup *setup, long index, const SweepResult *result);
/* --plot: the first metric over the one swept parameter (a line) or the two (a map: one line
 * per value of the second when it is not a grid), from the table's rows (NULL: not run); the
 * failed runs left out. 0, or -1 after the message. */
int sweep_plot(const SweepSetup *setup, char *const *rows, const unsigned char *ok,
               const char *path);

#endif
