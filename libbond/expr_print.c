/* The printers: nodes -> text that parses back to the same nodes, and nodes -> LaTeX; names
 * with their Greek letters. */
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "expr_pool.h"

/* ---- Printing ----------------------------------------------------------------------------- */

/* How one operator node is written: open, operand a, middle, operand b, close, with the
 * operands in parentheses when paren_a / paren_b say so. */
typedef struct {
    const char *open, *middle, *close;
    int paren_a, paren_b;
} Layout;

typedef struct {
    void (*layout)(const ExPool *pool, ExNode node, Layout *layout);
    void (*leaf)(const ExPool *pool, ExNode node, ExNameFn name, void *user, BgBuf *buf);
    const char *paren_open, *paren_close;
    const char *if_open, *if_close; /* if(c, a, b): the three-operand form of a sum of EX_IFs */
} PrintStyle;

typedef struct {
    ExNode node;
    int stage; /* 0: nothing written; 1: operand a written; 2: operand b written */
    int paren;
} PrintFrame;

static int push_frame(PrintFrame **frames, int *capacity, int *count, ExNode node, int paren)
{
    if (bg_grow(frames, capacity, *count + 1, sizeof **frames) < 0) return -1;
    (*frames)[(*count)++] = (PrintFrame){node, 0, paren};
    return 0;
}

/* 1 with parts = (c, a, b) if node is if(c, a, b) as ex_if builds it: IF(c, a) + IF(not(c), b). */
static int if_parts(const ExPool *pool, ExNode node, ExNode parts[3])
{
    if (node_op(pool, node) != EX_ADD) return 0;
    const NodeRecord *sum = &REC(pool, node);
    if (node_op(pool, sum->a) != EX_IF || node_op(pool, sum->b) != EX_IF) return 0;
    const NodeRecord *taken = &REC(pool, sum->a), *other = &REC(pool, sum->b);
    if (node_op(pool, other->a) != EX_NOT || first_operand(pool, other->a) != taken->a) return 0;
    parts[0] = taken->a;
    parts[1] = taken->b;
    parts[2] = other->b;
    return 1;
}

static char *print_with(const ExPool *pool, ExNode root, const PrintStyle *style, ExNameFn name,
                        void *user)
{
    if (!pool || !valid_node(pool, root)) return NULL;
    BgBuf buf = {0};
    PrintFrame *frames = NULL;
    int capacity = 0, count = 0;
    if (push_frame(&frames, &capacity, &count, root, 0) < 0) return NULL;
    while (count > 0 && !buf.failed) {
        PrintFrame *frame = &frames[count - 1];
        const ExNodeData data_copy = unpack(&REC(pool, frame->node)), *data = &data_copy;
        int arity = ex_op_arities[data->op];
        if (arity == 0) {
            if (frame->paren) bg_buf_append(&buf, style->paren_open);
            style->leaf(pool, frame->node, name, user, &buf);
            if (frame->paren) bg_buf_append(&buf, style->paren_close);
            count--;
            continue;
        }
        ExNode parts[3];
        if (if_parts(pool, frame->node, parts)) {
            static const char *const separators[3] = {"", ", ", ", "};
            if (frame->stage == 0) {
                if (frame->paren) bg_buf_append(&buf, style->paren_open);
                bg_buf_append(&buf, style->if_open);
            }
            if (frame->stage < 3) {
                bg_buf_append(&buf, separators[frame->stage]);
                ExNode part = parts[frame->stage++];
                if (push_frame(&frames, &capacity, &count, part, 0) < 0) buf.failed = 1;
            } else {
                bg_buf_append(&buf, style->if_close);
                if (frame->paren) bg_buf_append(&buf, style->paren_close);
                count--;
            }
            continue;
        }
        Layout layout;
        style->layout(pool, frame->node, &layout);
        if (frame->stage == 0) {
            if (frame->paren) bg_buf_append(&buf, style->paren_open);
            bg_buf_append(&buf, layout.open);
            frame->stage = 1;
            if (push_frame(&frames, &capacity, &count, data->a, layout.paren_a) < 0) buf.failed = 1;
        } else if (frame->stage == 1 && arity == 2) {
            bg_buf_append(&buf, layout.middle);
            frame->stage = 2;
            if (push_frame(&frames, &capacity, &count, data->b, layout.paren_b) < 0) buf.failed = 1;
        } else {
            bg_buf_append(&buf, layout.close);
            if (frame->paren) bg_buf_append(&buf, style->paren_close);
            count--;
        }
    }
    bg_free(frames);
    return bg_buf_take(&buf);
}

/* Text precedence: how tightly a node's printed form holds together. */
enum { PREC_OR = 1, PREC_AND, PREC_COMPARE, PREC_SUM, PREC_PRODUCT, PREC_NEG, PREC_POWER, PREC_ATOM };

static int text_prec(const ExPool *pool, ExNode node)
{
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    switch (data->op) {
    case EX_CONST: return signbit(data->value) && !isnan(data->value) ? PREC_NEG : PREC_ATOM;
    case EX_NEG: return PREC_NEG;
    case EX_ADD: {
        ExNode parts[3];
        return if_parts(pool, node, parts) ? PREC_ATOM : PREC_SUM;
    }
    case EX_SUB: return PREC_SUM;
    case EX_MUL:
    case EX_DIV: return PREC_PRODUCT;
    case EX_POW: return PREC_POWER;
    case EX_AND: return PREC_AND;
    case EX_OR: return PREC_OR;
    default: return ex_op_is_comparison(data->op) ? PREC_COMPARE : PREC_ATOM;
    }
}

/* The parenthesization mirrors the parser, so that the text reads back to the same tree:
 * left operands of + - * / are bare when they bind at least as tightly (left-associative),
 * right operands need strictly tighter binding, a ^ base must be an atom, and a negative
 * right operand is always wrapped (x*(-2), x^(-2)) because that is how people write it. */
/* 1 if the text of node, printed bare, begins with the number 0 (its leftmost leaf down the
 * operands of products, quotients and powers is the constant 0). */
static int starts_with_zero(const ExPool *pool, ExNode node)
{
    for (;;) {
        const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
        if (data->op == EX_CONST) return data->value == 0;
        if (data->op != EX_MUL && data->op != EX_DIV && data->op != EX_POW) return 0;
        node = data->a;
    }
}

static int prec_of_logic(int op)
{
    return op == EX_AND ? PREC_AND : PREC_OR;
}

static void text_layout(const ExPool *pool, ExNode node, Layout *layout)
{
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    int op = data->op;
    int prec_a = text_prec(pool, data->a);
    int prec_b = data->b != EX_NONE ? text_prec(pool, data->b) : PREC_ATOM;
    *layout = (Layout){"", "", "", 0, 0};
    switch (op) {
    case EX_NEG:
        /* -a*b is printed bare: the parser reads it as (-a)*b, which ex_mul turns back
         * into -(a*b). Only a sum (or a stray negation) needs parentheses, and a product
         * that starts with a zero: -0 is the constant 0, so -(0/0) would come back as 0/0. */
        layout->open = "-";
        layout->paren_a = prec_a <= PREC_SUM || prec_a == PREC_NEG || starts_with_zero(pool, data->a);
        break;
    case EX_ADD:
    case EX_SUB:
        layout->middle = op == EX_ADD ? " + " : " - ";
        layout->paren_a = prec_a < PREC_SUM;
        layout->paren_b = prec_b <= PREC_SUM || prec_b == PREC_NEG;
        break;
    case EX_LT:
    case EX_LE:
    case EX_GT:
    case EX_GE:
    case EX_EQ:
    case EX_NE: {
        static const char *const middles[] = {" < ", " <= ", " > ", " >= ", " == ", " != "};
        layout->middle = middles[op - EX_LT];
        layout->paren_a = prec_a <= PREC_COMPARE; /* comparisons do not chain */
        layout->paren_b = prec_b <= PREC_COMPARE;
        break;
    }
    case EX_AND:
    case EX_OR:
        layout->middle = op == EX_AND ? " and " : " or ";
        layout->paren_a = prec_a < prec_of_logic(op);
        layout->paren_b = prec_b <= prec_of_logic(op);
        break;
    case EX_IF: /* alone (the other branch 0) */
        *layout = (Layout){"if(", ", ", ", 0)", 0, 0};
        break;
    case EX_MUL:
    case EX_DIV:
        layout->middle = op == EX_MUL ? "*" : "/";
        layout->paren_a = prec_a < PREC_PRODUCT;
        layout->paren_b = prec_b <= PREC_NEG;
        break;
    case EX_POW:
        layout->middle = "^";
        layout->paren_a = prec_a < PREC_ATOM;
        layout->paren_b = prec_b < PREC_POWER;
        break;
    default: /* functions */
        layout->open = ex_op_call_open[op];
        layout->middle = ", ";
        layout->close = ")";
        break;
    }
}

static void text_leaf(const ExPool *pool, ExNode node, ExNameFn name, void *user, BgBuf *buf)
{
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    if (data->op == EX_CONST) {
        char number[64];
        ex_format_number(data->value, number, sizeof number);
        bg_buf_append(buf, number);
        return;
    }
    const char *text = name ? name(user, data->var) : NULL;
    if (text)
        bg_buf_append(buf, text);
    else
        bg_buf_printf(buf, "v%d", data->var);
}

char *ex_print(const ExPool *pool, ExNode node, ExNameFn name, void *user)
{
    static const PrintStyle style = {text_layout, text_leaf, "(", ")", "if(", ")"};
    return print_with(pool, node, &style, name, user);
}

/* ---- Measuring the text ------------------------------------------------------------------- */

/* The parser's depth counts the nesting of its unary-level reads (parse_unary): one for each
 * operand of + - * / and the comparisons, one more inside every parenthesis and call argument,
 * after a unary minus, and for an exponent. So of a piece of text two numbers say how deep it
 * reads: first, the depth of its first unary operand (the one a '-' written before it
 * applies to: -a*b reads (-a)*b), and deep, the largest over all its operands. Parentheses
 * make any piece one operand one level deeper. */
enum { MEASURE_CALL, MEASURE_NEG, MEASURE_POW, MEASURE_INFIX };

typedef struct {
    ExNode node;
    ExNode operands[3];
    uint8_t n_operands, stage, kind, parens; /* parens: bit k for operand k */
    int first, deep0, deep_rest; /* first and deep of operand 0, deep of the others */
} MeasureFrame;

int ex_print_measure(const ExPool *pool, ExNode root, int64_t max_written, int *depth,
                     int64_t *written)
{
    *depth = 0;
    *written = 0;
    if (!pool || !valid_node(pool, root)) return 0;
    /* most expressions are shallow: their walk allocates nothing */
    MeasureFrame small[32], *frames = small;
    int capacity = 32, count = 0;
    int first = 0, deep = 0; /* of the piece just measured */
    ExNode next = root;      /* a node to start on, or EX_NONE when a piece is done */
    for (;;) {
        if (next != EX_NONE) {
            if (++*written > max_written) break;
            const ExNodeData data_copy = unpack(&REC(pool, next)), *data = &data_copy;
            if (ex_op_arities[data->op] == 0) {
                /* a negative constant is written -2: a minus and a number */
                first = deep = data->op == EX_CONST && signbit(data->value) && !isnan(data->value) ? 2 : 1;
                next = EX_NONE;
            } else {
                if (count == capacity) {
                    MeasureFrame *grown = bg_malloc(2 * (size_t)capacity * sizeof *grown);
                    if (!grown) {
                        if (frames != small) bg_free(frames);
                        return -1;
                    }
                    memcpy(grown, frames, (size_t)count * sizeof *grown);
                    if (frames != small) bg_free(frames);
                    frames = grown;
                    capacity *= 2;
                }
                MeasureFrame *frame = &frames[count++];
                *frame = (MeasureFrame){next, {data->a, data->b, EX_NONE}, 1, 0, MEASURE_CALL, 0,
                                        0, 0, 0};
                Layout layout;
                if (if_parts(pool, next, frame->operands)) {
                    frame->n_operands = 3;
                } else {
                    text_layout(pool, next, &layout);
                    frame->n_operands = (uint8_t)ex_op_arities[data->op];
                    frame->parens = (uint8_t)((layout.paren_a ? 1 : 0) | (layout.paren_b ? 2 : 0));
                    int op = data->op;
                    int infix = (op >= EX_ADD && op <= EX_DIV) || ex_op_is_comparison(op) ||
                                op == EX_AND || op == EX_OR;
                    frame->kind = op == EX_NEG   ? MEASURE_NEG
                                  : op == EX_POW ? MEASURE_POW
                                  : infix        ? MEASURE_INFIX
                                                 : MEASURE_CALL;
                }
                next = frame->operands[0];
                continue;
            }
        }
        if (count == 0) {
            *depth = deep;
            break;
        }
        MeasureFrame *frame = &frames[count - 1];
        if (frame->parens >> frame->stage & 1) first = deep = deep + 1;
        if (frame->stage == 0) {
            frame->first = first;
            frame->deep0 = deep;
        } else if (deep > frame->deep_rest) {
            frame->deep_rest = deep;
        }
        if (++frame->stage < frame->n_operands) {
            next = frame->operands[frame->stage];
            continue;
        }
        int deepest = frame->deep0 > frame->deep_rest ? frame->deep0 : frame->deep_rest;
        switch (frame->kind) {
        case MEASURE_CALL: first = deep = 1 + deepest; break;
        case MEASURE_NEG:
            first = 1 + frame->first;
            deep = first > frame->deep0 ? first : frame->deep0;
            break;
        case MEASURE_POW: /* the base is read before the '^', the exponent one level in */
            first = deep = (1 + frame->deep_rest > frame->deep0) ? 1 + frame->deep_rest : frame->deep0;
            break;
        default:
            first = frame->first;
            deep = deepest;
            break;
        }
        count--;
    }
    if (frames != small) bg_free(frames);
    return 0;
}

/* ---- LaTeX ---------------------------------------------------------------------------------- */

/* LaTeX is for reading, not for parsing back: parentheses follow mathematics (a + (b + c)
 * prints as a + b + c), fractions and exponents are boxes that need none. */
enum { LK_LOGIC, LK_SUM, LK_PRODUCT, LK_FRAC, LK_NEG, LK_POWER, LK_ATOM };

static int latex_kind(const ExPool *pool, ExNode node)
{
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    switch (data->op) {
    case EX_CONST: {
        if (isnan(data->value)) return LK_ATOM;
        if (signbit(data->value)) return LK_NEG;
        char number[64];
        ex_format_number(data->value, number, sizeof number);
        return strchr(number, 'e') ? LK_PRODUCT : LK_ATOM; /* 1.5 \cdot 10^{-7} */
    }
    case EX_NEG: return LK_NEG;
    case EX_ADD: {
        ExNode parts[3];
        return if_parts(pool, node, parts) ? LK_ATOM : LK_SUM;
    }
    case EX_SUB: return LK_SUM;
    case EX_AND:
    case EX_OR: return LK_LOGIC;
    case EX_MUL: return LK_PRODUCT;
    case EX_DIV: return LK_FRAC;
    case EX_POW:
    case EX_EXP: return LK_POWER; /* e^{x} */
    default: return ex_op_is_comparison(data->op) ? LK_LOGIC : LK_ATOM;
    }
}

/* Whether the LaTeX of node begins with a digit, so that juxtaposing it after a factor would
 * merge two numbers ("2 3" reads as 23): then the product needs \cdot. */
static int latex_starts_with_digit(const ExPool *pool, ExNode node)
{
    for (;;) {
        const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
        if (data->op == EX_CONST) return isfinite(data->value) && !signbit(data->value);
        if (data->op == EX_MUL && latex_kind(pool, data->a) != LK_SUM)
            node = data->a;
        else if (data->op == EX_POW && latex_kind(pool, data->a) == LK_ATOM)
            node = data->a;
        else
            return 0;
    }
}

static void latex_layout(const ExPool *pool, ExNode node, Layout *layout)
{
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    int kind_a = latex_kind(pool, data->a);
    int kind_b = data->b != EX_NONE ? latex_kind(pool, data->b) : LK_ATOM;
    *layout = (Layout){"", "", "", 0, 0};
    switch (data->op) {
    case EX_NEG:
        layout->open = "-";
        layout->paren_a = kind_a <= LK_SUM || kind_a == LK_NEG;
        break;
    case EX_ADD:
        layout->middle = " + ";
        layout->paren_a = kind_a == LK_LOGIC;
        layout->paren_b = kind_b == LK_NEG || kind_b == LK_LOGIC;
        break;
    case EX_SUB:
        layout->middle = " - ";
        layout->paren_a = kind_a == LK_LOGIC;
        layout->paren_b = kind_b <= LK_SUM || kind_b == LK_NEG;
        break;
    case EX_LT:
    case EX_LE:
    case EX_GT:
    case EX_GE:
    case EX_EQ:
    case EX_NE:
    case EX_AND:
    case EX_OR: {
        static const char *const middles[] = {" < ",      " \\leq ", " > ",      " \\geq ",
                                              " = ",      " \\neq ", " \\wedge ", " \\vee "};
        layout->middle = middles[data->op - EX_LT];
        layout->paren_a = kind_a == LK_LOGIC;
        layout->paren_b = kind_b == LK_LOGIC;
        break;
    }
    case EX_NOT: *layout = (Layout){"\\neg\\left(", "", "\\right)", 0, 0}; break;
    case EX_IF:
        *layout = (Layout){"\\operatorname{if}\\left(", ", ", ", 0\\right)", 0, 0};
        break;
    case EX_MUL:
        layout->paren_a = kind_a <= LK_SUM;
        layout->paren_b = kind_b <= LK_SUM || kind_b == LK_NEG;
        layout->middle =
            !layout->paren_b && latex_starts_with_digit(pool, data->b) ? " \\cdot " : " ";
        break;
    case EX_DIV: *layout = (Layout){"\\frac{", "}{", "}", 0, 0}; break;
    case EX_POW:
        layout->middle = "^{";
        layout->close = "}";
        layout->paren_a = kind_a != LK_ATOM;
        break;
    case EX_EXP: *layout = (Layout){"e^{", "", "}", 0, 0}; break;
    case EX_SQRT: *layout = (Layout){"\\sqrt{", "", "}", 0, 0}; break;
    case EX_ABS: *layout = (Layout){"\\left|", "", "\\right|", 0, 0}; break;
    default: {
        static const char *const opens[EX_N_OPS] = {
            [EX_SIN] = "\\sin\\left(",
            [EX_COS] = "\\cos\\left(",
            [EX_TAN] = "\\tan\\left(",
            [EX_ASIN] = "\\arcsin\\left(",
            [EX_ACOS] = "\\arccos\\left(",
            [EX_ATAN] = "\\arctan\\left(",
            [EX_SINH] = "\\sinh\\left(",
            [EX_COSH] = "\\cosh\\left(",
            [EX_TANH] = "\\tanh\\left(",
            [EX_LOG] = "\\ln\\left(",
            [EX_MIN] = "\\min\\left(",
            [EX_MAX] = "\\max\\left(",
            [EX_ATAN2] = "\\operatorname{atan2}\\left(",
        };
        layout->open = opens[data->op] ? opens[data->op] : "?(";
        layout->middle = ", ";
        layout->close = "\\right)";
        break;
    }
    }
}

static void latex_number(double value, BgBuf *buf)
{
    if (isnan(value)) {
        bg_buf_append(buf, "\\mathrm{NaN}");
        return;
    }
    if (isinf(value)) {
        bg_buf_append(buf, value > 0 ? "\\infty" : "-\\infty");
        return;
    }
    char number[64];
    ex_format_number(value, number, sizeof number);
    char *e = strchr(number, 'e');
    if (!e) {
        bg_buf_append(buf, number);
        return;
    }
    /* 1.5e-07 -> 1.5 \cdot 10^{-7}; 1e+20 -> 10^{20} */
    *e = '\0';
    const char *exponent = e + 1;
    int negative_exponent = *exponent == '-';
    if (*exponent == '+' || *exponent == '-') exponent++;
    while (exponent[0] == '0' && exponent[1]) exponent++;
    if (strcmp(number, "-1") == 0)
        bg_buf_append(buf, "-");
    else if (strcmp(number, "1") != 0)
        bg_buf_printf(buf, "%s \\cdot ", number);
    bg_buf_printf(buf, "10^{%s%s}", negative_exponent ? "-" : "", exponent);
}

static void latex_leaf(const ExPool *pool, ExNode node, ExNameFn name, void *user, BgBuf *buf)
{
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    if (data->op == EX_CONST) {
        latex_number(data->value, buf);
        return;
    }
    const char *text = name ? name(user, data->var) : NULL;
    char fallback[32];
    if (!text) {
        snprintf(fallback, sizeof fallback, "v%d", data->var);
        text = fallback;
    }
    if (text[0] == '\\' || text[0] == '{') { /* LaTeX already (see ex_print_latex) */
        bg_buf_append(buf, text);
        return;
    }
    char *latex = ex_latex_name(text);
    if (!latex) {
        buf->failed = 1; /* makes bg_buf_take report the failure */
        return;
    }
    bg_buf_append(buf, latex);
    bg_free(latex);
}

char *ex_print_latex(const ExPool *pool, ExNode node, ExNameFn name, void *user)
{
    static const PrintStyle style = {latex_layout, latex_leaf, "\\left(", "\\right)",
                                     "\\operatorname{if}\\left(", "\\right)"};
    return print_with(pool, node, &style, name, user);
}

/* Capitals without a LaTeX command of their own are the Latin letters they look like. */
static const ExGreekLetter greek_letters[] = {
    /* clang-format off */
    {"alpha", "α", "\\alpha"},
    {"beta", "β", "\\beta"},
    {"gamma", "γ", "\\gamma"},
    {"delta", "δ", "\\delta"},
    {"epsilon", "ε", "\\epsilon"},
    {"zeta", "ζ", "\\zeta"},
    {"eta", "η", "\\eta"},
    {"theta", "θ", "\\theta"},
    {"iota", "ι", "\\iota"},
    {"kappa", "κ", "\\kappa"},
    {"lambda", "λ", "\\lambda"},
    {"mu", "μ", "\\mu"},
    {"nu", "ν", "\\nu"},
    {"xi", "ξ", "\\xi"},
    {"omicron", "ο", "o"},
    {"pi", "π", "\\pi"},
    {"rho", "ρ", "\\rho"},
    {"sigma", "σ", "\\sigma"},
    {"tau", "τ", "\\tau"},
    {"upsilon", "υ", "\\upsilon"},
    {"phi", "φ", "\\phi"},
    {"chi", "χ", "\\chi"},
    {"psi", "ψ", "\\psi"},
    {"omega", "ω", "\\omega"},
    {"varepsilon", "ε", "\\varepsilon"},
    {"vartheta", "ϑ", "\\vartheta"},
    {"varpi", "ϖ", "\\varpi"},
    {"varrho", "ϱ", "\\varrho"},
    {"varsigma", "ς", "\\varsigma"},
    {"varphi", "φ", "\\varphi"},
    {"Alpha", "Α", "A"},
    {"Beta", "Β", "B"},
    {"Gamma", "Γ", "\\Gamma"},
    {"Delta", "Δ", "\\Delta"},
    {"Epsilon", "Ε", "E"},
    {"Zeta", "Ζ", "Z"},
    {"Eta", "Η", "H"},
    {"Theta", "Θ", "\\Theta"},
    {"Iota", "Ι", "I"},
    {"Kappa", "Κ", "K"},
    {"Lambda", "Λ", "\\Lambda"},
    {"Mu", "Μ", "M"},
    {"Nu", "Ν", "N"},
    {"Xi", "Ξ", "\\Xi"},
    {"Omicron", "Ο", "O"},
    {"Pi", "Π", "\\Pi"},
    {"Rho", "Ρ", "P"},
    {"Sigma", "Σ", "\\Sigma"},
    {"Tau", "Τ", "T"},
    {"Upsilon", "Υ", "\\Upsilon"},
    {"Phi", "Φ", "\\Phi"},
    {"Chi", "Χ", "X"},
    {"Psi", "Ψ", "\\Psi"},
    {"Omega", "Ω", "\\Omega"},
    /* clang-format on */
};

const ExGreekLetter *ex_greek_letter(const char *name, size_t length)
{
    for (size_t i = 0; i < sizeof greek_letters / sizeof greek_letters[0]; i++)
        if (strlen(greek_letters[i].name) == length && memcmp(greek_letters[i].name, name, length) == 0)
            return &greek_letters[i];
    return NULL;
}

static void latex_escaped(BgBuf *buf, const char *text, size_t length)
{
    char one[2] = {0, 0};
    for (size_t i = 0; i < length; i++) {
        char c = text[i];
        if (c && strchr("#$%&{}_", c)) {
            one[0] = c;
            bg_buf_append(buf, "\\");
            bg_buf_append(buf, one);
        } else if (c == '\\') {
            bg_buf_append(buf, "\\backslash{}");
        } else if (c == '^') {
            bg_buf_append(buf, "\\hat{}");
        } else if (c == '~') {
            bg_buf_append(buf, "\\sim{}");
        } else {
            one[0] = c;
            bg_buf_append(buf, one);
        }
    }
}

/* One piece of a name: a Greek letter, a number, a single letter, or upright text. */
static void latex_name_piece(BgBuf *buf, const char *piece, size_t length, int with_greek)
{
    const ExGreekLetter *greek = with_greek ? ex_greek_letter(piece, length) : NULL;
    if (greek) {
        bg_buf_append(buf, greek->latex);
        return;
    }
    int all_digits = 1;
    for (size_t i = 0; i < length; i++) all_digits &= ex_is_digit(piece[i]);
    if (length == 1 || all_digits) {
        latex_escaped(buf, piece, length);
        return;
    }
    bg_buf_append(buf, "\\mathrm{");
    latex_escaped(buf, piece, length);
    bg_buf_append(buf, "}");
}

/* base[digits][_sub[_sub...]] -> base_{digits,sub,...}: alpha1 -> \alpha_{1}, J_t -> J_{t},
 * x_ref -> x_{\mathrm{ref}}. */
static char *latex_name(const char *name, int with_greek)
{
    if (!name) return NULL;
    BgBuf buf = {0};
    size_t length = strlen(name);
    const char *underscore = strchr(name, '_');
    size_t base_length = underscore ? (size_t)(underscore - name) : length;
    if (base_length == 0) { /* "_x": no base to hang a subscript on */
        bg_buf_append(&buf, "\\mathrm{");
        latex_escaped(&buf, name, length);
        bg_buf_append(&buf, "}");
        return bg_buf_take(&buf);
    }
    size_t letters = base_length;
    while (letters > 0 && ex_is_digit(name[letters - 1])) letters--;
    if (letters == 0) letters = base_length; /* all digits: nothing to subscript */
    latex_name_piece(&buf, name, letters, with_greek);
    int n_subs = 0;
    if (letters < base_length) {
        bg_buf_append(&buf, "_{");
        latex_name_piece(&buf, name + letters, base_length - letters, with_greek);
        n_subs++;
    }
    for (const char *piece = underscore; piece && *piece;) {
        piece++; /* past '_' */
        const char *end = strchr(piece, '_');
        size_t piece_length = end ? (size_t)(end - piece) : strlen(piece);
        if (piece_length > 0) {
            bg_buf_append(&buf, n_subs ? "," : "_{");
            latex_name_piece(&buf, piece, piece_length, with_greek);
            n_subs++;
        }
        piece = end;
    }
    if (n_subs) bg_buf_append(&buf, "}");
    return bg_buf_take(&buf);
}

char *ex_latex_name(const char *name)
{
    return latex_name(name, 1);
}

char *ex_latex_name_plain(const char *name)
{
    return latex_name(name, 0);
}

