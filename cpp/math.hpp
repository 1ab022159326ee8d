// math.hpp - vectors, rays and robust ray offsets.
//
// Geometry is computed in double. lentis promises the same image for a scene
// scaled by 1e-4 or 1e5 and stable hits at grazing angles; in a scalar kernel
// double costs little over float and keeps the quadratic solves (sphere, blob
// shells) and the self-intersection offsets well conditioned at any scale.
// Colours and sample weights are double too: they are summed per pixel over
// thousands of samples before being written to float32.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>

namespace lentis {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInf = std::numeric_limits<double>::infinity();

struct Vec3 {
    double x = 0, y = 0, z = 0;
    Vec3() = default;
    constexpr Vec3(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
    double operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    double& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline Vec3 operator*(Vec3 a, double s) { return {s * a.x, s * a.y, s * a.z}; }
inline Vec3 operator*(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline Vec3 operator/(Vec3 a, double s) { return {a.x / s, a.y / s, a.z / s}; }
inline Vec3& operator+=(Vec3& a, Vec3 b) { a.x += b.x; a.y += b.y; a.z += b.z; return a; }
inline Vec3& operator*=(Vec3& a, Vec3 b) { a.x *= b.x; a.y *= b.y; a.z *= b.z; return a; }
inline Vec3& operator*=(Vec3& a, double s) { a.x *= s; a.y *= s; a.z *= s; return a; }
inline double dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline double length_sq(Vec3 a) { return dot(a, a); }
inline double length(Vec3 a) { return std::sqrt(dot(a, a)); }
// Returns a unit vector, or the zero vector for a zero (or non-finite) input.
inline Vec3 normalize(Vec3 a) {
    double l = length(a);
    return (l > 0 && std::isfinite(l)) ? a / l : Vec3{};
}
inline double max_abs(Vec3 a) { return std::max({std::fabs(a.x), std::fabs(a.y), std::fabs(a.z)}); }
inline double max_comp(Vec3 a) { return std::max({a.x, a.y, a.z}); }
inline bool is_finite(Vec3 a) { return std::isfinite(a.x) && std::isfinite(a.y) && std::isfinite(a.z); }
inline Vec3 vexp(Vec3 a) { return {std::exp(a.x), std::exp(a.y), std::exp(a.z)}; }

using Color = Vec3;

struct Ray {
    Vec3 o;  // origin
    Vec3 d;  // unit direction
    Vec3 at(double t) const { return o + t * d; }
};

// Relative size of the offset that moves a spawned ray off the surface it
// starts on. Hit points are computed (and, for spheres, re-projected) in
// double, with absolute error a few ulps of the largest coordinate involved;
// 2^-32 of that magnitude is ~1e6 ulps of margin yet far below any feature a
// scene can resolve, and it scales with the scene, so the same scene at 1e-4
// or 1e5 offsets by the same fraction of its size.
constexpr double kOffsetRel = 2.3283064365386963e-10;  // 2^-32

// Offsets p along the geometric normal ng to the side that direction w leaves
// to. `scale` is the magnitude that bounds the hit point's rounding error
// (max |coordinate| of the point and of the primitive it lies on); `err` is
// an absolute error bound of the hit point beyond rounding (the distance
// tolerance of an iteratively found surface), offset past fourfold.
inline Vec3 offset_ray_origin(Vec3 p, Vec3 ng, Vec3 w, double scale, double err = 0) {
    double eps = std::max(kOffsetRel * std::max(scale, max_abs(p)), 4 * err);
    if (eps == 0) eps = std::numeric_limits<double>::min();
    return dot(w, ng) > 0 ? p + eps * ng : p - eps * ng;
}

// An orthonormal basis around a unit vector n (Duff et al. 2017).
inline void onb(Vec3 n, Vec3& t, Vec3& b) {
    double s = std::copysign(1.0, n.z);
    double a = -1.0 / (s + n.z);
    double c = n.x * n.y * a;
    t = {1.0 + s * n.x * n.x * a, s * c, -s * n.x};
    b = {c, s + n.y * n.y * a, -n.y};
}

}  // namespace lentis
