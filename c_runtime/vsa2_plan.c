/*
 * vsa2 online reference generator (hand-written). See vsa2_plan.h for the API and
 * docs/runtime.md ("Commands") for the design and its measured properties.
 *
 * A part of vsa2_runtime.c, which includes it (one translation unit, so that the step's evaluation
 * can inline into vsa2_step; GCC 12 -O2 calls it, pl_step); it also compiles alone, for a firmware that wants only the generator
 * (and for tests/test_plan.py). Builds that take every source of c_runtime/ leave it out: it is in the runtime.
 *
 * Planning builds a list of (duration, snap) pieces, nested by order:
 *   pl_l2  acceleration change (a0, j0) -> (a1, 0)      closed form
 *   pl_l3  velocity change (v0, a0, j0) -> (v1, 0, 0)    peak acceleration by pl_root
 *   pl_l4  position (q0, v0, a0, j0) -> (0, 0, 0, 0)     cruise velocity by pl_root
 * and integrates it once into the segments' start states; the step only evaluates them.
 */
#include <math.h>

#define VSA2_INTERNAL /* vsa2_all_finite */
#include "vsa2_plan.h"

#ifdef VSA2_SINGLE_PRECISION
#define PL_SQRT sqrtf
#define PL_POW powf
#define PL_FABS fabsf
#define PL_CEIL ceilf
#define PL_FLOOR floorf
#define PL_FMA fmaf
#define PL_EPS VSA2_R(1.1920929e-7)
#else
#define PL_SQRT sqrt
#define PL_POW pow
#define PL_FABS fabs
#define PL_CEIL ceil
#define PL_FLOOR floor
#define PL_FMA fma
#define PL_EPS VSA2_R(2.220446049250313e-16)
#endif

#define PL_READY 0x56534150u /* "VSAP": marks a plan accepted by vsa2_plan_init */
#define PL_NSEG 16           /* position segments (vsa2_plan.x); level 4 uses at most 15 */
#define PL_NSIG 3            /* stiffness segments (vsa2_plan.xs) */
/* Iterations per root search: the safeguarded Illinois halves the bracket at least every two steps,
 * so 2 x 64 reach an ulp of any bracket in double; typical is far less (rest to rest at most 26 in
 * all, a re-plan from a moving state a few hundred over its nested searches). */
#define PL_ITER_MAX 140

/* A plan under construction: durations [s] and the constant highest derivative of each piece.
 * A hold (a piece of constant jerk, acceleration or velocity) also carries the exact state it
 * holds (lvl 2: d3q = hv; 3: ddq = hv, d3q = 0; 4: dq = hv, ddq = d3q = 0), which the integration
 * restores at its start: a long hold then does not integrate the rounding left by the ramps before
 * it (in float a cruise of 758 s turned a residual ddq of 4e-8 into 1.2e-2 rad at the goal). */
typedef struct {
    vsa2_real T[PL_NSEG], s[PL_NSEG], hv[PL_NSEG];
    unsigned char lvl[PL_NSEG];
    int n;
} pl_list;

static void pl_push_hold(pl_list *l, vsa2_real T, vsa2_real s, int lvl, vsa2_real hv)
{
    /* Zero-length pieces are dropped; a NaN duration is kept (T > 0 is false for it otherwise),
     * so that the finiteness check of the finished plan sees it. */
    if ((T > VSA2_R(0.0) || T != T) && l->n < PL_NSEG) {
        l->T[l->n] = T;
        l->s[l->n] = s;
        l->lvl[l->n] = (unsigned char)lvl;
        l->hv[l->n] = hv;
        l->n += 1;
    }
}

static void pl_push(pl_list *l, vsa2_real T, vsa2_real s)
{
    pl_push_hold(l, T, s, 0, VSA2_R(0.0));
}

/* The state a hold piece starts from exactly (velocities in the frame moving at dv0). */
static void pl_anchor(vsa2_real x[4], const pl_list *l, int i, vsa2_real dv0)
{
    switch (l->lvl[i]) {
    case 4:
        x[1] = l->hv[i] + dv0;
        x[2] = x[3] = VSA2_R(0.0);
        break;
    case 3:
        x[2] = l->hv[i];
        x[3] = VSA2_R(0.0);
        break;
    case 2:
        x[3] = l->hv[i];
        break;
    default:
        break;
    }
}

/* One segment of constant snap s from (q0, v0, a0, j0) = x at elapsed time tau, written as the
 * trapezoid rule with its end correction, exact for these polynomials (Euler-Maclaurin: the next
 * term holds d3q's change, 0 at constant snap) and cheaper than Horner (no 1/6, 1/24 constants):
 *   j = j0 + s tau, a = a0 + tau/2 (j0 + j), v = v0 + tau/2 (a0 + a) - tau^2/12 (j - j0),
 *   q = q0 + tau/2 (v0 + v) - tau^2/12 (a - a0).
 * The plan's integration uses it too, so a segment starts where its predecessor ends as the step
 * computes it. */
static inline void pl_poly(const vsa2_real x[4], vsa2_real s, vsa2_real tau, vsa2_real y[4])
{
    const vsa2_real u = tau * s, h = VSA2_R(0.5) * tau, w = tau * tau * (VSA2_R(1.0) / VSA2_R(12.0));
    const vsa2_real j = x[3] + u, a = x[2] + h * (x[3] + j);
    const vsa2_real v = x[1] + h * (x[2] + a) - w * u;
    y[0] = x[0] + h * (x[1] + v) - w * (a - x[2]);
    y[1] = v;
    y[2] = a;
    y[3] = j;
}

static void pl_advance(vsa2_real x[4], vsa2_real T, vsa2_real s)
{
    vsa2_real y[4];
    pl_poly(x, s, T, y);
    x[0] = y[0];
    x[1] = y[1];
    x[2] = y[2];
    x[3] = y[3];
}

/* x advanced through the pieces of l (velocity anchors offset by dv0: the frame's velocity). */
static void pl_integrate(vsa2_real x[4], const pl_list *l, vsa2_real dv0)
{
    int i;
    for (i = 0; i < l->n; ++i) {
        pl_anchor(x, l, i, dv0);
        pl_advance(x, l->T[i], l->s[i]);
    }
}

/* Level 2, the second-order time-optimal transfer (x, dx) = (a0, j0) -> (a1, 0) under |dx| <= J,
 * |ddx| <= S: ramp dx to a peak jp at +-S, hold jp (only when |jp| reaches J), ramp back to 0.
 * Its side d is where a1 lies from a0 + j0 |j0| / (2 S), the value reached by bringing j0 to 0
 * fastest; then jp^2 = (2 d S (a1 - a0) + j0^2) / 2. Also the stiffness plan (x = sigma). */
static void pl_l2(pl_list *l, vsa2_real a0, vsa2_real j0, vsa2_real a1, vsa2_real J, vsa2_real S)
{
    const vsa2_real d = a1 >= a0 + j0 * PL_FABS(j0) / (VSA2_R(2.0) * S) ? VSA2_R(1.0) : VSA2_R(-1.0);
    vsa2_real jp2 = VSA2_R(0.5) * (VSA2_R(2.0) * d * S * (a1 - a0) + j0 * j0);
    vsa2_real jp, th = VSA2_R(0.0);
    jp = PL_SQRT(jp2 > VSA2_R(0.0) ? jp2 : VSA2_R(0.0));
    if (jp > J) {
        jp = J;
        th = (d * (a1 - a0) - (VSA2_R(2.0) * J * J - j0 * j0) / (VSA2_R(2.0) * S)) / J;
    }
    jp *= d;
    pl_push(l, PL_FABS(jp - j0) / S, jp >= j0 ? S : -S);
    pl_push_hold(l, th, VSA2_R(0.0), 2, jp);
    pl_push(l, PL_FABS(jp) / S, -d * S);
}

/* The largest |ddq| of a rest-to-rest velocity change by D >= 0 ((0, 0) -> ap -> (0, 0) in
 * acceleration, no hold): D = ap T(ap), T(ap) = 2 sqrt(ap/S) while ap <= J^2/S (jerk triangles),
 * J/S + ap/J beyond, each acceleration ramp being point-symmetric. *hold gets the time at a_max
 * when even ap = a_max is not enough. */
static vsa2_real pl_rest_peak(vsa2_real D, vsa2_real A, vsa2_real J, vsa2_real S, vsa2_real *hold)
{
    const vsa2_real aj = J * J / S;
    const vsa2_real dA = A * (A <= aj ? VSA2_R(2.0) * PL_SQRT(A / S) : J / S + A / J);
    *hold = VSA2_R(0.0);
    if (D >= dA) {
        *hold = (D - dA) / A;
        return A;
    }
    if (D <= VSA2_R(2.0) * aj * J / S) {
        /* ap^3 = D^2 S / 4 (pow, not cbrt: the firmware links a fixed set of libm functions) */
        return PL_POW(VSA2_R(0.25) * D * D * S, VSA2_R(1.0) / VSA2_R(3.0));
    }
    /* ap^2 / J + ap J / S = D; here 4 D / J > 8 (J/S)^2: no cancellation. */
    return VSA2_R(0.5) * J * (PL_SQRT(J * J / (S * S) + VSA2_R(4.0) * D / J) - J / S);
}

/* A bracketing root of f on [a, b] with f(a), f(b) of opposite signs: regula falsi with the
 * Illinois modification (an end kept twice has its value halved), superlinear on smooth f, never
 * leaves the bracket; safeguarded by bisection: a step that did not halve the bracket since the one
 * before it is followed by a midpoint (f can have a square-root kink where the level below changes
 * its side: there Illinois alone stalled at 40 iterations 4e-5 off, a velocity overshoot). So the
 * bracket at least halves every two steps. Stops at |f| <= ftol, a bracket of a few ulps, or
 * PL_ITER_MAX iterations. */
typedef vsa2_real (*pl_fn)(const void *ctx, vsa2_real x);

static vsa2_real pl_root(pl_fn f, const void *ctx, vsa2_real a, vsa2_real fa, vsa2_real b, vsa2_real fb,
                         vsa2_real ftol, int *iters)
{
    vsa2_real c = a, w_old = PL_FABS(b - a);
    int side = 0, it;
    for (it = 0; it < PL_ITER_MAX; ++it) {
        const vsa2_real w = PL_FABS(b - a);
        if ((it & 1) && w > VSA2_R(0.5) * w_old) {
            c = VSA2_R(0.5) * (a + b); /* the secant made too little progress: bisect */
        } else {
            c = (fa * b - fb * a) / (fa - fb);
            if (!(c > (a < b ? a : b) && c < (a < b ? b : a))) {
                c = VSA2_R(0.5) * (a + b); /* rounding put it on an end (or fa == fb) */
            }
        }
        if (it & 1) {
            w_old = w;
        }
        const vsa2_real fc = f(ctx, c);
        *iters += 1;
        if (PL_FABS(fc) <= ftol || PL_FABS(b - a) <= VSA2_R(4.0) * PL_EPS * PL_FABS(c)) {
            break;
        }
        if ((fc > VSA2_R(0.0)) == (fb > VSA2_R(0.0))) {
            b = c;
            fb = fc;
            if (side == -1) {
                fa *= VSA2_R(0.5);
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if (side == 1) {
                fb *= VSA2_R(0.5);
            }
            side = 1;
        }
    }
    return c;
}

typedef struct {
    vsa2_real A, J, S;
} pl_lim;

typedef struct {
    const pl_lim *L;
    vsa2_real v0, a0, j0, v1;
} pl_l3_ctx;

/* Level 3 residual: the velocity reached by the acceleration change to ap and back to 0, minus v1. */
static vsa2_real pl_l3_f(const void *ctx, vsa2_real ap)
{
    const pl_l3_ctx *c = (const pl_l3_ctx *)ctx;
    vsa2_real x[4];
    pl_list l;
    l.n = 0;
    x[0] = VSA2_R(0.0);
    x[1] = c->v0;
    x[2] = c->a0;
    x[3] = c->j0;
    pl_l2(&l, c->a0, c->j0, ap, c->L->J, c->L->S);
    pl_l2(&l, ap, VSA2_R(0.0), VSA2_R(0.0), c->L->J, c->L->S);
    pl_integrate(x, &l, VSA2_R(0.0));
    return x[1] - c->v1;
}

/* Level 3: velocity change from (v0, a0, j0) = x[1..3] to (v1, 0, 0): acceleration change to a peak
 * ap, hold it for th >= 0, acceleration change to 0. From rest in acceleration (a0 = j0 = 0) ap is
 * closed form; otherwise the side comes from the velocity reached by bringing (a0, j0) to rest
 * fastest and ap from pl_root on [0, +-a_max] (th = 0), or |ap| = a_max with th > 0. */
static void pl_l3(pl_list *l, const vsa2_real x[4], vsa2_real v1, const pl_lim *L, int *iters)
{
    vsa2_real ap, th = VSA2_R(0.0);
    if (x[2] == VSA2_R(0.0) && x[3] == VSA2_R(0.0)) {
        const vsa2_real dv = v1 - x[1];
        if (dv == VSA2_R(0.0)) {
            return;
        }
        ap = pl_rest_peak(PL_FABS(dv), L->A, L->J, L->S, &th);
        ap = dv > VSA2_R(0.0) ? ap : -ap;
    } else {
        pl_l3_ctx c;
        vsa2_real f0, fA, d;
        c.L = L;
        c.v0 = x[1];
        c.a0 = x[2];
        c.j0 = x[3];
        c.v1 = v1;
        f0 = pl_l3_f(&c, VSA2_R(0.0)); /* v_stop - v1 */
        if (f0 == VSA2_R(0.0)) {
            pl_l2(l, x[2], x[3], VSA2_R(0.0), L->J, L->S);
            return;
        }
        d = f0 < VSA2_R(0.0) ? VSA2_R(1.0) : VSA2_R(-1.0);
        fA = pl_l3_f(&c, d * L->A);
        if (d * fA <= VSA2_R(0.0)) {
            ap = d * L->A;
            th = -fA / ap;
        } else {
            const vsa2_real ftol = VSA2_R(4.0) * PL_EPS * (PL_FABS(x[1]) + PL_FABS(v1));
            ap = pl_root(pl_l3_f, &c, VSA2_R(0.0), f0, d * L->A, fA, ftol, iters);
        }
    }
    pl_l2(l, x[2], x[3], ap, L->J, L->S);
    pl_push_hold(l, th, VSA2_R(0.0), 3, ap);
    pl_l2(l, ap, VSA2_R(0.0), VSA2_R(0.0), L->J, L->S);
}

typedef struct {
    const pl_lim *L;
    const vsa2_real *x0;
    int *iters;
} pl_l4_ctx;

/* Level 4 residual: the position (target 0) reached by the velocity change to vc and back to 0. */
static vsa2_real pl_l4_g(const void *ctx, vsa2_real vc)
{
    const pl_l4_ctx *c = (const pl_l4_ctx *)ctx;
    vsa2_real x[4], y[4];
    pl_list l;
    l.n = 0;
    x[0] = c->x0[0];
    x[1] = c->x0[1];
    x[2] = c->x0[2];
    x[3] = c->x0[3];
    pl_l3(&l, x, vc, c->L, c->iters);
    y[0] = VSA2_R(0.0);
    y[1] = vc;
    y[2] = y[3] = VSA2_R(0.0);
    pl_l3(&l, y, VSA2_R(0.0), c->L, c->iters);
    pl_integrate(x, &l, VSA2_R(0.0));
    return x[0];
}

/* Level 4: from x = (q0, v0, a0, j0) to rest at 0, the cruise velocity within [vlo, vhi] (vlo <= 0 <= vhi).
 * Returns 1, or 0 when no velocity towards the target is allowed (a streamed setpoint at |dq| = v_max
 * ahead of the reference): then the plan only brings the velocity to 0. */
static int pl_l4(pl_list *l, const vsa2_real x[4], vsa2_real vlo, vsa2_real vhi, const pl_lim *L, int *iters)
{
    pl_l4_ctx c;
    vsa2_real g0, gb, b, d, vc, tc = VSA2_R(0.0);
    vsa2_real y[4];
    c.L = L;
    c.x0 = x;
    c.iters = iters;
    g0 = pl_l4_g(&c, VSA2_R(0.0)); /* where bringing the velocity to 0 fastest ends */
    if (g0 == VSA2_R(0.0)) {
        pl_l3(l, x, VSA2_R(0.0), L, iters);
        return 1;
    }
    d = g0 < VSA2_R(0.0) ? VSA2_R(1.0) : VSA2_R(-1.0);
    b = d > VSA2_R(0.0) ? vhi : vlo;
    if (!(d * b > VSA2_R(0.0))) {
        pl_l3(l, x, VSA2_R(0.0), L, iters);
        return 0;
    }
    gb = pl_l4_g(&c, b);
    if (d * gb <= VSA2_R(0.0)) {
        vc = b;
        tc = -gb / b;
    } else {
        const vsa2_real ftol = VSA2_R(4.0) * PL_EPS * (PL_FABS(x[0]) + PL_FABS(g0));
        vc = pl_root(pl_l4_g, &c, VSA2_R(0.0), g0, b, gb, ftol, iters);
    }
    pl_l3(l, x, vc, L, iters);
    pl_push_hold(l, tc, VSA2_R(0.0), 4, vc);
    y[0] = VSA2_R(0.0);
    y[1] = vc;
    y[2] = y[3] = VSA2_R(0.0);
    pl_l3(l, y, VSA2_R(0.0), L, iters);
    return 1;
}

/* A non-negative real as a step count, saturating (a conversion beyond 2^64 is undefined); in two
 * 32-bit halves, each one FPU instruction (a direct 64-bit conversion is a library call on Cortex-M). */
static uint64_t pl_steps_u64(vsa2_real x)
{
    vsa2_real hi;
    if (!(x < VSA2_R(1.8e19))) {
        return UINT64_MAX;
    }
    if (!(x > VSA2_R(0.0))) {
        return 0u;
    }
    hi = PL_FLOOR(x / VSA2_R(4294967296.0));
    return ((uint64_t)(uint32_t)hi << 32) + (uint64_t)(uint32_t)(x - hi * VSA2_R(4294967296.0));
}

/* k as a real without a 64-bit conversion routine: two 32-bit halves, one instruction each on an FPU. */
static vsa2_real pl_steps_real(uint64_t k)
{
    return (vsa2_real)(uint32_t)(k >> 32) * VSA2_R(4294967296.0) + (vsa2_real)(uint32_t)k;
}

/* The step's two evaluations inline into pl_step (which vsa2_step calls; GCC 12 -O2 keeps pl_step
 * itself out of line): as calls they cost a third of a step at rest (docs/runtime.md, "cost per
 * step"). Planning calls the out-of-line copies below. */
#if defined(__GNUC__)
#define PL_INLINE inline __attribute__((always_inline))
#define PL_NOINLINE __attribute__((noinline))
#else
#define PL_INLINE inline
#define PL_NOINLINE
#endif

/* The position reference at step k, segment index advanced in *idx. x = q_d .. d4q_d. */
static PL_INLINE void pl_eval_q_in(const vsa2_plan *p, int *idx, uint64_t k, vsa2_real x[5])
{
    const vsa2_plan_limits *L = &p->lim;
    const uint64_t kk = k - p->k0;
    int i = *idx;
    if (i >= p->n || kk >= p->m[p->n]) { /* after the plan: the goal, or the streamed path */
        *idx = p->n;
        x[0] = p->vf == VSA2_R(0.0) ? p->qf
                                    : p->qf + p->vf * (pl_steps_real(kk - p->m[p->n]) * L->dt + p->o[p->n]);
        x[1] = p->vf;
        x[2] = x[3] = x[4] = VSA2_R(0.0);
        return;
    }
    while ((uint32_t)kk >= p->m[i + 1]) { /* kk < m[n] < 2^32 here */
        ++i;
    }
    *idx = i;
    pl_poly(p->x[i], p->x[i][4], (vsa2_real)((uint32_t)kk - p->m[i]) * L->dt + p->o[i], x);
    x[4] = p->x[i][4];
}

/* The stiffness reference at step k: sd = sigma_d, dsigma_d, ddsigma_d. */
static PL_INLINE void pl_eval_s_in(const vsa2_plan *p, int *idx, uint64_t k, vsa2_real sd[3])
{
    const uint64_t kk = k - p->ks0;
    const vsa2_real *s;
    vsa2_real tau;
    int i = *idx;
    if (i >= p->ns || kk >= p->ms[p->ns]) {
        *idx = p->ns;
        sd[0] = p->sf;
        sd[1] = sd[2] = VSA2_R(0.0);
        return;
    }
    while ((uint32_t)kk >= p->ms[i + 1]) {
        ++i;
    }
    *idx = i;
    tau = (vsa2_real)((uint32_t)kk - p->ms[i]) * p->lim.dt + p->os[i];
    s = p->xs[i];
    sd[2] = s[2];
    sd[1] = s[1] + tau * s[2];
    sd[0] = s[0] + tau * (s[1] + tau * (VSA2_R(0.5) * s[2]));
}

static PL_NOINLINE void pl_eval_q(const vsa2_plan *p, int *idx, uint64_t k, vsa2_real x[5])
{
    pl_eval_q_in(p, idx, k, x);
}

static PL_NOINLINE void pl_eval_s(const vsa2_plan *p, int *idx, uint64_t k, vsa2_real sd[3])
{
    pl_eval_s_in(p, idx, k, sd);
}

static int pl_list_finite(const pl_list *l)
{
    return vsa2_all_finite(l->T, l->n) && vsa2_all_finite(l->s, l->n);
}

/* The time m dt - o (0 <= o < dt) advanced by T >= 0, kept as a step index and an offset below dt:
 * fma forms n dt - T to within an ulp of dt, so segment starts stay exact to a fraction of a step
 * after a long cruise, in float as in double. 0 if the index would reach 2^32 or T is not finite. */
static int pl_time_add(uint32_t *m, vsa2_real *o, vsa2_real T, vsa2_real dt)
{
    vsa2_real n = PL_CEIL((T - *o) / dt), r;
    if (!(n >= VSA2_R(0.0))) {
        n = VSA2_R(0.0);
    }
    if (!(n < VSA2_R(4294967040.0) - (vsa2_real)*m)) { /* also false for NaN */
        return 0;
    }
    r = PL_FMA(n, dt, -T) + *o; /* (m + n) dt - (m dt - o + T) */
    if (r >= dt) {              /* the division rounded up by one step */
        r -= dt;
        n -= VSA2_R(1.0);
    } else if (r < VSA2_R(0.0)) {
        r += dt;
        n += VSA2_R(1.0);
    }
    *m += (uint32_t)n;
    *o = r < VSA2_R(0.0) ? VSA2_R(0.0) : r;
    return 1;
}

/* 1 if every piece of l fits in the step indices (the plan lasts less than 2^32 steps). */
static int pl_list_fits(const pl_list *l, vsa2_real dt)
{
    uint32_t m = 0u;
    vsa2_real o = VSA2_R(0.0);
    int i;
    for (i = 0; i < l->n; ++i) {
        if (!pl_time_add(&m, &o, l->T[i], dt)) {
            return 0;
        }
    }
    return 1;
}

/* The position plan from step k: list l from the absolute state x0 (velocity anchors offset by dv0);
 * after it q = qf + vf (elapsed since its end). */
static void pl_commit_q(vsa2_plan *p, uint64_t k, const pl_list *l, const vsa2_real x0[4], vsa2_real dv0,
                        vsa2_real qf, vsa2_real vf)
{
    vsa2_real x[4], o = VSA2_R(0.0);
    uint32_t m = 0u;
    int i, j;
    for (j = 0; j < 4; ++j) {
        x[j] = x0[j];
    }
    for (i = 0; i < l->n; ++i) {
        pl_anchor(x, l, i, dv0);
        p->m[i] = m;
        p->o[i] = o;
        for (j = 0; j < 4; ++j) {
            p->x[i][j] = x[j];
        }
        p->x[i][4] = l->s[i];
        pl_advance(x, l->T[i], l->s[i]);
        (void)pl_time_add(&m, &o, l->T[i], p->lim.dt); /* checked by pl_list_fits */
    }
    p->m[l->n] = m;
    p->o[l->n] = o;
    p->n = l->n;
    p->i = 0;
    p->k0 = k;
    p->qf = qf;
    p->vf = vf;
}

static void pl_commit_s(vsa2_plan *p, uint64_t k, const pl_list *l, vsa2_real s0, vsa2_real ds0, vsa2_real sf)
{
    vsa2_real s = s0, ds = ds0, o = VSA2_R(0.0);
    uint32_t m = 0u;
    int i;
    for (i = 0; i < l->n && i < PL_NSIG; ++i) {
        const vsa2_real T = l->T[i];
        if (l->lvl[i] == 2) {
            ds = l->hv[i]; /* the rate it holds, exactly */
        }
        p->ms[i] = m;
        p->os[i] = o;
        p->xs[i][0] = s;
        p->xs[i][1] = ds;
        p->xs[i][2] = l->s[i];
        s = s + T * (ds + T * (VSA2_R(0.5) * l->s[i]));
        ds = ds + T * l->s[i];
        (void)pl_time_add(&m, &o, T, p->lim.dt);
    }
    p->ms[i] = m;
    p->os[i] = o;
    p->ns = i;
    p->is = 0;
    p->ks0 = k;
    p->sf = sf;
}

/* The limits the planner uses: the configured ones less PL_MARGIN, so that the rounding of the
 * step's evaluation at the end of a ramp (a few ulps) stays below the configured limit, and the step
 * needs no clamps (docs/runtime.md). The snap is exact (+-s_max or 0) and keeps it. */
#define PL_MARGIN (VSA2_R(1.0) - VSA2_R(32.0) * PL_EPS)

/* The acceleration is also capped at 4 sqrt(v_max j_max), which no plan reaches: a velocity change
 * between admissible velocities is at most 2 v_max, and one through a peak ap from a state whose
 * acceleration a0 is itself admissible needs ap^2 <= 2 v_max j_max + a0^2 / 2 (jerk ramps; the snap
 * only slows them), below the cap once |a0| is. So the cap changes no plan, but bounds the root
 * search's bracket: with a_max 1e30 next to j_max 3 the search for a peak of a few rad/s^2 ran out
 * of iterations (the fuzzer's find: a velocity jump of 13 rad/s in one step). */
static void pl_lim_of(const vsa2_plan_limits *lim, pl_lim *L)
{
    const vsa2_real cap = VSA2_R(4.0) * PL_SQRT(lim->v_max * lim->j_max);
    L->A = (lim->a_max < cap ? lim->a_max : cap) * PL_MARGIN;
    L->J = lim->j_max * PL_MARGIN;
    L->S = lim->s_max;
}

/* The watchdog's and the edge's steps, and the earlier of the two, which the step compares with. */
static void pl_deadlines(vsa2_plan *p, uint64_t k_watchdog, uint64_t k_edge)
{
    p->k_watchdog = k_watchdog;
    p->k_edge = k_edge;
    p->k_next = k_watchdog < k_edge ? k_watchdog : k_edge;
}

/* Comes to rest (velocity 0) from the reference's state at step k: the watchdog's and the streamed
 * extrapolation's stop. Only the position plan changes. */
static void pl_stop(vsa2_plan *p, uint64_t k)
{
    vsa2_real x[5], e[4];
    pl_lim L;
    pl_list l;
    int idx = p->i, m;
    l.n = 0;
    pl_lim_of(&p->lim, &L);
    pl_eval_q(p, &idx, k, x);
    pl_l3(&l, x, VSA2_R(0.0), &L, &p->iterations);
    for (m = 0; m < 4; ++m) {
        e[m] = x[m];
    }
    pl_integrate(e, &l, VSA2_R(0.0));
    pl_deadlines(p, UINT64_MAX, UINT64_MAX);
    if (!pl_list_finite(&l) || !vsa2_all_finite(e, 4) || !pl_list_fits(&l, p->lim.dt)) {
        return; /* cannot happen with limits that planned the motion; keep the old plan */
    }
    pl_commit_q(p, k, &l, x, VSA2_R(0.0), e[0], VSA2_R(0.0));
}

/* Everything at 0 (volatile: compilers would merge a zeroing loop into a memset call). */
static void pl_zero(vsa2_plan *p_)
{
    volatile vsa2_plan *p = p_;
    int i, m;
    p->lim.v_max = p->lim.a_max = p->lim.j_max = p->lim.s_max = VSA2_R(0.0);
    p->lim.sigma_rate_max = p->lim.sigma_acc_max = VSA2_R(0.0);
    p->lim.q_range[0] = p->lim.q_range[1] = p->lim.sigma_range[0] = p->lim.sigma_range[1] = VSA2_R(0.0);
    p->lim.t_watchdog = p->lim.dt = VSA2_R(0.0);
    p->k0 = p->ks0 = p->k_watchdog = p->k_edge = p->k_next = 0u;
    for (i = 0; i <= PL_NSEG; ++i) {
        p->m[i] = 0u;
        p->o[i] = VSA2_R(0.0);
    }
    for (i = 0; i < PL_NSEG; ++i) {
        for (m = 0; m < 5; ++m) {
            p->x[i][m] = VSA2_R(0.0);
        }
    }
    for (i = 0; i <= PL_NSIG; ++i) {
        p->ms[i] = 0u;
        p->os[i] = VSA2_R(0.0);
    }
    for (i = 0; i < PL_NSIG; ++i) {
        p->xs[i][0] = p->xs[i][1] = p->xs[i][2] = VSA2_R(0.0);
    }
    p->qf = p->vf = p->sf = VSA2_R(0.0);
    p->n = p->i = p->ns = p->is = p->stale = p->iterations = 0;
    p->ready = 0u;
}

/* Field by field: a struct assignment may become a memcpy call (the library references only libm). */
static void pl_copy_limits(vsa2_plan_limits *d, const vsa2_plan_limits *s)
{
    d->v_max = s->v_max;
    d->a_max = s->a_max;
    d->j_max = s->j_max;
    d->s_max = s->s_max;
    d->sigma_rate_max = s->sigma_rate_max;
    d->sigma_acc_max = s->sigma_acc_max;
    d->q_range[0] = s->q_range[0];
    d->q_range[1] = s->q_range[1];
    d->sigma_range[0] = s->sigma_range[0];
    d->sigma_range[1] = s->sigma_range[1];
    d->t_watchdog = s->t_watchdog;
    d->dt = s->dt;
}

static int pl_limits_check(const vsa2_plan_limits *l)
{
    const vsa2_real v[12] = {l->v_max,       l->a_max,          l->j_max,          l->s_max,
                             l->sigma_rate_max, l->sigma_acc_max, l->q_range[0],    l->q_range[1],
                             l->sigma_range[0], l->sigma_range[1], l->t_watchdog,   l->dt};
    if (!vsa2_all_finite(v, 12)) {
        return VSA2_E_NONFINITE;
    }
    if (!(l->v_max > VSA2_R(0.0) && l->a_max > VSA2_R(0.0) && l->j_max > VSA2_R(0.0) && l->s_max > VSA2_R(0.0) &&
          l->sigma_rate_max > VSA2_R(0.0) && l->sigma_acc_max > VSA2_R(0.0) && l->q_range[0] < l->q_range[1] &&
          l->sigma_range[0] < l->sigma_range[1] && l->t_watchdog >= VSA2_R(0.0) && l->dt > VSA2_R(0.0))) {
        return VSA2_E_RANGE;
    }
    return VSA2_OK;
}

static uint64_t pl_add_steps(uint64_t k, uint64_t n)
{
    return n > UINT64_MAX - k ? UINT64_MAX : k + n;
}

static uint64_t pl_watchdog_step(const vsa2_plan_limits *l, uint64_t k)
{
    return l->t_watchdog > VSA2_R(0.0) ? pl_add_steps(k, pl_steps_u64(PL_CEIL(l->t_watchdog / l->dt))) : UINT64_MAX;
}

int vsa2_plan_init(vsa2_plan *p, const vsa2_plan_limits *lim, uint64_t k, vsa2_real q, vsa2_real sigma)
{
    vsa2_plan_limits c;
    int rc;
    if (!p) {
        return VSA2_E_RANGE;
    }
    if (!lim) {
        pl_zero(p);
        return VSA2_E_RANGE;
    }
    pl_copy_limits(&c, lim); /* lim may point into *p */
    pl_zero(p);
    rc = pl_limits_check(&c);
    if (rc == VSA2_OK && !(isfinite(q) && isfinite(sigma))) {
        rc = VSA2_E_NONFINITE;
    }
    if (rc != VSA2_OK) {
        return rc;
    }
    pl_copy_limits(&p->lim, &c);
    p->k0 = p->ks0 = k;
    p->qf = q;
    p->sf = sigma;
    pl_deadlines(p, pl_watchdog_step(&c, k), UINT64_MAX);
    p->ready = PL_READY;
    return VSA2_OK;
}

/* The position plan towards the moving target qo + dqo t (t from the plan's start). Returns 1, or 0
 * when only the velocity can be matched (then *off is the target's offset from where the plan ends). */
static int pl_goal(const vsa2_plan *p, const vsa2_real x[4], vsa2_real qo, vsa2_real dqo, pl_list *l,
                   vsa2_real *off, int *iters)
{
    const vsa2_plan_limits *lim = &p->lim;
    vsa2_real y[4];
    pl_lim L;
    pl_lim_of(lim, &L);
    /* The frame moving with dqo: Galilean, so a, j and s are the same and the velocity bounds shift. */
    y[0] = x[0] - qo;
    y[1] = x[1] - dqo;
    y[2] = x[2];
    y[3] = x[3];
    /* Differences at the rounding of the operands are no motion: on a streamed path every command
     * finds the reference on it up to rounding, and planning that rounding away would move it by
     * (rounding^2 j_max)^(1/3) in velocity (2e-5 rad/s in float). */
    if (PL_FABS(y[0]) <= VSA2_R(4.0) * PL_EPS * (PL_FABS(x[0]) + PL_FABS(qo))) {
        y[0] = VSA2_R(0.0);
    }
    if (PL_FABS(y[1]) <= VSA2_R(4.0) * PL_EPS * (PL_FABS(x[1]) + PL_FABS(dqo))) {
        y[1] = VSA2_R(0.0);
    }
    l->n = 0;
    *off = VSA2_R(0.0);
    if (!pl_l4(l, y, -lim->v_max * PL_MARGIN - dqo, lim->v_max * PL_MARGIN - dqo, &L, iters)) {
        pl_integrate(y, l, VSA2_R(0.0)); /* velocity matched at a constant offset behind the target */
        *off = y[0];
        return 0;
    }
    return 1;
}

static vsa2_real pl_duration(const pl_list *l)
{
    vsa2_real T = VSA2_R(0.0);
    int i;
    for (i = 0; i < l->n; ++i) {
        T += l->T[i];
    }
    return T;
}

/* The step at which the path q0 + vf t (t from step k) has to start its stop to end inside
 * q_range; UINT64_MAX for vf = 0. *late = 1 if that comes before t_end, the end of the plan. */
static uint64_t pl_edge_step(const vsa2_plan *p, uint64_t k, vsa2_real q0, vsa2_real vf, vsa2_real t_end, int *late)
{
    const vsa2_plan_limits *lim = &p->lim;
    vsa2_real hold, ap, D, qb, tb;
    pl_lim L;
    *late = 0;
    if (vf == VSA2_R(0.0)) {
        return UINT64_MAX;
    }
    pl_lim_of(lim, &L); /* the stop's own limits */
    ap = pl_rest_peak(PL_FABS(vf), L.A, L.J, L.S, &hold);
    /* Rest-to-rest in acceleration: the velocity falls point-symmetrically, D = vf T / 2. */
    D = VSA2_R(0.5) * vf * (hold + VSA2_R(2.0) * (ap <= L.J * L.J / L.S ? VSA2_R(2.0) * PL_SQRT(ap / L.S)
                                                                          : L.J / L.S + ap / L.J));
    qb = vf > VSA2_R(0.0) ? lim->q_range[1] : lim->q_range[0];
    /* The stop ends at qb up to the rounding of its integration: aim a few ulps inside. */
    tb = (qb - D - VSA2_R(8.0) * PL_EPS * (PL_FABS(qb) + PL_FABS(D)) * (vf > VSA2_R(0.0) ? VSA2_R(1.0) : VSA2_R(-1.0)) -
          q0) / vf;
    if (!(tb >= t_end)) {
        *late = 1;
        return UINT64_MAX;
    }
    return pl_add_steps(k, pl_steps_u64(PL_FLOOR(tb / lim->dt)));
}

int vsa2_plan_command(vsa2_plan *p, uint64_t k, vsa2_real q, vsa2_real dq, vsa2_real sigma)
{
    vsa2_real x[5], sd[3], e[4], off, vf = dq, t_end;
    pl_list l, ls;
    uint64_t k_edge;
    int idx, m, late, reached, iters = 0;
    if (!p || p->ready != PL_READY) {
        return VSA2_E_RANGE;
    }
    if (!(isfinite(q) && isfinite(dq) && isfinite(sigma))) {
        return VSA2_E_NONFINITE;
    }
    if (!(q >= p->lim.q_range[0] && q <= p->lim.q_range[1] && PL_FABS(dq) <= p->lim.v_max &&
          sigma > p->lim.sigma_range[0] && sigma < p->lim.sigma_range[1])) {
        return VSA2_E_RANGE;
    }
    /* The reference's own state at k (continuous across commands), without touching *p. */
    idx = p->i;
    pl_eval_q(p, &idx, k, x);
    idx = p->is;
    pl_eval_s(p, &idx, k, sd);

    /* A streamed velocity at the bound is followed at the planner's bound (32 ulps less): the rounding
     * of the catch-up then stays inside v_max as well. */
    if (PL_FABS(dq) > p->lim.v_max * PL_MARGIN) {
        vf = dq > VSA2_R(0.0) ? p->lim.v_max * PL_MARGIN : -p->lim.v_max * PL_MARGIN;
    }
    reached = pl_goal(p, x, q, vf, &l, &off, &iters);
    t_end = pl_duration(&l);
    k_edge = pl_edge_step(p, k, q + off, vf, t_end, &late);
    if (late) { /* the path could not be caught and still stop inside q_range: a goal at rest at q */
        vf = VSA2_R(0.0);
        reached = pl_goal(p, x, q, vf, &l, &off, &iters);
        t_end = pl_duration(&l);
        k_edge = UINT64_MAX;
    }
    ls.n = 0;
    pl_l2(&ls, sd[0], sd[1], sigma, p->lim.sigma_rate_max * PL_MARGIN, p->lim.sigma_acc_max);

    for (m = 0; m < 4; ++m) {
        e[m] = x[m];
    }
    pl_integrate(e, &l, vf);
    if (!pl_list_finite(&l) || !pl_list_finite(&ls) || !vsa2_all_finite(e, 4) || !isfinite(t_end) ||
        !pl_list_fits(&l, p->lim.dt) || !pl_list_fits(&ls, p->lim.dt)) {
        return VSA2_E_RANGE;
    }
    /* At the end: the target itself (q exactly for a goal at rest), moving on at vf; matched in
     * velocity only, where the plan ends (in absolute coordinates: the frame's offset can be large). */
    pl_commit_q(p, k, &l, x, vf, reached ? q + vf * t_end : e[0], vf);
    pl_commit_s(p, k, &ls, sd[0], sd[1], sigma);
    pl_deadlines(p, pl_watchdog_step(&p->lim, k), k_edge);
    p->stale = 0;
    p->iterations = iters;
    return VSA2_OK;
}

/* The per-step part of vsa2_plan_eval, without its checks: also the runtime's entry (vsa2_runtime.c
 * includes this file as a part and owns its plan). */
static void pl_step(vsa2_plan *p, uint64_t k, vsa2_real qd[5], vsa2_real sd[3])
{
    if (k >= p->k_next) { /* rare: the watchdog's or the edge's stop (the step's only planning) */
        if (k >= p->k_watchdog) {
            p->stale = 1;
        }
        p->iterations = 0;
        pl_stop(p, k);
    }
    pl_eval_q_in(p, &p->i, k, qd);
    pl_eval_s_in(p, &p->is, k, sd);
}

int vsa2_plan_eval(vsa2_plan *p, uint64_t k, vsa2_real qd[5], vsa2_real sd[3])
{
    if (!p || !qd || !sd || p->ready != PL_READY) {
        vsa2_zero(qd, 5);
        vsa2_zero(sd, 3);
        return VSA2_E_RANGE;
    }
    pl_step(p, k, qd, sd);
    return VSA2_OK;
}
