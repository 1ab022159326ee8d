// blob_model.cpp - shapes/blob_model.hpp's interface over the double Blob.
// Built once per instruction set, with LENTIS_REAL=double, and linked into
// both precisions' modules of that set (CMakeLists.txt). As a part of its
// own (real.hpp) its lentis names are lentis::in_double_blob's: they never
// meet a module's, not even the double modules' lentis::Blob, which is
// shapes/blob_shape.hpp's handle on this one.
#define LENTIS_PART _blob
#include "blob_model.hpp"

#include <cmath>

#include "blob.hpp"

static_assert(lentis::kDouble, "shapes/blob_model.cpp is the double Blob: build it with LENTIS_REAL=double");

namespace lentis::blob_model {

struct Model {
    Blob blob;
};
struct Scratch {
    BlobScratch lists;
};

void ModelDeleter::operator()(const Model* m) const { delete m; }
void ScratchDeleter::operator()(Scratch* s) const { delete s; }

namespace {
Vec3 vec(const D3& a) { return {a[0], a[1], a[2]}; }
D3 d3(Vec3 a) { return {a.x, a.y, a.z}; }
}  // namespace

ModelPtr prepare(Spec&& spec) { return ModelPtr(new Model{Blob(std::move(spec), 0, 0)}, ModelDeleter{}); }

ScratchPtr make_scratch() { return ScratchPtr(new Scratch); }

long long unresolved(const Scratch& s) { return s.lists.unresolved; }

bool bounding_sphere(const Model& m, D3& center, double& radius) {
    Vec3 c;
    bool bounded = m.blob.bounding_sphere(c, radius);
    center = d3(c);
    return bounded;
}

// The march takes unit directions: a float module's direction is unit only
// to float's rounding, so it is normalised here, and the distances are
// converted. A double module's is unit to double's (|d|^2 within a few ulps
// of 1): it is taken as it is, with no square root or division.
namespace {
double unit_scale(const Vec3& d) {
    const double l2 = length_sq(d);
    return std::fabs(l2 - 1) <= 8 * kUnitRoundoff ? 1.0 : std::sqrt(l2);
}
}  // namespace

double intersect(const Model& m, const D3& o, const D3& d, double tmin, double tmax, Scratch& s) {
    const Vec3 dir = vec(d);
    const double len = unit_scale(dir);
    if (len == 1) return m.blob.intersect(Ray{vec(o), dir}, tmin, tmax, s.lists);
    const double inv = 1 / len;  // (one division: the march needs d unit to rounding, not d / len exactly)
    const double t = m.blob.intersect(Ray{vec(o), dir * inv}, tmin * len, tmax * len, s.lists);
    return t < kInf ? t * inv : kInf;
}

Surface fill(const Model& m, const D3& o, const D3& d, double t) {
    const Vec3 dir = vec(d);
    const double len = unit_scale(dir);
    Hit h;
    if (len == 1) m.blob.fill(Ray{vec(o), dir}, t, h);
    else m.blob.fill(Ray{vec(o), dir / len}, t * len, h);
    return {d3(h.p), d3(h.ng), d3(h.ns), h.scale, h.err};
}

double field(const Model& m, const D3& p) { return m.blob.field(vec(p)); }

Far far_field(const Model& m, const D3& p, double rel, bool gradient) { return m.blob.far_query(vec(p), rel, gradient); }

bool contains(const Model& m, const D3& p) { return m.blob.contains(vec(p)); }

}  // namespace lentis::blob_model
