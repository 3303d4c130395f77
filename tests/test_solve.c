/* Tests of the simulation stage (libbond/solve.c). The models are built by hand from the
 * expression API, so these tests need neither the loader nor the equation builder; only
 * compile.c's bg_work_* evaluate them. Expected values come from analytic solutions
 * (exponential decay, the harmonic oscillator, the finite-time blow-up of x' = x^2), from
 * conservation (the oscillator's energy), and from the two linear solvers agreeing. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "internal.h"

/* ---- Hand-built models ---------------------------------------------------------------------
 * Explicit ODEs without algebraic unknowns or rate variables. Variables: 0 is t, 1..n the
 * states, n+1.. the parameters. Row roots are the states, the signals, then H, as compile.c
 * makes them. */

typedef struct {
    BgModel model;
    ExPool *pool;
} TestModel;

static ExNode time_var(ExPool *pool)
{
    return ex_var(pool, 0);
}

static ExNode state_var(ExPool *pool, int i)
{
    return ex_var(pool, 1 + i);
}

static ExNode param_var(ExPool *pool, int n_states, int j)
{
    return ex_var(pool, 1 + n_states + j);
}

static void test_model_free(TestModel *tm)
{
    if (!tm) return;
    BgModel *m = &tm->model;
    ex_tape_free(m->rate_tape);
    ex_tape_free(m->jac_tape);
    ex_tape_free(m->row_tape);
    if (m->column_names)
        for (int i = 0; i < m->n_columns; i++) bg_free(m->column_names[i]);
    bg_free(m->column_names);
    bg_free(m->y0);
    bg_free(m->var_template);
    bg_free(m->unknown_var);
    bg_free(m->unknown_rate_var);
    bg_free(m->jac_colptr);
    bg_free(m->jac_rows);
    ex_pool_free(tm->pool);
    bg_free(tm);
}

/* Finishes tm->model from the given roots. jac holds colptr[n] entries in CSC order. Returns
 * tm, or NULL (and frees it) on failure. */
static TestModel *test_model_finish(TestModel *tm, int n, const double *y0, int n_params,
                                    const double *params, const ExNode *rates,
                                    const int *colptr, const int *rows, const ExNode *jac,
                                    const ExNode *outputs, int n_outputs,
                                    const char *const *output_names)
{
    BgModel *m = &tm->model;
    int ok = 1;
    int nnz = colptr[n];
    m->n_states = m->n_unknowns = n;
    m->explicit_ode = 1;
    m->n_vars = 1 + n + n_params;
    m->n_columns = 1 + n + n_outputs;
    m->var_time = 0;
    m->y0 = bg_calloc((size_t)n + 1, sizeof(double));
    m->var_template = bg_calloc((size_t)m->n_vars, sizeof(double));
    m->unknown_var = bg_calloc((size_t)n + 1, sizeof(int));
    m->unknown_rate_var = bg_calloc((size_t)n + 1, sizeof(int));
    m->jac_colptr = bg_calloc((size_t)n + 1, sizeof(int));
    m->jac_rows = bg_calloc((size_t)nnz + 1, sizeof(int));
    m->column_names = bg_calloc((size_t)m->n_columns, sizeof(char *));
    ExNode *row_roots = bg_calloc((size_t)n + (size_t)n_outputs + 1, sizeof(ExNode));
    if (!m->y0 || !m->var_template || !m->unknown_var || !m->unknown_rate_var ||
        !m->jac_colptr || !m->jac_rows || !m->column_names || !row_roots) {
        bg_free(row_roots);
        test_model_free(tm);
        return NULL;
    }
    for (int i = 0; i < n; i++) {
        m->y0[i] = y0[i];
        m->unknown_var[i] = 1 + i;
        m->unknown_rate_var[i] = -1;
        row_roots[i] = state_var(tm->pool, i);
    }
    for (int i = 0; i < n_outputs; i++) row_roots[n + i] = outputs[i];
    for (int j = 0; j < n_params; j++) m->var_template[1 + n + j] = params[j];
    for (int c = 0; c <= n; c++) m->jac_colptr[c] = colptr[c];
    for (int k = 0; k < nnz; k++) m->jac_rows[k] = rows[k];
    m->jac_nnz = nnz;
    for (int i = 0; i < n; i++) ok = ok && rates[i] != EX_NONE;
    for (int k = 0; k < nnz; k++) ok = ok && jac[k] != EX_NONE;
    for (int i = 0; i < n + n_outputs; i++) ok = ok && row_roots[i] != EX_NONE;
    m->rate_tape = ex_tape_new(tm->pool, rates, n);
    m->jac_tape = ex_tape_new(tm->pool, jac, nnz);
    m->row_tape = ex_tape_new(tm->pool, row_roots, n + n_outputs);
    bg_free(row_roots);
    m->column_names[0] = bg_strdup("t");
    for (int i = 0; i < n; i++) m->column_names[1 + i] = bg_strprintf("x%d", i);
    for (int i = 0; i < n_outputs; i++) m->column_names[1 + n + i] = bg_strdup(output_names[i]);
    for (int i = 0; i < m->n_columns; i++) ok = ok && m->column_names[i];
    if (!ok || !m->rate_tape || !m->jac_tape || !m->row_tape) {
        test_model_free(tm);
        return NULL;
    }
    m->n_scratch = ex_tape_n_scratch(m->rate_tape);
    if (ex_tape_n_scratch(m->jac_tape) > m->n_scratch) m->n_scratch = ex_tape_n_scratch(m->jac_tape);
    if (ex_tape_n_scratch(m->row_tape) > m->n_scratch) m->n_scratch = ex_tape_n_scratch(m->row_tape);
    return tm;
}

static TestModel *test_model_start(void)
{
    TestModel *tm = bg_calloc(1, sizeof *tm);
    if (!tm) return NULL;
    tm->pool = ex_pool_new();
    if (!tm->pool) {
        bg_free(tm);
        return NULL;
    }
    return tm;
}

/* dx/dt = -k x, H = x^2/2. k is a parameter variable, so var_template is exercised. */
static TestModel *decay_model(double k, double x0)
{
    TestModel *tm = test_model_start();
    if (!tm) return NULL;
    ExPool *p = tm->pool;
    ExNode x = state_var(p, 0), kv = param_var(p, 1, 0);
    ExNode rate = ex_neg(p, ex_mul(p, kv, x));
    ExNode jac = ex_neg(p, kv);
    ExNode energy = ex_mul(p, ex_const(p, 0.5), ex_mul(p, x, x));
    const int colptr[] = {0, 1}, rows[] = {0};
    const char *names[] = {"H"};
    return test_model_finish(tm, 1, &x0, 1, &k, &rate, colptr, rows, &jac, &energy, 1, names);
}

/* x' = v, v' = -w^2 x; output "p" = w^2 x (the spring force) and H = (v^2 + w^2 x^2)/2. */
static TestModel *oscillator_model(double w, double x0, double v0)
{
    TestModel *tm = test_model_start();
    if (!tm) return NULL;
    ExPool *p = tm->pool;
    ExNode x = state_var(p, 0), v = state_var(p, 1), w2 = param_var(p, 2, 0);
    ExNode half = ex_const(p, 0.5), zero = ex_const(p, 0), one = ex_const(p, 1);
    ExNode rates[2] = {v, ex_neg(p, ex_mul(p, w2, x))};
    /* CSC: column x holds (x, 0) and (v, -w^2); column v holds (x, 1) and (v, 0). */
    const int colptr[] = {0, 2, 4}, rows[] = {0, 1, 0, 1};
    ExNode jac[4] = {zero, ex_neg(p, w2), one, zero};
    ExNode outputs[2] = {ex_mul(p, w2, x),
                         ex_mul(p, half, ex_add(p, ex_mul(p, v, v), ex_mul(p, w2, ex_mul(p, x, x))))};
    const char *names[] = {"p", "H"};
    const double y0[] = {x0, v0}, params[] = {w * w};
    return test_model_finish(tm, 2, y0, 1, params, rates, colptr, rows, jac, outputs, 2, names);
}

/* n decoupled decays x_i' = -k_i x_i with k_i = 0.5 + i/n, x_i(0) = 1 + i/n. */
static double chain_rate(int i, int n)
{
    return 0.5 + (double)i / n;
}

static double chain_init(int i, int n)
{
    return 1.0 + (double)i / n;
}

/* The arrays of a chain model of n states and nnz Jacobian entries, filled by the caller. */
typedef struct {
    ExNode *rates, *jac;
    int *colptr, *rows;
    double *y0;
} Chain;

/* Allocates c's arrays (zeroed) and returns the constant 0, the start of the energy sum. */
static ExNode chain_alloc(Chain *c, ExPool *p, int n, int nnz)
{
    c->rates = calloc((size_t)n, sizeof(ExNode)), c->jac = calloc((size_t)nnz, sizeof(ExNode));
    c->colptr = calloc((size_t)n + 1, sizeof(int)), c->rows = calloc((size_t)nnz, sizeof(int));
    c->y0 = calloc((size_t)n, sizeof(double));
    return ex_const(p, 0);
}

static int chain_ok(const Chain *c)
{
    return c->rates && c->jac && c->colptr && c->rows && c->y0;
}

/* Finishes tm from the filled arrays with the one output H = energy (or frees tm if an
 * allocation failed), frees the arrays, and returns the model or NULL. */
static TestModel *chain_finish(Chain *c, TestModel *tm, int n, ExNode energy)
{
    const char *names[] = {"H"};
    TestModel *result = NULL;
    if (chain_ok(c))
        result = test_model_finish(tm, n, c->y0, 0, NULL, c->rates, c->colptr, c->rows, c->jac,
                                   &energy, 1, names);
    else
        test_model_free(tm);
    free(c->rates), free(c->jac), free(c->colptr), free(c->rows), free(c->y0);
    return result;
}

static TestModel *decoupled_model(int n)
{
    TestModel *tm = test_model_start();
    if (!tm) return NULL;
    ExPool *p = tm->pool;
    Chain c;
    ExNode energy = chain_alloc(&c, p, n, n);
    if (chain_ok(&c))
        for (int i = 0; i < n; i++) {
            ExNode k = ex_const(p, chain_rate(i, n)), x = state_var(p, i);
            c.rates[i] = ex_neg(p, ex_mul(p, k, x));
            c.jac[i] = ex_neg(p, k);
            c.colptr[i + 1] = i + 1;
            c.rows[i] = i;
            c.y0[i] = chain_init(i, n);
            energy = ex_add(p, energy, ex_mul(p, ex_const(p, 0.5), ex_mul(p, x, x)));
        }
    return chain_finish(&c, tm, n, energy);
}

/* A nonlinear diffusion chain x_i' = x_{i-1} - 2 x_i + x_{i+1} - x_i^3 (ends held at 0), started
 * from a bump: coupled, with a state-dependent tridiagonal Jacobian, so the linear solvers have
 * real work to disagree on. */
static TestModel *diffusion_model(int n)
{
    TestModel *tm = test_model_start();
    if (!tm) return NULL;
    ExPool *p = tm->pool;
    Chain c;
    ExNode energy = chain_alloc(&c, p, n, 3 * n - 2);
    if (chain_ok(&c)) {
        ExNode one = ex_const(p, 1), minus_two = ex_const(p, -2), three = ex_const(p, 3);
        int k = 0;
        for (int i = 0; i < n; i++) {
            ExNode x = state_var(p, i);
            ExNode r = ex_sub(p, ex_mul(p, minus_two, x), ex_mul(p, x, ex_mul(p, x, x)));
            if (i > 0) r = ex_add(p, r, state_var(p, i - 1));
            if (i < n - 1) r = ex_add(p, r, state_var(p, i + 1));
            c.rates[i] = r;
            /* Column i: d(rate_{i-1})/dx_i = 1, d(rate_i)/dx_i = -2 - 3x_i^2, d(rate_{i+1})/dx_i = 1. */
            if (i > 0) c.rows[k] = i - 1, c.jac[k++] = one;
            c.rows[k] = i, c.jac[k++] = ex_sub(p, minus_two, ex_mul(p, three, ex_mul(p, x, x)));
            if (i < n - 1) c.rows[k] = i + 1, c.jac[k++] = one;
            c.colptr[i + 1] = k;
            double s = (i + 0.5) / n - 0.5;
            c.y0[i] = 2.0 * exp(-40.0 * s * s);
            energy = ex_add(p, energy, ex_mul(p, x, x));
        }
    }
    return chain_finish(&c, tm, n, energy);
}

/* x' = x^2, x(0) = x0: x = x0 / (1 - x0 t), infinite at t = 1/x0. */
static TestModel *blowup_model(double x0)
{
    TestModel *tm = test_model_start();
    if (!tm) return NULL;
    ExPool *p = tm->pool;
    ExNode x = state_var(p, 0);
    ExNode rate = ex_mul(p, x, x);
    ExNode jac = ex_mul(p, ex_const(p, 2), x);
    ExNode energy = ex_mul(p, ex_const(p, 0.5), ex_mul(p, x, x));
    const int colptr[] = {0, 1}, rows[] = {0};
    const char *names[] = {"H"};
    return test_model_finish(tm, 1, &x0, 0, NULL, &rate, colptr, rows, &jac, &energy, 1, names);
}

/* No states: one signal, s = sin(t) or (singular_signal) s = 1/t, and H = 0. */
static TestModel *stateless_model(int singular_signal)
{
    TestModel *tm = test_model_start();
    if (!tm) return NULL;
    ExPool *p = tm->pool;
    ExNode t = time_var(p);
    ExNode signal = singular_signal ? ex_div(p, ex_const(p, 1), t) : ex_unary(p, EX_SIN, t);
    ExNode outputs[2] = {signal, ex_const(p, 0)};
    const int colptr[] = {0};
    const char *names[] = {"s", "H"};
    return test_model_finish(tm, 0, NULL, 0, NULL, NULL, colptr, NULL, NULL, outputs, 2, names);
}

/* x' = sqrt(x) from x0 < 0: the rates are NaN from the start. */
static TestModel *undefined_model(void)
{
    TestModel *tm = test_model_start();
    if (!tm) return NULL;
    ExPool *p = tm->pool;
    ExNode x = state_var(p, 0);
    ExNode rate = ex_unary(p, EX_SQRT, x);
    ExNode jac = ex_div(p, ex_const(p, 0.5), rate);
    ExNode energy = ex_mul(p, ex_const(p, 0.5), ex_mul(p, x, x));
    const int colptr[] = {0, 1}, rows[] = {0};
    const char *names[] = {"H"};
    const double x0 = -1;
    return test_model_finish(tm, 1, &x0, 0, NULL, &rate, colptr, rows, &jac, &energy, 1, names);
}

/* ---- Collecting rows -------------------------------------------------------------------- */

typedef struct {
    double *data; /* rows * n_columns */
    int n_columns;
    long rows, capacity;
    long stop_at;   /* return nonzero on this row (1-based); 0 never */
    long progress_calls;
    double last_progress, progress_t_end;
    int progress_monotonic;
    /* for the nested-run test */
    const BgModel *nested_model;
    long nested_ok;
} Rows;

static void rows_init(Rows *rows)
{
    memset(rows, 0, sizeof *rows);
    rows->last_progress = -1;
    rows->progress_monotonic = 1;
}

static void rows_free(Rows *rows)
{
    free(rows->data);
    rows->data = NULL;
}

static int collect_row(void *user, const double *row, int n_columns)
{
    Rows *rows = user;
    if (rows->rows == rows->capacity) {
        long capacity = rows->capacity ? 2 * rows->capacity : 64;
        double *grown = realloc(rows->data, (size_t)capacity * (size_t)n_columns * sizeof(double));
        if (!grown) return 1;
        rows->data = grown;
        rows->capacity = capacity;
    }
    rows->n_columns = n_columns;
    memcpy(rows->data + rows->rows * n_columns, row, (size_t)n_columns * sizeof(double));
    rows->rows++;
    return rows->stop_at > 0 && rows->rows >= rows->stop_at;
}

static void note_progress(void *user, double t, double t_end)
{
    Rows *rows = user;
    if (!(t > rows->last_progress)) rows->progress_monotonic = 0;
    rows->last_progress = t;
    rows->progress_t_end = t_end;
    rows->progress_calls++;
}

static double cell(const Rows *rows, long r, int c)
{
    return rows->data[r * rows->n_columns + c];
}

static void options_for(BgSimOptions *options, Rows *rows, double t_end, double dt)
{
    bg_sim_options_init(options);
    options->t_end = t_end;
    options->dt = dt;
    options->on_row = collect_row;
    options->on_progress = note_progress;
    options->user = rows;
}

static const BgDiag *first_error(const BgDiags *diags)
{
    for (int i = 0; i < bg_diags_count(diags); i++)
        if (bg_diags_get(diags, i)->severity == BG_ERROR) return bg_diags_get(diags, i);
    return NULL;
}

/* ---- Tests ------------------------------------------------------------------------------- */

static void test_options_init(void)
{
    BgSimOptions options;
    memset(&options, 0xff, sizeof options);
    bg_sim_options_init(&options);
    CHECK(options.t_end == 0 && options.dt == 0);
    CHECK(options.rtol == 1e-8 && options.atol == 1e-10);
    CHECK(options.linear_solver == BG_LINSOL_AUTO);
    CHECK(!options.on_row && !options.on_progress && !options.user);
}

/* Tolerances 1e-10/1e-12 and a check at 1e-7: IDA bounds the local error of each step by about
 * rtol*|x| + atol; the global error is the sum of those, carried forward by the flow. Decay
 * contracts (growth factor e^{-kt} <= 1) and the oscillator is neutrally stable (errors grow at
 * most linearly over the 1.6 periods run), so a few hundred steps leave the global error near
 * 1e-9 of the unit-size solution; 1e-7 leaves a margin of ~100 for BDF's variable order and the
 * interpolation to output times, while any real bug (a wrong sign, a stale Jacobian, a shifted
 * output time) shows up at 1e-3 or worse. */
static void test_decay(void)
{
    const double k = 1.5, x0 = 2.0;
    TestModel *tm = decay_model(k, x0);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    rows_init(&rows);
    BgSimOptions options;
    options_for(&options, &rows, 4.0, 0.05);
    options.rtol = 1e-10;
    options.atol = 1e-12;
    BgSimStats stats;
    BgStatus status = bg_simulate(&tm->model, &options, &stats, diags);
    CHECK(status == BG_OK);
    CHECK(bg_diags_errors(diags) == 0);
    CHECK(rows.rows == 81 && rows.n_columns == 3);
    double worst = 0, worst_energy = 0;
    for (long r = 0; r < rows.rows; r++) {
        double t = cell(&rows, r, 0), exact = x0 * exp(-k * t);
        worst = fmax(worst, fabs(cell(&rows, r, 1) - exact));
        worst_energy = fmax(worst_energy, fabs(cell(&rows, r, 2) - 0.5 * exact * exact));
    }
    CHECK_NEAR(worst, 0, 1e-7);
    CHECK_NEAR(worst_energy, 0, 1e-7);
    CHECK(cell(&rows, 0, 1) == x0); /* the first row is the initial state, untouched */
    CHECK(stats.t_reached == 4.0 && stats.rows == 81);
    CHECK(stats.steps > 0 && stats.residual_evals >= stats.steps && stats.jacobian_evals > 0);
    CHECK(stats.convergence_failures == 0);
    CHECK(rows.progress_calls == 81 && rows.progress_monotonic);
    CHECK(rows.last_progress == 4.0 && rows.progress_t_end == 4.0);
    /* Same model with stats NULL and no callbacks at all: still runs. */
    BgSimOptions bare;
    bg_sim_options_init(&bare);
    bare.t_end = 1;
    CHECK(bg_simulate(&tm->model, &bare, NULL, diags) == BG_OK);
    rows_free(&rows);
    bg_diags_free(diags);
    test_model_free(tm);
}

static void test_oscillator(void)
{
    const double w = 2.0, x0 = 1.0, v0 = 0.5;
    TestModel *tm = oscillator_model(w, x0, v0);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    rows_init(&rows);
    BgSimOptions options;
    options_for(&options, &rows, 5.0, 0.01);
    options.rtol = 1e-10;
    options.atol = 1e-12;
    CHECK(bg_simulate(&tm->model, &options, NULL, diags) == BG_OK);
    CHECK(rows.rows == 501 && rows.n_columns == 5);
    const double energy0 = 0.5 * (v0 * v0 + w * w * x0 * x0);
    double worst_x = 0, worst_v = 0, worst_p = 0, worst_energy = 0;
    for (long r = 0; r < rows.rows; r++) {
        double t = cell(&rows, r, 0);
        double x = x0 * cos(w * t) + v0 / w * sin(w * t);
        double v = -x0 * w * sin(w * t) + v0 * cos(w * t);
        worst_x = fmax(worst_x, fabs(cell(&rows, r, 1) - x));
        worst_v = fmax(worst_v, fabs(cell(&rows, r, 2) - v));
        worst_p = fmax(worst_p, fabs(cell(&rows, r, 3) - w * w * x));
        worst_energy = fmax(worst_energy, fabs(cell(&rows, r, 4) - energy0));
    }
    CHECK_NEAR(worst_x, 0, 1e-7);
    CHECK_NEAR(worst_v, 0, 1e-7);
    CHECK_NEAR(worst_p, 0, 4e-7);      /* p = w^2 x carries x's error times 4 */
    CHECK_NEAR(worst_energy, 0, 1e-7); /* H is conserved by the exact flow */
    rows_free(&rows);
    bg_diags_free(diags);
    test_model_free(tm);
}

/* 200 states: AUTO must take KLU (n > 100), and the result must be the analytic one. */
static void test_large_sparse(void)
{
    const int n = 200;
    TestModel *tm = decoupled_model(n);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows automatic, klu;
    rows_init(&automatic);
    rows_init(&klu);
    BgSimOptions options;
    options_for(&options, &automatic, 3.0, 0.1);
    options.rtol = 1e-10;
    options.atol = 1e-12;
    BgSimStats stats;
    CHECK(bg_simulate(&tm->model, &options, &stats, diags) == BG_OK);
    CHECK(automatic.rows == 31 && automatic.n_columns == n + 2);
    double worst = 0, worst_energy = 0;
    for (long r = 0; r < automatic.rows; r++) {
        double t = cell(&automatic, r, 0), energy = 0;
        for (int i = 0; i < n; i++) {
            double exact = chain_init(i, n) * exp(-chain_rate(i, n) * t);
            worst = fmax(worst, fabs(cell(&automatic, r, 1 + i) - exact));
            energy += 0.5 * exact * exact;
        }
        worst_energy = fmax(worst_energy, fabs(cell(&automatic, r, n + 1) - energy) / energy);
    }
    CHECK_NEAR(worst, 0, 1e-7);
    CHECK_NEAR(worst_energy, 0, 1e-7);
    CHECK(stats.jacobian_evals > 0 && stats.convergence_failures == 0);
    /* Forcing KLU repeats AUTO's run operation for operation: the solver is deterministic. */
    options.user = &klu;
    options.linear_solver = BG_LINSOL_KLU;
    CHECK(bg_simulate(&tm->model, &options, NULL, diags) == BG_OK);
    int identical = klu.rows == automatic.rows;
    for (long r = 0; identical && r < klu.rows; r++)
        for (int c = 0; c < klu.n_columns; c++)
            if (cell(&klu, r, c) != cell(&automatic, r, c)) identical = 0;
    CHECK(identical);
    CHECK(bg_diags_count(diags) == 0);
    rows_free(&automatic);
    rows_free(&klu);
    bg_diags_free(diags);
    test_model_free(tm);
}

/* Dense and KLU factor the same matrices; they differ only in rounding, which Newton's method
 * and the error test damp, so the trajectories agree far below the tolerances. */
static void compare_solvers(int n, BgLinearSolver first, BgLinearSolver second)
{
    TestModel *tm = diffusion_model(n);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows a, b;
    rows_init(&a);
    rows_init(&b);
    BgSimOptions options;
    options_for(&options, &a, 2.0, 0.05);
    options.rtol = 1e-10;
    options.atol = 1e-12;
    options.linear_solver = first;
    BgSimStats stats_a, stats_b;
    CHECK(bg_simulate(&tm->model, &options, &stats_a, diags) == BG_OK);
    options.user = &b;
    options.linear_solver = second;
    CHECK(bg_simulate(&tm->model, &options, &stats_b, diags) == BG_OK);
    CHECK(a.rows == 41 && b.rows == 41);
    double worst = 0;
    for (long r = 0; r < a.rows && r < b.rows; r++)
        for (int c = 0; c < a.n_columns; c++) worst = fmax(worst, fabs(cell(&a, r, c) - cell(&b, r, c)));
    CHECK_NEAR(worst, 0, 1e-9);
    /* The bump must actually have moved, or agreement would prove nothing. */
    CHECK(fabs(cell(&a, 40, 1 + n / 2) - cell(&a, 0, 1 + n / 2)) > 0.1);
    CHECK(stats_a.convergence_failures == 0 && stats_b.convergence_failures == 0);
    CHECK(bg_diags_count(diags) == 0);
    rows_free(&a);
    rows_free(&b);
    bg_diags_free(diags);
    test_model_free(tm);
}

static void test_dense_vs_klu(void)
{
    compare_solvers(12, BG_LINSOL_DENSE, BG_LINSOL_KLU);
    compare_solvers(150, BG_LINSOL_DENSE, BG_LINSOL_AUTO);
}

static void test_output_times(void)
{
    TestModel *tm = decay_model(1.0, 1.0);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    /* t_end / dt is 100.00000000000001 or so in binary: 101 rows, not 102. */
    const double cases[][3] = {{10.0, 0.1, 101}, {1.0, 0.3, 5}, {1.0, 0.0, 101},
                               {0.7, 0.1, 8},    {2.0, 5.0, 2}, {1e-3, 1e-4, 11}};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        Rows rows;
        rows_init(&rows);
        BgSimOptions options;
        options_for(&options, &rows, cases[i][0], cases[i][1]);
        BgSimStats stats;
        CHECK(bg_simulate(&tm->model, &options, &stats, diags) == BG_OK);
        CHECK_MSG(rows.rows == (long)cases[i][2], "t_end %g dt %g: %ld rows, expected %g",
                  cases[i][0], cases[i][1], rows.rows, cases[i][2]);
        CHECK(stats.rows == rows.rows);
        if (rows.rows < 2) {
            rows_free(&rows);
            continue;
        }
        CHECK(cell(&rows, 0, 0) == 0.0);
        CHECK(cell(&rows, rows.rows - 1, 0) == cases[i][0]); /* exactly t_end */
        int increasing = 1;
        for (long r = 1; r < rows.rows; r++)
            if (!(cell(&rows, r, 0) > cell(&rows, r - 1, 0))) increasing = 0;
        CHECK(increasing);
        /* Interior times are k*dt exactly, not a rounded running sum. */
        double dt = cases[i][1] > 0 ? cases[i][1] : cases[i][0] / 100;
        if (rows.rows > 2) CHECK(cell(&rows, 1, 0) == dt);
        if (rows.rows > 3) CHECK(cell(&rows, rows.rows - 2, 0) == (double)(rows.rows - 2) * dt);
        rows_free(&rows);
    }
    CHECK(bg_diags_count(diags) == 0);
    bg_diags_free(diags);
    test_model_free(tm);
}

static void test_stop(void)
{
    TestModel *tm = decay_model(1.0, 1.0);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    rows_init(&rows);
    rows.stop_at = 5;
    BgSimOptions options;
    options_for(&options, &rows, 1.0, 0.1);
    BgSimStats stats;
    CHECK(bg_simulate(&tm->model, &options, &stats, diags) == BG_ERR_STOPPED);
    CHECK(rows.rows == 5 && stats.rows == 5);
    CHECK(stats.t_reached == cell(&rows, 4, 0));
    CHECK_NEAR(cell(&rows, 4, 0), 0.4, 1e-15);
    CHECK_NEAR(cell(&rows, 4, 1), exp(-0.4), 1e-6); /* the rows kept are valid */
    CHECK(bg_diags_errors(diags) == 0);
    rows_free(&rows);
    /* Stopping on the very first row, before IDA took a step. */
    rows_init(&rows);
    rows.stop_at = 1;
    options.user = &rows;
    CHECK(bg_simulate(&tm->model, &options, &stats, diags) == BG_ERR_STOPPED);
    CHECK(rows.rows == 1 && stats.rows == 1 && stats.steps == 0);
    rows_free(&rows);
    bg_diags_free(diags);
    test_model_free(tm);
}

static void test_blowup(void)
{
    TestModel *tm = blowup_model(1.0);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    rows_init(&rows);
    BgSimOptions options;
    options_for(&options, &rows, 2.0, 0.02);
    BgSimStats stats;
    BgStatus status = bg_simulate(&tm->model, &options, &stats, diags);
    CHECK(status == BG_ERR_SOLVER);
    const BgDiag *diag = first_error(diags);
    CHECK(diag != NULL);
    if (diag) {
        CHECK(diag->code == BG_ERR_SOLVER);
        CHECK_STR(diag->stage, "simulate");
        CHECK_MSG(strstr(diag->message, "IDA") != NULL, "no 'IDA' in: %s", diag->message);
        const char *at = strstr(diag->message, "t = ");
        double t = at ? strtod(at + 4, NULL) : -1;
        CHECK_MSG(t > 0.9 && t < 1.01, "time reached %g in: %s", t, diag->message);
    }
    CHECK(stats.t_reached > 0.9 && stats.t_reached < 1.01);
    /* Rows up to the singularity were delivered and are right: t = 0, 0.02, ..., 0.98. */
    CHECK(rows.rows == 50 && stats.rows == 50);
    CHECK(rows.rows == 0 || cell(&rows, rows.rows - 1, 0) < 1.0);
    double worst = 0;
    for (long r = 0; r < rows.rows; r++) {
        double t = cell(&rows, r, 0), exact = 1.0 / (1.0 - t);
        worst = fmax(worst, fabs(cell(&rows, r, 1) - exact) / exact);
    }
    /* Default tolerances (rtol 1e-8) and an error that grows like the sensitivity dx/dx0 = x^2,
     * 2500 at t = 0.98: about 1e-5 is what IDA can promise there (measured 8e-6). */
    CHECK_NEAR(worst, 0, 1e-4);
    rows_free(&rows);
    bg_diags_free(diags);
    test_model_free(tm);
}

static void expect_usage(const BgModel *model, const BgSimOptions *options, const char *what)
{
    BgDiags *diags = bg_diags_new();
    BgSimStats stats;
    stats.rows = 99;
    BgStatus status = bg_simulate(model, options, &stats, diags);
    CHECK_MSG(status == BG_ERR_USAGE, "%s: status %d", what, (int)status);
    const BgDiag *diag = first_error(diags);
    CHECK_MSG(diag && diag->code == BG_ERR_USAGE && diag->stage && !strcmp(diag->stage, "simulate"),
              "%s: no usage diagnostic", what);
    CHECK(stats.rows == 0);
    bg_diags_free(diags);
}

static void test_bad_options(void)
{
    TestModel *tm = decay_model(1.0, 1.0);
    CHECK(tm != NULL);
    if (!tm) return;
    Rows rows;
    rows_init(&rows);
    BgSimOptions good, bad;
    options_for(&good, &rows, 1.0, 0.1);
    expect_usage(NULL, &good, "no model");
    expect_usage(&tm->model, NULL, "no options");
    bad = good, bad.t_end = 0;
    expect_usage(&tm->model, &bad, "t_end 0");
    bad = good, bad.t_end = -1;
    expect_usage(&tm->model, &bad, "t_end < 0");
    bad = good, bad.t_end = NAN;
    expect_usage(&tm->model, &bad, "t_end NaN");
    bad = good, bad.t_end = INFINITY;
    expect_usage(&tm->model, &bad, "t_end inf");
    bad = good, bad.dt = NAN;
    expect_usage(&tm->model, &bad, "dt NaN");
    bad = good, bad.dt = INFINITY;
    expect_usage(&tm->model, &bad, "dt inf");
    bad = good, bad.dt = 1e-300;
    expect_usage(&tm->model, &bad, "dt giving too many rows");
    bad = good, bad.rtol = 0;
    expect_usage(&tm->model, &bad, "rtol 0");
    bad = good, bad.rtol = NAN;
    expect_usage(&tm->model, &bad, "rtol NaN");
    bad = good, bad.atol = -1e-10;
    expect_usage(&tm->model, &bad, "atol < 0");
    bad = good, bad.linear_solver = (BgLinearSolver)7;
    expect_usage(&tm->model, &bad, "unknown linear solver");
    CHECK(rows.rows == 0); /* no row before the options are checked */
    rows_free(&rows);
    test_model_free(tm);
}

static void test_stateless(void)
{
    TestModel *tm = stateless_model(0);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    rows_init(&rows);
    BgSimOptions options;
    options_for(&options, &rows, 1.0, 0.1);
    BgSimStats stats;
    CHECK(bg_simulate(&tm->model, &options, &stats, diags) == BG_OK);
    CHECK(rows.rows == 11 && rows.n_columns == 3);
    double worst = 0;
    for (long r = 0; r < rows.rows; r++) worst = fmax(worst, fabs(cell(&rows, r, 1) - sin(cell(&rows, r, 0))));
    CHECK(worst == 0.0); /* no integration: the signal is evaluated at exactly t */
    CHECK(rows.rows == 0 || cell(&rows, rows.rows - 1, 0) == 1.0);
    CHECK(stats.t_reached == 1.0 && stats.rows == 11 && stats.steps == 0);
    CHECK(rows.progress_calls == 11);
    CHECK(bg_diags_count(diags) == 0);
    rows_free(&rows);
    bg_diags_free(diags);
    test_model_free(tm);
}

/* A row whose signal is not finite (1/t at t = 0) stops the run before it is delivered: the
 * error names the column and the time, and nothing is written. */
static void test_nonfinite_row(void)
{
    TestModel *tm = stateless_model(1);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    rows_init(&rows);
    BgSimOptions options;
    options_for(&options, &rows, 1.0, 0.5);
    BgSimStats stats;
    CHECK(bg_simulate(&tm->model, &options, &stats, diags) == BG_ERR_EVAL);
    CHECK(rows.rows == 0 && stats.rows == 0);
    CHECK(bg_diags_errors(diags) == 1);
    const BgDiag *diag = first_error(diags);
    CHECK(diag && diag->code == BG_ERR_EVAL && strstr(diag->message, "column 's' is inf at t = 0") &&
          strstr(diag->message, "no row is written"));
    rows_free(&rows);
    bg_diags_free(diags);
    test_model_free(tm);
}

/* Rates that are NaN at t = 0 stop the run before IDA starts and before any row. */
static void test_undefined_start(void)
{
    TestModel *tm = undefined_model();
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    rows_init(&rows);
    BgSimOptions options;
    options_for(&options, &rows, 1.0, 0.5);
    BgSimStats stats;
    CHECK(bg_simulate(&tm->model, &options, &stats, diags) == BG_ERR_EVAL);
    CHECK(rows.rows == 0 && stats.rows == 0);
    const BgDiag *diag = first_error(diags);
    CHECK(diag && diag->code == BG_ERR_EVAL && strstr(diag->message, "t = 0"));
    rows_free(&rows);
    bg_diags_free(diags);
    test_model_free(tm);
}

/* A run inside another run's row callback, on the same model: each owns its solver, so the
 * inner one neither disturbs the outer nor is disturbed by it. */
static int nested_row(void *user, const double *row, int n_columns)
{
    Rows *rows = user;
    if (rows->rows % 10 == 3) {
        Rows inner;
        rows_init(&inner);
        BgSimOptions options;
        options_for(&options, &inner, 1.0, 0.5);
        BgDiags *diags = bg_diags_new();
        if (bg_simulate(rows->nested_model, &options, NULL, diags) == BG_OK && inner.rows == 3 &&
            fabs(cell(&inner, 2, 1) - exp(-1.0)) < 1e-6)
            rows->nested_ok++;
        bg_diags_free(diags);
        rows_free(&inner);
    }
    return collect_row(user, row, n_columns);
}

static void test_nested_runs(void)
{
    TestModel *tm = decay_model(1.0, 1.0);
    CHECK(tm != NULL);
    if (!tm) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    rows_init(&rows);
    rows.nested_model = &tm->model;
    BgSimOptions options;
    options_for(&options, &rows, 3.0, 0.1);
    options.on_row = nested_row;
    options.rtol = 1e-10;
    options.atol = 1e-12;
    CHECK(bg_simulate(&tm->model, &options, NULL, diags) == BG_OK);
    CHECK(rows.rows == 31 && rows.nested_ok == 3);
    double worst = 0;
    for (long r = 0; r < rows.rows; r++) worst = fmax(worst, fabs(cell(&rows, r, 1) - exp(-cell(&rows, r, 0))));
    CHECK_NEAR(worst, 0, 1e-7);
    rows_free(&rows);
    bg_diags_free(diags);
    test_model_free(tm);
}

/* The allocator hook fails the Nth call: every N must give BG_ERR_NOMEM (or BG_OK once N is
 * past the run's allocations), never a crash; the sanitizer build and valgrind prove no leak. */
typedef struct {
    long calls, fail_at;
} FailingAlloc;

static void *failing_alloc(void *user, void *ptr, size_t new_size)
{
    FailingAlloc *state = user;
    if (new_size == 0) {
        free(ptr);
        return NULL;
    }
    if (state->calls++ == state->fail_at) return NULL;
    return realloc(ptr, new_size);
}

static void test_out_of_memory(void)
{
    TestModel *models[2] = {decay_model(1.0, 1.0), decoupled_model(120)};
    for (int m = 0; m < 2; m++) {
        CHECK(models[m] != NULL);
        if (!models[m]) continue;
        int succeeded = 0, all_nomem = 1;
        for (long fail_at = 0; fail_at < 200 && !succeeded; fail_at++) {
            BgDiags *diags = bg_diags_new();
            Rows rows;
            rows_init(&rows);
            BgSimOptions options;
            options_for(&options, &rows, 1.0, 0.25);
            FailingAlloc state = {0, fail_at};
            bg_set_allocator(failing_alloc, &state);
            BgStatus status = bg_simulate(&models[m]->model, &options, NULL, diags);
            bg_set_allocator(NULL, NULL);
            if (status == BG_OK) succeeded = rows.rows == 5;
            else if (status != BG_ERR_NOMEM) all_nomem = 0;
            rows_free(&rows);
            bg_diags_free(diags);
        }
        CHECK(succeeded);
        CHECK(all_nomem);
        test_model_free(models[m]);
    }
}

void suite_solve(void);
void suite_solve(void)
{
    test_options_init();
    test_decay();
    test_oscillator();
    test_large_sparse();
    test_dense_vs_klu();
    test_output_times();
    test_stop();
    test_blowup();
    test_bad_options();
    test_stateless();
    test_nonfinite_row();
    test_undefined_start();
    test_nested_runs();
    test_out_of_memory();
}
