/* libFuzzer target for the XML loader and everything after it: any input must give a graph or
 * diagnostics, never a crash, a hang or a leak. Seeded from graphs/ and tests/bad/ (make fuzz).
 * A plain build (no libFuzzer) of the same entry point is replayed over the corpus by the test
 * suite (tests/test_corpus.c). */
#include <stddef.h>
#include <stdint.h>

#include "../../libbond/bond.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory((const char *)data, size, "fuzz.xml", diags);
    if (graph) {
        BgSystem *system = bg_system_build(graph, diags);
        if (system) {
            char *text = bg_system_print(system, 1);
            bg_free(text);
            BgModel *model = bg_model_compile(system, NULL, 0, NULL, 0, diags);
            bg_model_free(model);
        }
        char *report = bg_graph_causality_report(graph);
        bg_free(report);
        bg_system_free(system);
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
    return 0;
}
