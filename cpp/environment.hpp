// environment.hpp - radiance arriving from infinity along a direction.
//
// Kinds: none (black), constant, lat-long image, cube map, procedural sky.
// Each lookup is written once over T = Real and vreal (simd.hpp), branches
// as selects: eval() is the scalar instance, eval_n() (the packet tracer's)
// the eight-lane one with eval()'s bits in every lane.
// Lat-long (docs/conventions.md): u = atan2(d.x, -d.z) / 2pi wrapped to [0, 1),
// v = acos(d.y) / pi; texel x = u W - 0.5 (periodic), y = v (H - 1) (row 0 at
// +y, clamped), bilinear. Cube map: OpenGL face layout and (s, t) rules, faces
// +x, -x, +y, -y, +z, -z (the major axis; ties to x, then y), each S x S with
// row 0 at t = 0, bilinear, clamped.
#pragma once

#include <vector>

#include "math.hpp"

LENTIS_NAMESPACE_BEGIN

enum class EnvKind : int { None = 0, Constant = 1, LatLong = 2, CubeMap = 3, Sky = 4 };

struct Environment {
    EnvKind kind = EnvKind::None;
    Color color{0, 0, 0};     // constant
    std::vector<float> texels; // lat-long H*W*3, cube map 6*S*S*3
    int width = 0, height = 0; // lat-long W, H; cube map S, S
    // procedural sky: a zenith-horizon gradient over a ground colour, plus an
    // optional sun disc of angular radius sun_size (radians); set from
    // lentis.Environment.sky, whose defaults are the only ones
    Color zenith{0, 0, 0}, horizon{0, 0, 0}, ground{0, 0, 0};
    Vec3 sun_dir{0, 1, 0};
    Color sun_color{0, 0, 0};
    Real sun_cos = 1.0;
    Real scale = 1.0;        // radiance multiplier for images

#ifdef LENTIS_VECTOR_EXT
    // eval() of eight directions at once, every kind: the coordinates,
    // texel addresses, blends and selects run in lanes through the templates
    // below (the same source as eval(), so each lane gets eval()'s bits), the
    // texels are gathered (one instruction per corner and channel with
    // AVX-512).
    void eval_n(vreal dx, vreal dy, vreal dz, vreal& r, vreal& g, vreal& b) const {
        switch (kind) {
            case EnvKind::None: r = g = b = splat_n(0); return;
            case EnvKind::Constant: r = splat_n(color.x); g = splat_n(color.y); b = splat_n(color.z); return;
            case EnvKind::LatLong: latlong_n(dx, dy, dz, r, g, b); return;
            case EnvKind::CubeMap: cubemap_n(dx, dy, dz, r, g, b); return;
            case EnvKind::Sky: sky_rgb(dx, dy, dz, r, g, b); return;
        }
        r = g = b = splat_n(0);
    }
#endif

    Color eval(Vec3 d) const {
        switch (kind) {
            case EnvKind::None: return {0, 0, 0};
            case EnvKind::Constant: return color;
            case EnvKind::LatLong: return scale * latlong(d);
            case EnvKind::CubeMap: return scale * cubemap(d);
            case EnvKind::Sky: return sky(d);
        }
        return {0, 0, 0};
    }

private:
    // Texel addresses, in integer arithmetic over I = int64_t (eval()) or vmask
    // (eval_n(), one address per lane): min(a, b), max(a, b) and the index of
    // texel (x, y) of `face` in `texels` (its first channel).
    template <class I> static I imin(I a, int b) { return a < b ? a : I{} + b; }
    template <class I> static I imax(I a, int b) { return a > b ? a : I{} + b; }
    template <class I> I texel_index(I face, I x, I y) const { return ((face * height + y) * width + x) * 3; }
    Color texel_at(int64_t i) const { return {texels[i], texels[i + 1], texels[i + 2]}; }

    // The lat-long texel coordinates of direction d: fx, fy and their
    // floors x0f, y0f. T is Real or vreal (lane by lane the same values).
    template <class T>
    void latlong_coords(T dx, T dy, T dz, T& fx, T& fy, T& x0f, T& y0f) const {
        // polar angle as atan2(|d_xz|, d_y): acos of d.y, but accurate near the
        // poles and with the fast atan2 (within 3e-11 rad)
        T u = fast_atan2(dx, -dz) * (Real(0.5) / kPi);  // in [-1/2, 1/2]
        u = vsel(u < bc<T>(0), u + Real(1.0), u);  // = u - floor(u) here
        T v = fast_atan2(vsqrt(dx * dx + dz * dz), dy) * (1 / kPi);
        fx = u * Real(width) - Real(0.5); fy = v * Real(height - 1);
        x0f = floor_small(fx); y0f = floor_small(fy);
    }
    // Bilinear blend of one channel of the four texels. T is Real or vreal.
    template <class T>
    static T bilerp(T ax, T ay, T t00, T t10, T t01, T t11) {
        return (Real(1.0) - ay) * ((Real(1.0) - ax) * t00 + ax * t10) + ay * ((Real(1.0) - ax) * t01 + ax * t11);
    }
    static Real floor_small(Real x) { return fast_floor(x); }
#ifdef LENTIS_VECTOR_EXT
    static vreal floor_small(vreal x) { return floor_n_small(x); }  // |x| <= width here
#endif

    // The indices of the four texels 00, 10, 01, 11 around texel coordinate
    // (x0, y0): u in [0, 1] puts x0 in [-1, W - 1], wrapped without integer
    // division; rows clamped (and columns, so that any x0 stays in the image).
    template <class I>
    void latlong_corners(I x0, I y0, I idx[4]) const {
        I xa = x0 < 0 ? x0 + width : (x0 >= width ? x0 - width : x0);
        xa = imin(imax(xa, 0), width - 1);
        I xb = xa + 1 < width ? xa + 1 : I{};
        I ya = imin(imax(y0, 0), height - 1), yb = imin(imax(y0 + 1, 0), height - 1);
        const I f = I{};
        idx[0] = texel_index(f, xa, ya); idx[1] = texel_index(f, xb, ya);
        idx[2] = texel_index(f, xa, yb); idx[3] = texel_index(f, xb, yb);
    }
    void texels_at(const int64_t idx[4], Color t[4]) const {
        for (int k = 0; k < 4; ++k) t[k] = texel_at(idx[k]);
    }

    // Bilinear blend of the four texels t00, t10, t01, t11, each channel.
    static Color bilerp(Real ax, Real ay, const Color t[4]) {
        return {bilerp(ax, ay, t[0].x, t[1].x, t[2].x, t[3].x), bilerp(ax, ay, t[0].y, t[1].y, t[2].y, t[3].y),
                bilerp(ax, ay, t[0].z, t[1].z, t[2].z, t[3].z)};
    }

    Color latlong(Vec3 d) const {
        Real fx, fy, x0f, y0f;
        latlong_coords(d.x, d.y, d.z, fx, fy, x0f, y0f);
        int64_t idx[4];
        latlong_corners(int64_t(x0f), int64_t(y0f), idx);
        Color t[4];
        texels_at(idx, t);
        return bilerp(fx - x0f, fy - y0f, t);
    }

    // A mask of T's lanes: bool for Real, vmask for vreal.
    template <class T> using Mask = decltype(T{} < T{});

    // The cube-map face of direction d (0-5: +x, -x, +y, -y, +z, -z) and
    // its texel coordinates fx, fy clamped to the face, by OpenGL's rules:
    // the major axis m (ties going to x, then y), face 2 axis + (m <= 0);
    // s = (sc / |m| + 1) / 2 with the table's sc, tc for that face, which is
    // the other axis or its negation: a product by +-1, exact; texel centres
    // at (i + 0.5) / S. Every branch is a select (both sides computed, the
    // same values), so T is Real or vreal with each lane's bits the same (and
    // the scalar one as fast as branches). Returns where d has a face: not
    // where it is zero (ma = 0: black) nor where a coordinate is NaN (a lane
    // whose ray does not escape may hold anything); fx = fy = 0 there, so
    // that every lane's texel loads stay in the image.
    template <class T>
    Mask<T> cube_coords(T dx, T dy, T dz, T& face, T& fx, T& fy) const {
        const T zero = bc<T>(0), one = bc<T>(1), minus = bc<T>(-1);
        T ax = vfabs(dx), ay = vfabs(dy), az = vfabs(dz);
        // x if it is the largest; else y if it is (then ay > ax); else z
        Mask<T> on_x = (ax >= ay) & (ax >= az), on_y = (ay > ax) & (ay >= az);
        T m = vsel(on_x, dx, vsel(on_y, dy, dz)), ma = vfabs(m);
        Mask<T> pos = m > zero;
        // the table: sc = -z, z, x, x, x, -x and tc = -y, -y, z, -z, -y, -y
        T sign_s = vsel(on_x, vsel(pos, minus, one), vsel(on_y | pos, one, minus));
        T sign_t = vsel(on_y & pos, one, minus);
        T sc = vsel(on_x, dz, dx) * sign_s, tc = vsel(on_y, dz, dy) * sign_t;
        face = vsel(on_x, zero, vsel(on_y, bc<T>(2), bc<T>(4))) + vsel(pos, zero, one);
        T s = Real(0.5) * (sc / ma + Real(1.0)), t = Real(0.5) * (tc / ma + Real(1.0));
        fx = vmin(vmax(s * Real(width) - Real(0.5), zero), bc<T>(Real(width - 1)));
        fy = vmin(vmax(t * Real(height) - Real(0.5), zero), bc<T>(Real(height - 1)));
        // (the clamps keep a NaN: std::max(NaN, 0) is NaN)
        Mask<T> ok = (ma > zero) & (fx == fx) & (fy == fy);
        fx = vsel(ok, fx, zero); fy = vsel(ok, fy, zero);
        return ok;
    }
    // The indices of the four texels 00, 10, 01, 11 of `face` around texel
    // (x0, y0) (both >= 0 from the clamp above), the far ones clamped at the
    // face's edge.
    template <class I>
    void cube_corners(I face, I x0, I y0, I idx[4]) const {
        I x1 = imin(x0 + 1, width - 1), y1 = imin(y0 + 1, height - 1);
        idx[0] = texel_index(face, x0, y0); idx[1] = texel_index(face, x1, y0);
        idx[2] = texel_index(face, x0, y1); idx[3] = texel_index(face, x1, y1);
    }

    Color cubemap(Vec3 d) const {
        Real face, fx, fy;
        if (!cube_coords(d.x, d.y, d.z, face, fx, fy)) return {0, 0, 0};
        const int64_t x0 = int64_t(fx), y0 = int64_t(fy);  // fx, fy >= 0: the floors
        int64_t idx[4];
        cube_corners(int64_t(face), x0, y0, idx);
        Color t[4];
        texels_at(idx, t);
        return bilerp(fx - Real(x0), fy - Real(y0), t);
    }

    // The procedural sky along d, one channel per output: the horizon
    // colour blended towards the zenith by sqrt(d.y) above the horizon and
    // towards the ground by min(1, -8 d.y) below it (a short blend), plus the
    // sun's colour where the angle to sun_dir is within the disc (cos >=
    // sun_cos). T is Real or vreal: both blends are computed and selected;
    // the square root takes max(d.y, 0), d.y itself where it is selected and
    // never a negative (NaN) in the other lanes.
    template <class T>
    void sky_rgb(T dx, T dy, T dz, T& r, T& g, T& b) const {
        const Mask<T> up = dy >= bc<T>(0);
        const T a = vsel(up, vsqrt(vmax(dy, bc<T>(0))), vmin(bc<T>(1), -dy * Real(8.0)));
        const Mask<T> sun = dx * sun_dir.x + dy * sun_dir.y + dz * sun_dir.z >= bc<T>(sun_cos);
        T* out[3] = {&r, &g, &b};
        for (int ch = 0; ch < 3; ++ch) {
            T c = (Real(1.0) - a) * horizon[ch] + a * vsel(up, bc<T>(zenith[ch]), bc<T>(ground[ch]));
            *out[ch] = vsel(sun, c + sun_color[ch], c);
        }
    }

    Color sky(Vec3 d) const {
        Color c;
        sky_rgb(d.x, d.y, d.z, c.x, c.y, c.z);
        return c;
    }

#ifdef LENTIS_VECTOR_EXT
    static vmask lanes_int(vreal x) { return __builtin_convertvector(x, vmask); }  // integral x
    // Channel ch of the texels at indices idx (one per lane), as Reals: one
    // gather instruction with AVX-512.
    vreal texels_n(vmask idx, int ch) const {
#if defined(__AVX512F__)
        if constexpr (kDouble)  // (exact: float to double)
            return (vreal)_mm512_cvtps_pd(_mm512_i64gather_ps((__m512i)idx, texels.data() + ch, 4));
        else
            return (vreal)_mm512_i32gather_ps((__m512i)idx, texels.data() + ch, 4);
#else
        vreal out;
        for (int l = 0; l < kLanes; ++l) out[l] = texels[idx[l] + ch];
        return out;
#endif
    }
    // scale times the bilinear blend of the four texels idx[0..3] in the
    // lanes `ok`, eval()'s scale * {0, 0, 0} in the others.
    void blend_n(vreal ax, vreal ay, const vmask idx[4], vmask ok, vreal& r, vreal& g, vreal& b) const {
        vreal* out[3] = {&r, &g, &b};
        for (int ch = 0; ch < 3; ++ch) {
            vreal t[4];
            for (int k = 0; k < 4; ++k) t[k] = texels_n(idx[k], ch);
            *out[ch] = scale * vsel(ok, bilerp(ax, ay, t[0], t[1], t[2], t[3]), splat_n(0));
        }
    }
    void latlong_n(vreal dx, vreal dy, vreal dz, vreal& r, vreal& g, vreal& b) const {
        vreal fx, fy, x0f, y0f;
        latlong_coords(dx, dy, dz, fx, fy, x0f, y0f);
        vmask idx[4];
        latlong_corners(lanes_int(x0f), lanes_int(y0f), idx);
        blend_n(fx - x0f, fy - y0f, idx, vmask{} == 0, r, g, b);
    }
    void cubemap_n(vreal dx, vreal dy, vreal dz, vreal& r, vreal& g, vreal& b) const {
        vreal face, fx, fy;
        const vmask ok = cube_coords(dx, dy, dz, face, fx, fy);
        const vreal x0f = floor_small(fx), y0f = floor_small(fy);  // cubemap()'s int64_t() of fx, fy >= 0
        vmask idx[4];
        cube_corners(lanes_int(face), lanes_int(x0f), lanes_int(y0f), idx);
        blend_n(fx - x0f, fy - y0f, idx, ok, r, g, b);
    }
#endif
};

LENTIS_NAMESPACE_END
