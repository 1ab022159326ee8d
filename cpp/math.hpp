// math.hpp - vectors, rays and robust ray offsets.
//
// Geometry is computed in Real (real.hpp): double in the reference modules,
// float in the fast ones. lentis promises the same image for a scene scaled
// by 1e-4 or 1e5 and stable hits at grazing angles in both: the quadratic
// solves (sphere, blob shells) are written to stay well conditioned at any
// scale, and the self-intersection offsets below scale with the scene and
// with Real's rounding. Colours and sample weights are Real along a path; a
// pixel sums its samples in double before the image is written to float32.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

#include "simd.hpp"

// Keeps a large function out of its callers: the shape table's visit
// (scene.hpp) instantiates every kind's intersect in one switch, and an
// inlined blob march there made GCC stop inlining the cheap sphere and plane
// tests (8% of a sample's time on the dof and glass scenes).
#if defined(__GNUC__) || defined(__clang__)
#define LENTIS_NOINLINE __attribute__((noinline))
#elif defined(_MSC_VER)
#define LENTIS_NOINLINE __declspec(noinline)
#else
#define LENTIS_NOINLINE
#endif

LENTIS_NAMESPACE_BEGIN

constexpr Real kPi = 3.14159265358979323846;
constexpr Real kInf = std::numeric_limits<Real>::infinity();

struct Vec3 {
    Real x = 0, y = 0, z = 0;
    Vec3() = default;
    constexpr Vec3(Real x_, Real y_, Real z_) : x(x_), y(y_), z(z_) {}
    Real operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    Real& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(Real s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline Vec3 operator*(Vec3 a, Real s) { return {s * a.x, s * a.y, s * a.z}; }
inline Vec3 operator*(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline Vec3 operator/(Vec3 a, Real s) { return {a.x / s, a.y / s, a.z / s}; }
inline Vec3& operator+=(Vec3& a, Vec3 b) { a.x += b.x; a.y += b.y; a.z += b.z; return a; }
inline Vec3& operator*=(Vec3& a, Vec3 b) { a.x *= b.x; a.y *= b.y; a.z *= b.z; return a; }
inline Vec3& operator*=(Vec3& a, Real s) { a.x *= s; a.y *= s; a.z *= s; return a; }
inline Real dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline Real length_sq(Vec3 a) { return dot(a, a); }
inline Real length(Vec3 a) { return std::sqrt(dot(a, a)); }
// floor(x) by integer truncation below 2^52 (without SSE4.1, std::floor is a
// libm call); larger and non-finite x go through std::floor.
inline Real fast_floor(Real x) {
    if (std::fabs(x) < Real(0x1p52)) {
        Real t = Real(int64_t(x));
        return t > x ? t - 1 : t;
    }
    return std::floor(x);
}

// A vector that is unit up to rounding or a small relative error e (|a|^2 =
// 1 + e, |e| < kRenormalizeTol), made unit by one Newton step for 1/sqrt (the
// result's length is 1 + O(e^2), below an ulp): no square root or division
// on the path's critical chain. Anything farther from unit is normalised
// exactly. The bound is below sqrt(u) so that e^2 stays under the unit
// roundoff: 1e-8 in double (sqrt(u) = 1.1e-8), 2^-13 in float (2.4e-4).
constexpr Real kRenormalizeTol = kDouble ? Real(1e-8) : Real(0x1p-13);
inline Real max_abs(Vec3 a) { return std::max({std::fabs(a.x), std::fabs(a.y), std::fabs(a.z)}); }
inline Real max_comp(Vec3 a) { return std::max({a.x, a.y, a.z}); }
inline bool is_finite(Vec3 a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); }
inline Vec3 vexp(Vec3 a) { return {std::exp(a.x), std::exp(a.y), std::exp(a.z)}; }

using Color = Vec3;

// sin and cos of |x| <= pi/4 by their Taylor series to x^15 and x^16, whose
// remainders are below 5e-17 there: as accurate as libm, without its range
// reduction and call (the lens sample needs both for every ray). T is Real
// or vreal (simd.hpp).
template <class T>
inline void sincos_quarter(T x, T& s, T& c) {
    T x2 = x * x;
    s = x * (Real(1.0) + x2 * (-Real(1.0) / 6 + x2 * (Real(1.0) / 120 + x2 * (-Real(1.0) / 5040 + x2 * (Real(1.0) / 362880 +
        x2 * (-Real(1.0) / 39916800 + x2 * (Real(1.0) / 6227020800 + x2 * (-Real(1.0) / 1307674368000))))))));
    c = Real(1.0) + x2 * (-Real(0.5) + x2 * (Real(1.0) / 24 + x2 * (-Real(1.0) / 720 + x2 * (Real(1.0) / 40320 + x2 * (-Real(1.0) / 3628800 +
        x2 * (Real(1.0) / 479001600 + x2 * (-Real(1.0) / 87178291200 + x2 * (Real(1.0) / 20922789888000))))))));
}

// Lane-generic helpers: the same expressions in Real and in vreal
// (simd.hpp), so that a vector stage computes in each lane exactly what the
// scalar code computes.
template <class T> inline T bc(Real x);
template <> inline Real bc<Real>(Real x) { return x; }
inline Real vsel(bool m, Real a, Real b) { return m ? a : b; }
inline Real vfabs(Real x) { return std::fabs(x); }
inline Real vsqrt(Real x) { return std::sqrt(x); }
inline Real vmax(Real a, Real b) { return std::max(a, b); }
inline Real vmin(Real a, Real b) { return std::min(a, b); }
inline Real vcopysign(Real x, Real y) { return std::copysign(x, y); }
inline bool vsignbit(Real x) { return std::signbit(x); }
inline bool visnan(Real x) { return std::isnan(x); }
inline bool visfinite(Real x) { return std::isfinite(x); }
#ifdef LENTIS_VECTOR_EXT
template <> inline vreal bc<vreal>(Real x) { return splat_n(x); }
inline vreal vsel(vmask m, vreal a, vreal b) { return m ? a : b; }
inline vreal vfabs(vreal x) { return fabs_n(x); }
inline vreal vsqrt(vreal x) { return sqrt_n(x); }
inline vreal vmax(vreal a, vreal b) { return max_n(a, b); }
inline vreal vmin(vreal a, vreal b) { return min_n(a, b); }
inline vreal vcopysign(vreal x, vreal y) { return copysign_n(x, y); }
inline vmask vsignbit(vreal x) { return (vmask)x < 0; }
inline vmask visnan(vreal x) { return x != x; }
inline vmask visfinite(vreal x) { return (x - x) == 0.0; }
#endif
// masks: bool for one path, vmask for lanes
inline bool any_lane(bool m) { return m; }
inline bool all_lanes(bool m) { return m; }
inline bool mnot(bool m) { return !m; }
inline Vec3 select(bool m, Vec3 a, Vec3 b) { return m ? a : b; }
#ifdef LENTIS_VECTOR_EXT
inline bool any_lane(vmask m) { return any_n(m); }
inline bool all_lanes(vmask m) { return !any_n(~m); }
inline vmask mnot(vmask m) { return ~m; }
#endif
// a Vec3 in every lane of V (Vec3 itself; VecN: lanes.hpp)
template <class V>
V splat3(Vec3 v);
template <>
inline Vec3 splat3<Vec3>(Vec3 v) { return v; }
// the mask type of a Real or a vreal
template <class T>
using mask_t = decltype(T{} < T{});

// The vector operations below are written once over the lane type: V is
// Vec3 (one path) or VecN (lanes.hpp: one path a lane), T its Real or vreal.
// Each lane computes what one path computes, operation for operation.

// Returns a unit vector, or the zero vector for a zero (or non-finite) input.
// (One division and three products: within an ulp of dividing each component.)
template <class V>
inline V normalize(const V& a) {
    const auto l = vsqrt(dot(a, a));
    return select((l > Real(0)) & visfinite(l), (Real(1.0) / l) * a, V{});
}
// renormalize(): see kRenormalizeTol (the square root only where a lane needs it)
template <class V>
inline V renormalize(const V& a) {
    const auto l2 = dot(a, a);
    const auto near = vfabs(l2 - Real(1)) < kRenormalizeTol;
    const V fast = (Real(1.5) - Real(0.5) * l2) * a;
    return any_lane(mnot(near)) ? select(near, fast, normalize(a)) : fast;
}

// normalize() of a vector given by components, in place.
template <class T>
inline void normalize3(T& x, T& y, T& z) {
    T l = vsqrt(x * x + y * y + z * z);
    auto ok = (l > bc<T>(0)) & visfinite(l);
    T inv = Real(1.0) / l;
    x = vsel(ok, inv * x, bc<T>(0)); y = vsel(ok, inv * y, bc<T>(0)); z = vsel(ok, inv * z, bc<T>(0));
}

// atan2(y, x) within 3e-11 rad of the exact value (libm's takes ~3x as long
// and dominated environment lookups). Octant reduction to a = min/max in
// [0, 1], then an odd minimax polynomial of degree 23 for atan(a) (fitted by
// iteratively reweighted least squares; max error 2.2e-11 over [0, 1]).
// Exact at the axes (atan(0) = 0). Same signs as std::atan2, including
// atan2(+-0, x < 0) = +-pi; NaN in, NaN out. For finite arguments; T is
// Real or vreal (lane by lane the same values).
template <class T>
inline T fast_atan2(T y, T x) {
    T ax = vfabs(x), ay = vfabs(y);
    T mx = vmax(ax, ay), mn = vmin(ax, ay);
    T a = vsel(mx > bc<T>(0), mn / mx, bc<T>(0));
    T s = a * a, s2 = s * s, s4 = s2 * s2, s8 = s4 * s4;
    // Estrin's scheme, for instruction-level parallelism
    T p01 = Real(0.9999999994271076) + -Real(0.33333327022293785) * s;
    T p23 = Real(0.19999793165829977) + -Real(0.14282547613269969) * s;
    T p45 = Real(0.11083648964910041) + -Real(0.089410368819020231) * s;
    T p67 = Real(0.071428778230106196) + -Real(0.052511398989455824) * s;
    T p89 = Real(0.032229227149516967) + -Real(0.014718980360368443) * s;
    T pab = Real(0.004292787542162578) + -Real(0.00058755575646245867) * s;
    T q0 = p01 + p23 * s2, q1 = p45 + p67 * s2, q2 = p89 + pab * s2;
    T r = a * ((q0 + q1 * s4) + q2 * s8);
    r = vsel(ay > ax, Real(0.5) * kPi - r, r);
    r = vsel(vsignbit(x), kPi - r, r);
    return vsel(visnan(x) | visnan(y), x + y, vcopysign(r, y));
}

struct Ray {
    Vec3 o;  // origin
    Vec3 d;  // unit direction
    Vec3 at(Real t) const { return o + t * d; }
};

// Relative size of the offset that moves a spawned ray off the surface it
// starts on. Hit points are computed (and, for spheres and planes,
// re-projected) in Real, with absolute error a few ulps of the largest
// coordinate involved: the re-projected point c + r n is within gamma(5)
// of max(|c|, r) (pbrt-v4's bound for the same step), and the next ray's
// first operation (o - c) adds one rounding. The offset is that bound times
// a margin, relative, so that it scales with the scene and the same scene at
// 1e-4 or 1e5 offsets by the same fraction of its size:
//   * double: 2^-32, about 2^20 ulps (the reference's historical margin, far
//     below any feature a scene resolves);
//   * float: 2^-18, 32 ulps, six times gamma(5): small against features of
//     2^-10 of the scene's magnitude (256 offsets), the smallest that
//     precision="auto" gives to float (python/lentis/precision.py).
constexpr Real kOffsetRel = kDouble ? Real(0x1p-32) : Real(0x1p-18);
static_assert(kOffsetRel > 6 * gamma_bound(5), "the offset must cover the re-projected hit's error");

// Offsets p along the geometric normal ng to the side that direction w leaves
// to. `scale` is the magnitude that bounds the hit point's rounding error
// (max |coordinate| of the point and of the primitive it lies on); `err` is
// an absolute error bound of the hit point beyond rounding (the distance
// tolerance of an iteratively found surface), offset past fourfold.
// (V and T as for normalize: one path or lanes.)
template <class V, class T>
inline V offset_ray_origin(const V& p, const V& ng, const V& w, T scale, T err = T{}) {
    T eps = vmax(kOffsetRel * vmax(scale, max_abs(p)), Real(4) * err);
    eps = vsel(eps == Real(0), bc<T>(std::numeric_limits<Real>::min()), eps);
    return select(dot(w, ng) > Real(0), p + eps * ng, p - eps * ng);
}

// An orthonormal basis around a unit vector n (Duff et al. 2017).
inline void onb(Vec3 n, Vec3& t, Vec3& b) {
    Real s = std::copysign(Real(1), n.z);
    Real a = Real(-1) / (s + n.z);
    Real c = n.x * n.y * a;
    t = {Real(1) + s * n.x * n.x * a, s * c, -s * n.x};
    b = {c, s + n.y * n.y * a, -n.y};
}

LENTIS_NAMESPACE_END
