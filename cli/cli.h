/* What the files of the bond command share: messages and diagnostics on stderr, option
 * parsing, stage timings, loading FILE, and the commands that main.c dispatches to (one file
 * each, cmd_NAME.c, with its usage text). Not installed.
 *
 * This is the only part of the toolkit that prints or exits. Diagnostics collected by the
 * library go to stderr as "file:line: error: message [stage]"; results go to stdout or to the
 * -o file. Exit status: 0 success, 1 bad input (the file, the model, a solver failure, an
 * unwritable output), 2 bad usage (unknown option, missing or malformed argument).
 *
 * Returns follow libbond's convention (libbond/internal.h, "Errors: one convention"): a
 * function that can fail returns 0 when it did its work and -1 when it did not, by then with
 * the reason printed; a lookup returns an index (or a pointer) or -1 (NULL); a predicate 0 or
 * 1. Exit statuses are to the CLI what BgStatus is to the library, for the boundary only: main
 * and the commands return one, and so do the few functions named for how a command ends
 * (cli_finish_stdout, cli_print_usage, cli_run_file_command). */
#ifndef BG_CLI_H
#define BG_CLI_H

#include "bond.h"
#include "../render/plugin.h"

enum { CLI_EXIT_OK = 0, CLI_EXIT_INPUT = 1, CLI_EXIT_USAGE = 2 };

#if defined(__GNUC__)
#define CLI_PRINTF(f, a) __attribute__((format(printf, f, a)))
#else
#define CLI_PRINTF(f, a)
#endif

/* ---- The commands (cmd_*.c): argv[0] is the command's name; each returns the exit status */
int cmd_check(int argc, char **argv);
int cmd_equations(int argc, char **argv);
int cmd_simulate(int argc, char **argv);
int cmd_render(int argc, char **argv);
int cmd_schema(int argc, char **argv);
int cmd_equilibrium(int argc, char **argv);
int cmd_linearize(int argc, char **argv);
int cmd_ph(int argc, char **argv);
int cmd_plot(int argc, char **argv);
int cmd_report(int argc, char **argv);
int cmd_export_c(int argc, char **argv);
extern const char cmd_export_c_usage[];
int cmd_export_fmu(int argc, char **argv);
extern const char cmd_export_fmu_usage[];
int cmd_sweep(int argc, char **argv);
extern const char cmd_sweep_usage[];
extern const char cmd_check_usage[], cmd_equations_usage[], cmd_simulate_usage[],
    cmd_render_usage[], cmd_schema_usage[], cmd_equilibrium_usage[], cmd_linearize_usage[],
    cmd_ph_usage[], cmd_plot_usage[], cmd_report_usage[];

/* ---- The render plugin (cmd_render.c) ---- */
/* The render stage (render/plugin.h), opened with dlopen from beside this program, else from
 * the installed plugin directory. NULL after a message when neither loads. */
const BgRenderPlugin *cli_load_render_plugin(void);

/* ---- Messages (output.c) ---- */
/* "bond: ..." on stderr. */
void cli_message(const char *fmt, ...) CLI_PRINTF(1, 2);
/* Reports bad usage of a command ("bond COMMAND: ...", then where its help is). Returns -1:
 * the command then exits CLI_EXIT_USAGE. */
int cli_usage_error(const char *command, const char *fmt, ...) CLI_PRINTF(2, 3);
void cli_print_diags(const BgDiags *diags);
/* Prints the diagnostics; when a stage failed without saying why, says so in general terms. */
void cli_print_failure(const BgDiags *diags, const char *file, const char *what);
/* Flushes stdout and reports a write error (a full disk, a closed pipe) as bad input: returns
 * status, or CLI_EXIT_INPUT after the message. */
int cli_finish_stdout(int status);
/* Prints a command's help on stdout. Returns the exit status (0, or 1 if stdout failed). */
int cli_print_usage(const char *usage);
/* Prints text (from the library) on stdout, ending in a newline, and frees it. Returns 0, or
 * -1 after "out of memory" when text is NULL (the library's way of saying so). */
int cli_print_text(char *text);

/* ---- Option parsing (options.c) ---- */
typedef struct {
    int key;         /* returned by cli_next_option: a letter, or a number from 1000 */
    char short_name; /* 0 if none */
    const char *long_name;
    int takes_value;
} CliOption; /* a command's table of them ends with key 0 */

typedef struct {
    const char *command;
    int argc;
    char **argv;
    int next;          /* index of the next argument */
    int operands_only; /* after "--" */
} CliParser;

/* What cli_next_option returns besides the keys of the table. */
enum { CLI_OPT_END = 0, CLI_OPT_OPERAND = 1 };

/* Returns the key of the next option (its value in *value when it takes one), CLI_OPT_OPERAND
 * with the operand in *value, CLI_OPT_END after the last argument, or -1 after a usage error.
 * Long options take "--name VALUE" or "--name=VALUE"; short ones "-x VALUE" or "-xVALUE". */
int cli_next_option(CliParser *parser, const CliOption *options, const char **value);
/* Parses a whole, finite number (no leading blanks, nothing after it). 0 or -1. */
int cli_parse_number(const char *text, double *number);
/* NAME=VALUE (-p, --init): the value, and the length of the name that starts text. When expr
 * is not NULL, a VALUE that is not a number is an expression (-p Km=2*k): *expr points to it
 * (the library parses it) and *value is 0; else *expr is NULL. Returns 0, or -1 after a usage
 * error. */
int cli_parse_setting(const char *command, const char *option, const char *text,
                      size_t *name_length, double *value, const char **expr);
/* A number option that must be > 0. Returns 0, or -1 after a usage error. */
int cli_parse_positive(const char *command, const char *option, const char *text, double *number);
/* The same within [lo, hi]. */
int cli_parse_bounded(const char *command, const char *option, const char *text, double lo,
                      double hi, double *number);
/* 1 if both paths name one existing file (an -o that would overwrite the model). */
int cli_same_file(const char *a, const char *b);

/* ---- Stage timings and the end of the process (timings.c) ---- */
/* --timings: each stage's wall time, one line per stage reached, "timing STAGE SECONDS s",
 * then "timing total SECONDS s" (from the start of main). */
typedef enum {
    CLI_STAGE_LOAD,
    CLI_STAGE_CAUSALITY,
    CLI_STAGE_EQUATIONS,
    CLI_STAGE_COMPILE,
    CLI_STAGE_SIMULATE, /* the solver, without the time spent writing rows */
    CLI_STAGE_OUTPUT,   /* formatting and writing the results */
    CLI_STAGE_FREE,
    CLI_N_STAGES
} CliStage;

double cli_now_seconds(void); /* CLOCK_MONOTONIC */
void cli_timings_enable(void);
void cli_timing_add(CliStage stage, double seconds);
/* Adds the time since started to stage; returns now, the start of the next stage. */
double cli_stage_done(CliStage stage, double started);
void cli_print_timings(double main_started);
/* Hands the heap freed by a stage back to the system (glibc keeps it otherwise). */
void cli_release_free_memory(void);
/* 1 when the command is to free its graph, system and model before it exits (see timings.c). */
int cli_free_at_exit(void);

/* ---- bond export-c and export-fmu (export_command.c) ---- */
typedef struct {
    const char *path;   /* FILE */
    const char *output; /* -o: the directory or the .fmu; NULL when not given */
    BgExportOptions options;
    const char **inputs; /* the --input IDs, options.inputs */
    int help;            /* -h */
} CliExportArgs;
/* FILE -o OUT [--name NAME] [--input ID]... (and --with-solver when with_solver). 0, or -1 after
 * a usage error (or "out of memory"); free with cli_export_args_free either way. */
int cli_parse_export_args(const char *command, int argc, char **argv, int with_solver,
                          CliExportArgs *args);
void cli_export_args_free(CliExportArgs *args);
/* Loads args->path and exports it to C, then calls write (0, or -1 after its message) with the
 * text; prints the diagnostics and returns the exit status. */
int cli_run_export(const CliExportArgs *args,
                   int (*write)(void *user, const BgExport *exported, BgGraph *graph,
                                BgDiags *diags),
                   void *user);

/* ---- FILE (file_command.c) ---- */
/* Loads path, or standard input when path is "-" (read by the library, in chunks, under its
 * file size cap). NULL with the reasons in diags. */
BgGraph *cli_load_graph(const char *path, BgDiags *diags);
/* path as diagnostics name it: "<stdin>" for "-". */
const char *cli_display_name(const char *path);

/* The arguments of a command that takes FILE and flags only (check, equations). */
typedef struct {
    const char *path;
    int latex;    /* --latex */
    int numeric;  /* --numeric */
    int no_greek; /* --no-greek */
    int help;     /* -h: print the help, do nothing else */
} CliFileArgs;

/* Parses them with options, whose keys are 'h' (--help), 'L' (--latex), 'N' (--numeric),
 * 'G' (--no-greek) and 'M' (--timings, which calls cli_timings_enable). Returns 0, or -1 after a usage error. */
int cli_parse_file_args(int argc, char **argv, const CliOption *options, CliFileArgs *args);

/* What check and equations make from FILE, for cli_run_file_command to free at the end. */
typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;     /* NULL unless the command builds the equations */
    double stage_started; /* when the stage now running began (for cli_stage_done) */
} CliFileRun;

/* The stages a command runs on the loaded graph, printing its results on stdout. Returns 0, or
 * -1 when the command failed (the reasons in run->diags, or printed). */
typedef int (*CliFileStages)(CliFileRun *run, const CliFileArgs *args);

/* The whole of check and equations after their arguments: loads the file, runs stages on the
 * graph, prints the diagnostics (and "FILE: WHAT failed" when a stage failed without saying
 * why), flushes stdout and frees. Returns the exit status: 1 when anything failed or any
 * error was reported. */
int cli_run_file_command(const CliFileArgs *args, const char *what, CliFileStages stages);

/* ---- JSON output (json.c) ---- */
void cli_json_string(FILE *out, const char *text); /* quoted and escaped; NULL as "" */
void cli_json_number(FILE *out, double value);     /* shortest round trip; null if not finite */

/* ---- Commands on a compiled model: equilibrium, linearize (model_command.c) ---- */
typedef struct {
    const char *path;
    BgSetting *params, *inits; /* -p and --init, names cut in the arguments themselves */
    const char **param_exprs;  /* per -p: its expression, or NULL for a number */
    int n_params, n_inits;
    double t;        /* --at-time: the sources' time */
    int equilibrium; /* --equilibrium, where the command takes it */
    int help;
} CliModelArgs;
/* Parses FILE, -p, --init, --at-time, -h (and --equilibrium when with_equilibrium). Returns 0,
 * or -1 after the message; free with cli_model_args_free either way. */
int cli_parse_model_args(const char *command, int argc, char **argv, int with_equilibrium,
                         CliModelArgs *args);
/* The same with a command's own options (keys from 2000, the table ending with key 0): each
 * goes to on_extra, which returns 0, or -1 after a usage error. */
typedef int (*CliExtraOptionFn)(void *user, int key, const char *value);
int cli_parse_model_args_with(const char *command, int argc, char **argv, int with_equilibrium,
                              const CliOption *extra, CliExtraOptionFn on_extra, void *user,
                              CliModelArgs *args);
void cli_model_args_free(CliModelArgs *args);
typedef struct {
    BgDiags *diags;
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
} CliModel;
/* Loads, builds and compiles FILE with the settings. 0, or -1 (the reasons in model->diags). */
int cli_compile_model(const CliModelArgs *args, CliModel *model);
/* Prints the diagnostics, flushes stdout and frees: the exit status (1 after any error). */
int cli_end_model(CliModel *model, int exit_status);

#endif
