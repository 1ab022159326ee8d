#include "queries.hpp"

namespace lentis {

long long intersect_rays(const Scene& scene, const double* o, const double* d, size_t n, double* t,
                         int32_t* object) {
    ThreadScratch scratch;
    for (size_t i = 0; i < n; ++i) {
        Ray r{{o[3 * i], o[3 * i + 1], o[3 * i + 2]}, normalize(Vec3{d[3 * i], d[3 * i + 1], d[3 * i + 2]})};
        Hit h;
        bool hit = length_sq(r.d) > 0 && scene.intersect(r, kInf, h, scratch);
        t[i] = hit ? h.t : kInf;
        object[i] = hit ? scene.object_of(h) : -1;
    }
    return scratch.blob.unresolved;
}

Color trace_camera_path(const Scene& scene, double px, double py, uint64_t seed, uint32_t sample,
                        std::vector<PathVertex>& record) {
    const Camera& c = scene.camera;
    const uint64_t pixel = uint64_t(py) * uint64_t(c.width) + uint64_t(px);
    Sampler sampler(scene.options.sampler, seed, pixel, sample);
    sampler.skip(2);  // the film jitter: the film point is given
    double lu = sampler.get(), lv = sampler.get();
    Ray r = c.generate(px, py, lu, lv);
    ThreadScratch scratch;
    return trace(scene, r, sampler, scratch, media_at(scene, c.position), &record);
}

}  // namespace lentis
