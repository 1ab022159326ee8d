// lanes.hpp - VecN, the 3-vector of the packet tracer's lanes (one path a
// lane, over vreal: simd.hpp), with the arithmetic Vec3 has (math.hpp).
// The optics over it (normalize, ray offsets, Fresnel, mirror and Snell
// directions) are the one-path code itself, written once over the lane type
// (math.hpp, material.hpp): each lane computes what one path computes.
#pragma once

#include "material.hpp"

#ifdef LENTIS_VECTOR_EXT

LENTIS_NAMESPACE_BEGIN

struct VecN {
    vreal x, y, z;
};

inline VecN operator+(const VecN& a, const VecN& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline VecN operator-(const VecN& a, const VecN& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline VecN operator-(const VecN& a) { return {-a.x, -a.y, -a.z}; }
inline VecN operator*(vreal s, const VecN& a) { return {s * a.x, s * a.y, s * a.z}; }
inline VecN operator*(const VecN& a, const VecN& b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline VecN operator/(const VecN& a, vreal s) { return {a.x / s, a.y / s, a.z / s}; }
inline vreal dot(const VecN& a, const VecN& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline VecN select(vmask m, const VecN& a, const VecN& b) { return {m ? a.x : b.x, m ? a.y : b.y, m ? a.z : b.z}; }
inline VecN operator*(Real s, const VecN& a) { return {s * a.x, s * a.y, s * a.z}; }
// std::max({a, b, c}) keeps the first of equals: max_n(max_n(a, b), c)
inline vreal max_abs(const VecN& a) { return max_n(max_n(fabs_n(a.x), fabs_n(a.y)), fabs_n(a.z)); }
inline vreal max_comp(const VecN& a) { return max_n(max_n(a.x, a.y), a.z); }
template <>
inline VecN splat3<VecN>(Vec3 v) { return {splat_n(v.x), splat_n(v.y), splat_n(v.z)}; }
// lane l of a VecN, read and written
inline Vec3 lane(const VecN& v, int l) { return {v.x[l], v.y[l], v.z[l]}; }
inline void set_lane(VecN& v, int l, Vec3 a) { v.x[l] = a.x; v.y[l] = a.y; v.z[l] = a.z; }

LENTIS_NAMESPACE_END

#endif
