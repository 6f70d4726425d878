/*
 * Start-up code for Cortex-M4F / Cortex-M7 test firmware (QEMU mps2-an386 / mps2-an500, or any
 * ARMv7E-M part with the memory layout of c_runtime/mps2_*.ld). Hand-written C99; no libc.
 *
 * Reset: copy .data from flash, zero .bss, enable the FPU (CPACR CP10/CP11 full access), call
 * main() and report its return value through semihosting. Every fault ends the simulation
 * with exit status 128 + exception number, so a crash is a failed run, never a hang.
 * No interrupt is enabled, so the table holds the 16 system exceptions only.
 */
#include <stdint.h>

#include "semihost.h"

int main(void);

/* Linker-script symbols (c_runtime/mps2_sections.ld). */
extern uint32_t vsa2_ld_sidata[], vsa2_ld_sdata[], vsa2_ld_edata[];
extern uint32_t vsa2_ld_sbss[], vsa2_ld_ebss[], vsa2_ld_estack[];

void vsa2_reset_handler(void) __attribute__((noreturn));
void vsa2_fault_handler(void) __attribute__((noreturn));

/* SCB registers. */
#define VSA2_SCB_CPACR (*(volatile uint32_t *)0xE000ED88u)
#define VSA2_SCB_ICSR (*(volatile uint32_t *)0xE000ED04u)

void vsa2_reset_handler(void)
{
    /* The section bounds are distinct linker symbols, so their distance is taken on addresses
     * (comparing pointers to different objects is undefined in C). */
    const uintptr_t n_data = ((uintptr_t)vsa2_ld_edata - (uintptr_t)vsa2_ld_sdata) / sizeof(uint32_t);
    const uintptr_t n_bss = ((uintptr_t)vsa2_ld_ebss - (uintptr_t)vsa2_ld_sbss) / sizeof(uint32_t);
    uintptr_t i;
    for (i = 0; i < n_data; ++i) {
        vsa2_ld_sdata[i] = vsa2_ld_sidata[i];
    }
    for (i = 0; i < n_bss; ++i) {
        vsa2_ld_sbss[i] = 0u;
    }
    /* CP10 and CP11 full access; the barriers make the next instruction see the FPU enabled. */
    VSA2_SCB_CPACR |= 0xFu << 20;
    __asm__ volatile("dsb\n\tisb" ::: "memory");
    vsa2_sh_exit(main());
}

void vsa2_fault_handler(void)
{
    /* VECTACTIVE (ICSR[8:0]) is the number of the exception being handled. */
    vsa2_sh_exit(128 + (int)(VSA2_SCB_ICSR & 0x1FFu));
}

/* Entry 0 is the initial stack pointer, then the handlers of exceptions 1..15. */
__attribute__((section(".isr_vector"), used))
const uintptr_t vsa2_vectors[16] = {
    (uintptr_t)vsa2_ld_estack,
    (uintptr_t)vsa2_reset_handler,
    (uintptr_t)vsa2_fault_handler, /* NMI */
    (uintptr_t)vsa2_fault_handler, /* HardFault */
    (uintptr_t)vsa2_fault_handler, /* MemManage */
    (uintptr_t)vsa2_fault_handler, /* BusFault */
    (uintptr_t)vsa2_fault_handler, /* UsageFault */
    0u, 0u, 0u, 0u,
    (uintptr_t)vsa2_fault_handler, /* SVCall */
    (uintptr_t)vsa2_fault_handler, /* DebugMonitor */
    0u,
    (uintptr_t)vsa2_fault_handler, /* PendSV */
    (uintptr_t)vsa2_fault_handler, /* SysTick */
};
