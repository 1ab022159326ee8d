#include "integrator.hpp"

#include <algorithm>
#include <optional>

namespace lentis {

namespace {

struct Closed {
    double size;
    Medium m;
};

// Transmittance of a shadow ray to a light at distance `dist`: 0 or 1 with
// opaque shadows; with transmissive shadows each dielectric entered
// multiplies by its transmission, and Beer-Lambert attenuates every segment
// by the medium it crosses (tracked on a copy of the shading point's medium
// stack, up to the light), with no refraction of the shadow ray (no caustics).
Color shadow_transmittance(const Scene& scene, Vec3 o, Vec3 dir, double dist, const MediumStack& start,
                           ThreadScratch& s) {
    Ray r{o, dir};
    if (scene.options.shadows != ShadowMode::Transmissive)
        return scene.occluded(r, dist, s) ? Color{0, 0, 0} : Color{1, 1, 1};
    MediumStack media = start;
    Color tr{1, 1, 1};
    double remaining = dist;
    for (int guard = 0; guard < 256; ++guard) {
        Hit h;
        bool hit = scene.intersect(r, remaining, h, s);
        double seg = hit ? h.t : remaining;
        if (media.absorbing()) tr *= vexp(-seg * media.sigma());
        if (!hit) return tr;
        const Material& m = scene.materials[scene.material_of(h)];
        if (!m.dielectric() || m.transmission <= 0) return {0, 0, 0};
        const int obj = scene.object_of(h);
        if (dot(dir, h.ng) < 0) {
            tr *= m.transmission;
            media.push({obj, m.ior, m.absorption});
        } else {
            media.remove(obj);
        }
        if (max_comp(tr) <= 0) return tr;
        Vec3 no = offset_ray_origin(h.p, h.ng, dir, h.scale, h.err);
        remaining -= length(no - r.o);
        if (!(remaining > 0)) return tr;
        r.o = no;
    }
    return tr;
}

}  // namespace

MediumStack media_at(const Scene& scene, Vec3 p) {
    std::vector<Closed> inside;
    auto consider = [&](const auto& shape) {
        const Material& m = scene.materials[shape.material];
        if (m.dielectric() && shape.contains(p))
            inside.push_back({shape.size(), {shape.object_id, m.ior, m.absorption}});
    };
    for (const auto& s : scene.spheres) consider(s);
    for (const auto& s : scene.planes) consider(s);
    for (const auto& s : scene.blobs) consider(s);
    std::stable_sort(inside.begin(), inside.end(),
                     [](const Closed& a, const Closed& b) { return a.size > b.size; });
    MediumStack st;
    for (const auto& c : inside) st.push(c.m);
    return st;
}

Color local_shading(const Scene& scene, const Material& mat, Vec3 p, Vec3 ng_f, Vec3 ns_f,
                    Vec3 d, double scale, double err, const MediumStack& media, ThreadScratch& scratch) {
    Color out{0, 0, 0};
    if (scene.lights.empty()) return out;
    Color albedo = mat.albedo(p);
    bool has_spec = max_comp(mat.specular) > 0;
    Vec3 o = offset_ray_origin(p, ng_f, ng_f, scale, err);
    for (const PointLight& L : scene.lights) {
        Vec3 lv = L.position - p;
        double dist2 = length_sq(lv);
        if (!(dist2 > 0)) continue;
        double dist = std::sqrt(dist2);
        Vec3 l = lv / dist;
        double cos_s = dot(ns_f, l);
        if (cos_s <= 0 || dot(ng_f, l) <= 0) continue;
        Vec3 to_light = L.position - o;
        double sdist = length(to_light);
        Color tr = shadow_transmittance(scene, o, to_light / sdist, sdist, media, scratch);
        if (max_comp(tr) <= 0) continue;
        double g = L.inverse_square ? 1.0 / dist2 : 1.0;
        Color c = (cos_s * g) * (albedo * L.power);
        if (has_spec) {
            Vec3 h = normalize(l - d);
            double nh = std::max(0.0, dot(ns_f, h));
            c += (std::pow(nh, mat.shininess) * g) * (mat.specular * L.power);
        }
        out += tr * c;
    }
    return out;
}

Color trace(const Scene& scene, Ray r, Sampler& sampler, ThreadScratch& scratch,
            const MediumStack& start, std::vector<PathVertex>* record) {
    const Options& opt = scene.options;
    Color L{0, 0, 0}, beta{1, 1, 1};
    MediumStack media = start;
    for (int depth = 0; depth < opt.max_depth; ++depth) {
        // two sample dimensions per vertex, consumed whatever the branch
        double u_branch = sampler.get(), u_rr = sampler.get();
        Hit h;
        bool hit = scene.intersect(r, kInf, h, scratch);
        if (media.absorbing()) beta *= hit ? vexp(-h.t * media.sigma()) : Color{0, 0, 0};
        if (!hit) {
            L += beta * scene.env.eval(r.d);
            if (record) record->push_back({r.o, r.d, kInf, {}, {}, -1, 0, media.ior(), media.ior(), 0, beta});
            break;
        }
        const int mat_id = scene.material_of(h);
        const Material& mat = scene.materials[mat_id];
        const int obj = scene.object_of(h);
        const double cos_g = dot(r.d, h.ng);
        if (cos_g == 0) {
            // exactly tangent: the ray touches the surface without crossing
            // it; continue past the touching point unchanged
            if (record) record->push_back({r.o, r.d, h.t, h.p, h.ng, obj, 6, media.ior(),
                                           mat.dielectric() ? mat.ior : media.ior(), 0, beta});
            r.o = h.p + (kOffsetRel * std::max(h.scale, max_abs(h.p))) * r.d;
            continue;
        }
        const bool entering = cos_g < 0;
        const Vec3 ng_f = entering ? h.ng : -h.ng;
        Vec3 ns_f = ng_f;
        if (mat.bump > 0) ns_f = bump_normal(ng_f, h.p, mat.bump, mat.bump_scale);
        // the vertex is only built when a path is recorded (it is 200 bytes)
        std::optional<PathVertex> v;
        if (record) {
            v.emplace();
            v->origin = r.o; v->direction = r.d; v->t = h.t; v->p = h.p; v->n = ns_f; v->object = obj;
        }
        int event = 0;

        if (mat.dielectric()) {
            // n1: the medium the ray is in; n2: the one it is in after crossing
            // (for overlapping volumes, leaving an object that is not the
            // innermost medium changes nothing)
            const bool listed = media.find(obj) >= 0;
            double n1 = (entering || listed) ? media.ior() : mat.ior;
            double n2 = entering ? mat.ior : (listed ? media.ior_without(obj) : media.ior());
            double cos_i = std::min(1.0, std::max(0.0, -dot(r.d, ns_f)));
            double cos_t;
            double F = fresnel_dielectric(cos_i, n1, n2, &cos_t);
            double wr = mat.reflection * F, wt = mat.transmission * (1 - F);
            if (record) { v->n1 = n1; v->n2 = n2; v->fresnel = F; }
            if (u_branch < wr) {
                Vec3 dir = reflect(r.d, ns_f);
                if (dot(dir, ng_f) <= 0) dir = reflect(r.d, ng_f);
                r = {offset_ray_origin(h.p, h.ng, dir, h.scale, h.err), dir};
                event = 1;
            } else if (u_branch < wr + wt) {
                Vec3 dir = refract(r.d, ns_f, n1 / n2, cos_t);
                if (dot(dir, ng_f) >= 0) {
                    double ct;
                    fresnel_dielectric(std::max(0.0, -dot(r.d, ng_f)), n1, n2, &ct);
                    dir = refract(r.d, ng_f, n1 / n2, ct);
                }
                r = {offset_ray_origin(h.p, h.ng, dir, h.scale, h.err), dir};
                if (entering) media.push({obj, mat.ior, mat.absorption});
                else media.remove(obj);
                event = 2;
            } else {
                L += beta * local_shading(scene, mat, h.p, ng_f, ns_f, r.d, h.scale, h.err, media, scratch);
                if (record) { v->event = 3; v->throughput = beta; record->push_back(*v); }
                break;
            }
        } else {
            L += beta * local_shading(scene, mat, h.p, ng_f, ns_f, r.d, h.scale, h.err, media, scratch);
            if (!(mat.reflection > 0)) {
                if (record) { v->event = 3; v->throughput = beta; record->push_back(*v); }
                break;
            }
            beta *= mat.reflection;
            Vec3 dir = reflect(r.d, ns_f);
            if (dot(dir, ng_f) <= 0) dir = reflect(r.d, ng_f);
            r = {offset_ray_origin(h.p, h.ng, dir, h.scale, h.err), dir};
            event = 4;
        }
        if (depth + 1 >= opt.rr_depth) {
            double q = std::min(1.0, max_comp(beta));
            if (q < 1) {
                if (u_rr >= q) { if (record) { v->event = 5; v->throughput = {0, 0, 0}; record->push_back(*v); } break; }
                beta *= 1.0 / q;
            }
        }
        if (record) { v->event = event; v->throughput = beta; record->push_back(*v); }
        if (!(max_comp(beta) > 0)) break;
    }
    return L;
}

}  // namespace lentis
