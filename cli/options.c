/* Option parsing for every command: a table of CliOption, one cli_next_option call per
 * argument, and the numbers options take. */
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"
#include "../libbond/expr.h"

/* "--name" or "--name=VALUE" (name is what follows "--"): the option, NULL if none, with
 * what follows '=' in *inline_value. */
static const CliOption *long_option(const CliOption *options, const char *name,
                                    const char **inline_value)
{
    size_t length = strcspn(name, "=");
    const CliOption *found = NULL;
    for (const CliOption *option = options; option->key; option++)
        if (option->long_name && strlen(option->long_name) == length &&
            strncmp(option->long_name, name, length) == 0)
            found = option;
    if (found && name[length] == '=') *inline_value = name + length + 1;
    return found;
}

/* "-x" or "-xVALUE": the option, NULL if none, with VALUE in *inline_value. */
static const CliOption *short_option(const CliOption *options, const char *arg,
                                     const char **inline_value)
{
    const CliOption *found = NULL;
    for (const CliOption *option = options; option->key; option++)
        if (option->short_name && option->short_name == arg[1]) found = option;
    if (found && arg[2] != '\0') {
        if (!found->takes_value) return NULL; /* "-qx": not an option we know */
        *inline_value = arg + 2;
    }
    return found;
}

int cli_next_option(CliParser *parser, const CliOption *options, const char **value)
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
        return cli_next_option(parser, options, value);
    }

    const char *inline_value = NULL;
    const CliOption *option;
    if (arg[1] == '-') {
        option = long_option(options, arg + 2, &inline_value);
        if (option && inline_value && !option->takes_value)
            return cli_usage_error(parser->command, "option '--%s' takes no value",
                                   option->long_name);
    } else {
        option = short_option(options, arg, &inline_value);
    }
    if (!option) return cli_usage_error(parser->command, "unknown option '%s'", arg);
    if (option->takes_value) {
        if (!inline_value) {
            if (parser->next >= parser->argc)
                return cli_usage_error(parser->command, "option '%s' needs a value", arg);
            inline_value = parser->argv[parser->next++];
        }
        *value = inline_value;
    }
    return option->key;
}

int cli_parse_number(const char *text, double *number)
{
    if (!*text || isspace((unsigned char)*text)) return -1;
    /* the literals a model file accepts (digits, point, exponent), not strtod's hex or inf */
    const char *digits = text + (*text == '-' || *text == '+');
    if (ex_number_length(digits) != strlen(digits)) return -1;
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

int cli_parse_bounded(const char *command, const char *option, const char *text, double lo,
                      double hi, double *number)
{
    if (cli_parse_positive(command, option, text, number) < 0) return -1;
    if (*number < lo || *number > hi)
        return cli_usage_error(command, "%s: '%s' is out of range (%g to %g)", option, text, lo,
                               hi);
    return 0;
}

int cli_same_file(const char *a, const char *b)
{
    struct stat sa, sb;
    if (!a || !b || strcmp(a, "-") == 0 || strcmp(b, "-") == 0) return 0;
    if (stat(a, &sa) != 0 || stat(b, &sb) != 0) return 0;
    return sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

int cli_parse_setting(const char *command, const char *option, const char *text,
                      size_t *name_length, double *value, const char **expr)
{
    const char *equals = strchr(text, '=');
    if (!equals || equals == text)
        return cli_usage_error(command, "%s: expected NAME=VALUE, got '%s'", option, text);
    if (expr) *expr = NULL;
    if (expr && equals[1] != '\0' && cli_parse_number(equals + 1, value) < 0) {
        *expr = equals + 1;
        *value = 0;
    } else if (cli_parse_number(equals + 1, value) < 0)
        return cli_usage_error(command, "%s: '%s' is not a number in '%s'", option, equals + 1,
                               text);
    *name_length = (size_t)(equals - text);
    return 0;
}
