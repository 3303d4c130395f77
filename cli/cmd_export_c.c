/* bond export-c FILE -o DIR: the model as plain C99 (libbond/export.c writes the text; this
 * command writes the files): DIR/MODEL.h, DIR/MODEL.c and with --with-solver DIR/MODEL_main.c. */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "cli.h"

const char cmd_export_c_usage[] =
    "Usage: bond export-c FILE -o DIR [--name NAME] [--input ID]... [--with-solver]\n"
    "\n"
    "Writes the model as plain C99 into DIR (made if missing): DIR/MODEL.h and DIR/MODEL.c,\n"
    "MODEL being the model's name (or its file's) made a C identifier, or NAME. They hold the\n"
    "rates (a DAE: its residual), the analytic Jacobian in compressed columns, the outputs, H\n"
    "and the row bond simulate writes, with the parameters as a struct read at every call\n"
    "(MODEL_params, MODEL_params_default, MODEL_params_update for the derived ones), the\n"
    "states and inputs as arrays; only <math.h>, no allocation, no I/O, no libbond. The\n"
    "header's comment lists the order of the states, parameters, inputs and outputs.\n"
    "Switched laws are evaluated as written (bond simulate locates their events instead).\n"
    "\n"
    "Options:\n"
    "  -o, --output DIR  the directory to write into (MODEL.c and MODEL.h are overwritten)\n"
    "      --name NAME   the prefix of every exported name (a C identifier)\n"
    "      --input ID    the source element ID (Se, Sf, MSe, MSf) gets u[k] added to its value,\n"
    "                    k in the order given (repeatable; u = 0 is the model as written)\n"
    "      --with-solver also DIR/MODEL_main.c: integrates the model with IDA (SUNDIALS) and\n"
    "                    writes bond simulate's CSV (-t T, --dt, --rtol, --atol, -p NAME=VALUE,\n"
    "                    -o FILE); its first comment says how to compile it\n"
    "  -h, --help        show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input or a file that cannot be written, 2 bad usage.\n";

/* text into dir/name + suffix. 0, or -1 after the message. */
static int write_file(const char *dir, const char *name, const char *suffix, const char *text)
{
    size_t size = strlen(dir) + strlen(name) + strlen(suffix) + 2;
    char *path = malloc(size);
    if (!path) {
        cli_message("out of memory");
        return -1;
    }
    snprintf(path, size, "%s/%s%s", dir, name, suffix);
    FILE *file = fopen(path, "w");
    int failed = !file;
    if (file) {
        size_t length = strlen(text);
        failed = fwrite(text, 1, length, file) != length;
        failed |= fclose(file) != 0;
    }
    if (failed) cli_message("cannot write %s: %s", path, strerror(errno));
    free(path);
    return failed ? -1 : 0;
}

/* dir, made when missing (not its parents). 0, or -1 after the message. */
static int make_dir(const char *dir)
{
    struct stat info;
    if (stat(dir, &info) == 0) {
        if (S_ISDIR(info.st_mode)) return 0;
        cli_message("%s exists and is not a directory", dir);
        return -1;
    }
    if (mkdir(dir, 0777) == 0) return 0;
    cli_message("cannot make the directory %s: %s", dir, strerror(errno));
    return -1;
}

/* The files, into the directory user names. */
static int write_files(void *user, const BgExport *exported, BgGraph *graph, BgDiags *diags)
{
    (void)graph, (void)diags;
    const char *dir = user;
    return make_dir(dir) < 0 || write_file(dir, exported->name, ".h", exported->header) < 0 ||
                   write_file(dir, exported->name, ".c", exported->source) < 0 ||
                   (exported->main_source &&
                    write_file(dir, exported->name, "_main.c", exported->main_source) < 0)
               ? -1
               : 0;
}

int cmd_export_c(int argc, char **argv)
{
    CliExportArgs args;
    int status = CLI_EXIT_USAGE;
    if (cli_parse_export_args("export-c", argc, argv, 1, &args) < 0) goto done;
    if (args.help) {
        status = cli_print_usage(cmd_export_c_usage);
        goto done;
    }
    if (!args.output) {
        cli_usage_error("export-c", "no -o DIR given");
        goto done;
    }
    status = cli_run_export(&args, write_files, (void *)args.output);
done:
    cli_export_args_free(&args);
    return status;
}
