/* The expression core: parse, store as a shared DAG, simplify, differentiate, substitute,
 * print (text and LaTeX) and evaluate (a flat tape) expressions.
 *
 * An ExPool owns nodes. Nodes are hash-consed: building the same operation on the same
 * operands twice returns the same ExNode, so equal subexpressions are stored once and node
 * identity is structural equality. Constructors simplify the obvious (constant folding when the
 * result is finite, 0+x, x*1, x*0, x^1, --x, ...), so every node in a pool is already simplified.
 *
 * Leaves are constants and variables. A variable is just an int (>= 0); its meaning (time,
 * parameter, state, bond effort, ...) belongs to the caller, who resolves names while parsing
 * and names variables while printing.
 *
 * Failure: constructors return EX_NONE (-1) when out of memory, and any constructor given an
 * EX_NONE operand returns EX_NONE, so a chain of calls needs one check at the end.
 */
#ifndef BG_EXPR_H
#define BG_EXPR_H

#include <stddef.h>
#include <stdint.h>

typedef int32_t ExNode;
#define EX_NONE ((ExNode)-1)

/* Unary functions sit between EX_NEG and EX_ABS; binary ones after. Order matters to ex_op_*.
 * Switched laws: the comparisons and and/or/not give 0 or 1; EX_IF(c, a) is a where c != 0,
 * else 0 (never a*c: a branch not taken may be inf or NaN). if(c, a, b) is built as
 * EX_IF(c, a) + EX_IF(not(c), b) and printed back as if(c, a, b); step, sign, sat, pulse and
 * table are built from these by the parser (ex_parse). */
#define EX_OP_LIST(X)                                                                       \
    X(EX_CONST, "const", 0) X(EX_VAR, "var", 0)                                             \
    X(EX_NEG, "-", 1) X(EX_SIN, "sin", 1) X(EX_COS, "cos", 1) X(EX_TAN, "tan", 1)           \
    X(EX_ASIN, "asin", 1) X(EX_ACOS, "acos", 1) X(EX_ATAN, "atan", 1) X(EX_SINH, "sinh", 1) \
    X(EX_COSH, "cosh", 1) X(EX_TANH, "tanh", 1) X(EX_EXP, "exp", 1) X(EX_LOG, "log", 1)     \
    X(EX_SQRT, "sqrt", 1) X(EX_NOT, "not", 1) X(EX_ABS, "abs", 1)                           \
    X(EX_ADD, "+", 2) X(EX_SUB, "-", 2) X(EX_MUL, "*", 2) X(EX_DIV, "/", 2)                 \
    X(EX_POW, "^", 2) X(EX_ATAN2, "atan2", 2) X(EX_MIN, "min", 2) X(EX_MAX, "max", 2)       \
    X(EX_LT, "<", 2) X(EX_LE, "<=", 2) X(EX_GT, ">", 2) X(EX_GE, ">=", 2) X(EX_EQ, "==", 2) \
    X(EX_NE, "!=", 2) X(EX_AND, "and", 2) X(EX_OR, "or", 2) X(EX_IF, "if", 2)

typedef enum {
#define EX_OP_ENUM(op, text, arity) op,
    EX_OP_LIST(EX_OP_ENUM)
#undef EX_OP_ENUM
        EX_N_OPS
} ExOp;

/* A node as read (ex_node). a, b are operands (EX_NONE when unused); var is set for EX_VAR; value
 * for EX_CONST. */
typedef struct {
    uint8_t op;
    ExNode a, b;
    int32_t var;
    double value;
} ExNodeData;

typedef struct ExPool ExPool;

ExPool *ex_pool_new(void); /* NULL when out of memory */
void ex_pool_free(ExPool *pool);
size_t ex_pool_size(const ExPool *pool); /* number of nodes */
/* Tells the pool that variables 0 .. n_vars-1 will be used: their nodes are then found in an
 * array rather than the hash table (cheaper, and in the order of the caller's numbering), for
 * a pool that will hold most of them. Only speed changes. 0, or -1 when out of memory. */
int ex_pool_index_vars(ExPool *pool, int n_vars);
/* Frees the pool's memos and work buffers (derivatives already taken, visit marks), keeping
 * every node: for after the symbolic work, when only evaluation remains. ex_diff still works
 * afterwards, it just starts from an empty memo. */
void ex_pool_forget(ExPool *pool);
/* Removes every node, keeping the memory for the next ones: for a scratch pool reused many
 * times. Every ExNode of the pool is invalid afterwards. */
void ex_pool_clear(ExPool *pool);
/* The node as data: fills *copy and returns it, or NULL for EX_NONE (the pool stores nodes
 * packed, so there is no record to point into). */
const ExNodeData *ex_node(const ExPool *pool, ExNode node, ExNodeData *copy);
int ex_op_arity(ExOp op);
const char *ex_op_name(ExOp op);

/* ---- Construction (hash-consed, simplifying) ---- */
ExNode ex_const(ExPool *pool, double value);
ExNode ex_var(ExPool *pool, int var);
ExNode ex_unary(ExPool *pool, ExOp op, ExNode a);
ExNode ex_binary(ExPool *pool, ExOp op, ExNode a, ExNode b);
ExNode ex_add(ExPool *pool, ExNode a, ExNode b);
ExNode ex_sub(ExPool *pool, ExNode a, ExNode b);
ExNode ex_mul(ExPool *pool, ExNode a, ExNode b);
ExNode ex_div(ExPool *pool, ExNode a, ExNode b);
ExNode ex_neg(ExPool *pool, ExNode a);
/* if(cond, a, b): EX_IF(cond, a) + EX_IF(not(cond), b). */
ExNode ex_if(ExPool *pool, ExNode cond, ExNode a, ExNode b);
/* Sum of n terms built as a balanced tree, so that a junction with many bonds gives a shallow
 * expression (n == 0 gives the constant 0). */
ExNode ex_sum(ExPool *pool, const ExNode *terms, int n);
/* 1 for the comparisons EX_LT .. EX_NE: the switching surfaces a solver watches. */
static inline int ex_op_is_comparison(int op)
{
    return op >= EX_LT && op <= EX_NE;
}
/* 1 and *value set if node is a constant. */
int ex_is_const(const ExPool *pool, ExNode node, double *value);

/* ---- The lexer (expr_lex.c): what a number and a name look like, for every reader of text ---- */
/* Bit 1 for [A-Za-z_], bit 2 for [0-9]: ids and names of a whole file pass through here. */
extern const unsigned char ex_char_class[256];
static inline int ex_is_name_start(char c)
{
    return ex_char_class[(unsigned char)c] == 1;
}
static inline int ex_is_digit(char c)
{
    return ex_char_class[(unsigned char)c] == 2;
}
static inline int ex_is_name_char(char c)
{
    return ex_char_class[(unsigned char)c] != 0;
}
#define EX_NUMBER_MAX 400 /* longest literal accepted; longer ones are an error, not truncation */
/* Length of the number literal at text (digits [. digits] [e [+-] digits]), 0 if none. */
size_t ex_number_length(const char *text);
/* Length of the name at text: [A-Za-z_][A-Za-z0-9_]*, and the parts of a scoped name of a
 * composed graph joined by dots (board.alpha1); 0 if none. */
size_t ex_name_length(const char *text);
/* 1 if the whole text is a name (scoped: dots allowed between parts), else 0. */
int ex_is_identifier(const char *text, int scoped);
/* 1 for the words a model may not declare as names: t, pi, the functions, pow, effort, flow. */
int ex_is_reserved(const char *name);
/* text[0 .. length) (a literal ex_number_length accepted) as a double, in any C locale. */
double ex_read_number(const char *text, size_t length);
/* The shortest of %.15g, %.16g, %.17g that ex_read_number reads back to the same double. */
void ex_format_number(double value, char *out, size_t size);

/* ---- Parsing ---- */
/* How a name appears in the text: plain `alpha1`, or `effort(b7)` / `flow(b7)`. */
typedef enum { EX_REF_NAME, EX_REF_EFFORT, EX_REF_FLOW } ExRefKind;

/* Returns the variable for a name, or -1 if the name is unknown. `pi` is a constant the parser
 * handles itself and never asks about. */
typedef int (*ExResolveFn)(void *user, const char *name, ExRefKind kind);

typedef struct {
    int column;        /* 1-based column in the text where the problem was found */
    char message[256]; /* e.g. "unknown name 'alpha9'", "function 'sin' takes 1 argument, got 2" */
} ExError;

/* Parses text: numbers (1, 2.5, 1e-3), names, + - * / ^ (right-assoc, binds tighter than
 * unary minus: -x^2 = -(x^2)), unary minus, parentheses, the functions of EX_OP_LIST plus
 * pow(a,b), the constant pi, and effort(NAME) / flow(NAME). Returns the node, or EX_NONE with
 * err filled (err may be NULL).
 * A constant operation that overflows or has no value is an error at its operator
 * ("1e+200*1e+200 overflows", "sqrt(-1) is not a number"); a division by zero (1/0, log(0))
 * is not: it stays as written, for the checks of evaluation. Every node ex_parse returns,
 * ex_print writes as text that ex_parse reads back to the same node: an expression whose
 * printed form would nest deeper than the parser reads (x^-y prints as x^(-y)), or spell out
 * more than 2^20 nodes (sign, sat, pulse and table repeat their argument), is refused. */
ExNode ex_parse(ExPool *pool, const char *text, ExResolveFn resolve, void *user, ExError *err);
/* A constant operation on finite numbers that the pool did not fold because its result would
 * overflow or be NaN, since the last clear (ex_parse clears it and reports its own): its text,
 * "1e+200*1e+200 overflows", into out; 0, or -1 when there was none. */
int ex_refused_fold_text(const ExPool *pool, char *out, size_t size);
void ex_pool_clear_refused_fold(ExPool *pool);
/* The points of a table for table(NAME, x): 0 with *xy (x1 y1 x2 y2 ..., x increasing) and
 * *n_points set, or -1 if there is no table of that name. */
typedef int (*ExTableFn)(void *user, const char *name, const double **xy, int *n_points);
/* ex_parse, also reading the switched-law functions that need the caller: table(NAME, x)
 * (through tables; NULL: no tables). The others (if, step, sign, sat, pulse, comparisons,
 * and, or, not) are read by ex_parse as well:
 *   step(x) = x >= 0, sign(x) = (x > 0) - (x < 0), sat(x, lo, hi) = if(x < lo, lo,
 *   if(x > hi, hi, x)), pulse(t, t0, w) = step(t - t0) - step(t - t0 - w) and a table as
 *   y1 + sum_k (s_k - s_(k-1)) if(x >= x_k, x - x_k, 0), s_k the slope after x_k (0 outside
 *   the table: constant extrapolation), so every switch is a comparison a solver can watch. */
ExNode ex_parse_tables(ExPool *pool, const char *text, ExResolveFn resolve, ExTableFn tables,
                       void *user, ExError *err);

/* ---- Symbolic operations ---- */
/* d(node)/d(var), simplified. Memoized inside the pool. */
ExNode ex_diff(ExPool *pool, ExNode node, int var);
/* The gradient of node in one backward sweep (reverse mode), where ex_diff per variable would
 * walk node once per variable (a sum over a whole model, once per unknown). For every variable
 * v < n_map with slot_of_var[v] >= 0 that node depends on, gradient[slot_of_var[v]] = d node /
 * d v; the other slots are left as they are (the caller's 0). The same function as ex_diff's,
 * built in another order. 0, or -1 when out of memory. */
int ex_gradient(ExPool *pool, ExNode node, const int *slot_of_var, int n_map, ExNode *gradient);
/* Empties the memo of ex_diff, keeping its memory: for a caller that differentiates many
 * unrelated expressions (one per element), so that the memo stays small and in cache. Only
 * speed changes: a derivative taken again is the same node. */
void ex_diff_forget(ExPool *pool);

/* Substitution with a memo shared by all calls of one ExSubst. map[v] (for 0 <= v < n_map) is
 * the replacement of variable v, or EX_NONE to keep it. The map is read when a variable is
 * met, so the caller may fill it between calls as long as no entry already used changes. */
typedef struct ExSubst ExSubst;
ExSubst *ex_subst_new(ExPool *pool, const ExNode *map, int n_map);
ExNode ex_subst_apply(ExSubst *subst, ExNode node);
void ex_subst_free(ExSubst *subst);

/* Builds in pool to the node of pool from, with variable v (0 <= v < n_map) replaced by map[v]
 * unless that is EX_NONE, the way substitution rebuilds it (the same constructors, operands
 * first). Only what node depends on is built. For building an expression in a small scratch
 * pool and keeping only its image. EX_NONE when out of memory. */
ExNode ex_import(ExPool *to, ExPool *from, ExNode node, const ExNode *map, int n_map);

/* Rewrites roots[0 .. n_roots) (EX_NONE entries stay) with node from[k] replaced by to[k]
 * wherever it occurs, rebuilding what uses it with the constructors. One memo for all roots.
 * 0, or -1 when out of memory (roots then partly rewritten). */
int ex_replace_all(ExPool *pool, ExNode *roots, int n_roots, const ExNode *from, const ExNode *to,
                   int n);

/* Calls fn once for every distinct variable that node depends on. Returns 0, or -1 when out
 * of memory. */
int ex_visit_vars(ExPool *pool, ExNode node, void (*fn)(void *user, int var), void *user);

/* 1 if a and b are the same function: a - b expands to 0 as a sum of monomials over the
 * atoms (variables, and nodes other than + - * / and integer powers, by identity), 0 if the
 * expansion does not vanish (they may still be equal through an identity such as
 * sin^2 + cos^2 = 1), -1 when undecided (the expansion too long, or out of memory)
 * (expr_normal.c). */
int ex_same_value(const ExPool *pool, ExNode a, ExNode b);

/* For a reader (expr_simplify.c): common factors of a product or quotient cancelled, like
 * terms of a sum collected, rational coefficients as fractions; products are not distributed
 * over sums. The same function (up to rounding in collected coefficients). EX_NONE only for
 * EX_NONE; on out of memory, node itself. */
ExNode ex_simplify(ExPool *pool, ExNode node);

/* ---- Printing ---- */
/* Returns the name of a variable for printing (never NULL). */
typedef const char *(*ExNameFn)(void *user, int var);
/* Plain text that ex_parse reads back to the same node. Minimal parentheses. Caller frees
 * with bg_free; NULL when out of memory. */
char *ex_print(const ExPool *pool, ExNode node, ExNameFn name, void *user);
/* LaTeX: \frac, \sin, \sqrt{}, names as symbols (alpha1 -> \alpha_{1}, J_t -> J_{t}). A name
 * that starts with '\' or '{' is LaTeX already and is written as it is ("\dot{x}", "{e}_{b3}"). */
char *ex_print_latex(const ExPool *pool, ExNode node, ExNameFn name, void *user);
/* The LaTeX form of a bare name (as ex_print_latex writes variables). Caller frees. */
char *ex_latex_name(const char *name);
/* The same without Greek letters: alpha_1 -> \mathrm{alpha}_{1} (--no-greek). Caller frees. */
char *ex_latex_name_plain(const char *name);
/* The Greek letters a name may spell (alpha, Omega, varphi): the printers' and the drawings'
 * one table. NULL when name[0 .. length) is none of them. latex is the command, or the Latin
 * capital that looks the same where LaTeX has none (Alpha -> A). */
typedef struct {
    const char *name, *utf8, *latex;
} ExGreekLetter;
const ExGreekLetter *ex_greek_letter(const char *name, size_t length);

/* ---- Evaluation ---- */
/* Evaluates node with variable v taking vars[v]. Cost linear in the DAG size (shared nodes are
 * evaluated once). Returns NaN on out-of-memory. */
double ex_eval(const ExPool *pool, ExNode node, const double *vars);

/* A tape: the nodes needed by a set of roots, in dependency order, as flat instructions.
 * Evaluation allocates nothing and never walks the pool. */
typedef struct ExTape ExTape;
ExTape *ex_tape_new(const ExPool *pool, const ExNode *roots, int n_roots);
void ex_tape_free(ExTape *tape);
int ex_tape_n_roots(const ExTape *tape);
int ex_tape_n_scratch(const ExTape *tape); /* doubles of scratch that ex_tape_eval needs */
int ex_tape_n_instructions(const ExTape *tape);
/* The tape's program, for code generators (native.c). Scratch holds [constants | variables |
 * one slot per operation]: scratch[view.n_consts + i] is variable i (var_index[i]; from source
 * var_source[i] once bound, else NULL), each operation writes scratch[dst] = op(scratch[a],
 * scratch[b]) (b == a for a unary one) in order, and root r is scratch[root_slot[r]]. Valid
 * while the tape lives. */
typedef struct {
    int32_t op, dst, a, b;
} ExTapeOp;
typedef struct {
    int n_consts, n_vars, n_ops, n_roots, n_scratch;
    const double *consts;
    const int32_t *var_index;
    const int8_t *var_source;
    const ExTapeOp *ops;
    const int32_t *root_slot;
} ExTapeView;
void ex_tape_view(const ExTape *tape, ExTapeView *view);
/* out[i] = value of roots[i] with variable v = vars[v]. scratch holds ex_tape_n_scratch
 * doubles. */
void ex_tape_eval(const ExTape *tape, const double *vars, double *scratch, double *out);

/* Binding a tape to the solver's own arrays, so that evaluating it is no scatter into an array
 * of every variable and no gather out of it: variable v is read from sources[where(user, v,
 * &index)] at index. where returns the source, or -1 when the variable may not occur (it is
 * asked about the tape's variables only: no array over every variable is needed). Returns 0,
 * or -1 if the tape reads a variable without a source (the tape is unchanged). */
typedef int (*ExWhereFn)(void *user, int var, int32_t *index);
/* 1 if every variable the tape reads has a source. */
int ex_tape_can_bind(const ExTape *tape, ExWhereFn where, void *user);
int ex_tape_bind(ExTape *tape, ExWhereFn where, void *user);
/* A bound tape: out[i] = root i, or minus[i] - root i when minus is not NULL (a residual
 * y' - f written in place). Returns 0 when every output is finite, else 1 + the index of the
 * first that is not (every output is written either way). */
int ex_tape_eval_bound(const ExTape *tape, const double *const *sources, const double *minus,
                       double *scratch, double *out);

/* Reverse mode on a tape: scratch holds every slot's value from an evaluation of the tape
 * (ex_tape_eval or ex_tape_eval_bound into this scratch); adjoint (ex_tape_n_scratch doubles)
 * gets d(sum_r weights[r] root_r)/d slot, so that variable i's partial is adjoint[n_consts + i]
 * (ExTapeView). Where a function has no derivative, abs and min/max take a side rather than
 * NaN. Allocates nothing. */
void ex_tape_gradient(const ExTape *tape, const double *scratch, const double *weights,
                      double *adjoint);

#endif
