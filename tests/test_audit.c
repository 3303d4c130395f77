/* The energy audit's power terms (issue 10, part 2): the power the sources supply and the power
 * the R elements dissipate, as bg_system_build writes them.
 *
 * The check is the power balance of the junction structure, which is power-continuous:
 *   dH/dt = sum_i dH/dx_i * dx_i/dt = supply - dissipation
 * at random states, with dH/dx_i from the energy by differentiation and dx_i/dt the rates: an
 * identity the equations must satisfy for every graph, whatever its orientations. The tolerance
 * is 1e-12 of the sum of the terms' magnitudes: each side is a few hundred roundings of 1.1e-16
 * at most. Closed forms pin the terms one by one on the RLC circuit and the DC motor, and the
 * closed loop of Fig. 4 has no source and no R.
 *
 * In a run, E_err = H(t) - H(0) - the integral of P_supply - P_diss closes to the solver's
 * accuracy: at rtol 1e-10 the global error of a few thousand steps stays below 1e-7 of the
 * energy that moves, so 1e-6 of (1 + max H + the integral of |P_supply| + |P_diss|) is the
 * bound, on explicit and implicit models (DAEs, derivative causality) alike. */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/internal.h"
#include "harness.h"
#include "support.h"

typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    double *vars; /* every system variable: parameters bound, the rest set per point */
} Audit;

static void audit_free(Audit *a)
{
    free(a->vars);
    bg_system_free(a->system);
    bg_graph_free(a->graph);
    bg_diags_free(a->diags);
}

/* Loads and builds a model, parameters evaluated in their order. 0, or -1 (said why). */
static int audit_load(Audit *a, const char *relative)
{
    memset(a, 0, sizeof *a);
    a->diags = bg_diags_new();
    a->graph = bg_graph_load(th_path(relative), a->diags);
    a->system = a->graph ? bg_system_build(a->graph, a->diags) : NULL;
    if (!a->system) {
        print_diags(a->diags);
        return -1;
    }
    a->vars = calloc((size_t)a->system->n_vars + 1, sizeof(double));
    const BgGraph *g = a->graph;
    for (int k = 0; k < g->n_params; k++) {
        const BgParam *p = &g->params[g->param_order[k]];
        a->vars[p->var] = ex_eval(g->pool, p->value, a->vars);
    }
    return 0;
}

/* An explicit ODE with every state independent: dH/dt is the chain rule over the rates. */
static int audit_explicit(const Audit *a)
{
    if (a->system->implicit) return 0;
    for (int s = 0; s < a->graph->n_states; s++)
        if (a->system->dependent_full[s] != EX_NONE) return 0;
    return 1;
}

/* At the point in a->vars: dH/dt by the chain rule, supply - dissipation, and the scale. */
static void balance_at(const Audit *a, double *dh_dt, double *net, double *scale)
{
    const BgGraph *g = a->graph;
    const BgSystem *sys = a->system;
    *dh_dt = *scale = 0;
    for (int s = 0; s < g->n_states; s++) {
        ExNode dh_dx = ex_diff(g->pool, sys->energy, g->states[s].var);
        double term = ex_eval(g->pool, dh_dx, a->vars) * ex_eval(g->pool, sys->rate_full[s], a->vars);
        *dh_dt += term;
        *scale += fabs(term);
    }
    double supply = ex_eval(g->pool, sys->supply, a->vars);
    double dissipation = ex_eval(g->pool, sys->dissipation, a->vars);
    *net = supply - dissipation;
    *scale += fabs(supply) + fabs(dissipation);
}

/* The power balance at 50 random points of one model; the number of points checked (points
 * where the model is not finite, outside its domain, are left out). */
static int check_balance(const char *relative, uint64_t *seed)
{
    Audit a;
    if (audit_load(&a, relative) < 0) {
        CHECK_MSG(0, "%s: does not build", relative);
        return 0;
    }
    int checked = 0;
    if (audit_explicit(&a)) {
        for (int point = 0; point < 50; point++) {
            for (int s = 0; s < a.graph->n_states; s++)
                a.vars[a.graph->states[s].var] = xorshift_uniform(seed, -1.0, 1.0);
            if (a.graph->var_time >= 0) a.vars[a.graph->var_time] = xorshift_uniform(seed, 0, 5);
            double dh_dt, net, scale;
            balance_at(&a, &dh_dt, &net, &scale);
            if (!isfinite(dh_dt) || !isfinite(net) || !isfinite(scale)) continue;
            checked++;
            CHECK_MSG(fabs(dh_dt - net) <= 1e-12 * scale + 1e-300,
                      "%s: dH/dt = %.17g but supply - dissipation = %.17g", relative, dh_dt, net);
        }
    }
    audit_free(&a);
    return checked;
}

/* Every bundled and test model that is an explicit ODE: the figures among them, at least. */
static void test_balance_everywhere(void)
{
    static const char *const models[] = {
        "graphs/fig2.xml",          "graphs/fig3.xml",           "graphs/fig4.xml",
        "graphs/fig4-basis2.xml",   "tests/models/rlc.xml",      "tests/models/dcmotor.xml",
        "tests/models/msd.xml",     "tests/models/lever.xml",    "tests/models/tfchain.xml",
        "tests/models/rc_parallel.xml", "tests/models/driven_oscillator.xml",
        "tests/models/compose_linear.xml", "tests/models/compose_nested.xml",
        "tests/models/compose_signal.xml",
    };
    uint64_t seed = 0x617564697421ull;
    int n_models = (int)(sizeof models / sizeof models[0]), n_checked = 0;
    for (int m = 0; m < n_models; m++) {
        int points = check_balance(models[m], &seed);
        CHECK_MSG(points >= 25, "%s: only %d of 50 points checked", models[m], points);
        n_checked += points > 0;
    }
    CHECK(n_checked == n_models);
}

/* The series RLC on a constant V: the source supplies V i, the resistor takes Rs i^2, with
 * i = lambda / L, whatever q is. */
static void test_rlc_terms(void)
{
    Audit a;
    if (audit_load(&a, "tests/models/rlc.xml") < 0) {
        CHECK(0);
        return;
    }
    const BgGraph *g = a.graph;
    double V = 5, Rs = 12, L = 0.5;
    int lambda = -1, q = -1;
    for (int s = 0; s < g->n_states; s++) {
        if (strcmp(g->states[s].name, "lambda") == 0) lambda = g->states[s].var;
        if (strcmp(g->states[s].name, "q") == 0) q = g->states[s].var;
    }
    CHECK(lambda >= 0 && q >= 0);
    uint64_t seed = 12345;
    for (int point = 0; point < 20 && lambda >= 0 && q >= 0; point++) {
        double l = xorshift_uniform(&seed, -2, 2), i = l / L;
        a.vars[lambda] = l;
        a.vars[q] = xorshift_uniform(&seed, -1, 1);
        double supply = ex_eval(g->pool, a.system->supply, a.vars);
        double dissipation = ex_eval(g->pool, a.system->dissipation, a.vars);
        CHECK_NEAR(supply, V * i, 1e-13 * (1 + fabs(V * i)));
        CHECK_NEAR(dissipation, Rs * i * i, 1e-13 * (1 + Rs * i * i));
        CHECK(dissipation >= 0); /* a positive resistance is passive */
    }
    audit_free(&a);
}

/* The DC motor: V times the armature current; Ra ia^2 + b w^2 dissipated (ia = lambda/La,
 * w = h/J); the gyrator passes power on and takes none. */
static void test_dcmotor_terms(void)
{
    Audit a;
    if (audit_load(&a, "tests/models/dcmotor.xml") < 0) {
        CHECK(0);
        return;
    }
    const BgGraph *g = a.graph;
    double V = 12, Ra = 1, La = 0.5, J = 0.01, b = 0.1;
    int lambda = -1, h = -1;
    for (int s = 0; s < g->n_states; s++) {
        if (strcmp(g->states[s].name, "lambda") == 0) lambda = g->states[s].var;
        if (strcmp(g->states[s].name, "h") == 0) h = g->states[s].var;
    }
    CHECK(lambda >= 0 && h >= 0);
    uint64_t seed = 777;
    for (int point = 0; point < 20 && lambda >= 0 && h >= 0; point++) {
        a.vars[lambda] = xorshift_uniform(&seed, -1, 1);
        a.vars[h] = xorshift_uniform(&seed, -1, 1);
        double ia = a.vars[lambda] / La, w = a.vars[h] / J;
        double want_diss = Ra * ia * ia + b * w * w;
        CHECK_NEAR(ex_eval(g->pool, a.system->supply, a.vars), V * ia, 1e-13 * (1 + fabs(V * ia)));
        CHECK_NEAR(ex_eval(g->pool, a.system->dissipation, a.vars), want_diss,
                   1e-13 * (1 + want_diss));
    }
    audit_free(&a);
}

/* Fig. 4 is a closed loop of storage, transformers and junctions: nothing supplies power and
 * nothing dissipates it, so H is conserved. */
static void test_fig4_closed(void)
{
    Audit a;
    if (audit_load(&a, "graphs/fig4.xml") < 0) {
        CHECK(0);
        return;
    }
    double value = 1;
    CHECK(ex_is_const(a.graph->pool, a.system->supply, &value) && value == 0);
    CHECK(ex_is_const(a.graph->pool, a.system->dissipation, &value) && value == 0);
    audit_free(&a);
}

/* One run's audit: E_err starts at 0 and stays within the bound above; P_diss >= 0 where
 * every R is a positive linear resistance (passive). */
static void check_run(const char *relative, double t_end, int passive)
{
    Audit a;
    if (audit_load(&a, relative) < 0) {
        CHECK_MSG(0, "%s: does not build", relative);
        return;
    }
    BgModel *model = bg_model_compile(a.system, NULL, 0, NULL, 0, a.diags);
    CHECK_MSG(model != NULL, "%s: does not compile", relative);
    Rows rows;
    memset(&rows, 0, sizeof rows);
    if (model) {
        BgSimStats stats;
        BgStatus status = simulate_rows(model, t_end, t_end / 200, 1e-10, 1e-12, &rows, &stats, a.diags);
        CHECK_MSG(status == BG_OK && !rows.failed && rows.n_rows == 201, "%s: run failed", relative);
        int n = bg_model_n_columns(model);
        int h = bg_model_column_index(model, "H"), supply = bg_model_column_index(model, "P_supply");
        int diss = bg_model_column_index(model, "P_diss"), error = bg_model_column_index(model, "E_err");
        CHECK(h == n - 4 && supply == n - 3 && diss == n - 2 && error == n - 1);
        double max_h = 0, moved = 0, worst = 0, worst_t = 0, least_diss = 0;
        for (int r = 0; r < rows.n_rows && h >= 0 && error >= 0; r++) {
            double power = fabs(rows_cell(&rows, r, supply)) + fabs(rows_cell(&rows, r, diss));
            if (r > 0) moved += power * (rows_cell(&rows, r, 0) - rows_cell(&rows, r - 1, 0));
            max_h = fmax(max_h, fabs(rows_cell(&rows, r, h)));
            least_diss = fmin(least_diss, rows_cell(&rows, r, diss));
            if (fabs(rows_cell(&rows, r, error)) > worst)
                worst = fabs(rows_cell(&rows, r, error)), worst_t = rows_cell(&rows, r, 0);
        }
        CHECK_MSG(rows.n_rows > 0 && rows_cell(&rows, 0, error) == 0, "%s: E_err(0) != 0", relative);
        double bound = 1e-6 * (1 + max_h + moved);
        CHECK_MSG(worst <= bound, "%s: |E_err| = %.3g at t = %g, above %.3g", relative, worst,
                  worst_t, bound);
        if (passive) CHECK_MSG(least_diss >= 0, "%s: P_diss = %g < 0", relative, least_diss);
        /* the run's own account of the audit is the rows' */
        CHECK(stats.max_energy_error == worst && stats.max_energy == max_h);
    }
    free(rows.data);
    bg_model_free(model);
    audit_free(&a);
}

static void test_runs_close(void)
{
    check_run("graphs/fig2.xml", 5, 1);
    check_run("graphs/fig3.xml", 5, 1);
    check_run("graphs/fig4.xml", 30, 1);
    check_run("graphs/fig4-basis2.xml", 30, 1);
    check_run("tests/models/rlc.xml", 2, 1);
    check_run("tests/models/dcmotor.xml", 2, 1);
    check_run("tests/models/msd.xml", 5, 1);
    check_run("tests/models/rc_parallel.xml", 5, 1);
    check_run("tests/models/driven_oscillator.xml", 5, 0);
    check_run("tests/models/algebraic_ladder.xml", 2, 1);
    check_run("tests/models/derivative_chain.xml", 2, 1);
    check_run("tests/models/derivative_two_i.xml", 2, 1);
    check_run("tests/models/compose_linear.xml", 2, 1);
}

/* --power: every bond's power leaves one element and enters the other, so the elements' powers
 * sum to 0; the sources' are minus P_supply, the R elements' add up to P_diss. */
static void test_element_power(const char *relative)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path(relative), diags);
    BgSystemOptions options;
    bg_system_options_init(&options);
    options.element_power = 1;
    BgSystem *system = graph ? bg_system_build_with(graph, &options, diags) : NULL;
    CHECK_MSG(system && system->element_power, "%s: no element power", relative);
    if (system && system->element_power && !system->implicit) {
        double *vars = calloc((size_t)system->n_vars + 1, sizeof(double));
        for (int k = 0; k < graph->n_params; k++) {
            const BgParam *p = &graph->params[graph->param_order[k]];
            vars[p->var] = ex_eval(graph->pool, p->value, vars);
        }
        uint64_t seed = 99;
        for (int point = 0; point < 20; point++) {
            for (int st = 0; st < graph->n_states; st++)
                vars[graph->states[st].var] = xorshift_uniform(&seed, -1, 1);
            double total = 0, scale = 0, sources = 0, resistors = 0;
            for (int e = 0; e < graph->n_elements; e++) {
                double power = ex_eval(graph->pool, system->element_power[e], vars);
                BgCausalPattern pattern = graph->elements[e].type->causal;
                total += power;
                scale += fabs(power);
                if (pattern == BG_CAUSAL_EFFORT_OUT || pattern == BG_CAUSAL_FLOW_OUT) sources += power;
                if (pattern == BG_CAUSAL_FREE) resistors += power;
            }
            double supply = ex_eval(graph->pool, system->supply, vars);
            double dissipation = ex_eval(graph->pool, system->dissipation, vars);
            if (!isfinite(total) || !isfinite(scale)) continue;
            CHECK_NEAR(total, 0, 1e-12 * (1 + scale));
            CHECK_NEAR(sources, -supply, 1e-12 * (1 + scale));
            CHECK_NEAR(resistors, dissipation, 1e-12 * (1 + scale));
        }
        free(vars);
    }
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

void suite_audit(void)
{
    test_element_power("tests/models/rlc.xml");
    test_element_power("tests/models/dcmotor.xml");
    test_element_power("graphs/fig2.xml");
    test_element_power("graphs/fig3.xml");
    test_element_power("tests/models/tfchain.xml");
    test_runs_close();
    test_balance_everywhere();
    test_rlc_terms();
    test_dcmotor_terms();
    test_fig4_closed();
}
