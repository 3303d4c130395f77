/* C: capacitor (spring, compliance), storing energy H(q) of its displacement q. In integral
 * causality it receives flow: dq/dt = ±f (minus when its bond points out of it), e = dH/dq. */
#include "elements.h"

static const BgAttrSpec attrs[] = {
    [BG_STORE_LINEAR] = {"capacitance", BG_ATTR_EXPR, BG_SCOPE_PARAMS,
                         "linear law: H = q^2/(2*capacitance), an expression of parameters"},
    [BG_STORE_ENERGY] = {"energy", BG_ATTR_EXPR, BG_SCOPE_MODEL,
                         "stored energy as an expression of the state (and parameters)"},
    [BG_STORE_STATE] = {"state", BG_ATTR_NAME, 0, "name of the displacement state (default: id)"},
    [BG_STORE_INIT] = {"init", BG_ATTR_EXPR, BG_SCOPE_PARAMS, "initial displacement (default 0)"},
};

static int equations(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    ExNode dH = bg_storage_gradient(ctx, element);
    if (bg_eq_effort_in(ctx, element, 0)) {
        /* derivative causality: the effort is imposed, so e = dH/dq fixes q, and the flow is
         * dq/dt (with the bond's sign) */
        ExNode flow = bg_eq_rate(ctx, element);
        if (bg_eq_sign(ctx, element, 0) < 0) flow = ex_neg(pool, flow);
        int status =
            bg_eq_set_constraint(ctx, element, ex_sub(pool, dH, bg_eq_effort(ctx, element, 0)));
        if (bg_eq_set_flow(ctx, element, 0, flow) < 0) status = -1;
        return status;
    }
    const BgEqTerm flow = {bg_eq_flow_var(ctx, element, 0), bg_eq_sign(ctx, element, 0) < 0};
    int status = bg_eq_set_rate_sum(ctx, element, &flow, 1);
    if (bg_eq_set_effort(ctx, element, 0, dH) < 0) status = -1;
    return status;
}

const BgElementType bg_type_C = {
    .xml_name = "C",
    .symbol = "C",
    .help = "capacitor: dq/dt = f, e = dH/dq",
    .causal = BG_CAUSAL_STORE_FLOW,
    .ports = BG_PORTS_ONE,
    .has_state = 1,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = bg_storage_check,
    .equations = equations,
    .energy = bg_storage_energy,
};
