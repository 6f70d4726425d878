#include "plan_drive.h"

int plan_drive(vsa2_plan *p, uint64_t k0, uint64_t n, int ncmd, const uint64_t *cmd_k, const double *cmd_q,
               const double *cmd_dq, const double *cmd_sigma, int *rc, vsa2_real *out, vsa2_real *last)
{
    vsa2_real qd[5], sd[3];
    uint64_t i;
    int j = 0, m;
    while (j < ncmd && cmd_k[j] < k0) {
        ++j;
    }
    for (i = 0; i < n; ++i) {
        const uint64_t k = k0 + i;
        while (j < ncmd && cmd_k[j] == k) {
            rc[j] = vsa2_plan_command(p, k, (vsa2_real)cmd_q[j], (vsa2_real)cmd_dq[j], (vsa2_real)cmd_sigma[j]);
            ++j;
        }
        (void)vsa2_plan_eval(p, k, qd, sd);
        if (out) {
            for (m = 0; m < 5; ++m) {
                out[8 * i + (uint64_t)m] = qd[m];
            }
            for (m = 0; m < 3; ++m) {
                out[8 * i + 5 + (uint64_t)m] = sd[m];
            }
        }
    }
    for (m = 0; m < 5; ++m) {
        last[m] = qd[m];
    }
    for (m = 0; m < 3; ++m) {
        last[5 + m] = sd[m];
    }
    return j;
}
