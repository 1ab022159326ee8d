#include "aovs.hpp"

#include <algorithm>
#include <limits>

LENTIS_NAMESPACE_BEGIN

namespace {

Color clamp01(Color c) {
    return {std::min(Real(1.0), std::max(Real(0.0), c.x)), std::min(Real(1.0), std::max(Real(0.0), c.y)),
            std::min(Real(1.0), std::max(Real(0.0), c.z))};
}

std::vector<int> materials_by_object(const Scene& s) {
    std::vector<int> m;
    s.shapes.each([&](ShapeKind, const auto& list) {
        for (const auto& o : list) {
            if (o.object_id < 0) continue;
            if (size_t(o.object_id) >= m.size()) m.resize(size_t(o.object_id) + 1, 0);
            m[size_t(o.object_id)] = o.material;
        }
    });
    return m;
}

struct Features {
    Color albedo{0, 0, 0};
    Vec3 normal{0, 0, 0};
    bool hit = false;        // the first segment hit a surface
    Vec3 first_normal{0, 0, 0};  // outward shading normal there
    Vec3 first_point{0, 0, 0};
    Real first_t = 0;
};

// The specular-chain walk of the feature passes (aovs.hpp). At each vertex
// the local share 1 - P_r - P_t of the material's albedo and normal is added
// with the chain's weight w, then the walk follows the mirror or the
// refraction, in proportion P_r : P_t: both, each with its weight, at the
// first dielectric vertex (Open Image Denoise's advice), and past it (inside
// glass) albedo 1 for the dielectric's share, the fallback it recommends. An
// opaque partial mirror thus gives its exact blend with no sampling noise;
// nothing is random and the radiance path's choices (its sampler) are not used.
class ChainWalk {
public:
    ChainWalk(const Scene& s, const std::vector<int>& mat_of, ThreadScratch& scratch)
        : s_(s), mat_of_(mat_of), scratch_(scratch) {}

    Features run(const Ray& r, const MediumStack& media) {
        f_ = Features{};
        walk(r, media, 1.0, 0, true);
        return f_;
    }

private:
    void walk(Ray r, MediumStack media, Real w, int depth, bool may_split) {
        const int cap = std::min(s_.options.max_depth, 64);
        for (; depth < cap && w > Real(1e-4); ++depth) {
            Hit h;
            if (!s_.intersect(r, kInf, h, scratch_)) { f_.albedo += w * clamp01(s_.env.eval(r.d)); return; }
            if (depth == 0) { f_.hit = true; f_.first_point = h.p; f_.first_t = h.t; f_.first_normal = h.ns; }
            const Real cos_g = dot(r.d, h.ng);
            const int obj = s_.object_of(h);
            const Material& m = s_.materials[size_t(mat_of_[size_t(obj)])];
            if (touches(m, media, obj, cos_g)) {
                r.o = past_touch(h.p, r.d, h.scale);
                continue;
            }
            const SurfaceSide side = surface_side(h, r.d, m);
            Real n1 = media.ior(), n2 = media.ior(), cos_t;
            if (m.dielectric()) interface_iors(media, m, obj, side.entering, n1, n2);
            const Real F = interface_fresnel(r.d, side.ns_f, n1, n2, m.dielectric(), cos_t);
            const Real pr = m.p_reflect(F), pt = m.p_transmit(F), local = std::max(Real(0.0), 1 - pr - pt);
            f_.albedo += (w * local) * clamp01(m.albedo(h.p));
            f_.normal += (w * local) * side.ns_f;
            if (pr + pt <= 0) return;
            const Ray refl = reflected_ray(h, r.d, side);
            if (pt <= 0) { r = refl; w *= pr; continue; }
            const Ray tr = refracted_ray(h, r.d, side, n1, n2, cos_t);
            MediumStack inside = media;
            cross(inside, side.entering, obj, m);
            if (may_split) {
                if (pr > 0) walk(refl, media, w * pr, depth + 1, false);
                r = tr; media = inside; w *= pt; may_split = false;
                continue;
            }
            // past the first dielectric vertex: albedo 1 (Open Image Denoise's
            // fallback), which keeps the chains inside glass from adding noise
            f_.albedo += (w * (pr + pt)) * Color{1, 1, 1};
            f_.normal += (w * (pr + pt)) * side.ns_f;
            return;
        }
    }

    const Scene& s_;
    const std::vector<int>& mat_of_;
    ThreadScratch& scratch_;
    Features f_;
};

void add3(double* a, Vec3 v) { a[0] += v.x; a[1] += v.y; a[2] += v.z; }
void put3(float* a, Vec3 v) { a[0] = float(v.x); a[1] = float(v.y); a[2] = float(v.z); }

// Distance from the camera position to a first hit at p, t along the ray (the depth AOV).
Real hit_depth(const Camera& c, Vec3 p, Real t) {
    return c.projection == Projection::Orthographic ? t : length(p - c.position);
}

// The features of a sample straight from its radiance path's record, when
// its first vertex ends the chain walk there too (an escape, or local
// shading of a material with no mirror or refraction): no second trace.
// False when the walk is needed.
bool features_from_path(const Scene& s, const std::vector<int>& mat_of, const std::vector<PathVertex>& rec,
                        Features& f) {
    if (rec.empty()) return false;
    const PathVertex& v = rec[0];
    if (v.event == PathEvent::Escape) {
        f = Features{};
        f.albedo = clamp01(s.env.eval(v.direction));
        return true;
    }
    if (v.event != PathEvent::Shade) return false;
    const Material& m = s.materials[size_t(mat_of[size_t(v.object)])];
    if (m.dielectric() || m.reflection > 0) return false;
    f = Features{};
    f.albedo = clamp01(m.albedo(v.p));
    f.normal = v.n;
    f.hit = true;
    f.first_point = v.p;
    f.first_t = v.t;
    return true;
}

}  // namespace

AovJob::AovJob(const Scene& scene, double* accum, double* aov, AovSettings settings)
    : TiledJob(scene.camera.width, scene.camera.height, settings.threads), scene_(scene), accum_(accum),
      aov_(aov), st_(settings) {
    camera_media_ = media_at(scene_, scene_.camera.position);
    material_of_object_ = materials_by_object(scene_);
}

// All samples of one pixel: the sampler dimensions, camera ray and path of
// RenderJob::work, so the radiance sums are bit-identical to it.
void AovJob::sample_pixel(int x, int y, ThreadScratch& scratch, PixelKeys& keys, std::vector<PathVertex>& rec) {
    const Camera& cam = scene_.camera;
    const bool lens = cam.uses_lens();
    const uint64_t pixel = uint64_t(y) * cam.width + x;
    PixelSum sum(accum_ + pixel * 3), even = st_.accum_even ? PixelSum(st_.accum_even + pixel * 3) : PixelSum();
    double* a = aov_ + pixel * kAovChannels;
    keys.reset(st_.seed, pixel);
    for (uint32_t s = st_.sample_begin; s < st_.sample_end; ++s) {
        if (((s - st_.sample_begin) & 63) == 63 && cancelled()) break;
        Sampler sampler(scene_.options.sampler, st_.seed, pixel, s, &keys);
        Ray ray = camera_ray(cam, lens, x, y, sampler, st_.jitter);
        rec.clear();
        Color c = trace(scene_, ray, sampler, scratch, camera_media_, &rec);
        Features f;
        // the outward first-hit normal is not in the record: the walk finds it
        if (st_.first_normal || !features_from_path(scene_, material_of_object_, rec, f))
            f = ChainWalk(scene_, material_of_object_, scratch).run(ray, camera_media_);
        add3(a + kAovAlbedo, f.albedo);
        add3(a + kAovFeatureNormal, f.normal);
        if (f.hit) {
            add3(a + kAovNormal, f.first_normal);
            a[kAovDepth] += hit_depth(cam, f.first_point, f.first_t);
            a[kAovHits] += 1;
        }
        if (!is_finite(c) || c.x < 0 || c.y < 0 || c.z < 0) { nonfinite_.fetch_add(1); continue; }
        sum.add(c);
        if ((s & 1) == 0) even.add(c);
    }
    sum.store(accum_ + pixel * 3);
    if (st_.accum_even) even.store(st_.accum_even + pixel * 3);
}

void AovJob::work(ThreadScratch& scratch) {
    PixelKeys keys;
    std::vector<PathVertex> rec;
    const int W = scene_.camera.width;
    int x0, y0, x1, y1;
    while (next_tile(x0, y0, x1, y1)) {
        for (int y = y0; y < y1 && !cancelled(); ++y)
            for (int x = x0; x < x1; ++x)
                if (!st_.active || st_.active[uint64_t(y) * W + x]) sample_pixel(x, y, scratch, keys, rec);
        tile_done();
    }
}

void centre_aovs(const Scene& s, float* dp, float* np_, int32_t* op, float* albedo,
                 float* feature_normal) {
    const Camera& c = s.camera;
    Camera pin = c;
    pin.aperture = 0;
    const MediumStack media = media_at(s, c.position);
    const std::vector<int> mat_of = materials_by_object(s);
    ThreadScratch scratch;
    for (int y = 0; y < c.height; ++y)
        for (int x = 0; x < c.width; ++x) {
            Ray r = pin.generate(x + 0.5, y + 0.5, 0.5, 0.5);
            Hit h;
            size_t i = size_t(y) * c.width + x;
            if (s.intersect(r, kInf, h, scratch)) {
                dp[i] = float(hit_depth(c, h.p, h.t));
                put3(np_ + 3 * i, h.ns);
                op[i] = s.object_of(h);
            } else {
                dp[i] = std::numeric_limits<float>::infinity();
                put3(np_ + 3 * i, {0, 0, 0});
                op[i] = -1;
            }
            if (!albedo) continue;
            Features f = ChainWalk(s, mat_of, scratch).run(r, media);
            put3(albedo + 3 * i, f.albedo);
            put3(feature_normal + 3 * i, f.normal);
        }
}

LENTIS_NAMESPACE_END
