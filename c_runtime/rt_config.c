/*
 * vsa2 firmware runtime, part: the configuration: copy, zero, the range rules, the check, the default.
 * A part of vsa2_runtime.c, which includes it (one translation unit, so that the helpers inline into
 * vsa2_step): compile vsa2_runtime.c, not this file.
 */
#ifndef VSA2_RUNTIME_PART
#error "rt_config.c is a part of vsa2_runtime.c (which includes it): compile vsa2_runtime.c only"
#endif

/* Largest guard_omega * dt: the guard is a continuous-time barrier applied with zero-order
 * hold; beyond this its sampled version overshoots phi_guard noticeably. */
#define RT_GUARD_OMEGA_DT_MAX VSA2_R(0.5)
#define RT_TWO_PI VSA2_R(6.283185307179586)

/* Configuration-derived constants, computed once by the check: the deflection limit, and the
 * stiffness range sigma_min .. sigma_hi the device can reach under the guard (the robust law: in
 * its deflection band), which sigma_react and the reference's sigma_d must lie in. */
typedef struct {
    vsa2_real phi_max, sigma_min, sigma_hi, lp_alpha;
} rt_derived;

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
    vsa2_guard g; /* the guard's half-width as the runtime computes it (vsa2gen/guard.py) */
    if (!(w > VSA2_R(0.0) && w * c->dt <= RT_GUARD_OMEGA_DT_MAX)) {
        return VSA2_E_RANGE;
    }
    vsa2_guard_constants(&c->params, w, c->phi_guard, &g);
    return RT_RANGE(g.half <= RT_BIG);
}

/* A law built in (RT_LAWS, vsa2_runtime.c). */
static int rt_rule_law(const vsa2_runtime_config *c)
{
#define RT_LAW_IS(id, name) || c->law == id
    return RT_RANGE(0 RT_LAWS(RT_LAW_IS));
#undef RT_LAW_IS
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
    /* q_d = q_init + q_amp s(t), |d^k q_d / dt^k| <= |q_amp| a^k (the logistic's derivatives are below 1),
     * sigma_d's second derivative is of the order of |sigma_drop| a^2, and the kernel forms a^2
     * itself: with all bounded, the reference is finite at every finite t (vsa2_rt_reference has no
     * result check). */
    const vsa2_real a2 = c->ref.a * c->ref.a;
    const int big = !(RT_FABS(c->ref.q_init) + RT_FABS(c->ref.q_amp) <= RT_BIG && RT_FABS(c->ref.q_amp) * a2 * a2 <= RT_BIG &&
                      a2 <= RT_BIG && RT_FABS(c->ref.sigma_drop) * a2 <= RT_BIG);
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
