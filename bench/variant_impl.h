/*
 * Body of one benchmark variant (see bench.h). A variant's glue file, written by
 * vsa2gen/bench/variants.py, defines these macros and then includes this file:
 *
 *   BENCH_ID        identifier (names bench_<ID>_step and bench_v_<ID>)
 *   BENCH_NAME      "vsa2gen", "casadi" or "sympy";  BENCH_PRECISION "f64" or "f32"
 *   BENCH_SINGLE    defined for float (and VSA2_SINGLE_PRECISION for vsa2gen's header)
 *   BENCH_MAX_CASES capacity of the converted case table
 *   and the implementation, one of:
 *   BENCH_API_FUSED vsa2gen's public API as a firmware loop uses it:
 *                   vsa2_track_aux() then vsa2_observer_update() with the law's aux outputs
 *                   (BENCH_AUX_LEN = size of aux)
 *   BENCH_API_PLAIN vsa2gen's public API, separately: vsa2_observer_step() then vsa2_track()
 *   BENCH_PEER      a kernel `bench_peer_kernel` (signature below) defined by the glue, with
 *                   the 2x2 solve and observer update of bench/peer_glue.h; BENCH_PEER_SOLVES
 *                   when the kernel already returns tau = A^-1 w in w (SymPy derives the solve).
 *
 * One step at measured state x (case i), with tau_prev the torques applied over the last
 * sample: r = observer(x, tau_prev); tau = law(x); tau_prev = tau. Errors zero tau.
 */
#include "bench.h"

#include <math.h>

#ifdef BENCH_SINGLE
typedef float bench_real;
#else
typedef double bench_real;
#endif

#define BENCH_CAT3_(a, b, c) a##b##c
#define BENCH_CAT3(a, b, c) BENCH_CAT3_(a, b, c)
#define BENCH_FN(suffix) BENCH_CAT3(bench_, BENCH_ID, suffix)
#define BENCH_STR_(a) #a
#define BENCH_STR(a) BENCH_STR_(a)

#if defined(BENCH_PEER)
#include "peer_glue.h"
static void bench_peer_kernel(const bench_real p[8], const bench_real kq[4], const bench_real ks[2],
                              const bench_real x[6], const bench_real qd[5], const bench_real sd[3],
                              bench_real A[4], bench_real w[2], bench_real margin[2], bench_real ph[2]);
#else
#include "vsa2.h"
#endif

typedef struct {
    bench_real p[8], kq[4], ks[2];
    bench_real cases[BENCH_MAX_CASES][BENCH_CASE_LEN];
    bench_real tau_prev[2], tau[2], r;
    int n_cases;
#if defined(BENCH_PEER)
    bench_peer_observer obs;
#else
    vsa2_params params;
    vsa2_observer obs;
#endif
} bench_ctx;

int BENCH_FN(_init)(void *vctx, const bench_problem *pb);
int BENCH_FN(_step)(void *vctx, int i);
void BENCH_FN(_result)(const void *vctx, double out[3]);

int BENCH_FN(_init)(void *vctx, const bench_problem *pb)
{
    bench_ctx *c = (bench_ctx *)vctx;
    int i, j;
    if (pb->n_cases < 1 || pb->n_cases > BENCH_MAX_CASES) {
        return -100;
    }
    c->n_cases = pb->n_cases;
    for (i = 0; i < 8; ++i) {
        c->p[i] = (bench_real)pb->p[i];
    }
    for (i = 0; i < 4; ++i) {
        c->kq[i] = (bench_real)pb->kq[i];
    }
    for (i = 0; i < 2; ++i) {
        c->ks[i] = (bench_real)pb->ks[i];
        c->tau_prev[i] = c->tau[i] = (bench_real)0;
    }
    c->r = (bench_real)0;
    for (i = 0; i < pb->n_cases; ++i) {
        for (j = 0; j < BENCH_CASE_LEN; ++j) {
            c->cases[i][j] = (bench_real)pb->cases[i * BENCH_CASE_LEN + j];
        }
    }
#if defined(BENCH_PEER)
    {
        bench_real A[4], w[2], margin[2], ph[2];
        const bench_real *cs = c->cases[0];
        bench_peer_kernel(c->p, c->kq, c->ks, cs, cs + 6, cs + 11, A, w, margin, ph);
        return bench_peer_observer_init(&c->obs, (bench_real)pb->kI, (bench_real)pb->dt, ph);
    }
#else
    c->params.r_over_l = c->p[0];
    c->params.k1 = c->p[1];
    c->params.k2 = c->p[2];
    c->params.B = c->p[3];
    c->params.D = c->p[4];
    c->params.M = c->p[5];
    c->params.Dq = c->p[6];
    c->params.mgd = c->p[7];
    return vsa2_observer_init(&c->obs, &c->params, (bench_real)pb->kI, (bench_real)pb->dt, c->cases[0]);
#endif
}

/* The measured function: one control step at case i. */
int BENCH_FN(_step)(void *vctx, int i)
{
    bench_ctx *c = (bench_ctx *)vctx;
    const bench_real *x = c->cases[i];
    int rc;
#if defined(BENCH_API_FUSED)
    bench_real aux[BENCH_AUX_LEN];
    rc = vsa2_track_aux(&c->params, c->kq, c->ks, x, x + 6, x + 11, c->tau, aux);
    if (rc == VSA2_OK) {
        rc = vsa2_observer_update(&c->obs, aux, c->tau_prev, &c->r);
    }
#elif defined(BENCH_API_PLAIN)
    rc = vsa2_observer_step(&c->obs, x, c->tau_prev, &c->r);
    if (rc == VSA2_OK) {
        rc = vsa2_track(&c->params, c->kq, c->ks, x, x + 6, x + 11, c->tau);
    }
#else
    {
        bench_real A[4], w[2], margin[2], ph[2];
        rc = BENCH_E_RANGE;
        if (bench_peer_params_ok(c->p) && bench_peer_deflections_ok(x)) {
            bench_peer_kernel(c->p, c->kq, c->ks, x, x + 6, x + 11, A, w, margin, ph);
            rc = bench_peer_finish(A, w, margin, ph, c->tau);
        }
        if (rc == 0) {
            rc = bench_peer_observer_update(&c->obs, ph, c->tau_prev, &c->r);
        }
    }
#endif
    if (rc != 0) {
        c->tau[0] = c->tau[1] = (bench_real)0;
    }
    c->tau_prev[0] = c->tau[0];
    c->tau_prev[1] = c->tau[1];
    return rc;
}

void BENCH_FN(_result)(const void *vctx, double out[3])
{
    const bench_ctx *c = (const bench_ctx *)vctx;
    out[0] = (double)c->tau[0];
    out[1] = (double)c->tau[1];
    out[2] = (double)c->r;
}

const bench_variant BENCH_CAT3(bench_v_, BENCH_ID, ) = {
    BENCH_STR(BENCH_ID), BENCH_NAME, BENCH_PRECISION, (unsigned long)sizeof(bench_ctx),
    BENCH_FN(_init), BENCH_FN(_step), BENCH_FN(_result),
};
