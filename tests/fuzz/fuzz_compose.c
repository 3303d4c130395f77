/* libFuzzer target for composition: a composite and the parts its <instance file="..."> name,
 * loaded, causality assigned, equations built and compiled. Any input must give a graph or
 * diagnostics, never a crash, a hang or a leak.
 *
 * The input is the composite, then up to two parts, each after a line "-->8--": the parts are
 * the files a.xml and b.xml beside the composite (file="a.xml"), so the seeds
 * (tests/fuzz/corpus_compose/, from graphs/fig4.xml and tests/bad/compose_*.xml with their
 * parts renamed) reach each other, themselves (an include cycle) or nothing. The loader reads
 * parts only from files, so they are written to a directory of this process's own
 * (mkdtemp, removed at exit); the composite is read from memory as if it lay there. A part
 * left out of an input is removed, so an earlier input's file is never read in its place.
 * A plain build of the same entry point is replayed over the corpus by the test suite
 * (tests/test_corpus.c). */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "../../libbond/bond.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define COMPOSE_SEPARATOR "\n-->8--\n"

static char compose_dir[64];  /* "" until made */
static char compose_part_path[2][96];
static char compose_name[96]; /* the composite's name: it lies in compose_dir */

static void compose_remove_dir(void)
{
    for (int k = 0; k < 2; k++) unlink(compose_part_path[k]);
    rmdir(compose_dir);
}

static int compose_make_dir(void)
{
    if (compose_dir[0]) return 0;
    const char *tmp = getenv("TMPDIR");
    snprintf(compose_dir, sizeof compose_dir, "%s/bond-fuzz-XXXXXX",
             tmp && tmp[0] && strlen(tmp) < 32 ? tmp : "/tmp");
    if (!mkdtemp(compose_dir)) {
        compose_dir[0] = '\0';
        return -1;
    }
    for (int k = 0; k < 2; k++)
        snprintf(compose_part_path[k], sizeof compose_part_path[k], "%s/%c.xml", compose_dir, 'a' + k);
    snprintf(compose_name, sizeof compose_name, "%s/fuzz.xml", compose_dir);
    atexit(compose_remove_dir);
    return 0;
}

/* The end of the piece that starts at text (size bytes): the next separator, or the end. */
static size_t compose_piece(const uint8_t *text, size_t size)
{
    const size_t n = sizeof COMPOSE_SEPARATOR - 1;
    for (size_t at = 0; at + n <= size; at++)
        if (memcmp(text + at, COMPOSE_SEPARATOR, n) == 0) return at;
    return size;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size > 1 << 16 || compose_make_dir() < 0) return 0;
    const size_t separator = sizeof COMPOSE_SEPARATOR - 1;
    size_t composite = compose_piece(data, size), at = composite;
    for (int k = 0; k < 2; k++) {
        unlink(compose_part_path[k]);
        if (at >= size) continue;
        at += separator;
        size_t length = compose_piece(data + at, size - at);
        FILE *file = fopen(compose_part_path[k], "wb");
        if (!file) return 0;
        size_t written = fwrite(data + at, 1, length, file);
        if (fclose(file) != 0 || written != length) return 0;
        at += length;
    }

    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load_memory((const char *)data, composite, compose_name, diags);
    if (graph) {
        if (bg_graph_assign_causality(graph, diags) == BG_OK) {
            BgSystem *system = bg_system_build(graph, diags);
            if (system) {
                char *text = bg_system_print(system, 1);
                bg_free(text);
                bg_model_free(bg_model_compile(system, NULL, 0, NULL, 0, diags));
            }
            bg_system_free(system);
        }
        char *report = bg_graph_causality_report(graph);
        bg_free(report);
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
    return 0;
}
