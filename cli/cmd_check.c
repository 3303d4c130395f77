/* bond check FILE: assigns causality and builds the state equations; prints the causality
 * report on stdout and every diagnostic on stderr. */
#include "cli.h"

const char cmd_check_usage[] =
    "Usage: bond check FILE [--timings]\n"
    "\n"
    "Loads FILE, assigns causality, builds the state equations and compiles them with the\n"
    "file's parameters (a parameter that is not finite, an inertance or capacitance of 0 is\n"
    "an error; a negative one a warning). Prints the causality\n"
    "report (states, storage elements in derivative causality, algebraic loops, conflicts)\n"
    "on stdout and every diagnostic on stderr as \"file:line: error: message [stage]\".\n"
    "When a parameter, signal, output or integral has a unit (unit=\"N s/m\"), the\n"
    "dimensions of every law and sum are checked too (docs/format.md, Units).\n"
    "\n"
    "Options:\n"
    "      --timings   print each stage's wall time on stderr (\"timing STAGE SECONDS s\")\n"
    "  -h, --help      show this help\n"
    "\n"
    "Exit status: 0 when there is no error, 1 when there is one, 2 on bad usage.\n";

/* Causality, its report, then the equations when the graph is causal. */
static int check_stages(CliFileRun *run, const CliFileArgs *args)
{
    (void)args;
    BgStatus causality = bg_graph_assign_causality(run->graph, run->diags);
    run->stage_started = cli_stage_done(CLI_STAGE_CAUSALITY, run->stage_started);
    int printed = cli_print_text(bg_graph_causality_report(run->graph));
    run->stage_started = cli_stage_done(CLI_STAGE_OUTPUT, run->stage_started);
    /* With causal problems the equations cannot be built: asking would only repeat them. */
    if (causality != BG_OK) return -1;
    run->system = bg_system_build(run->graph, run->diags);
    run->stage_started = cli_stage_done(CLI_STAGE_EQUATIONS, run->stage_started);
    if (!run->system) return -1;
    /* the numbers too, with the file's own parameters: what is 0, negative or not finite */
    BgModel *model = bg_model_compile(run->system, NULL, 0, NULL, 0, run->diags);
    run->stage_started = cli_stage_done(CLI_STAGE_COMPILE, run->stage_started);
    int compiled = model != NULL;
    bg_model_free(model);
    return compiled && printed == 0 ? 0 : -1;
}

int cmd_check(int argc, char **argv)
{
    static const CliOption options[] = {
        {'h', 'h', "help", 0}, {'M', 0, "timings", 0}, {0, 0, NULL, 0}};
    CliFileArgs args;
    if (cli_parse_file_args(argc, argv, options, &args) < 0) return CLI_EXIT_USAGE;
    if (args.help) return cli_print_usage(cmd_check_usage);
    return cli_run_file_command(&args, "check", check_stages);
}
