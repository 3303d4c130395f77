/* Rendering. The Graphviz graph we build is checked structurally, read back from the DOT we
 * generate with cgraph: one node per element, one edge per bond, each bond's half arrow at its
 * `to` end and its causal stroke where bg_graph_bond_stroke says (the conventions of render.c:
 * "lvee" at the power end, "teelvee" there when the stroke is too, "tee" at the other end),
 * one dashed edge per modulation (expected sets derived by hand from the files' expressions and
 * the paper's figures: φ into the MTF of Fig. 2, φ and α3 into the MGY of Fig. 3), one cluster
 * per instance of a composed graph, and a graph that is not causal drawn without strokes with
 * its conflict in red. SVGs must parse as XML (libxml2) and hold a node per element and an edge
 * per bond; PNG and PDF must start with their magic bytes. Nothing is compared byte for byte:
 * the SVG embeds the Graphviz version and layouts drift.
 *
 * Also: the labels as the paper writes them (Greek names, powers, the ":" and "::" forms),
 * Graphviz's errors routed into diagnostics (an unknown layout engine), failing allocations, and
 * the `bond render` command. */
#define _POSIX_C_SOURCE 200809L

#include <dirent.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cgraph.h>
#include <libxml/parser.h>
#include <libxml/tree.h>

#include "../libbond/internal.h"
#include "../render/render.h"
#include "harness.h"
#include "support.h"

/* LeakSanitizer, for this process: the third-party leaks that in-process rendering meets
 * (fontconfig's font cache, which it holds through offsets rather than pointers, Graphviz
 * 2.42's list of engine names in its message about an unknown engine, and what its HTML-like
 * labels' parsers lose); all are in tests/lsan.supp. Graphviz 2.42 also leaks the virtual edges of cluster layouts, and its
 * libraries have no frame pointers, so only a slow unwind names the function: graphs with
 * clusters (instances) are therefore laid out in `bond` processes that run with that unwind and
 * tests/lsan.supp (see with_sanitizer_env), never in this one. Nothing of libbond's is
 * suppressed. Without the sanitizer this function is never called. */
const char *__lsan_default_suppressions(void);
const char *__lsan_default_suppressions(void)
{
    /* HTML-like labels (subscripts): Graphviz 2.42's parser and pango's markup parser lose
     * what they build; without frame pointers only their allocators are named here, Graphviz's
     * gmalloc and GLib's (libbond calls neither: its memory goes through bg_malloc) */
    return "leak:libfontconfig.so\n"
           "leak:gvplugin_list\n"
           "leak:gmalloc\n"
           "leak:libglib-2.0.so\n";
}

static BgGraph *load(const char *relative)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path(relative), diags);
    CHECK_MSG(graph != NULL, "%s: load failed", relative);
    if (!graph) print_diags(diags);
    bg_diags_free(diags);
    return graph;
}

static BgGraph *load_text(const char *text, const char *name)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(text, strlen(text), name, diags);
    CHECK_MSG(graph != NULL, "%s: load failed", name);
    if (!graph) print_diags(diags);
    bg_diags_free(diags);
    return graph;
}

/* Renders graph; returns the bytes (caller frees with bg_free) or NULL after a failed check. */
static char *render(BgGraph *graph, BgRenderFormat format, int show_causality, size_t *length,
                    const char *what)
{
    BgRenderOptions options;
    bg_render_options_init(&options);
    options.format = format;
    options.show_causality = show_causality;
    BgDiags *diags = bg_diags_new();
    char *data = NULL;
    *length = 0;
    BgStatus status = bg_graph_render_memory(graph, &options, &data, length, diags);
    CHECK_MSG(status == BG_OK && data && *length > 0, "%s: render failed: %s", what,
              bg_status_message(status));
    CHECK_MSG(bg_diags_errors(diags) == 0, "%s: render reported errors", what);
    if (status != BG_OK || bg_diags_errors(diags) > 0) print_diags(diags);
    bg_diags_free(diags);
    return data;
}

/* The DOT of graph, read back by cgraph (caller closes with agclose), or NULL. */
static Agraph_t *render_dot(BgGraph *graph, int show_causality, const char *what)
{
    size_t length;
    char *text = render(graph, BG_RENDER_DOT, show_causality, &length, what);
    if (!text) return NULL;
    Agraph_t *dot = agmemread(text);
    CHECK_MSG(dot != NULL, "%s: the DOT does not parse back", what);
    if (!dot) fprintf(stderr, "%s\n", text);
    bg_free(text);
    return dot;
}

static const char *attr(void *object, const char *name)
{
    const char *value = agget(object, (char *)name);
    return value ? value : "";
}

/* 1 if the space-separated class attribute of object holds word. */
static int has_class(void *object, const char *word)
{
    const char *classes = attr(object, "class");
    size_t length = strlen(word);
    for (const char *c = classes; (c = strstr(c, word)) != NULL; c += length)
        if ((c == classes || c[-1] == ' ') && (c[length] == ' ' || c[length] == '\0')) return 1;
    return 0;
}

static int count_edges_of_class(Agraph_t *dot, const char *word)
{
    int count = 0;
    for (Agnode_t *node = agfstnode(dot); node; node = agnxtnode(dot, node))
        for (Agedge_t *edge = agfstout(dot, node); edge; edge = agnxtout(dot, edge))
            count += has_class(edge, word);
    return count;
}

static Agedge_t *find_bond_edge(Agraph_t *dot, const char *bond_id)
{
    char id[256];
    snprintf(id, sizeof id, "bond-%s", bond_id);
    for (Agnode_t *node = agfstnode(dot); node; node = agnxtnode(dot, node))
        for (Agedge_t *edge = agfstout(dot, node); edge; edge = agnxtout(dot, edge))
            if (has_class(edge, "bond") && strcmp(attr(edge, "id"), id) == 0) return edge;
    return NULL;
}

/* One node per element (named by its id, class "element", id "element-ID"). */
static void check_elements(const BgGraph *graph, Agraph_t *dot, const char *what)
{
    int n_element_nodes = 0;
    for (Agnode_t *node = agfstnode(dot); node; node = agnxtnode(dot, node))
        n_element_nodes += has_class(node, "element");
    CHECK_MSG(n_element_nodes == bg_graph_n_elements(graph), "%s: %d element nodes for %d elements",
              what, n_element_nodes, bg_graph_n_elements(graph));
    for (int i = 0; i < bg_graph_n_elements(graph); i++) {
        const char *id = bg_graph_element_id(graph, i);
        Agnode_t *node = agnode(dot, (char *)id, 0);
        CHECK_MSG(node && has_class(node, "element"), "%s: no node for element '%s'", what, id);
        if (!node) continue;
        char expected[256];
        snprintf(expected, sizeof expected, "element-%s", id);
        CHECK_STR(attr(node, "id"), expected);
        CHECK_MSG(*attr(node, "label"), "%s: element '%s' has no label", what, id);
    }
}

/* One edge per bond, between the bond's two elements, with the half arrow at the bond's `to`
 * end and the stroke where causality put it (or none when strokes is 0). */
static void check_bonds(const BgGraph *graph, Agraph_t *dot, int strokes, const char *what)
{
    int n_bonds = bg_graph_n_bonds(graph);
    CHECK_MSG(count_edges_of_class(dot, "bond") == n_bonds, "%s: %d bond edges for %d bonds", what,
              count_edges_of_class(dot, "bond"), n_bonds);
    for (int b = 0; b < n_bonds; b++) {
        const char *id = bg_graph_bond_id(graph, b);
        Agedge_t *edge = find_bond_edge(dot, id);
        CHECK_MSG(edge != NULL, "%s: no edge for bond '%s'", what, id);
        if (!edge) continue;
        const char *tail = bg_graph_element_id(graph, bg_graph_bond_tail(graph, b));
        const char *head = bg_graph_element_id(graph, bg_graph_bond_head(graph, b));
        const char *from = agnameof(agtail(edge)), *to = agnameof(aghead(edge));
        int forward = strcmp(from, tail) == 0 && strcmp(to, head) == 0;
        int reversed = strcmp(from, head) == 0 && strcmp(to, tail) == 0;
        CHECK_MSG(forward || reversed, "%s: bond '%s' (%s -> %s) drawn between %s and %s", what, id,
                  tail, head, from, to);
        CHECK_STR(attr(edge, "dir"), "both");
        /* the arrow at the bond's head element and the one at its tail element */
        const char *at_head = attr(edge, forward ? "arrowhead" : "arrowtail");
        const char *at_tail = attr(edge, forward ? "arrowtail" : "arrowhead");
        BgStroke stroke = strokes ? bg_graph_bond_stroke(graph, b) : BG_STROKE_NONE;
        const char *want_head = stroke == BG_STROKE_HEAD ? "teelvee" : "lvee";
        const char *want_tail = stroke == BG_STROKE_TAIL ? "tee" : "none";
        CHECK_MSG(strcmp(at_head, want_head) == 0 && strcmp(at_tail, want_tail) == 0,
                  "%s: bond '%s' (stroke %d): arrows '%s' at %s, '%s' at %s; expected '%s', '%s'",
                  what, id, (int)stroke, at_head, head, at_tail, tail, want_head, want_tail);
    }
}

typedef struct {
    const char *from, *to; /* DOT node names: an element id, or "signal:NAME" */
} Arrow;

/* The modulation edge from -> to (there may be a bond between them too), or NULL. */
static Agedge_t *find_modulation_edge(Agraph_t *dot, const char *from_name, const char *to_name)
{
    Agnode_t *from = agnode(dot, (char *)from_name, 0);
    Agnode_t *to = agnode(dot, (char *)to_name, 0);
    if (!from || !to) return NULL;
    for (Agedge_t *edge = agfstout(dot, from); edge; edge = agnxtout(dot, edge))
        if (aghead(edge) == to && has_class(edge, "modulation")) return edge;
    return NULL;
}

/* The dashed modulation edges are exactly the expected ones. */
static void check_modulations(Agraph_t *dot, const Arrow *expected, int n_expected,
                              const char *what)
{
    int n_found = 0;
    for (Agnode_t *node = agfstnode(dot); node; node = agnxtnode(dot, node))
        for (Agedge_t *edge = agfstout(dot, node); edge; edge = agnxtout(dot, edge)) {
            if (!has_class(edge, "modulation")) continue;
            n_found++;
            CHECK_STR(attr(edge, "style"), "dashed");
            CHECK_STR(attr(edge, "arrowhead"), "normal");
            int known = 0;
            for (int k = 0; k < n_expected; k++)
                known |= strcmp(agnameof(agtail(edge)), expected[k].from) == 0 &&
                         strcmp(agnameof(aghead(edge)), expected[k].to) == 0;
            CHECK_MSG(known, "%s: unexpected modulation %s -> %s", what, agnameof(agtail(edge)),
                      agnameof(aghead(edge)));
        }
    CHECK_MSG(n_found == n_expected, "%s: %d modulation edges, expected %d", what, n_found,
              n_expected);
    for (int k = 0; k < n_expected; k++)
        CHECK_MSG(find_modulation_edge(dot, expected[k].from, expected[k].to),
                  "%s: no modulation %s -> %s", what, expected[k].from, expected[k].to);
}

static int any_arrow_has(Agraph_t *dot, const char *shape)
{
    for (Agnode_t *node = agfstnode(dot); node; node = agnxtnode(dot, node))
        for (Agedge_t *edge = agfstout(dot, node); edge; edge = agnxtout(dot, edge))
            if (strstr(attr(edge, "arrowhead"), shape) || strstr(attr(edge, "arrowtail"), shape))
                return 1;
    return 0;
}

/* ---- SVG ---------------------------------------------------------------------------------- */

/* Counts <g> elements whose class holds word and whose id starts with prefix; marks the ids
 * found (after the prefix) in found[] by looking them up with lookup. */
typedef struct {
    int n_nodes, n_edges;
    int *element_seen, *bond_seen;
    const BgGraph *graph;
    int n_greek; /* text nodes holding a Greek letter */
} SvgCount;

static int class_holds(const char *classes, const char *word)
{
    size_t length = strlen(word);
    for (const char *c = classes; (c = strstr(c, word)) != NULL; c += length)
        if ((c == classes || c[-1] == ' ') && (c[length] == ' ' || c[length] == '\0')) return 1;
    return 0;
}

static void walk_svg(xmlNode *node, SvgCount *count)
{
    for (; node; node = node->next) {
        if (node->type == XML_ELEMENT_NODE && strcmp((const char *)node->name, "g") == 0) {
            xmlChar *classes = xmlGetProp(node, (const xmlChar *)"class");
            xmlChar *id = xmlGetProp(node, (const xmlChar *)"id");
            if (classes && id) {
                const char *text = (const char *)id;
                if (class_holds((const char *)classes, "node") &&
                    strncmp(text, "element-", 8) == 0) {
                    int i = bg_graph_find_element(count->graph, text + 8);
                    if (i >= 0) count->element_seen[i]++;
                    count->n_nodes++;
                }
                if (class_holds((const char *)classes, "edge") && strncmp(text, "bond-", 5) == 0) {
                    int b = bg_graph_find_bond(count->graph, text + 5);
                    if (b >= 0) count->bond_seen[b]++;
                    count->n_edges++;
                }
            }
            xmlFree(classes);
            xmlFree(id);
        }
        if (node->type == XML_TEXT_NODE && node->content &&
            (strstr((const char *)node->content, "φ") || strstr((const char *)node->content, "α")))
            count->n_greek++;
        walk_svg(node->children, count);
    }
}

/* The SVG parses as XML and holds one node per element and one edge per bond. Returns the
 * number of text nodes with Greek letters. */
static int check_svg(const BgGraph *graph, const char *svg, size_t length, const char *what)
{
    xmlDoc *doc = xmlReadMemory(svg, (int)length, "render.svg", NULL, XML_PARSE_NONET);
    CHECK_MSG(doc != NULL, "%s: the SVG does not parse as XML", what);
    if (!doc) return 0;
    xmlNode *root = xmlDocGetRootElement(doc);
    CHECK_MSG(root && strcmp((const char *)root->name, "svg") == 0, "%s: root is not <svg>", what);
    int n = bg_graph_n_elements(graph), m = bg_graph_n_bonds(graph);
    SvgCount count = {
        0, 0, calloc((size_t)n + 1, sizeof(int)), calloc((size_t)m + 1, sizeof(int)), graph, 0};
    walk_svg(root, &count);
    CHECK_MSG(count.n_nodes == n, "%s: SVG has %d element nodes for %d elements", what,
              count.n_nodes, n);
    CHECK_MSG(count.n_edges == m, "%s: SVG has %d bond edges for %d bonds", what, count.n_edges, m);
    for (int i = 0; i < n; i++)
        CHECK_MSG(count.element_seen[i] == 1, "%s: SVG: element '%s' drawn %d times", what,
                  bg_graph_element_id(graph, i), count.element_seen[i]);
    for (int b = 0; b < m; b++)
        CHECK_MSG(count.bond_seen[b] == 1, "%s: SVG: bond '%s' drawn %d times", what,
                  bg_graph_bond_id(graph, b), count.bond_seen[b]);
    free(count.element_seen);
    free(count.bond_seen);
    xmlFreeDoc(doc);
    return count.n_greek;
}

/* ---- The models ------------------------------------------------------------------------- */

static const char *bond_path; /* BG_BOND */
static char work_dir[64];     /* a fresh directory under /tmp */

/* The sanitizer build of `bond` leaks what Graphviz leaks (see the top): its processes get
 * tests/lsan.supp and a stack unwind deep enough to name Graphviz's functions. No effect on a
 * normal build. */
static void with_sanitizer_env(int on)
{
    static char *saved_asan, *saved_lsan;
    if (on) {
        const char *asan = getenv("ASAN_OPTIONS"), *lsan = getenv("LSAN_OPTIONS");
        saved_asan = asan ? strdup(asan) : NULL;
        saved_lsan = lsan ? strdup(lsan) : NULL;
        char text[1024];
        snprintf(text, sizeof text, "%s%sfast_unwind_on_malloc=0", asan ? asan : "",
                 asan ? ":" : "");
        setenv("ASAN_OPTIONS", text, 1);
        snprintf(text, sizeof text, "suppressions=%s", th_path("tests/lsan.supp"));
        setenv("LSAN_OPTIONS", text, 1);
        return;
    }
    if (saved_asan)
        setenv("ASAN_OPTIONS", saved_asan, 1);
    else
        unsetenv("ASAN_OPTIONS");
    if (saved_lsan)
        setenv("LSAN_OPTIONS", saved_lsan, 1);
    else
        unsetenv("LSAN_OPTIONS");
    free(saved_asan);
    free(saved_lsan);
    saved_asan = saved_lsan = NULL;
}

/* The whole file (caller frees with free), or NULL. */
static char *read_whole(const char *path, size_t *length)
{
    FILE *file = fopen(path, "rb");
    if (!file) return NULL;
    size_t capacity = 1 << 16, used = 0;
    char *text = malloc(capacity);
    while (text) {
        used += fread(text + used, 1, capacity - used - 1, file);
        if (used < capacity - 1) break;
        char *grown = realloc(text, capacity * 2);
        if (!grown) {
            free(text);
            text = NULL;
        }
        text = grown;
        capacity *= 2;
    }
    fclose(file);
    if (text) text[used] = '\0';
    *length = used;
    return text;
}

static int has_instances(const BgGraph *graph)
{
    for (int i = 0; i < bg_graph_n_elements(graph); i++)
        if (strchr(bg_graph_element_id(graph, i), '.')) return 1;
    return 0;
}

/* Every model we ship: loads, renders to DOT with the strokes of its causality (or none, and
 * its conflicts marked, when it is not causal), and to an SVG holding all of it. */
static void check_model(const char *relative)
{
    BgGraph *graph = load(relative);
    if (!graph) return;
    Agraph_t *dot = render_dot(graph, 1, relative);
    if (dot) {
        check_elements(graph, dot, relative);
        /* strokes are drawn when every element's causal pattern holds */
        int causal = 1;
        for (Agnode_t *node = agfstnode(dot); node; node = agnxtnode(dot, node))
            if (has_class(node, "conflict")) causal = 0;
        BgStatus status = graph->causality_status;
        CHECK_MSG(causal == (status == BG_OK || status == BG_ERR_DERIVATIVE ||
                             status == BG_ERR_ALGEBRAIC),
                  "%s: causality %s but %s", relative, bg_status_message(status),
                  causal ? "no conflict drawn" : "a conflict drawn");
        check_bonds(graph, dot, causal, relative);
        agclose(dot);
    }
    size_t length = 0;
    if (!has_instances(graph)) {
        char *svg = render(graph, BG_RENDER_SVG, 1, &length, relative);
        if (svg) check_svg(graph, svg, length, relative);
        bg_free(svg);
    } else if (bond_path) {
        /* laid out with clusters: in a `bond` process (see the top of the file) */
        char path[256], command[1024];
        snprintf(path, sizeof path, "%s/model.svg", work_dir);
        snprintf(command, sizeof command, "'%s' render '%s' -o '%s' 2>/dev/null", bond_path,
                 th_path(relative), path);
        CHECK_MSG(system(command) == 0, "%s: bond render failed", relative);
        char *svg = read_whole(path, &length);
        CHECK_MSG(svg != NULL, "%s: no SVG written", relative);
        if (svg) check_svg(graph, svg, length, relative);
        free(svg);
    }
    bg_graph_free(graph);
}

static void check_all_models(void)
{
    const char *dirs[] = {"graphs", "tests/models"};
    int n_models = 0;
    for (int d = 0; d < 2; d++) {
        DIR *dir = opendir(th_path(dirs[d]));
        CHECK_MSG(dir != NULL, "cannot list %s", dirs[d]);
        if (!dir) continue;
        struct dirent *entry;
        while ((entry = readdir(dir)) != NULL) {
            size_t length = strlen(entry->d_name);
            if (length < 5 || strcmp(entry->d_name + length - 4, ".xml") != 0) continue;
            char relative[512];
            snprintf(relative, sizeof relative, "%s/%s", dirs[d], entry->d_name);
            check_model(relative);
            n_models++;
        }
        closedir(dir);
    }
    CHECK(n_models >= 10);
}

/* Fig. 2: φ, the integral of the wheel port's flow, modulates the MTF (through β(φ) too: one
 * arrow); the torso port's bond is named y1 = ψ̇. */
static void check_fig2(void)
{
    BgGraph *graph = load("graphs/fig2.xml");
    if (!graph) return;
    Agraph_t *dot = render_dot(graph, 1, "fig2");
    if (dot) {
        CHECK(graph->causality_status == BG_OK);
        check_elements(graph, dot, "fig2");
        check_bonds(graph, dot, 1, "fig2");
        static const Arrow arrows[] = {{"signal:phi", "mtf"}};
        check_modulations(dot, arrows, 1, "fig2");
        Agnode_t *phi = agnode(dot, "signal:phi", 0);
        CHECK(phi && has_class(phi, "signal"));
        if (phi) CHECK_STR(attr(phi, "label"), "φ");
        Agedge_t *torso = find_bond_edge(dot, "b_torso");
        if (torso) CHECK_STR(attr(torso, "label"), "y1 = ψ̇");
        Agedge_t *wheel = find_bond_edge(dot, "b_wheel");
        if (wheel) CHECK_STR(attr(wheel, "label"), "y2 = φ̇");
        CHECK(agfstsubg(dot) == NULL); /* no instances, no clusters */
        agclose(dot);
    }
    size_t length;
    char *svg = render(graph, BG_RENDER_SVG, 1, &length, "fig2 svg");
    if (svg)
        CHECK_MSG(check_svg(graph, svg, length, "fig2 svg") >= 3, "fig2: no Greek text in the SVG");
    bg_free(svg);
    char *png = render(graph, BG_RENDER_PNG, 1, &length, "fig2 png");
    CHECK(png && length > 8 && memcmp(png, "\x89PNG\r\n\x1a\n", 8) == 0);
    bg_free(png);
    char *pdf = render(graph, BG_RENDER_PDF, 1, &length, "fig2 pdf");
    CHECK(pdf && length > 5 && memcmp(pdf, "%PDF-", 5) == 0);
    bg_free(pdf);

    /* without causality: no strokes, and causality is not run */
    BgGraph *plain = load("graphs/fig2.xml");
    Agraph_t *bare = plain ? render_dot(plain, 0, "fig2 no causality") : NULL;
    if (bare) {
        CHECK(!any_arrow_has(bare, "tee"));
        check_bonds(plain, bare, 0, "fig2 no causality");
        CHECK(!plain->causality_done);
        agclose(bare);
    }
    bg_graph_free(plain);
    bg_graph_free(graph);
}

/* Fig. 3: φ and the state α3 of I(α3) modulate the MGY; φ (through β) the MTF. */
static void check_fig3(void)
{
    if (access(th_path("graphs/fig3.xml"), R_OK) != 0) return;
    BgGraph *graph = load("graphs/fig3.xml");
    if (!graph) return;
    Agraph_t *dot = render_dot(graph, 1, "fig3");
    if (dot) {
        check_bonds(graph, dot, 1, "fig3");
        static const Arrow arrows[] = {
            {"signal:phi", "mgy"}, {"I_wheels", "mgy"}, {"signal:phi", "mtf"}};
        check_modulations(dot, arrows, 3, "fig3");
        Agedge_t *alpha3 = find_modulation_edge(dot, "I_wheels", "mgy");
        if (alpha3) CHECK_STR(attr(alpha3, "label"), "α3");
        agclose(dot);
    }
    bg_graph_free(graph);
}

/* The cluster of a dotted id: cluster_a, inside it cluster_a.b, ... labelled a, b. */
static void check_in_cluster(Agraph_t *dot, const char *id, const char *what)
{
    Agraph_t *parent = dot;
    Agnode_t *node = agnode(dot, (char *)id, 0);
    CHECK_MSG(node != NULL, "%s: no node '%s'", what, id);
    if (!node) return;
    const char *start = id;
    for (const char *dot_at = strchr(id, '.'); dot_at; dot_at = strchr(dot_at + 1, '.')) {
        char name[256], label[256];
        snprintf(name, sizeof name, "cluster_%.*s", (int)(dot_at - id), id);
        snprintf(label, sizeof label, "%.*s", (int)(dot_at - start), start);
        start = dot_at + 1;
        Agraph_t *cluster = agsubg(parent, name, 0);
        CHECK_MSG(cluster != NULL, "%s: no subgraph %s for '%s'", what, name, id);
        if (!cluster) return;
        CHECK_STR(attr(cluster, "label"), label);
        parent = cluster;
    }
    CHECK_MSG(agsubnode(parent, node, 0) != NULL, "%s: '%s' is not in its cluster", what, id);
}

/* Composed graphs: one cluster per instance (nested for an instance of a composite). */
static void check_clusters(const char *relative, const char *const *clusters, int n_clusters)
{
    if (access(th_path(relative), R_OK) != 0) return;
    BgGraph *graph = load(relative);
    if (!graph) return;
    Agraph_t *dot = render_dot(graph, 1, relative);
    if (dot) {
        check_elements(graph, dot, relative);
        for (int i = 0; i < bg_graph_n_elements(graph); i++)
            check_in_cluster(dot, bg_graph_element_id(graph, i), relative);
        for (int k = 0; k < n_clusters; k++) {
            Agraph_t *cluster = agsubg(dot, (char *)clusters[k], 0);
            CHECK_MSG(cluster && has_class(cluster, "instance"), "%s: no %s", relative,
                      clusters[k]);
        }
        agclose(dot);
    }
    bg_graph_free(graph);
}

/* Fig. 4: the controller and the board as clusters; φ modulates both MTFs, the controller's
 * state x_t its own MTF. */
static void check_fig4(void)
{
    static const char *const clusters[] = {"cluster_board", "cluster_controller"};
    check_clusters("graphs/fig4.xml", clusters, 2);
    if (access(th_path("graphs/fig4.xml"), R_OK) != 0) return;
    BgGraph *graph = load("graphs/fig4.xml");
    Agraph_t *dot = graph ? render_dot(graph, 1, "fig4") : NULL;
    if (dot) {
        check_bonds(graph, dot, 1, "fig4");
        static const Arrow arrows[] = {{"signal:board.phi", "board.mtf"},
                                       {"signal:board.phi", "controller.mtf"},
                                       {"controller.Ct", "controller.mtf"}};
        check_modulations(dot, arrows, 3, "fig4");
        agclose(dot);
    }
    bg_graph_free(graph);
    static const char *const nested[] = {"cluster_inner"};
    check_clusters("tests/models/compose_nested.xml", nested, 1);
}

/* Not causal: two flow sources on one 1-junction. No strokes; the junction and the two bonds
 * that both impose its flow in red; the render succeeds, causality's findings as warnings. */
static void check_conflict(const char *relative, const char *junction, const char *bond_a,
                           const char *bond_b, const char *fine_bond)
{
    BgGraph *graph = load(relative);
    if (!graph) return;
    BgDiags *diags = bg_diags_new();
    char *text = NULL;
    size_t length = 0;
    BgRenderOptions options;
    bg_render_options_init(&options);
    options.format = BG_RENDER_DOT;
    CHECK(bg_graph_render_memory(graph, &options, &text, &length, diags) == BG_OK);
    CHECK_MSG(bg_diags_errors(diags) == 0 && bg_diags_count(diags) >= 1,
              "%s: expected causality warnings only (%d diagnostics, %d errors)", relative,
              bg_diags_count(diags), bg_diags_errors(diags));
    CHECK(graph->causality_status == BG_ERR_CAUSALITY);
    Agraph_t *dot = text ? agmemread(text) : NULL;
    CHECK(dot != NULL);
    if (dot) {
        check_elements(graph, dot, relative);
        check_bonds(graph, dot, 0, relative);
        CHECK(!any_arrow_has(dot, "tee"));
        Agnode_t *node = agnode(dot, (char *)junction, 0);
        CHECK(node && has_class(node, "conflict"));
        if (node) CHECK_STR(attr(node, "fontcolor"), "red");
        int n_conflict_nodes = 0;
        for (Agnode_t *n = agfstnode(dot); n; n = agnxtnode(dot, n))
            n_conflict_nodes += has_class(n, "conflict");
        CHECK(n_conflict_nodes == 1);
        const char *red[] = {bond_a, bond_b};
        for (int k = 0; k < 2; k++) {
            Agedge_t *edge = find_bond_edge(dot, red[k]);
            CHECK_MSG(edge && has_class(edge, "conflict"), "%s: bond %s not marked", relative,
                      red[k]);
            if (edge) CHECK_STR(attr(edge, "color"), "red");
        }
        Agedge_t *fine = find_bond_edge(dot, fine_bond);
        CHECK(fine && !has_class(fine, "conflict"));
        agclose(dot);
    }
    bg_free(text);
    bg_diags_free(diags);
    bg_graph_free(graph);
}

/* Derivative causality is causal: strokes drawn, the dependent inertia in red. */
static void check_derivative(void)
{
    BgGraph *graph = load("tests/models/derivative_two_i.xml");
    Agraph_t *dot = graph ? render_dot(graph, 1, "derivative_two_i") : NULL;
    if (dot) {
        check_bonds(graph, dot, 1, "derivative_two_i");
        int n_marked = 0;
        for (int i = 0; i < bg_graph_n_elements(graph); i++) {
            Agnode_t *node = agnode(dot, (char *)bg_graph_element_id(graph, i), 0);
            int marked = node && has_class(node, "derivative");
            CHECK(marked == bg_graph_element_derivative(graph, i));
            n_marked += marked;
        }
        CHECK(n_marked == 1);
        agclose(dot);
    }
    bg_graph_free(graph);
}

/* ---- Labels ------------------------------------------------------------------------------- */

/* A graph of every label form, with modulations through signals (β(φ)), by a storage
 * element's state (α3), and by an input signal (u1 into an MSe; not into the Se). */
static const char labels_model[] =
    "<bondgraph name='labels'>\n"
    "  <parameter name='J_t' value='2'/><parameter name='k' value='3'/>\n"
    "  <parameter name='b' value='0.5'/><parameter name='m' value='4'/>\n"
    "  <signal name='u1' value='sin(t)'/>\n"
    "  <signal name='beta' value='sqrt(m - sin(phi)^2)'/>\n"
    "  <Se id='src' effort='u1'/>\n"
    "  <zero id='j0'/>\n"
    "  <I id='inertia' inertance='J_t' state='p'/>\n"
    "  <MTF id='mtf' modulus='sin(phi)/beta'/>\n"
    "  <one id='j1'/>\n"
    "  <I id='board' energy='alpha1^2/2' state='alpha1'/>\n"
    "  <C id='spring' capacitance='1/k' state='q'/>\n"
    "  <R id='damper' resistance='b'/>\n"
    "  <R id='odd' effort='b*f^3' label='R \\ x'/>\n"
    "  <MGY id='mgy' modulus='k*cos(phi)*alpha3'/>\n"
    "  <I id='other' inertance='m' state='p2'/>\n"
    "  <MSe id='drive' effort='u1'/>\n"
    "  <Se id='wheel_src' effort='1'/>\n"
    "  <I id='rotor' energy='alpha3^2/(2*J_t)' state='alpha3'/>\n"
    "  <bond id='b1' from='src' to='j0'/><bond id='b2' from='j0' to='inertia'/>\n"
    "  <bond id='b3' from='j0' to='mtf'/><bond id='b4' from='mtf' to='j1'/>\n"
    "  <bond id='b5' from='j1' to='board'/><bond id='b6' from='j1' to='spring'/>\n"
    "  <bond id='b7' from='j1' to='damper'/><bond id='b8' from='j1' to='mgy'/>\n"
    "  <bond id='b9' from='mgy' to='other'/><bond id='b10' from='drive' to='j1'/>\n"
    "  <bond id='b11' from='j1' to='odd'/><bond id='bw' from='wheel_src' to='rotor'/>\n"
    "  <integral name='phi' rate='flow(bw)'/>\n"
    "  <integral name='psi' rate='flow(b1)'/>\n"
    "  <integral name='z_body' rate='flow(b7)'/>\n"
    "  <integral name='alpha2' rate='flow(b9)'/>\n"
    "  <output name='y1' value='flow(b1)'/>\n"
    "</bondgraph>\n";

static void check_label(Agraph_t *dot, const char *id, const char *expected)
{
    Agnode_t *node = agnode(dot, (char *)id, 0);
    CHECK_MSG(node != NULL, "labels: no node '%s'", id);
    if (node) CHECK_STR(attr(node, "label"), expected);
}

static void check_labels(void)
{
    BgGraph *graph = load_text(labels_model, "labels.xml");
    Agraph_t *dot = graph ? render_dot(graph, 1, "labels") : NULL;
    if (dot) {
        check_label(dot, "src", "Se : u1");
        check_label(dot, "j0", "0");
        check_label(dot, "j1", "1");
        check_label(dot, "inertia", "I : J<SUB>t</SUB>"); /* an HTML-like label */
        check_label(dot, "mtf", "MTF : sin(φ)/β");
        check_label(dot, "board", "I :: ½α1²");
        check_label(dot, "spring", "C : 1/k");
        check_label(dot, "damper", "R : b");
        check_label(dot, "odd", "R \\\\ x"); /* a backslash is escaped for Graphviz */
        check_label(dot, "drive", "MSe : u1");
        check_label(dot, "rotor", "I :: α3²/(2J<SUB>t</SUB>)");
        check_label(dot, "signal:phi", "φ");
        check_label(dot, "signal:u1", "u1");
        Agedge_t *port = find_bond_edge(dot, "b1");
        if (port) CHECK_STR(attr(port, "label"), "y1 = ψ̇");
        /* the dot of a derivative sits on the base letter, not on a subscript or a digit */
        Agedge_t *damper = find_bond_edge(dot, "b7"), *other = find_bond_edge(dot, "b9");
        if (damper) CHECK_STR(attr(damper, "label"), "z\xcc\x87<SUB>body</SUB>");
        if (other) CHECK_STR(attr(other, "label"), "α\xcc\x87" "2");
        static const Arrow arrows[] = {
            {"signal:phi", "mtf"}, {"signal:phi", "mgy"}, {"rotor", "mgy"}, {"signal:u1", "drive"}};
        check_modulations(dot, arrows, 4, "labels");
        check_bonds(graph, dot, graph->causality_status == BG_OK, "labels");
        agclose(dot);
    }
    bg_graph_free(graph);
}

/* A 1-junction where five bonds have their causal strokes (every bond but the inertia's,
 * which sets the common flow): drawn as small as its label, their ends meet in one point and
 * the strokes read as one bracket. Its node is as large as the strokes side by side (0.08 in
 * a stroke, one spare: the rule of add_element); an element with one stroke keeps its size. */
static const char crowded_model[] =
    "<bondgraph name='crowded'>\n"
    "  <Se id='u' effort='1'/><one id='j'/><I id='m' inertance='1'/>\n"
    "  <R id='r1' resistance='1'/><R id='r2' resistance='2'/>\n"
    "  <C id='c1' capacitance='1'/><C id='c2' capacitance='1'/>\n"
    "  <bond id='b1' from='u' to='j'/><bond id='b2' from='j' to='m'/>\n"
    "  <bond id='b3' from='j' to='r1'/><bond id='b4' from='j' to='r2'/>\n"
    "  <bond id='b5' from='j' to='c1'/><bond id='b6' from='j' to='c2'/>\n"
    "</bondgraph>\n";

static void check_crowded_strokes(void)
{
    BgGraph *graph = load_text(crowded_model, "crowded.xml");
    Agraph_t *dot = graph ? render_dot(graph, 1, "crowded") : NULL;
    if (dot) {
        Agnode_t *junction = agnode(dot, "j", 0), *mass = agnode(dot, "m", 0);
        CHECK(junction && mass);
        if (junction) {
            double width = atof(attr(junction, "width")), height = atof(attr(junction, "height"));
            CHECK_MSG(width >= 0.08 * 6 - 1e-9 && height >= 0.08 * 6 - 1e-9,
                      "junction of 5 strokes drawn %g x %g in", width, height);
        }
        if (mass) CHECK_MSG(atof(attr(mass, "width")) == 0, "an inertia with one stroke grew");
        agclose(dot);
    }
    bg_graph_free(graph);
}

static void check_name(const char *name, const char *expected)
{
    BgBuf buf = {0};
    bg_render_name(&buf, name, 1);
    char *text = bg_buf_take(&buf);
    CHECK_STR(text, expected);
    bg_free(text);
}

static BgGraph *expr_graph;

static int resolve_name(void *user, const char *name, ExRefKind kind)
{
    (void)user;
    if (kind != EX_REF_NAME) return -1;
    return bg_names_get(expr_graph->names, name);
}

static void check_expr(const char *text, const char *expected)
{
    ExError err;
    ExNode node = ex_parse(expr_graph->pool, text, resolve_name, NULL, &err);
    CHECK_MSG(node != EX_NONE, "cannot parse '%s': %s", text, err.message);
    if (node == EX_NONE) return;
    BgBuf buf = {0};
    bg_render_expr(&buf, expr_graph, node, 1);
    char *printed = bg_buf_take(&buf);
    CHECK_MSG(printed && strcmp(printed, expected) == 0, "'%s' drawn as '%s', expected '%s'", text,
              printed ? printed : "(null)", expected);
    bg_free(printed);
}

static void check_math(void)
{
    check_name("alpha1", "α1");
    {
        /* --no-greek: as written, the subscript kept */
        BgBuf plain = {0};
        bg_render_name(&plain, "omega_load", 0);
        char *text = bg_buf_take(&plain);
        CHECK_STR(text, "omega\x01load\x02");
        bg_free(text);
    }
    check_name("phi", "φ");
    check_name("beta", "β");
    check_name("J_t", "J\x01t\x02"); /* subscript marks, see render.h */
    check_name("x_phi", "x\x01φ\x02");
    check_name("Omega", "Ω");
    check_name("theta0", "θ0");
    check_name("a2_0", "a2\x01" "0\x02");
    check_name("betax", "betax");
    check_name("eta", "η");
    check_name("board.alpha1", "α1");
    check_name("ctl.J_t", "J\x01t\x02");
    check_name("_x", "_x");
    check_name("k_", "k_");

    expr_graph = load_text(labels_model, "labels.xml");
    if (!expr_graph) return;
    check_expr("-sin(phi)/beta", "−sin(φ)/β");
    check_expr("alpha1^2/2", "½α1²");
    check_expr("(k + m)/2", "(k + m)/2");
    check_expr("k^2/5", "k²/5");
    check_expr("0.5*alpha1^2", "½α1²");
    check_expr("k*m", "k·m");
    check_expr("2*J_t", "2J\x01t\x02");
    check_expr("m^-1", "m⁻¹");
    check_expr("m^b", "m^b");
    check_expr("sqrt(k)", "√k");
    check_expr("sqrt(k + m)", "√(k + m)");
    check_expr("abs(k - m)", "|k − m|");
    check_expr("k + -m", "k − m");
    check_expr("k - (m - b)", "k − (m − b)");
    check_expr("(k + m)*b", "(k + m)·b");
    check_expr("k/(m*b)", "k/(m·b)");
    check_expr("pi/2", "π/2");
    check_expr("log(k)", "ln(k)");
    check_expr("2*3^k", "2·3^k");
    bg_graph_free(expr_graph);
    expr_graph = NULL;
}

/* ---- Errors, files, allocation failures ---------------------------------------------------- */

static int probe_messages;
static int probe_handler(char *message)
{
    (void)message;
    probe_messages++;
    return 0;
}

static int diags_mention(const BgDiags *diags, BgSeverity severity, const char *part)
{
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        if (diag->severity == severity && strstr(diag->message, part)) return 1;
    }
    return 0;
}

static void check_errors(const char *dir)
{
    BgGraph *graph = load("tests/models/msd.xml");
    if (!graph) return;
    BgDiags *diags = bg_diags_new();
    BgRenderOptions options;
    bg_render_options_init(&options);
    char *data = (char *)"sentinel";
    size_t length = 7;

    /* Graphviz's own error, routed into diags; the caller's handler is put back */
    agusererrf previous = agseterrf(probe_handler);
    options.engine = "no_such_engine";
    CHECK(bg_graph_render_memory(graph, &options, &data, &length, diags) == BG_ERR_RENDER);
    CHECK(data == NULL && length == 0);
    CHECK_MSG(diags_mention(diags, BG_ERROR, "no_such_engine"),
              "the unknown engine is not reported");
    CHECK_MSG(diags_mention(diags, BG_ERROR, "Graphviz: Layout type"),
              "Graphviz's message is not routed into the diagnostics");
    CHECK(probe_messages == 0);
    agerr(AGERR, "probe\n");
    CHECK(probe_messages > 0);
    agseterrf(previous);

    /* and the next render is fine */
    bg_diags_clear(diags);
    options.engine = NULL;
    CHECK(bg_graph_render_memory(graph, &options, &data, &length, diags) == BG_OK);
    CHECK(data && length > 0 && strstr(data, "<svg"));
    bg_free(data);

    /* bad arguments */
    CHECK(bg_graph_render_memory(NULL, &options, &data, &length, diags) == BG_ERR_USAGE);
    CHECK(bg_graph_render_memory(graph, &options, NULL, &length, diags) == BG_ERR_USAGE);
    options.format = (BgRenderFormat)42;
    CHECK(bg_graph_render_memory(graph, &options, &data, &length, diags) == BG_ERR_USAGE);
    CHECK(data == NULL);
    options.format = BG_RENDER_SVG;
    CHECK(bg_graph_render_file(graph, &options, NULL, diags) == BG_ERR_USAGE);
    CHECK(bg_graph_render_memory(graph, NULL, &data, &length, diags) == BG_OK); /* defaults */
    bg_free(data);

    /* files */
    char path[512];
    const BgRenderFormat formats[] = {BG_RENDER_SVG, BG_RENDER_PNG, BG_RENDER_PDF, BG_RENDER_DOT};
    const char *const names[] = {"msd.svg", "msd.png", "msd.pdf", "msd.dot"};
    const char *const magic[] = {"<?xml", "\x89PNG", "%PDF-", "digraph"};
    for (int k = 0; k < 4; k++) {
        snprintf(path, sizeof path, "%s/%s", dir, names[k]);
        options.format = formats[k];
        CHECK(bg_graph_render_file(graph, &options, path, diags) == BG_OK);
        FILE *file = fopen(path, "rb");
        char head[16] = "";
        size_t n = file ? fread(head, 1, sizeof head, file) : 0;
        if (file) fclose(file);
        CHECK_MSG(n >= strlen(magic[k]) && memcmp(head, magic[k], strlen(magic[k])) == 0,
                  "%s does not start with its magic bytes", path);
    }
    bg_diags_clear(diags);
    snprintf(path, sizeof path, "%s/no/such/dir/x.svg", dir);
    options.format = BG_RENDER_SVG;
    CHECK(bg_graph_render_file(graph, &options, path, diags) == BG_ERR_IO);
    CHECK(bg_diags_errors(diags) == 1 && bg_diags_get(diags, 0)->file &&
          strcmp(bg_diags_get(diags, 0)->file, path) == 0);

    bg_diags_free(diags);
    bg_graph_free(graph);
}

static CountingAlloc counter;

/* Every allocation of a render failing in turn: BG_ERR_NOMEM or success (a failure to keep a
 * diagnostic is not one), never a crash, and every block given back. */
static void check_alloc_failures(const char *relative, BgRenderFormat format)
{
    long wrong = 0, leaks = 0, n;
    for (n = 1; n < 100000; n++) {
        BgGraph *graph = load(relative);
        if (!graph) break;
        BgRenderOptions options;
        bg_render_options_init(&options);
        options.format = format;
        char *data = NULL;
        size_t length = 0;
        counter.calls = 0;
        counter.live = 0;
        counter.fail_at = n;
        bg_set_allocator(counting_alloc, &counter);
        BgDiags *diags = bg_diags_new();
        BgStatus status = bg_graph_render_memory(graph, &options, &data, &length, diags);
        int reached = counter.calls >= n;
        if (status == BG_OK ? data == NULL : status != BG_ERR_NOMEM || data != NULL) wrong++;
        bg_free(data);
        bg_diags_free(diags);
        if (counter.live != 0) leaks++;
        bg_set_allocator(NULL, NULL);
        bg_graph_free(graph);
        if (!reached) {
            CHECK(status == BG_OK);
            break;
        }
    }
    CHECK_MSG(n > 5 && n < 100000, "%s: %ld runs", relative, n);
    CHECK_MSG(wrong == 0, "%s: %ld runs with the wrong status", relative, wrong);
    CHECK_MSG(leaks == 0, "%s: %ld runs left blocks behind", relative, leaks);
}

/* ---- The command ------------------------------------------------------------------------- */


static int file_starts_with(const char *path, const char *magic)
{
    FILE *file = fopen(path, "rb");
    char head[16] = "";
    size_t n = file ? fread(head, 1, sizeof head, file) : 0;
    if (file) fclose(file);
    return n >= strlen(magic) && memcmp(head, magic, strlen(magic)) == 0;
}

static int file_contains(const char *path, const char *part)
{
    FILE *file = fopen(path, "rb");
    if (!file) return 0;
    static char text[1 << 16];
    size_t n = fread(text, 1, sizeof text - 1, file);
    fclose(file);
    text[n] = '\0';
    return strstr(text, part) != NULL;
}

static void check_cli(const char *dir)
{
    const char *bond = bond_path;
    if (!bond) return;
    const char *fig2 = th_path("graphs/fig2.xml");
    char out[512], err[512], path[512];
    snprintf(out, sizeof out, "%s/stdout", dir);
    snprintf(err, sizeof err, "%s/stderr", dir);

    snprintf(path, sizeof path, "%s/cli.svg", dir);
    CHECK(run_shellf("'%s' render '%s' -o '%s' 2>'%s'", bond, fig2, path, err) == 0);
    CHECK(file_starts_with(path, "<?xml") && file_contains(path, "<svg"));
    /* the tooltips name the file, not the directories it was read from (issue 12) */
    CHECK(fig2[0] == '/' && file_contains(path, "(fig2.xml:") && !file_contains(path, "/graphs/"));
    snprintf(path, sizeof path, "%s/cli.png", dir); /* the format from the extension */
    CHECK(run_shellf("'%s' render '%s' -o '%s' --dpi 120 2>'%s'", bond, fig2, path, err) == 0);
    CHECK(file_starts_with(path, "\x89PNG"));
    snprintf(path, sizeof path, "%s/cli.out", dir);
    CHECK(run_shellf("'%s' render -T pdf '%s' -o '%s' 2>'%s'", bond, fig2, path, err) == 0);
    CHECK(file_starts_with(path, "%PDF-"));
    CHECK(run_shellf("'%s' render '%s' -T dot --no-causality >'%s' 2>'%s'", bond, fig2, out, err) == 0);
    CHECK(file_starts_with(out, "digraph") && !file_contains(out, "tee"));
    CHECK(run_shellf("'%s' render '%s' >'%s' 2>'%s'", bond, fig2, out, err) == 0); /* SVG on stdout */
    CHECK(file_contains(out, "<svg"));
    CHECK(run_shellf("cat '%s' | '%s' render - -T dot >'%s' 2>'%s'", fig2, bond, out, err) == 0);
    CHECK(file_contains(out, "signal:phi"));

    /* a graph that is not causal is drawn; its conflict is a warning */
    CHECK(run_shellf("'%s' render '%s' -T dot >'%s' 2>'%s'", bond,
              th_path("tests/models/conflict_two_sf.xml"), out, err) == 0);
    CHECK(file_contains(err, "warning:") && file_contains(err, "jflow"));

    /* usage and input errors */
    CHECK(run_shellf("'%s' render --help >'%s' 2>'%s'", bond, out, err) == 0);
    CHECK(file_contains(out, "Usage: bond render"));
    CHECK(run_shellf("'%s' help render >'%s' 2>'%s'", bond, out, err) == 0);
    CHECK(file_contains(out, "--no-causality"));
    CHECK(run_shellf("'%s' --help >'%s' 2>'%s'", bond, out, err) == 0);
    CHECK(file_contains(out, "render FILE"));
    CHECK(run_shellf("'%s' render >'%s' 2>'%s'", bond, out, err) == 2);
    CHECK(run_shellf("'%s' render '%s' -T jpg >'%s' 2>'%s'", bond, fig2, out, err) == 2);
    CHECK(file_contains(err, "jpg"));
    /* an extension we do not write is refused, and nothing is written under its name */
    char jpg[600];
    snprintf(jpg, sizeof jpg, "%s/m.jpg", dir);
    CHECK(run_shellf("'%s' render '%s' -o '%s' >'%s' 2>'%s'", bond, fig2, jpg, out, err) == 2);
    CHECK(file_contains(err, "'.jpg' is not .svg") && access(jpg, F_OK) != 0);
    /* unless -T says what it gets */
    CHECK(run_shellf("'%s' render '%s' -T svg -o '%s' >'%s' 2>'%s'", bond, fig2, jpg, out, err) == 0);
    CHECK(file_contains(jpg, "<svg"));
    CHECK(run_shellf("'%s' render '%s' --dpi 0 >'%s' 2>'%s'", bond, fig2, out, err) == 2);
    CHECK(run_shellf("'%s' render '%s' --bogus >'%s' 2>'%s'", bond, fig2, out, err) == 2);
    CHECK(run_shellf("'%s' render '%s/none.xml' >'%s' 2>'%s'", bond, dir, out, err) == 1);
    CHECK(run_shellf("'%s' render '%s' -o '%s/no/such/x.svg' >'%s' 2>'%s'", bond, fig2, dir, out, err) ==
          1);
    CHECK(file_contains(err, "cannot write"));
}

/* bg_render_shutdown releases the Graphviz context; a render after it starts a new one and
 * draws the same (under valgrind, `make valgrind` also sees that the new context reads nothing
 * the old one freed). Twice in a row, or with no context, it does nothing. */
static void check_shutdown(void)
{
    BgGraph *graph = load("graphs/fig2.xml");
    if (!graph) return;
    static const BgRenderFormat formats[] = {BG_RENDER_SVG, BG_RENDER_PNG};
    for (size_t i = 0; i < sizeof formats / sizeof formats[0]; i++) {
        size_t before_length = 0, after_length = 0;
        char *before = render(graph, formats[i], 1, &before_length, "before shutdown");
        bg_render_shutdown();
        bg_render_shutdown();
        char *after = render(graph, formats[i], 1, &after_length, "after shutdown");
        CHECK_MSG(before && after && before_length == after_length &&
                      memcmp(before, after, before_length) == 0,
                  "format %d: the drawing after bg_render_shutdown differs (%zu, %zu bytes)",
                  (int)formats[i], before_length, after_length);
        bg_free(before);
        bg_free(after);
    }
    bg_graph_free(graph);
    bg_render_shutdown();
}

void suite_render(void)
{
    bond_path = getenv("BG_BOND");
    if (bond_path && access(bond_path, X_OK) != 0) bond_path = NULL;
    if (!bond_path)
        th_fail(__FILE__, __LINE__, "BG_BOND is not set: run the tests with `make check`");
    snprintf(work_dir, sizeof work_dir, "/tmp/bond-render-XXXXXX");
    if (!mkdtemp(work_dir)) {
        th_fail(__FILE__, __LINE__, "cannot make a temporary directory");
        return;
    }
    with_sanitizer_env(1);
    check_math();
    check_labels();
    check_crowded_strokes();
    check_fig2();
    check_fig3();
    check_fig4();
    check_conflict("tests/models/conflict_two_sf.xml", "jflow", "bond_fa", "bond_fb", "bond_load");
    check_conflict("tests/models/conflict_two_se.xml", "jeffort", "bond_ea", "bond_eb",
                   "bond_load");
    check_derivative();
    check_all_models();
    check_errors(work_dir);
    check_alloc_failures("graphs/fig2.xml", BG_RENDER_DOT);
    check_alloc_failures("tests/models/msd.xml", BG_RENDER_SVG);
    check_cli(work_dir);
    check_shutdown();
    with_sanitizer_env(0);

    char command[128];
    snprintf(command, sizeof command, "rm -rf '%s'", work_dir);
    if (system(command) != 0) th_fail(__FILE__, __LINE__, "cannot remove %s", work_dir);
}
