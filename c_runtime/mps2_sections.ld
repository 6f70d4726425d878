/* Section layout shared by c_runtime/mps2_an386.ld and mps2_an500.ld (which define the MEMORY
 * regions FLASH and RAM). .data is stored in FLASH and copied to RAM by vsa2_reset_handler
 * (c_runtime/startup_cm.c), as on a part with real flash. */
ENTRY(vsa2_reset_handler)

VSA2_STACK_SIZE = DEFINED(VSA2_STACK_SIZE) ? VSA2_STACK_SIZE : 0x4000;

SECTIONS
{
    .text : {
        KEEP(*(.isr_vector))
        *(.text .text.*)
        *(.rodata .rodata.*)
        . = ALIGN(4);
    } > FLASH

    /* Unwind tables of libgcc/newlib objects (no C++ exceptions are used). */
    .ARM.exidx : { *(.ARM.exidx* .gnu.linkonce.armexidx.*) } > FLASH

    .data : {
        . = ALIGN(4);
        vsa2_ld_sdata = .;
        *(.data .data.*)
        . = ALIGN(4);
        vsa2_ld_edata = .;
    } > RAM AT > FLASH
    vsa2_ld_sidata = LOADADDR(.data);

    .bss (NOLOAD) : {
        . = ALIGN(4);
        vsa2_ld_sbss = .;
        *(.bss .bss.* COMMON)
        . = ALIGN(4);
        vsa2_ld_ebss = .;
    } > RAM

    /* The rest of RAM below the stack is the firmware's work area (no heap: nothing allocates). */
    .stack (NOLOAD) : {
        . = ALIGN(8);
        vsa2_ld_sstack = .;
        . += VSA2_STACK_SIZE;
        . = ALIGN(8);
        vsa2_ld_estack = .;
    } > RAM
    vsa2_ld_work_start = vsa2_ld_estack;
    vsa2_ld_work_end = ORIGIN(RAM) + LENGTH(RAM);
    ASSERT(vsa2_ld_work_start <= vsa2_ld_work_end, "RAM overflow")
}
