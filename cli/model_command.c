/* What equilibrium and linearize share: FILE with -p, --init and --at-time (and linearize's
 * --equilibrium), the model compiled from it, and the end of the command. */
#include <stdlib.h>
#include <string.h>

#include "cli.h"

enum { KEY_INIT = 1000, KEY_AT_TIME, KEY_EQUILIBRIUM };

/* NAME=VALUE into settings[*count] (the name points into text, cut at '='); with exprs, VALUE
 * may be an expression, kept in exprs[*count]. 0 or -1. */
static int add_setting(const char *command, char *text, const char *option, BgSetting *settings,
                       const char **exprs, int *count)
{
    size_t length;
    double value;
    const char *expr = NULL;
    if (cli_parse_setting(command, option, text, &length, &value, exprs ? &expr : NULL) < 0)
        return -1;
    text[length] = '\0';
    if (exprs) exprs[*count] = expr;
    settings[(*count)++] = (BgSetting){text, value};
    return 0;
}

int cli_parse_model_args(const char *command, int argc, char **argv, int with_equilibrium,
                         CliModelArgs *args)
{
    return cli_parse_model_args_with(command, argc, argv, with_equilibrium, NULL, NULL, NULL, args);
}

int cli_parse_model_args_with(const char *command, int argc, char **argv, int with_equilibrium,
                              const CliOption *extra, CliExtraOptionFn on_extra, void *user,
                              CliModelArgs *args)
{
    static const CliOption common[] = {{'p', 'p', "param", 1},
                                       {KEY_INIT, 0, "init", 1},
                                       {KEY_AT_TIME, 0, "at-time", 1},
                                       {KEY_EQUILIBRIUM, 0, "equilibrium", 0},
                                       {'h', 'h', "help", 0}};
    enum { N_COMMON = sizeof common / sizeof common[0], MAX_EXTRA = 24 };
    CliOption options[N_COMMON + MAX_EXTRA + 1];
    int n_options = N_COMMON;
    memcpy(options, common, sizeof common);
    for (int i = 0; extra && extra[i].key != 0 && i < MAX_EXTRA; i++)
        options[n_options++] = extra[i];
    options[n_options] = (CliOption){0, 0, NULL, 0};
    memset(args, 0, sizeof *args);
    args->params = calloc((size_t)argc + 1, sizeof(BgSetting));
    args->inits = calloc((size_t)argc + 1, sizeof(BgSetting));
    args->param_exprs = calloc((size_t)argc + 1, sizeof *args->param_exprs);
    if (!args->params || !args->inits || !args->param_exprs) {
        cli_message("out of memory");
        return -1;
    }
    CliParser parser = {command, argc, argv, 1, 0};
    const char *value;
    for (int key; (key = cli_next_option(&parser, options, &value)) != CLI_OPT_END;) {
        int status = 0;
        switch (key) {
        case -1: return -1;
        case CLI_OPT_OPERAND:
            if (args->path) return cli_usage_error(command, "one FILE only");
            args->path = value;
            break;
        case 'p':
            status = add_setting(command, (char *)value, "-p", args->params, args->param_exprs,
                                 &args->n_params);
            break;
        case KEY_INIT:
            status = add_setting(command, (char *)value, "--init", args->inits, NULL,
                                 &args->n_inits);
            break;
        case KEY_AT_TIME:
            if (cli_parse_number(value, &args->t) < 0)
                return cli_usage_error(command, "--at-time: '%s' is not a number", value);
            break;
        case KEY_EQUILIBRIUM:
            if (!with_equilibrium) return cli_usage_error(command, "unknown option --equilibrium");
            args->equilibrium = 1;
            break;
        case 'h': args->help = 1; break;
        default: status = on_extra ? on_extra(user, key, value) : -1; break;
        }
        if (status < 0) return -1;
    }
    if (!args->path && !args->help) return cli_usage_error(command, "no FILE given");
    return 0;
}

void cli_model_args_free(CliModelArgs *args)
{
    free(args->params);
    free(args->inits);
    free(args->param_exprs);
}

int cli_compile_model(const CliModelArgs *args, CliModel *model)
{
    memset(model, 0, sizeof *model);
    model->diags = bg_diags_new();
    model->graph = model->diags ? cli_load_graph(args->path, model->diags) : NULL;
    model->system = model->graph ? bg_system_build(model->graph, model->diags) : NULL;
    model->model = model->system ? bg_model_compile_with(model->system, args->params,
                                                         args->param_exprs, args->n_params,
                                                         args->inits, args->n_inits,
                                                         model->diags)
                                 : NULL;
    return model->model ? 0 : -1;
}

int cli_end_model(CliModel *model, int exit_status)
{
    cli_print_diags(model->diags);
    if (bg_diags_errors(model->diags) > 0) exit_status = CLI_EXIT_INPUT;
    exit_status = cli_finish_stdout(exit_status);
    bg_model_free(model->model);
    bg_system_free(model->system);
    bg_graph_free(model->graph);
    bg_diags_free(model->diags);
    return exit_status;
}
