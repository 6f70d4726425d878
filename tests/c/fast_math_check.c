/*
 * Every float of the domain of the float sin/cos/asin/exp of generated/vsa2.c (VSA2_FAST_MATH)
 * against libm in double: |x| <= pi/2 (float) for sincos, |x| <= 1 for asin, both signs;
 * every one of the 2^32 bit patterns for exp. Prints per function the max error in units of
 * the last place of the float result, the max absolute error (relative for exp), and the
 * argument where the ulp error peaks:
 *   <name> <max_ulp> <max_abs> <argmax>
 * for asin outside its domain (|x| > 1, infinities, NaNs), where libm returns NaN, the
 * number of arguments that do not give NaN and the first of them:
 *   asin_outside <count> 0 <first>
 * exp's row covers the arguments whose result is a normal float; the others must give +0
 * (result below FLT_MIN: flushed), +inf (overflow) or NaN (NaN), counted in
 *   exp_edges <wrong> <checked> <first wrong argument, or 0>
 * Usage: fast_math_check [STRIDE]: every STRIDE-th float (default 1: every float, a few
 * minutes; `make check-math`). Built by tests/test_fast_math.py as
 * cc -O2 -DVSA2_SINGLE_PRECISION -Igenerated this.c -lm.
 */
#include <float.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsa2.c"

#ifndef VSA2_FAST_MATH
#error "build with VSA2_SINGLE_PRECISION and without VSA2_USE_LIBM"
#endif

typedef struct {
    const char *name;
    double ulp, abs_err;
    float at;
} worst;

static float from_bits(uint32_t b)
{
    float f;
    memcpy(&f, &b, sizeof f);
    return f;
}

static uint32_t to_bits(float f)
{
    uint32_t b;
    memcpy(&b, &f, sizeof b);
    return b;
}

/* Error of got against the exact (double) ref in ulps of the float nearest ref; abs_err
 * keeps the max of the error over scale (1: absolute, |ref|: relative). */
static void record(worst *w, float x, float got, double ref, double scale)
{
    const float r = (float)ref;
    const float ar = fabsf(r);
    const double ulp = ar < FLT_MIN ? ldexp(1.0, -149) : (double)(nextafterf(ar, INFINITY) - ar);
    const double e = fabs((double)got - ref);
    if (e / ulp > w->ulp || got != got) {
        w->ulp = got != got ? INFINITY : e / ulp;
        w->at = x;
    }
    if (e / scale > w->abs_err) {
        w->abs_err = e / scale;
    }
}

/* exp over the bit patterns b = 0, stride, 2 stride, ... < 2^32. */
static void check_exp(uint32_t stride)
{
    worst w = {"exp", 0, 0, 0};
    unsigned long wrong = 0, checked = 0;
    float first_wrong = 0.0f;
    uint64_t b;
    for (b = 0; b <= 0xffffffffu; b += stride) {
        const float x = from_bits((uint32_t)b);
        const float got = vsa2_expf(x);
        const double ref = exp((double)x);
        if (ref >= (double)FLT_MIN && (float)ref <= FLT_MAX) {
            record(&w, x, got, ref, ref);
        } else {
            /* NaN -> NaN, overflow -> +inf, below FLT_MIN -> +0 */
            const int ok = x != x ? got != got
                           : ref >= (double)FLT_MIN ? got == INFINITY
                                                    : got == 0.0f && !signbit(got);
            checked += 1;
            if (!ok && wrong++ == 0) {
                first_wrong = x;
            }
        }
    }
    printf("%s %.6g %.6g %.9g\n", w.name, w.ulp, w.abs_err, (double)w.at);
    printf("exp_edges %lu %lu %.9g\n", wrong, checked, (double)first_wrong);
}

int main(int argc, char **argv)
{
    const unsigned long stride_arg = argc > 1 ? strtoul(argv[1], NULL, 10) : 1ul;
    const uint32_t stride = stride_arg >= 1 && stride_arg < 1000000ul ? (uint32_t)stride_arg : 1u;
    worst ws = {"sin", 0, 0, 0}, wc = {"cos", 0, 0, 0}, wa = {"asin", 0, 0, 0};
    const uint32_t top_sc = to_bits(VSA2_PIO2_HI), top_as = to_bits(1.0f);
    unsigned long outside = 0;
    float first_outside = 0.0f;
    uint32_t b;
    int k;
    for (k = 0; k < 2; ++k) {
        const uint32_t sign = k ? 0x80000000u : 0u;
        for (b = 0; b <= top_sc; b += stride) {
            const float x = from_bits(b | sign);
            const vsa2_sincos_pair sc = vsa2_sincos(x);
            record(&ws, x, sc.s, sin((double)x), 1.0);
            record(&wc, x, sc.c, cos((double)x), 1.0);
        }
        for (b = 0; b <= top_as; b += stride) {
            const float x = from_bits(b | sign);
            record(&wa, x, vsa2_asinf(x), asin((double)x), 1.0);
        }
        for (b = top_as + 1; b <= 0x7fffffffu && b > top_as; b += stride) {
            const float x = from_bits(b | sign);
            const float y = vsa2_asinf(x);
            if (y == y && outside++ == 0) {
                first_outside = x;
            }
        }
    }
    printf("%s %.6g %.6g %.9g\n", ws.name, ws.ulp, ws.abs_err, (double)ws.at);
    printf("%s %.6g %.6g %.9g\n", wc.name, wc.ulp, wc.abs_err, (double)wc.at);
    printf("%s %.6g %.6g %.9g\n", wa.name, wa.ulp, wa.abs_err, (double)wa.at);
    printf("asin_outside %lu 0 %.9g\n", outside, (double)first_outside);
    check_exp(stride);
    return 0;
}
