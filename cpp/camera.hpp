// camera.hpp - perspective (pinhole or thin lens) and orthographic cameras.
//
// Conventions (docs/conventions.md, the same as Mitsuba 3): fwd = normalize(look_at -
// position), right = normalize(cross(fwd, up)), up' = cross(right, fwd).
// Film point (px, py), px in [0, W), py in [0, H), row 0 at the top, maps to
//   d = (2 px/W - 1) tan(fov/2) right + (1 - 2 py/H) tan(fov/2) (H/W) up' + fwd.
// Thin lens: lens point a = aperture * shape(u) in the plane through the
// position spanned by right and up'; the ray runs from a to where the pinhole
// ray meets the focus surface: by default the PLANE at focus_distance along
// fwd, or (FocusSurface::Sphere, the tutorial's) the sphere of radius
// focus_distance about the lens centre. Rays carry unit directions.
#pragma once

#include "math.hpp"
#include "sampling.hpp"

LENTIS_NAMESPACE_BEGIN

enum class Projection : int { Perspective = 0, Orthographic = 1 };
enum class FocusSurface : int { Plane = 0, Sphere = 1 };

struct Camera {
    Vec3 position{0, 0, -5};
    Vec3 fwd{0, 0, 1}, right{1, 0, 0}, up{0, 1, 0};  // orthonormal frame
    int width = 1, height = 1;
    Projection projection = Projection::Perspective;
    Real tan_half_fov = 1.0;   // perspective: tan(fov/2), horizontal
    Real ortho_width = 1.0;    // orthographic: film width in scene units
    Real aperture = 0.0;       // lens radius, scene units; 0 = pinhole
    Real aperture_ratio = 1.0; // anamorphic squeeze: lens radius along up' = aperture*ratio
    Real focus_distance = 1.0; // distance of the focus plane along fwd (or the sphere's radius)
    FocusSurface focus_surface = FocusSurface::Plane;
    int blades = 0;              // 0 = round, >= 3 = regular polygon
    Real blade_rotation = 0.0; // radians

    // Whether generate() reads its lens sample (a thin lens with an aperture).
    bool uses_lens() const { return projection == Projection::Perspective && aperture > 0; }

    // Direction (not normalised) of the pinhole ray through film point (px, py).
    Vec3 film_direction(Real px, Real py) const {
        Vec3 d;
        film_direction(px, py, d.x, d.y, d.z);
        return d;
    }
    // The same by components; T is Real or vreal (simd.hpp), lane by lane
    // the same values (the packet tracer's camera rays, packet.cpp).
    template <class T>
    void film_direction(T px, T py, T& dx, T& dy, T& dz) const {
        T sx = (Real(2.0) * px / Real(width) - Real(1.0)) * tan_half_fov;
        T sy = (Real(1.0) - Real(2.0) * py / Real(height)) * tan_half_fov * (Real(height) / width);
        dx = sx * right.x + sy * up.x + fwd.x;
        dy = sx * right.y + sy * up.y + fwd.y;
        dz = sx * right.z + sy * up.z + fwd.z;
    }

    // A perspective ray from lens point (lx, ly) on the unit disk (0, 0:
    // the pinhole) toward the focus surface along the pinhole direction d
    // (not normalised; d has unit component along fwd, so the focus plane is
    // met at position + focus_distance * d, the sphere at position +
    // focus_distance * d / |d|). The direction from the lens point is
    // focus_distance * d - off, written scale-free so that a focus at 1e12
    // or 1e-9 loses no precision. Components; T is Real or vreal.
    template <class T>
    void lens_ray(T lx, T ly, T dx, T dy, T dz, T (&o)[3], T (&w)[3]) const {
        const Real ar = aperture * aperture_ratio;
        T offx = (aperture * lx) * right.x + (ar * ly) * up.x;
        T offy = (aperture * lx) * right.y + (ar * ly) * up.y;
        T offz = (aperture * lx) * right.z + (ar * ly) * up.z;
        if (focus_surface == FocusSurface::Sphere) normalize3(dx, dy, dz);
        w[0] = dx - offx / focus_distance; w[1] = dy - offy / focus_distance; w[2] = dz - offz / focus_distance;
        normalize3(w[0], w[1], w[2]);
        o[0] = position.x + offx; o[1] = position.y + offy; o[2] = position.z + offz;
    }

    // The primary ray through film point (px, py) with lens sample (u0, u1).
    Ray generate(Real px, Real py, Real u0, Real u1) const {
        if (projection == Projection::Orthographic) {
            Real h = ortho_width * (Real(height) / width);
            Vec3 o = position + ((px / width - Real(0.5)) * ortho_width) * right +
                     ((Real(0.5) - py / height) * h) * up;
            return {o, fwd};
        }
        Vec3 d = film_direction(px, py);
        if (aperture <= 0) return {position, normalize(d)};
        Real lx, ly;
        if (blades >= 3) sample_polygon(u0, u1, blades, blade_rotation, lx, ly);
        else sample_disk(u0, u1, lx, ly);
        Real o[3], w[3];
        lens_ray(lx, ly, d.x, d.y, d.z, o, w);
        return {{o[0], o[1], o[2]}, {w[0], w[1], w[2]}};
    }
};

// The sample dimensions of a camera ray, in the one order every tracer draws
// them: 0-1 the film point in the pixel, 2-3 the lens point, skipped by a
// pinhole (`lens` false: the lens point is then 0), so that a path's own
// dimensions, from 4 on, are the same with and without a lens. S is a
// sampler of one path (Sampler) or of a packet's lanes (packet.cpp), and T
// what its get() gives (Real or vreal).
template <class T>
struct CameraSample {
    T film_x, film_y, lens_u, lens_v;
};
template <class S>
auto camera_sample(S& sampler, bool lens) {
    using T = decltype(sampler.get());
    CameraSample<T> c{sampler.get(), sampler.get(), T{}, T{}};  // (braces: drawn left to right)
    if (lens) {
        c.lens_u = sampler.get();
        c.lens_v = sampler.get();
    } else {
        sampler.skip(2);
    }
    return c;
}

LENTIS_NAMESPACE_END
