/*
 * vsa2 firmware runtime (hand-written): supervisor around the generated kernels.
 * See vsa2_runtime.h for the API and docs/runtime.md for the design (safe output, guard).
 *
 * One translation unit of parts, by concern (docs/architecture.md), each included once below:
 *   rt_config.c      the configuration: copy, zero, range rules, check, default
 *   rt_paths.c       the reference paths: the free-motion reference, smoothstep, stiffness drop
 *   rt_safety.c      the state check, the deflection guard, saturation, fault bits, safe output
 *   rt_detect.c      collision detection and the switch to reaction
 *   rt_law_paper.c   the paper's law (13)/(17)        rt_law_robust.c   the robust law
 *   this file        the laws' dispatch, init, vsa2_step and the rest of the public API.
 * One unit, not separate objects: the helpers (the guard, the paths, the laws' steps) inline into
 * vsa2_step, which the firmware build (-O2, no link-time optimisation) measures per step.
 *
 * Every copy and zeroing is written field by field on purpose: a struct assignment or a zeroing
 * loop may become a call to memcpy/memset, which the firmware library must not reference (its only
 * undefined symbols are the libm functions of its precision).
 */
#include <math.h>

#define VSA2_INTERNAL /* the shared helpers of vsa2.h: vsa2_all_finite, vsa2_zero, vsa2_put */
#include "vsa2_runtime.h"

/* The reference generator of VSA2_REF_COMMAND, as a part of this translation unit: its per-step
 * evaluation (pl_step) inlines into vsa2_step. */
#include "vsa2_plan.c"

#ifdef VSA2_SINGLE_PRECISION
#define RT_FABS fabsf
#define RT_EXP expf
#define RT_SIN sinf
#else
#define RT_FABS fabs
#define RT_EXP exp
#define RT_SIN sin
#endif
/* Keeps a helper's frame off its caller's (the deepest stack path runs through the caller). */
#if defined(__GNUC__)
#define RT_NOINLINE __attribute__((noinline))
#else
#define RT_NOINLINE
#endif

/* The laws built in, one entry each: X(its VSA2_LAW_* value, name), the part rt_law_<name>.c
 * defining rt_<name>_init (at vsa2_runtime_init, on the validated configuration: the law's
 * constants, guard.inner among them) and rt_<name>_step (vsa2_step's control: observer,
 * detection and the law of the mode, with the guard's inputs in aux). A law is one part, one entry
 * here and its value in vsa2gen/runtime_spec.py. -DVSA2_RUNTIME_NO_PAPER_LAW or
 * -DVSA2_RUNTIME_NO_ROBUST_LAW leaves one out (docs/integration.md): its part is not compiled and
 * its configuration is rejected. */
#if defined(VSA2_RUNTIME_NO_ROBUST_LAW) && defined(VSA2_RUNTIME_NO_PAPER_LAW)
#error "vsa2_runtime: VSA2_RUNTIME_NO_ROBUST_LAW and VSA2_RUNTIME_NO_PAPER_LAW leave no law"
#endif
#ifdef VSA2_RUNTIME_NO_PAPER_LAW
#define RT_LAW_PAPER(X)
#else
#define RT_LAW_PAPER(X) X(VSA2_LAW_PAPER, paper)
#endif
#ifdef VSA2_RUNTIME_NO_ROBUST_LAW
#define RT_LAW_ROBUST(X)
#else
#define RT_LAW_ROBUST(X) X(VSA2_LAW_ROBUST, robust)
#endif
#define RT_LAWS(X) RT_LAW_PAPER(X) RT_LAW_ROBUST(X)

#define RT_READY 0x56534152u /* "VSAR": marks a runtime accepted by vsa2_runtime_init */

/* k as a real without a 64-bit conversion routine (the library calls nothing but libm): the
 * generator's pl_steps_real, two 32-bit halves, each converted by one instruction on an FPU. */
#define rt_steps_real pl_steps_real

#define VSA2_RUNTIME_PART /* the parts refuse to compile on their own */
#include "rt_config.c"
#include "rt_paths.c"
#include "rt_safety.c"
#include "rt_detect.c"
#ifndef VSA2_RUNTIME_NO_PAPER_LAW
#include "rt_law_paper.c"
#endif
#ifndef VSA2_RUNTIME_NO_ROBUST_LAW
#include "rt_law_robust.c"
#endif

/* The configured law's step k: the laws' one dispatch (RT_LAWS). */
static int rt_control(vsa2_runtime *rt, const vsa2_real x[6], uint64_t k, vsa2_real tau[2], vsa2_real aux[VSA2_NAUX_LAW])
{
    /* Absolute time, for the free-motion reference (18) only (settled long before it stops
     * resolving steps in float); elapsed times since events come from step indices. */
    const vsa2_real t = rt_steps_real(k) * rt->cfg.dt;
    switch (rt->cfg.law) {
#define RT_LAW_STEP(id, name) \
    case id:                  \
        return rt_##name##_step(rt, x, k, t, tau, aux);
        RT_LAWS(RT_LAW_STEP)
#undef RT_LAW_STEP
    default:
        return VSA2_E_RANGE; /* not reached: the check admits the laws built in only */
    }
}

/* The configured law's constants, at init (RT_LAWS). */
static void rt_law_init(vsa2_runtime *rt)
{
    switch (rt->cfg.law) {
#define RT_LAW_INIT(id, name) \
    case id:                  \
        rt_##name##_init(rt); \
        break;
        RT_LAWS(RT_LAW_INIT)
#undef RT_LAW_INIT
    default:
        break; /* not reached: the check admits the laws built in only */
    }
}

/* Volatile stores: compilers would merge this zeroing into a memset call, and the library
 * references nothing but libm. Runs at init only. */
static void rt_zero(vsa2_runtime *rt_)
{
    volatile vsa2_runtime *rt = rt_;
    volatile vsa2_observer *o = &rt->obs;
    int i;
    rt_zero_config(&rt->cfg);
#define RT_ZERO_OBS_PARAM(f) o->p.f = VSA2_R(0.0);
    VSA2_PARAMS_FIELDS(RT_ZERO_OBS_PARAM)
#undef RT_ZERO_OBS_PARAM
    o->kI = o->dt = o->alpha = o->gain = o->p_prev = o->h_prev = o->r = VSA2_R(0.0);
    o->ready = 0u;
    rt->lp_alpha = VSA2_R(0.0);
#define RT_ZERO_GUARD(f) rt->guard.f = VSA2_R(0.0);
    VSA2_GUARD_FIELDS(RT_ZERO_GUARD)
#undef RT_ZERO_GUARD
    rt->r_filtered = rt->sigma_start = rt->tau_J = VSA2_R(0.0);
    rt->tau[0] = rt->tau[1] = rt->tau_law[0] = rt->tau_law[1] = VSA2_R(0.0);
    rt->qd[0] = rt->qd[1] = rt->qd[2] = rt->qd[3] = rt->qd[4] = VSA2_R(0.0);
    rt->sd[0] = rt->sd[1] = rt->sd[2] = VSA2_R(0.0);
    rt->phi_star[0] = rt->phi_star[1] = rt->q_detect = rt->retract_dir = VSA2_R(0.0);
    rt->start_off[0] = rt->start_off[1] = rt->start_off[2] = VSA2_R(0.0);
    rt->tau_link = rt->kf[0] = rt->kf[1] = rt->tsp[0] = rt->tsp[1] = rt->kf_a = rt->kf_g = VSA2_R(0.0);
    for (i = 0; i < 6; ++i) {
        rt->kf_state[i] = rt->kf_c[i] = VSA2_R(0.0);
    }
    for (i = 0; i < 5; ++i) {
        rt->law_qd[i] = VSA2_R(0.0);
    }
    rt->law_sd[0] = rt->law_sd[1] = rt->law_sd[2] = rt->law_tj[0] = rt->law_tj[1] = rt->law_tj[2] = VSA2_R(0.0);
    for (i = 0; i < VSA2_NAUX_LAW; ++i) {
        rt->law_aux[i] = VSA2_R(0.0);
    }
    rt->steps = rt->k_detect = 0u;
    rt->safe_left = 0u;
    rt->safe_gap[0] = rt->safe_gap[1] = rt->safe_theta[0] = rt->safe_theta[1] = VSA2_R(0.0);
    rt->safe_prev[0] = rt->safe_prev[1] = rt->safe_tol = VSA2_R(0.0);
    rt->safe_jumps = 0;
    rt->mode = VSA2_MODE_TRACK;
    rt->faults = 0u;
    rt->detected = 0;
    rt->fault_rc = VSA2_OK;
    rt->ready = 0u;
    pl_zero(&rt_->plan);
}

int vsa2_runtime_init(vsa2_runtime *rt, const vsa2_runtime_config *cfg, const vsa2_real x0[6])
{
    /* Local copies first: cfg and x0 may point into *rt (re-init from its own fields), which
     * is zeroed below. Init only, so the stack copy of the config costs nothing per step. */
    vsa2_runtime_config c;
    vsa2_real x[VSA2_NX];
    rt_derived d;
    int field, rc, i;
    if (!rt) {
        return VSA2_E_RANGE;
    }
    if (!cfg || !x0) {
        rt_zero(rt);
        return VSA2_E_RANGE;
    }
    rt_copy_config(&c, cfg);
    for (i = 0; i < VSA2_NX; ++i) {
        x[i] = x0[i];
    }
    rt_zero(rt);
    rc = rt_check(&c, &field, &d);
    if (rc != VSA2_E_NONFINITE && !vsa2_all_finite(x, VSA2_NX)) {
        rc = VSA2_E_NONFINITE; /* a non-finite x0 wins over a range error of the config */
    }
    if (rc == VSA2_OK) {
        rc = rt_check_state(x, d.phi_max);
    }
    if (rc == VSA2_OK) {
        rc = vsa2_observer_init(&rt->obs, &c.params, c.kI, c.dt, x);
    }
    if (rc != VSA2_OK) {
        rt_zero(rt);
        return rc;
    }
    if (c.reference == VSA2_REF_COMMAND) {
        rc = rt_plan_init(&rt->plan, &c, &d, x);
        if (rc != VSA2_OK) {
            rt_zero(rt);
            return rc;
        }
    }
    rt_copy_config(&rt->cfg, &c);
    rt->lp_alpha = d.lp_alpha;
    vsa2_guard_constants(&rt->cfg.params, rt->cfg.guard_omega, rt->cfg.phi_guard, &rt->guard);
    /* The safe output's check of the rates against the positions (rt_safe_output): a quarter of
     * the margin the guard leaves below phi_max, so that a rate sensor that lies cannot move a
     * motor through that margin before the damping stops. */
    rt->safe_tol = VSA2_R(0.25) * (d.phi_max - c.phi_guard);
    rt->phi_star[0] = x[0] - x[2];
    rt->phi_star[1] = x[1] - x[2];
    rt->kf[0] = rt->kf[1] = VSA2_R(1.0);
    rt_law_init(rt);
    rt->ready = RT_READY;
    return VSA2_OK;
}

int vsa2_step(vsa2_runtime *rt, const vsa2_real x_meas[6], vsa2_real tau_out[2])
{
    /* Written by rt_control and read only when it succeeded; no initialiser, which compilers
     * turn into a memset call (the library references nothing but libm). tau_out is written
     * last, after every read of x_meas: the two may overlap. */
    vsa2_real tau[VSA2_NTAU], *aux;
    uint64_t k;
    int rc, i;
    if (!rt || !tau_out || !x_meas || rt->ready != RT_READY) {
        if (tau_out) {
            tau_out[0] = tau_out[1] = VSA2_R(0.0);
        }
        return VSA2_E_RANGE;
    }
    aux = rt->law_aux; /* in the struct: this frame lies under the law's on the deepest stack path */
    k = rt->steps;
    if (k != UINT64_MAX) { /* saturates instead of wrapping to 0, which would restart step 0 */
        rt->steps = k + 1u;
    }
    if (rt->mode == VSA2_MODE_FAULT) {
        rt_safe_output(rt, x_meas, tau, 1);
        rt->tau[0] = tau_out[0] = tau[0];
        rt->tau[1] = tau_out[1] = tau[1];
        return rt->fault_rc;
    }

    /* The laws validate the measurement themselves (finite: VSA2_E_NONFINITE; deflections
     * inside the domain: VSA2_E_RANGE), so of rt_check_state only the side of the singular
     * line is left to test, once the law has accepted x. */
    rc = rt_control(rt, x_meas, k, tau, aux);
    if (rc == VSA2_OK && !(x_meas[0] > x_meas[1])) {
        rc = VSA2_E_SINGULAR;
    }
    if (rc == VSA2_OK) {
        /* The law's torques stay in rt->tau_law; the guard works in place (no second array in
         * this frame, which sits under the law's on the deepest stack path). */
        rt->tau_law[0] = tau[0];
        rt->tau_law[1] = tau[1];
        rt->tau_J = VSA2_R(2.0) * (aux[2] + aux[3]);
        rt_guard(rt, x_meas, aux, tau);
        if (!vsa2_all_finite(tau, VSA2_NTAU)) {
            rc = VSA2_E_RANGE;
        }
        /* GUARD: the guard changed the torque that saturation alone would have applied.
         * SATURATED: the (finite) torque was clipped. The common case, a torque the guard left
         * alone and within tau_max, takes two compares. */
        for (i = 0; rc == VSA2_OK && i < VSA2_NTAU; ++i) {
            vsa2_real sat = tau[i];
            if (!(RT_FABS(sat) <= rt->cfg.tau_max)) {
                sat = rt_saturate(sat, rt->cfg.tau_max);
                rt->faults |= VSA2_FAULT_SATURATED;
            }
            if (tau[i] != rt->tau_law[i] && sat != rt_saturate(rt->tau_law[i], rt->cfg.tau_max)) {
                rt->faults |= VSA2_FAULT_GUARD;
            }
            tau[i] = sat;
        }
    }
    if (rc != VSA2_OK) {
        /* The precedence from the measurement, the step's only input that can be non-finite (the
         * configuration was validated finite): a non-finite one wins over whatever failed first
         * (the robust start's springs at step 0 see only the positions); with a finite one, a
         * non-finite value the kernels saw is an overflow of finite inputs (a reference, the
         * robust start offsets, the retract or the drop over a tiny duration): VSA2_E_RANGE. */
        if (!vsa2_all_finite(x_meas, VSA2_NX)) {
            rc = VSA2_E_NONFINITE;
        } else if (rc == VSA2_E_NONFINITE) {
            rc = VSA2_E_RANGE;
        }
        /* Only the retract path and the stiffness drop can overflow (their derivatives divide by
         * powers of a duration that may be tiny): the telemetry shows where such a path starts, at
         * rest, instead. Here, on the error path, so that no step pays for the test. */
        if (!vsa2_all_finite(rt->qd, VSA2_NQD)) {
            rt->qd[0] = rt->q_detect;
            rt->qd[1] = rt->qd[2] = rt->qd[3] = rt->qd[4] = VSA2_R(0.0);
        }
        if (!vsa2_all_finite(rt->sd, VSA2_NSD)) {
            rt->sd[0] = rt->sigma_start;
            rt->sd[1] = rt->sd[2] = VSA2_R(0.0);
        }
        rt->mode = VSA2_MODE_FAULT;
        rt->faults |= rt_fault_bit(rc);
        rt->fault_rc = rc;
        rt_safe_begin(rt, x_meas);
        rt_safe_output(rt, x_meas, tau, 0);
    }
    rt->tau[0] = tau_out[0] = tau[0];
    rt->tau[1] = tau_out[1] = tau[1];
    return rc;
}

int vsa2_step_applied(vsa2_runtime *rt, const vsa2_real tau_applied[2])
{
    if (!rt || !tau_applied || rt->ready != RT_READY) {
        return VSA2_E_RANGE;
    }
    if (!vsa2_all_finite(tau_applied, VSA2_NTAU)) {
        return VSA2_E_NONFINITE;
    }
    rt->tau[0] = tau_applied[0];
    rt->tau[1] = tau_applied[1];
    return VSA2_OK;
}

int vsa2_runtime_telemetry(const vsa2_runtime *rt, vsa2_telemetry *out)
{
    int ok = rt && rt->ready == RT_READY;
    int i;
    if (!out) {
        return VSA2_E_RANGE;
    }
    /* Time of the last step and its residual (the observer's: r of the laws is its output). */
    out->t = ok && rt->steps > 0u ? rt_steps_real(rt->steps - 1u) * rt->cfg.dt : VSA2_R(0.0);
    out->r = ok ? rt->obs.r : VSA2_R(0.0);
    out->r_filtered = ok ? rt->r_filtered : VSA2_R(0.0);
    out->t_detect = ok && rt->detected ? rt_steps_real(rt->k_detect) * rt->cfg.dt : VSA2_R(0.0);
    out->sigma_ref = ok ? rt->sd[0] : VSA2_R(0.0);
    for (i = 0; i < VSA2_NQD; ++i) {
        out->qd[i] = ok ? rt->qd[i] : VSA2_R(0.0);
    }
    for (i = 0; i < VSA2_NSD; ++i) {
        out->sd[i] = ok ? rt->sd[i] : VSA2_R(0.0);
    }
    out->tau_J = ok ? rt->tau_J : VSA2_R(0.0);
    for (i = 0; i < VSA2_NTAU; ++i) {
        out->tau[i] = ok ? rt->tau[i] : VSA2_R(0.0);
        out->tau_law[i] = ok ? rt->tau_law[i] : VSA2_R(0.0);
    }
    out->tau_link = ok ? rt->tau_link : VSA2_R(0.0);
    out->kf[0] = ok ? rt->kf[0] : VSA2_R(0.0);
    out->kf[1] = ok ? rt->kf[1] : VSA2_R(0.0);
    out->mode = ok ? rt->mode : VSA2_MODE_TRACK;
    out->faults = ok ? rt->faults : 0u;
    out->detected = ok ? rt->detected : 0;
    out->fault_rc = ok ? rt->fault_rc : VSA2_OK;
    out->steps = ok ? rt->steps : 0u;
    out->k_detect = ok && rt->detected ? rt->k_detect : 0u;
    return ok ? VSA2_OK : VSA2_E_RANGE;
}

int vsa2_runtime_command(vsa2_runtime *rt, const vsa2_command *cmd)
{
    int rc;
    if (!rt || !cmd || rt->ready != RT_READY) {
        return VSA2_E_RANGE;
    }
    if (rt->cfg.reference != VSA2_REF_COMMAND || rt->mode != VSA2_MODE_TRACK) {
        return VSA2_E_MODE;
    }
    /* Planned now, from the reference's state at the next step (rt->steps), which starts it. */
    rc = vsa2_plan_command(&rt->plan, rt->steps, cmd->q, cmd->dq, cmd->sigma);
    if (rc == VSA2_OK) {
        rt->faults &= ~(unsigned int)VSA2_FAULT_STALE;
    }
    return rc;
}

int vsa2_runtime_spring_reset(vsa2_runtime *rt)
{
    int i;
    if (!rt || rt->ready != RT_READY) {
        return VSA2_E_RANGE;
    }
    /* Bumpless, as every update of the estimate: the model's joint torque at the last deflections
     * changes by (1 - kf_i) 2 T(phi_i), which the link integrator's offset takes. */
    rt->tau_link += (VSA2_R(1.0) - rt->kf[0]) * rt->tsp[0] + (VSA2_R(1.0) - rt->kf[1]) * rt->tsp[1];
    rt->kf[0] = rt->kf[1] = VSA2_R(1.0);
    for (i = 0; i < 4; ++i) {
        rt->kf_state[i] = VSA2_R(0.0);
    }
    return VSA2_OK;
}
