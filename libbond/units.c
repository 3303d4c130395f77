/* Units: the unit strings of parameters, and the dimension check of a finished graph.
 *
 * A dimension is a vector of exponents over the SI base units (kg m s A K mol cd), kept
 * doubled so that a square root (beta = sqrt(m*r^2 - ...)) stays exact. Every law of the
 * graph is linear in these exponents: a product adds them, a power scales them, a sum needs
 * them equal. So each expression's dimension is an affine form c + sum k_i X_i over the
 * unknown dimensions X_i (a parameter without a unit, a signal, a state, a bond's effort), and
 * each law is an equation between two such forms. The check solves the equations that have
 * one unknown left, pass after pass, until nothing new is learned; then it evaluates every
 * equation once more and reports those that fail, with both sides written as units.
 *
 * Domains: a bond's effort times its flow is a power (W), so a bond has one unknown, its
 * effort X_e, and its flow is W - X_e. A junction's bonds share both (0: effort, so flow too;
 * 1: the same), and are merged into one unknown. A number has any dimension in a sum
 * (x - 0.1 reads 0.1 as a length when x is one) and none in a product. A graph in which no
 * parameter has a unit is not checked at all.
 *
 * Values are not rescaled: a unit with a prefix or a scale (mH, g, deg) is understood, but a
 * parameter given in one is an error that says its SI value, so that no number is silently
 * read in the wrong unit. */
#include <math.h>
#include <stdlib.h>

#include "build.h"

/* ---- Unit strings ------------------------------------------------------------------------ */

#define MAX_EXPONENT 2000 /* doubled; beyond it a dimension is not checked (or refused) */
static const char *const base_names[BG_DIM_BASES] = {"kg", "m", "s", "A", "K", "mol", "cd"};

typedef struct {
    const char *symbol;
    double scale;                 /* of the SI unit of its dimension */
    signed char e[BG_DIM_BASES]; /* exponents, not doubled */
} UnitDef;

static const UnitDef unit_defs[] = {
    {"m", 1, {0, 1}},
    {"g", 1e-3, {1}},
    {"s", 1, {0, 0, 1}},
    {"A", 1, {0, 0, 0, 1}},
    {"K", 1, {0, 0, 0, 0, 1}},
    {"mol", 1, {0, 0, 0, 0, 0, 1}},
    {"cd", 1, {0, 0, 0, 0, 0, 0, 1}},
    {"rad", 1, {0}},
    {"sr", 1, {0}},
    {"deg", 0.017453292519943295, {0}},
    {"Hz", 1, {0, 0, -1}},
    {"N", 1, {1, 1, -2}},
    {"Pa", 1, {1, -1, -2}},
    {"J", 1, {1, 2, -2}},
    {"W", 1, {1, 2, -3}},
    {"C", 1, {0, 0, 1, 1}},
    {"V", 1, {1, 2, -3, -1}},
    {"F", 1, {-1, -2, 4, 2}},
    {"ohm", 1, {1, 2, -3, -2}},
    {"Ohm", 1, {1, 2, -3, -2}},
    {"\xce\xa9", 1, {1, 2, -3, -2}}, /* Ω */
    {"S", 1, {-1, -2, 3, 2}},
    {"Wb", 1, {1, 2, -2, -1}},
    {"T", 1, {1, 0, -2, -1}},
    {"H", 1, {1, 2, -2, -2}},
};

typedef struct {
    const char *symbol;
    double scale;
} Prefix;

static const Prefix prefixes[] = {
    {"p", 1e-12}, {"n", 1e-9}, {"u", 1e-6}, {"\xc2\xb5", 1e-6}, {"\xce\xbc", 1e-6}, /* µ, μ */
    {"m", 1e-3},  {"c", 1e-2}, {"k", 1e3},  {"M", 1e6},         {"G", 1e9},
};

static const UnitDef *find_unit(const char *text, size_t length)
{
    for (size_t i = 0; i < sizeof unit_defs / sizeof unit_defs[0]; i++)
        if (strlen(unit_defs[i].symbol) == length &&
            memcmp(unit_defs[i].symbol, text, length) == 0)
            return &unit_defs[i];
    return NULL;
}

/* A symbol as written, or a prefix and a symbol (whole symbols first: "mol", "cd", "T"). */
static const UnitDef *find_prefixed(const char *text, size_t length, double *scale)
{
    *scale = 1;
    const UnitDef *unit = find_unit(text, length);
    if (unit) return unit;
    for (size_t i = 0; i < sizeof prefixes / sizeof prefixes[0]; i++) {
        size_t n = strlen(prefixes[i].symbol);
        if (n < length && memcmp(prefixes[i].symbol, text, n) == 0 &&
            (unit = find_unit(text + n, length - n))) {
            *scale = prefixes[i].scale;
            return unit;
        }
    }
    return NULL;
}

static int is_symbol_byte(char c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (unsigned char)c >= 0x80;
}

/* An exponent after '^': an integer or a half (-1, 2, 0.5, 1.5), doubled into *twice. */
static int read_exponent(const char **p, int *twice)
{
    const char *at = *p;
    int negative = 0;
    if (*at == '-' || *at == '+') negative = *at++ == '-';
    if (!ex_is_digit(*at)) return -1;
    long whole = 0;
    while (ex_is_digit(*at) && whole < 1000) whole = whole * 10 + (*at++ - '0');
    int half = 0;
    if (*at == '.') {
        at++;
        if (*at == '5') half = 1, at++;
        else if (*at == '0') at++;
        else return -1;
        while (*at == '0') at++;
    }
    if (whole >= 1000 || ex_is_digit(*at)) return -1;
    *twice = (int)(2 * whole + half) * (negative ? -1 : 1);
    *p = at;
    return 0;
}

int bg_unit_parse(const char *text, BgDim *dim, double *scale, char *error, size_t size)
{
    memset(dim, 0, sizeof *dim);
    *scale = 1;
    const char *p = text;
    int denominator = 0, factors = 0, open = 0;
    for (;;) {
        while (*p == ' ' || *p == '*') p++;
        if (!*p) break;
        if (*p == '/') {
            if (denominator) {
                snprintf(error, size, "a second '/' (write the denominator as 'a/(b c)')");
                return -1;
            }
            if (!factors) {
                snprintf(error, size, "nothing before '/' (write '1/s')");
                return -1;
            }
            denominator = 1;
            p++;
            while (*p == ' ') p++;
            if (*p == '(') open = 1, p++;
            continue;
        }
        if (*p == ')' && open == 1) {
            open = 2;
            p++;
            continue;
        }
        if (open == 2) {
            snprintf(error, size, "'%s' after the denominator's ')'", p);
            return -1;
        }
        const UnitDef *unit = NULL;
        double factor_scale = 1;
        const char *start = p;
        if (*p == '1' && !ex_is_digit(p[1]) && p[1] != '.') {
            p++; /* dimensionless */
        } else if (is_symbol_byte(*p)) {
            while (is_symbol_byte(*p)) p++;
            unit = find_prefixed(start, (size_t)(p - start), &factor_scale);
            if (!unit) {
                snprintf(error, size, "unknown unit '%.*s'", (int)(p - start), start);
                return -1;
            }
        } else {
            snprintf(error, size, "unexpected '%c'", *p);
            return -1;
        }
        int twice = 2;
        if (*p == '^') {
            p++;
            if (read_exponent(&p, &twice) < 0) {
                snprintf(error, size, "bad exponent after '%.*s^' (an integer or a half)",
                         (int)(p - 1 - start), start);
                return -1;
            }
        }
        if (*p && *p != ' ' && *p != '*' && *p != '/' && *p != ')') {
            snprintf(error, size, "unexpected '%c' after '%.*s'", *p, (int)(p - start), start);
            return -1;
        }
        int sign = denominator ? -1 : 1;
        for (int b = 0; unit && b < BG_DIM_BASES; b++) {
            int exponent = dim->e[b] + sign * twice * unit->e[b];
            if (abs(exponent) > MAX_EXPONENT) {
                snprintf(error, size, "the power of %s is too large", base_names[b]);
                return -1;
            }
            dim->e[b] = (int16_t)exponent;
        }
        *scale *= pow(factor_scale * (unit ? unit->scale : 1), sign * twice / 2.0);
        factors++;
    }
    if (open == 1) {
        snprintf(error, size, "a '(' without ')'");
        return -1;
    }
    if (!factors) {
        snprintf(error, size, "no unit (write '1' for a dimensionless one)");
        return -1;
    }
    return 0;
}

/* ---- Writing dimensions ------------------------------------------------------------------ */

static int dim_equal(const BgDim *a, const BgDim *b)
{
    return memcmp(a->e, b->e, sizeof a->e) == 0;
}

static BgDim dim_of(const UnitDef *unit)
{
    BgDim dim;
    for (int b = 0; b < BG_DIM_BASES; b++) dim.e[b] = (int16_t)(2 * unit->e[b]);
    return dim;
}

static void append_power(BgBuf *buf, const char *name, int twice)
{
    if (buf->length) bg_buf_append(buf, " ");
    bg_buf_append(buf, name);
    if (twice == 2) return;
    if (twice % 2 == 0) bg_buf_printf(buf, "^%d", twice / 2);
    else bg_buf_printf(buf, "^%s%d.5", twice < 0 ? "-" : "", abs(twice) / 2);
}

void bg_dim_format(const BgDim *dim, char *out, size_t size)
{
    /* a named unit when one fits exactly: N, J, V, ... (not Hz, C, S, T: 1/s, A s, ... read
     * better in a message about a law) */
    static const char *const named[] = {"N", "J", "W", "Pa", "V", "F", "ohm", "H", "Wb"};
    for (size_t i = 0; i < sizeof named / sizeof named[0]; i++) {
        BgDim candidate = dim_of(find_unit(named[i], strlen(named[i])));
        if (dim_equal(&candidate, dim)) {
            snprintf(out, size, "%s", named[i]);
            return;
        }
    }
    BgBuf top = {0}, bottom = {0};
    int n_bottom = 0;
    for (int b = 0; b < BG_DIM_BASES; b++) {
        if (dim->e[b] > 0) append_power(&top, base_names[b], dim->e[b]);
        if (dim->e[b] < 0) append_power(&bottom, base_names[b], -dim->e[b]), n_bottom++;
    }
    char *numerator = bg_buf_take(&top), *denominator = bg_buf_take(&bottom);
    const char *up = numerator && *numerator ? numerator : "1";
    if (!denominator || !*denominator) snprintf(out, size, "%s", up);
    else if (n_bottom > 1) snprintf(out, size, "%s/(%s)", up, denominator);
    else snprintf(out, size, "%s/%s", up, denominator);
    bg_free(numerator);
    bg_free(denominator);
}

/* ---- Affine forms over the unknown dimensions -------------------------------------------- */

#define MAX_TERMS 4
#define MAX_PASSES 32

typedef enum {
    AFF_NUMBER,  /* a literal: any dimension in a sum, none in a product */
    AFF_FORM,    /* c + sum (k/2) X_slot */
    AFF_UNKNOWN  /* beyond the forms (a variable power, too many unknowns): not checked */
} AffKind;

typedef struct {
    int slot;
    int k; /* the coefficient, doubled */
} Term;

typedef struct {
    AffKind kind;
    BgDim c;
    int n;
    Term t[MAX_TERMS];
} Aff;

static const BgDim dim_none = {{0}};
static const BgDim dim_watt = {{2, 4, -6}};
static const BgDim dim_joule = {{2, 4, -4}};
static const BgDim dim_second = {{0, 0, 2}};

static Aff known(BgDim c)
{
    Aff form = {AFF_FORM, c, 0, {{0, 0}}};
    return form;
}

static Aff number(void)
{
    Aff form = {AFF_NUMBER, dim_none, 0, {{0, 0}}};
    return form;
}

static Aff unknown(void)
{
    Aff form = {AFF_UNKNOWN, dim_none, 0, {{0, 0}}};
    return form;
}

/* a + (scale/2) b, doubled coefficients: scale 2 adds, -2 subtracts. */
static Aff combine(Aff a, Aff b, int scale)
{
    if (a.kind == AFF_UNKNOWN || b.kind == AFF_UNKNOWN) return unknown();
    if (b.kind == AFF_NUMBER) return a;
    if (a.kind == AFF_NUMBER) a = known(dim_none);
    for (int i = 0; i < BG_DIM_BASES; i++) {
        int twice = a.c.e[i] * 2 + scale * b.c.e[i];
        if (twice % 2 != 0 || abs(twice) > 2 * MAX_EXPONENT) return unknown();
        a.c.e[i] = (int16_t)(twice / 2);
    }
    for (int j = 0; j < b.n; j++) {
        int twice = scale * b.t[j].k;
        if (twice % 2 != 0) return unknown();
        int i = 0;
        while (i < a.n && a.t[i].slot != b.t[j].slot) i++;
        if (i == a.n) {
            if (a.n == MAX_TERMS) return unknown();
            a.t[a.n++] = (Term){b.t[j].slot, 0};
        }
        a.t[i].k += twice / 2;
        if (abs(a.t[i].k) > MAX_EXPONENT) return unknown();
    }
    int kept = 0;
    for (int i = 0; i < a.n; i++)
        if (a.t[i].k != 0) a.t[kept++] = a.t[i];
    a.n = kept;
    return a;
}

/* a raised to the real power: unknown unless every exponent stays a whole or a half. */
static Aff scaled(Aff a, double power)
{
    if (a.kind != AFF_FORM) return a;
    Aff out = known(dim_none);
    for (int i = 0; i < BG_DIM_BASES; i++) {
        double twice = a.c.e[i] * power;
        if (twice != floor(twice) || fabs(twice) > MAX_EXPONENT) return unknown();
        out.c.e[i] = (int16_t)twice;
    }
    for (int j = 0; j < a.n; j++) {
        double twice = a.t[j].k * power;
        if (twice != floor(twice) || fabs(twice) > MAX_EXPONENT) return unknown();
        out.t[j] = (Term){a.t[j].slot, (int)twice};
    }
    out.n = a.n;
    return out;
}

/* ---- The check --------------------------------------------------------------------------- */

typedef struct {
    BgGraph *g;
    BgDiags *diags;
    int check; /* 0: learning passes, 1: the reporting pass */
    int learned;
    int errors;
    BgDim *dim;     /* per graph variable, once known */
    uint8_t *known; /* per graph variable */
    int *root;      /* per bond: the bond whose effort stands for its junction group */
    const BgElement *element; /* whose port e and f an R law reads */
    /* what an expression belongs to, for messages: "parameter 'k'" or "C 'c1'" and its
     * attribute */
    const char *owner, *attr;
    BgLoc loc;
} Check;

static int find_root(Check *ck, int bond)
{
    while (ck->root[bond] != bond) {
        ck->root[bond] = ck->root[ck->root[bond]];
        bond = ck->root[bond];
    }
    return bond;
}

/* The unknown that stands for a graph variable; bond efforts through their group. */
static Aff slot_form(Check *ck, int slot)
{
    if (ck->known[slot]) return known(ck->dim[slot]);
    Aff form = known(dim_none);
    form.n = 1;
    form.t[0] = (Term){slot, 2};
    return form;
}

static Aff effort_form(Check *ck, int bond)
{
    return slot_form(ck, ck->g->bonds[find_root(ck, bond)].effort_var);
}

static Aff flow_form(Check *ck, int bond)
{
    return combine(known(dim_watt), effort_form(ck, bond), -2);
}

/* form with the unknowns learned since it was made put in. */
static Aff resolved(const Check *ck, Aff form)
{
    Aff out = form;
    out.n = 0;
    for (int j = 0; j < form.n; j++) {
        if (!ck->known[form.t[j].slot]) {
            out.t[out.n++] = form.t[j];
            continue;
        }
        for (int i = 0; i < BG_DIM_BASES; i++) {
            int twice = out.c.e[i] * 2 + form.t[j].k * ck->dim[form.t[j].slot].e[i];
            if (twice % 2 != 0 || abs(twice) > 2 * MAX_EXPONENT) return unknown();
            out.c.e[i] = (int16_t)(twice / 2);
        }
    }
    return out;
}

static void report(Check *ck, const char *fmt, ...) BG_PRINTF(2, 3);
static void report(Check *ck, const char *fmt, ...)
{
    char text[600];
    va_list args;
    va_start(args, fmt);
    vsnprintf(text, sizeof text, fmt, args);
    va_end(args);
    if (ck->attr)
        bg_error_at(ck->diags, BG_ERR_UNITS, BG_STAGE_LOAD, ck->loc, "%s: attribute '%s': %s",
                    ck->owner, ck->attr, text);
    else
        bg_error_at(ck->diags, BG_ERR_UNITS, BG_STAGE_LOAD, ck->loc, "%s: %s", ck->owner, text);
    ck->errors++;
}

/* a = b: learns the one unknown left, or (in the reporting pass) reports a mismatch with
 * what (a printf format taking the two dimensions as units, a's first). */
static void equate(Check *ck, Aff a, Aff b, const char *what)
{
    if (a.kind != AFF_FORM || b.kind != AFF_FORM) return;
    a = resolved(ck, a), b = resolved(ck, b); /* what the forms' making already learned */
    Aff diff = combine(a, b, -2);
    if (diff.kind != AFF_FORM) return;
    if (diff.n == 1 && !ck->check) {
        int slot = diff.t[0].slot, k = diff.t[0].k;
        BgDim solved;
        for (int i = 0; i < BG_DIM_BASES; i++) {
            int twice = -2 * diff.c.e[i];
            if (twice % k != 0) return;
            solved.e[i] = (int16_t)(twice / k);
        }
        ck->dim[slot] = solved;
        ck->known[slot] = 1;
        ck->learned++;
        return;
    }
    if (diff.n != 0 || !ck->check || a.n || b.n || dim_equal(&diff.c, &dim_none)) return;
    char text_a[128], text_b[128];
    bg_dim_format(&a.c, text_a, sizeof text_a);
    bg_dim_format(&b.c, text_b, sizeof text_b);
    report(ck, what, text_a, text_b);
}

static Aff infer(Check *ck, ExNode node);

static Aff infer_var(Check *ck, int var)
{
    const BgGraph *g = ck->g;
    BgVar v = g->vars[var];
    switch ((BgVarKind)v.kind) {
    case BG_VAR_TIME: return known(dim_second);
    case BG_VAR_PARAM:
    case BG_VAR_STATE:
    case BG_VAR_SIGNAL: return slot_form(ck, var);
    case BG_VAR_EFFORT: return effort_form(ck, (int)v.index);
    case BG_VAR_FLOW: return flow_form(ck, (int)v.index);
    case BG_VAR_PORT_EFFORT:
        return ck->element && ck->element->n_ports ? effort_form(ck, ck->element->ports[0])
                                                   : unknown();
    case BG_VAR_PORT_FLOW:
        return ck->element && ck->element->n_ports ? flow_form(ck, ck->element->ports[0])
                                                   : unknown();
    default: return unknown();
    }
}

/* A function's argument must be dimensionless. */
static void dimensionless(Check *ck, Aff arg, const char *function)
{
    char what[96];
    snprintf(what, sizeof what, "%s of %%s: needs a dimensionless argument", function);
    equate(ck, arg, known(dim_none), what);
}

static Aff infer(Check *ck, ExNode node)
{
    ExNodeData data;
    if (!ex_node(ck->g->pool, node, &data)) return unknown();
    ExOp op = (ExOp)data.op;
    if (op == EX_CONST) return number();
    if (op == EX_VAR) return infer_var(ck, data.var);
    Aff a = infer(ck, data.a);
    switch (op) {
    case EX_NEG:
    case EX_ABS: return a;
    case EX_SQRT: return scaled(a, 0.5);
    case EX_ADD:
    case EX_SUB:
    case EX_MIN:
    case EX_MAX: {
        Aff b = infer(ck, data.b);
        const char *what = op == EX_ADD   ? "adds %s and %s"
                           : op == EX_SUB ? "subtracts %s and %s"
                                          : "compares %s and %s";
        equate(ck, a, b, what);
        return a.kind == AFF_NUMBER ? b : a;
    }
    case EX_MUL: return combine(a, infer(ck, data.b), 2);
    case EX_DIV: return combine(a, infer(ck, data.b), -2);
    case EX_POW: {
        Aff b = infer(ck, data.b);
        equate(ck, b, known(dim_none), "the exponent is %s: needs to be dimensionless");
        double exponent;
        if (a.kind == AFF_NUMBER) return a;
        if (ex_is_const(ck->g->pool, data.b, &exponent)) return scaled(a, exponent);
        if (a.kind == AFF_FORM && a.n == 0 && dim_equal(&a.c, &dim_none)) return a;
        return unknown();
    }
    case EX_ATAN2: {
        Aff b = infer(ck, data.b);
        equate(ck, a, b, "atan2 of %s and %s");
        return known(dim_none);
    }
    case EX_SIN:
    case EX_COS:
    case EX_TAN:
    case EX_ASIN:
    case EX_ACOS:
    case EX_ATAN:
    case EX_SINH:
    case EX_COSH:
    case EX_TANH:
    case EX_EXP:
    case EX_LOG:
        dimensionless(ck, a, ex_op_name(op));
        return a.kind == AFF_NUMBER ? a : known(dim_none);
    default: /* operators this check does not know: their operands' sums are still checked */
        if (ex_op_arity(op) == 2 && data.b != EX_NONE) infer(ck, data.b);
        return unknown();
    }
}

static Aff infer_in(Check *ck, ExNode node, const char *attr)
{
    const char *saved = ck->attr;
    ck->attr = attr;
    Aff form = node == EX_NONE ? unknown() : infer(ck, node);
    ck->attr = saved;
    return form;
}

/* The laws of one element against its bond's effort and flow, by its causal pattern (the
 * pattern says which law it has; attributes are found by name). */
static void check_element(Check *ck, const BgElement *element)
{
    const BgElementType *type = element->type;
    char label[160];
    ck->owner = bg_element_label(element, label, sizeof label);
    ck->loc = element->loc;
    ck->element = element;
    ck->attr = NULL;
    if (element->n_ports < 1) return;
    int bond = element->ports[0];
    Aff effort = effort_form(ck, bond);
    Aff flow = flow_form(ck, bond);
    int slot;
    switch (type->causal) {
    case BG_CAUSAL_EFFORT_OUT:
        equate(ck, infer_in(ck, element->attr[0], type->attrs[0].name), effort,
               "the effort is %s, its bond carries %s");
        break;
    case BG_CAUSAL_FLOW_OUT:
        equate(ck, infer_in(ck, element->attr[0], type->attrs[0].name), flow,
               "the flow is %s, its bond carries %s");
        break;
    case BG_CAUSAL_STORE_EFFORT:
    case BG_CAUSAL_STORE_FLOW: {
        int is_i = type->causal == BG_CAUSAL_STORE_EFFORT;
        /* the state: momentum = effort s, displacement = flow s */
        Aff state = element->state >= 0 ? slot_form(ck, ck->g->states[element->state].var)
                                         : unknown();
        Aff rate = combine(is_i ? effort : flow, known(dim_second), 2);
        equate(ck, rate, state,
               is_i ? "its bond's effort gives a momentum of %s, its state is %s"
                    : "its bond's flow gives a displacement of %s, its state is %s");
        slot = bg_type_attr_index(type, "energy");
        if (slot >= 0 && element->attr[slot] != EX_NONE)
            equate(ck, infer_in(ck, element->attr[slot], "energy"), known(dim_joule),
                   "the energy is %s, not %s");
        slot = bg_type_attr_index(type, "init");
        if (slot >= 0 && element->attr[slot] != EX_NONE)
            equate(ck, infer_in(ck, element->attr[slot], "init"), state,
                   "the initial value is %s, the state is %s");
        /* linear: I f = p/L, C e = q/C, with p and q in terms of the bond (one unknown, so
         * that the law fixes the domain by itself) */
        slot = bg_type_attr_index(type, is_i ? "inertance" : "capacitance");
        if (slot >= 0 && element->attr[slot] != EX_NONE) {
            Aff law = combine(rate, infer_in(ck, element->attr[slot], NULL), -2);
            equate(ck, law, is_i ? flow : effort,
                   is_i ? "the inertance gives a flow of %s, its bond carries %s"
                        : "the capacitance gives an effort of %s, its bond carries %s");
        }
        break;
    }
    case BG_CAUSAL_FREE:
        slot = bg_type_attr_index(type, "resistance");
        if (slot >= 0 && element->attr[slot] != EX_NONE)
            equate(ck, combine(infer_in(ck, element->attr[slot], NULL), flow, 2), effort,
                   "the resistance gives an effort of %s, its bond carries %s");
        slot = bg_type_attr_index(type, "effort");
        if (slot >= 0 && element->attr[slot] != EX_NONE)
            equate(ck, infer_in(ck, element->attr[slot], "effort"), effort,
                   "the law gives an effort of %s, its bond carries %s");
        slot = bg_type_attr_index(type, "flow");
        if (slot >= 0 && element->attr[slot] != EX_NONE)
            equate(ck, infer_in(ck, element->attr[slot], "flow"), flow,
                   "the law gives a flow of %s, its bond carries %s");
        break;
    case BG_CAUSAL_PASS:   /* e1 = n e2 */
    case BG_CAUSAL_SWAP: { /* e1 = r f2 */
        if (element->n_ports != 2) break;
        slot = bg_type_attr_index(type, "modulus");
        if (slot < 0) break;
        Aff modulus = infer_in(ck, element->attr[slot], NULL);
        int other = element->ports[1];
        Aff across = type->causal == BG_CAUSAL_PASS ? effort_form(ck, other) : flow_form(ck, other);
        equate(ck, combine(modulus, across, 2), effort,
               type->causal == BG_CAUSAL_PASS
                   ? "the modulus gives port 1 an effort of %s, its bond carries %s"
                   : "the modulus gives port 1 an effort of %s, its bond carries %s");
        break;
    }
    default: break; /* junctions are merged; types this check does not know are not checked */
    }
    ck->element = NULL;
}

/* Every equation of the graph. The order decides which side of a conflict is reported: the
 * one-port laws come first, since each fixes its bond's domain from its own parameters; the
 * two-ports, which relate two domains, next; then the integrals, signals and parameters,
 * whose sums learn the least. */
static void check_all(Check *ck)
{
    BgGraph *g = ck->g;
    char label[160];
    for (int two_ports = 0; two_ports < 2; two_ports++)
        for (int i = 0; i < g->n_elements; i++) {
            BgCausalPattern causal = g->elements[i].type->causal;
            if ((causal == BG_CAUSAL_PASS || causal == BG_CAUSAL_SWAP) == two_ports)
                check_element(ck, &g->elements[i]);
        }
    for (int i = 0; i < g->n_states; i++) {
        const BgState *state = &g->states[i];
        if (state->kind != BG_STATE_INTEGRAL) continue;
        snprintf(label, sizeof label, "integral '%s'", state->name);
        ck->owner = label, ck->loc = state->loc;
        ck->attr = "rate";
        Aff rate = infer(ck, state->rate);
        ck->attr = NULL;
        equate(ck, combine(rate, known(dim_second), 2), slot_form(ck, state->var),
               "the rate integrates to %s, the state is %s");
        ck->attr = "init";
        equate(ck, infer(ck, state->init), slot_form(ck, state->var),
               "the initial value is %s, the state is %s");
        ck->attr = NULL;
    }
    for (int i = 0; i < g->n_signals; i++) {
        const BgSignal *signal = &g->signals[i];
        snprintf(label, sizeof label, "%s '%s'", signal->is_output ? "output" : "signal",
                 signal->name);
        ck->owner = label, ck->attr = NULL, ck->loc = signal->loc;
        equate(ck, infer(ck, signal->value), slot_form(ck, signal->var),
               "the value is %s, where it is used it is %s");
    }
    for (int k = 0; k < g->n_params; k++) {
        const BgParam *param = &g->params[g->param_order[k]];
        snprintf(label, sizeof label, "parameter '%s'", param->name);
        ck->owner = label, ck->attr = NULL, ck->loc = param->loc;
        equate(ck, infer(ck, param->value), slot_form(ck, param->var),
               "the value is %s, the unit says %s");
    }
}

/* A parameter's unit: its dimension, or an error (a bad string, a scale that would need the
 * value rescaled). 0 or -1. */
static int param_unit(Check *ck, const BgParam *param)
{
    BgDim dim;
    double scale;
    char error[160];
    if (bg_unit_parse(param->unit, &dim, &scale, error, sizeof error) < 0) {
        bg_error_at(ck->diags, BG_ERR_UNITS, BG_STAGE_LOAD, param->loc,
                    "parameter '%s': unit '%s': %s", param->name, param->unit, error);
        return -1;
    }
    if (fabs(scale - 1) > 1e-12) {
        char si[128];
        bg_dim_format(&dim, si, sizeof si);
        bg_error_at(ck->diags, BG_ERR_UNITS, BG_STAGE_LOAD, param->loc,
                    "parameter '%s': unit '%s' is %g %s: values are read in SI units, so give "
                    "the value in %s",
                    param->name, param->unit, scale, si, si);
        return -1;
    }
    ck->dim[param->var] = dim;
    ck->known[param->var] = 1;
    return 0;
}

/* A unit given to a signal, an output or an integral: its variable's dimension, known. */
static int declared_unit(Check *ck, const BgUnitDecl *decl)
{
    BgDim dim;
    double scale;
    char error[160];
    int var = bg_names_get(ck->g->names, decl->name);
    if (var < 0) return 0; /* the name's own error is reported elsewhere */
    if (bg_unit_parse(decl->unit, &dim, &scale, error, sizeof error) < 0)
        return bg_error_at(ck->diags, BG_ERR_UNITS, BG_STAGE_LOAD, decl->loc, "'%s': unit '%s': %s",
                           decl->name, decl->unit, error);
    if (fabs(scale - 1) > 1e-12) {
        char si[128];
        bg_dim_format(&dim, si, sizeof si);
        return bg_error_at(ck->diags, BG_ERR_UNITS, BG_STAGE_LOAD, decl->loc,
                           "'%s': unit '%s' is %g %s: values are in SI units, so give it in %s",
                           decl->name, decl->unit, scale, si, si);
    }
    ck->dim[var] = dim;
    ck->known[var] = 1;
    return 0;
}

/* What the check learned, for bg_graph_unit: the file's spelling where it gives one, else the
 * dimension found. Nothing when out of memory (the units are for reading only). */
static void keep_units(Check *ck)
{
    BgGraph *g = ck->g;
    const char **units = bg_arena_alloc(g->arena, ((size_t)g->n_vars + 1) * sizeof *units);
    if (!units) return;
    for (int var = 0; var < g->n_vars; var++) {
        units[var] = NULL;
        if (!ck->known[var]) continue;
        char text[128];
        bg_dim_format(&ck->dim[var], text, sizeof text);
        units[var] = bg_arena_strdup(g->arena, text);
    }
    for (int p = 0; p < g->n_params; p++)
        if (g->params[p].unit) units[g->params[p].var] = g->params[p].unit;
    if (g->var_time >= 0 && g->var_time < g->n_vars) units[g->var_time] = "s";
    for (int k = 0; g->build && k < g->build->n_units; k++) {
        int var = bg_names_get(g->names, g->build->units[k].name);
        if (var >= 0 && var < g->n_vars)
            units[var] = bg_arena_strdup(g->arena, g->build->units[k].unit);
    }
    g->var_units = units;
}

int bg_graph_unit(const BgGraph *g, const char *name, char *out, size_t size)
{
    if (size) out[0] = '\0';
    if (!g || !name || !g->var_units || !g->names) return 0;
    int var = strcmp(name, "t") == 0 ? g->var_time : bg_names_get(g->names, name);
    if (var < 0) {
        /* the energy audit's columns of a run (bg_model_column_name) */
        const char *unit = strcmp(name, "H") == 0 || strcmp(name, "E_err") == 0 ? "J"
                           : strcmp(name, "P_supply") == 0 || strcmp(name, "P_diss") == 0 ||
                                   strncmp(name, "P_", 2) == 0
                               ? "W"
                               : NULL;
        if (!unit) return 0;
        int length = snprintf(out, size, "%s", unit);
        return length < 0 ? 0 : length;
    }
    if (var >= g->n_vars || !g->var_units[var]) return 0;
    int length = snprintf(out, size, "%s", g->var_units[var]);
    return length < 0 ? 0 : length;
}

int bg_units_check(BgGraph *g, BgDiags *diags)
{
    int any = g->build && g->build->n_units > 0;
    for (int p = 0; p < g->n_params && !any; p++) any = g->params[p].unit != NULL;
    if (!any) return 0;
    Check ck = {.g = g, .diags = diags};
    ck.dim = bg_calloc((size_t)g->n_vars + 1, sizeof *ck.dim);
    ck.known = bg_calloc((size_t)g->n_vars + 1, 1);
    ck.root = bg_calloc((size_t)g->n_bonds + 1, sizeof *ck.root);
    if (!ck.dim || !ck.known || !ck.root) {
        bg_free(ck.dim), bg_free(ck.known), bg_free(ck.root);
        return bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_LOAD, (BgLoc){g->file, 0},
                           "out of memory");
    }
    int failed = 0;
    for (int p = 0; p < g->n_params; p++)
        if (g->params[p].unit && param_unit(&ck, &g->params[p]) < 0) failed = 1;
    for (int k = 0; g->build && k < g->build->n_units; k++)
        if (declared_unit(&ck, &g->build->units[k]) < 0) failed = 1;
    /* a junction's bonds share effort and flow */
    for (int b = 0; b < g->n_bonds; b++) ck.root[b] = b;
    for (int i = 0; i < g->n_elements; i++) {
        const BgElement *element = &g->elements[i];
        if (element->type->causal != BG_CAUSAL_ONE_EFFORT_IN &&
            element->type->causal != BG_CAUSAL_ONE_FLOW_IN)
            continue;
        for (int port = 1; port < element->n_ports; port++) {
            int a = find_root(&ck, element->ports[0]), b = find_root(&ck, element->ports[port]);
            if (a != b) ck.root[b] = a;
        }
    }
    /* each pass learns at least one dimension or ends the loop (a parameter whose unit was
     * refused is an unknown); a graph in file order learns in a few passes, and the cap keeps
     * a pathological order linear: what is not learned by then is not checked */
    for (int pass = 0; pass < MAX_PASSES; pass++) {
        ck.learned = 0;
        check_all(&ck);
        if (ck.learned == 0) break;
    }
    ck.check = 1;
    check_all(&ck);
    keep_units(&ck);
    bg_free(ck.dim), bg_free(ck.known), bg_free(ck.root);
    return failed || ck.errors ? -1 : 0;
}
