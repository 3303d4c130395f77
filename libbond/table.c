/* <table>: the points of a piecewise-linear function, given inline (points="x1 y1 x2 y2 ...")
 * or as a CSV file of x,y lines. The table is data, not an expression: table(NAME, x) reads
 * it while parsing and builds the function from comparisons (ex_parse_tables), so a table
 * needs nothing later stages do not already have. */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "build.h"
#include "expr.h"

#define TABLE_MAX_POINTS 100000 /* a table is a sum of ramps: each point costs a comparison */
#define TABLE_FILE_MAX   (16 << 20)

const BgTableDecl *bg_build_table(const BgBuild *b, const char *name)
{
    for (const BgTableDecl *table = b ? b->tables : NULL; table; table = table->next)
        if (strcmp(table->name, name) == 0) return table;
    return NULL;
}

static int table_error(BgGraph *g, const char *name, const char *why)
{
    return bg_error_at(g->build->diags, BG_ERR_SCHEMA, BG_STAGE_LOAD, g->build->place,
                       "table '%s': %s", name, why);
}

/* Counts the numbers in text (separated by spaces, commas, semicolons or line ends; a line
 * that starts with '#' or a letter, a comment or a CSV header, is skipped) and stores them in
 * xy when it is not NULL. -1 with why filled at the first thing that is not a number. */
static int read_numbers(const char *text, double *xy, char *why, size_t why_size)
{
    int n = 0, line_start = 1, line = 1;
    for (const char *at = text; *at;) {
        char c = *at;
        if (c == '\n') {
            line_start = 1;
            line++;
            at++;
            continue;
        }
        if (c == ' ' || c == '\t' || c == '\r' || c == ',' || c == ';') {
            at++;
            continue;
        }
        if (line_start && (c == '#' || ex_is_name_start(c))) {
            while (*at && *at != '\n') at++;
            continue;
        }
        line_start = 0;
        int negative = c == '-';
        const char *digits = at + (c == '-' || c == '+');
        size_t length = ex_number_length(digits);
        char after = digits[length];
        if (!length || length > EX_NUMBER_MAX ||
            !(after == '\0' || strchr(" \t\r\n,;", after))) {
            size_t word = strcspn(at, " \t\r\n,;");
            snprintf(why, why_size, "line %d: '%.*s' is not a number", line,
                     (int)(word < 20 ? word : 20), at);
            return -1;
        }
        double value = ex_read_number(digits, length);
        if (!isfinite(value)) {
            snprintf(why, why_size, "number out of range '%.*s'", (int)(length < 40 ? length : 40),
                     digits);
            return -1;
        }
        if (n >= 2 * TABLE_MAX_POINTS) {
            snprintf(why, why_size, "more than %d points", TABLE_MAX_POINTS);
            return -1;
        }
        if (xy) xy[n] = negative ? -value : value;
        n++;
        at = digits + length;
    }
    return n;
}

/* The whole file, or NULL with why filled. Caller frees. */
static char *read_file(const char *path, char *why, size_t why_size)
{
    FILE *file = fopen(path, "rb");
    if (!file) {
        snprintf(why, why_size, "cannot open '%s': %s", path, strerror(errno));
        return NULL;
    }
    char *text = bg_malloc(TABLE_FILE_MAX + 1);
    size_t length = text ? fread(text, 1, TABLE_FILE_MAX + 1, file) : 0;
    int failed = ferror(file);
    fclose(file);
    if (!text) {
        snprintf(why, why_size, "out of memory");
        return NULL;
    }
    if (failed || length > TABLE_FILE_MAX) {
        snprintf(why, why_size, failed ? "cannot read '%s'" : "'%s' is larger than 16 MiB", path);
        bg_free(text);
        return NULL;
    }
    text[length] = '\0';
    if (strlen(text) != length) {
        snprintf(why, why_size, "'%s' is not text", path);
        bg_free(text);
        return NULL;
    }
    return text;
}

BgStatus bg_graph_add_table(BgGraph *g, const char *name, const char *points, const char *file)
{
    if (!g || !g->build || g->finished) return BG_ERR_USAGE;
    BgBuild *b = g->build;
    if (!name || !ex_is_identifier(name, 0)) {
        bg_error_at(b->diags, BG_ERR_SCHEMA, BG_STAGE_LOAD, b->place,
                    name ? "table: name '%s' is not an identifier" : "table: missing attribute "
                                                                     "'name'%s",
                    name ? name : "");
        return BG_ERR_SCHEMA;
    }
    if (!points == !file) {
        table_error(g, name, "give exactly one of 'points' and 'file'");
        return BG_ERR_SCHEMA;
    }
    if (bg_build_table(b, name)) {
        bg_error_at(b->diags, BG_ERR_NAME, BG_STAGE_LOAD, b->place,
                    "table '%s': declared twice", name);
        return BG_ERR_NAME;
    }
    char why[200];
    char *text = file ? read_file(file, why, sizeof why) : NULL;
    if (file && !text) {
        table_error(g, name, why);
        return strcmp(why, "out of memory") == 0 ? BG_ERR_NOMEM : BG_ERR_IO;
    }
    const char *numbers = text ? text : points;
    int n = read_numbers(numbers, NULL, why, sizeof why);
    BgTableDecl *table = NULL;
    if (n >= 0 && (n < 2 || n % 2)) {
        snprintf(why, sizeof why, "%s", n < 2 ? "needs at least one point (x y)"
                                              : "an odd count of numbers: points are x y pairs");
        n = -1;
    }
    if (n > 0) {
        table = bg_arena_alloc(b->arena, sizeof *table);
        double *xy = table ? bg_arena_alloc(b->arena, (size_t)n * sizeof *xy) : NULL;
        char *kept = xy ? bg_arena_strdup(b->arena, name) : NULL;
        if (!kept) {
            bg_free(text);
            b->nomem = 1;
            return BG_ERR_NOMEM;
        }
        read_numbers(numbers, xy, why, sizeof why);
        *table = (BgTableDecl){kept, xy, n / 2, b->place, b->tables};
        for (int k = 1; k < n / 2 && n > 0; k++) {
            if (!(xy[2 * k] > xy[2 * k - 2])) {
                snprintf(why, sizeof why, "x must increase: point %d has x = %.17g after %.17g",
                         k + 1, xy[2 * k], xy[2 * k - 2]);
                n = -1;
            }
        }
        /* slopes must be finite too: x values too close for their y */
        for (int k = 1; k < n / 2 && n > 0; k++) {
            double slope = (xy[2 * k + 1] - xy[2 * k - 1]) / (xy[2 * k] - xy[2 * k - 2]);
            if (!isfinite(slope)) {
                snprintf(why, sizeof why, "the slope between points %d and %d is not finite", k,
                         k + 1);
                n = -1;
            }
        }
    }
    bg_free(text);
    if (n < 0 && file && strncmp(why, "line ", 5) == 0) {
        char in_file[400]; /* a file's line is named with the file */
        snprintf(in_file, sizeof in_file, "'%s' %s", file, why);
        table_error(g, name, in_file);
        return BG_ERR_SCHEMA;
    }
    if (n < 0) {
        /* points="..." is one line: no line number */
        const char *colon = strncmp(why, "line ", 5) == 0 ? strstr(why, ": ") : NULL;
        table_error(g, name, colon ? colon + 2 : why);
        return BG_ERR_SCHEMA;
    }
    b->tables = table;
    return BG_OK;
}
