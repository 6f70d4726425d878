#define VSA2_INTERNAL /* the runtime's entry points of vsa2.h */
#include "rt_kernels.h"
#include "vsa2_runtime_config.h" /* the guard's kernels (static inline, under VSA2_INTERNAL) */

void rtk_smoothstep(vsa2_real a, vsa2_real d, vsa2_real u, vsa2_real T, vsa2_real v[5])
{
    vsa2_rt_smoothstep(a, d, u, T, v);
}

void rtk_drop(vsa2_real a, vsa2_real d, vsa2_real u, vsa2_real T, vsa2_real v[3])
{
    vsa2_rt_drop(a, d, u, T, v);
}

int rtk_switch(const vsa2_real A[4], const vsa2_real w[2], const vsa2_real kq[4], const vsa2_real ks[2],
               const vsa2_real qd[5], const vsa2_real sd_track[3], const vsa2_real kr[3], vsa2_real kR,
               const vsa2_real x[6], const vsa2_real aux[6], vsa2_real r, const vsa2_real sd[3], vsa2_real tau[2])
{
    vsa2_law_terms lt;
    int i;
    for (i = 0; i < 4; ++i) {
        lt.A[i] = A[i];
    }
    lt.w[0] = w[0];
    lt.w[1] = w[1];
    return vsa2_rt_switch(&lt, kq, ks, qd, sd_track, kr, kR, x, aux, r, sd, tau);
}

void rtk_guard(const vsa2_params *p, vsa2_real w, vsa2_real phi_guard, const vsa2_real x[6], const vsa2_real aux[5],
               vsa2_real lo[2], vsa2_real hi[2], vsa2_real half[1])
{
    vsa2_guard g;
    vsa2_real mid[2];
    int i;
    vsa2_guard_constants(p, w, phi_guard, &g);
    vsa2_k_guard_mid(&g, p, x, aux, mid);
    for (i = 0; i < 2; ++i) {
        lo[i] = mid[i] - g.half;
        hi[i] = mid[i] + g.half;
    }
    half[0] = g.half;
}
