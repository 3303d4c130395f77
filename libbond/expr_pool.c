/* The pool of hash-consed nodes and the constructors that simplify as they build: every node
 * of libbond's expressions is made here (see expr_pool.h for the invariants). */
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "expr_pool.h"

/* ---- Operator tables ------------------------------------------------------------------ */

const char *const ex_op_names[EX_N_OPS] = {
#define EX_OP_NAME(op, text, arity) text,
    EX_OP_LIST(EX_OP_NAME)
#undef EX_OP_NAME
};

const int8_t ex_op_arities[EX_N_OPS] = {
#define EX_OP_ARITY(op, text, arity) arity,
    EX_OP_LIST(EX_OP_ARITY)
#undef EX_OP_ARITY
};

const char *const ex_op_call_open[EX_N_OPS] = {
#define EX_OP_CALL(op, text, arity) text "(",
    EX_OP_LIST(EX_OP_CALL)
#undef EX_OP_CALL
};

int ex_op_arity(ExOp op)
{
    return (int)op >= 0 && op < EX_N_OPS ? ex_op_arities[op] : -1;
}

const char *ex_op_name(ExOp op)
{
    return (int)op >= 0 && op < EX_N_OPS ? ex_op_names[op] : "?";
}

double ex_apply_unary(int op, double x)
{
    switch (op) {
    case EX_NEG: return -x;
    case EX_SIN: return sin(x);
    case EX_COS: return cos(x);
    case EX_TAN: return tan(x);
    case EX_ASIN: return asin(x);
    case EX_ACOS: return acos(x);
    case EX_ATAN: return atan(x);
    case EX_SINH: return sinh(x);
    case EX_COSH: return cosh(x);
    case EX_TANH: return tanh(x);
    case EX_EXP: return exp(x);
    case EX_LOG: return log(x);
    case EX_SQRT: return sqrt(x);
    case EX_NOT: return x == 0 ? 1.0 : 0.0;
    case EX_ABS: return fabs(x);
    default: return NAN;
    }
}

double ex_apply_binary(int op, double x, double y)
{
    switch (op) {
    case EX_ADD: return x + y;
    case EX_SUB: return x - y;
    case EX_MUL: return x * y;
    case EX_DIV: return x / y;
    case EX_POW: return pow(x, y);
    case EX_ATAN2: return atan2(x, y);
    case EX_MIN: return fmin(x, y);
    case EX_MAX: return fmax(x, y);
    case EX_LT: return x < y ? 1.0 : 0.0;
    case EX_LE: return x <= y ? 1.0 : 0.0;
    case EX_GT: return x > y ? 1.0 : 0.0;
    case EX_GE: return x >= y ? 1.0 : 0.0;
    case EX_EQ: return x == y ? 1.0 : 0.0;
    case EX_NE: return x != y ? 1.0 : 0.0;
    case EX_AND: return x != 0 && y != 0 ? 1.0 : 0.0;
    case EX_OR: return x != 0 || y != 0 ? 1.0 : 0.0;
    case EX_IF: return x != 0 ? y : 0.0;
    default: return NAN;
    }
}

/* ---- The pool ------------------------------------------------------------------------- */

/* The record's two words for a node (op, a, b, var, value). */
static void pack_operands(ExOp op, ExNode a, ExNode b, int32_t var, uint64_t bits, int32_t *pa,
                          int32_t *pb)
{
    if (op == EX_CONST) {
        *pa = (int32_t)(uint32_t)bits;
        *pb = (int32_t)(uint32_t)(bits >> 32);
    } else if (op == EX_VAR) {
        *pa = var;
        *pb = EX_NONE;
    } else {
        *pa = a;
        *pb = b;
    }
}

static uint64_t double_bits(double value)
{
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    return bits;
}

static uint32_t node_hash(int op, ExNode a, ExNode b, int32_t var, uint64_t value_bits)
{
    uint64_t h = mix64(((uint64_t)(uint32_t)a << 32 | (uint32_t)b) ^ (uint64_t)op << 56);
    h = mix64(h ^ value_bits ^ (uint64_t)(uint32_t)var * 0x9e3779b97f4a7c15ull);
    return (uint32_t)(h ^ h >> 32);
}

static TableSlot *table_alloc(size_t capacity)
{
    TableSlot *table = bg_calloc(capacity, sizeof *table);
    if (table)
        for (size_t i = 0; i < capacity; i++) table[i].id = -1;
    return table;
}

ExPool *ex_pool_new(void)
{
    ExPool *pool = bg_calloc(1, sizeof *pool);
    if (!pool) return NULL;
    pool->table_capacity = 1024;
    for (int k = 0; k < 3; k++) pool->small_const[k] = EX_NONE;
    pool->table = table_alloc(pool->table_capacity);
    if (!pool->table) {
        bg_free(pool);
        return NULL;
    }
    return pool;
}

void ex_pool_free(ExPool *pool)
{
    if (!pool) return;
    for (int c = 0; c < pool->n_chunks; c++) bg_free(pool->chunks[c]);
    bg_free(pool->chunks);
    bg_free(pool->visit_vars);
    bg_free(pool->var_node);
    bg_free(pool->table);
    map_free(&pool->diff_memo);
    bg_free(pool->stack);
    bg_free(pool->marks);
    bg_free(pool);
}

void ex_pool_forget(ExPool *pool)
{
    if (!pool) return;
    map_free(&pool->diff_memo);
    bg_free(pool->marks);
    pool->marks = NULL;
    pool->mark_capacity = 0;
    bg_free(pool->visit_vars);
    pool->visit_vars = NULL;
    pool->visit_capacity = 0;
    bg_free(pool->stack);
    pool->stack = NULL;
    pool->stack_capacity = 0;
}

void ex_pool_clear(ExPool *pool)
{
    if (!pool) return;
    size_t mask = pool->table_capacity - 1;
    if (pool->table_stale) {
        for (size_t i = 0; i < pool->table_capacity; i++) pool->table[i].id = -1;
        pool->table_count = 0;
        pool->table_stale = 0;
    }
    for (ExNode id = 0; id < pool->n_nodes; id++) {
        /* every id in the table leaves its slot */
        const ExNodeData data_copy = unpack(&REC(pool, id)), *data = &data_copy;
        if (data->op == EX_VAR && data->var < pool->var_node_capacity) {
            pool->var_node[data->var] = EX_NONE;
            continue;
        }
        if (pool->table_count == 0) continue;
        if ((data->a >= 0 && REC(pool, data->a).first_parent == id) ||
            (data->b >= 0 && REC(pool, data->b).first_parent == id))
            continue;
        size_t at = node_hash(data->op, data->a, data->b, data->var, double_bits(data->value)) & mask;
        while (pool->table[at].id != id) at = (at + 1) & mask;
        pool->table[at].id = -1;
        pool->table_count--;
    }
    pool->table_var_nodes = 0;
    pool->n_nodes = 0;
    for (int k = 0; k < 3; k++) pool->small_const[k] = EX_NONE;
    map_free(&pool->diff_memo); /* keyed by the ids just given up */
}

void ex_diff_forget(ExPool *pool)
{
    if (!pool || pool->diff_memo.count == 0) return;
    memset(pool->diff_memo.slots, 0xff, pool->diff_memo.capacity * sizeof *pool->diff_memo.slots);
    pool->diff_memo.count = 0;
}

int ex_pool_index_vars(ExPool *pool, int n_vars)
{
    if (!pool || n_vars < 0) return -1;
    int old = pool->var_node_capacity;
    if (n_vars <= old) return 0;
    if (bg_grow(&pool->var_node, &pool->var_node_capacity, n_vars, sizeof *pool->var_node) < 0) return -1;
    for (int v = old; v < pool->var_node_capacity; v++) pool->var_node[v] = EX_NONE;
    if (pool->table_var_nodes == 0) return 0;
    /* The variables already made move to the array. Their table slots stay (linear probing
     * has no cheap removal) and are never read for them again; ex_pool_clear then empties the
     * whole table rather than slot by slot. */
    for (ExNode id = 0; id < pool->n_nodes; id++) {
        const ExNodeData data_copy = unpack(&REC(pool, id)), *data = &data_copy;
        if (data->op == EX_VAR && data->var >= old && data->var < pool->var_node_capacity) {
            pool->var_node[data->var] = id;
            pool->table_var_nodes--;
            pool->table_stale = 1;
        }
    }
    return 0;
}

size_t ex_pool_size(const ExPool *pool)
{
    return pool ? (size_t)pool->n_nodes : 0;
}

const ExNodeData *ex_node(const ExPool *pool, ExNode node, ExNodeData *copy)
{
    if (!pool || !valid_node(pool, node)) return NULL;
    *copy = unpack(&REC(pool, node));
    return copy;
}

/* Doubles the table. The old slots are walked in order, and a slot's hash sends it to the same
 * place or one old capacity further, so both tables are read and written as two sequential
 * streams rather than at random (the table of a 10^6-stage model is far bigger than the cache). */
static int table_grow(ExPool *pool)
{
    size_t capacity = pool->table_capacity * 2;
    TableSlot *table = table_alloc(capacity);
    if (!table) return -1;
    size_t mask = capacity - 1;
    for (size_t i = 0; i < pool->table_capacity; i++) {
        TableSlot slot = pool->table[i];
        if (slot.id < 0) continue;
        size_t at = slot.hash & mask;
        while (table[at].id >= 0) at = (at + 1) & mask;
        table[at] = slot;
    }
    bg_free(pool->table);
    pool->table = table;
    pool->table_capacity = capacity;
    return 0;
}

/* Makes room for record n_nodes. 0, or -1 when out of memory. */
static int node_room(ExPool *pool)
{
    int id = pool->n_nodes, chunk = id >> NODE_CHUNK_BITS;
    if (chunk == 0) {
        if (id < pool->first_capacity) return 0;
        if (pool->n_chunks == 0) {
            if (bg_grow(&pool->chunks, &pool->chunks_capacity, 1, sizeof *pool->chunks) < 0) return -1;
            pool->chunks[0] = NULL;
            pool->n_chunks = 1;
        }
        int capacity = pool->first_capacity ? pool->first_capacity * 2 : 256;
        if (capacity > NODE_CHUNK) capacity = NODE_CHUNK;
        NodeRecord *grown = bg_realloc(pool->chunks[0], (size_t)capacity * sizeof *grown);
        if (!grown) return -1;
        pool->chunks[0] = grown;
        pool->first_capacity = capacity;
        return 0;
    }
    if (chunk < pool->n_chunks) return 0;
    if (bg_grow(&pool->chunks, &pool->chunks_capacity, chunk + 1, sizeof *pool->chunks) < 0) return -1;
    pool->chunks[chunk] = bg_malloc((size_t)NODE_CHUNK * sizeof(NodeRecord));
    if (!pool->chunks[chunk]) return -1;
    pool->n_chunks = chunk + 1;
    return 0;
}

static int node_is(const NodeRecord *record, ExOp op, ExNode a, ExNode b, int32_t var, uint64_t bits)
{
    int32_t pa, pb;
    pack_operands(op, a, b, var, bits, &pa, &pb);
    return rec_op(record) == op && record->a == pa && record->b == pb;
}

/* Returns the node (op, a, b, var, value), storing it if new. Only the constructors call
 * this, as their last step. */
static ExNode intern(ExPool *pool, ExOp op, ExNode a, ExNode b, int32_t var, double value)
{
    uint64_t bits = double_bits(value);
    int in_array = op == EX_VAR && var < pool->var_node_capacity; /* ex_var looked there */
    int search_table = !in_array;
    if (a >= 0) {
        const NodeRecord *ra = &REC(pool, a), *rb = b >= 0 ? &REC(pool, b) : NULL;
        if (ra->first_parent >= 0 && node_is(&REC(pool, ra->first_parent), op, a, b, var, bits))
            return ra->first_parent;
        if (rb && rb->first_parent >= 0 && node_is(&REC(pool, rb->first_parent), op, a, b, var, bits))
            return rb->first_parent;
        search_table = (ra->head & NODE_SHARED) && (!rb || (rb->head & NODE_SHARED));
    }
    uint32_t hash = 0; /* computed only when the table is read or written */
    size_t mask = pool->table_capacity - 1;
    if (search_table) {
        hash = node_hash(op, a, b, var, bits);
        for (size_t at = hash & mask; pool->table[at].id >= 0; at = (at + 1) & mask) {
            if (pool->table[at].hash != hash) continue; /* decided without touching the node */
            int32_t id = pool->table[at].id;
            if (node_is(&REC(pool, id), op, a, b, var, bits)) return id;
        }
    }
    if (pool->n_nodes >= INT32_MAX - 1) return EX_NONE;
    if (node_room(pool) < 0) return EX_NONE;
    /* Records are fetched after node_room, which may move chunk 0. */
    NodeRecord *ra = a >= 0 ? &REC(pool, a) : NULL, *rb = b >= 0 && b != a ? &REC(pool, b) : NULL;
    int in_table = !in_array;
    ExNode id = pool->n_nodes;
    if (ra && ra->first_parent < 0) in_table = 0;
    if (rb && rb->first_parent < 0) in_table = 0;
    if (in_table) {
        if ((pool->table_count + 1) * 4 > pool->table_capacity * 3 && table_grow(pool) < 0)
            return EX_NONE;
        if (!search_table) hash = node_hash(op, a, b, var, bits);
        mask = pool->table_capacity - 1;
        size_t at = hash & mask;
        while (pool->table[at].id >= 0) at = (at + 1) & mask;
        pool->table[at] = (TableSlot){hash, id};
        pool->table_count++;
        if (op == EX_VAR) pool->table_var_nodes++;
    }
    pool->n_nodes++;
    NodeRecord *record = &REC(pool, id);
    pack_operands(op, a, b, var, bits, &record->a, &record->b);
    record->first_parent = EX_NONE;
    record->head = (uint32_t)op | (op == EX_VAR ? VAR_BIT(var) : 0);
    if (ra) {
        record->head |= ra->head & NODE_VAR_MASK;
        if (ra->first_parent < 0) ra->first_parent = id;
        else ra->head |= NODE_SHARED;
    }
    if (rb) {
        record->head |= rb->head & NODE_VAR_MASK;
        if (rb->first_parent < 0) rb->first_parent = id;
        else rb->head |= NODE_SHARED;
    }
    return id;
}

/* ---- Construction ----------------------------------------------------------------------- */

ExNode ex_const(ExPool *pool, double value)
{
    if (!pool) return EX_NONE;
    if (value == 0) value = 0.0; /* -0.0 and 0.0 are one node */
    if (isnan(value)) {
        uint64_t quiet_nan = 0x7ff8000000000000ull; /* one NaN node, whatever the payload */
        memcpy(&value, &quiet_nan, sizeof value);
    }
    if (value == 0 || value == 1 || value == 2) { /* 0.0 only: -0.0 became 0.0 above */
        ExNode *known = &pool->small_const[(int)value];
        if (*known == EX_NONE) *known = intern(pool, EX_CONST, EX_NONE, EX_NONE, -1, value);
        return *known;
    }
    return intern(pool, EX_CONST, EX_NONE, EX_NONE, -1, value);
}

ExNode ex_var(ExPool *pool, int var)
{
    if (!pool || var < 0) return EX_NONE;
    if (var >= pool->var_node_capacity && pool->table_var_nodes == 0 &&
        (size_t)var < 4 * (size_t)pool->n_nodes + 4096) {
        int old = pool->var_node_capacity;
        if (bg_grow(&pool->var_node, &pool->var_node_capacity, var + 1, sizeof *pool->var_node) < 0)
            return EX_NONE;
        for (int v = old; v < pool->var_node_capacity; v++) pool->var_node[v] = EX_NONE;
    }
    if (var >= pool->var_node_capacity) return intern(pool, EX_VAR, EX_NONE, EX_NONE, var, 0.0);
    if (pool->var_node[var] == EX_NONE)
        pool->var_node[var] = intern(pool, EX_VAR, EX_NONE, EX_NONE, var, 0.0);
    return pool->var_node[var];
}

int ex_is_const(const ExPool *pool, ExNode node, double *value)
{
    if (!pool || !valid_node(pool, node) || rec_op(&REC(pool, node)) != EX_CONST) return 0;
    if (value) *value = unpack(&REC(pool, node)).value;
    return 1;
}

/* 1 if the constant operation op(x, y) (y unused for a unary op) may fold to result: only a
 * finite result is folded. One that is not, from finite operands, overflowed (1e200*1e200,
 * exp(710)) or has no value (sqrt(-1), (-8)^0.5): the pool notes it for ex_parse to report.
 * A division by zero (x/0, 0^-1, log(0)) is not noted: it is left as written, for the checks
 * of evaluation to name (a zero capacitance is one). */
static int folds(ExPool *pool, int op, double x, double y, double result)
{
    if (isfinite(result)) return 1;
    int by_zero = (op == EX_DIV && y == 0) || (op == EX_POW && x == 0) || (op == EX_LOG && x == 0);
    if (isfinite(x) && isfinite(y) && !by_zero && !pool->fold_refused) {
        pool->fold_refused = 1;
        pool->refused_fold.op = op;
        pool->refused_fold.x = x;
        pool->refused_fold.y = y;
    }
    return 0;
}

static int operands_valid(const ExPool *pool, ExNode a, ExNode b)
{
    return pool && valid_node(pool, a) && valid_node(pool, b);
}

int ex_is_boolean(const ExPool *pool, ExNode node)
{
    int op = node_op(pool, node);
    return ex_op_is_comparison(op) || op == EX_AND || op == EX_OR || op == EX_NOT;
}

ExNode ex_neg(ExPool *pool, ExNode a)
{
    if (!pool || !valid_node(pool, a)) return EX_NONE;
    double value;
    if (ex_is_const(pool, a, &value)) return ex_const(pool, -value);
    if (is_neg(pool, a)) return first_operand(pool, a);
    return intern(pool, EX_NEG, a, EX_NONE, -1, 0.0);
}

ExNode ex_unary(ExPool *pool, ExOp op, ExNode a)
{
    if (!pool || !valid_node(pool, a) || !is_unary_op(op)) return EX_NONE;
    if (op == EX_NEG) return ex_neg(pool, a);
    /* not(not(c)) = c only for a c that is 0 or 1 already */
    if (op == EX_NOT && node_op(pool, a) == EX_NOT && ex_is_boolean(pool, first_operand(pool, a)))
        return first_operand(pool, a);
    double value;
    if (ex_is_const(pool, a, &value)) {
        double result = ex_apply_unary(op, value);
        if (folds(pool, op, value, 0, result)) return ex_const(pool, result);
    }
    return intern(pool, op, a, EX_NONE, -1, 0.0);
}

/* Rules that hold only for finite x (x*0 = 0, x-x = 0, ...) are applied to variables and
 * compound nodes, as symbolic algebra does, but never to a constant operand: a constant
 * reaching them is inf or NaN, since two finite constants were already folded. */

ExNode ex_add(ExPool *pool, ExNode a, ExNode b)
{
    if (!operands_valid(pool, a, b)) return EX_NONE;
    double va = 0, vb = 0;
    int ca = ex_is_const(pool, a, &va), cb = ex_is_const(pool, b, &vb);
    if (ca && cb && folds(pool, EX_ADD, va, vb, va + vb)) return ex_const(pool, va + vb);
    if (ca && va == 0) return b;
    if (cb && vb == 0) return a;
    if (cb && !ca) return ex_add(pool, b, a); /* 2 + x, not x + 2 */
    /* A negative constant term becomes a subtraction: x - 2, never -2 + x or x + -2. */
    if (ca && va < 0) return ex_sub(pool, b, ex_const(pool, -va));
    if (cb && vb < 0) return ex_sub(pool, a, ex_const(pool, -vb));
    if (is_neg(pool, b)) return ex_sub(pool, a, first_operand(pool, b));
    return intern(pool, EX_ADD, a, b, -1, 0.0);
}

ExNode ex_sub(ExPool *pool, ExNode a, ExNode b)
{
    if (!operands_valid(pool, a, b)) return EX_NONE;
    double va = 0, vb = 0;
    int ca = ex_is_const(pool, a, &va), cb = ex_is_const(pool, b, &vb);
    if (ca && cb && folds(pool, EX_SUB, va, vb, va - vb)) return ex_const(pool, va - vb);
    if (cb && vb == 0) return a;
    if (ca && va == 0) return ex_neg(pool, b);
    if (a == b && !ca) return ex_const(pool, 0);
    if (cb && vb < 0) return ex_add(pool, a, ex_const(pool, -vb));
    if (is_neg(pool, b)) return ex_add(pool, a, first_operand(pool, b));
    return intern(pool, EX_SUB, a, b, -1, 0.0);
}

/* node = k*rest with k a finite constant other than 1: returns 1 and the two parts. */
static int split_factor(const ExPool *pool, ExNode node, double *factor, ExNode *rest)
{
    if (node_op(pool, node) != EX_MUL) return 0;
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    if (!ex_is_const(pool, data->a, factor) || !isfinite(*factor) || *factor == 1) return 0;
    *rest = data->b;
    return 1;
}

/* Products and quotients keep their sign outside: -(a*b), never (-a)*b, a*(-b) or (-2)*b.
 * Besides giving one node per value, this is what lets the printer write -(a*b) as "-a*b":
 * the parser reads that as (-a)*b and these rules turn it back into -(a*b). */
/* 1 if node may read a variable (the record's mask has no false "does not"). */
static int reads_vars(const ExPool *pool, ExNode node)
{
    return (REC(pool, node).head & NODE_VAR_MASK) != 0;
}

ExNode ex_mul(ExPool *pool, ExNode a, ExNode b)
{
    if (!operands_valid(pool, a, b)) return EX_NONE;
    double va = 0, vb = 0;
    int ca = ex_is_const(pool, a, &va), cb = ex_is_const(pool, b, &vb);
    if (ca && cb && folds(pool, EX_MUL, va, vb, va * vb)) return ex_const(pool, va * vb);
    /* 0*x = 0, but not 0*(1/0): an operand that reads no variable and did not fold to a
     * constant is not finite, and 0 times it is NaN, which evaluation must see */
    if ((ca && va == 0 && !cb && reads_vars(pool, b)) || (cb && vb == 0 && !ca && reads_vars(pool, a)))
        return ex_const(pool, 0);
    if (ca && va == 1) return b;
    if (cb && vb == 1) return a;
    if (ca && va == -1) return ex_neg(pool, b);
    if (cb && vb == -1) return ex_neg(pool, a);
    if (cb && !ca) return ex_mul(pool, b, a); /* 2*x, not x*2 */
    int na = is_neg(pool, a), nb = is_neg(pool, b);
    if (na && nb) return ex_mul(pool, first_operand(pool, a), first_operand(pool, b));
    if (na) return ex_neg(pool, ex_mul(pool, first_operand(pool, a), b));
    if (nb) return ex_neg(pool, ex_mul(pool, a, first_operand(pool, b)));
    if (ca && va < 0) return ex_neg(pool, ex_mul(pool, ex_const(pool, -va), b));
    if (cb && vb < 0) return ex_neg(pool, ex_mul(pool, a, ex_const(pool, -vb)));
    double inner;
    ExNode rest;
    /* 2*(3*x) = 6*x, when 2*3 is finite: 1e200*(1e200*x) stays as written, which evaluates
     * to 1e100 at x = 1e-300 where inf*x would give inf. No fold the author wrote overflows,
     * so nothing is noted. */
    if (ca && split_factor(pool, b, &inner, &rest) && isfinite(va * inner))
        return ex_mul(pool, ex_const(pool, va * inner), rest);
    if (!ca && split_factor(pool, a, &inner, &rest)) /* (2*x)*y = 2*(x*y): constants in front */
        return ex_mul(pool, ex_const(pool, inner), ex_mul(pool, rest, b));
    if (!ca && split_factor(pool, b, &inner, &rest)) /* x*(2*y) = 2*(x*y) */
        return ex_mul(pool, ex_const(pool, inner), ex_mul(pool, a, rest));
    if (node_op(pool, b) == EX_DIV) /* a*(x/y) = (a*x)/y: reads a*x/y */
        return ex_div(pool, ex_mul(pool, a, first_operand(pool, b)), REC(pool, b).b);
    return intern(pool, EX_MUL, a, b, -1, 0.0);
}

ExNode ex_div(ExPool *pool, ExNode a, ExNode b)
{
    if (!operands_valid(pool, a, b)) return EX_NONE;
    double va = 0, vb = 0;
    int ca = ex_is_const(pool, a, &va), cb = ex_is_const(pool, b, &vb);
    if (ca && cb && folds(pool, EX_DIV, va, vb, va / vb)) return ex_const(pool, va / vb);
    if (cb && vb == 1) return a;
    if (ca && va == 0 && !cb) return ex_const(pool, 0);
    if (a == b && !ca) return ex_const(pool, 1);
    if (cb && vb == -1) return ex_neg(pool, a);
    int na = is_neg(pool, a), nb = is_neg(pool, b);
    if (na && nb) return ex_div(pool, first_operand(pool, a), first_operand(pool, b));
    if (na) return ex_neg(pool, ex_div(pool, first_operand(pool, a), b));
    if (nb) return ex_neg(pool, ex_div(pool, a, first_operand(pool, b)));
    if (ca && va < 0) return ex_neg(pool, ex_div(pool, ex_const(pool, -va), b));
    if (cb && vb < 0) return ex_neg(pool, ex_div(pool, a, ex_const(pool, -vb)));
    if (node_op(pool, b) == EX_DIV && !ca) /* a/(x/y) = (a*y)/x: x/(1/k) reads x*k */
        return ex_div(pool, ex_mul(pool, a, REC(pool, b).b), first_operand(pool, b));
    /* (k*x)/(k*y) = x/y and (k*x)/k = x: derivatives of energies like q^2/(2*C) produce these.
     * Only an exact ratio of the two factors is taken out, so no value changes by rounding. */
    double ka, kb;
    ExNode rest_a, rest_b;
    if (split_factor(pool, a, &ka, &rest_a) && (split_factor(pool, b, &kb, &rest_b) || cb)) {
        if (cb) {
            kb = vb;
            rest_b = EX_NONE;
        }
        double ratio = ka / kb;
        if (ka == kb) return rest_b == EX_NONE ? rest_a : ex_div(pool, rest_a, rest_b);
        if (isfinite(ratio) && ratio != 0 && ratio * kb == ka && ratio == floor(ratio))
            return ex_mul(pool, ex_const(pool, ratio),
                          rest_b == EX_NONE ? rest_a : ex_div(pool, rest_a, rest_b));
    }
    return intern(pool, EX_DIV, a, b, -1, 0.0);
}

static ExNode ex_pow_node(ExPool *pool, ExNode a, ExNode b)
{
    double va = 0, vb = 0;
    int ca = ex_is_const(pool, a, &va), cb = ex_is_const(pool, b, &vb);
    if (ca && cb && folds(pool, EX_POW, va, vb, pow(va, vb))) return ex_const(pool, pow(va, vb));
    if (cb && vb == 1) return a;
    if (cb && vb == 0) return ex_const(pool, 1); /* C's pow(x, 0) is 1 for every x */
    if (ca && va == 1) return ex_const(pool, 1); /* and pow(1, y) for every y */
    return intern(pool, EX_POW, a, b, -1, 0.0);
}

ExNode ex_binary(ExPool *pool, ExOp op, ExNode a, ExNode b)
{
    if (!operands_valid(pool, a, b)) return EX_NONE;
    switch (op) {
    case EX_ADD: return ex_add(pool, a, b);
    case EX_SUB: return ex_sub(pool, a, b);
    case EX_MUL: return ex_mul(pool, a, b);
    case EX_DIV: return ex_div(pool, a, b);
    case EX_POW: return ex_pow_node(pool, a, b);
    case EX_ATAN2:
    case EX_MIN:
    case EX_MAX: {
        double va, vb;
        if (ex_is_const(pool, a, &va) && ex_is_const(pool, b, &vb)) {
            double result = ex_apply_binary(op, va, vb);
            if (folds(pool, op, va, vb, result)) return ex_const(pool, result);
        }
        if (op != EX_ATAN2 && a == b) return a;
        return intern(pool, op, a, b, -1, 0.0);
    }
    case EX_LT:
    case EX_LE:
    case EX_GT:
    case EX_GE:
    case EX_EQ:
    case EX_NE:
    case EX_AND:
    case EX_OR: {
        double va, vb;
        if (ex_is_const(pool, a, &va) && ex_is_const(pool, b, &vb))
            return ex_const(pool, ex_apply_binary(op, va, vb));
        return intern(pool, op, a, b, -1, 0.0);
    }
    case EX_IF: {
        /* a constant condition picks its branch; a branch of 0 is 0 either way */
        double vc, va;
        if (ex_is_const(pool, a, &vc)) return vc != 0 ? b : ex_const(pool, 0);
        if (ex_is_const(pool, b, &va) && va == 0) return b;
        return intern(pool, op, a, b, -1, 0.0);
    }
    default: return EX_NONE;
    }
}

ExNode ex_if(ExPool *pool, ExNode cond, ExNode a, ExNode b)
{
    ExNode taken = ex_binary(pool, EX_IF, cond, a);
    ExNode other = ex_binary(pool, EX_IF, ex_unary(pool, EX_NOT, cond), b);
    return taken == EX_NONE || other == EX_NONE ? EX_NONE : ex_add(pool, taken, other);
}

/* Recursion depth is log2(n). */
/* Up to SUM_CHAIN terms are added left to right, so a junction's balance reads a - b - c;
 * longer sums split in halves, which keeps the depth logarithmic. */
#define SUM_CHAIN 16

static ExNode sum_range(ExPool *pool, const ExNode *terms, int n)
{
    if (n == 1) return valid_node(pool, terms[0]) ? terms[0] : EX_NONE;
    if (n <= SUM_CHAIN) {
        ExNode sum = terms[0];
        for (int i = 1; i < n; i++) sum = ex_add(pool, sum, terms[i]);
        return sum;
    }
    int half = n / 2;
    ExNode left = sum_range(pool, terms, half);
    if (left == EX_NONE) return EX_NONE;
    return ex_add(pool, left, sum_range(pool, terms + half, n - half));
}

ExNode ex_sum(ExPool *pool, const ExNode *terms, int n)
{
    if (!pool) return EX_NONE;
    if (n <= 0) return ex_const(pool, 0);
    if (!terms) return EX_NONE;
    return sum_range(pool, terms, n);
}

