/* Native kernels: the model's expressions as generated C, compiled by the system compiler into
 * a shared object, loaded with dlopen and cached under a hash of their text, the compiler
 * command and the machine. Internal, not installed.
 *
 * The tape (ExTape) stays the reference and the fallback: bg_native_build returns NULL whenever
 * native code is unavailable, and the caller keeps evaluating its tapes. When it does build, a
 * kernel returns the same doubles as ex_tape_eval on the same roots, bit for bit (NaNs aside:
 * a NaN's sign and payload are not fixed by IEEE 754, so "NaN" is all that is promised). For
 * that the generated C calls the same libm functions the tape calls, one rounded operation per
 * node, compiled with -ffp-contract=off (no fused multiply-add) and with the libm functions
 * opaque to the compiler (no compile-time folding with another libm, no pow(x, 2) -> x*x).
 *
 * Kernels not in the cache are compiled the second time the same text is built, not the first
 * (a marker file in the cache remembers the first): a compile costs 0.1-0.3 s, which a model
 * built once and run briefly never earns back (a parameter sweep of folded models folds new
 * constants into every text; the random-graph tests build 800 models), while a model run
 * again (the CLI on one file) gets native code from its second run on. A model compiled with
 * runtime parameters reads them from p[]: one text, one compile, for every value of a sweep.
 *
 * Environment:
 *   BG_NATIVE=0    disables native code (bg_native_build returns NULL)
 *   BG_NATIVE=1    compiles on the first build too
 *   BG_CC          the compiler command, split on spaces (no shell quoting); default "cc"
 *   BG_CACHE_DIR   the cache directory; else $XDG_CACHE_HOME/libbond, else $HOME/.cache/libbond.
 *                  Created 0700 when missing; refused when not ours or writable by others.
 *
 * The compiler runs through posix_spawnp with its output captured (the library never prints).
 * A shared object is written under a temporary name and renamed into place, so a concurrent
 * process never loads a half-written file. */
#ifndef BG_NATIVE_H
#define BG_NATIVE_H

#include <stddef.h>

#include "expr.h"

/* Runs argv (argv[0] looked up on PATH) with standard input from /dev/null and its output and
 * errors into log_path (created 0600 or truncated), and waits for it: 0 with its wait status
 * in *status, or the errno of what failed to start it. For native.c's compiler and bond
 * export-fmu's. */
int bg_spawn_logged(char *const *argv, const char *log_path, int *status);

/* Above this many statements (operation nodes plus outputs, summed over the kernels; a node
 * shared by two kernels counts twice) bg_native_build declines, and so does
 * bg_native_build_tapes counting a rolled loop as its body plus one (and each constant as
 * one). gcc -O2 is superlinear in the length of a function, in its stores above all (alias
 * walking, dead-store elimination, CSE): measured on gcc 12, x86-64, a 2-state-per-stage
 * chain's rates and Jacobian take 0.5 s of compiler time at 1,400 statements, 2.8 s at 4,200,
 * 5.4 s at 7,000 and 15 s at 14,000. At 5,000 the one-time cost (the object is cached) stays a
 * few seconds. */
#define BG_NATIVE_MAX_STATEMENTS 5000

/* Where a variable of the expressions comes from when a kernel runs. */
typedef enum { BG_IN_CONST, BG_IN_T, BG_IN_Y, BG_IN_YP, BG_IN_P, BG_IN_CJ } BgInputKind;
/* Per variable: kind, index into y, yp or p (Y, YP, P), value (CONST; compiled in). */
typedef struct {
    BgInputKind kind;
    int index;
    double value;
} BgInput;

/* out[i] = root i. Returns 0 when every output is finite, else 1 + the index of the first
 * non-finite output (all outputs are written either way). Allocates nothing. Pointers a kernel
 * does not read (e.g. yp for a kernel without YP inputs) may be NULL. out may overlap y, yp or
 * p: every input is read before the first output is written. scratch is for a kernel made from
 * a tape (bg_native_build_tapes): ex_tape_n_scratch doubles of its tape; others ignore it. */
typedef int (*BgKernelFn)(double t, const double *y, const double *yp, const double *p,
                          double cj, double *scratch, double *out);

/* One kernel: its roots, in output order. name is only a comment in the generated C. */
typedef struct {
    const char *name;
    const ExNode *roots;
    int n_roots;
} BgKernelSpec;

typedef struct BgNative BgNative;

/* Generates one C file holding every kernel (variable v of the expressions read as inputs[v]),
 * compiles it into a shared object in the cache, or finds it there, and loads it. Returns the
 * loaded kernels (free with bg_native_free), or NULL with the reason in why (a caller buffer of
 * why_size bytes; why may be NULL) when native code is unavailable: BG_NATIVE=0, no compiler,
 * a compile error, over BG_NATIVE_MAX_STATEMENTS, a variable outside inputs, no usable cache
 * directory, out of memory. */
BgNative *bg_native_build(const ExPool *pool, const BgKernelSpec *kernels, int n_kernels,
                          const BgInput *inputs, int n_inputs, char *why, size_t why_size);
/* The same from bound tapes (ex_tape_bind, sources in BgSource order), for models too large
 * for a statement per node: the C keeps the tape's scratch layout and rolls each run of
 * operations, reads and writes that repeats with constant strides (the stages of a chain) into
 * a loop, so its length follows the variety of the model rather than its size. A kernel gives
 * the bits ex_tape_eval_bound gives on its tape (same operations in the same order, compiled as
 * above). Kernel k with subtract[k] set (subtract may be NULL: none), whose tape must then read
 * no y', takes a non-NULL yp as what to subtract: out[i] = yp[i] - root i, an explicit ODE's
 * residual in one pass, as ex_tape_eval_bound with minus.
 * Declines like bg_native_build, and when a tape is not bound. */
BgNative *bg_native_build_tapes(const ExTape *const *tapes, const int *subtract, int n_tapes,
                                char *why, size_t why_size);
/* Kernel k (in the order given to bg_native_build); NULL when k is out of range. */
BgKernelFn bg_native_kernel(const BgNative *native, int k);
/* 1 if the shared object came from the cache without running the compiler. */
int bg_native_cache_hit(const BgNative *native);
/* The shared object's path (owned by native). */
const char *bg_native_path(const BgNative *native);
/* Unloads the shared object (the cached file stays); NULL does nothing. */
void bg_native_free(BgNative *native);

#endif
