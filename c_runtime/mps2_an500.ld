/* QEMU mps2-an500 (Cortex-M7): same map as AN385/AN386 for the two ZBT SSRAMs used here:
 * SSRAM1 at 0x0 holds code, SSRAM2/3 at 0x20000000 is RAM, 4 MiB each. */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M
}
INCLUDE mps2_sections.ld
