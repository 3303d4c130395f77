/* The compiled model's native kernels (compile.c, built with native.c) against its tapes: every
 * bundled and test model that compiles is compiled twice, once with BG_NATIVE=0 (tapes only)
 * and once with native code, and the two must give the same bits for the rates, the explicit
 * residual y' - f, the Jacobian entries and the DAE residual and Jacobian, with the same
 * status, at many random points (a NaN matches any NaN, see native.h). A full simulation of a
 * few models must then give the same rows bit for bit, since IDA sees the same numbers.
 * Native code must be used wherever it can be (a bound model under the size cap; BG_NATIVE=1
 * compiles it at the first compile, the default at the second), and a model
 * without a usable cache directory (no HOME, a HOME that cannot be written) must fall back to
 * its tapes and still simulate.
 *
 * The cache is a fresh mkdtemp directory, removed at the end: the suite never relies on a warm
 * one. Where no compiler exists the comparisons are skipped with a note. */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../libbond/internal.h"
#include "harness.h"
#include "support.h"

static uint64_t rng = 0x243f6a8885a308d3ull;

static double uniform(double lo, double hi)
{
    return xorshift_uniform(&rng, lo, hi);
}

static int same_bits(double a, double b)
{
    if (a != a && b != b) return 1;
    return memcmp(&a, &b, sizeof a) == 0;
}

/* Compiles system with native code off or compiled at once (BG_NATIVE set around the call). */
static BgModel *compile_with(const BgSystem *system, int native, BgDiags *diags)
{
    SavedEnv saved = env_set("BG_NATIVE", native ? "1" : "0");
    BgModel *model = bg_model_compile(system, NULL, 0, NULL, 0, diags);
    env_restore(&saved);
    return model;
}

/* Counts outputs whose bits differ, naming the first. */
static int compare(const char *file, const char *what, const double *tape, const double *native,
                   int n, int tape_status, int native_status)
{
    int differ = 0;
    for (int i = 0; i < n; i++)
        if (!same_bits(tape[i], native[i]) && differ++ == 0)
            th_fail(__FILE__, __LINE__, "%s: %s[%d]: tape %a, native %a", file, what, i, tape[i],
                    native[i]);
    if (tape_status != native_status) {
        th_fail(__FILE__, __LINE__, "%s: %s: tape returns %d, native %d", file, what,
                tape_status, native_status);
        differ++;
    }
    return differ;
}

enum { N_POINTS = 400 };

/* Every evaluation the solver makes, on both models, at random points near the start. */
static int compare_points(const char *file, const BgModel *tape, const BgModel *native)
{
    int n = tape->n_unknowns;
    int nnz = tape->explicit_ode ? tape->jac_nnz : tape->dae_nnz;
    size_t vector = ((size_t)n + 1) * sizeof(double), entries = ((size_t)nnz + 1) * sizeof(double);
    double *y = malloc(vector), *yp = malloc(vector), *a = malloc(vector), *b = malloc(vector);
    double *ja = malloc(entries), *jb = malloc(entries);
    BgWork *work_tape = bg_work_new(tape), *work_native = bg_work_new(native);
    int differ = 0, failures = 0;
    for (int trial = 0; trial < N_POINTS && differ < 5; trial++) {
        double t = uniform(0, 30), cj = uniform(0, 1e4);
        double spread = trial % 10 == 9 ? 1e3 : 2; /* some far out: overflow, NaN, the status */
        for (int i = 0; i < n; i++) {
            y[i] = tape->y0[i] + uniform(-spread, spread);
            yp[i] = uniform(-spread, spread);
        }
        if (tape->explicit_ode) {
            int sa = bg_work_rates(tape, work_tape, t, y, a);
            int sb = bg_work_rates(native, work_native, t, y, b);
            differ += compare(file, "rates", a, b, n, sa, sb);
            failures += sa < 0;
            sa = bg_work_ode_residual(tape, work_tape, t, y, yp, a);
            sb = bg_work_ode_residual(native, work_native, t, y, yp, b);
            differ += compare(file, "y' - f", a, b, n, sa, sb);
            sa = bg_work_jacobian(tape, work_tape, t, y, ja);
            sb = bg_work_jacobian(native, work_native, t, y, jb);
            differ += compare(file, "df/dy", ja, jb, nnz, sa, sb);
        } else {
            int sa = bg_work_residual(tape, work_tape, t, y, yp, a);
            int sb = bg_work_residual(native, work_native, t, y, yp, b);
            differ += compare(file, "F", a, b, n, sa, sb);
            failures += sa < 0;
            sa = bg_work_dae_jacobian(tape, work_tape, t, y, yp, cj, ja);
            sb = bg_work_dae_jacobian(native, work_native, t, y, yp, cj, jb);
            differ += compare(file, "dF/dy + cj dF/dy'", ja, jb, nnz, sa, sb);
        }
    }
    bg_work_free(work_tape);
    bg_work_free(work_native);
    free(y), free(yp), free(a), free(b), free(ja), free(jb);
    (void)failures;
    return differ;
}

/* Rows of a full run of both models, bit for bit. */
static void compare_runs(const char *file, const BgModel *tape, const BgModel *native,
                         double t_end, double dt)
{
    Rows rows_tape, rows_native;
    BgDiags *diags = bg_diags_new();
    BgStatus sa = simulate_rows(tape, t_end, dt, 1e-10, 1e-12, &rows_tape, NULL, diags);
    BgStatus sb = simulate_rows(native, t_end, dt, 1e-10, 1e-12, &rows_native, NULL, diags);
    CHECK_MSG(sa == BG_OK && sb == BG_OK, "%s: runs: %s and %s", file, bg_status_message(sa),
              bg_status_message(sb));
    CHECK_MSG(rows_tape.n_rows == rows_native.n_rows && rows_tape.n_rows > 1,
              "%s: %d rows from the tape, %d native", file, rows_tape.n_rows, rows_native.n_rows);
    int differ = 0;
    size_t cells = (size_t)rows_tape.n_rows * (size_t)rows_tape.n_columns;
    for (size_t k = 0; rows_tape.n_rows == rows_native.n_rows && k < cells; k++)
        if (!same_bits(rows_tape.data[k], rows_native.data[k]) && differ++ == 0)
            th_fail(__FILE__, __LINE__, "%s: row %zu, column %zu: tape %a, native %a", file,
                    k / (size_t)rows_tape.n_columns, k % (size_t)rows_tape.n_columns,
                    rows_tape.data[k], rows_native.data[k]);
    CHECK_MSG(differ == 0, "%s: %d cells differ between the runs", file, differ);
    free(rows_tape.data);
    free(rows_native.data);
    bg_diags_free(diags);
}

typedef struct {
    int files, compiled, native, declined;
} Tally;

/* Only the reasons that do not depend on the machine may leave a model on its tapes. */
static int declined_for_the_model(const char *why)
{
    return strstr(why, "too large") || strstr(why, "not bound") || strstr(why, "no unknowns");
}

static void test_file(const char *relative, Tally *tally)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path(relative), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *tape = system ? compile_with(system, 0, diags) : NULL;
    BgModel *native = tape ? compile_with(system, 1, diags) : NULL;
    tally->files++;
    if (!tape) goto done; /* a part, or a model meant to be refused: nothing to compare */
    tally->compiled++;
    CHECK_MSG(native != NULL, "%s compiles with tapes only but not with native code", relative);
    if (!native) goto done;
    CHECK_MSG(!tape->native && strstr(tape->native_why, "BG_NATIVE=0"),
              "%s: BG_NATIVE=0 still built native code (%s)", relative, tape->native_why);
    if (native->native) {
        tally->native++;
        CHECK(native->explicit_ode ? native->rate_kernel && native->jac_kernel
                                   : native->residual_kernel && native->dae_jac_kernel);
        int differ = compare_points(relative, tape, native);
        CHECK_MSG(differ == 0, "%s: %d evaluations differ from the tapes", relative, differ);
    } else {
        tally->declined++;
        CHECK_MSG(declined_for_the_model(native->native_why), "%s: no native code: %s", relative,
                  native->native_why);
    }
    if (strcmp(relative, "graphs/fig4.xml") == 0) compare_runs(relative, tape, native, 30, 0.01);
    if (strcmp(relative, "graphs/fig2.xml") == 0) compare_runs(relative, tape, native, 20, 0.05);
    if (strcmp(relative, "tests/models/algebraic_ladder.xml") == 0 ||
        strcmp(relative, "tests/models/derivative_two_i.xml") == 0)
        compare_runs(relative, tape, native, 5, 0.01);
done:
    bg_model_free(native);
    bg_model_free(tape);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Every .xml directly in dir, in name order. */
static void test_dir(const char *dir, Tally *tally)
{
    DIR *listing = opendir(th_path(dir));
    CHECK_MSG(listing != NULL, "cannot list %s", dir);
    if (!listing) return;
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
        char relative[1024];
        snprintf(relative, sizeof relative, "%s/%s", dir, names[i]);
        test_file(relative, tally);
        free(names[i]);
    }
}

/* By default a model gets native code from its second compile on (native.h), with no
 * diagnostic either way; the runs agree. */
static void test_second_compile(const char *cache)
{
    char dir[1200];
    snprintf(dir, sizeof dir, "%s/second", cache);
    SavedEnv dir_env = env_set("BG_CACHE_DIR", dir), native_env = env_set("BG_NATIVE", NULL);
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path("graphs/fig4.xml"), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    int before = bg_diags_count(diags);
    BgModel *first = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    int after_first = bg_diags_count(diags);
    BgModel *second = first ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    CHECK_MSG(first && !first->native && strstr(first->native_why, "first build"),
              "first compile: %s", first ? first->native_why : "failed");
    CHECK_MSG(second && second->native, "second compile: %s", second ? second->native_why : "failed");
    CHECK_MSG(bg_diags_count(diags) - after_first == after_first - before,
              "compiles with and without native code say different things (%d, %d diagnostics)",
              after_first - before, bg_diags_count(diags) - after_first);
    if (first && second) compare_runs("graphs/fig4.xml (second compile)", first, second, 2, 0.01);
    bg_model_free(second);
    bg_model_free(first);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
    env_restore(&native_env);
    env_restore(&dir_env);
    remove_dir(dir);
}

/* Without a cache directory the model keeps its tapes and still runs. */
static void test_no_cache_dir(void)
{
    SavedEnv dir = env_set("BG_CACHE_DIR", NULL), xdg = env_set("XDG_CACHE_HOME", NULL);
    const char *homes[] = {NULL, "/proc/no-such-home"}; /* unset; not writable, even by root */
    for (int h = 0; h < 2; h++) {
        SavedEnv home = env_set("HOME", homes[h]);
        BgDiags *diags = bg_diags_new();
        BgGraph *graph = bg_graph_load(th_path("graphs/fig2.xml"), diags);
        BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
        BgModel *model = system ? compile_with(system, 1, diags) : NULL;
        CHECK_MSG(model && !model->native, "HOME=%s: a model with native code", homes[h]);
        CHECK_MSG(model && (strstr(model->native_why, "HOME") ||
                            strstr(model->native_why, "cache directory")),
                  "HOME=%s: %s", homes[h], model ? model->native_why : "no model");
        CHECK_MSG(bg_diags_count(diags) == 0, "HOME=%s: %d diagnostics", homes[h],
                  bg_diags_count(diags));
        Rows rows;
        CHECK(model && simulate_rows(model, 1, 0.1, 1e-8, 1e-10, &rows, NULL, diags) == BG_OK &&
              rows.n_rows == 11);
        if (model) free(rows.data);
        bg_model_free(model);
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
        env_restore(&home);
    }
    env_restore(&xdg);
    env_restore(&dir);
}

/* Models too long for a statement per node get their kernels from the tapes, each run of equal
 * stages rolled into a loop: the same bits as the tapes, and the same run. */
static void test_rolled(void)
{
    const char *names[] = {"linear chain", "nonlinear chain", "DAE chain"};
    for (int kind = 0; kind < 3; kind++) {
        char *text = stage_chain_text(1500, kind);
        BgDiags *diags = bg_diags_new();
        BgGraph *graph = bg_graph_load_memory(text, strlen(text), "chain.xml", diags);
        BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
        BgModel *tape = system ? compile_with(system, 0, diags) : NULL;
        BgModel *native = tape ? compile_with(system, 1, diags) : NULL;
        CHECK_MSG(native != NULL, "%s did not compile", names[kind]);
        if (native) {
            CHECK_MSG(native->explicit_ode == (kind != 2), "%s: explicit %d", names[kind],
                      native->explicit_ode);
            long statements = 0; /* what a statement per node would be: over the cap */
            const ExTape *tapes[] = {native->explicit_ode ? native->rate_tape : native->residual_tape,
                                     native->explicit_ode ? native->jac_tape : native->dae_jac_tape};
            for (int k = 0; k < 2; k++)
                statements += ex_tape_n_instructions(tapes[k]) + ex_tape_n_roots(tapes[k]);
            CHECK_MSG(statements > BG_NATIVE_MAX_STATEMENTS, "%s: only %ld statements", names[kind],
                      statements);
            CHECK_MSG(kind == 0 || ex_tape_n_instructions(tapes[1]) > 0,
                      "%s: no varying Jacobian entries to compare", names[kind]);
            CHECK_MSG(native->native != NULL, "%s: no rolled kernels: %s", names[kind],
                      native->native_why);
            if (native->native) {
                int differ = compare_points(names[kind], tape, native);
                CHECK_MSG(differ == 0, "%s: %d evaluations differ from the tapes", names[kind], differ);
                compare_runs(names[kind], tape, native, 3, 0.5);
            }
        }
        bg_model_free(native);
        bg_model_free(tape);
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
        free(text);
    }
}

void suite_native_model(void)
{
    char cache[] = "/tmp/bg-native-model-XXXXXX";
    if (!mkdtemp(cache)) {
        th_fail(__FILE__, __LINE__, "mkdtemp failed");
        return;
    }
    SavedEnv dir = env_set("BG_CACHE_DIR", cache);
    SavedEnv cc = env_set("BG_CC", NULL);
    /* is there native code here at all? fig2 decides (it is small and bound) */
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path("graphs/fig2.xml"), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *probe = system ? compile_with(system, 1, diags) : NULL;
    CHECK(probe != NULL);
    int available = probe && probe->native;
    if (probe && !available) {
        fprintf(stderr, "  note: [native_model] no native code here (%s): comparisons skipped\n",
                probe->native_why);
        CHECK_MSG(strstr(probe->native_why, "compiler") || strstr(probe->native_why, "BG_NATIVE"),
                  "a reason that is not the compiler: %s", probe->native_why);
    }
    bg_model_free(probe);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
    if (available) {
        Tally tally = {0};
        test_dir("graphs", &tally);
        test_dir("tests/models", &tally);
        fprintf(stderr, "  note: [native_model] %d files, %d compiled, %d native, %d on tapes\n",
                tally.files, tally.compiled, tally.native, tally.declined);
        CHECK_MSG(tally.native >= 10, "only %d models with native code", tally.native);
        test_second_compile(cache);
        test_rolled();
    }
    test_no_cache_dir();
    env_restore(&cc);
    env_restore(&dir);
    remove_dir(cache);
}
