/*
 * The parts of the control step that are not the generated kernel, written once for every
 * peer (CasADi, SymPy, and vsa2gen's own kernels for the kernel-only row), so that the
 * comparison is about the kernels. They mirror vsa2gen's template code (templates/vsa2.c.jinja):
 * the row-scaled 2x2 solve with the singularity test |det| < 1e-4 and the exactly discretised
 * momentum observer (15). Included by bench/variant_impl.h after bench_real is defined.
 */
#ifndef BENCH_PEER_GLUE_H
#define BENCH_PEER_GLUE_H

#ifdef BENCH_SINGLE
#define BENCH_R(x) x##f
#define BENCH_FABS fabsf
#define BENCH_EXP expf
#define BENCH_EXPM1 expm1f
#else
#define BENCH_R(x) x
#define BENCH_FABS fabs
#define BENCH_EXP exp
#define BENCH_EXPM1 expm1
#endif

#define BENCH_E_SINGULAR (-3)
#define BENCH_E_RANGE (-2)

typedef struct {
    bench_real dt, alpha, gain, p_prev, h_prev, r;
} bench_peer_observer;

static bench_real bench_max_abs(bench_real a, bench_real b)
{
    a = BENCH_FABS(a);
    b = BENCH_FABS(b);
    return a > b ? a : b;
}

/* The checks vsa2gen's API makes on its success path (templates/vsa2.c.jinja), so that every
 * row implements the same documented behaviour and the comparison is about the kernels:
 * parameters finite and in range, the static deflection bound |phi_i| < pi, the kernel's
 * domain margins, the row-scaled solve with its singularity test, finite results. */
static int bench_peer_params_ok(const bench_real p[8])
{
    return (p[0] * BENCH_R(0.0) + p[1] * BENCH_R(0.0) + p[2] * BENCH_R(0.0) + p[3] * BENCH_R(0.0) +
            p[4] * BENCH_R(0.0) + p[5] * BENCH_R(0.0) + p[6] * BENCH_R(0.0) + p[7] * BENCH_R(0.0) == BENCH_R(0.0)) &
           (p[0] > BENCH_R(1.0)) & (p[1] > BENCH_R(0.0)) & (p[2] > BENCH_R(0.0)) & (p[3] > BENCH_R(0.0)) &
           (p[4] >= BENCH_R(0.0)) & (p[5] > BENCH_R(0.0)) & (p[6] >= BENCH_R(0.0));
}

static int bench_peer_deflections_ok(const bench_real x[6])
{
    return BENCH_FABS(x[0] - x[2]) < BENCH_R(3.141592653589793) && BENCH_FABS(x[1] - x[2]) < BENCH_R(3.141592653589793);
}

static int bench_peer_finish(const bench_real A[4], const bench_real w[2], const bench_real margin[2],
                             const bench_real ph[2], bench_real tau[2])
{
    const bench_real s0 = bench_max_abs(A[0], A[1]);
    const bench_real s1 = bench_max_abs(A[2], A[3]);
    bench_real i0, i1, a00, a01, a10, a11, det, idet;
    if (!(margin[0] > BENCH_R(0.0) && margin[1] > BENCH_R(0.0))) {
        return BENCH_E_RANGE;
    }
    if (!(s0 > BENCH_R(0.0)) || !(s1 > BENCH_R(0.0))) {
        return BENCH_E_SINGULAR;
    }
    i0 = BENCH_R(1.0) / s0;
    i1 = BENCH_R(1.0) / s1;
    a00 = A[0] * i0;
    a01 = A[1] * i0;
    a10 = A[2] * i1;
    a11 = A[3] * i1;
    det = a00 * a11 - a01 * a10;
    if (!(BENCH_FABS(det) >= BENCH_R(1e-4))) {
        return BENCH_E_SINGULAR;
    }
#ifdef BENCH_PEER_SOLVES
    (void)idet;
    tau[0] = w[0];
    tau[1] = w[1];
#else
    idet = BENCH_R(1.0) / det;
    tau[0] = (a11 * (w[0] * i0) - a01 * (w[1] * i1)) * idet;
    tau[1] = (a00 * (w[1] * i1) - a10 * (w[0] * i0)) * idet;
#endif
    return (tau[0] * BENCH_R(0.0) + tau[1] * BENCH_R(0.0) + ph[0] * BENCH_R(0.0) + ph[1] * BENCH_R(0.0) ==
            BENCH_R(0.0)) ? 0 : BENCH_E_RANGE;
}

static int bench_peer_observer_init(bench_peer_observer *o, bench_real kI, bench_real dt, const bench_real ph[2])
{
    o->dt = dt;
    o->gain = -BENCH_EXPM1(-kI * dt) / dt;
    o->alpha = BENCH_EXP(-kI * dt);
    o->p_prev = ph[0];
    o->h_prev = ph[1];
    o->r = BENCH_R(0.0);
    return (isfinite(o->gain) && isfinite(ph[0]) && isfinite(ph[1])) ? 0 : BENCH_E_RANGE;
}

/* ph = {p_sum, h} at the new sample, tau = torques applied during the sample. */
static int bench_peer_observer_update(bench_peer_observer *o, const bench_real ph[2], const bench_real tau[2],
                                      bench_real *r)
{
    const bench_real u = (ph[0] - o->p_prev) - o->dt * (tau[0] + tau[1]) + BENCH_R(0.5) * o->dt * (ph[1] + o->h_prev);
    const bench_real r_new = o->alpha * o->r + o->gain * u;
    if (!isfinite(r_new)) {
        return BENCH_E_RANGE;
    }
    o->p_prev = ph[0];
    o->h_prev = ph[1];
    o->r = r_new;
    *r = r_new;
    return 0;
}

#endif /* BENCH_PEER_GLUE_H */
