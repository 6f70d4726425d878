/*
 * Perturbed libm for the replay tolerance (host only, test tooling): linked into a host replay
 * build, these definitions take precedence over the C library's. Each returns the result of a
 * higher-precision (long double) evaluation rounded to the precision of the call, then moved
 * by VSA2_ULP_SHIFT units in the last place (environment, default 2): with VSA2_ULP_SHIFT=+2 or
 * -2 every result is biased the same way (the worst case for errors that accumulate through the
 * observer), with VSA2_ULP_SHIFT=random each result moves by a random integer in [-2, 2]
 * (fixed sequence). Two libm implementations each within 1 ulp of the exact result, such as
 * glibc on the host and newlib on the targets, differ by at most 2 ulp; replays with this shim
 * therefore bound how far a Cortex-M build, which differs from the host only in its libm, may
 * drift from the host reference.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>

float sinf(float x);
float cosf(float x);
float asinf(float x);
float expf(float x);
float expm1f(float x);
double sin(double x);
double cos(double x);
double asin(double x);
double exp(double x);
double expm1(double x);

static uint64_t shim_state;
static int shim_mode = 99; /* 99: not read yet; -2..2: fixed shift; 3: random */

/* The shift of the next result in ulp. Random shifts come from a 64-bit linear congruential
 * sequence (Knuth's MMIX constants). */
static int shim_step(void)
{
    if (shim_mode == 99) {
        const char *s = getenv("VSA2_ULP_SHIFT");
        shim_mode = (s && s[0] == 'r') ? 3 : (s ? atoi(s) : 2);
        shim_state = 0x9E3779B97F4A7C15u;
    }
    if (shim_mode != 3) {
        return shim_mode;
    }
    shim_state = shim_state * 6364136223846793005u + 1442695040888963407u;
    return (int)((shim_state >> 33) % 5u) - 2;
}

static float nudge_f(long double v)
{
    float y = (float)v;
    int d = shim_step();
    for (; d != 0 && isfinite(y); d += d > 0 ? -1 : 1) {
        y = nextafterf(y, d > 0 ? INFINITY : -INFINITY);
    }
    return y;
}

static double nudge_d(long double v)
{
    double y = (double)v;
    int d = shim_step();
    for (; d != 0 && isfinite(y); d += d > 0 ? -1 : 1) {
        y = nextafter(y, d > 0 ? INFINITY : -INFINITY);
    }
    return y;
}

float sinf(float x) { return nudge_f(sinl(x)); }
float cosf(float x) { return nudge_f(cosl(x)); }
float asinf(float x) { return nudge_f(asinl(x)); }
float expf(float x) { return nudge_f(expl(x)); }
float expm1f(float x) { return nudge_f(expm1l(x)); }
double sin(double x) { return nudge_d(sinl(x)); }
double cos(double x) { return nudge_d(cosl(x)); }
double asin(double x) { return nudge_d(asinl(x)); }
double exp(double x) { return nudge_d(expl(x)); }
double expm1(double x) { return nudge_d(expm1l(x)); }
