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

/* A at the operating point: the initial state, or the equilibrium found from it. 0 or -1. */
static int linearize_at(const BgModel *model, const CliModelArgs *args, double *x, double *a,
                        BgDiags *diags)
{
    memcpy(x, bg_model_initial_state(model), (size_t)bg_model_n_states(model) * sizeof *x);
    if (args->equilibrium && bg_model_equilibrium(model, args->t, x, x, diags) != BG_OK)
        return -1;
    return bg_model_state_matrix(model, args->t, x, a, diags) == BG_OK ? 0 : -1;
}

int cmd_linearize(int argc, char **argv)
{
    CliModelArgs args;
    int exit_status = CLI_EXIT_USAGE;
    if (cli_parse_model_args("linearize", argc, argv, 1, &args) < 0) {
        if (!args.params || !args.inits) exit_status = CLI_EXIT_INPUT; /* out of memory */
    } else if (args.help) {
        exit_status = cli_print_usage(cmd_linearize_usage);
    } else {
        CliModel run;
        exit_status = CLI_EXIT_INPUT;
        double *x = NULL, *a = NULL;
        if (cli_compile_model(&args, &run) == 0) {
            int n = bg_model_n_states(run.model);
            x = calloc((size_t)n + 1, sizeof *x);
            a = calloc((size_t)n * (size_t)n + 1, sizeof *a);
            if (x && a && linearize_at(run.model, &args, x, a, run.diags) == 0 &&
                print_linearization(run.model, a, run.diags) == 0)
                exit_status = CLI_EXIT_OK;
        }
        free(x);
        free(a);
        exit_status = cli_end_model(&run, exit_status);
    }
    cli_model_args_free(&args);
    return exit_status;
}
