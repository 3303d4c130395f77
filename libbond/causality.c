/* Causality: sequential causality assignment (Karnopp and Rosenberg's SCAP).
 *
 *   1. sources get their fixed causality;
 *   2. each storage element still free gets integral causality;
 *   3. each R still free gets the causality its law is written for (or any);
 *   4. any bond still free (a loop of junctions) gets an arbitrary stroke;
 * and every choice is propagated at once through junctions and two-ports. The stage reads only
 * the causal pattern of each element type. Propagation keeps, per element, how many of its bonds
 * are still free and how many bring in its "strong" variable, so each bond is assigned once and
 * each junction is scanned a bounded number of times: the whole pass is linear in the graph.
 *
 * A stroke sits at the end of the bond where effort is received (BG_STROKE_HEAD: the head
 * element receives effort). What the stage finds stays in the graph beside the strokes: the
 * elements in conflict and the bonds that carry each conflict (which rendering draws in red),
 * and the storage elements in derivative causality.
 */
#include <string.h>

#include "internal.h"

typedef struct {
    BgGraph *graph;
    BgDiags *diags;
    int *n_free;      /* per element: bonds without a stroke */
    int *n_strong;    /* per junction: bonds bringing in its common variable */
    int *queue;       /* elements to visit */
    int8_t *queued;
    int queue_head, queue_tail; /* ring buffer of n_elements + 1 slots */
    BgStatus status;
} Scap;

static int end_is_head(const BgBond *bond, int element)
{
    return bond->head == element;
}

/* 1 if element receives effort through bond (which must have a stroke). */
static int receives_effort(const BgBond *bond, int element)
{
    return (bond->stroke == BG_STROKE_HEAD) == end_is_head(bond, element);
}

/* For a junction, does this assigned bond bring in its common variable? */
static int brings_common(const BgElement *element, const BgBond *bond, int element_index)
{
    int gets_effort = receives_effort(bond, element_index);
    return element->type->causal == BG_CAUSAL_ONE_EFFORT_IN ? gets_effort : !gets_effort;
}

static int is_source(const BgElement *element)
{
    return element->type->causal == BG_CAUSAL_EFFORT_OUT ||
           element->type->causal == BG_CAUSAL_FLOW_OUT;
}

static int is_junction(const BgElement *element)
{
    return element->type->causal == BG_CAUSAL_ONE_EFFORT_IN ||
           element->type->causal == BG_CAUSAL_ONE_FLOW_IN;
}

static void enqueue(Scap *scap, int element)
{
    if (scap->queued[element]) return;
    scap->queued[element] = 1;
    scap->queue[scap->queue_tail] = element;
    scap->queue_tail = (scap->queue_tail + 1) % (scap->graph->n_elements + 1);
}

/* Puts a stroke on a free bond so that `element` receives effort or not, and updates the
 * counters of both ends. */
static void assign(Scap *scap, int bond_index, int element, int gets_effort)
{
    BgGraph *graph = scap->graph;
    BgBond *bond = &graph->bonds[bond_index];
    int at_head = end_is_head(bond, element) == gets_effort;
    bond->stroke = at_head ? BG_STROKE_HEAD : BG_STROKE_TAIL;
    int ends[2] = {bond->tail, bond->head};
    for (int i = 0; i < 2; i++) {
        BgElement *end = &graph->elements[ends[i]];
        scap->n_free[ends[i]]--;
        if (is_junction(end) && brings_common(end, bond, ends[i])) scap->n_strong[ends[i]]++;
        enqueue(scap, ends[i]);
    }
}

/* The element's pattern is broken: propagation stops at it (the caller reports why). */
static void mark_conflict(Scap *scap, BgElement *element)
{
    element->conflict = 1;
    scap->status = BG_ERR_CAUSALITY;
}

/* "b1 and b2", "b1, b2 and b3": the bonds of element whose test matches want. */
static void list_bonds(Scap *scap, const BgElement *element, int element_index, int want,
                       char *out, size_t size)
{
    int total = 0, written = 0;
    for (int p = 0; p < element->n_ports; p++) {
        const BgBond *bond = &scap->graph->bonds[element->ports[p]];
        if (bond->stroke != BG_STROKE_NONE && brings_common(element, bond, element_index) == want)
            total++;
    }
    out[0] = '\0';
    for (int p = 0; p < element->n_ports; p++) {
        const BgBond *bond = &scap->graph->bonds[element->ports[p]];
        if (bond->stroke == BG_STROKE_NONE || brings_common(element, bond, element_index) != want)
            continue;
        size_t used = strlen(out);
        const char *sep = written == 0 ? "" : written == total - 1 ? " and " : ", ";
        snprintf(out + used, size - used, "%s%s", sep, bond->id);
        written++;
    }
}

static void visit_junction(Scap *scap, int index)
{
    BgElement *element = &scap->graph->elements[index];
    int effort_junction = element->type->causal == BG_CAUSAL_ONE_EFFORT_IN;
    const char *common = effort_junction ? "effort" : "flow";
    const char *other = effort_junction ? "flow" : "effort";
    char bonds[512];
    if (scap->n_strong[index] > 1) {
        list_bonds(scap, element, index, 1, bonds, sizeof bonds);
        mark_conflict(scap, element);
        bg_element_error(scap->diags, BG_ERR_CAUSALITY, BG_STAGE_CAUSALITY, element,
                         "bonds %s %s impose %s", bonds,
                         scap->n_strong[index] == 2 ? "both" : "all", common);
        return;
    }
    if (scap->n_strong[index] == 1 && scap->n_free[index] > 0) {
        /* the common variable is known: every other bond receives it */
        for (int p = 0; p < element->n_ports; p++)
            if (scap->graph->bonds[element->ports[p]].stroke == BG_STROKE_NONE)
                assign(scap, element->ports[p], index, !effort_junction);
        return;
    }
    if (scap->n_strong[index] == 0 && scap->n_free[index] == 1) {
        for (int p = 0; p < element->n_ports; p++)
            if (scap->graph->bonds[element->ports[p]].stroke == BG_STROKE_NONE)
                assign(scap, element->ports[p], index, effort_junction);
        return;
    }
    if (scap->n_strong[index] == 0 && scap->n_free[index] == 0) {
        list_bonds(scap, element, index, 0, bonds, sizeof bonds);
        mark_conflict(scap, element);
        bg_element_error(scap->diags, BG_ERR_CAUSALITY, BG_STAGE_CAUSALITY, element,
                         "no bond brings in its %s (bonds %s all impose %s)", common, bonds, other);
    }
}

static void visit_twoport(Scap *scap, int index, int same_on_both)
{
    BgElement *element = &scap->graph->elements[index];
    const BgBond *in = &scap->graph->bonds[element->ports[0]];
    const BgBond *out = &scap->graph->bonds[element->ports[1]];
    int in_set = in->stroke != BG_STROKE_NONE, out_set = out->stroke != BG_STROKE_NONE;
    if (in_set && out_set) {
        int in_effort = receives_effort(in, index), out_effort = receives_effort(out, index);
        if (same_on_both && in_effort != out_effort) {
            mark_conflict(scap, element);
            bg_element_error(scap->diags, BG_ERR_CAUSALITY, BG_STAGE_CAUSALITY, element,
                             "bond %s imposes %s and bond %s imposes %s; a gyrator needs the "
                             "same on both",
                             in->id, in_effort ? "effort" : "flow", out->id,
                             out_effort ? "effort" : "flow");
        } else if (!same_on_both && in_effort == out_effort) {
            mark_conflict(scap, element);
            bg_element_error(scap->diags, BG_ERR_CAUSALITY, BG_STAGE_CAUSALITY, element,
                             "bonds %s and %s both impose %s", in->id, out->id,
                             in_effort ? "effort" : "flow");
        }
        return;
    }
    if (in_set) {
        int gets = receives_effort(in, index);
        assign(scap, element->ports[1], index, same_on_both ? gets : !gets);
    } else if (out_set) {
        int gets = receives_effort(out, index);
        assign(scap, element->ports[0], index, same_on_both ? gets : !gets);
    }
}

static void visit(Scap *scap, int index)
{
    BgElement *element = &scap->graph->elements[index];
    if (element->conflict) return;
    switch (element->type->causal) {
    case BG_CAUSAL_ONE_EFFORT_IN:
    case BG_CAUSAL_ONE_FLOW_IN: visit_junction(scap, index); break;
    case BG_CAUSAL_PASS: visit_twoport(scap, index, 0); break;
    case BG_CAUSAL_SWAP: visit_twoport(scap, index, 1); break;
    case BG_CAUSAL_EFFORT_OUT:
    case BG_CAUSAL_FLOW_OUT: {
        const BgBond *bond = &scap->graph->bonds[element->ports[0]];
        int wants_effort = element->type->causal == BG_CAUSAL_FLOW_OUT;
        if (bond->stroke != BG_STROKE_NONE && receives_effort(bond, index) != wants_effort) {
            char other[160];
            int far = bond->tail == index ? bond->head : bond->tail;
            bg_element_label(&scap->graph->elements[far], other, sizeof other);
            mark_conflict(scap, element);
            bg_element_error(scap->diags, BG_ERR_CAUSALITY, BG_STAGE_CAUSALITY, element,
                             "bond %s: %s also imposes %s on it", bond->id, other,
                             wants_effort ? "flow" : "effort");
        }
        break;
    }
    default: break; /* storage and R accept whatever propagation gives them */
    }
}

static void propagate(Scap *scap)
{
    int slots = scap->graph->n_elements + 1;
    while (scap->queue_head != scap->queue_tail) {
        int element = scap->queue[scap->queue_head];
        scap->queue_head = (scap->queue_head + 1) % slots;
        scap->queued[element] = 0;
        visit(scap, element);
    }
}

/* Gives a one-port element its chosen causality if its bond is still free, then propagates. */
static void choose(Scap *scap, int index, int gets_effort)
{
    BgElement *element = &scap->graph->elements[index];
    if (scap->graph->bonds[element->ports[0]].stroke != BG_STROKE_NONE) return;
    assign(scap, element->ports[0], index, gets_effort);
    propagate(scap);
}

/* Once every bond has its stroke: the bonds that carry each conflict. A junction's are the
 * bonds that all impose its common variable (every bond, when none brings it in), a source's
 * or a two-port's are all of its bonds; of those only the ones from sources when two or more
 * are, since the bonds stroked after the conflict was found follow it and do not cause it. */
static void mark_conflict_bonds(BgGraph *graph)
{
    for (int i = 0; i < graph->n_elements; i++) {
        const BgElement *element = &graph->elements[i];
        if (!element->conflict) continue;
        int n_effort_in = 0;
        for (int p = 0; p < element->n_ports; p++)
            n_effort_in += receives_effort(&graph->bonds[element->ports[p]], i);
        /* the bonds that carry it: those that receive effort (1), impose it (0), or all (-1) */
        int blame = -1;
        if (element->type->causal == BG_CAUSAL_ONE_EFFORT_IN && n_effort_in > 1) blame = 1;
        if (element->type->causal == BG_CAUSAL_ONE_FLOW_IN && element->n_ports - n_effort_in > 1)
            blame = 0;
        int n_from_sources = 0;
        for (int p = 0; p < element->n_ports; p++) {
            const BgBond *bond = &graph->bonds[element->ports[p]];
            int other = bond->tail == i ? bond->head : bond->tail;
            if ((blame < 0 || receives_effort(bond, i) == blame) &&
                is_source(&graph->elements[other]))
                n_from_sources++;
        }
        for (int p = 0; p < element->n_ports; p++) {
            BgBond *bond = &graph->bonds[element->ports[p]];
            int other = bond->tail == i ? bond->head : bond->tail;
            if (blame >= 0 && receives_effort(bond, i) != blame) continue;
            if (n_from_sources >= 2 && !is_source(&graph->elements[other])) continue;
            bond->conflict = 1;
        }
    }
}

/* Storage that ended in derivative causality: marked, with a warning each. */
static void mark_derivative(BgGraph *graph, BgDiags *diags)
{
    for (int i = 0; i < graph->n_elements; i++) {
        BgElement *element = &graph->elements[i];
        BgCausalPattern causal = element->type->causal;
        if (causal != BG_CAUSAL_STORE_EFFORT && causal != BG_CAUSAL_STORE_FLOW) continue;
        const BgBond *bond = &graph->bonds[element->ports[0]];
        if (bond->stroke == BG_STROKE_NONE) continue;
        if (receives_effort(bond, i) == (causal == BG_CAUSAL_STORE_EFFORT)) continue;
        element->derivative = 1;
        char label[160];
        bg_diag_add(diags, BG_WARNING, BG_ERR_DERIVATIVE, element->loc.file, element->loc.line,
                    BG_STAGE_CAUSALITY,
                    "%s: in derivative causality (bond %s gives it %s); its state depends on "
                    "the others",
                    bg_element_label(element, label, sizeof label), bond->id,
                    causal == BG_CAUSAL_STORE_EFFORT ? "flow" : "effort");
    }
}

BgStatus bg_graph_assign_causality(BgGraph *graph, BgDiags *diags)
{
    if (!graph) return BG_ERR_USAGE;
    if (graph->finished != 1) { /* its ports and expressions are not there yet */
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_CAUSALITY, (BgLoc){graph->file, 0},
                    "the graph is not finished (bg_graph_finish did not return BG_OK)");
        return BG_ERR_USAGE;
    }
    int n = graph->n_elements;
    Scap scap = {.graph = graph, .diags = diags, .status = BG_OK};
    scap.n_free = bg_calloc((size_t)n + 1, sizeof *scap.n_free);
    scap.n_strong = bg_calloc((size_t)n + 1, sizeof *scap.n_strong);
    scap.queue = bg_calloc((size_t)n + 1, sizeof *scap.queue);
    scap.queued = bg_calloc((size_t)n + 1, 1);
    if (!scap.n_free || !scap.n_strong || !scap.queue || !scap.queued) {
        scap.status = BG_ERR_NOMEM;
        bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_CAUSALITY, (BgLoc){graph->file, 0},
                    "out of memory");
        goto done;
    }
    /* a second run starts afresh */
    for (int b = 0; b < graph->n_bonds; b++) {
        graph->bonds[b].stroke = BG_STROKE_NONE;
        graph->bonds[b].conflict = 0;
    }
    for (int i = 0; i < n; i++) {
        scap.n_free[i] = graph->elements[i].n_ports;
        graph->elements[i].conflict = graph->elements[i].derivative = 0;
    }

    /* 1. sources, all at once, so that two sources meeting at a junction are both named */
    for (int i = 0; i < n; i++) {
        BgCausalPattern causal = graph->elements[i].type->causal;
        if (causal != BG_CAUSAL_EFFORT_OUT && causal != BG_CAUSAL_FLOW_OUT) continue;
        int bond = graph->elements[i].ports[0];
        if (graph->bonds[bond].stroke == BG_STROKE_NONE)
            assign(&scap, bond, i, causal == BG_CAUSAL_FLOW_OUT);
        else enqueue(&scap, i); /* bond shared with another source: visit() reports it */
    }
    propagate(&scap);
    /* 2. storage: integral causality preferred */
    for (int i = 0; i < n; i++) {
        BgCausalPattern causal = graph->elements[i].type->causal;
        if (causal == BG_CAUSAL_STORE_EFFORT || causal == BG_CAUSAL_STORE_FLOW)
            choose(&scap, i, causal == BG_CAUSAL_STORE_EFFORT);
    }
    /* 3. resistors: the form their law is written in, else flow in (e = R f) */
    for (int i = 0; i < n; i++) {
        const BgElement *element = &graph->elements[i];
        if (element->type->causal != BG_CAUSAL_FREE) continue;
        int preferred = element->type->preferred_effort_in ? element->type->preferred_effort_in(element) : -1;
        choose(&scap, i, preferred == 1);
    }
    /* 4. whatever is left lies on loops of junctions and two-ports: any stroke will do */
    for (int b = 0; b < graph->n_bonds; b++) {
        if (graph->bonds[b].stroke != BG_STROKE_NONE) continue;
        assign(&scap, b, graph->bonds[b].head, 1);
        propagate(&scap);
    }
    mark_conflict_bonds(graph);
    mark_derivative(graph, diags);

done:
    bg_free(scap.n_free);
    bg_free(scap.n_strong);
    bg_free(scap.queue);
    bg_free(scap.queued);
    graph->causality_done = 1;
    graph->causality_status = scap.status;
    return scap.status;
}

char *bg_graph_causality_report(const BgGraph *graph)
{
    BgBuf buf = {0};
    char label[160];
    if (!graph->causality_done) {
        bg_buf_append(&buf, "causality: not assigned\n");
        return bg_buf_take(&buf);
    }
    int any_derivative = 0;
    for (int i = 0; i < graph->n_elements; i++) any_derivative |= graph->elements[i].derivative;
    bg_buf_printf(&buf, "causality: %s\n",
                  graph->causality_status != BG_OK ? bg_status_message(graph->causality_status)
                  : any_derivative ? "ok, with storage in derivative causality (see below)"
                                   : "ok, all storage in integral causality");
    int n_integral = 0, n_derivative = 0;
    for (int i = 0; i < graph->n_elements; i++) {
        if (!graph->elements[i].type->has_state) continue;
        if (graph->elements[i].derivative) n_derivative++;
        else n_integral++;
    }
    int n_integrals = 0;
    for (int s = 0; s < graph->n_states; s++) n_integrals += graph->states[s].kind == BG_STATE_INTEGRAL;
    bg_buf_printf(&buf, "states (%d):", n_integral + n_integrals);
    const char *separator = " ";
    for (int s = 0; s < graph->n_states; s++) {
        const BgState *state = &graph->states[s];
        if (state->kind == BG_STATE_STORAGE && graph->elements[state->element].derivative) continue;
        if (state->kind == BG_STATE_STORAGE)
            bg_buf_printf(&buf, "%s%s (%s)", separator, state->name,
                          bg_element_label(&graph->elements[state->element], label, sizeof label));
        else bg_buf_printf(&buf, "%s%s (integral)", separator, state->name);
        separator = ", ";
    }
    bg_buf_append(&buf, "\n");
    bg_buf_printf(&buf, "derivative causality (%d):", n_derivative);
    separator = " ";
    for (int i = 0; i < graph->n_elements; i++)
        if (graph->elements[i].derivative) {
            bg_buf_printf(&buf, "%s%s", separator, bg_element_label(&graph->elements[i], label, sizeof label));
            separator = ", ";
        }
    bg_buf_append(&buf, n_derivative ? "\n" : " none\n");
    bg_buf_append(&buf, "strokes (the element named receives effort):\n");
    for (int b = 0; b < graph->n_bonds; b++) {
        const BgBond *bond = &graph->bonds[b];
        const char *tail = graph->elements[bond->tail].id, *head = graph->elements[bond->head].id;
        const char *at = bond->stroke == BG_STROKE_HEAD ? head : bond->stroke == BG_STROKE_TAIL ? tail : NULL;
        bg_buf_printf(&buf, "  %s: %s -> %s, stroke %s%s\n", bond->id, tail, head,
                      at ? "at " : "none", at ? at : "");
    }
    return bg_buf_take(&buf);
}
