/* The paper's claim, shown by the toolkit: graphs/fig2.xml (first momentum basis, Fig. 2) and
 * graphs/fig3.xml (second basis, Fig. 3) describe one system. From the same physical state
 * (the same -p settings: both files take the initial momenta in the first basis) and with the
 * same inputs, the two graphs give the same x, y, theta, psi, phi, y1, y2 and H, and their
 * momenta are related by the note's basis change at every instant.
 *
 * Independent references:
 *   - the unreduced constrained system, the paper's eq. (4): q' = g^-1 p, p' = w^T lambda + B u,
 *     with the multipliers lambda that keep w g^-1 p = 0, written out here from the metric g and
 *     the constraint forms w of the note and integrated with a small IDA driver of this file;
 *   - the energy balance dH/dt = u1 y1 + u2 y2, with H from the note's closed forms and the port
 *     work integrated by the solver from each graph's own signals;
 *   - the momentum equation (8): alpha1 of the second basis against the integral of
 *     (Jt/r) cos(phi) psi' phi' computed from the first-basis graph.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include <idas/idas.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_config.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

/* ---- The situations compared ----------------------------------------------------------------- */

typedef struct {
    const char *name;
    double m, r, Jt, Jw, A1, w1, ph1, A2, w2, ph2;
    double pose[5];  /* x0 y0 theta0 psi0 phi0 */
    double first[3]; /* a1_0 a2_0 a3_0: momenta in the first basis */
} Scenario;

enum { Q_X, Q_Y, Q_THETA, Q_PSI, Q_PHI, N_Q };

static const Scenario scenarios[] = {
    /* the files' inputs, from a moving state: phi = phi0 + (A2/(w2^2 Jw))(1 - cos(w2 t)) stays
     * in [-0.178, 0.178] */
    {"driven, default inputs", 4, 0.5, 0.2, 0.05, 0.2, 1, 1.5707963267948966, 0.02, 1.5,
     1.5707963267948966, {0.5, -0.3, 0.3, 0.1, -0.178}, {0.3, 0.05, 0}},
    /* another body and other inputs; a3_0 = -(A2/w2) cos(ph2) makes alpha3 = -(A2/w2)
     * cos(w2 t + ph2) average zero, so phi = phi0 - (A2/(w2^2 Jw))(sin(w2 t + ph2) - sin(ph2))
     * stays in [-0.72, 0.52] */
    {"driven, other body and inputs", 3, 0.4, 0.15, 0.04, 0.5, 2.3, 0.4, 0.03, 1.1, -0.7,
     {-1, 2, -1, 0.5, 0.3}, {-0.4, 0.1, -0.020859332380486047}},
    /* no input: phi = phi0 + (a3/Jw) t runs from -0.6 to 1.0 */
    {"free motion", 4, 0.5, 0.2, 0.05, 0, 1, 0.3, 0, 1.5, -0.2, {1, -2, 0.4, 0.1, -0.6},
     {0.7, -0.3, 0.004}},
};
#define N_SCENARIOS ((int)(sizeof scenarios / sizeof scenarios[0]))

static const double T_END = 20, DT = 0.01;

static double sc_u1(const Scenario *s, double t) { return s->A1 * sin(s->w1 * t + s->ph1); }
static double sc_u2(const Scenario *s, double t) { return s->A2 * sin(s->w2 * t + s->ph2); }
static double sc_beta(const Scenario *s, double phi)
{
    return sqrt(s->m * s->r * s->r - s->Jt * sin(phi) * sin(phi));
}

/* The note's closed-form energies of the two bases. */
static double energy_first(const Scenario *s, const double a[3])
{
    return 0.5 * (a[0] * a[0] + a[1] * a[1] / s->Jt + a[2] * a[2] / s->Jw);
}
static double energy_second(const Scenario *s, const double a[3])
{
    return 0.5 * (a[0] * a[0] / s->m + a[1] * a[1] / (s->Jt * s->m) + a[2] * a[2] / s->Jw);
}

/* The note's basis change alpha(2) = M(phi) alpha(1), M = [[beta/r, sin/r, 0],
 * [-Jt sin/r, beta/r, 0], [0, 0, 1]], and its inverse by Cramer's rule on the 2x2 block. */
static void to_second(const Scenario *s, double phi, const double first[3], double second[3])
{
    double beta = sc_beta(s, phi), sn = sin(phi);
    second[0] = (beta * first[0] + sn * first[1]) / s->r;
    second[1] = (-s->Jt * sn * first[0] + beta * first[1]) / s->r;
    second[2] = first[2];
}
static void to_first(const Scenario *s, double phi, const double second[3], double first[3])
{
    double beta = sc_beta(s, phi), sn = sin(phi);
    double m11 = beta / s->r, m12 = sn / s->r, m21 = -s->Jt * sn / s->r, m22 = beta / s->r;
    double det = m11 * m22 - m12 * m21;
    first[0] = (m22 * second[0] - m12 * second[1]) / det;
    first[1] = (-m21 * second[0] + m11 * second[1]) / det;
    first[2] = second[2];
}

/* Every parameter of the shared interface, the same list for both files. */
static int scenario_settings(const Scenario *s, BgSetting *out)
{
    const BgSetting list[] = {
        {"m", s->m},           {"r", s->r},           {"Jt", s->Jt},         {"Jw", s->Jw},
        {"A1", s->A1},         {"w1", s->w1},         {"ph1", s->ph1},       {"A2", s->A2},
        {"w2", s->w2},         {"ph2", s->ph2},       {"x0", s->pose[0]},    {"y0", s->pose[1]},
        {"theta0", s->pose[2]}, {"psi0", s->pose[3]}, {"phi0", s->pose[4]},  {"a1_0", s->first[0]},
        {"a2_0", s->first[1]}, {"a3_0", s->first[2]}};
    int n = (int)(sizeof list / sizeof list[0]);
    memcpy(out, list, sizeof list);
    return n;
}

/* ---- Plumbing -------------------------------------------------------------------------------- */

#define CHECK_WORST(w, what, tol)                                                     \
    CHECK_MSG((w).worst <= (tol), "snakeboard: %s: %s at t = %g: got %.17g, expected %.17g " \
              "(|diff| %.3g > %.3g)", sc->name, what, (w).t, (w).got, (w).want, (w).worst,  \
              (double)(tol))

/* A loaded graph and its system. extra, when not NULL, is XML inserted before </bondgraph>:
 * integrals the solver computes from the model's own signals. */
typedef struct {
    BgGraph *graph;
    BgSystem *system;
} Loaded;

static Loaded load_model(const char *relative, const char *extra, BgDiags *diags)
{
    Loaded loaded = {NULL, NULL};
    FILE *file = fopen(th_path(relative), "rb");
    CHECK_MSG(file != NULL, "snakeboard: cannot open %s", relative);
    if (!file) return loaded;
    size_t extra_len = extra ? strlen(extra) : 0, capacity = 65536 + extra_len, length = 0;
    char *text = malloc(capacity + 1);
    if (text) length = fread(text, 1, capacity - extra_len, file);
    fclose(file);
    CHECK_MSG(text && length > 0 && length < capacity - extra_len, "snakeboard: cannot read %s",
              relative);
    if (!text || length == 0 || length >= capacity - extra_len) {
        free(text);
        return loaded;
    }
    text[length] = '\0';
    if (extra) {
        char *close = strstr(text, "</bondgraph>");
        CHECK_MSG(close != NULL, "snakeboard: no </bondgraph> in %s", relative);
        if (!close) {
            free(text);
            return loaded;
        }
        size_t tail = strlen(close);
        memmove(close + extra_len, close, tail + 1);
        memcpy(close, extra, extra_len);
        length += extra_len;
    }
    loaded.graph = bg_graph_load_memory(text, length, relative, diags);
    free(text);
    CHECK_MSG(loaded.graph != NULL, "snakeboard: %s does not load", relative);
    if (loaded.graph) loaded.system = bg_system_build(loaded.graph, diags);
    CHECK_MSG(loaded.system != NULL, "snakeboard: no system for %s", relative);
    if (!loaded.system) print_diags(diags);
    return loaded;
}

static void loaded_free(Loaded *loaded)
{
    bg_system_free(loaded->system);
    bg_graph_free(loaded->graph);
}

/* One simulation of a file in a scenario; columns looked up by name. */
typedef struct {
    BgModel *model;
    Rows rows;
    int ok;
    int t, alpha[3], q[N_Q], y1, y2, H, work, eq8;
} Run;

static int column(const Run *run, const char *name, const char *file)
{
    int index = bg_model_column_index(run->model, name);
    if (index < 0) th_fail(__FILE__, __LINE__, "snakeboard: %s has no column '%s'", file, name);
    return index;
}

static void run_file(Run *run, const Loaded *loaded, const char *file, const Scenario *sc,
                     int with_integrals, BgDiags *diags)
{
    memset(run, 0, sizeof *run);
    if (!loaded->system) return;
    BgSetting params[32];
    int n = scenario_settings(sc, params);
    run->model = bg_model_compile(loaded->system, params, n, NULL, 0, diags);
    CHECK_MSG(run->model != NULL, "snakeboard: %s does not compile", file);
    if (!run->model) {
        print_diags(diags);
        return;
    }
    static const char *const q_names[N_Q] = {"x", "y", "theta", "psi", "phi"};
    int found = 1;
    run->t = column(run, "t", file);
    static const char *const alpha_names[3] = {"alpha1", "alpha2", "alpha3"};
    for (int k = 0; k < 3; k++) found &= (run->alpha[k] = column(run, alpha_names[k], file)) >= 0;
    for (int k = 0; k < N_Q; k++) found &= (run->q[k] = column(run, q_names[k], file)) >= 0;
    run->y1 = column(run, "y1", file);
    run->y2 = column(run, "y2", file);
    run->H = column(run, "H", file);
    found &= run->t >= 0 && run->y1 >= 0 && run->y2 >= 0 && run->H >= 0;
    if (with_integrals) {
        run->work = column(run, "work", file);
        run->eq8 = column(run, "eq8", file);
        found &= run->work >= 0 && run->eq8 >= 0;
    }
    if (!found) return;

    /* Tight: the comparisons below are at 1e-7 (trajectories) and 1e-8 (energy). At rtol 1e-11
     * the solver's global error on these O(1) states over 20 s is ~1e-9, at most ~1e-8 on the
     * angles (measured with SUNDIALS 6.4: the files differ by 1.3e-8 at most, on psi in the
     * second scenario; each differs from the unreduced system by 8e-9 at most). */
    BgStatus status = simulate_rows(run->model, T_END, DT, 1e-11, 1e-13, &run->rows, NULL, diags);
    CHECK_MSG(status == BG_OK, "snakeboard: %s: %s: bg_simulate returned %s", sc->name, file,
              bg_status_message(status));
    if (status != BG_OK) print_diags(diags);
    int want = (int)lround(T_END / DT) + 1;
    CHECK_MSG(!run->rows.failed && run->rows.n_rows == want,
              "snakeboard: %s: %s: %d rows, expected %d", sc->name, file, run->rows.n_rows, want);
    run->ok = status == BG_OK && !run->rows.failed && run->rows.n_rows == want;
    if (!run->ok) return;
    /* the scenario keeps phi well inside the valid region |phi| < pi/2 */
    double phi_max = 0;
    for (int i = 0; i < run->rows.n_rows; i++)
        phi_max = fmax(phi_max, fabs(rows_cell(&run->rows, i, run->q[Q_PHI])));
    CHECK_MSG(phi_max < 1.1, "snakeboard: %s: %s: |phi| reached %g", sc->name, file, phi_max);
}

static void run_free(Run *run)
{
    free(run->rows.data);
    bg_model_free(run->model);
}

static void row_alpha(const Run *run, int i, double a[3])
{
    for (int k = 0; k < 3; k++) a[k] = rows_cell(&run->rows, i, run->alpha[k]);
}

/* ---- The unreduced constrained system (the paper's eq. (4)) ------------------------------------ */

/* State y = (q, p): q = (x, y, theta, psi, phi), p = g q'. The metric is constant, so
 *   q' = g^-1 p,   p' = w(q)^T lambda + B u,   B u = (0, 0, 0, u1, u2),
 * with the no-slip forms (rows of w)
 *   w1 = sin(theta - phi) dx - cos(theta - phi) dy + r cos(phi) dtheta,
 *   w2 = sin(theta + phi) dx - cos(theta + phi) dy - r cos(phi) dtheta.
 * The multipliers keep w g^-1 p = 0: differentiating once (index reduction),
 *   w' g^-1 p + w g^-1 (w^T lambda + B u) = 0,
 *   lambda = -(w g^-1 w^T)^-1 (w' q' + w g^-1 B u),
 * with w' the time derivative of w along q'. */

#define N_UNREDUCED (2 * N_Q)

/* Solves the 5x5 system a x = b by Gaussian elimination with partial pivoting (a, b copied). */
static void solve5(const double a_in[N_Q][N_Q], const double b_in[N_Q], double x[N_Q])
{
    double a[N_Q][N_Q], b[N_Q];
    memcpy(a, a_in, sizeof a);
    memcpy(b, b_in, sizeof b);
    for (int col = 0; col < N_Q; col++) {
        int pivot = col;
        for (int r = col + 1; r < N_Q; r++)
            if (fabs(a[r][col]) > fabs(a[pivot][col])) pivot = r;
        if (pivot != col) {
            for (int c = 0; c < N_Q; c++) {
                double tmp = a[col][c];
                a[col][c] = a[pivot][c];
                a[pivot][c] = tmp;
            }
            double tmp = b[col];
            b[col] = b[pivot];
            b[pivot] = tmp;
        }
        for (int r = col + 1; r < N_Q; r++) {
            double factor = a[r][col] / a[col][col];
            for (int c = col; c < N_Q; c++) a[r][c] -= factor * a[col][c];
            b[r] -= factor * b[col];
        }
    }
    for (int r = N_Q - 1; r >= 0; r--) {
        double sum = b[r];
        for (int c = r + 1; c < N_Q; c++) sum -= a[r][c] * x[c];
        x[r] = sum / a[r][r];
    }
}

/* The note's metric g. */
static void metric(const Scenario *s, double g[N_Q][N_Q])
{
    memset(g, 0, sizeof(double[N_Q][N_Q]));
    g[Q_X][Q_X] = s->m;
    g[Q_Y][Q_Y] = s->m;
    g[Q_THETA][Q_THETA] = s->m * s->r * s->r; /* J = m r^2 */
    g[Q_THETA][Q_PSI] = g[Q_PSI][Q_THETA] = s->Jt;
    g[Q_PSI][Q_PSI] = s->Jt;
    g[Q_PHI][Q_PHI] = s->Jw;
}

/* The constraint forms at q, and their time derivative along qdot. */
static void constraints(const Scenario *s, const double *q, const double *qdot, double w[2][N_Q],
                        double wdot[2][N_Q])
{
    double minus = q[Q_THETA] - q[Q_PHI], plus = q[Q_THETA] + q[Q_PHI];
    double minus_dot = qdot[Q_THETA] - qdot[Q_PHI], plus_dot = qdot[Q_THETA] + qdot[Q_PHI];
    double c = cos(q[Q_PHI]), sn = sin(q[Q_PHI]), phidot = qdot[Q_PHI];
    memset(w, 0, sizeof(double[2][N_Q]));
    memset(wdot, 0, sizeof(double[2][N_Q]));
    w[0][Q_X] = sin(minus);
    w[0][Q_Y] = -cos(minus);
    w[0][Q_THETA] = s->r * c;
    w[1][Q_X] = sin(plus);
    w[1][Q_Y] = -cos(plus);
    w[1][Q_THETA] = -s->r * c;
    wdot[0][Q_X] = cos(minus) * minus_dot;
    wdot[0][Q_Y] = sin(minus) * minus_dot;
    wdot[0][Q_THETA] = -s->r * sn * phidot;
    wdot[1][Q_X] = cos(plus) * plus_dot;
    wdot[1][Q_Y] = sin(plus) * plus_dot;
    wdot[1][Q_THETA] = s->r * sn * phidot;
}

static double dot5(const double *a, const double *b)
{
    double sum = 0;
    for (int k = 0; k < N_Q; k++) sum += a[k] * b[k];
    return sum;
}

/* y' = f(t, y) of the unreduced system. */
static void unreduced_rates(const Scenario *s, double t, const double *y, double *ydot)
{
    double g[N_Q][N_Q], qdot[N_Q], w[2][N_Q], wdot[2][N_Q];
    metric(s, g);
    const double *q = y, *p = y + N_Q;
    solve5((const double(*)[N_Q])g, p, qdot);
    constraints(s, q, qdot, w, wdot);
    double bu[N_Q] = {0, 0, 0, sc_u1(s, t), sc_u2(s, t)}, ginv_bu[N_Q], ginv_w[2][N_Q];
    solve5((const double(*)[N_Q])g, bu, ginv_bu);
    for (int k = 0; k < 2; k++) solve5((const double(*)[N_Q])g, w[k], ginv_w[k]);
    double a[2][2], rhs[2];
    for (int i = 0; i < 2; i++) {
        for (int j = 0; j < 2; j++) a[i][j] = dot5(w[i], ginv_w[j]);
        rhs[i] = -(dot5(wdot[i], qdot) + dot5(w[i], ginv_bu));
    }
    double det = a[0][0] * a[1][1] - a[0][1] * a[1][0];
    double lambda[2] = {(a[1][1] * rhs[0] - a[0][1] * rhs[1]) / det,
                        (-a[1][0] * rhs[0] + a[0][0] * rhs[1]) / det};
    for (int k = 0; k < N_Q; k++) {
        ydot[k] = qdot[k];
        ydot[N_Q + k] = w[0][k] * lambda[0] + w[1][k] * lambda[1] + bu[k];
    }
}

static int unreduced_residual(sunrealtype t, N_Vector yv, N_Vector ypv, N_Vector resv, void *user)
{
    const double *y = N_VGetArrayPointer(yv), *yp = N_VGetArrayPointer(ypv);
    double *res = N_VGetArrayPointer(resv), f[N_UNREDUCED];
    unreduced_rates(user, t, y, f);
    for (int k = 0; k < N_UNREDUCED; k++) {
        res[k] = yp[k] - f[k];
        if (!isfinite(res[k])) return -1;
    }
    return 0;
}

/* Integrates the unreduced system with IDA (dense direct solver, difference-quotient
 * Jacobian) from y0 and stores (t, y) at t = 0, DT, ..., T_END in out (n_out x (1 + 10)).
 * Returns the number of rows stored. */
static int unreduced_integrate(const Scenario *s, const double y0[N_UNREDUCED], double *out,
                               int n_out)
{
    SUNContext context = NULL;
#if SUNDIALS_VERSION_MAJOR >= 7
    if (SUNContext_Create(SUN_COMM_NULL, &context) != 0) return 0;
#else
    if (SUNContext_Create(NULL, &context) != 0) return 0;
#endif
    int stored = 0;
    N_Vector y = N_VNew_Serial(N_UNREDUCED, context), yp = N_VNew_Serial(N_UNREDUCED, context);
    SUNMatrix matrix = SUNDenseMatrix(N_UNREDUCED, N_UNREDUCED, context);
    SUNLinearSolver solver = y && matrix ? SUNLinSol_Dense(y, matrix, context) : NULL;
    void *ida = IDACreate(context);
    if (y && yp && matrix && solver && ida) {
        double *yd = N_VGetArrayPointer(y), *ypd = N_VGetArrayPointer(yp);
        memcpy(yd, y0, sizeof(double[N_UNREDUCED]));
        unreduced_rates(s, 0, yd, ypd); /* consistent yp: the system is an ODE */
        /* rtol 1e-11 as for the graphs; atol 1e-13 on O(1) coordinates and momenta */
        int ok = IDAInit(ida, unreduced_residual, 0, y, yp) == IDA_SUCCESS &&
                 IDASetUserData(ida, (void *)s) == IDA_SUCCESS &&
                 IDASStolerances(ida, 1e-11, 1e-13) == IDA_SUCCESS &&
                 IDASetLinearSolver(ida, solver, matrix) == IDA_SUCCESS &&
                 IDASetMaxNumSteps(ida, 1000000) == IDA_SUCCESS;
        CHECK_MSG(ok, "snakeboard: IDA setup failed");
        out[0] = 0;
        memcpy(out + 1, yd, sizeof(double[N_UNREDUCED]));
        stored = ok;
        for (int i = 1; ok && i < n_out; i++) {
            sunrealtype t_out = i * DT, t_reached = 0;
            int flag = IDASolve(ida, t_out, &t_reached, y, yp, IDA_NORMAL);
            if (flag < 0) {
                th_fail(__FILE__, __LINE__,
                        "snakeboard: %s: IDA on the unreduced system: flag %d at t = %g", s->name,
                        flag, (double)t_reached);
                break;
            }
            out[(size_t)i * (1 + N_UNREDUCED)] = t_reached;
            memcpy(out + (size_t)i * (1 + N_UNREDUCED) + 1, yd, sizeof(double[N_UNREDUCED]));
            stored++;
        }
    }
    IDAFree(&ida);
    SUNLinSolFree(solver);
    SUNMatDestroy(matrix);
    N_VDestroy(y);
    N_VDestroy(yp);
    SUNContext_Free(&context);
    return stored;
}

/* The unreduced state of the scenario's physical initial state: q from the pose, q' from the
 * note's first-basis reconstruction equations, p = g q'. Checks the laws this state must obey
 * (the constraints, the kinetic energy of the first basis, alpha2 and alpha3 as the torso's
 * absolute angular momentum and the wheels' momentum). */
static void unreduced_initial(const Scenario *sc, double y0[N_UNREDUCED])
{
    const double *q = sc->pose, *a = sc->first;
    double phi = q[Q_PHI], beta = sc_beta(sc, phi), qdot[N_Q], g[N_Q][N_Q];
    qdot[Q_X] = sc->r * cos(q[Q_THETA]) * cos(phi) / beta * a[0];
    qdot[Q_Y] = sc->r * sin(q[Q_THETA]) * cos(phi) / beta * a[0];
    qdot[Q_THETA] = sin(phi) / beta * a[0];
    qdot[Q_PSI] = a[1] / sc->Jt - sin(phi) / beta * a[0];
    qdot[Q_PHI] = a[2] / sc->Jw;
    metric(sc, g);
    for (int i = 0; i < N_Q; i++) {
        y0[i] = q[i];
        y0[N_Q + i] = dot5(g[i], qdot);
    }
    double w[2][N_Q], wdot[2][N_Q];
    constraints(sc, q, qdot, w, wdot);
    /* rounding only: O(1) terms */
    CHECK_MSG(fabs(dot5(w[0], qdot)) <= 1e-15 && fabs(dot5(w[1], qdot)) <= 1e-15,
              "snakeboard: %s: the reconstructed velocity violates the constraints (%g, %g)",
              sc->name, dot5(w[0], qdot), dot5(w[1], qdot));
    double kinetic = 0.5 * dot5(y0 + N_Q, qdot);
    CHECK_MSG(fabs(kinetic - energy_first(sc, a)) <= 1e-15,
              "snakeboard: %s: kinetic energy %.17g but H of the first basis %.17g", sc->name,
              kinetic, energy_first(sc, a));
    CHECK_MSG(fabs(y0[N_Q + Q_PSI] - a[1]) <= 1e-15 && fabs(y0[N_Q + Q_PHI] - a[2]) <= 1e-15,
              "snakeboard: %s: p_psi = %.17g, p_phi = %.17g, expected alpha2 = %.17g, alpha3 = "
              "%.17g", sc->name, y0[N_Q + Q_PSI], y0[N_Q + Q_PHI], a[1], a[2]);
}

/* ---- The checks ------------------------------------------------------------------------------ */

/* Fig. 2 against Fig. 3: the same motion, the same port signals and energy, and momenta
 * related by the basis change at every row. */
static void check_equivalence(const Scenario *sc, const Run *f2, const Run *f3)
{
    static const char *const q_names[N_Q] = {"x", "y", "theta", "psi", "phi"};
    Worst q_err[N_Q] = {{0}}, y1_err = {0}, y2_err = {0}, h_err = {0}, alpha_err = {0},
          t_err = {0};
    for (int i = 0; i < f2->rows.n_rows; i++) {
        double t = rows_cell(&f2->rows, i, f2->t);
        worst_add(&t_err, t, rows_cell(&f3->rows, i, f3->t), t);
        for (int k = 0; k < N_Q; k++)
            worst_add(&q_err[k], t, rows_cell(&f3->rows, i, f3->q[k]),
                      rows_cell(&f2->rows, i, f2->q[k]));
        worst_add(&y1_err, t, rows_cell(&f3->rows, i, f3->y1), rows_cell(&f2->rows, i, f2->y1));
        worst_add(&y2_err, t, rows_cell(&f3->rows, i, f3->y2), rows_cell(&f2->rows, i, f2->y2));
        worst_add(&h_err, t, rows_cell(&f3->rows, i, f3->H), rows_cell(&f2->rows, i, f2->H));
        double first[3], second[3], mapped[3];
        row_alpha(f2, i, first);
        row_alpha(f3, i, second);
        to_second(sc, rows_cell(&f2->rows, i, f2->q[Q_PHI]), first, mapped);
        for (int k = 0; k < 3; k++) worst_add(&alpha_err, t, second[k], mapped[k]);
    }
    CHECK_WORST(t_err, "output times of fig3 vs fig2", 0.0);
    /* 1e-7: both runs carry a global error of ~1e-9, ~1e-8 at most (see run_file) */
    for (int k = 0; k < N_Q; k++) {
        char what[64];
        snprintf(what, sizeof what, "%s of fig3 vs fig2", q_names[k]);
        CHECK_WORST(q_err[k], what, 1e-7);
    }
    CHECK_WORST(y1_err, "y1 of fig3 vs fig2", 1e-7);
    CHECK_WORST(y2_err, "y2 of fig3 vs fig2", 1e-7);
    CHECK_WORST(h_err, "H of fig3 vs fig2", 1e-7);
    CHECK_WORST(alpha_err, "alpha of fig3 vs M(phi) alpha of fig2", 1e-7);
}

/* Both graphs against the unreduced constrained system. */
static void check_unreduced(const Scenario *sc, const Run *f2, const Run *f3)
{
    int n = f2->rows.n_rows;
    double y0[N_UNREDUCED], g[N_Q][N_Q];
    unreduced_initial(sc, y0);
    metric(sc, g);
    double *ref = malloc((size_t)n * (1 + N_UNREDUCED) * sizeof *ref);
    CHECK(ref != NULL);
    if (!ref) return;
    int stored = unreduced_integrate(sc, y0, ref, n);
    CHECK_MSG(stored == n, "snakeboard: %s: unreduced system: %d rows of %d", sc->name, stored, n);
    static const char *const q_names[N_Q] = {"x", "y", "theta", "psi", "phi"};
    const Run *runs[2] = {f2, f3};
    const char *files[2] = {"fig2", "fig3"};
    Worst constraint = {0};
    for (int f = 0; f < 2 && stored == n; f++) {
        Worst q_err[N_Q] = {{0}}, y_err = {0}, h_err = {0};
        for (int i = 0; i < n; i++) {
            const double *row = ref + (size_t)i * (1 + N_UNREDUCED), *y = row + 1;
            double t = row[0], qdot[N_Q], w[2][N_Q], wdot[2][N_Q];
            solve5((const double(*)[N_Q])g, y + N_Q, qdot);
            for (int k = 0; k < N_Q; k++)
                worst_add(&q_err[k], t, rows_cell(&runs[f]->rows, i, runs[f]->q[k]), y[k]);
            worst_add(&y_err, t, rows_cell(&runs[f]->rows, i, runs[f]->y1), qdot[Q_PSI]);
            worst_add(&y_err, t, rows_cell(&runs[f]->rows, i, runs[f]->y2), qdot[Q_PHI]);
            worst_add(&h_err, t, rows_cell(&runs[f]->rows, i, runs[f]->H),
                      0.5 * dot5(y + N_Q, qdot));
            if (f == 0) {
                constraints(sc, y, qdot, w, wdot);
                worst_add(&constraint, t, dot5(w[0], qdot), 0);
                worst_add(&constraint, t, dot5(w[1], qdot), 0);
            }
        }
        /* 1e-7: the graphs' error (see run_file) plus the reference's own at the same rtol;
         * the index reduction adds a drift off the constraint that stays at the solver's
         * tolerance (checked below) */
        for (int k = 0; k < N_Q; k++) {
            char what[64];
            snprintf(what, sizeof what, "%s of %s vs the unreduced system", q_names[k], files[f]);
            CHECK_WORST(q_err[k], what, 1e-7);
        }
        char what[64];
        snprintf(what, sizeof what, "y1, y2 of %s vs psi', phi' unreduced", files[f]);
        CHECK_WORST(y_err, what, 1e-7);
        snprintf(what, sizeof what, "H of %s vs p^T g^-1 p/2 unreduced", files[f]);
        CHECK_WORST(h_err, what, 1e-7);
    }
    /* the reference keeps w q' = 0, which it imposes only through its derivative: a wrong w'
     * would show here as an O(1) drift; the integration error allows ~1e-10 (measured 7e-11) */
    CHECK_WORST(constraint, "unreduced: constraint residual w q'", 1e-8);
    free(ref);
}

/* The energy balance and, with u = 0, the conserved quantities. fN carry the integrals
 * work = int (u1 y1 + u2 y2) and eq8 = int (Jt/r) cos(phi) y1 y2 from their own signals. */
static void check_energy(const Scenario *sc, const Run *f2, const Run *f3)
{
    int last = f2->rows.n_rows - 1;
    const Run *runs[2] = {f2, f3};
    const char *files[2] = {"fig2", "fig3"};
    for (int f = 0; f < 2; f++) {
        const Run *run = runs[f];
        double a0[3], aT[3];
        row_alpha(run, 0, a0);
        row_alpha(run, last, aT);
        double (*energy)(const Scenario *, const double *) = f == 0 ? energy_first : energy_second;
        double gain = energy(sc, aT) - energy(sc, a0),
               work = rows_cell(&run->rows, last, run->work);
        Worst balance = {0}, h_column = {0};
        worst_add(&balance, T_END, gain, work);
        for (int i = 0; i <= last; i++) {
            double a[3];
            row_alpha(run, i, a);
            worst_add(&h_column, rows_cell(&run->rows, i, run->t), rows_cell(&run->rows, i, run->H),
                      energy(sc, a));
        }
        char what[96];
        /* same-row algebra on O(1) numbers: rounding only */
        snprintf(what, sizeof what, "%s: H column vs the note's closed form", files[f]);
        CHECK_WORST(h_column, what, 1e-12);
        /* 1e-8: H and the work integral each carry the solver's ~1e-9 global error (measured
         * 8e-10 at most) */
        snprintf(what, sizeof what, "%s: H(T) - H(0) (closed form) vs the port work", files[f]);
        CHECK_WORST(balance, what, 1e-8);
        if (sc->A1 != 0 || sc->A2 != 0)
            CHECK_MSG(fabs(gain) > 1e-3, "snakeboard: %s: %s: H changed by %g only", sc->name,
                      files[f], gain);
    }
    if (sc->A1 != 0 || sc->A2 != 0) return;
    /* u = 0: H constant, and the first-basis momenta constant in both files (fig3's mapped back
     * by the inverse basis change), equal to the initial ones */
    Worst h_err[2] = {{0}}, first_err[2] = {{0}};
    double a1_min = INFINITY, a1_max = -INFINITY;
    for (int f = 0; f < 2; f++) {
        const Run *run = runs[f];
        for (int i = 0; i <= last; i++) {
            double t = rows_cell(&run->rows, i, run->t), a[3], first[3];
            row_alpha(run, i, a);
            if (f == 0) memcpy(first, a, sizeof first);
            else
                to_first(sc, rows_cell(&run->rows, i, run->q[Q_PHI]), a, first);
            for (int k = 0; k < 3; k++) worst_add(&first_err[f], t, first[k], sc->first[k]);
            worst_add(&h_err[f], t, rows_cell(&run->rows, i, run->H), energy_first(sc, sc->first));
            if (f == 1) {
                a1_min = fmin(a1_min, a[0]);
                a1_max = fmax(a1_max, a[0]);
            }
        }
    }
    /* fig2's momentum rates are 0 times something: rounding only can move them */
    CHECK_WORST(first_err[0], "u = 0: fig2's alpha constant", 1e-12);
    CHECK_WORST(h_err[0], "u = 0: fig2's H constant", 1e-12);
    /* fig3's alpha1, alpha2 exchange energy through the MGY (checked to move below); what is
     * conserved is conserved only up to the solver's global error, ~1e-9 */
    CHECK_WORST(first_err[1], "u = 0: fig3's alpha mapped to the first basis constant", 1e-8);
    CHECK_WORST(h_err[1], "u = 0: fig3's H constant", 1e-8);
    CHECK_MSG(a1_max - a1_min > 0.1, "snakeboard: %s: fig3's alpha1 moved by %g only", sc->name,
              a1_max - a1_min);
}

/* Eq. (8): d(alpha1)/dt of the second basis = (Jt/r) cos(phi) psi' phi'. The left side is the
 * state alpha1 of fig3; the right side is integrated by the solver from the signals of fig2 (the
 * other basis: phi, y1, y2 there know nothing of fig3's alpha1) and, as a second reading, from
 * fig3's own signals. */
static void check_momentum_equation(const Scenario *sc, const Run *f2, const Run *f3)
{
    Worst from_fig2 = {0}, from_fig3 = {0};
    double a1_0 = rows_cell(&f3->rows, 0, f3->alpha[0]), moved = 0;
    for (int i = 0; i < f3->rows.n_rows; i++) {
        double t = rows_cell(&f3->rows, i, f3->t),
               gain = rows_cell(&f3->rows, i, f3->alpha[0]) - a1_0;
        worst_add(&from_fig2, t, gain, rows_cell(&f2->rows, i, f2->eq8));
        worst_add(&from_fig3, t, gain, rows_cell(&f3->rows, i, f3->eq8));
        moved = fmax(moved, fabs(gain));
    }
    /* two integrals at rtol 1e-11 of O(1) rates over 20 s: ~1e-9 each (measured 5e-11) */
    CHECK_WORST(from_fig2, "eq. (8): fig3's alpha1 - alpha1(0) vs the integral from fig2", 1e-8);
    CHECK_WORST(from_fig3, "eq. (8): fig3's alpha1 - alpha1(0) vs the integral from fig3", 1e-8);
    CHECK_MSG(moved > 1e-2, "snakeboard: %s: alpha1 of fig3 moved by %g only", sc->name, moved);
}

void suite_snakeboard(void)
{
    static const char *const integrals =
        "  <integral name=\"work\" rate=\"u1*y1 + u2*y2\"/>\n"
        "  <integral name=\"eq8\" rate=\"Jt/r*cos(phi)*y1*y2\"/>\n";
    BgDiags *diags = bg_diags_new();
    Loaded fig2 = load_model("graphs/fig2.xml", NULL, diags);
    Loaded fig3 = load_model("graphs/fig3.xml", NULL, diags);
    Loaded fig2_extra = load_model("graphs/fig2.xml", integrals, diags);
    Loaded fig3_extra = load_model("graphs/fig3.xml", integrals, diags);
    for (int k = 0; k < N_SCENARIOS; k++) {
        const Scenario *sc = &scenarios[k];
        Run f2, f3, f2x, f3x;
        /* the files as shipped: equivalence and the unreduced system */
        run_file(&f2, &fig2, "fig2.xml", sc, 0, diags);
        run_file(&f3, &fig3, "fig3.xml", sc, 0, diags);
        if (f2.ok && f3.ok) {
            check_equivalence(sc, &f2, &f3);
            check_unreduced(sc, &f2, &f3);
        }
        /* with the work and eq. (8) integrals added */
        run_file(&f2x, &fig2_extra, "fig2.xml + integrals", sc, 1, diags);
        run_file(&f3x, &fig3_extra, "fig3.xml + integrals", sc, 1, diags);
        if (f2x.ok && f3x.ok) {
            check_energy(sc, &f2x, &f3x);
            check_momentum_equation(sc, &f2x, &f3x);
        }
        run_free(&f2);
        run_free(&f3);
        run_free(&f2x);
        run_free(&f3x);
    }
    loaded_free(&fig2);
    loaded_free(&fig3);
    loaded_free(&fig2_extra);
    loaded_free(&fig3_extra);
    bg_diags_free(diags);
}
