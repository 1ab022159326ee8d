// camera.hpp - perspective (pinhole or thin lens) and orthographic cameras.
//
// Conventions (docs/conventions.md, the same as Mitsuba 3): fwd = normalize(look_at -
// position), right = normalize(cross(fwd, up)), up' = cross(right, fwd).
// Film point (px, py), px in [0, W), py in [0, H), row 0 at the top, maps to
//   d = (2 px/W - 1) tan(fov/2) right + (1 - 2 py/H) tan(fov/2) (H/W) up' + fwd.
// Thin lens: lens point a = aperture * shape(u) in the plane through the
// position spanned by right and up'; the focus surface is the PLANE at
// focus_distance along fwd; the ray runs from a to where the pinhole ray meets
// that plane. Rays carry unit directions.
#pragma once

#include "math.hpp"
#include "sampling.hpp"

namespace lentis {

enum class Projection : int { Perspective = 0, Orthographic = 1 };

struct Camera {
    Vec3 position{0, 0, -5};
    Vec3 fwd{0, 0, 1}, right{1, 0, 0}, up{0, 1, 0};  // orthonormal frame
    int width = 1, height = 1;
    Projection projection = Projection::Perspective;
    double tan_half_fov = 1.0;   // perspective: tan(fov/2), horizontal
    double ortho_width = 1.0;    // orthographic: film width in scene units
    double aperture = 0.0;       // lens radius, scene units; 0 = pinhole
    double aperture_ratio = 1.0; // anamorphic squeeze: lens radius along up' = aperture*ratio
    double focus_distance = 1.0; // distance of the focus plane along fwd
    int blades = 0;              // 0 = round, >= 3 = regular polygon
    double blade_rotation = 0.0; // radians

    // Whether generate() reads its lens sample (a thin lens with an aperture).
    bool uses_lens() const { return projection == Projection::Perspective && aperture > 0; }

    // Direction (not normalised) of the pinhole ray through film point (px, py).
    Vec3 film_direction(double px, double py) const {
        double sx = (2 * px / width - 1) * tan_half_fov;
        double sy = (1 - 2 * py / height) * tan_half_fov * (double(height) / width);
        return sx * right + sy * up + fwd;
    }

    // The primary ray through film point (px, py) with lens sample (u0, u1).
    Ray generate(double px, double py, double u0, double u1) const {
        if (projection == Projection::Orthographic) {
            double h = ortho_width * (double(height) / width);
            Vec3 o = position + ((px / width - 0.5) * ortho_width) * right +
                     ((0.5 - py / height) * h) * up;
            return {o, fwd};
        }
        Vec3 d = film_direction(px, py);
        if (aperture <= 0) return {position, normalize(d)};
        double lx, ly;
        if (blades >= 3) sample_polygon(u0, u1, blades, blade_rotation, lx, ly);
        else sample_disk(u0, u1, lx, ly);
        Vec3 off = (aperture * lx) * right + (aperture * aperture_ratio * ly) * up;
        // d has unit component along fwd, so the focus plane is met at
        // position + focus_distance * d; the direction from the lens point is
        // focus_distance * d - off, written scale-free so that a focus at 1e12
        // or 1e-9 loses no precision.
        Vec3 dir = normalize(d - off / focus_distance);
        return {position + off, dir};
    }
};

}  // namespace lentis
