/* FILE, the operand of check, equations, simulate and render: loading it (or standard input)
 * and parsing the arguments of the commands that take it and flags only. */
#include <stdio.h>
#include <string.h>

#include "cli.h"

BgGraph *cli_load_graph(const char *path, BgDiags *diags)
{
    if (strcmp(path, "-") == 0) return bg_graph_load_stream(stdin, "<stdin>", diags);
    return bg_graph_load(path, diags);
}

const char *cli_display_name(const char *path)
{
    return strcmp(path, "-") == 0 ? "<stdin>" : path;
}

int cli_parse_file_command(int argc, char **argv, const char *usage, const CliOption *specs,
                           int *latex, const char **path)
{
    CliParser parser = {argv[0], argc, argv, 1, 0};
    const char *value;
    int key;
    *path = NULL;
    while ((key = cli_next_option(&parser, specs, &value)) != CLI_OPT_END) {
        switch (key) {
        case CLI_OPT_BAD: return CLI_EXIT_USAGE;
        case 'h':
            fputs(usage, stdout);
            return cli_finish_stdout(CLI_EXIT_OK) ? CLI_EXIT_INPUT : CLI_HELP_SHOWN;
        case 'L':
            if (latex) *latex = 1;
            break;
        case 'M': cli_timings_enable(); break;
        case CLI_OPT_OPERAND:
            if (*path) return cli_usage_error(argv[0], "unexpected argument '%s'", value);
            *path = value;
            break;
        }
    }
    if (!*path) return cli_usage_error(argv[0], "missing FILE");
    return 0;
}
