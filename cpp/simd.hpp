// simd.hpp - Reals as one value through GCC/Clang vector extensions, at two
// widths:
// - vreal, the instruction set's own register (kLanes: 16 bytes for SSE2 and
//   the baseline elsewhere, 32 for AVX2, 64 for AVX-512): the packet
//   tracer's lanes (packet.hpp), one path a lane. Each lane computes what the
//   scalar code computes, so the width changes speed, not bits.
// - vsum, 64 bytes whatever the instruction set (kSumLanes): the O(N) loops
//   over SoA source copies (exact blobs and the true-field gradient). The
//   compiler lowers one vsum operation to four SSE2, two AVX2 or one AVX-512
//   instruction, so every module of one precision sums lane j over the
//   elements j, j + kSumLanes, ... in the same order and the lanes in the
//   same tree (hsum): the same bits in the modules that fuse multiply-adds
//   alike (CMakeLists.txt), whatever their width.
// Without the extensions those loops run scalar.
#pragma once

#include <cstring>

#include "real.hpp"

#if defined(__SSE2__)
#include <immintrin.h>
#endif

LENTIS_NAMESPACE_BEGIN

#if defined(__GNUC__) || defined(__clang__)
#define LENTIS_VECTOR_EXT 1
#if defined(__AVX512F__)
#define LENTIS_VECTOR_BYTES 64
#elif defined(__AVX__)
#define LENTIS_VECTOR_BYTES 32
#else
#define LENTIS_VECTOR_BYTES 16
#endif
constexpr int kLanes = LENTIS_VECTOR_BYTES / sizeof(Real);
typedef Real vreal __attribute__((vector_size(LENTIS_VECTOR_BYTES)));
constexpr int kSumLanes = 64 / sizeof(Real);
typedef Real vsum __attribute__((vector_size(64)));
// the lanes of V: kLanes for vreal, kSumLanes for vsum
template <class V>
constexpr int lanes_of = sizeof(V) / sizeof(Real);
// lanes_of<V> adjacent (unaligned) Reals
template <class V = vreal>
inline V load_n(const Real* a) {
    V v;
    __builtin_memcpy(&v, a, sizeof v);
    return v;
}
template <class V = vreal>
inline V splat_n(Real x) {
    V v;
    for (int i = 0; i < lanes_of<V>; ++i) v[i] = x;  // (one broadcast; x + {} would turn -0 into +0)
    return v;
}
// the lanes' sum, in a fixed tree: adjacent pairs, then pairs of pairs
// (for eight lanes ((v0 + v1) + (v2 + v3)) + ((v4 + v5) + (v6 + v7)))
template <class V>
inline Real hsum(V v) {
    constexpr int n = lanes_of<V>;
    Real s[n];
    for (int i = 0; i < n; ++i) s[i] = v[i];
    for (int w = n / 2; w >= 1; w /= 2)
        for (int i = 0; i < w; ++i) s[i] = s[2 * i] + s[2 * i + 1];
    return s[0];
}

// Lane masks: a comparison of two vreal gives all ones (true) or zero per
// lane, and m ? a : b selects lane by lane. Each helper below gives in every
// lane exactly what its scalar namesake gives.
typedef decltype(vreal{} < vreal{}) vmask;  // integer lanes as wide as Real's (GCC's choice of type)

// the square root in the widest instruction (correctly rounded, as std::sqrt)
template <class V, class F>
inline vreal sqrt_parts(vreal x, F f) {
    V h[sizeof(vreal) / sizeof(V)];
    std::memcpy(h, &x, sizeof x);
    for (auto& q : h) q = f(q);
    std::memcpy(&x, h, sizeof x);
    return x;
}
inline vreal sqrt_n(vreal x) {
#if defined(__AVX512F__)
    if constexpr (kDouble) return (vreal)_mm512_sqrt_pd((__m512d)x);
    else return (vreal)_mm512_sqrt_ps((__m512)x);
#elif defined(__AVX__)
    if constexpr (kDouble) return sqrt_parts<__m256d>(x, [](__m256d q) { return _mm256_sqrt_pd(q); });
    else return sqrt_parts<__m256>(x, [](__m256 q) { return _mm256_sqrt_ps(q); });
#elif defined(__SSE2__)
    if constexpr (kDouble) return sqrt_parts<__m128d>(x, [](__m128d q) { return _mm_sqrt_pd(q); });
    else return sqrt_parts<__m128>(x, [](__m128 q) { return _mm_sqrt_ps(q); });
#else
    for (int i = 0; i < kLanes; ++i) x[i] = __builtin_sqrt(x[i]);
    return x;
#endif
}
inline vreal fabs_n(vreal x) { return (vreal)((vmask)x & ~(vmask)splat_n(Real(-0.0))); }
// std::copysign(x, y)
inline vreal copysign_n(vreal x, vreal y) {
    const vmask sign = (vmask)splat_n(Real(-0.0));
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
// fast_floor (math.hpp) for |x| below 2^52 (double) or 2^31 (float: the
// integer lanes are 32 bits)
inline vreal floor_n_small(vreal x) {
    vreal t = __builtin_convertvector(__builtin_convertvector(x, vmask), vreal);
    return t > x ? t - 1.0 : t;
}
#endif

LENTIS_NAMESPACE_END
