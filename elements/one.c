/* 1-junction: all bonds share one flow, brought in by exactly one of them; the efforts sum to
 * zero, counted + for bonds pointing in and - for bonds pointing out. */
#include "elements.h"

static int equations(BgEqCtx *ctx, const BgElement *element)
{
    return bg_junction_equations(ctx, element, 0);
}

const BgElementType bg_type_one = {
    .xml_name = "one",
    .symbol = "1",
    .help = "1-junction: common flow, efforts sum to zero",
    .causal = BG_CAUSAL_ONE_FLOW_IN,
    .ports = BG_PORTS_MANY,
    .equations = equations,
};
