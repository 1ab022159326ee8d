// lanes.hpp - the optics of a specular path vertex in vector lanes: Vec3,
// ray offsets (math.hpp), Fresnel, mirror and Snell directions
// (material.hpp) over vreal (simd.hpp), for the packet tracer (packet.cpp).
//
// Each function computes in every lane exactly what its scalar namesake
// computes, operation for operation (the same order), with the scalar
// code's branches as selects, so that a lane gives trace()'s bits where the
// module does not fuse multiply-adds, and its value within rounding where it
// does (CMakeLists.txt; tests/test_packet.py). The
// scalar functions are kept apart rather than made templates over the lane
// type: as selects they would compute every branch (a square root and four
// divisions of fresnel_dielectric) for the one-path-at-a-time kernel too.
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
// std::max({a, b, c}) keeps the first of equals: max_n(max_n(a, b), c)
inline vreal max_abs(const VecN& a) { return max_n(max_n(fabs_n(a.x), fabs_n(a.y)), fabs_n(a.z)); }
inline vreal max_comp(const VecN& a) { return max_n(max_n(a.x, a.y), a.z); }

// normalize() and renormalize()
inline VecN normalize(const VecN& a) {
    const vreal l = sqrt_n(dot(a, a));
    const vmask ok = (l > 0.0) & ((l - l) == 0.0);
    const VecN n = (1.0 / l) * a;
    const vreal zero = splat_n(0);
    return {ok ? n.x : zero, ok ? n.y : zero, ok ? n.z : zero};
}
inline VecN renormalize(const VecN& a) {
    const vreal l2 = dot(a, a);
    const vreal e = l2 - 1.0;
    const vmask near = fabs_n(e) < kRenormalizeTol;
    const VecN fast = (Real(1.5) - Real(0.5) * l2) * a;
    return any_n(~near) ? select(near, fast, normalize(a)) : fast;  // (the square root only where a lane needs it)
}

// offset_ray_origin(p, ng, w, scale) (err = 0: spheres and planes)
inline VecN offset_ray_origin(const VecN& p, const VecN& ng, const VecN& w, vreal scale) {
    vreal eps = max_n(kOffsetRel * max_n(scale, max_abs(p)), splat_n(4 * 0.0));
    eps = eps == 0.0 ? splat_n(std::numeric_limits<Real>::min()) : eps;
    return select(dot(w, ng) > 0.0, p + eps * ng, p - eps * ng);
}

// fresnel_dielectric(cos_i, n1, n2, &cos_t)
inline vreal fresnel_dielectric(vreal cos_i, vreal n1, vreal n2, vreal& cos_t_out) {
    const vreal one = splat_n(1);
    cos_i = min_n(one, max_n(splat_n(0), cos_i));
    const vreal eta = n1 / n2;
    const vreal cos2_t = (1.0 - eta * eta) + eta * eta * cos_i * cos_i;
    const vmask tir = (cos2_t < 0.0) | ((cos2_t == 0.0) & (eta != 1.0));
    const vreal cos_t = sqrt_n(cos2_t);
    cos_t_out = tir ? splat_n(0) : cos_t;
    const vreal ds = eta * cos_i + cos_t;
    const vreal rs = (eta * cos_i - cos_t) / ds;
    const vreal rp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    vreal F = 0.5 * (rs * rs + rp * rp);
    F = ds > 0.0 ? F : one;   // cos_i = cos_t = 0: grazing limit
    F = eta == 1.0 ? splat_n(0) : F;
    return tir ? one : F;
}

// reflect(d, n) and refract(d, n, eta, cos_t)
inline VecN reflect(const VecN& d, const VecN& n) { return d - (2.0 * dot(d, n)) * n; }
inline VecN refract(const VecN& d, const VecN& n, vreal eta, vreal cos_t) {
    const vreal cos_i = -dot(d, n);
    return renormalize(eta * d + (eta * cos_i - cos_t) * n);
}

LENTIS_NAMESPACE_END

#endif
