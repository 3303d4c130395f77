/* graphs/fig3.xml, the snakeboard in the second momentum basis (Fig. 3 of the paper), against
 * the note /work/shared/design/snakeboard.md. The note's second-basis equations and its basis
 * change are coded here independently of the bond graph (note_rates, note_initial below); the
 * compiled graph must reproduce them pointwise at random states and parameters, along a driven
 * trajectory (against a classical RK4 integration of note_rates), and in a closed-form free
 * motion with internal dynamics. The comparison with graphs/fig2.xml, the unreduced constrained
 * system, the energy balance and eq. (8) are in tests/test_snakeboard.c.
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

/* The reference state layout, which is also the order the file must give (CSV columns). */
enum { S_A1, S_A2, S_A3, S_X, S_Y, S_THETA, S_PSI, S_PHI, N_S };
_Static_assert((int)N_S == (int)SNAKE_N_S, "the shared snakeboard helpers take eight states");
static const char *const state_names[N_S] = {"alpha1", "alpha2", "alpha3", "x",
                                             "y",      "theta",  "psi",    "phi"};


/* Second momentum basis (Section III-C), w = a1 - (sin(phi)/beta) a2:
 *   xdot = cos(phi) cos(theta) w/m   ydot = cos(phi) sin(theta) w/m   thetadot = sin(phi) w/(m r)
 *   psidot = r a2/(beta Jt)          phidot = a3/Jw
 *   a1dot = cos(phi) a2 a3/(Jw beta)
 *   a2dot = -Jt cos(phi) a1 a3/(Jw beta) + (m r/beta) u1
 *   a3dot = u2
 * scale[i] receives the sum of the magnitudes of the terms of rate i (relative tolerances that
 * stay meaningful when terms cancel); may be NULL. */
static void note_rates(const SnakeBody *b, double t, const double *s, double *rate, double *scale)
{
    double phi = s[S_PHI], beta = snake_beta(b, phi), c = cos(phi), sn = sin(phi);
    double a1 = s[S_A1], a2 = s[S_A2], a3 = s[S_A3];
    double u1 = snake_u1(b, t), u2 = snake_u2(b, t);
    double w = a1 - sn / beta * a2;
    rate[S_X] = c * cos(s[S_THETA]) * w / b->m;
    rate[S_Y] = c * sin(s[S_THETA]) * w / b->m;
    rate[S_THETA] = sn * w / (b->m * b->r);
    rate[S_PSI] = b->r * a2 / (beta * b->Jt);
    rate[S_PHI] = a3 / b->Jw;
    rate[S_A1] = c * a2 * a3 / (b->Jw * beta);
    rate[S_A2] = -b->Jt * c * a1 * a3 / (b->Jw * beta) + b->m * b->r / beta * u1;
    rate[S_A3] = u2;
    if (scale) {
        double wscale = fabs(a1) + fabs(sn / beta * a2);
        for (int i = 0; i < N_S; i++) scale[i] = fabs(rate[i]);
        scale[S_X] = fabs(c * cos(s[S_THETA])) * wscale / b->m;
        scale[S_Y] = fabs(c * sin(s[S_THETA])) * wscale / b->m;
        scale[S_THETA] = fabs(sn) * wscale / (b->m * b->r);
        scale[S_A2] = fabs(b->Jt * c * a1 * a3 / (b->Jw * beta)) + fabs(b->m * b->r / beta * u1);
    }
}

/* H = a1^2/(2m) + a2^2/(2 Jt m) + a3^2/(2 Jw) */
static double note_energy(const SnakeBody *b, const double *s)
{
    return 0.5 * (s[S_A1] * s[S_A1] / b->m + s[S_A2] * s[S_A2] / (b->Jt * b->m) +
                  s[S_A3] * s[S_A3] / b->Jw);
}

/* The note's basis change at phi: alpha(2) = [[beta/r, sin/r, 0], [-Jt sin/r, beta/r, 0],
 * [0, 0, 1]] alpha(1). */
static void note_basis_change(const SnakeBody *b, double phi, const double first[3],
                              double second[3])
{
    double beta = snake_beta(b, phi), sn = sin(phi);
    second[0] = (beta * first[0] + sn * first[1]) / b->r;
    second[1] = (-b->Jt * sn * first[0] + beta * first[1]) / b->r;
    second[2] = first[2];
}

/* ---- Plumbing -------------------------------------------------------------------------------- */

/* xorshift64*, fixed seed: every run tests the same points */
static uint64_t rng_state = 0x2545F4914F6CDD1Du;
static double uniform(double lo, double hi)
{
    return xorshift_uniform(&rng_state, lo, hi);
}

#define CHECK_WORST(w, what, tol)                                                           \
    CHECK_MSG((w).worst <= (tol), "fig3: %s at t = %g: got %.17g, expected %.17g (|diff| %.3g " \
              "> %.3g)", what, (w).t, (w).got, (w).want, (w).worst, (double)(tol))

/* The line of `text` that starts with `head`, copied into line (empty if there is none). */
static void find_line(const char *text, const char *head, char *line, size_t size)
{
    line[0] = '\0';
    size_t n_head = strlen(head);
    for (const char *p = text; p && *p; p = strchr(p, '\n') ? strchr(p, '\n') + 1 : NULL) {
        if (strncmp(p, head, n_head) != 0) continue;
        const char *end = strchr(p, '\n');
        size_t len = end ? (size_t)(end - p) : strlen(p);
        if (len >= size) len = size - 1;
        memcpy(line, p, len);
        line[len] = '\0';
        return;
    }
}

/* ---- 1. The graph: causality, state order and the printed system ----------------------------- */

static void test_structure(BgGraph *graph, const BgSystem *system)
{
    /* Hand derivation of the strokes (see graphs/fig3.xml for the orientations):
     *   b_torso   Se -> 1(torso): the source gives the torque; the junction (head) receives it.
     *   b_wheel   Se -> I(a3): HEAD, and I(a3) is in integral causality.
     *   b_alpha2  1(a2) -> I(a2): the I prefers integral causality, receives effort: HEAD. It
     *             then gives the flow that sets the common flow of 1(a2), which imposes flow on
     *             its two other bonds, so it receives their efforts:
     *   b_mtf_in  1(a2) -> MTF: the junction (tail) receives effort: TAIL. The MTF, given the
     *             flow at port 1, gives the flow at port 2 (f2 = n f1) and so receives effort
     *             there:
     *   b_mtf     MTF -> 1(torso): the MTF (tail) receives effort: TAIL. 1(torso) then has
     *             its flow from the MTF and effort from the source: consistent.
     *   b_mgy     1(a2) -> MGY: TAIL. Given flow at port 1, the gyrator gives effort at port 2
     *             (e2 = r f1):
     *   b_alpha1  MGY -> I(a1): the I (head) receives effort, integral causality: HEAD. */
    static const struct {
        const char *bond;
        BgStroke stroke;
    } strokes[] = {{"b_torso", BG_STROKE_HEAD},  {"b_wheel", BG_STROKE_HEAD},
                   {"b_alpha2", BG_STROKE_HEAD}, {"b_mtf_in", BG_STROKE_TAIL},
                   {"b_mtf", BG_STROKE_TAIL},    {"b_mgy", BG_STROKE_TAIL},
                   {"b_alpha1", BG_STROKE_HEAD}};
    int n_strokes = (int)(sizeof strokes / sizeof strokes[0]);
    CHECK(bg_graph_n_bonds(graph) == n_strokes);
    for (int i = 0; i < n_strokes; i++) {
        int bond = bg_graph_find_bond(graph, strokes[i].bond);
        CHECK_MSG(bond >= 0, "fig3: no bond %s", strokes[i].bond);
        if (bond >= 0)
            CHECK_MSG(bg_graph_bond_stroke(graph, bond) == strokes[i].stroke,
                      "fig3: bond %s stroke %d, expected %d", strokes[i].bond,
                      (int)bg_graph_bond_stroke(graph, bond), (int)strokes[i].stroke);
    }
    for (int e = 0; e < bg_graph_n_elements(graph); e++)
        CHECK_MSG(bg_graph_element_derivative(graph, e) == 0, "fig3: '%s' in derivative causality",
                  bg_graph_element_id(graph, e));
    static const struct {
        const char *id, *type;
    } types[] = {{"torso", "Se"},          {"wheels", "Se"},          {"mtf", "MTF"},
                 {"mgy", "MGY"},           {"torso_junction", "1"},   {"alpha2_junction", "1"},
                 {"I_board", "I"},         {"I_torso", "I"},          {"I_wheels", "I"}};
    int n_types = (int)(sizeof types / sizeof types[0]);
    CHECK(bg_graph_n_elements(graph) == n_types);
    for (int i = 0; i < n_types; i++) {
        int e = bg_graph_find_element(graph, types[i].id);
        CHECK_MSG(e >= 0, "fig3: no element %s", types[i].id);
        if (e >= 0) CHECK_STR(bg_graph_element_type(graph, e), types[i].type);
    }

    /* eight states, in the order of the shared interface (the CSV columns after t) */
    CHECK(bg_system_n_states(system) == N_S);
    for (int i = 0; i < N_S && i < bg_system_n_states(system); i++)
        CHECK_STR(bg_system_state_name(system, i), state_names[i]);

    /* `bond equations` prints the momentum equations of snakeboard.md's second basis, common
     * factors cancelled: alpha1' = cos(phi) alpha2 alpha3/(Jw beta), alpha2' = -Jt cos(phi)
     * alpha1 alpha3/(Jw beta) + (m r/beta) u1 (the modulation by phi and by the state alpha3
     * visible). */
    char *text = bg_system_print(system, 0);
    CHECK(text != NULL && text[0] != '\0');
    if (text) {
        char line[512];
        find_line(text, "d(alpha1)/dt =", line, sizeof line);
        CHECK_STR(line, "d(alpha1)/dt = cos(phi)*alpha3*alpha2/(Jw*beta)");
        find_line(text, "d(alpha2)/dt =", line, sizeof line);
        CHECK_STR(line, "d(alpha2)/dt = m*r*u1/beta - Jt*cos(phi)*alpha3*alpha1/(Jw*beta)");
        find_line(text, "d(alpha3)/dt =", line, sizeof line);
        CHECK_STR(line, "d(alpha3)/dt = u2");
        for (int i = S_X; i < N_S; i++) {
            char head[64];
            snprintf(head, sizeof head, "d(%s)/dt =", state_names[i]);
            find_line(text, head, line, sizeof line);
            CHECK_MSG(line[0] != '\0', "fig3: no line \"%s\" in:\n%s", head, text);
        }
        find_line(text, "y1 =", line, sizeof line);
        CHECK_MSG(line[0] != '\0', "fig3: no output y1 in:\n%s", text);
        find_line(text, "y2 =", line, sizeof line);
        CHECK_STR(line, "y2 = alpha3/Jw");
    }
    bg_free(text);
    char *latex = bg_system_print(system, 1);
    CHECK(latex != NULL && latex[0] != '\0');
    bg_free(latex);
}

/* ---- 2. The file's defaults and the CSV columns ---------------------------------------------- */
/* snake_check_defaults (tests/support.h), called from the suite below. */

/* ---- 3. Initial momenta: the basis change in the init expressions ---------------------------- */

static void test_initial_values(const BgSystem *system, BgDiags *diags)
{
    /* 1e-14 absolute on O(1) momenta: the file and the test compute the same few products */
    Worst err = {0};
    for (int k = 0; k < 20; k++) {
        SnakeBody b = {.m = uniform(1, 10), .r = uniform(0.2, 1), .Jw = uniform(0.01, 0.5),
                   .A1 = 0, .w1 = 1, .ph1 = 0, .A2 = 0, .w2 = 1, .ph2 = 0};
        b.Jt = uniform(0.05, 0.95) * b.m * b.r * b.r;
        double first[3] = {uniform(-2, 2), uniform(-2, 2), uniform(-2, 2)};
        double pose[5] = {uniform(-5, 5), uniform(-5, 5), uniform(-M_PI, M_PI),
                          uniform(-M_PI, M_PI), uniform(-1.5, 1.5)};
        const BgSetting extra[] = {{"x0", pose[0]},   {"y0", pose[1]},      {"theta0", pose[2]},
                                   {"psi0", pose[3]}, {"phi0", pose[4]},    {"a1_0", first[0]},
                                   {"a2_0", first[1]}, {"a3_0", first[2]}};
        BgModel *model = snake_compile("fig3", system, &b, extra, 8, NULL, 0, diags);
        int index[N_S];
        if (!model || !snake_find_states("fig3", state_names, model, index)) {
            bg_model_free(model);
            break;
        }
        const double *start = bg_model_initial_state(model);
        double second[3];
        note_basis_change(&b, pose[4], first, second);
        for (int i = 0; i < 3; i++) worst_add(&err, k, start[index[S_A1 + i]], second[i]);
        for (int i = 0; i < 5; i++) worst_add(&err, k, start[index[S_X + i]], pose[i]);
        bg_model_free(model);
    }
    CHECK_WORST(err, "initial state vs the note's basis change (k in place of t)", 1e-14);
}

/* ---- 4. Rates and outputs at random points -------------------------------------------------- */

static void test_random_points(const BgSystem *system, BgDiags *diags)
{
    /* 1e-12 relative to the size of the terms: the library and the test evaluate the same
     * closed expressions in a different order (a few ulps, ~1e-15 relative) */
    const double rtol = 1e-12;
    Worst rate_err[N_S] = {{0}}, y1_err = {0}, y2_err = {0}, u_err = {0}, beta_err = {0},
          h_err = {0};
    int evaluated = 0;
    for (int k = 0; k < 50; k++) {
        SnakeBody b;
        b.m = uniform(1, 10);
        b.r = uniform(0.2, 1.0);
        b.Jt = uniform(0.05, 0.95) * b.m * b.r * b.r; /* keeps m r^2 - Jt sin^2 > 0 */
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

        BgModel *model = snake_compile("fig3", system, &b, NULL, 0, NULL, 0, diags);
        if (!model) continue;
        int index[N_S];
        SnakeColumns col;
        if (bg_model_n_states(model) != N_S ||
            !snake_find_states("fig3", state_names, model, index) ||
            !snake_find_columns("fig3", state_names, model, &col)) {
            CHECK_MSG(0, "fig3: model has %d states, expected %d", bg_model_n_states(model), N_S);
            bg_model_free(model);
            break;
        }
        int nc = bg_model_n_columns(model);
        double y[N_S], ydot[N_S], *row = malloc((size_t)nc * sizeof *row);
        for (int i = 0; i < N_S; i++) y[index[i]] = s[i];
        BgStatus status = bg_model_eval_rates(model, t, y, ydot);
        CHECK_MSG(status == BG_OK, "fig3: eval_rates: %s", bg_status_message(status));
        status = bg_model_eval_row(model, t, y, row);
        CHECK_MSG(status == BG_OK, "fig3: eval_row: %s", bg_status_message(status));

        double want[N_S], scale[N_S];
        note_rates(&b, t, s, want, scale);
        for (int i = 0; i < N_S; i++) {
            double denom = fmax(scale[i], DBL_MIN);
            worst_add(&rate_err[i], t, ydot[index[i]] / denom, want[i] / denom);
        }
        double beta = snake_beta(&b, s[S_PHI]);
        double y1 = b.r * s[S_A2] / (beta * b.Jt), y2 = s[S_A3] / b.Jw;
        worst_add(&y1_err, t, row[col.y1] / fmax(fabs(y1), DBL_MIN), y1 / fmax(fabs(y1), DBL_MIN));
        worst_add(&y2_err, t, row[col.y2] / fmax(fabs(y2), DBL_MIN), y2 / fmax(fabs(y2), DBL_MIN));
        worst_add(&u_err, t, row[col.u1], snake_u1(&b, t)); /* |u| <= 1: absolute = relative */
        worst_add(&u_err, t, row[col.u2], snake_u2(&b, t));
        worst_add(&beta_err, t, row[col.beta] / beta, 1.0);
        worst_add(&h_err, t, row[col.H] / note_energy(&b, s), 1.0);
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
}

/* ---- 5. Simulations --------------------------------------------------------------------------- */

/* Free motion with wheel momentum: the internal dynamics of Fig. 3 (the MGY's C-I path). With
 * u = 0, a3 is constant and phi = phi0 + (a3/Jw) t. Writing a1, a2 as functions of phi
 * (d/dt = (a3/Jw) d/dphi), the note's equations become
 *     d(a1)/dphi = cos(phi) a2/beta,   d(a2)/dphi = -Jt cos(phi) a1/beta,
 * solved, for constants c1, c2, by a1 = (beta c1 + sin(phi) c2)/r, a2 = (-Jt sin(phi) c1 +
 * beta c2)/r: with beta' = -Jt sin cos/beta, d(a1)/dphi = (-Jt sin cos c1/beta + cos c2)/r =
 * cos(phi) a2/beta, and d(a2)/dphi = (-Jt cos c1 - Jt sin cos c2/beta)/r = -Jt cos(phi) a1/beta.
 * (c1, c2 are the first-basis momenta, which the file's a1_0, a2_0 set.) */
static void test_free_motion(const BgSystem *system, BgDiags *diags)
{
    SnakeBody b = {.m = 4, .r = 0.5, .Jt = 0.2, .Jw = 0.05, .A1 = 0, .w1 = 1, .ph1 = 0.3,
                   .A2 = 0, .w2 = 1.5, .ph2 = -0.2};
    /* phi runs from -0.6 to -0.6 + 0.08*20 = 1.0: inside |phi| < pi/2 throughout */
    const double c1 = 0.7, c2 = -0.3, a3 = 0.004, phi0 = -0.6;
    const BgSetting extra[] = {{"x0", 1},     {"y0", -2},   {"theta0", 0.4}, {"psi0", 0.1},
                               {"phi0", phi0}, {"a1_0", c1}, {"a2_0", c2},    {"a3_0", a3}};
    BgModel *model = snake_compile("fig3", system, &b, extra, 8, NULL, 0, diags);
    SnakeColumns col;
    Rows rows = {0};
    if (model && snake_find_columns("fig3", state_names, model, &col) &&
        snake_simulate("fig3", model, 20.0, 0.01, &rows, diags) == BG_OK) {
        Worst alpha_err = {0}, a3_err = {0}, phi_err = {0}, h_err = {0};
        double h0 = NAN, a1_min = INFINITY, a1_max = -INFINITY;
        for (int i = 0; i < rows.n_rows; i++) {
            double t = rows_cell(&rows, i, col.t), phi = phi0 + a3 / b.Jw * t;
            double beta = snake_beta(&b, phi);
            double s[N_S];
            for (int k = 0; k < N_S; k++) s[k] = rows_cell(&rows, i, col.state[k]);
            worst_add(&alpha_err, t, s[S_A1], (beta * c1 + sin(phi) * c2) / b.r);
            worst_add(&alpha_err, t, s[S_A2], (-b.Jt * sin(phi) * c1 + beta * c2) / b.r);
            worst_add(&a3_err, t, s[S_A3], a3);
            worst_add(&phi_err, t, s[S_PHI], phi);
            if (i == 0) h0 = note_energy(&b, s);
            worst_add(&h_err, t, rows_cell(&rows, i, col.H), h0);
            a1_min = fmin(a1_min, s[S_A1]);
            a1_max = fmax(a1_max, s[S_A1]);
        }
        /* a3's rate is u2 = 0 exactly */
        CHECK_WORST(a3_err, "free motion: alpha3 constant", 1e-12);
        /* the solver's global error at rtol 1e-10 over 20 s, ~1e-8 on O(1) states */
        CHECK_WORST(alpha_err, "free motion: alpha1, alpha2 closed form", 1e-6);
        CHECK_WORST(phi_err, "free motion: phi linear", 1e-6);
        CHECK_WORST(h_err, "free motion: H constant", 1e-6);
        /* the exchange did happen: alpha1 moved by more than 0.1 */
        CHECK_MSG(a1_max - a1_min > 0.1, "fig3: alpha1 only moved by %g", a1_max - a1_min);
    }
    free(rows.data);
    bg_model_free(model);
}

/* Driven by both inputs from a state away from rest: the trajectory against RK4 on the
 * note's equations; alpha3 and phi against their closed forms. */
static void test_driven(const BgSystem *system, BgDiags *diags)
{
    SnakeBody b = {.m = 4, .r = 0.5, .Jt = 0.2, .Jw = 0.05, .A1 = 0.2, .w1 = 1, .ph1 = M_PI / 2,
                   .A2 = 0.02, .w2 = 1.5, .ph2 = M_PI / 2};
    /* phi = phi0 + (A2/(w2^2 Jw))(1 - cos(w2 t)) lies in [-0.178, 0.178] */
    const double first[3] = {0.3, 0.05, 0}, phi0 = -0.178;
    const BgSetting extra[] = {{"x0", 0},       {"y0", 0},         {"theta0", 0.3},
                               {"psi0", 0},     {"phi0", phi0},    {"a1_0", first[0]},
                               {"a2_0", first[1]}, {"a3_0", first[2]}};
    const double T = 20, dt = 0.005;
    BgModel *model = snake_compile("fig3", system, &b, extra, 8, NULL, 0, diags);
    SnakeColumns col;
    Rows rows = {0};
    if (model && snake_find_columns("fig3", state_names, model, &col) &&
        snake_simulate("fig3", model, T, dt, &rows, diags) == BG_OK) {
        double s[N_S] = {[S_THETA] = 0.3, [S_PHI] = phi0};
        note_basis_change(&b, phi0, first, s + S_A1);
        /* RK4 with h = 1e-3: global error O(h^4) with rates of frequency <= ~2 rad/s, ~1e-10,
         * negligible against the 1e-6 budget */
        const int substeps = 5;
        const double h = dt / substeps;
        Worst traj[N_S] = {{0}}, closed_err = {0};
        for (int i = 0; i < rows.n_rows; i++) {
            double t = i * dt;
            for (int k = 0; k < N_S; k++)
                worst_add(&traj[k], t, rows_cell(&rows, i, col.state[k]), s[k]);
            double a3 = b.A2 / b.w2 * (cos(b.ph2) - cos(b.w2 * t + b.ph2));
            double phi = phi0 + b.A2 / b.w2 * cos(b.ph2) / b.Jw * t -
                         b.A2 / (b.w2 * b.w2 * b.Jw) * (sin(b.w2 * t + b.ph2) - sin(b.ph2));
            worst_add(&closed_err, t, rows_cell(&rows, i, col.state[S_A3]), a3);
            worst_add(&closed_err, t, rows_cell(&rows, i, col.state[S_PHI]), phi);
            for (int k = 0; k < substeps; k++) snake_rk4_step(note_rates, &b, t + k * h, h, s);
        }
        for (int k = 0; k < N_S; k++) {
            char what[64];
            snprintf(what, sizeof what, "driven: %s vs RK4 of the note", state_names[k]);
            CHECK_WORST(traj[k], what, 1e-6);
        }
        CHECK_WORST(closed_err, "driven: alpha3, phi closed forms", 1e-6);
        int last = rows.n_rows - 1;
        CHECK(fabs(rows_cell(&rows, last, col.state[S_A1]) - rows_cell(&rows, 0, col.state[S_A1])) >
              1e-3);
        CHECK(fabs(rows_cell(&rows, last, col.state[S_X])) > 0.5);
    }
    free(rows.data);
    bg_model_free(model);
}

void suite_fig3(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = NULL;
    BgSystem *system = snake_load("fig3", "graphs/fig3.xml", &graph, diags);
    if (system) {
        test_structure(graph, system);
        snake_check_defaults("fig3", system, diags);
        test_initial_values(system, diags);
        test_random_points(system, diags);
        test_free_motion(system, diags);
        test_driven(system, diags);
    }
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}
