/* What several element types share: the attribute checks, the source laws (Se/MSe, Sf/MSf
 * differ only in what their value may depend on), the storage energy (I and C), the two-port
 * laws (TF/MTF, GY/MGY differ only in what their modulus may depend on) and the junction laws.
 * Conventions in docs/format.md. */
#include "elements.h"

int bg_elem_exactly_one(const BgGraph *graph, const BgElement *element, int first, int second,
                        BgDiags *diags)
{
    (void)graph;
    int has_first = element->attr_text[first] != NULL;
    int has_second = element->attr_text[second] != NULL;
    if (has_first != has_second) return 0;
    const char *a = element->type->attrs[first].name, *b = element->type->attrs[second].name;
    if (has_first)
        return bg_element_error(diags, BG_ERR_SCHEMA, BG_STAGE_LOAD, element,
                                "give either '%s' or '%s', not both", a, b);
    return bg_element_error(diags, BG_ERR_SCHEMA, BG_STAGE_LOAD, element,
                            "needs attribute '%s' or '%s'", a, b);
}

int bg_elem_required(const BgGraph *graph, const BgElement *element, int slot, BgDiags *diags)
{
    (void)graph;
    if (element->attr_text[slot]) return 0;
    return bg_element_error(diags, BG_ERR_SCHEMA, BG_STAGE_LOAD, element, "missing attribute '%s'",
                            element->type->attrs[slot].name);
}

int bg_source_check(const BgGraph *graph, const BgElement *element, BgDiags *diags)
{
    return bg_elem_required(graph, element, BG_SOURCE_VALUE, diags);
}

int bg_twoport_check(const BgGraph *graph, const BgElement *element, BgDiags *diags)
{
    return bg_elem_required(graph, element, BG_TWOPORT_MODULUS, diags);
}

typedef struct {
    const BgGraph *graph;
    const BgElement *element;
    int other; /* the first storage element whose state the energy reads, or -1 */
} StateReader;

static void read_state(void *user, int var)
{
    StateReader *reader = user;
    const BgGraph *graph = reader->graph;
    if (reader->other >= 0 || graph->vars[var].kind != BG_VAR_STATE) return;
    const BgState *state = &graph->states[graph->vars[var].index];
    if (state->kind != BG_STATE_STORAGE || state->element < 0) return;
    const BgElement *owner = &graph->elements[state->element];
    if (owner == reader->element) return;
    /* the ports of one field share one energy: each reads the others' states */
    if (owner->field_port && reader->element->field_port &&
        owner->attr[BG_STORE_ENERGY] == reader->element->attr[BG_STORE_ENERGY])
        return;
    reader->other = state->element;
}

int bg_storage_check(const BgGraph *graph, const BgElement *element, BgDiags *diags)
{
    if (bg_elem_exactly_one(graph, element, BG_STORE_LINEAR, BG_STORE_ENERGY, diags) < 0)
        return -1;
    /* An energy that reads another storage element's state would make that state a mere
     * modulation: the other port's effort would miss dH/dx_other, and energy would not be
     * conserved. That is a field. */
    StateReader reader = {graph, element, -1};
    if (element->attr[BG_STORE_ENERGY] == EX_NONE ||
        ex_visit_vars(graph->pool, element->attr[BG_STORE_ENERGY], read_state, &reader) < 0 ||
        reader.other < 0)
        return 0;
    char label[160];
    const BgElement *other = &graph->elements[reader.other];
    return bg_element_error(diags, BG_ERR_GRAPH, BG_STAGE_LOAD, element,
                            "its energy reads the state '%s' of %s (line %d): a storage law "
                            "reads only its own state; write the two as one <field>",
                            graph->states[other->state].name,
                            bg_element_label(other, label, sizeof label), other->loc.line);
}

/* Sources are written for power flowing out of them (docs/format.md). */
int bg_source_effort_equations(BgEqCtx *ctx, const BgElement *element)
{
    return bg_eq_set_effort(ctx, element, 0, bg_eq_source_value(ctx, element));
}

int bg_source_flow_equations(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    ExNode value = bg_eq_source_value(ctx, element);
    if (bg_eq_sign(ctx, element, 0) > 0) value = ex_neg(pool, value);
    return bg_eq_set_flow(ctx, element, 0, value);
}

/* H(x) from the energy attribute, or x^2/(2*parameter) for the linear law. */
ExNode bg_storage_energy(BgEqCtx *ctx, const BgElement *element)
{
    if (element->attr[BG_STORE_ENERGY] != EX_NONE) return element->attr[BG_STORE_ENERGY];
    ExPool *pool = bg_eq_pool(ctx);
    ExNode state = bg_eq_state(ctx, element);
    ExNode square = ex_binary(pool, EX_POW, state, ex_const(pool, 2));
    return ex_div(pool, square, ex_mul(pool, ex_const(pool, 2), element->attr[BG_STORE_LINEAR]));
}

/* dH/dx: x/parameter for the linear law, written directly (differentiating x^2/(2*parameter)
 * gives the same node for a parameter, after four intermediate ones per element that stay in
 * the pool: eight of a chain stage's nineteen), else the energy differentiated. */
ExNode bg_storage_gradient(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    ExNode coenergy = bg_eq_coenergy(ctx, element);
    if (coenergy != EX_NONE) return coenergy;
    if (element->attr[BG_STORE_ENERGY] == EX_NONE)
        return ex_div(pool, bg_eq_state(ctx, element), element->attr[BG_STORE_LINEAR]);
    return ex_diff(pool, element->attr[BG_STORE_ENERGY],
                   bg_eq_graph(ctx)->states[element->state].var);
}

/* Port 0 points in, port 1 out; e1 = n*e2, f2 = n*f1. */
int bg_transformer_equations(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    ExNode n = element->attr[BG_TWOPORT_MODULUS];
    int status;
    if (bg_eq_effort_in(ctx, element, 1)) {
        ExNode e1 = ex_mul(pool, n, bg_eq_effort(ctx, element, 1));
        ExNode f2 = ex_mul(pool, n, bg_eq_flow(ctx, element, 0));
        status = bg_eq_set_effort(ctx, element, 0, e1);
        if (bg_eq_set_flow(ctx, element, 1, f2) < 0) status = -1;
        return status;
    }
    ExNode e2 = ex_div(pool, bg_eq_effort(ctx, element, 0), n);
    ExNode f1 = ex_div(pool, bg_eq_flow(ctx, element, 1), n);
    status = bg_eq_set_effort(ctx, element, 1, e2);
    if (bg_eq_set_flow(ctx, element, 0, f1) < 0) status = -1;
    return status;
}

/* e1 = r*f2, e2 = r*f1. */
int bg_gyrator_equations(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    ExNode r = element->attr[BG_TWOPORT_MODULUS];
    int status;
    if (bg_eq_effort_in(ctx, element, 0)) {
        ExNode f2 = ex_div(pool, bg_eq_effort(ctx, element, 0), r);
        ExNode f1 = ex_div(pool, bg_eq_effort(ctx, element, 1), r);
        status = bg_eq_set_flow(ctx, element, 1, f2);
        if (bg_eq_set_flow(ctx, element, 0, f1) < 0) status = -1;
        return status;
    }
    ExNode e1 = ex_mul(pool, r, bg_eq_flow(ctx, element, 1));
    ExNode e2 = ex_mul(pool, r, bg_eq_flow(ctx, element, 0));
    status = bg_eq_set_effort(ctx, element, 0, e1);
    if (bg_eq_set_effort(ctx, element, 1, e2) < 0) status = -1;
    return status;
}

/* Junctions. The strong bond brings in the common variable (the effort of a 0-junction, the
 * flow of a 1-junction); every other bond gets it, and the strong bond's other variable closes
 * the balance: x_k = -s_k * sum_{j != k} s_j x_j, with s = +1 for bonds pointing in. Both are
 * sums of bond variables, which equations keeps as lists: a junction makes no nodes. */

/* The variable of port's bond that all the junction's bonds share. */
static int common_var(const BgEqCtx *ctx, const BgElement *element, int port, int common_is_effort)
{
    return common_is_effort ? bg_eq_effort_var(ctx, element, port)
                            : bg_eq_flow_var(ctx, element, port);
}

/* The other variable of port's bond: the one the junction's balance sums. */
static int balance_var(const BgEqCtx *ctx, const BgElement *element, int port, int common_is_effort)
{
    return common_is_effort ? bg_eq_flow_var(ctx, element, port)
                            : bg_eq_effort_var(ctx, element, port);
}

int bg_junction_equations(BgEqCtx *ctx, const BgElement *element, int common_is_effort)
{
    int strong = -1;
    for (int port = 0; port < element->n_ports && strong < 0; port++)
        if (bg_eq_effort_in(ctx, element, port) == common_is_effort) strong = port;
    if (strong < 0)
        return bg_element_error(bg_eq_diags(ctx), BG_ERR_CAUSALITY, BG_STAGE_EQUATIONS, element,
                                "no bond brings in its %s", common_is_effort ? "effort" : "flow");
    BgEqTerm *terms = bg_calloc((size_t)element->n_ports, sizeof *terms);
    if (!terms)
        return bg_element_error(bg_eq_diags(ctx), BG_ERR_NOMEM, BG_STAGE_EQUATIONS, element,
                                "out of memory");
    int n_terms = 0, status = 0;
    int strong_sign = bg_eq_sign(ctx, element, strong);
    const BgEqTerm common = {common_var(ctx, element, strong, common_is_effort), 0};
    for (int port = 0; port < element->n_ports; port++) {
        if (port == strong) continue;
        int shared = common_var(ctx, element, port, common_is_effort);
        if (bg_eq_set_sum(ctx, element, shared, &common, 1) < 0) status = -1;
        terms[n_terms++] = (BgEqTerm){balance_var(ctx, element, port, common_is_effort),
                                      bg_eq_sign(ctx, element, port) == strong_sign};
    }
    int balancing = balance_var(ctx, element, strong, common_is_effort);
    if (bg_eq_set_sum(ctx, element, balancing, terms, n_terms) < 0) status = -1;
    bg_free(terms);
    return status;
}
