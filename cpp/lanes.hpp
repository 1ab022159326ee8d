// lanes.hpp - the optics of a specular path vertex in eight lanes: Vec3,
// ray offsets (math.hpp), Fresnel, mirror and Snell directions
// (material.hpp) over v8d (simd.hpp), for the packet tracer (packet.cpp).
//
// Each function computes in every lane exactly what its scalar namesake
// computes, operation for operation (the same order; no module fuses
// multiply-adds, CMakeLists.txt), with the scalar code's branches as
// selects, so that a lane gives trace()'s bits (tests/test_packet.py). The
// scalar functions are kept apart rather than made templates over the lane
// type: as selects they would compute every branch (a square root and four
// divisions of fresnel_dielectric) for the one-path-at-a-time kernel too.
#pragma once

#include "material.hpp"

#ifdef LENTIS_VECTOR_EXT

namespace lentis {

struct V8 {
    v8d x, y, z;
};

inline V8 operator+(const V8& a, const V8& b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V8 operator-(const V8& a, const V8& b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V8 operator-(const V8& a) { return {-a.x, -a.y, -a.z}; }
inline V8 operator*(v8d s, const V8& a) { return {s * a.x, s * a.y, s * a.z}; }
inline V8 operator*(const V8& a, const V8& b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline V8 operator/(const V8& a, v8d s) { return {a.x / s, a.y / s, a.z / s}; }
inline v8d dot(const V8& a, const V8& b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline V8 select(v8l m, const V8& a, const V8& b) { return {m ? a.x : b.x, m ? a.y : b.y, m ? a.z : b.z}; }
// std::max({a, b, c}) keeps the first of equals: max8(max8(a, b), c)
inline v8d max_abs(const V8& a) { return max8(max8(fabs8(a.x), fabs8(a.y)), fabs8(a.z)); }
inline v8d max_comp(const V8& a) { return max8(max8(a.x, a.y), a.z); }

// normalize() and renormalize()
inline V8 normalize(const V8& a) {
    const v8d l = sqrt8(dot(a, a));
    const v8l ok = (l > 0.0) & ((l - l) == 0.0);
    const V8 n = (1.0 / l) * a;
    const v8d zero = splat8(0);
    return {ok ? n.x : zero, ok ? n.y : zero, ok ? n.z : zero};
}
inline V8 renormalize(const V8& a) {
    const v8d l2 = dot(a, a);
    const v8d e = l2 - 1.0;
    return select(fabs8(e) < 1e-8, (1.5 - 0.5 * l2) * a, normalize(a));
}

// offset_ray_origin(p, ng, w, scale) (err = 0: spheres and planes)
inline V8 offset_ray_origin(const V8& p, const V8& ng, const V8& w, v8d scale) {
    v8d eps = max8(kOffsetRel * max8(scale, max_abs(p)), splat8(4 * 0.0));
    eps = eps == 0.0 ? splat8(std::numeric_limits<double>::min()) : eps;
    return select(dot(w, ng) > 0.0, p + eps * ng, p - eps * ng);
}

// fresnel_dielectric(cos_i, n1, n2, &cos_t)
inline v8d fresnel_dielectric(v8d cos_i, v8d n1, v8d n2, v8d& cos_t_out) {
    const v8d one = splat8(1);
    cos_i = min8(one, max8(splat8(0), cos_i));
    const v8d eta = n1 / n2;
    const v8d cos2_t = (1.0 - eta * eta) + eta * eta * cos_i * cos_i;
    const v8l tir = (cos2_t < 0.0) | ((cos2_t == 0.0) & (eta != 1.0));
    const v8d cos_t = sqrt8(cos2_t);
    cos_t_out = tir ? splat8(0) : cos_t;
    const v8d ds = eta * cos_i + cos_t;
    const v8d rs = (eta * cos_i - cos_t) / ds;
    const v8d rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    v8d F = 0.5 * (rs * rs + rp * rp);
    F = ds > 0.0 ? F : one;   // cos_i = cos_t = 0: grazing limit
    F = eta == 1.0 ? splat8(0) : F;
    return tir ? one : F;
}

// reflect(d, n) and refract(d, n, eta, cos_t)
inline V8 reflect(const V8& d, const V8& n) { return d - (2.0 * dot(d, n)) * n; }
inline V8 refract(const V8& d, const V8& n, v8d eta, v8d cos_t) {
    const v8d cos_i = -dot(d, n);
    return renormalize(eta * d + (eta * cos_i - cos_t) * n);
}

}  // namespace lentis

#endif
