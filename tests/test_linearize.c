/* Linearisation (bg_model_state_matrix, bg_eigenvalues, bond linearize) against closed forms:
 *   mass-spring-damper: A = [[-b/m, -k], [1/m, 0]], s^2 + (b/m) s + k/m: wn = 2, zeta = 0.05
 *   series RLC:         s^2 + (R/L) s + 1/(LC) = s^2 + 24 s + 100: s = -12 +- sqrt(44)
 *   DC motor:           A = [[-Ra/La, -K/J], [K/La, -b/J]]: two real poles from the quadratic
 *   the chain of chain.md, N = 3: A entry by entry from its equations
 * The matrices are the analytic Jacobian's numbers (exact up to a rounding or two: 1e-14); the
 * eigenvalues come from LAPACK's QR iteration, backward stable: 1e-12 of |s| for these
 * well-separated ones. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

static BgModel *compile_text(const char *text, const char *name, BgDiags *diags)
{
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), name, diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    bg_system_free(system);
    bg_graph_free(graph);
    return model;
}

static BgModel *compile_file(const char *relative, BgDiags *diags)
{
    BgGraph *graph = bg_graph_load(th_path(relative), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    bg_system_free(system);
    bg_graph_free(graph);
    return model;
}

/* A at the initial state, and its eigenvalues sorted by real part, then imaginary. */
static int linearize(const BgModel *model, double *a, double *re, double *im, BgDiags *diags)
{
    int n = bg_model_n_states(model);
    if (bg_model_state_matrix(model, 0, bg_model_initial_state(model), a, diags) != BG_OK) return -1;
    if (bg_eigenvalues(n, a, re, im, diags) != BG_OK) return -1;
    for (int i = 1; i < n; i++)
        for (int j = i; j > 0 && (re[j] < re[j - 1] || (re[j] == re[j - 1] && im[j] < im[j - 1])); j--) {
            double r = re[j], m = im[j];
            re[j] = re[j - 1], im[j] = im[j - 1];
            re[j - 1] = r, im[j - 1] = m;
        }
    return 0;
}

static void test_msd(void)
{
    BgDiags *diags = bg_diags_new();
    BgModel *model = compile_file("tests/models/msd.xml", diags);
    double a[4], re[2], im[2], m = 2, k = 8, b = 0.4;
    CHECK(model && bg_model_n_states(model) == 2);
    if (model && linearize(model, a, re, im, diags) == 0) {
        int p = bg_model_state_index(model, "p"), x = bg_model_state_index(model, "x");
        CHECK(p >= 0 && x >= 0);
        CHECK_NEAR(a[p * 2 + p], -b / m, 1e-14);
        CHECK_NEAR(a[p * 2 + x], -k, 1e-14);
        CHECK_NEAR(a[x * 2 + p], 1 / m, 1e-14);
        CHECK_NEAR(a[x * 2 + x], 0, 1e-14);
        double wn = sqrt(k / m), zeta = b / (2 * sqrt(k * m));
        for (int i = 0; i < 2; i++) {
            CHECK_NEAR(hypot(re[i], im[i]), wn, 1e-12 * wn);
            CHECK_NEAR(-re[i] / hypot(re[i], im[i]), zeta, 1e-12);
        }
        CHECK_NEAR(im[1], wn * sqrt(1 - zeta * zeta), 1e-12 * wn);
    } else {
        CHECK(0);
    }
    bg_model_free(model);
    bg_diags_free(diags);
}

static void test_rlc_and_motor(void)
{
    BgDiags *diags = bg_diags_new();
    BgModel *model = compile_file("tests/models/rlc.xml", diags);
    double a[4], re[2], im[2];
    if (model && linearize(model, a, re, im, diags) == 0) {
        CHECK_NEAR(re[0], -12 - sqrt(44), 1e-12 * 20);
        CHECK_NEAR(re[1], -12 + sqrt(44), 1e-12 * 20);
        CHECK(im[0] == 0 && im[1] == 0);
    } else {
        CHECK(0);
    }
    bg_model_free(model);

    model = compile_file("tests/models/dcmotor.xml", diags);
    double Ra = 1, La = 0.5, K = 0.01, J = 0.01, b = 0.1;
    if (model && linearize(model, a, re, im, diags) == 0) {
        /* s^2 + (Ra/La + b/J) s + (Ra b + K^2)/(La J) = 0 */
        double sum = -(Ra / La + b / J), product = (Ra * b + K * K) / (La * J);
        double root = sqrt(sum * sum / 4 - product);
        CHECK_NEAR(re[0], sum / 2 - root, 1e-12 * fabs(sum));
        CHECK_NEAR(re[1], sum / 2 + root, 1e-12 * fabs(sum));
    } else {
        CHECK(0);
    }
    bg_model_free(model);
    CHECK(bg_diags_errors(diags) == 0);
    bg_diags_free(diags);
}

/* The chain of chain.md with N = 3 (L = 1, R = 0.5, C = 1, R_L = 1), written out here:
 *   p_k' = q_{k-1}/C - R p_k/L - q_k/C      q_k' = p_k/L - p_{k+1}/L      q_3' = p_3/L - q_3/(C R_L) */
static void test_chain(void)
{
    static const char text[] =
        "<bondgraph><parameter name=\"L\" value=\"1\"/><parameter name=\"R\" value=\"0.5\"/>"
        "<parameter name=\"C\" value=\"1\"/><parameter name=\"RL\" value=\"1\"/>"
        "<Se id=\"Se\" effort=\"1\"/><R id=\"RL\" resistance=\"RL\"/>"
        "<one id=\"J1_1\"/><I id=\"I_1\" inertance=\"L\" state=\"p_1\"/><R id=\"R_1\" resistance=\"R\"/>"
        "<zero id=\"J0_1\"/><C id=\"C_1\" capacitance=\"C\" state=\"q_1\"/>"
        "<one id=\"J1_2\"/><I id=\"I_2\" inertance=\"L\" state=\"p_2\"/><R id=\"R_2\" resistance=\"R\"/>"
        "<zero id=\"J0_2\"/><C id=\"C_2\" capacitance=\"C\" state=\"q_2\"/>"
        "<one id=\"J1_3\"/><I id=\"I_3\" inertance=\"L\" state=\"p_3\"/><R id=\"R_3\" resistance=\"R\"/>"
        "<zero id=\"J0_3\"/><C id=\"C_3\" capacitance=\"C\" state=\"q_3\"/>"
        "<bond id=\"s\" from=\"Se\" to=\"J1_1\"/>"
        "<bond id=\"i1\" from=\"J1_1\" to=\"I_1\"/><bond id=\"r1\" from=\"J1_1\" to=\"R_1\"/>"
        "<bond id=\"j1\" from=\"J1_1\" to=\"J0_1\"/><bond id=\"c1\" from=\"J0_1\" to=\"C_1\"/>"
        "<bond id=\"n1\" from=\"J0_1\" to=\"J1_2\"/>"
        "<bond id=\"i2\" from=\"J1_2\" to=\"I_2\"/><bond id=\"r2\" from=\"J1_2\" to=\"R_2\"/>"
        "<bond id=\"j2\" from=\"J1_2\" to=\"J0_2\"/><bond id=\"c2\" from=\"J0_2\" to=\"C_2\"/>"
        "<bond id=\"n2\" from=\"J0_2\" to=\"J1_3\"/>"
        "<bond id=\"i3\" from=\"J1_3\" to=\"I_3\"/><bond id=\"r3\" from=\"J1_3\" to=\"R_3\"/>"
        "<bond id=\"j3\" from=\"J1_3\" to=\"J0_3\"/><bond id=\"c3\" from=\"J0_3\" to=\"C_3\"/>"
        "<bond id=\"l\" from=\"J0_3\" to=\"RL\"/></bondgraph>";
    BgDiags *diags = bg_diags_new();
    BgModel *model = compile_text(text, "chain3.xml", diags);
    double a[36], re[6], im[6], want[36] = {0};
    const double L = 1, R = 0.5, C = 1, RL = 1;
    CHECK(model && bg_model_n_states(model) == 6);
    if (!model || bg_model_n_states(model) != 6 || linearize(model, a, re, im, diags) < 0) {
        CHECK(0);
    } else {
        int p[3], q[3];
        char name[16];
        for (int k = 0; k < 3; k++) {
            snprintf(name, sizeof name, "p_%d", k + 1);
            p[k] = bg_model_state_index(model, name);
            snprintf(name, sizeof name, "q_%d", k + 1);
            q[k] = bg_model_state_index(model, name);
        }
        for (int k = 0; k < 3; k++) {
            if (k > 0) want[p[k] * 6 + q[k - 1]] = 1 / C;
            want[p[k] * 6 + p[k]] = -R / L;
            want[p[k] * 6 + q[k]] = -1 / C;
            want[q[k] * 6 + p[k]] = 1 / L;
            if (k < 2) want[q[k] * 6 + p[k + 1]] = -1 / L;
            else want[q[k] * 6 + q[k]] = -1 / (C * RL);
        }
        for (int i = 0; i < 36; i++) CHECK_NEAR(a[i], want[i], 1e-14);
        /* mildly damped, as chain.md says: Re(s) < 0 and |Im(s)| <= 2 */
        for (int i = 0; i < 6; i++) CHECK(re[i] < 0 && fabs(im[i]) <= 2);
    }
    bg_model_free(model);
    bg_diags_free(diags);
}

void suite_linearize(void)
{
    test_msd();
    test_rlc_and_motor();
    test_chain();
}
