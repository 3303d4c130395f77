/* The language's sharp edges (issue 11, part 5): parameter overrides written as expressions
 * (bg_model_compile_with), "did you mean" in the messages about unknown names, and the
 * messages the loader gives for reserved columns, non-ASCII text and one-bond junctions.
 *
 * Expected values come from the numbers written here, worked by hand. */
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "../libbond/expr.h"
#include "harness.h"
#include "support.h"

/* ex_simplify: the printed forms the issue asks for, and the same function as before at random
 * points for random expressions (two evaluations of one function, 1e-12 relative: collected
 * coefficients may round differently). */
static const char *simplify_names[] = {"m", "r", "beta", "alpha2", "Jt", "x", "y", "Cap"};

static int simplify_resolve(void *user, const char *name, ExRefKind kind)
{
    (void)user;
    if (kind != EX_REF_NAME) return -1;
    for (int k = 0; k < 8; k++)
        if (strcmp(name, simplify_names[k]) == 0) return k;
    return -1;
}

static const char *simplify_name(void *user, int var)
{
    (void)user;
    return var >= 0 && var < 8 ? simplify_names[var] : "?";
}

static void check_simplified(ExPool *pool, const char *text, const char *wanted)
{
    ExNode node = ex_parse(pool, text, simplify_resolve, NULL, NULL);
    CHECK_MSG(node != EX_NONE, "cannot parse %s", text);
    if (node == EX_NONE) return;
    char *out = ex_print(pool, ex_simplify(pool, node), simplify_name, NULL);
    CHECK_MSG(out && strcmp(out, wanted) == 0, "simplify(%s) = %s, expected %s", text,
              out ? out : "(null)", wanted);
    bg_free(out);
}

/* A random expression of depth up to depth over the 8 variables. */
static ExNode random_expr(ExPool *pool, uint64_t *seed, int depth)
{
    int pick = (int)xorshift_uniform(seed, 0, depth > 0 ? 9 : 3);
    if (pick == 0) return ex_var(pool, (int)xorshift_uniform(seed, 0, 8));
    if (pick == 1) return ex_const(pool, (double)(int)xorshift_uniform(seed, 1, 5));
    if (pick == 2) return ex_var(pool, (int)xorshift_uniform(seed, 0, 8));
    ExNode a = random_expr(pool, seed, depth - 1), b = random_expr(pool, seed, depth - 1);
    switch (pick) {
    case 3: return ex_add(pool, a, b);
    case 4: return ex_sub(pool, a, b);
    case 5: return ex_mul(pool, a, b);
    case 6: return ex_div(pool, a, ex_add(pool, b, ex_const(pool, 20))); /* away from 0 */
    case 7: return ex_binary(pool, EX_POW, a, ex_const(pool, (int)xorshift_uniform(seed, -2, 3)));
    default: return ex_unary(pool, EX_SIN, a);
    }
}

static void test_simplify(void)
{
    ExPool *pool = ex_pool_new();
    check_simplified(pool, "m*r/beta*alpha2/(Jt*m)", "r*alpha2/(beta*Jt)");
    check_simplified(pool, "x + 2*x", "3*x");
    check_simplified(pool, "2*x^2/(2*(Cap + y))^2", "x^2/(2*(Cap + y)^2)");
    check_simplified(pool, "x/y*y", "x");
    check_simplified(pool, "x - x", "0");
    check_simplified(pool, "-(x*y)/(-y)", "x");
    check_simplified(pool, "sin(m*x/m)", "sin(x)");
    check_simplified(pool, "(x + y)*(x + y)/(x + y)", "x + y");
    uint64_t seed = 42;
    double vars[8];
    for (int trial = 0; trial < 500; trial++) {
        ExNode node = random_expr(pool, &seed, 4), simple = ex_simplify(pool, node);
        for (int point = 0; point < 3; point++) {
            for (int k = 0; k < 8; k++) vars[k] = xorshift_uniform(&seed, 0.5, 2);
            double before = ex_eval(pool, node, vars), after = ex_eval(pool, simple, vars);
            if (!isfinite(before)) continue;
            CHECK_MSG(fabs(before - after) <= 1e-12 * (1 + fabs(before)),
                      "trial %d: %.17g before, %.17g simplified", trial, before, after);
        }
    }
    ex_pool_free(pool);
}

void suite_lang(void);

/* m, k and k2 = 2 k (a file-side dependency), on a mass-spring chain whose state needs none of
 * them to compile. */
static const char spring_model[] = "<bondgraph>\n"
                                   "  <parameter name='m' value='2'/>\n"
                                   "  <parameter name='k' value='8'/>\n"
                                   "  <parameter name='k2' value='2*k'/>\n"
                                   "  <parameter name='damping' value='0.5'/>\n"
                                   "  <one id='v'/>\n"
                                   "  <I id='mass' inertance='m' state='p'/>\n"
                                   "  <C id='spring' capacitance='1/k2' state='x'/>\n"
                                   "  <R id='damper' resistance='damping'/>\n"
                                   "  <bond id='b1' from='v' to='mass'/>\n"
                                   "  <bond id='b2' from='v' to='spring'/>\n"
                                   "  <bond id='b3' from='v' to='damper'/>\n"
                                   "</bondgraph>\n";

typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
} Compiled;

static void compile_with(const char *text, const BgSetting *params, const char *const *exprs,
                         int n_params, Compiled *out)
{
    out->diags = bg_diags_new();
    out->graph = bg_graph_load_memory(text, strlen(text), "model.xml", out->diags);
    out->system = out->graph ? bg_system_build(out->graph, out->diags) : NULL;
    out->model = out->system ? bg_model_compile_with(out->system, params, exprs, n_params, NULL,
                                                     0, out->diags)
                             : NULL;
}

static void compiled_free(Compiled *c)
{
    bg_model_free(c->model);
    bg_system_free(c->system);
    bg_graph_free(c->graph);
    bg_diags_free(c->diags);
}

/* 1 if some diagnostic's message holds part. */
static int has_message(const BgDiags *diags, const char *part)
{
    for (int i = 0; i < bg_diags_count(diags); i++)
        if (strstr(bg_diags_get(diags, i)->message, part)) return 1;
    return 0;
}

static double param_of(const BgModel *model, const char *name)
{
    double value = NAN;
    if (!model || bg_model_param(model, name, &value) < 0) return NAN;
    return value;
}

static void test_override_expressions(void)
{
    Compiled c;
    /* k = 3 m = 6 from the file's m = 2; k2 follows its new k: 12 */
    BgSetting k_from_m[] = {{"k", 0}};
    const char *k_expr[] = {"3*m"};
    compile_with(spring_model, k_from_m, k_expr, 1, &c);
    CHECK_NEAR(param_of(c.model, "k"), 6, 0);
    CHECK_NEAR(param_of(c.model, "k2"), 12, 0);
    compiled_free(&c);

    /* m uses k, which the file declares after it: the order follows the overrides; and an
     * override by number (k = 5) is what m's expression sees: m = 5/4 + 1 */
    BgSetting both[] = {{"m", 0}, {"k", 5}};
    const char *both_exprs[] = {"k/4 + 1", NULL};
    compile_with(spring_model, both, both_exprs, 2, &c);
    CHECK_NEAR(param_of(c.model, "m"), 2.25, 0);
    CHECK_NEAR(param_of(c.model, "k2"), 10, 0);
    compiled_free(&c);

    /* a parameter the file derives may be set from one that depends on the others: damping =
     * k2 - m = 16 - 2 */
    BgSetting damping[] = {{"damping", 0}};
    const char *damping_expr[] = {"k2 - m"};
    compile_with(spring_model, damping, damping_expr, 1, &c);
    CHECK_NEAR(param_of(c.model, "damping"), 14, 0);
    compiled_free(&c);

    /* plain numbers through the same entry, with no expressions at all */
    BgSetting number[] = {{"k", 1.5}};
    compile_with(spring_model, number, NULL, 1, &c);
    CHECK_NEAR(param_of(c.model, "k2"), 3, 0);
    compiled_free(&c);
}

static void test_override_errors(void)
{
    static const struct {
        const char *name, *expr, *message;
    } cases[] = {
        {"k", "3*x", "parameter 'k' = '3*x': 'x' is not a parameter (column 3)"},
        {"k", "2*kk", "unknown parameter 'kk' (did you mean 'k' or 'k2'?) (column 3)"},
        {"k", "k + 1", "parameter 'k': its override uses itself"},
        {"k", "3*(", "unexpected end of expression (column 4)"},
        {"k", "flow(b1)", "flow(b1) is not a parameter"},
        {"k", "1/(m - 2)", "parameter 'k': the value given is inf"},
        {"kk", "1", "unknown parameter 'kk' (did you mean 'k' or 'k2'?); the parameters are "
                    "m, k, k2, damping"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        Compiled c;
        BgSetting setting = {cases[i].name, 0};
        compile_with(spring_model, &setting, &cases[i].expr, 1, &c);
        CHECK_MSG(!c.model && has_message(c.diags, cases[i].message),
                  "-p %s=%s: no error \"%s\"", cases[i].name, cases[i].expr, cases[i].message);
        if (c.model || !has_message(c.diags, cases[i].message)) print_diags(c.diags);
        compiled_free(&c);
    }
    /* a cycle through two overrides names both */
    Compiled c;
    BgSetting pair[] = {{"m", 0}, {"k", 0}};
    const char *pair_exprs[] = {"2*k", "m + 1"};
    compile_with(spring_model, pair, pair_exprs, 2, &c);
    CHECK(!c.model && has_message(c.diags, "parameter overrides make a cycle: m, k"));
    compiled_free(&c);
}

/* How many diagnostics of severity hold part, at line. */
static int count_diags(const BgDiags *diags, BgSeverity severity, int line, const char *part)
{
    int n = 0;
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *d = bg_diags_get(diags, i);
        n += d->severity == severity && d->line == line && strstr(d->message, part) != NULL;
    }
    return n;
}

/* An Se whose bond points into it keeps the convention (its effort is the bond's, with power
 * into the source) but says so once, at its line; drawn the usual way it says nothing. */
static void test_source_bond_into(void)
{
    static const char into[] = "<bondgraph>\n"
                               "  <Se id='u' effort='3'/>\n"
                               "  <R id='r' resistance='1'/>\n"
                               "  <bond id='b1' from='r' to='u'/>\n"
                               "</bondgraph>\n";
    static const char out_of[] = "<bondgraph>\n"
                                 "  <Se id='u' effort='3'/>\n"
                                 "  <R id='r' resistance='1'/>\n"
                                 "  <bond id='b1' from='u' to='r'/>\n"
                                 "</bondgraph>\n";
    Compiled c;
    compile_with(into, NULL, NULL, 0, &c);
    CHECK(c.model != NULL);
    CHECK(count_diags(c.diags, BG_WARNING, 2, "Se 'u': bond b1 points into the source") == 1);
    CHECK(bg_diags_count(c.diags) == 1);
    compiled_free(&c);
    compile_with(out_of, NULL, NULL, 0, &c);
    CHECK(c.model != NULL && bg_diags_count(c.diags) == 0);
    compiled_free(&c);
}

/* `bond equations`, self-contained: parameters in the order they use each other, with value
 * and unit; the signals; the equations; the outputs. (The units are consistent: k2 in N/m makes
 * k N/m, and push = k t v a force with v in m/s.) The equations are the hand derivation
 * of Se(push) -> 1 -> I(m), C(1/k2): dp/dt = push - k2 x_1, dx_1/dt = p/m. */
static const char print_model[] = "<bondgraph>\n"
                                  "  <parameter name='k2' value='2*k' unit='N/m'/>\n"
                                  "  <parameter name='m' value='2' unit='kg'/>\n"
                                  "  <parameter name='k' value='8'/>\n"
                                  "  <parameter name='v' value='1' unit='m/s'/>\n"
                                  "  <signal name='push' value='k*t*v'/>\n"
                                  "  <Se id='u' effort='push'/>\n"
                                  "  <one id='v'/>\n"
                                  "  <I id='mass' inertance='m' state='p'/>\n"
                                  "  <C id='spring' capacitance='1/k2' state='x_1'/>\n"
                                  "  <bond id='b1' from='u' to='v'/>\n"
                                  "  <bond id='b2' from='v' to='mass'/>\n"
                                  "  <bond id='b3' from='v' to='spring'/>\n"
                                  "  <output name='speed' value='flow(b2)'/>\n"
                                  "</bondgraph>\n";

static void test_print_all(void)
{
    Compiled c;
    compile_with(print_model, NULL, NULL, 0, &c);
    CHECK(c.system != NULL);
    if (!c.system) {
        print_diags(c.diags);
        compiled_free(&c);
        return;
    }
    char *text = bg_system_print_all(c.system, 0);
    /* k2 is declared first and uses k: k comes before it, m (used by nothing) after */
    CHECK_STR(text, "# parameters\n"
                    "k = 8\n"
                    "k2 = 2*k = 16 N/m\n"
                    "m = 2 kg\n"
                    "v = 1 m/s\n"
                    "# signals\n"
                    "push = k*t*v\n"
                    "# equations\n"
                    "d(p)/dt = push - x_1*k2\n"
                    "d(x_1)/dt = p/m\n"
                    "# outputs\n"
                    "speed = p/m\n");
    bg_free(text);
    /* one align* block: rows joined by \\, no \\ after the last; x_1's subscript is real */
    char *latex = bg_system_print_all(c.system, 1);
    CHECK_STR(latex, "\\begin{align*}\n"
                     "k &= 8 \\\\\n"
                     "k_{2} &= 2 k = 16\\;\\text{N/m} \\\\\n"
                     "m &= 2\\;\\text{kg} \\\\\n"
                     "v &= 1\\;\\text{m/s} \\\\\n"
                     "\\mathrm{push} &= k t v \\\\\n"
                     "\\dot{p} &= \\mathrm{push} - x_{1} k_{2} \\\\\n"
                     "\\dot{x}_{1} &= \\frac{p}{m} \\\\\n"
                     "\\mathrm{speed} &= \\frac{p}{m}\n"
                     "\\end{align*}\n");
    bg_free(latex);
    compiled_free(&c);

    /* an algebraic unknown in LaTeX; derivative causality printed solved: pa' = F - pb' with
     * pb = 2 pa (inertances 1 and 2) is 3 pa' = F */
    static const char *const files[] = {"tests/models/algebraic_ladder.xml",
                                        "tests/models/derivative_two_i.xml"};
    static const char *const wanted[] = {"0 &= {f}_{b3} - ", "\\dot{\\mathrm{pa}} &= \\frac{F}{3} \\\\\n"};
    for (int i = 0; i < 2; i++) {
        BgDiags *diags = bg_diags_new();
        BgGraph *graph = bg_graph_load(th_path(files[i]), diags);
        BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
        char *out = system ? bg_system_print(system, 1) : NULL;
        CHECK_MSG(out && strstr(out, wanted[i]), "%s: no \"%s\" in %s", files[i], wanted[i],
                  out ? out : "(null)");
        bg_free(out);
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
}

/* compose_own_element.xml: the composite's own R (c = 0.8) on mass.drive by a bond of its
 * own, and damp (c = 1.6) on the port wrapped.drive that mass_wrap.xml re-exports from its
 * instance: dp/dt = -c p / m for each (m = 2), at p = 1.5 and p = 1 -0.6 and -0.8. */
static void test_compose_ports(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path("tests/models/compose_own_element.xml"), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK(model != NULL && bg_model_n_states(model) == 2);
    if (!model || bg_model_n_states(model) != 2) {
        print_diags(diags);
    } else {
        int own = bg_model_state_index(model, "mass.p");
        int wrapped = bg_model_state_index(model, "wrapped.mass.p");
        CHECK(own >= 0 && wrapped >= 0);
        const double *y0 = bg_model_initial_state(model);
        CHECK_NEAR(y0[own], 1.5, 0);
        CHECK_NEAR(y0[wrapped], 1, 0);
        double ydot[2];
        CHECK(bg_model_eval_rates(model, 0, y0, ydot) == BG_OK);
        CHECK_NEAR(ydot[own], -0.6, 1e-15);
        CHECK_NEAR(ydot[wrapped], -0.8, 1e-15);
    }
    /* the part's own name for its port bond still reaches the fused bond: v = p/m */
    int speed = model ? bg_model_column_index(model, "mass.v") : -1;
    CHECK(speed >= 0);
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* bond equations --numeric and --no-greek, and a rate solved for itself where two
 * independent rates couple. */
static void test_print_flags(void)
{
    Compiled c;
    compile_with(print_model, NULL, NULL, 0, &c);
    if (c.system) {
        char *text = bg_system_print_all(c.system, BG_PRINT_NUMERIC);
        /* k2 = 16, m = 2, k = 8, v = 1: the equations in numbers, the parameters still listed */
        CHECK(text && strstr(text, "d(p)/dt = push - 16*x_1\n"));
        CHECK(text && strstr(text, "d(x_1)/dt = p/2\n"));
        CHECK(text && strstr(text, "k2 = 2*k = 16 N/m\n"));
        bg_free(text);
    }
    compiled_free(&c);
    static const char greek[] = "<bondgraph><parameter name='omega_load' value='2'/>"
                                "<Se id='u' effort='omega_load'/><one id='j'/>"
                                "<I id='m' inertance='1' state='alpha1'/>"
                                "<bond id='b1' from='u' to='j'/><bond id='b2' from='j' to='m'/>"
                                "</bondgraph>";
    compile_with(greek, NULL, NULL, 0, &c);
    if (c.system) {
        char *with = bg_system_print_all(c.system, BG_PRINT_LATEX);
        char *without = bg_system_print_all(c.system, BG_PRINT_LATEX | BG_PRINT_NO_GREEK);
        CHECK(with && strstr(with, "\\dot{\\alpha}_{1} &= \\omega_{\\mathrm{load}}"));
        CHECK(without && strstr(without, "\\mathrm{alpha}") && !strstr(without, "\\alpha") &&
              strstr(without, "\\mathrm{omega}_{\\mathrm{load}}"));
        bg_free(with);
        bg_free(without);
    }
    compiled_free(&c);
    /* two inertias on one 1-junction with a third in derivative causality: pc = (pa + pb)
     * could not be... here I3 takes the flow of the junction that I1 fixes: p3 = 3 p1, so
     * p1' = F - p3' = F - 3 p1', solved p1' = F/4 */
    static const char solved[] = "<bondgraph><Se id='u' effort='F'/><parameter name='F' value='2'/>"
                                 "<one id='j'/><I id='i1' inertance='1' state='p1'/>"
                                 "<I id='i3' inertance='3' state='p3'/>"
                                 "<bond id='b0' from='u' to='j'/><bond id='b1' from='j' to='i1'/>"
                                 "<bond id='b3' from='j' to='i3'/></bondgraph>";
    compile_with(solved, NULL, NULL, 0, &c);
    if (c.system) {
        char *text = bg_system_print(c.system, 0);
        CHECK_MSG(text && strstr(text, "d(p1)/dt = F/4\n"), "%s", text ? text : "(null)");
        bg_free(text);
    }
    compiled_free(&c);
}

void suite_lang(void)
{
    test_simplify();
    test_print_flags();
    test_compose_ports();
    test_print_all();
    test_source_bond_into();
    test_override_expressions();
    test_override_errors();
}
