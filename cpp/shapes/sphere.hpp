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

struct Sphere {
    Vec3 center;
    Real radius = 1;
    int material = 0;
    int object_id = 0;
    Real inv_radius = 1;  // 1 / radius, set with it

    // Smallest root t in (tmin, tmax) of |o + t d - c| = r, or kInf.
    // Uses the discriminant in the form r^2 - |oc - (oc.d) d|^2 (Haines et
    // al., "Precision Improvements for Ray/Sphere Intersection", Ray Tracing
    // Gems 2019), which stays accurate for far or tiny spheres, and the
    // cancellation-free pair of roots q and c/q.
    Real intersect(const Ray& r, Real tmin, Real tmax) const {
        Vec3 oc = r.o - center;
        Real b = dot(oc, r.d);
        Vec3 perp = oc - b * r.d;
        Real disc = radius * radius - length_sq(perp);
        if (disc < 0) return kInf;
        Real c = length_sq(oc) - radius * radius;
        Real q = -b - std::copysign(std::sqrt(disc), b);
        Real t0 = q, t1 = (q != 0) ? c / q : Real(0.0);
        if (t0 > t1) std::swap(t0, t1);
        if (t0 > tmin && t0 < tmax) return t0;
        if (t1 > tmin && t1 < tmax) return t1;
        return kInf;
    }

    Real intersect(const Ray& r, Real tmin, Real tmax, ThreadScratch&) const {
        return intersect(r, tmin, tmax);
    }

    // Completes a hit at distance t: the point is re-projected onto the
    // sphere, which removes the error that t * d accumulated.
    void fill(const Ray& r, Real t, Hit& h) const {
        Vec3 p = r.at(t);
        // (p - c) / radius is unit up to the error of t * d: renormalised
        // without a square root or division (exactly when it is farther off)
        Vec3 n = std::isfinite(inv_radius) ? renormalize((p - center) * inv_radius) : normalize(p - center);
        if (length_sq(n) == 0) n = -r.d;
        h.p = center + radius * n;
        h.ng = h.ns = n;
        h.scale = max_abs(center) + radius;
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
        Real denom = dot(r.d, normal);
        if (denom == 0) return kInf;
        Real t = dot(point - r.o, normal) / denom;
        return (t > tmin && t < tmax) ? t : kInf;
    }
    Real intersect(const Ray& r, Real tmin, Real tmax, ThreadScratch&) const {
        return intersect(r, tmin, tmax);
    }

    void fill(const Ray& r, Real t, Hit& h) const {
        Vec3 p = r.at(t);
        // project onto the plane to remove the error of t * d
        h.p = p - dot(p - point, normal) * normal;
        h.ng = h.ns = normal;
        h.scale = std::max(max_abs(point), max_abs(r.o));
    }

    bool contains(Vec3 p) const { return dot(p - point, normal) < 0; }
    Real size() const { return kInf; }
    bool bounding_sphere(Vec3&, Real&) const { return false; }
};

LENTIS_NAMESPACE_END
