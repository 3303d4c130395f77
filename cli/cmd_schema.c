/* bond schema: prints the RELAX NG schema of the file format. */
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
    static const CliOption options[] = {{'h', 'h', "help", 0}, {0, 0, NULL, 0}};
    CliParser parser = {argv[0], argc, argv, 1, 0};
    const char *value;
    int key = cli_next_option(&parser, options, &value);
    if (key == 'h') return cli_print_usage(cmd_schema_usage);
    if (key == CLI_OPT_OPERAND) cli_usage_error(argv[0], "unexpected argument '%s'", value);
    if (key != CLI_OPT_END) return CLI_EXIT_USAGE;
    if (cli_print_text(bg_schema_text()) < 0) return CLI_EXIT_INPUT;
    return cli_finish_stdout(CLI_EXIT_OK);
}
