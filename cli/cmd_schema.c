/* bond schema: prints the RELAX NG schema of the file format. */
#include <stdio.h>

#include "cli.h"

const char cmd_schema_usage[] =
    "Usage: bond schema\n"
    "\n"
    "Prints the RELAX NG schema that the loader validates bond-graph files against\n"
    "(docs/bondgraph.rng is a copy).\n"
    "\n"
    "Options:\n"
    "  -h, --help    show this help\n";

int cmd_schema(int argc, char **argv)
{
    static const CliOption specs[] = {{'h', 'h', "help", 0}, {0, 0, NULL, 0}};
    CliParser parser = {argv[0], argc, argv, 1, 0};
    const char *value;
    int key;
    while ((key = cli_next_option(&parser, specs, &value)) != CLI_OPT_END) {
        if (key == CLI_OPT_BAD) return CLI_EXIT_USAGE;
        if (key == 'h') {
            fputs(cmd_schema_usage, stdout);
            return cli_finish_stdout(CLI_EXIT_OK);
        }
        return cli_usage_error(argv[0], "unexpected argument '%s'", value);
    }
    char *schema = bg_schema_text();
    if (!schema) {
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }
    fputs(schema, stdout);
    bg_free(schema);
    return cli_finish_stdout(CLI_EXIT_OK);
}
