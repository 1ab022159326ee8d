// integrator.hpp - the light transport of one path, and the events of a
// vertex written once over the lane type for the packet tracer too.
//
// Whitted-style transport made stochastic, as in the Codermind tutorial:
// at each vertex one roulette (material.hpp) follows the mirror, refracts
// (dielectrics), or ends the path with local shading (Lambert + Blinn-Phong
// under the point lights, with hard shadows). A ray that escapes adds the environment times the path
// throughput. There is no diffuse interreflection.
//
// Termination: Russian roulette on the throughput from depth
// Options::rr_depth on (unbiased), and a hard cap of Options::max_depth path
// vertices (default 1024) as a guard: a path that reaches the cap adds nothing
// more. Lossless dielectrics keep a throughput of 1, so only the cap ends
// their paths; its bias is measured in benchmarks/depth_bias.py (2e-4 of the
// radiance of the tutorial's glass blob at 1024, 1.1e-3 at 256, where shading
// with the true field's normals traps more paths by total internal
// reflection than the zone normals did).
//
// Media: a small stack records the dielectric objects the ray is inside, so
// nested and touching volumes refract with the relative index n1/n2, and
// Beer-Lambert absorption of the innermost medium attenuates each segment.
#pragma once

#include <algorithm>
#include <type_traits>
#include <vector>

#include "scene.hpp"

LENTIS_NAMESPACE_BEGIN

struct Medium {
    int object = -1;
    Real ior = 1.0;
    Color sigma{0, 0, 0};
};

// The media a path is inside, innermost last. Copied once per path, so it
// keeps its entries in trivially constructible storage and copies only the
// live ones (a full copy of 16 entries was a tenth of a sample's time).
class MediumStack {
public:
    static constexpr int kMax = 16;

    MediumStack() {}
    MediumStack(const MediumStack& o) : n_(o.n_) { std::copy(o.s_, o.s_ + n_, s_); }
    MediumStack& operator=(const MediumStack& o) {
        n_ = o.n_;
        std::copy(o.s_, o.s_ + n_, s_);
        return *this;
    }

    Real ior() const { return n_ > 0 ? s_[n_ - 1].ior : Real(1.0); }
    // Beer-Lambert coefficient of the innermost medium, and whether it is non-zero
    bool absorbing() const { return n_ > 0 && s_[n_ - 1].absorbing; }
    Color sigma() const { const Slot& t = s_[n_ - 1]; return {t.sigma[0], t.sigma[1], t.sigma[2]}; }
    int find(int object) const {
        for (int i = n_ - 1; i >= 0; --i) if (s_[i].object == object) return i;
        return -1;
    }
    // index of refraction the ray is in once it has left `object`: the
    // innermost remaining medium (the object removed from the stack)
    Real ior_without(int object) const {
        int i = find(object);
        if (i < 0) return ior();
        if (i < n_ - 1) return s_[n_ - 1].ior;   // not the innermost: no change
        return i > 0 ? s_[i - 1].ior : Real(1.0);
    }
    // Past kMax nested media the outermost is forgotten.
    void push(const Medium& x) {
        Slot t{x.object, x.ior, {x.sigma.x, x.sigma.y, x.sigma.z}, max_comp(x.sigma) > 0};
        if (n_ < kMax) s_[n_++] = t;
        else { std::copy(s_ + 1, s_ + kMax, s_); s_[kMax - 1] = t; }
    }
    void remove(int object) {
        int i = find(object);
        if (i < 0) return;
        std::copy(s_ + i + 1, s_ + n_, s_ + i);
        --n_;
    }

private:
    struct Slot {  // trivial: an array of them is not zero-filled
        int object;
        Real ior;
        Real sigma[3];
        bool absorbing;
    };
    Slot s_[kMax];
    int n_ = 0;
};

// What happened at a path vertex (names as lt.trace_path reports them).
enum class PathEvent : int { Escape, Reflect, Transmit, Shade, Mirror, Terminate, Touch };
inline const char* event_name(PathEvent e) {
    static const char* names[] = {"escape", "reflect", "transmit", "shade", "mirror", "terminate", "touch"};
    return names[int(e)];
}

// One vertex of a traced path, for lt.trace_path (debugging and optics tests).
struct PathVertex {
    Vec3 origin, direction;  // the ray that reached this vertex
    Real t = kInf;         // distance to the hit (inf: escaped)
    Vec3 p, n;               // hit point, face-forwarded shading normal
    int object = -1;
    PathEvent event = PathEvent::Escape;
    Real n1 = 1, n2 = 1;   // indices of refraction on the incoming and far side
    Real fresnel = 0;
    Color throughput;        // after this vertex
};

// How a path meets a surface: whether the ray enters it (meets the outward
// geometric normal's side), and the geometric and shading normals on the
// ray's side: the shading normal on the geometric normal's side (pbrt's
// face-forward: a zone blob's true-field normal can point across its zone
// surface), then bumped. Shared by trace and the AOV chain walk (aovs.cpp).
struct SurfaceSide {
    bool entering;
    Vec3 ng_f, ns_f;
};
// The face-forwarding, written once over the lane type (as the events below).
template <class V, class M>
inline void face_forward(const V& d, const V& ng, const V& ns, M& entering, V& ng_f, V& ns_f) {
    entering = dot(d, ng) < Real(0);
    ng_f = select(entering, ng, -ng);
    ns_f = select(dot(ns, ng_f) >= Real(0), ns, -ns);
}
inline SurfaceSide surface_side(Vec3 ng, Vec3 ns, Vec3 p, Vec3 d, const Material& mat) {
    SurfaceSide side;
    face_forward(d, ng, ns, side.entering, side.ng_f, side.ns_f);
    if (mat.bump > 0) side.ns_f = bump_normal(side.ns_f, p, mat.bump, mat.bump_scale, mat.texture_frame);
    return side;
}
inline SurfaceSide surface_side(const Hit& h, Vec3 d, const Material& mat) { return surface_side(h.ng, h.ns, h.p, d, mat); }

// Whether the ray only touches the surface it hit, and goes on past the point
// unchanged: when it is exactly tangent (cos_g = dot(d, n_g) = 0), or when it
// meets a dielectric from outside (the path is not in its volume: not on the
// medium stack) although the outward normal faces along the ray (cos_g > 0).
// The second can only be a graze whose sign rounding flipped: a ray within
// about u |o - c|^2 of tangency (u the unit roundoff; in float a distance of
// 1e-8 at a unit sphere 5 away) is reported as a double root, and taken as
// leaving the glass it would refract from glass to air, reflect totally, and
// be trapped inside (tests/test_extremes.py, tangent camera rays).
inline bool touches(const Material& mat, const MediumStack& media, int obj, Real cos_g) {
    return cos_g == 0 || (cos_g > 0 && mat.dielectric() && media.find(obj) < 0);
}

// Where a ray that only touches a surface at p goes on from: just past the
// point along its direction d, unchanged (scale: the hit's error scale).
inline Vec3 past_touch(Vec3 p, Vec3 d, Real scale) { return p + (kOffsetRel * std::max(scale, max_abs(p))) * d; }

// The throughput after a segment of length t through the innermost medium
// (Beer-Lambert; unchanged outside absorbing media).
inline void absorb(Color& beta, const MediumStack& media, Real t) {
    if (media.absorbing()) beta *= vexp(-t * media.sigma());
}

// The indices of refraction of a dielectric interface: n1 the medium the ray
// is in, n2 the one it is in after crossing (for overlapping volumes,
// leaving an object that is not the innermost medium changes nothing).
inline void interface_iors(const MediumStack& media, const Material& mat, int obj, bool entering,
                           Real& n1, Real& n2) {
    const bool listed = media.find(obj) >= 0;
    n1 = (entering || listed) ? media.ior() : mat.ior;
    n2 = entering ? mat.ior : (listed ? media.ior_without(obj) : media.ior());
}

// The events of a vertex below are written once over the lane type (T Real
// or vreal, V Vec3 or VecN, masks bool or vmask: math.hpp), for trace() and
// the AOV walk one path at a time and for the packet tracer (packet.cpp) in
// lanes; `on` marks the lanes the event is computed for.

// Fresnel reflectance at the interface (0 in the lanes that are not
// dielectric), and cos_t for the refracted direction.
template <class T, class V, class M>
inline T interface_fresnel(const V& d, const V& ns_f, T n1, T n2, M dielectric, T& cos_t) {
    cos_t = bc<T>(0);
    if (!any_lane(dielectric)) return bc<T>(0);
    const T F = fresnel_dielectric(vmin(bc<T>(1), vmax(bc<T>(0), -dot(d, ns_f))), n1, n2, cos_t);
    return vsel(dielectric, F, bc<T>(0));
}

// The mirror and the refracted direction, with the geometric normal as the
// fallback where the shading normal would send the ray through the wrong
// side; cos_t from interface_fresnel. (Lanes that pass one normal for both,
// ng_f = ns_f, skip the fallback, which would give the same direction.)
template <class V, class M>
inline V mirror_direction(const V& d, const V& ng_f, const V& ns_f, M on) {
    const V r = reflect(d, ns_f);
    if (&ng_f == &ns_f) return r;
    const auto wrong = on & (dot(r, ng_f) <= Real(0));
    return any_lane(wrong) ? select(wrong, reflect(d, ng_f), r) : r;
}
template <class V, class T, class M>
inline V refracted_direction(const V& d, const V& ng_f, const V& ns_f, T n1, T n2, T cos_t, M on) {
    const T eta = n1 / n2;
    const V t = refract(d, ns_f, eta, cos_t);
    if (&ng_f == &ns_f) return t;
    const auto wrong = on & (dot(t, ng_f) >= Real(0));
    if (!any_lane(wrong)) return t;
    T ct;
    fresnel_dielectric(vmax(bc<T>(0), -dot(d, ng_f)), n1, n2, ct);
    return select(wrong, refract(d, ng_f, eta, ct), t);
}
inline Ray reflected_ray(const Hit& h, Vec3 d, const SurfaceSide& side) {
    const Vec3 dir = mirror_direction(d, side.ng_f, side.ns_f, true);
    return {offset_ray_origin(h.p, h.ng, dir, h.scale, h.err), dir};
}
inline Ray refracted_ray(const Hit& h, Vec3 d, const SurfaceSide& side, Real n1, Real n2, Real cos_t) {
    const Vec3 dir = refracted_direction(d, side.ng_f, side.ns_f, n1, n2, cos_t, true);
    return {offset_ray_origin(h.p, h.ng, dir, h.scale, h.err), dir};
}

// The page-4 roulette at a vertex (material.hpp): the mirror is followed
// where u < P_r, the refracted ray where P_r <= u < P_r + P_t, and the
// other lanes `on` shade locally. `dir` is the new direction where a ray is
// followed.
template <class T, class V>
struct SpecularChoice {
    mask_t<T> reflect, transmit;
    V dir;
    T F;  // Fresnel reflectance (0 where not dielectric)
};
template <class T, class V, class M>
inline SpecularChoice<T, V> choose_specular(const V& d, const V& ng_f, const V& ns_f, T n1, T n2, M dielectric,
                                            T reflection, T transmission, T u, M on) {
    SpecularChoice<T, V> c;
    T cos_t;
    c.F = interface_fresnel(d, ns_f, n1, n2, dielectric, cos_t);
    const T pr = reflect_probability(dielectric, reflection, c.F);
    const T pt = transmit_probability(dielectric, transmission, c.F);
    c.reflect = on & (u < pr);
    c.transmit = on & mnot(c.reflect) & (u < pr + pt);
    c.dir = V{};
    if (any_lane(c.reflect)) c.dir = mirror_direction(d, ng_f, ns_f, c.reflect);
    if (any_lane(c.transmit))
        c.dir = select(c.transmit, refracted_direction(d, ng_f, ns_f, n1, n2, cos_t, c.transmit), c.dir);
    return c;
}

// Russian roulette on the throughput: a path goes on with probability q =
// min(1, max beta), its throughput divided by q. Returns the lanes whose
// path ends (their throughput is left as it was).
template <class T, class V>
inline mask_t<T> russian_roulette(V& beta, T u) {
    const T q = vmin(bc<T>(1), max_comp(beta));
    const mask_t<T> rr = q < Real(1);
    if (!any_lane(rr)) return rr;  // (lossless paths: no division)
    const mask_t<T> ends = rr & (u >= q);
    beta = select(rr & mnot(ends), (Real(1.0) / q) * beta, beta);
    return ends;
}

// A path crossing object obj's surface (a refraction, or a shadow ray
// through it) enters its medium or leaves it.
inline void cross(MediumStack& media, bool entering, int obj, const Material& m) {
    if (entering) media.push({obj, m.ior, m.absorption});
    else media.remove(obj);
}

// The media the camera position lies inside, outermost first.
MediumStack media_at(const Scene& scene, Vec3 p);

// A path between vertices: the ray it follows, the radiance gathered and
// the throughput so far, and the media it is inside.
struct PathState {
    Ray r;
    MediumStack media;
    Color L{0, 0, 0}, beta{1, 1, 1};
};

// The sample dimensions of one vertex (two, consumed whatever the branch)
// and its depth (vertices before it).
struct VertexSamples {
    int depth;
    Real branch, rr;
};

// A path that escapes: the environment's radiance `env` along its last ray
// times its throughput, which an absorbing medium has taken to zero (the
// segment is infinite). For advance() and the packet tracer's escaped lanes.
inline void escape(PathState& st, const Color& env) {
    if (st.media.absorbing()) st.beta *= Color{0, 0, 0};
    st.L += st.beta * env;
}

// One vertex of a path given the closest-hit query's answer (h is read only
// when hit): absorption up to it, then the escape (the environment), or the
// roulette at the surface and Russian roulette. False when the path ends there. The vertex of one
// path (trace()); the packet tracer's lanes run the same events in the same
// order (packet.cpp: packet_vertex).
bool advance(const Scene& scene, PathState& st, bool hit, const Hit& h, const VertexSamples& u,
             ThreadScratch& scratch, std::vector<PathVertex>* record = nullptr);

// Radiance along ray r; `record`, when given, receives the path's vertices.
Color trace(const Scene& scene, Ray r, Sampler& sampler, ThreadScratch& scratch,
            const MediumStack& start, std::vector<PathVertex>* record = nullptr);

// Local shading at a hit: Lambert + Blinn-Phong from every unshadowed light,
// written once over the lane type (as the events above) for the lanes `on`:
// p the hit point, ng_f and ns_f the normals on the ray's side, d the
// incoming direction, o the shadow rays' origin, the material's albedo and
// specular colour (has_spec where it is not black). transmittance(dir, dist,
// lit) is the light's transmittance along the shadow ray from o (zero where
// it is blocked), or, for opaque shadows, the mask of the lanes where it is
// blocked; phong(nh, lanes) is nh to the material's shininess. (Lanes that
// pass one normal for both, ng_f = ns_f, test the light's side once.)
template <class T, class V, class Transmittance, class Phong>
V shade_locally(const Scene& scene, const V& p, const V& ng_f, const V& ns_f, const V& d, const V& o, const V& albedo,
                const V& specular, mask_t<T> has_spec, mask_t<T> on, Transmittance&& transmittance, Phong&& phong) {
    V out{};
    const bool one_normal = &ng_f == &ns_f;
    for (const PointLight& L : scene.lights) {
        const V lp = splat3<V>(L.position), power = splat3<V>(L.power);
        const V lv = lp - p;
        const T dist2 = dot(lv, lv);
        mask_t<T> lit = on & (dist2 > Real(0));
        if (!any_lane(lit)) continue;
        const T dist = vsqrt(dist2);
        const V l = lv / dist;
        const T cos_s = dot(ns_f, l);
        lit = lit & mnot(cos_s <= Real(0));
        if (!one_normal) lit = lit & mnot(dot(ng_f, l) <= Real(0));
        if (!any_lane(lit)) continue;
        const V to_light = lp - o;
        const T sdist = vsqrt(dot(to_light, to_light));
        const auto tr = transmittance(to_light / sdist, sdist, lit);
        constexpr bool opaque = !std::is_same_v<std::decay_t<decltype(tr)>, V>;
        if constexpr (opaque) lit = lit & mnot(tr);
        else lit = lit & mnot(max_comp(tr) <= Real(0));
        if (!any_lane(lit)) continue;
        const T g = L.inverse_square ? Real(1.0) / dist2 : bc<T>(1);
        V c = (cos_s * g) * (albedo * power);
        const mask_t<T> spec = lit & has_spec;
        if (any_lane(spec)) {
            const V h = normalize(l - d);
            const T nh = vmax(bc<T>(0), dot(ns_f, h));
            c = select(spec, c + (phong(nh, spec) * g) * (specular * power), c);
        }
        if constexpr (opaque) out = select(lit, out + c, out);
        else out = select(lit, out + tr * c, out);
    }
    return out;
}

// Transmittance of a shadow ray from o along unit dir to a light at distance
// `dist`, from the media `start` (Options::shadows: 0 or 1 when opaque).
Color shadow_transmittance(const Scene& scene, Vec3 o, Vec3 dir, Real dist, const MediumStack& start,
                           ThreadScratch& s);

// Local shading of one path at a hit (shade_locally). `media` are the media
// at the shading point (for transmissive shadows).
Color local_shading(const Scene& scene, const Material& mat, Vec3 p, Vec3 ng_f, Vec3 ns_f,
                    Vec3 d, Real scale, Real err, const MediumStack& media, ThreadScratch& scratch);

LENTIS_NAMESPACE_END
