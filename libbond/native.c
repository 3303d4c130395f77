/* Native kernels (native.h): the expressions of a compiled model as C, compiled by the system
 * compiler into a shared object in a cache directory and loaded with dlopen.
 *
 * The generated C is a straight-line function per kernel: one local per operation node of the
 * DAG (each shared node once, in dependency order), leaves written in place (y[3], t, a hex
 * float), then the outputs, then the finiteness check. A model too big for that gets its
 * kernels from its bound tapes instead (bg_native_build_tapes): the tape's own statements on its
 * scratch array, each run that repeats with constant strides rolled into a loop. Every node or
 * statement maps to the very operation ex_tape_eval performs (expr_eval.c), so that the two agree
 * bit for bit:
 *   - the same libm calls (pow is pow, abs is fabs, min/max are fmin/fmax, neg is unary -);
 *   - -ffp-contract=off: a*b + c must stay two roundings, not become one fused multiply-add;
 *   - -fno-fast-math: no reassociation, no reciprocal tricks, NaN and signed zero honoured;
 *   - -fno-builtin-<f> for the transcendental functions: otherwise gcc folds sin(constant) at
 *     compile time with MPFR (correctly rounded, glibc is not always) and rewrites pow(x, 2.0)
 *     as x*x, each a possible last-bit difference; fmin and fmax too, because gcc takes them
 *     for commutative and may swap the operands, and fmin(+0, -0) returns its second one.
 *     sqrt and fabs stay builtins: exact (or correctly rounded) whoever computes them.
 * Constants are printed as hex floats by hand (printf's %a follows the locale's decimal point).
 * Assumes double arithmetic without excess precision (FLT_EVAL_METHOD 0: x86-64, aarch64).
 *
 * The cache key is an FNV-1a 64 hash of the C text, the compiler command and the machine; the
 * shared object also carries the hash and the text's length, checked after loading, so a stale
 * or foreign file is compiled again rather than trusted. */
#include "native.h"

#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <limits.h>
#include <math.h>
#include <spawn.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/utsname.h>
#include <sys/wait.h>
#include <unistd.h>

#include "emit.h"
#include "internal.h"

extern char **environ; /* for posix_spawnp; POSIX declares it nowhere */

struct BgNative {
    void *handle;
    BgKernelFn *kernels;
    int n_kernels;
    int cache_hit;
    char *path;
};

/* Flags after the compiler words; see the file comment for why each is there.
 * -fno-tree-slp-vectorize only saves a third of the compile time: straight-line code of libm
 * calls gains little from SLP. */
static const char *const compile_flags[] = {
    "-O2", "-fno-fast-math", "-ffp-contract=off", "-fno-builtin-sin", "-fno-builtin-cos",
    "-fno-builtin-tan", "-fno-builtin-asin", "-fno-builtin-acos", "-fno-builtin-atan",
    "-fno-builtin-sinh", "-fno-builtin-cosh", "-fno-builtin-tanh", "-fno-builtin-exp",
    "-fno-builtin-log", "-fno-builtin-pow", "-fno-builtin-atan2", "-fno-builtin-fmin",
    "-fno-builtin-fmax", "-fno-tree-slp-vectorize", "-fPIC", "-shared",
};
#define N_COMPILE_FLAGS ((int)(sizeof compile_flags / sizeof compile_flags[0]))

static void say(char *why, size_t why_size, const char *fmt, ...) BG_PRINTF(3, 4);
static void say(char *why, size_t why_size, const char *fmt, ...)
{
    if (!why || !why_size) return;
    va_list args;
    va_start(args, fmt);
    vsnprintf(why, why_size, fmt, args);
    va_end(args);
}

/* ---- Generating the C text ------------------------------------------------------------------- */

/* A double as a C literal that reads back to the same bits, whatever the locale. */
void bg_c_append_double(BgBuf *buf, double value)
{
    uint64_t bits;
    memcpy(&bits, &value, sizeof bits);
    if (!isfinite(value)) { /* no literal for NaN payloads: rebuild from the bits */
        bg_buf_printf(buf, "bg_bits(0x%016llxULL)", (unsigned long long)bits);
        return;
    }
    int negative = (int)(bits >> 63);
    int biased = (int)((bits >> 52) & 0x7ff);
    unsigned long long mantissa = (unsigned long long)(bits & ((UINT64_C(1) << 52) - 1));
    int lead = biased != 0, exponent = biased ? biased - 1023 : (mantissa ? -1022 : 0);
    bg_buf_printf(buf, "%s0x%d.%013llxp%+d%s", negative ? "(-" : "", lead, mantissa, exponent,
                  negative ? ")" : "");
}

/* The C function name of each operation node: a prefix function call or an infix operator. */
static const char *op_function(int op)
{
    switch (op) {
    case EX_SIN: return "sin";
    case EX_COS: return "cos";
    case EX_TAN: return "tan";
    case EX_ASIN: return "asin";
    case EX_ACOS: return "acos";
    case EX_ATAN: return "atan";
    case EX_SINH: return "sinh";
    case EX_COSH: return "cosh";
    case EX_TANH: return "tanh";
    case EX_EXP: return "exp";
    case EX_LOG: return "log";
    case EX_SQRT: return "sqrt";
    case EX_ABS: return "fabs";
    case EX_POW: return "pow";
    case EX_ATAN2: return "atan2";
    case EX_MIN: return "fmin";
    case EX_MAX: return "fmax";
    case EX_NOT: return "bg_not";
    case EX_LT: return "bg_lt";
    case EX_LE: return "bg_le";
    case EX_GT: return "bg_gt";
    case EX_GE: return "bg_ge";
    case EX_EQ: return "bg_eq";
    case EX_NE: return "bg_ne";
    case EX_AND: return "bg_and";
    case EX_OR: return "bg_or";
    case EX_IF: return "bg_if";
    default: return NULL;
    }
}

static const char *op_infix(int op)
{
    switch (op) {
    case EX_ADD: return "+";
    case EX_SUB: return "-";
    case EX_MUL: return "*";
    case EX_DIV: return "/";
    default: return NULL;
    }
}

typedef struct {
    const ExPool *pool;
    const BgInput *inputs;
    int n_inputs;
    BgBuf *text;
    int *stamp;       /* per pool node: kernel number + 1 once emitted in that kernel */
    int32_t *local;   /* per pool node: its local's number in the current kernel */
    ExNode *stack;
    int stack_capacity;
    long n_statements; /* nodes and outputs over all kernels, against max_statements */
    long max_statements; /* BG_NATIVE_MAX_STATEMENTS for kernels; no limit for bg_c_emitter */
    /* bg_c_emitter's: writes the C of a variable; NULL: inputs[] says (kernels) */
    BgLeafFn leaf;
    void *leaf_user;
    char *why;
    size_t why_size;
} Emitter;

/* A leaf or an emitted node as a C primary expression. */
static void append_operand(Emitter *emit, ExNode node)
{
    ExNodeData data_copy;
    const ExNodeData *data = ex_node(emit->pool, node, &data_copy);
    if (data->op == EX_CONST) {
        bg_c_append_double(emit->text, data->value);
        return;
    }
    if (emit->local[node] >= 0) { /* an operation, or a variable that is a root */
        bg_buf_printf(emit->text, "v%d", (int)emit->local[node]);
        return;
    }
    if (emit->leaf) {
        emit->leaf(emit->leaf_user, emit->text, data->var);
        return;
    }
    const BgInput *input = &emit->inputs[data->var]; /* checked by emit_kernel */
    switch (input->kind) {
    case BG_IN_CONST: bg_c_append_double(emit->text, input->value); break;
    case BG_IN_T: bg_buf_append(emit->text, "t"); break;
    case BG_IN_Y: bg_buf_printf(emit->text, "y[%d]", input->index); break;
    case BG_IN_YP: bg_buf_printf(emit->text, "yp[%d]", input->index); break;
    case BG_IN_P: bg_buf_printf(emit->text, "p[%d]", input->index); break;
    case BG_IN_CJ: bg_buf_append(emit->text, "cj"); break;
    }
}

static int too_large(Emitter *emit)
{
    say(emit->why, emit->why_size, "model too large for native code: over %ld statements",
        emit->max_statements);
    return -1;
}

static int check_leaf(Emitter *emit, const ExNodeData *data)
{
    if (data->op == EX_CONST) return 0;
    if (emit->leaf && data->var >= 0) return 0; /* the leaf function's to say */
    if (data->var < 0 || data->var >= emit->n_inputs) {
        say(emit->why, emit->why_size, "variable %d has no input (%d inputs)", (int)data->var,
            emit->n_inputs);
        return -1;
    }
    const BgInput *input = &emit->inputs[data->var];
    int indexed = input->kind == BG_IN_Y || input->kind == BG_IN_YP || input->kind == BG_IN_P;
    if ((int)input->kind < BG_IN_CONST || (int)input->kind > BG_IN_CJ ||
        (indexed && input->index < 0)) {
        say(emit->why, emit->why_size, "variable %d: bad input (kind %d, index %d)",
            (int)data->var, (int)input->kind, input->index);
        return -1;
    }
    return 0;
}

/* "const double v<local> = <operation>;" for an operation node whose operands are emitted. */
static int emit_operation(Emitter *emit, ExNode node, const ExNodeData *data, int local)
{
    const char *infix = op_infix(data->op), *function = op_function(data->op);
    if (data->op != EX_NEG && !infix && !function) {
        say(emit->why, emit->why_size, "node %d: unknown operation %d", (int)node, (int)data->op);
        return -1;
    }
    emit->local[node] = local;
    bg_buf_printf(emit->text, "    const double v%d = ", local);
    if (data->op == EX_NEG) {
        bg_buf_append(emit->text, "-");
        append_operand(emit, data->a);
    } else if (infix) {
        append_operand(emit, data->a);
        bg_buf_printf(emit->text, " %s ", infix);
        append_operand(emit, data->b);
    } else {
        bg_buf_printf(emit->text, "%s(", function);
        append_operand(emit, data->a);
        if (data->b != EX_NONE) {
            bg_buf_append(emit->text, ", ");
            append_operand(emit, data->b);
        }
        bg_buf_append(emit->text, ")");
    }
    bg_buf_append(emit->text, ";\n");
    return 0;
}

/* Emits the locals of kernel number k for its roots: an iterative post-order walk (a DAG's
 * depth must not be bounded by the C stack), each node once. Leaves are written in place,
 * except that a variable that is a root gets a local: every input is then read before the
 * first output is written, even when out overlaps y. */
static int emit_locals(Emitter *emit, int k, const ExNode *roots, int n_roots)
{
    int n_locals = 0;
    for (int r = 0; r < n_roots; r++) {
        ExNodeData root_copy;
        if (!ex_node(emit->pool, roots[r], &root_copy)) {
            say(emit->why, emit->why_size, "kernel %d: root %d is not a node", k, r);
            return -1;
        }
        int depth = 0;
        emit->stack[depth++] = roots[r];
        while (depth > 0) {
            ExNode node = emit->stack[depth - 1];
            if (emit->stamp[node] == k + 1) {
                depth--;
                continue;
            }
            ExNodeData data_copy;
            const ExNodeData *data = ex_node(emit->pool, node, &data_copy);
            if (data->op == EX_CONST || data->op == EX_VAR) {
                if (check_leaf(emit, data) < 0) return -1;
                emit->local[node] = -1; /* written in place where used */
                emit->stamp[node] = k + 1;
                depth--;
                continue;
            }
            /* operands first: the node stays on the stack and is emitted when met again */
            if (bg_grow(&emit->stack, &emit->stack_capacity, depth + 2, sizeof *emit->stack) < 0) {
                say(emit->why, emit->why_size, "out of memory");
                return -1;
            }
            int pushed = 0;
            if (data->b != EX_NONE && emit->stamp[data->b] != k + 1) {
                emit->stack[depth++] = data->b;
                pushed = 1;
            }
            if (emit->stamp[data->a] != k + 1) {
                emit->stack[depth++] = data->a;
                pushed = 1;
            }
            if (pushed) continue;
            if (++emit->n_statements > emit->max_statements) return too_large(emit);
            if (emit_operation(emit, node, data, n_locals++) < 0) return -1;
            emit->stamp[node] = k + 1;
            depth--;
        }
        ExNodeData root_data;
        const ExNodeData *root = ex_node(emit->pool, roots[r], &root_data);
        if (root->op == EX_VAR && emit->local[roots[r]] < 0) {
            bg_buf_printf(emit->text, "    const double v%d = ", n_locals);
            append_operand(emit, roots[r]);
            bg_buf_append(emit->text, ";\n");
            emit->local[roots[r]] = n_locals++;
        }
    }
    return emit->text->failed ? -1 : 0;
}

static int emit_kernel(Emitter *emit, int k, const BgKernelSpec *spec)
{
    if (spec->n_roots < 0 || (spec->n_roots > 0 && !spec->roots)) {
        say(emit->why, emit->why_size, "kernel %d: bad roots", k);
        return -1;
    }
    if ((emit->n_statements += spec->n_roots) > emit->max_statements) return too_large(emit);
    bg_buf_append(emit->text, "\n/* ");
    for (const char *c = spec->name ? spec->name : ""; *c; c++) { /* a comment, never code */
        char safe = (*c >= 'a' && *c <= 'z') || (*c >= 'A' && *c <= 'Z') ||
                    (*c >= '0' && *c <= '9') || *c == '_' || *c == ' ' || *c == '.'
                        ? *c : '_';
        bg_buf_append_n(emit->text, &safe, 1);
    }
    bg_buf_printf(emit->text, " */\nint bg_kernel_%d(double t, const double *y, const double *yp, "
                  "const double *p, double cj, double *scratch, double *out)\n{\n"
                  "    (void)t; (void)y; (void)yp; (void)p; (void)cj; (void)scratch;\n", k);
    if (emit_locals(emit, k, spec->roots, spec->n_roots) < 0) return -1;
    for (int r = 0; r < spec->n_roots; r++) {
        bg_buf_printf(emit->text, "    out[%d] = ", r);
        append_operand(emit, spec->roots[r]);
        bg_buf_append(emit->text, ";\n");
    }
    bg_buf_printf(emit->text, "    for (int i = 0; i < %d; i++)\n"
                  "        if (!isfinite(out[i])) return i + 1;\n"
                  "    return 0;\n}\n", spec->n_roots);
    return emit->text->failed ? -1 : 0;
}

/* The switched laws' operations, as ex_apply_unary and ex_apply_binary compute them. */
#define SWITCH_HELPERS                                                                        \
    "static inline double bg_not(double x) { return x == 0 ? 1.0 : 0.0; }\n"                 \
    "static inline double bg_lt(double x, double y) { return x < y ? 1.0 : 0.0; }\n"         \
    "static inline double bg_le(double x, double y) { return x <= y ? 1.0 : 0.0; }\n"        \
    "static inline double bg_gt(double x, double y) { return x > y ? 1.0 : 0.0; }\n"         \
    "static inline double bg_ge(double x, double y) { return x >= y ? 1.0 : 0.0; }\n"        \
    "static inline double bg_eq(double x, double y) { return x == y ? 1.0 : 0.0; }\n"        \
    "static inline double bg_ne(double x, double y) { return x != y ? 1.0 : 0.0; }\n"        \
    "static inline double bg_and(double x, double y) { return x != 0 && y != 0 ? 1.0 : 0.0; }\n" \
    "static inline double bg_or(double x, double y) { return x != 0 || y != 0 ? 1.0 : 0.0; }\n" \
    "static inline double bg_if(double c, double x) { return c != 0 ? x : 0.0; }\n"
/* bg_bits: a constant that has no literal (NaN, inf), from its bits. */
#define BITS_HELPER(storage)                                                                  \
    storage " double bg_bits(unsigned long long bits)\n{\n"                                    \
    "    union { unsigned long long bits; double value; } cast = {bits};\n"                  \
    "    return cast.value;\n}\n"

static const char file_head[] =
    "/* libbond native kernels: generated, do not edit (libbond/native.c). */\n"
    "#include <math.h>\n" BITS_HELPER("static") SWITCH_HELPERS;

/* For other generators (export.c): inline, so that a file which uses none of them compiles
 * without warnings. */
static const char helpers[] = BITS_HELPER("static inline") SWITCH_HELPERS;

const char *bg_c_helpers(void)
{
    return helpers;
}

/* The whole C file but its trailer (which records the hash of this text). */
static char *generate(const ExPool *pool, const BgKernelSpec *kernels, int n_kernels,
                      const BgInput *inputs, int n_inputs, char *why, size_t why_size)
{
    size_t pool_size = ex_pool_size(pool);
    BgBuf text = {0};
    Emitter emit = {.pool = pool, .inputs = inputs, .n_inputs = n_inputs, .text = &text,
                    .max_statements = BG_NATIVE_MAX_STATEMENTS, .why = why,
                    .why_size = why_size};
    emit.stamp = bg_calloc(pool_size + 1, sizeof *emit.stamp);
    emit.local = bg_malloc((pool_size + 1) * sizeof *emit.local);
    if (!emit.stamp || !emit.local ||
        bg_grow(&emit.stack, &emit.stack_capacity, 64, sizeof *emit.stack) < 0) {
        say(why, why_size, "out of memory");
        goto fail;
    }
    bg_buf_append(&text, file_head);
    for (int k = 0; k < n_kernels; k++)
        if (emit_kernel(&emit, k, &kernels[k]) < 0) goto fail;
    if (text.failed) goto fail;
    bg_free(emit.stamp);
    bg_free(emit.local);
    bg_free(emit.stack);
    return bg_buf_take(&text);
fail:
    if (text.failed) say(why, why_size, "out of memory");
    bg_free(emit.stamp);
    bg_free(emit.local);
    bg_free(emit.stack);
    bg_free(bg_buf_take(&text));
    return NULL;
}

/* ---- The emitter for other generators (emit.h) ---------------------------------------------- */

struct BgCEmitter {
    Emitter emit;
    int bodies; /* bodies emitted: each its own kernel number for the stamps */
};

BgCEmitter *bg_c_emitter_new(const ExPool *pool, BgLeafFn leaf, void *user, BgBuf *text)
{
    BgCEmitter *emitter = bg_calloc(1, sizeof *emitter);
    if (!emitter) return NULL;
    size_t pool_size = ex_pool_size(pool);
    emitter->emit = (Emitter){.pool = pool, .text = text, .max_statements = LONG_MAX,
                              .leaf = leaf, .leaf_user = user};
    emitter->emit.stamp = bg_calloc(pool_size + 1, sizeof *emitter->emit.stamp);
    emitter->emit.local = bg_malloc((pool_size + 1) * sizeof *emitter->emit.local);
    if (!emitter->emit.stamp || !emitter->emit.local ||
        bg_grow(&emitter->emit.stack, &emitter->emit.stack_capacity, 64,
                sizeof *emitter->emit.stack) < 0) {
        bg_c_emitter_free(emitter);
        return NULL;
    }
    return emitter;
}

int bg_c_emit_locals(BgCEmitter *emitter, const ExNode *roots, int n_roots)
{
    return emit_locals(&emitter->emit, emitter->bodies++, roots, n_roots);
}

void bg_c_emit_operand(BgCEmitter *emitter, ExNode node)
{
    append_operand(&emitter->emit, node);
}

void bg_c_emitter_free(BgCEmitter *emitter)
{
    if (!emitter) return;
    bg_free(emitter->emit.stamp);
    bg_free(emitter->emit.local);
    bg_free(emitter->emit.stack);
    bg_free(emitter);
}

/* ---- Kernels from tapes: the tape's program, with repeating runs rolled into loops ---------- */

/* A statement of a tape kernel as a row of integers: field 0 is its kind (which a run must keep),
 * the others are indices that may grow by a constant step from one period of a run to the next:
 * a read (slot, source, index), an output (index, slot) or an operation (dst, a, b). */
enum { ST_READ = 1, ST_OUT = 2, ST_OP = 16 }; /* ST_OP + the operation */
#define ST_FIELDS 5
#define MAX_PERIOD 64
#define MIN_REPEATS 3 /* a run rolls into a loop from this many periods on */

/* The statements of a bound tape, in the order ex_tape_eval_bound performs them: the reads of
 * the variables, the operations, the outputs. Rows are made when asked for, not stored. */
typedef struct {
    const ExTapeView *view;
    long first, n; /* the statements first .. first + n - 1 */
    int minus;     /* outputs written as yp[i] - root i */
} Statements;

static void get_row(const Statements *st, long i, int64_t *row)
{
    const ExTapeView *view = st->view;
    i += st->first;
    row[4] = 0;
    if (i < view->n_vars) {
        int source = view->var_source[i];
        int scalar = source == BG_SRC_T || source == BG_SRC_CJ;
        row[0] = ST_READ, row[1] = view->n_consts + i, row[2] = source;
        row[3] = scalar ? 0 : view->var_index[i];
        return;
    }
    i -= view->n_vars;
    if (i < view->n_ops) {
        const ExTapeOp *op = &view->ops[i];
        row[0] = ST_OP + op->op, row[1] = op->dst, row[2] = op->a, row[3] = op->b;
        return;
    }
    i -= view->n_ops;
    row[0] = ST_OUT, row[1] = i, row[2] = view->root_slot[i], row[3] = 0;
}

/* The number of whole periods from at on (the first included; 0 if fewer than two) in which row
 * at + m*period + j equals row at + j plus m times the step between the first two periods, in
 * every field. first receives the first two periods' rows. */
static long repeats(const Statements *st, long at, long period, int64_t *first)
{
    if (at + 2 * period > st->n) return 0;
    for (long j = 0; j < 2 * period; j++) get_row(st, at + j, first + j * ST_FIELDS);
    int64_t step[ST_FIELDS * MAX_PERIOD];
    for (long j = 0; j < period * ST_FIELDS; j++) {
        step[j] = first[period * ST_FIELDS + j] - first[j];
        if (j % ST_FIELDS == 0 && step[j] != 0) return 0; /* the kinds must repeat */
    }
    long m = 2;
    for (; at + (m + 1) * period <= st->n; m++) {
        for (long j = 0; j < period; j++) {
            int64_t row[ST_FIELDS];
            get_row(st, at + m * period + j, row);
            for (int f = 0; f < ST_FIELDS; f++)
                if (row[f] != first[j * ST_FIELDS + f] + m * step[j * ST_FIELDS + f]) return m;
        }
    }
    return m;
}

/* "base" or "base + step*m" for field f of statement j in a loop (m the loop counter). */
static void append_index(BgBuf *text, const int64_t *first, const int64_t *next, int f, int looped)
{
    int64_t step = looped ? next[f] - first[f] : 0;
    if (step == 0) bg_buf_printf(text, "%lld", (long long)first[f]);
    else bg_buf_printf(text, "%lld + %lld * m", (long long)first[f], (long long)step);
}

static const char *const source_array[] = {[BG_SRC_Y] = "y", [BG_SRC_YP] = "yp",
                                           [BG_SRC_T] = "&t", [BG_SRC_CJ] = "&cj",
                                           [BG_SRC_P] = "p"};

/* One statement; next is the same statement one period later when looped. */
static void append_statement(BgBuf *text, const int64_t *row, const int64_t *next, int looped,
                             int minus, const char *indent)
{
    bg_buf_append(text, indent);
    int kind = (int)row[0];
    if (kind == ST_READ) {
        bg_buf_append(text, "s[");
        append_index(text, row, next, 1, looped);
        bg_buf_printf(text, "] = (%s)[", source_array[row[2]]);
        append_index(text, row, next, 3, looped);
        bg_buf_append(text, "];\n");
        return;
    }
    if (kind == ST_OUT) {
        bg_buf_append(text, "out[");
        append_index(text, row, next, 1, looped);
        bg_buf_append(text, "] = ");
        if (minus) {
            bg_buf_append(text, "yp[");
            append_index(text, row, next, 1, looped);
            bg_buf_append(text, "] - ");
        }
        bg_buf_append(text, "s[");
        append_index(text, row, next, 2, looped);
        bg_buf_append(text, "];\n");
        return;
    }
    int op = kind - ST_OP;
    const char *infix = op_infix(op), *function = op_function(op);
    bg_buf_append(text, "s[");
    append_index(text, row, next, 1, looped);
    bg_buf_append(text, "] = ");
    if (op == EX_NEG) bg_buf_append(text, "-");
    else if (function) bg_buf_printf(text, "%s(", function);
    bg_buf_append(text, "s[");
    append_index(text, row, next, 2, looped);
    bg_buf_append(text, "]");
    if (infix || ex_op_arity((ExOp)op) == 2) {
        bg_buf_append(text, infix ? " " : ", ");
        if (infix) bg_buf_printf(text, "%s ", infix);
        bg_buf_append(text, "s[");
        append_index(text, row, next, 3, looped);
        bg_buf_append(text, "]");
    }
    if (function) bg_buf_append(text, ")");
    bg_buf_append(text, ";\n");
}

/* Emits the statements, each run found rolled into a loop, and takes what it writes from
 * *budget (a loop counts its body and itself). 0, or -1 past the budget. */
static int emit_rolled(BgBuf *text, const Statements *st, long *budget)
{
    int64_t rows[2 * MAX_PERIOD * ST_FIELDS], best_rows[2 * MAX_PERIOD * ST_FIELDS];
    for (long at = 0; at < st->n;) {
        long best_period = 0, best_count = 0, best_cover = 0;
        unsigned char covered[MAX_PERIOD + 1] = {0}; /* a multiple of a period found */
        for (long period = 1; period <= MAX_PERIOD && at + 2 * period <= st->n; period++) {
            /* a multiple of a period that repeats repeats too, over no more of the rows: not
             * worth walking the run again */
            if (covered[period]) continue;
            long count = repeats(st, at, period, rows);
            if (count < MIN_REPEATS) continue;
            for (long multiple = 2 * period; multiple <= MAX_PERIOD; multiple += period)
                covered[multiple] = 1;
            if (period * count > best_cover) {
                best_period = period;
                best_count = count;
                best_cover = period * count;
                memcpy(best_rows, rows, (size_t)(2 * period * ST_FIELDS) * sizeof *rows);
            }
        }
        if (best_period == 0) {
            int64_t row[ST_FIELDS];
            get_row(st, at, row);
            append_statement(text, row, NULL, 0, st->minus, "    ");
            at++;
            if (--*budget < 0) return -1;
            continue;
        }
        bg_buf_printf(text, "    for (long m = 0; m < %ld; m++) {\n", best_count);
        for (long j = 0; j < best_period; j++)
            append_statement(text, best_rows + j * ST_FIELDS,
                             best_rows + (best_period + j) * ST_FIELDS, 1, st->minus, "        ");
        bg_buf_append(text, "    }\n");
        at += best_cover;
        if ((*budget -= best_period + 1) < 0) return -1;
    }
    return 0;
}

static int too_large_tapes(char *why, size_t why_size)
{
    say(why, why_size, "model too large for native code: over %d statements even with its "
        "repeating runs rolled into loops", BG_NATIVE_MAX_STATEMENTS);
    return -1;
}

static int emit_tape_kernel(BgBuf *text, int k, const ExTape *tape, int subtract, long *budget,
                            char *why, size_t why_size)
{
    ExTapeView view;
    ex_tape_view(tape, &view);
    if (!view.var_source && view.n_vars > 0) {
        say(why, why_size, "tape %d is not bound to the solver's arrays", k);
        return -1;
    }
    for (int i = 0; i < view.n_vars; i++)
        if (view.var_source[i] < BG_SRC_Y || view.var_source[i] > BG_SRC_P) {
            say(why, why_size, "tape %d: variable %d has no source", k, i);
            return -1;
        }
    for (int i = 0; i < view.n_ops; i++)
        if (!op_infix(view.ops[i].op) && !op_function(view.ops[i].op) && view.ops[i].op != EX_NEG) {
            say(why, why_size, "tape %d: unknown operation %d", k, (int)view.ops[i].op);
            return -1;
        }
    if ((*budget -= view.n_consts) < 0) return too_large_tapes(why, why_size);
    bg_buf_printf(text, "\nint bg_kernel_%d(double t, const double *y, const double *yp, "
                  "const double *p, double cj, double *s, double *out)\n{\n"
                  "    (void)t; (void)y; (void)yp; (void)p; (void)cj;\n", k);
    if (view.n_consts > 0) {
        bg_buf_append(text, "    static const double c[] = {");
        for (int i = 0; i < view.n_consts; i++) {
            bg_buf_append(text, i ? ", " : "");
            bg_c_append_double(text, view.consts[i]);
        }
        bg_buf_printf(text, "};\n    for (int i = 0; i < %d; i++) s[i] = c[i];\n", view.n_consts);
    }
    /* the reads and the operations, then the outputs: a kernel asked to subtract writes
     * yp[i] - root i when given a yp, an explicit ODE's residual in the same pass */
    for (int i = 0; i < view.n_vars && subtract; i++)
        if (view.var_source[i] == BG_SRC_YP) {
            say(why, why_size, "tape %d reads y' and cannot subtract it", k);
            return -1;
        }
    Statements body = {&view, 0, (long)view.n_vars + view.n_ops, 0};
    Statements plain = {&view, body.n, view.n_roots, 0}, minus = {&view, body.n, view.n_roots, 1};
    if (emit_rolled(text, &body, budget) < 0) return too_large_tapes(why, why_size);
    if (subtract) {
        bg_buf_append(text, "    if (yp) {\n");
        if (emit_rolled(text, &minus, budget) < 0) return too_large_tapes(why, why_size);
        bg_buf_append(text, "    } else {\n");
    }
    if (emit_rolled(text, &plain, budget) < 0) return too_large_tapes(why, why_size);
    if (subtract) bg_buf_append(text, "    }\n");
    bg_buf_printf(text, "    for (long i = 0; i < %d; i++)\n"
                  "        if (!isfinite(out[i])) return (int)i + 1;\n"
                  "    return 0;\n}\n", view.n_roots);
    return text->failed ? -1 : 0;
}

static char *generate_from_tapes(const ExTape *const *tapes, const int *subtract, int n_tapes,
                                 char *why, size_t why_size)
{
    BgBuf text = {0};
    bg_buf_append(&text, file_head);
    long budget = BG_NATIVE_MAX_STATEMENTS;
    for (int k = 0; k < n_tapes; k++) {
        if (!tapes[k]) {
            say(why, why_size, "tape %d is missing", k);
            bg_free(bg_buf_take(&text));
            return NULL;
        }
        int subtract_k = subtract && subtract[k];
        if (emit_tape_kernel(&text, k, tapes[k], subtract_k, &budget, why, why_size) < 0) {
            bg_free(bg_buf_take(&text));
            return NULL;
        }
    }
    char *result = bg_buf_take(&text);
    if (!result) say(why, why_size, "out of memory");
    return result;
}

/* ---- Cache and compiler ---------------------------------------------------------------------- */

static uint64_t fnv1a(uint64_t hash, const void *bytes, size_t length)
{
    const unsigned char *byte = bytes;
    for (size_t i = 0; i < length; i++) {
        hash ^= byte[i];
        hash *= UINT64_C(0x100000001b3);
    }
    return hash;
}

/* The compiler's words from BG_CC (default "cc"), split on spaces, in one allocation: a NULL-
 * terminated array whose strings live after it. */
static char **compiler_words(int *n_words)
{
    const char *command = getenv("BG_CC");
    if (!command || !*command) command = "cc";
    size_t length = strlen(command);
    int count = 0;
    for (size_t i = 0; i < length; i++)
        if (command[i] != ' ' && (i == 0 || command[i - 1] == ' ')) count++;
    char **words = bg_malloc(((size_t)count + 1) * sizeof *words + length + 1);
    if (!words) return NULL;
    char *copy = (char *)(words + count + 1);
    memcpy(copy, command, length + 1);
    int n = 0;
    for (char *c = copy; *c;) {
        while (*c == ' ') *c++ = '\0';
        if (!*c) break;
        words[n++] = c;
        while (*c && *c != ' ') c++;
    }
    words[n] = NULL;
    *n_words = n;
    return words;
}

/* 1 if program is an executable file: the path itself when it has a '/', else along $PATH.
 * Checked before spawning because a failed exec is not always reported by posix_spawnp (under
 * valgrind, or a glibc without CLONE_VFORK, it becomes a child exiting with 127). */
static int program_exists(const char *program)
{
    if (strchr(program, '/')) return access(program, X_OK) == 0;
    const char *path = getenv("PATH");
    if (!path || !*path) path = "/usr/bin:/bin";
    size_t program_length = strlen(program);
    char candidate[4096];
    for (const char *dir = path;; dir++) {
        const char *end = strchr(dir, ':');
        size_t dir_length = end ? (size_t)(end - dir) : strlen(dir);
        if (dir_length + program_length + 2 <= sizeof candidate) {
            memcpy(candidate, dir_length ? dir : ".", dir_length ? dir_length : 1);
            size_t at = dir_length ? dir_length : 1;
            candidate[at] = '/';
            memcpy(candidate + at + 1, program, program_length + 1);
            struct stat info;
            if (stat(candidate, &info) == 0 && S_ISREG(info.st_mode) &&
                access(candidate, X_OK) == 0)
                return 1;
        }
        if (!end) return 0;
        dir = end;
    }
}

/* Creates path and its missing parents with mode 0700. */
static int make_dirs(char *path)
{
    for (char *c = path + 1; *c; c++) {
        if (*c != '/') continue;
        *c = '\0';
        int failed = mkdir(path, 0700) < 0 && errno != EEXIST;
        *c = '/';
        if (failed) return -1;
    }
    return mkdir(path, 0700) < 0 && errno != EEXIST ? -1 : 0;
}

/* The cache directory (caller frees), created if missing, or NULL with why. We dlopen what is
 * in it, so a directory that someone else could write to is refused. */
static char *cache_dir(char *why, size_t why_size)
{
    const char *dir = getenv("BG_CACHE_DIR"), *xdg = getenv("XDG_CACHE_HOME");
    const char *home = getenv("HOME");
    char *path = dir && *dir ? bg_strdup(dir)
                 : xdg && *xdg ? bg_strprintf("%s/libbond", xdg)
                 : home && *home ? bg_strprintf("%s/.cache/libbond", home)
                 : NULL;
    if (!path) {
        say(why, why_size,
            dir || xdg || home ? "out of memory" : "no cache directory (HOME unset)");
        return NULL;
    }
    struct stat info;
    if (make_dirs(path) < 0 || lstat(path, &info) < 0) {
        say(why, why_size, "cache directory %s: %s", path, strerror(errno));
    } else if (!S_ISDIR(info.st_mode) || info.st_uid != geteuid() || (info.st_mode & 022)) {
        say(why, why_size, "cache directory %s: not a directory of ours closed to others", path);
    } else {
        return path;
    }
    bg_free(path);
    return NULL;
}

int bg_spawn_logged(char *const *argv, const char *log_path, int *status)
{
    posix_spawn_file_actions_t actions;
    *status = -1;
    int spawn_error = posix_spawn_file_actions_init(&actions);
    if (spawn_error) return spawn_error;
    spawn_error = posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
    if (!spawn_error)
        spawn_error = posix_spawn_file_actions_addopen(&actions, 1, log_path,
                                                       O_WRONLY | O_CREAT | O_TRUNC, 0600);
    if (!spawn_error) spawn_error = posix_spawn_file_actions_adddup2(&actions, 1, 2);
    pid_t pid;
    if (!spawn_error) spawn_error = posix_spawnp(&pid, argv[0], &actions, NULL, argv, environ);
    posix_spawn_file_actions_destroy(&actions);
    while (!spawn_error && waitpid(pid, status, 0) < 0) {
        if (errno != EINTR) return errno;
    }
    return spawn_error;
}

/* Runs the compiler on source into output; 0, or -1 with why (the start of its messages). */
static int run_compiler(char **words, int n_words, const char *source, const char *output,
                        const char *log_path, char *why, size_t why_size)
{
    const char *argv_tail[] = {"-x", "c", source, "-x", "none", "-o", output, "-lm"};
    int n_tail = (int)(sizeof argv_tail / sizeof argv_tail[0]);
    char **argv =
        bg_malloc(((size_t)n_words + N_COMPILE_FLAGS + (size_t)n_tail + 1) * sizeof *argv);
    if (!argv) {
        say(why, why_size, "out of memory");
        return -1;
    }
    int argc = 0;
    for (int i = 0; i < n_words; i++) argv[argc++] = words[i];
    for (int i = 0; i < N_COMPILE_FLAGS; i++) argv[argc++] = (char *)compile_flags[i];
    for (int i = 0; i < n_tail; i++) argv[argc++] = (char *)argv_tail[i];
    argv[argc] = NULL;

    int status = -1, spawn_error = bg_spawn_logged(argv, log_path, &status);
    bg_free(argv);
    if (spawn_error) {
        say(why, why_size, "no compiler: cannot run '%s': %s", words[0], strerror(spawn_error));
        return -1;
    }
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return 0;
    char message[512] = "";
    FILE *log = fopen(log_path, "r");
    if (log) {
        size_t got = fread(message, 1, sizeof message - 1, log);
        message[got] = '\0';
        fclose(log);
        for (char *c = message; *c; c++)
            if (*c == '\n') *c = ' ';
    }
    if (WIFEXITED(status))
        say(why, why_size, "compiler '%s' failed (exit %d)%s%s", words[0], WEXITSTATUS(status),
            *message ? ": " : "", message);
    else
        say(why, why_size, "compiler '%s' killed by signal %d", words[0],
            WIFSIGNALED(status) ? WTERMSIG(status) : 0);
    return -1;
}

static int write_all(int fd, const char *text, size_t length)
{
    while (length > 0) {
        ssize_t wrote = write(fd, text, length);
        if (wrote < 0 && errno == EINTR) continue;
        if (wrote <= 0) return -1;
        text += wrote;
        length -= (size_t)wrote;
    }
    return 0;
}

/* Compiles text (with its trailer) into final_path: through temporary files in dir and a rename,
 * so a concurrent reader sees the old file or the whole new one. */
static int compile_into(const char *dir, const char *final_path, const char *text,
                        const char *trailer, char **words, int n_words, char *why, size_t why_size)
{
    char *source = bg_strprintf("%s/tmp-XXXXXX", dir), *output = bg_strprintf("%s/tmp-XXXXXX", dir);
    char *log_path = bg_strprintf("%s/tmp-XXXXXX", dir);
    int source_fd = -1, output_fd = -1, log_fd = -1, result = -1;
    if (!source || !output || !log_path) {
        say(why, why_size, "out of memory");
        goto done;
    }
    if ((source_fd = mkstemp(source)) < 0 || (output_fd = mkstemp(output)) < 0 ||
        (log_fd = mkstemp(log_path)) < 0) {
        say(why, why_size, "cache directory %s: %s", dir, strerror(errno));
        goto done;
    }
    close(output_fd); /* the compiler replaces it; mkstemp only reserved the name */
    output_fd = -1;
    int written = write_all(source_fd, text, strlen(text)) == 0 &&
                  write_all(source_fd, trailer, strlen(trailer)) == 0;
    int closed = close(source_fd) == 0;
    source_fd = -1;
    if (!written || !closed) {
        say(why, why_size, "writing %s: %s", source, strerror(errno));
        goto done;
    }
    if (run_compiler(words, n_words, source, output, log_path, why, why_size) < 0) goto done;
    if (rename(output, final_path) < 0) {
        say(why, why_size, "rename to %s: %s", final_path, strerror(errno));
        goto done;
    }
    result = 0;
done:
    if (source_fd >= 0) close(source_fd);
    if (output_fd >= 0) close(output_fd);
    if (log_fd >= 0) close(log_fd);
    if (source) unlink(source);
    if (output && result < 0) unlink(output);
    if (log_path) unlink(log_path);
    bg_free(source);
    bg_free(output);
    bg_free(log_path);
    return result;
}

/* 1 (why set) when this text has not been seen before: a marker file says it has, for the next
 * build. Also 1 when the marker cannot be made (then the directory is of no use anyway). */
static int first_sight(const char *dir, uint64_t hash, char *why, size_t why_size)
{
    char *marker = bg_strprintf("%s/seen-%016llx", dir, (unsigned long long)hash);
    if (!marker) {
        say(why, why_size, "out of memory");
        return 1;
    }
    int fd = open(marker, O_WRONLY | O_CREAT | O_EXCL, 0600), seen = fd < 0 && errno == EEXIST;
    if (fd >= 0) {
        close(fd);
        say(why, why_size, "first build of these kernels: compiled from the next build on "
                           "(BG_NATIVE=1 compiles at once)");
    } else if (!seen) {
        say(why, why_size, "cache directory %s: %s", dir, strerror(errno));
    }
    bg_free(marker);
    return !seen;
}

static void forget_sight(const char *dir, uint64_t hash)
{
    char *marker = bg_strprintf("%s/seen-%016llx", dir, (unsigned long long)hash);
    if (marker) unlink(marker);
    bg_free(marker);
}

/* Loads path and checks that it is the object of this text; NULL (why set) otherwise. */
static void *load_object(const char *path, uint64_t hash, size_t length, char *why,
                         size_t why_size)
{
    void *handle = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        const char *error = dlerror();
        say(why, why_size, "dlopen: %s", error ? error : path);
        return NULL;
    }
    const unsigned long long *stored_hash = dlsym(handle, "bg_native_hash");
    const unsigned long long *stored_length = dlsym(handle, "bg_native_length");
    if (!stored_hash || !stored_length || *stored_hash != hash || *stored_length != length) {
        say(why, why_size, "%s is not the object of this model", path);
        dlclose(handle);
        return NULL;
    }
    return handle;
}

/* ---- The API ---------------------------------------------------------------------------------- */

/* 1 if BG_NATIVE=0 turns native code off (why says so). */
static int native_disabled(char *why, size_t why_size)
{
    const char *enabled = getenv("BG_NATIVE");
    if (!enabled || strcmp(enabled, "0") != 0) return 0;
    say(why, why_size, "native code disabled (BG_NATIVE=0)");
    return 1;
}

/* 1 if BG_NATIVE=1 asks for a compile on the first build too, not from the second on. */
static int compile_at_once(void)
{
    const char *enabled = getenv("BG_NATIVE");
    return enabled && strcmp(enabled, "1") == 0;
}

/* The cache key of text: the text, the command that compiles it and the machine it runs on. */
static uint64_t cache_key(const char *text, size_t length, char **words, int n_words)
{
    uint64_t hash = fnv1a(UINT64_C(0xcbf29ce484222325), text, length + 1);
    for (int i = 0; i < n_words; i++) hash = fnv1a(hash, words[i], strlen(words[i]) + 1);
    for (int i = 0; i < N_COMPILE_FLAGS; i++)
        hash = fnv1a(hash, compile_flags[i], strlen(compile_flags[i]) + 1);
    struct utsname machine;
    if (uname(&machine) == 0) hash = fnv1a(hash, machine.machine, strlen(machine.machine));
    return hash;
}

/* Loads native->path from the cache, or compiles text (with its trailer) into it first. A
 * miss needs a compiler, and (unless eager) a second sight of the text. 0, or -1 with why. */
static int load_or_compile(BgNative *native, const char *dir, const char *text, size_t length,
                           const char *trailer, uint64_t hash, char **words, int n_words,
                           int eager, char *why, size_t why_size)
{
    if (access(native->path, R_OK) == 0 &&
        (native->handle = load_object(native->path, hash, length, why, why_size))) {
        native->cache_hit = 1;
        return 0;
    }
    if (!eager && first_sight(dir, hash, why, why_size)) return -1;
    if (!program_exists(words[0])) {
        say(why, why_size, "no compiler: %s not found", words[0]);
        return -1;
    }
    if (compile_into(dir, native->path, text, trailer, words, n_words, why, why_size) < 0)
        return -1;
    if (!(native->handle = load_object(native->path, hash, length, why, why_size))) return -1;
    forget_sight(dir, hash);
    return 0;
}

/* The kernels bg_kernel_0 .. bg_kernel_<n_kernels - 1> of the loaded object. 0, or -1 with why. */
static int find_kernels(BgNative *native, char *why, size_t why_size)
{
    for (int k = 0; k < native->n_kernels; k++) {
        char symbol[32];
        snprintf(symbol, sizeof symbol, "bg_kernel_%d", k);
        void *address = dlsym(native->handle, symbol);
        if (!address) {
            say(why, why_size, "%s: no symbol %s", native->path, symbol);
            return -1;
        }
        memcpy(&native->kernels[k], &address, sizeof address); /* object to function pointer */
    }
    return 0;
}

/* Finds the object of text (which it frees) in the cache or compiles it, and loads its
 * n_kernels kernels. */
static BgNative *native_from_text(char *text, int n_kernels, int eager, char *why, size_t why_size)
{
    BgNative *native = NULL;
    char *dir = NULL, *trailer = NULL, **words = NULL;
    int n_words = 0;
    if (!text) goto fail;
    if (!(words = compiler_words(&n_words))) goto nomem;
    if (n_words == 0) {
        say(why, why_size, "no compiler: BG_CC is blank");
        goto fail;
    }
    size_t length = strlen(text);
    uint64_t hash = cache_key(text, length, words, n_words);
    trailer = bg_strprintf("\nconst unsigned long long bg_native_hash = 0x%016llxULL;\n"
                           "const unsigned long long bg_native_length = %lluULL;\n",
                           (unsigned long long)hash, (unsigned long long)length);
    native = bg_calloc(1, sizeof *native);
    if (!trailer || !native) goto nomem;
    native->kernels = bg_calloc((size_t)n_kernels + 1, sizeof *native->kernels);
    if (!native->kernels) goto nomem;
    native->n_kernels = n_kernels;
    if (!(dir = cache_dir(why, why_size))) goto fail;
    native->path = bg_strprintf("%s/kernels-%016llx.so", dir, (unsigned long long)hash);
    if (!native->path) goto nomem;
    if (load_or_compile(native, dir, text, length, trailer, hash, words, n_words, eager, why,
                        why_size) < 0 ||
        find_kernels(native, why, why_size) < 0)
        goto fail;
    say(why, why_size, "%s", "");
    bg_free(text);
    bg_free(dir);
    bg_free(trailer);
    bg_free(words);
    return native;
nomem:
    say(why, why_size, "out of memory");
fail:
    bg_free(text);
    bg_free(dir);
    bg_free(trailer);
    bg_free(words);
    bg_native_free(native);
    return NULL;
}

BgNative *bg_native_build(const ExPool *pool, const BgKernelSpec *kernels, int n_kernels,
                          const BgInput *inputs, int n_inputs, char *why, size_t why_size)
{
    say(why, why_size, "%s", "");
    if (native_disabled(why, why_size)) return NULL;
    if (!pool || n_kernels < 0 || (n_kernels > 0 && !kernels) || n_inputs < 0 ||
        (n_inputs > 0 && !inputs)) {
        say(why, why_size, "bad arguments");
        return NULL;
    }
    return native_from_text(generate(pool, kernels, n_kernels, inputs, n_inputs, why, why_size),
                            n_kernels, compile_at_once(), why, why_size);
}

BgNative *bg_native_build_tapes(const ExTape *const *tapes, const int *subtract, int n_tapes,
                                char *why, size_t why_size)
{
    say(why, why_size, "%s", "");
    if (native_disabled(why, why_size)) return NULL;
    if (n_tapes < 0 || (n_tapes > 0 && !tapes)) {
        say(why, why_size, "bad arguments");
        return NULL;
    }
    return native_from_text(generate_from_tapes(tapes, subtract, n_tapes, why, why_size), n_tapes,
                            compile_at_once(), why, why_size);
}

BgKernelFn bg_native_kernel(const BgNative *native, int k)
{
    return native && k >= 0 && k < native->n_kernels ? native->kernels[k] : NULL;
}

int bg_native_cache_hit(const BgNative *native)
{
    return native ? native->cache_hit : 0;
}

const char *bg_native_path(const BgNative *native)
{
    return native ? native->path : NULL;
}

void bg_native_free(BgNative *native)
{
    if (!native) return;
    if (native->handle) dlclose(native->handle);
    bg_free(native->kernels);
    bg_free(native->path);
    bg_free(native);
}
