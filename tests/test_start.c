/* A run's custom start (BgSimOptions.t_start, .y0), against closed forms:
 *   - a mass pushed through a damper, p' = F - b p / m, started at t0 = 3 from p0 = 1.5: p(t) =
 *     p_inf + (p0 - p_inf) exp(-(b/m)(t - t0)) with p_inf = F m / b, on rows t0 + k dt;
 *   - the same pushed by F = sin(t) (the source reads t): a run from 0 to 4 and one from its
 *     row at t = 1 (its state there as y0) to 4 agree at t = 4 to the solvers' accuracy;
 *   - derivative causality (a DAE: two inertias on one junction, one eliminated), started at
 *     t0 = 2 from m1 = 0.5: m1 = 0.5 + (t - 2)/3, m2 = 2 m1;
 *   - refusals: t_end not after t_start, a start that is not finite, an initial value that is
 *     not finite (named). */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "support.h"

static const char damper_text[] =
    "<bondgraph name=\"damper\">\n"
    "  <parameter name=\"b\" value=\"0.8\"/>\n"
    "  <parameter name=\"m\" value=\"2\"/>\n"
    "  <Se id=\"push\" effort=\"%s\"/>\n"
    "  <one id=\"j\"/>\n"
    "  <I id=\"mass\" inertance=\"m\" state=\"p\"/>\n"
    "  <R id=\"damper\" resistance=\"b\"/>\n"
    "  <bond id=\"b1\" from=\"push\" to=\"j\"/>\n"
    "  <bond id=\"b2\" from=\"j\" to=\"mass\"/>\n"
    "  <bond id=\"b3\" from=\"j\" to=\"damper\"/>\n"
    "</bondgraph>\n";

static BgModel *compile_text(const char *text, const char *name)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), name, diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    if (!model) print_diags(diags);
    CHECK_MSG(model != NULL, "%s does not compile", name);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
    return model;
}

static BgStatus run_from(const BgModel *model, double t0, const double *y0, double t_end,
                         double dt, Rows *rows, BgDiags *diags)
{
    BgSimOptions options;
    bg_sim_options_init(&options);
    options.t_start = t0;
    options.y0 = y0;
    options.t_end = t_end;
    options.dt = dt;
    options.rtol = 1e-10;
    options.atol = 1e-12;
    options.on_row = record_row;
    options.user = rows;
    memset(rows, 0, sizeof *rows);
    rows->n_columns = bg_model_n_columns(model);
    return bg_simulate(model, &options, NULL, diags);
}

static void test_damper(void)
{
    char text[2048];
    snprintf(text, sizeof text, damper_text, "1.2");
    BgModel *model = compile_text(text, "damper.xml");
    if (!model) return;
    BgDiags *diags = bg_diags_new();
    Rows rows;
    const double p0 = 1.5, t0 = 3, F = 1.2, b = 0.8, m = 2, p_inf = F * m / b;
    BgStatus status = run_from(model, t0, &p0, 5, 0.1, &rows, diags);
    CHECK_MSG(status == BG_OK, "from t0 = 3: %s", bg_status_message(status));
    CHECK_MSG(rows.n_rows == 21, "%d rows from 3 to 5 every 0.1, want 21", rows.n_rows);
    double worst = 0;
    for (int r = 0; r < rows.n_rows; r++) {
        double t = rows_cell(&rows, r, 0), p = rows_cell(&rows, r, 1);
        double want = p_inf + (p0 - p_inf) * exp(-(b / m) * (t - t0));
        worst = fmax(worst, fabs(p - want) / fabs(want));
        CHECK(fabs(t - (t0 + 0.1 * r)) <= 1e-12 * t);
    }
    CHECK(rows.n_rows > 0 && rows_cell(&rows, 0, 0) == t0 && rows_cell(&rows, 0, 1) == p0);
    CHECK_MSG(worst < 1e-8, "p from t0 = 3 off the closed form by %g", worst);
    free(rows.data);

    /* refusals */
    const struct {
        double t0, t_end, y0;
        const char *says;
    } bad[] = {{5, 5, 1, "t_start"}, {6, 5, 1, "t_start"}, {NAN, 5, 1, "t_start"},
               {0, 5, NAN, "'p'"}};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        bg_diags_clear(diags);
        status = run_from(model, bad[i].t0, &bad[i].y0, bad[i].t_end, 0.1, &rows, diags);
        char message[400] = "";
        if (bg_diags_count(diags) > 0) bg_diag_format(bg_diags_get(diags, 0), message, sizeof message);
        CHECK_MSG(status == BG_ERR_USAGE && strstr(message, bad[i].says),
                  "start %g, end %g, y0 %g: %s (%s)", bad[i].t0, bad[i].t_end, bad[i].y0,
                  bg_status_message(status), message);
        free(rows.data);
    }
    bg_diags_free(diags);
    bg_model_free(model);
}

/* The source reads t: a run restarted from its own row at t = 1 ends where it does. */
static void test_restart(void)
{
    char text[2048];
    snprintf(text, sizeof text, damper_text, "sin(t)");
    BgModel *model = compile_text(text, "damper_sin.xml");
    if (!model) return;
    BgDiags *diags = bg_diags_new();
    Rows whole, rest;
    CHECK(run_from(model, 0, NULL, 4, 0.5, &whole, diags) == BG_OK);
    double p1 = whole.n_rows > 2 ? rows_cell(&whole, 2, 1) : NAN; /* the row at t = 1 */
    CHECK(whole.n_rows == 9 && rows_cell(&whole, 2, 0) == 1);
    CHECK(run_from(model, 1, &p1, 4, 0.5, &rest, diags) == BG_OK);
    CHECK(rest.n_rows == 7);
    if (whole.n_rows == 9 && rest.n_rows == 7) {
        double a = rows_cell(&whole, 8, 1), b = rows_cell(&rest, 6, 1);
        /* each run within ~1e-9 of the truth at rtol 1e-10 */
        CHECK_MSG(fabs(a - b) <= 1e-8 * fmax(1, fabs(a)), "p(4): whole run %.17g, restarted "
                  "%.17g", a, b);
        /* and against p' = sin t - (b/m) p integrated by the variation of constants */
        double k = 0.8 / 2, t = 4, t0 = 1;
        /* p(t) = p1 e^{-k(t-t0)} + int_t0^t e^{-k(t-s)} sin s ds */
        double integral = (k * sin(t) - cos(t) - exp(-k * (t - t0)) * (k * sin(t0) - cos(t0))) /
                          (1 + k * k);
        double want = p1 * exp(-k * (t - t0)) + integral;
        CHECK_MSG(fabs(b - want) <= 1e-8 * fmax(1, fabs(want)), "p(4) restarted %.17g, closed "
                  "form %.17g", b, want);
    }
    free(whole.data);
    free(rest.data);
    bg_diags_free(diags);
    bg_model_free(model);
}

/* A DAE started late: derivative causality. */
static void test_dae(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path("tests/models/derivative_chain.xml"), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK(model != NULL && bg_model_n_states(model) >= 1);
    if (model) {
        int m1 = bg_model_state_index(model, "m1");
        CHECK(m1 == 0);
        double y0[4] = {0.5, 0, 0, 0};
        Rows rows;
        BgStatus status = run_from(model, 2, y0, 5, 0.25, &rows, diags);
        CHECK_MSG(status == BG_OK, "derivative_chain from t0 = 2: %s", bg_status_message(status));
        int c1 = -1, c2 = -1;
        for (int c = 0; c < bg_model_n_columns(model); c++) {
            if (strcmp(bg_model_column_name(model, c), "m1") == 0) c1 = c;
            if (strcmp(bg_model_column_name(model, c), "m2") == 0) c2 = c;
        }
        CHECK(c1 > 0 && c2 > 0 && rows.n_rows == 13);
        double worst = 0;
        for (int r = 0; r < rows.n_rows && c1 > 0 && c2 > 0; r++) {
            double t = rows_cell(&rows, r, 0), want = 0.5 + (t - 2) / 3;
            worst = fmax(worst, fabs(rows_cell(&rows, r, c1) - want));
            worst = fmax(worst, fabs(rows_cell(&rows, r, c2) - 2 * want));
        }
        CHECK_MSG(worst < 1e-9, "derivative_chain from t0 = 2: off by %g", worst);
        free(rows.data);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

void suite_start(void)
{
    test_damper();
    test_restart();
    test_dae();
}
