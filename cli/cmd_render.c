/* bond render FILE: draws the graph through Graphviz, which the render plugin brings in
 * (render/plugin.h) so that no other command loads it. */
#include <dlfcn.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

#include "cli.h"
#include "config.h" /* BG_PLUGIN_DIR, written by the Makefile */

const char cmd_render_usage[] =
    "Usage: bond render FILE [-o OUT] [-T svg|png|pdf|dot] [--no-causality] [--dpi DPI]\n"
    "                        [--no-greek]\n"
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
    "                       default: from the extension of FILE (.svg .png .pdf .dot .gv;\n"
    "                       another extension is refused without -T),\n"
    "                       else svg\n"
    "      --no-causality   draw the bonds without causal strokes (no causality is run)\n"
    "      --dpi DPI        resolution of PNG output (> 0; default 96)\n"
    "      --no-greek       names as written (alpha1, not α1); a _suffix stays a subscript\n"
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

/* The extension of a file name (".svg"), or NULL when its last part has none. */
static const char *output_extension(const char *name)
{
    const char *extension = strrchr(name, '.');
    return extension && !strchr(extension, '/') && extension[1] ? extension : NULL;
}

/* The plugin beside this program (the build tree), NULL if it is not there or does not load
 * (dlerror's reason in error). */
static void *open_plugin_beside_program(char *error, size_t error_size)
{
    char path[4096 + sizeof BG_RENDER_PLUGIN_FILE];
    ssize_t length = readlink("/proc/self/exe", path, 4096);
    if (length <= 0 || length >= 4096) return NULL;
    path[length] = '\0';
    char *slash = strrchr(path, '/');
    if (!slash) return NULL;
    strcpy(slash + 1, BG_RENDER_PLUGIN_FILE);
    if (access(path, F_OK) != 0) return NULL;
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) snprintf(error, error_size, "%s", dlerror());
    return handle;
}

/* The render stage lives in a plugin (render/plugin.h), so that the other commands do not
 * load Graphviz: next to this program, else in the installed BG_PLUGIN_DIR. NULL after a
 * message when neither loads. Never closed: Graphviz keeps its own plugins loaded for the process. */
const BgRenderPlugin *cli_load_render_plugin(void)
{
    char error[1024] = "";
    void *handle = open_plugin_beside_program(error, sizeof error);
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

typedef struct {
    const char *path;
    const char *output; /* NULL: standard output */
    int format;         /* a BgRenderFormat, or -1: from the output's extension, else SVG */
    int no_causality, no_greek;
    double dpi; /* 0: the plugin's default */
    int help;   /* -h: print the help, do nothing else */
} RenderArgs;

enum { KEY_NO_CAUSALITY = 2000, KEY_DPI, KEY_NO_GREEK };

/* Returns 0, or -1 after a usage error. */
static int parse_render(int argc, char **argv, RenderArgs *args)
{
    static const CliOption options[] = {
        {'o', 'o', "output", 1}, {'T', 'T', "format", 1}, {KEY_NO_CAUSALITY, 0, "no-causality", 0},
        {KEY_DPI, 0, "dpi", 1},  {KEY_NO_GREEK, 0, "no-greek", 0},
        {'h', 'h', "help", 0},   {0, 0, NULL, 0},
    };
    const char *command = argv[0];
    CliParser parser = {command, argc, argv, 1, 0};
    const char *value;
    int key;
    memset(args, 0, sizeof *args);
    args->format = -1;
    while ((key = cli_next_option(&parser, options, &value)) != CLI_OPT_END) {
        switch (key) {
        case -1: return -1;
        case 'h': args->help = 1; return 0;
        case CLI_OPT_OPERAND:
            if (args->path) return cli_usage_error(command, "unexpected argument '%s'", value);
            args->path = value;
            break;
        case 'o': args->output = value; break;
        case 'T':
            args->format = render_format_named(value);
            if (args->format < 0)
                return cli_usage_error(command, "-T: '%s' is not svg, png, pdf or dot", value);
            break;
        case KEY_NO_CAUSALITY: args->no_causality = 1; break;
        case KEY_NO_GREEK: args->no_greek = 1; break;
        case KEY_DPI:
            /* beyond print resolution a drawing is gigabytes, not sharper */
            if (cli_parse_bounded(command, "--dpi", value, 1, 2400, &args->dpi) < 0) return -1;
            break;
        }
    }
    if (!args->path) return cli_usage_error(command, "missing FILE");
    if (args->output && !*args->output) return cli_usage_error(command, "-o: empty file name");
    /* a name that promises a format we do not write would get another one inside: refused
     * unless -T says what it gets */
    const char *extension = args->output ? output_extension(args->output) : NULL;
    if (args->format < 0 && extension && render_format_named(extension + 1) < 0)
        return cli_usage_error(command,
                               "-o '%s': '%s' is not .svg, .png, .pdf, .dot or .gv (or give -T)",
                               args->output, extension);
    if (cli_same_file(args->output, args->path))
        return cli_usage_error(command, "-o '%s' is the model itself: it would be overwritten",
                               args->output);
    return 0;
}

/* The plugin's defaults with what the command line changes. */
static void render_options(const BgRenderPlugin *plugin, const RenderArgs *args,
                           BgRenderOptions *options)
{
    int format = args->format;
    const char *extension = args->output ? output_extension(args->output) : NULL;
    if (format < 0 && extension) format = render_format_named(extension + 1);
    plugin->options_init(options);
    options->format = format < 0 ? BG_RENDER_SVG : (BgRenderFormat)format;
    if (args->no_causality) options->show_causality = 0;
    if (args->no_greek) options->no_greek = 1;
    if (args->dpi > 0) options->dpi = args->dpi;
}

/* Draws graph into the file output, or on stdout when output is NULL. Returns 0, or -1 with
 * the reasons in diags or printed. */
static int write_drawing(const BgRenderPlugin *plugin, BgGraph *graph,
                         const BgRenderOptions *options, const char *output, BgDiags *diags)
{
    if (output) return plugin->render_file(graph, options, output, diags) == BG_OK ? 0 : -1;
    char *data;
    size_t length;
    if (plugin->render_memory(graph, options, &data, &length, diags) != BG_OK) return -1;
    int written = fwrite(data, 1, length, stdout) == length;
    bg_free(data);
    int flushed = cli_finish_stdout(CLI_EXIT_OK) == CLI_EXIT_OK; /* says why when it is not */
    return written && flushed ? 0 : -1;
}

int cmd_render(int argc, char **argv)
{
    RenderArgs args;
    if (parse_render(argc, argv, &args) < 0) return CLI_EXIT_USAGE;
    if (args.help) return cli_print_usage(cmd_render_usage);
    const BgRenderPlugin *plugin = cli_load_render_plugin();
    if (!plugin) return CLI_EXIT_INPUT;
    BgRenderOptions options;
    render_options(plugin, &args, &options);

    BgDiags *diags = bg_diags_new();
    if (!diags) {
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }
    BgGraph *graph = cli_load_graph(args.path, diags);
    int drawn = graph && write_drawing(plugin, graph, &options, args.output, diags) == 0;
    plugin->shutdown(); /* Graphviz's context and what it loaded: nothing left to a leak check */
    if (drawn)
        cli_print_diags(diags);
    else
        cli_print_failure(diags, cli_display_name(args.path), "render");
    if (cli_free_at_exit()) {
        bg_graph_free(graph);
        bg_diags_free(diags);
    }
    return drawn ? CLI_EXIT_OK : CLI_EXIT_INPUT;
}
