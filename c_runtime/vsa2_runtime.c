/*
 * vsa2 firmware runtime (hand-written): supervisor around the generated kernels.
 * See vsa2_runtime.h for the API and docs/runtime.md for the design (safe output, guard).
 *
 * Every copy and zeroing below is written field by field on purpose: a struct assignment
 * or a zeroing loop may become a call to memcpy/memset, which the firmware library must not
 * reference (its only undefined symbols are the libm functions of its precision).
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

/* The laws built in (docs/integration.md): -DVSA2_RUNTIME_NO_ROBUST_LAW or -DVSA2_RUNTIME_NO_PAPER_LAW
 * leaves one out, so that the linker can drop its code; its configuration is then rejected. */
#if defined(VSA2_RUNTIME_NO_ROBUST_LAW) && defined(VSA2_RUNTIME_NO_PAPER_LAW)
#error "vsa2_runtime: VSA2_RUNTIME_NO_ROBUST_LAW and VSA2_RUNTIME_NO_PAPER_LAW leave no law"
#endif
#ifdef VSA2_RUNTIME_NO_ROBUST_LAW
#define RT_IS_ROBUST(c) 0
#elif defined(VSA2_RUNTIME_NO_PAPER_LAW)
#define RT_IS_ROBUST(c) 1
#else
#define RT_IS_ROBUST(c) ((c)->law == VSA2_LAW_ROBUST)
#endif

#define RT_READY 0x56534152u /* "VSAR": marks a runtime accepted by vsa2_runtime_init */
#define RT_TWO_PI VSA2_R(6.283185307179586)
/* Largest guard_omega * dt: the guard is a continuous-time barrier applied with zero-order
 * hold; beyond this its sampled version overshoots phi_guard noticeably. */
#define RT_GUARD_OMEGA_DT_MAX VSA2_R(0.5)

/* Configuration-derived constants, computed once by the check: the deflection limit, and the
 * stiffness range sigma_min .. sigma_hi the device can reach under the guard (the robust law: in
 * its deflection band), which sigma_react and the reference's sigma_d must lie in. */
typedef struct {
    vsa2_real phi_max, sigma_min, sigma_hi, lp_alpha;
} rt_derived;

/* Indices into vsa2_runtime.guard. */
enum { RT_G_BW2, RT_G_2BW, RT_G_D_2BW, RT_G_HALF, RT_G_INV_M };
/* Index of the spring estimate's constants in rt->kf_c (init). */
enum { RT_KF_HB, RT_KF_B, RT_KF_BDT, RT_KF_HD, RT_KF_EPS };

/* Element by element (the generated list): a struct assignment may become a memcpy call. */
static void rt_copy_config(vsa2_runtime_config *d, const vsa2_runtime_config *s)
{
#define RT_COPY_ELEMENT(m, id, law) d->m = s->m;
    VSA2_RUNTIME_CONFIG_ELEMENTS(RT_COPY_ELEMENT, RT_COPY_ELEMENT)
#undef RT_COPY_ELEMENT
}

static void rt_zero_config(volatile vsa2_runtime_config *c)
{
#define RT_ZERO_REAL(m, id, law) c->m = VSA2_R(0.0);
#define RT_ZERO_INT(m, id, law) c->m = 0;
    VSA2_RUNTIME_CONFIG_ELEMENTS(RT_ZERO_REAL, RT_ZERO_INT)
#undef RT_ZERO_REAL
#undef RT_ZERO_INT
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
    rt->guard[0] = rt->guard[1] = rt->guard[2] = rt->guard[3] = rt->guard[4] = VSA2_R(0.0);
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

/* The largest magnitude the check lets through where a field's value, or one derived from it, is
 * multiplied by others per step (the guard's B w^2 phi_guard, the reference's q and d4q scale, the
 * retract): the square root of the precision's largest value, so that a product of two such
 * values cannot overflow. A finite configuration beyond it (dt = 1e-300 with guard_omega =
 * 0.5 / dt made B w^2 infinite and the guard's bounds NaN) is VSA2_E_RANGE at init, not a fault
 * at the first step or a guard that silently does nothing. */
#ifdef VSA2_SINGLE_PRECISION
#define RT_BIG VSA2_R(1.8e19)
#else
#define RT_BIG VSA2_R(1.3e154)
#endif

/* The range rules that are logic (vsa2gen/runtime_spec.py names them; the generated
 * VSA2_RUNTIME_CONFIG_RULES runs them in order): VSA2_OK or the error code of their field. Each
 * sees a finite configuration whose fields it reads have passed their own rules. */
#define RT_RANGE(ok) ((ok) ? VSA2_OK : VSA2_E_RANGE)

/* Routh-Hurwitz of s^n + c[n-1] s^(n-1) + ... + c[0], n = 2, 3 or 4 (c[i] of s^i). */
static int rt_rule_hurwitz(const vsa2_real c[], int n)
{
    int ok = c[0] > VSA2_R(0.0) && c[1] > VSA2_R(0.0);
    if (n == 3) {
        ok = ok && c[2] > VSA2_R(0.0) && c[2] * c[1] > c[0];
    } else if (n == 4) {
        ok = ok && c[2] > VSA2_R(0.0) && c[3] > VSA2_R(0.0) && c[3] * c[2] > c[1] &&
             c[3] * c[2] * c[1] > c[1] * c[1] + c[3] * c[3] * c[0];
    }
    return RT_RANGE(ok);
}

/* Device stiffness S(a) = 2 (sigma_1(a) + sigma_2(a)) with both deflections at a. Over both
 * |phi_i| <= a the stiffness 2 (sigma_1(phi1) + sigma_2(phi2)) runs from S(0) to S(a): each
 * sigma_i(phi) = k_i g(phi) is even and grows with |phi|. */
static int rt_sigma_both(const vsa2_params *p, vsa2_real a, vsa2_real *sigma)
{
    vsa2_real s1[VSA2_NSPRING], s2[VSA2_NSPRING];
    int rc = vsa2_spring(p, 1, a, s1);
    if (rc == VSA2_OK) {
        rc = vsa2_spring(p, 2, a, s2);
    }
    *sigma = rc == VSA2_OK ? VSA2_R(2.0) * (s1[2] + s2[2]) : VSA2_R(0.0);
    return rc;
}

/* Also the deflection limit and the lowest stiffness S(0). */
static int rt_rule_params(const vsa2_runtime_config *c, rt_derived *d)
{
    int rc = vsa2_params_check(&c->params);
    if (rc == VSA2_OK) {
        rc = vsa2_phi_max(&c->params, &d->phi_max);
    }
    if (rc == VSA2_OK) {
        rc = rt_sigma_both(&c->params, VSA2_R(0.0), &d->sigma_min);
    }
    return rc;
}

/* kI dt finite: the observer's pole exp(-kI dt) and gain are computed from it. */
static int rt_rule_ki(const vsa2_runtime_config *c)
{
    return RT_RANGE(c->kI > VSA2_R(0.0) && isfinite(c->kI * c->dt));
}

/* Also the highest stiffness reachable with both |phi_i| <= phi_guard, S(phi_guard). */
static int rt_rule_phi_guard(const vsa2_runtime_config *c, rt_derived *d)
{
    int rc = RT_RANGE(c->phi_guard > VSA2_R(0.0) && c->phi_guard < d->phi_max);
    if (rc == VSA2_OK) {
        rc = rt_sigma_both(&c->params, c->phi_guard, &d->sigma_hi);
    }
    return rc;
}

/* The guard is a continuous-time barrier applied with zero-order hold: beyond
 * RT_GUARD_OMEGA_DT_MAX its sampled version overshoots phi_guard noticeably. */
static int rt_rule_guard_omega(const vsa2_runtime_config *c)
{
    const vsa2_real w = c->guard_omega;
    return RT_RANGE(w > VSA2_R(0.0) && w * c->dt <= RT_GUARD_OMEGA_DT_MAX &&
                    c->params.B * w * w * c->phi_guard <= RT_BIG);
}

/* A law of the enum, and built in. */
static int rt_rule_law(const vsa2_runtime_config *c)
{
    return RT_RANGE((c->law == VSA2_LAW_PAPER || c->law == VSA2_LAW_ROBUST) &&
                    RT_IS_ROBUST(c) == (c->law == VSA2_LAW_ROBUST));
}

/* The robust law keeps the deflections in its band: the stiffness it can reach is
 * S(phi_lo) .. S(phi_hi). */
static int rt_rule_phi_lim(const vsa2_runtime_config *c, rt_derived *d)
{
    vsa2_real lo = VSA2_R(0.0);
    int rc = RT_RANGE(c->phi_lim[0] >= VSA2_R(0.0) && c->phi_lim[1] > c->phi_lim[0] && c->phi_lim[1] < c->phi_guard);
    if (rc == VSA2_OK) {
        rc = rt_sigma_both(&c->params, c->phi_lim[0], &lo);
        if (lo > d->sigma_min) {
            d->sigma_min = lo;
        }
    }
    if (rc == VSA2_OK) {
        rc = rt_sigma_both(&c->params, c->phi_lim[1], &d->sigma_hi);
    }
    return rc;
}

/* sigma_d of (18) runs between sigma_init and sigma_init - sigma_drop. */
static int rt_rule_ref(const vsa2_runtime_config *c, rt_derived *d)
{
    vsa2_real qd[VSA2_NQD], sd[VSA2_NSD];
    const int rc = vsa2_reference(&c->ref, VSA2_R(0.0), qd, sd);
    const vsa2_real lo = c->ref.sigma_drop > VSA2_R(0.0) ? c->ref.sigma_init - c->ref.sigma_drop : c->ref.sigma_init;
    const vsa2_real hi = c->ref.sigma_drop > VSA2_R(0.0) ? c->ref.sigma_init : c->ref.sigma_init - c->ref.sigma_drop;
    /* q_d = q_init + q_amp s(t), |d^k q_d / dt^k| <= |q_amp| a^k (the logistic's derivatives are below 1). */
    const vsa2_real a2 = c->ref.a * c->ref.a;
    const int big = !(RT_FABS(c->ref.q_init) + RT_FABS(c->ref.q_amp) <= RT_BIG && RT_FABS(c->ref.q_amp) * a2 * a2 <= RT_BIG);
    return rc != VSA2_OK ? rc : RT_RANGE(!big && lo > d->sigma_min && hi < d->sigma_hi);
}

static int rt_rule_retract(const vsa2_runtime_config *c)
{
    return RT_RANGE(c->retract >= VSA2_R(0.0) && c->retract <= RT_BIG);
}

static int rt_rule_sigma_react(const vsa2_runtime_config *c, rt_derived *d)
{
    return RT_RANGE(c->sigma_react > d->sigma_min && c->sigma_react < d->sigma_hi);
}

static int rt_rule_reference(const vsa2_runtime_config *c)
{
    return RT_RANGE(c->reference == VSA2_REF_PROFILE || c->reference == VSA2_REF_COMMAND);
}

static int rt_rule_q_range(const vsa2_runtime_config *c)
{
    return RT_RANGE(c->q_range[0] < c->q_range[1]);
}

/* safe_damping dt <= B: the sampled damping of a free motor, 1 - safe_damping dt / B per step,
 * neither overshoots nor reverses the rate. */
static int rt_rule_safe_damping(const vsa2_runtime_config *c)
{
    return RT_RANGE(c->safe_damping >= VSA2_R(0.0) && c->safe_damping * c->dt <= c->params.B);
}

/* ki_link dt <= 0.1: the link integrator gains at most a tenth of the contact torque per period. */
static int rt_rule_ki_link(const vsa2_runtime_config *c)
{
    return RT_RANGE(c->ki_link >= VSA2_R(0.0) && c->ki_link * c->dt <= VSA2_R(0.1));
}

/* VSA2_CFG_* id of the first non-finite element in use (declaration order), VSA2_CFG_OK if none:
 * the fields of a law are inputs only when it is selected. */
static int rt_nonfinite_field(const vsa2_runtime_config *c)
{
#define RT_FINITE_REAL(m, id, law)                                    \
    if (VSA2_CFG_FOR_##law(c) && !vsa2_all_finite(&c->m, 1)) { \
        return VSA2_CFG_##id;                                         \
    }
#define RT_FINITE_INT(m, id, law)
    VSA2_RUNTIME_CONFIG_ELEMENTS(RT_FINITE_REAL, RT_FINITE_INT)
#undef RT_FINITE_REAL
#undef RT_FINITE_INT
    return VSA2_CFG_OK;
}

/* Full validation; on success fills d. *field gets the VSA2_CFG_* id of the first bad field:
 * the first non-finite one if any (VSA2_E_NONFINITE wins over VSA2_E_RANGE), else the first one
 * out of range in the rules' order (declaration order, a rule after those of the fields it reads). */
static int rt_check(const vsa2_runtime_config *c, int *field, rt_derived *d)
{
    int rc;
    d->phi_max = d->sigma_min = d->sigma_hi = d->lp_alpha = VSA2_R(0.0);
    *field = rt_nonfinite_field(c);
    if (*field != VSA2_CFG_OK) {
        return VSA2_E_NONFINITE;
    }
#define RT_RULE(id, law, code)          \
    if (VSA2_CFG_FOR_##law(c)) {        \
        rc = (code);                    \
        if (rc != VSA2_OK) {            \
            *field = VSA2_CFG_##id;     \
            return rc;                  \
        }                               \
    }
    VSA2_RUNTIME_CONFIG_RULES(RT_RULE)
#undef RT_RULE
    d->lp_alpha = c->r_filter_hz > VSA2_R(0.0) ? RT_EXP(-RT_TWO_PI * c->r_filter_hz * c->dt) : VSA2_R(0.0);
    return VSA2_OK;
}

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

int vsa2_runtime_config_default(vsa2_runtime_config *cfg, vsa2_real dt)
{
    int field, rc;
    rt_derived d;
    if (!cfg) {
        return VSA2_E_RANGE;
    }
#define RT_DEFAULT(m, v) cfg->m = v;
    VSA2_RUNTIME_CONFIG_DEFAULTS(RT_DEFAULT)
#undef RT_DEFAULT
    cfg->dt = dt; /* VSA2_RUNTIME_CONFIG_DEFAULTS leaves dt out: it is the argument */
    rc = rt_check(cfg, &field, &d);
    if (rc != VSA2_OK) {
        rt_zero_config(cfg);
    }
    return rc;
}

int vsa2_runtime_config_check(const vsa2_runtime_config *cfg, int *field)
{
    rt_derived d;
    int f = VSA2_CFG_OK;
    int rc = cfg ? rt_check(cfg, &f, &d) : VSA2_E_RANGE;
    if (field) {
        *field = f;
    }
    return rc;
}

/* The deflection guard's constants (rt_guard), from the validated configuration. */
static void rt_guard_constants(vsa2_runtime *rt)
{
    const vsa2_real B = rt->cfg.params.B, w = rt->cfg.guard_omega;
    rt->guard[RT_G_BW2] = B * w * w;
    rt->guard[RT_G_2BW] = VSA2_R(2.0) * B * w;
    rt->guard[RT_G_D_2BW] = rt->cfg.params.D - VSA2_R(2.0) * B * w;
    rt->guard[RT_G_HALF] = B * w * w * rt->cfg.phi_guard;
    rt->guard[RT_G_INV_M] = VSA2_R(1.0) / rt->cfg.params.M;
}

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
    rt_guard_constants(rt);
    /* The safe output's check of the rates against the positions (rt_safe_output): a quarter of
     * the margin the guard leaves below phi_max, so that a rate sensor that lies cannot move a
     * motor through that margin before the damping stops. */
    rt->safe_tol = VSA2_R(0.25) * (d.phi_max - c.phi_guard);
    rt->phi_star[0] = x[0] - x[2];
    rt->phi_star[1] = x[1] - x[2];
    rt->kf[0] = rt->kf[1] = VSA2_R(1.0);
    if (c.law == VSA2_LAW_ROBUST && c.t_spring > VSA2_R(0.0)) {
        rt->kf_a = RT_EXP(-c.dt / c.t_spring);
        rt->kf_g = c.dt / c.t_spring;
        rt->kf_c[RT_KF_B] = VSA2_R(1.0) - rt->kf_a;
        rt->kf_c[RT_KF_HB] = VSA2_R(0.5) * rt->kf_c[RT_KF_B];
        rt->kf_c[RT_KF_BDT] = c.params.B / c.dt;
        rt->kf_c[RT_KF_HD] = VSA2_R(0.5) * c.params.D;
        /* Regularisation: below about 2 % of the spring constant (in torque) the ratio is mostly noise. */
        rt->kf_c[RT_KF_EPS] = VSA2_R(4e-4) * c.params.k1 * c.params.k1;
        rt->kf_c[RT_KF_EPS + 1] = VSA2_R(4e-4) * c.params.k2 * c.params.k2;
    }
    rt->ready = RT_READY;
    return VSA2_OK;
}

/* k as a real without a 64-bit conversion routine (the library calls nothing but libm): the
 * generator's pl_steps_real, two 32-bit halves, each converted by one instruction on an FPU. */
#define rt_steps_real pl_steps_real

/* Stiffness reference after detection: quintic smoothstep from sigma_start to sigma_react
 * over t_drop (zero first and second derivative at both ends, monotone, never past either end). */
static void rt_drop(const vsa2_runtime *rt, uint64_t k, vsa2_real sd[3])
{
    const vsa2_real T = rt->cfg.t_drop;
    const vsa2_real delta = rt->cfg.sigma_react - rt->sigma_start;
    /* Elapsed time from step indices: exact at any uptime, in either precision. */
    const vsa2_real u = T > VSA2_R(0.0) ? rt_steps_real(k - rt->k_detect) * rt->cfg.dt / T : VSA2_R(1.0);
    if (u >= VSA2_R(1.0)) {
        sd[0] = rt->cfg.sigma_react;
        sd[1] = sd[2] = VSA2_R(0.0);
    } else {
        const vsa2_real w = VSA2_R(1.0) - u;
        sd[0] = rt->sigma_start + delta * u * u * u * (VSA2_R(10.0) - VSA2_R(15.0) * u + VSA2_R(6.0) * u * u);
        sd[1] = delta * VSA2_R(30.0) * u * u * w * w / T;
        sd[2] = delta * VSA2_R(60.0) * u * w * (w - u) / T / T; /* not T * T: it underflows to 0 for a tiny t_drop */
    }
}

/* Deflection guard: a second-order exponential barrier on h = phi_guard -/+ phi_i,
 *   h'' + 2 w h' + w^2 h >= 0,
 * keeps h >= 0 (critically damped approach, no overshoot in continuous time). With the motor
 * equation B ddtheta_i = tau_i - D dtheta_i - 2 T(phi_i), ddphi_i = ddtheta_i - ddq is
 * tau_i / B plus terms without tau, so the barrier is an interval [mid_i - c, mid_i + c] on tau_i
 * of half-width c = B w^2 phi_guard > 0, centred at
 *   mid_i = D dtheta_i + 2 T(phi_i) + B ddq - B w^2 phi_i - 2 B w dphi_i.
 * T(phi_i) and the model's link acceleration come from the law's aux outputs; the residual
 * stands in for the unmodelled contact torque in ddq. The constants are rt->guard (init). */
static void rt_guard(const vsa2_runtime *rt, const vsa2_real x[6], const vsa2_real aux[5], vsa2_real tau[2])
{
    const vsa2_real *g = rt->guard;
    /* The link acceleration the torque has to follow. Paper law: the model's, plus r/M for the
     * contact torque. Robust law: the ddq_d of the path it follows, start offset included (rt_robust
     * puts it in aux[4]): the motors are position sources there, and the model's ddq carries Dq/M
     * (1000 1/s in the paper) times the velocity noise. */
    const vsa2_real ddq = RT_IS_ROBUST(&rt->cfg) ? aux[4] : aux[4] + rt->obs.r * g[RT_G_INV_M];
    /* The terms of mid_i that both motors share: B ddq + B w^2 q + 2 B w dq. */
    const vsa2_real common = rt->cfg.params.B * ddq + g[RT_G_BW2] * x[2] + g[RT_G_2BW] * x[5];
    /* Robust law: each deflection also stays on its own side of the singular line, phi1 >= 0 >= phi2
     * (the barrier on h = phi1, resp. -phi2: that bound of the interval moves to mid_i), where its
     * Jacobian J is regular and its band lies. Without it, feedforward from the band's edge (the
     * Newton target's rates when the band limits, a stiffness out of the band's reach) drove a motor
     * across the link at full torque: SINGULAR, and the safe output's damping could not stop the
     * motor before the deflection passed phi_guard on the other side (make soak, docs/runtime.md). */
    const vsa2_real in1 = RT_IS_ROBUST(&rt->cfg) ? VSA2_R(0.0) : g[RT_G_HALF];
    int i;
    for (i = 0; i < VSA2_NTAU; ++i) {
        const vsa2_real mid = common + g[RT_G_D_2BW] * x[3 + i] + VSA2_R(2.0) * aux[2 + i] - g[RT_G_BW2] * x[i];
        const vsa2_real hi = mid + (i == 1 ? in1 : g[RT_G_HALF]), lo = mid - (i == 0 ? in1 : g[RT_G_HALF]);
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

/* The C4 smoothstep S(u) = u^5 (126 - 420 u + 540 u^2 - 315 u^3 + 70 u^4) from a to a + d over
 * [t0, t0 + T] and its exact time derivatives up to the 4th: v[k] = d^k/dt^k (a + d S). Every
 * derivative vanishes at both ends, so a path built from it never jumps in what the robust law
 * feeds forward (its joint torque involves d4q; a quintic's jerk would jump). T = 0: a step. */
static void rt_smoothstep(vsa2_real a, vsa2_real d, vsa2_real t, vsa2_real t0, vsa2_real T, vsa2_real v[5])
{
    const vsa2_real u = T > VSA2_R(0.0) ? (t - t0) / T : VSA2_R(1.0);
    if (u >= VSA2_R(1.0)) {
        v[0] = a + d;
        v[1] = v[2] = v[3] = v[4] = VSA2_R(0.0);
    } else {
        const vsa2_real w = VSA2_R(1.0) - u, uw = u * w;
        const vsa2_real s = u * u * u * u * u *
                            (VSA2_R(126.0) + u * (VSA2_R(-420.0) + u * (VSA2_R(540.0) + u * (VSA2_R(-315.0) +
                                                                                            VSA2_R(70.0) * u))));
        v[0] = a + d * s;
        v[1] = d * VSA2_R(630.0) * uw * uw * uw * uw / T;
        v[2] = d * VSA2_R(2520.0) * uw * uw * uw * (w - u) / T / T;
        v[3] = d * VSA2_R(2520.0) * uw * uw * (VSA2_R(3.0) - VSA2_R(14.0) * uw) / T / T / T;
        v[4] = d * VSA2_R(15120.0) * uw * (w - u) * (VSA2_R(1.0) - VSA2_R(7.0) * uw) / T / T / T / T;
    }
}

/* New residual r: low-pass and the latched detection test (which may switch to reaction). */
static void rt_residual(vsa2_runtime *rt, vsa2_real r, uint64_t k, vsa2_real q)
{
    const vsa2_runtime_config *c = &rt->cfg;
    rt->r_filtered = rt->lp_alpha * rt->r_filtered + (VSA2_R(1.0) - rt->lp_alpha) * r;
    if (!rt->detected && RT_FABS(rt->r_filtered) > c->r_coll) {
        rt->detected = 1;
        rt->k_detect = k;
        if (c->reaction_enabled) {
            rt->mode = VSA2_MODE_REACT;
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
            rt->q_detect = q;
            rt->retract_dir = rt->r_filtered > VSA2_R(0.0) ? VSA2_R(1.0) : VSA2_R(-1.0);
            /* The retract path starts from the measured q, which already holds what is left of
             * the bumpless start's link offset: added on top, it made the path jump by that much
             * at a detection during the start (0.5 rad off: SINGULAR faults, docs/runtime.md). The
             * joint torque offset keeps fading: it is continuous there. */
            rt->start_off[0] = VSA2_R(0.0);
        }
    }
}

/* The free-motion reference at step k (t = k dt): the profile (18), or the commanded motion's
 * generator (which sets VSA2_FAULT_STALE while its watchdog holds the reference at rest). */
static int rt_reference(vsa2_runtime *rt, uint64_t k, vsa2_real t)
{
    if (rt->cfg.reference == VSA2_REF_COMMAND) {
        pl_step(&rt->plan, k, rt->qd, rt->sd);
        if (rt->plan.stale) {
            rt->faults |= VSA2_FAULT_STALE;
        }
        return VSA2_OK;
    }
    return vsa2_rt_reference(&rt->cfg.ref, t, rt->qd, rt->sd);
}

/* Bumpless start of the robust law: at step 0 the measured link position and the model's joint
 * torque and stiffness at the measured deflections generally differ from the reference's (an arm
 * not on the reference, model errors): the differences are handed to the law as offsets that fade
 * out along the smoothstep over t_start, so the motors do not jump (a jump would also show in the
 * residual as (B_model - B) (ddtheta1 + ddtheta2), i.e. as a false collision). */
/* The joint torque and stiffness offsets of step 0: dtau = the model's tau_J at the measured
 * deflections minus the reference's link torque, dsigma = its stiffness there minus sigma_d. With
 * the link integrator, the torque mismatch is its initial value instead of a fading offset: what it
 * holds of a model error stays, what the reference moves away fades through the link error
 * (bumpless both ways). */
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
 * and the joint-torque offset's path tj. Out of line: its two offset paths stay off the frame of
 * rt_robust, which lies under the robust kernel's on the deepest stack path. */
static RT_NOINLINE void rt_start_fade(const vsa2_runtime *rt, vsa2_real t, vsa2_real qd[VSA2_NQD],
                                      vsa2_real sd[VSA2_NSD], vsa2_real tj[VSA2_NTJ])
{
    /* f = 1 - S(u), u = t / t_start < 1 (the caller's t < t_start), and its time derivatives: the
     * C4 smoothstep of rt_smoothstep from 1 to 0, written out here (no call, no v[] in memory); each
     * offset is off * f. */
    const vsa2_real T = rt->cfg.t_start, u = t / T, w = VSA2_R(1.0) - u, uw = u * w;
    const vsa2_real oq = rt->start_off[0], ot = rt->start_off[1], os = rt->start_off[2];
    vsa2_real f[5];
    f[0] = VSA2_R(1.0) - u * u * u * u * u *
                             (VSA2_R(126.0) + u * (VSA2_R(-420.0) + u * (VSA2_R(540.0) + u * (VSA2_R(-315.0) +
                                                                                             VSA2_R(70.0) * u))));
    f[1] = VSA2_R(-630.0) * uw * uw * uw * uw / T;
    f[2] = VSA2_R(-2520.0) * uw * uw * uw * (w - u) / T / T;
    f[3] = VSA2_R(-2520.0) * uw * uw * (VSA2_R(3.0) - VSA2_R(14.0) * uw) / T / T / T;
    f[4] = VSA2_R(-15120.0) * uw * (w - u) * (VSA2_R(1.0) - VSA2_R(7.0) * uw) / T / T / T / T;
    /* Written out (the loops were not unrolled). */
    qd[0] = rt->qd[0] + oq * f[0];
    qd[1] = rt->qd[1] + oq * f[1];
    qd[2] = rt->qd[2] + oq * f[2];
    qd[3] = rt->qd[3] + oq * f[3];
    qd[4] = rt->qd[4] + oq * f[4];
    sd[0] = rt->sd[0] + os * f[0];
    sd[1] = rt->sd[1] + os * f[1];
    sd[2] = rt->sd[2] + os * f[2];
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
    const vsa2_real meas = rt->tau[i] - k[RT_KF_HD] * (w + w0) - k[RT_KF_BDT] * (w - w0);
    const vsa2_real yf = a * st[i] + k[RT_KF_B] * meas;
    const vsa2_real xf = a * st[2 + i] + k[RT_KF_HB] * (tsp[i] + rt->tsp[i]);
    vsa2_real kf = kf0 + rt->kf_g * xf * (yf - kf0 * xf) / (xf * xf + k[RT_KF_EPS + i]);
    kf = kf > VSA2_R(1.0) + range ? VSA2_R(1.0) + range : (kf < VSA2_R(1.0) - range ? VSA2_R(1.0) - range : kf);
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
 * the reaction, and in fault (no law runs). */
static int rt_robust(vsa2_runtime *rt, const vsa2_real x[6], vsa2_real t, vsa2_real tau[2], vsa2_real aux[5])
{
    const vsa2_runtime_config *c = &rt->cfg;
    vsa2_real tsp[2], *tj = rt->law_tj, *qd = rt->qd, *sd = rt->sd;
    int limited, rc, start = 0;
    /* Once faded (t >= t_start) the offsets are a + d = 0 exactly: the law takes the reference
     * itself, without the smoothstep. No initialiser on tj: GCC makes it a memset call on the M7
     * (52 instructions per step). */
    if (t < c->t_start) {
        /* Step 0 of a bumpless start (rt_robust_start): the targets are the model's own (tau_J, sigma). */
        start = rt->steps == 1u;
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
    rc = vsa2_rt_robust(&c->params, c->km, c->phi_lim, rt->kf, c->tau_contact_max, x, qd, sd, tj, rt->phi_star,
                        start, tau, rt->phi_star, tsp, &limited);
    if (rc == VSA2_OK) {
        /* The guard's link acceleration (rt_guard): that of the path the law follows, start offset
         * included (aux[4], the model's ddq, is not used with this law). */
        aux[4] = qd[2];
        /* The guard and the telemetry's tau_J see the estimated springs (tsp / 2 is exact). The
         * momentum terms aux[0..1] only at step 0, where rt_control anchors the observer at them:
         * after it the observer computes its own (vsa2_rt_observer_step). */
        if (rt->steps == 1u) {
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
                rt->tau_link += c->dt * c->ki_link * (u > c->r_coll ? c->r_coll : (u < -c->r_coll ? -c->r_coll : u));
            }
            if (rt->kf_g > VSA2_R(0.0) && rt->steps > 1u) {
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

/* Reaction: the stiffness drops to sigma_react; the paper's law (17) pushes the link along r,
 * the robust law tracks a path that retracts the link from where it was at detection. */
static int rt_react(vsa2_runtime *rt, const vsa2_real x[6], uint64_t k, vsa2_real tau[2], vsa2_real aux[5])
{
    const vsa2_runtime_config *c = &rt->cfg;
    rt_drop(rt, k, rt->sd);
    if (RT_IS_ROBUST(c)) {
        /* The retract's time from step indices, exact at any uptime (as the drop's). */
        rt_smoothstep(rt->q_detect, rt->retract_dir * c->retract, rt_steps_real(k - rt->k_detect) * c->dt,
                      VSA2_R(0.0), c->t_retract, rt->qd);
        return rt_robust(rt, x, rt_steps_real(k) * c->dt, tau, aux); /* t: the start offsets' fade */
    }
    return vsa2_react_aux(&c->params, c->kr, c->kR, c->ks, x, rt->obs.r, rt->sd, tau, aux);
}

/* Observer, detection and the law of the current mode. The tracking law does not need r, so in
 * free motion the law runs first and its aux outputs (p_sum, h) feed the observer without a second
 * model evaluation; the reaction law needs this step's r, so there the observer runs first. On the
 * step that switches, (17) reuses the tracking law's model terms. The robust law runs the observer
 * first in free motion too (below). Step 0 anchors the observer at its own measurement
 * (no torque of ours acted before it): r = 0 there. */
static int rt_control(vsa2_runtime *rt, const vsa2_real x[6], uint64_t k, vsa2_real tau[2], vsa2_real aux[VSA2_NAUX_LAW])
{
    const vsa2_runtime_config *c = &rt->cfg;
    /* Absolute time, for the free-motion reference (18) only (settled long before it stops
     * resolving steps in float); elapsed times since events come from step indices. */
    const vsa2_real t = rt_steps_real(k) * c->dt;
    vsa2_law_terms lt;
    vsa2_real r = VSA2_R(0.0);
    int rc = VSA2_OK;
    if (k == 0u) {
        rt->phi_star[0] = x[0] - x[2];
        rt->phi_star[1] = x[1] - x[2];
    }
    if (rt->mode == VSA2_MODE_REACT) {
        rc = vsa2_rt_observer_step(&rt->obs, x, rt->tau, &r);
        if (rc == VSA2_OK) {
            rt_residual(rt, r, k, x[2]);
            rc = rt_react(rt, x, k, tau, aux);
        }
        return rc;
    }
    rc = rt_reference(rt, k, t);
    if (rc == VSA2_OK && RT_IS_ROBUST(c) && k == 0u) {
        rc = rt_robust_start(rt, x); /* on this step's reference */
    }
    if (rc == VSA2_OK && RT_IS_ROBUST(c) && k != 0u) {
        /* Robust law: the observer first, with its own momentum kernel (about 120 M4F instructions),
         * so that the step that switches evaluates the robust law once, on the retract path: the
         * robust kernel costs some 1,900, and nothing of it carries over to the retract path (it
         * is nonlinear in the reference). Step 0 cannot switch (r = 0): it takes the path below. */
        rc = vsa2_rt_observer_step(&rt->obs, x, rt->tau, &r);
        if (rc == VSA2_OK) {
            rt_residual(rt, r, k, x[2]);
            rc = rt->mode == VSA2_MODE_REACT ? rt_react(rt, x, k, tau, aux) : rt_robust(rt, x, t, tau, aux);
        }
        return rc;
    }
    if (rc == VSA2_OK) {
        rc = RT_IS_ROBUST(c) ? rt_robust(rt, x, t, tau, aux)
                             : vsa2_rt_track(&c->params, c->kq, c->ks, x, rt->qd, rt->sd, tau, aux, &lt);
    }
    if (rc == VSA2_OK) {
        /* Step 0 anchors the observer at the law's (p_sum, h) of this measurement: r = 0. */
        rc = k != 0u ? vsa2_rt_observer_update(&rt->obs, aux, rt->tau, &r) : vsa2_rt_observer_anchor(&rt->obs, aux);
    }
    if (rc == VSA2_OK) {
        rt_residual(rt, r, k, x[2]);
        if (rt->mode == VSA2_MODE_REACT && !RT_IS_ROBUST(c)) {
            /* (17) from the tracking law's terms at this state, against this step's free reference. */
            const vsa2_real sd_track[VSA2_NSD] = {rt->sd[0], rt->sd[1], rt->sd[2]};
            rt_drop(rt, k, rt->sd);
            rc = vsa2_rt_switch(&lt, c->kq, c->ks, rt->qd, sd_track, c->kr, c->kR, x, aux, rt->obs.r, rt->sd, tau);
        }
    }
    return rc;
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
         * SATURATED: the (finite) torque was clipped. */
        for (i = 0; rc == VSA2_OK && i < VSA2_NTAU; ++i) {
            const vsa2_real sat = rt_saturate(tau[i], rt->cfg.tau_max);
            if (tau[i] != rt->tau_law[i] && sat != rt_saturate(rt->tau_law[i], rt->cfg.tau_max)) {
                rt->faults |= VSA2_FAULT_GUARD;
            }
            if (sat != tau[i]) {
                rt->faults |= VSA2_FAULT_SATURATED;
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
