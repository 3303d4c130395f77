/* Internal structures shared by the stages of libbond. Not installed.
 *
 * Stage by stage: load.c fills a BgGraph; causality.c writes strokes into it; equations.c
 * builds a BgSystem (sorted assignments, state rates) in the graph's expression pool;
 * compile.c turns a system plus numbers into a read-only BgModel (tapes); solve.c runs IDA on
 * a model. Each stage only reads the structures of the stages before it.
 */
#ifndef BG_INTERNAL_H
#define BG_INTERNAL_H

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "bond.h"
#include "expr.h"

#if defined(__GNUC__)
#define BG_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define BG_PRINTF(f, a)
#endif

/* ---- Allocation (alloc.c): everything goes through the hook of bg_set_allocator ---- */
void *bg_malloc(size_t size);
void *bg_calloc(size_t count, size_t size); /* zeroed; checks count*size overflow */
void *bg_realloc(void *ptr, size_t size);
/* Grows *array (of elem_size items, *capacity of them) to hold at least need; 0 or -1. */
int bg_grow(void *array_ptr, int *capacity, int need, size_t elem_size);
char *bg_strdup(const char *text);
/* strcmp(a, b) == 0, for the loader's hot loops: most candidates differ in the first byte. */
static inline int bg_same(const char *a, const char *b)
{
    return a[0] == b[0] && strcmp(a, b) == 0;
}
char *bg_strprintf(const char *fmt, ...) BG_PRINTF(1, 2);
/* A value for a message: "%g", but "NaN" for every NaN (printf writes "-nan" or "nan"). */
typedef struct {
    char text[32];
} BgValueText;
BgValueText bg_value_text(double value);

/* A growing string. On out-of-memory it sets failed and further appends do nothing. */
typedef struct {
    char *text;
    size_t length, capacity;
    int failed;
} BgBuf;
void bg_buf_append(BgBuf *buf, const char *text);
void bg_buf_append_n(BgBuf *buf, const char *text, size_t length); /* the first length bytes */
void bg_buf_printf(BgBuf *buf, const char *fmt, ...) BG_PRINTF(2, 3);
/* Returns the text (caller frees) or NULL if anything failed; the buffer is reset. */
char *bg_buf_take(BgBuf *buf);

/* ---- Arena (util.c): per-object data of a graph, freed all at once ---- */
/* Bump allocation in chunks: a graph of 10^6 stages makes ~10^7 small objects (ids, port
 * lists, attribute texts), and one malloc each would cost more than the rest of loading. */
typedef struct BgArena BgArena;
BgArena *bg_arena_new(void);
void bg_arena_free(BgArena *arena);
void *bg_arena_alloc(BgArena *arena, size_t size); /* 8-byte aligned; NULL when out of memory */
char *bg_arena_strdup(BgArena *arena, const char *text);
char *bg_arena_strndup(BgArena *arena, const char *text, size_t length);
size_t bg_arena_bytes(const BgArena *arena); /* bytes taken from the allocator */

/* ---- Name map (util.c): string -> int ---- */
/* The map does not copy names: each name must outlive the map (graphs keep theirs in their
 * arena). A plain map (bg_names_new) is a hash table for the small maps of a build. */
typedef struct BgNameMap BgNameMap;
BgNameMap *bg_names_new(void);
void bg_names_free(BgNameMap *map);
int bg_names_get(const BgNameMap *map, const char *name); /* -1 when absent */
/* Adds name -> value. Returns 0, 1 if the name was already there (value left unchanged; a
 * sorted map never says so: see bg_names_freeze), or -1 when out of memory. */
int bg_names_put(BgNameMap *map, const char *name, int value);
/* Makes room for count names without moving the entries again; 0 or -1 (sorted maps). */
int bg_names_reserve(BgNameMap *map, int count);
/* A sorted map, for the graph's big maps: it stores no names (key(ctx, value) gives the name
 * of a value >= 0; names of negative values are kept), put only appends (8 bytes, in order:
 * no random access while a file is read), and bg_names_freeze sorts by hash once, calls
 * duplicate(user, first, again) for each name put twice (the values; the later entry is
 * dropped) and makes get a binary search. A get before the freeze looks at every entry. */
typedef const char *(*BgNameKeyFn)(const void *ctx, int value);
BgNameMap *bg_names_new_sorted(BgNameKeyFn key, const void *ctx);
int bg_names_freeze(BgNameMap *map, void (*duplicate)(void *user, int first, int again),
                    void *user); /* 0, or -1 when out of memory */

/* ---- "Did you mean" (suggest.c): the known names nearest to an unknown one ---- */
#define BG_NEAREST_MAX 3
typedef struct {
    const char *wanted;
    int limit; /* the largest edit distance suggested */
    int n, n_offered;
    const char *names[BG_NEAREST_MAX]; /* nearest first; they must outlive the BgNearest */
    int distances[BG_NEAREST_MAX];
} BgNearest;
void bg_nearest_init(BgNearest *nearest, const char *wanted);
void bg_nearest_offer(BgNearest *nearest, const char *candidate); /* NULL is ignored */
/* " (did you mean 'k' or 'kw'?)" into buf, or "" when nothing offered was near. Returns buf. */
const char *bg_nearest_text(const BgNearest *nearest, char *buf, size_t size);

/* ---- Dependency order (order.c): the one sort of libbond ---- */
/* Items 0 .. n-1; item i uses the items edges[start[i] .. start[i+1]). */
typedef struct {
    int n;
    const int *start, *edges;
} BgDepGraph;
typedef struct {
    void *user;
    /* Optional: items left out (edges to them are not followed). */
    int (*skip)(void *user, int item);
    /* Optional: an edge that closes a cycle on the walk's path: path[k] uses path[k + 1], and
     * path[n - 1] uses path[0]. */
    void (*back_edge)(void *user, const int *path, int n);
    /* Each strongly connected component, in dependency order (after those it uses): cycle is 1
     * for more than one item or one that uses itself. 0, or -1 to stop the walk. */
    int (*component)(void *user, const int *members, int n, int cycle);
} BgDepVisitor;
/* Walks the items depth-first from first on (then from 0), edges in their order: without
 * cycles the components come in depth-first postorder, so an order that is already valid is
 * kept. 0, or -1 when out of memory or when the visitor stopped it. */
int bg_dep_components(const BgDepGraph *graph, int first, const BgDepVisitor *visitor);

/* ---- Loading files (load.c) ---- */
/* The chain of files being loaded, innermost first: an include cycle is a path met twice. */
typedef struct BgIncludeStack {
    const char *path; /* as realpath() gives it */
    const struct BgIncludeStack *parent;
} BgIncludeStack;
/* Loads a file inside a composition (stack for cycles). */
BgGraph *bg_load_path(const char *path, BgDiags *diags, const BgIncludeStack *stack);

/* ---- Errors: one convention for the whole library (diag.c) ----
 *
 * Returns. An internal function that can fail returns int: 0 when it did its work, -1 when
 * it did not, and by then the reason is in the diagnostics (or, for out of memory deep in a
 * stage, in a flag the stage reports once). A function that finds something returns an index
 * or -1 when absent; a predicate returns 0 or 1. Nothing else travels in the sign, and
 * statuses are never OR-ed together. Only bond.h's functions return BgStatus: the code of the
 * first error, at the boundary.
 *
 * Reports. Every diagnostic goes through bg_diag_vadd: at a place (file, line), with a code
 * and the stage that found it, named by a BG_STAGE_* constant, never by a literal. The two
 * error forms return -1, so that a failing function can end with `return bg_error_at(...)`. */
#define BG_STAGE_LOAD "load"
#define BG_STAGE_CAUSALITY "causality"
#define BG_STAGE_EQUATIONS "equations"
#define BG_STAGE_COMPILE "compile"
#define BG_STAGE_SIMULATE "simulate"
#define BG_STAGE_RENDER "render"

typedef struct {
    const char *file; /* owned by the graph */
    int line;         /* 0 when unknown */
} BgLoc;

typedef struct BgElement BgElement;

void bg_diag_add(BgDiags *diags, BgSeverity severity, BgStatus code, const char *file, int line,
                 const char *stage, const char *fmt, ...) BG_PRINTF(7, 8);
void bg_diag_vadd(BgDiags *diags, BgSeverity severity, BgStatus code, const char *file,
                  int line, const char *stage, const char *fmt, va_list args);
/* An error at a place. Returns -1. */
int bg_error_at(BgDiags *diags, BgStatus code, const char *stage, BgLoc at, const char *fmt, ...)
    BG_PRINTF(5, 6);
/* An error about an element: at its place, its label first ("I 'm1': ..."). Returns -1. */
int bg_element_error(BgDiags *diags, BgStatus code, const char *stage, const BgElement *element,
                     const char *fmt, ...) BG_PRINTF(5, 6);
/* A stage's count of its own errors in a list it shares with others (the loader, the builder
 * and a composite's parts all write into the caller's list): errors are not counted where they
 * are made but read back from the list. Start with bg_tally_start, then bg_tally_errors reads
 * the entries added since the last look. */
typedef struct {
    const char *stage;
    int read;   /* entries already looked at */
    int errors; /* the stage's errors among them, since the start */
    BgStatus first, latest;
} BgTally;
BgTally bg_tally_start(const BgDiags *diags, const char *stage);
int bg_tally_errors(BgTally *tally, const BgDiags *diags);

/* ---- Units (units.c) ---- */
/* A dimension: exponents over kg m s A K mol cd, doubled (kg^0.5 is 1). */
#define BG_DIM_BASES 7
typedef struct {
    int16_t e[BG_DIM_BASES];
} BgDim;
/* Parses a unit string ("N s/m", "kg m^2", "kOhm", "1/s", "J/(kg K)") into its dimension and
 * its scale to SI (mH: 1e-3). 0, or -1 with the reason in error. */
int bg_unit_parse(const char *text, BgDim *dim, double *scale, char *error, size_t size);
/* The dimension as a unit: "N", "kg m/s", "kg^0.5 m/s", "1". */
void bg_dim_format(const BgDim *dim, char *out, size_t size);
/* The dimension check of a finished graph (units.c's comment says how); a graph in which no
 * parameter has a unit is not checked. Errors at their objects (stage load); 0 or -1. */
typedef struct BgGraph BgGraph;
int bg_units_check(BgGraph *graph, BgDiags *diags);

/* ---- Element types ---- */
typedef enum {
    BG_ATTR_EXPR, /* parsed as an expression in the scope below */
    BG_ATTR_NAME, /* an identifier, e.g. the name of a state */
    BG_ATTR_TEXT  /* free text, e.g. a display label */
} BgAttrKind;

/* What an expression attribute may refer to. */
enum {
    BG_SCOPE_PARAMS = 1,  /* parameters */
    BG_SCOPE_TIME = 2,    /* t */
    BG_SCOPE_SIGNALS = 4, /* named signals and outputs */
    BG_SCOPE_STATES = 8,  /* states of storage elements and integrals */
    BG_SCOPE_BONDS = 16,  /* effort(b), flow(b) */
    BG_SCOPE_PORT = 32,   /* e and f: the element's own port effort and flow (R laws) */
    /* every name of the model; not the port's own e and f, which only R laws may add */
    BG_SCOPE_MODEL =
        BG_SCOPE_PARAMS | BG_SCOPE_TIME | BG_SCOPE_SIGNALS | BG_SCOPE_STATES | BG_SCOPE_BONDS
};

typedef struct {
    const char *name; /* XML attribute */
    BgAttrKind kind;
    unsigned scope;   /* BG_SCOPE_* for BG_ATTR_EXPR */
    const char *help; /* one line for docs and the schema */
} BgAttrSpec;

/* Causal patterns. The causality stage works from these alone; it never asks the type. */
typedef enum {
    BG_CAUSAL_EFFORT_OUT,     /* Se, MSe: imposes effort on its bond */
    BG_CAUSAL_FLOW_OUT,       /* Sf, MSf: imposes flow on its bond */
    BG_CAUSAL_STORE_EFFORT,   /* I: integral causality receives effort */
    BG_CAUSAL_STORE_FLOW,     /* C: integral causality receives flow */
    BG_CAUSAL_FREE,           /* R: either, see preferred_effort_in */
    BG_CAUSAL_PASS,           /* TF, MTF: receives effort on exactly one of its two ports */
    BG_CAUSAL_SWAP,           /* GY, MGY: receives effort on both ports or on neither */
    BG_CAUSAL_ONE_EFFORT_IN,  /* 0-junction: exactly one port brings effort in */
    BG_CAUSAL_ONE_FLOW_IN     /* 1-junction: exactly one port brings flow in */
} BgCausalPattern;

typedef enum {
    BG_PORTS_ONE,     /* exactly one bond */
    BG_PORTS_THROUGH, /* two bonds: port 0 points in, port 1 points out */
    BG_PORTS_MANY     /* one or more bonds, in file order */
} BgPortRule;

#define BG_MAX_ATTRS 8

typedef struct BgEqCtx BgEqCtx;
typedef struct BgGraph BgGraph;

typedef struct BgElementType {
    const char *xml_name; /* tag in the XML file: "I", "MTF", "zero" */
    const char *symbol;   /* as drawn: "I", "MTF", "0" */
    const char *help;     /* one line */
    BgCausalPattern causal;
    BgPortRule ports;
    int has_state;        /* storage: the loader makes a state from attributes "state", "init" */
    const BgAttrSpec *attrs;
    int n_attrs;
    /* Optional: checks attribute combinations after loading (e.g. exactly one of
     * "inertance" and "energy"). Reports into diags with the element's line; returns 0 or -1. */
    int (*check)(const BgGraph *graph, const BgElement *element, BgDiags *diags);
    /* Optional, for BG_CAUSAL_FREE: 1 if the element would rather receive effort, 0 flow,
     * -1 no preference. */
    int (*preferred_effort_in)(const BgElement *element);
    /* Required: emits the element's equations for the causality in ctx. 0 or -1. */
    int (*equations)(BgEqCtx *ctx, const BgElement *element);
    /* Optional: stored energy as an expression of the state (storage elements). */
    ExNode (*energy)(BgEqCtx *ctx, const BgElement *element);
} BgElementType;

/* registry.c */
extern const BgElementType *const bg_registry[];
extern const int bg_registry_count;
const BgElementType *bg_registry_find(const char *xml_name); /* NULL if unknown */
int bg_type_attr_index(const BgElementType *type, const char *name); /* -1 if none */

/* ---- The graph ---- */
typedef enum {
    BG_VAR_TIME,
    BG_VAR_PARAM,
    BG_VAR_STATE,
    BG_VAR_SIGNAL,
    BG_VAR_EFFORT,      /* index = bond */
    BG_VAR_FLOW,        /* index = bond */
    BG_VAR_PORT_EFFORT, /* the `e` of an R law, replaced per element */
    BG_VAR_PORT_FLOW,   /* the `f` of an R law */
    BG_VAR_RATE,        /* d(state)/dt, index = state: IDA's y' (a system's: bg_system_var) */
    BG_VAR_CJ,          /* IDA's cj in Jacobian expressions (a system's) */
    BG_VAR_INPUT,       /* u_k, index = input: added to a source's value (analysis form) */
    BG_VAR_COENERGY,    /* z_s = dH/dx_s, index = state (analysis form, BgSystemOptions) */
    BG_VAR_RESISTOR     /* w_k, the output of R element k (analysis form) */
} BgVarKind;

/* 4 bytes: a big model has ~12 variables per stage (two per bond). */
typedef struct {
    unsigned kind : 4;   /* BgVarKind */
    unsigned index : 28; /* into params, states, signals or bonds (BG_MAX_OBJECTS bounds it) */
} BgVar;

typedef struct {
    char *name;
    char *unit; /* may be NULL */
    ExNode value; /* expression of other parameters */
    BgLoc loc;
    int var;
} BgParam;

typedef struct {
    char *name;
    ExNode value; /* any scope but port */
    BgLoc loc;
    int var;
    int is_output; /* declared with <output> */
} BgSignal;

typedef enum { BG_STATE_STORAGE, BG_STATE_INTEGRAL } BgStateKind;

typedef struct {
    char *name;
    BgStateKind kind;
    int element;  /* storage: element index; integral: -1 */
    ExNode rate;  /* integral: the integrand; storage: EX_NONE (the element gives it) */
    ExNode init;  /* expression of parameters; constant 0 when not given */
    BgLoc loc;
    int var;
} BgState;

typedef struct {
    char *id;
    int tail, head; /* element indices; power flows tail -> head */
    BgLoc loc;
    int effort_var;  /* the flow's is the next one: bg_bond_flow_var */
    int8_t stroke;   /* BgStroke */
    int8_t conflict; /* causality: its stroke is part of an end's conflict */
} BgBond;            /* 40 bytes: a big model has five bonds a stage */

/* build.c makes a bond's two variables one after the other. */
static inline int bg_bond_flow_var(const BgBond *bond)
{
    return bond->effort_var + 1;
}

struct BgElement { /* 72 bytes: a big model has five elements a stage */
    char *id;
    const BgElementType *type;
    BgLoc loc;
    char *label; /* the common `label` attribute (display text), or NULL */
    int *ports;       /* bond indices; see BgPortRule for the order (in the graph's arena) */
    /* Both by the type's attribute table (type->n_attrs entries, in the arena; NULL when the
     * type has no attributes): */
    ExNode *attr;     /* BG_ATTR_EXPR attributes parsed; EX_NONE when absent or not an expr */
    char **attr_text; /* every given attribute as written; NULL if absent */
    int n_ports : 28;
    unsigned derivative : 1; /* causality: storage element in derivative causality */
    unsigned conflict : 1;   /* causality: its causal pattern is broken (reported) */
    /* A port of a multiport storage field (bg_graph_add_field): a C or I whose energy is the
     * field's, shared by its ports; the total counts it once, at the first port. */
    unsigned field_port : 1;
    unsigned field_follower : 1; /* a port after the first: adds nothing to H */
    int state;        /* index into states, or -1 */
};

/* A port for composition (<port>): what a parent may connect to. */
typedef enum { BG_PORT_KIND_POWER, BG_PORT_KIND_SIGNAL_OUT, BG_PORT_KIND_SIGNAL_IN } BgPortKindInternal;

typedef struct {
    const char *name;
    BgPortKindInternal kind;
    int element;  /* power: the one-port stand-in element */
    int bond;     /* power: its bond (-1 if it has none) */
    int inner;    /* power: the element at the bond's other end */
    int power_in; /* power: the bond points from the stand-in into the graph */
    ExNode value; /* signal output: its expression */
    int signal;   /* signal input: the signal that holds its default */
    BgLoc loc;
} BgPort;

typedef struct BgBuild BgBuild; /* build.c: what bg_graph_finish still has to resolve */

struct BgGraph {
    char *file; /* as given to the loader; BgLoc.file points here */
    char *name; /* the graph's name attribute, or NULL */
    ExPool *pool;
    BgArena *arena; /* every string and per-object array of the graph */
    BgBuild *build; /* while objects are being added; NULL once finished */
    int finished;   /* 1 after a successful bg_graph_finish, -1 after a failed one */

    BgElement *elements;
    int n_elements;
    BgBond *bonds;
    int n_bonds;
    BgParam *params;
    int n_params;
    BgSignal *signals; /* in dependency order after loading (a signal only uses earlier ones) */
    int n_signals;
    BgState *states;   /* in file order */
    int n_states;
    int *param_order;  /* parameter indices, each after the parameters it uses */

    BgVar *vars;
    int n_vars;
    int var_time, var_port_effort, var_port_flow;

    BgNameMap *names;       /* parameter, signal and state names -> var */
    BgNameMap *element_ids; /* -> element index */
    BgNameMap *bond_ids;    /* -> bond index */

    int causality_done;
    BgStatus causality_status; /* causality's result (a failed bg_graph_finish keeps its own) */

    BgNameMap *files; /* the files objects come from (a composed graph has several), -> 0 */

    BgPort *ports;
    int n_ports;

    /* per var, its unit as the file spells it or as the dimension check found it (units.c);
     * NULL entries where none is known; the array NULL when the graph has no units */
    const char **var_units;
};

const char *bg_var_name(const BgGraph *graph, int var); /* for printing; never NULL */
/* ExNameFn adapter: user is the graph. */
const char *bg_var_name_fn(void *graph, int var);
/* "d(x)/dt": how a system prints the rate of a state (made as bg_var_name makes its names). */
const char *bg_state_rate_name(const BgState *state);
/* "I 'm1'", "0-junction 'j2'": how diagnostics name an element, written into buf. */
const char *bg_element_label(const BgElement *element, char *buf, size_t size);
/* How messages name a type: "0-junction", "1-junction", else its symbol ("I", "MTF"). */
const char *bg_type_label(const BgElementType *type);

/* ---- Equation building (equations.c): what an element sees ---- */
/* The set calls return 0, or -1 with the reason reported at the element. */
ExPool *bg_eq_pool(BgEqCtx *ctx);
const BgGraph *bg_eq_graph(BgEqCtx *ctx);
/* 1 if the element receives effort on port (the causal stroke is at its end). */
int bg_eq_effort_in(const BgEqCtx *ctx, const BgElement *element, int port);
/* +1 if the bond of port points into the element, -1 if it points out. */
int bg_eq_sign(const BgEqCtx *ctx, const BgElement *element, int port);
ExNode bg_eq_effort(BgEqCtx *ctx, const BgElement *element, int port); /* variable node */
ExNode bg_eq_flow(BgEqCtx *ctx, const BgElement *element, int port);
/* Defines the bond variable of port as value. Each bond variable is defined exactly once. */
int bg_eq_set_effort(BgEqCtx *ctx, const BgElement *element, int port, ExNode value);
int bg_eq_set_flow(BgEqCtx *ctx, const BgElement *element, int port, ExNode value);
/* The variable numbers of the port's bond effort and flow (no node made). */
int bg_eq_effort_var(const BgEqCtx *ctx, const BgElement *element, int port);
int bg_eq_flow_var(const BgEqCtx *ctx, const BgElement *element, int port);
/* A term of a sum of bond variables: the variable, added or (negative) subtracted. */
typedef struct {
    int var;
    int negative;
} BgEqTerm;
/* Defines bond variable var (of one of the element's ports) as the sum of the n terms, in the
 * form ex_sum gives the terms and their negations (n == 1 and not negative: a copy). A
 * junction's laws are such sums; they are kept as lists and built only once inlined, so they
 * add no nodes in terms of bond variables. */
int bg_eq_set_sum(BgEqCtx *ctx, const BgElement *element, int var, const BgEqTerm *terms, int n);
/* The element's state variable, and the definition of its time derivative. */
ExNode bg_eq_state(BgEqCtx *ctx, const BgElement *element);
int bg_eq_set_rate(BgEqCtx *ctx, const BgElement *element, ExNode value);
/* The rate as a sum of bond variables (as bg_eq_set_sum): dp/dt = e makes no node. */
int bg_eq_set_rate_sum(BgEqCtx *ctx, const BgElement *element, const BgEqTerm *terms, int n);
/* Derivative causality: the element's d(state)/dt as a variable, and the constraint
 * (residual = 0) that ties its state to the rest; equations.c eliminates the state when the
 * constraint is affine in it. */
ExNode bg_eq_rate(BgEqCtx *ctx, const BgElement *element);
int bg_eq_set_constraint(BgEqCtx *ctx, const BgElement *element, ExNode residual);
/* A bond variable defined implicitly, residual = 0 (an R law given only in the other causal
 * form): it becomes an algebraic unknown of the DAE. */
int bg_eq_set_effort_implicit(BgEqCtx *ctx, const BgElement *element, int port, ExNode residual);
int bg_eq_set_flow_implicit(BgEqCtx *ctx, const BgElement *element, int port, ExNode residual);
/* A source's value: its attribute; in the analysis form plus the input u_k, and in its
 * co-energy form u_k alone. */
ExNode bg_eq_source_value(BgEqCtx *ctx, const BgElement *element);
/* The co-energy form's z = dH/dx of a storage element in integral causality, else EX_NONE. */
ExNode bg_eq_coenergy(BgEqCtx *ctx, const BgElement *element);
/* An R-law attribute with its port placeholders e and f replaced by the given nodes. */
ExNode bg_eq_port_law(BgEqCtx *ctx, ExNode law, ExNode effort, ExNode flow);
/* Where an element says why it cannot give its equations (bg_element_error with
 * BG_STAGE_EQUATIONS) before it returns -1. */
BgDiags *bg_eq_diags(BgEqCtx *ctx);

/* ---- The symbolic system (equations.c) ---- */
/* An algebraic unknown of the DAE: a bond variable that breaks an algebraic loop (torn) or
 * that an element defines only implicitly. */
typedef struct {
    int var;
    ExNode residual_keep, residual_full; /* residual = 0; torn: var - definition */
    int element;                         /* the element that defined the variable */
    int torn;                            /* 1: loop breaker, 0: implicit law */
} BgAlgebraic;

struct BgSystem {
    BgGraph *graph;
    ExPool *pool;        /* the graph's pool */
    /* The system's own variables, numbered after the graph's (which it leaves as they are):
     * var_rate0 + s is d(state s)/dt, then var_cj; n_vars counts the graph's and these. */
    int var_rate0, var_cj, n_vars;
    /* DAE structure. A dependent state (storage in derivative causality) is eliminated:
     * dependent_keep/full[s] is its value in terms of the others (EX_NONE for independent
     * states), and its d/dt appears inside other rates through the RATE variables. */
    ExNode *dependent_keep, *dependent_full;
    BgAlgebraic *algebraic;
    int n_algebraic;
    int implicit;        /* some rate uses a RATE variable, or there are algebraic unknowns */
    ExNode *rate;        /* per state: dx/dt in states, params, signals, t (in a DAE also
                          * rates and algebraic unknowns); EX_NONE for a dependent state */
    ExNode *rate_full;   /* per state: dx/dt with signals inlined and dependent states in
                          * place (a dependent one's: the time derivative of its value) */
    ExNode *signal_keep; /* per signal: bond variables inlined, other signals kept */
    ExNode *signal_full; /* per signal: in states, params, t */
    ExNode energy;       /* H in states, params */
    /* The energy audit, in the unknowns (states, algebraic unknowns), params and t: the power
     * the sources and unconnected ports deliver into the graph, and the power the R elements
     * take out of it. dH/dt = supply - dissipation. */
    ExNode supply, dissipation;
    ExNode *element_power; /* per element when asked (BgSystemOptions), else NULL */
    ExNode *bond_variable; /* when asked (BgSystemOptions): per bond its effort, then its
                            * flow (2 n_bonds), in full form; else NULL */

    /* The analysis form (BgSystemOptions.inputs, .coenergy; all 0 or NULL without it). */
    int var_input0, n_inputs; /* u_k = var_input0 + k is added to source input_element[k]'s
                               * value: u = 0 is the model's own run */
    int *input_element;
    ExNode *input_value;      /* per input, full: the source's own value (u's in a run) */
    ExNode *input_conjugate;  /* per input, full: y_k, so that (value + u_k) y_k is the power
                               * the source delivers (u_k y_k in the co-energy form, where u_k
                               * is the whole value) */
    /* coenergy: z_s = var_coenergy0 + s stands for dH/dx_s where storage s (in integral
     * causality) gives its effort or flow, and w_k = var_resistor0 + k for the output of R
     * element resistor_element[k], whose input is resistor_input[k] (full) and whose law has
     * the slope dw/dv resistor_slope[k] (full; implicit laws differentiated implicitly). */
    int var_coenergy0, var_resistor0, n_resistors;
    int *resistor_element;
    ExNode *resistor_input, *resistor_slope;
};

/* 1 if state s is kept as an algebraic unknown of the DAE (a law nonlinear in its state, in
 * derivative causality): dependent_full[s] is then the state's own variable. */
int bg_system_state_is_algebraic(const BgSystem *system, int s);

/* Variable var (0 <= var < n_vars) of the system: the graph's, or a rate or cj. */
static inline BgVar bg_system_var(const BgSystem *system, int var)
{
    if (var < system->var_rate0) return system->graph->vars[var];
    if (var == system->var_cj) return (BgVar){BG_VAR_CJ, 0};
    if (var < system->var_cj) return (BgVar){BG_VAR_RATE, (unsigned)(var - system->var_rate0)};
    if (var < system->var_coenergy0) return (BgVar){BG_VAR_INPUT, (unsigned)(var - system->var_input0)};
    if (var < system->var_resistor0)
        return (BgVar){BG_VAR_COENERGY, (unsigned)(var - system->var_coenergy0)};
    return (BgVar){BG_VAR_RESISTOR, (unsigned)(var - system->var_resistor0)};
}
const char *bg_system_var_name(const BgSystem *system, int var); /* for printing; never NULL */
/* ExNameFn adapter: user is the system. */
const char *bg_system_var_name_fn(void *system, int var);

/* The compiled model and its scratch: compile.c and solve.c (model.h). */
#include "model.h"

#endif
