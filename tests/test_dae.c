/* Derivative causality and algebraic loops, simulated as DAEs and checked against closed forms
 * and an independent reference:
 *   - two inertias on one 1-junction behave as one inertia J1 + J2;
 *   - two capacitors in parallel behave as one capacitor C1 + C2;
 *   - a capacitor across an effort source holds q = C e(t);
 *   - a resistive divider feeding a capacitor (an R-R algebraic loop) follows its linear ODE;
 *   - the same divider with a cubic resistor converges and matches an RK4 reference computed
 *     here with its own Newton iteration for the loop;
 *   - in each, stored energy change = port work - dissipation (integrals added to the model).
 * Tolerances: rtol 1e-10, atol 1e-12; the solutions are smooth and bounded over the horizon,
 * so the global error stays within a few hundred local tolerances, under 1e-7. */
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

#define MAX_ROWS 201

typedef struct {
    double rows[MAX_ROWS][24];
    int n_rows, n_columns;
} Trace;

static int record(void *user, const double *row, int n_columns)
{
    Trace *trace = user;
    if (trace->n_rows >= MAX_ROWS || n_columns > 24) return 1;
    memcpy(trace->rows[trace->n_rows++], row, (size_t)n_columns * sizeof(double));
    trace->n_columns = n_columns;
    return 0;
}

typedef struct {
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
    BgDiags *diags;
    Trace trace;
} Run;

static int simulate(const char *name, const char *text, double t_end, const BgSetting *inits,
                    int n_inits, Run *run)
{
    memset(run, 0, sizeof *run);
    run->diags = bg_diags_new();
    run->graph = bg_graph_load_memory(text, strlen(text), name, run->diags);
    run->system = run->graph ? bg_system_build(run->graph, run->diags) : NULL;
    run->model = run->system ? bg_model_compile(run->system, NULL, 0, inits, n_inits, run->diags) : NULL;
    BgStatus status = BG_ERR_USAGE;
    if (run->model) {
        BgSimOptions options;
        bg_sim_options_init(&options);
        options.t_end = t_end;
        options.dt = t_end / (MAX_ROWS - 1);
        options.rtol = 1e-10;
        options.atol = 1e-12;
        options.on_row = record;
        options.user = &run->trace;
        status = bg_simulate(run->model, &options, NULL, run->diags);
    }
    CHECK_MSG(status == BG_OK, "%s did not simulate", name);
    if (status != BG_OK) print_diags(run->diags);
    return status == BG_OK ? 0 : -1;
}

static void release(Run *run)
{
    bg_model_free(run->model);
    bg_system_free(run->system);
    bg_graph_free(run->graph);
    bg_diags_free(run->diags);
}

static int col(const Run *run, const char *name)
{
    int index = run->model ? bg_model_column_index(run->model, name) : -1;
    CHECK_MSG(index >= 0, "no column %s", name);
    return index < 0 ? 0 : index;
}

static int has_diag(const BgDiags *diags, BgSeverity severity, BgStatus code, const char *text)
{
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *d = bg_diags_get(diags, i);
        if (d->severity == severity && d->code == code && strstr(d->message, text)) return 1;
    }
    return 0;
}

/* H(t) - H(0) = work(t) - dissipated(t) at every row. */
static void check_energy(const Run *run, const char *label, double tolerance)
{
    int h = col(run, "H"), work = col(run, "work"), loss = col(run, "loss");
    double worst = 0;
    for (int r = 0; r < run->trace.n_rows; r++) {
        const double *row = run->trace.rows[r];
        double gap = fabs((row[h] - run->trace.rows[0][h]) - (row[work] - row[loss]));
        if (gap > worst) worst = gap;
    }
    CHECK_MSG(worst <= tolerance, "%s: energy balance off by %g", label, worst);
}

/* J1 and J2 on one shaft, torque T0 sin(t) (+ a damper b, so energy is also dissipated):
 * (J1 + J2) dw/dt = T0 sin(t) - b w, w(0) = 0; closed form for a first-order linear ODE. */
static void test_two_inertias(void)
{
    static const char text[] =
        "<bondgraph><parameter name='J1' value='0.7'/><parameter name='J2' value='1.8'/>"
        "<parameter name='b' value='0.3'/><parameter name='T0' value='2'/>"
        "<Se id='torque' effort='T0*sin(t)'/><one id='shaft'/>"
        "<I id='I1' inertance='J1' state='p1'/><I id='I2' inertance='J2' state='p2'/>"
        "<R id='D' resistance='b'/>"
        "<bond id='b0' from='torque' to='shaft'/><bond id='b1' from='shaft' to='I1'/>"
        "<bond id='b2' from='shaft' to='I2'/><bond id='b3' from='shaft' to='D'/>"
        "<integral name='work' rate='effort(b0)*flow(b0)'/>"
        "<integral name='loss' rate='effort(b3)*flow(b3)'/>"
        "<output name='w' value='flow(b0)'/></bondgraph>";
    Run run;
    if (simulate("two_inertias.xml", text, 10, NULL, 0, &run) == 0) {
        CHECK(has_diag(run.diags, BG_WARNING, BG_ERR_DERIVATIVE, "I 'I2'"));
        CHECK(has_diag(run.diags, BG_NOTE, BG_OK, "eliminated"));
        CHECK(bg_model_n_states(run.model) == 3); /* p1, work, loss; p2 is eliminated */
        double J = 0.7 + 1.8, b = 0.3, T0 = 2, k = b / J;
        int w = col(&run, "w"), p1 = col(&run, "p1"), p2 = col(&run, "p2");
        for (int r = 0; r < run.trace.n_rows; r++) {
            const double *row = run.trace.rows[r];
            double t = row[0];
            /* J w' + b w = T0 sin t: w = (T0/J) (k sin t - cos t + e^{-kt}) / (1 + k^2) */
            double expected = T0 / J * (k * sin(t) - cos(t) + exp(-k * t)) / (1 + k * k);
            CHECK_NEAR(row[w], expected, 1e-7);
            CHECK_NEAR(row[p1], 0.7 * expected, 1e-7);
            CHECK_NEAR(row[p2], 1.8 * expected, 1e-7);
        }
        check_energy(&run, "two inertias", 1e-7);
    }
    release(&run);
}

/* C1 and C2 in parallel discharging through R: v = v0 exp(-t / (R (C1 + C2))). The initial
 * charge is given for C1 only; C2's follows (q2 = C2 v0). */
static const char parallel_caps[] =
    "<bondgraph><parameter name='C1' value='0.4'/><parameter name='C2' value='1.1'/>"
    "<parameter name='R' value='2'/><parameter name='v0' value='3'/>"
    "<zero id='node'/><C id='K1' capacitance='C1' state='q1' init='C1*v0'/>"
    "<C id='K2' capacitance='C2' state='q2'/><R id='load' resistance='R'/>"
    "<bond id='b1' from='node' to='K1'/><bond id='b2' from='node' to='K2'/>"
    "<bond id='b3' from='node' to='load'/>"
    "<integral name='work' rate='0'/><integral name='loss' rate='effort(b3)*flow(b3)'/>"
    "<output name='v' value='effort(b3)'/></bondgraph>";

static void test_parallel_capacitors(void)
{
    Run run;
    if (simulate("parallel_caps.xml", parallel_caps, 8, NULL, 0, &run) == 0) {
        CHECK(has_diag(run.diags, BG_WARNING, BG_ERR_DERIVATIVE, "C 'K2'"));
        int v = col(&run, "v"), q2 = col(&run, "q2");
        double tau = 2 * (0.4 + 1.1);
        for (int r = 0; r < run.trace.n_rows; r++) {
            const double *row = run.trace.rows[r];
            CHECK_NEAR(row[v], 3 * exp(-row[0] / tau), 1e-7);
            CHECK_NEAR(row[q2], 1.1 * 3 * exp(-row[0] / tau), 1e-7);
        }
        check_energy(&run, "parallel capacitors", 1e-7);
    }
    release(&run);
    /* the user may not set the dependent state to something else */
    BgSetting bad = {"q2", 1.0};
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(parallel_caps, strlen(parallel_caps), "caps.xml", diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    CHECK(system != NULL);
    if (system) {
        CHECK(bg_model_compile(system, NULL, 0, &bad, 1, diags) == NULL);
        CHECK(has_diag(diags, BG_ERROR, BG_ERR_USAGE, "q2 = 1 is inconsistent"));
        BgSetting good = {"q2", 1.1 * 3};
        BgModel *model = bg_model_compile(system, NULL, 0, &good, 1, diags);
        CHECK(model != NULL); /* the consistent value is accepted */
        bg_model_free(model);
    }
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* A capacitor straight across an effort source, an R-L branch beside it: q = C e(t) exactly. */
static void test_capacitor_on_source(void)
{
    static const char text[] =
        "<bondgraph><parameter name='C' value='0.25'/><parameter name='R' value='1.5'/>"
        "<parameter name='L' value='0.5'/>"
        "<Se id='e' effort='2*sin(3*t) + 1'/><zero id='node'/>"
        "<C id='K' capacitance='C' state='q' init='0.25'/><one id='branch'/>"
        "<R id='Rs' resistance='R'/><I id='Ls' inertance='L' state='p'/>"
        "<bond id='b0' from='e' to='node'/><bond id='b1' from='node' to='K'/>"
        "<bond id='b2' from='node' to='branch'/><bond id='b3' from='branch' to='Rs'/>"
        "<bond id='b4' from='branch' to='Ls'/>"
        "<integral name='work' rate='effort(b0)*flow(b0)'/>"
        "<integral name='loss' rate='effort(b3)*flow(b3)'/></bondgraph>";
    Run run;
    if (simulate("cap_on_source.xml", text, 5, NULL, 0, &run) == 0) {
        CHECK(has_diag(run.diags, BG_WARNING, BG_ERR_DERIVATIVE, "C 'K'"));
        int q = col(&run, "q"), p = col(&run, "p");
        double R = 1.5, L = 0.5;
        for (int r = 0; r < run.trace.n_rows; r++) {
            const double *row = run.trace.rows[r];
            double t = row[0];
            CHECK_NEAR(row[q], 0.25 * (2 * sin(3 * t) + 1), 1e-9);
            /* L di/dt = e - R i, i(0) = 0: i = 1/R (1 - e^{-at}) + 2 (a sin 3t - 3 cos 3t + 3 e^{-at}) / (L (a^2 + 9)) */
            double a = R / L;
            double i = (1 - exp(-a * t)) / R + 2 * (a * sin(3 * t) - 3 * cos(3 * t) + 3 * exp(-a * t)) / (L * (a * a + 9));
            CHECK_NEAR(row[p], L * i, 1e-7);
        }
        check_energy(&run, "capacitor on a source", 1e-7);
    }
    release(&run);
}

/* Source V, R1 to a node, R2 from the node to ground, R3 from the node to a capacitor C: the
 * node's effort closes an R-R algebraic loop. With g = 1/R1 + 1/R2 + 1/R3 and node effort
 * u = (V/R1 + v/R3)/g, C dv/dt = (u - v)/R3: dv/dt = -a v + c with
 * a = (1 - 1/(R3 g))/(R3 C), c = V/(R1 R3 g C). */
static const char divider[] =
    "<bondgraph><parameter name='V' value='5'/><parameter name='R1' value='1'/>"
    "<parameter name='R2' value='2'/><parameter name='R3' value='0.5'/><parameter name='C' value='0.8'/>"
    "<parameter name='k3' value='0.3'/>"
    "<Se id='src' effort='V'/><one id='series'/><zero id='node'/><one id='arm'/>"
    "%s<R id='r2' resistance='R2'/><R id='r3' resistance='R3'/>"
    "<C id='K' capacitance='C' state='q'/>"
    "<bond id='b0' from='src' to='series'/><bond id='b1' from='series' to='r1'/>"
    "<bond id='b2' from='series' to='node'/><bond id='b3' from='node' to='r2'/>"
    "<bond id='b4' from='node' to='arm'/><bond id='b5' from='arm' to='r3'/>"
    "<bond id='b6' from='arm' to='K'/>"
    "<integral name='work' rate='effort(b0)*flow(b0)'/>"
    "<integral name='loss' rate='effort(b1)*flow(b1) + effort(b3)*flow(b3) + effort(b5)*flow(b5)'/>"
    "<output name='v' value='effort(b6)'/></bondgraph>";

static void test_linear_loop(void)
{
    char text[2048];
    snprintf(text, sizeof text, divider, "<R id='r1' resistance='R1'/>");
    Run run;
    if (simulate("divider.xml", text, 4, NULL, 0, &run) == 0) {
        CHECK(has_diag(run.diags, BG_WARNING, BG_ERR_ALGEBRAIC, "algebraic loop"));
        double V = 5, R1 = 1, R2 = 2, R3 = 0.5, C = 0.8, g = 1 / R1 + 1 / R2 + 1 / R3;
        double a = (1 - 1 / (R3 * g)) / (R3 * C), c = V / (R1 * R3 * g * C);
        int v = col(&run, "v");
        for (int r = 0; r < run.trace.n_rows; r++) {
            const double *row = run.trace.rows[r];
            CHECK_NEAR(row[v], c / a * (1 - exp(-a * row[0])), 1e-7);
        }
        check_energy(&run, "resistive divider", 1e-7);
    }
    release(&run);
}

/* The same with r1's law e = R1 f + k3 f^3. Reference: RK4 with h = 1e-3 on C dv/dt = i3,
 * where for each stage the series current f solves f = u/R2 + (u - v)/R3, u = V - R1 f - k3 f^3
 * (Newton to 1e-15). RK4's error at this step is ~1e-12. */
static double loop_current(double v)
{
    double V = 5, R1 = 1, R2 = 2, R3 = 0.5, k3 = 0.3, f = 0;
    for (int it = 0; it < 60; it++) {
        double u = V - R1 * f - k3 * f * f * f;
        double residual = f - u / R2 - (u - v) / R3;
        double du = -R1 - 3 * k3 * f * f;
        double slope = 1 - du / R2 - du / R3;
        double step = residual / slope;
        f -= step;
        if (fabs(step) < 1e-15) break;
    }
    return f;
}

static double cubic_rate(double v)
{
    double f = loop_current(v), V = 5, R1 = 1, R3 = 0.5, C = 0.8, k3 = 0.3;
    double u = V - R1 * f - k3 * f * f * f;
    return (u - v) / R3 / C;
}

static void test_cubic_loop(void)
{
    char text[2048];
    snprintf(text, sizeof text, divider, "<R id='r1' effort='R1*f + k3*f^3'/>");
    Run run;
    if (simulate("cubic_divider.xml", text, 4, NULL, 0, &run) == 0) {
        int v = col(&run, "v");
        double state = 0, t = 0, h = 1e-3;
        int next = 0;
        for (int step = 0; step <= 4000 && next < run.trace.n_rows; step++, t = step * h) {
            while (next < run.trace.n_rows && fabs(run.trace.rows[next][0] - t) < 1e-9) {
                CHECK_NEAR(run.trace.rows[next][v], state, 1e-7);
                next++;
            }
            double k1 = cubic_rate(state), k2 = cubic_rate(state + h / 2 * k1);
            double k3r = cubic_rate(state + h / 2 * k2), k4 = cubic_rate(state + h * k3r);
            state += h / 6 * (k1 + 2 * k2 + 2 * k3r + k4);
        }
        CHECK_MSG(next == run.trace.n_rows, "compared %d of %d rows", next, run.trace.n_rows);
        check_energy(&run, "cubic divider", 1e-7);
    }
    release(&run);
}

/* A storage law that is not affine in its state, in derivative causality: the state stays an
 * algebraic unknown (issue 11, part 3). I1 (p1) and I2 (energy p2^2/2 + p2^4/4, flow
 * p2 + p2^3) share a 1-junction's flow under a unit effort: p1' + p2' = 1 from rest gives
 * p1 + p2 = t, and p1 = p2 + p2^3, so 2 p2 + p2^3 = t (solved here by bisection). The run's
 * tolerance 1e-10 gives p2 to 1e-7. */
static void test_nonlinear_dependent(void)
{
    static const char text[] =
        "<bondgraph><Se id='u' effort='1'/><one id='j'/><I id='I1' inertance='1'/>"
        "<I id='I2' energy='I2^2/2 + I2^4/4'/><bond id='b0' from='u' to='j'/>"
        "<bond id='b1' from='j' to='I1'/><bond id='b2' from='j' to='I2'/></bondgraph>";
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), "quartic.xml", diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK(model != NULL);
    CHECK(has_diag(diags, BG_NOTE, BG_OK, "kept as an algebraic unknown"));
    if (model) {
        Rows rows;
        CHECK(simulate_rows(model, 4, 0.25, 1e-10, 1e-12, &rows, NULL, diags) == BG_OK);
        int t = bg_model_column_index(model, "t"), p2 = bg_model_column_index(model, "I2");
        CHECK(t >= 0 && p2 >= 0 && rows.n_rows == 17);
        for (int r = 0; t >= 0 && p2 >= 0 && r < rows.n_rows; r++) {
            double time = rows_cell(&rows, r, t), lo = -10, hi = 10;
            for (int k = 0; k < 200; k++) {
                double mid = (lo + hi) / 2;
                if (2 * mid + mid * mid * mid < time) lo = mid;
                else hi = mid;
            }
            CHECK_NEAR(rows_cell(&rows, r, p2), (lo + hi) / 2, 1e-7);
        }
        free(rows.data);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* An R given only as e = 1 where its causality needs its flow: the implicit equation
 * 1 - e = 0 does not involve the flow it should determine. */
static void test_singular(void)
{
    static const char text[] =
        "<bondgraph><Se id='u' effort='2'/><R id='stuck' effort='1'/>"
        "<bond id='b0' from='u' to='stuck'/></bondgraph>";
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), "singular.xml", diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    CHECK(system != NULL);
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK(model == NULL);
    CHECK(has_diag(diags, BG_ERROR, BG_ERR_SOLVER, "singular or of higher index"));
    CHECK(has_diag(diags, BG_ERROR, BG_ERR_SOLVER, "R 'stuck'"));
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* A resistor ladder of 300 sections (series 1, shunt 2) fed by a unit source: one big
 * algebraic component, torn at all its variables. The input current follows from the
 * impedance recursion Z_last = 1 + 2, Z_k = 1 + 2 Z_{k+1} / (2 + Z_{k+1}), computed here. */
static void test_big_ladder(void)
{
    enum { SECTIONS = 300 };
    size_t cap = (size_t)SECTIONS * 400 + 512, used = 0;
    char *text = malloc(cap);
    used += (size_t)snprintf(text + used, cap - used,
                             "<bondgraph><Se id='se' effort='1'/><bond id='bse' from='se' to='s0'/>");
    for (int k = 0; k < SECTIONS; k++) {
        used += (size_t)snprintf(text + used, cap - used,
            "<one id='s%d'/><R id='rs%d' resistance='1'/><bond id='brs%d' from='s%d' to='rs%d'/>"
            "<zero id='p%d'/><R id='rp%d' resistance='2'/><bond id='brp%d' from='p%d' to='rp%d'/>"
            "<bond id='bsp%d' from='s%d' to='p%d'/>", k, k, k, k, k, k, k, k, k, k, k, k, k);
        if (k + 1 < SECTIONS)
            used += (size_t)snprintf(text + used, cap - used, "<bond id='bps%d' from='p%d' to='s%d'/>", k, k, k + 1);
    }
    snprintf(text + used, cap - used, "<output name='i' value='flow(bse)'/></bondgraph>");
    double impedance = 1 + 2;
    for (int k = SECTIONS - 2; k >= 0; k--) impedance = 1 + 2 * impedance / (2 + impedance);
    Run run;
    if (simulate("ladder.xml", text, 1, NULL, 0, &run) == 0) {
        int i = col(&run, "i");
        for (int r = 0; r < run.trace.n_rows; r++) CHECK_NEAR(run.trace.rows[r][i], 1 / impedance, 1e-9);
    }
    release(&run);
    free(text);
}

void suite_dae(void)
{
    test_big_ladder();
    test_singular();
    test_two_inertias();
    test_parallel_capacitors();
    test_capacitor_on_source();
    test_linear_loop();
    test_cubic_loop();
    test_nonlinear_dependent();
}
