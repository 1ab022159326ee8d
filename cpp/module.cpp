// module.cpp - one kernel module's init: its name (LENTIS_MODULE: _core,
// _core_f32, _core_avx512, ...), its instruction set, the vector extensions
// it was compiled for and whether it fuses multiply-adds (FUSED:
// LENTIS_FUSED, CMakeLists.txt), which only a translation unit built with
// the module's own flags can say. Everything else is create_module's
// (bindings.cpp, compiled once for the modules of a precision).
#include "bind.hpp"

#ifndef LENTIS_MODULE
#define LENTIS_MODULE _core
#define LENTIS_ISA "baseline"
#endif
#define LENTIS_STRING_(x) #x
#define LENTIS_STRING(x) LENTIS_STRING_(x)

namespace {

// The vector extensions this module was compiled for (what it may execute).
const char* const kExtensions[] = {
#ifdef __SSE2__
    "sse2",
#endif
#ifdef __AVX2__
    "avx2",
#endif
#ifdef __FMA__
    "fma",
#endif
#ifdef __AVX512F__
    "avx512f",
#endif
#ifdef __ARM_NEON
    "neon",
#endif
    nullptr};

#ifdef LENTIS_FUSED
constexpr long kFused = 1;
#else
constexpr long kFused = 0;
#endif

}  // namespace

extern "C" __attribute__((visibility("default"))) PyObject* LENTIS_PASTE(PyInit_, LENTIS_MODULE)() {
    PyObject* m = lentis::create_module(LENTIS_STRING(LENTIS_MODULE), LENTIS_ISA, kExtensions);
    if (m == nullptr) return nullptr;
    PyObject* fused = PyBool_FromLong(kFused);
    if (PyModule_AddObject(m, "FUSED", fused) < 0) {  // (steals `fused` only on success)
        Py_XDECREF(fused);
        Py_DECREF(m);
        return nullptr;
    }
    return m;
}
