/* The parser: text -> nodes, by recursive descent with a depth limit; every failure names its
 * column. Names are looked up through the caller's resolver. */
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "expr_pool.h"

/* ---- Parsing ------------------------------------------------------------------------------ */

#define PARSE_MAX_DEPTH 200 /* nesting of parentheses, calls, unary minus and ^ */
/* Nodes the text of a parsed expression may spell out when printed (ex_print): sign, sat,
 * pulse and table repeat their argument, so nesting them grows the text exponentially. */
#define PARSE_MAX_WRITTEN ((int64_t)1 << 20)
#define QUOTE_MAX       64  /* longest name or number quoted in a message */

typedef struct {
    ExPool *pool;
    const char *text;
    size_t pos;
    ExResolveFn resolve;
    ExTableFn tables;
    void *user;
    ExError *err;
    int depth;
    int failed;
} Parser;

static void parse_fail(Parser *parser, size_t pos, const char *fmt, ...) BG_PRINTF(3, 4);

static void parse_fail(Parser *parser, size_t pos, const char *fmt, ...)
{
    if (parser->failed) return; /* the first problem is the one to report */
    parser->failed = 1;
    if (!parser->err) return;
    parser->err->column = pos > (size_t)INT32_MAX - 1 ? INT32_MAX : (int)pos + 1;
    va_list args;
    va_start(args, fmt);
    vsnprintf(parser->err->message, sizeof parser->err->message, fmt, args);
    va_end(args);
}

static void skip_space(Parser *parser)
{
    for (char c; (c = parser->text[parser->pos]) == ' ' || c == '\t' || c == '\n' || c == '\r';)
        parser->pos++;
}

static int quote_length(size_t length)
{
    return length > QUOTE_MAX ? QUOTE_MAX : (int)length;
}

static const char *quote_ellipsis(size_t length)
{
    return length > QUOTE_MAX ? "..." : "";
}

/* Reports whatever token sits at pos as unexpected. */
static void fail_unexpected(Parser *parser, size_t pos)
{
    const char *at = parser->text + pos;
    const unsigned char c = (unsigned char)at[0];
    size_t length;
    if (c == '\0') {
        parse_fail(parser, pos, "unexpected end of expression");
    } else if ((length = ex_number_length(at)) > 0) {
        parse_fail(parser, pos, "unexpected number '%.*s%s'", quote_length(length), at,
                   quote_ellipsis(length));
    } else if ((length = ex_name_length(at)) > 0) {
        parse_fail(parser, pos, "unexpected name '%.*s%s'", quote_length(length), at,
                   quote_ellipsis(length));
    } else if (strchr("()+-*/^,<>=!", c)) {
        parse_fail(parser, pos, "unexpected '%c'", c);
    } else if (c > ' ' && c < 0x7f) {
        parse_fail(parser, pos, "unexpected character '%c'", c);
    } else {
        /* Show a whole UTF-8 character (a pasted '−' or '·' is the usual culprit). */
        int sequence = c >= 0xc2 && c <= 0xdf   ? 2
                       : c >= 0xe0 && c <= 0xef ? 3
                       : c >= 0xf0 && c <= 0xf4 ? 4
                                                : 0;
        for (int i = 1; i < sequence; i++)
            if (((unsigned char)at[i] & 0xc0) != 0x80) sequence = 0;
        if (sequence)
            parse_fail(parser, pos, "unexpected character '%.*s'", sequence, at);
        else
            parse_fail(parser, pos, "unexpected byte 0x%02X", (unsigned)c);
    }
}

/* Reports the first byte outside ASCII, if any: names and operators are ASCII only, and a
 * pasted 'é' read as the end of a name would be reported as whatever came before it ("Ré" as
 * an unknown name 'R'). Returns 1 if it reported one. */
static int fail_non_ascii(Parser *parser)
{
    static const struct {
        const char *character, *instead;
    } lookalikes[] = {{"\xe2\x88\x92", "-"}, {"\xe2\x80\x93", "-"}, {"\xc2\xb7", "*"},
                      {"\xc3\x97", "*"},     {"\xe2\x8b\x85", "*"},     {"\xe2\x88\x97", "*"}};
    size_t pos = 0;
    while (parser->text[pos] && (unsigned char)parser->text[pos] < 0x80) pos++;
    if (!parser->text[pos]) return 0;
    const char *at = parser->text + pos;
    const unsigned char c = (unsigned char)at[0];
    int sequence = c >= 0xc2 && c <= 0xdf   ? 2
                   : c >= 0xe0 && c <= 0xef ? 3
                   : c >= 0xf0 && c <= 0xf4 ? 4
                                            : 0;
    for (int i = 1; i < sequence; i++)
        if (((unsigned char)at[i] & 0xc0) != 0x80) sequence = 0;
    if (!sequence) {
        parse_fail(parser, pos, "non-ASCII byte 0x%02X", (unsigned)c);
        return 1;
    }
    for (size_t i = 0; i < sizeof lookalikes / sizeof lookalikes[0]; i++)
        if (strncmp(at, lookalikes[i].character, (size_t)sequence) == 0) {
            parse_fail(parser, pos, "non-ASCII character '%.*s' (write '%s')", sequence, at,
                       lookalikes[i].instead);
            return 1;
        }
    parse_fail(parser, pos, "non-ASCII character '%.*s' (names are ASCII letters, digits and _)",
               sequence, at);
    return 1;
}

/* A number as an operand in a message: negative ones in parentheses where the sign would
 * read as an operator. */
static void quote_operand(char *out, size_t size, double value, int wrap_negative)
{
    char number[64];
    ex_format_number(value, number, sizeof number);
    snprintf(out, size, wrap_negative && value < 0 ? "(%s)" : "%s", number);
}

/* The constant operation the pool refused to fold, as the author would have written it:
 * "1e+200*1e+200 overflows". 0, or -1 (and "") when no fold was refused. */
int ex_refused_fold_text(const ExPool *pool, char *out, size_t size)
{
    out[0] = '\0';
    if (!pool->fold_refused) return -1;
    int op = pool->refused_fold.op;
    double x = pool->refused_fold.x, y = pool->refused_fold.y;
    double result = is_unary_op(op) ? ex_apply_unary(op, x) : ex_apply_binary(op, x, y);
    const char *what = isnan(result) ? "is not a number" : "overflows";
    char left[80], right[80];
    if (is_unary_op(op)) {
        quote_operand(left, sizeof left, x, 0);
        snprintf(out, size, "%s%s) %s", ex_op_call_open[op], left, what);
    } else if (op == EX_ADD || op == EX_SUB || op == EX_MUL || op == EX_DIV || op == EX_POW) {
        static const char *const infix[] = {" + ", " - ", "*", "/", "^"};
        quote_operand(left, sizeof left, x, op == EX_POW);
        quote_operand(right, sizeof right, y, 1);
        snprintf(out, size, "%s%s%s %s", left, infix[op - EX_ADD], right, what);
    } else {
        quote_operand(left, sizeof left, x, 0);
        quote_operand(right, sizeof right, y, 0);
        snprintf(out, size, "%s%s, %s) %s", ex_op_call_open[op], left, right, what);
    }
    return 0;
}

void ex_pool_clear_refused_fold(ExPool *pool)
{
    pool->fold_refused = 0;
}

static void fail_refused_fold(Parser *parser, size_t pos)
{
    char text[200];
    ex_refused_fold_text(parser->pool, text, sizeof text);
    parse_fail(parser, pos, "%s", text);
}

/* Turns a constructor's EX_NONE (only out of memory, since the parser passes valid operands)
 * into an error, and so a constant operation that overflowed while building it (reported at
 * pos, where its operator or function is): inf*x is never what the author meant. */
static ExNode parse_built(Parser *parser, ExNode node, size_t pos)
{
    if (node == EX_NONE) parse_fail(parser, parser->pos, "out of memory");
    if (parser->pool->fold_refused) {
        fail_refused_fold(parser, pos);
        return EX_NONE;
    }
    return node;
}

/* Asks the resolver about text[start .. start+length). Returns the variable, -1 if unknown,
 * -2 when out of memory. */
static int resolve_name(Parser *parser, size_t start, size_t length, ExRefKind kind)
{
    if (!parser->resolve) return -1;
    char small[128];
    char *name = length < sizeof small ? small : bg_malloc(length + 1);
    if (!name) return -2;
    memcpy(name, parser->text + start, length);
    name[length] = '\0';
    int var = parser->resolve(parser->user, name, kind);
    if (name != small) bg_free(name);
    return var < 0 ? -1 : var;
}

/* The operator of a function name, -1 if there is none. */
static int function_op(const char *name, size_t length)
{
    if (length == 3 && memcmp(name, "pow", 3) == 0) return EX_POW;
    for (int op = EX_SIN; op < EX_N_OPS; op++) {
        if (!is_unary_op(op) && op != EX_ATAN2 && op != EX_MIN && op != EX_MAX && op != EX_IF)
            continue;
        if (strlen(ex_op_names[op]) == length && memcmp(ex_op_names[op], name, length) == 0) return op;
    }
    return -1;
}

static ExNode parse_expr(Parser *parser);
static ExNode parse_unary(Parser *parser);

/* effort(NAME) / flow(NAME); pos is at the '('. */
static ExNode parse_port_ref(Parser *parser, ExRefKind kind, const char *what)
{
    parser->pos++;
    skip_space(parser);
    size_t start = parser->pos, length = ex_name_length(parser->text + start);
    if (!length) {
        parse_fail(parser, start, "expected a name inside %s()", what);
        return EX_NONE;
    }
    parser->pos += length;
    skip_space(parser);
    if (parser->text[parser->pos] != ')') {
        parse_fail(parser, parser->pos, "expected ')'");
        return EX_NONE;
    }
    int var = resolve_name(parser, start, length, kind);
    if (var == -2) {
        parse_fail(parser, start, "out of memory");
        return EX_NONE;
    }
    if (var < 0) {
        parse_fail(parser, start, "unknown name '%.*s%s' in %s()", quote_length(length),
                   parser->text + start, quote_ellipsis(length), what);
        return EX_NONE;
    }
    parser->pos++;
    return parse_built(parser, ex_var(parser->pool, var), start);
}

/* The arguments of a call, pos at the '(': up to max kept in args, the count in *n_args. */
static int parse_args(Parser *parser, ExNode *args, int max, int *n_args)
{
    *n_args = 0;
    parser->pos++;
    skip_space(parser);
    if (parser->text[parser->pos] == ')') {
        parser->pos++;
        return 0;
    }
    for (;;) {
        ExNode arg = parse_expr(parser);
        if (parser->failed) return -1;
        if (*n_args < max) args[*n_args] = arg;
        (*n_args)++;
        skip_space(parser);
        char c = parser->text[parser->pos];
        if (c == ')') {
            parser->pos++;
            return 0;
        }
        if (c != ',') {
            parse_fail(parser, parser->pos, "expected ',' or ')'");
            return -1;
        }
        parser->pos++;
    }
}

/* table(NAME, x), pos at the '(': the piecewise-linear function of the table's points as a
 * sum of ramps, y1 + sum_k (s_k - s_(k-1)) if(x >= x_k, x - x_k, 0), each ramp switched by
 * a comparison that a solver watches; s_0 and s_n are 0 (constant outside the table). */
static ExNode parse_table(Parser *parser, size_t start)
{
    parser->pos++;
    skip_space(parser);
    size_t name_at = parser->pos, length = ex_name_length(parser->text + name_at);
    if (!length) {
        parse_fail(parser, name_at, "expected a table name in table()");
        return EX_NONE;
    }
    parser->pos += length;
    skip_space(parser);
    if (parser->text[parser->pos] != ',') {
        parse_fail(parser, parser->pos, "table() takes a table name and an argument");
        return EX_NONE;
    }
    char name[128];
    const double *xy = NULL;
    int n_points = 0;
    if (length >= sizeof name || !parser->tables) {
        parse_fail(parser, name_at, "unknown table '%.*s%s'", quote_length(length),
                   parser->text + name_at, quote_ellipsis(length));
        return EX_NONE;
    }
    memcpy(name, parser->text + name_at, length);
    name[length] = '\0';
    if (parser->tables(parser->user, name, &xy, &n_points) < 0 || n_points < 1) {
        parse_fail(parser, name_at, "unknown table '%s'", name);
        return EX_NONE;
    }
    ExNode args[1] = {EX_NONE};
    int n_args;
    if (parse_args(parser, args, 1, &n_args) < 0) return EX_NONE;
    if (n_args != 1) {
        parse_fail(parser, start, "table() takes a table name and an argument");
        return EX_NONE;
    }
    ExPool *pool = parser->pool;
    ExNode x = args[0], sum = ex_const(pool, xy[1]);
    double slope_before = 0;
    for (int k = 0; k < n_points; k++) {
        double xk = xy[2 * k], slope = 0;
        if (k + 1 < n_points) slope = (xy[2 * k + 3] - xy[2 * k + 1]) / (xy[2 * k + 2] - xk);
        if (slope != slope_before) {
            if (!isfinite(slope - slope_before)) { /* each slope is finite (table.c) */
                char at_x[64];
                ex_format_number(xk, at_x, sizeof at_x);
                parse_fail(parser, name_at, "table '%s': the change of slope at x = %s overflows",
                           name, at_x);
                return EX_NONE;
            }
            ExNode ramp = ex_binary(pool, EX_IF, ex_binary(pool, EX_GE, x, ex_const(pool, xk)),
                                    ex_sub(pool, x, ex_const(pool, xk)));
            sum = ex_add(pool, sum, ex_mul(pool, ex_const(pool, slope - slope_before), ramp));
        }
        slope_before = slope;
    }
    return parse_built(parser, sum, start);
}

/* The switched-law functions the parser builds from comparisons (see ex_parse_tables); -1
 * when name is none of them, else 0 with *node set (EX_NONE on failure). */
static int parse_switched(Parser *parser, size_t start, size_t length, ExNode *node)
{
    static const struct {
        const char *name;
        int arity;
    } functions[] = {{"if", 3}, {"step", 1}, {"sign", 1}, {"sat", 3}, {"pulse", 3}};
    const char *name = parser->text + start;
    int which = -1;
    for (int k = 0; k < 5; k++)
        if (strlen(functions[k].name) == length && memcmp(functions[k].name, name, length) == 0)
            which = k;
    if (which < 0) return -1;
    *node = EX_NONE;
    ExNode args[3] = {EX_NONE, EX_NONE, EX_NONE};
    int n_args;
    if (parse_args(parser, args, 3, &n_args) < 0) return 0;
    int arity = functions[which].arity;
    if (n_args != arity) {
        parse_fail(parser, start, "function '%s' takes %d argument%s, got %d",
                   functions[which].name, arity, arity == 1 ? "" : "s", n_args);
        return 0;
    }
    ExPool *pool = parser->pool;
    ExNode zero = ex_const(pool, 0), x = args[0];
    switch (which) {
    case 0: *node = ex_if(pool, args[0], args[1], args[2]); break;
    case 1: *node = ex_binary(pool, EX_GE, x, zero); break;
    case 2:
        *node = ex_sub(pool, ex_binary(pool, EX_GT, x, zero), ex_binary(pool, EX_LT, x, zero));
        break;
    case 3: {
        ExNode inner = ex_if(pool, ex_binary(pool, EX_GT, x, args[2]), args[2], x);
        *node = ex_if(pool, ex_binary(pool, EX_LT, x, args[1]), args[1], inner);
        break;
    }
    default: /* pulse(t, t0, width) = step(t - t0) - step(t - t0 - width) */
        *node = ex_sub(pool, ex_binary(pool, EX_GE, x, args[1]),
                       ex_binary(pool, EX_GE, x, ex_add(pool, args[1], args[2])));
        break;
    }
    *node = parse_built(parser, *node, start);
    return 0;
}

/* A call of the function named text[start .. start+length); pos is at the '('. */
static ExNode parse_call(Parser *parser, size_t start, size_t length)
{
    const char *name = parser->text + start;
    if (length == 6 && memcmp(name, "effort", 6) == 0)
        return parse_port_ref(parser, EX_REF_EFFORT, "effort");
    if (length == 4 && memcmp(name, "flow", 4) == 0)
        return parse_port_ref(parser, EX_REF_FLOW, "flow");
    if (length == 5 && memcmp(name, "table", 5) == 0) return parse_table(parser, start);
    ExNode switched;
    if (parse_switched(parser, start, length, &switched) == 0) return switched;
    int op = function_op(name, length);
    if (op < 0) {
        parse_fail(parser, start, "unknown function '%.*s%s'", quote_length(length), name,
                   quote_ellipsis(length));
        return EX_NONE;
    }
    ExNode args[2] = {EX_NONE, EX_NONE};
    int n_args;
    if (parse_args(parser, args, 2, &n_args) < 0) return EX_NONE;
    int arity = ex_op_arities[op];
    if (n_args != arity) {
        parse_fail(parser, start, "function '%s' takes %d argument%s, got %d", ex_op_names[op], arity,
                   arity == 1 ? "" : "s", n_args);
        return EX_NONE;
    }
    ExNode node = arity == 1 ? ex_unary(parser->pool, op, args[0])
                             : ex_binary(parser->pool, op, args[0], args[1]);
    return parse_built(parser, node, start);
}

static ExNode parse_primary(Parser *parser)
{
    skip_space(parser);
    size_t start = parser->pos;
    const char *at = parser->text + start;
    size_t length;
    if (at[0] == '(') {
        parser->pos++;
        ExNode inner = parse_expr(parser);
        if (parser->failed) return EX_NONE;
        skip_space(parser);
        if (parser->text[parser->pos] != ')') {
            parse_fail(parser, parser->pos, "expected ')'");
            return EX_NONE;
        }
        parser->pos++;
        return inner;
    }
    if ((length = ex_number_length(at)) > 0) {
        if (length > EX_NUMBER_MAX) {
            parse_fail(parser, start, "number too long");
            return EX_NONE;
        }
        double value = ex_read_number(at, length);
        if (!isfinite(value)) {
            parse_fail(parser, start, "number out of range '%.*s%s'", quote_length(length), at,
                       quote_ellipsis(length));
            return EX_NONE;
        }
        parser->pos += length;
        return parse_built(parser, ex_const(parser->pool, value), start);
    }
    if ((length = ex_name_length(at)) > 0) {
        parser->pos += length;
        size_t after = parser->pos;
        skip_space(parser);
        if (parser->text[parser->pos] == '(') return parse_call(parser, start, length);
        parser->pos = after;
        if (length == 2 && memcmp(at, "pi", 2) == 0)
            return parse_built(parser, ex_const(parser->pool, 3.14159265358979323846), start);
        int var = resolve_name(parser, start, length, EX_REF_NAME);
        if (var == -2) {
            parse_fail(parser, start, "out of memory");
            return EX_NONE;
        }
        if (var < 0) {
            if (function_op(at, length) >= 0)
                parse_fail(parser, start, "expected '(' after function '%.*s'", (int)length, at);
            else
                parse_fail(parser, start, "unknown name '%.*s%s'", quote_length(length), at,
                           quote_ellipsis(length));
            return EX_NONE;
        }
        return parse_built(parser, ex_var(parser->pool, var), start);
    }
    fail_unexpected(parser, start);
    return EX_NONE;
}

/* power := primary ['^' unary]. The exponent is a unary so that x^-2 reads as x^(-2), and its
 * own power makes ^ right-associative. */
static ExNode parse_power(Parser *parser)
{
    ExNode base = parse_primary(parser);
    if (parser->failed) return EX_NONE;
    skip_space(parser);
    size_t op_at = parser->pos;
    if (parser->text[op_at] != '^') return base;
    parser->pos++;
    ExNode exponent = parse_unary(parser);
    if (parser->failed) return EX_NONE;
    return parse_built(parser, ex_binary(parser->pool, EX_POW, base, exponent), op_at);
}

/* unary := '-' unary | '+' unary | power. Every nesting (parenthesis, call argument, minus,
 * exponent) passes here, so this is where the depth is bounded. */
static ExNode parse_unary(Parser *parser)
{
    skip_space(parser);
    if (++parser->depth > PARSE_MAX_DEPTH) {
        parse_fail(parser, parser->pos, "expression nested too deeply");
        return EX_NONE;
    }
    ExNode node;
    size_t op_at = parser->pos;
    char c = parser->text[op_at];
    if (c == '-' || c == '+') {
        parser->pos++;
        ExNode operand = parse_unary(parser);
        node = parser->failed ? EX_NONE
               : c == '-'     ? parse_built(parser, ex_neg(parser->pool, operand), op_at)
                              : operand;
    } else {
        node = parse_power(parser);
    }
    parser->depth--;
    return node;
}

static ExNode parse_term(Parser *parser)
{
    ExNode left = parse_unary(parser);
    while (!parser->failed) {
        skip_space(parser);
        size_t op_at = parser->pos;
        char c = parser->text[op_at];
        if (c != '*' && c != '/') break;
        parser->pos++;
        ExNode right = parse_unary(parser);
        if (parser->failed) break;
        left = parse_built(parser, c == '*' ? ex_mul(parser->pool, left, right)
                                            : ex_div(parser->pool, left, right), op_at);
    }
    return parser->failed ? EX_NONE : left;
}

static ExNode parse_sum(Parser *parser)
{
    ExNode left = parse_term(parser);
    while (!parser->failed) {
        skip_space(parser);
        size_t op_at = parser->pos;
        char c = parser->text[op_at];
        if (c != '+' && c != '-') break;
        parser->pos++;
        ExNode right = parse_term(parser);
        if (parser->failed) break;
        left = parse_built(parser, c == '+' ? ex_add(parser->pool, left, right)
                                            : ex_sub(parser->pool, left, right), op_at);
    }
    return parser->failed ? EX_NONE : left;
}

/* The comparison at pos, or -1: the two-character ones first. */
static int comparison_at(const char *at, int *length)
{
    static const struct {
        const char *text;
        int op;
    } comparisons[] = {{"<=", EX_LE}, {">=", EX_GE}, {"==", EX_EQ}, {"!=", EX_NE},
                       {"<", EX_LT},  {">", EX_GT}};
    for (int k = 0; k < 6; k++) {
        size_t n = strlen(comparisons[k].text);
        if (strncmp(at, comparisons[k].text, n) == 0) {
            *length = (int)n;
            return comparisons[k].op;
        }
    }
    return -1;
}

/* compare := sum [('<' | '<=' | ...) sum]: comparisons do not chain (a < b < c is refused,
 * not read as (a < b) < c). */
static ExNode parse_compare(Parser *parser)
{
    ExNode left = parse_sum(parser);
    if (parser->failed) return EX_NONE;
    skip_space(parser);
    size_t op_at = parser->pos;
    int length, op = comparison_at(parser->text + op_at, &length);
    if (op < 0) return left;
    parser->pos += (size_t)length;
    ExNode right = parse_sum(parser);
    if (parser->failed) return EX_NONE;
    skip_space(parser);
    if (comparison_at(parser->text + parser->pos, &length) >= 0) {
        parse_fail(parser, parser->pos, "comparisons do not chain: write (a < b) and (b < c)");
        return EX_NONE;
    }
    return parse_built(parser, ex_binary(parser->pool, op, left, right), op_at);
}

/* 1 if the word at pos is keyword (and not the start of a longer name). */
static int keyword_at(Parser *parser, const char *keyword)
{
    size_t n = strlen(keyword);
    return ex_name_length(parser->text + parser->pos) == n &&
           memcmp(parser->text + parser->pos, keyword, n) == 0;
}

/* and := compare {'and' compare}; or := and {'or' and}: or binds loosest. */
static ExNode parse_logic(Parser *parser, int op)
{
    ExNode left = op == EX_OR ? parse_logic(parser, EX_AND) : parse_compare(parser);
    const char *keyword = op == EX_OR ? "or" : "and";
    while (!parser->failed) {
        skip_space(parser);
        size_t op_at = parser->pos;
        if (!keyword_at(parser, keyword)) break;
        parser->pos += strlen(keyword);
        ExNode right = op == EX_OR ? parse_logic(parser, EX_AND) : parse_compare(parser);
        if (parser->failed) break;
        left = parse_built(parser, ex_binary(parser->pool, op, left, right), op_at);
    }
    return parser->failed ? EX_NONE : left;
}

static ExNode parse_expr(Parser *parser)
{
    return parse_logic(parser, EX_OR);
}

ExNode ex_parse(ExPool *pool, const char *text, ExResolveFn resolve, void *user, ExError *err)
{
    return ex_parse_tables(pool, text, resolve, NULL, user, err);
}

ExNode ex_parse_tables(ExPool *pool, const char *text, ExResolveFn resolve, ExTableFn tables,
                       void *user, ExError *err)
{
    Parser parser = {pool, text ? text : "", 0, resolve, tables, user, err, 0, 0};
    if (err) {
        err->column = 0;
        err->message[0] = '\0';
    }
    skip_space(&parser);
    if (!parser.text[parser.pos]) {
        parse_fail(&parser, 0, "empty expression");
        return EX_NONE;
    }
    if (!pool) {
        parse_fail(&parser, 0, "no expression pool");
        return EX_NONE;
    }
    if (fail_non_ascii(&parser)) return EX_NONE;
    pool->fold_refused = 0;
    ExNode node = parse_expr(&parser);
    if (parser.failed) return EX_NONE;
    skip_space(&parser);
    if (parser.text[parser.pos]) {
        fail_unexpected(&parser, parser.pos);
        return EX_NONE;
    }
    /* ex_print's text of the node must read back: printing may nest deeper than the text
     * did (x^-y is written x^(-y), sat(x, a, b) as two ifs) and spell out what the DAG
     * shares, so the parser refuses what the printer could not write back within its limits
     * (raising the limit instead would not do: the pool builds any depth). */
    int depth;
    int64_t written;
    if (ex_print_measure(pool, node, PARSE_MAX_WRITTEN, &depth, &written) < 0) {
        parse_fail(&parser, 0, "out of memory");
        return EX_NONE;
    }
    if (written > PARSE_MAX_WRITTEN) {
        parse_fail(&parser, 0,
                   "expression too large when printed (over %lld nodes: sign, sat, pulse and "
                   "table repeat their argument)",
                   (long long)PARSE_MAX_WRITTEN);
        return EX_NONE;
    }
    if (depth > PARSE_MAX_DEPTH) {
        parse_fail(&parser, 0, "expression nested too deeply when printed (%d levels, at most %d)",
                   depth, PARSE_MAX_DEPTH);
        return EX_NONE;
    }
    return node;
}

