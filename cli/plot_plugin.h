/* What cli/plot.c (the figures, in the bond program) and cli/plot_draw.c (PLplot, in the plot
 * plugin build/libbond-plot.so) share: the figure's layout in memory and the plugin's one
 * entry. The plugin is loaded with dlopen by the commands that draw, so that the others do not
 * load PLplot and its dozen libraries (they doubled the start of every command). Not
 * installed. */
#ifndef BG_CLI_PLOT_PLUGIN_H
#define BG_CLI_PLOT_PLUGIN_H

#include <stddef.h>

#include "plot.h"

typedef struct {
    char *label;
    double *x, *y;
    size_t n;
    PlotStyle style;
} Series;

/* A map: z over a grid of nx x ny cells, cell (i, j) at x_i, y_j (z[i * ny + j]); the cells
 * span [x0, x1] x [y0, y1], each centred on its point. Non-finite cells are left blank. */
typedef struct {
    double *z;
    int nx, ny;
    double x0, x1, y0, y1;
    char *z_label;
} Map;

typedef struct {
    char *title, *x_label, *y_label;
    unsigned options;
    Series *series;
    int n_series;
    Map *map; /* drawn below the series; NULL: none */
} Panel;

struct PlotFigure {
    Panel *panels;
    int n_panels;
    int width, height; /* 0: the default */
};

/* The default picture: 800 wide, 300 per panel, at least 400 high. */
enum { PLOT_DEFAULT_WIDTH = 800, PLOT_PANEL_HEIGHT = 300, PLOT_MIN_HEIGHT = 400 };

/* The plugin's one exported object, found with dlsym(PLOT_PLUGIN_SYMBOL). */
typedef struct {
    const char *version; /* BG_VERSION of the plugin: the program refuses any other */
    /* Draws figure with the PLplot device ("svg", "pngcairo", "pdfcairo") into path. 0, or
     * -1 with the reason in error; on success error holds what PLplot warned about, or "". */
    int (*draw)(const PlotFigure *figure, const char *device, const char *path, char *error,
                size_t error_size);
} PlotPlugin;

#define PLOT_PLUGIN_SYMBOL "bg_plot_plugin"
#define PLOT_PLUGIN_FILE   "libbond-plot.so"

#endif
