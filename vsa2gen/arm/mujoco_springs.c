/* The VSA-II springs as MuJoCo passive forces: see mujoco_springs.h. */
#include "mujoco_springs.h"

#include <mujoco/mujoco.h>

static vsa2_mj_springs *active; /* the installed configuration (mjcb_passive is global too) */

int vsa2_mj_springs_eval(vsa2_mj_springs *s, const double *qpos, double *qfrc) {
    int j, i;
    if (s == NULL || s->n < 1 || s->n > VSA2_MJ_MAX_JOINTS) {
        return VSA2_E_RANGE;
    }
    for (j = 0; j < s->n; ++j) {
        const double q = qpos[s->link_qpos[j]];
        for (i = 0; i < 2; ++i) {
            vsa2_real out[5];
            const int rc = vsa2_spring(&s->p[j], i + 1, (vsa2_real)(qpos[s->rotor_qpos[i][j]] - q), out);
            if (rc != VSA2_OK) {
                if (s->rc == VSA2_OK) {
                    s->rc = rc;
                    s->err_joint = j;
                    s->err_side = i + 1;
                }
                s->err_count++;
                continue;
            }
            qfrc[s->rotor_dof[i][j]] -= 2.0 * (double)out[1];
            qfrc[s->link_dof[j]] += 2.0 * (double)out[1];
        }
    }
    return VSA2_OK;
}

static void passive(const mjModel *m, mjData *d) {
    (void)m;
    if (active != NULL) {
        active->calls++;
        (void)vsa2_mj_springs_eval(active, d->qpos, d->qfrc_passive);
    }
}

int vsa2_mj_springs_install(vsa2_mj_springs *s) {
    if (s != NULL && (s->n < 1 || s->n > VSA2_MJ_MAX_JOINTS)) {
        return VSA2_E_RANGE;
    }
    active = s;
    mjcb_passive = s != NULL ? passive : NULL;
    return VSA2_OK;
}
