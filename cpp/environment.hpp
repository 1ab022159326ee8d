// environment.hpp - radiance arriving from infinity along a direction.
//
// Kinds: none (black), constant, lat-long image, cube map, procedural sky.
// Lat-long (docs/conventions.md): u = atan2(d.x, -d.z) / 2pi wrapped to [0, 1),
// v = acos(d.y) / pi; texel x = u W - 0.5 (periodic), y = v (H - 1) (row 0 at
// +y, clamped), bilinear. Cube map: OpenGL face layout and (s, t) rules, faces
// +x, -x, +y, -y, +z, -z, each S x S with row 0 at t = 0, bilinear, clamped.
#pragma once

#include <vector>

#include "math.hpp"

namespace lentis {

enum class EnvKind : int { None = 0, Constant = 1, LatLong = 2, CubeMap = 3, Sky = 4 };

struct Environment {
    EnvKind kind = EnvKind::None;
    Color color{0, 0, 0};     // constant
    std::vector<float> texels; // lat-long H*W*3, cube map 6*S*S*3
    int width = 0, height = 0; // lat-long W, H; cube map S, S
    // procedural sky: a zenith-horizon gradient over a ground colour, plus an
    // optional sun disc of angular radius sun_size (radians)
    Color zenith{0.1, 0.3, 0.8}, horizon{0.7, 0.8, 1.0}, ground{0.25, 0.22, 0.2};
    Vec3 sun_dir{0, 1, 0};
    Color sun_color{0, 0, 0};
    double sun_cos = 1.0;
    double scale = 1.0;        // radiance multiplier for images

#ifdef LENTIS_VECTOR_EXT
    // eval() of eight directions at once, for the lat-long environment
    // (which vectorises: the rest of the lookup is per-lane texel loads).
    void eval_latlong8(v8d dx, v8d dy, v8d dz, v8d& r, v8d& g, v8d& b) const {
        v8d fx, fy, x0f, y0f;
        latlong_coords(dx, dy, dz, fx, fy, x0f, y0f);
        v8d ax = fx - x0f, ay = fy - y0f;
        v8d t[4][3];
        for (int l = 0; l < kLanes; ++l) {
            Color c[4];
            latlong_texels(int(x0f[l]), int(y0f[l]), c[0], c[1], c[2], c[3]);
            for (int k = 0; k < 4; ++k) { t[k][0][l] = c[k].x; t[k][1][l] = c[k].y; t[k][2][l] = c[k].z; }
        }
        v8d* out[3] = {&r, &g, &b};
        for (int ch = 0; ch < 3; ++ch) *out[ch] = scale * bilerp(ax, ay, t[0][ch], t[1][ch], t[2][ch], t[3][ch]);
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
    Color texel(int face, int x, int y) const {
        size_t i = ((size_t(face) * height + y) * width + x) * 3;
        return {texels[i], texels[i + 1], texels[i + 2]};
    }

    // The lat-long texel coordinates of direction d: fx, fy and their
    // floors x0f, y0f. T is double or v8d (lane by lane the same values).
    template <class T>
    void latlong_coords(T dx, T dy, T dz, T& fx, T& fy, T& x0f, T& y0f) const {
        // polar angle as atan2(|d_xz|, d_y): acos of d.y, but accurate near the
        // poles and with the fast atan2 (within 3e-11 rad)
        T u = fast_atan2(dx, -dz) * (0.5 / kPi);  // in [-1/2, 1/2]
        u = vsel(u < bc<T>(0), u + 1.0, u);  // = u - floor(u) here
        T v = fast_atan2(vsqrt(dx * dx + dz * dz), dy) * (1 / kPi);
        fx = u * double(width) - 0.5; fy = v * double(height - 1);
        x0f = floor_small(fx); y0f = floor_small(fy);
    }
    // Bilinear blend of one channel of the four texels. T is double or v8d.
    template <class T>
    static T bilerp(T ax, T ay, T t00, T t10, T t01, T t11) {
        return (1.0 - ay) * ((1.0 - ax) * t00 + ax * t10) + ay * ((1.0 - ax) * t01 + ax * t11);
    }
    static double floor_small(double x) { return fast_floor(x); }
#ifdef LENTIS_VECTOR_EXT
    static v8d floor_small(v8d x) { return floor8_small(x); }  // |x| <= width here
#endif

    // The four texels around texel coordinate (x0, y0): u in [0, 1] puts x0
    // in [-1, W - 1], wrapped without integer division; rows clamped.
    void latlong_texels(int x0, int y0, Color& t00, Color& t10, Color& t01, Color& t11) const {
        int xa = x0 < 0 ? x0 + width : (x0 >= width ? x0 - width : x0);
        xa = std::min(std::max(xa, 0), width - 1);
        int xb = xa + 1 < width ? xa + 1 : 0;
        int ya = std::min(std::max(y0, 0), height - 1), yb = std::min(std::max(y0 + 1, 0), height - 1);
        t00 = texel(0, xa, ya); t10 = texel(0, xb, ya); t01 = texel(0, xa, yb); t11 = texel(0, xb, yb);
    }

    Color latlong(Vec3 d) const {
        double fx, fy, x0f, y0f;
        latlong_coords(d.x, d.y, d.z, fx, fy, x0f, y0f);
        double ax = fx - x0f, ay = fy - y0f;
        Color t00, t10, t01, t11;
        latlong_texels(int(x0f), int(y0f), t00, t10, t01, t11);
        return {bilerp(ax, ay, t00.x, t10.x, t01.x, t11.x), bilerp(ax, ay, t00.y, t10.y, t01.y, t11.y),
                bilerp(ax, ay, t00.z, t10.z, t01.z, t11.z)};
    }

    Color cubemap(Vec3 d) const {
        double ax = std::fabs(d.x), ay = std::fabs(d.y), az = std::fabs(d.z);
        int face; double sc, tc, ma;
        if (ax >= ay && ax >= az) { ma = ax; if (d.x > 0) { face = 0; sc = -d.z; tc = -d.y; } else { face = 1; sc = d.z; tc = -d.y; } }
        else if (ay >= az) { ma = ay; if (d.y > 0) { face = 2; sc = d.x; tc = d.z; } else { face = 3; sc = d.x; tc = -d.z; } }
        else { ma = az; if (d.z > 0) { face = 4; sc = d.x; tc = -d.y; } else { face = 5; sc = -d.x; tc = -d.y; } }
        if (ma == 0) return {0, 0, 0};
        double s = 0.5 * (sc / ma + 1), t = 0.5 * (tc / ma + 1);
        double fx = s * width - 0.5, fy = t * height - 0.5;
        fx = std::min(std::max(fx, 0.0), double(width - 1));
        fy = std::min(std::max(fy, 0.0), double(height - 1));
        int x0 = int(fx), y0 = int(fy);
        int x1 = std::min(x0 + 1, width - 1), y1 = std::min(y0 + 1, height - 1);
        double bx = fx - x0, by = fy - y0;
        return (1 - by) * ((1 - bx) * texel(face, x0, y0) + bx * texel(face, x1, y0)) +
               by * ((1 - bx) * texel(face, x0, y1) + bx * texel(face, x1, y1));
    }

    Color sky(Vec3 d) const {
        Color c;
        if (d.y >= 0) {
            double a = std::sqrt(d.y);
            c = (1 - a) * horizon + a * zenith;
        } else {
            double a = std::min(1.0, -d.y * 8);  // short blend below the horizon
            c = (1 - a) * horizon + a * ground;
        }
        if (dot(d, sun_dir) >= sun_cos) c += sun_color;
        return c;
    }
};

}  // namespace lentis
