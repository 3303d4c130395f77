/* What the bond command prints besides its results: on stderr its own messages ("bond: ...")
 * and usage errors and the library's diagnostics; on stdout help texts and the library's text;
 * and the check that stdout was written. */
#include <errno.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli.h"

void cli_message(const char *fmt, ...)
{
    va_list args;
    fputs("bond: ", stderr);
    va_start(args, fmt);
    vfprintf(stderr, fmt, args);
    va_end(args);
    fputc('\n', stderr);
}

int cli_usage_error(const char *command, const char *fmt, ...)
{
    va_list args;
    fprintf(stderr, "bond %s: ", command);
    va_start(args, fmt);
    vfprintf(stderr, fmt, args);
    va_end(args);
    fprintf(stderr, "\nTry 'bond %s --help'.\n", command);
    return -1;
}

void cli_print_diags(const BgDiags *diags)
{
    char line[1024];
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        int length = bg_diag_format(diag, line, sizeof line);
        if (length < 0) continue;
        if ((size_t)length < sizeof line) {
            fprintf(stderr, "%s\n", line);
            continue;
        }
        char *long_line = malloc((size_t)length + 1);
        if (long_line) {
            bg_diag_format(diag, long_line, (size_t)length + 1);
            fprintf(stderr, "%s\n", long_line);
            free(long_line);
        } else {
            fprintf(stderr, "%s...\n", line);
        }
    }
}

void cli_print_failure(const BgDiags *diags, const char *file, const char *what)
{
    cli_print_diags(diags);
    if (bg_diags_errors(diags) == 0) cli_message("%s: %s failed", file, what);
}

int cli_finish_stdout(int status)
{
    if (fflush(stdout) != 0 || ferror(stdout)) {
        cli_message("cannot write standard output: %s", strerror(errno));
        return CLI_EXIT_INPUT;
    }
    return status;
}

int cli_print_usage(const char *usage)
{
    fputs(usage, stdout);
    return cli_finish_stdout(CLI_EXIT_OK);
}

int cli_print_text(char *text)
{
    if (!text) {
        cli_message("out of memory");
        return -1;
    }
    fputs(text, stdout);
    if (*text && text[strlen(text) - 1] != '\n') fputc('\n', stdout);
    bg_free(text);
    return 0;
}
