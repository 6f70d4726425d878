/* vsa2_fast_math.h: the float sin, cos, asin and exp of the generated kernels (VSA2_FAST_MATH).
 *
 * Static C, not a template: `make generate` copies templates/vsa2_fast_math.h verbatim into
 * generated/, next to every library source that includes it (generated/vsa2.c and the arms'
 * generated/vsa2_<arm>.c), the way CasADi's code generator injects its runtime helpers. Edit it in
 * templates/ and regenerate. Internal: included once by each library source, after vsa2.h
 * (vsa2_real) and its libm macros (VSA2_SIN, VSA2_COS, VSA2_ASIN, VSA2_EXP); never by users.
 *
 * In float (VSA2_SINGLE_PRECISION) without VSA2_USE_LIBM it defines VSA2_FAST_MATH and points
 * those four macros at the functions below; otherwise it defines only vsa2_sincos_pair and empty
 * VSA2_INLINE_MATH / VSA2_OUT_OF_LINE, and the kernels call libm. */
#ifndef VSA2_FAST_MATH_H
#define VSA2_FAST_MATH_H

#include <math.h>

#if defined(VSA2_SINGLE_PRECISION) && !defined(VSA2_USE_LIBM)
#define VSA2_FAST_MATH 1
#undef VSA2_SIN
#define VSA2_SIN vsa2_sinf
#undef VSA2_COS
#define VSA2_COS vsa2_cosf
#undef VSA2_ASIN
#define VSA2_ASIN vsa2_asinf
#undef VSA2_EXP
#define VSA2_EXP vsa2_expf
#endif

/* sin and cos of one argument, for the kernels' VSA2_SINCOS(x) (one call, one reduction). */
typedef struct {
    vsa2_real s, c;
} vsa2_sincos_pair;

#if defined(VSA2_FAST_MATH) && defined(__GNUC__)
/* VSA2_INLINE_MATH marks the kernels of the control step (track, robust): flatten inlines every
 * call its body makes, so it gets its own copy of the common path of each sin/cos pair, while the
 * other kernels call the functions below out of line (copies in every kernel would cost kilobytes
 * of flash for the kernels called once at init). VSA2_OUT_OF_LINE keeps two calls in the track
 * kernel too: the rare wide sin/cos range, and asin (inline it costs more flash than the step
 * gains). The measured trade-offs: docs/bench.md and docs/robust.md (their cost tables). */
#define VSA2_INLINE_MATH  __attribute__((flatten))
#define VSA2_OUT_OF_LINE  __attribute__((noinline))
#define VSA2_MAYBE_UNUSED __attribute__((unused))
#else
#define VSA2_INLINE_MATH
#define VSA2_OUT_OF_LINE
#define VSA2_MAYBE_UNUSED
#endif
#ifdef VSA2_FAST_MATH
/* Float sin, cos, asin and exp without libm on the kernels' arguments (VSA2_USE_LIBM restores
 * libm). The half deflections phi_i/2 lie in |x| < pi/2 (the static bound |phi_i| < pi):
 * |x| <= pi/4 takes the two minimax polynomials directly, pi/4 < |x| <= pi/2 those of
 * pi/2 - |x| (cos x = sin(pi/2 - |x|), pi/2 in two parts, the subtraction exact); other
 * arguments (q) go to libm. asin: |x| <= 1/2 directly, else pi/2 - 2 asin(sqrt((1 - |x|)/2))
 * (1 - |x| exact), one minimax polynomial on [0, 1/2]. The polynomials are odd (sin, asin) or
 * even (cos), so the direct paths need no sign fix. Coefficients: relative-error minimax fits
 * (Lawson), rounded to float; tests/test_fast_math.py checks every float of the domain against
 * libm in double (max errors in docs/bench.md). */
#define VSA2_PIO2_HI 1.57079637050628662109375f
#define VSA2_PIO2_LO (-4.37113900018624283e-8f)
#define VSA2_PIO4    0.785398185253143310546875f

/* sin and cos on [-pi/4, pi/4], Horner in z = r * r (shared when both are inline), each step a
 * multiply-add (VSA2_FMA, vsa2.h): sin 2 mul 3 multiply-adds, cos 1 mul 5 multiply-adds. */
static float vsa2_sin_pio4(float r)
{
    const float z = r * r;
    const float q = VSA2_FMA(z, VSA2_FMA(z, -0.00019515279564075172f, 0.00833216030150652f), -0.16666655242443085f);
    return VSA2_FMA(r * z, q, r);
}

static float vsa2_cos_pio4(float r)
{
    const float z = r * r;
    const float q = VSA2_FMA(z, VSA2_FMA(z, 2.4383563868468627e-05f, -0.001388668199069798f), 0.04166661947965622f);
    return VSA2_FMA(z, VSA2_FMA(z, q, -0.5f), 1.0f);
}

/* pi/4 < |x| <= pi/2: the polynomials of pi/2 - |x|, cos and sin swapped, the sign of x on
 * sin; beyond (and NaN): libm. Off the common path, with the stack frame of the libm calls. */
static VSA2_OUT_OF_LINE vsa2_sincos_pair vsa2_sincos_wide(float x)
{
    const float a = fabsf(x);
    vsa2_sincos_pair out;
    if (a <= VSA2_PIO2_HI) {
        const float r = (VSA2_PIO2_HI - a) + VSA2_PIO2_LO;
        const float c = vsa2_cos_pio4(r);
        out.s = x < 0.0f ? -c : c;
        out.c = vsa2_sin_pio4(r);
    } else {
        out.s = sinf(x);
        out.c = cosf(x);
    }
    return out;
}

/* The common range |x| <= pi/4: a leaf, one compare, the two polynomials of x. */
static vsa2_sincos_pair vsa2_sincos(float x)
{
    vsa2_sincos_pair out;
    if (fabsf(x) <= VSA2_PIO4) {
        out.s = vsa2_sin_pio4(x);
        out.c = vsa2_cos_pio4(x);
    } else {
        out = vsa2_sincos_wide(x);
    }
    return out;
}

/* The same values for |x| <= pi/2 without a call: the wide range's polynomials inline too (the
 * robust law's link angles, q and q_d, pass pi/4: the paper's motion after 2.5 s). Beyond pi/2 (and
 * NaN): the wide path. Unused by the arm's sources. */
static VSA2_MAYBE_UNUSED vsa2_sincos_pair vsa2_sincos_full(float x)
{
    const float a = fabsf(x);
    vsa2_sincos_pair out;
    if (a <= VSA2_PIO4) {
        out.s = vsa2_sin_pio4(x);
        out.c = vsa2_cos_pio4(x);
    } else if (a <= VSA2_PIO2_HI) {
        const float r = (VSA2_PIO2_HI - a) + VSA2_PIO2_LO;
        const float c = vsa2_cos_pio4(r);
        out.s = x < 0.0f ? -c : c;
        out.c = vsa2_sin_pio4(r);
    } else {
        out = vsa2_sincos_wide(x);
    }
    return out;
}

/* sin, cos and asin: a library's kernels may call only some of them (unused: no warning, no code). */
static VSA2_MAYBE_UNUSED float vsa2_sinf(float x)
{
    return vsa2_sincos(x).s;
}

static VSA2_MAYBE_UNUSED float vsa2_cosf(float x)
{
    return vsa2_sincos(x).c;
}

/* asin on [-1/2, 1/2] from z and z2 = z * z: 1 mul 5 multiply-adds. inline: GCC otherwise keeps
 * it out of line (two callers in vsa2_asinf), a call and return on every asin. */
static inline float vsa2_asin_half(float z, float z2)
{
    const float q = VSA2_FMA(z2, VSA2_FMA(z2, 0.042166341096162796f, 0.024179495871067047f), 0.045470379292964935f);
    return VSA2_FMA(z * z2, VSA2_FMA(z2, VSA2_FMA(z2, q, 0.07495297491550446f), 0.16666752099990845f), z);
}

/* A leaf: 1 compare and the polynomial of x for |x| <= 1/2; else 2 compares, 1 sqrt, 2 mul,
 * 3 add, the polynomial and the sign of x. */
static VSA2_MAYBE_UNUSED VSA2_OUT_OF_LINE float vsa2_asinf(float x)
{
    const float a = fabsf(x);
    if (a <= 0.5f) {
        return vsa2_asin_half(x, x * x);
    }
    if (!(a <= 1.0f)) {
        return NAN; /* NaN and |x| > 1, as libm */
    }
    {
        const float z2 = (1.0f - a) * 0.5f;
        /* z2 >= 0: fabsf changes nothing but shows it to the compiler, so sqrtf needs no
         * errno path (a call, and a stack frame around it). */
        const float z = sqrtf(fabsf(z2));
        const float p = (VSA2_PIO2_HI - 2.0f * vsa2_asin_half(z, z2)) + VSA2_PIO2_LO;
        return x < 0.0f ? -p : p;
    }
}

/* exp for the reference kernel and the observer's init (every library source calls it), any
 * argument. x = k ln2 + r with k = round(x/ln2) (the 1.5 * 2^23 shift rounds) and ln2 in two
 * parts, the high one with 9 trailing zero bits (k times it and the subtraction are exact for
 * |k| <= 128); exp(r) = 1 + r + r^2/2 + r^3 q(r) on |r| <= ln2/2 (q of degree 3,
 * relative-error minimax); k is then added to the exponent field (exact while the result is
 * normal). x above ln FLT_MAX gives +inf, NaN stays NaN, and results below FLT_MIN (x < ln
 * FLT_MIN) flush to +0: the reference's 1/(1 + exp) needs no subnormals. The bits are read
 * through a union with unsigned int, which must be as wide as float (checked below; otherwise
 * build with VSA2_USE_LIBM). */
typedef char vsa2_expf_needs_32bit_unsigned[sizeof(unsigned int) == sizeof(float) ? 1 : -1];
typedef union {
    float f;
    unsigned int u;
} vsa2_float_bits;

static float vsa2_expf(float x)
{
    const float shift = 12582912.0f; /* 1.5 * 2^23: x/ln2 + shift is rounded to an integer */
    vsa2_float_bits k, e;
    float kf, r, q;
    if (!(x <= 88.72283172607421875f)) {
        return x + HUGE_VALF; /* +inf above the largest finite result; NaN stays NaN */
    }
    if (x < -87.33654022216796875f) {
        return 0.0f; /* below FLT_MIN: flushed */
    }
    k.f = x * 1.44269502162933349609375f + shift; /* bits: those of shift plus k */
    kf = k.f - shift;
    r = (x - kf * 0.693145751953125f) - kf * 1.428606765330187e-06f;
    q = VSA2_FMA(r, VSA2_FMA(r, VSA2_FMA(r, 0.0013863781932741404f, 0.008367480710148811f), 0.041667237877845764f),
                 0.16666534543037415f);
    e.f = 1.0f + VSA2_FMA(r * r, VSA2_FMA(r, q, 0.5f), r); /* Horner, each step a multiply-add */
    e.u += k.u << 23; /* shift's bits all lie at or above bit 22: only k lands in the exponent */
    return e.f;
}
#endif

#endif /* VSA2_FAST_MATH_H */
