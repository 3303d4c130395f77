/* describe.c: the model an FMU holds, read back from bond export-c's C, and its
 * modelDescription.xml (FMI 2.0). Value references follow fmu_runtime.c's numbering (states,
 * derivatives, parameters, inputs, outputs, H, then a DAE's algebraic unknowns as local
 * variables), and ModelVariables lists the variables in that order, so a variable's index
 * there is its value reference + 1. */
#include "describe.h"

#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- A growing string ---- */
typedef struct {
    char *text;
    size_t length, capacity;
    int failed;
} Text;

static void text_add(Text *t, const char *fmt, ...)
{
    if (t->failed) return;
    for (;;) {
        va_list args;
        va_start(args, fmt);
        size_t room = t->capacity - t->length;
        int n = vsnprintf(t->text ? t->text + t->length : NULL, t->text ? room : 0, fmt, args);
        va_end(args);
        if (n < 0) {
            t->failed = 1;
            return;
        }
        if (t->text && (size_t)n < room) {
            t->length += (size_t)n;
            return;
        }
        size_t capacity = t->capacity ? t->capacity : 4096;
        while (capacity - t->length <= (size_t)n) capacity *= 2;
        char *grown = realloc(t->text, capacity);
        if (!grown) {
            t->failed = 1;
            return;
        }
        t->text = grown;
        t->capacity = capacity;
    }
}

/* text with XML's five characters escaped (attribute values) */
static void text_add_xml(Text *t, const char *s)
{
    for (; s && *s; s++) {
        switch (*s) {
        case '&': text_add(t, "&amp;"); break;
        case '<': text_add(t, "&lt;"); break;
        case '>': text_add(t, "&gt;"); break;
        case '"': text_add(t, "&quot;"); break;
        case '\'': text_add(t, "&apos;"); break;
        default: text_add(t, "%c", *s);
        }
    }
}

static char *text_take(Text *t)
{
    if (t->failed || !t->text) {
        free(t->text);
        return NULL;
    }
    return t->text;
}

/* ---- The model ---- */

static char *copy_string(const char *s)
{
    size_t n = strlen(s) + 1;
    char *copy = malloc(n);
    if (copy) memcpy(copy, s, n);
    return copy;
}

static void free_names(char **names, int n)
{
    for (int i = 0; names && i < n; i++) free(names[i]);
    free(names);
}

void fmu_model_clear(FmuModel *fmu)
{
    if (!fmu) return;
    const BgExport *e = fmu->exported;
    free(fmu->name);
    if (!fmu->exported) { /* nothing else was made */
        memset(fmu, 0, sizeof *fmu);
        return;
    }
    free_names(fmu->state_units, e->n_unknowns);
    free_names(fmu->param_units, e->n_params);
    free_names(fmu->output_units, e->n_outputs);
    free(fmu->param_values);
    memset(fmu, 0, sizeof *fmu);
}

/* Per name: its unit in the graph, or NULL. */
static char **units_of(const BgGraph *graph, char **names, int n)
{
    char **units = calloc((size_t)n + 1, sizeof *units);
    for (int i = 0; units && i < n; i++) {
        char unit[256];
        if (bg_graph_unit(graph, names[i], unit, sizeof unit) > 0 &&
            !(units[i] = copy_string(unit))) {
            free_names(units, n);
            return NULL;
        }
    }
    return units;
}

int fmu_model_read(FmuModel *fmu, const BgExport *exported, const BgGraph *graph,
                   const BgModel *model, char *why, size_t why_size)
{
    const BgExport *e = exported;
    memset(fmu, 0, sizeof *fmu);
    fmu->exported = exported;
    if (!(fmu->name = copy_string(exported->name))) goto nomem;
    fmu->state_units = units_of(graph, e->unknown_names, e->n_unknowns);
    fmu->output_units = units_of(graph, e->output_names, e->n_outputs);
    fmu->param_units = units_of(graph, e->param_names, e->n_params);
    fmu->param_values = calloc((size_t)e->n_params + 1, sizeof(double));
    if (!fmu->state_units || !fmu->output_units || !fmu->param_units || !fmu->param_values)
        goto nomem;
    for (int p = 0; p < e->n_params; p++) {
        if (bg_model_param(model, e->param_names[p], &fmu->param_values[p]) < 0) {
            snprintf(why, why_size, "parameter '%s' is not the model's", e->param_names[p]);
            return -1;
        }
    }
    return 0;
nomem:
    snprintf(why, why_size, "out of memory");
    return -1;
}

/* ---- modelDescription.xml ---- */

/* 1 if every name is an FMI "structured" name: identifiers joined by dots. */
static int structured_name(const char *name)
{
    int at_start = 1;
    for (const char *c = name; *c; c++) {
        int letter = (*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') || *c == '_';
        int digit = *c >= '0' && *c <= '9';
        if (*c == '.') {
            if (at_start) return 0;
            at_start = 1;
        } else if (letter || (digit && !at_start)) {
            at_start = 0;
        } else {
            return 0;
        }
    }
    return !at_start;
}

static int all_structured(const FmuModel *fmu)
{
    const BgExport *e = fmu->exported;
    char **lists[] = {e->unknown_names, e->param_names, e->input_names, e->output_names};
    int counts[] = {e->n_unknowns, e->n_params, e->n_inputs, e->n_outputs};
    for (int l = 0; l < 4; l++)
        for (int i = 0; i < counts[l]; i++)
            if (!structured_name(lists[l][i])) return 0;
    return 1;
}

static uint64_t fnv1a(uint64_t hash, const char *text)
{
    for (const unsigned char *c = (const unsigned char *)text; *c; c++) {
        hash ^= *c;
        hash *= UINT64_C(0x100000001b3);
    }
    return hash;
}

/* One Unit element per distinct unit. */
static void add_units(Text *t, const FmuModel *fmu)
{
    const BgExport *e = fmu->exported;
    char **lists[] = {fmu->state_units, fmu->param_units, fmu->output_units};
    int counts[] = {e->n_unknowns, e->n_params, e->n_outputs};
    int any = 0;
    for (int l = 0; l < 3; l++) {
        for (int i = 0; i < counts[l]; i++) {
            const char *unit = lists[l][i];
            if (!unit) continue;
            int seen = 0;
            for (int m = 0; m <= l && !seen; m++)
                for (int j = 0; j < (m == l ? i : counts[m]) && !seen; j++)
                    seen = lists[m][j] && strcmp(lists[m][j], unit) == 0;
            if (seen) continue;
            if (!any) text_add(t, "  <UnitDefinitions>\n");
            any = 1;
            text_add(t, "    <Unit name=\"");
            text_add_xml(t, unit);
            text_add(t, "\"/>\n");
        }
    }
    int j_seen = 0; /* H's unit */
    for (int l = 0; l < 3 && !j_seen; l++)
        for (int i = 0; i < counts[l] && !j_seen; i++)
            j_seen = lists[l][i] && !strcmp(lists[l][i], "J");
    if (!j_seen) {
        if (!any) text_add(t, "  <UnitDefinitions>\n");
        any = 1;
        text_add(t, "    <Unit name=\"J\"/>\n");
    }
    if (any) text_add(t, "  </UnitDefinitions>\n");
}

static void add_variable(Text *t, const char *name, int vr, const char *causality,
                         const char *variability, const char *initial, const char *description)
{
    text_add(t, "    <ScalarVariable name=\"");
    text_add_xml(t, name);
    text_add(t, "\" valueReference=\"%d\" causality=\"%s\" variability=\"%s\"", vr, causality,
             variability);
    if (initial) text_add(t, " initial=\"%s\"", initial);
    if (description) {
        text_add(t, " description=\"");
        text_add_xml(t, description);
        text_add(t, "\"");
    }
    text_add(t, ">\n");
}

static void add_real(Text *t, const char *unit, const char *start, int derivative)
{
    text_add(t, "      <Real");
    if (unit) {
        text_add(t, " unit=\"");
        text_add_xml(t, unit);
        text_add(t, "\"");
    }
    if (derivative > 0) text_add(t, " derivative=\"%d\"", derivative);
    if (start) text_add(t, " start=\"%s\"", start);
    text_add(t, "/>\n    </ScalarVariable>\n");
}

/* ---- ModelStructure's dependencies ----
 *
 * A derivative or an output depends on the states and inputs that its function reads, directly
 * or through what it reads: the derivatives (an output that reads y'), and in a DAE the
 * unknowns that Newton's method solves for, z = (x_d', x_a), each from its own equation
 * (export.c puts every diagonal in the pattern, so the identity pairs equations with unknowns):
 * z_e depends on what equation e reads and on every z_c it reads. On the union pattern of dF/dy
 * and dF/dy' this may list a dependence too many, never one too few. */

/* The rows of a compressed-column pattern: row r's columns are column[start[r] ..
 * start[r + 1]). */
typedef struct {
    int *start, *column;
} Rows;

static int transpose(const BgPattern *pattern, Rows *rows)
{
    rows->start = calloc((size_t)pattern->n_rows + 2, sizeof(int));
    rows->column = malloc(((size_t)pattern->nnz + 1) * sizeof(int));
    if (!rows->start || !rows->column) return -1;
    for (int k = 0; k < pattern->nnz; k++) rows->start[pattern->rows[k] + 2]++;
    for (int r = 0; r < pattern->n_rows; r++) rows->start[r + 2] += rows->start[r + 1];
    for (int c = 0; c < pattern->n_cols; c++)
        for (int k = pattern->colptr[c]; k < pattern->colptr[c + 1]; k++)
            rows->column[rows->start[pattern->rows[k] + 1]++] = c;
    return 0;
}

static void rows_free(Rows *rows)
{
    free(rows->start);
    free(rows->column);
}

/* The knowns: id c < NX is state c, NX + k input k. Per unknown (the NX derivatives, then the
 * outputs and H), a sorted list of ids ending in -1, or NULL when not worked out (a DAE too
 * large for the closure: no dependencies attribute, which FMI reads as on everything). */
typedef struct {
    int n_known;
    int **list;
    /* while collecting */
    int *mark, stamp, *ids, n_ids;
} Dependencies;

static void take_id(Dependencies *d, int id)
{
    if (d->mark[id] == d->stamp) return;
    d->mark[id] = d->stamp;
    d->ids[d->n_ids++] = id;
}

static int compare_ints(const void *a, const void *b)
{
    int p = *(const int *)a, q = *(const int *)b;
    return (p > q) - (p < q);
}

static int *finish_list(Dependencies *d)
{
    qsort(d->ids, (size_t)d->n_ids, sizeof(int), compare_ints);
    int *list = malloc(((size_t)d->n_ids + 1) * sizeof(int));
    if (list) {
        memcpy(list, d->ids, (size_t)d->n_ids * sizeof(int));
        list[d->n_ids] = -1;
    }
    d->n_ids = 0;
    d->stamp++;
    return list;
}

/* z_e's knowns as bitsets of words each (a DAE), by closure. NULL when too large or out of
 * memory. */
static uint64_t *dae_closure(const FmuModel *fmu, const Rows *jac, const Rows *ujac, int words)
{
    const BgExport *e = fmu->exported;
    const int nx = e->n_states, nu = e->n_unknowns;
    if ((double)nu * words > (double)(1 << 22)) return NULL; /* 32 MiB */
    uint64_t *z = calloc((size_t)nu * words + 1, sizeof *z);
    if (!z) return NULL;
#define SET(eq, id) (z[(size_t)(eq)*words + (id) / 64] |= UINT64_C(1) << ((id) % 64))
    for (int eq = 0; eq < nu; eq++) {
        for (int k = jac->start[eq]; k < jac->start[eq + 1]; k++)
            if (jac->column[k] < nx) SET(eq, jac->column[k]);
        for (int k = ujac->start[eq]; k < ujac->start[eq + 1]; k++) SET(eq, nx + ujac->column[k]);
    }
#undef SET
    for (int changed = 1; changed;) {
        changed = 0;
        for (int eq = 0; eq < nu; eq++)
            for (int k = jac->start[eq]; k < jac->start[eq + 1]; k++) {
                int c = jac->column[k];
                if (c == eq) continue;
                for (int w = 0; w < words; w++) {
                    uint64_t grown = z[(size_t)eq * words + w] | z[(size_t)c * words + w];
                    changed |= grown != z[(size_t)eq * words + w];
                    z[(size_t)eq * words + w] = grown;
                }
            }
    }
    return z;
}

static void take_bits(Dependencies *d, const uint64_t *bits, int words)
{
    for (int w = 0; w < words; w++)
        for (uint64_t b = bits[w]; b; b &= b - 1) take_id(d, w * 64 + __builtin_ctzll(b));
}

static void dependencies_free(Dependencies *d, int n)
{
    for (int i = 0; d->list && i < n; i++) free(d->list[i]);
    free(d->list);
    free(d->mark);
    free(d->ids);
}

/* 0, or -1 when out of memory. */
static int find_dependencies(const FmuModel *fmu, Dependencies *d)
{
    const BgExport *e = fmu->exported;
    const int nx = e->n_states, nu = e->n_unknowns, ni = e->n_inputs, no = e->n_outputs;
    const int n_known = nx + ni, words = n_known / 64 + 1;
    memset(d, 0, sizeof *d);
    d->n_known = n_known;
    d->list = calloc((size_t)nx + no + 2, sizeof *d->list);
    d->mark = malloc(((size_t)n_known + 1) * sizeof(int));
    d->ids = malloc(((size_t)n_known + 1) * sizeof(int));
    Rows jac = {0}, ujac = {0}, ojac = {0};
    uint64_t *z = NULL;
    int status = -1;
    if (!d->list || !d->mark || !d->ids || transpose(&e->jacobian, &jac) < 0 ||
        transpose(&e->input_jacobian, &ujac) < 0 || transpose(&e->output_jacobian, &ojac) < 0)
        goto done;
    for (int i = 0; i < n_known; i++) d->mark[i] = -1;
    if (!e->explicit_ode && !(z = dae_closure(fmu, &jac, &ujac, words))) {
        status = 0; /* not worked out: every list NULL */
        goto done;
    }
    /* the derivatives */
    for (int r = 0; r < nx; r++) {
        if (z) {
            take_bits(d, z + (size_t)r * words, words);
        } else {
            for (int k = jac.start[r]; k < jac.start[r + 1]; k++) take_id(d, jac.column[k]);
            for (int k = ujac.start[r]; k < ujac.start[r + 1]; k++) take_id(d, nx + ujac.column[k]);
        }
        if (!(d->list[r] = finish_list(d))) goto done;
    }
    /* the outputs and H: their columns y, then y', then u */
    for (int o = 0; o <= no; o++) {
        for (int k = ojac.start[o]; k < ojac.start[o + 1]; k++) {
            int c = ojac.column[k];
            if (c < nx) {
                take_id(d, c);
            } else if (c < nu) { /* an algebraic unknown */
                take_bits(d, z + (size_t)c * words, words);
            } else if (c < 2 * nu) { /* a derivative; an algebraic one is held at 0 */
                int i = c - nu;
                if (i >= nx) continue;
                for (const int *id = d->list[i]; *id >= 0; id++) take_id(d, *id);
            } else {
                take_id(d, nx + c - 2 * nu);
            }
        }
        if (!(d->list[nx + o] = finish_list(d))) goto done;
    }
    status = 0;
done:
    rows_free(&jac);
    rows_free(&ujac);
    rows_free(&ojac);
    free(z);
    return status;
}

/* ' dependencies="i j ..."' of unknown i (ModelVariables indices), or nothing when unknown. */
static void add_dependencies(Text *t, const Dependencies *d, int i, int nx, int vr_input0)
{
    if (!d->list[i]) return;
    text_add(t, " dependencies=\"");
    for (const int *id = d->list[i]; *id >= 0; id++)
        text_add(t, "%s%d", id == d->list[i] ? "" : " ",
                 *id < nx ? *id + 1 : vr_input0 + (*id - nx) + 1);
    text_add(t, "\"");
}

char *fmu_model_description(FmuModel *fmu, const char *model_source, const char *tool)
{
    const BgExport *e = fmu->exported;
    const int nx = e->n_states, np = e->n_params, ni = e->n_inputs, no = e->n_outputs;
    const int vr_der0 = nx, vr_param0 = 2 * nx, vr_input0 = vr_param0 + np;
    const int vr_output0 = vr_input0 + ni, vr_h = vr_output0 + no, vr_alg0 = vr_h + 1;
    Text body = {0};
    char buf[512];

    add_units(&body, fmu);
    text_add(&body, "  <LogCategories>\n"
                    "    <Category name=\"logStatusError\" description=\"errors (always on)\"/>\n"
                    "    <Category name=\"logAll\" description=\"warnings and information, "
                    "with loggingOn\"/>\n"
                    "  </LogCategories>\n");
    text_add(&body, "  <DefaultExperiment startTime=\"0\" tolerance=\"1e-08\"/>\n");
    text_add(&body, "  <ModelVariables>\n");
    for (int i = 0; i < nx; i++) {
        text_add(&body, "    <!-- %d -->\n", i + 1);
        add_variable(&body, e->unknown_names[i], i, "local", "continuous", "calculated",
                     "a state (its initial value from the parameters)");
        add_real(&body, fmu->state_units[i], NULL, 0);
    }
    for (int i = 0; i < nx; i++) {
        snprintf(buf, sizeof buf, "der(%s)", e->unknown_names[i]);
        text_add(&body, "    <!-- %d -->\n", vr_der0 + i + 1);
        add_variable(&body, buf, vr_der0 + i, "local", "continuous", "calculated", NULL);
        add_real(&body, NULL, NULL, i + 1);
    }
    for (int p = 0; p < np; p++) {
        /* the fewest digits that read back to the same double */
        for (int digits = 1; digits <= 17; digits++) {
            snprintf(buf, sizeof buf, "%.*g", digits, fmu->param_values[p]);
            if (strtod(buf, NULL) == fmu->param_values[p]) break;
        }
        text_add(&body, "    <!-- %d -->\n", vr_param0 + p + 1);
        /* a derived parameter is computed from the others: not set, no start */
        int derived = e->param_derived[p];
        add_variable(&body, e->param_names[p], vr_param0 + p,
                     derived ? "calculatedParameter" : "parameter", "fixed",
                     derived ? "calculated" : "exact",
                     derived ? "derived from the other parameters" : NULL);
        add_real(&body, fmu->param_units[p], derived ? NULL : buf, 0);
    }
    for (int k = 0; k < ni; k++) {
        snprintf(buf, sizeof buf, "added to the value of source %s", e->input_names[k]);
        text_add(&body, "    <!-- %d -->\n", vr_input0 + k + 1);
        add_variable(&body, e->input_names[k], vr_input0 + k, "input", "continuous", NULL, buf);
        add_real(&body, NULL, "0", 0);
    }
    for (int k = 0; k < no; k++) {
        text_add(&body, "    <!-- %d -->\n", vr_output0 + k + 1);
        add_variable(&body, e->output_names[k], vr_output0 + k, "output", "continuous",
                     "calculated", NULL);
        add_real(&body, fmu->output_units[k], NULL, 0);
    }
    text_add(&body, "    <!-- %d -->\n", vr_h + 1);
    add_variable(&body, "H", vr_h, "output", "continuous", "calculated", "the energy stored");
    add_real(&body, "J", NULL, 0);
    for (int a = 0; a < e->n_unknowns - nx; a++) {
        text_add(&body, "    <!-- %d -->\n", vr_alg0 + a + 1);
        add_variable(&body, e->unknown_names[nx + a], vr_alg0 + a, "local", "continuous",
                     "calculated", "an algebraic unknown of the DAE (solved for)");
        add_real(&body, fmu->state_units[nx + a], NULL, 0);
    }
    Dependencies deps;
    if (find_dependencies(fmu, &deps) < 0) {
        dependencies_free(&deps, nx + no + 1);
        free(text_take(&body));
        return NULL;
    }
    text_add(&body, "  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for (int k = 0; k <= no; k++) {
        text_add(&body, "      <Unknown index=\"%d\"", vr_output0 + k + 1);
        add_dependencies(&body, &deps, nx + k, nx, vr_input0);
        text_add(&body, "/>\n");
    }
    text_add(&body, "    </Outputs>\n    <Derivatives>\n");
    for (int r = 0; r < nx; r++) {
        text_add(&body, "      <Unknown index=\"%d\"", vr_der0 + r + 1);
        add_dependencies(&body, &deps, r, nx, vr_input0);
        text_add(&body, "/>\n");
    }
    dependencies_free(&deps, nx + no + 1);
    text_add(&body, "    </Derivatives>\n    <InitialUnknowns>\n");
    /* the states and derivatives (calculated), the derived parameters, the outputs and H, in
     * index order; on everything that may be set (no dependencies attribute) */
    for (int i = 0; i < 2 * nx; i++) text_add(&body, "      <Unknown index=\"%d\"/>\n", i + 1);
    for (int p = 0; p < np; p++)
        if (e->param_derived[p])
            text_add(&body, "      <Unknown index=\"%d\"/>\n", vr_param0 + p + 1);
    for (int k = 0; k <= no; k++)
        text_add(&body, "      <Unknown index=\"%d\"/>\n", vr_output0 + k + 1);
    text_add(&body, "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    char *body_text = text_take(&body);
    if (!body_text) return NULL;

    /* the GUID: what follows it, the capabilities and MODEL.c */
    uint64_t a = fnv1a(UINT64_C(0xcbf29ce484222325), body_text);
    a = fnv1a(a, model_source);
    a = fnv1a(a, fmu->name);
    uint64_t b = fnv1a(UINT64_C(0x84222325cbf29ce4), model_source);
    b = fnv1a(b, body_text);
    snprintf(fmu->guid, sizeof fmu->guid, "{%08x-%04x-%04x-%04x-%012llx}", (unsigned)(a >> 32),
             (unsigned)(a >> 16) & 0xffffu, (unsigned)a & 0xffffu, (unsigned)(b >> 48),
             (unsigned long long)(b & UINT64_C(0xffffffffffff)));

    Text t = {0};
    const char *M = fmu->name;
    text_add(&t, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    text_add(&t, "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"");
    text_add_xml(&t, M);
    text_add(&t,
             "\" guid=\"%s\"\n  description=\"a bond-graph model exported by libbond\"\n"
             "  generationTool=\"",
             fmu->guid);
    text_add_xml(&t, tool);
    text_add(&t, "\" variableNamingConvention=\"%s\" numberOfEventIndicators=\"%d\">\n",
             all_structured(fmu) ? "structured" : "flat", e->n_modes);
    /* with switched laws, fmi2CompletedIntegratorStep tells of a switch crossed */
    text_add(&t,
             "  <ModelExchange modelIdentifier=\"%s\" completedIntegratorStepNotNeeded=\"%s\"\n"
             "    canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUstate=\"false\"\n"
             "    canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"true\">\n"
             "    <SourceFiles>\n      <File name=\"fmu_runtime.c\"/>\n      <File "
             "name=\"%s.c\"/>\n    </SourceFiles>\n  </ModelExchange>\n",
             M, e->n_modes > 0 ? "false" : "true", M);
    text_add(
        &t,
        "  <CoSimulation modelIdentifier=\"%s\" canHandleVariableCommunicationStepSize=\"true\"\n"
        "    canInterpolateInputs=\"false\" maxOutputDerivativeOrder=\"0\"\n"
        "    canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUstate=\"false\"\n"
        "    canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"true\">\n"
        "    <SourceFiles>\n      <File name=\"fmu_runtime.c\"/>\n      <File "
        "name=\"%s.c\"/>\n    </SourceFiles>\n  </CoSimulation>\n",
        M, M);
    text_add(&t, "%s", body_text);
    free(body_text);
    return text_take(&t);
}

char *fmu_model_header(const FmuModel *fmu)
{
    Text t = {0};
    text_add(&t,
             "/* fmu_model.h: the model fmu_runtime.c is compiled with (written by bond "
             "export-fmu). */\n#ifndef FMU_MODEL_H\n#define FMU_MODEL_H\n\n"
             "#define FMU_MODEL %s\n#define FMU_GUID \"%s\"\n\n#include \"%s.h\"\n\n#endif\n",
             fmu->name, fmu->guid, fmu->name);
    return text_take(&t);
}
