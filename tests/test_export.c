/* bond export-c (libbond/export.c): every bundled and test model that compiles is exported,
 * compiled with `cc -std=c99 -Wall -Wextra -Werror -pedantic` together with a driver this test
 * writes, and run on random points; the driver prints every value as a hex float (%a).
 *
 * What is compared, and how closely:
 *   - against tapes of the same unfolded expressions (the system's rates or residual F, and the
 *     row: every state, the outputs, H, P_supply, P_diss), the parameters a random change of the
 *     file's values with the derived ones recomputed by ex_eval: to the bit (NaN matches NaN),
 *     and the same finiteness status. The exported code is compiled with -ffp-contract=off and
 *     -fno-builtin for the transcendental functions, as native.h says: the same operations in
 *     the same order with the same libm give the same bits;
 *   - the parameters after MODEL_params_default and MODEL_params_update, and the initial state,
 *     against the compiled model's (ex_eval of the same expressions): to the bit;
 *   - against the compiled model's folded tapes (bg_work_rates / bg_work_residual,
 *     bg_work_jacobian / bg_work_dae_jacobian) at the file's values: folding evaluates
 *     constant subexpressions once and may regroup them (R/L*x becomes 24*x), a rounding or
 *     two per operation, which a sum of terms of either sign can bring up to the size of its
 *     largest term: |exported - folded| <= 1e-12 * max(1, |folded|) (measured worst: printed
 *     as a note). Entries of the exported Jacobian's pattern (structural, over the unfolded
 *     expressions) that the compiled pattern lacks must be 0 there;
 *   - MODEL_input_jacobian (d f/du or dF/du) and MODEL_output_jacobian (the outputs' and H's
 *     in y, yp and u) against central differences of the exported functions, computed by the
 *     driver at the same points, within the bound compare_column derives; an entry outside
 *     the exported pattern must be 0 there, so the pattern holds every dependence found;
 *   - MODEL_main.c (--with-solver) for an RLC circuit, Fig. 4's closed loop and three DAEs
 *     (the algebraic ladder, a state in derivative causality, support.h's chain of nonlinear
 *     dampers with 8 states and 4 algebraic unknowns) against `bond simulate`: the same header and rows, every value within
 *     rtol |value| + atol of bond simulate's, E_err within rtol max|H| + atol (the two runs are
 *     the same IDA, the same tolerances, output times and Jacobian assembly; what differs is the
 *     unfolded expressions' rounding; the count of identical cells is printed as a note);
 *     and two models with switched laws (the quarter car with its road table, and with a
 *     signal of if, sat and step), whose events MODEL_main.c locates and handles as bond
 *     simulate does: the same rows, event rows included, their times within 1e-9 (measured:
 *     1.2e-11), values within the bounds compare_csv states.
 * Without a compiler the suite says so and skips; without SUNDIALS's headers the solver part
 * does. */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "../libbond/internal.h"
#include "harness.h"
#include "support.h"

static uint64_t rng = 0x13198a2e03707344ull;

static double uniform(double lo, double hi)
{
    return xorshift_uniform(&rng, lo, hi);
}

static int same_bits(double a, double b)
{
    if (a != a && b != b) return 1;
    return memcmp(&a, &b, sizeof a) == 0;
}

enum { N_TRIALS = 40 };

#define BIT_FLAGS                                                                              \
    "-ffp-contract=off -fno-builtin-sin -fno-builtin-cos -fno-builtin-tan -fno-builtin-asin "  \
    "-fno-builtin-acos -fno-builtin-atan -fno-builtin-sinh -fno-builtin-cosh "                 \
    "-fno-builtin-tanh -fno-builtin-exp -fno-builtin-log -fno-builtin-pow "                    \
    "-fno-builtin-atan2 -fno-builtin-fmin -fno-builtin-fmax"
#define PEDANTIC "cc -std=c99 -Wall -Wextra -Werror -pedantic -O2 "

/* The driver: reads trials from stdin, prints tagged lines "TAG STATUS v1 v2 ..." (%a). */
static const char driver_text[] =
    "#include <math.h>\n#include <stdio.h>\n#include <stdlib.h>\n#include \"m.h\"\n"
    "#define NEQ (m_EXPLICIT ? m_N_STATES : m_N_UNKNOWNS)\n"
    "static void equations(double t, double *y, double *yp, double *u, m_params *p, double *f)\n{\n"
    "#if m_EXPLICIT\n    (void)yp;\n    (void)m_rates(t, y, u, p, f);\n"
    "#else\n    (void)m_residual(t, y, yp, u, p, f);\n#endif\n}\n"
    "static void outputs_and_h(double t, double *y, double *yp, double *u, m_params *p, double *f)\n{\n"
    "    (void)m_outputs(t, y, yp, u, p, f);\n    f[m_N_OUTPUTS] = m_energy(t, y, yp, u, p);\n}\n"
    "static double get(void)\n{\n    char word[80];\n"
    "    if (scanf(\"%79s\", word) != 1) exit(3);\n    return strtod(word, NULL);\n}\n"
    "static void put(const char *tag, int status, const double *v, int n)\n{\n"
    "    printf(\"%s %d\", tag, status);\n"
    "    for (int i = 0; i < n; i++) printf(\" %a\", v[i]);\n    printf(\"\\n\");\n}\n"
    "static double *param(m_params *p, int k) { return (double *)((char *)p + m_param_offsets[k]); }\n"
    "int main(void)\n{\n"
    "    static m_params p;\n"
    "    static double y[m_N_UNKNOWNS + 1], yp[m_N_UNKNOWNS + 1], u[m_N_INPUTS + 1];\n"
    "    static double eq[m_N_UNKNOWNS + 1], jac[m_JAC_NNZ + 1], row[m_N_ROW + 1];\n"
    "    static double out[m_N_OUTPUTS + 1], values[m_N_PARAMS + 1];\n"
    "    m_params_default(&p);\n"
    "    for (int k = 0; k < m_N_PARAMS; k++) values[k] = *param(&p, k);\n"
    "    put(\"params\", 0, values, m_N_PARAMS);\n"
    "    m_initial_state(&p, y);\n    put(\"init\", 0, y, m_N_UNKNOWNS);\n"
    "    static double pattern[m_N_UNKNOWNS + m_JAC_NNZ + 2];\n"
    "    for (int c = 0; c <= m_N_UNKNOWNS; c++) pattern[c] = m_jac_colptr[c];\n"
    "    put(\"colptr\", 0, pattern, m_N_UNKNOWNS + 1);\n"
    "    for (int k = 0; k < m_JAC_NNZ; k++) pattern[k] = m_jac_rows[k];\n"
    "    put(\"rows\", 0, pattern, m_JAC_NNZ);\n"
    "    static double sparse[2 * m_N_UNKNOWNS + m_N_INPUTS + m_INPUT_JAC_NNZ + m_OUTPUT_JAC_NNZ + 2];\n"
    "    for (int c = 0; c <= m_N_INPUTS; c++) sparse[c] = m_input_jac_colptr[c];\n"
    "    put(\"ucolptr\", 0, sparse, m_N_INPUTS + 1);\n"
    "    for (int k = 0; k < m_INPUT_JAC_NNZ; k++) sparse[k] = m_input_jac_rows[k];\n"
    "    put(\"urows\", 0, sparse, m_INPUT_JAC_NNZ);\n"
    "    for (int c = 0; c <= 2 * m_N_UNKNOWNS + m_N_INPUTS; c++) sparse[c] = m_output_jac_colptr[c];\n"
    "    put(\"ocolptr\", 0, sparse, 2 * m_N_UNKNOWNS + m_N_INPUTS + 1);\n"
    "    for (int k = 0; k < m_OUTPUT_JAC_NNZ; k++) sparse[k] = m_output_jac_rows[k];\n"
    "    put(\"orows\", 0, sparse, m_OUTPUT_JAC_NNZ);\n"
    "    int trials = (int)get();\n"
    "    for (int trial = 0; trial < trials; trial++) {\n"
    "        double t = get(), cj = get();\n"
    "        for (int i = 0; i < m_N_UNKNOWNS; i++) y[i] = get();\n"
    "        for (int i = 0; i < m_N_UNKNOWNS; i++) yp[i] = get();\n"
    "        for (int k = 0; k < m_N_INPUTS; k++) u[k] = get();\n"
    "        for (int k = 0; k < m_N_PARAMS; k++) *param(&p, k) = get();\n"
    "        m_params_update(&p);\n"
    "        for (int k = 0; k < m_N_PARAMS; k++) values[k] = *param(&p, k);\n"
    "        put(\"update\", 0, values, m_N_PARAMS);\n"
    "#if m_N_MODES > 0\n"
    "        /* the modes at the point: each comparison's outcome there */\n"
    "        (void)m_init_modes(t, y, yp, u, &p);\n"
    "#endif\n"
    "#if m_EXPLICIT\n"
    "        (void)cj;\n"
    "        put(\"eq\", m_rates(t, y, u, &p, eq), eq, m_N_STATES);\n"
    "        put(\"jac\", m_jacobian(t, y, u, &p, jac), jac, m_JAC_NNZ);\n"
    "#else\n"
    "        put(\"eq\", m_residual(t, y, yp, u, &p, eq), eq, m_N_UNKNOWNS);\n"
    "        put(\"jac\", m_jacobian(t, y, yp, u, &p, cj, jac), jac, m_JAC_NNZ);\n"
    "#endif\n"
    "        put(\"row\", m_row(t, y, yp, u, &p, row), row, m_N_ROW);\n"
    "        put(\"out\", m_outputs(t, y, yp, u, &p, out), out, m_N_OUTPUTS);\n"
    "        double h = m_energy(t, y, yp, u, &p);\n"
    "        put(\"H\", 0, &h, 1);\n"
    "        static double uj[m_INPUT_JAC_NNZ + 1], oj[m_OUTPUT_JAC_NNZ + 1];\n"
    "        static double fa[m_N_UNKNOWNS + m_N_OUTPUTS + 2], fb[m_N_UNKNOWNS + m_N_OUTPUTS + 2];\n"
    "        static double fd[m_N_UNKNOWNS + m_N_OUTPUTS + 2];\n"
    "#if m_EXPLICIT\n"
    "        put(\"ujac\", m_input_jacobian(t, y, u, &p, uj), uj, m_INPUT_JAC_NNZ);\n"
    "#else\n"
    "        put(\"ujac\", m_input_jacobian(t, y, yp, u, &p, uj), uj, m_INPUT_JAC_NNZ);\n"
    "#endif\n"
    "        put(\"ojac\", m_output_jacobian(t, y, yp, u, &p, oj), oj, m_OUTPUT_JAC_NNZ);\n"
    "        /* central differences of the exported functions, a dense column each */\n"
    "        for (int c = 0; c < m_N_INPUTS; c++) {\n"
    "            double saved = u[c], step = 1e-6 * fmax(1.0, fabs(saved));\n"
    "            u[c] = saved + step;\n            equations(t, y, yp, u, &p, fa);\n"
    "            u[c] = saved - step;\n            equations(t, y, yp, u, &p, fb);\n"
    "            u[c] = saved;\n"
    "            for (int r = 0; r < NEQ; r++) fd[r] = (fa[r] - fb[r]) / (2 * step);\n"
    "            put(\"ufd\", 0, fd, NEQ);\n"
    "        }\n"
    "        for (int c = 0; c < 2 * m_N_UNKNOWNS + m_N_INPUTS; c++) {\n"
    "            double *slot = c < m_N_UNKNOWNS ? &y[c] : c < 2 * m_N_UNKNOWNS ? &yp[c - m_N_UNKNOWNS]\n"
    "                                                                       : &u[c - 2 * m_N_UNKNOWNS];\n"
    "            double saved = *slot, step = 1e-6 * fmax(1.0, fabs(saved));\n"
    "            *slot = saved + step;\n            outputs_and_h(t, y, yp, u, &p, fa);\n"
    "            *slot = saved - step;\n            outputs_and_h(t, y, yp, u, &p, fb);\n"
    "            *slot = saved;\n"
    "            for (int r = 0; r <= m_N_OUTPUTS; r++) fd[r] = (fa[r] - fb[r]) / (2 * step);\n"
    "            put(\"ofd\", 0, fd, m_N_OUTPUTS + 1);\n"
    "        }\n"
    "    }\n"
    "    return 0;\n}\n";


static int write_text(const char *path, const char *text)
{
    FILE *file = fopen(path, "w");
    if (!file) return -1;
    int failed = fputs(text, file) < 0;
    failed |= fclose(file) != 0;
    return failed ? -1 : 0;
}


/* The next line of *cursor with tag: its status and up to n values into v. -1 if absent. */
static int take_line(char **cursor, const char *tag, double *v, int n, int *status)
{
    char *line = *cursor, *end = strchr(line, '\n');
    if (!end) return -1;
    *end = '\0';
    *cursor = end + 1;
    size_t length = strlen(tag);
    if (strncmp(line, tag, length) != 0 || line[length] != ' ') return -1;
    char *p = line + length;
    *status = (int)strtol(p, &p, 10);
    for (int i = 0; i < n; i++) v[i] = strtod(p, &p);
    return 0;
}

/* 1 + the first index that is not finite, or 0: the exported functions' status. */
static int status_of(const double *v, int n)
{
    for (int i = 0; i < n; i++)
        if (!isfinite(v[i])) return i + 1;
    return 0;
}

typedef struct {
    int files, exported, skipped, bit_mismatches, values;
    double worst_folded; /* |exported - folded| / max(1, |folded|) */
} Tally;

/* Counts values whose bits differ, naming the first. */
static int compare_bits(const char *file, const char *what, int trial, const double *want,
                        const double *got, int n)
{
    int differ = 0;
    for (int i = 0; i < n; i++)
        if (!same_bits(want[i], got[i]) && differ++ == 0)
            th_fail(__FILE__, __LINE__, "%s: %s[%d] (trial %d): libbond %a, exported %a", file,
                    what, i, trial, want[i], got[i]);
    return differ;
}

/* The folded comparison: worst relative difference, a failure above 1e-12. */
static void compare_folded(const char *file, const char *what, const double *folded,
                           const double *exported, int n, Tally *tally)
{
    for (int i = 0; i < n; i++) {
        if (!isfinite(folded[i]) && !isfinite(exported[i])) continue;
        double d = fabs(exported[i] - folded[i]) / fmax(1.0, fabs(folded[i]));
        if (!(d <= 1e-12)) {
            th_fail(__FILE__, __LINE__, "%s: %s[%d]: folded %.17g, exported %.17g", file, what,
                    i, folded[i], exported[i]);
            return;
        }
        if (d > tally->worst_folded) tally->worst_folded = d;
    }
    th_passed++;
}

/* Column c of a CSC Jacobian against fd, its central difference (a dense column of n_rows):
 * |J - fd| <= 1e-6 (1 + |J|) + 1e-8 (1 + scale), scale the largest |value| of the function
 * at the point. A central difference with step h = 1e-6 max(1, |v|) is off by its truncation,
 * h^2/6 times the third derivative (covered by the first term unless that is 10^7 times the
 * first derivative), and by the rounding of the two values, about 2 eps |f| / (2h) =
 * 2.2e-10 |f| (the second term is 45 times that). An entry outside the pattern is 0. Returns
 * the count of entries off; counts the entries compared. */
static int compare_column(const char *file, const char *what, int trial, const int *colptr,
                          const int *rows, const double *values, int c, const double *fd,
                          int n_rows, double scale, long *compared)
{
    int off = 0;
    for (int r = 0; r < n_rows; r++) {
        double entry = 0;
        for (int k = colptr[c]; k < colptr[c + 1]; k++)
            if (rows[k] == r) entry = values[k];
        if (!isfinite(fd[r]) || !isfinite(entry)) continue;
        (*compared)++;
        double tolerance = 1e-6 * (1 + fabs(entry)) + 1e-8 * (1 + scale);
        if (!(fabs(entry - fd[r]) <= tolerance) && off++ == 0)
            th_fail(__FILE__, __LINE__, "%s: %s (%d, %d) (trial %d): exported %.17g, central "
                    "difference %.17g", file, what, r, c, trial, entry, fd[r]);
    }
    return off;
}

static double largest_magnitude(const double *v, int n)
{
    double largest = 0;
    for (int i = 0; i < n; i++)
        if (isfinite(v[i]) && fabs(v[i]) > largest) largest = fabs(v[i]);
    return largest;
}

/* The reference roots, as export.c makes them: the equations (f or F) and the row. */
static ExTape *equation_tape(const BgSystem *system, const BgModel *model)
{
    const BgGraph *graph = system->graph;
    int n = model->explicit_ode ? model->n_states : model->n_unknowns;
    ExNode *roots = calloc((size_t)n + 1, sizeof *roots);
    int i = 0;
    for (int s = 0; s < graph->n_states; s++) {
        if (system->dependent_full[s] != EX_NONE) continue;
        roots[i++] = model->explicit_ode ? system->rate_full[s]
                                         : ex_sub(system->pool, ex_var(system->pool,
                                                                        system->var_rate0 + s),
                                                  system->rate_full[s]);
    }
    for (int k = 0; k < system->n_algebraic && !model->explicit_ode; k++)
        roots[i++] = system->algebraic[k].residual_full;
    ExTape *tape = ex_tape_new(system->pool, roots, n);
    free(roots);
    return tape;
}

static ExTape *row_tape(const BgSystem *system, int *n_row)
{
    const BgGraph *graph = system->graph;
    int n = graph->n_states + graph->n_signals + 3, r = 0;
    ExNode *roots = calloc((size_t)n, sizeof *roots);
    for (int s = 0; s < graph->n_states; s++)
        roots[r++] = system->dependent_full[s] != EX_NONE ? system->dependent_full[s]
                                                          : ex_var(system->pool, graph->states[s].var);
    for (int k = 0; k < graph->n_signals; k++) roots[r++] = system->signal_full[k];
    roots[r++] = system->energy;
    roots[r++] = system->supply;
    roots[r++] = system->dissipation;
    ExTape *tape = ex_tape_new(system->pool, roots, n);
    free(roots);
    *n_row = n;
    return tape;
}

/* Exports graph (options), compiles it with the driver in dir, runs the trials and compares.
 * system must be built with the same inputs form; u values go to the inputs named. */
static void check_export(const char *file, BgGraph *graph, const BgSystem *system,
                         const BgExportOptions *options, const char *dir, Tally *tally)
{
    BgDiags *diags = bg_diags_new();
    BgModel *model = bg_model_compile(system, NULL, 0, NULL, 0, diags);
    BgExport exported;
    BgStatus status = bg_graph_export_c(graph, options, &exported, diags);
    if (!model || status != BG_OK) {
        CHECK_MSG(!model && status != BG_OK, "%s: compiled %d, exported %d", file, model != NULL,
                  (int)status);
        tally->skipped++;
        bg_model_free(model);
        bg_diags_free(diags);
        return;
    }
    tally->exported++;
    char path[1400], command[4400];
    snprintf(path, sizeof path, "%s/m.h", dir);
    int written = write_text(path, exported.header) == 0;
    snprintf(path, sizeof path, "%s/m.c", dir);
    written &= write_text(path, exported.source) == 0;
    snprintf(path, sizeof path, "%s/driver.c", dir);
    written &= write_text(path, driver_text) == 0;
    CHECK_MSG(written, "%s: cannot write into %s", file, dir);
    CHECK_MSG(strstr(exported.header, "libbond " BG_VERSION) != NULL, "%s: no version in the header",
              file);
    snprintf(command, sizeof command,
             "cd '%s' && " PEDANTIC BIT_FLAGS " m.c driver.c -o driver -lm 2> cc.err", dir);
    int compiled = run_shellf("%s", command) == 0;
    if (!compiled) {
        snprintf(path, sizeof path, "%s/cc.err", dir);
        char *errors = read_whole_file(path, NULL);
        th_fail(__FILE__, __LINE__, "%s: the exported code does not compile:\n%.2000s", file,
                errors ? errors : "");
        free(errors);
    }
    const BgGraph *g = system->graph;
    int n = model->n_unknowns, n_eq = model->explicit_ode ? model->n_states : n;
    int n_params = g->n_params, n_vars = system->n_vars, n_row = 0;
    int n_inputs = options ? options->n_inputs : 0;
    ExTape *eq_tape = equation_tape(system, model), *r_tape = row_tape(system, &n_row);
    int n_scratch = ex_tape_n_scratch(eq_tape);
    if (ex_tape_n_scratch(r_tape) > n_scratch) n_scratch = ex_tape_n_scratch(r_tape);
    size_t big = (size_t)(n + n_params + n_row + n_vars + 8);
    double *vars = calloc((size_t)N_TRIALS * (n_vars + 4), sizeof(double));
    double *cjs = calloc(N_TRIALS, sizeof(double));
    double *scratch = calloc((size_t)n_scratch + 1, sizeof(double));
    double *want = calloc(big, sizeof(double)), *got = calloc(big, sizeof(double));
    int *input_var = calloc((size_t)n_inputs + 1, sizeof(int));
    for (int j = 0; j < n_inputs; j++)
        for (int k = 0; k < system->n_inputs; k++)
            if (strcmp(g->elements[system->input_element[k]].id, options->inputs[j]) == 0)
                input_var[j] = system->var_input0 + k;
    /* the trials: the point, the parameters (every other one changed), in the vars of each */
    snprintf(path, sizeof path, "%s/in.txt", dir);
    FILE *in = fopen(path, "w");
    if (in) fprintf(in, "%d\n", N_TRIALS);
    for (int trial = 0; trial < N_TRIALS && in; trial++) {
        double *v = vars + (size_t)trial * (n_vars + 4);
        double t = uniform(0, 10), cj = trial % 2 ? uniform(0, 100) : 0;
        cjs[trial] = cj;
        v[g->var_time] = t;
        fprintf(in, "%a %a\n", t, cj);
        for (int i = 0; i < n; i++) {
            v[model->unknown_var[i]] = model->y0[i] + uniform(-2, 2);
            fprintf(in, "%a ", v[model->unknown_var[i]]);
        }
        for (int i = 0; i < n; i++) {
            double rate = uniform(-2, 2);
            if (model->unknown_rate_var[i] >= 0) v[model->unknown_rate_var[i]] = rate;
            fprintf(in, "%a ", rate);
        }
        for (int j = 0; j < n_inputs; j++) {
            v[input_var[j]] = uniform(-1, 1);
            fprintf(in, "%a ", v[input_var[j]]);
        }
        for (int k = 0; k < n_params; k++) {
            int p = g->param_order ? g->param_order[k] : k;
            const BgParam *param = &g->params[p];
            double value = model->params[p];
            if (ex_is_const(g->pool, param->value, NULL)) {
                if (trial % 2) value *= 1 + uniform(-0.25, 0.25);
            } else {
                value = ex_eval(g->pool, param->value, v);
            }
            v[param->var] = value;
        }
        for (int p = 0; p < n_params; p++) fprintf(in, "%a ", v[g->params[p].var]);
        fprintf(in, "\n");
    }
    if (in) fclose(in);
    char *output = NULL;
    if (compiled) {
        snprintf(command, sizeof command, "cd '%s' && ./driver < in.txt > out.txt", dir);
        CHECK_MSG(run_shellf("%s", command) == 0, "%s: the driver failed", file);
        snprintf(path, sizeof path, "%s/out.txt", dir);
        output = read_whole_file(path, NULL);
    }
    BgWork *work = bg_work_new(model);
    char *cursor = output;
    int differ = 0, st = 0;
    /* the exported pattern, and where each compiled entry is in it (-1: missing) */
    int n_jac_cols = model->explicit_ode ? model->n_states : n;
    int model_nnz = model->explicit_ode ? model->jac_nnz : model->dae_nnz;
    const int *colptr = model->explicit_ode ? model->jac_colptr : model->dae_colptr;
    const int *rows = model->explicit_ode ? model->jac_rows : model->dae_rows;
    double *ex_pattern = calloc(big + (size_t)8 * (model_nnz + n + 8), sizeof(double));
    int *ex_colptr = calloc((size_t)n + 2, sizeof(int)), ex_nnz = 0;
    int *slot_of = calloc((size_t)model_nnz + 1, sizeof(int));
    int8_t *in_model = NULL;
    /* the Jacobians in the inputs (columns: u) and of the outputs and H (columns: y, yp, u) */
    int n_out_cols = 2 * n + n_inputs, u_nnz = 0, o_nnz = 0;
    int *u_colptr = calloc((size_t)n_inputs + 2, sizeof(int)), *u_rows = NULL;
    int *o_colptr = calloc((size_t)n_out_cols + 2, sizeof(int)), *o_rows = NULL;
    double *u_values = NULL, *o_values = NULL;
    double *column = calloc((size_t)n + g->n_signals + 2, sizeof(double));
    long jac_compared = 0;
    int jac_off = 0;
    if (cursor) {
        CHECK(take_line(&cursor, "params", got, n_params, &st) == 0);
        differ += compare_bits(file, "params", -1, model->params, got, n_params);
        CHECK(take_line(&cursor, "init", got, n, &st) == 0);
        differ += compare_bits(file, "initial state", -1, model->y0, got, n);
        CHECK(take_line(&cursor, "colptr", ex_pattern, n + 1, &st) == 0);
        for (int c = 0; c <= n; c++) ex_colptr[c] = (int)ex_pattern[c];
        ex_nnz = ex_colptr[n_jac_cols];
        CHECK(take_line(&cursor, "rows", ex_pattern, ex_nnz, &st) == 0);
        in_model = calloc((size_t)ex_nnz + 1, 1);
        int missing = 0;
        for (int c = 0; c < n_jac_cols; c++)
            for (int k = colptr[c]; k < colptr[c + 1]; k++) {
                slot_of[k] = -1;
                for (int e = ex_colptr[c]; e < ex_colptr[c + 1]; e++)
                    if ((int)ex_pattern[e] == rows[k]) slot_of[k] = e, in_model[e] = 1;
                missing += slot_of[k] < 0;
            }
        CHECK_MSG(missing == 0, "%s: %d entries of the compiled Jacobian pattern are not exported",
                  file, missing);
        CHECK(take_line(&cursor, "ucolptr", ex_pattern, n_inputs + 1, &st) == 0);
        for (int c = 0; c <= n_inputs; c++) u_colptr[c] = (int)ex_pattern[c];
        u_nnz = u_colptr[n_inputs];
        u_rows = calloc((size_t)u_nnz + 1, sizeof(int));
        u_values = calloc((size_t)u_nnz + 1, sizeof(double));
        CHECK(take_line(&cursor, "urows", ex_pattern, u_nnz, &st) == 0);
        for (int k = 0; k < u_nnz && u_rows; k++) u_rows[k] = (int)ex_pattern[k];
        CHECK(take_line(&cursor, "ocolptr", ex_pattern, n_out_cols + 1, &st) == 0);
        for (int c = 0; c <= n_out_cols; c++) o_colptr[c] = (int)ex_pattern[c];
        o_nnz = o_colptr[n_out_cols];
        o_rows = calloc((size_t)o_nnz + 1, sizeof(int));
        o_values = calloc((size_t)o_nnz + 1, sizeof(double));
        double *o_read = calloc((size_t)o_nnz + 1, sizeof(double));
        CHECK(o_read && take_line(&cursor, "orows", o_read, o_nnz, &st) == 0);
        for (int k = 0; k < o_nnz && o_rows && o_read; k++) o_rows[k] = (int)o_read[k];
        free(o_read);
        if (!u_rows || !u_values || !o_rows || !o_values) cursor = NULL;
    }
    double *y = calloc((size_t)n + 1, sizeof(double)), *yp = calloc((size_t)n + 1, sizeof(double));
    double *folded = calloc(big + (size_t)model_nnz, sizeof(double));
    double *jac = calloc((size_t)ex_nnz + 1, sizeof(double));
    double *model_row = calloc((size_t)model->n_columns + 1, sizeof(double));
    double *row_got = calloc((size_t)n_row + 1, sizeof(double));
    for (int trial = 0; trial < N_TRIALS && cursor && differ < 5; trial++) {
        double *v = vars + (size_t)trial * (n_vars + 4);
        double t = v[g->var_time];
        /* at the file's values with u = 0, without switched laws: the compiled model too */
        int folded_point = trial % 2 == 0 && n_inputs == 0 && model->n_modes == 0;
        for (int i = 0; i < n; i++) {
            y[i] = v[model->unknown_var[i]];
            yp[i] = model->unknown_rate_var[i] >= 0 ? v[model->unknown_rate_var[i]] : 0;
        }
        for (int p = 0; p < n_params; p++) want[p] = v[g->params[p].var];
        if (take_line(&cursor, "update", got, n_params, &st) < 0) break;
        differ += compare_bits(file, "params after update", trial, want, got, n_params);
        /* the equations */
        ex_tape_eval(eq_tape, v, scratch, want);
        if (take_line(&cursor, "eq", got, n_eq, &st) < 0) break;
        differ += compare_bits(file, model->explicit_ode ? "rates" : "residual", trial, want, got,
                               n_eq);
        CHECK_MSG(st == status_of(want, n_eq), "%s: equations' status %d, want %d", file, st,
                  status_of(want, n_eq));
        tally->values += n_eq;
        int finite = status_of(want, n_eq) == 0;
        double eq_scale = largest_magnitude(want, n_eq);
        if (folded_point && finite &&
            (model->explicit_ode ? bg_work_rates(model, work, t, y, folded)
                                 : bg_work_residual(model, work, t, y, yp, folded)) == 0)
            compare_folded(file, "equations (folded)", folded, got, n_eq, tally);
        /* the Jacobian, against the folded one on its pattern; the entries the compiled
         * pattern lacks are 0 */
        int jac_status = 0;
        if (take_line(&cursor, "jac", jac, ex_nnz, &jac_status) < 0) break;
        if (folded_point && finite && jac_status == 0 &&
            (model->explicit_ode
                 ? bg_work_jacobian(model, work, t, y, folded)
                 : bg_work_dae_jacobian(model, work, t, y, yp, cjs[trial], folded)) == 0) {
            for (int k = 0; k < model_nnz; k++) got[k] = slot_of[k] >= 0 ? jac[slot_of[k]] : NAN;
            compare_folded(file, "Jacobian (folded)", folded, got, model_nnz, tally);
            int extra = 0;
            for (int e = 0; e < ex_nnz; e++) extra += !in_model[e] && !(fabs(jac[e]) <= 1e-12);
            CHECK_MSG(extra == 0, "%s: %d exported Jacobian entries outside the compiled pattern "
                      "are not 0", file, extra);
        }
        /* the row, the outputs and H */
        ex_tape_eval(r_tape, v, scratch, want);
        if (take_line(&cursor, "row", row_got, n_row, &st) < 0) break;
        differ += compare_bits(file, "row", trial, want, row_got, n_row);
        CHECK_MSG(st == status_of(want, n_row), "%s: row status %d, want %d", file, st,
                  status_of(want, n_row));
        if (folded_point && bg_work_row(model, work, t, y, yp, model_row) == 0)
            differ += compare_bits(file, "row (bg_work_row)", trial, model_row + 1, row_got, n_row);
        if (take_line(&cursor, "out", got, g->n_signals, &st) < 0) break;
        differ += compare_bits(file, "outputs", trial, row_got + g->n_states, got, g->n_signals);
        if (take_line(&cursor, "H", got, 1, &st) < 0) break;
        differ += compare_bits(file, "H", trial, row_got + n_row - 3, got, 1);
        tally->values += n_row;
        int u_status = 0, o_status = 0;
        if (take_line(&cursor, "ujac", u_values, u_nnz, &u_status) < 0 ||
            take_line(&cursor, "ojac", o_values, o_nnz, &o_status) < 0)
            break;
        int columns_read = 1;
        for (int c = 0; c < n_inputs && columns_read; c++) {
            columns_read = take_line(&cursor, "ufd", column, n_eq, &st) == 0;
            if (columns_read && u_status == 0 && finite)
                jac_off += compare_column(file, "d(equations)/du", trial, u_colptr, u_rows,
                                          u_values, c, column, n_eq, eq_scale, &jac_compared);
        }
        double out_scale = largest_magnitude(row_got + g->n_states, g->n_signals + 1);
        int out_finite = status_of(row_got + g->n_states, g->n_signals + 1) == 0;
        for (int c = 0; c < n_out_cols && columns_read; c++) {
            columns_read = take_line(&cursor, "ofd", column, g->n_signals + 1, &st) == 0;
            if (columns_read && o_status == 0 && out_finite)
                jac_off += compare_column(file, "d(outputs, H)/d(y, yp, u)", trial, o_colptr,
                                          o_rows, o_values, c, column, g->n_signals + 1,
                                          out_scale, &jac_compared);
        }
        if (!columns_read) break;
        if (trial == N_TRIALS - 1) th_passed++;
    }
    CHECK_MSG(jac_off == 0, "%s: %d entries of the input and output Jacobians differ from "
              "central differences (%ld compared)", file, jac_off, jac_compared);
    CHECK_MSG(!cursor || jac_compared > 0 || n == 0, "%s: no entry of the input and output "
              "Jacobians compared", file);
    free(u_colptr);
    free(u_rows);
    free(u_values);
    free(o_colptr);
    free(o_rows);
    free(o_values);
    free(column);
    tally->bit_mismatches += differ;
    CHECK_MSG(differ == 0, "%s: %d values differ from libbond's tapes", file, differ);
    CHECK_MSG(!compiled || cursor, "%s: no output from the driver", file);
    free(y);
    free(yp);
    free(folded);
    free(jac);
    free(model_row);
    free(row_got);
    free(ex_pattern);
    free(ex_colptr);
    free(slot_of);
    free(in_model);
    free(output);
    free(input_var);
    free(vars);
    free(cjs);
    free(scratch);
    free(want);
    free(got);
    ex_tape_free(eq_tape);
    ex_tape_free(r_tape);
    bg_work_free(work);
    bg_export_clear(&exported);
    bg_model_free(model);
    bg_diags_free(diags);
}

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Every model file of dir (not its subdirectories), in name order. */
static void test_dir(const char *relative, const char *work, Tally *tally)
{
    DIR *listing = opendir(th_path(relative));
    if (!listing) {
        th_fail(__FILE__, __LINE__, "cannot list %s", relative);
        return;
    }
    char *names[256];
    int n = 0;
    for (struct dirent *entry; (entry = readdir(listing)) && n < 256;) {
        size_t length = strlen(entry->d_name);
        if (length > 4 && strcmp(entry->d_name + length - 4, ".xml") == 0)
            names[n++] = strdup(entry->d_name);
    }
    closedir(listing);
    qsort(names, (size_t)n, sizeof *names, by_name);
    for (int i = 0; i < n; i++) {
        char file[1024], dir[1400];
        snprintf(file, sizeof file, "%s/%s", relative, names[i]);
        snprintf(dir, sizeof dir, "%s/%d_%.*s", work, tally->files, (int)strlen(names[i]) - 4,
                 names[i]);
        tally->files++;
        BgDiags *diags = bg_diags_new();
        BgGraph *graph = bg_graph_load(th_path(file), diags);
        BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
        if (!system) {
            tally->skipped++;
        } else {
            char command[1500];
            snprintf(command, sizeof command, "mkdir -p '%s'", dir);
            CHECK(run_shellf("%s", command) == 0);
            BgExportOptions options;
            bg_export_options_init(&options);
            options.name = "m";
            check_export(file, graph, system, &options, dir, tally);
        }
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
        free(names[i]);
    }
}

/* --input: the RLC's and the mass-spring-damper's source gets u[0] added; the analysis form's
 * tapes with u set are the reference. */
static void test_inputs(const char *work, Tally *tally)
{
    const char *files[] = {"tests/models/rlc.xml", "tests/models/msd.xml"};
    const char *sources[] = {"source", "force"};
    for (int i = 0; i < 2; i++) {
        BgDiags *diags = bg_diags_new();
        BgGraph *graph = bg_graph_load(th_path(files[i]), diags);
        BgSystemOptions system_options;
        bg_system_options_init(&system_options);
        system_options.inputs = 1;
        BgSystem *system = graph ? bg_system_build_with(graph, &system_options, diags) : NULL;
        CHECK(system && system->n_inputs == 1);
        char dir[1400], command[1500];
        snprintf(dir, sizeof dir, "%s/input_%d", work, i);
        snprintf(command, sizeof command, "mkdir -p '%s'", dir);
        CHECK(run_shellf("%s", command) == 0);
        BgExportOptions options;
        bg_export_options_init(&options);
        options.name = "m";
        options.inputs = &sources[i];
        options.n_inputs = 1;
        if (system) check_export(files[i], graph, system, &options, dir, tally);
        /* a name that is no source, and one that is no element */
        const char *not_sources[] = {"loop", "v"};
        const char *bad[] = {not_sources[i], "nowhere"};
        for (int b = 0; b < 2 && graph; b++) {
            BgExport out;
            options.inputs = &bad[b];
            bg_diags_clear(diags);
            BgStatus status = bg_graph_export_c(graph, &options, &out, diags);
            char text[400] = "";
            if (bg_diags_count(diags) > 0) bg_diag_format(bg_diags_get(diags, 0), text, sizeof text);
            CHECK_MSG(status != BG_OK && !out.source && strstr(text, bad[b]) &&
                          strstr(text, b == 0 ? "not a source" : "no such element"),
                      "%s --input %s: %d, %s", files[i], bad[b], (int)status, text);
        }
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
}

/* Switched laws and a table (test_events.c's quarter car, with a signal of if, sat and step):
 * the exported code reads each comparison's mode, which the driver sets at each point with
 * m_init_modes (the comparison's outcome there: g = left - right has the comparison's sign),
 * so that the values are the unfolded tapes' (which evaluate the comparisons as written). */
static char switched_model[4096]; /* quarter_car_text with its signal; suite_export makes it */

static void test_switched(const char *work, Tally *tally)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory(switched_model, strlen(switched_model),
                                          "quarter_car.xml", diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    CHECK(system != NULL);
    char dir[1400], command[1500];
    snprintf(dir, sizeof dir, "%s/switched", work);
    snprintf(command, sizeof command, "mkdir -p '%s'", dir);
    CHECK(run_shellf("%s", command) == 0);
    BgExportOptions options;
    bg_export_options_init(&options);
    options.name = "m";
    int before = tally->exported;
    if (system) check_export("quarter_car.xml (switched)", graph, system, &options, dir, tally);
    CHECK(tally->exported == before + 1);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* A name that is not an identifier is refused; the model's name made one is the default. */
static void test_names(void)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path("tests/models/rlc.xml"), diags);
    BgExportOptions options;
    bg_export_options_init(&options);
    BgExport out;
    CHECK(graph && bg_graph_export_c(graph, &options, &out, diags) == BG_OK && out.name &&
          ex_is_identifier(out.name, 0));
    bg_export_clear(&out);
    const char *bad[] = {"2x", "a.b", "double"};
    for (int i = 0; i < 3 && graph; i++) {
        options.name = bad[i];
        CHECK_MSG(bg_graph_export_c(graph, &options, &out, diags) == BG_ERR_USAGE && !out.header,
                  "--name %s accepted", bad[i]);
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* A CSV's numbers: rows of n_columns values (caller frees); the row count in *n_rows. */
static double *csv_values(const char *text, int n_columns, long *n_rows)
{
    long capacity = 64, n = 0;
    double *v = malloc((size_t)capacity * n_columns * sizeof(double));
    const char *p = strchr(text, '\n');
    p = p ? p + 1 : text + strlen(text);
    while (v && *p) {
        if (n == capacity) {
            capacity *= 2;
            double *grown = realloc(v, (size_t)capacity * n_columns * sizeof(double));
            if (!grown) break;
            v = grown;
        }
        for (int c = 0; c < n_columns; c++) {
            char *end;
            v[n * n_columns + c] = strtod(p, &end);
            p = end;
            if (*p == ',' || *p == '\n') p++;
        }
        n++;
    }
    *n_rows = n;
    return v;
}

/* Compares the CSV files a (MODEL_main) and b (bond simulate); 0 when they agree as the file
 * comment says. An event row (dt > 0: its time is no multiple of dt) is located by IDA's root
 * finding in each run: the two times must agree to 1e-9 (test_events.c's EVENT_TOL), and a
 * value there may differ by its column's rate times the difference of the times and twice
 * IDA's root tolerance 100 eps (|t| + dt) (each run's root lies anywhere in an interval that
 * wide), besides rtol |x| + atol: the rate is the largest of the two secants of b's rows
 * around the event. With switched laws (switched), each value is within rtol max |column| +
 * atol instead, as E_err is: the two runs restart IDA at events located a few ulps apart,
 * from which their step sequences differ, and a state passing through 0 carries the error
 * made while it was large (IDA's error test weighs each step by rtol |y| + atol, the
 * global error follows the solution's scale, not its value at the row). */
static void compare_csv(const char *tag, const char *a_path, const char *b_path,
                        const char *const *nudged_paths, int n_nudged, double rtol, double atol,
                        double dt, int switched)
{
    char *a = read_whole_file(a_path, NULL), *b = read_whole_file(b_path, NULL);
    CHECK_MSG(a && b, "%s: no CSV (%s, %s)", tag, a ? "ok" : a_path, b ? "ok" : b_path);
    if (!a || !b) {
        free(a);
        free(b);
        return;
    }
    char *a_end = strchr(a, '\n'), *b_end = strchr(b, '\n');
    CHECK_MSG(a_end && b_end && a_end - a == b_end - b && strncmp(a, b, (size_t)(a_end - a)) == 0,
              "%s: the headers differ", tag);
    if (!a_end || !b_end) {
        free(a);
        free(b);
        return;
    }
    int n_columns = 1, error_column = -1, energy_column = -1;
    for (char *p = a, *start = a; p <= a_end; p++)
        if (*p == ',' || p == a_end) {
            size_t length = (size_t)(p - start);
            if (length == 5 && strncmp(start, "E_err", 5) == 0) error_column = n_columns - 1;
            if (length == 1 && strncmp(start, "H", 1) == 0) energy_column = n_columns - 1;
            if (*p == ',') n_columns++;
            start = p + 1;
        }
    long rows_a = 0, rows_b = 0;
    double *va = csv_values(a, n_columns, &rows_a), *vb = csv_values(b, n_columns, &rows_b);
    /* bond simulate's own event times with its tolerances changed in the 12th digit: how much
     * an event moves when an error test decided at its edge goes the other way (per row, 0
     * where the nudged runs have other rows) */
    double *spread = calloc((size_t)(rows_b > 0 ? rows_b : 1), sizeof(double));
    for (int k = 0; k < n_nudged && vb && spread; k++) {
        char *text = read_whole_file(nudged_paths[k], NULL);
        long rows_n = 0;
        double *vn = text ? csv_values(text, n_columns, &rows_n) : NULL;
        for (long r = 0; vn && rows_n == rows_b && r < rows_b; r++)
            spread[r] = fmax(spread[r], fabs(vn[r * n_columns] - vb[r * n_columns]));
        free(vn);
        free(text);
    }
    double max_h = 0, *scale = calloc((size_t)n_columns, sizeof(double));
    for (long r = 0; vb && energy_column >= 0 && r < rows_b; r++)
        max_h = fmax(max_h, fabs(vb[r * n_columns + energy_column]));
    for (long r = 0; vb && scale && r < rows_b; r++)
        for (int c = 0; c < n_columns; c++)
            scale[c] = fmax(scale[c], fabs(vb[r * n_columns + c]));
    long cells = 0, identical = 0, worse = 0, events = 0;
    double worst = 0, worst_time = 0;
    /* identical cells: the texts of the rows compared as numbers were printed the same */
    const char *pa = a_end + 1, *pb = b_end + 1;
    for (long r = 0; va && vb && r < rows_a && r < rows_b; r++) {
        const double *x = va + r * n_columns, *y = vb + r * n_columns;
        double ratio_dt = dt > 0 ? y[0] / dt : 0;
        int event = dt > 0 && fabs(ratio_dt - floor(ratio_dt + 0.5)) > 1e-9 * fmax(1, ratio_dt);
        double shift = 0;
        if (event) {
            events++;
            double dt_event = fabs(x[0] - y[0]);
            /* 1e-9, or twice as far as bond simulate's own event moves with its tolerances
             * nudged: an event time is not determined more closely than that */
            double time_bound = fmax(1e-9, spread ? 2 * spread[r] : 0);
            CHECK_MSG(dt_event <= time_bound, "%s: event row %ld at t = %.17g, bond simulate's at "
                      "%.17g (bound %.3g)", tag, r, x[0], y[0], time_bound);
            worst_time = fmax(worst_time, dt_event);
            shift = dt_event + 2 * 100 * 2.220446049250313e-16 * (fabs(y[0]) + dt);
        }
        for (int c = 0; c < n_columns; c++) {
            const char *sa = pa, *sb = pb;
            while (*pa && *pa != ',' && *pa != '\n') pa++;
            while (*pb && *pb != ',' && *pb != '\n') pb++;
            identical += pa - sa == pb - sb && strncmp(sa, sb, (size_t)(pa - sa)) == 0;
            if (*pa) pa++;
            if (*pb) pb++;
            cells++;
            double tolerance = c == error_column ? rtol * max_h + atol : rtol * fabs(y[c]) + atol;
            if (switched && scale && c != error_column) tolerance = rtol * scale[c] + atol;
            if (event && c > 0) {
                double rate = 0;
                for (int side = -1; side <= 1; side += 2) {
                    long q = r + side;
                    if (q < 0 || q >= rows_b) continue;
                    const double *z = vb + q * n_columns;
                    if (z[0] != y[0]) rate = fmax(rate, fabs((z[c] - y[c]) / (z[0] - y[0])));
                }
                tolerance += rate * shift;
            }
            double ratio = fabs(x[c] - y[c]) / tolerance;
            if (!(ratio <= 1)) worse++;
            if (ratio > worst) worst = ratio;
        }
    }
    CHECK_MSG(rows_a == rows_b && rows_a > 10, "%s: %ld rows, bond simulate %ld", tag, rows_a,
              rows_b);
    CHECK_MSG(worse == 0, "%s: %ld values outside the tolerance (worst %.3g of it)", tag, worse,
              worst);
    fprintf(stderr, "  note: [export] %s: %ld of %ld cells identical to bond simulate's, the "
            "largest difference %.2g of the tolerance", tag, identical, cells, worst);
    double widest = 0;
    for (long r = 0; spread && r < rows_b; r++) widest = fmax(widest, spread[r]);
    if (events > 0)
        fprintf(stderr, "; %ld event rows, their times %.2g s apart at most (bond simulate's own "
                "with its tolerances nudged by 1e-12: %.2g)", events, worst_time, widest);
    fprintf(stderr, "\n");
    free(scale);
    free(spread);
    free(va);
    free(vb);
    free(a);
    free(b);
}

/* --with-solver: MODEL_main.c against bond simulate. */
static void test_solver(const char *work)
{
    if (access("/usr/include/idas/idas.h", R_OK) != 0 &&
        access("/usr/local/include/idas/idas.h", R_OK) != 0) {
        fprintf(stderr, "  note: [export] no SUNDIALS headers (idas/idas.h): --with-solver not "
                        "tested\n");
        return;
    }
    const char *bond = getenv("BG_BOND");
    if (!bond || access(bond, X_OK) != 0) {
        th_fail(__FILE__, __LINE__, "BG_BOND is not set: run the tests with `make check`");
        return;
    }
    /* a DAE with states and algebraic unknowns: support.h's chain of nonlinear dampers */
    char chain_path[1400];
    snprintf(chain_path, sizeof chain_path, "%s/dae_chain.xml", work);
    char *chain = stage_chain_text(4, 2);
    CHECK(write_text(chain_path, chain) == 0);
    free(chain);
    /* switched laws: the quarter car with its road table (4 breakpoint events), and with the
     * signal of if, sat and step too (22 events up to t = 2; at t = 2.19 both runs stop at a
     * sliding mode) */
    char table_path[1400], switched_path[1400];
    snprintf(table_path, sizeof table_path, "%s/quarter_car_table.xml", work);
    snprintf(switched_path, sizeof switched_path, "%s/quarter_car_switched.xml", work);
    CHECK(write_text(switched_path, switched_model) == 0);
    char table_only[4096];
    CHECK(quarter_car_text(table_only, sizeof table_only, 0, NULL) > 0 &&
          write_text(table_path, table_only) == 0);
    const struct {
        const char *file, *t, *dt;
        int switched;
    } runs[] = {{th_path("tests/models/rlc.xml"), "2", "0.05", 0},
                {th_path("graphs/fig4.xml"), "30", "0.3", 0},
                {th_path("tests/models/algebraic_ladder.xml"), "5", "0.05", 0},
                {th_path("tests/models/derivative_chain.xml"), "5", "0.05", 0},
                {chain_path, "10", "0.1", 0},
                {table_path, "2", "0.02", 1},
                {switched_path, "2", "0.02", 1}};
    for (size_t i = 0; i < sizeof runs / sizeof runs[0]; i++) {
        char dir[1400], command[6000], a[1500], b[1500];
        snprintf(dir, sizeof dir, "%s/solver_%d", work, (int)i);
        snprintf(command, sizeof command, "'%s' export-c '%s' -o '%s' --name m --with-solver 2> '%s.err'",
                 bond, runs[i].file, dir, dir);
        CHECK_MSG(run_shellf("%s", command) == 0, "%s: bond export-c --with-solver failed", runs[i].file);
        snprintf(command, sizeof command,
                 "cd '%s' && " PEDANTIC "-ffp-contract=off m.c m_main.c -o m -lsundials_idas "
                 "-lsundials_nvecserial -lsundials_sunlinsoldense -lsundials_sunmatrixdense -lm "
                 "2> cc.err",
                 dir);
        if (run_shellf("%s", command) != 0) {
            snprintf(a, sizeof a, "%s/cc.err", dir);
            char *errors = read_whole_file(a, NULL);
            th_fail(__FILE__, __LINE__, "%s: m_main.c does not compile:\n%.2000s", runs[i].file,
                    errors ? errors : "");
            free(errors);
            continue;
        }
        snprintf(a, sizeof a, "%s/exported.csv", dir);
        snprintf(b, sizeof b, "%s/simulate.csv", dir);
        snprintf(command, sizeof command, "cd '%s' && ./m -t %s --dt %s -o exported.csv 2> run.err", dir,
                 runs[i].t, runs[i].dt);
        CHECK_MSG(run_shellf("%s", command) == 0, "%s: the exported solver failed", runs[i].file);
        snprintf(command, sizeof command, "'%s' simulate '%s' -t %s --dt %s -q -o '%s' 2> '%s.err'",
                 bond, runs[i].file, runs[i].t, runs[i].dt, b, b);
        CHECK_MSG(run_shellf("%s", command) == 0, "%s: bond simulate failed", runs[i].file);
        /* the switched models: bond simulate again with rtol and atol 1 + 1e-12 times larger */
        char nudged[2][1500];
        const char *nudged_paths[2] = {nudged[0], nudged[1]};
        int n_nudged = 0;
        for (int k = 0; k < 2 && runs[i].switched; k++, n_nudged++) {
            snprintf(nudged[k], sizeof nudged[k], "%s/nudged_%d.csv", dir, k);
            snprintf(command, sizeof command,
                     "'%s' simulate '%s' -t %s --dt %s %s -q -o '%s' 2> /dev/null", bond,
                     runs[i].file, runs[i].t, runs[i].dt,
                     k == 0 ? "--rtol 1.000000000001e-8" : "--atol 1.000000000001e-10",
                     nudged[k]);
            CHECK_MSG(run_shellf("%s", command) == 0, "%s: nudged bond simulate failed",
                      runs[i].file);
        }
        compare_csv(runs[i].file, a, b, nudged_paths, n_nudged, 1e-8, 1e-10, atof(runs[i].dt),
                    runs[i].switched);
    }
}

/* The command's exit statuses: 2 on bad usage, 1 on a model it cannot export (with the
 * file:line of the problem), 0 with the two files written. */
static void test_command(const char *work)
{
    const char *bond = getenv("BG_BOND");
    if (!bond || access(bond, X_OK) != 0) return; /* test_solver says so */
    char command[4000], path[1500];
    snprintf(command, sizeof command, "'%s' export-c '%s' > /dev/null 2>&1", bond,
             th_path("tests/models/rlc.xml"));
    CHECK_MSG(run_shellf("%s", command) == 2, "export-c without -o: not a usage error");
    snprintf(command, sizeof command, "'%s' export-c '%s' -o '%s/cmd' --name 1x > /dev/null 2>&1",
             bond, th_path("tests/models/rlc.xml"), work);
    CHECK_MSG(run_shellf("%s", command) == 1, "export-c --name 1x accepted");
    snprintf(command, sizeof command, "'%s' export-c '%s' -o '%s/cmd' 2> '%s/cmd.err'", bond,
             th_path("tests/models/conflict_two_se.xml"), work, work);
    CHECK_MSG(run_shellf("%s", command) == 1, "export-c of a causal conflict succeeded");
    snprintf(path, sizeof path, "%s/cmd.err", work);
    char *errors = read_whole_file(path, NULL);
    CHECK_MSG(errors && strstr(errors, "conflict_two_se.xml:") && strstr(errors, "error:"),
              "export-c of a conflict: %s", errors ? errors : "(nothing)");
    free(errors);
    snprintf(command, sizeof command, "'%s' export-c '%s' -o '%s/cmd'", bond,
             th_path("tests/models/msd.xml"), work);
    CHECK(run_shellf("%s", command) == 0);
    snprintf(path, sizeof path, "%s/cmd/msd.h", work);
    CHECK_MSG(access(path, R_OK) == 0, "no %s", path);
    snprintf(path, sizeof path, "%s/cmd/msd.c", work);
    CHECK_MSG(access(path, R_OK) == 0, "no %s", path);
}

void suite_export(void)
{
    CHECK(quarter_car_text(switched_model, sizeof switched_model, 1, NULL) > 0);
    if (run_shellf("cc --version > /dev/null 2>&1") != 0) {
        fprintf(stderr, "  note: [export] no C compiler (cc): the exported code is not tested\n");
        return;
    }
    char work[] = "/tmp/bg-export-XXXXXX";
    if (!mkdtemp(work)) {
        th_fail(__FILE__, __LINE__, "mkdtemp failed");
        return;
    }
    Tally tally = {0};
    test_dir("graphs", work, &tally);
    test_dir("tests/models", work, &tally);
    fprintf(stderr, "  note: [export] %d files, %d exported and compiled, %d skipped (no model), "
            "%d values compared, %d bit differences; folded tapes: worst %.2g relative\n",
            tally.files, tally.exported, tally.skipped, tally.values, tally.bit_mismatches,
            tally.worst_folded);
    CHECK_MSG(tally.exported >= 20, "only %d models exported", tally.exported);
    /* each model's 40 trials compare its equations and its row at least: 40 values or more */
    CHECK_MSG(tally.values >= N_TRIALS * tally.exported, "only %d values compared",
              tally.values);
    test_inputs(work, &tally);
    test_switched(work, &tally);
    test_names();
    test_solver(work);
    test_command(work);
    remove_dir(work);
}
