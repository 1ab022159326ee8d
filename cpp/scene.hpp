// scene.hpp - the kernel's scene: primitives, materials, lights, camera,
// environment and the options of the light transport, plus closest-hit and
// shadow queries. Built once from Python, then read-only during a render.
#pragma once

#include <vector>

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
    int max_depth = 32;      // hard cap on path vertices (see integrator.cpp)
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

    // Closest hit with t in (tmin, tmax); false when nothing is hit.
    bool intersect(const Ray& r, double tmax, Hit& h, ThreadScratch& s) const {
        double best = tmax;
        int kind = -1, prim = -1;
        for (size_t i = 0; i < spheres.size(); ++i) {
            double t = spheres[i].intersect(r, 0.0, best);
            if (t < best) { best = t; kind = 0; prim = int(i); }
        }
        for (size_t i = 0; i < planes.size(); ++i) {
            double t = planes[i].intersect(r, 0.0, best);
            if (t < best) { best = t; kind = 1; prim = int(i); }
        }
        for (size_t i = 0; i < blobs.size(); ++i) {
            double t = blobs[i].intersect(r, 0.0, best, s.blob);
            if (t < best) { best = t; kind = 2; prim = int(i); }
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
