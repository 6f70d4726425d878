/* Test driver of the reference generator (tests/test_plan.py): runs a command schedule and the
 * per-step evaluation in C, so that sweeps of 10^7 steps take seconds. Not part of the library. */
#ifndef PLAN_DRIVE_H
#define PLAN_DRIVE_H
#include "vsa2_plan.h"
/* vsa2gen:api-begin */
/* Steps k0 .. k0 + n - 1: before step k, every command j with cmd_k[j] == k (sorted) is given
 * (its return code in rc[j]); then out[8 i .. 8 i + 7] = qd[0..4], sd[0..2] of step k0 + i.
 * out may be NULL (only the last step's references are kept, in last[8]). Returns the number of
 * commands given. */
int plan_drive(vsa2_plan *p, uint64_t k0, uint64_t n, int ncmd, const uint64_t *cmd_k, const double *cmd_q,
               const double *cmd_dq, const double *cmd_sigma, int *rc, vsa2_real *out, vsa2_real *last);
/* vsa2gen:api-end */
#endif
