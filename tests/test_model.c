/* The compiled model: rates against hand-derived equations, the analytic Jacobian against
 * central differences of the rates, parameter overrides with dependent parameters, unknown
 * names, and a 100,000-stage chain that must load, get its causality and compile. */
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "../libbond/internal.h"
#include "harness.h"
#include "support.h"

static BgModel *compile_text(const char *text, BgGraph **graph_out, BgSystem **system_out,
                             const BgSetting *params, int n_params, BgDiags *diags)
{
    *graph_out = bg_graph_load_memory(text, strlen(text), "model.xml", diags);
    *system_out = *graph_out ? bg_system_build(*graph_out, diags) : NULL;
    return *system_out ? bg_model_compile(*system_out, params, n_params, NULL, 0, diags) : NULL;
}

/* Nonlinear two-mass system: Se -> 1(m1) -> C(cubic spring) -> 1(m2) with an R law. */
static const char two_mass[] =
    "<bondgraph>\n"
    "  <parameter name='m1' value='1.5'/><parameter name='m2' value='0.7'/>\n"
    "  <parameter name='k' value='3'/><parameter name='k3' value='0.8'/>\n"
    "  <parameter name='c' value='0.4'/><parameter name='F0' value='0.9'/>\n"
    "  <parameter name='k_sum' value='k + k3'/>\n"
    "  <Se id='F' effort='F0*cos(t)'/>\n"
    "  <one id='v1'/><one id='v2'/><zero id='s'/>\n"
    "  <I id='M1' inertance='m1' state='p1'/>\n"
    "  <I id='M2' energy='p2^2/(2*m2)' state='p2'/>\n"
    "  <C id='K' energy='k*q^2/2 + k3*q^4/4' state='q'/>\n"
    "  <R id='D' effort='c*f + c*f^3'/>\n"
    "  <bond id='b1' from='F' to='v1'/><bond id='b2' from='v1' to='M1'/>\n"
    "  <bond id='b3' from='v1' to='s'/><bond id='b4' from='s' to='K'/>\n"
    "  <bond id='b5' from='s' to='v2'/><bond id='b6' from='v2' to='M2'/>\n"
    "  <bond id='b7' from='v2' to='D'/>\n"
    "</bondgraph>\n";

/* Hand derivation: v1 = p1/m1, v2 = p2/m2, spring force e_K = k q + k3 q^3,
 * dq/dt = v1 - v2, dp1/dt = F - e_K, dp2/dt = e_K - c v2 - c v2^3. */
static void two_mass_rates(const double *param, double t, const double *y, double *out)
{
    double m1 = param[0], m2 = param[1], k = param[2], k3 = param[3], c = param[4], F0 = param[5];
    double p1 = y[0], p2 = y[1], q = y[2];
    double v1 = p1 / m1, v2 = p2 / m2, spring = k * q + k3 * q * q * q;
    out[0] = F0 * cos(t) - spring;
    out[1] = spring - c * v2 - c * v2 * v2 * v2;
    out[2] = v1 - v2;
}

static unsigned long long rng_state = 88172645463325252ull;
static double uniform(double lo, double hi)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return lo + (hi - lo) * (double)(rng_state >> 11) / 9007199254740992.0;
}

static void test_rates_and_jacobian(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph;
    BgSystem *system;
    BgSetting overrides[] = {{"m2", 0.9}, {"k3", 1.1}};
    BgModel *model = compile_text(two_mass, &graph, &system, overrides, 2, diags);
    CHECK_MSG(model != NULL, "two-mass model did not compile");
    if (!model) {
        print_diags(diags);
        goto done;
    }
    /* The model keeps what it needs: everything below runs with its system and graph gone
     * (under the sanitizers and valgrind a read of either is an error). */
    bg_system_free(system);
    bg_graph_free(graph);
    system = NULL;
    graph = NULL;
    CHECK(bg_model_state_index(model, "b3") == -1 && bg_model_state_index(model, NULL) == -1);
    CHECK(bg_model_n_states(model) == 3 && strcmp(bg_model_state_name(model, 0), "p1") == 0);
    double param[6] = {1.5, 0.9, 3, 1.1, 0.4, 0.9};
    double k_sum, unknown_param = 7;
    CHECK(bg_model_param(model, "p1", &unknown_param) == -1 && unknown_param == 7);
    CHECK(bg_model_param(model, "k_sum", &k_sum) == 0);
    CHECK_NEAR(k_sum, 3 + 1.1, 1e-15); /* a dependent parameter follows its override */
    int idx[3] = {bg_model_state_index(model, "p1"), bg_model_state_index(model, "p2"),
                  bg_model_state_index(model, "q")};
    CHECK(idx[0] >= 0 && idx[1] >= 0 && idx[2] >= 0);
    if (idx[0] < 0 || idx[1] < 0 || idx[2] < 0) goto done;

    BgWork *work = bg_work_new(model);
    double *jac = calloc((size_t)model->jac_nnz + 1, sizeof(double));
    for (int trial = 0; trial < 40; trial++) {
        double t = uniform(0, 10), y[3], mine[3], expected[3], ydot[3];
        for (int s = 0; s < 3; s++) mine[s] = uniform(-2, 2);
        for (int s = 0; s < 3; s++) y[idx[s]] = mine[s];
        CHECK(bg_model_eval_rates(model, t, y, ydot) == BG_OK);
        two_mass_rates(param, t, mine, expected);
        for (int s = 0; s < 3; s++)
            CHECK_NEAR(ydot[idx[s]], expected[s], 1e-12 * (1 + fabs(expected[s])));
        /* the row's H reads the parameters as overridden (the row tape is not folded) */
        double row[16], p1 = mine[0], p2 = mine[1], q = mine[2];
        double energy = p1 * p1 / (2 * 1.5) + p2 * p2 / (2 * 0.9) + 3 * q * q / 2 + 1.1 * q * q * q * q / 4;
        CHECK(model->n_columns <= 16 && bg_model_eval_row(model, t, y, row) == BG_OK);
        int column_h = bg_model_column_index(model, "H");
        CHECK(column_h >= 0);
        if (column_h >= 0) CHECK_NEAR(row[column_h], energy, 1e-12 * (1 + energy));

        /* Jacobian vs central differences of the hand-coded rates: truncation error is
         * O(h^2 * f''') ~ 1e-10 for h = 1e-5 at these magnitudes, rounding O(eps/h) ~ 1e-11. */
        CHECK(bg_work_jacobian(model, work, t, y, jac) == 0);
        double dense[3][3] = {{0}};
        for (int c = 0; c < 3; c++)
            for (int k = model->jac_colptr[c]; k < model->jac_colptr[c + 1]; k++)
                dense[model->jac_rows[k]][c] = jac[k];
        for (int c = 0; c < 3; c++) {
            double plus[3], minus[3], fp[3], fm[3], h = 1e-5;
            memcpy(plus, mine, sizeof plus);
            memcpy(minus, mine, sizeof minus);
            plus[c] += h;
            minus[c] -= h;
            two_mass_rates(param, t, plus, fp);
            two_mass_rates(param, t, minus, fm);
            for (int r = 0; r < 3; r++)
                CHECK_NEAR(dense[idx[r]][idx[c]], (fp[r] - fm[r]) / (2 * h), 1e-7);
        }
    }
    free(jac);
    bg_work_free(work);
done:
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

static void test_bad_settings(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(two_mass, strlen(two_mass), "model.xml", diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    CHECK(system != NULL);
    if (system) {
        BgSetting unknown = {"mass", 1.0};
        CHECK(bg_model_compile(system, &unknown, 1, NULL, 0, diags) == NULL);
        int found = 0;
        for (int i = 0; i < bg_diags_count(diags); i++)
            if (strstr(bg_diags_get(diags, i)->message, "unknown parameter 'mass'")) found = 1;
        CHECK(found);
        BgSetting state_as_param = {"q", 1.0};
        CHECK(bg_model_compile(system, &state_as_param, 1, NULL, 0, diags) == NULL);
        BgSetting bad_init = {"m1", 1.0};
        CHECK(bg_model_compile(system, NULL, 0, &bad_init, 1, diags) == NULL);
        BgSetting good_init = {"q", 0.25};
        BgModel *model = bg_model_compile(system, NULL, 0, &good_init, 1, diags);
        CHECK(model != NULL);
        if (model) CHECK_NEAR(bg_model_initial_state(model)[bg_model_state_index(model, "q")], 0.25, 0);
        bg_model_free(model);
    }
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

static void test_long_chain(void)
{
    int stages = 100000;
    char *text = stage_chain_text(stages, 0);
    BgDiags *diags = bg_diags_new();
    BgGraph *graph;
    BgSystem *system;
    BgModel *model = compile_text(text, &graph, &system, NULL, 0, diags);
    CHECK_MSG(model != NULL, "100000-stage chain did not compile");
    if (!model) print_diags(diags);
    bg_system_free(system); /* the model keeps what it needs */
    bg_graph_free(graph);
    system = NULL;
    graph = NULL;
    if (model) {
        CHECK(bg_model_n_states(model) == 2 * stages);
        /* each rate depends on a few neighbours only: the pattern stays sparse */
        CHECK_MSG(model->jac_nnz < 6 * 2 * stages, "jacobian has %d entries", model->jac_nnz);
        double *y = calloc((size_t)2 * stages, sizeof(double)), *ydot = calloc((size_t)2 * stages, sizeof(double));
        CHECK(bg_model_eval_rates(model, 0.5, y, ydot) == BG_OK);
        /* at rest with y = 0 only the first mass feels the force: dp0/dt = sin(0.5) */
        CHECK_NEAR(ydot[bg_model_state_index(model, "M0")], sin(0.5), 1e-15);
        CHECK_NEAR(ydot[bg_model_state_index(model, "M1")], 0.0, 0);
        free(y);
        free(ydot);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
    free(text);
}


/* E's row of the iteration matrix, -(dP/dy_j + cj dP/dy'_j) with P = P_supply - P_diss: by
 * hand on the two-mass model (P = F0 cos(t) v1 - (c v2 + c v2^3) v2, v = p/m), and against
 * central differences of the power in y and y' on a model whose power reads a rate (a C in
 * derivative causality). */
static void test_audit_jacobian(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph;
    BgSystem *system;
    BgModel *model = compile_text(two_mass, &graph, &system, NULL, 0, diags);
    CHECK_MSG(model != NULL, "two-mass model did not compile");
    if (model) {
        int p1 = bg_model_state_index(model, "p1"), p2 = bg_model_state_index(model, "p2");
        /* P reads p1 and p2, not q: two columns, sorted */
        CHECK(model->audit_jac_nnz == 2);
        if (model->audit_jac_nnz == 2) {
            CHECK(model->audit_jac_columns[0] == (p1 < p2 ? p1 : p2));
            CHECK(model->audit_jac_columns[1] == (p1 < p2 ? p2 : p1));
        }
        BgWork *work = bg_work_new(model);
        double y[3], yp[3] = {0.3, -0.2, 0.1}, values[2] = {0};
        for (int trial = 0; trial < 10 && model->audit_jac_nnz == 2; trial++) {
            double t = uniform(0, 10), cj = uniform(1, 1e3);
            for (int i = 0; i < 3; i++) y[i] = uniform(-2, 2);
            CHECK(bg_work_audit_jacobian(model, work, t, y, yp, cj, values) == 0);
            double v2 = y[p2] / 0.7;
            double want_p1 = -0.9 * cos(t) / 1.5;
            double want_p2 = (2 * 0.4 * v2 + 4 * 0.4 * v2 * v2 * v2) / 0.7;
            int k1 = model->audit_jac_columns[0] == p1 ? 0 : 1;
            CHECK_NEAR(values[k1], want_p1, 1e-13 * (1 + fabs(want_p1)));
            CHECK_NEAR(values[1 - k1], want_p2, 1e-13 * (1 + fabs(want_p2)));
        }
        bg_work_free(work);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);

    graph = bg_graph_load(th_path("tests/models/audit_rate.xml"), diags);
    system = graph ? bg_system_build(graph, diags) : NULL;
    model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK_MSG(model != NULL, "audit_rate.xml did not compile");
    if (!model) print_diags(diags);
    if (model) {
        int reads_rate = 0;
        ExTapeView view;
        ex_tape_view(model->audit_tape, &view);
        for (int i = 0; i < view.n_vars; i++) reads_rate |= model->audit_var_is_rate[i];
        CHECK_MSG(reads_rate, "audit_rate.xml: the power reads no rate");
        int n = model->n_unknowns, nnz = model->audit_jac_nnz;
        BgWork *work = bg_work_new(model);
        double *y = calloc((size_t)n + 1, sizeof(double));
        double *yp = calloc((size_t)n + 1, sizeof(double));
        double *values = calloc((size_t)nnz + 1, sizeof(double));
        for (int trial = 0; trial < 10; trial++) {
            double t = uniform(0, 3), cj = uniform(1, 100), h = 1e-6, power[2];
            for (int i = 0; i < n; i++) y[i] = uniform(-1, 1), yp[i] = uniform(-1, 1);
            CHECK(bg_work_audit_jacobian(model, work, t, y, yp, cj, values) == 0);
            for (int k = 0; k < nnz; k++) {
                int j = model->audit_jac_columns[k];
                double slope[2]; /* in y_j, in y'_j */
                for (int which = 0; which < 2; which++) {
                    double *at = which ? &yp[j] : &y[j], saved = *at, up, down;
                    *at = saved + h;
                    bg_work_audit(model, work, t, y, yp, power);
                    up = power[0] - power[1];
                    *at = saved - h;
                    bg_work_audit(model, work, t, y, yp, power);
                    down = power[0] - power[1];
                    *at = saved;
                    slope[which] = (up - down) / (2 * h);
                }
                double want = -(slope[0] + cj * slope[1]);
                CHECK_NEAR(values[k], want, 1e-6 * (1 + fabs(want)));
            }
        }
        free(y);
        free(yp);
        free(values);
        bg_work_free(work);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

void suite_model(void)
{
    test_rates_and_jacobian();
    test_audit_jacobian();
    test_bad_settings();
    test_long_chain();
}
