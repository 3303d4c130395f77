/* Switched laws and events (issue 11, part 1): the expression functions, and the solver's
 * location of every switching instant against closed forms.
 *
 * Event times: IDA's root finding locates a zero of a switch function g = left - right to
 * within its own root tolerance (about 100 unit roundoffs of t), but g is computed from the
 * integrated states, so the instant is only as exact as the states are: the runs use rtol
 * 1e-12, atol 1e-14, whose global error on these O(1) trajectories is below 1e-10, and the
 * event tolerance 1e-9 is ten times that. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

void suite_events(void);

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define EVENT_TOL 1e-9 /* see the file comment */

enum { MAX_ROWS = 256, MAX_EXTRA = 4 };

typedef struct {
    double t[MAX_ROWS]; /* the rows' times */
    double x[MAX_ROWS]; /* and one column */
    double more[MAX_EXTRA][MAX_ROWS]; /* columns extra[k] (when > 0) */
    int column, extra[MAX_EXTRA], n;
} EventRows;

static int keep_row(void *user, const double *row, int n_columns)
{
    EventRows *rows = user;
    (void)n_columns;
    if (rows->n < MAX_ROWS) {
        rows->t[rows->n] = row[0];
        rows->x[rows->n] = row[rows->column];
        for (int k = 0; k < MAX_EXTRA; k++)
            rows->more[k][rows->n] = rows->extra[k] > 0 ? row[rows->extra[k]] : NAN;
        rows->n++;
    }
    return 0;
}

/* Loads text, compiles and simulates to t_end in steps of dt, keeping the column named
 * column and those named in extra (NULL-terminated, at most MAX_EXTRA; extra may be NULL).
 * Returns bg_simulate's status (BG_ERR_USAGE when a stage before failed). */
static BgStatus run_columns(const char *text, const char *column, const char *const *extra,
                            double t_end, double dt, EventRows *rows, BgSimStats *stats,
                            BgDiags *diags)
{
    memset(rows, 0, sizeof *rows);
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), "events.xml", diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    BgStatus status = BG_ERR_USAGE;
    if (model) {
        rows->column = bg_model_column_index(model, column);
        CHECK_MSG(rows->column > 0, "no column %s", column);
        for (int k = 0; extra && k < MAX_EXTRA && extra[k]; k++) {
            rows->extra[k] = bg_model_column_index(model, extra[k]);
            CHECK_MSG(rows->extra[k] > 0, "no column %s", extra[k]);
        }
        BgSimOptions options;
        bg_sim_options_init(&options);
        options.t_end = t_end;
        options.dt = dt;
        options.rtol = 1e-12;
        options.atol = 1e-14;
        options.on_row = keep_row;
        options.user = rows;
        status = bg_simulate(model, &options, stats, diags);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    return status;
}

static BgStatus run_text(const char *text, const char *column, double t_end, double dt,
                         EventRows *rows, BgSimStats *stats, BgDiags *diags)
{
    return run_columns(text, column, NULL, t_end, dt, rows, stats, diags);
}

/* The row written at an event: the one whose time is not a multiple of dt. */
static double event_time(const EventRows *rows, double dt, int which)
{
    for (int i = 0, seen = 0; i < rows->n; i++) {
        double k = rows->t[i] / dt;
        if (fabs(k - round(k)) > 1e-6 && seen++ == which) return rows->t[i];
    }
    return NAN;
}

static const char bang_bang[] =
    "<bondgraph>\n"
    "  <parameter name=\"R\" value=\"1\"/>\n"
    "  <parameter name=\"C\" value=\"1\"/>\n"
    "  <signal name=\"u\" value=\"if(x >= 1, 1.5, -2)\"/>\n"
    "  <Se id=\"drive\" effort=\"-u\"/>\n"
    "  <one id=\"j\"/>\n"
    "  <R id=\"res\" resistance=\"R\"/>\n"
    "  <C id=\"cap\" capacitance=\"C\" state=\"x\"/>\n"
    "  <bond id=\"b1\" from=\"drive\" to=\"j\"/>\n"
    "  <bond id=\"b2\" from=\"j\" to=\"res\"/>\n"
    "  <bond id=\"b3\" from=\"j\" to=\"cap\"/>\n"
    "</bondgraph>\n";

/* dx/dt = -u - x: x = 2(1 - e^-t) below x = 1, which it reaches at t = ln 2; there the law
 * above (dx/dt = -1.5 - 1 < 0) pushes back down: a sliding mode, reported at signal u. */
static void test_bang_bang(void)
{
    BgDiags *diags = bg_diags_new();
    EventRows rows;
    BgSimStats stats;
    BgStatus status = run_text(bang_bang, "x", 2, 0.25, &rows, &stats, diags);
    CHECK(status == BG_ERR_SOLVER);
    double t_event = event_time(&rows, 0.25, 0);
    CHECK_NEAR(t_event, log(2.0), EVENT_TOL);
    printf("    bang-bang: event at %.17g, |t - ln 2| = %.3g\n", t_event, fabs(t_event - log(2.0)));
    CHECK_NEAR(rows.x[rows.n - 1], 1.0, EVENT_TOL);
    CHECK(stats.n_events == 1);
    CHECK_NEAR(stats.t_reached, log(2.0), EVENT_TOL);
    int reported = 0;
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        if (strstr(diag->message, "sliding mode at t = 0.69314718") &&
            strstr(diag->message, "signal 'u'") && diag->line == 4)
            reported = 1;
    }
    CHECK_MSG(reported, "no sliding-mode error naming signal 'u' at line 4");
    bg_diags_free(diags);
}

static const char end_stop[] =
    "<bondgraph>\n"
    "  <parameter name=\"ks\" value=\"100\"/>\n"
    "  <I id=\"mass\" inertance=\"1\" state=\"p\" init=\"1\"/>\n"
    "  <C id=\"spring\" energy=\"q^2/2 + if(q > 0.5, ks*(q - 0.5)^2/2, 0)\" state=\"q\"/>\n"
    "  <one id=\"j\"/>\n"
    "  <bond id=\"b1\" from=\"j\" to=\"mass\"/>\n"
    "  <bond id=\"b2\" from=\"j\" to=\"spring\"/>\n"
    "</bondgraph>\n";

/* A unit mass on a unit spring, q = sin t, meets a stop of stiffness ks at q = 0.5: at
 * t1 = asin(0.5) = pi/6 with speed v1 = cos(t1). Inside, q - q* oscillates about the
 * stop's equilibrium q* = 0.5 ks/(1 + ks) with w = sqrt(1 + ks): q = q* + (0.5 - q*)
 * cos(w s) + v1/w sin(w s), s = t - t1, and the mass leaves at the next q = 0.5, s2 with
 * tan(w s2/2) = v1/(w (0.5 - q*)) (the half-period symmetry of the shifted oscillation). */
static void test_end_stop(void)
{
    BgDiags *diags = bg_diags_new();
    EventRows rows;
    BgSimStats stats;
    BgStatus status = run_text(end_stop, "q", 1, 0.25, &rows, &stats, diags);
    CHECK(status == BG_OK);
    double ks = 100, t1 = asin(0.5), v1 = cos(t1), w = sqrt(1 + ks), q_star = 0.5 * ks / (1 + ks);
    double s2 = 2 * atan(v1 / (w * (0.5 - q_star))) / w;
    double enter = event_time(&rows, 0.25, 0), leave = event_time(&rows, 0.25, 1);
    CHECK_NEAR(enter, t1, EVENT_TOL);
    CHECK_NEAR(leave, t1 + s2, EVENT_TOL);
    printf("    end stop: in at %.17g (error %.3g), out at %.17g (error %.3g)\n", enter,
           fabs(enter - t1), leave, fabs(leave - t1 - s2));
    CHECK(stats.n_events == 2);
    bg_diags_free(diags);
}

/* The functions as the parser builds them, evaluated through a model row: an integral whose
 * rate is the function of t, checked at the output times against the definitions. */
static void test_functions(void)
{
    static const char text[] =
        "<bondgraph>\n"
        "  <table name=\"road\" points=\"0 0  1 0.5  2 0\"/>\n"
        "  <integral name=\"z\" rate=\"0\"/>\n"
        "  <signal name=\"f\" value=\"table(road, t) + 10*sat(t, 0.5, 1.5)"
        " + 100*pulse(t, 1, 0.5) + 1000*sign(t - 1) + 10000*step(t - 2)"
        " + 100000*if(t > 1 and not(t > 2) or t == 0, 1, 0)\"/>\n"
        "</bondgraph>\n";
    BgDiags *diags = bg_diags_new();
    EventRows rows;
    BgSimStats stats;
    CHECK(run_text(text, "f", 2.5, 0.25, &rows, &stats, diags) == BG_OK);
    for (int i = 0; i < rows.n; i++) {
        double t = rows.t[i];
        double road = t <= 1 ? 0.5 * t : t <= 2 ? 0.5 * (2 - t) : 0;
        double sat = t < 0.5 ? 0.5 : t > 1.5 ? 1.5 : t;
        double pulse = t >= 1 && t < 1.5, sign = (t > 1) - (t < 1), step = t >= 2;
        double cond = (t > 1 && !(t > 2)) || t == 0;
        double want = road + 10 * sat + 100 * pulse + 1000 * sign + 10000 * step + 100000 * cond;
        CHECK_MSG(fabs(rows.x[i] - want) < 1e-12 * (1 + fabs(want)), "t = %g: %.17g, want %.17g", t,
                  rows.x[i], want);
    }
    bg_diags_free(diags);
}

/* The line (from 1) of the first occurrence of marker in text. */
static int line_of(const char *text, const char *marker)
{
    const char *at = strstr(text, marker);
    int line = 1;
    for (const char *c = text; at && c < at; c++) line += *c == '\n';
    return at ? line : -1;
}

/* 1 if some diagnostic's message holds both needles and is at the given line. */
static int has_diag(const BgDiags *diags, const char *needle1, const char *needle2, int line)
{
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        if (strstr(diag->message, needle1) && strstr(diag->message, needle2) && diag->line == line)
            return 1;
    }
    return 0;
}

static const char coulomb[] =
    "<bondgraph>\n"
    "  <parameter name=\"m\" value=\"1\"/>\n"
    "  <parameter name=\"k\" value=\"4\"/>\n"
    "  <parameter name=\"mu\" value=\"0.3\"/>\n"
    "  <parameter name=\"N\" value=\"1\"/>\n"
    "  <parameter name=\"v0\" value=\"2*sqrt(0.325)\"/>\n"
    "  <I id=\"mass\" inertance=\"m\" state=\"p\" init=\"m*v0\"/>\n"
    "  <C id=\"spring\" capacitance=\"1/k\" state=\"x\"/>\n"
    "  <R id=\"friction\" effort=\"mu*N*sign(f)\"/>\n"
    "  <one id=\"j\"/>\n"
    "  <bond id=\"b1\" from=\"j\" to=\"mass\"/>\n"
    "  <bond id=\"b2\" from=\"j\" to=\"spring\"/>\n"
    "  <bond id=\"b3\" from=\"j\" to=\"friction\"/>\n"
    "</bondgraph>\n";

/* Coulomb friction F = mu N sign(v) on a mass m and spring k, from x = 0 with speed v0 > 0.
 * While v has one sign the mass oscillates about x = -F/k sign(v) at w = sqrt(k/m), so it
 * turns (v = 0) every half period pi/w, and each turn is 2F/k closer to 0 than the one before:
 * x1 = -F/k + sqrt((F/k)^2 + (v0/w)^2) at t1 = atan(v0/(w F/k))/w, then x_{j+1} = 2F/k sign(x_j)
 * - x_j. With k = 4, F = 0.3, v0 = 2 sqrt(0.325): x = 0.5, -0.35, 0.2, -0.05. At the fourth
 * turn |k x| = 0.2 <= F: the spring cannot overcome the friction, the law's new side
 * (v > 0, friction -F, dv/dt = (-k x - F)/m < 0) pushes v back: the sticking is a sliding
 * mode of sign(f), reported at the friction element. */
static void test_coulomb(void)
{
    const double m = 1, k = 4, F = 0.3 * 1, v0 = 2 * sqrt(0.325), w = sqrt(k / m), dt = 0.5;
    double turn_x[4], turn_t[4];
    turn_t[0] = atan(v0 / (w * F / k)) / w;
    turn_x[0] = -F / k + sqrt(F / k * F / k + v0 / w * v0 / w);
    for (int j = 1; j < 4; j++) {
        turn_t[j] = turn_t[j - 1] + M_PI / w;
        turn_x[j] = 2 * F / k * (turn_x[j - 1] > 0 ? 1 : -1) - turn_x[j - 1];
    }
    CHECK_NEAR(turn_x[3], -0.05, 1e-15);
    BgDiags *diags = bg_diags_new();
    EventRows rows;
    BgSimStats stats;
    static const char *const extra[] = {"p", NULL};
    BgStatus status = run_columns(coulomb, "x", extra, 10, dt, &rows, &stats, diags);
    CHECK(status == BG_ERR_SOLVER);
    CHECK(stats.n_events == 4);
    CHECK_NEAR(stats.t_reached, turn_t[3], EVENT_TOL);
    double worst_t = 0, worst_x = 0;
    for (int j = 0; j < 4; j++) {
        double t = event_time(&rows, dt, j);
        worst_t = fmax(worst_t, fabs(t - turn_t[j]));
        CHECK_MSG(fabs(t - turn_t[j]) < EVENT_TOL, "turn %d at %.17g, want %.17g", j, t,
                  turn_t[j]);
        for (int i = 0; i < rows.n; i++)
            if (rows.t[i] == t) {
                worst_x = fmax(worst_x, fabs(rows.x[i] - turn_x[j]));
                CHECK_NEAR(rows.x[i], turn_x[j], EVENT_TOL);
                CHECK(fabs(rows.more[0][i]) < EVENT_TOL); /* the turn: v = 0 */
            }
    }
    /* between the turns, the closed form of each half period */
    double worst = 0;
    for (int i = 0; i < rows.n; i++) {
        double t = rows.t[i], x0 = 0, c = -F / k, v = v0, t0 = 0;
        for (int j = 0; j < 4 && t > turn_t[j] + 1e-12; j++) {
            x0 = turn_x[j];
            t0 = turn_t[j];
            v = 0;
            c = x0 > 0 ? F / k : -F / k;
        }
        double want = c + (x0 - c) * cos(w * (t - t0)) + v / w * sin(w * (t - t0));
        worst = fmax(worst, fabs(rows.x[i] - want));
    }
    CHECK_MSG(worst < EVENT_TOL, "x off the closed form by %.3g", worst);
    printf("    coulomb: 4 turns, worst |t - t_j| = %.3g, |x - x_j| = %.3g, x(t) %.3g\n",
           worst_t, worst_x, worst);
    char when[64];
    snprintf(when, sizeof when, "sliding mode at t = %.9f", turn_t[3]);
    when[strlen(when) - 1] = '\0'; /* the message rounds to 12 digits: compare 8 decimals */
    CHECK_MSG(has_diag(diags, when, "R 'friction'", line_of(coulomb, "id=\"friction\"")),
              "no error '%s... R 'friction'' at the element's line", when);
    bg_diags_free(diags);
}

static char quarter_car[4096]; /* quarter_car_text (support.h), made by suite_events */

/* The road of quarter_car: a 5 cm bump, ramps up over [0.3, 0.35] and down over [0.55, 0.6]. */
static const double road_x[] = {0, 0.3, 0.35, 0.55, 0.6, 3}, road_y[] = {0, 0, 0.05, 0.05, 0, 0};

static double road_at(double t)
{
    for (int i = 0; i < 5; i++)
        if (t <= road_x[i + 1])
            return road_y[i] + (road_y[i + 1] - road_y[i]) * (t - road_x[i]) /
                                   (road_x[i + 1] - road_x[i]);
    return 0;
}

/* The quarter car written from Newton's law, not from the graph: z = (xs, vs, xu, vu), the
 * body on the suspension (ks, cs) over the wheel on the tyre kt, which rests on the road r:
 * ms xs'' = ks (xu - xs) + cs (vu - vs), mu xu'' = kt (r - xu) - ks (xu - xs) - cs (vu - vs). */
static void quarter_car_rate(double t, const double *z, double *dz)
{
    const double ms = 250, mu = 35, ks = 16000, cs = 1000, kt = 160000;
    double suspension = ks * (z[2] - z[0]) + cs * (z[3] - z[1]);
    dz[0] = z[1];
    dz[1] = suspension / ms;
    dz[2] = z[3];
    dz[3] = (kt * (road_at(t) - z[2]) - suspension) / mu;
}

/* Classical RK4 from t0 to t1 in steps of at most h; [t0, t1] must not hold a breakpoint of
 * the road inside it (the callers step to each one), so the rate is smooth on each step. */
static void rk4_to(double *z, double t0, double t1, double h)
{
    int n = (int)ceil((t1 - t0) / h);
    if (n < 1) return;
    double step = (t1 - t0) / n, k1[4], k2[4], k3[4], k4[4], mid[4];
    for (int s = 0; s < n; s++) {
        double t = t0 + s * step;
        quarter_car_rate(t, z, k1);
        for (int i = 0; i < 4; i++) mid[i] = z[i] + step / 2 * k1[i];
        quarter_car_rate(t + step / 2, mid, k2);
        for (int i = 0; i < 4; i++) mid[i] = z[i] + step / 2 * k2[i];
        quarter_car_rate(t + step / 2, mid, k3);
        for (int i = 0; i < 4; i++) mid[i] = z[i] + step * k3[i];
        quarter_car_rate(t + step, mid, k4);
        for (int i = 0; i < 4; i++)
            z[i] += step / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    }
}

/* A road bump from table(road, t) through the tyre into a quarter car. The table's four
 * breakpoints inside the run are events, each at its breakpoint to 1e-9; the displacements
 * match RK4 on the test's own equations, stepped exactly to each breakpoint. RK4's global
 * error is about T w (w h)^4 / 120 of the amplitude, with the wheel's w = sqrt((kt + ks)/mu)
 * = 71/s, T = 2, h = 2.5e-5: 1e-12 of 5 cm. IDA at rtol 1e-12 is within 1e-11 of 5 cm; the
 * check is 1e-9 m (2e-8 of the bump), and on the speeds (O(1) m/s) 1e-8 m/s. */
static void test_quarter_car(void)
{
    const double dt = 0.125, t_end = 2, ms = 250, mu = 35;
    BgDiags *diags = bg_diags_new();
    EventRows rows;
    BgSimStats stats;
    static const char *const extra[] = {"qs", "pu", "ps", NULL};
    BgStatus status = run_columns(quarter_car, "xu", extra, t_end, dt, &rows, &stats, diags);
    CHECK(status == BG_OK);
    CHECK(stats.n_events == 4);
    double worst_event = 0;
    for (int j = 0; j < 4; j++) {
        double t = event_time(&rows, dt, j);
        CHECK_MSG(fabs(t - road_x[j + 1]) < EVENT_TOL, "event %d at %.17g, want %g", j, t,
                  road_x[j + 1]);
        worst_event = fmax(worst_event, fabs(t - road_x[j + 1]));
    }
    double z[4] = {0, 0, 0, 0}, t = 0, worst_x = 0, worst_v = 0;
    for (int i = 0; i < rows.n; i++) {
        for (int b = 1; b < 5; b++)
            if (road_x[b] > t && road_x[b] < rows.t[i]) {
                rk4_to(z, t, road_x[b], 2.5e-5);
                t = road_x[b];
            }
        rk4_to(z, t, rows.t[i], 2.5e-5);
        t = rows.t[i];
        double xu = rows.x[i], xs = rows.x[i] - rows.more[0][i];
        double vu = rows.more[1][i] / mu, vs = rows.more[2][i] / ms;
        worst_x = fmax(worst_x, fmax(fabs(xs - z[0]), fabs(xu - z[2])));
        worst_v = fmax(worst_v, fmax(fabs(vs - z[1]), fabs(vu - z[3])));
    }
    CHECK_MSG(worst_x < 1e-9, "displacements off RK4 by %.3g m", worst_x);
    CHECK_MSG(worst_v < 1e-8, "speeds off RK4 by %.3g m/s", worst_v);
    printf("    quarter car: 4 breakpoint events (worst %.3g s), |x - RK4| %.3g m, "
           "|v - RK4| %.3g m/s\n", worst_event, worst_x, worst_v);
    bg_diags_free(diags);
}

static const char dae_switch[] =
    "<bondgraph>\n"
    "  <parameter name=\"Rv\" value=\"2\"/>\n"
    "  <signal name=\"u\" value=\"if(q >= 0.5, 3, 1)\"/>\n"
    "  <Se id=\"drive\" effort=\"u\"/>\n"
    "  <one id=\"j\"/>\n"
    "  <R id=\"res\" effort=\"Rv*f\"/>\n"
    "  <C id=\"cap\" capacitance=\"1\" state=\"q\"/>\n"
    "  <bond id=\"b1\" from=\"drive\" to=\"j\"/>\n"
    "  <bond id=\"b2\" from=\"j\" to=\"res\"/>\n"
    "  <bond id=\"b3\" from=\"j\" to=\"cap\"/>\n"
    "</bondgraph>\n";

/* A DAE restarted at an event. The R takes the effort u - q but gives only effort = Rv f, so
 * its flow f is an algebraic unknown of the DAE (0 = Rv f - (u - q)). The source switches
 * from 1 to 3 when q reaches 0.5: q = 1 - e^(-t/Rv) until t1 = Rv ln 2, then q = 3 - 2.5
 * e^(-(t - t1)/Rv), while f jumps from 0.25 to 1.25 at t1. The row at the event and after it
 * must hold the new f (IDACalcIC): P_supply = u f and P_diss = Rv f^2 check it. The run's
 * global error at rtol 1e-12 is below 1e-10 (O(1) values); checked to 1e-9. */
static void test_dae_switch(void)
{
    const double Rv = 2, t1 = Rv * log(2.0), dt = 0.5;
    BgDiags *diags = bg_diags_new();
    EventRows rows;
    BgSimStats stats;
    static const char *const extra[] = {"P_supply", "P_diss", "u", "E_err"};
    CHECK(run_columns(dae_switch, "q", extra, 4, dt, &rows, &stats, diags) == BG_OK);
    CHECK(stats.n_events == 1);
    double t_event = event_time(&rows, dt, 0);
    CHECK_NEAR(t_event, t1, EVENT_TOL);
    double worst_q = 0, worst_power = 0, worst_audit = 0, f_event = NAN;
    for (int i = 0; i < rows.n; i++) {
        double t = rows.t[i], after = t >= t_event;
        double u = after ? 3 : 1;
        double q = after ? 3 - 2.5 * exp(-(t - t1) / Rv) : 1 - exp(-t / Rv);
        double f = (u - q) / Rv;
        CHECK_MSG(rows.more[2][i] == u, "t = %g: u = %g, want %g", t, rows.more[2][i], u);
        worst_q = fmax(worst_q, fabs(rows.x[i] - q));
        worst_power = fmax(worst_power, fmax(fabs(rows.more[0][i] - u * f),
                                             fabs(rows.more[1][i] - Rv * f * f)));
        if (t == t_event) f_event = rows.more[0][i] / u;
        worst_audit = fmax(worst_audit, fabs(rows.more[3][i]));
    }
    /* the energy audit carries its integral across the restart (H = q^2/2 <= 4.5) */
    CHECK_MSG(worst_audit < EVENT_TOL, "E_err %.3g across the event", worst_audit);
    CHECK_MSG(worst_q < EVENT_TOL, "q off the closed form by %.3g", worst_q);
    CHECK_MSG(worst_power < EVENT_TOL, "P_supply or P_diss off by %.3g", worst_power);
    CHECK_NEAR(f_event, 1.25, EVENT_TOL); /* the algebraic flow after the switch */
    printf("    DAE switch: event at %.17g (error %.3g), f there %.17g, |q| %.3g, |P| %.3g, "
           "E_err %.3g\n", t_event, fabs(t_event - t1), f_event, worst_q, worst_power,
           worst_audit);
    bg_diags_free(diags);
}

/* A switch function exactly 0 at the start: x' = 1 from x = 0, so x > 0 for every t > 0, and
 * y' = if(x > 0, 1, -1) gives y = t. IDA reports no crossing of a root it starts on, so the
 * mode must take the side x moves to (1), not the side 0 compares to (-1, which gave y = -t). */
static const char zero_at_start[] = "<bondgraph>\n"
                                    "  <integral name=\"x\" rate=\"1\" init=\"0\"/>\n"
                                    "  <signal name=\"s\" value=\"if(x > 0, 1, -1)\"/>\n"
                                    "  <integral name=\"y\" rate=\"s\" init=\"0\"/>\n"
                                    "</bondgraph>\n";

static void test_zero_at_start(void)
{
    BgDiags *diags = bg_diags_new();
    EventRows rows;
    CHECK(run_text(zero_at_start, "y", 1, 0.25, &rows, NULL, diags) == BG_OK);
    double worst = 0;
    for (int i = 0; i < rows.n; i++) worst = fmax(worst, fabs(rows.x[i] - rows.t[i]));
    CHECK_MSG(rows.n == 5 && worst < EVENT_TOL, "%d rows, y off t by %.3g", rows.n, worst);
    bg_diags_free(diags);
}

void suite_events(void)
{
    test_zero_at_start();
    test_functions();
    test_bang_bang();
    test_end_stop();
    test_coulomb();
    CHECK(quarter_car_text(quarter_car, sizeof quarter_car, 0, NULL) > 0);
    test_quarter_car();
    test_dae_switch();
}
