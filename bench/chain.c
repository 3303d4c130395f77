/* The baseline of `make bench`: the chain of ../shared/bench/chain.md written by hand in C,
 * solved with IDA + KLU the way libbond solves it, so that bond's time and memory can be
 * measured against what a careful programmer gets from the same solver.
 *
 *   build/bench/chain N        prints the chain.md checksums of the state at t = 10 and IDA's
 *                              counters, one "name value" per line
 *
 * The problem: 2N states interleaved as bond numbers them (p_1, q_1, p_2, q_2, ...; storage
 * elements in file order), so KLU sees the same matrix in the same order:
 *   p_k' = e_{k-1} - R p_k/L - q_k/C     e_0 = E, e_{k-1} = q_{k-1}/C
 *   q_k' = p_k/L - p_{k+1}/L  (k < N),   q_N' = p_N/L - q_N/(C RL)
 * IDA sees F(t, y, y') = y' - f(y) with the iteration matrix J = cj I - df/dy in CSC.
 *
 * The IDA set-up is libbond's (libbond/solve.c, run_setup) for an explicit ODE, setting for
 * setting, so the comparison measures the front end and the evaluation, not a different
 * solver configuration:
 *   - IDASStolerances(rtol 1e-6, atol 1e-8), scalar;
 *   - y'(0) = f(y(0)) computed directly: no IDACalcIC and no IDASetId (all unknowns are
 *     differential);
 *   - IDASetMaxNumSteps(100000) (bond's MAX_STEPS_PER_OUTPUT), IDASetStopTime(10);
 *   - everything else IDA's default: maximum order 5, Newton with the default convergence
 *     coefficient, KLU with its default ordering (COLAMD);
 *   - an analytic Jacobian (IDASetJacFn) that rewrites the CSC pattern and values on every call,
 *     as bond's does (IDA zeroes the sparse matrix, pattern included, before calling it);
 *   - one IDASolve(tout = 10, IDA_NORMAL), as `bond simulate -t 10 --dt 10` does.
 * The vectors are libbond's -O2 serial N_Vector (libbond/nvector.h) when that header exists,
 * otherwise SUNDIALS's N_VNew_Serial; the "nvector" line of the output says which.
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <idas/idas.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_types.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_sparse.h>

/* The one switch between libbond's N_Vector and SUNDIALS's. */
#if !defined(BENCH_NVECTOR_SERIAL) && defined(__has_include)
#if __has_include("../libbond/nvector.h")
#include "../libbond/nvector.h"
#define BENCH_NVECTOR_NEW(length, context) bg_nvector_new((length), (context))
#define BENCH_NVECTOR_NAME                 "libbond"
#endif
#endif
#ifndef BENCH_NVECTOR_NEW
#define BENCH_NVECTOR_NEW(length, context) N_VNew_Serial((length), (context))
#define BENCH_NVECTOR_NAME                 "sundials-serial"
#endif

/* chain.md's parameters, horizon and tolerances; bond's step limit (solve.c). */
static const double L = 1.0, R = 0.5, C = 1.0, RL = 1.0, E = 1.0;
#define T_END     10.0
#define RTOL      1e-6
#define ATOL      1e-8
#define MAX_STEPS 100000L

typedef struct {
    sunindextype n_stages;
} Chain;

/* f(y) into rate: the right-hand side of chain.md. */
static void chain_rates(const Chain *chain, const double *y, double *rate)
{
    const sunindextype n = chain->n_stages;
    double e_prev = E;
    for (sunindextype k = 0; k < n; k++) {
        const double p = y[2 * k], q = y[2 * k + 1];
        rate[2 * k] = e_prev - R * p / L - q / C;
        rate[2 * k + 1] = k + 1 < n ? p / L - y[2 * k + 2] / L : p / L - q / (C * RL);
        e_prev = q / C;
    }
}

static int residual_fn(sunrealtype t, N_Vector y, N_Vector yp, N_Vector res, void *user)
{
    (void)t;
    const Chain *chain = user;
    const double *state = N_VGetArrayPointer(y), *rate = N_VGetArrayPointer(yp);
    double *out = N_VGetArrayPointer(res);
    const sunindextype n = chain->n_stages;
    double e_prev = E;
    for (sunindextype k = 0; k < n; k++) {
        const double p = state[2 * k], q = state[2 * k + 1];
        out[2 * k] = rate[2 * k] - (e_prev - R * p / L - q / C);
        out[2 * k + 1] =
            rate[2 * k + 1] - (k + 1 < n ? p / L - state[2 * k + 2] / L : p / L - q / (C * RL));
        e_prev = q / C;
    }
    return 0;
}

/* J = cj I - df/dy, column by column, rows ascending:
 *   column p_k: q_{k-1} (k > 1): 1/L;  p_k: cj + R/L;  q_k: -1/L
 *   column q_k: p_k: 1/C;  q_k: cj (+ 1/(C RL) for k = N);  p_{k+1} (k < N): -1/C */
static int jacobian_fn(sunrealtype t, sunrealtype cj, N_Vector y, N_Vector yp, N_Vector res,
                       SUNMatrix matrix, void *user, N_Vector tmp1, N_Vector tmp2, N_Vector tmp3)
{
    (void)t, (void)y, (void)yp, (void)res, (void)tmp1, (void)tmp2, (void)tmp3;
    const Chain *chain = user;
    const sunindextype n = chain->n_stages;
    sunindextype *colptr = SUNSparseMatrix_IndexPointers(matrix);
    sunindextype *rows = SUNSparseMatrix_IndexValues(matrix);
    double *data = SUNSparseMatrix_Data(matrix);
    sunindextype nz = 0;
    for (sunindextype k = 0; k < n; k++) {
        const sunindextype p = 2 * k, q = 2 * k + 1;
        colptr[p] = nz;
        if (k > 0) rows[nz] = p - 1, data[nz++] = 1.0 / L;
        rows[nz] = p, data[nz++] = cj + R / L;
        rows[nz] = q, data[nz++] = -1.0 / L;
        colptr[q] = nz;
        rows[nz] = p, data[nz++] = 1.0 / C;
        if (k + 1 < n) {
            rows[nz] = q, data[nz++] = cj;
            rows[nz] = q + 1, data[nz++] = -1.0 / C;
        } else {
            rows[nz] = q, data[nz++] = cj + 1.0 / (C * RL);
        }
    }
    colptr[2 * n] = nz;
    return 0;
}

static int fail(const char *what, int flag)
{
    fprintf(stderr, "chain: %s failed (%d)\n", what, flag);
    return 1;
}

int main(int argc, char **argv)
{
    char *end = NULL;
    errno = 0;
    long stages = argc == 2 ? strtol(argv[1], &end, 10) : 0;
    if (argc != 2 || errno || !end || *end || stages < 1) {
        fprintf(stderr, "usage: %s N   (the chain of chain.md, N >= 1 stages, to t = 10)\n",
                argv[0]);
        return 2;
    }
    Chain chain = {(sunindextype)stages};
    const sunindextype n = 2 * chain.n_stages, nnz = 6 * chain.n_stages - 2;

    SUNContext context = NULL;
    if (SUNContext_Create(NULL, &context) != 0) return fail("SUNContext_Create", -1);
    N_Vector y = BENCH_NVECTOR_NEW(n, context), yp = BENCH_NVECTOR_NEW(n, context);
    if (!y || !yp) return fail("N_Vector", -1);
    double *state = N_VGetArrayPointer(y);
    for (sunindextype k = 0; k < chain.n_stages; k++) {
        state[2 * k] = 0.0;
        state[2 * k + 1] = (double)((k + 1) % 10) / 10.0; /* = the XML's "0.3", bit for bit */
    }
    chain_rates(&chain, state, N_VGetArrayPointer(yp)); /* consistent y'(0) = f(y(0)) */

    SUNMatrix matrix = SUNSparseMatrix(n, n, nnz, CSC_MAT, context);
    SUNLinearSolver solver = matrix ? SUNLinSol_KLU(y, matrix, context) : NULL;
    if (!solver) return fail("SUNLinSol_KLU", -1);
    void *ida = IDACreate(context);
    if (!ida) return fail("IDACreate", -1);
    int flag;
    if ((flag = IDAInit(ida, residual_fn, 0.0, y, yp)) != IDA_SUCCESS) return fail("IDAInit", flag);
    if ((flag = IDASetUserData(ida, &chain)) != IDA_SUCCESS) return fail("IDASetUserData", flag);
    if ((flag = IDASStolerances(ida, RTOL, ATOL)) != IDA_SUCCESS)
        return fail("IDASStolerances", flag);
    if ((flag = IDASetLinearSolver(ida, solver, matrix)) != IDA_SUCCESS)
        return fail("IDASetLinearSolver", flag);
    if ((flag = IDASetJacFn(ida, jacobian_fn)) != IDA_SUCCESS) return fail("IDASetJacFn", flag);
    if ((flag = IDASetMaxNumSteps(ida, MAX_STEPS)) != IDA_SUCCESS)
        return fail("IDASetMaxNumSteps", flag);
    if ((flag = IDASetStopTime(ida, T_END)) != IDA_SUCCESS) return fail("IDASetStopTime", flag);

    sunrealtype t_reached = 0;
    if ((flag = IDASolve(ida, T_END, &t_reached, y, yp, IDA_NORMAL)) < 0)
        return fail("IDASolve", flag);

    double sum_p = 0, sum_q = 0, energy = 0, wsum = 0;
    for (sunindextype k = 0; k < chain.n_stages; k++) {
        const double p = state[2 * k], q = state[2 * k + 1];
        sum_p += p;
        sum_q += q;
        energy += p * p / (2 * L) + q * q / (2 * C);
        wsum += (double)((k + 1) % 7 + 1) * (p + q);
    }
    long steps = 0, res_evals = 0, ls_res_evals = 0, jac_evals = 0, err_fails = 0, conv_fails = 0;
    IDAGetNumSteps(ida, &steps);
    IDAGetNumResEvals(ida, &res_evals);
    IDAGetNumLinResEvals(ida, &ls_res_evals);
    IDAGetNumJacEvals(ida, &jac_evals);
    IDAGetNumErrTestFails(ida, &err_fails);
    IDAGetNumNonlinSolvConvFails(ida, &conv_fails);
    printf("N %ld\nt %.17g\nsum_p %.17g\nsum_q %.17g\nH %.17g\nwsum %.17g\np_1 %.17g\nq_N %.17g\n"
           "steps %ld\nresidual_evals %ld\njacobian_evals %ld\nerror_test_failures %ld\n"
           "convergence_failures %ld\nnvector %s\n",
           stages, t_reached, sum_p, sum_q, energy, wsum, state[0], state[n - 1], steps,
           res_evals + ls_res_evals, jac_evals, err_fails, conv_fails, BENCH_NVECTOR_NAME);

    IDAFree(&ida);
    SUNLinSolFree(solver);
    SUNMatDestroy(matrix);
    N_VDestroy(y);
    N_VDestroy(yp);
    SUNContext_Free(&context);
    return fflush(stdout) == 0 ? 0 : 1;
}
