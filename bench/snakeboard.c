/* The snakeboard baseline of `make bench`: the closed loop of graphs/fig4.xml (the Fig. 2 board
 * of graphs/fig2.xml with the controller of graphs/controller.xml) written by hand in C and
 * solved with IDA the way libbond solves it, writing the same CSV as
 *
 *   bond simulate graphs/fig4.xml -t 30 --rtol 1e-10 --dt 0.01 -o FILE
 *
 *   build/bench/snakeboard [-o FILE]     (default: standard output)
 *
 * The equations are the ones the files give (see /work/shared/design/snakeboard.md for the
 * derivation), with the files' parameters and initial values: m 4, r 0.5, Jt 0.2, Jw 0.05;
 * kw 2, kt 1, a 1; phi(0) = phi_w(0) = 0.3, xt(0) = 1, everything else 0. The ten states are
 * the ten bond finds, in its order (the board's storage elements, its integrals, then the
 * controller's C elements): the controller's wheel spring keeps its own state phi_w (equal to
 * phi), as in the XML.
 *   beta = sqrt(m r^2 - Jt sin(phi)^2),  w = (a xt sin(phi)) (kt xt)  (the controller MTF's
 *   effort, = -u1),  y1 = alpha2/Jt - sin(phi)/beta alpha1  (psi dot)
 *   alpha1' = sin(phi)/beta w      alpha2' = -w          alpha3' = -kw phi_w
 *   x' = r cos(theta) cos(phi)/beta alpha1               y' = r sin(theta) cos(phi)/beta alpha1
 *   theta' = sin(phi)/beta alpha1  psi' = y1             phi' = alpha3/Jw
 *   xt' = a xt sin(phi) y1         phi_w' = alpha3/Jw
 * The CSV columns are bond's: t, the ten states, then the signals and outputs in bond's order
 * (the instances' signals and outputs, then fig4.xml's own output distance; the board's own
 * input signals u1 and u2 are still columns, though the controller replaces them as inputs;
 * the table `columns` below), and H = alpha1^2/2 + alpha2^2/(2 Jt) + alpha3^2/(2 Jw) + kt xt^2/2 +
 * kw phi_w^2/2.
 *
 * The IDA set-up is libbond's (libbond/solve.c) for an explicit ODE of 10 states: residual
 * y' - f(y), dense matrix and dense LU (bond's auto choice for at most 100 states), an
 * analytic Jacobian cj I - df/dy, rtol 1e-10 and bond's default atol 1e-10, y'(0) = f(y(0)) with
 * no IDACalcIC or IDASetId, IDASetMaxNumSteps(100000), IDASetStopTime(30), maximum order 5 (the
 * default), and one IDASolve(IDA_NORMAL) per output time k dt (the last one exactly t_end).
 * Numbers are written as bond writes them (format_number), fully buffered (one fwrite per row
 * into a 64 KiB stdio buffer).
 */
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <idas/idas.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sundials/sundials_types.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#if !defined(BENCH_NVECTOR_SERIAL) && defined(__has_include)
#if __has_include("../libbond/nvector.h")
#include "../libbond/nvector.h"
#define BENCH_NVECTOR_NEW(length, context) bg_nvector_new((length), (context))
#endif
#endif
#ifndef BENCH_NVECTOR_NEW
#define BENCH_NVECTOR_NEW(length, context) N_VNew_Serial((length), (context))
#endif

/* fig4.xml's parameters; A1 .. ph2 are fig2.xml's defaults for the board's (unused) inputs. */
static const double m = 4, r = 0.5, Jt = 0.2, Jw = 0.05, kw = 2, kt = 1, a = 1;
static const double x0 = 0, y0 = 0, phi0 = 0.3, xt0 = 1;
static const double A1 = 0.2, w1 = 1, A2 = 0.02, w2 = 1.5;
#define PI  3.14159265358979323846 /* bond's pi */
#define PH1 (PI / 2)
#define PH2 (PI / 2)

#define T_END             30.0
#define DT                0.01
#define RTOL              1e-10
#define ATOL              1e-10
#define MAX_STEPS         100000L
#define OUTPUT_TIME_SLACK 1e-9

enum { ALPHA1, ALPHA2, ALPHA3, X, Y, THETA, PSI, PHI, XT, PHI_W, N_STATES };

/* The CSV's values after the states (signals, outputs, H and the energy audit), and the columns
 * in bond's order: a value's index, states first (0 .. N_STATES - 1), then these. */
enum { T = N_STATES, U1, U2, BETA, Y1, Y2, CONTROLLER_PHI, DISTANCE, H, P_SUPPLY, P_DISS, E_ERR,
       N_VALUES };

/* clang-format off */
static const struct {
    const char *name;
    int value;
} columns[] = {
    {"t", T}, {"board.alpha1", ALPHA1}, {"board.alpha2", ALPHA2}, {"board.alpha3", ALPHA3},
    {"board.x", X}, {"board.y", Y}, {"board.theta", THETA}, {"board.psi", PSI},
    {"board.phi", PHI}, {"controller.xt", XT}, {"controller.phi_w", PHI_W},
    {"board.u1", U1}, {"board.u2", U2}, {"board.beta", BETA},
    {"board.y1", Y1}, {"board.y2", Y2}, {"controller.phi", CONTROLLER_PHI}, {"distance", DISTANCE}, {"H", H},
    {"P_supply", P_SUPPLY}, {"P_diss", P_DISS}, {"E_err", E_ERR},
};
/* clang-format on */
#define N_COLUMNS ((int)(sizeof columns / sizeof columns[0]))

static void rates(const double *s, double *rate)
{
    const double sp = sin(s[PHI]), cp = cos(s[PHI]);
    const double beta = sqrt(m * r * r - Jt * sp * sp);
    const double modulus = a * s[XT] * sp, w = modulus * (kt * s[XT]);
    const double y1 = s[ALPHA2] / Jt - sp / beta * s[ALPHA1];
    rate[ALPHA1] = sp / beta * w;
    rate[ALPHA2] = -w;
    rate[ALPHA3] = -kw * s[PHI_W];
    rate[X] = r * cos(s[THETA]) * cp / beta * s[ALPHA1];
    rate[Y] = r * sin(s[THETA]) * cp / beta * s[ALPHA1];
    rate[THETA] = sp / beta * s[ALPHA1];
    rate[PSI] = y1;
    rate[PHI] = s[ALPHA3] / Jw;
    rate[XT] = modulus * y1;
    rate[PHI_W] = s[ALPHA3] / Jw;
}

static int residual_fn(sunrealtype t, N_Vector y, N_Vector yp, N_Vector res, void *user)
{
    (void)t, (void)user;
    const double *rate = N_VGetArrayPointer(yp);
    double *out = N_VGetArrayPointer(res);
    rates(N_VGetArrayPointer(y), out);
    for (int i = 0; i < N_STATES; i++) out[i] = rate[i] - out[i];
    return 0;
}

/* df/dy by hand; IDA gets cj I - df/dy. With g = sin(phi)/beta and h = cos(phi)/beta,
 * d beta/d phi = -Jt sin cos/beta, so dg/dphi = cos/beta + Jt sin^2 cos/beta^3 and
 * dh/dphi = -sin/beta + Jt sin cos^2/beta^3. */
static int jacobian_fn(sunrealtype t, sunrealtype cj, N_Vector y, N_Vector yp, N_Vector res,
                       SUNMatrix matrix, void *user, N_Vector tmp1, N_Vector tmp2, N_Vector tmp3)
{
    (void)t, (void)yp, (void)res, (void)user, (void)tmp1, (void)tmp2, (void)tmp3;
    const double *s = N_VGetArrayPointer(y);
    const double sp = sin(s[PHI]), cp = cos(s[PHI]), st = sin(s[THETA]), ct = cos(s[THETA]);
    const double beta = sqrt(m * r * r - Jt * sp * sp), beta3 = beta * beta * beta;
    const double g = sp / beta, h = cp / beta;
    const double dg = cp / beta + Jt * sp * sp * cp / beta3;
    const double dh = -sp / beta + Jt * sp * cp * cp / beta3;
    const double a1 = s[ALPHA1], xt = s[XT];
    const double modulus = a * xt * sp, w = modulus * kt * xt;
    const double dw_dxt = 2 * a * kt * xt * sp, dw_dphi = a * kt * xt * xt * cp;
    const double y1 = s[ALPHA2] / Jt - g * a1;
    double f[N_STATES][N_STATES] = {{0}}; /* f[row][column] = d rate[row] / d s[column] */
    f[ALPHA1][PHI] = dg * w + g * dw_dphi;
    f[ALPHA1][XT] = g * dw_dxt;
    f[ALPHA2][PHI] = -dw_dphi;
    f[ALPHA2][XT] = -dw_dxt;
    f[ALPHA3][PHI_W] = -kw;
    f[X][ALPHA1] = r * ct * h;
    f[X][THETA] = -r * st * h * a1;
    f[X][PHI] = r * ct * dh * a1;
    f[Y][ALPHA1] = r * st * h;
    f[Y][THETA] = r * ct * h * a1;
    f[Y][PHI] = r * st * dh * a1;
    f[THETA][ALPHA1] = g;
    f[THETA][PHI] = dg * a1;
    f[PSI][ALPHA1] = -g;
    f[PSI][ALPHA2] = 1 / Jt;
    f[PSI][PHI] = -dg * a1;
    f[PHI][ALPHA3] = 1 / Jw;
    f[XT][ALPHA1] = -modulus * g;
    f[XT][ALPHA2] = modulus / Jt;
    f[XT][PHI] = a * xt * cp * y1 - modulus * dg * a1;
    f[XT][XT] = a * sp * y1;
    f[PHI_W][ALPHA3] = 1 / Jw;
    for (int c = 0; c < N_STATES; c++) {
        double *column = SUNDenseMatrix_Column(matrix, c);
        for (int i = 0; i < N_STATES; i++) column[i] = -f[i][c];
        column[c] += cj;
    }
    return 0;
}

/* ---- Numbers as bond's CSV writes them ----------------------------------------------------
 * The shortest decimal that strtod reads back as the same double (the digits of "%.*g" at the
 * smallest precision that round-trips), in fixed notation when the decimal exponent is in
 * [-4, 16) and as 1e+16 or 1e-05 otherwise. Written here independently of cli/csv.c (so that
 * the bench's byte-for-byte comparison checks bond's writer), with the usual fast path: one
 * "%.16e" gives 17 exact digits; the shortest form has at most 15 digits only if the 17 digits
 * rounded to 15 read back (DBL_DIG), else 16 if those do, else 17. Rounding the 17 digits is
 * x's own rounding except when the dropped digits are exactly "5" or "50" (a tie of the
 * rounded text, not of x): then snprintf rounds. Subnormals take the slow way. */

enum { NUMBER_MAX = 32 };

/* sign, digits[0 .. n) and the decimal exponent of the first digit, laid out as above */
static int lay_out(char *out, int negative, const char *digits, int n, int exponent)
{
    while (n > 1 && digits[n - 1] == '0') n--;
    char *p = out;
    if (negative) *p++ = '-';
    if (exponent < -4 || exponent >= 16) {
        *p++ = digits[0];
        if (n > 1) *p++ = '.', memcpy(p, digits + 1, (size_t)n - 1), p += n - 1;
        p += sprintf(p, "e%c%02d", exponent < 0 ? '-' : '+', abs(exponent));
    } else if (exponent >= 0) {
        for (int i = 0; i <= exponent; i++) *p++ = i < n ? digits[i] : '0';
        if (n > exponent + 1)
            *p++ = '.', memcpy(p, digits + exponent + 1, (size_t)(n - exponent - 1)),
            p += n - exponent - 1;
    } else {
        *p++ = '0', *p++ = '.';
        for (int i = 0; i < -exponent - 1; i++) *p++ = '0';
        memcpy(p, digits, (size_t)n), p += n;
    }
    *p = '\0';
    return (int)(p - out);
}

/* The digits and exponent of "%.*e" text with n digits. */
static void digits_of(const char *text, int n, char *digits, int *exponent)
{
    if (*text == '-') text++;
    digits[0] = text[0];
    if (n > 1) memcpy(digits + 1, text + 2, (size_t)n - 1);
    *exponent = atoi(strchr(text, 'e') + 1);
}

static int format_number(char *out, double x)
{
    char text[NUMBER_MAX + 8], digits17[17], digits[17];
    int exponent17, exponent;
    const int negative = signbit(x) != 0;
    if (!isfinite(x)) return sprintf(out, "%g", x);
    if (x == 0) return lay_out(out, negative, "0", 1, 0);
    if (fabs(x) < 1e-307) { /* subnormal territory: by the definition */
        int k = 1;
        for (; k < 17; k++) {
            snprintf(text, sizeof text, "%.*e", k - 1, x);
            if (strtod(text, NULL) == x) break;
        }
        snprintf(text, sizeof text, "%.*e", k - 1, x);
        digits_of(text, k, digits, &exponent);
        return lay_out(out, negative, digits, k, exponent);
    }
    snprintf(text, sizeof text, "%.16e", x);
    digits_of(text, 17, digits17, &exponent17);
    for (int k = 15; k <= 16; k++) {
        int tie = digits17[k] == '5', up = digits17[k] > '5';
        for (int i = k + 1; tie && i < 17; i++)
            if (digits17[i] != '0') tie = 0, up = 1;
        if (tie) {
            snprintf(text, sizeof text, "%.*e", k - 1, x);
            digits_of(text, k, digits, &exponent);
        } else {
            memcpy(digits, digits17, (size_t)k);
            exponent = exponent17;
            int i = k - 1;
            for (; up && i >= 0 && digits[i] == '9'; i--) digits[i] = '0';
            if (up && i >= 0)
                digits[i]++;
            else if (up)
                digits[0] = '1', exponent++;
        }
        int length = lay_out(out, negative, digits, k, exponent);
        if (strtod(out, NULL) == x) return length;
    }
    return lay_out(out, negative, digits17, 17, exponent17);
}

static void write_row(FILE *out, double t, const double *s)
{
    const double sp = sin(s[PHI]);
    const double beta = sqrt(m * r * r - Jt * sp * sp);
    double value[N_VALUES];
    memcpy(value, s, N_STATES * sizeof(double));
    value[T] = t;
    value[U1] = A1 * sin(w1 * t + PH1);
    value[U2] = A2 * sin(w2 * t + PH2);
    value[BETA] = beta;
    value[Y1] = s[ALPHA2] / Jt - sp / beta * s[ALPHA1];
    value[Y2] = s[ALPHA3] / Jw;
    value[CONTROLLER_PHI] = s[PHI];
    value[DISTANCE] = sqrt((s[X] - x0) * (s[X] - x0) + (s[Y] - y0) * (s[Y] - y0));
    value[H] = s[ALPHA1] * s[ALPHA1] / 2 + s[ALPHA2] * s[ALPHA2] / (2 * Jt) +
               s[ALPHA3] * s[ALPHA3] / (2 * Jw) + kt * s[XT] * s[XT] / 2 +
               kw * s[PHI_W] * s[PHI_W] / 2;
    /* the closed loop has no source and no resistor: nothing supplied, nothing dissipated, so
     * the energy error is how far H has drifted from its start */
    static double h0;
    if (t == 0) h0 = value[H];
    value[P_SUPPLY] = 0;
    value[P_DISS] = 0;
    value[E_ERR] = value[H] - h0;
    char line[N_COLUMNS * (NUMBER_MAX + 1) + 1];
    size_t used = 0;
    for (int i = 0; i < N_COLUMNS; i++) {
        if (i) line[used++] = ',';
        used += (size_t)format_number(line + used, value[columns[i].value]);
    }
    line[used++] = '\n';
    fwrite(line, 1, used, out);
}

static int fail(const char *what, int flag)
{
    fprintf(stderr, "snakeboard: %s failed (%d)\n", what, flag);
    return 1;
}

int main(int argc, char **argv)
{
    const char *output = NULL;
    if (argc == 3 && strcmp(argv[1], "-o") == 0)
        output = argv[2];
    else if (argc != 1) {
        fprintf(stderr, "usage: %s [-o FILE]   (fig4.xml by hand: -t 30 --rtol 1e-10 --dt 0.01)\n",
                argv[0]);
        return 2;
    }
    FILE *out = output ? fopen(output, "w") : stdout;
    if (!out) {
        fprintf(stderr, "snakeboard: %s: %s\n", output, strerror(errno));
        return 1;
    }
    static char buffer[1 << 16];
    setvbuf(out, buffer, _IOFBF, sizeof buffer);

    SUNContext context = NULL;
    if (SUNContext_Create(NULL, &context) != 0) return fail("SUNContext_Create", -1);
    N_Vector y = BENCH_NVECTOR_NEW(N_STATES, context), yp = BENCH_NVECTOR_NEW(N_STATES, context);
    if (!y || !yp) return fail("N_Vector", -1);
    double *s = N_VGetArrayPointer(y);
    memset(s, 0, N_STATES * sizeof(double));
    s[PHI] = phi0;
    s[XT] = xt0;
    s[PHI_W] = phi0;
    rates(s, N_VGetArrayPointer(yp));

    SUNMatrix matrix = SUNDenseMatrix(N_STATES, N_STATES, context);
    SUNLinearSolver solver = matrix ? SUNLinSol_Dense(y, matrix, context) : NULL;
    if (!solver) return fail("SUNLinSol_Dense", -1);
    void *ida = IDACreate(context);
    if (!ida) return fail("IDACreate", -1);
    int flag;
    if ((flag = IDAInit(ida, residual_fn, 0.0, y, yp)) != IDA_SUCCESS) return fail("IDAInit", flag);
    if ((flag = IDASStolerances(ida, RTOL, ATOL)) != IDA_SUCCESS)
        return fail("IDASStolerances", flag);
    if ((flag = IDASetLinearSolver(ida, solver, matrix)) != IDA_SUCCESS)
        return fail("IDASetLinearSolver", flag);
    if ((flag = IDASetJacFn(ida, jacobian_fn)) != IDA_SUCCESS) return fail("IDASetJacFn", flag);
    if ((flag = IDASetMaxNumSteps(ida, MAX_STEPS)) != IDA_SUCCESS)
        return fail("IDASetMaxNumSteps", flag);
    if ((flag = IDASetStopTime(ida, T_END)) != IDA_SUCCESS) return fail("IDASetStopTime", flag);

    for (int i = 0; i < N_COLUMNS; i++) fprintf(out, "%s%s", i ? "," : "", columns[i].name);
    fputc('\n', out);
    /* bond's output times: k dt, the last one t_end itself (t_end/dt within 1e-9 of an
     * integer counts as that integer) */
    const double ratio = T_END / DT, nearest = nearbyint(ratio);
    const long intervals = fabs(ratio - nearest) <= OUTPUT_TIME_SLACK * fmax(1.0, nearest)
                               ? (long)nearest
                               : (long)ceil(ratio);
    for (long k = 0; k <= intervals; k++) {
        const double t = k == intervals ? T_END : fmin((double)k * DT, T_END);
        if (k > 0) {
            sunrealtype t_reached = 0;
            if ((flag = IDASolve(ida, t, &t_reached, y, yp, IDA_NORMAL)) < 0)
                return fail("IDASolve", flag);
        }
        write_row(out, t, s);
    }
    IDAFree(&ida);
    SUNLinSolFree(solver);
    SUNMatDestroy(matrix);
    N_VDestroy(y);
    N_VDestroy(yp);
    SUNContext_Free(&context);
    int failed = ferror(out);
    failed |= output ? fclose(out) != 0 : fflush(out) != 0;
    if (failed) return fail("writing the CSV", errno);
    return 0;
}
