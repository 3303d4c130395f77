/* bond export-fmu FILE -o MODEL.fmu: the model as an FMI 2.0 FMU for Model Exchange and
 * Co-Simulation. bond export-c's C (libbond/export.c) computes the model; fmu/fmu_runtime.c
 * (built into this program as text, with fmu/fmi2.h) answers the standard's calls on it;
 * fmu/describe.c writes modelDescription.xml. The C compiler (cc, or BG_CC) builds
 * binaries/linux64/MODEL.so at export time, SUNDIALS's IDA linked statically into it; libzip
 * writes the archive. */
#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <dlfcn.h>
#include <zip.h>

#include "../fmu/describe.h"
#include "../libbond/native.h"
#include "cli.h"
#include "fmu_assets.h" /* fmu_asset_fmi2_h, fmu_asset_runtime_c (the Makefile) */


const char cmd_export_fmu_usage[] =
    "Usage: bond export-fmu FILE -o MODEL.fmu [--name NAME] [--input ID]...\n"
    "\n"
    "Writes the model as an FMI 2.0 FMU, for Model Exchange and Co-Simulation in one file:\n"
    "modelDescription.xml (the states, their derivatives, the parameters, the inputs, the\n"
    "outputs and H as scalar variables), binaries/linux64/MODEL.so and the sources under\n"
    "sources/ (bond export-c's MODEL.c and MODEL.h, and the FMI runtime). Co-Simulation\n"
    "integrates with IDA inside the FMU; Model Exchange gives the states, the derivatives\n"
    "and their directional derivatives from the symbolic Jacobian. Value references: the\n"
    "states from 0, then the derivatives, the parameters, the inputs, the outputs, H.\n"
    "Exporting needs a C compiler (cc, or the command in BG_CC) and SUNDIALS's static\n"
    "libraries (Debian: libsundials-dev). A DAE (derivative causality, an algebraic loop)\n"
    "exports too: Co-Simulation integrates its residual with IDA, Model Exchange's states\n"
    "are its differential unknowns (the algebraic equations solved by Newton's method in\n"
    "each fmi2GetDerivatives) and its algebraic unknowns are local variables after H.\n"
    "Switched laws are evaluated as written (no event indicators).\n"
    "\n"
    "Options:\n"
    "  -o, --output FILE  the FMU to write (its name ends in .fmu; overwritten)\n"
    "      --name NAME    the modelIdentifier, the prefix of the model's C names (a C\n"
    "                     identifier; default: the model's name made one)\n"
    "      --input ID     the source element ID (Se, Sf, MSe, MSf) becomes an input: the\n"
    "                     FMU's variable ID is added to its value (repeatable)\n"
    "  -h, --help         show this help\n"
    "\n"
    "Exit status: 0 success, 1 bad input, no compiler or a file that cannot be written,\n"
    "2 bad usage.\n";


/* ---- The build directory ---- */

typedef struct {
    char root[4096];
    char *paths[16]; /* made under root, removed in reverse order */
    int n_paths;
} BuildDir;

static char *join(const char *a, const char *b)
{
    size_t size = strlen(a) + strlen(b) + 2;
    char *path = malloc(size);
    if (path) snprintf(path, size, "%s/%s", a, b);
    return path;
}

/* root/relative, remembered for cleaning up. NULL after the message. */
static char *build_path(BuildDir *dir, const char *relative)
{
    char *path = join(dir->root, relative);
    if (!path || dir->n_paths == (int)(sizeof dir->paths / sizeof dir->paths[0])) {
        free(path);
        cli_message("out of memory");
        return NULL;
    }
    dir->paths[dir->n_paths++] = path;
    return path;
}

static int make_subdir(BuildDir *dir, const char *relative)
{
    char *path = build_path(dir, relative);
    if (!path) return -1;
    if (mkdir(path, 0700) == 0) return 0;
    cli_message("cannot make %s: %s", path, strerror(errno));
    return -1;
}

static int write_text(BuildDir *dir, const char *relative, const char *text)
{
    char *path = build_path(dir, relative);
    if (!path) return -1;
    FILE *file = fopen(path, "w");
    int failed = !file;
    if (file) {
        size_t length = strlen(text);
        failed = fwrite(text, 1, length, file) != length;
        failed |= fclose(file) != 0;
    }
    if (failed) cli_message("cannot write %s: %s", path, strerror(errno));
    return failed ? -1 : 0;
}

static void remove_build_dir(BuildDir *dir)
{
    for (int i = dir->n_paths - 1; i >= 0; i--) { /* files, then their directories */
        remove(dir->paths[i]);
        free(dir->paths[i]);
    }
    dir->n_paths = 0;
    if (dir->root[0]) rmdir(dir->root);
}

/* ---- The compiler ---- */

/* The compiler's words: BG_CC split on spaces, or "cc" (as libbond/native.c reads it). */
static int compiler_words(char *copy, size_t size, char **words, int max_words)
{
    const char *command = getenv("BG_CC");
    if (!command || !*command) command = "cc";
    snprintf(copy, size, "%s", command);
    int n = 0;
    for (char *c = copy; *c && n < max_words;) {
        while (*c == ' ') *c++ = '\0';
        if (!*c) break;
        words[n++] = c;
        while (*c && *c != ' ') c++;
    }
    return n;
}

/* Builds binaries/linux64/MODEL.so from the sources. 0, or -1 after the message (with the
 * start of the compiler's). */
static int build_binary(BuildDir *dir, const char *model)
{
    char relative[512];
    snprintf(relative, sizeof relative, "sources/%s.c", model);
    char *model_c = join(dir->root, relative);
    snprintf(relative, sizeof relative, "binaries/linux64/%s.so", model);
    char *so = build_path(dir, relative);
    char *runtime_c = join(dir->root, "sources/fmu_runtime.c");
    char *include = join(dir->root, "sources");
    char *log_path = build_path(dir, "build.log");
    char include_flag[4200];
    if (!model_c || !so || !runtime_c || !include || !log_path) {
        free(model_c);
        free(runtime_c);
        free(include);
        if (so && log_path) cli_message("out of memory"); /* else build_path said so */
        return -1;
    }
    snprintf(include_flag, sizeof include_flag, "-I%s", include);
    char command[1024];
    char *argv[64];
    int argc = compiler_words(command, sizeof command, argv, 16);
    if (argc == 0) {
        cli_message("no compiler: BG_CC is blank");
        free(model_c);
        free(runtime_c);
        free(include);
        return -1;
    }
    /* -fvisibility=hidden and --exclude-libs: the .so exports the fmi2 functions only, so
     * two FMUs in one process never bind each other's model or SUNDIALS symbols */
    const char *flags[] = {"-std=c99", "-D_POSIX_C_SOURCE=200809L", "-O2", "-ffp-contract=off",
                           "-fPIC", "-shared", "-fvisibility=hidden", include_flag, runtime_c,
                           model_c, "-o", so, "-Wl,--no-undefined", "-Wl,--exclude-libs,ALL",
                           "-l:libsundials_ida.a", "-l:libsundials_sunlinsoldense.a",
                           "-l:libsundials_sunmatrixdense.a", "-l:libsundials_nvecserial.a",
                           "-lm", NULL};
    for (int i = 0; flags[i]; i++) argv[argc++] = (char *)flags[i];
    argv[argc] = NULL;

    int status = -1, spawn_error = bg_spawn_logged(argv, log_path, &status);
    free(model_c);
    free(runtime_c);
    free(include);
    if (spawn_error) {
        cli_message("no compiler: cannot run '%s': %s (bond export-fmu needs a C compiler: cc, "
                    "or BG_CC)", argv[0], strerror(spawn_error));
        return -1;
    }
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return 0;
    char message[2048] = "";
    FILE *log = fopen(log_path, "r");
    if (log) {
        size_t got = fread(message, 1, sizeof message - 1, log);
        message[got] = '\0';
        fclose(log);
    }
    int exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
    cli_message("compiler '%s' failed building %s.so (exit %d; the static SUNDIALS libraries "
                "are in Debian's libsundials-dev)%s%s", argv[0], model, exit_code,
                *message ? ":\n" : "", message);
    return -1;
}

/* ---- The archive ---- */

/* libzip's calls, looked up when an FMU is written. Linked into bond, libzip brought
 * libcrypto into the start of every command (2 MiB more of every run's RSS, bench's Fig. 4
 * 4.5 -> 7.0 MiB) for the one command that zips. */
typedef struct {
    void *handle;
    zip_t *(*open)(const char *, int, int *);
    zip_source_t *(*source_buffer)(zip_t *, const void *, zip_uint64_t, int);
    zip_source_t *(*source_file)(zip_t *, const char *, zip_uint64_t, zip_int64_t);
    void (*source_free)(zip_source_t *);
    zip_int64_t (*file_add)(zip_t *, const char *, zip_source_t *, zip_flags_t);
    zip_int64_t (*dir_add)(zip_t *, const char *, zip_flags_t);
    int (*close)(zip_t *);
    void (*discard)(zip_t *);
    const char *(*strerror)(zip_t *);
    void (*error_init_with_code)(zip_error_t *, int);
    const char *(*error_strerror)(zip_error_t *);
    void (*error_fini)(zip_error_t *);
} Zip;

/* The library by its soname (Debian's libzip4; libzip-dev's libzip.so as a fallback). 0, or -1
 * after the message. */
static int zip_load(Zip *z)
{
    memset(z, 0, sizeof *z);
    z->handle = dlopen("libzip.so.4", RTLD_NOW | RTLD_LOCAL);
    if (!z->handle) z->handle = dlopen("libzip.so", RTLD_NOW | RTLD_LOCAL);
    if (!z->handle) {
        cli_message("cannot write an FMU: libzip does not load (%s); Debian: libzip4",
                    dlerror());
        return -1;
    }
    static const char *const names[] = {"zip_open", "zip_source_buffer", "zip_source_file",
                                        "zip_source_free", "zip_file_add", "zip_dir_add",
                                        "zip_close", "zip_discard", "zip_strerror",
                                        "zip_error_init_with_code", "zip_error_strerror",
                                        "zip_error_fini"};
    void **slots[] = {(void **)&z->open,          (void **)&z->source_buffer,
                      (void **)&z->source_file,   (void **)&z->source_free,
                      (void **)&z->file_add,      (void **)&z->dir_add,
                      (void **)&z->close,         (void **)&z->discard,
                      (void **)&z->strerror,      (void **)&z->error_init_with_code,
                      (void **)&z->error_strerror, (void **)&z->error_fini};
    for (size_t i = 0; i < sizeof names / sizeof names[0]; i++)
        if (!(*slots[i] = dlsym(z->handle, names[i]))) {
            cli_message("cannot write an FMU: libzip has no %s", names[i]);
            dlclose(z->handle);
            return -1;
        }
    return 0;
}

static int zip_text(const Zip *z, zip_t *archive, const char *name, const char *text)
{
    zip_source_t *source = z->source_buffer(archive, text, strlen(text), 0);
    if (!source) return -1;
    if (z->file_add(archive, name, source, ZIP_FL_OVERWRITE | ZIP_FL_ENC_UTF_8) < 0) {
        z->source_free(source);
        return -1;
    }
    return 0;
}

/* The entries of the FMU into archive. 0, or -1. */
static int zip_entries(const Zip *z, zip_t *archive, const char *model, const char *description,
                       const char *const *source_names, const char *const *source_texts,
                       int n_sources, const char *so_path)
{
    char name[512];
    if (zip_text(z, archive, "modelDescription.xml", description) < 0 ||
        z->dir_add(archive, "binaries/", ZIP_FL_ENC_UTF_8) < 0 ||
        z->dir_add(archive, "binaries/linux64/", ZIP_FL_ENC_UTF_8) < 0 ||
        z->dir_add(archive, "sources/", ZIP_FL_ENC_UTF_8) < 0 ||
        z->dir_add(archive, "resources/", ZIP_FL_ENC_UTF_8) < 0)
        return -1;
    snprintf(name, sizeof name, "binaries/linux64/%s.so", model);
    zip_source_t *so = z->source_file(archive, so_path, 0, -1);
    if (!so) return -1;
    if (z->file_add(archive, name, so, ZIP_FL_ENC_UTF_8) < 0) {
        z->source_free(so);
        return -1;
    }
    for (int i = 0; i < n_sources; i++) {
        snprintf(name, sizeof name, "sources/%s", source_names[i]);
        if (zip_text(z, archive, name, source_texts[i]) < 0) return -1;
    }
    return 0;
}

/* The FMU at path: modelDescription.xml, the binary, the sources. 0, or -1 after the message. */
static int write_archive(const char *path, const char *model, const char *description,
                         const char *const *source_names, const char *const *source_texts,
                         int n_sources, const char *so_path)
{
    Zip z;
    if (zip_load(&z) < 0) return -1;
    int error = 0, result = -1;
    zip_t *archive = z.open(path, ZIP_CREATE | ZIP_TRUNCATE, &error);
    if (!archive) {
        zip_error_t why;
        z.error_init_with_code(&why, error);
        cli_message("cannot write %s: %s", path, z.error_strerror(&why));
        z.error_fini(&why);
    } else if (zip_entries(&z, archive, model, description, source_names, source_texts, n_sources,
                           so_path) < 0 ||
               z.close(archive) < 0) {
        cli_message("cannot write %s: %s", path, z.strerror(archive));
        z.discard(archive);
    } else {
        result = 0;
    }
    dlclose(z.handle);
    return result;
}

/* ---- The command ---- */

static int ends_with(const char *text, const char *suffix)
{
    size_t n = strlen(text), m = strlen(suffix);
    return n >= m && strcmp(text + n - m, suffix) == 0;
}

/* Everything after the graph is loaded and exported to C. 0, or -1 after the message. */
static int pack(const char *out_path, const BgExport *exported, BgGraph *graph, BgDiags *diags)
{
    BgSystem *system = bg_system_build(graph, diags);
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    if (!model) {
        bg_system_free(system);
        return -1;
    }
    FmuModel fmu;
    char why[512] = "";
    char *description = NULL, *model_header = NULL;
    BuildDir dir = {.root = ""};
    int status = -1;
    if (fmu_model_read(&fmu, exported, graph, model, why, sizeof why) < 0) {
        cli_message("%s: %s", exported->name, why);
        goto done;
    }
    char tool[64];
    snprintf(tool, sizeof tool, "libbond %s (bond export-fmu)", BG_VERSION);
    description = fmu_model_description(&fmu, exported->source, tool);
    model_header = description ? fmu_model_header(&fmu) : NULL;
    if (!model_header) {
        cli_message("out of memory");
        goto done;
    }
    const char *tmp = getenv("TMPDIR");
    snprintf(dir.root, sizeof dir.root, "%s/bond-fmu-XXXXXX", tmp && *tmp ? tmp : "/tmp");
    if (!mkdtemp(dir.root)) {
        cli_message("cannot make a build directory %s: %s", dir.root, strerror(errno));
        dir.root[0] = '\0';
        goto done;
    }
    char model_h[300], model_c[300];
    snprintf(model_h, sizeof model_h, "%s.h", fmu.name);
    snprintf(model_c, sizeof model_c, "%s.c", fmu.name);
    const char *names[] = {"fmi2.h", "fmu_runtime.c", "fmu_model.h", model_h, model_c};
    const char *texts[] = {fmu_asset_fmi2_h, fmu_asset_runtime_c, model_header, exported->header,
                           exported->source};
    int n_sources = (int)(sizeof names / sizeof names[0]);
    char relative[400];
    if (make_subdir(&dir, "sources") < 0 || make_subdir(&dir, "binaries") < 0 ||
        make_subdir(&dir, "binaries/linux64") < 0)
        goto done;
    for (int i = 0; i < n_sources; i++) {
        snprintf(relative, sizeof relative, "sources/%s", names[i]);
        if (write_text(&dir, relative, texts[i]) < 0) goto done;
    }
    if (build_binary(&dir, fmu.name) < 0) goto done;
    char so_path[sizeof dir.root + 300];
    snprintf(so_path, sizeof so_path, "%s/binaries/linux64/%s.so", dir.root, fmu.name);
    if (write_archive(out_path, fmu.name, description, names, texts, n_sources, so_path) < 0)
        goto done;
    status = 0;
done:
    remove_build_dir(&dir);
    free(description);
    free(model_header);
    fmu_model_clear(&fmu);
    bg_model_free(model);
    bg_system_free(system);
    return status;
}

static int pack_into(void *user, const BgExport *exported, BgGraph *graph, BgDiags *diags)
{
    return pack(user, exported, graph, diags);
}

int cmd_export_fmu(int argc, char **argv)
{
    CliExportArgs args;
    int status = CLI_EXIT_USAGE;
    if (cli_parse_export_args("export-fmu", argc, argv, 0, &args) < 0) goto done;
    if (args.help) {
        status = cli_print_usage(cmd_export_fmu_usage);
        goto done;
    }
    const char *missing = !args.output ? "no -o MODEL.fmu given"
                          : !ends_with(args.output, ".fmu") ? "the FMU's name must end in .fmu"
                                                            : NULL;
    if (missing) {
        cli_usage_error("export-fmu", "%s", missing);
        goto done;
    }
    if (cli_same_file(args.path, args.output)) {
        cli_usage_error("export-fmu", "-o %s would overwrite the model", args.output);
        goto done;
    }
    status = cli_run_export(&args, pack_into, (void *)args.output);
done:
    cli_export_args_free(&args);
    return status;
}
