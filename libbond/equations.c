/* Equations: from a causal graph to a symbolic system.
 *
 * Every element is asked for its equations in its causality (through the BgEqCtx calls below):
 * each bond effort and flow gets exactly one defining expression (or a residual, when an R law
 * is given only in the other form), each state its rate, or, in derivative causality, a
 * constraint. Signals add their own definitions. The definitions are then sorted in causal
 * order by libbond's one dependency sort (bg_dep_components, order.c); its components of more
 * than one definition are the algebraic loops: each is reported and torn at one variable,
 * which becomes an algebraic unknown of the DAE, and the definitions are sorted again. The sorted
 * definitions are inlined into the rates and residuals, once keeping named signals (for printing)
 * and once down to states, parameters and t (for compiling). Last, a state in derivative causality
 * is eliminated: its constraint, affine in it, makes it an expression of the others (a dependent
 * state), whose time derivative stands for its rate. Sums over junctions are balanced trees and the
 * inlining follows the sorted order, so no step recurses along a long chain of the graph.
 *
 * The rate variables and cj are the system's, numbered after the graph's: the graph's
 * variables stay as they are (only its expression pool grows).
 */
#include <stdlib.h>
#include <string.h>

#include "internal.h"

#define MAX_LOOP_REPORTS 20 /* algebraic loops reported one by one; the rest in one line */
#define LARGE_LOOP 64       /* a component this big is torn at all its bond variables */

struct BgEqCtx {
    BgGraph *graph;
    const BgSystem *system; /* being built: its own variables (var_rate0, var_cj) */
    ExPool *pool;
    BgDiags *diags;
    int n_vars;          /* system->n_vars: the graph's, then the rates and cj */
    ExNode *def;         /* per var: defining expression, a sum (SUM_DEF), or EX_NONE */
    int *def_element;    /* per var: element that defined it, -1 for signals */
    ExNode *rate;        /* per state */
    ExNode *constraint;  /* per state: derivative causality, residual tying it to the rest */
    ExNode *port_map;    /* n_port_map entries, EX_NONE but while substituting port laws */
    int n_port_map;
    /* Sums of bond variables (bg_eq_set_sum): sum k's terms are sum_terms[sum_start[k] ..
     * sum_start[k+1]), each var << 1 | negative. They are built only in their inlined forms,
     * in the scratch pool first, so that the graph's pool never holds their variable form. */
    int *sum_start, *sum_terms;
    int n_sums, cap_sum_start, n_sum_terms, cap_sum_terms;
    ExPool *scratch;
    int8_t *implicit;    /* per var: defined by a residual instead of an expression */
    BgAlgebraic *algebraic; /* implicit definitions and torn loop variables */
    int n_algebraic, cap_algebraic;
    int n_loops_reported;
    int out_of_memory; /* reported once, by bg_system_build */
    int element_power, bond_variables; /* BgSystemOptions */
    /* The analysis form (BgSystemOptions.inputs, .coenergy): per element, its input or R
     * number (-1 for none), and per R the slope of its law in bond variables. */
    int inputs, coenergy;
    int *input_of_element, *resistor_of_element;
    ExNode *resistor_slope_raw;
    int *resistor_input_var;
};

/* def[v] of a sum: sum k is stored as -2 - k, so that def[v] != EX_NONE still says defined */
#define SUM_DEF(k) (-2 - (k))
static int sum_of(ExNode def)
{
    return def <= -2 ? -2 - def : -1;
}

/* ---- What elements call ---- */

ExPool *bg_eq_pool(BgEqCtx *ctx)
{
    return ctx->pool;
}

const BgGraph *bg_eq_graph(BgEqCtx *ctx)
{
    return ctx->graph;
}

BgDiags *bg_eq_diags(BgEqCtx *ctx)
{
    return ctx->diags;
}

int bg_eq_effort_in(const BgEqCtx *ctx, const BgElement *element, int port)
{
    const BgBond *bond = &ctx->graph->bonds[element->ports[port]];
    int index = (int)(element - ctx->graph->elements);
    return (bond->stroke == BG_STROKE_HEAD) == (bond->head == index);
}

int bg_eq_sign(const BgEqCtx *ctx, const BgElement *element, int port)
{
    const BgBond *bond = &ctx->graph->bonds[element->ports[port]];
    return bond->head == (int)(element - ctx->graph->elements) ? 1 : -1;
}

int bg_eq_effort_var(const BgEqCtx *ctx, const BgElement *element, int port)
{
    return ctx->graph->bonds[element->ports[port]].effort_var;
}

int bg_eq_flow_var(const BgEqCtx *ctx, const BgElement *element, int port)
{
    return bg_bond_flow_var(&ctx->graph->bonds[element->ports[port]]);
}

ExNode bg_eq_effort(BgEqCtx *ctx, const BgElement *element, int port)
{
    return ex_var(ctx->pool, ctx->graph->bonds[element->ports[port]].effort_var);
}

ExNode bg_eq_flow(BgEqCtx *ctx, const BgElement *element, int port)
{
    return ex_var(ctx->pool, bg_bond_flow_var(&ctx->graph->bonds[element->ports[port]]));
}

static int define_as(BgEqCtx *ctx, const BgElement *element, int var, ExNode value);

/* The other variable of the bond that var (an effort or a flow) belongs to. */
static int conjugate_var(const BgGraph *graph, int var)
{
    BgVar v = graph->vars[var];
    const BgBond *bond = &graph->bonds[v.index];
    return v.kind == BG_VAR_EFFORT ? bg_bond_flow_var(bond) : bond->effort_var;
}

/* The co-energy form: an R element gives its variable w, its law kept as a slope (a storage
 * element's z comes through bg_eq_coenergy). */
static int define(BgEqCtx *ctx, const BgElement *element, int var, ExNode value)
{
    int k = ctx->coenergy ? ctx->resistor_of_element[element - ctx->graph->elements] : -1;
    if (k >= 0 && value != EX_NONE) {
        int input = conjugate_var(ctx->graph, var);
        ctx->resistor_input_var[k] = input;
        ctx->resistor_slope_raw[k] = ex_diff(ctx->pool, value, input);
        return define_as(ctx, element, var, ex_var(ctx->pool, ctx->system->var_resistor0 + k));
    }
    return define_as(ctx, element, var, value);
}

ExNode bg_eq_coenergy(BgEqCtx *ctx, const BgElement *element)
{
    if (!ctx->coenergy || element->derivative) return EX_NONE;
    return ex_var(ctx->pool, ctx->system->var_coenergy0 + element->state);
}

static int define_as(BgEqCtx *ctx, const BgElement *element, int var, ExNode value)
{
    if (value == EX_NONE)
        return bg_element_error(ctx->diags, BG_ERR_NOMEM, BG_STAGE_EQUATIONS, element,
                                "out of memory");
    if (ctx->def[var] != EX_NONE) /* causality gave two elements the same output */
        return bg_element_error(ctx->diags, BG_ERR_CAUSALITY, BG_STAGE_EQUATIONS, element,
                                "%s is defined twice", bg_var_name(ctx->graph, var));
    ctx->def[var] = value;
    ctx->def_element[var] = (int)(element - ctx->graph->elements);
    return 0;
}

/* The sum's variable form in pool: the terms and their negations summed by ex_sum, the
 * expression a junction's law stands for. EX_NONE when out of memory. */
static ExNode build_sum(ExPool *pool, const int *terms, int n)
{
    ExNode small[16] = {0}, *nodes = n <= 16 ? small : bg_malloc((size_t)n * sizeof *nodes);
    if (!nodes) return EX_NONE;
    for (int k = 0; k < n; k++) {
        nodes[k] = ex_var(pool, terms[k] >> 1);
        if (terms[k] & 1) nodes[k] = ex_neg(pool, nodes[k]);
    }
    ExNode sum = ex_sum(pool, nodes, n);
    if (nodes != small) bg_free(nodes);
    return sum;
}

static int compare_ints(const void *a, const void *b)
{
    int x = *(const int *)a, y = *(const int *)b;
    return (x > y) - (x < y);
}

/* 1 if some variable occurs twice among the terms (then the sum may cancel, and it is kept as
 * an expression). */
static int has_repeat(const int *terms, int n)
{
    if (n <= 32) {
        for (int i = 0; i < n; i++)
            for (int j = 0; j < i; j++)
                if (terms[i] >> 1 == terms[j] >> 1) return 1;
        return 0;
    }
    int *vars = bg_malloc((size_t)n * sizeof *vars);
    if (!vars) return 1;
    for (int i = 0; i < n; i++) vars[i] = terms[i] >> 1;
    qsort(vars, (size_t)n, sizeof *vars, compare_ints);
    int repeat = 0;
    for (int i = 1; i < n && !repeat; i++) repeat = vars[i] == vars[i - 1];
    bg_free(vars);
    return repeat;
}

/* The terms as a definition, into *def: stored as a new sum (SUM_DEF), or, when a variable
 * repeats (the sum may cancel), built as an expression. 0, or -1 out of memory (reported). */
static int sum_def(BgEqCtx *ctx, const BgElement *element, const BgEqTerm *terms, int n,
                   ExNode *def)
{
    if (bg_grow(&ctx->sum_terms, &ctx->cap_sum_terms, ctx->n_sum_terms + n + 1, sizeof(int)) < 0 ||
        bg_grow(&ctx->sum_start, &ctx->cap_sum_start, ctx->n_sums + 2, sizeof(int)) < 0)
        return bg_element_error(ctx->diags, BG_ERR_NOMEM, BG_STAGE_EQUATIONS, element,
                                "out of memory");
    int *packed = ctx->sum_terms + ctx->n_sum_terms;
    for (int k = 0; k < n; k++) packed[k] = terms[k].var << 1 | (terms[k].negative != 0);
    if (has_repeat(packed, n)) {
        *def = build_sum(ctx->pool, packed, n);
        return *def == EX_NONE ? bg_element_error(ctx->diags, BG_ERR_NOMEM, BG_STAGE_EQUATIONS,
                                                  element, "out of memory")
                               : 0;
    }
    ctx->sum_start[ctx->n_sums] = ctx->n_sum_terms;
    ctx->n_sum_terms += n;
    ctx->sum_start[++ctx->n_sums] = ctx->n_sum_terms;
    *def = SUM_DEF(ctx->n_sums - 1);
    return 0;
}

int bg_eq_set_sum(BgEqCtx *ctx, const BgElement *element, int var, const BgEqTerm *terms, int n)
{
    ExNode value;
    return sum_def(ctx, element, terms, n, &value) < 0 ? -1 : define(ctx, element, var, value);
}

int bg_eq_set_effort(BgEqCtx *ctx, const BgElement *element, int port, ExNode value)
{
    return define(ctx, element, ctx->graph->bonds[element->ports[port]].effort_var, value);
}

int bg_eq_set_flow(BgEqCtx *ctx, const BgElement *element, int port, ExNode value)
{
    return define(ctx, element, bg_bond_flow_var(&ctx->graph->bonds[element->ports[port]]), value);
}

ExNode bg_eq_state(BgEqCtx *ctx, const BgElement *element)
{
    return ex_var(ctx->pool, ctx->graph->states[element->state].var);
}

int bg_eq_set_rate(BgEqCtx *ctx, const BgElement *element, ExNode value)
{
    if (value == EX_NONE)
        return bg_element_error(ctx->diags, BG_ERR_NOMEM, BG_STAGE_EQUATIONS, element,
                                "out of memory");
    ctx->rate[element->state] = value;
    return 0;
}

int bg_eq_set_rate_sum(BgEqCtx *ctx, const BgElement *element, const BgEqTerm *terms, int n)
{
    ExNode value;
    if (sum_def(ctx, element, terms, n, &value) < 0) return -1;
    ctx->rate[element->state] = value;
    return 0;
}

ExNode bg_eq_rate(BgEqCtx *ctx, const BgElement *element)
{
    return ex_var(ctx->pool, ctx->system->var_rate0 + element->state);
}

int bg_eq_set_constraint(BgEqCtx *ctx, const BgElement *element, ExNode residual)
{
    if (residual == EX_NONE)
        return bg_element_error(ctx->diags, BG_ERR_NOMEM, BG_STAGE_EQUATIONS, element,
                                "out of memory");
    ctx->constraint[element->state] = residual;
    return 0;
}

static int add_algebraic(BgEqCtx *ctx, int var, ExNode residual, int element, int torn)
{
    if (bg_grow(&ctx->algebraic, &ctx->cap_algebraic, ctx->n_algebraic + 1, sizeof(BgAlgebraic)) < 0)
        return -1;
    ctx->algebraic[ctx->n_algebraic++] = (BgAlgebraic){var, residual, residual, element, torn};
    return 0;
}

static int define_implicit(BgEqCtx *ctx, const BgElement *element, int var, ExNode residual)
{
    int k = ctx->coenergy ? ctx->resistor_of_element[element - ctx->graph->elements] : -1;
    if (k >= 0 && residual != EX_NONE) { /* w = phi(v) from r(v, w) = 0: dw/dv = -r_v/r_w */
        int input = conjugate_var(ctx->graph, var);
        ctx->resistor_input_var[k] = input;
        ctx->resistor_slope_raw[k] = ex_neg(ctx->pool, ex_div(ctx->pool, ex_diff(ctx->pool, residual, input),
                                                        ex_diff(ctx->pool, residual, var)));
        return define_as(ctx, element, var, ex_var(ctx->pool, ctx->system->var_resistor0 + k));
    }
    if (residual == EX_NONE ||
        add_algebraic(ctx, var, residual, (int)(element - ctx->graph->elements), 0) < 0)
        return bg_element_error(ctx->diags, BG_ERR_NOMEM, BG_STAGE_EQUATIONS, element,
                                "out of memory");
    ctx->implicit[var] = 1;
    return 0;
}

int bg_eq_set_effort_implicit(BgEqCtx *ctx, const BgElement *element, int port, ExNode residual)
{
    return define_implicit(ctx, element, ctx->graph->bonds[element->ports[port]].effort_var, residual);
}

int bg_eq_set_flow_implicit(BgEqCtx *ctx, const BgElement *element, int port, ExNode residual)
{
    int var = bg_bond_flow_var(&ctx->graph->bonds[element->ports[port]]);
    return define_implicit(ctx, element, var, residual);
}

ExNode bg_eq_source_value(BgEqCtx *ctx, const BgElement *element)
{
    ExNode value = element->attr[0]; /* every source type's value is its first attribute */
    if (!ctx->inputs) return value;
    ExNode input = ex_var(ctx->pool, ctx->system->var_input0 +
                                         ctx->input_of_element[element - ctx->graph->elements]);
    return ctx->coenergy ? input : ex_add(ctx->pool, value, input);
}

ExNode bg_eq_port_law(BgEqCtx *ctx, ExNode law, ExNode effort, ExNode flow)
{
    BgGraph *graph = ctx->graph;
    ctx->port_map[graph->var_port_effort] = effort;
    ctx->port_map[graph->var_port_flow] = flow;
    ExSubst *subst = ex_subst_new(ctx->pool, ctx->port_map, ctx->n_port_map);
    ExNode result = subst ? ex_subst_apply(subst, law) : EX_NONE;
    ex_subst_free(subst);
    ctx->port_map[graph->var_port_effort] = EX_NONE;
    ctx->port_map[graph->var_port_flow] = EX_NONE;
    return result;
}

/* ---- Sorting ---- */

typedef struct {
    const BgGraph *graph;
    const ExNode *def;
    int *edges; /* dependencies of the var being visited */
    int n_edges, capacity;
    int failed;
} DepCollector;

static void collect_dep(void *user, int var)
{
    DepCollector *collector = user;
    if (collector->def[var] == EX_NONE) return; /* a state, parameter or t: known */
    if (bg_grow(&collector->edges, &collector->capacity, collector->n_edges + 1, sizeof(int)) < 0) {
        collector->failed = 1;
        return;
    }
    collector->edges[collector->n_edges++] = var;
}

typedef struct {
    int *dep_start; /* CSR: dependencies of var v are deps[dep_start[v] .. dep_start[v+1]) */
    int *deps;
    int *order;     /* sorted defined vars */
    int n_order;
} DepGraph;

static void dep_graph_free(DepGraph *dg)
{
    bg_free(dg->dep_start);
    bg_free(dg->deps);
    bg_free(dg->order);
}

static int build_deps(BgEqCtx *ctx, DepGraph *dg)
{
    int n_vars = ctx->n_vars;
    DepCollector collector = {ctx->graph, ctx->def, NULL, 0, 0, 0};
    dg->dep_start = bg_calloc((size_t)n_vars + 1, sizeof(int));
    if (!dg->dep_start) return -1;
    for (int v = 0; v < n_vars; v++) {
        dg->dep_start[v] = collector.n_edges;
        if (ctx->def[v] == EX_NONE) continue;
        int sum = sum_of(ctx->def[v]);
        if (sum >= 0) /* the terms in the order ex_visit_vars meets them in the sum's form */
            for (int k = ctx->sum_start[sum]; k < ctx->sum_start[sum + 1]; k++)
                collect_dep(&collector, ctx->sum_terms[k] >> 1);
        else if (ex_visit_vars(ctx->pool, ctx->def[v], collect_dep, &collector) < 0)
            collector.failed = 1;
    }
    dg->dep_start[n_vars] = collector.n_edges;
    dg->deps = collector.edges;
    return collector.failed ? -1 : 0;
}

/* The definition of var as an expression of bond variables (a sum built in the graph's pool:
 * only for the few variables that need that form). */
static ExNode def_expr(BgEqCtx *ctx, int var)
{
    int sum = sum_of(ctx->def[var]);
    if (sum < 0) return ctx->def[var];
    return build_sum(ctx->pool, ctx->sum_terms + ctx->sum_start[sum],
                     ctx->sum_start[sum + 1] - ctx->sum_start[sum]);
}

/* A sum with every variable v replaced by map[v] (kept where that is EX_NONE): the sum's
 * variable form is built in the scratch pool and only its image joins the graph's pool. */
static ExNode inline_sum(BgEqCtx *ctx, int sum, const ExNode *map)
{
    const int *terms = ctx->sum_terms + ctx->sum_start[sum];
    int n = ctx->sum_start[sum + 1] - ctx->sum_start[sum];
    if (n == 1 && !(terms[0] & 1)) /* a copy */
        return map[terms[0] >> 1] != EX_NONE ? map[terms[0] >> 1] : ex_var(ctx->pool, terms[0] >> 1);
    if (!ctx->scratch && !(ctx->scratch = ex_pool_new())) return EX_NONE;
    ex_pool_clear(ctx->scratch);
    ExNode form = build_sum(ctx->scratch, terms, n);
    return form == EX_NONE ? EX_NONE : ex_import(ctx->pool, ctx->scratch, form, map, ctx->n_vars);
}

/* The variable that breaks a loop: the one on most of its cycles, as far as the count of
 * in-loop edges into and out of it tells (in x out), preferring an R's output, then a bond
 * variable; a good choice breaks a loop of several cycles with one unknown. */
static int choose_tear(const BgEqCtx *ctx, const DepGraph *dg, const int *members, int n,
                       const int8_t *in_component, int *in_count)
{
    const BgGraph *graph = ctx->graph;
    int best = members[0];
    for (int k = 0; k < n; k++)
        if (graph->vars[members[k]].kind != BG_VAR_SIGNAL) {
            best = members[k];
            break;
        }
    long best_score = -1;
    for (int m = 0; m < n; m++)
        for (int e = dg->dep_start[members[m]]; e < dg->dep_start[members[m] + 1]; e++)
            if (in_component[dg->deps[e]]) in_count[dg->deps[e]]++;
    for (int k = 0; k < n; k++) {
        int var = members[k], el = ctx->def_element[var];
        long out = 0, in = in_count[var];
        for (int e = dg->dep_start[var]; e < dg->dep_start[var + 1]; e++) out += in_component[dg->deps[e]];
        BgVarKind kind = graph->vars[var].kind;
        if (kind == BG_VAR_SIGNAL) continue; /* a cycle always passes a bond variable */
        int rank = el >= 0 && graph->elements[el].type->causal == BG_CAUSAL_FREE ? 2
                   : kind == BG_VAR_EFFORT || kind == BG_VAR_FLOW           ? 1
                                                                            : 0;
        long score = (in * out) * 4 + rank;
        if (score > best_score) {
            best_score = score;
            best = var;
        }
    }
    for (int k = 0; k < n; k++) in_count[members[k]] = 0;
    return best;
}

/* What the sort of the definitions keeps while it walks (bg_dep_components). */
typedef struct {
    BgEqCtx *ctx;
    DepGraph *dg;
    int8_t *in_component; /* choose_tear's scratch */
    int *in_count;
    int8_t *seen_element; /* per element: named in the loop's report already */
    int n_torn;
} LoopSort;

/* Warns of the loop through the component's variables (the first MAX_LOOP_REPORTS in full),
 * naming its elements and bonds and where it is broken. */
static void report_loop(BgEqCtx *ctx, LoopSort *sort, const int *members, int size, int tear)
{
    const BgGraph *graph = ctx->graph;
    BgBuf elements = {0}, bonds = {0};
    int first_element = -1;
    char label[160];
    for (int k = 0; k < size; k++) {
        int var = members[k], el = ctx->def_element[var];
        const BgVar *info = &graph->vars[var];
        if (info->kind == BG_VAR_EFFORT || info->kind == BG_VAR_FLOW)
            bg_buf_printf(&bonds, "%s%s", bonds.length ? ", " : "", bg_var_name(graph, var));
        else
            bg_buf_printf(&elements, "%ssignal '%s'", elements.length ? ", " : "",
                          bg_var_name(graph, var));
        if (el < 0 || sort->seen_element[el]) continue;
        sort->seen_element[el] = 1;
        if (first_element < 0 ||
            graph->elements[el].loc.line < graph->elements[first_element].loc.line)
            first_element = el;
        bg_buf_printf(&elements, "%s%s", elements.length ? ", " : "",
                      bg_element_label(&graph->elements[el], label, sizeof label));
    }
    for (int k = 0; k < size; k++)
        if (ctx->def_element[members[k]] >= 0) sort->seen_element[ctx->def_element[members[k]]] = 0;
    char *element_text = bg_buf_take(&elements), *bond_text = bg_buf_take(&bonds);
    int line = first_element >= 0 ? graph->elements[first_element].loc.line : 0;
    const char *file = first_element >= 0 ? graph->elements[first_element].loc.file : graph->file;
    /* a network of many meshes is torn mesh by mesh: say the first few in full */
    ctx->n_loops_reported++;
    if (ctx->n_loops_reported <= MAX_LOOP_REPORTS)
        bg_diag_add(ctx->diags, BG_WARNING, BG_ERR_ALGEBRAIC, file, line, BG_STAGE_CAUSALITY,
                    "algebraic loop through %s (%s); broken at %s, solved as an "
                    "algebraic unknown of the DAE",
                    element_text ? element_text : "?", bond_text ? bond_text : "",
                    bg_var_name(graph, tear));
    else if (ctx->n_loops_reported == MAX_LOOP_REPORTS + 1)
        bg_diag_add(ctx->diags, BG_WARNING, BG_ERR_ALGEBRAIC, graph->file, 0, BG_STAGE_CAUSALITY,
                    "more algebraic loops; each is broken at one variable (`bond "
                    "equations` lists them all)");
    bg_free(element_text);
    bg_free(bond_text);
}
/* Makes var an algebraic unknown: its definition becomes the residual var - definition. */
static int tear_at(BgEqCtx *ctx, int var)
{
    ExNode residual = ex_sub(ctx->pool, ex_var(ctx->pool, var), def_expr(ctx, var));
    if (add_algebraic(ctx, var, residual, ctx->def_element[var], 1) < 0) return -1;
    ctx->def[var] = EX_NONE;
    return 0;
}
/* Breaks the loop at tear, or, in a big component (a resistor network of many meshes), at every
 * bond variable: torn one at a time it would take one sorting round per mesh, quadratic in its
 * size, and inlining would sum whole branches of the network into dense rows; as unknowns with
 * their own local equations it is a sparse system that KLU factors in linear time. Adds the
 * number torn to *n_torn; 0, or -1 out of memory. */
static int break_loop(BgEqCtx *ctx, const int *members, int size, int tear, int *n_torn)
{
    int torn_here = 0;
    for (int k = 0; k < size && size > LARGE_LOOP; k++) {
        int var = members[k];
        if (ctx->def[var] == EX_NONE || ctx->graph->vars[var].kind == BG_VAR_SIGNAL) continue;
        if (tear_at(ctx, var) < 0) return -1;
        torn_here++;
    }
    if (!torn_here) {
        if (tear_at(ctx, tear) < 0) return -1;
        torn_here++;
    }
    *n_torn += torn_here;
    return 0;
}
/* A component of the definitions: a definition joins the order; a loop is reported and broken. */
static int sort_component(void *user, const int *members, int size, int cycle)
{
    LoopSort *sort = user;
    BgEqCtx *ctx = sort->ctx;
    DepGraph *dg = sort->dg;
    if (!cycle) {
        if (ctx->def[members[0]] != EX_NONE) dg->order[dg->n_order++] = members[0];
        return 0;
    }
    if (!sort->in_component) { /* the first loop: most models have none */
        size_t n_vars = (size_t)ctx->n_vars + 1;
        sort->in_component = bg_calloc(n_vars, 1);
        sort->in_count = bg_calloc(n_vars, sizeof(int));
        sort->seen_element = bg_calloc((size_t)ctx->graph->n_elements + 1, 1);
        if (!sort->in_component || !sort->in_count || !sort->seen_element) return -1;
    }
    for (int k = 0; k < size; k++) sort->in_component[members[k]] = 1;
    int tear = choose_tear(ctx, dg, members, size, sort->in_component, sort->in_count);
    for (int k = 0; k < size; k++) sort->in_component[members[k]] = 0;
    report_loop(ctx, sort, members, size, tear);
    return break_loop(ctx, members, size, tear, &sort->n_torn);
}

/* Puts the definitions in causal order (dg->order), breaking every loop it meets at one
 * variable, which becomes an algebraic unknown; *n_torn gets the number broken (the order is
 * complete when it is 0). 0, or -1 out of memory. */
static int sort_deps(BgEqCtx *ctx, DepGraph *dg, int *n_torn)
{
    LoopSort sort = {ctx, dg, NULL, NULL, NULL, 0};
    dg->order = bg_malloc(((size_t)ctx->n_vars + 1) * sizeof(int));
    dg->n_order = 0;
    int status = -1;
    if (dg->order) {
        BgDepGraph graph = {ctx->n_vars, dg->dep_start, dg->deps};
        BgDepVisitor visitor = {&sort, NULL, NULL, sort_component};
        status = bg_dep_components(&graph, 0, &visitor);
    }
    *n_torn = sort.n_torn;
    bg_free(sort.in_component);
    bg_free(sort.in_count);
    bg_free(sort.seen_element);
    return status;
}

/* ---- Building ---- */

void bg_system_free(BgSystem *system)
{
    if (!system) return;
    bg_free(system->rate);
    bg_free(system->rate_full);
    bg_free(system->signal_keep);
    bg_free(system->signal_full);
    bg_free(system->dependent_keep);
    bg_free(system->dependent_full);
    bg_free(system->algebraic);
    bg_free(system->element_power);
    bg_free(system->bond_variable);
    bg_free(system->input_element);
    bg_free(system->input_conjugate);
    bg_free(system->input_value);
    bg_free(system->resistor_element);
    bg_free(system->resistor_input);
    bg_free(system->resistor_slope);
    bg_free(system);
}

/* Out of memory in the stage's own work (not an element's): flagged, and reported once by
 * bg_system_build. Returns -1. */
static int out_of_memory(BgEqCtx *ctx)
{
    ctx->out_of_memory = 1;
    return -1;
}

/* Checks that every bond variable got a definition and every state a rate or a constraint.
 * 0, or -1 (reported). */
static int check_complete(BgEqCtx *ctx)
{
    BgGraph *graph = ctx->graph;
    int status = 0;
    for (int b = 0; b < graph->n_bonds; b++) {
        const BgBond *bond = &graph->bonds[b];
        int effort = ctx->def[bond->effort_var] != EX_NONE || ctx->implicit[bond->effort_var];
        int flow_var = bg_bond_flow_var(bond);
        int flow = ctx->def[flow_var] != EX_NONE || ctx->implicit[flow_var];
        if (effort && flow) continue;
        status = bg_error_at(ctx->diags, BG_ERR_CAUSALITY, BG_STAGE_EQUATIONS, bond->loc,
                             "bond '%s': its %s is defined by neither end", bond->id,
                             effort ? "flow" : "effort");
    }
    for (int s = 0; s < graph->n_states; s++) {
        if (ctx->rate[s] != EX_NONE || ctx->constraint[s] != EX_NONE) continue;
        status = bg_error_at(ctx->diags, BG_ERR_CAUSALITY, BG_STAGE_EQUATIONS, graph->states[s].loc,
                             "state '%s' has no rate", graph->states[s].name);
    }
    return status;
}

typedef struct {
    const BgSystem *system;
    int state_var;      /* the variable being solved for */
    int uses_state, uses_rate, uses_algebraic, uses_dependent;
    const int8_t *is_algebraic;
} DependentScan;

static void scan_var(void *user, int var)
{
    DependentScan *scan = user;
    const BgGraph *graph = scan->system->graph;
    BgVar v = bg_system_var(scan->system, var);
    if (var == scan->state_var)
        scan->uses_state = 1;
    else if (v.kind == BG_VAR_RATE)
        scan->uses_rate = 1;
    else if (scan->is_algebraic[var])
        scan->uses_algebraic = 1;
    else if (v.kind == BG_VAR_STATE && graph->states[v.index].element >= 0 &&
             graph->elements[graph->states[v.index].element].derivative)
        scan->uses_dependent = 1;
}

typedef struct {
    ExPool *pool;
    const BgSystem *system;
    ExNode value, derivative;
    int skip; /* a variable left out of the sum, or -1 */
} TimeDerivative;

/* d/dt of an expression of t and independent states: sum of partials times the RATE vars. */
static void add_partial(void *user, int var)
{
    TimeDerivative *td = user;
    BgVar v = bg_system_var(td->system, var);
    ExNode rate;
    if (var == td->skip) return;
    if (v.kind == BG_VAR_TIME)
        rate = ex_const(td->pool, 1);
    else if (v.kind == BG_VAR_STATE)
        rate = ex_var(td->pool, td->system->var_rate0 + (int)v.index);
    else
        return; /* parameters are constant */
    ExNode partial = ex_diff(td->pool, td->value, var);
    td->derivative = ex_add(td->pool, td->derivative, ex_mul(td->pool, partial, rate));
}

/* The two inlined forms of the definitions, by substitution in sorted order: full (down to
 * states, parameters and t) and keep (named signals kept); dep puts the eliminated states and
 * their rates in place. Maps are per variable. */
typedef struct {
    int one_form;      /* no signals, nothing kept apart: both forms are one, built once */
    int any_dependent; /* some state is in derivative causality */
    ExNode *full_map, *keep_map, *dep_map;
    ExSubst *full, *keep, *dep;
    ExNode *energies; /* per element */
} Inlining;

static void inlining_free(Inlining *in)
{
    if (in->keep != in->full) ex_subst_free(in->keep);
    ex_subst_free(in->full);
    ex_subst_free(in->dep);
    if (in->keep_map != in->full_map) bg_free(in->keep_map);
    bg_free(in->full_map);
    bg_free(in->dep_map);
    bg_free(in->energies);
}

static int inlining_init(Inlining *in, BgEqCtx *ctx)
{
    const BgGraph *graph = ctx->graph;
    int n_vars = ctx->n_vars;
    *in = (Inlining){.one_form = graph->n_signals == 0};
    for (int s = 0; s < graph->n_states; s++) in->any_dependent |= ctx->constraint[s] != EX_NONE;
    in->full_map = bg_malloc((size_t)n_vars * sizeof(ExNode));
    in->keep_map = in->one_form ? in->full_map : bg_malloc((size_t)n_vars * sizeof(ExNode));
    in->dep_map = in->any_dependent ? bg_malloc((size_t)n_vars * sizeof(ExNode)) : NULL;
    in->energies = bg_calloc((size_t)graph->n_elements + 1, sizeof(ExNode));
    if (!in->keep_map || !in->full_map || (in->any_dependent && !in->dep_map) || !in->energies)
        return out_of_memory(ctx);
    for (int v = 0; v < n_vars; v++) in->keep_map[v] = in->full_map[v] = EX_NONE;
    for (int v = 0; v < n_vars && in->dep_map; v++) in->dep_map[v] = EX_NONE;
    in->full = ex_subst_new(ctx->pool, in->full_map, n_vars);
    in->keep = in->one_form ? in->full : ex_subst_new(ctx->pool, in->keep_map, n_vars);
    return in->keep && in->full ? 0 : out_of_memory(ctx);
}

/* Each sorted definition in both forms, into the maps (a signal's kept form into the system). */
static int inline_definitions(BgEqCtx *ctx, const DepGraph *dg, BgSystem *system, Inlining *in)
{
    const BgGraph *graph = ctx->graph;
    for (int k = 0; k < dg->n_order; k++) {
        int v = dg->order[k];
        int sum = sum_of(ctx->def[v]);
        in->full_map[v] =
            sum >= 0 ? inline_sum(ctx, sum, in->full_map) : ex_subst_apply(in->full, ctx->def[v]);
        ExNode kept = in->one_form ? in->full_map[v]
                      : sum >= 0   ? inline_sum(ctx, sum, in->keep_map)
                                   : ex_subst_apply(in->keep, ctx->def[v]);
        if (graph->vars[v].kind == BG_VAR_SIGNAL)
            system->signal_keep[graph->vars[v].index] = kept;
        else
            in->keep_map[v] = kept;
        if (kept == EX_NONE || in->full_map[v] == EX_NONE) return out_of_memory(ctx);
    }
    return 0;
}

/* The rates of the independent states and the algebraic residuals, in both forms. */
static int inline_rates_and_residuals(BgEqCtx *ctx, BgSystem *system, Inlining *in)
{
    for (int s = 0; s < ctx->graph->n_states; s++) {
        if (ctx->rate[s] == EX_NONE) continue; /* dependent: eliminate_dependent */
        int sum = sum_of(ctx->rate[s]);
        system->rate_full[s] =
            sum >= 0 ? inline_sum(ctx, sum, in->full_map) : ex_subst_apply(in->full, ctx->rate[s]);
        system->rate[s] = in->one_form ? system->rate_full[s]
                          : sum >= 0   ? inline_sum(ctx, sum, in->keep_map)
                                       : ex_subst_apply(in->keep, ctx->rate[s]);
        if (system->rate[s] == EX_NONE || system->rate_full[s] == EX_NONE)
            return out_of_memory(ctx);
    }
    for (int k = 0; k < ctx->n_algebraic; k++) {
        BgAlgebraic *a = &ctx->algebraic[k];
        a->residual_full = ex_subst_apply(in->full, a->residual_full);
        a->residual_keep =
            in->one_form ? a->residual_full : ex_subst_apply(in->keep, a->residual_keep);
        if (a->residual_keep == EX_NONE || a->residual_full == EX_NONE) return out_of_memory(ctx);
    }
    return 0;
}

/* A nonlinear law in derivative causality (index reduction): the constraint c(x, q, t) = 0
 * fixes the state q, which stays an algebraic unknown of the DAE with c as its residual, and
 * its derivative, which the rest of the graph needs as the element's flow (effort), comes from
 * differentiating c: dc/dt = c_t + sum c_x x' + c_q q' = 0, so q' = -(c_t + sum c_x x')/c_q
 * (for a C: f = (de/dt)/H''(q)). 0, or -1 out of memory. */
static int keep_state_algebraic(BgEqCtx *ctx, BgSystem *system, Inlining *in, int s,
                                ExNode c_full, ExNode c_keep, ExNode slope)
{
    const BgGraph *graph = ctx->graph;
    ExPool *pool = ctx->pool;
    const BgState *state = &graph->states[s];
    const BgElement *element = &graph->elements[state->element];
    TimeDerivative td = {pool, system, c_full, ex_const(pool, 0), state->var};
    if (ex_visit_vars(pool, c_full, add_partial, &td) < 0 || td.derivative == EX_NONE)
        return out_of_memory(ctx);
    ExNode rate = ex_neg(pool, ex_div(pool, td.derivative, slope));
    if (rate == EX_NONE || add_algebraic(ctx, state->var, c_full, state->element, 0) < 0)
        return out_of_memory(ctx);
    ctx->algebraic[ctx->n_algebraic - 1].residual_keep = c_keep;
    /* the state is its own value (a variable the solver holds), and its rate the expression */
    system->dependent_full[s] = system->dependent_keep[s] = ex_var(pool, state->var);
    in->dep_map[system->var_rate0 + s] = rate;
    system->rate_full[s] = rate;
    char label[160];
    bg_diag_add(ctx->diags, BG_NOTE, BG_OK, element->loc.file, element->loc.line,
                BG_STAGE_EQUATIONS,
                "%s: its law is nonlinear in its state '%s', which the imposed %s fixes: kept "
                "as an algebraic unknown of the DAE, its rate from the law's time derivative",
                bg_element_label(element, label, sizeof label), state->name,
                element->type->causal == BG_CAUSAL_STORE_FLOW ? "effort" : "flow");
    return 0;
}

/* Solves the constraint of state s (storage in derivative causality, its constraint inlined)
 * for the state: it must be affine in it, and depend on no derivative, algebraic unknown or
 * other dependent state (a DAE of higher index). The solution and its time derivative go
 * into the system and into the dep map. 0, or -1 (reported, or out of memory). */
static int eliminate_state(BgEqCtx *ctx, BgSystem *system, Inlining *in, int s,
                           const int8_t *is_algebraic, ExNode *zero_map)
{
    BgGraph *graph = ctx->graph;
    ExPool *pool = ctx->pool;
    const BgState *state = &graph->states[s];
    const BgElement *element = &graph->elements[state->element];
    ExNode c_full = ex_subst_apply(in->full, ctx->constraint[s]);
    ExNode c_keep = ex_subst_apply(in->keep, ctx->constraint[s]);
    if (c_full == EX_NONE || c_keep == EX_NONE) return out_of_memory(ctx);
    DependentScan scan = {system, state->var, 0, 0, 0, 0, is_algebraic};
    ExNode slope = ex_diff(pool, c_full, state->var);
    if (ex_visit_vars(pool, slope, scan_var, &scan) < 0) return out_of_memory(ctx);
    int nonlinear = scan.uses_state;
    scan.uses_state = 0;
    if (ex_visit_vars(pool, c_full, scan_var, &scan) < 0) return out_of_memory(ctx);
    double slope_value;
    if (ex_is_const(pool, slope, &slope_value) && slope_value == 0)
        return bg_element_error(ctx->diags, BG_ERR_DERIVATIVE, BG_STAGE_EQUATIONS, element,
                                "in derivative causality with a law that does not depend on "
                                "its state: the imposed %s does not fix it",
                                element->type->causal == BG_CAUSAL_STORE_FLOW ? "effort" : "flow");
    if (scan.uses_rate || scan.uses_algebraic || scan.uses_dependent)
        return bg_element_error(ctx->diags, BG_ERR_DERIVATIVE, BG_STAGE_EQUATIONS, element,
                                "in derivative causality, and its state depends on %s: the DAE "
                                "is of higher index (not supported)",
                                scan.uses_algebraic ? "an algebraic loop"
                                : scan.uses_rate    ? "a derivative"
                                                    : "another dependent state");
    if (nonlinear) return keep_state_algebraic(ctx, system, in, s, c_full, c_keep, slope);
    /* c = slope*x + rest  =>  x = -rest/slope */
    zero_map[state->var] = ex_const(pool, 0);
    ExSubst *at_zero = ex_subst_new(pool, zero_map, ctx->n_vars);
    ExNode rest_full = at_zero ? ex_subst_apply(at_zero, c_full) : EX_NONE;
    ExNode rest_keep = at_zero ? ex_subst_apply(at_zero, c_keep) : EX_NONE;
    ex_subst_free(at_zero);
    zero_map[state->var] = EX_NONE;
    ExNode slope_keep = ex_diff(pool, c_keep, state->var);
    system->dependent_full[s] = ex_neg(pool, ex_div(pool, rest_full, slope));
    system->dependent_keep[s] = ex_neg(pool, ex_div(pool, rest_keep, slope_keep));
    TimeDerivative td = {pool, system, system->dependent_full[s], ex_const(pool, 0), -1};
    if (ex_visit_vars(pool, td.value, add_partial, &td) < 0 || td.derivative == EX_NONE ||
        system->dependent_keep[s] == EX_NONE)
        return out_of_memory(ctx);
    in->dep_map[state->var] = system->dependent_full[s];
    in->dep_map[system->var_rate0 + s] = td.derivative;
    system->rate_full[s] = td.derivative;
    char label[160];
    char *text = ex_print(pool, system->dependent_keep[s], bg_system_var_name_fn, system);
    bg_diag_add(ctx->diags, BG_NOTE, BG_OK, element->loc.file, element->loc.line,
                BG_STAGE_EQUATIONS, "%s: its state is eliminated: %s = %s",
                bg_element_label(element, label, sizeof label), state->name, text ? text : "?");
    bg_free(text);
    return 0;
}

/* Eliminates every state in derivative causality, in file order, stopping at the first that
 * cannot be. 0, or -1 (reported, or out of memory). */
static int eliminate_dependent(BgEqCtx *ctx, BgSystem *system, Inlining *in)
{
    const BgGraph *graph = ctx->graph;
    if (!in->any_dependent) return 0; /* and no per-variable arrays for it */
    int8_t *is_algebraic = bg_calloc((size_t)ctx->n_vars + 1, 1);
    ExNode *zero_map = bg_malloc(((size_t)ctx->n_vars + 1) * sizeof(ExNode));
    int status = is_algebraic && zero_map ? 0 : out_of_memory(ctx);
    for (int k = 0; k < ctx->n_algebraic && status == 0; k++)
        is_algebraic[ctx->algebraic[k].var] = 1;
    for (int v = 0; v < ctx->n_vars && status == 0; v++) zero_map[v] = EX_NONE;
    for (int s = 0; s < graph->n_states && status == 0; s++)
        if (ctx->constraint[s] != EX_NONE)
            status = eliminate_state(ctx, system, in, s, is_algebraic, zero_map);
    bg_free(is_algebraic);
    bg_free(zero_map);
    return status;
}

/* Puts the eliminated states and their rates in place in the rates and residuals (when there
 * are any: otherwise the substitution is the identity, and walking every rate for it is
 * waste). */
static int put_dependent_in_place(BgEqCtx *ctx, BgSystem *system, Inlining *in)
{
    if (!in->any_dependent) return 0;
    in->dep = ex_subst_new(ctx->pool, in->dep_map, ctx->n_vars);
    if (!in->dep) return out_of_memory(ctx);
    for (int s = 0; s < ctx->graph->n_states; s++) {
        if (ctx->rate[s] == EX_NONE) continue;
        if ((system->rate_full[s] = ex_subst_apply(in->dep, system->rate_full[s])) == EX_NONE)
            return out_of_memory(ctx);
    }
    for (int k = 0; k < ctx->n_algebraic; k++)
        if ((ctx->algebraic[k].residual_full =
                 ex_subst_apply(in->dep, ctx->algebraic[k].residual_full)) == EX_NONE)
            return out_of_memory(ctx);
    return 0;
}

/* The signals' full forms and the energy H, the dependent states put in place. */
static int inline_signals_and_energy(BgEqCtx *ctx, BgSystem *system, Inlining *in)
{
    const BgGraph *graph = ctx->graph;
    for (int i = 0; i < graph->n_signals; i++) {
        ExNode value = in->full_map[graph->signals[i].var];
        system->signal_full[i] = in->dep ? ex_subst_apply(in->dep, value) : value;
        if (system->signal_full[i] == EX_NONE) return out_of_memory(ctx);
    }
    int n_energies = 0;
    for (int i = 0; i < graph->n_elements; i++)
        if (graph->elements[i].type->energy && !graph->elements[i].field_follower) {
            ExNode energy =
                ex_subst_apply(in->full, graph->elements[i].type->energy(ctx, &graph->elements[i]));
            in->energies[n_energies++] = in->dep ? ex_subst_apply(in->dep, energy) : energy;
        }
    system->energy = ex_sum(ctx->pool, in->energies, n_energies);
    return system->energy == EX_NONE ? out_of_memory(ctx) : 0;
}

/* A bond variable in full form: its inlined definition, or itself for an algebraic unknown;
 * the dependent states put in place. */
static ExNode full_value(BgEqCtx *ctx, Inlining *in, int var)
{
    ExNode value = in->full_map[var] != EX_NONE ? in->full_map[var] : ex_var(ctx->pool, var);
    return in->dep && value != EX_NONE ? ex_subst_apply(in->dep, value) : value;
}

/* The power e*f that the one-port element takes in through its bond (power flows tail -> head). */
static ExNode power_in(BgEqCtx *ctx, Inlining *in, int element)
{
    const BgGraph *graph = ctx->graph;
    const BgBond *bond = &graph->bonds[graph->elements[element].ports[0]];
    ExNode power = ex_mul(ctx->pool, full_value(ctx, in, bond->effort_var),
                          full_value(ctx, in, bg_bond_flow_var(bond)));
    return bond->head == element ? power : ex_neg(ctx->pool, power);
}

/* The power the sources deliver and the power the R elements take, for the energy audit. Each
 * a sum in element order, left to right: a run evaluates it every step, and a big model's one
 * term per stage repeats with constant strides, which native code rolls into a loop (a
 * balanced tree would not roll). Nothing recurses on its depth. */
static int inline_power(BgEqCtx *ctx, BgSystem *system, Inlining *in)
{
    const BgGraph *graph = ctx->graph;
    ExNode supply = ex_const(ctx->pool, 0), dissipation = supply;
    for (int i = 0; i < graph->n_elements && supply != EX_NONE && dissipation != EX_NONE; i++) {
        const BgElement *el = &graph->elements[i];
        BgCausalPattern pattern = el->type->causal;
        if (el->n_ports != 1) continue;
        if (pattern == BG_CAUSAL_EFFORT_OUT || pattern == BG_CAUSAL_FLOW_OUT)
            supply = ex_sub(ctx->pool, supply, power_in(ctx, in, i));
        else if (pattern == BG_CAUSAL_FREE)
            dissipation = ex_add(ctx->pool, dissipation, power_in(ctx, in, i));
    }
    system->supply = supply;
    system->dissipation = dissipation;
    return supply == EX_NONE || dissipation == EX_NONE ? out_of_memory(ctx) : 0;
}

/* --power: what each element takes in through all its bonds. */
static int inline_element_power(BgEqCtx *ctx, BgSystem *system, Inlining *in)
{
    const BgGraph *graph = ctx->graph;
    system->element_power = bg_calloc((size_t)graph->n_elements + 1, sizeof(ExNode));
    if (!system->element_power) return out_of_memory(ctx);
    for (int i = 0; i < graph->n_elements; i++) {
        const BgElement *el = &graph->elements[i];
        ExNode total = ex_const(ctx->pool, 0);
        for (int p = 0; p < el->n_ports && total != EX_NONE; p++) {
            const BgBond *bond = &graph->bonds[el->ports[p]];
            ExNode power = ex_mul(ctx->pool, full_value(ctx, in, bond->effort_var),
                                  full_value(ctx, in, bg_bond_flow_var(bond)));
            total = bond->head == i ? ex_add(ctx->pool, total, power)
                                    : ex_sub(ctx->pool, total, power);
        }
        if ((system->element_power[i] = total) == EX_NONE) return out_of_memory(ctx);
    }
    return 0;
}

/* --bond-variables: each bond's effort and flow. */
static int inline_bond_variables(BgEqCtx *ctx, BgSystem *system, Inlining *in)
{
    const BgGraph *graph = ctx->graph;
    system->bond_variable = bg_calloc(2 * (size_t)graph->n_bonds + 1, sizeof(ExNode));
    if (!system->bond_variable) return out_of_memory(ctx);
    for (int b = 0; b < graph->n_bonds; b++) {
        const BgBond *bond = &graph->bonds[b];
        ExNode effort = full_value(ctx, in, bond->effort_var);
        ExNode flow = full_value(ctx, in, bg_bond_flow_var(bond));
        if (effort == EX_NONE || flow == EX_NONE) return out_of_memory(ctx);
        system->bond_variable[2 * b] = effort;
        system->bond_variable[2 * b + 1] = flow;
    }
    return 0;
}

typedef struct {
    int rate0, n_states, found;
} RateScan;

static void scan_rate(void *user, int var)
{
    RateScan *scan = user;
    if (var >= scan->rate0 && var < scan->rate0 + scan->n_states) scan->found = 1;
}

/* Implicit: some rate reads a derivative, or there are algebraic unknowns. */
static int find_implicit(BgEqCtx *ctx, BgSystem *system)
{
    RateScan scan = {system->var_rate0, ctx->graph->n_states, 0};
    for (int s = 0; s < ctx->graph->n_states; s++) {
        if (ctx->rate[s] == EX_NONE) continue; /* dependent: its rate reads the others' */
        if (ex_visit_vars(ctx->pool, system->rate_full[s], scan_rate, &scan) < 0)
            return out_of_memory(ctx);
    }
    system->implicit = scan.found || ctx->n_algebraic > 0;
    return 0;
}

static int inline_analysis(BgEqCtx *ctx, BgSystem *system, Inlining *in);

/* Inlines the sorted definitions into rates, residuals, signals and the energy, eliminating
 * the dependent states on the way. */
static int inline_all(BgEqCtx *ctx, const DepGraph *dg, BgSystem *system)
{
    Inlining in;
    int status = inlining_init(&in, ctx);
    if (status == 0) status = inline_definitions(ctx, dg, system, &in);
    if (status == 0) status = inline_rates_and_residuals(ctx, system, &in);
    if (status == 0) status = eliminate_dependent(ctx, system, &in);
    if (status == 0) status = put_dependent_in_place(ctx, system, &in);
    if (status == 0) status = inline_signals_and_energy(ctx, system, &in);
    if (status == 0) status = inline_power(ctx, system, &in);
    if (status == 0 && ctx->element_power) status = inline_element_power(ctx, system, &in);
    if (status == 0 && ctx->bond_variables) status = inline_bond_variables(ctx, system, &in);
    if (status == 0 && ctx->inputs) status = inline_analysis(ctx, system, &in);
    if (status == 0) status = find_implicit(ctx, system);
    inlining_free(&in);
    return status;
}

static void ctx_free(BgEqCtx *ctx)
{
    bg_free(ctx->def);
    bg_free(ctx->def_element);
    bg_free(ctx->port_map);
    bg_free(ctx->implicit);
    bg_free(ctx->rate);
    bg_free(ctx->constraint);
    bg_free(ctx->algebraic);
    bg_free(ctx->sum_start);
    bg_free(ctx->sum_terms);
    bg_free(ctx->input_of_element);
    bg_free(ctx->resistor_of_element);
    bg_free(ctx->resistor_slope_raw);
    bg_free(ctx->resistor_input_var);
    ex_pool_free(ctx->scratch);
}

/* 1 if the graph's causality (assigned now if it was not) is one to build equations on; 0 if
 * not, said why. */
static int causality_usable(BgGraph *graph, BgDiags *diags)
{
    if (graph->finished != 1) return bg_graph_assign_causality(graph, diags), 0; /* says why */
    if (!graph->causality_done) bg_graph_assign_causality(graph, diags);
    if (graph->causality_status == BG_OK) return 1;
    bg_error_at(diags, graph->causality_status, BG_STAGE_EQUATIONS, (BgLoc){graph->file, 0},
                "no equations: the graph's causality is not usable (%s)",
                bg_status_message(graph->causality_status));
    return 0;
}

/* A system without equations yet: its own variables numbered after the graph's. */
static BgSystem *system_new(BgGraph *graph, const BgEqCtx *ctx)
{
    BgSystem *system = bg_calloc(1, sizeof *system);
    if (!system) return NULL;
    system->graph = graph;
    system->pool = graph->pool;
    system->var_rate0 = graph->n_vars;
    system->var_cj = graph->n_vars + graph->n_states;
    /* the analysis form's variables after cj: inputs, co-energies, R outputs */
    for (int i = 0; i < graph->n_elements; i++) {
        BgCausalPattern pattern = graph->elements[i].type->causal;
        if (ctx->inputs && (pattern == BG_CAUSAL_EFFORT_OUT || pattern == BG_CAUSAL_FLOW_OUT))
            system->n_inputs++;
        if (ctx->coenergy && pattern == BG_CAUSAL_FREE) system->n_resistors++;
    }
    system->var_input0 = system->var_cj + 1;
    system->var_coenergy0 = system->var_input0 + system->n_inputs;
    system->var_resistor0 = system->var_coenergy0 + (ctx->coenergy ? graph->n_states : 0);
    system->n_vars = system->var_resistor0 + system->n_resistors;
    return system;
}

/* The analysis form's tables: which element is which input or R. 0, or -1 out of memory. */
static int start_analysis(BgEqCtx *ctx, BgSystem *system)
{
    const BgGraph *graph = ctx->graph;
    if (!ctx->inputs) return 0;
    size_t n_elements = (size_t)graph->n_elements + 1;
    ctx->input_of_element = bg_malloc(n_elements * sizeof(int));
    ctx->resistor_of_element = bg_malloc(n_elements * sizeof(int));
    system->input_element = bg_malloc(((size_t)system->n_inputs + 1) * sizeof(int));
    system->input_conjugate = bg_calloc((size_t)system->n_inputs + 1, sizeof(ExNode));
    system->input_value = bg_calloc((size_t)system->n_inputs + 1, sizeof(ExNode));
    system->resistor_element = bg_malloc(((size_t)system->n_resistors + 1) * sizeof(int));
    system->resistor_input = bg_calloc((size_t)system->n_resistors + 1, sizeof(ExNode));
    system->resistor_slope = bg_calloc((size_t)system->n_resistors + 1, sizeof(ExNode));
    ctx->resistor_slope_raw = bg_calloc((size_t)system->n_resistors + 1, sizeof(ExNode));
    ctx->resistor_input_var = bg_calloc((size_t)system->n_resistors + 1, sizeof(int));
    if (!ctx->input_of_element || !ctx->resistor_of_element || !system->input_element ||
        !system->input_conjugate || !system->input_value || !system->resistor_element || !system->resistor_input ||
        !system->resistor_slope || !ctx->resistor_slope_raw || !ctx->resistor_input_var)
        return out_of_memory(ctx);
    int n_inputs = 0, n_resistors = 0;
    for (int i = 0; i < graph->n_elements; i++) {
        BgCausalPattern pattern = graph->elements[i].type->causal;
        ctx->input_of_element[i] = ctx->resistor_of_element[i] = -1;
        if (pattern == BG_CAUSAL_EFFORT_OUT || pattern == BG_CAUSAL_FLOW_OUT) {
            system->input_element[n_inputs] = i;
            ctx->input_of_element[i] = n_inputs++;
        } else if (ctx->coenergy && pattern == BG_CAUSAL_FREE) {
            system->resistor_element[n_resistors] = i;
            ctx->resistor_of_element[i] = n_resistors++;
        }
    }
    return 0;
}

/* The analysis form's outputs, inlined: each input's power conjugate, each R's input and the
 * slope of its law. */
static int inline_analysis(BgEqCtx *ctx, BgSystem *system, Inlining *in)
{
    const BgGraph *graph = ctx->graph;
    for (int k = 0; k < system->n_inputs; k++) {
        int e = system->input_element[k];
        const BgBond *bond = &graph->bonds[graph->elements[e].ports[0]];
        ExNode y;
        if (graph->elements[e].type->causal == BG_CAUSAL_EFFORT_OUT) {
            /* it delivers -sign e f with e = value + u: y = -sign f */
            y = full_value(ctx, in, bg_bond_flow_var(bond));
            if (bond->head == e) y = ex_neg(ctx->pool, y);
        } else { /* f = -sign (value + u), so the power -sign e f is e (value + u): y = e */
            y = full_value(ctx, in, bond->effort_var);
        }
        ExNode value = ex_subst_apply(in->full, graph->elements[e].attr[0]);
        if (in->dep && value != EX_NONE) value = ex_subst_apply(in->dep, value);
        system->input_value[k] = value;
        if ((system->input_conjugate[k] = y) == EX_NONE || value == EX_NONE)
            return out_of_memory(ctx);
    }
    for (int k = 0; k < system->n_resistors; k++) {
        system->resistor_input[k] = full_value(ctx, in, ctx->resistor_input_var[k]);
        ExNode slope = ex_subst_apply(in->full, ctx->resistor_slope_raw[k]);
        if (in->dep && slope != EX_NONE) slope = ex_subst_apply(in->dep, slope);
        system->resistor_slope[k] = slope;
        if (system->resistor_input[k] == EX_NONE || slope == EX_NONE) return out_of_memory(ctx);
    }
    return 0;
}

/* The tables the elements fill: nothing defined yet. 0, or -1 out of memory. */
static int start_definitions(BgEqCtx *ctx, const BgSystem *system)
{
    const BgGraph *graph = ctx->graph;
    int n_vars = system->n_vars;
    ctx->system = system;
    ctx->n_vars = n_vars;
    /* Every variable gets a node here, so the pool finds them by number, not by hash. */
    if (ex_pool_index_vars(graph->pool, n_vars) < 0) return out_of_memory(ctx);
    ctx->def = bg_malloc(((size_t)n_vars + 1) * sizeof(ExNode));
    ctx->def_element = bg_malloc(((size_t)n_vars + 1) * sizeof(int));
    int last_port_var = graph->var_port_effort > graph->var_port_flow ? graph->var_port_effort
                                                                       : graph->var_port_flow;
    ctx->n_port_map = last_port_var + 1;
    if (ctx->n_port_map < 1) ctx->n_port_map = 1;
    ctx->port_map = bg_malloc((size_t)ctx->n_port_map * sizeof(ExNode));
    ctx->implicit = bg_calloc((size_t)n_vars + 1, 1);
    ctx->rate = bg_malloc(((size_t)graph->n_states + 1) * sizeof(ExNode));
    ctx->constraint = bg_malloc(((size_t)graph->n_states + 1) * sizeof(ExNode));
    if (!ctx->def || !ctx->def_element || !ctx->port_map || !ctx->implicit || !ctx->rate ||
        !ctx->constraint)
        return out_of_memory(ctx);
    for (int v = 0; v < n_vars; v++) {
        ctx->def[v] = EX_NONE;
        ctx->def_element[v] = -1;
    }
    for (int v = 0; v < ctx->n_port_map; v++) ctx->port_map[v] = EX_NONE;
    for (int s = 0; s < graph->n_states; s++) {
        ctx->rate[s] = graph->states[s].rate; /* an integral's integrand; storage sets its own */
        ctx->constraint[s] = EX_NONE;
    }
    return 0;
}

/* Every element's equations in its causality, then the signals' definitions. 0, or -1 when an
 * element could not give them (it said why). */
static int collect_definitions(BgEqCtx *ctx)
{
    BgGraph *graph = ctx->graph;
    int status = 0;
    for (int i = 0; i < graph->n_elements; i++) {
        /* Elements differentiate their own laws, which share no derivative with the next
         * thousand elements' laws: the memo is emptied now and then, staying in cache. */
        if (i % 1024 == 1023) ex_diff_forget(graph->pool);
        if (graph->elements[i].type->equations(ctx, &graph->elements[i]) < 0) status = -1;
    }
    for (int i = 0; i < graph->n_signals; i++)
        ctx->def[graph->signals[i].var] = graph->signals[i].value;
    return status;
}

/* Sorts the definitions; a loop is broken where it is met, and the definitions are sorted
 * again until no loop is left. */
static int sort_definitions(BgEqCtx *ctx, DepGraph *dg)
{
    for (int round = 0;; round++) {
        int torn = 0;
        if (build_deps(ctx, dg) < 0 || sort_deps(ctx, dg, &torn) < 0) return out_of_memory(ctx);
        if (torn == 0) return 0;
        dep_graph_free(dg);
        memset(dg, 0, sizeof *dg);
        if (round > ctx->n_vars)
            return bg_error_at(ctx->diags, BG_ERR_ALGEBRAIC, BG_STAGE_EQUATIONS,
                               (BgLoc){ctx->graph->file, 0},
                               "the definitions cannot be put in causal order");
    }
}

/* The system's per-state and per-signal expressions, none made yet. */
static int start_results(BgEqCtx *ctx, BgSystem *system)
{
    size_t n_states = (size_t)ctx->graph->n_states + 1;
    size_t n_signals = (size_t)ctx->graph->n_signals + 1;
    system->rate = bg_calloc(n_states, sizeof(ExNode));
    system->rate_full = bg_calloc(n_states, sizeof(ExNode));
    system->signal_keep = bg_calloc(n_signals, sizeof(ExNode));
    system->signal_full = bg_calloc(n_signals, sizeof(ExNode));
    system->dependent_keep = bg_malloc(n_states * sizeof(ExNode));
    system->dependent_full = bg_malloc(n_states * sizeof(ExNode));
    if (!system->rate || !system->rate_full || !system->signal_keep || !system->signal_full ||
        !system->dependent_keep || !system->dependent_full)
        return out_of_memory(ctx);
    for (size_t s = 0; s < n_states; s++) {
        system->rate[s] = EX_NONE;
        system->dependent_keep[s] = system->dependent_full[s] = EX_NONE;
    }
    return 0;
}

void bg_system_options_init(BgSystemOptions *options)
{
    if (options) memset(options, 0, sizeof *options);
}

BgSystem *bg_system_build(BgGraph *graph, BgDiags *diags)
{
    return bg_system_build_with(graph, NULL, diags);
}

BgSystem *bg_system_build_with(BgGraph *graph, const BgSystemOptions *options, BgDiags *diags)
{
    if (!graph || !causality_usable(graph, diags)) return NULL;
    int inputs = options && (options->inputs || options->coenergy);
    BgEqCtx ctx = {.graph = graph, .pool = graph->pool, .diags = diags,
                   .element_power = options && options->element_power,
                   .bond_variables = options && options->bond_variables, .inputs = inputs,
                   .coenergy = inputs && options->coenergy};
    DepGraph dg = {0};
    BgSystem *system = system_new(graph, &ctx);
    int status = system ? start_definitions(&ctx, system) : out_of_memory(&ctx);
    if (status == 0) status = start_analysis(&ctx, system);
    if (status == 0) status = collect_definitions(&ctx);
    if (status == 0) status = check_complete(&ctx);
    if (status == 0) status = sort_definitions(&ctx, &dg);
    if (status == 0) status = start_results(&ctx, system);
    if (status == 0) status = inline_all(&ctx, &dg, system);
    if (ctx.out_of_memory)
        bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_EQUATIONS, (BgLoc){graph->file, 0},
                    "out of memory");
    if (status == 0) {
        system->algebraic = ctx.algebraic;
        system->n_algebraic = ctx.n_algebraic;
        ctx.algebraic = NULL;
        ex_pool_forget(graph->pool); /* the memos of the symbolic work: compile makes its own */
    }
    dep_graph_free(&dg);
    ctx_free(&ctx);
    if (status == 0) return system;
    bg_system_free(system);
    return NULL;
}

int bg_system_state_is_algebraic(const BgSystem *system, int s)
{
    ExNodeData data;
    const ExNodeData *d = system->dependent_keep ? ex_node(system->pool, system->dependent_keep[s], &data) : NULL;
    return d && d->op == EX_VAR && d->var == system->graph->states[s].var;
}

int bg_system_n_states(const BgSystem *system)
{
    return system->graph->n_states;
}

const char *bg_system_state_name(const BgSystem *system, int i)
{
    if (i < 0 || i >= system->graph->n_states) return NULL;
    return system->graph->states[i].name;
}

const char *bg_system_var_name(const BgSystem *system, int var)
{
    if (var == system->var_cj) return "cj";
    if (var >= system->var_input0) { /* the analysis form's */
        const BgGraph *graph = system->graph;
        BgVar v = bg_system_var(system, var);
        if (v.kind == BG_VAR_INPUT) return graph->elements[system->input_element[v.index]].id;
        if (v.kind == BG_VAR_COENERGY) return graph->states[v.index].name;
        return graph->elements[system->resistor_element[v.index]].id;
    }
    if (var >= system->var_rate0 && var < system->var_cj)
        return bg_state_rate_name(&system->graph->states[var - system->var_rate0]);
    return bg_var_name(system->graph, var);
}

const char *bg_system_var_name_fn(void *system, int var)
{
    return bg_system_var_name(system, var);
}


