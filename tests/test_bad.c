/* Broken models: every file tests/bad/NAME.xml opens with the error it must produce,
 *
 *     <!-- expect: LINE: MESSAGE-SUBSTRING -->
 *
 * and nothing else comes before that comment (so these files have no XML declaration: it
 * would have to come first). The text may end with the stage that must report the error,
 * written as a diagnostic ends: "... [load]". A file may state several errors, one such
 * comment a line; then they must be all it produces: exactly those diagnostics and no other
 * (independent mistakes are all reported, and a rejected object causes no follow-up errors).
 *
 * The runner loads each file; if it loads, it assigns causality and builds the equations,
 * since some mistakes only show there. Each stated error must be among the diagnostics, an
 * error at that line containing that text, and every diagnostic must name the file. Loading
 * itself keeps its promise either way: a file that does not load has only diagnostics of the
 * stage "load", and a file that loads had no error while loading. The files double as the seed
 * corpus of the loader's fuzz target: keep them small. */
#include <dirent.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"

enum { MAX_EXPECT = 16 };

typedef struct {
    int line;
    char text[512];
    char stage[32]; /* "" when any stage may report it */
} Expect;

/* Parses one line "<!-- expect: LINE: TEXT -->\n" into expect; -1 if it is not one. */
static int parse_expect(char *line_text, Expect *expect)
{
    static const char prefix[] = "<!-- expect: ";
    if (strncmp(line_text, prefix, sizeof prefix - 1) != 0) return -1;
    char *rest = line_text + sizeof prefix - 1;
    char *end;
    long line = strtol(rest, &end, 10);
    if (end == rest || *end != ':' || end[1] != ' ') return -1;
    rest = end + 2;
    char *close = strstr(rest, " -->");
    if (!close || close == rest) return -1;
    *close = '\0';
    expect->line = (int)line;
    expect->stage[0] = '\0';
    char *stage = strrchr(rest, '[');
    if (stage && stage > rest && stage[-1] == ' ' && close[-1] == ']') {
        snprintf(expect->stage, sizeof expect->stage, "%.*s", (int)(close - 1 - (stage + 1)),
                 stage + 1);
        stage[-1] = '\0';
    }
    snprintf(expect->text, sizeof expect->text, "%s", rest);
    return 0;
}

/* Reads the expect comments that open path into expect[]; returns how many (0 if the first
 * line is not one), -1 if path cannot be read. */
static int read_expects(const char *path, Expect *expect)
{
    FILE *file = fopen(path, "rb");
    if (!file) return -1;
    char line_text[700];
    int n = 0;
    while (n < MAX_EXPECT && fgets(line_text, sizeof line_text, file) &&
           parse_expect(line_text, &expect[n]) == 0)
        n++;
    fclose(file);
    return n;
}

static int by_name(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* bg_model_compile_runtime reports what bg_model_compile reported into diags at the stage
 * "compile", message for message. */
static void check_runtime_compile(const char *name, const BgSystem *system, const BgDiags *diags)
{
    BgDiags *runtime = bg_diags_new();
    if (!runtime) return;
    bg_model_free(bg_model_compile_runtime(system, NULL, NULL, 0, NULL, 0, runtime));
    int n_folded = 0, n_same = 0, n_runtime = bg_diags_count(runtime);
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        if (!diag->stage || strcmp(diag->stage, "compile") != 0) continue;
        const BgDiag *other = n_folded < n_runtime ? bg_diags_get(runtime, n_folded) : NULL;
        n_same += other && other->severity == diag->severity && other->line == diag->line &&
                  strcmp(other->message, diag->message) == 0;
        n_folded++;
    }
    CHECK_MSG(n_same == n_folded && n_runtime == n_folded,
              "%s: the runtime compile reported %d diagnostics, %d of the folded compile's %d",
              name, n_runtime, n_same, n_folded);
    bg_diags_free(runtime);
}

static void run_file(const char *path, const char *name)
{
    Expect expect[MAX_EXPECT];
    int n_expect = read_expects(path, expect);
    if (n_expect <= 0) {
        CHECK_MSG(0, "%s: first line is not <!-- expect: LINE: MESSAGE -->", name);
        return;
    }
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = bg_graph_load(path, diags);
    int loaded = graph != NULL, load_kept_promise = 1;
    if (graph) {
        load_kept_promise = bg_diags_errors(diags) == 0;
        if (bg_graph_assign_causality(graph, diags) == BG_OK) {
            BgSystem *system = bg_system_build(graph, diags);
            /* and compiled with the file's own parameters, as bond check does */
            if (system) bg_model_free(bg_model_compile(system, NULL, 0, NULL, 0, diags));
            /* runtime parameters are checked as folded ones are: the same compile errors */
            if (system) check_runtime_compile(name, system, diags);
            bg_system_free(system);
        }
        bg_graph_free(graph);
    } else {
        for (int i = 0; i < bg_diags_count(diags); i++) {
            const char *stage = bg_diags_get(diags, i)->stage;
            if (!stage || strcmp(stage, "load") != 0) load_kept_promise = 0;
        }
    }
    int n_diags = bg_diags_count(diags);
    char *matched = calloc((size_t)n_diags + 1, 1); /* diagnostic i answers a stated error */
    if (!matched) CHECK_MSG(0, "%s: out of memory", name);
    int all_found = matched != NULL, named = 1;
    for (int e = 0; e < n_expect && matched; e++) {
        int found = 0;
        for (int i = 0; i < n_diags && !found; i++) {
            const BgDiag *diag = bg_diags_get(diags, i);
            if (!matched[i] && diag->severity == BG_ERROR && diag->file &&
                strcmp(diag->file, path) == 0 && diag->line == expect[e].line &&
                strstr(diag->message, expect[e].text) &&
                (!expect[e].stage[0] || (diag->stage && strcmp(diag->stage, expect[e].stage) == 0)))
                matched[i] = found = 1;
        }
        CHECK_MSG(found, "%s: expected an error at line %d containing \"%s\"%s%s%s", name,
                  expect[e].line, expect[e].text, expect[e].stage[0] ? " [" : "", expect[e].stage,
                  expect[e].stage[0] ? "]" : "");
        all_found &= found;
    }
    free(matched);
    for (int i = 0; i < n_diags; i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        /* a composition may also report a part's own errors, against the part's file */
        if (!(diag->file &&
              (strcmp(diag->file, path) == 0 || strstr(diag->file, "/tests/bad/parts/"))))
            named = 0;
    }
    int only_those = n_expect == 1 || n_diags == n_expect;
    CHECK_MSG(bg_diags_errors(diags) > 0, "%s: no error reported", name);
    CHECK_MSG(named, "%s: a diagnostic does not name the file", name);
    CHECK_MSG(load_kept_promise, "%s: %s", name,
              loaded ? "it loads, with an error"
                     : "it does not load, and a diagnostic is not of the stage \"load\"");
    if (n_expect > 1)
        CHECK_MSG(only_those, "%s: %d diagnostics for the %d errors stated", name, n_diags,
                  n_expect);
    if (!all_found || !named || !load_kept_promise || !only_those) {
        for (int i = 0; i < n_diags; i++) {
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
        if (n == capacity) {
            int grown = capacity ? 2 * capacity : 64;
            char **more = realloc(names, (size_t)grown * sizeof *names);
            if (!more) break;
            names = more;
            capacity = grown;
        }
        names[n] = strdup(entry->d_name);
        if (names[n]) n++;
    }
    closedir(dir);
    if (n > 1) qsort(names, (size_t)n, sizeof *names, by_name); /* a stable order for the report */
    CHECK_MSG(n >= 20, "only %d files in %s", n, dir_path);
    for (int i = 0; i < n; i++) {
        char path[1024];
        snprintf(path, sizeof path, "%s/%s", dir_path, names[i]);
        run_file(path, names[i]);
        free(names[i]);
    }
    free(names);
}
