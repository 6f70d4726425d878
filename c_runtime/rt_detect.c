/*
 * vsa2 firmware runtime, part: collision detection: the residual's low-pass, the latched test and the
 * switch to reaction.
 * A part of vsa2_runtime.c, which includes it (one translation unit, so that the helpers inline into
 * vsa2_step): compile vsa2_runtime.c, not this file.
 */
#ifndef VSA2_RUNTIME_PART
#error "rt_detect.c is a part of vsa2_runtime.c (which includes it): compile vsa2_runtime.c only"
#endif

/* The detection at step k (q: the measured link position): latched, and with reaction_enabled the
 * switch to the reaction. Out of line (once per run): every step's residual update stays free of
 * its frame and of the registers its calls need saved. */
static RT_NOINLINE void rt_detect(vsa2_runtime *rt, uint64_t k, vsa2_real q)
{
    const vsa2_runtime_config *c = &rt->cfg;
    rt->detected = 1;
    rt->k_detect = k;
    if (c->reaction_enabled) {
        rt->mode = VSA2_MODE_REACT;
        /* Before the start offset's path below: q stays out of a register saved across its call. */
        rt->q_detect = q;
        rt->retract_dir = rt->r_filtered > VSA2_R(0.0) ? VSA2_R(1.0) : VSA2_R(-1.0);
        /* The drop starts from the stiffness the law commands at this step: the free-motion
         * reference plus what is left of the robust start's stiffness offset (0 for the paper
         * law), which the drop takes over. Left to fade on top of the drop, an offset below the
         * reference carried the target under the band's reach, S(phi_lo) (an arm started soft
         * at 13-17 rad/s, detected during the start): the Newton step then ends on the band's
         * corner, where J is nearly singular, the motors are driven across the link and the
         * run ends SINGULAR above phi_guard (docs/runtime.md, make soak). */
        rt->sigma_start = rt->sd[0];
        if (rt->start_off[2] != VSA2_R(0.0)) { /* the paper law and a finished start skip the path */
            vsa2_real so[5];
            rt_smoothstep(rt->start_off[2], -rt->start_off[2], rt_steps_real(k) * c->dt, VSA2_R(0.0), c->t_start, so);
            rt->sigma_start += so[0];
        }
        rt->start_off[2] = VSA2_R(0.0);
        /* The retract path starts from the measured q, which already holds what is left of
         * the bumpless start's link offset: added on top, it made the path jump by that much
         * at a detection during the start (0.5 rad off: SINGULAR faults, docs/runtime.md). The
         * joint torque offset keeps fading: it is continuous there. */
        rt->start_off[0] = VSA2_R(0.0);
    }
}

/* New residual r: low-pass and the latched detection test (which may switch to reaction). */
static void rt_residual(vsa2_runtime *rt, vsa2_real r, uint64_t k, vsa2_real q)
{
    rt->r_filtered = VSA2_FMA(rt->lp_alpha, rt->r_filtered, (VSA2_R(1.0) - rt->lp_alpha) * r);
    if (!rt->detected && RT_FABS(rt->r_filtered) > rt->cfg.r_coll) {
        rt_detect(rt, k, q);
    }
}
