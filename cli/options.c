/* Option parsing for every command: a table of CliOption, one cli_next_option call per
 * argument, and the numbers options take. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

int cli_next_option(CliParser *parser, const CliOption *specs, const char **value)
{
    *value = NULL;
    if (parser->next >= parser->argc) return CLI_OPT_END;
    const char *arg = parser->argv[parser->next++];
    if (parser->operands_only || arg[0] != '-' || arg[1] == '\0') {
        *value = arg;
        return CLI_OPT_OPERAND;
    }
    if (strcmp(arg, "--") == 0) {
        parser->operands_only = 1;
        return cli_next_option(parser, specs, value);
    }

    const CliOption *spec = NULL;
    const char *inline_value = NULL;
    if (arg[1] == '-') {
        const char *name = arg + 2;
        size_t length = strcspn(name, "=");
        for (const CliOption *s = specs; s->key; s++)
            if (s->long_name && strlen(s->long_name) == length &&
                strncmp(s->long_name, name, length) == 0)
                spec = s;
        if (spec && name[length] == '=') {
            if (!spec->takes_value) {
                cli_usage_error(parser->command, "option '--%s' takes no value", spec->long_name);
                return CLI_OPT_BAD;
            }
            inline_value = name + length + 1;
        }
    } else {
        for (const CliOption *s = specs; s->key; s++)
            if (s->short_name && s->short_name == arg[1]) spec = s;
        if (spec && arg[2] != '\0') {
            if (!spec->takes_value)
                spec = NULL; /* "-qx": not an option we know */
            else
                inline_value = arg + 2;
        }
    }
    if (!spec) {
        cli_usage_error(parser->command, "unknown option '%s'", arg);
        return CLI_OPT_BAD;
    }
    if (spec->takes_value) {
        if (!inline_value) {
            if (parser->next >= parser->argc) {
                cli_usage_error(parser->command, "option '%s' needs a value", arg);
                return CLI_OPT_BAD;
            }
            inline_value = parser->argv[parser->next++];
        }
        *value = inline_value;
    }
    return spec->key;
}

int cli_parse_number(const char *text, double *number)
{
    if (!*text || isspace((unsigned char)*text)) return -1;
    char *end;
    errno = 0;
    double parsed = strtod(text, &end);
    if (*end != '\0' || !isfinite(parsed)) return -1;
    *number = parsed;
    return 0;
}

int cli_parse_positive(const char *command, const char *option, const char *text, double *number)
{
    if (cli_parse_number(text, number) < 0)
        return cli_usage_error(command, "%s: '%s' is not a number", option, text);
    if (!(*number > 0)) return cli_usage_error(command, "%s: '%s' must be > 0", option, text);
    return 0;
}
