/* The simulation stage: runs IDA (SUNDIALS) on a compiled model and hands each output row to
 * the caller. A model is one of two forms. An explicit ODE dx/dt = f(t, x) goes to IDA as the
 * residual F(t, y, y') = y' - f(t, y) with the iteration matrix dF/dy + cj dF/dy' = cj I - df/dy.
 * A DAE, y holding the states and then the algebraic unknowns, gives its residual
 * F(t, y, y') = 0 and the entries of dF/dy + cj dF/dy' itself, and starts from initial values
 * made consistent before the first step (a Newton on the algebraic unknowns, then IDACalcIC).
 * Either matrix is solved densely for small models and with KLU for large ones.
 *
 * Each call of bg_simulate owns everything it uses (SUNContext, vectors, matrix, linear solver,
 * IDA memory, the model's scratch), so runs of one read-only model never interfere and may even
 * nest. The residual and Jacobian callbacks allocate nothing: their buffers are made before the
 * first step. SUNDIALS never prints: its error handler writes IDA's message into the run, and the
 * message ends up in a diagnostic. This is the only file that talks to SUNDIALS, so the
 * differences between SUNDIALS 6.x (Debian 12) and 7.x live here, behind SUNDIALS_VERSION_MAJOR.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <idas/idas.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_types.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>

#include "internal.h"
#include "nvector.h"

/* The model evaluates in double and the callbacks hand IDA's arrays straight to it. */
#if !defined(SUNDIALS_DOUBLE_PRECISION)
#error "libbond needs SUNDIALS built in double precision"
#endif

/* Above this many unknowns AUTO picks KLU: a dense LU costs n^3/3 per Jacobian and n^2 memory,
 * while bond-graph Jacobians are sparse (a state only sees its neighbours in the graph). */
#define DENSE_MAX_UNKNOWNS 100

/* IDA's limit on internal steps per IDASolve call, that is per output interval. Large on
 * purpose: a run that needs more between two output rows is stuck, not merely slow. */
#define MAX_STEPS_PER_OUTPUT 100000L

/* More output rows than this is a mistyped dt, not a request. */
#define MAX_OUTPUT_ROWS 1e9

/* Output times k*dt that land within this relative distance of t_end count as t_end, so that
 * t_end = 10, dt = 0.1 (t_end/dt = 100.00000000000001 in binary) gives 101 rows, not 102. */
#define OUTPUT_TIME_SLACK 1e-9

/* What a callback found not finite: which of the model's outputs, and its value. */
typedef enum {
    FAILED_NONE,
    FAILED_RESIDUAL,
    FAILED_JACOBIAN,
    FAILED_AUDIT,
    FAILED_AUDIT_JACOBIAN,
    FAILED_SWITCH
} FailedKind;
typedef struct {
    FailedKind kind;
    int index; /* the residual's row, the Jacobian's entry, the switch function */
    double value;
} EvalFailure;

typedef struct {
    const BgModel *model;
    BgWork *work;
    double *jac_values; /* nnz numbers, filled by bg_work_jacobian or bg_work_dae_jacobian */
    double *row;        /* n_columns numbers */
    int sparse;
    /* The form solved: a DAE (F(t, y, y') = 0 with the model's own Jacobian entries), or an
     * explicit ODE (y' - f with cj I - df/dy). n unknowns, a pattern of nnz entries. */
    int dae;
    int n, nnz;
    const int *colptr, *rows;
    /* IDA's unknowns: the model's n, then the energy audit's integral E (E' = P_supply -
     * P_diss) when there are states. E is one of IDA's unknowns rather than a quadrature so
     * that IDA's order selection sees it, not only its error test: a state that moves
     * linearly gives order selection nothing to go on, and IDA kept order 1, whose error in E
     * (quadratic) then held its steps to ~1e-4 (56271 steps where 39 do for the states). Its
     * Jacobian row is the model's (bg_work_audit_jacobian, on audit_columns) and cj on the
     * diagonal: with cj alone, Newton's correction for E lagged by dP/dy' cj dy each iteration
     * where P reads a rate, and IDA's convergence test took that for divergence. */
    int n_ida, audit_index;
    int audit_nnz;
    const int *audit_columns;
    double *audit_values; /* audit_nnz numbers, filled by bg_work_audit_jacobian */
    double rtol, atol;

    /* The code of the error that stopped the set-up, reported in the diagnostics; bg_simulate
     * returns it. */
    BgStatus failure;

    /* What SUNDIALS said, captured by the error handler instead of printed. */
    char ida_error[512];
    char ida_warning[512];
    long n_warnings;

    /* Non-finite residuals or Jacobian entries seen by the callbacks: IDA only learns
     * "recoverable failure", so the diagnostic adds where the model itself broke down. */
    long eval_failures;
    double eval_failure_t;
    EvalFailure eval_failure; /* the last one: what was not finite */

    SUNContext context;
    N_Vector y, yp; /* n_ida numbers; y[audit_index], the integral of P_supply - P_diss */
    double t0;             /* the start: options->t_start */
    double h0;             /* H at the start */
    double max_energy_error, max_energy; /* over the rows so far */
    SUNMatrix matrix;
    SUNLinearSolver linear_solver;
    void *ida;

    /* Switched laws: the switch functions at an event and their crossings (IDAGetRootInfo) */
    double *switch_values;
    int *crossing;
    long n_events;
    BgSimStats before; /* IDA's counters before its last restart (IDAReInit clears them) */
} SimRun;

/* ---- Callbacks (no allocation in here) ---------------------------------------------------- */

/* The first of values[0..n) that is not finite, or -1. */
static int first_not_finite(const double *values, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(values[i])) return i;
    return -1;
}

/* A callback's outputs were not finite: counted, and the first kept for the message. */
static void note_failure(SimRun *run, double t, FailedKind kind, const double *values, int n)
{
    int i = first_not_finite(values, n);
    run->eval_failures++;
    run->eval_failure_t = t;
    run->eval_failure = (EvalFailure){kind, i, i >= 0 ? values[i] : NAN};
}

/* F, the DAE's residual or y' - f(t, y), written by the model's native kernel or its tape
 * (compile.c, the same bits) straight into IDA's vector. A non-finite F is reported as
 * recoverable (1): IDA then retries with a smaller step, which is right when a trial step
 * overshot into a region where the model is undefined (a square root of a negative number, an
 * overflow). If the model stays broken IDA itself gives up after a bounded number of retries
 * (IDA_REP_RES_ERR, IDA_CONV_FAIL or, on the very first call, IDA_FIRST_RES_FAIL), so we never
 * need to escalate to -1 ourselves. */
static int residual_fn(sunrealtype t, N_Vector y, N_Vector yp, N_Vector res, void *user)
{
    SimRun *run = user;
    const double *state = N_VGetArrayPointer(y);
    const double *rate = N_VGetArrayPointer(yp);
    double *out = N_VGetArrayPointer(res);
    int status = run->dae ? bg_work_residual(run->model, run->work, t, state, rate, out)
                          : bg_work_ode_residual(run->model, run->work, t, state, rate, out);
    if (status < 0) {
        note_failure(run, t, FAILED_RESIDUAL, out, run->n);
        return 1;
    }
    if (run->n_ida > run->n) {
        /* A power that is not finite is a recoverable failure, like a residual that is not. */
        double power[2];
        if (bg_work_audit(run->model, run->work, t, state, rate, power) < 0) {
            note_failure(run, t, FAILED_AUDIT, power, 2);
            return 1;
        }
        out[run->audit_index] = rate[run->audit_index] - (power[0] - power[1]);
    }
    return 0;
}

/* J = dF/dy + cj dF/dy' on the model's fixed CSC pattern: the DAE's entries, or cj I - df/dy;
 * then, with the energy audit, E's row (the last) and its column (cj on the diagonal). */
static int jacobian_fn(sunrealtype t, sunrealtype cj, N_Vector y, N_Vector yp, N_Vector res,
                       SUNMatrix matrix, void *user, N_Vector tmp1, N_Vector tmp2,
                       N_Vector tmp3)
{
    (void)res, (void)tmp1, (void)tmp2, (void)tmp3;
    SimRun *run = user;
    const BgModel *model = run->model;
    const int n = run->n;
    const double *values = run->jac_values, *audit_values = run->audit_values;
    const double *state = N_VGetArrayPointer(y), *rate = N_VGetArrayPointer(yp);
    const int *colptr_in = run->colptr, *rows_in = run->rows;
    /* the DAE's entries already hold cj; the explicit form's are df/dy: J = cj I - df/dy */
    const double sign = run->dae ? 1.0 : -1.0, diagonal = run->dae ? 0.0 : cj;
    int status = run->dae ? bg_work_dae_jacobian(model, run->work, t, state, rate, cj,
                                                 run->jac_values)
                          : bg_work_jacobian(model, run->work, t, state, run->jac_values);
    if (status < 0) {
        note_failure(run, t, FAILED_JACOBIAN, run->jac_values, run->nnz);
        return 1;
    }
    const int audit = run->n_ida > n;
    if (audit &&
        bg_work_audit_jacobian(model, run->work, t, state, rate, cj, run->audit_values) < 0) {
        note_failure(run, t, FAILED_AUDIT_JACOBIAN, run->audit_values, run->audit_nnz);
        return 1;
    }
    const int audit_nnz = audit ? run->audit_nnz : 0;
    const int *audit_columns = run->audit_columns;
    if (run->sparse) {
        /* Rewritten every time because IDA zeroes the whole matrix, pattern included, before it
         * calls us; it costs O(nnz), the same as the values. E's row is the last, so its entry
         * closes its column's sorted rows. */
        sunindextype *colptr = SUNSparseMatrix_IndexPointers(matrix);
        sunindextype *rows = SUNSparseMatrix_IndexValues(matrix);
        double *data = SUNSparseMatrix_Data(matrix);
        int at = 0, next_audit = 0;
        for (int c = 0; c < n; c++) {
            colptr[c] = at;
            for (int k = colptr_in[c]; k < colptr_in[c + 1]; k++, at++) {
                rows[at] = rows_in[k];
                data[at] = (rows_in[k] == c ? diagonal : 0.0) + sign * values[k];
            }
            if (next_audit < audit_nnz && audit_columns[next_audit] == c) {
                rows[at] = run->audit_index;
                data[at++] = audit_values[next_audit++];
            }
        }
        colptr[n] = at;
        if (audit) {
            rows[at] = run->audit_index;
            data[at++] = cj;
            colptr[n + 1] = at;
        }
    } else {
        SUNMatZero(matrix);
        for (int c = 0; c < n; c++) {
            double *column = SUNDenseMatrix_Column(matrix, c);
            for (int k = colptr_in[c]; k < colptr_in[c + 1]; k++)
                column[rows_in[k]] = sign * values[k];
            column[c] += diagonal;
        }
        for (int k = 0; k < audit_nnz; k++)
            SUNDenseMatrix_Column(matrix, audit_columns[k])[run->audit_index] = audit_values[k];
        if (audit) SUNDenseMatrix_Column(matrix, run->audit_index)[run->audit_index] = cj;
    }
    return 0;
}

/* IDA's error weights with the energy audit's E among the unknowns: 1/(rtol |y_i| + atol),
 * scaled so that IDA's RMS norm over n + 1 unknowns is the states' RMS over n (the test they
 * would have without the audit: an extra term in the mean would loosen it by sqrt(n/(n+1)),
 * and which steps IDA takes on some models, fig4's among them, moves a lot with that) plus
 * E's own weighted error squared, so that E is held to rtol |E| + atol however many states
 * there are, as IDAS holds a quadrature in its error test (there the larger of the two
 * norms). */
static int error_weight_fn(N_Vector y, N_Vector weight, void *user)
{
    const SimRun *run = user;
    const double *values = N_VGetArrayPointer(y);
    double *out = N_VGetArrayPointer(weight);
    const int n = run->n, n_ida = run->n_ida;
    const double states_scale = sqrt((double)n_ida / n), audit_scale = sqrt((double)n_ida);
    for (int i = 0; i < n_ida; i++) {
        double tolerance = run->rtol * fabs(values[i]) + run->atol;
        if (!(tolerance > 0)) return -1; /* IDA then stops: a weight would be infinite */
        out[i] = (i == run->audit_index ? audit_scale : states_scale) / tolerance;
    }
    return 0;
}

/* IDA's root functions: the model's switch functions, modes frozen. */
static int switch_fn(sunrealtype t, N_Vector y, N_Vector yp, sunrealtype *g, void *user)
{
    SimRun *run = user;
    if (bg_work_switches(run->model, run->work, t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp),
                         g) == 0)
        return 0;
    note_failure(run, t, FAILED_SWITCH, g, run->model->n_modes);
    return 1;
}

static void capture_message(SimRun *run, int warning, const char *msg)
{
    if (!msg) msg = "(no message)";
    if (warning) {
        run->n_warnings++;
        snprintf(run->ida_warning, sizeof run->ida_warning, "%s", msg);
    } else {
        snprintf(run->ida_error, sizeof run->ida_error, "%s", msg);
    }
}

#if SUNDIALS_VERSION_MAJOR >= 7
/* 7.x: errors go through the context's handler stack (warnings go to the logger, which prints
 * only when SUNDIALS was built with logging). */
static void error_handler_fn(int line, const char *func, const char *file, const char *msg,
                             SUNErrCode code, void *user, SUNContext context)
{
    (void)line, (void)func, (void)file, (void)context;
    capture_message(user, code == IDA_WARNING, msg);
}
#else
/* 6.x: one handler per IDA memory; warnings arrive here too with code IDA_WARNING. */
static void error_handler_fn(int code, const char *module, const char *function, char *msg,
                             void *user)
{
    (void)module, (void)function;
    capture_message(user, code == IDA_WARNING, msg);
}
#endif

/* ---- Set-up and tear-down ----------------------------------------------------------------- */

static const char *linear_solver_name(BgLinearSolver solver)
{
    switch (solver) {
    case BG_LINSOL_AUTO: return "auto";
    case BG_LINSOL_DENSE: return "dense";
    case BG_LINSOL_KLU: return "KLU";
    }
    return "?";
}

/* Checks what the callbacks rely on: a CSC pattern of nnz entries with rows in range and
 * the diagonal in every column (where cj goes). A failure here is a bug in compile.c. */
static int pattern_is_valid(const SimRun *run)
{
    const int n = run->n;
    const int *colptr = run->colptr, *rows = run->rows;
    if (!colptr || !rows || colptr[0] != 0 || colptr[n] != run->nnz) return 0;
    for (int c = 0; c < n; c++) {
        int has_diagonal = 0;
        if (colptr[c + 1] < colptr[c]) return 0;
        for (int k = colptr[c]; k < colptr[c + 1]; k++) {
            if (rows[k] < 0 || rows[k] >= n) return 0;
            if (rows[k] == c) has_diagonal = 1;
        }
        if (!has_diagonal) return 0;
    }
    for (int k = 0; k < run->audit_nnz; k++) /* E's row: sorted columns of the model's */
        if (run->audit_columns[k] < (k ? run->audit_columns[k - 1] + 1 : 0) ||
            run->audit_columns[k] >= n)
            return 0;
    return 1;
}

/* The name IDA gives a return flag ("IDA_CONV_FAIL"). IDAGetReturnFlagName mallocs it with the
 * C allocator, so it is copied into buf and released with free(), not bg_free. */
static const char *flag_name(int flag, char *buf, size_t size)
{
    char *name = IDAGetReturnFlagName(flag);
    snprintf(buf, size, "%s", name ? name : "IDA_UNKNOWN");
    free(name);
    return buf;
}

/* A run's errors are of the run, not of a place in the file. */
static const BgLoc no_place = {NULL, 0};

/* ---- Naming what was not finite ---------------------------------------------------------- */

static const char *not_finite_word(double value)
{
    return isnan(value) ? "NaN" : value > 0 ? "inf" : "-inf";
}

/* How a message names column c of the row (model.h: t, states, signals, powers, bond
 * variables, H, audit). */
static const char *column_label(const BgModel *model, int c, char *buf, size_t size)
{
    const char *name = model->column_names[c];
    int first_signal = 1 + model->n_state_columns;
    int first_power = first_signal + model->n_signal_columns;
    int first_bond = first_power + model->n_power_columns;
    int energy = model->n_columns - BG_AUDIT_COLUMNS;
    if (!model->quantity_line) snprintf(buf, size, "column '%s'", name); /* a model by hand */
    else if (c == 0) snprintf(buf, size, "the time");
    else if (c < first_signal) snprintf(buf, size, "state '%s'", name);
    else if (c < first_power) snprintf(buf, size, "signal '%s'", name);
    else if (c < first_bond) snprintf(buf, size, "the power '%s'", name);
    else if (c < energy)
        snprintf(buf, size, "the %s of bond '%s'", (c - first_bond) % 2 ? "flow" : "effort",
                 name + 2);
    else if (c == energy) snprintf(buf, size, "the energy H");
    else if (c == model->n_columns - 1) snprintf(buf, size, "the energy audit's E_err");
    else snprintf(buf, size, "the audit's power '%s'", name);
    return buf;
}

/* Unknown i's name; "y[i]" in a model built by hand, which has none. */
static const char *unknown_name(const BgModel *model, int i, char *buf, size_t size)
{
    if (model->unknown_names && model->unknown_names[i]) return model->unknown_names[i];
    snprintf(buf, size, "y[%d]", i);
    return buf;
}

/* How a message names what a callback found not finite, and where it was written. */
static BgLoc failure_label(const SimRun *run, const EvalFailure *failure, char *buf, size_t size)
{
    const BgModel *model = run->model;
    BgLoc loc = no_place;
    int i = failure->index;
    char first[32], second[32];
    buf[0] = '\0';
    if (i < 0) return loc;
    switch (failure->kind) {
    case FAILED_RESIDUAL:
        if (!run->dae && i < model->n_states)
            snprintf(buf, size, "the rate of state '%s'", unknown_name(model, i, first, 32));
        else
            snprintf(buf, size, "the equation of '%s'", unknown_name(model, i, first, 32));
        loc = bg_model_unknown_loc(model, i);
        break;
    case FAILED_JACOBIAN: {
        int column = 0;
        while (column + 1 < run->n && run->colptr[column + 1] <= i) column++;
        snprintf(buf, size, "the Jacobian's entry for '%s' in the equation of '%s'",
                 unknown_name(model, column, first, 32),
                 unknown_name(model, run->rows[i], second, 32));
        loc = bg_model_unknown_loc(model, run->rows[i]);
        break;
    }
    case FAILED_AUDIT:
        snprintf(buf, size, "the energy audit's %s", i == 0 ? "P_supply" : "P_diss");
        break;
    case FAILED_AUDIT_JACOBIAN:
        snprintf(buf, size, "the derivative of the energy audit's power in '%s'",
                 unknown_name(model, run->audit_columns[i], first, 32));
        break;
    case FAILED_SWITCH:
        snprintf(buf, size, "the switching condition of %s",
                 model->mode_origin && model->mode_origin[i] ? model->mode_origin[i]
                                                             : "a switching law");
        loc = (BgLoc){model->mode_file ? model->mode_file[i] : NULL,
                      model->mode_line ? model->mode_line[i] : 0};
        break;
    case FAILED_NONE: break;
    }
    return loc;
}

/* The rates were not finite at t (at the start, or after an event): the first one named. */
static int rates_not_finite(SimRun *run, double t, const char *when, BgDiags *diags)
{
    const double *yp = N_VGetArrayPointer(run->yp);
    EvalFailure failure = {FAILED_RESIDUAL, first_not_finite(yp, run->n), NAN};
    if (failure.index >= 0) failure.value = yp[failure.index];
    char what[300];
    BgLoc loc = failure_label(run, &failure, what, sizeof what);
    run->failure = BG_ERR_EVAL;
    if (!what[0]) snprintf(what, sizeof what, "a state's rate");
    return bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_SIMULATE, loc,
                       "%s is %s %s t = %.12g (check the initial values and parameters)", what,
                       not_finite_word(failure.value), when, t);
}

/* The switch functions were not finite at t (run->switch_values): the first one named. */
static int switches_not_finite(SimRun *run, double t, BgDiags *diags)
{
    EvalFailure failure = {FAILED_SWITCH, first_not_finite(run->switch_values, run->model->n_modes),
                           NAN};
    if (failure.index >= 0) failure.value = run->switch_values[failure.index];
    char what[300];
    BgLoc loc = failure_label(run, &failure, what, sizeof what);
    run->failure = BG_ERR_EVAL;
    if (!what[0]) snprintf(what, sizeof what, "a switching condition");
    return bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_SIMULATE, loc, "%s is %s at t = %.12g", what,
                       not_finite_word(failure.value), t);
}

/* Reports a failed SUNDIALS set-up call (IDA_MEM_FAIL is out of memory). Returns -1. */
static int setup_failed(SimRun *run, BgDiags *diags, const char *call, int flag)
{
    char name[64];
    if (flag == IDA_MEM_FAIL) {
        run->failure = BG_ERR_NOMEM;
        return bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_SIMULATE, no_place,
                           "IDA set-up: %s: out of memory", call);
    }
    run->failure = BG_ERR_SOLVER;
    return bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, no_place,
                       "IDA set-up failed in %s: %s%s%s", call, flag_name(flag, name, sizeof name),
                       run->ida_error[0] ? ": " : "", run->ida_error);
}

/* Reports that `what` could not be made (a constructor's NULL included). Returns -1. */
static int out_of_memory(SimRun *run, BgDiags *diags, const char *what)
{
    run->failure = BG_ERR_NOMEM;
    return bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_SIMULATE, no_place, "out of memory (%s)",
                       what);
}

static void run_free(SimRun *run)
{
    bg_free(run->switch_values);
    bg_free(run->crossing);
    /* IDA holds the linear solver and matrix, so it goes first; the context goes last because
     * every other object refers to it. */
    if (run->ida) IDAFree(&run->ida);
    if (run->linear_solver) SUNLinSolFree(run->linear_solver);
    if (run->matrix) SUNMatDestroy(run->matrix);
    if (run->y) N_VDestroy(run->y);
    if (run->yp) N_VDestroy(run->yp);
    if (run->context) SUNContext_Free(&run->context);
    bg_work_free(run->work);
    bg_free(run->jac_values);
    bg_free(run->audit_values);
    bg_free(run->row);
}

/* ---- Consistent initial values ------------------------------------------------------------ */

/* Solves the dense system a x = b (n by n, row-major, destroyed) by Gaussian elimination with
 * partial pivoting; -1 if singular. */
static int dense_solve(double *a, double *b, int n)
{
    for (int k = 0; k < n; k++) {
        int pivot = k;
        for (int i = k + 1; i < n; i++)
            if (fabs(a[i * n + k]) > fabs(a[pivot * n + k])) pivot = i;
        if (!(fabs(a[pivot * n + k]) > 0)) return -1;
        if (pivot != k) {
            for (int j = 0; j < n; j++) {
                double swap = a[k * n + j];
                a[k * n + j] = a[pivot * n + j];
                a[pivot * n + j] = swap;
            }
            double swap = b[k];
            b[k] = b[pivot];
            b[pivot] = swap;
        }
        for (int i = k + 1; i < n; i++) {
            double factor = a[i * n + k] / a[k * n + k];
            for (int j = k; j < n; j++) a[i * n + j] -= factor * a[k * n + j];
            b[i] -= factor * b[k];
        }
    }
    for (int k = n - 1; k >= 0; k--) {
        for (int j = k + 1; j < n; j++) b[k] -= a[k * n + j] * b[j];
        b[k] /= a[k * n + k];
    }
    return 0;
}

/* The algebraic block of dF/dy (rows and columns of the algebraic unknowns) at (t, y, yp). */
static int algebraic_block(SimRun *run, double t, const double *y, const double *yp, double *block,
                           int first, int n_alg)
{
    const BgModel *model = run->model;
    if (bg_work_dae_jacobian(model, run->work, t, y, yp, 0.0, run->jac_values) < 0) return -1;
    memset(block, 0, (size_t)n_alg * (size_t)n_alg * sizeof(double));
    for (int c = first; c < first + n_alg; c++)
        for (int k = run->colptr[c]; k < run->colptr[c + 1]; k++)
            if (run->rows[k] >= first)
                block[(run->rows[k] - first) * n_alg + (c - first)] = run->jac_values[k];
    return 0;
}

/* IDACalcIC's Newton is short-stepped and keeps its Jacobian; a stiff nonlinear law (a cubic
 * resistor) can defeat it from a zero guess. So the algebraic unknowns are first solved here
 * with a full, damped Newton at t = 0 (the differential states fixed), and after IDACalcIC
 * their derivatives are made consistent too, from the differentiated algebraic equations
 * g_z z' = -(g_t + g_x x'), which IDA's error test on the first steps needs. Models with more
 * than ALGEBRAIC_DENSE_MAX algebraic unknowns are left to IDACalcIC alone. */
#define ALGEBRAIC_DENSE_MAX 400

/* The algebraic unknowns, y[first .. first + n_alg - 1], and the arrays both steps work in:
 * the block g_z (n_alg by n_alg) and vectors of all n unknowns. */
typedef struct {
    int n, first, n_alg;
    double *block, *res, *trial, *step, *moved;
} Algebraic;

static int algebraic_is_dense(const SimRun *run)
{
    int n_alg = run->n - run->model->n_states;
    return n_alg > 0 && n_alg <= ALGEBRAIC_DENSE_MAX;
}

static void algebraic_free(Algebraic *alg)
{
    bg_free(alg->block);
    bg_free(alg->res);
    bg_free(alg->trial);
    bg_free(alg->step);
    bg_free(alg->moved);
}

/* 0, or -1 when out of memory (alg is then for algebraic_free all the same). */
static int algebraic_new(const SimRun *run, Algebraic *alg)
{
    const int n = run->n, first = run->model->n_states, n_alg = n - first;
    *alg = (Algebraic){n, first, n_alg, NULL, NULL, NULL, NULL, NULL};
    alg->block = bg_malloc((size_t)n_alg * (size_t)n_alg * sizeof(double));
    alg->res = bg_malloc((size_t)n * sizeof(double));
    alg->trial = bg_malloc((size_t)n * sizeof(double));
    alg->step = bg_malloc((size_t)n_alg * sizeof(double));
    alg->moved = bg_malloc((size_t)n * sizeof(double));
    return alg->block && alg->res && alg->trial && alg->step && alg->moved ? 0 : -1;
}

/* The largest residual of the algebraic equations. */
static double algebraic_norm(const Algebraic *alg, const double *res)
{
    double norm = 0;
    for (int i = alg->first; i < alg->n; i++) norm = fmax(norm, fabs(res[i]));
    return norm;
}

/* Newton on g(x, z) = 0 for z at the start, each step halved until the residual shrinks. */
static int newton_on_algebraic(SimRun *run, Algebraic *alg, double *y, const double *yp)
{
    const BgModel *model = run->model;
    const int n = alg->n, first = alg->first, n_alg = alg->n_alg;
    for (int iteration = 0; iteration < 100; iteration++) {
        if (bg_work_residual(model, run->work, run->t0, y, yp, alg->res) < 0) return -1;
        double norm = algebraic_norm(alg, alg->res);
        if (norm <= 1e-14) break;
        if (algebraic_block(run, run->t0, y, yp, alg->block, first, n_alg) < 0) return -1;
        for (int i = 0; i < n_alg; i++) alg->step[i] = -alg->res[first + i];
        if (dense_solve(alg->block, alg->step, n_alg) < 0) return -1;
        for (double lambda = 1; lambda > 1e-6; lambda /= 2) {
            memcpy(alg->trial, y, (size_t)n * sizeof(double));
            for (int i = 0; i < n_alg; i++) alg->trial[first + i] += lambda * alg->step[i];
            if (bg_work_residual(model, run->work, run->t0, alg->trial, yp, alg->moved) < 0)
                continue;
            if (algebraic_norm(alg, alg->moved) < norm) break;
        }
        memcpy(y, alg->trial, (size_t)n * sizeof(double));
    }
    return 0;
}

/* z' from g_z z' = -(d g / dt along x'), the right side by a forward difference. */
static int differentiate_algebraic(SimRun *run, Algebraic *alg, const double *y, double *yp)
{
    const BgModel *model = run->model;
    const int n = alg->n, first = alg->first, n_alg = alg->n_alg;
    double h = 1e-7 * fmax(1.0, fabs(run->t0));
    if (bg_work_residual(model, run->work, run->t0, y, yp, alg->res) < 0) return -1;
    memcpy(alg->trial, y, (size_t)n * sizeof(double));
    for (int i = 0; i < first; i++) alg->trial[i] += h * yp[i];
    if (bg_work_residual(model, run->work, run->t0 + h, alg->trial, yp, alg->moved) < 0) return -1;
    if (algebraic_block(run, run->t0, y, yp, alg->block, first, n_alg) < 0) return -1;
    for (int i = 0; i < n_alg; i++)
        alg->step[i] = -(alg->moved[first + i] - alg->res[first + i]) / h;
    if (dense_solve(alg->block, alg->step, n_alg) < 0) return -1;
    for (int i = 0; i < n_alg; i++) yp[first + i] = alg->step[i];
    return 0;
}

/* Before IDACalcIC: a better guess of the algebraic unknowns in y. A failure only leaves
 * IDACalcIC less help, so nothing is reported. */
static void guess_algebraic(SimRun *run, double *y, const double *yp)
{
    if (!algebraic_is_dense(run)) return;
    Algebraic alg;
    if (algebraic_new(run, &alg) == 0) newton_on_algebraic(run, &alg, y, yp);
    algebraic_free(&alg);
}

/* After IDACalcIC: the algebraic unknowns' derivatives in yp. 0 when done or left to IDA (too
 * many unknowns), -1 when they could not be computed (then IDACalcIC's stand). */
static int differentiate_algebraic_start(SimRun *run, const double *y, double *yp)
{
    if (!algebraic_is_dense(run)) return 0;
    Algebraic alg;
    int status = algebraic_new(run, &alg) < 0 ? -1 : differentiate_algebraic(run, &alg, y, yp);
    algebraic_free(&alg);
    return status;
}

/* ---- Set-up steps: each returns 0, or -1 with the reason reported and its code in
 * run->failure; what it made stays in the run for run_free. ------------------------------- */

/* The form to solve, from what the model has. */
static void choose_form(SimRun *run, const BgModel *model)
{
    run->model = model;
    run->dae = !model->explicit_ode;
    run->n = run->dae ? model->n_unknowns : model->n_states;
    run->nnz = run->dae ? model->dae_nnz : model->jac_nnz;
    run->colptr = run->dae ? model->dae_colptr : model->jac_colptr;
    run->rows = run->dae ? model->dae_rows : model->jac_rows;
    run->audit_index = run->n;
    run->n_ida = run->n + (run->n > 0 && model->audit_tape ? 1 : 0);
    run->audit_nnz = run->n_ida > run->n ? model->audit_jac_nnz : 0;
    run->audit_columns = model->audit_jac_columns;
}

static int make_scratch(SimRun *run, BgDiags *diags)
{
    int n_modes = run->model->n_modes;
    run->switch_values = bg_calloc((size_t)n_modes + 1, sizeof(double));
    run->crossing = bg_calloc((size_t)n_modes + 1, sizeof(int));
    if (!run->switch_values || !run->crossing) return out_of_memory(run, diags, "switches");
    run->work = bg_work_new(run->model);
    run->row = bg_calloc((size_t)run->model->n_columns, sizeof(double));
    if (!run->work || !run->row) return out_of_memory(run, diags, "simulation scratch");
    return 0;
}

static int make_jacobian_values(SimRun *run, BgDiags *diags)
{
    if (!pattern_is_valid(run)) {
        run->failure = BG_ERR_SOLVER;
        return bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, no_place,
                           "internal error: the model's Jacobian pattern is not a CSC pattern "
                           "with every diagonal entry");
    }
    run->jac_values = bg_calloc((size_t)run->nnz + 1, sizeof(double));
    run->audit_values = bg_calloc((size_t)run->audit_nnz + 1, sizeof(double));
    if (!run->jac_values || !run->audit_values) return out_of_memory(run, diags, "Jacobian values");
    return 0;
}

static int make_context(SimRun *run, BgDiags *diags)
{
#if SUNDIALS_VERSION_MAJOR >= 7
    if (SUNContext_Create(SUN_COMM_NULL, &run->context) != 0 || !run->context)
        return out_of_memory(run, diags, "SUNDIALS context");
    /* The default handler logs to stderr; the library never prints. */
    if (SUNContext_ClearErrHandlers(run->context) != 0 ||
        SUNContext_PushErrHandler(run->context, error_handler_fn, run) != 0)
        return out_of_memory(run, diags, "SUNDIALS error handler");
#else
    if (SUNContext_Create(NULL, &run->context) != 0 || !run->context)
        return out_of_memory(run, diags, "SUNDIALS context");
#endif
    return 0;
}

static double switch_rate(SimRun *run, double t, const double *y, const double *yp, int m,
                          double *scratch);

/* A switch function that is exactly 0 at the start (pu > 0 with pu = 0 at rest) is on its
 * surface, and IDA reports no crossing of a root it starts on: the mode takes the side g is
 * moving to along y', as at an event, instead of the side 0 itself compares to (which would
 * hold it on the wrong side for the rest of the run). An explicit ODE's y' is known here; a
 * DAE's only after IDACalcIC, which makes it consistent with the modes it is given. -1 when out
 * of memory. */
static int settle_zero_switches(SimRun *run)
{
    const BgModel *model = run->model;
    int any = 0;
    for (int m = 0; m < model->n_modes; m++) any |= run->switch_values[m] == 0;
    if (!any) return 0;
    double *scratch = bg_malloc(((size_t)run->n + (size_t)model->n_modes + 1) * sizeof(double));
    if (!scratch) return -1;
    const double *y = N_VGetArrayPointer(run->y), *yp = N_VGetArrayPointer(run->yp);
    for (int m = 0; m < model->n_modes; m++) {
        run->crossing[m] = 0;
        if (run->switch_values[m] != 0) continue;
        double rate = switch_rate(run, run->t0, y, yp, m, scratch);
        run->crossing[m] = rate > 0 ? 1 : rate < 0 ? -1 : 0;
    }
    bg_free(scratch);
    bg_work_set_modes(model, run->work, run->switch_values, run->crossing);
    for (int m = 0; m < model->n_modes; m++) run->crossing[m] = 0;
    return 0;
}

/* E' = P_supply - P_diss at (t, y, y'), so that IDA (re)starts from consistent values. A power
 * that is not finite leaves E' at 0: the first residual then fails and says where. */
static void start_audit(SimRun *run, double t)
{
    if (run->n_ida == run->n) return;
    double power[2], *yp = N_VGetArrayPointer(run->yp);
    yp[run->audit_index] = 0;
    if (bg_work_audit(run->model, run->work, t, N_VGetArrayPointer(run->y), yp, power) == 0)
        yp[run->audit_index] = power[0] - power[1];
}

/* y = y0 (the model's, or the states options gives); y' = f(t0, y0) for an explicit ODE, which
 * is then consistent without IDACalcIC, and 0 for a DAE (find_consistent_start makes it
 * consistent, with the algebraic unknowns). */
static int make_start_vectors(SimRun *run, const BgSimOptions *options, BgDiags *diags)
{
    const BgModel *model = run->model;
    const int n = run->n;
    /* libbond's own serial vectors: Debian builds nvecserial at -O0 (its WRMS norm alone was an
     * eighth of a large run); the arithmetic is the same, so are the results */
    run->y = bg_nvector_new((sunindextype)run->n_ida, run->context);
    run->yp = bg_nvector_new((sunindextype)run->n_ida, run->context);
    if (!run->y || !run->yp) return out_of_memory(run, diags, "IDA vectors");
    double *y = N_VGetArrayPointer(run->y);
    double *yp = N_VGetArrayPointer(run->yp);
    memcpy(y, model->y0, (size_t)n * sizeof(double));
    if (options->y0) memcpy(y, options->y0, (size_t)model->n_states * sizeof(double));
    memset(yp, 0, (size_t)n * sizeof(double));
    if (run->n_ida > n) y[run->audit_index] = yp[run->audit_index] = 0;
    /* the modes at the start, from the switch functions (twice: a nested law's switch
     * function reads the modes of the comparisons inside it) */
    for (int pass = 0; pass < 2 && model->n_modes > 0; pass++) {
        if (bg_work_switches(model, run->work, run->t0, y, yp, run->switch_values) < 0)
            return switches_not_finite(run, run->t0, diags);
        bg_work_set_modes(model, run->work, run->switch_values, NULL);
    }
    if (!run->dae && bg_work_rates(model, run->work, run->t0, y, yp) < 0)
        return rates_not_finite(run, run->t0, "at", diags);
    if (!run->dae && settle_zero_switches(run) < 0) return out_of_memory(run, diags, "modes");
    if (!run->dae && bg_work_rates(model, run->work, run->t0, y, yp) < 0)
        return rates_not_finite(run, run->t0, "at", diags);
    if (!run->dae) start_audit(run, run->t0);
    return 0;
}

static int make_linear_solver(SimRun *run, BgLinearSolver solver, BgDiags *diags)
{
    const int n = run->n_ida;
    if (solver == BG_LINSOL_AUTO)
        solver = run->n > DENSE_MAX_UNKNOWNS ? BG_LINSOL_KLU : BG_LINSOL_DENSE;
    run->sparse = solver == BG_LINSOL_KLU;
    if (run->sparse) {
        run->matrix = SUNSparseMatrix((sunindextype)n, (sunindextype)n,
                                      (sunindextype)(run->nnz + run->audit_nnz + n - run->n),
                                      CSC_MAT,
                                      run->context);
        if (run->matrix) run->linear_solver = SUNLinSol_KLU(run->y, run->matrix, run->context);
    } else {
        run->matrix = SUNDenseMatrix((sunindextype)n, (sunindextype)n, run->context);
        if (run->matrix) run->linear_solver = SUNLinSol_Dense(run->y, run->matrix, run->context);
    }
    if (!run->matrix || !run->linear_solver)
        return out_of_memory(run, diags, run->sparse ? "KLU linear solver" : "dense linear solver");
    return 0;
}

static int make_ida(SimRun *run, const BgSimOptions *options, double t_end, BgDiags *diags)
{
    run->ida = IDACreate(run->context);
    if (!run->ida) return out_of_memory(run, diags, "IDA");
    int flag;
#if SUNDIALS_VERSION_MAJOR < 7
    /* First of all, so that the calls below report into the run and not to stderr. */
    if ((flag = IDASetErrHandlerFn(run->ida, error_handler_fn, run)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDASetErrHandlerFn", flag);
#endif
    if ((flag = IDAInit(run->ida, residual_fn, run->t0, run->y, run->yp)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDAInit", flag);
    if ((flag = IDASetUserData(run->ida, run)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDASetUserData", flag);
    run->rtol = options->rtol;
    run->atol = options->atol;
    if (run->n_ida > run->n)
        flag = IDAWFtolerances(run->ida, error_weight_fn);
    else
        flag = IDASStolerances(run->ida, options->rtol, options->atol);
    if (flag != IDA_SUCCESS) return setup_failed(run, diags, "IDASStolerances", flag);
    if ((flag = IDASetLinearSolver(run->ida, run->linear_solver, run->matrix)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDASetLinearSolver", flag);
    if ((flag = IDASetJacFn(run->ida, jacobian_fn)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDASetJacFn", flag);
    if ((flag = IDASetMaxNumSteps(run->ida, MAX_STEPS_PER_OUTPUT)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDASetMaxNumSteps", flag);
    /* IDA would otherwise step past t_end and interpolate back; the model may not even be
     * defined beyond it. */
    if ((flag = IDASetStopTime(run->ida, t_end)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDASetStopTime", flag);
    if (run->model->n_modes > 0 &&
        (flag = IDARootInit(run->ida, run->model->n_modes, switch_fn)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDARootInit", flag);
    return 0;
}

/* A DAE's consistent initial values: the algebraic unknowns and y' from the given states,
 * which IDACalcIC keeps. */
static int find_consistent_start(SimRun *run, const BgSimOptions *options, double t_end,
                                 BgDiags *diags)
{
    const int n = run->n;
    double *y = N_VGetArrayPointer(run->y);
    double *yp = N_VGetArrayPointer(run->yp);
    N_Vector id = bg_nvector_new((sunindextype)run->n_ida, run->context);
    if (!id) return out_of_memory(run, diags, "IDA id vector");
    memcpy(N_VGetArrayPointer(id), run->model->id, (size_t)n * sizeof(double));
    if (run->n_ida > n) N_VGetArrayPointer(id)[run->audit_index] = 1; /* E is differential */
    int flag = IDASetId(run->ida, id);
    N_VDestroy(id);
    if (flag != IDA_SUCCESS) return setup_failed(run, diags, "IDASetId", flag);
    double span = t_end - run->t0;
    double first_output = run->t0 + (options->dt > 0 && options->dt < span ? options->dt : span / 100);
    /* a better start for IDACalcIC, and more room for its Newton iteration */
    guess_algebraic(run, y, yp);
    if ((flag = IDAReInit(run->ida, run->t0, run->y, run->yp)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDAReInit", flag);
    IDASetMaxNumItersIC(run->ida, 50);
    IDASetMaxNumJacsIC(run->ida, 20);
    IDASetMaxBacksIC(run->ida, 200);
    if ((flag = IDACalcIC(run->ida, IDA_YA_YDP_INIT, first_output)) != IDA_SUCCESS) {
        char name[64], what[300] = "", detail[400] = "";
        run->failure = BG_ERR_SOLVER;
        BgLoc at = no_place;
        if (run->eval_failures > 0) {
            at = failure_label(run, &run->eval_failure, what, sizeof what);
            if (what[0])
                snprintf(detail, sizeof detail, "; %s was %s at t = %.9g", what,
                         not_finite_word(run->eval_failure.value), run->eval_failure_t);
        }
        return bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, at,
                           "no consistent initial values found (IDACalcIC: %s%s%s)%s; the "
                           "algebraic equations may have no solution near the initial guess, or "
                           "the DAE may be singular or of higher index",
                           flag_name(flag, name, sizeof name), run->ida_error[0] ? ": " : "",
                           run->ida_error, detail);
    }
    if ((flag = IDAGetConsistentIC(run->ida, run->y, run->yp)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDAGetConsistentIC", flag);
    /* IDACalcIC leaves the algebraic unknowns' derivatives as they were: make them right
     * (and E' with them, a power may read them) */
    if (differentiate_algebraic_start(run, y, yp) == 0) {
        start_audit(run, run->t0);
        if ((flag = IDAReInit(run->ida, run->t0, run->y, run->yp)) != IDA_SUCCESS)
            return setup_failed(run, diags, "IDAReInit", flag);
    }
    return 0;
}

/* Everything the callbacks need, made before the first step. 0, or -1 with the reason
 * reported and its code in run->failure; every failure leaves the run for run_free. */
static int run_setup(SimRun *run, const BgModel *model, const BgSimOptions *options,
                     double t_end, BgDiags *diags)
{
    choose_form(run, model);
    if (make_scratch(run, diags) < 0) return -1;
    if (run->n == 0) return 0; /* nothing to integrate: rows only */
    if (make_jacobian_values(run, diags) < 0 || make_context(run, diags) < 0 ||
        make_start_vectors(run, options, diags) < 0 ||
        make_linear_solver(run, options->linear_solver, diags) < 0 ||
        make_ida(run, options, t_end, diags) < 0)
        return -1;
    if (run->dae && find_consistent_start(run, options, t_end, diags) < 0) return -1;
    return 0;
}

/* ---- The run ------------------------------------------------------------------------------ */

/* A hint for the flags a user can do something about; NULL for the rest. Too much work with a
 * step that has shrunk to nothing is not the output interval's fault: the solution runs away
 * (or jumps) there, and a smaller dt would not help. */
static const char *failure_hint(const SimRun *run, int flag, double t, char *buf, size_t size)
{
    sunrealtype step = 0;
    switch (flag) {
    case IDA_TOO_MUCH_WORK:
        if (IDAGetCurrentStep(run->ida, &step) == IDA_SUCCESS &&
            fabs(step) < 1e-9 * fmax(1.0, fabs(t))) {
            snprintf(buf, size,
                     "the step size fell to %.3g: the solution may blow up here (finite escape "
                     "time) or the model may be discontinuous",
                     (double)step);
            return buf;
        }
        return "more than 100000 steps between two output times: the model may be very stiff "
               "or oscillate fast; try a smaller dt or looser tolerances";
    case IDA_TOO_MUCH_ACC: return "the tolerances are tighter than the arithmetic can deliver";
    case IDA_ERR_FAIL:
    case IDA_CONV_FAIL:
    case IDA_REP_RES_ERR:
    case IDA_FIRST_RES_FAIL:
    case IDA_QRHS_FAIL:
    case IDA_REP_QRHS_ERR:
    case IDA_FIRST_QRHS_ERR:
    case IDA_RTFUNC_FAIL:
        return run->eval_failures > 0
                   ? "the model is not defined there (a division by zero, a root or logarithm "
                     "of a negative number, an overflow), or its solution blows up"
                   : "the solution may blow up here (finite escape time) or the model may be "
                     "discontinuous or undefined";
    default: return NULL;
    }
}

/* Reports IDASolve's failure at t, at the place of what was not finite when that is known.
 * Returns -1. */
static int report_failure(const SimRun *run, BgDiags *diags, int flag, double t, double t_end)
{
    char name[64];
    char message[sizeof run->ida_error];
    char detail[400] = "", what[300] = "", hint_text[200];
    const char *hint = failure_hint(run, flag, t, hint_text, sizeof hint_text);
    /* IDA ends its sentences with a period; we go on after it. */
    snprintf(message, sizeof message, "%s",
             run->ida_error[0] ? run->ida_error : "no message from IDA");
    size_t length = strlen(message);
    while (length > 0 && (message[length - 1] == '.' || message[length - 1] == ' '))
        message[--length] = '\0';
    BgLoc at = no_place;
    if (run->eval_failures > 0 && run->eval_failure.kind == FAILED_AUDIT && run->n > 0) {
        /* the residual was finite where the power was not: the values themselves are at the
         * edge of the arithmetic, so the run is running away; the largest state says which */
        const double *y = N_VGetArrayPointer(run->y);
        int big = 0;
        for (int i = 1; i < run->model->n_states; i++)
            if (fabs(y[i]) > fabs(y[big])) big = i;
        char big_name[32];
        failure_label(run, &run->eval_failure, what, sizeof what);
        return bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE,
                           bg_model_unknown_loc(run->model, big),
                           "%s is %s at t = %.9g (the largest state is '%s' = %.6g): the "
                           "solution runs away; IDA stopped at t = %.9g (%s)",
                           what, not_finite_word(run->eval_failure.value), run->eval_failure_t,
                           unknown_name(run->model, big, big_name, sizeof big_name), y[big], t,
                           flag_name(flag, name, sizeof name));
    }
    if (run->eval_failures > 0) {
        at = failure_label(run, &run->eval_failure, what, sizeof what);
        if (what[0])
            snprintf(detail, sizeof detail, "; %s was %s at t = %.9g", what,
                     not_finite_word(run->eval_failure.value), run->eval_failure_t);
        else
            snprintf(detail, sizeof detail, "; the model's rates were not finite at t = %.9g",
                     run->eval_failure_t);
    }
    return bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, at,
                       "IDA failed at t = %.9g (of %g): %s: %s%s%s%s", t, t_end,
                       flag_name(flag, name, sizeof name), message, detail, hint ? "; " : "",
                       hint ? hint : "");
}

/* The number of output intervals: rows are at k*dt for k < count and at t_end for k = count. */
static long output_intervals(double t_end, double dt)
{
    double ratio = t_end / dt;
    double nearest = nearbyint(ratio);
    long count = fabs(ratio - nearest) <= OUTPUT_TIME_SLACK * fmax(1.0, nearest)
                     ? (long)nearest
                     : (long)ceil(ratio);
    return count < 1 ? 1 : count;
}

/* 0, or -1 with the problem reported (a usage error). */
static int check_options(const BgModel *model, const BgSimOptions *options, BgDiags *diags)
{
    const char *problem = NULL;
    char text[160];
    if (!model) problem = "no model";
    else if (!options) problem = "no options";
    else if (model->n_states < 0 || model->n_columns < 1) problem = "the model is not compiled";
    else if (!isfinite(options->t_start)) {
        snprintf(text, sizeof text, "t_start must be a finite number, not %g", options->t_start);
        problem = text;
    } else if (!(isfinite(options->t_end) && options->t_end > options->t_start)) {
        snprintf(text, sizeof text, "t_end must be a finite number > t_start = %g, not %g",
                 options->t_start, options->t_end);
        problem = text;
    } else if (!isfinite(options->dt)) {
        snprintf(text, sizeof text, "dt must be a finite number, not %g", options->dt);
        problem = text;
    } else if (!(isfinite(options->rtol) && options->rtol > 0)) {
        snprintf(text, sizeof text, "rtol must be a finite number > 0, not %g", options->rtol);
        problem = text;
    } else if (!(isfinite(options->atol) && options->atol > 0)) {
        snprintf(text, sizeof text, "atol must be a finite number > 0, not %g", options->atol);
        problem = text;
    } else if (options->linear_solver != BG_LINSOL_AUTO &&
               options->linear_solver != BG_LINSOL_DENSE &&
               options->linear_solver != BG_LINSOL_KLU) {
        snprintf(text, sizeof text, "unknown linear solver %d", (int)options->linear_solver);
        problem = text;
    } else if (options->dt > 0 && (options->t_end - options->t_start) / options->dt >
                                      MAX_OUTPUT_ROWS) {
        snprintf(text, sizeof text, "dt = %g gives more than %.0e output rows up to t_end = %g",
                 options->dt, MAX_OUTPUT_ROWS, options->t_end);
        problem = text;
    }
    for (int i = 0; !problem && options->y0 && i < model->n_states; i++)
        if (!isfinite(options->y0[i])) {
            snprintf(text, sizeof text, "the initial value of state '%s' is %s",
                     model->unknown_names ? model->unknown_names[i] : "?",
                     not_finite_word(options->y0[i]));
            problem = text;
        }
    if (!problem) return 0;
    return bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, no_place, "%s", problem);
}

/* IDA from *t_reached on to t. 0, or -1 with the failure reported and *t_reached where IDA
 * stopped. */
static int step_to(SimRun *run, double t, double t_end, double *t_reached, BgDiags *diags)
{
    sunrealtype t_ida = *t_reached;
    int flag = IDASolve(run->ida, t, &t_ida, run->y, run->yp, IDA_NORMAL);
    *t_reached = t_ida;
    if (flag == IDA_ROOT_RETURN) return 1;
    if (flag >= 0) return 0;
    return report_failure(run, diags, flag, t_ida, t_end);
}

static void collect_stats(const SimRun *run, BgSimStats *stats);

/* The time derivative of switch function m along y' at (t, y): a forward difference of the
 * switch functions, modes as they are now (h relative to t and y: g is smooth between
 * switches, and only its sign is wanted). */
static double switch_rate(SimRun *run, double t, const double *y, const double *yp, int m,
                          double *scratch)
{
    const int n = run->n;
    double h = 1e-7 * (1 + fabs(t));
    double *moved = scratch, *g = scratch + n;
    for (int i = 0; i < n; i++) moved[i] = y[i] + h * yp[i];
    if (bg_work_switches(run->model, run->work, t + h, moved, yp, g) < 0) return NAN;
    return (g[m] - run->switch_values[m]) / h;
}

/* At an event (IDA stopped at a zero of a switch function): the modes switch to the side
 * each crossing went to, y' follows (IDACalcIC for a DAE), IDA restarts. If a new mode's
 * rate points straight back across its surface, both sides push into it: a sliding mode,
 * reported (the law and the time) instead of switching back and forth without end. 0, or -1
 * with the error reported. */
static int handle_event(SimRun *run, double t, double t_end, BgDiags *diags)
{
    const BgModel *model = run->model;
    double *y = N_VGetArrayPointer(run->y), *yp = N_VGetArrayPointer(run->yp);
    int flag = IDAGetRootInfo(run->ida, run->crossing);
    if (flag != IDA_SUCCESS) return setup_failed(run, diags, "IDAGetRootInfo", flag);
    run->n_events++;
    if (bg_work_switches(model, run->work, t, y, yp, run->switch_values) < 0)
        return switches_not_finite(run, t, diags);
    bg_work_set_modes(model, run->work, run->switch_values, run->crossing);
    if (!run->dae) {
        if (bg_work_rates(model, run->work, t, y, yp) < 0)
            return rates_not_finite(run, t, "after the event at", diags);
        start_audit(run, t); /* the powers follow the modes; E itself is continuous */
    }
    collect_stats(run, &run->before);
    if ((flag = IDAReInit(run->ida, t, run->y, run->yp)) != IDA_SUCCESS)
        return setup_failed(run, diags, "IDAReInit", flag);
    if (run->dae) {
        double next = fmin(t_end, t + 1e-6 * (1 + fabs(t)));
        if ((flag = IDACalcIC(run->ida, IDA_YA_YDP_INIT, next)) != IDA_SUCCESS ||
            (flag = IDAGetConsistentIC(run->ida, run->y, run->yp)) != IDA_SUCCESS) {
            run->failure = BG_ERR_SOLVER;
            return bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, no_place,
                               "no consistent values after the event at t = %.12g", t);
        }
    }
    double *scratch = bg_malloc(((size_t)run->n + (size_t)model->n_modes + 1) * sizeof(double));
    if (!scratch) return out_of_memory(run, diags, "event");
    for (int m = 0; m < model->n_modes; m++) {
        if (!run->crossing[m]) continue;
        double rate = switch_rate(run, t, y, yp, m, scratch);
        if (!(rate * run->crossing[m] < 0)) continue;
        bg_free(scratch);
        run->failure = BG_ERR_SOLVER;
        BgLoc at = {model->mode_file ? model->mode_file[m] : NULL,
                    model->mode_line ? model->mode_line[m] : 0};
        const char *law = model->mode_origin && model->mode_origin[m] ? model->mode_origin[m]
                                                                      : "a switching law";
        return bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, at,
                           "sliding mode at t = %.12g: the law of %s switches both ways "
                           "(both sides push into its switching surface)",
                           t, law);
    }
    bg_free(scratch);
    return 0;
}

/* The result row at t into run->row; check_row looks at what it holds. */
static void evaluate_row(SimRun *run, double t, const double *y)
{
    const double *yp = run->yp ? N_VGetArrayPointer(run->yp) : NULL;
    (void)bg_work_row(run->model, run->work, t, y, yp, run->row);
}

/* A row that holds a value that is not finite ends the run before it is written: a NaN
 * spreads to everything that reads it, and the rows after it would say nothing. Said at the
 * quantity's place, with the time and the last row written (rows_written of them, the last
 * at t_written). For H, whose place is every storage element, the largest state is named: an
 * energy that overflows while the states are finite is a solution running away. -1 then. */
static int check_row(SimRun *run, double t, long rows_written, double t_written, BgDiags *diags)
{
    const BgModel *model = run->model;
    int c = first_not_finite(run->row, model->n_columns);
    if (c < 0) return 0;
    char what[300], kept[100], largest[300] = "";
    column_label(model, c, what, sizeof what);
    BgLoc at = bg_model_column_loc(model, c);
    if (rows_written > 0)
        snprintf(kept, sizeof kept, "the rows up to t = %.9g are written", t_written);
    else
        snprintf(kept, sizeof kept, "no row is written");
    if (model->quantity_line && c == model->n_columns - BG_AUDIT_COLUMNS &&
        model->n_state_columns > 0) {
        int big = 1;
        for (int k = 2; k <= model->n_state_columns; k++)
            if (fabs(run->row[k]) > fabs(run->row[big])) big = k;
        snprintf(largest, sizeof largest, "; the largest state is '%s' = %.6g",
                 model->column_names[big], run->row[big]);
        at = bg_model_column_loc(model, big);
    }
    run->failure = BG_ERR_EVAL;
    return bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_SIMULATE, at,
                       "%s is %s at t = %.9g%s: the run stops there (%s)", what,
                       not_finite_word(run->row[c]), t, largest, kept);
}

/* The row's E_err = H - H(0) - the integral of P_supply - P_diss (0 without states: no energy
 * is stored, and the power balance holds at each instant). */
static void audit_row(SimRun *run, int first)
{
    int n_columns = run->model->n_columns;
    double *energy = &run->row[n_columns - BG_AUDIT_COLUMNS], *error = &run->row[n_columns - 1];
    if (!run->model->audit_tape) return;
    if (first) run->h0 = *energy;
    if (run->n_ida == run->n) return;
    *error = *energy - run->h0 - (first ? 0.0 : N_VGetArrayPointer(run->y)[run->audit_index]);
    run->max_energy_error = fmax(run->max_energy_error, fabs(*error));
    run->max_energy = fmax(run->max_energy, fabs(*energy));
}

/* IDA's warnings, once for the run: they are many and alike. */
static void report_warnings(const SimRun *run, BgDiags *diags)
{
    if (run->n_warnings == 0) return;
    bg_diag_add(diags, BG_WARNING, BG_ERR_SOLVER, NULL, 0, BG_STAGE_SIMULATE,
                "IDA warned %ld time%s (%s solver); last: %s", run->n_warnings,
                run->n_warnings == 1 ? "" : "s",
                linear_solver_name(run->sparse ? BG_LINSOL_KLU : BG_LINSOL_DENSE),
                run->ida_warning);
}

static void collect_stats(const SimRun *run, BgSimStats *stats)
{
    if (!stats || !run->ida) return;
    *stats = run->before;
    long value = 0, ls_value = 0;
    if (IDAGetNumSteps(run->ida, &value) == IDA_SUCCESS) stats->steps += value;
    /* With an analytic Jacobian IDA spends no residuals on difference quotients, but count them
     * anyway so the number stays honest if that ever changes. */
    if (IDAGetNumResEvals(run->ida, &value) == IDA_SUCCESS &&
        IDAGetNumLinResEvals(run->ida, &ls_value) == IDA_SUCCESS)
        stats->residual_evals += value + ls_value;
    if (IDAGetNumJacEvals(run->ida, &value) == IDA_SUCCESS) stats->jacobian_evals += value;
    if (IDAGetNumErrTestFails(run->ida, &value) == IDA_SUCCESS) stats->error_test_failures += value;
    if (IDAGetNumNonlinSolvConvFails(run->ida, &value) == IDA_SUCCESS)
        stats->convergence_failures += value;
}

void bg_sim_options_init(BgSimOptions *options)
{
    if (!options) return;
    memset(options, 0, sizeof *options);
    options->t_end = 0;
    options->dt = 0;
    options->rtol = 1e-8;
    options->atol = 1e-10;
    options->linear_solver = BG_LINSOL_AUTO;
}

BgStatus bg_simulate(const BgModel *model, const BgSimOptions *options, BgSimStats *stats,
                     BgDiags *diags)
{
    if (stats) memset(stats, 0, sizeof *stats);
    if (check_options(model, options, diags) < 0) return BG_ERR_USAGE;

    const double t_end = options->t_end, t0 = options->t_start;
    const double dt = options->dt > 0 ? options->dt : (t_end - t0) / 100;
    const long intervals = output_intervals(t_end - t0, dt);
    SimRun run;
    memset(&run, 0, sizeof run);
    run.t0 = t0;
    double t_reached = t0;
    long rows = 0;
    double t_written = t0; /* the time of the last row written */

    BgStatus status = run_setup(&run, model, options, t_end, diags) < 0 ? run.failure : BG_OK;
    /* A model without states still has rows (signals of t alone); bg_work_row gets a valid
     * pointer to nothing rather than NULL. */
    double no_state = 0;
    const double *y = run.y ? N_VGetArrayPointer(run.y) : &no_state;

    for (long k = 0; status == BG_OK && k <= intervals; k++) {
        /* t0 + k*dt rather than a running sum, so rounding does not accumulate over many
         * rows. */
        const double t = k == intervals ? t_end : fmin(t0 + (double)k * dt, t_end);
        int stepped = k > 0 && run.ida ? step_to(&run, t, t_end, &t_reached, diags) : 0;
        while (stepped == 1) { /* an event: the switch, its row, then on to t */
            double t_event = t_reached;
            /* the row after the switch, from the restarted (consistent) values: a DAE's
             * algebraic unknowns have moved with the new modes; after a failed switch (a
             * sliding mode), the values where it failed */
            int failed = handle_event(&run, t_event, t_end, diags) < 0;
            evaluate_row(&run, t_event, y);
            audit_row(&run, 0);
            if (check_row(&run, t_event, rows, t_written, diags) < 0) {
                stepped = -1;
                break;
            }
            rows++;
            t_written = t_event;
            if (options->on_row && options->on_row(options->user, run.row, model->n_columns)) {
                stepped = -2;
                break;
            }
            if (failed) {
                stepped = -1;
                break;
            }
            stepped = t_event >= t ? 0 : step_to(&run, t, t_end, &t_reached, diags);
        }
        if (stepped < 0) {
            status = stepped == -2 ? BG_ERR_STOPPED : run.failure ? run.failure : BG_ERR_SOLVER;
            break;
        }
        t_reached = t;
        evaluate_row(&run, t, y);
        audit_row(&run, k == 0);
        if (check_row(&run, t, rows, t_written, diags) < 0) {
            status = run.failure;
            break;
        }
        rows++;
        t_written = t;
        if (options->on_row && options->on_row(options->user, run.row, model->n_columns) != 0) {
            status = BG_ERR_STOPPED;
            break;
        }
        if (options->on_progress) options->on_progress(options->user, t, t_end);
    }

    report_warnings(&run, diags);
    if (stats) {
        collect_stats(&run, stats);
        stats->t_reached = t_reached;
        stats->rows = rows;
        stats->max_energy_error = run.max_energy_error;
        stats->max_energy = run.max_energy;
        stats->n_events = run.n_events;
    }
    run_free(&run);
    return status;
}
