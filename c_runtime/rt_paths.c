/*
 * vsa2 firmware runtime, part: the reference paths: the free-motion reference (the profile (18) or the
 * commanded motion's generator), the smoothstep, the stiffness drop.
 * A part of vsa2_runtime.c, which includes it (one translation unit, so that the helpers inline into
 * vsa2_step): compile vsa2_runtime.c, not this file.
 */
#ifndef VSA2_RUNTIME_PART
#error "rt_paths.c is a part of vsa2_runtime.c (which includes it): compile vsa2_runtime.c only"
#endif

/* VSA2_REF_COMMAND: the generator holds the measured state, q and the device stiffness
 * 2 (sigma(phi1) + sigma(phi2)), until the first command; commanded stiffnesses must lie in the
 * interval sigma_react must lie in (d). */
static int rt_plan_init(vsa2_plan *p, const vsa2_runtime_config *c, const rt_derived *d, const vsa2_real x[6])
{
    vsa2_plan_limits lim;
    vsa2_real s1[VSA2_NSPRING], s2[VSA2_NSPRING];
    int rc = vsa2_spring(&c->params, 1, x[0] - x[2], s1); /* each side its own spring */
    if (rc == VSA2_OK) {
        rc = vsa2_spring(&c->params, 2, x[1] - x[2], s2);
    }
    if (rc != VSA2_OK) {
        return rc;
    }
    lim.v_max = c->v_max;
    lim.a_max = c->a_max;
    lim.j_max = c->j_max;
    lim.s_max = c->s_max;
    lim.sigma_rate_max = c->sigma_rate_max;
    lim.sigma_acc_max = c->sigma_acc_max;
    lim.q_range[0] = c->q_range[0];
    lim.q_range[1] = c->q_range[1];
    lim.sigma_range[0] = d->sigma_min;
    lim.sigma_range[1] = d->sigma_hi;
    lim.t_watchdog = c->t_watchdog;
    lim.dt = c->dt;
    return vsa2_plan_init(p, &lim, 0u, x[2], VSA2_R(2.0) * (s1[2] + s2[2]));
}

/* The free-motion reference at step k (t = k dt): the profile (18), or the commanded motion's
 * generator (which sets VSA2_FAULT_STALE while its watchdog holds the reference at rest). Both are
 * finite for a validated configuration; the laws check their torques, which every reference value
 * reaches. */
static void rt_reference(vsa2_runtime *rt, uint64_t k, vsa2_real t)
{
    if (rt->cfg.reference == VSA2_REF_COMMAND) {
        pl_step(&rt->plan, k, rt->qd, rt->sd);
        if (rt->plan.stale) {
            rt->faults |= VSA2_FAULT_STALE;
        }
    } else {
        vsa2_rt_reference(&rt->cfg.ref, t, rt->qd, rt->sd);
    }
}

/* The C4 smoothstep from a to a + d over [t0, t0 + T] and its exact time derivatives up to the 4th:
 * v[k] = d^k/dt^k (a + d S(u)), u = (t - t0) / T, the generated kernel vsa2_rt_smoothstep
 * (S' = 630 u^4 (1 - u)^4, vsa2gen/derive.py). Every derivative vanishes at both ends, so a path built
 * from it never jumps in what the robust law feeds forward (its joint torque involves d4q; a quintic's
 * jerk would jump). The ends are here: from u = 1 on the path rests at a + d; T = 0 is a step. Out of
 * line: inlined into rt_residual, which calls it only at a detection during the robust start, it made
 * every step's residual update 6 M4F instructions dearer (its frame and saved registers). */
static RT_NOINLINE void rt_smoothstep(vsa2_real a, vsa2_real d, vsa2_real t, vsa2_real t0, vsa2_real T,
                                      vsa2_real v[5])
{
    const vsa2_real u = T > VSA2_R(0.0) ? (t - t0) / T : VSA2_R(1.0);
    if (u >= VSA2_R(1.0)) {
        v[0] = a + d;
        v[1] = v[2] = v[3] = v[4] = VSA2_R(0.0);
    } else {
        vsa2_rt_smoothstep(a, d, u, T, v);
    }
}

/* Stiffness reference after detection: the quintic smoothstep from sigma_start to sigma_react over
 * t_drop (zero first and second derivative at both ends, monotone, never past either end), the
 * generated kernel vsa2_rt_drop (S' = 30 u^2 (1 - u)^2); from u = 1 on (and for t_drop = 0) sigma_react. */
static void rt_drop(const vsa2_runtime *rt, uint64_t k, vsa2_real sd[3])
{
    const vsa2_real T = rt->cfg.t_drop;
    /* Elapsed time from step indices: exact at any uptime, in either precision. */
    const vsa2_real u = T > VSA2_R(0.0) ? rt_steps_real(k - rt->k_detect) * rt->cfg.dt / T : VSA2_R(1.0);
    if (u >= VSA2_R(1.0)) {
        sd[0] = rt->cfg.sigma_react;
        sd[1] = sd[2] = VSA2_R(0.0);
    } else {
        vsa2_rt_drop(rt->sigma_start, rt->cfg.sigma_react - rt->sigma_start, u, T, sd);
    }
}
