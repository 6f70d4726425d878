/*
 * ARM semihosting calls (Cortex-M, `bkpt 0xab`) for test firmware run under a debugger or
 * `qemu-system-arm -semihosting-config enable=on,target=native`. Hand-written, C99 plus one
 * GNU inline-assembly statement; no libc. Not part of the controller library: only the
 * firmware images (firmware/, benchmarks) link it.
 *
 * Return values follow the semihosting specification: vsa2_sh_open returns a handle >= 0 or -1;
 * vsa2_sh_read / vsa2_sh_write return the number of bytes NOT transferred (0 = all of them);
 * vsa2_sh_flen returns the file length or -1.
 */
#ifndef VSA2_SEMIHOST_H
#define VSA2_SEMIHOST_H

#include <stddef.h>

/* Open modes of SYS_OPEN (ISO C fopen modes in the specification's order). */
enum { VSA2_SH_MODE_RB = 1, VSA2_SH_MODE_WB = 5 };

int vsa2_sh_open(const char *path, int mode);
int vsa2_sh_close(int handle);
size_t vsa2_sh_read(int handle, void *buf, size_t n);
size_t vsa2_sh_write(int handle, const void *buf, size_t n);
long vsa2_sh_flen(int handle);
/* Copies the command line (`-semihosting-config ...,arg=A,arg=B` under QEMU: "A B") into buf
 * (capacity n, NUL-terminated); 0 on success, -1 if absent or too long. */
int vsa2_sh_get_cmdline(char *buf, size_t n);
/* Writes a NUL-terminated string to the host console. */
void vsa2_sh_write0(const char *s);
/* Ends the simulation with exit status `code` (SYS_EXIT_EXTENDED); never returns. */
void vsa2_sh_exit(int code) __attribute__((noreturn));

#endif /* VSA2_SEMIHOST_H */
