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
  # (inf distances, exact Fresnel at ior 1, NaN checks).
  target_compile_options(_core PRIVATE -O3 -Wall -Wextra)
endif()
option(LENTIS_SANITIZE "Build with address and undefined-behaviour sanitisers" OFF)
if(LENTIS_SANITIZE)
  target_compile_options(_core PRIVATE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(_core PRIVATE -fsanitize=address,undefined)
endif()

install(TARGETS _core LIBRARY DESTINATION lentis)
# the bundled scenes, so that `lentis render` works from any directory
install(DIRECTORY scenes/ DESTINATION lentis/data FILES_MATCHING PATTERN "*.toml" PATTERN "*.txt")
