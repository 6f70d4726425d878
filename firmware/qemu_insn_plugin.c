/*
 * QEMU TCG plugin: counts executed guest instructions; records the running count each time
 * the guest executes one of up to 8 marker addresses; and counts, per address range (e.g. one
 * per function, from `nm -S`), the instructions executed inside it (a flat profile). Used by
 * `make firmware` to measure instructions per vsa2_step; see docs/firmware.md.
 *
 *   qemu-system-arm ... -plugin build/qemu-plugin/libinsn.so,mark=0x1234,mark=0x1240,out=FILE
 *
 * Arguments (each may be omitted or repeated):
 *   mark=ADDR        guest virtual address (hex with 0x, or decimal) of an instruction to watch;
 *                    for a Thumb function give its symbol value with or without the low bit set.
 *   range=START:END  count the instructions at addresses START <= pc < END (up to 1024 ranges,
 *                    they must not overlap).
 *   out=FILE         where to write the results (default: QEMU's log, shown with `-d plugin`).
 *   snap=1           at every marker, also write how often each instruction address has
 *                    executed so far (the cycle model of vsa2gen/bench/cycles.py weighs the
 *                    difference of two snapshots).
 * Output, one record per line:
 *   M <k> <n>  marker k (0-based, in argument order) executed after n instructions
 *   R <k> <n>  n instructions executed inside range k (at exit, ranges in argument order)
 *   T <n>      total instructions executed (at exit)
 *   P <pc> <n> (snap=1, after each M record) instruction at hex address pc executed n times so
 *              far; an address translated more than once has one record per translation
 * n counts the instructions that executed before the marked one; the difference between two
 * records is the instructions in between, the first marked one included, the second excluded.
 * Counts are exact for a single vCPU (every mps2 board); conditional instructions skipped by an
 * IT block count as executed, as they occupy an issue slot on the core too.
 */
#include <errno.h>
#include <inttypes.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "qemu_plugin_api.h"

VSA2_QEMU_PLUGIN_EXPORT int qemu_plugin_version = VSA2_QEMU_PLUGIN_VERSION;

#define MAX_MARKS 8
#define MAX_RANGES 1024
#define SNAP_BLOCK 4096

/* Per-instruction counters of snap=1, in blocks that never move (QEMU holds their addresses). */
typedef struct snap_block {
    uint64_t pc[SNAP_BLOCK];
    uint64_t count[SNAP_BLOCK];
    unsigned used;
    struct snap_block *next;
} snap_block;

typedef struct {
    uint64_t count;                /* instructions executed so far (inline counter) */
    uint64_t marks[MAX_MARKS];     /* watched addresses, low (Thumb) bit cleared */
    unsigned n_marks;
    uint64_t lo[MAX_RANGES], hi[MAX_RANGES]; /* profile ranges [lo, hi) */
    uint64_t in_range[MAX_RANGES]; /* instructions executed in each range (inline counters) */
    unsigned n_ranges;
    FILE *out;                     /* NULL: write through qemu_plugin_outs */
    int snap;                      /* snap=1 */
    snap_block *blocks;            /* newest first */
} counter;

static counter state;

static void emit(const char *line)
{
    if (state.out) {
        fputs(line, state.out);
    } else {
        qemu_plugin_outs(line);
    }
}

static void on_mark(unsigned int vcpu_index, void *userdata)
{
    char line[64];
    const snap_block *b;
    unsigned i;
    (void)vcpu_index;
    snprintf(line, sizeof line, "M %u %" PRIu64 "\n", (unsigned)(uintptr_t)userdata, state.count);
    emit(line);
    for (b = state.blocks; state.snap && b; b = b->next) {
        for (i = 0; i < b->used; ++i) {
            if (b->count[i]) {
                snprintf(line, sizeof line, "P %" PRIx64 " %" PRIu64 "\n", b->pc[i], b->count[i]);
                emit(line);
            }
        }
    }
}

/* A new per-instruction counter for pc, or NULL when out of memory. */
static uint64_t *snap_counter(uint64_t pc)
{
    snap_block *b = state.blocks;
    if (!b || b->used == SNAP_BLOCK) {
        b = calloc(1, sizeof *b);
        if (!b) {
            return NULL;
        }
        b->next = state.blocks;
        state.blocks = b;
    }
    b->pc[b->used] = pc;
    return &b->count[b->used++];
}

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    size_t i, n = qemu_plugin_tb_n_insns(tb);
    (void)id;
    for (i = 0; i < n; ++i) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        uint64_t pc = qemu_plugin_insn_vaddr(insn);
        unsigned k;
        /* The marker callback is registered before the increment, so it sees the count of the
         * instructions before this one. */
        for (k = 0; k < state.n_marks; ++k) {
            if (state.marks[k] == pc) {
                qemu_plugin_register_vcpu_insn_exec_cb(insn, on_mark, QEMU_PLUGIN_CB_NO_REGS,
                                                       (void *)(uintptr_t)k);
            }
        }
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &state.count, 1);
        if (state.snap) {
            uint64_t *c = snap_counter(pc);
            if (c) {
                qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, c, 1);
            }
        }
        for (k = 0; k < state.n_ranges; ++k) {
            if (state.lo[k] <= pc && pc < state.hi[k]) {
                qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64, &state.in_range[k], 1);
                break;
            }
        }
    }
}

static void at_exit(qemu_plugin_id_t id, void *userdata)
{
    char line[64];
    unsigned k;
    (void)id;
    (void)userdata;
    for (k = 0; k < state.n_ranges; ++k) {
        snprintf(line, sizeof line, "R %u %" PRIu64 "\n", k, state.in_range[k]);
        emit(line);
    }
    snprintf(line, sizeof line, "T %" PRIu64 "\n", state.count);
    emit(line);
    if (state.out) {
        fclose(state.out);
        state.out = NULL;
    }
    while (state.blocks) {
        snap_block *next = state.blocks->next;
        free(state.blocks);
        state.blocks = next;
    }
}

/* Parses an address ending at `stop` (a NUL or ':'); returns the character after it, or NULL. */
static const char *parse_address(const char *s, char stop, uint64_t *addr)
{
    char *end;
    unsigned long long v;
    errno = 0;
    v = strtoull(s, &end, 0);
    if (errno != 0 || end == s || *end != stop) {
        return NULL;
    }
    *addr = (uint64_t)v & ~(uint64_t)1; /* Thumb symbols carry bit 0; instructions do not */
    return end + (stop != '\0');
}

VSA2_QEMU_PLUGIN_EXPORT int qemu_plugin_install(qemu_plugin_id_t id, const qemu_info_t *info, int argc,
                                                char **argv)
{
    int i;
    (void)info;
    memset(&state, 0, sizeof state);
    for (i = 0; i < argc; ++i) {
        const char *a = argv[i];
        if (strncmp(a, "mark=", 5) == 0) {
            if (state.n_marks == MAX_MARKS || !parse_address(a + 5, '\0', &state.marks[state.n_marks])) {
                fprintf(stderr, "libinsn: bad or too many marks (max %d): %s\n", MAX_MARKS, a);
                return -1;
            }
            ++state.n_marks;
        } else if (strncmp(a, "range=", 6) == 0) {
            const char *rest = state.n_ranges < MAX_RANGES ? parse_address(a + 6, ':', &state.lo[state.n_ranges]) : NULL;
            if (!rest || !parse_address(rest, '\0', &state.hi[state.n_ranges])) {
                fprintf(stderr, "libinsn: bad or too many ranges (max %d): %s\n", MAX_RANGES, a);
                return -1;
            }
            ++state.n_ranges;
        } else if (strcmp(a, "snap=1") == 0) {
            state.snap = 1;
        } else if (strncmp(a, "out=", 4) == 0) {
            if (state.out) {
                fclose(state.out);
            }
            state.out = fopen(a + 4, "w");
            if (!state.out) {
                fprintf(stderr, "libinsn: cannot open %s: %s\n", a + 4, strerror(errno));
                return -1;
            }
        } else {
            fprintf(stderr, "libinsn: unknown argument %s (expected mark=ADDR, range=START:END, snap=1 or out=FILE)\n", a);
            return -1;
        }
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    qemu_plugin_register_atexit_cb(id, at_exit, NULL);
    return 0;
}
