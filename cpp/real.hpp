// real.hpp - the precision the kernel computes in.
//
// The same sources build a double module (the reference: today's numerics,
// which the optics tests pin) and a float one (the fast path: twice the
// lanes a vector holds, half the memory a path state takes). The build picks
// one per module with -DLENTIS_REAL=float (CMakeLists.txt); each module is a
// whole kernel in its precision, so a scene renders in one precision from the
// camera ray to the pixel sum (the sums over samples are double in both).
// Every constant that depends on the precision (ray offsets, the tolerances
// of iterative solvers, sample quantisation) derives from Real's epsilon
// here or next to its use, with the error bound it covers.
#pragma once

#include <limits>

#ifndef LENTIS_REAL
#define LENTIS_REAL double
#endif

// Every name that depends on Real lives in an inline namespace named for it,
// lentis::in_double or lentis::in_float (the way libc++ versions its ABI), so
// that code is written as lentis::Vec3, and a module can still link a part
// built apart without two definitions of one name. Such a part names itself
// with LENTIS_PART before its first include: the blob of every module is one
// (shapes/blob_model.cpp, lentis::in_double_blob), built once per
// instruction set and linked into both precisions' modules. Headers open the
// namespace with these macros (Mitsuba writes NAMESPACE_BEGIN(mitsuba) for
// the same reason).
#ifndef LENTIS_PART
#define LENTIS_PART
#endif
#define LENTIS_PASTE_(a, b) a##b
#define LENTIS_PASTE(a, b) LENTIS_PASTE_(a, b)
#define LENTIS_NAMESPACE_BEGIN namespace lentis { inline namespace LENTIS_PASTE(LENTIS_PASTE(in_, LENTIS_REAL), LENTIS_PART) {
#define LENTIS_NAMESPACE_END } }
// 1 in a double build, 0 in a float one, for the preprocessor (#if LENTIS_DOUBLE)
#define LENTIS_IS_DOUBLE_double 1
#define LENTIS_IS_DOUBLE_float 0
#define LENTIS_DOUBLE LENTIS_PASTE(LENTIS_IS_DOUBLE_, LENTIS_REAL)

LENTIS_NAMESPACE_BEGIN

using Real = LENTIS_REAL;
static_assert(sizeof(Real) == 4 || sizeof(Real) == 8, "LENTIS_REAL must be float or double");

constexpr bool kDouble = sizeof(Real) == 8;
// significand bits, the implicit one included (53 or 24)
constexpr int kMantissa = std::numeric_limits<Real>::digits;
// unit roundoff u = 2^-53 or 2^-24 (pbrt's MachineEpsilon: half an ulp of 1)
constexpr Real kUnitRoundoff = std::numeric_limits<Real>::epsilon() / 2;
// pbrt-v4's gamma(n) = n u / (1 - n u): the bound on the relative error of
// n rounded operations
constexpr Real gamma_bound(int n) { return (n * kUnitRoundoff) / (1 - n * kUnitRoundoff); }
// A relative rounding margin written for double (v, a multiple of double's
// unit roundoff), as the same multiple of Real's: v in double, v * 2^29 in
// float. For the slack that bounds and tests add over their own rounding
// (a bound widened by 1 + 1e-12, a sign test that needs 1e-13 of the
// magnitude), so that float keeps the reference's number of ulps of margin.
constexpr Real ulps_of(double v) { return Real(kDouble ? v : v * (0x1p-24 / 0x1p-53)); }
// the precision's name, as the module reports it
constexpr const char* kPrecisionName = kDouble ? "double" : "float";

LENTIS_NAMESPACE_END
