#include "integrator.hpp"

#include <algorithm>

LENTIS_NAMESPACE_BEGIN

namespace {

struct Closed {
    Real size;
    Medium m;
};

}  // namespace

// Transmittance of a shadow ray to a light at distance `dist`: 0 or 1 with
// opaque shadows; with transmissive shadows each dielectric entered
// multiplies by its transmission, and Beer-Lambert attenuates every segment
// by the medium it crosses (tracked on a copy of the shading point's medium
// stack, up to the light), with no refraction of the shadow ray (no caustics).
Color shadow_transmittance(const Scene& scene, Vec3 o, Vec3 dir, Real dist, const MediumStack& start,
                           ThreadScratch& s) {
    Ray r{o, dir};
    if (scene.options.shadows != ShadowMode::Transmissive)
        return scene.occluded(r, dist, s) ? Color{0, 0, 0} : Color{1, 1, 1};
    MediumStack media = start;
    Color tr{1, 1, 1};
    Real remaining = dist;
    for (int guard = 0; guard < 256; ++guard) {
        Hit h;
        bool hit = scene.intersect(r, remaining, h, s);
        Real seg = hit ? h.t : remaining;
        if (media.absorbing()) tr *= vexp(-seg * media.sigma());
        if (!hit) return tr;
        const Material& m = scene.materials[scene.material_of(h)];
        if (!m.dielectric() || m.transmission <= 0) return {0, 0, 0};
        const int obj = scene.object_of(h);
        const bool entering = dot(dir, h.ng) < 0;
        if (entering) tr *= m.transmission;
        cross(media, entering, obj, m);
        if (max_comp(tr) <= 0) return tr;
        Vec3 no = offset_ray_origin(h.p, h.ng, dir, h.scale, h.err);
        remaining -= length(no - r.o);
        if (!(remaining > 0)) return tr;
        r.o = no;
    }
    return tr;
}

MediumStack media_at(const Scene& scene, Vec3 p) {
    std::vector<Closed> inside;
    auto consider = [&](const auto& shape) {
        const Material& m = scene.materials[shape.material];
        if (m.dielectric() && shape.contains(p))
            inside.push_back({shape.size(), {shape.object_id, m.ior, m.absorption}});
    };
    scene.shapes.each([&](ShapeKind, const auto& list) {
        for (const auto& shape : list) consider(shape);
    });
    std::stable_sort(inside.begin(), inside.end(),
                     [](const Closed& a, const Closed& b) { return a.size > b.size; });
    MediumStack st;
    for (const auto& c : inside) st.push(c.m);
    return st;
}

Color local_shading(const Scene& scene, const Material& mat, Vec3 p, Vec3 ng_f, Vec3 ns_f,
                    Vec3 d, Real scale, Real err, const MediumStack& media, ThreadScratch& scratch) {
    if (scene.lights.empty()) return {0, 0, 0};
    const Vec3 o = offset_ray_origin(p, ng_f, ng_f, scale, err);
    return shade_locally<Real>(
        scene, p, ng_f, ns_f, d, o, mat.albedo(p), mat.specular, max_comp(mat.specular) > 0, true,
        [&](Vec3 dir, Real dist, bool) { return shadow_transmittance(scene, o, dir, dist, media, scratch); },
        [&](Real nh, bool) { return std::pow(nh, mat.shininess); });
}

namespace {

// What the roulette chose at a surface, with the relative index of the
// interface (dielectrics) for the path record.
struct Scatter {
    PathEvent event;
    Ray next;
    Real n1 = 1, n2 = 1, fresnel = 0;
};

// The page-4 roulette at hit h (material.hpp): follow the mirror with
// probability P_r, refract with P_t, shade locally with the rest.
Scatter scatter(const Material& mat, const Hit& h, const Ray& r, const SurfaceSide& side, int obj, Real u,
                MediumStack& media) {
    Scatter out{PathEvent::Shade, r};
    if (mat.dielectric()) interface_iors(media, mat, obj, side.entering, out.n1, out.n2);
    else out.n1 = out.n2 = media.ior();
    const SpecularChoice<Real, Vec3> c = choose_specular(r.d, side.ng_f, side.ns_f, out.n1, out.n2, mat.dielectric(),
                                                         mat.reflection, mat.transmission, u, true);
    out.fresnel = c.F;
    if (!c.reflect && !c.transmit) return out;
    out.next = {offset_ray_origin(h.p, h.ng, c.dir, h.scale, h.err), c.dir};
    if (c.reflect) {
        out.event = mat.dielectric() ? PathEvent::Reflect : PathEvent::Mirror;
    } else {
        cross(media, side.entering, obj, mat);
        out.event = PathEvent::Transmit;
    }
    return out;
}

}  // namespace

bool advance(const Scene& scene, PathState& st, bool hit, const Hit& h, const VertexSamples& u,
             ThreadScratch& scratch, std::vector<PathVertex>* record) {
    const Options& opt = scene.options;
    Ray& r = st.r;
    Color& beta = st.beta;
    MediumStack& media = st.media;
    // the path record, built only when asked for (a vertex is 200 bytes)
    auto log = [&](auto&& make) { if (record) record->push_back(make()); };
    if (!hit) {
        escape(st, scene.env.eval(r.d));
        log([&] { return PathVertex{r.o, r.d, kInf, {}, {}, -1, PathEvent::Escape, media.ior(), media.ior(), 0, beta}; });
        return false;
    }
    absorb(beta, media, h.t);
    const Material& mat = scene.materials[scene.material_of(h)];
    const int obj = scene.object_of(h);
    const Real cos_g = dot(r.d, h.ng);
    if (touches(mat, media, obj, cos_g)) {
        // (nearly) tangent: the ray touches the surface without crossing
        // it; continue past the touching point unchanged
        log([&] { return PathVertex{r.o, r.d, h.t, h.p, h.ng, obj, PathEvent::Touch, media.ior(),
                                    mat.dielectric() ? mat.ior : media.ior(), 0, beta}; });
        r.o = past_touch(h.p, r.d, h.scale);
        return true;
    }
    const SurfaceSide side = surface_side(h, r.d, mat);
    const Vec3& ng_f = side.ng_f;
    const Vec3& ns_f = side.ns_f;
    const Ray incoming = r;
    Scatter sc = scatter(mat, h, r, side, obj, u.branch, media);
    auto vertex = [&](PathEvent e, Color tp) {
        return [&, e, tp] { return PathVertex{incoming.o, incoming.d, h.t, h.p, ns_f, obj, e, sc.n1, sc.n2,
                                              sc.fresnel, tp}; };
    };
    if (sc.event == PathEvent::Shade) {
        st.L += beta * local_shading(scene, mat, h.p, ng_f, ns_f, r.d, h.scale, h.err, media, scratch);
        log(vertex(PathEvent::Shade, beta));
        return false;
    }
    r = sc.next;
    if (u.depth + 1 >= opt.rr_depth && russian_roulette(beta, u.rr)) {
        log(vertex(PathEvent::Terminate, {0, 0, 0}));
        return false;
    }
    log(vertex(sc.event, beta));
    return max_comp(beta) > 0;
}

Color trace(const Scene& scene, Ray r, Sampler& sampler, ThreadScratch& scratch,
            const MediumStack& start, std::vector<PathVertex>* record) {
    PathState st{r, start};
    for (int depth = 0; depth < scene.options.max_depth; ++depth) {
        // two sample dimensions per vertex, consumed whatever the branch
        VertexSamples u{depth, sampler.get(), sampler.get()};
        Hit h;
        bool hit = scene.intersect(st.r, kInf, h, scratch);
        if (!advance(scene, st, hit, h, u, scratch, record)) break;
    }
    return st.L;
}

LENTIS_NAMESPACE_END
