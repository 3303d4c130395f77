/* The loader on good input: counts, ids, bond ends, port order, states and their defaults,
 * the dependency order of parameters and signals, the variables and their names, the schema
 * (it must parse as XML and as RELAX NG, and accept the documented example), and a generated
 * chain of 100,000 stages that must load in linear time with correct lines past 65535.
 *
 * Most of this is what the loaded graph holds inside (ports, parsed attributes, variables, the
 * line of each object), which bond.h does not show: the suite reads the graph through
 * internal.h. The line an object must have is the line of its text (line_of_marker). Bad
 * input lives in tests/bad/, run by test_bad.c. */
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <libxml/parser.h>
#include <libxml/relaxng.h>

#include "harness.h"
#include "internal.h"
#include "support.h"

/* Loads text that must load: says why when it does not. */
static BgGraph *load_text(const char *text, BgDiags *diags)
{
    bg_diags_clear(diags);
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), "test.xml", diags);
    if (!graph) {
        for (int i = 0; i < bg_diags_count(diags); i++) {
            char line[1024];
            bg_diag_format(bg_diags_get(diags, i), line, sizeof line);
            fprintf(stderr, "  %s\n", line);
        }
    }
    return graph;
}

/* Index of the signal, parameter or state called name, via the shared namespace. */
static int var_of(const BgGraph *graph, const char *name)
{
    return bg_names_get(graph->names, name);
}

static int has_message(const BgDiags *diags, const char *text)
{
    for (int i = 0; i < bg_diags_count(diags); i++)
        if (strstr(bg_diags_get(diags, i)->message, text)) return 1;
    return 0;
}

static const char msd[] =
    "<?xml version=\"1.0\"?>\n"
    "<bondgraph name=\"msd\">\n"
    "  <parameter name=\"m\" value=\"2\" unit=\"kg\"/>\n"
    "  <parameter name=\"k\" value=\"8\" unit=\"N/m\"/>\n"
    "  <parameter name=\"b\" value=\"0.4\" unit=\"N s/m\"/>\n"
    "  <parameter name=\"F0\" value=\"1\"/>\n"
    "  <parameter name=\"w\" value=\"0.5*sqrt(k/m)\"/>\n"
    "  <parameter name=\"x0\" value=\"0.1\"/>\n"
    "  <signal name=\"F\" value=\"F0*sin(w*t)\"/>\n"
    "  <Se id=\"force\" effort=\"F\" label=\"F(t)\"/>\n"
    "  <one id=\"v\"/>\n"
    "  <I id=\"mass\" inertance=\"m\" state=\"p\" init=\"0\"/>\n"
    "  <C id=\"spring\" capacitance=\"1/k\" state=\"x\" init=\"x0\"/>\n"
    "  <R id=\"damper\" resistance=\"b\"/>\n"
    "  <bond id=\"b1\" from=\"force\" to=\"v\"/>\n"
    "  <bond id=\"b2\" from=\"v\" to=\"mass\"/>\n"
    "  <bond id=\"b3\" from=\"v\" to=\"spring\"/>\n"
    "  <bond id=\"b4\" from=\"v\" to=\"damper\"/>\n"
    "  <integral name=\"work\" rate=\"effort(b1)*flow(b1)\" init=\"0\"/>\n"
    "  <output name=\"velocity\" value=\"flow(b2)\"/>\n"
    "</bondgraph>\n";

static void test_msd(BgDiags *diags)
{
    BgGraph *g = load_text(msd, diags);
    CHECK(g != NULL);
    if (!g) return;
    CHECK(bg_diags_errors(diags) == 0);
    CHECK_STR(g->file, "test.xml");
    CHECK_STR(g->name, "msd");
    CHECK(bg_graph_n_elements(g) == 5);
    CHECK(bg_graph_n_bonds(g) == 4);
    CHECK(g->n_params == 6);
    CHECK(g->n_signals == 2);
    CHECK(g->n_states == 3);
    CHECK_STR(bg_graph_element_id(g, 0), "force");
    CHECK_STR(bg_graph_element_type(g, 0), "Se");
    CHECK_STR(bg_graph_element_type(g, 1), "1");
    CHECK_STR(bg_graph_element_type(g, 2), "I");
    CHECK(bg_graph_element_id(g, 5) == NULL);
    CHECK(bg_graph_find_element(g, "damper") == 4);
    CHECK(bg_graph_find_element(g, "nope") == -1);
    CHECK(bg_graph_find_bond(g, "b3") == 2);
    CHECK(bg_graph_find_bond(g, "b9") == -1);
    CHECK_STR(bg_graph_bond_id(g, 3), "b4");
    CHECK(bg_graph_bond_tail(g, 0) == 0 && bg_graph_bond_head(g, 0) == 1);
    CHECK(bg_graph_bond_tail(g, 1) == 1 && bg_graph_bond_head(g, 1) == 2);
    CHECK(bg_graph_bond_stroke(g, 0) == BG_STROKE_NONE);
    CHECK(bg_graph_element_derivative(g, 2) == 0);

    /* lines and file pointers */
    CHECK(g->elements[0].loc.line == line_of_marker(msd, "<Se id=\"force\""));
    CHECK(g->elements[2].loc.line == line_of_marker(msd, "<I id=\"mass\""));
    CHECK(g->elements[2].loc.file == g->file);
    CHECK(g->bonds[0].loc.line == line_of_marker(msd, "<bond id=\"b1\""));
    CHECK(g->params[4].loc.line == line_of_marker(msd, "<parameter name=\"w\""));

    /* ports: the 1-junction has all four in file order */
    const BgElement *v = &g->elements[1];
    CHECK(v->n_ports == 4);
    if (v->n_ports == 4)
        CHECK(v->ports[0] == 0 && v->ports[1] == 1 && v->ports[2] == 2 && v->ports[3] == 3);
    CHECK(g->elements[0].n_ports == 1 && g->elements[0].ports[0] == 0);

    /* attributes: text by table slot, expressions parsed, label not among them */
    const BgElement *mass = &g->elements[2];
    int inertance = bg_type_attr_index(mass->type, "inertance");
    int energy = bg_type_attr_index(mass->type, "energy");
    CHECK(inertance >= 0 && mass->attr_text[inertance] &&
          strcmp(mass->attr_text[inertance], "m") == 0);
    CHECK(inertance >= 0 && mass->attr[inertance] != EX_NONE);
    CHECK(energy >= 0 && mass->attr_text[energy] == NULL && mass->attr[energy] == EX_NONE);
    ExNodeData node_copy;
    const ExNodeData *node = ex_node(g->pool, mass->attr[inertance], &node_copy);
    CHECK(node && node->op == EX_VAR && node->var == g->params[0].var);

    /* states in file order, with their elements */
    CHECK_STR(g->states[0].name, "p");
    CHECK_STR(g->states[1].name, "x");
    CHECK_STR(g->states[2].name, "work");
    CHECK(g->states[0].kind == BG_STATE_STORAGE && g->states[0].element == 2);
    CHECK(g->states[2].kind == BG_STATE_INTEGRAL && g->states[2].element == -1);
    CHECK(g->states[2].rate != EX_NONE && g->states[2].init != EX_NONE);
    CHECK(g->states[0].init != EX_NONE && g->states[1].init != EX_NONE);
    CHECK(g->elements[2].state == 0 && g->elements[3].state == 1 && g->elements[4].state == -1);
    CHECK(g->states[0].rate == EX_NONE);

    /* variables and their names */
    CHECK_STR(bg_var_name(g, g->var_time), "t");
    CHECK_STR(bg_var_name(g, g->var_port_effort), "e");
    CHECK_STR(bg_var_name(g, g->var_port_flow), "f");
    CHECK_STR(bg_var_name(g, g->bonds[0].effort_var), "effort(b1)");
    CHECK_STR(bg_var_name(g, bg_bond_flow_var(&g->bonds[3])), "flow(b4)");
    CHECK_STR(bg_var_name(g, g->params[4].var), "w");
    CHECK_STR(bg_var_name(g, g->states[1].var), "x");
    CHECK_STR(bg_var_name_fn(g, g->signals[1].var), "velocity");
    CHECK_STR(bg_var_name(g, -1), "?");
    CHECK_STR(bg_var_name(g, g->n_vars), "?");
    CHECK(g->vars[g->bonds[2].effort_var].kind == BG_VAR_EFFORT &&
          g->vars[g->bonds[2].effort_var].index == 2);
    CHECK(var_of(g, "work") == g->states[2].var);
    CHECK(var_of(g, "F") == g->signals[0].var);
    CHECK(g->signals[1].is_output == 1 && g->signals[0].is_output == 0);
    CHECK(g->params[0].unit && strcmp(g->params[0].unit, "kg") == 0);
    CHECK(g->params[3].unit == NULL);

    /* w uses k and m: they come first in param_order */
    int position[6];
    for (int i = 0; i < 6; i++) position[g->param_order[i]] = i;
    CHECK(position[4] > position[0] && position[4] > position[1]);

    /* element labels */
    char label[64];
    CHECK_STR(bg_element_label(&g->elements[2], label, sizeof label), "I 'mass'");
    CHECK_STR(bg_element_label(&g->elements[1], label, sizeof label), "1-junction 'v'");
    bg_graph_free(g);
}

static void test_defaults_and_forward_references(BgDiags *diags)
{
    /* bonds before elements, a parameter used before it is declared, default state names */
    static const char text[] = "<bondgraph>\n"
                               "  <bond id=\"a\" from=\"src\" to=\"j1\"/>\n"
                               "  <bond id=\"b\" from=\"j1\" to=\"c1\"/>\n"
                               "  <bond id=\"c\" from=\"j1\" to=\"mass\"/>\n"
                               "  <signal name=\"y\" value=\"c1 + mass + flow(c)\"/>\n"
                               "  <Se id=\"src\" effort=\"E\"/>\n"
                               "  <zero id=\"j1\"/>\n"
                               "  <C id=\"c1\" capacitance=\"Cap\"/>\n"
                               "  <I id=\"mass\" energy=\"mass^2/2\" init=\"Cap*2\"/>\n"
                               "  <parameter name=\"E\" value=\"Cap\"/>\n"
                               "  <parameter name=\"Cap\" value=\"1e-3\"/>\n"
                               "</bondgraph>\n";
    BgGraph *g = load_text(text, diags);
    CHECK(g != NULL);
    if (!g) return;
    CHECK(g->n_states == 2);
    CHECK_STR(g->states[0].name, "c1");
    CHECK_STR(g->states[1].name, "mass");
    CHECK(var_of(g, "c1") == g->states[0].var);
    double value = -1;
    CHECK(ex_is_const(g->pool, g->states[0].init, &value) && value == 0);
    CHECK(g->states[1].init != EX_NONE);
    CHECK(g->param_order[0] == 1 && g->param_order[1] == 0);
    CHECK_STR(bg_graph_element_type(g, 1), "0");
    char label[64];
    CHECK_STR(bg_element_label(&g->elements[1], label, sizeof label), "0-junction 'j1'");
    CHECK(g->elements[1].n_ports == 3);
    bg_graph_free(g);
}

static void test_two_port_order(BgDiags *diags)
{
    /* the bond out of the TF comes first in the file; port 0 must still be the one in. An
     * element written over several lines is at the line where it starts. */
    static const char text[] = "<bondgraph>\n"
                               "  <Se id=\"u\" effort=\"1\"/>\n"
                               "  <TF id=\"tf1\"\n"
                               "      modulus=\"2\"\n"
                               "  />\n"
                               "  <R id=\"r\" resistance=\"3\"/>\n"
                               "  <bond id=\"out\" from=\"tf1\" to=\"r\"/>\n"
                               "  <bond id=\"in\" from=\"u\" to=\"tf1\"/>\n"
                               "</bondgraph>\n";
    BgGraph *g = load_text(text, diags);
    CHECK(g != NULL);
    if (!g) return;
    const BgElement *tf = &g->elements[1];
    CHECK(tf->loc.line == line_of_marker(text, "<TF id=\"tf1\"")); /* where its start tag begins */
    CHECK(g->elements[2].loc.line == line_of_marker(text, "<R id=\"r\""));
    CHECK(tf->n_ports == 2);
    if (tf->n_ports == 2) {
        CHECK_STR(bg_graph_bond_id(g, tf->ports[0]), "in");
        CHECK_STR(bg_graph_bond_id(g, tf->ports[1]), "out");
    }
    bg_graph_free(g);
}

static void test_port_names(BgDiags *diags)
{
    /* e and f inside an R law are its own port variables, even with parameters named so */
    static const char text[] = "<bondgraph>\n"
                               "  <parameter name=\"e\" value=\"1\"/>\n"
                               "  <parameter name=\"f\" value=\"2\"/>\n"
                               "  <Se id=\"u\" effort=\"e + f\"/>\n"
                               "  <R id=\"r\" effort=\"f^3\" flow=\"e\"/>\n"
                               "  <bond id=\"b1\" from=\"u\" to=\"r\"/>\n"
                               "</bondgraph>\n";
    BgGraph *g = load_text(text, diags);
    CHECK(g != NULL);
    if (!g) return;
    const BgElement *r = &g->elements[1];
    int flow_law = bg_type_attr_index(r->type, "flow");
    ExNodeData node_copy;
    const ExNodeData *node = ex_node(g->pool, r->attr[flow_law], &node_copy);
    CHECK(node && node->op == EX_VAR && node->var == g->var_port_effort);
    ExNodeData se_copy;
    const ExNodeData *se = ex_node(g->pool, g->elements[0].attr[0], &se_copy);
    CHECK(se && se->op == EX_ADD);
    if (se && se->op == EX_ADD) {
        ExNodeData left_copy;
        const ExNodeData *left = ex_node(g->pool, se->a, &left_copy);
        CHECK(left && left->op == EX_VAR && left->var == g->params[0].var);
    }
    bg_graph_free(g);
}

static void test_signal_order(BgDiags *diags)
{
    /* s1 uses s3 (declared later); s2 is independent; out uses s1. Dependency order with the
     * file order kept where possible: s3, s1, s2, out. */
    static const char text[] = "<bondgraph>\n"
                               "  <signal name=\"s1\" value=\"2*s3\"/>\n"
                               "  <signal name=\"s2\" value=\"t\"/>\n"
                               "  <signal name=\"s3\" value=\"sin(t)\"/>\n"
                               "  <output name=\"out\" value=\"s1 + s2\"/>\n"
                               "  <MSe id=\"u\" effort=\"out\"/>\n"
                               "  <R id=\"r\" resistance=\"1\"/>\n"
                               "  <bond id=\"b\" from=\"u\" to=\"r\"/>\n"
                               "</bondgraph>\n";
    BgGraph *g = load_text(text, diags);
    CHECK(g != NULL);
    if (!g) return;
    CHECK(g->n_signals == 4);
    CHECK_STR(g->signals[0].name, "s3");
    CHECK_STR(g->signals[1].name, "s1");
    CHECK_STR(g->signals[2].name, "s2");
    CHECK_STR(g->signals[3].name, "out");
    CHECK(g->signals[3].is_output);
    for (int k = 0; k < g->n_signals; k++) {
        const BgSignal *signal = &g->signals[k];
        CHECK(g->vars[signal->var].kind == BG_VAR_SIGNAL && g->vars[signal->var].index == k);
        CHECK(var_of(g, signal->name) == signal->var);
        CHECK_STR(bg_var_name(g, signal->var), signal->name);
    }
    CHECK(g->signals[1].loc.line == line_of_marker(text, "<signal name=\"s1\""));
    bg_graph_free(g);

    /* already in order: unchanged */
    static const char sorted[] = "<bondgraph>\n"
                                 "  <signal name=\"z\" value=\"t\"/>\n"
                                 "  <signal name=\"a\" value=\"z\"/>\n"
                                 "  <signal name=\"m\" value=\"t\"/>\n"
                                 "  <signal name=\"b\" value=\"a*m\"/>\n"
                                 "  <MSe id=\"u\" effort=\"b\"/>\n"
                                 "  <R id=\"r\" resistance=\"1\"/>\n"
                                 "  <bond id=\"b1\" from=\"u\" to=\"r\"/>\n"
                                 "</bondgraph>\n";
    g = load_text(sorted, diags);
    CHECK(g != NULL);
    if (!g) return;
    const char *expect[] = {"z", "a", "m", "b"};
    for (int k = 0; k < 4; k++) CHECK_STR(g->signals[k].name, expect[k]);
    bg_graph_free(g);
}

static void test_io(BgDiags *diags)
{
    bg_diags_clear(diags);
    const char *path = th_path("tests/no/such/file.xml");
    CHECK(bg_graph_load(path, diags) == NULL);
    const BgDiag *diag = bg_diags_get(diags, 0);
    CHECK(diag && diag->code == BG_ERR_IO && diag->line == 0);
    CHECK(diag && diag->file && strcmp(diag->file, path) == 0);
    CHECK(diag && strcmp(diag->message, "cannot open file: No such file or directory") == 0);

    bg_graph_free(NULL);
    bg_diags_clear(diags);
    CHECK(bg_graph_load_memory("", 0, "empty.xml", diags) == NULL);
    CHECK(has_message(diags, "malformed XML"));
    /* diags may be NULL: the result still says it failed */
    CHECK(bg_graph_load_memory("<bondgraph><Q/></bondgraph>", 27, "x.xml", NULL) == NULL);
}

#if LIBXML_VERSION >= 21200
static void quiet(void *user, const xmlError *error)
#else
static void quiet(void *user, xmlErrorPtr error)
#endif
{
    (void)user, (void)error;
}

static void test_schema(BgDiags *diags)
{
    char *schema = bg_schema_text();
    CHECK(schema != NULL);
    if (!schema) return;
    CHECK(strstr(schema, "<element name=\"MTF\">") != NULL);
    CHECK(strstr(schema, "<attribute name=\"inertance\">") != NULL);
    xmlDocPtr doc =
        xmlReadMemory(schema, (int)strlen(schema), NULL, NULL, XML_PARSE_NONET | XML_PARSE_NOERROR);
    CHECK(doc != NULL);
    xmlFreeDoc(doc);
    xmlRelaxNGParserCtxtPtr parser = xmlRelaxNGNewMemParserCtxt(schema, (int)strlen(schema));
    xmlRelaxNGPtr rng = parser ? xmlRelaxNGParse(parser) : NULL;
    CHECK(rng != NULL);
    if (rng) {
        /* the documented example is valid, and an unknown attribute is not */
        xmlRelaxNGValidCtxtPtr valid = xmlRelaxNGNewValidCtxt(rng);
        xmlRelaxNGSetValidStructuredErrors(valid, quiet, NULL);
        doc = xmlReadMemory(msd, (int)strlen(msd), NULL, NULL, XML_PARSE_NONET);
        CHECK(doc && xmlRelaxNGValidateDoc(valid, doc) == 0);
        xmlFreeDoc(doc);
        static const char bad[] = "<bondgraph><I id=\"m\" mas=\"1\"/></bondgraph>";
        xmlRelaxNGValidCtxtPtr valid2 = xmlRelaxNGNewValidCtxt(rng);
        xmlRelaxNGSetValidStructuredErrors(valid2, quiet, NULL);
        doc = xmlReadMemory(bad, (int)strlen(bad), NULL, NULL, XML_PARSE_NONET);
        CHECK(doc && xmlRelaxNGValidateDoc(valid2, doc) != 0);
        xmlFreeDoc(doc);
        xmlRelaxNGFreeValidCtxt(valid);
        xmlRelaxNGFreeValidCtxt(valid2);
        xmlRelaxNGFree(rng);
    }
    xmlRelaxNGFreeParserCtxt(parser);
    bg_free(schema);
    (void)diags;
}

/* Se -> 1 -> (C, 0 -> 1 -> (C, ...)) ... : 100,000 stages, two elements and two bonds each,
 * every object on its own line, plus 100,000 parameters declared in reverse dependency order
 * (a dependency chain as deep as the file is long). */
static void test_big_chain(BgDiags *diags)
{
    enum { N = 100000 };
    BgBuf buf = {0};
    bg_buf_append(&buf, "<bondgraph name=\"chain\">\n<Se id=\"src\" effort=\"p0\"/>\n"
                        "<bond id=\"in\" from=\"src\" to=\"j0\"/>\n");
    for (int k = 0; k < N; k++) /* p_k uses p_(k+1), declared after it */
        bg_buf_printf(&buf, "<parameter name=\"p%d\" value=\"%s%d\"/>\n", k,
                      k == N - 1 ? "" : "1.0001*p", k == N - 1 ? 1 : k + 1);
    for (int k = 0; k < N; k++) {
        bg_buf_printf(&buf, "<%s id=\"j%d\"/>\n<C id=\"c%d\" capacitance=\"p%d\"/>\n",
                      k % 2 ? "zero" : "one", k, k, k);
        bg_buf_printf(&buf, "<bond id=\"a%d\" from=\"j%d\" to=\"c%d\"/>\n", k, k, k);
        if (k + 1 < N)
            bg_buf_printf(&buf, "<bond id=\"b%d\" from=\"j%d\" to=\"j%d\"/>\n", k, k, k + 1);
    }
    bg_buf_append(&buf, "<R id=\"end\" resistance=\"1\"/>\n");
    bg_buf_printf(&buf, "<bond id=\"last\" from=\"j%d\" to=\"end\"/>\n</bondgraph>\n", N - 1);
    size_t length = buf.length;
    char *text = bg_buf_take(&buf);
    CHECK(text != NULL);
    if (!text) return;
    /* the last capacitor and the last element sit near line 500,000: past 65535 */
    char last_c[32], last_c_tag[48];
    snprintf(last_c, sizeof last_c, "c%d", N - 1);
    snprintf(last_c_tag, sizeof last_c_tag, "<C id=\"%s\"", last_c);
    int line_last_c = line_of_marker(text, last_c_tag);
    int line_end = line_of_marker(text, "<R id=\"end\"");
    clock_t start = clock();
    bg_diags_clear(diags);
    BgGraph *g = bg_graph_load_memory(text, length, "chain.xml", diags);
    double seconds = (double)(clock() - start) / CLOCKS_PER_SEC;
    bg_free(text);
    CHECK(g != NULL);
    if (!g) return;
    CHECK(bg_graph_n_elements(g) == 2 * N + 2);
    CHECK(bg_graph_n_bonds(g) == 2 * N + 1);
    CHECK(g->n_states == N);
    CHECK(g->n_params == N);
    /* p(N-1) is declared last and used by everything: it comes first; p0 last */
    CHECK(g->param_order[0] == N - 1 && g->param_order[N - 1] == 0);
    int last = bg_graph_find_element(g, "end");
    CHECK(last == 2 * N + 1);
    /* lines past 65535 are exact */
    int c_last = bg_graph_find_element(g, last_c);
    CHECK(c_last >= 0 && g->elements[c_last].loc.line == line_last_c);
    CHECK(last >= 0 && g->elements[last].loc.line == line_end);
    CHECK(g->elements[bg_graph_find_element(g, "j5")].n_ports == 3);
    /* about 2 s here; anything quadratic would take hours, so the bound only needs to leave
     * room for valgrind and sanitizer builds */
    CHECK_MSG(seconds < 120, "100k-stage chain took %.2f s", seconds);
    bg_graph_free(g);
}

/* The common label attribute is kept as written, for rendering. */
static void test_labels(BgDiags *diags)
{
    static const char text[] = "<bondgraph><Se id='u' effort='1' label='u1(t)'/><one id='j'/>"
                               "<R id='r' resistance='1'/><bond id='b' from='u' to='j'/>"
                               "<bond id='b2' from='j' to='r'/></bondgraph>";
    BgGraph *graph = bg_graph_load_memory(text, sizeof text - 1, "label.xml", diags);
    CHECK(graph != NULL);
    if (!graph) return;
    int u = bg_graph_find_element(graph, "u"), j = bg_graph_find_element(graph, "j");
    CHECK_STR(graph->elements[u].label, "u1(t)");
    CHECK(graph->elements[j].label == NULL);
    bg_graph_free(graph);
}

/* Lines as an editor numbers them (issue 12, item 7): CR-only and CR LF line ends, and text
 * that does not belong in <bondgraph> reported at its own line, not the next element's. */
static int first_error_line(const char *text, const char *containing)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), "lines.xml", diags);
    int line = -1;
    for (int k = 0; k < bg_diags_count(diags) && line < 0; k++) {
        const BgDiag *d = bg_diags_get(diags, k);
        if (d->severity == BG_ERROR && strstr(d->message, containing)) line = d->line;
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
    return line;
}

static void test_line_numbers(void)
{
    static const char *const ends[] = {"\r", "\r\n", "\n"};
    for (int k = 0; k < 3; k++) {
        char text[512];
        snprintf(text, sizeof text,
                 "<?xml version=\"1.0\"?>%s<bondgraph>%s  <Se id=\"u\" effort=\"1\"/>%s"
                 "  <Q id=\"q\"/>%s</bondgraph>%s",
                 ends[k], ends[k], ends[k], ends[k], ends[k]);
        CHECK_MSG(first_error_line(text, "unknown element type 'Q'") == 4,
                  "line ends %d: <Q> reported at line %d, not 4", k,
                  first_error_line(text, "unknown element type 'Q'"));
    }
    static const char stray[] = "<bondgraph>\n  <Se id=\"u\" effort=\"1\"/>\n  stray text\n\n"
                                "  <C id=\"c\" capacitance=\"1\"/>\n</bondgraph>\n";
    CHECK(first_error_line(stray, "unexpected text") == 3);
}

void suite_load(void); /* called by tests/run.c */
void suite_load(void)
{
    BgDiags *diags = bg_diags_new();
    test_msd(diags);
    test_defaults_and_forward_references(diags);
    test_two_port_order(diags);
    test_port_names(diags);
    test_signal_order(diags);
    test_io(diags);
    test_schema(diags);
    test_labels(diags);
    test_big_chain(diags);
    test_line_numbers();
    bg_diags_free(diags);
}
