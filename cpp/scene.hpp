// scene.hpp - the kernel's scene: primitives, materials, lights, camera,
// environment and the options of the light transport, plus closest-hit and
// shadow queries. Built once from Python, then read-only during a render.
#pragma once

#include <vector>

#include "bvh.hpp"
#include "camera.hpp"
#include "environment.hpp"
#include "material.hpp"
#include "shapes/blob_shape.hpp"  // the double Blob, fed the module's rays
#include "shapes/sphere.hpp"

LENTIS_NAMESPACE_BEGIN

struct PointLight {
    Vec3 position;
    Color power;          // color * intensity
    bool inverse_square = false;
};

enum class ShadowMode : int { Opaque = 0, Transmissive = 1 };

// Set by set_options from lentis.Scene, whose defaults are the only ones;
// until then nothing is traced.
struct Options {
    int max_depth = 0;       // hard cap on path vertices (see integrator.hpp)
    int rr_depth = 1;        // Russian roulette on throughput from this depth on
    SamplerKind sampler = SamplerKind::Sobol;
    ShadowMode shadows = ShadowMode::Opaque;
    // trace camera paths in packets where the build has them (packet.hpp);
    // the same image either way, so this is only for tests and measurements
    bool packets = true;
};

// The table of shape kinds: one list per kind, and the two places that
// name every kind (each, visit). A new shape adds its file (the interface
// in shapes/sphere.hpp), a line in each and in visit, and its Python dataclass.
struct Shapes {
    std::vector<Sphere> spheres;
    std::vector<Plane> planes;
    std::vector<Blob> blobs;

    // f(kind, list) for every kind, in ShapeKind order
    template <class F>
    void each(F&& f) const {
        f(ShapeKind::Sphere, spheres);
        f(ShapeKind::Plane, planes);
        f(ShapeKind::Blob, blobs);
    }
    // f(shape) for one primitive
    template <class F>
    decltype(auto) visit(PrimRef p, F&& f) const {
        switch (p.kind) {
            case ShapeKind::Sphere: return f(spheres[p.index]);
            case ShapeKind::Plane: return f(planes[p.index]);
            case ShapeKind::Blob: break;
        }
        return f(blobs[p.index]);
    }
};

struct Scene {
    Camera camera;
    std::vector<Material> materials;
    Shapes shapes;
    std::vector<PointLight> lights;
    Environment env;
    Options options;
    // the primitives with a bounding sphere, in the order of the object
    // tree's items, and the unbounded ones (planes), tested one by one
    std::vector<PrimRef> bounded, unbounded;
    SphereTree bvh;
    bool dirty = true;  // objects changed since the hierarchy was built
    // Up to this many bounded objects, no tree walk: tested in list order
    // (the packet tracer's vector test too, so ties resolve alike). 8 rather
    // than 4: dof (7 spheres) 1.05x faster one path at a time, 1.13x in
    // packets; glass (5) 1.01x and 1.07x.
    static constexpr int kDirect = 8;

    // Builds the object hierarchy; done by the bindings before any query.
    void prepare() {
        dirty = false;
        bounded.clear();
        unbounded.clear();
        std::vector<Vec3> c;
        std::vector<Real> r;
        shapes.each([&](ShapeKind kind, const auto& list) {
            for (int i = 0; i < int(list.size()); ++i) {
                Vec3 bc;
                Real br;
                if (list[i].bounding_sphere(bc, br)) {
                    bounded.push_back({kind, i});
                    c.push_back(bc);
                    r.push_back(br);
                } else {
                    unbounded.push_back({kind, i});
                }
            }
        });
        bvh.build(c, r, std::vector<Real>(c.size(), 0.0));
    }

    Real distance(PrimRef p, const Ray& r, Real tmax, ThreadScratch& s) const {
        return shapes.visit(p, [&](const auto& shape) { return shape.intersect(r, 0.0, tmax, s); });
    }

    // Closest hit with t in (0, tmax); false when nothing is hit.
    bool intersect(const Ray& r, Real tmax, Hit& h, ThreadScratch& s) const {
        Real best = tmax;
        PrimRef found{ShapeKind::Sphere, -1};
        auto test = [&](PrimRef p) {
            Real t = distance(p, r, best, s);
            if (t < best) { best = t; found = p; }
        };
        for_bounded(r, &best, [&](int i) { test(bounded[i]); });
        for (PrimRef p : unbounded) test(p);
        if (found.index < 0) return false;
        fill_hit(r, best, found, h);
        return true;
    }

    // The hit of r at t on primitive p, with its surface data: every field
    // set (the shapes leave err at 0 unless they are iterative), so a Hit can
    // be reused between queries.
    void fill_hit(const Ray& r, Real t, PrimRef p, Hit& h) const {
        h.t = t;
        h.kind = p.kind;
        h.prim = p.index;
        h.err = 0;
        shapes.visit(p, [&](const auto& shape) { shape.fill(r, t, h); });
    }

    // Whether anything lies on the ray within t in (0, tmax): the shadow
    // query of opaque shadows, which needs neither the closest hit nor its
    // surface data, so it stops at the first hit found.
    bool occluded(const Ray& r, Real tmax, ThreadScratch& s) const {
        for (PrimRef p : unbounded)
            if (distance(p, r, tmax, s) < tmax) return true;
        bool found = false;
        Real limit = tmax;  // -inf once something is found: then no object or node passes
        for_bounded(r, &limit, [&](int i) {
            if (!found && distance(bounded[i], r, tmax, s) < tmax) {
                found = true;
                limit = -kInf;
            }
        });
        return found;
    }

    // Calls f(i) for every bounded primitive that the ray may meet in
    // (0, *tmax), reading *tmax afresh as f lowers it. A handful of objects
    // costs less tested in turn than through the tree.
    template <class F>
    void for_bounded(const Ray& r, const Real* tmax, F&& f) const {
        const int n = int(bounded.size());
        if (n <= kDirect) {
            for (int i = 0; i < n && *tmax > 0; ++i) f(i);
        } else {
            bvh.traverse_shrinking(r, 0.0, tmax, f);
        }
    }

    int material_of(PrimRef p) const { return shapes.visit(p, [](const auto& shape) { return shape.material; }); }
    int object_of(PrimRef p) const { return shapes.visit(p, [](const auto& shape) { return shape.object_id; }); }
    int material_of(const Hit& h) const { return material_of({h.kind, h.prim}); }
    int object_of(const Hit& h) const { return object_of({h.kind, h.prim}); }
};

LENTIS_NAMESPACE_END
