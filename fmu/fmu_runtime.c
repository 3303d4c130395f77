/* fmu_runtime.c: the FMI 2.0 side of an FMU that bond export-fmu writes. It is the same text for
 * every model: fmu_model.h (written by the exporter) names the model, MODEL.c and MODEL.h (bond
 * export-c's) compute it, and this file answers the standard's calls on top of them, for Model
 * Exchange and Co-Simulation from one binary.
 *
 * Value references, in the order of modelDescription.xml's ModelVariables (so that a variable's
 * index there is its value reference + 1):
 *   [0, N)            the states x_i                  (MODEL_state_names)
 *   [N, 2N)           their derivatives dx_i/dt
 *   [2N, 2N + P)      the parameters                  (MODEL_param_names, file order)
 *   then I inputs     u_k, added to the sources' own values (bond export-fmu --input)
 *   then O outputs    the model's outputs and signals (MODEL_output_names)
 *   then 1            H, the energy stored
 *   then A            a DAE's algebraic unknowns     (MODEL_state_names after the N states)
 *
 * An instance owns all it changes (parameters, states, inputs, time, its IDA memory): several
 * instances in one process never share anything but the read-only tables of MODEL.c. Nothing is
 * printed: every message goes to the importer's logger, SUNDIALS's included.
 *
 * Co-Simulation integrates with IDA (SUNDIALS, linked statically into the shared object) the
 * residual y' - f(t, y, u) with the symbolic Jacobian; the inputs are held constant over a
 * communication step (no interpolation), and a change of them restarts the integrator at the
 * step's start. The SUNDIALS version differences (6.x on Debian 12, 7.x) are in this file only.
 *
 * Switched laws are modes (MODEL.h), held between events. Model Exchange: the event indicators
 * are MODEL_switches' g (numberOfEventIndicators = MODEL_N_MODES); fmi2CompletedIntegratorStep
 * asks for event mode when one changed sign since the last event, and fmi2NewDiscreteStates
 * sets the modes from the indicators' signs, a crossing's direction deciding where an
 * indicator is 0 (MODEL_set_modes against the indicators kept at the last event). Co-Simulation:
 * IDA's root finding locates the events inside fmi2DoStep, handled as bond simulate does
 * (the modes switch, y' follows, IDA restarts; a sliding mode is an error). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>

#include <ida/ida.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_types.h>
#include <sundials/sundials_version.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "fmi2.h"
#include "fmu_model.h" /* FMU_MODEL, FMU_GUID and MODEL.h */

#define M_CAT2(a, b) a##_##b
#define M_CAT(a, b) M_CAT2(a, b)
#define M_(name) M_CAT(FMU_MODEL, name) /* M_(rates) is MODEL_rates */

/* A DAE (MODEL_EXPLICIT 0: derivative causality, an algebraic loop) has N_UNKNOWNS unknowns y,
 * the N_STATES differential ones first (MODEL_id 1), then the algebraic ones (MODEL_id 0).
 * Co-Simulation gives IDA the residual F(t, y, y', u) itself. Model Exchange exposes an ODE:
 * its continuous states are the differential unknowns, and fmi2GetDerivatives solves
 * F(t, y, y') = 0 for their derivatives and the algebraic unknowns by Newton's method
 * (dae_solve). The algebraic unknowns are local variables after H. */
#define DAE (!M_(EXPLICIT))

enum {
    NX = M_(N_STATES),
    NP = M_(N_PARAMS),
    NI = M_(N_INPUTS),
    NO = M_(N_OUTPUTS),
    NU = M_(N_UNKNOWNS), /* NX for an explicit ODE */
    NA = NU - NX,        /* the algebraic unknowns of a DAE */
    NNZ = M_(JAC_NNZ),
    UNNZ = M_(INPUT_JAC_NNZ),  /* the equations in the inputs */
    ONNZ = M_(OUTPUT_JAC_NNZ), /* the outputs and H in y, y' and u */
    NM = M_(N_MODES), /* event indicators */
    VR_STATE0 = 0,
    VR_DER0 = NX,
    VR_PARAM0 = 2 * NX,
    VR_INPUT0 = VR_PARAM0 + NP,
    VR_OUTPUT0 = VR_INPUT0 + NI,
    VR_H = VR_OUTPUT0 + NO,
    VR_ALG0 = VR_H + 1, /* a DAE's algebraic unknowns (local variables) */
    N_VR = VR_ALG0 + NA
};

/* r < bound, as a function: with no states, parameters, inputs or outputs the bounds are 0,
 * and r < 0u written out would be a warning (-Wtype-limits) */
static int below(fmi2ValueReference r, int bound)
{
    return r < (unsigned)bound;
}

/* Where an instance is in the standard's state machine (fig. 2 of ME, fig. 4 of CS, merged). */
typedef enum {
    PHASE_INSTANTIATED,
    PHASE_INITIALIZATION,
    PHASE_EVENT,      /* ME */
    PHASE_CONTINUOUS, /* ME: continuous-time mode; CS: step complete */
    PHASE_TERMINATED,
    PHASE_ERROR
} Phase;

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackFreeMemory free_memory;
    fmi2ComponentEnvironment environment;
    char *name; /* the instance's, for the logger */
    fmi2Type type;
    int logging_on;
    Phase phase;

    M_(params) p;
    double param_given[NP + 1]; /* a parameter set by fmi2SetReal keeps its value */
    unsigned char param_set[NP + 1];
    int params_settled; /* the derived parameters follow the ones set */
    double t;
    /* x: the states, then (a DAE) the algebraic unknowns; xdot: their derivatives (a DAE's
     * algebraic ones are 0 in Model Exchange and IDA's in Co-Simulation) */
    double x[NU + 1], xdot[NU + 1], u[NI + 1], out[NO + 1], jac[NNZ + 1];
    double ujac[UNNZ + 1], ojac[ONNZ + 1]; /* fmi2GetDirectionalDerivative's */
#if DAE
    double jac0[NNZ + 1], res[NU + 1], trial[NU + 1], trial_p[NU + 1];
    SUNMatrix newton_matrix; /* the Newton matrix of dae_solve, LU-factored in place */
    SUNLinearSolver newton_solver;
    N_Vector newton_x, newton_b;
#endif
    int xdot_valid, out_valid;
    double rtol, atol;
    double indicators[NM + 1]; /* the event indicators after the last event (or the start) */

    /* Co-Simulation */
    SUNContext context;
    void *ida;
    N_Vector y, yp;
    SUNMatrix matrix;
    SUNLinearSolver solver;
    int restart; /* the inputs changed: IDA starts again at the next step */
} Instance;

/* ---- Messages ---- */

static void say(Instance *inst, fmi2Status status, const char *category, const char *fmt, ...)
{
    if (!inst->logger || (status == fmi2OK && !inst->logging_on)) return;
    char message[1024];
    va_list args;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    /* the logger formats message as printf does: a '%' in it must not be read */
    inst->logger(inst->environment, inst->name, status, category, "%s", message);
}

static fmi2Status fail(Instance *inst, const char *function, const char *fmt, ...)
{
    char message[900];
    va_list args;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    say(inst, fmi2Error, "logStatusError", "%s: %s", function, message);
    return fmi2Error;
}

/* 0 when the instance may take the call in its phase (a bit per Phase in allowed). */
#define IN(phase) (1u << (phase))
static int refuse(Instance *inst, const char *function, unsigned allowed)
{
    if (!inst) return 1;
    if (allowed & IN(inst->phase)) return 0;
    static const char *const names[] = {"instantiated", "initialization mode", "event mode",
                                        "continuous-time mode or step complete", "terminated",
                                        "error"};
    fail(inst, function, "not allowed in %s", names[inst->phase]);
    return 1;
}

/* ---- The model at the instance's point ---- */

/* The derived parameters from the others, the ones set keeping their value. */
static void settle_params(Instance *inst)
{
    if (inst->params_settled) return;
    for (int k = 0; k < NP; k++) /* never a derived one: fmi2SetReal refuses those */
        if (inst->param_set[k])
            *(double *)((char *)&inst->p + M_(param_offsets)[k]) = inst->param_given[k];
    M_(params_update)(&inst->p);
    inst->params_settled = 1;
}

#if DAE
static int dae_solve(Instance *inst);
#endif

/* The derivatives at the instance's point (a DAE: and its algebraic unknowns). 0, or nonzero
 * when they are not finite (a DAE: or Newton's method failed). */
static int compute_rates(Instance *inst)
{
    if (inst->xdot_valid) return 0;
#if DAE
    int bad = NU > 0 ? dae_solve(inst) : 0;
#else
    int bad = NX > 0 ? M_(rates)(inst->t, inst->x, inst->u, &inst->p, inst->xdot) : 0;
#endif
    inst->xdot_valid = !bad;
    return bad;
}

/* y' for the functions that read it: NULL for an explicit ODE (read as zeros), a DAE's own. */
static const double *model_yp(Instance *inst)
{
#if DAE
    compute_rates(inst);
    return inst->xdot;
#else
    (void)inst;
    return NULL;
#endif
}

static int compute_outputs(Instance *inst)
{
    if (inst->out_valid) return 0;
    const double *yp = model_yp(inst);
    int bad = NO > 0 ? M_(outputs)(inst->t, inst->x, yp, inst->u, &inst->p, inst->out) : 0;
    inst->out_valid = !bad;
    return bad;
}

static void changed(Instance *inst)
{
    inst->xdot_valid = inst->out_valid = 0;
}

/* ---- Switched laws ---- */

#if M_(N_MODES) > 0
static int sign_of(double v)
{
    return (v > 0) - (v < 0);
}

/* The modes at a start (t, x), and the indicators kept from there. 0, or 1 + the first
 * indicator not finite. */
static int start_modes(Instance *inst)
{
    int bad = M_(init_modes)(inst->t, inst->x, NULL, inst->u, &inst->p);
    if (!bad) bad = M_(switches)(inst->t, inst->x, NULL, inst->u, &inst->p, inst->indicators);
    changed(inst);
    return bad;
}

/* The modes after the indicators went from inst->indicators to g: a changed sign is a crossing
 * in the direction g moved (MODEL_set_modes then takes the side it went to, even where g is
 * 0); the others follow g's sign. The indicators after are kept. Returns the modes changed. */
static int switch_modes(Instance *inst, double *g)
{
    int crossing[NM];
    for (int m = 0; m < NM; m++)
        crossing[m] = sign_of(g[m]) != sign_of(inst->indicators[m]) ? (g[m] > inst->indicators[m] ? 1 : -1) : 0;
    int n = M_(set_modes)(g, crossing, inst->p.M_(MODES));
    M_(switches)(inst->t, inst->x, NULL, inst->u, &inst->p, inst->indicators);
    changed(inst);
    return n;
}
#endif

static fmi2Status make_context(Instance *inst, const char *function);

#if DAE
/* ---- A DAE's algebraic side (Model Exchange's derivatives, Co-Simulation's start) ----
 *
 * For fixed t, u and differential unknowns x_d, F(t, x_d, x_a, x_d', x_a') = 0 is solved for
 * z = (x_d', x_a), x_a' held (0 in Model Exchange: an index-1 DAE's F does not read it).
 * Newton's matrix dF/dz has the columns
 *   c <  NX (z_c = x_c'): dF/dx_c'  = J(1)[:, c] - J(0)[:, c]
 *   c >= NX (z_c = x_c):  dF/dx_c   = J(0)[:, c]
 * where J(cj) = dF/dy + cj dF/dy' is MODEL_jacobian on its CSC pattern: export.c writes
 * its entries as the symbolic dF/dy plus cj times the symbolic dF/dy', so J(0) is dF/dy and the
 * difference of the two evaluations is dF/dy' (to the rounding of the subtraction, which only
 * slows Newton's convergence, not its limit). The linear systems are solved with SUNDIALS's
 * dense LU (SUNLinSol_Dense), already linked statically into the FMU for IDA: no LU of our own
 * and no shared library the importer may lack. (Debian's static liblapack.a cannot be linked
 * into the shared object as it is: it needs libgfortran, whose static archive is not
 * position-independent.) */

static fmi2Status dae_workspace(Instance *inst, const char *function)
{
    if (inst->newton_solver) return fmi2OK;
    if (make_context(inst, function) != fmi2OK) return fmi2Error;
    inst->newton_x = N_VNew_Serial(NU, inst->context);
    inst->newton_b = N_VNew_Serial(NU, inst->context);
    inst->newton_matrix = SUNDenseMatrix(NU, NU, inst->context);
    inst->newton_solver = inst->newton_x && inst->newton_matrix
                              ? SUNLinSol_Dense(inst->newton_x, inst->newton_matrix, inst->context)
                              : NULL;
    if (!inst->newton_x || !inst->newton_b || !inst->newton_solver)
        return fail(inst, function, "out of memory (Newton)");
    return fmi2OK;
}

/* dF/dz at (t, x, xdot), LU-factored. 0, or -1 (not finite, singular). */
static int dae_factor(Instance *inst)
{
    const double *y = inst->x, *yp = inst->xdot;
    if (M_(jacobian)(inst->t, y, yp, inst->u, &inst->p, 1.0, inst->jac) != 0 ||
        M_(jacobian)(inst->t, y, yp, inst->u, &inst->p, 0.0, inst->jac0) != 0)
        return -1;
    SUNMatZero(inst->newton_matrix);
    for (int c = 0; c < NU; c++) {
        double *column = SUNDenseMatrix_Column(inst->newton_matrix, c);
        for (int k = M_(jac_colptr)[c]; k < M_(jac_colptr)[c + 1]; k++)
            column[M_(jac_rows)[k]] = c < NX ? inst->jac[k] - inst->jac0[k] : inst->jac0[k];
    }
    return SUNLinSolSetup(inst->newton_solver, inst->newton_matrix) == 0 ? 0 : -1;
}

/* newton_x = dF/dz^-1 newton_b, after dae_factor. */
static int dae_back_solve(Instance *inst)
{
    return SUNLinSolSolve(inst->newton_solver, inst->newton_matrix, inst->newton_x,
                          inst->newton_b, 0.0) == 0 ? 0 : -1;
}

static double dae_norm(const double *res)
{
    double norm = 0;
    for (int i = 0; i < NU; i++) norm = fmax(norm, fabs(res[i]));
    return norm;
}

/* z = (x_d', x_a) at the instance's (t, x_d, u), from the last solution (warm start): Newton's
 * method, each step halved until the residual's largest entry shrinks, stopped when every
 * step entry is below 1e-10 |z_i| + 1e-13. 0, or 1 (no convergence, a value not finite). */
static int dae_solve(Instance *inst)
{
    if (dae_workspace(inst, "fmi2GetDerivatives") != fmi2OK) return 1;
    double *y = inst->x, *yp = inst->xdot;
    if (M_(residual)(inst->t, y, yp, inst->u, &inst->p, inst->res) != 0) {
        /* a bad warm start (the last solve failed): from the model's guesses instead */
        M_(initial_state)(&inst->p, inst->trial);
        for (int i = NX; i < NU; i++) y[i] = inst->trial[i];
        for (int i = 0; i < NU; i++) yp[i] = 0;
        if (M_(residual)(inst->t, y, yp, inst->u, &inst->p, inst->res) != 0) return 1;
    }
    double norm = dae_norm(inst->res);
    for (int iteration = 0; iteration < 50; iteration++) {
        if (norm == 0) return 0;
        if (dae_factor(inst) != 0) return 1;
        double *b = N_VGetArrayPointer(inst->newton_b), *dz = N_VGetArrayPointer(inst->newton_x);
        for (int i = 0; i < NU; i++) b[i] = -inst->res[i];
        if (dae_back_solve(inst) != 0) return 1;
        int small = 1;
        for (int i = 0; i < NU; i++) {
            double z = i < NX ? yp[i] : y[i];
            if (!isfinite(dz[i])) return 1;
            if (fabs(dz[i]) > 1e-10 * fabs(z) + 1e-13) small = 0;
        }
        double lambda = 1, moved = norm;
        for (; lambda > 1e-3; lambda /= 2) {
            for (int i = 0; i < NU; i++) {
                inst->trial[i] = i < NX ? y[i] : y[i] + lambda * dz[i];
                inst->trial_p[i] = i < NX ? yp[i] + lambda * dz[i] : yp[i];
            }
            if (M_(residual)(inst->t, inst->trial, inst->trial_p, inst->u, &inst->p,
                             inst->res) != 0)
                continue;
            moved = dae_norm(inst->res);
            if (moved < norm || small) break;
        }
        if (!(lambda > 1e-3)) {
            if (small) return 0; /* at rounding level already */
            /* no step shrinks the residual: take the shortest finite one all the same */
            lambda *= 2;
            for (int i = 0; i < NU; i++) {
                inst->trial[i] = i < NX ? y[i] : y[i] + lambda * dz[i];
                inst->trial_p[i] = i < NX ? yp[i] + lambda * dz[i] : yp[i];
            }
            if (M_(residual)(inst->t, inst->trial, inst->trial_p, inst->u, &inst->p,
                             inst->res) != 0)
                return 1;
            moved = dae_norm(inst->res);
        }
        for (int i = 0; i < NU; i++) y[i] = inst->trial[i], yp[i] = inst->trial_p[i];
        norm = moved;
        if (small) return 0;
    }
    return 1;
}

/* A consistent start for IDA at the instance's point: z by dae_solve, then the algebraic
 * unknowns' derivatives x_a' by a forward difference of the solution along (1, x_d') (as
 * bond simulate's differentiate_algebraic_start; IDA's error test on its first steps reads
 * them). 0, or 1. */
static int dae_consistent(Instance *inst)
{
    changed(inst);
    if (compute_rates(inst) != 0) return 1;
    if (NA == 0) return 0;
    double saved_t = inst->t, saved_x[NU + 1], saved_xdot[NU + 1];
    memcpy(saved_x, inst->x, sizeof saved_x);
    memcpy(saved_xdot, inst->xdot, sizeof saved_xdot);
    double h = 1e-7 * fmax(1.0, fabs(saved_t));
    inst->t = saved_t + h;
    for (int i = 0; i < NX; i++) inst->x[i] += h * saved_xdot[i];
    changed(inst);
    int bad = compute_rates(inst);
    double ypa[NA + 1];
    for (int i = 0; i < NA; i++) ypa[i] = (inst->x[NX + i] - saved_x[NX + i]) / h;
    inst->t = saved_t;
    memcpy(inst->x, saved_x, sizeof saved_x);
    memcpy(inst->xdot, saved_xdot, sizeof saved_xdot);
    if (!bad)
        for (int i = 0; i < NA; i++) inst->xdot[NX + i] = ypa[i];
    inst->xdot_valid = 1;
    inst->out_valid = 0;
    return 0;
}
#endif

/* ---- IDA (Co-Simulation) ---- */

static int residual_fn(sunrealtype t, N_Vector y, N_Vector yp, N_Vector res, void *user)
{
    Instance *inst = user;
    const double *ys = N_VGetArrayPointer(y), *yps = N_VGetArrayPointer(yp);
    double *out = N_VGetArrayPointer(res);
#if DAE
    int status = M_(residual)(t, ys, yps, inst->u, &inst->p, out);
#else
    int status = M_(rates)(t, ys, inst->u, &inst->p, out);
    for (int i = 0; i < NX; i++) out[i] = yps[i] - out[i];
#endif
    return status != 0; /* recoverable: IDA tries a smaller step */
}

#if M_(N_MODES) > 0
/* IDA's root functions: the switch functions, the modes frozen. */
static int switch_fn(sunrealtype t, N_Vector y, N_Vector yp, sunrealtype *g, void *user)
{
    Instance *inst = user;
    return M_(switches)(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), inst->u, &inst->p, g) != 0;
}
#endif

/* J = cj I - df/dy (a DAE: MODEL_jacobian's dF/dy + cj dF/dy'), from the CSC pattern. */
static int jacobian_fn(sunrealtype t, sunrealtype cj, N_Vector y, N_Vector yp, N_Vector res,
                       SUNMatrix matrix, void *user, N_Vector tmp1, N_Vector tmp2, N_Vector tmp3)
{
    Instance *inst = user;
    (void)yp; (void)res; (void)tmp1; (void)tmp2; (void)tmp3;
#if DAE
    if (M_(jacobian)(t, N_VGetArrayPointer(y), N_VGetArrayPointer(yp), inst->u, &inst->p, cj,
                     inst->jac) != 0)
        return 1;
    SUNMatZero(matrix);
    for (int c = 0; c < NU; c++) {
        double *column = SUNDenseMatrix_Column(matrix, c);
        for (int k = M_(jac_colptr)[c]; k < M_(jac_colptr)[c + 1]; k++)
            column[M_(jac_rows)[k]] = inst->jac[k];
    }
    return 0;
#else
    if (M_(jacobian)(t, N_VGetArrayPointer(y), inst->u, &inst->p, inst->jac) != 0) return 1;
    SUNMatZero(matrix);
    for (int c = 0; c < NX; c++) {
        double *column = SUNDenseMatrix_Column(matrix, c);
        for (int k = M_(jac_colptr)[c]; k < M_(jac_colptr)[c + 1]; k++)
            column[M_(jac_rows)[k]] = -inst->jac[k];
        column[c] += cj;
    }
    return 0;
#endif
}

#if SUNDIALS_VERSION_MAJOR >= 7
static SUNErrCode sundials_error(int line, const char *function, const char *file,
                                 const char *message, SUNErrCode code, void *user,
                                 SUNContext context)
{
    (void)line; (void)file; (void)context;
    say(user, fmi2Error, "logStatusError", "SUNDIALS %s (%d): %s", function, (int)code,
        message ? message : "");
    return code;
}
#else
static void sundials_error(int code, const char *module, const char *function, char *message,
                           void *user)
{
    /* IDA reports recoverable trouble (a failed step it retries) as warnings: code > 0 */
    say(user, code < 0 ? fmi2Error : fmi2Warning, code < 0 ? "logStatusError" : "logAll",
        "%s %s (%d): %s", module, function, code, message);
}
#endif

static void ida_free(Instance *inst)
{
    if (inst->ida) IDAFree(&inst->ida);
    if (inst->solver) SUNLinSolFree(inst->solver);
    if (inst->matrix) SUNMatDestroy(inst->matrix);
    if (inst->y) N_VDestroy(inst->y);
    if (inst->yp) N_VDestroy(inst->yp);
#if DAE
    if (inst->newton_solver) SUNLinSolFree(inst->newton_solver);
    if (inst->newton_matrix) SUNMatDestroy(inst->newton_matrix);
    if (inst->newton_x) N_VDestroy(inst->newton_x);
    if (inst->newton_b) N_VDestroy(inst->newton_b);
    inst->newton_solver = NULL;
    inst->newton_matrix = NULL;
    inst->newton_x = inst->newton_b = NULL;
#endif
    if (inst->context) SUNContext_Free(&inst->context);
    inst->ida = NULL;
    inst->solver = NULL;
    inst->matrix = NULL;
    inst->y = inst->yp = NULL;
    inst->context = NULL;
}

static fmi2Status make_context(Instance *inst, const char *function)
{
    if (inst->context) return fmi2OK;
#if SUNDIALS_VERSION_MAJOR >= 7
    if (SUNContext_Create(SUN_COMM_NULL, &inst->context) != 0)
        return fail(inst, function, "SUNContext_Create failed");
    SUNContext_ClearErrHandlers(inst->context);
    SUNContext_PushErrHandler(inst->context, sundials_error, inst);
#else
    if (SUNContext_Create(NULL, &inst->context) != 0)
        return fail(inst, function, "SUNContext_Create failed");
#endif
    return fmi2OK;
}

/* IDA at the instance's (t, x): made the first time, started again after. A DAE's start is
 * made consistent first (dae_consistent, then IDACalcIC as bond simulate does). */
static fmi2Status ida_start(Instance *inst, const char *function)
{
    if (NU == 0) return fmi2OK;
    int flag;
    if (!inst->ida) {
        if (make_context(inst, function) != fmi2OK) return fmi2Error;
        inst->y = N_VNew_Serial(NU, inst->context);
        inst->yp = N_VNew_Serial(NU, inst->context);
        inst->matrix = SUNDenseMatrix(NU, NU, inst->context);
        inst->solver = inst->y && inst->matrix
                           ? SUNLinSol_Dense(inst->y, inst->matrix, inst->context)
                           : NULL;
        inst->ida = IDACreate(inst->context);
        if (!inst->y || !inst->yp || !inst->solver || !inst->ida) {
            ida_free(inst);
            return fail(inst, function, "out of memory (IDA)");
        }
    }
    double *ys = N_VGetArrayPointer(inst->y), *yps = N_VGetArrayPointer(inst->yp);
    changed(inst);
#if DAE
    if (dae_consistent(inst) != 0)
        return fail(inst, function, "no consistent initial values found at t = %.17g (Newton's "
                    "method on the algebraic equations did not converge)", inst->t);
#else
    if (compute_rates(inst) != 0)
        return fail(inst, function, "the rates are not finite at t = %.17g", inst->t);
#endif
    for (int i = 0; i < NU; i++) ys[i] = inst->x[i], yps[i] = inst->xdot[i];
    if (!inst->restart) {
        /* first start: IDAInit and the settings */
#if SUNDIALS_VERSION_MAJOR < 7
        IDASetErrHandlerFn(inst->ida, sundials_error, inst);
#endif
        if ((flag = IDAInit(inst->ida, residual_fn, inst->t, inst->y, inst->yp)) != IDA_SUCCESS ||
            (flag = IDASetUserData(inst->ida, inst)) != IDA_SUCCESS ||
            (flag = IDASStolerances(inst->ida, inst->rtol, inst->atol)) != IDA_SUCCESS ||
            (flag = IDASetLinearSolver(inst->ida, inst->solver, inst->matrix)) != IDA_SUCCESS ||
            (flag = IDASetJacFn(inst->ida, jacobian_fn)) != IDA_SUCCESS ||
            (flag = IDASetMaxNumSteps(inst->ida, 100000L)) != IDA_SUCCESS)
            return fail(inst, function, "IDA set-up failed (flag %d)", flag);
#if M_(N_MODES) > 0
        if ((flag = IDARootInit(inst->ida, NM, switch_fn)) != IDA_SUCCESS)
            return fail(inst, function, "IDARootInit failed (flag %d)", flag);
#endif
    } else if ((flag = IDAReInit(inst->ida, inst->t, inst->y, inst->yp)) != IDA_SUCCESS) {
        return fail(inst, function, "IDAReInit failed (flag %d)", flag);
    }
#if DAE
    N_Vector id = N_VNew_Serial(NU, inst->context);
    if (!id) return fail(inst, function, "out of memory (IDA)");
    for (int i = 0; i < NU; i++) N_VGetArrayPointer(id)[i] = M_(id)[i];
    flag = IDASetId(inst->ida, id);
    N_VDestroy(id);
    if (flag != IDA_SUCCESS) return fail(inst, function, "IDASetId failed (flag %d)", flag);
    /* the start is consistent already (dae_consistent); IDACalcIC checks and polishes it. Its
     * tout1 only scales its Newton's test: the first communication step is not known yet */
    IDASetMaxNumItersIC(inst->ida, 50);
    IDASetMaxNumJacsIC(inst->ida, 20);
    IDASetMaxBacksIC(inst->ida, 200);
    if ((flag = IDACalcIC(inst->ida, IDA_YA_YDP_INIT, inst->t + 1e-3 * fmax(1.0, fabs(inst->t)))) !=
        IDA_SUCCESS)
        return fail(inst, function, "no consistent initial values found at t = %.17g (IDACalcIC "
                    "flag %d)", inst->t, flag);
#endif
    inst->restart = 0;
    return fmi2OK;
}

/* ---- Common functions ---- */

const char *fmi2GetTypesPlatform(void)
{
    return fmi2TypesPlatform;
}

const char *fmi2GetVersion(void)
{
    return fmi2Version;
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Instance *inst = c;
    (void)nCategories; (void)categories; /* two categories: errors always, the rest with this */
    if (!inst) return fmi2Error;
    inst->logging_on = loggingOn != fmi2False;
    return fmi2OK;
}

/* The directory of a file: URI, or NULL if it is not one (caller's buffer). */
static const char *uri_path(const char *uri, char *buf, size_t size)
{
    if (strncmp(uri, "file:", 5) != 0) return NULL;
    const char *path = uri + 5;
    if (strncmp(path, "///", 3) == 0) path += 2;
    else if (strncmp(path, "//localhost/", 12) == 0) path += 11;
    size_t n = 0;
    for (const char *s = path; *s && n + 1 < size; s++) {
        unsigned hi, lo;
        if (*s == '%' && sscanf(s + 1, "%1x%1x", &hi, &lo) == 2) {
            buf[n++] = (char)(hi * 16 + lo);
            s += 2;
        } else {
            buf[n++] = *s;
        }
    }
    buf[n] = '\0';
    return buf;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    (void)visible;
    if (!functions || !functions->allocateMemory || !functions->freeMemory) return NULL;
    /* a stand-in to report through before the instance exists */
    Instance early = {.logger = functions->logger, .environment = functions->componentEnvironment,
                      .name = (char *)(instanceName ? instanceName : "?"), .logging_on = 1};
    if (!instanceName || !*instanceName) {
        fail(&early, "fmi2Instantiate", "no instance name");
        return NULL;
    }
    if (fmuType != fmi2ModelExchange && fmuType != fmi2CoSimulation) {
        fail(&early, "fmi2Instantiate", "unknown FMU type %d", (int)fmuType);
        return NULL;
    }
    if (!fmuGUID || strcmp(fmuGUID, FMU_GUID) != 0) {
        fail(&early, "fmi2Instantiate",
             "GUID '%s' is not this FMU's (%s): its modelDescription.xml is another model's",
             fmuGUID ? fmuGUID : "(null)", FMU_GUID);
        return NULL;
    }
    /* this FMU reads no resource, but a resource location given must be there */
    char path[4096];
    struct stat info;
    if (fmuResourceLocation && uri_path(fmuResourceLocation, path, sizeof path) &&
        (stat(path, &info) != 0 || !S_ISDIR(info.st_mode))) {
        fail(&early, "fmi2Instantiate", "the resource location %s is not a directory",
             fmuResourceLocation);
        return NULL;
    }
    Instance *inst = functions->allocateMemory(1, sizeof *inst);
    size_t name_size = strlen(instanceName) + 1;
    char *name = functions->allocateMemory(name_size, 1);
    if (!inst || !name) {
        if (inst) functions->freeMemory(inst);
        if (name) functions->freeMemory(name);
        fail(&early, "fmi2Instantiate", "out of memory");
        return NULL;
    }
    memset(inst, 0, sizeof *inst);
    memcpy(name, instanceName, name_size);
    inst->logger = functions->logger;
    inst->free_memory = functions->freeMemory;
    inst->environment = functions->componentEnvironment;
    inst->name = name;
    inst->type = fmuType;
    inst->logging_on = loggingOn != fmi2False;
    fmi2Reset(inst);
    say(inst, fmi2OK, "logAll", "fmi2Instantiate: %s for %s", FMU_GUID,
        fmuType == fmi2CoSimulation ? "Co-Simulation" : "Model Exchange");
    return inst;
}

void fmi2FreeInstance(fmi2Component c)
{
    Instance *inst = c;
    if (!inst) return;
    ida_free(inst);
    fmi2CallbackFreeMemory free_memory = inst->free_memory;
    free_memory(inst->name);
    free_memory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Instance *inst = c;
    (void)stopTimeDefined; (void)stopTime; /* IDA stops at each communication point anyway */
    if (refuse(inst, "fmi2SetupExperiment", IN(PHASE_INSTANTIATED))) return fmi2Error;
    if (toleranceDefined) {
        if (!(tolerance > 0) || !isfinite(tolerance))
            return fail(inst, "fmi2SetupExperiment", "tolerance %g is not > 0", tolerance);
        /* bond simulate's ratio: atol = rtol / 100 */
        inst->rtol = tolerance;
        inst->atol = tolerance * 1e-2;
    }
    if (!isfinite(startTime)) return fail(inst, "fmi2SetupExperiment", "start time not finite");
    inst->t = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2EnterInitializationMode", IN(PHASE_INSTANTIATED))) return fmi2Error;
    settle_params(inst);
    M_(initial_state)(&inst->p, inst->x);
    changed(inst);
    inst->phase = PHASE_INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2ExitInitializationMode", IN(PHASE_INITIALIZATION))) return fmi2Error;
    settle_params(inst);
    M_(initial_state)(&inst->p, inst->x);
    changed(inst);
#if M_(N_MODES) > 0
    if (start_modes(inst) != 0) {
        inst->phase = PHASE_ERROR;
        return fail(inst, "fmi2ExitInitializationMode", "a switch function is not finite at t = %.17g",
                    inst->t);
    }
#endif
    if (inst->type == fmi2CoSimulation) {
        if (ida_start(inst, "fmi2ExitInitializationMode") != fmi2OK) {
            inst->phase = PHASE_ERROR;
            return fmi2Error;
        }
        inst->phase = PHASE_CONTINUOUS;
    } else {
        inst->phase = PHASE_EVENT;
    }
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2Terminate", IN(PHASE_EVENT) | IN(PHASE_CONTINUOUS) | IN(PHASE_ERROR)))
        return fmi2Error;
    inst->phase = PHASE_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Instance *inst = c;
    if (!inst) return fmi2Error;
    ida_free(inst);
    M_(params_default)(&inst->p);
    memset(inst->param_set, 0, sizeof inst->param_set);
    inst->params_settled = 1;
    memset(inst->u, 0, sizeof inst->u);
    inst->t = 0;
    inst->rtol = 1e-8; /* bond simulate's defaults */
    inst->atol = 1e-10;
    inst->restart = 0;
    M_(initial_state)(&inst->p, inst->x);
    changed(inst);
    inst->phase = PHASE_INSTANTIATED;
    return fmi2OK;
}

/* ---- Values ---- */

/* The value of variable r (< N_VR) at the instance's point. */
static double value_of(Instance *inst, fmi2ValueReference r)
{
    if (below(r, VR_DER0)) return inst->x[r - VR_STATE0];
    if (below(r, VR_PARAM0)) {
        if (compute_rates(inst) != 0)
            say(inst, fmi2Warning, "logAll", "fmi2GetReal: a rate is not finite at t = %g", inst->t);
        return inst->xdot[r - VR_DER0];
    }
    if (below(r, VR_INPUT0))
        return *(const double *)((const char *)&inst->p + M_(param_offsets)[r - VR_PARAM0]);
    if (below(r, VR_OUTPUT0)) return inst->u[r - VR_INPUT0];
    if (below(r, VR_H)) {
        compute_outputs(inst);
        return inst->out[r - VR_OUTPUT0];
    }
    if (!below(r, VR_ALG0)) { /* a DAE's algebraic unknown */
        if (compute_rates(inst) != 0)
            say(inst, fmi2Warning, "logAll", "fmi2GetReal: the algebraic equations are not "
                "solved at t = %g", inst->t);
        return inst->x[NX + (r - VR_ALG0)];
    }
    return M_(energy)(inst->t, inst->x, model_yp(inst), inst->u, &inst->p);
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    Instance *inst = c;
    if (refuse(inst, "fmi2GetReal", ~(IN(PHASE_ERROR)))) return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(inst, "fmi2GetReal", "no arrays");
    if (inst->phase == PHASE_INITIALIZATION && !inst->params_settled) {
        settle_params(inst);
        M_(initial_state)(&inst->p, inst->x);
        changed(inst);
    }
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] >= N_VR)
            return fail(inst, "fmi2GetReal", "no variable has value reference %u", vr[i]);
        value[i] = value_of(inst, vr[i]);
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    Instance *inst = c;
    if (refuse(inst, "fmi2SetReal", IN(PHASE_INSTANTIATED) | IN(PHASE_INITIALIZATION) |
                                        IN(PHASE_EVENT) | IN(PHASE_CONTINUOUS)))
        return fmi2Error;
    if (nvr > 0 && (!vr || !value)) return fail(inst, "fmi2SetReal", "no arrays");
    int before_run = inst->phase == PHASE_INSTANTIATED || inst->phase == PHASE_INITIALIZATION;
    for (size_t i = 0; i < nvr; i++) {
        fmi2ValueReference r = vr[i];
        if (!below(r, VR_PARAM0) && below(r, VR_INPUT0)) {
            if (M_(param_derived)[r - VR_PARAM0])
                return fail(inst, "fmi2SetReal",
                            "parameter '%s' is derived from the others (a calculatedParameter): "
                            "set those instead", M_(param_names)[r - VR_PARAM0]);
            if (!before_run)
                return fail(inst, "fmi2SetReal",
                            "parameter '%s' is fixed: set it before fmi2ExitInitializationMode",
                            M_(param_names)[r - VR_PARAM0]);
            inst->param_given[r - VR_PARAM0] = value[i];
            inst->param_set[r - VR_PARAM0] = 1;
            inst->params_settled = 0;
        } else if (!below(r, VR_INPUT0) && below(r, VR_OUTPUT0)) {
            if (inst->u[r - VR_INPUT0] != value[i]) inst->restart = inst->ida != NULL;
            inst->u[r - VR_INPUT0] = value[i];
        } else {
            return fail(inst, "fmi2SetReal", "value reference %u is not a parameter or an input",
                        r);
        }
    }
    changed(inst);
    return fmi2OK;
}

/* The model has no Integer, Boolean or String variables. */
static fmi2Status no_such_variables(fmi2Component c, const char *function, size_t nvr)
{
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return fail(c, function, "the model has no variable of this type");
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    (void)vr; (void)value;
    return no_such_variables(c, "fmi2GetInteger", nvr);
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    (void)vr; (void)value;
    return no_such_variables(c, "fmi2GetBoolean", nvr);
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    (void)vr; (void)value;
    return no_such_variables(c, "fmi2GetString", nvr);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    (void)vr; (void)value;
    return no_such_variables(c, "fmi2SetInteger", nvr);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    (void)vr; (void)value;
    return no_such_variables(c, "fmi2SetBoolean", nvr);
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)vr; (void)value;
    return no_such_variables(c, "fmi2SetString", nvr);
}

/* ---- FMU states: not supported (canGetAndSetFMUstate, canSerializeFMUstate false) ---- */

static fmi2Status no_fmu_state(fmi2Component c, const char *function)
{
    if (!c) return fmi2Error;
    return fail(c, function, "not supported (canGetAndSetFMUstate is false)");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return no_fmu_state(c, "fmi2GetFMUstate");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return no_fmu_state(c, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return no_fmu_state(c, "fmi2FreeFMUstate");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate; (void)size;
    return no_fmu_state(c, "fmi2SerializedFMUstateSize");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size)
{
    (void)FMUstate; (void)serializedState; (void)size;
    return no_fmu_state(c, "fmi2SerializeFMUstate");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate)
{
    (void)FMUstate; (void)serializedState; (void)size;
    return no_fmu_state(c, "fmi2DeSerializeFMUstate");
}

/* ---- Directional derivatives ----
 *
 * From MODEL.c's symbolic Jacobians: df/dx (MODEL_jacobian), the equations in the inputs
 * (MODEL_input_jacobian) and the outputs' and H's in y, y' and u (MODEL_output_jacobian). For
 * the knowns' direction (dx, du):
 *   an ODE:  dx' = f_x dx + f_u du
 *   a DAE:   F(t, x_d, z, u) = 0 with z = (x_d', x_a), x_a' held at 0 (Model Exchange):
 *            dF/dz dz = -(F_x dx + F_u du), dF/dz as dae_factor makes it, F_x = J(0)'s
 *            state columns; dx' = dz's first NX entries, dx_a the rest
 *   both:    d(out) = G_y dy + G_y' dy' + G_u du. */

/* dv += values * direction on a CSC pattern: column c of direction[c] (n_cols). */
static void add_product(const int *colptr, const int *rows, const double *values, int n_cols,
                        const double *direction, double *dv)
{
    for (int c = 0; c < n_cols; c++) {
        if (direction[c] == 0) continue;
        for (int k = colptr[c]; k < colptr[c + 1]; k++) dv[rows[k]] += values[k] * direction[c];
    }
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    Instance *inst = c;
    const char *function = "fmi2GetDirectionalDerivative";
    if (refuse(inst, function, IN(PHASE_INITIALIZATION) | IN(PHASE_EVENT) | IN(PHASE_CONTINUOUS)))
        return fmi2Error;
    if (nUnknown > 0 && (!vUnknown_ref || !dvUnknown)) return fail(inst, function, "no arrays");
    if (nKnown > 0 && (!vKnown_ref || !dvKnown)) return fail(inst, function, "no arrays");
    if (inst->phase == PHASE_INITIALIZATION && !inst->params_settled) {
        settle_params(inst);
        M_(initial_state)(&inst->p, inst->x);
        changed(inst);
    }
    /* the direction: dy (the states; a DAE's algebraic entries follow), du */
    double dy[NU + 1], dyp[NU + 1], du[NI + 1], dout[NO + 2];
    memset(dy, 0, sizeof dy);
    memset(dyp, 0, sizeof dyp);
    memset(du, 0, sizeof du);
    memset(dout, 0, sizeof dout);
    for (size_t k = 0; k < nKnown; k++) {
        fmi2ValueReference r = vKnown_ref[k];
        if (below(r, VR_DER0)) dy[r] += dvKnown[k];
        else if (!below(r, VR_INPUT0) && below(r, VR_OUTPUT0)) du[r - VR_INPUT0] += dvKnown[k];
        else return fail(inst, function, "known %u is not a state or an input", r);
    }
    for (size_t i = 0; i < nUnknown; i++) {
        fmi2ValueReference r = vUnknown_ref[i];
        if (!(!below(r, VR_DER0) && below(r, VR_PARAM0)) && !(!below(r, VR_OUTPUT0) &&
                                                                      r < (unsigned)VR_ALG0))
            return fail(inst, function, "unknown %u is not a derivative, an output or H", r);
    }
    if (compute_rates(inst) != 0)
        return fail(inst, function, "the derivatives are not finite (or not solved) at t = %g",
                    inst->t);
    const double *yp = model_yp(inst);
#if DAE
    if (dae_factor(inst) != 0 ||
        M_(input_jacobian)(inst->t, inst->x, yp, inst->u, &inst->p, inst->ujac) != 0)
        return fail(inst, function, "the Jacobian is not finite (or singular) at t = %g", inst->t);
    double *b = N_VGetArrayPointer(inst->newton_b);
    for (int i = 0; i < NU; i++) b[i] = 0;
    add_product(M_(jac_colptr), M_(jac_rows), inst->jac0, NX, dy, b); /* F_x dx */
    add_product(M_(input_jac_colptr), M_(input_jac_rows), inst->ujac, NI, du, b);
    for (int i = 0; i < NU; i++) b[i] = -b[i];
    if (dae_back_solve(inst) != 0)
        return fail(inst, function, "the algebraic equations' Jacobian is singular at t = %g",
                    inst->t);
    const double *dz = N_VGetArrayPointer(inst->newton_x);
    for (int i = 0; i < NU; i++) {
        if (i < NX) dyp[i] = dz[i];
        else dy[i] = dz[i];
    }
#else
    if ((NX > 0 && M_(jacobian)(inst->t, inst->x, inst->u, &inst->p, inst->jac) != 0) ||
        M_(input_jacobian)(inst->t, inst->x, inst->u, &inst->p, inst->ujac) != 0)
        return fail(inst, function, "the Jacobian is not finite at t = %g", inst->t);
    add_product(M_(jac_colptr), M_(jac_rows), inst->jac, NX, dy, dyp);
    add_product(M_(input_jac_colptr), M_(input_jac_rows), inst->ujac, NI, du, dyp);
#endif
    int wants_output = 0;
    for (size_t i = 0; i < nUnknown; i++) wants_output |= !below(vUnknown_ref[i], VR_OUTPUT0);
    if (wants_output) {
        if (M_(output_jacobian)(inst->t, inst->x, yp, inst->u, &inst->p, inst->ojac) != 0)
            return fail(inst, function, "the outputs' Jacobian is not finite at t = %g", inst->t);
        const int *colptr = M_(output_jac_colptr), *rows = M_(output_jac_rows);
        add_product(colptr, rows, inst->ojac, NU, dy, dout);
        add_product(colptr + NU, rows, inst->ojac, NU, dyp, dout);
        add_product(colptr + 2 * NU, rows, inst->ojac, NI, du, dout);
    }
    for (size_t i = 0; i < nUnknown; i++) {
        fmi2ValueReference r = vUnknown_ref[i];
        dvUnknown[i] = below(r, VR_PARAM0) ? dyp[r - VR_DER0] : dout[r - VR_OUTPUT0];
    }
    return fmi2OK;
}

/* ---- Model Exchange ---- */

fmi2Status fmi2EnterEventMode(fmi2Component c)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2EnterEventMode", IN(PHASE_EVENT) | IN(PHASE_CONTINUOUS)))
        return fmi2Error;
    inst->phase = PHASE_EVENT;
    return fmi2OK;
}

fmi2Status fmi2NewDiscreteStates(fmi2Component c, fmi2EventInfo *fmi2eventInfo)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2NewDiscreteStates", IN(PHASE_EVENT))) return fmi2Error;
    if (!fmi2eventInfo) return fail(inst, "fmi2NewDiscreteStates", "no event info");
#if M_(N_MODES) > 0
    /* the switched laws' modes, from the indicators' signs since the last event */
    double g[NM];
    if (M_(switches)(inst->t, inst->x, NULL, inst->u, &inst->p, g) != 0)
        return fail(inst, "fmi2NewDiscreteStates", "a switch function is not finite at t = %.17g",
                    inst->t);
    int switched = switch_modes(inst, g);
    if (switched > 0)
        say(inst, fmi2OK, "logAll", "fmi2NewDiscreteStates: %d mode%s switched at t = %.17g",
            switched, switched == 1 ? "" : "s", inst->t);
#endif
    /* no discrete states but the modes (set once: no iteration needed), no time events */
    fmi2eventInfo->newDiscreteStatesNeeded = fmi2False;
    fmi2eventInfo->terminateSimulation = fmi2False;
    fmi2eventInfo->nominalsOfContinuousStatesChanged = fmi2False;
    fmi2eventInfo->valuesOfContinuousStatesChanged = fmi2False;
    fmi2eventInfo->nextEventTimeDefined = fmi2False;
    fmi2eventInfo->nextEventTime = 0;
    return fmi2OK;
}

fmi2Status fmi2EnterContinuousTimeMode(fmi2Component c)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2EnterContinuousTimeMode", IN(PHASE_EVENT))) return fmi2Error;
    inst->phase = PHASE_CONTINUOUS;
    return fmi2OK;
}

fmi2Status fmi2CompletedIntegratorStep(fmi2Component c,
                                       fmi2Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi2Boolean *enterEventMode,
                                       fmi2Boolean *terminateSimulation)
{
    Instance *inst = c;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (refuse(inst, "fmi2CompletedIntegratorStep", IN(PHASE_CONTINUOUS))) return fmi2Error;
    if (enterEventMode) *enterEventMode = fmi2False;
#if M_(N_MODES) > 0
    /* an event when an indicator changed sign since the last one */
    double g[NM];
    if (M_(switches)(inst->t, inst->x, NULL, inst->u, &inst->p, g) != 0)
        return fail(inst, "fmi2CompletedIntegratorStep",
                    "a switch function is not finite at t = %.17g", inst->t);
    for (int m = 0; m < NM && enterEventMode; m++)
        if (sign_of(g[m]) != sign_of(inst->indicators[m])) *enterEventMode = fmi2True;
#endif
    if (terminateSimulation) *terminateSimulation = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2SetTime(fmi2Component c, fmi2Real time)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2SetTime", IN(PHASE_EVENT) | IN(PHASE_CONTINUOUS))) return fmi2Error;
    if (inst->type != fmi2ModelExchange) return fail(inst, "fmi2SetTime", "Model Exchange only");
    inst->t = time;
    changed(inst);
    return fmi2OK;
}

fmi2Status fmi2SetContinuousStates(fmi2Component c, const fmi2Real x[], size_t nx)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2SetContinuousStates", IN(PHASE_CONTINUOUS))) return fmi2Error;
    if (inst->type != fmi2ModelExchange)
        return fail(inst, "fmi2SetContinuousStates", "Model Exchange only");
    if (nx != (size_t)NX || (nx > 0 && !x))
        return fail(inst, "fmi2SetContinuousStates", "%zu states given, the model has %d", nx,
                    NX);
    for (size_t i = 0; i < nx; i++) inst->x[i] = x[i];
    changed(inst);
    return fmi2OK;
}

fmi2Status fmi2GetDerivatives(fmi2Component c, fmi2Real derivatives[], size_t nx)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2GetDerivatives", IN(PHASE_INITIALIZATION) | IN(PHASE_EVENT) |
                                               IN(PHASE_CONTINUOUS) | IN(PHASE_TERMINATED)))
        return fmi2Error;
    if (nx != (size_t)NX || (nx > 0 && !derivatives))
        return fail(inst, "fmi2GetDerivatives", "%zu derivatives asked, the model has %d", nx, NX);
    int bad = compute_rates(inst);
    for (size_t i = 0; i < nx; i++) derivatives[i] = inst->xdot[i];
    if (bad && DAE) {
        say(inst, fmi2Warning, "logAll", "fmi2GetDerivatives: the algebraic equations are not "
            "solved at t = %g (Newton's method did not converge)", inst->t);
        return fmi2Discard;
    }
    if (bad) {
        say(inst, fmi2Warning, "logAll", "fmi2GetDerivatives: d(%s)/dt is not finite at t = %g",
            M_(state_names)[bad - 1], inst->t);
        return fmi2Discard; /* the importer may try a smaller step */
    }
    return fmi2OK;
}

fmi2Status fmi2GetEventIndicators(fmi2Component c, fmi2Real eventIndicators[], size_t ni)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2GetEventIndicators", IN(PHASE_INITIALIZATION) | IN(PHASE_EVENT) |
                                                   IN(PHASE_CONTINUOUS) | IN(PHASE_TERMINATED)))
        return fmi2Error;
    if (ni != (size_t)NM || (ni > 0 && !eventIndicators))
        return fail(inst, "fmi2GetEventIndicators", "%zu indicators asked, the model has %d", ni,
                    NM);
#if M_(N_MODES) > 0
    if (M_(switches)(inst->t, inst->x, NULL, inst->u, &inst->p, eventIndicators) != 0) {
        say(inst, fmi2Warning, "logAll", "fmi2GetEventIndicators: not finite at t = %g", inst->t);
        return fmi2Discard;
    }
#else
    (void)eventIndicators;
#endif
    return fmi2OK;
}

fmi2Status fmi2GetContinuousStates(fmi2Component c, fmi2Real x[], size_t nx)
{
    Instance *inst = c;
    if (refuse(inst, "fmi2GetContinuousStates", IN(PHASE_INITIALIZATION) | IN(PHASE_EVENT) |
                                                    IN(PHASE_CONTINUOUS) | IN(PHASE_TERMINATED)))
        return fmi2Error;
    if (nx != (size_t)NX || (nx > 0 && !x))
        return fail(inst, "fmi2GetContinuousStates", "%zu states asked, the model has %d", nx, NX);
    for (size_t i = 0; i < nx; i++) x[i] = inst->x[i];
    return fmi2OK;
}

fmi2Status fmi2GetNominalsOfContinuousStates(fmi2Component c, fmi2Real x_nominal[], size_t nx)
{
    Instance *inst = c;
    if (!inst) return fmi2Error;
    if (nx != (size_t)NX || (nx > 0 && !x_nominal))
        return fail(inst, "fmi2GetNominalsOfContinuousStates", "%zu states asked, the model has %d",
                    nx, NX);
    for (size_t i = 0; i < nx; i++) x_nominal[i] = 1.0;
    return fmi2OK;
}

/* ---- Co-Simulation ---- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return fail(c, "fmi2SetRealInputDerivatives", "not supported (canInterpolateInputs false)");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    (void)vr; (void)order; (void)value;
    if (!c) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    return fail(c, "fmi2GetRealOutputDerivatives", "not supported (maxOutputDerivativeOrder 0)");
}

#if M_(N_MODES) > 0
/* At an event inside fmi2DoStep (IDA stopped at a zero of a switch function, t): as bond
 * simulate's handle_event, the modes switch to the side each crossing went to, y' follows, IDA
 * restarts; a new mode whose switch function heads straight back is a sliding mode, an error. */
static fmi2Status cs_event(Instance *inst, double t)
{
    const char *function = "fmi2DoStep";
    double *ys = N_VGetArrayPointer(inst->y), *yps = N_VGetArrayPointer(inst->yp);
    int crossing[NM], flag;
    double g[NM], moved_g[NM], moved[NX + 1];
    if ((flag = IDAGetRootInfo(inst->ida, crossing)) != IDA_SUCCESS)
        return fail(inst, function, "IDAGetRootInfo failed (flag %d)", flag);
    if (M_(switches)(t, ys, yps, inst->u, &inst->p, g) != 0)
        return fail(inst, function, "a switch function is not finite at t = %.17g", t);
    M_(set_modes)(g, crossing, inst->p.M_(MODES));
    if (M_(rates)(t, ys, inst->u, &inst->p, yps) != 0)
        return fail(inst, function, "the rates are not finite after the event at t = %.17g", t);
    if ((flag = IDAReInit(inst->ida, t, inst->y, inst->yp)) != IDA_SUCCESS)
        return fail(inst, function, "IDAReInit failed (flag %d)", flag);
    double h = 1e-7 * (1 + fabs(t));
    for (int i = 0; i < NX; i++) moved[i] = ys[i] + h * yps[i];
    if (M_(switches)(t + h, moved, yps, inst->u, &inst->p, moved_g) == 0)
        for (int m = 0; m < NM; m++)
            if (crossing[m] && (moved_g[m] - g[m]) / h * crossing[m] < 0)
                return fail(inst, function, "sliding mode at t = %.12g: switch %d (%s 0) switches "
                            "both ways (both sides push into its switching surface)", t, m,
                            M_(mode_ops)[m]);
    return fmi2OK;
}
#endif

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Instance *inst = c;
    const char *function = "fmi2DoStep";
    (void)noSetFMUStatePriorToCurrentPoint;
    if (refuse(inst, function, IN(PHASE_CONTINUOUS))) return fmi2Error;
    if (inst->type != fmi2CoSimulation) return fail(inst, function, "Co-Simulation only");
    if (!(communicationStepSize > 0) || !isfinite(communicationStepSize))
        return fail(inst, function, "communication step size %g is not > 0",
                    communicationStepSize);
    /* the step starts where the last one ended (to rounding: importers add up their steps) */
    double slack = 1e-12 * fmax(1.0, fabs(inst->t)) + 1e-9 * communicationStepSize;
    if (fabs(currentCommunicationPoint - inst->t) > slack)
        return fail(inst, function, "the step starts at %.17g, the FMU is at %.17g",
                    currentCommunicationPoint, inst->t);
    double t_end = currentCommunicationPoint + communicationStepSize;
    if (NU > 0) {
        if (inst->restart && ida_start(inst, function) != fmi2OK) {
            inst->phase = PHASE_ERROR;
            return fmi2Error;
        }
        int flag = IDASetStopTime(inst->ida, t_end);
        sunrealtype t_reached = inst->t;
        if (flag == IDA_SUCCESS)
            flag = IDASolve(inst->ida, t_end, &t_reached, inst->y, inst->yp, IDA_NORMAL);
#if M_(N_MODES) > 0
        while (flag == IDA_ROOT_RETURN) { /* an event: switch, restart, on to t_end */
            if (cs_event(inst, t_reached) != fmi2OK) {
                inst->phase = PHASE_ERROR;
                return fmi2Error;
            }
            flag = t_reached >= t_end ? IDA_SUCCESS : IDASetStopTime(inst->ida, t_end);
            if (flag == IDA_SUCCESS && t_reached < t_end)
                flag = IDASolve(inst->ida, t_end, &t_reached, inst->y, inst->yp, IDA_NORMAL);
        }
#endif
        if (flag < 0) {
            inst->phase = PHASE_ERROR;
            return fail(inst, function, "IDA failed at t = %.9g (flag %d)", (double)t_reached,
                        flag);
        }
        const double *ys = N_VGetArrayPointer(inst->y), *yps = N_VGetArrayPointer(inst->yp);
        for (int i = 0; i < NU; i++) inst->x[i] = ys[i];
        /* a DAE: IDA's y' is the warm start of the algebraic solve at the new point (and its
         * algebraic unknowns' derivatives are IDA's) */
        for (int i = 0; DAE && i < NU; i++) inst->xdot[i] = yps[i];
    }
    inst->t = t_end;
    changed(inst);
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    if (!c) return fmi2Error;
    return fail(c, "fmi2CancelStep", "fmi2DoStep never returns fmi2Pending here");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s; (void)value;
    if (!c) return fmi2Error;
    return fail(c, "fmi2GetStatus", "fmi2DoStep is synchronous: no status to ask for");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Instance *inst = c;
    if (!inst) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || !value)
        return fail(inst, "fmi2GetRealStatus", "only fmi2LastSuccessfulTime");
    *value = inst->t;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s; (void)value;
    if (!c) return fmi2Error;
    return fail(c, "fmi2GetIntegerStatus", "no integer status");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Instance *inst = c;
    if (!inst) return fmi2Error;
    if (s != fmi2Terminated || !value)
        return fail(inst, "fmi2GetBooleanStatus", "only fmi2Terminated");
    *value = fmi2False; /* the model never asks to stop */
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s; (void)value;
    if (!c) return fmi2Error;
    return fail(c, "fmi2GetStringStatus", "no string status");
}
