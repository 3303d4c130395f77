/* Replays the fuzz targets (tests/fuzz/) over their corpora in the normal test run: the XML
 * loader over graphs/, tests/models/, tests/bad/ and tests/fuzz/corpus_load/, the expression
 * parser over tests/fuzz/corpus_expr/, composition over tests/fuzz/corpus_compose/. A crash here is a crash libFuzzer found or could find;
 * the sanitizer build of the suite turns memory errors into failures. The targets are included
 * under other names so that both fit in one binary. */
#include <dirent.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"

#define LLVMFuzzerTestOneInput fuzz_load_one
#include "fuzz/fuzz_load.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_expr_one
#include "fuzz/fuzz_expr.c"
#undef LLVMFuzzerTestOneInput
#define LLVMFuzzerTestOneInput fuzz_compose_one
#include "fuzz/fuzz_compose.c"
#undef LLVMFuzzerTestOneInput

static int replay_dir(const char *relative, int (*target)(const uint8_t *, size_t))
{
    DIR *dir = opendir(th_path(relative));
    if (!dir) return 0;
    int count = 0;
    struct dirent *entry;
    while ((entry = readdir(dir))) {
        if (entry->d_name[0] == '.') continue;
        char path[2048];
        snprintf(path, sizeof path, "%s/%s", th_path(relative), entry->d_name);
        FILE *file = fopen(path, "rb");
        if (!file) continue;
        uint8_t *data = malloc(1 << 20);
        size_t size = data ? fread(data, 1, 1 << 20, file) : 0;
        fclose(file);
        if (data) {
            target(data, size);
            /* every prefix too: truncated files are the commonest hostile input */
            for (size_t cut = 1; cut < size && cut < 4096; cut += 1 + size / 16) target(data, cut);
            count++;
        }
        free(data);
    }
    closedir(dir);
    return count;
}

void suite_corpus(void)
{
    int files = replay_dir("graphs", fuzz_load_one) + replay_dir("tests/models", fuzz_load_one) +
                replay_dir("tests/bad", fuzz_load_one) + replay_dir("tests/fuzz/corpus_load", fuzz_load_one);
    CHECK_MSG(files > 0, "no XML corpus found under %s", th_path("."));
    int expressions = replay_dir("tests/fuzz/corpus_expr", fuzz_expr_one);
    CHECK_MSG(expressions >= 10, "expression corpus has %d files", expressions);
    int composites = replay_dir("tests/fuzz/corpus_compose", fuzz_compose_one);
    CHECK_MSG(composites >= 10, "composition corpus has %d files", composites);
}
