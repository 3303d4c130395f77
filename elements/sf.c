/* Sf: flow source. Its value is written for power flowing out of it (docs/format.md). */
#include "elements.h"

static const BgAttrSpec attrs[] = {
    [BG_SOURCE_VALUE] = {"flow", BG_ATTR_EXPR, BG_SCOPE_PARAMS | BG_SCOPE_TIME | BG_SCOPE_SIGNALS, "flow delivered into the bond: an expression of t, parameters and signals"},
};

const BgElementType bg_type_Sf = {
    .xml_name = "Sf",
    .symbol = "Sf",
    .help = "flow source",
    .causal = BG_CAUSAL_FLOW_OUT,
    .ports = BG_PORTS_ONE,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = bg_source_check,
    .equations = bg_source_flow_equations,
};
