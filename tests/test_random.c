/* Property test on random bond graphs: sign and causality bugs on graphs nobody wrote by hand.
 *
 * Each graph is a random tree of 0- and 1-junctions (now and then with one extra link, which
 * closes a loop), linked directly or through a TF or GY (constant modulus of random sign,
 * |n| in [0.3, 3]), with I, C and R one-ports (linear, or an energy with a small quartic term,
 * or a cubic resistor law in either causal form) and one or two Se / Sf driven by
 * A sin(w t + p) + B. Every bond is oriented at random, the two-ports' ports too (port 1 is
 * the bond pointing in). Storage gets random initial values (the init of a state that ends in
 * derivative causality is only a guess: the library replaces it and warns). The graph is built
 * with the graph-building functions of bond.h, object by object as the generator draws it.
 *
 * The generated graph carries its own checks:
 *   - integrals work = power the sources deliver, loss = power the R elements absorb, each
 *     written per docs/format.md from the bond's orientation (+e*f when the bond points out of
 *     the source / into the R, -e*f otherwise); H(t) - H(0) = work(t) - loss(t) at every row.
 *     This catches junction and two-port sign errors and storage laws at odds with H;
 *   - one pair of outputs (La_k, Lb_k) per constitutive law, written by hand here from the
 *     conventions (port flow of a passive one-port = +-flow(b), Se sets the effort whichever
 *     way, Sf the flow with the sign of the bond, TF e1 = n e2 / f2 = n f1, GY e1 = r f2 /
 *     e2 = r f1, junction sums with + for bonds pointing in). These catch what the energy
 *     balance cannot see: an R (or source) law with the wrong sign still balances energy;
 *   - every value of every row is finite.
 * Graphs with a causal conflict are skipped and counted; graphs that bg_system_build or
 * bg_model_compile refuse (higher index, a non-affine law in derivative causality) are counted
 * and must come with an error diagnostic. Too many refusals or conflicts, or too few graphs
 * with derivative causality or algebraic loops, fail the suite: it must prove what it covered.
 *
 * Tolerances: the run uses rtol 1e-10, atol 1e-12 over 3 s of smooth, bounded motion. H is a
 * function of the states, work and loss are states; each is within a few hundred local
 * tolerances of the truth, i.e. ~1e-8 relative to the size of the quantities, so the balance is
 * checked to 1e-6 * (1 + scale), scale the largest |H|, |work|, |loss| of the run. The
 * constitutive laws hold at each row up to the Newton tolerance of the algebraic unknowns
 * (~rtol relative), checked to 1e-7 * (1 + scale of that law over the run). A sign error makes
 * either gap O(scale).
 *
 * The checks were validated by mutation: flipping any one sign of the R, I, C, Se, Sf, TF, GY
 * or junction equations in the library makes 45 to 230 of the first 300 graphs fail.
 *
 * Reproduction: a failure prints the graph's index and seed, its diagnostics and the graph
 * written as a file, which `bond` loads into the same graph (on stderr, for the first
 * MAX_PRINTED failures; the diagnostics' lines are lines of that file). BG_RANDOM_ONLY=index
 * runs one graph; BG_RANDOM_SEED and BG_RANDOM_COUNT change the master seed and the count. */
#include <stdarg.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "../libbond/bond.h"
#include "harness.h"
#include "support.h"

#define RANDOM_SEED 0x6c6962626f6e6421ull /* "libbond!" */
#define RANDOM_COUNT 1000
#define T_END 3.0
#define DT 0.05
#define MAX_PRINTED 3 /* failing graphs printed as files */

/* ---- A growing string: the integrals' rates, and the listing of a graph ------------------- */

typedef struct {
    char *text;
    size_t length, capacity;
    int failed;
} Buf;

static void buf_printf(Buf *buf, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static void buf_printf(Buf *buf, const char *fmt, ...)
{
    if (buf->failed) return;
    for (;;) {
        size_t room = buf->capacity - buf->length;
        va_list args;
        va_start(args, fmt);
        int n = vsnprintf(buf->text ? buf->text + buf->length : NULL, room, fmt, args);
        va_end(args);
        if (n < 0) {
            buf->failed = 1;
            return;
        }
        if ((size_t)n < room) {
            buf->length += (size_t)n;
            return;
        }
        size_t capacity = buf->capacity ? 2 * buf->capacity : 4096;
        while (capacity < buf->length + (size_t)n + 1) capacity *= 2;
        char *text = realloc(buf->text, capacity);
        if (!text) {
            buf->failed = 1;
            return;
        }
        buf->text = text;
        buf->capacity = capacity;
    }
}

/* ---- The generator ------------------------------------------------------------------------ */

enum { MAX_J = 6, MAX_JB = 32 };

typedef struct {
    int bond[MAX_JB], in[MAX_JB]; /* in: the bond points into the junction */
    int n;
    int zero;
} Junction;

/* The generator adds each object to the graph as it draws it, through bond.h as a C program
 * would. It also writes each object to listing in the file format, for the report of a graph
 * that fails: saved as a file, the listing loads into the same calls in the same order, so
 * `bond` sees the very same graph. Each object's place is its line in the listing, so the
 * diagnostics point into it. */
typedef struct {
    uint64_t rng;
    BgGraph *graph;
    BgStatus status; /* the first call that failed; BG_OK while none has */
    int overflow;    /* a junction ran out of room: a bug of the generator */
    int line;        /* the listing's line of the next object */
    Buf listing;
    Buf work, loss; /* the integrals' rates */
    Junction junction[MAX_J];
    int n_junctions, n_bonds, n_laws;
    int n_I, n_C, n_R, n_S, n_T;
    int n_nonlinear; /* storage with a quartic term */
    int loop;        /* the junction structure has a loop */
} Gen;

static double uniform(Gen *g, double lo, double hi)
{
    return xorshift_uniform(&g->rng, lo, hi);
}
static int pick(Gen *g, int n) /* 0 .. n-1 */
{
    int k = (int)uniform(g, 0, n);
    return k < n ? k : n - 1;
}
static int chance(Gen *g, double p)
{
    return uniform(g, 0, 1) < p;
}

/* Keeps the first failure of the calls that build the graph. */
static void track(Gen *g, BgStatus status)
{
    if (g->status == BG_OK) g->status = status;
}

/* The next object comes from the next line of the listing. */
static void next_place(Gen *g)
{
    bg_graph_set_place(g->graph, NULL, g->line++);
}

static void param(Gen *g, const char *name, double value)
{
    char text[32]; /* a value is text, as in a file: 6 digits */
    snprintf(text, sizeof text, "%.6g", value);
    next_place(g);
    track(g, bg_graph_add_parameter(g->graph, name, text, NULL));
    buf_printf(&g->listing, "  <parameter name=\"%s\" value=\"%s\"/>\n", name, text);
}

/* An element of the given tag; attrs: name/value pairs ending with NULL, or NULL. */
static void element(Gen *g, const char *type, const char *id, const char *const *attrs)
{
    next_place(g);
    track(g, bg_graph_add_element(g->graph, type, id, attrs));
    buf_printf(&g->listing, "  <%s id=\"%s\"", type, id);
    for (int k = 0; attrs && attrs[k]; k += 2)
        buf_printf(&g->listing, " %s=\"%s\"", attrs[k], attrs[k + 1]);
    buf_printf(&g->listing, "/>\n");
}

/* A bond from -> to; returns its index. */
static int bond(Gen *g, const char *from, const char *to)
{
    int b = g->n_bonds++;
    char id[16];
    snprintf(id, sizeof id, "b%d", b);
    next_place(g);
    track(g, bg_graph_add_bond(g->graph, id, from, to));
    buf_printf(&g->listing, "  <bond id=\"%s\" from=\"%s\" to=\"%s\"/>\n", id, from, to);
    return b;
}

static void output(Gen *g, const char *name, const char *value)
{
    next_place(g);
    track(g, bg_graph_add_output(g->graph, name, value));
    buf_printf(&g->listing, "  <output name=\"%s\" value=\"%s\"/>\n", name, value);
}

/* A state that integrates rate (whose text must be whole) from 0. */
static void integral(Gen *g, const char *name, const Buf *rate)
{
    if (rate->failed) {
        track(g, BG_ERR_NOMEM);
        return;
    }
    next_place(g);
    track(g, bg_graph_add_integral(g->graph, name, rate->text, NULL));
    buf_printf(&g->listing, "  <integral name=\"%s\" rate=\"%s\"/>\n", name, rate->text);
}

static void junction_add(Gen *g, int j, int b, int in)
{
    Junction *J = &g->junction[j];
    if (J->n == MAX_JB) { /* the generator never gets here; a full list would be a bug */
        g->overflow = 1;
        return;
    }
    J->bond[J->n] = b;
    J->in[J->n] = in;
    J->n++;
}

/* One constitutive law, lhs = rhs, as two outputs. */
static void law(Gen *g, const char *lhs, const char *rhs)
{
    char name[32];
    snprintf(name, sizeof name, "La%d", g->n_laws);
    output(g, name, lhs);
    snprintf(name, sizeof name, "Lb%d", g->n_laws);
    output(g, name, rhs);
    g->n_laws++;
}

/* An end of a link: a junction index, or an element id (j < 0). */
typedef struct {
    int j;
    char id[16];
} End;

static End end_junction(int j)
{
    End e;
    e.j = j;
    snprintf(e.id, sizeof e.id, "J%d", j);
    return e;
}

/* A bond between a and b, oriented at random; returns the bond and sets *a_to_b. */
static int bond_between(Gen *g, const End *a, const End *b, int forward)
{
    int k = forward ? bond(g, a->id, b->id) : bond(g, b->id, a->id);
    if (a->j >= 0) junction_add(g, a->j, k, !forward);
    if (b->j >= 0) junction_add(g, b->j, k, forward);
    return k;
}

/* Links a and b: directly (random orientation) or through a TF or GY whose port 1 faces a
 * random one of them. Returns the bond that touches b and whether it points into b. */
static int join_ends(Gen *g, const End *a, const End *b, double p_direct, int *into_b)
{
    if (chance(g, p_direct)) {
        int forward = chance(g, 0.5);
        *into_b = forward;
        return bond_between(g, a, b, forward);
    }
    int t = g->n_T++;
    int gyrator = chance(g, 0.5);
    End two;
    two.j = -1;
    snprintf(two.id, sizeof two.id, "T%d", t);
    char name[32];
    snprintf(name, sizeof name, "T%d_n", t);
    double sign = chance(g, 0.5) ? -1 : 1; /* before the size: the operands of * are unsequenced */
    param(g, name, sign * uniform(g, 0.3, 3));
    const char *modulus[] = {"modulus", name, NULL};
    element(g, gyrator ? "GY" : "TF", two.id, modulus);
    /* port 1: the bond pointing into the two-port; it comes from a or from b */
    int a_is_port1 = chance(g, 0.5);
    int b1, b2, b_bond;
    if (a_is_port1) {
        b1 = bond_between(g, a, &two, 1);
        b2 = bond_between(g, &two, b, 1);
        b_bond = b2;
        *into_b = 1;
    } else {
        b1 = bond_between(g, b, &two, 1);
        b2 = bond_between(g, &two, a, 1);
        b_bond = b1;
        *into_b = 0;
    }
    char lhs[160], rhs[160];
    if (gyrator) {
        snprintf(lhs, sizeof lhs, "effort(b%d)", b1);
        snprintf(rhs, sizeof rhs, "%s*flow(b%d)", name, b2);
        law(g, lhs, rhs);
        snprintf(lhs, sizeof lhs, "effort(b%d)", b2);
        snprintf(rhs, sizeof rhs, "%s*flow(b%d)", name, b1);
        law(g, lhs, rhs);
    } else {
        snprintf(lhs, sizeof lhs, "effort(b%d)", b1);
        snprintf(rhs, sizeof rhs, "%s*effort(b%d)", name, b2);
        law(g, lhs, rhs);
        snprintf(lhs, sizeof lhs, "flow(b%d)", b2);
        snprintf(rhs, sizeof rhs, "%s*flow(b%d)", name, b1);
        law(g, lhs, rhs);
    }
    return b_bond;
}

enum { KIND_I, KIND_C, KIND_R, KIND_SE, KIND_SF };

/* A one-port of the given kind on junction j (directly or, now and then, through a two-port),
 * with its law and its share of work or loss. */
static void one_port(Gen *g, int j, int kind)
{
    static const char *const tags[] = {"I", "C", "R", "Se", "Sf"};
    End port = {-1, ""};
    int index = kind == KIND_I ? g->n_I++ : kind == KIND_C ? g->n_C++ : kind == KIND_R ? g->n_R++ : g->n_S++;
    snprintf(port.id, sizeof port.id, "%s%d", kind == KIND_SE || kind == KIND_SF ? "S" : tags[kind], index);
    const char *id = port.id;
    End junction = end_junction(j);
    int into; /* the bond points into the one-port */
    int b = join_ends(g, &junction, &port, 0.85, &into);
    /* the one-port's port flow, written for power into a passive element */
    char pf[48], name1[32], name2[32], lhs[256], rhs[256];
    if (into) snprintf(pf, sizeof pf, "flow(b%d)", b);
    else snprintf(pf, sizeof pf, "(-flow(b%d))", b);
    switch (kind) {
    case KIND_I:
    case KIND_C: {
        int is_i = kind == KIND_I;
        char state[32], init[32], energy[160];
        snprintf(state, sizeof state, "%s_%s", id, is_i ? "p" : "q");
        snprintf(name1, sizeof name1, "%s_%s", id, is_i ? "m" : "c");
        param(g, name1, uniform(g, 0.3, 3));
        snprintf(init, sizeof init, "%.6g", uniform(g, -1, 1));
        if (chance(g, 0.12)) {
            snprintf(name2, sizeof name2, "%s_k", id);
            param(g, name2, uniform(g, 0.01, 0.1));
            g->n_nonlinear++;
            snprintf(energy, sizeof energy, "%s^2/(2*%s) + %s*%s^4", state, name1, name2, state);
            const char *attrs[] = {"energy", energy, "state", state, "init", init, NULL};
            element(g, tags[kind], id, attrs);
            snprintf(rhs, sizeof rhs, "%s/%s + 4*%s*%s^3", state, name1, name2, state);
        } else {
            const char *attrs[] = {is_i ? "inertance" : "capacitance", name1, "state", state,
                                   "init", init, NULL};
            element(g, tags[kind], id, attrs);
            snprintf(rhs, sizeof rhs, "%s/%s", state, name1);
        }
        /* I: port flow = dH/dp; C: effort = dH/dq */
        if (is_i) law(g, pf, rhs);
        else {
            snprintf(lhs, sizeof lhs, "effort(b%d)", b);
            law(g, lhs, rhs);
        }
        break;
    }
    case KIND_R: {
        snprintf(name1, sizeof name1, "%s_r", id);
        param(g, name1, uniform(g, 0.3, 3));
        snprintf(lhs, sizeof lhs, "effort(b%d)", b);
        double form = uniform(g, 0, 1);
        if (form < 0.6) {
            const char *attrs[] = {"resistance", name1, NULL};
            element(g, "R", id, attrs);
            snprintf(rhs, sizeof rhs, "%s*%s", name1, pf);
            law(g, lhs, rhs);
        } else {
            char constitutive[160];
            snprintf(name2, sizeof name2, "%s_k", id);
            param(g, name2, uniform(g, 0.01, 0.2));
            if (form < 0.85) {
                snprintf(constitutive, sizeof constitutive, "%s*f + %s*f^3", name1, name2);
                const char *attrs[] = {"effort", constitutive, NULL};
                element(g, "R", id, attrs);
                snprintf(rhs, sizeof rhs, "%s*%s + %s*%s^3", name1, pf, name2, pf);
                law(g, lhs, rhs);
            } else {
                snprintf(constitutive, sizeof constitutive, "e/%s + %s*e^3", name1, name2);
                const char *attrs[] = {"flow", constitutive, NULL};
                element(g, "R", id, attrs);
                snprintf(rhs, sizeof rhs, "effort(b%d)/%s + %s*effort(b%d)^3", b, name1, name2, b);
                law(g, pf, rhs);
            }
        }
        buf_printf(&g->loss, " %c effort(b%d)*flow(b%d)", into ? '+' : '-', b, b);
        break;
    }
    default: { /* a source: A sin(w t + p) + B */
        char value[160];
        const char *const names[] = {"A", "w", "p", "B"};
        const double lo[] = {0.5, 0.5, 0, -0.5}, hi[] = {2, 3, 2 * M_PI, 0.5};
        double values[4];
        for (int i = 0; i < 4; i++) values[i] = uniform(g, lo[i], hi[i]); /* one after another */
        char pn[4][32];
        for (int i = 0; i < 4; i++) {
            snprintf(pn[i], sizeof pn[i], "%s_%s", id, names[i]);
            param(g, pn[i], values[i]);
        }
        snprintf(value, sizeof value, "%s*sin(%s*t + %s) + %s", pn[0], pn[1], pn[2], pn[3]);
        int effort = kind == KIND_SE;
        const char *attrs[] = {effort ? "effort" : "flow", value, NULL};
        element(g, effort ? "Se" : "Sf", id, attrs);
        /* Se: the bond's effort whichever way; Sf: the bond's flow if it points out of it */
        if (effort) snprintf(lhs, sizeof lhs, "effort(b%d)", b);
        else snprintf(lhs, sizeof lhs, "%sflow(b%d)", into ? "-" : "", b);
        law(g, lhs, value);
        buf_printf(&g->work, " %c effort(b%d)*flow(b%d)", into ? '-' : '+', b, b);
        break;
    }
    }
}

/* The junction laws: 0: equal efforts, sum of flows in = sum of flows out; 1: the dual. */
static void junction_laws(Gen *g)
{
    for (int j = 0; j < g->n_junctions; j++) {
        const Junction *J = &g->junction[j];
        const char *common = J->zero ? "effort" : "flow", *summed = J->zero ? "flow" : "effort";
        char lhs[1024], rhs[1024];
        for (int k = 1; k < J->n; k++) {
            snprintf(lhs, sizeof lhs, "%s(b%d)", common, J->bond[k]);
            snprintf(rhs, sizeof rhs, "%s(b%d)", common, J->bond[0]);
            law(g, lhs, rhs);
        }
        size_t nl = 0, nr = 0;
        lhs[0] = rhs[0] = 0;
        for (int k = 0; k < J->n; k++) {
            char *side = J->in[k] ? lhs : rhs;
            size_t *n = J->in[k] ? &nl : &nr;
            int w = snprintf(side + *n, sizeof lhs - *n, "%s%s(b%d)", *n ? " + " : "", summed,
                             J->bond[k]);
            if (w > 0 && (size_t)w < sizeof lhs - *n) *n += (size_t)w;
        }
        law(g, nl ? lhs : "0", nr ? rhs : "0");
    }
}

/* Builds the random graph of seed into g->graph (file: its name in diagnostics). g->status is
 * BG_OK when every call succeeded and the graph is finished; g->graph is NULL when out of
 * memory. Free with generated_free. */
static void generate(uint64_t seed, const char *file, Gen *g, BgDiags *diags)
{
    memset(g, 0, sizeof *g);
    g->rng = seed ? seed : 1;
    g->graph = bg_graph_new(file, diags);
    if (!g->graph) {
        g->status = BG_ERR_NOMEM;
        return;
    }
    buf_printf(&g->listing, "<?xml version=\"1.0\"?>\n<bondgraph name=\"random\">\n");
    g->line = 3;
    track(g, bg_graph_set_name(g->graph, "random"));
    buf_printf(&g->work, "0");
    buf_printf(&g->loss, "0");
    g->n_junctions = 1 + pick(g, MAX_J);
    for (int j = 0; j < g->n_junctions; j++) {
        g->junction[j].zero = chance(g, 0.5);
        End junction = end_junction(j);
        element(g, g->junction[j].zero ? "zero" : "one", junction.id, NULL);
    }
    /* the tree, and now and then one more link: a loop */
    for (int j = 1; j < g->n_junctions; j++) {
        End a = end_junction(pick(g, j)), b = end_junction(j);
        int into;
        join_ends(g, &a, &b, 0.5, &into);
    }
    if (g->n_junctions >= 2 && chance(g, 0.3)) {
        int x = pick(g, g->n_junctions), y = pick(g, g->n_junctions - 1);
        if (y >= x) y++;
        End a = end_junction(x), b = end_junction(y);
        int into;
        join_ends(g, &a, &b, 0.5, &into);
        g->loop = 1;
    }
    /* sources: one, sometimes two */
    int n_sources = chance(g, 0.3) ? 2 : 1;
    for (int s = 0; s < n_sources; s++) one_port(g, pick(g, g->n_junctions), chance(g, 0.6) ? KIND_SE : KIND_SF);
    /* passive one-ports: 0..2 on each junction, and at least two bonds on every junction */
    for (int j = 0; j < g->n_junctions; j++) {
        int n = pick(g, 3);
        for (int k = 0; k < n || g->junction[j].n < 2; k++) one_port(g, j, pick(g, 3));
    }
    junction_laws(g);
    integral(g, "work", &g->work);
    integral(g, "loss", &g->loss);
    buf_printf(&g->listing, "</bondgraph>\n");
    track(g, bg_graph_finish(g->graph));
}

static void generated_free(Gen *g)
{
    bg_graph_free(g->graph);
    free(g->listing.text);
    free(g->work.text);
    free(g->loss.text);
}

/* ---- Running one graph -------------------------------------------------------------------- */

typedef struct {
    int generated, conflicts, refused, simulated, failed;
    int derivative, algebraic, both, nonlinear, loops, printed;
    double worst_energy, worst_law; /* relative to the tolerance */
} Tally;

static int count_code(const BgDiags *diags, BgSeverity severity, BgStatus code)
{
    int n = 0;
    for (int i = 0; i < bg_diags_count(diags); i++) {
        const BgDiag *d = bg_diags_get(diags, i);
        n += d->severity == severity && d->code == code;
    }
    return n;
}

static void report_graph(Tally *tally, int index, uint64_t seed, const Gen *gen,
                         const BgDiags *diags)
{
    tally->failed++;
    if (tally->printed >= MAX_PRINTED) {
        fprintf(stderr, "  random graph %d (seed 0x%016llx) failed too; not printed\n", index,
                (unsigned long long)seed);
        return;
    }
    tally->printed++;
    fprintf(stderr, "  random graph %d (seed 0x%016llx), diagnostics:\n", index,
            (unsigned long long)seed);
    print_diags(diags);
    fprintf(stderr, "---- random-%d.xml ----\n%s---- end ----\n", index,
            gen->listing.text && !gen->listing.failed ? gen->listing.text : "(out of memory)\n");
}

static void run_graph(Tally *tally, int index, uint64_t seed)
{
    char name[64];
    snprintf(name, sizeof name, "random-%d.xml", index);
    BgDiags *diags = bg_diags_new();
    Gen gen;
    generate(seed, name, &gen, diags);
    tally->generated++;
    BgGraph *graph = gen.graph;
    BgSystem *system = NULL;
    BgModel *model = NULL;
    Rows rows = {0};
    int ok = 1;
    if (gen.status != BG_OK || gen.overflow) {
        CHECK_MSG(0, "random graph %d is not built: %s%s", index, bg_status_message(gen.status),
                  gen.overflow ? " (a junction with too many bonds)" : "");
        ok = 0;
        goto done;
    }
    BgStatus status = bg_graph_assign_causality(graph, diags);
    if (status == BG_ERR_CAUSALITY) {
        tally->conflicts++;
        CHECK_MSG(count_code(diags, BG_ERROR, BG_ERR_CAUSALITY) > 0,
                  "random graph %d: a conflict without an error diagnostic", index);
        goto done;
    }
    if (status != BG_OK) {
        CHECK_MSG(0, "random graph %d: causality returned %s", index, bg_status_message(status));
        ok = 0;
        goto done;
    }
    int derivative = count_code(diags, BG_WARNING, BG_ERR_DERIVATIVE) > 0;
    system = bg_system_build(graph, diags);
    model = system ? bg_model_compile(system, NULL, 0, NULL, 0, diags) : NULL;
    if (!model) {
        tally->refused++;
        CHECK_MSG(bg_diags_errors(diags) > 0, "random graph %d refused without an error", index);
        if (bg_diags_errors(diags) == 0) ok = 0;
        goto done;
    }
    int algebraic = count_code(diags, BG_WARNING, BG_ERR_ALGEBRAIC) > 0;
    status = simulate_rows(model, T_END, DT, 1e-10, 1e-12, &rows, NULL, diags);
    if (status != BG_OK || rows.failed || rows.n_rows != (int)lround(T_END / DT) + 1) {
        CHECK_MSG(0, "random graph %d: bg_simulate returned %s with %d rows", index,
                  bg_status_message(status), rows.n_rows);
        ok = 0;
        goto done;
    }
    tally->simulated++;
    tally->derivative += derivative;
    tally->algebraic += algebraic;
    tally->both += derivative && algebraic;
    tally->nonlinear += gen.n_nonlinear > 0;
    tally->loops += gen.loop;

    /* every value finite */
    int finite = 1;
    for (int r = 0; r < rows.n_rows; r++)
        for (int c = 0; c < rows.n_columns; c++) finite &= isfinite(rows_cell(&rows, r, c)) != 0;
    CHECK_MSG(finite, "random graph %d: a value is not finite", index);
    ok &= finite;

    /* the energy balance */
    int h = bg_model_column_index(model, "H"), work = bg_model_column_index(model, "work"),
        loss = bg_model_column_index(model, "loss");
    CHECK_MSG(h >= 0 && work >= 0 && loss >= 0, "random graph %d: no H, work or loss column", index);
    if (h < 0 || work < 0 || loss < 0) {
        ok = 0;
        goto done;
    }
    double scale = 0, worst = 0, worst_t = 0;
    for (int r = 0; r < rows.n_rows; r++) {
        scale = fmax(scale, fabs(rows_cell(&rows, r, h)));
        scale = fmax(scale, fabs(rows_cell(&rows, r, work)));
        scale = fmax(scale, fabs(rows_cell(&rows, r, loss)));
    }
    double h0 = rows_cell(&rows, 0, h);
    for (int r = 0; r < rows.n_rows; r++) {
        double gap = fabs((rows_cell(&rows, r, h) - h0) -
                          (rows_cell(&rows, r, work) - rows_cell(&rows, r, loss)));
        if (!(gap <= worst)) {
            worst = isnan(gap) ? INFINITY : gap;
            worst_t = rows_cell(&rows, r, 0);
        }
    }
    double energy_tol = 1e-6 * (1 + scale);
    tally->worst_energy = fmax(tally->worst_energy, worst / energy_tol);
    CHECK_MSG(worst <= energy_tol,
              "random graph %d: H(t) - H(0) != work - loss by %.3g at t = %g (scale %.3g)", index,
              worst, worst_t, scale);
    ok &= worst <= energy_tol;
    /* the library's own audit closes to the same bound; its E_err integrates P_supply - P_diss,
     * which the graph's work and loss integrals compute independently */
    int error = bg_model_column_index(model, "E_err");
    double worst_error = 0;
    for (int r = 0; error >= 0 && r < rows.n_rows; r++)
        worst_error = fmax(worst_error, fabs(rows_cell(&rows, r, error)));
    CHECK_MSG(error >= 0 && worst_error <= energy_tol,
              "random graph %d: |E_err| = %.3g above %.3g", index, worst_error, energy_tol);
    ok &= error >= 0 && worst_error <= energy_tol;

    /* the constitutive laws */
    char col_name[32];
    int laws_failed = 0;
    for (int k = 0; k < gen.n_laws; k++) {
        snprintf(col_name, sizeof col_name, "La%d", k);
        int a = bg_model_column_index(model, col_name);
        snprintf(col_name, sizeof col_name, "Lb%d", k);
        int b = bg_model_column_index(model, col_name);
        if (a < 0 || b < 0) {
            CHECK_MSG(0, "random graph %d: no column La%d / Lb%d", index, k, k);
            ok = 0;
            continue;
        }
        double law_scale = 0, gap = 0, at = 0, got = 0, want = 0;
        for (int r = 0; r < rows.n_rows; r++) {
            double x = rows_cell(&rows, r, a), y = rows_cell(&rows, r, b);
            law_scale = fmax(law_scale, fmax(fabs(x), fabs(y)));
            if (!(fabs(x - y) <= gap)) {
                gap = isnan(x - y) ? INFINITY : fabs(x - y);
                at = rows_cell(&rows, r, 0);
                got = x;
                want = y;
            }
        }
        double law_tol = 1e-7 * (1 + law_scale);
        tally->worst_law = fmax(tally->worst_law, gap / law_tol);
        if (gap > law_tol && ++laws_failed <= 3)
            fprintf(stderr, "  random graph %d: law %d (La%d = Lb%d) off by %.3g at t = %g: %.17g vs %.17g\n",
                    index, k, k, k, gap, at, got, want);
    }
    CHECK_MSG(laws_failed == 0, "random graph %d: %d of its %d laws do not hold", index,
              laws_failed, gen.n_laws);
    ok &= laws_failed == 0;
done:
    if (!ok) report_graph(tally, index, seed, &gen, diags);
    free(rows.data);
    bg_model_free(model);
    bg_system_free(system);
    generated_free(&gen);
    bg_diags_free(diags);
}

static uint64_t splitmix64(uint64_t x)
{
    x += 0x9E3779B97F4A7C15ull;
    x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
    x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
    return x ^ (x >> 31);
}

void suite_random(void)
{
    uint64_t master = RANDOM_SEED;
    int count = RANDOM_COUNT;
    const char *env = getenv("BG_RANDOM_SEED");
    if (env && *env) master = strtoull(env, NULL, 0);
    env = getenv("BG_RANDOM_COUNT");
    if (env && *env) count = atoi(env);
    const char *only = getenv("BG_RANDOM_ONLY"); /* one index, to reproduce a failure */

    struct timespec start, stop;
    clock_gettime(CLOCK_MONOTONIC, &start);
    Tally tally = {0};
    for (int i = 0; i < count; i++) {
        if (only && *only && atoi(only) != i) continue;
        run_graph(&tally, i, splitmix64(master + (uint64_t)i));
    }
    clock_gettime(CLOCK_MONOTONIC, &stop);
    double seconds = (double)(stop.tv_sec - start.tv_sec) + 1e-9 * (double)(stop.tv_nsec - start.tv_nsec);
    fprintf(stderr,
            "  note: [random] seed 0x%016llx: %d graphs, %d causal conflicts, %d refused, %d "
            "simulated (%d with derivative causality, %d with algebraic loops, %d both, %d with "
            "nonlinear storage, %d with a junction loop), %d failed; worst energy gap %.2g and law gap %.2g of the "
            "tolerance; %.1f s\n",
            (unsigned long long)master, tally.generated, tally.conflicts, tally.refused,
            tally.simulated, tally.derivative, tally.algebraic, tally.both, tally.nonlinear,
            tally.loops, tally.failed, tally.worst_energy, tally.worst_law, seconds);
    if (only && *only) return; /* a single graph proves no coverage */
    /* the generator must produce mostly usable graphs, and the library must accept them */
    CHECK_MSG(tally.refused * 10 <= tally.generated * 3, "%d of %d random graphs refused",
              tally.refused, tally.generated);
    CHECK_MSG(tally.simulated * 2 >= tally.generated, "only %d of %d random graphs simulated",
              tally.simulated, tally.generated);
    /* and must have covered the DAE path (with the default seed and count: about 40%, 9%,
     * 4%, 12% and 20% of the graphs) */
    int n = tally.generated;
    CHECK_MSG(tally.derivative >= 5 && tally.derivative >= n / 10,
              "only %d simulated graphs with derivative causality", tally.derivative);
    CHECK_MSG(tally.algebraic >= 5 && tally.algebraic >= n / 40,
              "only %d simulated graphs with algebraic loops", tally.algebraic);
    CHECK_MSG(tally.both >= 2 && tally.both >= n / 100,
              "only %d simulated graphs with both", tally.both);
    CHECK_MSG(tally.nonlinear >= 5 && tally.nonlinear >= n / 40,
              "only %d simulated graphs with nonlinear storage", tally.nonlinear);
    CHECK_MSG(tally.loops >= 5 && tally.loops >= n / 40,
              "only %d simulated graphs with a junction loop", tally.loops);
}
