// packet.hpp - up to kLanes camera paths of one pixel traced in lockstep.
//
// The first step of the batched kernel: the paths of a pixel's consecutive
// samples share every stage of a vertex, so the stages whose arithmetic is
// the same for every lane run in vector lanes (simd.hpp: eight doubles, as
// wide as the instruction set allows):
//   * closest hit against the scene's spheres and planes, tested in the
//     order of Scene::intersect (bounded list, then unbounded);
//   * the lat-long and constant environments of the paths that escape.
// The rest of a vertex (absorption, the surface roulette, local shading,
// Russian roulette) is advance() of integrator.hpp, lane by lane. Every
// lane computes what trace() computes, operation for operation, so a
// packet's radiance is trace()'s to the bit (tests/test_packet.py), and the
// pixel sums its lanes in sample order.
//
// Scenes with blobs or with more bounded objects than Scene::kDirect (whose
// closest hits go through the object tree) are traced by trace().
#pragma once

#include "integrator.hpp"

namespace lentis {

// Whether this build traces packets at all (packet.cpp: modules with at
// least four doubles a vector instruction), and whether trace_packet() may
// trace this scene's camera paths.
bool packets_built();
bool packet_eligible(const Scene& scene);

// Radiance of samples s0 .. s0 + n - 1 (n <= kLanes) of pixel (x, y) for
// `seed`, each the path of render.hpp's camera_ray() and trace() from the
// media `start`; `keys` are the pixel's (reset for it).
void trace_packet(const Scene& scene, int x, int y, uint32_t s0, int n, uint64_t seed, PixelKeys& keys,
                  ThreadScratch& scratch, const MediumStack& start, Color* out);

}  // namespace lentis
