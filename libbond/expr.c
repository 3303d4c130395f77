/* The expression core: a pool of hash-consed, already-simplified nodes, and everything the
 * rest of libbond does with expressions -- parse, differentiate, substitute, print (text and
 * LaTeX), evaluate (directly or through a flat tape).
 *
 * Three invariants hold the module together:
 *  - Operands are always built before the node that uses them, so node ids are a topological
 *    order and a node's id is larger than its operands'.
 *  - A node is only ever stored at the end of its own constructor, after every rewrite rule
 *    of that constructor has declined. Calling the constructor again on a stored node's
 *    operands therefore returns that node, which is what makes print -> parse round trips
 *    exact (the printer only has to reproduce the operator tree).
 *  - Nothing walks an expression by recursion on its depth: a parsed `a+b+c+...` is a
 *    left-deep chain as long as the text, so differentiation, substitution, printing and
 *    evaluation use explicit stacks. Only ex_sum recurses, on log2(n).
 */
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "expr.h"
#include "internal.h"

/* ---- Operator tables ------------------------------------------------------------------ */

static const char *const op_names[EX_N_OPS] = {
#define EX_OP_NAME(op, text, arity) text,
    EX_OP_LIST(EX_OP_NAME)
#undef EX_OP_NAME
};

static const int8_t op_arities[EX_N_OPS] = {
#define EX_OP_ARITY(op, text, arity) arity,
    EX_OP_LIST(EX_OP_ARITY)
#undef EX_OP_ARITY
};

/* "sin(" for the text printer; only meaningful for the function-like operators. */
static const char *const op_call_open[EX_N_OPS] = {
#define EX_OP_CALL(op, text, arity) text "(",
    EX_OP_LIST(EX_OP_CALL)
#undef EX_OP_CALL
};

int ex_op_arity(ExOp op)
{
    return (int)op >= 0 && op < EX_N_OPS ? op_arities[op] : -1;
}

const char *ex_op_name(ExOp op)
{
    return (int)op >= 0 && op < EX_N_OPS ? op_names[op] : "?";
}

static int is_unary_op(int op)
{
    return op >= EX_NEG && op <= EX_ABS;
}

/* The arithmetic itself, shared by constant folding and ex_eval so that a folded constant is
 * bit-identical to what evaluating the unfolded node would give. */
static double apply_unary(int op, double x)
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
    case EX_ABS: return fabs(x);
    default: return NAN;
    }
}

static double apply_binary(int op, double x, double y)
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
    default: return NAN;
    }
}

/* ---- A small open-addressing map: 64-bit key -> int32 (memos, visited sets) ---------------- */

#define MAP_EMPTY UINT64_MAX

typedef struct {
    uint64_t key;
    int32_t value;
} MapSlot;

typedef struct {
    MapSlot *slots;  /* capacity slots, key MAP_EMPTY when free */
    size_t capacity; /* power of two, or 0 before the first put */
    size_t count;
} NodeMap;

static uint64_t mix64(uint64_t x)
{
    x ^= x >> 30; /* splitmix64 finalizer: node ids are small consecutive integers */
    x *= 0xbf58476d1ce4e5b9ull;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebull;
    x ^= x >> 31;
    return x;
}

static MapSlot *map_alloc_slots(size_t capacity)
{
    MapSlot *slots = bg_calloc(capacity, sizeof *slots);
    if (slots) memset(slots, 0xff, capacity * sizeof *slots); /* key = MAP_EMPTY */
    return slots;
}

static int map_resize(NodeMap *map, size_t capacity)
{
    MapSlot *slots = map_alloc_slots(capacity);
    if (!slots) return -1;
    size_t mask = capacity - 1;
    for (size_t i = 0; i < map->capacity; i++) {
        if (map->slots[i].key == MAP_EMPTY) continue;
        size_t at = (size_t)mix64(map->slots[i].key) & mask;
        while (slots[at].key != MAP_EMPTY) at = (at + 1) & mask;
        slots[at] = map->slots[i];
    }
    bg_free(map->slots);
    map->slots = slots;
    map->capacity = capacity;
    return 0;
}

static int map_get(const NodeMap *map, uint64_t key, int32_t *value)
{
    if (!map->capacity) return 0;
    size_t mask = map->capacity - 1;
    for (size_t at = (size_t)mix64(key) & mask;; at = (at + 1) & mask) {
        const MapSlot *slot = &map->slots[at];
        if (slot->key == key) {
            *value = slot->value;
            return 1;
        }
        if (slot->key == MAP_EMPTY) return 0;
    }
}

/* Inserts or overwrites. 0, or -1 when out of memory (the map is unchanged then). */
static int map_put(NodeMap *map, uint64_t key, int32_t value)
{
    if ((map->count + 1) * 2 > map->capacity) {
        size_t capacity = map->capacity ? map->capacity * 2 : 64;
        if (capacity < map->capacity || map_resize(map, capacity) < 0) return -1;
    }
    size_t mask = map->capacity - 1;
    size_t at = (size_t)mix64(key) & mask;
    while (map->slots[at].key != MAP_EMPTY && map->slots[at].key != key) at = (at + 1) & mask;
    if (map->slots[at].key == MAP_EMPTY) map->count++;
    map->slots[at].key = key;
    map->slots[at].value = value;
    return 0;
}

static void map_free(NodeMap *map)
{
    bg_free(map->slots);
    memset(map, 0, sizeof *map);
}

/* ---- The pool ------------------------------------------------------------------------- */

/* Where a node is found again. Most nodes of a model have a single parent, so a node is not
 * put in the hash table when it is the first parent of one of its operands: it is found
 * through that operand's first_parent, a record that hash-consing has just read anyway and
 * that is near in memory, where a table slot is one cache and TLB miss per lookup in a big
 * pool. The table keeps the leaves and the nodes all of whose operands already had a parent.
 * So a node (op, a, b) that is not first_parent of a or b exists only if a and b both have two
 * parents or more (NODE_SHARED): otherwise it is certainly new, and the table is not read. */
typedef struct {
    /* Operands, EX_NONE when unused. A leaf keeps its payload here instead: EX_VAR the
     * variable in a, EX_CONST the 64 bits of its value in a (low half) and b (high half). */
    int32_t a, b;
    ExNode first_parent; /* the first node made with this one as an operand, or EX_NONE */
    /* Bits 0-4: the op. Bit 5: NODE_SHARED. Bits 6-31: bit 6 + (v % 26) is set for every
     * variable v the node depends on: a false "may depend" is possible, a false "does not
     * depend" is not, so ex_diff can return 0 without walking. */
    uint32_t head;
} NodeRecord; /* 16 bytes: a big model has ~20 nodes per stage, and they are read all over the
               * pool; the hash is not kept, table_grow recomputes it from the record */

#define NODE_OP_MASK ((uint32_t)31)
#define NODE_SHARED ((uint32_t)1 << 5) /* the node is an operand of two nodes or more */
#define NODE_VAR_MASK (~(uint32_t)63)
#define VAR_BIT(var) ((uint32_t)1 << (6 + (uint32_t)(var) % 26))

static ExOp rec_op(const NodeRecord *record)
{
    return (ExOp)(record->head & NODE_OP_MASK);
}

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

/* The node as the rest of the code reads it. */
static ExNodeData unpack(const NodeRecord *record)
{
    ExNodeData data = {(uint8_t)rec_op(record), EX_NONE, EX_NONE, -1, 0.0};
    if (data.op == EX_CONST) {
        uint64_t bits = (uint64_t)(uint32_t)record->a | (uint64_t)(uint32_t)record->b << 32;
        memcpy(&data.value, &bits, sizeof bits);
    } else if (data.op == EX_VAR) {
        data.var = record->a;
    } else {
        data.a = record->a;
        data.b = record->b;
    }
    return data;
}

/* Nodes live in chunks of 2^18 that never move once full, so growing the pool copies nothing
 * (a 10^6-stage model has ~10^7 nodes) and a record's address stays valid. Chunk 0 starts
 * small and grows by doubling, so that a small pool stays small. A full chunk is 4 MiB, big
 * enough for the allocator's huge-page advice: hash-consing reads nodes all over the pool,
 * and with 4 KiB pages nearly every such read was a TLB miss as well as a cache miss. */
#define NODE_CHUNK_BITS 18
#define NODE_CHUNK ((int)1 << NODE_CHUNK_BITS)
#define NODE_CHUNK_MASK ((uint32_t)NODE_CHUNK - 1)

/* A slot of the hash table keeps the hash beside the id, so that a probe past a different node
 * is decided without fetching that node (the table is hot, the nodes are not). */
typedef struct {
    uint32_t hash;
    int32_t id;
} TableSlot;

#define SMALL_SEEN 256 /* slots of ex_visit_vars' small set: a power of two */

struct ExPool {
    NodeRecord **chunks;
    int n_chunks, chunks_capacity;
    int n_nodes, first_capacity; /* first_capacity: records in chunks[0] */
    TableSlot *table;      /* node ids by hash, id -1 when free; at most 3/4 full: a probe
                            * reads the stored hash, so a longer run costs only the next
                            * slots of the same cache line or two */
    size_t table_capacity; /* power of two */
    size_t table_count;    /* nodes in the table */
    NodeMap diff_memo;     /* (node << 32 | var) -> d node / d var */
    ExNode *stack;         /* work stack of ex_diff and ex_visit_vars (never both at once) */
    int stack_capacity;
    /* ex_visit_vars marks the nodes a walk has seen in a small hash set first (the walk of a
     * rate or a definition sees tens of nodes: an array over a 10^7-node pool for it was a
     * stage's largest block); a walk that outgrows it moves to marks[node] == epoch. */
    int32_t small_seen[SMALL_SEEN];  /* node + 1, or 0 for a free slot */
    int32_t small_nodes[SMALL_SEEN / 2]; /* the nodes in it, to clear it after the walk */
    uint32_t *marks;
    int mark_capacity;
    uint32_t epoch;
    int *visit_vars; /* ex_visit_vars: the variables found, kept between calls */
    int visit_capacity;
    /* The constants 0, 1 and 2, EX_NONE until made: derivatives ask for them at nearly every
     * node (half of all lookups in building a big model's equations), so they skip the table. */
    ExNode small_const[3];
    /* var_node[v] is the node of variable v, or EX_NONE, for every v < var_node_capacity: those
     * are not in the table, so a variable is found, or known to be new, in one read of an
     * array walked in the order the caller numbered its variables. Larger variables are in the
     * table (table_var_nodes of them); the array grows only while there are none there, and
     * only to variables that the pool's size makes likely (a scratch pool holding a few nodes
     * of a big model's variables stays small). */
    ExNode *var_node;
    int var_node_capacity;
    size_t table_var_nodes;
    int table_stale; /* ex_pool_index_vars left var nodes in the table that the array now has */
};

/* Node id -> its record: chunk id >> NODE_CHUNK_BITS, slot id & NODE_CHUNK_MASK. */
#define REC(pool, id) ((pool)->chunks[(uint32_t)(id) >> NODE_CHUNK_BITS][(uint32_t)(id) & NODE_CHUNK_MASK])

static int valid_node(const ExPool *pool, ExNode node)
{
    return node >= 0 && node < pool->n_nodes;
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

static int node_op(const ExPool *pool, ExNode node)
{
    return rec_op(&REC(pool, node));
}

static int is_neg(const ExPool *pool, ExNode node)
{
    return node_op(pool, node) == EX_NEG;
}

static ExNode first_operand(const ExPool *pool, ExNode node)
{
    return REC(pool, node).a; /* an operator's: never a leaf */
}

static int operands_valid(const ExPool *pool, ExNode a, ExNode b)
{
    return pool && valid_node(pool, a) && valid_node(pool, b);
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
    double value;
    if (ex_is_const(pool, a, &value)) {
        double result = apply_unary(op, value);
        if (isfinite(result)) return ex_const(pool, result);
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
    if (ca && cb && isfinite(va + vb)) return ex_const(pool, va + vb);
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
    if (ca && cb && isfinite(va - vb)) return ex_const(pool, va - vb);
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
ExNode ex_mul(ExPool *pool, ExNode a, ExNode b)
{
    if (!operands_valid(pool, a, b)) return EX_NONE;
    double va = 0, vb = 0;
    int ca = ex_is_const(pool, a, &va), cb = ex_is_const(pool, b, &vb);
    if (ca && cb && isfinite(va * vb)) return ex_const(pool, va * vb);
    if ((ca && va == 0 && !cb) || (cb && vb == 0 && !ca)) return ex_const(pool, 0);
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
    /* 2*(3*x) = 6*x. Folded even when the product overflows (to inf): otherwise chains of
     * constant factors would build up and the rewrites below would recurse along them. */
    if (ca && split_factor(pool, b, &inner, &rest) && !isnan(va * inner))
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
    if (ca && cb && isfinite(va / vb)) return ex_const(pool, va / vb);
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
    if (ca && cb && isfinite(pow(va, vb))) return ex_const(pool, pow(va, vb));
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
            double result = apply_binary(op, va, vb);
            if (isfinite(result)) return ex_const(pool, result);
        }
        if (op != EX_ATAN2 && a == b) return a;
        return intern(pool, op, a, b, -1, 0.0);
    }
    default: return EX_NONE;
    }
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

/* ---- Numbers as text ---------------------------------------------------------------------- */

/* strtod and printf follow the C locale's decimal point, which a host program may have set
 * to ','. Expressions always use '.', so numbers are converted through the locale's mark. */
static const char *locale_point(void)
{
    const char *point = localeconv()->decimal_point;
    return point && *point ? point : ".";
}

#define NUMBER_MAX 400 /* longest literal accepted; longer ones are an error, not truncation */

/* Converts text[0..length) (digits, '.', exponent; already validated) to a double. */
static double read_number(const char *text, size_t length)
{
    char buf[NUMBER_MAX + 16];
    const char *point = locale_point();
    size_t point_length = strlen(point), used = 0;
    if (point_length > 8) point_length = 8, point = ".";
    for (size_t i = 0; i < length && used + point_length < sizeof buf - 1; i++) {
        if (text[i] == '.') {
            memcpy(buf + used, point, point_length);
            used += point_length;
        } else {
            buf[used++] = text[i];
        }
    }
    buf[used] = '\0';
    return strtod(buf, NULL);
}

/* The shortest of %.15g, %.16g, %.17g that reads back to the same double. */
static void format_number(double value, char *out, size_t size)
{
    if (isnan(value)) {
        snprintf(out, size, "nan");
        return;
    }
    if (isinf(value)) {
        snprintf(out, size, value > 0 ? "inf" : "-inf");
        return;
    }
    const char *point = locale_point();
    size_t point_length = strlen(point);
    for (int digits = 15; digits <= 17; digits++) {
        snprintf(out, size, "%.*g", digits, value);
        char *mark = strstr(out, point);
        if (mark && strcmp(point, ".") != 0) {
            *mark = '.';
            memmove(mark + 1, mark + point_length, strlen(mark + point_length) + 1);
        }
        if (read_number(out, strlen(out)) == value) return;
    }
}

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

static int is_digit(char c)
{
    return c >= '0' && c <= '9';
}

static int is_name_start(char c)
{
    return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || c == '_';
}

static int is_name_char(char c)
{
    return is_name_start(c) || is_digit(c);
}

static void skip_space(Parser *parser)
{
    for (char c; (c = parser->text[parser->pos]) == ' ' || c == '\t' || c == '\n' || c == '\r';)
        parser->pos++;
}

/* Length of the number literal at text (digits [. digits] [e [+-] digits]), 0 if none. */
static size_t number_length(const char *text)
{
    size_t i = 0, digits = 0;
    while (is_digit(text[i])) i++, digits++;
    if (text[i] == '.') {
        i++;
        while (is_digit(text[i])) i++, digits++;
    }
    if (!digits) return 0;
    if (text[i] == 'e' || text[i] == 'E') {
        size_t j = i + 1;
        if (text[j] == '+' || text[j] == '-') j++;
        if (is_digit(text[j])) {
            while (is_digit(text[j])) j++;
            i = j;
        }
    }
    return i;
}

/* A name, or a scoped name of a composed graph: board.alpha1, ctl.xt (parts joined by dots). */
static size_t name_length(const char *text)
{
    size_t i = 0;
    if (!is_name_start(text[0])) return 0;
    for (;;) {
        while (is_name_char(text[i])) i++;
        if (text[i] != '.' || !is_name_start(text[i + 1])) return i;
        i++;
    }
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
    } else if ((length = number_length(at)) > 0) {
        parse_fail(parser, pos, "unexpected number '%.*s%s'", quote_length(length), at,
                   quote_ellipsis(length));
    } else if ((length = name_length(at)) > 0) {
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
        if (strlen(op_names[op]) == length && memcmp(op_names[op], name, length) == 0) return op;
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
    size_t start = parser->pos, length = name_length(parser->text + start);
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
    int arity = op_arities[op];
    if (n_args != arity) {
        parse_fail(parser, start, "function '%s' takes %d argument%s, got %d", op_names[op], arity,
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
    if ((length = number_length(at)) > 0) {
        if (length > NUMBER_MAX) {
            parse_fail(parser, start, "number too long");
            return EX_NONE;
        }
        double value = read_number(at, length);
        if (!isfinite(value)) {
            parse_fail(parser, start, "number out of range '%.*s%s'", quote_length(length), at,
                       quote_ellipsis(length));
            return EX_NONE;
        }
        parser->pos += length;
        return parse_built(parser, ex_const(parser->pool, value));
    }
    if ((length = name_length(at)) > 0) {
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
    ExNode node = parse_expr(&parser);
    if (parser.failed) return EX_NONE;
    skip_space(&parser);
    if (parser.text[parser.pos]) {
        fail_unexpected(&parser, parser.pos);
        return EX_NONE;
    }
    return node;
}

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
        int arity = op_arities[data->op];
        if (arity == 0) {
            if (frame->paren) bg_buf_append(&buf, style->paren_open);
            style->leaf(pool, frame->node, name, user, &buf);
            if (frame->paren) bg_buf_append(&buf, style->paren_close);
            count--;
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
enum { PREC_SUM = 1, PREC_PRODUCT, PREC_NEG, PREC_POWER, PREC_ATOM };

static int text_prec(const ExPool *pool, ExNode node)
{
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    switch (data->op) {
    case EX_CONST: return signbit(data->value) && !isnan(data->value) ? PREC_NEG : PREC_ATOM;
    case EX_NEG: return PREC_NEG;
    case EX_ADD:
    case EX_SUB: return PREC_SUM;
    case EX_MUL:
    case EX_DIV: return PREC_PRODUCT;
    case EX_POW: return PREC_POWER;
    default: return PREC_ATOM;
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
        layout->paren_a = prec_a == PREC_SUM || prec_a == PREC_NEG || starts_with_zero(pool, data->a);
        break;
    case EX_ADD:
    case EX_SUB:
        layout->middle = op == EX_ADD ? " + " : " - ";
        layout->paren_b = prec_b <= PREC_SUM || prec_b == PREC_NEG;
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
        layout->open = op_call_open[op];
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
        format_number(data->value, number, sizeof number);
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
    static const PrintStyle style = {text_layout, text_leaf, "(", ")"};
    return print_with(pool, node, &style, name, user);
}

/* ---- LaTeX ---------------------------------------------------------------------------------- */

/* LaTeX is for reading, not for parsing back: parentheses follow mathematics (a + (b + c)
 * prints as a + b + c), fractions and exponents are boxes that need none. */
enum { LK_SUM, LK_PRODUCT, LK_FRAC, LK_NEG, LK_POWER, LK_ATOM };

static int latex_kind(const ExPool *pool, ExNode node)
{
    const ExNodeData data_copy = unpack(&REC(pool, node)), *data = &data_copy;
    switch (data->op) {
    case EX_CONST: {
        if (isnan(data->value)) return LK_ATOM;
        if (signbit(data->value)) return LK_NEG;
        char number[64];
        format_number(data->value, number, sizeof number);
        return strchr(number, 'e') ? LK_PRODUCT : LK_ATOM; /* 1.5 \cdot 10^{-7} */
    }
    case EX_NEG: return LK_NEG;
    case EX_ADD:
    case EX_SUB: return LK_SUM;
    case EX_MUL: return LK_PRODUCT;
    case EX_DIV: return LK_FRAC;
    case EX_POW:
    case EX_EXP: return LK_POWER; /* e^{x} */
    default: return LK_ATOM;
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
        layout->paren_a = kind_a == LK_SUM || kind_a == LK_NEG;
        break;
    case EX_ADD:
        layout->middle = " + ";
        layout->paren_b = kind_b == LK_NEG;
        break;
    case EX_SUB:
        layout->middle = " - ";
        layout->paren_b = kind_b == LK_SUM || kind_b == LK_NEG;
        break;
    case EX_MUL:
        layout->paren_a = kind_a == LK_SUM;
        layout->paren_b = kind_b == LK_SUM || kind_b == LK_NEG;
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
    format_number(value, number, sizeof number);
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
    static const PrintStyle style = {latex_layout, latex_leaf, "\\left(", "\\right)"};
    return print_with(pool, node, &style, name, user);
}

static const struct {
    const char *name, *latex;
} greek_letters[] = {
    {"alpha", "\\alpha"},
    {"beta", "\\beta"},
    {"gamma", "\\gamma"},
    {"delta", "\\delta"},
    {"epsilon", "\\epsilon"},
    {"zeta", "\\zeta"},
    {"eta", "\\eta"},
    {"theta", "\\theta"},
    {"iota", "\\iota"},
    {"kappa", "\\kappa"},
    {"lambda", "\\lambda"},
    {"mu", "\\mu"},
    {"nu", "\\nu"},
    {"xi", "\\xi"},
    {"omicron", "o"},
    {"pi", "\\pi"},
    {"rho", "\\rho"},
    {"sigma", "\\sigma"},
    {"tau", "\\tau"},
    {"upsilon", "\\upsilon"},
    {"phi", "\\phi"},
    {"chi", "\\chi"},
    {"psi", "\\psi"},
    {"omega", "\\omega"},
    {"varepsilon", "\\varepsilon"},
    {"vartheta", "\\vartheta"},
    {"varpi", "\\varpi"},
    {"varrho", "\\varrho"},
    {"varsigma", "\\varsigma"},
    {"varphi", "\\varphi"},
    /* Capitals without a command of their own look like Latin letters. */
    {"Alpha", "A"},
    {"Beta", "B"},
    {"Gamma", "\\Gamma"},
    {"Delta", "\\Delta"},
    {"Epsilon", "E"},
    {"Zeta", "Z"},
    {"Eta", "H"},
    {"Theta", "\\Theta"},
    {"Iota", "I"},
    {"Kappa", "K"},
    {"Lambda", "\\Lambda"},
    {"Mu", "M"},
    {"Nu", "N"},
    {"Xi", "\\Xi"},
    {"Omicron", "O"},
    {"Pi", "\\Pi"},
    {"Rho", "P"},
    {"Sigma", "\\Sigma"},
    {"Tau", "T"},
    {"Upsilon", "\\Upsilon"},
    {"Phi", "\\Phi"},
    {"Chi", "X"},
    {"Psi", "\\Psi"},
    {"Omega", "\\Omega"},
};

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
static void latex_name_piece(BgBuf *buf, const char *piece, size_t length)
{
    for (size_t i = 0; i < sizeof greek_letters / sizeof greek_letters[0]; i++) {
        if (strlen(greek_letters[i].name) == length &&
            memcmp(greek_letters[i].name, piece, length) == 0) {
            bg_buf_append(buf, greek_letters[i].latex);
            return;
        }
    }
    int all_digits = 1;
    for (size_t i = 0; i < length; i++) all_digits &= is_digit(piece[i]);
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
char *ex_latex_name(const char *name)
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
    while (letters > 0 && is_digit(name[letters - 1])) letters--;
    if (letters == 0) letters = base_length; /* all digits: nothing to subscript */
    latex_name_piece(&buf, name, letters);
    int n_subs = 0;
    if (letters < base_length) {
        bg_buf_append(&buf, "_{");
        latex_name_piece(&buf, name + letters, base_length - letters);
        n_subs++;
    }
    for (const char *piece = underscore; piece && *piece;) {
        piece++; /* past '_' */
        const char *end = strchr(piece, '_');
        size_t piece_length = end ? (size_t)(end - piece) : strlen(piece);
        if (piece_length > 0) {
            bg_buf_append(&buf, n_subs ? "," : "_{");
            latex_name_piece(&buf, piece, piece_length);
            n_subs++;
        }
        piece = end;
    }
    if (n_subs) bg_buf_append(&buf, "}");
    return bg_buf_take(&buf);
}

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
            values[i] = apply_unary(data->op, values[position_of(&reach, data->a)]);
        else
            values[i] = apply_binary(data->op, values[position_of(&reach, data->a)],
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
        default: r = NAN; break;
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
