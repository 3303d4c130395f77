/* The render stage: a graph with the strokes of its causality, drawn through Graphviz
 * (libcgraph builds the graph, libgvc lays it out and renders it, in-process) in the
 * conventions of bond-graph papers. What is drawn is in the README ("What is drawn, and how");
 * labels.c writes the math of the labels.
 *
 * Arrows. Graphviz draws arrowhead at the edge's head node and arrowtail at its tail node, so
 * every bond edge has dir=both and sets both: "lvee" (the half arrow ⇀) at the end that
 * receives power, "teelvee" when the causal stroke is there too, and "tee" or "none" at the
 * other end. An edge points away from where the power comes in (plan_order): a bond that
 * points back is written head -> tail, and its two ends swap between arrowtail and arrowhead.
 * The conflicts drawn in red are the ones causality marked on the graph.
 *
 * Graphviz and global state. Graphviz reports problems through one process-wide handler
 * (agseterrf): while we call it, the handler routes them into the caller's diagnostics, and
 * the previous handler is put back afterwards. libgvc keeps one context for the process: in
 * Graphviz 2.42 a second context after freeing the first makes the cairo/pango plugin read its
 * freed font cache, so the context is made on first use and kept until bg_render_shutdown
 * frees it (see forget_font_name for how a later context stays safe). Rendering is therefore
 * not thread-safe, and Graphviz is not either.
 */
#include <errno.h>
#include <limits.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <gvc.h>

#include "render.h"
#include "../elements/elements.h" /* BG_STORE_ENERGY: the fields' shared law */

#define FONT  "DejaVu Sans" /* has Greek, superscripts and the math signs we use */

/* ---- Graphviz's messages into our diagnostics ------------------------------------------ */

typedef struct {
    BgDiags *diags;
    const char *file;
    char pending[1024]; /* the line being received: Graphviz sends "Error", ": ", "text\n" */
    size_t length;
    BgSeverity severity;
    int n_errors;
} MessageSink;

static MessageSink *current_sink;

static void sink_flush(MessageSink *sink)
{
    if (sink->length == 0) return;
    sink->pending[sink->length] = '\0';
    sink->length = 0;
    char *line = sink->pending;
    if (strncmp(line, "Error: ", 7) == 0) {
        sink->severity = BG_ERROR;
        line += 7;
    } else if (strncmp(line, "Warning: ", 9) == 0) {
        sink->severity = BG_WARNING;
        line += 9;
    } /* else a continuation: the severity of the line before */
    while (*line == ' ') line++;
    if (!*line) return;
    if (sink->severity == BG_ERROR) sink->n_errors++;
    bg_diag_add(sink->diags, sink->severity, BG_ERR_RENDER, sink->file, 0, BG_STAGE_RENDER,
                "Graphviz: %s", line);
}

static int on_graphviz_message(char *text)
{
    MessageSink *sink = current_sink;
    if (!sink || !text) return 0;
    for (; *text; text++) {
        if (*text == '\n') {
            sink_flush(sink);
        } else if (sink->length < sizeof sink->pending - 1) {
            sink->pending[sink->length++] = *text;
        }
    }
    return 0;
}

typedef struct {
    agusererrf handler;
    agerrlevel_t level;
} SavedHandler;

static SavedHandler sink_open(MessageSink *sink, BgDiags *diags, const char *file)
{
    memset(sink, 0, sizeof *sink);
    sink->diags = diags;
    sink->file = file;
    sink->severity = BG_WARNING;
    current_sink = sink;
    SavedHandler saved = {agseterrf(on_graphviz_message), agseterr(AGWARN)};
    return saved;
}

static void sink_close(MessageSink *sink, SavedHandler saved)
{
    sink_flush(sink);
    agseterrf(saved.handler);
    agseterr(saved.level);
    current_sink = NULL;
}

/* The one libgvc context of the process (see the top of the file), until bg_render_shutdown;
 * laid_out: a layout has measured text with it. */
static GVC_t *kept_context;
static int laid_out;

static GVC_t *graphviz_context(void)
{
    if (!kept_context) kept_context = gvContext();
    return kept_context;
}

/* libgvc exports it; its headers do not declare it. */
pointf textspan_size(GVC_t *gvc, textspan_t *span);

/* Graphviz 2.42's pango text layout keeps the name of the last font it measured as a pointer
 * into the context's font dictionary, and compares the next font's name with it: after
 * gvFreeContext that is freed memory, read by the next context's first label. Measuring one
 * span in a font whose name is ours (static) first leaves the plugin pointing at that. */
static void forget_font_name(GVC_t *context)
{
    static char font_name[] = "Times-Roman";
    static char text[] = "x";
    textfont_t font = {.name = font_name, .size = 14.0};
    textspan_t span = {.str = text, .font = &font, .just = 'n'};
    textspan_size(context, &span);
    if (span.layout && span.free_layout) span.free_layout(span.layout);
}

void bg_render_shutdown(void)
{
    if (!kept_context) return;
    if (laid_out) forget_font_name(kept_context);
    gvFreeContext(kept_context);
    kept_context = NULL;
    laid_out = 0;
}

/* ---- Options --------------------------------------------------------------------------- */

void bg_render_options_init(BgRenderOptions *options)
{
    if (!options) return;
    memset(options, 0, sizeof *options);
    options->format = BG_RENDER_SVG;
    options->show_causality = 1;
}

static const char *format_name(BgRenderFormat format)
{
    switch (format) {
    case BG_RENDER_SVG: return "svg";
    case BG_RENDER_PNG: return "png";
    case BG_RENDER_PDF: return "pdf";
    case BG_RENDER_DOT: return "dot";
    }
    return NULL;
}

/* ---- Causality as drawn ---------------------------------------------------------------- */

static int is_source(const BgElement *element)
{
    return element->type->causal == BG_CAUSAL_EFFORT_OUT ||
           element->type->causal == BG_CAUSAL_FLOW_OUT;
}

/* Drawn in conflict: marked so by causality, or left without a stroke (causality ran out of
 * memory before its first). */
static int bond_in_conflict(const BgBond *bond)
{
    return bond->conflict || bond->stroke == BG_STROKE_NONE;
}

static int element_in_conflict(const BgGraph *graph, const BgElement *element)
{
    for (int p = 0; p < element->n_ports; p++)
        if (graph->bonds[element->ports[p]].stroke == BG_STROKE_NONE) return 1;
    return element->conflict;
}

/* Runs causality into a list of its own and hands its findings on as warnings: a graph that
 * is not causal can still be drawn, and the picture shows where. */
static BgStatus assign_causality(BgGraph *graph, BgDiags *diags)
{
    BgDiags *own = bg_diags_new();
    if (!own) return BG_ERR_NOMEM;
    BgStatus status = bg_graph_assign_causality(graph, own);
    for (int i = 0; i < bg_diags_count(own); i++) {
        const BgDiag *diag = bg_diags_get(own, i);
        BgSeverity severity = diag->severity == BG_ERROR ? BG_WARNING : diag->severity;
        bg_diag_add(diags, severity, diag->code, diag->file, diag->line, diag->stage, "%s",
                    diag->message);
    }
    bg_diags_free(own);
    return status;
}

/* ---- Building the Graphviz graph ------------------------------------------------------- */

typedef struct {
    int var;     /* state, signal or bond variable */
    int element; /* the element it modulates */
} Modulation;

typedef struct {
    BgGraph *graph;
    const BgRenderOptions *options;
    Agraph_t *root;
    int draw_strokes;   /* causality succeeded */
    int with_greek;     /* names' Greek letters drawn (not BgRenderOptions.no_greek) */
    int show_conflicts; /* causality ran: what it found in conflict is drawn red */
    /* per element */
    Agnode_t **nodes;
    int *component;      /* connected component over the bonds */
    int *depth;          /* breadth-first distance from the sources of its component */
    int *order;          /* the order elements are given to Graphviz */
    /* per bond */
    int *bond_order;
    /* per signal: depends on a state or a bond variable */
    int8_t *signal_moving;
    /* what modulates what */
    Modulation *modulations;
    int n_modulations, modulations_capacity;
    /* scratch of find_modulation: variables to look at, marks per variable */
    int *pending, n_pending, pending_capacity;
    unsigned *mark, epoch;
    int failed; /* out of memory */
} Builder;

static void set(void *object, const char *name, const char *value)
{
    agsafeset(object, (char *)name, (char *)value, "");
}

/* A label with subscript marks as Graphviz HTML-like text: <SUB> for the marks, the XML
 * specials escaped, and the escapes of a plain label undone (an HTML label takes a backslash
 * as it is). NULL when out of memory. */
static char *html_label(const char *text)
{
    BgBuf html = {0};
    for (const char *c = text; *c; c++) {
        switch (*c) {
        case '\x01': bg_buf_append(&html, "<SUB>"); break;
        case '\x02': bg_buf_append(&html, "</SUB>"); break;
        case '&': bg_buf_append(&html, "&amp;"); break;
        case '<': bg_buf_append(&html, "&lt;"); break;
        case '>': bg_buf_append(&html, "&gt;"); break;
        case '\\':
            if (c[1] == '\\') {
                bg_buf_append(&html, "\\");
                c++;
            } else if (c[1] == 'n') {
                bg_buf_append(&html, "<BR/>");
                c++;
            } else {
                bg_buf_append(&html, "\\");
            }
            break;
        default: bg_buf_append_n(&html, c, 1); break;
        }
    }
    return bg_buf_take(&html);
}

/* Takes the text of buf (resetting it) and sets it as attribute name; marks a failure. A
 * label with subscripts goes in as an HTML-like label. */
static void set_buf(Builder *builder, void *object, const char *name, BgBuf *buf)
{
    char *text = bg_buf_take(buf);
    if (!text) {
        builder->failed = 1;
        return;
    }
    if (strcmp(name, "label") == 0 && strchr(text, BG_RENDER_SUB_START[0])) {
        char *html = html_label(text);
        Agraph_t *graph = agraphof(object);
        char *value = html ? agstrdup_html(graph, html) : NULL;
        if (value) {
            agsafeset(object, (char *)name, value, "");
            agstrfree(graph, value);
        } else {
            builder->failed = 1;
        }
        bg_free(html);
    } else {
        set(object, name, text);
    }
    bg_free(text);
}

/* Appends text to a Graphviz label: backslash is Graphviz's escape character. */
static void append_label_text(BgBuf *buf, const char *text)
{
    for (const char *c = text; *c;) {
        const char *backslash = strchr(c, '\\');
        size_t length = backslash ? (size_t)(backslash - c) : strlen(c);
        bg_buf_append_n(buf, c, length);
        c += length;
        if (!backslash) break;
        bg_buf_append(buf, "\\\\");
        c = backslash + 1;
    }
}

/* Where a time derivative's dot goes in a drawn name: over its base letter, before the
 * digits and the subscript that follow it (α̇1, ż_body), not over the last character. */
static size_t dot_position(const char *text)
{
    const char *sub = strstr(text, BG_RENDER_SUB_START);
    size_t at = sub ? (size_t)(sub - text) : strlen(text);
    while (at > 1 && text[at - 1] >= '0' && text[at - 1] <= '9') at--;
    return at;
}

/* Appends the drawn form of variable var (φ, α3, e(b1)) as label text; dotted: its time
 * derivative. */
static void append_var_label_dotted(Builder *builder, BgBuf *buf, int var, int dotted)
{
    BgBuf math = {0};
    bg_render_expr(&math, builder->graph, ex_var(builder->graph->pool, var), builder->with_greek);
    if (dotted && math.text) {
        size_t at = dot_position(math.text);
        BgBuf with_dot = {0};
        bg_buf_append_n(&with_dot, math.text, at);
        bg_buf_append(&with_dot, "\xcc\x87"); /* U+0307 combining dot above */
        bg_buf_append(&with_dot, math.text + at);
        bg_free(bg_buf_take(&math));
        math = with_dot;
    }
    char *text = bg_buf_take(&math);
    if (text)
        append_label_text(buf, text);
    else
        buf->failed = 1;
    bg_free(text);
}

static void append_var_label(Builder *builder, BgBuf *buf, int var)
{
    append_var_label_dotted(builder, buf, var, 0);
}

/* The subgraph a flattened id ("board.I1", "a.b.C2") belongs to: one cluster per instance,
 * nested like the names. */
static Agraph_t *cluster_for(Builder *builder, const char *id)
{
    Agraph_t *parent = builder->root;
    for (const char *dot = strchr(id, '.'); dot; dot = strchr(dot + 1, '.')) {
        char *name = bg_strprintf("cluster_%.*s", (int)(dot - id), id);
        if (!name) {
            builder->failed = 1;
            return parent;
        }
        Agraph_t *cluster = agsubg(parent, name, 0);
        if (!cluster) {
            cluster = agsubg(parent, name, 1);
            const char *start = id;
            for (const char *c = id; c < dot; c++)
                if (*c == '.') start = c + 1;
            char *label = bg_strprintf("%.*s", (int)(dot - start), start);
            if (label)
                set(cluster, "label", label);
            else
                builder->failed = 1;
            bg_free(label);
            set(cluster, "id", name);
            set(cluster, "class", "instance");
            set(cluster, "style", "rounded,dashed");
            set(cluster, "color", "gray40");
            set(cluster, "fontcolor", "gray25");
            set(cluster, "labeljust", "l");
        }
        bg_free(name);
        parent = cluster;
    }
    return parent;
}

/* ---- What modulates what ----------------------------------------------------------------- */

static int var_kind(const BgGraph *graph, int var)
{
    return var >= 0 && var < graph->n_vars ? (int)graph->vars[var].kind : -1;
}

static void push_pending(void *user, int var)
{
    Builder *builder = user;
    if (bg_grow(&builder->pending, &builder->pending_capacity, builder->n_pending + 1,
                sizeof *builder->pending) < 0) {
        builder->failed = 1;
        return;
    }
    builder->pending[builder->n_pending++] = var;
}

static void add_modulation(Builder *builder, int var, int element)
{
    if (bg_grow(&builder->modulations, &builder->modulations_capacity, builder->n_modulations + 1,
                sizeof *builder->modulations) < 0) {
        builder->failed = 1;
        return;
    }
    builder->modulations[builder->n_modulations++] = (Modulation){var, element};
}

/* Which signals change with the state of the system (through states or bond variables,
 * directly or through other signals). Signals come in dependency order. */
static void find_moving_signals(Builder *builder)
{
    BgGraph *graph = builder->graph;
    for (int s = 0; s < graph->n_signals && !builder->failed; s++) {
        builder->n_pending = 0;
        if (ex_visit_vars(graph->pool, graph->signals[s].value, push_pending, builder) < 0)
            builder->failed = 1;
        for (int k = 0; k < builder->n_pending; k++) {
            int var = builder->pending[k];
            int kind = var_kind(graph, var);
            if (kind == BG_VAR_STATE || kind == BG_VAR_EFFORT || kind == BG_VAR_FLOW ||
                (kind == BG_VAR_SIGNAL && builder->signal_moving[graph->vars[var].index]))
                builder->signal_moving[s] = 1;
        }
    }
}

/* The variables that modulate element i: the states (other than its own) and bond variables
 * its laws read, directly or through signals (β(φ) is drawn as φ), and the input signals
 * (functions of time and parameters) its laws read when they may be modulated at all: an
 * Se's effort u1 is its value, not a modulation. */
/* 1 if var is the state of another port of element's field: one energy, not a modulation. */
static int same_field(const BgGraph *graph, const BgElement *element, int var)
{
    const BgState *state = &graph->states[graph->vars[var].index];
    if (!element->field_port || state->element < 0) return 0;
    const BgElement *owner = &graph->elements[state->element];
    return owner->field_port && owner->attr[BG_STORE_ENERGY] == element->attr[BG_STORE_ENERGY];
}

static void find_modulation(Builder *builder, int i)
{
    BgGraph *graph = builder->graph;
    const BgElement *element = &graph->elements[i];
    builder->n_pending = 0;
    builder->epoch++;
    int modulable = 0;
    for (int k = 0; k < element->type->n_attrs; k++) {
        const BgAttrSpec *spec = &element->type->attrs[k];
        if (spec->kind != BG_ATTR_EXPR || element->attr[k] == EX_NONE) continue;
        if (spec->scope & BG_SCOPE_STATES) modulable = 1;
        if (ex_visit_vars(graph->pool, element->attr[k], push_pending, builder) < 0)
            builder->failed = 1;
    }
    int own_state = element->state >= 0 ? graph->states[element->state].var : -1;
    int first = builder->n_modulations;
    while (builder->n_pending > 0 && !builder->failed) {
        int var = builder->pending[--builder->n_pending];
        if (var < 0 || var >= graph->n_vars || builder->mark[var] == builder->epoch) continue;
        builder->mark[var] = builder->epoch;
        switch (graph->vars[var].kind) {
        case BG_VAR_STATE:
            if (var != own_state && !same_field(graph, element, var)) add_modulation(builder, var, i);
            break;
        case BG_VAR_EFFORT:
        case BG_VAR_FLOW: add_modulation(builder, var, i); break;
        case BG_VAR_SIGNAL: {
            int s = graph->vars[var].index;
            if (!builder->signal_moving[s]) {
                if (modulable) add_modulation(builder, var, i);
            } else if (ex_visit_vars(graph->pool, graph->signals[s].value, push_pending, builder) <
                       0) {
                builder->failed = 1;
            }
            break;
        }
        default: break;
        }
    }
    /* in the order of the variables, not of the walk: the picture should not depend on it */
    for (int a = first + 1; a < builder->n_modulations; a++)
        for (int b = a; b > first && builder->modulations[b - 1].var > builder->modulations[b].var;
             b--) {
            Modulation swap = builder->modulations[b];
            builder->modulations[b] = builder->modulations[b - 1];
            builder->modulations[b - 1] = swap;
        }
}

/* The bond whose variable an integral state integrates exactly (φ integrates the wheel
 * port's flow), or -1. */
static int integrated_bond(const BgGraph *graph, int var)
{
    const BgVar *v = &graph->vars[var];
    if (v->kind != BG_VAR_STATE || graph->states[v->index].kind != BG_STATE_INTEGRAL) return -1;
    ExNodeData data_copy;
    const ExNodeData *data = ex_node(graph->pool, graph->states[v->index].rate, &data_copy);
    if (!data || data->op != EX_VAR) return -1;
    int kind = var_kind(graph, data->var);
    return kind == BG_VAR_EFFORT || kind == BG_VAR_FLOW ? graph->vars[data->var].index : -1;
}

/* The element a modulation comes from or sits by: the storage element of a state, an end
 * of the bond of a bond variable or of the bond an integral integrates; -1 for a signal. */
static int modulation_home(const Builder *builder, int var)
{
    const BgGraph *graph = builder->graph;
    const BgVar *v = &graph->vars[var];
    if (v->kind == BG_VAR_STATE && graph->states[v->index].kind == BG_STATE_STORAGE)
        return graph->states[v->index].element;
    int bond =
        v->kind == BG_VAR_EFFORT || v->kind == BG_VAR_FLOW ? v->index : integrated_bond(graph, var);
    return bond >= 0 ? graph->bonds[bond].tail : -1;
}

/* ---- The order Graphviz is given ---------------------------------------------------------- */

/* dot places what it is given first on top, and orders the neighbours of a node as their
 * edges come. So: the components that modulate others first (the snakeboard's wheel port,
 * whose φ modulates the MTF, above the torso port, as the paper draws it); within a
 * component, breadth-first from where the power comes in, junctions and two-ports before
 * one-ports (the chain of a bond graph on one line, its storage elements off it). The depth
 * of that walk orients the edges: they point away from where it started.
 *
 * Where the power comes in: the sources. A component without any, in a composed graph, is
 * read from the bonds that join two instances (where the ports were connected): the instance
 * on the `from` side of such a bond to the left of it, walked leftwards, the other to the
 * right (Fig. 4: the controller's C — MTF — 1 on the left, the board on the right). Anything
 * else is walked from its first element. */

/* The cluster part of an id: "board" for "board.I1", "" for "I1". */
static size_t cluster_length(const char *id)
{
    const char *dot = strrchr(id, '.');
    return dot ? (size_t)(dot - id) : 0;
}

static int joins_instances(const BgGraph *graph, const BgBond *bond)
{
    const char *tail = graph->elements[bond->tail].id, *head = graph->elements[bond->head].id;
    size_t tail_length = cluster_length(tail), head_length = cluster_length(head);
    return tail_length != head_length || memcmp(tail, head, tail_length) != 0;
}

static void find_components(Builder *builder, int *queue)
{
    const BgGraph *graph = builder->graph;
    int n_components = 0;
    for (int i = 0; i < graph->n_elements; i++) builder->component[i] = -1;
    for (int start = 0; start < graph->n_elements; start++) {
        if (builder->component[start] >= 0) continue;
        int head = 0, tail = 0;
        builder->component[start] = n_components;
        queue[tail++] = start;
        while (head < tail) {
            const BgElement *element = &graph->elements[queue[head]];
            for (int p = 0; p < element->n_ports; p++) {
                const BgBond *bond = &graph->bonds[element->ports[p]];
                int other = bond->tail == queue[head] ? bond->head : bond->tail;
                if (builder->component[other] >= 0) continue;
                builder->component[other] = n_components;
                queue[tail++] = other;
            }
            head++;
        }
        n_components++;
    }
}

typedef struct {
    int8_t *side;      /* per element: +1 walked rightwards, -1 leftwards */
    int8_t *bond_seen; /* per bond */
    int n_bonds_seen;
    int head, tail; /* of the queue, which is builder->order */
} Walk;

static void seed(Builder *builder, Walk *walk, int element, int depth, int side)
{
    if (builder->depth[element] != INT_MIN) return;
    builder->depth[element] = depth;
    walk->side[element] = (int8_t)side;
    builder->order[walk->tail++] = element;
}

/* Breadth-first over one component from the elements queued. */
static void walk_component(Builder *builder, Walk *walk)
{
    const BgGraph *graph = builder->graph;
    while (walk->head < walk->tail) {
        int index = builder->order[walk->head++];
        const BgElement *element = &graph->elements[index];
        for (int pass = 0; pass < 2; pass++) {
            for (int p = 0; p < element->n_ports; p++) {
                int b = element->ports[p];
                const BgBond *bond = &graph->bonds[b];
                int other = bond->tail == index ? bond->head : bond->tail;
                int one_port = graph->elements[other].n_ports <= 1;
                if (one_port != pass || walk->bond_seen[b]) continue;
                walk->bond_seen[b] = 1;
                builder->bond_order[walk->n_bonds_seen++] = b;
                seed(builder, walk, other, builder->depth[index] + walk->side[index],
                     walk->side[index]);
            }
        }
    }
}

/* Seeds component c: its sources, else the bonds that join instances, else its first
 * element. */
static void seed_component(Builder *builder, Walk *walk, int c)
{
    const BgGraph *graph = builder->graph;
    int before = walk->tail;
    for (int i = 0; i < graph->n_elements; i++)
        if (builder->component[i] == c && is_source(&graph->elements[i]))
            seed(builder, walk, i, 0, 1);
    if (walk->tail > before) return;
    for (int b = 0; b < graph->n_bonds; b++) {
        const BgBond *bond = &graph->bonds[b];
        if (builder->component[bond->tail] != c || !joins_instances(graph, bond)) continue;
        seed(builder, walk, bond->tail, 0, -1);
        seed(builder, walk, bond->head, 1, 1);
    }
    if (walk->tail > before) return;
    for (int i = 0; i < graph->n_elements; i++)
        if (builder->component[i] == c) {
            seed(builder, walk, i, 0, 1);
            return;
        }
}

static int plan_order(Builder *builder)
{
    const BgGraph *graph = builder->graph;
    int n = graph->n_elements;
    int *queue = bg_calloc((size_t)n + 1, sizeof *queue);
    int *score = bg_calloc((size_t)n + 1, sizeof *score);
    int *components = bg_calloc((size_t)n + 1, sizeof *components);
    Walk walk = {bg_calloc((size_t)n + 1, 1), bg_calloc((size_t)graph->n_bonds + 1, 1), 0, 0, 0};
    int status = -1;
    if (!queue || !score || !components || !walk.side || !walk.bond_seen) goto done;
    find_components(builder, queue);
    int n_components = 0;
    for (int i = 0; i < n; i++)
        if (builder->component[i] + 1 > n_components) n_components = builder->component[i] + 1;
    for (int m = 0; m < builder->n_modulations; m++) {
        int home = modulation_home(builder, builder->modulations[m].var);
        int target = builder->component[builder->modulations[m].element];
        if (home >= 0 && builder->component[home] != target) score[builder->component[home]]++;
    }
    /* components by score, then as they come in the file (a stable insertion sort) */
    for (int c = 0; c < n_components; c++) {
        int k = c;
        while (k > 0 && score[components[k - 1]] < score[c]) {
            components[k] = components[k - 1];
            k--;
        }
        components[k] = c;
    }
    for (int i = 0; i < n; i++) builder->depth[i] = INT_MIN;
    for (int k = 0; k < n_components; k++) {
        seed_component(builder, &walk, components[k]);
        walk_component(builder, &walk);
    }
    status = 0;
done:
    bg_free(queue);
    bg_free(score);
    bg_free(components);
    bg_free(walk.side);
    bg_free(walk.bond_seen);
    return status;
}

/* ---- Elements, bonds and modulations as Graphviz objects --------------------------------- */

/* The text of an element: its label attribute, or its type and first law. */
static void element_label(Builder *builder, const BgElement *element, BgBuf *buf)
{
    if (element->label) {
        append_label_text(buf, element->label);
        return;
    }
    const BgElementType *type = element->type;
    bg_buf_append(buf, type->symbol);
    for (int k = 0; k < type->n_attrs; k++) {
        const BgAttrSpec *spec = &type->attrs[k];
        if (spec->kind != BG_ATTR_EXPR || element->attr[k] == EX_NONE) continue;
        if (strcmp(spec->name, "init") == 0) continue;
        /* the paper's "I :: ½α1²" for an energy, "I : m" for a parameter */
        bg_buf_append(buf, strcmp(spec->name, "energy") == 0 ? " :: " : " : ");
        /* an R law says which variable it gives */
        if (type->causal == BG_CAUSAL_FREE && strcmp(spec->name, "effort") == 0)
            bg_buf_append(buf, "e = ");
        else if (type->causal == BG_CAUSAL_FREE && strcmp(spec->name, "flow") == 0)
            bg_buf_append(buf, "f = ");
        BgBuf math = {0};
        bg_render_expr(&math, builder->graph, element->attr[k], builder->with_greek);
        char *text = bg_buf_take(&math);
        if (!text) {
            buf->failed = 1;
            return;
        }
        append_label_text(buf, text);
        bg_free(text);
        return;
    }
}

/* Inches of node size per causal stroke at it (and one spare): Graphviz clips the bonds at
 * the node's box, so a larger box spreads their ends around it; at this spacing the strokes
 * (arrowsize 1.1, about 0.11 in long) stay apart at 96 dpi. */
#define STROKE_SPACING 0.08

/* How many of element i's bonds have their causal stroke at its end. */
static int strokes_at(const BgGraph *graph, int i)
{
    const BgElement *element = &graph->elements[i];
    int strokes = 0;
    for (int p = 0; p < element->n_ports; p++) {
        const BgBond *bond = &graph->bonds[element->ports[p]];
        strokes += (bond->stroke == BG_STROKE_HEAD && bond->head == i) ||
                   (bond->stroke == BG_STROKE_TAIL && bond->tail == i);
    }
    return strokes;
}

static void add_element(Builder *builder, int i)
{
    const BgElement *element = &builder->graph->elements[i];
    Agnode_t *node = agnode(cluster_for(builder, element->id), element->id, 1);
    builder->nodes[i] = node;
    BgBuf buf = {0};
    element_label(builder, element, &buf);
    set_buf(builder, node, "label", &buf);
    bg_buf_printf(&buf, "element-%s", element->id);
    set_buf(builder, node, "id", &buf);
    char kind[160];
    bg_element_label(element, kind, sizeof kind);
    int derivative = element->state >= 0 && element->derivative && builder->draw_strokes;
    int bad = builder->show_conflicts && element_in_conflict(builder->graph, element);
    bg_buf_printf(&buf, "%s%s", kind,
                  bad          ? ": causal conflict"
                  : derivative ? ": derivative causality"
                               : "");
    /* the file's name only: a drawing is published, the directories it was made in are not */
    if (element->loc.file) {
        const char *slash = strrchr(element->loc.file, '/');
        bg_buf_printf(&buf, " (%s:%d)", slash ? slash + 1 : element->loc.file, element->loc.line);
    }
    set_buf(builder, node, "tooltip", &buf);
    set(node, "class", bad ? "element conflict" : derivative ? "element derivative" : "element");
    if (bad || derivative) set(node, "fontcolor", "red");
    /* The bonds' ends crowd on a node as small as its label, and the causal strokes of
     * several bonds there would touch, reading as one bracket at 100 dpi: a node as large as
     * its strokes side by side spreads their ends apart. */
    int strokes = builder->draw_strokes ? strokes_at(builder->graph, i) : 0;
    if (strokes >= 2) {
        char size[32];
        snprintf(size, sizeof size, "%.2f", STROKE_SPACING * (strokes + 1));
        set(node, "width", size);
        set(node, "height", size);
    }
}

/* The names of a bond variable: signals and outputs defined as exactly that variable, and
 * the integrals of it, dotted (the paper's y1 = ψ̇). */
static void bond_variable_names(Builder *builder, int var, BgBuf *buf)
{
    const BgGraph *graph = builder->graph;
    const char *separator = "";
    for (int s = 0; s < graph->n_signals; s++) {
        ExNodeData data_copy;
        const ExNodeData *data = ex_node(graph->pool, graph->signals[s].value, &data_copy);
        if (!data || data->op != EX_VAR || data->var != var) continue;
        bg_buf_append(buf, separator);
        append_var_label(builder, buf, graph->signals[s].var);
        separator = " = ";
    }
    for (int s = 0; s < graph->n_states; s++) {
        const BgState *state = &graph->states[s];
        if (integrated_bond(graph, state->var) < 0) continue;
        ExNodeData data_copy;
        const ExNodeData *data = ex_node(graph->pool, state->rate, &data_copy);
        if (data->var != var) continue;
        bg_buf_append(buf, separator);
        append_var_label_dotted(builder, buf, state->var, 1);
        separator = " = ";
    }
}

static void add_bond(Builder *builder, int b)
{
    const BgGraph *graph = builder->graph;
    const BgBond *bond = &graph->bonds[b];
    /* against the reading direction: drawn from head to tail */
    int reversed = builder->depth[bond->head] < builder->depth[bond->tail];
    Agnode_t *from = builder->nodes[reversed ? bond->head : bond->tail];
    Agnode_t *to = builder->nodes[reversed ? bond->tail : bond->head];
    Agedge_t *edge = agedge(builder->root, from, to, NULL, 1);
    BgStroke stroke = builder->draw_strokes ? (BgStroke)bond->stroke : BG_STROKE_NONE;
    const char *power_end = stroke == BG_STROKE_HEAD ? "teelvee" : "lvee";
    const char *other_end = stroke == BG_STROKE_TAIL ? "tee" : "none";
    set(edge, "dir", "both");
    set(edge, "arrowhead", reversed ? other_end : power_end);
    set(edge, "arrowtail", reversed ? power_end : other_end);
    int bad = builder->show_conflicts && bond_in_conflict(bond);
    set(edge, "class", bad ? "bond conflict" : "bond");
    if (bad) {
        set(edge, "color", "red");
        set(edge, "fontcolor", "red");
    }
    BgBuf buf = {0};
    bg_buf_printf(&buf, "bond-%s", bond->id);
    set_buf(builder, edge, "id", &buf);
    bg_buf_printf(&buf, "bond %s: %s -> %s, stroke %s", bond->id, graph->elements[bond->tail].id,
                  graph->elements[bond->head].id,
                  stroke == BG_STROKE_HEAD   ? "at the head"
                  : stroke == BG_STROKE_TAIL ? "at the tail"
                                             : "not drawn");
    set_buf(builder, edge, "tooltip", &buf);
    /* effort names over flow names, as the paper writes u1 over y1 = ψ̇ */
    BgBuf effort = {0}, flow = {0};
    bond_variable_names(builder, bond->effort_var, &effort);
    bond_variable_names(builder, bg_bond_flow_var(bond), &flow);
    char *effort_text = bg_buf_take(&effort), *flow_text = bg_buf_take(&flow);
    if (!effort_text || !flow_text) {
        builder->failed = 1;
    } else if (*effort_text || *flow_text) {
        bg_buf_printf(&buf, "%s%s%s", effort_text, *effort_text && *flow_text ? "\\n" : "",
                      flow_text);
        set_buf(builder, edge, "label", &buf);
    }
    bg_free(effort_text);
    bg_free(flow_text);
}

/* The node a modulation comes from: the storage element of a state, or a signal node named
 * after the variable, made on first use; an integral's node is held by the bond it
 * integrates (φ by the wheel port) with an invisible edge. *created says it was made now,
 * *anchored that it is held so. */
static Agnode_t *modulation_source(Builder *builder, int var, int *created, int *anchored)
{
    BgGraph *graph = builder->graph;
    const BgVar *v = &graph->vars[var];
    *created = *anchored = 0;
    if (v->kind == BG_VAR_STATE && graph->states[v->index].kind == BG_STATE_STORAGE)
        return builder->nodes[graph->states[v->index].element];
    const char *name = bg_var_name(graph, var);
    char *node_name = bg_strprintf("signal:%s", name);
    if (!node_name) {
        builder->failed = 1;
        return NULL;
    }
    Agnode_t *node = agnode(builder->root, node_name, 0);
    if (!node) {
        /* in the instance the name comes from, unless it modulates another (the board's φ
         * modulates the controller's MTF too): then between them */
        int own_cluster = 1;
        size_t length = cluster_length(name);
        for (int m = 0; m < builder->n_modulations; m++) {
            if (builder->modulations[m].var != var) continue;
            const char *target = graph->elements[builder->modulations[m].element].id;
            if (cluster_length(target) != length || memcmp(target, name, length) != 0)
                own_cluster = 0;
        }
        node = agnode(own_cluster ? cluster_for(builder, name) : builder->root, node_name, 1);
        *created = 1;
        BgBuf buf = {0};
        append_var_label(builder, &buf, var);
        set_buf(builder, node, "label", &buf);
        bg_buf_printf(&buf, "signal-%s", name);
        set_buf(builder, node, "id", &buf);
        set(node, "class", "signal");
        bg_buf_printf(&buf, "%s %s", v->kind == BG_VAR_STATE ? "integral" : "signal", name);
        set_buf(builder, node, "tooltip", &buf);
        set(node, "fontsize", "13");
        int bond = integrated_bond(graph, var);
        if (bond >= 0) {
            const BgBond *b = &graph->bonds[bond];
            int far = builder->depth[b->head] >= builder->depth[b->tail] ? b->head : b->tail;
            Agedge_t *edge = agedge(builder->root, builder->nodes[far], node, NULL, 1);
            set(edge, "style", "invis");
            set(edge, "class", "anchor");
            set(edge, "dir", "none");
            *anchored = 1;
        }
    }
    bg_free(node_name);
    return node;
}

static void add_modulation_edge(Builder *builder, const Modulation *modulation, int index)
{
    BgGraph *graph = builder->graph;
    int created, anchored;
    Agnode_t *from = modulation_source(builder, modulation->var, &created, &anchored);
    if (!from) return;
    Agedge_t *edge = agedge(builder->root, from, builder->nodes[modulation->element], NULL, 1);
    set(edge, "style", "dashed");
    set(edge, "dir", "forward");
    set(edge, "arrowhead", "normal");
    set(edge, "arrowtail", "none");
    set(edge, "arrowsize", "0.8");
    set(edge, "class", "modulation");
    /* a signal node without an anchor is placed by its first arrow; the other arrows leave
     * the layout of the bonds alone */
    set(edge, "constraint", created && !anchored ? "true" : "false");
    BgBuf buf = {0};
    bg_buf_printf(&buf, "modulation-%d", index);
    set_buf(builder, edge, "id", &buf);
    bg_buf_printf(&buf, "%s modulates %s", bg_var_name(graph, modulation->var),
                  graph->elements[modulation->element].id);
    set_buf(builder, edge, "tooltip", &buf);
    /* an element's text does not say its state: the arrow does (α3 into the MGY) */
    if (var_kind(graph, modulation->var) == BG_VAR_STATE &&
        graph->states[graph->vars[modulation->var].index].kind == BG_STATE_STORAGE) {
        append_var_label(builder, &buf, modulation->var);
        set_buf(builder, edge, "label", &buf);
    }
}

/* ---- The whole graph ------------------------------------------------------------------- */

static void set_defaults(Builder *builder)
{
    Agraph_t *root = builder->root;
    agattr(root, AGRAPH, "rankdir", "LR");
    agattr(root, AGRAPH, "nodesep", "0.3");
    agattr(root, AGRAPH, "ranksep", "0.5");
    agattr(root, AGRAPH, "pad", "0.15");
    agattr(root, AGRAPH, "fontname", FONT);
    agattr(root, AGRAPH, "fontsize", "13");
    if (builder->options->format == BG_RENDER_PNG) {
        char dpi[32];
        snprintf(dpi, sizeof dpi, "%g", builder->options->dpi > 0 ? builder->options->dpi : 96.0);
        agattr(root, AGRAPH, "dpi", dpi);
    }
    agattr(root, AGNODE, "shape", "plaintext");
    agattr(root, AGNODE, "fontname", FONT);
    agattr(root, AGNODE, "fontsize", "14");
    agattr(root, AGNODE, "fontcolor", "black");
    agattr(root, AGNODE, "color", "black");
    agattr(root, AGNODE, "margin", "0.04,0.02");
    agattr(root, AGNODE, "width", "0");
    agattr(root, AGNODE, "height", "0");
    agattr(root, AGEDGE, "fontname", FONT);
    agattr(root, AGEDGE, "fontsize", "12");
    agattr(root, AGEDGE, "arrowsize", "1.1");
    agattr(root, AGEDGE, "color", "black");
    agattr(root, AGEDGE, "fontcolor", "black");
}

static void builder_free(Builder *builder)
{
    if (builder->root) agclose(builder->root);
    bg_free(builder->nodes);
    bg_free(builder->component);
    bg_free(builder->depth);
    bg_free(builder->order);
    bg_free(builder->bond_order);
    bg_free(builder->signal_moving);
    bg_free(builder->modulations);
    bg_free(builder->pending);
    bg_free(builder->mark);
}

/* Builds the Graphviz graph of a graph into builder->root. BG_OK or BG_ERR_NOMEM. */
static BgStatus build(Builder *builder)
{
    BgGraph *graph = builder->graph;
    size_t n = (size_t)graph->n_elements + 1, n_bonds = (size_t)graph->n_bonds + 1;
    builder->nodes = bg_calloc(n, sizeof *builder->nodes);
    builder->component = bg_calloc(n, sizeof *builder->component);
    builder->depth = bg_calloc(n, sizeof *builder->depth);
    builder->order = bg_calloc(n, sizeof *builder->order);
    builder->bond_order = bg_calloc(n_bonds, sizeof *builder->bond_order);
    builder->signal_moving = bg_calloc((size_t)graph->n_signals + 1, 1);
    builder->mark = bg_calloc((size_t)graph->n_vars + 1, sizeof *builder->mark);
    if (!builder->nodes || !builder->component || !builder->depth || !builder->order ||
        !builder->bond_order || !builder->signal_moving || !builder->mark)
        return BG_ERR_NOMEM;

    if (builder->options->show_causality && graph->causality_done) {
        BgStatus status = graph->causality_status;
        builder->show_conflicts = 1;
        builder->draw_strokes =
            status == BG_OK || status == BG_ERR_DERIVATIVE || status == BG_ERR_ALGEBRAIC;
    }
    find_moving_signals(builder);
    for (int i = 0; i < graph->n_elements && !builder->failed; i++) find_modulation(builder, i);
    if (builder->failed || plan_order(builder) < 0) return BG_ERR_NOMEM;

    char *name = bg_strdup(graph->name ? graph->name : "bondgraph");
    if (!name) return BG_ERR_NOMEM;
    builder->root = agopen(name, Agdirected, NULL);
    bg_free(name);
    if (!builder->root) return BG_ERR_NOMEM;
    set_defaults(builder);
    for (int k = 0; k < graph->n_elements && !builder->failed; k++)
        add_element(builder, builder->order[k]);
    for (int k = 0; k < graph->n_bonds && !builder->failed; k++)
        add_bond(builder, builder->bond_order[k]);
    for (int m = 0; m < builder->n_modulations && !builder->failed; m++)
        add_modulation_edge(builder, &builder->modulations[m], m);
    return builder->failed ? BG_ERR_NOMEM : BG_OK;
}

/* Copies Graphviz's bytes into memory the caller frees with bg_free, NUL-terminated. */
static BgStatus copy_out(const char *bytes, size_t length, char **data, size_t *out_length)
{
    char *copy = bg_malloc(length + 1);
    if (!copy) return BG_ERR_NOMEM;
    if (length) memcpy(copy, bytes, length);
    copy[length] = '\0';
    *data = copy;
    *out_length = length;
    return BG_OK;
}

/* The DOT text of the graph as built, before layout (what Graphviz is given). */
static BgStatus write_dot(Agraph_t *root, char **data, size_t *length)
{
    char *text = NULL;
    size_t size = 0;
    FILE *stream = open_memstream(&text, &size);
    if (!stream) return BG_ERR_NOMEM;
    int written = agwrite(root, stream);
    int closed = fclose(stream);
    BgStatus status =
        written == 0 && closed == 0 && text ? copy_out(text, size, data, length) : BG_ERR_NOMEM;
    free(text); /* open_memstream's buffer comes from malloc */
    return status;
}

static BgStatus lay_out_and_render(Builder *builder, const char *file, char **data, size_t *length,
                                   BgDiags *diags)
{
    GVC_t *context = graphviz_context();
    if (!context) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_RENDER, file, 0, BG_STAGE_RENDER,
                    "cannot start Graphviz (gvContext failed)");
        return BG_ERR_RENDER;
    }
    const char *engine = builder->options->engine ? builder->options->engine : "dot";
    laid_out = 1;
    if (gvLayout(context, builder->root, engine) != 0) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_RENDER, file, 0, BG_STAGE_RENDER,
                    "Graphviz could not lay out the graph with engine '%s'", engine);
        return BG_ERR_RENDER;
    }
    char *bytes = NULL;
    unsigned int size = 0;
    const char *format = format_name(builder->options->format);
    BgStatus status = BG_OK;
    if (gvRenderData(context, builder->root, format, &bytes, &size) != 0 || !bytes) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_RENDER, file, 0, BG_STAGE_RENDER,
                    "Graphviz could not render %s (is its plugin installed?)", format);
        status = BG_ERR_RENDER;
    } else {
        status = copy_out(bytes, size, data, length);
    }
    if (bytes) gvFreeRenderData(bytes);
    gvFreeLayout(context, builder->root);
    return status;
}

BgStatus bg_graph_render_memory(BgGraph *graph, const BgRenderOptions *options, char **data,
                                size_t *length, BgDiags *diags)
{
    if (data) *data = NULL;
    if (length) *length = 0;
    if (!graph || !data || !length) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_USAGE, NULL, 0, BG_STAGE_RENDER,
                    "bg_graph_render_memory: graph, data and length must not be NULL");
        return BG_ERR_USAGE;
    }
    if (graph->finished != 1) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_USAGE, graph->file, 0, BG_STAGE_RENDER,
                    "the graph is not finished (bg_graph_finish did not return BG_OK)");
        return BG_ERR_USAGE;
    }
    BgRenderOptions defaults;
    bg_render_options_init(&defaults);
    if (!options) options = &defaults;
    if (!format_name(options->format)) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_USAGE, graph->file, 0, BG_STAGE_RENDER,
                    "unknown render format %d", (int)options->format);
        return BG_ERR_USAGE;
    }
    if (options->show_causality && !graph->causality_done &&
        assign_causality(graph, diags) == BG_ERR_NOMEM) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, graph->file, 0, BG_STAGE_RENDER,
                    "out of memory");
        return BG_ERR_NOMEM;
    }

    MessageSink sink;
    SavedHandler saved = sink_open(&sink, diags, graph->file);
    Builder builder = {.graph = graph, .options = options, .with_greek = !options->no_greek};
    BgStatus status = build(&builder);
    if (status == BG_OK && options->format == BG_RENDER_DOT)
        status = write_dot(builder.root, data, length);
    else if (status == BG_OK)
        status = lay_out_and_render(&builder, graph->file, data, length, diags);
    if (status == BG_ERR_NOMEM)
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, graph->file, 0, BG_STAGE_RENDER,
                    "out of memory");
    builder_free(&builder);
    sink_close(&sink, saved);
    if (status == BG_OK && sink.n_errors > 0) status = BG_ERR_RENDER;
    if (status != BG_OK) {
        bg_free(*data);
        *data = NULL;
        *length = 0;
    }
    return status;
}

/* out_path, not path: Graphviz's types.h declares a global `path`. */
BgStatus bg_graph_render_file(BgGraph *graph, const BgRenderOptions *options, const char *out_path,
                              BgDiags *diags)
{
    if (!out_path || !*out_path) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_USAGE, NULL, 0, BG_STAGE_RENDER,
                    "bg_graph_render_file: no output file name");
        return BG_ERR_USAGE;
    }
    char *data;
    size_t length;
    BgStatus status = bg_graph_render_memory(graph, options, &data, &length, diags);
    if (status != BG_OK) return status;
    FILE *file = fopen(out_path, "wb");
    int failed = !file || fwrite(data, 1, length, file) != length;
    int saved_errno = errno;
    if (file && fclose(file) != 0 && !failed) {
        failed = 1;
        saved_errno = errno;
    }
    bg_free(data);
    if (failed) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_IO, out_path, 0, BG_STAGE_RENDER, "cannot write: %s",
                    strerror(saved_errno));
        return BG_ERR_IO;
    }
    return BG_OK;
}
