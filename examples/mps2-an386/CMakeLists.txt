# Example firmware for a Cortex-M4F: QEMU's mps2-an386 board (the M4F target of `make firmware`).
#   cmake -S examples/mps2-an386 -B build/example -DCMAKE_TOOLCHAIN_FILE=cmake/arm-none-eabi-cortex-m4f.cmake
#   cmake --build build/example && cmake --build build/example --target run
cmake_minimum_required(VERSION 3.16)
# A firmware only cross-compiles: without a toolchain file, use the repository's Cortex-M4F one.
if(NOT CMAKE_TOOLCHAIN_FILE)
  set(CMAKE_TOOLCHAIN_FILE "${CMAKE_CURRENT_LIST_DIR}/../../cmake/arm-none-eabi-cortex-m4f.cmake")
endif()
project(vsa2_example_mps2_an386 C)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# The vsa2 package of this checkout (a firmware outside it would use its own path, or
# find_package(vsa2) of an installation built with the same toolchain file).
add_subdirectory("${CMAKE_CURRENT_LIST_DIR}/../.." vsa2 EXCLUDE_FROM_ALL)

# The board support of the QEMU test firmware: start-up code, semihosting, memory map.
# The simulated actuator: the repository's reference plant (vsa2gen/sim/plant.c, its spring in
# generated/vsa2_plant_spring.h).
set(VSA2_EXAMPLE_ROOT "${CMAKE_CURRENT_LIST_DIR}/../..")
add_executable(vsa2_example main.c "${VSA2_C_RUNTIME_DIR}/startup_cm.c" "${VSA2_C_RUNTIME_DIR}/semihost.c"
               "${VSA2_EXAMPLE_ROOT}/vsa2gen/sim/plant.c")
target_include_directories(vsa2_example PRIVATE "${VSA2_EXAMPLE_ROOT}/vsa2gen/sim" "${VSA2_EXAMPLE_ROOT}/generated")
set_target_properties(vsa2_example PROPERTIES SUFFIX ".elf" C_STANDARD 99 C_EXTENSIONS OFF)
target_compile_options(vsa2_example PRIVATE -Wall -Wextra -Wpedantic -Werror -Wdouble-promotion)
target_link_libraries(vsa2_example PRIVATE vsa2::runtime_f32)
target_link_options(vsa2_example PRIVATE -nostartfiles "-T${VSA2_C_RUNTIME_DIR}/mps2_an386.ld"
                    "-L${VSA2_C_RUNTIME_DIR}")

find_program(QEMU_SYSTEM_ARM qemu-system-arm)
if(QEMU_SYSTEM_ARM)
  add_custom_target(run
    COMMAND "${QEMU_SYSTEM_ARM}" -M mps2-an386 -nographic -monitor none -serial none
            -semihosting-config enable=on,target=native -kernel "$<TARGET_FILE:vsa2_example>"
    DEPENDS vsa2_example USES_TERMINAL)
else()
  # Without QEMU the target still exists and says what is missing (not "No rule to make target").
  add_custom_target(run
    COMMAND "${CMAKE_COMMAND}" -E echo "run: qemu-system-arm not found (Debian package qemu-system-arm)"
    COMMAND "${CMAKE_COMMAND}" -E false
    DEPENDS vsa2_example)
endif()
