/* What bond export-c and bond export-fmu share: their arguments (FILE, -o, --name, --input,
 * and export-c's --with-solver) and the run from the file to export-c's text, after which
 * each command writes what it writes. */
#include <stdlib.h>

#include "cli.h"

enum { KEY_NAME = 1000, KEY_INPUT, KEY_WITH_SOLVER };

int cli_parse_export_args(const char *command, int argc, char **argv, int with_solver,
                          CliExportArgs *args)
{
    static const CliOption options[] = {{'o', 'o', "output", 1},
                                        {KEY_NAME, 0, "name", 1},
                                        {KEY_INPUT, 0, "input", 1},
                                        {KEY_WITH_SOLVER, 0, "with-solver", 0},
                                        {'h', 'h', "help", 0},
                                        {0, 0, NULL, 0}};
    bg_export_options_init(&args->options);
    args->path = args->output = NULL;
    args->help = 0;
    /* every argument could be an --input */
    args->inputs = calloc((size_t)argc + 1, sizeof *args->inputs);
    if (!args->inputs) {
        cli_message("out of memory");
        return -1;
    }
    args->options.inputs = args->inputs;
    CliParser parser = {command, argc, argv, 1, 0};
    const char *value;
    for (int key; (key = cli_next_option(&parser, options, &value)) != CLI_OPT_END;) {
        switch (key) {
        case -1: return -1;
        case CLI_OPT_OPERAND:
            if (args->path) return cli_usage_error(command, "one FILE only");
            args->path = value;
            break;
        case 'o': args->output = value; break;
        case KEY_NAME: args->options.name = value; break;
        case KEY_INPUT: args->inputs[args->options.n_inputs++] = value; break;
        case KEY_WITH_SOLVER:
            if (!with_solver) return cli_usage_error(command, "unknown option '--with-solver'");
            args->options.with_solver = 1;
            break;
        case 'h': args->help = 1; return 0;
        }
    }
    if (!args->path) return cli_usage_error(command, "no FILE given");
    return 0;
}

void cli_export_args_free(CliExportArgs *args)
{
    free(args->inputs);
    args->inputs = NULL;
}

int cli_run_export(const CliExportArgs *args,
                   int (*write)(void *user, const BgExport *exported, BgGraph *graph,
                                BgDiags *diags),
                   void *user)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = diags ? cli_load_graph(args->path, diags) : NULL;
    BgExport exported = {0};
    int status = CLI_EXIT_INPUT;
    int exported_ok = graph && bg_graph_export_c(graph, &args->options, &exported, diags) == BG_OK;
    if (exported_ok && write(user, &exported, graph, diags) == 0) status = CLI_EXIT_OK;
    if (!diags) cli_message("out of memory");
    else if (exported_ok) cli_print_diags(diags);
    else cli_print_failure(diags, cli_display_name(args->path), "export");
    if (status == CLI_EXIT_OK && bg_diags_errors(diags) > 0) status = CLI_EXIT_INPUT;
    bg_export_clear(&exported);
    bg_graph_free(graph);
    bg_diags_free(diags);
    return cli_finish_stdout(status);
}
