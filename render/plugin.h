/* The render stage as a plugin: build/libbond-render.so holds render.c and labels.c and links
 * Graphviz, so that the `bond` program loads Graphviz (and its dozen libraries) only for
 * `bond render`, with dlopen. The plugin's libbond symbols resolve to the program's own copy
 * (the program exports bg_* and ex_*). Library users do not need this: libbond.a and
 * libbond.so contain the render stage and export bg_graph_render_* directly. Not installed. */
#ifndef BG_RENDER_PLUGIN_H
#define BG_RENDER_PLUGIN_H

#include "../libbond/bond.h"

/* The plugin's one exported object, found with dlsym(BG_RENDER_PLUGIN_SYMBOL). */
typedef struct {
    const char *version; /* BG_VERSION of the plugin: the program refuses any other */
    void (*options_init)(BgRenderOptions *options);
    BgStatus (*render_memory)(BgGraph *graph, const BgRenderOptions *options, char **data,
                              size_t *length, BgDiags *diags);
    BgStatus (*render_file)(BgGraph *graph, const BgRenderOptions *options, const char *path,
                            BgDiags *diags);
    void (*shutdown)(void); /* bg_render_shutdown */
} BgRenderPlugin;

#define BG_RENDER_PLUGIN_SYMBOL "bg_render_plugin"
#define BG_RENDER_PLUGIN_FILE   "libbond-render.so"

#endif
