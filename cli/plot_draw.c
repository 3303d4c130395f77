/* The PLplot side of the bond command's plots (cli/plot.h says what they are), built into the
 * plugin build/libbond-plot.so only (plot_plugin.h). The axes, their ticks and the legends are
 * PLplot's (plbox with automatic ticks, pllegend); this file lays the panels out, chooses the
 * ranges and colours, and keeps PLplot from printing or exiting: plsexit's handler jumps back
 * here (PLplot would call exit() after it), plsabort's keeps the message, and whatever PLplot,
 * cairo or fontconfig write on stderr while a figure is drawn goes to a temporary file and
 * comes back as the message. */
#include <math.h>
#include <setjmp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include <plplot.h>

#include "bond.h"
#include "plot_plugin.h"

enum { DPI = 100 };

/* Colour map 0: the background, the axes and text, the grid, then the series' colours (those
 * of matplotlib's "tab10", which stay apart for most readers, colour-blind ones too). */
enum { COLOR_BACKGROUND, COLOR_INK, COLOR_GRID, COLOR_FIRST_SERIES };
static const unsigned char series_colors[][3] = {
    {31, 119, 180}, {255, 127, 14},  {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
    {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
enum { N_SERIES_COLORS = sizeof series_colors / sizeof series_colors[0] };

/* ---- Drawing ------------------------------------------------------------------------------- */

/* PLplot's state while a figure is drawn (PLplot itself is one global state too). */
static jmp_buf plplot_exit;
static char plplot_message[512];

/* plexit calls this, then prints and exits: jump back instead. */
static int on_plplot_exit(const char *message)
{
    if (!plplot_message[0]) snprintf(plplot_message, sizeof plplot_message, "%s", message);
    longjmp(plplot_exit, 1);
}

/* plabort: PLplot gives up on one call and goes on; the figure is then wrong. */
static void on_plplot_abort(const char *message)
{
    if (!plplot_message[0]) snprintf(plplot_message, sizeof plplot_message, "%s", message);
}

/* Whether PLplot has the device (a missing driver package would make plinit ask on stdin). */
static int have_device(const char *device)
{
    const char *menus[128], *names[128];
    const char **menu_list = menus, **name_list = names;
    int n = (int)(sizeof names / sizeof names[0]);
    plgDevs(&menu_list, &name_list, &n);
    for (int i = 0; i < n; i++)
        if (names[i] && strcmp(names[i], device) == 0) return 1;
    return 0;
}

/* stderr goes to a temporary file while PLplot draws. */
typedef struct {
    FILE *file;
    int saved_fd;
} Capture;

static void capture_start(Capture *capture)
{
    fflush(stderr);
    capture->file = tmpfile();
    capture->saved_fd = capture->file ? dup(STDERR_FILENO) : -1;
    if (capture->saved_fd >= 0) dup2(fileno(capture->file), STDERR_FILENO);
}

/* Restores stderr; what was written meanwhile, its lines joined by "; ", into text. */
static void capture_end(Capture *capture, char *text, size_t size)
{
    text[0] = '\0';
    if (capture->saved_fd < 0) {
        if (capture->file) fclose(capture->file);
        return;
    }
    fflush(stderr);
    dup2(capture->saved_fd, STDERR_FILENO);
    close(capture->saved_fd);
    rewind(capture->file);
    char line[512];
    size_t used = 0;
    while (fgets(line, sizeof line, capture->file)) {
        line[strcspn(line, "\n")] = '\0';
        /* PLplot's banners say nothing that the message after them does not */
        if (!line[0] || strstr(line, "*** PLPLOT")) continue;
        int written = snprintf(text + used, size - used, "%s%s", used ? "; " : "", line);
        if (written < 0 || (size_t)written >= size - used) break;
        used += (size_t)written;
    }
    fclose(capture->file);
}

/* The range of a panel's finite points (x > 0 too on a log axis). 0 if it has none. */
static int panel_range(const Panel *panel, double range[4])
{
    int any = 0;
    if (panel->map) {
        range[0] = panel->map->x0, range[1] = panel->map->x1;
        range[2] = panel->map->y0, range[3] = panel->map->y1;
        any = 1;
    }
    int log_x = (panel->options & PLOT_LOG_X) != 0;
    for (int s = 0; s < panel->n_series; s++) {
        const Series *series = &panel->series[s];
        for (size_t i = 0; i < series->n; i++) {
            double x = series->x[i], y = series->y[i];
            if (!isfinite(x) || !isfinite(y) || (log_x && !(x > 0))) continue;
            if (log_x) x = log10(x);
            if (!any) {
                range[0] = range[1] = x;
                range[2] = range[3] = y;
                any = 1;
            }
            range[0] = fmin(range[0], x), range[1] = fmax(range[1], x);
            range[2] = fmin(range[2], y), range[3] = fmax(range[3], y);
        }
    }
    return any;
}

/* A range of width 0 opened up around its value; a little room above and below the data. */
static void widen(double *lo, double *hi, double margin)
{
    if (*hi - *lo <= 1e-12 * fmax(fabs(*lo), fabs(*hi))) {
        double half = *lo != 0 ? 0.1 * fabs(*lo) : 1;
        *lo -= half, *hi += half;
        return;
    }
    double room = (*hi - *lo) * margin;
    *lo -= room, *hi += room;
}

/* Draws series' finite points: lines broken where a point is left out, or marks. */
static void draw_series(const Series *series, int log_x, double *x, double *y)
{
    PLINT n = 0;
    for (size_t i = 0; i <= series->n; i++) {
        int keep = i < series->n && isfinite(series->x[i]) && isfinite(series->y[i]) &&
                   (!log_x || series->x[i] > 0);
        if (keep) {
            x[n] = log_x ? log10(series->x[i]) : series->x[i];
            y[n] = series->y[i];
            n++;
            if (series->style != PLOT_LINE || i + 1 < series->n) continue;
        }
        if (n == 0) continue;
        if (series->style == PLOT_LINE)
            plline(n, x, y);
        else
            plstring(n, x, y, series->style == PLOT_CROSSES ? "×" : "○");
        n = 0;
    }
}

/* The legend's entries: the series with a label, when more than one has one. */
static int legend_entries(const Panel *panel)
{
    int n = 0;
    for (int s = 0; s < panel->n_series; s++) n += panel->series[s].label != NULL;
    return n > 1 ? n : 0;
}

/* The legend's columns: as many rows as fit the panel (about 20 pixels each). */
static int legend_columns(int n_entries, double panel_height)
{
    int rows = (int)((panel_height - 70) / 20);
    if (rows < 3) rows = 3;
    return n_entries > rows ? (n_entries + rows - 1) / rows : 1;
}

static void draw_legend(const Panel *panel, double panel_height)
{
    int n = legend_entries(panel);
    if (n == 0) return;
    PLINT opts[n], text_colors[n], line_colors[n], line_styles[n], symbol_colors[n],
        symbol_numbers[n];
    PLFLT line_widths[n], symbol_scales[n];
    const char *texts[n], *symbols[n];
    int k = 0;
    for (int s = 0; s < panel->n_series; s++) {
        const Series *series = &panel->series[s];
        if (!series->label) continue;
        PLINT color = COLOR_FIRST_SERIES + s % N_SERIES_COLORS;
        opts[k] = series->style == PLOT_LINE ? PL_LEGEND_LINE : PL_LEGEND_SYMBOL;
        text_colors[k] = COLOR_INK;
        texts[k] = series->label;
        line_colors[k] = symbol_colors[k] = color;
        line_styles[k] = 1;
        line_widths[k] = 2;
        symbol_scales[k] = 1;
        symbol_numbers[k] = 1;
        symbols[k] = series->style == PLOT_CROSSES ? "×" : "○";
        k++;
    }
    PLFLT width, height;
    int columns = legend_columns(n, panel_height), rows = (n + columns - 1) / columns;
    /* outside the box, at its right: never over the data */
    pllegend(&width, &height, PL_LEGEND_BACKGROUND | PL_LEGEND_BOUNDING_BOX | PL_LEGEND_ROW_MAJOR,
             PL_POSITION_RIGHT | PL_POSITION_OUTSIDE, 0.015, 0, 0.05, COLOR_BACKGROUND, COLOR_INK,
             1, columns > 1 ? rows : 0, columns > 1 ? columns : 0, n, opts, 0.8, 0.9, 2.0, 0,
             text_colors, texts, NULL, NULL, NULL, NULL, line_colors, line_styles, line_widths,
             symbol_colors, symbol_scales, symbol_numbers, symbols);
}

/* The characters of a label as drawn: UTF-8 sequences count once, #d and #u not at all. */
static size_t drawn_length(const char *label)
{
    size_t n = 0;
    for (const char *c = label; *c; c++) {
        if (c[0] == '#' && c[1]) {
            if (c[1] == '#') n++;
            c++;
            continue;
        }
        n += ((unsigned char)*c & 0xC0) != 0x80;
    }
    return n;
}

/* The room at the right of the panels, in pixels: for PLplot's "(x10^k)" of the x axis, or
 * for the widest legend (about 8 pixels a character at 100 dpi, and the sample line). */
static double right_room(const PlotFigure *figure, double panel_height)
{
    double room = 55;
    for (int p = 0; p < figure->n_panels; p++) {
        const Panel *panel = &figure->panels[p];
        int n = legend_entries(panel);
        if (!n) continue;
        size_t widest = 0;
        for (int s = 0; s < panel->n_series; s++)
            if (panel->series[s].label) {
                size_t length = drawn_length(panel->series[s].label);
                if (length > widest) widest = length;
            }
        double column = 75.0 + 8.0 * (double)(widest < 40 ? widest : 40);
        room = fmax(room, 20 + column * legend_columns(n, panel_height));
    }
    return room;
}

/* The digits after the point that the ticks of [lo, hi] need beyond PLplot's own, which
 * scales the labels by 10^floor(log10(|value|)); 0 to leave the choice to PLplot. */
static int label_digits(double lo, double hi)
{
    double largest = fmax(fabs(lo), fabs(hi)), spacing = (hi - lo) / 5;
    if (!(largest > 0) || !(spacing > 0) || spacing > 1e-3 * largest) return 0;
    double scaled = spacing / pow(10, floor(log10(largest)));
    int digits = (int)ceil(-log10(scaled));
    return digits < 1 ? 0 : digits > 12 ? 12 : digits;
}

/* A map's cells in colour map 1 (a light-to-dark blue ramp), its colour bar at the right. */
static void draw_map(const Map *map)
{
    double lo = INFINITY, hi = -INFINITY;
    for (int k = 0; k < map->nx * map->ny; k++)
        if (isfinite(map->z[k])) lo = fmin(lo, map->z[k]), hi = fmax(hi, map->z[k]);
    if (!(lo <= hi)) return; /* no finite cell */
    if (hi == lo) hi = lo + (lo != 0 ? 1e-9 * fabs(lo) : 1);
    PLFLT **cells = malloc((size_t)map->nx * sizeof *cells);
    PLFLT *storage = malloc((size_t)map->nx * (size_t)map->ny * sizeof *storage);
    if (!cells || !storage) {
        free(cells);
        free(storage);
        return;
    }
    /* a cell that is not finite: below the range, so plimage leaves it blank */
    for (int i = 0; i < map->nx; i++) {
        cells[i] = storage + (size_t)i * map->ny;
        for (int j = 0; j < map->ny; j++) {
            double z = map->z[i * map->ny + j];
            cells[i][j] = isfinite(z) ? z : lo - (hi - lo);
        }
    }
    PLFLT position[2] = {0, 1}, red[2] = {0.92, 0.03}, green[2] = {0.95, 0.25},
          blue[2] = {1.0, 0.55};
    plscmap1l(1, 2, position, red, green, blue, NULL);
    plimage((const PLFLT *const *)cells, map->nx, map->ny, map->x0, map->x1, map->y0, map->y1, lo,
            hi, map->x0, map->x1, map->y0, map->y1);
    free(cells);
    free(storage);
    PLFLT bar_width, bar_height;
    PLINT label_opts[1] = {PL_COLORBAR_LABEL_RIGHT};
    const char *labels[1] = {map->z_label ? map->z_label : ""};
    const char *axis_opts[1] = {"bcvtm"};
    PLFLT ticks[1] = {0};
    PLINT sub_ticks[1] = {0}, n_values[1] = {2};
    PLFLT range[2] = {lo, hi};
    const PLFLT *values[1] = {range};
    plcolorbar(&bar_width, &bar_height, PL_COLORBAR_IMAGE, PL_POSITION_RIGHT | PL_POSITION_OUTSIDE,
               0.02, 0, 0.04, 1, 0, 1, 1, 0, 0, 0, 0, 1, label_opts, labels, 1, axis_opts, ticks,
               sub_ticks, n_values, values);
}

/* The panel in its subpage of width by panel_height pixels, right pixels kept at its right. */
static void draw_panel(const Panel *panel, double width, double panel_height, double right,
                       double *x, double *y)
{
    int log_x = (panel->options & PLOT_LOG_X) != 0;
    double range[4] = {0, 1, 0, 1};
    if (panel_range(panel, range)) {
        if (panel->options & PLOT_ZERO_AXES) { /* both axes in sight, the imaginary one too */
            range[0] = fmin(range[0], 0), range[1] = fmax(range[1], 0);
            range[2] = fmin(range[2], 0), range[3] = fmax(range[3], 0);
        }
        /* marks whole, not cut by the frame; a line may run to it */
        int marks = 0;
        for (int s = 0; s < panel->n_series; s++) marks |= panel->series[s].style != PLOT_LINE;
        if (!panel->map) { /* a map fills its frame */
            widen(&range[0], &range[1], marks ? 0.05 : 0);
            widen(&range[2], &range[3], 0.05);
        }
    }
    if (panel->map) right += 110; /* the colour bar and its labels */
    /* room for the tick labels and the axis labels, and above for a title or "(x10^k)" */
    int digits = label_digits(range[2], range[3]); /* wider tick labels need more room */
    plvpor((90 + 7 * digits) / width, 1 - right / width, 55 / panel_height,
           1 - (panel->title ? 50 : 45) / panel_height);
    plwind(range[0], range[1], range[2], range[3]);
    if (panel->map) draw_map(panel->map);
    const char *x_grid = log_x ? "ghl" : "g", *x_box = log_x ? "bcnstl" : "bcnst";
    plcol0(COLOR_GRID);
    plwidth(0.5);
    plbox(x_grid, 0, 0, "g", 0, 0);
    plcol0(COLOR_INK);
    plwidth(1);
    plbox(x_box, 0, 0, "", 0, 0);
    /* PLplot's labels carry too few digits for a range narrow beside its values (an H that is
     * conserved to 1e-7): then as many as tell the ticks apart */
    if (digits > 0) plprec(1, digits);
    plbox("", 0, 0, "bcnstv", 0, 0);
    plprec(0, 0);
    if (panel->options & PLOT_ZERO_AXES) {
        /* the real and the imaginary axis, where they are in the window */
        if (range[2] <= 0 && range[3] >= 0) pljoin(range[0], 0, range[1], 0);
        if (range[0] <= 0 && range[1] >= 0) pljoin(0, range[2], 0, range[3]);
    }
    pllab(panel->x_label ? panel->x_label : "", "", panel->title ? panel->title : "");
    /* pllab's place for the y label, moved out past tick labels that are wider */
    if (panel->y_label) plmtex("l", 5.0 + 0.8 * digits, 0.5, 0.5, panel->y_label);
    plwidth(1.5);
    for (int s = 0; s < panel->n_series; s++) {
        plcol0(COLOR_FIRST_SERIES + s % N_SERIES_COLORS);
        draw_series(&panel->series[s], log_x, x, y);
    }
    plwidth(1);
    plcol0(COLOR_INK);
    draw_legend(panel, panel_height);
}

static void set_colors(void)
{
    plscmap0n(COLOR_FIRST_SERIES + N_SERIES_COLORS);
    plscol0(COLOR_BACKGROUND, 255, 255, 255);
    plscol0(COLOR_INK, 0, 0, 0);
    plscol0(COLOR_GRID, 221, 221, 221);
    for (int i = 0; i < N_SERIES_COLORS; i++)
        plscol0(COLOR_FIRST_SERIES + i, series_colors[i][0], series_colors[i][1],
                series_colors[i][2]);
}

/* Draws figure with device into path. 0, or -1 with the reason in error. */
static int draw_figure(const PlotFigure *figure, const char *device, const char *path, char *error,
                       size_t error_size)
{
    error[0] = '\0';
    if (figure->n_panels == 0) {
        snprintf(error, error_size, "nothing to plot");
        return -1;
    }
    if (!have_device(device)) {
        snprintf(error, error_size,
                 "PLplot has no '%s' device (are libplplot17 and plplot-driver-cairo installed?)",
                 device);
        return -1;
    }
    size_t most = 1;
    for (int p = 0; p < figure->n_panels; p++)
        for (int s = 0; s < figure->panels[p].n_series; s++)
            if (figure->panels[p].series[s].n > most) most = figure->panels[p].series[s].n;
    double *x = malloc(most * sizeof *x), *y = malloc(most * sizeof *y);
    if (!x || !y) {
        free(x), free(y);
        snprintf(error, error_size, "out of memory");
        return -1;
    }
    int width = figure->width > 0 ? figure->width : PLOT_DEFAULT_WIDTH;
    int height = figure->height > 0 ? figure->height
                                    : (figure->n_panels * PLOT_PANEL_HEIGHT > PLOT_MIN_HEIGHT
                                           ? figure->n_panels * PLOT_PANEL_HEIGHT
                                           : PLOT_MIN_HEIGHT);
    double panel_height = (double)height / figure->n_panels;
    double right = right_room(figure, panel_height);
    if (right > 0.5 * width) right = 0.5 * width;
    plplot_message[0] = '\0';
    Capture capture;
    capture_start(&capture);
    plsexit(on_plplot_exit);
    plsabort(on_plplot_abort);
    volatile int started = 0, failed = 0;
    if (setjmp(plplot_exit) == 0) {
        plsdev(device);
        plsfnam(path);
        plspage(DPI, DPI, width, height, 0, 0);
        plscolbg(255, 255, 255);
        set_colors();
        plssub(1, figure->n_panels);
        plinit();
        started = 1;
        for (int p = 0; p < figure->n_panels; p++) {
            pladv(p + 1);
            draw_panel(&figure->panels[p], width, panel_height, right, x, y);
        }
        started = 0;
        plend();
    } else {
        failed = 1;
        /* once more for plend, which may end in plexit again */
        if (started && setjmp(plplot_exit) == 0) {
            started = 0;
            plend();
        }
    }
    plsexit(NULL);
    plsabort(NULL);
    char printed[512];
    capture_end(&capture, printed, sizeof printed);
    free(x);
    free(y);
    if (plplot_message[0]) failed = 1;
    const char *reason = plplot_message[0] ? plplot_message : printed;
    if (failed)
        snprintf(error, error_size, "PLplot: %s", reason[0] ? reason : "drawing failed");
    else if (printed[0])
        snprintf(error, error_size, "PLplot: %s", printed);
    return failed ? -1 : 0;
}

extern const PlotPlugin bg_plot_plugin;

const PlotPlugin bg_plot_plugin = {
    .version = BG_VERSION,
    .draw = draw_figure,
};
