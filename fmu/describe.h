/* describe.h: what bond export-fmu knows of the model it packs, and the modelDescription.xml it
 * writes from it (describe.c). The counts, names and Jacobian patterns are bond export-c's own
 * account of the C it wrote (BgExport's data, which MODEL.h and MODEL.c's tables hold too);
 * the units and the parameters' values come from the graph and its compiled model. */
#ifndef FMU_DESCRIBE_H
#define FMU_DESCRIBE_H

#include <stddef.h>

#include "bond.h"

typedef struct {
    const BgExport *exported; /* the counts, names and patterns, borrowed: it outlives this */
    char *name;               /* MODEL, the modelIdentifier */
    char **state_units, **param_units, **output_units; /* NULL entries: no unit known; states:
                                                        * the n_unknowns */
    double *param_values;
    char guid[40]; /* "{8-4-4-4-12}" */
} FmuModel;

/* The model from export-c's account of it, the units and values from graph and model. 0, or
 * -1 with why (a message). Free with fmu_model_clear either way. */
int fmu_model_read(FmuModel *fmu, const BgExport *exported, const BgGraph *graph,
                   const BgModel *model, char *why, size_t why_size);
void fmu_model_clear(FmuModel *fmu);

/* modelDescription.xml (malloc'd; caller frees), and fmu->guid set: a hash of the description
 * and of MODEL.c, stable for the same model and options. NULL when out of memory. */
char *fmu_model_description(FmuModel *fmu, const char *model_source, const char *tool);

/* fmu_model.h, the runtime's view of the model (malloc'd; caller frees), after
 * fmu_model_description (it holds the GUID). */
char *fmu_model_header(const FmuModel *fmu);

#endif
