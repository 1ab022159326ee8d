// simd.hpp - two doubles per SSE2 register through GCC/Clang vector
// extensions, for the O(N) loops over SoA source copies (exact blobs and the
// true-field gradient). Without the extensions those loops run scalar.
#pragma once

namespace lentis {

#if defined(__GNUC__) || defined(__clang__)
typedef double v2d __attribute__((vector_size(16)));
// two adjacent (unaligned) doubles
inline v2d load2(const double* a) {
    v2d v;
    __builtin_memcpy(&v, a, sizeof v);
    return v;
}
#endif

}  // namespace lentis
