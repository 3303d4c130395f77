/* libbond — bond-graph modeling toolkit: the public interface.
 *
 * The data flow is the interface:
 *   bg_graph_load()            XML file        -> BgGraph (editable, every object keeps file:line)
 *   bg_graph_assign_causality() BgGraph         -> strokes on every bond + diagnostics
 *   bg_system_build()          causal BgGraph  -> BgSystem (symbolic equations)
 *   bg_model_compile()         BgSystem + numbers -> BgModel (read-only, evaluable)
 *   bg_model_compile_runtime() the same, its parameters changed later by bg_model_set_param()
 *   bg_simulate()              BgModel         -> rows (t, states, signals, H) through a callback
 *
 * Errors are values: every stage returns NULL or a status and appends diagnostics
 * ("file:line: error: message") to a BgDiags list the caller owns. The library never prints,
 * exits or aborts. Every _free(NULL) does nothing.
 */
#ifndef BOND_H
#define BOND_H

#include <stddef.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif

#define BG_VERSION "0.1.0"

/* ---- Status codes: one list, enum and messages together ----------------------------------- */
#define BG_STATUS_LIST(X)                                                        \
    X(BG_OK, "ok")                                                               \
    X(BG_ERR_NOMEM, "out of memory")                                             \
    X(BG_ERR_IO, "cannot read or write file")                                    \
    X(BG_ERR_XML, "malformed XML")                                               \
    X(BG_ERR_SCHEMA, "not a valid bond-graph file")                              \
    X(BG_ERR_NAME, "unknown or duplicate name")                                  \
    X(BG_ERR_EXPR, "bad expression")                                             \
    X(BG_ERR_GRAPH, "ill-formed graph")                                          \
    X(BG_ERR_CAUSALITY, "causal conflict")                                       \
    X(BG_ERR_DERIVATIVE, "derivative causality")                                 \
    X(BG_ERR_ALGEBRAIC, "algebraic loop")                                        \
    X(BG_ERR_EVAL, "numeric evaluation failed")                                  \
    X(BG_ERR_SOLVER, "solver failure")                                           \
    X(BG_ERR_RENDER, "rendering failed")                                         \
    X(BG_ERR_USAGE, "bad argument")                                              \
    X(BG_ERR_STOPPED, "stopped by caller")                                       \
    X(BG_ERR_UNITS, "inconsistent units")

typedef enum {
#define BG_STATUS_ENUM(code, text) code,
    BG_STATUS_LIST(BG_STATUS_ENUM)
#undef BG_STATUS_ENUM
        BG_STATUS_COUNT
} BgStatus;

/* Returns a static string describing the status code. */
const char *bg_status_message(BgStatus status);

/* ---- Allocation ---------------------------------------------------------------------------- */
/* Every allocation of the library goes through one function (Lua's lua_Alloc): realloc-like,
 * size 0 frees. Passing NULL restores the default. A test can make the Nth call fail to prove
 * that each failure path frees what it took. Not thread-safe: set it before using the library. */
typedef void *(*BgAllocFn)(void *user, void *ptr, size_t new_size);
void bg_set_allocator(BgAllocFn fn, void *user);

/* ---- Diagnostics --------------------------------------------------------------------------- */
typedef enum { BG_NOTE, BG_WARNING, BG_ERROR } BgSeverity;

typedef struct {
    BgSeverity severity;
    BgStatus code;
    const char *file;    /* may be NULL when no file is involved */
    int line;            /* 0 when unknown */
    const char *stage;   /* "load", "causality", "equations", "compile", "simulate" */
    const char *message; /* e.g. "bond 'b3': unknown element 'I9'" */
} BgDiag;

typedef struct BgDiags BgDiags;

/* Returns a new empty list (caller frees with bg_diags_free), or NULL when out of memory. */
BgDiags *bg_diags_new(void);
void bg_diags_free(BgDiags *diags);
void bg_diags_clear(BgDiags *diags);
int bg_diags_count(const BgDiags *diags);
int bg_diags_errors(const BgDiags *diags); /* number of BG_ERROR entries */
/* Returns entry i (owned by the list), or NULL when out of range. */
const BgDiag *bg_diags_get(const BgDiags *diags, int i);
/* Writes "file:line: error: message [stage]" into buf (always NUL-terminated when size > 0);
 * returns the length the full text needs, like snprintf. */
int bg_diag_format(const BgDiag *diag, char *buf, size_t size);

/* ---- Graph: loading ------------------------------------------------------------------------ */
typedef struct BgGraph BgGraph;

/* Loads and validates a bond-graph XML file. Returns the graph (caller frees with
 * bg_graph_free), or NULL with the reasons in diags. Parsing never expands entities, never
 * loads a DTD and never touches the network. */
BgGraph *bg_graph_load(const char *path, BgDiags *diags);
/* Same from memory; name is used as the file name in diagnostics. */
BgGraph *bg_graph_load_memory(const char *text, size_t length, const char *name, BgDiags *diags);
/* Same from an open stream (a pipe, standard input), read in chunks up to the size limit of
 * files (2 GiB); the stream stays open. */
BgGraph *bg_graph_load_stream(FILE *stream, const char *name, BgDiags *diags);
void bg_graph_free(BgGraph *graph);

/* ---- Graph: building ------------------------------------------------------------------------ */
/* The one way a graph is made: the XML loader and composition call these, and so can a C
 * program that builds a model without writing XML. Objects may come in any order: names and
 * expressions are resolved by bg_graph_finish, so a bond may name an element added after it.
 *
 * Each call checks what it can at once (the syntax of names and ids, reserved words, known
 * element types and attributes, missing values) and returns BG_OK or an error code, with the
 * message in the graph's diags at the place last set by bg_graph_set_place. bg_graph_finish
 * reports the rest (names and ids given twice, unknown names, bad expressions, ports, cycles
 * among parameters) at the place each object was added: adding stays a sequential append,
 * however big the model. A graph goes to causality only once bg_graph_finish returned BG_OK.
 * Strings are copied. */
BgGraph *bg_graph_new(const char *file, BgDiags *diags); /* file: for messages; may be NULL */
/* Optional: room for this many elements and bonds, so that a big model is built without its
 * arrays being moved as they grow. Room that is never used costs address space, not memory. */
BgStatus bg_graph_reserve(BgGraph *graph, int elements, int bonds);
/* The file and line that the following calls' objects come from (file NULL: the graph's). */
void bg_graph_set_place(BgGraph *graph, const char *file, int line);
BgStatus bg_graph_set_name(BgGraph *graph, const char *name); /* the model's display name */

/* value: an expression of other parameters; unit may be NULL. */
BgStatus bg_graph_add_parameter(BgGraph *graph, const char *name, const char *value,
                                const char *unit);
/* value: an expression of t, parameters, states, signals and effort(b)/flow(b). */
BgStatus bg_graph_add_signal(BgGraph *graph, const char *name, const char *value);
BgStatus bg_graph_add_output(BgGraph *graph, const char *name, const char *value);
/* A state with d(name)/dt = rate; init (an expression of parameters) may be NULL for 0. */
BgStatus bg_graph_add_integral(BgGraph *graph, const char *name, const char *rate,
                               const char *init);
/* The unit of a signal, an output or an integral added before (name), for the dimension check:
 * a unit string as a parameter's ("N m", "rad/s"). */
BgStatus bg_graph_set_unit(BgGraph *graph, const char *name, const char *unit);
/* type is the XML tag ("I", "MTF", "zero", "one", ...); attrs are name/value pairs ending with
 * NULL, as in the file: {"inertance", "m", "init", "p0", NULL}; attrs may be NULL. An
 * unknown type or attribute is an error naming the allowed ones. */
BgStatus bg_graph_add_element(BgGraph *graph, const char *type, const char *id,
                              const char *const *attrs);
/* A multiport storage field of type "C" or "I" with the energy H(x1, x2, ...) (an expression
 * of its states and the parameters): one port per entry of ports, each a name/value list
 * ending with NULL: "state" (required), "id" (the element bonds name; default FIELD_STATE),
 * "init", "type" ("C" or "I": a mixed field; default type). A C-like port's effort, an I-like
 * port's flow, is dH/d(its state); each port takes its own causality. label may be NULL. */
BgStatus bg_graph_add_field(BgGraph *graph, const char *type, const char *id, const char *energy,
                            const char *label, const char *const *const *ports, int n_ports);
/* A power bond: power e*f flows from -> to (element ids). */
BgStatus bg_graph_add_bond(BgGraph *graph, const char *id, const char *from, const char *to);

typedef enum {
    BG_PORT_POWER,      /* text: the one-port element that stands in when nothing is connected */
    BG_PORT_SIGNAL_OUT, /* text: the expression the port gives out */
    BG_PORT_SIGNAL_IN   /* text: the value of the signal `name` when nothing is connected */
} BgPortKind;
/* A piecewise-linear table for table(name, x) in the graph's expressions: points is the text
 * "x1 y1 x2 y2 ..." (x increasing; spaces, commas or line ends between numbers), or file a
 * CSV of x,y lines (a first line of names is skipped) read now; exactly one of the two.
 * Between the points the function is linear, outside them constant. */
BgStatus bg_graph_add_table(BgGraph *graph, const char *name, const char *points,
                            const char *file);
BgStatus bg_graph_add_port(BgGraph *graph, const char *name, BgPortKind kind, const char *text);

/* Composition. An instance adds a copy of every object of part (a finished graph) with the
 * instance name in front ("board.alpha1"); part is read by bg_graph_finish and must stay
 * alive until then, and may be instanced more than once. An override gives a parameter of
 * the instance a new value, an expression of the graph's own names. connect joins two ports
 * "instance.port": two power ports (one giving power out, one taking it in) become one bond
 * between the elements behind their stand-ins, which disappear; a signal output feeds a
 * signal input. */
BgStatus bg_graph_add_instance(BgGraph *graph, const char *name, const BgGraph *part);
BgStatus bg_graph_set_instance_parameter(BgGraph *graph, const char *instance,
                                         const char *parameter, const char *value);
BgStatus bg_graph_connect(BgGraph *graph, const char *from, const char *to);

/* Resolves every name, parses every expression, builds the ports of each element, orders
 * parameters and signals by their dependencies, and runs each element type's checks.
 * Returns BG_OK or the code of the first error (all of them are in diags). Calling it again
 * returns the first result. */
BgStatus bg_graph_finish(BgGraph *graph);

/* The RELAX NG schema of the file format, generated from the element registry, for outside
 * tools (the loader checks the same rules itself, from the same tables, as it streams).
 * Caller frees with bg_free. NULL when out of memory. */
char *bg_schema_text(void);
void bg_free(void *ptr); /* frees strings the library returned with "caller frees" */

int bg_graph_n_elements(const BgGraph *graph);
const char *bg_graph_element_id(const BgGraph *graph, int i);
const char *bg_graph_element_type(const BgGraph *graph, int i); /* "I", "0", "MTF", ... */
int bg_graph_n_bonds(const BgGraph *graph);
const char *bg_graph_bond_id(const BgGraph *graph, int i);
int bg_graph_bond_tail(const BgGraph *graph, int i); /* element index; power flows tail -> head */
int bg_graph_bond_head(const BgGraph *graph, int i);
int bg_graph_find_bond(const BgGraph *graph, const char *id);    /* -1 if absent */
int bg_graph_find_element(const BgGraph *graph, const char *id); /* -1 if absent */
/* The unit of a parameter, state, signal, output or integral of a finished graph: as the file
 * spells it, else the dimension the unit check found for it ("kg m^2/s"; "1" for none). Writes
 * it into out (size bytes) and returns its length; 0 when the graph declares no units or none
 * is known for name. The columns of a run are named too: t (s), H and E_err (J), P_supply,
 * P_diss and the P_ID of element power (W). */
int bg_graph_unit(const BgGraph *graph, const char *name, char *out, size_t size);
/* The name of the state storage element i holds ("alpha1"), NULL if it holds none. */
const char *bg_graph_element_state(const BgGraph *graph, int i);
/* The parameters, in file order: name and unit (NULL when none is given); the values are the
 * model's (bg_model_param, after overrides). */
int bg_graph_n_params(const BgGraph *graph);
const char *bg_graph_param_name(const BgGraph *graph, int i);
const char *bg_graph_param_unit(const BgGraph *graph, int i);

/* ---- Causality ----------------------------------------------------------------------------- */
/* Where the causal stroke of a bond sits. The element at the stroke end receives effort. */
typedef enum { BG_STROKE_NONE = -1, BG_STROKE_TAIL = 0, BG_STROKE_HEAD = 1 } BgStroke;

/* Runs sequential causality assignment (sources, then storage with integral causality
 * preferred, then R, then what is left), linear in the size of the graph. Stores a stroke on
 * every bond it can and reports derivative causality, algebraic loops and conflicts in diags.
 * Returns BG_OK when every bond has a consistent stroke, BG_ERR_CAUSALITY on a conflict.
 * Storage in derivative causality is a warning (the equations eliminate its state), and so are
 * algebraic loops (found by bg_system_build, which breaks them). Strokes stay readable. */
BgStatus bg_graph_assign_causality(BgGraph *graph, BgDiags *diags);
BgStroke bg_graph_bond_stroke(const BgGraph *graph, int bond);
/* 1 if storage element i ended in derivative causality, 0 if not or not a storage element. */
int bg_graph_element_derivative(const BgGraph *graph, int element);
/* The causality report as text (states, derivative causality, loops, conflicts).
 * Caller frees with bg_free. */
char *bg_graph_causality_report(const BgGraph *graph);

/* ---- Symbolic system ----------------------------------------------------------------------- */
typedef struct BgSystem BgSystem;

/* Builds the equations of a causal graph (assigning causality first if the graph has none
 * yet): a semi-explicit DAE whose differential states are the storage elements in integral
 * causality and the integrals, whose algebraic unknowns break the algebraic loops, and in
 * which states in derivative causality are eliminated. Returns the system (caller frees), or
 * NULL with diagnostics (a causal conflict, a higher-index or unsupported case). The graph
 * must outlive it. */
BgSystem *bg_system_build(BgGraph *graph, BgDiags *diags);
/* What bg_system_build_with adds; bg_system_options_init gives bg_system_build's (none). */
typedef struct {
    /* 1: the power every element takes in through its bonds (the sum of e*f, positive into
     * the element: a source's is minus what it delivers; a junction's, TF's and GY's are 0),
     * as a result column "P_ID" per element, after the signals (bond simulate --power). */
    int element_power;
    /* 1: the effort and the flow of every bond, as result columns "e_ID" and "f_ID" per bond
     * (bond order, the two of a bond together), after the element powers (bond simulate
     * --bond-variables, bond report). e_ID * f_ID is the power the bond carries from its tail
     * to its head. */
    int bond_variables;
    /* 1: the analysis form (bond linearize, bond ph): every source's value gets an input u_k
     * added (0 in a run, so the model is unchanged) and its power conjugate y_k is kept. */
    int inputs;
    /* 1 (with inputs): also each storage element in integral causality gives a co-energy
     * variable z = dH/dx instead of its law, and each R element a variable w for its output,
     * its law kept apart as a slope dw/dv: the rates then show the port-Hamiltonian structure
     * (bond ph). Such a system is for analysis only: it cannot be compiled. */
    int coenergy;
} BgSystemOptions;
void bg_system_options_init(BgSystemOptions *options);
BgSystem *bg_system_build_with(BgGraph *graph, const BgSystemOptions *options, BgDiags *diags);
void bg_system_free(BgSystem *system);
int bg_system_n_states(const BgSystem *system);
const char *bg_system_state_name(const BgSystem *system, int i);
/* One line per state derivative, then one per output: "d(alpha1)/dt = -sin(phi)*u1/beta".
 * latex != 0 gives LaTeX: one align* block. Caller frees with bg_free. */
char *bg_system_print(const BgSystem *system, int latex);
/* What `bond equations` prints: the parameters first, each after those it uses, with its
 * expression, value and unit ("k2 = 2*k = 16 N/m"), then the signals that are not outputs
 * ("ctl.phi = board.phi"), then bg_system_print's lines, under the headings "# parameters",
 * "# signals", "# equations" and "# outputs". latex != 0 gives one align* block (rows
 * "lhs &= rhs" joined by \\, rates as \dot{x}, bond variables as e_{b3} and f_{b3}) without
 * headings. Caller frees with bg_free; NULL when out of memory. flags: BG_PRINT_LATEX (1, as
 * latex != 0 was), BG_PRINT_NUMERIC (the parameters by their values in the equations),
 * BG_PRINT_NO_GREEK (LaTeX names as written: alpha1 stays alpha, not \alpha). Expressions are
 * simplified for reading (common factors cancelled), and a rate that reads the derivative of
 * a state in derivative causality is printed solved for its own rate. */
enum { BG_PRINT_LATEX = 1, BG_PRINT_NUMERIC = 2, BG_PRINT_NO_GREEK = 4 };
char *bg_system_print_all(const BgSystem *system, unsigned flags);

/* ---- Compiled model ------------------------------------------------------------------------ */
typedef struct BgModel BgModel;

typedef struct {
    const char *name;
    double value;
} BgSetting;

/* Binds numbers to a system and compiles it into flat evaluation tapes with an analytic
 * Jacobian. params overrides parameter values by name; inits overrides initial values of
 * states by name. Unknown names are errors. Returns the model (caller frees), or NULL. The
 * model is read-only afterwards: any number of runs may share it. It keeps everything it
 * needs, names included: the system and its graph may be freed as soon as it is compiled. */
BgModel *bg_model_compile(const BgSystem *system, const BgSetting *params, int n_params,
                          const BgSetting *inits, int n_inits, BgDiags *diags);
/* As bg_model_compile, with parameter values given as expressions too: param_exprs[k], when
 * param_exprs and it are not NULL, is an expression of numbers and the model's parameters
 * ("2*k", "Km/4") that replaces params[k].value; it is evaluated after the parameters it uses,
 * with their overrides. A name it uses that is not a parameter, or a cycle, is an error. */
BgModel *bg_model_compile_with(const BgSystem *system, const BgSetting *params,
                               const char *const *param_exprs, int n_params,
                               const BgSetting *inits, int n_inits, BgDiags *diags);
/* As bg_model_compile_with, with runtime parameters: the parameters stay inputs of the model's
 * tapes and native kernels (read from its array of values, not folded into the equations as
 * constants), so that bg_model_set_param changes them without compiling again, and the
 * kernels' code, the same for every value, is found in the cache (BG_CACHE_DIR) across a
 * parameter study. The Jacobian's pattern is the structure of the equations as written: a
 * parameter whose value makes an entry vanish (a modulus of 0) does not remove it. The
 * values given are checked as bg_model_compile checks them. A folded model (bg_model_compile,
 * bg_model_compile_with) evaluates its constants once; measured on the chain benchmark it is
 * the faster one to simulate, and what `bond simulate` uses. */
BgModel *bg_model_compile_runtime(const BgSystem *system, const BgSetting *params,
                                  const char *const *param_exprs, int n_params,
                                  const BgSetting *inits, int n_inits, BgDiags *diags);
void bg_model_free(BgModel *model);

int bg_model_n_states(const BgModel *model);
const char *bg_model_state_name(const BgModel *model, int i);
int bg_model_state_index(const BgModel *model, const char *name); /* -1 if absent */
/* Initial state vector (n_states numbers, owned by the model). */
const double *bg_model_initial_state(const BgModel *model);
/* The value of a parameter after overrides (and bg_model_set_param); returns 0 and sets
 * *value, or -1 if unknown. */
int bg_model_param(const BgModel *model, const char *name, double *value);
/* The parameters, in file order (the graph's): their count and names (owned by the model;
 * NULL out of range). bg_model_param_derived: 1 if parameter i is derived (its value, the
 * file's or an override's, is an expression of other parameters, "2*k" or a composite's
 * <set name="kw" value="kw"/>), 0 if not, -1 out of range. */
int bg_model_n_params(const BgModel *model);
const char *bg_model_param_name(const BgModel *model, int i);
int bg_model_param_derived(const BgModel *model, int i);
/* Sets parameter name of a model compiled by bg_model_compile_runtime to value, then
 * recomputes the derived parameters (in dependency order) and the initial state (an init that
 * reads parameters follows them; a state given by the caller's inits keeps its value).
 * Returns 0, or -1 with the reason in diags (which may be NULL), the model unchanged: an
 * unknown name, a derived parameter (set those it is made of), a folded model, a value that
 * is not finite, or a value that makes what compile refuses: an element attribute or a
 * derived parameter or an initial value that is not finite, a storage modulus of 0. What only
 * a run can find (a rate that overflows) is the run's error, as after a compile.
 * Thread rule: set_param changes the model, so it must not run while a run (bg_simulate) or
 * another call reads that model; a thread that sets parameters needs a model of its own
 * (compile one per thread). A run reads the values it was started with only at its start for
 * a switched model, throughout for the others: never change a model during a run. */
int bg_model_set_param(BgModel *model, const char *name, double value, BgDiags *diags);

/* Columns of a result row: "t", every state, every signal and output, then "H" and the energy
 * audit: "P_supply" (the power the sources and unconnected ports deliver into the graph),
 * "P_diss" (the power the R elements take) and "E_err" = H(t) - H(0) - the integral of
 * P_supply - P_diss, which a run integrates with the states (bg_model_eval_row gives 0). */
int bg_model_n_columns(const BgModel *model);
const char *bg_model_column_name(const BgModel *model, int i);
int bg_model_column_index(const BgModel *model, const char *name); /* -1 if absent */

/* Evaluates dx/dt at (t, y) into ydot (n_states numbers). Returns BG_OK or BG_ERR_EVAL when a
 * value is not finite. Makes its own scratch on each call (the solver uses
 * preallocated scratch instead); BG_ERR_NOMEM if that fails. */
BgStatus bg_model_eval_rates(const BgModel *model, double t, const double *y, double *ydot);
/* An equilibrium: the states at which every rate is 0 (for a DAE with its algebraic
 * unknowns, F(t, y, 0) = 0), the sources at time t, found by Newton's method (KINSOL) from
 * guess (n_states numbers; NULL: the initial state). Writes n_states numbers into x. BG_OK,
 * or BG_ERR_SOLVER with the reason in diags (no convergence, a singular Jacobian: a family of
 * equilibria). Models of more than 2000 unknowns are refused (BG_ERR_USAGE). */
BgStatus bg_model_equilibrium(const BgModel *model, double t, const double *guess, double *x,
                              BgDiags *diags);
/* The state matrix A = df/dx at (t, x) (n_states numbers in x), n_states x n_states row-major
 * into a, from the compiled Jacobian; a DAE's algebraic unknowns are eliminated (A = -M^-1
 * (F_x - F_z G_z^-1 G_x)) at their initial guess and x' = 0, which is the consistent point
 * only for a linear DAE or at rest: bg_linearize (below) makes the point consistent and gives
 * B, C, D too. BG_OK, or an error in diags (a singular G_z or mass matrix, a value not
 * finite). */
BgStatus bg_model_state_matrix(const BgModel *model, double t, const double *x, double *a,
                               BgDiags *diags);
/* The eigenvalues of the n x n row-major matrix a (LAPACK's dgeev): re[i] + im[i] i, complex
 * pairs next to each other. */
BgStatus bg_eigenvalues(int n, const double *a, double *re, double *im, BgDiags *diags);
/* The linearisation x' = A x + B u, y = C x + D u at an operating point, from the analysis
 * form of graph (BgSystemOptions.inputs; the inputs u are added to the sources' values) with
 * model's numbers (its parameters after overrides): model must be compiled from a system of
 * graph. A DAE's algebraic unknowns are made consistent at the point (Newton) and eliminated. */
typedef struct {
    double t;                  /* the time: the sources' values are taken there */
    const double *x;           /* n_states numbers (model order); NULL: the initial state */
    const char *const *inputs; /* source element ids; NULL or n_inputs 0: every source */
    int n_inputs;
    /* names of signals, outputs or states, or source ids (the source's power-conjugate
     * output: its flow for an effort source); NULL or n_outputs 0: the declared outputs */
    const char *const *outputs;
    int n_outputs;
} BgLinearizeOptions;
typedef struct {
    int n_states, n_inputs, n_outputs, n_eliminated;
    double t, *x;          /* the operating point: n_states numbers */
    double *a, *b, *c, *d; /* row-major: n_states^2, n_states x n_inputs, n_outputs x n_states,
                            * n_outputs x n_inputs */
    char **state_names, **input_names, **output_names;
    char **eliminated_names; /* the algebraic unknowns eliminated (n_eliminated) */
    /* Symbolic linearisation of an explicit model (no algebraic unknown, no derivative on the
     * right of a rate): each entry of A, B, C, D as an expression of the states, the inputs
     * (named by source id, 0 at the point), the parameters and t, in the layout of the numbers
     * above. NULL for a DAE, whose matrices come from a numeric elimination. */
    char **a_text, **b_text, **c_text, **d_text;
} BgLinearization;
/* *out (free with bg_linearization_free), or an error in diags: an unknown name (BG_ERR_NAME),
 * an input that drives a state in derivative causality (BG_ERR_DERIVATIVE: its derivative
 * would need du/dt), no consistent point or a singular elimination (BG_ERR_SOLVER). Models of
 * more than 2000 unknowns are refused (BG_ERR_USAGE). */
BgStatus bg_linearize(BgGraph *graph, const BgModel *model, const BgLinearizeOptions *options,
                      BgLinearization **out, BgDiags *diags);
void bg_linearization_free(BgLinearization *lin);
/* G(jw) = C (jwI - A)^-1 B + D (LAPACK's zgesv) at w = omega rad/s: n_outputs x n_inputs
 * row-major into re and im. BG_ERR_SOLVER at a pole on the imaginary axis. */
BgStatus bg_frequency_response(const BgLinearization *lin, double omega, double *re, double *im,
                               BgDiags *diags);
/* The transfer function from input to output (indices) as num(s)/den(s): n_states + 1
 * coefficients each, highest power first, den monic (the characteristic polynomial of A). */
BgStatus bg_transfer_function(const BgLinearization *lin, int output, int input, double *num,
                              double *den, BgDiags *diags);
/* Evaluates a full result row (n_columns numbers) at (t, y). */
BgStatus bg_model_eval_row(const BgModel *model, double t, const double *y, double *row);

/* ---- Exporting C code (export.c) ----------------------------------------------------------
 * The model as plain C99 for another program or a microcontroller: MODEL.h and MODEL.c hold the
 * rates (or the DAE residual), the analytic Jacobian on its compressed-column pattern, the
 * outputs, H, the result row and the audit's power, with the parameters as a struct read at
 * every call (the expressions are the system's, parameters not folded), the states and inputs
 * as arrays; only <math.h> and <stddef.h>, no allocation, no I/O. The header's comment lists
 * the order of everything. MODEL_main.c (with_solver) integrates it with IDA and writes bond
 * simulate's CSV. */
typedef struct {
    const char *name; /* MODEL, the prefix of every exported name: a C identifier; NULL: the
                       * model's name (or its file's) made one */
    /* Source element ids (Se, Sf, MSe, MSf) whose value gets u[k] added, k in this order;
     * u = 0 is the model as written. NULL or 0: no inputs. */
    const char *const *inputs;
    int n_inputs;
    int with_solver; /* 1: also MODEL_main.c */
} BgExportOptions;
/* A compressed-column pattern: column c's entries are k in colptr[c] .. colptr[c + 1] - 1, in
 * rows[k], sorted. */
typedef struct {
    int n_rows, n_cols, nnz;
    int *colptr, *rows;
} BgPattern;
typedef struct {
    char *name;        /* MODEL */
    char *header;      /* the text of MODEL.h */
    char *source;      /* MODEL.c */
    char *main_source; /* MODEL_main.c; NULL without with_solver */
    /* What the code holds, as data (MODEL.h's counts and MODEL.c's tables), for a program that
     * packs it (bond export-fmu) */
    int explicit_ode, n_states, n_unknowns, n_params, n_inputs, n_outputs, n_modes;
    char **unknown_names; /* n_unknowns: the states, then the algebraic unknowns */
    char **param_names, **input_names, **output_names;
    int *param_derived;         /* per parameter: 1 if MODEL_params_update computes it */
    BgPattern jacobian;         /* MODEL_jac_*: the equations in y (n_unknowns columns) */
    BgPattern input_jacobian;   /* MODEL_input_jac_*: the equations in u */
    BgPattern output_jacobian;  /* MODEL_output_jac_*: the outputs, then H, in y, yp and u */
} BgExport;
void bg_export_options_init(BgExportOptions *options); /* no name, no inputs, no solver */
/* Builds the equations of graph and compiles them with the file's values (what bond simulate
 * refuses is refused, with its messages), then writes the C into *out (every text owned by
 * out: bg_export_clear frees them). BG_OK, or an error in diags with *out empty: a name that is
 * not an identifier or an input that is not a source (BG_ERR_NAME, BG_ERR_USAGE), the model's
 * own errors. options may be NULL (the defaults). */
BgStatus bg_graph_export_c(BgGraph *graph, const BgExportOptions *options, BgExport *out,
                           BgDiags *diags);
void bg_export_clear(BgExport *out);

/* ---- The port-Hamiltonian form (ph.c) ------------------------------------------------------
 *   dx/dt = (J(x) - R(x)) dH/dx + g(x) u,   y = C(x) dH/dx + D(x) u
 * over the energy states x (storage elements, in integral causality), the inputs u being the
 * sources (named by element id: an effort source's effort, a flow source's flow) and y their
 * power-conjugate outputs, so that u^T y is the power supplied (C = g^T without resistive
 * feedthrough). States without energy (integrals) are listed with their rates. */
typedef struct BgPhForm BgPhForm;
typedef enum { BG_PH_J, BG_PH_R, BG_PH_G, BG_PH_C, BG_PH_D, BG_PH_N_MATRICES } BgPhMatrix;
/* The checks made with the form. A symbolic answer is 1 (shown), 0 (not shown: the expansion
 * does not vanish) or -1 (undecided); the errors are the largest numeric deviations at the
 * evaluation point. */
typedef struct {
    int j_skew, r_symmetric, output_conjugate; /* J + J^T = 0, R = R^T, C = g^T */
    double j_skew_error, r_symmetry_error, output_error;
    double r_min_eigenvalue; /* of R at the point: >= 0 for a passive R */
} BgPhChecks;
/* The form of graph, evaluated with the parameters of model (compiled from the same graph)
 * at time t and the states x (model order; NULL: the initial state). BG_OK with *form (free
 * with bg_ph_free), or an error in diags naming what prevents the form: derivative
 * causality, an algebraic loop, a part of a rate no port drives, a resistive network. */
BgStatus bg_ph_form(BgGraph *graph, const BgModel *model, double t, const double *x,
                    BgPhForm **form, BgDiags *diags);
void bg_ph_free(BgPhForm *form);
int bg_ph_n_states(const BgPhForm *form);
int bg_ph_n_inputs(const BgPhForm *form);
int bg_ph_n_reconstructed(const BgPhForm *form);
const char *bg_ph_state_name(const BgPhForm *form, int i);
const char *bg_ph_input_name(const BgPhForm *form, int k);
const char *bg_ph_reconstructed_name(const BgPhForm *form, int i);
/* J, R: n x n; g: n x m; C: m x n; D: m x m (n states, m inputs). */
void bg_ph_matrix_size(const BgPhForm *form, BgPhMatrix which, int *rows, int *cols);
const double *bg_ph_values(const BgPhForm *form, BgPhMatrix which); /* row-major, at the point */
/* An entry, H, or a reconstruction rate as text (latex = 0) or LaTeX; caller frees (bg_free). */
char *bg_ph_entry(const BgPhForm *form, BgPhMatrix which, int row, int col, int latex);
char *bg_ph_hamiltonian(const BgPhForm *form, int latex);
double bg_ph_hamiltonian_value(const BgPhForm *form);
const double *bg_ph_input_values(const BgPhForm *form); /* u at the point: the sources' values */
char *bg_ph_reconstruction(const BgPhForm *form, int i, int latex);
char *bg_ph_latex_name(const char *name); /* a name as the LaTeX entries write it; bg_free */
/* The entries of J and g and the reconstruction rates are printed with the model's named
 * signals (the paper's beta) where that is exact; these are the signals they read, each
 * after those it reads, with their definitions (bg_free). */
int bg_ph_n_signals(const BgPhForm *form);
const char *bg_ph_signal_name(const BgPhForm *form, int k);
char *bg_ph_signal(const BgPhForm *form, int k, int latex);
double bg_ph_reconstruction_value(const BgPhForm *form, int i);
void bg_ph_checks(const BgPhForm *form, BgPhChecks *checks);
/* R elements whose law is nonlinear in their port: not in R but listed, each with its law (the
 * attribute's text; *attribute says which: "effort" or "flow") and its port's column of
 * the rates (n entries: how its output enters dx/dt). */
int bg_ph_n_nonlinear(const BgPhForm *form);
const char *bg_ph_nonlinear_id(const BgPhForm *form, int k);
const char *bg_ph_nonlinear_law(const BgPhForm *form, int k, const char **attribute);
char *bg_ph_nonlinear_port(const BgPhForm *form, int k, int i, int latex);

/* ---- Simulation ---------------------------------------------------------------------------- */
typedef enum { BG_LINSOL_AUTO, BG_LINSOL_DENSE, BG_LINSOL_KLU } BgLinearSolver;

typedef struct {
    double t_end;               /* required, > t_start (and > 0 when t_start is 0) */
    double dt;                  /* output interval; <= 0 means (t_end - t_start) / 100 */
    /* A custom start: the time (default 0; rows at t_start + k dt) and the states there
     * (bg_model_n_states numbers in bg_model_state_name's order, copied at the start; NULL:
     * the model's initial state). A DAE's algebraic unknowns are solved for at the start
     * either way. */
    double t_start;
    const double *y0;
    double rtol, atol;          /* defaults 1e-8 and 1e-10 */
    BgLinearSolver linear_solver;
    /* Called once per output time, t = 0 first, with n_columns numbers. Returning nonzero
     * stops the run with BG_ERR_STOPPED. May be NULL. */
    int (*on_row)(void *user, const double *row, int n_columns);
    /* Called now and then with the time reached. May be NULL. */
    void (*on_progress)(void *user, double t, double t_end);
    void *user;
} BgSimOptions;

typedef struct {
    double t_reached;
    long steps, residual_evals, jacobian_evals, error_test_failures, convergence_failures;
    long rows;
    long n_events; /* switching instants of the switched laws located and restarted from
                    * (each also gave a row) */
    /* The energy audit over the rows: the largest |E_err| and the largest |H|. */
    double max_energy_error, max_energy;
} BgSimStats;

/* Fills options with the defaults (t_end = 0 still has to be set). */
void bg_sim_options_init(BgSimOptions *options);
/* Runs IDA from the model's initial state. Each run owns its own solver state. On failure the
 * rows already delivered stay valid and diags says the time reached and IDA's reason. stats
 * may be NULL. */
BgStatus bg_simulate(const BgModel *model, const BgSimOptions *options, BgSimStats *stats,
                     BgDiags *diags);

/* ---- Rendering ----------------------------------------------------------------------------- */
/* Draws a graph through Graphviz (in-process) the way bond-graph papers do: half arrows,
 * causal strokes, dashed modulation signals, Greek names, one cluster per instance (the
 * README's "Drawing bond graphs" lists the conventions). A graph that is not causal is drawn
 * without strokes, its conflicts in red; a storage element in derivative causality is red,
 * with its strokes. Graphviz's messages go into diags (stage "render"). Graphviz keeps
 * process-wide state: rendering is not thread-safe. */
typedef enum {
    BG_RENDER_SVG, /* UTF-8 SVG; each element is a <g class="node ..."> with id "element-ID",
                    * each bond a <g class="edge bond"> with id "bond-ID" */
    BG_RENDER_PNG, /* through cairo; the text is drawn in DejaVu Sans */
    BG_RENDER_PDF,
    BG_RENDER_DOT  /* the Graphviz graph as built, before layout: attributes say it all (arrowhead,
                    * arrowtail, class "bond" / "modulation" / "anchor", id, style) */
} BgRenderFormat;

typedef struct {
    BgRenderFormat format; /* default BG_RENDER_SVG */
    int show_causality;    /* default 1: assign causality if the graph has none yet (its
                            * problems are reported as warnings) and draw the strokes, or mark
                            * the conflicts; 0 draws bonds without strokes and runs nothing */
    double dpi;            /* PNG resolution; <= 0 means 96 */
    const char *engine;    /* Graphviz layout engine; NULL means "dot" */
    int no_greek;          /* 1: names as written (alpha1, not α1); a _suffix stays a subscript */
} BgRenderOptions;

/* Fills options with the defaults above. */
void bg_render_options_init(BgRenderOptions *options);

/* Renders graph into memory: *data (caller frees with bg_free; a NUL byte follows the
 * *length bytes, handy for the text formats) and *length. options may be NULL (the defaults).
 * Returns BG_OK, or an error with *data NULL and the reasons in diags: BG_ERR_USAGE for bad
 * arguments, BG_ERR_RENDER when Graphviz fails (an unknown engine, a missing plugin),
 * BG_ERR_NOMEM. The graph is modified only by assigning causality. */
BgStatus bg_graph_render_memory(BgGraph *graph, const BgRenderOptions *options, char **data,
                                size_t *length, BgDiags *diags);
/* Same, written to the file path (created or truncated). BG_ERR_IO if it cannot be written. */
BgStatus bg_graph_render_file(BgGraph *graph, const BgRenderOptions *options, const char *path,
                              BgDiags *diags);
/* Releases the Graphviz context that rendering makes on first use and keeps for the process
 * (with the plugins and fonts it loaded): call it when a program has done drawing, before
 * exit, so that a leak checker sees nothing of ours left. Rendering after it starts a new
 * context. Does nothing when there is none. Not thread-safe, as rendering is not. */
void bg_render_shutdown(void);

#ifdef __cplusplus
}
#endif
#endif /* BOND_H */
