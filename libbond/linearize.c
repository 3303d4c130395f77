/* Linearisation: the state matrix A = df/dx at a point, from the model's analytic Jacobian;
 * for a DAE F(t, y, y') = 0 with y = (x, z) the algebraic unknowns z are eliminated:
 *   M x' + F_x x + F_z z = 0 (state rows),  G_x x + G_z z = 0 (algebraic rows)
 *   A = -M^-1 (F_x - F_z G_z^-1 G_x)
 * with the Jacobian's entries at cj = 0 (F_y) and at cj = 1 (F_y + F_y'), dense, solved by
 * LAPACK. Eigenvalues by LAPACK's dgeev.
 *
 * LAPACK is loaded when first needed (dlopen), not linked: linked, its libraries (LAPACKE,
 * LAPACK, BLAS, gfortran) cost every bond command 2.4 ms of dynamic loading before main. Not
 * thread-safe on its first call, like rendering. */
#include <complex.h>
#include <dlfcn.h>
#include <float.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

typedef lapack_int (*DgesvFn)(int, lapack_int, lapack_int, double *, lapack_int, lapack_int *,
                              double *, lapack_int);
typedef lapack_int (*ZgesvFn)(int, lapack_int, lapack_int, lapack_complex_double *, lapack_int,
                              lapack_int *, lapack_complex_double *, lapack_int);
typedef lapack_int (*DgeevFn)(int, char, char, lapack_int, double *, lapack_int, double *,
                              double *, double *, lapack_int, double *, lapack_int);
static struct {
    int tried;
    DgesvFn dgesv;
    DgeevFn dgeev;
    ZgesvFn zgesv;
} lapack;

/* 0 when LAPACKE's three functions are there, or -1 with the reason in diags. */
static int load_lapack(BgDiags *diags)
{
    if (!lapack.tried) {
        lapack.tried = 1;
        void *library = dlopen("liblapacke.so.3", RTLD_NOW | RTLD_LOCAL);
        if (library) {
            lapack.dgesv = (DgesvFn)dlsym(library, "LAPACKE_dgesv");
            lapack.dgeev = (DgeevFn)dlsym(library, "LAPACKE_dgeev");
            lapack.zgesv = (ZgesvFn)dlsym(library, "LAPACKE_zgesv");
        }
    }
    if (lapack.dgesv && lapack.dgeev && lapack.zgesv) return 0;
    return bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, (BgLoc){NULL, 0},
                       "LAPACK is not available (liblapacke.so.3 could not be loaded: install "
                       "Debian's liblapacke-dev)");
}

/* Dense row-major n x n from a CSC pattern. */
static void scatter(int n, const int *colptr, const int *rows, const double *values, double *dense)
{
    memset(dense, 0, (size_t)n * (size_t)n * sizeof *dense);
    for (int c = 0; c < n; c++)
        for (int k = colptr[c]; k < colptr[c + 1]; k++) dense[(size_t)rows[k] * n + c] = values[k];
}

/* The DAE's elimination into a (n_states x n_states). 0, or -1 with the reason in diags. */
static int eliminate(const BgModel *model, const double *f_y, const double *mass, double *a,
                     BgDiags *diags)
{
    const BgLoc nowhere = {NULL, 0};
    int n = model->n_unknowns, ns = model->n_states, nz = n - ns;
    for (int r = ns; r < n; r++)
        for (int c = 0; c < n; c++)
            if (mass[(size_t)r * n + c] != 0)
                return bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, nowhere,
                                   "linearize: an algebraic equation reads a derivative: not "
                                   "a semi-explicit DAE of index 1");
    size_t big = (size_t)(n > 1 ? n : 1);
    double *gz = bg_malloc(big * big * sizeof *gz), *gx = bg_malloc(big * big * sizeof *gx);
    double *m = bg_malloc(big * big * sizeof *m), *rhs = bg_malloc(big * big * sizeof *rhs);
    lapack_int *pivots = bg_malloc(big * sizeof *pivots);
    int status = -1;
    if (!gz || !gx || !m || !rhs || !pivots) {
        bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_SIMULATE, nowhere, "linearize: out of memory");
        goto done;
    }
    /* W = G_z^-1 G_x (nz x ns): how the algebraic unknowns follow the states */
    for (int r = 0; r < nz; r++) {
        for (int c = 0; c < nz; c++) gz[(size_t)r * nz + c] = f_y[(size_t)(ns + r) * n + ns + c];
        for (int c = 0; c < ns; c++) gx[(size_t)r * ns + c] = f_y[(size_t)(ns + r) * n + c];
    }
    if (nz > 0 && lapack.dgesv(LAPACK_ROW_MAJOR, nz, ns, gz, nz, pivots, gx, ns) != 0) {
        bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, nowhere,
                    "linearize: the algebraic unknowns do not follow from the states there "
                    "(G_z singular)");
        goto done;
    }
    /* rhs = -(F_x - F_z W); A = M^-1 rhs */
    for (int r = 0; r < ns; r++) {
        for (int c = 0; c < ns; c++) {
            double value = f_y[(size_t)r * n + c];
            for (int k = 0; k < nz; k++) value -= f_y[(size_t)r * n + ns + k] * gx[(size_t)k * ns + c];
            rhs[(size_t)r * ns + c] = -value;
            m[(size_t)r * ns + c] = mass[(size_t)r * n + c];
        }
    }
    if (lapack.dgesv(LAPACK_ROW_MAJOR, ns, ns, m, ns, pivots, rhs, ns) != 0) {
        bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, nowhere,
                    "linearize: the derivatives do not follow from the states there (singular "
                    "mass matrix)");
        goto done;
    }
    memcpy(a, rhs, (size_t)ns * (size_t)ns * sizeof *a);
    status = 0;
done:
    bg_free(gz);
    bg_free(gx);
    bg_free(m);
    bg_free(rhs);
    bg_free(pivots);
    return status;
}

BgStatus bg_model_state_matrix(const BgModel *model, double t, const double *x, double *a,
                               BgDiags *diags)
{
    const BgLoc nowhere = {NULL, 0};
    if (!model || !x || !a) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, nowhere, "linearize: no model");
        return BG_ERR_USAGE;
    }
    int ns = model->n_states, n = model->n_unknowns;
    if (ns == 0) return BG_OK;
    if (!model->explicit_ode && load_lapack(diags) < 0) return BG_ERR_USAGE;
    BgWork *work = bg_work_new(model);
    int nnz = model->explicit_ode ? model->jac_nnz : model->dae_nnz;
    double *values = bg_calloc((size_t)nnz + 1, sizeof *values);
    double *y = bg_calloc((size_t)n + 1, sizeof *y), *zeros = bg_calloc((size_t)n + 1, sizeof *zeros);
    double *f_y = model->explicit_ode ? NULL : bg_malloc((size_t)n * (size_t)n * sizeof *f_y);
    double *mass = model->explicit_ode ? NULL : bg_malloc((size_t)n * (size_t)n * sizeof *mass);
    BgStatus status = BG_ERR_NOMEM;
    if (!work || !values || !y || !zeros || (!model->explicit_ode && (!f_y || !mass))) {
        bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_SIMULATE, nowhere, "linearize: out of memory");
        goto done;
    }
    memcpy(y, model->y0, (size_t)n * sizeof *y); /* the algebraic unknowns' guess */
    memcpy(y, x, (size_t)ns * sizeof *y);
    status = BG_ERR_EVAL;
    if (model->explicit_ode) {
        if (bg_work_jacobian(model, work, t, y, values) < 0) goto not_finite;
        scatter(ns, model->jac_colptr, model->jac_rows, values, a);
        status = BG_OK;
        goto done;
    }
    /* F_y at cj = 0, and F_y + F_y' at cj = 1: their difference is the mass matrix */
    if (bg_work_dae_jacobian(model, work, t, y, zeros, 0.0, values) < 0) goto not_finite;
    scatter(n, model->dae_colptr, model->dae_rows, values, f_y);
    if (bg_work_dae_jacobian(model, work, t, y, zeros, 1.0, values) < 0) goto not_finite;
    scatter(n, model->dae_colptr, model->dae_rows, values, mass);
    for (size_t k = 0; k < (size_t)n * (size_t)n; k++) mass[k] -= f_y[k];
    status = eliminate(model, f_y, mass, a, diags) == 0 ? BG_OK : BG_ERR_SOLVER;
    goto done;
not_finite:
    bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_SIMULATE, nowhere,
                "linearize: the Jacobian is not finite at t = %.9g", t);
done:
    bg_free(f_y);
    bg_free(mass);
    bg_free(values);
    bg_free(y);
    bg_free(zeros);
    bg_work_free(work);
    return status;
}

BgStatus bg_eigenvalues(int n, const double *a, double *re, double *im, BgDiags *diags)
{
    const BgLoc nowhere = {NULL, 0};
    if (n <= 0) return BG_OK;
    if (load_lapack(diags) < 0) return BG_ERR_USAGE;
    double *copy = bg_malloc((size_t)n * (size_t)n * sizeof *copy);
    if (!copy) {
        bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_SIMULATE, nowhere, "eigenvalues: out of memory");
        return BG_ERR_NOMEM;
    }
    memcpy(copy, a, (size_t)n * (size_t)n * sizeof *copy);
    lapack_int info = lapack.dgeev(LAPACK_ROW_MAJOR, 'N', 'N', n, copy, n, re, im, NULL, 1, NULL, 1);
    bg_free(copy);
    if (info == 0) return BG_OK;
    bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, nowhere,
                "eigenvalues: LAPACK's dgeev did not converge (info %d)", (int)info);
    return BG_ERR_SOLVER;
}

/* ---- A, B, C, D from the analysis form ----------------------------------------------------
 *
 * bg_linearize builds the analysis form of the graph (BgSystemOptions.inputs: every source's
 * value gets an input u added) and differentiates it symbolically, then evaluates at the
 * operating point. With x the independent states, z the algebraic unknowns and u the inputs:
 *   F = x' - R(t, x, z, x', u) = 0   (rate rows: a dependent state's rate reads the x')
 *   G(t, x, z, u) = 0                (algebraic rows)
 *   y = Y(t, x, z, x', u)            (outputs)
 * and linearised, with M = I - R_x' and W = G_z^-1 [G_x | G_u] (how z follows x and u):
 *   [A | B] = M^-1 ([R_x | R_u] - R_z W)
 *   [C | D] = [Y_x | Y_u] - Y_z W + Y_x' [A | B]
 * The point is made consistent first: z by Newton's method on G = 0, then x' from F = 0 (affine
 * in x', so Newton's first step solves it), since the Jacobian of a dependent state's rate
 * depends on the x'. */

/* The largest model bg_linearize takes: its matrices are dense. */
#define LINEARIZE_MAX_UNKNOWNS 2000

typedef struct {
    BgSystem *system;
    const BgGraph *graph;
    int ns, nz, nu, ny;
    int *state;   /* per independent state i: its graph state */
    int *input;   /* per chosen input j: the system's input */
    ExNode *row;  /* ns rate rows R, nz algebraic rows G, ny output rows Y */
    int n_cols;   /* x, z, x', u: ns + nz + ns + nu */
    int *col_var; /* the variable of each column */
    ExTape *tape; /* roots: the rows, then row-major d(row)/d(column) */
    /* An explicit model (no algebraic unknown, no derivative on the right): its rows'
     * derivatives are A, B, C, D themselves, kept as expressions (row-major over the columns);
     * NULL otherwise, where they come out of a numeric elimination. */
    ExNode *symbolic;
    double *vars, *scratch, *values;
    BgDiags *diags;
    BgStatus failure; /* what choose_inputs refused for, when not a name */
} Lin;

static int lin_nomem(Lin *lin)
{
    lin->failure = BG_ERR_NOMEM;
    return bg_error_at(lin->diags, BG_ERR_NOMEM, BG_STAGE_SIMULATE, (BgLoc){NULL, 0},
                       "linearize: out of memory");
}

/* The derivative of row r by column c at the last evaluation. */
static double lin_d(const Lin *lin, int r, int c)
{
    int n_rows = lin->ns + lin->nz + lin->ny;
    return lin->values[n_rows + (size_t)r * lin->n_cols + c];
}

static void lin_eval(Lin *lin)
{
    ex_tape_eval(lin->tape, lin->vars, lin->scratch, lin->values);
}

/* Solves the n x n row-major a (overwritten) times X = b (n x m, overwritten by X). 0 or -1. */
static int solve_dense(int n, int m, double *a, double *b)
{
    if (n == 0 || m == 0) return 0;
    lapack_int *pivots = bg_malloc((size_t)n * sizeof *pivots);
    if (!pivots) return -1;
    lapack_int info = lapack.dgesv(LAPACK_ROW_MAJOR, n, m, a, n, pivots, b, m);
    bg_free(pivots);
    return info == 0 ? 0 : -1;
}

typedef struct {
    int var, found;
} VarSearch;

static void find_var(void *user, int var)
{
    VarSearch *search = user;
    if (var == search->var) search->found = 1;
}

/* 1 if node depends on variable var (or -1 when out of memory). */
static int depends_on(ExPool *pool, ExNode node, int var)
{
    VarSearch search = {var, 0};
    if (ex_visit_vars(pool, node, find_var, &search) < 0) return -1;
    return search.found;
}

/* The inputs chosen by name (all when none are given). 0 or -1. */
static int choose_inputs(Lin *lin, const BgLinearizeOptions *options)
{
    const BgSystem *system = lin->system;
    const BgGraph *graph = lin->graph;
    int given = options && options->inputs && options->n_inputs > 0;
    lin->nu = given ? options->n_inputs : system->n_inputs;
    lin->input = bg_malloc(((size_t)lin->nu + 1) * sizeof *lin->input);
    if (!lin->input) return lin_nomem(lin);
    for (int j = 0; j < lin->nu; j++) {
        if (!given) {
            lin->input[j] = j;
            continue;
        }
        const char *name = options->inputs[j];
        lin->input[j] = -1;
        for (int k = 0; k < system->n_inputs; k++)
            if (strcmp(graph->elements[system->input_element[k]].id, name) == 0) lin->input[j] = k;
        if (lin->input[j] < 0) {
            BgBuf known = {0};
            for (int k = 0; k < system->n_inputs; k++)
                bg_buf_printf(&known, "%s'%s'", k ? ", " : "",
                              graph->elements[system->input_element[k]].id);
            char *text = bg_buf_take(&known);
            bg_error_at(lin->diags, BG_ERR_NAME, BG_STAGE_SIMULATE, (BgLoc){graph->file, 0},
                        "linearize: no input '%s' (the inputs are the sources: %s)", name,
                        system->n_inputs == 0 ? "the model has none"
                        : text                ? text
                                              : "?");
            bg_free(text);
            return -1;
        }
    }
    /* a dependent state's value that reads u has a derivative that reads du/dt, which the
     * analysis form does not have: the system is improper in that input */
    for (int j = 0; j < lin->nu; j++) {
        int var = system->var_input0 + lin->input[j];
        for (int s = 0; s < graph->n_states; s++) {
            if (!system->dependent_full || system->dependent_full[s] == EX_NONE) continue;
            int reads = depends_on(system->pool, system->dependent_full[s], var);
            if (reads < 0) return lin_nomem(lin);
            if (reads) lin->failure = BG_ERR_DERIVATIVE;
            if (reads)
                return bg_error_at(lin->diags, BG_ERR_DERIVATIVE, BG_STAGE_SIMULATE,
                                   graph->states[s].loc,
                                   "linearize: input '%s' drives state '%s', which is in "
                                   "derivative causality: its rate would need du/dt (an "
                                   "improper system); leave the input out with --input",
                                   graph->elements[system->input_element[lin->input[j]]].id,
                                   graph->states[s].name);
        }
    }
    return 0;
}

/* The output rows: declared outputs by default, else each name as a signal, a state or a
 * source (its power-conjugate output). Names go into names[]. 0 or -1. */
static int choose_outputs(Lin *lin, const BgLinearizeOptions *options, ExNode *rows,
                          const char **names)
{
    const BgSystem *system = lin->system;
    const BgGraph *graph = lin->graph;
    if (!(options && options->outputs && options->n_outputs > 0)) {
        int o = 0;
        for (int i = 0; i < graph->n_signals; i++)
            if (graph->signals[i].is_output) {
                names[o] = graph->signals[i].name;
                rows[o++] = system->signal_full[i];
            }
        return 0;
    }
    for (int o = 0; o < options->n_outputs; o++) {
        const char *name = options->outputs[o];
        names[o] = name;
        rows[o] = EX_NONE;
        for (int i = 0; i < graph->n_signals && rows[o] == EX_NONE; i++)
            if (strcmp(graph->signals[i].name, name) == 0) rows[o] = system->signal_full[i];
        for (int s = 0; s < graph->n_states && rows[o] == EX_NONE; s++)
            if (strcmp(graph->states[s].name, name) == 0)
                rows[o] = ex_var(system->pool, graph->states[s].var);
        for (int k = 0; k < system->n_inputs && rows[o] == EX_NONE; k++)
            if (strcmp(graph->elements[system->input_element[k]].id, name) == 0)
                rows[o] = system->input_conjugate[k];
        if (rows[o] == EX_NONE) lin->failure = BG_ERR_NAME;
        if (rows[o] == EX_NONE)
            return bg_error_at(lin->diags, BG_ERR_NAME, BG_STAGE_SIMULATE, (BgLoc){graph->file, 0},
                               "linearize: no output '%s' (not a signal, a state or a source)",
                               name);
    }
    return 0;
}

static int count_outputs(const BgGraph *graph, const BgLinearizeOptions *options)
{
    if (options && options->outputs && options->n_outputs > 0) return options->n_outputs;
    int n = 0;
    for (int i = 0; i < graph->n_signals; i++) n += graph->signals[i].is_output;
    return n;
}

/* The rows with the dependent states in place, their derivatives and the tape. 0 or -1. */
static int lin_prepare(Lin *lin, const BgLinearizeOptions *options, const char **output_names)
{
    BgSystem *system = lin->system;
    const BgGraph *graph = lin->graph;
    ExPool *pool = system->pool;
    int n_rows = lin->ns + lin->nz + lin->ny;
    lin->n_cols = 2 * lin->ns + lin->nz + lin->nu;
    lin->row = bg_malloc(((size_t)n_rows + 1) * sizeof *lin->row);
    lin->col_var = bg_malloc(((size_t)lin->n_cols + 1) * sizeof *lin->col_var);
    ExNode *map = bg_malloc(((size_t)system->n_vars + 1) * sizeof *map);
    size_t n_roots = (size_t)n_rows * (size_t)(lin->n_cols + 1);
    ExNode *roots = bg_malloc((n_roots + 1) * sizeof *roots);
    int status = -1;
    if (!lin->row || !lin->col_var || !map || !roots) goto nomem;
    for (int i = 0; i < lin->ns; i++) lin->row[i] = system->rate_full[lin->state[i]];
    for (int k = 0; k < lin->nz; k++) lin->row[lin->ns + k] = system->algebraic[k].residual_full;
    if (choose_outputs(lin, options, lin->row + lin->ns + lin->nz, output_names) < 0) goto done;
    /* an output may name a dependent state (or read its rate): its value in their place */
    for (int v = 0; v < system->n_vars; v++) map[v] = EX_NONE;
    for (int s = 0; s < graph->n_states; s++)
        if (system->dependent_full && system->dependent_full[s] != EX_NONE) {
            map[graph->states[s].var] = system->dependent_full[s];
            map[system->var_rate0 + s] = system->rate_full[s];
        }
    ExSubst *subst = ex_subst_new(pool, map, system->n_vars);
    if (!subst) goto nomem;
    for (int r = 0; r < n_rows; r++) lin->row[r] = ex_subst_apply(subst, lin->row[r]);
    ex_subst_free(subst);
    for (int i = 0; i < lin->ns; i++) {
        lin->col_var[i] = graph->states[lin->state[i]].var;
        lin->col_var[lin->ns + lin->nz + i] = system->var_rate0 + lin->state[i];
    }
    for (int k = 0; k < lin->nz; k++) lin->col_var[lin->ns + k] = system->algebraic[k].var;
    for (int j = 0; j < lin->nu; j++)
        lin->col_var[2 * lin->ns + lin->nz + j] = system->var_input0 + lin->input[j];
    for (int r = 0; r < n_rows; r++) {
        roots[r] = lin->row[r];
        for (int c = 0; c < lin->n_cols; c++)
            roots[n_rows + (size_t)r * lin->n_cols + c] =
                ex_diff(pool, lin->row[r], lin->col_var[c]);
    }
    for (size_t k = 0; k < n_roots; k++)
        if (roots[k] == EX_NONE) goto nomem;
    /* an algebraic equation that reads a derivative is not of index 1 */
    for (int k = 0; k < lin->nz; k++)
        for (int i = 0; i < lin->ns; i++) {
            double value;
            ExNode d = roots[n_rows + (size_t)(lin->ns + k) * lin->n_cols + lin->ns + lin->nz + i];
            if (!ex_is_const(pool, d, &value) || value != 0) {
                lin->failure = BG_ERR_USAGE;
                bg_error_at(lin->diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, (BgLoc){graph->file, 0},
                            "linearize: an algebraic equation reads a derivative: not a "
                            "semi-explicit DAE of index 1");
                goto done;
            }
        }
    int explicit_rows = lin->nz == 0;
    for (int r = 0; r < n_rows && explicit_rows; r++)
        for (int i = 0; i < lin->ns && explicit_rows; i++) {
            double value;
            ExNode d = roots[n_rows + (size_t)r * lin->n_cols + lin->ns + lin->nz + i];
            explicit_rows = ex_is_const(pool, d, &value) && value == 0;
        }
    if (explicit_rows) {
        size_t n_entries = (size_t)n_rows * (size_t)lin->n_cols;
        if (!(lin->symbolic = bg_malloc((n_entries + 1) * sizeof *lin->symbolic))) goto nomem;
        memcpy(lin->symbolic, roots + n_rows, n_entries * sizeof *lin->symbolic);
    }
    lin->tape = ex_tape_new(pool, roots, (int)n_roots);
    lin->vars = bg_calloc((size_t)system->n_vars + 1, sizeof *lin->vars);
    lin->values = bg_calloc(n_roots + 1, sizeof *lin->values);
    if (!lin->tape || !lin->vars || !lin->values) goto nomem;
    lin->scratch = bg_calloc((size_t)ex_tape_n_scratch(lin->tape) + 1, sizeof *lin->scratch);
    if (!lin->scratch) goto nomem;
    status = 0;
    goto done;
nomem:
    lin_nomem(lin);
done:
    bg_free(map);
    bg_free(roots);
    return status;
}

/* Newton's method on rows [first, first + n) in columns [col, col + n): the unknowns of
 * those columns' variables in lin->vars. Stops when the step is below 1e-12 of the unknowns'
 * size (quadratic convergence: one more step would change nothing in double precision that
 * the Jacobian's entries, which move with the unknowns, could see). 0, or -1 when it does
 * not converge or the Jacobian is singular. */
static int lin_newton(Lin *lin, int first, int col, int n, const char *what)
{
    if (n == 0) return 0;
    double *jac = bg_malloc((size_t)n * (size_t)n * sizeof *jac);
    double *step = bg_malloc((size_t)n * sizeof *step);
    int status = -1;
    if (!jac || !step) {
        lin_nomem(lin);
        goto done;
    }
    for (int iteration = 0; iteration < 50; iteration++) {
        lin_eval(lin);
        double size = 0, change = 0;
        for (int r = 0; r < n; r++) {
            step[r] = lin->values[first + r];
            for (int c = 0; c < n; c++) jac[(size_t)r * n + c] = lin_d(lin, first + r, col + c);
        }
        if (!isfinite(step[0]) || solve_dense(n, 1, jac, step) < 0) break;
        for (int c = 0; c < n; c++) {
            double *value = &lin->vars[lin->col_var[col + c]];
            *value -= step[c];
            size = fmax(size, fabs(*value));
            change = fmax(change, fabs(step[c]));
        }
        if (!isfinite(change)) break;
        if (change <= 1e-12 * (1 + size)) {
            lin_eval(lin);
            status = 0;
            goto done;
        }
    }
    bg_error_at(lin->diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, (BgLoc){lin->graph->file, 0},
                "linearize: %s: Newton's method did not converge there (or a singular "
                "Jacobian)",
                what);
done:
    bg_free(jac);
    bg_free(step);
    return status;
}

/* The operating point in lin->vars: parameters, t, x, then a consistent z and x'. 0 or -1. */
static int lin_point(Lin *lin, const BgModel *model, double t, const double *x)
{
    const BgGraph *graph = lin->graph;
    for (int p = 0; p < graph->n_params && p < model->n_params; p++)
        lin->vars[graph->params[p].var] = model->params[p];
    lin->vars[graph->var_time] = t;
    for (int i = 0; i < lin->ns; i++) lin->vars[lin->col_var[i]] = x[i];
    /* G(z) = 0 from z = 0 */
    if (lin_newton(lin, lin->ns, lin->ns, lin->nz, "the algebraic unknowns") < 0) return -1;
    /* x' = R(x, z, x'): affine in x', so x' = (I - R_x')^-1 (R - R_x' x') from any x' (the
     * second pass only confirms it; a third would matter only to a law not affine in x') */
    int ns = lin->ns, xp = ns + lin->nz;
    double *m = bg_malloc(((size_t)ns * ns + 1) * sizeof *m);
    double *rhs = bg_malloc(((size_t)ns + 1) * sizeof *rhs);
    int status = -1;
    if (!m || !rhs) {
        lin_nomem(lin);
        goto done;
    }
    for (int iteration = 0; iteration < 3; iteration++) {
        lin_eval(lin);
        for (int r = 0; r < ns; r++) {
            rhs[r] = lin->values[r];
            for (int c = 0; c < ns; c++) {
                double slope = lin_d(lin, r, xp + c);
                m[(size_t)r * ns + c] = (r == c) - slope;
                rhs[r] -= slope * lin->vars[lin->col_var[xp + c]];
            }
        }
        if (solve_dense(ns, 1, m, rhs) < 0) {
            bg_error_at(lin->diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, (BgLoc){graph->file, 0},
                        "linearize: the derivatives do not follow from the states there "
                        "(singular mass matrix)");
            goto done;
        }
        for (int c = 0; c < ns; c++) lin->vars[lin->col_var[xp + c]] = rhs[c];
    }
    lin_eval(lin);
    for (int k = 0; k < ns + lin->nz + lin->ny; k++)
        if (!isfinite(lin->values[k])) {
            bg_error_at(lin->diags, BG_ERR_EVAL, BG_STAGE_SIMULATE, (BgLoc){graph->file, 0},
                        "linearize: the equations are not finite at t = %.9g", t);
            goto done;
        }
    status = 0;
done:
    bg_free(m);
    bg_free(rhs);
    return status;
}

/* The elimination of the header comment into out's a, b, c, d. 0 or -1. */
static int lin_matrices(Lin *lin, BgLinearization *out)
{
    int ns = lin->ns, nz = lin->nz, nu = lin->nu, ny = lin->ny, m = ns + nu;
    int xp = ns + nz, u0 = 2 * ns + nz;
    size_t big = (size_t)(ns + nz + 1) * (size_t)(m + ns + nz + 1);
    double *gz = bg_malloc(big * sizeof *gz), *w = bg_malloc(big * sizeof *w);
    double *mass = bg_malloc(big * sizeof *mass), *ab = bg_malloc(big * sizeof *ab);
    int status = -1;
    if (!gz || !w || !mass || !ab) {
        lin_nomem(lin);
        goto done;
    }
    /* W = G_z^-1 [G_x | G_u] */
    for (int k = 0; k < nz; k++) {
        for (int c = 0; c < nz; c++) gz[(size_t)k * nz + c] = lin_d(lin, ns + k, ns + c);
        for (int c = 0; c < m; c++)
            w[(size_t)k * m + c] = lin_d(lin, ns + k, c < ns ? c : u0 + c - ns);
    }
    if (solve_dense(nz, m, gz, w) < 0) {
        bg_error_at(lin->diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, (BgLoc){lin->graph->file, 0},
                    "linearize: the algebraic unknowns do not follow from the states there "
                    "(G_z singular)");
        goto done;
    }
    /* [A | B] = M^-1 ([R_x | R_u] - R_z W), M = I - R_x' */
    for (int r = 0; r < ns; r++) {
        for (int c = 0; c < m; c++) {
            double value = lin_d(lin, r, c < ns ? c : u0 + c - ns);
            for (int k = 0; k < nz; k++) value -= lin_d(lin, r, ns + k) * w[(size_t)k * m + c];
            ab[(size_t)r * m + c] = value;
        }
        for (int c = 0; c < ns; c++) mass[(size_t)r * ns + c] = (r == c) - lin_d(lin, r, xp + c);
    }
    /* an explicit rate (no x' in it) has M = I: no O(n^3) solve for nothing */
    int identity = 1;
    for (int r = 0; r < ns && identity; r++)
        for (int c = 0; c < ns && identity; c++) identity = mass[(size_t)r * ns + c] == (r == c);
    if (!identity && solve_dense(ns, m, mass, ab) < 0) {
        bg_error_at(lin->diags, BG_ERR_SOLVER, BG_STAGE_SIMULATE, (BgLoc){lin->graph->file, 0},
                    "linearize: the derivatives do not follow from the states there (singular "
                    "mass matrix)");
        goto done;
    }
    for (int r = 0; r < ns; r++) {
        for (int c = 0; c < ns; c++) out->a[(size_t)r * ns + c] = ab[(size_t)r * m + c];
        for (int j = 0; j < nu; j++) out->b[(size_t)r * nu + j] = ab[(size_t)r * m + ns + j];
    }
    /* [C | D] = [Y_x | Y_u] - Y_z W + Y_x' [A | B] */
    for (int o = 0; o < ny; o++) {
        int row = ns + nz + o;
        for (int c = 0; c < m; c++) {
            double value = lin_d(lin, row, c < ns ? c : u0 + c - ns);
            for (int k = 0; k < nz; k++) value -= lin_d(lin, row, ns + k) * w[(size_t)k * m + c];
            for (int i = 0; i < ns; i++) value += lin_d(lin, row, xp + i) * ab[(size_t)i * m + c];
            if (c < ns)
                out->c[(size_t)o * ns + c] = value;
            else
                out->d[(size_t)o * nu + c - ns] = value;
        }
    }
    status = 0;
done:
    bg_free(gz);
    bg_free(w);
    bg_free(mass);
    bg_free(ab);
    return status;
}

void bg_linearization_free(BgLinearization *lin)
{
    if (!lin) return;
    char **lists[] = {lin->state_names, lin->input_names, lin->output_names, lin->eliminated_names};
    int counts[] = {lin->n_states, lin->n_inputs, lin->n_outputs, lin->n_eliminated};
    for (int l = 0; l < 4; l++) {
        for (int i = 0; lists[l] && i < counts[l]; i++) bg_free(lists[l][i]);
        bg_free(lists[l]);
    }
    char **texts[] = {lin->a_text, lin->b_text, lin->c_text, lin->d_text};
    int sizes[] = {lin->n_states * lin->n_states, lin->n_states * lin->n_inputs,
                   lin->n_outputs * lin->n_states, lin->n_outputs * lin->n_inputs};
    for (int m = 0; m < 4; m++) {
        for (int k = 0; texts[m] && k < sizes[m]; k++) bg_free(texts[m][k]);
        bg_free(texts[m]);
    }
    bg_free(lin->a);
    bg_free(lin->b);
    bg_free(lin->c);
    bg_free(lin->d);
    bg_free(lin->x);
    bg_free(lin);
}

/* One block of the symbolic derivatives as text: rows [row0, row0 + rows) by columns
 * [col0, col0 + cols). NULL when out of memory. */
static char **lin_block(const Lin *lin, int row0, int rows, int col0, int cols)
{
    char **text = bg_calloc((size_t)rows * cols + 1, sizeof *text);
    for (int r = 0; text && r < rows; r++)
        for (int c = 0; c < cols; c++) {
            ExNode node = lin->symbolic[(size_t)(row0 + r) * lin->n_cols + col0 + c];
            text[(size_t)r * cols + c] =
                ex_print(lin->system->pool, node, bg_system_var_name_fn, lin->system);
            if (!text[(size_t)r * cols + c]) {
                for (int k = 0; k < r * cols + c; k++) bg_free(text[k]);
                bg_free(text);
                return NULL;
            }
        }
    return text;
}

/* A, B, C, D as expressions of an explicit model. 0, or -1 when out of memory. */
static int lin_texts(const Lin *lin, BgLinearization *out)
{
    int ns = lin->ns, nu = lin->nu, ny = lin->ny, u0 = 2 * ns + lin->nz;
    out->a_text = lin_block(lin, 0, ns, 0, ns);
    out->b_text = lin_block(lin, 0, ns, u0, nu);
    out->c_text = lin_block(lin, ns + lin->nz, ny, 0, ns);
    out->d_text = lin_block(lin, ns + lin->nz, ny, u0, nu);
    return out->a_text && out->b_text && out->c_text && out->d_text ? 0 : -1;
}

/* The result's arrays and names (the matrices still 0). NULL when out of memory. */
static BgLinearization *lin_result(const Lin *lin, const char *const *output_names, double t,
                                   const double *x)
{
    BgLinearization *out = bg_calloc(1, sizeof *out);
    if (!out) return NULL;
    const BgGraph *graph = lin->graph;
    int ns = lin->ns, nu = lin->nu, ny = lin->ny, nz = lin->nz;
    out->n_states = ns, out->n_inputs = nu, out->n_outputs = ny, out->n_eliminated = nz;
    out->t = t;
    out->a = bg_calloc((size_t)ns * ns + 1, sizeof *out->a);
    out->b = bg_calloc((size_t)ns * nu + 1, sizeof *out->b);
    out->c = bg_calloc((size_t)ny * ns + 1, sizeof *out->c);
    out->d = bg_calloc((size_t)ny * nu + 1, sizeof *out->d);
    out->x = bg_calloc((size_t)ns + 1, sizeof *out->x);
    out->state_names = bg_calloc((size_t)ns + 1, sizeof(char *));
    out->input_names = bg_calloc((size_t)nu + 1, sizeof(char *));
    out->output_names = bg_calloc((size_t)ny + 1, sizeof(char *));
    out->eliminated_names = bg_calloc((size_t)nz + 1, sizeof(char *));
    int failed = !out->a || !out->b || !out->c || !out->d || !out->x || !out->state_names ||
                 !out->input_names || !out->output_names || !out->eliminated_names;
    for (int i = 0; !failed && i < ns; i++) {
        out->x[i] = x[i];
        failed = !(out->state_names[i] = bg_strdup(graph->states[lin->state[i]].name));
    }
    for (int j = 0; !failed && j < nu; j++)
        failed = !(out->input_names[j] =
                       bg_strdup(graph->elements[lin->system->input_element[lin->input[j]]].id));
    for (int o = 0; !failed && o < ny; o++)
        failed = !(out->output_names[o] = bg_strdup(output_names[o]));
    for (int k = 0; !failed && k < nz; k++)
        failed = !(out->eliminated_names[k] =
                       bg_strdup(bg_system_var_name(lin->system, lin->system->algebraic[k].var)));
    if (!failed && lin->symbolic && lin_texts(lin, out) < 0) failed = 1;
    if (failed) {
        bg_linearization_free(out);
        return NULL;
    }
    return out;
}

/* Copies the errors of from into to (the analysis form's notes repeat the model's own);
 * returns the first one's code. */
static BgStatus copy_errors(const BgDiags *from, BgDiags *to)
{
    BgStatus first = BG_ERR_NOMEM; /* a build that failed without saying why */
    for (int i = bg_diags_count(from) - 1; i >= 0; i--) {
        const BgDiag *d = bg_diags_get(from, i);
        if (d->severity == BG_ERROR) first = d->code;
    }
    for (int i = 0; i < bg_diags_count(from); i++) {
        const BgDiag *d = bg_diags_get(from, i);
        if (d->severity == BG_ERROR)
            bg_diag_add(to, d->severity, d->code, d->file, d->line, d->stage, "%s", d->message);
    }
    return first;
}

/* A warning for each row of the result with an entry that is not finite: a law that is not
 * differentiable at the point (sqrt at 0, abs at 0). */
static void warn_not_finite(const BgLinearization *lin, const BgGraph *graph, BgDiags *diags)
{
    int ns = lin->n_states, nu = lin->n_inputs;
    for (int r = 0; r < ns + lin->n_outputs; r++) {
        int finite = 1;
        const double *left = r < ns ? lin->a + (size_t)r * ns : lin->c + (size_t)(r - ns) * ns;
        const double *right = r < ns ? lin->b + (size_t)r * nu : lin->d + (size_t)(r - ns) * nu;
        for (int c = 0; c < ns; c++) finite = finite && isfinite(left[c]);
        for (int c = 0; c < nu; c++) finite = finite && isfinite(right[c]);
        if (!finite)
            bg_diag_add(diags, BG_WARNING, BG_ERR_EVAL, graph->file, 0, BG_STAGE_SIMULATE,
                        "linearize: %s '%s' is not differentiable at the operating point (a "
                        "derivative that is not finite)",
                        r < ns ? "the rate of" : "output",
                        r < ns ? lin->state_names[r] : lin->output_names[r - ns]);
    }
}

BgStatus bg_linearize(BgGraph *graph, const BgModel *model, const BgLinearizeOptions *options,
                      BgLinearization **out, BgDiags *diags)
{
    const BgLoc nowhere = {NULL, 0};
    if (out) *out = NULL;
    if (!graph || !model || !out) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, nowhere, "linearize: no model");
        return BG_ERR_USAGE;
    }
    if (load_lapack(diags) < 0) return BG_ERR_USAGE;
    if (model->n_unknowns > LINEARIZE_MAX_UNKNOWNS) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, nowhere,
                    "linearize: %d unknowns: the matrices are dense, for models of at most %d",
                    model->n_unknowns, LINEARIZE_MAX_UNKNOWNS);
        return BG_ERR_USAGE;
    }
    BgSystemOptions system_options;
    bg_system_options_init(&system_options);
    system_options.inputs = 1;
    BgDiags *build_diags = bg_diags_new();
    Lin lin = {.graph = graph, .diags = diags};
    lin.system = build_diags ? bg_system_build_with(graph, &system_options, build_diags) : NULL;
    const char **output_names = NULL;
    BgStatus status = BG_ERR_NOMEM;
    if (!build_diags) {
        lin_nomem(&lin);
        goto done;
    }
    if (!lin.system) {
        status = copy_errors(build_diags, diags);
        goto done;
    }
    lin.nz = lin.system->n_algebraic;
    lin.state = bg_malloc(((size_t)graph->n_states + 1) * sizeof *lin.state);
    if (!lin.state) goto nomem;
    for (int s = 0; s < graph->n_states; s++)
        if (!lin.system->dependent_full || lin.system->dependent_full[s] == EX_NONE)
            lin.state[lin.ns++] = s;
    int same = lin.ns == model->n_states;
    for (int i = 0; same && i < lin.ns; i++)
        same = strcmp(graph->states[lin.state[i]].name, bg_model_state_name(model, i)) == 0;
    if (!same) {
        status = BG_ERR_USAGE;
        bg_error_at(diags, status, BG_STAGE_SIMULATE, nowhere,
                    "linearize: the model was not compiled from this graph");
        goto done;
    }
    if (choose_inputs(&lin, options) < 0) {
        status = lin.failure != BG_OK ? lin.failure : BG_ERR_NAME;
        goto done;
    }
    lin.ny = count_outputs(graph, options);
    output_names = bg_calloc((size_t)lin.ny + 1, sizeof *output_names);
    if (!output_names) goto nomem;
    if (lin_prepare(&lin, options, output_names) < 0) {
        status = lin.failure;
        goto done;
    }
    const double *x = options && options->x ? options->x : model->y0;
    double t = options ? options->t : 0;
    if (lin_point(&lin, model, t, x) < 0) {
        status = lin.failure != BG_OK ? lin.failure : BG_ERR_SOLVER;
        goto done;
    }
    BgLinearization *result = lin_result(&lin, output_names, t, x);
    if (!result) goto nomem;
    if (lin_matrices(&lin, result) < 0) {
        status = lin.failure != BG_OK ? lin.failure : BG_ERR_SOLVER;
        bg_linearization_free(result);
        goto done;
    }
    warn_not_finite(result, graph, diags);
    *out = result;
    status = BG_OK;
    goto done;
nomem:
    status = BG_ERR_NOMEM;
    lin_nomem(&lin);
done:
    bg_free(output_names);
    bg_free(lin.state);
    bg_free(lin.input);
    bg_free(lin.row);
    bg_free(lin.col_var);
    bg_free(lin.symbolic);
    ex_tape_free(lin.tape);
    bg_free(lin.vars);
    bg_free(lin.scratch);
    bg_free(lin.values);
    bg_system_free(lin.system);
    bg_diags_free(build_diags);
    return status;
}

BgStatus bg_frequency_response(const BgLinearization *lin, double omega, double *re, double *im,
                               BgDiags *diags)
{
    const BgLoc nowhere = {NULL, 0};
    if (!lin || !re || !im) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, nowhere,
                    "frequency response: no "
                    "linearisation");
        return BG_ERR_USAGE;
    }
    int n = lin->n_states, m = lin->n_inputs, p = lin->n_outputs;
    for (size_t k = 0; k < (size_t)p * m; k++) re[k] = lin->d[k], im[k] = 0;
    if (n == 0 || m == 0 || p == 0) return BG_OK;
    if (load_lapack(diags) < 0) return BG_ERR_USAGE;
    lapack_complex_double *k = bg_malloc((size_t)n * n * sizeof *k);
    lapack_complex_double *x = bg_malloc((size_t)n * m * sizeof *x);
    lapack_int *pivots = bg_malloc((size_t)n * sizeof *pivots);
    BgStatus status = BG_ERR_NOMEM;
    if (!k || !x || !pivots) {
        bg_error_at(diags, status, BG_STAGE_SIMULATE, nowhere, "frequency response: out of memory");
        goto done;
    }
    /* (jw I - A) X = B, then G = C X + D */
    for (int r = 0; r < n; r++) {
        for (int c = 0; c < n; c++)
            k[(size_t)r * n + c] = -lin->a[(size_t)r * n + c] + (r == c ? omega : 0) * I;
        for (int c = 0; c < m; c++) x[(size_t)r * m + c] = lin->b[(size_t)r * m + c];
    }
    if (lapack.zgesv(LAPACK_ROW_MAJOR, n, m, k, n, pivots, x, m) != 0) {
        status = BG_ERR_SOLVER;
        bg_error_at(diags, status, BG_STAGE_SIMULATE, nowhere,
                    "frequency response: jwI - A is singular at w = %.9g rad/s (a pole on the "
                    "imaginary axis)",
                    omega);
        goto done;
    }
    for (int o = 0; o < p; o++)
        for (int j = 0; j < m; j++)
            for (int i = 0; i < n; i++) {
                double c = lin->c[(size_t)o * n + i];
                re[(size_t)o * m + j] += c * creal(x[(size_t)i * m + j]);
                im[(size_t)o * m + j] += c * cimag(x[(size_t)i * m + j]);
            }
    status = BG_OK;
done:
    bg_free(k);
    bg_free(x);
    bg_free(pivots);
    return status;
}

/* The monic polynomial with the eigenvalues of the n x n a as roots, highest power first, into
 * poly (n + 1 numbers): a product of (s - l) for each real l and of s^2 - 2 Re(l) s + |l|^2
 * for each pair (dgeev gives a pair next to each other, the positive imaginary part first). */
static BgStatus characteristic_polynomial(int n, const double *a, double *poly, BgDiags *diags)
{
    double *re = bg_malloc(((size_t)n + 1) * sizeof *re),
           *im = bg_malloc(((size_t)n + 1) * sizeof *im);
    BgStatus status = re && im ? bg_eigenvalues(n, a, re, im, diags) : BG_ERR_NOMEM;
    if (status == BG_ERR_NOMEM)
        bg_error_at(diags, status, BG_STAGE_SIMULATE, (BgLoc){NULL, 0},
                    "transfer function: out of "
                    "memory");
    int degree = 0;
    poly[0] = 1;
    for (int i = 0; status == BG_OK && i < n; i++) {
        /* multiply poly (degree) by s - l or by s^2 + b1 s + b0 */
        double b1 = -re[i], b0 = 0;
        int step = 1;
        if (im[i] != 0 && i + 1 < n) {
            b1 = -2 * re[i], b0 = re[i] * re[i] + im[i] * im[i], step = 2;
            i++;
        }
        for (int k = degree + 1; k <= degree + step; k++) poly[k] = 0;
        for (int k = degree; k >= 0; k--) {
            double coefficient = poly[k];
            if (step == 1) {
                poly[k + 1] += b1 * coefficient;
            } else {
                poly[k + 1] += b1 * coefficient;
                poly[k + 2] += b0 * coefficient;
            }
        }
        degree += step;
    }
    bg_free(re);
    bg_free(im);
    return status;
}

/* The SISO transfer function from the characteristic polynomials (the matrix determinant
 * lemma): with b the input's column of B and c the output's row of C,
 *   det(sI - A + b c) = det(sI - A) (1 + c (sI - A)^-1 b)
 * so c (sI - A)^-1 b = (charpoly(A - b c) - charpoly(A)) / charpoly(A), and
 *   G(s) = (charpoly(A - b c) - charpoly(A) + d charpoly(A)) / charpoly(A).
 * No polynomial matrix inverse, only two eigenvalue problems (LAPACK). The difference of the
 * two monic polynomials cancels s^n exactly; its other coefficients carry the eigenvalues'
 * rounding, about 1e-15 of the coefficients' size for a well-conditioned A. */
BgStatus bg_transfer_function(const BgLinearization *lin, int output, int input, double *num,
                              double *den, BgDiags *diags)
{
    const BgLoc nowhere = {NULL, 0};
    if (!lin || !num || !den || output < 0 || output >= lin->n_outputs || input < 0 ||
        input >= lin->n_inputs) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, nowhere,
                    "transfer function: no such output and input");
        return BG_ERR_USAGE;
    }
    int n = lin->n_states, m = lin->n_inputs;
    double d = lin->d[(size_t)output * m + input];
    double *closed = bg_malloc(((size_t)n * n + 1) * sizeof *closed);
    if (!closed) {
        bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_SIMULATE, nowhere,
                    "transfer function: out of memory");
        return BG_ERR_NOMEM;
    }
    for (int r = 0; r < n; r++)
        for (int c = 0; c < n; c++)
            closed[(size_t)r * n + c] =
                lin->a[(size_t)r * n + c] -
                lin->b[(size_t)r * m + input] * lin->c[(size_t)output * n + c];
    BgStatus status = characteristic_polynomial(n, lin->a, den, diags);
    if (status == BG_OK) status = characteristic_polynomial(n, closed, num, diags);
    /* a difference below the rounding of its two terms (each coefficient is a sum of n-fold
     * products of eigenvalues, good to about n ulps) is no coefficient: 0 */
    for (int k = 0; status == BG_OK && k <= n; k++) {
        double difference = num[k] - den[k];
        if (fabs(difference) <= 16.0 * (n + 1) * DBL_EPSILON * fmax(fabs(num[k]), fabs(den[k])))
            difference = 0;
        num[k] = difference + d * den[k];
    }
    bg_free(closed);
    return status;
}
