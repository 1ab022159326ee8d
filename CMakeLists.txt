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

# One extension module per instruction set and precision, all from the same
# sources. Precision (cpp/real.hpp): `_core*` compute in double, the
# reference; `_core*_f32` in float, the fast path (sixteen lanes a vector
# instead of eight); Scene(precision=...) chooses (python/lentis/precision.py).
# Instruction sets: the
# baseline `_core` (SSE2 on x86-64, the only one elsewhere) and, on x86-64,
# `_core_avx2` (x86-64-v3: AVX2, FMA, BMI) and `_core_avx512` (x86-64-v4:
# AVX-512 F/BW/DQ/VL). lentis._native picks the widest the CPU runs at
# import time, so one build runs on any x86-64 CPU with no -march=native.
# Each module's vector is its instruction set's register (cpp/simd.hpp), and
# every module with four lanes or more traces packets (cpp/packet.hpp).
# Multiply-adds: the AVX2 and AVX-512 modules fuse a*b+c where the compiler
# finds one (-ffp-contract=fast: 15-19 % fewer instructions on scene A,
# callgrind); the baseline does not (-ffp-contract=off: SSE2 has no FMA,
# and elsewhere the baseline stays the unfused reference). So modules agree
# within noise, not to the bit (tests/test_build.py); within one module the
# bits do not depend on threads or tile order.
option(LENTIS_SANITIZE "Build with address and undefined-behaviour sanitisers" OFF)
set(LENTIS_SOURCES cpp/aovs.cpp cpp/integrator.cpp cpp/packet.cpp cpp/queries.cpp cpp/render.cpp)
# Build time (CONTRIBUTING.md, "Build time"): every module compiles the
# kernel's sources again, so the cost that counts is per module. The kernel
# sources of a module are one unity translation unit (headers parsed and
# templates instantiated once, not five times). bindings.cpp, the pybind11
# glue that runs once per call from Python, is compiled once per precision,
# for the baseline instruction set, unoptimised and outside link-time
# optimisation, and linked into every module of its precision (its types'
# layout is checked against the kernel's when a module loads: cpp/layout.hpp).
# It calls the kernel only through functions the kernel defines
# (cpp/queries.hpp, render.hpp, aovs.hpp), so no kernel loop runs in its
# code; it is linked after the kernel, so where both emit an inline function
# the kernel's own copy (-O3, the module's instruction set) is the one the
# module uses. Each module adds only module.cpp, its init.
set(LENTIS_GLUE_OPTIONS "")
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang" AND NOT LENTIS_SANITIZE)
  set(LENTIS_GLUE_OPTIONS -O0 -fno-lto)
endif()
set_source_files_properties(cpp/module.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON COMPILE_OPTIONS "${LENTIS_GLUE_OPTIONS}")
# the flags of every translation unit of a module
function(lentis_flags target isa real)
  target_include_directories(${target} PRIVATE cpp)
  target_compile_definitions(${target} PRIVATE LENTIS_ISA="${isa}" LENTIS_REAL=${real})
  if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
    # -O3 for the kernel; no -ffast-math: the optics tests need IEEE semantics
    # (inf distances, exact Fresnel at ior 1, NaN checks). -Wno-psabi: the
    # fixed-width vectors of simd.hpp change no interface that leaves a module.
    target_compile_options(${target} PRIVATE -O3 -Wall -Wextra -Wno-psabi -ffp-contract=off ${ARGN})
  endif()
  if(LENTIS_SANITIZE)
    target_compile_options(${target} PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
    # GCC 12's SLP vectoriser crashes (internal compiler error) on the
    # AVX-512 float module's choose_specular under the sanitisers; the
    # sanitised build checks memory and UB, not speed
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(${target} PRIVATE -fno-tree-slp-vectorize)
    endif()
  endif()
endfunction()
# the bindings of a precision (see above), compiled once for all its modules
function(lentis_bindings real)
  add_library(lentis_bindings_${real} OBJECT cpp/bindings.cpp cpp/cpu.cpp)
  lentis_flags(lentis_bindings_${real} baseline ${real})
  target_compile_options(lentis_bindings_${real} PRIVATE ${LENTIS_GLUE_OPTIONS})
  target_link_libraries(lentis_bindings_${real} PRIVATE pybind11::module)
  set_target_properties(lentis_bindings_${real} PROPERTIES POSITION_INDEPENDENT_CODE ON
                        CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
endfunction()
lentis_bindings(double)
lentis_bindings(float)
# an object library of a module's kernel code, in the module's flags
function(lentis_kernel_objects target isa real)
  add_library(${target} OBJECT ${ARGN})
  set_target_properties(${target} PROPERTIES POSITION_INDEPENDENT_CODE ON
                        CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)
  lentis_flags(${target} ${isa} ${real} ${LENTIS_ISA_FLAGS})
endfunction()
function(lentis_module name isa real blob)
  set(LENTIS_ISA_FLAGS ${ARGN})
  lentis_kernel_objects(${name}_kernel ${isa} ${real} ${LENTIS_SOURCES})
  set_target_properties(${name}_kernel PROPERTIES UNITY_BUILD ON UNITY_BUILD_MODE BATCH UNITY_BUILD_BATCH_SIZE 0)
  # link-time optimisation of the kernel (pybind11's flags), which inlines
  # what a translation unit alone must keep callable (12 % fewer instructions
  # on scene A, float: callgrind)
  target_link_libraries(${name}_kernel PRIVATE pybind11::lto)
  # The kernel's objects are linked first: where the kernel and the bindings
  # both emit an inline function, the linker keeps the first copy, and it
  # must be the kernel's (-O3, the module's instruction set), which the
  # kernel's own calls then use too.
  pybind11_add_module(${name} $<TARGET_OBJECTS:${name}_kernel> $<TARGET_OBJECTS:${blob}>
                      $<TARGET_OBJECTS:lentis_bindings_${real}> cpp/module.cpp)
  lentis_flags(${name} ${isa} ${real} ${ARGN})
  target_compile_definitions(${name} PRIVATE LENTIS_MODULE=${name})
  target_link_libraries(${name} PRIVATE Threads::Threads)
  if(LENTIS_SANITIZE)
    target_link_options(${name} PRIVATE -fsanitize=address,undefined)
  endif()
  install(TARGETS ${name} LIBRARY DESTINATION lentis)
endfunction()
# The two modules of an instruction set (ARGN: its flags). Blobs are computed
# in double in every module (cpp/shapes/blob_model.hpp), so the double Blob
# is compiled once per instruction set, a part of its own with names of its
# own (cpp/real.hpp), and linked into both modules.
function(lentis_isa suffix isa)
  set(LENTIS_ISA_FLAGS ${ARGN})
  lentis_kernel_objects(lentis_blob_${isa} ${isa} double cpp/shapes/blob_model.cpp)
  lentis_module(_core${suffix} ${isa} double lentis_blob_${isa} ${ARGN})
  lentis_module(_core${suffix}_f32 ${isa} float lentis_blob_${isa} ${ARGN})
endfunction()

lentis_isa("" baseline)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$" AND CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  set(fused -ffp-contract=fast -DLENTIS_FUSED=1)
  lentis_isa(_avx2 avx2 -march=x86-64-v3 -mtune=generic ${fused})
  lentis_isa(_avx512 avx512 -march=x86-64-v4 -mtune=generic ${fused})
endif()

# the bundled scenes, so that `lentis render` works from any directory
install(DIRECTORY scenes/ DESTINATION lentis/data FILES_MATCHING PATTERN "*.toml" PATTERN "*.txt")
