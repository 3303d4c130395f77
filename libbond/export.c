/* Export: a model as plain C99 (bond export-c). MODEL.h and MODEL.c hold the rates (or the DAE
 * residual), the analytic Jacobian on its compressed-column pattern, the outputs, H, the result
 * row and the energy audit's power and its gradient, with the parameters in a struct the caller
 * may change at run time; MODEL_main.c, on request, integrates them with IDA and writes bond
 * simulate's CSV.
 *
 * The expressions are the system's own, before compile folds the parameters' values into them
 * (compile.c's fold_equations): a parameter is read as p->NAME, so every value the C computes
 * follows the struct. The statements come from native.c's emitter (emit.h): one rounded
 * operation per node, the same libm calls as the tape, so that MODEL.c compiled with
 * -ffp-contract=off and the transcendental functions not folded by the compiler gives the bits
 * of a tape of the same (unfolded) expressions. The compiled model's tapes are folded, and
 * folding may reassociate constants (R/L*x becomes 12*x): against those the agreement is to a
 * few ulps per operation, not to the bit (tests/test_export.c measures both).
 *
 * The model is compiled too, with the file's values: what bond simulate refuses is refused here
 * with the same messages, and the compiled model gives the order of the unknowns, the column
 * names and the checks of a DAE's index. Switched laws (tables among them: the parser builds
 * them from comparisons) are modes, as modes.c makes them for the solver (freeze_modes below):
 * the equations, the Jacobian and the power read each comparison's outcome from the params
 * struct's modes, MODEL_switches gives the switch functions whose zeros are the events, and
 * MODEL_main.c handles the events as solve.c does. The row keeps its comparisons, as the
 * compiled model's row does. */
#include <math.h>
#include <stddef.h>
#include <stdlib.h>
#include <string.h>

#include "emit.h"
#include "internal.h"

/* Where a variable of the system comes from in the exported C. */
typedef enum {
    LEAF_NONE, /* not readable by exported code (a bond variable that is no unknown, ...) */
    LEAF_T,
    LEAF_PARAM,
    LEAF_Y,
    LEAF_YP,
    LEAF_CJ,
    LEAF_U,
    LEAF_MODE /* a switched law's comparison, frozen: p->modes_[index] */
} LeafKind;

typedef struct {
    LeafKind kind;
    int index;
} Leaf;

/* The kinds a function may read: a bit per LeafKind. */
#define READS(kind) (1u << (kind))

/* A Jacobian on its structural pattern, in compressed columns with rows sorted. */
typedef struct {
    int *colptr, *rows, nnz;
    ExNode *entries;
} Sparse;

typedef struct {
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
    ExPool *pool;
    BgDiags *diags;
    const BgExportOptions *options;
    char *name;          /* MODEL */
    char **param_ident;  /* per parameter: its member name in MODEL_params */
    int *input_of;       /* per system input: its index in u, or -1 (set to 0) */
    int n_inputs;        /* u's size: the sources named by options */
    int *input_source;   /* per u entry: the system input */
    Leaf *leaf;          /* per system variable */
    int explicit_ode, n_states, n_unknowns;
    /* the roots, in the system's pool, inputs not named set to 0 */
    ExNode *equations;   /* explicit: f_i (n_states); DAE: F_i (n_unknowns) */
    ExNode *jac_entries; /* jac_nnz, CSC order */
    int *jac_colptr, *jac_rows, jac_nnz;
    Sparse input_jac;    /* d(equations)/du: columns the inputs */
    Sparse output_jac;   /* d(outputs, H)/d(y, yp, u): rows the outputs then H */
    ExNode *row_roots;   /* every graph state, the signals, H, P_supply, P_diss */
    int n_row;
    ExNode *inits;       /* per unknown */
    ExNode power[2];
    /* E's row of MODEL_main.c's iteration matrix: -(dP/dy_j + cj dP/dy'_j), P = P_supply -
     * P_diss, in the unknowns power_jac_columns[k] (sorted) that P depends on */
    ExNode *power_jac_entries;
    int *power_jac_columns, power_jac_nnz;
    /* the switched laws (as modes.c freezes them): the comparisons of the equations, the
     * Jacobian and the power become modes, g_m = left - right */
    int n_modes;
    ExNode *switches;    /* n_modes */
    int8_t *mode_op;     /* EX_LT .. EX_NE */
    char *modes_member;  /* the modes' member of MODEL_params: "modes_" unless a parameter has it */
    /* while emitting */
    const char *state_array; /* "x" or "y" */
    int yp_nullable;         /* the function's yp may be NULL: read as zeros */
    BgBuf header, source, main_source;
    int out_of_memory;
} Export;

static int ran_out(Export *x)
{
    x->out_of_memory = 1;
    return -1;
}

static BgLoc file_loc(const Export *x)
{
    return (BgLoc){x->graph->file, 0};
}

/* ---- Names ----------------------------------------------------------------------------------- */

/* C99's keywords and the object-like macros of <math.h> and <stddef.h>: a member or a prefix
 * of these names would not compile. */
static int is_reserved_c(const char *name)
{
    static const char *const words[] = {
        "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else",
        "enum", "extern", "float", "for", "goto", "if", "inline", "int", "long", "register",
        "restrict", "return", "short", "signed", "sizeof", "static", "struct", "switch",
        "typedef", "union", "unsigned", "void", "volatile", "while", "_Bool", "_Complex",
        "_Imaginary", "NAN", "INFINITY", "HUGE_VAL", "HUGE_VALF", "HUGE_VALL", "NULL",
        "math_errhandling", "MATH_ERRNO", "MATH_ERREXCEPT", "offsetof", "isfinite", "isnan",
        "isinf", "signbit", "fpclassify", "isnormal"};
    for (size_t i = 0; i < sizeof words / sizeof words[0]; i++)
        if (strcmp(name, words[i]) == 0) return 1;
    /* FP_*, M_* (POSIX's constants) and _X / __x (the implementation's) */
    return strncmp(name, "FP_", 3) == 0 || strncmp(name, "M_", 2) == 0 ||
           (name[0] == '_' && (name[1] == '_' || (name[1] >= 'A' && name[1] <= 'Z')));
}

/* name as a C identifier (caller frees): other characters become '_', a leading digit gets
 * "m_" before it, a reserved word a trailing '_'. */
static char *c_identifier(const char *name)
{
    size_t length = strlen(name);
    char *out = bg_malloc(length + 4);
    if (!out) return NULL;
    char *p = out;
    if (length == 0 || (name[0] >= '0' && name[0] <= '9')) *p++ = 'm', *p++ = '_';
    for (size_t i = 0; i < length; i++) *p++ = ex_is_name_char(name[i]) ? name[i] : '_';
    *p = '\0';
    if (is_reserved_c(out)) *p++ = '_', *p = '\0';
    return out;
}

/* The model's name: the file's name attribute, else its file name without directory and
 * extension. */
static char *model_identifier(const BgGraph *graph)
{
    const char *base = graph->name;
    char stem[256];
    if (!base || !*base) {
        const char *file = graph->file ? graph->file : "model";
        const char *slash = strrchr(file, '/');
        snprintf(stem, sizeof stem, "%s", slash ? slash + 1 : file);
        char *dot = strrchr(stem, '.');
        if (dot && dot != stem) *dot = '\0';
        base = stem;
    }
    return c_identifier(base);
}

/* The parameters' member names, made unique (a.b and a_b both give a_b: the second is a_b_2). */
static int name_params(Export *x)
{
    const BgGraph *graph = x->graph;
    x->param_ident = bg_calloc((size_t)graph->n_params + 1, sizeof(char *));
    if (!x->param_ident) return ran_out(x);
    for (int p = 0; p < graph->n_params; p++) {
        char *base = c_identifier(graph->params[p].name), *ident = base ? bg_strdup(base) : NULL;
        for (int suffix = 2, taken = 1; ident && taken; suffix++) {
            taken = 0;
            for (int q = 0; q < p && !taken; q++) taken = strcmp(x->param_ident[q], ident) == 0;
            if (!taken) break;
            bg_free(ident);
            ident = bg_strprintf("%s_%d", base, suffix);
        }
        bg_free(base);
        if (!ident) return ran_out(x);
        x->param_ident[p] = ident;
    }
    return 0;
}

/* A name or text inside a C comment: no comment end, no line break. */
static void append_comment_text(BgBuf *buf, const char *text)
{
    for (const char *c = text ? text : ""; *c; c++) {
        if (*c == '*' && c[1] == '/') {
            bg_buf_append(buf, "* /");
            c++;
        } else if (*c == '\n' || *c == '\r') {
            bg_buf_append(buf, " ");
        } else {
            bg_buf_append_n(buf, c, 1);
        }
    }
}

/* A C string literal of text. */
static void append_string(BgBuf *buf, const char *text)
{
    bg_buf_append(buf, "\"");
    for (const char *c = text; *c; c++) {
        if (*c == '"' || *c == '\\') bg_buf_printf(buf, "\\%c", *c);
        else if ((unsigned char)*c < 0x20) bg_buf_printf(buf, "\\%03o", (unsigned char)*c);
        else bg_buf_append_n(buf, c, 1);
    }
    bg_buf_append(buf, "\"");
}

/* ---- The roots ------------------------------------------------------------------------------- */

/* The inputs: every source named by options, in their order. 0, or -1 with the error. */
static int choose_inputs(Export *x)
{
    const BgSystem *system = x->system;
    const BgGraph *graph = x->graph;
    int n = x->options ? x->options->n_inputs : 0;
    x->input_of = bg_malloc(((size_t)system->n_inputs + 1) * sizeof(int));
    x->input_source = bg_malloc(((size_t)n + 1) * sizeof(int));
    if (!x->input_of || !x->input_source) return ran_out(x);
    for (int k = 0; k < system->n_inputs; k++) x->input_of[k] = -1;
    for (int j = 0; j < n; j++) {
        const char *id = x->options->inputs[j];
        int element = id ? bg_names_get(graph->element_ids, id) : -1;
        int input = -1;
        for (int k = 0; k < system->n_inputs && element >= 0; k++)
            if (system->input_element[k] == element) input = k;
        if (input < 0) {
            BgNearest nearest;
            bg_nearest_init(&nearest, id ? id : "");
            for (int k = 0; k < system->n_inputs; k++)
                bg_nearest_offer(&nearest, graph->elements[system->input_element[k]].id);
            char near[200];
            return bg_error_at(x->diags, BG_ERR_NAME, BG_STAGE_COMPILE,
                               element >= 0 ? graph->elements[element].loc : file_loc(x),
                               "--input '%s': %s%s", id ? id : "(null)",
                               element >= 0 ? "not a source (Se, Sf, MSe or MSf)"
                                            : "no such element",
                               bg_nearest_text(&nearest, near, sizeof near));
        }
        if (x->input_of[input] >= 0)
            return bg_error_at(x->diags, BG_ERR_USAGE, BG_STAGE_COMPILE, file_loc(x),
                               "--input '%s' given twice", id);
        x->input_of[input] = j;
        x->input_source[j] = input;
    }
    x->n_inputs = n;
    return 0;
}

/* Where each variable is read from. */
static int map_leaves(Export *x)
{
    const BgSystem *system = x->system;
    const BgGraph *graph = x->graph;
    const BgModel *model = x->model;
    x->leaf = bg_calloc((size_t)system->n_vars + 1, sizeof *x->leaf);
    if (!x->leaf) return ran_out(x);
    x->leaf[graph->var_time] = (Leaf){LEAF_T, 0};
    for (int p = 0; p < graph->n_params; p++) x->leaf[graph->params[p].var] = (Leaf){LEAF_PARAM, p};
    for (int i = 0; i < model->n_unknowns; i++) {
        x->leaf[model->unknown_var[i]] = (Leaf){LEAF_Y, i};
        if (model->unknown_rate_var[i] >= 0) x->leaf[model->unknown_rate_var[i]] = (Leaf){LEAF_YP, i};
    }
    x->leaf[system->var_cj] = (Leaf){LEAF_CJ, 0};
    for (int k = 0; k < system->n_inputs; k++)
        if (x->input_of[k] >= 0) x->leaf[system->var_input0 + k] = (Leaf){LEAF_U, x->input_of[k]};
    return 0;
}

/* The inputs not named set to 0 in every root (the model as written), in place. */
static int zero_other_inputs(Export *x, ExNode *roots, int n)
{
    const BgSystem *system = x->system;
    if (system->n_inputs == 0) return 0;
    int n_map = system->var_input0 + system->n_inputs;
    ExNode *map = bg_malloc(((size_t)n_map + 1) * sizeof(ExNode));
    if (!map) return ran_out(x);
    for (int v = 0; v < n_map; v++) map[v] = EX_NONE;
    ExNode zero = ex_const(x->pool, 0);
    for (int k = 0; k < system->n_inputs; k++)
        if (x->input_of[k] < 0) map[system->var_input0 + k] = zero;
    ExSubst *subst = zero == EX_NONE ? NULL : ex_subst_new(x->pool, map, n_map);
    int status = subst ? 0 : ran_out(x);
    for (int i = 0; i < n && status == 0; i++)
        if (roots[i] != EX_NONE && (roots[i] = ex_subst_apply(subst, roots[i])) == EX_NONE)
            status = ran_out(x);
    ex_subst_free(subst);
    bg_free(map);
    return status;
}

/* Per unknown: the state's rate (explicit), or F_i = x_i' - f_i and the algebraic residuals,
 * as fold_equations makes them but with the parameters kept. */
static int make_equations(Export *x)
{
    const BgSystem *system = x->system;
    const BgGraph *graph = x->graph;
    int n = x->explicit_ode ? x->n_states : x->n_unknowns;
    x->equations = bg_calloc((size_t)n + 1, sizeof(ExNode));
    if (!x->equations) return ran_out(x);
    int i = 0;
    for (int s = 0; s < graph->n_states; s++) {
        if (system->dependent_full[s] != EX_NONE) continue;
        x->equations[i] = x->explicit_ode
                              ? system->rate_full[s]
                              : ex_sub(x->pool, ex_var(x->pool, system->var_rate0 + s),
                                       system->rate_full[s]);
        if (x->equations[i++] == EX_NONE) return ran_out(x);
    }
    for (int k = 0; k < system->n_algebraic && !x->explicit_ode; k++)
        x->equations[i++] = system->algebraic[k].residual_full;
    return zero_other_inputs(x, x->equations, n);
}

typedef struct {
    const Leaf *leaf;
    int explicit_ode;
    int *mark; /* per unknown: the row that last took it */
    int row;
    int *columns;
    int n_columns, capacity, failed;
} PatternScan;

static void collect_unknown(void *user, int var)
{
    PatternScan *scan = user;
    Leaf leaf = scan->leaf[var];
    if (leaf.kind != LEAF_Y && (scan->explicit_ode || leaf.kind != LEAF_YP)) return;
    if (scan->mark[leaf.index] == scan->row) return;
    scan->mark[leaf.index] = scan->row;
    if (bg_grow(&scan->columns, &scan->capacity, scan->n_columns + 1, sizeof(int)) < 0) {
        scan->failed = 1;
        return;
    }
    scan->columns[scan->n_columns++] = leaf.index;
}

/* The Jacobian's structural pattern over the unfolded equations (which holds the compiled
 * one's: folding only removes dependencies), every diagonal present, in compressed columns with
 * rows sorted, and its entries: df_r/dy_c, or dF_r/dy_c + cj dF_r/dy'_c as compile makes them. */
static int make_jacobian(Export *x)
{
    const BgModel *model = x->model;
    int n = x->explicit_ode ? x->n_states : x->n_unknowns;
    int status = -1;
    PatternScan scan = {x->leaf, x->explicit_ode, NULL, 0, NULL, 0, 0, 0};
    int *row_start = bg_calloc((size_t)n + 2, sizeof(int));
    int *count = bg_calloc((size_t)n + 1, sizeof(int));
    scan.mark = bg_malloc(((size_t)n + 1) * sizeof(int));
    if (!row_start || !count || !scan.mark) goto done;
    for (int i = 0; i < n; i++) scan.mark[i] = -1;
    for (int r = 0; r < n; r++) {
        scan.row = r;
        row_start[r] = scan.n_columns;
        collect_unknown(&scan, model->unknown_var[r]); /* the diagonal */
        if (ex_visit_vars(x->pool, x->equations[r], collect_unknown, &scan) < 0 || scan.failed)
            goto done;
    }
    row_start[n] = scan.n_columns;
    x->jac_nnz = scan.n_columns;
    x->jac_colptr = bg_calloc((size_t)n + 1, sizeof(int));
    x->jac_rows = bg_calloc((size_t)x->jac_nnz + 1, sizeof(int));
    x->jac_entries = bg_calloc((size_t)x->jac_nnz + 1, sizeof(ExNode));
    if (!x->jac_colptr || !x->jac_rows || !x->jac_entries) goto done;
    for (int k = 0; k < scan.n_columns; k++) count[scan.columns[k]]++;
    for (int c = 0; c < n; c++) x->jac_colptr[c + 1] = x->jac_colptr[c] + count[c];
    memset(count, 0, (size_t)n * sizeof(int));
    ExNode cj = ex_var(x->pool, x->system->var_cj);
    if (cj == EX_NONE) goto done;
    /* rows in order, so each column's rows come out sorted */
    for (int r = 0; r < n; r++) {
        for (int k = row_start[r]; k < row_start[r + 1]; k++) {
            int c = scan.columns[k];
            int slot = x->jac_colptr[c] + count[c]++;
            x->jac_rows[slot] = r;
            ExNode entry = ex_diff(x->pool, x->equations[r], model->unknown_var[c]);
            int rate_var = model->unknown_rate_var[c];
            if (!x->explicit_ode && rate_var >= 0)
                entry = ex_add(x->pool, entry,
                               ex_mul(x->pool, cj, ex_diff(x->pool, x->equations[r], rate_var)));
            if ((x->jac_entries[slot] = entry) == EX_NONE) goto done;
        }
    }
    status = 0;
done:
    bg_free(row_start);
    bg_free(count);
    bg_free(scan.mark);
    bg_free(scan.columns);
    return status < 0 ? ran_out(x) : 0;
}

/* The columns a root reads, once per row. */
typedef struct {
    const int *column_of; /* per variable: its column, or -1 */
    int *mark;            /* per column: the row that last took it */
    int row;
    int *columns;
    int n_columns, capacity, failed;
} ColumnScan;

static void collect_column(void *user, int var)
{
    ColumnScan *scan = user;
    int c = scan->column_of[var];
    if (c < 0 || scan->mark[c] == scan->row) return;
    scan->mark[c] = scan->row;
    if (bg_grow(&scan->columns, &scan->capacity, scan->n_columns + 1, sizeof(int)) < 0) {
        scan->failed = 1;
        return;
    }
    scan->columns[scan->n_columns++] = c;
}

/* d roots[r]/d vars[c] on the structural pattern: an entry wherever root r reads vars[c]
 * (vars[c] < 0: a column nothing reads). The pattern is the functional dependence, so a read
 * only through a comparison keeps its entry (of derivative 0). */
static int make_sparse(Export *x, const ExNode *roots, int n_rows, const int *vars, int n_cols,
                       Sparse *out)
{
    int n_vars = x->system->n_vars, status = -1;
    int *column_of = bg_malloc(((size_t)n_vars + 1) * sizeof(int));
    int *row_start = bg_calloc((size_t)n_rows + 2, sizeof(int));
    int *count = bg_calloc((size_t)n_cols + 1, sizeof(int));
    ColumnScan scan = {column_of, bg_malloc(((size_t)n_cols + 1) * sizeof(int)), 0, NULL, 0, 0, 0};
    if (!column_of || !row_start || !count || !scan.mark) goto done;
    for (int v = 0; v < n_vars; v++) column_of[v] = -1;
    for (int c = 0; c < n_cols; c++) {
        if (vars[c] >= 0) column_of[vars[c]] = c;
        scan.mark[c] = -1;
    }
    for (int r = 0; r < n_rows; r++) {
        scan.row = r;
        row_start[r] = scan.n_columns;
        if (ex_visit_vars(x->pool, roots[r], collect_column, &scan) < 0 || scan.failed) goto done;
    }
    row_start[n_rows] = scan.n_columns;
    out->nnz = scan.n_columns;
    out->colptr = bg_calloc((size_t)n_cols + 1, sizeof(int));
    out->rows = bg_calloc((size_t)out->nnz + 1, sizeof(int));
    out->entries = bg_calloc((size_t)out->nnz + 1, sizeof(ExNode));
    if (!out->colptr || !out->rows || !out->entries) goto done;
    for (int k = 0; k < scan.n_columns; k++) count[scan.columns[k]]++;
    for (int c = 0; c < n_cols; c++) out->colptr[c + 1] = out->colptr[c] + count[c];
    memset(count, 0, (size_t)n_cols * sizeof(int));
    for (int r = 0; r < n_rows; r++) /* rows in order: each column's come out sorted */
        for (int k = row_start[r]; k < row_start[r + 1]; k++) {
            int c = scan.columns[k], slot = out->colptr[c] + count[c]++;
            out->rows[slot] = r;
            if ((out->entries[slot] = ex_diff(x->pool, roots[r], vars[c])) == EX_NONE) goto done;
        }
    status = 0;
done:
    bg_free(column_of);
    bg_free(row_start);
    bg_free(count);
    bg_free(scan.mark);
    bg_free(scan.columns);
    return status < 0 ? ran_out(x) : 0;
}

static void sparse_free(Sparse *s)
{
    bg_free(s->colptr);
    bg_free(s->rows);
    bg_free(s->entries);
}

/* The equations' Jacobian in the inputs, and the outputs' and H's in the unknowns, their
 * derivatives and the inputs: what an FMU's directional derivatives are made of. */
static int make_input_output_jacobians(Export *x)
{
    const BgModel *model = x->model;
    const BgGraph *graph = x->graph;
    int nu = x->n_unknowns, ni = x->n_inputs, no = graph->n_signals;
    int *vars = bg_malloc(((size_t)2 * nu + ni + 1) * sizeof(int));
    ExNode *roots = bg_malloc(((size_t)no + 2) * sizeof(ExNode));
    if (!vars || !roots) {
        bg_free(vars);
        bg_free(roots);
        return ran_out(x);
    }
    for (int j = 0; j < ni; j++) vars[2 * nu + j] = x->system->var_input0 + x->input_source[j];
    int status = make_sparse(x, x->equations, x->explicit_ode ? x->n_states : nu, vars + 2 * nu,
                             ni, &x->input_jac);
    for (int i = 0; i < nu; i++) {
        vars[i] = model->unknown_var[i];
        vars[nu + i] = model->unknown_rate_var[i];
    }
    for (int k = 0; k < no; k++) roots[k] = x->row_roots[graph->n_states + k];
    roots[no] = x->row_roots[x->n_row - 3]; /* H */
    if (status == 0) status = make_sparse(x, roots, no + 1, vars, 2 * nu + ni, &x->output_jac);
    bg_free(vars);
    bg_free(roots);
    return status;
}

/* The row as compile's build_row_tape makes it (without element powers and bond variables),
 * the audit's power, and the unknowns' initial values. */
static int make_row_and_inits(Export *x)
{
    const BgSystem *system = x->system;
    const BgGraph *graph = x->graph;
    const BgModel *model = x->model;
    x->n_row = graph->n_states + graph->n_signals + 3;
    x->row_roots = bg_calloc((size_t)x->n_row + 1, sizeof(ExNode));
    x->inits = bg_calloc((size_t)x->n_unknowns + 1, sizeof(ExNode));
    if (!x->row_roots || !x->inits) return ran_out(x);
    int r = 0;
    for (int s = 0; s < graph->n_states; s++)
        x->row_roots[r++] = system->dependent_full[s] != EX_NONE
                                ? system->dependent_full[s]
                                : ex_var(x->pool, graph->states[s].var);
    for (int k = 0; k < graph->n_signals; k++) x->row_roots[r++] = system->signal_full[k];
    x->row_roots[r++] = system->energy;
    x->row_roots[r++] = system->supply;
    x->row_roots[r++] = system->dissipation;
    x->power[0] = system->supply;
    x->power[1] = system->dissipation;
    for (int k = 0; k < r; k++)
        if (x->row_roots[k] == EX_NONE) return ran_out(x);
    if (zero_other_inputs(x, x->row_roots, r) < 0 || zero_other_inputs(x, x->power, 2) < 0)
        return -1;
    /* as order_unknowns: a state's init; an algebraic unknown 0, or its state's init */
    ExNode zero = ex_const(x->pool, 0);
    for (int i = 0; i < model->n_unknowns; i++) {
        BgVar v = bg_system_var(system, model->unknown_var[i]);
        ExNode init = zero;
        if (v.kind == BG_VAR_STATE && graph->states[v.index].init != EX_NONE)
            init = graph->states[v.index].init;
        x->inits[i] = init;
    }
    return zero == EX_NONE ? ran_out(x) : 0;
}

/* E's row (Export: power_jac_entries), as compile makes the compiled model's: one backward
 * sweep over the power (ex_gradient), a sum over every source and R. */
static int make_power_jacobian(Export *x)
{
    const int n = x->n_unknowns, n_vars = x->system->n_vars;
    int status = -1;
    int *slot_of_var = bg_malloc(((size_t)n_vars + 1) * sizeof *slot_of_var);
    ExNode *gradient = bg_malloc((2 * (size_t)n + 1) * sizeof *gradient);
    ExNode power = ex_sub(x->pool, x->power[0], x->power[1]);
    ExNode cj = ex_var(x->pool, x->system->var_cj), zero = ex_const(x->pool, 0);
    if (!slot_of_var || !gradient || power == EX_NONE || cj == EX_NONE || zero == EX_NONE)
        goto done;
    for (int v = 0; v < n_vars; v++) /* d/dy_j in slot 2j, d/dy'_j in 2j + 1 */
        slot_of_var[v] = x->leaf[v].kind == LEAF_Y    ? 2 * x->leaf[v].index
                         : x->leaf[v].kind == LEAF_YP ? 2 * x->leaf[v].index + 1
                                                      : -1;
    for (int k = 0; k < 2 * n; k++) gradient[k] = EX_NONE;
    if (ex_gradient(x->pool, power, slot_of_var, n_vars, gradient) < 0) goto done;
    int nnz = 0;
    for (int j = 0; j < n; j++) nnz += gradient[2 * j] != EX_NONE || gradient[2 * j + 1] != EX_NONE;
    x->power_jac_columns = bg_malloc(((size_t)nnz + 1) * sizeof(int));
    x->power_jac_entries = bg_malloc(((size_t)nnz + 1) * sizeof(ExNode));
    if (!x->power_jac_columns || !x->power_jac_entries) goto done;
    for (int j = 0; j < n; j++) {
        ExNode d_y = gradient[2 * j], d_yp = gradient[2 * j + 1];
        if (d_y == EX_NONE && d_yp == EX_NONE) continue;
        ExNode entry = ex_neg(x->pool, ex_add(x->pool, d_y == EX_NONE ? zero : d_y,
                                              ex_mul(x->pool, cj, d_yp == EX_NONE ? zero : d_yp)));
        if (entry == EX_NONE) goto done;
        x->power_jac_columns[x->power_jac_nnz] = j;
        x->power_jac_entries[x->power_jac_nnz++] = entry;
    }
    status = 0;
done:
    bg_free(slot_of_var);
    bg_free(gradient);
    return status < 0 ? ran_out(x) : 0;
}

/* The switched laws as modes, as modes.c freezes the compiled model's: every comparison the
 * equations, the Jacobian and the audit's power hold becomes a variable read from
 * p->MODES[m], inner comparisons first (node ids are a topological order), with the switch
 * function g_m = left - right built from frozen operands. The row, the outputs and H keep
 * their comparisons, as the compiled model's row does: bond simulate evaluates them as
 * written at each output time. */
static int add_node(ExNode **list, int *n, int *capacity, ExNode node)
{
    if (bg_grow(list, capacity, *n + 1, sizeof **list) < 0) return -1;
    (*list)[(*n)++] = node;
    return 0;
}

static int compare_node_ids(const void *a, const void *b)
{
    ExNode p = *(const ExNode *)a, q = *(const ExNode *)b;
    return (p > q) - (p < q);
}

static int freeze_modes(Export *x)
{
    enum { N_LISTS = 5 };
    ExNode *lists[N_LISTS] = {x->equations, x->jac_entries, x->power, x->input_jac.entries,
                              x->power_jac_entries};
    int sizes[N_LISTS] = {x->explicit_ode ? x->n_states : x->n_unknowns, x->jac_nnz, 2,
                          x->input_jac.nnz, x->power_jac_nnz};
    uint8_t *seen = bg_calloc(ex_pool_size(x->pool) + 1, 1);
    ExNode *stack = NULL, *found = NULL, *to = NULL, *sides = NULL;
    int n_stack = 0, stack_capacity = 0, n = 0, found_capacity = 0, status = -1;
    if (!seen) goto done;
    for (int l = 0; l < N_LISTS; l++)
        for (int r = 0; r < sizes[l]; r++)
            if (lists[l][r] != EX_NONE && add_node(&stack, &n_stack, &stack_capacity, lists[l][r]) < 0)
                goto done;
    while (n_stack > 0) {
        ExNode node = stack[--n_stack];
        if (seen[node]) continue;
        seen[node] = 1;
        ExNodeData data;
        ex_node(x->pool, node, &data);
        if (ex_op_is_comparison(data.op) && add_node(&found, &n, &found_capacity, node) < 0)
            goto done;
        if (data.op == EX_CONST || data.op == EX_VAR) continue;
        if (data.a != EX_NONE && !seen[data.a] &&
            add_node(&stack, &n_stack, &stack_capacity, data.a) < 0)
            goto done;
        if (data.b != EX_NONE && !seen[data.b] &&
            add_node(&stack, &n_stack, &stack_capacity, data.b) < 0)
            goto done;
    }
    status = 0;
    if (n == 0) goto done;
    status = -1;
    qsort(found, (size_t)n, sizeof *found, compare_node_ids);
    int base = x->system->n_vars;
    Leaf *leaf = bg_realloc(x->leaf, ((size_t)base + n + 1) * sizeof *leaf);
    if (!leaf) goto done;
    x->leaf = leaf;
    to = bg_malloc((size_t)n * sizeof *to);
    sides = bg_malloc(2 * (size_t)n * sizeof *sides);
    x->switches = bg_calloc((size_t)n + 1, sizeof *x->switches);
    x->mode_op = bg_calloc((size_t)n + 1, 1);
    if (!to || !sides || !x->switches || !x->mode_op) goto done;
    for (int m = 0; m < n; m++) {
        ExNodeData data;
        ex_node(x->pool, found[m], &data);
        x->mode_op[m] = (int8_t)data.op;
        sides[2 * m] = data.a;
        sides[2 * m + 1] = data.b;
        x->leaf[base + m] = (Leaf){LEAF_MODE, m};
        if ((to[m] = ex_var(x->pool, base + m)) == EX_NONE) goto done;
    }
    for (int l = 0; l < N_LISTS; l++)
        if (ex_replace_all(x->pool, lists[l], sizes[l], found, to, n) < 0) goto done;
    if (ex_replace_all(x->pool, sides, 2 * n, found, to, n) < 0) goto done;
    for (int m = 0; m < n; m++)
        if ((x->switches[m] = ex_sub(x->pool, sides[2 * m], sides[2 * m + 1])) == EX_NONE)
            goto done;
    x->n_modes = n;
    status = 0;
done:
    if (status == 0) {
        /* the member's name, unlike every parameter's */
        x->modes_member = bg_strdup("modes_");
        for (int taken = 1; x->modes_member && taken;) {
            taken = 0;
            for (int p = 0; p < x->graph->n_params && !taken; p++)
                taken = strcmp(x->param_ident[p], x->modes_member) == 0;
            if (taken) {
                char *longer = bg_strprintf("%s_", x->modes_member);
                bg_free(x->modes_member);
                x->modes_member = longer;
            }
        }
        if (!x->modes_member) status = -1;
    }
    bg_free(seen);
    bg_free(stack);
    bg_free(found);
    bg_free(to);
    bg_free(sides);
    return status < 0 ? ran_out(x) : 0;
}

/* Every variable roots read is one the function may read. 0, or -1 with the error. */
typedef struct {
    const Export *x;
    unsigned allowed;
    int bad_var;
} ReadCheck;

static void check_read(void *user, int var)
{
    ReadCheck *check = user;
    if (check->bad_var >= 0) return;
    if (!(check->allowed & READS(check->x->leaf[var].kind))) check->bad_var = var;
}

static int check_reads(Export *x, const char *what, const ExNode *roots, int n, unsigned allowed)
{
    ReadCheck check = {x, allowed, -1};
    for (int i = 0; i < n && check.bad_var < 0; i++)
        if (ex_visit_vars(x->pool, roots[i], check_read, &check) < 0) return ran_out(x);
    if (check.bad_var < 0) return 0;
    return bg_error_at(x->diags, BG_ERR_USAGE, BG_STAGE_COMPILE, file_loc(x),
                       "cannot export %s: it reads '%s', which the exported code has no "
                       "argument for",
                       what, bg_system_var_name(x->system, check.bad_var));
}

/* ---- Emitting -------------------------------------------------------------------------------- */

static void write_leaf(void *user, BgBuf *text, int var)
{
    const Export *x = user;
    Leaf leaf = x->leaf[var];
    switch (leaf.kind) {
    case LEAF_T: bg_buf_append(text, "t"); break;
    case LEAF_PARAM: bg_buf_printf(text, "p->%s", x->param_ident[leaf.index]); break;
    case LEAF_Y: bg_buf_printf(text, "%s[%d]", x->state_array, leaf.index); break;
    case LEAF_YP:
        if (x->yp_nullable) bg_buf_printf(text, "(yp ? yp[%d] : 0.0)", leaf.index);
        else bg_buf_printf(text, "yp[%d]", leaf.index);
        break;
    case LEAF_CJ: bg_buf_append(text, "cj"); break;
    case LEAF_U: bg_buf_printf(text, "u[%d]", leaf.index); break;
    case LEAF_MODE: bg_buf_printf(text, "(double)p->%s[%d]", x->modes_member, leaf.index); break;
    case LEAF_NONE: bg_buf_append(text, "0.0"); break; /* refused by check_reads before */
    }
}

/* "(void)a; (void)b;" for the arguments a function may not read. */
static void unused_args(BgBuf *text, const char *const *args)
{
    bg_buf_append(text, "   ");
    for (int i = 0; args[i]; i++) bg_buf_printf(text, " (void)%s;", args[i]);
    bg_buf_append(text, "\n");
}

/* A function whose body evaluates roots into out[], then returns MODEL_not_finite(out, n).
 * names[i] (may be NULL) is a comment after output i. */
static int emit_function(Export *x, BgCEmitter *emitter, const char *signature,
                         const char *const *args, const ExNode *roots, int n, const char *out,
                         char *const *names)
{
    BgBuf *c = &x->source;
    bg_buf_printf(c, "\n%s\n{\n", signature);
    unused_args(c, args);
    if (bg_c_emit_locals(emitter, roots, n) < 0) return ran_out(x);
    for (int i = 0; i < n; i++) {
        bg_buf_printf(c, "    %s[%d] = ", out, i);
        bg_c_emit_operand(emitter, roots[i]);
        bg_buf_append(c, ";");
        if (names && names[i]) {
            bg_buf_append(c, " /* ");
            append_comment_text(c, names[i]);
            bg_buf_append(c, " */");
        }
        bg_buf_append(c, "\n");
    }
    bg_buf_printf(c, "    return not_finite(%s, %d);\n}\n", out, n);
    return 0;
}

/* The name of row entry r (the CSV's column r + 1). */
static const char *row_name(const Export *x, int r)
{
    return bg_model_column_name(x->model, r + 1);
}

static void write_names_table(BgBuf *c, const char *name, const char *size,
                              const char *const *names, int n)
{
    bg_buf_printf(c, "\nconst char *const %s[%s + 1] = {", name, size);
    for (int i = 0; i < n; i++) {
        bg_buf_append(c, i % 4 == 0 ? "\n    " : " ");
        append_string(c, names[i]);
        bg_buf_append(c, ",");
    }
    bg_buf_append(c, "\n    0};\n");
}

/* n values of a table of size + 1 entries; with pad, a 0 after them fills the last. */
static void write_int_table(BgBuf *c, const char *name, const char *size, const int *values,
                            int n, int pad)
{
    bg_buf_printf(c, "\nconst int %s[%s + 1] = {", name, size);
    for (int i = 0; i < n; i++) bg_buf_printf(c, "%s%d,", i % 16 == 0 ? "\n    " : " ", values[i]);
    bg_buf_append(c, pad ? "\n    0};\n" : "};\n");
}

/* The unit of name for a comment: " [N m]", or "" (into buf). */
static const char *unit_comment(const Export *x, const char *name, char *buf, size_t size)
{
    char unit[120];
    if (bg_graph_unit(x->graph, name, unit, sizeof unit) <= 0) return "";
    snprintf(buf, size, " [%s]", unit);
    return buf;
}

static void write_header(Export *x)
{
    const BgGraph *graph = x->graph;
    const BgModel *model = x->model;
    const char *M = x->name;
    BgBuf *h = &x->header;
    char unit[160];
    bg_buf_printf(h, "/* %s.h: the bond-graph model ", M);
    append_comment_text(h, graph->name ? graph->name : M);
    bg_buf_append(h, " (");
    append_comment_text(h, graph->file ? graph->file : "built in memory");
    bg_buf_printf(h, ") as plain C99, written by\n * libbond %s (bond export-c). Do not edit: "
                  "export again.\n *\n", BG_VERSION);
    if (x->explicit_ode)
        bg_buf_printf(h, " * Form: an explicit ODE, x' = f(t, x, u; p): %s_rates, and its Jacobian "
                      "df/dx.\n", M);
    else
        bg_buf_printf(h, " * Form: a semi-explicit index-1 DAE, F(t, y, y', u; p) = 0: "
                      "%s_residual, and its Jacobian\n * dF/dy + cj dF/dy'. y holds the %d states "
                      "(F_i = y_i' - f_i), then the %d algebraic unknowns\n * (%s_id: 1 "
                      "differential, 0 algebraic).\n", M, x->n_states, x->n_unknowns - x->n_states,
                      M);
    bg_buf_printf(h, " * The Jacobian is in compressed columns (CSC) on a fixed pattern, every "
                  "diagonal present:\n * column c's entries are values[k] for k in "
                  "%s_jac_colptr[c] .. %s_jac_colptr[c + 1] - 1, in rows\n * %s_jac_rows[k], "
                  "sorted.\n *\n", M, M, M);
    bg_buf_printf(h, " * %s (%s[i]), in this order:\n", x->explicit_ode ? "States" : "Unknowns",
                  x->explicit_ode ? "x" : "y");
    for (int i = 0; i < x->n_unknowns; i++) {
        const char *name = model->unknown_names[i];
        bg_buf_printf(h, " *   %d  ", i);
        append_comment_text(h, name);
        append_comment_text(h, unit_comment(x, name, unit, sizeof unit));
        if (i >= x->n_states) bg_buf_append(h, " (algebraic)");
        bg_buf_append(h, "\n");
    }
    if (x->n_unknowns == 0) bg_buf_append(h, " *   (none)\n");
    bg_buf_printf(h, " * Parameters (%s_params, file order; default: the file's value):\n", M);
    for (int p = 0; p < graph->n_params; p++) {
        char *text = ex_print(graph->pool, graph->params[p].value, bg_var_name_fn,
                              (void *)graph);
        bg_buf_printf(h, " *   %-12s = ", x->param_ident[p]);
        append_comment_text(h, text ? text : "?");
        bg_free(text);
        append_comment_text(h, unit_comment(x, graph->params[p].name, unit, sizeof unit));
        if (!ex_is_const(graph->pool, graph->params[p].value, NULL)) bg_buf_append(h, " (derived)");
        if (strcmp(x->param_ident[p], graph->params[p].name) != 0) {
            bg_buf_append(h, "  (");
            append_comment_text(h, graph->params[p].name);
            bg_buf_append(h, ")");
        }
        bg_buf_append(h, "\n");
    }
    bg_buf_printf(h, " * Inputs (u[k]: added to the source's own value; u = 0 is the model as "
                  "written):\n");
    for (int j = 0; j < x->n_inputs; j++) {
        const BgElement *el = &graph->elements[x->system->input_element[x->input_source[j]]];
        bg_buf_printf(h, " *   %d  ", j);
        append_comment_text(h, el->id);
        bg_buf_printf(h, " (%s %s)\n", el->type->symbol,
                      el->type->causal == BG_CAUSAL_EFFORT_OUT ? "effort" : "flow");
    }
    if (x->n_inputs == 0) bg_buf_printf(h, " *   (none: u may be NULL)\n");
    bg_buf_printf(h, " * Outputs (%s_outputs: the signals and outputs, as bond simulate's "
                  "columns):\n", M);
    for (int k = 0; k < graph->n_signals; k++) {
        bg_buf_printf(h, " *   %d  ", k);
        append_comment_text(h, graph->signals[k].name);
        append_comment_text(h, unit_comment(x, graph->signals[k].name, unit, sizeof unit));
        bg_buf_append(h, "\n");
    }
    if (graph->n_signals == 0) bg_buf_append(h, " *   (none)\n");
    bg_buf_printf(
        h, " *\n"
           " * Every function returns 0, or 1 + the index of the first output that is not finite\n"
           " * (all outputs are written either way). Parameters are read from the struct at each\n"
           " * call; a derived parameter (defined from others in the file) is recomputed by\n"
           " * %s_params_update, in dependency order: change the independent ones, then call it\n"
           " * (%s_params_default ends with it).\n"
           " * Switched laws (if, step, sign, sat, pulse, table: their comparisons) are modes, as in\n"
           " * bond simulate: %s_N_MODES of them (0: none, and none of the functions below). The\n"
           " * rates or residual, the Jacobian and %s_power read comparison m's outcome (0 or 1)\n"
           " * from p->%s_MODES[m] (a member of %s_params) instead of evaluating it, so\n"
           " * that they are smooth between events; %s_switches gives g_m = left - right, whose\n"
           " * zeros are the events; %s_set_modes sets the modes from g (at an event, from the\n"
           " * direction each crossing went: IDAGetRootInfo's); %s_init_modes sets them at a start.\n"
           " * %s_outputs, %s_energy and %s_row evaluate the comparisons as written, as bond\n"
           " * simulate's rows do.\n"
           " * %s.c needs <math.h> (and <stddef.h> for offsetof) and nothing else: no\n"
           " * allocation, no I/O, no libbond. Compiled with -ffp-contract=off (no fused\n"
           " * multiply-add) and -fno-builtin for sin cos tan asin acos atan sinh cosh tanh exp\n"
           " * log pow atan2 fmin fmax, its values are libbond's tape evaluation of the same\n"
           " * expressions, bit for bit. */\n", M, M, M, M, M, M, M, M, M, M, M, M, M);
    bg_buf_printf(h, "#ifndef %s_H\n#define %s_H\n\n#include <stddef.h>\n\n", M, M);
    bg_buf_printf(h, "#define %s_EXPLICIT %d /* 1: %s_rates; 0: a DAE, %s_residual */\n", M,
                  x->explicit_ode, M, M);
    bg_buf_printf(h, "#define %s_N_STATES %d\n", M, x->n_states);
    bg_buf_printf(h, "#define %s_N_UNKNOWNS %d /* the states, then the algebraic unknowns */\n", M,
                  x->n_unknowns);
    bg_buf_printf(h, "#define %s_N_PARAMS %d\n", M, graph->n_params);
    bg_buf_printf(h, "#define %s_N_INPUTS %d\n", M, x->n_inputs);
    bg_buf_printf(h, "#define %s_N_OUTPUTS %d\n", M, graph->n_signals);
    bg_buf_printf(h, "#define %s_N_MODES %d /* switched laws' comparisons */\n", M, x->n_modes);
    if (x->n_modes > 0)
        bg_buf_printf(h, "#define %s_MODES %s /* the member of %s_params that holds the modes */\n",
                      M, x->modes_member, M);
    bg_buf_printf(h, "#define %s_JAC_NNZ %d\n", M, x->jac_nnz);
    bg_buf_printf(h, "#define %s_INPUT_JAC_NNZ %d\n#define %s_OUTPUT_JAC_NNZ %d\n", M,
                  x->input_jac.nnz, M, x->output_jac.nnz);
    bg_buf_printf(h, "#define %s_POWER_JAC_NNZ %d\n", M, x->power_jac_nnz);
    bg_buf_printf(h, "/* the row: every state of the graph (those in derivative causality from the "
                  "others), the\n * outputs, H, P_supply and P_diss; bond simulate's CSV is t, "
                  "the row, E_err */\n");
    bg_buf_printf(h, "#define %s_N_ROW %d\n#define %s_N_COLUMNS %d\n\n", M, x->n_row, M,
                  x->n_row + 2);
    bg_buf_append(h, "typedef struct {\n");
    for (int p = 0; p < graph->n_params; p++) {
        bg_buf_printf(h, "    double %s;", x->param_ident[p]);
        const char *u = unit_comment(x, graph->params[p].name, unit, sizeof unit);
        if (*u) {
            bg_buf_append(h, " /*");
            append_comment_text(h, u);
            bg_buf_append(h, " */");
        }
        bg_buf_append(h, "\n");
    }
    if (graph->n_params == 0) bg_buf_append(h, "    double none_; /* the model has none */\n");
    if (x->n_modes > 0)
        bg_buf_printf(h, "    int %s[%s_N_MODES]; /* the modes: not a parameter (no name, no "
                      "offset); %s_init_modes */\n", x->modes_member, M, M);
    bg_buf_printf(h, "} %s_params;\n\n", M);
    bg_buf_printf(h,
                  "/* The file's values (derived parameters computed from them). */\n"
                  "void %s_params_default(%s_params *p);\n"
                  "/* The derived parameters from the others, in dependency order. */\n"
                  "void %s_params_update(%s_params *p);\n"
                  "/* The initial values of the %s (%s_N_UNKNOWNS numbers; an algebraic unknown's "
                  "is a guess). */\n"
                  "void %s_initial_state(const %s_params *p, double *y);\n",
                  M, M, M, M, x->explicit_ode ? "states" : "unknowns", M, M, M);
    if (x->explicit_ode)
        bg_buf_printf(h,
                      "/* xdot = f(t, x, u; p). */\n"
                      "int %s_rates(double t, const double *x, const double *u, const %s_params *p, "
                      "double *xdot);\n"
                      "/* values[k] = df_r/dx_c, r = %s_jac_rows[k], on the CSC pattern. */\n"
                      "int %s_jacobian(double t, const double *x, const double *u, "
                      "const %s_params *p, double *values);\n",
                      M, M, M, M, M);
    else
        bg_buf_printf(h,
                      "/* res = F(t, y, yp, u; p). */\n"
                      "int %s_residual(double t, const double *y, const double *yp, const double *u,\n"
                      "    const %s_params *p, double *res);\n"
                      "/* values[k] = dF_r/dy_c + cj dF_r/dyp_c, r = %s_jac_rows[k], on the CSC "
                      "pattern. */\n"
                      "int %s_jacobian(double t, const double *y, const double *yp, const double *u,\n"
                      "    const %s_params *p, double cj, double *values);\n"
                      "extern const double %s_id[%s_N_UNKNOWNS + 1];\n",
                      M, M, M, M, M, M, M);
    bg_buf_printf(h,
                  "extern const int %s_jac_colptr[%s_N_UNKNOWNS + 1];\n"
                  "extern const int %s_jac_rows[%s_JAC_NNZ + 1];\n"
                  "/* yp may be NULL in the functions below (read as zeros: only a DAE's outputs "
                  "read it). */\n"
                  "int %s_outputs(double t, const double *y, const double *yp, const double *u,\n"
                  "    const %s_params *p, double *out);\n"
                  "/* H, the energy stored. */\n"
                  "double %s_energy(double t, const double *y, const double *yp, const double *u,\n"
                  "    const %s_params *p);\n"
                  "/* power[0] = P_supply (delivered by the sources), power[1] = P_diss (taken by "
                  "the R elements). */\n"
                  "int %s_power(double t, const double *y, const double *yp, const double *u,\n"
                  "    const %s_params *p, double *power);\n"
                  "/* values[k] = -(dP/dy_c + cj dP/dyp_c), P = P_supply - P_diss, c = "
                  "%s_power_jac_columns[k]: the energy\n * audit's row of an iteration matrix "
                  "that integrates E' = P with the unknowns. */\n"
                  "int %s_power_jacobian(double t, const double *y, const double *yp, "
                  "const double *u,\n    const %s_params *p, double cj, double *values);\n"
                  "extern const int %s_power_jac_columns[%s_POWER_JAC_NNZ + 1];\n"
                  "/* The row (%s_N_ROW numbers). */\n"
                  "int %s_row(double t, const double *y, const double *yp, const double *u,\n"
                  "    const %s_params *p, double *row);\n",
                  M, M, M, M, M, M, M, M, M, M, M, M, M, M, M, M, M, M);
    bg_buf_printf(h,
                  "/* values[k] = d%s_r/du_c, r = %s_input_jac_rows[k], on the CSC pattern "
                  "(columns: the inputs). */\n", x->explicit_ode ? "f" : "F", M);
    if (x->explicit_ode)
        bg_buf_printf(h, "int %s_input_jacobian(double t, const double *x, const double *u, "
                      "const %s_params *p,\n    double *values);\n", M, M);
    else
        bg_buf_printf(h, "int %s_input_jacobian(double t, const double *y, const double *yp, "
                      "const double *u,\n    const %s_params *p, double *values);\n", M, M);
    bg_buf_printf(h,
                  "extern const int %s_input_jac_colptr[%s_N_INPUTS + 1];\n"
                  "extern const int %s_input_jac_rows[%s_INPUT_JAC_NNZ + 1];\n"
                  "/* The Jacobian of the outputs and H (rows: %s_N_OUTPUTS outputs, then H) in "
                  "y, yp and u:\n * column c < N is y_c, N <= c < 2N is yp_(c-N), then the inputs "
                  "(N = %s_N_UNKNOWNS); CSC\n * as above, an entry wherever the output reads the "
                  "column (yp may be NULL). */\n"
                  "int %s_output_jacobian(double t, const double *y, const double *yp, "
                  "const double *u,\n    const %s_params *p, double *values);\n"
                  "extern const int %s_output_jac_colptr[2 * %s_N_UNKNOWNS + %s_N_INPUTS + 1];\n"
                  "extern const int %s_output_jac_rows[%s_OUTPUT_JAC_NNZ + 1];\n"
                  "/* 1: parameter k is derived (computed by %s_params_update), 0: independent. */\n"
                  "extern const int %s_param_derived[%s_N_PARAMS + 1];\n",
                  M, M, M, M, M, M, M, M, M, M, M, M, M, M, M, M);
    if (x->n_modes > 0)
        bg_buf_printf(h,
                      "/* g[m] = left - right of comparison m, the modes of the comparisons inside "
                      "it as p holds them\n * (yp may be NULL). */\n"
                      "int %s_switches(double t, const double *y, const double *yp, const double "
                      "*u,\n    const %s_params *p, double *g);\n"
                      "/* modes[m] = (side op 0), op comparison m's (%s_mode_ops), side = "
                      "crossing[m] where crossing\n * is given and crossing[m] != 0 (+1: g rose "
                      "through 0, -1: it fell), else g[m]. Returns the\n * number of modes "
                      "changed. */\n"
                      "int %s_set_modes(const double *g, const int *crossing, int *modes);\n"
                      "/* The modes at a start: %s_switches and %s_set_modes twice (a nested law's "
                      "switch function\n * reads the modes inside it), as bond simulate does at "
                      "t = 0. 0, or 1 + the first g not finite. */\n"
                      "int %s_init_modes(double t, const double *y, const double *yp, const "
                      "double *u, %s_params *p);\n"
                      "extern const char *const %s_mode_ops[%s_N_MODES + 1]; /* \"<\", \"<=\", "
                      "... */\n",
                      M, M, M, M, M, M, M, M, M, M);
    bg_buf_printf(h,
                  "/* Names: the unknowns, the parameters as in the file (with the offset of "
                  "each in %s_params),\n * the inputs (source ids), the outputs, the CSV's columns; "
                  "each list ends with a null pointer. */\n"
                  "extern const char *const %s_state_names[%s_N_UNKNOWNS + 1];\n"
                  "extern const char *const %s_param_names[%s_N_PARAMS + 1];\n"
                  "extern const size_t %s_param_offsets[%s_N_PARAMS + 1];\n"
                  "extern const char *const %s_input_names[%s_N_INPUTS + 1];\n"
                  "extern const char *const %s_output_names[%s_N_OUTPUTS + 1];\n"
                  "extern const char *const %s_column_names[%s_N_COLUMNS + 1];\n\n#endif\n",
                  M, M, M, M, M, M, M, M, M, M, M, M, M);
}

/* MODEL_switches, MODEL_set_modes (bg_work_set_modes' rule), MODEL_init_modes and the ops. */
static const char *mode_op_text(int op)
{
    switch (op) {
    case EX_LT: return "<";
    case EX_LE: return "<=";
    case EX_GT: return ">";
    case EX_GE: return ">=";
    case EX_EQ: return "==";
    default: return "!=";
    }
}

static int write_modes(Export *x, BgCEmitter *emitter)
{
    const char *M = x->name;
    BgBuf *c = &x->source;
    char signature[600];
    static const char *const args[] = {"t", "y", "yp", "u", "p", "g", NULL};
    snprintf(signature, sizeof signature,
             "int %s_switches(double t, const double *y, const double *yp, const double *u,\n"
             "    const %s_params *p, double *g)", M, M);
    x->state_array = "y";
    x->yp_nullable = 1;
    if (emit_function(x, emitter, signature, args, x->switches, x->n_modes, "g", NULL) < 0)
        return -1;
    bg_buf_printf(c, "\nint %s_set_modes(const double *g, const int *crossing, int *modes)\n{\n"
                  "    int changed = 0;\n", M);
    for (int m = 0; m < x->n_modes; m++)
        bg_buf_printf(c, "    {\n        double side = crossing && crossing[%d] ? (double)crossing[%d]"
                      " : g[%d];\n        int mode = side %s 0;\n        changed += modes[%d] != "
                      "mode;\n        modes[%d] = mode;\n    }\n",
                      m, m, m, mode_op_text(x->mode_op[m]), m, m);
    bg_buf_append(c, "    return changed;\n}\n");
    bg_buf_printf(c, "\nint %s_init_modes(double t, const double *y, const double *yp, const "
                  "double *u, %s_params *p)\n{\n    double g[%s_N_MODES];\n"
                  "    for (int pass = 0; pass < 2; pass++) {\n"
                  "        int bad = %s_switches(t, y, yp, u, p, g);\n"
                  "        if (bad) return bad;\n"
                  "        %s_set_modes(g, NULL, p->%s);\n    }\n",
                  M, M, M, M, M, x->modes_member);
    if (x->explicit_ode && x->n_states > 0)
        /* as bond simulate (solve.c, settle_zero_switches): a switch function exactly 0 at the
         * start takes the side it moves to along x', a forward difference */
        bg_buf_printf(c, "    int crossing[%s_N_MODES], zero = 0;\n"
                      "    for (int m = 0; m < %s_N_MODES; m++) zero |= g[m] == 0;\n"
                      "    if (!zero) return 0;\n"
                      "    double xdot[%s_N_STATES], moved[%s_N_STATES], g_moved[%s_N_MODES];\n"
                      "    int bad = %s_rates(t, y, u, p, xdot);\n"
                      "    if (bad) return bad;\n"
                      "    double h = 1e-7 * (1 + fabs(t));\n"
                      "    for (int i = 0; i < %s_N_STATES; i++) moved[i] = y[i] + h * xdot[i];\n"
                      "    if ((bad = %s_switches(t + h, moved, xdot, u, p, g_moved)) != 0) return bad;\n"
                      "    for (int m = 0; m < %s_N_MODES; m++) {\n"
                      "        double rate = (g_moved[m] - g[m]) / h;\n"
                      "        crossing[m] = g[m] != 0 ? 0 : rate > 0 ? 1 : rate < 0 ? -1 : 0;\n"
                      "    }\n"
                      "    %s_set_modes(g, crossing, p->%s);\n",
                      M, M, M, M, M, M, M, M, M, M, x->modes_member);
    bg_buf_append(c, "    return 0;\n}\n");
    bg_buf_printf(c, "\nconst char *const %s_mode_ops[%s_N_MODES + 1] = {", M, M);
    for (int m = 0; m < x->n_modes; m++)
        bg_buf_printf(c, "%s\"%s\",", m % 8 == 0 ? "\n    " : " ", mode_op_text(x->mode_op[m]));
    bg_buf_append(c, "\n    0};\n");
    return c->failed ? ran_out(x) : 0;
}

static int write_source(Export *x)
{
    const BgGraph *graph = x->graph;
    const BgModel *model = x->model;
    const char *M = x->name;
    BgBuf *c = &x->source;
    bg_buf_printf(c, "/* %s.c: generated by libbond %s (bond export-c); %s.h says what it "
                  "holds. */\n#include <math.h>\n#include <stddef.h>\n\n#include \"%s.h\"\n\n",
                  M, BG_VERSION, M, M);
    bg_buf_append(c, bg_c_helpers());
    bg_buf_append(c, "static inline int not_finite(const double *out, int n)\n{\n"
                     "    for (int i = 0; i < n; i++)\n"
                     "        if (!isfinite(out[i])) return i + 1;\n"
                     "    return 0;\n}\n");
    BgCEmitter *emitter = bg_c_emitter_new(x->pool, write_leaf, x, c);
    if (!emitter) return ran_out(x);
    int status = 0;
    char signature[600];
    x->state_array = "y";
    x->yp_nullable = 0;

    /* parameters */
    bg_buf_printf(c, "\nvoid %s_params_update(%s_params *p)\n{\n    (void)p;\n", M, M);
    for (int k = 0; k < graph->n_params && status == 0; k++) {
        int q = graph->param_order ? graph->param_order[k] : k;
        const BgParam *param = &graph->params[q];
        if (ex_is_const(graph->pool, param->value, NULL)) continue;
        bg_buf_append(c, "    {\n");
        if (bg_c_emit_locals(emitter, &param->value, 1) < 0) {
            status = ran_out(x);
            break;
        }
        bg_buf_printf(c, "        p->%s = ", x->param_ident[q]);
        bg_c_emit_operand(emitter, param->value);
        bg_buf_append(c, ";\n    }\n");
    }
    bg_buf_append(c, "}\n");
    bg_buf_printf(c, "\nvoid %s_params_default(%s_params *p)\n{\n", M, M);
    for (int q = 0; q < graph->n_params; q++) {
        double value = 0;
        if (!ex_is_const(graph->pool, graph->params[q].value, &value)) value = 0;
        char decimal[40];
        ex_format_number(value, decimal, sizeof decimal);
        bg_buf_printf(c, "    p->%s = ", x->param_ident[q]);
        bg_c_append_double(c, value);
        bg_buf_printf(c, "; /* %s */\n", decimal);
    }
    if (graph->n_params == 0) bg_buf_append(c, "    p->none_ = 0;\n");
    if (x->n_modes > 0)
        bg_buf_printf(c, "    for (int m = 0; m < %s_N_MODES; m++) p->%s[m] = 0;\n", M,
                      x->modes_member);
    bg_buf_printf(c, "    %s_params_update(p);\n}\n", M);

    /* the initial state */
    if (status == 0) {
        snprintf(signature, sizeof signature,
                 "void %s_initial_state(const %s_params *p, double *y)", M, M);
        bg_buf_printf(c, "\n%s\n{\n    (void)p; (void)y;\n", signature);
        if (bg_c_emit_locals(emitter, x->inits, x->n_unknowns) < 0) status = ran_out(x);
        for (int i = 0; i < x->n_unknowns && status == 0; i++) {
            bg_buf_printf(c, "    y[%d] = ", i);
            bg_c_emit_operand(emitter, x->inits[i]);
            bg_buf_append(c, ";\n");
        }
        bg_buf_append(c, "}\n");
    }

    /* the equations and the Jacobian */
    char **rate_names = bg_calloc((size_t)x->n_unknowns + 1, sizeof(char *));
    if (!rate_names) status = ran_out(x);
    for (int i = 0; i < x->n_unknowns && status == 0; i++) {
        rate_names[i] = i < x->n_states ? bg_strprintf("d(%s)/dt", model->unknown_names[i])
                                        : bg_strprintf("algebraic: %s", model->unknown_names[i]);
        if (!rate_names[i]) status = ran_out(x);
    }
    if (status == 0 && x->explicit_ode) {
        static const char *const args[] = {"t", "x", "u", "p", "xdot", NULL};
        static const char *const jac_args[] = {"t", "x", "u", "p", "values", NULL};
        x->state_array = "x";
        snprintf(signature, sizeof signature,
                 "int %s_rates(double t, const double *x, const double *u, const %s_params *p, "
                 "double *xdot)", M, M);
        status = emit_function(x, emitter, signature, args, x->equations, x->n_states, "xdot",
                               rate_names);
        snprintf(signature, sizeof signature,
                 "int %s_jacobian(double t, const double *x, const double *u, "
                 "const %s_params *p, double *values)", M, M);
        if (status == 0)
            status = emit_function(x, emitter, signature, jac_args, x->jac_entries, x->jac_nnz,
                                   "values", NULL);
        x->state_array = "y";
    } else if (status == 0) {
        static const char *const args[] = {"t", "y", "yp", "u", "p", "res", NULL};
        static const char *const jac_args[] = {"t", "y", "yp", "u", "p", "cj", "values", NULL};
        snprintf(signature, sizeof signature,
                 "int %s_residual(double t, const double *y, const double *yp, const double *u,\n"
                 "    const %s_params *p, double *res)", M, M);
        status = emit_function(x, emitter, signature, args, x->equations, x->n_unknowns, "res",
                               rate_names);
        snprintf(signature, sizeof signature,
                 "int %s_jacobian(double t, const double *y, const double *yp, const double *u,\n"
                 "    const %s_params *p, double cj, double *values)", M, M);
        if (status == 0)
            status = emit_function(x, emitter, signature, jac_args, x->jac_entries, x->jac_nnz,
                                   "values", NULL);
        if (status == 0) {
            bg_buf_printf(c, "\nconst double %s_id[%s_N_UNKNOWNS + 1] = {", M, M);
            for (int i = 0; i < x->n_unknowns; i++)
                bg_buf_printf(c, "%s%d,", i % 16 == 0 ? "\n    " : " ", model->id[i] != 0);
            bg_buf_append(c, "\n    0};\n");
        }
    }
    for (int i = 0; rate_names && i < x->n_unknowns; i++) bg_free(rate_names[i]);
    bg_free(rate_names);
    if (status == 0) {
        int n_jac = x->explicit_ode ? x->n_states : x->n_unknowns;
        char size[80];
        snprintf(size, sizeof size, "%s_N_UNKNOWNS", M);
        char table[80];
        snprintf(table, sizeof table, "%s_jac_colptr", M);
        write_int_table(c, table, size, x->jac_colptr, n_jac + 1, 0);
        snprintf(size, sizeof size, "%s_JAC_NNZ", M);
        snprintf(table, sizeof table, "%s_jac_rows", M);
        write_int_table(c, table, size, x->jac_rows, x->jac_nnz, 1);
    }

    /* the Jacobians in the inputs and of the outputs */
    if (status == 0) {
        static const char *const ode_args[] = {"t", "x", "u", "p", "values", NULL};
        static const char *const dae_args[] = {"t", "y", "yp", "u", "p", "values", NULL};
        if (x->explicit_ode)
            snprintf(signature, sizeof signature,
                     "int %s_input_jacobian(double t, const double *x, const double *u, "
                     "const %s_params *p,\n    double *values)", M, M);
        else
            snprintf(signature, sizeof signature,
                     "int %s_input_jacobian(double t, const double *y, const double *yp, "
                     "const double *u,\n    const %s_params *p, double *values)", M, M);
        x->state_array = x->explicit_ode ? "x" : "y";
        status = emit_function(x, emitter, signature, x->explicit_ode ? ode_args : dae_args,
                               x->input_jac.entries, x->input_jac.nnz, "values", NULL);
        x->state_array = "y";
        x->yp_nullable = 1;
        snprintf(signature, sizeof signature,
                 "int %s_output_jacobian(double t, const double *y, const double *yp, "
                 "const double *u,\n    const %s_params *p, double *values)", M, M);
        if (status == 0)
            status = emit_function(x, emitter, signature, dae_args, x->output_jac.entries,
                                   x->output_jac.nnz, "values", NULL);
        x->yp_nullable = 0;
    }
    if (status == 0) {
        char table[80], size[80];
        snprintf(table, sizeof table, "%s_input_jac_colptr", M);
        snprintf(size, sizeof size, "%s_N_INPUTS", M);
        write_int_table(c, table, size, x->input_jac.colptr, x->n_inputs + 1, 0);
        snprintf(table, sizeof table, "%s_input_jac_rows", M);
        snprintf(size, sizeof size, "%s_INPUT_JAC_NNZ", M);
        write_int_table(c, table, size, x->input_jac.rows, x->input_jac.nnz, 1);
        snprintf(table, sizeof table, "%s_output_jac_colptr", M);
        snprintf(size, sizeof size, "2 * %s_N_UNKNOWNS + %s_N_INPUTS", M, M);
        write_int_table(c, table, size, x->output_jac.colptr, 2 * x->n_unknowns + x->n_inputs + 1,
                        0);
        snprintf(table, sizeof table, "%s_output_jac_rows", M);
        snprintf(size, sizeof size, "%s_OUTPUT_JAC_NNZ", M);
        write_int_table(c, table, size, x->output_jac.rows, x->output_jac.nnz, 1);
        bg_buf_printf(c, "\nconst int %s_param_derived[%s_N_PARAMS + 1] = {", M, M);
        for (int q = 0; q < graph->n_params; q++)
            bg_buf_printf(c, "%s%d,", q % 16 == 0 ? "\n    " : " ",
                          !ex_is_const(graph->pool, graph->params[q].value, NULL));
        bg_buf_append(c, "\n    0};\n");
    }

    /* outputs, H, power, the row */
    x->yp_nullable = 1;
    static const char *const row_args[] = {"t", "y", "yp", "u", "p", "out", NULL};
    const ExNode *outputs = x->row_roots + graph->n_states;
    char **output_names = bg_calloc((size_t)graph->n_signals + 1, sizeof(char *));
    if (!output_names && status == 0) status = ran_out(x);
    for (int k = 0; k < graph->n_signals && output_names; k++)
        output_names[k] = graph->signals[k].name;
    snprintf(signature, sizeof signature,
             "int %s_outputs(double t, const double *y, const double *yp, const double *u,\n"
             "    const %s_params *p, double *out)", M, M);
    if (status == 0)
        status = emit_function(x, emitter, signature, row_args, outputs, graph->n_signals, "out",
                               output_names);
    bg_free(output_names);
    if (status == 0) {
        ExNode energy = x->row_roots[x->n_row - 3];
        bg_buf_printf(c, "\ndouble %s_energy(double t, const double *y, const double *yp, "
                      "const double *u,\n    const %s_params *p)\n{\n", M, M);
        static const char *const energy_args[] = {"t", "y", "yp", "u", "p", NULL};
        unused_args(c, energy_args);
        if (bg_c_emit_locals(emitter, &energy, 1) < 0) status = ran_out(x);
        bg_buf_append(c, "    return ");
        bg_c_emit_operand(emitter, energy);
        bg_buf_append(c, ";\n}\n");
    }
    static const char *const power_args[] = {"t", "y", "yp", "u", "p", "power", NULL};
    static const char *const power_names[] = {"P_supply", "P_diss"};
    snprintf(signature, sizeof signature,
             "int %s_power(double t, const double *y, const double *yp, const double *u,\n"
             "    const %s_params *p, double *power)", M, M);
    if (status == 0)
        status = emit_function(x, emitter, signature, power_args, x->power, 2, "power",
                               (char *const *)power_names);
    static const char *const power_jac_args[] = {"t", "y", "yp", "u", "p", "cj", "values", NULL};
    snprintf(signature, sizeof signature,
             "int %s_power_jacobian(double t, const double *y, const double *yp, const double *u,\n"
             "    const %s_params *p, double cj, double *values)", M, M);
    if (status == 0)
        status = emit_function(x, emitter, signature, power_jac_args, x->power_jac_entries,
                               x->power_jac_nnz, "values", NULL);
    if (status == 0) {
        char table[80], size[80];
        snprintf(table, sizeof table, "%s_power_jac_columns", M);
        snprintf(size, sizeof size, "%s_POWER_JAC_NNZ", M);
        write_int_table(c, table, size, x->power_jac_columns, x->power_jac_nnz, 1);
    }
    char **names = bg_calloc((size_t)x->n_row + 1, sizeof(char *));
    if (!names && status == 0) status = ran_out(x);
    for (int r = 0; r < x->n_row && names; r++) names[r] = (char *)row_name(x, r);
    static const char *const row_fn_args[] = {"t", "y", "yp", "u", "p", "row", NULL};
    snprintf(signature, sizeof signature,
             "int %s_row(double t, const double *y, const double *yp, const double *u,\n"
             "    const %s_params *p, double *row)", M, M);
    if (status == 0)
        status = emit_function(x, emitter, signature, row_fn_args, x->row_roots, x->n_row, "row",
                               names);
    bg_free(names);
    if (status == 0 && x->n_modes > 0) status = write_modes(x, emitter);
    bg_c_emitter_free(emitter);
    if (status < 0) return -1;

    /* names */
    char table[80], size[80];
    snprintf(table, sizeof table, "%s_state_names", M);
    snprintf(size, sizeof size, "%s_N_UNKNOWNS", M);
    write_names_table(c, table, size, (const char *const *)model->unknown_names,
                      x->n_unknowns);
    const char **list = bg_calloc((size_t)graph->n_params + graph->n_signals + x->n_inputs +
                                      model->n_columns + 1, sizeof(char *));
    if (!list) return ran_out(x);
    for (int p = 0; p < graph->n_params; p++) list[p] = graph->params[p].name;
    snprintf(table, sizeof table, "%s_param_names", M);
    snprintf(size, sizeof size, "%s_N_PARAMS", M);
    write_names_table(c, table, size, list, graph->n_params);
    bg_buf_printf(c, "\nconst size_t %s_param_offsets[%s_N_PARAMS + 1] = {", M, M);
    for (int p = 0; p < graph->n_params; p++)
        bg_buf_printf(c, "\n    offsetof(%s_params, %s),", M, x->param_ident[p]);
    bg_buf_append(c, "\n    0};\n");
    for (int j = 0; j < x->n_inputs; j++)
        list[j] = graph->elements[x->system->input_element[x->input_source[j]]].id;
    snprintf(table, sizeof table, "%s_input_names", M);
    snprintf(size, sizeof size, "%s_N_INPUTS", M);
    write_names_table(c, table, size, list, x->n_inputs);
    for (int k = 0; k < graph->n_signals; k++) list[k] = graph->signals[k].name;
    snprintf(table, sizeof table, "%s_output_names", M);
    snprintf(size, sizeof size, "%s_N_OUTPUTS", M);
    write_names_table(c, table, size, list, graph->n_signals);
    for (int k = 0; k < x->n_row + 2; k++) list[k] = bg_model_column_name(model, k);
    snprintf(table, sizeof table, "%s_column_names", M);
    snprintf(size, sizeof size, "%s_N_COLUMNS", M);
    write_names_table(c, table, size, list, x->n_row + 2);
    bg_free(list);
    return c->failed ? ran_out(x) : 0;
}

/* ---- MODEL_main.c ---------------------------------------------------------------------------- */

/* The solver program, "@" standing for MODEL (and "@MODES@" for the modes' member). It sets
 * IDA up as solve.c does (the same tolerances, output times k*dt, stop time, step limit, the
 * residual y' - f of an explicit model, the Jacobian assembled the same way, the energy audit
 * as IDA's last unknown E (E' = P_supply - P_diss, its row of the Jacobian from
 * MODEL_power_jacobian) with the same error weights, the switched laws' events handled as
 * handle_event does them, with their rows), so that its CSV is bond simulate's up to the
 * rounding of the unfolded expressions. A DAE's start is IDACalcIC's alone (bond simulate first
 * improves the algebraic unknowns' guess by Newton's method and sets their derivatives). */
static const char main_template[] =
    "/* @_main.c: integrates @.c with IDA (SUNDIALS) and writes bond simulate's CSV: the header\n"
    " * (t, the states, the outputs, H, P_supply, P_diss, E_err), then a row at t = k*dt up to T,\n"
    " * each number in the fewest digits that read back to the same double, in fixed notation\n"
    " * when its decimal exponent is in [-4, 16). Generated by libbond @VERSION@ (bond export-c).\n"
    " *\n"
    " * Build (Debian 12, SUNDIALS 6.4; 7.x works too):\n"
    " *   cc -std=c99 -O2 -ffp-contract=off @.c @_main.c -o @ -lsundials_idas \\\n"
    " *       -lsundials_nvecserial -lsundials_sunlinsoldense -lsundials_sunmatrixdense -lm\n"
    " * Run:\n"
    " *   ./@ -t T [--dt DT] [--rtol R] [--atol A] [-p NAME=VALUE]... [-o FILE]\n"
    " * -p sets a parameter by its name in the file; the derived parameters are then computed\n"
    " * again from the others (a derived one set by -p keeps the value given, but what derives\n"
    " * from it does not follow). The linear solver is dense. Switched laws are events, as in\n"
    " * bond simulate (see @.h): IDA's root finding locates the zeros of @_switches, and at each\n"
    " * one the modes switch to the side the crossing went to, y' follows (IDACalcIC for a DAE),\n"
    " * IDA restarts, and a row is written at the event's time, after the switch; a sliding mode\n"
    " * (the new mode's switch function heading straight back) stops the run after that row.\n"
    " * Exit status: 0, 1 (solver failure, a value not finite, a file not written, a sliding\n"
    " * mode), 2 (bad usage). */\n"
    "#include <math.h>\n"
    "#include <stdio.h>\n"
    "#include <stdlib.h>\n"
    "#include <string.h>\n"
    "\n"
    "#include <idas/idas.h>\n"
    "#include <nvector/nvector_serial.h>\n"
    "#include <sundials/sundials_types.h>\n"
    "#include <sunlinsol/sunlinsol_dense.h>\n"
    "#include <sunmatrix/sunmatrix_dense.h>\n"
    "\n"
    "#include \"@.h\"\n"
    "\n"
    "typedef struct {\n"
    "    @_params p;\n"
    "    double u[@_N_INPUTS + 1];\n"
    "    double jac[@_JAC_NNZ + 1];\n"
    "    double power_jac[@_POWER_JAC_NNZ + 1];\n"
    "} Run;\n"
    "\n"
    "static int residual_fn(sunrealtype t, N_Vector y, N_Vector yp, N_Vector res, void *user)\n"
    "{\n"
    "    Run *run = user;\n"
    "    const double *ys = N_VGetArrayPointer(y), *yps = N_VGetArrayPointer(yp);\n"
    "    double *out = N_VGetArrayPointer(res);\n"
    "#if @_EXPLICIT\n"
    "    int status = @_rates(t, ys, run->u, &run->p, out);\n"
    "    for (int i = 0; i < @_N_STATES; i++) out[i] = yps[i] - out[i];\n"
    "#else\n"
    "    int status = @_residual(t, ys, yps, run->u, &run->p, out);\n"
    "#endif\n"
    "    /* the energy audit's integral E, IDA's last unknown: E' = P_supply - P_diss */\n"
    "    double power[2];\n"
    "    if (status == 0) status = @_power(t, ys, yps, run->u, &run->p, power);\n"
    "    out[@_N_UNKNOWNS] = yps[@_N_UNKNOWNS] - (power[0] - power[1]);\n"
    "    return status != 0; /* recoverable: IDA tries a smaller step */\n"
    "}\n"
    "\n"
    "/* The error weights 1/(rtol |y_i| + atol), scaled so that IDA's RMS norm is the states' RMS\n"
    " * plus E's weighted error squared (as bond simulate's error_weight_fn). */\n"
    "static double weight_rtol, weight_atol;\n"
    "static int error_weight_fn(N_Vector y, N_Vector weight, void *user)\n"
    "{\n"
    "    (void)user;\n"
    "    const double *values = N_VGetArrayPointer(y);\n"
    "    double *out = N_VGetArrayPointer(weight);\n"
    "    const int n = @_N_UNKNOWNS, n_ida = @_N_UNKNOWNS + 1;\n"
    "    const double states_scale = sqrt((double)n_ida / n), audit_scale = sqrt((double)n_ida);\n"
    "    for (int i = 0; i < n_ida; i++) {\n"
    "        double tolerance = weight_rtol * fabs(values[i]) + weight_atol;\n"
    "        if (!(tolerance > 0)) return -1;\n"
    "        out[i] = (i == n ? audit_scale : states_scale) / tolerance;\n"
    "    }\n"
    "    return 0;\n"
    "}\n"
    "\n"
    "/* J = dF/dy + cj dF/dy' on the CSC pattern, in a dense matrix: cj I - df/dy when explicit. */\n"
    "static int jacobian_fn(sunrealtype t, sunrealtype cj, N_Vector y, N_Vector yp, N_Vector res,\n"
    "                       SUNMatrix matrix, void *user, N_Vector tmp1, N_Vector tmp2,\n"
    "                       N_Vector tmp3)\n"
    "{\n"
    "    Run *run = user;\n"
    "    (void)res; (void)tmp1; (void)tmp2; (void)tmp3;\n"
    "#if @_EXPLICIT\n"
    "    const double sign = -1.0, diagonal = cj;\n"
    "    int status = @_jacobian(t, N_VGetArrayPointer(y), run->u, &run->p, run->jac);\n"
    "#else\n"
    "    const double sign = 1.0, diagonal = 0.0;\n"
    "    int status = @_jacobian(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), run->u, &run->p,\n"
    "                            cj, run->jac);\n"
    "#endif\n"
    "    if (status != 0) return 1;\n"
    "    SUNMatZero(matrix);\n"
    "    for (int c = 0; c < @_N_UNKNOWNS; c++) {\n"
    "        double *column = SUNDenseMatrix_Column(matrix, c);\n"
    "        for (int k = @_jac_colptr[c]; k < @_jac_colptr[c + 1]; k++)\n"
    "            column[@_jac_rows[k]] = sign * run->jac[k];\n"
    "        column[c] += diagonal;\n"
    "    }\n"
    "    /* E's row: -(dP/dy + cj dP/dy') where P reads the unknowns, cj on the diagonal */\n"
    "    if (@_power_jacobian(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), run->u, &run->p, cj,\n"
    "                         run->power_jac) != 0)\n"
    "        return 1;\n"
    "    for (int k = 0; k < @_POWER_JAC_NNZ; k++)\n"
    "        SUNDenseMatrix_Column(matrix, @_power_jac_columns[k])[@_N_UNKNOWNS] = run->power_jac[k];\n"
    "    SUNDenseMatrix_Column(matrix, @_N_UNKNOWNS)[@_N_UNKNOWNS] = cj;\n"
    "    return 0;\n"
    "}\n"
    "\n"
    "#if @_N_MODES > 0\n"
    "/* IDA's root functions: the switch functions, the modes frozen. */\n"
    "static int switch_fn(sunrealtype t, N_Vector y, N_Vector yp, sunrealtype *g, void *user)\n"
    "{\n"
    "    Run *run = user;\n"
    "    return @_switches(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), run->u, &run->p, g) != 0;\n"
    "}\n"
    "#endif\n"
    "\n"
    "/* x in the fewest significant digits (1 to 17) that strtod reads back to x, in fixed\n"
    " * notation when the decimal exponent is in [-4, 16), trailing zeros dropped; -0 as 0. */\n"
    "static void format_number(char *out, size_t size, double x)\n"
    "{\n"
    "    if (!isfinite(x)) {\n"
    "        snprintf(out, size, \"%g\", x);\n"
    "        return;\n"
    "    }\n"
    "    if (x == 0) x = 0.0;\n"
    "    int precision = 1;\n"
    "    for (; precision < 17; precision++) {\n"
    "        snprintf(out, size, \"%.*g\", precision, x);\n"
    "        double back = strtod(out, NULL);\n"
    "        if (memcmp(&back, &x, sizeof x) == 0) break;\n"
    "    }\n"
    "    int length = snprintf(out, size, \"%.*e\", precision - 1, x);\n"
    "    int exponent = atoi(strchr(out, 'e') + 1);\n"
    "    if (exponent >= -4 && exponent < 16) {\n"
    "        int decimals = precision - 1 - exponent;\n"
    "        length = snprintf(out, size, \"%.*f\", decimals > 0 ? decimals : 0, x);\n"
    "    }\n"
    "    char *point = strchr(out, '.');\n"
    "    if (!point) return;\n"
    "    char *e = strchr(point, 'e'), *end = e ? e : out + length, *last = end;\n"
    "    while (last > point + 1 && last[-1] == '0') last--;\n"
    "    if (last == point + 1) last = point;\n"
    "    memmove(last, end, strlen(end) + 1);\n"
    "}\n"
    "\n"
    "static int usage(const char *message)\n"
    "{\n"
    "    fprintf(stderr, \"@: %s\\nUsage: @ -t T [--dt DT] [--rtol R] [--atol A] \"\n"
    "            \"[-p NAME=VALUE]... [-o FILE]\\n\", message);\n"
    "    return 2;\n"
    "}\n"
    "\n"
    "static int number(const char *text, double *value)\n"
    "{\n"
    "    char *end;\n"
    "    *value = strtod(text, &end);\n"
    "    return end != text && *end == '\\0' && isfinite(*value) ? 0 : -1;\n"
    "}\n"
    "\n"
    "/* The number of output intervals: rows at k*dt for k < count and at t_end for k = count. */\n"
    "static long output_intervals(double t_end, double dt)\n"
    "{\n"
    "    double ratio = t_end / dt, nearest = floor(ratio + 0.5);\n"
    "    long count = fabs(ratio - nearest) <= 1e-9 * fmax(1.0, nearest) ? (long)nearest\n"
    "                                                                      : (long)ceil(ratio);\n"
    "    return count < 1 ? 1 : count;\n"
    "}\n"
    "\n"
    "static int fail(const char *what, int flag)\n"
    "{\n"
    "    fprintf(stderr, \"@: %s failed (%d)\\n\", what, flag);\n"
    "    return 1;\n"
    "}\n"
    "\n"
    "/* The row at t (after IDA's output there, or after an event) into the CSV; first: t = 0,\n"
    " * where E_err = 0 and H(0) is taken. 0, or 1 with the reason told. */\n"
    "static int write_row(FILE *out, double t, const double *ys, const double *yps, Run *run,\n"
    "                     void *ida, int first, double *h0)\n"
    "{\n"
    "    double row[@_N_COLUMNS];\n"
    "    char text[64];\n"
    "    row[0] = t;\n"
    "    int bad = @_row(t, ys, yps, run->u, &run->p, row + 1);\n"
    "    double *energy = &row[@_N_ROW - 2], *error = &row[@_N_ROW + 1];\n"
    "    *error = 0;\n"
    "    if (first) *h0 = *energy;\n"
    "    if (ida) *error = *energy - *h0 - (first ? 0.0 : ys[@_N_UNKNOWNS]);\n"
    "    if (bad || !isfinite(*error)) {\n"
    "        fprintf(stderr, \"@: column '%s' is not finite at t = %.9g: the run stops there\\n\",\n"
    "                @_column_names[bad ? bad : @_N_COLUMNS - 1], t);\n"
    "        return 1;\n"
    "    }\n"
    "    for (int c = 0; c < @_N_COLUMNS; c++) {\n"
    "        format_number(text, sizeof text, row[c]);\n"
    "        fprintf(out, \"%s%s\", c ? \",\" : \"\", text);\n"
    "    }\n"
    "    fputc('\\n', out);\n"
    "    return 0;\n"
    "}\n"
    "\n"
    "#if @_N_MODES > 0\n"
    "/* At an event (IDA stopped at a zero of a switch function, t): the modes switch to the side\n"
    " * each crossing went to, y' follows (IDACalcIC for a DAE), IDA restarts; a new mode whose\n"
    " * switch function heads straight back across its surface is a sliding mode. As bond\n"
    " * simulate's handle_event. 0; 1 with the reason told. */\n"
    "static int handle_event(void *ida, double t, double t_end, N_Vector y, N_Vector yp, Run *run)\n"
    "{\n"
    "    double *ys = N_VGetArrayPointer(y), *yps = N_VGetArrayPointer(yp);\n"
    "    int crossing[@_N_MODES], flag;\n"
    "    double g[@_N_MODES], moved_g[@_N_MODES], moved[@_N_UNKNOWNS + 1];\n"
    "    if ((flag = IDAGetRootInfo(ida, crossing)) != IDA_SUCCESS) return fail(\"IDAGetRootInfo\", flag);\n"
    "    if (@_switches(t, ys, yps, run->u, &run->p, g) != 0) {\n"
    "        fprintf(stderr, \"@: a switch function is not finite at t = %.12g\\n\", t);\n"
    "        return 1;\n"
    "    }\n"
    "    @_set_modes(g, crossing, run->p.@MODES@);\n"
    "#if @_EXPLICIT\n"
    "    if (@_rates(t, ys, run->u, &run->p, yps) != 0) {\n"
    "        fprintf(stderr, \"@: the rates are not finite after the event at t = %.12g\\n\", t);\n"
    "        return 1;\n"
    "    }\n"
    "    double power[2];\n"
    "    yps[@_N_UNKNOWNS] = 0;\n"
    "    if (@_power(t, ys, yps, run->u, &run->p, power) == 0) yps[@_N_UNKNOWNS] = power[0] - power[1];\n"
    "#endif\n"
    "    if ((flag = IDAReInit(ida, t, y, yp)) != IDA_SUCCESS) return fail(\"IDAReInit\", flag);\n"
    "#if !@_EXPLICIT\n"
    "    double next = fmin(t_end, t + 1e-6 * (1 + fabs(t)));\n"
    "    if ((flag = IDACalcIC(ida, IDA_YA_YDP_INIT, next)) != IDA_SUCCESS ||\n"
    "        (flag = IDAGetConsistentIC(ida, y, yp)) != IDA_SUCCESS) {\n"
    "        fprintf(stderr, \"@: no consistent values after the event at t = %.12g\\n\", t);\n"
    "        return 1;\n"
    "    }\n"
    "#else\n"
    "    (void)t_end;\n"
    "#endif\n"
    "    double h = 1e-7 * (1 + fabs(t));\n"
    "    for (int i = 0; i < @_N_UNKNOWNS; i++) moved[i] = ys[i] + h * yps[i];\n"
    "    for (int m = 0; m < @_N_MODES; m++) {\n"
    "        if (!crossing[m]) continue;\n"
    "        if (@_switches(t + h, moved, yps, run->u, &run->p, moved_g) != 0) break;\n"
    "        double rate = (moved_g[m] - g[m]) / h;\n"
    "        if (rate * crossing[m] < 0) {\n"
    "            fprintf(stderr, \"@: sliding mode at t = %.12g: switch %d switches both ways (both \"\n"
    "                    \"sides push into its switching surface)\\n\", t, m);\n"
    "            return 1;\n"
    "        }\n"
    "    }\n"
    "    return 0;\n"
    "}\n"
    "#endif\n"
    "\n"
    "int main(int argc, char **argv)\n"
    "{\n"
    "    double t_end = 0, dt = 0, rtol = 1e-8, atol = 1e-10;\n"
    "    const char *out_path = NULL;\n"
    "    static Run run;\n"
    "    @_params_default(&run.p);\n"
    "    int n_set = 0, set_index[@_N_PARAMS + 1];\n"
    "    double set_value[@_N_PARAMS + 1];\n"
    "    for (int i = 1; i < argc; i++) {\n"
    "        const char *arg = argv[i], *value = i + 1 < argc ? argv[i + 1] : NULL;\n"
    "        double *target = NULL;\n"
    "        if (strcmp(arg, \"-t\") == 0) target = &t_end;\n"
    "        else if (strcmp(arg, \"--dt\") == 0) target = &dt;\n"
    "        else if (strcmp(arg, \"--rtol\") == 0) target = &rtol;\n"
    "        else if (strcmp(arg, \"--atol\") == 0) target = &atol;\n"
    "        else if (strcmp(arg, \"-o\") == 0 && value) {\n"
    "            out_path = value;\n"
    "            i++;\n"
    "            continue;\n"
    "        } else if (strcmp(arg, \"-p\") == 0 && value) {\n"
    "            const char *equals = strchr(value, '=');\n"
    "            int k = 0;\n"
    "            for (; equals && k < @_N_PARAMS; k++)\n"
    "                if (strlen(@_param_names[k]) == (size_t)(equals - value) &&\n"
    "                    strncmp(@_param_names[k], value, (size_t)(equals - value)) == 0)\n"
    "                    break;\n"
    "            if (!equals || k == @_N_PARAMS) return usage(\"-p: no such parameter\");\n"
    "            if (number(equals + 1, &set_value[n_set]) < 0) return usage(\"-p: not a number\");\n"
    "            for (int j = 0; j < n_set; j++)\n"
    "                if (set_index[j] == k) return usage(\"-p: a parameter given twice\");\n"
    "            set_index[n_set++] = k;\n"
    "            i++;\n"
    "            continue;\n"
    "        } else\n"
    "            return usage(\"unknown option or missing value\");\n"
    "        if (!value || number(value, target) < 0) return usage(\"an option needs a number\");\n"
    "        i++;\n"
    "    }\n"
    "    if (!(t_end > 0)) return usage(\"-t T (> 0) is required\");\n"
    "    if (!(rtol > 0) || !(atol > 0)) return usage(\"tolerances must be > 0\");\n"
    "    if (dt <= 0) dt = t_end / 100;\n"
    "    for (int pass = 0; pass < 2; pass++) { /* the derived ones given keep their value */\n"
    "        for (int j = 0; j < n_set; j++)\n"
    "            *(double *)((char *)&run.p + @_param_offsets[set_index[j]]) = set_value[j];\n"
    "        if (pass == 0) @_params_update(&run.p);\n"
    "    }\n"
    "    FILE *out = out_path ? fopen(out_path, \"w\") : stdout;\n"
    "    if (!out) {\n"
    "        fprintf(stderr, \"@: cannot write %s\\n\", out_path);\n"
    "        return 1;\n"
    "    }\n"
    "    for (int c = 0; c < @_N_COLUMNS; c++)\n"
    "        fprintf(out, \"%s%s\", c ? \",\" : \"\", @_column_names[c]);\n"
    "    fputc('\\n', out);\n"
    "\n"
    "    const int n = @_N_UNKNOWNS;\n"
    "    void *ida = NULL;\n"
    "    N_Vector y = NULL, yp = NULL;\n"
    "    SUNMatrix matrix = NULL;\n"
    "    SUNLinearSolver solver = NULL;\n"
    "    SUNContext context = NULL;\n"
    "    double no_state[1] = {0}, *ys = no_state, *yps = no_state;\n"
    "    int flag;\n"
    "    if (n > 0) {\n"
    "#if SUNDIALS_VERSION_MAJOR >= 7\n"
    "        if (SUNContext_Create(SUN_COMM_NULL, &context) != 0) return fail(\"SUNContext_Create\", -1);\n"
    "#else\n"
    "        if (SUNContext_Create(NULL, &context) != 0) return fail(\"SUNContext_Create\", -1);\n"
    "#endif\n"
    "        /* n unknowns, then the energy audit's E */\n"
    "        y = N_VNew_Serial(n + 1, context);\n"
    "        yp = N_VNew_Serial(n + 1, context);\n"
    "        if (!y || !yp) return fail(\"N_VNew_Serial\", -1);\n"
    "        ys = N_VGetArrayPointer(y);\n"
    "        yps = N_VGetArrayPointer(yp);\n"
    "        @_initial_state(&run.p, ys);\n"
    "        for (int i = 0; i <= n; i++) yps[i] = 0;\n"
    "        ys[n] = 0;\n"
    "#if @_N_MODES > 0\n"
    "        if (@_init_modes(0.0, ys, yps, run.u, &run.p) != 0) {\n"
    "            fprintf(stderr, \"@: a switch function is not finite at the initial state\\n\");\n"
    "            return 1;\n"
    "        }\n"
    "#endif\n"
    "#if @_EXPLICIT\n"
    "        if (@_rates(0.0, ys, run.u, &run.p, yps) != 0) {\n"
    "            fprintf(stderr, \"@: the rates are not finite at the initial state\\n\");\n"
    "            return 1;\n"
    "        }\n"
    "        double power[2];\n"
    "        if (@_power(0.0, ys, yps, run.u, &run.p, power) == 0) yps[n] = power[0] - power[1];\n"
    "#endif\n"
    "        matrix = SUNDenseMatrix(n + 1, n + 1, context);\n"
    "        solver = matrix ? SUNLinSol_Dense(y, matrix, context) : NULL;\n"
    "        ida = IDACreate(context);\n"
    "        if (!solver || !ida) return fail(\"IDA set-up\", -1);\n"
    "        if ((flag = IDAInit(ida, residual_fn, 0.0, y, yp)) != IDA_SUCCESS) return fail(\"IDAInit\", flag);\n"
    "        if ((flag = IDASetUserData(ida, &run)) != IDA_SUCCESS) return fail(\"IDASetUserData\", flag);\n"
    "        weight_rtol = rtol;\n"
    "        weight_atol = atol;\n"
    "        if ((flag = IDAWFtolerances(ida, error_weight_fn)) != IDA_SUCCESS) return fail(\"IDAWFtolerances\", flag);\n"
    "        if ((flag = IDASetLinearSolver(ida, solver, matrix)) != IDA_SUCCESS)\n"
    "            return fail(\"IDASetLinearSolver\", flag);\n"
    "        if ((flag = IDASetJacFn(ida, jacobian_fn)) != IDA_SUCCESS) return fail(\"IDASetJacFn\", flag);\n"
    "        if ((flag = IDASetMaxNumSteps(ida, 100000L)) != IDA_SUCCESS) return fail(\"IDASetMaxNumSteps\", flag);\n"
    "        if ((flag = IDASetStopTime(ida, t_end)) != IDA_SUCCESS) return fail(\"IDASetStopTime\", flag);\n"
    "#if @_N_MODES > 0\n"
    "        if ((flag = IDARootInit(ida, @_N_MODES, switch_fn)) != IDA_SUCCESS) return fail(\"IDARootInit\", flag);\n"
    "#endif\n"
    "#if !@_EXPLICIT\n"
    "        N_Vector id = N_VNew_Serial(n + 1, context);\n"
    "        if (!id) return fail(\"N_VNew_Serial\", -1);\n"
    "        for (int i = 0; i < n; i++) N_VGetArrayPointer(id)[i] = @_id[i];\n"
    "        N_VGetArrayPointer(id)[n] = 1; /* E is differential */\n"
    "        if ((flag = IDASetId(ida, id)) != IDA_SUCCESS) return fail(\"IDASetId\", flag);\n"
    "        N_VDestroy(id);\n"
    "        IDASetMaxNumItersIC(ida, 50);\n"
    "        IDASetMaxNumJacsIC(ida, 20);\n"
    "        IDASetMaxBacksIC(ida, 200);\n"
    "        if ((flag = IDACalcIC(ida, IDA_YA_YDP_INIT, dt < t_end ? dt : t_end / 100)) != IDA_SUCCESS)\n"
    "            return fail(\"IDACalcIC (no consistent initial values)\", flag);\n"
    "        if ((flag = IDAGetConsistentIC(ida, y, yp)) != IDA_SUCCESS) return fail(\"IDAGetConsistentIC\", flag);\n"
    "#endif\n"
    "    }\n"
    "\n"
    "    const long intervals = output_intervals(t_end, dt);\n"
    "    double h0 = 0;\n"
    "    int status = 0;\n"
    "    for (long k = 0; k <= intervals && status == 0; k++) {\n"
    "        const double t = k == intervals ? t_end : fmin((double)k * dt, t_end);\n"
    "        if (k > 0 && ida) {\n"
    "            sunrealtype t_reached;\n"
    "            flag = IDASolve(ida, t, &t_reached, y, yp, IDA_NORMAL);\n"
    "#if @_N_MODES > 0\n"
    "            while (flag == IDA_ROOT_RETURN) { /* an event: the switch, its row, then on to t */\n"
    "                double t_event = t_reached;\n"
    "                int failed = handle_event(ida, t_event, t_end, y, yp, &run);\n"
    "                if (write_row(out, t_event, ys, yps, &run, ida, 0, &h0) != 0 || failed) {\n"
    "                    status = 1;\n"
    "                    break;\n"
    "                }\n"
    "                flag = t_event >= t ? IDA_SUCCESS : IDASolve(ida, t, &t_reached, y, yp, IDA_NORMAL);\n"
    "            }\n"
    "            if (status) break;\n"
    "#endif\n"
    "            if (flag < 0) {\n"
    "                fprintf(stderr, \"@: IDA failed at t = %.9g (flag %d)\\n\", (double)t_reached, flag);\n"
    "                status = 1;\n"
    "                break;\n"
    "            }\n"
    "        }\n"
    "        status = write_row(out, t, ys, yps, &run, ida, k == 0, &h0);\n"
    "    }\n"
    "    if (ida) IDAFree(&ida);\n"
    "    if (solver) SUNLinSolFree(solver);\n"
    "    if (matrix) SUNMatDestroy(matrix);\n"
    "    if (y) N_VDestroy(y);\n"
    "    if (yp) N_VDestroy(yp);\n"
    "    if (context) SUNContext_Free(&context);\n"
    "    if ((out_path ? fclose(out) : fflush(out)) != 0) {\n"
    "        fprintf(stderr, \"@: cannot write %s\\n\", out_path ? out_path : \"standard output\");\n"
    "        return 1;\n"
    "    }\n"
    "    return status;\n"
    "}\n";

static int write_main(Export *x)
{
    BgBuf *m = &x->main_source;
    for (const char *c = main_template; *c; c++) {
        if (strncmp(c, "@VERSION@", 9) == 0) {
            bg_buf_append(m, BG_VERSION);
            c += 8;
        } else if (strncmp(c, "@MODES@", 7) == 0) {
            bg_buf_append(m, x->modes_member ? x->modes_member : "modes_");
            c += 6;
        } else if (*c == '@') {
            bg_buf_append(m, x->name);
        } else {
            const char *next = strchr(c, '@');
            size_t length = next ? (size_t)(next - c) : strlen(c);
            bg_buf_append_n(m, c, length);
            c += length - 1;
        }
    }
    return m->failed ? ran_out(x) : 0;
}

/* ---- The entry point ------------------------------------------------------------------------- */

void bg_export_options_init(BgExportOptions *options)
{
    if (options) memset(options, 0, sizeof *options);
}

static void free_names(char **names, int n)
{
    for (int i = 0; names && i < n; i++) bg_free(names[i]);
    bg_free(names);
}

static void pattern_free(BgPattern *pattern)
{
    bg_free(pattern->colptr);
    bg_free(pattern->rows);
}

void bg_export_clear(BgExport *out)
{
    if (!out) return;
    bg_free(out->name);
    bg_free(out->header);
    bg_free(out->source);
    bg_free(out->main_source);
    free_names(out->unknown_names, out->n_unknowns);
    free_names(out->param_names, out->n_params);
    free_names(out->input_names, out->n_inputs);
    free_names(out->output_names, out->n_outputs);
    bg_free(out->param_derived);
    pattern_free(&out->jacobian);
    pattern_free(&out->input_jacobian);
    pattern_free(&out->output_jacobian);
    memset(out, 0, sizeof *out);
}

static char **copy_names(const char *const *names, int n)
{
    char **copy = bg_calloc((size_t)n + 1, sizeof *copy);
    for (int i = 0; copy && i < n; i++)
        if (!(copy[i] = bg_strdup(names[i]))) {
            free_names(copy, n);
            return NULL;
        }
    return copy;
}

/* A copy of a pattern of n_rows x n_cols. 0, or -1 when out of memory. */
static int copy_pattern(BgPattern *to, const int *colptr, const int *rows, int n_rows, int n_cols)
{
    int nnz = colptr[n_cols];
    *to = (BgPattern){n_rows, n_cols, nnz, bg_malloc(((size_t)n_cols + 1) * sizeof(int)),
                      bg_malloc(((size_t)nnz + 1) * sizeof(int))};
    if (!to->colptr || !to->rows) return -1;
    memcpy(to->colptr, colptr, ((size_t)n_cols + 1) * sizeof(int));
    if (nnz > 0) memcpy(to->rows, rows, (size_t)nnz * sizeof(int));
    return 0;
}

/* The counts, names and patterns of what was written, as data. 0, or -1 when out of memory. */
static int describe_export(const Export *x, BgExport *out)
{
    const BgGraph *graph = x->graph;
    int n_eq = x->explicit_ode ? x->n_states : x->n_unknowns;
    out->explicit_ode = x->explicit_ode;
    out->n_states = x->n_states;
    out->n_unknowns = x->n_unknowns;
    out->n_params = graph->n_params;
    out->n_inputs = x->n_inputs;
    out->n_outputs = graph->n_signals;
    out->n_modes = x->n_modes;
    const char **list = bg_calloc((size_t)graph->n_params + graph->n_signals + x->n_inputs + 1,
                                  sizeof *list);
    if (!list) return -1;
    out->unknown_names = copy_names((const char *const *)x->model->unknown_names, x->n_unknowns);
    for (int p = 0; p < graph->n_params; p++) list[p] = graph->params[p].name;
    out->param_names = copy_names(list, graph->n_params);
    for (int j = 0; j < x->n_inputs; j++)
        list[j] = graph->elements[x->system->input_element[x->input_source[j]]].id;
    out->input_names = copy_names(list, x->n_inputs);
    for (int k = 0; k < graph->n_signals; k++) list[k] = graph->signals[k].name;
    out->output_names = copy_names(list, graph->n_signals);
    bg_free(list);
    out->param_derived = bg_calloc((size_t)graph->n_params + 1, sizeof(int));
    for (int p = 0; out->param_derived && p < graph->n_params; p++)
        out->param_derived[p] = !ex_is_const(graph->pool, graph->params[p].value, NULL);
    if (!out->unknown_names || !out->param_names || !out->input_names || !out->output_names ||
        !out->param_derived)
        return -1;
    return copy_pattern(&out->jacobian, x->jac_colptr, x->jac_rows, n_eq, n_eq) < 0 ||
                   copy_pattern(&out->input_jacobian, x->input_jac.colptr, x->input_jac.rows,
                                n_eq, x->n_inputs) < 0 ||
                   copy_pattern(&out->output_jacobian, x->output_jac.colptr, x->output_jac.rows,
                                graph->n_signals + 1, 2 * x->n_unknowns + x->n_inputs) < 0
               ? -1
               : 0;
}

static void export_free(Export *x)
{
    for (int p = 0; x->param_ident && p < x->graph->n_params; p++) bg_free(x->param_ident[p]);
    bg_free(x->param_ident);
    bg_free(x->name);
    bg_free(x->input_of);
    bg_free(x->input_source);
    bg_free(x->leaf);
    bg_free(x->equations);
    bg_free(x->jac_entries);
    bg_free(x->jac_colptr);
    bg_free(x->jac_rows);
    sparse_free(&x->input_jac);
    sparse_free(&x->output_jac);
    bg_free(x->power_jac_entries);
    bg_free(x->power_jac_columns);
    bg_free(x->row_roots);
    bg_free(x->inits);
    bg_free(x->switches);
    bg_free(x->mode_op);
    bg_free(x->modes_member);
    bg_free(bg_buf_take(&x->header));
    bg_free(bg_buf_take(&x->source));
    bg_free(bg_buf_take(&x->main_source));
    bg_model_free(x->model);
    bg_system_free(x->system);
}

BgStatus bg_graph_export_c(BgGraph *graph, const BgExportOptions *options, BgExport *out,
                           BgDiags *diags)
{
    if (out) memset(out, 0, sizeof *out);
    if (!graph || !out) {
        bg_diag_add(diags, BG_ERROR, BG_ERR_USAGE, NULL, 0, BG_STAGE_COMPILE,
                    "bg_graph_export_c: no graph or no output");
        return BG_ERR_USAGE;
    }
    BgTally tally = bg_tally_start(diags, BG_STAGE_COMPILE);
    Export x = {.graph = graph, .diags = diags, .options = options};
    int failed = 0;
    if (options && options->name && !(ex_is_identifier(options->name, 0) &&
                                      !is_reserved_c(options->name))) {
        bg_error_at(diags, BG_ERR_USAGE, BG_STAGE_COMPILE, (BgLoc){NULL, 0},
                    "the name '%s' is not a C identifier", options->name);
        return BG_ERR_USAGE;
    }
    BgSystemOptions system_options;
    bg_system_options_init(&system_options);
    system_options.inputs = options && options->n_inputs > 0;
    x.system = bg_system_build_with(graph, &system_options, diags);
    x.model = x.system ? bg_model_compile(x.system, NULL, 0, NULL, 0, diags) : NULL;
    if (!x.model) {
        export_free(&x);
        BgStatus status = BG_ERR_USAGE;
        for (int i = bg_diags_count(diags) - 1; i >= 0; i--)
            if (bg_diags_get(diags, i)->severity == BG_ERROR) status = bg_diags_get(diags, i)->code;
        return status;
    }
    x.pool = x.system->pool;
    x.explicit_ode = x.model->explicit_ode;
    x.n_states = x.model->n_states;
    x.n_unknowns = x.model->n_unknowns;
    x.name = options && options->name ? bg_strdup(options->name) : model_identifier(graph);
    if (!x.name) failed = ran_out(&x);
    int n_equations = x.explicit_ode ? x.n_states : x.n_unknowns;
    unsigned solver_reads = READS(LEAF_T) | READS(LEAF_PARAM) | READS(LEAF_Y) | READS(LEAF_U) |
                            (x.explicit_ode ? 0u : READS(LEAF_YP));
    unsigned row_reads = READS(LEAF_T) | READS(LEAF_PARAM) | READS(LEAF_Y) | READS(LEAF_U) |
                         READS(LEAF_YP);
    failed = failed || name_params(&x) < 0 || choose_inputs(&x) < 0 || map_leaves(&x) < 0 ||
             make_equations(&x) < 0 || make_row_and_inits(&x) < 0 ||
             check_reads(&x, "the equations", x.equations, n_equations, solver_reads) < 0 ||
             make_jacobian(&x) < 0 ||
             check_reads(&x, "the Jacobian", x.jac_entries, x.jac_nnz,
                         solver_reads | READS(LEAF_CJ)) < 0 ||
             check_reads(&x, "the outputs", x.row_roots, x.n_row, row_reads) < 0 ||
             check_reads(&x, "the initial values", x.inits, x.n_unknowns, READS(LEAF_PARAM)) < 0 ||
             make_input_output_jacobians(&x) < 0 ||
             check_reads(&x, "the Jacobian in the inputs", x.input_jac.entries, x.input_jac.nnz,
                         solver_reads) < 0 ||
             check_reads(&x, "the outputs' Jacobian", x.output_jac.entries, x.output_jac.nnz,
                         row_reads) < 0 ||
             make_power_jacobian(&x) < 0 ||
             check_reads(&x, "the power's Jacobian", x.power_jac_entries, x.power_jac_nnz,
                         row_reads | READS(LEAF_CJ)) < 0 ||
             freeze_modes(&x) < 0;
    if (!failed) {
        write_header(&x);
        failed = write_source(&x) < 0 || (options && options->with_solver && write_main(&x) < 0);
    }
    if (!failed) {
        out->header = bg_buf_take(&x.header);
        out->source = bg_buf_take(&x.source);
        out->main_source = options && options->with_solver ? bg_buf_take(&x.main_source) : NULL;
        out->name = x.name;
        x.name = NULL;
        if (!out->header || !out->source ||
            (options && options->with_solver && !out->main_source) ||
            describe_export(&x, out) < 0) {
            bg_export_clear(out);
            failed = ran_out(&x);
        }
    }
    if (failed && x.out_of_memory)
        bg_error_at(diags, BG_ERR_NOMEM, BG_STAGE_COMPILE, file_loc(&x), "out of memory");
    export_free(&x);
    if (!failed) return BG_OK;
    bg_tally_errors(&tally, diags);
    return tally.errors > 0 ? tally.first : BG_ERR_NOMEM;
}
