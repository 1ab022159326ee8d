// texture.hpp - Perlin's improved gradient noise and the tutorial's
// procedural textures (turbulence, marble) and noise bump.
#pragma once

#include <array>
#include <type_traits>
#include <cstdint>

#include "math.hpp"

LENTIS_NAMESPACE_BEGIN

// Ken Perlin's permutation of 0..255 from his reference implementation of
// improved noise (2002), repeated once so that p[p[X] + Y + 1] needs no mask.
struct PerlinTable {
    uint8_t p[512];
    constexpr PerlinTable() : p() {
        constexpr uint8_t perm[256] = {
            151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30, 69, 142,
            8, 99, 37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94, 252, 219, 203, 117,
            35, 11, 32, 57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171, 168, 68, 175, 74, 165, 71,
            134, 139, 48, 27, 166, 77, 146, 158, 231, 83, 111, 229, 122, 60, 211, 133, 230, 220, 105, 92, 41,
            55, 46, 245, 40, 244, 102, 143, 54, 65, 25, 63, 161, 1, 216, 80, 73, 209, 76, 132, 187, 208, 89,
            18, 169, 200, 196, 135, 130, 116, 188, 159, 86, 164, 100, 109, 198, 173, 186, 3, 64, 52, 217, 226,
            250, 124, 123, 5, 202, 38, 147, 118, 126, 255, 82, 85, 212, 207, 206, 59, 227, 47, 16, 58, 17, 182,
            189, 28, 42, 223, 183, 170, 213, 119, 248, 152, 2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43,
            172, 9, 129, 22, 39, 253, 19, 98, 108, 110, 79, 113, 224, 232, 178, 185, 112, 104, 218, 246, 97,
            228, 251, 34, 242, 193, 238, 210, 144, 12, 191, 179, 162, 241, 81, 51, 145, 235, 249, 14, 239,
            107, 49, 192, 214, 31, 181, 199, 106, 157, 184, 84, 204, 176, 115, 121, 50, 45, 127, 4, 150, 254,
            138, 236, 205, 93, 222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215, 61, 156, 180};
        for (int i = 0; i < 512; ++i) p[i] = perm[i & 255];
    }
};
inline constexpr PerlinTable kPerlin{};

// (templates over Real and vreal: the same operations in every lane)
template <class T> inline T noise_fade(T t) { return t * t * t * (t * (t * Real(6.0) - Real(15.0)) + Real(10.0)); }
template <class T> inline T noise_lerp(T t, T a, T b) { return a + t * (b - a); }
// The gradient of hash h = hash & 15, as in the 2002 paper's listing (and the
// tutorial's copy of it): u = (h < 8 || h == 12 || h == 13) ? x : y,
// v = (h < 4 || h == 12 || h == 13) ? y : z, value (h & 1 ? -u : u) +
// (h & 2 ? -v : v). The twelve cube-edge directions, four of them twice.
// Tabulated as coefficients in {-1, 0, 1} of (x, y, z): the same values (the
// products are exact and adding 0 changes nothing but a zero's sign) without
// data-dependent branches, which mispredicted on every other call.
struct NoiseGradients {
    Real g[16][3];
    constexpr NoiseGradients() : g() {
        for (int h = 0; h < 16; ++h) {
            const bool pair = h == 12 || h == 13;
            int u = (h < 8 || pair) ? 0 : 1, v = (h < 4 || pair) ? 1 : 2;
            g[h][u] += (h & 1) ? -1 : 1;
            g[h][v] += (h & 2) ? -1 : 1;
        }
    }
};
inline constexpr NoiseGradients kNoiseGradients{};

inline Real noise_grad(int hash, Real x, Real y, Real z) {
    const Real* c = kNoiseGradients.g[hash & 15];
    return c[0] * x + c[1] * y + c[2] * z;
}

// The lattice cell index floor(x) mod 256 of an integral f = fast_floor(x).
// Below 2^52 by integer truncation (without SSE4.1, floor and fmod are libm
// calls, and a turbulence texture makes 36 of each per shading point);
// beyond, and for non-finite f, through fmod, which stays well defined.
inline int lattice_wrap(Real f) {
    if (std::fabs(f) < Real(0x1p52)) return int(int64_t(f) & 255);  // two's complement: mod 256
    return int(int64_t(std::fmod(f, 256.0) + 256.0) & 255);
}

// Improved noise (Perlin 2002), values in about [-1, 1], zero on the lattice.
inline Real perlin_noise(Real x, Real y, Real z) {
    Real fx = fast_floor(x), fy = fast_floor(y), fz = fast_floor(z);
    int X = lattice_wrap(fx), Y = lattice_wrap(fy), Z = lattice_wrap(fz);
    x -= fx; y -= fy; z -= fz;
    Real u = noise_fade(x), v = noise_fade(y), w = noise_fade(z);
    const uint8_t* p = kPerlin.p;
    int A = p[X] + Y, AA = p[A] + Z, AB = p[A + 1] + Z;
    int B = p[X + 1] + Y, BA = p[B] + Z, BB = p[B + 1] + Z;
    return noise_lerp(w,
        noise_lerp(v, noise_lerp(u, noise_grad(p[AA], x, y, z), noise_grad(p[BA], x - 1, y, z)),
                      noise_lerp(u, noise_grad(p[AB], x, y - 1, z), noise_grad(p[BB], x - 1, y - 1, z))),
        noise_lerp(v, noise_lerp(u, noise_grad(p[AA + 1], x, y, z - 1), noise_grad(p[BA + 1], x - 1, y, z - 1)),
                      noise_lerp(u, noise_grad(p[AB + 1], x, y - 1, z - 1), noise_grad(p[BB + 1], x - 1, y - 1, z - 1))));
}

#if defined(__AVX512F__)
// The permutation widened to the integer lanes (64 or 32 bits), for the
// AVX-512 gather.
struct PerlinTableWide {
    std::conditional_t<kDouble, int64_t, int32_t> p[512];
    constexpr PerlinTableWide() : p() {
        for (int i = 0; i < 512; ++i) p[i] = kPerlin.p[i];
    }
};
inline constexpr PerlinTableWide kPerlinWide{};

inline vmask perm_n(vmask index) {
    if constexpr (kDouble) return (vmask)_mm512_i64gather_epi64((__m512i)index, kPerlinWide.p, 8);
    else return (vmask)_mm512_i32gather_epi32((__m512i)index, kPerlinWide.p, 4);
}

// The gradient term of noise_grad in every lane for hashes p[index]: the
// table's coefficients rebuilt from the hash bits by selects (the same
// values, 0 or +-1), so only the permutation is gathered.
inline vreal noise_grad_n(vmask index, vreal x, vreal y, vreal z) {
    const vmask h = perm_n(index) & 15;
    const vmask pair = (h == 12) | (h == 13);
    const vmask u_is_x = (h < 8) | pair, v_is_y = (h < 4) | pair;  // else u is y, v is z
    const vreal one = splat_n(1.0), zero = splat_n(0.0);
    const vreal su = vsel((h & 1) != 0, -one, one), sv = vsel((h & 2) != 0, -one, one);
    const vreal c0 = vsel(u_is_x, su, zero);
    const vreal c1 = vsel(u_is_x, vsel(v_is_y, sv, zero), su);
    const vreal c2 = vsel(v_is_y, zero, sv);
    return c0 * x + c1 * y + c2 * z;
}

// perlin_noise at kLanes points, bit for bit, for coordinates below
// kNoiseLanesMax in magnitude (where fast_floor and lattice_wrap take their
// integer paths, and floor_n_small's integer lanes hold the floor).
constexpr Real kNoiseLanesMax = kDouble ? Real(0x1p51) : Real(0x1p30);
inline vreal perlin_noise_n(vreal x, vreal y, vreal z) {
    const vreal fx = floor_n_small(x), fy = floor_n_small(y), fz = floor_n_small(z);
    const vmask X = __builtin_convertvector(fx, vmask) & 255, Y = __builtin_convertvector(fy, vmask) & 255,
              Z = __builtin_convertvector(fz, vmask) & 255;
    x -= fx; y -= fy; z -= fz;
    const vreal u = noise_fade(x), v = noise_fade(y), w = noise_fade(z);
    const vmask A = perm_n(X) + Y, B = perm_n(X + 1) + Y;
    const vmask AA = perm_n(A) + Z, AB = perm_n(A + 1) + Z, BA = perm_n(B) + Z, BB = perm_n(B + 1) + Z;
    const vreal x1 = x - 1.0, y1 = y - 1.0, z1 = z - 1.0;
    return noise_lerp(w,
        noise_lerp(v, noise_lerp(u, noise_grad_n(AA, x, y, z), noise_grad_n(BA, x1, y, z)),
                      noise_lerp(u, noise_grad_n(AB, x, y1, z), noise_grad_n(BB, x1, y1, z))),
        noise_lerp(v, noise_lerp(u, noise_grad_n(AA + 1, x, y, z1), noise_grad_n(BA + 1, x1, y, z1)),
                      noise_lerp(u, noise_grad_n(AB + 1, x, y1, z1), noise_grad_n(BB + 1, x1, y1, z1))));
}
#endif

enum class TextureKind : int { None = 0, Turbulence = 1, Marble = 2 };

// The frame textures are evaluated in: texture point q = (rx . p, ry . p,
// rz . p) for a world point p. Identity by default; a tutorial scene uses
// the tutorial's left-handed frame (z flipped), so its patterns land where
// the tutorial draws them.
struct TextureFrame {
    Vec3 rx{1, 0, 0}, ry{0, 1, 0}, rz{0, 0, 1};
    Vec3 to_texture(Vec3 p) const { return {dot(rx, p), dot(ry, p), dot(rz, p)}; }
    // a texture-space vector back in the world (the transpose: the frame is orthonormal)
    Vec3 to_world(Vec3 v) const { return v.x * rx + v.y * ry + v.z * rz; }
};

// The tutorial's turbulence sum at texture point q: sum over levels 1..9 of
// |noise(level f q)| / level. It lies in [0, H_9 max|noise|] (H_9 = 2.83), so
// it is not a blend weight in [0, 1]: the tutorial extrapolates past it, and
// so does lentis (see Material::albedo for the guard on the colour).
inline Real turbulence(Vec3 q, Real freq) {
#if defined(__AVX512F__)
    // levels 1-8 in eight lanes (the same noise, bit for bit), level 9 alone,
    // summed in the same order: the same value
    const vreal s = vreal{1, 2, 3, 4, 5, 6, 7, 8} * freq;
    const vreal x = s * q.x, y = s * q.y, z = s * q.z;
    const vreal big = splat_n(kNoiseLanesMax);
    const vmask small = (fabs_n(x) < big) & (fabs_n(y) < big) & (fabs_n(z) < big);  // (false for NaN)
    bool all_small = true;
    for (int l = 0; l < kLanes; ++l) all_small = all_small && small[l];
    if (all_small) {
        const vreal n = fabs_n(perlin_noise_n(x, y, z));
        Real c = 0;
        for (int level = 1; level < 9; ++level) c += n[level - 1] / level;
        const Real s9 = 9 * freq;
        return c + std::fabs(perlin_noise(s9 * q.x, s9 * q.y, s9 * q.z)) / 9;
    }
#endif
    Real c = 0;
    for (int level = 1; level < 10; ++level) {
        Real s = level * freq;
        c += std::fabs(perlin_noise(s * q.x, s * q.y, s * q.z)) / level;
    }
    return c;
}

// Weight of the first colour at texture point q, as the tutorial computes
// it: the turbulence sum, or marble's 0.5 sin((q.x + q.y) f + turbulence) +
// 0.5, in [0, 1]. Not clamped.
inline Real texture_weight(TextureKind kind, Vec3 q, Real freq) {
    Real c = turbulence(q, freq);
    if (kind == TextureKind::Marble) c = Real(0.5) * std::sin((q.x + q.y) * freq + c) + Real(0.5);
    return c;
}

// The tutorial's bump: n' = normalize((1 - b) n + b noise3(f q)), with the
// noise vector taken in the texture frame and brought back to the world.
inline Vec3 bump_normal(Vec3 n, Vec3 p, Real bump, Real freq, const TextureFrame& frame) {
    Vec3 q = freq * frame.to_texture(p);
    Vec3 nv = frame.to_world({perlin_noise(q.x, q.y, q.z), perlin_noise(q.y, q.z, q.x), perlin_noise(q.z, q.x, q.y)});
    Vec3 b = normalize((1 - bump) * n + bump * nv);
    return length_sq(b) > 0 ? b : n;
}

LENTIS_NAMESPACE_END
