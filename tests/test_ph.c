/* The port-Hamiltonian form (bg_ph_form, bond ph) against the forms written out by hand:
 *   series RLC: J = [[0, -1], [1, 0]], R = diag(R, 0), g = (1, 0)^T over x = (lambda, q)
 *   DC motor:   J = [[0, -K], [K, 0]], R = diag(Ra, b), g = (1, 0)^T over x = (lambda, h)
 *   Fig. 2 (../shared/design/snakeboard.md, basis 1): J = 0, g = [[-sin(phi)/beta, 0], [1, 0],
 *               [0, 1]], H = (a1^2 + a2^2/Jt + a3^2/Jw)/2
 *   Fig. 3 (basis 2): J[a1][a2] = -J[a2][a1] = Jt m cos(phi) a3/(Jw beta), g[a2][u1] = m r/beta,
 *               g[a3][u2] = 1, H = (a1^2/m + a2^2/(Jt m) + a3^2/Jw)/2
 *   Fig. 4: no inputs, H with the controller's two C elements, J skew.
 * with beta = sqrt(m r^2 - Jt sin(phi)^2). Beyond the entries, (J - R) dH/dx + g u must give
 * the compiled model's rates at random states (dH/dx written by hand from H above): two
 * independent paths through the equations, which differ by roundings only, so 1e-12 relative.
 * The entries themselves are exact expressions evaluated once: 1e-14. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <sys/wait.h>
#include <string.h>

#include "../libbond/bond.h"
#include "../libbond/expr.h"
#include "harness.h"
#include "support.h"

typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
} Loaded;

static int load(const char *relative, const BgSetting *params, int n_params, Loaded *l)
{
    memset(l, 0, sizeof *l);
    l->diags = bg_diags_new();
    l->graph = bg_graph_load(th_path(relative), l->diags); /* as load_text, with settings */
    l->system = l->graph ? bg_system_build(l->graph, l->diags) : NULL;
    l->model = l->system ? bg_model_compile(l->system, params, n_params, NULL, 0, l->diags) : NULL;
    return l->model ? 0 : -1;
}

/* The same from a model's text. */
static int load_text(const char *text, const char *name, Loaded *l)
{
    memset(l, 0, sizeof *l);
    l->diags = bg_diags_new();
    l->graph = bg_graph_load_memory(text, strlen(text), name, l->diags);
    l->system = l->graph ? bg_system_build(l->graph, l->diags) : NULL;
    l->model = l->system ? bg_model_compile(l->system, NULL, 0, NULL, 0, l->diags) : NULL;
    return l->model ? 0 : -1;
}

static void unload(Loaded *l)
{
    bg_model_free(l->model);
    bg_system_free(l->system);
    bg_graph_free(l->graph);
    bg_diags_free(l->diags);
}

static double param(const Loaded *l, const char *name)
{
    double value = NAN;
    CHECK_MSG(bg_model_param(l->model, name, &value) == 0, "no parameter %s", name);
    return value;
}

/* Entry (row name, column name) of a matrix; NAN when a name is not there. */
static double entry(const BgPhForm *form, BgPhMatrix which, const char *row, const char *col)
{
    int rows, cols, r = -1, c = -1;
    bg_ph_matrix_size(form, which, &rows, &cols);
    int row_inputs = which == BG_PH_C || which == BG_PH_D;
    int col_inputs = which == BG_PH_G || which == BG_PH_D;
    for (int i = 0; i < rows; i++)
        if (strcmp(row_inputs ? bg_ph_input_name(form, i) : bg_ph_state_name(form, i), row) == 0)
            r = i;
    for (int j = 0; j < cols; j++)
        if (strcmp(col_inputs ? bg_ph_input_name(form, j) : bg_ph_state_name(form, j), col) == 0)
            c = j;
    return r < 0 || c < 0 ? NAN : bg_ph_values(form, which)[r * cols + c];
}

/* Every entry of which is as expected[] (row-major, in the form's own order). */
static void check_matrix(const BgPhForm *form, BgPhMatrix which, const double *expected,
                         const char *what)
{
    int rows, cols;
    bg_ph_matrix_size(form, which, &rows, &cols);
    for (int k = 0; k < rows * cols; k++)
        CHECK_MSG(fabs(bg_ph_values(form, which)[k] - expected[k]) <= 1e-14 * (1 + fabs(expected[k])),
                  "%s entry %d: %.17g, expected %.17g", what, k, bg_ph_values(form, which)[k],
                  expected[k]);
}

static void check_all_passed(const BgPhForm *form)
{
    BgPhChecks checks;
    bg_ph_checks(form, &checks);
    CHECK(checks.j_skew == 1 && checks.r_symmetric == 1 && checks.output_conjugate == 1);
    /* J_ij and -J_ji are the same products in another order: a few ulps of entries of O(1) */
    CHECK(checks.j_skew_error <= 1e-14 && checks.r_symmetry_error <= 1e-14);
    CHECK(checks.r_min_eigenvalue >= 0);
}

/* (J - R) gradient + g u against the model's rates at x (model order), energy states first. */
static void check_rates(const Loaded *l, const BgPhForm *form, double t, const double *x,
                        const double *gradient)
{
    int n = bg_ph_n_states(form), m = bg_ph_n_inputs(form), ns = bg_model_n_states(l->model);
    double *rates = calloc((size_t)ns + 1, sizeof *rates);
    const double *j = bg_ph_values(form, BG_PH_J), *r = bg_ph_values(form, BG_PH_R);
    const double *g = bg_ph_values(form, BG_PH_G), *u = bg_ph_input_values(form);
    CHECK(rates && bg_model_eval_rates(l->model, t, x, rates) == BG_OK);
    for (int i = 0; rates && i < n; i++) {
        double value = 0, scale = 0;
        for (int k = 0; k < n; k++) {
            value += (j[i * n + k] - r[i * n + k]) * gradient[k];
            scale += fabs((j[i * n + k] - r[i * n + k]) * gradient[k]);
        }
        for (int k = 0; k < m; k++) {
            value += g[i * m + k] * u[k];
            scale += fabs(g[i * m + k] * u[k]);
        }
        int s = bg_model_state_index(l->model, bg_ph_state_name(form, i));
        CHECK(s >= 0);
        if (s >= 0)
            CHECK_MSG(fabs(value - rates[s]) <= 1e-12 * (scale + 1e-300),
                      "d(%s)/dt: form %.17g, model %.17g", bg_ph_state_name(form, i), value,
                      rates[s]);
    }
    free(rates);
}

static unsigned long long lcg = 12345;
static double uniform(double lo, double hi)
{
    lcg = lcg * 6364136223846793005ULL + 1442695040888963407ULL;
    return lo + (hi - lo) * (double)(lcg >> 11) / 9007199254740992.0;
}

/* Random states (model order) and the index of a named state. */
static void random_states(const Loaded *l, double *x)
{
    for (int i = 0; i < bg_model_n_states(l->model); i++) x[i] = uniform(-1.2, 1.2);
}

static int state(const Loaded *l, const char *name)
{
    int s = bg_model_state_index(l->model, name);
    CHECK_MSG(s >= 0, "no state %s", name);
    return s < 0 ? 0 : s;
}

static void test_rlc(void)
{
    const BgSetting settings[] = {{"Rs", 3.5}};
    Loaded l;
    BgPhForm *form = NULL;
    CHECK(load("tests/models/rlc.xml", settings, 1, &l) == 0);
    double x[2] = {0.3, -0.7}; /* lambda, q in file order */
    if (l.model && bg_ph_form(l.graph, l.model, 0, x, &form, l.diags) == BG_OK) {
        CHECK(bg_ph_n_states(form) == 2 && bg_ph_n_inputs(form) == 1);
        CHECK_STR(bg_ph_state_name(form, 0), "lambda");
        CHECK_STR(bg_ph_input_name(form, 0), "source");
        const double j[] = {0, -1, 1, 0}, r[] = {3.5, 0, 0, 0}, g[] = {1, 0}, d[] = {0};
        check_matrix(form, BG_PH_J, j, "J");
        check_matrix(form, BG_PH_R, r, "R");
        check_matrix(form, BG_PH_G, g, "g");
        check_matrix(form, BG_PH_C, g, "C");
        check_matrix(form, BG_PH_D, d, "D");
        check_all_passed(form);
        double L = param(&l, "L"), C = param(&l, "Cap");
        CHECK_NEAR(bg_ph_hamiltonian_value(form), 0.09 / (2 * L) + 0.49 / (2 * C), 1e-14);
        CHECK_NEAR(bg_ph_input_values(form)[0], param(&l, "V"), 0);
        char *text = bg_ph_entry(form, BG_PH_R, 0, 0, 0);
        CHECK_STR(text, "Rs");
        bg_free(text);
        const double gradient[] = {x[0] / L, x[1] / C};
        check_rates(&l, form, 0, x, gradient);
    } else {
        CHECK_MSG(0, "no form for rlc.xml");
    }
    bg_ph_free(form);
    unload(&l);
}

static void test_dcmotor(void)
{
    Loaded l;
    BgPhForm *form = NULL;
    CHECK(load("tests/models/dcmotor.xml", NULL, 0, &l) == 0);
    if (l.model && bg_ph_form(l.graph, l.model, 0, NULL, &form, l.diags) == BG_OK) {
        double K = param(&l, "K");
        CHECK_NEAR(entry(form, BG_PH_J, "lambda", "h"), -K, 0);
        CHECK_NEAR(entry(form, BG_PH_J, "h", "lambda"), K, 0);
        CHECK_NEAR(entry(form, BG_PH_R, "lambda", "lambda"), param(&l, "Ra"), 0);
        CHECK_NEAR(entry(form, BG_PH_R, "h", "h"), param(&l, "b"), 0);
        CHECK_NEAR(entry(form, BG_PH_R, "h", "lambda"), 0, 0);
        BgPhChecks checks;
        bg_ph_checks(form, &checks);
        CHECK_NEAR(checks.r_min_eigenvalue, fmin(param(&l, "Ra"), param(&l, "b")), 1e-15);
        check_all_passed(form);
    } else {
        CHECK_MSG(0, "no form for dcmotor.xml");
    }
    bg_ph_free(form);
    unload(&l);
}

/* Fig. 2 and Fig. 3 at random states and times. */
static void test_snakeboard(int basis)
{
    Loaded l;
    CHECK(load(basis == 1 ? "graphs/fig2.xml" : "graphs/fig3.xml", NULL, 0, &l) == 0);
    if (!l.model) {
        unload(&l);
        return;
    }
    double m = param(&l, "m"), r = param(&l, "r"), Jt = param(&l, "Jt"), Jw = param(&l, "Jw");
    int a1 = state(&l, "alpha1"), a2 = state(&l, "alpha2"), a3 = state(&l, "alpha3");
    int phi_index = state(&l, "phi");
    double x[16];
    for (int trial = 0; trial < 20; trial++) {
        random_states(&l, x);
        double t = uniform(0, 10), phi = x[phi_index];
        double beta = sqrt(m * r * r - Jt * sin(phi) * sin(phi));
        BgPhForm *form = NULL;
        if (bg_ph_form(l.graph, l.model, t, x, &form, l.diags) != BG_OK) {
            CHECK_MSG(0, "no form for the basis %d graph", basis);
            break;
        }
        CHECK(bg_ph_n_states(form) == 3 && bg_ph_n_inputs(form) == 2);
        CHECK(bg_ph_n_reconstructed(form) == 5);
        double gradient[3];
        const char *names[] = {"alpha1", "alpha2", "alpha3"};
        for (int i = 0; i < 3; i++) CHECK_STR(bg_ph_state_name(form, i), names[i]);
        if (basis == 1) {
            const double j[9] = {0}, g[6] = {-sin(phi) / beta, 0, 1, 0, 0, 1};
            check_matrix(form, BG_PH_J, j, "J (basis 1)");
            check_matrix(form, BG_PH_G, g, "g (basis 1)");
            gradient[0] = x[a1], gradient[1] = x[a2] / Jt, gradient[2] = x[a3] / Jw;
            CHECK_NEAR(bg_ph_hamiltonian_value(form),
                       (x[a1] * x[a1] + x[a2] * x[a2] / Jt + x[a3] * x[a3] / Jw) / 2, 1e-14);
        } else {
            double coupling = Jt * m * cos(phi) * x[a3] / (Jw * beta);
            const double j[9] = {0, coupling, 0, -coupling, 0, 0, 0, 0, 0};
            const double g[6] = {0, 0, m * r / beta, 0, 0, 1};
            check_matrix(form, BG_PH_J, j, "J (basis 2)");
            check_matrix(form, BG_PH_G, g, "g (basis 2)");
            gradient[0] = x[a1] / m, gradient[1] = x[a2] / (Jt * m), gradient[2] = x[a3] / Jw;
            CHECK_NEAR(bg_ph_hamiltonian_value(form),
                       (x[a1] * x[a1] / m + x[a2] * x[a2] / (Jt * m) + x[a3] * x[a3] / Jw) / 2,
                       1e-14);
        }
        const double zero[9] = {0};
        check_matrix(form, BG_PH_R, zero, "R");
        check_matrix(form, BG_PH_D, zero, "D");
        check_all_passed(form);
        /* u: the sources' values, A sin(w t + ph) */
        CHECK_NEAR(bg_ph_input_values(form)[0],
                   param(&l, "A1") * sin(param(&l, "w1") * t + param(&l, "ph1")), 1e-15);
        check_rates(&l, form, t, x, gradient);
        bg_ph_free(form);
    }
    unload(&l);
}

static void test_fig2(void)
{
    test_snakeboard(1);
}

static void test_fig3(void)
{
    test_snakeboard(2);
}

/* The closed loop: no inputs, the controller's springs in H, J skew; rates at random states. */
static void test_fig4(void)
{
    Loaded l;
    CHECK(load("graphs/fig4.xml", NULL, 0, &l) == 0);
    if (!l.model) {
        unload(&l);
        return;
    }
    double Jt = param(&l, "board.Jt"), Jw = param(&l, "board.Jw");
    double kt = param(&l, "controller.kt"), kw = param(&l, "controller.kw");
    const char *names[] = {"board.alpha1", "board.alpha2", "board.alpha3", "controller.xt",
                           "controller.phi_w"};
    double x[16];
    for (int trial = 0; trial < 10; trial++) {
        random_states(&l, x);
        BgPhForm *form = NULL;
        if (bg_ph_form(l.graph, l.model, 0, x, &form, l.diags) != BG_OK) {
            CHECK_MSG(0, "no form for fig4.xml");
            break;
        }
        CHECK(bg_ph_n_inputs(form) == 0 && bg_ph_n_states(form) == 5);
        double s[5];
        for (int i = 0; i < 5; i++) {
            CHECK_STR(bg_ph_state_name(form, i), names[i]);
            s[i] = x[state(&l, names[i])];
        }
        double gradient[5] = {s[0], s[1] / Jt, s[2] / Jw, kt * s[3], kw * s[4]};
        CHECK_NEAR(bg_ph_hamiltonian_value(form),
                   (s[0] * s[0] + s[1] * s[1] / Jt + s[2] * s[2] / Jw + kt * s[3] * s[3] +
                    kw * s[4] * s[4]) / 2,
                   1e-14);
        check_all_passed(form);
        check_rates(&l, form, 0, x, gradient);
        bg_ph_free(form);
    }
    unload(&l);
}

/* Sources whose bonds point into them (their values still written for power out): the outputs
 * stay power-conjugate, C = g^T, and the rates agree. x = (p, q); H = p^2/(2 m) + q^2/(2 c). */
static void test_reversed_sources(void)
{
    static const char text[] =
        "<bondgraph><parameter name='m' value='2'/><parameter name='c' value='0.5'/>"
        "<Se id='push' effort='3'/><Sf id='feed' flow='0.25'/><one id='j1'/><zero id='j0'/>"
        "<I id='mass' inertance='m' state='p'/><C id='spring' capacitance='c' state='q'/>"
        "<R id='damper' resistance='0.7'/><R id='leak' resistance='4'/>"
        "<bond id='b1' from='j1' to='push'/><bond id='b2' from='j1' to='mass'/><bond id='b3' from='j1' to='damper'/>"
        "<bond id='b4' from='j1' to='j0'/><bond id='b5' from='j0' to='spring'/><bond id='b6' from='j0' to='feed'/>"
        "<bond id='b7' from='j0' to='leak'/></bondgraph>";
    Loaded l;
    load_text(text, "reversed.xml", &l);
    BgPhForm *form = NULL;
    double x[2] = {0.8, -0.3};
    CHECK(l.model && bg_ph_form(l.graph, l.model, 0, x, &form, l.diags) == BG_OK);
    if (form) {
        check_all_passed(form);
        /* the damper in series with the mass, the leak across the spring (conductance 1/4) */
        CHECK_NEAR(entry(form, BG_PH_R, "p", "p"), 0.7, 1e-15);
        CHECK_NEAR(entry(form, BG_PH_R, "q", "q"), 0.25, 1e-15);
        CHECK_NEAR(fabs(entry(form, BG_PH_G, "p", "push")), 1, 0);
        CHECK_NEAR(fabs(entry(form, BG_PH_G, "q", "feed")), 1, 0);
        const double gradient[2] = {x[0] / 2, x[1] / 0.5};
        check_rates(&l, form, 0, x, gradient);
    }
    bg_ph_free(form);
    unload(&l);
}

/* The chain of chain.md, N = 3, in co-energies z_p = p/L, z_q = q/C (its equations there):
 * p_k' = z_q(k-1) - z_qk - R z_pk (z_q0: the source), q_k' = z_pk - z_p(k+1), and the load
 * 1/R_L on q_N: J has +-1 between neighbours, R = diag(R, 0, ..., R, 1/R_L), g = e_p1. */
static void test_chain(void)
{
    char text[8192];
    chain_text(3, text, sizeof text);
    Loaded l;
    load_text(text, "chain3.xml", &l);
    BgPhForm *form = NULL;
    CHECK(l.model && bg_ph_form(l.graph, l.model, 0, NULL, &form, l.diags) == BG_OK);
    if (form) {
        CHECK(bg_ph_n_states(form) == 6 && bg_ph_n_inputs(form) == 1);
        const char *p[] = {"p_1", "p_2", "p_3"}, *q[] = {"q_1", "q_2", "q_3"};
        double expected_j[6][6] = {{0}}, expected_r[6][6] = {{0}};
        int n = bg_ph_n_states(form), index_p[3] = {-1, -1, -1}, index_q[3] = {-1, -1, -1};
        for (int i = 0; i < n; i++)
            for (int k = 0; k < 3; k++) {
                if (strcmp(bg_ph_state_name(form, i), p[k]) == 0) index_p[k] = i;
                if (strcmp(bg_ph_state_name(form, i), q[k]) == 0) index_q[k] = i;
            }
        for (int k = 0; k < 3; k++) {
            CHECK(index_p[k] >= 0 && index_q[k] >= 0);
            if (index_p[k] < 0 || index_q[k] < 0) goto done;
        }
        for (int k = 0; k < 3; k++) {
            expected_j[index_p[k]][index_q[k]] = -1;
            expected_j[index_q[k]][index_p[k]] = 1;
            if (k > 0) {
                expected_j[index_p[k]][index_q[k - 1]] = 1;
                expected_j[index_q[k - 1]][index_p[k]] = -1;
            }
            expected_r[index_p[k]][index_p[k]] = 0.5;
        }
        expected_r[index_q[2]][index_q[2]] = 1;
        check_matrix(form, BG_PH_J, &expected_j[0][0], "J of the chain");
        check_matrix(form, BG_PH_R, &expected_r[0][0], "R of the chain");
        for (int i = 0; i < n; i++)
            CHECK_NEAR(bg_ph_values(form, BG_PH_G)[i], i == index_p[0] ? 1 : 0, 0);
        check_all_passed(form);
    }
done:
    bg_ph_free(form);
    unload(&l);
}

/* A nonlinear R stays out of R: listed with its law and its port's column (-1: its effort
 * opposes the mass's). */
static void test_nonlinear_r(void)
{
    static const char text[] =
        "<bondgraph><parameter name='m' value='2'/><Se id='push' effort='1'/><one id='j1'/>"
        "<I id='mass' inertance='m' state='p'/><R id='drag' effort='0.3*f^3'/>"
        "<bond id='b1' from='push' to='j1'/><bond id='b2' from='j1' to='mass'/>"
        "<bond id='b3' from='j1' to='drag'/></bondgraph>";
    Loaded l;
    load_text(text, "drag.xml", &l);
    BgPhForm *form = NULL;
    CHECK(l.model && bg_ph_form(l.graph, l.model, 0, NULL, &form, l.diags) == BG_OK);
    if (form) {
        const double zero[1] = {0};
        check_matrix(form, BG_PH_R, zero, "R without the nonlinear drag");
        CHECK(bg_ph_n_nonlinear(form) == 1);
        const char *attribute = NULL;
        CHECK_STR(bg_ph_nonlinear_id(form, 0), "drag");
        CHECK_STR(bg_ph_nonlinear_law(form, 0, &attribute), "0.3*f^3");
        CHECK_STR(attribute, "effort");
        char *port = bg_ph_nonlinear_port(form, 0, 0, 0);
        CHECK_STR(port, "-1");
        bg_free(port);
    }
    bg_ph_free(form);
    unload(&l);
}

/* What prevents the form is named. */
static void test_refusals(void)
{
    const struct {
        const char *file, *message;
    } cases[] = {
        {"tests/models/derivative_two_i.xml", "derivative causality"},
        {"tests/models/algebraic_ladder.xml", "drives the input of R"},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        Loaded l;
        BgPhForm *form = NULL;
        CHECK(load(cases[c].file, NULL, 0, &l) == 0);
        if (!l.model) {
            unload(&l);
            continue;
        }
        int before = bg_diags_count(l.diags);
        CHECK(bg_ph_form(l.graph, l.model, 0, NULL, &form, l.diags) != BG_OK && !form);
        int found = 0;
        for (int k = before; k < bg_diags_count(l.diags); k++) {
            const BgDiag *d = bg_diags_get(l.diags, k);
            found |= d->severity == BG_ERROR && strstr(d->message, cases[c].message) != NULL;
        }
        CHECK_MSG(found, "%s: no error saying '%s'", cases[c].file, cases[c].message);
        unload(&l);
    }
}

/* ex_same_value: equal functions written differently, and unequal ones. */
static void test_same_value(void)
{
    ExPool *pool = ex_pool_new();
    ExNode a = ex_var(pool, 0), b = ex_var(pool, 1), c = ex_var(pool, 2);
    ExNode s = ex_unary(pool, EX_SIN, c);
    CHECK(ex_same_value(pool, ex_mul(pool, a, ex_mul(pool, b, s)),
                        ex_mul(pool, ex_mul(pool, s, a), b)) == 1);
    CHECK(ex_same_value(pool, ex_mul(pool, a, ex_add(pool, b, c)),
                        ex_add(pool, ex_mul(pool, c, a), ex_mul(pool, a, b))) == 1);
    CHECK(ex_same_value(pool, ex_div(pool, ex_mul(pool, a, b), ex_mul(pool, b, c)),
                        ex_div(pool, a, c)) == 1);
    CHECK(ex_same_value(pool, ex_binary(pool, EX_POW, ex_add(pool, a, b), ex_const(pool, 2)),
                        ex_add(pool, ex_add(pool, ex_mul(pool, a, a), ex_mul(pool, b, b)),
                               ex_mul(pool, ex_const(pool, 2), ex_mul(pool, b, a)))) == 1);
    CHECK(ex_same_value(pool, ex_add(pool, a, b), a) == 0);
    CHECK(ex_same_value(pool, ex_mul(pool, a, b), ex_neg(pool, ex_mul(pool, b, a))) == 0);
    /* an identity beyond the expansion is not claimed */
    ExNode cs = ex_unary(pool, EX_COS, c);
    CHECK(ex_same_value(pool, ex_add(pool, ex_mul(pool, s, s), ex_mul(pool, cs, cs)),
                        ex_const(pool, 1)) == 0);
    ex_pool_free(pool);
}

/* bond ph ARGS on stdout and stderr, and its exit status; NULL when it cannot be run. */
static char *run_ph(const char *args, int *status)
{
    const char *bond = getenv("BG_BOND");
    if (!bond) return NULL;
    char command[1024];
    snprintf(command, sizeof command, "'%s' ph %s 2>&1", bond, args);
    FILE *pipe = popen(command, "r");
    if (!pipe) return NULL;
    size_t length = 0, capacity = 1 << 16;
    char *text = malloc(capacity);
    for (size_t got; text && (got = fread(text + length, 1, capacity - 1 - length, pipe)) > 0;) {
        length += got;
        if (length + 1 == capacity) {
            char *grown = realloc(text, capacity *= 2);
            if (!grown) free(text);
            text = grown;
        }
    }
    int raw = pclose(pipe);
    *status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
    if (text) text[length] = '\0';
    return text;
}

/* The command's three formats and its refusal. */
static void test_cli(void)
{
    char args[512];
    int status;
    snprintf(args, sizeof args, "'%s' -p Rs=2.5", th_path("tests/models/rlc.xml"));
    char *text = run_ph(args, &status);
    CHECK_MSG(text && status == 0, "bond ph rlc.xml: exit %d: %s", status, text ? text : "");
    CHECK(text && strstr(text, "[lambda, lambda] = Rs  (2.5)"));
    CHECK(text && strstr(text, "J + J^T = 0: yes, symbolically"));
    CHECK(text && strstr(text, "R >= 0: smallest eigenvalue at the point 0"));
    free(text);
    /* the paper's forms as printed, beta kept as the models name it */
    snprintf(args, sizeof args, "'%s'", th_path("graphs/fig3.xml"));
    text = run_ph(args, &status);
    CHECK(text && status == 0 && strstr(text, "  beta = sqrt(m*r^2 - Jt*sin(phi)^2)\n"));
    CHECK(text && strstr(text, "[alpha1, alpha2] = Jt*m*cos(phi)*alpha3/(Jw*beta)"));
    CHECK(text && strstr(text, "[alpha2, alpha1] = -Jt*m*cos(phi)*alpha3/(Jw*beta)"));
    CHECK(text && strstr(text, "[alpha2, torso] = m*r/beta"));
    CHECK(text && strstr(text, "[torso, alpha2] = m*r/beta"));
    free(text);
    snprintf(args, sizeof args, "'%s'", th_path("graphs/fig2.xml"));
    text = run_ph(args, &status);
    CHECK(text && status == 0 && strstr(text, "\nJ: 0\nR: 0\n"));
    CHECK(text && strstr(text, "[alpha1, torso] = -sin(phi)/beta"));
    CHECK(text && strstr(text, "d(psi)/dt = alpha2/Jt - sin(phi)*alpha1/beta"));
    free(text);
    snprintf(args, sizeof args, "'%s' --latex", th_path("graphs/fig3.xml"));
    text = run_ph(args, &status);
    CHECK(text && status == 0 && strstr(text, "\\begin{align}") && strstr(text, "\\end{align}"));
    CHECK(text && strstr(text, "J &= \\begin{pmatrix}"));
    free(text);
    snprintf(args, sizeof args, "'%s' --json --at alpha3=2 --at phi=0.4",
             th_path("graphs/fig3.xml"));
    text = run_ph(args, &status);
    CHECK(text && status == 0 && text[0] == '{');
    CHECK(text && strstr(text, "\"J\": [[{\"expr\": \"0\", \"value\": 0}"));
    CHECK(text && strstr(text, "\"J_skew\": {\"symbolic\": true"));
    /* J[alpha1][alpha2] at alpha3 = 2, phi = 0.4 */
    double m = 4, r = 0.5, Jt = 0.2, Jw = 0.05, phi = 0.4; /* graphs/fig3.xml */
    double expected = Jt * m * cos(phi) * 2 / (Jw * sqrt(m * r * r - Jt * sin(phi) * sin(phi)));
    const char *at = text ? strstr(text, "\"J\": [[") : NULL;
    at = at ? strstr(at + 8, "\"value\": ") : NULL; /* J[0][0] */
    at = at ? strstr(at + 9, "\"value\": ") : NULL; /* J[0][1] */
    CHECK_MSG(at && fabs(strtod(at + 9, NULL) - expected) <= 1e-14 * expected,
              "J[alpha1][alpha2] in the JSON: %s, expected %.17g", at ? at : "none", expected);
    free(text);
    snprintf(args, sizeof args, "'%s'", th_path("tests/models/derivative_two_i.xml"));
    text = run_ph(args, &status);
    CHECK(text && status == 1 && strstr(text, "I 'inertia_b': no port-Hamiltonian form"));
    free(text);
    text = run_ph("--latex --json x.xml", &status);
    CHECK(text && status == 2);
    free(text);
}

void suite_ph(void)
{
    test_rlc();
    test_dcmotor();
    test_fig2();
    test_fig3();
    test_fig4();
    test_reversed_sources();
    test_chain();
    test_nonlinear_r();
    test_refusals();
    test_same_value();
    test_cli();
}
