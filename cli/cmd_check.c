/* bond check FILE: assigns causality and builds the state equations; prints the causality
 * report on stdout and every diagnostic on stderr. */
#include <stdio.h>
#include <string.h>

#include "cli.h"

const char cmd_check_usage[] =
    "Usage: bond check FILE [--timings]\n"
    "\n"
    "Loads FILE, assigns causality and builds the state equations. Prints the causality\n"
    "report (states, storage elements in derivative causality, algebraic loops, conflicts)\n"
    "on stdout and every diagnostic on stderr as \"file:line: error: message [stage]\".\n"
    "\n"
    "Options:\n"
    "      --timings   print each stage's wall time on stderr (\"timing STAGE SECONDS s\")\n"
    "  -h, --help      show this help\n"
    "\n"
    "Exit status: 0 when there is no error, 1 when there is one, 2 on bad usage.\n";

int cmd_check(int argc, char **argv)
{
    static const CliOption specs[] = {
        {'h', 'h', "help", 0}, {'M', 0, "timings", 0}, {0, 0, NULL, 0}};
    const char *path;
    int status = cli_parse_file_command(argc, argv, cmd_check_usage, specs, NULL, &path);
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
        BgStatus causality = bg_graph_assign_causality(graph, diags);
        start = cli_stage_done(CLI_STAGE_CAUSALITY, start);
        char *report = bg_graph_causality_report(graph);
        if (report) {
            fputs(report, stdout);
            if (*report && report[strlen(report) - 1] != '\n') fputc('\n', stdout);
            bg_free(report);
        } else {
            cli_message("out of memory");
        }
        start = cli_stage_done(CLI_STAGE_OUTPUT, start);
        /* With causal problems the equations cannot be built: asking would only repeat them. */
        if (causality == BG_OK) {
            system = bg_system_build(graph, diags);
            failed = !system || !report;
            start = cli_stage_done(CLI_STAGE_EQUATIONS, start);
        }
    }
    if (failed)
        cli_print_failure(diags, cli_display_name(path), "check");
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
