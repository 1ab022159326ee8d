cmake_minimum_required(VERSION 3.18)
project(lentis LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

find_package(Python REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
find_package(Threads REQUIRED)

# One extension module, for the baseline instruction set of the target (SSE2
# on x86-64): no -march=native, so a build runs on any CPU of its
# architecture. Per-ISA modules (x86-64-v3, x86-64-v4) chosen at import were
# built and measured at commit 874c442: 0.92-0.98x the baseline's speed on
# this scalar kernel (benchmarks/results/isa.md), so they wait for code that
# uses the width. -ffp-contract=off: the compiler fuses no a*b+c on its own,
# so a build for another -march computes the same bits.
pybind11_add_module(_core
  cpp/bindings.cpp
  cpp/aovs.cpp
  cpp/integrator.cpp
  cpp/queries.cpp
  cpp/render.cpp)
target_include_directories(_core PRIVATE cpp)
target_link_libraries(_core PRIVATE Threads::Threads)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  # -O3 for the kernel; no -ffast-math: the optics tests need IEEE semantics
  # (inf distances, exact Fresnel at ior 1, NaN checks). -Wno-psabi: the
  # fixed-width vectors of simd.hpp never cross a function boundary of the module.
  target_compile_options(_core PRIVATE -O3 -Wall -Wextra -Wno-psabi -ffp-contract=off)
endif()
option(LENTIS_SANITIZE "Build with address and undefined-behaviour sanitisers" OFF)
if(LENTIS_SANITIZE)
  target_compile_options(_core PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(_core PRIVATE -fsanitize=address,undefined)
endif()

install(TARGETS _core LIBRARY DESTINATION lentis)
# the bundled scenes, so that `lentis render` works from any directory
install(DIRECTORY scenes/ DESTINATION lentis/data FILES_MATCHING PATTERN "*.toml" PATTERN "*.txt")
