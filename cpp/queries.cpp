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
