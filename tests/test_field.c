/* Multiport storage fields and nonlinear storage in derivative causality (issue 11, parts 2
 * and 3), against closed forms and independent solves:
 *   field_loop.xml: H = x^2/(2 (Cap + y)) + p1^2/(2L) + p2^2/(2m) conserved (no source, no R),
 *     its rates dx = p1/L, dy = p2/m, dp1 = -x/(Cap + y), dp2 = x^2/(2 (Cap + y)^2), the cross
 *     effort -x^2/(2 (Cap + y)^2); the same run when the field sits inside a composite;
 *   a linear field equal to two separate C's, and a coupled one against its stiffness matrix;
 *   a mixed I/C field H(q, p) = p^2/(2 (m0 + q^2)) + k q^2/2: Hamilton's equations;
 *   a quartic capacitor (e = q + q^3) on a sinusoidal source, and two nonlinear capacitors in
 *     parallel: q from the law solved by bisection here, the current de/dt / H''(q).
 * Tolerances: rates are the same algebra evaluated two ways (1e-13 relative); runs at rtol
 * 1e-10 conserve H to 1e-7 relative over their horizon (measured 1e-9, with room), and an
 * algebraic state follows its law to the solver's tolerance (1e-7). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
} Loaded;

static int load_graph(BgGraph *graph, Loaded *l)
{
    l->graph = graph;
    l->system = graph ? bg_system_build(graph, l->diags) : NULL;
    l->model = l->system ? bg_model_compile(l->system, NULL, 0, NULL, 0, l->diags) : NULL;
    if (!l->model) print_diags(l->diags);
    return l->model ? 0 : -1;
}

static int load_file(const char *relative, Loaded *l)
{
    memset(l, 0, sizeof *l);
    l->diags = bg_diags_new();
    return load_graph(bg_graph_load(th_path(relative), l->diags), l);
}

static int load_text(const char *text, Loaded *l)
{
    memset(l, 0, sizeof *l);
    l->diags = bg_diags_new();
    return load_graph(bg_graph_load_memory(text, strlen(text), "inline.xml", l->diags), l);
}

static void unload(Loaded *l)
{
    bg_model_free(l->model);
    bg_system_free(l->system);
    bg_graph_free(l->graph);
    bg_diags_free(l->diags);
}

static int column(const BgModel *model, const char *name)
{
    int c = bg_model_column_index(model, name);
    CHECK_MSG(c >= 0, "no column %s", name);
    return c < 0 ? 0 : c;
}

static int state(const BgModel *model, const char *name)
{
    int s = bg_model_state_index(model, name);
    CHECK_MSG(s >= 0, "no state %s", name);
    return s < 0 ? 0 : s;
}

static uint64_t seed = 0x9e3779b97f4a7c15ULL;

/* field_loop.xml's rates at random states, and its energy over a run. */
static void check_field_loop(const char *relative, const char *prefix_cap, const char *prefix_load)
{
    Loaded l;
    if (load_file(relative, &l) < 0) {
        CHECK_MSG(0, "%s does not compile", relative);
        unload(&l);
        return;
    }
    char name[64];
    snprintf(name, sizeof name, "%sx", prefix_cap);
    int x = state(l.model, name);
    snprintf(name, sizeof name, "%sy", prefix_cap);
    int y = state(l.model, name);
    snprintf(name, sizeof name, "%sp1", prefix_load);
    int p1 = state(l.model, name);
    snprintf(name, sizeof name, "%sp2", prefix_load);
    int p2 = state(l.model, name);
    const double cap = 0.5, inductance = 1, m = 2;
    double s[4], rates[4];
    for (int trial = 0; trial < 20; trial++) {
        for (int i = 0; i < 4; i++) s[i] = xorshift_uniform(&seed, -1, 1);
        s[y] = xorshift_uniform(&seed, 0, 2); /* Cap + y > 0 */
        CHECK(bg_model_eval_rates(l.model, 0, s, rates) == BG_OK);
        double gap = cap + s[y];
        CHECK_NEAR(rates[x], s[p1] / inductance, 1e-13 * (1 + fabs(rates[x])));
        CHECK_NEAR(rates[y], s[p2] / m, 1e-13 * (1 + fabs(rates[y])));
        CHECK_NEAR(rates[p1], -s[x] / gap, 1e-13 * (1 + fabs(rates[p1])));
        CHECK_NEAR(rates[p2], s[x] * s[x] / (2 * gap * gap), 1e-13 * (1 + fabs(rates[p2])));
    }
    Rows rows;
    BgStatus status = simulate_rows(l.model, 5, 0.05, 1e-10, 1e-12, &rows, NULL, l.diags);
    CHECK(status == BG_OK && !rows.failed && rows.n_rows > 50);
    int h = column(l.model, "H");
    double h0 = 1.0 / (2 * (cap + 0.2)); /* x = 1, y = 0.2, p = 0 */
    for (int r = 0; status == BG_OK && r < rows.n_rows; r++)
        CHECK_MSG(fabs(rows_cell(&rows, r, h) - h0) <= 1e-7 * h0, "%s: H at row %d: %.17g, H0 %.17g",
                  relative, r, rows_cell(&rows, r, h), h0);
    int ey = bg_model_column_index(l.model, "ey");
    if (ey >= 0 && status == BG_OK) /* the cross effort at t = 0 */
        CHECK_NEAR(rows_cell(&rows, 0, ey), -1.0 / (2 * (cap + 0.2) * (cap + 0.2)), 1e-14);
    free(rows.data);
    unload(&l);
}

static void test_field_loop(void)
{
    check_field_loop("tests/models/field_loop.xml", "", "");
}

/* The field inside a composite: the same run as the flat file, row by row. */
static void test_field_composite(void)
{
    check_field_loop("tests/models/field_composite.xml", "cap.", "loads.");
    Loaded flat, composed;
    if (load_file("tests/models/field_loop.xml", &flat) == 0 &&
        load_file("tests/models/field_composite.xml", &composed) == 0) {
        Rows a, b;
        CHECK(simulate_rows(flat.model, 3, 0.1, 1e-9, 1e-11, &a, NULL, flat.diags) == BG_OK);
        CHECK(simulate_rows(composed.model, 3, 0.1, 1e-9, 1e-11, &b, NULL, composed.diags) ==
              BG_OK);
        CHECK(a.n_rows == b.n_rows);
        const char *names[][2] = {{"x", "cap.x"}, {"y", "cap.y"}, {"p1", "loads.p1"},
                                  {"p2", "loads.p2"}, {"H", "H"}};
        for (int r = 0; r < a.n_rows && r < b.n_rows; r++)
            for (int k = 0; k < 5; k++)
                CHECK_NEAR(rows_cell(&a, r, column(flat.model, names[k][0])),
                           rows_cell(&b, r, column(composed.model, names[k][1])), 1e-12);
        free(a.data);
        free(b.data);
    }
    unload(&flat);
    unload(&composed);
}

/* A linear field H = x^2/(2 C1) + y^2/(2 C2) is two C's; a coupled one has the stiffness
 * matrix K = [[k1, k12], [k12, k2]]: e = K (x, y). Each port on a coil. */
static void test_linear_fields(void)
{
    static const char separate[] =
        "<bondgraph><parameter name='C1' value='0.5'/><parameter name='C2' value='2'/>"
        "<C id='cx' capacitance='C1' state='x' init='1'/>"
        "<C id='cy' capacitance='C2' state='y' init='-0.5'/>"
        "<one id='j1'/><one id='j2'/><I id='l1' inertance='1' state='p1'/>"
        "<I id='l2' inertance='3' state='p2'/>"
        "<bond id='b1' from='j1' to='cx'/><bond id='b2' from='j1' to='l1'/>"
        "<bond id='b3' from='j2' to='cy'/><bond id='b4' from='j2' to='l2'/></bondgraph>";
    static const char field[] =
        "<bondgraph><parameter name='C1' value='0.5'/><parameter name='C2' value='2'/>"
        "<field type='C' id='f' energy='x^2/(2*C1) + y^2/(2*C2)'>"
        "<port state='x' id='cx' init='1'/><port state='y' id='cy' init='-0.5'/></field>"
        "<one id='j1'/><one id='j2'/><I id='l1' inertance='1' state='p1'/>"
        "<I id='l2' inertance='3' state='p2'/>"
        "<bond id='b1' from='j1' to='cx'/><bond id='b2' from='j1' to='l1'/>"
        "<bond id='b3' from='j2' to='cy'/><bond id='b4' from='j2' to='l2'/></bondgraph>";
    Loaded a, b;
    if (load_text(separate, &a) == 0 && load_text(field, &b) == 0) {
        Rows ra, rb;
        CHECK(simulate_rows(a.model, 4, 0.1, 1e-9, 1e-11, &ra, NULL, a.diags) == BG_OK);
        CHECK(simulate_rows(b.model, 4, 0.1, 1e-9, 1e-11, &rb, NULL, b.diags) == BG_OK);
        CHECK(ra.n_rows == rb.n_rows && ra.n_columns == rb.n_columns);
        for (int r = 0; r < ra.n_rows && r < rb.n_rows; r++)
            for (int c = 0; c < ra.n_columns && c < rb.n_columns; c++)
                CHECK_NEAR(rows_cell(&ra, r, c), rows_cell(&rb, r, c), 1e-12);
        free(ra.data);
        free(rb.data);
    } else {
        CHECK_MSG(0, "the linear field models do not compile");
    }
    unload(&a);
    unload(&b);
    static const char coupled[] =
        "<bondgraph><parameter name='k1' value='3'/><parameter name='k2' value='2'/>"
        "<parameter name='k12' value='0.7'/>"
        "<field type='C' id='f' energy='(k1*x^2 + 2*k12*x*y + k2*y^2)/2'>"
        "<port state='x'/><port state='y'/></field>"
        "<one id='j1'/><one id='j2'/><I id='l1' inertance='1' state='p1'/>"
        "<I id='l2' inertance='1' state='p2'/>"
        "<bond id='b1' from='j1' to='f_x'/><bond id='b2' from='j1' to='l1'/>"
        "<bond id='b3' from='j2' to='f_y'/><bond id='b4' from='j2' to='l2'/></bondgraph>";
    Loaded l;
    if (load_text(coupled, &l) == 0) {
        int x = state(l.model, "x"), y = state(l.model, "y");
        int p1 = state(l.model, "p1"), p2 = state(l.model, "p2");
        double s[4], rates[4];
        for (int trial = 0; trial < 10; trial++) {
            for (int i = 0; i < 4; i++) s[i] = xorshift_uniform(&seed, -2, 2);
            CHECK(bg_model_eval_rates(l.model, 0, s, rates) == BG_OK);
            CHECK_NEAR(rates[p1], -(3 * s[x] + 0.7 * s[y]), 1e-13 * (1 + fabs(rates[p1])));
            CHECK_NEAR(rates[p2], -(0.7 * s[x] + 2 * s[y]), 1e-13 * (1 + fabs(rates[p2])));
        }
    } else {
        CHECK_MSG(0, "the coupled field does not compile");
    }
    unload(&l);
}

/* A mixed field: port q C-like, port p I-like, on one 1-junction: q' = dH/dp, p' = -dH/dq. */
static void test_mixed_field(void)
{
    static const char text[] =
        "<bondgraph><parameter name='m0' value='1'/><parameter name='k' value='4'/>"
        "<field type='C' id='f' energy='p^2/(2*(m0 + q^2)) + k*q^2/2'>"
        "<port state='q' init='0.5'/><port state='p' type='I' init='0.3'/></field>"
        "<one id='j'/><bond id='b1' from='j' to='f_q'/><bond id='b2' from='j' to='f_p'/>"
        "</bondgraph>";
    Loaded l;
    if (load_text(text, &l) == 0) {
        int q = state(l.model, "q"), p = state(l.model, "p");
        double s[2], rates[2];
        for (int trial = 0; trial < 10; trial++) {
            s[0] = xorshift_uniform(&seed, -1, 1), s[1] = xorshift_uniform(&seed, -1, 1);
            CHECK(bg_model_eval_rates(l.model, 0, s, rates) == BG_OK);
            double mass = 1 + s[q] * s[q];
            double dq = s[p] / mass, dp = -(4 * s[q] - s[p] * s[p] * s[q] / (mass * mass));
            CHECK_NEAR(rates[q], dq, 1e-13 * (1 + fabs(dq)));
            CHECK_NEAR(rates[p], dp, 1e-13 * (1 + fabs(dp)));
        }
        Rows rows;
        CHECK(simulate_rows(l.model, 10, 0.1, 1e-10, 1e-12, &rows, NULL, l.diags) == BG_OK);
        int h = column(l.model, "H");
        double h0 = 0.09 / (2 * 1.25) + 4 * 0.25 / 2;
        for (int r = 0; r < rows.n_rows; r++)
            CHECK_MSG(fabs(rows_cell(&rows, r, h) - h0) <= 1e-7 * h0, "mixed field: H %.17g at row %d",
                      rows_cell(&rows, r, h), r);
        free(rows.data);
    } else {
        CHECK_MSG(0, "the mixed field does not compile");
    }
    unload(&l);
}

/* q with q + a q^3 = e, by bisection (the law is increasing). */
static double solve_cubic(double a, double e)
{
    double lo = -10, hi = 10;
    for (int k = 0; k < 200; k++) {
        double mid = (lo + hi) / 2;
        if (mid + a * mid * mid * mid < e) lo = mid;
        else hi = mid;
    }
    return (lo + hi) / 2;
}

/* A quartic capacitor H = q^2/2 + q^4/4 (e = q + q^3) in derivative causality on the source
 * e(t) = 0.5 + 2 sin(1.5 t): q(t) solves the law, i = de/dt / (1 + 3 q^2). */
static void test_quartic_capacitor(void)
{
    static const char text[] =
        "<bondgraph><Se id='src' effort='0.5 + 2*sin(1.5*t)'/>"
        "<C id='cap' energy='q^2/2 + q^4/4' state='q'/><bond id='b1' from='src' to='cap'/>"
        "<output name='i' value='flow(b1)'/></bondgraph>";
    Loaded l;
    if (load_text(text, &l) == 0) {
        Rows rows;
        CHECK(simulate_rows(l.model, 6, 0.1, 1e-10, 1e-12, &rows, NULL, l.diags) == BG_OK);
        int t = column(l.model, "t"), q = column(l.model, "q"), i = column(l.model, "i");
        Worst wq = {0}, wi = {0};
        for (int r = 0; r < rows.n_rows; r++) {
            double time = rows_cell(&rows, r, t), e = 0.5 + 2 * sin(1.5 * time);
            double charge = solve_cubic(1, e);
            worst_add(&wq, time, rows_cell(&rows, r, q), charge);
            worst_add(&wi, time, rows_cell(&rows, r, i), 3 * cos(1.5 * time) / (1 + 3 * charge * charge));
        }
        CHECK(rows.n_rows == 61);
        CHECK_MSG(wq.worst <= 1e-7, "q: %.3g at t = %g", wq.worst, wq.t);
        CHECK_MSG(wi.worst <= 1e-6, "i: %.3g at t = %g", wi.worst, wi.t);
        free(rows.data);
    } else {
        CHECK_MSG(0, "the quartic capacitor does not compile");
    }
    unload(&l);
}

/* Two nonlinear capacitors in parallel on a source: each follows its own law. */
static void test_parallel_nonlinear(void)
{
    static const char text[] =
        "<bondgraph><Se id='src' effort='1 + sin(t)'/><zero id='j'/>"
        "<C id='c1' energy='q1^2/2 + q1^4/4' state='q1'/>"
        "<C id='c2' energy='q2^2/4 + q2^4/2' state='q2'/>"
        "<bond id='b0' from='src' to='j'/><bond id='b1' from='j' to='c1'/>"
        "<bond id='b2' from='j' to='c2'/><output name='i' value='flow(b0)'/></bondgraph>";
    Loaded l;
    if (load_text(text, &l) == 0) {
        Rows rows;
        CHECK(simulate_rows(l.model, 5, 0.1, 1e-10, 1e-12, &rows, NULL, l.diags) == BG_OK);
        int t = column(l.model, "t"), q1 = column(l.model, "q1"), q2 = column(l.model, "q2");
        int i = column(l.model, "i");
        Worst w1 = {0}, w2 = {0}, wi = {0};
        for (int r = 0; r < rows.n_rows; r++) {
            double time = rows_cell(&rows, r, t), e = 1 + sin(time), de = cos(time);
            double a = solve_cubic(1, e), b = solve_cubic(4, 2 * e); /* q2/2 + 2 q2^3 = e */
            worst_add(&w1, time, rows_cell(&rows, r, q1), a);
            worst_add(&w2, time, rows_cell(&rows, r, q2), b);
            /* the source's flow feeds both: de/dt (1/H1'' + 1/H2'') */
            worst_add(&wi, time, rows_cell(&rows, r, i),
                      de / (1 + 3 * a * a) + de / (0.5 + 6 * b * b));
        }
        CHECK_MSG(w1.worst <= 1e-7 && w2.worst <= 1e-7, "q1 %.3g, q2 %.3g", w1.worst, w2.worst);
        CHECK_MSG(wi.worst <= 1e-6, "i: %.3g at t = %g", wi.worst, wi.t);
        free(rows.data);
    } else {
        CHECK_MSG(0, "the parallel capacitors do not compile");
    }
    unload(&l);
}

void suite_field(void)
{
    test_field_loop();
    test_field_composite();
    test_linear_fields();
    test_mixed_field();
    test_quartic_capacitor();
    test_parallel_nonlinear();
}
