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
// converted (a double module's is unit to double's: len is 1 within an ulp).
double intersect(const Model& m, const D3& o, const D3& d, double tmin, double tmax, Scratch& s) {
    Vec3 dir = vec(d);
    double len = length(dir);
    double t = m.blob.intersect(Ray{vec(o), dir / len}, tmin * len, tmax * len, s.lists);
    return t < kInf ? t / len : kInf;
}

Surface fill(const Model& m, const D3& o, const D3& d, double t) {
    Vec3 dir = vec(d);
    double len = length(dir);
    Hit h;
    m.blob.fill(Ray{vec(o), dir / len}, t * len, h);
    return {d3(h.p), d3(h.ng), d3(h.ns), h.scale, h.err};
}

double field(const Model& m, const D3& p) { return m.blob.field(vec(p)); }

Far far_field(const Model& m, const D3& p, double rel, bool gradient) { return m.blob.far_query(vec(p), rel, gradient); }

bool contains(const Model& m, const D3& p) { return m.blob.contains(vec(p)); }

}  // namespace lentis::blob_model
