// hit.hpp - what an intersection reports.
#pragma once

#include "../math.hpp"

LENTIS_NAMESPACE_BEGIN

// kind of primitive, for dispatch after the closest hit is known
enum class ShapeKind : int { Sphere = 0, Plane = 1, Blob = 2 };

// one primitive: its kind and its index within the kind's list (scene.hpp)
struct PrimRef {
    ShapeKind kind;
    int index;
};

struct Hit {
    Real t = kInf;
    Vec3 p;            // hit point
    Vec3 ng;           // outward unit geometric normal of the surface intersected (ray offsets, sidedness)
    Vec3 ns;           // outward unit shading normal (equal to ng except for zone blobs: blob.hpp)
    Real scale = 0;  // magnitude bounding the rounding error of p
    Real err = 0;    // absolute error bound of p beyond rounding (iterative surfaces)
    ShapeKind kind = ShapeKind::Sphere;
    int prim = -1;     // index within its kind
};

LENTIS_NAMESPACE_END
