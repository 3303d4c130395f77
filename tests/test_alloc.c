/* Allocation failure: the whole pipeline (load, causality, equations, compile, simulate) runs
 * with the Nth allocation failing, for every N until a run needs no more than N-1. Each run must
 * fail cleanly (NULL or an error status, never a crash) and give back every byte it took: the
 * hook counts live blocks, and after freeing everything the count must be back to zero. */
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

static CountingAlloc counter;

static const char model[] =
    "<bondgraph name='msd'>\n"
    "  <parameter name='m' value='2'/><parameter name='k' value='8'/>\n"
    "  <parameter name='b' value='0.5'/><parameter name='w' value='sqrt(k/m)'/>\n"
    "  <signal name='F' value='sin(w*t)'/>\n"
    "  <Se id='force' effort='F'/><one id='v'/>\n"
    "  <I id='mass' inertance='m' state='p'/>\n"
    "  <C id='spring' capacitance='1/k' state='x' init='0.1'/>\n"
    "  <R id='damper' resistance='b'/>\n"
    "  <bond id='b1' from='force' to='v'/><bond id='b2' from='v' to='mass'/>\n"
    "  <bond id='b3' from='v' to='spring'/><bond id='b4' from='v' to='damper'/>\n"
    "  <integral name='work' rate='effort(b1)*flow(b1)'/>\n"
    "  <output name='velocity' value='flow(b2)'/>\n"
    "</bondgraph>\n";

/* Returns 1 if every stage succeeded. */
static int run_pipeline(void)
{
    int ok = 0;
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = diags ? bg_graph_load_memory(model, sizeof model - 1, "alloc.xml", diags) : NULL;
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgSetting override = {"k", 9.0};
    BgModel *compiled = system ? bg_model_compile(system, &override, 1, NULL, 0, diags) : NULL;
    if (compiled) {
        BgSimOptions options;
        bg_sim_options_init(&options);
        options.t_end = 0.5;
        options.dt = 0.25;
        ok = bg_simulate(compiled, &options, NULL, diags) == BG_OK;
    }
    /* runtime parameters: their tapes, and set_param's room, fail cleanly too */
    BgModel *runtime =
        ok ? bg_model_compile_runtime(system, &override, NULL, 1, NULL, 0, diags) : NULL;
    ok = runtime && bg_model_set_param(runtime, "m", 3, diags) == 0;
    bg_model_free(runtime);
    char *report = graph ? bg_graph_causality_report(graph) : NULL;
    char *text = system ? bg_system_print(system, 0) : NULL;
    bg_free(report);
    bg_free(text);
    bg_model_free(compiled);
    bg_system_free(system);
    bg_graph_free(graph);
    bg_diags_free(diags);
    return ok;
}

void suite_alloc(void)
{
    bg_set_allocator(counting_alloc, &counter);
    counter.calls = 0;
    counter.fail_at = -1;
    counter.live = 0;
    CHECK(run_pipeline());
    long needed = counter.calls;
    CHECK_MSG(counter.live == 0, "clean run leaves %ld blocks", counter.live);
    CHECK(needed > 10);

    long failures_seen = 0, leaks = 0;
    for (long n = 1; n <= needed; n++) {
        counter.calls = 0;
        counter.fail_at = n;
        counter.live = 0;
        int ok = run_pipeline();
        if (counter.live != 0 && leaks++ < 5)
            th_fail(__FILE__, __LINE__, "allocation %ld failing leaks %ld blocks", n, counter.live);
        /* a failed allocation may be one the code recovers from (e.g. a cache); then the run
         * may still succeed, but it must then still give everything back (checked above) */
        if (!ok) failures_seen++;
    }
    CHECK_MSG(leaks == 0, "%ld failure points leak", leaks);
    CHECK_MSG(failures_seen > needed / 2, "only %ld of %ld failure points made the run fail",
              failures_seen, needed);
    bg_set_allocator(NULL, NULL);
}
