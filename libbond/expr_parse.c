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
#define QUOTE_MAX       64  /* longest name or number quoted in a message */

typedef struct {
    ExPool *pool;
    const char *text;
    size_t pos;
    ExResolveFn resolve;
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
    } else if (strchr("()+-*/^,", c)) {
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

/* Turns a constructor's EX_NONE (only out of memory, since the parser passes valid operands)
 * into an error. */
static ExNode parse_built(Parser *parser, ExNode node)
{
    if (node == EX_NONE) parse_fail(parser, parser->pos, "out of memory");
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
        if (!is_unary_op(op) && op != EX_ATAN2 && op != EX_MIN && op != EX_MAX) continue;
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
    return parse_built(parser, ex_var(parser->pool, var));
}

/* A call of the function named text[start .. start+length); pos is at the '('. */
static ExNode parse_call(Parser *parser, size_t start, size_t length)
{
    const char *name = parser->text + start;
    if (length == 6 && memcmp(name, "effort", 6) == 0)
        return parse_port_ref(parser, EX_REF_EFFORT, "effort");
    if (length == 4 && memcmp(name, "flow", 4) == 0)
        return parse_port_ref(parser, EX_REF_FLOW, "flow");
    int op = function_op(name, length);
    if (op < 0) {
        parse_fail(parser, start, "unknown function '%.*s%s'", quote_length(length), name,
                   quote_ellipsis(length));
        return EX_NONE;
    }
    ExNode args[2] = {EX_NONE, EX_NONE};
    int n_args = 0;
    parser->pos++;
    skip_space(parser);
    if (parser->text[parser->pos] == ')') {
        parser->pos++;
    } else {
        for (;;) {
            ExNode arg = parse_expr(parser);
            if (parser->failed) return EX_NONE;
            if (n_args < 2) args[n_args] = arg;
            n_args++;
            skip_space(parser);
            char c = parser->text[parser->pos];
            if (c == ')') {
                parser->pos++;
                break;
            }
            if (c != ',') {
                parse_fail(parser, parser->pos, "expected ',' or ')'");
                return EX_NONE;
            }
            parser->pos++;
        }
    }
    int arity = ex_op_arities[op];
    if (n_args != arity) {
        parse_fail(parser, start, "function '%s' takes %d argument%s, got %d", ex_op_names[op], arity,
                   arity == 1 ? "" : "s", n_args);
        return EX_NONE;
    }
    ExNode node = arity == 1 ? ex_unary(parser->pool, op, args[0])
                             : ex_binary(parser->pool, op, args[0], args[1]);
    return parse_built(parser, node);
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
        return parse_built(parser, ex_const(parser->pool, value));
    }
    if ((length = ex_name_length(at)) > 0) {
        parser->pos += length;
        size_t after = parser->pos;
        skip_space(parser);
        if (parser->text[parser->pos] == '(') return parse_call(parser, start, length);
        parser->pos = after;
        if (length == 2 && memcmp(at, "pi", 2) == 0)
            return parse_built(parser, ex_const(parser->pool, 3.14159265358979323846));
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
        return parse_built(parser, ex_var(parser->pool, var));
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
    if (parser->text[parser->pos] != '^') return base;
    parser->pos++;
    ExNode exponent = parse_unary(parser);
    if (parser->failed) return EX_NONE;
    return parse_built(parser, ex_binary(parser->pool, EX_POW, base, exponent));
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
    char c = parser->text[parser->pos];
    if (c == '-' || c == '+') {
        parser->pos++;
        ExNode operand = parse_unary(parser);
        node = parser->failed ? EX_NONE
               : c == '-'     ? parse_built(parser, ex_neg(parser->pool, operand))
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
        char c = parser->text[parser->pos];
        if (c != '*' && c != '/') break;
        parser->pos++;
        ExNode right = parse_unary(parser);
        if (parser->failed) break;
        left = parse_built(parser, c == '*' ? ex_mul(parser->pool, left, right)
                                            : ex_div(parser->pool, left, right));
    }
    return parser->failed ? EX_NONE : left;
}

static ExNode parse_expr(Parser *parser)
{
    ExNode left = parse_term(parser);
    while (!parser->failed) {
        skip_space(parser);
        char c = parser->text[parser->pos];
        if (c != '+' && c != '-') break;
        parser->pos++;
        ExNode right = parse_term(parser);
        if (parser->failed) break;
        left = parse_built(parser, c == '+' ? ex_add(parser->pool, left, right)
                                            : ex_sub(parser->pool, left, right));
    }
    return parser->failed ? EX_NONE : left;
}

ExNode ex_parse(ExPool *pool, const char *text, ExResolveFn resolve, void *user, ExError *err)
{
    Parser parser = {pool, text ? text : "", 0, resolve, user, err, 0, 0};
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
    ExNode node = parse_expr(&parser);
    if (parser.failed) return EX_NONE;
    skip_space(&parser);
    if (parser.text[parser.pos]) {
        fail_unexpected(&parser, parser.pos);
        return EX_NONE;
    }
    return node;
}

