/* bond equations FILE: prints the state equations, as text or LaTeX. */
#include "cli.h"

const char cmd_equations_usage[] =
    "Usage: bond equations FILE [--latex] [--numeric] [--no-greek] [--timings]\n"
    "\n"
    "Loads FILE, assigns causality and prints what a reader needs, each list in the order\n"
    "it is needed: \"# parameters\" with their expressions, values and units (k2 = 2*k =\n"
    "16 N/m), \"# signals\" (a connected input reads ctl.phi = board.phi), \"# equations\"\n"
    "(one line per state derivative, d(x)/dt = ..., then the eliminated states and the\n"
    "algebraic equations) and \"# outputs\". Expressions are simplified for reading (common\n"
    "factors cancelled, like terms collected), and a rate that reads the derivative of a\n"
    "state in derivative causality is printed solved for its own rate.\n"
    "\n"
    "Options:\n"
    "      --latex     print one LaTeX align* block instead (rates as \\dot{x}, bond\n"
    "                  variables as e_{b3} and f_{b3})\n"
    "      --numeric   the parameters by their values in the equations\n"
    "      --no-greek  LaTeX names as written (alpha1, not the Greek letter)\n"
    "      --timings   print each stage's wall time on stderr (\"timing STAGE SECONDS s\")\n"
    "  -h, --help      show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input, 2 bad usage.\n";

/* Causality, the equations, and their text. */
static int equations_stages(CliFileRun *run, const CliFileArgs *args)
{
    bg_graph_assign_causality(run->graph, run->diags);
    run->stage_started = cli_stage_done(CLI_STAGE_CAUSALITY, run->stage_started);
    run->system = bg_system_build(run->graph, run->diags);
    run->stage_started = cli_stage_done(CLI_STAGE_EQUATIONS, run->stage_started);
    if (!run->system) return -1;
    unsigned flags = (args->latex ? BG_PRINT_LATEX : 0) | (args->numeric ? BG_PRINT_NUMERIC : 0) |
                     (args->no_greek ? BG_PRINT_NO_GREEK : 0);
    return cli_print_text(bg_system_print_all(run->system, flags));
}

int cmd_equations(int argc, char **argv)
{
    static const CliOption options[] = {
        {'h', 'h', "help", 0},     {'L', 0, "latex", 0},    {'N', 0, "numeric", 0},
        {'G', 0, "no-greek", 0},   {'M', 0, "timings", 0},  {0, 0, NULL, 0}};
    CliFileArgs args;
    if (cli_parse_file_args(argc, argv, options, &args) < 0) return CLI_EXIT_USAGE;
    if (args.help) return cli_print_usage(cmd_equations_usage);
    return cli_run_file_command(&args, "equations", equations_stages);
}
