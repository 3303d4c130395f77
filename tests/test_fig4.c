/* Fig. 4: the controller attached to the snakeboard (graphs/fig4.xml on the Fig. 2 board,
 * graphs/fig4-basis2.xml on the Fig. 3 board). What the paper and the note claim, checked:
 *   - d(alpha1)/dt = a kt xt^2 sin(phi)^2 / beta >= 0: alpha1 never decreases, and the board
 *     moves forward (x grows);
 *   - the loop conserves H + kt xt^2/2 + kw phi^2/2 (computed here from the state columns, not
 *     from the H column);
 *   - the controller's wheel spring follows the board's wheel angle (phi_w = phi);
 *   - the closed loop is the same with either board: x, y, theta, psi, phi, xt agree.
 * Tolerances: rtol 1e-12, atol 1e-14. Over 30 s the measured energy drift is below 1e-9
 * relative and the two boards agree to about 1e-8; the checks use the 1e-8 and 1e-7. */
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"

#define MAX_ROWS 400
#define T_END 30.0

typedef struct {
    int n_rows, n_columns;
    double rows[MAX_ROWS][40];
} Run;

static int record(void *user, const double *row, int n_columns)
{
    Run *run = user;
    if (run->n_rows >= MAX_ROWS || n_columns > 40) return 1;
    memcpy(run->rows[run->n_rows++], row, (size_t)n_columns * sizeof(double));
    run->n_columns = n_columns;
    return 0;
}

typedef struct {
    BgGraph *graph;
    BgSystem *system;
    BgModel *model;
    Run run;
} Case;

static int simulate(const char *file, Case *c, const BgSetting *params, int n_params)
{
    memset(c, 0, sizeof *c);
    BgDiags *diags = bg_diags_new();
    c->graph = bg_graph_load(th_path(file), diags);
    c->system = c->graph ? bg_system_build(c->graph, diags) : NULL;
    c->model = c->system ? bg_model_compile(c->system, params, n_params, NULL, 0, diags) : NULL;
    BgStatus status = BG_ERR_USAGE;
    if (c->model) {
        BgSimOptions options;
        bg_sim_options_init(&options);
        options.t_end = T_END;
        options.dt = 0.1;
        options.rtol = 1e-12;
        options.atol = 1e-14;
        options.on_row = record;
        options.user = &c->run;
        status = bg_simulate(c->model, &options, NULL, diags);
    }
    CHECK_MSG(status == BG_OK, "%s did not simulate", file);
    if (status != BG_OK) {
        char line[1200];
        for (int i = 0; i < bg_diags_count(diags); i++) {
            bg_diag_format(bg_diags_get(diags, i), line, sizeof line);
            fprintf(stderr, "    %s\n", line);
        }
    }
    bg_diags_free(diags);
    return status == BG_OK ? 0 : -1;
}

static void release(Case *c)
{
    bg_model_free(c->model);
    bg_system_free(c->system);
    bg_graph_free(c->graph);
}

static int column(const Case *c, const char *name)
{
    int index = bg_model_column_index(c->model, name);
    CHECK_MSG(index >= 0, "no column %s", name);
    return index < 0 ? 0 : index;
}

static double param(const Case *c, const char *name)
{
    double value = NAN;
    CHECK_MSG(bg_model_param(c->model, name, &value) == 0, "no parameter %s", name);
    return value;
}

static void test_first_basis(const BgSetting *params, int n_params)
{
    Case c;
    if (simulate("graphs/fig4.xml", &c, params, n_params) < 0) {
        release(&c);
        return;
    }
    int a1 = column(&c, "board.alpha1"), a2 = column(&c, "board.alpha2"), a3 = column(&c, "board.alpha3");
    int x = column(&c, "board.x"), phi = column(&c, "board.phi"), xt = column(&c, "controller.xt");
    int phi_w = column(&c, "controller.phi_w");
    double Jt = param(&c, "Jt"), Jw = param(&c, "Jw"), kt = param(&c, "kt"), kw = param(&c, "kw");
    int n = bg_model_n_states(c.model);
    double *y = calloc((size_t)n, sizeof(double)), *ydot = calloc((size_t)n, sizeof(double));
    int alpha1_state = bg_model_state_index(c.model, "board.alpha1");
    CHECK(alpha1_state >= 0);
    CHECK(c.run.n_rows == 301);

    double energy0 = 0, worst_energy = 0, worst_rate = 0, worst_phi = 0;
    for (int r = 0; r < c.run.n_rows; r++) {
        const double *row = c.run.rows[r];
        double energy = row[a1] * row[a1] / 2 + row[a2] * row[a2] / (2 * Jt) + row[a3] * row[a3] / (2 * Jw) +
                        kt * row[xt] * row[xt] / 2 + kw * row[phi] * row[phi] / 2;
        if (r == 0) energy0 = energy;
        if (fabs(energy - energy0) / energy0 > worst_energy) worst_energy = fabs(energy - energy0) / energy0;
        if (fabs(row[phi_w] - row[phi]) > worst_phi) worst_phi = fabs(row[phi_w] - row[phi]);
        /* d(alpha1)/dt from the model at this sample: never negative beyond rounding */
        for (int s = 0; s < n; s++) y[s] = row[1 + s];
        if (alpha1_state >= 0 && bg_model_eval_rates(c.model, row[0], y, ydot) == BG_OK && ydot[alpha1_state] < worst_rate)
            worst_rate = ydot[alpha1_state];
        if (r > 0) {
            CHECK_MSG(row[a1] >= c.run.rows[r - 1][a1] - 1e-12, "alpha1 decreased at t = %g", row[0]);
            CHECK_MSG(row[x] >= c.run.rows[r - 1][x] - 1e-12, "the board moved back at t = %g", row[0]);
        }
    }
    CHECK_MSG(worst_rate >= -1e-15, "d(alpha1)/dt reached %g", worst_rate);
    CHECK_MSG(worst_energy <= 1e-8, "energy drifted by %g relative", worst_energy);
    CHECK_MSG(worst_phi <= 1e-9, "phi_w and phi differ by %g", worst_phi);
    const double *last = c.run.rows[c.run.n_rows - 1];
    CHECK_MSG(last[x] > 1.0 && last[a1] > c.run.rows[0][a1], "the board did not move forward: x = %g", last[x]);
    /* the H column holds the same total energy */
    CHECK_NEAR(last[column(&c, "H")], energy0, 1e-8 * energy0);
    free(y);
    free(ydot);
    release(&c);
}

static void test_same_with_either_board(const BgSetting *params, int n_params)
{
    Case one, two;
    int ok = simulate("graphs/fig4.xml", &one, params, n_params) == 0;
    ok = simulate("graphs/fig4-basis2.xml", &two, params, n_params) == 0 && ok;
    if (ok) {
        CHECK(one.run.n_rows == two.run.n_rows);
        const char *names[] = {"board.x", "board.y", "board.theta", "board.psi", "board.phi", "controller.xt",
                               "board.y1", "board.y2"};
        for (size_t k = 0; k < sizeof names / sizeof names[0]; k++) {
            int a = column(&one, names[k]), b = column(&two, names[k]);
            double worst = 0;
            for (int r = 0; r < one.run.n_rows && r < two.run.n_rows; r++)
                if (fabs(one.run.rows[r][a] - two.run.rows[r][b]) > worst)
                    worst = fabs(one.run.rows[r][a] - two.run.rows[r][b]);
            CHECK_MSG(worst <= 1e-7, "%s differs between the boards by %g", names[k], worst);
        }
    }
    release(&one);
    release(&two);
}

void suite_fig4(void)
{
    test_first_basis(NULL, 0);
    test_same_with_either_board(NULL, 0);
    /* another plant and controller, from a moving start */
    BgSetting other[] = {{"m", 6}, {"kw", 3}, {"kt", 0.5}, {"a", 1.5}, {"phi0", -0.2}, {"a2_0", 0.05}};
    test_first_basis(other, 6);
    test_same_with_either_board(other, 6);
}
