/* The C emitter of native.c, for other generators of C from expressions (export.c): the same
 * statements the native kernels are made of (one const local per operation node, each shared
 * node once, leaves in place, the same libm calls), so that code from it gives the bits of
 * ex_tape_eval on the same roots when compiled as native.h says (-ffp-contract=off, the
 * transcendental functions not folded by the compiler). Internal, not installed. */
#ifndef BG_EMIT_H
#define BG_EMIT_H

#include "internal.h"

/* Writes the C of variable var (an operand: "y[3]", "p->k", a constant) into text. */
typedef void (*BgLeafFn)(void *user, BgBuf *text, int var);

typedef struct BgCEmitter BgCEmitter;

/* An emitter writing into text, variables written by leaf(user, ...). Its arrays cover the
 * nodes pool holds now: make every root first. NULL when out of memory. */
BgCEmitter *bg_c_emitter_new(const ExPool *pool, BgLeafFn leaf, void *user, BgBuf *text);
void bg_c_emitter_free(BgCEmitter *emitter);
/* One function body's locals for roots, "    const double v<k> = ...;" (k from 0 in each
 * body: nodes of an earlier body are written again). 0, or -1 (a bad root, out of memory). */
int bg_c_emit_locals(BgCEmitter *emitter, const ExNode *roots, int n_roots);
/* A root of the last bg_c_emit_locals as a C operand: its local, a leaf or a constant. */
void bg_c_emit_operand(BgCEmitter *emitter, ExNode node);
/* A double as a C99 hex literal that reads back to the same bits, whatever the locale
 * (bg_bits(0x...ULL) for NaN and inf, from bg_c_helpers). */
void bg_c_append_double(BgBuf *text, double value);
/* The static inline helpers the emitted C calls (bg_lt, bg_if, bg_bits, ...). */
const char *bg_c_helpers(void);

#endif
