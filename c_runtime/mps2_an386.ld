/* QEMU mps2-an386 (Cortex-M4F): ZBT SSRAM1 at 0x0 holds code (reads like flash),
 * ZBT SSRAM2/3 at 0x20000000 is RAM. Both are 4 MiB on this FPGA image. */
MEMORY
{
    FLASH (rx) : ORIGIN = 0x00000000, LENGTH = 4M
    RAM (rwx)  : ORIGIN = 0x20000000, LENGTH = 4M
}
INCLUDE mps2_sections.ld
