/* Test driver of the runtime's generated kernels (tests/test_runtime_kernels.py): calls the runtime's
 * entry points of generated/vsa2.c (vsa2.h, VSA2_INTERNAL) and the guard's inline kernels of
 * generated/vsa2_runtime_config.h, which the cffi declaration does not see. Not part of the library. */
#ifndef RT_KERNELS_H
#define RT_KERNELS_H
#include "vsa2.h"
/* vsa2gen:api-begin */
void rtk_smoothstep(vsa2_real a, vsa2_real d, vsa2_real u, vsa2_real T, vsa2_real v[5]);
void rtk_drop(vsa2_real a, vsa2_real d, vsa2_real u, vsa2_real T, vsa2_real v[3]);
/* vsa2_rt_switch with the tracking law's terms A (row-major), w given. */
int rtk_switch(const vsa2_real A[4], const vsa2_real w[2], const vsa2_real kq[4], const vsa2_real ks[2],
               const vsa2_real qd[5], const vsa2_real sd_track[3], const vsa2_real kr[3], vsa2_real kR,
               const vsa2_real x[6], const vsa2_real aux[6], vsa2_real r, const vsa2_real sd[3], vsa2_real tau[2]);
/* The deflection guard of vsa2_runtime_config.h (vsa2_guard_constants, vsa2_k_guard_mid) at parameters p,
 * bandwidth w, phi_guard: the interval [lo_i, hi_i] of tau_i (both half-widths half) and the constants. */
void rtk_guard(const vsa2_params *p, vsa2_real w, vsa2_real phi_guard, const vsa2_real x[6], const vsa2_real aux[5],
               vsa2_real lo[2], vsa2_real hi[2], vsa2_real half[1]);
/* vsa2gen:api-end */
#endif
