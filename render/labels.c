/* Labels as the paper writes them: names with their Greek letters, expressions in
 * mathematical notation rather than in the file's ASCII (α2²/(2Jt), −sin(φ)/β, ½α1²).
 *
 * The text is for reading only (ex_print is the form that parses back), so parentheses follow
 * mathematics: a + (b + c) prints as a + b + c, and a + (−b) as a − b. The output is UTF-8;
 * SVG carries it as is and the PNG and PDF renderers draw it with a font that has Greek. */
#include <math.h>
#include <string.h>

#include "render.h"

#define PI 3.14159265358979323846

static void append_bytes(BgBuf *buf, const char *text, size_t length)
{
    bg_buf_append_n(buf, text, length);
}

/* A piece between underscores: its leading letters may spell a Greek letter, digits after
 * them stay (alpha12 -> α12). */
static void append_piece(BgBuf *buf, const char *piece, size_t length, int with_greek)
{
    size_t letters = length;
    while (letters > 0 && piece[letters - 1] >= '0' && piece[letters - 1] <= '9') letters--;
    const ExGreekLetter *greek =
        letters > 0 && with_greek ? ex_greek_letter(piece, letters) : NULL;
    if (greek) {
        bg_buf_append(buf, greek->utf8);
        append_bytes(buf, piece + letters, length - letters);
        return;
    }
    append_bytes(buf, piece, length);
}

void bg_render_name(BgBuf *buf, const char *name, int with_greek)
{
    if (!name) return;
    const char *dot = strrchr(name, '.');
    if (dot && dot[1]) name = dot + 1;
    if (name[0] == '_') { /* no base to hang a subscript on: as written */
        append_piece(buf, name, strlen(name), with_greek);
        return;
    }
    int first = 1;
    for (;;) {
        const char *underscore = strchr(name, '_');
        size_t length = underscore ? (size_t)(underscore - name) : strlen(name);
        /* a piece after an underscore is a subscript (k_w: k with subscript w), marked for
         * the label writer; a name that starts with one, or an empty piece, keeps it */
        int subscript = !first && length > 0;
        if (subscript) bg_buf_append(buf, BG_RENDER_SUB_START);
        append_piece(buf, name, length, with_greek);
        if (subscript) bg_buf_append(buf, BG_RENDER_SUB_END);
        if (!underscore) return;
        if (underscore[1] == '\0' || underscore[1] == '_') bg_buf_append(buf, "_");
        first = 0;
        name = underscore + 1;
    }
}

/* Each dot-separated component through bg_render_name: a plot has no clusters to say what the
 * prefix was, so it stays (board.alpha1 -> board.α1). */
char *bg_render_name_text(const char *name, int with_greek)
{
    BgBuf buf = {0};
    if (!name) name = "";
    for (;;) {
        const char *dot = strchr(name, '.');
        size_t length = dot ? (size_t)(dot - name) : strlen(name);
        char component[256];
        if (length >= sizeof component) { /* no name a reader reads: as written */
            bg_buf_append_n(&buf, name, length);
        } else {
            memcpy(component, name, length);
            component[length] = '\0';
            bg_render_name(&buf, component, with_greek);
        }
        if (!dot) break;
        bg_buf_append(&buf, ".");
        name = dot + 1;
    }
    return bg_buf_take(&buf);
}

/* ---- Expressions ----------------------------------------------------------------------- */

/* How tightly a printed form holds together. */
enum { PREC_SUM = 1, PREC_PRODUCT, PREC_NEG, PREC_POWER, PREC_ATOM };

#define MAX_DEPTH 48 /* deeper than this is no label anyone reads */

typedef struct {
    const BgGraph *graph;
    const ExPool *pool;
    BgBuf *buf;
    int with_greek; /* 0: names as written (bond render --no-greek) */
} Printer;

static const ExNodeData *node_data(const Printer *printer, ExNode node, ExNodeData *copy)
{
    return ex_node(printer->pool, node, copy);
}

static int is_const(const Printer *printer, ExNode node, double value)
{
    ExNodeData data_copy;
    const ExNodeData *data = node_data(printer, node, &data_copy);
    return data && data->op == EX_CONST && data->value == value;
}

static int prec(const Printer *printer, ExNode node)
{
    ExNodeData data_copy;
    const ExNodeData *data = node_data(printer, node, &data_copy);
    if (!data) return PREC_ATOM;
    switch (data->op) {
    case EX_CONST: return signbit(data->value) ? PREC_NEG : PREC_ATOM;
    case EX_NEG: return PREC_NEG;
    case EX_ADD:
    case EX_SUB: return PREC_SUM;
    case EX_MUL:
    case EX_DIV: return PREC_PRODUCT;
    case EX_POW: {
        /* x^0.5 is drawn √x: an atom when x is one */
        ExNodeData exponent_copy;
        const ExNodeData *exponent = node_data(printer, data->b, &exponent_copy);
        if (exponent && exponent->op == EX_CONST && exponent->value == 0.5)
            return prec(printer, data->a) == PREC_ATOM ? PREC_ATOM : PREC_POWER;
        return PREC_POWER;
    }
    default: return PREC_ATOM;
    }
}

/* Whether the drawn form begins with a digit: then a constant factor before it needs a sign
 * (2·3x, not 23x). */
static int starts_with_digit(const Printer *printer, ExNode node)
{
    for (int depth = 0; depth < MAX_DEPTH; depth++) {
        ExNodeData data_copy;
        const ExNodeData *data = node_data(printer, node, &data_copy);
        if (!data) return 0;
        if (data->op == EX_CONST) return isfinite(data->value) && !signbit(data->value);
        if ((data->op == EX_MUL || data->op == EX_DIV) && prec(printer, data->a) >= PREC_PRODUCT)
            node = data->a;
        else if (data->op == EX_POW && prec(printer, data->a) == PREC_ATOM &&
                 !is_const(printer, data->b, 0.5))
            node = data->a;
        else
            return 0;
    }
    return 0;
}

/* p·π/q for small p, q (pi/2 is stored as 1.5707963267948966). */
static int format_pi_multiple(double value, char *out, size_t size)
{
    if (value == 0 || !isfinite(value) || value == floor(value)) return 0;
    for (int q = 1; q <= 12; q++) {
        double p = round(value * q / PI);
        if (p == 0 || fabs(p) > 24 || fabs(value - p * PI / q) > 1e-12 * fabs(value)) continue;
        const char *sign = p < 0 ? "−" : "";
        p = fabs(p);
        char numerator[32];
        if (p == 1)
            snprintf(numerator, sizeof numerator, "π");
        else
            snprintf(numerator, sizeof numerator, "%gπ", p);
        if (q == 1)
            snprintf(out, size, "%s%s", sign, numerator);
        else
            snprintf(out, size, "%s%s/%d", sign, numerator, q);
        return 1;
    }
    return 0;
}

static void append_number(Printer *printer, double value)
{
    char text[64];
    if (format_pi_multiple(value, text, sizeof text)) {
        bg_buf_append(printer->buf, text);
        return;
    }
    if (isnan(value)) {
        bg_buf_append(printer->buf, "NaN");
        return;
    }
    if (isinf(value)) {
        bg_buf_append(printer->buf, value > 0 ? "∞" : "−∞");
        return;
    }
    snprintf(text, sizeof text, "%.6g", fabs(value));
    /* the decimal point of the C locale, whatever the process's locale */
    for (char *c = text; *c; c++)
        if (*c == ',') *c = '.';
    if (signbit(value)) bg_buf_append(printer->buf, "−");
    bg_buf_append(printer->buf, text);
}

static void append_var(Printer *printer, int var)
{
    const BgGraph *graph = printer->graph;
    if (var < 0 || var >= graph->n_vars) {
        bg_buf_append(printer->buf, "?");
        return;
    }
    const BgVar *v = &graph->vars[var];
    switch (v->kind) {
    case BG_VAR_EFFORT:
    case BG_VAR_FLOW:
        bg_buf_printf(printer->buf, "%s(%s)", v->kind == BG_VAR_EFFORT ? "e" : "f",
                      graph->bonds[v->index].id);
        break;
    default: bg_render_name(printer->buf, bg_var_name(graph, var), printer->with_greek); break;
    }
}

/* An integer exponent in superscript digits: x², x⁻¹. 0 if the exponent is not one. */
static int append_superscript(Printer *printer, ExNode exponent)
{
    static const char *const digits[10] = {"⁰", "¹", "²", "³", "⁴", "⁵", "⁶", "⁷", "⁸", "⁹"};
    ExNodeData data_copy;
    const ExNodeData *data = node_data(printer, exponent, &data_copy);
    if (!data || data->op != EX_CONST) return 0;
    double value = data->value;
    if (value != floor(value) || fabs(value) > 999) return 0;
    char text[16];
    snprintf(text, sizeof text, "%d", (int)fabs(value));
    if (value < 0) bg_buf_append(printer->buf, "⁻");
    for (const char *c = text; *c; c++) bg_buf_append(printer->buf, digits[*c - '0']);
    return 1;
}

static void print_node(Printer *printer, ExNode node, int depth);

static void print_operand(Printer *printer, ExNode node, int parens, int depth)
{
    if (parens) bg_buf_append(printer->buf, "(");
    print_node(printer, node, depth);
    if (parens) bg_buf_append(printer->buf, ")");
}

/* The operand of a negation, or of a negative constant, drawn without its minus. */
static void print_negated(Printer *printer, ExNode node, int depth)
{
    ExNodeData data_copy;
    const ExNodeData *data = node_data(printer, node, &data_copy);
    if (data->op == EX_CONST) {
        append_number(printer, -data->value);
        return;
    }
    print_operand(printer, data->a, prec(printer, data->a) <= PREC_SUM, depth);
}

static void print_call(Printer *printer, const char *name, const ExNodeData *data, int depth)
{
    bg_buf_append(printer->buf, name);
    bg_buf_append(printer->buf, "(");
    print_node(printer, data->a, depth);
    if (data->b != EX_NONE) {
        bg_buf_append(printer->buf, ", ");
        print_node(printer, data->b, depth);
    }
    bg_buf_append(printer->buf, ")");
}

static void print_node(Printer *printer, ExNode node, int depth)
{
    ExNodeData data_copy;
    const ExNodeData *data = node_data(printer, node, &data_copy);
    if (!data) {
        bg_buf_append(printer->buf, "?");
        return;
    }
    if (depth > MAX_DEPTH) {
        bg_buf_append(printer->buf, "…");
        return;
    }
    depth++;
    int prec_a = data->a != EX_NONE ? prec(printer, data->a) : PREC_ATOM;
    int prec_b = data->b != EX_NONE ? prec(printer, data->b) : PREC_ATOM;
    switch (data->op) {
    case EX_CONST: append_number(printer, data->value); break;
    case EX_VAR: append_var(printer, data->var); break;
    case EX_NEG:
        bg_buf_append(printer->buf, "−");
        print_operand(printer, data->a, prec_a <= PREC_SUM || prec_a == PREC_NEG, depth);
        break;
    case EX_ADD:
    case EX_SUB: {
        print_node(printer, data->a, depth);
        int negative_b = prec_b == PREC_NEG; /* a + (−b) is a − b */
        if (negative_b && data->op == EX_ADD) {
            bg_buf_append(printer->buf, " − ");
            print_negated(printer, data->b, depth);
        } else {
            bg_buf_append(printer->buf, data->op == EX_ADD ? " + " : " − ");
            print_operand(printer, data->b,
                          data->op == EX_SUB && (prec_b <= PREC_SUM || negative_b), depth);
        }
        break;
    }
    case EX_MUL: {
        int parens_b = prec_b == PREC_SUM || prec_b == PREC_NEG;
        if (is_const(printer, data->a, 0.5)) {
            bg_buf_append(printer->buf, "½");
        } else {
            ExNodeData a_copy;
            const ExNodeData *a = node_data(printer, data->a, &a_copy);
            print_operand(printer, data->a, prec_a < PREC_PRODUCT, depth);
            /* a constant factor is written before the rest without a sign: 2Jt */
            int juxtapose = a->op == EX_CONST && !signbit(a->value) &&
                            (parens_b || !starts_with_digit(printer, data->b));
            if (!juxtapose) bg_buf_append(printer->buf, "·");
        }
        print_operand(printer, data->b, parens_b, depth);
        break;
    }
    case EX_DIV:
        /* the paper's ½α1²: halves, thirds and quarters of a product as a leading fraction */
        if (prec_a >= PREC_PRODUCT && !starts_with_digit(printer, data->a)) {
            static const char *const fractions[] = {NULL, NULL, "½", "⅓", "¼"};
            ExNodeData b_copy;
            const ExNodeData *b = node_data(printer, data->b, &b_copy);
            if (b->op == EX_CONST && b->value >= 2 && b->value <= 4 &&
                b->value == floor(b->value)) {
                bg_buf_append(printer->buf, fractions[(int)b->value]);
                print_node(printer, data->a, depth);
                break;
            }
        }
        print_operand(printer, data->a, prec_a < PREC_PRODUCT, depth);
        bg_buf_append(printer->buf, "/");
        print_operand(printer, data->b, prec_b <= PREC_NEG, depth);
        break;
    case EX_POW:
        if (is_const(printer, data->b, 0.5)) {
            bg_buf_append(printer->buf, "√");
            print_operand(printer, data->a, prec_a != PREC_ATOM, depth);
            break;
        }
        print_operand(printer, data->a, prec_a != PREC_ATOM, depth);
        if (!append_superscript(printer, data->b)) {
            bg_buf_append(printer->buf, "^");
            print_operand(printer, data->b, prec_b != PREC_ATOM, depth);
        }
        break;
    case EX_SQRT:
        bg_buf_append(printer->buf, "√");
        print_operand(printer, data->a, prec_a != PREC_ATOM, depth);
        break;
    case EX_ABS:
        bg_buf_append(printer->buf, "|");
        print_node(printer, data->a, depth);
        bg_buf_append(printer->buf, "|");
        break;
    case EX_LOG: print_call(printer, "ln", data, depth); break;
    default: print_call(printer, ex_op_name((ExOp)data->op), data, depth); break;
    }
}

void bg_render_expr(BgBuf *buf, const BgGraph *graph, ExNode node, int with_greek)
{
    Printer printer = {graph, graph->pool, buf, with_greek};
    print_node(&printer, node, 0);
}
