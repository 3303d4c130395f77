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
    "  -p, --param NAME=VALUE   set parameter NAME to the number VALUE (repeatable)\n"
    "      --init STATE=VALUE   the guess for STATE (repeatable; default its initial value)\n"
    "      --at-time T          the time at which the sources are taken (default 0)\n"
    "  -h, --help               show this help\n"
    "\n"
    "Exit status: 0 when an equilibrium was found, 1 when not or on bad input, 2 on bad usage.\n";

enum { KEY_INIT = 1000, KEY_AT_TIME };

typedef struct {
    const char *path;
    BgSetting *params, *inits;
    int n_params, n_inits;
    double t;
    int help;
} EquilibriumArgs;

/* NAME=VALUE into settings[*count] (the name points into text, cut at '='). 0 or -1. */
static int add_setting(char *text, const char *option, BgSetting *settings, int *count)
{
    size_t length;
    double value;
    if (cli_parse_setting("equilibrium", option, text, &length, &value) < 0) return -1;
    text[length] = '\0';
    settings[(*count)++] = (BgSetting){text, value};
    return 0;
}

static int parse_equilibrium(int argc, char **argv, EquilibriumArgs *args)
{
    static const CliOption options[] = {{'p', 'p', "param", 1}, {KEY_INIT, 0, "init", 1},
                                        {KEY_AT_TIME, 0, "at-time", 1}, {'h', 'h', "help", 0},
                                        {0, 0, NULL, 0}};
    CliParser parser = {"equilibrium", argc, argv, 1, 0};
    const char *value;
    for (int key; (key = cli_next_option(&parser, options, &value)) != CLI_OPT_END;) {
        int status = 0;
        switch (key) {
        case -1: return -1;
        case CLI_OPT_OPERAND:
            if (args->path) return cli_usage_error("equilibrium", "one FILE only");
            args->path = value;
            break;
        case 'p': status = add_setting((char *)value, "-p", args->params, &args->n_params); break;
        case KEY_INIT:
            status = add_setting((char *)value, "--init", args->inits, &args->n_inits);
            break;
        case KEY_AT_TIME:
            if (cli_parse_number(value, &args->t) < 0)
                return cli_usage_error("equilibrium", "--at-time: '%s' is not a number", value);
            break;
        case 'h': args->help = 1; break;
        }
        if (status < 0) return -1;
    }
    if (!args->path && !args->help) return cli_usage_error("equilibrium", "no FILE given");
    return 0;
}

/* The equilibrium's lines; the largest rate there, as a check anyone can read. 0 or -1. */
static int print_equilibrium(const BgModel *model, const double *x, double t, BgDiags *diags)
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
    (void)diags;
    free(rates);
    return 0;
}

int cmd_equilibrium(int argc, char **argv)
{
    EquilibriumArgs args = {NULL, calloc((size_t)argc + 1, sizeof(BgSetting)),
                            calloc((size_t)argc + 1, sizeof(BgSetting)), 0, 0, 0.0, 0};
    int exit_status = CLI_EXIT_INPUT;
    if (!args.params || !args.inits) {
        cli_message("out of memory");
    } else if (parse_equilibrium(argc, argv, &args) < 0) {
        exit_status = CLI_EXIT_USAGE;
    } else if (args.help) {
        exit_status = cli_print_usage(cmd_equilibrium_usage);
    } else {
        BgDiags *diags = bg_diags_new();
        BgGraph *graph = diags ? cli_load_graph(args.path, diags) : NULL;
        BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
        BgModel *model = system ? bg_model_compile(system, args.params, args.n_params, args.inits,
                                                   args.n_inits, diags)
                                : NULL;
        double *x = model ? calloc((size_t)bg_model_n_states(model) + 1, sizeof(double)) : NULL;
        int found = x && bg_model_equilibrium(model, args.t, bg_model_initial_state(model), x,
                                              diags) == BG_OK;
        if (found && print_equilibrium(model, x, args.t, diags) == 0) exit_status = CLI_EXIT_OK;
        cli_print_diags(diags);
        if (bg_diags_errors(diags) > 0) exit_status = CLI_EXIT_INPUT;
        exit_status = cli_finish_stdout(exit_status);
        free(x);
        bg_model_free(model);
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    free(args.params);
    free(args.inits);
    return exit_status;
}
