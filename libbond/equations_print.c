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
    char text[512];
} LatexNames;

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
        char *name = ex_latex_name(graph->states[var - system->var_rate0].name);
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
    snprintf(names->text, sizeof names->text, "%s", bg_system_var_name(system, var));
    return names->text;
}

/* Lines of one listing: plain text one a line, or LaTeX rows "lhs &= rhs" joined by \\. */
typedef struct {
    BgBuf *buf;
    int latex, rows;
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

static char *print_node(const BgSystem *system, ExNode node, int latex)
{
    node = ex_simplify(system->pool, node);
    if (!latex) return ex_print(system->pool, node, bg_system_var_name_fn, (void *)system);
    LatexNames names = {system, ""};
    return ex_print_latex(system->pool, node, latex_name_fn, &names);
}

static char *print_name(const char *name, int latex)
{
    return latex ? ex_latex_name(name) : bg_strdup(name);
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
        if (!ex_is_const(graph->pool, param->value, &constant))
            expr = print_node(system, param->value, lines->latex);
        char *name = print_name(param->name, lines->latex);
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
        char *rhs = print_node(system, signal->value, lines->latex);
        char *name = print_name(signal->name, lines->latex);
        equation(lines, name, rhs, NULL);
        bg_free(rhs);
        bg_free(name);
    }
}

/* The state equations, the eliminated states, the algebraic equations, then the outputs. */
static void print_equations(const BgSystem *system, Lines *lines, int headings)
{
    const BgGraph *graph = system->graph;
    int latex = lines->latex;
    char label[160];
    if (headings) heading(lines, "equations");
    for (int s = 0; s < graph->n_states; s++) {
        if (system->rate[s] == EX_NONE) continue;
        char *rhs = print_node(system, system->rate[s], latex);
        char *name = print_name(graph->states[s].name, latex);
        char *lhs = latex ? dotted(name) : bg_strprintf("d(%s)/dt", graph->states[s].name);
        equation(lines, lhs, rhs, NULL);
        bg_free(lhs);
        bg_free(rhs);
        bg_free(name);
    }
    for (int s = 0; s < graph->n_states; s++) {
        if (system->dependent_keep[s] == EX_NONE) continue;
        if (bg_system_state_is_algebraic(system, s)) continue; /* its law is below */
        char *rhs = print_node(system, system->dependent_keep[s], latex);
        char *name = print_name(graph->states[s].name, latex);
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
        char *rhs = print_node(system, a->residual_keep, latex);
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
        char *rhs = print_node(system, system->signal_keep[i], latex);
        char *name = print_name(graph->signals[i].name, latex);
        equation(lines, name, rhs, NULL);
        bg_free(rhs);
        bg_free(name);
    }
}

static char *print_system(const BgSystem *system, int latex, int self_contained)
{
    BgBuf buf = {0};
    Lines lines = {&buf, latex, 0};
    if (latex) bg_buf_append(&buf, "\\begin{align*}\n");
    if (self_contained) {
        print_params(system, &lines);
        print_signals(system, &lines);
    }
    print_equations(system, &lines, self_contained);
    if (latex) bg_buf_append(&buf, lines.rows ? "\n\\end{align*}\n" : "\\end{align*}\n");
    return bg_buf_take(&buf);
}

char *bg_system_print(const BgSystem *system, int latex)
{
    return print_system(system, latex, 0);
}

char *bg_system_print_all(const BgSystem *system, int latex)
{
    return print_system(system, latex, 1);
}
