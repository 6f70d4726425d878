/*
 * libFuzzer target for commanded motion: vsa2_runtime_command interleaved with vsa2_step (build once
 * per precision; -DVSA2_SINGLE_PRECISION for float). See docs/firmware.md ("Fuzzing").
 *
 * The input is read as a program. Header: byte 0 the law (even: robust, odd: paper) and the
 * reference (byte 0 >= 248: the profile, whose commands are refused), byte 1 the period (bit 0:
 * 1e-3 or 1e-4 s), whether the watchdog is on (bit 1: t_watchdog 40 periods) and the reaction
 * (bit 2: the measurement below does not obey the plant, so the residual soon detects), then the
 * limits v_max .. sigma_acc_max and q_range as reals around the runtime's defaults (scaled by
 * 2^((op - 144) / 32): from 1/16 to 16 times; the real reader below). Then up to 255 operations, one
 * opcode byte each:
 *   op % 4 == 0..2: a step; the measurement is the reference state (q_d with the deflections of
 *     the initial state, dq_d on every rate), moved by a reader real (0 most of the time);
 *   op % 4 == 3: a command, its class from op / 4 % 8: 0..3 valid (q in q_range, |dq| <= v_max,
 *     sigma inside the law's interval; goals at rest, streamed setpoints, at the bounds), 4 a
 *     NaN/inf field, 5 q outside q_range, 6 |dq| above v_max, 7 sigma outside the interval (the
 *     generator's vsa2_plan.lim.sigma_range, which vsa2_runtime.c sets from the law); op / 32 == 7
 *     instead: a null command, a null runtime, or an uninitialised runtime.
 * A real takes one opcode byte: 0..15 a special value (NaN, +-inf, +-0, huge, tiny, the bounds),
 * otherwise the nominal value scaled as above, with a finer offset from the next byte.
 *
 * Checked (abort() otherwise, which libFuzzer reports with the input):
 *   - every command's code is one vsa2_runtime_command documents, in its order: VSA2_E_RANGE for
 *     misuse, VSA2_E_MODE for the profile or mode REACT/FAULT, VSA2_E_NONFINITE for a NaN/inf
 *     field, VSA2_E_RANGE for a value out of range; a valid command in TRACK is VSA2_OK or
 *     VSA2_E_RANGE (a plan too long for the precision: limits 16 times apart allow it);
 *   - a refused command changes nothing: the runtime is byte-identical after it (so every later
 *     step is bit-identical to a run without it); an accepted one clears VSA2_FAULT_STALE;
 *   - every step: a documented code, finite torques within tau_max, finite telemetry (no NaN out);
 *     in free motion the reference within q_range and every derivative within its limit (float:
 *     1e-5 relative; the planner runs 32 ulps inside them, docs/runtime.md);
 *   - STALE only with the watchdog on.
 * Sanitizers (address, undefined) catch the rest. Hand-written test code: libc allowed here.
 */
#include <math.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsa2.h"
#include "vsa2_runtime.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

#define FC_CHECK(cond)                                                                                   \
    do {                                                                                                 \
        if (!(cond)) {                                                                                   \
            fprintf(stderr, "fuzz_command: check failed at line %d: %s\n", __LINE__, #cond);            \
            abort();                                                                                     \
        }                                                                                                \
    } while (0)

typedef struct {
    const uint8_t *p;
    size_t n;
} reader;

static uint8_t rd_byte(reader *r, uint8_t dflt)
{
    if (r->n == 0) {
        return dflt;
    }
    --r->n;
    return *r->p++;
}

/* A real around `nominal` (the reader of the header comment); 144 (and no input) gives nominal. */
static vsa2_real rd_real(reader *r, double nominal, double lo, double hi)
{
    const uint8_t op = rd_byte(r, 144);
    double v;
    switch (op) {
    case 0:
        return (vsa2_real)NAN;
    case 1:
        return (vsa2_real)INFINITY;
    case 2:
        return -(vsa2_real)INFINITY;
    case 3:
        return (vsa2_real)0.0;
    case 4:
        return -(vsa2_real)0.0;
    case 5:
        return (vsa2_real)1e30;
    case 6:
        return (vsa2_real)-1e30;
    case 7:
        return (vsa2_real)1e-30;
    case 8:
    case 9:
        return (vsa2_real)lo;
    case 10:
    case 11:
        return (vsa2_real)hi;
    default:
        break;
    }
    if (op < 16) {
        return (vsa2_real)nominal;
    }
    v = nominal * pow(2.0, ((double)op - 144.0) / 32.0) * (1.0 + 1e-3 * ((double)rd_byte(r, 128) - 128.0) / 128.0);
    return (vsa2_real)v;
}

/* A value uniformly placed in [lo, hi] by two bytes (0 and 65535: the ends exactly). */
static vsa2_real rd_in(reader *r, vsa2_real lo, vsa2_real hi)
{
    const unsigned u = (unsigned)rd_byte(r, 128) << 8 | rd_byte(r, 0);
    if (u == 0u) {
        return lo;
    }
    if (u == 65535u) {
        return hi;
    }
    return lo + (hi - lo) * ((vsa2_real)u / (vsa2_real)65535.0);
}

static int finite_all(const vsa2_real *v, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(v[i])) {
            return 0;
        }
    }
    return 1;
}

static int within(vsa2_real v, vsa2_real lim)
{
#ifdef VSA2_SINGLE_PRECISION
    return fabsf(v) <= lim * 1.00001f;
#else
    return fabs(v) <= lim * (1.0 + 1e-9);
#endif
}

typedef struct {
    vsa2_runtime_config cfg;
    vsa2_runtime rt;
    vsa2_real phi0[2]; /* the initial deflections, kept by the measurement */
} harness;

/* The command of class `cls` (header comment), and whether its values are finite and in range. */
static void rd_command(reader *r, const harness *h, int cls, vsa2_command *c, int *finite, int *in_range)
{
    const vsa2_plan_limits *lim = &h->rt.plan.lim;
    const vsa2_real lo = lim->sigma_range[0], hi = lim->sigma_range[1];
    const vsa2_real span = lim->q_range[1] - lim->q_range[0];
    c->q = rd_in(r, lim->q_range[0], lim->q_range[1]);
    c->dq = (cls & 1) ? rd_in(r, -lim->v_max, lim->v_max) : (vsa2_real)0.0;
    c->sigma = rd_in(r, lo + (hi - lo) * (vsa2_real)1e-6, hi - (hi - lo) * (vsa2_real)1e-6);
    switch (cls) {
    case 4: {
        const uint8_t which = rd_byte(r, 0) % 3u;
        const vsa2_real bad = (rd_byte(r, 0) & 1u) ? (vsa2_real)NAN : (rd_byte(r, 0) & 1u) ? -(vsa2_real)INFINITY
                                                                                           : (vsa2_real)INFINITY;
        if (which == 0u) {
            c->q = bad;
        } else if (which == 1u) {
            c->dq = bad;
        } else {
            c->sigma = bad;
        }
        break;
    }
    case 5:
        c->q = (rd_byte(r, 0) & 1u) ? lim->q_range[1] + span * rd_in(r, (vsa2_real)1e-6, (vsa2_real)2.0)
                                    : lim->q_range[0] - span * rd_in(r, (vsa2_real)1e-6, (vsa2_real)2.0);
        break;
    case 6:
        c->dq = lim->v_max * rd_in(r, (vsa2_real)1.0001, (vsa2_real)10.0) * ((rd_byte(r, 0) & 1u) ? -1 : 1);
        break;
    case 7:
        c->sigma = (rd_byte(r, 0) & 1u) ? hi * rd_in(r, (vsa2_real)1.0, (vsa2_real)3.0)
                                        : lo * rd_in(r, (vsa2_real)0.0, (vsa2_real)1.0);
        break;
    default:
        break;
    }
    *finite = isfinite(c->q) && isfinite(c->dq) && isfinite(c->sigma);
    *in_range = c->q >= lim->q_range[0] && c->q <= lim->q_range[1] && fabs((double)c->dq) <= (double)lim->v_max &&
                c->sigma > lo && c->sigma < hi;
}

static void do_command(reader *r, harness *h, uint8_t op)
{
    static vsa2_runtime before; /* static: two runtimes do not fit a small fuzzer stack comfortably */
    vsa2_command c;
    int rc, finite = 1, in_range = 1;
    if (op / 32u == 7u) { /* misuse */
        const uint8_t which = rd_byte(r, 0) % 3u;
        vsa2_runtime blank;
        memset(&c, 0, sizeof c);
        memcpy(&before, &h->rt, sizeof before);
        if (which == 0u) {
            rc = vsa2_runtime_command(&h->rt, NULL);
        } else if (which == 1u) {
            rc = vsa2_runtime_command(NULL, &c);
        } else {
            memset(&blank, 0, sizeof blank);
            rc = vsa2_runtime_command(&blank, &c);
        }
        FC_CHECK(rc == VSA2_E_RANGE);
        FC_CHECK(memcmp(&before, &h->rt, sizeof before) == 0);
        return;
    }
    rd_command(r, h, (int)(op / 4u % 8u), &c, &finite, &in_range);
    memcpy(&before, &h->rt, sizeof before);
    rc = vsa2_runtime_command(&h->rt, &c);
    if (h->cfg.reference != VSA2_REF_COMMAND || before.mode != VSA2_MODE_TRACK) {
        FC_CHECK(rc == VSA2_E_MODE);
    } else if (!finite) {
        FC_CHECK(rc == VSA2_E_NONFINITE);
    } else if (!in_range) {
        FC_CHECK(rc == VSA2_E_RANGE);
    } else {
        FC_CHECK(rc == VSA2_OK || rc == VSA2_E_RANGE);
    }
    if (rc == VSA2_OK) {
        FC_CHECK(!(h->rt.faults & VSA2_FAULT_STALE));
    } else {
        FC_CHECK(memcmp(&before, &h->rt, sizeof before) == 0); /* refused: nothing changed */
    }
}

static void do_step(reader *r, harness *h)
{
    const vsa2_runtime_config *c = &h->cfg;
    vsa2_telemetry tm;
    vsa2_real x[6], tau[2] = {1, 1};
    const vsa2_real dx = rd_byte(r, 0) < 224 ? (vsa2_real)0.0 : rd_real(r, 1e-3, -1e-3, 1e-3);
    const int mode_before = h->rt.mode;
    int rc, i;
    (void)vsa2_runtime_telemetry(&h->rt, &tm);
    /* The plant follows the reference exactly (so the runtime stays in free motion), plus dx. */
    x[2] = tm.qd[0] + dx;
    x[0] = x[2] + h->phi0[0];
    x[1] = x[2] + h->phi0[1];
    x[3] = x[4] = x[5] = tm.qd[1];
    rc = vsa2_step(&h->rt, x, tau);
    FC_CHECK(rc == VSA2_OK || rc == VSA2_E_NONFINITE || rc == VSA2_E_RANGE || rc == VSA2_E_SINGULAR);
    FC_CHECK(finite_all(tau, 2) && fabs((double)tau[0]) <= (double)c->tau_max && fabs((double)tau[1]) <= (double)c->tau_max);
    FC_CHECK(vsa2_runtime_telemetry(&h->rt, &tm) == VSA2_OK);
    FC_CHECK(isfinite(tm.r) && isfinite(tm.r_filtered) && isfinite(tm.tau_J) && isfinite(tm.sigma_ref));
    FC_CHECK(finite_all(tm.qd, 5) && finite_all(tm.sd, 3) && finite_all(tm.tau_law, 2));
    FC_CHECK(c->t_watchdog > 0 || !(tm.faults & VSA2_FAULT_STALE));
    if (c->reference == VSA2_REF_COMMAND && mode_before == VSA2_MODE_TRACK && tm.mode == VSA2_MODE_TRACK) {
        const vsa2_real lim[4] = {c->v_max, c->a_max, c->j_max, c->s_max};
        FC_CHECK(tm.qd[0] >= c->q_range[0] && tm.qd[0] <= c->q_range[1]);
        for (i = 0; i < 4; ++i) {
            FC_CHECK(within(tm.qd[i + 1], lim[i]));
        }
        FC_CHECK(within(tm.sd[1], c->sigma_rate_max) && within(tm.sd[2], c->sigma_acc_max));
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static harness h;
    reader r;
    uint8_t b0, b1, n;
    vsa2_real x0[6];
    int k;
    r.p = data;
    r.n = size;
    b0 = rd_byte(&r, 0);
    b1 = rd_byte(&r, 0);
    FC_CHECK(vsa2_runtime_config_default(&h.cfg, (b1 & 1u) ? VSA2_R(1e-3) : VSA2_R(1e-4)) == VSA2_OK);
    h.cfg.law = (b0 & 1u) ? VSA2_LAW_PAPER : VSA2_LAW_ROBUST;
    h.cfg.reference = b0 >= 248u ? VSA2_REF_PROFILE : VSA2_REF_COMMAND;
    h.cfg.reaction_enabled = (b1 & 4u) ? 1 : 0; /* off: a detection keeps free motion (and commands) */
    h.cfg.t_watchdog = (b1 & 2u) ? VSA2_R(40.0) * h.cfg.dt : VSA2_R(0.0);
    h.cfg.v_max = rd_real(&r, (double)h.cfg.v_max, 0.0, 1e3);
    h.cfg.a_max = rd_real(&r, (double)h.cfg.a_max, 0.0, 1e4);
    h.cfg.j_max = rd_real(&r, (double)h.cfg.j_max, 0.0, 1e5);
    h.cfg.s_max = rd_real(&r, (double)h.cfg.s_max, 0.0, 1e7);
    h.cfg.sigma_rate_max = rd_real(&r, (double)h.cfg.sigma_rate_max, 0.0, 1e6);
    h.cfg.sigma_acc_max = rd_real(&r, (double)h.cfg.sigma_acc_max, 0.0, 1e8);
    h.cfg.q_range[0] = -rd_real(&r, -(double)h.cfg.q_range[0], 0.0, 10.0);
    h.cfg.q_range[1] = rd_real(&r, (double)h.cfg.q_range[1], 0.0, 10.0);
    /* The initial state: the link at 0 (or the middle of a range that excludes it), at rest, with
     * a symmetric preload of 0.6 rad (a stiffness inside both laws' intervals). */
    h.phi0[0] = VSA2_R(0.6);
    h.phi0[1] = VSA2_R(-0.6);
    x0[2] = h.cfg.q_range[0] <= 0 && h.cfg.q_range[1] >= 0 ? VSA2_R(0.0)
                                                            : VSA2_R(0.5) * (h.cfg.q_range[0] + h.cfg.q_range[1]);
    if (!isfinite(x0[2])) {
        x0[2] = VSA2_R(0.0);
    }
    x0[0] = x0[2] + h.phi0[0];
    x0[1] = x0[2] + h.phi0[1];
    x0[3] = x0[4] = x0[5] = VSA2_R(0.0);
    memset(&h.rt, 0, sizeof h.rt);
    if (vsa2_runtime_init(&h.rt, &h.cfg, x0) != VSA2_OK) {
        return 0; /* limits the config check refuses: the config's own fuzzing is fuzz_api.c's */
    }
    n = rd_byte(&r, 0);
    for (k = 0; k < (int)n; ++k) {
        const uint8_t op = rd_byte(&r, 0);
        if (op % 4u == 3u) {
            do_command(&r, &h, op);
        } else {
            do_step(&r, &h);
        }
    }
    return 0;
}
