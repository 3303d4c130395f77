/* bond linearize FILE: x' = A x + B u, y = C x + D u at an operating point (bg_linearize), the
 * eigenvalues of A with their natural frequencies and damping ratios, as text, JSON or an
 * Octave script; or the frequency response as CSV (--bode), or a transfer function (--tf). */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "csv.h"
#include "plot.h"

#define PI 3.14159265358979323846

const char cmd_linearize_usage[] =
    "Usage: bond linearize FILE [OPTION]...\n"
    "\n"
    "Linearises FILE at an operating point, x' = A x + B u, y = C x + D u, and prints A, B, C,\n"
    "D (for a DAE with the algebraic unknowns eliminated, which it names), then the\n"
    "eigenvalues of A (LAPACK), each with its natural frequency |s| and damping ratio\n"
    "-Re(s)/|s|. The inputs u are added to the sources' values (an effort source's effort, a\n"
    "flow source's flow); the outputs are the declared <output>s unless --output says.\n"
    "\n"
    "Options:\n"
    "  -p, --param NAME=EXPR    set parameter NAME to a number or an expression of the\n"
    "                           parameters, e.g. -p k=2*m (repeatable)\n"
    "      --init STATE=VALUE   the initial value of STATE (repeatable)\n"
    "      --at-time T          simulate from the initial state to time T and linearise at the\n"
    "                           state reached, the sources taken at T (default 0: the initial\n"
    "                           state itself)\n"
    "      --equilibrium        linearise at the equilibrium found from that state instead\n"
    "      --input ID           an input: the source element ID (repeatable; default every\n"
    "                           source)\n"
    "      --output NAME        an output: a signal or <output>, a state, or a source ID for\n"
    "                           that source's power-conjugate output (repeatable)\n"
    "      --json               print the result as JSON (with an explicit model's entries as\n"
    "                           expressions too: A_expr, B_expr, C_expr, D_expr)\n"
    "      --format FORMAT      text (default), json, or octave: a script defining A, B, C, D\n"
    "                           and the names as cell arrays (states, inputs, outputs)\n"
    "      --bode               write the frequency response as CSV instead: f_Hz, omega, then\n"
    "                           mag_dB(OUT/IN) and phase_deg(OUT/IN) per output and input, the\n"
    "                           phase continuous along frequency\n"
    "      --freq FMIN:FMAX[:N] its frequencies in Hz, N of them log-spaced (default 50; the\n"
    "                           default range: a decade either side of the eigenvalues)\n"
    "      --tf                 print the transfer function of the one input and one output:\n"
    "                           numerator and monic denominator coefficients, highest power\n"
    "                           first\n"
    "      --plot OUT           draw into OUT.svg, OUT.png or OUT.pdf as well: with --bode\n"
    "                           the magnitude (dB) and the phase (degrees) over log frequency,\n"
    "                           one line per output and input; else the pole-zero map, the\n"
    "                           eigenvalues as x and each output/input pair's transmission\n"
    "                           zeros as o\n"
    "  -h, --help               show this help\n"
    "\n"
    "Exit status: 0 on success, 1 on bad input or a failure, 2 on bad usage.\n";

enum { KEY_INPUT = 2000, KEY_OUTPUT, KEY_JSON, KEY_FORMAT, KEY_BODE, KEY_FREQ, KEY_TF, KEY_PLOT };
typedef enum { FORMAT_TEXT, FORMAT_JSON, FORMAT_OCTAVE } Format;

typedef struct {
    const char **inputs, **outputs;
    int n_inputs, n_outputs;
    Format format;
    int format_given, bode, tf, freq_given;
    double f_min, f_max;
    int n_freq;
    const char *plot; /* --plot: the picture, or NULL */
} LinArgs;

/* FMIN:FMAX[:N]. 0, or -1 after a usage error. */
static int parse_freq(const char *text, LinArgs *lin)
{
    char buffer[256];
    const char *what = "--freq: expected FMIN:FMAX[:N] (Hz, 0 < FMIN <= FMAX, N >= 1), got '%s'";
    if (strlen(text) >= sizeof buffer) return cli_usage_error("linearize", what, text);
    strcpy(buffer, text);
    char *fields[4] = {buffer, NULL, NULL, NULL};
    int n_fields = 1;
    for (char *p = buffer; *p; p++)
        if (*p == ':') {
            if (n_fields == 3) return cli_usage_error("linearize", what, text);
            *p = '\0';
            fields[n_fields++] = p + 1;
        }
    double n = 50;
    if (n_fields < 2 || cli_parse_number(fields[0], &lin->f_min) < 0 ||
        cli_parse_number(fields[1], &lin->f_max) < 0 ||
        (n_fields == 3 && cli_parse_number(fields[2], &n) < 0) || !(lin->f_min > 0) ||
        !(lin->f_max >= lin->f_min) || !isfinite(lin->f_max) || n < 1 || n > 1e6 || n != floor(n))
        return cli_usage_error("linearize", what, text);
    lin->n_freq = (int)n;
    lin->freq_given = 1;
    return 0;
}

static int on_option(void *user, int key, const char *value)
{
    LinArgs *lin = user;
    switch (key) {
    case KEY_INPUT: lin->inputs[lin->n_inputs++] = value; return 0;
    case KEY_OUTPUT: lin->outputs[lin->n_outputs++] = value; return 0;
    case KEY_JSON: lin->format = FORMAT_JSON, lin->format_given = 1; return 0;
    case KEY_FORMAT:
        lin->format_given = 1;
        if (strcmp(value, "text") == 0)
            lin->format = FORMAT_TEXT;
        else if (strcmp(value, "json") == 0)
            lin->format = FORMAT_JSON;
        else if (strcmp(value, "octave") == 0)
            lin->format = FORMAT_OCTAVE;
        else
            return cli_usage_error("linearize", "--format: '%s' is not text, json or octave",
                                   value);
        return 0;
    case KEY_BODE: lin->bode = 1; return 0;
    case KEY_FREQ: return parse_freq(value, lin);
    case KEY_TF: lin->tf = 1; return 0;
    case KEY_PLOT:
        if (plot_format_of_path(value) < 0)
            return cli_usage_error(
                "linearize", "--plot %s: not .svg, .png or .pdf (the picture's format)", value);
        lin->plot = value;
        return 0;
    }
    return -1;
}

/* ---- The operating point ---- */
typedef struct {
    int n, *columns;
    double *x;
} Reached;

static int keep_state(void *user, const double *row, int n_columns)
{
    Reached *reached = user;
    (void)n_columns;
    for (int i = 0; i < reached->n; i++) reached->x[i] = row[reached->columns[i]];
    return 0;
}

/* x: the initial state, or the state a run reaches at t, or the equilibrium from there. 0 or
 * -1. */
static int operating_point(const BgModel *model, const CliModelArgs *args, double *x,
                           BgDiags *diags)
{
    int n = bg_model_n_states(model);
    memcpy(x, bg_model_initial_state(model), (size_t)n * sizeof *x);
    if (args->t > 0 && n > 0) {
        Reached reached = {n, calloc((size_t)n, sizeof(int)), x};
        if (!reached.columns) return -1;
        for (int i = 0; i < n; i++) {
            reached.columns[i] = bg_model_column_index(model, bg_model_state_name(model, i));
            if (reached.columns[i] < 0) { /* every state has its column: a broken model */
                cli_message("linearize: state %s has no column", bg_model_state_name(model, i));
                free(reached.columns);
                return -1;
            }
        }
        BgSimOptions options;
        bg_sim_options_init(&options);
        options.t_end = options.dt = args->t;
        options.on_row = keep_state;
        options.user = &reached;
        BgStatus status = bg_simulate(model, &options, NULL, diags);
        free(reached.columns);
        if (status != BG_OK) return -1;
    }
    if (args->equilibrium && bg_model_equilibrium(model, args->t, x, x, diags) != BG_OK) return -1;
    return 0;
}

/* ---- Text ---- */
static void print_number(const char *before, double value)
{
    char number[CSV_NUMBER_MAX];
    csv_format_double(number, value);
    printf("%s%s", before, number);
}

/* A matrix with a name per row and per column (text). */
static void print_matrix(const char *title, const char *rows_are, int n_rows, int n_cols,
                         const double *m, char **row_names, char **col_names)
{
    if (n_rows == 0 || n_cols == 0) {
        int rows_are_states = rows_are[0] == 'd',
            cols_are_states = col_names == row_names || title[0] == 'C';
        printf("%s: %d x %d (no %s)\n", title, n_rows, n_cols,
               n_rows == 0 ? (rows_are_states ? "states" : "outputs")
                           : (cols_are_states ? "states" : "inputs"));
        return;
    }
    printf("%s (rows: %s; columns:", title, rows_are);
    for (int c = 0; c < n_cols; c++) printf(" %s", col_names[c]);
    printf(")\n");
    for (int r = 0; r < n_rows; r++) {
        printf("%s:", row_names[r]);
        for (int c = 0; c < n_cols; c++) print_number(" ", m[(size_t)r * n_cols + c]);
        printf("\n");
    }
}

static void print_eliminated(const BgLinearization *lin, const char *before)
{
    if (lin->n_eliminated == 0) return;
    printf("%seliminated %d algebraic unknown%s:", before, lin->n_eliminated,
           lin->n_eliminated == 1 ? "" : "s");
    for (int k = 0; k < lin->n_eliminated; k++) printf(" %s", lin->eliminated_names[k]);
    printf("\n");
}

static void print_text(const BgLinearization *lin, const double *re, const double *im)
{
    int n = lin->n_states;
    print_number("operating point: t = ", lin->t);
    for (int i = 0; i < n; i++) {
        printf("%s %s =", i ? "," : ";", lin->state_names[i]);
        print_number(" ", lin->x[i]);
    }
    printf("\n");
    print_eliminated(lin, "");
    print_matrix("A", "d(STATE)/dt", n, n, lin->a, lin->state_names, lin->state_names);
    print_matrix("B", "d(STATE)/dt", n, lin->n_inputs, lin->b, lin->state_names, lin->input_names);
    print_matrix("C", "OUTPUT", lin->n_outputs, n, lin->c, lin->output_names, lin->state_names);
    print_matrix("D", "OUTPUT", lin->n_outputs, lin->n_inputs, lin->d, lin->output_names,
                 lin->input_names);
    printf("eigenvalues (natural frequency, damping ratio)\n");
    for (int i = 0; i < n; i++) {
        double magnitude = hypot(re[i], im[i]);
        char re_text[CSV_NUMBER_MAX], im_text[CSV_NUMBER_MAX], w_text[CSV_NUMBER_MAX];
        char zeta_text[CSV_NUMBER_MAX] = "-";
        csv_format_double(re_text, re[i]);
        csv_format_double(im_text, fabs(im[i]));
        csv_format_double(w_text, magnitude);
        if (magnitude > 0) csv_format_double(zeta_text, -re[i] / magnitude);
        printf("%s %s %si  (%s, %s)\n", re_text, im[i] < 0 ? "-" : "+", im_text, w_text, zeta_text);
    }
}

/* ---- JSON ---- */
/* The JSON writers of every command (json.c), on stdout. */
static void json_string(const char *text)
{
    cli_json_string(stdout, text);
}

static void json_number(double value)
{
    cli_json_number(stdout, value);
}

static void json_names(const char *key, char **names, int n)
{
    printf("  \"%s\": [", key);
    for (int i = 0; i < n; i++) {
        if (i) printf(", ");
        json_string(names[i]);
    }
    printf("],\n");
}

static void json_matrix(const char *key, int n_rows, int n_cols, const double *m)
{
    printf("  \"%s\": [", key);
    for (int r = 0; r < n_rows; r++) {
        printf("%s[", r ? ", " : "");
        for (int c = 0; c < n_cols; c++) {
            if (c) printf(", ");
            json_number(m[(size_t)r * n_cols + c]);
        }
        printf("]");
    }
    printf("],\n");
}

/* An explicit model's symbolic matrix: rows of expression strings. */
static void json_text_matrix(const char *key, int n_rows, int n_cols, char **m)
{
    if (!m) return;
    printf("  \"%s\": [", key);
    for (int r = 0; r < n_rows; r++) {
        printf("%s[", r ? ", " : "");
        for (int c = 0; c < n_cols; c++) {
            if (c) printf(", ");
            json_string(m[(size_t)r * n_cols + c]);
        }
        printf("]");
    }
    printf("],\n");
}

static void print_json(const BgLinearization *lin, const double *re, const double *im)
{
    int n = lin->n_states;
    printf("{\n  \"t\": ");
    json_number(lin->t);
    printf(",\n  \"operating_point\": {");
    for (int i = 0; i < n; i++) {
        printf("%s", i ? ", " : "");
        json_string(lin->state_names[i]);
        printf(": ");
        json_number(lin->x[i]);
    }
    printf("},\n");
    json_names("states", lin->state_names, n);
    json_names("inputs", lin->input_names, lin->n_inputs);
    json_names("outputs", lin->output_names, lin->n_outputs);
    json_names("eliminated", lin->eliminated_names, lin->n_eliminated);
    json_matrix("A", n, n, lin->a);
    json_matrix("B", n, lin->n_inputs, lin->b);
    json_matrix("C", lin->n_outputs, n, lin->c);
    json_matrix("D", lin->n_outputs, lin->n_inputs, lin->d);
    json_text_matrix("A_expr", n, n, lin->a_text);
    json_text_matrix("B_expr", n, lin->n_inputs, lin->b_text);
    json_text_matrix("C_expr", lin->n_outputs, n, lin->c_text);
    json_text_matrix("D_expr", lin->n_outputs, lin->n_inputs, lin->d_text);
    printf("  \"eigenvalues\": [");
    for (int i = 0; i < n; i++) {
        double magnitude = hypot(re[i], im[i]);
        printf("%s{\"re\": ", i ? ", " : "");
        json_number(re[i]);
        printf(", \"im\": ");
        json_number(im[i]);
        printf(", \"natural_frequency\": ");
        json_number(magnitude);
        printf(", \"damping_ratio\": ");
        if (magnitude > 0)
            json_number(-re[i] / magnitude);
        else
            printf("null");
        printf("}");
    }
    printf("]\n}\n");
}

/* ---- Octave ---- */
static void octave_names(const char *name, char **names, int n)
{
    printf("%s = {", name);
    for (int i = 0; i < n; i++) {
        printf("%s'", i ? ", " : "");
        for (const char *p = names[i]; *p; p++) printf(*p == '\'' ? "''" : "%c", *p);
        printf("'");
    }
    printf("};\n");
}

static void octave_matrix(const char *name, int n_rows, int n_cols, const double *m)
{
    if (n_rows == 0 || n_cols == 0) {
        printf("%s = zeros(%d, %d);\n", name, n_rows, n_cols);
        return;
    }
    printf("%s = [", name);
    for (int r = 0; r < n_rows; r++) {
        if (r) printf("; ");
        for (int c = 0; c < n_cols; c++) print_number(c ? ", " : "", m[(size_t)r * n_cols + c]);
    }
    printf("];\n");
}

static void print_octave(const BgLinearization *lin, const char *path)
{
    int n = lin->n_states;
    printf("%% bond linearize %s: x' = A x + B u, y = C x + D u at t = ", path);
    print_number("", lin->t);
    printf("\n");
    print_eliminated(lin, "% ");
    octave_names("states", lin->state_names, n);
    octave_names("inputs", lin->input_names, lin->n_inputs);
    octave_names("outputs", lin->output_names, lin->n_outputs);
    octave_matrix("x0", n, 1, lin->x);
    octave_matrix("A", n, n, lin->a);
    octave_matrix("B", n, lin->n_inputs, lin->b);
    octave_matrix("C", lin->n_outputs, n, lin->c);
    octave_matrix("D", lin->n_outputs, lin->n_inputs, lin->d);
}

/* ---- Frequency response and transfer function ---- */
/* The default range: a decade below the slowest nonzero eigenvalue to a decade above the
 * fastest, in Hz (0.01 to 100 Hz without any). */
static void default_range(int n, const double *re, const double *im, LinArgs *args)
{
    double slowest = INFINITY, fastest = 0;
    for (int i = 0; i < n; i++) {
        double magnitude = hypot(re[i], im[i]);
        if (magnitude > 0 && isfinite(magnitude)) {
            slowest = fmin(slowest, magnitude);
            fastest = fmax(fastest, magnitude);
        }
    }
    args->f_min = fastest > 0 ? slowest / 10 / (2 * PI) : 0.01;
    args->f_max = fastest > 0 ? fastest * 10 / (2 * PI) : 100;
    if (!args->freq_given) args->n_freq = 50;
}

/* ---- Plots ---- */
/* "OUT/IN" as an axis or legend label (caller frees); NULL when out of memory. */
static char *pair_label(const BgLinearization *lin, int output, int input)
{
    char *out = plot_name_label(lin->output_names[output], NULL);
    char *in = plot_name_label(lin->input_names[input], NULL);
    char *label = out && in ? malloc(strlen(out) + strlen(in) + 2) : NULL;
    if (label) sprintf(label, "%s/%s", out, in);
    free(out);
    free(in);
    return label;
}

/* Writes figure to path. 0, or -1 after the message. */
static int write_plot(PlotFigure *figure, const char *path)
{
    char error[600];
    int result =
        plot_write_file(figure, path, (PlotFormat)plot_format_of_path(path), error, sizeof error);
    if (result < 0 || error[0]) cli_message("%s: %s", path, error);
    return result;
}

/* --bode --plot: |G| in dB and the phase in degrees against f, one series per pair. mag and
 * phase hold n_freq values per pair, pair after pair. 0, or -1 after the message. */
static int plot_bode(const BgLinearization *lin, const double *f, const double *mag,
                     const double *phase, int n_freq, const char *path)
{
    int pairs = lin->n_outputs * lin->n_inputs, result = -1;
    PlotFigure *figure = plot_figure_new();
    int top = figure ? plot_add_panel(figure, NULL, "f [Hz]", "|G| [dB]", PLOT_LOG_X) : -1;
    int bottom = top >= 0 ? plot_add_panel(figure, NULL, "f [Hz]", "phase [°]", PLOT_LOG_X) : -1;
    int failed = bottom < 0;
    for (int p = 0; p < pairs && !failed; p++) {
        char *label = pair_label(lin, p / lin->n_inputs, p % lin->n_inputs);
        failed = !label ||
                 plot_add_series(figure, top, label, f, mag + (size_t)p * n_freq, (size_t)n_freq,
                                 PLOT_LINE) < 0 ||
                 plot_add_series(figure, bottom, label, f, phase + (size_t)p * n_freq,
                                 (size_t)n_freq, PLOT_LINE) < 0;
        free(label);
    }
    if (failed)
        cli_message("out of memory");
    else
        result = write_plot(figure, path);
    plot_figure_free(figure);
    return result;
}

/* The roots of the polynomial c[0] s^n + ... + c[n] (highest power first): the eigenvalues of
 * its companion matrix, after leading coefficients that are zero to rounding. The number of
 * roots, or -1. */
static int polynomial_roots(const double *c, int n, double *re, double *im, BgDiags *diags)
{
    double largest = 0;
    for (int k = 0; k <= n; k++) largest = fmax(largest, fabs(c[k]));
    int lead = 0;
    while (lead < n && fabs(c[lead]) <= 1e-12 * largest) lead++;
    int m = n - lead;
    if (m <= 0 || largest == 0) return 0;
    double *companion = calloc((size_t)m * m, sizeof *companion);
    if (!companion) return -1;
    for (int k = 0; k < m; k++) companion[k] = -c[lead + 1 + k] / c[lead];
    for (int r = 1; r < m; r++) companion[(size_t)r * m + r - 1] = 1;
    BgStatus status = bg_eigenvalues(m, companion, re, im, diags);
    free(companion);
    return status == BG_OK ? m : -1;
}

/* --plot without --bode: the eigenvalues (x) and each pair's zeros (o) in the s-plane, with
 * its axes. 0, or -1 after the message. */
static int plot_pole_zero(const BgLinearization *lin, const double *re, const double *im,
                          const char *path, BgDiags *diags)
{
    int n = lin->n_states, pairs = lin->n_outputs * lin->n_inputs, result = -1;
    PlotFigure *figure = plot_figure_new();
    int panel =
        figure ? plot_add_panel(figure, NULL, "Re(s) [1/s]", "Im(s) [1/s]", PLOT_ZERO_AXES) : -1;
    double *num = calloc((size_t)n + 1, sizeof *num), *den = calloc((size_t)n + 1, sizeof *den);
    double *zero_re = calloc((size_t)n + 1, sizeof *zero_re);
    double *zero_im = calloc((size_t)n + 1, sizeof *zero_im);
    int failed = panel < 0 || !num || !den || !zero_re || !zero_im ||
                 plot_add_series(figure, panel, "poles", re, im, (size_t)n, PLOT_CROSSES) < 0;
    if (failed) cli_message("out of memory");
    for (int p = 0; p < pairs && !failed && n > 0; p++) {
        int output = p / lin->n_inputs, input = p % lin->n_inputs;
        if (bg_transfer_function(lin, output, input, num, den, diags) != BG_OK) {
            failed = 1;
            break;
        }
        int n_zeros = polynomial_roots(num, n, zero_re, zero_im, diags);
        if (n_zeros < 0) {
            failed = 1;
            break;
        }
        if (n_zeros == 0) continue;
        char *pair = pair_label(lin, output, input);
        char *label = pair ? malloc(strlen(pair) + 16) : NULL;
        if (label) sprintf(label, "zeros of %s", pair);
        failed = !label || plot_add_series(figure, panel, label, zero_re, zero_im, (size_t)n_zeros,
                                           PLOT_CIRCLES) < 0;
        if (failed) cli_message("out of memory");
        free(pair);
        free(label);
    }
    if (!failed) result = write_plot(figure, path);
    plot_figure_free(figure);
    free(num);
    free(den);
    free(zero_re);
    free(zero_im);
    return result;
}

static int print_bode(const BgLinearization *lin, const LinArgs *args, BgDiags *diags)
{
    int pairs = lin->n_outputs * lin->n_inputs;
    double *re = calloc((size_t)pairs + 1, sizeof *re), *im = calloc((size_t)pairs + 1, sizeof *im);
    double *phase = calloc((size_t)pairs + 1, sizeof *phase);
    /* --plot: every frequency's values, pair after pair */
    size_t n_values = args->plot ? (size_t)args->n_freq * ((size_t)pairs + 1) : 1;
    double *f_kept = calloc((size_t)args->n_freq, sizeof *f_kept);
    double *mag_kept = calloc(n_values, sizeof *mag_kept);
    double *phase_kept = calloc(n_values, sizeof *phase_kept);
    int status = -1;
    if (!re || !im || !phase || !f_kept || !mag_kept || !phase_kept) {
        cli_message("out of memory");
        goto done;
    }
    printf("f_Hz,omega");
    for (int o = 0; o < lin->n_outputs; o++)
        for (int j = 0; j < lin->n_inputs; j++)
            printf(",mag_dB(%s/%s),phase_deg(%s/%s)", lin->output_names[o], lin->input_names[j],
                   lin->output_names[o], lin->input_names[j]);
    printf("\n");
    for (int k = 0; k < args->n_freq; k++) {
        double f = args->n_freq == 1 ? args->f_min
                                     : args->f_min * pow(args->f_max / args->f_min,
                                                         (double)k / (args->n_freq - 1));
        double omega = 2 * PI * f;
        if (bg_frequency_response(lin, omega, re, im, diags) != BG_OK) goto done;
        print_number("", f);
        print_number(",", omega);
        for (int p = 0; p < pairs; p++) {
            /* unwrapped: the multiple of 360 degrees nearest the previous frequency's phase */
            double principal = atan2(im[p], re[p]) * 180 / PI;
            if (k > 0) principal += 360 * round((phase[p] - principal) / 360);
            phase[p] = principal;
            double magnitude = 20 * log10(hypot(re[p], im[p]));
            print_number(",", magnitude);
            print_number(",", phase[p]);
            if (args->plot) {
                mag_kept[(size_t)p * args->n_freq + k] = magnitude;
                phase_kept[(size_t)p * args->n_freq + k] = phase[p];
            }
        }
        f_kept[k] = f;
        printf("\n");
    }
    status =
        args->plot ? plot_bode(lin, f_kept, mag_kept, phase_kept, args->n_freq, args->plot) : 0;
done:
    free(re);
    free(im);
    free(phase);
    free(f_kept);
    free(mag_kept);
    free(phase_kept);
    return status;
}

static int print_tf(const BgLinearization *lin, BgDiags *diags)
{
    int n = lin->n_states;
    double *num = calloc((size_t)n + 1, sizeof *num), *den = calloc((size_t)n + 1, sizeof *den);
    int status = -1;
    if (num && den && bg_transfer_function(lin, 0, 0, num, den, diags) == BG_OK) {
        printf("transfer function %s/%s, degree %d, highest power of s first\n",
               lin->output_names[0], lin->input_names[0], n);
        print_eliminated(lin, "");
        printf("num:");
        for (int k = 0; k <= n; k++) print_number(" ", num[k]);
        printf("\nden:");
        for (int k = 0; k <= n; k++) print_number(" ", den[k]);
        printf("\n");
        status = 0;
    }
    free(num);
    free(den);
    return status;
}

/* What the command prints for the linearisation lin. 0, -1 (failure) or -2 (bad usage). */
static int print_result(const BgLinearization *lin, LinArgs *args, const char *path, BgDiags *diags)
{
    int n = lin->n_states, status = -1;
    double *re = calloc((size_t)n + 1, sizeof *re), *im = calloc((size_t)n + 1, sizeof *im);
    if (!re || !im || bg_eigenvalues(n, lin->a, re, im, diags) != BG_OK) goto done;
    if (args->tf) {
        if (lin->n_inputs != 1 || lin->n_outputs != 1) {
            cli_usage_error("linearize",
                            "--tf needs exactly one input and one output; there are %d and %d "
                            "(choose them with --input and --output)",
                            lin->n_inputs, lin->n_outputs);
            status = -2;
            goto done;
        }
        status = print_tf(lin, diags);
    } else if (args->bode) {
        if (lin->n_eliminated > 0) /* stdout is CSV */
            cli_message("linearize: %d algebraic unknown%s eliminated", lin->n_eliminated,
                        lin->n_eliminated == 1 ? "" : "s");
        if (!args->freq_given) default_range(n, re, im, args);
        status = print_bode(lin, args, diags);
    } else {
        if (args->format == FORMAT_JSON)
            print_json(lin, re, im);
        else if (args->format == FORMAT_OCTAVE)
            print_octave(lin, path);
        else
            print_text(lin, re, im);
        status = args->plot ? plot_pole_zero(lin, re, im, args->plot, diags) : 0;
    }
done:
    free(re);
    free(im);
    return status;
}

/* The options' combinations (after parsing). 0, or -1 after a usage error. */
static int check_args(const CliModelArgs *args, const LinArgs *lin)
{
    if (args->t < 0)
        return cli_usage_error("linearize", "--at-time: %g is before the start, 0", args->t);
    if (lin->bode && lin->tf) return cli_usage_error("linearize", "--bode or --tf, not both");
    if ((lin->bode || lin->tf) && lin->format_given)
        return cli_usage_error("linearize", "--%s prints its own format: no --json or --format",
                               lin->bode ? "bode" : "tf");
    if (lin->freq_given && !lin->bode) return cli_usage_error("linearize", "--freq is for --bode");
    if (lin->plot && lin->tf)
        return cli_usage_error(
            "linearize", "--plot draws the Bode plot (--bode) or the pole-zero map, not --tf");
    if (lin->plot && cli_same_file(lin->plot, args->path))
        return cli_usage_error("linearize", "--plot '%s' is the model itself", lin->plot);
    return 0;
}

int cmd_linearize(int argc, char **argv)
{
    static const CliOption options[] = {
        {KEY_INPUT, 0, "input", 1},   {KEY_OUTPUT, 0, "output", 1}, {KEY_JSON, 0, "json", 0},
        {KEY_FORMAT, 0, "format", 1}, {KEY_BODE, 0, "bode", 0},     {KEY_FREQ, 0, "freq", 1},
        {KEY_TF, 0, "tf", 0},         {KEY_PLOT, 0, "plot", 1},     {0, 0, NULL, 0}};
    CliModelArgs args;
    LinArgs lin_args = {calloc((size_t)argc + 1, sizeof(char *)),
                        calloc((size_t)argc + 1, sizeof(char *)),
                        0,
                        0,
                        FORMAT_TEXT,
                        0,
                        0,
                        0,
                        0,
                        0,
                        0,
                        50,
                        NULL};
    int exit_status = CLI_EXIT_USAGE;
    if (!lin_args.inputs || !lin_args.outputs) {
        cli_message("out of memory");
        exit_status = CLI_EXIT_INPUT;
    } else if (cli_parse_model_args_with("linearize", argc, argv, 1, options, on_option, &lin_args,
                                         &args) < 0) {
        if (!args.params || !args.inits) exit_status = CLI_EXIT_INPUT; /* out of memory */
        cli_model_args_free(&args);
    } else if (args.help) {
        exit_status = cli_print_usage(cmd_linearize_usage);
        cli_model_args_free(&args);
    } else if (check_args(&args, &lin_args) < 0) {
        cli_model_args_free(&args);
    } else {
        CliModel run;
        BgLinearization *lin = NULL;
        double *x = NULL;
        exit_status = CLI_EXIT_INPUT;
        if (cli_compile_model(&args, &run) == 0) {
            x = calloc((size_t)bg_model_n_states(run.model) + 1, sizeof *x);
            BgLinearizeOptions choice = {args.t,           x,
                                         lin_args.inputs,  lin_args.n_inputs,
                                         lin_args.outputs, lin_args.n_outputs};
            if (x && operating_point(run.model, &args, x, run.diags) == 0 &&
                bg_linearize(run.graph, run.model, &choice, &lin, run.diags) == BG_OK) {
                int printed = print_result(lin, &lin_args, args.path, run.diags);
                exit_status = printed == 0    ? CLI_EXIT_OK
                              : printed == -2 ? CLI_EXIT_USAGE
                                              : CLI_EXIT_INPUT;
            }
        }
        bg_linearization_free(lin);
        free(x);
        exit_status = cli_end_model(&run, exit_status);
        cli_model_args_free(&args);
    }
    free(lin_args.inputs);
    free(lin_args.outputs);
    return exit_status;
}
