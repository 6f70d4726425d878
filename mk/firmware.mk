# Firmware: Cortex-M4F / Cortex-M7 replay ELFs run under QEMU, host reference builds,
# QEMU instruction-counting plugin, and build/firmware/report.{json,md}. See docs/firmware.md.
#
#   make firmware       build everything, record the trajectories, replay, measure, write the report
#   make qemu-plugin    build/qemu-plugin/libinsn.so only (also used by the benchmarks)
#   make firmware-elf   the two ELFs only
#
# A missing tool stops the build naming its package; nothing here installs except the explicit
# firmware-tools target (mk/tools.inc).

include mk/cortex-m.inc
include mk/tools.inc

FW_INC      := -Igenerated -Ic_runtime -Ifirmware
FW_LIBFLAGS := $(FW_OPT) -g -ffunction-sections -fdata-sections -fstack-usage -MMD -MP $(FW_INC)
# Keep the two vsa2_step call sites of replay.c apart (identical code folding would merge them).
FW_APPFLAGS := $(FW_LIBFLAGS) -fno-ipa-icf

FW_TOOLS := arm-none-eabi-gcc=gcc-arm-none-eabi \
            file:/usr/lib/arm-none-eabi/newlib/libm.a=libnewlib-arm-none-eabi \
            qemu-system-arm=qemu-system-arm valgrind=valgrind

.PHONY: firmware firmware-elf firmware-tools qemu-plugin

firmware-tools: ## installs the ARM toolchain, newlib, QEMU and valgrind with apt-get if missing (as root)
	@firmware/ensure_tools.sh install $(FW_TOOLS)

fw_obj = $(FW_BUILD)/$(1)/$(2)/$(notdir $(3:.c=.o))

# $(1) target, $(2) group (lib/app), $(3) source, $(4) extra flags
define FW_COMPILE
$(call fw_obj,$(1),$(2),$(3)): $(3) $(FW_STRICT) | need-arm
	@mkdir -p $$(@D)
	$(FW_CC) $(FW_ARCH_$(1)) $$$$(cat $(FW_STRICT)) $(4) -c $$< -o $$@
endef

define FW_TARGET_RULES
FW_LIB_OBJ_$(1) := $(foreach s,$(FW_LIB_SRC),$(call fw_obj,$(1),lib,$(s)))
FW_APP_OBJ_$(1) := $(foreach s,$(FW_APP_SRC) $(FW_SUPPORT_SRC),$(call fw_obj,$(1),app,$(s)))
$(foreach s,$(FW_LIB_SRC),$(eval $(call FW_COMPILE,$(1),lib,$(s),$(FW_LIBFLAGS))))
$(foreach s,$(FW_APP_SRC) $(FW_SUPPORT_SRC),$(eval $(call FW_COMPILE,$(1),app,$(s),$(FW_APPFLAGS))))
$(FW_BUILD)/$(1)/replay.elf: $$(FW_LIB_OBJ_$(1)) $$(FW_APP_OBJ_$(1)) $(FW_LD_$(1)) c_runtime/mps2_sections.ld
	$(FW_CC) $(FW_ARCH_$(1)) -nostartfiles -T $(FW_LD_$(1)) -Lc_runtime -Wl,--gc-sections \
	  -Wl,-Map=$(FW_BUILD)/$(1)/replay.map $$(FW_LIB_OBJ_$(1)) $$(FW_APP_OBJ_$(1)) -lm -o $$@
-include $$(FW_LIB_OBJ_$(1):.o=.d) $$(FW_APP_OBJ_$(1):.o=.d)
endef
$(foreach t,$(FW_TARGETS),$(eval $(call FW_TARGET_RULES,$(t))))

# Host builds of the same replay: the reference the targets are compared with, and callgrind's.
$(FW_BUILD)/host/replay_f64: $(FW_LIB_SRC) $(FW_PART_SRC) $(FW_HOST_SRC) $(FW_STRICT) $(wildcard generated/*.h c_runtime/*.h firmware/*.h)
	@mkdir -p $(@D)
	$(HOST_CC) $$(cat $(FW_STRICT)) $(FW_OPT) -g -fno-ipa-icf $(FW_INC) $(FW_LIB_SRC) $(FW_HOST_SRC) -lm -o $@
$(FW_BUILD)/host/replay_f32: $(FW_LIB_SRC) $(FW_PART_SRC) $(FW_HOST_SRC) $(FW_STRICT) $(wildcard generated/*.h c_runtime/*.h firmware/*.h)
	@mkdir -p $(@D)
	$(HOST_CC) $$(cat $(FW_STRICT)) $(FW_OPT) -g -fno-ipa-icf -DVSA2_SINGLE_PRECISION $(FW_INC) $(FW_LIB_SRC) $(FW_HOST_SRC) -lm -o $@

# The same with the 2-ulp perturbed libm of firmware/ulp_shim.c: the replay tolerance.
$(FW_BUILD)/host/replay_%_ulp: $(FW_BUILD)/host/replay_% firmware/ulp_shim.c
	$(HOST_CC) $$(cat $(FW_STRICT)) $(FW_OPT) -g -fno-ipa-icf $(if $(filter f32,$*),-DVSA2_SINGLE_PRECISION) \
	  $(FW_INC) $(FW_LIB_SRC) $(FW_HOST_SRC) firmware/ulp_shim.c -lm -o $@

QEMU_PLUGIN := build/qemu-plugin/libinsn.so
qemu-plugin: $(QEMU_PLUGIN) ## build the QEMU instruction-count plugin
$(QEMU_PLUGIN): firmware/qemu_insn_plugin.c firmware/qemu_plugin_api.h
	@mkdir -p $(@D)
	@# Built aside and renamed: parallel test workers and benchmarks may build it at the same time.
	$(HOST_CC) -std=c99 -D_POSIX_C_SOURCE=200809L -O2 -Wall -Wextra -Wpedantic -Werror -fPIC -shared \
	  -fvisibility=hidden $< -o $@.$$$$.tmp && mv -f $@.$$$$.tmp $@

# The recorded closed-loop trajectories (simulation with the runtime in the loop), as replay inputs:
# one per law (the paper's, then the robust law's *_robust files) and a commanded run
# (*_commanded), written by the same run.
FW_TRAJ := $(FW_BUILD)/trajectory.npz
$(FW_TRAJ): firmware/record.py firmware/fwtools.py $(FW_LIB_SRC) $(FW_PART_SRC) $(STAMP) \
            $(wildcard generated/*.h c_runtime/*.h vsa2gen/*.py vsa2gen/sim/* vsa2gen/sim/scenarios/commanded.py)
	$(PY) firmware/record.py --out-dir $(FW_BUILD)

FW_ELFS := $(foreach t,$(FW_TARGETS),$(FW_BUILD)/$(t)/replay.elf)
firmware-elf: $(FW_ELFS) ## Cortex-M4F (float) and M7 (double) replay ELFs

$(FW_BUILD)/report.json: firmware/report.py firmware/fwtools.py $(FW_ELFS) $(FW_TRAJ) $(QEMU_PLUGIN) \
                         $(foreach p,f32 f64,$(FW_BUILD)/host/replay_$(p) $(FW_BUILD)/host/replay_$(p)_ulp) | need-arm need-qemu need-valgrind
	$(PY) firmware/report.py --build-dir $(FW_BUILD)

firmware: $(FW_BUILD)/report.json ## replay under QEMU against the host build; size, stack and instruction report
	@cat $(FW_BUILD)/report.md

# The quick loop for a change of a law's code: the ELFs and host replays rebuilt, the recorded
# inputs of the last `make firmware` replayed (firmware/profile.py; LAW=paper for the paper's law).
LAW ?= robust
.PHONY: firmware-profile
firmware-profile: $(FW_ELFS) $(FW_BUILD)/host/replay_f32 $(FW_BUILD)/host/replay_f64 $(QEMU_PLUGIN) ## per-step instructions, stack and profile of one law's recorded replay (no re-recording)
	@test -f $(FW_BUILD)/replay_in_f32.bin || { echo "firmware-profile: run make firmware once first"; exit 1; }
	$(PY) firmware/profile.py --build-dir $(FW_BUILD) --law $(LAW)
