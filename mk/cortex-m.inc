# Cortex-M targets and sources shared by mk/firmware.mk and mk/check-c.mk (included by both,
# once: the Makefile reads mk/*.mk in name order and both expand these while being read).
ifndef VSA2_CORTEX_M_INC
VSA2_CORTEX_M_INC := 1

FW_BUILD   := build/firmware
FW_CC      := arm-none-eabi-gcc
HOST_CC    ?= cc
FW_TARGETS := m4f m7

# Library objects (the footprint of the controller): generated code + hand-written runtime.
# Start-up and semihosting are test-firmware support; they are not part of the library.
FW_SUPPORT_SRC := c_runtime/startup_cm.c c_runtime/semihost.c
# Parts of another source (vsa2_runtime.c includes c_runtime/vsa2_plan.c and its parts c_runtime/rt_*.c,
# one translation unit): not compiled alone.
FW_PART_SRC    := c_runtime/vsa2_plan.c $(sort $(wildcard c_runtime/rt_*.c))
FW_LIB_SRC     := generated/vsa2.c $(filter-out $(FW_SUPPORT_SRC) $(FW_PART_SRC),$(sort $(wildcard c_runtime/*.c)))
FW_APP_SRC     := firmware/replay.c firmware/main_cm.c
FW_HOST_SRC    := firmware/replay.c firmware/main_host.c

FW_ARCH_m4f := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard -DVSA2_SINGLE_PRECISION
FW_ARCH_m7  := -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard
FW_LD_m4f   := c_runtime/mps2_an386.ld
FW_LD_m7    := c_runtime/mps2_an500.ld

# -O2: the instruction count per step is the figure of merit; sections per function so the
# linker drops what the replay does not call. The strict warning set is compiled.STRICT_CFLAGS.
FW_OPT      := -O2
FW_STRICT   := $(FW_BUILD)/strict.flags
$(FW_STRICT): vsa2gen/compiled.py $(STAMP)
	@mkdir -p $(@D)
	$(PY) -c 'from vsa2gen.compiled import STRICT_CFLAGS as s; print(" ".join(s))' > $@

endif
