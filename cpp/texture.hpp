// texture.hpp - Perlin's improved gradient noise and the tutorial's
// procedural textures (turbulence, marble) and noise bump.
#pragma once

#include <array>
#include <cstdint>

#include "math.hpp"

namespace lentis {

// A fixed permutation of 0..255 (Fisher-Yates driven by a 64-bit LCG),
// built at compile time: read-only data shared by all threads.
struct PerlinTable {
    uint8_t p[512];
    constexpr PerlinTable() : p() {
        uint8_t perm[256] = {};
        for (int i = 0; i < 256; ++i) perm[i] = uint8_t(i);
        uint64_t state = 0x853c49e6748fea9bULL;
        for (int i = 255; i > 0; --i) {
            state = state * 6364136223846793005ULL + 1442695040888963407ULL;
            int j = int((state >> 33) % uint64_t(i + 1));
            uint8_t tmp = perm[i]; perm[i] = perm[j]; perm[j] = tmp;
        }
        for (int i = 0; i < 512; ++i) p[i] = perm[i & 255];
    }
};
inline constexpr PerlinTable kPerlin{};

inline double noise_fade(double t) { return t * t * t * (t * (t * 6 - 15) + 10); }
inline double noise_lerp(double t, double a, double b) { return a + t * (b - a); }
// Perlin's gradient choice, h = hash & 15: u = h < 8 ? x : y, v = h < 4 ? y :
// (h == 12 || h == 14 ? x : z), value (h & 1 ? -u : u) + (h & 2 ? -v : v),
// tabulated as coefficients in {-1, 0, 1} of (x, y, z): the same values (the
// products are exact and adding 0 changes nothing but a zero's sign) without
// the four data-dependent branches, which mispredicted on every other call.
struct NoiseGradients {
    double g[16][3];
    constexpr NoiseGradients() : g() {
        for (int h = 0; h < 16; ++h) {
            int u = h < 8 ? 0 : 1, v = h < 4 ? 1 : (h == 12 || h == 14 ? 0 : 2);
            g[h][u] += (h & 1) ? -1 : 1;
            g[h][v] += (h & 2) ? -1 : 1;
        }
    }
};
inline constexpr NoiseGradients kNoiseGradients{};

inline double noise_grad(int hash, double x, double y, double z) {
    const double* c = kNoiseGradients.g[hash & 15];
    return c[0] * x + c[1] * y + c[2] * z;
}

// The lattice cell index floor(x) mod 256 of an integral f = fast_floor(x).
// Below 2^52 by integer truncation (without SSE4.1, floor and fmod are libm
// calls, and a turbulence texture makes 36 of each per shading point);
// beyond, and for non-finite f, through fmod, which stays well defined.
inline int lattice_wrap(double f) {
    if (std::fabs(f) < 0x1p52) return int(int64_t(f) & 255);  // two's complement: mod 256
    return int(int64_t(std::fmod(f, 256.0) + 256.0) & 255);
}

// Improved noise (Perlin 2002), values in about [-1, 1], zero on the lattice.
inline double perlin_noise(double x, double y, double z) {
    double fx = fast_floor(x), fy = fast_floor(y), fz = fast_floor(z);
    int X = lattice_wrap(fx), Y = lattice_wrap(fy), Z = lattice_wrap(fz);
    x -= fx; y -= fy; z -= fz;
    double u = noise_fade(x), v = noise_fade(y), w = noise_fade(z);
    const uint8_t* p = kPerlin.p;
    int A = p[X] + Y, AA = p[A] + Z, AB = p[A + 1] + Z;
    int B = p[X + 1] + Y, BA = p[B] + Z, BB = p[B + 1] + Z;
    return noise_lerp(w,
        noise_lerp(v, noise_lerp(u, noise_grad(p[AA], x, y, z), noise_grad(p[BA], x - 1, y, z)),
                      noise_lerp(u, noise_grad(p[AB], x, y - 1, z), noise_grad(p[BB], x - 1, y - 1, z))),
        noise_lerp(v, noise_lerp(u, noise_grad(p[AA + 1], x, y, z - 1), noise_grad(p[BA + 1], x - 1, y, z - 1)),
                      noise_lerp(u, noise_grad(p[AB + 1], x, y - 1, z - 1), noise_grad(p[BB + 1], x - 1, y - 1, z - 1))));
}

enum class TextureKind : int { None = 0, Turbulence = 1, Marble = 2 };

// The tutorial's turbulence sum: sum over levels 1..9 of |noise(level f p)| / level.
inline double turbulence(Vec3 p, double freq) {
    double c = 0;
    for (int level = 1; level < 10; ++level) {
        double s = level * freq;
        c += std::fabs(perlin_noise(s * p.x, s * p.y, s * p.z)) / level;
    }
    return c;
}

// Blend weight of the first colour, in [0, 1].
inline double texture_weight(TextureKind kind, Vec3 p, double freq) {
    double c = turbulence(p, freq);
    if (kind == TextureKind::Marble) c = 0.5 * std::sin((p.x + p.y) * freq + c) + 0.5;
    return std::min(1.0, std::max(0.0, c));
}

// The tutorial's bump: n' = normalize((1 - b) n + b noise3(f p)).
inline Vec3 bump_normal(Vec3 n, Vec3 p, double bump, double freq) {
    Vec3 q = freq * p;
    Vec3 nv{perlin_noise(q.x, q.y, q.z), perlin_noise(q.y, q.z, q.x), perlin_noise(q.z, q.x, q.y)};
    Vec3 b = normalize((1 - bump) * n + bump * nv);
    return length_sq(b) > 0 ? b : n;
}

}  // namespace lentis
