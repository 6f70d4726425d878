# The example firmware (examples/mps2-an386): the CMake package, the arm-none-eabi toolchain file and
# QEMU, as a firmware project uses them. See docs/integration.md.

include mk/tools.inc

.PHONY: example
# The tools are checked first, so a missing one is named (nothing installs them here).
example: | need-cmake need-arm need-qemu ## build examples/mps2-an386 with CMake (Cortex-M4F toolchain file) into build/example and run it under QEMU
	cmake -S examples/mps2-an386 -B build/example -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-cortex-m4f.cmake
	cmake --build build/example
	cmake --build build/example --target run
