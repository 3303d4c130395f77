/* Shared pieces of the element types. Each type lives in its own file behind one
 * BgElementType table; what two types have in common (a source law, a storage law, a
 * transformer law with or without modulation) lives in shared.c so it is written once. */
#ifndef BG_ELEMENTS_H
#define BG_ELEMENTS_H

#include "../libbond/internal.h"

extern const BgElementType bg_type_Se, bg_type_MSe, bg_type_Sf, bg_type_MSf, bg_type_I,
    bg_type_C, bg_type_R, bg_type_TF, bg_type_MTF, bg_type_GY, bg_type_MGY, bg_type_zero,
    bg_type_one;

/* Attribute slots shared by the tables of similar types (the index into BgElement.attr). */
enum { BG_SOURCE_VALUE = 0 };                                       /* Se, MSe, Sf, MSf */
enum { BG_STORE_LINEAR = 0, BG_STORE_ENERGY, BG_STORE_STATE, BG_STORE_INIT }; /* I, C */
enum { BG_TWOPORT_MODULUS = 0 };                                    /* TF, MTF, GY, MGY */

/* Checks that exactly one of the attributes in slots first and second is given. */
int bg_elem_exactly_one(const BgGraph *graph, const BgElement *element, int first, int second,
                        BgDiags *diags);
/* Checks that the attribute in slot is given. */
int bg_elem_required(const BgGraph *graph, const BgElement *element, int slot, BgDiags *diags);

int bg_source_effort_equations(BgEqCtx *ctx, const BgElement *element);
int bg_source_flow_equations(BgEqCtx *ctx, const BgElement *element);
int bg_storage_check(const BgGraph *graph, const BgElement *element, BgDiags *diags);
ExNode bg_storage_energy(BgEqCtx *ctx, const BgElement *element);
ExNode bg_storage_gradient(BgEqCtx *ctx, const BgElement *element); /* dH/dx */
int bg_transformer_equations(BgEqCtx *ctx, const BgElement *element);
int bg_gyrator_equations(BgEqCtx *ctx, const BgElement *element);
int bg_twoport_check(const BgGraph *graph, const BgElement *element, BgDiags *diags);
int bg_source_check(const BgGraph *graph, const BgElement *element, BgDiags *diags);
/* Both junctions; common_is_effort is 1 for a 0-junction, 0 for a 1-junction. */
int bg_junction_equations(BgEqCtx *ctx, const BgElement *element, int common_is_effort);

#endif
