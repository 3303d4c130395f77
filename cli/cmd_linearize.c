/* bond linearize FILE: the state matrix A = df/dx at the initial state (or a given one), and its
 * eigenvalues with their natural frequencies and damping ratios, on stdout. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "csv.h"

const char cmd_linearize_usage[] =
    "Usage: bond linearize FILE [OPTION]...\n"
    "\n"
    "Linearises FILE at its initial state: prints the state matrix A = df/dx (for a DAE with\n"
    "the algebraic unknowns eliminated), one row per state, then its eigenvalues (LAPACK), each\n"
    "with its natural frequency |s| and damping ratio -Re(s)/|s|.\n"
    "\n"
    "Options:\n"
    "  -p, --param NAME=VALUE   set parameter NAME to the number VALUE (repeatable)\n"
    "      --init STATE=VALUE   the operating point's value of STATE (repeatable)\n"
    "      --at-time T          the time at which the sources are taken (default 0)\n"
    "      --equilibrium        linearise at the equilibrium found from that point instead\n"
    "  -h, --help               show this help\n"
    "\n"
    "Exit status: 0 on success, 1 on bad input or a failure, 2 on bad usage.\n";

enum { KEY_INIT = 1000, KEY_AT_TIME, KEY_EQUILIBRIUM };

typedef struct {
    const char *path;
    BgSetting *params, *inits;
    int n_params, n_inits, equilibrium, help;
    double t;
} LinearizeArgs;

static int add_setting(char *text, const char *option, BgSetting *settings, int *count)
{
    size_t length;
    double value;
    if (cli_parse_setting("linearize", option, text, &length, &value) < 0) return -1;
    text[length] = '\0';
    settings[(*count)++] = (BgSetting){text, value};
    return 0;
}

static int parse_linearize(int argc, char **argv, LinearizeArgs *args)
{
    static const CliOption options[] = {
        {'p', 'p', "param", 1},       {KEY_INIT, 0, "init", 1},
        {KEY_AT_TIME, 0, "at-time", 1}, {KEY_EQUILIBRIUM, 0, "equilibrium", 0},
        {'h', 'h', "help", 0},        {0, 0, NULL, 0}};
    CliParser parser = {"linearize", argc, argv, 1, 0};
    const char *value;
    for (int key; (key = cli_next_option(&parser, options, &value)) != CLI_OPT_END;) {
        int status = 0;
        switch (key) {
        case -1: return -1;
        case CLI_OPT_OPERAND:
            if (args->path) return cli_usage_error("linearize", "one FILE only");
            args->path = value;
            break;
        case 'p': status = add_setting((char *)value, "-p", args->params, &args->n_params); break;
        case KEY_INIT:
            status = add_setting((char *)value, "--init", args->inits, &args->n_inits);
            break;
        case KEY_AT_TIME:
            if (cli_parse_number(value, &args->t) < 0)
                return cli_usage_error("linearize", "--at-time: '%s' is not a number", value);
            break;
        case KEY_EQUILIBRIUM: args->equilibrium = 1; break;
        case 'h': args->help = 1; break;
        }
        if (status < 0) return -1;
    }
    if (!args->path && !args->help) return cli_usage_error("linearize", "no FILE given");
    return 0;
}

/* A's rows, then the eigenvalues. 0 or -1. */
static int print_linearization(const BgModel *model, const double *a, BgDiags *diags)
{
    int n = bg_model_n_states(model);
    double *re = calloc((size_t)n + 1, sizeof *re), *im = calloc((size_t)n + 1, sizeof *im);
    char number[CSV_NUMBER_MAX];
    int status = -1;
    if (re && im && bg_eigenvalues(n, a, re, im, diags) == BG_OK) {
        printf("A (rows: d(STATE)/dt; columns:");
        for (int c = 0; c < n; c++) printf(" %s", bg_model_state_name(model, c));
        printf(")\n");
        for (int r = 0; r < n; r++) {
            printf("%s:", bg_model_state_name(model, r));
            for (int c = 0; c < n; c++) {
                csv_format_double(number, a[(size_t)r * n + c]);
                printf(" %s", number);
            }
            printf("\n");
        }
        printf("eigenvalues (natural frequency, damping ratio)\n");
        for (int i = 0; i < n; i++) {
            double magnitude = hypot(re[i], im[i]);
            char re_text[CSV_NUMBER_MAX], im_text[CSV_NUMBER_MAX], w_text[CSV_NUMBER_MAX];
            csv_format_double(re_text, re[i]);
            csv_format_double(im_text, fabs(im[i]));
            csv_format_double(w_text, magnitude);
            if (magnitude > 0) csv_format_double(number, -re[i] / magnitude);
            printf("%s %s %si  (%s, %s)\n", re_text, im[i] < 0 ? "-" : "+", im_text, w_text,
                   magnitude > 0 ? number : "-");
        }
        status = 0;
    }
    free(re);
    free(im);
    return status;
}

int cmd_linearize(int argc, char **argv)
{
    LinearizeArgs args = {NULL, calloc((size_t)argc + 1, sizeof(BgSetting)),
                          calloc((size_t)argc + 1, sizeof(BgSetting)), 0, 0, 0, 0, 0.0};
    int exit_status = CLI_EXIT_INPUT;
    if (!args.params || !args.inits) {
        cli_message("out of memory");
    } else if (parse_linearize(argc, argv, &args) < 0) {
        exit_status = CLI_EXIT_USAGE;
    } else if (args.help) {
        exit_status = cli_print_usage(cmd_linearize_usage);
    } else {
        BgDiags *diags = bg_diags_new();
        BgGraph *graph = diags ? cli_load_graph(args.path, diags) : NULL;
        BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
        BgModel *model = system ? bg_model_compile(system, args.params, args.n_params, args.inits,
                                                   args.n_inits, diags)
                                : NULL;
        int n = model ? bg_model_n_states(model) : 0;
        double *x = model ? calloc((size_t)n + 1, sizeof *x) : NULL;
        double *a = model ? calloc((size_t)n * (size_t)n + 1, sizeof *a) : NULL;
        int ok = x && a;
        if (ok) memcpy(x, bg_model_initial_state(model), (size_t)n * sizeof *x);
        if (ok && args.equilibrium)
            ok = bg_model_equilibrium(model, args.t, x, x, diags) == BG_OK;
        if (ok) ok = bg_model_state_matrix(model, args.t, x, a, diags) == BG_OK;
        if (ok && print_linearization(model, a, diags) == 0) exit_status = CLI_EXIT_OK;
        cli_print_diags(diags);
        if (bg_diags_errors(diags) > 0) exit_status = CLI_EXIT_INPUT;
        exit_status = cli_finish_stdout(exit_status);
        free(x);
        free(a);
        bg_model_free(model);
        bg_system_free(system);
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    free(args.params);
    free(args.inits);
    return exit_status;
}
