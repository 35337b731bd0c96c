# The firmware example built against the generated CMake:
#   cmake -S examples -B build/examples && cmake --build build/examples && build/examples/firmware_main
cmake_minimum_required(VERSION 3.13)
project(cso_examples LANGUAGES C)
add_subdirectory(../generated/a465_planar a465_planar EXCLUDE_FROM_ALL)
add_executable(firmware_main firmware_main.c)
set_target_properties(firmware_main PROPERTIES C_STANDARD 99 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF)
target_compile_options(firmware_main PRIVATE -Wall -Wextra -Wpedantic -Werror)
target_link_libraries(firmware_main PRIVATE a465_planar_cso)
