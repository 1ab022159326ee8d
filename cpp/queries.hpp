// queries.hpp - batch and single-path queries behind lentis's optics checks
// and studies: the closest hits of many rays, and one camera path with the
// record of its vertices; and every other kernel call the bindings make. The
// bindings only convert arrays and call these (compiled with the kernel, in
// its module's instruction set), so that bindings.cpp, compiled once per
// precision for all modules, compiles none of the kernel's inline code.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "integrator.hpp"

LENTIS_NAMESPACE_BEGIN

// Closest hits of n rays, origins o and directions d (xyz interleaved,
// finite; directions normalised here, a zero one misses): t (inf on a miss)
// and object id (-1). Returns how many rays an exact blob gave up on at its
// iteration cap (reported as misses).
long long intersect_rays(const Scene& scene, const double* o, const double* d, size_t n, double* t,
                         int32_t* object);

// The camera path through film point (px, py) for (seed, sample): the same
// sample dimensions as a render (film jitter skipped, lens 2-3), its
// radiance, and its vertices appended to `record`.
Color trace_camera_path(const Scene& scene, Real px, Real py, uint64_t seed, uint32_t sample,
                        std::vector<PathVertex>& record);

// Scene::prepare (the object hierarchy), before any query.
void prepare_scene(Scene& scene);
// The closest hit of one ray (unit direction) with t in (0, inf); false on a miss.
bool intersect_ray(const Scene& scene, const Ray& r, Hit& h);
// The environment radiance along n directions d (xyz interleaved,
// normalised here): rgb interleaved in out; false at the first direction
// that normalises to zero (out then partly written).
bool environment_rays(const Scene& scene, const double* d, size_t n, double* out);
// Adds a blob of `spec` (moved) to the scene's shapes.
void add_blob(Scene& scene, blob_model::Spec&& spec, int material, int object_id);
// Blob `blob`'s field by its method, in units of its threshold (Blob::field),
// and its true field through the source tree (Blob::far_query).
double blob_field(const Scene& scene, int blob, Vec3 p);
blob_model::Far blob_far_field(const Scene& scene, int blob, Vec3 p, double rel, bool gradient);
// Perlin's noise, and the tutorial's turbulence sum at `freq`, at n points
// (xyz interleaved).
void noise_points(const double* p, size_t n, double* out);
void turbulence_points(const double* p, size_t n, double freq, double* out);

LENTIS_NAMESPACE_END
