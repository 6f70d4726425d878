/*
 * vsa2 firmware runtime, part: safety: the state check, the deflection guard, saturation, the fault
 * bits, the safe output of mode FAULT.
 * A part of vsa2_runtime.c, which includes it (one translation unit, so that the helpers inline into
 * vsa2_step): compile vsa2_runtime.c, not this file.
 */
#ifndef VSA2_RUNTIME_PART
#error "rt_safety.c is a part of vsa2_runtime.c (which includes it): compile vsa2_runtime.c only"
#endif

/* Finite state inside the model's domain |theta_i - q| < phi_max, on the antagonistic side
 * theta1 > theta2 of the singular line: the law's own test (|det| small) sees the line only
 * at samples close to it; a crossing between two samples shows up here. */
static int rt_check_state(const vsa2_real x[6], vsa2_real phi_max)
{
    if (!vsa2_all_finite(x, VSA2_NX)) {
        return VSA2_E_NONFINITE;
    }
    if (!(RT_FABS(x[0] - x[2]) < phi_max && RT_FABS(x[1] - x[2]) < phi_max)) {
        return VSA2_E_RANGE;
    }
    return x[0] > x[1] ? VSA2_OK : VSA2_E_SINGULAR;
}

/* Deflection guard: a second-order exponential barrier on h = phi_guard -/+ phi_i,
 *   h'' + 2 w h' + w^2 h >= 0,
 * keeps h >= 0 (critically damped approach, no overshoot in continuous time). Through the motor
 * equation it is an interval [mid_i - half, mid_i + half] on tau_i, derived from model.py by
 * vsa2gen/guard.py: mid_i (the generated vsa2_k_guard_mid, inline) is affine in the state, the spring
 * torque T(phi_i) and the link acceleration ddq, with the constants rt->guard (vsa2_guard_constants,
 * at init). T(phi_i) and ddq come from the law's aux outputs (aux[2..3], aux[4]: the paper law's is
 * the model's, plus r / M for the contact torque; the robust law's the path's). The bounds are
 * mid_i +- half, except the one towards the singular line, guard.inner (the robust law: 0, each
 * deflection stays on its side). */
static void rt_guard(const vsa2_runtime *rt, const vsa2_real x[6], const vsa2_real aux[5], vsa2_real tau[2])
{
    const vsa2_guard *g = &rt->guard;
    vsa2_real m[VSA2_NTAU];
    int i;
    vsa2_k_guard_mid(g, &rt->cfg.params, x, aux, m);
    for (i = 0; i < VSA2_NTAU; ++i) {
        const vsa2_real mid = m[i];
        const vsa2_real hi = mid + (i == 1 ? g->inner : g->half), lo = mid - (i == 0 ? g->inner : g->half);
        if (tau[i] > hi) {
            tau[i] = hi;
        } else if (tau[i] < lo) {
            tau[i] = lo;
        }
    }
}

static vsa2_real rt_saturate(vsa2_real v, vsa2_real limit)
{
    if (v > limit) {
        return limit;
    }
    return v < -limit ? -limit : v;
}

static unsigned int rt_fault_bit(int rc)
{
    if (rc == VSA2_E_NONFINITE) {
        return VSA2_FAULT_NONFINITE;
    }
    return rc == VSA2_E_SINGULAR ? VSA2_FAULT_SINGULAR : VSA2_FAULT_RANGE;
}

/* The start of the safe output at a fatal fault: safe_left, the steps of damping injection, twice
 * the time full torque needs to stop the faster motor from its measured rate (B |dtheta_i| /
 * tau_max), plus one; 0 (zero torque at once) when the measurement is not finite or the damping
 * is off. The bound keeps rates that never fall from driving the motors for ever. */
static void rt_safe_begin(vsa2_runtime *rt, const vsa2_real x[6])
{
    const vsa2_runtime_config *c = &rt->cfg;
    vsa2_real a0, a1, n;
    rt->safe_left = 0u;
    if (!(c->safe_damping > VSA2_R(0.0)) || !vsa2_all_finite(x, VSA2_NX)) {
        return;
    }
    a0 = RT_FABS(x[3]);
    a1 = RT_FABS(x[4]);
    n = VSA2_R(2.0) * c->params.B * (a0 > a1 ? a0 : a1) / (c->tau_max * c->dt) + VSA2_R(1.0);
    rt->safe_left = n < VSA2_R(1e9) ? (uint32_t)n : 1000000000u;
    rt->safe_gap[0] = rt->safe_gap[1] = VSA2_R(0.0);
    rt->safe_jumps = -1;
}

/* Position jumps (a glitch of the position sensor) the safe output's rate check passes over. */
#define RT_SAFE_JUMPS 2

/* The safe output of mode FAULT: damping injection on the measured motor rates, saturated,
 * while safe_left lasts and some rate is at least safe_rate; zero torque from the first step
 * that has both rates below it, a non-finite measurement, or rates that the positions belie
 * (then for good). The damping trusts a rate only as far as the motor's own encoder confirms
 * it: the gap between the measured motor position and the one the measured rates give
 * (integrated by the trapezoid rule from the step after the fault) must stay within safe_tol.
 * A stuck or biased rate sensor drives its motor away from that prediction (the damping torque
 * accelerates it against the reading) and is caught once the gap exceeds safe_tol; a frozen
 * measurement (positions and rates) likewise. A step whose gap jumps by more than safe_tol while
 * the rates predict at most safe_tol / 2 of motion is a jump of the position reading (an encoder
 * glitch: the motor cannot move that far), passed over RT_SAFE_JUMPS times; so a lying rate moves
 * a motor at most 2 safe_tol from where the truth would (safe_tol, plus half of it in each step
 * passed over) and leaves it at most 2 safe_damping safe_tol / B faster. The check starts at the
 * step after the fault: the measurement that caused a fault may itself be the bad one (a
 * position spike). `later`: not the fault's step. */
static void rt_safe_output(vsa2_runtime *rt, const vsa2_real x[6], vsa2_real tau[2], int later)
{
    const vsa2_runtime_config *c = &rt->cfg;
    const vsa2_real tol = rt->safe_tol;
    int i, jumped = 0;
    tau[0] = tau[1] = VSA2_R(0.0);
    if (rt->safe_left == 0u) {
        return;
    }
    if (!vsa2_all_finite(x, VSA2_NX) || (RT_FABS(x[3]) < c->safe_rate && RT_FABS(x[4]) < c->safe_rate)) {
        rt->safe_left = 0u;
        return;
    }
    for (i = 0; later && i < VSA2_NTAU; ++i) {
        if (rt->safe_jumps >= 0) {
            const vsa2_real moved = VSA2_R(0.5) * c->dt * (rt->safe_prev[i] + x[3 + i]);
            const vsa2_real dg = (x[i] - rt->safe_theta[i]) - moved;
            if (RT_FABS(dg) > tol && RT_FABS(moved) <= VSA2_R(0.5) * tol && rt->safe_jumps > 0) {
                jumped = 1;
            } else {
                rt->safe_gap[i] += dg;
            }
        }
        rt->safe_theta[i] = x[i];
        rt->safe_prev[i] = x[3 + i];
        if (!(RT_FABS(rt->safe_gap[i]) <= tol)) {
            rt->safe_left = 0u;
            return;
        }
    }
    if (later) {
        rt->safe_jumps = rt->safe_jumps < 0 ? RT_SAFE_JUMPS : rt->safe_jumps - jumped;
    }
    rt->safe_left -= 1u;
    tau[0] = rt_saturate(-c->safe_damping * x[3], c->tau_max);
    tau[1] = rt_saturate(-c->safe_damping * x[4], c->tau_max);
}
