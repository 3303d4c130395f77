/* Broken models: every file tests/bad/NAME.xml states on its first line the error it must produce,
 *
 *     <!-- expect: LINE: MESSAGE-SUBSTRING -->
 *
 * and nothing else comes before that comment (so these files have no XML declaration: it
 * would have to come first). The runner loads each file; if it loads, it assigns causality
 * and builds the equations, since some mistakes only show there. One of the diagnostics must
 * have that line and contain that text, and every diagnostic must name the file. The files
 * double as the seed corpus of the loader's fuzz target: keep them small. */
#include <dirent.h>
#include <stdlib.h>
#include <string.h>

#include "harness.h"
#include "internal.h"

typedef struct {
    int line;
    char text[512];
} Expect;

/* Reads the first line of path into expect; 0 or -1 if it is not an expect comment. */
static int read_expect(const char *path, Expect *expect)
{
    FILE *file = fopen(path, "rb");
    if (!file) return -1;
    char first[700];
    int ok = fgets(first, sizeof first, file) != NULL;
    fclose(file);
    if (!ok) return -1;
    static const char prefix[] = "<!-- expect: ";
    if (strncmp(first, prefix, sizeof prefix - 1) != 0) return -1;
    char *rest = first + sizeof prefix - 1;
    char *end;
    long line = strtol(rest, &end, 10);
    if (end == rest || *end != ':' || end[1] != ' ') return -1;
    rest = end + 2;
    char *close = strstr(rest, " -->");
    if (!close || close == rest) return -1;
    *close = '\0';
    expect->line = (int)line;
    snprintf(expect->text, sizeof expect->text, "%s", rest);
    return 0;
}

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

static void run_file(const char *path, const char *name)
{
    Expect expect;
    if (read_expect(path, &expect) < 0) {
        CHECK_MSG(0, "%s: first line is not <!-- expect: LINE: MESSAGE -->", name);
        return;
    }
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(path, diags);
    if (graph) {
        if (bg_graph_assign_causality(graph, diags) == BG_OK) {
            BgSystem *system = bg_system_build(graph, diags);
            bg_system_free(system);
        }
        bg_graph_free(graph);
    }
    int found = 0, named = 1;
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        int in_file = diag->file && strcmp(diag->file, path) == 0;
        if (diag->severity == BG_ERROR && in_file && diag->line == expect.line &&
            strstr(diag->message, expect.text))
            found = 1;
        /* a composition may also report a part's own errors, against the part's file */
        if (!in_file && !(diag->file && strstr(diag->file, "/tests/bad/parts/"))) named = 0;
    }
    CHECK_MSG(bg_diags_errors(diags) > 0, "%s: no error reported", name);
    CHECK_MSG(found, "%s: expected an error at line %d containing \"%s\"", name, expect.line,
              expect.text);
    CHECK_MSG(named, "%s: a diagnostic does not name the file", name);
    if (!found || !named) {
        for (int i = 0; i < bg_diags_count(diags); i++) {
            char text[1200];
            bg_diag_format(bg_diags_get(diags, i), text, sizeof text);
            fprintf(stderr, "    got: %s\n", text);
        }
    }
    bg_diags_free(diags);
}

void suite_bad(void); /* called by tests/run.c */
void suite_bad(void)
{
    const char *dir_path = th_path("tests/bad");
    DIR *dir = opendir(dir_path);
    CHECK_MSG(dir != NULL, "cannot open %s", dir_path);
    if (!dir) return;
    char **names = NULL;
    int n = 0, capacity = 0;
    for (struct dirent *entry; (entry = readdir(dir)) != NULL;) {
        size_t length = strlen(entry->d_name);
        if (length < 5 || strcmp(entry->d_name + length - 4, ".xml") != 0) continue;
        if (bg_grow(&names, &capacity, n + 1, sizeof *names) < 0) break;
        names[n] = bg_strdup(entry->d_name);
        if (names[n]) n++;
    }
    closedir(dir);
    if (n > 1) qsort(names, (size_t)n, sizeof *names, by_name); /* a stable order for the report */
    CHECK_MSG(n >= 20, "only %d files in %s", n, dir_path);
    for (int i = 0; i < n; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir_path, names[i]);
        run_file(path, names[i]);
        bg_free(names[i]);
    }
    bg_free(names);
}
