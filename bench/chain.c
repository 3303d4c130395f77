/* Benchmark: is every stage linear in the size of the graph?
 *
 * Generates mass-spring-damper chains of N and 10*N stages, times load, causality, equations
 * and compile for each, and prints the ratio of the two times per stage: a linear stage gives
 * about 10, a quadratic one about 100. The baseline is the small chain measured in the same run,
 * so the ratios do not depend on the machine. Also times 1000 evaluations of the rates and the
 * Jacobian of the large chain, per state.
 *
 *   build/bench/chain [N]      (default N = 10000)
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../libbond/bond.h"
#include "../libbond/internal.h"

static double now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static char *chain_text(int stages, size_t *length)
{
    size_t cap = (size_t)stages * 520 + 1024, used = 0;
    char *text = malloc(cap);
    if (!text) return NULL;
    used += (size_t)snprintf(text + used, cap - used,
                             "<bondgraph><parameter name='m' value='1'/><parameter name='k' value='1'/>"
                             "<parameter name='c' value='0.1'/><Se id='F' effort='sin(t)'/>"
                             "<bond id='in' from='F' to='v0'/>\n");
    for (int i = 0; i < stages; i++) {
        used += (size_t)snprintf(text + used, cap - used,
            "<one id='v%d'/><I id='M%d' inertance='m'/><R id='D%d' resistance='c'/>"
            "<bond id='bm%d' from='v%d' to='M%d'/><bond id='bd%d' from='v%d' to='D%d'/>"
            "<bond id='bs%d' from='v%d' to='s%d'/>"
            "<zero id='s%d'/><C id='K%d' capacitance='1/k'/><bond id='bk%d' from='s%d' to='K%d'/>",
            i, i, i, i, i, i, i, i, i, i, i, i, i, i, i, i, i);
        if (i + 1 < stages)
            used += (size_t)snprintf(text + used, cap - used, "<bond id='bn%d' from='s%d' to='v%d'/>\n",
                                     i, i, i + 1);
    }
    used += (size_t)snprintf(text + used, cap - used, "</bondgraph>\n");
    *length = used;
    return text;
}

typedef struct {
    double load, causality, equations, compile, rates, jacobian;
    int states;
} Timing;

static int measure(int stages, Timing *timing, int evaluate)
{
    size_t length = 0;
    char *text = chain_text(stages, &length);
    if (!text) return -1;
    BgDiags *diags = bg_diags_new();
    double t0 = now();
    BgGraph *graph = bg_graph_load_memory(text, length, "chain.xml", diags);
    double t1 = now();
    BgStatus causal = graph ? bg_graph_assign_causality(graph, diags) : BG_ERR_SCHEMA;
    double t2 = now();
    BgSystem *system = causal == BG_OK ? bg_system_build(graph, diags) : NULL;
    double t3 = now();
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    double t4 = now();
    int ok = model != NULL;
    if (!ok) {
        char line[1024];
        for (int i = 0; i < bg_diags_count(diags) && i < 5; i++) {
            bg_diag_format(bg_diags_get(diags, i), line, sizeof line);
            fprintf(stderr, "%s\n", line);
        }
    }
    *timing = (Timing){t1 - t0, t2 - t1, t3 - t2, t4 - t3, 0, 0, model ? model->n_states : 0};
    if (ok && evaluate) {
        BgWork *work = bg_work_new(model);
        double *y = calloc((size_t)model->n_states + 1, sizeof(double));
        double *out = calloc((size_t)model->jac_nnz + model->n_states + 1, sizeof(double));
        for (int s = 0; s < model->n_states; s++) y[s] = 1e-3 * (s % 7);
        int reps = 200;
        double e0 = now();
        for (int r = 0; r < reps; r++) bg_work_rates(model, work, 0.1 * r, y, out);
        double e1 = now();
        for (int r = 0; r < reps; r++) bg_work_jacobian(model, work, 0.1 * r, y, out);
        double e2 = now();
        timing->rates = (e1 - e0) / reps;
        timing->jacobian = (e2 - e1) / reps;
        free(y);
        free(out);
        bg_work_free(work);
    }
    bg_model_free(model);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
    free(text);
    return ok ? 0 : -1;
}

int main(int argc, char **argv)
{
    int small = argc > 1 ? atoi(argv[1]) : 10000;
    if (small < 10) small = 10;
    Timing a, b;
    if (measure(small, &a, 0) < 0 || measure(10 * small, &b, 1) < 0) {
        fprintf(stderr, "chain benchmark failed\n");
        return 1;
    }
    printf("chain benchmark: %d stages (%d states) vs %d stages (%d states)\n", small, a.states,
           10 * small, b.states);
    printf("%-10s %12s %12s %8s   (ratio 10 = linear, 100 = quadratic)\n", "stage", "small [s]",
           "large [s]", "ratio");
    const char *names[] = {"load", "causality", "equations", "compile"};
    double sa[] = {a.load, a.causality, a.equations, a.compile};
    double sb[] = {b.load, b.causality, b.equations, b.compile};
    for (int i = 0; i < 4; i++)
        printf("%-10s %12.4f %12.4f %8.1f\n", names[i], sa[i], sb[i], sa[i] > 0 ? sb[i] / sa[i] : 0.0);
    printf("rates evaluation: %.3g s per call, %.3g ns per state\n", b.rates, 1e9 * b.rates / b.states);
    printf("jacobian evaluation: %.3g s per call, %.3g ns per state\n", b.jacobian,
           1e9 * b.jacobian / b.states);
    return 0;
}
