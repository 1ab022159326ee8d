// scene.hpp - the kernel's scene: primitives, materials, lights, camera,
// environment and the options of the light transport, plus closest-hit and
// shadow queries. Built once from Python, then read-only during a render.
#pragma once

#include <vector>

#include "bvh.hpp"
#include "camera.hpp"
#include "environment.hpp"
#include "material.hpp"
#include "shapes/blob.hpp"
#include "shapes/sphere.hpp"

namespace lentis {

struct PointLight {
    Vec3 position;
    Color power;          // color * intensity
    bool inverse_square = false;
};

enum class ShadowMode : int { Opaque = 0, Transmissive = 1 };

struct Options {
    int max_depth = 1024;    // hard cap on path vertices (see integrator.hpp)
    int rr_depth = 8;        // Russian roulette on throughput from this depth on
    SamplerKind sampler = SamplerKind::Sobol;
    ShadowMode shadows = ShadowMode::Opaque;
};

// Per-thread mutable state of the queries (no allocation per ray).
struct ThreadScratch {
    BlobScratch blob;
};

struct Scene {
    Camera camera;
    std::vector<Material> materials;
    std::vector<Sphere> spheres;
    std::vector<Plane> planes;
    std::vector<Blob> blobs;
    std::vector<PointLight> lights;
    Environment env;
    Options options;
    // bounding-sphere hierarchy over spheres (items 0..S-1) and blobs (S..);
    // planes are unbounded and tested one by one
    SphereTree bvh;
    bool dirty = true;  // objects changed since the hierarchy was built
    static constexpr int kDirect = 4;  // up to this many bounded objects, no tree walk

    // Builds the object hierarchy; done by the bindings before any query.
    void prepare() {
        dirty = false;
        std::vector<Vec3> c;
        std::vector<double> r, w;
        for (const auto& s : spheres) { c.push_back(s.center); r.push_back(s.radius); w.push_back(0); }
        for (const auto& b : blobs) { c.push_back(b.bound_center); r.push_back(std::max(b.bound_radius, 0.0)); w.push_back(0); }
        bvh.build(c, r, w);
    }

    // Closest hit with t in (0, tmax); false when nothing is hit.
    bool intersect(const Ray& r, double tmax, Hit& h, ThreadScratch& s) const {
        double best = tmax;
        int kind = -1, prim = -1;
        const int ns = int(spheres.size());
        auto test = [&](int i) {
            if (i < ns) {
                double t = spheres[i].intersect(r, 0.0, best);
                if (t < best) { best = t; kind = 0; prim = i; }
            } else {
                double t = blobs[i - ns].intersect(r, 0.0, best, s.blob);
                if (t < best) { best = t; kind = 2; prim = i - ns; }
            }
        };
        for_bounded(r, &best, test);
        for (size_t i = 0; i < planes.size(); ++i) {
            double t = planes[i].intersect(r, 0.0, best);
            if (t < best) { best = t; kind = 1; prim = int(i); }
        }
        if (kind < 0) return false;
        h.t = best;
        h.kind = ShapeKind(kind);
        h.prim = prim;
        if (kind == 0) spheres[prim].fill(r, best, h);
        else if (kind == 1) planes[prim].fill(r, best, h);
        else blobs[prim].fill(r, best, h);
        return true;
    }

    // Whether anything lies on the ray within t in (0, tmax): the shadow
    // query of opaque shadows, which needs neither the closest hit nor its
    // surface data, so it stops at the first hit found.
    bool occluded(const Ray& r, double tmax, ThreadScratch& s) const {
        for (const Plane& p : planes)
            if (p.intersect(r, 0.0, tmax) < tmax) return true;
        const int ns = int(spheres.size());
        bool found = false;
        double limit = tmax;  // -inf once something is found: then no object or node passes
        for_bounded(r, &limit, [&](int i) {
            if (!found && (i < ns ? spheres[i].intersect(r, 0.0, tmax)
                                  : blobs[i - ns].intersect(r, 0.0, tmax, s.blob)) < tmax) {
                found = true;
                limit = -kInf;
            }
        });
        return found;
    }

    // Calls f(i) for every bounded object (spheres 0..S-1, then blobs) that
    // the ray may meet in (0, *tmax), reading *tmax afresh as f lowers it. A
    // handful of objects costs less tested in turn than through the tree.
    template <class F>
    void for_bounded(const Ray& r, const double* tmax, F&& f) const {
        const int n = int(spheres.size() + blobs.size());
        if (n <= kDirect) {
            for (int i = 0; i < n && *tmax > 0; ++i) f(i);
        } else {
            bvh.traverse_shrinking(r, 0.0, tmax, f);
        }
    }

    int material_of(const Hit& h) const {
        switch (h.kind) {
            case ShapeKind::Sphere: return spheres[h.prim].material;
            case ShapeKind::Plane: return planes[h.prim].material;
            case ShapeKind::Blob: return blobs[h.prim].material;
        }
        return 0;
    }
    int object_of(const Hit& h) const {
        switch (h.kind) {
            case ShapeKind::Sphere: return spheres[h.prim].object_id;
            case ShapeKind::Plane: return planes[h.prim].object_id;
            case ShapeKind::Blob: return blobs[h.prim].object_id;
        }
        return -1;
    }
};

}  // namespace lentis
