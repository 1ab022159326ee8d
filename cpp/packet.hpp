// packet.hpp - the camera paths of a pixel's samples, kLanes at a time, in lockstep.
//
// The first stage of the batched kernel: the paths of a pixel's consecutive
// samples share every stage of a vertex, so the stages whose arithmetic is
// the same for every lane run in vector lanes (simd.hpp: kLanes, the
// instruction set's register: four to sixteen floats, four or eight doubles):
//   * the camera rays (pinhole, round thin lens) and every sample dimension
//     (the Sobol sampler's group key is the pixel's: one per packet);
//   * the closest hits against spheres and planes and their surface data
//     (Scene::fill_hit), when the scene has only those and few enough
//     bounded ones that Scene::intersect tests them in list order (so ties
//     resolve alike); otherwise each lane asks Scene::intersect (the object
//     tree, blobs);
//   * the environment lookups of the paths that escape (every kind:
//     environment.hpp's eval_n), one for the whole packet once its paths
//     have ended;
//   * every vertex, through the events that one path uses too, written
//     once over the lane type (integrator.hpp, shapes/sphere.hpp): the
//     surface's side, the specular vertex (the roulette, Fresnel
//     reflectance, the mirror and refracted rays with their offsets,
//     Russian roulette), and local shading with its shadow rays.
// What stays lane by lane: a lane's media stack (absorption, the indices of
// refraction, refraction in and out), its material's textures and bump,
// touches, Phong's power, and the queries the lanes cannot answer together
// (the object tree, blobs, transmissive shadows). advance() of
// integrator.hpp is the same vertex for one path at a time. Every lane
// computes what trace() computes, event for event, so a packet's radiance
// is trace()'s: to the bit in a module that does not fuse multiply-adds,
// within rounding in one that does (the compiler fuses the lane code and
// the scalar code apart: tests/test_packet.py), and the pixel sums its
// lanes in sample order.
#pragma once

#include "integrator.hpp"

LENTIS_NAMESPACE_BEGIN

// Whether this build traces packets (packet.cpp: modules with at least four
// lanes a vector; the others trace one path at a time).
bool packets_built();
// The paths a packet holds: the kernel's vector lanes (1 without packets).
int packet_lanes();

// Radiance of samples s0 .. s0 + n - 1 (n <= kLanes) of pixel (x, y) for
// `seed`, each the path of render.hpp's camera_ray() and trace() from the
// media `start`; `keys` are the pixel's (reset for it).
void trace_packet(const Scene& scene, int x, int y, uint32_t s0, int n, uint64_t seed, PixelKeys& keys,
                  ThreadScratch& scratch, const MediumStack& start, Color* out);

LENTIS_NAMESPACE_END
