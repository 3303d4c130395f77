/* Tests of libbond's serial N_Vector (libbond/nvector.c) against SUNDIALS's own nvecserial.
 *
 * The reference is nvecserial itself: every operation runs on a bank of vectors of ours and,
 * with the same arguments and the same aliasing, on a bank of N_VNew_Serial vectors holding the
 * same numbers, called through the N_V*_Serial functions. Every vector of both banks must then
 * hold the same bits (so a write into the wrong vector fails too), and so must every returned
 * value: the reductions add in index order in both, so there is no rounding to allow for.
 * Lengths 0, 1, 7, 33 and 1000; seeded random data with zeros, ones and a spread of magnitudes,
 * so that every special case of N_VLinearSum rounds differently from the general one on some
 * element. Then ownership, the allocation-failure paths (the counting allocator) and IDA runs
 * that must take bit for bit the same steps with either vector. */
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include <idas/idas.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "../libbond/nvector.h"
#include "harness.h"
#include "support.h"

enum { BANK = 16 };

/* BANK vectors of ours and BANK reference vectors, pairwise equal after bank_fill. */
typedef struct {
    sunindextype n;
    N_Vector ours[BANK], ref[BANK];
} Bank;

static SUNContext context;
static uint64_t seed = 0x9E3779B97F4A7C15u;

/* Mostly O(1) numbers of both signs scaled by 2^-20..2^20, with exact 0, 1 and -1 mixed in. */
static double random_value(void)
{
    double pick = xorshift_uniform(&seed, 0, 1);
    if (pick < 0.05) return 0.0;
    if (pick < 0.08) return 1.0;
    if (pick < 0.10) return -1.0;
    double magnitude = ldexp(1.0, (int)xorshift_uniform(&seed, -20, 21));
    return xorshift_uniform(&seed, -2, 2) * magnitude;
}

static void pair_set(Bank *bank, int k, const double *values)
{
    if (bank->n == 0) return;
    memcpy(N_VGetArrayPointer(bank->ours[k]), values, (size_t)bank->n * sizeof(double));
    memcpy(N_VGetArrayPointer_Serial(bank->ref[k]), values, (size_t)bank->n * sizeof(double));
}

/* Every pair to new random numbers. */
static void bank_fill(Bank *bank, double *scratch)
{
    for (int k = 0; k < BANK; k++) {
        for (sunindextype i = 0; i < bank->n; i++) scratch[i] = random_value();
        pair_set(bank, k, scratch);
    }
}

/* Pair k to values drawn from choices (a mask, constraints, denominators with zeros). */
static void pair_choose(Bank *bank, int k, const double *choices, int n_choices, double *scratch)
{
    for (sunindextype i = 0; i < bank->n; i++)
        scratch[i] = choices[(int)xorshift_uniform(&seed, 0, n_choices) % n_choices];
    pair_set(bank, k, scratch);
}

static int bank_new(Bank *bank, sunindextype n)
{
    memset(bank, 0, sizeof *bank);
    bank->n = n;
    int ok = 1;
    for (int k = 0; k < BANK; k++) {
        bank->ours[k] = bg_nvector_new(n, context);
        bank->ref[k] = N_VNew_Serial(n, context);
        ok &= bank->ours[k] != NULL && bank->ref[k] != NULL;
    }
    return ok;
}

static void bank_free(Bank *bank)
{
    for (int k = 0; k < BANK; k++) {
        N_VDestroy(bank->ours[k]);
        N_VDestroy(bank->ref[k]);
    }
}

/* One check: every pair holds the same bits. */
static void check_bank(const Bank *bank, const char *what)
{
    for (int k = 0; k < BANK; k++) {
        const double *a = bg_nvector_data(bank->ours[k]);
        const double *b = N_VGetArrayPointer_Serial(bank->ref[k]);
        for (sunindextype i = 0; i < bank->n; i++) {
            if (memcmp(&a[i], &b[i], sizeof a[i]) != 0) {
                th_fail(__FILE__, __LINE__,
                        "%s, length %ld: vector %d element %ld is %.17g, nvecserial %.17g", what,
                        (long)bank->n, k, (long)i, a[i], b[i]);
                return;
            }
        }
    }
    th_passed++;
}

/* One check: the same bits (NaN of length 0 included). */
static void check_same(double ours, double ref, const char *what, sunindextype n)
{
    CHECK_MSG(memcmp(&ours, &ref, sizeof ours) == 0, "%s, length %ld: %.17g, nvecserial %.17g",
              what, (long)n, ours, ref);
}

/* ---- Element-wise operations and N_VLinearSum ------------------------------------------------ */

/* Coefficient pairs reaching every case of N_VLinearSum: a = b = 1, 1 and -1 either way, one
 * of them 1, one of them -1, a = b, a = -b, zero, and none of these. */
static const double sum_coefficients[][2] = {
    {1, 1},      {1, -1},     {-1, 1},  {1, 0.3}, {0.3, 1}, {-1, 0.3}, {0.3, -1},   {0.3, 0.3},
    {0.3, -0.3}, {0.3, -1.7}, {0, 0.3}, {0.3, 0}, {-1, -1}, {1, 0},    {-0.7, 0.7}, {2.5, 2.5},
};
enum { N_SUM_COEFFICIENTS = sizeof sum_coefficients / sizeof sum_coefficients[0] };

/* x, y, z as bank indices: distinct, z = x, z = y, x = y, all three one vector. */
static const int sum_aliasing[][3] = {{0, 1, 2}, {0, 1, 0}, {0, 1, 1}, {0, 0, 2}, {0, 0, 0}};
enum { N_SUM_ALIASING = sizeof sum_aliasing / sizeof sum_aliasing[0] };

static void test_linear_sum(Bank *bank, double *scratch)
{
    char what[96];
    for (int c = 0; c < N_SUM_COEFFICIENTS; c++) {
        for (int s = 0; s < N_SUM_ALIASING; s++) {
            const int *v = sum_aliasing[s];
            double a = sum_coefficients[c][0], b = sum_coefficients[c][1];
            bank_fill(bank, scratch);
            N_VLinearSum(a, bank->ours[v[0]], b, bank->ours[v[1]], bank->ours[v[2]]);
            N_VLinearSum_Serial(a, bank->ref[v[0]], b, bank->ref[v[1]], bank->ref[v[2]]);
            snprintf(what, sizeof what, "N_VLinearSum(%g, v%d, %g, v%d, v%d)", a, v[0], b, v[1],
                     v[2]);
            check_bank(bank, what);
        }
    }
}

static void test_elementwise(Bank *bank, double *scratch)
{
    char what[96];
    /* z distinct from x, then z = x (and z = y) */
    for (int in_place = 0; in_place < 2; in_place++) {
        int z = in_place ? 0 : 2;
        const double scales[] = {1, -1, 0.3, 0};
        for (int c = 0; c < 4; c++) {
            bank_fill(bank, scratch);
            N_VScale(scales[c], bank->ours[0], bank->ours[z]);
            N_VScale_Serial(scales[c], bank->ref[0], bank->ref[z]);
            snprintf(what, sizeof what, "N_VScale(%g, v0, v%d)", scales[c], z);
            check_bank(bank, what);
        }
        bank_fill(bank, scratch);
        N_VConst(0.25, bank->ours[z]);
        N_VConst_Serial(0.25, bank->ref[z]);
        check_bank(bank, "N_VConst");
        bank_fill(bank, scratch);
        N_VProd(bank->ours[0], bank->ours[1], bank->ours[z]);
        N_VProd_Serial(bank->ref[0], bank->ref[1], bank->ref[z]);
        check_bank(bank, in_place ? "N_VProd, z = x" : "N_VProd");
        bank_fill(bank, scratch);
        N_VProd(bank->ours[0], bank->ours[1], bank->ours[in_place ? 1 : 2]);
        N_VProd_Serial(bank->ref[0], bank->ref[1], bank->ref[in_place ? 1 : 2]);
        check_bank(bank, in_place ? "N_VProd, z = y" : "N_VProd");
        bank_fill(bank, scratch);
        N_VDiv(bank->ours[0], bank->ours[1], bank->ours[z]);
        N_VDiv_Serial(bank->ref[0], bank->ref[1], bank->ref[z]);
        check_bank(bank, in_place ? "N_VDiv, z = x" : "N_VDiv");
        bank_fill(bank, scratch);
        N_VAbs(bank->ours[0], bank->ours[z]);
        N_VAbs_Serial(bank->ref[0], bank->ref[z]);
        check_bank(bank, in_place ? "N_VAbs, z = x" : "N_VAbs");
        bank_fill(bank, scratch);
        N_VInv(bank->ours[0], bank->ours[z]);
        N_VInv_Serial(bank->ref[0], bank->ref[z]);
        check_bank(bank, in_place ? "N_VInv, z = x" : "N_VInv");
        bank_fill(bank, scratch);
        N_VAddConst(bank->ours[0], -0.375, bank->ours[z]);
        N_VAddConst_Serial(bank->ref[0], -0.375, bank->ref[z]);
        check_bank(bank, in_place ? "N_VAddConst, z = x" : "N_VAddConst");
        const double thresholds[] = {0.5, 0, 1};
        for (int c = 0; c < 3; c++) {
            bank_fill(bank, scratch);
            N_VCompare(thresholds[c], bank->ours[0], bank->ours[z]);
            N_VCompare_Serial(thresholds[c], bank->ref[0], bank->ref[z]);
            snprintf(what, sizeof what, "N_VCompare(%g, v0, v%d)", thresholds[c], z);
            check_bank(bank, what);
        }
    }
}

/* ---- Reductions ------------------------------------------------------------------------------ */

static void test_reductions(Bank *bank, double *scratch)
{
    sunindextype n = bank->n;
    N_Vector *o = bank->ours, *r = bank->ref;
    const double mask_values[] = {0, 1, -1, 0.5, 2};
    const double constraint_values[] = {-2, -1, 0, 1, 2};

    bank_fill(bank, scratch);
    pair_choose(bank, 2, mask_values, 5, scratch);
    check_same(N_VDotProd(o[0], o[1]), N_VDotProd_Serial(r[0], r[1]), "N_VDotProd", n);
    check_same(N_VDotProd(o[0], o[0]), N_VDotProd_Serial(r[0], r[0]), "N_VDotProd(x, x)", n);
    check_same(N_VMaxNorm(o[0]), N_VMaxNorm_Serial(r[0]), "N_VMaxNorm", n);
    check_same(N_VWrmsNorm(o[0], o[1]), N_VWrmsNorm_Serial(r[0], r[1]), "N_VWrmsNorm", n);
    check_same(N_VWrmsNormMask(o[0], o[1], o[2]), N_VWrmsNormMask_Serial(r[0], r[1], r[2]),
               "N_VWrmsNormMask", n);
    check_same(N_VWL2Norm(o[0], o[1]), N_VWL2Norm_Serial(r[0], r[1]), "N_VWL2Norm", n);
    check_same(N_VL1Norm(o[0]), N_VL1Norm_Serial(r[0]), "N_VL1Norm", n);
    /* nvecserial reads element 0 of an empty vector: from length 1 only */
    if (n > 0)
        check_same(N_VMin(o[0]), N_VMin_Serial(r[0]), "N_VMin", n);
    else
        CHECK_MSG(N_VMin(o[0]) == SUN_BIG_REAL, "N_VMin of an empty vector: %g", N_VMin(o[0]));
    check_same(N_VMinQuotient(o[0], o[1]), N_VMinQuotient_Serial(r[0], r[1]), "N_VMinQuotient", n);

    /* the local kernels, through the generic calls */
    check_same(N_VDotProdLocal(o[0], o[1]), N_VDotProd_Serial(r[0], r[1]), "N_VDotProdLocal", n);
    check_same(N_VMaxNormLocal(o[0]), N_VMaxNorm_Serial(r[0]), "N_VMaxNormLocal", n);
    if (n > 0) check_same(N_VMinLocal(o[0]), N_VMin_Serial(r[0]), "N_VMinLocal", n);
    check_same(N_VL1NormLocal(o[0]), N_VL1Norm_Serial(r[0]), "N_VL1NormLocal", n);
    check_same(N_VWSqrSumLocal(o[0], o[1]), N_VWSqrSumLocal_Serial(r[0], r[1]), "N_VWSqrSumLocal",
               n);
    check_same(N_VWSqrSumMaskLocal(o[0], o[1], o[2]), N_VWSqrSumMaskLocal_Serial(r[0], r[1], r[2]),
               "N_VWSqrSumMaskLocal", n);
    check_same(N_VMinQuotientLocal(o[0], o[1]), N_VMinQuotient_Serial(r[0], r[1]),
               "N_VMinQuotientLocal", n);

    /* denominators with many zeros, then none that is not zero (SUN_BIG_REAL) */
    const double denominators[] = {0, 0, 1, -3, 0.5};
    pair_choose(bank, 1, denominators, 5, scratch);
    check_same(N_VMinQuotient(o[0], o[1]), N_VMinQuotient_Serial(r[0], r[1]),
               "N_VMinQuotient with zero denominators", n);
    N_VConst(0, o[3]);
    N_VConst_Serial(0, r[3]);
    check_same(N_VMinQuotient(o[0], o[3]), N_VMinQuotient_Serial(r[0], r[3]),
               "N_VMinQuotient over zeros", n);

    /* N_VInvTest: z keeps its numbers where x is zero; the answer both with and without zeros */
    for (int with_zeros = 0; with_zeros < 2; with_zeros++) {
        bank_fill(bank, scratch);
        if (with_zeros)
            pair_choose(bank, 0, denominators, 5, scratch);
        else
            pair_choose(bank, 0, denominators + 2, 3, scratch);
        sunbooleantype got = N_VInvTest(o[0], o[4]), want = N_VInvTest_Serial(r[0], r[4]);
        CHECK_MSG(got == want, "N_VInvTest, length %ld: %d, nvecserial %d", (long)n, got, want);
        check_bank(bank, "N_VInvTest");
        got = N_VInvTestLocal(o[0], o[0]);
        want = N_VInvTest_Serial(r[0], r[0]);
        CHECK_MSG(got == want, "N_VInvTestLocal(x, x), length %ld: %d, nvecserial %d", (long)n, got,
                  want);
        check_bank(bank, "N_VInvTestLocal(x, x)");
    }

    /* N_VConstrMask: constraints -2..2 on x with zeros; then constraints that all hold */
    for (int all_hold = 0; all_hold < 2; all_hold++) {
        bank_fill(bank, scratch);
        pair_choose(bank, 0, constraint_values, 5, scratch);
        if (all_hold) {
            N_VConst(1, o[1]);
            N_VConst_Serial(1, r[1]);
            N_VAbs(o[0], o[0]);
            N_VAbs_Serial(r[0], r[0]);
        }
        sunbooleantype got = N_VConstrMask(o[0], o[1], o[5]);
        sunbooleantype want = N_VConstrMask_Serial(r[0], r[1], r[5]);
        CHECK_MSG(got == want, "N_VConstrMask, length %ld: %d, nvecserial %d", (long)n, got, want);
        check_bank(bank, "N_VConstrMask");
        got = N_VConstrMaskLocal(o[0], o[1], o[6]);
        want = N_VConstrMask_Serial(r[0], r[1], r[6]);
        CHECK_MSG(got == want, "N_VConstrMaskLocal, length %ld: %d, nvecserial %d", (long)n, got,
                  want);
        check_bank(bank, "N_VConstrMaskLocal");
    }
}

/* ---- Fused operations ------------------------------------------------------------------------ */

static void pick(const Bank *bank, const int *index, int count, N_Vector *ours, N_Vector *ref)
{
    for (int k = 0; k < count; k++) {
        ours[k] = bank->ours[index[k]];
        ref[k] = bank->ref[index[k]];
    }
}

static void test_fused(Bank *bank, double *scratch)
{
    char what[128];
    N_Vector ours[BANK], ref[BANK], ours_out[BANK], ref_out[BANK];
    double coefficients[BANK], results_ours[BANK], results_ref[BANK];
    const int terms[] = {1, 2, 3, 4, 5, 6};

    /* N_VLinearCombination: 1..6 terms; z = X[0] with c[0] = 1 and not; z apart. c[0] = c[1]
     * at two terms reaches N_VLinearSum's a*(x+y). */
    for (int n_terms = 1; n_terms <= 6; n_terms++) {
        for (int variant = 0; variant < 4; variant++) {
            int z_is_first = variant >= 2;
            bank_fill(bank, scratch);
            for (int k = 0; k < n_terms; k++) coefficients[k] = xorshift_uniform(&seed, -2, 2);
            if (variant % 2)
                coefficients[0] = 1;
            else if (n_terms == 2)
                coefficients[1] = coefficients[0];
            pick(bank, terms, n_terms, ours, ref);
            if (z_is_first) {
                ours[0] = bank->ours[0];
                ref[0] = bank->ref[0];
            }
            N_Vector z_ours = z_is_first ? ours[0] : bank->ours[7];
            N_Vector z_ref = z_is_first ? ref[0] : bank->ref[7];
            int got = N_VLinearCombination(n_terms, coefficients, ours, z_ours);
            int want = N_VLinearCombination_Serial(n_terms, coefficients, ref, z_ref);
            snprintf(what, sizeof what, "N_VLinearCombination, %d terms, c[0] %g, z %s", n_terms,
                     coefficients[0], z_is_first ? "= X[0]" : "apart");
            CHECK_MSG(got == want && got == 0, "%s: returned %d, nvecserial %d", what, got, want);
            check_bank(bank, what);
        }
    }

    /* N_VScaleAddMulti: Y and Z one array, Z[k] = Y[k] in two arrays, Z apart; a[0] = +-1 */
    const int ys[] = {1, 2, 3}, zs[] = {4, 5, 6};
    for (int n_vectors = 1; n_vectors <= 3; n_vectors++) {
        for (int variant = 0; variant < 3; variant++) {
            for (int unit = -1; unit <= 1; unit++) {
                bank_fill(bank, scratch);
                for (int k = 0; k < n_vectors; k++)
                    coefficients[k] = unit ? unit : xorshift_uniform(&seed, -2, 2);
                pick(bank, ys, n_vectors, ours, ref);
                pick(bank, variant == 2 ? zs : ys, n_vectors, ours_out, ref_out);
                N_Vector *z_ours = variant == 0 ? ours : ours_out;
                N_Vector *z_ref = variant == 0 ? ref : ref_out;
                int got = N_VScaleAddMulti(n_vectors, coefficients, bank->ours[0], ours, z_ours);
                int want =
                    N_VScaleAddMulti_Serial(n_vectors, coefficients, bank->ref[0], ref, z_ref);
                snprintf(what, sizeof what, "N_VScaleAddMulti, %d vectors, a[0] %g, %s", n_vectors,
                         coefficients[0],
                         variant == 0   ? "Z = Y"
                         : variant == 1 ? "Z[k] = Y[k]"
                                        : "Z apart");
                CHECK_MSG(got == want && got == 0, "%s: returned %d, nvecserial %d", what, got,
                          want);
                check_bank(bank, what);
            }
        }
    }

    /* N_VDotProdMulti */
    for (int n_vectors = 1; n_vectors <= 4; n_vectors += 3) {
        bank_fill(bank, scratch);
        pick(bank, terms, n_vectors, ours, ref);
        ours[n_vectors - 1] = bank->ours[0]; /* x . x among them */
        ref[n_vectors - 1] = bank->ref[0];
        int got = N_VDotProdMulti(n_vectors, bank->ours[0], ours, results_ours);
        int want = N_VDotProdMulti_Serial(n_vectors, bank->ref[0], ref, results_ref);
        CHECK_MSG(got == want && got == 0, "N_VDotProdMulti returned %d, nvecserial %d", got, want);
        for (int k = 0; k < n_vectors; k++)
            check_same(results_ours[k], results_ref[k], "N_VDotProdMulti", bank->n);
    }
}

/* ---- Vector-array operations ----------------------------------------------------------------- */

static void test_arrays(Bank *bank, double *scratch)
{
    char what[128];
    N_Vector x_ours[BANK], x_ref[BANK], y_ours[BANK], y_ref[BANK], z_ours[BANK], z_ref[BANK];
    double coefficients[BANK], results_ours[BANK], results_ref[BANK];
    const int xs[] = {0, 1, 2}, ys[] = {3, 4, 5}, zs[] = {6, 7, 2};

    /* N_VLinearSumVectorArray: every coefficient case; Z = Y and Z = X as arrays, Z apart */
    for (int n_vectors = 1; n_vectors <= 3; n_vectors += 2) {
        for (int c = 0; c < N_SUM_COEFFICIENTS; c++) {
            for (int variant = 0; variant < 3; variant++) {
                double a = sum_coefficients[c][0], b = sum_coefficients[c][1];
                bank_fill(bank, scratch);
                pick(bank, xs, n_vectors, x_ours, x_ref);
                pick(bank, ys, n_vectors, y_ours, y_ref);
                /* zs holds 6, 7, 2: apart from ys, but its third is X[2] (Z[k] = X[k]) */
                pick(bank, zs, n_vectors, z_ours, z_ref);
                N_Vector *zo = variant == 0 ? y_ours : variant == 1 ? x_ours : z_ours;
                N_Vector *zr = variant == 0 ? y_ref : variant == 1 ? x_ref : z_ref;
                int got = N_VLinearSumVectorArray(n_vectors, a, x_ours, b, y_ours, zo);
                int want = N_VLinearSumVectorArray_Serial(n_vectors, a, x_ref, b, y_ref, zr);
                snprintf(what, sizeof what, "N_VLinearSumVectorArray, %d vectors, %g, %g, %s",
                         n_vectors, a, b,
                         variant == 0   ? "Z = Y"
                         : variant == 1 ? "Z = X"
                                        : "Z apart");
                CHECK_MSG(got == want && got == 0, "%s: returned %d, nvecserial %d", what, got,
                          want);
                check_bank(bank, what);
            }
        }
    }

    /* N_VScaleVectorArray, N_VConstVectorArray: c of 1 and -1 among the coefficients */
    for (int n_vectors = 1; n_vectors <= 3; n_vectors++) {
        for (int in_place = 0; in_place < 2; in_place++) {
            for (int c0 = 0; c0 < 3; c0++) {
                bank_fill(bank, scratch);
                const double firsts[] = {1, -1, 0.3};
                coefficients[0] = firsts[c0];
                coefficients[1] = -1;
                coefficients[2] = 1.5;
                pick(bank, xs, n_vectors, x_ours, x_ref);
                pick(bank, ys, n_vectors, z_ours, z_ref);
                int got = N_VScaleVectorArray(n_vectors, coefficients, x_ours,
                                              in_place ? x_ours : z_ours);
                int want = N_VScaleVectorArray_Serial(n_vectors, coefficients, x_ref,
                                                      in_place ? x_ref : z_ref);
                snprintf(what, sizeof what, "N_VScaleVectorArray, %d vectors, c[0] %g%s", n_vectors,
                         coefficients[0], in_place ? ", in place" : "");
                CHECK_MSG(got == want && got == 0, "%s: returned %d, nvecserial %d", what, got,
                          want);
                check_bank(bank, what);
            }
        }
        bank_fill(bank, scratch);
        pick(bank, xs, n_vectors, x_ours, x_ref);
        int got = N_VConstVectorArray(n_vectors, -2.5, x_ours);
        int want = N_VConstVectorArray_Serial(n_vectors, -2.5, x_ref);
        CHECK_MSG(got == want && got == 0, "N_VConstVectorArray returned %d, nvecserial %d", got,
                  want);
        check_bank(bank, "N_VConstVectorArray");
    }

    /* N_VWrmsNormVectorArray, N_VWrmsNormMaskVectorArray */
    const double mask_values[] = {0, 1, -1, 0.5};
    for (int n_vectors = 1; n_vectors <= 3; n_vectors += 2) {
        bank_fill(bank, scratch);
        pair_choose(bank, 7, mask_values, 4, scratch);
        pick(bank, xs, n_vectors, x_ours, x_ref);
        pick(bank, ys, n_vectors, y_ours, y_ref);
        int got = N_VWrmsNormVectorArray(n_vectors, x_ours, y_ours, results_ours);
        int want = N_VWrmsNormVectorArray_Serial(n_vectors, x_ref, y_ref, results_ref);
        CHECK_MSG(got == want && got == 0, "N_VWrmsNormVectorArray returned %d, nvecserial %d", got,
                  want);
        for (int k = 0; k < n_vectors; k++)
            check_same(results_ours[k], results_ref[k], "N_VWrmsNormVectorArray", bank->n);
        got = N_VWrmsNormMaskVectorArray(n_vectors, x_ours, y_ours, bank->ours[7], results_ours);
        want =
            N_VWrmsNormMaskVectorArray_Serial(n_vectors, x_ref, y_ref, bank->ref[7], results_ref);
        CHECK_MSG(got == want && got == 0, "N_VWrmsNormMaskVectorArray returned %d, nvecserial %d",
                  got, want);
        for (int k = 0; k < n_vectors; k++)
            check_same(results_ours[k], results_ref[k], "N_VWrmsNormMaskVectorArray", bank->n);
    }

    /* N_VScaleAddMultiVectorArray: Z[j][k] = a[j]*X[k] + Y[j][k], in place and apart */
    static const int shapes[][2] = {{1, 1}, {1, 3}, {3, 1}, {2, 3}, {2, 2}};
    for (int s = 0; s < 5; s++) {
        int n_vectors = shapes[s][0], n_sums = shapes[s][1];
        for (int in_place = 0; in_place < 2; in_place++) {
            for (int unit = -1; unit <= 1; unit++) {
                N_Vector y_rows_ours[3][3], y_rows_ref[3][3], z_rows_ours[3][3], z_rows_ref[3][3];
                N_Vector *Y_ours[3], *Y_ref[3], *Z_ours[3], *Z_ref[3];
                bank_fill(bank, scratch);
                for (int j = 0; j < n_sums; j++) {
                    coefficients[j] = unit ? unit : xorshift_uniform(&seed, -2, 2);
                    for (int k = 0; k < n_vectors; k++) {
                        /* X is vectors 0..2, Y[j][k] 3..8 and Z[j][k] 9..14 */
                        int y = 3 + j * n_vectors + k, zi = 9 + j * n_vectors + k;
                        y_rows_ours[j][k] = bank->ours[y];
                        y_rows_ref[j][k] = bank->ref[y];
                        z_rows_ours[j][k] = bank->ours[zi];
                        z_rows_ref[j][k] = bank->ref[zi];
                    }
                    Y_ours[j] = y_rows_ours[j];
                    Y_ref[j] = y_rows_ref[j];
                    Z_ours[j] = in_place ? y_rows_ours[j] : z_rows_ours[j];
                    Z_ref[j] = in_place ? y_rows_ref[j] : z_rows_ref[j];
                }
                pick(bank, xs, n_vectors, x_ours, x_ref);
                int got = N_VScaleAddMultiVectorArray(n_vectors, n_sums, coefficients, x_ours,
                                                      Y_ours, Z_ours);
                int want = N_VScaleAddMultiVectorArray_Serial(n_vectors, n_sums, coefficients,
                                                              x_ref, Y_ref, Z_ref);
                snprintf(what, sizeof what,
                         "N_VScaleAddMultiVectorArray, %d vectors, %d sums, a[0] %g%s", n_vectors,
                         n_sums, coefficients[0], in_place ? ", in place" : "");
                CHECK_MSG(got == want && got == 0, "%s: returned %d, nvecserial %d", what, got,
                          want);
                check_bank(bank, what);
            }
        }
    }

    /* N_VLinearCombinationVectorArray: Z[k] = sum c[j]*X[j][k]; Z = X[0] (c[0] 1 or not), apart */
    static const int combos[][2] = {{1, 1}, {1, 2}, {1, 4}, {3, 1}, {3, 2}, {2, 3}, {2, 5}};
    for (int s = 0; s < 7; s++) {
        int n_vectors = combos[s][0], n_sums = combos[s][1];
        for (int variant = 0; variant < 4; variant++) {
            int z_is_first = variant >= 2;
            N_Vector x_rows_ours[5][3], x_rows_ref[5][3];
            N_Vector *X_ours[5], *X_ref[5];
            bank_fill(bank, scratch);
            for (int j = 0; j < n_sums; j++) {
                coefficients[j] = xorshift_uniform(&seed, -2, 2);
                for (int k = 0; k < n_vectors; k++) {
                    /* terms may share vectors (read only); Z is 5..7 apart from them */
                    int index = (j * n_vectors + k) % 5;
                    x_rows_ours[j][k] = bank->ours[index];
                    x_rows_ref[j][k] = bank->ref[index];
                }
                X_ours[j] = x_rows_ours[j];
                X_ref[j] = x_rows_ref[j];
            }
            if (variant % 2)
                coefficients[0] = 1;
            else if (n_sums == 2)
                coefficients[1] = coefficients[0];
            /* with Z = X[0], X[0]'s vectors must appear in no other term: 5..7 for X[0] */
            for (int k = 0; k < n_vectors; k++) {
                if (z_is_first) {
                    x_rows_ours[0][k] = bank->ours[5 + k];
                    x_rows_ref[0][k] = bank->ref[5 + k];
                }
                z_ours[k] = bank->ours[5 + k];
                z_ref[k] = bank->ref[5 + k];
            }
            N_Vector *zo = z_is_first ? X_ours[0] : z_ours, *zr = z_is_first ? X_ref[0] : z_ref;
            int got = N_VLinearCombinationVectorArray(n_vectors, n_sums, coefficients, X_ours, zo);
            int want =
                N_VLinearCombinationVectorArray_Serial(n_vectors, n_sums, coefficients, X_ref, zr);
            snprintf(what, sizeof what,
                     "N_VLinearCombinationVectorArray, %d vectors, %d sums, c[0] %g, Z %s",
                     n_vectors, n_sums, coefficients[0], z_is_first ? "= X[0]" : "apart");
            CHECK_MSG(got == want && got == 0, "%s: returned %d, nvecserial %d", what, got, want);
            check_bank(bank, what);
        }
    }

    /* no vectors: an error, as in nvecserial */
    CHECK(N_VLinearCombination(0, coefficients, x_ours, z_ours[0]) == -1);
    CHECK(N_VLinearSumVectorArray(0, 1, x_ours, 1, y_ours, z_ours) == -1);
    CHECK(N_VWrmsNormVectorArray(0, x_ours, y_ours, results_ours) == -1);
}

/* ---- Construction, ownership, the ops table -------------------------------------------------- */

static void test_construction(void)
{
    const sunindextype lengths[] = {0, 1, 7, 1000};
    for (int l = 0; l < 4; l++) {
        sunindextype n = lengths[l];
        N_Vector v = bg_nvector_new(n, context);
        CHECK_MSG(v != NULL, "bg_nvector_new(%ld) failed", (long)n);
        if (!v) continue;
        CHECK(N_VGetVectorID(v) == SUNDIALS_NVEC_SERIAL);
        CHECK(N_VGetLength(v) == n && NV_LENGTH_S(v) == n);
        CHECK(N_VGetArrayPointer(v) == bg_nvector_data(v) && NV_DATA_S(v) == bg_nvector_data(v));
        CHECK(n == 0 ? bg_nvector_data(v) == NULL : bg_nvector_data(v) != NULL);
        CHECK(v->sunctx == context);
        sunindextype n_reals = -1, n_ints = -1;
        N_VSpace(v, &n_reals, &n_ints);
        CHECK(n_reals == n && n_ints == 1);

        N_Vector clone = N_VClone(v);
        CHECK(clone && N_VGetLength(clone) == n && clone->ops == v->ops &&
              clone->sunctx == context);
        CHECK(clone &&
              (n == 0 || (bg_nvector_data(clone) && bg_nvector_data(clone) != bg_nvector_data(v))));
        N_Vector empty = N_VCloneEmpty(v);
        CHECK(empty && N_VGetLength(empty) == n && bg_nvector_data(empty) == NULL);

        /* the buffer operations round-trip */
        if (clone && n > 0) {
            double *buffer = calloc((size_t)n, sizeof(double));
            sunindextype bytes = 0;
            for (sunindextype i = 0; i < n; i++) bg_nvector_data(v)[i] = (double)i - 0.5;
            CHECK(N_VBufSize(v, &bytes) == 0 && bytes == n * (sunindextype)sizeof(double));
            CHECK(buffer && N_VBufPack(v, buffer) == 0 && N_VBufUnpack(clone, buffer) == 0);
            CHECK(memcmp(bg_nvector_data(clone), bg_nvector_data(v), (size_t)n * sizeof(double)) ==
                  0);
            free(buffer);
        }
        N_VDestroy(empty);
        N_VDestroy(clone);
        N_VDestroy(v);
    }
    CHECK(bg_nvector_new(-1, context) == NULL);
    CHECK(bg_nvector_new(3, NULL) == NULL);
    CHECK(bg_nvector_wrap(-1, NULL, context) == NULL);
    CHECK(bg_nvector_data(NULL) == NULL);
    N_VDestroy(NULL); /* does nothing */

    /* every operation nvecserial has is in the table: otherwise SUNDIALS would quietly take
     * its generic fallback (or nothing) and the comparisons above would prove less */
    N_Vector v = bg_nvector_new(4, context);
    CHECK(v != NULL);
    if (v) {
        const struct _generic_N_Vector_Ops *ops = v->ops;
        const void *const required[] = {
            (const void *)ops->nvgetvectorid,
            (const void *)ops->nvclone,
            (const void *)ops->nvcloneempty,
            (const void *)ops->nvdestroy,
            (const void *)ops->nvspace,
            (const void *)ops->nvgetarraypointer,
            (const void *)ops->nvsetarraypointer,
            (const void *)ops->nvgetlength,
            (const void *)ops->nvlinearsum,
            (const void *)ops->nvconst,
            (const void *)ops->nvprod,
            (const void *)ops->nvdiv,
            (const void *)ops->nvscale,
            (const void *)ops->nvabs,
            (const void *)ops->nvinv,
            (const void *)ops->nvaddconst,
            (const void *)ops->nvdotprod,
            (const void *)ops->nvmaxnorm,
            (const void *)ops->nvwrmsnorm,
            (const void *)ops->nvwrmsnormmask,
            (const void *)ops->nvmin,
            (const void *)ops->nvwl2norm,
            (const void *)ops->nvl1norm,
            (const void *)ops->nvcompare,
            (const void *)ops->nvinvtest,
            (const void *)ops->nvconstrmask,
            (const void *)ops->nvminquotient,
            (const void *)ops->nvlinearcombination,
            (const void *)ops->nvscaleaddmulti,
            (const void *)ops->nvdotprodmulti,
            (const void *)ops->nvlinearsumvectorarray,
            (const void *)ops->nvscalevectorarray,
            (const void *)ops->nvconstvectorarray,
            (const void *)ops->nvwrmsnormvectorarray,
            (const void *)ops->nvwrmsnormmaskvectorarray,
            (const void *)ops->nvscaleaddmultivectorarray,
            (const void *)ops->nvlinearcombinationvectorarray,
            (const void *)ops->nvdotprodlocal,
            (const void *)ops->nvmaxnormlocal,
            (const void *)ops->nvminlocal,
            (const void *)ops->nvl1normlocal,
            (const void *)ops->nvinvtestlocal,
            (const void *)ops->nvconstrmasklocal,
            (const void *)ops->nvminquotientlocal,
            (const void *)ops->nvwsqrsumlocal,
            (const void *)ops->nvwsqrsummasklocal,
            (const void *)ops->nvdotprodmultilocal,
            (const void *)ops->nvbufsize,
            (const void *)ops->nvbufpack,
            (const void *)ops->nvbufunpack,
        };
        int n_required = (int)(sizeof required / sizeof required[0]), missing = 0;
        for (int i = 0; i < n_required; i++) missing += required[i] == NULL;
        CHECK_MSG(missing == 0, "%d of %d operations missing from the table", missing, n_required);
        /* and they are ours, not nvecserial's */
        CHECK((const void *)ops->nvwrmsnorm != (const void *)N_VWrmsNorm_Serial &&
              (const void *)ops->nvlinearsum != (const void *)N_VLinearSum_Serial);
        N_VDestroy(v);
    }

    /* SUNDIALS 6.4's dense solver takes a vector only if it reports SERIAL */
    N_Vector y = bg_nvector_new(3, context);
    SUNMatrix matrix = SUNDenseMatrix(3, 3, context);
    SUNLinearSolver solver = y && matrix ? SUNLinSol_Dense(y, matrix, context) : NULL;
    CHECK_MSG(solver != NULL, "SUNLinSol_Dense refused the vector");
    SUNLinSolFree(solver);
    SUNMatDestroy(matrix);
    N_VDestroy(y);
}

/* Wrapped arrays stay the caller's; N_VSetArrayPointer never hands one to N_VDestroy; every
 * failure path gives back what it took. The counting allocator counts the hook's blocks: those
 * of bg_nvector_new and bg_nvector_wrap, and none of the clones' (see libbond/nvector.h). */
static void test_ownership(void)
{
    CountingAlloc counter = {0, -1, 0};
    bg_set_allocator(counting_alloc, &counter);
    double caller_array[5] = {1, 2, 3, 4, 5};

    N_Vector wrapped = bg_nvector_wrap(5, caller_array, context);
    CHECK(wrapped && bg_nvector_data(wrapped) == caller_array);
    CHECK_MSG(counter.live == 1, "a wrapped vector holds %ld blocks, expected 1", counter.live);
    if (wrapped) {
        N_VScale(2, wrapped, wrapped);
        CHECK(caller_array[4] == 10 && caller_array[0] == 2);
        N_Vector clone = N_VClone(wrapped); /* owns new data, off the hook */
        CHECK(clone && bg_nvector_data(clone) && bg_nvector_data(clone) != caller_array);
        CHECK_MSG(counter.live == 1, "a clone took %ld blocks from the hook", counter.live - 1);
        if (clone) {
            N_VScale(1, wrapped, clone);
            CHECK(bg_nvector_data(clone)[4] == 10);
        }
        N_VDestroy(clone);
        CHECK(counter.live == 1);
    }
    N_VDestroy(wrapped); /* a free of caller_array would crash or show up under the sanitizers */
    CHECK(counter.live == 0);

    /* an owning vector pointed at the caller's array: N_VDestroy frees its own data */
    N_Vector owner = bg_nvector_new(5, context);
    CHECK(owner != NULL && counter.live == 2);
    if (owner) {
        double *own = bg_nvector_data(owner);
        N_VSetArrayPointer(caller_array, owner);
        CHECK(N_VGetArrayPointer(owner) == caller_array);
        N_VConst(7, owner);
        CHECK(caller_array[2] == 7);
        N_VSetArrayPointer(own, owner); /* and back */
        CHECK(N_VGetArrayPointer(owner) == own);
        N_VSetArrayPointer(caller_array, owner);
    }
    N_VDestroy(owner);
    CHECK_MSG(counter.live == 0, "%ld blocks live after N_VDestroy", counter.live);

    /* IDA's difference-quotient Jacobian: an empty clone over a matrix column */
    N_Vector model = bg_nvector_new(5, context);
    N_Vector column = model ? N_VCloneEmpty(model) : NULL;
    CHECK(column && bg_nvector_data(column) == NULL && counter.live == 2);
    if (column) {
        N_VSetArrayPointer(caller_array, column);
        N_VConst(-1, column);
        CHECK(caller_array[0] == -1 && caller_array[4] == -1);
    }
    N_VDestroy(column);
    /* and the arrays IDA clones: none of it through the hook, all of it given back (valgrind) */
    counter.calls = 0;
    N_Vector *clones = model ? N_VCloneVectorArray(3, model) : NULL;
    CHECK(clones && counter.calls == 0 && counter.live == 2);
    if (clones) N_VDestroyVectorArray(clones, 3);
    N_VDestroy(model);
    CHECK(counter.live == 0);

    /* the Nth allocation fails, for every N until none does */
    const struct {
        const char *what;
        int kind;
        long allocations;
    } makers[] = {
        {"bg_nvector_new", 0, 2}, {"bg_nvector_new of length 0", 1, 1}, {"bg_nvector_wrap", 2, 1}};
    for (int m = 0; m < 3; m++) {
        long failures = 0;
        N_Vector made = NULL;
        for (long fail_at = 1; fail_at <= 20 && !made; fail_at++) {
            counter.calls = 0;
            counter.fail_at = fail_at;
            switch (makers[m].kind) {
            case 0: made = bg_nvector_new(9, context); break;
            case 1: made = bg_nvector_new(0, context); break;
            default: made = bg_nvector_wrap(5, caller_array, context); break;
            }
            if (!made) {
                failures++;
                CHECK_MSG(counter.live == 0,
                          "%s with allocation %ld failing: %ld blocks live, expected none",
                          makers[m].what, fail_at, counter.live);
            }
        }
        counter.fail_at = -1;
        CHECK_MSG(made && failures == makers[m].allocations,
                  "%s: failed %ld times before it succeeded, expected %ld", makers[m].what,
                  failures, makers[m].allocations);
        CHECK_MSG(counter.live == makers[m].allocations, "%s holds %ld blocks, expected %ld",
                  makers[m].what, counter.live, makers[m].allocations);
        N_VDestroy(made);
        CHECK_MSG(counter.live == 0, "%s: %ld blocks live at the end", makers[m].what,
                  counter.live);
    }
    bg_set_allocator(NULL, NULL);
}

/* ---- IDA end to end -------------------------------------------------------------------------- */

enum { CHAIN = 12 };

/* A stiff chain y_i' = -k_i y_i + y_{i-1} ending in the algebraic y_last = y_{last-1}^2. */
static int chain_residual(sunrealtype t, N_Vector y, N_Vector yp, N_Vector residual, void *user)
{
    (void)t;
    (void)user;
    const double *yd = N_VGetArrayPointer(y), *ypd = N_VGetArrayPointer(yp);
    double *rd = N_VGetArrayPointer(residual);
    for (int i = 0; i < CHAIN - 1; i++)
        rd[i] = ypd[i] + (1.0 + 40.0 * i) * yd[i] - (i > 0 ? yd[i - 1] : 0.0);
    rd[CHAIN - 1] = yd[CHAIN - 1] - yd[CHAIN - 2] * yd[CHAIN - 2];
    return 0;
}

enum { N_OUT = 8 };

/* Runs the chain with vectors made by make (ours or nvecserial), constraints y >= 0 on; the
 * state at each output and the counters into out. Returns 1 if IDA got to the end. */
typedef struct {
    double y[N_OUT][CHAIN];
    long steps, residuals, newton_iterations;
} ChainRun;

static int chain_run(int use_ours, ChainRun *out)
{
    memset(out, 0, sizeof *out);
    N_Vector y = use_ours ? bg_nvector_new(CHAIN, context) : N_VNew_Serial(CHAIN, context);
    N_Vector yp = y ? N_VClone(y) : NULL, constraints = y ? N_VClone(y) : NULL;
    /* IDA calls the fused operations when the vector has them: nvecserial's too, here */
    if (!use_ours && y) N_VEnableFusedOps_Serial(y, SUNTRUE);
    if (!use_ours && yp) N_VEnableFusedOps_Serial(yp, SUNTRUE);
    SUNMatrix matrix = SUNDenseMatrix(CHAIN, CHAIN, context);
    SUNLinearSolver solver = y && matrix ? SUNLinSol_Dense(y, matrix, context) : NULL;
    void *ida = IDACreate(context);
    int ok = y && yp && constraints && matrix && solver && ida;
    if (ok) {
        N_VConst(0, y);
        N_VConst(0, yp);
        N_VGetArrayPointer(y)[0] = 1;
        N_VGetArrayPointer(yp)[0] = -1;
        N_VGetArrayPointer(yp)[1] = 1;
        N_VConst(1, constraints);
        ok = IDAInit(ida, chain_residual, 0, y, yp) == IDA_SUCCESS &&
             IDASStolerances(ida, 1e-8, 1e-12) == IDA_SUCCESS &&
             IDASetLinearSolver(ida, solver, matrix) == IDA_SUCCESS &&
             IDASetConstraints(ida, constraints) == IDA_SUCCESS;
    }
    for (int i = 0; ok && i < N_OUT; i++) {
        sunrealtype reached = 0;
        ok = IDASolve(ida, 0.5 * (i + 1), &reached, y, yp, IDA_NORMAL) >= 0;
        if (ok) memcpy(out->y[i], N_VGetArrayPointer(y), sizeof out->y[i]);
    }
    long newton = 0;
    if (ok)
        ok = IDAGetNumSteps(ida, &out->steps) == IDA_SUCCESS &&
             IDAGetNumResEvals(ida, &out->residuals) == IDA_SUCCESS &&
             IDAGetNumNonlinSolvIters(ida, &newton) == IDA_SUCCESS;
    out->newton_iterations = newton;
    IDAFree(&ida);
    SUNLinSolFree(solver);
    SUNMatDestroy(matrix);
    N_VDestroy(constraints);
    N_VDestroy(yp);
    N_VDestroy(y);
    return ok;
}

static void test_ida(void)
{
    static ChainRun ours, ref;
    int ours_ok = chain_run(1, &ours), ref_ok = chain_run(0, &ref);
    CHECK_MSG(ours_ok && ref_ok, "IDA on the chain failed (ours %d, nvecserial %d)", ours_ok,
              ref_ok);
    if (!ours_ok || !ref_ok) return;
    CHECK_MSG(ours.steps == ref.steps && ours.residuals == ref.residuals &&
                  ours.newton_iterations == ref.newton_iterations,
              "IDA took %ld steps, %ld residuals, %ld Newton iterations; with nvecserial %ld, "
              "%ld, %ld",
              ours.steps, ours.residuals, ours.newton_iterations, ref.steps, ref.residuals,
              ref.newton_iterations);
    CHECK_MSG(memcmp(ours.y, ref.y, sizeof ours.y) == 0,
              "IDA's states differ from nvecserial's run (first output y0 %.17g vs %.17g)",
              ours.y[0][0], ref.y[0][0]);
    /* and the run did something: y0 = exp(-t) to the tolerance */
    CHECK_NEAR(ours.y[N_OUT - 1][0], exp(-0.5 * N_OUT), 1e-6);
}

void suite_nvector(void)
{
#if SUNDIALS_VERSION_MAJOR >= 7
    int created = SUNContext_Create(SUN_COMM_NULL, &context);
#else
    int created = SUNContext_Create(NULL, &context);
#endif
    CHECK(created == 0 && context != NULL);
    if (created != 0) return;

    const sunindextype lengths[] = {0, 1, 7, 33, 1000};
    double *scratch = malloc(1000 * sizeof *scratch);
    CHECK(scratch != NULL);
    for (int l = 0; scratch && l < 5; l++) {
        Bank bank;
        int ok = bank_new(&bank, lengths[l]);
        CHECK_MSG(ok, "could not make the vectors of length %ld", (long)lengths[l]);
        if (ok) {
            test_linear_sum(&bank, scratch);
            test_elementwise(&bank, scratch);
            test_reductions(&bank, scratch);
            test_fused(&bank, scratch);
            test_arrays(&bank, scratch);
        }
        bank_free(&bank);
    }
    free(scratch);

    test_construction();
    test_ownership();
    test_ida();
    SUNContext_Free(&context);
}
