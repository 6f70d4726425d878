/* ARM semihosting for Cortex-M test firmware; see semihost.h. */
#include "semihost.h"

#include <stdint.h>

/* Operation numbers of the ARM semihosting specification v2. */
enum {
    SH_SYS_OPEN = 0x01,
    SH_SYS_CLOSE = 0x02,
    SH_SYS_WRITE0 = 0x04,
    SH_SYS_WRITE = 0x05,
    SH_SYS_READ = 0x06,
    SH_SYS_FLEN = 0x0C,
    SH_SYS_GET_CMDLINE = 0x15,
    SH_SYS_EXIT_EXTENDED = 0x20
};

/* ADP_Stopped_ApplicationExit: the reason code of a normal program exit. */
#define SH_ADP_STOPPED_APPLICATION_EXIT 0x20026u

/* One semihosting call: r0 = operation, r1 = parameter (block address); result in r0.
 * The "memory" clobber makes the compiler store the parameter block before the trap. */
static uintptr_t sh_call(uintptr_t op, const void *arg)
{
    register uintptr_t r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xab" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

static size_t sh_strlen(const char *s)
{
    size_t n = 0;
    while (s[n] != '\0') {
        ++n;
    }
    return n;
}

int vsa2_sh_open(const char *path, int mode)
{
    const uintptr_t args[3] = {(uintptr_t)path, (uintptr_t)mode, (uintptr_t)sh_strlen(path)};
    return (int)(intptr_t)sh_call(SH_SYS_OPEN, args);
}

int vsa2_sh_close(int handle)
{
    const uintptr_t args[1] = {(uintptr_t)handle};
    return (int)(intptr_t)sh_call(SH_SYS_CLOSE, args);
}

size_t vsa2_sh_read(int handle, void *buf, size_t n)
{
    const uintptr_t args[3] = {(uintptr_t)handle, (uintptr_t)buf, (uintptr_t)n};
    return (size_t)sh_call(SH_SYS_READ, args);
}

size_t vsa2_sh_write(int handle, const void *buf, size_t n)
{
    const uintptr_t args[3] = {(uintptr_t)handle, (uintptr_t)buf, (uintptr_t)n};
    return (size_t)sh_call(SH_SYS_WRITE, args);
}

long vsa2_sh_flen(int handle)
{
    const uintptr_t args[1] = {(uintptr_t)handle};
    return (long)(intptr_t)sh_call(SH_SYS_FLEN, args);
}

int vsa2_sh_get_cmdline(char *buf, size_t n)
{
    uintptr_t args[2];
    if (n < 2) {
        return -1;
    }
    args[0] = (uintptr_t)buf;
    args[1] = (uintptr_t)(n - 1); /* the host writes at most this many bytes plus a NUL */
    if (sh_call(SH_SYS_GET_CMDLINE, args) != 0) {
        return -1;
    }
    buf[n - 1] = '\0';
    return 0;
}

void vsa2_sh_write0(const char *s)
{
    (void)sh_call(SH_SYS_WRITE0, s);
}

void vsa2_sh_exit(int code)
{
    const uintptr_t args[2] = {SH_ADP_STOPPED_APPLICATION_EXIT, (uintptr_t)code};
    for (;;) { /* a debugger may resume after the exit request: stay here */
        (void)sh_call(SH_SYS_EXIT_EXTENDED, args);
    }
}
