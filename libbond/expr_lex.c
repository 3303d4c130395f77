/* The lexer: what a number and a name look like. The parser, the loader's checks of ids and
 * names, and the printers all ask here, so that one rule decides what a name is. */
#include <locale.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "expr_pool.h"

/* ---- Numbers as text ---------------------------------------------------------------------- */

/* strtod and printf follow the C locale's decimal point, which a host program may have set
 * to ','. Expressions always use '.', so numbers are converted through the locale's mark. */
static const char *locale_point(void)
{
    const char *point = localeconv()->decimal_point;
    return point && *point ? point : ".";
}

/* Converts text[0..length) (digits, '.', exponent; already validated) to a double. */
double ex_read_number(const char *text, size_t length)
{
    char buf[EX_NUMBER_MAX + 16];
    const char *point = locale_point();
    size_t point_length = strlen(point), used = 0;
    if (point_length > 8) point_length = 8, point = ".";
    for (size_t i = 0; i < length && used + point_length < sizeof buf - 1; i++) {
        if (text[i] == '.') {
            memcpy(buf + used, point, point_length);
            used += point_length;
        } else {
            buf[used++] = text[i];
        }
    }
    buf[used] = '\0';
    return strtod(buf, NULL);
}

/* The shortest of %.15g, %.16g, %.17g that reads back to the same double. */
void ex_format_number(double value, char *out, size_t size)
{
    if (isnan(value)) {
        snprintf(out, size, "nan");
        return;
    }
    if (isinf(value)) {
        snprintf(out, size, value > 0 ? "inf" : "-inf");
        return;
    }
    const char *point = locale_point();
    size_t point_length = strlen(point);
    for (int digits = 15; digits <= 17; digits++) {
        snprintf(out, size, "%.*g", digits, value);
        char *mark = strstr(out, point);
        if (mark && strcmp(point, ".") != 0) {
            *mark = '.';
            memmove(mark + 1, mark + point_length, strlen(mark + point_length) + 1);
        }
        if (ex_read_number(out, strlen(out)) == value) return;
    }
}

/* Length of the number literal at text (digits [. digits] [e [+-] digits]), 0 if none. */
size_t ex_number_length(const char *text)
{
    size_t i = 0, digits = 0;
    while (ex_is_digit(text[i])) i++, digits++;
    if (text[i] == '.') {
        i++;
        while (ex_is_digit(text[i])) i++, digits++;
    }
    if (!digits) return 0;
    if (text[i] == 'e' || text[i] == 'E') {
        size_t j = i + 1;
        if (text[j] == '+' || text[j] == '-') j++;
        if (ex_is_digit(text[j])) {
            while (ex_is_digit(text[j])) j++;
            i = j;
        }
    }
    return i;
}

/* A name, or a scoped name of a composed graph: board.alpha1, ctl.xt (parts joined by dots). */
size_t ex_name_length(const char *text)
{
    size_t i = 0;
    if (!ex_is_name_start(text[0])) return 0;
    for (;;) {
        while (ex_is_name_char(text[i])) i++;
        if (text[i] != '.' || !ex_is_name_start(text[i + 1])) return i;
        i++;
    }
}

/* ---- Names ---------------------------------------------------------------------------------- */

const unsigned char ex_char_class[256] = {
    ['_'] = 1, ['0'] = 2, ['1'] = 2, ['2'] = 2, ['3'] = 2, ['4'] = 2, ['5'] = 2, ['6'] = 2,
    ['7'] = 2, ['8'] = 2, ['9'] = 2, ['A'] = 1, ['B'] = 1, ['C'] = 1, ['D'] = 1, ['E'] = 1,
    ['F'] = 1, ['G'] = 1, ['H'] = 1, ['I'] = 1, ['J'] = 1, ['K'] = 1, ['L'] = 1, ['M'] = 1,
    ['N'] = 1, ['O'] = 1, ['P'] = 1, ['Q'] = 1, ['R'] = 1, ['S'] = 1, ['T'] = 1, ['U'] = 1,
    ['V'] = 1, ['W'] = 1, ['X'] = 1, ['Y'] = 1, ['Z'] = 1, ['a'] = 1, ['b'] = 1, ['c'] = 1,
    ['d'] = 1, ['e'] = 1, ['f'] = 1, ['g'] = 1, ['h'] = 1, ['i'] = 1, ['j'] = 1, ['k'] = 1,
    ['l'] = 1, ['m'] = 1, ['n'] = 1, ['o'] = 1, ['p'] = 1, ['q'] = 1, ['r'] = 1, ['s'] = 1,
    ['t'] = 1, ['u'] = 1, ['v'] = 1, ['w'] = 1, ['x'] = 1, ['y'] = 1, ['z'] = 1,
};

int ex_is_identifier(const char *text, int scoped)
{
    if (!text || !text[0]) return 0;
    size_t length = scoped ? ex_name_length(text) : 0;
    if (!scoped) {
        if (!ex_is_name_start(text[0])) return 0;
        while (ex_is_name_char(text[length])) length++;
    }
    return length > 0 && text[length] == '\0';
}

/* Besides the functions (the operators with a name): the words the parser reads itself. */
static const char *const reserved_words[] = {"t",    "pi",   "pow", "effort", "flow",
                                             "step", "sign", "sat", "pulse",  "table"};

int ex_is_reserved(const char *name)
{
    /* every reserved word is lower case and at most 6 letters: most names stop here */
    size_t length = strnlen(name, 7);
    if (length > 6 || name[0] < 'a' || name[0] > 'z') return 0;
    for (int op = 0; op < EX_N_OPS; op++)
        if (ex_op_arities[op] > 0 && ex_is_name_start(ex_op_names[op][0]) &&
            strcmp(ex_op_names[op], name) == 0)
            return 1;
    for (size_t i = 0; i < sizeof reserved_words / sizeof reserved_words[0]; i++)
        if (strcmp(reserved_words[i], name) == 0) return 1;
    return 0;
}
