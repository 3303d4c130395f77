/* The render stage's own interface between its two files: labels.c turns names and
 * expressions into the text a bond-graph engineer expects to read (alpha1 -> α1,
 * alpha1^2/2 -> α1²/2, -sin(phi)/beta -> −sin(φ)/β); render.c builds the Graphviz graph and
 * lays it out. Not installed. */
#ifndef BG_RENDER_H
#define BG_RENDER_H

#include "../libbond/internal.h"

/* A name as drawn: each underscore-separated piece that spells a Greek letter becomes that
 * letter (alpha1 -> α1, x_phi -> x_φ, Omega -> Ω); the rest is kept (J_t, a2_0). For a
 * flattened name ("board.alpha1") only the last component is drawn: the cluster says the
 * rest. Appends to buf. */
void bg_render_name(BgBuf *buf, const char *name, int with_greek); /* 0: no Greek letters */
/* The same for a whole name, every component kept (board.alpha1 -> board.α1, k_w with its
 * subscript marks): what `bond plot` labels its axes with. Caller frees; NULL when out of
 * memory. */
char *bg_render_name_text(const char *name, int with_greek);
/* The marks bg_render_name puts around a subscript (the w of k_w); a label that holds them is
 * written as a Graphviz HTML-like label with <SUB>, any other as plain text. */
#define BG_RENDER_SUB_START "\x01"
#define BG_RENDER_SUB_END "\x02"

/* An expression of graph's pool as drawn: Unicode minus, superscript integer powers, √,
 * |x|, ½ for a factor 0.5 or a division by 2 (½α1²; ⅓ and ¼ too), constant factors written
 * before names without a sign (2Jt), names
 * through bg_render_name, bond variables as e(b1) and f(b1). Appends to buf. Very deep
 * expressions are cut short with "…". */
void bg_render_expr(BgBuf *buf, const BgGraph *graph, ExNode node, int with_greek);

#endif
