// blob_shape.hpp - the Blob of every module's scene: the double Blob of
// shapes/blob_model.hpp (why double there) behind the interface every shape
// has (shapes/sphere.hpp), fed the module's rays and returning its hits. The
// double Blob is compiled once per instruction set (shapes/blob_model.cpp)
// for both precisions' modules; its march is a per-ray stage either way.
// Rays that miss the bounding sphere are told so here, in the module's
// precision, without crossing; a double module's unit directions cross
// without being normalised again (blob_model.cpp).
//
// Error bound of the hit (float; in double every term below is zero or
// double's own rounding). The march finds the crossing at t* in double; the
// shape table passes distances in Real, so the hit is filled at t = fl(t*),
// |t - t*| <= u t (u = 2^-24), i.e. at a point of the ray up to u t from the
// surface. Hit::err carries that distance (plus the march's own tolerance),
// and offset_ray_origin moves spawned rays by at least 4 err, so a ray that
// leaves the blob starts on the side it leaves on. The rounding of p, n_g
// and n_s to float is within float's ordinary offsets (2^-24 of |p| against
// 2^-18).
#pragma once

#include <cmath>
#include <utility>

#include "blob_model.hpp"
#include "hit.hpp"
#include "scratch.hpp"

LENTIS_NAMESPACE_BEGIN

struct Blob {
    blob_model::ModelPtr model;
    double threshold = 1;
    int material = 0;
    int object_id = 0;
    // The bounding sphere in the module's precision, for a test before the
    // crossing into the double Blob (most rays that ask miss it): its
    // radius^2 grown to cover the test's rounding (below), or -1 if unbounded.
    Vec3 bound_c;
    Real bound_r2 = -1;

    Blob(blob_model::Spec&& spec, int material_, int object_id_)
        : model(blob_model::prepare(std::move(spec))), threshold(spec.threshold), material(material_),
          object_id(object_id_) {  // (prepare takes the spec's arrays; its numbers stay)
        Real r;
        if (bounding_sphere(bound_c, r)) bound_r2 = r * r;
    }

    // Whether the ray may meet the bounding sphere: its squared miss
    // distance |oc - (oc.d) d|^2 computed in Real is within 16 u |oc|^2 of
    // the exact one (a few roundings of terms at most |oc|^2, d unit to
    // rounding), so the test passes every ray the exact one passes once
    // twice that is added to r^2; the segment's ends are not tested (the march does).
    bool may_meet(const Ray& r) const {
        if (bound_r2 < 0) return true;
        const Vec3 oc = r.o - bound_c;
        const Real b = dot(oc, r.d);
        const Real oc2 = dot(oc, oc);
        return length_sq(oc - b * r.d) <= bound_r2 + 32 * kUnitRoundoff * (oc2 + bound_r2);
    }

    // The double sphere, rounded to float and widened by two float ulps of
    // its magnitude, so that the rounded sphere still contains it.
    bool bounding_sphere(Vec3& c, Real& r) const {
        blob_model::D3 c64;
        double r64 = 0;
        if (!blob_model::bounding_sphere(*model, c64, r64)) return false;
        c = real3(c64);
        double mag = std::max({std::fabs(c64[0]), std::fabs(c64[1]), std::fabs(c64[2])}) + r64;
        r = Real(r64 + 4 * double(kUnitRoundoff) * mag);
        return true;
    }

    Real intersect(const Ray& r, Real tmin, Real tmax, ThreadScratch& thread) const {
        if (!may_meet(r)) return kInf;
        double t = blob_model::intersect(*model, d3(r.o), d3(r.d), tmin, tmax, *thread.blob);
        return std::isfinite(t) ? Real(t) : kInf;
    }

    void fill(const Ray& r, Real t, Hit& h) const {
        blob_model::Surface s = blob_model::fill(*model, d3(r.o), d3(r.d), t);
        h.p = real3(s.p);
        h.ng = real3(s.ng);
        h.ns = real3(s.ns);
        h.scale = Real(s.scale);
        h.err = Real(s.err + double(kUnitRoundoff) * std::fabs(double(t)) * double(length(r.d)));
    }

    // the bounding sphere's radius, which orders nested media (integrator.cpp)
    Real size() const {
        blob_model::D3 c;
        double r = 0;
        blob_model::bounding_sphere(*model, c, r);
        return Real(r);
    }

    bool contains(Vec3 p) const { return blob_model::contains(*model, d3(p)); }
    double field(Vec3 p) const { return blob_model::field(*model, d3(p)); }
    blob_model::Far far_query(Vec3 p, double rel, bool gradient) const {
        return blob_model::far_field(*model, d3(p), rel, gradient);
    }

private:
    static blob_model::D3 d3(Vec3 a) { return {double(a.x), double(a.y), double(a.z)}; }
    static Vec3 real3(const blob_model::D3& a) { return {Real(a[0]), Real(a[1]), Real(a[2])}; }
};

LENTIS_NAMESPACE_END
