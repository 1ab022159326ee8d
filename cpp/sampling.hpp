// sampling.hpp - counter-based random numbers, Owen-scrambled Sobol points and
// the maps from the unit square to lens shapes.
//
// Contract: the value of sample dimension `dim` of sample `index` in pixel
// `pixel` for a render seeded with `seed` is a pure function of those four
// integers. Nothing here has state shared between threads, so a render is
// bit-identical for any thread count or tile order.
#pragma once

#include <array>
#include <cstdint>

#include "math.hpp"

LENTIS_NAMESPACE_BEGIN

// A strong 64-bit mixer (the splitmix64 finaliser).
inline uint64_t mix64(uint64_t x) {
    x ^= x >> 30; x *= 0xbf58476d1ce4e5b9ULL;
    x ^= x >> 27; x *= 0x94d049bb133111ebULL;
    x ^= x >> 31;
    return x;
}

inline uint64_t hash4(uint64_t a, uint64_t b, uint64_t c, uint64_t d) {
    uint64_t h = mix64(a + 0x9e3779b97f4a7c15ULL);
    h = mix64(h ^ (b + 0x632be59bd9b4e019ULL));
    h = mix64(h ^ (c + 0x8cb92ba72f3d8dd7ULL));
    return mix64(h ^ (d + 0xd6e8feb86659fd93ULL));
}

// Uniform Real in [0, 1) from the top bits that the precision holds exactly
// (53 in double, 24 in float: a wider integer would round up to 1).
inline Real to_unit(uint64_t h) { return Real(h >> (64 - kMantissa)) * Real(0x1.0p-1 / (uint64_t(1) << (kMantissa - 1))); }
inline Real to_unit32(uint32_t h) {
    if constexpr (kMantissa >= 32) return Real(h) * Real(0x1.0p-32);
    else return Real(h >> (32 - kMantissa)) * Real(0x1.0p-1 / (uint32_t(1) << (kMantissa - 1)));
}

// Bit reversal: a byte swap, then the bits within each byte (three steps).
inline uint32_t reverse_bits(uint32_t x) {
    x = __builtin_bswap32(x);
    x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
    x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
    return ((x >> 4) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4);
}

// The hash of Burley's scramble, applied to a bit-reversed value.
inline uint32_t owen_hash_reversed(uint32_t x, uint32_t seed) {
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}

// Nested uniform (Owen) scrambling of a 32-bit fixed-point value, using the
// hash-based permutation of Burley, "Practical Hash-based Owen Scrambling",
// JCGT 2020.
inline uint32_t owen_scramble(uint32_t x, uint32_t seed) {
    return reverse_bits(owen_hash_reversed(reverse_bits(x), seed));
}

// Direction numbers of the first four Sobol dimensions (Joe and Kuo), built at
// compile time. Constant data, shared read-only by all threads.
struct SobolMatrices {
    uint32_t v[4][32];
    constexpr SobolMatrices() : v() {
        // dimension 0: van der Corput
        for (int i = 0; i < 32; ++i) v[0][i] = 1u << (31 - i);
        // dimensions 1..3: degree s, polynomial coefficients a, initial m
        const int s[3] = {1, 2, 3};
        const int a[3] = {0, 1, 1};
        const uint32_t m0[3][3] = {{1, 0, 0}, {1, 3, 0}, {1, 3, 1}};
        for (int d = 0; d < 3; ++d) {
            uint32_t m[32] = {};
            for (int k = 0; k < s[d]; ++k) m[k] = m0[d][k];
            for (int k = s[d]; k < 32; ++k) {
                uint32_t mk = m[k - s[d]] ^ (m[k - s[d]] << s[d]);
                for (int j = 1; j < s[d]; ++j)
                    if ((a[d] >> (s[d] - 1 - j)) & 1) mk ^= m[k - j] << j;
                m[k] = mk;
            }
            for (int k = 0; k < 32; ++k) v[d + 1][k] = m[k] << (31 - k);
        }
    }
};
inline constexpr SobolMatrices kSobol{};

// The same matrices as byte tables: table[dim][byte k][value] is the XOR of
// the direction numbers selected by `value` in byte k of the index, stored
// bit-reversed (the order Owen scrambling works in), so a point costs four
// lookups instead of a loop over 32 bits and one reversal less (16 KiB,
// built at compile time, read-only).
struct SobolTables {
    uint32_t t[4][4][256];
    constexpr SobolTables() : t() {
        for (int d = 0; d < 4; ++d)
            for (int k = 0; k < 4; ++k)
                for (int v = 0; v < 256; ++v) {
                    uint32_t x = 0;
                    for (int b = 0; b < 8; ++b)
                        if ((v >> b) & 1) x ^= kSobol.v[d][8 * k + b];
                    uint32_t rev = 0;
                    for (int b = 0; b < 32; ++b) rev |= ((x >> b) & 1u) << (31 - b);
                    t[d][k][v] = rev;
                }
    }
};
inline constexpr SobolTables kSobolTables{};

constexpr bool sobol_dim0_is_identity() {
    for (int k = 0; k < 4; ++k)
        for (uint32_t v = 0; v < 256; ++v)
            if (kSobolTables.t[0][k][v] != v << (8 * k)) return false;
    return true;
}
static_assert(sobol_dim0_is_identity(), "sobol_reversed() skips the lookups of dimension 0");

// Sobol point `index` of dimension `dim`, bit-reversed. Dimension 0 is van
// der Corput's radical inverse, the index bit-reversed, so reversed it is the
// index itself (its table rows are v << 8k): no lookups.
inline uint32_t sobol_reversed(uint32_t index, int dim) {
    if (dim == 0) return index;
    const auto& t = kSobolTables.t[dim];
    return t[0][index & 255] ^ t[1][(index >> 8) & 255] ^ t[2][(index >> 16) & 255] ^ t[3][index >> 24];
}

enum class SamplerKind : int { Sobol = 0, Random = 1 };

// The keys of one group of four Sobol dimensions in one pixel: the seed of
// the sample-order shuffle and the four value scrambles.
struct SobolGroupKey {
    uint32_t shuffle = 0;
    uint32_t scramble[4] = {0, 0, 0, 0};
};

inline SobolGroupKey sobol_group_key(uint64_t seed, uint64_t pixel, uint32_t group) {
    uint64_t h = hash4(seed, pixel, group, 0x5eedULL);
    uint64_t h2 = mix64(h ^ 0xabcdULL);
    SobolGroupKey k;
    k.shuffle = uint32_t(h);
    k.scramble[0] = uint32_t(h >> 32); k.scramble[1] = uint32_t(h2);
    k.scramble[2] = uint32_t(h2 >> 32); k.scramble[3] = uint32_t(mix64(h2));
    return k;
}

// The group keys of one pixel, which do not depend on the sample index:
// computed on first use and shared by all the pixel's samples (a per-thread
// object, reset for each pixel).
class PixelKeys {
public:
    static constexpr uint32_t kGroups = 16;  // dimensions 0..63 (30 path vertices)
    void reset(uint64_t seed, uint64_t pixel) { seed_ = seed; pixel_ = pixel; valid_ = 0; }
    // the key of any group (those past kGroups computed, not cached)
    SobolGroupKey get(uint32_t group) {
        if (group >= kGroups) return sobol_group_key(seed_, pixel_, group);
        if (!((valid_ >> group) & 1u)) { keys_[group] = sobol_group_key(seed_, pixel_, group); valid_ |= 1u << group; }
        return keys_[group];
    }
private:
    uint64_t seed_ = 0, pixel_ = 0;
    uint32_t valid_ = 0;
    SobolGroupKey keys_[kGroups];
};

// Component comp (0-3) of a Sobol group's point for the sample whose index
// the group's key has shuffled: in [0, 1) (to_unit32: its top bits that a Real holds).
inline Real sobol_value(uint32_t shuffled, uint32_t comp, const SobolGroupKey& key) {
    return to_unit32(reverse_bits(owen_hash_reversed(sobol_reversed(shuffled, int(comp)), key.scramble[comp])));
}

// Per-(pixel, sample) view of the sample stream. Dimensions are consumed in a
// fixed order: 0-1 film position, 2-3 lens, then 2 per path vertex (branch
// choice and Russian roulette).
//
// Sobol: Owen-scrambled Sobol in groups of four dimensions (Burley 2020):
// each group shuffles the sample order with its own per-pixel seed, which
// decorrelates film, lens and roulette dimensions. Random: a hash of (seed,
// pixel, index, dimension).
class Sampler {
public:
    // `keys` (optional) caches the pixel's group keys across its samples.
    Sampler(SamplerKind kind, uint64_t seed, uint64_t pixel, uint32_t index, PixelKeys* keys = nullptr)
        : kind_(kind), seed_(seed), pixel_(pixel), index_(index), keys_(keys) {}

    inline __attribute__((always_inline)) Real get() {
        uint32_t dim = dim_++;
        if (kind_ == SamplerKind::Random) return to_unit(hash4(seed_, pixel_, index_, dim));
        uint32_t group = dim >> 2, comp = dim & 3;
        if (group != cached_group_) enter_group(group);
        return sobol_value(shuffled_, comp, key_);
    }

    // Skips n dimensions (a sample the caller does not need, such as the lens
    // of a pinhole camera): the later dimensions keep their values.
    void skip(uint32_t n) { dim_ += n; }

private:
    __attribute__((noinline)) void enter_group(uint32_t group) {
        key_ = keys_ ? keys_->get(group) : sobol_group_key(seed_, pixel_, group);
        shuffled_ = owen_scramble(index_, key_.shuffle);
        cached_group_ = group;
    }

    SamplerKind kind_;
    uint64_t seed_, pixel_;
    uint32_t index_;
    PixelKeys* keys_;
    uint32_t dim_ = 0;
    uint32_t cached_group_ = 0xffffffffu;
    uint32_t shuffled_ = 0;
    SobolGroupKey key_;
};

// Uniform point on the unit disk, concentric map (Shirley and Chiu). T is
// Real or vreal (simd.hpp): lane by lane the same values.
template <class T>
inline void sample_disk(T u0, T u1, T& x, T& y) {
    T a = Real(2.0) * u0 - Real(1.0), b = Real(2.0) * u1 - Real(1.0);
    // angle phi = (pi/4)(b/a), or pi/2 - (pi/4)(a/b) with cos and sin swapped
    auto wide = vfabs(a) > vfabs(b);
    T s, c;
    sincos_quarter((kPi / 4) * vsel(wide, b / a, a / b), s, c);
    auto centre = (a == bc<T>(0)) & (b == bc<T>(0));
    x = vsel(centre, bc<T>(0), vsel(wide, a * c, b * s));
    y = vsel(centre, bc<T>(0), vsel(wide, a * s, b * c));
}

// Uniform point in the regular polygon with `blades` vertices on the unit
// circle, the first at angle `rotation` (radians) from the +right axis.
inline void sample_polygon(Real u0, Real u1, int blades, Real rotation, Real& x, Real& y) {
    Real fk = u0 * blades;
    int k = std::min(int(fk), blades - 1);
    Real v = fk - k;  // remapped to [0, 1)
    Real a0 = rotation + 2 * kPi * k / blades, a1 = rotation + 2 * kPi * (k + 1) / blades;
    // uniform in the triangle (0, p0, p1)
    Real su = std::sqrt(v);
    Real b0 = su * (1 - u1), b1 = su * u1;
    x = b0 * std::cos(a0) + b1 * std::cos(a1);
    y = b0 * std::sin(a0) + b1 * std::sin(a1);
}

LENTIS_NAMESPACE_END
