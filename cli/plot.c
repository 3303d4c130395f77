/* The figures of the bond command (plot.h says what they are for): panels and series in
 * memory, labels from names, and the files they are drawn into. The drawing itself is PLplot's,
 * in the plot plugin (plot_plugin.h, cli/plot_draw.c), loaded when a figure is first written. */
#include <dlfcn.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "../render/render.h"
#include "bond.h"
#include "config.h" /* BG_PLUGIN_DIR, written by the Makefile */
#include "plot_plugin.h"

/* ---- The figure ---------------------------------------------------------------------------- */

static char *copy_text(const char *text)
{
    if (!text) return NULL;
    size_t length = strlen(text) + 1;
    char *copy = malloc(length);
    if (copy) memcpy(copy, text, length);
    return copy;
}

PlotFigure *plot_figure_new(void)
{
    return calloc(1, sizeof(PlotFigure));
}

void plot_figure_free(PlotFigure *figure)
{
    if (!figure) return;
    for (int p = 0; p < figure->n_panels; p++) {
        Panel *panel = &figure->panels[p];
        for (int s = 0; s < panel->n_series; s++) {
            free(panel->series[s].label);
            free(panel->series[s].x);
            free(panel->series[s].y);
        }
        free(panel->series);
        if (panel->map) {
            free(panel->map->z);
            free(panel->map->z_label);
            free(panel->map);
        }
        free(panel->title);
        free(panel->x_label);
        free(panel->y_label);
    }
    free(figure->panels);
    free(figure);
}

int plot_add_panel(PlotFigure *figure, const char *title, const char *x_label, const char *y_label,
                   unsigned options)
{
    Panel *panels = realloc(figure->panels, (size_t)(figure->n_panels + 1) * sizeof *panels);
    if (!panels) return -1;
    figure->panels = panels;
    Panel *panel = &panels[figure->n_panels];
    memset(panel, 0, sizeof *panel);
    panel->title = copy_text(title);
    panel->x_label = copy_text(x_label);
    panel->y_label = copy_text(y_label);
    panel->options = options;
    figure->n_panels++;
    if ((title && !panel->title) || (x_label && !panel->x_label) || (y_label && !panel->y_label))
        return -1; /* the panel is there, to be freed with the figure */
    return figure->n_panels - 1;
}

int plot_add_series(PlotFigure *figure, int panel_index, const char *label, const double *x,
                    const double *y, size_t n, PlotStyle style)
{
    if (panel_index < 0 || panel_index >= figure->n_panels) return -1;
    Panel *panel = &figure->panels[panel_index];
    Series *series = realloc(panel->series, (size_t)(panel->n_series + 1) * sizeof *series);
    if (!series) return -1;
    panel->series = series;
    Series *added = &series[panel->n_series++];
    memset(added, 0, sizeof *added);
    added->style = style;
    added->label = copy_text(label);
    added->x = malloc((n ? n : 1) * sizeof *x);
    added->y = malloc((n ? n : 1) * sizeof *y);
    if ((label && !added->label) || !added->x || !added->y) return -1;
    if (n) {
        memcpy(added->x, x, n * sizeof *x);
        memcpy(added->y, y, n * sizeof *y);
    }
    added->n = n;
    return 0;
}

int plot_set_map(PlotFigure *figure, int panel_index, const double *x, int nx, const double *y, int ny,
                 const double *z, const char *z_label)
{
    if (panel_index < 0 || panel_index >= figure->n_panels || nx < 1 || ny < 1) return -1;
    Panel *panel = &figure->panels[panel_index];
    Map *map = calloc(1, sizeof *map);
    if (!map) return -1;
    map->z = malloc((size_t)nx * (size_t)ny * sizeof *z);
    map->z_label = copy_text(z_label);
    if (!map->z || (z_label && !map->z_label)) {
        free(map->z);
        free(map->z_label);
        free(map);
        return -1;
    }
    memcpy(map->z, z, (size_t)nx * (size_t)ny * sizeof *z);
    map->nx = nx, map->ny = ny;
    /* each cell centred on its point: half a spacing beyond the first and the last */
    double hx = nx > 1 ? (x[nx - 1] - x[0]) / (2.0 * (nx - 1)) : 0.5;
    double hy = ny > 1 ? (y[ny - 1] - y[0]) / (2.0 * (ny - 1)) : 0.5;
    map->x0 = x[0] - hx, map->x1 = x[nx - 1] + hx;
    map->y0 = y[0] - hy, map->y1 = y[ny - 1] + hy;
    if (panel->map) {
        free(panel->map->z);
        free(panel->map->z_label);
        free(panel->map);
    }
    panel->map = map;
    return 0;
}

void plot_set_size(PlotFigure *figure, int width, int height)
{
    figure->width = width;
    figure->height = height;
}

int plot_format_of_path(const char *path)
{
    static const struct {
        const char *extension;
        PlotFormat format;
    } formats[] = {{".svg", PLOT_SVG}, {".png", PLOT_PNG}, {".pdf", PLOT_PDF}};
    const char *dot = path ? strrchr(path, '.') : NULL;
    if (!dot || strchr(dot, '/')) return -1;
    for (size_t i = 0; i < sizeof formats / sizeof formats[0]; i++) {
        const char *a = dot, *b = formats[i].extension;
        while (*a && *b && (*a | 0x20) == *b) a++, b++; /* ASCII case folding: .SVG is .svg */
        if (!*a && !*b) return (int)formats[i].format;
    }
    return -1;
}

/* ---- Labels -------------------------------------------------------------------------------- */

/* text with PLplot's escape character doubled ("#" is "##"); the subscript marks of
 * bg_render_name become #d ... #u. */
static void append_escaped(char **out, size_t *length, size_t *capacity, const char *text,
                           int *failed)
{
    for (const char *c = text; *c && !*failed; c++) {
        const char *piece = *c == '#'                      ? "##"
                            : *c == BG_RENDER_SUB_START[0] ? "#d"
                            : *c == BG_RENDER_SUB_END[0]   ? "#u"
                                                           : NULL;
        size_t piece_length = piece ? 2 : 1;
        if (*length + piece_length + 1 > *capacity) {
            size_t grown = *capacity * 2 + piece_length + 16;
            char *bigger = realloc(*out, grown);
            if (!bigger) {
                *failed = 1;
                return;
            }
            *out = bigger;
            *capacity = grown;
        }
        memcpy(*out + *length, piece ? piece : c, piece_length);
        *length += piece_length;
        (*out)[*length] = '\0';
    }
}

char *plot_name_label(const char *name, const char *unit)
{
    char *drawn = bg_render_name_text(name, 1);
    if (!drawn) return NULL;
    size_t length = 0, capacity = strlen(drawn) + (unit ? strlen(unit) : 0) + 8;
    char *label = malloc(capacity);
    int failed = !label;
    if (label) label[0] = '\0';
    append_escaped(&label, &length, &capacity, drawn, &failed);
    if (unit && *unit) {
        append_escaped(&label, &length, &capacity, " [", &failed);
        append_escaped(&label, &length, &capacity, unit, &failed);
        append_escaped(&label, &length, &capacity, "]", &failed);
    }
    bg_free(drawn);
    if (!failed) return label;
    free(label);
    return NULL;
}

/* ---- Tables -------------------------------------------------------------------------------- */

static const char *unit_of(const PlotTable *table, int column)
{
    const char *unit = table->units ? table->units[column] : NULL;
    return unit && *unit ? unit : NULL;
}

/* The y axis of a panel of n columns (plot_table_figure says what); caller frees. */
static char *group_label(const PlotTable *table, const int *columns, int n)
{
    const char *shared = n > 0 ? unit_of(table, columns[0]) : NULL;
    for (int k = 1; k < n && shared; k++) {
        const char *unit = unit_of(table, columns[k]);
        if (!unit || strcmp(unit, shared) != 0) shared = NULL;
    }
    size_t length = 0, capacity = 64;
    char *label = malloc(capacity);
    int failed = !label;
    if (label) label[0] = '\0';
    for (int k = 0; k < n && n <= 4 && !failed; k++) {
        char *name = plot_name_label(table->names[columns[k]], NULL);
        if (!name) {
            failed = 1;
            break;
        }
        /* already escaped: appended as it is */
        size_t need = length + strlen(name) + 3;
        if (need > capacity) {
            char *bigger = realloc(label, need * 2);
            if (!bigger) {
                free(name);
                failed = 1;
                break;
            }
            label = bigger, capacity = need * 2;
        }
        length += (size_t)snprintf(label + length, capacity - length, "%s%s", k ? ", " : "", name);
        free(name);
    }
    if (shared && !failed) {
        append_escaped(&label, &length, &capacity, length ? " [" : "[", &failed);
        append_escaped(&label, &length, &capacity, shared, &failed);
        append_escaped(&label, &length, &capacity, "]", &failed);
    }
    if (!failed) return label;
    free(label);
    return NULL;
}

PlotFigure *plot_table_figure(const PlotTable *table, int x_column, int *const *panels,
                              const int *panel_sizes, int n_panels)
{
    PlotFigure *figure = plot_figure_new();
    size_t n_rows = table->n_rows, stride = (size_t)table->n_columns;
    double *x = malloc((n_rows ? n_rows : 1) * sizeof *x);
    double *y = malloc((n_rows ? n_rows : 1) * sizeof *y);
    char *x_label = plot_name_label(table->names[x_column], unit_of(table, x_column));
    int failed = !figure || !x || !y || !x_label;
    for (size_t r = 0; r < n_rows && !failed; r++) x[r] = table->rows[r * stride + x_column];
    for (int p = 0; p < n_panels && !failed; p++) {
        char *y_label = group_label(table, panels[p], panel_sizes[p]);
        int panel = y_label ? plot_add_panel(figure, NULL, x_label, y_label, 0) : -1;
        free(y_label);
        failed = panel < 0;
        for (int k = 0; k < panel_sizes[p] && !failed; k++) {
            int column = panels[p][k];
            for (size_t r = 0; r < n_rows; r++) y[r] = table->rows[r * stride + column];
            char *name = plot_name_label(table->names[column], NULL);
            failed = !name || plot_add_series(figure, panel, name, x, y, n_rows, PLOT_LINE) < 0;
            free(name);
        }
    }
    free(x);
    free(y);
    free(x_label);
    if (!failed) return figure;
    plot_figure_free(figure);
    return NULL;
}

/* ---- The plugin --------------------------------------------------------------------------- */

/* The plugin beside this program (the build tree), else in the installed BG_PLUGIN_DIR; loaded
 * once. NULL with the reason in error. */
static const PlotPlugin *load_plugin(char *error, size_t error_size)
{
    static const PlotPlugin *loaded;
    if (loaded) return loaded;
    char path[4096 + sizeof PLOT_PLUGIN_FILE];
    void *handle = NULL;
    char reason[1024] = "";
    ssize_t length = readlink("/proc/self/exe", path, 4096);
    char *slash = length > 0 && length < 4096 ? (path[length] = '\0', strrchr(path, '/')) : NULL;
    if (slash) {
        strcpy(slash + 1, PLOT_PLUGIN_FILE);
        if (access(path, F_OK) == 0 && !(handle = dlopen(path, RTLD_NOW | RTLD_LOCAL)))
            snprintf(reason, sizeof reason, "%s", dlerror());
    }
    if (!handle) {
        handle = dlopen(BG_PLUGIN_DIR "/" PLOT_PLUGIN_FILE, RTLD_NOW | RTLD_LOCAL);
        if (!handle && !reason[0]) snprintf(reason, sizeof reason, "%s", dlerror());
    }
    if (!handle) {
        snprintf(error, error_size, "cannot load the plotter: %s", reason);
        return NULL;
    }
    const PlotPlugin *plugin = dlsym(handle, PLOT_PLUGIN_SYMBOL);
    if (!plugin || !plugin->version || strcmp(plugin->version, BG_VERSION) != 0) {
        snprintf(error, error_size, "cannot load the plotter: %s is not the plugin of libbond %s",
                 PLOT_PLUGIN_FILE, BG_VERSION);
        return NULL;
    }
    /* never closed: PLplot keeps its drivers loaded for the process */
    loaded = plugin;
    return plugin;
}

static int draw(const PlotFigure *figure, const char *device, const char *path, char *error,
                size_t error_size)
{
    error[0] = '\0';
    const PlotPlugin *plugin = load_plugin(error, error_size);
    return plugin ? plugin->draw(figure, device, path, error, error_size) : -1;
}

static const char *device_of(PlotFormat format)
{
    return format == PLOT_SVG ? "svg" : format == PLOT_PNG ? "pngcairo" : "pdfcairo";
}

int plot_write_file(const PlotFigure *figure, const char *path, PlotFormat format, char *error,
                    size_t error_size)
{
    /* a temporary name in the same directory, renamed over path once the figure is whole */
    size_t length = strlen(path);
    char *temporary = malloc(length + 16);
    if (!temporary) {
        snprintf(error, error_size, "out of memory");
        return -1;
    }
    const char *slash = strrchr(path, '/');
    size_t dir_length = slash ? (size_t)(slash - path) + 1 : 0;
    snprintf(temporary, length + 16, "%.*s.plot-XXXXXX", (int)dir_length, path);
    int fd = mkstemp(temporary);
    if (fd < 0) {
        snprintf(error, error_size, "cannot write %s: %s", path, strerror(errno));
        free(temporary);
        return -1;
    }
    /* mkstemp's file is the owner's alone: the picture gets the mode a new file would */
    mode_t mask = umask(0);
    umask(mask);
    int result = fchmod(fd, 0666 & ~mask) == 0 ? 0 : -1;
    if (result < 0) snprintf(error, error_size, "cannot write %s: %s", path, strerror(errno));
    close(fd);
    if (result == 0) result = draw(figure, device_of(format), temporary, error, error_size);
    if (result == 0 && rename(temporary, path) != 0) {
        snprintf(error, error_size, "cannot write %s: %s", path, strerror(errno));
        result = -1;
    }
    if (result != 0) unlink(temporary);
    free(temporary);
    return result;
}

char *plot_svg_string(const PlotFigure *figure, size_t *length, char *error, size_t error_size)
{
    const char *tmp = getenv("TMPDIR");
    char dir_template[4096];
    snprintf(dir_template, sizeof dir_template, "%s/bond-plot-XXXXXX",
             tmp && *tmp && strlen(tmp) < 4000 ? tmp : "/tmp");
    char *made = mkdtemp(dir_template);
    if (!made) {
        snprintf(error, error_size, "cannot make a temporary directory: %s", strerror(errno));
        return NULL;
    }
    char file[4096 + 16];
    snprintf(file, sizeof file, "%s/plot.svg", made);
    char *text = NULL;
    if (draw(figure, "svg", file, error, error_size) == 0) {
        FILE *in = fopen(file, "rb");
        size_t used = 0, capacity = 1 << 16;
        text = in ? malloc(capacity) : NULL;
        while (text) {
            used += fread(text + used, 1, capacity - used - 1, in);
            if (used < capacity - 1) break;
            char *grown = realloc(text, capacity * 2);
            if (!grown) {
                free(text);
                text = NULL;
                break;
            }
            text = grown;
            capacity *= 2;
        }
        if (in && ferror(in)) {
            free(text);
            text = NULL;
        }
        if (in) fclose(in);
        if (text) {
            text[used] = '\0';
            if (length) *length = used;
        } else {
            snprintf(error, error_size, "cannot read the SVG back from %s", file);
        }
    }
    unlink(file);
    rmdir(made);
    return text;
}
