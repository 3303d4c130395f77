/* The compiled model (compile.c) and the scratch of one run: the back end's own structures.
 * Included by internal.h; kept apart so the front end (graph, loader) and the back end
 * (compile, solve) each have a header of their own. */
#ifndef BG_MODEL_H
#define BG_MODEL_H

#include "internal.h"
#include "native.h"

/* The columns of a row after the signals: H, then the energy audit P_supply, P_diss, E_err. */
#define BG_AUDIT_COLUMNS 4

/* ---- The compiled model (compile.c) ---- */
struct BgModel {
    int n_states;          /* the independent states: y's first n_states unknowns */
    int n_vars, n_columns;
    /* the row: t, states, signals, element powers, bond variables (e_ID, f_ID per bond), H,
     * the audit; n_power_columns and n_bond_columns are 0 unless asked for */
    int n_state_columns, n_signal_columns, n_power_columns, n_bond_columns;
    /* The model keeps every name it answers for, so that its system and graph may be freed
     * once it is compiled (a big model's run then has their memory to itself). */
    char **unknown_names;  /* n_unknowns: the states (into column_text), then the algebraic
                            * unknowns (into name_text) */
    char **param_names;    /* n_params (into name_text) */
    char *name_text;       /* owned */
    int n_params;
    double *params;        /* per parameter, after overrides */
    double *y0;            /* n_unknowns: the states' initial values, then 0 for the algebraic
                            * unknowns (a DAE's start is made consistent by the solver) */
    double *var_template;  /* n_vars numbers: parameters filled in, the rest 0 */
    int var_time;
    char **column_names;   /* "t", states, signals, "H": into column_text when compiled,
                            * else each owned */
    char *column_text;     /* every column name, one after the other (owned) */

    ExTape *rate_tape;     /* roots: dx_i/dt */
    ExTape *jac_tape;      /* roots: d(dx_i/dt)/dx_j for the pattern below, CSC order; with
                            * jac_const, only the entries listed in jac_varying */
    int jac_nnz;
    /* Entries that fold to constants (all of them in a linear model) are evaluated here, once:
     * jac_const[k] is entry k, and the tape gives the n_jac_varying entries jac_varying[]. NULL
     * in a model built by hand, whose tape gives every entry. */
    double *jac_const;
    int *jac_varying, n_jac_varying;
    int *jac_colptr;       /* n_states + 1; every column holds its diagonal entry */
    int *jac_rows;         /* jac_nnz row indices, sorted within a column */
    ExTape *row_tape;      /* roots: every state of the graph, the signals, H, P_supply and
                            * P_diss (E_err, the row's last column, is the run's); reads the
                            * parameters (not folded: a row is evaluated once per output) */
    ExTape *audit_tape;    /* roots: P_supply and P_diss, integrated by the run for E_err;
                            * NULL in a model built by hand (tests), which has no audit */
    /* E's row of the run's iteration matrix (E' = P, P = P_supply - P_diss, is one more
     * equation of IDA's): entry k, in column audit_jac_columns[k] (sorted: the unknowns the
     * audit tape reads through y or y'), is -(dP/dy_j + cj dP/dy'_j). It comes from a
     * backward sweep over the audit tape (ex_tape_gradient), whose variable i adds its partial
     * to entry audit_var_entry[i] (-1: t or a mode, no unknown), times cj where
     * audit_var_is_rate[i]: no expressions and no tape of its own, which on a big model would
     * be as large as the power's. */
    int audit_jac_nnz;
    int *audit_jac_columns;
    int *audit_var_entry;
    int8_t *audit_var_is_rate;
    int n_scratch;         /* max scratch over the tapes */

    /* y = (independent states, algebraic unknowns). An explicit system (explicit_ode = 1) is
     * solved from rate_tape and jac_tape above; an implicit one from the residual
     * F(t, y, y') = 0 and its Jacobian dF/dy + cj dF/dy' in CSC form, below. */
    int explicit_ode;
    int n_unknowns;        /* n_states + algebraic unknowns */
    int *unknown_var;      /* var of y_i: the states, then the algebraic unknowns */
    int *unknown_rate_var; /* var of y'_i; -1 where y'_i is no variable (an algebraic unknown,
                            * or any unknown of a model built by hand) */
    double *id;            /* 1 differential, 0 algebraic (IDASetId) */
    int var_cj;
    ExTape *residual_tape; /* roots: F_i */
    ExTape *dae_jac_tape;  /* roots: the entries dae_varying[] below */
    int dae_nnz;
    /* Entry k is dae_const_y[k] + cj dae_const_yp[k] when both parts fold to constants; the
     * others, dae_varying[], come from the tape. */
    double *dae_const_y, *dae_const_yp;
    int *dae_varying, n_dae_varying;
    int *dae_colptr, *dae_rows;

    /* 1 when every tape is bound to the solver's arrays (ex_tape_bind, sources in BgSource
     * order): evaluation reads y, y', t, cj and the parameters where they are, and
     * var_template is gone. */
    int bound;

    /* Native kernels (native.h) of what the solver evaluates every step, built when the model
     * is bound (from its expressions, or from its tapes when that would be too long): the
     * rates and df/dy's varying entries (explicit), or F and its Jacobian's varying entries (a
     * DAE). Each returns the bits its tape would; NULL kernels mean the tapes, which always
     * stay. native_why says why there is no native code. */
    BgNative *native;
    BgKernelFn rate_kernel, jac_kernel, residual_kernel, dae_jac_kernel, audit_kernel;
    int rate_kernel_minus; /* rate_kernel writes y' - f when given y' (a kernel from a tape) */
    char native_why[200];

    /* Switched laws (modes.c). Every comparison the solver's expressions hold is a mode: a
     * variable (after the system's, n_vars counts them) read from the run's parameter array at
     * n_params + m, frozen between events, so that IDA integrates smooth laws and its root
     * finding stops at each switch. switch_tape's root m is g_m = left - right of comparison
     * m (mode_op[m]), frozen the same way; mode m follows the sign of g_m at each event. */
    int n_modes;
    int8_t *mode_op;       /* EX_LT .. EX_NE */
    ExTape *switch_tape;
    char **mode_origin;    /* "signal 'u'": the law that holds the switch (owned), or NULL */
    char **mode_file;      /* its file (owned), or NULL */
    int *mode_line;

    /* Where each quantity was written, for the message that stops a run at a value that is
     * not finite: the columns, then the algebraic unknowns (n_columns + n_unknowns - n_states
     * entries); a line and an index into loc_files (BG_NO_LOC_FILE: none, as for t or H).
     * NULL in a model built by hand. */
    int *quantity_line;
    uint16_t *quantity_file;
    char **loc_files;      /* owned, n_loc_files */
    int n_loc_files;

    /* Parameters. param_var[p] is parameter p's variable (var_template's index). A model
     * compiled with runtime parameters (params_runtime = 1) keeps them as inputs of its tapes
     * and kernels, which read params[] rather than constants folded in, so that
     * bg_model_set_param can change them; a folded model (0) refuses to. */
    int *param_var;
    int params_runtime;
    int8_t *param_derived; /* per parameter: 1 if its value is an expression of others */
    /* The tapes bg_model_set_param evaluates (bound: they read params[] as BG_SRC_P), NULL
     * when they would have no root. param_tape: the derived parameters from the others (each
     * expanded down to parameters that are not derived, so one pass gives them all), root k
     * into params[param_target[k]]. init_tape: the initial values that read parameters, root k
     * into y0[init_target[k]]. check_tape: the element attributes that read parameters and
     * nothing else, which compile refuses when not finite (and a storage modulus at 0,
     * check_nonzero); check_what[k] names root k for the message. */
    ExTape *param_tape, *init_tape, *check_tape;
    int *param_target, *init_target;
    char **check_what;
    int8_t *check_nonzero;
    int n_checks;
};
#define BG_NO_LOC_FILE 0xFFFFu

/* Where column c (or unknown i) of a model was written; {NULL, 0} where nothing was. */
BgLoc bg_model_column_loc(const BgModel *model, int column);
BgLoc bg_model_unknown_loc(const BgModel *model, int unknown);
/* The column that holds unknown i (a state's), or -1 (an algebraic unknown's: none). */
int bg_model_unknown_column(const BgModel *model, int unknown);

/* BG_SRC_P: the parameters (params above), read only by the row tape, which is made from the
 * expressions as equations gave them rather than from a folded copy. */
typedef enum { BG_SRC_Y, BG_SRC_YP, BG_SRC_T, BG_SRC_CJ, BG_SRC_P } BgSource;

/* Scratch for evaluating a model, owned by one run. */
typedef struct {
    double *vars;
    double *scratch;
    double *roots; /* the varying Jacobian entries, before they go to their places */
    double *rates; /* a bound model's y' for a row asked without one */
    double *audit_adjoint; /* the audit tape's slots' partials (ex_tape_gradient) */
    const double *params; /* the model's, for the row tape; the run's own when it has modes */
    double *own_params;   /* that copy: parameters, then the modes */
} BgWork;
BgWork *bg_work_new(const BgModel *model);
void bg_work_free(BgWork *work);
/* These allocate nothing. Each returns 0, or -1 when an output is not finite (or the model
 * has no such tape: rates and df/dy are an explicit ODE's, F and its Jacobian a DAE's). */
int bg_work_rates(const BgModel *model, BgWork *work, double t, const double *y, double *ydot);
/* values[k] = d(dx_r/dt)/dx_c for the k-th pattern entry (row jac_rows[k], column c). */
int bg_work_jacobian(const BgModel *model, BgWork *work, double t, const double *y,
                     double *values);
/* yp may be NULL (zeros): rows only need it when a signal reads a derivative. The row's last
 * column, E_err, is 0: only a run, which integrates the power, knows it. */
int bg_work_row(const BgModel *model, BgWork *work, double t, const double *y, const double *yp,
                double *row);
/* power[0] = P_supply, power[1] = P_diss at (t, y, yp): what a run integrates for E_err. */
int bg_work_audit(const BgModel *model, BgWork *work, double t, const double *y, const double *yp,
                  double *power);
/* The DAE: out[i] = F_i(t, y, yp); values[k] = entry k of dF/dy + cj dF/dyp. */
int bg_work_residual(const BgModel *model, BgWork *work, double t, const double *y,
                     const double *yp, double *out);
/* The residual of an explicit ODE, out[i] = yp[i] - f_i(t, y), in one pass. */
int bg_work_ode_residual(const BgModel *model, BgWork *work, double t, const double *y,
                         const double *yp, double *out);
/* g[m] = switch function m at (t, y, yp), with the modes as they are. 0, or -1. */
int bg_work_switches(const BgModel *model, BgWork *work, double t, const double *y,
                     const double *yp, double *g);
/* The modes from the switch functions g: mode m = (g[m] op 0), except where crossing[m] is
 * +1 or -1 (g just rose or fell through 0 at an event: the side it went to). crossing may be
 * NULL. Returns the number of modes that changed. */
int bg_work_set_modes(const BgModel *model, BgWork *work, const double *g, const int *crossing);
/* modes.c: turns the comparisons of the solver's roots into modes (see BgModel), rewriting
 * the roots; called by compile before the tapes are made. 0, or -1 out of memory. */
typedef struct {
    ExNode *roots;
    int n;
} BgRootList;
int bg_modes_freeze(BgModel *model, const BgGraph *graph, const BgSystem *system, ExPool *pool,
                    BgRootList *lists, int n_lists);
int bg_work_dae_jacobian(const BgModel *model, BgWork *work, double t, const double *y,
                         const double *yp, double cj, double *values);
/* values[k] = entry k of E's row (BgModel: audit_jac_columns), at (t, y, yp, cj). 0, or -1
 * when one is not finite or the model has no audit. */
int bg_work_audit_jacobian(const BgModel *model, BgWork *work, double t, const double *y,
                           const double *yp, double cj, double *values);

#endif
