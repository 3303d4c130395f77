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

/* ---- Reading export-c's C ---- */

static char *copy_string(const char *s)
{
    size_t n = strlen(s) + 1;
    char *copy = malloc(n);
    if (copy) memcpy(copy, s, n);
    return copy;
}

/* The value of "#define MODEL_KEY N" in header; -1 if absent. */
static int read_define(const char *header, const char *model, const char *key)
{
    char pattern[256];
    snprintf(pattern, sizeof pattern, "#define %s_%s ", model, key);
    const char *at = strstr(header, pattern);
    return at ? atoi(at + strlen(pattern)) : -1;
}

/* The start of table MODEL_KEY's initializer (after its '{'), or NULL. */
static const char *find_table(const char *source, const char *model, const char *key)
{
    char pattern[256];
    snprintf(pattern, sizeof pattern, " %s_%s[", model, key);
    const char *at = strstr(source, pattern);
    if (!at) return NULL;
    at = strstr(at, "= {");
    return at ? at + 3 : NULL;
}

/* n string literals of table MODEL_KEY (as export.c's append_string writes them). */
static char **read_names(const char *source, const char *model, const char *key, int n)
{
    const char *c = find_table(source, model, key);
    char **names = calloc((size_t)n + 1, sizeof *names);
    if (!c || !names) {
        free(names);
        return NULL;
    }
    for (int i = 0; i < n; i++) {
        c = strchr(c, '"');
        if (!c) goto bad;
        c++;
        size_t length = 0;
        char *name = malloc(strlen(c) + 1);
        if (!name) goto bad;
        names[i] = name;
        for (; *c && *c != '"'; c++) {
            if (*c == '\\' && c[1] >= '0' && c[1] <= '7') {
                name[length++] = (char)strtol((char[]){c[1], c[2], c[3], 0}, NULL, 8);
                c += 3;
            } else if (*c == '\\' && c[1]) {
                name[length++] = *++c;
            } else {
                name[length++] = *c;
            }
        }
        name[length] = '\0';
        if (*c != '"') goto bad;
        c++;
    }
    return names;
bad:
    for (int i = 0; i < n; i++) free(names[i]);
    free(names);
    return NULL;
}

/* n integers of table MODEL_KEY. */
static int *read_ints(const char *source, const char *model, const char *key, int n)
{
    const char *c = find_table(source, model, key);
    int *values = calloc((size_t)n + 1, sizeof *values);
    if (!c || !values) {
        free(values);
        return NULL;
    }
    for (int i = 0; i < n; i++) {
        char *end;
        long v = strtol(c, &end, 10);
        if (end == c) {
            free(values);
            return NULL;
        }
        values[i] = (int)v;
        c = end;
        while (*c == ',' || *c == ' ' || *c == '\n') c++;
    }
    return values;
}

static void free_names(char **names, int n)
{
    for (int i = 0; names && i < n; i++) free(names[i]);
    free(names);
}

void fmu_model_clear(FmuModel *fmu)
{
    if (!fmu) return;
    free(fmu->name);
    free_names(fmu->state_names, fmu->n_unknowns);
    free_names(fmu->param_names, fmu->n_params);
    free_names(fmu->input_names, fmu->n_inputs);
    free_names(fmu->output_names, fmu->n_outputs);
    free_names(fmu->state_units, fmu->n_unknowns);
    free_names(fmu->param_units, fmu->n_params);
    free_names(fmu->output_units, fmu->n_outputs);
    free(fmu->param_values);
    free(fmu->jac_colptr);
    free(fmu->jac_rows);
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
    memset(fmu, 0, sizeof *fmu);
    const char *M = exported->name, *h = exported->header, *c = exported->source;
    if (!(fmu->name = copy_string(M))) goto nomem;
    fmu->explicit_ode = read_define(h, M, "EXPLICIT");
    fmu->n_states = read_define(h, M, "N_STATES");
    fmu->n_params = read_define(h, M, "N_PARAMS");
    fmu->n_inputs = read_define(h, M, "N_INPUTS");
    fmu->n_outputs = read_define(h, M, "N_OUTPUTS");
    fmu->jac_nnz = read_define(h, M, "JAC_NNZ");
    int n_unknowns = read_define(h, M, "N_UNKNOWNS");
    int n_modes = read_define(h, M, "N_MODES"); /* the switched laws' switch functions */
    fmu->n_modes = n_modes > 0 ? n_modes : 0;
    if (fmu->explicit_ode < 0 || fmu->n_states < 0 || fmu->n_params < 0 || fmu->n_inputs < 0 ||
        fmu->n_outputs < 0 || fmu->jac_nnz < 0 || n_unknowns < 0) {
        snprintf(why, why_size, "export-c's %s.h lacks a count this exporter reads", M);
        fmu->n_states = fmu->n_params = fmu->n_inputs = fmu->n_outputs = 0;
        return -1;
    }
    if (fmu->explicit_ode ? n_unknowns != fmu->n_states : n_unknowns < fmu->n_states) {
        snprintf(why, why_size, "export-c's %s.h counts %d unknowns for %d states", M,
                 n_unknowns, fmu->n_states);
        fmu->n_states = fmu->n_params = fmu->n_inputs = fmu->n_outputs = 0;
        return -1;
    }
    /* a DAE: the Jacobian's pattern is of F in all the unknowns, and the names go on past the
     * states to the algebraic unknowns */
    fmu->n_unknowns = n_unknowns;
    fmu->state_names = read_names(c, M, "state_names", n_unknowns);
    fmu->param_names = read_names(c, M, "param_names", fmu->n_params);
    fmu->input_names = read_names(c, M, "input_names", fmu->n_inputs);
    fmu->output_names = read_names(c, M, "output_names", fmu->n_outputs);
    fmu->jac_colptr = read_ints(c, M, "jac_colptr", n_unknowns + 1);
    fmu->jac_rows = read_ints(c, M, "jac_rows", fmu->jac_nnz);
    if (!fmu->state_names || !fmu->param_names || !fmu->input_names || !fmu->output_names ||
        !fmu->jac_colptr || !fmu->jac_rows) {
        snprintf(why, why_size, "cannot read the tables of export-c's %s.c", M);
        return -1;
    }
    fmu->state_units = units_of(graph, fmu->state_names, n_unknowns);
    fmu->output_units = units_of(graph, fmu->output_names, fmu->n_outputs);
    fmu->param_units = units_of(graph, fmu->param_names, fmu->n_params);
    fmu->param_values = calloc((size_t)fmu->n_params + 1, sizeof(double));
    if (!fmu->state_units || !fmu->output_units || !fmu->param_units || !fmu->param_values)
        goto nomem;
    for (int p = 0; p < fmu->n_params; p++) {
        if (bg_model_param(model, fmu->param_names[p], &fmu->param_values[p]) < 0) {
            snprintf(why, why_size, "parameter '%s' of %s.c is not the model's", fmu->param_names[p],
                     M);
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
    char **lists[] = {fmu->state_names, fmu->param_names, fmu->input_names, fmu->output_names};
    int counts[] = {fmu->n_unknowns, fmu->n_params, fmu->n_inputs, fmu->n_outputs};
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
    char **lists[] = {fmu->state_units, fmu->param_units, fmu->output_units};
    int counts[] = {fmu->n_unknowns, fmu->n_params, fmu->n_outputs};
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
        for (int i = 0; i < counts[l] && !j_seen; i++) j_seen = lists[l][i] && !strcmp(lists[l][i], "J");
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

char *fmu_model_description(FmuModel *fmu, const char *model_source, const char *tool)
{
    const int nx = fmu->n_states, np = fmu->n_params, ni = fmu->n_inputs, no = fmu->n_outputs;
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
        add_variable(&body, fmu->state_names[i], i, "local", "continuous", "calculated",
                     "a state (its initial value from the parameters)");
        add_real(&body, fmu->state_units[i], NULL, 0);
    }
    for (int i = 0; i < nx; i++) {
        snprintf(buf, sizeof buf, "der(%s)", fmu->state_names[i]);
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
        add_variable(&body, fmu->param_names[p], vr_param0 + p, "parameter", "fixed", "exact",
                     NULL);
        add_real(&body, fmu->param_units[p], buf, 0);
    }
    for (int k = 0; k < ni; k++) {
        snprintf(buf, sizeof buf, "added to the value of source %s", fmu->input_names[k]);
        text_add(&body, "    <!-- %d -->\n", vr_input0 + k + 1);
        add_variable(&body, fmu->input_names[k], vr_input0 + k, "input", "continuous", NULL, buf);
        add_real(&body, NULL, "0", 0);
    }
    for (int k = 0; k < no; k++) {
        text_add(&body, "    <!-- %d -->\n", vr_output0 + k + 1);
        add_variable(&body, fmu->output_names[k], vr_output0 + k, "output", "continuous",
                     "calculated", NULL);
        add_real(&body, fmu->output_units[k], NULL, 0);
    }
    text_add(&body, "    <!-- %d -->\n", vr_h + 1);
    add_variable(&body, "H", vr_h, "output", "continuous", "calculated", "the energy stored");
    add_real(&body, "J", NULL, 0);
    for (int a = 0; a < fmu->n_unknowns - nx; a++) {
        text_add(&body, "    <!-- %d -->\n", vr_alg0 + a + 1);
        add_variable(&body, fmu->state_names[nx + a], vr_alg0 + a, "local", "continuous",
                     "calculated", "an algebraic unknown of the DAE (solved for)");
        add_real(&body, fmu->state_units[nx + a], NULL, 0);
    }
    text_add(&body, "  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for (int k = 0; k <= no; k++) text_add(&body, "      <Unknown index=\"%d\"/>\n", vr_output0 + k + 1);
    text_add(&body, "    </Outputs>\n    <Derivatives>\n");
    /* derivative r depends on the states of row r of the Jacobian's pattern, and on every input
     * (export-c gives no pattern of the rates in the inputs) */
    for (int r = 0; r < nx && !fmu->explicit_ode; r++) {
        /* a DAE's derivatives come out of its algebraic equations: no dependencies attribute,
         * which FMI 2.0 reads as depending on every state and input */
        text_add(&body, "      <Unknown index=\"%d\"/>\n", vr_der0 + r + 1);
    }
    for (int r = 0; r < nx && fmu->explicit_ode; r++) {
        text_add(&body, "      <Unknown index=\"%d\" dependencies=\"", vr_der0 + r + 1);
        const char *sep = "";
        for (int col = 0; col < nx; col++) {
            for (int k = fmu->jac_colptr[col]; k < fmu->jac_colptr[col + 1]; k++) {
                if (fmu->jac_rows[k] != r) continue;
                text_add(&body, "%s%d", sep, col + 1);
                sep = " ";
            }
        }
        for (int k = 0; k < ni; k++) {
            text_add(&body, "%s%d", sep, vr_input0 + k + 1);
            sep = " ";
        }
        text_add(&body, "\"/>\n");
    }
    text_add(&body, "    </Derivatives>\n    <InitialUnknowns>\n");
    /* the states and derivatives (calculated), the outputs and H; on every parameter */
    for (int i = 0; i < 2 * nx; i++) text_add(&body, "      <Unknown index=\"%d\"/>\n", i + 1);
    for (int k = 0; k <= no; k++) text_add(&body, "      <Unknown index=\"%d\"/>\n", vr_output0 + k + 1);
    text_add(&body, "    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    char *body_text = text_take(&body);
    if (!body_text) return NULL;

    /* the GUID: what follows it, the capabilities and MODEL.c */
    uint64_t a = fnv1a(UINT64_C(0xcbf29ce484222325), body_text);
    a = fnv1a(a, model_source);
    a = fnv1a(a, fmu->name);
    uint64_t b = fnv1a(UINT64_C(0x84222325cbf29ce4), model_source);
    b = fnv1a(b, body_text);
    snprintf(fmu->guid, sizeof fmu->guid, "{%08x-%04x-%04x-%04x-%012llx}",
             (unsigned)(a >> 32), (unsigned)(a >> 16) & 0xffffu, (unsigned)a & 0xffffu,
             (unsigned)(b >> 48), (unsigned long long)(b & UINT64_C(0xffffffffffff)));

    Text t = {0};
    const char *M = fmu->name;
    text_add(&t, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    text_add(&t, "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"");
    text_add_xml(&t, M);
    text_add(&t, "\" guid=\"%s\"\n  description=\"a bond-graph model exported by libbond\"\n"
                 "  generationTool=\"",
             fmu->guid);
    text_add_xml(&t, tool);
    text_add(&t, "\" variableNamingConvention=\"%s\" numberOfEventIndicators=\"%d\">\n",
             all_structured(fmu) ? "structured" : "flat", fmu->n_modes);
    /* with switched laws, fmi2CompletedIntegratorStep tells of a switch crossed */
    text_add(&t, "  <ModelExchange modelIdentifier=\"%s\" completedIntegratorStepNotNeeded=\"%s\"\n"
                 "    canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUstate=\"false\"\n"
                 "    canSerializeFMUstate=\"false\" providesDirectionalDerivative=\"true\">\n"
                 "    <SourceFiles>\n      <File name=\"fmu_runtime.c\"/>\n      <File "
                 "name=\"%s.c\"/>\n    </SourceFiles>\n  </ModelExchange>\n",
             M, fmu->n_modes > 0 ? "false" : "true", M);
    text_add(&t, "  <CoSimulation modelIdentifier=\"%s\" canHandleVariableCommunicationStepSize=\"true\"\n"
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
