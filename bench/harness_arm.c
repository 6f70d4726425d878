/*
 * Bare-metal benchmark harness for Cortex-M under QEMU (mps2-an386 = M4F, mps2-an500 = M7),
 * started by the firmware's c_runtime/startup_cm.c. For every variant in bench_variants[]
 * (then for a null step that returns at once, to calibrate the loop), it runs one pass over
 * the cases between calls of bench_mark_begin() and bench_mark_end(). The instruction counter
 * plugin (firmware/qemu_insn_plugin.c) is given the addresses of those two functions and
 * prints "M 0 n" / "M 1 n" at each call; vsa2gen/bench/measure.py turns the differences into
 * instructions per step. The console line "bench <id> <failed steps>" names each segment.
 * Exit status: the number of variants with a failed init or step.
 */
#include "bench.h"
#include "semihost.h"

extern const bench_variant *const bench_variants[];
extern const bench_problem bench_problem_data;

void bench_mark_begin(void) __attribute__((noinline));
void bench_mark_end(void) __attribute__((noinline));

/* Distinct stores keep the two markers distinct functions (no identical-code folding). */
static volatile int bench_mark_word;

void bench_mark_begin(void)
{
    bench_mark_word = 1;
}

void bench_mark_end(void)
{
    bench_mark_word = 2;
}

static int bench_null_step(void *ctx, int i) __attribute__((noinline));
static int bench_null_step(void *ctx, int i)
{
    (void)ctx;
    return i < 0;
}

/* Room for the largest context; the link fails if a variant's context outgrows it. */
static union {
    double d;
    unsigned char b[BENCH_CTX_BYTES];
} bench_ctx_buf;

static void put_line(const char *id, int value)
{
    char buf[96];
    char digits[12];
    int n = 0, k = 0;
    const char *s = "bench ";
    unsigned int u = value < 0 ? (unsigned int)(-value) : (unsigned int)value;
    while (*s && n < 60) {
        buf[n++] = *s++;
    }
    while (*id && n < 80) {
        buf[n++] = *id++;
    }
    buf[n++] = ' ';
    if (value < 0) {
        buf[n++] = '-';
    }
    do {
        digits[k++] = (char)('0' + (int)(u % 10u));
        u /= 10u;
    } while (u && k < 11);
    while (k) {
        buf[n++] = digits[--k];
    }
    buf[n++] = '\n';
    buf[n] = '\0';
    vsa2_sh_write0(buf);
}

static int run(int (*step)(void *, int), void *ctx)
{
    int i, bad = 0;
    bench_mark_begin();
    for (i = 0; i < bench_problem_data.n_cases; ++i) {
        bad += step(ctx, i) != 0;
    }
    bench_mark_end();
    return bad;
}

int main(void)
{
    int k, failed = 0;
    for (k = 0; bench_variants[k]; ++k) {
        const bench_variant *v = bench_variants[k];
        int bad;
        if (v->ctx_size > sizeof bench_ctx_buf.b || v->init(bench_ctx_buf.b, &bench_problem_data) != 0) {
            put_line(v->id, -1);
            ++failed;
            continue;
        }
        bad = run(v->step, bench_ctx_buf.b);
        put_line(v->id, bad);
        failed += bad != 0;
    }
    put_line("null", run(bench_null_step, bench_ctx_buf.b));
    return failed;
}
