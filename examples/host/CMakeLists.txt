# A host project using the installed vsa2 package:
#   cmake -S . -B build/vsa2 && cmake --build build/vsa2 && cmake --install build/vsa2 --prefix /opt/vsa2
#   cmake -S examples/host -B build/host -DCMAKE_PREFIX_PATH=/opt/vsa2 && cmake --build build/host
cmake_minimum_required(VERSION 3.16)
project(vsa2_example_host C)

find_package(vsa2 0.3 REQUIRED CONFIG)

# The same source in both precisions: the target it links carries VSA2_SINGLE_PRECISION or not.
add_executable(vsa2_host_f32 main.c)
target_link_libraries(vsa2_host_f32 PRIVATE vsa2::runtime_f32)
add_executable(vsa2_host_f64 main.c)
target_link_libraries(vsa2_host_f64 PRIVATE vsa2::runtime_f64)
foreach(t vsa2_host_f32 vsa2_host_f64)
  set_target_properties(${t} PROPERTIES C_STANDARD 99 C_EXTENSIONS OFF)
  target_compile_options(${t} PRIVATE -Wall -Wextra -Werror)
endforeach()
