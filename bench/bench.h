/*
 * Benchmark harness interface (hand-written, not part of the controller library).
 *
 * A variant is one implementation of the 1-dof control step in one precision: the tracking
 * law (12)+(13) at the measured state plus one update of the momentum observer (15). Each
 * variant lives in its own relocatable object whose only global symbols are
 * bench_v_<id> (its descriptor) and bench_<id>_step (the measured function), so the same
 * harness links vsa2gen's, CasADi's and SymPy's code in both precisions side by side.
 *
 * Cases are stored in double; init() converts them once into the variant's precision, so
 * the measured step reads its own precision only.
 */
#ifndef BENCH_H
#define BENCH_H

/* One case: x[6] = {theta1, theta2, q, dtheta1, dtheta2, dq}, qd[5] = {q_d, ..., d4q_d},
 * sd[3] = {sigma_d, dsigma_d, ddsigma_d} (conventions of generated/vsa2.h). */
#define BENCH_CASE_LEN 14

typedef struct {
    double p[8];        /* vsa2_params order: r_over_l, k1, k2, B, D, M, Dq, mgd */
    double kq[4];       /* k_q0 .. k_q3 of (13) */
    double ks[2];       /* k_s0, k_s1 of (13) */
    double kI;          /* observer gain [1/s] */
    double dt;          /* sample period [s] */
    int n_cases;
    const double *cases; /* n_cases * BENCH_CASE_LEN */
} bench_problem;

typedef struct {
    const char *id;        /* e.g. "casadi_f32" */
    const char *name;      /* "vsa2gen", "casadi", "sympy" */
    const char *precision; /* "f64" or "f32" */
    unsigned long ctx_size;
    /* Converts the cases and initialises the observer at case 0; 0 or an error code. */
    int (*init)(void *ctx, const bench_problem *pb);
    /* One control step at case i (0 <= i < n_cases); 0 or the error code of the law. */
    int (*step)(void *ctx, int i);
    /* tau1, tau2 and the residual r of the last step, in double. */
    void (*result)(const void *ctx, double out[3]);
} bench_variant;

#endif /* BENCH_H */
