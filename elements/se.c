/* Se: effort source. Its value is written for power flowing out of it (docs/format.md). */
#include "elements.h"

static const BgAttrSpec attrs[] = {
    [BG_SOURCE_VALUE] = {"effort", BG_ATTR_EXPR, BG_SCOPE_PARAMS | BG_SCOPE_TIME | BG_SCOPE_SIGNALS, "effort imposed on the bond: an expression of t, parameters and signals"},
};

const BgElementType bg_type_Se = {
    .xml_name = "Se",
    .symbol = "Se",
    .help = "effort source",
    .causal = BG_CAUSAL_EFFORT_OUT,
    .ports = BG_PORTS_ONE,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = bg_source_check,
    .equations = bg_source_effort_equations,
};
