// simd.hpp - eight doubles as one value, through GCC/Clang vector
// extensions, for the O(N) loops over SoA source copies (exact blobs and the
// true-field gradient).
//
// The width is fixed at eight whatever the instruction set: the compiler
// lowers one vreal operation to four SSE2, two AVX2 or one AVX-512 instruction,
// so each per-ISA module (CMakeLists.txt) runs the same loop at its own speed
// and, summing lane j over the elements j, j + 8, ... in the same order and
// the lanes in the same tree (hsum), gets the same bits. Without the
// extensions those loops run scalar.
#pragma once

#include <cstring>

#if defined(__SSE2__)
#include <immintrin.h>
#endif

namespace lentis {

#if defined(__GNUC__) || defined(__clang__)
#define LENTIS_VECTOR_EXT 1
constexpr int kLanes = 8;
typedef double vreal __attribute__((vector_size(8 * sizeof(double))));
// eight adjacent (unaligned) doubles
inline vreal load_n(const double* a) {
    vreal v;
    __builtin_memcpy(&v, a, sizeof v);
    return v;
}
inline vreal splat_n(double x) { return vreal{x, x, x, x, x, x, x, x}; }
// the lanes' sum, in a fixed tree
inline double hsum(vreal v) {
    return ((v[0] + v[1]) + (v[2] + v[3])) + ((v[4] + v[5]) + (v[6] + v[7]));
}

// Lane masks: a comparison of two vreal gives all ones (true) or zero per
// lane, and m ? a : b selects lane by lane. Each helper below gives in every
// lane exactly what its scalar namesake gives.
typedef decltype(vreal{} < vreal{}) vmask;  // 64-bit integer lanes (GCC's choice of type)

inline vreal sqrt_n(vreal x) {
#if defined(__AVX512F__)
    return (vreal)_mm512_sqrt_pd((__m512d)x);
#elif defined(__AVX__)
    __m256d h[2];
    std::memcpy(h, &x, sizeof x);
    h[0] = _mm256_sqrt_pd(h[0]); h[1] = _mm256_sqrt_pd(h[1]);
    std::memcpy(&x, h, sizeof x);
    return x;
#elif defined(__SSE2__)
    __m128d h[4];
    std::memcpy(h, &x, sizeof x);
    for (auto& q : h) q = _mm_sqrt_pd(q);
    std::memcpy(&x, h, sizeof x);
    return x;
#else
    for (int i = 0; i < kLanes; ++i) x[i] = __builtin_sqrt(x[i]);
    return x;
#endif
}
inline vreal fabs_n(vreal x) { return (vreal)((vmask)x & ~(vmask)splat_n(-0.0)); }
// std::copysign(x, y)
inline vreal copysign_n(vreal x, vreal y) {
    const vmask sign = (vmask)splat_n(-0.0);
    return (vreal)(((vmask)x & ~sign) | ((vmask)y & sign));
}
// std::max(a, b) and std::min(a, b) (their order, NaN and signed zeros)
inline vreal max_n(vreal a, vreal b) { return a < b ? b : a; }
inline vreal min_n(vreal a, vreal b) { return b < a ? b : a; }
// whether any lane of a mask is set
inline bool any_n(vmask m) {
    long long a = 0;
    for (int i = 0; i < kLanes; ++i) a |= m[i];
    return a != 0;
}
// fast_floor (math.hpp) for |x| < 2^52
inline vreal floor_n_small(vreal x) {
    vreal t = __builtin_convertvector(__builtin_convertvector(x, vmask), vreal);
    return t > x ? t - 1.0 : t;
}
#endif

}  // namespace lentis
