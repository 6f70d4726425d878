/* Trajectory replay of vsa2_step; file formats in replay.h. */
#include "replay.h"

#include <stdint.h>
#include <string.h>

static const char in_magic[8] = {'V', 'S', 'A', '2', 'R', 'I', 'N', '3'};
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
    size_t n;
    if (in_len < VSA2_FW_IN_HEADER || memcmp(in, in_magic, sizeof in_magic) != 0 ||
        get_u32(in + 8) != sizeof(vsa2_real)) {
        return 0;
    }
    n = get_u32(in + 12);
    if (in_len != VSA2_FW_IN_HEADER + (VSA2_FW_CFG_N + 6 + VSA2_FW_IN_RECORD * n) * sizeof(vsa2_real)) {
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

int vsa2_fw_replay(vsa2_runtime *rt, const unsigned char *in, size_t in_len, unsigned char *out, size_t out_cap)
{
    vsa2_runtime_config cfg;
    vsa2_real x0[6];
    const size_t n = vsa2_fw_in_steps(in, in_len);
    size_t k;
    uint32_t stack = 0;
    int init_rc;
    if (n == 0) {
        return VSA2_FW_E_FORMAT;
    }
    if (out_cap < vsa2_fw_out_size(n)) {
        return VSA2_FW_E_SPACE;
    }
    memset(&cfg, 0, sizeof cfg);
    read_config(in, &cfg, x0);
    init_rc = vsa2_runtime_init(rt, &cfg, x0);
    for (k = 0; k < n; ++k) {
        unsigned char *rec = out + vsa2_fw_out_size(k);
        vsa2_real x[6], tau[2] = {VSA2_R(0.0), VSA2_R(0.0)}, v[5];
        vsa2_telemetry tm;
        int rc = init_rc, j;
        const int mode_before = rt->mode;
        const size_t base = VSA2_FW_CFG_N + 6 + VSA2_FW_IN_RECORD * k;
        for (j = 0; j < 6; ++j) {
            x[j] = get_real(in, base + (size_t)j);
        }
        if (init_rc == VSA2_OK) {
            if (k > 0) { /* the torques that acted on the recorded plant (replay.h) */
                const vsa2_real applied[2] = {get_real(in, base - 2), get_real(in, base - 1)};
                (void)vsa2_step_applied(rt, applied);
            }
            if (mode_before == VSA2_MODE_REACT) {
                vsa2_fw_step_react(rt, x, tau, &rc, &stack);
            } else {
                vsa2_fw_step_free(rt, x, tau, &rc, &stack);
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
