#include "packet.hpp"

#include "lanes.hpp"

#include <algorithm>
#include <new>

LENTIS_NAMESPACE_BEGIN

// Packets need at least four lanes (simd.hpp's vreal is the instruction
// set's register): every float module (four, eight or sixteen lanes) and the
// double modules of AVX2 and AVX-512 (four, eight). The baseline double
// module, two doubles a vector, traces one path at a time. Measured on an
// AMD EPYC (Zen 1), float, 160x120, 16 spp, 1 thread, packets against one
// path at a time in the same module: 1.52x / 1.55x on scenes A / A2 (a glass
// sphere in a lat-long environment, pinhole / thin lens) with SSE2's four
// lanes, 2.08x / 2.09x with AVX2's eight (benchmarks/results/isa.md).
#if defined(LENTIS_VECTOR_EXT) && (LENTIS_VECTOR_BYTES >= 32 || !LENTIS_DOUBLE)
#define LENTIS_PACKETS 1
#endif

#ifdef LENTIS_PACKETS

namespace {

// Sampler::get() of kLanes samplers at once: those of a pixel's
// consecutive samples s0, s0 + 1, ..., which consume their dimensions in
// lockstep. The Sobol sampler's group key is the pixel's, the same for every
// lane; only the shuffled index differs. The random sampler stays per lane.
class LaneSampler {
public:
    LaneSampler(SamplerKind kind, uint64_t seed, uint64_t pixel, uint32_t s0, PixelKeys& keys)
        : kind_(kind), seed_(seed), pixel_(pixel), keys_(keys) {
        for (int l = 0; l < kLanes; ++l) index_[l] = s0 + uint32_t(l);
    }

    // Sample dimension `dim_` of every lane, or of the `alive` lanes only (the
    // others are 0). Glass paths end at very different depths, so past the
    // first few vertices a packet has few live lanes: those are drawn one by
    // one, and a packet that is mostly alive takes the full lane loop, which
    // the compiler vectorises (the random sampler's hash always skips).
    vreal get(const bool* alive = nullptr, int n_alive = kLanes) {
        const uint32_t dim = dim_++;
        vreal out = {};
        if (alive && n_alive == 0) return out;
        if (kind_ == SamplerKind::Random) {
            for (int l = 0; l < kLanes; ++l)
                if (!alive || alive[l]) out[l] = to_unit(hash4(seed_, pixel_, index_[l], dim));
            return out;
        }
        const uint32_t group = dim >> 2, comp = dim & 3;
        if (group != group_) enter_group(group);
        if (!alive || 2 * n_alive > kLanes) {
            for (int l = 0; l < kLanes; ++l) out[l] = sobol_value(shuffled_[l], comp, key_);
        } else {
            for (int l = 0; l < kLanes; ++l)
                if (alive[l]) out[l] = sobol_value(shuffled_[l], comp, key_);
        }
        return out;
    }
    void skip(uint32_t n) { dim_ += n; }

private:
    void enter_group(uint32_t group) {
        key_ = keys_.get(group);
        for (int l = 0; l < kLanes; ++l) shuffled_[l] = owen_scramble(index_[l], key_.shuffle);
        group_ = group;
    }

    SamplerKind kind_;
    uint64_t seed_, pixel_;
    PixelKeys& keys_;
    uint32_t index_[kLanes], shuffled_[kLanes];
    uint32_t dim_ = 0, group_ = 0xffffffffu;
    SobolGroupKey key_;
};

// The rays of the lanes, one component per vector.
struct LaneRays {
    vreal ox, oy, oz, dx, dy, dz;
    void set(int l, const Ray& r) {
        ox[l] = r.o.x; oy[l] = r.o.y; oz[l] = r.o.z;
        dx[l] = r.d.x; dy[l] = r.d.y; dz[l] = r.d.z;
    }
    Ray get(int l) const { return {{ox[l], oy[l], oz[l]}, {dx[l], dy[l], dz[l]}}; }
    VecN origin() const { return {ox, oy, oz}; }
    VecN direction() const { return {dx, dy, dz}; }
};

// Scene::distance(p, r, tmax) in every lane, for the kinds in_lanes()
// admits (spheres and planes; closest_hits() asks blobs lane by lane),
// through the shapes' own lane-generic intersections (shapes/sphere.hpp).
vreal lane_distance(const Scene& scene, PrimRef p, const LaneRays& r, vreal tmax) {
    if (p.kind == ShapeKind::Sphere) {
        const Sphere& s = scene.shapes.spheres[p.index];
        return sphere_distance(splat3<VecN>(s.center), s.radius, r.origin(), r.direction(), splat_n(0), tmax);
    }
    const Plane& pl = scene.shapes.planes[p.index];
    return plane_distance(splat3<VecN>(pl.point), splat3<VecN>(pl.normal), r.origin(), r.direction(), splat_n(0),
                          tmax);
}

// Whether a primitive's kind has a lane intersection (lane_distance).
bool in_lanes(PrimRef p) { return p.kind == ShapeKind::Sphere || p.kind == ShapeKind::Plane; }

// Scene::intersect's choice in every live lane, for the scenes whose bounded
// primitives are tested in list order (lanes_direct()): the same primitives
// in the same order with the same tmax (the nearest so far; a later
// primitive wins only when strictly nearer). Spheres and planes are
// intersected in lanes; a blob's bound (Blob::may_enter) is taken in lanes
// and its march lane by lane, for the lanes the bound passes. The distance,
// and the position of the primitive in that order (-1: none).
// (kAllInLanes: every primitive is a sphere or a plane, lanes_testable())
template <bool kAllInLanes>
void closest_hits(const Scene& scene, const LaneRays& r, vmask alive, ThreadScratch& scratch, vreal& best,
                  vmask& found) {
    best = splat_n(kInf);
    found = vmask{} - 1;
    int order = 0;
    auto test = [&](PrimRef p) {
        vreal t = splat_n(kInf);
        if (kAllInLanes || in_lanes(p)) {
            t = lane_distance(scene, p, r, best);
        } else if (p.kind == ShapeKind::Blob) {
            const Blob& b = scene.shapes.blobs[p.index];
            const vmask go = alive & b.may_enter(r.origin(), r.direction(), splat_n(0), best);
            for (int l = 0; l < kLanes; ++l)
                if (go[l]) t[l] = b.intersect_entered(r.get(l), 0, best[l], scratch);
        } else {
            for (int l = 0; l < kLanes; ++l)
                if (alive[l]) t[l] = scene.distance(p, r.get(l), best[l], scratch);
        }
        const vmask nearer = t < best;
        best = nearer ? t : best;
        found = nearer ? vmask{} + int(order) : found;
        ++order;
    };
    for (PrimRef p : scene.bounded) test(p);
    for (PrimRef p : scene.unbounded) test(p);
}

PrimRef prim_at(const Scene& scene, long long order) {
    const size_t nb = scene.bounded.size();
    return size_t(order) < nb ? scene.bounded[order] : scene.unbounded[order - nb];
}

// camera_ray() of every lane (camera_sample's dimensions).
LaneRays camera_rays(const Camera& cam, bool lens, int x, int y, LaneSampler& sampler) {
    const CameraSample<vreal> c = camera_sample(sampler, lens);
    const vreal px = Real(x) + c.film_x, py = Real(y) + c.film_y, lu = c.lens_u, lv = c.lens_v;
    LaneRays r;
    if (cam.projection == Projection::Orthographic || cam.blades >= 3) {
        for (int l = 0; l < kLanes; ++l) r.set(l, cam.generate(px[l], py[l], lu[l], lv[l]));
        return r;
    }
    vreal dx, dy, dz;
    cam.film_direction(px, py, dx, dy, dz);
    if (!(cam.aperture > 0)) {
        normalize3(dx, dy, dz);
        r.ox = splat_n(cam.position.x); r.oy = splat_n(cam.position.y); r.oz = splat_n(cam.position.z);
        r.dx = dx; r.dy = dy; r.dz = dz;
        return r;
    }
    vreal lx, ly, o[3], w[3];
    sample_disk(lu, lv, lx, ly);
    cam.lens_ray(lx, ly, dx, dy, dz, o, w);
    r.ox = o[0]; r.oy = o[1]; r.oz = o[2];
    r.dx = w[0]; r.dy = w[1]; r.dz = w[2];
    return r;
}

// Whether closest_hits() answers the scene's closest-hit query: the bounded
// primitives few enough that Scene::intersect tests them in list order (so
// that ties resolve alike), not through the object tree. Otherwise each lane
// asks Scene::intersect.
bool lanes_direct(const Scene& scene) { return int(scene.bounded.size()) <= Scene::kDirect; }

// Whether every primitive, besides, has a lane intersection (spheres and
// planes, by kind, so that a new shape is never taken for a plane): then
// opaque shadow rays are answered in lanes too (occluded()).
bool lanes_testable(const Scene& scene) {
    return lanes_direct(scene) && std::all_of(scene.bounded.begin(), scene.bounded.end(), in_lanes) &&
           std::all_of(scene.unbounded.begin(), scene.unbounded.end(), in_lanes);
}

// The lanes' paths between vertices: rays and throughputs in lanes, the
// rest (media, radiance) in each lane's PathState.
struct LanePaths {
    LaneRays r;
    VecN beta{splat_n(1), splat_n(1), splat_n(1)};
};

// How a lane's vertex is computed: the ray only touches the surface (and
// goes on past it: touches(), integrator.hpp), the specular vertex, or
// local shading.
enum class LaneVertex { Touch, Specular, Shade };

// The lanes' hits at one vertex as the vector stages read them: point,
// geometric normal, error scale and error bound (Scene::fill_hit's), both
// normals on the ray's side (surface_side(): the shading normal bumped),
// the material and its roulette, and the indices of refraction of the
// interface. `bent` is set when some lane's shading normal is not its
// geometric normal (bump, zone blobs).
struct LaneHits {
    VecN p, ng, ng_f, ns_f;
    vreal scale = {}, err = {}, n1 = splat_n(1), n2 = splat_n(1), reflection = {}, transmission = {};
    vmask dielectric = {};
    bool bent = false;
    LaneVertex kind[kLanes] = {};
    bool entering[kLanes];
    int object[kLanes];
    const Material* mat[kLanes];

    vmask mask(LaneVertex k) const {
        vmask m = {};
        for (int l = 0; l < kLanes; ++l) m[l] = kind[l] == k ? -1 : 0;
        return m;
    }
};

// Scene::fill_hit of the lanes `on` (their closest hits, from closest_hits():
// spheres and planes only) in lanes: Sphere::fill and Plane::fill operation
// for operation, the point, geometric normal and error scale into `s`, and
// each lane's primitive into `prim`.
void fill_lanes(const Scene& scene, const LaneRays& r, vreal t, const vmask& found, vmask on, PrimRef* prim,
                LaneHits& s) {
    const vreal zero = splat_n(0), one = splat_n(1);
    VecN c{zero, zero, zero}, n{zero, zero, zero};   // sphere centre or plane point; plane normal
    vreal radius = one, inv = one;
    vmask sphere = {}, finite = {};
    for (int l = 0; l < kLanes; ++l) {
        if (!on[l]) continue;
        prim[l] = prim_at(scene, found[l]);
        if (prim[l].kind == ShapeKind::Sphere) {
            const Sphere& sp = scene.shapes.spheres[prim[l].index];
            c.x[l] = sp.center.x; c.y[l] = sp.center.y; c.z[l] = sp.center.z;
            radius[l] = sp.radius; inv[l] = sp.inv_radius;
            sphere[l] = -1;
            finite[l] = std::isfinite(sp.inv_radius) ? -1 : 0;
        } else {
            const Plane& pl = scene.shapes.planes[prim[l].index];
            c.x[l] = pl.point.x; c.y[l] = pl.point.y; c.z[l] = pl.point.z;
            n.x[l] = pl.normal.x; n.y[l] = pl.normal.y; n.z[l] = pl.normal.z;
        }
    }
    const VecN o = r.origin(), d = r.direction();
    const vreal tt = on ? t : zero;
    s.p = o + tt * d; s.ng = d; s.scale = zero;       // (lanes not `on` are not read)
    const vmask spheres = on & sphere, planes = on & ~sphere;
    if (any_n(spheres)) {
        VecN p, ns;
        vreal scale;
        sphere_fill(c, radius, inv, finite | ~spheres, o, d, tt, p, ns, scale);
        s.p = select(spheres, p, s.p);
        s.ng = select(spheres, ns, s.ng);
        s.scale = spheres ? scale : s.scale;
    }
    if (any_n(planes)) {
        VecN p;
        vreal scale;
        plane_fill(c, n, o, d, tt, p, scale);
        s.p = select(planes, p, s.p);
        s.ng = select(planes, n, s.ng);
        s.scale = planes ? scale : s.scale;
    }
}

// How lane l's vertex is computed, from its hit in `s` (point, geometric
// normal and both normals on the ray's side, unbumped, with cos_g = d.ng)
// at distance t, as advance() begins a vertex: the absorption of the
// segment (into the lane's throughput), the touch (the lane's ray moved past
// the point), else the bump of the shading normal and the material's data.
LaneVertex classify(const Scene& scene, const PathState& st, PrimRef prim, Real t, Real cos_g, int l,
                    LanePaths& lanes, LaneHits& s) {
    const Material& m = scene.materials[scene.material_of(prim)];
    const int obj = scene.object_of(prim);
    if (st.media.absorbing()) {
        Color beta = lane(lanes.beta, l);
        absorb(beta, st.media, t);
        set_lane(lanes.beta, l, beta);
    }
    if (touches(m, st.media, obj, cos_g)) {
        const Vec3 d{lanes.r.dx[l], lanes.r.dy[l], lanes.r.dz[l]};
        lanes.r.set(l, {past_touch(lane(s.p, l), d, s.scale[l]), d});
        return LaneVertex::Touch;
    }
    if (m.bump > 0) {  // surface_side()'s bump
        set_lane(s.ns_f, l, bump_normal(lane(s.ns_f, l), lane(s.p, l), m.bump, m.bump_scale, m.texture_frame));
        s.bent = true;
    }
    s.object[l] = obj;
    s.mat[l] = &m;
    if (!(m.dielectric() || m.reflection > 0)) return LaneVertex::Shade;
    s.reflection[l] = m.reflection;
    s.transmission[l] = m.transmission;
    if (m.dielectric()) {
        s.dielectric[l] = -1;
        Real n1, n2;
        interface_iors(st.media, m, obj, s.entering[l], n1, n2);
        s.n1[l] = n1; s.n2[l] = n2;
    }
    return LaneVertex::Specular;
}

// The specular vertex in lanes, for the lanes where the roulette follows
// the mirror or the refracted ray (choose_specular and russian_roulette,
// integrator.hpp, as for one path): their new rays and throughputs are set,
// `transmit` marks the refractions (whose media the caller updates) and
// `alive` the paths that go on. The lanes where it chooses local shading
// are left as they were, marked in `shade`.
void specular_vertex(const LaneHits& s, LanePaths& lanes, vreal ub, vreal ur, bool roulette, vmask& shade,
                     vmask& transmit, vmask& alive) {
    const VecN d = lanes.r.direction();
    const vmask on = s.mask(LaneVertex::Specular);
    const SpecularChoice<vreal, VecN> c = choose_specular(d, s.ng_f, s.bent ? s.ns_f : s.ng_f, s.n1, s.n2,
                                                          s.dielectric, s.reflection, s.transmission, ub, on);
    transmit = c.transmit;
    shade = on & ~c.reflect & ~c.transmit;
    const vmask go = on & ~shade;
    const VecN o = offset_ray_origin(s.p, s.ng, c.dir, s.scale, s.err);
    lanes.r.ox = go ? o.x : lanes.r.ox; lanes.r.oy = go ? o.y : lanes.r.oy; lanes.r.oz = go ? o.z : lanes.r.oz;
    lanes.r.dx = go ? c.dir.x : lanes.r.dx; lanes.r.dy = go ? c.dir.y : lanes.r.dy; lanes.r.dz = go ? c.dir.z : lanes.r.dz;
    VecN beta = lanes.beta;
    const vmask ends = roulette ? russian_roulette(beta, ur) : vmask{};
    lanes.beta = select(go, beta, lanes.beta);
    alive = go & ~ends & (max_comp(beta) > 0.0);
}

// Scene::occluded(o + t dir, t < tmax) in the lanes `on`, for the scenes
// closest_hits() answers: whether any primitive lies on the ray (any hit in
// list order is any hit).
vmask occluded(const Scene& scene, const VecN& o, const VecN& dir, vreal tmax, vmask on) {
    const LaneRays r{o.x, o.y, o.z, dir.x, dir.y, dir.z};
    vmask hit = {};
    auto test = [&](PrimRef p) {
        hit |= lane_distance(scene, p, r, tmax) < tmax;
        return !any_n(on & ~hit);  // every lane answered
    };
    for (PrimRef p : scene.unbounded)
        if (test(p)) return hit;
    for (PrimRef p : scene.bounded)
        if (test(p)) return hit;
    return hit;
}

// local_shading() of integrator.cpp in the lanes `on`, with shade_locally()
// as for one path: the shadow rays in lanes where closest_hits() answers
// and shadows are opaque, else each lane's Scene::occluded or, for
// transmissive shadows, shadow_transmittance() through the lane's media;
// the albedo (textures) and Blinn-Phong's power are computed lane by lane.
VecN local_shading(const Scene& scene, bool testable, const VecN& d, const LaneHits& s, vmask on,
                   const PathState* st, ThreadScratch& scratch) {
    const vreal zero = splat_n(0);
    if (scene.lights.empty()) return {zero, zero, zero};
    VecN albedo{zero, zero, zero}, specular{zero, zero, zero};
    vreal shininess = zero;
    vmask has_spec = {};
    for (int l = 0; l < kLanes; ++l) {
        if (!on[l]) continue;
        const Material& m = *s.mat[l];
        set_lane(albedo, l, m.albedo(lane(s.p, l)));
        set_lane(specular, l, m.specular);
        shininess[l] = m.shininess;
        has_spec[l] = max_comp(m.specular) > 0 ? -1 : 0;
    }
    const VecN o = offset_ray_origin(s.p, s.ng_f, s.ng_f, s.scale, s.err);
    auto phong = [&](vreal nh, vmask lanes) {
        vreal pw = zero;
        for (int i = 0; i < kLanes; ++i)
            if (lanes[i]) pw[i] = std::pow(nh[i], shininess[i]);
        return pw;
    };
    const VecN& ns_f = s.bent ? s.ns_f : s.ng_f;
    if (scene.options.shadows == ShadowMode::Opaque) {
        auto blocked = [&](const VecN& dir, vreal dist, vmask lit) {
            if (testable) return occluded(scene, o, dir, dist, lit);
            vmask b = {};
            for (int l = 0; l < kLanes; ++l)
                if (lit[l]) b[l] = scene.occluded({lane(o, l), lane(dir, l)}, dist[l], scratch) ? -1 : 0;
            return b;
        };
        return shade_locally<vreal>(scene, s.p, s.ng_f, ns_f, d, o, albedo, specular, has_spec, on, blocked, phong);
    }
    auto transmittance = [&](const VecN& dir, vreal dist, vmask lit) {
        VecN tr{zero, zero, zero};
        for (int l = 0; l < kLanes; ++l)
            if (lit[l]) set_lane(tr, l, shadow_transmittance(scene, lane(o, l), lane(dir, l), dist[l], st[l].media, scratch));
        return tr;
    };
    return shade_locally<vreal>(scene, s.p, s.ng_f, ns_f, d, o, albedo, specular, has_spec, on, transmittance, phong);
}

// Storage for N objects of type T that their owner constructs (Packet::start).
template <class T, int N>
struct Slots {
    union { T v[N]; };
    Slots() {}
    T& operator[](int i) { return v[i]; }
    const T& operator[](int i) const { return v[i]; }
};

// One packet of paths in flight: their lanes and states. Its path states
// are constructed by start(), lane by lane, with only their live media
// copied: member arrays with their initialisers were filled for every
// packet (perf, AVX2 float module).
struct Packet {
    LanePaths lanes;
    Slots<PathState, kLanes> st;
    bool alive[kLanes];
    int n_alive = 0;
    vreal edx = {}, edy = {}, edz = {};  // the escaped lanes' directions
    bool escaped[kLanes];

    // the first n lanes' paths start in the media `media`, the others are dead
    void start(const MediumStack& media, int n) {
        for (int l = 0; l < kLanes; ++l) {
            new (&st[l]) PathState{Ray{}, media};  // (a PathState is 0.9 KB, mostly media slots)
            alive[l] = l < n;
            escaped[l] = false;
        }
        n_alive = n;
    }
    void end(int l) { alive[l] = false; --n_alive; }
};

// Lane l's hit h, copied into `s` (the shading normal into ns).
void set_hit(int l, const Hit& h, VecN& ns, LaneHits& s) {
    set_lane(s.p, l, h.p);
    set_lane(s.ng, l, h.ng);
    set_lane(ns, l, h.ns);
    s.scale[l] = h.scale;
    s.err[l] = h.err;
    s.bent |= !(h.ns.x == h.ng.x && h.ns.y == h.ng.y && h.ns.z == h.ng.z);
}

// Scene::fill_hit of the lanes `on` one by one (the kinds without a lane
// fill: blobs), at their closest hits from closest_hits().
LENTIS_NOINLINE void fill_by_lane(const Scene& scene, const LaneRays& r, vreal t, const vmask& found, vmask on,
                                  PrimRef* prim, VecN& ns, LaneHits& s) {
    for (int l = 0; l < kLanes; ++l) {
        if (!on[l]) continue;
        Hit h;
        scene.fill_hit(r.get(l), t[l], prim[l] = prim_at(scene, found[l]), h);
        set_hit(l, h, ns, s);
    }
}

// The closest hits of the live lanes of a scene closest_hits() answers
// with blobs among its primitives: filled in lanes on spheres and planes,
// lane by lane on the others (out of line, as hits_by_lane).
LENTIS_NOINLINE void direct_hits(const Scene& scene, const LaneRays& r, vmask alive, ThreadScratch& scratch,
                                 vreal& best, vmask& found, PrimRef* prim, VecN& ns, LaneHits& s) {
    closest_hits<false>(scene, r, alive, scratch, best, found);
    const vmask hit = alive & (found >= 0);
    vmask other = {};
    for (int l = 0; l < kLanes; ++l) other[l] = hit[l] && !in_lanes(prim_at(scene, found[l])) ? -1 : 0;
    fill_lanes(scene, r, best, found, hit & ~other, prim, s);
    ns = s.ng;  // (spheres and planes)
    if (any_n(other)) fill_by_lane(scene, r, best, found, other, prim, ns, s);
}

// The closest hits of the live lanes where each asks Scene::intersect (the
// object tree), copied into `s` (out of line: inlined, it slowed the lanes'
// own path by 2 %).
LENTIS_NOINLINE void hits_by_lane(const Scene& scene, const Packet& pk, const LaneRays& r, ThreadScratch& scratch,
                                  vreal& best, vmask& found, PrimRef* prim, VecN& ns, LaneHits& s) {
    ns = s.ng = r.direction();  // (lanes that do not hit: defined values, not read)
    s.p = r.origin();
    for (int l = 0; l < kLanes; ++l) {
        Hit h;
        if (!pk.alive[l] || !scene.intersect(r.get(l), kInf, h, scratch)) continue;
        found[l] = 0;
        prim[l] = {h.kind, h.prim};
        best[l] = h.t;
        set_hit(l, h, ns, s);
    }
}

// The closest hits of the live lanes, and how each vertex is computed
// (escaped lanes are ended, their directions kept for the environment).
// Where closest_hits() answers, the hits on spheres and planes are filled
// in lanes too, the others lane by lane; otherwise each lane asks
// Scene::intersect, and its hit is copied into `s`.
void find_vertices(const Scene& scene, bool direct, bool testable, Packet& pk, ThreadScratch& scratch,
                   LaneHits& s) {
    const LaneRays& r = pk.lanes.r;
    vreal best = splat_n(kInf);
    vmask found = vmask{} - 1, alive = {};
    for (int l = 0; l < kLanes; ++l) alive[l] = pk.alive[l] ? -1 : 0;
    PrimRef prim[kLanes];
    VecN ns;
    if (testable) {
        closest_hits<true>(scene, r, alive, scratch, best, found);
        fill_lanes(scene, r, best, found, alive & (found >= 0), prim, s);
        ns = s.ng;  // (spheres and planes)
    } else if (direct) {
        direct_hits(scene, r, alive, scratch, best, found, prim, ns, s);
    } else {
        hits_by_lane(scene, pk, r, scratch, best, found, prim, ns, s);
    }
    // surface_side() in lanes, the bump left to classify()
    const VecN d = r.direction();
    const vreal cos_g = dot(d, s.ng);
    vmask entering;
    face_forward(d, s.ng, ns, entering, s.ng_f, s.ns_f);
    for (int l = 0; l < kLanes; ++l) {
        if (!pk.alive[l]) continue;
        if (found[l] < 0) {
            // escaped: its direction waits in its lane for the one
            // environment lookup of the packet (trace_packet)
            pk.edx[l] = r.dx[l]; pk.edy[l] = r.dy[l]; pk.edz[l] = r.dz[l];
            pk.st[l].beta = lane(pk.lanes.beta, l);  // (all that escape() reads of the lane)
            pk.escaped[l] = true;
            pk.end(l);
            continue;
        }
        s.entering[l] = entering[l];
        s.kind[l] = classify(scene, pk.st[l], prim[l], best[l], cos_g[l], l, pk.lanes, s);
    }
}

// One vertex of every live lane, in lanes: the specular vertex, then local
// shading (advance() of integrator.hpp, event for event).
void packet_vertex(const Scene& scene, bool direct, bool testable, int depth, LaneSampler& sampler, Packet& pk,
                   ThreadScratch& scratch) {
    LaneHits s;
    find_vertices(scene, direct, testable, pk, scratch, s);
    // the vertex's two sample dimensions, consumed by every lane and drawn
    // for the lanes that hit something (a lane's dimensions depend only on
    // the depth; an escape draws nothing)
    const vreal ub = sampler.get(pk.alive, pk.n_alive), ur = sampler.get(pk.alive, pk.n_alive);
    const vmask specular = s.mask(LaneVertex::Specular);
    if (any_n(specular)) {
        vmask shade, transmit, next;
        specular_vertex(s, pk.lanes, ub, ur, depth + 1 >= scene.options.rr_depth, shade, transmit, next);
        for (int l = 0; l < kLanes; ++l) {
            if (!specular[l]) continue;
            if (shade[l]) { s.kind[l] = LaneVertex::Shade; continue; }
            if (transmit[l]) cross(pk.st[l].media, s.entering[l], s.object[l], *s.mat[l]);
            if (!next[l]) pk.end(l);
        }
    }
    const vmask shade = s.mask(LaneVertex::Shade);
    if (any_n(shade)) {
        const VecN c = local_shading(scene, testable, pk.lanes.r.direction(), s, shade, &pk.st[0], scratch);
        for (int l = 0; l < kLanes; ++l) {
            if (!shade[l]) continue;
            pk.st[l].L += lane(pk.lanes.beta, l) * lane(c, l);
            pk.end(l);
        }
    }
}

}  // namespace

bool packets_built() { return true; }
int packet_lanes() { return kLanes; }

void trace_packet(const Scene& scene, int x, int y, uint32_t s0, int n, uint64_t seed, PixelKeys& keys,
                  ThreadScratch& scratch, const MediumStack& start, Color* out) {
    const uint64_t pixel = uint64_t(y) * scene.camera.width + x;
    LaneSampler sampler(scene.options.sampler, seed, pixel, s0, keys);
    Packet pk;
    pk.start(start, n);
    pk.lanes.r = camera_rays(scene.camera, scene.camera.uses_lens(), x, y, sampler);
    const bool direct = lanes_direct(scene), testable = lanes_testable(scene);
    for (int depth = 0; depth < scene.options.max_depth && pk.n_alive > 0; ++depth) {
        scratch.count_packet(depth, pk.n_alive);
        packet_vertex(scene, direct, testable, depth, sampler, pk, scratch);
    }
    // The environment along every escaped path's last ray, in lanes, once a
    // packet: a path escapes at most once and its escape only adds to its
    // radiance, so the escape can wait for the others. Looked up at each
    // depth where some lane escaped, it cost one lookup of eight lanes per
    // depth for the one or two lanes that used it.
    bool any = false;
    for (int l = 0; l < kLanes; ++l) any |= pk.escaped[l];
    if (any) {
        vreal er, eg, eb;
        scene.env.eval_n(pk.edx, pk.edy, pk.edz, er, eg, eb);
        for (int l = 0; l < kLanes; ++l)
            if (pk.escaped[l]) escape(pk.st[l], {er[l], eg[l], eb[l]});  // (advance() without a hit)
    }
    for (int l = 0; l < n; ++l) out[l] = pk.st[l].L;
}

#else

bool packets_built() { return false; }
int packet_lanes() { return 1; }
void trace_packet(const Scene&, int, int, uint32_t, int, uint64_t, PixelKeys&, ThreadScratch&, const MediumStack&,
                  Color*) {}

#endif

LENTIS_NAMESPACE_END
