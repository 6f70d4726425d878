/*
 * vsa2 online reference generator: turns target states (a goal at rest or a streamed setpoint)
 * into the link reference q_d with four derivatives and the stiffness reference sigma_d with two,
 * within limits on every derivative, from whatever state the reference is in (docs/runtime.md,
 * "Commands").
 *
 * Hand-written, C99, only <math.h> and vsa2.h, no allocation, no static mutable state.
 *
 * Position: piecewise-constant snap, at most 16 segments, each stored as its start time [s] from
 * the plan's start step and its start state (q, dq, ddq, d3q) with its snap; the step evaluates
 * one quartic (Horner) at the elapsed time (k - k0) dt computed from step indices, so nothing is
 * accumulated from step to step (no drift) and after the plan it outputs the goal state exactly.
 * Planning (vsa2_plan_command, not per step) is nested, each level one order up:
 *   level 2, acceleration change (a0, j0) -> (a1, 0): bang-bang snap with an optional constant-jerk
 *     phase, closed form;
 *   level 3, velocity change (v0, a0, j0) -> (v1, 0, 0): acceleration change to a peak ap, hold ap,
 *     change back to 0; ap by a bracketing root finder (Illinois), or |ap| = a_max with a hold;
 *   level 4, position: velocity change to a cruise vc, cruise, velocity change to the target;
 *     vc by the same root finder on the displacement, or |vc| at its bound with a cruise.
 * A streamed setpoint (q, dq) is planned in the frame moving with dq (target q + dq (t - t_cmd)).
 * Stiffness: the level-2 construction one order lower (|dsigma| <= sigma_rate_max,
 * |ddsigma| <= sigma_acc_max), at most 3 segments.
 * Watchdog: no command for t_watchdog -> a velocity change to 0 from the current state, the
 * stiffness plan untouched, `stale` set until the next command.
 */
#ifndef VSA2_PLAN_H
#define VSA2_PLAN_H

#include <stdint.h>

#include "vsa2.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Link names carry the precision, as in vsa2.h. One line per function of the api block below. */
#define vsa2_plan_init    VSA2_LINK_NAME(plan_init)
#define vsa2_plan_command VSA2_LINK_NAME(plan_command)
#define vsa2_plan_eval    VSA2_LINK_NAME(plan_eval)

/* vsa2gen:api-begin (this block is also the cffi declaration; keep it free of macros) */
typedef struct {
    vsa2_real v_max, a_max, j_max, s_max; /* |dq_d|, |ddq_d|, |d3q_d|, |d4q_d| bounds, all > 0 */
    vsa2_real sigma_rate_max;             /* |dsigma_d| bound [torque/(rad s)], > 0 */
    vsa2_real sigma_acc_max;              /* |ddsigma_d| bound [torque/(rad s^2)], > 0 */
    vsa2_real q_range[2];                 /* commanded q must lie in [q_min, q_max] [rad], q_min < q_max */
    vsa2_real sigma_range[2];             /* commanded sigma must lie in (lo, hi) [torque/rad], lo < hi */
    vsa2_real t_watchdog;                 /* [s], >= 0, 0 = off */
    vsa2_real dt;                         /* control period [s], > 0 */
} vsa2_plan_limits;

typedef struct {
    vsa2_plan_limits lim;     /* validated copy */
    uint64_t k0;              /* step index at which the position plan starts (t = 0) */
    uint64_t ks0;             /* step index at which the stiffness plan starts */
    uint64_t k_watchdog;      /* step at which the watchdog fires (UINT64_MAX: never) */
    uint64_t k_edge;          /* step at which a streamed extrapolation must stop to stay in q_range */
    uint64_t k_next;          /* the earlier of the two (the step's one comparison) */
    /* Segment i starts at m[i] dt - o[i] after step k0 (0 <= o[i] < dt), so it is the current one
     * for the steps m[i] <= k - k0 < m[i+1] and its elapsed time there is (k - k0 - m[i]) dt + o[i]:
     * integer indices and an offset below dt, exact at any length of plan. m[n], o[n]: its end. */
    uint32_t m[17];
    vsa2_real o[17];
    vsa2_real x[16][5];       /* each segment's start q, dq, ddq, d3q and its constant snap */
    vsa2_real qf, vf;         /* after the plan's end: q_d = qf + vf (elapsed since the end), dq_d = vf */
    uint32_t ms[4];           /* stiffness segments' starts and end, as m, o (from ks0) */
    vsa2_real os[4];
    vsa2_real xs[3][3];       /* each segment's start sigma, dsigma and its constant ddsigma */
    vsa2_real sf;             /* stiffness after its plan */
    int n, i;                 /* position segments, current one (advanced by vsa2_plan_eval) */
    int ns, is;               /* stiffness segments, current one */
    int stale;                /* 1 from a watchdog stop to the next accepted command */
    int iterations;           /* root-finder iterations of the last planning (cost telemetry) */
    unsigned int ready;       /* set by a successful vsa2_plan_init */
} vsa2_plan;

/* Validates lim (VSA2_E_NONFINITE for a NaN/inf field, VSA2_E_RANGE for one out of its range) and
 * starts a plan that holds q (dq = 0 ...) and sigma (finite, VSA2_E_NONFINITE otherwise) from
 * step k on; the watchdog, if on, counts from k. On error *p is zeroed (not ready). */
int vsa2_plan_init(vsa2_plan *p, const vsa2_plan_limits *lim, uint64_t k, vsa2_real q, vsa2_real sigma);

/* Re-plans from the reference's state at step k (the next step to be evaluated, k >= the last
 * evaluated one) towards the target: position q [rad], arrival velocity dq [rad/s] (0: a goal at
 * rest; otherwise a streamed setpoint, followed as q + dq (t - k dt) once reached), stiffness
 * sigma. VSA2_E_NONFINITE for a NaN/inf value, VSA2_E_RANGE for q outside q_range, |dq| > v_max,
 * sigma outside sigma_range, a null or uninitialised plan, or a plan that overflowed or would
 * last 2^32 steps or more (limits too extreme for the working precision). On error *p is unchanged. */
int vsa2_plan_command(vsa2_plan *p, uint64_t k, vsa2_real q, vsa2_real dq, vsa2_real sigma);

/* The references at step k (non-decreasing from call to call): qd = q_d and its first four time
 * derivatives, sd = sigma_d and its first two. Plans the watchdog stop (or the stop of a streamed
 * extrapolation at the edge of q_range) when its step has come. VSA2_E_RANGE (outputs zeroed) for
 * a null or uninitialised plan. */
int vsa2_plan_eval(vsa2_plan *p, uint64_t k, vsa2_real qd[5], vsa2_real sd[3]);
/* vsa2gen:api-end */

#ifdef __cplusplus
}
#endif

#endif /* VSA2_PLAN_H */
