/* MSe: modulated effort source. Its value is written for power flowing out of it (docs/format.md). */
#include "elements.h"

static const BgAttrSpec attrs[] = {
    [BG_SOURCE_VALUE] = {"effort", BG_ATTR_EXPR, BG_SCOPE_MODEL, "effort imposed on the bond: any expression of t, parameters, signals, states and bond variables"},
};

const BgElementType bg_type_MSe = {
    .xml_name = "MSe",
    .symbol = "MSe",
    .help = "modulated effort source",
    .causal = BG_CAUSAL_EFFORT_OUT,
    .ports = BG_PORTS_ONE,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = bg_source_check,
    .equations = bg_source_effort_equations,
};
