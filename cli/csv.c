/* CSV output of `bond simulate`: numbers in their shortest round-trip form, whole rows in one
 * large buffer written out now and then, and the choice of columns.
 *
 * The number (zero is written 0 whatever its sign: a CSV never says -0). The digits wanted are
 * those of "%.*g" with the smallest precision P in 1..17
 * whose text strtod reads back as x (the reference, csv_format_double_reference, tries them in
 * turn: up to 17 snprintf and strtod), written in fixed notation when the decimal exponent is
 * in [-4, 16) (100, not %g's 1e+02; as Python's repr) and as 1e+16 or 1e-05 otherwise. The
 * fast version needs one "%.16e" and one or two strtod, because:
 *
 * (a) For a normal double x, at most one decimal value with <= 15 significant digits reads back
 *     as x, and if there is one, D, it is round15(x) (x correctly rounded to 15 digits). This
 *     is what DBL_DIG = 15 promises: any decimal of 15 digits survives decimal -> double ->
 *     15-digit decimal; so a D of <= 15 digits that reads as x gives round15(x) = D, and two
 *     such D are both round15(x). Hence: if round15(x) reads back as x and has m significant
 *     digits after its trailing zeros go, P = m (round_p(x) for p < m would be a second such
 *     value; round_m(x) = round15(x) since x is within half a 15-digit unit of it); and if it
 *     does not, no P <= 15 works.
 * (b) Then P = 16 when round16(x) reads back, else 17 (%.17g always reads back: glibc's printf
 *     and strtod are exact and correctly rounded).
 * (c) round15 and round16 come from the 17 digits of "%.16e" (R17, exact): x lies within half a
 *     unit of R17's last digit, so rounding R17's digits gives round_k(x) unless the dropped
 *     digits are exactly "5" or "50" (then x may lie on either side of the midpoint: that case
 *     asks snprintf for k digits).
 * (d) The text is then written from the digits (trailing zeros removed, an exponent of at
 *     least two digits). Whether it reads back is asked of strtod, or, for the usual numbers
 *     (at most 2^53 as an integer times 10^-22 .. 10^22), worked out exactly without it
 *     (Clinger's fast path, reads_back).
 * Subnormals have fewer than 53 bits, so (a) fails there (5e-324 reads back, and so does
 * 4.94065645841247e-324): below 1e-307 the reference is used. tests/test_csv.c compares the
 * two on a few hundred thousand doubles of every kind on each run (BG_CSV_SAMPLES for more).
 */
#define _POSIX_C_SOURCE 200809L

#include "csv.h"

#include <errno.h>
#include <fnmatch.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

/* ---- Numbers ------------------------------------------------------------------------------- */

/* Drops the trailing zeros of the fraction in text[0 .. length) (and the point if nothing is
 * left after it) before an exponent, if any. Returns the new length. */
static int strip_fraction_zeros(char *text, int length)
{
    char *point = strchr(text, '.');
    if (!point) return length;
    char *exponent = strchr(point, 'e');
    char *end = exponent ? exponent : text + length;
    char *last = end;
    while (last > point + 1 && last[-1] == '0') last--;
    if (last == point + 1) last = point;
    memmove(last, end, strlen(end) + 1);
    return length - (int)(end - last);
}

int csv_format_double_reference(char *out, double x)
{
    if (!isfinite(x)) return snprintf(out, CSV_NUMBER_MAX, "%g", x);
    if (x == 0) x = 0.0; /* -0 is written 0: a reader sees a sign where there is no value */
    int precision = 1;
    for (; precision < 17; precision++) {
        snprintf(out, CSV_NUMBER_MAX, "%.*g", precision, x);
        double back = strtod(out, NULL);
        if (memcmp(&back, &x, sizeof x) == 0) break; /* bitwise: -0 is not 0 */
    }
    /* Those digits, in fixed notation when the exponent is in [-4, 16). */
    int length = snprintf(out, CSV_NUMBER_MAX, "%.*e", precision - 1, x);
    int exponent = atoi(strchr(out, 'e') + 1);
    if (exponent >= -4 && exponent < CSV_FIXED_BELOW) {
        int decimals = precision - 1 - exponent;
        length = snprintf(out, CSV_NUMBER_MAX, "%.*f", decimals > 0 ? decimals : 0, x);
    }
    return strip_fraction_zeros(out, length);
}

/* Writes sign, digits[0 .. n) (trailing zeros already gone, n >= 1) and the decimal exponent:
 * in fixed notation when -4 <= exponent < CSV_FIXED_BELOW, else as %e would without the
 * trailing zeros. Returns the length. */
static int write_number(char *out, int negative, const char *digits, int n, int exponent)
{
    char *p = out;
    if (negative) *p++ = '-';
    if (exponent < -4 || exponent >= CSV_FIXED_BELOW) {
        *p++ = digits[0];
        if (n > 1) {
            *p++ = '.';
            memcpy(p, digits + 1, (size_t)n - 1);
            p += n - 1;
        }
        *p++ = 'e';
        *p++ = exponent < 0 ? '-' : '+';
        int magnitude = exponent < 0 ? -exponent : exponent;
        if (magnitude >= 100) *p++ = (char)('0' + magnitude / 100);
        *p++ = (char)('0' + magnitude / 10 % 10);
        *p++ = (char)('0' + magnitude % 10);
    } else if (exponent >= 0) {
        for (int i = 0; i <= exponent; i++) *p++ = i < n ? digits[i] : '0';
        if (n > exponent + 1) {
            *p++ = '.';
            memcpy(p, digits + exponent + 1, (size_t)(n - exponent - 1));
            p += n - exponent - 1;
        }
    } else {
        *p++ = '0';
        *p++ = '.';
        for (int i = 0; i < -exponent - 1; i++) *p++ = '0';
        memcpy(p, digits, (size_t)n);
        p += n;
    }
    *p = '\0';
    return (int)(p - out);
}

/* Reads "[-]d.ddd...e[+-]XX" (as %e writes it, with n_digits digits) into digits and
 * *exponent. */
static void parse_e(const char *text, int n_digits, char *digits, int *exponent)
{
    if (*text == '-') text++;
    digits[0] = text[0];
    if (n_digits > 1) memcpy(digits + 1, text + 2, (size_t)n_digits - 1);
    *exponent = atoi(text + (n_digits > 1 ? n_digits + 2 : 2));
}

/* Rounds the 17 digits of R17 to k into digits (k of them) and *exponent. Returns -1 when the
 * dropped digits are exactly half a unit (x may lie on either side: see (c) above). */
static int round_digits(const char *digits17, int exponent17, int k, char *digits, int *exponent)
{
    int above_half;
    if (digits17[k] != '5') {
        above_half = digits17[k] > '5';
    } else {
        above_half = -1;
        for (int i = k + 1; i < 17; i++)
            if (digits17[i] != '0') above_half = 1;
        if (above_half < 0) return -1;
    }
    memcpy(digits, digits17, (size_t)k);
    *exponent = exponent17;
    if (above_half) {
        int i = k - 1;
        while (i >= 0 && digits[i] == '9') digits[i--] = '0';
        if (i >= 0) {
            digits[i]++;
        } else {
            digits[0] = '1';
            ++*exponent;
        }
    }
    return 0;
}

/* Whether the decimal digits[0 .. n) x 10^(exponent - n + 1) reads back as x. Without strtod
 * when Clinger's fast path applies: an integer below 2^53 and a power of ten up to 10^22 are
 * both exact doubles, so one IEEE multiplication or division rounds their product or quotient
 * correctly, which is what strtod returns. */
static int reads_back(const char *digits, int n, int exponent, const char *text, double x)
{
    static const double powers[23] = {1e0,  1e1,  1e2,  1e3,  1e4,  1e5,  1e6,  1e7,
                                      1e8,  1e9,  1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
                                      1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};
    int scale = exponent - n + 1;
    uint64_t mantissa = 0;
    for (int i = 0; i < n; i++) mantissa = mantissa * 10 + (uint64_t)(digits[i] - '0');
    if (mantissa <= (UINT64_C(1) << 53) && scale >= -22 && scale <= 22) {
        double magnitude =
            scale >= 0 ? (double)mantissa * powers[scale] : (double)mantissa / powers[-scale];
        return (x < 0 ? -magnitude : magnitude) == x;
    }
    return strtod(text, NULL) == x;
}

static int significant(const char *digits, int n)
{
    while (n > 1 && digits[n - 1] == '0') n--;
    return n;
}

int csv_format_double(char *out, double x)
{
    if (!isfinite(x)) return snprintf(out, CSV_NUMBER_MAX, "%g", x);
    if (x == 0) return write_number(out, 0, "0", 1, 0); /* -0 too, as the reference */
    int negative = signbit(x) != 0;
    if (fabs(x) < 1e-307) return csv_format_double_reference(out, x);

    char text[40], digits17[17], digits[17];
    int exponent17, exponent;
    snprintf(text, sizeof text, "%.16e", x);
    parse_e(text, 17, digits17, &exponent17);
    for (int k = 15; k <= 16; k++) {
        if (round_digits(digits17, exponent17, k, digits, &exponent) < 0) {
            snprintf(text, sizeof text, "%.*e", k - 1, x);
            parse_e(text, k, digits, &exponent);
        }
        int n = significant(digits, k);
        int length = write_number(out, negative, digits, n, exponent);
        if (reads_back(digits, n, exponent, out, x)) return length;
    }
    return write_number(out, negative, digits17, significant(digits17, 17), exponent17);
}

/* ---- The writer ---------------------------------------------------------------------------- */

enum { WRITER_BUFFER = 1 << 20 };
#define WRITER_FLUSH_SECONDS 1.0

static double now_seconds(void)
{
    struct timespec now;
    clock_gettime(CLOCK_MONOTONIC, &now);
    return (double)now.tv_sec + (double)now.tv_nsec * 1e-9;
}

int csv_writer_init(CsvWriter *writer, int fd)
{
    memset(writer, 0, sizeof *writer);
    writer->fd = fd;
    writer->capacity = WRITER_BUFFER;
    writer->buf = malloc(writer->capacity);
    writer->last_flush = now_seconds();
    return writer->buf ? 0 : -1;
}

void csv_writer_free(CsvWriter *writer)
{
    free(writer->buf);
    writer->buf = NULL;
    writer->length = writer->capacity = 0;
}

int csv_writer_flush(CsvWriter *writer)
{
    const char *p = writer->buf;
    size_t left = writer->length;
    writer->length = 0;
    writer->last_flush = now_seconds();
    if (writer->write_errno) return -1;
    while (left > 0) {
        ssize_t written = write(writer->fd, p, left);
        if (written < 0) {
            if (errno == EINTR) continue;
            writer->write_errno = errno ? errno : EIO;
            return -1;
        }
        p += written;
        left -= (size_t)written;
    }
    return 0;
}

/* Makes room for a line of at most need bytes: writes out what is buffered when it would not
 * fit, and grows the buffer for a line longer than it. */
static int reserve(CsvWriter *writer, size_t need)
{
    if (writer->capacity - writer->length >= need) return 0;
    if (writer->length > 0 && csv_writer_flush(writer) < 0) return -1;
    if (writer->capacity >= need) return 0;
    char *grown = realloc(writer->buf, need);
    if (!grown) {
        writer->write_errno = ENOMEM;
        return -1;
    }
    writer->buf = grown;
    writer->capacity = need;
    return 0;
}

/* After a line: writes out when a second has passed since the last write. */
static int line_done(CsvWriter *writer)
{
    if (now_seconds() - writer->last_flush < WRITER_FLUSH_SECONDS) return 0;
    return csv_writer_flush(writer);
}

int csv_writer_header(CsvWriter *writer, const char *const *names, const int *columns,
                      int n_columns)
{
    if (writer->write_errno) return -1;
    size_t need = 1;
    for (int i = 0; i < n_columns; i++) {
        const char *name = names[columns[i]];
        need += (name ? strlen(name) : 1) + 1;
    }
    if (reserve(writer, need) < 0) return -1;
    char *p = writer->buf + writer->length;
    for (int i = 0; i < n_columns; i++) {
        const char *name = names[columns[i]];
        if (!name) name = "?";
        if (i) *p++ = ',';
        size_t length = strlen(name);
        memcpy(p, name, length);
        p += length;
    }
    *p++ = '\n';
    writer->length = (size_t)(p - writer->buf);
    return csv_writer_flush(writer); /* the header at once: a failed run still has it */
}

int csv_writer_row(CsvWriter *writer, const double *values, const int *columns, int n_columns)
{
    if (writer->write_errno) return -1;
    if (reserve(writer, (size_t)n_columns * CSV_NUMBER_MAX + 1) < 0) return -1;
    char *p = writer->buf + writer->length;
    for (int i = 0; i < n_columns; i++) {
        if (i) *p++ = ',';
        p += csv_format_double(p, values[columns[i]]);
    }
    *p++ = '\n';
    writer->length = (size_t)(p - writer->buf);
    return line_done(writer);
}

/* ---- Columns ------------------------------------------------------------------------------- */

static void copy_cut(char *bad, size_t bad_size, const char *text, size_t length)
{
    if (bad_size == 0) return;
    if (length >= bad_size) length = bad_size - 1;
    memcpy(bad, text, length);
    bad[length] = '\0';
}

int csv_choose_columns(const CsvColumns *model, const char *const *patterns, int n_patterns,
                       int *columns, int *n_chosen, char *bad, size_t bad_size, int *no_memory)
{
    char *chosen = calloc((size_t)model->n_names + 1, 1);
    char *pattern = NULL;
    size_t pattern_capacity = 0;
    int status = 0;
    *no_memory = 0;
    if (!chosen) return *no_memory = 1, -1;
    int n = 0;
    columns[n++] = 0;
    chosen[0] = 1;
    for (int list = 0; list < n_patterns && status == 0; list++) {
        const char *item = patterns[list];
        for (;;) {
            size_t length = strcspn(item, ",");
            if (length + 1 > pattern_capacity) {
                char *grown = realloc(pattern, length + 1);
                if (!grown) {
                    *no_memory = 1;
                    status = -1;
                    break;
                }
                pattern = grown;
                pattern_capacity = length + 1;
            }
            memcpy(pattern, item, length);
            pattern[length] = '\0';
            int matched = 0;
            for (int c = 0; length > 0 && c < model->n_names; c++) {
                const char *name = model->names[c];
                if (!name || fnmatch(pattern, name, 0) != 0) continue;
                matched = 1;
                if (!chosen[c]) {
                    chosen[c] = 1;
                    columns[n++] = c;
                }
            }
            if (!matched) {
                copy_cut(bad, bad_size, item, length);
                status = -1;
                break;
            }
            if (item[length] == '\0') break;
            item += length + 1;
        }
    }
    free(pattern);
    free(chosen);
    *n_chosen = n;
    return status;
}

void csv_default_columns(const CsvColumns *model, int *columns, int *n_chosen)
{
    int n = 0;
    if (model->n_names <= CSV_LARGE_MODEL) {
        for (int c = 0; c < model->n_names; c++) columns[n++] = c;
        *n_chosen = n;
        return;
    }
    int first_signal = 1 + model->n_states, h = model->n_names - CSV_ENERGY_COLUMNS;
    columns[n++] = 0;
    if (h > first_signal) {
        for (int c = first_signal; c < h && n < CSV_LARGE_MODEL - CSV_ENERGY_COLUMNS; c++)
            columns[n++] = c;
    } else {
        for (int c = 1; c <= model->n_states && c <= CSV_FEW_STATES; c++) columns[n++] = c;
    }
    for (int c = h; c < model->n_names; c++) columns[n++] = c;
    *n_chosen = n;
}

/* ---- Reading a CSV of numbers (bond plot, bond sweep --from) ---- */

void csv_table_free(CsvTable *table)
{
    for (int i = 0; i < table->n_columns; i++) free(table->names[i]);
    free(table->names);
    free(table->rows);
}

/* One line of the stream, without its newline (a last line may lack one). NULL at the end;
 * *failed when out of memory. The buffer is reused. */
static char *read_line(FILE *in, char **buffer, size_t *capacity, int *failed)
{
    size_t length = 0;
    int c;
    while ((c = getc(in)) != EOF && c != '\n') {
        if (length + 2 > *capacity) {
            size_t grown = *capacity ? *capacity * 2 : 256;
            char *bigger = realloc(*buffer, grown);
            if (!bigger) {
                *failed = 1;
                return NULL;
            }
            *buffer = bigger, *capacity = grown;
        }
        (*buffer)[length++] = (char)c;
    }
    if (c == EOF && length == 0) return NULL;
    if (!*buffer) {
        *buffer = malloc(1);
        if (!*buffer) {
            *failed = 1;
            return NULL;
        }
        *capacity = 1;
    }
    if (length && (*buffer)[length - 1] == '\r') length--;
    (*buffer)[length] = '\0';
    return *buffer;
}

static void csv_error(const char *file, long line, const char *fmt, const char *what)
{
    fprintf(stderr, "%s:%ld: error: ", file, line);
    fprintf(stderr, fmt, what);
    fputc('\n', stderr);
}

static int read_header(CsvTable *table, char *line, const char *file)
{
    int n = 1;
    for (const char *c = line; *c; c++) n += *c == ',';
    table->names = calloc((size_t)n, sizeof *table->names);
    if (!table->names) return fputs("bond: out of memory\n", stderr), -1;
    char *field = line;
    for (int i = 0; i < n; i++) {
        char *comma = strchr(field, ',');
        if (comma) *comma = '\0';
        if (!*field) {
            char where[32];
            snprintf(where, sizeof where, "%d", i + 1);
            csv_error(file, 1, "the header's column %s has no name", where);
            return -1;
        }
        table->names[i] = strdup(field);
        if (!table->names[i]) return fputs("bond: out of memory\n", stderr), -1;
        table->n_columns = i + 1;
        for (int j = 0; j < i; j++)
            if (strcmp(table->names[j], field) == 0) {
                csv_error(file, 1, "column '%s' is named twice in the header", field);
                return -1;
            }
        field = comma ? comma + 1 : field + strlen(field);
    }
    return 0;
}

/* One row of numbers onto the table. 0 or -1 after the message. */
static int read_row(CsvTable *table, char *line, const char *file, long line_number)
{
    if (table->n_rows == table->capacity) {
        size_t grown = table->capacity ? table->capacity * 2 : 256;
        double *bigger = realloc(table->rows, grown * (size_t)table->n_columns * sizeof *bigger);
        if (!bigger) return fputs("bond: out of memory\n", stderr), -1;
        table->rows = bigger, table->capacity = grown;
    }
    double *row = table->rows + table->n_rows * (size_t)table->n_columns;
    char *field = line;
    for (int i = 0; i < table->n_columns; i++) {
        char *comma = strchr(field, ',');
        if (comma) *comma = '\0';
        if (!comma && i + 1 < table->n_columns) {
            char counts[64];
            snprintf(counts, sizeof counts, "%d of the header's %d fields", i + 1,
                     table->n_columns);
            csv_error(file, line_number, "%s", counts);
            return -1;
        }
        char *end;
        errno = 0;
        row[i] = strtod(field, &end);
        if (!*field || *end || field[0] == ' ' || errno == ERANGE || !isfinite(row[i])) {
            char what[160];
            snprintf(what, sizeof what, "column '%.60s': '%.60s' is not a finite number",
                     table->names[i], field);
            csv_error(file, line_number, "%s", what);
            return -1;
        }
        field = comma ? comma + 1 : field + strlen(field);
        if (comma && i + 1 == table->n_columns) {
            char counts[64];
            snprintf(counts, sizeof counts, "more fields than the header's %d", table->n_columns);
            csv_error(file, line_number, "%s", counts);
            return -1;
        }
    }
    table->n_rows++;
    return 0;
}

int csv_table_read(const char *path, CsvTable *table)
{
    const char *file = strcmp(path, "-") == 0 ? "<stdin>" : path;
    FILE *in = strcmp(path, "-") == 0 ? stdin : fopen(path, "r");
    if (!in) {
        fprintf(stderr, "bond: cannot read %s: %s\n", path, strerror(errno));
        return -1;
    }
    char *buffer = NULL;
    size_t capacity = 0;
    int failed = 0, result = 0;
    long line_number = 0;
    char *line;
    while (result == 0 && (line = read_line(in, &buffer, &capacity, &failed))) {
        line_number++;
        if (line_number == 1)
            result = read_header(table, line, file);
        else if (!*line)
            continue; /* a blank line: none that bond simulate writes, harmless */
        else
            result = read_row(table, line, file, line_number);
    }
    if (result == 0 && failed) result = -1, fputs("bond: out of memory\n", stderr);
    if (result == 0 && ferror(in)) result = -1, fprintf(stderr, "bond: cannot read %s\n", file);
    if (result == 0 && line_number == 0)
        result = -1, csv_error(file, 1, "%s", "empty: no header");
    else if (result == 0 && table->n_rows == 0)
        result = -1, csv_error(file, line_number + 1, "%s", "no rows after the header");
    free(buffer);
    if (in != stdin) fclose(in);
    return result;
}
