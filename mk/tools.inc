# Tool checks shared by mk/firmware.mk and mk/check-c.mk (included by both, once). A build rule
# takes `| need-<tool>` as an order-only prerequisite: it fails naming the Debian package and never
# installs. Installing is explicit: `make firmware-tools`, `check-c-tools`, `fuzz-tools` (as root)
# and .ci/run.
ifndef VSA2_TOOLS_INC
VSA2_TOOLS_INC := 1

CLANG_MAJOR = $(shell clang -dumpversion 2>/dev/null | cut -d. -f1)
FUZZ_RT = $(shell clang -print-resource-dir 2>/dev/null)/lib/linux/libclang_rt.fuzzer-$(shell uname -m).a

TOOL_gcc      := gcc=gcc
TOOL_cc       := cc=gcc
TOOL_cppcheck := cppcheck=cppcheck
TOOL_clang    := clang=clang
TOOL_arm      := arm-none-eabi-gcc=gcc-arm-none-eabi file:/usr/lib/arm-none-eabi/newlib/libm.a=libnewlib-arm-none-eabi
TOOL_qemu     := qemu-system-arm=qemu-system-arm
TOOL_valgrind := valgrind=valgrind
TOOL_cmake    := cmake=cmake
TOOL_fuzzer    = clang=clang file:$(FUZZ_RT)=libclang-rt-$(CLANG_MAJOR)-dev

# No file is ever called need-*, so the rule runs each time it is asked for (a phony pattern).
need-%:
	@firmware/ensure_tools.sh check $(TOOL_$*)

endif
