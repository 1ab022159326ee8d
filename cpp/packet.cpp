#include "packet.hpp"

namespace lentis {

// Packets need wide vectors. Measured against the baseline module
// (benchmarks/results/isa.md at commit c1b7eca): the x86-64-v4 module, eight doubles a
// vector, 1.39-1.43x / 1.47-1.49x on scenes A / A2 (a glass sphere in a
// lat-long environment, pinhole / thin lens), 1.16x on dof, 1.05x on glass; an
// x86-64-v3 one, four doubles a vector, 0.81-1.04x (so none is built); the
// SSE2 one would gain nothing (0.90-0.99x), so it traces one path at a time.
#if defined(LENTIS_VECTOR_EXT) && defined(__AVX512F__)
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
    v8d get(const bool* alive = nullptr, int n_alive = kLanes) {
        const uint32_t dim = dim_++;
        v8d out = {};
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
    v8d ox, oy, oz, dx, dy, dz;
    void set(int l, const Ray& r) {
        ox[l] = r.o.x; oy[l] = r.o.y; oz[l] = r.o.z;
        dx[l] = r.d.x; dy[l] = r.d.y; dz[l] = r.d.z;
    }
};

// Sphere::intersect(r, 0, tmax) in every lane.
v8d sphere_distance(const Sphere& s, const LaneRays& r, v8d tmax) {
    const v8d inf = splat8(kInf), zero = splat8(0);
    v8d ocx = r.ox - s.center.x, ocy = r.oy - s.center.y, ocz = r.oz - s.center.z;
    v8d b = ocx * r.dx + ocy * r.dy + ocz * r.dz;
    v8d px = ocx - b * r.dx, py = ocy - b * r.dy, pz = ocz - b * r.dz;
    const double rr = s.radius * s.radius;
    v8d disc = rr - (px * px + py * py + pz * pz);
    v8d c = (ocx * ocx + ocy * ocy + ocz * ocz) - rr;
    v8d q = -b - copysign8(sqrt8(disc), b);
    v8d t0 = q, t1 = q != zero ? c / q : zero;
    v8l swap = t0 > t1;
    v8d lo = swap ? t1 : t0, hi = swap ? t0 : t1;
    v8d t = (lo > zero) & (lo < tmax) ? lo : ((hi > zero) & (hi < tmax) ? hi : inf);
    return disc < zero ? inf : t;
}

// Plane::intersect(r, 0, tmax) in every lane.
v8d plane_distance(const Plane& p, const LaneRays& r, v8d tmax) {
    const v8d inf = splat8(kInf), zero = splat8(0);
    const Vec3 n = p.normal;
    v8d denom = r.dx * n.x + r.dy * n.y + r.dz * n.z;
    v8d t = ((p.point.x - r.ox) * n.x + (p.point.y - r.oy) * n.y + (p.point.z - r.oz) * n.z) / denom;
    t = (t > zero) & (t < tmax) ? t : inf;
    return denom == zero ? inf : t;
}

// Scene::intersect's choice in every lane (bounded list, then unbounded;
// a later primitive wins only when strictly nearer): the distance, and the
// position of the primitive in that order (-1: none).
void closest_hits(const Scene& scene, const LaneRays& r, v8d& best, v8l& found) {
    best = splat8(kInf);
    found = v8l{} - 1;
    long long order = 0;
    auto take = [&](v8d t) {
        v8l nearer = t < best;
        best = nearer ? t : best;
        found = nearer ? v8l{} + order : found;
        ++order;
    };
    auto test = [&](PrimRef p) {
        if (p.kind == ShapeKind::Sphere) take(sphere_distance(scene.shapes.spheres[p.index], r, best));
        else take(plane_distance(scene.shapes.planes[p.index], r, best));
    };
    for (PrimRef p : scene.bounded) test(p);
    for (PrimRef p : scene.unbounded) test(p);
}

PrimRef prim_at(const Scene& scene, long long order) {
    const size_t nb = scene.bounded.size();
    return size_t(order) < nb ? scene.bounded[order] : scene.unbounded[order - nb];
}

// camera_ray() of every lane: film dimensions 0-1, lens 2-3.
LaneRays camera_rays(const Camera& cam, bool lens, int x, int y, LaneSampler& sampler) {
    v8d fx = sampler.get(), fy = sampler.get(), lu = {}, lv = {};
    if (lens) { lu = sampler.get(); lv = sampler.get(); }
    else sampler.skip(2);
    const v8d px = double(x) + fx, py = double(y) + fy;
    LaneRays r;
    if (cam.projection == Projection::Orthographic || cam.blades >= 3) {
        for (int l = 0; l < kLanes; ++l) r.set(l, cam.generate(px[l], py[l], lu[l], lv[l]));
        return r;
    }
    v8d dx, dy, dz;
    cam.film_direction(px, py, dx, dy, dz);
    if (!(cam.aperture > 0)) {
        normalize3(dx, dy, dz);
        r.ox = splat8(cam.position.x); r.oy = splat8(cam.position.y); r.oz = splat8(cam.position.z);
        r.dx = dx; r.dy = dy; r.dz = dz;
        return r;
    }
    v8d lx, ly, o[3], w[3];
    sample_disk(lu, lv, lx, ly);
    cam.lens_ray(lx, ly, dx, dy, dz, o, w);
    r.ox = o[0]; r.oy = o[1]; r.oz = o[2];
    r.dx = w[0]; r.dy = w[1]; r.dz = w[2];
    return r;
}

// Whether closest_hits() answers the scene's closest-hit query: spheres and
// planes, with the bounded ones few enough that Scene::intersect tests them
// in list order (so that ties resolve alike). Otherwise each lane asks
// Scene::intersect (the object tree, blobs).
bool lanes_testable(const Scene& scene) {
    return scene.shapes.blobs.empty() && int(scene.bounded.size()) <= Scene::kDirect;
}

}  // namespace

bool packets_built() { return true; }

void trace_packet(const Scene& scene, int x, int y, uint32_t s0, int n, uint64_t seed, PixelKeys& keys,
                  ThreadScratch& scratch, const MediumStack& start, Color* out) {
    const uint64_t pixel = uint64_t(y) * scene.camera.width + x;
    LaneSampler sampler(scene.options.sampler, seed, pixel, s0, keys);
    LaneRays r = camera_rays(scene.camera, scene.camera.uses_lens(), x, y, sampler);
    PathState st[kLanes];
    bool alive[kLanes] = {};
    for (int l = 0; l < kLanes; ++l) {
        st[l].r = {{r.ox[l], r.oy[l], r.oz[l]}, {r.dx[l], r.dy[l], r.dz[l]}};  // (in place: a PathState is 0.9 KB)
        st[l].media = start;
        alive[l] = l < n;
    }
    const bool testable = lanes_testable(scene);
    int n_alive = n;
    Hit hits[kLanes];  // (filled whole by Scene::fill_hit: one initialisation, not one a vertex)
    v8d edx = {}, edy = {}, edz = {};  // the escaped lanes' directions
    bool escaped[kLanes] = {};
    for (int depth = 0; depth < scene.options.max_depth && n_alive > 0; ++depth) {
        // two sample dimensions per vertex, consumed by every lane and drawn
        // for the live ones (a lane's dimensions depend only on the depth)
        const v8d ub = sampler.get(alive, n_alive), ur = sampler.get(alive, n_alive);
        if (depth > 0)
            for (int l = 0; l < kLanes; ++l) r.set(l, st[l].r);
        v8d best = splat8(kInf);
        v8l found = v8l{} - 1;
        if (testable) {
            closest_hits(scene, r, best, found);
        } else {
            for (int l = 0; l < kLanes; ++l)
                if (alive[l] && scene.intersect(st[l].r, kInf, hits[l], scratch)) found[l] = 0;
        }
        for (int l = 0; l < kLanes; ++l) {
            if (!alive[l]) continue;
            if (found[l] < 0) {
                // escaped: its direction waits in its lane for the one
                // environment lookup of the packet (below)
                edx[l] = r.dx[l]; edy[l] = r.dy[l]; edz[l] = r.dz[l];
                escaped[l] = true;
                alive[l] = false;
                --n_alive;
                continue;
            }
            Hit& h = hits[l];
            if (testable) scene.fill_hit(st[l].r, best[l], prim_at(scene, found[l]), h);
            alive[l] = advance(scene, st[l], true, h, {depth, ub[l], ur[l]}, scratch);
            n_alive -= !alive[l];
        }
    }
    // The environment along every escaped path's last ray, in lanes, once a
    // packet: a path escapes at most once and its escape only adds to its
    // radiance, so the escape can wait for the others. Looked up at each
    // depth where some lane escaped, it cost one lookup of eight lanes per
    // depth for the one or two lanes that used it.
    bool any = false;
    for (int l = 0; l < kLanes; ++l) any |= escaped[l];
    if (any) {
        v8d er, eg, eb;
        scene.env.eval8(edx, edy, edz, er, eg, eb);
        const VertexSamples unused{0, 0, 0};  // an escape draws nothing
        for (int l = 0; l < kLanes; ++l) {
            if (!escaped[l]) continue;
            const Color env{er[l], eg[l], eb[l]};
            advance(scene, st[l], false, hits[l], unused, scratch, nullptr, &env);
        }
    }
    for (int l = 0; l < n; ++l) out[l] = st[l].L;
}

#else

bool packets_built() { return false; }
void trace_packet(const Scene&, int, int, uint32_t, int, uint64_t, PixelKeys&, ThreadScratch&, const MediumStack&,
                  Color*) {}

#endif

}  // namespace lentis
