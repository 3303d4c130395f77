/* The CSV side of `bond simulate`: the shortest round-trip form of a double, a buffered writer
 * that only ever writes whole rows, and the choice of columns (--columns, --all-columns, the
 * default for very large models). Used by cli/cmd_simulate.c and tested by tests/test_csv.c. */
#ifndef BG_CLI_CSV_H
#define BG_CLI_CSV_H

#include <stddef.h>

/* Room for any number csv_format_double writes, with its NUL ("-2.2250738585072014e-308"). */
enum { CSV_NUMBER_MAX = 32 };

/* Numbers whose decimal exponent is in [-4, CSV_FIXED_BELOW) are written in fixed notation. */
enum { CSV_FIXED_BELOW = 16 };

/* Writes x into out (CSV_NUMBER_MAX bytes) with the digits of "%.*g" at the smallest
 * precision 1..17 whose text strtod reads back as x: 0.3 -> "0.3", 0.1 + 0.2 ->
 * "0.30000000000000004", 100 -> "100", 1e16 -> "1e+16", 1e-5 -> "1e-05", -0.0 -> "-0"; inf
 * and nan as "%g" writes them. Returns the length. Fast: one snprintf and one or two strtod
 * for most numbers (the proof is in csv.c). */
int csv_format_double(char *out, double x);
/* The same by the definition: tries each precision from 1 up. The tests compare the two. */
int csv_format_double_reference(char *out, double x);

/* A buffered writer to a file descriptor. Rows go into one large buffer, which is written out
 * when it is full, when a second has passed since the last write, and at the end; the buffer
 * only ever holds whole rows, so whatever has been written is a valid CSV. */
typedef struct {
    int fd;
    char *buf;
    size_t length, capacity;
    double last_flush; /* seconds, CLOCK_MONOTONIC */
    int write_errno;   /* nonzero once a write failed: later writes are dropped */
} CsvWriter;

/* Returns 0, or -1 when out of memory. */
int csv_writer_init(CsvWriter *writer, int fd);
/* Appends one line: the header (names) when values is NULL, else the numbers. columns picks
 * n_columns entries of names or values. Returns 0, or -1 when a write failed (write_errno). */
int csv_writer_header(CsvWriter *writer, const char *const *names, const int *columns,
                      int n_columns);
int csv_writer_row(CsvWriter *writer, const double *values, const int *columns, int n_columns);
/* Writes out what is buffered. Returns 0 or -1 (write_errno). */
int csv_writer_flush(CsvWriter *writer);
void csv_writer_free(CsvWriter *writer);

/* Above this many columns a model is "very large": without --columns or --all-columns only
 * t, the signals and outputs (or, without any, the first CSV_FEW_STATES states), H and the
 * energy audit are written. */
enum { CSV_LARGE_MODEL = 1000, CSV_FEW_STATES = 10 };

/* The columns after the signals: H, P_supply, P_diss, E_err (bond.h). */
enum { CSV_ENERGY_COLUMNS = 4 };

/* The columns of a model's row: names[0] is "t", names[1 .. n_states] the states, then the
 * signals and outputs, and the last CSV_ENERGY_COLUMNS ones H and the energy audit. */
typedef struct {
    const char *const *names;
    int n_names, n_states;
} CsvColumns;

/* Chooses the columns for the comma-separated fnmatch patterns in patterns (several lists, one
 * per string): "t" first, then for each pattern in turn the columns it matches, in the model's
 * order, each column once. Fills columns (room for n_names) and *n_chosen. Returns 0, or -1:
 * with *no_memory 1 when out of memory, else with the first pattern that matches nothing (or
 * is empty) in bad (NUL-terminated, cut to bad_size). */
int csv_choose_columns(const CsvColumns *model, const char *const *patterns, int n_patterns,
                       int *columns, int *n_chosen, char *bad, size_t bad_size, int *no_memory);
/* The default choice: every column, or for a very large model the reduced set above. */
void csv_default_columns(const CsvColumns *model, int *columns, int *n_chosen);

/* A CSV of numbers read back (bond plot's input, bond sweep --from): a header of distinct
 * names, then rows of finite numbers, as many as the header. */
typedef struct {
    char **names;
    int n_columns;
    double *rows; /* row-major */
    size_t n_rows, capacity;
} CsvTable;

/* Reads the CSV at path ("-": standard input) into *table (zeroed first by the caller). 0, or
 * -1 after the message, at its file:line. Free with csv_table_free either way. */
int csv_table_read(const char *path, CsvTable *table);
void csv_table_free(CsvTable *table);

#endif
