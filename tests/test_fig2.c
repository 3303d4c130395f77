/* graphs/fig2.xml, the snakeboard in the first momentum basis (Fig. 2 of the paper), against
 * the note /work/shared/design/snakeboard.md. The note's first-basis equations are coded here
 * independently of the bond graph (note_rates below) and the compiled graph must reproduce them:
 * pointwise at random states and parameters, along whole trajectories (against a classical RK4
 * integration of note_rates), in closed-form special cases, and in the energy balance
 * dH/dt = u1 y1 + u2 y2.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ---- The note's model, written from the note ----------------------------------------------- */

/* The reference state layout of this file (the model's order is looked up by name). */
enum { S_X, S_Y, S_THETA, S_PSI, S_PHI, S_A1, S_A2, S_A3, N_S };
_Static_assert((int)N_S == (int)SNAKE_N_S, "the shared snakeboard helpers take eight states");
static const char *const state_names[N_S] = {"x", "y", "theta", "psi", "phi",
                                             "alpha1", "alpha2", "alpha3"};


/* First momentum basis (Section III-B):
 *   xdot = (r cos(theta) cos(phi)/beta) a1     ydot = (r sin(theta) cos(phi)/beta) a1
 *   thetadot = (sin(phi)/beta) a1              psidot = a2/Jt - (sin(phi)/beta) a1
 *   phidot = a3/Jw
 *   a1dot = -(sin(phi)/beta) u1   a2dot = u1   a3dot = u2
 * scale[i] receives the sum of the magnitudes of the terms of rate i (for relative tolerances
 * that stay meaningful when terms cancel); may be NULL. */
static void note_rates(const SnakeBody *b, double t, const double *s, double *rate, double *scale)
{
    double phi = s[S_PHI], beta = snake_beta(b, phi), a1 = s[S_A1];
    double u1 = snake_u1(b, t), u2 = snake_u2(b, t);
    rate[S_X] = b->r * cos(s[S_THETA]) * cos(phi) / beta * a1;
    rate[S_Y] = b->r * sin(s[S_THETA]) * cos(phi) / beta * a1;
    rate[S_THETA] = sin(phi) / beta * a1;
    rate[S_PSI] = s[S_A2] / b->Jt - sin(phi) / beta * a1;
    rate[S_PHI] = s[S_A3] / b->Jw;
    rate[S_A1] = -sin(phi) / beta * u1;
    rate[S_A2] = u1;
    rate[S_A3] = u2;
    if (scale) {
        for (int i = 0; i < N_S; i++) scale[i] = fabs(rate[i]);
        scale[S_PSI] = fabs(s[S_A2] / b->Jt) + fabs(sin(phi) / beta * a1);
    }
}

/* H = (a1^2 + a2^2/Jt + a3^2/Jw)/2 */
static double note_energy(const SnakeBody *b, const double *s)
{
    return 0.5 * (s[S_A1] * s[S_A1] + s[S_A2] * s[S_A2] / b->Jt + s[S_A3] * s[S_A3] / b->Jw);
}

/* ---- Plumbing -------------------------------------------------------------------------------- */

/* xorshift64*: a fixed seed makes every run test the same 50 points */
static uint64_t rng_state = 0x9E3779B97F4A7C15u;
static double uniform(double lo, double hi)
{
    return xorshift_uniform(&rng_state, lo, hi);
}

#define CHECK_WORST(w, what, tol)                                                          \
    CHECK_MSG((w).worst <= (tol), "fig2: %s at t = %g: got %.17g, expected %.17g (|diff| %.3g " \
              "> %.3g)", what, (w).t, (w).got, (w).want, (w).worst, (double)(tol))

/* ---- 1. The graph: causality and the printed system ----------------------------------------- */

static void test_structure(BgGraph *graph, BgSystem *system)
{
    /* Hand derivation of the strokes (see graphs/fig2.xml for the orientations):
     *   b_torso  Se -> 0: the source gives the torque, the 0-junction (head) receives it: HEAD.
     *   b_alpha2 0 -> I(a2): the junction passes its one effort on; the I receives it, in
     *            integral causality: HEAD.
     *   b_mtf    MTF -> 0: the junction imposes effort on the MTF, which is this bond's tail:
     *            TAIL. Having received effort on port 2, the MTF gives effort on port 1:
     *   b_alpha1 I(a1) -> MTF: the I (tail) receives effort, integral causality: TAIL.
     *   b_wheel  Se -> I(a3): HEAD. */
    static const struct {
        const char *bond;
        BgStroke stroke;
    } strokes[] = {{"b_torso", BG_STROKE_HEAD},
                   {"b_alpha2", BG_STROKE_HEAD},
                   {"b_mtf", BG_STROKE_TAIL},
                   {"b_alpha1", BG_STROKE_TAIL},
                   {"b_wheel", BG_STROKE_HEAD}};
    int n_strokes = (int)(sizeof strokes / sizeof strokes[0]);
    CHECK(bg_graph_n_bonds(graph) == n_strokes);
    for (int i = 0; i < n_strokes; i++) {
        int bond = bg_graph_find_bond(graph, strokes[i].bond);
        CHECK_MSG(bond >= 0, "fig2: no bond %s", strokes[i].bond);
        if (bond >= 0)
            CHECK_MSG(bg_graph_bond_stroke(graph, bond) == strokes[i].stroke,
                      "fig2: bond %s stroke %d, expected %d", strokes[i].bond,
                      (int)bg_graph_bond_stroke(graph, bond), (int)strokes[i].stroke);
    }
    for (int e = 0; e < bg_graph_n_elements(graph); e++)
        CHECK_MSG(bg_graph_element_derivative(graph, e) == 0, "fig2: '%s' in derivative causality",
                  bg_graph_element_id(graph, e));
    int mtf = bg_graph_find_element(graph, "mtf"), junction = bg_graph_find_element(graph,
                                                                                    "torso_junction");
    CHECK(mtf >= 0 && junction >= 0);
    if (mtf >= 0) CHECK_STR(bg_graph_element_type(graph, mtf), "MTF");
    if (junction >= 0) CHECK_STR(bg_graph_element_type(graph, junction), "0");

    /* eight states: three momenta and the five reconstructed coordinates */
    CHECK(bg_system_n_states(system) == N_S);
    for (int i = 0; i < N_S; i++) {
        int found = 0;
        for (int k = 0; k < bg_system_n_states(system); k++) {
            const char *name = bg_system_state_name(system, k);
            if (name && strcmp(name, state_names[i]) == 0) found++;
        }
        CHECK_MSG(found == 1, "fig2: state %s appears %d times in the system", state_names[i],
                  found);
    }

    char *text = bg_system_print(system, 0);
    CHECK(text != NULL && text[0] != '\0');
    if (text) {
        /* one line "d(name)/dt = ..." per state, the one of alpha1 among them */
        for (int i = 0; i < N_S; i++) {
            char head[64];
            snprintf(head, sizeof head, "d(%s)/dt =", state_names[i]);
            int at_line_start = 0;
            for (const char *p = strstr(text, head); p; p = strstr(p + 1, head))
                if (p == text || p[-1] == '\n') at_line_start = 1;
            CHECK_MSG(at_line_start, "fig2: no line starting \"%s\" in:\n%s", head, text);
        }
    }
    bg_free(text);
    char *latex = bg_system_print(system, 1);
    CHECK(latex != NULL && latex[0] != '\0');
    bg_free(latex);
}

/* ---- 2. The file's defaults ----------------------------------------------------------------- */
/* snake_check_defaults (tests/support.h), called from the suite below. */

/* ---- 3. Rates and outputs at random points -------------------------------------------------- */

static void test_random_points(const BgSystem *system, BgDiags *diags)
{
    /* 1e-12 relative: the library and the test evaluate the same closed expressions in a
     * different order, so they differ by a few ulps of the largest term (~1e-15 relative). */
    const double rtol = 1e-12;
    Worst rate_err[N_S] = {{0}}, y1_err = {0}, y2_err = {0}, u_err = {0}, beta_err = {0},
          h_err = {0}, echo_err = {0};
    int evaluated = 0;
    for (int k = 0; k < 50; k++) {
        SnakeBody b;
        b.m = uniform(1, 10);
        b.r = uniform(0.2, 1.0);
        b.Jt = uniform(0.05, 0.95) * b.m * b.r * b.r; /* keeps m r^2 - Jt sin^2 > 0 everywhere */
        b.Jw = uniform(0.01, 0.5);
        b.A1 = uniform(-1, 1);
        b.w1 = uniform(0.1, 4);
        b.ph1 = uniform(-M_PI, M_PI);
        b.A2 = uniform(-1, 1);
        b.w2 = uniform(0.1, 4);
        b.ph2 = uniform(-M_PI, M_PI);
        double s[N_S];
        s[S_X] = uniform(-5, 5);
        s[S_Y] = uniform(-5, 5);
        s[S_THETA] = uniform(-M_PI, M_PI);
        s[S_PSI] = uniform(-M_PI, M_PI);
        s[S_PHI] = uniform(-1.55, 1.55); /* |phi| < pi/2 */
        s[S_A1] = uniform(-2, 2);
        s[S_A2] = uniform(-2, 2);
        s[S_A3] = uniform(-2, 2);
        double t = uniform(0, 20);

        BgModel *model = snake_compile("fig2", system, &b, NULL, 0, NULL, 0, diags);
        if (!model) continue;
        int index[N_S];
        SnakeColumns col;
        int n = bg_model_n_states(model);
        int nc = bg_model_n_columns(model);
        if (n != N_S || !snake_find_states("fig2", state_names, model, index) ||
            !snake_find_columns("fig2", state_names, model, &col)) {
            CHECK_MSG(0, "fig2: model has %d states, expected %d", n, N_S);
            bg_model_free(model);
            break;
        }
        double y[N_S], ydot[N_S], *row = malloc((size_t)nc * sizeof *row);
        for (int i = 0; i < N_S; i++) y[index[i]] = s[i];
        BgStatus status = bg_model_eval_rates(model, t, y, ydot);
        CHECK_MSG(status == BG_OK, "fig2: eval_rates: %s", bg_status_message(status));
        status = bg_model_eval_row(model, t, y, row);
        CHECK_MSG(status == BG_OK, "fig2: eval_row: %s", bg_status_message(status));

        double want[N_S], scale[N_S];
        note_rates(&b, t, s, want, scale);
        for (int i = 0; i < N_S; i++) {
            /* relative error, measured against the size of the terms */
            double denom = fmax(scale[i], DBL_MIN);
            worst_add(&rate_err[i], t, ydot[index[i]] / denom, want[i] / denom);
        }
        double beta = snake_beta(&b, s[S_PHI]);
        double y1 = s[S_A2] / b.Jt - sin(s[S_PHI]) / beta * s[S_A1];
        double y1_scale = fabs(s[S_A2] / b.Jt) + fabs(sin(s[S_PHI]) / beta * s[S_A1]);
        double y2 = s[S_A3] / b.Jw;
        worst_add(&y1_err, t, row[col.y1] / y1_scale, y1 / y1_scale);
        worst_add(&y2_err, t, row[col.y2] / fmax(fabs(y2), DBL_MIN), y2 / fmax(fabs(y2), DBL_MIN));
        worst_add(&u_err, t, row[col.u1], snake_u1(&b, t)); /* |u| <= 1: absolute = relative */
        worst_add(&u_err, t, row[col.u2], snake_u2(&b, t));
        worst_add(&beta_err, t, row[col.beta] / beta, 1.0);
        double H = note_energy(&b, s);
        worst_add(&h_err, t, row[col.H] / H, 1.0);
        /* the row repeats t and the states it was given */
        worst_add(&echo_err, t, row[col.t], t);
        for (int i = 0; i < N_S; i++) worst_add(&echo_err, t, row[col.state[i]], s[i]);
        free(row);
        bg_model_free(model);
        evaluated++;
    }
    CHECK(evaluated == 50);
    for (int i = 0; i < N_S; i++) {
        char what[64];
        snprintf(what, sizeof what, "d(%s)/dt (relative)", state_names[i]);
        CHECK_WORST(rate_err[i], what, rtol);
    }
    CHECK_WORST(y1_err, "y1 = psi dot (relative)", rtol);
    CHECK_WORST(y2_err, "y2 = phi dot (relative)", rtol);
    CHECK_WORST(u_err, "u1, u2", rtol);
    CHECK_WORST(beta_err, "beta (relative)", rtol);
    CHECK_WORST(h_err, "H (relative)", rtol);
    CHECK_WORST(echo_err, "t and states in the row", 0.0);
}

/* ---- 4. Simulations --------------------------------------------------------------------------- */

/* Checks every row's outputs, inputs and H against the note's formulas evaluated at that
 * row's own t and states. */
static void check_row_algebra(const SnakeBody *b, const Rows *rows, const SnakeColumns *col,
                              const char *run)
{
    Worst y1_err = {0}, y2_err = {0}, h_err = {0}, u_err = {0};
    for (int i = 0; i < rows->n_rows; i++) {
        double s[N_S], t = rows_cell(rows, i, col->t);
        for (int k = 0; k < N_S; k++) s[k] = rows_cell(rows, i, col->state[k]);
        double beta = snake_beta(b, s[S_PHI]);
        double y1 = s[S_A2] / b->Jt - sin(s[S_PHI]) / beta * s[S_A1];
        double y1_scale = fmax(fabs(s[S_A2] / b->Jt) + fabs(sin(s[S_PHI]) / beta * s[S_A1]), 1);
        worst_add(&y1_err, t, rows_cell(rows, i, col->y1) / y1_scale, y1 / y1_scale);
        worst_add(&y2_err, t, rows_cell(rows, i, col->y2), s[S_A3] / b->Jw);
        worst_add(&h_err, t, rows_cell(rows, i, col->H), note_energy(b, s));
        worst_add(&u_err, t, rows_cell(rows, i, col->u1), snake_u1(b, t));
        worst_add(&u_err, t, rows_cell(rows, i, col->u2), snake_u2(b, t));
    }
    /* same-row algebra on O(1) numbers: rounding only */
    char what[128];
    snprintf(what, sizeof what, "%s: y1 column vs note", run);
    CHECK_WORST(y1_err, what, 1e-12);
    snprintf(what, sizeof what, "%s: y2 column vs note", run);
    CHECK_WORST(y2_err, what, 1e-12);
    snprintf(what, sizeof what, "%s: H column vs note", run);
    CHECK_WORST(h_err, what, 1e-12);
    snprintf(what, sizeof what, "%s: u columns vs note", run);
    CHECK_WORST(u_err, what, 1e-12);
}

/* No input: the note says the alphas are constants of the motion ("no internal dynamics"), so
 * phi = phi0 + (a3/Jw) t. The initial values come through the a*_0, *0 parameters. */
static void test_free_motion(const BgSystem *system, BgDiags *diags)
{
    SnakeBody b = {.m = 4, .r = 0.5, .Jt = 0.2, .Jw = 0.05, .A1 = 0, .w1 = 1, .ph1 = 0.3,
                   .A2 = 0, .w2 = 1.5, .ph2 = -0.2};
    /* phi runs from -0.6 to -0.6 + 0.08*20 = 1.0: inside |phi| < pi/2 for the whole run */
    const double init[N_S] = {[S_X] = 1,    [S_Y] = -2,   [S_THETA] = 0.4, [S_PSI] = 0.1,
                              [S_PHI] = -0.6, [S_A1] = 0.7, [S_A2] = -0.3,  [S_A3] = 0.004};
    const BgSetting extra[] = {{"x0", init[S_X]},       {"y0", init[S_Y]},
                               {"theta0", init[S_THETA]}, {"psi0", init[S_PSI]},
                               {"phi0", init[S_PHI]},   {"a1_0", init[S_A1]},
                               {"a2_0", init[S_A2]},    {"a3_0", init[S_A3]}};
    BgModel *model = snake_compile("fig2", system, &b, extra, 8, NULL, 0, diags);
    SnakeColumns col;
    Rows rows = {0};
    if (model && snake_find_columns("fig2", state_names, model, &col) &&
        snake_simulate("fig2", model, 20.0, 0.01, &rows, diags) == BG_OK) {
        Worst alpha_err = {0}, phi_err = {0}, start_err = {0};
        for (int i = 0; i < rows.n_rows; i++) {
            double t = rows_cell(&rows, i, col.t);
            for (int k = S_A1; k <= S_A3; k++)
                worst_add(&alpha_err, t, rows_cell(&rows, i, col.state[k]), init[k]);
            worst_add(&phi_err, t, rows_cell(&rows, i, col.state[S_PHI]),
                      init[S_PHI] + init[S_A3] / b.Jw * t);
        }
        for (int k = 0; k < N_S; k++)
            worst_add(&start_err, 0, rows_cell(&rows, 0, col.state[k]), init[k]);
        /* the alphas' rates are 0*(...) exactly: nothing but rounding can move them */
        CHECK_WORST(alpha_err, "free motion: alphas constant", 1e-10);
        CHECK_WORST(phi_err, "free motion: phi linear", 1e-6);
        CHECK_WORST(start_err, "free motion: first row = initial values", 1e-15);
        check_row_algebra(&b, &rows, &col, "free motion");
        /* and H, a function of the alphas only, with them */
        Worst h_err = {0};
        for (int i = 0; i < rows.n_rows; i++)
            worst_add(&h_err, rows_cell(&rows, i, col.t), rows_cell(&rows, i, col.H),
                      note_energy(&b, init));
        CHECK_WORST(h_err, "free motion: H constant", 1e-10);
    }
    free(rows.data);
    bg_model_free(model);
}

/* No input and no wheel momentum: phi stays phi0, so theta turns at the constant rate
 * W = (sin(phi0)/beta0) a1 and the board runs at the constant speed V = r cos(phi0) a1/beta0
 * along a circle: with theta = theta0 + W t,
 *     x = x0 + (V/W)(sin(theta) - sin(theta0)),   y = y0 - (V/W)(cos(theta) - cos(theta0)),
 *     psi = psi0 + (a2/Jt - W) t.
 * The initial values come in through bg_model_compile's inits this time (by state name). */
static void test_circle(const BgSystem *system, BgDiags *diags)
{
    SnakeBody b = {.m = 4, .r = 0.5, .Jt = 0.2, .Jw = 0.05, .A1 = 0, .w1 = 1, .ph1 = 0,
                   .A2 = 0, .w2 = 1, .ph2 = 0};
    const double x_init = 0.5, y_init = 0.25, theta0 = -0.3, psi0 = 0.2, phi0 = 0.5, a1 = 0.7,
                 a2 = 0.15;
    const BgSetting inits[] = {{"x", x_init},     {"y", y_init},      {"theta", theta0}, {"psi", psi0},
                               {"phi", phi0}, {"alpha1", a1}, {"alpha2", a2},    {"alpha3", 0}};
    BgModel *model = snake_compile("fig2", system, &b, NULL, 0, inits, 8, diags);
    SnakeColumns col;
    Rows rows = {0};
    int index[N_S];
    if (model && snake_find_states("fig2", state_names, model, index)) {
        const double *initial = bg_model_initial_state(model);
        const double want[N_S] = {[S_X] = x_init,     [S_Y] = y_init,   [S_THETA] = theta0,
                                  [S_PSI] = psi0, [S_PHI] = phi0, [S_A1] = a1,
                                  [S_A2] = a2,    [S_A3] = 0};
        for (int k = 0; initial && k < N_S; k++) CHECK_NEAR(initial[index[k]], want[k], 0.0);
    }
    if (model && snake_find_columns("fig2", state_names, model, &col) &&
        snake_simulate("fig2", model, 20.0, 0.01, &rows, diags) == BG_OK) {
        double beta0 = snake_beta(&b, phi0), W = sin(phi0) / beta0 * a1,
               V = b.r * cos(phi0) * a1 / beta0;
        Worst x_err = {0}, y_err = {0}, th_err = {0}, psi_err = {0};
        for (int i = 0; i < rows.n_rows; i++) {
            double t = rows_cell(&rows, i, col.t), theta = theta0 + W * t;
            worst_add(&th_err, t, rows_cell(&rows, i, col.state[S_THETA]), theta);
            worst_add(&x_err, t, rows_cell(&rows, i, col.state[S_X]),
                      x_init + V / W * (sin(theta) - sin(theta0)));
            worst_add(&y_err, t, rows_cell(&rows, i, col.state[S_Y]),
                      y_init - V / W * (cos(theta) - cos(theta0)));
            worst_add(&psi_err, t, rows_cell(&rows, i, col.state[S_PSI]),
                      psi0 + (a2 / b.Jt - W) * t);
        }
        CHECK_WORST(th_err, "circle: theta", 1e-6);
        CHECK_WORST(x_err, "circle: x", 1e-6);
        CHECK_WORST(y_err, "circle: y", 1e-6);
        CHECK_WORST(psi_err, "circle: psi", 1e-6);
        /* the run went round more than once: theta advanced by W*20 = 6.9 rad */
        CHECK(W * 20 > 2 * M_PI);
    }
    free(rows.data);
    bg_model_free(model);
}

/* Driven by both inputs. The trajectory is compared with RK4 on the note's equations; the
 * momenta alpha2, alpha3 and the wheel angle phi also with their closed forms (their rates do
 * not depend on the other states); and the energy balance H(T) - H(0) = integral of
 * u1 y1 + u2 y2, integrated by Simpson's rule over the delivered rows. */
static void test_driven(const BgSystem *system, BgDiags *diags)
{
    /* the file's inputs; phi0 centres phi = phi0 + (A2/(w2^2 Jw))(1 - cos(w2 t)) on zero, so
     * |phi| <= 0.178 */
    SnakeBody b = {.m = 4, .r = 0.5, .Jt = 0.2, .Jw = 0.05, .A1 = 0.2, .w1 = 1, .ph1 = M_PI / 2,
                   .A2 = 0.02, .w2 = 1.5, .ph2 = M_PI / 2};
    const double init[N_S] = {[S_X] = 0,      [S_Y] = 0,    [S_THETA] = 0.3, [S_PSI] = 0,
                              [S_PHI] = -0.178, [S_A1] = 0.3, [S_A2] = 0.05,  [S_A3] = 0};
    const BgSetting extra[] = {{"x0", init[S_X]},       {"y0", init[S_Y]},
                               {"theta0", init[S_THETA]}, {"psi0", init[S_PSI]},
                               {"phi0", init[S_PHI]},   {"a1_0", init[S_A1]},
                               {"a2_0", init[S_A2]},    {"a3_0", init[S_A3]}};
    const double T = 20, dt = 0.005;
    BgModel *model = snake_compile("fig2", system, &b, extra, 8, NULL, 0, diags);
    SnakeColumns col;
    Rows rows = {0};
    if (model && snake_find_columns("fig2", state_names, model, &col) &&
        snake_simulate("fig2", model, T, dt, &rows, diags) == BG_OK) {
        /* RK4 with h = 1e-3 (5 steps per row): its global error, O(h^4) with rates of
         * frequency <= ~2 rad/s, is ~1e-10 here, negligible against the 1e-6 budget. */
        const int substeps = 5;
        const double h = dt / substeps;
        double s[N_S];
        memcpy(s, init, sizeof s);
        Worst traj[N_S] = {{0}}, closed_err = {0}, time_err = {0};
        for (int i = 0; i < rows.n_rows; i++) {
            double t = i * dt;
            worst_add(&time_err, t, rows_cell(&rows, i, col.t), t);
            for (int k = 0; k < N_S; k++)
                worst_add(&traj[k], t, rows_cell(&rows, i, col.state[k]), s[k]);
            /* alpha2 = a2_0 + (A1/w1)(cos(ph1) - cos(w1 t + ph1)), likewise alpha3, and
             * phi = phi0 + int alpha3/Jw */
            double a2 = init[S_A2] + b.A1 / b.w1 * (cos(b.ph1) - cos(b.w1 * t + b.ph1));
            double a3 = init[S_A3] + b.A2 / b.w2 * (cos(b.ph2) - cos(b.w2 * t + b.ph2));
            double phi = init[S_PHI] +
                         (init[S_A3] + b.A2 / b.w2 * cos(b.ph2)) / b.Jw * t -
                         b.A2 / (b.w2 * b.w2 * b.Jw) * (sin(b.w2 * t + b.ph2) - sin(b.ph2));
            worst_add(&closed_err, t, rows_cell(&rows, i, col.state[S_A2]), a2);
            worst_add(&closed_err, t, rows_cell(&rows, i, col.state[S_A3]), a3);
            worst_add(&closed_err, t, rows_cell(&rows, i, col.state[S_PHI]), phi);
            for (int k = 0; k < substeps; k++) snake_rk4_step(note_rates, &b, t + k * h, h, s);
        }
        /* rows at the output times, so that Simpson's rule below sees a uniform grid */
        CHECK_WORST(time_err, "driven: output times", 1e-9);
        for (int k = 0; k < N_S; k++) {
            char what[64];
            snprintf(what, sizeof what, "driven: %s vs RK4 of the note", state_names[k]);
            CHECK_WORST(traj[k], what, 1e-6);
        }
        CHECK_WORST(closed_err, "driven: alpha2, alpha3, phi closed forms", 1e-6);
        check_row_algebra(&b, &rows, &col, "driven");

        /* The board did move and alpha1 did change: the MTF path is exercised. */
        int last = rows.n_rows - 1;
        CHECK(fabs(rows_cell(&rows, last, col.state[S_A1]) - init[S_A1]) > 1e-3);
        CHECK(fabs(rows_cell(&rows, last, col.state[S_X])) > 0.5);

        /* Energy balance from the program's own columns: Simpson's rule over the rows
         * (n = 4000 intervals, even). Its error, T h^4 max|P''''|/180, is about 5e-12 for this
         * run (measured against a reference solution with 20x finer steps); the solver's error
         * in H and in the outputs, ~1e-9 each, integrated over 20 s, stays below 2e-8 (the
         * whole balance measured 1.1e-9 with SUNDIALS 6.4). The tolerance 1e-7 leaves room for
         * other solver versions and is still 1e6 below the energy exchanged (|dH| ~ 0.12). */
        CHECK(last % 2 == 0);
        double work = 0;
        for (int i = 0; i <= last; i++) {
            double power = rows_cell(&rows, i, col.u1) * rows_cell(&rows, i, col.y1) +
                           rows_cell(&rows, i, col.u2) * rows_cell(&rows, i, col.y2);
            work += (i == 0 || i == last ? 1 : i % 2 ? 4 : 2) * power;
        }
        work *= dt / 3;
        double gain = rows_cell(&rows, last, col.H) - rows_cell(&rows, 0, col.H);
        CHECK_MSG(fabs(gain) > 0.05, "driven: H changed by %g only", gain);
        CHECK_MSG(fabs(gain - work) <= 1e-7,
                  "driven: H(T) - H(0) = %.12g but the port work is %.12g (|diff| %.3g)", gain,
                  work, fabs(gain - work));
    }
    free(rows.data);
    bg_model_free(model);
}

void suite_fig2(void); /* called by tests/run.c */
void suite_fig2(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = NULL;
    BgSystem *system = snake_load("fig2", "graphs/fig2.xml", &graph, diags);
    if (system) {
        test_structure(graph, system);
        snake_check_defaults("fig2", system, diags);
        test_random_points(system, diags);
        test_free_motion(system, diags);
        test_circle(system, diags);
        test_driven(system, diags);
    }
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}
