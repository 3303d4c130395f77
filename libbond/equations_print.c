/* Equations a reader can use: bg_system_print's text, and the self-contained form of
 * `bond equations` (bg_system_print_all): the parameters with their values and units, then
 * the signals (a connected input reads "ctl.phi = board.phi"), then the equations, each list
 * in the order a reader needs (what a line uses comes before it). LaTeX is one align* block:
 * rates as \dot{x}, bond variables as e_{b3} and f_{b3}. */
#include <math.h>
#include <string.h>

#include "internal.h"

/* The LaTeX of a variable: names as ex_latex_name writes them, except the system's rates
 * (\dot{p}_{1}) and the bond variables ({e}_{b3}), which are written as LaTeX already (a name
 * that starts with '\' or '{' passes through ex_print_latex unchanged). */
typedef struct {
    const BgSystem *system;
    int no_greek;
    char text[512];
} LatexNames;

/* --no-greek: a name as written, its subscripts kept (alpha_1 -> \mathrm{alpha}_{1}), in
 * braces so that ex_print_latex passes it through. Caller frees. */
static char *braced_plain_name(const char *name)
{
    char *latex = ex_latex_name_plain(name);
    char *braced = latex ? bg_strprintf("{%s}", latex) : NULL;
    bg_free(latex);
    return braced;
}

/* \dot over the base of a LaTeX name: \alpha_{1} -> \dot{\alpha}_{1}. Caller frees. */
static char *dotted(const char *latex)
{
    if (!latex) return NULL;
    const char *sub = strstr(latex, "_{");
    size_t base = sub ? (size_t)(sub - latex) : strlen(latex);
    return bg_strprintf("\\dot{%.*s}%s", (int)base, latex, latex + base);
}

/* A bond id as a subscript: letters and digits as they are, the rest escaped. */
static void bond_subscript(const char *id, char *out, size_t size)
{
    size_t used = 0;
    for (const char *c = id; *c && used + 3 < size; c++) {
        if (*c == '_' || *c == '#' || *c == '%' || *c == '&' || *c == '$') out[used++] = '\\';
        out[used++] = *c;
    }
    out[used] = '\0';
}

static const char *latex_name_fn(void *user, int var)
{
    LatexNames *names = user;
    const BgSystem *system = names->system;
    const BgGraph *graph = system->graph;
    if (var >= system->var_rate0 && var < system->var_cj) {
        const char *state = graph->states[var - system->var_rate0].name;
        char *name = names->no_greek ? ex_latex_name_plain(state) : ex_latex_name(state);
        char *dot = dotted(name);
        snprintf(names->text, sizeof names->text, "%s", dot ? dot : "?");
        bg_free(name);
        bg_free(dot);
        return names->text;
    }
    if (var < graph->n_vars && (graph->vars[var].kind == BG_VAR_EFFORT ||
                                graph->vars[var].kind == BG_VAR_FLOW)) {
        char sub[256];
        bond_subscript(graph->bonds[graph->vars[var].index].id, sub, sizeof sub);
        snprintf(names->text, sizeof names->text, "{%s}_{%s}",
                 graph->vars[var].kind == BG_VAR_EFFORT ? "e" : "f", sub);
        return names->text;
    }
    const char *plain = bg_system_var_name(system, var);
    char *braced = names->no_greek ? braced_plain_name(plain) : NULL;
    snprintf(names->text, sizeof names->text, "%s", braced ? braced : plain);
    bg_free(braced);
    return names->text;
}

/* Lines of one listing: plain text one a line, or LaTeX rows "lhs &= rhs" joined by \\. */
typedef struct {
    BgBuf *buf;
    int latex, rows;
    const BgSystem *system;
    int no_greek;     /* BG_PRINT_NO_GREEK: names as written */
    ExSubst *numbers; /* BG_PRINT_NUMERIC: every parameter by its value; NULL: symbolic */
} Lines;

static void line_start(Lines *lines)
{
    if (lines->latex && lines->rows > 0) bg_buf_append(lines->buf, " \\\\\n");
    lines->rows++;
}

static void line_end(Lines *lines)
{
    if (!lines->latex) bg_buf_append(lines->buf, "\n");
}

/* A section's heading in text ("# parameters"); LaTeX has none. */
static void heading(Lines *lines, const char *title)
{
    if (!lines->latex) bg_buf_printf(lines->buf, "# %s\n", title);
}

static char *print_node(const Lines *lines, ExNode node)
{
    const BgSystem *system = lines->system;
    if (lines->numbers && node != EX_NONE) node = ex_subst_apply(lines->numbers, node);
    node = ex_simplify(system->pool, node);
    if (!lines->latex) return ex_print(system->pool, node, bg_system_var_name_fn, (void *)system);
    LatexNames names = {system, lines->no_greek, ""};
    return ex_print_latex(system->pool, node, latex_name_fn, &names);
}

static char *print_name(const Lines *lines, const char *name)
{
    if (!lines->latex) return bg_strdup(name);
    return lines->no_greek ? braced_plain_name(name) : ex_latex_name(name);
}

/* "lhs = rhs" (text) or "lhs &= rhs" (LaTeX), then suffix (text only). */
static void equation(Lines *lines, const char *lhs, const char *rhs, const char *suffix)
{
    line_start(lines);
    bg_buf_printf(lines->buf, "%s %s= %s%s", lhs ? lhs : "?", lines->latex ? "&" : "",
                  rhs ? rhs : "?", !lines->latex && suffix ? suffix : "");
    line_end(lines);
    if (!lhs || !rhs) lines->buf->failed = 1;
}

/* Every parameter after those it uses: "k2 = 2*k = 16 N/m" (a constant only once). */
static void print_params(const BgSystem *system, Lines *lines)
{
    const BgGraph *graph = system->graph;
    if (graph->n_params == 0) return;
    double *values = bg_calloc((size_t)graph->n_vars + 1, sizeof *values);
    if (!values) {
        lines->buf->failed = 1;
        return;
    }
    heading(lines, "parameters");
    for (int k = 0; k < graph->n_params; k++) {
        const BgParam *param = &graph->params[graph->param_order[k]];
        double value = ex_eval(graph->pool, param->value, values);
        values[param->var] = value;
        char number[64], *expr = NULL;
        ex_format_number(value, number, sizeof number);
        double constant;
        if (!ex_is_const(graph->pool, param->value, &constant)) {
            /* a parameter's own expression stays symbolic: it is what --numeric fills in */
            ExSubst *numbers = lines->numbers;
            lines->numbers = NULL;
            expr = print_node(lines, param->value);
            lines->numbers = numbers;
        }
        char *name = print_name(lines, param->name);
        char *rhs;
        const char *unit = param->unit && param->unit[0] ? param->unit : NULL;
        if (lines->latex)
            rhs = bg_strprintf("%s%s%s%s%s", expr ? expr : "", expr ? " = " : "", number,
                               unit ? "\\;\\text{" : "", unit ? unit : "");
        else
            rhs = bg_strprintf("%s%s%s%s%s", expr ? expr : "", expr ? " = " : "", number,
                               unit ? " " : "", unit ? unit : "");
        char *full = rhs && lines->latex && unit ? bg_strprintf("%s}", rhs) : NULL;
        equation(lines, name, full ? full : rhs, NULL);
        bg_free(full);
        bg_free(rhs);
        bg_free(name);
        bg_free(expr);
    }
    bg_free(values);
}

/* The signals that are not outputs, each after those it uses (the graph keeps them so). */
static void print_signals(const BgSystem *system, Lines *lines)
{
    const BgGraph *graph = system->graph;
    int shown = 0;
    for (int i = 0; i < graph->n_signals; i++) {
        const BgSignal *signal = &graph->signals[i];
        if (signal->is_output) continue;
        if (!shown++) heading(lines, "signals");
        char *rhs = print_node(lines, signal->value);
        char *name = print_name(lines, signal->name);
        equation(lines, name, rhs, NULL);
        bg_free(rhs);
        bg_free(name);
    }
}

/* The rates of an implicit system solved for a reader: a rate that reads the derivative of
 * a state in derivative causality (d(pa)/dt = F - d(pb)/dt, pb = J2*pa/J1) has that
 * derivative written out in the independent rates (the chain rule the system already did),
 * and the equation, affine in those rates, is solved for its own: d(pa)/dt = F/(1 + J2/J1),
 * simplified. Where it couples several independent rates it stays a row of the mass matrix,
 * lhs = (1 - c_ii) d(x_i)/dt - sum c_ij d(x_j)/dt. rhs[s] (and lhs[s] where the row couples)
 * per state, or both NULL when there is nothing to solve. */
typedef struct {
    ExNode *rhs, *lhs;
} Solved;

static void solved_free(Solved *solved)
{
    bg_free(solved->rhs);
    bg_free(solved->lhs);
    solved->rhs = solved->lhs = NULL;
}

static void solve_rates(const BgSystem *system, Solved *solved)
{
    const BgGraph *graph = system->graph;
    ExPool *pool = system->pool;
    solved->rhs = solved->lhs = NULL;
    if (!system->implicit) return;
    int n = graph->n_states, any = 0;
    for (int s = 0; s < n; s++)
        any |= system->dependent_keep[s] != EX_NONE && !bg_system_state_is_algebraic(system, s);
    if (!any) return;
    ExNode *to_independent = bg_malloc(((size_t)system->n_vars + 1) * sizeof(ExNode));
    ExNode *rates_zero = bg_malloc(((size_t)system->n_vars + 1) * sizeof(ExNode));
    solved->rhs = bg_malloc(((size_t)n + 1) * sizeof(ExNode));
    solved->lhs = bg_malloc(((size_t)n + 1) * sizeof(ExNode));
    ExSubst *substitute = NULL, *at_rest = NULL;
    int failed = !to_independent || !rates_zero || !solved->rhs || !solved->lhs;
    for (int v = 0; !failed && v < system->n_vars; v++) to_independent[v] = rates_zero[v] = EX_NONE;
    for (int s = 0; !failed && s < n; s++) {
        int dependent =
            system->dependent_keep[s] != EX_NONE && !bg_system_state_is_algebraic(system, s);
        if (dependent) to_independent[system->var_rate0 + s] = system->rate_full[s];
        else rates_zero[system->var_rate0 + s] = ex_const(pool, 0);
    }
    if (!failed) {
        substitute = ex_subst_new(pool, to_independent, system->n_vars);
        at_rest = ex_subst_new(pool, rates_zero, system->n_vars);
        failed = !substitute || !at_rest;
    }
    for (int s = 0; !failed && s < n; s++) {
        solved->rhs[s] = system->rate[s];
        solved->lhs[s] = EX_NONE;
        if (system->rate[s] == EX_NONE) continue;
        ExNode rate = ex_subst_apply(substitute, system->rate[s]);
        ExNode rest = ex_subst_apply(at_rest, rate);
        if (rate == EX_NONE || rest == EX_NONE) {
            failed = 1;
            break;
        }
        /* coefficients of the independent rates: constant in them when the row is affine */
        ExNode own = EX_NONE, lhs = EX_NONE;
        int coupled = 0, affine = 1;
        for (int j = 0; j < n && affine; j++) {
            if (rates_zero[system->var_rate0 + j] == EX_NONE) continue; /* dependent */
            ExNode c = ex_diff(pool, rate, system->var_rate0 + j);
            double value;
            if (ex_is_const(pool, c, &value) && value == 0) continue;
            ExNode c_at_rest = ex_subst_apply(at_rest, c);
            affine = c_at_rest == c; /* it reads no rate */
            if (j == s) {
                own = c;
            } else {
                coupled = 1;
                ExNode term = ex_mul(pool, c, ex_var(pool, system->var_rate0 + j));
                lhs = lhs == EX_NONE ? ex_neg(pool, term) : ex_sub(pool, lhs, term);
            }
        }
        if (!affine) continue; /* printed as the system has it */
        ExNode diagonal = own == EX_NONE ? ex_const(pool, 1) : ex_sub(pool, ex_const(pool, 1), own);
        if (!coupled) {
            solved->rhs[s] = ex_div(pool, rest, diagonal);
            continue;
        }
        ExNode mine = ex_mul(pool, diagonal, ex_var(pool, system->var_rate0 + s));
        solved->lhs[s] = ex_add(pool, mine, lhs);
        solved->rhs[s] = rest;
    }
    ex_subst_free(substitute);
    ex_subst_free(at_rest);
    bg_free(to_independent);
    bg_free(rates_zero);
    if (failed) solved_free(solved);
}

/* The state equations, the eliminated states, the algebraic equations, then the outputs. */
static void print_equations(const BgSystem *system, Lines *lines, int headings)
{
    const BgGraph *graph = system->graph;
    int latex = lines->latex;
    char label[160];
    if (headings) heading(lines, "equations");
    Solved solved;
    solve_rates(system, &solved);
    for (int s = 0; s < graph->n_states; s++) {
        if (system->rate[s] == EX_NONE) continue;
        char *rhs = print_node(lines, solved.rhs ? solved.rhs[s] : system->rate[s]);
        char *name = print_name(lines, graph->states[s].name);
        char *lhs = latex ? dotted(name) : bg_strprintf("d(%s)/dt", graph->states[s].name);
        if (solved.lhs && solved.lhs[s] != EX_NONE) { /* a row of the mass matrix */
            bg_free(lhs);
            lhs = print_node(lines, solved.lhs[s]);
        }
        equation(lines, lhs, rhs, NULL);
        bg_free(lhs);
        bg_free(rhs);
        bg_free(name);
    }
    solved_free(&solved);
    for (int s = 0; s < graph->n_states; s++) {
        if (system->dependent_keep[s] == EX_NONE) continue;
        if (bg_system_state_is_algebraic(system, s)) continue; /* its law is below */
        char *rhs = print_node(lines, system->dependent_keep[s]);
        char *name = print_name(lines, graph->states[s].name);
        char suffix[256];
        snprintf(suffix, sizeof suffix, "    (%s in derivative causality: eliminated)",
                 bg_element_label(&graph->elements[graph->states[s].element], label,
                                  sizeof label));
        equation(lines, name, rhs, suffix);
        bg_free(rhs);
        bg_free(name);
    }
    for (int k = 0; k < system->n_algebraic; k++) {
        const BgAlgebraic *a = &system->algebraic[k];
        char *rhs = print_node(lines, a->residual_keep);
        char suffix[256];
        snprintf(suffix, sizeof suffix, "    (algebraic: %s, %s)", bg_var_name(graph, a->var),
                 a->torn                                    ? "breaks an algebraic loop"
                 : graph->vars[a->var].kind == BG_VAR_STATE ? "a nonlinear law in derivative causality"
                                                            : "an implicit law");
        equation(lines, "0", rhs, suffix);
        bg_free(rhs);
    }
    int outputs = 0;
    for (int i = 0; i < graph->n_signals; i++) {
        if (!graph->signals[i].is_output) continue;
        if (headings && !outputs++) heading(lines, "outputs");
        char *rhs = print_node(lines, system->signal_keep[i]);
        char *name = print_name(lines, graph->signals[i].name);
        equation(lines, name, rhs, NULL);
        bg_free(rhs);
        bg_free(name);
    }
}

/* Every parameter by its value, in dependency order: for BG_PRINT_NUMERIC. NULL when out of
 * memory. */
static ExSubst *numbers_of(const BgSystem *system, ExNode **map_out)
{
    const BgGraph *graph = system->graph;
    double *values = bg_calloc((size_t)graph->n_vars + 1, sizeof *values);
    ExNode *map = bg_malloc(((size_t)graph->n_vars + 1) * sizeof *map);
    ExSubst *subst = NULL;
    if (values && map) {
        for (int v = 0; v < graph->n_vars; v++) map[v] = EX_NONE;
        for (int k = 0; k < graph->n_params; k++) {
            const BgParam *param = &graph->params[graph->param_order[k]];
            values[param->var] = ex_eval(graph->pool, param->value, values);
            map[param->var] = ex_const(graph->pool, values[param->var]);
        }
        subst = ex_subst_new(graph->pool, map, graph->n_vars);
    }
    bg_free(values);
    *map_out = map;
    return subst;
}

static char *print_system(const BgSystem *system, unsigned flags, int self_contained)
{
    BgBuf buf = {0};
    int latex = (flags & BG_PRINT_LATEX) != 0;
    Lines lines = {&buf, latex, 0, system, (flags & BG_PRINT_NO_GREEK) != 0, NULL};
    ExNode *number_map = NULL;
    if (flags & BG_PRINT_NUMERIC) {
        lines.numbers = numbers_of(system, &number_map);
        if (!lines.numbers) buf.failed = 1;
    }
    if (latex) bg_buf_append(&buf, "\\begin{align*}\n");
    if (self_contained) {
        print_params(system, &lines);
        print_signals(system, &lines);
    }
    print_equations(system, &lines, self_contained);
    if (latex) bg_buf_append(&buf, lines.rows ? "\n\\end{align*}\n" : "\\end{align*}\n");
    ex_subst_free(lines.numbers);
    bg_free(number_map);
    return bg_buf_take(&buf);
}

char *bg_system_print(const BgSystem *system, int latex)
{
    return print_system(system, latex ? BG_PRINT_LATEX : 0, 0);
}

char *bg_system_print_all(const BgSystem *system, unsigned flags)
{
    return print_system(system, flags, 1);
}
