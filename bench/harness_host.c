/*
 * Host benchmark harness: links every variant (bench_variants[], written by
 * vsa2gen/bench/variants.py) and the case set (bench_problem_data).
 *
 *   bench_host list                   id name precision, one variant a line
 *   bench_host dump ID                per case: i rc tau1 tau2 r (%.17g), steps in case order
 *   bench_host time ROUNDS TARGET_US  warm up, then ROUNDS rounds; in each round every variant
 *                                     (order rotated) runs whole passes over the cases for at
 *                                     least TARGET_US; prints "T id round ns_per_step"
 *   bench_host count ID PASSES        PASSES passes over the cases (for callgrind, whose
 *                                     --toggle-collect=bench_<id>_step counts the steps only);
 *                                     built with BENCH_WRAP it prints "L function calls" for the
 *                                     libm calls made by the steps (bench/wrap_math.c)
 * Exit status 0, or 1 on a usage error or if any step returned an error.
 */
#define _POSIX_C_SOURCE 199309L

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "bench.h"

extern const bench_variant *const bench_variants[];
extern const bench_problem bench_problem_data;

#ifdef BENCH_WRAP
void bench_wrap_reset(void);
void bench_wrap_print(FILE *f);
#endif

/* CPU time of this thread: the time the scheduler gives other processes on a shared machine
 * (preemption inside a measurement) is not counted; cache and frequency effects still are. */
static double now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec * 1e9 + (double)ts.tv_nsec;
}

static const bench_variant *find(const char *id)
{
    int k;
    for (k = 0; bench_variants[k]; ++k) {
        if (strcmp(bench_variants[k]->id, id) == 0) {
            return bench_variants[k];
        }
    }
    fprintf(stderr, "bench_host: unknown variant %s\n", id);
    return NULL;
}

static void *setup(const bench_variant *v)
{
    void *ctx = calloc(1, v->ctx_size);
    int rc;
    if (!ctx) {
        fprintf(stderr, "bench_host: out of memory\n");
        exit(1);
    }
    rc = v->init(ctx, &bench_problem_data);
    if (rc != 0) {
        fprintf(stderr, "bench_host: %s: init returned %d\n", v->id, rc);
        exit(1);
    }
    return ctx;
}

/* Runs `passes` passes over the cases; returns the number of failed steps. */
static long run_passes(const bench_variant *v, void *ctx, long passes)
{
    const int n = bench_problem_data.n_cases;
    long pass, bad = 0;
    int i;
    for (pass = 0; pass < passes; ++pass) {
        for (i = 0; i < n; ++i) {
            bad += v->step(ctx, i) != 0;
        }
    }
    return bad;
}

static int cmd_dump(const char *id)
{
    const bench_variant *v = find(id);
    void *ctx;
    int i, bad = 0;
    if (!v) {
        return 1;
    }
    ctx = setup(v);
    for (i = 0; i < bench_problem_data.n_cases; ++i) {
        double out[3];
        const int rc = v->step(ctx, i);
        v->result(ctx, out);
        bad += rc != 0;
        printf("%d %d %.17g %.17g %.17g\n", i, rc, out[0], out[1], out[2]);
    }
    free(ctx);
    return bad ? 1 : 0;
}

static int cmd_time(int rounds, double target_us)
{
    int nv = 0, k, round;
    long *passes;
    void **ctx;
    long bad = 0;
    while (bench_variants[nv]) {
        ++nv;
    }
    passes = (long *)calloc((size_t)nv, sizeof *passes);
    ctx = (void **)calloc((size_t)nv, sizeof *ctx);
    if (!passes || !ctx) {
        return 1;
    }
    /* Warm-up and calibration: double the passes until one measurement takes TARGET_US. */
    for (k = 0; k < nv; ++k) {
        double dt;
        ctx[k] = setup(bench_variants[k]);
        passes[k] = 1;
        for (;;) {
            const double t0 = now_ns();
            bad += run_passes(bench_variants[k], ctx[k], passes[k]);
            dt = now_ns() - t0;
            if (dt >= target_us * 1e3) {
                break;
            }
            passes[k] *= 2;
        }
    }
    for (round = 0; round < rounds; ++round) {
        for (k = 0; k < nv; ++k) {
            const int j = (k + round) % nv; /* rotate the order so no variant always runs first */
            const double t0 = now_ns();
            double dt;
            bad += run_passes(bench_variants[j], ctx[j], passes[j]);
            dt = now_ns() - t0;
            printf("T %s %d %.3f\n", bench_variants[j]->id, round,
                   dt / ((double)passes[j] * (double)bench_problem_data.n_cases));
        }
    }
    for (k = 0; k < nv; ++k) {
        free(ctx[k]);
    }
    free(ctx);
    free(passes);
    if (bad) {
        fprintf(stderr, "bench_host: %ld failed steps\n", bad);
    }
    return bad ? 1 : 0;
}

static int cmd_count(const char *id, long passes)
{
    const bench_variant *v = find(id);
    void *ctx;
    long bad;
    if (!v) {
        return 1;
    }
    ctx = setup(v);
#ifdef BENCH_WRAP
    bench_wrap_reset();
#endif
    bad = run_passes(v, ctx, passes);
    printf("C %s %ld\n", id, passes * (long)bench_problem_data.n_cases);
#ifdef BENCH_WRAP
    bench_wrap_print(stdout);
#endif
    free(ctx);
    return bad ? 1 : 0;
}

int main(int argc, char **argv)
{
    if (argc == 2 && strcmp(argv[1], "list") == 0) {
        int k;
        for (k = 0; bench_variants[k]; ++k) {
            printf("%s %s %s\n", bench_variants[k]->id, bench_variants[k]->name, bench_variants[k]->precision);
        }
        return 0;
    }
    if (argc == 3 && strcmp(argv[1], "dump") == 0) {
        return cmd_dump(argv[2]);
    }
    if (argc == 4 && strcmp(argv[1], "time") == 0) {
        return cmd_time(atoi(argv[2]), atof(argv[3]));
    }
    if (argc == 4 && strcmp(argv[1], "count") == 0) {
        return cmd_count(argv[2], atol(argv[3]));
    }
    fprintf(stderr, "usage: bench_host list | dump ID | time ROUNDS TARGET_US | count ID PASSES\n");
    return 1;
}
