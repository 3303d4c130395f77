/* Simplification for readers: a product or quotient is flattened into a coefficient and its
 * factors with integer powers, so that common factors cancel (m*r/beta*alpha2/(Jt*m) ->
 * r*alpha2/(beta*Jt)); a sum's terms that differ only in their coefficient are collected
 * (x + 2*x -> 3*x). Products are not distributed over sums, which stay factors (simplified
 * inside), so an expression never grows into its expansion. Rational coefficients are written
 * as fractions (x^2/(2*(Cap + y)^2), not 0.5*x^2/...).
 *
 * For printing: the constructors' own simplification stays light because a big model builds
 * millions of nodes; this pass is run on the few expressions a reader sees. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

#define MAX_FACTORS 32 /* more, and the product is left as it is */
#define MAX_TERMS 64   /* more, and the sum is left as it is */
#define MAX_POWER 16   /* integer powers flattened */

typedef struct {
    double coef;
    int n;
    ExNode atom[MAX_FACTORS];
    int power[MAX_FACTORS];
    int overflow;
} Term;

/* The memo: an open-addressing map node -> simplified node, as big as the expression (a
 * big model's pool is millions of nodes, an equation a few dozen). */
typedef struct {
    ExNode key, value;
} MemoSlot;

typedef struct {
    ExPool *pool;
    MemoSlot *memo;
    size_t capacity, used; /* capacity a power of two */
} Simplifier;

static size_t slot_of(const Simplifier *s, ExNode key)
{
    size_t mask = s->capacity - 1, at = ((size_t)key * 2654435761u) & mask;
    while (s->memo[at].key != EX_NONE && s->memo[at].key != key) at = (at + 1) & mask;
    return at;
}

static ExNode memo_get(const Simplifier *s, ExNode key)
{
    if (!s->memo) return EX_NONE;
    const MemoSlot *slot = &s->memo[slot_of(s, key)];
    return slot->key == key ? slot->value : EX_NONE;
}

static void memo_put(Simplifier *s, ExNode key, ExNode value)
{
    if (2 * (s->used + 1) > s->capacity) {
        size_t capacity = s->capacity ? 2 * s->capacity : 64;
        MemoSlot *old = s->memo, *grown = bg_malloc(capacity * sizeof *grown);
        if (!grown) return; /* without a memo: only slower */
        size_t old_capacity = s->capacity;
        s->memo = grown;
        s->capacity = capacity;
        for (size_t k = 0; k < capacity; k++) grown[k].key = EX_NONE;
        for (size_t k = 0; k < old_capacity; k++)
            if (old[k].key != EX_NONE) grown[slot_of(s, old[k].key)] = old[k];
        bg_free(old);
    }
    size_t at = slot_of(s, key);
    if (s->memo[at].key == EX_NONE) s->used++;
    s->memo[at] = (MemoSlot){key, value};
}

static ExNode simplify(Simplifier *s, ExNode node);

static void add_factor(Term *term, ExNode atom, int power)
{
    for (int k = 0; k < term->n; k++)
        if (term->atom[k] == atom) {
            term->power[k] += power;
            return;
        }
    if (term->n == MAX_FACTORS) {
        term->overflow = 1;
        return;
    }
    term->atom[term->n] = atom;
    term->power[term->n++] = power;
}

static int is_product_op(int op)
{
    return op == EX_MUL || op == EX_DIV || op == EX_NEG || op == EX_CONST;
}

/* node^power into term: products, quotients, negations, constants and integer powers are
 * looked into, anything else is a factor (simplified first). */
static void flatten(Simplifier *s, ExNode node, int power, Term *term)
{
    ExNodeData data;
    const ExNodeData *d = ex_node(s->pool, node, &data);
    if (!d) {
        term->overflow = 1;
        return;
    }
    double exponent;
    switch ((ExOp)d->op) {
    case EX_CONST: term->coef *= pow(d->value, power); return;
    case EX_NEG:
        if (power % 2 != 0) term->coef = -term->coef;
        flatten(s, d->a, power, term);
        return;
    case EX_MUL:
        flatten(s, d->a, power, term);
        flatten(s, d->b, power, term);
        return;
    case EX_DIV:
        flatten(s, d->a, power, term);
        flatten(s, d->b, -power, term);
        return;
    case EX_POW:
        if (ex_is_const(s->pool, d->b, &exponent) && exponent == floor(exponent) &&
            fabs(exponent) <= MAX_POWER && abs(power) <= MAX_POWER) {
            flatten(s, d->a, power * (int)exponent, term);
            return;
        }
        break;
    default: break;
    }
    ExNode simple = simplify(s, node);
    ExNodeData simple_data;
    const ExNodeData *sd = ex_node(s->pool, simple, &simple_data);
    /* a factor that simplified into a product (a sum of one term) is looked into; its
     * factors are simplified already, so this does not recurse again */
    if (sd && simple != node && is_product_op(sd->op)) {
        flatten(s, simple, power, term);
        return;
    }
    add_factor(term, simple, power);
}

/* p/q with small q when coef is such a fraction: (p, q), else (coef, 1). */
static void as_fraction(double coef, double *p, double *q)
{
    for (int denominator = 1; denominator <= 64; denominator++) {
        double numerator = coef * denominator;
        if (numerator == nearbyint(numerator) && fabs(numerator) < 1e15) {
            *p = numerator;
            *q = denominator;
            return;
        }
    }
    *p = coef;
    *q = 1;
}

static ExNode power_of(ExPool *pool, ExNode atom, int power)
{
    return power == 1 ? atom : ex_binary(pool, EX_POW, atom, ex_const(pool, power));
}

/* The term as an expression: coefficient and numerator factors over the denominator's. */
static ExNode build_term(ExPool *pool, const Term *term)
{
    double p, q;
    as_fraction(fabs(term->coef), &p, &q);
    ExNode num = EX_NONE, den = EX_NONE;
    if (p != 1) num = ex_const(pool, p);
    if (q != 1) den = ex_const(pool, q);
    for (int k = 0; k < term->n; k++) {
        if (term->power[k] > 0) {
            ExNode f = power_of(pool, term->atom[k], term->power[k]);
            num = num == EX_NONE ? f : ex_mul(pool, num, f);
        } else if (term->power[k] < 0) {
            ExNode f = power_of(pool, term->atom[k], -term->power[k]);
            den = den == EX_NONE ? f : ex_mul(pool, den, f);
        }
    }
    if (num == EX_NONE) num = ex_const(pool, 1);
    ExNode value = den == EX_NONE ? num : ex_div(pool, num, den);
    return term->coef < 0 ? ex_neg(pool, value) : value;
}

/* 1 if a and b have the same factors and powers (in any order). */
static int same_factors(const Term *a, const Term *b)
{
    int n_a = 0, n_b = 0;
    for (int k = 0; k < a->n; k++) n_a += a->power[k] != 0;
    for (int k = 0; k < b->n; k++) n_b += b->power[k] != 0;
    if (n_a != n_b) return 0;
    for (int i = 0; i < a->n; i++) {
        if (a->power[i] == 0) continue;
        int found = 0;
        for (int j = 0; j < b->n && !found; j++)
            found = b->atom[j] == a->atom[i] && b->power[j] == a->power[i];
        if (!found) return 0;
    }
    return 1;
}

typedef struct {
    Term terms[MAX_TERMS];
    int n, overflow;
} Sum;

/* The terms of node (sign +1 or -1) into sum, each flattened, like ones collected. */
static void collect(Simplifier *s, ExNode node, int sign, Sum *sum)
{
    ExNodeData data;
    const ExNodeData *d = ex_node(s->pool, node, &data);
    if (!d || sum->overflow) {
        sum->overflow = 1;
        return;
    }
    if (d->op == EX_ADD || d->op == EX_SUB) {
        collect(s, d->a, sign, sum);
        collect(s, d->b, d->op == EX_SUB ? -sign : sign, sum);
        return;
    }
    if (d->op == EX_NEG) {
        collect(s, d->a, -sign, sum);
        return;
    }
    Term term = {.coef = sign};
    flatten(s, node, 1, &term);
    if (term.overflow) {
        sum->overflow = 1;
        return;
    }
    for (int k = 0; k < sum->n; k++)
        if (same_factors(&sum->terms[k], &term)) {
            sum->terms[k].coef += term.coef;
            return;
        }
    if (sum->n == MAX_TERMS) {
        sum->overflow = 1;
        return;
    }
    sum->terms[sum->n++] = term;
}

/* A sum or a product: collected and rebuilt, or node itself when it is too big for that. */
static ExNode simplify_arithmetic(Simplifier *s, ExNode node)
{
    Sum *sum = bg_calloc(1, sizeof *sum);
    if (!sum) return node;
    collect(s, node, 1, sum);
    ExNode result = node;
    if (!sum->overflow) {
        result = EX_NONE;
        for (int k = 0; k < sum->n; k++) {
            const Term *term = &sum->terms[k];
            if (term->coef == 0) continue;
            if (result == EX_NONE) {
                result = build_term(s->pool, term);
                continue;
            }
            Term positive = *term;
            positive.coef = fabs(term->coef);
            ExNode built = build_term(s->pool, &positive);
            result = term->coef < 0 ? ex_sub(s->pool, result, built) : ex_add(s->pool, result, built);
        }
        if (result == EX_NONE) result = ex_const(s->pool, 0);
    }
    bg_free(sum);
    return result;
}

static ExNode simplify(Simplifier *s, ExNode node)
{
    if (node == EX_NONE) return EX_NONE;
    ExNode known = memo_get(s, node);
    if (known != EX_NONE) return known;
    ExNodeData data;
    const ExNodeData *d = ex_node(s->pool, node, &data);
    ExNode result = node;
    double exponent;
    if (!d) return EX_NONE;
    switch ((ExOp)d->op) {
    case EX_CONST:
    case EX_VAR: break;
    case EX_ADD:
    case EX_SUB:
    case EX_NEG:
    case EX_MUL:
    case EX_DIV: result = simplify_arithmetic(s, node); break;
    case EX_POW:
        if (ex_is_const(s->pool, d->b, &exponent) && exponent == floor(exponent) &&
            fabs(exponent) <= MAX_POWER) {
            result = simplify_arithmetic(s, node);
            break;
        }
        result = ex_binary(s->pool, EX_POW, simplify(s, d->a), simplify(s, d->b));
        break;
    default: /* a function or another operation: its operands simplified */
        if (ex_op_arity((ExOp)d->op) == 1)
            result = ex_unary(s->pool, (ExOp)d->op, simplify(s, d->a));
        else if (ex_op_arity((ExOp)d->op) == 2)
            result = ex_binary(s->pool, (ExOp)d->op, simplify(s, d->a), simplify(s, d->b));
        break;
    }
    if (result == EX_NONE) result = node; /* out of memory: as it was */
    memo_put(s, node, result);
    return result;
}

ExNode ex_simplify(ExPool *pool, ExNode node)
{
    if (node == EX_NONE) return EX_NONE;
    Simplifier s = {pool, NULL, 0, 0};
    ExNode result = simplify(&s, node);
    bg_free(s.memo);
    return result;
}
