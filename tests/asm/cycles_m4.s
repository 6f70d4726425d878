@ Micro-kernel of the cycle model test (tests/test_cycle_model.py): between k_begin and k_end,
@ instructions whose Cortex-M4 cycle counts the Technical Reference Manual gives. Sum (P = 2):
@   2 VDIV.F32 + VSQRT.F32            3 x 14 = 42
@   VMLA.F32                                    3
@   LDR, LDR, LDR, STR (pipelined)    2 + 1 + 1 + 1 = 5
@   PUSH/POP {r4-r7}                  2 x (1 + 4) = 10
@   VPUSH/VPOP {s16-s19}              2 x (1 + 4) = 10
@   MOVS                                        1
@   5 x SUBS, BNE taken 4 x (1 + P), once not   5 + 12 + 1 = 18
@   NOP                                         1
@   total                                      90
    .syntax unified
    .cpu cortex-m4
    .fpu fpv4-sp-d16
    .thumb
    .section .vectors, "a"
    .word 0x20008000
    .word _start + 1
    .text
    .thumb_func
    .global _start
_start:
    ldr r0, =0xE000ED88      @ CPACR: enable CP10/CP11 (the FPU)
    ldr r1, [r0]
    orr r1, r1, #(0xF << 20)
    str r1, [r0]
    dsb
    isb
    ldr r4, =buf
    vmov.f32 s0, #1.0
    vmov.f32 s1, #2.0
    .thumb_func
    .global k_begin
k_begin:
    vdiv.f32 s2, s0, s1
    vdiv.f32 s3, s0, s1
    vsqrt.f32 s4, s1
    vmla.f32 s5, s0, s1
    ldr r0, [r4]
    ldr r1, [r4, #4]
    ldr r2, [r4, #8]
    str r0, [r4, #12]
    push {r4-r7}
    pop {r4-r7}
    vpush {s16-s19}
    vpop {s16-s19}
    movs r3, #5
loop:
    subs r3, r3, #1
    bne loop
    nop
    .thumb_func
    .global k_end
k_end:
    nop
    mov r0, #0x18
    ldr r1, =0x20026
    bkpt 0xab
    b .
    .data
buf: .word 1, 2, 3, 4
