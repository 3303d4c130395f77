/* libbond's own serial N_Vector (internal, not installed).
 *
 * Debian's nvecserial is built at -O0; this one is compiled with the library's flags. It keeps
 * nvecserial's arithmetic: element-wise operations give the same bits, and reductions add in
 * index order, so a run gives the same numbers with either vector (with the fused operations
 * enabled on both: this vector always has them).
 *
 * The vector reports SUNDIALS_NVEC_SERIAL: SUNDIALS 6.4's dense and KLU solvers refuse any
 * other id. So its content starts with nvecserial's own content struct, and NV_DATA_S,
 * NV_LENGTH_S and N_VGetArrayPointer work on it as on a serial vector.
 *
 * Every vector shares one read-only ops table: do not call N_VEnable*_Serial on these vectors
 * (it would write into that table), nor N_VDestroy_Serial (use N_VDestroy).
 *
 * bg_nvector_new and bg_nvector_wrap allocate through bg_malloc, so bg_set_allocator's hook
 * sees them. Clones (N_VClone, N_VCloneEmpty: IDA makes its work vectors so) use malloc, like
 * all of SUNDIALS's own allocations: SUNDIALS 6.4's N_VClone dereferences a NULL clone. */
#ifndef BG_NVECTOR_H
#define BG_NVECTOR_H

#include <sundials/sundials_nvector.h>

/* A vector of length elements (uninitialised) that owns its data, or NULL when out of memory,
 * when length < 0 or when ctx is NULL. Free with N_VDestroy. */
N_Vector bg_nvector_new(sunindextype length, SUNContext ctx);

/* A vector over the caller's array data (length elements; may be NULL until
 * N_VSetArrayPointer), which N_VDestroy leaves alone. NULL as for bg_nvector_new. Clones of it
 * own their data. */
N_Vector bg_nvector_wrap(sunindextype length, double *data, SUNContext ctx);

/* The vector's data array (NULL for v NULL, length 0 or an empty clone); owned by v or by
 * whoever wrapped it. */
double *bg_nvector_data(N_Vector v);

#endif
