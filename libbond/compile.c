/* Compile: a symbolic system plus numbers becomes a read-only model.
 *
 * Parameters are evaluated in dependency order (after the caller's overrides) and folded into
 * the equations as constants, so what the solver evaluates sees only t, the unknowns, their
 * rates and cj. Its Jacobian is taken symbolically, entry by entry over its structural pattern
 * (the unknowns each equation really depends on), and stored in compressed-column form with
 * every diagonal present, which is what IDA's dense and KLU solvers both need. Of the five
 * kinds of flat tape a model has three: the rates and df/dy's entries (an explicit ODE) or the
 * residual F and the entries of dF/dy + cj dF/dy' (a DAE), and the result row (states, signals
 * and H, reading the parameters unfolded). Evaluating them never touches the pool. What the
 * solver evaluates every step is also compiled to native code when a compiler is there
 * (native.c); it gives the tapes' bits, and the tapes stay as the fallback and for the rows.
 *
 * With runtime parameters (bg_model_compile_runtime) nothing is folded: the tapes and kernels
 * read the parameters from the model's array, the pattern is the unfolded equations', and a
 * few small tapes (the derived parameters, the inits, the checked attributes) let
 * bg_model_set_param change a value. The values are still folded once, only to report what
 * folding finds (an overflow), so such a compile costs about twice a folded one; and the
 * solver's evaluations read parameters a folded model has as constants (on the chain
 * benchmark, 15% slower to simulate): `bond simulate` uses the folded path.
 */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

void bg_model_free(BgModel *model)
{
    if (!model) return;
    bg_free(model->unknown_names);
    bg_free(model->param_names);
    bg_free(model->name_text);
    bg_free(model->params);
    bg_free(model->y0);
    bg_free(model->var_template);
    if (model->column_names && !model->column_text)
        for (int i = 0; i < model->n_columns; i++) bg_free(model->column_names[i]);
    bg_free(model->column_names);
    bg_free(model->column_text);
    ex_tape_free(model->rate_tape);
    ex_tape_free(model->jac_tape);
    ex_tape_free(model->row_tape);
    ex_tape_free(model->audit_tape);
    bg_free(model->audit_jac_columns);
    bg_free(model->audit_var_entry);
    bg_free(model->audit_var_is_rate);
    bg_free(model->jac_colptr);
    bg_free(model->jac_rows);
    bg_free(model->unknown_var);
    bg_free(model->unknown_rate_var);
    bg_free(model->id);
    ex_tape_free(model->residual_tape);
    ex_tape_free(model->dae_jac_tape);
    bg_free(model->jac_const);
    bg_free(model->jac_varying);
    bg_free(model->dae_const_y);
    bg_free(model->dae_const_yp);
    bg_free(model->dae_varying);
    bg_free(model->dae_colptr);
    bg_free(model->dae_rows);
    ex_tape_free(model->switch_tape);
    for (int m = 0; m < model->n_modes; m++) {
        if (model->mode_origin) bg_free(model->mode_origin[m]);
        if (model->mode_file) bg_free(model->mode_file[m]);
    }
    bg_free(model->mode_origin);
    bg_free(model->mode_file);
    for (int i = 0; i < model->n_loc_files; i++) bg_free(model->loc_files[i]);
    bg_free(model->loc_files);
    bg_free(model->quantity_line);
    bg_free(model->quantity_file);
    bg_free(model->mode_line);
    bg_free(model->mode_op);
    bg_native_free(model->native);
    bg_free(model->param_var);
    bg_free(model->param_derived);
    ex_tape_free(model->param_tape);
    ex_tape_free(model->init_tape);
    ex_tape_free(model->check_tape);
    bg_free(model->param_target);
    bg_free(model->init_target);
    for (int k = 0; k < model->n_checks; k++) bg_free(model->check_what[k]);
    bg_free(model->check_what);
    bg_free(model->check_nonzero);
    bg_free(model);
}

/* One compilation in progress: the model being made and what its steps pass on to each other.
 * Each step returns 0 or -1; compile_end frees everything but a finished model. */
typedef struct {
    const BgSystem *system;
    const BgGraph *graph;
    ExPool *pool;
    BgDiags *diags;
    BgModel *model;
    /* Set by the step that ran out of memory; reported once, at the end, at the graph's file. */
    int out_of_memory;
    /* 1: the parameters' values are folded into the equations; 0: they stay the tapes' inputs
     * (runtime parameters), and the two lists below say how each value was made. */
    int fold_values;
    ExNode *param_expr; /* per parameter: its value's expression (the system's pool), or
                         * EX_NONE when it was given as a number */
    int *bind_order;    /* the parameters in the order they were bound (n_bound) */
    int n_bound;

    double *init_value;    /* per graph state: its initial value, overrides applied */
    int8_t *given;         /* per graph state: 1 if the caller set it */
    int *unknown_of_state; /* per graph state: its index in y, -1 if dependent */
    ExNode *fold_map;      /* per parameter variable: its value as a constant */
    ExSubst *fold;         /* the substitution of fold_map, until the equations are folded */
    ExNode *rates;         /* per independent state: dx/dt, folded */
    ExNode *residuals;     /* per unknown: F_i, folded (a DAE) */
    ExNode *row_roots;     /* every graph state, the signals, the element powers and bond
                            * variables when asked, H, P_supply, P_diss */
    ExNode audit_roots[2]; /* P_supply and P_diss, folded */
    ExNode *jac_entries;   /* df/dy's varying entries (explicit), for the native kernels */
    ExNode *dae_entries;   /* the DAE Jacobian's varying entries, likewise */
} Compile;

/* A step out of memory: flagged for compile_end, which reports it once. Returns -1. */
static int ran_out(Compile *c)
{
    c->out_of_memory = 1;
    return -1;
}

/* Line `line` of the graph's file (0: the file as a whole), where compile errors point. */
static BgLoc in_file(const BgGraph *graph, int line)
{
    return (BgLoc){graph->file, line};
}

/* The names of an override's expression: the graph's parameters, and nothing else. */
typedef struct {
    const BgGraph *graph;
    char why[200]; /* why a name was refused, when it was */
} ParamNames;

/* The parameters nearest to name, as " (did you mean 'k'?)", into buf. */
static const char *nearest_param(const BgGraph *graph, const char *name, char *buf,
                                 size_t size)
{
    BgNearest nearest;
    bg_nearest_init(&nearest, name);
    for (int p = 0; p < graph->n_params; p++) bg_nearest_offer(&nearest, graph->params[p].name);
    return bg_nearest_text(&nearest, buf, size);
}

static int resolve_param(void *user, const char *name, ExRefKind kind)
{
    ParamNames *names = user;
    const BgGraph *graph = names->graph;
    int var = kind == EX_REF_NAME ? bg_names_get(graph->names, name) : -1;
    if (var >= 0 && graph->vars[var].kind == BG_VAR_PARAM) return var;
    char near[200];
    if (kind != EX_REF_NAME)
        snprintf(names->why, sizeof names->why, "%s(%s) is not a parameter",
                 kind == EX_REF_EFFORT ? "effort" : "flow", name);
    else if (var >= 0)
        snprintf(names->why, sizeof names->why, "'%s' is not a parameter", name);
    else
        snprintf(names->why, sizeof names->why, "unknown parameter '%s'%s", name,
                 nearest_param(graph, name, near, sizeof near));
    return -1;
}

/* The parameters of an unknown override's model, for its message: all of them when few,
 * else how many. */
static void list_params(const BgGraph *graph, char *buf, size_t size)
{
    enum { LIST_MAX = 12 };
    if (graph->n_params == 0) {
        snprintf(buf, size, "; the model has no parameters");
        return;
    }
    if (graph->n_params > LIST_MAX) {
        snprintf(buf, size, "; the model has %d parameters (bond equations lists them)",
                 graph->n_params);
        return;
    }
    size_t used = (size_t)snprintf(buf, size, "; the parameters are");
    for (int p = 0; p < graph->n_params && used < size; p++)
        used += (size_t)snprintf(buf + used, size - used, "%s %s", p ? "," : "",
                                 graph->params[p].name);
}

/* Overrides in effect while the parameters are bound. */
typedef struct {
    Compile *c;
    ExPool *scratch;         /* the overrides' expressions */
    ExNode *override_expr;   /* per parameter: its override's expression, or EX_NONE */
    int8_t *overridden;      /* per parameter: 1 if the caller set it */
    double *override_value;  /* per parameter: the number it was set to (no expression) */
    int *dep_start, *deps;   /* per parameter, the parameters its value uses */
    int n_deps, deps_capacity;
    int failed, out_of_memory;
} Binding;

static void collect_param(void *user, int var)
{
    Binding *b = user;
    const BgGraph *graph = b->c->graph;
    if (graph->vars[var].kind != BG_VAR_PARAM) return;
    if (bg_grow(&b->deps, &b->deps_capacity, b->n_deps + 1, sizeof *b->deps) < 0) {
        b->out_of_memory = 1;
        return;
    }
    b->deps[b->n_deps++] = (int)graph->vars[var].index;
}

/* A model with runtime parameters recomputes the derived ones when another changes: it keeps
 * the expression each value came from, an override's imported into the system's pool. */
static void keep_param_expr(Binding *b, int p)
{
    Compile *c = b->c;
    ExNode expr = EX_NONE;
    if (b->override_expr && b->override_expr[p] != EX_NONE) {
        expr = ex_import(c->pool, b->scratch, b->override_expr[p], NULL, 0);
        if (expr == EX_NONE) {
            b->failed = 1;
            ran_out(c);
        }
    } else if (!b->overridden[p]) {
        expr = c->graph->params[p].value;
    }
    c->param_expr[p] = expr;
    c->bind_order[c->n_bound++] = p;
}

/* Sets parameter p to its value (an override's or the file's, whose parameters are set). */
static void bind_one(Binding *b, int p)
{
    const BgGraph *graph = b->c->graph;
    BgModel *model = b->c->model;
    const BgParam *param = &graph->params[p];
    double value;
    if (b->override_expr && b->override_expr[p] != EX_NONE)
        value = ex_eval(b->scratch, b->override_expr[p], model->var_template);
    else if (b->overridden[p])
        value = b->override_value[p];
    else
        value = ex_eval(graph->pool, param->value, model->var_template);
    model->params[p] = value;
    model->var_template[param->var] = value;
    if (!b->c->fold_values) keep_param_expr(b, p);
    if (isfinite(value)) return;
    b->failed = 1;
    if (b->overridden[p])
        bg_error_at(b->c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, in_file(graph, 0),
                    "parameter '%s': the value given is %s", param->name,
                    bg_value_text(value).text);
    else
        bg_error_at(b->c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, param->loc,
                    "parameter '%s' evaluates to %s", param->name,
                    bg_value_text(value).text);
}

static int bind_component(void *user, const int *members, int n, int cycle)
{
    Binding *b = user;
    const BgGraph *graph = b->c->graph;
    if (cycle) {
        char path[300];
        size_t used = 0;
        path[0] = '\0';
        for (int i = 0; i < n && used < sizeof path; i++)
            used += (size_t)snprintf(path + used, sizeof path - used, "%s%s", i ? ", " : "",
                                     graph->params[members[i]].name);
        b->failed = 1;
        if (n == 1)
            bg_error_at(b->c->diags, BG_ERR_USAGE, BG_STAGE_COMPILE, in_file(graph, 0),
                        "parameter '%s': its override uses itself", path);
        else
            bg_error_at(b->c->diags, BG_ERR_USAGE, BG_STAGE_COMPILE, in_file(graph, 0),
                        "parameter overrides make a cycle: %s", path);
        return 0;
    }
    if (!b->failed) bind_one(b, members[0]);
    return 0;
}

/* Parses the override expressions and orders the parameters by what their values use. */
static int bind_in_new_order(Binding *b)
{
    const BgGraph *graph = b->c->graph;
    b->dep_start = bg_calloc((size_t)graph->n_params + 1, sizeof *b->dep_start);
    if (!b->dep_start) return -1;
    for (int p = 0; p < graph->n_params && !b->out_of_memory; p++) {
        b->dep_start[p] = b->n_deps;
        if (b->override_expr[p] != EX_NONE) {
            if (ex_visit_vars(b->scratch, b->override_expr[p], collect_param, b) < 0) return -1;
        } else if (!b->overridden[p]) {
            if (ex_visit_vars(graph->pool, graph->params[p].value, collect_param, b) < 0)
                return -1;
        }
    }
    if (b->out_of_memory) return -1;
    b->dep_start[graph->n_params] = b->n_deps;
    BgDepGraph deps = {graph->n_params, b->dep_start, b->deps};
    BgDepVisitor visitor = {.user = b, .component = bind_component};
    return bg_dep_components(&deps, 0, &visitor);
}

/* Reads the overrides into b: numbers, and expressions parsed in b->scratch. */
static int read_overrides(Binding *b, const BgSetting *params, const char *const *exprs,
                          int n_params)
{
    const BgGraph *graph = b->c->graph;
    for (int k = 0; k < n_params; k++) {
        int var = bg_names_get(graph->names, params[k].name);
        if (var < 0 || graph->vars[var].kind != BG_VAR_PARAM) {
            char near[200], known[400];
            nearest_param(graph, params[k].name, near, sizeof near);
            list_params(graph, known, sizeof known);
            b->failed = 1;
            bg_error_at(b->c->diags, BG_ERR_USAGE, BG_STAGE_COMPILE, in_file(graph, 0),
                        "unknown parameter '%s'%s%s%s", params[k].name,
                        var >= 0 ? " (it is not a parameter)" : "", near, known);
            continue;
        }
        int p = graph->vars[var].index;
        b->overridden[p] = 1;
        const char *expr = exprs ? exprs[k] : NULL;
        if (!expr) {
            b->override_value[p] = params[k].value;
            if (b->override_expr) b->override_expr[p] = EX_NONE;
            continue;
        }
        if (!b->override_expr) {
            b->scratch = ex_pool_new();
            b->override_expr = bg_malloc((size_t)graph->n_params * sizeof *b->override_expr);
            if (!b->scratch || !b->override_expr) return -1;
            for (int q = 0; q < graph->n_params; q++) b->override_expr[q] = EX_NONE;
        }
        ParamNames names = {graph, ""};
        ExError err = {0, ""};
        ExNode node = ex_parse(b->scratch, expr, resolve_param, &names, &err);
        if (node == EX_NONE && strcmp(err.message, "out of memory") == 0) return -1;
        b->override_expr[p] = node;
        if (node != EX_NONE) continue;
        b->failed = 1;
        bg_error_at(b->c->diags, BG_ERR_USAGE, BG_STAGE_COMPILE, in_file(graph, 0),
                    "parameter '%s' = '%s': %s (column %d)", params[k].name, expr,
                    names.why[0] ? names.why : err.message, err.column);
    }
    return 0;
}

/* Parameter values in dependency order; overrides replace a value (and its expression). An
 * override by expression may use any parameter, so it may change the order. */
static int bind_params(Compile *c, const BgSetting *params, const char *const *exprs,
                       int n_params)
{
    const BgGraph *graph = c->graph;
    Binding b = {.c = c};
    b.overridden = bg_calloc((size_t)graph->n_params + 1, 1);
    b.override_value = bg_calloc((size_t)graph->n_params + 1, sizeof *b.override_value);
    int status =
        !b.overridden || !b.override_value ? -1 : read_overrides(&b, params, exprs, n_params);
    if (status == 0 && !b.failed) {
        if (b.override_expr)
            status = bind_in_new_order(&b);
        else
            for (int k = 0; k < graph->n_params && !b.failed; k++)
                bind_one(&b, graph->param_order[k]);
    }
    if (status < 0 && !b.failed) ran_out(c);
    ex_pool_free(b.scratch);
    bg_free(b.override_expr);
    bg_free(b.overridden);
    bg_free(b.override_value);
    bg_free(b.dep_start);
    bg_free(b.deps);
    return status < 0 || b.failed ? -1 : 0;
}

/* The first parameter read by an expression whose value is 0: the one to name when a law
 * divides by zero. */
typedef struct {
    const BgGraph *graph;
    const double *values;
    int param; /* -1: none */
} ZeroParam;

static void offer_zero_param(void *user, int var)
{
    ZeroParam *z = user;
    if (z->param >= 0 || var >= z->graph->n_vars || z->graph->vars[var].kind != BG_VAR_PARAM ||
        z->values[var] != 0)
        return;
    z->param = (int)z->graph->vars[var].index;
}

static const BgParam *zero_param(const Compile *c, ExNode node)
{
    ZeroParam z = {c->graph, c->model->var_template, -1};
    if (ex_visit_vars(c->graph->pool, node, offer_zero_param, &z) < 0 || z.param < 0) return NULL;
    return &c->graph->params[z.param];
}

/* Whether param was given in another file than el's (a composite's <set>): then that is where
 * the mistake is. */
static int given_elsewhere(const BgParam *param, const BgElement *el)
{
    return param->loc.file && param->loc.line > 0 && el->loc.file &&
           strcmp(param->loc.file, el->loc.file) != 0;
}

/* A storage law that is 0 divides by zero: said at the element, naming the parameter that is 0
 * if one is; when that parameter was given in another file, said there. */
static int zero_storage_error(Compile *c, const BgElement *el, const char *label, const char *what)
{
    const char *text = el->attr_text[0] ? el->attr_text[0] : "?";
    const BgParam *param = zero_param(c, el->attr[0]);
    if (!param)
        return bg_error_at(c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, el->loc,
                           "%s: %s '%s' is 0: its law divides by it", label, what, text);
    if (!given_elsewhere(param, el))
        return bg_error_at(c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, el->loc,
                           "%s: %s '%s' is 0: its law divides by it (parameter '%s' is 0)", label,
                           what, text, param->name);
    return bg_error_at(c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, param->loc,
                       "parameter '%s' is 0 here, and %s divides by it: %s '%s' (%s:%d)",
                       param->name, label, what, text, el->loc.file, el->loc.line);
}

/* Whether an expression reads anything but parameters (a state, a signal, t, a bond), and
 * whether it reads a parameter. */
typedef struct {
    const BgGraph *graph;
    int reads_more, reads_param;
} ReadsParams;

static void offer_read(void *user, int var)
{
    ReadsParams *r = user;
    if (var < 0 || var >= r->graph->n_vars || r->graph->vars[var].kind != BG_VAR_PARAM)
        r->reads_more = 1;
    else
        r->reads_param = 1;
}

/* An element's attribute that reads only parameters is a number before any run: one that is
 * not finite (1/R1 with R1 = 0) can give no run, so it is said now, at the element, naming the
 * parameter that is 0 if one is. */
static int check_attribute_numbers(Compile *c, const BgElement *el)
{
    const BgGraph *graph = c->graph;
    int failed = 0;
    for (int k = 0; k < el->type->n_attrs && el->attr; k++) {
        if (el->attr[k] == EX_NONE) continue;
        ReadsParams reads = {graph, 0, 0};
        if (ex_visit_vars(graph->pool, el->attr[k], offer_read, &reads) < 0 || reads.reads_more)
            continue;
        double value = ex_eval(graph->pool, el->attr[k], c->model->var_template);
        if (isfinite(value)) continue;
        char label[160], because[300] = "";
        bg_element_label(el, label, sizeof label);
        const BgParam *param = zero_param(c, el->attr[k]);
        if (param && given_elsewhere(param, el))
            snprintf(because, sizeof because, " (parameter '%s' is 0, given at %s:%d)",
                     param->name, param->loc.file, param->loc.line);
        else if (param)
            snprintf(because, sizeof because, " (parameter '%s' is 0)", param->name);
        failed = bg_error_at(c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, el->loc, "%s: %s '%s' is %s%s",
                             label, el->type->attrs[k].name,
                             el->attr_text[k] ? el->attr_text[k] : "?",
                             bg_value_text(value).text, because);
    }
    return failed;
}

/* The linear laws of I and C with the parameters' values: a zero inertance or capacitance is
 * a division by zero in the law (an error that names the element and its expression, rather
 * than rates that are not finite at t = 0), a negative one stores negative energy (a
 * warning: the model may mean it, it is seldom right). */
static int check_storage_values(Compile *c)
{
    const BgGraph *graph = c->graph;
    int failed = 0;
    for (int i = 0; i < graph->n_elements; i++) {
        const BgElement *el = &graph->elements[i];
        if (check_attribute_numbers(c, el) < 0) {
            failed = -1;
            continue;
        }
        if (!el->type->has_state || !el->attr || el->attr[0] == EX_NONE) continue;
        const char *what = el->type->attrs[0].name; /* "inertance" or "capacitance" */
        double value = ex_eval(graph->pool, el->attr[0], c->model->var_template);
        char label[160];
        bg_element_label(el, label, sizeof label);
        if (value == 0)
            failed = zero_storage_error(c, el, label, what);
        else if (value < 0)
            bg_diag_add(c->diags, BG_WARNING, BG_OK, el->loc.file, el->loc.line, BG_STAGE_COMPILE,
                        "%s: %s '%s' is %g: it stores negative energy", label, what,
                        el->attr_text[0] ? el->attr_text[0] : "?", value);
    }
    return failed;
}

/* Initial values of every graph state (c->init_value) with the overrides; c->given says which
 * the caller set. */
static int bind_inits(Compile *c, const BgSetting *inits, int n_inits)
{
    const BgGraph *graph = c->graph;
    int failed = 0;
    for (int s = 0; s < graph->n_states; s++) {
        const BgState *state = &graph->states[s];
        c->init_value[s] = state->init == EX_NONE
                               ? 0.0
                               : ex_eval(graph->pool, state->init, c->model->var_template);
    }
    for (int k = 0; k < n_inits; k++) {
        int var = bg_names_get(graph->names, inits[k].name);
        if (var < 0 || graph->vars[var].kind != BG_VAR_STATE) {
            BgNearest nearest;
            bg_nearest_init(&nearest, inits[k].name);
            for (int s = 0; s < graph->n_states; s++)
                bg_nearest_offer(&nearest, graph->states[s].name);
            char near[200];
            failed = bg_error_at(c->diags, BG_ERR_USAGE, BG_STAGE_COMPILE, in_file(graph, 0),
                                 "unknown state '%s' in initial values%s", inits[k].name,
                                 bg_nearest_text(&nearest, near, sizeof near));
            continue;
        }
        c->init_value[graph->vars[var].index] = inits[k].value;
        c->given[graph->vars[var].index] = 1;
    }
    for (int s = 0; s < graph->n_states && !failed; s++) {
        if (isfinite(c->init_value[s])) continue;
        failed = bg_error_at(
            c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, graph->states[s].loc,
            "initial value of state '%s' is %s", graph->states[s].name,
            bg_value_text(c->init_value[s]).text);
    }
    return failed;
}

typedef struct {
    const BgVar *vars;
    int n_vars; /* the graph's: a system's own variables (an input u_k) come after them */
    const int *unknown_of_state; /* per graph state: its index in y, -1 if dependent */
    int *columns;
    int n_columns, capacity, failed;
} StateDeps;

static void collect_state(void *user, int var)
{
    StateDeps *deps = user;
    if (var >= deps->n_vars || deps->vars[var].kind != BG_VAR_STATE) return;
    int state = deps->unknown_of_state[deps->vars[var].index];
    if (state < 0) return;
    if (bg_grow(&deps->columns, &deps->capacity, deps->n_columns + 1, sizeof(int)) < 0) {
        deps->failed = 1;
        return;
    }
    deps->columns[deps->n_columns++] = state;
}

/* Rows are differentiated in blocks of this many, the pool's memo of derivatives forgotten
 * between blocks: a row shares subexpressions with its neighbours (a chain stage's flow p/L is
 * in three rates), hardly ever with rows far away, and a memo of the whole Jacobian was the
 * peak of the process's memory (64 MiB at 10^5 chain stages) and missed the cache on every
 * lookup. Forgetting changes no result: the derivatives are rebuilt as the same nodes. */
#define DIFF_BLOCK 1024

/* The Jacobian pattern and its entries, in compressed columns, diagonal always present.
 * *varying gets the varying entries' expressions (caller frees), for the native kernels. */
static int build_jacobian(BgModel *model, ExPool *pool, const ExNode *rates, int n_states,
                          const BgVar *vars, int n_vars, const int *unknown_of_state,
                          ExNode **varying)
{
    int status = -1;
    StateDeps deps = {vars, n_vars, unknown_of_state, NULL, 0, 0, 0};
    int *row_start = bg_calloc((size_t)n_states + 1, sizeof(int));
    int *fill = bg_calloc((size_t)n_states + 1, sizeof(int)); /* per column: count, then next */
    ExNode *entries = NULL;
    if (!row_start || !fill) goto done;
    /* rows: the states each rate depends on (CSR), plus the diagonal */
    for (int i = 0; i < n_states; i++) {
        row_start[i] = deps.n_columns;
        if (ex_visit_vars(pool, rates[i], collect_state, &deps) < 0 || deps.failed) goto done;
        int has_diagonal = 0;
        for (int k = row_start[i]; k < deps.n_columns; k++) has_diagonal |= deps.columns[k] == i;
        if (!has_diagonal) {
            if (bg_grow(&deps.columns, &deps.capacity, deps.n_columns + 1, sizeof(int)) < 0)
                goto done;
            deps.columns[deps.n_columns++] = i;
        }
    }
    row_start[n_states] = deps.n_columns;
    /* transpose into columns; rows come out sorted because rows are visited in order */
    for (int k = 0; k < deps.n_columns; k++) fill[deps.columns[k]]++;
    model->jac_colptr = bg_calloc((size_t)n_states + 1, sizeof(int));
    model->jac_rows = bg_calloc((size_t)deps.n_columns + 1, sizeof(int));
    entries = bg_calloc((size_t)deps.n_columns + 1, sizeof(ExNode));
    if (!model->jac_colptr || !model->jac_rows || !entries) goto done;
    for (int c = 0; c < n_states; c++) model->jac_colptr[c + 1] = model->jac_colptr[c] + fill[c];
    memset(fill, 0, (size_t)n_states * sizeof *fill);
    for (int r = 0; r < n_states; r++) {
        if (r % DIFF_BLOCK == 0) ex_pool_forget(pool);
        for (int k = row_start[r]; k < row_start[r + 1]; k++) {
            int c = deps.columns[k];
            int slot = model->jac_colptr[c] + fill[c]++;
            model->jac_rows[slot] = r;
            entries[slot] = ex_diff(pool, rates[r], model->unknown_var[c]);
            if (entries[slot] == EX_NONE) goto done;
        }
    }
    model->jac_nnz = deps.n_columns;
    model->jac_const = bg_calloc((size_t)deps.n_columns + 1, sizeof(double));
    model->jac_varying = bg_malloc(((size_t)deps.n_columns + 1) * sizeof(int));
    if (!model->jac_const || !model->jac_varying) goto done;
    model->n_jac_varying = 0;
    for (int k = 0; k < deps.n_columns; k++) {
        double value;
        if (ex_is_const(pool, entries[k], &value) && isfinite(value))
            model->jac_const[k] = value;
        else {
            model->jac_varying[model->n_jac_varying] = k;
            entries[model->n_jac_varying++] = entries[k]; /* k >= the count: already read */
        }
    }
    model->jac_tape = ex_tape_new(pool, entries, model->n_jac_varying);
    if (model->jac_tape) {
        status = 0;
        *varying = entries;
        entries = NULL;
    }
done:
    bg_free(deps.columns);
    bg_free(row_start);
    bg_free(fill);
    bg_free(entries);
    return status;
}

/* The names in one block: a column per state is no allocation per state. */
static int name_columns(BgModel *model, const BgSystem *system)
{
    const BgGraph *graph = system->graph;
    int n_power = system->element_power ? graph->n_elements : 0;
    int n_bond = system->bond_variable ? 2 * graph->n_bonds : 0;
    model->n_columns =
        1 + graph->n_states + graph->n_signals + n_power + n_bond + BG_AUDIT_COLUMNS;
    model->n_state_columns = graph->n_states;
    model->n_signal_columns = graph->n_signals;
    model->n_power_columns = n_power;
    model->n_bond_columns = n_bond;
    model->column_names = bg_calloc((size_t)model->n_columns, sizeof(char *));
    if (!model->column_names) return -1;
    size_t size = sizeof "t" + sizeof "H" + sizeof "P_supply" + sizeof "P_diss" + sizeof "E_err";
    for (int s = 0; s < graph->n_states; s++) size += strlen(graph->states[s].name) + 1;
    for (int i = 0; i < graph->n_signals; i++) size += strlen(graph->signals[i].name) + 1;
    for (int i = 0; i < n_power; i++) size += sizeof "P_" + strlen(graph->elements[i].id);
    for (int b = 0; b < n_bond / 2; b++) size += 2 * (sizeof "e_" + strlen(graph->bonds[b].id));
    char *text = model->column_text = bg_malloc(size);
    if (!text) return -1;
    int c = 0;
#define PUT_NAME(name)                                    \
    do {                                                  \
        size_t length = strlen(name) + 1;                 \
        memcpy(text, name, length);                       \
        model->column_names[c++] = text;                  \
        text += length;                                   \
    } while (0)
    PUT_NAME("t");
    for (int s = 0; s < graph->n_states; s++) PUT_NAME(graph->states[s].name);
    for (int i = 0; i < graph->n_signals; i++) PUT_NAME(graph->signals[i].name);
#define PUT_PREFIXED(prefix, id)                          \
    do {                                                  \
        size_t length = strlen(id) + 1;                   \
        memcpy(text, prefix, 2);                          \
        memcpy(text + 2, id, length);                     \
        model->column_names[c++] = text;                  \
        text += 2 + length;                               \
    } while (0)
    for (int i = 0; i < n_power; i++) PUT_PREFIXED("P_", graph->elements[i].id);
    for (int b = 0; b < n_bond / 2; b++) {
        PUT_PREFIXED("e_", graph->bonds[b].id);
        PUT_PREFIXED("f_", graph->bonds[b].id);
    }
#undef PUT_PREFIXED
    PUT_NAME("H");
    PUT_NAME("P_supply");
    PUT_NAME("P_diss");
    PUT_NAME("E_err");
#undef PUT_NAME
    return 0;
}

/* The names of the unknowns and the parameters, for the accessors below. */
static int name_unknowns(BgModel *model, const BgGraph *graph, const int *unknown_of_state)
{
    model->n_params = graph->n_params;
    model->unknown_names = bg_calloc((size_t)model->n_unknowns + 1, sizeof(char *));
    model->param_names = bg_calloc((size_t)graph->n_params + 1, sizeof(char *));
    if (!model->unknown_names || !model->param_names) return -1;
    /* a state's name is its column's (column 1 + s, after t) */
    for (int st = 0; st < graph->n_states; st++)
        if (unknown_of_state[st] >= 0)
            model->unknown_names[unknown_of_state[st]] = model->column_names[1 + st];
    size_t size = 1;
    for (int i = model->n_states; i < model->n_unknowns; i++)
        size += strlen(bg_var_name(graph, model->unknown_var[i])) + 1;
    for (int p = 0; p < graph->n_params; p++) size += strlen(graph->params[p].name) + 1;
    char *text = model->name_text = bg_malloc(size);
    if (!text) return -1;
    for (int i = model->n_states; i < model->n_unknowns; i++) {
        /* bg_var_name may make the name in a ring of buffers: copied at once */
        const char *name = bg_var_name(graph, model->unknown_var[i]);
        size_t length = strlen(name) + 1;
        memcpy(text, name, length);
        model->unknown_names[i] = text;
        text += length;
    }
    for (int p = 0; p < graph->n_params; p++) {
        size_t length = strlen(graph->params[p].name) + 1;
        memcpy(text, graph->params[p].name, length);
        model->param_names[p] = text;
        text += length;
    }
    return 0;
}

/* The file of the quantity before: files come in runs (a part's objects are together). */
typedef struct {
    BgModel *model;
    const char *last_file;
    uint16_t last_index;
} LocFiles;

/* Quantity q is written at loc: its line, and its file among the model's few. 0, or -1 when
 * out of memory. */
static int put_quantity_loc(LocFiles *files, int q, BgLoc loc)
{
    BgModel *model = files->model;
    model->quantity_line[q] = loc.line;
    model->quantity_file[q] = BG_NO_LOC_FILE;
    if (!loc.file) return 0;
    if (loc.file == files->last_file) {
        model->quantity_file[q] = files->last_index;
        return 0;
    }
    int f = 0;
    while (f < model->n_loc_files && strcmp(model->loc_files[f], loc.file) != 0) f++;
    if (f == model->n_loc_files) {
        if (f >= (int)BG_NO_LOC_FILE) return 0; /* more files than a message needs told apart */
        char **grown = bg_realloc(model->loc_files, (size_t)(f + 1) * sizeof *grown);
        if (!grown) return -1;
        model->loc_files = grown;
        if (!(grown[f] = bg_strdup(loc.file))) return -1;
        model->n_loc_files++;
    }
    model->quantity_file[q] = files->last_index = (uint16_t)f;
    files->last_file = loc.file;
    return 0;
}

/* Where the columns and the algebraic unknowns were written (model.h). Element files are few
 * and consecutive, so the file search is short. */
static int locate_quantities(BgModel *model, const BgSystem *system)
{
    const BgGraph *graph = system->graph;
    const BgLoc none = {NULL, 0};
    int n_power = system->element_power ? graph->n_elements : 0;
    size_t n = (size_t)model->n_columns + (size_t)(model->n_unknowns - model->n_states);
    model->quantity_line = bg_malloc(n * sizeof *model->quantity_line);
    model->quantity_file = bg_malloc(n * sizeof *model->quantity_file);
    if (!model->quantity_line || !model->quantity_file) return -1;
    LocFiles files = {model, NULL, 0};
    int q = 0, failed = put_quantity_loc(&files, q++, none); /* t */
    for (int s = 0; s < graph->n_states; s++)
        failed |= put_quantity_loc(&files, q++, graph->states[s].loc);
    for (int i = 0; i < graph->n_signals; i++)
        failed |= put_quantity_loc(&files, q++, graph->signals[i].loc);
    for (int i = 0; i < n_power; i++) failed |= put_quantity_loc(&files, q++, graph->elements[i].loc);
    for (int k = 0; k < model->n_bond_columns; k++)
        failed |= put_quantity_loc(&files, q++, graph->bonds[k / 2].loc);
    for (int k = 0; k < BG_AUDIT_COLUMNS; k++) failed |= put_quantity_loc(&files, q++, none);
    for (int i = model->n_states; i < model->n_unknowns; i++) {
        int var = model->unknown_var[i];
        BgLoc loc = none;
        if (var >= 0 && var < graph->n_vars) {
            BgVar v = graph->vars[var];
            if (v.kind == BG_VAR_EFFORT || v.kind == BG_VAR_FLOW) loc = graph->bonds[v.index].loc;
            else if (v.kind == BG_VAR_SIGNAL) loc = graph->signals[v.index].loc;
            else if (v.kind == BG_VAR_STATE) loc = graph->states[v.index].loc;
        }
        failed |= put_quantity_loc(&files, q++, loc);
    }
    return failed ? -1 : 0;
}

static BgLoc quantity_loc(const BgModel *model, size_t q)
{
    BgLoc loc = {NULL, 0};
    if (!model->quantity_line) return loc;
    loc.line = model->quantity_line[q];
    if (model->quantity_file[q] != BG_NO_LOC_FILE) loc.file = model->loc_files[model->quantity_file[q]];
    return loc;
}

BgLoc bg_model_column_loc(const BgModel *model, int column)
{
    if (column < 0 || column >= model->n_columns) return (BgLoc){NULL, 0};
    return quantity_loc(model, (size_t)column);
}

int bg_model_unknown_column(const BgModel *model, int unknown)
{
    if (unknown < 0 || unknown >= model->n_states) return -1;
    /* a state's name is its column's own text (name_unknowns) */
    for (int c = 1; c < model->n_columns; c++)
        if (model->column_names[c] == model->unknown_names[unknown]) return c;
    return -1;
}

BgLoc bg_model_unknown_loc(const BgModel *model, int unknown)
{
    if (unknown < 0 || unknown >= model->n_unknowns || !model->quantity_line)
        return (BgLoc){NULL, 0};
    if (unknown < model->n_states) return bg_model_column_loc(model, bg_model_unknown_column(model, unknown));
    return quantity_loc(model, (size_t)model->n_columns + (size_t)(unknown - model->n_states));
}

typedef struct {
    const int *column_of_var; /* -1 unless the var is an unknown or an unknown's rate */
    int *mark;                /* per column: last row that collected it */
    int row;
    int *columns;
    int n_columns, capacity, failed;
} ColumnDeps;

static void collect_column(void *user, int var)
{
    ColumnDeps *deps = user;
    int column = deps->column_of_var[var];
    if (column < 0 || deps->mark[column] == deps->row) return;
    deps->mark[column] = deps->row;
    if (bg_grow(&deps->columns, &deps->capacity, deps->n_columns + 1, sizeof(int)) < 0) {
        deps->failed = 1;
        return;
    }
    deps->columns[deps->n_columns++] = column;
}

/* Entry (r, c) of dF/dy + cj dF/dy': *entry its expression, or EX_NONE when both parts fold to
 * constants, which then go to dae_const_y and dae_const_yp at slot. 0, or -1 out of memory. */
static int dae_entry(BgModel *model, ExPool *pool, ExNode residual, int c, ExNode cj, int slot,
                     ExNode *entry)
{
    int rate_var = model->unknown_rate_var[c];
    ExNode d_y = ex_diff(pool, residual, model->unknown_var[c]);
    ExNode d_yp = rate_var >= 0 ? ex_diff(pool, residual, rate_var) : ex_const(pool, 0);
    double value_y, value_yp;
    if (ex_is_const(pool, d_y, &value_y) && ex_is_const(pool, d_yp, &value_yp) &&
        isfinite(value_y) && isfinite(value_yp)) {
        model->dae_const_y[slot] = value_y;
        model->dae_const_yp[slot] = value_yp;
        *entry = EX_NONE; /* constant: evaluated once, by bg_work_dae_jacobian */
        return 0;
    }
    *entry = rate_var >= 0 ? ex_add(pool, d_y, ex_mul(pool, cj, d_yp)) : d_y;
    return *entry == EX_NONE ? -1 : 0;
}

/* The DAE Jacobian dF/dy + cj dF/dy': pattern in compressed columns with every diagonal, and
 * one expression per entry. *varying gets the varying entries' expressions (caller frees), for
 * the native kernels. 0, or -1 out of memory. */
static int build_dae_jacobian(BgModel *model, ExPool *pool, const ExNode *residuals, int n_vars,
                              ExNode **varying)
{
    int n = model->n_unknowns, status = -1;
    int *column_of_var = bg_malloc(((size_t)n_vars + 1) * sizeof(int));
    int *mark = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *row_start = bg_calloc((size_t)n + 1, sizeof(int));
    int *count = bg_calloc((size_t)n + 1, sizeof(int));
    int *fill = bg_calloc((size_t)n + 1, sizeof(int));
    ExNode *entries = NULL;
    ColumnDeps deps = {column_of_var, mark, 0, NULL, 0, 0, 0};
    if (!column_of_var || !mark || !row_start || !count || !fill) goto done;
    /* rows: the unknowns each residual reads, through y or y' (CSR), diagonal first */
    for (int v = 0; v < n_vars; v++) column_of_var[v] = -1;
    for (int j = 0; j < n; j++) {
        mark[j] = -1;
        column_of_var[model->unknown_var[j]] = j;
        if (model->unknown_rate_var[j] >= 0) column_of_var[model->unknown_rate_var[j]] = j;
    }
    ExNode cj = ex_var(pool, model->var_cj);
    for (int i = 0; i < n; i++) {
        deps.row = i;
        row_start[i] = deps.n_columns;
        collect_column(&deps, model->unknown_var[i]);
        if (ex_visit_vars(pool, residuals[i], collect_column, &deps) < 0 || deps.failed) goto done;
    }
    row_start[n] = deps.n_columns;
    /* transpose into columns, each entry made as its row is visited */
    for (int k = 0; k < deps.n_columns; k++) count[deps.columns[k]]++;
    model->dae_colptr = bg_calloc((size_t)n + 1, sizeof(int));
    model->dae_rows = bg_calloc((size_t)deps.n_columns + 1, sizeof(int));
    entries = bg_calloc((size_t)deps.n_columns + 1, sizeof(ExNode));
    model->dae_const_y = bg_calloc((size_t)deps.n_columns + 1, sizeof(double));
    model->dae_const_yp = bg_calloc((size_t)deps.n_columns + 1, sizeof(double));
    model->dae_varying = bg_malloc(((size_t)deps.n_columns + 1) * sizeof(int));
    if (!model->dae_colptr || !model->dae_rows || !entries || cj == EX_NONE ||
        !model->dae_const_y || !model->dae_const_yp || !model->dae_varying)
        goto done;
    for (int c = 0; c < n; c++) model->dae_colptr[c + 1] = model->dae_colptr[c] + count[c];
    for (int r = 0; r < n; r++) {
        if (r % DIFF_BLOCK == 0) ex_pool_forget(pool);
        for (int k = row_start[r]; k < row_start[r + 1]; k++) {
            int c = deps.columns[k];
            int slot = model->dae_colptr[c] + fill[c]++;
            model->dae_rows[slot] = r;
            if (dae_entry(model, pool, residuals[r], c, cj, slot, &entries[slot]) < 0) goto done;
        }
    }
    /* the varying entries to the front, for the tape */
    model->dae_nnz = deps.n_columns;
    model->n_dae_varying = 0;
    for (int k = 0; k < deps.n_columns; k++)
        if (entries[k] != EX_NONE) {
            model->dae_varying[model->n_dae_varying] = k;
            entries[model->n_dae_varying++] = entries[k];
        }
    model->dae_jac_tape = ex_tape_new(pool, entries, model->n_dae_varying);
    if (model->dae_jac_tape) {
        status = 0;
        *varying = entries;
        entries = NULL;
    }
done:
    bg_free(column_of_var);
    bg_free(mark);
    bg_free(row_start);
    bg_free(count);
    bg_free(fill);
    bg_free(deps.columns);
    bg_free(entries);
    return status;
}

/* Index 1 needs the matrix of dF/dy' (differential columns) and dF/dz (algebraic columns) to
 * be regular. Structurally: every row must be matched to a column it depends on (a maximum
 * bipartite matching, greedy then augmenting paths). Unmatched rows name their elements. */
typedef struct {
    const BgModel *model;
    const int *column_of_var; /* rate var of a differential unknown, or an algebraic unknown */
    ExPool *pool;
    ExNode row;
    int *edges;
    int n_edges, capacity, failed;
} StructureScan;

/* An edge only where the row really depends on the variable: x - (x + p) names x but does not
 * determine it (its derivative folds to 0), which is how a hidden constraint shows. */
static void collect_structure(void *user, int var)
{
    StructureScan *scan = user;
    int column = scan->column_of_var[var];
    if (column < 0) return;
    double slope;
    ExNode derivative = ex_diff(scan->pool, scan->row, var);
    if (derivative == EX_NONE) {
        scan->failed = 1;
        return;
    }
    if (ex_is_const(scan->pool, derivative, &slope) && slope == 0) return;
    if (bg_grow(&scan->edges, &scan->capacity, scan->n_edges + 1, sizeof(int)) < 0) {
        scan->failed = 1;
        return;
    }
    scan->edges[scan->n_edges++] = column;
}

/* A matching of rows to columns, and the arrays of the search for augmenting paths. */
typedef struct {
    int n;
    const int *start, *edges;   /* row i's columns: edges[start[i] .. start[i + 1] - 1] */
    int *row_of, *column_of;    /* the matching: -1 where free */
    int *visited;               /* per row: 1 + the row whose search last reached it */
    int *stack, *edge_at, *via; /* per level of the path: its row, next edge, column taken */
} Matching;

/* Each row takes its first free column. */
static void match_greedily(Matching *m)
{
    for (int i = 0; i < m->n; i++)
        for (int k = m->start[i]; k < m->start[i + 1] && m->column_of[i] < 0; k++) {
            int j = m->edges[k];
            if (m->row_of[j] < 0) {
                m->row_of[j] = i;
                m->column_of[i] = j;
            }
        }
}

/* Looks for an augmenting path from the free row i (depth first, without recursion) and flips
 * it: 1 if row i is matched now, 0 if there is no such path. */
static int match_by_path(Matching *m, int i)
{
    int top = 0, found = -1;
    m->stack[top] = i;
    m->edge_at[top] = m->start[i];
    m->visited[i] = i + 1;
    while (top >= 0 && found < 0) {
        int row = m->stack[top];
        if (m->edge_at[top] >= m->start[row + 1]) {
            top--;
            continue;
        }
        int j = m->edges[m->edge_at[top]++];
        m->via[top] = j;
        if (m->row_of[j] < 0) {
            found = top;
            break;
        }
        int next = m->row_of[j];
        if (m->visited[next] == i + 1) continue;
        m->visited[next] = i + 1;
        top++;
        m->stack[top] = next;
        m->edge_at[top] = m->start[next];
    }
    if (found < 0) return 0;
    for (int level = found; level >= 0; level--) {
        int row = m->stack[level], j = m->via[level];
        m->row_of[j] = row;
        m->column_of[row] = j;
    }
    return 1;
}

/* The equation of unknown i matches no unknown: named, with its element if it has one. */
static void report_unmatched(const BgModel *model, const BgSystem *system, int i, BgDiags *diags)
{
    const BgGraph *graph = system->graph;
    const char *name = bg_var_name(graph, model->unknown_var[i]);
    int element = i < model->n_states ? -1 : system->algebraic[i - model->n_states].element;
    char label[160] = "";
    if (element >= 0) bg_element_label(&graph->elements[element], label, sizeof label);
    BgLoc at = element >= 0 ? graph->elements[element].loc : in_file(graph, 0);
    bg_error_at(diags, BG_ERR_SOLVER, BG_STAGE_COMPILE, at,
                "the DAE is singular or of higher index: the equation for %s%s%s%s cannot be "
                "matched to an unknown it determines (a hidden constraint among the states, or a "
                "law that does not involve its output)",
                name, element >= 0 ? " (" : "", label, element >= 0 ? ")" : "");
}

/* 0 with *n_unmatched the rows that match no column (each reported), or -1 out of memory. */
static int check_structure(const BgModel *model, const BgSystem *system, ExPool *pool,
                           const ExNode *residuals, BgDiags *diags, int *n_unmatched)
{
    int n = model->n_unknowns, status = -1;
    *n_unmatched = 0;
    int *column_of_var = bg_malloc(((size_t)system->n_vars + 1) * sizeof(int));
    int *start = bg_calloc((size_t)n + 1, sizeof(int));
    int *row_of = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *column_of = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *visited = bg_calloc((size_t)n + 1, sizeof(int));
    int *stack = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *edge_at = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *via = bg_malloc(((size_t)n + 1) * sizeof(int));
    StructureScan scan = {model, column_of_var, pool, EX_NONE, NULL, 0, 0, 0};
    if (!column_of_var || !start || !row_of || !column_of || !visited || !stack || !edge_at || !via)
        goto done;
    for (int v = 0; v < system->n_vars; v++) column_of_var[v] = -1;
    for (int j = 0; j < n; j++) {
        int var =
            model->unknown_rate_var[j] >= 0 ? model->unknown_rate_var[j] : model->unknown_var[j];
        column_of_var[var] = j;
        row_of[j] = column_of[j] = -1;
    }
    for (int i = 0; i < n; i++) {
        start[i] = scan.n_edges;
        scan.row = residuals[i];
        if (ex_visit_vars(pool, residuals[i], collect_structure, &scan) < 0 || scan.failed)
            goto done;
    }
    start[n] = scan.n_edges;
    Matching matching = {n, start, scan.edges, row_of, column_of, visited, stack, edge_at, via};
    match_greedily(&matching);
    for (int i = 0; i < n; i++) {
        if (column_of[i] >= 0 || match_by_path(&matching, i)) continue;
        (*n_unmatched)++;
        report_unmatched(model, system, i, diags);
    }
    status = 0;
done:
    bg_free(column_of_var);
    bg_free(start);
    bg_free(row_of);
    bg_free(column_of);
    bg_free(visited);
    bg_free(stack);
    bg_free(edge_at);
    bg_free(via);
    bg_free(scan.edges);
    return status;
}

/* A user's initial value for a state in derivative causality must agree with the value the
 * other states give it; the file's own init is only a guess (a warning if it disagrees). */
static int check_dependent_inits(Compile *c)
{
    const BgGraph *graph = c->graph;
    const BgSystem *system = c->system;
    BgModel *model = c->model;
    int failed = 0;
    for (int s = 0; s < graph->n_states; s++) {
        if (system->dependent_full[s] == EX_NONE) continue;
        /* a state kept as an algebraic unknown: its init is the solver's first guess */
        if (bg_system_state_is_algebraic(system, s)) continue;
        ExNode value = ex_subst_apply(c->fold, system->dependent_full[s]);
        if (value == EX_NONE) return ran_out(c);
        double *vars = model->var_template; /* t = 0, independent states at their y0 */
        vars[graph->var_time] = 0;
        for (int i = 0; i < model->n_states; i++) vars[model->unknown_var[i]] = model->y0[i];
        double derived = ex_eval(graph->pool, value, vars);
        for (int i = 0; i < model->n_states; i++) vars[model->unknown_var[i]] = 0;
        const BgState *state = &graph->states[s];
        const BgElement *element = &graph->elements[state->element];
        int slot = bg_type_attr_index(element->type, "init");
        int init_in_file = slot >= 0 && element->attr_text[slot];
        double wanted = c->init_value[s];
        int given = c->given[s];
        if (!(given || init_in_file) || fabs(wanted - derived) <= 1e-9 * (1 + fabs(derived)))
            continue;
        char label[160];
        bg_element_label(element, label, sizeof label);
        bg_diag_add(c->diags, given ? BG_ERROR : BG_WARNING, BG_ERR_USAGE, element->loc.file,
                    element->loc.line, BG_STAGE_COMPILE,
                    "initial value %s = %.17g is inconsistent: %s is in derivative causality, so "
                    "its state follows from the others (%s = %.17g at t = 0)%s",
                    state->name, wanted, label, state->name, derived,
                    given ? "" : "; the file's init is ignored");
        if (given) failed = -1;
    }
    return failed;
}

/* Binding: every tape reads the unknowns from y, their rates from y', t and cj from the solver's
 * own numbers, and the row tape the parameters from the model's (the others have them folded).
 * A tape that reads anything else keeps the model on the path through an array of every
 * variable (not expected, and still correct). Sources says where each variable is read. */
typedef struct {
    const BgGraph *graph;
    const BgSystem *system; /* the rates and cj are its variables */
    const int *unknown_of_state;
    const int *algebraic_var; /* the algebraic unknowns' variables, sorted */
    const int *algebraic_index; /* and their indices in y, in the same order */
    int n_algebraic;
    int n_modes; /* variables after the system's: the modes, read after the parameters */
} Sources;

static int source_of(void *user, int var, int32_t *index)
{
    const Sources *where = user;
    const BgGraph *graph = where->graph;
    *index = 0;
    if (var >= where->system->n_vars && var < where->system->n_vars + where->n_modes) {
        *index = graph->n_params + (var - where->system->n_vars);
        return BG_SRC_P;
    }
    if (var < 0 || var >= where->system->n_vars) return -1;
    if (var == graph->var_time) return BG_SRC_T;
    if (var == where->system->var_cj) return BG_SRC_CJ;
    const BgVar v = bg_system_var(where->system, var);
    int unknown;
    switch (v.kind) {
    case BG_VAR_PARAM: *index = (int32_t)v.index; return BG_SRC_P;
    case BG_VAR_STATE:
    case BG_VAR_RATE:
        unknown = where->unknown_of_state[v.index];
        if (unknown >= 0) {
            *index = unknown;
            return v.kind == BG_VAR_STATE ? BG_SRC_Y : BG_SRC_YP;
        }
        /* a dependent state is an expression, never read, unless it is an algebraic unknown */
        if (v.kind == BG_VAR_RATE) return -1;
        /* fall through */
    default: { /* an algebraic unknown, found by bisection */
        int lo = 0, hi = where->n_algebraic;
        while (lo < hi) {
            int mid = lo + (hi - lo) / 2;
            if (where->algebraic_var[mid] < var) lo = mid + 1;
            else hi = mid;
        }
        if (lo == where->n_algebraic || where->algebraic_var[lo] != var) return -1;
        *index = where->algebraic_index[lo];
        return BG_SRC_Y;
    }
    }
}

static int compare_pairs(const void *a, const void *b)
{
    const int *x = a, *y = b;
    return (x[0] > y[0]) - (x[0] < y[0]);
}

/* The model's tapes, NULL where its form has none. */
#define N_TAPE_KINDS 7
static void list_tapes(const BgModel *model, ExTape *tapes[N_TAPE_KINDS])
{
    tapes[0] = model->rate_tape;
    tapes[1] = model->jac_tape;
    tapes[2] = model->row_tape;
    tapes[3] = model->residual_tape;
    tapes[4] = model->dae_jac_tape;
    tapes[5] = model->audit_tape;
    tapes[6] = model->switch_tape;
}

/* Binds the tapes when every one of them can be: 0 (bound or not), or -1 out of memory. */
static int bind_tapes(BgModel *model, const BgGraph *graph, const BgSystem *system,
                      const int *unknown_of_state)
{
    int n_algebraic = system->n_algebraic;
    int *pairs = bg_malloc(((size_t)n_algebraic + 1) * 2 * sizeof *pairs);
    int *algebraic_var = bg_malloc(((size_t)n_algebraic + 1) * sizeof *algebraic_var);
    int *algebraic_index = bg_malloc(((size_t)n_algebraic + 1) * sizeof *algebraic_index);
    if (!pairs || !algebraic_var || !algebraic_index) {
        bg_free(pairs);
        bg_free(algebraic_var);
        bg_free(algebraic_index);
        return -1;
    }
    for (int k = 0; k < n_algebraic; k++) {
        pairs[2 * k] = system->algebraic[k].var;
        pairs[2 * k + 1] = model->n_states + k;
    }
    qsort(pairs, (size_t)n_algebraic, 2 * sizeof *pairs, compare_pairs);
    for (int k = 0; k < n_algebraic; k++) {
        algebraic_var[k] = pairs[2 * k];
        algebraic_index[k] = pairs[2 * k + 1];
    }
    bg_free(pairs);
    Sources where = {graph,           system,      unknown_of_state, algebraic_var,
                     algebraic_index, n_algebraic, model->n_modes};
    ExTape *tapes[N_TAPE_KINDS];
    list_tapes(model, tapes);
    int bindable = 1;
    for (int t = 0; t < N_TAPE_KINDS; t++)
        if (tapes[t] && !ex_tape_can_bind(tapes[t], source_of, &where)) bindable = 0;
    int status = 0;
    for (int t = 0; t < N_TAPE_KINDS && bindable && status == 0; t++)
        if (tapes[t] && ex_tape_bind(tapes[t], source_of, &where) < 0) status = -1;
    bg_free(algebraic_var);
    bg_free(algebraic_index);
    if (status < 0 || !bindable) return status;
    model->bound = 1;
    bg_free(model->var_template);
    model->var_template = NULL;
    return 0;
}

/* Kernels from the expressions of specs, reading what the bound tapes read. */
static BgNative *build_from_nodes(BgModel *model, const ExPool *pool, const BgKernelSpec *specs)
{
    int n_vars = model->n_vars;
    BgInput *inputs = bg_malloc(((size_t)n_vars + 1) * sizeof *inputs);
    if (!inputs) {
        snprintf(model->native_why, sizeof model->native_why, "out of memory");
        return NULL;
    }
    /* as bind_tapes maps them; being bound, the roots read no other variable */
    for (int v = 0; v < n_vars; v++) inputs[v] = (BgInput){BG_IN_CONST, 0, NAN};
    for (int i = 0; i < model->n_unknowns; i++) {
        inputs[model->unknown_var[i]] = (BgInput){BG_IN_Y, i, 0};
        if (model->unknown_rate_var[i] >= 0)
            inputs[model->unknown_rate_var[i]] = (BgInput){BG_IN_YP, i, 0};
    }
    inputs[model->var_time] = (BgInput){BG_IN_T, 0, 0};
    /* runtime parameters are read from the array: one kernel text serves every value */
    for (int p = 0; p < model->n_params; p++)
        if (model->param_var[p] >= 0 && model->param_var[p] < n_vars)
            inputs[model->param_var[p]] = (BgInput){BG_IN_P, p, 0};
    if (model->var_cj >= 0 && model->var_cj < n_vars) inputs[model->var_cj] = (BgInput){BG_IN_CJ, 0, 0};
    for (int m = 0; m < model->n_modes; m++) /* after the parameters in the run's array */
        inputs[n_vars - model->n_modes + m] = (BgInput){BG_IN_P, model->n_params + m, 0};
    BgNative *native = bg_native_build(pool, specs, 3, inputs, n_vars, model->native_why,
                                       sizeof model->native_why);
    bg_free(inputs);
    return native;
}

/* Native kernels of what the solver evaluates every step, from the roots its tapes were made of
 * and reading what the bound tapes read. Never an error: without native code (no compiler,
 * BG_NATIVE=0, too large, out of memory) the tapes do the work and native_why says why. */
static void build_native(BgModel *model, const ExPool *pool, const ExNode *rates,
                         const ExNode *residuals, const ExNode *jac_entries,
                         const ExNode *dae_entries, const ExNode *audit_roots)
{
    if (!model->bound || model->n_unknowns == 0) {
        snprintf(model->native_why, sizeof model->native_why, "%s",
                 model->bound ? "no unknowns" : "tapes not bound to the solver's arrays");
        return;
    }
    BgKernelSpec specs[3];
    const ExTape *tapes[3];
    if (model->explicit_ode) {
        specs[0] = (BgKernelSpec){"rates", rates, model->n_states};
        specs[1] = (BgKernelSpec){"jacobian", jac_entries, model->n_jac_varying};
        tapes[0] = model->rate_tape, tapes[1] = model->jac_tape;
    } else {
        specs[0] = (BgKernelSpec){"residual", residuals, model->n_unknowns};
        specs[1] = (BgKernelSpec){"dae jacobian", dae_entries, model->n_dae_varying};
        tapes[0] = model->residual_tape, tapes[1] = model->dae_jac_tape;
    }
    specs[2] = (BgKernelSpec){"energy audit", audit_roots, 2};
    tapes[2] = model->audit_tape;
    /* the tapes hold the same operations, each once per tape, as native.c counts them: a model
     * too large is declined here, before the generator's per-node arrays over the whole pool */
    long statements = 0;
    for (int k = 0; k < 3; k++) statements += ex_tape_n_instructions(tapes[k]) + specs[k].n_roots;
    if (statements > BG_NATIVE_MAX_STATEMENTS) {
        /* too long as one statement per node: from the tapes, whose repeating runs (a big
         * model's many equal stages) become loops; the explicit rates subtract y' themselves,
         * the residual in one pass */
        const int subtract[3] = {model->explicit_ode, 0, 0};
        model->native = bg_native_build_tapes(tapes, subtract, 3, model->native_why,
                                              sizeof model->native_why);
        model->rate_kernel_minus = model->native && model->explicit_ode;
    } else {
        model->native = build_from_nodes(model, pool, specs);
    }
    if (!model->native) return;
    model->audit_kernel = bg_native_kernel(model->native, 2);
    if (model->explicit_ode) {
        model->rate_kernel = bg_native_kernel(model->native, 0);
        model->jac_kernel = bg_native_kernel(model->native, 1);
    } else {
        model->residual_kernel = bg_native_kernel(model->native, 0);
        model->dae_jac_kernel = bg_native_kernel(model->native, 1);
    }
}

/* ---- The steps of bg_model_compile ---- */

/* The model's arrays, sized: y = (independent states, algebraic unknowns). */
static int start_model(Compile *c)
{
    const BgSystem *system = c->system;
    const BgGraph *graph = c->graph;
    int n_graph_states = graph->n_states;
    BgModel *model = c->model = bg_calloc(1, sizeof *model);
    if (!model) return ran_out(c);
    int n_states = 0;
    for (int s = 0; s < n_graph_states; s++) n_states += system->dependent_full[s] == EX_NONE;
    int n_unknowns = n_states + system->n_algebraic;
    model->n_states = n_states;
    model->n_unknowns = n_unknowns;
    model->n_vars = system->n_vars;
    model->var_time = graph->var_time;
    model->var_cj = system->var_cj;
    model->explicit_ode = !system->implicit;
    model->params = bg_calloc((size_t)graph->n_params + 1, sizeof(double));
    model->y0 = bg_calloc((size_t)n_unknowns + 1, sizeof(double));
    model->var_template = bg_calloc((size_t)system->n_vars + 1, sizeof(double));
    model->unknown_var = bg_calloc((size_t)n_unknowns + 1, sizeof(int));
    model->unknown_rate_var = bg_calloc((size_t)n_unknowns + 1, sizeof(int));
    model->id = bg_calloc((size_t)n_unknowns + 1, sizeof(double));
    c->init_value = bg_calloc((size_t)n_graph_states + 1, sizeof(double));
    c->given = bg_calloc((size_t)n_graph_states + 1, 1);
    model->params_runtime = !c->fold_values;
    model->param_var = bg_malloc(((size_t)graph->n_params + 1) * sizeof(int));
    c->param_expr = bg_malloc(((size_t)graph->n_params + 1) * sizeof(ExNode));
    c->bind_order = bg_malloc(((size_t)graph->n_params + 1) * sizeof(int));
    if (!model->params || !model->y0 || !model->var_template || !model->unknown_var ||
        !model->unknown_rate_var || !model->id || !c->init_value || !c->given ||
        !model->param_var || !c->param_expr || !c->bind_order)
        return ran_out(c);
    for (int p = 0; p < graph->n_params; p++) {
        model->param_var[p] = graph->params[p].var;
        c->param_expr[p] = EX_NONE;
    }
    return 0;
}

/* y: the independent states in file order (at their initial values), then the algebraic
 * unknowns (guess 0). */
static int order_unknowns(Compile *c)
{
    const BgSystem *system = c->system;
    const BgGraph *graph = c->graph;
    BgModel *model = c->model;
    c->unknown_of_state = bg_malloc(((size_t)graph->n_states + 1) * sizeof(int));
    if (!c->unknown_of_state) return ran_out(c);
    int i = 0;
    for (int s = 0; s < graph->n_states; s++) {
        c->unknown_of_state[s] = system->dependent_full[s] == EX_NONE ? i : -1;
        if (system->dependent_full[s] != EX_NONE) continue;
        model->unknown_var[i] = graph->states[s].var;
        model->unknown_rate_var[i] = system->var_rate0 + s;
        model->id[i] = 1;
        model->y0[i] = c->init_value[s];
        i++;
    }
    for (int k = 0; k < system->n_algebraic; k++, i++) {
        model->unknown_var[i] = system->algebraic[k].var;
        model->unknown_rate_var[i] = -1;
        /* a state kept as an algebraic unknown starts from its init: Newton's first guess */
        BgVar v = graph->vars[system->algebraic[k].var];
        if (v.kind == BG_VAR_STATE) model->y0[i] = c->init_value[v.index];
    }
    return 0;
}

/* ---- Runtime parameters: what bg_model_set_param evaluates ---- */

/* The tapes of bg_model_set_param read the parameters (params[]) and nothing else. */
static int param_source(void *user, int var, int32_t *index)
{
    const BgGraph *graph = user;
    if (var < 0 || var >= graph->n_vars || graph->vars[var].kind != BG_VAR_PARAM) return -1;
    *index = (int32_t)graph->vars[var].index;
    return BG_SRC_P;
}

/* *tape: the n roots, bound to the parameters; NULL without roots. 0, or -1 out of memory. */
static int new_param_tape(Compile *c, const ExNode *roots, int n, ExTape **tape)
{
    *tape = NULL;
    if (n == 0) return 0;
    *tape = ex_tape_new(c->pool, roots, n);
    if (!*tape || ex_tape_bind(*tape, param_source, (void *)c->graph) < 0) return ran_out(c);
    return 0;
}

/* A parameter tape's roots into out (scratch: its ex_tape_n_scratch doubles). 0, or 1 + the
 * index of the first root that is not finite. */
static int eval_param_tape(const BgModel *model, const ExTape *tape, double *scratch, double *out)
{
    const double *sources[BG_SRC_P + 1] = {[BG_SRC_P] = model->params};
    return ex_tape_eval_bound(tape, sources, NULL, scratch, out);
}

/* 1 if node reads parameters and nothing else. */
static int reads_params_only(const Compile *c, ExNode node, int *failed)
{
    ReadsParams reads = {c->graph, 0, 0};
    if (ex_visit_vars(c->graph->pool, node, offer_read, &reads) < 0) *failed = 1;
    return reads.reads_param && !reads.reads_more;
}

/* The derived parameters (a value that reads other parameters), each expanded down to the
 * parameters given as numbers, in the order they were bound, so that one pass of param_tape
 * gives them all. The values are then the tape's, so that a model compiled with a value and
 * one set to it hold the same bits. */
static int keep_derived_params(Compile *c)
{
    const BgGraph *graph = c->graph;
    BgModel *model = c->model;
    int n_map = 0, n_roots = 0, failed = 0, status = -1;
    for (int p = 0; p < graph->n_params; p++)
        if (graph->params[p].var + 1 > n_map) n_map = graph->params[p].var + 1;
    ExNode *map = bg_malloc(((size_t)n_map + 1) * sizeof *map);
    ExNode *roots = bg_malloc(((size_t)graph->n_params + 1) * sizeof *roots);
    double *values = bg_malloc(((size_t)graph->n_params + 1) * sizeof *values);
    double *scratch = NULL;
    ExSubst *expand = NULL;
    model->param_derived = bg_calloc((size_t)graph->n_params + 1, 1);
    model->param_target = bg_malloc(((size_t)graph->n_params + 1) * sizeof(int));
    if (!map || !roots || !values || !model->param_derived || !model->param_target) goto done;
    for (int v = 0; v < n_map; v++) map[v] = EX_NONE;
    /* the map is read as variables are met: a derived parameter's entry is filled before any
     * expression that reads it is expanded (bind order) */
    if (!(expand = ex_subst_new(c->pool, map, n_map))) goto done;
    for (int k = 0; k < c->n_bound && !failed; k++) {
        int p = c->bind_order[k];
        ExNode expr = c->param_expr[p];
        if (expr == EX_NONE || !reads_params_only(c, expr, &failed)) continue;
        ExNode expanded = ex_subst_apply(expand, expr);
        if (expanded == EX_NONE) failed = 1;
        map[graph->params[p].var] = expanded;
        model->param_derived[p] = 1;
        model->param_target[n_roots] = p;
        roots[n_roots++] = expanded;
    }
    if (failed || new_param_tape(c, roots, n_roots, &model->param_tape) < 0) goto done;
    if (model->param_tape) {
        scratch = bg_malloc(((size_t)ex_tape_n_scratch(model->param_tape) + 1) * sizeof *scratch);
        if (!scratch) goto done;
        eval_param_tape(model, model->param_tape, scratch, values);
        for (int r = 0; r < n_roots; r++) {
            int p = model->param_target[r];
            model->params[p] = model->var_template[graph->params[p].var] = values[r];
        }
    }
    status = 0;
done:
    ex_subst_free(expand);
    bg_free(map);
    bg_free(roots);
    bg_free(values);
    bg_free(scratch);
    return status == 0 ? 0 : ran_out(c);
}

/* The initial values that follow the parameters (an init that reads them, not given by the
 * caller) and the element attributes that compile checks (check_storage_values), as tapes. */
static int keep_param_followers(Compile *c)
{
    const BgGraph *graph = c->graph;
    BgModel *model = c->model;
    int failed = 0, n_inits = 0, n_checks = 0, n_attrs = 0;
    for (int e = 0; e < graph->n_elements; e++)
        if (graph->elements[e].attr) n_attrs += graph->elements[e].type->n_attrs;
    ExNode *roots = bg_malloc(((size_t)model->n_unknowns + (size_t)n_attrs + 1) * sizeof *roots);
    model->init_target = bg_malloc(((size_t)model->n_unknowns + 1) * sizeof(int));
    if (!roots || !model->init_target) goto out_of_memory;
    for (int i = 0; i < model->n_unknowns && !failed; i++) {
        /* unknown i's graph state: an independent one, or one kept as an algebraic unknown */
        int s = -1, var = model->unknown_var[i];
        if (var >= 0 && var < graph->n_vars && graph->vars[var].kind == BG_VAR_STATE)
            s = (int)graph->vars[var].index;
        if (s < 0 || c->given[s] || graph->states[s].init == EX_NONE ||
            !reads_params_only(c, graph->states[s].init, &failed))
            continue;
        model->init_target[n_inits] = i;
        roots[n_inits++] = graph->states[s].init;
    }
    if (failed || new_param_tape(c, roots, n_inits, &model->init_tape) < 0) goto out_of_memory;
    model->check_what = bg_calloc((size_t)n_attrs + 1, sizeof(char *));
    model->check_nonzero = bg_calloc((size_t)n_attrs + 1, 1);
    if (!model->check_what || !model->check_nonzero) goto out_of_memory;
    for (int e = 0; e < graph->n_elements && !failed; e++) {
        const BgElement *el = &graph->elements[e];
        for (int k = 0; el->attr && k < el->type->n_attrs && !failed; k++) {
            if (el->attr[k] == EX_NONE || !reads_params_only(c, el->attr[k], &failed)) continue;
            char label[160], what[600];
            bg_element_label(el, label, sizeof label);
            snprintf(what, sizeof what, "%s: %s '%s' (%s:%d)", label, el->type->attrs[k].name,
                     el->attr_text[k] ? el->attr_text[k] : "?", el->loc.file ? el->loc.file : "?",
                     el->loc.line);
            if (!(model->check_what[n_checks] = bg_strdup(what))) goto out_of_memory;
            model->check_nonzero[n_checks] = k == 0 && el->type->has_state;
            roots[n_checks++] = el->attr[k];
            model->n_checks = n_checks;
        }
    }
    if (failed || new_param_tape(c, roots, n_checks, &model->check_tape) < 0) goto out_of_memory;
    /* y0 as bg_model_set_param will make it */
    if (model->init_tape) {
        size_t n_scratch = (size_t)ex_tape_n_scratch(model->init_tape) + (size_t)n_inits;
        double *scratch = bg_malloc((n_scratch + 1) * sizeof *scratch), *values = scratch;
        if (!scratch) goto out_of_memory;
        eval_param_tape(model, model->init_tape, scratch + n_inits, values);
        for (int r = 0; r < n_inits; r++) model->y0[model->init_target[r]] = values[r];
        bg_free(scratch);
    }
    bg_free(roots);
    return 0;
out_of_memory:
    bg_free(roots);
    return ran_out(c);
}

/* The substitution of every parameter by its value. The map covers the parameters' variables
 * only (a substitution keeps those past it): no array over every variable. */
static int make_fold(Compile *c)
{
    const BgGraph *graph = c->graph;
    int n_fold = 0;
    for (int p = 0; p < graph->n_params; p++)
        if (graph->params[p].var + 1 > n_fold) n_fold = graph->params[p].var + 1;
    c->fold_map = bg_malloc(((size_t)n_fold + 1) * sizeof(ExNode));
    if (!c->fold_map) return ran_out(c);
    for (int v = 0; v < n_fold; v++) c->fold_map[v] = EX_NONE;
    for (int p = 0; p < graph->n_params; p++) {
        c->fold_map[graph->params[p].var] = ex_const(c->pool, c->model->params[p]);
        if (c->fold_map[graph->params[p].var] == EX_NONE) return ran_out(c);
    }
    c->fold = ex_subst_new(c->pool, c->fold_map, n_fold);
    return c->fold ? 0 : ran_out(c);
}

/* The parameters' values folded into an equation made a constant operation overflow (p*p
 * with p = 1e200): the folder kept it unfolded, and a run would meet inf*x at once, so it is
 * said here, at what holds it. 0, or -1 with the error. */
static int refused_fold(Compile *c, BgLoc loc, const char *what, const char *name)
{
    char text[200];
    if (ex_refused_fold_text(c->pool, text, sizeof text) < 0) return 0;
    ex_pool_clear_refused_fold(c->pool);
    if (name)
        return bg_error_at(c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, loc,
                           "%s '%s', with the parameters' values: %s", what, name, text);
    return bg_error_at(c->diags, BG_ERR_EVAL, BG_STAGE_COMPILE, loc,
                       "%s, with the parameters' values: %s", what, text);
}

/* The rates of the independent states, for a DAE the residuals, and the audit's power,
 * parameters folded:
 * F_i = x_i' - f_i for a state, the system's residual for an algebraic unknown. */
static int fold_equations(Compile *c)
{
    const BgSystem *system = c->system;
    const BgGraph *graph = c->graph;
    ExPool *pool = c->pool;
    ExNode *rates = c->rates = bg_calloc((size_t)c->model->n_unknowns + 1, sizeof(ExNode));
    ExNode *residuals = c->residuals = bg_calloc((size_t)c->model->n_unknowns + 1, sizeof(ExNode));
    if (!rates || !residuals) return ran_out(c);
    int i = 0;
    ex_pool_clear_refused_fold(pool);
    for (int s = 0; s < graph->n_states; s++) {
        if (system->dependent_full[s] != EX_NONE) continue;
        if ((rates[i] = ex_subst_apply(c->fold, system->rate_full[s])) == EX_NONE)
            return ran_out(c);
        if (refused_fold(c, graph->states[s].loc, "the rate of state", graph->states[s].name) < 0)
            return -1;
        if (!c->fold_values) rates[i] = system->rate_full[s]; /* folded only to be checked */
        if (!c->model->explicit_ode) { /* an explicit ODE is solved from its rates alone */
            residuals[i] = ex_sub(pool, ex_var(pool, system->var_rate0 + s), rates[i]);
            if (residuals[i] == EX_NONE) return ran_out(c);
        }
        i++;
    }
    for (int k = 0; k < system->n_algebraic; k++, i++) {
        if ((residuals[i] = ex_subst_apply(c->fold, system->algebraic[k].residual_full)) == EX_NONE)
            return ran_out(c);
        if (refused_fold(c, in_file(graph, 0), "the algebraic equation of",
                         bg_var_name(graph, c->model->unknown_var[i])) < 0)
            return -1;
        if (!c->fold_values) residuals[i] = system->algebraic[k].residual_full;
    }
    /* the energy audit's power, integrated by a run every step */
    c->audit_roots[0] = ex_subst_apply(c->fold, system->supply);
    c->audit_roots[1] = ex_subst_apply(c->fold, system->dissipation);
    if (c->audit_roots[0] == EX_NONE || c->audit_roots[1] == EX_NONE) return ran_out(c);
    if (refused_fold(c, in_file(graph, 0), "the energy audit's power", NULL) < 0) return -1;
    if (!c->fold_values) {
        c->audit_roots[0] = system->supply;
        c->audit_roots[1] = system->dissipation;
    }
    /* the substitution's memo (4 bytes a node of the pool) goes before the tapes and the
     * Jacobian take their memory */
    ex_subst_free(c->fold);
    c->fold = NULL;
    return 0;
}

/* The row: every state of the graph (the dependent ones from the others), the signals, H,
 * from the expressions as the system gave them (the parameters read, not folded). */
static int build_row_tape(Compile *c)
{
    const BgSystem *system = c->system;
    const BgGraph *graph = c->graph;
    int n_power = system->element_power ? graph->n_elements : 0;
    int n_bond = system->bond_variable ? 2 * graph->n_bonds : 0;
    c->row_roots = bg_calloc((size_t)graph->n_states + graph->n_signals + n_power + n_bond + 3,
                             sizeof(ExNode));
    if (!c->row_roots) return ran_out(c);
    int r = 0;
    for (int s = 0; s < graph->n_states; s++) {
        ExNode value = system->dependent_full[s] != EX_NONE ? system->dependent_full[s]
                                                            : ex_var(c->pool, graph->states[s].var);
        if ((c->row_roots[r++] = value) == EX_NONE) return ran_out(c);
    }
    for (int k = 0; k < graph->n_signals; k++) c->row_roots[r++] = system->signal_full[k];
    for (int k = 0; k < n_power; k++) c->row_roots[r++] = system->element_power[k];
    for (int k = 0; k < n_bond; k++) c->row_roots[r++] = system->bond_variable[k];
    c->row_roots[r++] = system->energy;
    c->row_roots[r++] = system->supply;
    c->row_roots[r++] = system->dissipation;
    c->model->row_tape = ex_tape_new(c->pool, c->row_roots, r);
    return c->model->row_tape ? 0 : ran_out(c);
}

/* y' = f(t, y): the solver works from the rates and df/dy (J = cj I - df/dy). */
static int build_explicit_tapes(Compile *c)
{
    BgModel *model = c->model;
    model->rate_tape = ex_tape_new(c->pool, c->rates, model->n_states);
    if (!model->rate_tape) return ran_out(c);
    if (build_jacobian(model, c->pool, c->rates, model->n_states, c->graph->vars,
                       c->graph->n_vars, c->unknown_of_state, &c->jac_entries) < 0)
        return ran_out(c);
    return 0;
}

/* F(t, y, y') = 0: checked for index 1 (structurally), then F and dF/dy + cj dF/dy'. */
static int build_dae_tapes(Compile *c)
{
    BgModel *model = c->model;
    int n_unmatched;
    if (check_structure(model, c->system, c->pool, c->residuals, c->diags, &n_unmatched) < 0)
        return ran_out(c);
    if (n_unmatched > 0) return -1;
    model->residual_tape = ex_tape_new(c->pool, c->residuals, model->n_unknowns);
    if (!model->residual_tape) return ran_out(c);
    if (build_dae_jacobian(model, c->pool, c->residuals, model->n_vars, &c->dae_entries) < 0)
        return ran_out(c);
    return 0;
}

/* What the solver evaluates every step, by the model's form. */
/* The power supplied and dissipated (folded with the rates): a run integrates them. */
static int build_audit_tape(Compile *c)
{
    c->model->audit_tape = ex_tape_new(c->pool, c->audit_roots, 2);
    return c->model->audit_tape ? 0 : ran_out(c);
}

static int build_solver_tapes(Compile *c)
{
    if (build_audit_tape(c) < 0) return -1;
    return c->model->explicit_ode ? build_explicit_tapes(c) : build_dae_tapes(c);
}

/* Names and scratch for evaluation, the tapes bound to the solver's arrays if they can be,
 * and native kernels if there is a compiler: what the model needs once the pool is gone. */
/* The switched laws' comparisons become modes (modes.c), and the solver's tapes are made
 * again from the rewritten roots. */
static int freeze_modes(Compile *c)
{
    BgModel *model = c->model;
    BgRootList lists[3];
    int explicit_ode = model->explicit_ode;
    lists[0] = (BgRootList){explicit_ode ? c->rates : c->residuals,
                            explicit_ode ? model->n_states : model->n_unknowns};
    lists[1] = (BgRootList){explicit_ode ? c->jac_entries : c->dae_entries,
                            explicit_ode ? model->n_jac_varying : model->n_dae_varying};
    lists[2] = (BgRootList){c->audit_roots, 2};
    if (!lists[1].roots) lists[1].n = 0;
    if (bg_modes_freeze(model, c->graph, c->system, c->pool, lists, 3) < 0) return ran_out(c);
    if (model->n_modes == 0) return 0;
    ExTape **first = explicit_ode ? &model->rate_tape : &model->residual_tape;
    ExTape **second = explicit_ode ? &model->jac_tape : &model->dae_jac_tape;
    ex_tape_free(*first);
    ex_tape_free(*second);
    ex_tape_free(model->audit_tape);
    *first = ex_tape_new(c->pool, lists[0].roots, lists[0].n);
    *second = ex_tape_new(c->pool, lists[1].roots, lists[1].n);
    model->audit_tape = ex_tape_new(c->pool, c->audit_roots, 2);
    return *first && *second && model->audit_tape ? 0 : ran_out(c);
}

/* E's row's pattern (model.h) from the variables the audit tape reads, once it is bound (or
 * not: then through the variables' ids). 0, or -1 out of memory. */
static int make_audit_pattern(BgModel *model)
{
    if (!model->audit_tape) return 0;
    ExTapeView view;
    ex_tape_view(model->audit_tape, &view);
    const int n = model->n_unknowns;
    int status = -1;
    int *entry_of_unknown = bg_malloc(((size_t)n + 1) * sizeof(int));
    int *column_of_var = NULL; /* unbound: per variable, 2 j (y_j) or 2 j + 1 (y'_j), or -1 */
    model->audit_var_entry = bg_malloc(((size_t)view.n_vars + 1) * sizeof(int));
    model->audit_var_is_rate = bg_calloc((size_t)view.n_vars + 1, 1);
    if (!entry_of_unknown || !model->audit_var_entry || !model->audit_var_is_rate) goto done;
    if (!view.var_source) {
        column_of_var = bg_malloc(((size_t)model->n_vars + 1) * sizeof(int));
        if (!column_of_var) goto done;
        for (int v = 0; v < model->n_vars; v++) column_of_var[v] = -1;
        for (int j = 0; j < n; j++) {
            column_of_var[model->unknown_var[j]] = 2 * j;
            if (model->unknown_rate_var[j] >= 0)
                column_of_var[model->unknown_rate_var[j]] = 2 * j + 1;
        }
    }
    for (int j = 0; j < n; j++) entry_of_unknown[j] = -1;
    for (int i = 0; i < view.n_vars; i++) {
        int unknown = -1, rate = 0;
        if (view.var_source) {
            if (view.var_source[i] == BG_SRC_Y || view.var_source[i] == BG_SRC_YP) {
                unknown = view.var_index[i];
                rate = view.var_source[i] == BG_SRC_YP;
            }
        } else if (view.var_index[i] >= 0 && view.var_index[i] < model->n_vars &&
                   column_of_var[view.var_index[i]] >= 0) {
            unknown = column_of_var[view.var_index[i]] / 2;
            rate = column_of_var[view.var_index[i]] % 2;
        }
        model->audit_var_entry[i] = unknown; /* the unknown for now, its entry below */
        model->audit_var_is_rate[i] = (int8_t)rate;
        if (unknown >= 0) entry_of_unknown[unknown] = 0;
    }
    int nnz = 0;
    for (int j = 0; j < n; j++)
        if (entry_of_unknown[j] >= 0) entry_of_unknown[j] = nnz++;
    model->audit_jac_columns = bg_malloc(((size_t)nnz + 1) * sizeof(int));
    if (!model->audit_jac_columns) goto done;
    for (int j = 0; j < n; j++)
        if (entry_of_unknown[j] >= 0) model->audit_jac_columns[entry_of_unknown[j]] = j;
    for (int i = 0; i < view.n_vars; i++)
        if (model->audit_var_entry[i] >= 0)
            model->audit_var_entry[i] = entry_of_unknown[model->audit_var_entry[i]];
    model->audit_jac_nnz = nnz;
    status = 0;
done:
    bg_free(entry_of_unknown);
    bg_free(column_of_var);
    return status;
}

static int finish_model(Compile *c)
{
    BgModel *model = c->model;
    if (freeze_modes(c) < 0) return -1;
    if (name_columns(model, c->system) < 0 ||
        name_unknowns(model, c->graph, c->unknown_of_state) < 0 ||
        locate_quantities(model, c->system) < 0)
        return ran_out(c);
    ExTape *tapes[N_TAPE_KINDS];
    list_tapes(model, tapes);
    for (int t = 0; t < N_TAPE_KINDS; t++)
        if (tapes[t] && ex_tape_n_scratch(tapes[t]) > model->n_scratch)
            model->n_scratch = ex_tape_n_scratch(tapes[t]);
    ex_pool_forget(c->pool); /* the derivatives' memo and walk marks: evaluation needs neither */
    if (bind_tapes(model, c->graph, c->system, c->unknown_of_state) < 0) return ran_out(c);
    if (make_audit_pattern(model) < 0) return ran_out(c);
    build_native(model, c->pool, c->rates, c->residuals, c->jac_entries, c->dae_entries,
                 c->audit_roots);
    return 0;
}

/* Frees what the steps made; the model too unless it is finished. Returns the model or NULL. */
static BgModel *compile_end(Compile *c, int failed)
{
    if (failed && c->out_of_memory)
        bg_error_at(c->diags, BG_ERR_NOMEM, BG_STAGE_COMPILE, in_file(c->graph, 0),
                    "out of memory");
    ex_subst_free(c->fold);
    bg_free(c->fold_map);
    bg_free(c->unknown_of_state);
    bg_free(c->rates);
    bg_free(c->residuals);
    bg_free(c->row_roots);
    bg_free(c->jac_entries);
    bg_free(c->dae_entries);
    bg_free(c->init_value);
    bg_free(c->given);
    bg_free(c->param_expr);
    bg_free(c->bind_order);
    if (!failed) return c->model;
    bg_model_free(c->model);
    return NULL;
}

BgModel *bg_model_compile(const BgSystem *system, const BgSetting *params, int n_params,
                          const BgSetting *inits, int n_inits, BgDiags *diags)
{
    return bg_model_compile_with(system, params, NULL, n_params, inits, n_inits, diags);
}

/* fold: 1 folds the parameters' values into the equations, 0 keeps them as inputs. Either way
 * the values are folded once to check them (a fold that overflows), and the runtime model
 * keeps what bg_model_set_param needs (keep_derived_params, keep_param_followers). */
static BgModel *compile_model(const BgSystem *system, const BgSetting *params,
                              const char *const *param_exprs, int n_params,
                              const BgSetting *inits, int n_inits, int fold, BgDiags *diags)
{
    Compile c = {.system = system, .graph = system->graph, .pool = system->pool, .diags = diags,
                 .fold_values = fold};
    int failed = start_model(&c) < 0 || bind_params(&c, params, param_exprs, n_params) < 0 ||
                 (!fold && keep_derived_params(&c) < 0) ||
                 check_storage_values(&c) < 0 || bind_inits(&c, inits, n_inits) < 0 || order_unknowns(&c) < 0 ||
                 (!fold && keep_param_followers(&c) < 0) ||
                 make_fold(&c) < 0 || check_dependent_inits(&c) < 0 || fold_equations(&c) < 0 ||
                 build_row_tape(&c) < 0 || build_solver_tapes(&c) < 0 || finish_model(&c) < 0;
    return compile_end(&c, failed);
}

BgModel *bg_model_compile_with(const BgSystem *system, const BgSetting *params,
                               const char *const *param_exprs, int n_params,
                               const BgSetting *inits, int n_inits, BgDiags *diags)
{
    return compile_model(system, params, param_exprs, n_params, inits, n_inits, 1, diags);
}

BgModel *bg_model_compile_runtime(const BgSystem *system, const BgSetting *params,
                                  const char *const *param_exprs, int n_params,
                                  const BgSetting *inits, int n_inits, BgDiags *diags)
{
    return compile_model(system, params, param_exprs, n_params, inits, n_inits, 0, diags);
}

/* ---- Accessors ---- */

int bg_model_n_states(const BgModel *model)
{
    return model->n_states;
}

const char *bg_model_state_name(const BgModel *model, int i)
{
    if (i < 0 || i >= model->n_states) return NULL;
    return model->unknown_names[i];
}

int bg_model_state_index(const BgModel *model, const char *name)
{
    if (!name) return -1;
    for (int i = 0; i < model->n_states; i++)
        if (strcmp(model->unknown_names[i], name) == 0) return i;
    return -1; /* not a state, or a dependent one: not one of the unknowns */
}

const double *bg_model_initial_state(const BgModel *model)
{
    return model->y0;
}

int bg_model_param(const BgModel *model, const char *name, double *value)
{
    if (!name) return -1;
    for (int p = 0; p < model->n_params; p++)
        if (strcmp(model->param_names[p], name) == 0) {
            *value = model->params[p];
            return 0;
        }
    return -1;
}

int bg_model_n_params(const BgModel *model)
{
    return model->n_params;
}

const char *bg_model_param_name(const BgModel *model, int i)
{
    return i >= 0 && i < model->n_params ? model->param_names[i] : NULL;
}

int bg_model_param_derived(const BgModel *model, int i)
{
    if (i < 0 || i >= model->n_params) return -1;
    return model->param_derived ? model->param_derived[i] : 0;
}

/* A parameter tape's roots that are not finite, or that are 0 where check_nonzero says a law
 * divides by them: the first said in diags. 0, or -1. */
static int refuse_checks(const BgModel *model, const char *name, double value, const double *checks,
                         BgDiags *diags)
{
    const BgLoc none = {NULL, 0};
    for (int k = 0; k < model->n_checks; k++) {
        if (!isfinite(checks[k]))
            return bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_COMPILE, none,
                               "parameter '%s' = %.17g refused: %s would be %s", name, value,
                               model->check_what[k], bg_value_text(checks[k]).text);
        if (model->check_nonzero[k] && checks[k] == 0)
            return bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_COMPILE, none,
                               "parameter '%s' = %.17g refused: %s would be 0, and its law "
                               "divides by it",
                               name, value, model->check_what[k]);
    }
    return 0;
}

/* The derived parameters, the checked attributes and the initial state from params[], scratch
 * room for every tape and its roots given. 0, or -1 (said in diags). */
static int follow_params(BgModel *model, const char *name, double value, double *scratch,
                         double *values, BgDiags *diags)
{
    const BgLoc none = {NULL, 0};
    if (model->param_tape) {
        int bad = eval_param_tape(model, model->param_tape, scratch, values);
        for (int r = 0; r < ex_tape_n_roots(model->param_tape); r++)
            model->params[model->param_target[r]] = values[r];
        if (bad)
            return bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_COMPILE, none,
                               "parameter '%s' = %.17g refused: parameter '%s' would be %s", name,
                               value, model->param_names[model->param_target[bad - 1]],
                               bg_value_text(values[bad - 1]).text);
    }
    if (model->check_tape) {
        eval_param_tape(model, model->check_tape, scratch, values);
        if (refuse_checks(model, name, value, values, diags) < 0) return -1;
    }
    if (model->init_tape) {
        int bad = eval_param_tape(model, model->init_tape, scratch, values);
        if (bad)
            return bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_COMPILE, none,
                               "parameter '%s' = %.17g refused: the initial value of %s would be "
                               "%s",
                               name, value, model->unknown_names[model->init_target[bad - 1]],
                               bg_value_text(values[bad - 1]).text);
        for (int r = 0; r < ex_tape_n_roots(model->init_tape); r++)
            model->y0[model->init_target[r]] = values[r];
    }
    return 0;
}

int bg_model_set_param(BgModel *model, const char *name, double value, BgDiags *diags)
{
    const BgLoc none = {NULL, 0};
    int p = 0;
    while (name && p < model->n_params && strcmp(model->param_names[p], name) != 0) p++;
    if (!name || p == model->n_params) {
        BgNearest nearest;
        char near[200] = "";
        if (name) {
            bg_nearest_init(&nearest, name);
            for (int q = 0; q < model->n_params; q++)
                bg_nearest_offer(&nearest, model->param_names[q]);
            bg_nearest_text(&nearest, near, sizeof near);
        }
        return bg_error_at(diags, BG_ERR_NAME, BG_STAGE_COMPILE, none, "unknown parameter '%s'%s",
                           name ? name : "(null)", near);
    }
    if (!model->params_runtime)
        return bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_COMPILE, none,
                           "parameter '%s': the model was compiled with its parameters folded "
                           "into its equations; bg_model_compile_runtime makes one whose "
                           "parameters can be set",
                           name);
    if (model->param_derived[p])
        return bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_COMPILE, none,
                           "parameter '%s' is derived (its value is an expression of other "
                           "parameters): set those instead",
                           name);
    if (!isfinite(value))
        return bg_error_at(diags, BG_ERR_EVAL, BG_STAGE_COMPILE, none,
                           "parameter '%s': the value given is %s", name,
                           bg_value_text(value).text);
    /* room for every tape of follow_params, and the values to restore on a refusal */
    const ExTape *tapes[3] = {model->param_tape, model->check_tape, model->init_tape};
    size_t n_scratch = 0, n_values = 0;
    for (int t = 0; t < 3; t++) {
        if (!tapes[t]) continue;
        if ((size_t)ex_tape_n_scratch(tapes[t]) > n_scratch)
            n_scratch = (size_t)ex_tape_n_scratch(tapes[t]);
        if ((size_t)ex_tape_n_roots(tapes[t]) > n_values)
            n_values = (size_t)ex_tape_n_roots(tapes[t]);
    }
    size_t n_params = (size_t)model->n_params, n_unknowns = (size_t)model->n_unknowns;
    double *room = bg_malloc((n_scratch + n_values + n_params + n_unknowns + 1) * sizeof *room);
    if (!room) return bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_COMPILE, none, "out of memory");
    double *values = room + n_scratch, *saved_params = values + n_values;
    double *saved_y0 = saved_params + n_params;
    memcpy(saved_params, model->params, n_params * sizeof *room);
    memcpy(saved_y0, model->y0, n_unknowns * sizeof *room);
    model->params[p] = value;
    int status = follow_params(model, name, value, room, values, diags);
    if (status < 0) {
        memcpy(model->params, saved_params, n_params * sizeof *room);
        memcpy(model->y0, saved_y0, n_unknowns * sizeof *room);
    } else if (!model->bound) {
        for (int q = 0; q < model->n_params; q++)
            model->var_template[model->param_var[q]] = model->params[q];
    }
    bg_free(room);
    return status;
}

int bg_model_n_columns(const BgModel *model)
{
    return model->n_columns;
}

const char *bg_model_column_name(const BgModel *model, int i)
{
    return i >= 0 && i < model->n_columns ? model->column_names[i] : NULL;
}

int bg_model_column_index(const BgModel *model, const char *name)
{
    for (int i = 0; i < model->n_columns; i++)
        if (strcmp(model->column_names[i], name) == 0) return i;
    return -1;
}

/* ---- Evaluation ---- */

BgWork *bg_work_new(const BgModel *model)
{
    BgWork *work = bg_calloc(1, sizeof *work);
    if (!work) return NULL;
    /* a bound model reads the solver's arrays: no array of every variable */
    work->vars = model->bound ? NULL : bg_malloc(((size_t)model->n_vars + 1) * sizeof(double));
    work->rates = bg_calloc((size_t)model->n_unknowns + 1, sizeof(double));
    work->scratch = bg_malloc(((size_t)model->n_scratch + 1) * sizeof(double));
    int n_roots =
        model->n_jac_varying > model->n_dae_varying ? model->n_jac_varying : model->n_dae_varying;
    work->roots = bg_malloc(((size_t)n_roots + 1) * sizeof(double));
    work->audit_adjoint =
        bg_malloc(((size_t)ex_tape_n_scratch(model->audit_tape) + 1) * sizeof(double));
    work->params = model->params;
    if (model->n_modes > 0) { /* the modes are the run's: its own copy of the array */
        size_t n_numbers = (size_t)model->n_params + (size_t)model->n_modes;
        work->own_params = bg_malloc(n_numbers * sizeof(double));
        if (work->own_params) memcpy(work->own_params, model->params, n_numbers * sizeof(double));
        work->params = work->own_params;
    }
    if ((!model->bound && !work->vars) || !work->scratch || !work->roots || !work->rates ||
        !work->audit_adjoint ||
        (model->n_modes > 0 && !work->own_params)) {
        bg_work_free(work);
        return NULL;
    }
    if (!model->bound)
        memcpy(work->vars, model->var_template, (size_t)model->n_vars * sizeof(double));
    return work;
}

void bg_work_free(BgWork *work)
{
    if (!work) return;
    bg_free(work->vars);
    bg_free(work->own_params);
    bg_free(work->scratch);
    bg_free(work->roots);
    bg_free(work->rates);
    bg_free(work->audit_adjoint);
    bg_free(work);
}

static void load_point(const BgModel *model, BgWork *work, double t, const double *y,
                       const double *yp)
{
    work->vars[model->var_time] = t;
    for (int i = 0; i < model->n_unknowns; i++) {
        work->vars[model->unknown_var[i]] = y[i];
        if (model->unknown_rate_var[i] >= 0)
            work->vars[model->unknown_rate_var[i]] = yp ? yp[i] : 0.0;
    }
    for (int m = 0; m < model->n_modes; m++)
        work->vars[model->n_vars - model->n_modes + m] = work->params[model->n_params + m];
}

static int all_finite(const double *values, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(values[i])) return 0;
    return 1;
}

/* Evaluates a bound tape at (t, y, yp, cj). 0, or -1 when an output is not finite. */
static int eval_bound(const ExTape *tape, BgWork *work, double t, const double *y,
                      const double *yp, double cj, const double *minus, double *out)
{
    const double *sources[] = {[BG_SRC_Y] = y, [BG_SRC_YP] = yp, [BG_SRC_T] = &t, [BG_SRC_CJ] = &cj,
                               [BG_SRC_P] = work->params};
    return ex_tape_eval_bound(tape, sources, minus, work->scratch, out) == 0 ? 0 : -1;
}

int bg_work_ode_residual(const BgModel *model, BgWork *work, double t, const double *y,
                         const double *yp, double *out)
{
    if (!model->rate_tape) return -1;
    if (model->rate_kernel && model->rate_kernel_minus)
        return model->rate_kernel(t, y, yp, work->params, 0, work->scratch, out) ? -1 : 0;
    if (model->rate_kernel) {
        /* yp - f tested as the tape tests it: f not finite makes yp - f not finite too */
        model->rate_kernel(t, y, NULL, work->params, 0, work->scratch, out);
        int bad = 0;
        for (int i = 0; i < model->n_states; i++) {
            double value = yp[i] - out[i];
            out[i] = value;
            bad |= value - value != 0;
        }
        return bad ? -1 : 0;
    }
    if (model->bound) return eval_bound(model->rate_tape, work, t, y, NULL, 0, yp, out);
    if (bg_work_rates(model, work, t, y, out) < 0) return -1;
    for (int i = 0; i < model->n_states; i++) out[i] = yp[i] - out[i];
    return 0;
}

int bg_work_rates(const BgModel *model, BgWork *work, double t, const double *y, double *ydot)
{
    if (!model->rate_tape) return -1; /* a DAE has no explicit rates */
    if (model->rate_kernel)
        return model->rate_kernel(t, y, NULL, work->params, 0, work->scratch, ydot) ? -1 : 0;
    if (model->bound) return eval_bound(model->rate_tape, work, t, y, NULL, 0, NULL, ydot);
    load_point(model, work, t, y, NULL);
    ex_tape_eval(model->rate_tape, work->vars, work->scratch, ydot);
    return all_finite(ydot, model->n_states) ? 0 : -1;
}

int bg_work_jacobian(const BgModel *model, BgWork *work, double t, const double *y, double *values)
{
    if (!model->jac_tape) return -1;
    if (!model->bound) load_point(model, work, t, y, NULL);
    if (!model->jac_const) { /* built by hand: the tape gives every entry */
        ex_tape_eval(model->jac_tape, work->vars, work->scratch, values);
        return all_finite(values, model->jac_nnz) ? 0 : -1;
    }
    memcpy(values, model->jac_const, (size_t)model->jac_nnz * sizeof(double));
    if (model->n_jac_varying == 0) return 0;
    if (model->bound) {
        int status;
        if (model->jac_kernel)
            status =
                model->jac_kernel(t, y, NULL, work->params, 0, work->scratch, work->roots) ? -1 : 0;
        else
            status = eval_bound(model->jac_tape, work, t, y, NULL, 0, NULL, work->roots);
        for (int i = 0; i < model->n_jac_varying; i++)
            values[model->jac_varying[i]] = work->roots[i];
        return status;
    }
    ex_tape_eval(model->jac_tape, work->vars, work->scratch, work->roots);
    for (int i = 0; i < model->n_jac_varying; i++) values[model->jac_varying[i]] = work->roots[i];
    return all_finite(work->roots, model->n_jac_varying) ? 0 : -1;
}

int bg_work_residual(const BgModel *model, BgWork *work, double t, const double *y,
                     const double *yp, double *out)
{
    if (model->residual_kernel)
        return model->residual_kernel(t, y, yp, work->params, 0, work->scratch, out) ? -1 : 0;
    if (model->bound) return eval_bound(model->residual_tape, work, t, y, yp, 0, NULL, out);
    load_point(model, work, t, y, yp);
    ex_tape_eval(model->residual_tape, work->vars, work->scratch, out);
    return all_finite(out, model->n_unknowns) ? 0 : -1;
}

int bg_work_dae_jacobian(const BgModel *model, BgWork *work, double t, const double *y,
                         const double *yp, double cj, double *values)
{
    /* cj*1 and 0 + cj*x are exact, so the constant entries equal what the tape gave */
    for (int k = 0; k < model->dae_nnz; k++)
        values[k] = model->dae_const_y[k] + cj * model->dae_const_yp[k];
    if (model->n_dae_varying == 0) return 0;
    if (model->bound) {
        int status;
        if (model->dae_jac_kernel)
            status = model->dae_jac_kernel(t, y, yp, work->params, cj, work->scratch, work->roots)
                         ? -1
                         : 0;
        else
            status = eval_bound(model->dae_jac_tape, work, t, y, yp, cj, NULL, work->roots);
        for (int i = 0; i < model->n_dae_varying; i++)
            values[model->dae_varying[i]] = work->roots[i];
        return status;
    }
    load_point(model, work, t, y, yp);
    work->vars[model->var_cj] = cj;
    ex_tape_eval(model->dae_jac_tape, work->vars, work->scratch, work->roots);
    for (int i = 0; i < model->n_dae_varying; i++) values[model->dae_varying[i]] = work->roots[i];
    return all_finite(work->roots, model->n_dae_varying) ? 0 : -1;
}

int bg_work_row(const BgModel *model, BgWork *work, double t, const double *y, const double *yp,
                double *row)
{
    row[0] = t;
    if (model->bound) {
        /* a row reads y' only where a signal uses a derivative; none given means zeros */
        if (!yp) {
            memset(work->rates, 0, (size_t)model->n_unknowns * sizeof(double));
            yp = work->rates;
        }
        if (model->audit_tape) row[model->n_columns - 1] = 0; /* E_err: the run's integral */
        int status = eval_bound(model->row_tape, work, t, y, yp, 0, NULL, row + 1);
        return isfinite(t) ? status : -1;
    }
    load_point(model, work, t, y, yp);
    ex_tape_eval(model->row_tape, work->vars, work->scratch, row + 1);
    if (model->audit_tape) row[model->n_columns - 1] = 0;
    return all_finite(row, model->n_columns) ? 0 : -1;
}

/* A tape of n roots at (t, y, yp) into out, bound or through the scratch of every variable;
 * yp NULL reads zeros. 0, or -1 when an output is not finite. */
static int eval_tape(const BgModel *model, BgWork *work, const ExTape *tape, double t,
                     const double *y, const double *yp, double *out, int n)
{
    if (model->bound) {
        if (!yp) {
            memset(work->rates, 0, (size_t)model->n_unknowns * sizeof(double));
            yp = work->rates;
        }
        return eval_bound(tape, work, t, y, yp, 0, NULL, out);
    }
    load_point(model, work, t, y, yp);
    ex_tape_eval(tape, work->vars, work->scratch, out);
    return all_finite(out, n) ? 0 : -1;
}

int bg_work_audit(const BgModel *model, BgWork *work, double t, const double *y, const double *yp,
                  double *power)
{
    if (!model->audit_tape) return -1;
    if (model->audit_kernel)
        return model->audit_kernel(t, y, yp, work->params, 0, work->scratch, power) ? -1 : 0;
    return eval_tape(model, work, model->audit_tape, t, y, yp, power, 2);
}

int bg_work_audit_jacobian(const BgModel *model, BgWork *work, double t, const double *y,
                           const double *yp, double cj, double *values)
{
    if (!model->audit_tape) return -1;
    /* the tape, not the native kernel: the backward sweep reads every slot's value */
    double power[2];
    int status = eval_tape(model, work, model->audit_tape, t, y, yp, power, 2);
    static const double net[2] = {1, -1}; /* P = P_supply - P_diss */
    ex_tape_gradient(model->audit_tape, work->scratch, net, work->audit_adjoint);
    ExTapeView view;
    ex_tape_view(model->audit_tape, &view);
    const double *partial = work->audit_adjoint + view.n_consts; /* per variable */
    memset(values, 0, (size_t)model->audit_jac_nnz * sizeof *values);
    for (int i = 0; i < view.n_vars; i++) {
        int k = model->audit_var_entry[i];
        if (k >= 0) values[k] -= model->audit_var_is_rate[i] ? cj * partial[i] : partial[i];
    }
    return status == 0 && all_finite(values, model->audit_jac_nnz) ? 0 : -1;
}

int bg_work_switches(const BgModel *model, BgWork *work, double t, const double *y,
                     const double *yp, double *g)
{
    if (!model->switch_tape) return -1;
    return eval_tape(model, work, model->switch_tape, t, y, yp, g, model->n_modes);
}

/* (x op 0) for a comparison op, as ex_apply_binary computes it. */
static double compare_to_zero(int op, double x)
{
    switch (op) {
    case EX_LT: return x < 0;
    case EX_LE: return x <= 0;
    case EX_GT: return x > 0;
    case EX_GE: return x >= 0;
    case EX_EQ: return x == 0;
    default: return x != 0;
    }
}

int bg_work_set_modes(const BgModel *model, BgWork *work, const double *g, const int *crossing)
{
    int changed = 0;
    for (int m = 0; m < model->n_modes; m++) {
        /* at a crossing, the side g went to decides, not g's value at the located root */
        double side = crossing && crossing[m] ? (double)crossing[m] : g[m];
        double mode = compare_to_zero(model->mode_op[m], side);
        double *at = &work->own_params[model->n_params + m];
        changed += *at != mode;
        *at = mode;
    }
    return changed;
}

/* The public evaluators make their own scratch: convenient for tests and tools, not for the
 * solver's hot path (which owns a BgWork). */
BgStatus bg_model_eval_rates(const BgModel *model, double t, const double *y, double *ydot)
{
    BgWork *work = bg_work_new(model);
    if (!work) return BG_ERR_NOMEM;
    BgStatus status = !model->rate_tape                            ? BG_ERR_USAGE
                      : bg_work_rates(model, work, t, y, ydot) < 0 ? BG_ERR_EVAL
                                                                   : BG_OK;
    bg_work_free(work);
    return status;
}

BgStatus bg_model_eval_row(const BgModel *model, double t, const double *y, double *row)
{
    BgWork *work = bg_work_new(model);
    if (!work) return BG_ERR_NOMEM;
    /* an explicit model knows its own y'; an implicit one is evaluated with y' = 0 */
    double *yp = bg_calloc((size_t)model->n_unknowns + 1, sizeof(double));
    BgStatus status = yp ? BG_OK : BG_ERR_NOMEM;
    if (status == BG_OK && model->rate_tape && bg_work_rates(model, work, t, y, yp) < 0)
        status = BG_ERR_EVAL;
    if (status == BG_OK && bg_work_row(model, work, t, y, yp, row) < 0) status = BG_ERR_EVAL;
    bg_free(yp);
    bg_work_free(work);
    return status;
}
