/* bond: the command-line face of libbond. main dispatches to the command named by its first
 * argument (cmd_*.c, one file each, with its usage text) and answers --help and --version
 * itself; cli.h says what the command files share.
 *
 * It loads a bond-graph file and runs the stages the command asks for (check, equations,
 * simulate, render), or prints the schema of the file format. */
#include <stdio.h>
#include <string.h>

#include "cli.h"

static const char main_usage[] =
    "Usage: bond COMMAND [OPTION]... [FILE]\n"
    "       bond --help | --version\n"
    "\n"
    "Checks, derives the equations of, simulates and draws bond graphs written in XML\n"
    "(the format: docs/format.md, or `bond schema`): the one- and two-port elements,\n"
    "junctions, multiport storage <field>s, <table>s for table(NAME, x), switched laws\n"
    "(if, sign, step, sat, pulse: their events found by the solver) and units.\n"
    "\n"
    "Commands:\n"
    "  check FILE            assign causality; report states, derivative causality,\n"
    "                        algebraic loops and conflicts\n"
    "  equations FILE        print the state equations (--latex for LaTeX)\n"
    "  simulate FILE -t T    simulate from t = 0 to T and write CSV\n"
    "  equilibrium FILE      the states at which every rate is zero (Newton, KINSOL)\n"
    "  linearize FILE        the state matrix A = df/dx and its eigenvalues\n"
    "  ph FILE               the port-Hamiltonian form: H, J, R, g, D, with its checks\n"
    "  render FILE           draw the bond graph through Graphviz (SVG, PNG, PDF or DOT)\n"
    "  plot CSV -o OUT       draw columns of a CSV against t (SVG, PNG or PDF)\n"
    "  report FILE -o OUT.html  one HTML page: the live drawing, equations, PH form,\n"
    "                        parameters and energy audit of a run\n"
    "  export-c FILE -o DIR  the model as plain C99: rates or residual, Jacobian, outputs,\n"
    "                        H, parameters as a struct (--with-solver: an IDA main too)\n"
    "  export-fmu FILE -o MODEL.fmu  an FMI 2.0 FMU (Model Exchange and Co-Simulation)\n"
    "  schema                print the RELAX NG schema of the file format\n"
    "  help [COMMAND]        show this help, or the help of COMMAND\n"
    "\n"
    "FILE may be - for standard input. Run 'bond COMMAND --help' for a command's options.\n"
    "Exit status: 0 success, 1 bad input (file, model or solver failure), 2 bad usage.\n";

typedef struct {
    const char *name;
    const char *usage;
    int (*run)(int argc, char **argv); /* argv[0] is the command's name */
} Command;

static const Command commands[] = {
    {"check", cmd_check_usage, cmd_check},
    {"equations", cmd_equations_usage, cmd_equations},
    {"simulate", cmd_simulate_usage, cmd_simulate},
    {"render", cmd_render_usage, cmd_render},
    {"plot", cmd_plot_usage, cmd_plot},
    {"equilibrium", cmd_equilibrium_usage, cmd_equilibrium},
    {"linearize", cmd_linearize_usage, cmd_linearize},
    {"ph", cmd_ph_usage, cmd_ph},
    {"report", cmd_report_usage, cmd_report},
    {"export-c", cmd_export_c_usage, cmd_export_c},
    {"export-fmu", cmd_export_fmu_usage, cmd_export_fmu},
    {"sweep", cmd_sweep_usage, cmd_sweep},
    {"schema", cmd_schema_usage, cmd_schema},
};

static const Command *find_command(const char *name)
{
    for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
        if (strcmp(commands[i].name, name) == 0) return &commands[i];
    return NULL;
}

/* bond help [COMMAND]: the main help, or the command's. */
static int print_help(const char *name)
{
    if (!name) return cli_print_usage(main_usage);
    const Command *command = find_command(name);
    if (!command) {
        cli_message("unknown command '%s'\nTry 'bond --help'.", name);
        return CLI_EXIT_USAGE;
    }
    return cli_print_usage(command->usage);
}

int main(int argc, char **argv)
{
    double main_started = cli_now_seconds();
    if (argc < 2) {
        fputs(main_usage, stderr);
        return CLI_EXIT_USAGE;
    }
    const char *first = argv[1];
    if (strcmp(first, "--help") == 0 || strcmp(first, "-h") == 0) return print_help(NULL);
    if (strcmp(first, "--version") == 0 || strcmp(first, "-V") == 0) {
        printf("bond (libbond) %s\n", BG_VERSION);
        return cli_finish_stdout(CLI_EXIT_OK);
    }
    if (strcmp(first, "help") == 0) return print_help(argc < 3 ? NULL : argv[2]);
    const Command *command = find_command(first);
    if (!command) {
        cli_message(first[0] == '-' ? "unknown option '%s'\nTry 'bond --help'."
                                    : "unknown command '%s'\nTry 'bond --help'.",
                    first);
        return CLI_EXIT_USAGE;
    }
    int status = command->run(argc - 1, argv + 1);
    cli_print_timings(main_started);
    return status;
}
