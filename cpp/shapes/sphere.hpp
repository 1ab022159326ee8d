// sphere.hpp - spheres and planes.
//
// Every shape offers the same interface to the scene's table (scene.hpp):
// intersect(ray, tmin, tmax, scratch) -> t or kInf, fill(ray, t, hit),
// contains(p), size() (for the nesting order of media), bounding_sphere(c, r)
// (false for unbounded shapes, which the object tree leaves out), and the
// material and object_id fields.
#pragma once

#include "hit.hpp"
#include "scratch.hpp"

LENTIS_NAMESPACE_BEGIN

// The intersections and the hit fills below are written once over the lane
// type (math.hpp: V Vec3 or VecN, T Real or vreal): one path calls them with
// its ray, the packet tracer (packet.cpp) with its lanes' rays, and with the
// lanes' own spheres and planes gathered into lanes for the fills.

// Smallest root t in (tmin, tmax) of |o + t d - c| = r, or kInf.
// Uses the discriminant in the form r^2 - |oc - (oc.d) d|^2 (Haines et
// al., "Precision Improvements for Ray/Sphere Intersection", Ray Tracing
// Gems 2019), which stays accurate for far or tiny spheres, and the
// cancellation-free pair of roots q and c/q.
template <class V, class T>
inline T sphere_distance(const V& c, Real radius, const V& o, const V& d, T tmin, T tmax) {
    const V oc = o - c;
    const T b = dot(oc, d);
    const V perp = oc - b * d;
    const Real rr = radius * radius;
    const T disc = rr - dot(perp, perp);
    const mask_t<T> miss = disc < Real(0);
    if (all_lanes(miss)) return bc<T>(kInf);
    const T cc = dot(oc, oc) - rr;
    const T q = -b - vcopysign(vsqrt(disc), b);
    const T t1 = vsel(q != Real(0), cc / q, bc<T>(0));
    const mask_t<T> swap = q > t1;
    const T lo = vsel(swap, t1, q), hi = vsel(swap, q, t1);
    const T t = vsel((lo > tmin) & (lo < tmax), lo, vsel((hi > tmin) & (hi < tmax), hi, bc<T>(kInf)));
    return vsel(miss, bc<T>(kInf), t);
}

// A sphere's hit at distance t: the point re-projected onto the sphere,
// which removes the error that t * d accumulated, its normal and the
// magnitude of its rounding. (p - c) / radius is unit up to the error of t *
// d: renormalised without a square root or division (exactly when it is
// farther off, or where 1 / radius overflows: `finite` false).
template <class V, class T>
inline void sphere_fill(const V& c, T radius, T inv_radius, mask_t<T> finite, const V& o, const V& d, T t, V& p,
                        V& n, T& scale) {
    const V pc = (o + t * d) - c;
    n = renormalize(inv_radius * pc);
    if (any_lane(mnot(finite))) n = select(finite, n, normalize(pc));
    n = select(dot(n, n) == Real(0), -d, n);
    p = c + radius * n;
    scale = max_abs(c) + radius;
}

// The plane through `point` with unit normal n: its hit distance in (tmin,
// tmax) or kInf, and its hit (the point projected onto the plane, to remove
// the error of t * d).
template <class V, class T>
inline T plane_distance(const V& point, const V& n, const V& o, const V& d, T tmin, T tmax) {
    const T denom = dot(d, n);
    const T t = dot(point - o, n) / denom;
    return vsel((denom == Real(0)) | mnot((t > tmin) & (t < tmax)), bc<T>(kInf), t);
}
template <class V, class T>
inline void plane_fill(const V& point, const V& n, const V& o, const V& d, T t, V& p, T& scale) {
    const V q = o + t * d;
    p = q - dot(q - point, n) * n;
    scale = vmax(max_abs(point), max_abs(o));
}

struct Sphere {
    Vec3 center;
    Real radius = 1;
    int material = 0;
    int object_id = 0;
    Real inv_radius = 1;  // 1 / radius, set with it

    Real intersect(const Ray& r, Real tmin, Real tmax) const {
        return sphere_distance(center, radius, r.o, r.d, tmin, tmax);
    }
    Real intersect(const Ray& r, Real tmin, Real tmax, ThreadScratch&) const {
        return intersect(r, tmin, tmax);
    }
    void fill(const Ray& r, Real t, Hit& h) const {
        sphere_fill(center, radius, inv_radius, bool(std::isfinite(inv_radius)), r.o, r.d, t, h.p, h.ng, h.scale);
        h.ns = h.ng;
    }

    bool contains(Vec3 p) const { return length_sq(p - center) < radius * radius; }
    Real size() const { return radius; }
    bool bounding_sphere(Vec3& c, Real& r) const { c = center; r = radius; return true; }
};

struct Plane {
    Vec3 point;
    Vec3 normal{0, 1, 0};  // unit; the plane's "inside" is the half-space behind it
    int material = 0;
    int object_id = 0;

    Real intersect(const Ray& r, Real tmin, Real tmax) const {
        return plane_distance(point, normal, r.o, r.d, tmin, tmax);
    }
    Real intersect(const Ray& r, Real tmin, Real tmax, ThreadScratch&) const {
        return intersect(r, tmin, tmax);
    }
    void fill(const Ray& r, Real t, Hit& h) const {
        plane_fill(point, normal, r.o, r.d, t, h.p, h.scale);
        h.ng = h.ns = normal;
    }

    bool contains(Vec3 p) const { return dot(p - point, normal) < 0; }
    Real size() const { return kInf; }
    bool bounding_sphere(Vec3&, Real&) const { return false; }
};

LENTIS_NAMESPACE_END
