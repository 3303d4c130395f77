/* The documentation's examples against the program: the man page's (docs/bond.1) equations
 * example shows what `bond equations graphs/fig2.xml` prints, line for line, and the single
 * equation quoted in the man page's description and in bond.h's comment on bg_system_print is
 * one of those lines. The command is run as the man page writes it, from the repository root,
 * with the binary named by BG_BOND. */
#define _POSIX_C_SOURCE 200809L

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

#define EQUATIONS_COMMAND "bond equations graphs/fig2.xml"

/* Roff's escapes as the man page uses them in example text: \- is -, \\ is \. In place. */
static void unescape_roff(char *line)
{
    char *out = line;
    for (const char *in = line; *in; in++) {
        if (in[0] == '\\' && (in[1] == '-' || in[1] == '\\')) in++;
        *out++ = *in;
    }
    *out = '\0';
}

/* The text of the .EX block that follows the block holding the line command in the man page
 * (the example's output), unescaped, one '\n' after each line. NULL when there is none.
 * Caller frees. */
static char *example_output(const char *man, const char *command)
{
    const char *at = strstr(man, "\n.SH EXAMPLES\n");
    if (!at) return NULL;
    char escaped[256];
    size_t n = 0;
    for (const char *c = command; *c && n + 2 < sizeof escaped; c++) {
        if (*c == '-') escaped[n++] = '\\';
        escaped[n++] = *c;
    }
    escaped[n] = '\0';
    at = strstr(at, escaped);
    if (!at) return NULL;
    at = strstr(at, "\n.EE\n");
    if (!at) return NULL;
    at = strstr(at + 1, "\n.EX\n");
    if (!at) return NULL;
    at += strlen("\n.EX\n");
    const char *end = strstr(at, "\n.EE\n");
    if (!end) return NULL;
    size_t length = (size_t)(end - at) + 1;
    char *text = malloc(length + 1);
    if (!text) return NULL;
    memcpy(text, at, length);
    text[length] = '\0';
    /* line by line: \- never spans lines */
    for (char *line = text; *line;) {
        char *next = strchr(line, '\n');
        *next = '\0';
        unescape_roff(line);
        size_t kept = strlen(line);
        line[kept] = '\n';
        memmove(line + kept + 1, next + 1, strlen(next + 1) + 1);
        line += kept + 1;
    }
    return text;
}

/* 1 when line (up to its end, without '\n') is a whole line of text. */
static int has_line(const char *text, const char *line)
{
    size_t length = strlen(line);
    for (const char *at = text; (at = strstr(at, line)) != NULL; at++)
        if ((at == text || at[-1] == '\n') && (at[length] == '\n' || at[length] == '\0'))
            return 1;
    return 0;
}

/* Every quoted "d(alpha1)/dt = ..." in file (roff-escaped or not) is a line of output. */
static void check_quoted_equations(const char *relative, const char *output)
{
    char *text = read_whole_file(th_path(relative), NULL);
    CHECK_MSG(text != NULL, "cannot read %s", relative);
    if (!text) return;
    int quoted = 0;
    for (const char *at = text; (at = strstr(at, "\"d(alpha1)/dt = ")) != NULL; at++) {
        const char *end = strchr(at + 1, '"');
        if (!end) break;
        char line[256];
        size_t length = (size_t)(end - at - 1);
        if (length >= sizeof line) continue;
        memcpy(line, at + 1, length);
        line[length] = '\0';
        unescape_roff(line);
        CHECK_MSG(has_line(output, line), "%s quotes \"%s\", which bond equations does not print",
                  relative, line);
        quoted++;
    }
    CHECK_MSG(quoted > 0, "%s quotes no equation of Fig. 2 any more: update this test", relative);
    free(text);
}

void suite_docs(void)
{
    const char *bond = getenv("BG_BOND");
    const char *root = getenv("BG_ROOT");
    if (!bond || !root) {
        th_fail(__FILE__, __LINE__, "BG_BOND or BG_ROOT is not set: run the tests with `make check`");
        return;
    }
    char command[4096];
    snprintf(command, sizeof command, "cd '%s' && '%s'%s", root, bond,
             EQUATIONS_COMMAND + strlen("bond"));
    FILE *pipe = popen(command, "r");
    CHECK_MSG(pipe != NULL, "cannot run %s", command);
    if (!pipe) return;
    size_t length = 0, capacity = 4096;
    char *output = malloc(capacity);
    size_t got;
    while (output && (got = fread(output + length, 1, capacity - length - 1, pipe)) > 0) {
        length += got;
        if (length + 1 == capacity) {
            char *grown = realloc(output, capacity *= 2);
            if (!grown) free(output);
            output = grown;
        }
    }
    int status = pclose(pipe);
    CHECK_MSG(output && status == 0, "%s: exit status %d", command, status);
    if (!output || status != 0) {
        free(output);
        return;
    }
    output[length] = '\0';

    char *man = read_whole_file(th_path("docs/bond.1"), NULL);
    CHECK_MSG(man != NULL, "cannot read docs/bond.1");
    char *shown = man ? example_output(man, EQUATIONS_COMMAND) : NULL;
    CHECK_MSG(shown != NULL, "docs/bond.1: no EXAMPLES block after '%s' with its output",
              EQUATIONS_COMMAND);
    if (shown && strcmp(shown, output) != 0) {
        /* the first line that differs, to say what to change */
        const char *a = shown, *b = output;
        while (*a && *a == *b) a++, b++;
        while (a > shown && a[-1] != '\n') a--, b--;
        th_fail(__FILE__, __LINE__,
                "docs/bond.1's example of '%s' is not what it prints: the man page has\n  %.*s\n"
                "where bond prints\n  %.*s",
                EQUATIONS_COMMAND, (int)strcspn(a, "\n"), a, (int)strcspn(b, "\n"), b);
    } else if (shown) {
        th_passed++;
    }
    check_quoted_equations("docs/bond.1", output);
    check_quoted_equations("libbond/bond.h", output);
    free(shown);
    free(man);
    free(output);
}
