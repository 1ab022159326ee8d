// simd.hpp - eight doubles as one value, through GCC/Clang vector
// extensions, for the O(N) loops over SoA source copies (exact blobs and the
// true-field gradient).
//
// The width is fixed at eight whatever the instruction set: the compiler
// lowers one v8d operation to four SSE2, two AVX2 or one AVX-512 instruction,
// so each per-ISA module (CMakeLists.txt) runs the same loop at its own speed
// and, summing lane j over the elements j, j + 8, ... in the same order and
// the lanes in the same tree (hsum), gets the same bits. Without the
// extensions those loops run scalar.
#pragma once

namespace lentis {

#if defined(__GNUC__) || defined(__clang__)
#define LENTIS_VECTOR_EXT 1
constexpr int kLanes = 8;
typedef double v8d __attribute__((vector_size(8 * sizeof(double))));
// eight adjacent (unaligned) doubles
inline v8d load8(const double* a) {
    v8d v;
    __builtin_memcpy(&v, a, sizeof v);
    return v;
}
inline v8d splat8(double x) { return v8d{x, x, x, x, x, x, x, x}; }
// the lanes' sum, in a fixed tree
inline double hsum(v8d v) {
    return ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]));
}
#endif

}  // namespace lentis
