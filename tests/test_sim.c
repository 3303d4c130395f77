/* Simulation against closed forms: textbook models of tests/models/ go through the whole chain
 * (load -> causality -> equations -> compile -> IDA) and every row the run delivers is compared
 * with the analytic solution of the linear ODE the bond graph stands for. The closed forms are
 * derived below from the physics and the sign conventions of docs/format.md, never from the
 * program's output.
 *
 * Tolerances, once for the whole file:
 *   - IDA runs at rtol 1e-10, atol 1e-12. BDF keeps the local error of each step near
 *     rtol*|y| + atol; over the few hundred to few thousand steps of these runs, on stable or
 *     bounded (undamped) linear systems, the global error stays within a few hundred times
 *     that, i.e. below 1e-8 for the O(1) states used here.
 *   - Trajectories are therefore compared to 1e-6 (absolute, states of order 0.1 to 10): two
 *     orders of margin above the solver, while any modelling slip (a flipped sign, a modulus
 *     applied the wrong way, a missing term) moves them by 1e-2 or more.
 *   - Quantities the program computes algebraically from the states of the same row (outputs,
 *     H) are compared with the same formula evaluated by the test at 1e-12 relative: only
 *     floating-point rounding separates the two.
 *   - The closed forms themselves are evaluated in double precision (error ~1e-15).
 */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

#define SIM_RTOL 1e-10
#define SIM_ATOL 1e-12
#define TRAJ_TOL 1e-6  /* see the header comment */
#define ALG_RTOL 1e-12 /* same-row algebra, relative */

/* ---- Running a model and keeping its rows ------------------------------------------------- */

typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
    Rows rows;
} Run;

static void run_free(Run *run)
{
    bg_model_free(run->model);
    bg_system_free(run->system);
    bg_graph_free(run->graph);
    bg_diags_free(run->diags);
    free(run->rows.data);
    memset(run, 0, sizeof *run);
}

/* Loads tests/models/<file>, builds, compiles with params and simulates to t_end with output
 * interval dt at the given tolerances. Returns 1 when every stage worked (each stage is one
 * check), 0 otherwise. */
static int run_model_tol(Run *run, const char *file, const BgSetting *params, int n_params,
                         double t_end, double dt, double rtol, double atol)
{
    char relative[256];
    memset(run, 0, sizeof *run);
    snprintf(relative, sizeof relative, "tests/models/%s", file);
    run->diags = bg_diags_new();
    CHECK(run->diags != NULL);
    if (!run->diags) return 0;

    run->graph = bg_graph_load(th_path(relative), run->diags);
    CHECK_MSG(run->graph != NULL, "%s: load failed", file);
    if (run->graph) {
        run->system = bg_system_build(run->graph, run->diags);
        CHECK_MSG(run->system != NULL, "%s: bg_system_build failed", file);
    }
    if (run->system) {
        run->model = bg_model_compile(run->system, params, n_params, NULL, 0, run->diags);
        CHECK_MSG(run->model != NULL, "%s: bg_model_compile failed", file);
    }
    if (!run->model) {
        print_diags(run->diags);
        return 0;
    }

    BgSimStats stats;
    BgStatus status =
        simulate_rows(run->model, t_end, dt, rtol, atol, &run->rows, &stats, run->diags);
    CHECK_MSG(status == BG_OK, "%s: bg_simulate returned %s", file, bg_status_message(status));
    CHECK_MSG(!run->rows.failed, "%s: rows not recorded (memory or width)", file);
    /* One row per output time, t = 0 first and t_end last. */
    int want_rows = (int)lround(t_end / dt) + 1;
    CHECK_MSG(run->rows.n_rows == want_rows, "%s: %d rows, expected %d", file, run->rows.n_rows,
              want_rows);
    if (status != BG_OK || run->rows.failed || run->rows.n_rows < 2) {
        print_diags(run->diags);
        return 0;
    }
    CHECK_NEAR(run->rows.data[0], 0.0, 0.0);
    CHECK_NEAR(run->rows.data[(size_t)(run->rows.n_rows - 1) * (size_t)run->rows.n_columns],
               t_end, 1e-9 * t_end);
    return 1;
}

static int run_model(Run *run, const char *file, const BgSetting *params, int n_params,
                     double t_end, double dt)
{
    return run_model_tol(run, file, params, n_params, t_end, dt, SIM_RTOL, SIM_ATOL);
}

/* Column index by name; a missing column fails the check and returns -1. */
static int column(const Run *run, const char *name)
{
    int index = bg_model_column_index(run->model, name);
    CHECK_MSG(index >= 0, "no column '%s'", name);
    return index;
}

static double cell(const Run *run, int row, int col)
{
    return run->rows.data[(size_t)row * (size_t)run->rows.n_columns + (size_t)col];
}

/* Compares column `name` with expect(ctx, run, row) over every row as one check, which on
 * failure names the worst row. With relative != 0 the tolerance is scaled by |expected| (for
 * same-row algebra, where only rounding separates the two). */
typedef double (*Expect)(const void *ctx, const Run *run, int row);

static void check_column_at(const char *file, int line, const Run *run, const char *name,
                            Expect expect, const void *ctx, double tol, int relative)
{
    int col = bg_model_column_index(run->model, name);
    if (col < 0) {
        th_fail(file, line, "no column '%s'", name);
        return;
    }
    double worst = -1, worst_got = 0, worst_want = 0, worst_t = 0;
    int bad = 0;
    for (int i = 0; i < run->rows.n_rows; i++) {
        double got = cell(run, i, col), want = expect(ctx, run, i);
        double limit = relative ? tol * fmax(fabs(want), DBL_MIN) : tol;
        double excess = fabs(got - want) / limit;
        if (!(excess <= 1.0)) bad = 1; /* also catches NaN */
        if (!(excess <= worst)) {
            worst = isnan(excess) ? INFINITY : excess;
            worst_got = got;
            worst_want = want;
            worst_t = cell(run, i, 0);
        }
    }
    if (!bad) th_passed++;
    else
        th_fail(file, line, "column %s at t = %g: got %.17g, expected %.17g (|diff| %.3g, tol %.3g%s)",
                name, worst_t, worst_got, worst_want, fabs(worst_got - worst_want), tol,
                relative ? " relative" : "");
}
#define CHECK_COLUMN(run, name, expect, ctx, tol) \
    check_column_at(__FILE__, __LINE__, run, name, expect, ctx, tol, 0)
#define CHECK_COLUMN_REL(run, name, expect, ctx, tol) \
    check_column_at(__FILE__, __LINE__, run, name, expect, ctx, tol, 1)

static double row_t(const Run *run, int row) { return cell(run, row, 0); }

/* The value of column name in row; the column must exist (checked once by the caller). */
static double row_value(const Run *run, int row, const char *name)
{
    int col = bg_model_column_index(run->model, name);
    return col < 0 ? NAN : cell(run, row, col);
}

/* ---- 1. Mass-spring-damper, step force, underdamped ---------------------------------------- */
/* tests/models/msd.xml. The 1-junction carries one velocity v = p/m; its efforts add up with the
 * signs of the bonds (b1 in, b2 b3 b4 out): F0 - dp/dt - k x - b v = 0, and the spring's
 * displacement integrates the common flow: dx/dt = v. Hence
 *     m x'' + b x' + k x = F0,   x(0) = x0,  x'(0) = p0/m.
 * With sigma = b/(2m), wn^2 = k/m > sigma^2, wd = sqrt(wn^2 - sigma^2) and the static deflection
 * xs = F0/k, the solution is x = xs + exp(-sigma t) (A cos(wd t) + B sin(wd t)) where
 * A = x0 - xs (from x(0)) and, differentiating at t = 0, -sigma A + wd B = v0, so
 * B = (v0 + sigma A)/wd. Its derivative is
 *     v = exp(-sigma t) ((wd B - sigma A) cos(wd t) - (sigma B + wd A) sin(wd t)),
 * p = m v, and the stored energy is H = p^2/(2m) + k x^2/2. */
typedef struct {
    double m, k, b, F0, x0, p0;
} Msd;

static void msd_state(const Msd *s, double t, double *x, double *p)
{
    double sigma = s->b / (2 * s->m), wn2 = s->k / s->m, wd = sqrt(wn2 - sigma * sigma);
    double xs = s->F0 / s->k, A = s->x0 - xs, v0 = s->p0 / s->m, B = (v0 + sigma * A) / wd;
    double decay = exp(-sigma * t), c = cos(wd * t), sn = sin(wd * t);
    *x = xs + decay * (A * c + B * sn);
    *p = s->m * decay * ((wd * B - sigma * A) * c - (sigma * B + wd * A) * sn);
}
static double msd_x(const void *ctx, const Run *run, int row)
{
    double x, p;
    msd_state(ctx, row_t(run, row), &x, &p);
    return x;
}
static double msd_p(const void *ctx, const Run *run, int row)
{
    double x, p;
    msd_state(ctx, row_t(run, row), &x, &p);
    return p;
}
static double msd_v(const void *ctx, const Run *run, int row)
{
    return msd_p(ctx, run, row) / ((const Msd *)ctx)->m;
}
static double msd_energy_closed(const void *ctx, const Run *run, int row)
{
    const Msd *s = ctx;
    double x, p;
    msd_state(s, row_t(run, row), &x, &p);
    return p * p / (2 * s->m) + s->k * x * x / 2;
}
/* H from the row's own states: the program's H must be exactly the stored energy. */
static double msd_energy_row(const void *ctx, const Run *run, int row)
{
    const Msd *s = ctx;
    double x = row_value(run, row, "x"), p = row_value(run, row, "p");
    return p * p / (2 * s->m) + s->k * x * x / 2;
}

static void test_msd(void)
{
    /* The file's numbers, overridden by values that differ from them so that the test also
     * proves the overrides reach the model. Still underdamped: sigma = 0.15, wn = 2.5. */
    Msd s = {.m = 1.6, .k = 10, .b = 0.48, .F0 = 2, .x0 = -0.1, .p0 = 0.4};
    BgSetting params[] = {{"m", s.m}, {"k", s.k}, {"b", s.b},
                          {"F0", s.F0}, {"x0", s.x0}, {"p0", s.p0}};
    Run run;
    if (run_model(&run, "msd.xml", params, 6, 20.0, 0.02)) {
        CHECK(bg_model_n_states(run.model) == 2);
        CHECK(column(&run, "x") >= 0 && column(&run, "p") >= 0 && column(&run, "H") >= 0);
        CHECK_COLUMN(&run, "x", msd_x, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "p", msd_p, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "velocity", msd_v, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "H", msd_energy_closed, &s, TRAJ_TOL);
        CHECK_COLUMN_REL(&run, "H", msd_energy_row, &s, ALG_RTOL);
        /* the initial row is the initial condition itself */
        CHECK_NEAR(row_value(&run, 0, "x"), s.x0, 1e-15);
        CHECK_NEAR(row_value(&run, 0, "p"), s.p0, 1e-15);
    }
    run_free(&run);
}

/* ---- 2. Series RLC on a voltage step, overdamped ------------------------------------------ */
/* tests/models/rlc.xml: the same junction structure as the MSD with lambda = L i, q the charge:
 *     L q'' + R q' + q/C = V,  q(0) = 0, q'(0) = 0.
 * The characteristic roots s1,2 = -sigma +- sqrt(sigma^2 - w0^2), sigma = R/(2L),
 * w0^2 = 1/(L C), are real and distinct here. q = C V + a1 e^{s1 t} + a2 e^{s2 t} with
 * a1 + a2 = -C V and s1 a1 + s2 a2 = 0 gives a1 = -C V s2/(s2 - s1), a2 = C V s1/(s2 - s1):
 *     q(t) = C V (1 - (s2 e^{s1 t} - s1 e^{s2 t})/(s2 - s1)),
 *     i(t) = q' = -C V s1 s2 (e^{s1 t} - e^{s2 t})/(s2 - s1) = (V/L)(e^{s1 t} - e^{s2 t})/(s1 - s2)
 * using s1 s2 = w0^2 = 1/(L C). The capacitor voltage is q/C. */
typedef struct {
    double V, R, L, C;
} Rlc;

static void rlc_roots(const Rlc *s, double *s1, double *s2)
{
    double sigma = s->R / (2 * s->L), w02 = 1 / (s->L * s->C);
    double root = sqrt(sigma * sigma - w02);
    *s1 = -sigma + root;
    *s2 = -sigma - root;
}
static double rlc_q(const void *ctx, const Run *run, int row)
{
    const Rlc *s = ctx;
    double s1, s2, t = row_t(run, row);
    rlc_roots(s, &s1, &s2);
    return s->C * s->V * (1 - (s2 * exp(s1 * t) - s1 * exp(s2 * t)) / (s2 - s1));
}
static double rlc_i(const void *ctx, const Run *run, int row)
{
    const Rlc *s = ctx;
    double s1, s2, t = row_t(run, row);
    rlc_roots(s, &s1, &s2);
    return (s->V / s->L) * (exp(s1 * t) - exp(s2 * t)) / (s1 - s2);
}
static double rlc_lambda(const void *ctx, const Run *run, int row)
{
    return ((const Rlc *)ctx)->L * rlc_i(ctx, run, row);
}
static double rlc_vcap(const void *ctx, const Run *run, int row)
{
    return rlc_q(ctx, run, row) / ((const Rlc *)ctx)->C;
}
static double rlc_energy(const void *ctx, const Run *run, int row)
{
    const Rlc *s = ctx;
    double i = rlc_i(ctx, run, row), q = rlc_q(ctx, run, row);
    return s->L * i * i / 2 + q * q / (2 * s->C);
}

static void test_rlc(void)
{
    /* the file's numbers: sigma = 12, w0 = 10, roots -12 +- sqrt(44) */
    Rlc s = {.V = 5, .R = 12, .L = 0.5, .C = 0.02};
    Run run;
    /* slow root -5.37: 5 s is 27 time constants, the step response has settled */
    if (run_model(&run, "rlc.xml", NULL, 0, 5.0, 0.005)) {
        CHECK_COLUMN(&run, "q", rlc_q, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "lambda", rlc_lambda, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "current", rlc_i, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "v_cap", rlc_vcap, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "H", rlc_energy, &s, TRAJ_TOL);
        /* settled: the capacitor holds C V, no current flows */
        int last = run.rows.n_rows - 1;
        CHECK_NEAR(row_value(&run, last, "q"), s.C * s.V, TRAJ_TOL);
        CHECK_NEAR(row_value(&run, last, "current"), 0.0, TRAJ_TOL);
    }
    run_free(&run);
}

/* ---- 3. DC motor ---------------------------------------------------------------------------- */
/* tests/models/dcmotor.xml. Armature 1-junction (b1 in; b2, b3, b4 out): V - Ra i - dlambda/dt -
 * e4 = 0; the gyrator (b4 in, b5 out, e1 = K f2, e2 = K f1) gives the back-emf e4 = K w and the
 * torque e5 = K i; shaft 1-junction (b5 in; b6, b7 out): K i - dh/dt - b w = 0. With
 * i = lambda/La, w = h/J, the state z = (lambda, h) obeys z' = A z + (V, 0) with
 *     A = [[-Ra/La, -K/J], [K/La, -b/J]].
 * Steady state: i = b w/K and V = Ra i + K w give w_ss = K V/(Ra b + K^2), i_ss = b V/(Ra b + K^2).
 * Transient from rest: z(t) = z_ss + exp(A t)(z(0) - z_ss). For a 2x2 matrix with eigenvalues
 * tau +- s (tau = trace/2, s^2 = tau^2 - det), M = A - tau I satisfies M^2 = s^2 I (Cayley-
 * Hamilton), so exp(A t) = e^{tau t} (cosh(s t) I + sinh(s t)/s M) for real s, and with cos, sin
 * for imaginary s. */
typedef struct {
    double V, Ra, La, K, J, b;
} Motor;

static void motor_state(const Motor *s, double t, double z[2])
{
    double a11 = -s->Ra / s->La, a12 = -s->K / s->J, a21 = s->K / s->La, a22 = -s->b / s->J;
    double tau = (a11 + a22) / 2, det = a11 * a22 - a12 * a21, disc = tau * tau - det;
    double c, g; /* exp(A t) = e^{tau t} (c I + g M) */
    if (disc > 0) {
        double r = sqrt(disc);
        c = cosh(r * t);
        g = sinh(r * t) / r;
    } else if (disc < 0) {
        double r = sqrt(-disc);
        c = cos(r * t);
        g = sin(r * t) / r;
    } else {
        c = 1;
        g = t;
    }
    double e = exp(tau * t);
    double E11 = e * (c + g * (a11 - tau)), E12 = e * g * a12;
    double E21 = e * g * a21, E22 = e * (c + g * (a22 - tau));
    /* steady state: A z_ss = -(V, 0), by Cramer's rule */
    double zss0 = (-s->V * a22) / det, zss1 = (s->V * a21) / det;
    double d0 = 0 - zss0, d1 = 0 - zss1; /* starts from rest */
    z[0] = zss0 + E11 * d0 + E12 * d1;
    z[1] = zss1 + E21 * d0 + E22 * d1;
}
static double motor_lambda(const void *ctx, const Run *run, int row)
{
    double z[2];
    motor_state(ctx, row_t(run, row), z);
    return z[0];
}
static double motor_h(const void *ctx, const Run *run, int row)
{
    double z[2];
    motor_state(ctx, row_t(run, row), z);
    return z[1];
}
static double motor_current(const void *ctx, const Run *run, int row)
{
    return motor_lambda(ctx, run, row) / ((const Motor *)ctx)->La;
}
static double motor_speed(const void *ctx, const Run *run, int row)
{
    return motor_h(ctx, run, row) / ((const Motor *)ctx)->J;
}

static void test_dcmotor(void)
{
    Motor s = {.V = 12, .Ra = 1, .La = 0.5, .K = 0.01, .J = 0.01, .b = 0.1};
    double w_ss = s.K * s.V / (s.Ra * s.b + s.K * s.K);
    double i_ss = s.b * s.V / (s.Ra * s.b + s.K * s.K);
    /* eigenvalues -6 +- sqrt(15.98): the slow one, -2.0025, has time constant 0.4994 s, so 10 s
     * is 20 time constants and the transient left, ~1.2 e^-20 = 2.5e-9, is far below 1e-6 */
    Run run;
    if (run_model(&run, "dcmotor.xml", NULL, 0, 10.0, 0.01)) {
        CHECK_COLUMN(&run, "lambda", motor_lambda, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "h", motor_h, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "current", motor_current, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "speed", motor_speed, &s, TRAJ_TOL);
        int last = run.rows.n_rows - 1;
        CHECK_NEAR(row_value(&run, last, "speed"), w_ss, TRAJ_TOL);
        CHECK_NEAR(row_value(&run, last, "current"), i_ss, TRAJ_TOL);
    }
    run_free(&run);

    /* A stiffer coupling makes the response oscillatory (complex eigenvalues): the other branch
     * of exp(A t). K = 0.5: tau = -6, det = 20 + 50 = 70, disc = -34. */
    Motor s2 = s;
    s2.K = 0.5;
    BgSetting params[] = {{"K", s2.K}};
    if (run_model(&run, "dcmotor.xml", params, 1, 10.0, 0.01)) {
        CHECK_COLUMN(&run, "current", motor_current, &s2, TRAJ_TOL);
        CHECK_COLUMN(&run, "speed", motor_speed, &s2, TRAJ_TOL);
        int last = run.rows.n_rows - 1;
        CHECK_NEAR(row_value(&run, last, "speed"), s2.K * s2.V / (s2.Ra * s2.b + s2.K * s2.K),
                   TRAJ_TOL);
    }
    run_free(&run);
}

/* ---- 4. Lever (TF) ---------------------------------------------------------------------------- */
/* tests/models/lever.xml. The force enters port 1 (b1 points into the TF), the mass and spring
 * hang on port 2 (b2 points out). e1 = n e2 gives the tip force e2 = F/n; f2 = n f1 makes the
 * pushed end move at f1 = v/n. The tip 1-junction: F/n - dp/dt - k x = 0, dx/dt = p/m, so
 *     m x'' + k x = F/n,   x = xs + (x0 - xs) cos(w t) + (v0/w) sin(w t),
 * w = sqrt(k/m), xs = F/(n k), v0 = p0/m; p = m x' = m (-(x0 - xs) w sin(w t) + v0 cos(w t)). */
typedef struct {
    double F, n, m, k, x0, p0;
} Lever;

static void lever_state(const Lever *s, double t, double *x, double *p)
{
    double w = sqrt(s->k / s->m), xs = s->F / (s->n * s->k), v0 = s->p0 / s->m;
    *x = xs + (s->x0 - xs) * cos(w * t) + v0 / w * sin(w * t);
    *p = s->m * (-(s->x0 - xs) * w * sin(w * t) + v0 * cos(w * t));
}
static double lever_x(const void *ctx, const Run *run, int row)
{
    double x, p;
    lever_state(ctx, row_t(run, row), &x, &p);
    return x;
}
static double lever_p(const void *ctx, const Run *run, int row)
{
    double x, p;
    lever_state(ctx, row_t(run, row), &x, &p);
    return p;
}
static double lever_push_speed(const void *ctx, const Run *run, int row)
{
    const Lever *s = ctx;
    return lever_p(ctx, run, row) / s->m / s->n;
}
static double lever_tip_force(const void *ctx, const Run *run, int row)
{
    (void)run;
    (void)row;
    const Lever *s = ctx;
    return s->F / s->n;
}

static void test_lever(void)
{
    Lever s = {.F = 3, .n = 2.5, .m = 0.5, .k = 2, .x0 = -0.2, .p0 = 0.1};
    Run run;
    if (run_model(&run, "lever.xml", NULL, 0, 15.0, 0.01)) {
        CHECK_COLUMN(&run, "x", lever_x, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "p", lever_p, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "push_speed", lever_push_speed, &s, TRAJ_TOL);
        CHECK_COLUMN_REL(&run, "tip_force", lever_tip_force, &s, ALG_RTOL);
    }
    run_free(&run);
}

/* ---- 5. Gear train with a reversed storage bond --------------------------------------------- */
/* tests/models/tfchain.xml. The torque reaches the axle divided by both moduli: e3 = T/(n1 n2).
 * The flywheel's bond b4 points out of the I, so its port flow p/J is minus the bond flow:
 * f4 = -p/J, and the axle's common flow is f3 = f5 = -p/J. Axle 1-junction (b3, b4 in; b5 out):
 * e3 + e4 - e5 = 0 with e5 = c f5 = -c p/J, and dp/dt = e4 (efforts are never flipped):
 *     dp/dt = -T/(n1 n2) - (c/J) p,   p(t) = p_inf + (p0 - p_inf) e^{-c t/J},
 * p_inf = -T J/(n1 n2 c). The axle turns at f3 = -p/J, the drive shaft at f1 = f3/(n1 n2). */
typedef struct {
    double T, n1, n2, J, c, p0;
} Train;

static double train_p(const void *ctx, const Run *run, int row)
{
    const Train *s = ctx;
    double p_inf = -s->T * s->J / (s->n1 * s->n2 * s->c);
    return p_inf + (s->p0 - p_inf) * exp(-s->c * row_t(run, row) / s->J);
}
static double train_axle_speed(const void *ctx, const Run *run, int row)
{
    return -train_p(ctx, run, row) / ((const Train *)ctx)->J;
}
static double train_energy(const void *ctx, const Run *run, int row)
{
    double p = train_p(ctx, run, row);
    return p * p / (2 * ((const Train *)ctx)->J);
}

static void test_tfchain(void)
{
    Train s = {.T = 2, .n1 = 0.5, .n2 = 4, .J = 0.25, .c = 0.5, .p0 = 0.3};
    Run run;
    if (run_model(&run, "tfchain.xml", NULL, 0, 8.0, 0.01)) {
        CHECK_COLUMN(&run, "p", train_p, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "axle_speed", train_axle_speed, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "H", train_energy, &s, TRAJ_TOL);
        /* the sign itself: positive torque, momentum driven negative */
        CHECK(row_value(&run, run.rows.n_rows - 1, "p") < -0.49);
    }
    run_free(&run);
}

/* ---- 6. Parallel RC fed by a current source ------------------------------------------------- */
/* tests/models/rc_parallel.xml. The Sf bond points out of the source: flow(b1) = I0. The
 * 0-junction (b1 in; b2, b3 out) shares the voltage e = q/C and splits the current:
 * I0 = dq/dt + e/R, so q(t) = q_inf + (q0 - q_inf) e^{-t/(R C)} with q_inf = C R I0. */
typedef struct {
    double I0, R, C, q0;
} Rc;

static double rc_q(const void *ctx, const Run *run, int row)
{
    const Rc *s = ctx;
    double q_inf = s->C * s->R * s->I0;
    return q_inf + (s->q0 - q_inf) * exp(-row_t(run, row) / (s->R * s->C));
}
static double rc_voltage(const void *ctx, const Run *run, int row)
{
    return rc_q(ctx, run, row) / ((const Rc *)ctx)->C;
}

static void test_rc_parallel(void)
{
    Rc s = {.I0 = 0.002, .R = 1000, .C = 0.001, .q0 = 0.004};
    Run run;
    /* the charge is ~1e-3: compared to 1e-9 (the 1e-6 budget scaled to the state's size, still
     * 1e3 above the solver's atol-dominated error) */
    if (run_model(&run, "rc_parallel.xml", NULL, 0, 6.0, 0.01)) {
        CHECK_COLUMN(&run, "q", rc_q, &s, 1e-9);
        CHECK_COLUMN(&run, "voltage", rc_voltage, &s, TRAJ_TOL);
    }
    run_free(&run);
}

/* ---- 7. Energy: lossless oscillator driven by MSe A sin(w t) -------------------------------- */
/* tests/models/driven_oscillator.xml: m x'' + k x = A sin(w t), no dissipation, so the stored
 * energy changes only by the work of the source: H(t) - H(0) = integral of e1 f1, which the file
 * integrates as the state "work". Closed form, wn = sqrt(k/m) != w, X = A/(k - m w^2):
 *     x = X sin(w t) + x0 cos(wn t) + ((v0 - X w)/wn) sin(wn t)       (x(0) = x0, x'(0) = v0)
 *     v = X w cos(w t) - x0 wn sin(wn t) + (v0 - X w) cos(wn t).
 * The energy balance is compared to 1e-8. At the file's usual rtol 1e-10 this run's global
 * error is itself ~1e-8 (H ~ 0.3 over 20 s, about 6 natural periods: measured 1.1e-8), too
 * close to the bound; so this run uses rtol 1e-12, atol 1e-14, which brings the error of H and
 * of work near 1e-10 (measured 3e-11) and leaves 1e-8 a wide margin, while a wrong sign or a lost power term
 * (work of order 0.1) is still missed by seven orders of magnitude. */
typedef struct {
    double m, k, A, w, x0, p0;
} Driven;

static void driven_state(const Driven *s, double t, double *x, double *p)
{
    double wn = sqrt(s->k / s->m), X = s->A / (s->k - s->m * s->w * s->w), v0 = s->p0 / s->m;
    *x = X * sin(s->w * t) + s->x0 * cos(wn * t) + (v0 - X * s->w) / wn * sin(wn * t);
    *p = s->m * (X * s->w * cos(s->w * t) - s->x0 * wn * sin(wn * t) +
                 (v0 - X * s->w) * cos(wn * t));
}
static double driven_x(const void *ctx, const Run *run, int row)
{
    double x, p;
    driven_state(ctx, row_t(run, row), &x, &p);
    return x;
}
static double driven_p(const void *ctx, const Run *run, int row)
{
    double x, p;
    driven_state(ctx, row_t(run, row), &x, &p);
    return p;
}
static double driven_energy_row(const void *ctx, const Run *run, int row)
{
    const Driven *s = ctx;
    double x = row_value(run, row, "x"), p = row_value(run, row, "p");
    return p * p / (2 * s->m) + s->k * x * x / 2;
}
/* work(t) must equal H(t) - H(0), both read from the rows */
static double driven_stored_gain(const void *ctx, const Run *run, int row)
{
    (void)ctx;
    return row_value(run, row, "H") - row_value(run, 0, "H");
}
/* and the closed-form energy gain */
static double driven_closed_gain(const void *ctx, const Run *run, int row)
{
    const Driven *s = ctx;
    double x, p;
    driven_state(s, row_t(run, row), &x, &p);
    return p * p / (2 * s->m) + s->k * x * x / 2 -
           (s->p0 * s->p0 / (2 * s->m) + s->k * s->x0 * s->x0 / 2);
}

static void test_energy(void)
{
    Driven s = {.m = 0.5, .k = 2, .A = 0.7, .w = 1, .x0 = 0.05, .p0 = -0.1};
    Run run;
    if (run_model_tol(&run, "driven_oscillator.xml", NULL, 0, 20.0, 0.01, 1e-12, 1e-14)) {
        CHECK_COLUMN(&run, "x", driven_x, &s, TRAJ_TOL);
        CHECK_COLUMN(&run, "p", driven_p, &s, TRAJ_TOL);
        CHECK_COLUMN_REL(&run, "H", driven_energy_row, &s, ALG_RTOL);
        CHECK_COLUMN(&run, "work", driven_stored_gain, &s, 1e-8);
        CHECK_COLUMN(&run, "work", driven_closed_gain, &s, 1e-8);
        /* the source did put energy in and take it out: the balance is not trivially 0 = 0 */
        double most = 0;
        for (int i = 0; i < run.rows.n_rows; i++)
            most = fmax(most, fabs(row_value(&run, i, "work")));
        CHECK_MSG(most > 0.05, "largest |work| %g: the drive did nothing", most);
    }
    run_free(&run);
}

/* The energy audit's integral on a state that moves linearly: Se(1) pushes a mass m = 3 from
 * rest, p = t, f = t/3, H = t^2/6, and the power supplied P = t/3 integrates to H exactly. The
 * audit's E is one of IDA's unknowns: a state linear in t and E quadratic are both exact for
 * BDF of order 2, so IDA needs few steps; as a quadrature outside IDA's order selection it kept
 * order 1 and hit 100000 steps by t = 0.02 at these tolerances. Bounds: steps < 1000 (IDA
 * grows a step at most twofold and steps over the 100 output times; measured 52); each step
 * holds E's local error to rtol |E| + atol, so over them |E_err| <= steps (rtol max H + atol)
 * plus rounding. */
static void test_linear_push(void)
{
    static const char text[] =
        "<bondgraph><Se id=\"u1\" effort=\"1\"/><one id=\"j1\"/>"
        "<I id=\"m1\" inertance=\"3\"/><bond id=\"b1\" from=\"u1\" to=\"j1\"/>"
        "<bond id=\"b2\" from=\"j1\" to=\"m1\"/></bondgraph>";
    const double rtol = 1e-10, atol = 1e-14, t_end = 10;
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(text, sizeof text - 1, "linear_push.xml", diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK_MSG(model != NULL, "linear push: no model");
    Rows rows = {0};
    BgSimStats stats;
    BgStatus status = model ? simulate_rows(model, t_end, 0.1, rtol, atol, &rows, &stats, diags)
                            : BG_ERR_USAGE;
    CHECK_MSG(status == BG_OK, "linear push: bg_simulate returned %s", bg_status_message(status));
    if (status == BG_OK && !rows.failed) {
        CHECK_MSG(stats.steps < 1000, "linear push: %ld steps", stats.steps);
        int p = bg_model_column_index(model, "m1"), h = bg_model_column_index(model, "H");
        int e = rows.n_columns - 1;
        CHECK(p >= 0 && h >= 0);
        double worst_p = 0, worst_e = 0, max_h = 0;
        for (int r = 0; p >= 0 && h >= 0 && r < rows.n_rows; r++) {
            const double *row = rows.data + (size_t)r * (size_t)rows.n_columns;
            worst_p = fmax(worst_p, fabs(row[p] - row[0]));
            max_h = fmax(max_h, fabs(row[h]));
            worst_e = fmax(worst_e, fabs(row[e]));
        }
        CHECK_NEAR(max_h, t_end * t_end / 6, 1e-9);
        CHECK_MSG(worst_p <= 1e-9, "linear push: |p - t| %g", worst_p);
        double bound = (double)stats.steps * (rtol * max_h + atol) + 1e-13;
        CHECK_MSG(worst_e <= bound, "linear push: |E_err| %g > %g", worst_e, bound);
        fprintf(stderr, "    linear push: %ld steps, |E_err| %.3g (bound %.3g)\n", stats.steps,
                worst_e, bound);
    }
    free(rows.data);
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);

    /* a state in derivative causality, whose solution is linear too, at rtol 1e-11 */
    Run run;
    if (run_model_tol(&run, "derivative_chain.xml", NULL, 0, 10.0, 0.1, 1e-11, 1e-14)) {
        double worst_e = 0;
        for (int r = 0; r < run.rows.n_rows; r++)
            worst_e = fmax(worst_e, fabs(cell(&run, r, run.rows.n_columns - 1)));
        CHECK_MSG(worst_e <= 1e-9, "derivative chain: |E_err| %g", worst_e);
    }
    run_free(&run);

    /* a power that reads a rate (a C in derivative causality): E's Jacobian row must hold
     * cj dP/dy', else Newton on E diverges and IDA gives up near t = 0.0035 */
    if (run_model(&run, "audit_rate.xml", NULL, 0, 3.0, 0.03)) {
        double worst_e = 0, max_h = 0;
        int energy = run.rows.n_columns - 4; /* H, then P_supply, P_diss, E_err */
        for (int r = 0; r < run.rows.n_rows; r++) {
            worst_e = fmax(worst_e, fabs(cell(&run, r, run.rows.n_columns - 1)));
            max_h = fmax(max_h, fabs(cell(&run, r, energy)));
        }
        CHECK_MSG(worst_e <= 1e-7 * (1 + max_h), "audit_rate: |E_err| %g", worst_e);
    }
    run_free(&run);
}

void suite_sim(void); /* called by tests/run.c */
void suite_sim(void)
{
    test_msd();
    test_rlc();
    test_dcmotor();
    test_lever();
    test_tfchain();
    test_rc_parallel();
    test_energy();
    test_linear_push();
}
