/* MGY: modulated gyrator, e1 = r*f2 and e2 = r*f1. Port 1 is the bond pointing in, port 2 the bond pointing out. */
#include "elements.h"

static const BgAttrSpec attrs[] = {
    [BG_TWOPORT_MODULUS] = {"modulus", BG_ATTR_EXPR, BG_SCOPE_MODEL, "ratio r: any expression of t, parameters, signals, states and bond variables"},
};

const BgElementType bg_type_MGY = {
    .xml_name = "MGY",
    .symbol = "MGY",
    .help = "modulated gyrator, e1 = r*f2 and e2 = r*f1",
    .causal = BG_CAUSAL_SWAP,
    .ports = BG_PORTS_THROUGH,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = bg_twoport_check,
    .equations = bg_gyrator_equations,
};
