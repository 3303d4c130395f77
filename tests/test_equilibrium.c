/* Equilibria (bg_model_equilibrium, bond equilibrium) against closed forms:
 *   mass-spring-damper pushed by F0:  x = F0/k, p = 0
 *   series RLC on V:                  q = C V, lambda = 0
 *   DC motor on V:                    w = K V/(Ra b + K^2), i = (V - K w)/Ra: h = J w, lambda = La i
 * Newton stops when the rates are below 1e-12 (KINSOL's norm), and these systems are well
 * conditioned (the Jacobians' condition numbers are below 1e3), so 1e-9 of each value bounds
 * the error. A model without an isolated equilibrium (constant force on a free mass) fails
 * with the reason. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

/* The equilibrium of a model file from its initial state; NULL model when it does not build. */
static BgStatus solve(const char *relative, BgModel **model_out, double *x, BgDiags *diags)
{
    BgGraph *graph = bg_graph_load(th_path(relative), diags);
    BgSystem *system = graph ? bg_system_build(graph, diags) : NULL;
    BgModel *model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    bg_system_free(system);
    bg_graph_free(graph);
    *model_out = model;
    if (!model) return BG_ERR_USAGE;
    return bg_model_equilibrium(model, 0, NULL, x, diags);
}

static double state(const BgModel *model, const double *x, const char *name)
{
    int i = bg_model_state_index(model, name);
    return i >= 0 ? x[i] : NAN;
}

static void test_closed_forms(void)
{
    double x[8];
    BgDiags *diags = bg_diags_new();
    BgModel *model;

    CHECK(solve("tests/models/msd.xml", &model, x, diags) == BG_OK);
    if (model) {
        CHECK_NEAR(state(model, x, "x"), 1.0 / 8.0, 1e-9 * 0.125);
        CHECK_NEAR(state(model, x, "p"), 0, 1e-12);
    }
    bg_model_free(model);

    CHECK(solve("tests/models/rlc.xml", &model, x, diags) == BG_OK);
    if (model) {
        CHECK_NEAR(state(model, x, "q"), 0.02 * 5, 1e-9 * 0.1);
        CHECK_NEAR(state(model, x, "lambda"), 0, 1e-12);
    }
    bg_model_free(model);

    CHECK(solve("tests/models/dcmotor.xml", &model, x, diags) == BG_OK);
    if (model) {
        double V = 12, Ra = 1, La = 0.5, K = 0.01, J = 0.01, b = 0.1;
        double w = K * V / (Ra * b + K * K), i = (V - K * w) / Ra;
        CHECK_NEAR(state(model, x, "h"), J * w, 1e-9 * J * w);
        CHECK_NEAR(state(model, x, "lambda"), La * i, 1e-9 * La * i);
    }
    bg_model_free(model);
    CHECK(bg_diags_errors(diags) == 0);
    bg_diags_free(diags);
}

/* A constant force on masses with nothing to hold them: no equilibrium, said so. */
static void test_none(void)
{
    double x[8];
    BgDiags *diags = bg_diags_new();
    BgModel *model;
    CHECK(solve("tests/models/derivative_chain.xml", &model, x, diags) == BG_ERR_SOLVER);
    int said = 0;
    for (int k = 0; k < bg_diags_count(diags); k++)
        said |= strstr(bg_diags_get(diags, k)->message, "equilibrium: the Jacobian is singular") != NULL;
    CHECK(said);
    bg_model_free(model);
    bg_diags_free(diags);
}

void suite_equilibrium(void)
{
    test_closed_forms();
    test_none();
}
