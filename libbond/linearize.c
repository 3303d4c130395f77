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
#include <dlfcn.h>
#include <lapacke.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

typedef lapack_int (*DgesvFn)(int, lapack_int, lapack_int, double *, lapack_int, lapack_int *,
                              double *, lapack_int);
typedef lapack_int (*DgeevFn)(int, char, char, lapack_int, double *, lapack_int, double *,
                              double *, double *, lapack_int, double *, lapack_int);
static struct {
    int tried;
    DgesvFn dgesv;
    DgeevFn dgeev;
} lapack;

/* 0 when LAPACKE's two functions are there, or -1 with the reason in diags. */
static int load_lapack(BgDiags *diags)
{
    if (!lapack.tried) {
        lapack.tried = 1;
        void *library = dlopen("liblapacke.so.3", RTLD_NOW | RTLD_LOCAL);
        if (library) {
            lapack.dgesv = (DgesvFn)dlsym(library, "LAPACKE_dgesv");
            lapack.dgeev = (DgeevFn)dlsym(library, "LAPACKE_dgeev");
        }
    }
    if (lapack.dgesv && lapack.dgeev) return 0;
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
