/* The entry of build/libbond-render.so (see plugin.h): the render stage's public functions in
 * one table. Compiled into the plugin only, not into libbond. */
#include "plugin.h"

extern const BgRenderPlugin bg_render_plugin;

const BgRenderPlugin bg_render_plugin = {
    .version = BG_VERSION,
    .options_init = bg_render_options_init,
    .render_memory = bg_graph_render_memory,
    .render_file = bg_graph_render_file,
    .shutdown = bg_render_shutdown,
};
