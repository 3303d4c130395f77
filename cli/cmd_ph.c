/* bond ph FILE: the port-Hamiltonian form (bg_ph_form) as text, LaTeX or JSON, with its
 * checks. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "csv.h"

const char cmd_ph_usage[] =
    "Usage: bond ph FILE [OPTION]...\n"
    "\n"
    "Prints the input-state-output port-Hamiltonian form of FILE's causal graph,\n"
    "  dx/dt = (J(x) - R(x)) dH/dx + g(x) u,   y = C(x) dH/dx + D(x) u,\n"
    "over its energy states x (the storage elements), the inputs u being the sources (named\n"
    "by element) and y their power-conjugate outputs, so that u^T y is the power supplied:\n"
    "H, then each matrix's nonzero entries as expressions with their values at the\n"
    "evaluation point (the initial state, or as --at gives it), the rates of the states that\n"
    "store no energy (reconstruction equations), R elements whose law is nonlinear (listed\n"
    "with their law and port, not forced into R), and the checks: J + J^T = 0 and R = R^T\n"
    "symbolically and at the point, the smallest eigenvalue of R (>= 0 when passive), and\n"
    "C = g^T (true without resistive feedthrough).\n"
    "\n"
    "Options:\n"
    "  -p, --param NAME=EXPR    set parameter NAME to a number or an expression of the\n"
    "                           parameters, e.g. -p k=2*m (repeatable)\n"
    "      --at STATE=VALUE     the evaluation point's value of STATE (repeatable)\n"
    "      --at-time T          the time of the evaluation point (default 0)\n"
    "      --latex              LaTeX: an align environment, matrices as pmatrix\n"
    "      --json               JSON: every entry as an expression string with its value\n"
    "  -h, --help               show this help\n"
    "\n"
    "Exit status: 0 on success, 1 when the graph has no such form (derivative causality, an\n"
    "algebraic loop: the message says which element) or on bad input, 2 on bad usage.\n";

enum { KEY_AT = 1000, KEY_AT_TIME, KEY_LATEX, KEY_JSON };
typedef enum { FORMAT_TEXT, FORMAT_LATEX, FORMAT_JSON } Format;

static const char *const matrix_names[BG_PH_N_MATRICES] = {"J", "R", "g", "C", "D"};

/* A row's or column's name: states for J, R (both), g's rows, C's columns; inputs else. */
static const char *row_name(const BgPhForm *form, BgPhMatrix which, int i)
{
    return which == BG_PH_C || which == BG_PH_D ? bg_ph_input_name(form, i)
                                                : bg_ph_state_name(form, i);
}

static const char *col_name(const BgPhForm *form, BgPhMatrix which, int j)
{
    return which == BG_PH_G || which == BG_PH_D ? bg_ph_input_name(form, j)
                                                : bg_ph_state_name(form, j);
}

static const char *answer(int symbolic)
{
    return symbolic > 0 ? "yes, symbolically" : symbolic == 0 ? "not shown symbolically"
                                                              : "undecided symbolically";
}

/* ---- Text ---- */

static void print_value(double value)
{
    char number[CSV_NUMBER_MAX];
    csv_format_double(number, value);
    fputs(number, stdout);
}

static int print_text_matrix(const BgPhForm *form, BgPhMatrix which)
{
    int rows, cols, shown = 0;
    bg_ph_matrix_size(form, which, &rows, &cols);
    printf("%s:", matrix_names[which]);
    for (int i = 0; i < rows; i++)
        for (int j = 0; j < cols; j++) {
            char *text = bg_ph_entry(form, which, i, j, 0);
            if (!text) return -1;
            if (strcmp(text, "0") != 0) {
                printf("\n  [%s, %s] = %s  (", row_name(form, which, i), col_name(form, which, j),
                       text);
                print_value(bg_ph_values(form, which)[i * cols + j]);
                printf(")");
                shown++;
            }
            bg_free(text);
        }
    printf("%s\n", shown ? "" : rows > 0 && cols > 0 ? " 0" : " (empty)");
    return 0;
}

static int print_text(const BgPhForm *form)
{
    int n = bg_ph_n_states(form), m = bg_ph_n_inputs(form);
    printf("dx/dt = (J - R) dH/dx + g u,  y = C dH/dx + D u\n");
    printf("x:");
    for (int i = 0; i < n; i++) printf(" %s", bg_ph_state_name(form, i));
    printf("%s\nu:", n ? "" : " (none)");
    for (int k = 0; k < m; k++) {
        printf("%s %s = ", k ? "," : "", bg_ph_input_name(form, k));
        print_value(bg_ph_input_values(form)[k]);
    }
    printf("%s\n", m ? "" : " (none)");
    char *h = bg_ph_hamiltonian(form, 0);
    if (!h) return -1;
    printf("H = %s  (", h);
    print_value(bg_ph_hamiltonian_value(form));
    printf(")\n");
    bg_free(h);
    for (int k = 0; k < bg_ph_n_signals(form); k++) {
        char *definition = bg_ph_signal(form, k, 0);
        if (!definition) return -1;
        printf("%s  %s = %s\n", k ? "" : "where\n", bg_ph_signal_name(form, k), definition);
        bg_free(definition);
    }
    for (int k = 0; k < BG_PH_N_MATRICES; k++)
        if (print_text_matrix(form, (BgPhMatrix)k) < 0) return -1;
    for (int i = 0; i < bg_ph_n_reconstructed(form); i++) {
        char *rate = bg_ph_reconstruction(form, i, 0);
        if (!rate) return -1;
        printf("%s  d(%s)/dt = %s  (", i ? "" : "reconstruction:\n", bg_ph_reconstructed_name(form, i),
               rate);
        print_value(bg_ph_reconstruction_value(form, i));
        printf(")\n");
        bg_free(rate);
    }
    for (int k = 0; k < bg_ph_n_nonlinear(form); k++) {
        const char *attribute = "";
        const char *law = bg_ph_nonlinear_law(form, k, &attribute);
        printf("nonlinear R '%s': %s = %s, its output enters dx/dt as", bg_ph_nonlinear_id(form, k),
               attribute, law ? law : "?");
        for (int i = 0; i < n; i++) {
            char *entry = bg_ph_nonlinear_port(form, k, i, 0);
            printf(" %s%s", entry ? entry : "?", i + 1 < n ? "," : "");
            bg_free(entry);
        }
        printf("\n");
    }
    BgPhChecks checks;
    bg_ph_checks(form, &checks);
    printf("checks:\n  J + J^T = 0: %s; largest |J + J^T| at the point: ", answer(checks.j_skew));
    print_value(checks.j_skew_error);
    printf("\n  R = R^T: %s; largest |R - R^T| at the point: ", answer(checks.r_symmetric));
    print_value(checks.r_symmetry_error);
    printf("\n  R >= 0: smallest eigenvalue at the point ");
    print_value(checks.r_min_eigenvalue);
    printf("\n  C = g^T: %s; largest |C - g^T| at the point: ", answer(checks.output_conjugate));
    print_value(checks.output_error);
    printf("\n");
    return 0;
}

/* ---- LaTeX ---- */

static int print_latex_matrix(const BgPhForm *form, BgPhMatrix which)
{
    int rows, cols;
    bg_ph_matrix_size(form, which, &rows, &cols);
    printf("%s &= ", matrix_names[which]);
    if (rows * cols == 0) {
        printf("\\text{(empty)}");
        return 0;
    }
    printf("\\begin{pmatrix}");
    for (int i = 0; i < rows; i++) {
        for (int j = 0; j < cols; j++) {
            char *text = bg_ph_entry(form, which, i, j, 1);
            if (!text) return -1;
            printf("%s%s", j ? " & " : " ", text);
            bg_free(text);
        }
        printf(i + 1 < rows ? " \\\\" : " ");
    }
    printf("\\end{pmatrix}");
    return 0;
}

static int print_latex(const BgPhForm *form)
{
    char *h = bg_ph_hamiltonian(form, 1);
    if (!h) return -1;
    printf("\\begin{align}\nH &= %s \\\\\n", h);
    bg_free(h);
    for (int k = 0; k < bg_ph_n_signals(form); k++) {
        char *definition = bg_ph_signal(form, k, 1);
        char *name = definition ? bg_ph_latex_name(bg_ph_signal_name(form, k)) : NULL;
        if (!definition || !name) return bg_free(definition), -1;
        printf("%s &= %s \\\\\n", name, definition);
        bg_free(definition);
        bg_free(name);
    }
    for (int k = 0; k < BG_PH_N_MATRICES; k++) {
        if (print_latex_matrix(form, (BgPhMatrix)k) < 0) return -1;
        printf(k + 1 < BG_PH_N_MATRICES || bg_ph_n_reconstructed(form) ? " \\\\\n" : "\n");
    }
    for (int i = 0; i < bg_ph_n_reconstructed(form); i++) {
        char *rate = bg_ph_reconstruction(form, i, 1);
        char *name = rate ? bg_ph_latex_name(bg_ph_reconstructed_name(form, i)) : NULL;
        if (!rate || !name) return bg_free(rate), -1;
        printf("\\dot{%s} &= %s%s\n", name, rate,
               i + 1 < bg_ph_n_reconstructed(form) ? " \\\\" : "");
        bg_free(rate);
        bg_free(name);
    }
    printf("\\end{align}\n");
    return 0;
}

/* ---- JSON ---- */

static void json_names(const char *key, const BgPhForm *form, int n,
                       const char *(*name)(const BgPhForm *, int))
{
    printf("  \"%s\": [", key);
    for (int i = 0; i < n; i++) {
        if (i) printf(", ");
        cli_json_string(stdout, name(form, i));
    }
    printf("],\n");
}

static void json_entry(const char *text, double value)
{
    printf("{\"expr\": ");
    cli_json_string(stdout, text);
    printf(", \"value\": ");
    cli_json_number(stdout, value);
    printf("}");
}

static int print_json_matrix(const BgPhForm *form, BgPhMatrix which)
{
    int rows, cols;
    bg_ph_matrix_size(form, which, &rows, &cols);
    printf("  \"%s\": [", matrix_names[which]);
    for (int i = 0; i < rows; i++) {
        printf("%s[", i ? ", " : "");
        for (int j = 0; j < cols; j++) {
            char *text = bg_ph_entry(form, which, i, j, 0);
            if (!text) return -1;
            if (j) printf(", ");
            json_entry(text, bg_ph_values(form, which)[i * cols + j]);
            bg_free(text);
        }
        printf("]");
    }
    printf("],\n");
    return 0;
}

static void json_check(const char *key, int symbolic, double error, int last)
{
    printf("    \"%s\": {\"symbolic\": %s, \"max_error\": ", key,
           symbolic > 0 ? "true" : symbolic == 0 ? "false" : "null");
    cli_json_number(stdout, error);
    printf("}%s\n", last ? "" : ",");
}

static int print_json(const BgPhForm *form, double t)
{
    printf("{\n  \"t\": ");
    cli_json_number(stdout, t);
    printf(",\n");
    json_names("states", form, bg_ph_n_states(form), bg_ph_state_name);
    json_names("inputs", form, bg_ph_n_inputs(form), bg_ph_input_name);
    printf("  \"u\": [");
    for (int k = 0; k < bg_ph_n_inputs(form); k++) {
        if (k) printf(", ");
        cli_json_number(stdout, bg_ph_input_values(form)[k]);
    }
    printf("],\n");
    char *h = bg_ph_hamiltonian(form, 0);
    if (!h) return -1;
    printf("  \"H\": ");
    json_entry(h, bg_ph_hamiltonian_value(form));
    printf(",\n  \"signals\": [");
    bg_free(h);
    for (int k = 0; k < bg_ph_n_signals(form); k++) {
        char *definition = bg_ph_signal(form, k, 0);
        if (!definition) return -1;
        printf("%s{\"name\": ", k ? ", " : "");
        cli_json_string(stdout, bg_ph_signal_name(form, k));
        printf(", \"expr\": ");
        cli_json_string(stdout, definition);
        printf("}");
        bg_free(definition);
    }
    printf("],\n");
    for (int k = 0; k < BG_PH_N_MATRICES; k++)
        if (print_json_matrix(form, (BgPhMatrix)k) < 0) return -1;
    printf("  \"reconstruction\": [");
    for (int i = 0; i < bg_ph_n_reconstructed(form); i++) {
        char *rate = bg_ph_reconstruction(form, i, 0);
        if (!rate) return -1;
        printf("%s{\"state\": ", i ? ", " : "");
        cli_json_string(stdout, bg_ph_reconstructed_name(form, i));
        printf(", \"rate\": ");
        json_entry(rate, bg_ph_reconstruction_value(form, i));
        printf("}");
        bg_free(rate);
    }
    printf("],\n  \"nonlinear_R\": [");
    for (int k = 0; k < bg_ph_n_nonlinear(form); k++) {
        const char *attribute = "";
        const char *law = bg_ph_nonlinear_law(form, k, &attribute);
        printf("%s{\"element\": ", k ? ", " : "");
        cli_json_string(stdout, bg_ph_nonlinear_id(form, k));
        printf(", \"attribute\": ");
        cli_json_string(stdout, attribute);
        printf(", \"law\": ");
        cli_json_string(stdout, law);
        printf(", \"port\": [");
        for (int i = 0; i < bg_ph_n_states(form); i++) {
            char *entry = bg_ph_nonlinear_port(form, k, i, 0);
            if (!entry) return -1;
            if (i) printf(", ");
            cli_json_string(stdout, entry);
            bg_free(entry);
        }
        printf("]}");
    }
    BgPhChecks checks;
    bg_ph_checks(form, &checks);
    printf("],\n  \"checks\": {\n");
    json_check("J_skew", checks.j_skew, checks.j_skew_error, 0);
    json_check("R_symmetric", checks.r_symmetric, checks.r_symmetry_error, 0);
    json_check("C_equals_gT", checks.output_conjugate, checks.output_error, 0);
    printf("    \"R_min_eigenvalue\": ");
    cli_json_number(stdout, checks.r_min_eigenvalue);
    printf("\n  }\n}\n");
    return 0;
}

/* ---- The command ---- */

typedef struct {
    CliModelArgs model; /* --at goes in as the initial values: the point is the start */
    Format format;
} PhArgs;

static int parse_args(int argc, char **argv, PhArgs *args)
{
    static const CliOption options[] = {
        {'p', 'p', "param", 1},        {KEY_AT, 0, "at", 1},    {KEY_AT_TIME, 0, "at-time", 1},
        {KEY_LATEX, 0, "latex", 0},    {KEY_JSON, 0, "json", 0}, {'h', 'h', "help", 0},
        {0, 0, NULL, 0}};
    memset(args, 0, sizeof *args);
    CliModelArgs *model = &args->model;
    model->params = calloc((size_t)argc + 1, sizeof(BgSetting));
    model->inits = calloc((size_t)argc + 1, sizeof(BgSetting));
    model->param_exprs = calloc((size_t)argc + 1, sizeof *model->param_exprs);
    if (!model->params || !model->inits || !model->param_exprs) {
        cli_message("out of memory");
        return -1;
    }
    CliParser parser = {"ph", argc, argv, 1, 0};
    const char *value;
    for (int key; (key = cli_next_option(&parser, options, &value)) != CLI_OPT_END;) {
        size_t length;
        double number;
        switch (key) {
        case -1: return -1;
        case CLI_OPT_OPERAND:
            if (model->path) return cli_usage_error("ph", "one FILE only");
            model->path = value;
            break;
        case 'p':
        case KEY_AT: {
            const char *option = key == 'p' ? "-p" : "--at";
            const char *expr = NULL;
            if (cli_parse_setting("ph", option, value, &length, &number,
                                  key == 'p' ? &expr : NULL) < 0)
                return -1;
            ((char *)value)[length] = '\0';
            if (key == 'p') {
                model->param_exprs[model->n_params] = expr;
                model->params[model->n_params++] = (BgSetting){value, number};
            } else {
                model->inits[model->n_inits++] = (BgSetting){value, number};
            }
            break;
        }
        case KEY_AT_TIME:
            if (cli_parse_number(value, &model->t) < 0)
                return cli_usage_error("ph", "--at-time: '%s' is not a number", value);
            break;
        case KEY_LATEX:
        case KEY_JSON: {
            Format format = key == KEY_LATEX ? FORMAT_LATEX : FORMAT_JSON;
            if (args->format != FORMAT_TEXT && args->format != format)
                return cli_usage_error("ph", "give --latex or --json, not both");
            args->format = format;
            break;
        }
        case 'h': model->help = 1; break;
        }
    }
    if (!model->path && !model->help) return cli_usage_error("ph", "no FILE given");
    return 0;
}

int cmd_ph(int argc, char **argv)
{
    PhArgs args;
    int exit_status = CLI_EXIT_USAGE;
    if (parse_args(argc, argv, &args) < 0) {
        if (!args.model.params || !args.model.inits) exit_status = CLI_EXIT_INPUT;
    } else if (args.model.help) {
        exit_status = cli_print_usage(cmd_ph_usage);
    } else {
        CliModel run;
        BgPhForm *form = NULL;
        exit_status = CLI_EXIT_INPUT;
        if (cli_compile_model(&args.model, &run) == 0 &&
            bg_ph_form(run.graph, run.model, args.model.t, NULL, &form, run.diags) == BG_OK) {
            int printed = args.format == FORMAT_LATEX  ? print_latex(form)
                          : args.format == FORMAT_JSON ? print_json(form, args.model.t)
                                                       : print_text(form);
            if (printed == 0) exit_status = CLI_EXIT_OK;
            else cli_message("ph: out of memory");
        }
        bg_ph_free(form);
        exit_status = cli_end_model(&run, exit_status);
    }
    cli_model_args_free(&args.model);
    return exit_status;
}
