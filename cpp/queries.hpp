// queries.hpp - batch and single-path queries behind lentis's optics checks
// and studies: the closest hits of many rays, and one camera path with the
// record of its vertices. The bindings only convert arrays.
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

LENTIS_NAMESPACE_END
