/* Trajectory replay of vsa2_step; file formats in replay.h. */
#include "replay.h"

#include <stdint.h>
#include <string.h>

static const char in_magic[8] = {'V', 'S', 'A', '2', 'R', 'I', 'N', '4'};
static const char out_magic[8] = {'V', 'S', 'A', '2', 'R', 'O', 'U', 'T'};

#if defined(__arm__)
/* Stack probe: the words below the stack pointer at the call are painted before the step and
 * scanned after it; the lowest overwritten word gives the stack the call used (its own frames,
 * the libm functions it calls, and the call's return path). Bare metal, no interrupts: nothing
 * else writes below the stack pointer. */
#define PROBE_WORDS 1024u
#define PROBE_PAINT 0xA5C3E10Fu

static uintptr_t probe_paint(void)
{
    uintptr_t sp;
    volatile uint32_t *lo;
    unsigned i;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    lo = (volatile uint32_t *)(sp - 4u * PROBE_WORDS);
    for (i = 0; i < PROBE_WORDS; ++i) {
        lo[i] = PROBE_PAINT;
    }
    return sp;
}

static uint32_t probe_used(uintptr_t sp)
{
    const volatile uint32_t *lo = (const volatile uint32_t *)(sp - 4u * PROBE_WORDS);
    unsigned i = 0;
    while (i < PROBE_WORDS && lo[i] == PROBE_PAINT) {
        ++i;
    }
    return 4u * (PROBE_WORDS - i);
}
#define STEP_BODY()                                                                                         \
    do {                                                                                                    \
        const uintptr_t sp = probe_paint();                                                                 \
        uint32_t used;                                                                                      \
        *rc = vsa2_step(rt, x, tau);                                                                        \
        used = probe_used(sp);                                                                              \
        if (used > *stack) {                                                                                \
            *stack = used;                                                                                  \
        }                                                                                                   \
    } while (0)
#else
#define STEP_BODY()                                                                                         \
    do {                                                                                                    \
        (void)stack;                                                                                        \
        *rc = vsa2_step(rt, x, tau);                                                                        \
    } while (0)
#endif

/* probe_paint is inlined into the callers (static, one use each), so its stack pointer is
 * theirs at the call of vsa2_step. */
void vsa2_fw_step_free(vsa2_runtime *rt, const vsa2_real x[6], vsa2_real tau[2], int *rc, uint32_t *stack)
{
    STEP_BODY();
}

void vsa2_fw_step_react(vsa2_runtime *rt, const vsa2_real x[6], vsa2_real tau[2], int *rc, uint32_t *stack)
{
    STEP_BODY();
}

/* The code is stored after the call, so that the compiler keeps a call (not a tail jump) to count. */
void vsa2_fw_plan_eval(vsa2_plan *p, uint64_t k, vsa2_real qd[5], vsa2_real sd[3], int *rc)
{
    *rc = vsa2_plan_eval(p, k, qd, sd);
}

static uint32_t get_u32(const unsigned char *p)
{
    return (uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24;
}

static void put_u32(unsigned char *p, uint32_t v)
{
    p[0] = (unsigned char)(v & 0xFFu);
    p[1] = (unsigned char)(v >> 8 & 0xFFu);
    p[2] = (unsigned char)(v >> 16 & 0xFFu);
    p[3] = (unsigned char)(v >> 24 & 0xFFu);
}

static vsa2_real get_real(const unsigned char *in, size_t index)
{
    vsa2_real v;
    memcpy(&v, in + VSA2_FW_IN_HEADER + index * sizeof v, sizeof v);
    return v;
}

static void put_reals(unsigned char *p, const vsa2_real *v, size_t n)
{
    memcpy(p, v, n * sizeof *v);
}

size_t vsa2_fw_out_size(size_t n_steps)
{
    return VSA2_FW_OUT_HEADER + n_steps * VSA2_FW_OUT_RECORD;
}

size_t vsa2_fw_in_steps(const unsigned char *in, size_t in_len)
{
    size_t n, nc;
    if (in_len < VSA2_FW_IN_HEADER || memcmp(in, in_magic, sizeof in_magic) != 0 ||
        get_u32(in + 8) != sizeof(vsa2_real) || get_u32(in + 20) != 0u) {
        return 0;
    }
    n = get_u32(in + 12);
    nc = get_u32(in + 16);
    if (in_len != VSA2_FW_IN_HEADER +
                      (VSA2_FW_CFG_N + 6 + VSA2_FW_IN_RECORD * n + VSA2_FW_IN_COMMAND * nc) * sizeof(vsa2_real)) {
        return 0;
    }
    return n;
}

/* An int field stored as a real; a value no int holds reads as -1 (invalid for every int field). */
static int get_int(const unsigned char *in, size_t index)
{
    const vsa2_real v = get_real(in, index);
    return v >= VSA2_R(-1e9) && v <= VSA2_R(1e9) ? (int)v : -1;
}

/* Config elements in the file's order (replay.h): the generated element list. */
static void read_config(const unsigned char *in, vsa2_runtime_config *c, vsa2_real x0[6])
{
    size_t i = 0, j;
#define READ_REAL(m, id, law) c->m = get_real(in, i++);
#define READ_INT(m, id, law) c->m = get_int(in, i++);
    VSA2_RUNTIME_CONFIG_ELEMENTS(READ_REAL, READ_INT)
#undef READ_REAL
#undef READ_INT
    for (j = 0; j < 6; ++j) {
        x0[j] = get_real(in, i++);
    }
}

/* 1 if any derivative of the references is not zero: the generator is moving. */
static int ref_moving(const vsa2_real qd[5], const vsa2_real sd[3])
{
    return qd[1] != VSA2_R(0.0) || qd[2] != VSA2_R(0.0) || qd[3] != VSA2_R(0.0) || qd[4] != VSA2_R(0.0) ||
           sd[1] != VSA2_R(0.0) || sd[2] != VSA2_R(0.0);
}

/* Gives the commands of step k (from *next on) to the runtime and the accepted ones to the copy of
 * its plan; the code of the last one given, VSA2_FW_NO_COMMAND if none. */
static int give_commands(vsa2_runtime *rt, vsa2_plan *copy, const unsigned char *in, size_t base, size_t nc,
                         size_t *next, size_t k)
{
    int rc = VSA2_FW_NO_COMMAND;
    while (*next < nc) {
        const size_t at = base + VSA2_FW_IN_COMMAND * *next;
        const vsa2_real kc = get_real(in, at);
        vsa2_command cmd;
        if (!(kc <= (vsa2_real)k)) {
            break;
        }
        cmd.q = get_real(in, at + 1);
        cmd.dq = get_real(in, at + 2);
        cmd.sigma = get_real(in, at + 3);
        rc = vsa2_runtime_command(rt, &cmd);
        if (rc == VSA2_OK) {
            (void)vsa2_plan_command(copy, rt->steps, cmd.q, cmd.dq, cmd.sigma);
        }
        ++*next;
    }
    return rc;
}

int vsa2_fw_replay(vsa2_runtime *rt, const unsigned char *in, size_t in_len, unsigned char *out, size_t out_cap)
{
    vsa2_runtime_config cfg;
    vsa2_plan copy; /* the generator alone (commanded runs, replay.h) */
    vsa2_real x0[6];
    const size_t n = vsa2_fw_in_steps(in, in_len);
    size_t k, next = 0, nc, cmd_base;
    uint32_t stack = 0;
    int init_rc, commanded;
    if (n == 0) {
        return VSA2_FW_E_FORMAT;
    }
    if (out_cap < vsa2_fw_out_size(n)) {
        return VSA2_FW_E_SPACE;
    }
    nc = get_u32(in + 16);
    cmd_base = VSA2_FW_CFG_N + 6 + VSA2_FW_IN_RECORD * n;
    memset(&cfg, 0, sizeof cfg);
    read_config(in, &cfg, x0);
    init_rc = vsa2_runtime_init(rt, &cfg, x0);
    commanded = init_rc == VSA2_OK && cfg.reference == VSA2_REF_COMMAND;
    memcpy(&copy, &rt->plan, sizeof copy);
    for (k = 0; k < n; ++k) {
        unsigned char *rec = out + vsa2_fw_out_size(k);
        vsa2_real x[6], tau[2] = {VSA2_R(0.0), VSA2_R(0.0)}, v[5], qd[5], sd[3];
        vsa2_telemetry tm;
        int rc = init_rc, j, cmd_rc = VSA2_FW_NO_COMMAND;
        uint32_t gen = 0u;
        int mode_before = rt->mode;
        const size_t base = VSA2_FW_CFG_N + 6 + VSA2_FW_IN_RECORD * k;
        for (j = 0; j < 6; ++j) {
            x[j] = get_real(in, base + (size_t)j);
        }
        if (init_rc == VSA2_OK) {
            if (k > 0) { /* the torques that acted on the recorded plant (replay.h) */
                const vsa2_real applied[2] = {get_real(in, base - 2), get_real(in, base - 1)};
                (void)vsa2_step_applied(rt, applied);
            }
            cmd_rc = give_commands(rt, &copy, in, cmd_base, nc, &next, k);
            mode_before = rt->mode;
            if (commanded && mode_before == VSA2_MODE_TRACK) {
                const uint32_t stop = rt->steps >= copy.k_next ? (uint32_t)VSA2_FW_GEN_STOP : 0u;
                int gen_rc;
                vsa2_fw_plan_eval(&copy, rt->steps, qd, sd, &gen_rc);
                gen = VSA2_FW_GEN_EVALUATED | stop | (ref_moving(qd, sd) ? VSA2_FW_GEN_MOVING : 0u) |
                      (gen_rc != VSA2_OK ? VSA2_FW_GEN_MISMATCH : 0u);
            }
            if (mode_before == VSA2_MODE_REACT) {
                vsa2_fw_step_react(rt, x, tau, &rc, &stack);
            } else {
                vsa2_fw_step_free(rt, x, tau, &rc, &stack);
            }
            /* The runtime's reference of a free-motion step is the generator's (not in the step that
             * switched to the reaction: its reference is the reaction's). */
            if ((gen & VSA2_FW_GEN_EVALUATED) && rt->mode == VSA2_MODE_TRACK &&
                (memcmp(qd, rt->qd, sizeof qd) != 0 || memcmp(sd, rt->sd, sizeof sd) != 0)) {
                gen |= VSA2_FW_GEN_MISMATCH;
            }
        }
        (void)vsa2_runtime_telemetry(rt, &tm); /* writes every field, zeros if rt is not ready */
        v[0] = tau[0];
        v[1] = tau[1];
        v[2] = tm.r;
        v[3] = tm.r_filtered;
        v[4] = tm.tau_J;
        put_reals(rec, v, 5);
        put_u32(rec + 5 * sizeof(vsa2_real), (uint32_t)rc);
        put_u32(rec + 5 * sizeof(vsa2_real) + 4, (uint32_t)mode_before);
        put_u32(rec + 5 * sizeof(vsa2_real) + 8, (uint32_t)tm.mode);
        put_u32(rec + 5 * sizeof(vsa2_real) + 12, tm.faults);
        put_u32(rec + 5 * sizeof(vsa2_real) + 16, (uint32_t)cmd_rc);
        put_u32(rec + 5 * sizeof(vsa2_real) + 20, gen);
    }
    memcpy(out, out_magic, sizeof out_magic);
    put_u32(out + 8, (uint32_t)sizeof(vsa2_real));
    put_u32(out + 12, (uint32_t)n);
    put_u32(out + 16, (uint32_t)init_rc);
    put_u32(out + 20, (uint32_t)sizeof(vsa2_runtime));
    put_u32(out + 24, stack);
    put_u32(out + 28, 0u);
    return VSA2_FW_OK;
}
