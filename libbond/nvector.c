/* libbond's serial N_Vector: every operation of SUNDIALS 6.4's nvecserial but printing, fused
 * and vector-array operations included, compiled at the library's optimisation level.
 *
 * The numbers are nvecserial's: each element goes through the same floating-point operations
 * in the same order (the special cases of N_VLinearSum such as a*(x+y) for a == b included,
 * since they round differently), and every reduction adds in index order. Only the loops
 * differ: tight, with no call per element, and free for the compiler to vectorise. Where
 * SUNDIALS lets an output be one of the inputs (z == x in N_VLinearSum, z == X[0] in
 * N_VLinearCombination), it is the same array element for element; that is no loop-carried
 * dependence, so those loops are marked BG_SIMD_LOOP instead of taking restrict pointers. */
#include <stdlib.h>
#include <string.h>

#include <nvector/nvector_serial.h>
#include <sundials/sundials_math.h>

#include "internal.h"
#include "nvector.h"

#if !defined(SUNDIALS_DOUBLE_PRECISION)
#error "libbond needs SUNDIALS built with double precision (sunrealtype double)"
#endif

/* Each iteration touches element i of each array only; outputs may be inputs, element for
 * element, but never overlap them otherwise. */
#if defined(__clang__)
#define BG_SIMD_LOOP _Pragma("clang loop vectorize(assume_safety)")
#elif defined(__GNUC__)
#define BG_SIMD_LOOP _Pragma("GCC ivdep")
#else
#define BG_SIMD_LOOP
#endif

/* serial first: NV_DATA_S, NV_LENGTH_S and N_VGetArrayPointer_Serial read it as nvecserial's
 * content. owned is what N_VDestroy frees, whatever N_VSetArrayPointer has put into
 * serial.data since (nvecserial would free that pointer, a caller's array included). */
typedef struct {
    struct _N_VectorContent_Serial serial;
    double *owned;
    int hooked; /* block and data from bg_malloc (1) or from malloc (0) */
} Content;

/* The vector and its content in one allocation. */
typedef struct {
    struct _generic_N_Vector vector;
    Content content;
} Block;

static const struct _generic_N_Vector_Ops vector_ops;

static Content *content_of(N_Vector v)
{
    return (Content *)v->content;
}

static double *data_of(N_Vector v)
{
    return content_of(v)->serial.data;
}

static sunindextype length_of(N_Vector v)
{
    return content_of(v)->serial.length;
}

/* libbond's own vectors come from the hook, so that the allocation-failure tests reach them.
 * Clones do not: SUNDIALS 6.4's N_VClone and N_VCloneEmpty write into the clone without
 * checking it for NULL, so a failing hook inside IDA would crash it. Clones take memory where
 * the rest of SUNDIALS does. */
static void *take(int hooked, size_t size)
{
    return hooked ? bg_malloc(size) : malloc(size);
}

static void give_back(int hooked, void *ptr)
{
    if (hooked)
        bg_free(ptr);
    else
        free(ptr);
}

/* A vector without data (serial.data NULL), or NULL. */
static N_Vector vector_alloc(sunindextype length, SUNContext ctx, int hooked)
{
    if (length < 0 || !ctx) return NULL;
    Block *block = take(hooked, sizeof *block);
    if (!block) return NULL;
    memset(block, 0, sizeof *block);
    block->content.serial.length = length;
    block->content.serial.own_data = SUNFALSE;
    block->content.hooked = hooked;
    block->vector.content = &block->content;
    /* IDA and the solvers only read a vector's ops: one shared, read-only table. */
    block->vector.ops = (N_Vector_Ops)&vector_ops;
    block->vector.sunctx = ctx;
    return &block->vector;
}

static void vector_destroy(N_Vector v)
{
    if (!v) return;
    Content *content = content_of(v);
    int hooked = content->hooked;
    give_back(hooked, content->owned);
    give_back(hooked, (Block *)v); /* the vector is the block's first member */
}

/* A vector with data of its own, or NULL (nothing left allocated). */
static N_Vector vector_new(sunindextype length, SUNContext ctx, int hooked)
{
    N_Vector v = vector_alloc(length, ctx, hooked);
    if (!v || length == 0) return v;
    double *data = NULL;
    if ((size_t)length <= SIZE_MAX / sizeof *data)
        data = take(hooked, (size_t)length * sizeof *data);
    if (!data) {
        vector_destroy(v);
        return NULL;
    }
    Content *content = content_of(v);
    content->serial.data = content->owned = data;
    content->serial.own_data = SUNTRUE;
    return v;
}

N_Vector bg_nvector_new(sunindextype length, SUNContext ctx)
{
    return vector_new(length, ctx, 1);
}

N_Vector bg_nvector_wrap(sunindextype length, double *data, SUNContext ctx)
{
    N_Vector v = vector_alloc(length, ctx, 1);
    if (v && length > 0) content_of(v)->serial.data = data;
    return v;
}

double *bg_nvector_data(N_Vector v)
{
    return v ? data_of(v) : NULL;
}

/* ---- Constructors and utilities ---------------------------------------------------------- */

static N_Vector_ID vector_id(N_Vector v)
{
    (void)v;
    return SUNDIALS_NVEC_SERIAL;
}

static N_Vector vector_clone_empty(N_Vector w)
{
    return w ? vector_alloc(length_of(w), w->sunctx, 0) : NULL;
}

static N_Vector vector_clone(N_Vector w)
{
    return w ? vector_new(length_of(w), w->sunctx, 0) : NULL;
}

static void vector_space(N_Vector v, sunindextype *n_reals, sunindextype *n_ints)
{
    *n_reals = length_of(v);
    *n_ints = 1;
}

static sunrealtype *vector_get_array(N_Vector v)
{
    return data_of(v);
}

static void vector_set_array(sunrealtype *data, N_Vector v)
{
    if (length_of(v) > 0) content_of(v)->serial.data = data;
}

static sunindextype vector_length(N_Vector v)
{
    return length_of(v);
}

/* ---- Element-wise kernels ---------------------------------------------------------------- */

static void set_const(sunindextype n, double c, double *z)
{
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) z[i] = c;
}

static void copy(sunindextype n, const double *x, double *z)
{
    if (z != x && n > 0) memcpy(z, x, (size_t)n * sizeof *z);
}

/* z = c*x, with nvecserial's cases: in place, copy, negation. */
static void scale(sunindextype n, double c, const double *x, double *z)
{
    if (z == x) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] *= c;
    } else if (c == 1.0) {
        copy(n, x, z);
    } else if (c == -1.0) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = -x[i];
    } else {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = c * x[i];
    }
}

/* z = c*x, no special case (nvecserial's vector-array scaling). */
static void scale_plain(sunindextype n, double c, const double *x, double *z)
{
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) z[i] = c * x[i];
}

/* y += a*x, as y + x, y - x or y + a*x. */
static void axpy(sunindextype n, double a, const double *x, double *y)
{
    if (a == 1.0) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) y[i] += x[i];
    } else if (a == -1.0) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) y[i] -= x[i];
    } else {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) y[i] += a * x[i];
    }
}

/* z = a*x + b*y by nvecserial's case analysis: each case is a different rounding. */
static void linear_sum(sunindextype n, double a, const double *x, double b, const double *y,
                       double *z)
{
    if (b == 1.0 && z == y) {
        axpy(n, a, x, z);
    } else if (a == 1.0 && z == x) {
        axpy(n, b, y, z);
    } else if (a == 1.0 && b == 1.0) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = x[i] + y[i];
    } else if ((a == 1.0 && b == -1.0) || (a == -1.0 && b == 1.0)) {
        const double *plus = a == 1.0 ? x : y, *minus = a == 1.0 ? y : x;
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = plus[i] - minus[i];
    } else if (a == 1.0 || b == 1.0) {
        /* c*scaled + unit */
        double c = a == 1.0 ? b : a;
        const double *scaled = a == 1.0 ? y : x, *unit = a == 1.0 ? x : y;
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = c * scaled[i] + unit[i];
    } else if (a == -1.0 || b == -1.0) {
        /* c*scaled - negated */
        double c = a == -1.0 ? b : a;
        const double *scaled = a == -1.0 ? y : x, *negated = a == -1.0 ? x : y;
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = c * scaled[i] - negated[i];
    } else if (a == b) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = a * (x[i] + y[i]);
    } else if (a == -b) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = a * (x[i] - y[i]);
    } else {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = a * x[i] + b * y[i];
    }
}

/* z = a*x + y, element by element; z may be y. */
static void scale_add(sunindextype n, double a, const double *x, const double *y, double *z)
{
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) z[i] = a * x[i] + y[i];
}

/* The terms of a linear combination: flat[k], or nested[k][column] for the vector-array
 * form; one look-up per term, never one per element. */
typedef struct {
    N_Vector *flat;
    N_Vector **nested;
    int column;
} Terms;

static const double *term(const Terms *terms, int k)
{
    return data_of(terms->nested ? terms->nested[k][terms->column] : terms->flat[k]);
}

/* z = sum of c[k]*term k, k = 0..n_terms-1, as nvecserial adds it: z = c[0]*x0 (or z *= c[0]
 * in place, nothing when c[0] is 1 there), then z += c[k]*xk one term after another. Two
 * terms go into each pass over z; the rounding is the same as one pass per term. */
static void combine(sunindextype n, int n_terms, const double *c, const Terms *terms, double *z)
{
    if (n_terms == 1) {
        scale(n, c[0], term(terms, 0), z);
        return;
    }
    if (n_terms == 2) {
        linear_sum(n, c[0], term(terms, 0), c[1], term(terms, 1), z);
        return;
    }
    const double *x0 = term(terms, 0), *x1 = term(terms, 1);
    double c0 = c[0], c1 = c[1];
    if (x0 != z) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = c0 * x0[i] + c1 * x1[i];
    } else if (c0 != 1.0) {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = z[i] * c0 + c1 * x1[i];
    } else {
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] += c1 * x1[i];
    }
    int k = 2;
    for (; k + 1 < n_terms; k += 2) {
        const double *xa = term(terms, k), *xb = term(terms, k + 1);
        double ca = c[k], cb = c[k + 1];
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] = z[i] + ca * xa[i] + cb * xb[i];
    }
    if (k < n_terms) {
        const double *xa = term(terms, k);
        double ca = c[k];
        BG_SIMD_LOOP
        for (sunindextype i = 0; i < n; i++) z[i] += ca * xa[i];
    }
}

/* ---- Reduction kernels: sums in index order ---------------------------------------------- */

static double dot(sunindextype n, const double *restrict x, const double *restrict y)
{
    double sum = 0.0;
    for (sunindextype i = 0; i < n; i++) sum += x[i] * y[i];
    return sum;
}

static double weighted_square_sum(sunindextype n, const double *restrict x,
                                  const double *restrict w)
{
    double sum = 0.0;
    for (sunindextype i = 0; i < n; i++) {
        double product = x[i] * w[i];
        sum += product * product;
    }
    return sum;
}

/* Only the elements whose id is positive. */
static double weighted_square_sum_masked(sunindextype n, const double *restrict x,
                                         const double *restrict w, const double *restrict id)
{
    double sum = 0.0;
    for (sunindextype i = 0; i < n; i++) {
        double product = x[i] * w[i];
        if (id[i] > 0.0) sum += product * product;
    }
    return sum;
}

/* nvecserial's root of a mean square: n = 0 gives 0/0 there too. */
static double root_mean(double square_sum, sunindextype n)
{
    return SUNRsqrt(square_sum / (double)n);
}

/* ---- Standard operations ----------------------------------------------------------------- */

static void op_linear_sum(sunrealtype a, N_Vector x, sunrealtype b, N_Vector y, N_Vector z)
{
    linear_sum(length_of(z), a, data_of(x), b, data_of(y), data_of(z));
}

static void op_const(sunrealtype c, N_Vector z)
{
    set_const(length_of(z), c, data_of(z));
}

static void op_prod(N_Vector x, N_Vector y, N_Vector z)
{
    sunindextype n = length_of(z);
    const double *xd = data_of(x), *yd = data_of(y);
    double *zd = data_of(z);
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) zd[i] = xd[i] * yd[i];
}

static void op_div(N_Vector x, N_Vector y, N_Vector z)
{
    sunindextype n = length_of(z);
    const double *xd = data_of(x), *yd = data_of(y);
    double *zd = data_of(z);
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) zd[i] = xd[i] / yd[i];
}

static void op_scale(sunrealtype c, N_Vector x, N_Vector z)
{
    scale(length_of(z), c, data_of(x), data_of(z));
}

static void op_abs(N_Vector x, N_Vector z)
{
    sunindextype n = length_of(z);
    const double *xd = data_of(x);
    double *zd = data_of(z);
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) zd[i] = SUNRabs(xd[i]);
}

static void op_inv(N_Vector x, N_Vector z)
{
    sunindextype n = length_of(z);
    const double *xd = data_of(x);
    double *zd = data_of(z);
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) zd[i] = 1.0 / xd[i];
}

static void op_add_const(N_Vector x, sunrealtype b, N_Vector z)
{
    sunindextype n = length_of(z);
    const double *xd = data_of(x);
    double *zd = data_of(z);
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) zd[i] = xd[i] + b;
}

static sunrealtype op_dot(N_Vector x, N_Vector y)
{
    return dot(length_of(x), data_of(x), data_of(y));
}

/* NaNs are passed over, as in nvecserial (no comparison with them holds). */
static sunrealtype op_max_norm(N_Vector x)
{
    sunindextype n = length_of(x);
    const double *xd = data_of(x);
    double max = 0.0;
    for (sunindextype i = 0; i < n; i++)
        if (SUNRabs(xd[i]) > max) max = SUNRabs(xd[i]);
    return max;
}

static sunrealtype op_wsqrsum(N_Vector x, N_Vector w)
{
    return weighted_square_sum(length_of(x), data_of(x), data_of(w));
}

static sunrealtype op_wsqrsum_mask(N_Vector x, N_Vector w, N_Vector id)
{
    return weighted_square_sum_masked(length_of(x), data_of(x), data_of(w), data_of(id));
}

static sunrealtype op_wrms_norm(N_Vector x, N_Vector w)
{
    return root_mean(op_wsqrsum(x, w), length_of(x));
}

static sunrealtype op_wrms_norm_mask(N_Vector x, N_Vector w, N_Vector id)
{
    return root_mean(op_wsqrsum_mask(x, w, id), length_of(x));
}

/* nvecserial reads element 0 even of an empty vector; here the empty minimum is SUN_BIG_REAL,
 * the start of nvecparallel's local minimum. */
static sunrealtype op_min(N_Vector x)
{
    sunindextype n = length_of(x);
    const double *xd = data_of(x);
    if (n == 0) return SUN_BIG_REAL;
    double min = xd[0];
    for (sunindextype i = 1; i < n; i++)
        if (xd[i] < min) min = xd[i];
    return min;
}

static sunrealtype op_wl2_norm(N_Vector x, N_Vector w)
{
    return SUNRsqrt(op_wsqrsum(x, w));
}

static sunrealtype op_l1_norm(N_Vector x)
{
    sunindextype n = length_of(x);
    const double *xd = data_of(x);
    double sum = 0.0;
    for (sunindextype i = 0; i < n; i++) sum += SUNRabs(xd[i]);
    return sum;
}

static void op_compare(sunrealtype c, N_Vector x, N_Vector z)
{
    sunindextype n = length_of(z);
    const double *xd = data_of(x);
    double *zd = data_of(z);
    BG_SIMD_LOOP
    for (sunindextype i = 0; i < n; i++) zd[i] = SUNRabs(xd[i]) >= c ? 1.0 : 0.0;
}

/* z = 1/x where x is not zero (z is left as it was where it is); false if some x is zero. */
static sunbooleantype op_inv_test(N_Vector x, N_Vector z)
{
    sunindextype n = length_of(x);
    const double *xd = data_of(x);
    double *zd = data_of(z);
    sunbooleantype no_zero = SUNTRUE;
    for (sunindextype i = 0; i < n; i++) {
        if (xd[i] == 0.0)
            no_zero = SUNFALSE;
        else
            zd[i] = 1.0 / xd[i];
    }
    return no_zero;
}

/* Constraint c[i]: 2 means x > 0, 1 means x >= 0, -1 x <= 0, -2 x < 0, 0 none. m marks the
 * violations with 1; false if there is one. */
static sunbooleantype op_constr_mask(N_Vector c, N_Vector x, N_Vector m)
{
    sunindextype n = length_of(x);
    const double *cd = data_of(c), *xd = data_of(x);
    double *md = data_of(m);
    sunbooleantype all_met = SUNTRUE;
    for (sunindextype i = 0; i < n; i++) {
        md[i] = 0.0;
        if (cd[i] == 0.0) continue;
        double signed_x = xd[i] * cd[i];
        double magnitude = SUNRabs(cd[i]);
        if ((magnitude > 1.5 && signed_x <= 0.0) || (magnitude > 0.5 && signed_x < 0.0)) {
            md[i] = 1.0;
            all_met = SUNFALSE;
        }
    }
    return all_met;
}

/* The least num[i]/denom[i] over denom[i] != 0; SUN_BIG_REAL if there is none. */
static sunrealtype op_min_quotient(N_Vector num, N_Vector denom)
{
    sunindextype n = length_of(num);
    const double *nd = data_of(num), *dd = data_of(denom);
    double min = SUN_BIG_REAL;
    int found = 0;
    for (sunindextype i = 0; i < n; i++) {
        if (dd[i] == 0.0) continue;
        double quotient = nd[i] / dd[i];
        if (!found) {
            min = quotient;
            found = 1;
        } else if (!(min < quotient)) {
            min = quotient; /* SUNMIN(min, q) is q unless min < q, NaN included */
        }
    }
    return min;
}

/* ---- Fused operations -------------------------------------------------------------------- */

/* z = sum c[k]*X[k]; z may be X[0] (and no other X[k]). */
static int op_linear_combination(int n_vectors, sunrealtype *c, N_Vector *X, N_Vector z)
{
    if (n_vectors < 1) return -1;
    Terms terms = {X, NULL, 0};
    combine(length_of(z), n_vectors, c, &terms, data_of(z));
    return 0;
}

/* Z[k] = a[k]*x + Y[k]; Z[k] may be Y[k]. */
static int op_scale_add_multi(int n_vectors, sunrealtype *a, N_Vector x, N_Vector *Y, N_Vector *Z)
{
    if (n_vectors < 1) return -1;
    sunindextype n = length_of(x);
    if (n_vectors == 1) {
        linear_sum(n, a[0], data_of(x), 1.0, data_of(Y[0]), data_of(Z[0]));
        return 0;
    }
    for (int k = 0; k < n_vectors; k++)
        scale_add(n, a[k], data_of(x), data_of(Y[k]), data_of(Z[k]));
    return 0;
}

static int op_dot_multi(int n_vectors, N_Vector x, N_Vector *Y, sunrealtype *dots)
{
    if (n_vectors < 1) return -1;
    for (int k = 0; k < n_vectors; k++) dots[k] = dot(length_of(x), data_of(x), data_of(Y[k]));
    return 0;
}

/* ---- Vector-array operations ------------------------------------------------------------- */

/* Z[k] = a*X[k] + b*Y[k]. nvecserial's array cases (Z == Y as arrays and the like) round as
 * N_VLinearSum's cases do, so each pair goes through linear_sum. */
static int op_linear_sum_array(int n_vectors, sunrealtype a, N_Vector *X, sunrealtype b,
                               N_Vector *Y, N_Vector *Z)
{
    if (n_vectors < 1) return -1;
    for (int k = 0; k < n_vectors; k++)
        linear_sum(length_of(Z[k]), a, data_of(X[k]), b, data_of(Y[k]), data_of(Z[k]));
    return 0;
}

static int op_scale_array(int n_vectors, sunrealtype *c, N_Vector *X, N_Vector *Z)
{
    if (n_vectors < 1) return -1;
    if (n_vectors == 1) {
        scale(length_of(Z[0]), c[0], data_of(X[0]), data_of(Z[0]));
        return 0;
    }
    for (int k = 0; k < n_vectors; k++)
        scale_plain(length_of(Z[k]), c[k], data_of(X[k]), data_of(Z[k]));
    return 0;
}

static int op_const_array(int n_vectors, sunrealtype c, N_Vector *Z)
{
    if (n_vectors < 1) return -1;
    for (int k = 0; k < n_vectors; k++) set_const(length_of(Z[k]), c, data_of(Z[k]));
    return 0;
}

static int op_wrms_norm_array(int n_vectors, N_Vector *X, N_Vector *W, sunrealtype *norms)
{
    if (n_vectors < 1) return -1;
    for (int k = 0; k < n_vectors; k++) norms[k] = op_wrms_norm(X[k], W[k]);
    return 0;
}

static int op_wrms_norm_mask_array(int n_vectors, N_Vector *X, N_Vector *W, N_Vector id,
                                   sunrealtype *norms)
{
    if (n_vectors < 1) return -1;
    for (int k = 0; k < n_vectors; k++) norms[k] = op_wrms_norm_mask(X[k], W[k], id);
    return 0;
}

/* Z[j][k] = a[j]*X[k] + Y[j][k]; Z[j][k] may be Y[j][k]. */
static int op_scale_add_multi_array(int n_vectors, int n_sums, sunrealtype *a, N_Vector *X,
                                    N_Vector **Y, N_Vector **Z)
{
    if (n_vectors < 1 || n_sums < 1) return -1;
    if (n_vectors == 1 && n_sums == 1) {
        linear_sum(length_of(X[0]), a[0], data_of(X[0]), 1.0, data_of(Y[0][0]), data_of(Z[0][0]));
        return 0;
    }
    for (int k = 0; k < n_vectors; k++)
        for (int j = 0; j < n_sums; j++)
            scale_add(length_of(X[k]), a[j], data_of(X[k]), data_of(Y[j][k]), data_of(Z[j][k]));
    return 0;
}

/* Z[k] = sum over j of c[j]*X[j][k]; Z[k] may be X[0][k]. */
static int op_linear_combination_array(int n_vectors, int n_sums, sunrealtype *c, N_Vector **X,
                                       N_Vector *Z)
{
    if (n_vectors < 1 || n_sums < 1) return -1;
    if (n_sums == 1 && n_vectors > 1) {
        /* nvecserial scales an array without N_VScale's special cases */
        for (int k = 0; k < n_vectors; k++)
            scale_plain(length_of(Z[k]), c[0], data_of(X[0][k]), data_of(Z[k]));
        return 0;
    }
    for (int k = 0; k < n_vectors; k++) {
        Terms terms = {NULL, X, k};
        combine(length_of(Z[k]), n_sums, c, &terms, data_of(Z[k]));
    }
    return 0;
}

/* ---- Buffers (XBraid) -------------------------------------------------------------------- */

static int op_buf_size(N_Vector x, sunindextype *size)
{
    if (!x) return -1;
    *size = length_of(x) * (sunindextype)sizeof(double);
    return 0;
}

static int op_buf_pack(N_Vector x, void *buf)
{
    if (!x || !buf) return -1;
    if (length_of(x) > 0) memcpy(buf, data_of(x), (size_t)length_of(x) * sizeof(double));
    return 0;
}

static int op_buf_unpack(N_Vector x, void *buf)
{
    if (!x || !buf) return -1;
    if (length_of(x) > 0) memcpy(data_of(x), buf, (size_t)length_of(x) * sizeof(double));
    return 0;
}

/* nvecserial's table with its fused and array operations switched on. Left out: the print
 * operations (the library never prints; SUNDIALS calls them only when built to debug). */
static const struct _generic_N_Vector_Ops vector_ops = {
    .nvgetvectorid = vector_id,
    .nvclone = vector_clone,
    .nvcloneempty = vector_clone_empty,
    .nvdestroy = vector_destroy,
    .nvspace = vector_space,
    .nvgetarraypointer = vector_get_array,
    .nvsetarraypointer = vector_set_array,
    .nvgetlength = vector_length,
#if SUNDIALS_VERSION_MAJOR < 7
    .nvgetlocallength = vector_length,
#endif

    .nvlinearsum = op_linear_sum,
    .nvconst = op_const,
    .nvprod = op_prod,
    .nvdiv = op_div,
    .nvscale = op_scale,
    .nvabs = op_abs,
    .nvinv = op_inv,
    .nvaddconst = op_add_const,
    .nvdotprod = op_dot,
    .nvmaxnorm = op_max_norm,
    .nvwrmsnorm = op_wrms_norm,
    .nvwrmsnormmask = op_wrms_norm_mask,
    .nvmin = op_min,
    .nvwl2norm = op_wl2_norm,
    .nvl1norm = op_l1_norm,
    .nvcompare = op_compare,
    .nvinvtest = op_inv_test,
    .nvconstrmask = op_constr_mask,
    .nvminquotient = op_min_quotient,

    .nvlinearcombination = op_linear_combination,
    .nvscaleaddmulti = op_scale_add_multi,
    .nvdotprodmulti = op_dot_multi,

    .nvlinearsumvectorarray = op_linear_sum_array,
    .nvscalevectorarray = op_scale_array,
    .nvconstvectorarray = op_const_array,
    .nvwrmsnormvectorarray = op_wrms_norm_array,
    .nvwrmsnormmaskvectorarray = op_wrms_norm_mask_array,
    .nvscaleaddmultivectorarray = op_scale_add_multi_array,
    .nvlinearcombinationvectorarray = op_linear_combination_array,

    .nvdotprodlocal = op_dot,
    .nvmaxnormlocal = op_max_norm,
    .nvminlocal = op_min,
    .nvl1normlocal = op_l1_norm,
    .nvinvtestlocal = op_inv_test,
    .nvconstrmasklocal = op_constr_mask,
    .nvminquotientlocal = op_min_quotient,
    .nvwsqrsumlocal = op_wsqrsum,
    .nvwsqrsummasklocal = op_wsqrsum_mask,

    .nvdotprodmultilocal = op_dot_multi,

    .nvbufsize = op_buf_size,
    .nvbufpack = op_buf_pack,
    .nvbufunpack = op_buf_unpack,
};
