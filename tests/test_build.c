/* The graph-building API of bond.h: models made in C without XML, checked against closed forms
 * and against the same models loaded from their files; the error values and places of bad
 * calls; composition through the API; allocation failure in every call; and the RELAX NG
 * schema of `bond schema` against the loader on every bundled, test and bad file. */
#include <dirent.h>
#include <stdlib.h>
#include <string.h>

#include <libxml/parser.h>
#include <libxml/relaxng.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

/* The diagnostic at file:line whose message holds text, or NULL. */
static const BgDiag *find_diag(const BgDiags *diags, const char *file, int line, const char *text)
{
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *d = bg_diags_get(diags, i);
        if (d->line == line && d->file && strcmp(d->file, file) == 0 && strstr(d->message, text))
            return d;
    }
    return NULL;
}

/* tests/models/msd.xml, built in code: m p' = F0 - k x - b v, x' = v. Bonds come before the
 * elements they name (forward references resolve at finish). */
static BgGraph *build_msd(BgDiags *diags)
{
    BgGraph *g = bg_graph_new("msd-in-code", diags);
    if (!g) return NULL;
    /* room for more than it needs: costs address space only, changes nothing */
    CHECK(bg_graph_reserve(g, -1, 4) == BG_ERR_USAGE);
    CHECK(bg_graph_reserve(g, 1000, 1000) == BG_OK);
    BgStatus status = BG_OK;
    status |= bg_graph_set_name(g, "msd");
    status |= bg_graph_add_bond(g, "b1", "force", "v");
    status |= bg_graph_add_bond(g, "b2", "v", "mass");
    status |= bg_graph_add_bond(g, "b3", "v", "spring");
    status |= bg_graph_add_bond(g, "b4", "v", "damper");
    status |= bg_graph_add_parameter(g, "m", "2", "kg");
    status |= bg_graph_add_parameter(g, "k", "8", NULL);
    status |= bg_graph_add_parameter(g, "b", "0.4", NULL);
    status |= bg_graph_add_parameter(g, "F0", "1", NULL);
    status |= bg_graph_add_parameter(g, "x0", "0.1", NULL);
    status |= bg_graph_add_parameter(g, "p0", "0.3", NULL);
    const char *force[] = {"effort", "F0", NULL};
    const char *mass[] = {"inertance", "m", "state", "p", "init", "p0", NULL};
    const char *spring[] = {"capacitance", "1/k", "state", "x", "init", "x0", NULL};
    const char *damper[] = {"resistance", "b", NULL};
    status |= bg_graph_add_element(g, "Se", "force", force);
    status |= bg_graph_add_element(g, "one", "v", NULL);
    status |= bg_graph_add_element(g, "I", "mass", mass);
    status |= bg_graph_add_element(g, "C", "spring", spring);
    status |= bg_graph_add_element(g, "R", "damper", damper);
    status |= bg_graph_add_output(g, "velocity", "flow(b2)");
    CHECK(status == BG_OK);
    CHECK(bg_graph_finish(g) == BG_OK);
    return g;
}

/* x(t) of the step response: x_eq + e^{-s t}(A cos wd t + B sin wd t), p = m x'. */
static void msd_closed_form(double t, double *x, double *p)
{
    const double m = 2, k = 8, b = 0.4, F0 = 1, x0 = 0.1, p0 = 0.3;
    double s = b / (2 * m), wn = sqrt(k / m), wd = sqrt(wn * wn - s * s), xeq = F0 / k;
    double A = x0 - xeq, B = (p0 / m + s * A) / wd;
    double e = exp(-s * t), c = cos(wd * t), sn = sin(wd * t);
    *x = xeq + e * (A * c + B * sn);
    double v = e * (-s * (A * c + B * sn) + (-A * wd * sn + B * wd * c));
    *p = m * v;
}

static void test_msd_in_code(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *g = build_msd(diags);
    BgSystem *system = g ? bg_system_build(g, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK(model != NULL);
    if (!model) print_diags(diags);
    Rows rows;
    if (model) {
        CHECK(simulate_rows(model, 10, 0.1, 1e-10, 1e-12, &rows, NULL, diags) == BG_OK);
        int ix = bg_model_column_index(model, "x"), ip = bg_model_column_index(model, "p");
        int iv = bg_model_column_index(model, "velocity");
        CHECK(ix > 0 && ip > 0 && iv > 0);
        Worst wx = {0}, wp = {0}, wv = {0};
        for (int r = 0; r < rows.n_rows && ix > 0 && ip > 0 && iv > 0; r++) {
            double t = rows_cell(&rows, r, 0), x, p;
            msd_closed_form(t, &x, &p);
            worst_add(&wx, t, rows_cell(&rows, r, ix), x);
            worst_add(&wp, t, rows_cell(&rows, r, ip), p);
            worst_add(&wv, t, rows_cell(&rows, r, iv), p / 2);
        }
        /* rtol 1e-10 over 10 s of a lightly damped oscillator: 1e-7 leaves room for the
         * global error growth, far below any modelling mistake (a sign gives O(0.1)) */
        CHECK_MSG(wx.worst < 1e-7, "x off by %g at t = %g", wx.worst, wx.t);
        CHECK_MSG(wp.worst < 1e-7, "p off by %g at t = %g", wp.worst, wp.t);
        CHECK_MSG(wv.worst < 1e-7, "velocity off by %g at t = %g", wv.worst, wv.t);
        free(rows.data);
    }

    /* the same model from its file: the same states and the same rates everywhere */
    BgGraph *file_graph = bg_graph_load(th_path("tests/models/msd.xml"), diags);
    BgSystem *file_system = file_graph ? bg_system_build(file_graph, diags) : NULL;
    BgModel *file_model = file_system ? bg_model_compile(file_system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK(file_model != NULL);
    if (model && file_model) {
        CHECK(bg_model_n_states(model) == bg_model_n_states(file_model));
        uint64_t seed = 7;
        int n = bg_model_n_states(model);
        for (int trial = 0; trial < 20 && n == 2; trial++) {
            double y[2], yf[2], rate[2], rate_file[2];
            for (int i = 0; i < n; i++) y[i] = xorshift_uniform(&seed, -2, 2);
            for (int i = 0; i < n; i++)
                yf[bg_model_state_index(file_model, bg_model_state_name(model, i))] = y[i];
            CHECK(bg_model_eval_rates(model, 0.5, y, rate) == BG_OK);
            CHECK(bg_model_eval_rates(file_model, 0.5, yf, rate_file) == BG_OK);
            for (int i = 0; i < n; i++) {
                int j = bg_model_state_index(file_model, bg_model_state_name(model, i));
                CHECK(j >= 0 && rate[i] == rate_file[j]);
            }
        }
    }
    bg_model_free(file_model);
    bg_system_free(file_system);
    bg_graph_free(file_graph);
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(g);
    bg_diags_free(diags);
}

/* Each bad call returns its error at once, at the place set; what only finish can know is
 * reported at the place of the object that was added. */
static void test_errors(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *g = bg_graph_new("model.c", diags);
    CHECK(g != NULL);
    if (!g) return;
    bg_graph_set_place(g, "model.c", 10);
    CHECK(bg_graph_add_element(g, "Q", "q1", NULL) == BG_ERR_SCHEMA);
    CHECK(find_diag(diags, "model.c", 10, "unknown element type 'Q'") != NULL);
    bg_graph_set_place(g, "model.c", 11);
    const char *typo[] = {"inertanse", "m", NULL};
    CHECK(bg_graph_add_element(g, "I", "mass", typo) == BG_ERR_SCHEMA);
    CHECK(find_diag(diags, "model.c", 11, "I 'mass': unknown attribute 'inertanse'") != NULL);
    bg_graph_set_place(g, "model.c", 20);
    const char *twice[] = {"resistance", "1", "resistance", "2", NULL};
    CHECK(bg_graph_add_element(g, "R", "r2", twice) == BG_ERR_SCHEMA);
    CHECK(find_diag(diags, "model.c", 20, "R 'r2': attribute 'resistance' given twice") != NULL);
    bg_graph_set_place(g, "model.c", 21);
    CHECK(bg_graph_add_port(g, "a.b", BG_PORT_SIGNAL_OUT, "1") == BG_ERR_NAME);
    bg_graph_set_place(g, "model.c", 12);
    CHECK(bg_graph_add_element(g, "R", "mass", NULL) == BG_OK); /* a duplicate: found at finish */
    bg_graph_set_place(g, "model.c", 13);
    CHECK(bg_graph_add_parameter(g, "sin", "1", NULL) == BG_ERR_NAME);
    CHECK(find_diag(diags, "model.c", 13, "'sin' is a reserved name") != NULL);
    bg_graph_set_place(g, "model.c", 14);
    CHECK(bg_graph_add_parameter(g, "a b", "1", NULL) == BG_ERR_NAME);
    bg_graph_set_place(g, "model.c", 15);
    CHECK(bg_graph_add_parameter(g, "gain", NULL, NULL) == BG_ERR_SCHEMA);
    CHECK(find_diag(diags, "model.c", 15, "parameter 'gain': missing attribute 'value'") != NULL);
    bg_graph_set_place(g, "model.c", 16);
    CHECK(bg_graph_add_bond(g, "b1", "nowhere", "mass") == BG_OK); /* checked at finish */
    bg_graph_set_place(g, "model.c", 17);
    CHECK(bg_graph_add_signal(g, "s", "1 +* 2") == BG_OK); /* parsed at finish */
    bg_graph_set_place(g, "model.c", 18);
    CHECK(bg_graph_add_port(g, "p", BG_PORT_POWER, "not an id") == BG_ERR_NAME);
    /* a bond to the element whose declaration failed is not reported again */
    bg_graph_set_place(g, "model.c", 19);
    CHECK(bg_graph_add_bond(g, "b2", "q1", "mass") == BG_OK);
    int before = bg_diags_count(diags);
    CHECK(bg_graph_finish(g) != BG_OK);
    CHECK(find_diag(diags, "model.c", 12, "duplicate element id 'mass' (first defined at line 11)") != NULL);
    CHECK(find_diag(diags, "model.c", 16, "bond 'b1': unknown element 'nowhere'") != NULL);
    CHECK(find_diag(diags, "model.c", 17, "signal 's'") != NULL);
    for (int i = before; i < bg_diags_count(diags); i++)
        CHECK_MSG(!strstr(bg_diags_get(diags, i)->message, "'q1'"), "q1 reported again: %s",
                  bg_diags_get(diags, i)->message);
    /* a graph that did not finish goes no further */
    CHECK(bg_graph_assign_causality(g, diags) != BG_OK);
    CHECK(bg_system_build(g, diags) == NULL);
    /* finished: nothing more can be added, and finish says the same again */
    CHECK(bg_graph_add_parameter(g, "late", "1", NULL) == BG_ERR_USAGE);
    CHECK(bg_graph_finish(g) != BG_OK);
    bg_graph_free(g);
    bg_diags_free(diags);
}

/* tests/models/compose_linear.xml through the API: a mass coasting against a damper, two
 * parts built in code, one override of the mass and one through a parameter of the parent. */
static BgGraph *build_mass(BgDiags *diags)
{
    BgGraph *g = bg_graph_new("mass.c", diags);
    if (!g) return NULL;
    const char *force[] = {"effort", "0", NULL};
    const char *body[] = {"inertance", "m", "state", "p", "init", "p0", NULL};
    BgStatus status = bg_graph_add_parameter(g, "m", "2", NULL) |
                      bg_graph_add_parameter(g, "p0", "1", NULL) |
                      bg_graph_add_port(g, "drive", BG_PORT_POWER, "force") |
                      bg_graph_add_element(g, "Se", "force", force) |
                      bg_graph_add_element(g, "I", "body", body) |
                      bg_graph_add_bond(g, "b_drive", "force", "body") |
                      bg_graph_add_output(g, "v", "flow(b_drive)");
    /* no CHECK here: the allocation-failure test makes these fail on purpose */
    if (status != BG_OK || bg_graph_finish(g) != BG_OK) {
        bg_graph_free(g);
        return NULL;
    }
    return g;
}

static BgGraph *build_damper(BgDiags *diags)
{
    BgGraph *g = bg_graph_new("damper.c", diags);
    if (!g) return NULL;
    const char *hold[] = {"flow", "0", NULL};
    const char *r[] = {"resistance", "c", NULL};
    BgStatus status = bg_graph_add_parameter(g, "c", "0.5", NULL) |
                      bg_graph_add_port(g, "out", BG_PORT_POWER, "hold") |
                      bg_graph_add_element(g, "Sf", "hold", hold) |
                      bg_graph_add_element(g, "one", "j", NULL) |
                      bg_graph_add_element(g, "R", "R", r) |
                      bg_graph_add_bond(g, "b_out", "j", "hold") |
                      bg_graph_add_bond(g, "b_r", "j", "R");
    if (status != BG_OK || bg_graph_finish(g) != BG_OK) {
        bg_graph_free(g);
        return NULL;
    }
    return g;
}

/* Returns the composed graph, or NULL (with every part freed) when a step fails. */
static BgGraph *build_composite(BgDiags *diags, BgGraph **mass, BgGraph **damper)
{
    *mass = build_mass(diags);
    *damper = build_damper(diags);
    BgGraph *g = *mass && *damper ? bg_graph_new("coast.c", diags) : NULL;
    if (!g) return NULL;
    BgStatus status = bg_graph_add_parameter(g, "c", "0.8", NULL) |
                      bg_graph_add_instance(g, "mass", *mass) |
                      bg_graph_add_instance(g, "damp", *damper) |
                      bg_graph_set_instance_parameter(g, "mass", "p0", "1.5") |
                      bg_graph_set_instance_parameter(g, "damp", "c", "c") |
                      bg_graph_connect(g, "damp.out", "mass.drive");
    if (status != BG_OK || bg_graph_finish(g) != BG_OK) {
        bg_graph_free(g);
        return NULL;
    }
    return g;
}

/* Without a diagnostics list the build still knows its errors (they are read back from a list
 * of its own), and a bad graph is refused all the same; a good one still finishes. */
static void test_no_diags(void)
{
    BgGraph *g = bg_graph_new("quiet.c", NULL);
    CHECK(g != NULL);
    CHECK(bg_graph_add_element(g, "C", "c", (const char *[]){"capacitance", "1", NULL}) == BG_OK);
    CHECK(bg_graph_add_bond(g, "b", "c", "nowhere") == BG_OK); /* resolved at finish */
    CHECK(bg_graph_finish(g) == BG_ERR_GRAPH);
    bg_graph_free(g);
    g = bg_graph_new("quiet.c", NULL);
    CHECK(g && bg_graph_add_element(g, "C", "c", (const char *[]){"capacitance", "1", NULL}) == BG_OK);
    CHECK(bg_graph_add_element(g, "Se", "s", (const char *[]){"effort", "1", NULL}) == BG_OK);
    CHECK(bg_graph_add_bond(g, "b", "s", "c") == BG_OK);
    CHECK(bg_graph_finish(g) == BG_OK);
    bg_graph_free(g);
    /* the loader too: a law naming no parameter fails without a list */
    const char *unknown_name = "<bondgraph><R id=\"r\" resistance=\"q\"/></bondgraph>";
    CHECK(bg_graph_load_memory(unknown_name, strlen(unknown_name), "q.xml", NULL) == NULL);
}

/* The stages after the builder refuse a graph that was never finished. */
static void test_unfinished(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *g = bg_graph_new("open.c", diags);
    const char *c[] = {"capacitance", "1", NULL};
    CHECK(g && bg_graph_add_element(g, "C", "c", c) == BG_OK);
    CHECK(bg_graph_add_element(g, "Se", "s", (const char *[]){"effort", "1", NULL}) == BG_OK);
    CHECK(bg_graph_add_bond(g, "b", "s", "c") == BG_OK);
    CHECK(bg_graph_assign_causality(g, diags) == BG_ERR_USAGE);
    CHECK(bg_system_build(g, diags) == NULL);
    char *svg = NULL;
    size_t length = 0;
    CHECK(bg_graph_render_memory(g, NULL, &svg, &length, diags) == BG_ERR_USAGE && !svg);
    /* once finished, the same graph goes all the way */
    CHECK(bg_graph_finish(g) == BG_OK);
    BgSystem *system = bg_system_build(g, diags);
    CHECK(system != NULL && bg_system_n_states(system) == 1);
    bg_system_free(system);
    bg_graph_free(g);
    bg_diags_free(diags);
}

static void test_compose_in_code(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *mass, *damper;
    BgGraph *g = build_composite(diags, &mass, &damper);
    CHECK(g != NULL);
    /* the parts can go once the composite is finished: it holds copies */
    bg_graph_free(mass);
    bg_graph_free(damper);
    if (!g) {
        print_diags(diags);
        bg_diags_free(diags);
        return;
    }
    CHECK(bg_graph_find_element(g, "mass.body") >= 0);
    CHECK(bg_graph_find_element(g, "mass.force") < 0); /* connected stand-ins are gone */
    CHECK(bg_graph_find_element(g, "damp.hold") < 0);
    CHECK(bg_graph_find_bond(g, "mass.b_drive") >= 0); /* the side power flows into names it */
    CHECK(bg_graph_find_bond(g, "damp.b_out") < 0);
    BgSystem *system = bg_system_build(g, diags);
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK(model != NULL);
    Rows rows;
    if (model && simulate_rows(model, 5, 0.1, 1e-10, 1e-12, &rows, NULL, diags) == BG_OK) {
        int ip = bg_model_column_index(model, "mass.p"), iv = bg_model_column_index(model, "mass.v");
        CHECK(ip > 0 && iv > 0);
        Worst wp = {0}, wv = {0};
        for (int r = 0; r < rows.n_rows && ip > 0 && iv > 0; r++) {
            double t = rows_cell(&rows, r, 0), p = 1.5 * exp(-0.8 * t / 2);
            worst_add(&wp, t, rows_cell(&rows, r, ip), p);
            worst_add(&wv, t, rows_cell(&rows, r, iv), p / 2);
        }
        /* p' = -(c/m) p exactly; rtol 1e-10 */
        CHECK_MSG(wp.worst < 1e-8, "mass.p off by %g at t = %g", wp.worst, wp.t);
        CHECK_MSG(wv.worst < 1e-8, "mass.v off by %g at t = %g", wv.worst, wv.t);
        free(rows.data);
    } else {
        CHECK(0);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(g);
    bg_diags_free(diags);
}

static void test_compose_errors(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *mass = build_mass(diags), *other = build_mass(diags);
    BgGraph *g = bg_graph_new("bad.c", diags);
    CHECK(mass && other && g);
    if (!mass || !other || !g) return;
    bg_graph_set_place(g, "bad.c", 3);
    CHECK(bg_graph_add_instance(g, "a", mass) == BG_OK);
    bg_graph_set_place(g, "bad.c", 4);
    CHECK(bg_graph_add_instance(g, "a", other) == BG_ERR_NAME);
    CHECK(find_diag(diags, "bad.c", 4, "duplicate instance name 'a'") != NULL);
    CHECK(bg_graph_add_instance(g, "b", other) == BG_OK);
    bg_graph_set_place(g, "bad.c", 5);
    CHECK(bg_graph_set_instance_parameter(g, "a", "mass", "1") == BG_ERR_NAME);
    CHECK(find_diag(diags, "bad.c", 5, "has no parameter 'mass'") != NULL);
    bg_graph_set_place(g, "bad.c", 6);
    CHECK(bg_graph_set_instance_parameter(g, "a", "m", "1") == BG_OK);
    bg_graph_set_place(g, "bad.c", 7);
    CHECK(bg_graph_set_instance_parameter(g, "a", "m", "2") == BG_ERR_NAME);
    CHECK(find_diag(diags, "bad.c", 7, "parameter 'm' is set twice (first at line 6)") != NULL);
    bg_graph_set_place(g, "bad.c", 8);
    CHECK(bg_graph_connect(g, "a.drive", "b.drive") == BG_OK); /* checked at finish */
    bg_graph_set_place(g, "bad.c", 9);
    CHECK(bg_graph_connect(g, "b.drive", "c.drive") == BG_OK);
    CHECK(bg_graph_finish(g) != BG_OK);
    CHECK(find_diag(diags, "bad.c", 8, "both take power in") != NULL);
    CHECK(find_diag(diags, "bad.c", 9, "unknown instance 'c'") != NULL);
    bg_graph_free(g);
    bg_graph_free(mass);
    bg_graph_free(other);
    bg_diags_free(diags);
}

static CountingAlloc counter;

/* Every allocation of building a composite in code, failed in turn, fails cleanly and frees
 * everything. */
static void test_alloc_failure(void)
{
    int completed = 0;
    for (long fail_at = 1; fail_at < 20000 && !completed; fail_at++) {
        memset(&counter, 0, sizeof counter);
        counter.fail_at = fail_at;
        bg_set_allocator(counting_alloc, &counter);
        BgDiags *diags = bg_diags_new();
        BgGraph *mass = NULL, *damper = NULL;
        BgGraph *g = diags ? build_composite(diags, &mass, &damper) : NULL;
        BgSystem *system = g ? bg_system_build(g, diags) : NULL;
        completed = system != NULL;
        bg_system_free(system);
        bg_graph_free(g);
        bg_graph_free(mass);
        bg_graph_free(damper);
        bg_diags_free(diags);
        bg_set_allocator(NULL, NULL);
        CHECK_MSG(counter.live == 0, "allocation %ld failing leaks %ld blocks", fail_at, counter.live);
        if (counter.live != 0) break;
    }
    CHECK(completed);
}

/* The same for a composite read from its files: the streaming loader, the parts it loads and
 * the copying of their objects. */
static void test_alloc_failure_composite_file(void)
{
    int completed = 0;
    char path[1024];
    snprintf(path, sizeof path, "%s", th_path("tests/models/compose_linear.xml"));
    for (long fail_at = 1; fail_at < 20000 && !completed; fail_at++) {
        memset(&counter, 0, sizeof counter);
        counter.fail_at = fail_at;
        bg_set_allocator(counting_alloc, &counter);
        BgDiags *diags = bg_diags_new();
        BgGraph *g = diags ? bg_graph_load(path, diags) : NULL;
        completed = g != NULL;
        bg_graph_free(g);
        bg_diags_free(diags);
        bg_set_allocator(NULL, NULL);
        CHECK_MSG(counter.live == 0, "allocation %ld failing leaks %ld blocks", fail_at, counter.live);
        if (counter.live != 0) break;
    }
    CHECK(completed);
}

/* ---- The schema and the loader agree ----------------------------------------------------- */

static xmlRelaxNGPtr schema_parse(void)
{
    char *text = bg_schema_text();
    if (!text) return NULL;
    xmlRelaxNGParserCtxtPtr parser = xmlRelaxNGNewMemParserCtxt(text, (int)strlen(text));
    xmlRelaxNGPtr rng = parser ? xmlRelaxNGParse(parser) : NULL;
    xmlRelaxNGFreeParserCtxt(parser);
    bg_free(text);
    return rng;
}

static void quiet(void *user, const char *fmt, ...)
{
    (void)user, (void)fmt;
}

static void quiet_structured(void *user, const xmlError *error)
{
    (void)user, (void)error;
}

/* 1 valid, 0 invalid, -1 not even XML the schema can look at (or has a DTD). */
static int schema_valid(xmlRelaxNGPtr rng, const char *path)
{
    xmlDocPtr doc = xmlReadFile(path, NULL, XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING);
    if (!doc) return -1;
    if (doc->intSubset || doc->extSubset) {
        xmlFreeDoc(doc);
        return -1;
    }
    xmlRelaxNGValidCtxtPtr valid = xmlRelaxNGNewValidCtxt(rng);
    int status = valid ? xmlRelaxNGValidateDoc(valid, doc) : -1;
    xmlRelaxNGFreeValidCtxt(valid);
    xmlFreeDoc(doc);
    return status == 0 ? 1 : 0;
}

static void check_directory(xmlRelaxNGPtr rng, const char *relative, int *n_files)
{
    char dir_path[1024];
    snprintf(dir_path, sizeof dir_path, "%s", th_path(relative));
    DIR *dir = opendir(dir_path);
    CHECK_MSG(dir != NULL, "cannot open %s", dir_path);
    if (!dir) return;
    for (struct dirent *entry; (entry = readdir(dir));) {
        size_t n = strlen(entry->d_name);
        if (n < 5 || strcmp(entry->d_name + n - 4, ".xml") != 0) continue;
        char path[2048];
        snprintf(path, sizeof path, "%s/%s", dir_path, entry->d_name);
        int by_schema = schema_valid(rng, path);
        BgDiags *diags = bg_diags_new();
        BgGraph *graph = bg_graph_load(path, diags);
        /* the loader checks all the schema does and more (names, references, expressions):
         * what it accepts the schema accepts, and what the schema refuses it refuses */
        if (graph) CHECK_MSG(by_schema == 1, "%s: loads but the schema refuses it", path);
        if (by_schema <= 0) CHECK_MSG(!graph, "%s: the schema refuses it but it loads", path);
        (*n_files)++;
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    closedir(dir);
}

static void test_schema_agrees(void)
{
    xmlSetGenericErrorFunc(NULL, quiet);
    xmlSetStructuredErrorFunc(NULL, (xmlStructuredErrorFunc)quiet_structured);
    xmlRelaxNGPtr rng = schema_parse();
    CHECK(rng != NULL);
    if (!rng) return;
    int n_files = 0;
    check_directory(rng, "graphs", &n_files);
    check_directory(rng, "tests/models", &n_files);
    check_directory(rng, "tests/models/parts", &n_files);
    check_directory(rng, "tests/bad", &n_files);
    check_directory(rng, "tests/bad/parts", &n_files);
    CHECK(n_files > 50);
    /* the schema knows the composition elements: a composite is valid */
    CHECK(schema_valid(rng, th_path("graphs/fig4.xml")) == 1);
    xmlRelaxNGFree(rng);
    xmlSetGenericErrorFunc(NULL, NULL);
    xmlSetStructuredErrorFunc(NULL, NULL);
}

void suite_build(void)
{
    test_msd_in_code();
    test_errors();
    test_no_diags();
    test_unfinished();
    test_compose_in_code();
    test_compose_errors();
    test_alloc_failure();
    test_alloc_failure_composite_file();
    test_schema_agrees();
}
