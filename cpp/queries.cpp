#include "queries.hpp"

LENTIS_NAMESPACE_BEGIN

long long intersect_rays(const Scene& scene, const double* o, const double* d, size_t n, double* t,
                         int32_t* object) {
    ThreadScratch scratch;
    for (size_t i = 0; i < n; ++i) {
        auto at = [](const double* a) { return Vec3{Real(a[0]), Real(a[1]), Real(a[2])}; };
        Ray r{at(o + 3 * i), normalize(at(d + 3 * i))};
        Hit h;
        bool hit = length_sq(r.d) > 0 && scene.intersect(r, kInf, h, scratch);
        t[i] = hit ? h.t : kInf;
        object[i] = hit ? scene.object_of(h) : -1;
    }
    return scratch.unresolved();
}

void prepare_scene(Scene& scene) { scene.prepare(); }

bool intersect_ray(const Scene& scene, const Ray& r, Hit& h) {
    ThreadScratch scratch;
    return scene.intersect(r, kInf, h, scratch);
}

bool environment_rays(const Scene& scene, const double* d, size_t n, double* out) {
    for (size_t i = 0; i < n; ++i) {
        const Vec3 u = normalize(Vec3{Real(d[3 * i]), Real(d[3 * i + 1]), Real(d[3 * i + 2])});
        if (length_sq(u) == 0) return false;
        const Color c = scene.env.eval(u);
        out[3 * i] = c.x; out[3 * i + 1] = c.y; out[3 * i + 2] = c.z;
    }
    return true;
}

void add_blob(Scene& scene, blob_model::Spec&& spec, int material, int object_id) {
    scene.shapes.blobs.emplace_back(std::move(spec), material, object_id);  // (the Blob frees spec before preparing)
}

double blob_field(const Scene& scene, int blob, Vec3 p) { return scene.shapes.blobs[blob].field(p); }

blob_model::Far blob_far_field(const Scene& scene, int blob, Vec3 p, double rel, bool gradient) {
    return scene.shapes.blobs[blob].far_query(p, rel, gradient);
}

void noise_points(const double* p, size_t n, double* out) {
    for (size_t i = 0; i < n; ++i) out[i] = perlin_noise(Real(p[3 * i]), Real(p[3 * i + 1]), Real(p[3 * i + 2]));
}

void turbulence_points(const double* p, size_t n, double freq, double* out) {
    for (size_t i = 0; i < n; ++i) out[i] = turbulence(Vec3{Real(p[3 * i]), Real(p[3 * i + 1]), Real(p[3 * i + 2])}, Real(freq));
}

Color trace_camera_path(const Scene& scene, Real px, Real py, uint64_t seed, uint32_t sample,
                        std::vector<PathVertex>& record) {
    const Camera& c = scene.camera;
    const uint64_t pixel = uint64_t(py) * uint64_t(c.width) + uint64_t(px);
    Sampler sampler(scene.options.sampler, seed, pixel, sample);
    const CameraSample<Real> cs = camera_sample(sampler, c.uses_lens());  // (its film point is given)
    Ray r = c.generate(px, py, cs.lens_u, cs.lens_v);
    ThreadScratch scratch;
    return trace(scene, r, sampler, scratch, media_at(scene, c.position), &record);
}

LENTIS_NAMESPACE_END
