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

namespace lentis {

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

}  // namespace lentis
