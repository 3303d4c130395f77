/* bond report FILE -o OUT.html: one self-contained HTML page about a model and a run of it —
 * the drawing (our SVG, made live by cli/report.js: a time slider colours and thickens every
 * bond by the power it carries), the equations, the port-Hamiltonian form, the parameters,
 * the energy audit, and the run's rows as JSON. Nothing in the page is fetched when it is
 * viewed: the script and the style (cli/report.js, cli/report.css) are built into the program
 * (build/cli/report_assets.h, made by the Makefile) and written into the page. */
#include <errno.h>
#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#include "cli.h"
#include "plot.h"
#include "report_assets.h" /* report_js[], report_css[]: written by the Makefile */

const char cmd_report_usage[] =
    "Usage: bond report FILE -o OUT.html [OPTION]...\n"
    "\n"
    "Simulates FILE from t = 0 to T (with every bond's effort and flow) and writes one\n"
    "self-contained HTML page, which fetches nothing when viewed: the drawing of the graph,\n"
    "live (a time slider and a play button colour every bond by the sign of the power e*f\n"
    "it carries, orange along its half arrow and blue against it, thicken it by |e*f|\n"
    "against the largest of the run, and show the states beside the storage elements;\n"
    "hovering a bond shows its effort, flow and power), the energy audit (H, P_supply,\n"
    "P_diss and E_err at the end, the largest |E_err|), the equations, the port-Hamiltonian\n"
    "form (or why the model has none), the parameters with their values and units, and the\n"
    "rows of the run as JSON (at most 521 frames: a longer run is thinned evenly, keeping\n"
    "the first and the last row). Open the page with #selftest after its address and it\n"
    "checks its own drawing and says so in a box at the top (the tests use it).\n"
    "\n"
    "Options:\n"
    "  -o, --output OUT.html    the page to write (required; .html or .htm)\n"
    "  -t, --t-end T            end time (> 0; default 10)\n"
    "      --dt DT              output interval (> 0; default T/500)\n"
    "  -p, --param NAME=EXPR    set parameter NAME to a number or an expression of the\n"
    "                           parameters, e.g. -p k=2*m (repeatable)\n"
    "      --init STATE=VALUE   set the initial value of state STATE (repeatable)\n"
    "      --at-time T          the time at which the port-Hamiltonian form is evaluated\n"
    "                           (default 0; at the initial state)\n"
    "  -h, --help               show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input or solver failure (a run that fails part way\n"
    "still writes the page, up to the failure), 2 bad usage.\n";

/* The page's frames: a run's rows, thinned evenly to at most REPORT_MAX_FRAMES + 1; the
 * default output interval gives REPORT_DEFAULT_FRAMES + 1 rows, which fit with room for the
 * rows of switching events. */
enum { REPORT_MAX_FRAMES = 520, REPORT_DEFAULT_FRAMES = 500 };
static const double default_t_end = 10;

/* ---- Arguments ----------------------------------------------------------------------------- */

typedef struct {
    CliModelArgs model; /* FILE, -p, --init, --at-time, -h */
    const char *output;
    double t_end, dt;
} ReportArgs;

enum { KEY_OUTPUT = 2000, KEY_T_END, KEY_DT };

static int take_option(void *user, int key, const char *value)
{
    ReportArgs *args = user;
    switch (key) {
    case KEY_OUTPUT: args->output = value; return 0;
    case KEY_T_END:
        /* a subnormal end time is no interval IDA can step over (as simulate) */
        return cli_parse_bounded("report", "-t", value, DBL_MIN, DBL_MAX, &args->t_end);
    case KEY_DT: return cli_parse_positive("report", "--dt", value, &args->dt);
    }
    return cli_usage_error("report", "unexpected option");
}

/* 1 if path ends in .html or .htm (any case). */
static int is_html_name(const char *path)
{
    const char *dot = strrchr(path, '.');
    if (!dot || strchr(dot, '/') || dot == path || dot[-1] == '/') return 0;
    return strcasecmp(dot, ".html") == 0 || strcasecmp(dot, ".htm") == 0;
}

/* Returns 0, or -1 after a usage error. */
static int parse_report(int argc, char **argv, ReportArgs *args)
{
    static const CliOption options[] = {{KEY_OUTPUT, 'o', "output", 1},
                                        {KEY_T_END, 't', "t-end", 1},
                                        {KEY_DT, 0, "dt", 1},
                                        {0, 0, NULL, 0}};
    args->output = NULL;
    args->t_end = default_t_end;
    args->dt = 0;
    if (cli_parse_model_args_with("report", argc, argv, 0, options, take_option, args,
                                  &args->model) < 0)
        return -1;
    if (args->model.help) return 0;
    if (!args->output) return cli_usage_error("report", "missing -o OUT.html");
    if (!is_html_name(args->output))
        return cli_usage_error("report", "-o '%s': the page is HTML, its name ends in .html",
                               args->output);
    if (cli_same_file(args->output, args->model.path))
        return cli_usage_error("report", "-o '%s' is the model itself: it would be overwritten",
                               args->output);
    if (args->dt <= 0) args->dt = args->t_end / REPORT_DEFAULT_FRAMES;
    return 0;
}

/* ---- The frames ---------------------------------------------------------------------------- */

/* Rows kept with a stride that doubles whenever the buffer is full, so that a run of any
 * length keeps at most `capacity` evenly spaced rows, row 0 among them; the last row is kept
 * apart and added at the end. */
typedef struct {
    int n_columns, capacity, n;
    long seen, stride, last_kept;
    double *rows; /* n rows of n_columns */
    double *last; /* the last row seen */
    int failed;   /* a row of another width */
} Frames;

static int frames_init(Frames *frames, int n_columns)
{
    memset(frames, 0, sizeof *frames);
    frames->n_columns = n_columns;
    frames->capacity = REPORT_MAX_FRAMES;
    frames->stride = 1;
    frames->last_kept = -1;
    frames->rows = malloc((size_t)(frames->capacity + 1) * (size_t)n_columns * sizeof(double));
    frames->last = malloc((size_t)n_columns * sizeof(double));
    return frames->rows && frames->last ? 0 : -1;
}

static void frames_free(Frames *frames)
{
    free(frames->rows);
    free(frames->last);
}

static double *frame_row(const Frames *frames, int k)
{
    return frames->rows + (size_t)k * (size_t)frames->n_columns;
}

/* Keeps every other frame (0, 2, 4, ...): the stride doubles. */
static void frames_halve(Frames *frames)
{
    int kept = 0;
    for (int k = 0; k < frames->n; k += 2, kept++)
        memmove(frame_row(frames, kept), frame_row(frames, k),
                (size_t)frames->n_columns * sizeof(double));
    frames->n = kept;
    frames->stride *= 2;
}

static void frames_append(Frames *frames, const double *row, long index)
{
    memcpy(frame_row(frames, frames->n++), row, (size_t)frames->n_columns * sizeof(double));
    frames->last_kept = index;
}

/* A BgSimOptions.on_row callback. */
static int keep_row(void *user, const double *row, int n_columns)
{
    Frames *frames = user;
    if (n_columns != frames->n_columns) {
        frames->failed = 1;
        return 1;
    }
    long index = frames->seen++;
    memcpy(frames->last, row, (size_t)n_columns * sizeof(double));
    if (index % frames->stride != 0) return 0;
    if (frames->n == frames->capacity) {
        frames_halve(frames);
        if (index % frames->stride != 0) return 0;
    }
    frames_append(frames, row, index);
    return 0;
}

/* The last row, when the stride left it out (the buffer has room for one more). */
static void frames_finish(Frames *frames)
{
    if (frames->seen > 0 && frames->last_kept != frames->seen - 1)
        frames_append(frames, frames->last, frames->seen - 1);
}

/* ---- What the page is made from ------------------------------------------------------------ */

typedef struct {
    const ReportArgs *args;
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
    char *svg; /* the drawing, from "<svg" on (into svg_data) */
    char *svg_data;
    char *equations;
    BgPhForm *ph;
    BgDiags *ph_diags; /* why there is no port-Hamiltonian form */
    Frames frames;
    BgSimStats stats;
    BgStatus solved;
} Report;

/* Load, causality, the drawing, the equations with the bond variables, the model. Returns 0,
 * or -1 with the reasons in report->diags. */
static int prepare(Report *report, const BgRenderPlugin *plugin)
{
    const ReportArgs *args = report->args;
    report->graph = cli_load_graph(args->model.path, report->diags);
    if (!report->graph) return -1;
    bg_graph_assign_causality(report->graph, report->diags);
    BgRenderOptions render_options;
    plugin->options_init(&render_options);
    render_options.format = BG_RENDER_SVG;
    size_t length;
    if (plugin->render_memory(report->graph, &render_options, &report->svg_data, &length,
                              report->diags) != BG_OK)
        return -1;
    report->svg = strstr(report->svg_data, "<svg");
    if (!report->svg) {
        cli_message("report: the drawing is not SVG");
        return -1;
    }
    BgSystemOptions system_options;
    bg_system_options_init(&system_options);
    system_options.bond_variables = 1;
    report->system = bg_system_build_with(report->graph, &system_options, report->diags);
    if (!report->system) return -1;
    report->equations = bg_system_print_all(report->system, 0);
    report->model = bg_model_compile_with(report->system, args->model.params,
                                          args->model.param_exprs, args->model.n_params,
                                          args->model.inits, args->model.n_inits, report->diags);
    if (!report->equations || !report->model) return -1;
    report->ph_diags = bg_diags_new();
    if (!report->ph_diags) return -1;
    bg_ph_form(report->graph, report->model, args->model.t, NULL, &report->ph, report->ph_diags);
    return 0;
}

/* The run, its rows into report->frames. Returns 0, or -1 (the reasons in report->diags). */
static int run(Report *report)
{
    if (frames_init(&report->frames, bg_model_n_columns(report->model)) < 0) {
        cli_message("out of memory");
        return -1;
    }
    BgSimOptions options;
    bg_sim_options_init(&options);
    options.t_end = report->args->t_end;
    options.dt = report->args->dt;
    options.on_row = keep_row;
    options.user = &report->frames;
    report->solved = bg_simulate(report->model, &options, &report->stats, report->diags);
    frames_finish(&report->frames);
    return report->solved == BG_OK ? 0 : -1;
}

/* ---- HTML ---------------------------------------------------------------------------------- */

/* text with &, <, >, " and ' as entities: safe in element content and in quoted attributes. */
static void html_text(FILE *out, const char *text)
{
    for (const char *c = text ? text : ""; *c; c++) switch (*c) {
        case '&': fputs("&amp;", out); break;
        case '<': fputs("&lt;", out); break;
        case '>': fputs("&gt;", out); break;
        case '"': fputs("&quot;", out); break;
        case '\'': fputs("&#39;", out); break;
        default: fputc(*c, out);
        }
}

static void html_printf(FILE *out, const char *fmt, ...) CLI_PRINTF(2, 3);
/* printf, the result escaped (html_text). */
static void html_printf(FILE *out, const char *fmt, ...)
{
    char small[512];
    va_list list;
    va_start(list, fmt);
    int length = vsnprintf(small, sizeof small, fmt, list);
    va_end(list);
    if (length < 0) return;
    if ((size_t)length < sizeof small) {
        html_text(out, small);
        return;
    }
    char *big = malloc((size_t)length + 1);
    if (!big) return;
    va_start(list, fmt);
    vsnprintf(big, (size_t)length + 1, fmt, list);
    va_end(list);
    html_text(out, big);
    free(big);
}

/* A number as the CSV writes it (shortest round trip), "—" when there is none. */
static void html_number(FILE *out, double value)
{
    if (value != value || value - value != 0) {
        fputs(value != value ? "NaN" : value > 0 ? "inf" : "-inf", out);
        return;
    }
    cli_json_number(out, value);
}

/* A JSON string inside <script>: as cli_json_string, with <, > and & as \u escapes so that no
 * "</script>" or comment can end the element early. */
static void script_string(FILE *out, const char *text)
{
    fputc('"', out);
    for (const unsigned char *c = (const unsigned char *)(text ? text : ""); *c; c++) {
        if (*c == '"' || *c == '\\') fprintf(out, "\\%c", *c);
        else if (*c == '<' || *c == '>' || *c == '&' || *c < 0x20) fprintf(out, "\\u%04x", *c);
        else fputc(*c, out);
    }
    fputc('"', out);
}

/* The model's name: FILE without its directory and .xml. */
static void model_name(const char *path, char *name, size_t size)
{
    if (strcmp(path, "-") == 0) path = "stdin";
    const char *slash = strrchr(path, '/');
    snprintf(name, size, "%s", slash ? slash + 1 : path);
    char *dot = strrchr(name, '.');
    if (dot && dot != name && strcasecmp(dot, ".xml") == 0) *dot = '\0';
}

static void write_head(FILE *out, const Report *report, const char *name)
{
    fputs("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
          "<meta name=\"generator\" content=\"bond report (libbond " BG_VERSION ")\">\n<title>",
          out);
    html_text(out, name);
    fputs(" — bond report</title>\n<style>\n", out);
    fputs(report_css, out);
    fputs("</style>\n</head>\n<body>\n<pre id=\"selftest\" hidden></pre>\n<header>\n<h1>", out);
    html_text(out, name);
    fputs("</h1>\n<p class=\"run\">", out);
    html_text(out, cli_display_name(report->args->model.path));
    html_printf(out, ": a run from t = 0 to %g", report->args->t_end);
    html_printf(out, " (output every %g; %d frames shown", report->args->dt, report->frames.n);
    if (report->frames.stride > 1) html_printf(out, ", one row in %ld", report->frames.stride);
    fputs(")</p>\n</header>\n", out);
}

static void write_drawing(FILE *out, const Report *report)
{
    fputs("<section id=\"drawing-section\">\n<h2>The bond graph, live</h2>\n"
          "<div class=\"controls\">\n"
          "<button id=\"play\" type=\"button\">Play</button>\n"
          "<input id=\"slider\" type=\"range\" min=\"0\" value=\"0\" step=\"1\" ",
          out);
    fprintf(out, "max=\"%d\" aria-label=\"frame\">\n", report->frames.n > 0 ? report->frames.n - 1 : 0);
    fputs("<span id=\"time\">t = 0</span>\n<span id=\"energy\"></span>\n</div>\n"
          "<p class=\"legend\"><span class=\"along\">■</span> power along the half arrow "
          "<span class=\"against\">■</span> against it; width: |e·f| against the largest "
          "of the run. Hover a bond for its effort, flow and power.</p>\n"
          "<div id=\"drawing\">\n",
          out);
    fputs(report->svg, out);
    fputs("</div>\n<div id=\"tooltip\" hidden></div>\n</section>\n", out);
}

/* The row's columns by name; -1 if absent. */
static int column(const Report *report, const char *name)
{
    return bg_model_column_index(report->model, name);
}

static void write_audit(FILE *out, const Report *report)
{
    fputs("<section id=\"audit\">\n<h2>Energy audit</h2>\n", out);
    const Frames *frames = &report->frames;
    if (frames->n == 0) {
        fputs("<p>The run gave no row.</p>\n</section>\n", out);
        return;
    }
    const double *first = frame_row(frames, 0), *last = frame_row(frames, frames->n - 1);
    static const char *const names[] = {"H", "P_supply", "P_diss", "E_err"};
    static const char *const meanings[] = {
        "the energy stored", "the power the sources deliver", "the power the R elements take",
        "H − H(0) − ∫(P_supply − P_diss) dt: what the integration lost or made"};
    fputs("<table>\n<tr><th>quantity</th><th>at t = 0</th><th>at the end (t = ", out);
    html_number(out, last[0]);
    fputs(")</th><th>meaning</th></tr>\n", out);
    for (int k = 0; k < 4; k++) {
        int c = column(report, names[k]);
        if (c < 0) continue;
        fprintf(out, "<tr><td>%s</td><td class=\"number\">", names[k]);
        html_number(out, first[c]);
        fputs("</td><td class=\"number\">", out);
        html_number(out, last[c]);
        fprintf(out, "</td><td>%s</td></tr>\n", meanings[k]);
    }
    fputs("</table>\n<p>Largest |E_err| over the run: <span id=\"max-energy-error\">", out);
    html_number(out, report->stats.max_energy_error);
    fputs("</span>", out);
    if (report->stats.max_energy > 0) {
        fputs(" (", out);
        html_number(out, report->stats.max_energy_error / report->stats.max_energy);
        fputs(" of the largest |H|)", out);
    }
    fputs(".</p>\n</section>\n", out);
}

/* At most this many states share the trajectories' first panel: more lines than a legend can
 * tell apart (the page's data has them all). */
#define REPORT_PLOT_STATES 12

/* The trajectories, drawn by PLplot (cli/plot.h): the states (the first REPORT_PLOT_STATES),
 * H, the audit's powers and E_err, each in a panel of its own, against t, from the page's
 * frames. Where they cannot be drawn the section says why; the page is still written. */
static void write_plots(FILE *out, const Report *report)
{
    const Frames *frames = &report->frames;
    int n_columns = frames->n_columns, n_states = bg_model_n_states(report->model);
    const char **names = calloc((size_t)n_columns, sizeof *names);
    const char **units = calloc((size_t)n_columns, sizeof *units);
    char (*unit_text)[64] = calloc((size_t)n_columns, sizeof *unit_text);
    int states[REPORT_PLOT_STATES], energy[1], powers[2], error_column[1];
    int *panels[4], sizes[4], n_panels = 0, n_plotted = 0;
    char message[600] = "out of memory";
    char *svg = NULL;
    PlotFigure *figure = NULL;
    if (names && units && unit_text) {
        for (int c = 0; c < n_columns; c++) {
            names[c] = bg_model_column_name(report->model, c);
            if (bg_graph_unit(report->graph, names[c], unit_text[c], sizeof unit_text[c]) > 0)
                units[c] = unit_text[c];
        }
        for (int c = 1; c <= n_states && n_plotted < REPORT_PLOT_STATES; c++) states[n_plotted++] = c;
        int h = column(report, "H"), supply = column(report, "P_supply"),
            diss = column(report, "P_diss"), err = column(report, "E_err");
        if (n_plotted) panels[n_panels] = states, sizes[n_panels++] = n_plotted;
        if (h >= 0) energy[0] = h, panels[n_panels] = energy, sizes[n_panels++] = 1;
        if (supply >= 0 && diss >= 0)
            powers[0] = supply, powers[1] = diss, panels[n_panels] = powers, sizes[n_panels++] = 2;
        if (err >= 0) error_column[0] = err, panels[n_panels] = error_column, sizes[n_panels++] = 1;
        PlotTable table = {names, units, n_columns, frames->rows, (size_t)frames->n};
        figure = frames->n > 0 && n_panels > 0
                     ? plot_table_figure(&table, 0, panels, sizes, n_panels)
                     : NULL;
        if (frames->n == 0) snprintf(message, sizeof message, "the run gave no rows");
        if (figure) {
            plot_set_size(figure, 800, 220 * n_panels);
            svg = plot_svg_string(figure, NULL, message, sizeof message);
        }
    }
    fputs("<section id=\"plots\">\n<h2>Trajectories</h2>\n", out);
    const char *drawing = svg ? strstr(svg, "<svg") : NULL;
    if (drawing) {
        if (n_states > REPORT_PLOT_STATES)
            fprintf(out, "<p class=\"note\">The first %d of %d states; the page's data holds "
                         "them all.</p>\n", REPORT_PLOT_STATES, n_states);
        fputs("<div class=\"plot\">\n", out);
        fputs(drawing, out);
        fputs("</div>\n", out);
    } else {
        fputs("<p class=\"note\">The trajectories could not be drawn: ", out);
        html_text(out, message);
        fputs(".</p>\n", out);
    }
    fputs("</section>\n", out);
    free(svg);
    plot_figure_free(figure);
    free(names);
    free(units);
    free(unit_text);
}

static void write_equations(FILE *out, const Report *report)
{
    fputs("<section id=\"equations\">\n<h2>Equations</h2>\n<pre>", out);
    html_text(out, report->equations);
    fputs("</pre>\n</section>\n", out);
}

/* ---- The port-Hamiltonian form, as text ---- */

static const char *const ph_matrix_names[BG_PH_N_MATRICES] = {"J", "R", "g", "C", "D"};

static const char *ph_row_name(const BgPhForm *form, BgPhMatrix which, int i)
{
    return which == BG_PH_C || which == BG_PH_D ? bg_ph_input_name(form, i)
                                                : bg_ph_state_name(form, i);
}

static const char *ph_col_name(const BgPhForm *form, BgPhMatrix which, int j)
{
    return which == BG_PH_G || which == BG_PH_D ? bg_ph_input_name(form, j)
                                                : bg_ph_state_name(form, j);
}

/* The form as `bond ph` prints it, shorter: x, u, H, the signals it reads, each matrix's
 * nonzero entries, the reconstruction rates and the checks, escaped. */
static void write_ph_text(FILE *out, const BgPhForm *form)
{
    int n = bg_ph_n_states(form), m = bg_ph_n_inputs(form);
    fputs("dx/dt = (J - R) dH/dx + g u,  y = C dH/dx + D u\nx:", out);
    for (int i = 0; i < n; i++) html_printf(out, " %s", bg_ph_state_name(form, i));
    fputs(n ? "\nu:" : " (none)\nu:", out);
    for (int k = 0; k < m; k++) html_printf(out, " %s", bg_ph_input_name(form, k));
    fputs(m ? "\n" : " (none)\n", out);
    char *text = bg_ph_hamiltonian(form, 0);
    html_printf(out, "H = %s\n", text ? text : "?");
    bg_free(text);
    for (int k = 0; k < bg_ph_n_signals(form); k++) {
        text = bg_ph_signal(form, k, 0);
        html_printf(out, "%s  %s = %s\n", k ? "" : "where\n", bg_ph_signal_name(form, k),
                    text ? text : "?");
        bg_free(text);
    }
    for (int w = 0; w < BG_PH_N_MATRICES; w++) {
        int rows, cols, shown = 0;
        bg_ph_matrix_size(form, (BgPhMatrix)w, &rows, &cols);
        fprintf(out, "%s:", ph_matrix_names[w]);
        for (int i = 0; i < rows; i++)
            for (int j = 0; j < cols; j++) {
                text = bg_ph_entry(form, (BgPhMatrix)w, i, j, 0);
                if (text && strcmp(text, "0") != 0) {
                    html_printf(out, "\n  [%s, %s] = %s", ph_row_name(form, (BgPhMatrix)w, i),
                                ph_col_name(form, (BgPhMatrix)w, j), text);
                    shown++;
                }
                bg_free(text);
            }
        fputs(shown ? "\n" : rows > 0 && cols > 0 ? " 0\n" : " (empty)\n", out);
    }
    for (int i = 0; i < bg_ph_n_reconstructed(form); i++) {
        text = bg_ph_reconstruction(form, i, 0);
        html_printf(out, "%s  d(%s)/dt = %s\n", i ? "" : "reconstruction:\n",
                    bg_ph_reconstructed_name(form, i), text ? text : "?");
        bg_free(text);
    }
    for (int k = 0; k < bg_ph_n_nonlinear(form); k++) {
        const char *attribute = "";
        const char *law = bg_ph_nonlinear_law(form, k, &attribute);
        html_printf(out, "nonlinear R '%s': %s = %s\n", bg_ph_nonlinear_id(form, k), attribute,
                    law ? law : "?");
    }
    BgPhChecks checks;
    bg_ph_checks(form, &checks);
    html_printf(out, "checks at the point: |J + J^T| %.3g, |R - R^T| %.3g, smallest eigenvalue "
                     "of R %.6g, |C - g^T| %.3g\n",
                checks.j_skew_error, checks.r_symmetry_error, checks.r_min_eigenvalue,
                checks.output_error);
}

static void write_ph(FILE *out, const Report *report)
{
    fputs("<section id=\"port-hamiltonian\">\n<h2>Port-Hamiltonian form</h2>\n", out);
    if (report->ph) {
        fputs("<p>At t = ", out);
        html_printf(out, "%g", report->args->model.t);
        fputs(" and the initial state: the text of <code>bond ph</code> (its values and LaTeX "
              "there).</p>\n",
              out);
        fputs("<pre>", out);
        write_ph_text(out, report->ph);
        fputs("</pre>\n", out);
    } else {
        fputs("<p class=\"note\">This model has no port-Hamiltonian form:</p>\n<pre>", out);
        char line[1200];
        for (int i = 0; i < bg_diags_count(report->ph_diags); i++) {
            const BgDiag *diag = bg_diags_get(report->ph_diags, i);
            if (diag->severity != BG_ERROR) continue;
            bg_diag_format(diag, line, sizeof line);
            html_text(out, line);
            fputc('\n', out);
        }
        fputs("</pre>\n", out);
    }
    fputs("</section>\n", out);
}

static void write_parameters(FILE *out, const Report *report)
{
    fputs("<section id=\"parameters\">\n<h2>Parameters</h2>\n", out);
    int n = bg_graph_n_params(report->graph);
    if (n == 0) {
        fputs("<p>None.</p>\n</section>\n", out);
        return;
    }
    fputs("<table>\n<tr><th>name</th><th>value</th><th>unit</th></tr>\n", out);
    for (int i = 0; i < n; i++) {
        const char *name = bg_graph_param_name(report->graph, i);
        double value = NAN;
        bg_model_param(report->model, name, &value);
        fputs("<tr><td>", out);
        html_text(out, name);
        fputs("</td><td class=\"number\">", out);
        html_number(out, value);
        fputs("</td><td>", out);
        html_text(out, bg_graph_param_unit(report->graph, i));
        fputs("</td></tr>\n", out);
    }
    fputs("</table>\n</section>\n", out);
}

/* ---- The data ---- */

static void write_bonds_json(FILE *out, const Report *report)
{
    const BgGraph *graph = report->graph;
    char name[600];
    fputs(",\n\"bonds\": [", out);
    for (int b = 0; b < bg_graph_n_bonds(graph); b++) {
        const char *id = bg_graph_bond_id(graph, b);
        fputs(b ? ",\n  {\"id\": " : "\n  {\"id\": ", out);
        script_string(out, id);
        fputs(", \"tail\": ", out);
        script_string(out, bg_graph_element_id(graph, bg_graph_bond_tail(graph, b)));
        fputs(", \"head\": ", out);
        script_string(out, bg_graph_element_id(graph, bg_graph_bond_head(graph, b)));
        snprintf(name, sizeof name, "e_%s", id);
        fprintf(out, ", \"effort\": %d", column(report, name));
        snprintf(name, sizeof name, "f_%s", id);
        fprintf(out, ", \"flow\": %d}", column(report, name));
    }
    fputs("]", out);
}

static void write_storage_json(FILE *out, const Report *report)
{
    const BgGraph *graph = report->graph;
    int shown = 0;
    fputs(",\n\"storage\": [", out);
    for (int i = 0; i < bg_graph_n_elements(graph); i++) {
        const char *state = bg_graph_element_state(graph, i);
        int c = state ? column(report, state) : -1;
        if (c < 0) continue;
        fputs(shown++ ? ",\n  {\"element\": " : "\n  {\"element\": ", out);
        script_string(out, bg_graph_element_id(graph, i));
        fputs(", \"state\": ", out);
        script_string(out, state);
        fprintf(out, ", \"column\": %d}", c);
    }
    fputs("]", out);
}

/* The rows, column by column: "columns" names them, "data"[c][k] is column c at frame k. */
static void write_data(FILE *out, const Report *report, const char *name)
{
    const Frames *frames = &report->frames;
    int n_columns = bg_model_n_columns(report->model);
    fputs("<script type=\"application/json\" id=\"report-data\">\n{\"model\": ", out);
    script_string(out, name);
    fputs(", \"file\": ", out);
    script_string(out, cli_display_name(report->args->model.path));
    fputs(", \"t_end\": ", out);
    cli_json_number(out, report->args->t_end);
    fprintf(out, ", \"frames\": %d, \"stride\": %ld, \"complete\": %s", frames->n,
            frames->stride, report->solved == BG_OK ? "true" : "false");
    fputs(", \"max_energy_error\": ", out);
    cli_json_number(out, report->stats.max_energy_error);
    write_bonds_json(out, report);
    write_storage_json(out, report);
    fputs(",\n\"columns\": [", out);
    for (int c = 0; c < n_columns; c++) {
        if (c) fputs(", ", out);
        script_string(out, bg_model_column_name(report->model, c));
    }
    fputs("],\n\"data\": [", out);
    for (int c = 0; c < n_columns; c++) {
        fputs(c ? ",\n  [" : "\n  [", out);
        for (int k = 0; k < frames->n; k++) {
            if (k) fputc(',', out);
            cli_json_number(out, frame_row(frames, k)[c]);
        }
        fputc(']', out);
    }
    fputs("]}\n</script>\n", out);
}

/* Returns 0, or -1 after the message. */
static int write_page(const Report *report)
{
    const char *path = report->args->output;
    char name[256];
    model_name(report->args->model.path, name, sizeof name);
    FILE *out = fopen(path, "w");
    if (!out) {
        cli_message("cannot write %s: %s", path, strerror(errno));
        return -1;
    }
    write_head(out, report, name);
    fputs("<main>\n", out);
    write_drawing(out, report);
    write_audit(out, report);
    write_plots(out, report);
    write_equations(out, report);
    write_ph(out, report);
    write_parameters(out, report);
    fputs("</main>\n", out);
    write_data(out, report, name);
    fputs("<script>\n", out);
    fputs(report_js, out);
    fputs("</script>\n</body>\n</html>\n", out);
    int failed = ferror(out);
    if (fclose(out) != 0) failed = 1;
    if (failed) cli_message("cannot write %s: %s", path, strerror(errno ? errno : EIO));
    return failed ? -1 : 0;
}

/* ---- The command --------------------------------------------------------------------------- */

static void free_report(Report *report)
{
    frames_free(&report->frames);
    bg_ph_free(report->ph);
    bg_diags_free(report->ph_diags);
    bg_free(report->equations);
    bg_free(report->svg_data);
    bg_model_free(report->model);
    bg_system_free(report->system);
    bg_graph_free(report->graph);
    bg_diags_free(report->diags);
}

/* Everything after the arguments. Returns the exit status. */
static int make_report(const ReportArgs *args)
{
    const BgRenderPlugin *plugin = cli_load_render_plugin();
    if (!plugin) return CLI_EXIT_INPUT;
    Report report = {.args = args, .diags = bg_diags_new(), .solved = BG_ERR_USAGE};
    if (!report.diags) {
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }
    int status = CLI_EXIT_INPUT;
    if (prepare(&report, plugin) < 0) {
        cli_print_failure(report.diags, cli_display_name(args->model.path), "report");
    } else {
        int ran = run(&report) == 0;
        /* a run that failed part way still makes a page, of the rows it reached */
        int written = report.frames.n > 0 && write_page(&report) == 0;
        cli_print_diags(report.diags);
        if (!ran && bg_diags_errors(report.diags) == 0)
            cli_message("%s: simulation failed: %s", cli_display_name(args->model.path),
                        bg_status_message(report.solved));
        if (ran && written && bg_diags_errors(report.diags) == 0) status = CLI_EXIT_OK;
    }
    free_report(&report);
    plugin->shutdown(); /* Graphviz's context, made for the drawing */
    return status;
}

int cmd_report(int argc, char **argv)
{
    ReportArgs args;
    int status;
    if (parse_report(argc, argv, &args) < 0)
        status = args.model.params ? CLI_EXIT_USAGE : CLI_EXIT_INPUT;
    else if (args.model.help)
        status = cli_print_usage(cmd_report_usage);
    else
        status = make_report(&args);
    cli_model_args_free(&args.model);
    return status;
}
