/* Tests of the expression core (libbond/expr.h, libbond/expr_*.c).
 *
 * Expected values come from outside the code under test: node structure from the rules the
 * interface promises (x*1 is x, constants on the left, -(a*b) rather than (-a)*b), numbers
 * from C's own arithmetic and libm, derivatives from central finite differences, round trips
 * from the parser itself (print -> parse must give back the very same node). Random
 * expressions come from a seeded xorshift generator, so a failure reproduces. */
#include <locale.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "../libbond/expr.h"
#include "harness.h"

void suite_expr(void);

/* ---- Variables and names ---- */

enum { X, Y, Z, U1, ALPHA1, BETA, PHI, J_T, A, B, C, M, N_NAMED };
static const char *const var_names[N_NAMED] = {"x",   "y",   "z", "u1", "alpha1", "beta",
                                               "phi", "J_t", "a", "b",  "c",      "m"};
#define EFFORT_VAR 100 /* effort(bN) is variable 100 + N, flow(bN) is 200 + N */
#define FLOW_VAR   200
#define N_BONDS    50

typedef struct {
    int calls;
    int asked_pi;
    ExRefKind last_kind;
} Resolver;

static Resolver resolver;
static char port_names[2][N_BONDS][24];

static int resolve(void *user, const char *name, ExRefKind kind)
{
    Resolver *state = user;
    state->calls++;
    state->last_kind = kind;
    if (strcmp(name, "pi") == 0) state->asked_pi = 1;
    if (kind == EX_REF_NAME) {
        for (int i = 0; i < N_NAMED; i++)
            if (strcmp(name, var_names[i]) == 0) return i;
        return -1;
    }
    if (name[0] != 'b' || !name[1]) return -1;
    char *end;
    long bond = strtol(name + 1, &end, 10);
    if (*end || bond < 0 || bond >= N_BONDS) return -1;
    return (kind == EX_REF_EFFORT ? EFFORT_VAR : FLOW_VAR) + (int)bond;
}

static const char *name_of(void *user, int var)
{
    (void)user;
    if (var >= 0 && var < N_NAMED) return var_names[var];
    if (var >= EFFORT_VAR && var < EFFORT_VAR + N_BONDS) return port_names[0][var - EFFORT_VAR];
    if (var >= FLOW_VAR && var < FLOW_VAR + N_BONDS) return port_names[1][var - FLOW_VAR];
    return "unnamed";
}

static void init_names(void)
{
    for (int i = 0; i < N_BONDS; i++) {
        snprintf(port_names[0][i], sizeof port_names[0][i], "effort(b%d)", i);
        snprintf(port_names[1][i], sizeof port_names[1][i], "flow(b%d)", i);
    }
}

static ExNode parse_ok(ExPool *pool, const char *text)
{
    ExError err;
    ExNode node = ex_parse(pool, text, resolve, &resolver, &err);
    CHECK_MSG(node != EX_NONE, "parse \"%s\" failed at column %d: %s", text, err.column,
              err.message);
    return node;
}

static void check_print(ExPool *pool, const char *text, const char *expected)
{
    char *printed = ex_print(pool, parse_ok(pool, text), name_of, NULL);
    CHECK_MSG(printed && strcmp(printed, expected) == 0, "print(\"%s\") = \"%s\", expected \"%s\"",
              text, printed ? printed : "(null)", expected);
    bg_free(printed);
}

static void check_latex(ExPool *pool, const char *text, const char *expected)
{
    char *printed = ex_print_latex(pool, parse_ok(pool, text), name_of, NULL);
    CHECK_MSG(printed && strcmp(printed, expected) == 0, "latex(\"%s\") = \"%s\", expected \"%s\"",
              text, printed ? printed : "(null)", expected);
    bg_free(printed);
}

/* The node's data, valid until the next call (read it at once). */
static const ExNodeData *node_of(ExPool *pool, ExNode node)
{
    static const ExNodeData none = {EX_N_OPS, EX_NONE, EX_NONE, -1, 0};
    static ExNodeData copy;
    const ExNodeData *data = ex_node(pool, node, &copy);
    return data ? data : &none;
}

/* The node is op(a, b) exactly as stored. */
static int is_node(ExPool *pool, ExNode node, ExOp op, ExNode a, ExNode b)
{
    const ExNodeData *data = node_of(pool, node);
    return data->op == op && data->a == a && data->b == b;
}

static int is_const_value(ExPool *pool, ExNode node, double value)
{
    double actual;
    return ex_is_const(pool, node, &actual) && actual == value;
}

/* ---- A seeded generator (xorshift64*) ---- */

typedef struct {
    uint64_t state;
} Rng;

static uint64_t rng_next(Rng *rng)
{
    rng->state ^= rng->state >> 12;
    rng->state ^= rng->state << 25;
    rng->state ^= rng->state >> 27;
    return rng->state * 2685821657736338717ull;
}

static double rng_uniform(Rng *rng, double lo, double hi)
{
    return lo + (hi - lo) * ((double)(rng_next(rng) >> 11) / 9007199254740992.0);
}

static int rng_int(Rng *rng, int n)
{
    return (int)(rng_next(rng) % (uint64_t)n);
}

static const double random_constants[] = {0,
                                          1,
                                          -1,
                                          2,
                                          -2,
                                          0.5,
                                          3,
                                          -7.25,
                                          1e-7,
                                          3e15,
                                          1e300,
                                          0.1,
                                          -0.3,
                                          100,
                                          1.0 / 3,
                                          2.5e-300,
                                          3.14159265358979323846};

/* A random expression over x, y, z, u1, alpha1, J_t, with sharing. */
static ExNode random_expr(ExPool *pool, Rng *rng, int depth, ExNode *recent, int *n_recent)
{
    static const int leaf_vars[] = {X, Y, Z, U1, ALPHA1, J_T};
    if (depth == 0 || rng_int(rng, 5) == 0) {
        if (rng_int(rng, 5) < 3) return ex_var(pool, leaf_vars[rng_int(rng, 6)]);
        int n = (int)(sizeof random_constants / sizeof random_constants[0]);
        return ex_const(pool, random_constants[rng_int(rng, n)]);
    }
    if (*n_recent > 0 && rng_int(rng, 6) == 0) return recent[rng_int(rng, *n_recent)];
    /* Arithmetic is drawn more often than functions: that is where the rules are. */
    static const int ops[] = {EX_NEG,  EX_NEG,  EX_SIN,  EX_COS, EX_TAN, EX_ASIN,  EX_ACOS, EX_ATAN,
                              EX_SINH, EX_COSH, EX_TANH, EX_EXP, EX_LOG, EX_SQRT,  EX_ABS,  EX_ADD,
                              EX_ADD,  EX_ADD,  EX_SUB,  EX_SUB, EX_SUB, EX_MUL,   EX_MUL,  EX_MUL,
                              EX_DIV,  EX_DIV,  EX_DIV,  EX_POW, EX_POW, EX_ATAN2, EX_MIN,  EX_MAX};
    int op = ops[rng_int(rng, (int)(sizeof ops / sizeof ops[0]))];
    ExNode a = random_expr(pool, rng, depth - 1, recent, n_recent);
    ExNode node;
    if (ex_op_arity((ExOp)op) == 1) {
        node = ex_unary(pool, (ExOp)op, a);
    } else {
        ExNode b = random_expr(pool, rng, depth - 1, recent, n_recent);
        node = ex_binary(pool, (ExOp)op, a, b);
    }
    if (*n_recent < 64)
        recent[(*n_recent)++] = node;
    else
        recent[rng_int(rng, 64)] = node;
    return node;
}

static int same_bits(double a, double b)
{
    return memcmp(&a, &b, sizeof a) == 0;
}

/* ---- Construction and hash-consing ---- */

static void test_construction(void)
{
    ExPool *pool = ex_pool_new();
    CHECK(pool != NULL);
    CHECK(ex_pool_size(pool) == 0);
    ExNode x = ex_var(pool, X), y = ex_var(pool, Y);
    CHECK(x != EX_NONE && y != EX_NONE && x != y);
    CHECK(ex_var(pool, X) == x);
    CHECK(ex_pool_size(pool) == 2);
    CHECK(node_of(pool, x)->op == EX_VAR && node_of(pool, x)->var == X);

    ExNode c = ex_const(pool, 2.5);
    CHECK(ex_const(pool, 2.5) == c);
    CHECK(is_const_value(pool, c, 2.5));
    ExNode zero = ex_const(pool, 0.0);
    CHECK(ex_const(pool, -0.0) == zero);
    CHECK(!signbit(node_of(pool, zero)->value));
    /* NaN: one node whatever the payload, never equal to a number. */
    uint64_t payload_bits = 0x7ff8000000000123ull;
    double other_nan;
    memcpy(&other_nan, &payload_bits, sizeof other_nan);
    ExNode nan_node = ex_const(pool, NAN);
    CHECK(ex_const(pool, other_nan) == nan_node);
    CHECK(ex_const(pool, -NAN) == nan_node);
    CHECK(nan_node != zero && isnan(node_of(pool, nan_node)->value));

    size_t before = ex_pool_size(pool);
    ExNode sum = ex_add(pool, x, y);
    CHECK(ex_add(pool, x, y) == sum);
    CHECK(ex_pool_size(pool) == before + 1);
    CHECK(ex_add(pool, y, x) != sum); /* non-constant operands keep their order */
    CHECK(is_node(pool, sum, EX_ADD, x, y));
    CHECK(sum > x && sum > y); /* operands exist before their users */
    ExNode s1 = ex_unary(pool, EX_SIN, sum);
    CHECK(ex_unary(pool, EX_SIN, ex_add(pool, x, y)) == s1);
    CHECK(ex_unary(pool, EX_COS, sum) != s1);
    CHECK(is_node(pool, s1, EX_SIN, sum, EX_NONE));
    CHECK(ex_binary(pool, EX_ATAN2, x, y) == ex_binary(pool, EX_ATAN2, x, y));
    CHECK(ex_binary(pool, EX_ATAN2, x, y) != ex_binary(pool, EX_ATAN2, y, x));

    /* EX_NONE and invalid operands propagate, without growing the pool. */
    before = ex_pool_size(pool);
    CHECK(ex_add(pool, EX_NONE, x) == EX_NONE);
    CHECK(ex_mul(pool, x, EX_NONE) == EX_NONE);
    CHECK(ex_neg(pool, EX_NONE) == EX_NONE);
    CHECK(ex_unary(pool, EX_SIN, EX_NONE) == EX_NONE);
    CHECK(ex_binary(pool, EX_POW, 123456, x) == EX_NONE);
    CHECK(ex_unary(pool, EX_ADD, x) == EX_NONE);
    CHECK(ex_binary(pool, EX_SIN, x, y) == EX_NONE);
    CHECK(ex_var(pool, -1) == EX_NONE);
    CHECK(ex_diff(pool, EX_NONE, X) == EX_NONE);
    CHECK(ex_pool_size(pool) == before);
    ExNodeData copy;
    CHECK(ex_node(pool, EX_NONE, &copy) == NULL);
    CHECK(ex_node(pool, (ExNode)ex_pool_size(pool), &copy) == NULL);
    CHECK(ex_const(NULL, 1) == EX_NONE);
    CHECK(!ex_is_const(pool, x, NULL));
    CHECK(ex_is_const(pool, c, NULL));

    CHECK(ex_op_arity(EX_CONST) == 0 && ex_op_arity(EX_VAR) == 0);
    CHECK(ex_op_arity(EX_NEG) == 1 && ex_op_arity(EX_ABS) == 1);
    CHECK(ex_op_arity(EX_ADD) == 2 && ex_op_arity(EX_MAX) == 2);
    CHECK(ex_op_arity(EX_N_OPS) == -1);
    CHECK_STR(ex_op_name(EX_SIN), "sin");
    CHECK_STR(ex_op_name(EX_ATAN2), "atan2");
    CHECK_STR(ex_op_name(EX_POW), "^");
    ex_pool_free(pool);
    ex_pool_free(NULL);
}

/* ---- Simplifying constructors ---- */

static void test_simplify(void)
{
    ExPool *pool = ex_pool_new();
    ExNode x = ex_var(pool, X), y = ex_var(pool, Y);
    ExNode zero = ex_const(pool, 0), one = ex_const(pool, 1), two = ex_const(pool, 2);
    ExNode minus_one = ex_const(pool, -1), three = ex_const(pool, 3);
    ExNode inf = ex_const(pool, INFINITY);

    /* Constant factors: exact cancellation only, so no value changes by rounding. */
    {
        ExNode two_x = ex_mul(pool, two, x), two_y = ex_mul(pool, two, y);
        CHECK(ex_div(pool, two_x, two_y) == ex_div(pool, x, y));       /* (2x)/(2y) = x/y */
        CHECK(ex_div(pool, two_x, two) == x);                          /* (2x)/2 = x */
        CHECK(ex_mul(pool, three, two_x) == ex_mul(pool, ex_const(pool, 6), x)); /* 3(2x) = 6x */
        ExNode four_x = ex_mul(pool, ex_const(pool, 4), x);
        CHECK(ex_div(pool, four_x, two_y) == ex_mul(pool, two, ex_div(pool, x, y)));
        /* 2x/(3y): the ratio 2/3 is not exact, the quotient stays as written */
        ExNode kept = ex_div(pool, two_x, ex_mul(pool, three, y));
        CHECK(node_of(pool, kept)->op == EX_DIV && node_of(pool, kept)->a == two_x);
        CHECK(node_of(pool, ex_div(pool, x, two))->op == EX_DIV); /* x/2 is not 0.5*x */
    }

    /* Folding when the result is finite. */
    CHECK(is_const_value(pool, ex_add(pool, two, three), 5));
    CHECK(is_const_value(pool, ex_sub(pool, two, three), -1));
    CHECK(is_const_value(pool, ex_mul(pool, two, three), 6));
    CHECK(is_const_value(pool, ex_div(pool, one, ex_const(pool, 4)), 0.25));
    CHECK(is_const_value(pool, ex_binary(pool, EX_POW, two, ex_const(pool, 10)), 1024));
    CHECK(is_const_value(pool, ex_neg(pool, three), -3));
    CHECK(is_const_value(pool, ex_unary(pool, EX_EXP, zero), 1));
    CHECK(is_const_value(pool, ex_unary(pool, EX_SIN, two), sin(2.0)));
    CHECK(is_const_value(pool, ex_binary(pool, EX_ATAN2, one, two), atan2(1.0, 2.0)));
    CHECK(is_const_value(pool, ex_binary(pool, EX_MIN, two, three), 2));
    CHECK(is_const_value(pool, ex_binary(pool, EX_MAX, two, three), 3));
    CHECK(is_const_value(pool, ex_unary(pool, EX_ABS, ex_const(pool, -4)), 4));
    /* ... and not when it is not: no inf, no NaN, and no 0*x rule on a non-finite constant. */
    CHECK(!ex_is_const(pool, ex_div(pool, one, zero), NULL));
    CHECK(!ex_is_const(pool, ex_div(pool, zero, zero), NULL));
    CHECK(!ex_is_const(pool, ex_unary(pool, EX_LOG, zero), NULL));
    CHECK(!ex_is_const(pool, ex_unary(pool, EX_LOG, minus_one), NULL));
    CHECK(!ex_is_const(pool, ex_unary(pool, EX_SQRT, minus_one), NULL));
    CHECK(!ex_is_const(pool, ex_unary(pool, EX_ACOS, two), NULL));
    CHECK(!ex_is_const(pool, ex_mul(pool, ex_const(pool, 1e200), ex_const(pool, 1e200)), NULL));
    CHECK(!ex_is_const(pool, ex_mul(pool, inf, zero), NULL));
    CHECK(!ex_is_const(pool, ex_sub(pool, inf, inf), NULL));
    CHECK(!ex_is_const(pool, ex_div(pool, inf, inf), NULL));
    CHECK(is_const_value(pool, ex_div(pool, one, inf), 0)); /* finite result: folded */

    /* Identities. */
    CHECK(ex_add(pool, x, zero) == x);
    CHECK(ex_add(pool, zero, x) == x);
    CHECK(ex_sub(pool, x, zero) == x);
    CHECK(is_node(pool, ex_sub(pool, zero, x), EX_NEG, x, EX_NONE));
    CHECK(ex_sub(pool, x, x) == zero);
    CHECK(ex_mul(pool, x, one) == x);
    CHECK(ex_mul(pool, one, x) == x);
    CHECK(ex_mul(pool, x, zero) == zero);
    CHECK(ex_mul(pool, zero, x) == zero);
    CHECK(ex_div(pool, x, one) == x);
    CHECK(ex_div(pool, zero, x) == zero);
    CHECK(ex_div(pool, x, x) == one);
    CHECK(ex_binary(pool, EX_POW, x, one) == x);
    CHECK(ex_binary(pool, EX_POW, x, zero) == one);
    CHECK(ex_binary(pool, EX_POW, one, x) == one);
    ExNode neg_x = ex_neg(pool, x), neg_y = ex_neg(pool, y);
    CHECK(is_node(pool, neg_x, EX_NEG, x, EX_NONE));
    CHECK(ex_neg(pool, neg_x) == x);
    CHECK(is_const_value(pool, ex_neg(pool, ex_const(pool, -2.5)), 2.5));
    CHECK(ex_mul(pool, x, minus_one) == neg_x);
    CHECK(ex_mul(pool, minus_one, x) == neg_x);
    CHECK(ex_div(pool, x, minus_one) == neg_x);
    CHECK(is_node(pool, ex_add(pool, x, neg_y), EX_SUB, x, y));
    CHECK(is_node(pool, ex_sub(pool, x, neg_y), EX_ADD, x, y));
    ExNode xy = ex_mul(pool, x, y), x_over_y = ex_div(pool, x, y);
    CHECK(is_node(pool, xy, EX_MUL, x, y));
    CHECK(ex_mul(pool, neg_x, neg_y) == xy);
    CHECK(is_node(pool, ex_mul(pool, neg_x, y), EX_NEG, xy, EX_NONE));
    CHECK(is_node(pool, ex_mul(pool, x, neg_y), EX_NEG, xy, EX_NONE));
    CHECK(is_node(pool, ex_div(pool, neg_x, y), EX_NEG, x_over_y, EX_NONE));
    CHECK(is_node(pool, ex_div(pool, x, neg_y), EX_NEG, x_over_y, EX_NONE));
    CHECK(ex_div(pool, neg_x, neg_y) == x_over_y);
    CHECK(ex_binary(pool, EX_MIN, x, x) == x);
    CHECK(ex_binary(pool, EX_MAX, y, y) == y);

    /* Constants go left in + and *, and signs come out of products: one node per value. */
    ExNode two_x = ex_mul(pool, x, two);
    CHECK(is_node(pool, two_x, EX_MUL, two, x));
    CHECK(ex_mul(pool, two, x) == two_x);
    CHECK(is_node(pool, ex_add(pool, x, two), EX_ADD, two, x));
    CHECK(is_node(pool, ex_div(pool, x, two), EX_DIV, x, two)); /* not commutative: kept */
    CHECK(is_node(pool, ex_sub(pool, x, two), EX_SUB, x, two));
    CHECK(is_node(pool, ex_binary(pool, EX_POW, x, two), EX_POW, x, two));
    CHECK(ex_add(pool, x, ex_const(pool, -2)) == ex_sub(pool, x, two));
    CHECK(ex_add(pool, ex_const(pool, -2), x) == ex_sub(pool, x, two));
    CHECK(ex_sub(pool, x, ex_const(pool, -2)) == ex_add(pool, two, x));
    CHECK(is_node(pool, ex_mul(pool, ex_const(pool, -2), x), EX_NEG, two_x, EX_NONE));
    CHECK(ex_mul(pool, x, ex_const(pool, -2)) == ex_neg(pool, two_x));
    CHECK(ex_neg(pool, two_x) == ex_mul(pool, neg_x, two));
    CHECK(is_node(pool, ex_sub(pool, two, x), EX_SUB, two, x));
    CHECK(is_node(pool, ex_add(pool, two, neg_x), EX_SUB, two, x));

    /* ex_sum: short sums left to right (a - b - c reads naturally), and the degenerate sizes. */
    ExNode terms[4] = {x, y, ex_var(pool, Z), ex_var(pool, U1)};
    CHECK(ex_sum(pool, terms, 0) == zero);
    CHECK(ex_sum(pool, terms, 1) == x);
    CHECK(ex_sum(pool, terms, 4) ==
          ex_add(pool, ex_add(pool, ex_add(pool, x, y), terms[2]), terms[3]));
    terms[3] = EX_NONE;
    CHECK(ex_sum(pool, terms, 4) == EX_NONE);
    ex_pool_free(pool);
}

/* ---- Parsing ---- */

static void test_parse(void)
{
    ExPool *pool = ex_pool_new();
    ExNode x = ex_var(pool, X), y = ex_var(pool, Y), z = ex_var(pool, Z);
    ExNode a = ex_var(pool, A), b = ex_var(pool, B), c = ex_var(pool, C);
    ExNode two = ex_const(pool, 2);

    CHECK(parse_ok(pool, "x + y*z") == ex_add(pool, x, ex_mul(pool, y, z)));
    CHECK(parse_ok(pool, "(x + y)*z") == ex_mul(pool, ex_add(pool, x, y), z));
    CHECK(parse_ok(pool, "-x^2") == ex_neg(pool, ex_binary(pool, EX_POW, x, two)));
    CHECK(parse_ok(pool, "(-x)^2") == ex_binary(pool, EX_POW, ex_neg(pool, x), two));
    CHECK(is_const_value(pool, parse_ok(pool, "2^3^2"), 512)); /* 2^(3^2), not (2^3)^2 */
    CHECK(is_const_value(pool, parse_ok(pool, "(2^3)^2"), 64));
    CHECK(is_const_value(pool, parse_ok(pool, "-2^2"), -4));
    CHECK(is_const_value(pool, parse_ok(pool, "2*3 + 4/8 - 1"), 5.5));
    CHECK(parse_ok(pool, "a - b - c") == ex_sub(pool, ex_sub(pool, a, b), c));
    CHECK(parse_ok(pool, "a - (b - c)") == ex_sub(pool, a, ex_sub(pool, b, c)));
    CHECK(parse_ok(pool, "a/b/c") == ex_div(pool, ex_div(pool, a, b), c));
    CHECK(parse_ok(pool, "a^b^c") == ex_binary(pool, EX_POW, a, ex_binary(pool, EX_POW, b, c)));
    CHECK(parse_ok(pool, "x^-2") == ex_binary(pool, EX_POW, x, ex_const(pool, -2)));
    CHECK(parse_ok(pool, "x^-y*z") == ex_mul(pool, ex_binary(pool, EX_POW, x, ex_neg(pool, y)), z));
    CHECK(parse_ok(pool, "2*-x") == ex_mul(pool, two, ex_neg(pool, x)));
    CHECK(parse_ok(pool, "--x") == x);
    CHECK(parse_ok(pool, "+x") == x);
    CHECK(parse_ok(pool, "pow(x, 3)") == parse_ok(pool, "x^3"));
    CHECK(parse_ok(pool, "\t x\n+\r y ") == ex_add(pool, x, y));
    CHECK(parse_ok(pool, "sin ( x )") == ex_unary(pool, EX_SIN, x));

    /* Numbers, compared with the C compiler's own reading of the literal. */
    CHECK(is_const_value(pool, parse_ok(pool, "1e-3"), 1e-3));
    CHECK(is_const_value(pool, parse_ok(pool, "2.5E+2"), 250));
    CHECK(is_const_value(pool, parse_ok(pool, ".5"), 0.5));
    CHECK(is_const_value(pool, parse_ok(pool, "3."), 3));
    CHECK(is_const_value(pool, parse_ok(pool, "007"), 7));
    CHECK(is_const_value(pool, parse_ok(pool, "0.1"), 0.1));
    CHECK(is_const_value(pool, parse_ok(pool, "6.02214076e23"), 6.02214076e23));
    CHECK(is_const_value(pool, parse_ok(pool, "4.9406564584124654e-324"), 4.9406564584124654e-324));
    CHECK(is_const_value(pool, parse_ok(pool, "0.1000000000000000055511151231257827"), 0.1));
    CHECK(is_const_value(pool, parse_ok(pool, "1.7976931348623157e308"), 1.7976931348623157e308));

    /* pi is the parser's own: the resolver is never asked. */
    resolver.asked_pi = 0;
    CHECK(is_const_value(pool, parse_ok(pool, "pi"), 3.14159265358979323846));
    CHECK(is_const_value(pool, parse_ok(pool, "2*pi"), 2 * 3.14159265358979323846));
    CHECK(!resolver.asked_pi);

    /* effort() and flow() go to the resolver with their kind. */
    CHECK(parse_ok(pool, "effort(b3)") == ex_var(pool, EFFORT_VAR + 3));
    CHECK(resolver.last_kind == EX_REF_EFFORT);
    CHECK(parse_ok(pool, "flow( b7 )") == ex_var(pool, FLOW_VAR + 7));
    CHECK(resolver.last_kind == EX_REF_FLOW);
    CHECK(parse_ok(pool, "u1") == ex_var(pool, U1));
    CHECK(resolver.last_kind == EX_REF_NAME);

    /* Every function, by name. */
    static const struct {
        const char *text;
        ExOp op;
        int arity;
    } functions[] = {
        {"sin(x)", EX_SIN, 1},     {"cos(x)", EX_COS, 1},        {"tan(x)", EX_TAN, 1},
        {"asin(x)", EX_ASIN, 1},   {"acos(x)", EX_ACOS, 1},      {"atan(x)", EX_ATAN, 1},
        {"sinh(x)", EX_SINH, 1},   {"cosh(x)", EX_COSH, 1},      {"tanh(x)", EX_TANH, 1},
        {"exp(x)", EX_EXP, 1},     {"log(x)", EX_LOG, 1},        {"sqrt(x)", EX_SQRT, 1},
        {"abs(x)", EX_ABS, 1},     {"atan2(x, y)", EX_ATAN2, 2}, {"min(x,y)", EX_MIN, 2},
        {"max(x , y)", EX_MAX, 2}, {"pow(x, y)", EX_POW, 2},
    };
    for (size_t i = 0; i < sizeof functions / sizeof functions[0]; i++) {
        ExNode node = parse_ok(pool, functions[i].text);
        CHECK_MSG(is_node(pool, node, functions[i].op, x, functions[i].arity == 2 ? y : EX_NONE),
                  "\"%s\" did not parse to %s", functions[i].text, ex_op_name(functions[i].op));
    }

    /* Nesting well inside the limit works. */
    char deep[1024];
    int n = 150, at = 0;
    for (int i = 0; i < n; i++) deep[at++] = '(';
    deep[at++] = 'x';
    for (int i = 0; i < n; i++) deep[at++] = ')';
    deep[at] = '\0';
    CHECK(parse_ok(pool, deep) == x);
    ex_pool_free(pool);
}

static void test_errors(void)
{
    static const struct {
        const char *text;
        int column;
        const char *message;
    } cases[] = {
        {"", 1, "empty expression"},
        {"   ", 1, "empty expression"},
        {"(a + b", 7, "expected ')'"},
        {"2 +", 4, "unexpected end of expression"},
        {"x^", 3, "unexpected end of expression"},
        {"sin(", 5, "unexpected end of expression"},
        {"x # y", 3, "unexpected character '#'"},
        {"x ; y", 3, "unexpected character ';'"},
        {"alpha9 + 1", 1, "unknown name 'alpha9'"},
        {"x + alpha9", 5, "unknown name 'alpha9'"},
        {"2*foo(x)", 3, "unknown function 'foo'"},
        {"pi(2)", 1, "unknown function 'pi'"},
        {"sin(x, y)", 1, "function 'sin' takes 1 argument, got 2"},
        {"1 + atan2(x)", 5, "function 'atan2' takes 2 arguments, got 1"},
        {"sin()", 1, "function 'sin' takes 1 argument, got 0"},
        {"max(x, y, z)", 1, "function 'max' takes 2 arguments, got 3"},
        {"sin x", 1, "expected '(' after function 'sin'"},
        {"x y", 3, "unexpected name 'y'"},
        {"2x", 2, "unexpected name 'x'"},
        {"2 3", 3, "unexpected number '3'"},
        {"1.5.3", 4, "unexpected number '.3'"},
        {")", 1, "unexpected ')'"},
        {"x)", 2, "unexpected ')'"},
        {"()", 2, "unexpected ')'"},
        {"*x", 1, "unexpected '*'"},
        {"x * / y", 5, "unexpected '/'"},
        {"a,b", 2, "unexpected ','"},
        {"2(3)", 2, "unexpected '('"},
        {"sin(x,)", 7, "unexpected ')'"},
        {"max(x y)", 7, "expected ',' or ')'"},
        {"effort(3)", 8, "expected a name inside effort()"},
        {"effort()", 8, "expected a name inside effort()"},
        {"effort(q)", 8, "unknown name 'q' in effort()"},
        {"flow(b99)", 6, "unknown name 'b99' in flow()"},
        {"flow(b1", 8, "expected ')'"},
        {"flow(b1 b2)", 9, "expected ')'"},
        {"1e999", 1, "number out of range '1e999'"},
        /* a constant operation that overflows or has no value, at its operator: never a node
         * inf*x (issue 12); the numbers as %.15g writes them */
        {"1e200*1e200*x", 6, "1e+200*1e+200 overflows"},
        {"-1e300*1e300", 7, "-1e+300*1e+300 overflows"},
        {"(1e300*1e300)^2", 7, "1e+300*1e+300 overflows"},
        {"x - (1e308 + 1e308)", 12, "1e+308 + 1e+308 overflows"},
        {"1e308 - -1e308", 7, "1e+308 - (-1e+308) overflows"},
        {"1e300/1e-300", 6, "1e+300/1e-300 overflows"},
        {"2^1024", 2, "2^1024 overflows"},
        {"2*exp(710)", 3, "exp(710) overflows"},
        {"pulse(x, 1e308, 1e308)", 1, "1e+308 + 1e+308 overflows"},
        {"sqrt(-1)", 1, "sqrt(-1) is not a number"},
        {"y + (-8)^0.5", 9, "(-8)^0.5 is not a number"},
        /* outside ASCII: said so, at the character, before a name it would end is looked up;
         * the usual pasted operators name what to write */
        {"x * \xe2\x88\x97 y", 5, "non-ASCII character '\xe2\x88\x97' (write '*')"},
        {"x \x01 y", 3, "unexpected byte 0x01"},
        {"x \xff", 3, "non-ASCII byte 0xFF"},
        {"R\xc3\xa9 + 1", 2,
         "non-ASCII character '\xc3\xa9' (names are ASCII letters, digits and _)"},
        {"2 \xe2\x88\x92 x", 3, "non-ASCII character '\xe2\x88\x92' (write '-')"},
        {"x \xc2\xb7 y", 3, "non-ASCII character '\xc2\xb7' (write '*')"},
    };
    ExPool *pool = ex_pool_new();
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        ExError err;
        ExNode node = ex_parse(pool, cases[i].text, resolve, &resolver, &err);
        CHECK_MSG(node == EX_NONE, "\"%s\" parsed", cases[i].text);
        CHECK_MSG(strcmp(err.message, cases[i].message) == 0 && err.column == cases[i].column,
                  "\"%s\": column %d \"%s\", expected column %d \"%s\"", cases[i].text, err.column,
                  err.message, cases[i].column, cases[i].message);
    }
    ExError err;
    CHECK(ex_parse(pool, NULL, resolve, &resolver, &err) == EX_NONE);
    CHECK_STR(err.message, "empty expression");
    CHECK(ex_parse(pool, "x", NULL, NULL, &err) == EX_NONE); /* no resolver: nothing known */
    CHECK_STR(err.message, "unknown name 'x'");
    CHECK(ex_parse(pool, "(", resolve, &resolver, NULL) == EX_NONE); /* err may be NULL */
    CHECK(ex_parse(NULL, "x", resolve, &resolver, &err) == EX_NONE);
    /* A success leaves no stale error behind. */
    CHECK(ex_parse(pool, "x", resolve, &resolver, &err) != EX_NONE);
    CHECK(err.column == 0 && err.message[0] == '\0');
    /* A long unknown name is quoted, shortened, in a message that still fits. */
    char long_name[400];
    memset(long_name, 'q', sizeof long_name - 1);
    long_name[sizeof long_name - 1] = '\0';
    CHECK(ex_parse(pool, long_name, resolve, &resolver, &err) == EX_NONE);
    CHECK(strncmp(err.message, "unknown name 'qqq", 17) == 0 && strstr(err.message, "...'"));

    /* Hostile nesting: an error, not a crash or a stack overflow. */
    const int depth = 10000;
    char *text = malloc((size_t)depth * 2 + 2);
    const char *openers[] = {"(", "-", "sin(", "x^", "+"};
    for (size_t k = 0; k < sizeof openers / sizeof openers[0]; k++) {
        size_t width = strlen(openers[k]), at = 0;
        char *buf = malloc((size_t)depth * width + 2);
        for (int i = 0; i < depth; i++, at += width) memcpy(buf + at, openers[k], width);
        buf[at++] = 'x';
        buf[at] = '\0';
        CHECK(ex_parse(pool, buf, resolve, &resolver, &err) == EX_NONE);
        CHECK_MSG(strcmp(err.message, "expression nested too deeply") == 0,
                  "nesting with '%s': \"%s\"", openers[k], err.message);
        free(buf);
    }
    /* With parentheses, the 201st level (column 201) is the first one refused. */
    for (int i = 0; i < depth; i++) text[i] = '(';
    text[depth] = '\0';
    CHECK(ex_parse(pool, text, resolve, &resolver, &err) == EX_NONE);
    CHECK(err.column == 201);
    free(text);
    ex_pool_free(pool);
}

/* ---- Printing ---- */

static void test_print(void)
{
    ExPool *pool = ex_pool_new();
    static const char *const cases[][2] = {
        {"a - (b - c)", "a - (b - c)"},
        {"a - b - c", "a - b - c"},
        {"a + (b + c)", "a + (b + c)"},
        {"(a + b) + c", "a + b + c"},
        {"a/(b*c)", "a/(b*c)"},
        {"a/b/c", "a/b/c"},
        {"a/(b/c)", "a*c/b"}, /* quotients are moved out of products and denominators */
        {"a*(b/c)", "a*b/c"},
        {"a*b/c", "a*b/c"},
        {"(a*b)*c", "a*b*c"},
        {"a*(b*c)", "a*(b*c)"},
        {"(a + b)^2", "(a + b)^2"},
        {"(a*b)^2", "(a*b)^2"},
        {"-x^2", "-x^2"},
        {"(-x)^2", "(-x)^2"},
        {"2^3^x", "2^3^x"},
        {"(2^x)^3", "(2^x)^3"},
        {"x^-2", "x^(-2)"},
        {"x^(-y)", "x^(-y)"},
        {"(-2)^x", "(-2)^x"},
        {"x*2", "2*x"},
        {"x + 2", "2 + x"},
        {"x - 2", "x - 2"},
        {"x + -2", "x - 2"},
        {"-2 + x", "x - 2"},
        {"x - -2", "2 + x"},
        {"2*-x", "-2*x"},
        {"x*(-2)", "-2*x"},
        {"-a*b", "-a*b"},
        {"-(a*b)", "-a*b"},
        {"(-a)*b", "-a*b"},
        {"a*(-b)", "-a*b"},
        {"x/(-y)", "-x/y"},
        {"-(a + b)", "-(a + b)"},
        {"-(a - b)*c", "-(a - b)*c"},
        {"a - -b", "a + b"},
        {"a + -b", "a - b"},
        {"-a - b", "-a - b"},
        {"-2 - x", "-2 - x"},
        {"-(sin(phi)/beta)*u1", "-sin(phi)/beta*u1"},
        {"atan2(y, x)", "atan2(y, x)"},
        {"min(-x, y^2)", "min(-x, y^2)"},
        {"sin(x)^2 + cos(x)^2", "sin(x)^2 + cos(x)^2"},
        {"J_t*alpha1", "J_t*alpha1"},
        {"effort(b3)*2", "2*effort(b3)"},
        {"flow(b0) - effort(b1)", "flow(b0) - effort(b1)"},
        {"0.1", "0.1"},
        {"1/3", "0.3333333333333333"},
        {"2/3", "0.6666666666666666"},
        {"pi", "3.141592653589793"},
        {"1e-5", "1e-05"},
        {"1e20*x", "1e+20*x"},
        {"0.1 + 0.2", "0.30000000000000004"},
        {"2^-1", "0.5"},
        {"1/0", "1/0"},
        {"-1/0", "-1/0"},
        {"123456789012", "123456789012"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        check_print(pool, cases[i][0], cases[i][1]);
    /* No name function: variables still print. */
    char *text = ex_print(pool, ex_var(pool, 7), NULL, NULL);
    CHECK_STR(text, "v7");
    bg_free(text);
    CHECK(ex_print(pool, EX_NONE, name_of, NULL) == NULL);
    ex_pool_free(pool);
}

/* print -> parse returns the very node; print of that gives the same text. */
static int round_trips(ExPool *pool, ExNode node, const char *origin)
{
    char *text = ex_print(pool, node, name_of, NULL);
    if (!text) {
        CHECK_MSG(0, "print of \"%s\" failed", origin);
        return 0;
    }
    ExError err;
    ExNode back = ex_parse(pool, text, resolve, &resolver, &err);
    char *again = back != EX_NONE ? ex_print(pool, back, name_of, NULL) : NULL;
    int ok = back == node && again && strcmp(again, text) == 0;
    CHECK_MSG(ok, "round trip of \"%s\": printed \"%s\", read back as \"%s\" (%s)", origin, text,
              again ? again : "-", back == EX_NONE ? err.message : "other node");
    bg_free(text);
    bg_free(again);
    return ok;
}

/* 1 if node holds an operation on constants other than a division by zero: the constructors
 * fold every one whose result is finite, so one left is an overflow (1e300*1e300) or a NaN
 * (sqrt(-2)), which the parser refuses to build. */
static int holds_unfolded_constant(ExPool *pool, ExNode root)
{
    size_t n = ex_pool_size(pool);
    char *seen = calloc(n, 1);
    ExNode *stack = malloc(n * sizeof *stack);
    int count = 0, found = 0;
    stack[count++] = root;
    seen[root] = 1;
    while (count > 0 && !found) {
        const ExNodeData *data = node_of(pool, stack[--count]);
        if (data->a == EX_NONE) continue;
        double x = NAN, y = 1; /* x is read below even when a is no constant */
        int constants = ex_is_const(pool, data->a, &x) &&
                        (data->b == EX_NONE || ex_is_const(pool, data->b, &y));
        int by_zero = (data->op == EX_DIV && y == 0) || (data->op == EX_POW && x == 0) ||
                      (data->op == EX_LOG && x == 0);
        if (constants && !by_zero) found = 1;
        ExNode operands[2] = {data->a, data->b};
        for (int k = 0; k < 2; k++)
            if (operands[k] != EX_NONE && !seen[operands[k]]) {
                seen[operands[k]] = 1;
                stack[count++] = operands[k];
            }
    }
    free(seen);
    free(stack);
    return found;
}

/* The printed node does not parse, and the parser says why: a constant that overflows or is
 * not a number. */
static int refuses_text_of(ExPool *pool, ExNode node)
{
    char *text = ex_print(pool, node, name_of, NULL);
    ExError err;
    ExNode back = text ? ex_parse(pool, text, resolve, &resolver, &err) : EX_NONE;
    int ok = text && back == EX_NONE &&
             (strstr(err.message, " overflows") || strstr(err.message, " is not a number"));
    CHECK_MSG(ok, "\"%s\" holds a constant that overflows or is NaN, yet reads back as %s", text,
              back != EX_NONE ? "a node" : err.message);
    bg_free(text);
    return ok;
}

static void test_round_trip(void)
{
    static const char *const texts[] = {
        "x",
        "2.5",
        "-3",
        "pi",
        "x + y",
        "x - y",
        "x*y",
        "x/y",
        "x^y",
        "-x",
        "x + y + z",
        "x - (y + z)",
        "x - (y - z)",
        "x*(y*z)",
        "x/(y/z)",
        "(x/y)/z",
        "x^y^z",
        "(x^y)^z",
        "-(x^y)",
        "(-x)^y",
        "-x*y",
        "x*-y",
        "-x/-y",
        "-(x + y)*z",
        "-(x*y + z)",
        "x^-y",
        "x^(-y*z)",
        "2*x + 3*y - 4*z",
        "x*2 + y*(-3)",
        "sin(x)*cos(y)/tan(z)",
        "asin(x) + acos(y) - atan(z)",
        "sinh(x)*cosh(y)^tanh(z)",
        "exp(-x^2/2)/sqrt(2*pi)",
        "log(abs(x) + 1)",
        "atan2(y - 1, -x)",
        "min(x, -y) + max(-x, y)",
        "pow(x + 1, y - 1)",
        "-sin(phi)/beta*u1",
        "alpha1^2/2",
        "J_t*(u1 - x)/m",
        "effort(b1)*flow(b2)",
        "1e-300*x",
        /* constant factors that would overflow if combined stay apart (1e300*1e300 alone is
         * an error: test_errors) */
        "1e300*(1e300*x)",
        "1e300*x*1e300",
        "-1e300*(1e300*x)",
        /* divisions by zero stay as written */
        "1/0*x",
        "0/0",
        "log(0) + x",
        "0^-1",
        "0.1*x + 0.2*y",
        "x - 1/3",
        "x/3 - y/7",
        "(x + 1)*(x - 1)",
        "-(-x)",
        "x*x*x",
        "2^x*3^y",
        "(-2)^x + (-x)^2",
        "-x^2 - -y^2",
        "abs(-x)",
        "-abs(x)",
        "x - x*y",
        "x/(x + y)",
        "-(x/(y*z))",
        "-(x*y)/z",
        "-2/x",
        "-2*x/y",
        "-(2/x)*y",
        "x*(2/y)",
        "exp(x)^2",
        "sqrt(x^2 + y^2)",
        "1/(1 + exp(-x))",
        "x*1e-7 - 2.5e-300",
        "-1/0*x",
        "(x + y)^-2",
        "3 - x",
        "-3 - x",
        "(3 - x)*(x - 3)",
        "-(3 - x)",
        "min(x, x + 1)",
        "x^0.5 + x^1.5",
        /* found by make fuzz: a negated quotient that starts with 0 (-0 is the constant 0) */
        "0 /+0 /+01e-3*x /+-3*x /+4",
        "-(0*x/y)",
        "-(0/0)",
        "-(0/0)*x",
        "x/-(0/0)",
        "-(0/0)^x",
    };
    ExPool *pool = ex_pool_new();
    for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++)
        round_trips(pool, parse_ok(pool, texts[i]), texts[i]);

    /* Random expressions exercise every rule against the printer. */
    Rng rng = {0x9e3779b97f4a7c15ull};
    ExNode recent[64];
    int n_recent = 0, failures = 0;
    int refused = 0;
    for (int i = 0; i < 3000 && failures < 5; i++) {
        ExNode node = random_expr(pool, &rng, 1 + i % 6, recent, &n_recent);
        if (holds_unfolded_constant(pool, node)) {
            refused++;
            if (!refuses_text_of(pool, node)) failures++;
        } else if (!round_trips(pool, node, "random")) {
            failures++;
        }
    }
    CHECK_MSG(refused > 10 && refused < 1000, "%d of the random expressions hold 1e300*1e300 or the like",
              refused);
    ex_pool_free(pool);
}

/* The classes make fuzz found (issue 12, item 10): what the parser accepts, ex_print writes
 * back within the parser's limits; what it could not write back, the parser refuses. */
static void test_written_back(void)
{
    ExPool *pool = ex_pool_new();
    ExError err;
    /* -(0/0): 0/0 is a division by zero, kept as written, and its negation a NEG node. Written
     * -0/0 it would read back as (-0)/0 = 0/0, another node. */
    ExNode zero = ex_const(pool, 0);
    ExNode negated = parse_ok(pool, "-(0/0)");
    CHECK(is_node(pool, negated, EX_NEG, ex_div(pool, zero, zero), EX_NONE));
    CHECK(node_of(pool, ex_div(pool, zero, zero))->op == EX_DIV);
    round_trips(pool, negated, "-(0/0)");

    /* 1e200*(1e200*x) is kept as written: at x = 1e-300 it is 1e200*1e-100 = 1e100, where the
     * folded inf*x would be inf (and print as "inf*x", which does not parse). */
    ExNode apart = parse_ok(pool, "1e200*(1e200*x)");
    double vars[N_NAMED] = {1e-300};
    CHECK_NEAR(ex_eval(pool, apart, vars) / 1e100, 1, 1e-15);
    round_trips(pool, apart, "1e200*(1e200*x)");

    /* x^-x^-...^-x, k times: the text reads 1 + 2k levels deep (each ^ and each - one level),
     * its print x^(-x^(-...)) 1 + 3k (the parenthesis one more). k = 66 prints 199 levels and
     * round-trips; k = 67 would print 202, more than the parser reads (200), so it is refused
     * though its own text is only 135 deep. */
    for (int k = 66; k <= 67; k++) {
        char text[512];
        size_t at = 0;
        for (int i = 0; i < k; i++, at += 3) memcpy(text + at, "x^-", 3);
        memcpy(text + at, "x", 2);
        ExNode node = ex_parse(pool, text, resolve, &resolver, &err);
        if (k == 66) {
            CHECK_MSG(node != EX_NONE, "x^- %d times: %s", k, err.message);
            if (node != EX_NONE) round_trips(pool, node, "x^-x^-...");
        } else {
            CHECK_MSG(node == EX_NONE && strstr(err.message, "nested too deeply"),
                      "x^- %d times: %s", k, node == EX_NONE ? err.message : "accepted");
        }
    }

    /* sign(x) is (x > 0) - (x < 0): x written twice. Nested k times, the print spells out
     * n(k) = 2 n(k-1) + 5 nodes (-, >, 0, <, 0 and x twice), n(0) = 1: n(k) = 6*2^k - 5.
     * At most 2^20 may be written: k = 17 (786427) is read and written back, k = 18
     * (1572859) is refused rather than printed as megabytes (at 60 levels, 2^60 nodes). */
    for (int k = 17; k <= 18; k++) {
        char text[256];
        size_t at = 0;
        for (int i = 0; i < k; i++, at += 5) memcpy(text + at, "sign(", 5);
        text[at++] = 'x';
        for (int i = 0; i < k; i++) text[at++] = ')';
        text[at] = '\0';
        ExNode node = ex_parse(pool, text, resolve, &resolver, &err);
        if (k == 17) {
            CHECK_MSG(node != EX_NONE, "sign nested %d times: %s", k, err.message);
            if (node != EX_NONE) round_trips(pool, node, "sign(sign(...))");
        } else {
            CHECK_MSG(node == EX_NONE && strstr(err.message, "too large"),
                      "sign nested %d times: %s", k, node == EX_NONE ? err.message : "accepted");
        }
    }
    ex_pool_free(pool);
}

static void test_latex(void)
{
    ExPool *pool = ex_pool_new();
    static const char *const cases[][2] = {
        {"alpha1^2/2", "\\frac{\\alpha_{1}^{2}}{2}"},
        {"sqrt(x)", "\\sqrt{x}"},
        {"sin(phi)/beta", "\\frac{\\sin\\left(\\phi\\right)}{\\beta}"},
        {"-sin(phi)/beta*u1", "-\\frac{\\sin\\left(\\phi\\right)}{\\beta} u_{1}"},
        {"J_t*x", "J_{t} x"},
        {"x*2", "2 x"},
        {"x*3*y", "3 x y"},
        {"x*2^y", "x \\cdot 2^{y}"},
        {"(a + b)*c", "\\left(a + b\\right) c"},
        {"a - (b + c)", "a - \\left(b + c\\right)"},
        {"a + (b + c)", "a + b + c"},
        {"a*(b - c)", "a \\left(b - c\\right)"},
        {"-x^2", "-x^{2}"},
        {"(-x)^2", "\\left(-x\\right)^{2}"},
        {"(a/b)^2", "\\left(\\frac{a}{b}\\right)^{2}"},
        {"x^(y + 1)", "x^{1 + y}"},
        {"exp(-x)", "e^{-x}"},
        {"exp(x)^2", "\\left(e^{x}\\right)^{2}"},
        {"abs(x - y)", "\\left|x - y\\right|"},
        {"log(x)", "\\ln\\left(x\\right)"},
        {"atan2(y, x)", "\\operatorname{atan2}\\left(y, x\\right)"},
        {"asin(x) + tanh(y)", "\\arcsin\\left(x\\right) + \\tanh\\left(y\\right)"},
        {"max(x, 0.5)", "\\max\\left(x, 0.5\\right)"},
        {"1.5e-7*m", "1.5 \\cdot 10^{-7} m"},
        {"1e20", "10^{20}"},
        {"x - 2", "x - 2"},
        {"effort(b2)", "\\mathrm{effort(b2)}"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        check_latex(pool, cases[i][0], cases[i][1]);

    static const char *const names[][2] = {
        {"alpha", "\\alpha"},
        {"Omega", "\\Omega"},
        {"Alpha", "A"},
        {"omicron", "o"},
        {"x", "x"},
        {"m", "m"},
        {"x_t", "x_{t}"},
        {"J_t", "J_{t}"},
        {"mass", "\\mathrm{mass}"},
        {"x12", "x_{12}"},
        {"alpha1", "\\alpha_{1}"},
        {"phi2", "\\phi_{2}"},
        {"omega_n", "\\omega_{n}"},
        {"alpha1_x", "\\alpha_{1,x}"},
        {"x_ref", "x_{\\mathrm{ref}}"},
        {"v_alpha", "v_{\\alpha}"},
        {"x_i_j", "x_{i,j}"},
        {"R2D2", "\\mathrm{R2D}_{2}"},
        {"a#b", "\\mathrm{a\\#b}"},
        {"_x", "\\mathrm{\\_x}"},
        {"k_", "k"},
    };
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++) {
        char *latex = ex_latex_name(names[i][0]);
        CHECK_MSG(latex && strcmp(latex, names[i][1]) == 0,
                  "latex name \"%s\" = \"%s\", expected \"%s\"", names[i][0],
                  latex ? latex : "(null)", names[i][1]);
        bg_free(latex);
    }
    CHECK(ex_latex_name(NULL) == NULL);
    ex_pool_free(pool);
}

/* ---- Derivatives ---- */

/* Central difference of node in variable var at the point vars. */
static double central_difference(ExPool *pool, ExNode node, int var, double *vars, double h)
{
    double saved = vars[var];
    vars[var] = saved + h;
    double up = ex_eval(pool, node, vars);
    vars[var] = saved - h;
    double down = ex_eval(pool, node, vars);
    vars[var] = saved;
    return (up - down) / (2 * h);
}

static void test_diff_symbolic(void)
{
    ExPool *pool = ex_pool_new();
    ExNode x = ex_var(pool, X);
    CHECK(is_const_value(pool, ex_diff(pool, x, X), 1));
    CHECK(is_const_value(pool, ex_diff(pool, ex_var(pool, Y), X), 0));
    CHECK(is_const_value(pool, ex_diff(pool, ex_const(pool, 7), X), 0));
    CHECK(ex_diff(pool, parse_ok(pool, "x^2"), X) == parse_ok(pool, "2*x"));
    CHECK(ex_diff(pool, parse_ok(pool, "x^3"), X) == parse_ok(pool, "3*x^2"));
    CHECK(ex_diff(pool, parse_ok(pool, "sin(x)"), X) == parse_ok(pool, "cos(x)"));
    CHECK(ex_diff(pool, parse_ok(pool, "cos(x)"), X) == parse_ok(pool, "-sin(x)"));
    CHECK(ex_diff(pool, parse_ok(pool, "exp(x)"), X) == parse_ok(pool, "exp(x)"));
    CHECK(ex_diff(pool, parse_ok(pool, "log(x)"), X) == parse_ok(pool, "1/x"));
    CHECK(ex_diff(pool, parse_ok(pool, "1/x"), X) == parse_ok(pool, "-1/x^2"));
    CHECK(ex_diff(pool, parse_ok(pool, "3*x + y"), X) == ex_const(pool, 3));
    CHECK(ex_diff(pool, parse_ok(pool, "x*y"), Y) == x);
    CHECK(ex_diff(pool, parse_ok(pool, "x*y + sin(z)"), U1) == ex_const(pool, 0));
    CHECK(ex_diff(pool, parse_ok(pool, "min(x, y)"), Z) == ex_const(pool, 0));
    CHECK(ex_diff(pool, parse_ok(pool, "max(2*x, x + x)"), X) != EX_NONE);
    /* Port variables are variables like any other. */
    CHECK(ex_diff(pool, parse_ok(pool, "effort(b1)*flow(b1)"), EFFORT_VAR + 1) ==
          ex_var(pool, FLOW_VAR + 1));

    /* Memoized: asking again builds nothing. */
    ExNode f = parse_ok(pool, "sin(x*y)^2 + atan2(y, x)*exp(x/y)");
    ExNode df = ex_diff(pool, f, X);
    size_t size = ex_pool_size(pool);
    CHECK(ex_diff(pool, f, X) == df);
    CHECK(ex_pool_size(pool) == size);
    CHECK(ex_diff(pool, f, -1) == EX_NONE);

    /* Second derivative of x^3 is 6x, at a few exact points. */
    ExNode second = ex_diff(pool, ex_diff(pool, parse_ok(pool, "x^3"), X), X);
    for (double value = -2; value <= 2; value += 0.5) {
        double vars[N_NAMED] = {value};
        CHECK(ex_eval(pool, second, vars) == 6 * value);
    }
    ex_pool_free(pool);
}

static void test_diff_numeric(void)
{
    /* Each case: f, and a guard g. Points where |g| < 1e-3 are skipped: there f has a kink
     * (abs, min, max) and a difference quotient across it says nothing. Variables x, y lie in
     * [0.2, 0.9] (inside the domains of asin, acos, log, sqrt, x^y), z in +-[0.5, 2]. */
    static const char *const cases[][2] = {
        {"-x*y", NULL},
        {"sin(x*y)", NULL},
        {"cos(x^2 + y)", NULL},
        {"tan(x - y)", NULL},
        {"asin(x*y)", NULL},
        {"acos(x*y)", NULL},
        {"atan(x/y)", NULL},
        {"sinh(x - z)", NULL},
        {"cosh(x*z)", NULL},
        {"tanh(2*x - y*z)", NULL},
        {"exp(-x*y)", NULL},
        {"log(x + y)", NULL},
        {"sqrt(x*y + 1)", NULL},
        {"abs(z*x)", "z*x"},
        {"abs(x - y)", "x - y"},
        {"x + y", NULL},
        {"x - y*z", NULL},
        {"x*y*z", NULL},
        {"x/y", NULL},
        {"y/x", NULL},
        {"(x + 1)/(y^2 + 1)", NULL},
        {"z/(x*y)", NULL},
        {"x^3", NULL},
        {"x^0.5", NULL},
        {"x^-2", NULL},
        {"x^y", NULL},
        {"y^x", NULL},
        {"2^x", NULL},
        {"x^x", NULL},
        {"pow(x, y + 1)", NULL},
        {"(x*y)^z", NULL},
        {"atan2(y, x)", NULL},
        {"atan2(x - 0.5, z)", NULL},
        {"min(x, 2*y)", "x - 2*y"},
        {"max(x, 2*y)", "x - 2*y"},
        {"min(x^2, y*z)", "x^2 - y*z"},
        {"max(sin(x), y*z)", "sin(x) - y*z"},
        {"exp(sin(x))*log(y)", NULL},
        {"x*sqrt(y)*atan(x*y)", NULL},
        {"-sin(x)/y*z", NULL},
        {"sin(x)^2 + cos(x)^2", NULL},
        {"log(cosh(x*z)) - tanh(y)^2", NULL},
    };
    ExPool *pool = ex_pool_new();
    Rng rng = {0x2545f4914f6cdd1dull};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        ExNode f = parse_ok(pool, cases[i][0]);
        ExNode guard = cases[i][1] ? parse_ok(pool, cases[i][1]) : EX_NONE;
        const int vars_of_case[3] = {X, Y, Z};
        for (int k = 0; k < 3; k++) {
            int var = vars_of_case[k];
            ExNode df = ex_diff(pool, f, var);
            CHECK_MSG(df != EX_NONE, "d(%s)/d%s failed", cases[i][0], var_names[var]);
            int bad = 0;
            for (int sample = 0; sample < 25 && !bad; sample++) {
                double vars[N_NAMED] = {0};
                vars[X] = rng_uniform(&rng, 0.2, 0.9);
                vars[Y] = rng_uniform(&rng, 0.2, 0.9);
                vars[Z] = rng_uniform(&rng, 0.5, 2) * (rng_int(&rng, 2) ? 1 : -1);
                if (guard != EX_NONE && fabs(ex_eval(pool, guard, vars)) < 1e-3) continue;
                /* h = 1e-6 scaled by |v|. The central difference errs by about
                 * h^2/6*|f'''| (truncation, ~1e-12 here) plus eps*|f|/h (rounding,
                 * ~2e-10*|f|). A tolerance of 1e-6*(1 + |f'|) + 1e-8*|f| sits far above both
                 * yet far below the error of any wrong rule (a missing factor or a wrong sign
                 * errs by about |f'| itself). */
                double h = 1e-6 * fmax(1, fabs(vars[var]));
                double expected = central_difference(pool, f, var, vars, h);
                double value = ex_eval(pool, f, vars);
                double actual = ex_eval(pool, df, vars);
                double tolerance = 1e-6 * (1 + fabs(expected)) + 1e-8 * fabs(value);
                if (!(fabs(actual - expected) <= tolerance)) {
                    bad = 1;
                    char *text = ex_print(pool, df, name_of, NULL);
                    CHECK_MSG(0,
                              "d(%s)/d%s = %s at x=%.17g y=%.17g z=%.17g: %.17g, finite "
                              "difference %.17g",
                              cases[i][0], var_names[var], text, vars[X], vars[Y], vars[Z], actual,
                              expected);
                    bg_free(text);
                } else {
                    th_passed++;
                }
            }
        }
    }
    ex_pool_free(pool);
}

/* Every random expression's derivative, in every variable, matches finite differences
 * wherever f is smooth enough to check (values and derivatives finite and moderate). */
static void test_diff_random(void)
{
    ExPool *pool = ex_pool_new();
    Rng rng = {0xdeadbeefcafef00dull};
    ExNode recent[64];
    int n_recent = 0, checked = 0, failures = 0;
    for (int i = 0; i < 400 && failures < 5; i++) {
        ExNode f = random_expr(pool, &rng, 4, recent, &n_recent);
        int var = (int[]){X, Y, Z}[i % 3];
        ExNode df = ex_diff(pool, f, var);
        CHECK(df != EX_NONE);
        double vars[N_NAMED];
        for (int v = 0; v < N_NAMED; v++) vars[v] = rng_uniform(&rng, 0.3, 0.8);
        double value = ex_eval(pool, f, vars), actual = ex_eval(pool, df, vars);
        double h = 1e-6;
        double expected = central_difference(pool, f, var, vars, h);
        double coarse = central_difference(pool, f, var, vars, 1e-4);
        /* Skip points where f is not smooth at the scale of h: a kink of abs/min/max or a
         * pole nearby shows up as a disagreement between the two step sizes. */
        if (!isfinite(value) || !isfinite(actual) || !isfinite(expected) || fabs(value) > 1e6 ||
            fabs(expected) > 1e6 || fabs(expected - coarse) > 1e-4 * (1 + fabs(expected)))
            continue;
        checked++;
        double tolerance = 1e-5 * (1 + fabs(expected)) + 1e-8 * fabs(value);
        if (fabs(actual - expected) > tolerance) {
            failures++;
            char *text = ex_print(pool, f, name_of, NULL);
            CHECK_MSG(0, "d(%s)/d%s = %.17g, finite difference %.17g", text, var_names[var], actual,
                      expected);
            bg_free(text);
        } else {
            th_passed++;
        }
    }
    CHECK_MSG(checked > 100, "only %d random derivatives were checkable", checked);
    ex_pool_free(pool);
}

/* ex_gradient's entries and ex_tape_gradient's numbers against ex_diff's (checked against
 * finite differences above), at random points: the same function in another order, so equal
 * to rounding. */
static int gradient_agrees(ExPool *pool, ExNode f, Rng *rng, const char *text)
{
    int slot_of_var[N_NAMED];
    ExNode gradient[N_NAMED];
    for (int v = 0; v < N_NAMED; v++) slot_of_var[v] = v, gradient[v] = EX_NONE;
    if (ex_gradient(pool, f, slot_of_var, N_NAMED, gradient) < 0) {
        CHECK_MSG(0, "gradient of %s failed", text);
        return 0;
    }
    /* the tape's backward sweep (ex_tape_gradient), at one random point */
    ExTape *tape = ex_tape_new(pool, &f, 1);
    if (tape) {
        ExTapeView view;
        ex_tape_view(tape, &view);
        double vars[N_NAMED], out, one = 1;
        double *scratch = malloc(((size_t)view.n_scratch + 1) * sizeof *scratch);
        double *adjoint = malloc(((size_t)view.n_scratch + 1) * sizeof *adjoint);
        for (int w = 0; w < N_NAMED; w++) vars[w] = rng_uniform(rng, 0.3, 0.8);
        ex_tape_eval(tape, vars, scratch, &out);
        ex_tape_gradient(tape, scratch, &one, adjoint);
        for (int i = 0; i < view.n_vars; i++) {
            double forward = ex_eval(pool, ex_diff(pool, f, view.var_index[i]), vars);
            double reverse = adjoint[view.n_consts + i];
            if (!isfinite(forward)) continue;
            if (!(fabs(forward - reverse) <= 1e-12 * (1 + fabs(forward)))) {
                CHECK_MSG(0, "d(%s)/d%s: ex_tape_gradient %.17g, ex_diff %.17g", text,
                          var_names[view.var_index[i]], reverse, forward);
                break;
            }
        }
        free(scratch);
        free(adjoint);
        ex_tape_free(tape);
    }
    for (int v = 0; v < N_NAMED; v++) {
        ExNode df = ex_diff(pool, f, v);
        double constant;
        if (gradient[v] == EX_NONE) { /* left alone: ex_diff must see no dependence either */
            if (!(ex_is_const(pool, df, &constant) && constant == 0)) {
                CHECK_MSG(0, "gradient of %s: no entry in %s, ex_diff has one", text,
                          var_names[v]);
                return 0;
            }
            continue;
        }
        for (int sample = 0; sample < 5; sample++) {
            double vars[N_NAMED];
            for (int w = 0; w < N_NAMED; w++) vars[w] = rng_uniform(rng, 0.3, 0.8);
            double forward = ex_eval(pool, df, vars), reverse = ex_eval(pool, gradient[v], vars);
            if (!isfinite(forward) && !isfinite(reverse)) continue;
            if (!(fabs(forward - reverse) <= 1e-12 * (1 + fabs(forward)))) {
                CHECK_MSG(0, "d(%s)/d%s: ex_gradient %.17g, ex_diff %.17g", text, var_names[v],
                          reverse, forward);
                return 0;
            }
        }
    }
    th_passed++;
    return 1;
}

static void test_gradient(void)
{
    static const char *const cases[] = {
        "x*x", "x/x", "x^x", "sin(x*y)^2 + atan2(y, x)*exp(x/y)", "abs(x - y)*z",
        "min(x, 2*y) + max(y*z, x)", "sqrt(x*y + 1)/(z^2 + 1)", "log(cosh(x*z)) - tanh(y)^2",
        "if(x > y, x*z, y^3)", "(x*y)^z + y^x", "7"};
    ExPool *pool = ex_pool_new();
    Rng rng = {0x9e3779b97f4a7c15ull};
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++)
        gradient_agrees(pool, parse_ok(pool, cases[i]), &rng, cases[i]);
    {
        /* port variables are past N_NAMED; slot_of_var says which variables are asked for */
        int slots[FLOW_VAR + N_BONDS];
        ExNode gradient[2] = {EX_NONE, EX_NONE};
        for (int v = 0; v < FLOW_VAR + N_BONDS; v++) slots[v] = -1;
        slots[EFFORT_VAR + 1] = 0, slots[X] = 1;
        CHECK(ex_gradient(pool, parse_ok(pool, "effort(b1)*flow(b1) - 3*x"), slots,
                          FLOW_VAR + N_BONDS, gradient) == 0);
        CHECK(gradient[0] == ex_var(pool, FLOW_VAR + 1));
        CHECK(gradient[1] == ex_const(pool, -3));
    }
    ExNode recent[64];
    int n_recent = 0;
    for (int i = 0; i < 200; i++) {
        ExNode f = random_expr(pool, &rng, 4, recent, &n_recent);
        char *text = ex_print(pool, f, name_of, NULL);
        int agrees = gradient_agrees(pool, f, &rng, text ? text : "?");
        bg_free(text);
        if (!agrees) break;
    }
    /* A variable read only through a comparison has no entry (its derivative is 0). */
    {
        int slot_of_var[N_NAMED];
        ExNode gradient[N_NAMED];
        for (int v = 0; v < N_NAMED; v++) slot_of_var[v] = v, gradient[v] = EX_NONE;
        CHECK(ex_gradient(pool, parse_ok(pool, "if(y > 0, x, 0)"), slot_of_var, N_NAMED,
                          gradient) == 0);
        CHECK(gradient[Y] == EX_NONE);
        CHECK(ex_eval(pool, gradient[X], (double[N_NAMED]){[Y] = 1}) == 1);
    }
    ex_pool_free(pool);

    /* What it is for: a sum over a whole model, left to right (as the energy audit's power),
     * whose gradient ex_diff would take in one walk of the sum per variable. Here 10^5 terms
     * sum_k x_k^2: one sweep, d/dx_k = 2 x_k. */
    enum { N_TERMS = 100000 };
    ExPool *big = ex_pool_new();
    int *slot_of_var = malloc(N_TERMS * sizeof *slot_of_var);
    ExNode *gradient = malloc(N_TERMS * sizeof *gradient);
    ExNode sum = ex_const(big, 0);
    for (int k = 0; k < N_TERMS; k++) {
        sum = ex_add(big, sum, ex_binary(big, EX_POW, ex_var(big, k), ex_const(big, 2)));
        slot_of_var[k] = k;
        gradient[k] = EX_NONE;
    }
    CHECK(ex_gradient(big, sum, slot_of_var, N_TERMS, gradient) == 0);
    int right = 1;
    for (int k = 0; k < N_TERMS && right; k++)
        right = gradient[k] == ex_mul(big, ex_const(big, 2), ex_var(big, k));
    CHECK_MSG(right, "d(sum x_k^2)/dx_k is not 2*x_k for every k");
    free(slot_of_var);
    free(gradient);
    ex_pool_free(big);
}

/* ---- Evaluation ---- */

/* The number of operator nodes reachable from root, counted independently of the tape. */
static int count_operators(ExPool *pool, ExNode root, unsigned char *seen)
{
    int count = 0;
    ExNode *stack = malloc(ex_pool_size(pool) * sizeof *stack + sizeof *stack);
    int top = 0;
    stack[top++] = root;
    seen[root] = 1;
    while (top > 0) {
        ExNodeData data_copy;
        const ExNodeData *data = ex_node(pool, stack[--top], &data_copy);
        if (data->op == EX_CONST || data->op == EX_VAR) continue;
        count++;
        ExNode operands[2] = {data->a, data->b};
        for (int i = 0; i < 2; i++)
            if (operands[i] != EX_NONE && !seen[operands[i]]) {
                seen[operands[i]] = 1;
                stack[top++] = operands[i];
            }
    }
    free(stack);
    return count;
}

static void test_eval(void)
{
    ExPool *pool = ex_pool_new();
    double vars[N_NAMED] = {0.7, -1.3, 2.1};
    const double x = vars[X], y = vars[Y], z = vars[Z];
    ExNode f = parse_ok(pool, "sin(x)*y + exp(z)/2");
    CHECK_NEAR(ex_eval(pool, f, vars), sin(x) * y + exp(z) / 2, 1e-15);
    ExNode g = parse_ok(pool, "atan2(y, x) - min(x, y)^2 + max(x, z)*abs(y)");
    CHECK_NEAR(ex_eval(pool, g, vars), atan2(y, x) - pow(fmin(x, y), 2) + fmax(x, z) * fabs(y),
               1e-15);
    ExNode h = parse_ok(pool, "sqrt(z)*log(x) + cosh(y)/tanh(z) - asin(x)*acos(x/2) + tan(y)");
    CHECK_NEAR(ex_eval(pool, h, vars),
               sqrt(z) * log(x) + cosh(y) / tanh(z) - asin(x) * acos(x / 2) + tan(y), 1e-14);
    CHECK(ex_eval(pool, ex_const(pool, 4.5), NULL) == 4.5);
    CHECK(ex_eval(pool, ex_var(pool, Y), vars) == y);
    CHECK(isnan(ex_eval(pool, EX_NONE, vars)));

    /* A tape over several roots, including a constant, a bare variable and a repeat. */
    ExNode five = ex_const(pool, 5), var_z = ex_var(pool, Z);
    ExNode roots[6] = {f, five, var_z, g, f, h};
    ExTape *tape = ex_tape_new(pool, roots, 6);
    CHECK(tape != NULL);
    CHECK(ex_tape_n_roots(tape) == 6);
    unsigned char *seen = calloc(ex_pool_size(pool), 1);
    int operators = 0;
    for (int r = 0; r < 6; r++)
        if (!seen[roots[r]]) operators += count_operators(pool, roots[r], seen);
    free(seen);
    CHECK(ex_tape_n_instructions(tape) == operators); /* shared nodes appear once */
    double *scratch = malloc((size_t)ex_tape_n_scratch(tape) * sizeof *scratch);
    double out[6];
    ex_tape_eval(tape, vars, scratch, out);
    for (int r = 0; r < 6; r++) CHECK(same_bits(out[r], ex_eval(pool, roots[r], vars)));
    CHECK(out[1] == 5 && out[2] == z);
    free(scratch);
    ex_tape_free(tape);
    ex_tape_free(NULL);
    CHECK(ex_tape_new(pool, (ExNode[]){f, EX_NONE}, 2) == NULL);
    tape = ex_tape_new(pool, NULL, 0);
    CHECK(tape && ex_tape_n_roots(tape) == 0 && ex_tape_n_instructions(tape) == 0);
    ex_tape_free(tape);

    /* Random expressions: ex_eval and the tape agree bit for bit (NaN included). */
    Rng rng = {0x0123456789abcdefull};
    ExNode recent[64], batch[200];
    int n_recent = 0;
    for (int i = 0; i < 200; i++) batch[i] = random_expr(pool, &rng, 1 + i % 7, recent, &n_recent);
    tape = ex_tape_new(pool, batch, 200);
    scratch = malloc((size_t)ex_tape_n_scratch(tape) * sizeof *scratch);
    double batch_out[200];
    int mismatches = 0;
    for (int trial = 0; trial < 20; trial++) {
        double point[N_NAMED];
        for (int v = 0; v < N_NAMED; v++) point[v] = rng_uniform(&rng, -3, 3);
        ex_tape_eval(tape, point, scratch, batch_out);
        for (int i = 0; i < 200; i++)
            if (!same_bits(batch_out[i], ex_eval(pool, batch[i], point))) mismatches++;
    }
    CHECK_MSG(mismatches == 0, "%d tape results differ from ex_eval", mismatches);
    free(scratch);
    ex_tape_free(tape);

    /* A DAG whose tree would have 2^3000 leaves: e_{k+1} = 0.5*e_k + 0.5*e_k. Linear
     * evaluation finishes; the value stays x exactly (halving and doubling are exact). */
    ExNode e = ex_var(pool, X);
    for (int k = 0; k < 3000; k++) {
        ExNode half = ex_mul(pool, ex_const(pool, 0.5), e);
        e = ex_add(pool, half, half);
    }
    CHECK(ex_eval(pool, e, vars) == x);
    ExNode de = ex_diff(pool, e, X);
    CHECK(ex_eval(pool, de, vars) == 1);
    tape = ex_tape_new(pool, &e, 1);
    CHECK(tape && ex_tape_n_instructions(tape) == 6000);
    scratch = malloc((size_t)ex_tape_n_scratch(tape) * sizeof *scratch);
    ex_tape_eval(tape, vars, scratch, out);
    CHECK(out[0] == x);
    free(scratch);
    ex_tape_free(tape);
    ex_pool_free(pool);
}

/* A parsed flat sum is a left-deep chain as long as the text: nothing may recurse on it. */
static void test_long_chain(void)
{
    const int n_terms = 100000;
    char *text = malloc((size_t)n_terms * 4 + 1);
    size_t at = 0;
    for (int i = 0; i < n_terms; i++) {
        memcpy(text + at, i ? " + x" : "x", i ? 4 : 1);
        at += i ? 4 : 1;
    }
    text[at] = '\0';
    ExPool *pool = ex_pool_new();
    ExNode chain = parse_ok(pool, text);
    double vars[N_NAMED] = {0.5, 2};
    CHECK(ex_eval(pool, chain, vars) == n_terms * 0.5);
    CHECK(is_const_value(pool, ex_diff(pool, chain, X), n_terms));
    char *printed = ex_print(pool, chain, name_of, NULL);
    CHECK(printed && strcmp(printed, text) == 0);
    bg_free(printed);
    char *latex = ex_print_latex(pool, chain, name_of, NULL);
    CHECK(latex && strlen(latex) == at);
    bg_free(latex);
    ExNode map[N_NAMED];
    for (int v = 0; v < N_NAMED; v++) map[v] = EX_NONE;
    map[X] = ex_var(pool, Y);
    ExSubst *subst = ex_subst_new(pool, map, N_NAMED);
    ExNode replaced = ex_subst_apply(subst, chain);
    CHECK(ex_eval(pool, replaced, vars) == n_terms * 2.0);
    ex_subst_free(subst);
    ExTape *tape = ex_tape_new(pool, &chain, 1);
    double *scratch = malloc((size_t)ex_tape_n_scratch(tape) * sizeof *scratch), out;
    ex_tape_eval(tape, vars, scratch, &out);
    CHECK(out == n_terms * 0.5);
    free(scratch);
    ex_tape_free(tape);
    free(text);
    ex_pool_free(pool);
}

static int tree_depth(ExPool *pool, ExNode node)
{
    ExNodeData data_copy;
    const ExNodeData *data = ex_node(pool, node, &data_copy);
    if (data->a == EX_NONE) return 0;
    int depth_a = tree_depth(pool, data->a);
    int depth_b = data->b == EX_NONE ? 0 : tree_depth(pool, data->b);
    return 1 + (depth_a > depth_b ? depth_a : depth_b);
}

static void test_sum(void)
{
    const int n = 100000;
    ExPool *pool = ex_pool_new();
    ExNode *terms = malloc((size_t)n * sizeof *terms);
    double *vars = malloc((size_t)n * sizeof *vars);
    for (int i = 0; i < n; i++) {
        terms[i] = ex_var(pool, i);
        vars[i] = i * 0.5;
    }
    ExNode sum = ex_sum(pool, terms, n);
    CHECK(sum != EX_NONE);
    int depth = tree_depth(pool, sum);
    /* halves down to chains of at most 16 terms: depth <= ceil(log2(n)) + 16 = 33, not n */
    CHECK_MSG(depth >= 17 && depth <= 33, "depth of a sum of %d terms is %d, expected 17..33", n,
              depth);
    /* Every partial sum is a multiple of 0.5 below 2^52: the total is exact. */
    const double expected = 0.5 * (double)(n - 1) * n / 2;
    CHECK(ex_eval(pool, sum, vars) == expected);
    ExTape *tape = ex_tape_new(pool, &sum, 1);
    CHECK(tape && ex_tape_n_instructions(tape) == n - 1);
    double *scratch = malloc((size_t)ex_tape_n_scratch(tape) * sizeof *scratch), out;
    ex_tape_eval(tape, vars, scratch, &out);
    CHECK(out == expected);
    CHECK(is_const_value(pool, ex_diff(pool, sum, 777), 1));
    free(scratch);
    ex_tape_free(tape);
    free(terms);
    free(vars);
    ex_pool_free(pool);
}

/* A million nodes: construction is amortized O(1) and hash-consing still finds them. */
static void test_scale(void)
{
    const int n = 500000;
    ExPool *pool = ex_pool_new();
    ExNode *terms = malloc((size_t)n * sizeof *terms);
    for (int i = 0; i < n; i++)
        terms[i] = ex_mul(pool, ex_const(pool, i + 2.0), ex_var(pool, i % 1000));
    size_t size = ex_pool_size(pool);
    CHECK(size == (size_t)2 * n + 1000);
    int same = 1;
    for (int i = 0; i < n; i++)
        same &= ex_mul(pool, ex_var(pool, i % 1000), ex_const(pool, i + 2.0)) == terms[i];
    CHECK(same);
    CHECK(ex_pool_size(pool) == size);
    ExNode sum = ex_sum(pool, terms, n);
    CHECK(ex_pool_size(pool) >= (size_t)1000000);
    double vars[1000];
    for (int v = 0; v < 1000; v++) vars[v] = 1;
    /* sum of (i + 2) for i < n, an integer far below 2^53 */
    CHECK(ex_eval(pool, sum, vars) == (double)n * (n - 1) / 2 + 2.0 * n);
    free(terms);
    ex_pool_free(pool);
}

/* ---- Substitution and variables ---- */

static void test_subst(void)
{
    ExPool *pool = ex_pool_new();
    ExNode map[N_NAMED];
    for (int v = 0; v < N_NAMED; v++) map[v] = EX_NONE;
    map[X] = parse_ok(pool, "y + 1");
    ExSubst *subst = ex_subst_new(pool, map, N_NAMED);
    CHECK(subst != NULL);
    ExNode squared = ex_subst_apply(subst, parse_ok(pool, "x*x"));
    CHECK(squared == parse_ok(pool, "(y + 1)*(y + 1)"));
    CHECK(ex_subst_apply(subst, parse_ok(pool, "x*x")) == squared);
    CHECK(ex_subst_apply(subst, parse_ok(pool, "z")) == parse_ok(pool, "z"));
    CHECK(ex_subst_apply(subst, parse_ok(pool, "sin(x) - z")) == parse_ok(pool, "sin(y + 1) - z"));
    CHECK(ex_subst_apply(subst, parse_ok(pool, "atan2(x, 2)")) ==
          parse_ok(pool, "atan2(1 + y, 2)"));
    CHECK(ex_subst_apply(subst, ex_const(pool, 3)) == ex_const(pool, 3));
    CHECK(ex_subst_apply(subst, EX_NONE) == EX_NONE);
    ex_subst_free(subst);
    ex_subst_free(NULL);

    /* Results are simplified: x -> 0 in x*y + z leaves z. */
    map[X] = ex_const(pool, 0);
    subst = ex_subst_new(pool, map, N_NAMED);
    CHECK(ex_subst_apply(subst, parse_ok(pool, "x*y + z")) == parse_ok(pool, "z"));
    CHECK(ex_subst_apply(subst, parse_ok(pool, "cos(x)*y")) == parse_ok(pool, "y"));
    ex_subst_free(subst);

    /* The map is read when a variable is met: it may be filled between calls. */
    for (int v = 0; v < N_NAMED; v++) map[v] = EX_NONE;
    subst = ex_subst_new(pool, map, N_NAMED);
    ExNode y2 = parse_ok(pool, "2*y");
    CHECK(ex_subst_apply(subst, y2) == y2);
    map[X] = ex_const(pool, 3);
    CHECK(ex_subst_apply(subst, parse_ok(pool, "x + y")) == parse_ok(pool, "3 + y"));
    /* Variables beyond n_map are kept. */
    CHECK(ex_subst_apply(subst, ex_var(pool, 500)) == ex_var(pool, 500));
    ex_subst_free(subst);

    /* A map entry that is no node fails cleanly. */
    map[Y] = 99999999;
    subst = ex_subst_new(pool, map, N_NAMED);
    CHECK(ex_subst_apply(subst, parse_ok(pool, "sin(y)")) == EX_NONE);
    ex_subst_free(subst);
    CHECK(ex_subst_new(pool, NULL, 3) == NULL);
    ex_pool_free(pool);
}

/* ex_import gives what substitution gives, builds only what the node needs, and a cleared
 * pool is empty and reusable. */
static void test_import(void)
{
    ExPool *pool = ex_pool_new(), *scratch = ex_pool_new();
    ExNode map[N_NAMED];
    for (int v = 0; v < N_NAMED; v++) map[v] = EX_NONE;
    map[X] = parse_ok(pool, "y + 1");
    map[Z] = parse_ok(pool, "-u1");
    ExSubst *subst = ex_subst_new(pool, map, N_NAMED);
    static const char *const texts[] = {"x*x - z", "sin(x)/(2*z) + y", "x - -z", "-z - x + 3*z",
                                        "atan2(z, x)^2", "alpha1"};
    for (int round = 0; round < 2; round++) /* the second time in the cleared scratch pool */
        for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++) {
            ExNode form = parse_ok(scratch, texts[i]);
            CHECK_MSG(ex_import(pool, scratch, form, map, N_NAMED) ==
                          ex_subst_apply(subst, parse_ok(pool, texts[i])), "%s", texts[i]);
            if (round) ex_pool_clear(scratch);
        }
    CHECK(ex_pool_size(scratch) == 0);
    ex_subst_free(subst);

    /* Only what the node depends on joins the pool: x - y - z from its terms leaves -y behind
     * in the scratch pool, not in the target. */
    ExNode terms[3] = {ex_var(scratch, X), ex_neg(scratch, ex_var(scratch, Y)),
                       ex_neg(scratch, ex_var(scratch, Z))};
    ExNode sum = ex_sum(scratch, terms, 3);
    ExPool *target = ex_pool_new();
    for (int v = 0; v < N_NAMED; v++) map[v] = EX_NONE;
    CHECK(ex_import(target, scratch, sum, map, N_NAMED) == parse_ok(target, "x - y - z"));
    CHECK(ex_pool_size(target) == 5); /* x, y, z, x - y, x - y - z */
    CHECK(ex_import(target, scratch, EX_NONE, map, N_NAMED) == EX_NONE);
    CHECK(ex_import(target, scratch, sum, NULL, 2) == EX_NONE);
    ex_pool_clear(scratch);
    CHECK(ex_var(scratch, Y) == 0); /* ids start again */
    ex_pool_clear(NULL);
    ex_pool_free(target);
    ex_pool_free(scratch);
    ex_pool_free(pool);
}

/* Hash-consing finds a node again however it was stored: as the first parent of an operand,
 * in the table (both operands already had a parent), with a == b, unary, and across the
 * growth of the first chunk; a cleared pool builds the same ids again. */
static void test_sharing(void)
{
    ExPool *pool = ex_pool_new();
    enum { N_BUILT = 3000 };
    static ExNode built[N_BUILT], left[N_BUILT], right[N_BUILT];
    static int op_of[N_BUILT];
    static const int ops[] = {EX_ADD, EX_SUB, EX_MUL, EX_DIV, EX_POW, EX_ATAN2, EX_MIN, EX_SIN, EX_EXP};
    for (int round = 0; round < 2; round++) {
        uint32_t seed = 12345;
        ExNode leaves[8];
        for (int v = 0; v < 6; v++) leaves[v] = ex_var(pool, v);
        leaves[6] = ex_const(pool, 2);
        leaves[7] = ex_const(pool, 3.5);
        int n = 0;
        for (int i = 0; i < N_BUILT; i++) {
            seed = seed * 1103515245u + 12345u;
            int pick = (int)(seed >> 16);
            /* operands: leaves, recent nodes (a fresh first parent), or old ones (shared) */
            ExNode a = n > 0 && pick % 3 ? built[n - 1 - (pick >> 4) % (n < 4 ? n : 4)] : leaves[pick % 8];
            ExNode b = n > 0 && pick % 5 < 2 ? built[(pick >> 6) % n] : leaves[(pick >> 3) % 8];
            if (pick % 11 == 0) b = a;
            int op = ops[(pick >> 9) % (int)(sizeof ops / sizeof ops[0])];
            ExNode node = op == EX_SIN || op == EX_EXP ? ex_unary(pool, op, a) : ex_binary(pool, op, a, b);
            CHECK(node != EX_NONE);
            if (round == 0) {
                op_of[i] = op;
                left[i] = a;
                right[i] = b;
                built[n++] = node;
            } else {
                CHECK_MSG(node == built[n], "node %d: %d in the cleared pool, %d before", i, node, built[n]);
                n++;
            }
        }
        size_t size = ex_pool_size(pool);
        for (int i = 0; i < N_BUILT; i++) { /* every one found again, nothing new */
            ExNode again = op_of[i] == EX_SIN || op_of[i] == EX_EXP ? ex_unary(pool, op_of[i], left[i])
                                                                      : ex_binary(pool, op_of[i], left[i], right[i]);
            CHECK_MSG(again == built[i], "node %d built again gives %d, not %d", i, again, built[i]);
        }
        CHECK(ex_pool_size(pool) == size && size > 1000);
        ex_pool_clear(pool);
        CHECK(ex_pool_size(pool) == 0);
    }
    ex_pool_free(pool);
}

/* Variables made before ex_pool_index_vars are found again after it (moved from the table to
 * the array), new ones too, beyond the indexed range as well, and a cleared pool is clean. */
static void test_index_vars(void)
{
    ExPool *pool = ex_pool_new();
    for (int round = 0; round < 2; round++) {
        ExNode early = ex_var(pool, 90000), sum = ex_add(pool, early, ex_var(pool, 7));
        CHECK(ex_pool_index_vars(pool, 100000) == 0);
        CHECK(ex_var(pool, 90000) == early);
        CHECK(ex_add(pool, ex_var(pool, 90000), ex_var(pool, 7)) == sum);
        ExNode late = ex_var(pool, 5), beyond = ex_var(pool, 200000);
        CHECK(late != early && beyond != late && ex_var(pool, 5) == late && ex_var(pool, 200000) == beyond);
        CHECK(node_of(pool, beyond)->var == 200000 && node_of(pool, late)->var == 5);
        CHECK(ex_pool_size(pool) == 5);
        ex_pool_clear(pool); /* the second round starts from the cleared pool */
        CHECK(ex_pool_size(pool) == 0);
        CHECK(ex_var(pool, 3) == 0 && ex_var(pool, 200000) == 1 && ex_var(pool, 3) == 0);
        ex_pool_clear(pool);
    }
    CHECK(ex_pool_index_vars(NULL, 3) == -1 && ex_pool_index_vars(pool, -1) == -1);
    /* ex_diff_forget: a derivative taken again after it is the same node, and nothing new */
    ExNode law = ex_div(pool, ex_binary(pool, EX_POW, ex_var(pool, 4), ex_const(pool, 2)),
                        ex_mul(pool, ex_const(pool, 2), ex_var(pool, 9)));
    ExNode d = ex_diff(pool, law, 4);
    size_t size = ex_pool_size(pool);
    ex_diff_forget(pool);
    ex_diff_forget(pool);
    CHECK(ex_diff(pool, law, 4) == d && ex_pool_size(pool) == size);
    ex_diff_forget(NULL);
    ex_pool_free(pool);
}

typedef struct {
    int count[300];
    int calls;
} VarCounts;

static void count_var(void *user, int var)
{
    VarCounts *counts = user;
    counts->calls++;
    if (var >= 0 && var < 300) counts->count[var]++;
}

static void test_visit_vars(void)
{
    ExPool *pool = ex_pool_new();
    VarCounts counts = {{0}, 0};
    ExNode f = parse_ok(pool, "x*y + sin(x) + effort(b3)*x - y^2 + 4");
    CHECK(ex_visit_vars(pool, f, count_var, &counts) == 0);
    CHECK(counts.calls == 3);
    CHECK(counts.count[X] == 1 && counts.count[Y] == 1 && counts.count[EFFORT_VAR + 3] == 1);
    memset(&counts, 0, sizeof counts);
    CHECK(ex_visit_vars(pool, ex_const(pool, 1), count_var, &counts) == 0 && counts.calls == 0);
    CHECK(ex_visit_vars(pool, ex_var(pool, Z), count_var, &counts) == 0 && counts.count[Z] == 1);
    CHECK(ex_visit_vars(pool, EX_NONE, count_var, &counts) == -1);

    /* Many variables, each used many times, across repeated calls on a growing pool. */
    for (int round = 0; round < 3; round++) {
        ExNode terms[600];
        for (int i = 0; i < 600; i++)
            terms[i] = ex_mul(pool, ex_var(pool, i % 300), ex_var(pool, (i * 7 + round) % 300));
        memset(&counts, 0, sizeof counts);
        CHECK(ex_visit_vars(pool, ex_sum(pool, terms, 600), count_var, &counts) == 0);
        int all_once = counts.calls == 300;
        for (int v = 0; v < 300; v++) all_once &= counts.count[v] == 1;
        CHECK(all_once);
    }
    /* Small walks (marked in the pool's little set) between big ones (marked in the array):
     * each walk must start clean. Walk k sees x_k, x_{k+1} and the shared y; its nodes are
     * shared with walks k-1 and k+1. */
    ExNode shared = ex_mul(pool, ex_var(pool, 299), ex_var(pool, 298));
    int clean = 1;
    for (int k = 0; k < 250; k++) {
        ExNode small = ex_add(pool, ex_mul(pool, ex_var(pool, k), ex_var(pool, k + 1)), shared);
        memset(&counts, 0, sizeof counts);
        clean &= ex_visit_vars(pool, small, count_var, &counts) == 0 && counts.calls == 4 &&
                 counts.count[k] == 1 && counts.count[k + 1] == 1 && counts.count[299] == 1;
        if (k % 50 == 0) { /* a big walk in between */
            ExNode terms[200];
            for (int i = 0; i < 200; i++) terms[i] = ex_mul(pool, ex_var(pool, i), ex_const(pool, i + 2));
            memset(&counts, 0, sizeof counts);
            clean &= ex_visit_vars(pool, ex_sum(pool, terms, 200), count_var, &counts) == 0 &&
                     counts.calls == 200;
        }
    }
    CHECK(clean);
    ex_pool_free(pool);
}

/* A host program may set a locale whose decimal point is ','; expressions keep '.'. Runs
 * only where such a locale is installed. */
static void test_locale(void)
{
    char saved[64];
    snprintf(saved, sizeof saved, "%s", setlocale(LC_NUMERIC, NULL));
    if (!setlocale(LC_NUMERIC, "de_DE.UTF-8") && !setlocale(LC_NUMERIC, "de_DE.utf8") &&
        !setlocale(LC_NUMERIC, "fr_FR.UTF-8"))
        return;
    if (strcmp(localeconv()->decimal_point, ",") == 0) {
        ExPool *pool = ex_pool_new();
        CHECK(parse_ok(pool, "2.5*x") == ex_mul(pool, ex_const(pool, 2.5), ex_var(pool, X)));
        check_print(pool, "0.25 + x", "0.25 + x");
        check_print(pool, "1/3", "0.3333333333333333");
        check_latex(pool, "1.5e-7*m", "1.5 \\cdot 10^{-7} m");
        ex_pool_free(pool);
    }
    setlocale(LC_NUMERIC, saved);
}

/* ---- Out of memory ---- */

typedef struct {
    long budget; /* allocations left before failing; < 0: unlimited */
    long live;   /* blocks currently allocated */
    int failed;  /* an allocation was refused */
} AllocState;

static void *failing_alloc(void *user, void *ptr, size_t size)
{
    AllocState *state = user;
    if (size == 0) {
        if (ptr) state->live--;
        free(ptr);
        return NULL;
    }
    if (state->budget == 0) {
        state->failed = 1;
        return NULL;
    }
    if (state->budget > 0) state->budget--;
    void *grown = realloc(ptr, size);
    if (grown && !ptr) state->live++;
    return grown;
}

/* One pass over the whole interface. Any step may fail; then it is retried with unlimited
 * memory on the same objects, which must still be consistent. Results are compared with
 * values that do not depend on allocation. */
static void oom_scenario(AllocState *state)
{
#define RETRY(expr, ok)                                                                            \
    do {                                                                                           \
        expr;                                                                                      \
        if (!(ok)) {                                                                               \
            state->budget = -1;                                                                    \
            expr;                                                                                  \
        }                                                                                          \
    } while (0)
    ExPool *pool;
    RETRY(pool = ex_pool_new(), pool != NULL);
    ExError err;
    ExNode f;
    RETRY(f = ex_parse(pool, "sin(phi)/beta*u1 + x^2 - exp(-y*x)", resolve, &resolver, &err),
          f != EX_NONE);
    CHECK(f != EX_NONE);
    ExNode bad;
    RETRY(bad = ex_parse(pool, "x + alpha9", resolve, &resolver, &err),
          strcmp(err.message, "out of memory") != 0);
    CHECK(bad == EX_NONE && strcmp(err.message, "unknown name 'alpha9'") == 0);
    ExNode df;
    RETRY(df = ex_diff(pool, f, X), df != EX_NONE);
    char *text;
    RETRY(text = ex_print(pool, df, name_of, NULL), text != NULL);
    CHECK_STR(text, "2*x + exp(-y*x)*y");
    bg_free(text);
    char *latex;
    RETRY(latex = ex_print_latex(pool, f, name_of, NULL), latex != NULL);
    CHECK_STR(latex, "\\frac{\\sin\\left(\\phi\\right)}{\\beta} u_{1} + x^{2} - e^{-y x}");
    bg_free(latex);
    ExNode map[N_NAMED];
    for (int v = 0; v < N_NAMED; v++) map[v] = EX_NONE;
    map[Y] = ex_var(pool, Z);
    ExSubst *subst;
    RETRY(subst = ex_subst_new(pool, map, N_NAMED), subst != NULL);
    ExNode g;
    RETRY(g = ex_subst_apply(subst, f), g != EX_NONE);
    ex_subst_free(subst);
    ExNode terms[300];
    for (int i = 0; i < 300; i++) {
        RETRY(terms[i] = ex_mul(pool, ex_var(pool, i % 7), ex_const(pool, i + 0.5)),
              terms[i] != EX_NONE);
    }
    ExNode sum;
    RETRY(sum = ex_sum(pool, terms, 300), sum != EX_NONE);
    ExNode roots[4] = {f, df, g, sum};
    ExTape *tape;
    RETRY(tape = ex_tape_new(pool, roots, 4), tape != NULL);
    double vars[N_NAMED] = {0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9};
    double scratch[2000], out[4];
    CHECK(ex_tape_n_scratch(tape) <= 2000);
    ex_tape_eval(tape, vars, scratch, out);
    ex_tape_free(tape);
    double value;
    RETRY(value = ex_eval(pool, f, vars), !isnan(value));
    const double x = vars[X], y = vars[Y], z = vars[Z];
    const double expected_f = sin(vars[PHI]) / vars[BETA] * vars[U1] + x * x - exp(-y * x);
    CHECK_NEAR(value, expected_f, 1e-14);
    CHECK_NEAR(out[0], expected_f, 1e-14);
    CHECK_NEAR(out[1], 2 * x + exp(-y * x) * y, 1e-14);
    CHECK_NEAR(out[2], sin(vars[PHI]) / vars[BETA] * vars[U1] + x * x - exp(-z * x), 1e-14);
    double expected_sum = 0;
    for (int i = 0; i < 300; i++) expected_sum += vars[i % 7] * (i + 0.5);
    CHECK_NEAR(out[3], expected_sum, 1e-10);
    VarCounts counts;
    int status;
    RETRY((memset(&counts, 0, sizeof counts), status = ex_visit_vars(pool, f, count_var, &counts)),
          status == 0);
    CHECK(counts.calls == 5);
    char *name;
    RETRY(name = ex_latex_name("alpha1_x"), name != NULL);
    CHECK_STR(name, "\\alpha_{1,x}");
    bg_free(name);
    ex_pool_free(pool);
#undef RETRY
}

static void test_out_of_memory(void)
{
    AllocState state = {-1, 0, 0};
    bg_set_allocator(failing_alloc, &state);
    int completed = 0;
    for (long budget = 0; budget < 5000 && !completed; budget++) {
        state.budget = budget;
        state.failed = 0;
        oom_scenario(&state);
        completed = !state.failed;
        CHECK_MSG(state.live == 0, "budget %ld: %ld blocks leaked", budget, state.live);
    }
    CHECK(completed);
    bg_set_allocator(NULL, NULL);
}

/* The switched laws' operators (issue 11): they print and read back to the same node, their
 * values follow their definitions (ex_eval and the tape agree bit for bit), and their
 * derivatives are those of the branch taken: d if(c, a, b) = if(c, da, db), comparisons 0. */
static void test_switched(void)
{
    ExPool *pool = ex_pool_new();
    static const char *const texts[] = {
        "if(x >= 1, 1.5, -2)",   "if(x < y, x, y)",       "(x > 0) - (x < 0)",
        "if(x <= 0 and y != 1, x*y, sin(x))", "if(not(x == y) or z > 2, 1, 0)",
        "x + if(x > 1, x^2, 0)", "-if(y < 0, 2*x, x/2)",
    };
    for (size_t i = 0; i < sizeof texts / sizeof texts[0]; i++)
        round_trips(pool, parse_ok(pool, texts[i]), texts[i]);
    /* values at points on both sides of each switch */
    static const struct {
        const char *text;
        double x, y, want;
    } values[] = {
        {"if(x >= 1, 1.5, -2)", 1, 0, 1.5},     {"if(x >= 1, 1.5, -2)", 0.999, 0, -2},
        {"step(x)", 0, 0, 1},                   {"step(x)", -1e-300, 0, 0},
        {"sign(x)", -3, 0, -1},                 {"sign(x)", 0, 0, 0},
        {"sign(x)", 2, 0, 1},                   {"sat(x, -1, 2)", 5, 0, 2},
        {"sat(x, -1, 2)", -5, 0, -1},           {"sat(x, -1, 2)", 0.5, 0, 0.5},
        {"pulse(x, 1, 2)", 0.5, 0, 0},          {"pulse(x, 1, 2)", 1, 0, 1},
        {"pulse(x, 1, 2)", 2.999, 0, 1},        {"pulse(x, 1, 2)", 3, 0, 0},
        {"x < y and y < 2", 1, 1.5, 1},         {"x < y and y < 2", 1, 2.5, 0},
        {"not(x) or y", 0, 0, 1},               {"not(x) or y", 3, 0, 0},
        {"if(x > 0, log(x), 7)", -1, 0, 7}, /* the branch not taken is not evaluated into a NaN */
    };
    double vars[N_NAMED + 1] = {0}, scratch[256], out[1];
    for (size_t i = 0; i < sizeof values / sizeof values[0]; i++) {
        ExNode node = parse_ok(pool, values[i].text);
        vars[X] = values[i].x, vars[Y] = values[i].y;
        double got = ex_eval(pool, node, vars);
        CHECK_MSG(got == values[i].want, "%s at x = %g, y = %g: %.17g, expected %g", values[i].text,
                  values[i].x, values[i].y, got, values[i].want);
        ExTape *tape = ex_tape_new(pool, &node, 1);
        CHECK(tape && ex_tape_n_scratch(tape) <= 256);
        if (tape && ex_tape_n_scratch(tape) <= 256) {
            ex_tape_eval(tape, vars, scratch, out);
            CHECK_MSG(same_bits(out[0], got), "%s: tape %.17g, ex_eval %.17g", values[i].text,
                      out[0], got);
        }
        ex_tape_free(tape);
    }
    /* derivatives: the taken branch's, on both sides */
    ExNode law = parse_ok(pool, "if(x >= 1, x^3, 2*x)");
    ExNode d = ex_diff(pool, law, X);
    vars[X] = 2;
    CHECK_NEAR(ex_eval(pool, d, vars), 12, 0);
    vars[X] = 0.5;
    CHECK_NEAR(ex_eval(pool, d, vars), 2, 0);
    ExNode comparison = parse_ok(pool, "x > y");
    CHECK(is_const_value(pool, ex_diff(pool, comparison, X), 0));
    check_latex(pool, "if(x >= 1, 1.5, -2)", "\\operatorname{if}\\left(x \\geq 1, 1.5, -2\\right)");
    ex_pool_free(pool);
}

void suite_expr(void)
{
    init_names();
    test_construction();
    test_simplify();
    test_parse();
    test_errors();
    test_print();
    test_round_trip();
    test_written_back();
    test_switched();
    test_latex();
    test_diff_symbolic();
    test_diff_numeric();
    test_diff_random();
    test_gradient();
    test_eval();
    test_long_chain();
    test_sum();
    test_scale();
    test_subst();
    test_import();
    test_sharing();
    test_index_vars();
    test_visit_vars();
    test_locale();
    test_out_of_memory();
}
