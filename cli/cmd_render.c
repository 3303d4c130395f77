/* bond render FILE: draws the graph through Graphviz, which the render plugin brings in
 * (render/plugin.h) so that no other command loads it. */
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "../render/plugin.h"
#include "cli.h"
#include "config.h" /* BG_PLUGIN_DIR, written by the Makefile */

const char cmd_render_usage[] =
    "Usage: bond render FILE [-o OUT] [-T svg|png|pdf|dot] [--no-causality] [--dpi DPI]\n"
    "\n"
    "Draws FILE through Graphviz (in-process) the way bond-graph papers do: elements as their\n"
    "text (\"I :: ½α1²\", \"MTF : −sin(φ)/β\", \"0\", or the element's label), bonds as half\n"
    "arrows at the end that receives power with the causal stroke of the automatic causality,\n"
    "modulations as dashed arrows, the instances of a composed graph as clusters. A graph that\n"
    "is not causal is drawn without strokes and its conflicts in red; its causality problems\n"
    "are printed as warnings.\n"
    "\n"
    "Options:\n"
    "  -o, --output FILE    write to FILE instead of standard output\n"
    "  -T, --format F       svg, png, pdf or dot (the graph given to Graphviz, before layout);\n"
    "                       default: from the extension of FILE (.svg .png .pdf .dot .gv),\n"
    "                       else svg\n"
    "      --no-causality   draw the bonds without causal strokes (no causality is run)\n"
    "      --dpi DPI        resolution of PNG output (> 0; default 96)\n"
    "  -h, --help           show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input or an output that cannot be written, 2 bad usage.\n";

/* The format named by -T, or by the extension of the output file; -1 if none. */
static int render_format_named(const char *name)
{
    static const struct {
        const char *name;
        BgRenderFormat format;
    } names[] = {{"svg", BG_RENDER_SVG},
                 {"png", BG_RENDER_PNG},
                 {"pdf", BG_RENDER_PDF},
                 {"dot", BG_RENDER_DOT},
                 {"gv", BG_RENDER_DOT}};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (strcmp(names[i].name, name) == 0) return (int)names[i].format;
    return -1;
}

/* The render stage lives in a plugin (render/plugin.h), so that the other commands do not
 * load Graphviz: next to this program (the build tree), else in the installed
 * BG_PLUGIN_DIR. NULL after a message when neither loads. Never closed: Graphviz keeps a
 * context for the process. */
static const BgRenderPlugin *load_render_plugin(void)
{
    char path[4096 + sizeof BG_RENDER_PLUGIN_FILE];
    void *handle = NULL;
    char error[1024] = "";
    ssize_t length = readlink("/proc/self/exe", path, 4096);
    if (length > 0 && length < 4096) {
        path[length] = '\0';
        char *slash = strrchr(path, '/');
        if (slash) {
            strcpy(slash + 1, BG_RENDER_PLUGIN_FILE);
            if (access(path, F_OK) == 0) {
                handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
                if (!handle) snprintf(error, sizeof error, "%s", dlerror());
            }
        }
    }
    if (!handle) {
        handle = dlopen(BG_PLUGIN_DIR "/" BG_RENDER_PLUGIN_FILE, RTLD_NOW | RTLD_LOCAL);
        if (!handle && !*error) snprintf(error, sizeof error, "%s", dlerror());
    }
    if (!handle) {
        cli_message("cannot load the renderer: %s", error);
        return NULL;
    }
    const BgRenderPlugin *plugin = dlsym(handle, BG_RENDER_PLUGIN_SYMBOL);
    if (!plugin || !plugin->version || strcmp(plugin->version, BG_VERSION) != 0) {
        cli_message("cannot load the renderer: %s is not the plugin of libbond %s",
                    BG_RENDER_PLUGIN_FILE, BG_VERSION);
        return NULL;
    }
    return plugin;
}

enum { KEY_NO_CAUSALITY = 2000, KEY_DPI };

int cmd_render(int argc, char **argv)
{
    static const CliOption specs[] = {
        {'o', 'o', "output", 1}, {'T', 'T', "format", 1}, {KEY_NO_CAUSALITY, 0, "no-causality", 0},
        {KEY_DPI, 0, "dpi", 1},  {'h', 'h', "help", 0},   {0, 0, NULL, 0},
    };
    const char *command = argv[0];
    CliParser parser = {command, argc, argv, 1, 0};
    const char *value, *path = NULL, *output = NULL;
    int key, format = -1, status = 0, no_causality = 0;
    double dpi = 0;
    while (status == 0 && (key = cli_next_option(&parser, specs, &value)) != CLI_OPT_END) {
        switch (key) {
        case CLI_OPT_BAD: return CLI_EXIT_USAGE;
        case 'h': fputs(cmd_render_usage, stdout); return cli_finish_stdout(CLI_EXIT_OK);
        case CLI_OPT_OPERAND:
            if (path) return cli_usage_error(command, "unexpected argument '%s'", value);
            path = value;
            break;
        case 'o': output = value; break;
        case 'T':
            format = render_format_named(value);
            if (format < 0)
                return cli_usage_error(command, "-T: '%s' is not svg, png, pdf or dot", value);
            break;
        case KEY_NO_CAUSALITY: no_causality = 1; break;
        case KEY_DPI: status = cli_parse_positive(command, "--dpi", value, &dpi); break;
        }
    }
    if (status) return status;
    if (!path) return cli_usage_error(command, "missing FILE");
    if (output && !*output) return cli_usage_error(command, "-o: empty file name");
    if (format < 0 && output) {
        const char *extension = strrchr(output, '.');
        if (extension && !strchr(extension, '/')) format = render_format_named(extension + 1);
    }

    const BgRenderPlugin *plugin = load_render_plugin();
    if (!plugin) return CLI_EXIT_INPUT;
    BgRenderOptions options;
    plugin->options_init(&options);
    options.format = format < 0 ? BG_RENDER_SVG : (BgRenderFormat)format;
    if (no_causality) options.show_causality = 0;
    if (dpi > 0) options.dpi = dpi;

    BgDiags *diags = bg_diags_new();
    if (!diags) {
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }
    status = CLI_EXIT_INPUT;
    BgGraph *graph = cli_load_graph(path, diags);
    if (graph && output) {
        if (plugin->render_file(graph, &options, output, diags) == BG_OK) status = CLI_EXIT_OK;
    } else if (graph) {
        char *data;
        size_t length;
        if (plugin->render_memory(graph, &options, &data, &length, diags) == BG_OK) {
            if (fwrite(data, 1, length, stdout) == length) status = CLI_EXIT_OK;
            bg_free(data);
            status = cli_finish_stdout(status);
        }
    }
    if (status == CLI_EXIT_OK)
        cli_print_diags(diags);
    else
        cli_print_failure(diags, cli_display_name(path), "render");
    if (cli_free_at_exit()) {
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    return status;
}
