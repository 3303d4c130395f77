/* R: resistor, dissipating power. Linear (e = R*f) or a law in either causal form: effort as a
 * function of its port flow f, flow as a function of its port effort e, or both. Written for
 * power flowing into it: if its bond points out, its port flow is minus the bond's flow. */
#include "elements.h"

enum { R_RESISTANCE, R_EFFORT_LAW, R_FLOW_LAW };

static const BgAttrSpec attrs[] = {
    [R_RESISTANCE] = {"resistance", BG_ATTR_EXPR, BG_SCOPE_MODEL & ~BG_SCOPE_BONDS,
                      "linear law e = resistance*f"},
    [R_EFFORT_LAW] = {"effort", BG_ATTR_EXPR, BG_SCOPE_MODEL | BG_SCOPE_PORT,
                      "nonlinear law: effort as an expression of the port flow f"},
    [R_FLOW_LAW] = {"flow", BG_ATTR_EXPR, BG_SCOPE_MODEL | BG_SCOPE_PORT,
                    "nonlinear law: flow as an expression of the port effort e"},
};

static int check(const BgGraph *graph, const BgElement *element, BgDiags *diags)
{
    (void)graph;
    int linear = element->attr_text[R_RESISTANCE] != NULL;
    int law = element->attr_text[R_EFFORT_LAW] || element->attr_text[R_FLOW_LAW];
    if (linear && law)
        return bg_element_error(diags, BG_ERR_SCHEMA, BG_STAGE_LOAD, element,
                                "give either 'resistance' or a law ('effort', 'flow'), not both");
    if (!linear && !law)
        return bg_element_error(diags, BG_ERR_SCHEMA, BG_STAGE_LOAD, element,
                                "needs attribute 'resistance', 'effort' or 'flow'");
    return 0;
}

/* A law given in one form only decides the causality SCAP should pick when it is free. */
static int preferred_effort_in(const BgElement *element)
{
    int has_effort_law = element->attr_text[R_EFFORT_LAW] != NULL;
    int has_flow_law = element->attr_text[R_FLOW_LAW] != NULL;
    if (has_flow_law && !has_effort_law) return 1;
    if (has_effort_law && !has_flow_law) return 0;
    return -1;
}

static int equations(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    int sign = bg_eq_sign(ctx, element, 0);
    int effort_in = bg_eq_effort_in(ctx, element, 0);
    int linear = element->attr[R_RESISTANCE] != EX_NONE;
    /* the linear law reads only its input: no node for the output it defines */
    ExNode effort = linear && !effort_in ? EX_NONE : bg_eq_effort(ctx, element, 0);
    ExNode port_flow = linear && effort_in ? EX_NONE : bg_eq_flow(ctx, element, 0);
    if (sign < 0 && port_flow != EX_NONE) port_flow = ex_neg(pool, port_flow);

    if (effort_in) { /* flow out: f = e/R or psi(e) */
        ExNode flow;
        if (linear)
            flow = ex_div(pool, effort, element->attr[R_RESISTANCE]);
        else if (element->attr[R_FLOW_LAW] != EX_NONE)
            flow = bg_eq_port_law(ctx, element->attr[R_FLOW_LAW], effort, port_flow);
        else /* only e = phi(f) is given: the flow is the unknown of phi(f) - e = 0 */
            return bg_eq_set_flow_implicit(
                ctx, element, 0,
                ex_sub(pool, bg_eq_port_law(ctx, element->attr[R_EFFORT_LAW], effort, port_flow), effort));
        if (sign < 0) flow = ex_neg(pool, flow);
        return bg_eq_set_flow(ctx, element, 0, flow);
    }
    ExNode value; /* effort out: e = R*f or phi(f) */
    if (linear)
        value = ex_mul(pool, element->attr[R_RESISTANCE], port_flow);
    else if (element->attr[R_EFFORT_LAW] != EX_NONE)
        value = bg_eq_port_law(ctx, element->attr[R_EFFORT_LAW], effort, port_flow);
    else /* only f = psi(e) is given: the effort is the unknown of psi(e) - f = 0 */
        return bg_eq_set_effort_implicit(
            ctx, element, 0,
            ex_sub(pool, bg_eq_port_law(ctx, element->attr[R_FLOW_LAW], effort, port_flow), port_flow));
    return bg_eq_set_effort(ctx, element, 0, value);
}

const BgElementType bg_type_R = {
    .xml_name = "R",
    .symbol = "R",
    .help = "resistor: e = R*f, or e = phi(f), f = psi(e)",
    .causal = BG_CAUSAL_FREE,
    .ports = BG_PORTS_ONE,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = check,
    .preferred_effort_in = preferred_effort_in,
    .equations = equations,
};
