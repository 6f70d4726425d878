/*
 * libm call counter for the host harness: linked with -Wl,--wrap=NAME for every NAME below,
 * each call a variant makes to NAME lands in __wrap_NAME, which counts it and calls the real
 * function. pow and powf are split by their exponent: an integer exponent ("pow_int", e.g.
 * SymPy's pow(x, 2)) is a multiplication chain that a compiler may expand, a non-integer
 * one ("pow", e.g. pow(u, -3.0/2.0)) is a transcendental evaluation. sincos counts once.
 */
#include <math.h>
#include <stdio.h>

#define BENCH_WRAP_LIST(X) \
    X(sin) X(cos) X(tan) X(asin) X(acos) X(atan) X(exp) X(expm1) X(log) X(log1p) X(sqrt) \
    X(sinh) X(cosh) X(tanh) X(cbrt) \
    X(sinf) X(cosf) X(tanf) X(asinf) X(acosf) X(atanf) X(expf) X(expm1f) X(logf) X(log1pf) \
    X(sqrtf) X(sinhf) X(coshf) X(tanhf) X(cbrtf)
#define BENCH_WRAP_LIST2(X) X(atan2) X(hypot) X(fmod) X(atan2f) X(hypotf) X(fmodf)

enum {
#define BENCH_ENUM(f) BENCH_N_##f,
    BENCH_WRAP_LIST(BENCH_ENUM) BENCH_WRAP_LIST2(BENCH_ENUM)
#undef BENCH_ENUM
    BENCH_N_pow, BENCH_N_pow_int, BENCH_N_powf, BENCH_N_powf_int, BENCH_N_sincos, BENCH_N_sincosf, BENCH_N_COUNT
};

static const char *const bench_wrap_names[BENCH_N_COUNT] = {
#define BENCH_NAME_(f) #f,
    BENCH_WRAP_LIST(BENCH_NAME_) BENCH_WRAP_LIST2(BENCH_NAME_)
#undef BENCH_NAME_
    "pow", "pow_int", "powf", "powf_int", "sincos", "sincosf",
};

static unsigned long bench_wrap_counts[BENCH_N_COUNT];

void bench_wrap_reset(void);
void bench_wrap_print(FILE *f);

void bench_wrap_reset(void)
{
    int i;
    for (i = 0; i < BENCH_N_COUNT; ++i) {
        bench_wrap_counts[i] = 0;
    }
}

void bench_wrap_print(FILE *f)
{
    int i;
    for (i = 0; i < BENCH_N_COUNT; ++i) {
        if (bench_wrap_counts[i]) {
            fprintf(f, "L %s %lu\n", bench_wrap_names[i], bench_wrap_counts[i]);
        }
    }
}

#define BENCH_TYPE_OF(f) __typeof__(f(0))
#define BENCH_WRAP1(f)                                      \
    BENCH_TYPE_OF(f) __real_##f(BENCH_TYPE_OF(f));          \
    BENCH_TYPE_OF(f) __wrap_##f(BENCH_TYPE_OF(f) a);        \
    BENCH_TYPE_OF(f) __wrap_##f(BENCH_TYPE_OF(f) a)         \
    {                                                       \
        ++bench_wrap_counts[BENCH_N_##f];                   \
        return __real_##f(a);                               \
    }
#define BENCH_WRAP2(f)                                                      \
    BENCH_TYPE_OF(f) __real_##f(BENCH_TYPE_OF(f), BENCH_TYPE_OF(f));        \
    BENCH_TYPE_OF(f) __wrap_##f(BENCH_TYPE_OF(f) a, BENCH_TYPE_OF(f) b);    \
    BENCH_TYPE_OF(f) __wrap_##f(BENCH_TYPE_OF(f) a, BENCH_TYPE_OF(f) b)     \
    {                                                                       \
        ++bench_wrap_counts[BENCH_N_##f];                                   \
        return __real_##f(a, b);                                            \
    }
BENCH_WRAP_LIST(BENCH_WRAP1)
#undef BENCH_TYPE_OF
#define BENCH_TYPE_OF(f) __typeof__(f(0, 0))
BENCH_WRAP_LIST2(BENCH_WRAP2)

double __real_pow(double, double);
double __wrap_pow(double a, double b);
double __wrap_pow(double a, double b)
{
    ++bench_wrap_counts[b == floor(b) ? BENCH_N_pow_int : BENCH_N_pow];
    return __real_pow(a, b);
}

float __real_powf(float, float);
float __wrap_powf(float a, float b);
float __wrap_powf(float a, float b)
{
    ++bench_wrap_counts[b == floorf(b) ? BENCH_N_powf_int : BENCH_N_powf];
    return __real_powf(a, b);
}

void __real_sincos(double, double *, double *);
void __wrap_sincos(double a, double *s, double *c);
void __wrap_sincos(double a, double *s, double *c)
{
    ++bench_wrap_counts[BENCH_N_sincos];
    __real_sincos(a, s, c);
}

void __real_sincosf(float, float *, float *);
void __wrap_sincosf(float a, float *s, float *c);
void __wrap_sincosf(float a, float *s, float *c)
{
    ++bench_wrap_counts[BENCH_N_sincosf];
    __real_sincosf(a, s, c);
}
