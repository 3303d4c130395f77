/* Helpers shared by several test files: diagnostics printing, recording the rows of a
 * simulation, and the snakeboard plumbing common to tests/test_fig2.c and tests/test_fig3.c.
 * Everything is `static inline`, so a file that includes this header and uses only part of it
 * gets no unused-function warning, and the Makefile needs no extra object. */
#ifndef BG_TEST_SUPPORT_H
#define BG_TEST_SUPPORT_H

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <dirent.h>
#include <sys/wait.h>
#include <unistd.h>

#include "../libbond/bond.h"
#include "harness.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* ---- Files and commands ---------------------------------------------------------------------- */

/* The whole file at path, NUL-terminated (binary files too: *size, when size is not NULL, is
 * its length); streams as well, whose size is not known ahead. NULL when it cannot be read or
 * memory runs out. Free with free(). */
static inline char *read_whole_file(const char *path, size_t *size)
{
    FILE *file = fopen(path, "rb");
    if (!file) return NULL;
    size_t length = 0, capacity = 4096;
    char *text = malloc(capacity);
    while (text) {
        length += fread(text + length, 1, capacity - length - 1, file);
        if (length < capacity - 1) break;
        char *grown = realloc(text, capacity * 2);
        if (!grown) {
            free(text);
            text = NULL;
            break;
        }
        text = grown;
        capacity *= 2;
    }
    int failed = ferror(file);
    fclose(file);
    if (text && failed) {
        free(text);
        text = NULL;
    }
    if (text) text[length] = '\0';
    if (text && size) *size = length;
    return text;
}

/* Runs a shell command written as printf writes (at most 8 KiB): its exit status, or -1 when it
 * did not exit (a signal) or did not start. */
static inline int run_shellf(const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 1, 2)))
#endif
    ;
static inline int run_shellf(const char *fmt, ...)
{
    char command[8192];
    va_list args;
    va_start(args, fmt);
    int n = vsnprintf(command, sizeof command, fmt, args);
    va_end(args);
    if (n < 0 || (size_t)n >= sizeof command) return -1;
    int status = system(command);
    return status != -1 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

/* ---- The quarter car ------------------------------------------------------------------------ */

/* The quarter car of tests/test_events.c: wheel (mu, tyre kt) and body (ms, spring ks, damper cs)
 * over a road table, a 5 cm bump ramped up over [0.3, 0.35] and down over [0.55, 0.6] (4
 * breakpoints in t). with_signal adds a signal s = if(pu > 0, sat(xu, -band, band), step(t - 1))
 * to the road's effort (switches that are state events); pu_init, when not NULL, is the
 * wheel's initial momentum. Into out; the text's length, or -1 when it does not fit. */
static inline int quarter_car_text(char *out, size_t size, int with_signal, const char *pu_init)
{
    char init[64] = "";
    if (pu_init) snprintf(init, sizeof init, " init=\"%s\"", pu_init);
    int n = snprintf(
        out, size,
        "<bondgraph>\n"
        "  <parameter name=\"ms\" value=\"250\"/>\n"
        "  <parameter name=\"mu\" value=\"35\"/>\n"
        "  <parameter name=\"ks\" value=\"16000\"/>\n"
        "  <parameter name=\"cs\" value=\"1000\"/>\n"
        "  <parameter name=\"kt\" value=\"160000\"/>\n"
        "%s"
        "  <table name=\"road\" points=\"0 0  0.3 0  0.35 0.05  0.55 0.05  0.6 0  3 0\"/>\n"
        "%s"
        "  <Se id=\"road\" effort=\"kt*table(road, t)%s\"/>\n"
        "  <one id=\"ju\"/>\n"
        "  <I id=\"wheel\" inertance=\"mu\" state=\"pu\"%s/>\n"
        "  <C id=\"tyre\" capacitance=\"1/kt\" state=\"xu\"/>\n"
        "  <zero id=\"z\"/>\n"
        "  <one id=\"jrel\"/>\n"
        "  <C id=\"spring\" capacitance=\"1/ks\" state=\"qs\"/>\n"
        "  <R id=\"damper\" resistance=\"cs\"/>\n"
        "  <one id=\"js\"/>\n"
        "  <I id=\"body\" inertance=\"ms\" state=\"ps\"/>\n"
        "  <bond id=\"b1\" from=\"road\" to=\"ju\"/>\n"
        "  <bond id=\"b2\" from=\"ju\" to=\"wheel\"/>\n"
        "  <bond id=\"b3\" from=\"ju\" to=\"tyre\"/>\n"
        "  <bond id=\"b4\" from=\"ju\" to=\"z\"/>\n"
        "  <bond id=\"b5\" from=\"z\" to=\"js\"/>\n"
        "  <bond id=\"b6\" from=\"js\" to=\"body\"/>\n"
        "  <bond id=\"b7\" from=\"z\" to=\"jrel\"/>\n"
        "  <bond id=\"b8\" from=\"jrel\" to=\"spring\"/>\n"
        "  <bond id=\"b9\" from=\"jrel\" to=\"damper\"/>\n"
        "</bondgraph>\n",
        with_signal ? "  <parameter name=\"band\" value=\"ks/1.6e6\"/>\n" : "",
        with_signal ? "  <signal name=\"s\" value=\"if(pu > 0, sat(xu, -band, band), step(t - 1))\"/>\n"
                    : "",
        with_signal ? " + s" : "", init);
    return n >= 0 && (size_t)n < size ? n : -1;
}

/* ---- Diagnostics ----------------------------------------------------------------------------- */

/* Every diagnostic of diags (which may be NULL) on stderr, one indented line each. */
static inline void print_diags(const BgDiags *diags)
{
    char text[1200];
    for (int i = 0; diags && i < bg_diags_count(diags); i++) {
        bg_diag_format(bg_diags_get(diags, i), text, sizeof text);
        fprintf(stderr, "    %s\n", text);
    }
}

/* ---- Recording the rows of a run ------------------------------------------------------------- */

typedef struct {
    int n_columns, n_rows, capacity;
    double *data; /* n_rows * n_columns */
    int failed;   /* out of memory or a row of the wrong width */
} Rows;

/* A BgSimOptions.on_row callback; user is a Rows whose n_columns is set. */
static inline int record_row(void *user, const double *row, int n_columns)
{
    Rows *rows = user;
    if (n_columns != rows->n_columns) {
        rows->failed = 1;
        return 1;
    }
    if (rows->n_rows == rows->capacity) {
        int capacity = rows->capacity ? 2 * rows->capacity : 1024;
        double *data = realloc(rows->data, (size_t)capacity * (size_t)n_columns * sizeof *data);
        if (!data) {
            rows->failed = 1;
            return 1;
        }
        rows->data = data;
        rows->capacity = capacity;
    }
    memcpy(rows->data + (size_t)rows->n_rows * (size_t)n_columns, row,
           (size_t)n_columns * sizeof *row);
    rows->n_rows++;
    return 0;
}

static inline double rows_cell(const Rows *rows, int row, int col)
{
    return rows->data[(size_t)row * (size_t)rows->n_columns + (size_t)col];
}

/* Simulates model to t_end with output interval dt at the given tolerances, every row into
 * rows (cleared first; free rows->data afterwards). No check: the callers check the status and
 * the rows as they need. stats may be NULL. */
static inline BgStatus simulate_rows(const BgModel *model, double t_end, double dt, double rtol,
                                     double atol, Rows *rows, BgSimStats *stats, BgDiags *diags)
{
    BgSimOptions options;
    bg_sim_options_init(&options);
    options.t_end = t_end;
    options.dt = dt;
    options.rtol = rtol;
    options.atol = atol;
    options.on_row = record_row;
    options.user = rows;
    memset(rows, 0, sizeof *rows);
    rows->n_columns = bg_model_n_columns(model);
    return bg_simulate(model, &options, stats, diags);
}

/* ---- Comparing runs -------------------------------------------------------------------------- */

/* Largest |a - b| over a run, for one check per quantity (failing rows are named). */
typedef struct {
    double worst, t, got, want;
} Worst;

static inline void worst_add(Worst *w, double t, double got, double want)
{
    double d = fabs(got - want);
    if (isnan(d)) d = INFINITY;
    if (d > w->worst) {
        w->worst = d;
        w->t = t;
        w->got = got;
        w->want = want;
    }
}

/* xorshift64*: with a fixed seed in *state, every run draws the same points. */
static inline double xorshift_uniform(uint64_t *state, double lo, double hi)
{
    *state ^= *state >> 12;
    *state ^= *state << 25;
    *state ^= *state >> 27;
    uint64_t bits = *state * 0x2545F4914F6CDD1Du;
    return lo + (hi - lo) * ((double)(bits >> 11) / 9007199254740992.0);
}

/* ---- Lines of a text ------------------------------------------------------------------------ */

/* The line (1 for the first) of the one place where marker occurs in text, so that a test
 * names the object whose line it expects instead of counting lines by hand; -1 when marker
 * does not occur or occurs twice, which no line a loader gives can equal. */
static inline int line_of_marker(const char *text, const char *marker)
{
    const char *at = strstr(text, marker);
    if (!at || strstr(at + 1, marker)) return -1;
    int line = 1;
    for (const char *c = text; c < at; c++) line += *c == '\n';
    return line;
}

/* ---- The snakeboard files (graphs/fig2.xml, graphs/fig3.xml) ------------------------------------
 * Both files have the same parameters, inputs and eight states (in an order of each file's
 * own: state_names). tag ("fig2", "fig3") starts every failure message. */

enum { SNAKE_N_S = 8 };

typedef struct {
    double m, r, Jt, Jw, A1, w1, ph1, A2, w2, ph2;
} SnakeBody;

static inline double snake_u1(const SnakeBody *b, double t)
{
    return b->A1 * sin(b->w1 * t + b->ph1);
}
static inline double snake_u2(const SnakeBody *b, double t)
{
    return b->A2 * sin(b->w2 * t + b->ph2);
}
static inline double snake_beta(const SnakeBody *b, double phi)
{
    return sqrt(b->m * b->r * b->r - b->Jt * sin(phi) * sin(phi));
}

/* The note's rates of one basis; scale as in the files (may be NULL). */
typedef void (*SnakeRates)(const SnakeBody *b, double t, const double *s, double *rate,
                           double *scale);

/* One classical RK4 step of the note's rates. */
static inline void snake_rk4_step(SnakeRates rates, const SnakeBody *b, double t, double h,
                                  double *s)
{
    double k1[SNAKE_N_S], k2[SNAKE_N_S], k3[SNAKE_N_S], k4[SNAKE_N_S], tmp[SNAKE_N_S];
    rates(b, t, s, k1, NULL);
    for (int i = 0; i < SNAKE_N_S; i++) tmp[i] = s[i] + h / 2 * k1[i];
    rates(b, t + h / 2, tmp, k2, NULL);
    for (int i = 0; i < SNAKE_N_S; i++) tmp[i] = s[i] + h / 2 * k2[i];
    rates(b, t + h / 2, tmp, k3, NULL);
    for (int i = 0; i < SNAKE_N_S; i++) tmp[i] = s[i] + h * k3[i];
    rates(b, t + h, tmp, k4, NULL);
    for (int i = 0; i < SNAKE_N_S; i++) s[i] += h / 6 * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
}

/* A body as BgSetting overrides, every parameter given so that nothing rests on the file's
 * defaults (those are checked separately). Returns the number written (10). */
static inline int snake_body_settings(const SnakeBody *b, BgSetting *out)
{
    const BgSetting list[] = {{"m", b->m},   {"r", b->r},   {"Jt", b->Jt},   {"Jw", b->Jw},
                              {"A1", b->A1}, {"w1", b->w1}, {"ph1", b->ph1}, {"A2", b->A2},
                              {"w2", b->w2}, {"ph2", b->ph2}};
    int n = (int)(sizeof list / sizeof list[0]);
    memcpy(out, list, sizeof list);
    return n;
}

/* Loads the file at th_path(relative), assigns causality and builds the system: one check
 * each. On failure prints the diagnostics; *graph is set either way (free both). */
static inline BgSystem *snake_load(const char *tag, const char *relative, BgGraph **graph,
                                   BgDiags *diags)
{
    *graph = bg_graph_load(th_path(relative), diags);
    CHECK_MSG(*graph != NULL, "%s: load failed", tag);
    BgSystem *system = NULL;
    if (*graph) {
        BgStatus status = bg_graph_assign_causality(*graph, diags);
        CHECK_MSG(status == BG_OK, "%s: causality returned %s", tag, bg_status_message(status));
        system = bg_system_build(*graph, diags);
        CHECK_MSG(system != NULL, "%s: bg_system_build failed", tag);
    }
    if (!system) print_diags(diags);
    return system;
}

/* Column indices of a model; a missing one is reported as a failure and makes the lookup
 * return 0 (found ones are not counted as passes: the lookups repeat for every model). */
typedef struct {
    int t, state[SNAKE_N_S], u1, u2, beta, y1, y2, H;
} SnakeColumns;

static inline int snake_find_columns(const char *tag, const char *const state_names[SNAKE_N_S],
                                     const BgModel *model, SnakeColumns *c)
{
    int ok = 1;
    const char *names[] = {"t", "u1", "u2", "beta", "y1", "y2", "H"};
    int *slots[] = {&c->t, &c->u1, &c->u2, &c->beta, &c->y1, &c->y2, &c->H};
    for (int i = 0; i < 7; i++) {
        *slots[i] = bg_model_column_index(model, names[i]);
        if (*slots[i] < 0) th_fail(__FILE__, __LINE__, "%s: no column '%s'", tag, names[i]);
        ok &= *slots[i] >= 0;
    }
    for (int i = 0; i < SNAKE_N_S; i++) {
        c->state[i] = bg_model_column_index(model, state_names[i]);
        if (c->state[i] < 0) th_fail(__FILE__, __LINE__, "%s: no column '%s'", tag, state_names[i]);
        ok &= c->state[i] >= 0;
    }
    return ok;
}

/* The model's state vector index of each reference state (failures as above). */
static inline int snake_find_states(const char *tag, const char *const state_names[SNAKE_N_S],
                                    const BgModel *model, int index[SNAKE_N_S])
{
    int ok = 1;
    for (int i = 0; i < SNAKE_N_S; i++) {
        index[i] = bg_model_state_index(model, state_names[i]);
        if (index[i] < 0) th_fail(__FILE__, __LINE__, "%s: no state '%s'", tag, state_names[i]);
        ok &= index[i] >= 0;
    }
    return ok;
}

/* Compiles with the body's parameters followed by extra ones (at most 22), and inits: one
 * check. */
static inline BgModel *snake_compile(const char *tag, const BgSystem *system, const SnakeBody *b,
                                     const BgSetting *extra, int n_extra, const BgSetting *inits,
                                     int n_inits, BgDiags *diags)
{
    BgSetting params[32];
    int n = snake_body_settings(b, params);
    for (int i = 0; i < n_extra; i++) params[n++] = extra[i];
    BgModel *model = bg_model_compile(system, params, n, inits, n_inits, diags);
    CHECK_MSG(model != NULL, "%s: bg_model_compile failed", tag);
    if (!model) print_diags(diags);
    return model;
}

/* Simulates to t_end, rows every dt: three checks (status, rows recorded, row count). Returns
 * BG_OK only when all three hold. */
static inline BgStatus snake_simulate(const char *tag, const BgModel *model, double t_end,
                                      double dt, Rows *rows, BgDiags *diags)
{
    /* See tests/test_sim.c: at these tolerances the global error of the O(1) states over a
     * 20 s run stays near 1e-8, so trajectories are compared to 1e-6. */
    BgStatus status = simulate_rows(model, t_end, dt, 1e-10, 1e-12, rows, NULL, diags);
    CHECK_MSG(status == BG_OK, "%s: bg_simulate returned %s", tag, bg_status_message(status));
    CHECK_MSG(!rows->failed, "%s: rows not recorded", tag);
    int want = (int)lround(t_end / dt) + 1;
    CHECK_MSG(rows->n_rows == want, "%s: %d rows, expected %d", tag, rows->n_rows, want);
    if (status != BG_OK) print_diags(diags);
    return rows->failed || rows->n_rows != want ? BG_ERR_SOLVER : status;
}

/* The file's defaults: the shared interface's parameters (the note's body and graphs/fig2.xml's
 * inputs, from rest at the origin) and its CSV columns: t, the states in the order alpha1 alpha2
 * alpha3 x y theta psi phi, then u1 u2 beta y1 y2, H. */
static inline void snake_check_defaults(const char *tag, const BgSystem *system, BgDiags *diags)
{
    BgModel *model = bg_model_compile(system, NULL, 0, NULL, 0, diags);
    CHECK(model != NULL);
    if (!model) {
        print_diags(diags);
        return;
    }
    static const BgSetting want[] = {{"m", 4},      {"r", 0.5},      {"Jt", 0.2},    {"Jw", 0.05},
                                     {"A1", 0.2},   {"w1", 1},       {"ph1", M_PI / 2},
                                     {"A2", 0.02},  {"w2", 1.5},     {"ph2", M_PI / 2},
                                     {"x0", 0},     {"y0", 0},       {"theta0", 0},
                                     {"psi0", 0},   {"phi0", 0},     {"a1_0", 0},
                                     {"a2_0", 0},   {"a3_0", 0}};
    for (size_t i = 0; i < sizeof want / sizeof want[0]; i++) {
        double value = NAN;
        CHECK_MSG(bg_model_param(model, want[i].name, &value) == 0, "%s: no parameter %s",
                  tag, want[i].name);
        CHECK_MSG(fabs(value - want[i].value) <= 1e-15, "%s: parameter %s = %.17g, want %.17g",
                  tag, want[i].name, value, want[i].value);
    }
    /* from rest at the origin */
    const double *start = bg_model_initial_state(model);
    CHECK(bg_model_n_states(model) == SNAKE_N_S);
    for (int i = 0; start && i < bg_model_n_states(model); i++) CHECK_NEAR(start[i], 0.0, 0.0);

    /* the CSV columns of the shared interface */
    static const char *const columns[] = {"t",     "alpha1", "alpha2", "alpha3", "x",  "y",
                                          "theta", "psi",    "phi",    "u1",     "u2", "beta",
                                          "y1",    "y2",     "H",      "P_supply", "P_diss", "E_err"};
    int n_columns = (int)(sizeof columns / sizeof columns[0]);
    CHECK(bg_model_n_columns(model) == n_columns);
    for (int i = 0; i < n_columns && i < bg_model_n_columns(model); i++)
        CHECK_STR(bg_model_column_name(model, i), columns[i]);
    bg_model_free(model);
}


/* A counting allocator for bg_set_allocator (user: a CountingAlloc): fails call number fail_at
 * (none when -1) and keeps the number of live blocks, so a test can prove that every failure
 * path gives back what it took. */
typedef struct {
    long calls, fail_at, live;
} CountingAlloc;

static inline void *counting_alloc(void *user, void *ptr, size_t size)
{
    CountingAlloc *counter = user;
    if (size == 0) {
        if (ptr) counter->live--;
        free(ptr);
        return NULL;
    }
    if (++counter->calls == counter->fail_at) return NULL;
    void *result = realloc(ptr, size);
    if (result && !ptr) counter->live++;
    return result;
}

/* An environment variable set for a while and put back afterwards. */
typedef struct {
    const char *name;
    char *saved; /* NULL when it was unset */
} SavedEnv;

static inline SavedEnv env_set(const char *name, const char *value)
{
    const char *old = getenv(name);
    SavedEnv saved = {name, old ? strdup(old) : NULL};
    if (value)
        setenv(name, value, 1);
    else
        unsetenv(name);
    return saved;
}

static inline void env_restore(SavedEnv *saved)
{
    if (saved->saved)
        setenv(saved->name, saved->saved, 1);
    else
        unsetenv(saved->name);
    free(saved->saved);
    saved->saved = NULL;
}

/* Removes a directory of plain files (a test's temporary cache). */
static inline void remove_dir(const char *path)
{
    DIR *dir = opendir(path);
    if (!dir) return;
    char file[4096];
    for (struct dirent *entry; (entry = readdir(dir));) {
        if (strcmp(entry->d_name, ".") == 0 || strcmp(entry->d_name, "..") == 0) continue;
        if (snprintf(file, sizeof file, "%.3800s/%s", path, entry->d_name) < (int)sizeof file)
            unlink(file);
    }
    closedir(dir);
    rmdir(path);
}

/* A chain of stages as text (caller frees): stage i is a 1-junction v_i with a mass M_i and a
 * damper D_i, then a 0-junction s_i with a spring K_i leading on to v_{i+1}, driven by sin(t).
 * With every mass and spring in integral causality. kind 0: linear; 1: a hardening spring
 * and a cubic damper (Jacobian entries that vary); 2: cubic dampers given by their flow law only, in
 * a causality that needs the effort (an algebraic unknown per stage: a DAE). */
static inline char *stage_chain_text(int stages, int kind)
{
    size_t cap = (size_t)stages * 640 + 1024, used = 0;
    char *text = malloc(cap);
    used += (size_t)snprintf(text + used, cap - used,
                             "<bondgraph><parameter name='m' value='1.5'/><parameter name='k' value='2'/>"
                             "<parameter name='k3' value='0.25'/><parameter name='c' value='0.3'/>"
                             "<Se id='F' effort='sin(t)'/><bond id='in' from='F' to='v0'/>\n");
    for (int i = 0; i < stages; i++) {
        char spring[128], damper[96];
        if (kind == 1) snprintf(spring, sizeof spring, "energy='k*K%d^2/2 + k3*K%d^4/4'", i, i);
        else snprintf(spring, sizeof spring, "capacitance='1/k'");
        snprintf(damper, sizeof damper, "%s", kind == 0 ? "resistance='c'"
                                              : kind == 1 ? "effort='c*f + c*f^3'" : "flow='e/c + e^3'");
        used += (size_t)snprintf(text + used, cap - used,
            "<one id='v%d'/><I id='M%d' inertance='m'/><R id='D%d' %s/>"
            "<bond id='bm%d' from='v%d' to='M%d'/><bond id='bd%d' from='v%d' to='D%d'/>"
            "<bond id='bs%d' from='v%d' to='s%d'/>"
            "<zero id='s%d'/><C id='K%d' %s/><bond id='bk%d' from='s%d' to='K%d'/>",
            i, i, i, damper, i, i, i, i, i, i, i, i, i, i, i, spring, i, i, i);
        if (i + 1 < stages)
            used += (size_t)snprintf(text + used, cap - used, "<bond id='bn%d' from='s%d' to='v%d'/>\n",
                                     i, i, i + 1);
    }
    snprintf(text + used, cap - used, "</bondgraph>\n");
    return text;
}

/* ---- The benchmark chain ------------------------------------------------------------------ */

/* The chain of chain.md with N stages (L = 1, R = 0.5, C = 1, R_L = 1) as text into buffer. */
static inline void chain_text(int n, char *text, size_t size)
{
    size_t used = (size_t)snprintf(
        text, size,
        "<bondgraph><parameter name=\"L\" value=\"1\"/><parameter name=\"R\" value=\"0.5\"/>"
        "<parameter name=\"C\" value=\"1\"/><parameter name=\"RL\" value=\"1\"/>"
        "<Se id=\"Se\" effort=\"1\"/><R id=\"RL\" resistance=\"RL\"/>"
        "<bond id=\"s\" from=\"Se\" to=\"J1_1\"/><bond id=\"l\" from=\"J0_%d\" to=\"RL\"/>",
        n);
    for (int k = 1; k <= n; k++) {
        used += (size_t)snprintf(
            text + used, size - used,
            "<one id=\"J1_%d\"/><I id=\"I_%d\" inertance=\"L\" state=\"p_%d\"/>"
            "<R id=\"R_%d\" resistance=\"R\"/><zero id=\"J0_%d\"/>"
            "<C id=\"C_%d\" capacitance=\"C\" state=\"q_%d\"/>"
            "<bond id=\"i%d\" from=\"J1_%d\" to=\"I_%d\"/><bond id=\"r%d\" from=\"J1_%d\" "
            "to=\"R_%d\"/><bond id=\"j%d\" from=\"J1_%d\" to=\"J0_%d\"/>"
            "<bond id=\"c%d\" from=\"J0_%d\" to=\"C_%d\"/>",
            k, k, k, k, k, k, k, k, k, k, k, k, k, k, k, k, k, k, k);
        if (k < n)
            used += (size_t)snprintf(text + used, size - used,
                                     "<bond id=\"n%d\" from=\"J0_%d\" to=\"J1_%d\"/>", k, k, k + 1);
    }
    snprintf(text + used, size - used, "</bondgraph>");
}


/* ---- A JSON reader for checking what the commands print ------------------------------------- */

static inline int json_skip(const char **p);

static inline void json_space(const char **p)
{
    while (**p == ' ' || **p == '\n' || **p == '\t' || **p == '\r') (*p)++;
}

static inline int json_skip_string(const char **p)
{
    if (**p != '"') return -1;
    for ((*p)++; **p != '"'; (*p)++) {
        if ((unsigned char)**p < 0x20) return -1;
        if (**p == '\\' && !*++*p) return -1;
    }
    (*p)++;
    return 0;
}

static inline int json_skip_list(const char **p, char close, int with_keys)
{
    (*p)++;
    json_space(p);
    if (**p == close) return (*p)++, 0;
    for (;;) {
        if (with_keys) {
            json_space(p);
            if (json_skip_string(p) < 0) return -1;
            json_space(p);
            if (*(*p)++ != ':') return -1;
        }
        if (json_skip(p) < 0) return -1;
        json_space(p);
        char next = *(*p)++;
        if (next == close) return 0;
        if (next != ',') return -1;
    }
}

/* Skips one value (RFC 8259's grammar, no more): 0 with *p after it, or -1. */
static inline int json_skip(const char **p)
{
    json_space(p);
    if (**p == '{') return json_skip_list(p, '}', 1);
    if (**p == '[') return json_skip_list(p, ']', 0);
    if (**p == '"') return json_skip_string(p);
    static const char *const words[] = {"true", "false", "null"};
    for (int i = 0; i < 3; i++)
        if (strncmp(*p, words[i], strlen(words[i])) == 0) return *p += strlen(words[i]), 0;
    if (!(**p == '-' || (**p >= '0' && **p <= '9'))) return -1;
    char *end;
    strtod(*p, &end);
    if (end == *p) return -1;
    *p = end;
    return 0;
}

/* 1 if text is one JSON value and nothing else but space. */
static inline int json_valid(const char *text)
{
    const char *p = text;
    if (json_skip(&p) < 0) return 0;
    json_space(&p);
    return *p == '\0';
}

#endif
