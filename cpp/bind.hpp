// bind.hpp - the one entry point from a module's init (module.cpp) into the
// bindings (bindings.cpp), declared without pybind11 so that module.cpp,
// compiled once per module, costs a fraction of a second.
#pragma once

#include <Python.h>

#include "real.hpp"

LENTIS_NAMESPACE_BEGIN

// A new kernel module `name` (lentis._core*, the init of a C extension: a
// new reference, or nullptr with an ImportError set) with every function,
// class and constant of the kernel, and `isa` and `extensions` (a
// nullptr-terminated list), which only the module's own flags can say,
// as ISA and VECTOR_EXTENSIONS.
PyObject* create_module(const char* name, const char* isa, const char* const* extensions);

LENTIS_NAMESPACE_END
