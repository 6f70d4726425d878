# Static analysis, warnings, sanitizers and fuzzing of the C. See docs/firmware.md.
#
#   make check-c     cppcheck + gcc -fanalyzer + -Werror builds (gcc, clang, arm-none-eabi-gcc,
#                    both precisions) + sanitizer runs (C test cases, fuzz inputs)
#   make fuzz        libFuzzer, FUZZ_TIME seconds per target and precision (default 20), or FUZZ_RUNS
#                    inputs if that comes first (default -1: no count; FUZZ_COMMAND_RUNS for the
#                    commands' target, default FUZZ_RUNS), corpus kept in build/fuzz; targets: fuzz/fuzz_api.c (every public function), fuzz/fuzz_command.c
#                    (commands interleaved with steps)
#
# A missing tool stops the build naming its package; nothing here installs except the explicit
# check-c-tools and fuzz-tools targets (mk/tools.inc).

include mk/cortex-m.inc
include mk/tools.inc

CHECK_BUILD := build/check-c
FUZZ_BUILD  := build/fuzz
FUZZ_TIME   ?= 20
FUZZ_RUNS   ?= -1
FUZZ_COMMAND_RUNS ?= $(FUZZ_RUNS)
FUZZ_RANDOM ?= 20000

# Portable library sources (host + targets) and the Cortex-M-only support code.
CHECK_LIB_SRC := $(sort $(wildcard generated/*.c)) $(filter-out $(FW_SUPPORT_SRC) $(FW_PART_SRC),$(sort $(wildcard c_runtime/*.c)))
CHECK_ARM_SRC := $(FW_SUPPORT_SRC) firmware/replay.c firmware/main_cm.c
# What the sanitizer and fuzz drivers link: the 1-dof library (they call nothing of the arms', whose
# generated C the static checks above still cover; sanitized, it tripled the drivers' build time).
FUZZ_LIB_SRC := $(filter-out generated/vsa2_arm%.c,$(CHECK_LIB_SRC))
CHECK_HOST_SRC := firmware/replay.c firmware/main_host.c fuzz/fuzz_api.c fuzz/fuzz_command.c fuzz/standalone.c \
                  fuzz/c_tests.c
CHECK_INC := -Igenerated -Ic_runtime -Ifirmware -Ivsa2gen/sim

# cppcheck rules: every check of the warning, style, performance and portability groups, one
# precision per run (cppcheck mixes the float and double typedefs otherwise), except
# variableScope (the templates declare at the top of a block, C89 style: a style choice, not a
# defect) and missingIncludeSystem (system headers are not analysed).
CPPCHECK_FLAGS := --std=c99 --enable=warning,style,performance,portability --inline-suppr --error-exitcode=1 \
                  --suppress=missingIncludeSystem --suppress=variableScope -q $(CHECK_INC)
# The double run (no -D) checks every configuration of the sources' #ifs, but two are no
# configuration: VSA2_INTERNAL_HELPERS is vsa2.h's include guard of its internal block, and
# VSA2_USE_LIBM only selects float's libm (the same code in double). They took 10 s per run.
cppcheck_prec = $(call check_prec,$(1))$(if $(filter f64,$(1)), -UVSA2_INTERNAL_HELPERS -UVSA2_USE_LIBM)
SAN_FLAGS := -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
SAN_ENV := ASAN_OPTIONS=abort_on_error=1:detect_leaks=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1

.PHONY: check-c check-c-tools check-c-cppcheck check-c-analyzer check-c-werror check-c-sanitize fuzz fuzz-tools

check-c: check-c-cppcheck check-c-analyzer check-c-werror check-c-sanitize ## every static and dynamic C check below
	@echo "check-c: all clean"

check-c-tools: ## installs cppcheck, clang, gcc and the ARM toolchain with apt-get if missing (as root)
	@firmware/ensure_tools.sh install cppcheck=cppcheck clang=clang gcc=gcc arm-none-eabi-gcc=gcc-arm-none-eabi \
	  file:/usr/lib/arm-none-eabi/newlib/libm.a=libnewlib-arm-none-eabi

CHECK_HDRS = $(wildcard generated/*.h c_runtime/*.h firmware/*.h)
check_prec = $(if $(filter f32,$(1)),-DVSA2_SINGLE_PRECISION,-UVSA2_SINGLE_PRECISION)
check_arch = $(FW_ARCH_$(1))
stamp = $(CHECK_BUILD)/$(1)/$(subst /,_,$(2)).ok
# The tool a (check, precision or target) rule runs: the cross compiler, clang or gcc.
check_need = $(if $(filter $(FW_TARGETS),$(2)),need-arm,$(if $(filter clang,$(1)),need-clang,need-gcc))

# Every check is a stamp file per (check, configuration, source): incremental, and parallel with -j.
# $(1) precision
define CHECK_PREC_RULES
$(CHECK_BUILD)/cppcheck-$(1).ok: $$(CHECK_LIB_SRC) $$(CHECK_HOST_SRC) $$(CHECK_HDRS) | need-cppcheck
	@mkdir -p $$(@D)
	cppcheck $$(CPPCHECK_FLAGS) --platform=unix64 $(call cppcheck_prec,$(1)) $$(CHECK_LIB_SRC) $$(CHECK_HOST_SRC)
	@touch $$@
$(CHECK_BUILD)/cppcheck-arm-$(1).ok: $$(CHECK_ARM_SRC) $$(CHECK_HDRS) | need-cppcheck
	@mkdir -p $$(@D)
	cppcheck $$(CPPCHECK_FLAGS) --platform=unix32 -D__arm__ $(call cppcheck_prec,$(1)) $$(CHECK_ARM_SRC)
	@touch $$@
endef
$(foreach p,f32 f64,$(eval $(call CHECK_PREC_RULES,$(p))))

# $(1) check name, $(2) precision or target, $(3) source, $(4) command (source appended)
define CHECK_FILE_RULE
$(call stamp,$(1)-$(2),$(3)): $(3) $$(CHECK_HDRS) $(FW_STRICT) | $(call check_need,$(1),$(2))
	@mkdir -p $$(@D)
	$(4) $(3)
	@touch $$@
CHECK_STAMPS_$(1) += $(call stamp,$(1)-$(2),$(3))
endef
# gcc's static analyzer, warnings as errors: host (library, replay, fuzz and test code) in both
# precisions; Cortex-M4F and M7 for the code only they build (start-up, semihosting, replay).
$(foreach p,f32 f64,$(foreach s,$(CHECK_LIB_SRC) $(CHECK_HOST_SRC),$(eval $(call CHECK_FILE_RULE,analyzer,$(p),$(s),\
  gcc $$$$(cat $(FW_STRICT)) -O2 -fanalyzer $(call check_prec,$(p)) $(CHECK_INC) -o /dev/null -c))))
$(foreach t,$(FW_TARGETS),$(foreach s,$(CHECK_ARM_SRC),$(eval $(call CHECK_FILE_RULE,analyzer,$(t),$(s),\
  $(FW_CC) $(call check_arch,$(t)) $$$$(cat $(FW_STRICT)) -O2 -fanalyzer $(CHECK_INC) -o /dev/null -c))))
# The strict flag set (compiled.STRICT_CFLAGS, with -Werror) with clang in both precisions (gcc
# builds it in the analyzer rules above, the targets in `make firmware` and below).
$(foreach p,f32 f64,$(foreach s,$(CHECK_LIB_SRC),$(eval $(call CHECK_FILE_RULE,clang,$(p),$(s),\
  clang $$$$(cat $(FW_STRICT)) -O2 $(call check_prec,$(p)) $(CHECK_INC) -o /dev/null -c))))
$(foreach t,$(FW_TARGETS),$(foreach s,$(CHECK_LIB_SRC),$(eval $(call CHECK_FILE_RULE,werror,$(t),$(s),\
  $(FW_CC) $(call check_arch,$(t)) $$$$(cat $(FW_STRICT)) -O2 $(CHECK_INC) -o /dev/null -c))))

check-c-cppcheck: $(foreach p,f32 f64,$(CHECK_BUILD)/cppcheck-$(p).ok $(CHECK_BUILD)/cppcheck-arm-$(p).ok) ## cppcheck of the generated C and the runtime, both precisions
check-c-analyzer: $(CHECK_STAMPS_analyzer) ## gcc -fanalyzer builds
check-c-werror: $(CHECK_STAMPS_clang) $(CHECK_STAMPS_werror) ## -Werror builds with gcc and clang

# AddressSanitizer + UndefinedBehaviorSanitizer (gcc): the C test cases, and the fuzz targets on
# FUZZ_RANDOM pseudo-random inputs each, the committed seeds (fuzz/seeds, fuzz/seeds_command: inputs
# that once failed) and the libFuzzer corpus if one exists; both precisions.
define SAN_RULES
$(CHECK_BUILD)/san-$(1)/lib.a: $$(FUZZ_LIB_SRC) $$(CHECK_HDRS) | need-gcc
	@mkdir -p $$(@D)
	cd $$(@D) && for s in $$(FUZZ_LIB_SRC); do gcc -std=c99 -Wall -Wextra -Werror $(SAN_FLAGS) $(call check_prec,$(1)) \
	  $(addprefix -I$(CURDIR)/,generated c_runtime firmware) -c $(CURDIR)/$$$$s || exit 1; done && ar rcs lib.a *.o
$(CHECK_BUILD)/san-$(1)/c_tests: fuzz/c_tests.c vsa2gen/sim/plant.c $(CHECK_BUILD)/san-$(1)/lib.a
	gcc -std=c99 -Wall -Wextra -Werror $(SAN_FLAGS) $(call check_prec,$(1)) $(CHECK_INC) $$^ -lm -o $$@
$(CHECK_BUILD)/san-$(1)/fuzz_api: fuzz/fuzz_api.c fuzz/standalone.c $(CHECK_BUILD)/san-$(1)/lib.a
	gcc -std=c99 -Wall -Wextra -Werror $(SAN_FLAGS) $(call check_prec,$(1)) $(CHECK_INC) $$^ -lm -o $$@
$(CHECK_BUILD)/san-$(1)/fuzz_command: fuzz/fuzz_command.c fuzz/standalone.c $(CHECK_BUILD)/san-$(1)/lib.a
	gcc -std=c99 -Wall -Wextra -Werror $(SAN_FLAGS) $(call check_prec,$(1)) $(CHECK_INC) $$^ -lm -o $$@
endef
$(foreach p,f32 f64,$(eval $(call SAN_RULES,$(p))))

check-c-sanitize: $(foreach p,f32 f64,$(foreach b,c_tests fuzz_api fuzz_command,$(CHECK_BUILD)/san-$(p)/$(b))) ## ASan + UBSan runs of the C tests and both fuzz drivers
	@for p in f32 f64; do \
	  $(SAN_ENV) $(CHECK_BUILD)/san-$$p/c_tests || exit 1; \
	  $(SAN_ENV) $(CHECK_BUILD)/san-$$p/fuzz_api -random $(FUZZ_RANDOM) || exit 1; \
	  $(SAN_ENV) $(CHECK_BUILD)/san-$$p/fuzz_command -random $(FUZZ_RANDOM) || exit 1; \
	  $(SAN_ENV) $(CHECK_BUILD)/san-$$p/fuzz_command fuzz/seeds_command/* || exit 1; \
	  $(SAN_ENV) $(CHECK_BUILD)/san-$$p/fuzz_api fuzz/seeds/* || exit 1; \
	  if [ -d $(FUZZ_BUILD)/corpus_$$p ] && [ -n "$$(ls -A $(FUZZ_BUILD)/corpus_$$p)" ]; then \
	    $(SAN_ENV) $(CHECK_BUILD)/san-$$p/fuzz_api $(FUZZ_BUILD)/corpus_$$p/* || exit 1; fi; \
	done

fuzz-tools: check-c-tools ## installs the libFuzzer runtime (libclang-rt) with apt-get if missing (as root)
	@firmware/ensure_tools.sh install file:$(FUZZ_RT)=libclang-rt-$(CLANG_MAJOR)-dev

# libFuzzer with ASan + UBSan: one binary per precision, starting from fuzz/seeds; the corpus it
# grows persists in build/fuzz.
$(FUZZ_BUILD)/fuzz_%: fuzz/fuzz_api.c $(FUZZ_LIB_SRC) $(wildcard generated/*.h c_runtime/*.h) | need-fuzzer
	@mkdir -p $(@D)
	clang -std=c99 -Wall -Wextra -Werror -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  $(if $(findstring f32,$*),-DVSA2_SINGLE_PRECISION) $(CHECK_INC) fuzz/fuzz_api.c $(FUZZ_LIB_SRC) -lm -o $@

# The commanded-motion target (the shorter stem wins over fuzz_%).
$(FUZZ_BUILD)/fuzz_command_%: fuzz/fuzz_command.c $(FUZZ_LIB_SRC) $(wildcard generated/*.h c_runtime/*.h) | need-fuzzer
	@mkdir -p $(@D)
	clang -std=c99 -Wall -Wextra -Werror -O1 -g -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all \
	  $(if $(findstring f32,$*),-DVSA2_SINGLE_PRECISION) $(CHECK_INC) fuzz/fuzz_command.c $(FUZZ_LIB_SRC) -lm -o $@

fuzz: $(foreach p,f32 f64,$(FUZZ_BUILD)/fuzz_$(p) $(FUZZ_BUILD)/fuzz_command_$(p)) ## libFuzzer over every public function and over commands between steps, both precisions
	@for p in f32 f64; do mkdir -p $(FUZZ_BUILD)/corpus_$$p $(FUZZ_BUILD)/corpus_command_$$p; \
	  echo "fuzz $$p: $(FUZZ_TIME) s"; \
	  $(SAN_ENV) $(FUZZ_BUILD)/fuzz_$$p -max_total_time=$(FUZZ_TIME) -runs=$(FUZZ_RUNS) -print_final_stats=1 \
	    -artifact_prefix=$(FUZZ_BUILD)/crash_$$p- $(FUZZ_BUILD)/corpus_$$p fuzz/seeds 2>$(FUZZ_BUILD)/fuzz_$$p.log \
	    || { tail -40 $(FUZZ_BUILD)/fuzz_$$p.log; exit 1; }; \
	  grep -E "^(Done|stat::number_of_executed_units|stat::new_units_added)" $(FUZZ_BUILD)/fuzz_$$p.log; \
	  echo "fuzz_command $$p: $(FUZZ_TIME) s"; \
	  $(SAN_ENV) $(FUZZ_BUILD)/fuzz_command_$$p -max_total_time=$(FUZZ_TIME) -runs=$(FUZZ_COMMAND_RUNS) -print_final_stats=1 \
	    -artifact_prefix=$(FUZZ_BUILD)/crash_command_$$p- $(FUZZ_BUILD)/corpus_command_$$p fuzz/seeds_command \
	    2>$(FUZZ_BUILD)/fuzz_command_$$p.log || { tail -40 $(FUZZ_BUILD)/fuzz_command_$$p.log; exit 1; }; \
	  grep -E "^(Done|stat::number_of_executed_units|stat::new_units_added)" $(FUZZ_BUILD)/fuzz_command_$$p.log; \
	done
