// blob_model.hpp - a blob's precision-free face: its method, and a Blob
// prepared in double precision behind an interface of doubles, which is how
// every module intersects blobs (shapes/blob_shape.hpp).
//
// Why double inside a float kernel: the marches find their roots on
// quadratics (zones) and on rigorous bounds of the field (exact) whose
// margins are derived for double's roundoff; in float the zone roots of
// codermind4's glass blob came out 0.16% darker (4.7 sigma from the double
// image) and an exact 40-source march did not end. The march is a per-ray
// stage (blobs never enter the packet tracer, packet.cpp), so it can run in
// the reference precision: the float ray is widened to double exactly, the
// march and the normals are the double kernel's, and the hit comes back
// rounded to float, which float's ray offsets cover (the rounding of p is
// 2^-24 of its magnitude, the offset 2^-18; cpp/math.hpp).
//
// Nothing here depends on Real, so it is declared once, in namespace
// lentis itself, for both precisions; shapes/blob_model.cpp, compiled with
// LENTIS_REAL=double once per instruction set, defines it for the double
// and the float module of that set.
#pragma once

#include <array>
#include <memory>
#include <vector>

namespace lentis {

enum class BlobMethod : int { Zones = 0, Exact = 1 };

namespace blob_model {

using D3 = std::array<double, 3>;

// what the bindings hand over (as the double Blob's fields)
struct Spec {
    std::vector<D3> centers;
    std::vector<double> strengths;
    double radius = 1, threshold = 1, tolerance = 0;
    int zones = 10;
    BlobMethod method = BlobMethod::Zones;
};

// The zone table of N zones: knots y_0 = N, y_j = N/(j+1), values v(y_0) = 0
// and v(y_j) = (j+1)/N for j >= 1, linear in between; inside sphere j the
// approximation of 1/y is slope_j y + icept_j (shapes/blob.hpp).
struct ZoneTable {
    std::vector<double> knot_y, slope, icept;
};
inline ZoneTable zone_table(int N) {
    ZoneTable z;
    auto ky = [N](int j) { return double(N) / (j + 1); };
    auto kv = [N](int j) { return j == 0 ? 0.0 : double(j + 1) / N; };
    for (int j = 0; j < N - 1; ++j) {
        double y0 = ky(j), y1 = ky(j + 1), v0 = kv(j), v1 = kv(j + 1);
        z.knot_y.push_back(y0);
        z.slope.push_back((v1 - v0) / (y1 - y0));
        z.icept.push_back(v0 - z.slope.back() * y0);
    }
    return z;
}

struct Model;    // a prepared double Blob
struct Scratch;  // its per-thread lists (BlobScratch)
struct ModelDeleter { void operator()(const Model* m) const; };
struct ScratchDeleter { void operator()(Scratch* s) const; };
using ModelPtr = std::shared_ptr<const Model>;
using ScratchPtr = std::unique_ptr<Scratch, ScratchDeleter>;

ModelPtr prepare(Spec&& spec);  // takes the spec's arrays
ScratchPtr make_scratch();
// rays an exact march gave up on (returned as misses)
long long unresolved(const Scratch& s);

// Blob::bounding_sphere (radius 0 for a blob without positive sources)
bool bounding_sphere(const Model& m, D3& center, double& radius);
// the first crossing of the ray o + t d (any non-zero d) in (tmin, tmax), or inf
double intersect(const Model& m, const D3& o, const D3& d, double tmin, double tmax, Scratch& s);
// Blob::fill at o + t d
struct Surface {
    D3 p, ng, ns;
    double scale = 0, err = 0;
};
Surface fill(const Model& m, const D3& o, const D3& d, double t);
// The field and its gradient through the source tree (shapes/blob_far.hpp),
// divided by the threshold, with bounds of their errors: nodes opened until
// the gradient (gradient = true) or the field is within rel of its magnitude.
struct Far {
    double f = 0;
    D3 g{};
    double f_err = 0, g_err = 0;
    int visits = 0;      // tree nodes visited
    bool exact = false;  // the O(N) sum answered
};
Far far_field(const Model& m, const D3& p, double rel, bool gradient);
// the field the blob intersects, divided by its threshold (Blob::field)
double field(const Model& m, const D3& p);
bool contains(const Model& m, const D3& p);

}  // namespace blob_model
}  // namespace lentis
