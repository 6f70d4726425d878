/*
 * vsa2 firmware runtime: one call per control period runs the whole controller of the
 * VSA-II arm (reference clock, momentum observer, collision detection, free-motion /
 * reaction switching, smooth stiffness drop, deflection guard, torque saturation, faults).
 *
 * Hand-written, C99, only <math.h>, vsa2.h and the generated vsa2_runtime_config.h, no
 * allocation, no static mutable state. Everything stateful lives in the caller-allocated
 * vsa2_runtime, configured once by vsa2_runtime_init() (vsa2_runtime_config_default() gives the
 * documented configuration). Full documentation: docs/runtime.md.
 *
 * Timing: step k (k = 0, 1, ...) runs at t_k = k dt with the state measured at t_k and
 * returns the torques to hold over [t_k, t_k + dt). Step 0 anchors the observer at its
 * measurement (r = 0 there); x0 of vsa2_runtime_init is validated and used as the last
 * valid state until step 0 runs. The clock is the 64-bit step count k (exact for 5.8 million
 * years at 100 kHz); events are kept as step indices and elapsed times computed as
 * (k - k_event) dt, exact in both precisions at any uptime. Only the free-motion reference
 * (18) and the telemetry's t, t_detect see the absolute time k dt in the working precision
 * (in float it stops resolving single steps beyond 2^24 steps: use the step counts).
 *
 * Return codes of vsa2_step:
 *   VSA2_OK            torques written (possibly guarded or saturated: see the fault bits).
 *   VSA2_E_NONFINITE   measurement NaN/inf (fault bit NONFINITE),
 *   VSA2_E_RANGE       |theta_i - q| >= phi_max, or a kernel overflowed (fault bit RANGE),
 *   VSA2_E_SINGULAR    decoupling matrix singular, or theta1 <= theta2: the singular line
 *                      reached or crossed (fault bit SINGULAR).
 *   These three are fatal: mode FAULT until vsa2_runtime_init, and tau_out is the safe output.
 *   In mode FAULT every later call returns the code that latched it.
 *   VSA2_E_RANGE is also returned, with tau_out zeroed and rt untouched, for a null pointer
 *   or a runtime that vsa2_runtime_init did not accept.
 * When several errors apply, VSA2_E_NONFINITE wins over VSA2_E_RANGE, which wins over
 * VSA2_E_SINGULAR; a finite input is never reported as VSA2_E_NONFINITE (an overflow of finite
 * inputs is VSA2_E_RANGE). Misuse (null pointer, runtime not initialised) is reported first.
 * Safe output (docs/runtime.md): damping injection tau_i = -safe_damping dtheta_i, saturated
 * to tau_max, until both measured motor rates are below safe_rate (or for at most twice the
 * time full torque needs to stop the motors from the rates at the fault), then zero torque;
 * zero torque at once when the rates are unknown (a non-finite measurement) or safe_damping
 * is 0, and for good as soon as the measured rates, integrated since the fault, disagree with
 * the measured motor positions by more than safe_tol (a failing rate sensor: it can move a
 * motor at most 2 safe_tol and leave it at most 2 safe_damping safe_tol / B faster than truthful
 * rates would). With tau = 0 the arm is passive (its energy can only decrease through D, Dq).
 * Overlap: x_meas and tau_out may be the same or overlapping arrays (inputs are read before
 * any output is written); cfg and x0 of vsa2_runtime_init may point into *rt itself.
 */
#ifndef VSA2_RUNTIME_H
#define VSA2_RUNTIME_H

#include <stdint.h>

#include "vsa2.h"
#include "vsa2_plan.h"           /* vsa2_plan: the online reference generator of VSA2_REF_COMMAND */
#include "vsa2_runtime_config.h" /* vsa2_runtime_config, VSA2_CFG_*, VSA2_LAW_*, VSA2_REF_* (generated) */

#ifdef __cplusplus
extern "C" {
#endif

/* Link names carry the precision, as in vsa2.h (vsa2_step is vsa2_f32_step or vsa2_f64_step).
 * One line per function of the api block below (tests/test_link_names.py checks it). */
#define vsa2_runtime_config_default VSA2_LINK_NAME(runtime_config_default)
#define vsa2_runtime_config_check   VSA2_LINK_NAME(runtime_config_check)
#define vsa2_runtime_init           VSA2_LINK_NAME(runtime_init)
#define vsa2_step                   VSA2_LINK_NAME(step)
#define vsa2_step_applied           VSA2_LINK_NAME(step_applied)
#define vsa2_runtime_telemetry      VSA2_LINK_NAME(runtime_telemetry)
#define vsa2_runtime_command        VSA2_LINK_NAME(runtime_command)
#define vsa2_runtime_spring_reset   VSA2_LINK_NAME(runtime_spring_reset)

/* vsa2gen:api-begin (this block is also the cffi declaration; keep it free of macros) */
/* The configuration vsa2_runtime_config, its VSA2_CFG_* field ids and VSA2_LAW_* values are in
 * vsa2_runtime_config.h, generated from the spec table vsa2gen/runtime_spec.py. */
enum { VSA2_MODE_TRACK = 0, VSA2_MODE_REACT = 1, VSA2_MODE_FAULT = 2 };

/* Fault bits, latched until vsa2_runtime_init. NONFINITE, RANGE, SINGULAR are fatal (mode FAULT);
 * SATURATED (a torque was clipped to tau_max), GUARD (the deflection guard changed a torque) and
 * LIMITED (the robust law's deflection band limited the joint torque) are not. STALE (commanded
 * motion: no command for t_watchdog, the reference came to rest) is not fatal either and, unlike
 * the others, is cleared by the next accepted vsa2_runtime_command. */
enum { VSA2_FAULT_NONFINITE = 1, VSA2_FAULT_RANGE = 2, VSA2_FAULT_SINGULAR = 4, VSA2_FAULT_SATURATED = 8,
       VSA2_FAULT_GUARD = 16, VSA2_FAULT_LIMITED = 32, VSA2_FAULT_STALE = 64 };

/* Return code of vsa2_runtime_command for a runtime that takes no commands now: the configuration's
 * reference is VSA2_REF_PROFILE, or the mode is VSA2_MODE_REACT or VSA2_MODE_FAULT (re-init from
 * the measured state is the way back to commanded motion, docs/runtime.md "Commands"). */
enum { VSA2_E_MODE = -4 };

/* A target state for commanded motion: link position [rad], link velocity at arrival [rad/s] (0 for a
 * goal at rest; the path's velocity for a streamed setpoint, followed as q + dq (t - t_command) once
 * reached), device stiffness [torque/rad]. */
typedef struct {
    vsa2_real q, dq, sigma;
} vsa2_command;

/* Runtime state. Caller-allocated; fields are readable (telemetry), never to be written, except
 * `steps` by tests only: writing it after step 0 emulates a long uptime. */
typedef struct {
    vsa2_runtime_config cfg;  /* validated copy of the configuration */
    vsa2_observer obs;        /* momentum observer (15) */
    vsa2_real lp_alpha;       /* pole of the discrete residual low-pass, 0 when off */
    vsa2_guard guard;         /* deflection guard constants (vsa2_runtime_config.h) */
    vsa2_real r_filtered;     /* low-passed residual [torque] */
    vsa2_real sigma_start;    /* stiffness reference at detection (start of the drop) */
    vsa2_real tau_J;          /* joint torque 2(T(phi1) + T(phi2)) at the last measurement [torque] */
    vsa2_real tau[2];         /* torques written by the last step (held over its period) */
    vsa2_real tau_law[2];     /* torques of the control law before guard and saturation */
    vsa2_real qd[5], sd[3];   /* references used by the last step */
    vsa2_real phi_star[2];    /* robust law: phi* of the last step (the next step's Newton start) */
    vsa2_real q_detect;       /* link position at detection [rad] (start of the robust retract) */
    vsa2_real retract_dir;    /* sign of r at detection: the robust retract moves q by retract_dir * retract */
    vsa2_real start_off[3];   /* robust law: link position, joint torque and stiffness mismatch at step 0
                                 (bumpless start) */
    vsa2_real tau_link;       /* robust law: the link integrator's joint-torque offset [torque] */
    vsa2_real kf[2];          /* robust law: estimated spring factors of sides 1, 2 (1 = the model's) */
    vsa2_real kf_state[6];    /* robust law, spring estimate: filtered motor-side spring torques (2),
                                 filtered model spring torques (2), the last step's motor rates (2) */
    vsa2_real tsp[2];         /* robust law: 2 T(phi_i) of the model's springs at the last measurement */
    vsa2_real kf_a, kf_g;     /* robust law, spring estimate: filter pole exp(-dt/t_spring), gain dt/t_spring */
    vsa2_real law_qd[5], law_sd[3], law_tj[3]; /* robust law: the reference with the start offsets and the
                                 joint-torque offset of the last step (in the struct: off the stack's deepest path) */
    vsa2_real law_aux[6];     /* the law's aux outputs of the last step (VSA2_NAUX_LAW: p_sum, h, tau_J1, tau_J2,
                                 ddq, d3q; the guard's and the observer's inputs, off the stack) */
    vsa2_real kf_c[6];        /* robust law, spring estimate's constants (init): (1 - kf_a) / 2, 1 - kf_a,
                                 B / dt, D / 2, the regularisations 4e-4 k1^2, 4e-4 k2^2 */
    uint64_t steps;           /* steps run since init: the clock, t = steps dt (saturates) */
    uint64_t k_detect;        /* step index of the detection (valid when detected) */
    uint32_t safe_left;       /* steps of damping injection left in mode FAULT (0: zero torque) */
    vsa2_real safe_gap[2];    /* mode FAULT: measured motor position minus the one the measured rates
                                 give (trapezoid), accumulated from the step after the fault [rad] */
    vsa2_real safe_theta[2];  /* mode FAULT: the motor positions of the previous step */
    vsa2_real safe_prev[2];   /* mode FAULT: the motor rates of the previous step */
    vsa2_real safe_tol;       /* largest |safe_gap_i| the damping accepts [rad]: (phi_max - phi_guard) / 4,
                                 computed by init */
    int safe_jumps;           /* mode FAULT: position jumps the check may still pass over; -1 until the
                                 step after the fault anchored it */
    int mode;                 /* VSA2_MODE_* */
    unsigned int faults;      /* VSA2_FAULT_* bits, latched */
    int detected;             /* 1 once |r_filtered| > r_coll (latched) */
    int fault_rc;             /* return code of the fatal fault, VSA2_OK before */
    unsigned int ready;       /* set by a successful vsa2_runtime_init */
    /* Last: the fields above stay within the 1020 B immediate offset of the targets' FPU loads and
     * stores (vldr/vstr), so the step reaches each with one instruction (in float). */
    vsa2_plan plan;           /* VSA2_REF_COMMAND: the reference generator (vsa2_plan.h) */
} vsa2_runtime;

typedef struct {
    vsa2_real t;              /* time of the last step, steps_last dt in the working precision [s] */
    vsa2_real r, r_filtered;
    vsa2_real t_detect;       /* k_detect dt in the working precision [s], 0 before detection */
    vsa2_real sigma_ref;
    vsa2_real qd[5], sd[3];   /* references of the last step (paper law: qd frozen after the switch to reaction; robust law: the retract path) */
    vsa2_real tau_J;          /* joint torque 2(T(phi1) + T(phi2)) at the last measurement [torque] */
    vsa2_real tau[2];         /* torques written by the last step */
    vsa2_real tau_law[2];     /* control law's torques before guard and saturation */
    vsa2_real tau_link;       /* robust law: the link integrator's joint-torque offset [torque] */
    vsa2_real kf[2];          /* robust law: estimated spring factors of sides 1, 2 (1 = the model's spring) */
    int mode;
    unsigned int faults;
    int detected;
    int fault_rc;
    uint64_t steps;           /* steps run since init (exact clock) */
    uint64_t k_detect;        /* step index of the detection, 0 before */
} vsa2_telemetry;

/* Fills every field of *cfg with its default (vsa2gen/runtime_spec.py: those of Python's
 * RuntimeConfig(dt=dt), the paper's preset, gains and collision reaction, law VSA2_LAW_PAPER) and
 * dt with the argument [s]. VSA2_OK, or the code of vsa2_runtime_config_check (and *cfg zeroed)
 * when the defaults do not hold at this dt: VSA2_E_NONFINITE for a NaN/inf dt, VSA2_E_RANGE for
 * dt <= 0 or one the defaults cannot take (guard_omega dt > 0.5: dt > 2.5 ms); VSA2_E_RANGE for
 * a null cfg. */
int vsa2_runtime_config_default(vsa2_runtime_config *cfg, vsa2_real dt);

/* VSA2_OK or the error code of the first invalid field; *field (may be NULL) gets its VSA2_CFG_* id.
 * VSA2_E_NONFINITE for a NaN/inf field, VSA2_E_RANGE for a value out of its documented range. */
int vsa2_runtime_config_check(const vsa2_runtime_config *cfg, int *field);

/* Validates cfg and x0 (finite, |theta_i - q| < phi_max, theta1 > theta2: else VSA2_E_SINGULAR) and
 * resets everything (faults, clock, detection). On error returns the code and leaves rt zeroed (not ready). */
int vsa2_runtime_init(vsa2_runtime *rt, const vsa2_runtime_config *cfg, const vsa2_real x0[6]);

/* Called once per control period with the state measured at the start of the period;
 * writes the torques to hold over it. See the return codes above. */
int vsa2_step(vsa2_runtime *rt, const vsa2_real x_meas[6], vsa2_real tau_out[2]);

/* The torques really applied over the last period (a drive that clips in its current loop):
 * the observer of the next vsa2_step uses them instead of the ones vsa2_step wrote. Call between
 * two vsa2_step calls. VSA2_E_NONFINITE (rt unchanged) for a non-finite torque; VSA2_E_RANGE for
 * a null or uninitialised runtime or a null tau_applied. */
int vsa2_step_applied(vsa2_runtime *rt, const vsa2_real tau_applied[2]);

/* Copies the telemetry of the last step; VSA2_E_RANGE (and *out zeroed) for a null or
 * uninitialised runtime. */
int vsa2_runtime_telemetry(const vsa2_runtime *rt, vsa2_telemetry *out);

/* Commanded motion (cfg.reference = VSA2_REF_COMMAND): a new target for the reference, callable
 * between any two vsa2_step calls, at any rate, also while moving; the next step re-plans from the
 * reference's own state (q_d .. d3q_d, sigma_d, dsigma_d continuous; d4q_d, ddsigma_d bounded), within
 * v_max .. s_max, sigma_rate_max, sigma_acc_max. Codes, in this order: VSA2_E_RANGE for a null rt or
 * cmd or an uninitialised runtime; VSA2_E_MODE for a profile reference or mode REACT or FAULT;
 * VSA2_E_NONFINITE for a NaN/inf value; VSA2_E_RANGE for q outside q_range, |dq| > v_max, or sigma
 * outside the stiffness the law can give (sigma_react's interval: 4 sigma(0) .. 4 sigma(phi_guard),
 * the robust law 4 sigma(phi_lo) .. 4 sigma(phi_hi)). A refused command changes nothing. An accepted
 * one clears VSA2_FAULT_STALE. */
int vsa2_runtime_command(vsa2_runtime *rt, const vsa2_command *cmd);
/* Robust law: restarts the spring estimate at the model's springs (kf = {1, 1}), bumplessly (the
 * link integrator takes over the joint torque the estimate carried). VSA2_E_RANGE for a null or
 * uninitialised runtime. */
int vsa2_runtime_spring_reset(vsa2_runtime *rt);
/* vsa2gen:api-end */

#ifdef __cplusplus
}
#endif

#endif /* VSA2_RUNTIME_H */
