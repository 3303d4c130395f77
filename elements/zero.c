/* 0-junction: all bonds share one effort, brought in by exactly one of them; the flows sum to
 * zero, counted + for bonds pointing in and - for bonds pointing out. */
#include "elements.h"

static int equations(BgEqCtx *ctx, const BgElement *element)
{
    return bg_junction_equations(ctx, element, 1);
}

const BgElementType bg_type_zero = {
    .xml_name = "zero",
    .symbol = "0",
    .help = "0-junction: common effort, flows sum to zero",
    .causal = BG_CAUSAL_ONE_EFFORT_IN,
    .ports = BG_PORTS_MANY,
    .equations = equations,
};
