/* Evaluation: one expression directly, or many through a flat tape of instructions that the
 * solver runs at every residual (and native.c turns into C). */
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "expr_pool.h"

/* ---- Evaluation ------------------------------------------------------------------------------ */

/* The nodes reachable from roots in post-order (operands before users), each once, with
 * their positions in that order either in a hash map (cost proportional to what is reached:
 * ex_eval of a small expression in a big pool) or in a dense array indexed by node id (cost
 * proportional to the largest root id, but several times faster: ex_tape_new, where the roots
 * usually reach most of the pool anyway). */
typedef struct {
    ExNode *order;
    int count, capacity;
    NodeMap position; /* node -> index in order, when dense is NULL */
    int32_t *dense;   /* dense[node] = index in order, or -1 */
} Reachable;

typedef struct {
    ExNode node;
    int expanded;
} WalkFrame;

static void reachable_free(Reachable *reach)
{
    bg_free(reach->order);
    bg_free(reach->dense);
    map_free(&reach->position);
}

static int reach_get(const Reachable *reach, ExNode node, int32_t *position)
{
    if (reach->dense) {
        *position = reach->dense[node];
        return *position >= 0;
    }
    return map_get(&reach->position, (uint64_t)node, position);
}

static int reach_put(Reachable *reach, ExNode node, int32_t position)
{
    if (reach->dense) {
        reach->dense[node] = position;
        return 0;
    }
    return map_put(&reach->position, (uint64_t)node, position);
}

static int walk_push(WalkFrame **stack, int *capacity, int *count, ExNode node)
{
    if (*count >= *capacity && bg_grow(stack, capacity, *count + 1, sizeof **stack) < 0) return -1;
    (*stack)[(*count)++] = (WalkFrame){node, 0};
    return 0;
}

static int collect_reachable(const ExPool *pool, const ExNode *roots, int n_roots, int dense,
                             Reachable *reach)
{
    memset(reach, 0, sizeof *reach);
    ExNode max_root = 0;
    for (int r = 0; r < n_roots; r++) {
        if (!valid_node(pool, roots[r])) return -1;
        if (roots[r] > max_root) max_root = roots[r];
    }
    if (dense) {
        /* Operands have smaller ids than their users, so no reachable id exceeds max_root. */
        reach->dense = bg_calloc((size_t)max_root + 1, sizeof *reach->dense);
        if (!reach->dense) return -1;
        memset(reach->dense, 0xff, ((size_t)max_root + 1) * sizeof *reach->dense);
    }
    WalkFrame *stack = NULL;
    int capacity = 0, count = 0, status = -1;
    int32_t position;
    for (int r = 0; r < n_roots; r++) {
        if (reach_get(reach, roots[r], &position)) continue;
        if (walk_push(&stack, &capacity, &count, roots[r]) < 0) goto done;
        while (count > 0) {
            WalkFrame *frame = &stack[count - 1];
            ExNode node = frame->node;
            if (reach_get(reach, node, &position)) {
                count--; /* reached twice before being emitted: done the first time */
                continue;
            }
            const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
            if (!frame->expanded && data->a != EX_NONE) {
                frame->expanded = 1;
                if (data->b != EX_NONE && !reach_get(reach, data->b, &position) &&
                    walk_push(&stack, &capacity, &count, data->b) < 0)
                    goto done;
                if (!reach_get(reach, data->a, &position) &&
                    walk_push(&stack, &capacity, &count, data->a) < 0)
                    goto done;
                continue;
            }
            if (bg_grow(&reach->order, &reach->capacity, reach->count + 1, sizeof *reach->order) <
                    0 ||
                reach_put(reach, node, reach->count) < 0)
                goto done;
            reach->order[reach->count++] = node;
            count--;
        }
    }
    status = 0;
done:
    bg_free(stack);
    if (status < 0) reachable_free(reach);
    return status;
}

static int32_t position_of(const Reachable *reach, ExNode node)
{
    int32_t position = 0;
    reach_get(reach, node, &position);
    return position;
}

double ex_eval(const ExPool *pool, ExNode node, const double *vars)
{
    if (!pool || !valid_node(pool, node)) return NAN;
    const ExNodeData root_copy = unpack(&REC(pool, node)), *root = &root_copy;
    if (root->op == EX_CONST) return root->value;
    if (root->op == EX_VAR) return vars ? vars[root->var] : NAN;
    Reachable reach;
    if (collect_reachable(pool, &node, 1, 0, &reach) < 0) return NAN;
    double *values = bg_malloc((size_t)reach.count * sizeof *values);
    if (!values) {
        reachable_free(&reach);
        return NAN;
    }
    for (int i = 0; i < reach.count; i++) {
        const ExNodeData data_copy = unpack(&REC(pool, reach.order[i])), *data = &data_copy;
        if (data->op == EX_CONST)
            values[i] = data->value;
        else if (data->op == EX_VAR)
            values[i] = vars ? vars[data->var] : NAN;
        else if (data->b == EX_NONE)
            values[i] = ex_apply_unary(data->op, values[position_of(&reach, data->a)]);
        else
            values[i] = ex_apply_binary(data->op, values[position_of(&reach, data->a)],
                                     values[position_of(&reach, data->b)]);
    }
    double result = values[reach.count - 1]; /* the root is emitted last */
    bg_free(values);
    reachable_free(&reach);
    return result;
}

/* ---- Tapes --------------------------------------------------------------------------------- */


/* Scratch layout: [constants | variables | one slot per operator node], so evaluation is a
 * memcpy of the constants, a gather of the variables and one pass over the operations. */
struct ExTape {
    int n_roots, n_consts, n_vars, n_ops, n_scratch;
    double *consts;     /* n_consts, copied to scratch[0 ..) */
    int32_t *var_index; /* n_vars: scratch[n_consts + i] = vars[var_index[i]] */
    int8_t *var_source; /* bound: scratch[n_consts + i] = sources[var_source[i]][var_index[i]] */
    ExTapeOp *ops;        /* n_ops, in dependency order */
    int32_t *root_slot; /* n_roots */
};

void ex_tape_free(ExTape *tape)
{
    if (!tape) return;
    bg_free(tape->consts);
    bg_free(tape->var_index);
    bg_free(tape->var_source);
    bg_free(tape->ops);
    bg_free(tape->root_slot);
    bg_free(tape);
}

ExTape *ex_tape_new(const ExPool *pool, const ExNode *roots, int n_roots)
{
    if (!pool || n_roots < 0 || (n_roots > 0 && !roots)) return NULL;
    Reachable reach;
    if (collect_reachable(pool, roots, n_roots, 1, &reach) < 0) return NULL;
    ExTape *tape = bg_calloc(1, sizeof *tape);
    int32_t *slot = bg_malloc(((size_t)reach.count + 1) * sizeof *slot);
    if (!tape || !slot) goto fail;
    for (int i = 0; i < reach.count; i++) {
        int op = rec_op(&REC(pool, reach.order[i]));
        if (op == EX_CONST)
            tape->n_consts++;
        else if (op == EX_VAR)
            tape->n_vars++;
        else
            tape->n_ops++;
    }
    tape->n_roots = n_roots;
    tape->n_scratch = reach.count;
    tape->consts = bg_malloc(((size_t)tape->n_consts + 1) * sizeof *tape->consts);
    tape->var_index = bg_malloc(((size_t)tape->n_vars + 1) * sizeof *tape->var_index);
    tape->ops = bg_malloc(((size_t)tape->n_ops + 1) * sizeof *tape->ops);
    tape->root_slot = bg_malloc(((size_t)n_roots + 1) * sizeof *tape->root_slot);
    if (!tape->consts || !tape->var_index || !tape->ops || !tape->root_slot) goto fail;
    int next_const = 0, next_var = 0, next_op = 0;
    for (int i = 0; i < reach.count; i++) {
        const ExNodeData data_copy = unpack(&REC(pool, reach.order[i])), *data = &data_copy;
        if (data->op == EX_CONST) {
            tape->consts[next_const] = data->value;
            slot[i] = next_const++;
        } else if (data->op == EX_VAR) {
            tape->var_index[next_var] = data->var;
            slot[i] = tape->n_consts + next_var++;
        } else {
            ExTapeOp *op = &tape->ops[next_op];
            slot[i] = tape->n_consts + tape->n_vars + next_op++;
            op->op = data->op;
            op->dst = slot[i];
            op->a = slot[position_of(&reach, data->a)]; /* operands come earlier in order */
            op->b = data->b != EX_NONE ? slot[position_of(&reach, data->b)] : op->a;
        }
    }
    for (int r = 0; r < n_roots; r++) tape->root_slot[r] = slot[position_of(&reach, roots[r])];
    bg_free(slot);
    reachable_free(&reach);
    return tape;
fail:
    bg_free(slot);
    reachable_free(&reach);
    ex_tape_free(tape);
    return NULL;
}

void ex_tape_view(const ExTape *tape, ExTapeView *view)
{
    *view = (ExTapeView){tape->n_consts, tape->n_vars, tape->n_ops, tape->n_roots, tape->n_scratch,
                         tape->consts, tape->var_index, tape->var_source, tape->ops,
                         tape->root_slot};
}

int ex_tape_n_roots(const ExTape *tape)
{
    return tape ? tape->n_roots : 0;
}

int ex_tape_n_scratch(const ExTape *tape)
{
    return tape ? tape->n_scratch : 0;
}

int ex_tape_n_instructions(const ExTape *tape)
{
    return tape ? tape->n_ops : 0;
}

/* One pass over the operations; the variables and constants are in scratch already. */
static inline void run_ops(const ExTape *tape, double *scratch)
{
    const ExTapeOp *op = tape->ops, *end = tape->ops + tape->n_ops;
    for (; op < end; op++) {
        const double x = scratch[op->a], y = scratch[op->b];
        double r;
        switch (op->op) {
        case EX_NEG: r = -x; break;
        case EX_SIN: r = sin(x); break;
        case EX_COS: r = cos(x); break;
        case EX_TAN: r = tan(x); break;
        case EX_ASIN: r = asin(x); break;
        case EX_ACOS: r = acos(x); break;
        case EX_ATAN: r = atan(x); break;
        case EX_SINH: r = sinh(x); break;
        case EX_COSH: r = cosh(x); break;
        case EX_TANH: r = tanh(x); break;
        case EX_EXP: r = exp(x); break;
        case EX_LOG: r = log(x); break;
        case EX_SQRT: r = sqrt(x); break;
        case EX_ABS: r = fabs(x); break;
        case EX_ADD: r = x + y; break;
        case EX_SUB: r = x - y; break;
        case EX_MUL: r = x * y; break;
        case EX_DIV: r = x / y; break;
        case EX_POW: r = pow(x, y); break;
        case EX_ATAN2: r = atan2(x, y); break;
        case EX_MIN: r = fmin(x, y); break;
        case EX_MAX: r = fmax(x, y); break;
        default: /* the switched laws' operations (NaN for no operation) */
            r = op->op >= EX_LT ? ex_apply_binary(op->op, x, y) : ex_apply_unary(op->op, x);
            break;
        }
        scratch[op->dst] = r;
    }
}

void ex_tape_eval(const ExTape *tape, const double *vars, double *scratch, double *out)
{
    if (!tape) return;
    if (tape->n_consts) memcpy(scratch, tape->consts, (size_t)tape->n_consts * sizeof *scratch);
    double *var_slots = scratch + tape->n_consts;
    for (int i = 0; i < tape->n_vars; i++) var_slots[i] = vars[tape->var_index[i]];
    run_ops(tape, scratch);
    for (int i = 0; i < tape->n_roots; i++) out[i] = scratch[tape->root_slot[i]];
}

int ex_tape_can_bind(const ExTape *tape, ExWhereFn where, void *user)
{
    if (!tape || tape->var_source) return 0;
    int32_t index;
    for (int i = 0; i < tape->n_vars; i++)
        if (tape->var_index[i] < 0 || where(user, tape->var_index[i], &index) < 0) return 0;
    return 1;
}

int ex_tape_bind(ExTape *tape, ExWhereFn where, void *user)
{
    if (!ex_tape_can_bind(tape, where, user)) return -1;
    int8_t *source = bg_malloc((size_t)tape->n_vars + 1);
    if (!source) return -1;
    for (int i = 0; i < tape->n_vars; i++) {
        int32_t index = 0;
        source[i] = (int8_t)where(user, tape->var_index[i], &index);
        tape->var_index[i] = index;
    }
    bg_free(tape->var_source);
    tape->var_source = source;
    return 0;
}

int ex_tape_eval_bound(const ExTape *tape, const double *const *sources, const double *minus,
                       double *scratch, double *out)
{
    if (!tape || !tape->var_source) return -1;
    if (tape->n_consts) memcpy(scratch, tape->consts, (size_t)tape->n_consts * sizeof *scratch);
    double *var_slots = scratch + tape->n_consts;
    for (int i = 0; i < tape->n_vars; i++) var_slots[i] = sources[tape->var_source[i]][tape->var_index[i]];
    run_ops(tape, scratch);
    /* x - x is 0 for a finite x and NaN for inf or NaN: one test covers the whole output */
    int bad = 0;
    if (minus) {
        for (int i = 0; i < tape->n_roots; i++) {
            double value = minus[i] - scratch[tape->root_slot[i]];
            out[i] = value;
            bad |= value - value != 0;
        }
    } else {
        for (int i = 0; i < tape->n_roots; i++) {
            double value = scratch[tape->root_slot[i]];
            out[i] = value;
            bad |= value - value != 0;
        }
    }
    if (!bad) return 0;
    for (int i = 0; i < tape->n_roots; i++)
        if (!isfinite(out[i])) return 1 + i;
    return 0;
}

/* The partials of r = op(x, y) in x (*dx) and y (*dy), as diff_rule gives them, except where
 * the function has no derivative: abs and min/max there take a side (a subgradient) rather
 * than NaN, the comparisons and and/or/not are constant away from their switch. */
static void op_partials(int op, double x, double y, double r, double *dx, double *dy)
{
    *dx = 0, *dy = 0;
    switch (op) {
    case EX_NEG: *dx = -1; break;
    case EX_SIN: *dx = cos(x); break;
    case EX_COS: *dx = -sin(x); break;
    case EX_TAN: *dx = 1 / (cos(x) * cos(x)); break;
    case EX_ASIN: *dx = 1 / sqrt(1 - x * x); break;
    case EX_ACOS: *dx = -1 / sqrt(1 - x * x); break;
    case EX_ATAN: *dx = 1 / (1 + x * x); break;
    case EX_SINH: *dx = cosh(x); break;
    case EX_COSH: *dx = sinh(x); break;
    case EX_TANH: *dx = 1 / (cosh(x) * cosh(x)); break;
    case EX_EXP: *dx = r; break;
    case EX_LOG: *dx = 1 / x; break;
    case EX_SQRT: *dx = 1 / (2 * r); break;
    case EX_ABS: *dx = x > 0 ? 1 : x < 0 ? -1 : 0; break;
    case EX_ADD: *dx = 1, *dy = 1; break;
    case EX_SUB: *dx = 1, *dy = -1; break;
    case EX_MUL: *dx = y, *dy = x; break;
    case EX_DIV: *dx = 1 / y, *dy = -x / (y * y); break;
    case EX_POW:
        *dx = y * pow(x, y - 1);
        *dy = r * log(x);
        break;
    case EX_ATAN2: /* atan2(x, y): (y dx - x dy)/(x^2 + y^2) */
        *dx = y / (x * x + y * y);
        *dy = -x / (x * x + y * y);
        break;
    case EX_MIN: *dx = x <= y, *dy = x > y; break;
    case EX_MAX: *dx = x >= y, *dy = x < y; break;
    case EX_IF: *dy = x != 0; break;
    default: break; /* comparisons, and, or, not */
    }
}

void ex_tape_gradient(const ExTape *tape, const double *scratch, const double *weights,
                      double *adjoint)
{
    if (!tape) return;
    memset(adjoint, 0, (size_t)tape->n_scratch * sizeof *adjoint);
    for (int i = 0; i < tape->n_roots; i++) adjoint[tape->root_slot[i]] += weights[i];
    for (const ExTapeOp *op = tape->ops + tape->n_ops - 1; op >= tape->ops; op--) {
        const double bar = adjoint[op->dst];
        if (bar == 0) continue; /* nothing above reads it (or only through a switch) */
        double dx, dy;
        op_partials(op->op, scratch[op->a], scratch[op->b], scratch[op->dst], &dx, &dy);
        /* constants' slots take no adjoint: their partials (log of a negative base) may be
         * NaN, and nothing reads them */
        if (op->a >= tape->n_consts) adjoint[op->a] += bar * dx;
        /* a unary op's b is its a, and its dy 0 */
        if (dy != 0 && op->b >= tape->n_consts) adjoint[op->b] += bar * dy;
    }
}
