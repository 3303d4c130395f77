/* MSf: modulated flow source. Its value is written for power flowing out of it (docs/format.md). */
#include "elements.h"

static const BgAttrSpec attrs[] = {
    [BG_SOURCE_VALUE] = {"flow", BG_ATTR_EXPR, BG_SCOPE_MODEL, "flow delivered into the bond: any expression of t, parameters, signals, states and bond variables"},
};

const BgElementType bg_type_MSf = {
    .xml_name = "MSf",
    .symbol = "MSf",
    .help = "modulated flow source",
    .causal = BG_CAUSAL_FLOW_OUT,
    .ports = BG_PORTS_ONE,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = bg_source_check,
    .equations = bg_source_flow_equations,
};
