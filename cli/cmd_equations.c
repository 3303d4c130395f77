/* bond equations FILE: prints the state equations, as text or LaTeX. */
#include <stdio.h>
#include <string.h>

#include "cli.h"

const char cmd_equations_usage[] =
    "Usage: bond equations FILE [--latex] [--timings]\n"
    "\n"
    "Loads FILE, assigns causality and prints the state equations: one line per state\n"
    "derivative, then one per output.\n"
    "\n"
    "Options:\n"
    "      --latex     print LaTeX instead of plain text\n"
    "      --timings   print each stage's wall time on stderr (\"timing STAGE SECONDS s\")\n"
    "  -h, --help      show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input, 2 bad usage.\n";

int cmd_equations(int argc, char **argv)
{
    static const CliOption specs[] = {
        {'h', 'h', "help", 0}, {'L', 0, "latex", 0}, {'M', 0, "timings", 0}, {0, 0, NULL, 0}};
    const char *path;
    int latex = 0;
    int status = cli_parse_file_command(argc, argv, cmd_equations_usage, specs, &latex, &path);
    if (status) return status == CLI_HELP_SHOWN ? CLI_EXIT_OK : status;

    BgDiags *diags = bg_diags_new();
    if (!diags) {
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }
    int failed = 1;
    BgSystem *system = NULL;
    double start = cli_now_seconds();
    BgGraph *graph = cli_load_graph(path, diags);
    start = cli_stage_done(CLI_STAGE_LOAD, start);
    if (graph) {
        bg_graph_assign_causality(graph, diags);
        start = cli_stage_done(CLI_STAGE_CAUSALITY, start);
        system = bg_system_build(graph, diags);
        start = cli_stage_done(CLI_STAGE_EQUATIONS, start);
    }
    if (system) {
        char *text = bg_system_print(system, latex);
        if (text) {
            fputs(text, stdout);
            if (*text && text[strlen(text) - 1] != '\n') fputc('\n', stdout);
            bg_free(text);
            failed = 0;
        } else {
            cli_message("out of memory");
        }
    }
    if (failed)
        cli_print_failure(diags, cli_display_name(path), "equations");
    else
        cli_print_diags(diags);
    if (bg_diags_errors(diags) > 0) failed = 1;
    status = cli_finish_stdout(failed ? CLI_EXIT_INPUT : CLI_EXIT_OK);
    start = cli_stage_done(CLI_STAGE_OUTPUT, start);
    if (cli_free_at_exit()) {
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    cli_stage_done(CLI_STAGE_FREE, start);
    return status;
}
