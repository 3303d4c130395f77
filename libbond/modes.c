/* Switched laws as modes. A law with if(), step(), sign(), sat(), pulse() or table() holds
 * comparisons; were they evaluated as they are, IDA would meet a jump inside a step and
 * grind through it, and the instant of the switch would be known only to the step size. So
 * each comparison of what the solver evaluates becomes a mode: a variable frozen between
 * events, with a switch function g = left - right whose zeros IDA's root finding locates
 * (solve.c switches the mode there and restarts). Comparisons inside the switch functions
 * themselves (nested laws) are frozen the same way. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

typedef struct {
    ExNode *nodes;
    int n, capacity;
} NodeList;

static int list_add(NodeList *list, ExNode node)
{
    if (bg_grow(&list->nodes, &list->capacity, list->n + 1, sizeof *list->nodes) < 0) return -1;
    list->nodes[list->n++] = node;
    return 0;
}

/* Every comparison reachable from the roots, once, into found (in no order). */
static int find_comparisons(ExPool *pool, const BgRootList *lists, int n_lists, uint8_t *seen,
                            NodeList *found)
{
    NodeList stack = {0};
    int status = 0;
    for (int l = 0; l < n_lists && status == 0; l++)
        for (int r = 0; r < lists[l].n && status == 0; r++)
            if (lists[l].roots[r] != EX_NONE) status = list_add(&stack, lists[l].roots[r]);
    while (stack.n > 0 && status == 0) {
        ExNode node = stack.nodes[--stack.n];
        if (seen[node]) continue;
        seen[node] = 1;
        ExNodeData data;
        ex_node(pool, node, &data);
        if (ex_op_is_comparison(data.op) && list_add(found, node) < 0) status = -1;
        if (data.a != EX_NONE && data.op != EX_CONST && data.op != EX_VAR && !seen[data.a])
            status |= list_add(&stack, data.a);
        if (data.b != EX_NONE && data.op != EX_CONST && data.op != EX_VAR && !seen[data.b])
            status |= list_add(&stack, data.b);
    }
    bg_free(stack.nodes);
    return status;
}

static int compare_nodes(const void *a, const void *b)
{
    ExNode x = *(const ExNode *)a, y = *(const ExNode *)b;
    return (x > y) - (x < y);
}

/* 1 if pattern (an element law, parameters folded) is node with each of its own port
 * variables (the R's e and f, which the system replaces by the bond's expressions) standing
 * for any subexpression. */
static int matches_law(const ExPool *pool, const BgGraph *graph, ExNode pattern, ExNode node,
                       int depth)
{
    if (pattern == node) return 1;
    if (pattern == EX_NONE || node == EX_NONE || depth > 64) return 0;
    ExNodeData p, n;
    ex_node(pool, pattern, &p);
    ex_node(pool, node, &n);
    if (p.op == EX_VAR && (p.var == graph->var_port_effort || p.var == graph->var_port_flow))
        return 1;
    if (p.op != n.op || p.op == EX_VAR || p.op == EX_CONST) return 0;
    return matches_law(pool, graph, p.a, n.a, depth + 1) &&
           matches_law(pool, graph, p.b, n.b, depth + 1);
}

/* 1 if the law root, parameters folded, holds a comparison that matches_law the given one. */
static int law_holds(ExPool *pool, const BgGraph *graph, ExNode root, ExNode comparison)
{
    NodeList stack = {0};
    int found = 0;
    if (list_add(&stack, root) < 0) return 0;
    while (stack.n > 0 && !found) {
        ExNode node = stack.nodes[--stack.n];
        ExNodeData data;
        ex_node(pool, node, &data);
        if (ex_op_is_comparison(data.op) && matches_law(pool, graph, node, comparison, 0))
            found = 1;
        if (data.op == EX_CONST || data.op == EX_VAR) continue;
        if (data.a != EX_NONE && list_add(&stack, data.a) < 0) break;
        if (data.b != EX_NONE && list_add(&stack, data.b) < 0) break;
    }
    bg_free(stack.nodes);
    return found;
}

/* The comparison's law for messages: the first signal, element attribute or integral whose
 * expression, parameters folded, holds it; failing that, the first element law that holds it
 * up to the element's own port variables (an R's sign(f) is sign of the bond's flow). */
static void find_origin(BgModel *model, const BgGraph *graph, const BgSystem *system,
                        ExPool *pool, ExSubst *fold, int m, ExNode comparison)
{
    char label[300];
    const char *file = NULL;
    int line = 0;
    label[0] = '\0';
    for (int k = 0; k < graph->n_signals && !label[0]; k++) {
        ExNode root = system->signal_full ? system->signal_full[k] : EX_NONE;
        if (root == EX_NONE) continue;
        root = ex_subst_apply(fold, root);
        ExNode found[1] = {root};
        /* the folded signal holds the comparison if replacing it changes the signal */
        ExNode marker = ex_var(pool, system->n_vars + model->n_modes + 1);
        if (ex_replace_all(pool, found, 1, &comparison, &marker, 1) == 0 && found[0] != root) {
            snprintf(label, sizeof label, "signal '%s'", graph->signals[k].name);
            file = graph->signals[k].loc.file;
            line = graph->signals[k].loc.line;
        }
    }
    for (int e = 0; e < graph->n_elements && !label[0]; e++) {
        const BgElement *element = &graph->elements[e];
        for (int a = 0; element->attr && a < element->type->n_attrs && !label[0]; a++) {
            if (element->attr[a] == EX_NONE) continue;
            ExNode root = ex_subst_apply(fold, element->attr[a]);
            ExNode found[1] = {root};
            ExNode marker = ex_var(pool, system->n_vars + model->n_modes + 1);
            if (ex_replace_all(pool, found, 1, &comparison, &marker, 1) == 0 && found[0] != root) {
                char name[200];
                snprintf(label, sizeof label, "%s",
                         bg_element_label(element, name, sizeof name));
                file = element->loc.file;
                line = element->loc.line;
            }
        }
    }
    for (int e = 0; e < graph->n_elements && !label[0]; e++) {
        const BgElement *element = &graph->elements[e];
        for (int a = 0; element->attr && a < element->type->n_attrs && !label[0]; a++) {
            if (element->attr[a] == EX_NONE) continue;
            if (law_holds(pool, graph, ex_subst_apply(fold, element->attr[a]), comparison)) {
                char name[200];
                snprintf(label, sizeof label, "%s",
                         bg_element_label(element, name, sizeof name));
                file = element->loc.file;
                line = element->loc.line;
            }
        }
    }
    if (!label[0]) return;
    model->mode_origin[m] = bg_strdup(label);
    model->mode_file[m] = file ? bg_strdup(file) : NULL;
    model->mode_line[m] = line;
}

int bg_modes_freeze(BgModel *model, const BgGraph *graph, const BgSystem *system, ExPool *pool,
                    BgRootList *lists, int n_lists)
{
    size_t size = ex_pool_size(pool);
    uint8_t *seen = bg_calloc(size + 1, 1);
    NodeList found = {0};
    ExNode *to = NULL, *switches = NULL;
    int status = -1;
    if (!seen || find_comparisons(pool, lists, n_lists, seen, &found) < 0) goto done;
    if (found.n == 0) {
        status = 0;
        goto done;
    }
    /* inner comparisons first (node ids are a topological order), so that each switch
     * function is built from frozen operands */
    qsort(found.nodes, (size_t)found.n, sizeof *found.nodes, compare_nodes);
    int n = found.n, base = system->n_vars;
    to = bg_malloc((size_t)n * sizeof *to);
    switches = bg_malloc(2 * (size_t)n * sizeof *switches);
    model->mode_op = bg_calloc((size_t)n, 1);
    model->mode_origin = bg_calloc((size_t)n, sizeof(char *));
    model->mode_file = bg_calloc((size_t)n, sizeof(char *));
    model->mode_line = bg_calloc((size_t)n, sizeof(int));
    double *params = bg_realloc(model->params, ((size_t)graph->n_params + n + 1) * sizeof(double));
    if (params) model->params = params;
    if (!to || !switches || !model->mode_op || !model->mode_origin || !model->mode_file ||
        !model->mode_line || !params)
        goto done;
    for (int m = 0; m < n; m++) {
        ExNodeData data;
        ex_node(pool, found.nodes[m], &data);
        model->mode_op[m] = (int8_t)data.op;
        switches[2 * m] = data.a;
        switches[2 * m + 1] = data.b;
        model->params[graph->n_params + m] = 0;
        if ((to[m] = ex_var(pool, base + m)) == EX_NONE) goto done;
    }
    /* the laws' names, from the expressions before they are rewritten */
    ExNode *fold_map = bg_malloc(((size_t)base + 1) * sizeof *fold_map);
    if (!fold_map) goto done;
    for (int v = 0; v < base; v++) fold_map[v] = EX_NONE;
    /* with runtime parameters, the roots read them as the laws do: nothing to fold */
    for (int p = 0; p < graph->n_params && !model->params_runtime; p++)
        fold_map[graph->params[p].var] = ex_const(pool, model->params[p]);
    ExSubst *fold = ex_subst_new(pool, fold_map, base);
    model->n_modes = 0;
    for (int m = 0; fold && m < n; m++)
        find_origin(model, graph, system, pool, fold, m, found.nodes[m]);
    ex_subst_free(fold);
    bg_free(fold_map);
    for (int l = 0; l < n_lists; l++)
        if (ex_replace_all(pool, lists[l].roots, lists[l].n, found.nodes, to, n) < 0) goto done;
    if (ex_replace_all(pool, switches, 2 * n, found.nodes, to, n) < 0) goto done;
    for (int m = 0; m < n; m++)
        if ((switches[m] = ex_sub(pool, switches[2 * m], switches[2 * m + 1])) == EX_NONE)
            goto done;
    model->switch_tape = ex_tape_new(pool, switches, n);
    if (!model->switch_tape) goto done;
    model->n_modes = n;
    model->n_vars = base + n;
    double *grown = model->var_template
                        ? bg_realloc(model->var_template, ((size_t)base + n + 1) * sizeof(double))
                        : NULL;
    if (model->var_template && !grown) goto done;
    if (grown) {
        for (int m = 0; m < n; m++) grown[base + m] = 0;
        model->var_template = grown;
    }
    status = 0;
done:
    bg_free(seen);
    bg_free(found.nodes);
    bg_free(to);
    bg_free(switches);
    return status;
}
