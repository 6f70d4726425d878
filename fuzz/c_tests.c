/*
 * C test cases of the generated library and the runtime, for sanitizer builds
 * (`make check-c` compiles this with -fsanitize=address,undefined in both precisions).
 * Each case checks against an independent expectation: a closed form, a symmetry, a finite
 * difference, the linear system the laws solve, the observer's closed-form response, or a
 * documented error contract. Exit status = number of failed checks.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "plant.h"
#include "vsa2.h"
#include "vsa2_runtime.h"

#ifdef VSA2_SINGLE_PRECISION
#define TOL 2e-3 /* relative, float kernels of ~500 operations */
#define FD_H 1e-2
#else
#define TOL 1e-9
#define FD_H 1e-5
#endif

static int failures;

#define EXPECT(cond)                                                                       \
    do {                                                                                   \
        if (!(cond)) {                                                                     \
            ++failures;                                                                    \
            fprintf(stderr, "c_tests:%d: expected %s\n", __LINE__, #cond);                 \
        }                                                                                  \
    } while (0)

static int close_to(double a, double b, double rel, double abs_floor)
{
    return fabs(a - b) <= rel * fabs(b) + abs_floor;
}

static int zeros(const vsa2_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (v[i] != (vsa2_real)0) {
            return 0;
        }
    }
    return 1;
}

static const vsa2_params PAPER = VSA2_PARAMS_PAPER;

/* beta(phi) in double by the reference plant (vsa2gen/sim/plant.c), whose spring is CasADi's
 * own differentiation of the geometry, not the library's kernels; NAN if it fails. */
static double beta(double phi)
{
    const double geom[4] = {1.75, 0, 0, 0}; /* the paper's R/L */
    double out[5];
    return vsa2_plant_springs(geom, 1.0, 1, &phi, out) == 0 ? out[0] : (double)NAN;
}

/* phi_max of the paper's geometry by the reference plant; NAN if it fails. */
static double plant_phi_max(void)
{
    const double geom[4] = {1.75, 0, 0, 0};
    double pm;
    int n;
    return vsa2_plant_phi_max(geom, &pm, &n) == 0 ? pm : (double)NAN;
}

static void test_geometry(void)
{
    vsa2_real pm, s[5], sm[5], sp[5];
    const double phi = 0.7;
    EXPECT(vsa2_phi_max(&PAPER, &pm) == VSA2_OK);
    EXPECT(close_to((double)pm, plant_phi_max(), TOL, 0));
    /* beta'(0) = rho/2 - 1/2, so sigma(0) = k (rho/2 - 1/2)^2. */
    EXPECT(vsa2_spring(&PAPER, 1, 0, s) == VSA2_OK);
    EXPECT(s[0] == 0 && s[1] == 0);
    EXPECT(close_to((double)s[2], 500 * 0.375 * 0.375, TOL, 0));
    {
        /* Each side has its own spring constant: side 2 of k2 = 400. */
        vsa2_params p = PAPER;
        p.k2 = 400;
        EXPECT(vsa2_spring(&p, 2, 0, s) == VSA2_OK && close_to((double)s[2], 400 * 0.375 * 0.375, TOL, 0));
        EXPECT(vsa2_spring(&p, 1, 0, s) == VSA2_OK && close_to((double)s[2], 500 * 0.375 * 0.375, TOL, 0));
        EXPECT(vsa2_spring(&p, 3, 0, s) == VSA2_E_RANGE && zeros(s, 5));
        EXPECT(vsa2_spring(&p, 0, 0, s) == VSA2_E_RANGE && zeros(s, 5));
    }
    /* beta odd, T odd, sigma even, sigma' odd. */
    EXPECT(vsa2_spring(&PAPER, 1, (vsa2_real)phi, sp) == VSA2_OK && vsa2_spring(&PAPER, 1, (vsa2_real)-phi, sm) == VSA2_OK);
    EXPECT(close_to((double)sp[0], beta(phi), TOL, 0));
    EXPECT(sp[0] == -sm[0] && sp[1] == -sm[1] && sp[2] == sm[2] && sp[3] == -sm[3]);
    /* sigma = dT/dphi and sigma' = dsigma/dphi by central differences. */
    EXPECT(vsa2_spring(&PAPER, 1, (vsa2_real)(phi + FD_H), sp) == VSA2_OK &&
           vsa2_spring(&PAPER, 1, (vsa2_real)(phi - FD_H), sm) == VSA2_OK && vsa2_spring(&PAPER, 1, (vsa2_real)phi, s) == VSA2_OK);
    EXPECT(close_to(((double)sp[1] - (double)sm[1]) / (2 * FD_H), (double)s[2], 50 * TOL, 0));
    EXPECT(close_to(((double)sp[2] - (double)sm[2]) / (2 * FD_H), (double)s[3], 50 * TOL, 0));
    /* Outside the domain and non-finite inputs: documented codes, zeroed outputs. */
    EXPECT(vsa2_spring(&PAPER, 1, (vsa2_real)1.3, s) == VSA2_E_RANGE && zeros(s, 5));
    EXPECT(vsa2_spring(&PAPER, 2, (vsa2_real)NAN, s) == VSA2_E_NONFINITE && zeros(s, 5));
    EXPECT(vsa2_spring(NULL, 1, 0, s) == VSA2_E_RANGE && zeros(s, 5));
}

/* Antagonistic state with preload 0.9 rad at q, some velocities. */
static void state(vsa2_real x[6], double q)
{
    x[0] = (vsa2_real)(q + 0.9);
    x[1] = (vsa2_real)(q - 0.8);
    x[2] = (vsa2_real)q;
    x[3] = (vsa2_real)0.3;
    x[4] = (vsa2_real)-0.2;
    x[5] = (vsa2_real)0.5;
}

static void test_outputs_and_laws(void)
{
    static const vsa2_real kq[4] = {360000, 60000, 3700, 100}, ks[2] = {900, 60}, kr[3] = {220110, 14101, 220};
    static const vsa2_real qd[5] = {(vsa2_real)0.4, 1, 2, -3, 4}, sd[3] = {2500, -100, 50};
    vsa2_real x[6], y[6], b[2], A[4], s1[5], s2[5], tau[2], aux[5];
    double v[2], lhs0, lhs1;
    const vsa2_real kR = 2e5f, r = (vsa2_real)1.5;
    int i;
    state(x, 0.5);
    EXPECT(vsa2_outputs(&PAPER, x, y, b, A) == VSA2_OK);
    EXPECT(vsa2_spring(&PAPER, 1, x[0] - x[2], s1) == VSA2_OK && vsa2_spring(&PAPER, 2, x[1] - x[2], s2) == VSA2_OK);
    /* Model (6): M ddq = 2 (T1 + T2) - Dq dq - mgd sin q; sigma = 2 (sigma1 + sigma2). */
    EXPECT(y[0] == x[2] && y[1] == x[5]);
    EXPECT(close_to((double)y[2], (2 * ((double)s1[1] + (double)s2[1]) - 100 * (double)x[5] - 14.715 * sin((double)x[2])) / 0.1,
                    TOL, 1e-3));
    EXPECT(close_to((double)y[4], 2 * ((double)s1[2] + (double)s2[2]), TOL, 0));
    /* docs/errata.md: A = [[2 s1/(M B), 2 s2/(M B)], [2 s1'/B, 2 s2'/B]]. */
    EXPECT(close_to((double)A[0], 2 * (double)s1[2] / (0.1 * 7.3), TOL, 0));
    EXPECT(close_to((double)A[3], 2 * (double)s2[3] / 7.3, TOL, 0));
    /* Tracking law: b + A tau equals the linear design (13). */
    EXPECT(vsa2_track(&PAPER, kq, ks, x, qd, sd, tau) == VSA2_OK);
    v[0] = (double)qd[4];
    for (i = 0; i < 4; ++i) {
        v[0] -= (double)kq[i] * ((double)y[i] - (double)qd[i]);
    }
    v[1] = (double)sd[2] - (double)ks[1] * ((double)y[5] - (double)sd[1]) - (double)ks[0] * ((double)y[4] - (double)sd[0]);
    lhs0 = (double)b[0] + (double)A[0] * (double)tau[0] + (double)A[1] * (double)tau[1];
    lhs1 = (double)b[1] + (double)A[2] * (double)tau[0] + (double)A[3] * (double)tau[1];
    EXPECT(close_to(lhs0, v[0], 5 * TOL, 5 * TOL * fabs((double)A[0] * (double)tau[0])));
    EXPECT(close_to(lhs1, v[1], 5 * TOL, 5 * TOL * fabs((double)A[2] * (double)tau[0])));
    /* The aux variant returns the same torques and the model terms it documents. */
    {
        vsa2_real tau2[2];
        EXPECT(vsa2_track_aux(&PAPER, kq, ks, x, qd, sd, tau2, aux) == VSA2_OK);
        EXPECT(tau2[0] == tau[0] && tau2[1] == tau[1]);
        EXPECT(close_to((double)aux[0], 7.3 * ((double)x[3] + (double)x[4]) + 0.1 * (double)x[5], TOL, 0));
        EXPECT(close_to((double)aux[2], (double)s1[1], TOL, 0) && close_to((double)aux[4], (double)y[2], TOL, 1e-3));
    }
    /* Reaction law (17): v1 = -kq3 d3q - kq2 ddq - kq1 dq + kR r. */
    EXPECT(vsa2_react(&PAPER, kr, kR, ks, x, r, sd, tau) == VSA2_OK);
    v[0] = -(double)kr[2] * (double)y[3] - (double)kr[1] * (double)y[2] - (double)kr[0] * (double)y[1] + (double)kR * (double)r;
    lhs0 = (double)b[0] + (double)A[0] * (double)tau[0] + (double)A[1] * (double)tau[1];
    EXPECT(close_to(lhs0, v[0], 5 * TOL, 5 * TOL * fabs((double)A[0] * (double)tau[0])));
    /* Singular line theta1 = theta2, range and non-finite: documented codes, zeroed torques. */
    x[1] = x[0];
    EXPECT(vsa2_track(&PAPER, kq, ks, x, qd, sd, tau) == VSA2_E_SINGULAR && zeros(tau, 2));
    state(x, 0.5);
    x[0] = (vsa2_real)(0.5 + 1.25);
    EXPECT(vsa2_react(&PAPER, kr, kR, ks, x, r, sd, tau) == VSA2_E_RANGE && zeros(tau, 2));
    state(x, 0.5);
    x[4] = (vsa2_real)INFINITY;
    EXPECT(vsa2_outputs(&PAPER, x, y, b, A) == VSA2_E_NONFINITE && zeros(y, 6) && zeros(b, 2) && zeros(A, 4));
    EXPECT(vsa2_track_aux(&PAPER, kq, ks, x, qd, sd, tau, aux) == VSA2_E_NONFINITE && zeros(tau, 2) && zeros(aux, 5));
}

static void test_reference(void)
{
    const vsa2_refparams rp = {(vsa2_real)0.1, (vsa2_real)1.5707963, 4, (vsa2_real)2.5, 3000, 1000};
    vsa2_real qd[5], sd[3], qp[5], sp[5], qm[5], sm[5];
    const double h = 1e-3;
    /* At t_mid: s = 1/2, q_d = q_init + q_amp/2, sigma_d = sigma_init - sigma_drop (4 s(1-s) = 1). */
    EXPECT(vsa2_reference(&rp, (vsa2_real)2.5, qd, sd) == VSA2_OK);
    EXPECT(close_to((double)qd[0], 0.1 + 1.5707963 / 2, TOL, 0));
    EXPECT(close_to((double)sd[0], 2000, TOL, 0));
    /* Derivatives by central differences. */
    EXPECT(vsa2_reference(&rp, (vsa2_real)(2.0 + h), qp, sp) == VSA2_OK &&
           vsa2_reference(&rp, (vsa2_real)(2.0 - h), qm, sm) == VSA2_OK && vsa2_reference(&rp, (vsa2_real)2.0, qd, sd) == VSA2_OK);
    EXPECT(close_to(((double)qp[0] - (double)qm[0]) / (2 * h), (double)qd[1], 1e-3, 1e-3));
    EXPECT(close_to(((double)sp[0] - (double)sm[0]) / (2 * h), (double)sd[1], 1e-3, 1e-1));
    EXPECT(vsa2_reference(&rp, (vsa2_real)NAN, qd, sd) == VSA2_E_NONFINITE && zeros(qd, 5) && zeros(sd, 3));
}

/* With the state held at a symmetric rest (mgd = 0: no gravity), the holding torques 2 T(phi_i)
 * sum to zero; extra torques d1 + d2 that do not move the state read as a collision torque
 * -(d1 + d2), which the residual approaches as r_k = -(d1 + d2) (1 - alpha^k). */
static void test_observer(void)
{
    vsa2_params p = PAPER;
    vsa2_observer o, before;
    vsa2_real x[6] = {(vsa2_real)0.9, (vsa2_real)-0.9, 0, 0, 0, 0}, s[5], tau[2], r = 1;
    const vsa2_real kI = 1000, dt = (vsa2_real)1e-4;
    const double alpha = exp(-1000 * 1e-4);
    int k;
    p.mgd = 0;
    EXPECT(vsa2_spring(&p, 1, x[0], s) == VSA2_OK);
    EXPECT(vsa2_observer_init(&o, &p, kI, dt, x) == VSA2_OK);
    tau[0] = 2 * s[1] + (vsa2_real)3.0;
    tau[1] = -2 * s[1] + (vsa2_real)2.0;
    for (k = 1; k <= 20; ++k) {
        EXPECT(vsa2_observer_step(&o, x, tau, &r) == VSA2_OK);
    }
    EXPECT(close_to((double)r, -5.0 * (1 - pow(alpha, 20)), 3 * TOL, 1e-4));
    /* Errors leave the observer unchanged and write r = 0. */
    memcpy(&before, &o, sizeof o);
    x[3] = (vsa2_real)NAN;
    EXPECT(vsa2_observer_step(&o, x, tau, &r) == VSA2_E_NONFINITE && r == 0 && memcmp(&before, &o, sizeof o) == 0);
    EXPECT(vsa2_observer_init(&o, &p, -1, dt, x) != VSA2_OK && o.ready == 0u);
    EXPECT(vsa2_observer_step(&o, x, tau, &r) == VSA2_E_RANGE && r == 0);
}

/* The documented defaults at 10 kHz (vsa2gen/runtime_spec.py, via vsa2_runtime_config_default). */
static vsa2_runtime_config default_config(void)
{
    vsa2_runtime_config c;
    EXPECT(vsa2_runtime_config_default(&c, (vsa2_real)1e-4) == VSA2_OK);
    return c;
}

/* Runs a fresh runtime for one step at x_ok (at rest), then one at x_bad; expects the fatal code
 * `want`, zero torques (the safe output of motors at rest), mode FAULT, the fault bit, and the code latched on the next (valid) step. */
static void expect_fault(const vsa2_real x_ok[6], const vsa2_real x_bad[6], int want, unsigned int bit)
{
    vsa2_runtime_config c = default_config();
    vsa2_runtime rt;
    vsa2_real tau[2];
    EXPECT(vsa2_runtime_init(&rt, &c, x_ok) == VSA2_OK);
    EXPECT(vsa2_step(&rt, x_ok, tau) == VSA2_OK);
    EXPECT(vsa2_step(&rt, x_bad, tau) == want && zeros(tau, 2));
    EXPECT(rt.mode == VSA2_MODE_FAULT && (rt.faults & bit) != 0u);
    EXPECT(vsa2_step(&rt, x_ok, tau) == want && zeros(tau, 2));
}

static void test_runtime(void)
{
    vsa2_runtime_config c = default_config();
    vsa2_runtime rt;
    vsa2_telemetry tm;
    vsa2_real x0[6] = {(vsa2_real)0.95, (vsa2_real)-0.95, 0, 0, 0, 0}, x[6], tau[2];
    int field = -1, k;
    EXPECT(vsa2_runtime_config_check(&c, &field) == VSA2_OK && field == VSA2_CFG_OK);
    c.phi_guard = 2; /* beyond phi_max */
    EXPECT(vsa2_runtime_config_check(&c, &field) == VSA2_E_RANGE && field == VSA2_CFG_PHI_GUARD);
    c = default_config();
    EXPECT(vsa2_runtime_init(&rt, &c, x0) == VSA2_OK);
    for (k = 0; k < 10; ++k) {
        EXPECT(vsa2_step(&rt, x0, tau) == VSA2_OK);
        EXPECT(isfinite(tau[0]) && isfinite(tau[1]) && fabs((double)tau[0]) <= 2000 && fabs((double)tau[1]) <= 2000);
    }
    EXPECT(vsa2_runtime_telemetry(&rt, &tm) == VSA2_OK && tm.mode == VSA2_MODE_TRACK && tm.steps == 10ul);
    EXPECT(close_to((double)tm.t, 9e-4, 1e-5, 0));
    /* Fault behaviour: NaN, out of range, singular side. */
    memcpy(x, x0, sizeof x);
    x[5] = (vsa2_real)NAN;
    expect_fault(x0, x, VSA2_E_NONFINITE, VSA2_FAULT_NONFINITE);
    memcpy(x, x0, sizeof x);
    x[0] = (vsa2_real)1.3;
    expect_fault(x0, x, VSA2_E_RANGE, VSA2_FAULT_RANGE);
    memcpy(x, x0, sizeof x);
    x[0] = x[1];
    expect_fault(x0, x, VSA2_E_SINGULAR, VSA2_FAULT_SINGULAR);
    /* Torque limit: the holding torques 2 T(0.95) exceed a limit of 10, so the output saturates. */
    c.tau_max = 10;
    EXPECT(vsa2_runtime_init(&rt, &c, x0) == VSA2_OK);
    EXPECT(vsa2_step(&rt, x0, tau) == VSA2_OK);
    EXPECT(fabs((double)tau[0]) == 10 && fabs((double)tau[1]) == 10 && (rt.faults & VSA2_FAULT_SATURATED) != 0u);
    /* Uninitialised or NULL: VSA2_E_RANGE, zero torques, zeroed telemetry. */
    memset(&rt, 0, sizeof rt);
    EXPECT(vsa2_step(&rt, x0, tau) == VSA2_E_RANGE && zeros(tau, 2));
    EXPECT(vsa2_step(NULL, x0, tau) == VSA2_E_RANGE && zeros(tau, 2));
    EXPECT(vsa2_runtime_telemetry(&rt, &tm) == VSA2_E_RANGE && tm.steps == 0ul && tm.r == 0);
}

int main(void)
{
    test_geometry();
    test_outputs_and_laws();
    test_reference();
    test_observer();
    test_runtime();
    printf("c_tests (%s): %d failed checks\n", sizeof(vsa2_real) == 4 ? "float" : "double", failures);
    return failures;
}
