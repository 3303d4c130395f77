/* A value that is not finite stops a run (issue 12): every state, rate, signal, output and H of
 * a row is checked before the row is delivered, and the error names the first one that is not
 * finite, with its file:line and the time; the rows before it are delivered, and are finite.
 *
 * The models' failure times come from their closed forms:
 *   - an output (p-p)/(p-p) is NaN at t = 0;
 *   - an output 1/(1 - t) is inf at exactly t = 1 (a row time when dt = 0.25);
 *   - a TF of modulus 0 makes the rate of the inertia behind it 1/0 = inf at t = 0;
 *   - a switching law of the dynamics whose condition is NaN (sqrt(-1)) is refused at t = 0,
 *     at the law's line (a law only a row reads is evaluated there, and NaN > 0 is false);
 *   - a negative stiffness, q'' = q - 0.5 q' (C = -1, I = 1, R = 0.5), grows as e^(λ t) with
 *     λ = (-0.5 + sqrt(4.25)) / 2; the powers and H overflow when the momentum or the charge
 *     passes sqrt(DBL_MAX) ≈ 1.34e154, which the closed form puts near t = 455. The run must
 *     stop there (within the few time units one decade of growth takes, ln(10)/λ ≈ 2.9), not
 *     when the states themselves overflow near t = 909, and its message must not blame dt. */
#include <float.h>
#include <math.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

typedef struct {
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
    BgDiags *diags;
    Rows rows;
    BgSimStats stats;
    BgStatus status;
} Run;

static void run_text(Run *run, const char *text, double t_end, double dt)
{
    memset(run, 0, sizeof *run);
    run->diags = bg_diags_new();
    run->graph = bg_graph_load_memory(text, strlen(text), "nonfinite.xml", run->diags);
    run->system = run->graph ? bg_system_build(run->graph, run->diags) : NULL;
    run->model = run->system ? bg_model_compile(run->system, NULL, 0, NULL, 0, run->diags) : NULL;
    CHECK_MSG(run->model != NULL, "the model did not compile");
    if (!run->model) {
        print_diags(run->diags);
        run->status = BG_ERR_USAGE;
        return;
    }
    run->status = simulate_rows(run->model, t_end, dt, 1e-8, 1e-10, &run->rows, &run->stats,
                                run->diags);
}

static void run_free(Run *run)
{
    free(run->rows.data);
    bg_model_free(run->model);
    bg_system_free(run->system);
    bg_graph_free(run->graph);
    bg_diags_free(run->diags);
}

/* The run's one error; NULL (and a failed check) unless there is exactly one. */
static const BgDiag *the_error(const Run *run)
{
    const BgDiag *error = NULL;
    int n = 0;
    for (int i = 0; i < bg_diags_count(run->diags); i++)
        if (bg_diags_get(run->diags, i)->severity == BG_ERROR) {
            error = bg_diags_get(run->diags, i);
            n++;
        }
    CHECK_MSG(n == 1, "expected one error, got %d", n);
    if (n != 1) print_diags(run->diags);
    return n == 1 ? error : NULL;
}

/* The error is at line of nonfinite.xml and says each of the texts. */
static void check_error(const Run *run, int line, const char *const *texts, int n_texts)
{
    const BgDiag *error = the_error(run);
    if (!error) return;
    CHECK_MSG(error->file && strcmp(error->file, "nonfinite.xml") == 0 && error->line == line,
              "error at %s:%d, expected nonfinite.xml:%d: %s", error->file ? error->file : "?",
              error->line, line, error->message);
    for (int k = 0; k < n_texts; k++)
        CHECK_MSG(strstr(error->message, texts[k]) != NULL, "expected \"%s\" in: %s", texts[k],
                  error->message);
}

/* Every cell of every row delivered is finite. */
static void check_rows_finite(const Run *run)
{
    int finite = 1;
    for (int r = 0; r < run->rows.n_rows; r++)
        for (int c = 0; c < run->rows.n_columns; c++) finite &= isfinite(rows_cell(&run->rows, r, c));
    CHECK_MSG(finite, "a row delivered holds a value that is not finite");
}

static const char nan_output[] =
    "<bondgraph>\n"
    "  <Se id=\"u\" effort=\"1\"/><R id=\"r\" resistance=\"2\"/>\n"
    "  <I id=\"m\" inertance=\"1\" state=\"p\"/><one id=\"j\"/>\n"
    "  <bond id=\"b1\" from=\"u\" to=\"j\"/><bond id=\"b2\" from=\"j\" to=\"r\"/>\n"
    "  <bond id=\"b3\" from=\"j\" to=\"m\"/>\n"
    "  <output name=\"y\" value=\"(p - p)/(p - p)\"/>\n"
    "</bondgraph>\n";

/* A model that cannot start: no row, and the one error, at the line of marker, says text. */
static void check_stops_at_start(const char *text, const char *marker, const char *expected)
{
    Run run;
    run_text(&run, text, 1, 0.1);
    CHECK(run.status == BG_ERR_EVAL);
    CHECK(run.rows.n_rows == 0 && run.stats.rows == 0);
    check_error(&run, line_of_marker(text, marker), &expected, 1);
    run_free(&run);
}

static void test_nan_output(void)
{
    check_stops_at_start(nan_output, "<output", "signal 'y' is NaN at t = 0: the run stops there "
                                                "(no row is written)");
}

static const char late_output[] =
    "<bondgraph>\n"
    "  <C id=\"c\" capacitance=\"1\" state=\"q\" init=\"1\"/><R id=\"r\" resistance=\"1\"/>\n"
    "  <zero id=\"j\"/>\n"
    "  <bond id=\"b1\" from=\"j\" to=\"c\"/><bond id=\"b2\" from=\"j\" to=\"r\"/>\n"
    "  <signal name=\"s\" value=\"1/(1 - t)\"/>\n"
    "</bondgraph>\n";

static void test_late_output(void)
{
    Run run;
    run_text(&run, late_output, 2, 0.25);
    CHECK(run.status == BG_ERR_EVAL);
    /* rows at 0, 0.25, 0.5, 0.75; the one at 1 is the first with 1/(1 - t) = 1/0 */
    CHECK_MSG(run.rows.n_rows == 4, "%d rows", run.rows.n_rows);
    CHECK(run.stats.rows == run.rows.n_rows);
    if (run.rows.n_rows == 4) CHECK(rows_cell(&run.rows, 3, 0) == 0.75);
    check_rows_finite(&run);
    const char *texts[] = {"signal 's' is inf at t = 1", "the rows up to t = 0.75 are written"};
    check_error(&run, line_of_marker(late_output, "<signal"), texts, 2);
    run_free(&run);
}

static const char zero_modulus[] =
    "<bondgraph>\n"
    "  <Se id=\"u\" effort=\"1\"/>\n"
    "  <TF id=\"t\" modulus=\"0\"/>\n"
    "  <I id=\"m\" inertance=\"1\" state=\"p\"/>\n"
    "  <bond id=\"b1\" from=\"u\" to=\"t\"/><bond id=\"b2\" from=\"t\" to=\"m\"/>\n"
    "</bondgraph>\n";

static void test_zero_modulus(void)
{
    check_stops_at_start(zero_modulus, "<I ", "the rate of state 'p' is inf at t = 0");
}

static const char nan_switch[] =
    "<bondgraph>\n"
    "  <signal name=\"s\" value=\"if(sqrt(x - 1) > 0, 1, 2)\"/>\n"
    "  <integral name=\"x\" rate=\"s\" init=\"0\"/>\n"
    "</bondgraph>\n";

static void test_nan_switch(void)
{
    check_stops_at_start(nan_switch, "<signal", "the switching condition of signal 's' is NaN at t = 0");
}

static const char runaway[] =
    "<bondgraph>\n"
    "  <C id=\"k\" capacitance=\"-1\" state=\"q\" init=\"1\"/>\n"
    "  <I id=\"m\" inertance=\"1\" state=\"p\"/>\n"
    "  <R id=\"r\" resistance=\"0.5\"/>\n"
    "  <one id=\"j\"/>\n"
    "  <bond id=\"b1\" from=\"j\" to=\"k\"/><bond id=\"b2\" from=\"j\" to=\"m\"/>\n"
    "  <bond id=\"b3\" from=\"j\" to=\"r\"/>\n"
    "</bondgraph>\n";

/* The error's time: the first "at t = " number of its message; NAN without one. */
static double error_time(const BgDiag *error)
{
    const char *at = error ? strstr(error->message, "at t = ") : NULL;
    return at ? strtod(at + 7, NULL) : NAN;
}

static void test_runaway(void)
{
    Run run;
    run_text(&run, runaway, 1000, 1);
    CHECK(run.status != BG_OK);
    check_rows_finite(&run);
    const BgDiag *error = the_error(&run);
    /* q(t) = c1 e^(l1 t) + c2 e^(l2 t) with q(0) = 1, q'(0) = p(0) = 0 */
    double l1 = (-0.5 + sqrt(4.25)) / 2, l2 = (-0.5 - sqrt(4.25)) / 2;
    double c1 = l2 / (l2 - l1);
    /* where the larger of |q| and |p| = l1 |q| reaches sqrt(DBL_MAX), for large t */
    double t_overflow = log(sqrt(DBL_MAX) / c1) / l1;
    double t_error = error_time(error);
    CHECK_MSG(fabs(t_error - t_overflow) < log(10) / l1, "stopped at t = %.9g, overflow at %.9g",
              t_error, t_overflow);
    CHECK_MSG(run.rows.n_rows > 0 && rows_cell(&run.rows, run.rows.n_rows - 1, 0) >= floor(t_error) - 1,
              "the rows stop at t = %g, before the failure at %g",
              run.rows.n_rows ? rows_cell(&run.rows, run.rows.n_rows - 1, 0) : -1.0, t_error);
    if (error) {
        CHECK_MSG(strstr(error->message, "dt") == NULL, "the message blames dt: %s", error->message);
        CHECK_MSG(strstr(error->message, "the largest state is 'q'"), "%s", error->message);
        CHECK(error->file && strcmp(error->file, "nonfinite.xml") == 0 &&
              error->line == line_of_marker(runaway, "<C "));
    }
    run_free(&run);
}

void suite_nonfinite(void)
{
    test_nan_output();
    test_late_output();
    test_zero_modulus();
    test_nan_switch();
    test_runaway();
}
