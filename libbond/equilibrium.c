/* Equilibria: the states at which nothing changes, f(t, x) = 0 (an explicit model) or
 * F(t, y, 0) = 0 (a DAE: the states and the algebraic unknowns together), found by KINSOL's
 * Newton iteration with a line search, with the model's own analytic Jacobian (df/dy, or
 * dF/dy, the DAE's with cj = 0) copied into a dense matrix. */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include <kinsol/kinsol.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_version.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "internal.h"
#include "nvector.h"

/* Beyond this many unknowns the dense Newton matrix (n^2 numbers) is refused. */
#define EQUILIBRIUM_DENSE_MAX 2000

typedef struct {
    const BgModel *model;
    BgWork *work;
    double t;
    double *zeros;  /* y' = 0 for a DAE's residual */
    double *values; /* the Jacobian's pattern entries */
    char message[512];
} Equilibrium;

static int rates_fn(N_Vector u, N_Vector f, void *user)
{
    Equilibrium *eq = user;
    const double *y = N_VGetArrayPointer(u);
    double *out = N_VGetArrayPointer(f);
    int status = eq->model->explicit_ode
                     ? bg_work_rates(eq->model, eq->work, eq->t, y, out)
                     : bg_work_residual(eq->model, eq->work, eq->t, y, eq->zeros, out);
    return status < 0 ? 1 : 0; /* recoverable: the line search steps back */
}

static int jacobian_fn(N_Vector u, N_Vector f, SUNMatrix jac, void *user, N_Vector tmp1,
                       N_Vector tmp2)
{
    (void)f, (void)tmp1, (void)tmp2;
    Equilibrium *eq = user;
    const BgModel *model = eq->model;
    const double *y = N_VGetArrayPointer(u);
    const int *colptr, *rows;
    int n = model->explicit_ode ? model->n_states : model->n_unknowns, status;
    if (model->explicit_ode) {
        colptr = model->jac_colptr, rows = model->jac_rows;
        status = bg_work_jacobian(model, eq->work, eq->t, y, eq->values);
    } else {
        colptr = model->dae_colptr, rows = model->dae_rows;
        status = bg_work_dae_jacobian(model, eq->work, eq->t, y, eq->zeros, 0.0, eq->values);
    }
    if (status < 0) return 1;
    SUNMatZero(jac);
    for (int c = 0; c < n; c++)
        for (int k = colptr[c]; k < colptr[c + 1]; k++) SM_ELEMENT_D(jac, rows[k], c) = eq->values[k];
    return 0;
}

#if SUNDIALS_VERSION_MAJOR < 7
static void error_fn(int code, const char *module, const char *function, char *msg, void *user)
{
    (void)code, (void)module, (void)function;
    Equilibrium *eq = user;
    snprintf(eq->message, sizeof eq->message, "%s", msg);
}
#endif

static const char *kinsol_reason(int flag)
{
    switch (flag) {
    case KIN_LINESEARCH_NONCONV:
        return "the line search found no better point (no equilibrium near the guess?)";
    case KIN_MAXITER_REACHED: return "no convergence in 200 Newton iterations";
    case KIN_MXNEWT_5X_EXCEEDED: return "the Newton steps grew without bound";
    case KIN_LSETUP_FAIL:
    case KIN_LSOLVE_FAIL:
        return "the Jacobian is singular there: no equilibrium is isolated near the guess (a "
               "conserved quantity, a free motion, or none at all)";
    case KIN_SYSFUNC_FAIL:
    case KIN_FIRST_SYSFUNC_ERR:
    case KIN_REPTD_SYSFUNC_ERR: return "the rates are not finite there";
    default: return "KINSOL failed";
    }
}

BgStatus bg_model_equilibrium(const BgModel *model, double t, const double *guess, double *x,
                              BgDiags *diags)
{
    const BgLoc nowhere = {NULL, 0};
    if (!model || !x) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, nowhere, "equilibrium: no model");
        return BG_ERR_USAGE;
    }
    int n = model->explicit_ode ? model->n_states : model->n_unknowns;
    if (n == 0) return BG_OK;
    if (n > EQUILIBRIUM_DENSE_MAX) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_SIMULATE, nowhere,
                    "equilibrium: %d unknowns, more than the %d a dense Newton matrix is made for",
                    n, EQUILIBRIUM_DENSE_MAX);
        return BG_ERR_USAGE;
    }
    Equilibrium eq = {model, bg_work_new(model), t, NULL, NULL, ""};
    int nnz = model->explicit_ode ? model->jac_nnz : model->dae_nnz;
    eq.zeros = bg_calloc((size_t)model->n_unknowns + 1, sizeof(double));
    eq.values = bg_calloc((size_t)nnz + 1, sizeof(double));
    SUNContext context = NULL;
    N_Vector u = NULL, scale = NULL;
    SUNMatrix jac = NULL;
    SUNLinearSolver solver = NULL;
    void *kinsol = NULL;
    BgStatus status = BG_ERR_NOMEM;
#if SUNDIALS_VERSION_MAJOR >= 7
    int made = SUNContext_Create(SUN_COMM_NULL, &context) == 0;
#else
    int made = SUNContext_Create(NULL, &context) == 0;
#endif
    if (made) {
        u = bg_nvector_new(n, context);
        scale = bg_nvector_new(n, context);
        jac = SUNDenseMatrix(n, n, context);
        solver = u && jac ? SUNLinSol_Dense(u, jac, context) : NULL;
        kinsol = KINCreate(context);
    }
    if (eq.work && eq.zeros && eq.values && u && scale && jac && solver && kinsol) {
        double *start = N_VGetArrayPointer(u);
        memcpy(start, model->y0, (size_t)n * sizeof(double));
        if (guess) memcpy(start, guess, (size_t)model->n_states * sizeof(double));
        N_VConst(1.0, scale);
#if SUNDIALS_VERSION_MAJOR < 7
        KINSetErrHandlerFn(kinsol, error_fn, &eq);
#endif
        int flag = KINInit(kinsol, rates_fn, u);
        if (flag == KIN_SUCCESS) flag = KINSetUserData(kinsol, &eq);
        if (flag == KIN_SUCCESS) flag = KINSetLinearSolver(kinsol, solver, jac);
        if (flag == KIN_SUCCESS) flag = KINSetJacFn(kinsol, jacobian_fn);
        if (flag == KIN_SUCCESS) flag = KINSetNumMaxIters(kinsol, 200);
        if (flag == KIN_SUCCESS) flag = KINSetFuncNormTol(kinsol, 1e-12);
        if (flag == KIN_SUCCESS) flag = KINSetScaledStepTol(kinsol, 1e-14);
        /* KINSOL bounds a step by 1000 |u0|, nothing at all from a guess of 0 (at rest) */
        if (flag == KIN_SUCCESS) flag = KINSetMaxNewtonStep(kinsol, 1e12);
        if (flag == KIN_SUCCESS) flag = KINSol(kinsol, u, KIN_LINESEARCH, scale, scale);
        if (flag >= 0) {
            memcpy(x, start, (size_t)model->n_states * sizeof(double));
            status = BG_OK;
        } else {
            status = flag == KIN_MEM_FAIL ? BG_ERR_NOMEM : BG_ERR_SOLVER;
            bg_error_at(diags, status, BG_STAGE_SIMULATE, nowhere,
                        "equilibrium: %s, from the %s%s%s%s", kinsol_reason(flag),
                        guess ? "given state" : "initial state", eq.message[0] ? " (KINSOL: " : "",
                        eq.message, eq.message[0] ? ")" : "");
        }
    }
    if (status == BG_ERR_NOMEM && !made)
        bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_SIMULATE, nowhere, "equilibrium: out of memory");
    if (kinsol) KINFree(&kinsol);
    if (solver) SUNLinSolFree(solver);
    if (jac) SUNMatDestroy(jac);
    if (u) N_VDestroy(u);
    if (scale) N_VDestroy(scale);
    if (context) SUNContext_Free(&context);
    bg_free(eq.zeros);
    bg_free(eq.values);
    bg_work_free(eq.work);
    return status;
}
