/* The VSA-II springs of an arm as MuJoCo passive forces (vsa2gen.arm.mujoco_plant).
 *
 * MuJoCo calls mjcb_passive at every evaluation of the dynamics (each RK4 stage too); the callback
 * installed here adds, per joint j and side i, the spring torque of the model's characteristic,
 * T = s[1] of vsa2_spring (generated/vsa2.c, the derivation's code) at phi = theta_i - q_j:
 *     qfrc_passive[theta_i,j] -= 2 T,   qfrc_passive[q_j] += 2 T   (model (19)).
 * One configuration is active per process (mjcb_passive is a global of libmujoco). A deflection
 * outside the model's domain (|phi| >= phi_max) adds nothing for that side and records the error:
 * rc (the vsa2_spring code), err_joint, err_side, err_count; the caller checks them after a step. */
#ifndef VSA2_MUJOCO_SPRINGS_H
#define VSA2_MUJOCO_SPRINGS_H

#include "vsa2.h"

/* vsa2gen:api-begin */
#define VSA2_MJ_MAX_JOINTS 6
typedef struct {
    int n;                                   /* joints, 1..VSA2_MJ_MAX_JOINTS */
    int link_qpos[VSA2_MJ_MAX_JOINTS];       /* qpos index of q_j */
    int link_dof[VSA2_MJ_MAX_JOINTS];        /* dof index of q_j */
    int rotor_qpos[2][VSA2_MJ_MAX_JOINTS];   /* qpos index of theta_{i+1},j */
    int rotor_dof[2][VSA2_MJ_MAX_JOINTS];    /* dof index of theta_{i+1},j */
    vsa2_params p[VSA2_MJ_MAX_JOINTS];       /* joint j's VSA-II (r_over_l, k1, k2 used by vsa2_spring) */
    int rc;                                  /* 0, or the first vsa2_spring error code since reset */
    int err_joint, err_side;                 /* where rc happened (0-based joint, side 1 or 2) */
    long err_count;                          /* spring evaluations that failed since reset */
    long calls;                              /* callback calls since reset */
} vsa2_mj_springs;

/* Install s as the active configuration (mjcb_passive = the springs), or uninstall with NULL.
 * VSA2_E_RANGE (nothing installed) if s->n is out of range. */
int vsa2_mj_springs_install(vsa2_mj_springs *s);
/* The springs' generalised forces at qpos into qfrc (length nv): the callback's arithmetic, for tests. */
int vsa2_mj_springs_eval(vsa2_mj_springs *s, const double *qpos, double *qfrc);
/* vsa2gen:api-end */

#endif
