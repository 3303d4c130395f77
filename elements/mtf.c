/* MTF: modulated transformer, e1 = n*e2 and f2 = n*f1. Port 1 is the bond pointing in, port 2 the bond pointing out. */
#include "elements.h"

static const BgAttrSpec attrs[] = {
    [BG_TWOPORT_MODULUS] = {"modulus", BG_ATTR_EXPR, BG_SCOPE_MODEL, "ratio n: any expression of t, parameters, signals, states and bond variables"},
};

const BgElementType bg_type_MTF = {
    .xml_name = "MTF",
    .symbol = "MTF",
    .help = "modulated transformer, e1 = n*e2 and f2 = n*f1",
    .causal = BG_CAUSAL_PASS,
    .ports = BG_PORTS_THROUGH,
    .attrs = attrs,
    .n_attrs = sizeof attrs / sizeof attrs[0],
    .check = bg_twoport_check,
    .equations = bg_transformer_equations,
};
