/* The symbolic stage: differentiation, substitution, import from another pool and the visit
 * of an expression's variables, all with explicit stacks and memos (never recursion on depth). */
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "expr_pool.h"

/* ---- Differentiation --------------------------------------------------------------------- */

static int push_node(ExNode **stack, int *capacity, int *count, ExNode node)
{
    if (*count >= *capacity && bg_grow(stack, capacity, *count + 1, sizeof **stack) < 0) return -1;
    (*stack)[(*count)++] = node;
    return 0;
}

static uint64_t diff_key(ExNode node, int var)
{
    return (uint64_t)(uint32_t)node << 32 | (uint32_t)var;
}

/* 1 with *d set when d node / d var is known without work (a leaf, a node that cannot
 * depend on var, or memoized); *d is EX_NONE then only when out of memory. */
static int diff_known(ExPool *pool, ExNode node, int var, ExNode *d)
{
    const NodeRecord *record = &REC(pool, node);
    if (rec_op(record) == EX_VAR) {
        *d = ex_const(pool, record->a == var ? 1 : 0);
        return 1;
    }
    if (!(record->head & VAR_BIT(var))) {
        *d = ex_const(pool, 0);
        return 1;
    }
    int32_t memo;
    if (map_get(&pool->diff_memo, diff_key(node, var), &memo)) {
        *d = memo;
        return 1;
    }
    return 0;
}

static ExNode square(ExPool *pool, ExNode a)
{
    return ex_binary(pool, EX_POW, a, ex_const(pool, 2));
}

static int is_zero(const ExPool *pool, ExNode node)
{
    double value;
    return ex_is_const(pool, node, &value) && value == 0;
}

/* d node given the derivatives da, db of its operands. */
static ExNode diff_rule(ExPool *pool, ExNode node, ExNode da, ExNode db)
{
    const ExNodeData data = unpack(&REC(pool, node));
    const ExNode a = data.a, b = data.b;
    ExNode one = ex_const(pool, 1), two = ex_const(pool, 2);
    switch (data.op) {
    case EX_NEG: return ex_neg(pool, da);
    case EX_SIN: return ex_mul(pool, ex_unary(pool, EX_COS, a), da);
    case EX_COS: return ex_mul(pool, ex_neg(pool, ex_unary(pool, EX_SIN, a)), da);
    case EX_TAN: return ex_div(pool, da, square(pool, ex_unary(pool, EX_COS, a)));
    case EX_ASIN:
        return ex_div(pool, da, ex_unary(pool, EX_SQRT, ex_sub(pool, one, square(pool, a))));
    case EX_ACOS:
        return ex_neg(
            pool, ex_div(pool, da, ex_unary(pool, EX_SQRT, ex_sub(pool, one, square(pool, a)))));
    case EX_ATAN: return ex_div(pool, da, ex_add(pool, one, square(pool, a)));
    case EX_SINH: return ex_mul(pool, ex_unary(pool, EX_COSH, a), da);
    case EX_COSH: return ex_mul(pool, ex_unary(pool, EX_SINH, a), da);
    case EX_TANH: return ex_div(pool, da, square(pool, ex_unary(pool, EX_COSH, a)));
    case EX_EXP: return ex_mul(pool, node, da);
    case EX_LOG: return ex_div(pool, da, a);
    case EX_SQRT: return ex_div(pool, da, ex_mul(pool, two, node));
    case EX_ABS: /* sign(a)*a', written a/abs(a): NaN at a = 0, where abs has no derivative */
        return ex_mul(pool, ex_div(pool, a, node), da);
    case EX_ADD: return ex_add(pool, da, db);
    case EX_SUB: return ex_sub(pool, da, db);
    case EX_MUL: return ex_add(pool, ex_mul(pool, da, b), ex_mul(pool, a, db));
    case EX_DIV:
        if (is_zero(pool, db)) return ex_div(pool, da, b);
        if (is_zero(pool, da))
            return ex_neg(pool, ex_div(pool, ex_mul(pool, a, db), square(pool, b)));
        return ex_div(pool, ex_sub(pool, ex_mul(pool, da, b), ex_mul(pool, a, db)),
                      square(pool, b));
    case EX_POW:
        if (is_zero(pool, db)) /* b*a^(b-1)*a' */
            return ex_mul(pool, ex_mul(pool, b, ex_binary(pool, EX_POW, a, ex_sub(pool, b, one))),
                          da);
        /* a^b*(b'*log(a) + b*a'/a); with a' = 0 it reduces to a^b*log(a)*b' by itself */
        return ex_mul(pool, node,
                      ex_add(pool, ex_mul(pool, db, ex_unary(pool, EX_LOG, a)),
                             ex_div(pool, ex_mul(pool, b, da), a)));
    case EX_ATAN2: /* atan2(y, x): (x*y' - y*x')/(x^2 + y^2) */
        return ex_div(pool, ex_sub(pool, ex_mul(pool, b, da), ex_mul(pool, a, db)),
                      ex_add(pool, square(pool, b), square(pool, a)));
    case EX_MIN:
    case EX_MAX: {
        /* No conditionals in the node set, so: min(a,b) = (a+b)/2 - |a-b|/2, whose
         * derivative is (a'+b')/2 - (a'-b')/2 * s with s = (a-b)/|a-b| the sign of a-b
         * (max: + instead of -). At a tie s is 0/0 = NaN, where min/max has no derivative
         * anyway unless a' = b', which is returned exactly. */
        if (da == db) return da;
        ExNode gap = ex_sub(pool, a, b);
        ExNode sign = ex_div(pool, gap, ex_unary(pool, EX_ABS, gap));
        ExNode half_sum = ex_div(pool, ex_add(pool, da, db), two);
        ExNode half_diff = ex_mul(pool, ex_div(pool, ex_sub(pool, da, db), two), sign);
        return data.op == EX_MIN ? ex_sub(pool, half_sum, half_diff)
                                 : ex_add(pool, half_sum, half_diff);
    }
    case EX_NOT:
    case EX_LT:
    case EX_LE:
    case EX_GT:
    case EX_GE:
    case EX_EQ:
    case EX_NE:
    case EX_AND:
    case EX_OR: /* 0 or 1: constant away from the switch, where the solver stops */
        return ex_const(pool, 0);
    case EX_IF: return ex_binary(pool, EX_IF, a, db);
    default: return EX_NONE;
    }
}

ExNode ex_diff(ExPool *pool, ExNode node, int var)
{
    if (!pool || !valid_node(pool, node) || var < 0) return EX_NONE;
    ExNode result;
    if (node_op(pool, node) == EX_CONST) return ex_const(pool, 0);
    if (diff_known(pool, node, var, &result)) return result;
    /* Post-order with an explicit stack: a node is finished once both operands are. */
    int count = 0;
    if (push_node(&pool->stack, &pool->stack_capacity, &count, node) < 0) return EX_NONE;
    while (count > 0) {
        ExNode top = pool->stack[count - 1];
        ExNode da = EX_NONE, db = EX_NONE;
        if (diff_known(pool, top, var, &da)) {
            if (da == EX_NONE) return EX_NONE;
            count--;
            continue;
        }
        const ExNode a = REC(pool, top).a, b = REC(pool, top).b; /* top is no leaf */
        int ready = 1;
        if (!diff_known(pool, a, var, &da)) {
            if (push_node(&pool->stack, &pool->stack_capacity, &count, a) < 0) return EX_NONE;
            ready = 0;
        } else if (da == EX_NONE) {
            return EX_NONE;
        }
        if (b != EX_NONE) {
            if (!diff_known(pool, b, var, &db)) {
                if (push_node(&pool->stack, &pool->stack_capacity, &count, b) < 0) return EX_NONE;
                ready = 0;
            } else if (db == EX_NONE) {
                return EX_NONE;
            }
        }
        if (!ready) continue;
        ExNode d = diff_rule(pool, top, da, db);
        if (d == EX_NONE || map_put(&pool->diff_memo, diff_key(top, var), d) < 0) return EX_NONE;
        count--;
    }
    diff_known(pool, node, var, &result);
    return result;
}

/* ---- Substitution ----------------------------------------------------------------------- */

struct ExSubst {
    ExPool *pool;
    const ExNode *map;
    int n_map;
    NodeMap memo;   /* node -> substituted node, kept across calls */
    int32_t *dense; /* the memo once it is big: dense[node], -1 unknown; replaces memo */
    int dense_capacity;
    ExNode *stack;
    int stack_capacity;
};

ExSubst *ex_subst_new(ExPool *pool, const ExNode *map, int n_map)
{
    if (!pool || n_map < 0 || (n_map > 0 && !map)) return NULL;
    ExSubst *subst = bg_calloc(1, sizeof *subst);
    if (!subst) return NULL;
    subst->pool = pool;
    subst->map = map;
    subst->n_map = n_map;
    return subst;
}

void ex_subst_free(ExSubst *subst)
{
    if (!subst) return;
    map_free(&subst->memo);
    bg_free(subst->dense);
    bg_free(subst->stack);
    bg_free(subst);
}

/* 1 with *out set when the image of node is known without work. *out is EX_NONE for a map
 * entry that is not a node of the pool. */
static int subst_known(const ExSubst *subst, ExNode node, ExNode *out)
{
    const ExNodeData data_copy = unpack(&REC(subst->pool, node)), *data = &data_copy;
    if (data->op == EX_CONST) {
        *out = node;
        return 1;
    }
    if (data->op == EX_VAR) {
        /* Read now, not when the substitution was made: the caller may fill map[] late. */
        ExNode image = data->var < subst->n_map ? subst->map[data->var] : EX_NONE;
        *out = image == EX_NONE ? node : valid_node(subst->pool, image) ? image : EX_NONE;
        return 1;
    }
    if (subst->dense) {
        if (node >= subst->dense_capacity || subst->dense[node] < 0) return 0;
        *out = subst->dense[node];
        return 1;
    }
    int32_t memo;
    if (map_get(&subst->memo, (uint64_t)node, &memo)) {
        *out = memo;
        return 1;
    }
    return 0;
}

/* Grows the dense memo to cover every node of the pool, new entries unknown. */
static int subst_dense_cover(ExSubst *subst)
{
    int old = subst->dense_capacity, need = subst->pool->n_nodes;
    if (need <= old) return 0;
    if (bg_grow(&subst->dense, &subst->dense_capacity, need, sizeof *subst->dense) < 0) return -1;
    memset(subst->dense + old, 0xff, (size_t)(subst->dense_capacity - old) * sizeof *subst->dense);
    return 0;
}

/* Remembers node -> image. A substitution that touches a small part of a big pool (a port law
 * of one element) keeps a hash map, whose cost follows what it touches; once the map holds an
 * eighth of the pool, an array indexed by node is smaller and several times faster, and the
 * memo moves there. 0, or -1 when out of memory. */
static int subst_remember(ExSubst *subst, ExNode node, ExNode image)
{
    if (!subst->dense && subst->memo.count >= 4096 &&
        subst->memo.count * 8 >= (size_t)subst->pool->n_nodes) {
        if (subst_dense_cover(subst) < 0) return -1;
        for (size_t i = 0; i < subst->memo.capacity; i++)
            if (subst->memo.slots[i].key != MAP_EMPTY)
                subst->dense[subst->memo.slots[i].key] = subst->memo.slots[i].value;
        map_free(&subst->memo);
    }
    if (!subst->dense) return map_put(&subst->memo, (uint64_t)node, image);
    if (node >= subst->dense_capacity && subst_dense_cover(subst) < 0) return -1;
    subst->dense[node] = image;
    return 0;
}

ExNode ex_subst_apply(ExSubst *subst, ExNode node)
{
    if (!subst || !valid_node(subst->pool, node)) return EX_NONE;
    ExPool *pool = subst->pool;
    ExNode result;
    if (subst_known(subst, node, &result)) return result;
    int count = 0;
    if (push_node(&subst->stack, &subst->stack_capacity, &count, node) < 0) return EX_NONE;
    while (count > 0) {
        ExNode top = subst->stack[count - 1];
        ExNode image_a = EX_NONE, image_b = EX_NONE;
        if (subst_known(subst, top, &image_a)) {
            if (image_a == EX_NONE) return EX_NONE;
            count--;
            continue;
        }
        const ExNodeData data = unpack(&REC(pool, top));
        int ready = 1;
        if (!subst_known(subst, data.a, &image_a)) {
            if (push_node(&subst->stack, &subst->stack_capacity, &count, data.a) < 0)
                return EX_NONE;
            ready = 0;
        } else if (image_a == EX_NONE) {
            return EX_NONE;
        }
        if (data.b != EX_NONE) {
            if (!subst_known(subst, data.b, &image_b)) {
                if (push_node(&subst->stack, &subst->stack_capacity, &count, data.b) < 0)
                    return EX_NONE;
                ready = 0;
            } else if (image_b == EX_NONE) {
                return EX_NONE;
            }
        }
        if (!ready) continue;
        ExNode image;
        if (image_a == data.a && (data.b == EX_NONE || image_b == data.b))
            image = top; /* untouched: the constructor would return top itself */
        else if (data.b == EX_NONE)
            image = ex_unary(pool, data.op, image_a);
        else
            image = ex_binary(pool, data.op, image_a, image_b);
        if (image == EX_NONE || subst_remember(subst, top, image) < 0) return EX_NONE;
        count--;
    }
    subst_known(subst, node, &result);
    return result;
}

/* ---- Import from another pool ----------------------------------------------------------- */

ExNode ex_import(ExPool *to, ExPool *from, ExNode node, const ExNode *map, int n_map)
{
    if (!to || !from || !valid_node(from, node) || n_map < 0 || (n_map > 0 && !map)) return EX_NONE;
    /* image[id] of every node of from up to node: -2 while only known to be needed, -1 when
     * not needed. Ids are a topological order, so one pass down marks what node needs and
     * one pass up builds it, operands first. */
    const int n = node + 1;
    if (from->stack_capacity < n && bg_grow(&from->stack, &from->stack_capacity, n, sizeof *from->stack) < 0)
        return EX_NONE;
    ExNode *image = from->stack;
    for (int id = 0; id < n; id++) image[id] = EX_NONE;
    image[node] = -2;
    for (int id = node; id >= 0; id--) {
        if (image[id] != -2) continue;
        const ExNodeData data_copy = unpack(&REC(from, id)), *data = &data_copy;
        if (data->a >= 0) image[data->a] = -2;
        if (data->b >= 0) image[data->b] = -2;
    }
    for (int id = 0; id < n; id++) {
        if (image[id] != -2) continue;
        const ExNodeData data = unpack(&REC(from, id));
        ExNode built;
        if (data.op == EX_CONST) built = ex_const(to, data.value);
        else if (data.op == EX_VAR)
            built = data.var < n_map && map[data.var] != EX_NONE ? map[data.var] : ex_var(to, data.var);
        else if (data.b == EX_NONE) built = ex_unary(to, data.op, image[data.a]);
        else built = ex_binary(to, data.op, image[data.a], image[data.b]);
        if (built == EX_NONE || !valid_node(to, built)) return EX_NONE;
        image[id] = built;
    }
    return image[node];
}

/* ---- Variables of an expression ------------------------------------------------------------ */

/* A walk's marks: the small set while it holds under half its slots, then the dense array. */
typedef struct {
    ExPool *pool;
    int n_small, dense;
    uint32_t epoch;
} Seen;

static uint32_t small_slot(const ExPool *pool, ExNode node)
{
    uint32_t at = ((uint32_t)node * 2654435761u) >> 24; /* 8 bits: SMALL_SEEN slots */
    while (pool->small_seen[at] != 0 && pool->small_seen[at] != node + 1)
        at = (at + 1) & (SMALL_SEEN - 1);
    return at;
}

/* Empties the small set slot by slot, in reverse order of insertion: a probe run then never
 * has a hole before an entry still to be found. */
static void seen_clear_small(Seen *seen)
{
    ExPool *pool = seen->pool;
    for (int i = seen->n_small - 1; i >= 0; i--)
        pool->small_seen[small_slot(pool, pool->small_nodes[i])] = 0;
    seen->n_small = 0;
}

/* The dense marks, fresh (a new epoch), holding the nodes of the small set. */
static int go_dense(Seen *seen)
{
    ExPool *pool = seen->pool;
    if (pool->mark_capacity < pool->n_nodes) {
        /* replaced, not grown: marks only matter within a walk, and fresh zero pages cost
         * nothing until a walk marks them */
        int capacity = pool->n_nodes + pool->n_nodes / 8 + 64;
        uint32_t *marks = bg_calloc((size_t)capacity, sizeof *marks);
        if (!marks) return -1;
        bg_free(pool->marks);
        pool->marks = marks;
        pool->mark_capacity = capacity;
        pool->epoch = 0;
    }
    if (++pool->epoch == 0) { /* wrapped: old marks could look current */
        memset(pool->marks, 0, (size_t)pool->mark_capacity * sizeof *pool->marks);
        pool->epoch = 1;
    }
    seen->epoch = pool->epoch;
    for (int i = 0; i < seen->n_small; i++) pool->marks[pool->small_nodes[i]] = seen->epoch;
    seen_clear_small(seen);
    seen->dense = 1;
    return 0;
}

/* 1 if node was seen already, else marks it and returns 0; -1 when out of memory. */
static int seen_before(Seen *seen, ExNode node)
{
    ExPool *pool = seen->pool;
    if (!seen->dense) {
        uint32_t at = small_slot(pool, node);
        if (pool->small_seen[at] == node + 1) return 1;
        if (seen->n_small < SMALL_SEEN / 2) {
            pool->small_seen[at] = node + 1;
            pool->small_nodes[seen->n_small++] = node;
            return 0;
        }
        if (go_dense(seen) < 0) return -1;
    }
    if (pool->marks[node] == seen->epoch) return 1;
    pool->marks[node] = seen->epoch;
    return 0;
}


int ex_visit_vars(ExPool *pool, ExNode node, void (*fn)(void *user, int var), void *user)
{
    if (!pool || !valid_node(pool, node)) return -1;
    if (!fn) return 0;
    Seen seen = {pool, 0, 0, 0};
    /* The callbacks run after the walk, so that fn may itself use the pool. The list of
     * variables is the pool's, taken for the duration of the call so that a callback may
     * call ex_visit_vars again; it is put back afterwards, so a walk allocates nothing. */
    int *vars = pool->visit_vars, n_vars = 0, vars_capacity = pool->visit_capacity, count = 0;
    int status = -1;
    pool->visit_vars = NULL;
    pool->visit_capacity = 0;
    if (push_node(&pool->stack, &pool->stack_capacity, &count, node) < 0) goto done;
    if (seen_before(&seen, node) < 0) goto done;
    while (count > 0) {
        ExNode top = pool->stack[--count];
        const ExNodeData data_copy = unpack(&REC(pool, top)), *data = &data_copy;
        if (data->op == EX_VAR) {
            if (n_vars >= vars_capacity && bg_grow(&vars, &vars_capacity, n_vars + 1, sizeof *vars) < 0)
                goto done;
            vars[n_vars++] = data->var;
            continue;
        }
        const ExNode operands[2] = {data->b, data->a};
        for (int i = 0; i < 2; i++) {
            ExNode operand = operands[i];
            if (operand == EX_NONE) continue;
            int before = seen_before(&seen, operand);
            if (before < 0) goto done;
            if (before) continue;
            if (push_node(&pool->stack, &pool->stack_capacity, &count, operand) < 0) goto done;
        }
    }
    seen_clear_small(&seen);
    for (int i = 0; i < n_vars; i++) fn(user, vars[i]);
    status = 0;
done:
    seen_clear_small(&seen);
    if (pool->visit_capacity < vars_capacity) { /* keep the larger list */
        bg_free(pool->visit_vars);
        pool->visit_vars = vars;
        pool->visit_capacity = vars_capacity;
    } else {
        bg_free(vars);
    }
    return status;
}

/* ---- Gradient (reverse mode) ------------------------------------------------------------- */

static int compare_descending(const void *a, const void *b)
{
    ExNode p = *(const ExNode *)a, q = *(const ExNode *)b;
    return (p < q) - (p > q);
}

/* The index of node in nodes[0 .. n), sorted descending, where it is. */
static int descending_index(const ExNode *nodes, int n, ExNode node)
{
    int lo = 0, hi = n;
    while (lo < hi) {
        int mid = lo + (hi - lo) / 2;
        if (nodes[mid] > node) lo = mid + 1;
        else hi = mid;
    }
    return lo;
}

/* The nodes below node that read a variable, node first, in descending ids: an operand is
 * made before what uses it, so that is an order in which every node comes after all its
 * parents. *nodes (caller frees) and *n. 0, or -1 when out of memory. */
static int nodes_reading_vars(ExPool *pool, ExNode node, ExNode **nodes, int *n)
{
    Seen seen = {pool, 0, 0, 0};
    int capacity = 0, count = 0, status = -1;
    *nodes = NULL;
    if (push_node(nodes, &capacity, &count, node) < 0 || seen_before(&seen, node) < 0) goto done;
    for (int next = 0; next < count; next++) { /* the list is its own queue */
        const NodeRecord *record = &REC(pool, (*nodes)[next]);
        if (rec_op(record) == EX_VAR) continue;
        const ExNode operands[2] = {record->a, record->b};
        for (int i = 0; i < 2; i++) {
            ExNode operand = operands[i];
            if (operand == EX_NONE || !(REC(pool, operand).head & NODE_VAR_MASK)) continue;
            int before = seen_before(&seen, operand);
            if (before < 0) goto done;
            if (!before && push_node(nodes, &capacity, &count, operand) < 0) goto done;
        }
    }
    qsort(*nodes, (size_t)count, sizeof **nodes, compare_descending);
    *n = count;
    status = 0;
done:
    seen_clear_small(&seen);
    return status;
}

int ex_gradient(ExPool *pool, ExNode node, const int *slot_of_var, int n_map, ExNode *gradient)
{
    if (!pool || !valid_node(pool, node)) return -1;
    if (!(REC(pool, node).head & NODE_VAR_MASK)) return 0; /* a constant */
    ExNode *nodes = NULL, *adjoint = NULL;
    int n = 0, status = -1;
    if (nodes_reading_vars(pool, node, &nodes, &n) < 0) goto done;
    adjoint = bg_malloc(((size_t)n + 1) * sizeof *adjoint);
    ExNode zero = ex_const(pool, 0), one = ex_const(pool, 1);
    if (!adjoint || zero == EX_NONE || one == EX_NONE) goto done;
    for (int k = 0; k < n; k++) adjoint[k] = EX_NONE;
    adjoint[0] = one; /* d node / d node */
    for (int k = 0; k < n; k++) {
        ExNode bar = adjoint[k]; /* d node / d nodes[k], complete: every parent came before */
        if (bar == EX_NONE || is_zero(pool, bar)) continue;
        const NodeRecord *record = &REC(pool, nodes[k]);
        if (rec_op(record) == EX_VAR) {
            int var = record->a;
            if (var < n_map && slot_of_var[var] >= 0) gradient[slot_of_var[var]] = bar;
            continue;
        }
        const ExNode a = record->a, b = record->b;
        for (int side = 0; side < 2; side++) {
            ExNode operand = side == 0 ? a : b;
            if (operand == EX_NONE || !(REC(pool, operand).head & NODE_VAR_MASK)) continue;
            /* the partial in this operand slot alone (x*x: one per slot, their sum the whole) */
            ExNode partial = side == 0
                                 ? diff_rule(pool, nodes[k], one, b == EX_NONE ? EX_NONE : zero)
                                 : diff_rule(pool, nodes[k], zero, one);
            if (partial == EX_NONE) goto done;
            if (is_zero(pool, partial)) continue;
            ExNode term = ex_mul(pool, bar, partial);
            int at = descending_index(nodes, n, operand);
            adjoint[at] = adjoint[at] == EX_NONE ? term : ex_add(pool, adjoint[at], term);
            if (adjoint[at] == EX_NONE) goto done;
        }
    }
    status = 0;
done:
    bg_free(nodes);
    bg_free(adjoint);
    return status;
}



/* ---- Replacing nodes ---------------------------------------------------------------------- */

int ex_replace_all(ExPool *pool, ExNode *roots, int n_roots, const ExNode *from, const ExNode *to,
                   int n)
{
    NodeMap memo = {0};
    ExNode *stack = NULL;
    int capacity = 0, status = 0;
    for (int k = 0; k < n && status == 0; k++)
        if (map_put(&memo, (uint64_t)(uint32_t)from[k], to[k]) < 0) status = -1;
    for (int r = 0; r < n_roots && status == 0; r++) {
        if (roots[r] == EX_NONE) continue;
        int count = 0;
        if (push_node(&stack, &capacity, &count, roots[r]) < 0) status = -1;
        /* post-order: a node is rebuilt from its operands' images once both have one */
        while (count > 0 && status == 0) {
            ExNode top = stack[count - 1];
            int32_t image;
            if (map_get(&memo, (uint64_t)(uint32_t)top, &image)) {
                count--;
                continue;
            }
            const ExNodeData data = unpack(&REC(pool, top));
            if (data.op == EX_CONST || data.op == EX_VAR) {
                if (map_put(&memo, (uint64_t)(uint32_t)top, top) < 0) status = -1;
                count--;
                continue;
            }
            int32_t image_a = EX_NONE, image_b = EX_NONE;
            int ready = map_get(&memo, (uint64_t)(uint32_t)data.a, &image_a);
            if (!ready && push_node(&stack, &capacity, &count, data.a) < 0) status = -1;
            if (data.b != EX_NONE && !map_get(&memo, (uint64_t)(uint32_t)data.b, &image_b)) {
                ready = 0;
                if (push_node(&stack, &capacity, &count, data.b) < 0) status = -1;
            }
            if (!ready || status < 0) continue;
            ExNode built = data.b == EX_NONE ? ex_unary(pool, (ExOp)data.op, image_a)
                                             : ex_binary(pool, (ExOp)data.op, image_a, image_b);
            if (built == EX_NONE || map_put(&memo, (uint64_t)(uint32_t)top, built) < 0)
                status = -1;
            count--;
        }
        int32_t image;
        if (status == 0 && map_get(&memo, (uint64_t)(uint32_t)roots[r], &image)) roots[r] = image;
    }
    map_free(&memo);
    bg_free(stack);
    return status;
}
