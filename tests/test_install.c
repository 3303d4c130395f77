/* The installed library used as the README says: `make install DESTDIR=TMP PREFIX=/usr/local`,
 * then a small C program with #include <libbond/bond.h> that loads tests/models/rlc.xml,
 * simulates it to t = 2 and prints the column names and the last row, built twice against
 * the DESTDIR tree: through `pkg-config --cflags --libs libbond` with the rpath of
 * `pkg-config --variable=libdir libbond` (it must load that libbond.so), and through
 * libbond-static.pc (it must load no libbond.so at all, with no library path given). Both
 * must print what `bond simulate` writes in its CSV's header and last row. The installed
 * documents, schema and valgrind suppressions are checked to be there, and `make uninstall`
 * to remove every file again. The .pc files name their prefix relative to their own
 * directory, so PKG_CONFIG_PATH alone finds a DESTDIR install.
 *
 * Skipped, with a note, where cc, pkg-config or make is missing. */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

static char work_dir[64];

/* The program a user writes: only the installed header and library. */
static const char program_text[] =
    "#include <stdio.h>\n"
    "#include <stdlib.h>\n"
    "#include <libbond/bond.h>\n"
    "\n"
    "typedef struct { double *last; int n; } Last;\n"
    "\n"
    "static int keep(void *user, const double *row, int n_columns)\n"
    "{\n"
    "    Last *last = user;\n"
    "    for (int i = 0; i < n_columns && i < last->n; i++) last->last[i] = row[i];\n"
    "    return 0;\n"
    "}\n"
    "\n"
    "int main(int argc, char **argv)\n"
    "{\n"
    "    if (argc != 2) return 2;\n"
    "    BgDiags *diags = bg_diags_new();\n"
    "    BgGraph *graph = bg_graph_load(argv[1], diags);\n"
    "    BgSystem *system = NULL;\n"
    "    BgModel *model = NULL;\n"
    "    if (graph && bg_graph_assign_causality(graph, diags) == BG_OK)\n"
    "        system = bg_system_build(graph, diags);\n"
    "    if (system) model = bg_model_compile(system, NULL, 0, NULL, 0, diags);\n"
    "    if (!model) {\n"
    "        char line[1024];\n"
    "        for (int i = 0; i < bg_diags_count(diags); i++) {\n"
    "            bg_diag_format(bg_diags_get(diags, i), line, sizeof line);\n"
    "            fprintf(stderr, \"%s\\n\", line);\n"
    "        }\n"
    "        return 1;\n"
    "    }\n"
    "    Last last = {calloc((size_t)bg_model_n_columns(model), sizeof(double)),\n"
    "                 bg_model_n_columns(model)};\n"
    "    BgSimOptions options;\n"
    "    bg_sim_options_init(&options);\n"
    "    options.t_end = 2;\n"
    "    options.on_row = keep;\n"
    "    options.user = &last;\n"
    "    if (!last.last || bg_simulate(model, &options, NULL, diags) != BG_OK) return 1;\n"
    "    for (int i = 0; i < last.n; i++)\n"
    "        printf(\"%s%s\", i ? \",\" : \"\", bg_model_column_name(model, i));\n"
    "    printf(\"\\n\");\n"
    "    for (int i = 0; i < last.n; i++) printf(\"%s%.17g\", i ? \",\" : \"\", last.last[i]);\n"
    "    printf(\"\\n\");\n"
    "    free(last.last);\n"
    "    bg_model_free(model);\n"
    "    bg_system_free(system);\n"
    "    bg_graph_free(graph);\n"
    "    bg_diags_free(diags);\n"
    "    return 0;\n"
    "}\n";

static const char *in_dir(const char *name)
{
    static char paths[4][256];
    static int next;
    char *path = paths[next++ % 4];
    snprintf(path, sizeof paths[0], "%s/%s", work_dir, name);
    return path;
}

/* The last line of text (without its '\n') into line. */
static void last_line(const char *text, char *line, size_t size)
{
    size_t length = strlen(text);
    while (length > 0 && text[length - 1] == '\n') length--;
    size_t start = length;
    while (start > 0 && text[start - 1] != '\n') start--;
    snprintf(line, size, "%.*s", (int)(length - start), text + start);
}

/* The program's two lines against the CSV's header and last row: the same names, and numbers
 * within 1e-12 relative (the same library and tolerances: they should agree to the bit). */
static void check_output(const char *what, const char *output_name, const char *csv)
{
    char *output = read_whole_file(in_dir(output_name), NULL);
    CHECK_MSG(output != NULL, "%s: no output", what);
    if (!output) return;
    size_t header_length = strcspn(csv, "\n");
    CHECK_MSG(strncmp(output, csv, header_length) == 0 && output[header_length] == '\n',
              "%s: the columns differ from bond simulate's:\n  %.*s\n  %.*s", what,
              (int)strcspn(output, "\n"), output, (int)header_length, csv);
    char got[4096], want[4096];
    last_line(output, got, sizeof got);
    last_line(csv, want, sizeof want);
    char *got_at = got, *want_at = want;
    int n = 0, agree = 1;
    while (*got_at && *want_at) {
        char *got_end, *want_end;
        double a = strtod(got_at, &got_end), b = strtod(want_at, &want_end);
        if (got_end == got_at || want_end == want_at) {
            agree = 0;
            break;
        }
        if (!(fabs(a - b) <= 1e-12 * fmax(fabs(a), fabs(b)) + 1e-300)) agree = 0;
        n++;
        got_at = got_end + (*got_end == ',');
        want_at = want_end + (*want_end == ',');
    }
    CHECK_MSG(agree && !*got_at && !*want_at && n >= 3 && strncmp(want, "2,", 2) == 0,
              "%s: the last row differs from bond simulate's:\n  %s\n  %s", what, got, want);
    free(output);
}

void suite_install(void)
{
    const char *root = getenv("BG_ROOT");
    const char *bond = getenv("BG_BOND");
    if (!root || !bond) {
        th_fail(__FILE__, __LINE__, "BG_ROOT or BG_BOND is not set: run the tests with `make check`");
        return;
    }
    if (run_shellf("command -v cc >/dev/null 2>&1 && command -v pkg-config >/dev/null 2>&1 &&"
                   " command -v make >/dev/null 2>&1") != 0) {
        fprintf(stderr, "  note: cc, pkg-config or make not found: the install test is skipped\n");
        return;
    }
    snprintf(work_dir, sizeof work_dir, "/tmp/bond-install-XXXXXX");
    if (!mkdtemp(work_dir)) {
        th_fail(__FILE__, __LINE__, "cannot make a temporary directory");
        return;
    }
    /* A make of its own: not the jobserver or flags of the make that runs the tests. */
    const char *make = "env -u MAKEFLAGS -u MFLAGS -u MAKELEVEL make -s --no-print-directory";
    int installed = run_shellf("cd '%s' && %s install DESTDIR='%s' PREFIX=/usr/local > '%s' 2>&1",
                               root, make, in_dir("dest"), in_dir("install.log"));
    CHECK_MSG(installed == 0, "make install DESTDIR=... failed: see %s", in_dir("install.log"));
    if (installed != 0) return; /* the directory stays, for the log */

    static const char *const files[] = {
        "bin/bond", "include/libbond/bond.h", "lib/libbond.a", "lib/libbond.so",
        "lib/pkgconfig/libbond.pc", "lib/pkgconfig/libbond-static.pc",
        "share/man/man1/bond.1", "share/doc/libbond/format.md", "share/libbond/bondgraph.rng",
        "share/libbond/valgrind.supp",
    };
    for (size_t i = 0; i < sizeof files / sizeof files[0]; i++) {
        char path[512];
        snprintf(path, sizeof path, "%s/usr/local/%s", in_dir("dest"), files[i]);
        CHECK_MSG(access(path, R_OK) == 0, "make install did not install %s", files[i]);
    }
    CHECK_MSG(run_shellf("grep -q '/usr/local/share/doc/libbond/format.md' "
                         "'%s/usr/local/share/man/man1/bond.1'", in_dir("dest")) == 0,
              "the installed man page does not name the installed format.md");

    FILE *program = fopen(in_dir("prog.c"), "w");
    CHECK_MSG(program && fputs(program_text, program) >= 0 && fclose(program) == 0,
              "cannot write %s", in_dir("prog.c"));
    char pkg_env[512];
    snprintf(pkg_env, sizeof pkg_env, "PKG_CONFIG_PATH='%s/usr/local/lib/pkgconfig'",
             in_dir("dest"));

    /* Shared, with the rpath the README gives. */
    int built = run_shellf("cd '%s' && export %s && cc -std=c11 prog.c -o prog-shared "
                           "$(pkg-config --cflags --libs libbond) "
                           "-Wl,-rpath,$(pkg-config --variable=libdir libbond) > cc-shared.log 2>&1",
                           work_dir, pkg_env);
    CHECK_MSG(built == 0, "the program does not build with pkg-config libbond: see %s",
              in_dir("cc-shared.log"));
    int ran = built == 0 ? run_shellf("cd '%s' && env -u LD_LIBRARY_PATH ./prog-shared "
                                      "'%s/tests/models/rlc.xml' > shared.out 2> shared.err",
                                      work_dir, root)
                         : -1;
    CHECK_MSG(built != 0 || ran == 0, "prog-shared failed: see %s", in_dir("shared.err"));
    /* the loader lists what it loads: the installed libbond.so, from DESTDIR */
    CHECK_MSG(built != 0 || run_shellf("cd '%s' && LD_TRACE_LOADED_OBJECTS=1 ./prog-shared | "
                                       "grep 'libbond\\.so' | grep -q '%s/usr/local/lib'",
                                       work_dir, in_dir("dest")) == 0,
              "prog-shared does not load the installed libbond.so");

    /* Static, as the README gives it: no libbond.so needed where it runs. */
    int built_static = run_shellf("cd '%s' && export %s && cc -std=c11 prog.c -o prog-static "
                                  "$(pkg-config --cflags --libs libbond-static) "
                                  "> cc-static.log 2>&1",
                                  work_dir, pkg_env);
    CHECK_MSG(built_static == 0, "the program does not build with pkg-config libbond-static: "
              "see %s", in_dir("cc-static.log"));
    int ran_static = built_static == 0
                         ? run_shellf("cd '%s' && env -u LD_LIBRARY_PATH ./prog-static "
                                      "'%s/tests/models/rlc.xml' > static.out 2> static.err",
                                      work_dir, root)
                         : -1;
    CHECK_MSG(built_static != 0 || ran_static == 0, "prog-static failed: see %s",
              in_dir("static.err"));
    CHECK_MSG(built_static != 0 || run_shellf("cd '%s' && LD_TRACE_LOADED_OBJECTS=1 "
                                              "./prog-static | grep -q libbond", work_dir) != 0,
              "prog-static loads a libbond shared library");

    /* What both must print: bond simulate's header and last row. */
    int simulated = run_shellf("'%s' simulate '%s/tests/models/rlc.xml' -t 2 -q -o '%s'", bond,
                               root, in_dir("bond.csv"));
    char *csv = simulated == 0 ? read_whole_file(in_dir("bond.csv"), NULL) : NULL;
    CHECK_MSG(csv != NULL, "bond simulate tests/models/rlc.xml -t 2 failed");
    if (csv && ran == 0) check_output("prog-shared", "shared.out", csv);
    if (csv && ran_static == 0) check_output("prog-static", "static.out", csv);
    free(csv);

    int removed = run_shellf("cd '%s' && %s uninstall DESTDIR='%s' PREFIX=/usr/local "
                             ">> '%s' 2>&1", root, make, in_dir("dest"), in_dir("install.log"));
    CHECK_MSG(removed == 0, "make uninstall failed: see %s", in_dir("install.log"));
    CHECK_MSG(run_shellf("test -z \"$(find '%s' ! -type d)\"", in_dir("dest")) == 0,
              "make uninstall left files in %s", in_dir("dest"));
    /* kept after a failure, for its logs */
    if (th_failed == 0 && run_shellf("rm -rf '%s'", work_dir) != 0)
        th_fail(__FILE__, __LINE__, "cannot remove %s", work_dir);
}
