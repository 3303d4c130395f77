/* Composition: parts with ports, instances with parameter overrides, power and signal
 * connections, nesting, scoped names, and diagnostics that point into the part they concern.
 * The physics is small enough for closed forms: a mass coasting against a damper.
 *   linear damper:          dp/dt = -c p/m        p(t) = p0 exp(-c t/m)
 *   gain = speed (signal):  dp/dt = -c (p/m)^2    p(t) = 1/(1/p0 + c t/m^2)
 * Tolerance 1e-7 at rtol 1e-10: the solutions decay, so the global error stays near the local
 * tolerance times the number of steps (a few hundred), well below 1e-7. */
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

typedef struct {
    double t[512];
    double value[512];
    int column, n;
} Trace;

static int record(void *user, const double *row, int n_columns)
{
    Trace *trace = user;
    if (trace->n < 512 && trace->column < n_columns) {
        trace->t[trace->n] = row[0];
        trace->value[trace->n] = row[trace->column];
        trace->n++;
    }
    return 0;
}

/* Simulates a model file and returns the trace of one column (n = 0 on failure). */
static void run(const char *file, const char *column, const BgSetting *params, int n_params,
                double t_end, Trace *trace)
{
    memset(trace, 0, sizeof *trace);
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path(file), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, params, n_params, NULL, 0, diags) : NULL;
    if (model) {
        trace->column = bg_model_column_index(model, column);
        CHECK_MSG(trace->column > 0, "%s: no column '%s'", file, column);
        BgSimOptions options;
        bg_sim_options_init(&options);
        options.t_end = t_end;
        options.dt = t_end / 50;
        options.rtol = 1e-10;
        options.atol = 1e-12;
        options.on_row = record;
        options.user = trace;
        if (trace->column > 0) CHECK(bg_simulate(model, &options, NULL, diags) == BG_OK);
    } else {
        th_fail(__FILE__, __LINE__, "%s did not compile", file);
        print_diags(diags);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

static void test_linear(void)
{
    Trace trace;
    run("tests/models/compose_linear.xml", "mass.p", NULL, 0, 5, &trace);
    CHECK(trace.n == 51);
    for (int i = 0; i < trace.n; i++)
        CHECK_NEAR(trace.value[i], 1.5 * exp(-0.8 * trace.t[i] / 2), 1e-7);
    /* a top-level parameter reaches the instance through its <set> */
    BgSetting c = {"c", 1.2};
    run("tests/models/compose_linear.xml", "mass.p", &c, 1, 5, &trace);
    for (int i = 0; i < trace.n; i++)
        CHECK_NEAR(trace.value[i], 1.5 * exp(-1.2 * trace.t[i] / 2), 1e-7);
    /* the damper's port flow is the mass's speed: the fused bond is one bond */
    run("tests/models/compose_linear.xml", "mass.v", NULL, 0, 5, &trace);
    for (int i = 0; i < trace.n; i++)
        CHECK_NEAR(trace.value[i], 1.5 * exp(-0.8 * trace.t[i] / 2) / 2, 1e-7);
}

static void test_signal(void)
{
    Trace trace;
    run("tests/models/compose_signal.xml", "mass.p", NULL, 0, 5, &trace);
    CHECK(trace.n == 51);
    for (int i = 0; i < trace.n; i++)
        CHECK_NEAR(trace.value[i], 1.0 / (1.0 + 0.8 * trace.t[i] / 4), 1e-7);
    run("tests/models/compose_signal.xml", "damp.gain", NULL, 0, 5, &trace);
    for (int i = 0; i < trace.n; i++)
        CHECK_NEAR(trace.value[i], 0.5 / (1.0 + 0.8 * trace.t[i] / 4), 1e-7);
}

static void test_nested(void)
{
    Trace trace;
    run("tests/models/compose_nested.xml", "inner.mass.p", NULL, 0, 5, &trace);
    CHECK(trace.n == 51);
    for (int i = 0; i < trace.n; i++)
        CHECK_NEAR(trace.value[i], 1.5 * exp(-0.4 * trace.t[i] / 2), 1e-7);
}

/* A part on its own: the stand-in of its unconnected port acts (here: no force). */
static void test_standalone(void)
{
    Trace trace;
    run("tests/models/parts/mass.xml", "p", NULL, 0, 1, &trace);
    CHECK(trace.n == 51);
    for (int i = 0; i < trace.n; i++) CHECK_NEAR(trace.value[i], 1.0, 1e-12);
}

/* Derivative causality created by a connection is reported (a warning) against the part's
 * own file. */
static void test_relocated_diagnostic(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path("tests/models/compose_rigid.xml"), diags);
    CHECK(graph != NULL);
    if (graph) CHECK(bg_graph_assign_causality(graph, diags) == BG_OK); /* a warning */
    int found = 0;
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        if (diag->code == BG_ERR_DERIVATIVE && diag->file && strstr(diag->file, "parts/mass_out.xml") &&
            diag->line == 6 && strstr(diag->message, "I 'b.body2'"))
            found = 1;
    }
    CHECK_MSG(found, "derivative causality not reported at parts/mass_out.xml:6");
    if (!found) print_diags(diags);
    if (graph) {
        CHECK(bg_graph_find_element(graph, "b.body2") >= 0);
        CHECK(bg_graph_find_element(graph, "b.free") < 0); /* the stand-in is gone */
        CHECK(bg_graph_find_element(graph, "a.force") < 0);
        CHECK(bg_graph_find_bond(graph, "a.b_drive") >= 0); /* the fused bond */
        CHECK(bg_graph_find_bond(graph, "b.b_shaft") < 0);
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
}

void suite_compose(void)
{
    test_linear();
    test_signal();
    test_nested();
    test_standalone();
    test_relocated_diagnostic();
}
