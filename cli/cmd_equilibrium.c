/* bond equilibrium FILE: the states at which every rate is zero (bg_model_equilibrium, KINSOL),
 * one "NAME = VALUE" line per state on stdout. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "csv.h"

const char cmd_equilibrium_usage[] =
    "Usage: bond equilibrium FILE [OPTION]...\n"
    "\n"
    "Solves f(x) = 0 for the states of FILE (with a DAE's algebraic unknowns: F(t, y, 0) = 0)\n"
    "by Newton's method (KINSOL, SUNDIALS) with the model's analytic Jacobian, from the initial\n"
    "state as the guess, the sources at time T. Prints one line \"STATE = VALUE\" per state,\n"
    "then \"max |rate| = VALUE\" at the solution; says when there is none near the guess and\n"
    "why (no convergence, a singular Jacobian: a family of equilibria).\n"
    "\n"
    "Options:\n"
    "  -p, --param NAME=EXPR    set parameter NAME to a number or an expression of the\n"
    "                           parameters, e.g. -p k=2*m (repeatable)\n"
    "      --init STATE=VALUE   the guess for STATE (repeatable; default its initial value)\n"
    "      --at-time T          the time at which the sources are taken (default 0)\n"
    "  -h, --help               show this help\n"
    "\n"
    "Exit status: 0 when an equilibrium was found, 1 when not or on bad input, 2 on bad usage.\n";

/* The equilibrium's lines; the largest rate there, as a check anyone can read. 0 or -1. */
static int print_equilibrium(const BgModel *model, const double *x, double t)
{
    int n = bg_model_n_states(model);
    double *rates = calloc((size_t)n + 1, sizeof(double));
    char number[CSV_NUMBER_MAX];
    if (!rates) return -1;
    if (n == 0) printf("(no states)\n");
    for (int i = 0; i < n; i++) {
        csv_format_double(number, x[i]);
        printf("%s = %s\n", bg_model_state_name(model, i), number);
    }
    double largest = 0;
    if (bg_model_eval_rates(model, t, x, rates) == BG_OK) {
        for (int i = 0; i < n; i++) largest = fmax(largest, fabs(rates[i]));
        csv_format_double(number, largest);
        printf("max |rate| = %s\n", number);
    }
    free(rates);
    return 0;
}

int cmd_equilibrium(int argc, char **argv)
{
    CliModelArgs args;
    int exit_status = CLI_EXIT_USAGE;
    if (cli_parse_model_args("equilibrium", argc, argv, 0, &args) < 0) {
        if (!args.params || !args.inits) exit_status = CLI_EXIT_INPUT; /* out of memory */
    } else if (args.help) {
        exit_status = cli_print_usage(cmd_equilibrium_usage);
    } else {
        CliModel run;
        exit_status = CLI_EXIT_INPUT;
        double *x = NULL;
        if (cli_compile_model(&args, &run) == 0 &&
            (x = calloc((size_t)bg_model_n_states(run.model) + 1, sizeof *x)) != NULL &&
            bg_model_equilibrium(run.model, args.t, bg_model_initial_state(run.model), x,
                                 run.diags) == BG_OK &&
            print_equilibrium(run.model, x, args.t) == 0)
            exit_status = CLI_EXIT_OK;
        free(x);
        exit_status = cli_end_model(&run, exit_status);
    }
    cli_model_args_free(&args);
    return exit_status;
}
