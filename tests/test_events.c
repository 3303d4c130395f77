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

void suite_events(void);

#define EVENT_TOL 1e-9 /* see the file comment */

typedef struct {
    double t[64]; /* the rows' times */
    double x[64]; /* and one column */
    int column, n;
} Rows;

static int keep_row(void *user, const double *row, int n_columns)
{
    Rows *rows = user;
    (void)n_columns;
    if (rows->n < 64) {
        rows->t[rows->n] = row[0];
        rows->x[rows->n] = row[rows->column];
        rows->n++;
    }
    return 0;
}

/* Loads text, compiles and simulates to t_end in steps of dt, keeping the column named
 * column. Returns bg_simulate's status (BG_ERR_USAGE when a stage before failed). */
static BgStatus run_text(const char *text, const char *column, double t_end, double dt,
                         Rows *rows, BgSimStats *stats, BgDiags *diags)
{
    memset(rows, 0, sizeof *rows);
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), "events.xml", diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    BgStatus status = BG_ERR_USAGE;
    if (model) {
        rows->column = bg_model_column_index(model, column);
        CHECK_MSG(rows->column > 0, "no column %s", column);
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

/* The row written at an event: the one whose time is not a multiple of dt. */
static double event_time(const Rows *rows, double dt, int which)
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
    Rows rows;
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
    Rows rows;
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
    Rows rows;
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

void suite_events(void)
{
    test_functions();
    test_bang_bang();
    test_end_stop();
}
