# The repository's toolchain file (cmake/arm-none-eabi-cortex-m4f.cmake). CMake looks for a relative
# CMAKE_TOOLCHAIN_FILE in the build and the source folder, so this copy-free forwarder makes
# `-DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-cortex-m4f.cmake` work from the repository's root.
include("${CMAKE_CURRENT_LIST_DIR}/../../../cmake/arm-none-eabi-cortex-m4f.cmake")
