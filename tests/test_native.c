/* Tests of the native kernels (libbond/native.c) against the tape (ex_tape_eval), which is
 * the reference: on random expression DAGs over every operation and on the rates and Jacobians
 * of the paper's models, a kernel must return the tape's doubles bit for bit at every point
 * (a NaN matches any NaN: IEEE 754 fixes neither its sign nor its payload, and the compiler may
 * legally turn -1*x into -x). Then the cache (a second build loads without compiling; a
 * damaged file is compiled again), the ways native code is declined (BG_NATIVE=0, a compiler
 * that fails or is missing, a variable without an input, too many nodes), the index of the
 * first non-finite output, and every allocation failure.
 *
 * Each build compiles only when its text is new, so the suite runs six small compiles. The
 * cache is a fresh mkdtemp directory, removed at the end. Where no compiler exists, the suite
 * checks that everything degrades to NULL with a reason and skips the comparisons. */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "../libbond/internal.h"
#include "../libbond/native.h"
#include "harness.h"
#include "support.h"

/* ---- Plumbing --------------------------------------------------------------------------------- */

static uint64_t rng_state = 0x9e3779b97f4a7c15ull;
static uint64_t rng_next(void)
{
    rng_state ^= rng_state >> 12;
    rng_state ^= rng_state << 25;
    rng_state ^= rng_state >> 27;
    return rng_state * 2685821657736338717ull;
}
static double rng_uniform(double lo, double hi)
{
    return lo + (hi - lo) * ((double)(rng_next() >> 11) / 9007199254740992.0);
}
static int rng_int(int n)
{
    return (int)(rng_next() % (uint64_t)n);
}

/* Same bits, or both NaN. */
static int same_double(double a, double b)
{
    if (a != a && b != b) return 1;
    return memcmp(&a, &b, sizeof a) == 0;
}

static int count_files(const char *path)
{
    DIR *dir = opendir(path);
    int n = 0;
    if (!dir) return -1;
    for (struct dirent *entry; (entry = readdir(dir));)
        n += entry->d_name[0] != '.';
    closedir(dir);
    return n;
}

/* A point to evaluate at, as the tape sees it (vars) and as a kernel does (t, y, yp, p, cj). */
typedef struct {
    double t, cj, y[64], yp[64], p[64];
    double vars[256];
} Point;

static void point_fill_vars(Point *point, const BgInput *inputs, int n_inputs)
{
    for (int v = 0; v < n_inputs; v++) {
        const BgInput *in = &inputs[v];
        point->vars[v] = in->kind == BG_IN_CONST ? in->value
                         : in->kind == BG_IN_T   ? point->t
                         : in->kind == BG_IN_Y   ? point->y[in->index]
                         : in->kind == BG_IN_YP  ? point->yp[in->index]
                         : in->kind == BG_IN_P   ? point->p[in->index]
                                                 : point->cj;
    }
}

/* Evaluates kernel k and its tape at point; counts differing outputs (reports the first). */
static int compare_at(const char *what, const ExTape *tape, BgKernelFn kernel, const Point *point,
                      int n_roots, int *n_nan)
{
    double tape_out[4096], native_out[4096], scratch[65536];
    if (n_roots > 4096 || ex_tape_n_scratch(tape) > 65536) return -1;
    ex_tape_eval(tape, point->vars, scratch, tape_out);
    int status = kernel(point->t, point->y, point->yp, point->p, point->cj, NULL, native_out);
    int first_bad = 0, differ = 0;
    for (int i = 0; i < n_roots; i++) {
        if (!first_bad && !isfinite(tape_out[i])) first_bad = i + 1;
        if (tape_out[i] != tape_out[i]) ++*n_nan;
        if (same_double(tape_out[i], native_out[i])) continue;
        if (differ++ == 0)
            th_fail(__FILE__, __LINE__, "%s: output %d: tape %a, native %a", what, i, tape_out[i],
                    native_out[i]);
    }
    if (status != first_bad) {
        th_fail(__FILE__, __LINE__, "%s: kernel returned %d, first non-finite output %d", what,
                status, first_bad);
        differ++;
    }
    return differ;
}

/* ---- Random DAGs ------------------------------------------------------------------------------ */

enum { N_RANDOM_VARS = 12, N_RANDOM_KERNELS = 3, N_RANDOM_ROOTS = 24 };

/* The inputs of the random DAGs: every kind, a constant among them. */
static const BgInput random_inputs[N_RANDOM_VARS] = {
    {BG_IN_T, 0, 0},  {BG_IN_Y, 0, 0},  {BG_IN_Y, 1, 0},  {BG_IN_Y, 2, 0},
    {BG_IN_YP, 0, 0}, {BG_IN_YP, 1, 0}, {BG_IN_P, 0, 0},  {BG_IN_P, 1, 0},
    {BG_IN_P, 2, 0},  {BG_IN_CJ, 0, 0}, {BG_IN_CONST, 0, 0.7853981633974483},
    {BG_IN_CONST, 0, -2.5e-7},
};

/* A random expression over all operations; sub-results are drawn from earlier ones so that
 * the DAG shares nodes, and some operands are constants (small integers too, for pow). */
static ExNode random_dag(ExPool *pool, ExNode *made, int *n_made, int n_steps)
{
    for (int step = 0; step < n_steps; step++) {
        ExNode a = made[rng_int(*n_made)], b = made[rng_int(*n_made)];
        int choice = rng_int(10);
        if (choice == 0) b = ex_const(pool, (double)(rng_int(7) - 3));
        if (choice == 1) b = ex_const(pool, rng_uniform(-3, 3));
        ExOp op = (ExOp)(EX_NEG + rng_int(EX_N_OPS - EX_NEG));
        ExNode node = ex_op_arity(op) == 1 ? ex_unary(pool, op, a) : ex_binary(pool, op, a, b);
        if (node == EX_NONE) return EX_NONE;
        if (*n_made < 4096) made[(*n_made)++] = node;
    }
    return made[*n_made - 1];
}

static void random_point(Point *point)
{
    /* mostly moderate values, with exact zeros, integers and large magnitudes mixed in */
    double *slots[] = {&point->t, &point->cj, point->y, point->y + 1, point->y + 2,
                       point->yp, point->yp + 1, point->p, point->p + 1, point->p + 2};
    for (size_t i = 0; i < sizeof slots / sizeof slots[0]; i++) {
        int kind = rng_int(10);
        *slots[i] = kind == 0 ? 0.0
                    : kind == 1 ? (double)(rng_int(9) - 4)
                    : kind == 2 ? rng_uniform(-1e3, 1e3)
                                : rng_uniform(-2, 2);
    }
    point_fill_vars(point, random_inputs, N_RANDOM_VARS);
}

/* Kernels 0-2: random DAGs; 3: a chain 1000 deep (walked without recursion); 4: the
 * non-finite report. Returns the number of kernels filled. */
static int random_kernels(ExPool *pool, ExNode roots[][N_RANDOM_ROOTS], int *n_roots)
{
    static ExNode made[4096];
    for (int k = 0; k < N_RANDOM_KERNELS; k++) {
        int n_made = 0;
        for (int v = 0; v < N_RANDOM_VARS; v++) made[n_made++] = ex_var(pool, v);
        n_roots[k] = N_RANDOM_ROOTS;
        for (int r = 0; r < N_RANDOM_ROOTS; r++) roots[k][r] = random_dag(pool, made, &n_made, 12);
    }
    roots[2][5] = ex_var(pool, 1); /* a variable and a constant as roots */
    roots[2][6] = ex_const(pool, -0.0);
    ExNode chain = ex_var(pool, 1);
    for (int i = 0; i < 1000; i++)
        chain = ex_add(pool, ex_mul(pool, ex_const(pool, 0.5), ex_unary(pool, EX_SIN, chain)),
                       ex_var(pool, 2 + i % 2));
    roots[3][0] = chain;
    n_roots[3] = 1;
    /* y0, log(y1), 1/y2: the first non-finite one decides the return value */
    roots[4][0] = ex_var(pool, 1);
    roots[4][1] = ex_unary(pool, EX_LOG, ex_var(pool, 2));
    roots[4][2] = ex_div(pool, ex_const(pool, 1), ex_var(pool, 3));
    n_roots[4] = 3;
    return 5;
}

static BgNative *build_random(ExPool *pool, ExNode roots[][N_RANDOM_ROOTS], const int *n_roots,
                              int n_kernels, char *why, size_t why_size)
{
    BgKernelSpec specs[8];
    for (int k = 0; k < n_kernels; k++) specs[k] = (BgKernelSpec){"random */ kernel", roots[k], n_roots[k]};
    return bg_native_build(pool, specs, n_kernels, random_inputs, N_RANDOM_VARS, why, why_size);
}

static void test_random(const char *cache)
{
    ExPool *pool = ex_pool_new();
    ExNode roots[5][N_RANDOM_ROOTS];
    int n_roots[5];
    int n_kernels = random_kernels(pool, roots, n_roots);
    char why[512];
    BgNative *native = build_random(pool, roots, n_roots, n_kernels, why, sizeof why);
    CHECK_MSG(native != NULL, "native build failed: %s", why);
    if (!native) goto done;
    CHECK(!bg_native_cache_hit(native));
    CHECK(bg_native_kernel(native, n_kernels) == NULL && bg_native_kernel(native, -1) == NULL);

    /* bit for bit at many points; NaNs must occur too (log, sqrt, asin of negatives) */
    int differ = 0, n_nan = 0;
    for (int k = 0; k < 4; k++) {
        ExTape *tape = ex_tape_new(pool, roots[k], n_roots[k]);
        for (int trial = 0; trial < 3000 && differ < 5; trial++) {
            Point point;
            random_point(&point);
            char what[32];
            snprintf(what, sizeof what, "random kernel %d", k);
            differ += compare_at(what, tape, bg_native_kernel(native, k), &point, n_roots[k],
                                 &n_nan);
        }
        ex_tape_free(tape);
    }
    CHECK_MSG(differ == 0, "%d outputs differ from the tape", differ);
    CHECK_MSG(n_nan > 0, "no NaN met: the random points test too little");

    /* the first non-finite output decides the return value; the others are written anyway */
    BgKernelFn report = bg_native_kernel(native, 4);
    double y[3], out[3];
    y[0] = 1, y[1] = 2, y[2] = 4;
    CHECK(report(0, y, NULL, NULL, 0, NULL, out) == 0 && out[2] == 0.25);
    y[1] = -1;
    CHECK(report(0, y, NULL, NULL, 0, NULL, out) == 2 && isnan(out[1]) && out[2] == 0.25);
    y[2] = 0;
    CHECK(report(0, y, NULL, NULL, 0, NULL, out) == 2 && isinf(out[2]));
    y[0] = INFINITY, y[1] = 1;
    CHECK(report(0, y, NULL, NULL, 0, NULL, out) == 1);
    /* out may be y itself: every input is read before the first output is written */
    double in_place[3] = {3, 1, 2};
    CHECK(report(0, in_place, NULL, NULL, 0, NULL, in_place) == 0 && in_place[0] == 3 &&
          in_place[1] == 0 && in_place[2] == 0.5);

    /* the cache: the same text loads the same file without compiling */
    struct stat before, after;
    char path[1024];
    snprintf(path, sizeof path, "%s", bg_native_path(native));
    CHECK(stat(path, &before) == 0);
    CHECK(strncmp(path, cache, strlen(cache)) == 0);
    bg_native_free(native);
    native = build_random(pool, roots, n_roots, n_kernels, why, sizeof why);
    CHECK_MSG(native && bg_native_cache_hit(native), "second build: %s", why);
    CHECK(native && strcmp(bg_native_path(native), path) == 0);
    CHECK(stat(path, &after) == 0 && after.st_mtime == before.st_mtime &&
          after.st_ino == before.st_ino);
    CHECK_MSG(count_files(cache) == 1, "the cache holds %d files, not one .so", count_files(cache));
    bg_native_free(native);

    /* every allocation failure gives back what it took (the cache is warm: no compiles) */
    native = NULL;
    CountingAlloc counter = {0, -1, 0};
    bg_set_allocator(counting_alloc, &counter);
    BgNative *counted = build_random(pool, roots, n_roots, n_kernels, why, sizeof why);
    long needed = counter.calls;
    bg_native_free(counted);
    CHECK(counted != NULL && counter.live == 0);
    int leaks = 0, failures = 0;
    for (long n = 1; n <= needed; n++) {
        counter.calls = 0, counter.fail_at = n, counter.live = 0;
        counted = build_random(pool, roots, n_roots, n_kernels, why, sizeof why);
        failures += counted == NULL && strstr(why, "out of memory") != NULL;
        bg_native_free(counted);
        if (counter.live != 0 && leaks++ < 3)
            th_fail(__FILE__, __LINE__, "allocation %ld failing leaks %ld blocks", n, counter.live);
    }
    bg_set_allocator(NULL, NULL);
    CHECK_MSG(failures == needed, "%d of %ld allocation failures said so", failures, needed);
done:
    bg_native_free(native);
    ex_pool_free(pool);
}

/* ---- The paper's models ------------------------------------------------------------------------- */

/* Rates and their Jacobian (every nonzero d(rate_r)/d(state_c)) of a model's system, native
 * against tape, at random states, with parameters within 10% of the model's. */
static void test_model_file(const char *relative)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(th_path(relative), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    BgInput *inputs = NULL;
    ExNode *jacobian = NULL;
    BgNative *native = NULL;
    CHECK_MSG(model != NULL, "%s did not compile", relative);
    if (!model) {
        print_diags(diags);
        goto done;
    }
    ExPool *pool = graph->pool;
    int n_states = graph->n_states, n_vars = system->n_vars;
    if (n_states > 64 || graph->n_params > 64 || n_vars > 256) {
        th_fail(__FILE__, __LINE__, "%s is larger than the test's points", relative);
        goto done;
    }
    inputs = calloc((size_t)n_vars, sizeof *inputs);
    for (int v = 0; v < n_vars; v++) {
        const BgVar var = bg_system_var(system, v);
        /* anything but t, states, parameters, rates and cj must not survive in rate_full:
         * left as a NaN constant, it would show in every output */
        inputs[v] = var.kind == BG_VAR_TIME    ? (BgInput){BG_IN_T, 0, 0}
                    : var.kind == BG_VAR_STATE ? (BgInput){BG_IN_Y, var.index, 0}
                    : var.kind == BG_VAR_PARAM ? (BgInput){BG_IN_P, var.index, 0}
                    : var.kind == BG_VAR_RATE  ? (BgInput){BG_IN_YP, var.index, 0}
                    : var.kind == BG_VAR_CJ    ? (BgInput){BG_IN_CJ, 0, 0}
                                               : (BgInput){BG_IN_CONST, 0, NAN};
    }
    jacobian = calloc((size_t)n_states * (size_t)n_states + 1, sizeof *jacobian);
    int n_jacobian = 0;
    for (int r = 0; r < n_states; r++)
        for (int c = 0; c < n_states; c++) {
            ExNode entry = ex_diff(pool, system->rate_full[r], graph->states[c].var);
            double value;
            if (!ex_is_const(pool, entry, &value) || value != 0) jacobian[n_jacobian++] = entry;
        }
    BgKernelSpec specs[2] = {{"rates", system->rate_full, n_states},
                             {"jacobian", jacobian, n_jacobian}};
    char why[512];
    native = bg_native_build(pool, specs, 2, inputs, n_vars, why, sizeof why);
    CHECK_MSG(native != NULL, "%s: %s", relative, why);
    if (!native) goto done;
    int differ = 0, n_nan = 0;
    for (int k = 0; k < 2; k++) {
        ExTape *tape = ex_tape_new(pool, specs[k].roots, specs[k].n_roots);
        for (int trial = 0; trial < 2000 && differ < 5; trial++) {
            Point point = {.t = rng_uniform(0, 30), .cj = rng_uniform(0, 1e3)};
            for (int s = 0; s < n_states; s++) {
                point.y[s] = rng_uniform(-2, 2);
                point.yp[s] = rng_uniform(-1, 1);
            }
            for (int i = 0; i < graph->n_params; i++)
                point.p[i] = model->params[i] * rng_uniform(0.9, 1.1);
            point_fill_vars(&point, inputs, n_vars);
            differ += compare_at(relative, tape, bg_native_kernel(native, k), &point,
                                 specs[k].n_roots, &n_nan);
        }
        ex_tape_free(tape);
    }
    CHECK_MSG(differ == 0, "%s: %d outputs differ from the tape", relative, differ);
    CHECK_MSG(n_nan == 0, "%s: %d NaN outputs (an input left unmapped?)", relative, n_nan);
done:
    bg_native_free(native);
    free(jacobian);
    free(inputs);
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* ---- Declining ---------------------------------------------------------------------------------- */

static void test_declines(void)
{
    ExPool *pool = ex_pool_new();
    ExNode root = ex_unary(pool, EX_COS, ex_mul(pool, ex_var(pool, 0), ex_var(pool, 1)));
    BgKernelSpec spec = {"decline", &root, 1};
    BgInput inputs[2] = {{BG_IN_Y, 0, 0}, {BG_IN_P, 0, 0}};
    char why[512];

    SavedEnv native_env = env_set("BG_NATIVE", "0");
    CHECK(bg_native_build(pool, &spec, 1, inputs, 2, why, sizeof why) == NULL);
    CHECK_MSG(strstr(why, "BG_NATIVE=0") != NULL, "why: %s", why);
    env_restore(&native_env);

    SavedEnv cc_env = env_set("BG_CC", "/bin/false");
    CHECK(bg_native_build(pool, &spec, 1, inputs, 2, why, sizeof why) == NULL);
    CHECK_MSG(strstr(why, "failed (exit 1)") != NULL, "why: %s", why);
    env_restore(&cc_env);
    cc_env = env_set("BG_CC", "/nonexistent/cc -O1");
    CHECK(bg_native_build(pool, &spec, 1, inputs, 2, why, sizeof why) == NULL);
    CHECK_MSG(strstr(why, "no compiler") != NULL, "why: %s", why);
    env_restore(&cc_env);
    /* a compiler that runs but rejects its input: its message comes back (no compile made);
     * on a machine without cc, that is what is said */
    cc_env = env_set("BG_CC", "cc -fno-such-option-anywhere");
    CHECK(bg_native_build(pool, &spec, 1, inputs, 2, why, sizeof why) == NULL);
    CHECK_MSG(strstr(why, "no-such-option") || strstr(why, "no compiler: cc not found"), "why: %s",
              why);
    env_restore(&cc_env);

    /* variable 1 without an input, and a bad index: declined before any compiling */
    CHECK(bg_native_build(pool, &spec, 1, inputs, 1, why, sizeof why) == NULL);
    CHECK_MSG(strstr(why, "variable 1") != NULL, "why: %s", why);
    inputs[1].index = -1;
    CHECK(bg_native_build(pool, &spec, 1, inputs, 2, why, sizeof why) == NULL);
    CHECK_MSG(strstr(why, "bad input") != NULL, "why: %s", why);
    inputs[1].index = 0;

    /* over the node cap: declined while generating, without running the compiler */
    ExNode big = ex_var(pool, 0);
    for (int i = 0; i <= BG_NATIVE_MAX_STATEMENTS / 2; i++)
        big = ex_add(pool, ex_mul(pool, big, ex_var(pool, 1)), ex_const(pool, (double)i));
    spec.roots = &big;
    CHECK(bg_native_build(pool, &spec, 1, inputs, 2, why, sizeof why) == NULL);
    CHECK_MSG(strstr(why, "too large") != NULL, "why: %s", why);

    /* no usable cache directory */
    SavedEnv dir_env = env_set("BG_CACHE_DIR", "/proc/no-such-dir/libbond");
    spec.roots = &root;
    CHECK(bg_native_build(pool, &spec, 1, inputs, 2, why, sizeof why) == NULL);
    CHECK_MSG(strstr(why, "cache directory") != NULL, "why: %s", why);
    env_restore(&dir_env);
    ex_pool_free(pool);
}

/* A damaged file in the cache is compiled again, not trusted. */
static void test_damaged_cache(void)
{
    ExPool *pool = ex_pool_new();
    ExNode root = ex_unary(pool, EX_EXP, ex_neg(pool, ex_var(pool, 0)));
    BgInput input = {BG_IN_YP, 1, 0};
    BgKernelSpec spec = {"damaged", &root, 1};
    char why[512], path[1024] = "";
    BgNative *native = bg_native_build(pool, &spec, 1, &input, 1, why, sizeof why);
    CHECK_MSG(native && !bg_native_cache_hit(native), "first build: %s", why);
    if (native) snprintf(path, sizeof path, "%s", bg_native_path(native));
    bg_native_free(native);
    FILE *file = fopen(path, "w");
    CHECK(file != NULL);
    if (file) {
        fputs("not an object", file);
        fclose(file);
    }
    native = bg_native_build(pool, &spec, 1, &input, 1, why, sizeof why);
    CHECK_MSG(native && !bg_native_cache_hit(native), "rebuild after damage: %s", why);
    double out = 0;
    CHECK(native && bg_native_kernel(native, 0)(0, NULL, (double[]){7, 0}, NULL, 0, NULL, &out) == 0 &&
          out == 1);
    bg_native_free(native);
    ex_pool_free(pool);
}

/* Without BG_NATIVE=1, new kernels are compiled on their second build, not the first. */
static void test_second_sight(void)
{
    ExPool *pool = ex_pool_new();
    ExNode root = ex_unary(pool, EX_TANH, ex_var(pool, 0));
    BgInput input = {BG_IN_T, 0, 0};
    BgKernelSpec spec = {"second sight", &root, 1};
    char why[512];
    SavedEnv native_env = env_set("BG_NATIVE", NULL);
    BgNative *native = bg_native_build(pool, &spec, 1, &input, 1, why, sizeof why);
    CHECK_MSG(!native && strstr(why, "first build"), "first build: %s", why);
    bg_native_free(native);
    native = bg_native_build(pool, &spec, 1, &input, 1, why, sizeof why);
    CHECK_MSG(native && !bg_native_cache_hit(native), "second build: %s", why);
    double out = 1;
    CHECK(native && bg_native_kernel(native, 0)(0, NULL, NULL, NULL, 0, NULL, &out) == 0 && out == 0);
    bg_native_free(native);
    native = bg_native_build(pool, &spec, 1, &input, 1, why, sizeof why);
    CHECK_MSG(native && bg_native_cache_hit(native), "third build: %s", why);
    bg_native_free(native);
    env_restore(&native_env);
    ex_pool_free(pool);
}

/* Is there a compiler at all? Without one, only the declining paths can be tested. */
static int have_compiler(void)
{
    ExPool *pool = ex_pool_new();
    ExNode root = ex_var(pool, 0);
    BgInput input = {BG_IN_Y, 0, 0};
    BgKernelSpec spec = {"probe", &root, 1};
    char why[512];
    BgNative *native = bg_native_build(pool, &spec, 1, &input, 1, why, sizeof why);
    if (!native) fprintf(stderr, "    native: no native code here (%s): comparisons skipped\n", why);
    CHECK_MSG(native || strstr(why, "compiler") || strstr(why, "BG_NATIVE"),
              "a reason that is not the compiler: %s", why);
    int found = native != NULL;
    bg_native_free(native);
    ex_pool_free(pool);
    return found;
}

void suite_native(void)
{
    char cache[] = "/tmp/bg-native-XXXXXX";
    if (!mkdtemp(cache)) {
        th_fail(__FILE__, __LINE__, "mkdtemp failed");
        return;
    }
    char cache_dir[sizeof cache + 16];
    snprintf(cache_dir, sizeof cache_dir, "%s/cache", cache); /* created by the build */
    SavedEnv dir_env = env_set("BG_CACHE_DIR", cache_dir);
    SavedEnv native_env = env_set("BG_NATIVE", "1"); /* compile on the first build */
    SavedEnv cc_env = env_set("BG_CC", NULL);
    test_declines();
    if (have_compiler()) {
        struct stat info;
        CHECK(stat(cache_dir, &info) == 0 && (info.st_mode & 0777) == 0700);
        remove_dir(cache_dir); /* the probe's object: test_random counts the files */
        test_random(cache_dir);
        test_damaged_cache();
        test_second_sight();
        test_model_file("graphs/fig2.xml");
        test_model_file("graphs/fig4.xml");
    }
    env_restore(&cc_env);
    env_restore(&native_env);
    env_restore(&dir_env);
    remove_dir(cache_dir);
    rmdir(cache);
}
