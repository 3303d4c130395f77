/* bond plot CSV [COLUMN]... -o OUT: draws columns of a CSV (one that `bond simulate` wrote, or
 * any with a header of names and rows of numbers) against t or another column, one panel per
 * group, through cli/plot.c. With --model FILE the states are known and the axes get the
 * model's units. */
#include <errno.h>
#include <fnmatch.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"
#include "csv.h"
#include "plot.h"

const char cmd_plot_usage[] =
    "Usage: bond plot CSV [COLUMN]... -o OUT [OPTION]...\n"
    "\n"
    "Draws columns of CSV (a header of names, then rows of numbers, as `bond simulate`\n"
    "writes; - for standard input) against t, as SVG, PNG or PDF by the extension of OUT.\n"
    "COLUMNs are names or globs (p_*, 'board.*'); they go into one panel. Without COLUMNs or\n"
    "--panel: with --model, the model's states in one panel and H in a second; without, every\n"
    "column but t and the energy audit (P_supply, P_diss, E_err) in one panel, H in a second.\n"
    "Axis labels are the column names as the drawings of `bond render` write them (alpha1\n"
    "as α1, k_w with a subscript w), with the model's units when --model gives them.\n"
    "\n"
    "Options:\n"
    "  -o, --output OUT        the picture: OUT.svg, OUT.png or OUT.pdf (required); - for\n"
    "                          SVG on standard output\n"
    "      --panel COL,...     a panel of these columns (names or globs; repeatable, one\n"
    "                          panel each, below those of the COLUMNs)\n"
    "      --x COLUMN          draw against COLUMN instead of t: a phase portrait (the\n"
    "                          snakeboard's path: --x x y)\n"
    "      --model FILE        the model the CSV came from: its states and its units\n"
    "      --size WxH          the picture's size in pixels at 100 dpi (default 800 wide,\n"
    "                          300 high per panel)\n"
    "  -h, --help              show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input (an unreadable or malformed CSV, a bad model),\n"
    "2 bad usage (an unknown column or option, an output that is not .svg, .png or .pdf).\n";

/* ---- Arguments ----------------------------------------------------------------------------- */

enum { KEY_PANEL = 1000, KEY_X, KEY_MODEL, KEY_SIZE };

typedef struct {
    const char *csv, *output, *x, *model;
    const char **columns, **panels; /* operands after CSV; --panel values */
    int n_columns, n_panels;
    int width, height;
    int help;
} PlotArgs;

static int parse_size(const char *text, PlotArgs *args)
{
    int width, height;
    char end;
    if (sscanf(text, "%dx%d%c", &width, &height, &end) != 2 || width < 100 || height < 100 ||
        width > 10000 || height > 10000)
        return cli_usage_error("plot", "--size: expected WxH in pixels (100 to 10000), got '%s'",
                               text);
    args->width = width, args->height = height;
    return 0;
}

static int parse_plot(int argc, char **argv, PlotArgs *args)
{
    static const CliOption options[] = {{'o', 'o', "output", 1},  {KEY_PANEL, 0, "panel", 1},
                                        {KEY_X, 0, "x", 1},       {KEY_MODEL, 0, "model", 1},
                                        {KEY_SIZE, 0, "size", 1}, {'h', 'h', "help", 0},
                                        {0, 0, NULL, 0}};
    CliParser parser = {"plot", argc, argv, 1, 0};
    const char *value;
    int key;
    while ((key = cli_next_option(&parser, options, &value)) != CLI_OPT_END) {
        switch (key) {
        case -1: return -1;
        case 'h': args->help = 1; return 0;
        case CLI_OPT_OPERAND:
            if (!args->csv)
                args->csv = value;
            else
                args->columns[args->n_columns++] = value;
            break;
        case 'o': args->output = value; break;
        case KEY_PANEL: args->panels[args->n_panels++] = value; break;
        case KEY_X: args->x = value; break;
        case KEY_MODEL: args->model = value; break;
        case KEY_SIZE:
            if (parse_size(value, args) < 0) return -1;
            break;
        }
    }
    if (!args->csv) return cli_usage_error("plot", "missing CSV");
    if (!args->output) return cli_usage_error("plot", "missing -o OUT (.svg, .png or .pdf)");
    if (strcmp(args->output, "-") != 0 && plot_format_of_path(args->output) < 0) {
        const char *dot = strrchr(args->output, '.');
        return cli_usage_error("plot",
                               dot && !strchr(dot, '/')
                                   ? "-o %s: unknown extension; the picture is .svg, .png or .pdf"
                                   : "-o %s: no extension; the picture is .svg, .png or .pdf",
                               args->output);
    }
    if (cli_same_file(args->output, args->csv))
        return cli_usage_error("plot", "-o '%s' is the CSV itself: it would be overwritten",
                               args->output);
    return 0;
}

/* ---- Columns ------------------------------------------------------------------------------- */

typedef struct {
    int **columns; /* per panel, its column indices */
    int *sizes;
    int n;
} Panels;

static void panels_free(Panels *panels)
{
    for (int p = 0; p < panels->n; p++) free(panels->columns[p]);
    free(panels->columns);
    free(panels->sizes);
}

/* A new empty panel with room for every column. Its index, or -1 when out of memory. */
static int add_panel(Panels *panels, int n_columns)
{
    int **columns = realloc(panels->columns, (size_t)(panels->n + 1) * sizeof *columns);
    if (columns) panels->columns = columns;
    int *sizes = columns ? realloc(panels->sizes, (size_t)(panels->n + 1) * sizeof *sizes) : NULL;
    if (sizes) panels->sizes = sizes;
    int *chosen = sizes ? malloc((size_t)n_columns * sizeof *chosen) : NULL;
    if (!chosen) return cli_message("out of memory"), -1;
    panels->columns[panels->n] = chosen;
    panels->sizes[panels->n] = 0;
    return panels->n++;
}

static void add_column(Panels *panels, int panel, int column)
{
    for (int k = 0; k < panels->sizes[panel]; k++)
        if (panels->columns[panel][k] == column) return;
    panels->columns[panel][panels->sizes[panel]++] = column;
}

/* Adds the columns the comma-separated patterns match to panel. 0, or -1 after a usage error
 * naming the pattern that matches nothing. */
static int add_patterns(Panels *panels, int panel, const char *patterns, const CsvTable *table,
                        int x_column, const char *file)
{
    char *copy = strdup(patterns);
    if (!copy) return cli_message("out of memory"), -1;
    int result = 0;
    char *pattern = copy;
    for (;;) {
        char *comma = strchr(pattern, ',');
        if (comma) *comma = '\0';
        int matched = 0;
        for (int c = 0; *pattern && c < table->n_columns; c++)
            if (fnmatch(pattern, table->names[c], 0) == 0) {
                matched = 1;
                if (c != x_column) add_column(panels, panel, c);
            }
        if (!matched) {
            result = cli_usage_error(
                "plot", *pattern ? "no column '%s' in %s" : "an empty column name%s in %s", pattern,
                file);
            break;
        }
        if (!comma) break;
        pattern = comma + 1;
    }
    free(copy);
    return result;
}

static int column_named(const CsvTable *table, const char *name)
{
    for (int c = 0; c < table->n_columns; c++)
        if (strcmp(table->names[c], name) == 0) return c;
    return -1;
}

/* The default panels: the states (with the model) or every column but t and the audit, then
 * H. 0, or -1 after the message. */
static int default_panels(Panels *panels, const CsvTable *table, int x_column, const BgModel *model,
                          const char *file)
{
    int values = add_panel(panels, table->n_columns);
    if (values < 0) return -1;
    int h = column_named(table, "H");
    for (int c = 0; c < table->n_columns; c++) {
        const char *name = table->names[c];
        if (c == x_column || c == h) continue;
        if (model ? bg_model_state_index(model, name) >= 0
                  : strcmp(name, "t") != 0 && strcmp(name, "P_supply") != 0 &&
                        strcmp(name, "P_diss") != 0 && strcmp(name, "E_err") != 0)
            add_column(panels, values, c);
    }
    if (h >= 0 && h != x_column) {
        int energy = add_panel(panels, table->n_columns);
        if (energy < 0) return -1;
        add_column(panels, energy, h);
    }
    /* a panel left empty is dropped */
    for (int p = panels->n - 1; p >= 0; p--)
        if (panels->sizes[p] == 0) {
            free(panels->columns[p]);
            memmove(&panels->columns[p], &panels->columns[p + 1],
                    (size_t)(panels->n - p - 1) * sizeof *panels->columns);
            memmove(&panels->sizes[p], &panels->sizes[p + 1],
                    (size_t)(panels->n - p - 1) * sizeof *panels->sizes);
            panels->n--;
        }
    if (panels->n == 0) {
        cli_message("%s: no column to plot besides %s", file, table->names[x_column]);
        return -1;
    }
    return 0;
}

/* ---- The command --------------------------------------------------------------------------- */

typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
} Model;

/* --model: loads and compiles FILE for its states and units. 0, or -1 after the messages. */
static int load_model(const char *path, Model *model)
{
    model->diags = bg_diags_new();
    if (!model->diags) return cli_message("out of memory"), -1;
    model->graph = cli_load_graph(path, model->diags);
    if (model->graph) bg_graph_assign_causality(model->graph, model->diags);
    if (model->graph) model->system = bg_system_build(model->graph, model->diags);
    if (model->system)
        model->model = bg_model_compile(model->system, NULL, 0, NULL, 0, model->diags);
    if (model->model) return 0;
    cli_print_failure(model->diags, cli_display_name(path), "loading the model");
    return -1;
}

static void model_free(Model *model)
{
    bg_model_free(model->model);
    bg_system_free(model->system);
    bg_graph_free(model->graph);
    bg_diags_free(model->diags);
}

/* The units of the columns from the model (NULL entries where it gives none); caller frees
 * each and the array. NULL when out of memory. */
static char **column_units(const CsvTable *table, const BgGraph *graph)
{
    char **units = calloc((size_t)table->n_columns, sizeof *units);
    if (!units || !graph) return units;
    for (int c = 0; c < table->n_columns; c++) {
        char unit[128];
        if (bg_graph_unit(graph, table->names[c], unit, sizeof unit) > 0) units[c] = strdup(unit);
    }
    return units;
}

/* Reads, chooses and draws. The exit status. */
static int plot(const PlotArgs *args)
{
    CsvTable table = {0};
    Panels panels = {0};
    Model model = {0};
    char **units = NULL;
    PlotFigure *figure = NULL;
    int status = CLI_EXIT_INPUT;
    const char *file = cli_display_name(args->csv);
    if (args->model && load_model(args->model, &model) < 0) goto done;
    if (csv_table_read(args->csv, &table) < 0) goto done;
    int x_column = column_named(&table, args->x ? args->x : "t");
    if (x_column < 0 && args->x) {
        cli_usage_error("plot", "--x: no column '%s' in %s", args->x, file);
        status = CLI_EXIT_USAGE;
        goto done;
    }
    if (x_column < 0) x_column = 0; /* no t: against the first column */
    if (args->n_columns) {
        int panel = add_panel(&panels, table.n_columns);
        if (panel < 0) goto done;
        for (int k = 0; k < args->n_columns; k++)
            if (add_patterns(&panels, panel, args->columns[k], &table, x_column, file) < 0) {
                status = CLI_EXIT_USAGE;
                goto done;
            }
    }
    for (int k = 0; k < args->n_panels; k++) {
        int panel = add_panel(&panels, table.n_columns);
        if (panel < 0) goto done;
        if (add_patterns(&panels, panel, args->panels[k], &table, x_column, file) < 0) {
            status = CLI_EXIT_USAGE;
            goto done;
        }
    }
    for (int p = 0; p < panels.n; p++)
        if (panels.sizes[p] == 0) {
            cli_usage_error("plot", "%s: nothing to draw against %s but itself",
                            p < (args->n_columns ? 1 : 0) ? "the COLUMNs" : "a --panel",
                            table.names[x_column]);
            status = CLI_EXIT_USAGE;
            goto done;
        }
    if (panels.n == 0 && default_panels(&panels, &table, x_column, model.model, file) < 0)
        goto done;
    units = column_units(&table, model.graph);
    if (!units) {
        cli_message("out of memory");
        goto done;
    }
    PlotTable plot_table = {(const char *const *)table.names, (const char *const *)units,
                            table.n_columns, table.rows, table.n_rows};
    figure = plot_table_figure(&plot_table, x_column, panels.columns, panels.sizes, panels.n);
    if (!figure) {
        cli_message("out of memory");
        goto done;
    }
    if (args->width) plot_set_size(figure, args->width, args->height);
    char error[600];
    if (strcmp(args->output, "-") == 0) { /* the SVG text, as `bond report` takes it */
        size_t length;
        char *svg = plot_svg_string(figure, &length, error, sizeof error);
        if (!svg) {
            cli_message("standard output: %s", error);
            goto done;
        }
        if (error[0]) cli_message("%s", error);
        fwrite(svg, 1, length, stdout);
        free(svg);
        status = cli_finish_stdout(CLI_EXIT_OK);
        goto done;
    }
    if (plot_write_file(figure, args->output, (PlotFormat)plot_format_of_path(args->output), error,
                        sizeof error) < 0) {
        cli_message("%s: %s", args->output, error);
        goto done;
    }
    if (error[0]) cli_message("%s: %s", args->output, error);
    status = CLI_EXIT_OK;
done:
    plot_figure_free(figure);
    if (units)
        for (int c = 0; c < table.n_columns; c++) free(units[c]);
    free(units);
    panels_free(&panels);
    csv_table_free(&table);
    model_free(&model);
    return status;
}

int cmd_plot(int argc, char **argv)
{
    PlotArgs args = {0};
    args.columns = calloc((size_t)argc + 1, sizeof *args.columns);
    args.panels = calloc((size_t)argc + 1, sizeof *args.panels);
    int status;
    if (!args.columns || !args.panels) {
        cli_message("out of memory");
        status = CLI_EXIT_INPUT;
    } else if (parse_plot(argc, argv, &args) < 0) {
        status = CLI_EXIT_USAGE;
    } else if (args.help) {
        status = cli_print_usage(cmd_plot_usage);
    } else {
        status = plot(&args);
    }
    free(args.columns);
    free(args.panels);
    return status;
}
