/*
 * vsa2 firmware runtime, part: the paper's law, tracking (13) in free motion, reaction (17) after
 * detection, switched by (13)->(17) on the step that detects.
 * A part of vsa2_runtime.c, which includes it (one translation unit, so that the helpers inline into
 * vsa2_step): compile vsa2_runtime.c, not this file.
 */
#ifndef VSA2_RUNTIME_PART
#error "rt_law_paper.c is a part of vsa2_runtime.c (which includes it): compile vsa2_runtime.c only"
#endif

/* At vsa2_runtime_init: the guard bounds both ways, mid_i +- B w^2 phi_guard. */
static void rt_paper_init(vsa2_runtime *rt)
{
    rt->guard.inner = rt->guard.half;
}

/* The step that detects: (17) from the tracking law's terms lt at this state, against this step's
 * free reference. Out of line (one step per collision): its frame (the switch's arguments) stays off
 * vsa2_step's, which lies under the robust kernel's on the deepest stack path. */
static RT_NOINLINE int rt_paper_switch(vsa2_runtime *rt, const vsa2_real x[6], uint64_t k, const vsa2_law_terms *lt,
                                       vsa2_real tau[2], vsa2_real aux[VSA2_NAUX_LAW])
{
    const vsa2_runtime_config *c = &rt->cfg;
    const vsa2_real sd_track[VSA2_NSD] = {rt->sd[0], rt->sd[1], rt->sd[2]};
    rt_drop(rt, k, rt->sd);
    return vsa2_rt_switch(lt, c->kq, c->ks, rt->qd, sd_track, c->kr, c->kR, x, aux, rt->obs.r, rt->sd, tau);
}

/* The paper law's step k (t = k dt): observer, detection and the law of the current mode. The
 * tracking law does not need r, so in free motion the law runs first and its aux outputs (p_sum, h)
 * feed the observer without a second model evaluation; the reaction law needs this step's r, so
 * there the observer runs first. On the step that switches, (17) reuses the tracking law's model
 * terms. Step 0 anchors the observer at its own measurement (no torque of ours acted before it):
 * r = 0 there. The guard's link acceleration (aux[4]) is the model's, plus r / M for the contact
 * torque. */
static int rt_paper_step(vsa2_runtime *rt, const vsa2_real x[6], uint64_t k, vsa2_real t, vsa2_real tau[2],
                         vsa2_real aux[VSA2_NAUX_LAW])
{
    const vsa2_runtime_config *c = &rt->cfg;
    vsa2_law_terms lt;
    vsa2_real r = VSA2_R(0.0);
    int rc;
    if (rt->mode == VSA2_MODE_REACT) {
        rc = vsa2_rt_observer_step(&rt->obs, x, rt->tau, &r);
        if (rc == VSA2_OK) {
            rt_residual(rt, r, k, x[2]);
            rt_drop(rt, k, rt->sd);
            rc = vsa2_react_aux(&c->params, c->kr, c->kR, c->ks, x, rt->obs.r, rt->sd, tau, aux);
        }
    } else {
        rt_reference(rt, k, t);
        rc = vsa2_rt_track(&c->params, c->kq, c->ks, x, rt->qd, rt->sd, tau, aux, &lt);
        if (rc == VSA2_OK) {
            /* Step 0 anchors the observer at the law's (p_sum, h) of this measurement: r = 0. */
            rc = k != 0u ? vsa2_rt_observer_update(&rt->obs, aux, rt->tau, &r) : vsa2_rt_observer_anchor(&rt->obs, aux);
        }
        if (rc == VSA2_OK) {
            rt_residual(rt, r, k, x[2]);
            if (rt->mode == VSA2_MODE_REACT) {
                rc = rt_paper_switch(rt, x, k, &lt, tau, aux);
            }
        }
    }
    if (rc == VSA2_OK) {
        aux[4] += rt->obs.r * rt->guard.inv_m;
    }
    return rc;
}
