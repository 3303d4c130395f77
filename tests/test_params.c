/* Runtime parameters (bg_model_compile_runtime, bg_model_set_param): a model compiled once
 * and then given new parameter values must be the model compiled afresh with those values.
 *
 * The reference is always a compile of its own, never the changed model's earlier output:
 *   - against bg_model_compile_runtime with the values as overrides (-p): the same expressions
 *     read the same numbers, so rates, Jacobian (pattern and values), residual, row, audit
 *     and initial state must be equal bit for bit, and so must a whole run (the solver makes
 *     the same decisions on the same bits);
 *   - against bg_model_compile (folded) with the values as overrides: folding evaluates the
 *     parameter-only subexpressions once and may regroup constants (2*(k*x) -> (2k)*x), a few
 *     roundings of difference in expressions of a handful of operations, so values are
 *     compared to 1e-12 relative to max(1, |value|) — 10^4 ulps of margin, while a parameter
 *     left at its old value moves them by 1e-2 or more. The folded pattern may be smaller (an
 *     entry that folds to 0 is dropped), so Jacobians are compared as dense matrices.
 * Derived parameters follow the ones they are made of (checked against the expression they
 * stand for, evaluated here), and what compile refuses, set_param refuses, leaving the model
 * as it was. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "../libbond/model.h"
#include "harness.h"
#include "support.h"

#define FOLD_RTOL 1e-12 /* see the header comment */

typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
} Loaded;

static void loaded_free(Loaded *l)
{
    bg_system_free(l->system);
    bg_graph_free(l->graph);
    bg_diags_free(l->diags);
    memset(l, 0, sizeof *l);
}

/* Loads a file (relative to the repository) or, when text is not NULL, that text. */
static int load(Loaded *l, const char *relative, const char *text)
{
    memset(l, 0, sizeof *l);
    l->diags = bg_diags_new();
    l->graph = text ? bg_graph_load_memory(text, strlen(text), relative, l->diags)
                    : bg_graph_load(th_path(relative), l->diags);
    if (l->graph) l->system = bg_system_build(l->graph, l->diags);
    CHECK_MSG(l->system != NULL, "%s: did not load and build", relative);
    if (!l->system) print_diags(l->diags);
    return l->system != NULL;
}

static BgModel *compile(const Loaded *l, const BgSetting *params, int n, int runtime)
{
    BgModel *model = runtime
                         ? bg_model_compile_runtime(l->system, params, NULL, n, NULL, 0, l->diags)
                         : bg_model_compile(l->system, params, n, NULL, 0, l->diags);
    CHECK_MSG(model != NULL, "compile (%s) failed", runtime ? "runtime" : "folded");
    if (!model) print_diags(l->diags);
    return model;
}

/* got == want: bit for bit when exact (NaN equal to NaN), else within FOLD_RTOL. */
static int same(double got, double want, int exact)
{
    if (isnan(got) || isnan(want)) return isnan(got) && isnan(want);
    if (exact) return memcmp(&got, &want, sizeof got) == 0 || (got == 0 && want == 0 && exact == 2);
    return fabs(got - want) <= FOLD_RTOL * fmax(1, fabs(want));
}

static int count_differences(const char *tag, const char *what, const double *got,
                             const double *want, int n, int exact)
{
    int differ = 0;
    for (int i = 0; i < n; i++)
        if (!same(got[i], want[i], exact)) {
            if (differ++ < 3)
                fprintf(stderr, "    %s: %s[%d] = %.17g, fresh compile %.17g\n", tag, what, i,
                        got[i], want[i]);
        }
    return differ;
}

/* The Jacobian of model at a point as a dense n x n matrix (entries off the pattern 0). */
static int dense_jacobian(const BgModel *model, BgWork *work, double t, const double *y,
                          const double *yp, double cj, double *dense)
{
    int n = model->explicit_ode ? model->n_states : model->n_unknowns;
    int nnz = model->explicit_ode ? model->jac_nnz : model->dae_nnz;
    const int *colptr = model->explicit_ode ? model->jac_colptr : model->dae_colptr;
    const int *rows = model->explicit_ode ? model->jac_rows : model->dae_rows;
    double *values = calloc((size_t)nnz + 1, sizeof *values);
    if (!values) return -1;
    int status = model->explicit_ode ? bg_work_jacobian(model, work, t, y, values)
                                     : bg_work_dae_jacobian(model, work, t, y, yp, cj, values);
    memset(dense, 0, (size_t)n * (size_t)n * sizeof *dense);
    for (int c = 0; c < n; c++)
        for (int k = colptr[c]; k < colptr[c + 1]; k++) dense[(size_t)rows[k] * n + c] = values[k];
    free(values);
    return status;
}

/* Everything a run evaluates, of changed against fresh at a few points near the initial
 * state: exact (bit for bit, same pattern) or within FOLD_RTOL (dense). */
static void compare_models(const char *tag, const BgModel *changed, const BgModel *fresh, int exact)
{
    CHECK_MSG(changed->n_unknowns == fresh->n_unknowns && changed->n_columns == fresh->n_columns &&
                  changed->explicit_ode == fresh->explicit_ode,
              "%s: the models differ in shape", tag);
    if (changed->n_unknowns != fresh->n_unknowns || changed->n_columns != fresh->n_columns ||
        changed->explicit_ode != fresh->explicit_ode)
        return;
    int n = changed->n_unknowns, nc = changed->n_columns;
    CHECK_MSG(count_differences(tag, "y0", bg_model_initial_state(changed),
                                bg_model_initial_state(fresh), n, exact) == 0,
              "%s: initial state differs", tag);
    for (int p = 0; p < bg_model_n_params(fresh); p++) {
        double got = NAN, want = NAN;
        bg_model_param(changed, bg_model_param_name(fresh, p), &got);
        bg_model_param(fresh, bg_model_param_name(fresh, p), &want);
        CHECK_MSG(same(got, want, exact), "%s: parameter %s = %.17g, fresh compile %.17g", tag,
                  bg_model_param_name(fresh, p), got, want);
    }
    if (exact && changed->explicit_ode) {
        CHECK_MSG(changed->jac_nnz == fresh->jac_nnz &&
                      memcmp(changed->jac_rows, fresh->jac_rows,
                             (size_t)fresh->jac_nnz * sizeof(int)) == 0,
                  "%s: the Jacobian's pattern differs", tag);
    }
    BgWork *wc = bg_work_new(changed), *wf = bg_work_new(fresh);
    size_t size = (size_t)n * (size_t)n + 4 * (size_t)nc + 8 * (size_t)n + 8;
    double *buf = calloc(size, sizeof *buf);
    CHECK(wc && wf && buf);
    if (!wc || !wf || !buf) goto done;
    double *y = buf, *yp = y + n, *got = yp + n, *want = got + nc + n, *dense_c = want + nc + n;
    double *dense_f = calloc((size_t)n * (size_t)n + 1, sizeof *dense_f);
    uint64_t seed = 0x9E3779B97F4A7C15u;
    int differ = 0;
    for (int trial = 0; trial < 3 && dense_f; trial++) {
        double t = 0.37 * trial;
        for (int i = 0; i < n; i++) {
            y[i] = bg_model_initial_state(fresh)[i] + xorshift_uniform(&seed, -0.2, 0.2);
            yp[i] = xorshift_uniform(&seed, -1, 1);
        }
        double cj = 3.5;
        int status_c, status_f;
        if (fresh->explicit_ode) {
            status_c = bg_work_rates(changed, wc, t, y, got);
            status_f = bg_work_rates(fresh, wf, t, y, want);
            differ += count_differences(tag, "rate", got, want, fresh->n_states, exact);
        } else {
            status_c = bg_work_residual(changed, wc, t, y, yp, got);
            status_f = bg_work_residual(fresh, wf, t, y, yp, want);
            differ += count_differences(tag, "residual", got, want, n, exact);
        }
        differ += status_c != status_f;
        int m = fresh->explicit_ode ? fresh->n_states : n;
        status_c = dense_jacobian(changed, wc, t, y, yp, cj, dense_c);
        status_f = dense_jacobian(fresh, wf, t, y, yp, cj, dense_f);
        differ += status_c != status_f;
        differ += count_differences(tag, "jacobian", dense_c, dense_f, m * m, exact ? 2 : 0);
        status_c = bg_work_row(changed, wc, t, y, yp, got);
        status_f = bg_work_row(fresh, wf, t, y, yp, want);
        differ += status_c != status_f;
        differ += count_differences(tag, "row", got, want, nc, exact);
        if (changed->audit_tape && fresh->audit_tape) {
            bg_work_audit(changed, wc, t, y, yp, got);
            bg_work_audit(fresh, wf, t, y, yp, want);
            differ += count_differences(tag, "audit", got, want, 2, exact);
        }
    }
    CHECK_MSG(dense_f && differ == 0, "%s: %d values differ from a fresh compile", tag, differ);
    free(dense_f);
done:
    free(buf);
    bg_work_free(wc);
    bg_work_free(wf);
}

/* Compiles file once (runtime) with its own values, sets the given ones, and compares with a
 * fresh runtime compile (exact) and a fresh folded one (FOLD_RTOL). Returns the changed
 * model (caller frees) for further checks, or NULL. */
static BgModel *check_set(const char *tag, const Loaded *l, const BgSetting *set, int n_set)
{
    BgModel *changed = compile(l, NULL, 0, 1);
    if (!changed) return NULL;
    for (int k = 0; k < n_set; k++) {
        int status = bg_model_set_param(changed, set[k].name, set[k].value, l->diags);
        CHECK_MSG(status == 0, "%s: bg_model_set_param(%s) refused", tag, set[k].name);
        if (status) print_diags(l->diags);
    }
    BgModel *fresh = compile(l, set, n_set, 1), *folded = compile(l, set, n_set, 0);
    char what[200];
    snprintf(what, sizeof what, "%s vs runtime compile", tag);
    if (fresh) compare_models(what, changed, fresh, 1);
    snprintf(what, sizeof what, "%s vs folded compile", tag);
    if (folded) compare_models(what, changed, folded, 0);
    bg_model_free(fresh);
    bg_model_free(folded);
    return changed;
}

static void test_msd(void)
{
    Loaded l;
    if (!load(&l, "tests/models/msd.xml", NULL)) return;
    /* every parameter new, the inits x0 and p0 among them */
    const BgSetting set[] = {{"m", 3},   {"k", 5},     {"b", 0.7},
                             {"F0", -2}, {"x0", 0.25}, {"p0", -0.5}};
    BgModel *model = check_set("msd", &l, set, 6);
    if (model) {
        /* the initial state is the new inits: p = p0, x = x0 (independent values) */
        int ip = bg_model_state_index(model, "p"), ix = bg_model_state_index(model, "x");
        CHECK(ip >= 0 && ix >= 0);
        if (ip >= 0 && ix >= 0) {
            CHECK_NEAR(bg_model_initial_state(model)[ip], -0.5, 0);
            CHECK_NEAR(bg_model_initial_state(model)[ix], 0.25, 0);
        }
        /* dp/dt at the start from the physics: F0 - x/C - b p/m with C = 1/k */
        double ydot[2];
        CHECK(bg_model_eval_rates(model, 0, bg_model_initial_state(model), ydot) == BG_OK);
        if (ip >= 0 && ix >= 0) {
            CHECK_NEAR(ydot[ip], -2 - 5 * 0.25 - 0.7 * -0.5 / 3, 1e-14);
            CHECK_NEAR(ydot[ix], -0.5 / 3, 1e-15);
        }
    }
    bg_model_free(model);
    loaded_free(&l);
}

static void test_other_models(void)
{
    static const struct {
        const char *file;
        BgSetting set[3];
        int n;
    } cases[] = {
        {"tests/models/rlc.xml", {{"V", 7}, {"L", 0.25}, {"Cap", 0.05}}, 3},
        {"tests/models/driven_oscillator.xml", {{"k", 3}, {"w", 2.5}, {"x0", -0.3}}, 3},
        {"tests/models/dcmotor.xml", {{NULL, 0}}, 0},
        {"tests/models/tfchain.xml", {{NULL, 0}}, 0},
        {"tests/models/lever.xml", {{NULL, 0}}, 0},
        {"tests/models/derivative_two_i.xml", {{NULL, 0}}, 0},
        {"tests/models/rc_parallel.xml", {{NULL, 0}}, 0},
    };
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        Loaded l;
        if (!load(&l, cases[c].file, NULL)) continue;
        BgSetting set[3];
        int n = cases[c].n;
        memcpy(set, cases[c].set, sizeof set);
        /* the files without a case: their first non-derived parameters, scaled by 1.3 */
        if (n == 0) {
            BgModel *probe = compile(&l, NULL, 0, 1);
            for (int p = 0; probe && p < bg_model_n_params(probe) && n < 3; p++) {
                if (bg_model_param_derived(probe, p)) continue;
                double value;
                bg_model_param(probe, bg_model_param_name(probe, p), &value);
                set[n++] = (BgSetting){bg_model_param_name(probe, p), 1.3 * value + 0.1};
            }
            /* names stay valid while the probe lives: copy them */
            static char names[3][64];
            for (int k = 0; k < n; k++) {
                snprintf(names[k], sizeof names[k], "%s", set[k].name);
                set[k].name = names[k];
            }
            bg_model_free(probe);
        }
        CHECK_MSG(n > 0, "%s: no parameter to set", cases[c].file);
        bg_model_free(check_set(cases[c].file, &l, set, n));
        loaded_free(&l);
    }
}

/* A DAE whose resistances are parameters, one derived: the inertia sets the flow at j1, and
 * of r2 and r3 in parallel at j0 one must set the effort the other reads (an algebraic loop
 * the solver keeps as an unknown). */
static const char dae_text[] = "<bondgraph>\n"
                               "  <parameter name=\"R1\" value=\"1\"/>\n"
                               "  <parameter name=\"R2\" value=\"2\"/>\n"
                               "  <parameter name=\"R3\" value=\"1.5*R2\"/>\n"
                               "  <parameter name=\"L0\" value=\"0.5\"/>\n"
                               "  <parameter name=\"q0\" value=\"0.1\"/>\n"
                               "  <Se id=\"u1\" effort=\"1\"/>\n"
                               "  <one id=\"j1\"/>\n"
                               "  <R id=\"r1\" resistance=\"R1\"/>\n"
                               "  <zero id=\"j0\"/>\n"
                               "  <R id=\"r2\" resistance=\"R2\"/>\n"
                               "  <R id=\"r3\" resistance=\"R3\"/>\n"
                               "  <I id=\"l0\" inertance=\"L0\" state=\"q\" init=\"2*q0\"/>\n"
                               "  <bond id=\"b1\" from=\"u1\" to=\"j1\"/>\n"
                               "  <bond id=\"b2\" from=\"j1\" to=\"r1\"/>\n"
                               "  <bond id=\"b3\" from=\"j1\" to=\"j0\"/>\n"
                               "  <bond id=\"b4\" from=\"j0\" to=\"r2\"/>\n"
                               "  <bond id=\"b5\" from=\"j0\" to=\"r3\"/>\n"
                               "  <bond id=\"b6\" from=\"j1\" to=\"l0\"/>\n"
                               "</bondgraph>\n";

static void test_derived_and_dae(void)
{
    Loaded l;
    if (!load(&l, "derived.xml", dae_text)) return;
    const BgSetting set[] = {{"R1", 4}, {"R2", 0.7}, {"L0", 2}, {"q0", -0.4}};
    BgModel *model = check_set("derived", &l, set, 4);
    if (model) {
        CHECK_MSG(!model->explicit_ode && model->n_unknowns > model->n_states,
                  "derived: not a DAE (%d unknowns, %d states)", model->n_unknowns,
                  model->n_states);
        double r3 = 0, r2 = 0;
        CHECK(bg_model_param(model, "R3", &r3) == 0 && bg_model_param(model, "R2", &r2) == 0);
        CHECK_NEAR(r3, 1.5 * 0.7, 0); /* 1.5*R2, one rounding: the same as here */
        int iq = bg_model_state_index(model, "q");
        CHECK(iq >= 0);
        if (iq >= 0) CHECK_NEAR(bg_model_initial_state(model)[iq], 2 * -0.4, 0);
        int p3 = -1;
        for (int p = 0; p < bg_model_n_params(model); p++)
            if (strcmp(bg_model_param_name(model, p), "R3") == 0) p3 = p;
        CHECK(p3 >= 0 && bg_model_param_derived(model, p3) == 1);
        CHECK(bg_model_param_derived(model, 0) == 0);
        CHECK(bg_model_param_derived(model, -1) == -1);
        /* a derived parameter and an unknown one are refused, the model unchanged */
        BgDiags *diags = bg_diags_new();
        CHECK(bg_model_set_param(model, "R3", 9, diags) == -1);
        CHECK(bg_diags_errors(diags) == 1 && strstr(bg_diags_get(diags, 0)->message, "derived"));
        CHECK(bg_model_set_param(model, "R4", 9, diags) == -1);
        CHECK(bg_diags_errors(diags) == 2 &&
              strstr(bg_diags_get(diags, 1)->message, "unknown parameter 'R4'"));
        CHECK(bg_model_set_param(model, "R2", NAN, NULL) == -1);
        CHECK(bg_model_param(model, "R3", &r3) == 0 && r3 == 1.5 * 0.7);
        bg_diags_free(diags);
    }
    bg_model_free(model);
    /* an override by expression makes a parameter derived too */
    const BgSetting by_expr[] = {{"R1", 0}};
    const char *const exprs[] = {"R2/4"};
    model = bg_model_compile_runtime(l.system, by_expr, exprs, 1, NULL, 0, l.diags);
    CHECK(model != NULL);
    if (model) {
        CHECK(bg_model_set_param(model, "R2", 3, NULL) == 0);
        double r1 = 0, r3 = 0;
        CHECK(bg_model_param(model, "R1", &r1) == 0 && r1 == 3.0 / 4);
        CHECK(bg_model_param(model, "R3", &r3) == 0 && r3 == 1.5 * 3);
        CHECK(bg_model_set_param(model, "R1", 3, NULL) == -1);
    }
    bg_model_free(model);
    loaded_free(&l);
}

/* Fig. 4: the snakeboard's parameters reach the parts through <set name="kw" value="kw"/>,
 * derived parameters of the instances, and its inits read parameters (phi0). */
static void test_fig4(void)
{
    Loaded l;
    if (!load(&l, "graphs/fig4.xml", NULL)) return;
    const BgSetting set[] = {{"m", 5}, {"kw", 3.5}, {"phi0", 0.45}, {"Jt", 0.3}, {"a", 1.2}};
    BgModel *model = check_set("fig4", &l, set, 5);
    if (model) {
        /* every instance copy of kw and phi0 follows */
        int n_derived = 0, n_followed = 0;
        for (int p = 0; p < bg_model_n_params(model); p++) {
            if (!bg_model_param_derived(model, p)) continue;
            n_derived++;
            const char *name = bg_model_param_name(model, p), *dot = strrchr(name, '.');
            double value = 0;
            bg_model_param(model, name, &value);
            if (dot && strcmp(dot + 1, "kw") == 0) n_followed += value == 3.5;
            if (dot && strcmp(dot + 1, "phi0") == 0) n_followed += value == 0.45;
        }
        CHECK_MSG(n_derived > 0 && n_followed >= 2, "fig4: %d derived, %d followed", n_derived,
                  n_followed);
        /* a run after set_param is a fresh compile's run, row for row, bit for bit */
        BgModel *fresh = compile(&l, set, 5, 1);
        Rows got, want;
        BgStatus s1 = simulate_rows(model, 3, 0.01, 1e-8, 1e-10, &got, NULL, l.diags);
        BgStatus s2 =
            fresh ? simulate_rows(fresh, 3, 0.01, 1e-8, 1e-10, &want, NULL, l.diags) : BG_ERR_USAGE;
        CHECK(s1 == BG_OK && s2 == BG_OK);
        if (s1 == BG_OK && s2 == BG_OK) {
            CHECK(got.n_rows == want.n_rows && got.n_rows == 301);
            size_t cells = (size_t)want.n_rows * (size_t)want.n_columns;
            CHECK_MSG(got.n_rows == want.n_rows &&
                          memcmp(got.data, want.data, cells * sizeof(double)) == 0,
                      "fig4: the run after set_param differs from a fresh compile's");
        }
        free(got.data);
        free(want.data);
        bg_model_free(fresh);
    }
    bg_model_free(model);
    loaded_free(&l);
}

/* A coupling whose modulus is a parameter at 0 keeps its place in the pattern, so that setting
 * it later gives the model compiled with that value; the folded model drops it. */
static const char coupling_text[] = "<bondgraph>\n"
                                    "  <parameter name=\"g\" value=\"0\"/>\n"
                                    "  <I id=\"m1\" inertance=\"1\" state=\"p1\" init=\"1\"/>\n"
                                    "  <I id=\"m2\" inertance=\"2\" state=\"p2\"/>\n"
                                    "  <GY id=\"gy\" modulus=\"g\"/>\n"
                                    "  <bond id=\"b1\" from=\"m1\" to=\"gy\"/>\n"
                                    "  <bond id=\"b2\" from=\"gy\" to=\"m2\"/>\n"
                                    "</bondgraph>\n";

static void test_pattern(void)
{
    Loaded l;
    if (!load(&l, "coupling.xml", coupling_text)) return;
    BgModel *runtime = compile(&l, NULL, 0, 1), *folded = compile(&l, NULL, 0, 0);
    if (runtime && folded) {
        /* two states coupled through g: the full 2x2 pattern, however g is */
        CHECK_MSG(runtime->jac_nnz == 4, "runtime pattern: %d entries", runtime->jac_nnz);
        CHECK_MSG(folded->jac_nnz == 2, "folded pattern at g = 0: %d entries", folded->jac_nnz);
        const BgSetting set[] = {{"g", 0.8}};
        bg_model_free(check_set("coupling", &l, set, 1));
        /* and the rates from the gyrator's law: dp1/dt = -g p2/2, dp2/dt = g p1 */
        CHECK(bg_model_set_param(runtime, "g", 0.8, NULL) == 0);
        double y[2] = {1, 0.5}, ydot[2];
        CHECK(bg_model_eval_rates(runtime, 0, y, ydot) == BG_OK);
        CHECK_NEAR(fabs(ydot[0]), 0.8 * 0.5 / 2, 1e-15);
        CHECK_NEAR(fabs(ydot[1]), 0.8 * 1, 1e-15);
        CHECK(ydot[0] * ydot[1] < 0); /* a gyrator turns one energy into the other */
    }
    bg_model_free(runtime);
    bg_model_free(folded);
    loaded_free(&l);
}

/* What compile refuses, set_param refuses, the model unchanged; a folded model refuses any. */
static void test_refusals(void)
{
    Loaded l;
    if (!load(&l, "tests/models/msd.xml", NULL)) return;
    BgModel *model = compile(&l, NULL, 0, 1), *folded = compile(&l, NULL, 0, 0);
    if (model && folded) {
        BgDiags *diags = bg_diags_new();
        double y0[2] = {bg_model_initial_state(model)[0], bg_model_initial_state(model)[1]};
        /* m is the inertance: 0 divides; k = 0 makes the capacitance 1/k infinite */
        CHECK(bg_model_set_param(model, "m", 0, diags) == -1);
        CHECK(bg_diags_errors(diags) == 1 &&
              strstr(bg_diags_get(diags, 0)->message, "inertance 'm'") &&
              strstr(bg_diags_get(diags, 0)->message, "divides"));
        CHECK(bg_model_set_param(model, "k", 0, diags) == -1);
        CHECK(bg_diags_errors(diags) == 2 &&
              strstr(bg_diags_get(diags, 1)->message, "capacitance '1/k'"));
        CHECK(bg_model_set_param(model, "p0", INFINITY, diags) == -1);
        CHECK(bg_model_set_param(folded, "k", 3, diags) == -1);
        CHECK(bg_diags_errors(diags) == 4 && strstr(bg_diags_get(diags, 3)->message, "folded"));
        double m = 0, k = 0;
        CHECK(bg_model_param(model, "m", &m) == 0 && m == 2);
        CHECK(bg_model_param(model, "k", &k) == 0 && k == 8);
        CHECK(bg_model_initial_state(model)[0] == y0[0] &&
              bg_model_initial_state(model)[1] == y0[1]);
        /* a state the caller gave keeps its value; the other follows its init */
        const BgSetting given[] = {{"x", 0.7}};
        BgModel *with_init = bg_model_compile_runtime(l.system, NULL, NULL, 0, given, 1, diags);
        CHECK(with_init != NULL);
        if (with_init) {
            int ix = bg_model_state_index(with_init, "x"),
                ip = bg_model_state_index(with_init, "p");
            CHECK(bg_model_set_param(with_init, "x0", 0.2, NULL) == 0 &&
                  bg_model_set_param(with_init, "p0", 0.9, NULL) == 0);
            CHECK(ix >= 0 && ip >= 0 && bg_model_initial_state(with_init)[ix] == 0.7 &&
                  bg_model_initial_state(with_init)[ip] == 0.9);
        }
        bg_model_free(with_init);
        /* and the model is still the one compiled with its file's values */
        BgModel *fresh = compile(&l, NULL, 0, 1);
        if (fresh) compare_models("msd after refusals", model, fresh, 1);
        bg_model_free(fresh);
        bg_diags_free(diags);
    }
    bg_model_free(model);
    bg_model_free(folded);
    loaded_free(&l);
}

/* The kernels read the parameters: the same code for every value, so a second compile with
 * other values loads the cached object instead of running the compiler. */
static void test_native_cache(void)
{
    char dir[] = "/tmp/bg_params_cacheXXXXXX";
    if (!mkdtemp(dir)) {
        CHECK_MSG(0, "mkdtemp failed");
        return;
    }
    SavedEnv cache = env_set("BG_CACHE_DIR", dir), native = env_set("BG_NATIVE", "1");
    Loaded l;
    if (load(&l, "tests/models/msd.xml", NULL)) {
        BgModel *first = compile(&l, NULL, 0, 1);
        const BgSetting set[] = {{"k", 3}, {"m", 7}};
        BgModel *second = compile(&l, set, 2, 1);
        if (first && second) {
            CHECK_MSG(first->native != NULL, "no native code: %s", first->native_why);
            CHECK_MSG(second->native && bg_native_cache_hit(second->native),
                      "the second compile ran the C compiler again");
            CHECK(first->native && second->native &&
                  strcmp(bg_native_path(first->native), bg_native_path(second->native)) == 0);
            /* and with the kernel, setting a value is the fresh compile */
            CHECK(bg_model_set_param(first, "k", 3, NULL) == 0 &&
                  bg_model_set_param(first, "m", 7, NULL) == 0);
            compare_models("msd native", first, second, 1);
        }
        bg_model_free(first);
        bg_model_free(second);
        loaded_free(&l);
    }
    env_restore(&native);
    env_restore(&cache);
    remove_dir(dir);
}

void suite_params(void)
{
    test_msd();
    test_other_models();
    test_derived_and_dae();
    test_fig4();
    test_pattern();
    test_refusals();
    test_native_cache();
}
