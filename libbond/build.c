/* Building a graph: the API of bond.h that every graph is made through (the XML loader, the
 * composition of instances and C programs all call it).
 *
 * Adding an object checks what can be checked alone (the syntax of names, duplicates, known
 * attributes) and records it; names that may point forward (bond ends, the names inside
 * expressions, ports) wait for bg_graph_finish, which resolves them, parses every expression,
 * materialises the instances (compose.c), builds each element's ports, orders parameters and
 * signals by their dependencies and runs the types' own checks. Every step is linear in the
 * size of the graph and iterative. An object whose declaration failed is remembered as
 * "poisoned", so that references to it do not cascade into nonsense.
 *
 * Memory: the graph's strings and per-object arrays live in its arena; texts needed only
 * until finish (expression sources of parameters and signals, unresolved bond ends) live in
 * the builder's arena, which finish frees.
 */
#include <stdlib.h>
#include <string.h>

#include "build.h"

#define MAX_CYCLE_NAMES 12

/* ---- The fixed objects and their attributes ------------------------------------------------ */

const BgObjectSpec bg_object_specs[BG_OBJ_COUNT] = {
    [BG_OBJ_PARAMETER] = {.tag = "parameter",
                          .attrs = {"name", "value", "unit"},
                          .required = 3,
                          .identifiers = 1,
                          .help = "a number or an expression of other parameters"},
    [BG_OBJ_SIGNAL] = {.tag = "signal",
                       .attrs = {"name", "value", "unit"},
                       .required = 3,
                       .identifiers = 1,
                       .help = "an expression of t, parameters, states, bond variables, signals"},
    [BG_OBJ_OUTPUT] = {.tag = "output",
                       .attrs = {"name", "value", "unit"},
                       .required = 3,
                       .identifiers = 1,
                       .help = "a signal that `bond equations` prints"},
    [BG_OBJ_INTEGRAL] = {.tag = "integral",
                         .attrs = {"name", "rate", "init", "unit"},
                         .required = 3,
                         .identifiers = 1,
                         .help = "a state with d(name)/dt = rate; init: an expression of "
                                 "parameters"},
    [BG_OBJ_BOND] = {.tag = "bond",
                     .attrs = {"id", "from", "to"},
                     .required = 7,
                     .identifiers = 7,
                     .help = "a power bond; power e*f flows from -> to"},
    [BG_OBJ_PORT] = {.tag = "port",
                     .attrs = {"name", "element", "value", "default"},
                     .required = 1,
                     .identifiers = 3,
                     .help = "a port for composition: power (element: its stand-in one-port), "
                             "signal output (value), or signal input (default, its standalone "
                             "value)"},
    [BG_OBJ_INSTANCE] = {.tag = "instance",
                         .attrs = {"name", "file"},
                         .required = 3,
                         .identifiers = 1,
                         .help = "a copy of the graph in file (relative to this one), its names "
                                 "prefixed with name"},
    [BG_OBJ_SET] = {.tag = "set",
                    .attrs = {"name", "value"},
                    .required = 3,
                    .identifiers = 1,
                    .help = "inside an instance: a new value for one of its parameters, an "
                            "expression of this file's names"},
    [BG_OBJ_CONNECT] = {.tag = "connect",
                        .attrs = {"from", "to"},
                        .required = 3,
                        .identifiers = 0,
                        .help = "joins two ports instance.port: power to power, signal output "
                                "to signal input"},
    [BG_OBJ_FIELD] = {.tag = "field",
                      .attrs = {"id", "type", "energy", "label"},
                      .required = 7,
                      .identifiers = 1,
                      .help = "a multiport storage field (type C or I) of energy H(x1, x2, ...), "
                              "one <port> per state: each port's effort (C) or flow (I) is "
                              "dH/dxi"},
    [BG_OBJ_FIELD_PORT] = {.tag = "port",
                           .attrs = {"state", "id", "init", "type"},
                           .required = 1,
                           .identifiers = 3,
                           .help = "inside a field: one port, an element (id; default "
                                   "FIELD_STATE) for bonds to name, its state and initial "
                                   "value, and its type (C or I; default the field's)"},
    [BG_OBJ_TABLE] = {.tag = "table",
                      .attrs = {"name", "points", "file"},
                      .required = 1,
                      .identifiers = 1,
                      .help = "a piecewise-linear function for table(name, x): points "
                              "\"x1 y1 x2 y2 ...\" (x increasing), or file, a CSV of x,y lines "
                              "relative to this one"},
};

/* ---- Names --------------------------------------------------------------------------------- */

/* What a name is and which names are reserved: the lexer decides (ex_is_identifier,
 * ex_is_reserved), for expressions and ids alike. */

/* ---- Errors -------------------------------------------------------------------------------- */

/* Other stages' errors in the list (a caller may try causality on an unfinished graph) are
 * not the build's. */
int bg_build_errors(BgBuild *b)
{
    return bg_tally_errors(&b->errors, b->diags);
}

BgStatus bg_build_error_code(BgBuild *b, int latest)
{
    if (bg_build_errors(b) == 0) return BG_OK;
    return latest ? b->errors.latest : b->errors.first;
}

/* Out of memory is reported once, at finish. */
static BgStatus nomem(BgGraph *g)
{
    g->build->nomem = 1;
    return BG_ERR_NOMEM;
}

/* The status an add call returns: what it reported, if anything. */
static BgStatus since(const BgGraph *g, int errors_before)
{
    BgBuild *b = g->build;
    if (b->nomem) return BG_ERR_NOMEM;
    return bg_build_errors(b) > errors_before ? bg_build_error_code(b, 1) : BG_OK;
}

/* An error about the object being added, at the place set by bg_graph_set_place. */
#define ERROR(g, code, ...)                                                                        \
    bg_error_at((g)->build->diags, (code), BG_STAGE_LOAD, (g)->build->place, __VA_ARGS__)

/* ---- Growing arrays ------------------------------------------------------------------------ */

static int grow(BgGraph *g, void *array, int *capacity, int need, size_t size)
{
    if (bg_grow(array, capacity, need, size) == 0) return 0;
    g->build->nomem = 1;
    return -1;
}

int bg_build_add_var(BgGraph *g, BgVarKind kind, int index)
{
    /* a variable's index has 28 bits: 2.7e8 objects of one kind is past any file we read */
    if (index < 0 || index >= (1 << 28)) {
        g->build->nomem = 1;
        return -1;
    }
    if (grow(g, &g->vars, &g->build->cap_vars, g->n_vars + 1, sizeof *g->vars) < 0) return -1;
    g->vars[g->n_vars] = (BgVar){(unsigned)kind, (unsigned)index};
    return g->n_vars++;
}

char *bg_build_keep(BgGraph *g, const char *text)
{
    if (!text) return NULL;
    char *copy = bg_arena_strdup(g->arena, text);
    if (!copy) g->build->nomem = 1;
    return copy;
}

/* A copy of an attribute's text, shared with an earlier equal one when it is short: a big
 * model repeats "L", "C" and "0.5" on every stage. The texts are never written to. */
static char *keep_short(BgGraph *g, const char *text)
{
    BgBuild *b = g->build;
    size_t length = strnlen(text, BG_SHORT_TEXT);
    if (length >= BG_SHORT_TEXT) return bg_build_keep(g, text);
    uint32_t hash = 2166136261u;
    for (size_t i = 0; i < length; i++) hash = (hash ^ (unsigned char)text[i]) * 16777619u;
    char **slot = &b->short_texts[hash % BG_SHORT_SLOTS];
    if (*slot && strcmp(*slot, text) == 0) return *slot;
    char *copy = bg_build_keep(g, text);
    if (copy) *slot = copy;
    return copy;
}

/* Text needed only until finish. */
static const char *keep_for_finish(BgGraph *g, const char *text)
{
    if (!text) return NULL;
    char *copy = bg_arena_strdup(g->build->arena, text);
    if (!copy) g->build->nomem = 1;
    return copy;
}

/* The graph's own copy of a file name, shared by every object from that file. */
const char *bg_build_file(BgGraph *g, const char *file)
{
    BgBuild *b = g->build;
    if (!file || strcmp(file, g->file) == 0) return g->file;
    int known = bg_names_get(g->files, file);
    if (known >= 0) return b->file_names[known];
    char *copy = bg_build_keep(g, file);
    if (!copy) return g->file;
    if (grow(g, &b->file_names, &b->cap_file_names, b->n_file_names + 1, sizeof(char *)) < 0 ||
        bg_names_put(g->files, copy, b->n_file_names) < 0) {
        b->nomem = 1;
        return g->file;
    }
    b->file_names[b->n_file_names++] = copy;
    return copy;
}

/* ---- Creating the graph -------------------------------------------------------------------- */

/* The keys of the graph's maps are the names in its objects. */
static const char *var_key(const void *ctx, int var)
{
    return bg_var_name(ctx, var);
}

static const char *element_key(const void *ctx, int index)
{
    return ((const BgGraph *)ctx)->elements[index].id;
}

static const char *bond_key(const void *ctx, int index)
{
    return ((const BgGraph *)ctx)->bonds[index].id;
}

/* The builder makes graphs and frees them: the stages after it only read. */
void bg_graph_free(BgGraph *graph)
{
    if (!graph) return;
    /* ids, names, texts and port lists live in the arena */
    bg_build_free(graph->build);
    bg_free(graph->elements);
    bg_free(graph->bonds);
    bg_free(graph->params);
    bg_free(graph->signals);
    bg_free(graph->states);
    bg_free(graph->param_order);
    bg_free(graph->vars);
    bg_names_free(graph->names);
    bg_names_free(graph->element_ids);
    bg_names_free(graph->bond_ids);
    bg_names_free(graph->files);
    ex_pool_free(graph->pool);
    bg_arena_free(graph->arena);
    bg_free(graph);
}

BgGraph *bg_graph_new(const char *file, BgDiags *diags)
{
    BgGraph *g = bg_calloc(1, sizeof *g);
    if (!g) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, file, 0, BG_STAGE_LOAD, "out of memory");
        return NULL;
    }
    g->var_time = g->var_port_effort = g->var_port_flow = -1;
    g->causality_status = BG_OK;
    g->arena = bg_arena_new();
    g->build = bg_calloc(1, sizeof *g->build);
    if (g->build) g->build->arena = bg_arena_new();
    g->pool = ex_pool_new();
    g->names = bg_names_new_sorted(var_key, g);
    g->element_ids = bg_names_new_sorted(element_key, g);
    g->bond_ids = bg_names_new_sorted(bond_key, g);
    g->files = bg_names_new();
    if (g->arena) g->file = bg_arena_strdup(g->arena, file ? file : "<memory>");
    if (!g->arena || !g->build || !g->build->arena || !g->pool || !g->names || !g->element_ids ||
        !g->bond_ids || !g->files || !g->file) {
        bg_graph_free(g);
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, file, 0, BG_STAGE_LOAD, "out of memory");
        return NULL;
    }
    if (!diags) diags = g->build->own_diags = bg_diags_new();
    if (!diags) {
        bg_graph_free(g);
        return NULL;
    }
    g->build->diags = diags;
    g->build->errors = bg_tally_start(diags, BG_STAGE_LOAD);
    g->build->place = (BgLoc){g->file, 0};
    g->var_time = bg_build_add_var(g, BG_VAR_TIME, 0);
    g->var_port_effort = bg_build_add_var(g, BG_VAR_PORT_EFFORT, 0);
    g->var_port_flow = bg_build_add_var(g, BG_VAR_PORT_FLOW, 0);
    if (g->var_port_flow < 0) {
        bg_graph_free(g);
        bg_diag_add(diags, BG_ERROR, BG_ERR_NOMEM, file, 0, BG_STAGE_LOAD, "out of memory");
        return NULL;
    }
    return g;
}

void bg_build_free(BgBuild *b)
{
    if (b) bg_free(b->units);
    if (!b) return;
    bg_diags_free(b->own_diags);
    bg_arena_free(b->arena);
    bg_free(b->param_text);
    bg_free(b->signal_text);
    bg_free(b->state_text);
    bg_free(b->pending_ends);
    bg_free(b->duplicates);
    bg_free(b->element_bad);
    bg_free(b->ports);
    bg_free(b->file_names);
    bg_names_free(b->port_names);
    if (b->compose) b->compose->release(b);
    bg_free(b);
}

/* Checks the graph may still be added to; reports otherwise. */
static int open_for_adding(BgGraph *g)
{
    return g && g->build && !g->finished;
}

BgStatus bg_graph_reserve(BgGraph *g, int elements, int bonds)
{
    if (!open_for_adding(g) || elements < 0 || bonds < 0) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    /* every element may hold a state; every bond brings two variables */
    int states = elements, vars = 2 * bonds + elements + 8;
    if (grow(g, &g->elements, &b->cap_elements, elements, sizeof *g->elements) < 0 ||
        grow(g, &b->element_bad, &b->cap_element_bad, elements, 1) < 0 ||
        grow(g, &g->bonds, &b->cap_bonds, bonds, sizeof *g->bonds) < 0 ||
        grow(g, &g->states, &b->cap_states, states, sizeof *g->states) < 0 ||
        grow(g, &b->state_text, &b->cap_state_text, states, sizeof *b->state_text) < 0 ||
        grow(g, &g->vars, &b->cap_vars, vars, sizeof *g->vars) < 0)
        return nomem(g);
    /* the name maps only append until finish: their room is address space too */
    if (bg_names_reserve(g->element_ids, elements) < 0 || bg_names_reserve(g->bond_ids, bonds) < 0 ||
        bg_names_reserve(g->names, states) < 0)
        return nomem(g);
    return BG_OK;
}

void bg_graph_set_place(BgGraph *g, const char *file, int line)
{
    if (!open_for_adding(g)) return;
    g->build->place = (BgLoc){bg_build_file(g, file), line > 0 ? line : 0};
}

BgStatus bg_graph_set_name(BgGraph *g, const char *name)
{
    if (!open_for_adding(g)) return BG_ERR_USAGE;
    g->name = name ? bg_build_keep(g, name) : NULL;
    return name && !g->name ? nomem(g) : BG_OK;
}

/* ---- Declarations -------------------------------------------------------------------------- */

static int var_line(const BgGraph *g, int var)
{
    if (var < 0 || var >= g->n_vars) return 0;
    const BgVar *v = &g->vars[var];
    switch (v->kind) {
    case BG_VAR_PARAM: return g->params[v->index].loc.line;
    case BG_VAR_STATE: return g->states[v->index].loc.line;
    case BG_VAR_SIGNAL: return g->signals[v->index].loc.line;
    default: return 0;
    }
}

/* Labels are made only when a message needs one: formatting one per object would cost more
 * than the rest of adding it. */
static const char *object_label(char *label, size_t size, BgObjectKind kind, const char *ident)
{
    if (ident)
        snprintf(label, size, "%s '%s'", bg_object_specs[kind].tag, ident);
    else
        snprintf(label, size, "%s", bg_object_specs[kind].tag);
    return label;
}
#define OBJECT_LABEL(kind, ident) (label[0] ? label : object_label(label, sizeof label, kind, ident))

/* Puts a parameter, signal or state name into the shared namespace. The object is named in
 * messages by kind (or its element type) and ident; name is the graph's own copy. */
static const char *element_label(char *label, size_t size, const BgElementType *type, const char *id);

/* The columns a run adds after the states and signals (bg_model_column_name): a state or a
 * signal so named would give a result two columns of one name. Parameters are no columns. */
static int is_reserved_column(const char *name)
{
    static const char *const columns[] = {"H", "P_supply", "P_diss", "E_err"};
    if (name[0] != 'H' && name[0] != 'P' && name[0] != 'E') return 0;
    for (size_t i = 0; i < sizeof columns / sizeof columns[0]; i++)
        if (strcmp(columns[i], name) == 0) return 1;
    return 0;
}

static void declare_name(BgGraph *g, int kind, const BgElementType *type, const char *ident,
                         const char *name, int var)
{
    char label[256] = "";
#define OBJECT_LABEL_OR                                                                        \
    (label[0]  ? label                                                                         \
     : type    ? element_label(label, sizeof label, type, ident)                              \
               : object_label(label, sizeof label, (BgObjectKind)kind, ident))
    if (!ex_is_identifier(name, g->build->scoped)) {
        ERROR(g, BG_ERR_NAME, "%s: '%s' is not a valid name (letters, digits, _)", OBJECT_LABEL_OR, name);
        return;
    }
    if (ex_is_reserved(name)) {
        ERROR(g, BG_ERR_NAME, "%s: '%s' is a reserved name", OBJECT_LABEL_OR, name);
        return;
    }
    if ((type || kind != BG_OBJ_PARAMETER) && is_reserved_column(name)) {
        ERROR(g, BG_ERR_NAME, "%s: '%s' is a reserved column name (the result has its own)",
              OBJECT_LABEL_OR, name);
        return;
    }
    /* a name given twice is found when the names are sorted at finish (freeze_names) */
    if (bg_names_put(g->names, name, var) < 0) g->build->nomem = 1;
}

int bg_build_add_state(BgGraph *g, const char *name, BgStateKind kind, int element, BgLoc loc)
{
    BgBuild *b = g->build;
    if (grow(g, &g->states, &b->cap_states, g->n_states + 1, sizeof *g->states) < 0 ||
        grow(g, &b->state_text, &b->cap_state_text, g->n_states + 1, sizeof *b->state_text) < 0)
        return -1;
    int index = g->n_states;
    BgState *state = &g->states[index];
    *state = (BgState){NULL, kind, element, EX_NONE, EX_NONE, loc, -1};
    /* an element's state is named by its id or its state attribute: the graph's copies */
    state->name = (char *)(element >= 0 && kind == BG_STATE_STORAGE && b->name_is_kept == name
                               ? name
                               : bg_build_keep(g, name));
    b->state_text[index] = (BgStateText){NULL, NULL};
    g->n_states++;
    state->var = bg_build_add_var(g, BG_VAR_STATE, index);
    return state->name && state->var >= 0 ? index : -1;
}

int bg_build_add_signal(BgGraph *g, const char *name, const char *value_text, BgLoc loc,
                        int is_output)
{
    BgBuild *b = g->build;
    int index = g->n_signals;
    if (grow(g, &g->signals, &b->cap_signals, index + 1, sizeof *g->signals) < 0 ||
        grow(g, &b->signal_text, &b->cap_signal_text, index + 1, sizeof(char *)) < 0)
        return -1;
    BgSignal *signal = &g->signals[index];
    *signal = (BgSignal){NULL, EX_NONE, loc, -1, is_output};
    g->n_signals++;
    signal->name = bg_build_keep(g, name);
    b->signal_text[index] = keep_for_finish(g, value_text);
    if (!signal->name) return -1;
    return signal->var = bg_build_add_var(g, BG_VAR_SIGNAL, index);
}

int bg_build_add_param(BgGraph *g, const char *name, const char *value_text, const char *unit,
                       BgLoc loc)
{
    BgBuild *b = g->build;
    int index = g->n_params;
    if (grow(g, &g->params, &b->cap_params, index + 1, sizeof *g->params) < 0 ||
        grow(g, &b->param_text, &b->cap_param_text, index + 1, sizeof(char *)) < 0)
        return -1;
    BgParam *param = &g->params[index];
    *param = (BgParam){NULL, NULL, EX_NONE, loc, -1};
    g->n_params++;
    param->name = bg_build_keep(g, name);
    param->unit = bg_build_keep(g, unit);
    b->param_text[index] = keep_for_finish(g, value_text);
    if (!param->name) return -1;
    return param->var = bg_build_add_var(g, BG_VAR_PARAM, index);
}

/* Reports the attributes a fixed object misses; 1 if one does. */
static int missing_attrs(BgGraph *g, BgObjectKind kind, const char *label, const char *const *values)
{
    const BgObjectSpec *spec = &bg_object_specs[kind];
    int missing = 0;
    for (int k = 0; k < 4 && spec->attrs[k]; k++) {
        if ((spec->required >> k & 1) && !values[k]) {
            ERROR(g, BG_ERR_SCHEMA, "%s: missing attribute '%s'", label, spec->attrs[k]);
            missing = 1;
        }
    }
    return missing;
}


/* parameter, signal, output, integral: name plus texts */
static BgStatus add_named(BgGraph *g, BgObjectKind kind, const char *name, const char *first,
                          const char *second)
{
    if (!open_for_adding(g)) return BG_ERR_USAGE;
    int before = bg_build_errors(g->build);
    char label[256] = "";
    const char *values[4] = {name, first, second, NULL};
    if ((!first && (bg_object_specs[kind].required & 2)) || !name)
        missing_attrs(g, kind, OBJECT_LABEL(kind, name), values);
    if (!name) return since(g, before);
    BgLoc loc = g->build->place;
    int var = -1;
    if (kind == BG_OBJ_PARAMETER) {
        var = bg_build_add_param(g, name, first, second, loc);
    } else if (kind == BG_OBJ_SIGNAL || kind == BG_OBJ_OUTPUT) {
        var = bg_build_add_signal(g, name, first, loc, kind == BG_OBJ_OUTPUT);
    } else {
        int index = bg_build_add_state(g, name, BG_STATE_INTEGRAL, -1, loc);
        if (index >= 0) {
            g->build->state_text[index] =
                (BgStateText){keep_for_finish(g, first), keep_for_finish(g, second)};
            var = g->states[index].var;
        }
    }
    if (var >= 0) declare_name(g, kind, NULL, name, bg_var_name(g, var), var);
    return since(g, before);
}

BgStatus bg_graph_add_parameter(BgGraph *g, const char *name, const char *value, const char *unit)
{
    return add_named(g, BG_OBJ_PARAMETER, name, value, unit);
}

BgStatus bg_graph_add_signal(BgGraph *g, const char *name, const char *value)
{
    return add_named(g, BG_OBJ_SIGNAL, name, value, NULL);
}

BgStatus bg_graph_add_output(BgGraph *g, const char *name, const char *value)
{
    return add_named(g, BG_OBJ_OUTPUT, name, value, NULL);
}

BgStatus bg_graph_add_integral(BgGraph *g, const char *name, const char *rate, const char *init)
{
    return add_named(g, BG_OBJ_INTEGRAL, name, rate, init);
}

BgStatus bg_graph_set_unit(BgGraph *g, const char *name, const char *unit)
{
    if (!open_for_adding(g)) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    if (!name || !unit) return BG_OK;
    if (grow(g, &b->units, &b->cap_units, b->n_units + 1, sizeof *b->units) < 0) return nomem(g);
    const char *kept_name = bg_build_keep(g, name), *kept_unit = bg_build_keep(g, unit);
    if (!kept_name || !kept_unit) return nomem(g);
    b->units[b->n_units++] = (BgUnitDecl){kept_name, kept_unit, b->place};
    return BG_OK;
}

/* ---- Elements ------------------------------------------------------------------------------ */

void bg_join_names(char *out, size_t size, const char *const *names, int n)
{
    size_t used = 0;
    out[0] = '\0';
    for (int i = 0; i < n && used < size; i++) {
        int wrote = snprintf(out + used, size - used, "%s%s", i ? ", " : "", names[i]);
        if (wrote < 0) break;
        used += (size_t)wrote;
    }
}

void bg_known_tags(char *out, size_t size)
{
    const char *names[64];
    int n = 0;
    for (int i = 0; i < bg_registry_count && n < 48; i++) names[n++] = bg_registry[i]->xml_name;
    for (int k = 0; k < BG_OBJ_COUNT; k++)
        if (k != BG_OBJ_SET && k != BG_OBJ_FIELD_PORT) names[n++] = bg_object_specs[k].tag;
    bg_join_names(out, size, names, n);
}

/* The attribute names an element of type may have: id, label, then its table's. */
static int element_attr_names(const BgElementType *type, const char **names, int *table_at)
{
    int n = 0;
    names[n++] = "id";
    names[n++] = "label";
    for (int i = 0; i < type->n_attrs && i < BG_MAX_ATTRS; i++) {
        int same = -1;
        for (int k = 0; k < n; k++)
            if (bg_same(names[k], type->attrs[i].name)) same = k;
        if (same < 0) {
            same = n;
            names[n++] = type->attrs[i].name;
        }
        table_at[i] = same;
    }
    return n;
}

static const char *attr_of(const char *const *attrs, const char *name)
{
    for (int k = 0; attrs && attrs[k]; k += 2)
        if (bg_same(attrs[k], name)) return attrs[k + 1] ? attrs[k + 1] : "";
    return NULL;
}

/* An unknown type: its id or name must not produce "unknown element" or "unknown name" again. */
static BgStatus unknown_type(BgGraph *g, const char *type_name, const char *id,
                             const char *const *attrs)
{
    char known[512];
    bg_known_tags(known, sizeof known);
    ERROR(g, BG_ERR_SCHEMA, "unknown element type '%s' (known: %s)", type_name, known);
    bg_build_poison(g, id, attr_of(attrs, "name"));
    return BG_ERR_SCHEMA;
}

void bg_build_poison(BgGraph *g, const char *id, const char *name)
{
    char *id_copy = id ? bg_build_keep(g, id) : NULL;
    char *name_copy = name ? bg_build_keep(g, name) : NULL;
    if (id_copy && bg_names_put(g->element_ids, id_copy, BG_POISONED) < 0) g->build->nomem = 1;
    if (name_copy && bg_names_put(g->names, name_copy, BG_POISONED) < 0) g->build->nomem = 1;
}


static const char *element_label(char *label, size_t size, const BgElementType *type, const char *id)
{
    if (id)
        snprintf(label, size, "%s '%s'", bg_type_label(type), id);
    else
        snprintf(label, size, "%s", bg_type_label(type));
    return label;
}

int bg_build_new_element(BgGraph *g, const BgElementType *type, const char *id, BgLoc loc)
{
    BgBuild *b = g->build;
    int index = g->n_elements;
    if (grow(g, &g->elements, &b->cap_elements, index + 1, sizeof *g->elements) < 0 ||
        grow(g, &b->element_bad, &b->cap_element_bad, index + 1, 1) < 0)
        return -1;
    BgElement *el = &g->elements[index];
    memset(el, 0, sizeof *el);
    el->type = type;
    el->loc = loc;
    el->state = -1;
    b->element_bad[index] = 0;
    el->id = bg_build_keep(g, id);
    if (type->n_attrs > 0) {
        el->attr = bg_arena_alloc(g->arena, (size_t)type->n_attrs * sizeof *el->attr);
        el->attr_text = bg_arena_alloc(g->arena, (size_t)type->n_attrs * sizeof *el->attr_text);
        if (!el->attr || !el->attr_text) {
            b->nomem = 1;
            return -1;
        }
        for (int i = 0; i < type->n_attrs; i++) {
            el->attr[i] = EX_NONE;
            el->attr_text[i] = NULL;
        }
    }
    g->n_elements++;
    if (!el->id) return -1;
    /* an id given twice is found when the ids are sorted at finish (freeze_names) */
    if (bg_names_put(g->element_ids, el->id, index) < 0) {
        b->nomem = 1;
        return -1;
    }
    b->recent[b->n_recent++ % BG_RECENT] = index;
    /* a bond that named this element before it came (a chain's link to the next stage) */
    for (int k = b->n_pending_ends - 1; k >= 0 && k >= b->n_pending_ends - BG_RECENT; k--) {
        BgPendingEnd *end = &b->pending_ends[k];
        if (!end->name || !bg_same(end->name, el->id)) continue;
        if (end->end == 0) g->bonds[end->bond].tail = index;
        else g->bonds[end->bond].head = index;
        end->name = NULL;
    }
    return index;
}

BgStatus bg_graph_add_element(BgGraph *g, const char *type_name, const char *id,
                              const char *const *attrs)
{
    if (!open_for_adding(g)) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    int before = bg_build_errors(b);
    const BgElementType *type = type_name ? bg_registry_find(type_name) : NULL;
    if (!type) return unknown_type(g, type_name ? type_name : "", id, attrs);

    const char *names[BG_MAX_ATTRS + 2];
    int table_at[BG_MAX_ATTRS];
    int n_names = element_attr_names(type, names, table_at);
    char label[256] = "";
#define ELEMENT_LABEL (label[0] ? label : element_label(label, sizeof label, type, id))
    const char *values[BG_MAX_ATTRS + 2] = {0};
    values[0] = id;
    for (int k = 0; attrs && attrs[k]; k += 2) {
        int found = -1;
        for (int n = 1; n < n_names && found < 0; n++)
            if (bg_same(attrs[k], names[n])) found = n;
        if (found < 0) {
            char allowed[512];
            bg_join_names(allowed, sizeof allowed, names, n_names);
            ERROR(g, BG_ERR_SCHEMA, "%s: unknown attribute '%s' (allowed: %s)", ELEMENT_LABEL, attrs[k],
                  allowed);
            continue;
        }
        if (values[found]) {
            ERROR(g, BG_ERR_SCHEMA, "%s: attribute '%s' given twice", ELEMENT_LABEL, attrs[k]);
            continue;
        }
        values[found] = attrs[k + 1] ? attrs[k + 1] : "";
    }
    BgLoc loc = b->place;
    if (!id) {
        ERROR(g, BG_ERR_SCHEMA, "%s: missing attribute 'id'", ELEMENT_LABEL);
        b->structure_broken = 1;
        return since(g, before);
    }
    if (!ex_is_identifier(id, b->scoped))
        ERROR(g, BG_ERR_NAME, "%s: '%s' is not a valid id (letters, digits, _)", ELEMENT_LABEL, id);
    int index = bg_build_new_element(g, type, id, loc);
    if (index < 0) return since(g, before);
    BgElement *el = &g->elements[index];
    if (values[1]) el->label = bg_build_keep(g, values[1]); /* names[1] is "label" */
    for (int i = 0; i < type->n_attrs && i < BG_MAX_ATTRS; i++) {
        const char *value = values[table_at[i]];
        if (!value) continue;
        el->attr_text[i] = keep_short(g, value);
        if (type->attrs[i].kind == BG_ATTR_NAME && !ex_is_identifier(value, b->scoped)) {
            ERROR(g, BG_ERR_NAME, "%s: attribute '%s': '%s' is not a valid name", label,
                  type->attrs[i].name, value);
            b->element_bad[index] = 1;
        }
    }
    if (!type->has_state) return since(g, before);
    int state_slot = bg_type_attr_index(type, "state");
    const char *state_name =
        state_slot >= 0 && el->attr_text[state_slot] ? el->attr_text[state_slot] : el->id;
    b->name_is_kept = state_name;
    int state = bg_build_add_state(g, state_name, BG_STATE_STORAGE, index, loc);
    b->name_is_kept = NULL;
    if (state < 0) return since(g, before);
    el = &g->elements[index];
    el->state = state;
    if (ex_is_identifier(state_name, b->scoped))
        declare_name(g, 0, type, id, g->states[state].name, g->states[state].var);
#undef ELEMENT_LABEL
    return since(g, before);
}

/* ---- Fields -------------------------------------------------------------------------------- */

/* One port: a C or I with the field's energy, flagged so that H counts it once. */
static void add_field_port(BgGraph *g, const char *field, const char *type, const char *energy,
                           const char *label, const char *const *attrs, int first)
{
    const char *state = attr_of(attrs, "state"), *id = attr_of(attrs, "id");
    const char *init = attr_of(attrs, "init"), *port_type = attr_of(attrs, "type");
    if (!port_type) port_type = type;
    for (int k = 0; attrs && attrs[k]; k += 2)
        if (!bg_same(attrs[k], "state") && !bg_same(attrs[k], "id") && !bg_same(attrs[k], "init") &&
            !bg_same(attrs[k], "type")) {
            ERROR(g, BG_ERR_SCHEMA,
                  "field '%s': port: unknown attribute '%s' (allowed: state, id, init, type)",
                  field, attrs[k]);
            return;
        }
    if (!state) {
        ERROR(g, BG_ERR_SCHEMA, "field '%s': a port needs attribute 'state'", field);
        return;
    }
    if (strcmp(port_type, "C") != 0 && strcmp(port_type, "I") != 0) {
        ERROR(g, BG_ERR_SCHEMA, "field '%s': port '%s': type '%s' is neither C nor I", field,
              state, port_type);
        return;
    }
    char default_id[300];
    if (!id) {
        snprintf(default_id, sizeof default_id, "%s_%s", field, state);
        id = default_id;
    }
    const char *element_attrs[9];
    int n = 0;
    element_attrs[n++] = "energy", element_attrs[n++] = energy;
    element_attrs[n++] = "state", element_attrs[n++] = state;
    if (init) element_attrs[n++] = "init", element_attrs[n++] = init;
    if (label) element_attrs[n++] = "label", element_attrs[n++] = label;
    element_attrs[n] = NULL;
    int before = g->n_elements;
    if (bg_graph_add_element(g, port_type, id, element_attrs) != BG_OK || g->n_elements != before + 1)
        return;
    BgElement *el = &g->elements[before];
    el->field_port = 1;
    el->field_follower = !first;
}

BgStatus bg_graph_add_field(BgGraph *g, const char *type, const char *id, const char *energy,
                            const char *label, const char *const *const *ports, int n_ports)
{
    if (!open_for_adding(g)) return BG_ERR_USAGE;
    int before = bg_build_errors(g->build);
    if (!id || !type || !energy) {
        ERROR(g, BG_ERR_SCHEMA, "field%s%s: needs attributes 'id', 'type' and 'energy'",
              id ? " " : "", id ? id : "");
        return since(g, before);
    }
    if (strcmp(type, "C") != 0 && strcmp(type, "I") != 0) {
        ERROR(g, BG_ERR_SCHEMA, "field '%s': type '%s' is neither C nor I", id, type);
        return since(g, before);
    }
    if (!ex_is_identifier(id, g->build->scoped))
        ERROR(g, BG_ERR_NAME, "field: '%s' is not a valid id (letters, digits, _)", id);
    if (n_ports < 1) {
        ERROR(g, BG_ERR_SCHEMA, "field '%s': no <port>: a field has one per state", id);
        return since(g, before);
    }
    for (int k = 0; k < n_ports; k++) add_field_port(g, id, type, energy, label, ports[k], k == 0);
    return since(g, before);
}

/* ---- Bonds --------------------------------------------------------------------------------- */

int bg_build_new_bond(BgGraph *g, const char *id, int tail, int head, BgLoc loc)
{
    BgBuild *b = g->build;
    int index = g->n_bonds;
    if (grow(g, &g->bonds, &b->cap_bonds, index + 1, sizeof *g->bonds) < 0) return -1;
    BgBond *bond = &g->bonds[index];
    *bond = (BgBond){NULL, tail, head, loc, -1, BG_STROKE_NONE, 0};
    bond->id = bg_build_keep(g, id);
    if (!bond->id) return -1;
    g->n_bonds++;
    int effort = bg_build_add_var(g, BG_VAR_EFFORT, index);
    if (effort < 0 || bg_build_add_var(g, BG_VAR_FLOW, index) != effort + 1) return -1;
    bond->effort_var = effort;
    /* an id given twice is found at finish; that bond stays a bond (its ends count for the
     * ports), without a name */
    if (bg_names_put(g->bond_ids, bond->id, index) < 0) {
        b->nomem = 1;
        return -1;
    }
    return index;
}

/* An end named now: its index if the element is known already (the usual order), -1 and the
 * text kept for finish otherwise. */
static int end_now(BgGraph *g, const char *name, const char **later)
{
    *later = NULL;
    if (!name) return -1;
    /* bonds mostly name the elements just added: look there before the map */
    const BgBuild *b = g->build;
    unsigned n = b->n_recent < BG_RECENT ? b->n_recent : BG_RECENT;
    for (unsigned k = 0; k < n; k++) {
        int recent = b->recent[(b->n_recent - 1 - k) % BG_RECENT];
        if (bg_same(g->elements[recent].id, name)) return recent;
    }
    /* the others wait for finish, when the ids are sorted and duplicates known */
    *later = keep_for_finish(g, name);
    return -1;
}

BgStatus bg_graph_add_bond(BgGraph *g, const char *id, const char *from, const char *to)
{
    if (!open_for_adding(g)) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    int before = bg_build_errors(b);
    char label[256] = "";
    const char *values[4] = {id, from, to, NULL};
    int missing = !id || !from || !to ? missing_attrs(g, BG_OBJ_BOND, OBJECT_LABEL(BG_OBJ_BOND, id), values) : 0;
    const char *ends[2] = {from, to};
    const char *which[2] = {"from", "to"};
    for (int k = 0; k < 2; k++)
        /* "mass.drive": an instance's power port (compose.c attaches it) */
        if (ends[k] && !ex_is_identifier(ends[k], 1)) {
            ERROR(g, BG_ERR_NAME, "%s: attribute '%s': '%s' is not a valid id", OBJECT_LABEL(BG_OBJ_BOND, id), which[k],
                  ends[k]);
            ends[k] = NULL; /* reported: do not look it up as well */
            missing = 1;
        }
    if (!id) {
        b->structure_broken = 1;
        return since(g, before);
    }
    if (!ex_is_identifier(id, b->scoped))
        ERROR(g, BG_ERR_NAME, "%s: '%s' is not a valid id (letters, digits, _)", OBJECT_LABEL(BG_OBJ_BOND, id), id);
    if (missing) b->structure_broken = 1;
    const char *later[2];
    int tail = end_now(g, ends[0], &later[0]);
    int head = end_now(g, ends[1], &later[1]);
    int index = bg_build_new_bond(g, id, tail, head, b->place);
    for (int k = 0; k < 2 && index >= 0; k++) {
        if (!later[k]) continue;
        if (grow(g, &b->pending_ends, &b->cap_pending_ends, b->n_pending_ends + 1,
                 sizeof *b->pending_ends) < 0)
            return since(g, before);
        b->pending_ends[b->n_pending_ends++] = (BgPendingEnd){index, k, later[k]};
    }
    if (index >= 0 && ((ends[0] && tail < 0 && !later[0]) || (ends[1] && head < 0 && !later[1])))
        b->structure_broken = 1; /* an end names a poisoned element */
    if (index >= 0 && (!ends[0] || !ends[1])) b->structure_broken = 1;
    return since(g, before);
}

/* ---- Ports --------------------------------------------------------------------------------- */

BgStatus bg_graph_add_port(BgGraph *g, const char *name, BgPortKind kind, const char *text)
{
    if (!open_for_adding(g)) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    int before = bg_build_errors(b);
    char label[256] = "";
    if (!name) {
        ERROR(g, BG_ERR_SCHEMA, "%s: missing attribute 'name'", OBJECT_LABEL(BG_OBJ_PORT, name));
        return since(g, before);
    }
    static const char *const text_attr[] = {"element", "value", "default"};
    if ((unsigned)kind > BG_PORT_SIGNAL_IN) {
        ERROR(g, BG_ERR_USAGE, "%s: unknown port kind %d", OBJECT_LABEL(BG_OBJ_PORT, name), (int)kind);
        return since(g, before);
    }
    if (!text) {
        ERROR(g, BG_ERR_SCHEMA, "%s: missing attribute '%s'", OBJECT_LABEL(BG_OBJ_PORT, name), text_attr[kind]);
        return since(g, before);
    }
    if (!ex_is_identifier(name, 0)) { /* "instance.port" names it in a parent */
        ERROR(g, BG_ERR_NAME, "%s: '%s' is not a valid name (letters, digits, _)", OBJECT_LABEL(BG_OBJ_PORT, name), name);
        return since(g, before);
    }
    /* "mass.drive" re-exports an instance's power port */
    if (kind == BG_PORT_POWER && !ex_is_identifier(text, 1)) {
        ERROR(g, BG_ERR_NAME, "%s: attribute 'element': '%s' is not a valid id", OBJECT_LABEL(BG_OBJ_PORT, name), text);
        return since(g, before);
    }
    if (!b->port_names && !(b->port_names = bg_names_new())) return nomem(g);
    const char *copy = keep_for_finish(g, name);
    if (!copy) return nomem(g);
    int first = bg_names_get(b->port_names, copy);
    if (first >= 0) {
        ERROR(g, BG_ERR_NAME, "duplicate port '%s' (first declared at line %d)", name,
              b->ports[first].loc.line);
        return since(g, before);
    }
    if (grow(g, &b->ports, &b->cap_ports, b->n_ports + 1, sizeof *b->ports) < 0) return nomem(g);
    BgPortDecl *port = &b->ports[b->n_ports];
    *port = (BgPortDecl){bg_build_keep(g, name), kind, keep_for_finish(g, text), b->place, -1};
    if (bg_names_put(b->port_names, copy, b->n_ports) < 0) return nomem(g);
    b->n_ports++;
    if (kind == BG_PORT_SIGNAL_IN) {
        /* standalone, a signal with its default value */
        int var = bg_build_add_signal(g, name, text, b->place, 0);
        if (var >= 0) {
            port->signal = g->vars[var].index;
            declare_name(g, BG_OBJ_PORT, NULL, name, g->signals[port->signal].name, var);
        }
    }
    return since(g, before);
}

/* ---- Finishing: expressions ---------------------------------------------------------------- */

typedef struct {
    BgGraph *graph;
    unsigned scope;
    const BgElementType *type; /* for the hint "(use MSe)"; NULL for the fixed objects */
    int rejected, silent;
    char why[256];
    char near[200]; /* " (did you mean ...)" for the last unknown name, else "" */
} Resolver;

/* ---- "Did you mean": the known names nearest to an unknown one, only asked on an error ---- */

static const char *nearest_element(const BgGraph *g, const char *id, char *buf, size_t size)
{
    BgNearest nearest;
    bg_nearest_init(&nearest, id);
    for (int i = 0; i < g->n_elements; i++) bg_nearest_offer(&nearest, g->elements[i].id);
    return bg_nearest_text(&nearest, buf, size);
}

static const char *nearest_bond(const BgGraph *g, const char *id, char *buf, size_t size)
{
    BgNearest nearest;
    bg_nearest_init(&nearest, id);
    for (int i = 0; i < g->n_bonds; i++) bg_nearest_offer(&nearest, g->bonds[i].id);
    return bg_nearest_text(&nearest, buf, size);
}

/* Among the parameters, signals and states that scope allows. */
static const char *nearest_name(const BgGraph *g, const char *name, unsigned scope, char *buf,
                                size_t size)
{
    BgNearest nearest;
    bg_nearest_init(&nearest, name);
    if (scope & BG_SCOPE_PARAMS)
        for (int i = 0; i < g->n_params; i++) bg_nearest_offer(&nearest, g->params[i].name);
    if (scope & BG_SCOPE_SIGNALS)
        for (int i = 0; i < g->n_signals; i++) bg_nearest_offer(&nearest, g->signals[i].name);
    if (scope & BG_SCOPE_STATES)
        for (int i = 0; i < g->n_states; i++) bg_nearest_offer(&nearest, g->states[i].name);
    return bg_nearest_text(&nearest, buf, size);
}

static const char *var_kind_word(const BgGraph *g, int var)
{
    switch (g->vars[var].kind) {
    case BG_VAR_PARAM: return "parameter";
    case BG_VAR_STATE: return "state";
    case BG_VAR_SIGNAL: return g->signals[g->vars[var].index].is_output ? "output" : "signal";
    default: return "name";
    }
}

static void reject(Resolver *r, int hint, const char *fmt, ...) BG_PRINTF(3, 4);

/* Records why a name was refused; hint != 0 points from a plain type to its modulated
 * variant ("Se" allows less than "MSe") when there is one. */
static void reject(Resolver *r, int hint, const char *fmt, ...)
{
    va_list args;
    va_start(args, fmt);
    vsnprintf(r->why, sizeof r->why, fmt, args);
    va_end(args);
    r->rejected = 1;
    if (!hint || !r->type) return;
    char modulated[32];
    snprintf(modulated, sizeof modulated, "M%s", r->type->xml_name);
    if (bg_registry_find(modulated)) {
        size_t length = strlen(r->why);
        snprintf(r->why + length, sizeof r->why - length, " (use %s)", modulated);
    }
}

static int resolve(void *user, const char *name, ExRefKind kind)
{
    Resolver *r = user;
    const BgGraph *g = r->graph;
    if (kind != EX_REF_NAME) {
        const char *word = kind == EX_REF_EFFORT ? "effort" : "flow";
        int bond = bg_names_get(g->bond_ids, name);
        if (bond < 0) {
            char near[200];
            reject(r, 0, "unknown bond '%s' in %s(%s)%s", name, word, name,
                   nearest_bond(g, name, near, sizeof near));
            return -1;
        }
        if (!(r->scope & BG_SCOPE_BONDS)) {
            reject(r, 1, "%s(%s) is not allowed here", word, name);
            return -1;
        }
        return kind == EX_REF_EFFORT ? g->bonds[bond].effort_var
                                     : bg_bond_flow_var(&g->bonds[bond]);
    }
    if (r->scope & BG_SCOPE_PORT) {
        if (strcmp(name, "e") == 0) return g->var_port_effort;
        if (strcmp(name, "f") == 0) return g->var_port_flow;
    }
    if (strcmp(name, "t") == 0) {
        if (r->scope & BG_SCOPE_TIME) return g->var_time;
        reject(r, 1, "time 't' is not allowed here");
        return -1;
    }
    int var = bg_names_get(g->names, name);
    if (var == BG_POISONED) {
        r->rejected = r->silent = 1;
        return -1;
    }
    if (var < 0) {
        /* otherwise the parser says it best ("expected '(' after function 'sin'") */
        if (strcmp(name, "e") == 0 || strcmp(name, "f") == 0)
            reject(r, 0, "unknown name '%s' (e and f are port variables only in R laws)", name);
        else
            nearest_name(g, name, r->scope, r->near, sizeof r->near);
        return -1;
    }
    unsigned need = 0;
    switch (g->vars[var].kind) {
    case BG_VAR_PARAM: need = BG_SCOPE_PARAMS; break;
    case BG_VAR_STATE: need = BG_SCOPE_STATES; break;
    case BG_VAR_SIGNAL: need = BG_SCOPE_SIGNALS; break;
    default: break;
    }
    if (!(r->scope & need)) {
        reject(r, 1, "%s '%s' is not allowed here", var_kind_word(g, var), name);
        return -1;
    }
    return var;
}

const char *bg_where_text(BgWhere where, char *buf, size_t size)
{
    if (where.attr)
        snprintf(buf, size, "%s '%s': attribute '%s'", where.kind, where.name, where.attr);
    else
        snprintf(buf, size, "%s '%s'", where.kind, where.name);
    return buf;
}

/* ExTableFn over the build's tables. */
static int find_table(void *user, const char *name, const double **xy, int *n_points)
{
    const Resolver *r = user;
    const BgTableDecl *table = bg_build_table(r->graph->build, name);
    if (!table) return -1;
    *xy = table->xy;
    *n_points = table->n_points;
    return 0;
}

ExNode bg_build_parse(BgGraph *g, const char *text, unsigned scope, const BgElementType *type,
                      BgLoc loc, BgWhere place)
{
    BgBuild *b = g->build;
    Resolver r = {g, scope, type, 0, 0, "", ""};
    ExError err = {0, ""};
    ExNode node = ex_parse_tables(g->pool, text, resolve, find_table, &r, &err);
    if (node != EX_NONE) return node;
    if (r.silent) {
        return EX_NONE; /* the poisoned declaration has been reported */
    }
    const char *why = r.rejected ? r.why : err.message[0] ? err.message : "bad expression";
    if (!r.rejected && strcmp(why, "out of memory") == 0) {
        b->nomem = 1;
        return EX_NONE;
    }
    BgStatus code = strncmp(why, "unknown", 7) == 0 ? BG_ERR_NAME : BG_ERR_EXPR;
    char where[400];
    bg_where_text(place, where, sizeof where);
    const char *near = !r.rejected && strncmp(why, "unknown name", 12) == 0 ? r.near : "";
    if (err.column > 0)
        bg_error_at(g->build->diags, code, BG_STAGE_LOAD, loc, "%s: %s%s (column %d)", where, why,
                    near, err.column);
    else
        bg_error_at(g->build->diags, BG_ERR_EXPR, BG_STAGE_LOAD, loc, "%s: %s", where, why);
    return EX_NONE;
}

static void resolve_bonds(BgGraph *g)
{
    BgBuild *b = g->build;
    for (int i = 0; i < b->n_pending_ends; i++) {
        const BgPendingEnd *end = &b->pending_ends[i];
        if (!end->name) continue; /* resolved when its element came */
        BgBond *bond = &g->bonds[end->bond];
        int index = bg_names_get(g->element_ids, end->name);
        if (index == BG_POISONED) {
            b->structure_broken = 1;
            index = -1;
        } else if (index < 0) {
            char near[200];
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, bond->loc,
                        "bond '%s': unknown element '%s'%s", bond->id, end->name,
                        nearest_element(g, end->name, near, sizeof near));
            b->structure_broken = 1;
        }
        if (end->end == 0) bond->tail = index;
        else bond->head = index;
    }
    for (int i = 0; i < g->n_bonds; i++) {
        BgBond *bond = &g->bonds[i];
        if (bond->tail >= 0 && bond->tail == bond->head) {
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, bond->loc,
                        "bond '%s': connects element '%s' to itself", bond->id,
                        g->elements[bond->tail].id);
            b->structure_broken = 1;
            bond->tail = bond->head = -1;
        }
        if (bond->tail < 0 || bond->head < 0) b->structure_broken = 1;
    }
}

typedef struct {
    const char *text;
    const BgElementType *type;
    int slot;
    ExNode node;
} ParseMemo;
#define N_PARSE_MEMOS 64

static void parse_all(BgGraph *g)
{
    BgBuild *b = g->build;
    ParseMemo memos[N_PARSE_MEMOS] = {{0}};
    for (int i = 0; i < g->n_params; i++) {
        BgParam *param = &g->params[i];
        if (!b->param_text[i] || param->value != EX_NONE) continue;
        param->value = bg_build_parse(g, b->param_text[i], BG_SCOPE_PARAMS, NULL, param->loc,
                                      (BgWhere){"parameter", param->name, NULL});
    }
    for (int i = 0; i < g->n_signals; i++) {
        BgSignal *signal = &g->signals[i];
        if (!b->signal_text[i] || signal->value != EX_NONE) continue;
        signal->value =
            bg_build_parse(g, b->signal_text[i], BG_SCOPE_MODEL, NULL, signal->loc,
                           (BgWhere){signal->is_output ? "output" : "signal", signal->name, NULL});
    }
    for (int e = 0; e < g->n_elements && !b->nomem; e++) {
        BgElement *el = &g->elements[e];
        for (int i = 0; i < el->type->n_attrs && i < BG_MAX_ATTRS; i++) {
            const BgAttrSpec *spec = &el->type->attrs[i];
            /* an instance's attributes come parsed */
            if (spec->kind != BG_ATTR_EXPR || !el->attr_text[i] || el->attr[i] != EX_NONE) continue;
            /* equal short texts share one copy (keep_short), and a text parses to the same
             * node wherever the same type's attribute holds it: parse it once */
            ParseMemo *memo = &memos[((uintptr_t)el->attr_text[i] >> 3) % N_PARSE_MEMOS];
            if (memo->text == el->attr_text[i] && memo->type == el->type && memo->slot == i) {
                el->attr[i] = memo->node;
                continue;
            }
            el->attr[i] = bg_build_parse(g, el->attr_text[i], spec->scope, el->type, el->loc,
                                         (BgWhere){bg_type_label(el->type), el->id, spec->name});
            if (el->attr[i] != EX_NONE) *memo = (ParseMemo){el->attr_text[i], el->type, i, el->attr[i]};
            if (el->attr[i] == EX_NONE) b->element_bad[e] = 1;
        }
    }
    ExNode zero = ex_const(g->pool, 0);
    if (zero == EX_NONE) b->nomem = 1;
    for (int s = 0; s < g->n_states; s++) {
        BgState *state = &g->states[s];
        if (state->init != EX_NONE) continue; /* an instance's: copied */
        if (state->kind == BG_STATE_STORAGE) {
            const BgElement *el = &g->elements[state->element];
            int slot = bg_type_attr_index(el->type, "init");
            state->init = slot >= 0 && el->attr_text[slot] ? el->attr[slot] : zero;
            continue;
        }
        const BgStateText *text = &b->state_text[s];
        if (text->rate) {
            state->rate = bg_build_parse(g, text->rate, BG_SCOPE_MODEL, NULL, state->loc,
                                         (BgWhere){"integral", state->name, "rate"});
        }
        state->init = zero;
        if (text->init) {
            state->init = bg_build_parse(g, text->init, BG_SCOPE_PARAMS, NULL, state->loc,
                                         (BgWhere){"integral", state->name, "init"});
        }
    }
}

/* ---- Finishing: element ports -------------------------------------------------------------- */

static void build_ports(BgGraph *g)
{
    BgBuild *b = g->build;
    int *count = bg_calloc((size_t)g->n_elements + 1, sizeof *count);
    if (!count) {
        b->nomem = 1;
        return;
    }
    for (int i = 0; i < g->n_bonds; i++) {
        count[g->bonds[i].tail]++;
        count[g->bonds[i].head]++;
    }
    for (int e = 0; e < g->n_elements; e++) {
        g->elements[e].n_ports = 0;
        if (!count[e]) continue;
        g->elements[e].ports = bg_arena_alloc(g->arena, (size_t)count[e] * sizeof(int));
        if (!g->elements[e].ports) {
            b->nomem = 1;
            bg_free(count);
            return;
        }
    }
    bg_free(count);
    for (int i = 0; i < g->n_bonds; i++) { /* file order */
        BgElement *tail = &g->elements[g->bonds[i].tail], *head = &g->elements[g->bonds[i].head];
        tail->ports[tail->n_ports++] = i;
        head->ports[head->n_ports++] = i;
    }
    for (int e = 0; e < g->n_elements; e++) {
        BgElement *el = &g->elements[e];
        char label[256];
        if (el->n_ports == 0) {
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, el->loc, "%s: has no bonds",
                        bg_element_label(el, label, sizeof label));
            continue;
        }
        if (el->type->causal == BG_CAUSAL_EFFORT_OUT && el->n_ports == 1 &&
            g->bonds[el->ports[0]].head == e)
            /* the convention holds (power flows along the bond, so the source delivers minus
             * its effort), but it is rarely what was meant */
            bg_diag_add(g->build->diags, BG_WARNING, BG_ERR_GRAPH, el->loc.file, el->loc.line,
                        BG_STAGE_LOAD,
                        "%s: bond %s points into the source, so its effort acts with the "
                        "opposite sign on the rest of the graph (draw the bond from the source "
                        "unless that is meant)",
                        bg_element_label(el, label, sizeof label), g->bonds[el->ports[0]].id);
        int junction = el->type->causal == BG_CAUSAL_ONE_EFFORT_IN ||
                       el->type->causal == BG_CAUSAL_ONE_FLOW_IN;
        if (junction && el->n_ports == 1) {
            /* it would hold its one bond's flow (0-junction) or effort (1-junction) at 0, which
             * causality reports as a conflict or not at all: a bond forgotten, most likely */
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, el->loc,
                        "%s: a junction with one bond (%s); it joins two or more",
                        bg_element_label(el, label, sizeof label), g->bonds[el->ports[0]].id);
        } else if (el->type->ports == BG_PORTS_ONE && el->n_ports != 1) {
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, el->loc,
                        "%s: needs exactly 1 bond, has %d",
                        bg_element_label(el, label, sizeof label), el->n_ports);
        } else if (el->type->ports == BG_PORTS_THROUGH) {
            if (el->n_ports != 2) {
                bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, el->loc,
                            "%s: needs one bond in and one bond out, has %d bond%s",
                            bg_element_label(el, label, sizeof label), el->n_ports,
                            el->n_ports == 1 ? "" : "s");
                continue;
            }
            const BgBond *first = &g->bonds[el->ports[0]], *second = &g->bonds[el->ports[1]];
            int first_in = first->head == e, second_in = second->head == e;
            if (first_in == second_in) {
                bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, el->loc,
                            "%s: needs one bond in and one bond out; bonds %s and %s both point %s",
                            bg_element_label(el, label, sizeof label), first->id, second->id,
                            first_in ? "into it" : "out of it");
            } else if (!first_in) { /* port 0 is the bond pointing in */
                int swap = el->ports[0];
                el->ports[0] = el->ports[1];
                el->ports[1] = swap;
            }
        }
    }
}

/* A power port names a one-port stand-in (what the port does when nothing is connected); a
 * signal output's value must be a valid expression of the graph. The checked ports are kept
 * in the graph for composition. */
static void check_ports(BgGraph *g)
{
    BgBuild *b = g->build;
    g->ports = b->n_ports ? bg_arena_alloc(g->arena, (size_t)b->n_ports * sizeof *g->ports) : NULL;
    if (b->n_ports && !g->ports) {
        b->nomem = 1;
        return;
    }
    for (int i = 0; i < b->n_ports; i++)
        for (int k = 0; k < i; k++)
            if (b->ports[i].kind == BG_PORT_POWER && b->ports[k].kind == BG_PORT_POWER &&
                strcmp(b->ports[i].text, b->ports[k].text) == 0)
                bg_error_at(
                    g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->ports[i].loc,
                    "port '%s': element '%s' is already the stand-in of port '%s' (line %d)",
                    b->ports[i].name, b->ports[i].text, b->ports[k].name, b->ports[k].loc.line);
    for (int i = 0; i < b->n_ports; i++) {
        const BgPortDecl *decl = &b->ports[i];
        BgPort *port = &g->ports[g->n_ports];
        *port = (BgPort){decl->name, (BgPortKindInternal)decl->kind, -1, -1, -1, 0, EX_NONE,
                         decl->signal, decl->loc};
        char where[300];
        snprintf(where, sizeof where, "port '%s'", decl->name);
        if (decl->kind == BG_PORT_SIGNAL_IN) {
            g->n_ports++;
            continue;
        }
        if (decl->kind == BG_PORT_SIGNAL_OUT) {
            port->value = bg_build_parse(g, decl->text, BG_SCOPE_MODEL, NULL, decl->loc,
                                         (BgWhere){"port", decl->name, NULL});
            if (port->value != EX_NONE) g->n_ports++;
            continue;
        }
        int element = b->compose && b->compose->stand_in
                          ? b->compose->stand_in(g, decl->text, where, decl->loc)
                          : -1;
        if (element == -2) continue; /* reported */
        if (element < 0) element = bg_names_get(g->element_ids, decl->text);
        if (element == BG_POISONED) continue;
        if (element < 0) {
            char near[200];
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, decl->loc,
                        "%s: unknown element '%s'%s", where, decl->text,
                        nearest_element(g, decl->text, near, sizeof near));
            continue;
        }
        const BgElement *el = &g->elements[element];
        if (el->type->ports != BG_PORTS_ONE) {
            char label[160];
            bg_error_at(
                g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, decl->loc,
                "%s: its stand-in %s must be a one-port element (Se, Sf, MSe, MSf, I, C, R)", where,
                bg_element_label(el, label, sizeof label));
            continue;
        }
        port->element = element;
        if (el->n_ports == 1) {
            const BgBond *bond = &g->bonds[el->ports[0]];
            port->bond = el->ports[0];
            port->power_in = bond->tail == element;
            port->inner = port->power_in ? bond->head : bond->tail;
        }
        g->n_ports++;
    }
}

/* ---- Finishing: dependency order ----------------------------------------------------------- */

typedef struct {
    BgGraph *graph;
    BgVarKind kind; /* the variables that count as dependencies */
    int *edges;
    int n_edges, cap_edges;
} Deps;

static void collect_dep(void *user, int var)
{
    Deps *deps = user;
    const BgGraph *g = deps->graph;
    if (var < 0 || var >= g->n_vars || g->vars[var].kind != deps->kind) return;
    if (grow(deps->graph, &deps->edges, &deps->cap_edges, deps->n_edges + 1, sizeof(int)) < 0)
        return;
    deps->edges[deps->n_edges++] = g->vars[var].index;
}

/* The name, the word for messages and the place of item i of what is being ordered. */
typedef struct {
    ExNode value;
    const char *name, *word;
    BgLoc loc;
} DepItem;

static DepItem dep_item(const BgGraph *g, BgVarKind kind, int i)
{
    if (kind == BG_VAR_PARAM)
        return (DepItem){g->params[i].value, g->params[i].name, "parameter", g->params[i].loc};
    const BgSignal *s = &g->signals[i];
    return (DepItem){s->value, s->name, s->is_output ? "output" : "signal", s->loc};
}

/* The CSR lists of what each of the n items uses: edges[offset[i] .. offset[i+1]). 0 or -1. */
static int collect_deps(BgGraph *g, BgVarKind kind, int n, Deps *deps, int *offset)
{
    for (int i = 0; i < n; i++) {
        offset[i] = deps->n_edges;
        ExNode value = dep_item(g, kind, i).value;
        if (value != EX_NONE && ex_visit_vars(g->pool, value, collect_dep, deps) < 0) return -1;
        if (g->build->nomem) return -1;
    }
    offset[n] = deps->n_edges;
    return 0;
}

/* A cycle path[0] -> ... -> path[n-1] -> path[0] (each uses the next): "a -> b -> ... -> a". */
static void report_cycle(BgGraph *g, BgVarKind kind, const int *path, int n)
{
    BgBuf text = {0};
    for (int k = 0; k < n; k++) {
        if (n > MAX_CYCLE_NAMES && k == MAX_CYCLE_NAMES - 2) {
            bg_buf_append(&text, "... -> ");
            k = n - 2;
            continue;
        }
        bg_buf_printf(&text, "%s -> ", dep_item(g, kind, path[k]).name);
    }
    DepItem item = dep_item(g, kind, path[0]);
    bg_buf_append(&text, item.name);
    char *cycle = bg_buf_take(&text);
    if (!cycle) g->build->nomem = 1;
    bg_error_at(g->build->diags, BG_ERR_EXPR, BG_STAGE_LOAD, item.loc,
                "%s '%s': defined in terms of itself (%s)", item.word, item.name,
                cycle ? cycle : "");
    bg_free(cycle);
}

typedef struct {
    BgGraph *graph;
    BgVarKind kind;
    int *order, n_order;
    unsigned char *in_reported_cycle; /* each cycle is reported once */
} DepOrder;

static int append_component(void *user, const int *members, int n, int cycle)
{
    DepOrder *dep_order = user;
    (void)cycle; /* reported at its back edge */
    for (int k = 0; k < n; k++) dep_order->order[dep_order->n_order++] = members[k];
    return 0;
}

static void on_back_edge(void *user, const int *path, int n)
{
    DepOrder *dep_order = user;
    if (dep_order->in_reported_cycle[path[0]]) return;
    for (int k = 0; k < n; k++) dep_order->in_reported_cycle[path[k]] = 1;
    report_cycle(dep_order->graph, dep_order->kind, path, n);
}

/* Orders the n parameters or signals so that each comes after those it uses (bg_dep_components:
 * the file order wherever it is already a valid one), starting at first_visit. Reports every
 * cycle it meets once. Returns the order (caller frees) or NULL. */
static int *dependency_order(BgGraph *g, BgVarKind kind, int n, int first_visit)
{
    Deps deps = {g, kind, NULL, 0, 0};
    int *offset = bg_malloc(((size_t)n + 1) * sizeof(int));
    DepOrder dep_order = {g, kind, bg_malloc(((size_t)n + 1) * sizeof(int)), 0,
                          bg_calloc((size_t)n + 1, 1)};
    int ok = offset && dep_order.order && dep_order.in_reported_cycle &&
             collect_deps(g, kind, n, &deps, offset) == 0;
    if (ok) {
        BgDepGraph graph = {n, offset, deps.edges};
        BgDepVisitor visitor = {&dep_order, NULL, on_back_edge, append_component};
        ok = bg_dep_components(&graph, first_visit, &visitor) == 0;
    }
    if (!ok) {
        g->build->nomem = 1;
        bg_free(dep_order.order);
        dep_order.order = NULL;
    }
    bg_free(deps.edges);
    bg_free(offset);
    bg_free(dep_order.in_reported_cycle);
    return dep_order.order;
}

static void order_params(BgGraph *g)
{
    g->param_order = dependency_order(g, BG_VAR_PARAM, g->n_params, 0);
}

static void order_signals(BgGraph *g)
{
    BgBuild *b = g->build;
    int n = g->n_signals;
    int first = b->n_own_signals > 0 && b->n_own_signals < n ? b->n_own_signals : 0;
    int *order = dependency_order(g, BG_VAR_SIGNAL, n, first);
    BgSignal *sorted = order ? bg_malloc(((size_t)n + 1) * sizeof *sorted) : NULL;
    int *moved_to = order ? bg_malloc(((size_t)n + 1) * sizeof *moved_to) : NULL;
    if (!order || !sorted || !moved_to) {
        b->nomem = 1;
    } else {
        for (int k = 0; k < n; k++) {
            sorted[k] = g->signals[order[k]];
            moved_to[order[k]] = k;
            g->vars[sorted[k].var].index = k;
        }
        for (int i = 0; i < g->n_ports; i++)
            if (g->ports[i].kind == BG_PORT_KIND_SIGNAL_IN && g->ports[i].signal >= 0)
                g->ports[i].signal = moved_to[g->ports[i].signal];
        bg_free(g->signals);
        g->signals = sorted;
        b->cap_signals = n + 1;
        sorted = NULL;
    }
    bg_free(order);
    bg_free(sorted);
    bg_free(moved_to);
}

static void run_checks(BgGraph *g)
{
    BgBuild *b = g->build;
    for (int e = 0; e < g->n_elements; e++) {
        const BgElement *el = &g->elements[e];
        if (!el->type->check || b->element_bad[e]) continue;
        int before = bg_build_errors(b);
        /* a check that fails reports why; one that cannot had no memory to */
        if (el->type->check(g, el, b->diags) != 0 && bg_build_errors(b) == before) b->nomem = 1;
    }
}

/* ---- Finishing ----------------------------------------------------------------------------- */

/* ---- Finishing: duplicates ---------------------------------------------------------------- */

static void note_duplicate(BgGraph *g, int kind, int first, int again)
{
    BgBuild *b = g->build;
    if (grow(g, &b->duplicates, &b->cap_duplicates, b->n_duplicates + 1, sizeof *b->duplicates) < 0)
        return;
    b->duplicates[b->n_duplicates++] = (struct BgDuplicate){kind, first, again};
}

static void element_twice(void *user, int first, int again)
{
    note_duplicate(user, 0, first, again);
}

static void name_twice(void *user, int first, int again)
{
    note_duplicate(user, 1, first, again);
}

static void bond_twice(void *user, int first, int again)
{
    note_duplicate(user, 2, first, again);
}

static BgLoc duplicate_loc(const BgGraph *g, const struct BgDuplicate *d)
{
    if (d->again < 0) return (BgLoc){g->file, 0};
    if (d->kind == 0) return g->elements[d->again].loc;
    if (d->kind == 2) return g->bonds[d->again].loc;
    const BgVar *v = &g->vars[d->again];
    if (v->kind == BG_VAR_PARAM) return g->params[v->index].loc;
    if (v->kind == BG_VAR_STATE) return g->states[v->index].loc;
    if (v->kind == BG_VAR_SIGNAL) return g->signals[v->index].loc;
    return (BgLoc){g->file, 0};
}

static int by_place(const void *a, const void *b)
{
    const struct BgDuplicate *x = a, *y = b;
    if (x->kind != y->kind) return x->kind == 0 ? -1 : y->kind == 0 ? 1 : 0;
    return x->again < y->again ? -1 : x->again > y->again;
}

/* The state of an element refused as a duplicate: its name is not reported again. */
static int state_of_refused(const BgGraph *g, int var, const unsigned char *refused)
{
    if (var < 0 || g->vars[var].kind != BG_VAR_STATE) return 0;
    const BgState *state = &g->states[g->vars[var].index];
    return state->kind == BG_STATE_STORAGE && refused[state->element];
}

/* Sorts the big maps and reports what was declared twice: the later declaration loses, as
 * if it had never been made (an element), or keeps no name (a bond). */
static void freeze_names(BgGraph *g)
{
    BgBuild *b = g->build;
    if (bg_names_freeze(g->element_ids, element_twice, g) < 0 ||
        bg_names_freeze(g->names, name_twice, g) < 0 ||
        bg_names_freeze(g->bond_ids, bond_twice, g) < 0) {
        b->nomem = 1;
        return;
    }
    if (b->n_duplicates == 0) return;
    qsort(b->duplicates, (size_t)b->n_duplicates, sizeof *b->duplicates, by_place);
    unsigned char *refused = bg_calloc((size_t)g->n_elements + 1, 1);
    if (!refused) {
        b->nomem = 1;
        return;
    }
    for (int i = 0; i < b->n_duplicates; i++) {
        const struct BgDuplicate *d = &b->duplicates[i];
        if (d->first == BG_POISONED || d->again < 0) continue; /* reported with the poison */
        BgLoc loc = duplicate_loc(g, d);
        if (d->kind == 0) {
            const BgElement *el = &g->elements[d->again];
            bg_error_at(g->build->diags, BG_ERR_NAME, BG_STAGE_LOAD, loc,
                        "duplicate element id '%s' (first defined at line %d)", el->id,
                        g->elements[d->first].loc.line);
            refused[d->again] = 1;
            b->element_bad[d->again] = 1;
            b->structure_broken = 1;
        } else if (d->kind == 2) {
            bg_error_at(g->build->diags, BG_ERR_NAME, BG_STAGE_LOAD, loc,
                        "duplicate bond id '%s' (first defined at line %d)", g->bonds[d->again].id,
                        g->bonds[d->first].loc.line);
        } else {
            if (state_of_refused(g, d->again, refused)) continue;
            char hint[400] = "", label[256];
            const BgVar *v = &g->vars[d->again];
            if (v->kind == BG_VAR_STATE && g->states[v->index].kind == BG_STATE_STORAGE) {
                const BgElement *el = &g->elements[g->states[v->index].element];
                if (g->states[v->index].name == el->id)
                    snprintf(hint, sizeof hint,
                             "; the state of %s is named after its id unless state=\"...\" is given",
                             element_label(label, sizeof label, el->type, el->id));
            }
            int first_line = var_line(g, d->first);
            bg_error_at(g->build->diags, BG_ERR_NAME, BG_STAGE_LOAD, loc,
                        "duplicate name '%s' (first defined at line %d)%s",
                        bg_var_name(g, d->again), first_line, hint);
        }
    }
    bg_free(refused);
}

BgStatus bg_graph_finish(BgGraph *g)
{
    if (!g) return BG_ERR_USAGE;
    if (g->finished) return g->finished > 0 ? BG_OK : g->causality_status;
    BgBuild *b = g->build;
    /* Instances first: the graph's own expressions may use their names, and their bonds count
     * for the ports. */
    if (!b->nomem && b->compose) b->compose->declare(g);
    if (!b->nomem) freeze_names(g);
    if (!b->nomem && b->compose) b->compose->copy(g);
    if (!b->nomem) resolve_bonds(g);
    if (!b->nomem) parse_all(g);
    if (!b->nomem && !b->structure_broken) build_ports(g);
    if (!b->nomem && !b->structure_broken) check_ports(g);
    if (!b->nomem) order_params(g);
    if (!b->nomem) order_signals(g);
    if (!b->nomem && !b->structure_broken) run_checks(g);
    /* dimensions only of a graph that is whole: a broken one would only echo its errors */
    if (!b->nomem && !b->structure_broken && bg_build_errors(b) == 0) bg_units_check(g, b->diags);
    if (b->nomem)
        bg_error_at(g->build->diags, BG_ERR_NOMEM, BG_STAGE_LOAD, (BgLoc){g->file, 0},
                    "out of memory");
    BgStatus status = bg_build_errors(b) == 0 ? BG_OK : bg_build_error_code(b, 0);
    if (status == BG_OK && b->structure_broken) status = BG_ERR_GRAPH;
    bg_build_free(b);
    g->build = NULL;
    g->finished = status == BG_OK ? 1 : -1;
    if (status != BG_OK) g->causality_status = status; /* remembered for a second call */
    return status;
}
