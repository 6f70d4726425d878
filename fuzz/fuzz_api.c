/*
 * libFuzzer target over every public function of generated/vsa2.h and c_runtime/vsa2_runtime.h
 * (build once per precision; -DVSA2_SINGLE_PRECISION for float). See docs/firmware.md.
 *
 * The input is read as a program: byte 0 picks the function (0..191: byte % 12 as before the
 * robust law; 192..255: the robust law, directly or through the runtime), byte 1 which pointer
 * arguments are NULL (rarely), then every real argument consumes one opcode byte:
 *   0..15   raw bit pattern from the next sizeof(vsa2_real) bytes (any NaN, inf, subnormal)
 *   16..31  a special value (NaN, +-inf, +-0, +-huge, tiny, subnormal, +-1, +-pi, ...)
 *   32..255 nominal value + scale * (op - 144) / 112, plus a finer offset from the next byte
 * where nominal and scale describe a plausible argument (the paper's preset, antagonistic
 * states near 90 degrees, the runtime's default gains), so the fuzzer reaches the kernels and the
 * supervisor instead of stopping at the first input check. Missing bytes give the nominal value.
 *
 * Checked on every call (abort() otherwise, which libFuzzer reports with the input):
 *   - the return code is one the function documents;
 *   - VSA2_OK: every output finite (and, for vsa2_step, |tau_i| <= tau_max);
 *   - error: every output zeroed (vsa2_observer_step/update: observer state unchanged);
 *   - the precedence: with every pointer valid, VSA2_E_NONFINITE exactly when an input is NaN
 *     or inf (a finite input, even one that overflows, is never reported as non-finite);
 *   - the robust law, vsa2_step and vsa2_step_applied: a NULL pointer is VSA2_E_RANGE (misuse
 *     is reported first);
 *   - vsa2_robust[_aux]: on VSA2_OK phi inside the band and *limited 0 or 1, vsa2_robust the same
 *     code and outputs as vsa2_robust_aux; on error *limited = 0;
 *   - vsa2_step: a fatal code latches mode FAULT and the same code on the next call; the safe
 *     output is bounded by tau_max and zero after a non-finite measurement or with
 *     safe_damping = 0; mode REACT only after a detection with the reaction enabled; fault bit
 *     LIMITED only under the robust law; telemetry always finite;
 *   - vsa2_step_applied: VSA2_E_NONFINITE exactly for a non-finite torque (runtime unchanged),
 *     else the torques are taken as applied.
 * Sanitizers (address, undefined) catch the rest. Hand-written test code: libc allowed here.
 */
#include <float.h>
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsa2.h"
#include "vsa2_runtime.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FZ_CHECK(cond)                                                                                   \
    do {                                                                                                 \
        if (!(cond)) {                                                                                   \
            fprintf(stderr, "fuzz_api: check failed at line %d: %s\n", __LINE__, #cond);                \
            abort();                                                                                     \
        }                                                                                                \
    } while (0)

typedef struct {
    const uint8_t *p;
    size_t n;
} reader;

static int rd_byte(reader *r, uint8_t *b)
{
    if (r->n == 0) {
        return 0;
    }
    *b = *r->p++;
    --r->n;
    return 1;
}

/* double -> vsa2_real without the undefined behaviour of an out-of-range float conversion. */
static vsa2_real to_real(double v)
{
#ifdef VSA2_SINGLE_PRECISION
    if (v > (double)FLT_MAX) {
        return (vsa2_real)INFINITY;
    }
    if (v < -(double)FLT_MAX) {
        return -(vsa2_real)INFINITY;
    }
#endif
    return (vsa2_real)v;
}

static vsa2_real rd_real(reader *r, double nominal, double scale)
{
    static const double special[16] = {0.0, -0.0, 1.0, -1.0, 3.141592653589793, -3.141592653589793, 2.0, 1e-30,
                                       1e30, -1e30, 1e300, -1e300, 1e-300, 0.5, 1.2165, -1.2165};
    uint8_t op, fine;
    if (!rd_byte(r, &op)) {
        return to_real(nominal);
    }
    if (op < 16) {
        vsa2_real v = to_real(nominal);
        if (r->n >= sizeof v) {
            memcpy(&v, r->p, sizeof v);
            r->p += sizeof v;
            r->n -= sizeof v;
        }
        return v;
    }
    if (op < 32) {
        switch (op - 16) {
        case 0:
            return (vsa2_real)NAN;
        case 1:
            return (vsa2_real)INFINITY;
        case 2:
            return -(vsa2_real)INFINITY;
        default:
            return to_real(special[op - 16]);
        }
    }
    fine = 128;
    (void)rd_byte(r, &fine);
    return to_real(nominal + scale * ((double)op - 144.0) / 112.0 + scale * 1e-3 * ((double)fine - 128.0));
}

static void rd_reals(reader *r, vsa2_real *v, int n, const double *nominal, const double *scale)
{
    int i;
    for (i = 0; i < n; ++i) {
        v[i] = rd_real(r, nominal[i], scale[i]);
    }
}

static int all_finite(const vsa2_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static int all_zero(const vsa2_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (v[i] != (vsa2_real)0) {
            return 0;
        }
    }
    return 1;
}

/* The documented precedence: VSA2_E_NONFINITE exactly when some input is not finite. */
static int precedence_ok(int rc, int any_nonfinite)
{
    return (rc == VSA2_E_NONFINITE) == (any_nonfinite != 0);
}

static int params_finite(const vsa2_params *p)
{
    const vsa2_real v[8] = {p->r_over_l, p->k1, p->k2, p->B, p->D, p->M, p->Dq, p->mgd};
    return all_finite(v, 8);
}

static int code_ok(int rc, int allow_singular)
{
    return rc == VSA2_OK || rc == VSA2_E_NONFINITE || rc == VSA2_E_RANGE || (allow_singular && rc == VSA2_E_SINGULAR);
}

/* Nominal arguments: the paper's preset, a preloaded antagonistic state, the runtime defaults. */
static const double P_NOM[8] = {1.75, 500.0, 500.0, 7.3, 0.0, 0.1, 100.0, 14.715};
static const double P_SCALE[8] = {0.5, 300.0, 300.0, 5.0, 1.0, 0.1, 100.0, 30.0};
static const double X_NOM[6] = {1.66, -0.10, 0.78, 1.0, 1.0, 1.0};
static const double X_SCALE[6] = {1.0, 1.0, 1.0, 20.0, 20.0, 20.0};
static const double KQ_NOM[4] = {360000.0, 60000.0, 3700.0, 100.0};
static const double KQ_SCALE[4] = {360000.0, 60000.0, 3700.0, 100.0};
static const double KS_NOM[2] = {900.0, 60.0};
static const double KR_NOM[3] = {220110.0, 14101.0, 220.0};
static const double QD_NOM[5] = {0.78, 1.5, 0.0, -5.0, 0.0};
static const double QD_SCALE[5] = {1.0, 2.0, 10.0, 50.0, 200.0};
static const double SD_NOM[3] = {2000.0, -500.0, 0.0};
static const double SD_SCALE[3] = {1500.0, 2000.0, 10000.0};
static const double RP_NOM[6] = {0.0, 1.5707963, 4.0, 2.5, 3000.0, 1000.0};
static const double RP_SCALE[6] = {1.0, 2.0, 4.0, 2.5, 2000.0, 1000.0};
/* Robust law: the runtime's default motor gains and band, the nominal state's deflections. */
static const double KM_NOM[2] = {3600.0, 120.0};
static const double LIM_NOM[2] = {0.05, 1.05};
static const double LIM_SCALE[2] = {0.1, 0.1};
static const double TJ_NOM[3] = {0.0, 0.0, 0.0};
static const double TJ_SCALE[3] = {50.0, 500.0, 5000.0};
static const double PHI0_NOM[2] = {0.88, -0.88};
static const double PHI0_SCALE[2] = {0.5, 0.5};
/* A measurement close to the previous one (the per-step "smooth" mode of the runtime). */
static const double DX_SCALE[6] = {2e-3, 2e-3, 2e-3, 2.0, 2.0, 2.0};

static void rd_params(reader *r, vsa2_params *p)
{
    vsa2_real v[8];
    rd_reals(r, v, 8, P_NOM, P_SCALE);
    p->r_over_l = v[0];
    p->k1 = v[1];
    p->k2 = v[2];
    p->B = v[3];
    p->D = v[4];
    p->M = v[5];
    p->Dq = v[6];
    p->mgd = v[7];
}

static void rd_refparams(reader *r, vsa2_refparams *rp)
{
    vsa2_real v[6] = {0, 0, 0, 0, 0, 0}; /* rd_reals writes all six; gcc's analyzer cannot see it */
    rd_reals(r, v, 6, RP_NOM, RP_SCALE);
    rp->q_init = v[0];
    rp->q_amp = v[1];
    rp->a = v[2];
    rp->t_mid = v[3];
    rp->sigma_init = v[4];
    rp->sigma_drop = v[5];
}

static void rd_config(reader *r, vsa2_runtime_config *c)
{
    static const double nom[12] = {1e-4, 2e5, 1e3, 5.0, 0.0, 2000.0, 0.05, 2000.0, 1.1, 200.0, 200.0, 0.5};
    static const double scale[12] = {2e-4, 2e5, 1e3, 10.0, 100.0, 1000.0, 0.1, 2000.0, 0.2, 400.0, 400.0, 1.0};
    vsa2_real v[12];
    uint8_t b = 1;
    rd_params(r, &c->params);
    rd_refparams(r, &c->ref);
    rd_reals(r, c->kq, 4, KQ_NOM, KQ_SCALE);
    rd_reals(r, c->ks, 2, KS_NOM, KS_NOM);
    rd_reals(r, c->kr, 3, KR_NOM, KR_NOM);
    rd_reals(r, v, 12, nom, scale);
    c->dt = v[0];
    c->kR = v[1];
    c->kI = v[2];
    c->r_coll = v[3];
    c->r_filter_hz = v[4];
    c->sigma_react = v[5];
    c->t_drop = v[6];
    c->tau_max = v[7];
    c->phi_guard = v[8];
    c->guard_omega = v[9];
    c->safe_damping = v[10];
    c->safe_rate = v[11];
    (void)rd_byte(r, &b);
    c->reaction_enabled = b < 240 ? (int)(b & 1u) : (int)b - 238; /* mostly 0/1, sometimes invalid */
}

/* The law and its fields (read only by the runtime programs of bytes 192..255): mostly the robust
 * law, sometimes the paper's (the robust fields then ignored, even NaN ones), rarely an invalid id.
 * Retract and start times near a few hundred periods so the programs see both ends of them. */
static void rd_robust_config(reader *r, vsa2_runtime_config *c)
{
    static const double nom[7] = {0.2, 0.01, 0.005, 100.0, 10.0, 0.05, 0.2},
                        scale[7] = {0.4, 0.02, 0.01, 200.0, 20.0, 0.1, 0.3};
    vsa2_real v[7];
    uint8_t b = 0;
    (void)rd_byte(r, &b);
    c->law = b < 160 ? VSA2_LAW_ROBUST : (b < 240 ? VSA2_LAW_PAPER : (int)b - 238);
    rd_reals(r, c->km, 2, KM_NOM, KM_NOM);
    rd_reals(r, c->phi_lim, 2, LIM_NOM, LIM_SCALE);
    rd_reals(r, v, 7, nom, scale);
    c->retract = v[0];
    c->t_retract = v[1];
    c->t_start = v[2];
    c->tau_contact_max = v[3];
    c->ki_link = v[4];
    c->t_spring = v[5];
    c->spring_range = v[6];
}

static int config_finite(const vsa2_runtime_config *c)
{
    const vsa2_refparams *rp = &c->ref;
    const vsa2_real v[18] = {rp->q_init, rp->q_amp, rp->a, rp->t_mid, rp->sigma_init, rp->sigma_drop,
                             c->dt, c->kR, c->kI, c->r_coll, c->r_filter_hz, c->sigma_react, c->t_drop,
                             c->tau_max, c->phi_guard, c->guard_omega, c->safe_damping, c->safe_rate};
    const vsa2_real rv[5] = {c->km[0], c->km[1], c->phi_lim[0], c->phi_lim[1], c->retract};
    const vsa2_real tv[6] = {c->t_retract, c->t_start, c->tau_contact_max, c->ki_link, c->t_spring, c->spring_range};
    /* The robust fields are inputs only when the robust law is selected. */
    const int robust_finite = c->law != VSA2_LAW_ROBUST || (all_finite(rv, 5) && all_finite(tv, 6));
    return params_finite(&c->params) && all_finite(v, 18) && all_finite(c->kq, 4) && all_finite(c->ks, 2) &&
           all_finite(c->kr, 3) && robust_finite;
}

/* One flag bit per pointer argument: set (rarely) means pass NULL. */
static int null_arg(uint8_t flags, int bit)
{
    return (flags & 0x80u) && (flags & (1u << bit));
}

static void fuzz_outputs(reader *r, uint8_t nf)
{
    vsa2_params p;
    vsa2_real x[6], y[6], b[2], A[4];
    int rc;
    rd_params(r, &p);
    rd_reals(r, x, 6, X_NOM, X_SCALE);
    rc = vsa2_outputs(null_arg(nf, 0) ? NULL : &p, null_arg(nf, 1) ? NULL : x, y, b, A);
    FZ_CHECK(code_ok(rc, 0));
    FZ_CHECK(null_arg(nf, 0) || null_arg(nf, 1) || precedence_ok(rc, !(params_finite(&p) && all_finite(x, 6))));
    if (rc == VSA2_OK) {
        FZ_CHECK(all_finite(y, 6) && all_finite(b, 2) && all_finite(A, 4));
    } else {
        FZ_CHECK(all_zero(y, 6) && all_zero(b, 2) && all_zero(A, 4));
    }
}

static void fuzz_law(reader *r, uint8_t nf, int react, int with_aux)
{
    vsa2_params p;
    vsa2_real kq[4], ks[2], kr[3], x[6], qd[5], sd[3], tau[2] = {1, 1}, aux[5] = {1, 1, 1, 1, 1};
    vsa2_real kR, res;
    int rc;
    rd_params(r, &p);
    rd_reals(r, x, 6, X_NOM, X_SCALE);
    rd_reals(r, ks, 2, KS_NOM, KS_NOM);
    rd_reals(r, sd, 3, SD_NOM, SD_SCALE);
    if (react) {
        rd_reals(r, kr, 3, KR_NOM, KR_NOM);
        kR = rd_real(r, 2e5, 2e5);
        res = rd_real(r, 0.0, 50.0);
        rc = with_aux ? vsa2_react_aux(null_arg(nf, 0) ? NULL : &p, kr, kR, ks, null_arg(nf, 1) ? NULL : x, res, sd, tau, aux)
                      : vsa2_react(null_arg(nf, 0) ? NULL : &p, kr, kR, ks, null_arg(nf, 1) ? NULL : x, res, sd, tau);
    } else {
        rd_reals(r, kq, 4, KQ_NOM, KQ_SCALE);
        rd_reals(r, qd, 5, QD_NOM, QD_SCALE);
        rc = with_aux ? vsa2_track_aux(null_arg(nf, 0) ? NULL : &p, kq, ks, null_arg(nf, 1) ? NULL : x, qd, sd, tau, aux)
                      : vsa2_track(null_arg(nf, 0) ? NULL : &p, kq, ks, null_arg(nf, 1) ? NULL : x, qd, sd, tau);
    }
    FZ_CHECK(code_ok(rc, 1));
    if (!null_arg(nf, 0) && !null_arg(nf, 1)) {
        const int fin = params_finite(&p) && all_finite(x, 6) && all_finite(ks, 2) && all_finite(sd, 3) &&
                        (react ? all_finite(kr, 3) && isfinite(kR) && isfinite(res) : all_finite(kq, 4) && all_finite(qd, 5));
        FZ_CHECK(precedence_ok(rc, !fin));
    }
    if (rc == VSA2_OK) {
        FZ_CHECK(all_finite(tau, 2) && (!with_aux || all_finite(aux, 5)));
    } else {
        FZ_CHECK(all_zero(tau, 2) && (!with_aux || all_zero(aux, 5)));
    }
}

/* vsa2_robust_aux, and vsa2_robust on the same inputs (same code, bit-identical tau and phi). */
static void fuzz_robust(reader *r, uint8_t nf)
{
    vsa2_params p;
    vsa2_real km[2], lim[2], x[6], qd[5], sd[3], tj[3], phi0[2];
    vsa2_real tau[2] = {1, 1}, phi[2] = {1, 1}, aux[5] = {1, 1, 1, 1, 1}, tau2[2] = {1, 1}, phi2[2] = {1, 1};
    int rc, limited = 7, nulls;
    rd_params(r, &p);
    rd_reals(r, km, 2, KM_NOM, KM_NOM);
    rd_reals(r, lim, 2, LIM_NOM, LIM_SCALE);
    rd_reals(r, x, 6, X_NOM, X_SCALE);
    rd_reals(r, qd, 5, QD_NOM, QD_SCALE);
    rd_reals(r, sd, 3, SD_NOM, SD_SCALE);
    rd_reals(r, tj, 3, TJ_NOM, TJ_SCALE);
    rd_reals(r, phi0, 2, PHI0_NOM, PHI0_SCALE);
    nulls = null_arg(nf, 0) || null_arg(nf, 1) || null_arg(nf, 2) || null_arg(nf, 3) || null_arg(nf, 4) ||
            null_arg(nf, 5);
    rc = vsa2_robust_aux(null_arg(nf, 0) ? NULL : &p, null_arg(nf, 3) ? NULL : km, lim, null_arg(nf, 1) ? NULL : x,
                         qd, sd, tj, null_arg(nf, 2) ? NULL : phi0, null_arg(nf, 4) ? NULL : tau, phi, aux,
                         null_arg(nf, 5) ? NULL : &limited);
    FZ_CHECK(code_ok(rc, 1));
    if (nulls) {
        FZ_CHECK(rc == VSA2_E_RANGE);
    } else {
        const int fin = params_finite(&p) && all_finite(km, 2) && all_finite(lim, 2) && all_finite(x, 6) &&
                        all_finite(qd, 5) && all_finite(sd, 3) && all_finite(tj, 3) && all_finite(phi0, 2);
        FZ_CHECK(precedence_ok(rc, !fin));
        FZ_CHECK(vsa2_robust(&p, km, lim, x, qd, sd, tj, phi0, tau2, phi2) == rc);
        FZ_CHECK(memcmp(tau, tau2, sizeof tau) == 0 && memcmp(phi, phi2, sizeof phi) == 0);
    }
    if (rc == VSA2_OK) {
        FZ_CHECK(all_finite(tau, 2) && all_finite(phi, 2) && all_finite(aux, 5));
        FZ_CHECK(limited == 0 || limited == 1);
        /* phi* clamped to the band phi_lo <= phi1 <= phi_hi, -phi_hi <= phi2 <= -phi_lo. */
        FZ_CHECK(phi[0] >= lim[0] && phi[0] <= lim[1] && phi[1] >= -lim[1] && phi[1] <= -lim[0]);
    } else {
        FZ_CHECK(all_zero(phi, 2) && all_zero(aux, 5) && (null_arg(nf, 4) || all_zero(tau, 2)));
        FZ_CHECK(null_arg(nf, 5) || limited == 0);
    }
}

static void fuzz_small(reader *r, uint8_t nf, int which)
{
    vsa2_params p;
    vsa2_real s[5], phi_max = 1, phi;
    int rc;
    rd_params(r, &p);
    if (which == 0) {
        rc = vsa2_params_check(null_arg(nf, 0) ? NULL : &p);
        FZ_CHECK(code_ok(rc, 0));
        FZ_CHECK(null_arg(nf, 0) || precedence_ok(rc, !params_finite(&p)));
    } else if (which == 1) {
        rc = vsa2_phi_max(null_arg(nf, 0) ? NULL : &p, null_arg(nf, 1) ? NULL : &phi_max);
        FZ_CHECK(code_ok(rc, 0));
        FZ_CHECK(null_arg(nf, 1) || (rc == VSA2_OK ? isfinite(phi_max) && phi_max > 0 : phi_max == 0));
        FZ_CHECK(null_arg(nf, 0) || null_arg(nf, 1) || precedence_ok(rc, !params_finite(&p)));
    } else {
        uint8_t sb = 1;
        int side;
        (void)rd_byte(r, &sb);
        side = sb < 120 ? 1 : (sb < 240 ? 2 : (int)sb - 240); /* mostly 1 or 2, sometimes 0..15 */
        phi = rd_real(r, 0.5, 1.5);
        rc = vsa2_spring(null_arg(nf, 0) ? NULL : &p, side, phi, s);
        FZ_CHECK(code_ok(rc, 0));
        FZ_CHECK(side == 1 || side == 2 || rc == VSA2_E_RANGE);
        FZ_CHECK(null_arg(nf, 0) || !(side == 1 || side == 2) ||
                 precedence_ok(rc, !(params_finite(&p) && isfinite(phi))));
        FZ_CHECK(rc == VSA2_OK ? all_finite(s, 5) : all_zero(s, 5));
    }
}

static void fuzz_reference(reader *r, uint8_t nf)
{
    vsa2_refparams rp;
    vsa2_real qd[5], sd[3], t;
    int rc;
    rd_refparams(r, &rp);
    t = rd_real(r, 2.5, 5.0);
    rc = vsa2_reference(null_arg(nf, 0) ? NULL : &rp, t, qd, sd);
    FZ_CHECK(code_ok(rc, 0));
    if (!null_arg(nf, 0)) {
        const vsa2_real v[7] = {rp.q_init, rp.q_amp, rp.a, rp.t_mid, rp.sigma_init, rp.sigma_drop, t};
        FZ_CHECK(precedence_ok(rc, !all_finite(v, 7)));
    }
    FZ_CHECK(rc == VSA2_OK ? all_finite(qd, 5) && all_finite(sd, 3) : all_zero(qd, 5) && all_zero(sd, 3));
}

static void fuzz_observer(reader *r, uint8_t nf)
{
    static const double ph_nom[2] = {10.0, 10.0}, ph_scale[2] = {100.0, 100.0};
    static const double tau_nom[2] = {500.0, -500.0}, tau_scale[2] = {2000.0, 2000.0};
    vsa2_observer o, before;
    vsa2_params p;
    vsa2_real x0[6], kI, dt;
    int rc, i;
    uint8_t n = 0;
    rd_params(r, &p);
    kI = rd_real(r, 1e3, 1e3);
    dt = rd_real(r, 1e-4, 2e-4);
    rd_reals(r, x0, 6, X_NOM, X_SCALE);
    if (null_arg(nf, 3)) {
        FZ_CHECK(vsa2_observer_init(NULL, &p, kI, dt, x0) == VSA2_E_RANGE);
    }
    rc = vsa2_observer_init(&o, null_arg(nf, 0) ? NULL : &p, kI, dt, null_arg(nf, 1) ? NULL : x0);
    FZ_CHECK(code_ok(rc, 0));
    FZ_CHECK(null_arg(nf, 0) || null_arg(nf, 1) ||
             precedence_ok(rc, !(params_finite(&p) && isfinite(kI) && isfinite(dt) && all_finite(x0, 6))));
    FZ_CHECK(rc == VSA2_OK ? o.ready != 0u : o.ready == 0u);
    (void)rd_byte(r, &n);
    for (i = 0; i < (int)(n % 16u); ++i) {
        vsa2_real x[6], tau[2], ph[2], res = 1;
        uint8_t kind = 0;
        (void)rd_byte(r, &kind);
        rd_reals(r, tau, 2, tau_nom, tau_scale);
        memcpy(&before, &o, sizeof o);
        if (kind & 1u) {
            rd_reals(r, ph, 2, ph_nom, ph_scale);
            rc = vsa2_observer_update(&o, ph, null_arg(nf, 2) ? NULL : tau, &res);
            FZ_CHECK(!before.ready || null_arg(nf, 2) || precedence_ok(rc, !(all_finite(ph, 2) && all_finite(tau, 2))));
        } else {
            rd_reals(r, x, 6, X_NOM, X_SCALE);
            rc = vsa2_observer_step(&o, x, null_arg(nf, 2) ? NULL : tau, &res);
            FZ_CHECK(!before.ready || null_arg(nf, 2) || precedence_ok(rc, !(all_finite(x, 6) && all_finite(tau, 2))));
        }
        FZ_CHECK(code_ok(rc, 0));
        if (rc == VSA2_OK) {
            FZ_CHECK(isfinite(res) && isfinite(o.r) && isfinite(o.p_prev) && isfinite(o.h_prev));
        } else {
            FZ_CHECK(res == 0 && memcmp(&before, &o, sizeof o) == 0);
        }
    }
}

static void check_telemetry(const vsa2_runtime *rt, int ready)
{
    vsa2_telemetry tm;
    const int rc = vsa2_runtime_telemetry(rt, &tm);
    FZ_CHECK(rc == (ready ? VSA2_OK : VSA2_E_RANGE));
    FZ_CHECK(isfinite(tm.t) && isfinite(tm.r) && isfinite(tm.r_filtered) && isfinite(tm.t_detect));
    FZ_CHECK(isfinite(tm.sigma_ref) && all_finite(tm.qd, 5) && all_finite(tm.sd, 3) && isfinite(tm.tau_J));
    FZ_CHECK(all_finite(tm.tau, 2) && all_finite(tm.tau_law, 2));
}

/* vsa2_step_applied between two steps: torques near the last ones, sometimes non-finite. */
static void fuzz_applied(reader *r, uint8_t nf, vsa2_runtime *rt, int ready)
{
    const double nom[2] = {(double)rt->tau[0], (double)rt->tau[1]};
    const double scale[2] = {2000.0, 2000.0};
    const vsa2_real before[2] = {rt->tau[0], rt->tau[1]};
    vsa2_real ta[2];
    int rc;
    rd_reals(r, ta, 2, nom, scale);
    rc = vsa2_step_applied(rt, null_arg(nf, 4) ? NULL : ta);
    if (!ready || null_arg(nf, 4)) {
        FZ_CHECK(rc == VSA2_E_RANGE);
    } else {
        FZ_CHECK(precedence_ok(rc, !all_finite(ta, 2)));
        FZ_CHECK(rc == VSA2_OK || rc == VSA2_E_NONFINITE);
    }
    if (rc == VSA2_OK) {
        FZ_CHECK(rt->tau[0] == ta[0] && rt->tau[1] == ta[1]);
    } else if (ready) {
        FZ_CHECK(memcmp(before, rt->tau, sizeof before) == 0);
    }
}

/* vsa2_runtime_config_default at the fuzzed period (reads no input byte): VSA2_OK exactly when
 * the defaults hold at dt, which is finite, > 0 and guard_omega dt = 200 dt <= 0.5 (the tightest
 * of their period rules: t_drop = 0.05 >= dt, safe_damping dt <= B follow), with dt stored; else
 * NONFINITE / RANGE and every element zeroed. A NULL cfg is VSA2_E_RANGE. */
static void fuzz_config_default(uint8_t nf, vsa2_real dt)
{
    vsa2_runtime_config d;
    int rc;
    if (null_arg(nf, 0)) {
        FZ_CHECK(vsa2_runtime_config_default(NULL, dt) == VSA2_E_RANGE);
        return;
    }
    rc = vsa2_runtime_config_default(&d, dt);
    if (!isfinite(dt)) {
        FZ_CHECK(rc == VSA2_E_NONFINITE);
    } else if (dt > (vsa2_real)0 && (vsa2_real)200 * dt <= (vsa2_real)0.5) {
        FZ_CHECK(rc == VSA2_OK && d.dt == dt && d.law == VSA2_LAW_PAPER);
    } else {
        FZ_CHECK(rc == VSA2_E_RANGE);
    }
    if (rc != VSA2_OK) {
#define FZ_IS_ZERO(m, id, law) &&d.m == 0
        FZ_CHECK(1 VSA2_RUNTIME_CONFIG_ELEMENTS(FZ_IS_ZERO, FZ_IS_ZERO));
#undef FZ_IS_ZERO
    }
}

/* The runtime: config check, init, up to 255 steps. robust (programs of bytes 192..255) also reads
 * the law and its fields, and before each step a control byte: bit 0, a measurement close to the
 * previous one instead of one around the nominal state (so the residual can stay under r_coll for
 * a while and the detection fall on any step); bits 1-2 both set, a vsa2_step_applied first. */
static void fuzz_runtime(reader *r, uint8_t nf, int robust)
{
    vsa2_runtime_config cfg;
    vsa2_runtime rt;
    vsa2_real x0[6], x[6];
    int rc, field = -1, k;
    uint8_t n = 0;
    /* The defaults first: a field the program does not read (a new one) holds a valid value. */
    (void)vsa2_runtime_config_default(&cfg, VSA2_R(1e-4));
    rd_config(r, &cfg);
    fuzz_config_default(nf, cfg.dt);
    if (robust) {
        rd_robust_config(r, &cfg);
    }
    rd_reals(r, x0, 6, X_NOM, X_SCALE);
    rc = vsa2_runtime_config_check(null_arg(nf, 0) ? NULL : &cfg, &field);
    FZ_CHECK(code_ok(rc, 0) && field >= VSA2_CFG_OK && field <= VSA2_CFG_SPRING_RANGE && field != VSA2_CFG_X0); /* the last id */
    /* A rejected config names its field; a NULL config is VSA2_E_RANGE with no field. */
    FZ_CHECK(null_arg(nf, 0) ? (rc == VSA2_E_RANGE && field == 0) : (rc == VSA2_OK) == (field == 0));
    FZ_CHECK(null_arg(nf, 0) || precedence_ok(rc, !config_finite(&cfg)));
    memset(&rt, 0xA5, sizeof rt); /* garbage: init must not rely on a zeroed struct */
    if (null_arg(nf, 3)) { /* NULL runtime or telemetry buffer: VSA2_E_RANGE */
        FZ_CHECK(vsa2_runtime_init(NULL, &cfg, x0) == VSA2_E_RANGE);
        FZ_CHECK(vsa2_runtime_telemetry(&rt, NULL) == VSA2_E_RANGE);
    }
    rc = vsa2_runtime_init(&rt, null_arg(nf, 0) ? NULL : &cfg, null_arg(nf, 1) ? NULL : x0);
    FZ_CHECK(code_ok(rc, 1));
    FZ_CHECK(null_arg(nf, 0) || null_arg(nf, 1) || precedence_ok(rc, !(config_finite(&cfg) && all_finite(x0, 6))));
    check_telemetry(&rt, rc == VSA2_OK);
    memcpy(x, x0, sizeof x);
    (void)rd_byte(r, &n);
    for (k = 0; k < (int)n; ++k) {
        vsa2_real tau[2] = {1, 1};
        const int mode_before = rt.mode, ready = rc == VSA2_OK;
        int latched, src;
        uint8_t ctl = 0;
        if (robust) {
            (void)rd_byte(r, &ctl);
        }
        if ((ctl & 6u) == 6u) {
            fuzz_applied(r, nf, &rt, ready);
        }
        latched = rt.fault_rc;
        if (ctl & 1u) {
            const double prev[6] = {(double)x[0], (double)x[1], (double)x[2], (double)x[3], (double)x[4], (double)x[5]};
            rd_reals(r, x, 6, prev, DX_SCALE);
        } else {
            rd_reals(r, x, 6, X_NOM, X_SCALE);
        }
        src = vsa2_step(&rt, null_arg(nf, 2) ? NULL : x, tau);
        FZ_CHECK(code_ok(src, 1));
        FZ_CHECK(all_finite(tau, 2));
        if (!ready || null_arg(nf, 2)) {
            FZ_CHECK(src == VSA2_E_RANGE && all_zero(tau, 2)); /* misuse first */
        }
        if (ready && !null_arg(nf, 2)) {
            FZ_CHECK(fabs((double)tau[0]) <= (double)cfg.tau_max && fabs((double)tau[1]) <= (double)cfg.tau_max);
            FZ_CHECK((src == VSA2_OK) == (rt.mode != VSA2_MODE_FAULT));
            if (mode_before == VSA2_MODE_FAULT) {
                FZ_CHECK(src == latched);
            } else {
                FZ_CHECK(precedence_ok(src, !all_finite(x, 6)));
            }
            if (src != VSA2_OK && (!all_finite(x, 6) || rt.fault_rc == VSA2_E_NONFINITE || cfg.safe_damping == 0)) {
                FZ_CHECK(all_zero(tau, 2)); /* rates unknown or damping off: zero torque */
            }
            /* The reaction follows a detection, and only when it is enabled. */
            FZ_CHECK(rt.mode != VSA2_MODE_REACT || (rt.detected && cfg.reaction_enabled));
            FZ_CHECK(!(rt.faults & VSA2_FAULT_LIMITED) || cfg.law == VSA2_LAW_ROBUST);
        }
        check_telemetry(&rt, ready);
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader r;
    uint8_t which = 0, nf = 0;
    r.p = data;
    r.n = size;
    (void)rd_byte(&r, &which);
    (void)rd_byte(&r, &nf);
    if (which >= 192u) { /* the robust law: 192 = 16 * 12 keeps the programs of bytes below as they were */
        if (which % 2u == 0u) {
            fuzz_robust(&r, nf);
        } else {
            fuzz_runtime(&r, nf, 1);
        }
        return 0;
    }
    switch (which % 12u) {
    case 0:
        fuzz_outputs(&r, nf);
        break;
    case 1:
    case 2:
    case 3:
    case 4:
        fuzz_law(&r, nf, (which % 12u) >= 3, (which % 12u) % 2 == 0);
        break;
    case 5:
    case 6:
    case 7:
        fuzz_small(&r, nf, (int)(which % 12u) - 5);
        break;
    case 8:
        fuzz_reference(&r, nf);
        break;
    case 9:
        fuzz_observer(&r, nf);
        break;
    default:
        fuzz_runtime(&r, nf, 0);
        break;
    }
    return 0;
}
