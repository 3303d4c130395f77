/* Plots for the bond command (`bond plot`, `bond simulate --plot`, `bond linearize --plot`,
 * and `bond report` for its SVG text): a figure of panels stacked one above the other, each
 * with its series of (x, y) points, drawn by PLplot. PLplot does the axes, the ticks (at round
 * numbers, chosen by plbox) and the legends (pllegend, outside the data, at the panel's right);
 * this module only says what goes where. The drawing is in the plot plugin (plot_plugin.h),
 * loaded when a figure is first written: a command that draws nothing does not load PLplot.
 * Not installed.
 *
 * SVG is written by PLplot's own svg driver (text stays text: labels can be searched and
 * styled); PNG and PDF by its cairo driver (pngcairo, pdfcairo), in the fontconfig sans font
 * (DejaVu Sans on Debian, which has the Greek letters). PLplot never prints and never exits
 * here: its error handlers are ours, and what it would write on stderr while drawing is caught
 * and returned as the message.
 *
 * Labels are UTF-8 with PLplot's text escapes: "#d" starts a subscript and "#u" ends it, "##"
 * is a "#". plot_name_label makes one from a model's name the way the drawings of
 * `bond render` write it (alpha1 -> α1, k_w -> k with subscript w). */
#ifndef BG_CLI_PLOT_H
#define BG_CLI_PLOT_H

#include <stddef.h>

typedef enum { PLOT_SVG, PLOT_PNG, PLOT_PDF } PlotFormat;

/* How a series is drawn. */
typedef enum {
    PLOT_LINE,    /* a line through the points in order */
    PLOT_CROSSES, /* a × at each point (poles) */
    PLOT_CIRCLES  /* a ○ at each point (zeros) */
} PlotStyle;

/* A panel's options. */
enum {
    PLOT_LOG_X = 1,     /* x on a log scale (the x values must be > 0) */
    PLOT_ZERO_AXES = 2, /* draw the lines x = 0 and y = 0 (the pole-zero map's axes) */
};

typedef struct PlotFigure PlotFigure;

/* An empty figure; NULL when out of memory. */
PlotFigure *plot_figure_new(void);
void plot_figure_free(PlotFigure *figure); /* NULL: nothing */

/* Adds a panel below the others. Labels are copied; any may be NULL (none). Returns its
 * index, or -1 when out of memory. */
int plot_add_panel(PlotFigure *figure, const char *title, const char *x_label, const char *y_label,
                   unsigned options);
/* Adds a series to panel: n points, copied. label (copied) is its legend entry; a panel draws
 * a legend when it has more than one series with a label. Non-finite points are left out (a
 * line breaks there). Returns 0, or -1 when out of memory. */
int plot_add_series(PlotFigure *figure, int panel, const char *label, const double *x,
                    const double *y, size_t n, PlotStyle style);

/* Gives panel a map (a heat map with its colour bar): z over nx x ny grid points, z[i * ny + j]
 * at (x[i], y[j]), x and y ascending and evenly spaced; z_label names the colour bar. Copied.
 * Returns 0, or -1 when out of memory or the grid is not one. */
int plot_set_map(PlotFigure *figure, int panel, const double *x, int nx, const double *y, int ny,
                 const double *z, const char *z_label);

/* The size of the picture in pixels at 100 dpi (PNG), or in points (SVG, PDF). Defaults:
 * 800 wide, 300 per panel (at least 400) high. */
void plot_set_size(PlotFigure *figure, int width, int height);

/* The format a file's extension names (.svg, .png, .pdf, any case); -1 for any other. */
int plot_format_of_path(const char *path);

/* Draws the figure into path (written beside it under a temporary name, then renamed: a
 * failure leaves no partial file). Returns 0, or -1 with the reason in error (cut to
 * error_size). On success error may still hold what PLplot warned about ("" if nothing). */
int plot_write_file(const PlotFigure *figure, const char *path, PlotFormat format, char *error,
                    size_t error_size);

/* The figure as SVG text, NUL-terminated (caller frees with free), its length in *length when
 * length is not NULL. Drawn into a private temporary directory (mkdtemp) and read back; the
 * directory is removed. NULL with the reason in error. For `bond report`. */
char *plot_svg_string(const PlotFigure *figure, size_t *length, char *error, size_t error_size);

/* ---- Tables of columns: a CSV's, or the rows of a run ---- */
typedef struct {
    const char *const *names; /* n_columns */
    const char *const *units; /* per column, NULL for none; the array itself may be NULL */
    int n_columns;
    const double *rows; /* n_rows rows of n_columns values, row-major */
    size_t n_rows;
} PlotTable;

/* One panel per group of columns: panels[p] holds panel_sizes[p] column indices, each drawn
 * against the column x_column, its legend entry its name as plot_name_label writes it. The
 * axes say the names and units: x the x column's, y the column's when the panel has one, the
 * names (and a unit they share) when it has up to four, else the unit they share, if any.
 * NULL when out of memory. */
PlotFigure *plot_table_figure(const PlotTable *table, int x_column, int *const *panels,
                              const int *panel_sizes, int n_panels);

/* A model's name as an axis label: Greek letters and subscripts as `bond render` draws them
 * (render/labels.c, bg_render_name_text), every component of a flattened name kept
 * (board.alpha1 -> board.α1), then " [unit]" when unit is not NULL or empty. Caller frees
 * with free; NULL when out of memory. */
char *plot_name_label(const char *name, const char *unit);

#endif
