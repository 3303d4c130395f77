/* I: inertia (mass, inductance), storing energy H(p) of its momentum p. In integral causality
 * it receives effort: dp/dt = e and f = ±dH/dp (minus when its bond points out of it). In
 * derivative causality it receives the flow, which fixes p through the same law, and gives
 * e = dp/dt. */
#include "elements.h"

static const BgAttrSpec attrs[] = {
    [BG_STORE_LINEAR] = {"inertance", BG_ATTR_EXPR, BG_SCOPE_PARAMS,
                         "linear law: H = p^2/(2*inertance), an expression of parameters"},
    [BG_STORE_ENERGY] = {"energy", BG_ATTR_EXPR, BG_SCOPE_MODEL,
                         "stored energy as an expression of the state (and parameters)"},
    [BG_STORE_STATE] = {"state", BG_ATTR_NAME, 0, "name of the momentum state (default: id)"},
    [BG_STORE_INIT] = {"init", BG_ATTR_EXPR, BG_SCOPE_PARAMS, "initial momentum (default 0)"},
};

static int equations(BgEqCtx *ctx, const BgElement *element)
{
    ExPool *pool = bg_eq_pool(ctx);
    ExNode dH = bg_storage_gradient(ctx, element);
    if (bg_eq_sign(ctx, element, 0) < 0) dH = ex_neg(pool, dH);
    if (!bg_eq_effort_in(ctx, element, 0)) {
        /* derivative causality: the flow is imposed, so the law dH/dp = f fixes p, and the
         * effort is dp/dt */
        int status =
            bg_eq_set_constraint(ctx, element, ex_sub(pool, dH, bg_eq_flow(ctx, element, 0)));
        if (bg_eq_set_effort(ctx, element, 0, bg_eq_rate(ctx, element)) < 0) status = -1;
        return status;
    }
    const BgEqTerm effort = {bg_eq_effort_var(ctx, element, 0), 0};
    int status = bg_eq_set_rate_sum(ctx, element, &effort, 1);
    if (bg_eq_set_flow(ctx, element, 0, dH) < 0) status = -1;
    return status;
}

const BgElementType bg_type_I = {
    .xml_name = "I",
    .symbol = "I",
    .help = "inertia: dp/dt = e, f = dH/dp",
    .causal = BG_CAUSAL_STORE_EFFORT,
    .ports = BG_PORTS_ONE,
    .has_state = 1,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = bg_storage_check,
    .equations = equations,
    .energy = bg_storage_energy,
};
