// cpu.hpp - what the CPU and its operating system support, for lentis._native
// to pick a kernel module (and lt.build_info() to report).
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace lentis {

// What lentis._native needs to pick a module and lt.build_info() reports:
// the x86-64 micro-architecture levels ("x86-64-v2" .. "x86-64-v4", the
// exact feature sets of -march=x86-64-vN, which the modules are compiled
// for) and the vector extensions. GCC's and Clang's __builtin_cpu_supports
// check the OS's XSAVE state for AVX and AVX-512 too. Only this, the
// baseline module's, is asked: it runs on every CPU of its architecture.
// In the order of the levels and their extensions; compiled into the
// bindings (cpu.cpp, baseline instruction set), so any module can ask.
std::vector<std::pair<std::string, bool>> cpu_features();

}  // namespace lentis
