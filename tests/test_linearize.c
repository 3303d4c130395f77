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

/* ---- A, B, C, D (bg_linearize): the graph is kept, the analysis form is built on it ---- */
typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
} Kept;

/* From a file (relative) or from text; 0 or -1 (reported as a failed check). */
static int keep(Kept *kept, const char *relative, const char *text, const BgSetting *params,
                int n_params)
{
    memset(kept, 0, sizeof *kept);
    kept->diags = bg_diags_new();
    kept->graph = text ? bg_graph_load_memory(text, strlen(text), "inline.xml", kept->diags)
                       : bg_graph_load(th_path(relative), kept->diags);
    kept->system = kept->graph ? bg_system_build(kept->graph, kept->diags) : NULL;
    kept->model = kept->system
                      ? bg_model_compile(kept->system, params, n_params, NULL, 0, kept->diags)
                      : NULL;
    CHECK_MSG(kept->model, "%s did not compile", relative ? relative : "the inline model");
    if (!kept->model) print_diags(kept->diags);
    return kept->model ? 0 : -1;
}

static void kept_free(Kept *kept)
{
    bg_model_free(kept->model);
    bg_system_free(kept->system);
    bg_graph_free(kept->graph);
    bg_diags_free(kept->diags);
}

/* bg_linearize at the initial state with the given outputs (NULL: the declared ones). */
static BgLinearization *lin_of(Kept *kept, const char *const *outputs, int n_outputs)
{
    BgLinearizeOptions options = {0, NULL, NULL, 0, outputs, n_outputs};
    BgLinearization *lin = NULL;
    BgStatus status = bg_linearize(kept->graph, kept->model, &options, &lin, kept->diags);
    CHECK_MSG(status == BG_OK && lin, "bg_linearize: %s", bg_status_message(status));
    if (status != BG_OK) print_diags(kept->diags);
    return lin;
}

static int index_of(char **names, int n, const char *name)
{
    for (int i = 0; i < n; i++)
        if (strcmp(names[i], name) == 0) return i;
    return -1;
}

/* Two independent paths to A: the compiled model's tape Jacobian (bg_model_state_matrix) and
 * the analysis form's symbolic derivatives. The same numbers up to rounding: 1e-13 of the
 * largest entry. */
static void check_same_a(const BgModel *model, const BgLinearization *lin)
{
    int n = lin->n_states;
    double *a = calloc((size_t)n * n + 1, sizeof *a), scale = 1;
    BgDiags *diags = bg_diags_new();
    CHECK(n == bg_model_n_states(model));
    CHECK(bg_model_state_matrix(model, lin->t, lin->x, a, diags) == BG_OK);
    for (int k = 0; k < n * n; k++) scale = fmax(scale, fabs(a[k]));
    for (int k = 0; k < n * n; k++) CHECK_NEAR(lin->a[k], a[k], 1e-13 * scale);
    bg_diags_free(diags);
    free(a);
}

/* Mass-spring-damper: p' = F + u - b p/m - k x, x' = p/m, velocity = p/m:
 *   B = [1; 0], C = [1/m, 0], D = 0; x as output: C = [0, 1]; the force's conjugate (the
 *   velocity it drives) as output: C = [1/m, 0]. Velocity/force = (s/m) / (s^2 + (b/m) s +
 *   k/m): wn^2 = k/m = 4 and 2 zeta wn = b/m = 0.2 read off the denominator. The entries are
 *   the laws' own numbers (exact but for a division: 1e-15); the denominator comes from the
 *   eigenvalues, good to a few ulps of the coefficients (1e-14). */
static void test_msd_abcd(void)
{
    Kept kept;
    if (keep(&kept, "tests/models/msd.xml", NULL, NULL, 0) < 0) return kept_free(&kept);
    const double m = 2, k = 8, b = 0.4;
    BgLinearization *lin = lin_of(&kept, NULL, 0);
    if (lin) {
        int p = index_of(lin->state_names, 2, "p"), x = index_of(lin->state_names, 2, "x");
        CHECK(lin->n_states == 2 && lin->n_inputs == 1 && lin->n_outputs == 1 && p >= 0 && x >= 0);
        CHECK_STR(lin->input_names[0], "force");
        CHECK_STR(lin->output_names[0], "velocity");
        CHECK(lin->n_eliminated == 0);
        CHECK_NEAR(lin->b[p], 1, 1e-15);
        CHECK_NEAR(lin->b[x], 0, 1e-15);
        CHECK_NEAR(lin->c[p], 1 / m, 1e-15);
        CHECK_NEAR(lin->c[x], 0, 1e-15);
        CHECK_NEAR(lin->d[0], 0, 1e-15);
        /* the symbolic linearisation: dp/dt = force - b p/m - k x, dx/dt = p/m, v = p/m */
        CHECK(lin->a_text && lin->b_text && lin->c_text && lin->d_text);
        if (lin->a_text) {
            CHECK_STR(lin->a_text[p * 2 + p], "-b/m");
            CHECK_STR(lin->a_text[p * 2 + x], "-k");
            CHECK_STR(lin->a_text[x * 2 + p], "1/m");
            CHECK_STR(lin->a_text[x * 2 + x], "0");
            CHECK_STR(lin->b_text[p], "1");
            CHECK_STR(lin->c_text[p], "1/m");
            CHECK_STR(lin->d_text[0], "0");
        }
        check_same_a(kept.model, lin);
        double num[3], den[3];
        CHECK(bg_transfer_function(lin, 0, 0, num, den, kept.diags) == BG_OK);
        CHECK_NEAR(den[0], 1, 0);
        CHECK_NEAR(den[1], b / m, 1e-14);
        CHECK_NEAR(den[2], k / m, 1e-14);
        CHECK_NEAR(num[0], 0, 0);
        CHECK_NEAR(num[1], 1 / m, 1e-14);
        CHECK_NEAR(num[2], 0, 1e-14);
        double wn = sqrt(den[2]), zeta = den[1] / (2 * wn);
        CHECK_NEAR(wn, sqrt(k / m), 1e-14);
        CHECK_NEAR(zeta, b / (2 * sqrt(k * m)), 1e-14);
    }
    bg_linearization_free(lin);
    static const char *const outputs[] = {"x", "force"};
    lin = lin_of(&kept, outputs, 2);
    if (lin) {
        int p = index_of(lin->state_names, 2, "p"), x = index_of(lin->state_names, 2, "x");
        CHECK(lin->n_outputs == 2);
        CHECK_NEAR(lin->c[0 * 2 + x], 1, 0);
        CHECK_NEAR(lin->c[0 * 2 + p], 0, 0);
        CHECK_NEAR(lin->c[1 * 2 + p], 1 / m, 1e-15);
        CHECK_NEAR(lin->c[1 * 2 + x], 0, 0);
    }
    bg_linearization_free(lin);
    /* names that are none of the model's: the name in the message */
    static const char *const unknown[] = {"nothing"};
    BgLinearizeOptions options = {0, NULL, unknown, 1, NULL, 0};
    lin = NULL;
    bg_diags_clear(kept.diags);
    CHECK(bg_linearize(kept.graph, kept.model, &options, &lin, kept.diags) == BG_ERR_NAME && !lin);
    CHECK(bg_diags_count(kept.diags) > 0 &&
          strstr(bg_diags_get(kept.diags, 0)->message, "'nothing'"));
    options = (BgLinearizeOptions){0, NULL, NULL, 0, unknown, 1};
    CHECK(bg_linearize(kept.graph, kept.model, &options, &lin, kept.diags) == BG_ERR_NAME && !lin);
    kept_free(&kept);
}

/* Series RLC: lambda' = V + u - R lambda/L - q/C, q' = lambda/L; current = lambda/L, v_cap =
 * q/C. I(s)/V(s) = (s/L) / (s^2 + (R/L) s + 1/(LC)) = 2 s / (s^2 + 24 s + 100), and
 * V_C(s)/V(s) = (1/(LC)) / (same). One Bode point, w = 5 rad/s, against that closed form:
 * zgesv on a 2 x 2 system, backward stable: 1e-14 relative. */
static void test_rlc_tf_bode(void)
{
    Kept kept;
    if (keep(&kept, "tests/models/rlc.xml", NULL, NULL, 0) < 0) return kept_free(&kept);
    const double R = 12, L = 0.5, C = 0.02;
    BgLinearization *lin = lin_of(&kept, NULL, 0);
    if (lin) {
        CHECK(lin->n_inputs == 1 && lin->n_outputs == 2);
        int current = index_of(lin->output_names, 2, "current");
        int v_cap = index_of(lin->output_names, 2, "v_cap");
        CHECK(current >= 0 && v_cap >= 0);
        double num[3], den[3];
        CHECK(bg_transfer_function(lin, current, 0, num, den, kept.diags) == BG_OK);
        CHECK_NEAR(den[1], R / L, 1e-13);
        CHECK_NEAR(den[2], 1 / (L * C), 1e-12);
        CHECK_NEAR(num[0], 0, 0);
        CHECK_NEAR(num[1], 1 / L, 1e-13);
        CHECK_NEAR(num[2], 0, 0); /* exactly: the rounding of the difference is cleared */
        CHECK(bg_transfer_function(lin, v_cap, 0, num, den, kept.diags) == BG_OK);
        CHECK_NEAR(num[1], 0, 0);
        CHECK_NEAR(num[2], 1 / (L * C), 1e-12);
        CHECK(bg_transfer_function(lin, 2, 0, num, den, kept.diags) == BG_ERR_USAGE);

        double w = 5, re[2], im[2];
        CHECK(bg_frequency_response(lin, w, re, im, kept.diags) == BG_OK);
        /* G = N / Q with Q = (1/(LC) - w^2) + j w R/L */
        double q_re = 1 / (L * C) - w * w, q_im = w * R / L, q2 = q_re * q_re + q_im * q_im;
        double i_re = (w / L) * q_im / q2, i_im = (w / L) * q_re / q2; /* (j w/L) / Q */
        double c_re = (1 / (L * C)) * q_re / q2, c_im = -(1 / (L * C)) * q_im / q2;
        CHECK_NEAR(re[current], i_re, 1e-14 * hypot(i_re, i_im));
        CHECK_NEAR(im[current], i_im, 1e-14 * hypot(i_re, i_im));
        CHECK_NEAR(re[v_cap], c_re, 1e-14 * hypot(c_re, c_im));
        CHECK_NEAR(im[v_cap], c_im, 1e-14 * hypot(c_re, c_im));
        /* as a Bode plot reads it: |G| in dB and the phase, 90 degrees minus Q's */
        CHECK_NEAR(20 * log10(hypot(re[current], im[current])), 20 * log10((w / L) / sqrt(q2)),
                   1e-12);
        CHECK_NEAR(atan2(im[current], re[current]), M_PI / 2 - atan2(q_im, q_re), 1e-14);
        check_same_a(kept.model, lin);
    }
    bg_linearization_free(lin);
    kept_free(&kept);
}

/* DC motor: lambda' = V + u - Ra lambda/La - K h/J, h' = K lambda/La - b h/J; speed = h/J.
 * Two real poles, the roots of s^2 + (Ra/La + b/J) s + (Ra b + K^2)/(La J); speed/supply =
 * (K/(La J)) / (that quadratic). */
static void test_dcmotor_abcd(void)
{
    Kept kept;
    if (keep(&kept, "tests/models/dcmotor.xml", NULL, NULL, 0) < 0) return kept_free(&kept);
    const double Ra = 1, La = 0.5, K = 0.01, J = 0.01, b = 0.1;
    BgLinearization *lin = lin_of(&kept, NULL, 0);
    if (lin) {
        int lambda = index_of(lin->state_names, 2, "lambda"),
            h = index_of(lin->state_names, 2, "h");
        int speed = index_of(lin->output_names, 2, "speed");
        CHECK(lambda >= 0 && h >= 0 && speed >= 0 && lin->n_inputs == 1);
        CHECK_NEAR(lin->b[lambda], 1, 1e-15);
        CHECK_NEAR(lin->b[h], 0, 0);
        CHECK_NEAR(lin->c[speed * 2 + h], 1 / J, 1e-13);
        CHECK_NEAR(lin->c[speed * 2 + lambda], 0, 0);
        double re[2], im[2], sum = -(Ra / La + b / J), product = (Ra * b + K * K) / (La * J);
        double root = sqrt(sum * sum / 4 - product);
        CHECK(bg_eigenvalues(2, lin->a, re, im, kept.diags) == BG_OK);
        double slow = fmax(re[0], re[1]), fast = fmin(re[0], re[1]);
        CHECK_NEAR(slow, sum / 2 + root, 1e-12 * fabs(sum));
        CHECK_NEAR(fast, sum / 2 - root, 1e-12 * fabs(sum));
        CHECK(im[0] == 0 && im[1] == 0);
        double num[3], den[3];
        CHECK(bg_transfer_function(lin, speed, 0, num, den, kept.diags) == BG_OK);
        CHECK_NEAR(den[1], -sum, 1e-13);
        CHECK_NEAR(den[2], product, 1e-13);
        CHECK_NEAR(num[2], K / (La * J), 1e-13);
        CHECK_NEAR(num[0], 0, 0);
        CHECK_NEAR(num[1], 0, 0);
        check_same_a(kept.model, lin);
    }
    bg_linearization_free(lin);
    kept_free(&kept);
}

/* The characteristic polynomial by Faddeev-LeVerrier (n <= 8), highest power first: a path
 * to the eigenvalues that shares nothing with LAPACK's QR iteration. M_0 = 0, c_n = 1, M_k =
 * A M_{k-1} + c_{n-k+1} I, c_{n-k} = -tr(A M_k)/k. */
static void leverrier(int n, const double *a, double *poly)
{
    double m[64] = {0}, am[64];
    poly[0] = 1;
    for (int k = 1; k <= n; k++) {
        for (int i = 0; i < n; i++)
            for (int j = 0; j < n; j++) {
                double value = 0;
                for (int l = 0; l < n; l++) value += a[i * n + l] * m[l * n + j];
                am[i * n + j] = value + (i == j ? poly[k - 1] : 0);
            }
        memcpy(m, am, sizeof m);
        double trace = 0;
        for (int i = 0; i < n; i++)
            for (int l = 0; l < n; l++) trace += a[i * n + l] * m[l * n + i];
        poly[k] = -trace / k;
    }
}

/* The chain for N = 1..4: A from the two paths, and the eigenvalues (through the transfer
 * function's denominator, the monic polynomial LAPACK's eigenvalues give) against
 * Faddeev-LeVerrier's coefficients. For N = 1 the closed form: s^2 + (R/L + 1/(C R_L)) s +
 * (R/R_L + 1)/(L C). The coefficients are sums of products of O(1) numbers: 1e-12. The
 * source's conjugate output is the current into the first stage: C = [1/L at p_1]. */
static void test_chain_eigenvalues(void)
{
    static char text[16384];
    for (int n = 1; n <= 4; n++) {
        chain_text(n, text, sizeof text);
        Kept kept;
        if (keep(&kept, NULL, text, NULL, 0) < 0) {
            kept_free(&kept);
            continue;
        }
        static const char *const outputs[] = {"Se"};
        BgLinearization *lin = lin_of(&kept, outputs, 1);
        if (lin) {
            int ns = 2 * n, p1 = index_of(lin->state_names, ns, "p_1");
            CHECK(lin->n_states == ns && p1 >= 0);
            check_same_a(kept.model, lin);
            for (int i = 0; i < ns; i++) {
                CHECK_NEAR(lin->b[i], i == p1 ? 1 : 0, 0);
                CHECK_NEAR(lin->c[i], i == p1 ? 1 : 0, 0); /* 1/L, L = 1 */
            }
            double num[9], den[9], want[9];
            CHECK(bg_transfer_function(lin, 0, 0, num, den, kept.diags) == BG_OK);
            leverrier(ns, lin->a, want);
            for (int k = 0; k <= ns; k++)
                CHECK_NEAR(den[k], want[k], 1e-12 * fmax(1, fabs(want[k])));
            if (n == 1) {
                CHECK_NEAR(den[1], 0.5 + 1, 1e-14);
                CHECK_NEAR(den[2], 0.5 + 1, 1e-14);
            }
        }
        bg_linearization_free(lin);
        kept_free(&kept);
    }
}

/* A DAE: Se(V) - R - C in series, the R given only as e = f + a f^3 where its causality needs
 * its flow (an algebraic unknown, made consistent by Newton's method). At q = 1, Cap = 0.5,
 * V = 4 the R's effort is V - q/Cap = 2, so f + f^3 = 2: f = 1, slope r = 1 + 3 f^2 = 4, and
 *   q' = f(V + u - q/Cap):  A = -1/(Cap r) = -0.5, B = 1/r = 0.25;  current f: C = -0.5,
 *   D = 0.25.
 * With a = 0 the law is linear (r = 1: A = -2) and the compiled model's A agrees. Newton
 * stops within 1e-12 of f, which moves the slope by 6e-12: 1e-11. */
static void test_dae_elimination(void)
{
    static const char text[] =
        "<bondgraph><parameter name=\"V\" value=\"4\"/><parameter name=\"Cap\" value=\"0.5\"/>"
        "<parameter name=\"a\" value=\"1\"/><Se id=\"source\" effort=\"V\"/><one id=\"loop\"/>"
        "<R id=\"res\" effort=\"f + a*f^3\"/>"
        "<C id=\"cap\" capacitance=\"Cap\" state=\"q\" init=\"1\"/>"
        "<bond id=\"b1\" from=\"source\" to=\"loop\"/><bond id=\"b2\" from=\"loop\" to=\"res\"/>"
        "<bond id=\"b3\" from=\"loop\" to=\"cap\"/>"
        "<output name=\"current\" value=\"flow(b2)\"/></bondgraph>";
    Kept kept;
    if (keep(&kept, NULL, text, NULL, 0) == 0) {
        BgLinearization *lin = lin_of(&kept, NULL, 0);
        if (lin) {
            CHECK(lin->n_states == 1 && lin->n_inputs == 1 && lin->n_outputs == 1);
            CHECK(lin->n_eliminated == 1);
            CHECK(!lin->a_text); /* eliminated numerically: no expressions */
            if (lin->n_eliminated == 1) CHECK_STR(lin->eliminated_names[0], "flow(b2)");
            CHECK_NEAR(lin->a[0], -0.5, 1e-11);
            CHECK_NEAR(lin->b[0], 0.25, 1e-11);
            CHECK_NEAR(lin->c[0], -0.5, 1e-11);
            CHECK_NEAR(lin->d[0], 0.25, 1e-11);
            /* G = C B/(s - A) + D = -0.125/(s + 0.5) + 0.25 = 0.25 s/(s + 0.5) */
            double num[2], den[2];
            CHECK(bg_transfer_function(lin, 0, 0, num, den, kept.diags) == BG_OK);
            CHECK_NEAR(num[0], 0.25, 1e-11);
            CHECK_NEAR(num[1], 0, 1e-11);
            CHECK_NEAR(den[0], 1, 0);
            CHECK_NEAR(den[1], 0.5, 1e-11);
        }
        bg_linearization_free(lin);
        /* at a given state, q = -3: the R's effort is 4 + 6 = 10 = f + f^3 at f = 2, r = 13 */
        double q = -3;
        BgLinearizeOptions at = {0, &q, NULL, 0, NULL, 0};
        lin = NULL;
        CHECK(bg_linearize(kept.graph, kept.model, &at, &lin, kept.diags) == BG_OK);
        if (lin) {
            CHECK_NEAR(lin->x[0], -3, 0);
            CHECK_NEAR(lin->a[0], -2.0 / 13, 1e-11);
            CHECK_NEAR(lin->b[0], 1.0 / 13, 1e-11);
        }
        bg_linearization_free(lin);
    }
    kept_free(&kept);
    BgSetting linear = {"a", 0};
    if (keep(&kept, NULL, text, &linear, 1) == 0) {
        BgLinearization *lin = lin_of(&kept, NULL, 0);
        if (lin) {
            CHECK_NEAR(lin->a[0], -2, 1e-14);
            CHECK_NEAR(lin->b[0], 1, 1e-14);
            check_same_a(kept.model, lin);
        }
        bg_linearization_free(lin);
    }
    kept_free(&kept);

    /* the torn loop of algebraic_ladder.xml, no state: the current the source drives is
     * u1 / (r1 + r2 r3/(r2 + r3)) = u1 / 2.2, all of it in D */
    if (keep(&kept, "tests/models/algebraic_ladder.xml", NULL, NULL, 0) == 0) {
        static const char *const outputs[] = {"u1"};
        BgLinearization *lin = lin_of(&kept, outputs, 1);
        if (lin) {
            CHECK(lin->n_states == 0 && lin->n_inputs == 1 && lin->n_eliminated >= 1);
            CHECK_NEAR(lin->d[0], 1 / 2.2, 1e-15);
        }
        bg_linearization_free(lin);
    }
    kept_free(&kept);
}

/* Derivative causality. derivative_two_i.xml with an output: pb = 2 pa is eliminated, and
 * pa' = F + u - pb' = F + u - 2 pa' (an implicit rate, M = 3): A = 0, B = 1/3; pb as an
 * output: C = 2; the effort on inertia_b, pb' = 2 pa' = 2 (F + u)/3, reads a rate: through
 * Y_x' [A | B], C = 0 and D = 2/3. A flow source that sets an I's momentum (p = m (flow + u))
 * is improper in u: refused by name. */
static void test_derivative_causality(void)
{
    static const char two_i[] =
        "<bondgraph><parameter name=\"F\" value=\"1\"/><Se id=\"push\" effort=\"F\"/>"
        "<one id=\"rigid\"/><I id=\"inertia_a\" inertance=\"1\" state=\"pa\"/>"
        "<I id=\"inertia_b\" inertance=\"2\" state=\"pb\"/>"
        "<bond id=\"bond_push\" from=\"push\" to=\"rigid\"/>"
        "<bond id=\"bond_ia\" from=\"rigid\" to=\"inertia_a\"/>"
        "<bond id=\"bond_ib\" from=\"rigid\" to=\"inertia_b\"/>"
        "<output name=\"force_b\" value=\"effort(bond_ib)\"/></bondgraph>";
    Kept kept;
    if (keep(&kept, NULL, two_i, NULL, 0) == 0) {
        static const char *const outputs[] = {"pb", "push", "force_b"};
        BgLinearization *lin = lin_of(&kept, outputs, 3);
        if (lin) {
            CHECK(lin->n_states == 1 && lin->n_inputs == 1 && lin->n_outputs == 3);
            CHECK_NEAR(lin->a[0], 0, 1e-15);
            CHECK_NEAR(lin->b[0], 1.0 / 3, 1e-15);
            CHECK_NEAR(lin->c[0], 2, 1e-15);
            CHECK_NEAR(lin->c[1], 1, 1e-15); /* the common flow pa/1 */
            CHECK_NEAR(lin->c[2], 0, 1e-15);
            CHECK_NEAR(lin->d[0], 0, 1e-15);
            CHECK_NEAR(lin->d[1], 0, 1e-15);
            CHECK_NEAR(lin->d[2], 2.0 / 3, 1e-15);
            check_same_a(kept.model, lin);
        }
        bg_linearization_free(lin);
    }
    kept_free(&kept);
    static const char text[] =
        "<bondgraph><Sf id=\"push\" flow=\"1\"/><one id=\"j\"/>"
        "<I id=\"mass\" inertance=\"2\" state=\"p\"/><C id=\"spring\" capacitance=\"1\" "
        "state=\"x\"/><bond id=\"b1\" from=\"push\" to=\"j\"/><bond id=\"b2\" from=\"j\" "
        "to=\"mass\"/><bond id=\"b3\" from=\"j\" to=\"spring\"/></bondgraph>";
    if (keep(&kept, NULL, text, NULL, 0) == 0) {
        BgLinearization *lin = NULL;
        bg_diags_clear(kept.diags);
        CHECK(bg_linearize(kept.graph, kept.model, NULL, &lin, kept.diags) == BG_ERR_DERIVATIVE);
        CHECK(!lin);
        const BgDiag *diag = bg_diags_get(kept.diags, 0);
        CHECK_MSG(diag && strstr(diag->message, "'push'") && strstr(diag->message, "'p'"),
                  "the improper input is not named: %s", diag ? diag->message : "(none)");
    }
    kept_free(&kept);
}

/* Fig. 4 at rest (phi0 = 0: the springs relaxed, every momentum 0, so every rate is 0). The
 * loop has no input: B has no column. Linearised, only the wheels' spring-inertia pair moves:
 * alpha3' = -kw phi_w, phi_w' = alpha3/Jw, so s = +-j sqrt(kw/Jw) = +-j sqrt(40); the other 8
 * eigenvalues are 0. Some of those zeros sit in Jordan blocks of size 2 (x' = alpha1/2, with
 * alpha1' = 0), where QR's backward error 1e-16 moves them by its square root: 1e-7. */
static void test_fig4_rest(void)
{
    Kept kept;
    BgSetting rest = {"phi0", 0};
    if (keep(&kept, "graphs/fig4.xml", NULL, &rest, 1) == 0) {
        int n = bg_model_n_states(kept.model);
        double rates[16], re[16], im[16];
        CHECK(n == 10);
        CHECK(bg_model_eval_rates(kept.model, 0, bg_model_initial_state(kept.model), rates) ==
              BG_OK);
        for (int i = 0; i < n && i < 16; i++) CHECK_NEAR(rates[i], 0, 0);
        BgLinearization *lin = lin_of(&kept, NULL, 0);
        if (lin && n == 10) {
            CHECK(lin->n_inputs == 0);
            check_same_a(kept.model, lin);
            CHECK(bg_eigenvalues(n, lin->a, re, im, kept.diags) == BG_OK);
            int zeros = 0, pair = 0;
            for (int i = 0; i < n; i++) {
                if (hypot(re[i], im[i]) < 1e-7)
                    zeros++;
                else if (fabs(re[i]) < 1e-12 && fabs(fabs(im[i]) - sqrt(40)) < 1e-12 * sqrt(40))
                    pair++;
            }
            CHECK_MSG(zeros == 8 && pair == 2, "%d zeros and %d of +-j sqrt(40)", zeros, pair);
        }
        bg_linearization_free(lin);
    }
    kept_free(&kept);
}

/* Allocation failure in bg_linearize and what follows it: every allocation of a run (load to
 * transfer function, on the DAE of test_dae_elimination with its Newton iteration) made to
 * fail in turn; each run must fail cleanly and give back every block. */
static const char alloc_model[] =
    "<bondgraph><Se id=\"source\" effort=\"4\"/><one id=\"loop\"/>"
    "<R id=\"res\" effort=\"f + f^3\"/><C id=\"cap\" capacitance=\"0.5\" state=\"q\" init=\"1\"/>"
    "<bond id=\"b1\" from=\"source\" to=\"loop\"/><bond id=\"b2\" from=\"loop\" to=\"res\"/>"
    "<bond id=\"b3\" from=\"loop\" to=\"cap\"/><output name=\"current\" value=\"flow(b2)\"/>"
    "</bondgraph>";

static int linearize_pipeline(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph =
        diags ? bg_graph_load_memory(alloc_model, strlen(alloc_model), "alloc.xml", diags) : NULL;
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    BgLinearization *lin = NULL;
    int ok = model && bg_linearize(graph, model, NULL, &lin, diags) == BG_OK;
    double num[2], den[2], re, im;
    ok = ok && bg_transfer_function(lin, 0, 0, num, den, diags) == BG_OK;
    ok = ok && bg_frequency_response(lin, 1, &re, &im, diags) == BG_OK;
    bg_linearization_free(lin);
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
    return ok;
}

static void test_allocation_failure(void)
{
    static CountingAlloc counter;
    bg_set_allocator(counting_alloc, &counter);
    counter = (CountingAlloc){0, -1, 0};
    CHECK(linearize_pipeline());
    long needed = counter.calls, leaks = 0, failed = 0;
    CHECK(counter.live == 0);
    for (long n = 1; n <= needed; n++) {
        counter = (CountingAlloc){0, n, 0};
        failed += !linearize_pipeline();
        if (counter.live != 0 && leaks++ < 5)
            th_fail(__FILE__, __LINE__, "allocation %ld failing leaks %ld blocks", n, counter.live);
    }
    CHECK_MSG(leaks == 0, "%ld failure points leak", leaks);
    CHECK_MSG(needed > 100 && failed > needed / 2, "%ld of %ld failure points failed", failed,
              needed);
    bg_set_allocator(NULL, NULL);
}

void suite_linearize(void)
{
    test_msd();
    test_rlc_and_motor();
    test_chain();
    test_msd_abcd();
    test_rlc_tf_bode();
    test_dcmotor_abcd();
    test_chain_eigenvalues();
    test_dae_elimination();
    test_derivative_causality();
    test_fig4_rest();
    test_allocation_failure();
}
