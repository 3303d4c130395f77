/* Symbolic equality: an expression expanded into a sum of monomials over its atoms, so that
 * a - b can be seen to vanish when the hash-consed nodes of a and b differ (a*(b*c) and
 * (c*a)*b are different nodes of one value).
 *
 * Atoms are what the expansion does not look into: variables and the nodes of every other
 * operation (sin(phi), sqrt(...), a quotient by a sum), compared by node identity, so equal
 * subtrees are one atom because the pool shares them. +, -, *, / by a monomial and integer
 * powers are expanded; a monomial is a coefficient times atoms with integer exponents, kept
 * sorted, and a sum merges equal monomials. Terms are capped: an expansion that would grow
 * past the cap gives "undecided" rather than a long wait. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "expr.h"
#include "internal.h"

#define MAX_TERMS 2048   /* monomials in one sum */
#define MAX_FACTORS 24   /* atoms in one monomial */
#define MAX_POWER 8      /* integer powers expanded by repeated products */

typedef struct {
    double coef;
    int n;
    ExNode atom[MAX_FACTORS];
    int power[MAX_FACTORS];
} Monomial;

typedef struct {
    Monomial *terms;
    int n;
} Poly;

typedef struct {
    const ExPool *pool;
    int failed; /* too big, or out of memory: undecided */
} Expander;

static void poly_free(Poly *p)
{
    bg_free(p->terms);
    p->terms = NULL;
    p->n = 0;
}

static int poly_reserve(Expander *x, Poly *p, int n)
{
    if (n > MAX_TERMS) return x->failed = 1, -1;
    Monomial *grown = bg_realloc(p->terms, (size_t)(n > 0 ? n : 1) * sizeof *grown);
    if (!grown) return x->failed = 1, -1;
    p->terms = grown;
    return 0;
}

static Poly poly_monomial(Expander *x, double coef, ExNode atom, int power)
{
    Poly p = {0};
    if (poly_reserve(x, &p, 1) < 0) return p;
    p.terms[0] = (Monomial){.coef = coef, .n = atom == EX_NONE ? 0 : 1};
    p.terms[0].atom[0] = atom;
    p.terms[0].power[0] = power;
    p.n = 1;
    return p;
}

/* a * b of two monomials into out (atoms merged in order). 0, or -1 when too many atoms. */
static int monomial_mul(const Monomial *a, const Monomial *b, Monomial *out)
{
    int i = 0, j = 0;
    out->coef = a->coef * b->coef;
    out->n = 0;
    while (i < a->n || j < b->n) {
        ExNode atom;
        int power;
        if (j >= b->n || (i < a->n && a->atom[i] < b->atom[j])) {
            atom = a->atom[i], power = a->power[i++];
        } else if (i >= a->n || b->atom[j] < a->atom[i]) {
            atom = b->atom[j], power = b->power[j++];
        } else {
            atom = a->atom[i], power = a->power[i++] + b->power[j++];
        }
        if (power == 0) continue;
        if (out->n == MAX_FACTORS) return -1;
        out->atom[out->n] = atom;
        out->power[out->n++] = power;
    }
    return 0;
}

static int monomial_compare(const Monomial *a, const Monomial *b)
{
    if (a->n != b->n) return a->n < b->n ? -1 : 1;
    for (int k = 0; k < a->n; k++) {
        if (a->atom[k] != b->atom[k]) return a->atom[k] < b->atom[k] ? -1 : 1;
        if (a->power[k] != b->power[k]) return a->power[k] < b->power[k] ? -1 : 1;
    }
    return 0;
}

static int compare_terms(const void *a, const void *b)
{
    return monomial_compare(a, b);
}

/* Sorts and merges equal monomials; drops those whose coefficient cancels exactly. */
static void poly_normalize(Poly *p)
{
    if (p->n == 0) return;
    qsort(p->terms, (size_t)p->n, sizeof *p->terms, compare_terms);
    int out = 0;
    for (int k = 0; k < p->n; k++) {
        if (out > 0 && monomial_compare(&p->terms[out - 1], &p->terms[k]) == 0)
            p->terms[out - 1].coef += p->terms[k].coef;
        else
            p->terms[out++] = p->terms[k];
    }
    p->n = 0;
    for (int k = 0; k < out; k++)
        if (p->terms[k].coef != 0) p->terms[p->n++] = p->terms[k];
}

static Poly poly_add(Expander *x, Poly a, Poly b, double b_sign)
{
    Poly sum = {0};
    if (!x->failed && poly_reserve(x, &sum, a.n + b.n) == 0) {
        if (a.n > 0) memcpy(sum.terms, a.terms, (size_t)a.n * sizeof *a.terms);
        for (int k = 0; k < b.n; k++) {
            sum.terms[a.n + k] = b.terms[k];
            sum.terms[a.n + k].coef *= b_sign;
        }
        sum.n = a.n + b.n;
        poly_normalize(&sum);
    }
    poly_free(&a);
    poly_free(&b);
    return sum;
}

static Poly poly_mul(Expander *x, Poly a, Poly b)
{
    Poly product = {0};
    if (!x->failed && poly_reserve(x, &product, a.n * b.n) == 0) {
        for (int i = 0; i < a.n && !x->failed; i++)
            for (int j = 0; j < b.n; j++)
                if (monomial_mul(&a.terms[i], &b.terms[j], &product.terms[product.n++]) < 0)
                    x->failed = 1;
        poly_normalize(&product);
    }
    poly_free(&a);
    poly_free(&b);
    return product;
}

static Poly expand(Expander *x, ExNode node);

/* 1/b when b is one monomial (its exponents negated), else the atom b^-1. */
static Poly poly_inverse(Expander *x, Poly b, ExNode node)
{
    if (b.n == 1 && b.terms[0].coef != 0) {
        b.terms[0].coef = 1 / b.terms[0].coef;
        for (int k = 0; k < b.terms[0].n; k++) b.terms[0].power[k] = -b.terms[0].power[k];
        return b;
    }
    poly_free(&b);
    return poly_monomial(x, 1, node, -1);
}

static Poly expand(Expander *x, ExNode node)
{
    ExNodeData data;
    const ExNodeData *d = ex_node(x->pool, node, &data);
    Poly none = {0};
    if (!d || x->failed) return x->failed = 1, none;
    double exponent;
    switch ((ExOp)d->op) {
    case EX_CONST: return d->value == 0 ? none : poly_monomial(x, d->value, EX_NONE, 0);
    case EX_NEG: return poly_add(x, none, expand(x, d->a), -1);
    case EX_ADD: return poly_add(x, expand(x, d->a), expand(x, d->b), 1);
    case EX_SUB: return poly_add(x, expand(x, d->a), expand(x, d->b), -1);
    case EX_MUL: return poly_mul(x, expand(x, d->a), expand(x, d->b));
    case EX_DIV: return poly_mul(x, expand(x, d->a), poly_inverse(x, expand(x, d->b), d->b));
    case EX_POW:
        if (ex_is_const(x->pool, d->b, &exponent) && exponent == floor(exponent) &&
            fabs(exponent) <= MAX_POWER) {
            Poly base = expand(x, d->a), result = poly_monomial(x, 1, EX_NONE, 0);
            int n = (int)fabs(exponent);
            for (int k = 0; k < n && !x->failed; k++) {
                Poly copy = {0};
                if (poly_reserve(x, &copy, base.n) < 0) break;
                if (base.n > 0) memcpy(copy.terms, base.terms, (size_t)base.n * sizeof *base.terms);
                copy.n = base.n;
                result = poly_mul(x, result, copy);
            }
            poly_free(&base);
            return exponent < 0 ? poly_inverse(x, result, node) : result;
        }
        return poly_monomial(x, 1, node, 1);
    default: return poly_monomial(x, 1, node, 1);
    }
}

/* The largest |coefficient| of node's expansion; -1 when undecided. */
static double term_scale(Expander *x, ExNode node)
{
    Poly p = expand(x, node);
    double scale = 0;
    for (int k = 0; k < p.n; k++) scale = fmax(scale, fabs(p.terms[k].coef));
    poly_free(&p);
    return x->failed ? -1 : scale;
}

int ex_same_value(const ExPool *pool, ExNode a, ExNode b)
{
    if (a == b) return 1;
    if (a == EX_NONE || b == EX_NONE) return -1;
    Expander x = {pool, 0};
    /* Coefficients that should cancel can differ in the last bits when a product of constants
     * was folded in another order: a relative 1e-12 of the terms' size is far above those
     * roundings and far below any real coefficient's difference. */
    double scale = fmax(term_scale(&x, a), term_scale(&x, b));
    Poly difference = poly_add(&x, expand(&x, a), expand(&x, b), -1);
    int result = x.failed ? -1 : 1;
    for (int k = 0; k < difference.n && result == 1; k++)
        if (fabs(difference.terms[k].coef) > 1e-12 * scale) result = 0;
    poly_free(&difference);
    return result;
}
