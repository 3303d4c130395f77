/* Causality on textbook graphs: every bond's stroke is compared with strokes derived by hand
 * (below, model by model), and the three classic failures (two flow sources on a 1-junction,
 * two effort sources on a 0-junction, two rigidly coupled inertias) must be reported with the
 * right code, the right objects and a place in the file.
 *
 * Stroke semantics (bond.h): BG_STROKE_HEAD puts the stroke at the bond's `to` end, i.e. the
 * head element receives effort (and imposes flow); BG_STROKE_TAIL means the tail element
 * receives effort. The hand rules used below:
 *   - Se gives effort: the element at the other end receives it.
 *   - Sf gives flow, so the Sf's own end receives effort.
 *   - I in integral causality receives effort; C in integral causality receives flow, so the
 *     element at the C's other end receives effort.
 *   - 1-junction: exactly one bond brings the (common) flow in; on every other bond the
 *     junction imposes flow, i.e. receives effort.
 *   - 0-junction: exactly one bond brings the (common) effort in; on every other bond the
 *     junction imposes effort.
 *   - TF: receives effort on exactly one port. GY: receives effort on both ports or on neither.
 *   - R takes whatever its neighbours leave.
 */
#include <stdlib.h>
#include <string.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

typedef struct {
    const char *bond;
    BgStroke stroke;
} StrokeSpec;

static const char *stroke_name(BgStroke stroke)
{
    return stroke == BG_STROKE_HEAD ? "HEAD" : stroke == BG_STROKE_TAIL ? "TAIL" : "NONE";
}

static BgGraph *load_model(const char *file, BgDiags *diags)
{
    char relative[256];
    snprintf(relative, sizeof relative, "tests/models/%s", file);
    BgGraph *graph = bg_graph_load(th_path(relative), diags);
    CHECK_MSG(graph != NULL, "%s: load failed", file);
    if (!graph) print_diags(diags);
    return graph;
}

/* Loads a model that must be causal and checks the stroke of every bond of the graph against
 * the table (each bond of the graph must be in it, and the counts must agree), and that no
 * storage element ended in derivative causality. */
static void check_strokes(const char *file, const StrokeSpec *spec, int n_spec)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = load_model(file, diags);
    if (graph) {
        BgStatus status = bg_graph_assign_causality(graph, diags);
        CHECK_MSG(status == BG_OK, "%s: causality returned %s", file, bg_status_message(status));
        if (status != BG_OK) print_diags(diags);
        CHECK_MSG(bg_diags_errors(diags) == 0, "%s: %d errors", file, bg_diags_errors(diags));
        int n_bonds = bg_graph_n_bonds(graph);
        CHECK_MSG(n_bonds == n_spec, "%s: %d bonds, the table has %d", file, n_bonds, n_spec);
        for (int b = 0; b < n_bonds; b++) {
            const char *id = bg_graph_bond_id(graph, b);
            int found = -1;
            for (int s = 0; s < n_spec; s++)
                if (id && strcmp(id, spec[s].bond) == 0) found = s;
            CHECK_MSG(found >= 0, "%s: bond '%s' is not in the table", file, id ? id : "(null)");
            if (found < 0) continue;
            BgStroke got = bg_graph_bond_stroke(graph, b);
            CHECK_MSG(got == spec[found].stroke, "%s: bond %s: stroke %s, expected %s", file, id,
                      stroke_name(got), stroke_name(spec[found].stroke));
        }
        for (int e = 0; e < bg_graph_n_elements(graph); e++)
            CHECK_MSG(bg_graph_element_derivative(graph, e) == 0,
                      "%s: element '%s' flagged derivative", file, bg_graph_element_id(graph, e));
        char *report = bg_graph_causality_report(graph);
        CHECK_MSG(report != NULL, "%s: no causality report", file);
        bg_free(report);
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* ---- Causal graphs ------------------------------------------------------------------------- */

/* msd.xml and rlc.xml: Se -> 1 with I, C, R hanging off the junction (all bonds point out of
 * the junction).
 *   b1 Se -> 1: the source gives effort, the junction (head) receives it: HEAD.
 *   b2 1 -> I: integral causality, the I (head) receives effort: HEAD. The I now sets the
 *      junction's one flow.
 *   b3 1 -> C: the junction imposes that flow on the C, which answers with effort: the
 *      junction (tail) receives effort: TAIL.
 *   b4 1 -> R: likewise the R gets the flow and returns effort: TAIL. */
static const StrokeSpec msd_strokes[] = {
    {"b1", BG_STROKE_HEAD}, {"b2", BG_STROKE_HEAD}, {"b3", BG_STROKE_TAIL}, {"b4", BG_STROKE_TAIL}};

/* dcmotor.xml: Se -> 1a {R_a, I(L_a), GY} ; GY -> 1b {I(J), R(b)}.
 *   b1 Se -> 1a: HEAD (source effort into the junction).
 *   b3 1a -> I(La): integral, HEAD; La's current is 1a's flow.
 *   b2 1a -> R(Ra): the junction imposes the current, Ra returns effort: TAIL.
 *   b4 1a -> GY: the junction imposes the current on the gyrator's port 1, so the GY returns
 *      effort there (the back-emf) and 1a, the tail, receives it: TAIL.
 *   b5 GY -> 1b: a gyrator receiving flow on port 1 receives flow on port 2 as well and gives
 *      effort (the torque) on both: 1b, the head, receives effort: HEAD.
 *   b6 1b -> I(J): integral, HEAD; the rotor's speed is 1b's flow, consistent with b5 (1b gives
 *      flow to the GY).
 *   b7 1b -> R(b): gets the speed, returns torque: TAIL. */
static const StrokeSpec dcmotor_strokes[] = {
    {"b1", BG_STROKE_HEAD}, {"b2", BG_STROKE_TAIL}, {"b3", BG_STROKE_HEAD},
    {"b4", BG_STROKE_TAIL}, {"b5", BG_STROKE_HEAD}, {"b6", BG_STROKE_HEAD},
    {"b7", BG_STROKE_TAIL}};

/* rc_parallel.xml: Sf -> 0 {C, R}.
 *   b1 Sf -> 0: the source gives flow, so it receives effort at its own end, the tail: TAIL.
 *   b2 0 -> C: integral causality, the C receives flow and gives the junction its one effort:
 *      the junction, the tail, receives effort: TAIL.
 *   b3 0 -> R: the junction imposes that voltage on the R (head): HEAD. */
static const StrokeSpec rc_strokes[] = {
    {"b1", BG_STROKE_TAIL}, {"b2", BG_STROKE_TAIL}, {"b3", BG_STROKE_HEAD}};

/* lever.xml: Se -> TF -> 1 {I, C}.
 *   b1 Se -> TF: HEAD. The TF receives effort on port 1, so it gives effort on port 2:
 *   b2 TF -> 1: the junction (head) receives it: HEAD.
 *   b3 1 -> I: integral, HEAD (the I sets the junction's flow).
 *   b4 1 -> C: the C gets the flow, returns effort to the junction (tail): TAIL. */
static const StrokeSpec lever_strokes[] = {
    {"b1", BG_STROKE_HEAD}, {"b2", BG_STROKE_HEAD}, {"b3", BG_STROKE_HEAD}, {"b4", BG_STROKE_TAIL}};

/* tfchain.xml: Se -> TF1 -> TF2 -> 1, with the I's bond pointing out of the I (wheel -> 1) and
 * 1 -> R.
 *   b1 Se -> TF1: HEAD. TF1 receives effort on port 1, gives it on port 2:
 *   b2 TF1 -> TF2: TF2, the head, receives effort: HEAD; the same once more:
 *   b3 TF2 -> 1: HEAD.
 *   b4 wheel -> 1: integral causality, the I receives effort; the I is this bond's TAIL.
 *   b5 1 -> R: the R gets the flow and returns effort to the junction, the tail: TAIL. */
static const StrokeSpec tfchain_strokes[] = {{"b1", BG_STROKE_HEAD},
                                             {"b2", BG_STROKE_HEAD},
                                             {"b3", BG_STROKE_HEAD},
                                             {"b4", BG_STROKE_TAIL},
                                             {"b5", BG_STROKE_TAIL}};

/* driven_oscillator.xml: MSe -> 1 {I, C}: as the MSD without the R. */
static const StrokeSpec driven_strokes[] = {
    {"b1", BG_STROKE_HEAD}, {"b2", BG_STROKE_HEAD}, {"b3", BG_STROKE_TAIL}};

#define N_OF(a) ((int)(sizeof(a) / sizeof((a)[0])))

/* ---- Failures ------------------------------------------------------------------------------ */

/* The line of the first line of the file that contains text, or 0. Lets the test check that a
 * diagnostic points at one of the objects involved without hard-coding line numbers. */
static int line_of(const char *file, const char *text)
{
    char relative[256], buf[1024];
    snprintf(relative, sizeof relative, "tests/models/%s", file);
    FILE *in = fopen(th_path(relative), "r");
    int line = 0, found = 0;
    if (!in) return 0;
    while (fgets(buf, sizeof buf, in)) {
        line++;
        if (strstr(buf, text)) {
            found = line;
            break;
        }
    }
    fclose(in);
    return found;
}

/* Finds an error diagnostic with the given code whose text holds all of names[]; returns it or
 * NULL. */
static const BgDiag *find_diag_at(const BgDiags *diags, BgSeverity severity, BgStatus code,
                                  const char *const *names, int n_names)
{
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *diag = bg_diags_get(diags, i);
        if (!diag || diag->severity != severity || diag->code != code || !diag->message) continue;
        int all = 1;
        for (int k = 0; k < n_names; k++)
            if (!strstr(diag->message, names[k])) all = 0;
        if (all) return diag;
    }
    return NULL;
}

static const BgDiag *find_diag(const BgDiags *diags, BgStatus code, const char *const *names,
                               int n_names)
{
    return find_diag_at(diags, BG_ERROR, code, names, n_names);
}

/* A conflict file: causality must fail with BG_ERR_CAUSALITY and one error must name the
 * junction and both source bonds, with the file and the line of one of them. */
static void check_conflict(const char *file, const char *junction, const char *bond_a,
                           const char *bond_b)
{
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = load_model(file, diags);
    if (graph) {
        BgStatus status = bg_graph_assign_causality(graph, diags);
        CHECK_MSG(status == BG_ERR_CAUSALITY, "%s: causality returned %s, expected %s", file,
                  bg_status_message(status), bg_status_message(BG_ERR_CAUSALITY));
        const char *names[] = {junction, bond_a, bond_b};
        const BgDiag *diag = find_diag(diags, BG_ERR_CAUSALITY, names, 3);
        CHECK_MSG(diag != NULL, "%s: no causality error naming %s, %s and %s", file, junction,
                  bond_a, bond_b);
        if (!diag) print_diags(diags);
        if (diag) {
            char id_junction[64], id_a[64], id_b[64];
            snprintf(id_junction, sizeof id_junction, "id=\"%s\"", junction);
            snprintf(id_a, sizeof id_a, "id=\"%s\"", bond_a);
            snprintf(id_b, sizeof id_b, "id=\"%s\"", bond_b);
            int lines[3] = {line_of(file, id_junction), line_of(file, id_a), line_of(file, id_b)};
            CHECK(lines[0] > 0 && lines[1] > 0 && lines[2] > 0); /* the test reads its file */
            CHECK_MSG(diag->line == lines[0] || diag->line == lines[1] || diag->line == lines[2],
                      "%s: diagnostic at line %d, expected %d (junction), %d or %d (bonds)", file,
                      diag->line, lines[0], lines[1], lines[2]);
            CHECK_MSG(diag->file && strstr(diag->file, file), "%s: diagnostic file '%s'", file,
                      diag->file ? diag->file : "(null)");
            CHECK_STR(diag->stage, "causality");
        }
        /* the graph has a conflict: no equations can be built from it */
        BgSystem *system = bg_system_build(graph, diags);
        CHECK_MSG(system == NULL, "%s: bg_system_build accepted a conflicting graph", file);
        bg_system_free(system);
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
}

/* derivative_two_i.xml: Se -> 1 {I_a, I_b}. The Se gives the junction effort (bond_push HEAD).
 * Whichever I is taken first in integral causality receives effort (its bond, 1 -> I, HEAD)
 * and sets the junction's one flow; the other I is then handed that flow and must return
 * effort: derivative causality, its bond's stroke at the junction end (TAIL). That is a
 * warning: causality succeeds, and the equations eliminate the dependent state. */
static void check_derivative(void)
{
    const char *file = "derivative_two_i.xml";
    BgDiags *diags = bg_diags_new();
    BgGraph *graph = load_model(file, diags);
    if (graph) {
        BgStatus status = bg_graph_assign_causality(graph, diags);
        CHECK_MSG(status == BG_OK, "%s: causality returned %s, expected ok with a warning", file,
                  bg_status_message(status));
        int ia = bg_graph_find_element(graph, "inertia_a");
        int ib = bg_graph_find_element(graph, "inertia_b");
        int push = bg_graph_find_element(graph, "push");
        int rigid = bg_graph_find_element(graph, "rigid");
        CHECK(ia >= 0 && ib >= 0 && push >= 0 && rigid >= 0);
        if (ia >= 0 && ib >= 0 && push >= 0 && rigid >= 0) {
            int da = bg_graph_element_derivative(graph, ia);
            int db = bg_graph_element_derivative(graph, ib);
            CHECK_MSG((da == 1 && db == 0) || (da == 0 && db == 1),
                      "%s: derivative flags inertia_a %d, inertia_b %d: expected exactly one", file,
                      da, db);
            CHECK(bg_graph_element_derivative(graph, push) == 0);
            CHECK(bg_graph_element_derivative(graph, rigid) == 0);

            /* strokes stay readable */
            const char *flagged = da ? "inertia_a" : "inertia_b";
            int b_push = bg_graph_find_bond(graph, "bond_push");
            int b_flagged = bg_graph_find_bond(graph, da ? "bond_ia" : "bond_ib");
            int b_other = bg_graph_find_bond(graph, da ? "bond_ib" : "bond_ia");
            CHECK(b_push >= 0 && b_flagged >= 0 && b_other >= 0);
            CHECK(bg_graph_bond_stroke(graph, b_push) == BG_STROKE_HEAD);
            CHECK_MSG(bg_graph_bond_stroke(graph, b_flagged) == BG_STROKE_TAIL,
                      "%s: derivative I's bond stroke %s, expected TAIL", file,
                      stroke_name(bg_graph_bond_stroke(graph, b_flagged)));
            CHECK_MSG(bg_graph_bond_stroke(graph, b_other) == BG_STROKE_HEAD,
                      "%s: integral I's bond stroke %s, expected HEAD", file,
                      stroke_name(bg_graph_bond_stroke(graph, b_other)));

            /* and the report names the culprit */
            const char *names[] = {flagged};
            const BgDiag *diag = find_diag_at(diags, BG_WARNING, BG_ERR_DERIVATIVE, names, 1);
            CHECK_MSG(diag != NULL, "%s: no derivative-causality warning naming %s", file, flagged);
            if (!diag) print_diags(diags);
            if (diag) {
                char id[64], bond[64];
                snprintf(id, sizeof id, "id=\"%s\"", flagged);
                snprintf(bond, sizeof bond, "id=\"%s\"", da ? "bond_ia" : "bond_ib");
                int line_element = line_of(file, id), line_bond = line_of(file, bond);
                CHECK(line_element > 0 && line_bond > 0);
                CHECK_MSG(diag->line == line_element || diag->line == line_bond,
                          "%s: diagnostic at line %d, %s is at %d and its bond at %d", file,
                          diag->line, flagged, line_element, line_bond);
            }
            char *report = bg_graph_causality_report(graph);
            CHECK_MSG(report && strstr(report, flagged), "%s: causality report does not name %s",
                      file, flagged);
            bg_free(report);
        }
        BgSystem *system = bg_system_build(graph, diags);
        CHECK_MSG(system != NULL, "%s: bg_system_build refused derivative causality", file);
        if (system) CHECK(bg_system_n_states(system) == 2); /* both states are still named */
        bg_system_free(system);
    }
    bg_graph_free(graph);
    bg_diags_free(diags);
}

void suite_causality(void); /* called by tests/run.c */
void suite_causality(void)
{
    check_strokes("msd.xml", msd_strokes, N_OF(msd_strokes));
    check_strokes("rlc.xml", msd_strokes, N_OF(msd_strokes)); /* same shape, same bond ids */
    check_strokes("dcmotor.xml", dcmotor_strokes, N_OF(dcmotor_strokes));
    check_strokes("rc_parallel.xml", rc_strokes, N_OF(rc_strokes));
    check_strokes("lever.xml", lever_strokes, N_OF(lever_strokes));
    check_strokes("tfchain.xml", tfchain_strokes, N_OF(tfchain_strokes));
    check_strokes("driven_oscillator.xml", driven_strokes, N_OF(driven_strokes));

    check_conflict("conflict_two_sf.xml", "jflow", "bond_fa", "bond_fb");
    check_conflict("conflict_two_se.xml", "jeffort", "bond_ea", "bond_eb");
    check_derivative();
}
