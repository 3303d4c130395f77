/* bond export-fmu, checked by a small FMI 2.0 importer of our own: each model is exported,
 * unzipped (libzip), its modelDescription.xml checked against the rules of the standard that
 * need no XSD (libxml2), its binary loaded with dlopen and run through the standard's call
 * sequences, Model Exchange with a fixed-step RK4 and Co-Simulation with fmi2DoStep, against
 * bond simulate at tight tolerances; a quarter car with switched laws through its event
 * indicators (ME, events located by bisection) and fmi2DoStep's events (CS). Two instances run at once, interleaved, with different
 * parameters; a wrong GUID and a missing resource directory are refused through the logger;
 * nothing reaches stdout or stderr from inside the FMU.
 *
 * Exporting needs a C compiler and SUNDIALS's static libraries: without them the suite says so
 * and skips. Runs the binary named by BG_BOND (the Makefile sets it) in a fresh /tmp directory. */
#include <dlfcn.h>
#include <fcntl.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <libxml/parser.h>
#include <libxml/tree.h>
#include <zip.h>

#define FMI2_IMPORTING
#include "../fmu/fmi2.h"
#include "harness.h"
#include "support.h"

static const char *bond_path;
static char work_dir[256];



/* ---- bond simulate's CSV ---- */
typedef struct {
    int n_cols, n_rows;
    char names[64][96];
    double *values; /* row-major */
} Csv;

static int csv_read(const char *path, Csv *csv)
{
    memset(csv, 0, sizeof *csv);
    char *text = read_whole_file(path, NULL);
    if (!text) return -1;
    char *line = strtok(text, "\n");
    for (char *name = line; name && csv->n_cols < 64;) {
        char *comma = strchr(name, ',');
        if (comma) *comma = '\0';
        snprintf(csv->names[csv->n_cols++], sizeof csv->names[0], "%s", name);
        name = comma ? comma + 1 : NULL;
    }
    size_t capacity = 1024;
    csv->values = malloc(capacity * sizeof(double));
    size_t n = 0;
    while ((line = strtok(NULL, "\n")) != NULL) {
        char *c = line;
        for (int k = 0; k < csv->n_cols; k++) {
            if (n == capacity) csv->values = realloc(csv->values, (capacity *= 2) * sizeof(double));
            csv->values[n++] = strtod(c, &c);
            if (*c == ',') c++;
        }
        csv->n_rows++;
    }
    free(text);
    return csv->n_rows > 0 ? 0 : -1;
}

static int csv_col(const Csv *csv, const char *name)
{
    for (int k = 0; k < csv->n_cols; k++)
        if (strcmp(csv->names[k], name) == 0) return k;
    return -1;
}

/* ---- modelDescription.xml ---- */
enum { MAX_VARS = 256 };
typedef struct {
    char name[128], causality[24], variability[16], initial[16];
    unsigned vr;
    int derivative; /* the state's index (1-based), or 0 */
    int has_start;
    char unit[64];
} Var;

typedef struct {
    char guid[64], me_id[64], cs_id[64];
    int n_vars, n_event_indicators;
    Var vars[MAX_VARS];
    int n_states;            /* variables with a derivative pointing at them */
    int state_index[MAX_VARS]; /* 1-based indices of the states, in Derivatives order */
    int derivative_index[MAX_VARS];
    /* ModelStructure: per variable (0-based), whether its Unknown has a dependencies
     * attribute, and the variables (0-based) listed there */
    unsigned char has_dependencies[MAX_VARS];
    unsigned char depends[MAX_VARS][MAX_VARS];
} Description;

static void attr(xmlNodePtr node, const char *name, char *out, size_t size)
{
    xmlChar *value = xmlGetProp(node, (const xmlChar *)name);
    snprintf(out, size, "%s", value ? (const char *)value : "");
    xmlFree(value);
}

static xmlNodePtr child(xmlNodePtr node, const char *name)
{
    for (xmlNodePtr c = node ? node->children : NULL; c; c = c->next)
        if (c->type == XML_ELEMENT_NODE && strcmp((const char *)c->name, name) == 0) return c;
    return NULL;
}

/* Indices of the Unknowns of a ModelStructure list, in order; their dependencies checked to be
 * states or inputs. */
static int unknowns(xmlNodePtr list, Description *d, int *out, const char *model)
{
    int n = 0;
    for (xmlNodePtr u = list ? list->children : NULL; u; u = u->next) {
        if (u->type != XML_ELEMENT_NODE) continue;
        char text[4096];
        attr(u, "index", text, sizeof text);
        int index = atoi(text);
        CHECK_MSG(index >= 1 && index <= d->n_vars, "%s: Unknown index %s out of range", model,
                  text);
        out[n++] = index;
        int listed = index >= 1 && index <= d->n_vars;
        /* (InitialUnknowns, read last, lists none: it must not clear the others') */
        if (listed && xmlHasProp(u, (const xmlChar *)"dependencies")) d->has_dependencies[index - 1] = 1;
        attr(u, "dependencies", text, sizeof text);
        for (char *c = text; *c;) {
            char *end;
            long dep = strtol(c, &end, 10);
            if (end == c) break;
            c = end;
            int ok = dep >= 1 && dep <= d->n_vars;
            if (ok) {
                const Var *v = &d->vars[dep - 1];
                int is_state = 0;
                for (int s = 0; s < d->n_vars; s++)
                    if (d->vars[s].derivative == dep) is_state = 1;
                ok = is_state || strcmp(v->causality, "input") == 0;
            }
            CHECK_MSG(ok, "%s: dependency %ld of Unknown %d is not a state or an input", model,
                      dep, index);
            if (ok && listed) d->depends[index - 1][dep - 1] = 1;
        }
    }
    return n;
}

/* Reads and checks the description. 0, or -1 (the failures reported). */
static int check_description(const char *path, Description *d, const char *model)
{
    memset(d, 0, sizeof *d);
    xmlDocPtr doc = xmlReadFile(path, NULL, XML_PARSE_NONET | XML_PARSE_NOERROR | XML_PARSE_NOWARNING);
    CHECK_MSG(doc != NULL, "%s: modelDescription.xml does not parse", model);
    if (!doc) return -1;
    xmlNodePtr root = xmlDocGetRootElement(doc);
    char text[256];
    CHECK(root && strcmp((const char *)root->name, "fmiModelDescription") == 0);
    attr(root, "fmiVersion", text, sizeof text);
    CHECK_STR(text, "2.0");
    attr(root, "guid", d->guid, sizeof d->guid);
    CHECK_MSG(d->guid[0] == '{', "%s: guid '%s'", model, d->guid);
    attr(root, "numberOfEventIndicators", text, sizeof text);
    d->n_event_indicators = atoi(text);
    attr(child(root, "ModelExchange"), "modelIdentifier", d->me_id, sizeof d->me_id);
    attr(child(root, "CoSimulation"), "modelIdentifier", d->cs_id, sizeof d->cs_id);
    CHECK_MSG(d->me_id[0] && strcmp(d->me_id, d->cs_id) == 0, "%s: modelIdentifier ME '%s' CS '%s'",
              model, d->me_id, d->cs_id);

    /* the units defined */
    char units[128][64];
    int n_units = 0;
    for (xmlNodePtr u = child(child(root, "UnitDefinitions"), "Unit"); u && n_units < 128; u = u->next)
        if (u->type == XML_ELEMENT_NODE) attr(u, "name", units[n_units++], sizeof units[0]);

    for (xmlNodePtr v = child(root, "ModelVariables")->children; v; v = v->next) {
        if (v->type != XML_ELEMENT_NODE) continue;
        if (d->n_vars == MAX_VARS) break;
        Var *var = &d->vars[d->n_vars++];
        attr(v, "name", var->name, sizeof var->name);
        attr(v, "valueReference", text, sizeof text);
        var->vr = (unsigned)strtoul(text, NULL, 10);
        attr(v, "causality", var->causality, sizeof var->causality);
        attr(v, "variability", var->variability, sizeof var->variability);
        attr(v, "initial", var->initial, sizeof var->initial);
        xmlNodePtr real = child(v, "Real");
        CHECK_MSG(real != NULL, "%s: variable %s is not Real", model, var->name);
        attr(real, "derivative", text, sizeof text);
        var->derivative = atoi(text);
        attr(real, "start", text, sizeof text);
        var->has_start = text[0] != '\0';
        attr(real, "unit", var->unit, sizeof var->unit);
        if (var->unit[0]) {
            int defined = 0;
            for (int k = 0; k < n_units; k++) defined |= strcmp(units[k], var->unit) == 0;
            CHECK_MSG(defined, "%s: unit '%s' of %s is not in UnitDefinitions", model, var->unit,
                      var->name);
        }
        /* the combinations of the standard's table */
        const char *c = var->causality, *vb = var->variability, *in = var->initial;
        if (!strcmp(c, "parameter"))
            CHECK_MSG((!strcmp(vb, "fixed") || !strcmp(vb, "tunable")) && !strcmp(in, "exact") &&
                          var->has_start,
                      "%s: parameter %s: variability %s initial %s", model, var->name, vb, in);
        else if (!strcmp(c, "calculatedParameter"))
            CHECK_MSG((!strcmp(vb, "fixed") || !strcmp(vb, "tunable")) &&
                          (!strcmp(in, "calculated") || !strcmp(in, "approx")) &&
                          var->has_start == !strcmp(in, "approx"),
                      "%s: calculatedParameter %s: variability %s initial %s", model, var->name,
                      vb, in);
        else if (!strcmp(c, "input"))
            CHECK_MSG(!in[0] && var->has_start, "%s: input %s needs a start, no initial", model,
                      var->name);
        else
            CHECK_MSG((!strcmp(c, "output") || !strcmp(c, "local")) && !strcmp(in, "calculated") &&
                          !var->has_start,
                      "%s: %s: causality %s initial %s (calculated: no start)", model, var->name, c,
                      in);
    }
    /* unique names and value references (of the same type: all are Real here) */
    for (int i = 0; i < d->n_vars; i++)
        for (int j = 0; j < i; j++) {
            CHECK_MSG(strcmp(d->vars[i].name, d->vars[j].name) != 0, "%s: name %s twice", model,
                      d->vars[i].name);
            CHECK_MSG(d->vars[i].vr != d->vars[j].vr, "%s: value reference %u twice", model,
                      d->vars[i].vr);
        }
    /* every derivative's state: a continuous local variable that is no derivative itself */
    for (int i = 0; i < d->n_vars; i++) {
        int s = d->vars[i].derivative;
        if (!s) continue;
        int ok = s >= 1 && s <= d->n_vars && d->vars[s - 1].derivative == 0 &&
                 !strcmp(d->vars[s - 1].variability, "continuous") &&
                 !strcmp(d->vars[i].variability, "continuous");
        CHECK_MSG(ok, "%s: %s is the derivative of variable %d, not a state", model,
                  d->vars[i].name, s);
        if (ok && d->n_states < MAX_VARS) {
            d->state_index[d->n_states] = s;
            d->derivative_index[d->n_states++] = i + 1;
        }
    }
    xmlNodePtr structure = child(root, "ModelStructure");
    int list[MAX_VARS], n;
    /* Outputs: exactly the variables with causality output, in order */
    n = unknowns(child(structure, "Outputs"), d, list, model);
    int k = 0;
    for (int i = 0; i < d->n_vars; i++)
        if (!strcmp(d->vars[i].causality, "output"))
            CHECK_MSG(k < n && list[k++] == i + 1, "%s: Outputs lacks %s", model, d->vars[i].name);
    CHECK_MSG(k == n, "%s: Outputs holds %d, the variables %d outputs", model, n, k);
    /* Derivatives: exactly the variables with a derivative attribute, in order */
    n = unknowns(child(structure, "Derivatives"), d, list, model);
    CHECK_MSG(n == d->n_states, "%s: %d Derivatives, %d derivative variables", model, n, d->n_states);
    for (int i = 0; i < n && i < d->n_states; i++) CHECK(list[i] == d->derivative_index[i]);
    /* InitialUnknowns: ascending; the outputs, the derivatives and the calculated states */
    n = unknowns(child(structure, "InitialUnknowns"), d, list, model);
    for (int i = 1; i < n; i++) CHECK_MSG(list[i - 1] < list[i], "%s: InitialUnknowns not sorted", model);
    for (int i = 0; i < d->n_vars; i++) {
        const Var *var = &d->vars[i];
        int is_state = 0;
        for (int s = 0; s < d->n_states; s++) is_state |= d->state_index[s] == i + 1;
        int needed = !strcmp(var->causality, "output") || var->derivative ||
                     !strcmp(var->causality, "calculatedParameter") ||
                     (is_state && strcmp(var->initial, "exact") != 0);
        int found = 0;
        for (int j = 0; j < n; j++) found |= list[j] == i + 1;
        CHECK_MSG(found == needed, "%s: %s %s in InitialUnknowns", model, var->name,
                  needed ? "missing" : "wrongly");
    }
    xmlFreeDoc(doc);
    return 0;
}

static const Var *find_var(const Description *d, const char *name)
{
    for (int i = 0; i < d->n_vars; i++)
        if (strcmp(d->vars[i].name, name) == 0) return &d->vars[i];
    return NULL;
}

/* ---- Unzipping ---- */
static int unzip(const char *fmu, const char *dir)
{
    int error = 0;
    zip_t *archive = zip_open(fmu, ZIP_RDONLY, &error);
    if (!archive) return -1;
    mkdir(dir, 0700);
    zip_int64_t n = zip_get_num_entries(archive, 0);
    int status = 0;
    for (zip_int64_t i = 0; i < n && status == 0; i++) {
        const char *name = zip_get_name(archive, (zip_uint64_t)i, 0);
        if (!name || strstr(name, "..") || name[0] == '/') {
            status = -1;
            break;
        }
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir, name);
        size_t length = strlen(name);
        if (length && name[length - 1] == '/') {
            mkdir(path, 0700);
            continue;
        }
        zip_file_t *file = zip_fopen_index(archive, (zip_uint64_t)i, 0);
        FILE *out = fopen(path, "wb");
        char buf[65536];
        zip_int64_t got;
        while (file && out && (got = zip_fread(file, buf, sizeof buf)) > 0)
            if (fwrite(buf, 1, (size_t)got, out) != (size_t)got) status = -1;
        if (!file || !out) status = -1;
        if (file) zip_fclose(file);
        if (out && fclose(out) != 0) status = -1;
    }
    zip_close(archive);
    return status;
}

/* ---- Loading the FMU ---- */
typedef struct {
    void *so;
    fmi2GetVersionTYPE *GetVersion;
    fmi2GetTypesPlatformTYPE *GetTypesPlatform;
    fmi2InstantiateTYPE *Instantiate;
    fmi2FreeInstanceTYPE *FreeInstance;
    fmi2SetupExperimentTYPE *SetupExperiment;
    fmi2EnterInitializationModeTYPE *EnterInitializationMode;
    fmi2ExitInitializationModeTYPE *ExitInitializationMode;
    fmi2TerminateTYPE *Terminate;
    fmi2GetRealTYPE *GetReal;
    fmi2SetRealTYPE *SetReal;
    fmi2NewDiscreteStatesTYPE *NewDiscreteStates;
    fmi2EnterContinuousTimeModeTYPE *EnterContinuousTimeMode;
    fmi2CompletedIntegratorStepTYPE *CompletedIntegratorStep;
    fmi2SetTimeTYPE *SetTime;
    fmi2SetContinuousStatesTYPE *SetContinuousStates;
    fmi2GetContinuousStatesTYPE *GetContinuousStates;
    fmi2GetDerivativesTYPE *GetDerivatives;
    fmi2GetEventIndicatorsTYPE *GetEventIndicators;
    fmi2EnterEventModeTYPE *EnterEventMode;
    fmi2GetDirectionalDerivativeTYPE *GetDirectionalDerivative;
    fmi2DoStepTYPE *DoStep;
    char guid[64], resources[1100];
} Fmu;

/* Every function of the standard, looked up by name: the binary must export them all. */
static const char *const fmi2_functions[] = {
    "fmi2GetTypesPlatform", "fmi2GetVersion", "fmi2SetDebugLogging", "fmi2Instantiate",
    "fmi2FreeInstance", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode", "fmi2Terminate", "fmi2Reset", "fmi2GetReal", "fmi2GetInteger",
    "fmi2GetBoolean", "fmi2GetString", "fmi2SetReal", "fmi2SetInteger", "fmi2SetBoolean",
    "fmi2SetString", "fmi2GetFMUstate", "fmi2SetFMUstate", "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize", "fmi2SerializeFMUstate", "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative", "fmi2EnterEventMode", "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode", "fmi2CompletedIntegratorStep", "fmi2SetTime",
    "fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2GetEventIndicators",
    "fmi2GetContinuousStates", "fmi2GetNominalsOfContinuousStates", "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives", "fmi2DoStep", "fmi2CancelStep", "fmi2GetStatus",
    "fmi2GetRealStatus", "fmi2GetIntegerStatus", "fmi2GetBooleanStatus", "fmi2GetStringStatus",
    NULL};

#define LOOKUP(fmu, name) (*(void **)&(fmu)->name = dlsym((fmu)->so, "fmi2" #name))

static int fmu_load(Fmu *fmu, const char *dir, const Description *d)
{
    memset(fmu, 0, sizeof *fmu);
    char path[1024];
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", dir, d->me_id);
    fmu->so = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    CHECK_MSG(fmu->so != NULL, "dlopen %s: %s", path, dlerror());
    if (!fmu->so) return -1;
    int exported = 0, n = 0;
    for (int i = 0; fmi2_functions[i]; i++, n++) exported += dlsym(fmu->so, fmi2_functions[i]) != NULL;
    CHECK_MSG(exported == n, "%s exports %d of the %d fmi2 functions", path, exported, n);
    LOOKUP(fmu, GetVersion);
    LOOKUP(fmu, GetTypesPlatform);
    LOOKUP(fmu, Instantiate);
    LOOKUP(fmu, FreeInstance);
    LOOKUP(fmu, SetupExperiment);
    LOOKUP(fmu, EnterInitializationMode);
    LOOKUP(fmu, ExitInitializationMode);
    LOOKUP(fmu, Terminate);
    LOOKUP(fmu, GetReal);
    LOOKUP(fmu, SetReal);
    LOOKUP(fmu, NewDiscreteStates);
    LOOKUP(fmu, EnterContinuousTimeMode);
    LOOKUP(fmu, CompletedIntegratorStep);
    LOOKUP(fmu, SetTime);
    LOOKUP(fmu, SetContinuousStates);
    LOOKUP(fmu, GetContinuousStates);
    LOOKUP(fmu, GetDerivatives);
    LOOKUP(fmu, GetEventIndicators);
    LOOKUP(fmu, EnterEventMode);
    LOOKUP(fmu, GetDirectionalDerivative);
    LOOKUP(fmu, DoStep);
    if (exported != n) return -1;
    CHECK_STR(fmu->GetVersion(), "2.0");
    CHECK_STR(fmu->GetTypesPlatform(), "default");
    snprintf(fmu->guid, sizeof fmu->guid, "%s", d->guid);
    snprintf(fmu->resources, sizeof fmu->resources, "file://%s/resources", dir);
    return 0;
}

/* The logger: counts the messages and keeps the last. */
typedef struct {
    int n_messages, n_errors;
    char last[1024];
} Log;

static void logger(fmi2ComponentEnvironment environment, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    Log *log = environment;
    (void)instance; (void)category;
    va_list args;
    va_start(args, message);
    vsnprintf(log->last, sizeof log->last, message, args);
    va_end(args);
    log->n_messages++;
    if (status >= fmi2Error) log->n_errors++;
}

/* ---- Runs ---- */
typedef struct {
    const char *model, *file, *fmu_name;
    const char *export_args;   /* extra options of export-fmu */
    double t_end, dt;          /* the reference's output times */
    const char *param;         /* a parameter changed in the second instance */
    double param_value;
    const char *input;         /* an input set to 1 in a run, or NULL */
    const char *input_equiv;   /* bond simulate's -p that gives the same model */
} Case;

/* The instance after initialisation, its parameter (and input) set first. NULL on failure. */
static fmi2Component start(const Fmu *fmu, const Description *d, fmi2Type type, Log *log,
                           const char *param, double value, const char *input, double u)
{
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, log};
    fmi2Component c = fmu->Instantiate("test", type, fmu->guid, fmu->resources, &callbacks,
                                       fmi2False, fmi2False);
    CHECK_MSG(c != NULL, "fmi2Instantiate failed: %s", log->last);
    if (!c) return NULL;
    CHECK(fmu->SetupExperiment(c, fmi2True, 1e-10, 0.0, fmi2False, 0.0) == fmi2OK);
    if (param) {
        const Var *v = find_var(d, param);
        CHECK_MSG(v != NULL, "no parameter %s", param);
        if (v) CHECK(fmu->SetReal(c, &v->vr, 1, &value) == fmi2OK);
    }
    if (input) {
        const Var *v = find_var(d, input);
        CHECK_MSG(v != NULL, "no input %s", input);
        if (v) CHECK(fmu->SetReal(c, &v->vr, 1, &u) == fmi2OK);
    }
    CHECK(fmu->EnterInitializationMode(c) == fmi2OK);
    CHECK(fmu->ExitInitializationMode(c) == fmi2OK);
    if (type == fmi2ModelExchange) {
        fmi2EventInfo info = {.newDiscreteStatesNeeded = fmi2True};
        while (info.newDiscreteStatesNeeded) CHECK(fmu->NewDiscreteStates(c, &info) == fmi2OK);
        CHECK(fmu->EnterContinuousTimeMode(c) == fmi2OK);
    }
    return c;
}

/* The value of every variable named like a column of csv, for row k of a run; out[col]. */
static void sample(const Fmu *fmu, fmi2Component c, const Description *d, const Csv *csv,
                   double *out)
{
    for (int col = 1; col < csv->n_cols; col++) {
        const Var *v = find_var(d, csv->names[col]);
        out[col] = NAN;
        if (v) fmu->GetReal(c, &v->vr, 1, &out[col]);
    }
}

/* One RK4 step of h from (t, x) into out (the FMU at the step's points). */
static void rk4_step(const Fmu *fmu, fmi2Component c, int nx, double t, const double *x,
                     double h, double *out)
{
    double k1[64], k2[64], k3[64], k4[64], y[64];
    fmu->SetTime(c, t);
    fmu->SetContinuousStates(c, x, (size_t)nx);
    fmu->GetDerivatives(c, k1, (size_t)nx);
    for (int i = 0; i < nx; i++) y[i] = x[i] + 0.5 * h * k1[i];
    fmu->SetTime(c, t + 0.5 * h);
    fmu->SetContinuousStates(c, y, (size_t)nx);
    fmu->GetDerivatives(c, k2, (size_t)nx);
    for (int i = 0; i < nx; i++) y[i] = x[i] + 0.5 * h * k2[i];
    fmu->SetContinuousStates(c, y, (size_t)nx);
    fmu->GetDerivatives(c, k3, (size_t)nx);
    for (int i = 0; i < nx; i++) y[i] = x[i] + h * k3[i];
    fmu->SetTime(c, t + h);
    fmu->SetContinuousStates(c, y, (size_t)nx);
    fmu->GetDerivatives(c, k4, (size_t)nx);
    for (int i = 0; i < nx; i++) out[i] = x[i] + h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
    fmu->SetContinuousStates(c, out, (size_t)nx);
}

/* Model Exchange with RK4 of step h; the samples at the CSV's times into rows (n_rows x n_cols). */
static void run_me(const Fmu *fmu, fmi2Component c, const Description *d, const Csv *csv,
                   double h, double *rows)
{
    int nx = d->n_states;
    double x[64];
    CHECK(fmu->GetContinuousStates(c, x, (size_t)nx) == fmi2OK);
    double t = 0;
    int steps_per_row = (int)lround(csv->values[csv->n_cols] / h); /* row 1's time / h */
    for (int row = 0; row < csv->n_rows; row++) {
        if (row > 0) {
            for (int s = 0; s < steps_per_row; s++) {
                fmi2Boolean event = 0, stop = 0;
                double x_new[64];
                rk4_step(fmu, c, nx, t, x, h, x_new);
                memcpy(x, x_new, (size_t)nx * sizeof *x);
                t = (row - 1) * csv->values[csv->n_cols] + (s + 1) * h;
                fmu->SetTime(c, t);
                fmu->SetContinuousStates(c, x, (size_t)nx);
                fmu->CompletedIntegratorStep(c, fmi2True, &event, &stop);
            }
        }
        sample(fmu, c, d, csv, rows + (size_t)row * csv->n_cols);
    }
}

/* Co-Simulation with fmi2DoStep of 0.01 up to each of the CSV's times. */
static void run_cs(const Fmu *fmu, fmi2Component c, const Description *d, const Csv *csv,
                   double *rows)
{
    const double step = 0.01;
    int steps_per_row = (int)lround(csv->values[csv->n_cols] / step);
    double t = 0;
    int k = 0;
    for (int row = 0; row < csv->n_rows; row++) {
        for (int s = 0; row > 0 && s < steps_per_row; s++, k++) {
            CHECK_MSG(fmu->DoStep(c, t, step, fmi2True) == fmi2OK, "fmi2DoStep at t = %g", t);
            t = (k + 1) * step;
        }
        sample(fmu, c, d, csv, rows + (size_t)row * csv->n_cols);
    }
}

/* max over rows and columns of |run - ref| / (1 + |ref|) */
static double worst(const Csv *ref, const double *rows, int *where)
{
    double max = 0;
    for (int r = 0; r < ref->n_rows; r++)
        for (int col = 1; col < ref->n_cols; col++) {
            double a = rows[(size_t)r * ref->n_cols + col], b = ref->values[(size_t)r * ref->n_cols + col];
            if (isnan(a)) continue; /* a column the FMU has no variable for (P_supply, ...) */
            double e = fabs(a - b) / (1 + fabs(b));
            if (e > max) max = e, *where = col;
        }
    return max;
}

/* fd 1 and 2 into files while the FMU runs; restored, they must have got nothing. */
typedef struct {
    int saved[2];
    char paths[2][300];
} Capture;

static void capture_begin(Capture *cap)
{
    fflush(stdout);
    fflush(stderr);
    for (int fd = 1; fd <= 2; fd++) {
        snprintf(cap->paths[fd - 1], sizeof cap->paths[0], "%s/fd%d.txt", work_dir, fd);
        cap->saved[fd - 1] = dup(fd);
        int file = open(cap->paths[fd - 1], O_WRONLY | O_CREAT | O_TRUNC, 0600);
        dup2(file, fd);
        close(file);
    }
}

static void capture_end(Capture *cap, const char *what)
{
    fflush(stdout);
    fflush(stderr);
    for (int fd = 1; fd <= 2; fd++) {
        dup2(cap->saved[fd - 1], fd);
        close(cap->saved[fd - 1]);
        size_t size = 0;
        char *text = read_whole_file(cap->paths[fd - 1], &size);
        CHECK_MSG(size == 0, "%s wrote to %s: %.500s", what, fd == 1 ? "stdout" : "stderr",
                  text ? text : "");
        free(text);
    }
}

/* fmi2GetDirectionalDerivative of every derivative, output and H along each state and input,
 * against central differences of fmi2GetDerivatives and fmi2GetReal (step 1e-6 max(1, |v|)):
 * |dv - fd| <= 1e-6 (1 + |fd|) + 1e-8 (1 + |f|), the truncation and rounding bounds of
 * test_export.c's compare_column. Where the difference is above that bound the known must be
 * among the Unknown's dependencies, when it lists them. Returns the worst |dv - fd| / bound. */
static double check_directional(Fmu *fmu, fmi2Component c, const Description *d,
                                const char *model)
{
    enum { MAX = 96 };
    fmi2ValueReference unknown_refs[MAX], known_refs[MAX];
    int unknown_var[MAX], known_var[MAX], n_unknown = 0, n_known = 0, nx = d->n_states;
    for (int i = 0; i < nx && n_unknown < MAX; i++) {
        unknown_var[n_unknown] = d->derivative_index[i] - 1;
        unknown_refs[n_unknown++] = d->vars[d->derivative_index[i] - 1].vr;
    }
    int first_output = n_unknown;
    for (int v = 0; v < d->n_vars && n_unknown < MAX; v++)
        if (!strcmp(d->vars[v].causality, "output")) {
            unknown_var[n_unknown] = v;
            unknown_refs[n_unknown++] = d->vars[v].vr;
        }
    for (int i = 0; i < nx && n_known < MAX; i++) {
        known_var[n_known] = d->state_index[i] - 1;
        known_refs[n_known++] = d->vars[d->state_index[i] - 1].vr;
    }
    for (int v = 0; v < d->n_vars && n_known < MAX; v++)
        if (!strcmp(d->vars[v].causality, "input")) {
            known_var[n_known] = v;
            known_refs[n_known++] = d->vars[v].vr;
        }
    double x[MAX], value[MAX], up[MAX], down[MAX], dv[MAX], worst = 0;
    int n_outputs = n_unknown - first_output, missing = 0;
    CHECK(fmu->GetContinuousStates(c, x, (size_t)nx) == fmi2OK);
    fmu->GetDerivatives(c, value, (size_t)nx);
    fmu->GetReal(c, unknown_refs + first_output, (size_t)n_outputs, value + first_output);
    for (int j = 0; j < n_known; j++) {
        double one = 1;
        CHECK(fmu->GetDirectionalDerivative(c, unknown_refs, (size_t)n_unknown, &known_refs[j], 1,
                                            &one, dv) == fmi2OK);
        double saved = 0;
        if (j < nx) saved = x[j];
        else fmu->GetReal(c, &known_refs[j], 1, &saved);
        double step = 1e-6 * fmax(1, fabs(saved));
        for (int side = 0; side < 2; side++) {
            double moved = saved + (side == 0 ? step : -step), *f = side == 0 ? up : down;
            if (j < nx) {
                x[j] = moved;
                fmu->SetContinuousStates(c, x, (size_t)nx);
            } else {
                fmu->SetReal(c, &known_refs[j], 1, &moved);
            }
            fmu->GetDerivatives(c, f, (size_t)nx);
            fmu->GetReal(c, unknown_refs + first_output, (size_t)n_outputs, f + first_output);
        }
        if (j < nx) {
            x[j] = saved;
            fmu->SetContinuousStates(c, x, (size_t)nx);
        } else {
            fmu->SetReal(c, &known_refs[j], 1, &saved);
        }
        for (int i = 0; i < n_unknown; i++) {
            double fd = (up[i] - down[i]) / (2 * step);
            double bound = 1e-6 * (1 + fabs(fd)) + 1e-8 * (1 + fabs(value[i]));
            if (!isfinite(fd)) continue;
            worst = fmax(worst, fabs(dv[i] - fd) / bound);
            int u = unknown_var[i];
            if (fabs(fd) > bound && d->has_dependencies[u] && !d->depends[u][known_var[j]] &&
                missing++ == 0)
                th_fail(__FILE__, __LINE__, "%s: %s changes with %s (%g) but its dependencies "
                        "do not list it", model, d->vars[u].name, d->vars[known_var[j]].name, fd);
        }
    }
    CHECK_MSG(worst <= 1, "%s: a directional derivative is off by %g of its bound", model, worst);
    return worst;
}

static void check_case(const Case *k)
{
    char fmu_path[512], dir[512], csv_path[512], csv2_path[512], csv3_path[512], out[512];
    snprintf(fmu_path, sizeof fmu_path, "%s/%s.fmu", work_dir, k->fmu_name);
    snprintf(dir, sizeof dir, "%s/%s", work_dir, k->fmu_name);
    snprintf(out, sizeof out, "%s/%s.out", work_dir, k->fmu_name);
    int status = run_shellf("'%s' export-fmu '%s' -o '%s' %s > '%s'", bond_path, th_path(k->file),
                           fmu_path, k->export_args ? k->export_args : "", out);
    CHECK_MSG(status == 0, "%s: bond export-fmu exit %d", k->model, status);
    size_t size = 1;
    free(read_whole_file(out, &size));
    CHECK_MSG(size == 0, "%s: bond export-fmu wrote on stdout", k->model);
    if (status != 0) return;
    CHECK_MSG(unzip(fmu_path, dir) == 0, "%s: cannot unzip %s", k->model, fmu_path);
    /* the sources of the FMU compile cleanly as C99 with every warning an error */
    const char *cc = getenv("BG_CC");
    CHECK_MSG(run_shellf("%s -std=c99 -pedantic -D_POSIX_C_SOURCE=200809L -Wall -Wextra -Wshadow "
                        "-Wstrict-prototypes -Wmissing-prototypes -Wformat=2 -Werror "
                        "-fsyntax-only -I'%s/sources' '%s/sources/fmu_runtime.c'",
                        cc && *cc ? cc : "cc", dir, dir) == 0,
              "%s: sources/fmu_runtime.c has warnings", k->model);
    char path[700];
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    static Description d;
    if (check_description(path, &d, k->model) < 0) return;
    CHECK(d.n_event_indicators == 0);

    /* references: bond simulate at tight tolerances; with the parameter changed; with u = 1 */
    snprintf(csv_path, sizeof csv_path, "%s/%s.csv", work_dir, k->fmu_name);
    snprintf(csv2_path, sizeof csv2_path, "%s/%s-p.csv", work_dir, k->fmu_name);
    snprintf(csv3_path, sizeof csv3_path, "%s/%s-u.csv", work_dir, k->fmu_name);
    const char *tight = "--rtol 1e-11 --atol 1e-13 -q";
    CHECK(run_shellf("'%s' simulate '%s' -t %g --dt %g %s -o '%s'", bond_path, th_path(k->file),
                    k->t_end, k->dt, tight, csv_path) == 0);
    CHECK(run_shellf("'%s' simulate '%s' -t %g --dt %g %s -p %s=%.17g -o '%s'", bond_path,
                    th_path(k->file), k->t_end, k->dt, tight, k->param, k->param_value,
                    csv2_path) == 0);
    if (k->input)
        CHECK(run_shellf("'%s' simulate '%s' -t %g --dt %g %s -p %s -o '%s'", bond_path,
                        th_path(k->file), k->t_end, k->dt, tight, k->input_equiv, csv3_path) == 0);
    Csv ref, ref_p, ref_u = {0};
    if (csv_read(csv_path, &ref) < 0 || csv_read(csv2_path, &ref_p) < 0 ||
        (k->input && csv_read(csv3_path, &ref_u) < 0)) {
        th_fail(__FILE__, __LINE__, "%s: no reference CSV", k->model);
        free(ref.values);
        free(ref_p.values);
        return;
    }
    /* every state and output of the FMU is a column of bond simulate's */
    for (int i = 0; i < d.n_vars; i++)
        if (d.vars[i].derivative == 0 && (!strcmp(d.vars[i].causality, "output") ||
                                         !strcmp(d.vars[i].causality, "local")))
            CHECK_MSG(csv_col(&ref, d.vars[i].name) > 0, "%s: %s is no column of bond simulate",
                      k->model, d.vars[i].name);

    Fmu fmu;
    if (fmu_load(&fmu, dir, &d) < 0) {
        free(ref.values);
        free(ref_p.values);
        free(ref_u.values);
        return;
    }
    size_t n_values = (size_t)ref.n_rows * ref.n_cols;
    double *me = calloc(n_values, sizeof(double)), *me2 = calloc(n_values, sizeof(double));
    double *cs = calloc(n_values, sizeof(double)), *cs_a = calloc(n_values, sizeof(double));
    double *cs_b = calloc(n_values, sizeof(double)), *alone_b = calloc(n_values, sizeof(double));
    Log log = {0};
    Capture cap;
    capture_begin(&cap);

    /* Model Exchange, RK4 at h and h/2. RK4's global error goes as h^4: the two runs differ by
     * about 15 times the error of the finer one, so |me - me2| bounds it from the runs
     * themselves. With h = 1e-3 and the fastest time constant of these models above 1/20 s
     * (|h lambda| < 0.02), the error is below 1e-9 relative; bond simulate at rtol 1e-11 adds
     * less than 1e-8. 1e-7 leaves room for both. */
    const double h = 1e-3;
    fmi2Component c = start(&fmu, &d, fmi2ModelExchange, &log, NULL, 0, NULL, 0);
    if (c) {
        run_me(&fmu, c, &d, &ref, h, me);
        /* the directional derivatives, against difference quotients of the FMU itself */
        check_directional(&fmu, c, &d, k->model);
        CHECK(fmu.Terminate(c) == fmi2OK);
        fmu.FreeInstance(c);
    }
    c = start(&fmu, &d, fmi2ModelExchange, &log, NULL, 0, NULL, 0);
    if (c) {
        run_me(&fmu, c, &d, &ref, h / 2, me2);
        fmu.FreeInstance(c);
    }

    /* Co-Simulation, fmi2DoStep of 0.01, tolerance 1e-10 */
    c = start(&fmu, &d, fmi2CoSimulation, &log, NULL, 0, NULL, 0);
    if (c) {
        run_cs(&fmu, c, &d, &ref, cs);
        fmu.FreeInstance(c);
    }
    /* the parameter changed, alone */
    c = start(&fmu, &d, fmi2CoSimulation, &log, k->param, k->param_value, NULL, 0);
    if (c) {
        run_cs(&fmu, c, &d, &ref, alone_b);
        fmu.FreeInstance(c);
    }
    /* two instances at once, stepped in turn: a with the defaults, b with the parameter */
    fmi2Component a = start(&fmu, &d, fmi2CoSimulation, &log, NULL, 0, NULL, 0);
    fmi2Component b = start(&fmu, &d, fmi2CoSimulation, &log, k->param, k->param_value, NULL, 0);
    if (a && b) {
        int steps_per_row = (int)lround(k->dt / 0.01);
        for (int row = 0; row < ref.n_rows; row++) {
            for (int s = 0; row > 0 && s < steps_per_row; s++) {
                double t = ((row - 1) * steps_per_row + s) * 0.01;
                fmu.DoStep(a, t, 0.01, fmi2True);
                fmu.DoStep(b, t, 0.01, fmi2True);
            }
            sample(&fmu, a, &d, &ref, cs_a + (size_t)row * ref.n_cols);
            sample(&fmu, b, &d, &ref, cs_b + (size_t)row * ref.n_cols);
        }
    }
    if (a) fmu.FreeInstance(a);
    if (b) fmu.FreeInstance(b);

    /* an input set to 1: bond simulate with the source's value 1 higher */
    double *me_u = calloc(n_values, sizeof(double)), *cs_u = calloc(n_values, sizeof(double));
    if (k->input) {
        c = start(&fmu, &d, fmi2ModelExchange, &log, NULL, 0, k->input, 1.0);
        if (c) {
            run_me(&fmu, c, &d, &ref, h, me_u);
            fmu.FreeInstance(c);
        }
        c = start(&fmu, &d, fmi2CoSimulation, &log, NULL, 0, k->input, 1.0);
        if (c) {
            run_cs(&fmu, c, &d, &ref, cs_u);
            fmu.FreeInstance(c);
        }
    }

    /* refusals: a wrong GUID, a resource directory that is not there */
    Log refusal = {0};
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, &refusal};
    c = fmu.Instantiate("wrong", fmi2CoSimulation, "{00000000-0000-0000-0000-000000000000}",
                        fmu.resources, &callbacks, fmi2False, fmi2False);
    int wrong_guid_refused = c == NULL && refusal.n_errors == 1;
    if (c) fmu.FreeInstance(c);
    Log missing = {0};
    fmi2CallbackFunctions callbacks2 = {logger, calloc, free, NULL, &missing};
    char nowhere[700];
    snprintf(nowhere, sizeof nowhere, "file://%s/no-such-dir", dir);
    c = fmu.Instantiate("missing", fmi2ModelExchange, fmu.guid, nowhere, &callbacks2, fmi2False,
                        fmi2False);
    int missing_refused = c == NULL && missing.n_errors == 1;
    if (c) fmu.FreeInstance(c);
    /* a derived parameter (a calculatedParameter) is not set: the ones it derives from are */
    const Var *derived = NULL;
    for (int i = 0; i < d.n_vars && !derived; i++)
        if (!strcmp(d.vars[i].causality, "calculatedParameter")) derived = &d.vars[i];
    Log derived_log = {0};
    int derived_refused = 1;
    if (derived) {
        fmi2CallbackFunctions callbacks3 = {logger, calloc, free, NULL, &derived_log};
        c = fmu.Instantiate("derived", fmi2ModelExchange, fmu.guid, fmu.resources, &callbacks3,
                            fmi2False, fmi2False);
        double two = 2;
        derived_refused = c && fmu.SetReal(c, &derived->vr, 1, &two) == fmi2Error &&
                          derived_log.n_errors == 1 && strstr(derived_log.last, "derived");
        if (c) fmu.FreeInstance(c);
    }
    capture_end(&cap, k->model);
    CHECK_MSG(derived_refused, "%s: fmi2SetReal of the derived parameter %s was not refused "
              "(%s)", k->model, derived ? derived->name : "", derived_log.last);

    CHECK_MSG(log.n_errors == 0, "%s: the FMU logged %d errors, the last: %s", k->model,
              log.n_errors, log.last);
    CHECK_MSG(wrong_guid_refused, "%s: a wrong GUID was not refused with one error", k->model);
    CHECK_MSG(strstr(refusal.last, "GUID") != NULL, "%s: the message: %s", k->model, refusal.last);
    CHECK_MSG(missing_refused, "%s: a missing resource directory was not refused", k->model);
    int col = 0;
    double e = worst(&ref, me2, &col);
    CHECK_MSG(e < 1e-7, "%s: ME (RK4, h = %g) vs bond simulate: %.3g in %s", k->model, h / 2, e,
              ref.names[col]);
    double rk4 = 0;
    for (size_t i = 0; i < n_values; i++)
        if (!isnan(me[i])) rk4 = fmax(rk4, fabs(me[i] - me2[i]) / (1 + fabs(me2[i])));
    CHECK_MSG(rk4 < 1e-7, "%s: RK4 at h and h/2 differ by %.3g", k->model, rk4);
    e = worst(&ref, cs, &col);
    CHECK_MSG(e < 1e-7, "%s: CS (fmi2DoStep 0.01) vs bond simulate: %.3g in %s", k->model, e,
              ref.names[col]);
    e = worst(&ref_p, alone_b, &col);
    CHECK_MSG(e < 1e-7, "%s: CS with %s = %g vs bond simulate -p: %.3g in %s", k->model, k->param,
              k->param_value, e, ref_p.names[col]);
    CHECK_MSG(memcmp(cs_a, cs, n_values * sizeof(double)) == 0,
              "%s: instance a, run beside b, differs from a run alone", k->model);
    CHECK_MSG(memcmp(cs_b, alone_b, n_values * sizeof(double)) == 0,
              "%s: instance b, run beside a, differs from a run alone", k->model);
    CHECK_MSG(memcmp(cs_a, cs_b, n_values * sizeof(double)) != 0,
              "%s: %s = %g changed nothing", k->model, k->param, k->param_value);
    if (k->input) {
        e = worst(&ref_u, me_u, &col);
        CHECK_MSG(e < 1e-7, "%s: ME with %s = 1 vs bond simulate -p %s: %.3g in %s", k->model,
                  k->input, k->input_equiv, e, ref_u.names[col]);
        e = worst(&ref_u, cs_u, &col);
        CHECK_MSG(e < 1e-7, "%s: CS with %s = 1 vs bond simulate -p %s: %.3g in %s", k->model,
                  k->input, k->input_equiv, e, ref_u.names[col]);
    }
    fprintf(stderr, "    fmu %-6s ME vs simulate %.2g, RK4 h/h2 %.2g, CS vs simulate %.2g\n", k->model,
            worst(&ref, me2, &col), rk4, worst(&ref, cs, &col));
    free(me);
    free(me2);
    free(cs);
    free(cs_a);
    free(cs_b);
    free(alone_b);
    free(me_u);
    free(cs_u);
    free(ref.values);
    free(ref_p.values);
    free(ref_u.values);
    /* the .so stays loaded: a second dlopen of the same path would return it, unloading
     * static SUNDIALS state is not what is tested here */
}

/* ---- Switched laws: event indicators (ME) and events inside fmi2DoStep (CS) ---- */

/* test_export.c's switched quarter car: the road table (4 breakpoints in t) and a signal of
 * if, sat and step, whose switches are state events (pu, xu); up to t = 2. The wheel starts
 * with a small momentum (pu = 0.01): with pu = 0 while the road is flat, pu > 0's switch
 * function is identically 0 at the start, which IDA's root finding then leaves inactive until
 * it is nonzero, without reporting a crossing: bond simulate (and CS, the same IDA) hold that
 * mode false after pu has risen above 0 until its next crossing, while a Model Exchange
 * importer sees the sign change as an event (measured: 2e-5 in pu at t = 0.32). */
static char quarter_car_switched[4096]; /* quarter_car_text (support.h), with pu = 0.01 */

enum { MAX_INDICATORS = 64 };


static int signs_changed(const double *a, const double *b, int n)
{
    for (int m = 0; m < n; m++)
        if ((a[m] > 0) - (a[m] < 0) != (b[m] > 0) - (b[m] < 0)) return 1;
    return 0;
}

/* The standard's Model Exchange loop with RK4 of step h: after each step the indicators; on a
 * sign change the event is located by bisection of the step to 1e-13 s (RK4 from the step's
 * start to the bracket's ends), the FMU goes to event mode there (the bracket's right end,
 * past the crossing), fmi2NewDiscreteStates, back to continuous time, and the step's rest is
 * integrated. Samples at the times of want (n_want of them) into rows; *n_events counted. */
static void run_me_events(const Fmu *fmu, fmi2Component c, const Description *d,
                          const Csv *csv, const double *want, int n_want, double h,
                          double *rows, int *n_events)
{
    int nx = d->n_states, ni = d->n_event_indicators;
    double x[64], x_new[64], g[MAX_INDICATORS], g_new[MAX_INDICATORS];
    CHECK(fmu->GetContinuousStates(c, x, (size_t)nx) == fmi2OK);
    CHECK(fmu->GetEventIndicators(c, g, (size_t)ni) == fmi2OK);
    double t = 0;
    *n_events = 0;
    for (int row = 0; row < n_want; row++) {
        while (t < want[row] - 1e-12) {
            double step = fmin(h, want[row] - t);
            rk4_step(fmu, c, nx, t, x, step, x_new);
            fmi2Boolean enter = fmi2False, stop = fmi2False;
            CHECK(fmu->CompletedIntegratorStep(c, fmi2True, &enter, &stop) == fmi2OK);
            CHECK(fmu->GetEventIndicators(c, g_new, (size_t)ni) == fmi2OK);
            int crossed = signs_changed(g, g_new, ni);
            CHECK_MSG(enter == crossed, "fmi2CompletedIntegratorStep: enterEventMode %d, the "
                      "indicators' signs %s at t = %.17g", enter, crossed ? "changed" : "did not",
                      t + step);
            if (!crossed) {
                memcpy(x, x_new, sizeof(double) * (size_t)nx);
                memcpy(g, g_new, sizeof(double) * (size_t)ni);
                t += step;
                continue;
            }
            double lo = 0, hi = step;
            while (hi - lo > 1e-13) {
                double mid = 0.5 * (lo + hi);
                rk4_step(fmu, c, nx, t, x, mid, x_new);
                CHECK(fmu->GetEventIndicators(c, g_new, (size_t)ni) == fmi2OK);
                if (signs_changed(g, g_new, ni)) hi = mid;
                else lo = mid;
            }
            rk4_step(fmu, c, nx, t, x, hi, x_new);
            memcpy(x, x_new, sizeof(double) * (size_t)nx);
            t += hi;
            CHECK(fmu->EnterEventMode(c) == fmi2OK);
            fmi2EventInfo info = {.newDiscreteStatesNeeded = fmi2True};
            while (info.newDiscreteStatesNeeded) CHECK(fmu->NewDiscreteStates(c, &info) == fmi2OK);
            CHECK(!info.valuesOfContinuousStatesChanged && !info.nextEventTimeDefined);
            CHECK(fmu->EnterContinuousTimeMode(c) == fmi2OK);
            CHECK(fmu->GetEventIndicators(c, g, (size_t)ni) == fmi2OK);
            (*n_events)++;
        }
        t = want[row];
        fmu->SetTime(c, t);
        fmu->SetContinuousStates(c, x, (size_t)nx);
        sample(fmu, c, d, csv, rows + (size_t)row * csv->n_cols);
    }
}

/* The rows of ref at multiples of dt (an event row, or the event's row at an output time,
 * left out) into a Csv of their own. */
static void output_rows(const Csv *ref, double dt, Csv *out, double *times)
{
    *out = *ref;
    out->values = malloc(sizeof(double) * (size_t)ref->n_rows * ref->n_cols + 1);
    out->n_rows = 0;
    for (int r = 0; r < ref->n_rows; r++) {
        const double *row = ref->values + (size_t)r * ref->n_cols;
        double k = row[0] / dt;
        if (fabs(k - floor(k + 0.5)) > 1e-9 * fmax(1, k)) continue;
        /* an event at an output time: the later row (after the event) is the output's */
        if (out->n_rows > 0 && times[out->n_rows - 1] == row[0]) out->n_rows--;
        memcpy(out->values + (size_t)out->n_rows * ref->n_cols, row,
               sizeof(double) * (size_t)ref->n_cols);
        times[out->n_rows++] = row[0];
    }
}

/* The switched quarter car: the FMU declares MODEL_N_MODES event indicators; ME (the importer's
 * RK4 with event location by bisection, h and h/2) and CS (fmi2DoStep of 0.01, IDA's root
 * finding inside) against bond simulate at rtol 1e-11. */
static void check_events(void)
{
    char file[400], fmu_path[400], dir[400], csv_path[400], path[700];
    snprintf(file, sizeof file, "%s/quarter_car.xml", work_dir);
    snprintf(fmu_path, sizeof fmu_path, "%s/quarter_car.fmu", work_dir);
    snprintf(dir, sizeof dir, "%s/quarter_car", work_dir);
    snprintf(csv_path, sizeof csv_path, "%s/quarter_car.csv", work_dir);
    FILE *out = fopen(file, "w");
    CHECK(out && fputs(quarter_car_switched, out) >= 0);
    if (out) fclose(out);
    CHECK(run_shellf("'%s' export-fmu '%s' -o '%s'", bond_path, file, fmu_path) == 0);
    CHECK(unzip(fmu_path, dir) == 0);
    const char *cc = getenv("BG_CC");
    CHECK_MSG(run_shellf("%s -std=c99 -pedantic -D_POSIX_C_SOURCE=200809L -Wall -Wextra -Wshadow "
                        "-Wstrict-prototypes -Wmissing-prototypes -Wformat=2 -Werror "
                        "-fsyntax-only -I'%s/sources' '%s/sources/fmu_runtime.c'",
                        cc && *cc ? cc : "cc", dir, dir) == 0,
              "quarter_car: sources/fmu_runtime.c has warnings");
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    static Description d;
    if (check_description(path, &d, "quarter_car") < 0) return;
    /* the table's 4 breakpoints, if's pu > 0, sat's two bounds, step's t - 1 */
    CHECK_MSG(d.n_event_indicators == 8, "quarter_car: %d event indicators, want 8",
              d.n_event_indicators);
    const double t_end = 2, dt = 0.02;
    CHECK(run_shellf("'%s' simulate '%s' -t %g --dt %g --rtol 1e-11 --atol 1e-13 -q -o '%s' "
                    "2>/dev/null", bond_path, file, t_end, dt, csv_path) == 0);
    Csv all, ref;
    if (csv_read(csv_path, &all) < 0) {
        th_fail(__FILE__, __LINE__, "quarter_car: no reference CSV");
        return;
    }
    double *times = malloc(sizeof(double) * (size_t)all.n_rows + 1);
    output_rows(&all, dt, &ref, times);
    CHECK(ref.n_rows == 101);
    int ref_events = all.n_rows - ref.n_rows; /* event rows, counting those at output times */
    Fmu fmu;
    if (fmu_load(&fmu, dir, &d) < 0) {
        free(all.values);
        free(ref.values);
        free(times);
        return;
    }
    size_t n_values = (size_t)ref.n_rows * ref.n_cols;
    double *me = calloc(n_values, sizeof(double)), *me2 = calloc(n_values, sizeof(double));
    double *cs = calloc(n_values, sizeof(double));
    Log log = {0};
    Capture cap;
    capture_begin(&cap);
    const double h = 2.5e-4;
    int events = 0, events2 = 0;
    fmi2Component c = start(&fmu, &d, fmi2ModelExchange, &log, NULL, 0, NULL, 0);
    if (c) run_me_events(&fmu, c, &d, &ref, times, ref.n_rows, h, me, &events);
    if (c) fmu.FreeInstance(c);
    c = start(&fmu, &d, fmi2ModelExchange, &log, NULL, 0, NULL, 0);
    if (c) run_me_events(&fmu, c, &d, &ref, times, ref.n_rows, h / 2, me2, &events2);
    if (c) fmu.FreeInstance(c);
    c = start(&fmu, &d, fmi2CoSimulation, &log, NULL, 0, NULL, 0);
    if (c) run_cs(&fmu, c, &d, &ref, cs);
    if (c) fmu.FreeInstance(c);
    capture_end(&cap, "quarter_car");
    CHECK_MSG(log.n_errors == 0, "quarter_car: %d errors logged, last: %s", log.n_errors, log.last);
    /* every event of bond simulate's is one of the importer's; the importer may count one
     * twice where an indicator is exactly 0 at the end of a step (a breakpoint in t landing
     * on it): 0 and then positive are two sign changes, the second switching nothing */
    CHECK_MSG(events >= ref_events && events2 >= ref_events,
              "quarter_car: ME found %d and %d events, bond simulate %d", events, events2,
              ref_events);
    int col = 0;
    double e_me = worst(&ref, me2, &col), e_cs, rk4 = 0;
    for (size_t i = 0; i < n_values; i++)
        if (!isnan(me[i])) rk4 = fmax(rk4, fabs(me[i] - me2[i]) / (1 + fabs(me2[i])));
    /* RK4 at h/2 is within about |me - me2| / 15 of the solution (measured |me - me2|
     * 2.3e-8), the events located to 1e-13 s (a jump of the rates over that time is far below
     * the bound); bond simulate at rtol 1e-11 adds nothing at this scale: 1e-7 as for the
     * smooth models. CS: IDA at the FMU's rtol 1e-10, restarted at each of the 33 events, its
     * global error following pu's scale (|pu| up to 50) where pu passes through 0 (the
     * measure is relative to 1 + |ref|): measured 8.2e-8, bound 5e-7. */
    CHECK_MSG(e_me < 1e-7, "quarter_car: ME (RK4 + events, h = %g) vs bond simulate: %.3g in %s",
              h / 2, e_me, ref.names[col]);
    CHECK_MSG(rk4 < 1e-6, "quarter_car: RK4 at h and h/2 differ by %.3g", rk4);
    e_cs = worst(&ref, cs, &col);
    CHECK_MSG(e_cs < 5e-7, "quarter_car: CS (fmi2DoStep 0.01) vs bond simulate: %.3g in %s", e_cs,
              ref.names[col]);
    fprintf(stderr, "    fmu quarter_car (8 indicators, %d events; ME %d and %d): ME vs simulate "
            "%.2g, RK4 h/h2 %.2g, CS vs simulate %.2g\n", ref_events, events, events2, e_me, rk4,
            e_cs);
    free(me);
    free(me2);
    free(cs);
    free(all.values);
    free(ref.values);
    free(times);
}

/* A DAE model (tests/models' four: an algebraic loop, derivative causality): exported, its
 * description's algebraic unknowns checked as local variables after H, Model Exchange run with
 * RK4 at h and h/2 and Co-Simulation with fmi2DoStep, both against bond simulate at tight
 * tolerances. The bounds: RK4's error is |me - me2| * 16/15 at most (h^4), measured here;
 * ME's derivatives come from a Newton solve stopped at 1e-10 relative steps, whose error in
 * x' integrates to below 1e-10 over these horizons; IDA at rtol 1e-10 and bond simulate at
 * 1e-9 each stay near 1e-8 on these smooth, at most two-unknown models. 1e-7 covers all. */
typedef struct {
    const char *model, *file; /* file: in the tree, or NULL: xml written to the work directory */
    double t_end, dt;
    int n_algebraic;         /* local variables expected after H */
    const char *alg_name;    /* one of them, with its exact value alg_value at t_end, or NULL */
    double alg_value;
    const char *xml;
    /* with an input (export-fmu --input input): ME and CS with it 1 against bond simulate -p
     * input_equiv, and CS with it 0 up to t = 1, then 1 up to t = 2 (IDA restarted from a new
     * consistent start), its state and alg_name then state_after and alg_after */
    const char *input, *input_equiv, *state;
    double state_after, alg_after;
} DaeCase;

static void check_dae_case(const DaeCase *k)
{
    char fmu_path[512], dir[512], csv_path[512], path[700];
    snprintf(fmu_path, sizeof fmu_path, "%s/%s.fmu", work_dir, k->model);
    snprintf(dir, sizeof dir, "%s/%s", work_dir, k->model);
    char xml_path[512];
    snprintf(xml_path, sizeof xml_path, "%s/%s.xml", work_dir, k->model);
    if (k->xml) {
        FILE *f = fopen(xml_path, "w");
        CHECK(f != NULL && fputs(k->xml, f) >= 0 && fclose(f) == 0);
    }
    const char *model_path = k->file ? th_path(k->file) : xml_path;
    int status = run_shellf("'%s' export-fmu '%s' -o '%s' %s%s 2>/dev/null", bond_path, model_path,
                           fmu_path, k->input ? "--input " : "", k->input ? k->input : "");
    CHECK_MSG(status == 0, "%s: bond export-fmu of a DAE exit %d", k->model, status);
    if (status != 0) return;
    CHECK_MSG(unzip(fmu_path, dir) == 0, "%s: cannot unzip %s", k->model, fmu_path);
    const char *cc = getenv("BG_CC");
    CHECK_MSG(run_shellf("%s -std=c99 -pedantic -D_POSIX_C_SOURCE=200809L -Wall -Wextra -Wshadow "
                        "-Wstrict-prototypes -Wmissing-prototypes -Wformat=2 -Werror "
                        "-fsyntax-only -I'%s/sources' '%s/sources/fmu_runtime.c'",
                        cc && *cc ? cc : "cc", dir, dir) == 0,
              "%s: sources/fmu_runtime.c has warnings", k->model);
    snprintf(path, sizeof path, "%s/modelDescription.xml", dir);
    static Description d;
    if (check_description(path, &d, k->model) < 0) return;
    /* the algebraic unknowns: after H, local, continuous, calculated, no derivative, no state */
    const Var *h_var = find_var(&d, "H");
    CHECK_MSG(h_var != NULL, "%s: no H", k->model);
    if (!h_var) return;
    int n_alg = 0;
    for (int i = 0; i < d.n_vars; i++) {
        const Var *v = &d.vars[i];
        if (v->vr <= h_var->vr) continue;
        int is_state = 0;
        for (int s = 0; s < d.n_states; s++) is_state |= d.state_index[s] == i + 1;
        CHECK_MSG(!strcmp(v->causality, "local") && !strcmp(v->variability, "continuous") &&
                      !strcmp(v->initial, "calculated") && !v->derivative && !is_state &&
                      v->vr == h_var->vr + 1 + (unsigned)n_alg,
                  "%s: %s after H is not an algebraic unknown's local variable", k->model,
                  v->name);
        n_alg++;
    }
    CHECK_MSG(n_alg == k->n_algebraic, "%s: %d algebraic unknowns described, %d expected",
              k->model, n_alg, k->n_algebraic);

    snprintf(csv_path, sizeof csv_path, "%s/%s.csv", work_dir, k->model);
    /* rtol 1e-9: at 1e-11 (check_case's) bond simulate itself gives up on derivative causality
     * (IDA_TOO_MUCH_WORK near t = 0.06 in derivative_chain) */
    CHECK(run_shellf("'%s' simulate '%s' -t %g --dt %g --rtol 1e-9 --atol 1e-11 -q -o '%s' "
                    "2>/dev/null", bond_path, model_path, k->t_end, k->dt, csv_path) == 0);
    Csv ref;
    if (csv_read(csv_path, &ref) < 0) {
        th_fail(__FILE__, __LINE__, "%s: no reference CSV", k->model);
        return;
    }
    Fmu fmu;
    if (fmu_load(&fmu, dir, &d) < 0) {
        free(ref.values);
        return;
    }
    size_t n_values = (size_t)ref.n_rows * ref.n_cols;
    double *me = calloc(n_values, sizeof(double)), *me2 = calloc(n_values, sizeof(double));
    double *cs = calloc(n_values, sizeof(double));
    Log log = {0};
    Capture cap;
    capture_begin(&cap);
    const double h = 1e-3;
    const Var *alg = k->alg_name ? find_var(&d, k->alg_name) : NULL;
    double alg_me = NAN, alg_cs = NAN;
    fmi2Component c = start(&fmu, &d, fmi2ModelExchange, &log, NULL, 0, NULL, 0);
    if (c) {
        run_me(&fmu, c, &d, &ref, h, me);
        if (alg) fmu.GetReal(c, &alg->vr, 1, &alg_me);
        /* the directional derivatives (through the algebraic equations) against difference
         * quotients of the FMU itself */
        check_directional(&fmu, c, &d, k->model);
        CHECK(fmu.Terminate(c) == fmi2OK);
        fmu.FreeInstance(c);
    }
    c = start(&fmu, &d, fmi2ModelExchange, &log, NULL, 0, NULL, 0);
    if (c) {
        run_me(&fmu, c, &d, &ref, h / 2, me2);
        fmu.FreeInstance(c);
    }
    c = start(&fmu, &d, fmi2CoSimulation, &log, NULL, 0, NULL, 0);
    if (c) {
        run_cs(&fmu, c, &d, &ref, cs);
        if (alg) fmu.GetReal(c, &alg->vr, 1, &alg_cs);
        fmu.FreeInstance(c);
    }
    double *me_u = calloc(n_values, sizeof(double)), *cs_u = calloc(n_values, sizeof(double));
    Csv ref_u = {0};
    double state_cs = NAN, alg_switched = NAN;
    if (k->input) {
        c = start(&fmu, &d, fmi2ModelExchange, &log, NULL, 0, k->input, 1.0);
        if (c) {
            run_me(&fmu, c, &d, &ref, h, me_u);
            fmu.FreeInstance(c);
        }
        c = start(&fmu, &d, fmi2CoSimulation, &log, NULL, 0, k->input, 1.0);
        if (c) {
            run_cs(&fmu, c, &d, &ref, cs_u);
            fmu.FreeInstance(c);
        }
        const Var *in = find_var(&d, k->input), *st = find_var(&d, k->state);
        c = in && st && alg ? start(&fmu, &d, fmi2CoSimulation, &log, NULL, 0, NULL, 0) : NULL;
        if (c) {
            double one = 1;
            for (int s = 0; s < 200; s++) {
                if (s == 100) CHECK(fmu.SetReal(c, &in->vr, 1, &one) == fmi2OK);
                CHECK(fmu.DoStep(c, s * 0.01, 0.01, fmi2True) == fmi2OK);
            }
            fmu.GetReal(c, &st->vr, 1, &state_cs);
            fmu.GetReal(c, &alg->vr, 1, &alg_switched);
            fmu.FreeInstance(c);
        }
    }
    capture_end(&cap, k->model);
    CHECK_MSG(log.n_errors == 0, "%s: the FMU logged %d errors, the last: %s", k->model,
              log.n_errors, log.last);
    int col = 0;
    if (k->input) {
        char csv_u[600];
        snprintf(csv_u, sizeof csv_u, "%s/%s-u.csv", work_dir, k->model);
        CHECK(run_shellf("'%s' simulate '%s' -t %g --dt %g --rtol 1e-9 --atol 1e-11 -q -p %s -o '%s' "
                        "2>/dev/null", bond_path, model_path, k->t_end, k->dt, k->input_equiv,
                        csv_u) == 0);
        if (csv_read(csv_u, &ref_u) == 0 && ref_u.n_rows == ref.n_rows && ref_u.n_cols == ref.n_cols) {
            double e = worst(&ref_u, me_u, &col);
            CHECK_MSG(e < 1e-7, "%s: ME with %s = 1 vs bond simulate -p %s: %.3g in %s", k->model,
                      k->input, k->input_equiv, e, ref_u.names[col]);
            e = worst(&ref_u, cs_u, &col);
            CHECK_MSG(e < 1e-7, "%s: CS with %s = 1 vs bond simulate -p %s: %.3g in %s", k->model,
                      k->input, k->input_equiv, e, ref_u.names[col]);
        } else {
            th_fail(__FILE__, __LINE__, "%s: no reference CSV with the input", k->model);
        }
        /* IDA at rtol 1e-10 over 200 steps */
        CHECK_MSG(fabs(state_cs - k->state_after) < 1e-8 && fabs(alg_switched - k->alg_after) < 1e-8,
                  "%s: after the input's change at t = 1: %s %.17g (exact %.17g), %s %.17g (exact "
                  "%.17g)", k->model, k->state, state_cs, k->state_after, k->alg_name,
                  alg_switched, k->alg_after);
        fprintf(stderr, "    fmu %-16s (DAE) input changed at t = 1, CS at t = 2 vs exact: %s %.2g, "
                "%s %.2g\n", k->model, k->state, fabs(state_cs - k->state_after), k->alg_name,
                fabs(alg_switched - k->alg_after));
    }
    free(me_u);
    free(cs_u);
    free(ref_u.values);
    double e_me = worst(&ref, me2, &col);
    CHECK_MSG(e_me < 1e-7, "%s: ME (RK4, h = %g) vs bond simulate: %.3g in %s", k->model, h / 2,
              e_me, ref.names[col]);
    double rk4 = 0;
    for (size_t i = 0; i < n_values; i++)
        if (!isnan(me[i])) rk4 = fmax(rk4, fabs(me[i] - me2[i]) / (1 + fabs(me2[i])));
    CHECK_MSG(rk4 < 1e-7, "%s: RK4 at h and h/2 differ by %.3g", k->model, rk4);
    double e_cs = worst(&ref, cs, &col);
    CHECK_MSG(e_cs < 1e-7, "%s: CS (fmi2DoStep 0.01) vs bond simulate: %.3g in %s", k->model,
              e_cs, ref.names[col]);
    /* at least one column compared (the states or H) */
    int compared = 0;
    for (int cc_ = 1; cc_ < ref.n_cols; cc_++) compared += !isnan(cs[ref.n_cols + cc_]);
    CHECK_MSG(compared > 0, "%s: no column of bond simulate is an FMU variable", k->model);
    if (k->alg_name) {
        CHECK_MSG(alg != NULL, "%s: no local variable %s", k->model, k->alg_name);
        /* ME: Newton's 1e-10 relative step on RK4's state (its error measured above); CS:
         * IDA at rtol 1e-10 */
        CHECK_MSG(fabs(alg_me - k->alg_value) < 1e-9 && fabs(alg_cs - k->alg_value) < 1e-8,
                  "%s: %s is %.17g (ME), %.17g (CS), not %.17g", k->model, k->alg_name, alg_me,
                  alg_cs, k->alg_value);
    }
    fprintf(stderr, "    fmu %-16s (DAE) ME vs simulate %.2g, RK4 h/h2 %.2g, CS vs simulate %.2g, "
            "algebraic unknown vs exact: ME %.2g, CS %.2g\n", k->model, e_me, rk4, e_cs,
            k->alg_name ? fabs(alg_me - k->alg_value) : 0.0,
            k->alg_name ? fabs(alg_cs - k->alg_value) : 0.0);
    free(me);
    free(me2);
    free(cs);
    free(ref.values);
}

static void check_dae(void)
{
    /* the ladder with a capacitor in series: the same algebraic loop, and a state. The loop
     * is the resistance 1 + 2 * 3 / (2 + 3) = 2.2 in series with C = 0.5: q = C u (1 -
     * exp(-t / 1.1)), and flow(b3), the current, exp(-t / 1.1) / 2.2 */
    static const char ladder_c[] =
        "<?xml version=\"1.0\"?>\n<bondgraph name=\"ladder_c\">\n"
        "  <parameter name=\"V\" value=\"1\"/>\n"
        "  <Se id=\"u1\" effort=\"V\"/>\n  <one id=\"j1\"/>\n"
        "  <R id=\"r1\" resistance=\"1\"/>\n  <C id=\"c1\" capacitance=\"0.5\"/>\n"
        "  <zero id=\"j0\"/>\n  <R id=\"r2\" resistance=\"2\"/>\n"
        "  <R id=\"r3\" resistance=\"3\"/>\n"
        "  <bond id=\"b1\" from=\"u1\" to=\"j1\"/>\n  <bond id=\"b2\" from=\"j1\" to=\"r1\"/>\n"
        "  <bond id=\"b6\" from=\"j1\" to=\"c1\"/>\n  <bond id=\"b3\" from=\"j1\" to=\"j0\"/>\n"
        "  <bond id=\"b4\" from=\"j0\" to=\"r2\"/>\n  <bond id=\"b5\" from=\"j0\" to=\"r3\"/>\n"
        "</bondgraph>\n";
    /* the input's change at t = 1, from V = 1 to 2: q(1) = C (1 - exp(-1 / 1.1)), then
     * q(2) = 2 C + (q(1) - 2 C) exp(-1 / 1.1) and the current (2 - q(2) / C) / 2.2 */
    const double decay = exp(-1 / 1.1), q1 = 0.5 * (1 - decay), q2 = 1 + (q1 - 1) * decay;
    /* algebraic_ladder's flow(b3), the current through r1: u1 / (r1 + r2 r3 / (r2 + r3)) */
    const DaeCase cases[] = {
        {"algebraic_ladder", "tests/models/algebraic_ladder.xml", 1, 0.1, 1, "flow(b3)", 5.0 / 11,
         NULL, NULL, NULL, NULL, 0, 0},
        {"ladder_c", NULL, 3, 0.5, 1, "flow(b3)", exp(-3 / 1.1) / 2.2, ladder_c, "u1", "V=2",
         "c1", q2, (2 - q2 / 0.5) / 2.2},
        {"derivative_chain", "tests/models/derivative_chain.xml", 2, 0.25, 0, NULL, 0, NULL,
         NULL, NULL, NULL, 0, 0},
        {"derivative_two_i", "tests/models/derivative_two_i.xml", 2, 0.25, 0, NULL, 0, NULL,
         NULL, NULL, NULL, 0, 0},
        {"compose_rigid", "tests/models/compose_rigid.xml", 2, 0.25, 0, NULL, 0, NULL,
         NULL, NULL, NULL, 0, 0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) check_dae_case(&cases[i]);
}

/* The usage errors, and the same model exported twice gives the same GUID. */
static void check_command(void)
{
    CHECK(run_shellf("'%s' export-fmu '%s' 2>/dev/null", bond_path, th_path("tests/models/rlc.xml")) == 2);
    CHECK(run_shellf("'%s' export-fmu '%s' -o '%s/x.zip' 2>/dev/null", bond_path,
                    th_path("tests/models/rlc.xml"), work_dir) == 2);
    CHECK(run_shellf("'%s' export-fmu '%s' -o '%s/x.fmu' --input nosuch 2>/dev/null", bond_path,
                    th_path("tests/models/rlc.xml"), work_dir) == 1);
    /* a compiler that fails: exit 1, and the message says so */
    CHECK(run_shellf("BG_CC=false '%s' export-fmu '%s' -o '%s/x.fmu' 2>'%s/cc.err'", bond_path,
                    th_path("tests/models/rlc.xml"), work_dir, work_dir) == 1);
    char path[400];
    snprintf(path, sizeof path, "%s/cc.err", work_dir);
    char *text = read_whole_file(path, NULL);
    CHECK_MSG(text && strstr(text, "compiler 'false' failed"), "BG_CC=false: %s", text ? text : "");
    free(text);
}

static int can_export(void)
{
    const char *cc = getenv("BG_CC");
    if (run_shellf("%s -print-file-name=libsundials_ida.a 2>/dev/null | grep -q '^/'",
                  cc && *cc ? cc : "cc") != 0) {
        fprintf(stderr, "  note: [fmu] no C compiler or no static SUNDIALS (libsundials_ida.a): "
                        "bond export-fmu is not tested\n");
        return 0;
    }
    return 1;
}

void suite_fmu(void)
{
    CHECK(quarter_car_text(quarter_car_switched, sizeof quarter_car_switched, 1, "0.01") > 0);
    bond_path = getenv("BG_BOND");
    if (!bond_path || !*bond_path || access(bond_path, X_OK) != 0) {
        th_fail(__FILE__, __LINE__, "BG_BOND is not an executable: run the tests with `make check`");
        return;
    }
    if (!can_export()) return;
    snprintf(work_dir, sizeof work_dir, "/tmp/bond-fmu-test-XXXXXX");
    if (!mkdtemp(work_dir)) {
        th_fail(__FILE__, __LINE__, "cannot make a temporary directory");
        return;
    }
    check_command();
    static const Case cases[] = {
        {"fig4", "graphs/fig4.xml", "fig4", NULL, 5, 0.5, "m", 6, NULL, NULL},
        {"rlc", "tests/models/rlc.xml", "rlc", "--input source", 1, 0.1, "Rs", 6, "source", "V=6"},
        {"msd", "tests/models/msd.xml", "msd", NULL, 3, 0.25, "x0", 0.2, NULL, NULL},
        {"dcmotor", "tests/models/dcmotor.xml", "dcmotor", NULL, 2, 0.25, "K", 0.02, NULL, NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) check_case(&cases[i]);
    check_events();
    check_dae();
    if (run_shellf("rm -rf '%s'", work_dir) != 0) th_fail(__FILE__, __LINE__, "cannot remove %s", work_dir);
}
