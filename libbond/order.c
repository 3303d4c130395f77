/* The one dependency sort: parameters and signals at finish (build.c), definitions in causal
 * order and the algebraic loops among them (equations.c).
 *
 * It is Tarjan's strongly connected components, walked depth-first with stacks of its own (a
 * chain of 10^6 stages would overflow the C stack). Components come out in dependency order,
 * each after the components it uses, so a graph without cycles comes out in depth-first
 * postorder: a list already in a valid order keeps it. */
#include "internal.h"

typedef struct {
    const BgDepGraph *graph;
    const BgDepVisitor *visitor;
    int *index;   /* 0 unvisited, else the 1-based order of the visit */
    int *low;     /* the lowest index reachable through the stack */
    int *path_at; /* position on the walk's path, -1 when off it (for back_edge only) */
    int8_t *on_stack;
    int *stack;     /* visited items not yet in a component */
    int *path_item; /* the walk: its items, and each one's next edge */
    int *path_edge;
    int counter, stack_top, path_top;
} Walk;

static void enter(Walk *walk, int item)
{
    walk->index[item] = walk->low[item] = ++walk->counter;
    walk->stack[walk->stack_top++] = item;
    walk->on_stack[item] = 1;
    if (walk->path_at) walk->path_at[item] = walk->path_top;
    walk->path_item[walk->path_top] = item;
    walk->path_edge[walk->path_top] = walk->graph->start[item];
    walk->path_top++;
}

/* item roots a component: hands it to the visitor and takes it off the stack. */
static int close_component(Walk *walk, int item)
{
    const BgDepGraph *g = walk->graph;
    int first = walk->stack_top - 1;
    while (walk->stack[first] != item) first--;
    int size = walk->stack_top - first, cycle = size > 1;
    for (int e = g->start[item]; e < g->start[item + 1] && !cycle; e++) cycle = g->edges[e] == item;
    int status = walk->visitor->component(walk->visitor->user, walk->stack + first, size, cycle);
    for (int k = first; k < walk->stack_top; k++) walk->on_stack[walk->stack[k]] = 0;
    walk->stack_top = first;
    return status;
}

static int walk_from(Walk *walk, int root)
{
    const BgDepGraph *g = walk->graph;
    const BgDepVisitor *visitor = walk->visitor;
    enter(walk, root);
    while (walk->path_top > 0) {
        int top = walk->path_top - 1, item = walk->path_item[top];
        if (walk->path_edge[top] < g->start[item + 1]) {
            int used = g->edges[walk->path_edge[top]++];
            if (visitor->skip && visitor->skip(visitor->user, used)) continue;
            if (!walk->index[used]) {
                enter(walk, used);
                continue;
            }
            if (walk->path_at && walk->path_at[used] >= 0)
                visitor->back_edge(visitor->user, walk->path_item + walk->path_at[used],
                                   walk->path_top - walk->path_at[used]);
            if (walk->on_stack[used] && walk->index[used] < walk->low[item])
                walk->low[item] = walk->index[used];
            continue;
        }
        walk->path_top--;
        if (walk->path_at) walk->path_at[item] = -1;
        if (walk->path_top > 0) {
            int parent = walk->path_item[walk->path_top - 1];
            if (walk->low[item] < walk->low[parent]) walk->low[parent] = walk->low[item];
        }
        if (walk->low[item] == walk->index[item] && close_component(walk, item) < 0) return -1;
    }
    return 0;
}

int bg_dep_components(const BgDepGraph *graph, int first, const BgDepVisitor *visitor)
{
    int n = graph->n;
    size_t room = (size_t)n + 1;
    Walk walk = {graph,
                 visitor,
                 bg_calloc(room, sizeof(int)),
                 bg_calloc(room, sizeof(int)),
                 visitor->back_edge ? bg_malloc(room * sizeof(int)) : NULL,
                 bg_calloc(room, 1),
                 bg_malloc(room * sizeof(int)),
                 bg_malloc(room * sizeof(int)),
                 bg_malloc(room * sizeof(int)),
                 0,
                 0,
                 0};
    int status = -1;
    if (!walk.index || !walk.low || (visitor->back_edge && !walk.path_at) || !walk.on_stack ||
        !walk.stack || !walk.path_item || !walk.path_edge)
        goto done;
    for (int i = 0; i < n && walk.path_at; i++) walk.path_at[i] = -1;
    status = 0;
    for (int visit = 0; visit < n && status == 0; visit++) {
        int root = (first + visit) % n;
        if (walk.index[root] || (visitor->skip && visitor->skip(visitor->user, root))) continue;
        status = walk_from(&walk, root);
    }
done:
    bg_free(walk.index);
    bg_free(walk.low);
    bg_free(walk.path_at);
    bg_free(walk.on_stack);
    bg_free(walk.stack);
    bg_free(walk.path_item);
    bg_free(walk.path_edge);
    return status;
}
