// layout.hpp - a fingerprint of the layout of the kernel's types, for the
// modules whose bindings and kernel are compiled with different flags.
//
// bindings.cpp is compiled once per precision for the baseline instruction
// set and linked into every module of that precision, whose kernel may be
// compiled for a wider one (CMakeLists.txt). The two halves then share the
// kernel's types, and must agree on their layout: nothing in them may change
// size or alignment with -march (a vector-extension member would: GCC aligns
// a 64-byte vector to 16 bytes under SSE2 and to 64 under AVX-512). The sizes
// and alignments of the types the bindings create, fill or read, folded into
// one number, are computed in both halves; bind_kernel() refuses to load a
// module where they differ (an ImportError, not a wrong image).
#pragma once

#include <cstdint>

#include "aovs.hpp"
#include "queries.hpp"
#include "render.hpp"

LENTIS_NAMESPACE_BEGIN

namespace layout_detail {
template <class... T>
constexpr uint64_t fold() {
    uint64_t h = 1469598103934665603ull;  // FNV-1a over (size, alignment) pairs
    for (uint64_t v : {uint64_t(sizeof(T))..., uint64_t(alignof(T))...}) h = (h ^ v) * 1099511628211ull;
    return h;
}
}  // namespace layout_detail

constexpr uint64_t layout_fingerprint() {
    return layout_detail::fold<Scene, Shapes, Options, Camera, Environment, Material, PointLight, Sphere, Plane,
                               Blob, blob_model::Spec, Hit, Ray, PathVertex, MediumStack, ThreadScratch,
                               PassSettings, RenderJob, AovSettings, AovJob, PixelKeys, SobolTables>();
}

// layout_fingerprint() as the kernel's translation units compute it (render.cpp).
uint64_t kernel_layout();

LENTIS_NAMESPACE_END
