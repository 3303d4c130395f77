/* What the stages of the expression core share, and nothing else of libbond sees: the node
 * records and the pool that holds them, the operator tables, and the small map the memos and
 * visited sets use. expr.h is the core's face; each expr_*.c file is one stage of it:
 *   expr_pool.c      the pool and the simplifying constructors
 *   expr_lex.c       numbers and names as text, reserved words
 *   expr_parse.c     text -> nodes
 *   expr_symbolic.c  differentiation, substitution, import, variable visits
 *   expr_print.c     nodes -> text and LaTeX; the Greek letters
 *   expr_eval.c      evaluation and tapes
 *
 * Three invariants hold the core together:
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
#ifndef BG_EXPR_POOL_H
#define BG_EXPR_POOL_H

#include <stdint.h>
#include <string.h>

#include "expr.h"
#include "internal.h"

/* ---- Operator tables (expr_pool.c) ---- */

extern const char *const ex_op_names[EX_N_OPS];
extern const int8_t ex_op_arities[EX_N_OPS];
/* "sin(" for the text printer; only meaningful for the function-like operators. */
extern const char *const ex_op_call_open[EX_N_OPS];

static inline int is_unary_op(int op)
{
    return op >= EX_NEG && op <= EX_ABS;
}

/* 1 if node is a comparison, and, or, not: its value is 0 or 1. */
int ex_is_boolean(const ExPool *pool, ExNode node);

/* What ex_parse needs to know of the text ex_print writes for node: the nesting depth the
 * parser reaches reading it (*depth), and how many nodes it spells out (*written: a node the
 * DAG shares is written once per use, so sign(sign(...(x))) doubles at every level). The walk
 * stops once *written passes max_written (then *depth is a lower bound). 0, or -1 when out of
 * memory (expr_print.c). */
int ex_print_measure(const ExPool *pool, ExNode node, int64_t max_written, int *depth,
                     int64_t *written);

/* The arithmetic itself, shared by constant folding and evaluation so that a folded constant
 * is bit-identical to what evaluating the unfolded node would give. */
double ex_apply_unary(int op, double x);
double ex_apply_binary(int op, double x, double y);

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

static inline uint64_t mix64(uint64_t x)
{
    x ^= x >> 30; /* splitmix64 finalizer: node ids are small consecutive integers */
    x *= 0xbf58476d1ce4e5b9ull;
    x ^= x >> 27;
    x *= 0x94d049bb133111ebull;
    x ^= x >> 31;
    return x;
}

static inline MapSlot *map_alloc_slots(size_t capacity)
{
    MapSlot *slots = bg_calloc(capacity, sizeof *slots);
    if (slots) memset(slots, 0xff, capacity * sizeof *slots); /* key = MAP_EMPTY */
    return slots;
}

static inline int map_resize(NodeMap *map, size_t capacity)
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

static inline int map_get(const NodeMap *map, uint64_t key, int32_t *value)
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
static inline int map_put(NodeMap *map, uint64_t key, int32_t value)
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

static inline void map_free(NodeMap *map)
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
    /* Bits 0-5: the op. Bit 6: NODE_SHARED. Bits 7-31: bit 7 + (v % 25) is set for every
     * variable v the node depends on: a false "may depend" is possible, a false "does not
     * depend" is not, so ex_diff can return 0 without walking. */
    uint32_t head;
} NodeRecord; /* 16 bytes: a big model has ~20 nodes per stage, and they are read all over the
               * pool; the hash is not kept, table_grow recomputes it from the record */

#define NODE_OP_MASK ((uint32_t)63)
#define NODE_SHARED ((uint32_t)1 << 6) /* the node is an operand of two nodes or more */
#define NODE_VAR_MASK (~(uint32_t)127)
#define VAR_BIT(var) ((uint32_t)1 << (7 + (uint32_t)(var) % 25))

static inline ExOp rec_op(const NodeRecord *record)
{
    return (ExOp)(record->head & NODE_OP_MASK);
}


/* The node as the rest of the code reads it. */
static inline ExNodeData unpack(const NodeRecord *record)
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
    /* Set when a constant operation on finite constants was not folded because its result
     * would overflow or be NaN (see folds() in expr_pool.c), with the first such operation
     * since fold_refused was last 0. ex_parse clears it and reports one made while it parsed,
     * so that no expression read from text holds an inf its author did not write. */
    int fold_refused;
    struct {
        int op;
        double x, y;
    } refused_fold;
};

/* Node id -> its record: chunk id >> NODE_CHUNK_BITS, slot id & NODE_CHUNK_MASK. */
#define REC(pool, id) ((pool)->chunks[(uint32_t)(id) >> NODE_CHUNK_BITS][(uint32_t)(id) & NODE_CHUNK_MASK])

static inline int valid_node(const ExPool *pool, ExNode node)
{
    return node >= 0 && node < pool->n_nodes;
}

static inline int node_op(const ExPool *pool, ExNode node)
{
    return rec_op(&REC(pool, node));
}

static inline int is_neg(const ExPool *pool, ExNode node)
{
    return node_op(pool, node) == EX_NEG;
}

static inline ExNode first_operand(const ExPool *pool, ExNode node)
{
    return REC(pool, node).a; /* an operator's: never a leaf */
}

#endif
