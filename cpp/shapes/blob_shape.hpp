// blob_shape.hpp - the Blob of every module's scene: the double Blob of
// shapes/blob_model.hpp (why double there) behind the interface every shape
// has (shapes/sphere.hpp), fed the module's rays and returning its hits. The
// double Blob is compiled once per instruction set (shapes/blob_model.cpp)
// for both precisions' modules; its march is a per-ray stage either way.
// Rays that miss the bounding sphere are told so here, in the module's
// precision, without crossing; a double module's unit directions cross
// without being normalised again (blob_model.cpp).
//
// In a float module, rays past a small zone blob (at most kFewSources
// sources, kFewZones zones) are told so here too, before the crossing, by the zone march's
// bound (blob_zones.hpp): each positive source's largest approximate share
// over the ray's range, g_N at the range's point nearest the source, summed;
// below 1 no point of the range is inside. (The crossing's widening and
// normalising cost a float module more than this test, and most rays that
// reach codermind4's glass blob end here; a double module crosses at once,
// where the march's own bound is this one.) In the module's precision the
// squared miss distance perp2 is computed within 16 u |oc|^2 of the exact
// one (as in may_meet: roundings of terms at most |oc|^2, d unit to 3 u),
// so it is lowered by 32 u |oc|^2, the distance along the ray to the range
// by its roundings, and y = inv_k (along^2 + perp2) by 4 u more: g_N
// decreases, so the share taken is at least the exact one. g_N is convex,
// so it is the largest of its pieces' lines and 0, found without the zone
// (blobs of at most kFewZones zones); each line rounds by a few u of the
// share, the sum of at most kFewSources shares by ~kFewSources u: the ray is
// dropped only when the sum is below 1 - 1e-4, far beyond both (float's u
// is 6e-8). Dropped rays are rays the double march's own bound (margin
// 1e-9) also drops.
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

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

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
    // a small zone blob's positive sources and its zone table's lines, for
    // the bound of the header
    static constexpr size_t kFewSources = 8, kFewZones = 16;
    static constexpr Real kFewMargin = 1e-4;
    struct FewSource {
        Vec3 c;
        Real inv_k;  // y = inv_k |p - c|^2
    };
    std::vector<FewSource> few;
    std::vector<Real> slope, icept;

    Blob(blob_model::Spec&& spec, int material_, int object_id_) : threshold(spec.threshold), material(material_),
                                                                   object_id(object_id_) {
        if (!kDouble && spec.method == BlobMethod::Zones && spec.centers.size() <= kFewSources &&
            spec.zones <= int(kFewZones))
            keep_few(spec);
        model = blob_model::prepare(std::move(spec));  // (takes the spec's arrays)
        Real r;
        if (bounding_sphere(bound_c, r)) bound_r2 = r * r;
    }

    void keep_few(const blob_model::Spec& spec) {
        for (size_t i = 0; i < spec.centers.size(); ++i) {
            if (!(spec.strengths[i] > 0)) continue;
            const Real k = Real(spec.threshold / (spec.strengths[i] * spec.radius * spec.radius));
            if (!std::isfinite(k)) {  // a source sphere too small for float's range: the double march's alone
                few.clear();
                return;
            }
            few.push_back({real3(spec.centers[i]), k});
        }
        const blob_model::ZoneTable z = blob_model::zone_table(spec.zones);
        for (size_t j = 0; j < z.slope.size(); ++j) {
            slope.push_back(Real(z.slope[j]));
            icept.push_back(Real(z.icept[j]));
        }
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

    // Whether rays o + t d, t in (tmin, tmax), may meet the blob by the
    // header's bound (true for blobs that keep no sources here): for one ray
    // (T = Real, V = Vec3) or a packet's lanes (vreal, VecN), the same
    // operations in every lane.
    template <class T, class V>
    mask_t<T> may_enter(const V& o, const V& d, T tmin, T tmax) const {
        if (few.empty()) return mnot(bc<T>(0) < bc<T>(0));
        return mnot(few_bound(o, d, tmin, tmax) < bc<T>(1 - kFewMargin));
    }

    // the bound itself, rounded up (out of line: every blob of a double
    // module, and blobs that keep no sources here, pay one comparison)
    template <class T, class V>
    LENTIS_NOINLINE T few_bound(const V& o, const V& d, T tmin, T tmax) const {
        const Real u = kUnitRoundoff;
        T upper = bc<T>(0);
        for (const FewSource& f : few) {
            const V oc = o - splat3<V>(f.c);
            const T bb = dot(oc, d), oc2 = dot(oc, oc);
            const V pv = oc - bb * d;
            const T perp2 = dot(pv, pv) - (32 * u) * oc2;
            // the distance along the ray from the closest approach -bb to
            // [tmin, tmax], lowered by the roundings of bb (3 u |oc|, |oc|
            // <= its 1-norm) and of the clamp and difference (2 u of the
            // larger of |bb|, |t|)
            const T ts = vmin(vmax(-bb, tmin), tmax);
            const T oc1 = vfabs(oc.x) + vfabs(oc.y) + vfabs(oc.z);
            const T off = vfabs(ts + bb) - u * (3 * oc1 + 2 * vmax(vfabs(bb), vfabs(ts)));
            const T along2 = vsel(off > bc<T>(0), off * off, bc<T>(0));
            // (a NaN y is made 0: the largest share)
            const T y = vmax(bc<T>(0), (along2 + perp2) * (f.inv_k * (1 - 4 * u)));
            // g_N is convex (the interpolation of the convex 1/y, 0 past N
            // with a kink down to it): the largest of its pieces' lines and 0
            T g = bc<T>(0);
            for (size_t j = 0; j < slope.size(); ++j) g = vmax(g, slope[j] * y + icept[j]);
            upper += g;
        }
        return upper;
    }

    // The first crossing in (tmin, tmax) of a ray that may_enter() passed.
    Real intersect_entered(const Ray& r, Real tmin, Real tmax, ThreadScratch& thread) const {
        return may_meet(r) ? cross(r, tmin, tmax, thread) : kInf;
    }

    // (the bounding sphere first: it costs less than the bound)
    Real intersect(const Ray& r, Real tmin, Real tmax, ThreadScratch& thread) const {
        return may_meet(r) && may_enter(r.o, r.d, tmin, tmax) ? cross(r, tmin, tmax, thread) : kInf;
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
    // the march in double (the crossing of the header)
    Real cross(const Ray& r, Real tmin, Real tmax, ThreadScratch& thread) const {
        double t = blob_model::intersect(*model, d3(r.o), d3(r.d), tmin, tmax, *thread.blob);
        return std::isfinite(t) ? Real(t) : kInf;
    }
    static blob_model::D3 d3(Vec3 a) { return {double(a.x), double(a.y), double(a.z)}; }
    static Vec3 real3(const blob_model::D3& a) { return {Real(a[0]), Real(a[1]), Real(a[2])}; }
};

LENTIS_NAMESPACE_END
