/* The port-Hamiltonian form of a causal graph:
 *   dx/dt = (J(x) - R(x)) z + g(x) u,   y = C(x) z + D(x) u,   z = dH/dx
 * over the energy states x (storage in integral causality), the inputs u being the sources.
 *
 * It is read off the analysis form of the equations (BgSystemOptions.coenergy): there every
 * storage element gives its co-energy z_i as a variable, every source its value plus u_k, and
 * every R element its output as a variable w_k with the slope rho_k = dw/dv of its law in its
 * input v. The junction structure (junctions, TF, GY, modulated or not) makes the rates and
 * the R inputs linear in (z, u, w):
 *   dx/dt = M z + G_u u + G_w w,   v = C_v z + D_vu u,   y = C_y z + D_yu u + D_yw w
 * and closing w = rho v for the linear R elements gives
 *   J = M,  R = -G_w rho C_v,  g = G_u + G_w rho D_vu,
 *   C = C_y + D_yw rho C_v,  D = D_yu + D_yw rho D_vu.
 * J and R are computed from different parts of the structure: J + J^T = 0 and R = R^T are
 * then real checks of its power continuity, made symbolically (ex_same_value) and numerically
 * at the evaluation point. A nonlinear R (its slope reads its own port) is not forced into R:
 * it is listed with its law and the column G_w of its port. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "internal.h"

typedef struct {
    int resistor;   /* index among the system's resistors */
    ExNode *column; /* n_x entries: the port's column of G_w */
} NonlinearR;

struct BgPhForm {
    BgSystem *system; /* the analysis form (owned) on the caller's graph */
    const BgGraph *graph;
    ExPool *pool;
    int n_x, n_u, n_other, n_nonlinear;
    int *x_state, *other_state; /* graph state indices */
    ExNode *matrix[BG_PH_N_MATRICES];
    /* As printed: J, g and the reconstruction rates with the model's named signals kept (the
     * paper's beta), where no signal they read depends on a co-energy, input or resistor
     * output; the same function as matrix[] and other_rate[], which give the numbers. */
    ExNode *shown[BG_PH_N_MATRICES], *other_shown;
    int *signals, n_signals; /* the signals the printed entries read, each after those it reads */
    double *value[BG_PH_N_MATRICES];
    ExNode hamiltonian;
    double hamiltonian_value;
    double *input_value; /* u at the point: the sources' own values */
    ExNode *other_rate; /* the reconstruction rates, z written as dH/dx */
    NonlinearR *nonlinear;
    BgPhChecks checks;
    double *vars; /* the evaluation point, per system variable */
};

static void matrix_shape(const BgPhForm *form, BgPhMatrix which, int *rows, int *cols)
{
    int n = form->n_x, m = form->n_u;
    static const int shapes[BG_PH_N_MATRICES][2] = {{0, 0}, {0, 0}, {0, 1}, {1, 0}, {1, 1}};
    *rows = shapes[which][0] ? m : n;
    *cols = shapes[which][1] ? m : n;
}

void bg_ph_free(BgPhForm *form)
{
    if (!form) return;
    for (int k = 0; k < BG_PH_N_MATRICES; k++) {
        if (form->shown[k] != form->matrix[k]) bg_free(form->shown[k]);
        bg_free(form->matrix[k]);
        bg_free(form->value[k]);
    }
    if (form->other_shown != form->other_rate) bg_free(form->other_shown);
    bg_free(form->signals);
    for (int k = 0; k < form->n_nonlinear; k++) bg_free(form->nonlinear[k].column);
    bg_free(form->nonlinear);
    bg_free(form->x_state);
    bg_free(form->other_state);
    bg_free(form->other_rate);
    bg_free(form->vars);
    bg_free(form->input_value);
    bg_system_free(form->system);
    bg_free(form);
}

/* ---- Reading the structure ---- */

typedef struct {
    int first; /* the analysis variables: var >= first */
    int found;
} AnalysisScan;

static void scan_analysis(void *user, int var)
{
    AnalysisScan *scan = user;
    if (var >= scan->first) scan->found = 1;
}

/* 1 if node reads z, u or w (or on out of memory: then it is not trusted either). */
static int reads_analysis(const BgPhForm *form, ExNode node)
{
    AnalysisScan scan = {form->system->var_input0, 0};
    if (ex_visit_vars(form->pool, node, scan_analysis, &scan) < 0) return 1;
    return scan.found;
}

static ExNode coenergy(const BgPhForm *form, int i)
{
    return form->system->var_coenergy0 + form->x_state[i];
}

/* d(node)/d(var) for var in the list, into out[0 .. n). */
static void gradient(BgPhForm *form, ExNode node, const int *vars, int n, ExNode *out)
{
    for (int k = 0; k < n; k++) out[k] = ex_diff(form->pool, node, vars[k]);
}

static int out_of_memory(const BgGraph *graph, BgDiags *diags)
{
    return bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_EQUATIONS, (BgLoc){graph->file, 0},
                       "ph: out of memory");
}

/* The form needs every state independent and no algebraic unknown; says what prevents it. */
static int check_reducible(const BgSystem *system, BgDiags *diags)
{
    const BgGraph *graph = system->graph;
    char label[160];
    for (int s = 0; s < graph->n_states; s++) {
        if (system->dependent_full[s] == EX_NONE) continue;
        const BgElement *element = &graph->elements[graph->states[s].element];
        return bg_element_error(
            diags, BG_ERR_CAUSALITY, BG_STAGE_EQUATIONS, element,
            "no port-Hamiltonian form: it is in derivative causality, so its state '%s' is "
            "fixed by the others and is no independent energy variable (combine it with the "
            "storage it is tied to)",
            graph->states[s].name);
    }
    if (system->n_algebraic > 0) {
        const BgAlgebraic *a = &system->algebraic[0];
        const BgElement *element = &graph->elements[a->element];
        return bg_element_error(
            diags, BG_ERR_ALGEBRAIC, BG_STAGE_EQUATIONS, element,
            "no port-Hamiltonian form: %s (%s) is an algebraic unknown of the equations "
            "(%s), and the form is read off explicit rates",
            bg_var_name(graph, a->var), bg_element_label(element, label, sizeof label),
            a->torn ? "an algebraic loop is torn there" : "an implicit law");
    }
    return 0;
}

/* Which states are energy states and which are reconstructed. */
static int sort_states(BgPhForm *form)
{
    const BgGraph *graph = form->graph;
    form->x_state = bg_malloc(((size_t)graph->n_states + 1) * sizeof(int));
    form->other_state = bg_malloc(((size_t)graph->n_states + 1) * sizeof(int));
    if (!form->x_state || !form->other_state) return -1;
    for (int s = 0; s < graph->n_states; s++) {
        if (graph->states[s].kind == BG_STATE_STORAGE) form->x_state[form->n_x++] = s;
        else form->other_state[form->n_other++] = s;
    }
    form->n_u = form->system->n_inputs;
    return 0;
}

/* A matrix of n entries, each EX_NONE. */
static ExNode *new_matrix(int n)
{
    ExNode *m = bg_malloc(((size_t)n + 1) * sizeof *m);
    if (m)
        for (int k = 0; k < n; k++) m[k] = EX_NONE;
    return m;
}

/* The structure's pieces (M, G_u, G_w; C_v, D_vu; C_y, D_yu, D_yw), checked linear. */
typedef struct {
    ExNode *m, *gu, *gw, *cv, *dvu, *dvw, *cy, *dyu, *dyw;
    int *z_vars, *u_vars, *w_vars;
} Structure;

static void structure_free(Structure *st)
{
    bg_free(st->m);
    bg_free(st->gu);
    bg_free(st->gw);
    bg_free(st->cv);
    bg_free(st->dvu);
    bg_free(st->dvw);
    bg_free(st->cy);
    bg_free(st->dyu);
    bg_free(st->dyw);
    bg_free(st->z_vars);
    bg_free(st->u_vars);
    bg_free(st->w_vars);
}

/* The rows of one block: each expression differentiated by z, u and w, its drift 0. Reports
 * (what, row name) when a row is not linear in them. */
static int read_rows(BgPhForm *form, Structure *st, ExSubst *zero, const ExNode *rows, int n_rows,
                     ExNode *dz, ExNode *du, ExNode *dw, const char *what,
                     const char *(*row_name)(const BgPhForm *, int), BgDiags *diags)
{
    const BgSystem *system = form->system;
    int n = form->n_x, m = form->n_u, r = system->n_resistors;
    for (int i = 0; i < n_rows; i++) {
        ExNode rest = ex_subst_apply(zero, rows[i]); /* what (z, u, w) = 0 leaves */
        if (rest == EX_NONE) return out_of_memory(form->graph, diags);
        double constant;
        if (!ex_is_const(form->pool, rest, &constant) || constant != 0) {
            char *text = ex_print(form->pool, rest, bg_system_var_name_fn, (void *)system);
            bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_EQUATIONS, (BgLoc){form->graph->file, 0},
                        "no port-Hamiltonian form: %s %s has a part that no co-energy, input "
                        "or resistor drives: %s (a modulated source that reads the states?)",
                        what, row_name(form, i), text ? text : "?");
            bg_free(text);
            return -1;
        }
        gradient(form, rows[i], st->z_vars, n, dz + (size_t)i * n);
        gradient(form, rows[i], st->u_vars, m, du + (size_t)i * m);
        gradient(form, rows[i], st->w_vars, r, dw + (size_t)i * r);
        for (int k = 0; k < n + m + r; k++) {
            ExNode entry = k < n ? dz[(size_t)i * n + k]
                           : k < n + m ? du[(size_t)i * m + k - n]
                                       : dw[(size_t)i * r + k - n - m];
            if (entry == EX_NONE) return out_of_memory(form->graph, diags);
            if (reads_analysis(form, entry))
                return bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_EQUATIONS,
                                   (BgLoc){form->graph->file, 0},
                                   "no port-Hamiltonian form: %s %s is not linear in the "
                                   "co-energies, inputs and resistor outputs (an element "
                                   "modulated by an effort or flow?)",
                                   what, row_name(form, i));
        }
    }
    return 0;
}

static const char *state_row(const BgPhForm *form, int i)
{
    return form->graph->states[form->x_state[i]].name;
}

static const char *resistor_row(const BgPhForm *form, int k)
{
    return form->graph->elements[form->system->resistor_element[k]].id;
}

static const char *input_row(const BgPhForm *form, int k)
{
    return form->graph->elements[form->system->input_element[k]].id;
}

static int read_structure(BgPhForm *form, Structure *st, BgDiags *diags)
{
    const BgSystem *system = form->system;
    int n = form->n_x, m = form->n_u, r = system->n_resistors;
    size_t nn = (size_t)n, mm = (size_t)m, rr = (size_t)r;
    st->z_vars = bg_malloc((nn + 1) * sizeof(int));
    st->u_vars = bg_malloc((mm + 1) * sizeof(int));
    st->w_vars = bg_malloc((rr + 1) * sizeof(int));
    st->m = new_matrix(n * n), st->gu = new_matrix(n * m), st->gw = new_matrix(n * r);
    st->cv = new_matrix(r * n), st->dvu = new_matrix(r * m), st->dvw = new_matrix(r * r);
    st->cy = new_matrix(m * n), st->dyu = new_matrix(m * m), st->dyw = new_matrix(m * r);
    ExNode *rates = new_matrix(n);
    int n_zero = system->n_vars;
    ExNode *zero_map = new_matrix(n_zero);
    ExSubst *zero = NULL;
    int status = -1;
    if (!st->z_vars || !st->u_vars || !st->w_vars || !st->m || !st->gu || !st->gw || !st->cv ||
        !st->dvu || !st->dvw || !st->cy || !st->dyu || !st->dyw || !rates || !zero_map)
        goto nomem;
    for (int i = 0; i < n; i++) st->z_vars[i] = coenergy(form, i);
    for (int k = 0; k < m; k++) st->u_vars[k] = system->var_input0 + k;
    for (int k = 0; k < r; k++) st->w_vars[k] = system->var_resistor0 + k;
    for (int v = system->var_input0; v < n_zero; v++) zero_map[v] = ex_const(form->pool, 0);
    if (!(zero = ex_subst_new(form->pool, zero_map, n_zero))) goto nomem;
    for (int i = 0; i < n; i++) rates[i] = system->rate_full[form->x_state[i]];
    if (read_rows(form, st, zero, rates, n, st->m, st->gu, st->gw, "the rate of", state_row,
                  diags) < 0 ||
        read_rows(form, st, zero, system->resistor_input, r, st->cv, st->dvu, st->dvw,
                  "the input of R", resistor_row, diags) < 0 ||
        read_rows(form, st, zero, system->input_conjugate, m, st->cy, st->dyu, st->dyw,
                  "the output of source", input_row, diags) < 0)
        goto done;
    for (int k = 0; k < r * r; k++) {
        double value;
        if (ex_is_const(form->pool, st->dvw[k], &value) && value == 0) continue;
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_EQUATIONS, (BgLoc){form->graph->file, 0},
                    "no port-Hamiltonian form in matrices: the output of R '%s' drives the "
                    "input of R '%s' directly (a resistive network without storage between: "
                    "combine them into one R)",
                    resistor_row(form, k % r), resistor_row(form, k / r));
        goto done;
    }
    status = 0;
    goto done;
nomem:
    out_of_memory(form->graph, diags);
done:
    ex_subst_free(zero);
    bg_free(zero_map);
    bg_free(rates);
    return status;
}

/* sum over the linear R elements k of a[i][k] rho_k b[k][j], plus base (may be EX_NONE: 0). */
static ExNode close_resistors(BgPhForm *form, const int8_t *linear, ExNode base, const ExNode *a,
                              int i, const ExNode *b, int j, int b_cols)
{
    const BgSystem *system = form->system;
    int r = system->n_resistors;
    ExNode sum = base == EX_NONE ? ex_const(form->pool, 0) : base;
    for (int k = 0; k < r; k++) {
        if (!linear[k]) continue;
        ExNode term = ex_mul(form->pool, ex_mul(form->pool, a[(size_t)i * r + k],
                                                system->resistor_slope[k]),
                             b[(size_t)k * b_cols + j]);
        sum = ex_add(form->pool, sum, term);
    }
    return sum;
}

static int assemble(BgPhForm *form, const Structure *st, BgDiags *diags)
{
    const BgSystem *system = form->system;
    ExPool *pool = form->pool;
    int n = form->n_x, m = form->n_u, r = system->n_resistors;
    int8_t *linear = bg_calloc((size_t)r + 1, 1);
    int missing = 0;
    for (int k = 0; k < BG_PH_N_MATRICES; k++) {
        int rows, cols;
        matrix_shape(form, (BgPhMatrix)k, &rows, &cols);
        missing |= !(form->matrix[k] = new_matrix(rows * cols));
    }
    form->nonlinear = bg_calloc((size_t)r + 1, sizeof *form->nonlinear);
    if (!linear || !form->nonlinear || missing) {
        bg_free(linear);
        return out_of_memory(form->graph, diags);
    }
    for (int k = 0; k < r; k++) {
        linear[k] = !reads_analysis(form, system->resistor_slope[k]);
        if (linear[k]) continue;
        NonlinearR *nl = &form->nonlinear[form->n_nonlinear++];
        nl->resistor = k;
        nl->column = new_matrix(n);
        if (!nl->column) {
            bg_free(linear);
            return out_of_memory(form->graph, diags);
        }
        for (int i = 0; i < n; i++) nl->column[i] = st->gw[(size_t)i * r + k];
    }
    ExNode *j = form->matrix[BG_PH_J], *rm = form->matrix[BG_PH_R], *g = form->matrix[BG_PH_G];
    ExNode *c = form->matrix[BG_PH_C], *d = form->matrix[BG_PH_D];
    for (int i = 0; i < n; i++)
        for (int col = 0; col < n; col++) {
            j[i * n + col] = st->m[i * n + col];
            rm[i * n + col] =
                ex_neg(pool, close_resistors(form, linear, EX_NONE, st->gw, i, st->cv, col, n));
        }
    for (int i = 0; i < n; i++)
        for (int l = 0; l < m; l++)
            g[i * m + l] = close_resistors(form, linear, st->gu[i * m + l], st->gw, i, st->dvu, l, m);
    for (int l = 0; l < m; l++) {
        for (int col = 0; col < n; col++)
            c[l * n + col] = close_resistors(form, linear, st->cy[l * n + col], st->dyw, l, st->cv,
                                             col, n);
        for (int l2 = 0; l2 < m; l2++)
            d[l * m + l2] = close_resistors(form, linear, st->dyu[l * m + l2], st->dyw, l,
                                            st->dvu, l2, m);
    }
    bg_free(linear);
    for (int k = 0; k < BG_PH_N_MATRICES; k++) {
        int rows, cols;
        matrix_shape(form, (BgPhMatrix)k, &rows, &cols);
        for (int e = 0; e < rows * cols; e++)
            if (form->matrix[k][e] == EX_NONE) return out_of_memory(form->graph, diags);
    }
    return 0;
}

/* The reconstruction rates, and H: z written as dH/dx. */
static int reconstruct(BgPhForm *form, BgDiags *diags)
{
    const BgSystem *system = form->system;
    const BgGraph *graph = form->graph;
    form->hamiltonian = system->energy;
    form->other_rate = new_matrix(form->n_other);
    ExNode *map = new_matrix(system->n_vars);
    ExSubst *subst = NULL;
    int status = -1;
    if (form->other_rate && map) {
        for (int i = 0; i < form->n_x; i++)
            map[coenergy(form, i)] =
                ex_diff(form->pool, system->energy, graph->states[form->x_state[i]].var);
        for (int k = 0; k < system->n_inputs; k++)
            map[system->var_input0 + k] = ex_const(form->pool, 0);
        subst = ex_subst_new(form->pool, map, system->n_vars);
    }
    if (subst) {
        status = 0;
        for (int i = 0; i < form->n_other; i++)
            if ((form->other_rate[i] =
                     ex_subst_apply(subst, system->rate_full[form->other_state[i]])) == EX_NONE)
                status = -1;
    }
    ex_subst_free(subst);
    bg_free(map);
    return status < 0 ? out_of_memory(graph, diags) : 0;
}

/* ---- As printed: the named signals kept ---- */

typedef struct {
    const BgPhForm *form;
    int usable; /* every signal read depends on no analysis variable */
    int8_t *listed;
    int *list, n_list, failed;
} SignalScan;

static void scan_signal(void *user, int var)
{
    SignalScan *scan = user;
    const BgGraph *graph = scan->form->graph;
    if (var >= graph->n_vars || graph->vars[var].kind != BG_VAR_SIGNAL) return;
    int k = graph->vars[var].index;
    if (reads_analysis(scan->form, scan->form->system->signal_full[k])) scan->usable = 0;
    if (scan->listed && !scan->listed[k]) {
        scan->listed[k] = 1;
        scan->list[scan->n_list++] = k;
    }
}

/* 1 if node's signals may be kept: none depends on z, u or w. */
static int keeps_signals(const BgPhForm *form, ExNode node)
{
    SignalScan scan = {form, 1, NULL, NULL, 0, 0};
    if (ex_visit_vars(form->pool, node, scan_signal, &scan) < 0) return 0;
    return scan.usable;
}

/* J's and g's rows and the reconstruction rates from the rates' kept forms where they can be
 * (g only in a row no R enters: R's closing is in full form), and the signals they read. */
static int show_with_signals(BgPhForm *form, const Structure *st, BgDiags *diags)
{
    const BgSystem *system = form->system;
    const BgGraph *graph = form->graph;
    int n = form->n_x, m = form->n_u, r = system->n_resistors;
    for (int k = 0; k < BG_PH_N_MATRICES; k++) form->shown[k] = form->matrix[k];
    form->other_shown = form->other_rate;
    if (graph->n_signals == 0) return 0;
    ExNode *j = new_matrix(n * n), *g = new_matrix(n * m), *other = new_matrix(form->n_other);
    ExNode *map = new_matrix(system->n_vars);
    SignalScan scan = {form, 1, bg_calloc((size_t)graph->n_signals + 1, 1),
                       bg_malloc(((size_t)graph->n_signals + 1) * sizeof(int)), 0, 0};
    ExSubst *subst = NULL;
    int status = -1;
    if (!j || !g || !other || !map || !scan.listed || !scan.list) goto done;
    memcpy(j, form->matrix[BG_PH_J], (size_t)n * n * sizeof *j);
    memcpy(g, form->matrix[BG_PH_G], (size_t)n * m * sizeof *g);
    memcpy(other, form->other_rate, (size_t)form->n_other * sizeof *other);
    for (int i = 0; i < n; i++) {
        ExNode kept = system->rate[form->x_state[i]];
        if (!keeps_signals(form, kept)) continue;
        for (int c = 0; c < n; c++) j[i * n + c] = ex_diff(form->pool, kept, coenergy(form, c));
        int resistive = 0;
        for (int k = 0; k < r; k++) {
            double value;
            resistive |= !ex_is_const(form->pool, st->gw[(size_t)i * r + k], &value) || value != 0;
        }
        for (int l = 0; l < m && !resistive; l++)
            g[i * m + l] = ex_diff(form->pool, kept, system->var_input0 + l);
    }
    for (int i = 0; i < n; i++)
        map[coenergy(form, i)] =
            ex_diff(form->pool, system->energy, graph->states[form->x_state[i]].var);
    for (int k = 0; k < m; k++) map[system->var_input0 + k] = ex_const(form->pool, 0);
    if (!(subst = ex_subst_new(form->pool, map, system->n_vars))) goto done;
    for (int i = 0; i < form->n_other; i++) {
        ExNode kept = system->rate[form->other_state[i]];
        if (keeps_signals(form, kept)) other[i] = ex_subst_apply(subst, kept);
    }
    /* the signals read, then the signals those read */
    for (int e = 0; e < n * n; e++) ex_visit_vars(form->pool, j[e], scan_signal, &scan);
    for (int e = 0; e < n * m; e++) ex_visit_vars(form->pool, g[e], scan_signal, &scan);
    for (int i = 0; i < form->n_other; i++)
        ex_visit_vars(form->pool, other[i], scan_signal, &scan);
    for (int k = 0; k < scan.n_list; k++)
        ex_visit_vars(form->pool, system->signal_keep[scan.list[k]], scan_signal, &scan);
    status = 0;
    for (int e = 0; e < n * n; e++) status |= j[e] == EX_NONE ? -1 : 0;
    for (int e = 0; e < n * m; e++) status |= g[e] == EX_NONE ? -1 : 0;
    for (int i = 0; i < form->n_other; i++) status |= other[i] == EX_NONE ? -1 : 0;
done:
    ex_subst_free(subst);
    bg_free(map);
    bg_free(scan.listed);
    if (status < 0) {
        bg_free(j);
        bg_free(g);
        bg_free(other);
        bg_free(scan.list);
        return out_of_memory(graph, diags);
    }
    form->shown[BG_PH_J] = j;
    form->shown[BG_PH_G] = g;
    form->other_shown = other;
    /* graph signals are in dependency order: listing them so puts each after those it reads */
    for (int a = 1; a < scan.n_list; a++)
        for (int b = a; b > 0 && scan.list[b] < scan.list[b - 1]; b--) {
            int swap = scan.list[b];
            scan.list[b] = scan.list[b - 1];
            scan.list[b - 1] = swap;
        }
    form->signals = scan.list;
    form->n_signals = scan.n_list;
    return 0;
}

/* ---- Numbers at the point, and the checks ---- */

static int evaluate(BgPhForm *form, const BgModel *model, double t, const double *x,
                    BgDiags *diags)
{
    const BgGraph *graph = form->graph;
    form->vars = bg_calloc((size_t)form->system->n_vars + 1, sizeof(double));
    if (!form->vars) return out_of_memory(graph, diags);
    for (int p = 0; p < graph->n_params; p++) form->vars[graph->params[p].var] = model->params[p];
    form->vars[graph->var_time] = t;
    for (int i = 0; i < model->n_states; i++) form->vars[model->unknown_var[i]] = x[i];
    /* a modulated source may read an effort or a flow: z at the point, for its value */
    for (int i = 0; i < form->n_x; i++)
        form->vars[coenergy(form, i)] =
            ex_eval(form->pool,
                    ex_diff(form->pool, form->hamiltonian, graph->states[form->x_state[i]].var),
                    form->vars);
    form->input_value = bg_calloc((size_t)form->n_u + 1, sizeof(double));
    if (!form->input_value) return out_of_memory(graph, diags);
    for (int k = 0; k < form->n_u; k++)
        form->input_value[k] = ex_eval(form->pool, form->system->input_value[k], form->vars);
    for (int k = 0; k < BG_PH_N_MATRICES; k++) {
        int rows, cols;
        matrix_shape(form, (BgPhMatrix)k, &rows, &cols);
        form->value[k] = bg_calloc((size_t)rows * cols + 1, sizeof(double));
        if (!form->value[k]) return out_of_memory(graph, diags);
        for (int e = 0; e < rows * cols; e++)
            form->value[k][e] = ex_eval(form->pool, form->matrix[k][e], form->vars);
    }
    form->hamiltonian_value = ex_eval(form->pool, form->hamiltonian, form->vars);
    return 0;
}

/* min over answers: 1 when every one is 1, -1 when some is undecided and none is 0. */
static int combine(int so_far, int answer)
{
    if (so_far == 0 || answer == 0) return 0;
    return so_far < 0 || answer < 0 ? -1 : 1;
}

static int check(BgPhForm *form, BgDiags *diags)
{
    ExPool *pool = form->pool;
    int n = form->n_x, m = form->n_u;
    const ExNode *j = form->matrix[BG_PH_J], *r = form->matrix[BG_PH_R];
    const ExNode *g = form->matrix[BG_PH_G], *c = form->matrix[BG_PH_C];
    const double *jv = form->value[BG_PH_J], *rv = form->value[BG_PH_R];
    const double *gv = form->value[BG_PH_G], *cv = form->value[BG_PH_C];
    BgPhChecks *out = &form->checks;
    out->j_skew = out->r_symmetric = out->output_conjugate = 1;
    for (int a = 0; a < n; a++) {
        for (int b = a; b < n; b++) {
            out->j_skew = combine(out->j_skew, ex_same_value(pool, j[a * n + b],
                                                             ex_neg(pool, j[b * n + a])));
            out->r_symmetric =
                combine(out->r_symmetric, ex_same_value(pool, r[a * n + b], r[b * n + a]));
            out->j_skew_error = fmax(out->j_skew_error, fabs(jv[a * n + b] + jv[b * n + a]));
            out->r_symmetry_error = fmax(out->r_symmetry_error, fabs(rv[a * n + b] - rv[b * n + a]));
        }
    }
    for (int l = 0; l < m; l++)
        for (int i = 0; i < n; i++) {
            out->output_conjugate = combine(out->output_conjugate,
                                            ex_same_value(pool, c[l * n + i], g[i * m + l]));
            out->output_error = fmax(out->output_error, fabs(cv[l * n + i] - gv[i * m + l]));
        }
    /* C = g^T shown: print C as g's transpose, signals kept alike */
    if (out->output_conjugate == 1 && form->shown[BG_PH_G] != form->matrix[BG_PH_G]) {
        ExNode *shown = new_matrix(m * n);
        if (!shown) return out_of_memory(form->graph, diags);
        for (int l = 0; l < m; l++)
            for (int i = 0; i < n; i++) shown[l * n + i] = form->shown[BG_PH_G][i * m + l];
        form->shown[BG_PH_C] = shown;
    }
    out->r_min_eigenvalue = 0;
    if (n == 0) return 0;
    double *sym = bg_malloc((size_t)n * n * sizeof *sym), *re = bg_malloc((size_t)n * sizeof *re);
    double *im = bg_malloc((size_t)n * sizeof *im);
    int status = sym && re && im ? 0 : out_of_memory(form->graph, diags);
    if (status == 0) {
        /* R's eigenvalues are real: its symmetric part's, computed as such */
        for (int a = 0; a < n; a++)
            for (int b = 0; b < n; b++) sym[a * n + b] = (rv[a * n + b] + rv[b * n + a]) / 2;
        status = bg_eigenvalues(n, sym, re, im, diags) == BG_OK ? 0 : -1;
        out->r_min_eigenvalue = re[0];
        for (int a = 1; a < n && status == 0; a++)
            out->r_min_eigenvalue = fmin(out->r_min_eigenvalue, re[a]);
    }
    bg_free(sym);
    bg_free(re);
    bg_free(im);
    return status;
}

BgStatus bg_ph_form(BgGraph *graph, const BgModel *model, double t, const double *x,
                    BgPhForm **out, BgDiags *diags)
{
    if (out) *out = NULL;
    if (!graph || !model || !out) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_EQUATIONS, (BgLoc){NULL, 0}, "ph: no model");
        return BG_ERR_USAGE;
    }
    BgSystemOptions options;
    bg_system_options_init(&options);
    options.inputs = options.coenergy = 1;
    BgPhForm *form = bg_calloc(1, sizeof *form);
    if (!form) return out_of_memory(graph, diags), BG_ERR_NOMEM;
    form->graph = graph;
    form->pool = graph->pool;
    /* the plain system (the model's) has said every note and warning about these equations
     * already: only this build's errors are passed on */
    BgDiags *own = bg_diags_new();
    form->system = own ? bg_system_build_with(graph, &options, own) : NULL;
    for (int k = 0; own && k < bg_diags_count(own); k++) {
        const BgDiag *d = bg_diags_get(own, k);
        if (d->severity == BG_ERROR)
            bg_diag_add(diags, d->severity, d->code, d->file, d->line, d->stage, "%s", d->message);
    }
    if (!own) out_of_memory(graph, diags);
    bg_diags_free(own);
    Structure st = {0};
    int status = form->system ? 0 : -1;
    if (status == 0) status = check_reducible(form->system, diags);
    if (status == 0 && model->n_states != graph->n_states)
        status = bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_EQUATIONS, (BgLoc){graph->file, 0},
                             "ph: the model was not compiled from this graph");
    if (status == 0 && sort_states(form) < 0) status = out_of_memory(graph, diags);
    if (status == 0) status = read_structure(form, &st, diags);
    if (status == 0) status = assemble(form, &st, diags);
    if (status == 0) status = reconstruct(form, diags);
    if (status == 0) status = show_with_signals(form, &st, diags);
    if (status == 0) status = evaluate(form, model, t, x ? x : model->y0, diags);
    if (status == 0) status = check(form, diags);
    structure_free(&st);
    if (status == 0) {
        *out = form;
        return BG_OK;
    }
    bg_ph_free(form);
    return bg_diags_errors(diags) > 0 ? bg_diags_get(diags, bg_diags_count(diags) - 1)->code
                                      : BG_ERR_USAGE;
}

/* ---- Accessors ---- */

int bg_ph_n_states(const BgPhForm *form)
{
    return form->n_x;
}

int bg_ph_n_inputs(const BgPhForm *form)
{
    return form->n_u;
}

int bg_ph_n_reconstructed(const BgPhForm *form)
{
    return form->n_other;
}

const char *bg_ph_state_name(const BgPhForm *form, int i)
{
    return i >= 0 && i < form->n_x ? state_row(form, i) : NULL;
}

const char *bg_ph_input_name(const BgPhForm *form, int k)
{
    return k >= 0 && k < form->n_u ? input_row(form, k) : NULL;
}

const char *bg_ph_reconstructed_name(const BgPhForm *form, int i)
{
    return i >= 0 && i < form->n_other ? form->graph->states[form->other_state[i]].name : NULL;
}

void bg_ph_matrix_size(const BgPhForm *form, BgPhMatrix which, int *rows, int *cols)
{
    matrix_shape(form, which, rows, cols);
}

const double *bg_ph_values(const BgPhForm *form, BgPhMatrix which)
{
    return form->value[which];
}

static char *print_node(const BgPhForm *form, ExNode node, int latex)
{
    void *names = form->system;
    node = ex_simplify(form->pool, node);
    return latex ? ex_print_latex(form->pool, node, bg_system_var_name_fn, names)
                 : ex_print(form->pool, node, bg_system_var_name_fn, names);
}

char *bg_ph_entry(const BgPhForm *form, BgPhMatrix which, int row, int col, int latex)
{
    int rows, cols;
    matrix_shape(form, which, &rows, &cols);
    if (row < 0 || row >= rows || col < 0 || col >= cols) return NULL;
    return print_node(form, form->shown[which][row * cols + col], latex);
}

char *bg_ph_hamiltonian(const BgPhForm *form, int latex)
{
    return print_node(form, form->hamiltonian, latex);
}

double bg_ph_hamiltonian_value(const BgPhForm *form)
{
    return form->hamiltonian_value;
}

const double *bg_ph_input_values(const BgPhForm *form)
{
    return form->input_value;
}

char *bg_ph_reconstruction(const BgPhForm *form, int i, int latex)
{
    return i >= 0 && i < form->n_other ? print_node(form, form->other_shown[i], latex) : NULL;
}

double bg_ph_reconstruction_value(const BgPhForm *form, int i)
{
    return i >= 0 && i < form->n_other ? ex_eval(form->pool, form->other_rate[i], form->vars)
                                       : NAN;
}

void bg_ph_checks(const BgPhForm *form, BgPhChecks *checks)
{
    *checks = form->checks;
}

int bg_ph_n_nonlinear(const BgPhForm *form)
{
    return form->n_nonlinear;
}

const char *bg_ph_nonlinear_id(const BgPhForm *form, int k)
{
    if (k < 0 || k >= form->n_nonlinear) return NULL;
    return resistor_row(form, form->nonlinear[k].resistor);
}

const char *bg_ph_nonlinear_law(const BgPhForm *form, int k, const char **attribute)
{
    if (k < 0 || k >= form->n_nonlinear) return NULL;
    const BgElement *element =
        &form->graph->elements[form->system->resistor_element[form->nonlinear[k].resistor]];
    for (int a = 0; a < element->type->n_attrs; a++) {
        if (!element->attr_text[a] || element->type->attrs[a].kind != BG_ATTR_EXPR) continue;
        if (attribute) *attribute = element->type->attrs[a].name;
        return element->attr_text[a];
    }
    return NULL;
}

char *bg_ph_nonlinear_port(const BgPhForm *form, int k, int i, int latex)
{
    if (k < 0 || k >= form->n_nonlinear || i < 0 || i >= form->n_x) return NULL;
    return print_node(form, form->nonlinear[k].column[i], latex);
}

char *bg_ph_latex_name(const char *name)
{
    return ex_latex_name(name);
}

int bg_ph_n_signals(const BgPhForm *form)
{
    return form->n_signals;
}

const char *bg_ph_signal_name(const BgPhForm *form, int k)
{
    return k >= 0 && k < form->n_signals ? form->graph->signals[form->signals[k]].name : NULL;
}

char *bg_ph_signal(const BgPhForm *form, int k, int latex)
{
    if (k < 0 || k >= form->n_signals) return NULL;
    return print_node(form, form->system->signal_keep[form->signals[k]], latex);
}
