/* JSON output: strings escaped as RFC 8259 asks, numbers as the CSV writes them (shortest
 * round trip), non-finite numbers as null (JSON has none). */
#include <stdio.h>

#include "cli.h"
#include "csv.h"

void cli_json_string(FILE *out, const char *text)
{
    fputc('"', out);
    for (const unsigned char *c = (const unsigned char *)(text ? text : ""); *c; c++) {
        if (*c == '"' || *c == '\\') fprintf(out, "\\%c", *c);
        else if (*c == '\n') fputs("\\n", out);
        else if (*c < 0x20) fprintf(out, "\\u%04x", *c);
        else fputc(*c, out);
    }
    fputc('"', out);
}

void cli_json_number(FILE *out, double value)
{
    char number[CSV_NUMBER_MAX];
    if (value != value || value - value != 0) { /* NaN or an infinity */
        fputs("null", out);
        return;
    }
    csv_format_double(number, value);
    fputs(number, out);
}
