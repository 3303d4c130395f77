/* FILE, the operand of check, equations, simulate and render: loading it (or standard input),
 * and for check and equations, which take it and flags only, their arguments and the one
 * sequence both run (load, their stages, diagnostics, free). */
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

int cli_parse_file_args(int argc, char **argv, const CliOption *options, CliFileArgs *args)
{
    CliParser parser = {argv[0], argc, argv, 1, 0};
    const char *value;
    int key;
    memset(args, 0, sizeof *args);
    while ((key = cli_next_option(&parser, options, &value)) != CLI_OPT_END) {
        switch (key) {
        case -1: return -1;
        case 'h': args->help = 1; return 0;
        case 'L': args->latex = 1; break;
        case 'N': args->numeric = 1; break;
        case 'G': args->no_greek = 1; break;
        case 'M': cli_timings_enable(); break;
        case CLI_OPT_OPERAND:
            if (args->path) return cli_usage_error(argv[0], "unexpected argument '%s'", value);
            args->path = value;
            break;
        }
    }
    if (!args->path) return cli_usage_error(argv[0], "missing FILE");
    return 0;
}

/* The diagnostics, and the exit status they and failed give. */
static int report_file_command(const CliFileRun *run, const char *path, const char *what,
                               int failed)
{
    if (failed)
        cli_print_failure(run->diags, cli_display_name(path), what);
    else
        cli_print_diags(run->diags);
    if (bg_diags_errors(run->diags) > 0) failed = 1;
    return cli_finish_stdout(failed ? CLI_EXIT_INPUT : CLI_EXIT_OK);
}

int cli_run_file_command(const CliFileArgs *args, const char *what, CliFileStages stages)
{
    CliFileRun run = {bg_diags_new(), NULL, NULL, 0};
    if (!run.diags) {
        cli_message("out of memory");
        return CLI_EXIT_INPUT;
    }
    run.stage_started = cli_now_seconds();
    run.graph = cli_load_graph(args->path, run.diags);
    run.stage_started = cli_stage_done(CLI_STAGE_LOAD, run.stage_started);
    int failed = !run.graph || stages(&run, args) < 0;
    int status = report_file_command(&run, args->path, what, failed);
    double start = cli_stage_done(CLI_STAGE_OUTPUT, run.stage_started);
    if (cli_free_at_exit()) {
        bg_system_free(run.system);
        bg_graph_free(run.graph);
        bg_diags_free(run.diags);
    }
    cli_stage_done(CLI_STAGE_FREE, start);
    return status;
}
