/* Composition on graphs: instances of finished graphs copied into a parent, joined at their
 * ports.
 *
 * An instance adds every object of its part to the parent through the builder, with the
 * instance's name in front ("board.alpha1"): parameters, states, signals, elements and bonds
 * are declared under their new names, and every expression of the part is copied node by
 * node from the part's pool into the parent's with the part's variables mapped to the new
 * ones; nothing is written out as text and parsed again. A connected power port's stand-in
 * is not copied: its bond and the peer's become one bond between the elements behind them
 * (it keeps the id of the side power flows into, and both ids name it in expressions); a
 * connected signal input takes the peer's output expression. Every copied object keeps the
 * file and line it came from, so later stages still point into the right file.
 *
 * Instances, overrides and connections are recorded as they are added and checked and
 * materialised by bg_graph_finish, so their order in a file does not matter.
 */
#include <string.h>

#include "build.h"

#define MAX_PORT_LIST 512

struct BgInstance {
    const char *name;
    const BgGraph *part; /* NULL: the part failed to load (already reported) */
    const char *source;  /* how messages name the part ("parts/board.xml") */
    BgLoc loc;
    int *peer_instance, *peer_port; /* per port of the part: -1 while unconnected */
    int *connected_line;
    /* filled while materialising */
    int *var_map;     /* part var -> graph var, -1 unmapped */
    int *element_map; /* part element -> graph element, -1 for a removed stand-in */
    int *bond_map;    /* part bond -> graph bond */
    ExNode *memo;     /* part node -> graph node */
};

struct BgOverride {
    int instance;
    const char *name, *value;
    BgLoc loc;
};

struct BgConnection {
    const char *from, *to;
    BgLoc loc;
};

static int grow(BgGraph *g, void *array, int *capacity, int need, size_t size)
{
    if (bg_grow(array, capacity, need, size) == 0) return 0;
    g->build->nomem = 1;
    return -1;
}

static const char *keep(BgGraph *g, const char *text)
{
    char *copy = bg_arena_strdup(g->build->arena, text);
    if (!copy) g->build->nomem = 1;
    return copy;
}

static void release(BgBuild *b)
{
    for (int i = 0; i < b->n_instances; i++) {
        BgInstance *inst = &b->instances[i];
        bg_free(inst->peer_instance);
        bg_free(inst->peer_port);
        bg_free(inst->connected_line);
        bg_free(inst->var_map);
        bg_free(inst->element_map);
        bg_free(inst->bond_map);
        bg_free(inst->memo);
    }
    bg_free(b->instances);
    bg_free(b->overrides);
    bg_free(b->connections);
    bg_names_free(b->instance_names);
}

static const BgComposeOps compose_ops;

/* ---- Recording ----------------------------------------------------------------------------- */

BgStatus bg_compose_add_instance(BgGraph *g, const char *name, const BgGraph *part,
                                 const char *source)
{
    if (!g || !g->build || g->finished) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    b->compose = &compose_ops;
    int before = bg_build_errors(b);
    if (!name || !ex_is_identifier(name, 0)) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                    "instance '%s': not a valid name (letters, digits, _)", name ? name : "");
        return BG_ERR_NAME;
    }
    if (part && part->finished != 1) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                    "instance '%s': its part is not a finished graph", name);
        return BG_ERR_USAGE;
    }
    if (!b->instance_names && !(b->instance_names = bg_names_new())) return b->nomem = 1, BG_ERR_NOMEM;
    const char *copy = keep(g, name);
    if (!copy) return BG_ERR_NOMEM;
    if (bg_names_get(b->instance_names, copy) >= 0) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                    "duplicate instance name '%s'", name);
        return BG_ERR_NAME;
    }
    if (grow(g, &b->instances, &b->cap_instances, b->n_instances + 1, sizeof *b->instances) < 0)
        return BG_ERR_NOMEM;
    BgInstance *inst = &b->instances[b->n_instances];
    memset(inst, 0, sizeof *inst);
    inst->name = copy;
    inst->part = part;
    inst->source = keep(g, source ? source : part ? part->file : "");
    inst->loc = b->place;
    if (bg_names_put(b->instance_names, copy, b->n_instances) < 0) return b->nomem = 1, BG_ERR_NOMEM;
    b->n_instances++;
    if (part && part->n_ports > 0) {
        size_t n = (size_t)part->n_ports;
        inst->peer_instance = bg_malloc(n * sizeof(int));
        inst->peer_port = bg_malloc(n * sizeof(int));
        inst->connected_line = bg_calloc(n, sizeof(int));
        if (!inst->peer_instance || !inst->peer_port || !inst->connected_line) {
            b->nomem = 1;
            return BG_ERR_NOMEM;
        }
        for (size_t k = 0; k < n; k++) inst->peer_instance[k] = inst->peer_port[k] = -1;
    }
    return bg_build_errors(b) > before ? BG_ERR_GRAPH : BG_OK;
}

BgStatus bg_graph_add_instance(BgGraph *g, const char *name, const BgGraph *part)
{
    if (!part) {
        if (g && g->build && !g->finished)
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, g->build->place,
                        "instance '%s': no part given", name ? name : "");
        return BG_ERR_USAGE;
    }
    return bg_compose_add_instance(g, name, part, NULL);
}

BgStatus bg_graph_set_instance_parameter(BgGraph *g, const char *instance, const char *parameter,
                                         const char *value)
{
    if (!g || !g->build || g->finished) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    if (!instance || !parameter || !value) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                    "instance '%s': expected <set name=\"...\" value=\"...\"/>",
                    instance ? instance : "");
        return BG_ERR_SCHEMA;
    }
    int index = b->instance_names ? bg_names_get(b->instance_names, instance) : -1;
    if (index < 0) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                    "set: unknown instance '%s'", instance);
        return BG_ERR_NAME;
    }
    for (int i = 0; i < b->n_overrides; i++)
        if (b->overrides[i].instance == index && strcmp(b->overrides[i].name, parameter) == 0) {
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                        "instance '%s': parameter '%s' is set twice (first at line %d)", instance,
                        parameter, b->overrides[i].loc.line);
            return BG_ERR_NAME;
        }
    const BgInstance *inst = &b->instances[index];
    if (inst->part && bg_names_get(inst->part->names, parameter) < 0) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                    "instance '%s': %s has no parameter '%s'", instance, inst->source, parameter);
        return BG_ERR_NAME;
    }
    if (inst->part) {
        int var = bg_names_get(inst->part->names, parameter);
        if (inst->part->vars[var].kind != BG_VAR_PARAM) {
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                        "instance '%s': '%s' of %s is not a parameter", instance, parameter,
                        inst->source);
            return BG_ERR_NAME;
        }
    }
    if (grow(g, &b->overrides, &b->cap_overrides, b->n_overrides + 1, sizeof *b->overrides) < 0)
        return BG_ERR_NOMEM;
    const char *name_copy = keep(g, parameter), *value_copy = keep(g, value);
    if (!name_copy || !value_copy) return BG_ERR_NOMEM;
    b->overrides[b->n_overrides++] = (BgOverride){index, name_copy, value_copy, b->place};
    return BG_OK;
}

BgStatus bg_graph_connect(BgGraph *g, const char *from, const char *to)
{
    if (!g || !g->build || g->finished) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    b->compose = &compose_ops;
    if (!from || !to) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, b->place,
                    "connect: needs attributes 'from' and 'to'");
        return BG_ERR_SCHEMA;
    }
    if (grow(g, &b->connections, &b->cap_connections, b->n_connections + 1,
             sizeof *b->connections) < 0)
        return BG_ERR_NOMEM;
    const char *from_copy = keep(g, from), *to_copy = keep(g, to);
    if (!from_copy || !to_copy) return BG_ERR_NOMEM;
    b->connections[b->n_connections++] = (BgConnection){from_copy, to_copy, b->place};
    return BG_OK;
}

/* ---- Connections --------------------------------------------------------------------------- */

static int find_port(const BgGraph *part, const char *name)
{
    for (int i = 0; i < part->n_ports; i++)
        if (strcmp(part->ports[i].name, name) == 0) return i;
    return -1;
}

/* Splits "inst.port" into an instance and its port; reports what is wrong. */
static int endpoint(BgGraph *g, const char *text, BgLoc loc, int *instance, int *port)
{
    BgBuild *b = g->build;
    const char *dot = strchr(text, '.');
    if (!dot) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, loc,
                    "connect: '%s' is not of the form instance.port", text);
        return -1;
    }
    char name[256];
    snprintf(name, sizeof name, "%.*s", (int)(dot - text), text);
    *instance = b->instance_names && (size_t)(dot - text) < sizeof name
                    ? bg_names_get(b->instance_names, name)
                    : -1;
    if (*instance < 0) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, loc,
                    "connect: unknown instance '%s' in '%s'", name, text);
        return -1;
    }
    BgInstance *inst = &b->instances[*instance];
    if (!inst->part) return -1; /* its file failed: already reported */
    *port = find_port(inst->part, dot + 1);
    if (*port < 0) {
        char list[MAX_PORT_LIST] = "";
        for (int i = 0; i < inst->part->n_ports; i++) {
            size_t used = strlen(list);
            snprintf(list + used, sizeof list - used, "%s%s", i ? ", " : "",
                     inst->part->ports[i].name);
        }
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, loc,
                    "connect: instance '%s' has no port '%s' (ports: %s)", inst->name, dot + 1,
                    inst->part->n_ports ? list : "none");
        return -1;
    }
    if (inst->connected_line[*port]) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, loc,
                    "connect: port '%s' is already connected (line %d)", text,
                    inst->connected_line[*port]);
        return -1;
    }
    return 0;
}

#define OWN_BOND (-2) /* peer_instance of a port joined by a bond of the composite itself */

/* "inst.port" where a bond end or a port of the composite names an instance's power port.
 * Returns 1 and sets *instance, *port when it does; 0 when text is not prefixed by an
 * instance (an element of the composite, then); -1 after reporting what is wrong: a name
 * inside the instance that is no power port of it (a bond reaches an instance only at a
 * port), or a port already connected. what names the object in messages. */
static int instance_port(BgGraph *g, const char *text, const char *what, BgLoc loc,
                         int *instance, int *port)
{
    BgBuild *b = g->build;
    const char *dot = strchr(text, '.');
    char name[256];
    if (!dot || !b->instance_names || (size_t)(dot - text) >= sizeof name) return 0;
    snprintf(name, sizeof name, "%.*s", (int)(dot - text), text);
    *instance = bg_names_get(b->instance_names, name);
    if (*instance < 0) return 0;
    BgInstance *inst = &b->instances[*instance];
    if (!inst->part) return -1; /* its file failed: already reported */
    *port = find_port(inst->part, dot + 1);
    if (*port < 0 || inst->part->ports[*port].kind != BG_PORT_KIND_POWER) {
        char list[MAX_PORT_LIST] = "";
        for (int i = 0; i < inst->part->n_ports; i++) {
            if (inst->part->ports[i].kind != BG_PORT_KIND_POWER) continue;
            size_t used = strlen(list);
            snprintf(list + used, sizeof list - used, "%s%s", used ? ", " : "",
                     inst->part->ports[i].name);
        }
        bg_error_at(b->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, loc,
                    "%s: '%s' is inside instance '%s', which has no power port '%s' (power "
                    "ports: %s); a bond reaches an instance only at a port",
                    what, text, inst->name, dot + 1, list[0] ? list : "none");
        return -1;
    }
    if (inst->connected_line[*port]) {
        bg_error_at(b->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, loc,
                    "%s: port '%s' is already connected (line %d)", what, text,
                    inst->connected_line[*port]);
        return -1;
    }
    if (inst->part->ports[*port].bond < 0) {
        bg_error_at(b->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, loc,
                    "%s: power port '%s' has no bond", what, text);
        return -1;
    }
    return 1;
}

/* A bond of the composite with an end at an instance's power port ("mass.drive"): the
 * port's stand-in goes, and the bond takes the place of the port's own bond, from or to the
 * element behind it. Its direction must be the port's: into a port that takes power in. */
static void attach_bonds(BgGraph *g)
{
    BgBuild *b = g->build;
    for (int i = 0; i < b->n_pending_ends && !b->nomem; i++) {
        BgPendingEnd *end = &b->pending_ends[i];
        if (!end->name || !strchr(end->name, '.')) continue;
        const BgBond *bond = &g->bonds[end->bond];
        char what[300];
        snprintf(what, sizeof what, "bond '%s'", bond->id);
        int instance, port;
        int found = instance_port(g, end->name, what, bond->loc, &instance, &port);
        if (found == 0) continue;
        if (found < 0) {
            end->name = NULL;
            b->structure_broken = 1;
            continue;
        }
        BgInstance *inst = &b->instances[instance];
        int power_in = inst->part->ports[port].power_in, into_port = end->end == 1;
        if (power_in != into_port) {
            bg_error_at(b->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, bond->loc,
                        "%s: power port '%s' %s, so the bond must be drawn %s it", what,
                        end->name, power_in ? "takes power in" : "gives power out",
                        power_in ? "to" : "from");
            end->name = NULL;
            b->structure_broken = 1;
            continue;
        }
        inst->connected_line[port] = bond->loc.line > 0 ? bond->loc.line : -1;
        inst->peer_instance[port] = OWN_BOND;
        inst->peer_port[port] = i; /* the pending end, which bond_instance sets */
        end->name = NULL;
    }
}

static const char *kind_word(BgPortKindInternal kind)
{
    return kind == BG_PORT_KIND_POWER        ? "a power port"
           : kind == BG_PORT_KIND_SIGNAL_OUT ? "a signal output"
                                             : "a signal input";
}

static void connect_ports(BgGraph *g, const BgConnection *c)
{
    BgBuild *b = g->build;
    int ia, ib, pa, pb;
    if (endpoint(g, c->from, c->loc, &ia, &pa) < 0 || endpoint(g, c->to, c->loc, &ib, &pb) < 0)
        return;
    BgInstance *inst_a = &b->instances[ia], *inst_b = &b->instances[ib];
    const BgPort *a = &inst_a->part->ports[pa], *p_b = &inst_b->part->ports[pb];
    if (ia == ib && pa == pb) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, c->loc,
                    "connect: '%s' is connected to itself", c->from);
        return;
    }
    if ((a->kind == BG_PORT_KIND_POWER) != (p_b->kind == BG_PORT_KIND_POWER)) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, c->loc,
                    "connect: '%s' is %s and '%s' is %s; a power port connects only to a "
                    "power port",
                    c->from, kind_word(a->kind), c->to, kind_word(p_b->kind));
        return;
    }
    if (a->kind == BG_PORT_KIND_POWER) {
        if (a->bond < 0 || p_b->bond < 0) {
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, c->loc,
                        "connect: power port '%s' has no bond", a->bond >= 0 ? c->to : c->from);
            return;
        }
        if (a->power_in == p_b->power_in) {
            bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, c->loc,
                        "connect: power ports '%s' and '%s' both %s; one must give power out "
                        "and the other take it in",
                        c->from, c->to, a->power_in ? "take power in" : "give power out");
            return;
        }
    } else if (a->kind == p_b->kind) {
        bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, c->loc,
                    "connect: '%s' and '%s' are both %ss", c->from, c->to,
                    a->kind == BG_PORT_KIND_SIGNAL_OUT ? "signal output" : "signal input");
        return;
    }
    inst_a->connected_line[pa] = inst_b->connected_line[pb] = c->loc.line > 0 ? c->loc.line : -1;
    inst_a->peer_instance[pa] = ib;
    inst_a->peer_port[pa] = pb;
    inst_b->peer_instance[pb] = ia;
    inst_b->peer_port[pb] = pa;
}

/* ---- Materialising ------------------------------------------------------------------------- */

static char *scoped_name(BgGraph *g, const char *prefix, const char *name)
{
    size_t n = strlen(prefix), m = strlen(name);
    char *text = bg_arena_alloc(g->arena, n + m + 2);
    if (!text) {
        g->build->nomem = 1;
        return NULL;
    }
    memcpy(text, prefix, n);
    text[n] = '.';
    memcpy(text + n + 1, name, m + 1);
    return text;
}

static BgLoc moved(BgGraph *g, BgLoc loc)
{
    return (BgLoc){bg_build_file(g, loc.file), loc.line};
}

/* The connected power port whose stand-in is element e of the part, or -1. */
static int stand_in_port(const BgInstance *inst, int e)
{
    const BgGraph *part = inst->part;
    for (int k = 0; k < part->n_ports; k++)
        if (part->ports[k].kind == BG_PORT_KIND_POWER && inst->connected_line[k] &&
            part->ports[k].element == e)
            return k;
    return -1;
}

static void put_name(BgGraph *g, const char *name, int var)
{
    if (var >= 0 && bg_names_put(g->names, name, var) < 0) g->build->nomem = 1;
}

/* Pass 1: parameters, signals, integrals, elements (and their states) under new names. */
static void declare_instance(BgGraph *g, BgInstance *inst)
{
    const BgGraph *part = inst->part;
    inst->var_map = bg_malloc(((size_t)part->n_vars + 1) * sizeof(int));
    inst->element_map = bg_malloc(((size_t)part->n_elements + 1) * sizeof(int));
    inst->bond_map = bg_malloc(((size_t)part->n_bonds + 1) * sizeof(int));
    if (!inst->var_map || !inst->element_map || !inst->bond_map) {
        g->build->nomem = 1;
        return;
    }
    for (int v = 0; v < part->n_vars; v++) inst->var_map[v] = -1;
    for (int i = 0; i < part->n_bonds; i++) inst->bond_map[i] = -1;
    for (int i = 0; i < part->n_params; i++) {
        const BgParam *param = &part->params[i];
        char *name = scoped_name(g, inst->name, param->name);
        if (!name) return;
        int var = bg_build_add_param(g, name, NULL, param->unit, moved(g, param->loc));
        if (var < 0) return;
        put_name(g, g->params[g->n_params - 1].name, var);
        inst->var_map[param->var] = var;
    }
    for (int i = 0; i < part->n_signals; i++) {
        const BgSignal *signal = &part->signals[i];
        char *name = scoped_name(g, inst->name, signal->name);
        if (!name) return;
        int var = bg_build_add_signal(g, name, NULL, moved(g, signal->loc), signal->is_output);
        if (var < 0) return;
        put_name(g, g->signals[g->n_signals - 1].name, var);
        inst->var_map[signal->var] = var;
    }
    for (int e = 0; e < part->n_elements; e++) {
        const BgElement *el = &part->elements[e];
        inst->element_map[e] = -1;
        if (stand_in_port(inst, e) >= 0) continue;
        char *id = scoped_name(g, inst->name, el->id);
        if (!id) return;
        int index = bg_build_new_element(g, el->type, id, moved(g, el->loc));
        if (index < 0) return;
        inst->element_map[e] = index;
        BgElement *copy = &g->elements[index];
        copy->label = el->label ? bg_build_keep(g, el->label) : NULL;
        copy->field_port = el->field_port;
        copy->field_follower = el->field_follower;
        for (int k = 0; k < el->type->n_attrs; k++)
            if (el->attr_text[k]) copy->attr_text[k] = bg_build_keep(g, el->attr_text[k]);
    }
    /* states in the part's order: storage and integrals interleaved as in its file */
    for (int i = 0; i < part->n_states; i++) {
        const BgState *state = &part->states[i];
        int element = state->kind == BG_STATE_STORAGE ? inst->element_map[state->element] : -1;
        if (state->kind == BG_STATE_STORAGE && element < 0) continue; /* a removed stand-in's */
        char *name = scoped_name(g, inst->name, state->name);
        if (!name) return;
        int index = bg_build_add_state(g, name, state->kind, element, moved(g, state->loc));
        if (index < 0) return;
        if (element >= 0) g->elements[element].state = index;
        put_name(g, g->states[index].name, g->states[index].var);
        inst->var_map[state->var] = g->states[index].var;
    }
}

/* Pass 2: bonds. A fused bond is made by the side power flows into. */
static void bond_instance(BgGraph *g, BgInstance *inst)
{
    BgBuild *b = g->build;
    const BgGraph *part = inst->part;
    for (int i = 0; i < part->n_bonds && !b->nomem; i++) {
        const BgBond *bond = &part->bonds[i];
        int port = -1;
        for (int k = 0; k < part->n_ports && port < 0; k++)
            if (part->ports[k].kind == BG_PORT_KIND_POWER && inst->connected_line[k] &&
                part->ports[k].bond == i)
                port = k;
        char *id = scoped_name(g, inst->name, bond->id);
        if (!id) return;
        if (port < 0) {
            inst->bond_map[i] = bg_build_new_bond(g, id, inst->element_map[bond->tail],
                                                  inst->element_map[bond->head], moved(g, bond->loc));
            continue;
        }
        const BgPort *in = &part->ports[port];
        if (inst->peer_instance[port] == OWN_BOND) { /* the composite's bond takes its place */
            const BgPendingEnd *end = &b->pending_ends[inst->peer_port[port]];
            BgBond *own = &g->bonds[end->bond];
            if (end->end == 0) own->tail = inst->element_map[in->inner];
            else own->head = inst->element_map[in->inner];
            inst->bond_map[i] = end->bond;
            continue;
        }
        if (!in->power_in) continue; /* made by the peer */
        BgInstance *peer = &b->instances[inst->peer_instance[port]];
        const BgPort *out = &peer->part->ports[inst->peer_port[port]];
        int fused = bg_build_new_bond(g, id, peer->element_map[out->inner],
                                      inst->element_map[in->inner], moved(g, bond->loc));
        if (fused < 0) return;
        /* the other side's expressions reach the fused bond through its variable map */
        inst->bond_map[i] = fused;
        peer->bond_map[out->bond] = fused;
    }
}

/* Pass 3: the rest of the variable map. */
static void map_vars(BgGraph *g, BgInstance *inst)
{
    const BgGraph *part = inst->part;
    for (int v = 0; v < part->n_vars; v++) {
        const BgVar *var = &part->vars[v];
        switch (var->kind) {
        case BG_VAR_TIME: inst->var_map[v] = g->var_time; break;
        case BG_VAR_PORT_EFFORT: inst->var_map[v] = g->var_port_effort; break;
        case BG_VAR_PORT_FLOW: inst->var_map[v] = g->var_port_flow; break;
        case BG_VAR_EFFORT:
        case BG_VAR_FLOW: {
            int bond = inst->bond_map[var->index];
            if (bond >= 0)
                inst->var_map[v] = var->kind == BG_VAR_EFFORT ? g->bonds[bond].effort_var
                                                              : bg_bond_flow_var(&g->bonds[bond]);
            break;
        }
        default: break;
        }
    }
}

/* Copies node of the part's pool into the graph's, variables mapped. Iterative: expressions
 * can be deep. Returns EX_NONE on failure (reported, or out of memory). */
static ExNode copy_expr(BgGraph *g, BgInstance *inst, ExNode root, BgLoc loc, const char *what)
{
    const ExPool *src = inst->part->pool;
    if (root == EX_NONE) return EX_NONE;
    if (!inst->memo) {
        size_t n = ex_pool_size(src);
        inst->memo = bg_malloc((n + 1) * sizeof(ExNode));
        if (!inst->memo) {
            g->build->nomem = 1;
            return EX_NONE;
        }
        for (size_t i = 0; i < n; i++) inst->memo[i] = EX_NONE;
    }
    if (inst->memo[root] != EX_NONE) return inst->memo[root];
    ExNode *stack = NULL;
    int top = 0, cap = 0;
    ExNode result = EX_NONE;
    if (grow(g, &stack, &cap, 1, sizeof *stack) < 0) return EX_NONE;
    stack[top++] = root;
    while (top > 0) {
        ExNode node = stack[top - 1];
        if (inst->memo[node] != EX_NONE) {
            top--;
            continue;
        }
        ExNodeData data_copy;
        const ExNodeData *data = ex_node(src, node, &data_copy);
        ExNode made = EX_NONE;
        if (data->op == EX_CONST) {
            made = ex_const(g->pool, data->value);
        } else if (data->op == EX_VAR) {
            int var = data->var >= 0 && data->var < inst->part->n_vars ? inst->var_map[data->var] : -1;
            if (var < 0) {
                bg_error_at(g->build->diags, BG_ERR_GRAPH, BG_STAGE_LOAD, loc,
                            "instance '%s': %s uses '%s', which the connections remove", inst->name,
                            what, bg_var_name(inst->part, data->var));
                goto done;
            }
            made = ex_var(g->pool, var);
        } else {
            int pending = 0;
            ExNode operands[2] = {data->a, data->b};
            for (int k = 0; k < 2; k++)
                if (operands[k] != EX_NONE && inst->memo[operands[k]] == EX_NONE) {
                    if (grow(g, &stack, &cap, top + 1, sizeof *stack) < 0) goto done;
                    stack[top++] = operands[k];
                    pending = 1;
                }
            if (pending) continue;
            made = ex_op_arity((ExOp)data->op) == 1
                       ? ex_unary(g->pool, (ExOp)data->op, inst->memo[data->a])
                       : ex_binary(g->pool, (ExOp)data->op, inst->memo[data->a], inst->memo[data->b]);
        }
        if (made == EX_NONE) {
            g->build->nomem = 1;
            goto done;
        }
        inst->memo[node] = made;
        top--;
    }
    result = inst->memo[root];
done:
    bg_free(stack);
    return result;
}

static const BgOverride *find_override(const BgBuild *b, int instance, const char *name)
{
    for (int i = 0; i < b->n_overrides; i++)
        if (b->overrides[i].instance == instance && strcmp(b->overrides[i].name, name) == 0)
            return &b->overrides[i];
    return NULL;
}

/* Pass 4: every expression. first_param etc. are where pass 1 put this instance's objects. */
static void copy_instance(BgGraph *g, int index)
{
    BgBuild *b = g->build;
    BgInstance *inst = &b->instances[index];
    const BgGraph *part = inst->part;
    char where[300];
    for (int i = 0; i < part->n_params && !b->nomem; i++) {
        const BgParam *param = &part->params[i];
        BgParam *copy = &g->params[g->vars[inst->var_map[param->var]].index];
        const BgOverride *given = find_override(b, index, param->name);
        if (given) {
            /* an expression of the composite's own names, reported at the <set> */
            copy->value = bg_build_parse(g, given->value, BG_SCOPE_PARAMS, NULL, given->loc,
                                         (BgWhere){"set", param->name, NULL});
            copy->loc = given->loc; /* what is said about its value is said at the <set> */
            continue;
        }
        snprintf(where, sizeof where, "parameter '%s'", copy->name);
        copy->value = copy_expr(g, inst, param->value, copy->loc, where);
    }
    for (int i = 0; i < part->n_signals && !b->nomem; i++) {
        const BgSignal *signal = &part->signals[i];
        BgSignal *copy = &g->signals[g->vars[inst->var_map[signal->var]].index];
        snprintf(where, sizeof where, "signal '%s'", copy->name);
        int port = -1;
        for (int k = 0; k < part->n_ports && port < 0; k++)
            if (part->ports[k].kind == BG_PORT_KIND_SIGNAL_IN && part->ports[k].signal == i &&
                inst->connected_line[k])
                port = k;
        if (port < 0) {
            copy->value = copy_expr(g, inst, signal->value, copy->loc, where);
            continue;
        }
        BgInstance *peer = &b->instances[inst->peer_instance[port]];
        const BgPort *out = &peer->part->ports[inst->peer_port[port]];
        copy->value = copy_expr(g, peer, out->value, copy->loc, where);
    }
    for (int s = 0; s < part->n_states && !b->nomem; s++) {
        const BgState *state = &part->states[s];
        int var = inst->var_map[state->var];
        if (var < 0) continue; /* a removed stand-in's */
        BgState *copy = &g->states[g->vars[var].index];
        snprintf(where, sizeof where, "state '%s'", copy->name);
        if (state->rate != EX_NONE) copy->rate = copy_expr(g, inst, state->rate, copy->loc, where);
        copy->init = copy_expr(g, inst, state->init, copy->loc, where);
    }
    for (int e = 0; e < part->n_elements && !b->nomem; e++) {
        const BgElement *el = &part->elements[e];
        if (inst->element_map[e] < 0) continue;
        BgElement *copy = &g->elements[inst->element_map[e]];
        char label[256];
        bg_element_label(copy, label, sizeof label);
        for (int k = 0; k < el->type->n_attrs; k++)
            if (el->attr[k] != EX_NONE) copy->attr[k] = copy_expr(g, inst, el->attr[k], copy->loc, label);
    }
}

static void declare(BgGraph *g)
{
    BgBuild *b = g->build;
    if (b->n_instances == 0 && b->n_overrides == 0 && b->n_connections == 0) return;
    for (int i = 0; i < b->n_connections && !b->nomem; i++) connect_ports(g, &b->connections[i]);
    attach_bonds(g);
    if (bg_build_errors(b) > 0 || b->nomem) return;
    for (int i = 0; i < b->n_instances; i++)
        if (!b->instances[i].part) return; /* reported when it failed */
    int scoped = b->scoped;
    b->scoped = 1;
    b->n_own_signals = g->n_signals;
    for (int i = 0; i < b->n_instances && !b->nomem; i++) declare_instance(g, &b->instances[i]);
    for (int i = 0; i < b->n_instances && !b->nomem; i++) bond_instance(g, &b->instances[i]);
    for (int i = 0; i < b->n_instances && !b->nomem; i++) map_vars(g, &b->instances[i]);
    b->scoped = scoped;
    b->instances_declared = !b->nomem;
}

static void copy(BgGraph *g)
{
    BgBuild *b = g->build;
    if (!b->instances_declared) return;
    for (int i = 0; i < b->n_instances && !b->nomem; i++) copy_instance(g, i);
}

static int stand_in(BgGraph *g, const char *text, const char *what, BgLoc loc)
{
    BgBuild *b = g->build;
    int instance, port;
    int found = instance_port(g, text, what, loc, &instance, &port);
    if (found <= 0) return found < 0 ? -2 : -1;
    BgInstance *inst = &b->instances[instance];
    if (!inst->element_map) return -2; /* not materialised: an earlier error says why */
    /* the port is the composite's now: connecting it inside as well would be a second use */
    inst->connected_line[port] = loc.line > 0 ? loc.line : -1;
    return inst->element_map[inst->part->ports[port].element];
}

static const BgComposeOps compose_ops = {declare, copy, release, stand_in};
