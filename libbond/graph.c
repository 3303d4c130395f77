/* The graph as the stages read it: the read-only accessors of bond.h, and how diagnostics and
 * printed expressions name its variables and elements. (build.c makes and frees graphs.) */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "internal.h"

int bg_graph_n_elements(const BgGraph *graph)
{
    return graph ? graph->n_elements : 0;
}

static int valid_element(const BgGraph *graph, int i)
{
    return graph && i >= 0 && i < graph->n_elements;
}

static int valid_bond(const BgGraph *graph, int i)
{
    return graph && i >= 0 && i < graph->n_bonds;
}

const char *bg_graph_element_id(const BgGraph *graph, int i)
{
    return valid_element(graph, i) ? graph->elements[i].id : NULL;
}

const char *bg_graph_element_type(const BgGraph *graph, int i)
{
    return valid_element(graph, i) ? graph->elements[i].type->symbol : NULL;
}

int bg_graph_n_bonds(const BgGraph *graph)
{
    return graph ? graph->n_bonds : 0;
}

const char *bg_graph_bond_id(const BgGraph *graph, int i)
{
    return valid_bond(graph, i) ? graph->bonds[i].id : NULL;
}

int bg_graph_bond_tail(const BgGraph *graph, int i)
{
    return valid_bond(graph, i) ? graph->bonds[i].tail : -1;
}

int bg_graph_bond_head(const BgGraph *graph, int i)
{
    return valid_bond(graph, i) ? graph->bonds[i].head : -1;
}

int bg_graph_find_bond(const BgGraph *graph, const char *id)
{
    if (!graph || !id) return -1;
    int index = bg_names_get(graph->bond_ids, id);
    return index >= 0 ? index : -1;
}

int bg_graph_find_element(const BgGraph *graph, const char *id)
{
    if (!graph || !id) return -1;
    int index = bg_names_get(graph->element_ids, id);
    return index >= 0 ? index : -1;
}

const char *bg_graph_element_state(const BgGraph *graph, int i)
{
    if (!valid_element(graph, i)) return NULL;
    int state = graph->elements[i].state;
    return state >= 0 && state < graph->n_states ? graph->states[state].name : NULL;
}

int bg_graph_n_params(const BgGraph *graph)
{
    return graph ? graph->n_params : 0;
}

const char *bg_graph_param_name(const BgGraph *graph, int i)
{
    return graph && i >= 0 && i < graph->n_params ? graph->params[i].name : NULL;
}

const char *bg_graph_param_unit(const BgGraph *graph, int i)
{
    return graph && i >= 0 && i < graph->n_params ? graph->params[i].unit : NULL;
}

BgStroke bg_graph_bond_stroke(const BgGraph *graph, int bond)
{
    return valid_bond(graph, bond) ? (BgStroke)graph->bonds[bond].stroke : BG_STROKE_NONE;
}

int bg_graph_element_derivative(const BgGraph *graph, int element)
{
    return valid_element(graph, element) && graph->elements[element].state >= 0 &&
           graph->elements[element].derivative;
}

/* "effort(b1)" and "flow(b1)" are made when asked for, not stored: a graph of 10^6 stages
 * would otherwise keep 10^7 such strings that only printing reads. Each thread has a ring of
 * buffers, so a caller may hold the last NAME_RING names at once (printing holds one). */
#define NAME_RING 16
static _Thread_local char name_ring[NAME_RING][288];
static _Thread_local unsigned name_next;

static const char *bond_var_name(const BgBond *bond, int flow)
{
    char *name = name_ring[name_next++ % NAME_RING];
    snprintf(name, sizeof name_ring[0], "%s(%.270s)", flow ? "flow" : "effort", bond->id);
    return name;
}

/* "d(x)/dt", the name of IDA's y' of a state, likewise made when asked for. */
const char *bg_state_rate_name(const BgState *state)
{
    char *name = name_ring[name_next++ % NAME_RING];
    snprintf(name, sizeof name_ring[0], "d(%.270s)/dt", state->name);
    return name;
}

const char *bg_var_name(const BgGraph *graph, int var)
{
    if (!graph || var < 0 || var >= graph->n_vars) return "?";
    const BgVar *v = &graph->vars[var];
    switch (v->kind) {
    case BG_VAR_TIME: return "t";
    case BG_VAR_PARAM: return graph->params[v->index].name;
    case BG_VAR_STATE: return graph->states[v->index].name;
    case BG_VAR_SIGNAL: return graph->signals[v->index].name;
    case BG_VAR_EFFORT: return bond_var_name(&graph->bonds[v->index], 0);
    case BG_VAR_FLOW: return bond_var_name(&graph->bonds[v->index], 1);
    case BG_VAR_PORT_EFFORT: return "e";
    case BG_VAR_PORT_FLOW: return "f";
    }
    return "?";
}

const char *bg_var_name_fn(void *graph, int var)
{
    return bg_var_name(graph, var);
}

const char *bg_type_label(const BgElementType *type)
{
    if (bg_same(type->xml_name, "zero")) return "0-junction";
    if (bg_same(type->xml_name, "one")) return "1-junction";
    return type->symbol;
}

const char *bg_element_label(const BgElement *element, char *buf, size_t size)
{
    if (!buf || size == 0) return "";
    const char *kind = element && element->type ? bg_type_label(element->type) : "element";
    snprintf(buf, size, "%s '%s'", kind, element && element->id ? element->id : "?");
    return buf;
}

int bg_element_error(BgDiags *diags, BgStatus code, const char *stage, const BgElement *element,
                     const char *fmt, ...)
{
    char label[160], text[768];
    va_list args;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    bg_diag_add(diags, BG_ERROR, code, element->loc.file, element->loc.line, stage, "%s: %s",
                bg_element_label(element, label, sizeof label), text);
    return -1;
}
