/*
 * vsa2 firmware runtime, part: the robust law (docs/robust.md): bumpless start, spring estimate, link
 * integrator, retract.
 * A part of vsa2_runtime.c, which includes it (one translation unit, so that the helpers inline into
 * vsa2_step): compile vsa2_runtime.c, not this file.
 */
#ifndef VSA2_RUNTIME_PART
#error "rt_law_robust.c is a part of vsa2_runtime.c (which includes it): compile vsa2_runtime.c only"
#endif

/* Index of the spring estimate's constants in rt->kf_c (rt_robust_init). */
enum { RT_KF_HB, RT_KF_B, RT_KF_BDT, RT_KF_HD, RT_KF_EPS };

/* Bumpless start of the robust law: at step 0 the measured link position and the model's joint
 * torque and stiffness at the measured deflections generally differ from the reference's (an arm
 * not on the reference, model errors): the differences are handed to the law as offsets that fade
 * out along the smoothstep over t_start, so the motors do not jump (a jump would also show in the
 * residual as (B_model - B) (ddtheta1 + ddtheta2), i.e. as a false collision).
 * The joint torque and stiffness offsets: dtau = the model's tau_J at the measured deflections minus
 * the reference's link torque, dsigma = its stiffness there minus sigma_d. With the link integrator,
 * the torque mismatch is its initial value instead of a fading offset: what it holds of a model
 * error stays, what the reference moves away fades through the link error (bumpless both ways). */
static void rt_start_offsets(vsa2_runtime *rt, vsa2_real dtau, vsa2_real dsigma)
{
    rt->start_off[1] = dtau;
    rt->start_off[2] = dsigma;
    rt->tau_link = VSA2_R(0.0);
    if (rt->cfg.ki_link > VSA2_R(0.0)) {
        rt->tau_link = rt->start_off[1];
        rt->start_off[1] = VSA2_R(0.0);
    }
}

/* Step 0 (rt->qd, rt->sd: this step's reference). With a fade (t_start > 0) the law itself takes
 * the model's (tau_J, sigma) at the measured deflections as this step's targets and hands back the
 * offsets that make them so (vsa2_rt_robust's start, no second evaluation of the springs), which
 * rt_robust keeps; without one, the static map here. */
static int rt_robust_start(vsa2_runtime *rt, const vsa2_real x[6])
{
    const vsa2_params *p = &rt->cfg.params;
    vsa2_real y[2]; /* (tau_J, sigma) of the model at the measured deflections */
    int rc = VSA2_OK;
    rt->start_off[0] = x[2] - rt->qd[0];
    rt->start_off[1] = rt->start_off[2] = rt->tau_link = VSA2_R(0.0);
    if (!(rt->cfg.t_start > VSA2_R(0.0))) {
        rc = vsa2_rt_static_map(p, x, y);
        if (rc == VSA2_OK) {
            rt_start_offsets(rt, y[0] - (p->M * rt->qd[2] + p->Dq * rt->qd[1] + p->mgd * RT_SIN(x[2])),
                             y[1] - rt->sd[0]);
        }
    }
    return rc;
}

/* The reference plus the start offsets fading along the smoothstep over t_start (t < t_start),
 * and the joint-torque offset's path tj: each offset times f = 1 - S(u), u = t / t_start < 1, and
 * its derivatives, one generated smoothstep for the three. Out of line: its frame stays off
 * rt_robust's, which lies under the robust kernel's on the deepest stack path. */
static RT_NOINLINE void rt_start_fade(const vsa2_runtime *rt, vsa2_real t, vsa2_real qd[VSA2_NQD],
                                      vsa2_real sd[VSA2_NSD], vsa2_real tj[VSA2_NTJ])
{
    const vsa2_real T = rt->cfg.t_start;
    const vsa2_real oq = rt->start_off[0], ot = rt->start_off[1], os = rt->start_off[2];
    vsa2_real f[5];
    vsa2_rt_smoothstep(VSA2_R(1.0), VSA2_R(-1.0), t / T, T, f);
    /* Written out (the loops were not unrolled). */
    qd[0] = VSA2_FMA(oq, f[0], rt->qd[0]);
    qd[1] = VSA2_FMA(oq, f[1], rt->qd[1]);
    qd[2] = VSA2_FMA(oq, f[2], rt->qd[2]);
    qd[3] = VSA2_FMA(oq, f[3], rt->qd[3]);
    qd[4] = VSA2_FMA(oq, f[4], rt->qd[4]);
    sd[0] = VSA2_FMA(os, f[0], rt->sd[0]);
    sd[1] = VSA2_FMA(os, f[1], rt->sd[1]);
    sd[2] = VSA2_FMA(os, f[2], rt->sd[2]);
    tj[0] = ot * f[0];
    tj[1] = ot * f[1];
    tj[2] = ot * f[2];
}

/* Online spring estimate, per side, from the motor side alone: over the last period
 * B (dtheta_i(k) - dtheta_i(k-1)) / dt = tau_i - D dtheta_i - 2 kf_i T(phi_i) (trapezoid for the
 * rate and spring terms, the held torque), whatever the link touches. The measured spring torque
 * and the model's 2 T(phi_i) pass the same first-order low-pass (pole kf_a: B's differenced rates
 * are noisy), and kf_i moves towards their ratio by a normalised gradient step (gain kf_g =
 * dt / t_spring), bounded to 1 +- spring_range. Each change of kf_i changes the model's joint
 * torque at these deflections by dkf_i 2 T(phi_i): the link integrator's offset takes it, so the
 * commanded deflections, and the joint torque, do not jump while the stiffness moves to the
 * real one. */
static inline vsa2_real rt_spring_side(vsa2_runtime *rt, int i, const vsa2_real x[6], const vsa2_real tsp[2])
{
    const vsa2_real *k = rt->kf_c; /* the constants of init */
    const vsa2_real a = rt->kf_a, range = rt->cfg.spring_range;
    vsa2_real *st = rt->kf_state;
    const vsa2_real w = x[3 + i], w0 = st[4 + i], kf0 = rt->kf[i];
    const vsa2_real meas = VSA2_FMA(-k[RT_KF_BDT], w - w0, VSA2_FMA(-k[RT_KF_HD], w + w0, rt->tau[i]));
    const vsa2_real yf = VSA2_FMA(a, st[i], k[RT_KF_B] * meas);
    const vsa2_real xf = VSA2_FMA(a, st[2 + i], k[RT_KF_HB] * (tsp[i] + rt->tsp[i]));
    vsa2_real kf = kf0 + rt->kf_g * xf * VSA2_FMA(-kf0, xf, yf) / VSA2_FMA(xf, xf, k[RT_KF_EPS + i]);
    if (!(RT_FABS(kf - VSA2_R(1.0)) <= range)) { /* one compare on the common path; NaN stays NaN */
        kf = kf > VSA2_R(1.0) ? VSA2_R(1.0) + range : (kf < VSA2_R(1.0) ? VSA2_R(1.0) - range : kf);
    }
    st[i] = yf;
    st[2 + i] = xf;
    rt->kf[i] = kf;
    return (kf - kf0) * tsp[i]; /* the change of the model's joint torque */
}

static void rt_spring_update(vsa2_runtime *rt, const vsa2_real x[6], const vsa2_real tsp[2])
{
    /* Side by side, each with its constant offsets (as a loop it was not unrolled). */
    const vsa2_real d0 = rt_spring_side(rt, 0, x, tsp);
    rt->tau_link += d0 + rt_spring_side(rt, 1, x, tsp);
}

/* The robust law at rt->qd, rt->sd (plus the fading start offsets and the link integrator's offset),
 * warm-started from the last commanded deflections, with the estimated springs. In free motion
 * (mode TRACK) it then updates the link integrator and the spring estimate; both are frozen in
 * the reaction, and in fault (no law runs). first: step 0 (the caller knows it from its step
 * index; a test of the 64-bit rt->steps here cost instructions on every step). */
static int rt_robust(vsa2_runtime *rt, const vsa2_real x[6], vsa2_real t, int first, vsa2_real tau[2], vsa2_real aux[5])
{
    const vsa2_runtime_config *c = &rt->cfg;
    vsa2_real tsp[2], *tj = rt->law_tj, *qd = rt->qd, *sd = rt->sd;
    int limited, rc, start = 0;
    /* Once faded (t >= t_start) the offsets are a + d = 0 exactly: the law takes the reference
     * itself, without the smoothstep. No initialiser on tj: GCC makes it a memset call on the M7
     * (52 instructions per step). */
    if (t < c->t_start) {
        /* Step 0 of a bumpless start (rt_robust_start): the targets are the model's own (tau_J, sigma). */
        start = first;
        rt_start_fade(rt, t, rt->law_qd, rt->law_sd, tj);
        qd = rt->law_qd;
        sd = rt->law_sd;
        tj[0] += rt->tau_link;
    } else {
        tj[0] = rt->tau_link;
        tj[1] = tj[2] = VSA2_R(0.0);
    }
    /* phi_star is the Newton start and takes the commanded deflections (the law reads its inputs
     * first; on a failure, zeroed, the runtime faults). */
    rc = vsa2_rt_robust(&c->params, c->km, c->phi_lim, rt->kf, c->tau_contact_max, x, qd, sd, tj, rt->phi_star, start,
                        tau, tsp, &limited);
    if (rc == VSA2_OK) {
        /* The guard's link acceleration (rt_guard): that of the path the law follows, start offset
         * included (aux[4], the model's ddq, is not used with this law). */
        aux[4] = qd[2];
        /* The guard and the telemetry's tau_J see the estimated springs (tsp / 2 is exact). The
         * momentum terms aux[0..1] only at step 0, where rt_robust_step anchors the observer at them:
         * after it the observer computes its own (vsa2_rt_observer_step). */
        if (first) {
            if (start) { /* the law's offsets (sd, tj: this step's faded copies, offsets 0 before) */
                rt_start_offsets(rt, tj[0], sd[0] - rt->sd[0]);
            }
            vsa2_rt_momentum(&c->params, x, aux);
        }
        aux[2] = VSA2_R(0.5) * tsp[0] * rt->kf[0];
        aux[3] = VSA2_R(0.5) * tsp[1] * rt->kf[1];
        if (limited) {
            rt->faults |= VSA2_FAULT_LIMITED;
        }
        if (rt->mode == VSA2_MODE_TRACK) {
            /* Anti-windup: no integration while the band or tau_contact_max limits the contact
             * torque, nor while the residual sees a contact (|r_filtered| > r_coll): the link error
             * there is the obstacle's, and an integrator that took it would push on release. Its
             * input sigma_d (q_d - q) is bounded by r_coll too: a link error that large is a contact
             * or its release, not a model error (unbounded, the integrator overshoots on release). */
            if (!limited && !(RT_FABS(rt->r_filtered) > c->r_coll)) {
                const vsa2_real u = sd[0] * (qd[0] - x[2]);
                const vsa2_real ub = RT_FABS(u) <= c->r_coll ? u : (u > VSA2_R(0.0) ? c->r_coll : -c->r_coll);
                rt->tau_link = VSA2_FMA(c->dt * c->ki_link, ub, rt->tau_link);
            }
            if (rt->kf_g > VSA2_R(0.0) && !first) {
                rt_spring_update(rt, x, tsp);
            }
        }
        rt->tsp[0] = tsp[0];
        rt->tsp[1] = tsp[1];
        rt->kf_state[4] = x[3];
        rt->kf_state[5] = x[4];
    }
    return rc;
}

/* Reaction's paths at step k: the stiffness drops to sigma_react, and the link retracts from where
 * it was at detection (by retract_dir * retract over t_retract); the law then tracks them. */
static void rt_robust_react_paths(vsa2_runtime *rt, uint64_t k)
{
    const vsa2_runtime_config *c = &rt->cfg;
    rt_drop(rt, k, rt->sd);
    /* The retract's time from step indices, exact at any uptime (as the drop's). */
    rt_smoothstep(rt->q_detect, rt->retract_dir * c->retract, rt_steps_real(k - rt->k_detect) * c->dt,
                  VSA2_R(0.0), c->t_retract, rt->qd);
}

/* At vsa2_runtime_init, on the validated configuration: the spring estimate's filter pole and gain
 * (t_spring > 0), and the guard's bound towards the singular line. Each deflection stays on its own
 * side of it, phi1 >= 0 >= phi2 (the barrier on h = phi1, resp. -phi2: that bound of the interval
 * moves to mid_i), where its Jacobian J is regular and its band lies. Without it, feedforward from
 * the band's edge (the Newton target's rates when the band limits, a stiffness out of the band's
 * reach) drove a motor across the link at full torque: SINGULAR, and the safe output's damping could
 * not stop the motor before the deflection passed phi_guard on the other side (make soak,
 * docs/runtime.md). */
static void rt_robust_init(vsa2_runtime *rt)
{
    const vsa2_runtime_config *c = &rt->cfg;
    if (c->t_spring > VSA2_R(0.0)) {
        rt->kf_a = RT_EXP(-c->dt / c->t_spring);
        rt->kf_g = c->dt / c->t_spring;
        rt->kf_c[RT_KF_B] = VSA2_R(1.0) - rt->kf_a;
        rt->kf_c[RT_KF_HB] = VSA2_R(0.5) * rt->kf_c[RT_KF_B];
        rt->kf_c[RT_KF_BDT] = c->params.B / c->dt;
        rt->kf_c[RT_KF_HD] = VSA2_R(0.5) * c->params.D;
        /* Regularisation: below about 2 % of the spring constant (in torque) the ratio is mostly noise. */
        rt->kf_c[RT_KF_EPS] = VSA2_R(4e-4) * c->params.k1 * c->params.k1;
        rt->kf_c[RT_KF_EPS + 1] = VSA2_R(4e-4) * c->params.k2 * c->params.k2;
    }
    rt->guard.inner = VSA2_R(0.0);
}

/* Step 0, on this step's reference: the Newton start at the measured deflections, and the bumpless
 * start. Out of line (step 0 only): its frame stays off vsa2_step's, which lies under the robust
 * kernel's on the deepest stack path. */
static RT_NOINLINE int rt_robust_begin(vsa2_runtime *rt, const vsa2_real x[6])
{
    rt->phi_star[0] = x[0] - x[2];
    rt->phi_star[1] = x[1] - x[2];
    return rt_robust_start(rt, x);
}

/* The robust law's step k (t = k dt): observer, detection and the law of the current mode. Step 0
 * starts the law bumplessly (rt_robust_begin, on this step's reference) and anchors the observer at
 * the law's momentum terms (r = 0 there). After it the observer runs first, with its own momentum
 * kernel, so that the step that switches evaluates the robust law once, on the retract path: nothing
 * of the robust kernel carries over to the retract path (it is nonlinear in the reference). The
 * guard's link acceleration (aux[4]) is that of the path the law follows, start offset included
 * (rt_robust): the motors are position sources there, and the model's ddq carries Dq/M (1000 1/s in
 * the paper) times the velocity noise. */
static int rt_robust_step(vsa2_runtime *rt, const vsa2_real x[6], uint64_t k, vsa2_real t, vsa2_real tau[2],
                          vsa2_real aux[VSA2_NAUX_LAW])
{
    /* One call of rt_robust, which GCC then inlines (three calls kept it out of line, a call and a
     * frame on every step: docs/robust.md). t is also the start offsets' fade time in reaction. */
    const int first = k == 0u;
    int rc;
    if (rt->mode != VSA2_MODE_REACT) {
        rt_reference(rt, k, t);
    }
    if (first) {
        rc = rt_robust_begin(rt, x);
    } else {
        vsa2_real r;
        rc = vsa2_rt_observer_step(&rt->obs, x, rt->tau, &r);
        if (rc == VSA2_OK) {
            rt_residual(rt, r, k, x[2]); /* may switch to the reaction */
        }
    }
    if (rc == VSA2_OK && rt->mode == VSA2_MODE_REACT) {
        rt_robust_react_paths(rt, k);
    }
    if (rc == VSA2_OK) {
        rc = rt_robust(rt, x, t, first, tau, aux);
    }
    if (first && rc == VSA2_OK) {
        rc = vsa2_rt_observer_anchor(&rt->obs, aux); /* step 0: r = 0, which cannot switch */
        if (rc == VSA2_OK) {
            rt_residual(rt, VSA2_R(0.0), k, x[2]);
        }
    }
    return rc;
}
