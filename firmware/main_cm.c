/*
 * Replay firmware for the Cortex-M targets under QEMU with semihosting:
 *   qemu-system-arm -M mps2-an386 ... -semihosting-config enable=on,target=native,arg=replay,arg=IN,arg=OUT
 * reads the input file IN (replay.h) into RAM, replays it, writes OUT. Exit status: 0 ok,
 * 2 usage or I/O error, 3 malformed input, 4 out of memory; 128+n for exception n (startup_cm.c).
 */
#include <stdint.h>
#include <string.h>

#include "replay.h"
#include "semihost.h"

/* RAM above the stack, free for the replay buffers (c_runtime/mps2_sections.ld). */
extern unsigned char vsa2_ld_work_start[], vsa2_ld_work_end[];

static int fail(const char *msg, int code)
{
    vsa2_sh_write0("replay: ");
    vsa2_sh_write0(msg);
    vsa2_sh_write0("\n");
    return code;
}

/* Splits the command line in place: argv[0] program, argv[1] input, argv[2] output. */
static int split_args(char *line, char *argv[3])
{
    int n = 0;
    char *p = line;
    while (*p != '\0' && n < 3) {
        while (*p == ' ') {
            *p++ = '\0';
        }
        if (*p == '\0') {
            break;
        }
        argv[n++] = p;
        while (*p != '\0' && *p != ' ') {
            ++p;
        }
    }
    while (*p == ' ') {
        *p++ = '\0';
    }
    return (n == 3 && *p == '\0') ? 0 : -1;
}

int main(void)
{
    static char line[512];
    char *argv[3];
    unsigned char *in = vsa2_ld_work_start, *out;
    /* Distinct linker symbols: their distance is taken on addresses. */
    const size_t space = (size_t)((uintptr_t)vsa2_ld_work_end - (uintptr_t)vsa2_ld_work_start);
    size_t in_len, out_len;
    vsa2_runtime rt;
    long flen;
    int fd, rc;

    if (vsa2_sh_get_cmdline(line, sizeof line) != 0 || split_args(line, argv) != 0) {
        return fail("usage: replay IN OUT (semihosting arguments)", 2);
    }
    fd = vsa2_sh_open(argv[1], VSA2_SH_MODE_RB);
    if (fd < 0) {
        return fail("cannot open input", 2);
    }
    flen = vsa2_sh_flen(fd);
    if (flen <= 0 || (unsigned long)flen > space / 2) {
        (void)vsa2_sh_close(fd);
        return fail("input empty or too large", 4);
    }
    in_len = (size_t)flen;
    if (vsa2_sh_read(fd, in, in_len) != 0) {
        (void)vsa2_sh_close(fd);
        return fail("short read", 2);
    }
    (void)vsa2_sh_close(fd);
    out = in + ((in_len + 7u) & ~(size_t)7u);
    out_len = vsa2_fw_out_size(vsa2_fw_in_steps(in, in_len));
    memset(&rt, 0, sizeof rt);
    rc = vsa2_fw_replay(&rt, in, in_len, out, space - (size_t)(out - in));
    if (rc == VSA2_FW_E_FORMAT) {
        return fail("malformed input", 3);
    }
    if (rc != VSA2_FW_OK) {
        return fail("output does not fit in RAM", 4);
    }
    fd = vsa2_sh_open(argv[2], VSA2_SH_MODE_WB);
    if (fd < 0) {
        return fail("cannot open output", 2);
    }
    if (vsa2_sh_write(fd, out, out_len) != 0) {
        (void)vsa2_sh_close(fd);
        return fail("short write", 2);
    }
    (void)vsa2_sh_close(fd);
    return 0;
}
