# CMake package of the C library: the generated code (generated/) and the firmware runtime
# (c_runtime/vsa2_runtime.c), in both precisions. Use it either way:
#
#   add_subdirectory(path/to/vsa2gen vsa2)          # in the source tree of a firmware
#   find_package(vsa2 0.3 REQUIRED)                 # after `cmake --install` (CMAKE_PREFIX_PATH)
#   target_link_libraries(app PRIVATE vsa2::runtime_f32)
#
# Targets (static libraries; the precision's define travels with the target, so a consumer's
# sources see the header in the same precision as the library):
#   vsa2::vsa2_f32, vsa2::vsa2_f64        generated/*.c (1-dof API and the generated arms)
#   vsa2::runtime_f32, vsa2::runtime_f64  c_runtime/vsa2_runtime.c + the above (vsa2_step)
# A target linking both precisions gets conflicting defines: put each precision's callers in
# their own target (the link names differ, so both link into one firmware). docs/integration.md.
cmake_minimum_required(VERSION 3.16)

# The version is the one generated/vsa2.h states (vsa2gen.__version__, the single source).
file(STRINGS "${CMAKE_CURRENT_LIST_DIR}/generated/vsa2.h" _vsa2_version_lines
     REGEX "^#define VSA2_VERSION_(MAJOR|MINOR|PATCH) [0-9]+$")
foreach(_part MAJOR MINOR PATCH)
  string(REGEX REPLACE ".*#define VSA2_VERSION_${_part} ([0-9]+).*" "\\1" _vsa2_${_part} "${_vsa2_version_lines}")
endforeach()
project(vsa2 VERSION ${_vsa2_MAJOR}.${_vsa2_MINOR}.${_vsa2_PATCH} LANGUAGES C)

string(COMPARE EQUAL "${CMAKE_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}" _vsa2_top_level)
# An unset CMAKE_BUILD_TYPE compiles without optimisation (-O0): as the top-level project build
# Release unless one is chosen (-DCMAKE_BUILD_TYPE=Debug, RelWithDebInfo, MinSizeRel). Inside a
# firmware (add_subdirectory) the firmware's build type applies.
if(_vsa2_top_level AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type: Release (default), Debug, RelWithDebInfo, MinSizeRel" FORCE)
endif()

option(VSA2_STRICT_WARNINGS "Compile the library with the strict warning set as errors (gcc/clang)" OFF)
# One law lets the linker drop the other's code from a firmware (docs/integration.md).
set(VSA2_RUNTIME_LAWS "paper;robust" CACHE STRING "Laws built into vsa2::runtime_*: paper, robust or both")
foreach(_law IN LISTS VSA2_RUNTIME_LAWS)
  if(NOT _law MATCHES "^(paper|robust)$")
    message(FATAL_ERROR "VSA2_RUNTIME_LAWS = ${VSA2_RUNTIME_LAWS} is invalid: must be paper, robust or both")
  endif()
endforeach()
if(NOT VSA2_RUNTIME_LAWS)
  message(FATAL_ERROR "VSA2_RUNTIME_LAWS is empty: must be paper, robust or both")
endif()
option(VSA2_INSTALL "Generate the install rules (default: when vsa2 is the top-level project)" ${_vsa2_top_level})

# The strict set of vsa2gen.compiled.STRICT_CFLAGS (a test keeps the two equal), minus -std=c99,
# which C_STANDARD 99 with C_EXTENSIONS OFF gives.
set(VSA2_STRICT_FLAGS -Wall -Wextra -Wpedantic -Werror -Wshadow -Wmissing-prototypes
    -Wdouble-promotion -Wfloat-conversion)

file(GLOB VSA2_GENERATED_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_LIST_DIR}/generated/*.c")
file(GLOB VSA2_GENERATED_HEADERS CONFIGURE_DEPENDS "${CMAKE_CURRENT_LIST_DIR}/generated/*.h")
# Not installed: the reference plant's spring (vsa2gen/sim/plant.c includes it) is no part of the
# library, and the float math (static C copied from templates/) is a part of the library's sources.
list(FILTER VSA2_GENERATED_HEADERS EXCLUDE REGEX "/vsa2_(plant_spring|fast_math)\\.h$")
set(VSA2_RUNTIME_SOURCES "${CMAKE_CURRENT_LIST_DIR}/c_runtime/vsa2_runtime.c")
# vsa2_runtime.c includes c_runtime/vsa2_plan.c (the reference generator) and its parts c_runtime/rt_*.c
# (one translation unit: they are not compiled alone); of these only vsa2_plan.h is a public header.
set(VSA2_RUNTIME_HEADERS "${CMAKE_CURRENT_LIST_DIR}/c_runtime/vsa2_runtime.h" "${CMAKE_CURRENT_LIST_DIR}/c_runtime/vsa2_plan.h")
# Start-up code, semihosting and linker scripts of the QEMU test boards (examples/), not installed.
set(VSA2_C_RUNTIME_DIR "${CMAKE_CURRENT_LIST_DIR}/c_runtime" CACHE INTERNAL "vsa2 c_runtime/ folder")

include(GNUInstallDirs)

function(vsa2_add_library name precision)
  add_library(${name} STATIC ${ARGN})
  add_library(vsa2::${name} ALIAS ${name})
  set_target_properties(${name} PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
                        EXPORT_NAME ${name})
  if(NOT name MATCHES "^vsa2_")
    set_target_properties(${name} PROPERTIES OUTPUT_NAME vsa2_${name})  # libvsa2_runtime_f32.a
  endif()
  if(precision STREQUAL "f32")
    target_compile_definitions(${name} PUBLIC VSA2_SINGLE_PRECISION)
  endif()
  if(VSA2_STRICT_WARNINGS)
    target_compile_options(${name} PRIVATE ${VSA2_STRICT_FLAGS})
  endif()
endfunction()

foreach(precision f32 f64)
  vsa2_add_library(vsa2_${precision} ${precision} ${VSA2_GENERATED_SOURCES})
  target_include_directories(vsa2_${precision} PUBLIC
    "$<BUILD_INTERFACE:${CMAKE_CURRENT_LIST_DIR}/generated>"
    "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/vsa2>")
  if(NOT MSVC)
    target_link_libraries(vsa2_${precision} PUBLIC m)  # <math.h> only
  endif()

  vsa2_add_library(runtime_${precision} ${precision} ${VSA2_RUNTIME_SOURCES})
  target_include_directories(runtime_${precision} PUBLIC
    "$<BUILD_INTERFACE:${CMAKE_CURRENT_LIST_DIR}/c_runtime>"
    "$<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/vsa2>")
  target_link_libraries(runtime_${precision} PUBLIC vsa2_${precision})
  if(NOT "paper" IN_LIST VSA2_RUNTIME_LAWS)
    target_compile_definitions(runtime_${precision} PRIVATE VSA2_RUNTIME_NO_PAPER_LAW)
  endif()
  if(NOT "robust" IN_LIST VSA2_RUNTIME_LAWS)
    target_compile_definitions(runtime_${precision} PRIVATE VSA2_RUNTIME_NO_ROBUST_LAW)
  endif()
endforeach()

if(VSA2_INSTALL)
  include(CMakePackageConfigHelpers)
  set(VSA2_CMAKE_DIR "${CMAKE_INSTALL_LIBDIR}/cmake/vsa2")
  install(TARGETS vsa2_f32 vsa2_f64 runtime_f32 runtime_f64 EXPORT vsa2Targets
          ARCHIVE DESTINATION "${CMAKE_INSTALL_LIBDIR}")
  install(FILES ${VSA2_GENERATED_HEADERS} ${VSA2_RUNTIME_HEADERS}
          DESTINATION "${CMAKE_INSTALL_INCLUDEDIR}/vsa2")
  install(FILES LICENSE DESTINATION "${CMAKE_INSTALL_DATADIR}/doc/vsa2")
  install(EXPORT vsa2Targets NAMESPACE vsa2:: DESTINATION "${VSA2_CMAKE_DIR}")
  configure_package_config_file(cmake/vsa2Config.cmake.in "${CMAKE_CURRENT_BINARY_DIR}/vsa2Config.cmake"
                                INSTALL_DESTINATION "${VSA2_CMAKE_DIR}")
  # 0.x: a minor version may change the API, so only the same major.minor is compatible.
  write_basic_package_version_file("${CMAKE_CURRENT_BINARY_DIR}/vsa2ConfigVersion.cmake"
                                   COMPATIBILITY SameMinorVersion)
  install(FILES "${CMAKE_CURRENT_BINARY_DIR}/vsa2Config.cmake" "${CMAKE_CURRENT_BINARY_DIR}/vsa2ConfigVersion.cmake"
          DESTINATION "${VSA2_CMAKE_DIR}")
endif()
