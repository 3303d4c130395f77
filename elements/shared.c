/* What several element types share: the source laws (Se/MSe, Sf/MSf differ only in what
 * their value may depend on), the storage energy (I and C), and the two-port laws (TF/MTF,
 * GY/MGY differ only in what their modulus may depend on). Conventions in docs/format.md. */
#include <stdarg.h>

#include "elements.h"

void bg_elem_error(const BgElement *element, BgDiags *diags, const char *fmt, ...)
{
    char label[160], text[768];
    va_list args;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    bg_diag_add(diags, BG_ERROR, BG_ERR_SCHEMA, element->loc.file, element->loc.line, "load",
                "%s: %s", bg_element_label(element, label, sizeof label), text);
}

int bg_elem_exactly_one(const BgGraph *graph, const BgElement *element, int first, int second,
                        BgDiags *diags)
{
    (void)graph;
    int has_first = element->attr_text[first] != NULL;
    int has_second = element->attr_text[second] != NULL;
    if (has_first != has_second) return 0;
    const char *a = element->type->attrs[first].name, *b = element->type->attrs[second].name;
    if (has_first) bg_elem_error(element, diags, "give either '%s' or '%s', not both", a, b);
    else bg_elem_error(element, diags, "needs attribute '%s' or '%s'", a, b);
    return -1;
}

int bg_elem_required(const BgGraph *graph, const BgElement *element, int slot, BgDiags *diags)
{
    (void)graph;
    if (element->attr_text[slot]) return 0;
    bg_elem_error(element, diags, "missing attribute '%s'", element->type->attrs[slot].name);
    return -1;
}

int bg_source_check(const BgGraph *graph, const BgElement *element, BgDiags *diags)
{
    return bg_elem_required(graph, element, BG_SOURCE_VALUE, diags);
}

int bg_twoport_check(const BgGraph *graph, const BgElement *element, BgDiags *diags)
{
    return bg_elem_required(graph, element, BG_TWOPORT_MODULUS, diags);
}

int bg_storage_check(const BgGraph *graph, const BgElement *element, BgDiags *diags)
{
    return bg_elem_exactly_one(graph, element, BG_STORE_LINEAR, BG_STORE_ENERGY, diags);
}

/* Sources are written for power flowing out of them (docs/format.md). */
int bg_source_effort_equations(BgEqCtx *ctx, const BgElement *element)
{
    return bg_eq_set_effort(ctx, element, 0, element->attr[BG_SOURCE_VALUE]);
}

int bg_source_flow_equations(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    ExNode value = element->attr[BG_SOURCE_VALUE];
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
    if (bg_eq_effort_in(ctx, element, 1)) {
        ExNode e1 = ex_mul(pool, n, bg_eq_effort(ctx, element, 1));
        ExNode f2 = ex_mul(pool, n, bg_eq_flow(ctx, element, 0));
        return bg_eq_set_effort(ctx, element, 0, e1) | bg_eq_set_flow(ctx, element, 1, f2);
    }
    ExNode e2 = ex_div(pool, bg_eq_effort(ctx, element, 0), n);
    ExNode f1 = ex_div(pool, bg_eq_flow(ctx, element, 1), n);
    return bg_eq_set_effort(ctx, element, 1, e2) | bg_eq_set_flow(ctx, element, 0, f1);
}

/* e1 = r*f2, e2 = r*f1. */
int bg_gyrator_equations(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    ExNode r = element->attr[BG_TWOPORT_MODULUS];
    if (bg_eq_effort_in(ctx, element, 0)) {
        ExNode f2 = ex_div(pool, bg_eq_effort(ctx, element, 0), r);
        ExNode f1 = ex_div(pool, bg_eq_effort(ctx, element, 1), r);
        return bg_eq_set_flow(ctx, element, 1, f2) | bg_eq_set_flow(ctx, element, 0, f1);
    }
    ExNode e1 = ex_mul(pool, r, bg_eq_flow(ctx, element, 1));
    ExNode e2 = ex_mul(pool, r, bg_eq_flow(ctx, element, 0));
    return bg_eq_set_effort(ctx, element, 0, e1) | bg_eq_set_effort(ctx, element, 1, e2);
}

/* Junctions. The strong bond brings in the common variable (the effort of a 0-junction, the
 * flow of a 1-junction); every other bond gets it, and the strong bond's other variable closes
 * the balance: x_k = -s_k * sum_{j != k} s_j x_j, with s = +1 for bonds pointing in. Both are
 * sums of bond variables, which equations keeps as lists: a junction makes no nodes. */
static int junction_var(const BgEqCtx *ctx, const BgElement *element, int port, int effort)
{
    return effort ? bg_eq_effort_var(ctx, element, port) : bg_eq_flow_var(ctx, element, port);
}

int bg_junction_equations(BgEqCtx *ctx, const BgElement *element, int common_is_effort)
{
    int strong = -1;
    for (int port = 0; port < element->n_ports && strong < 0; port++)
        if (bg_eq_effort_in(ctx, element, port) == common_is_effort) strong = port;
    if (strong < 0) {
        bg_eq_error(ctx, element, BG_ERR_CAUSALITY, "no bond brings in its %s",
                    common_is_effort ? "effort" : "flow");
        return -1;
    }
    BgEqTerm *terms = bg_calloc((size_t)element->n_ports, sizeof *terms);
    if (!terms) {
        bg_eq_error(ctx, element, BG_ERR_NOMEM, "out of memory");
        return -1;
    }
    int n_terms = 0, status = 0;
    int strong_sign = bg_eq_sign(ctx, element, strong);
    const BgEqTerm common = {junction_var(ctx, element, strong, common_is_effort), 0};
    for (int port = 0; port < element->n_ports; port++) {
        if (port == strong) continue;
        status |= bg_eq_set_sum(ctx, element, junction_var(ctx, element, port, common_is_effort), &common, 1);
        terms[n_terms++] = (BgEqTerm){junction_var(ctx, element, port, !common_is_effort),
                                      bg_eq_sign(ctx, element, port) == strong_sign};
    }
    status |= bg_eq_set_sum(ctx, element, junction_var(ctx, element, strong, !common_is_effort), terms, n_terms);
    bg_free(terms);
    return status;
}
