// blob.hpp - isosurfaces of a sum of 1/r^2 point potentials (metaballs).
//
// This file: the field, the normals, the Blob type and its public queries;
// the zone march is defined in blob_zones.hpp, the exact march in
// blob_exact.hpp, the SIMD helpers of its O(N) loops in ../simd.hpp.
//
// Field:   F(p) = sum_i s_i R^2 / |p - c_i|^2,   surface F(p) = threshold T.
// Written per source in the normalised variable y_i = |p - c_i|^2 T / (|s_i| R^2)
// the contribution is sign(s_i) T / y_i, so one source with s = T is the
// sphere y = 1, |p - c| = R.
//
// method "zones" (the Codermind tutorial's march): 1/y is replaced by the
// piecewise-linear function g_N through the knots (N, 0) and (N/k, k/N) for
// k = 2..N, extended linearly inside y < 1 and zero outside y >= N. Each knot
// is a sphere around the source, and along a ray y is quadratic in t, so
// between consecutive knot crossings the approximate field is a quadratic in
// t and the surface is found by solving it exactly. N = 10 is the tutorial's
// table (its constants 10, 5, 3.33333, ... are N/k). Since g_N(1) = 1 exactly,
// a single source is exactly the sphere of radius R sqrt(s/T).
//
// method "exact": the true field. The first crossing along a ray is found by
// proving ray segments free of the surface with rigorous bounds, then
// locating the crossing on the exact field. In w_i = s_i R^2 / T the field
// is F = sum w_i / |p - c_i|^2 and the surface F = 1.
//
//  * Node bounds (the 1/r^2 analogue of a multipole bound). For the weights
//    of one sign of a tree node, with sum W, centroid m, second moment
//    S2 = sum |w_i| |c_i - m|^2 and radius rho >= |c_i - m|: for a point at
//    distance D > rho from m, write u_i = c_i - m, x_i = |u_i| / D. The
//    generating function of the Chebyshev polynomials of the second kind,
//    1 / (1 - 2 x t + x^2) = sum_n U_n(t) x^n, gives
//        sum_i w_i / |p - c_i|^2 = sum_i (w_i / D^2) sum_n U_n(cos g_i) x_i^n.
//    The n = 0 terms sum to W / D^2; the n = 1 terms, 2 (e . sum_i w_i u_i)
//    / D^3, vanish about the centroid; |U_n| <= n + 1 bounds the rest by
//        sum_i (w_i / D^2) sum_{n>=2} (n + 1) x_i^n
//          = sum_i (w_i / D^2) x_i^2 (3 - 2 x_i) / (1 - x_i)^2
//          <= g(rho / D) S2 / D^4,   g(q) = (3 - 2q) / (1 - q)^2
//    (g increases on [0, 1)). So the node's sum lies within W/D^2 +- g S2/D^4:
//    a relative error of second order in rho/D, where the bound sphere
//    W / (D - rho)^2 of the previous version was first order (4x at rho/D =
//    1/2). The upper bound decreases with D, so over a segment it is taken at
//    the segment point nearest m; the lower bound used for the other sign is
//    max(W / (Df + rho)^2, W / Df^2 - g(rho/Dn) S2 / Dn^4) with Df, Dn the
//    farthest and nearest distances. Nodes with rho >= 0.7 D are opened.
//  * A segment bound: an upper bound of F (of -F for rays that start inside
//    and look for the exit) over a ray segment, from the root's children
//    down: nodes near the segment are opened, leaves enter source by source
//    (w / d_near^2, or w / d_far^2 for the other sign), and of the nodes
//    bounded whole those with the largest remainder g S2 / D^4 are opened
//    first, up to 48 openings, until the bound proves the segment free or
//    opening cannot (the bound without any remainder still fails). Its
//    cost is the number of nodes and sources near the segment: on a cloud
//    of constant shape (radius ~ 1/sqrt(N)) that grows like N^(1/3), and
//    at small N it is the whole tree.
//  * The march bounds the whole span first (most misses end there), then
//    halves what is not proved free, down to 2 r_min (r_min the smallest
//    source radius R sqrt(|s|/T), floored at 1e-6 of the largest: see
//    prepare()). The whole span's bound is kept as a list of its nodes and
//    sources (BlobSegmentBound), and each half is bounded from its parent's
//    list instead of from the tree root: a share over a sub-segment is at
//    most the share over the segment, so re-bounding the parent's entries
//    is a bound. Entries whose share can still tighten by little, |w|
//    (1/d_near^2 - 1/d_far^2) summing to at most 1/8 per halving, are
//    settled into a constant at their current share, so the lists shrink to
//    what is near the segment (lists of at most 32 entries are re-bounded
//    whole: there the settling cost more than it saved).
//  * There a window of length 4 r_min takes over. The sources within 8
//    window lengths of it (at most 64; the window shrinks where they crowd)
//    are summed exactly at every evaluation; the rest, the far field, enters
//    through its Taylor polynomial of degree 2 about an anchor t0, summed
//    exactly (one O(N) pass, SoA, two sources per SSE2 vector) per anchor,
//    with the remainder K3 |t - t0|^3 / 6, K3 = sum 24 |w_i| / d_i^5 over the
//    far sources (d_i their distance to the window; along a line,
//    |d^3/dt^3 w / (tau^2 + b^2)| = 24 |w tau (b^2 - tau^2)| / (tau^2 + b^2)^4
//    <= 24 |w| / (tau^2 + b^2)^(5/2)). The first anchor goes where the
//    crossing is expected; a new one is taken when the remainder is what
//    stops the march. Inside the window, segments are proved free by the
//    exact per-source maxima of the near list plus the polynomial's maximum
//    plus the remainder, so the bound closes in on the crossing.
//  * Feature rule (as before): where no bound proves a step of `feature` =
//    max(1e-5 r_min, 4 tolerance) free, the field at its end decides. So the
//    first crossing is found unless the surface dips in and out within less
//    than `feature` along the ray (a tangent graze that shallow).
//  * The crossing is then refined by Newton on the window model inside the
//    bracket; the result is a point proved past the surface within
//    `tolerance` of a point proved before it, on the true field.
//  Rigour: every bound above holds in exact arithmetic; rounding is covered
//  by explicit margins (node moments and radii inflated, the residual
//  dipole of the rounded centroid bounded, sums compared with a relative
//  margin, the O(N) sums with an N eps allowance), not interval arithmetic.
//  Cost (benchmarks/blob_scaling.py): a miss costs one tree bound of the
//  whole span and about one re-bound list; a hit ~15 re-bound lists, one
//  window with 1-2 O(N) passes, and the O(N) normal. No step can fail to
//  make progress (every iteration advances by at least `feature` or halves
//  a segment that has a floor); a
//  cap of 1e6 iterations remains, and a ray that reaches it is returned as
//  a miss and counted in BlobScratch::unresolved.
//
// Acceleration: a bounding-sphere tree over the sources (bvh.hpp). For
// "zones" it is collapsed into a 4-wide tree of boxes (blob_boxes.hpp), which
// finds the sources whose outer zone sphere a ray may meet, so a ray costs
// what the sources along it cost, not all of them; for "exact" it carries the
// moments above. Exact field values and normals are O(N) SoA
// loops.
//
// Two normals (docs/conventions.md). The SHADING normal is the normalised
// gradient of the TRUE field at the hit point for both methods, as the
// tutorial computes it whatever found the hit, so refraction through a zone
// blob is smooth across its shells. The GEOMETRIC normal is that of the
// surface intersected (the zone approximation's gradient for "zones"): ray
// offsets and the side a ray leaves on use it, so a spawned ray starts on the
// side of the surface it actually hit.
// The shading normal is the gradient through the source tree with a rigorous
// bound (blob_far.hpp: per-sign monopoles about the weight centroids, bounded
// by the second-order Taylor remainder, nodes opened largest bound first
// until |error| <= kNormalRel |grad F|), so its direction is within
// kNormalRel rad of the true one; blobs under kFarMin sources, and points
// where the tree would cost more, take the O(N) SIMD sum (exact to
// rounding). The exact method's test of a ray's start point (inside or out)
// goes the same way, deciding F against 1 through the tree.
//
// Thread safety: intersect() is const; the per-ray lists (zone events, the
// exact method's bound lists and near list) live in a caller-owned BlobScratch
// whose capacity is reused between rays: no allocation per ray after warm-up.
#pragma once

#include <utility>
#include <vector>

#include "../bvh.hpp"
#include "../simd.hpp"
#include "blob_boxes.hpp"
#include "blob_model.hpp"
#include "hit.hpp"
#include "blob_scratch.hpp"

LENTIS_NAMESPACE_BEGIN

// Blobs are computed in double in every module, which reaches this Blob
// through shapes/blob_model.hpp (why there) and shapes/blob_shape.hpp.
static_assert(kDouble, "shapes/blob.hpp is built in double only, in shapes/blob_model.cpp");

// exact: one sign's weights (0 positive, 1 negative, as magnitudes) of a
// tree node, with what a traversal needs on one cache line
struct alignas(64) BlobNodeSide {
    Vec3 m;             // weight centroid
    Real W = 0;       // weight sum
    Real S2 = 0;      // sum |w| |c - m|^2
    Real rho = 0;     // bound of |c - m|
    Real dip = 0;     // bound of the dipole moment about the rounded centroid
    int link = 0;       // inner node: right child; leaf: first source (tree order)
    short count = 0;    // leaf: number of sources; 0 for an inner node (leaves hold at most kExactLeaf)
    bool other = false; // the node has weights of the other sign too
};
static_assert(sizeof(BlobNodeSide) == 64, "one cache line a node side (two per tree node, both methods)");

struct Blob {
    std::vector<Vec3> centers;
    std::vector<Real> strengths;  // s_i
    Real radius = 1;              // R
    Real threshold = 1;           // T
    int zones = 10;                 // N
    BlobMethod method = BlobMethod::Zones;
    Real tolerance = 0;           // exact: absolute distance tolerance
    int material = 0;
    int object_id = 0;

    // derived by prepare()
    std::vector<Real> knot_y;     // y at sphere j, j = 0..N-2 (N/(j+1))
    std::vector<Real> slope, icept;  // g_N = slope_j y + icept_j inside sphere j
    std::vector<Real> dslope, dicept;  // their steps at sphere j (slope_j - slope_{j-1}, slope_{-1} = 0)
    std::vector<Real> knot_pad;        // knot_y padded with -1 to whole vectors (no sphere there)
    std::vector<Real> inv_k;      // per source T/(|s_i| R^2): y = inv_k |p-c|^2
    std::vector<Real> w;          // per source s_i R^2 / T (normalised weight)
    SphereTree tree;                // over sources: outer zone spheres (zones) or points (exact)
    BlobBoxTree boxes;              // zones: the same tree as 4-wide boxes, for culling rays (blob_boxes.hpp)
    Vec3 bound_center;
    Real bound_radius = 0;        // sphere containing every zone / bracket sphere
    Real scale = 0;
    Real r_min = kInf;            // smallest source sphere radius R sqrt(|s|/T)
    int n_pos = 0;
    std::vector<BlobNodeSide> side[2];          // exact: per sign, per tree node
    std::vector<Real> ex, ey, ez, ew, eaw;    // exact: centres, w, |w| in tree order (SoA)

    // zones: the knots' crossings are found this many at a time (the module's vector)
#if LENTIS_VECTOR_EXT
    static constexpr size_t kKnotLanes = kLanes;
#else
    static constexpr size_t kKnotLanes = 1;
#endif
    // zones: blobs of at most this many sources test them all, without the boxes
    static constexpr size_t kDirectSources = 8;
    // zones: up to this many sources' crossings are merged on the fly, more are sorted
    static constexpr size_t kMergeBlocks = 8;
    // exact: sources per tree leaf. The segment bounds cost node visits
    // more than source sums: on the same-shape cloud (blob_scaling) 16 a
    // leaf is 1.6-1.9x faster than the zone tree's 4 at 100-10,000 sources,
    // 32 is slower at 100 and on the sheet.
    static constexpr int kExactLeaf = 16;
    // exact: tuning of the march (see the header); none affects rigour
    static constexpr Real kOpen = 0.7;     // a node is bounded whole if rho < kOpen * distance
    static constexpr int kBudget = 48;       // node openings per segment bound
    static constexpr Real kSettle = 2e-5;  // nodes with smaller remainders are never opened
    static constexpr Real kSettleBudget = 1.0 / 8;  // tightening given up per segment halving
    static constexpr size_t kSettleMin = 32;          // lists this short are re-bounded whole
    static constexpr int kMaxSplit = 60;     // segment halvings before the window march takes whatever is left
    static constexpr Real kLocal = 2.0;    // window march below segments of kLocal * r_min
    static constexpr Real kWindow = 2.0;   // window length, in units of kLocal * r_min
    static constexpr Real kNear = 8.0;     // near list radius, in window lengths
    static constexpr int kMaxNear = 64;      // longest near list before the window is shortened
    static constexpr int kMaxAnchors = 6;    // Taylor anchors per window before falling to feature steps
    static constexpr long kMaxIter = 1000000;
    static constexpr Real kResolve = 1e-6; // floor of r_min, relative to the largest source radius
    // the exact march's distance tolerance when none is given, relative to r_min
    static constexpr Real kDefaultTolerance = 1e-8;

    Blob() = default;
    // the blob of a spec's sources and knobs, prepared; the spec's arrays are
    // taken over or freed first (a million sources: 32 MB less at the peak)
    Blob(blob_model::Spec&& spec, int material_, int object_id_)
        : strengths(std::move(spec.strengths)), radius(spec.radius), threshold(spec.threshold), zones(spec.zones),
          method(spec.method), tolerance(spec.tolerance), material(material_), object_id(object_id_) {
        centers.reserve(spec.centers.size());
        for (const auto& c : spec.centers) centers.push_back({c[0], c[1], c[2]});
        std::vector<blob_model::D3>().swap(spec.centers);
        prepare();
    }

    // Derives everything the queries read from the sources and the knobs.
    void prepare() {
        drop_null_sources();
        prepare_zone_table();
        prepare_weights();
        // The tree over the sources: around their outer zone spheres (zones)
        // or their centres (exact); the radii are dropped once it is built
        // (a million sources: 8 MB less at the peak, which prepare_moments sets).
        const size_t n = centers.size();
        {
            std::vector<Real> tree_r(n, 0.0);
            if (method == BlobMethod::Zones)
                for (size_t i = 0; i < n; ++i) tree_r[i] = std::sqrt(zones / inv_k[i]);
            tree.build(centers, tree_r, w, method == BlobMethod::Exact ? kExactLeaf : SphereTree::kLeaf);
        }
        prepare_moments();  // both methods: shading normals use the true field
        prepare_step_scale();
        if (n_pos == 0) { bound_radius = -1; return; }
        prepare_bound();
        if (method == BlobMethod::Zones)
            boxes.build(tree, centers, [&](int i) { return std::sqrt(zones / inv_k[i]); }, scale);
        if (tolerance <= 0) tolerance = kDefaultTolerance * (std::isfinite(r_min) ? r_min : radius);
    }

    // The zone table: knots y_0 = N, y_j = N/(j+1), values v(y_0) = 0 and
    // v(y_j) = (j+1)/N for j >= 1, linear in between.
    void prepare_zone_table() {
        blob_model::ZoneTable z = blob_model::zone_table(zones);
        knot_y = std::move(z.knot_y);
        slope = std::move(z.slope);
        icept = std::move(z.icept);
        const size_t nk = knot_y.size();
        dslope.resize(nk);
        dicept.resize(nk);
        for (size_t j = 0; j < nk; ++j) {
            dslope[j] = slope[j] - (j ? slope[j - 1] : Real(0));
            dicept[j] = icept[j] - (j ? icept[j - 1] : Real(0));
        }
        knot_pad = knot_y;
        knot_pad.resize((nk + kKnotLanes - 1) / kKnotLanes * kKnotLanes, Real(-1));
    }

    // Per source: y = inv_k |p - c|^2 and the normalised weight w.
    void prepare_weights() {
        const size_t n = centers.size();
        inv_k.resize(n);
        w.resize(n);
        n_pos = 0;
        const Real rr = radius * radius;
        for (size_t i = 0; i < n; ++i) {
            inv_k[i] = threshold / (std::fabs(strengths[i]) * rr);
            w[i] = strengths[i] * rr / threshold;
            if (strengths[i] > 0) ++n_pos;
        }
    }

    // r_min sets the exact march's step scale and the default tolerance.
    // It is floored at kResolve of the largest source radius: a source of
    // strength 1e-300 next to ones of strength 1 (a sphere 1e-150 as large)
    // would otherwise shrink every step to nothing and run the march into
    // its iteration cap. Its field still enters every bound; only surface
    // pieces thinner than the feature size are not resolved (as stated there).
    void prepare_step_scale() {
        r_min = kInf;
        Real r_max = 0;
        for (Real k : inv_k)
            if (std::isfinite(k)) {
                r_min = std::min(r_min, Real(1.0) / std::sqrt(k));
                r_max = std::max(r_max, Real(1.0) / std::sqrt(k));
            }
        if (r_max > 0) r_min = std::max(r_min, kResolve * r_max);
    }

    // A sphere around every positive source's reach, and the scale of the
    // hit points' rounding.
    // Where the surface can be. Zones: inside the outer knot spheres of the
    // positive sources (outside them the approximate field of positive
    // sources is zero). Exact: F >= T needs some positive source with
    // s_i R^2 / d^2 >= T / n_pos.
    Real reach(size_t i) const {
        return std::sqrt((method == BlobMethod::Zones ? Real(zones) : Real(n_pos)) / inv_k[i]);
    }

    void prepare_bound() {
        Vec3 lo{kInf, kInf, kInf}, hi{-kInf, -kInf, -kInf};
        for (size_t i = 0; i < centers.size(); ++i) {
            if (strengths[i] <= 0) continue;
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], centers[i][a] - reach(i));
                hi[a] = std::max(hi[a], centers[i][a] + reach(i));
            }
        }
        bound_center = 0.5 * (lo + hi);
        bound_radius = 0;
        for (size_t i = 0; i < centers.size(); ++i)
            if (strengths[i] > 0)
                bound_radius = std::max(bound_radius, length(centers[i] - bound_center) + reach(i));
        bound_radius *= 1 + ulps_of(1e-9);  // margin over the rounding of the entry point
        scale = max_abs(bound_center) + bound_radius;
    }

    // Approximate (zones) or exact field divided by the threshold, at p.
    Real field(Vec3 p) const {
        if (method == BlobMethod::Exact) return exact_field(p);
        Real f = 0;
        tree.query_point(p, [&](int i) { f += zone_value(i, p); });
        return f;
    }

    // A source of strength 0 adds nothing to the field anywhere; kept, its
    // 0 * 1/0 at its own centre would be NaN in the O(N) sums (a ray through
    // it then ran the exact march into its iteration cap).
    void drop_null_sources() {
        size_t k = 0;
        for (size_t i = 0; i < centers.size(); ++i)
            if (strengths[i] != 0) { centers[k] = centers[i]; strengths[k] = strengths[i]; ++k; }
        centers.resize(k);
        strengths.resize(k);
    }

    bool contains(Vec3 p) const { return field(p) > Real(1.0); }
    Real size() const { return std::max(bound_radius, Real(0.0)); }

    // Outward geometric normal: minus the gradient of the field being
    // intersected (the zone approximation for "zones"), the normal of the
    // surface the hit lies on, which ray offsets and sidedness use.
    Vec3 zone_normal(Vec3 p) const {
        Vec3 g;
        auto add = [&](int i) {
            Vec3 r = p - centers[i];
            Real y = inv_k[i] * length_sq(r);
            if (y == 0) return;
            Real sg = strengths[i] > 0 ? 1.0 : -1.0;
            int j = zone_of(y);
            if (j < 0) return;
            Real dfdy = sg * slope[j];     // d(contribution)/dy
            g += (dfdy * 2 * inv_k[i]) * r;  // dy/dp = 2 inv_k r
        };
        tree.query_point(p, add);
        return normalize(-g);
    }

    // Outward shading normal: minus the gradient of the TRUE field, for both
    // methods (the tutorial's n ~ sum_i s_i R^2 (p - c_i) / |p - c_i|^4),
    // through the source tree within kNormalRel of its magnitude (blob_far.hpp).
    Vec3 shading_normal(Vec3 p) const;

    // ------------------------------------------------------------ far field
    // F and grad F at a point with bounds of their errors (blob_far.hpp)
    struct FarTerm {
        Real f = 0;
        Vec3 g;
        Real f_err = 0, g_err = 0;  // |F~ - F| <= f_err, |grad~ - grad F| <= g_err
        Real f_mag = 0, g_mag = 0;  // sums of |terms| (the rounding allowance)
        int visits = 0;             // tree nodes visited (0: the O(N) sum answered)
        bool exact = false;         // the O(N) sum answered (exact to rounding)
        void add(const FarTerm& o);
    };
    static constexpr int kFarF = 1, kFarG = 2, kFarBounds = 4;  // what the O(N) fallback computes
    // a node is bounded whole if rho < kFarOpen * distance. The first descent
    // (every node too close opened) sets most of the cost: on the same-shape
    // cloud's hits it took ~1,100 visits at 0.5 on 10^5 sources, ~530 at 0.7
    // (then 3x faster than the O(N) sum; 20x on 10^6); the larger remainder
    // bounds at 0.7 (J = 5.8 against 1.8) cost few openings.
    static constexpr Real kFarOpen = 0.7;
    // A node visit (two signs' monopoles and bounds, a heap push and pop)
    // costs about what kFarCost sources of the O(N) SIMD sum cost, so the
    // tree may visit N / kFarCost nodes before the O(N) sum answers; blobs
    // under kFarMin sources go to the O(N) sum directly. Measured on the
    // same-shape cloud's image (160x120, 4 spp, one thread, AMD EPYC, CPU
    // time): with the terms kept and small subtrees summed (below), the 1e-3
    // normal at 10,000 sources takes ~300 visits (at most ~470) and the image
    // costs 0.95x the O(N) sum's; at 1,000 sources 1.2-1.9x. Hence kFarMin
    // 8,192 (it was 16,384 when a normal through the tree took ~3x the
    // instructions it takes now: callgrind, 190k against 64k per normal), and
    // kFarCost 16: the budget then covers the visits the 1e-3 normal takes
    // there (625 at 10,000 sources; at 24 some normals ran out and paid both).
    static constexpr int kFarMin = 8192;
    static constexpr int kFarCost = 16;
    // Nodes over at most this many sources are summed exactly rather than
    // opened: near p the tree's last levels were most of the visits (opening
    // a node of 16 sources takes up to 6 visits, each costing about what
    // summing 4-8 sources costs). On the cloud of 10,000 sources this cut
    // the normal's instructions by 25% (callgrind).
    static constexpr int kFarSum = 16;
    static constexpr int kFarHeap = 2048;   // nodes bounded whole at once, at most (16 bytes each, on the stack)
    // the shading normal's gradient error, relative to its magnitude (~ rad)
    static constexpr Real kNormalRel = 1e-3;
    // Opens nodes (largest key first) until done(total) or the O(N) sum is
    // cheaper; `done` is one of the BlobFar* requests of blob_far.hpp.
    template <class Done>
    FarTerm far_field(Vec3 p, Done&& done) const;
    // F > 1 at p (the exact method's start point), decided through the tree where it can be
    bool exact_inside(Vec3 p) const;
    // far_field as the bindings see it (tests, benchmarks): bounds and O(N) fallback included
    blob_model::Far far_query(Vec3 p, double rel, bool gradient) const;

    bool bounding_sphere(Vec3& c, Real& r) const {
        c = bound_center;
        r = std::max(bound_radius, Real(0.0));
        return true;
    }

    // out of line: see LENTIS_NOINLINE (math.hpp)
    LENTIS_NOINLINE Real intersect(const Ray& r, Real tmin, Real tmax, BlobScratch& scratch) const {
        if (bound_radius < 0) return kInf;
        // reject rays that miss the bounding sphere
        Vec3 oc = r.o - bound_center;
        Real b = dot(oc, r.d);
        Real disc = bound_radius * bound_radius - length_sq(oc - b * r.d);
        if (disc < 0) return kInf;
        Real sq = std::sqrt(disc);
        Real t_in = std::max(tmin, -b - sq), t_out = std::min(tmax, -b + sq);
        if (t_in >= t_out) return kInf;
        // Re-origin the ray at the bounding sphere when it starts outside:
        // the shell quadratics are then built from distances of the order of
        // the blob, not of the camera distance (whose square would swamp them).
        Real shift = std::max(Real(0.0), -b - sq);
        Ray rr{shift > 0 ? r.at(shift) : r.o, r.d};
        Real t = method == BlobMethod::Zones ? intersect_zones(rr, tmin - shift, tmax - shift, scratch)
                                               : intersect_exact(rr, t_in - shift, t_out - shift, shift > 0 && tmin <= shift, scratch);
        return t < kInf ? t + shift : kInf;
    }

    // The hit at t: the geometric normal of the surface intersected, and the
    // shading normal of the true field (the same vector for "exact").
    void fill(const Ray& r, Real t, Hit& h) const {
        h.p = r.at(t);
        Vec3 ns = shading_normal(h.p);
        Vec3 ng = method == BlobMethod::Exact ? ns : zone_normal(h.p);
        h.ng = length_sq(ng) > 0 ? ng : -r.d;
        h.ns = length_sq(ns) > 0 ? ns : h.ng;
        h.scale = scale;
        h.err = method == BlobMethod::Exact ? tolerance : Real(0.0);
    }

private:
    // innermost zone sphere containing normalised radius y, or -1 outside all
    int zone_of(Real y) const;

    // g_N at normalised radius y: the approximate 1/y, 0 outside every sphere
    Real zone_g(Real y) const;
    // source i's approximate share at p: sign(s_i) g_N(y_i)
    Real zone_value(int i, Vec3 p) const;

    // Crossings of one source's shells come out sorted: entries move inwards
    // (t0 grows from shell to shell), exits outwards. So each source adds a
    // sorted block, and the walk takes the blocks' heads in t order as it
    // goes (a tenth of codermind4's time went to a sort, then a fifth of the
    // march to merging and copying events past the first root).
    Real intersect_zones(const Ray& r, Real tmin, Real tmax, BlobScratch& scratch) const;

    // How many of a source's spheres the ray crosses within (tmin, tmax),
    // with their half chords sqrt(r_j^2 - perp2) in sq[0..]: the spheres
    // are nested and their chords shrink inwards (monotone in rounding too),
    // so the ones crossed in range are a prefix, found a vector at a time.
    size_t crossed_knots(const ZoneSource& m, Real tmin, Real tmax, Real* sq) const;

    // The walk over the crossings in t order: the field's quadratic between
    // neighbouring crossings, its smallest root in (tmin, tmax) or kInf.
    // `next()` yields the index of the next crossing in scratch.events, or
    // SIZE_MAX when none is left.
    template <class Next>
    static Real walk_zones(const std::vector<BlobEvent>& ev, Real tmin, Real tmax, Next&& next);

    // Smallest root of A t^2 + B t + C in [lo, hi] and > tmin, or kInf. The
    // quadratic is re-centred at lo to keep the coefficients well scaled.
    static Real smallest_root_in(Real A, Real B, Real C, Real lo, Real hi, Real tmin);

    // ---------------------------------------------------------------- exact

    static Real sq(Real x) { return x * x; }

    // squared distances from c to the nearest and to the farthest point of
    // the ray segment r(t), t in [ta, tb]
    static Real near_dist2(const Ray& r, Real ta, Real tb, Vec3 c);
    static Real far_dist2(const Ray& r, Real ta, Real tb, Vec3 c);

    // Sources in tree (leaf) order, SoA, and per node and sign the moments,
    // bottom-up (children have larger indices than their parent).
    void prepare_moments();

    // One node's share of an upper bound of sg*F over the ray segment
    // [ta, tb] (P: the side of the sign sought); false if the node is too
    // close to the segment to be bounded as a whole, and must be opened.
    // Derivation in the header.
    bool node_bound(const Ray& r, Real ta, Real tb, int k, int P, BlobBoundItem& it) const;

    // An upper bound of sg*F (F for sg = +1, -F for sg = -1) over the ray
    // segment [ta, tb], kept as a list for the march (BlobSegmentBound): on
    // the whole span from the tree (parent null), on a sub-segment from its
    // parent's entries re-bounded there. Nodes enter through their centroid
    // bounds, sources in opened leaves exactly (w/d_near^2 for the sign
    // sought, w/d_far^2 for the other); entries that can still tighten by at
    // most kSettleBudget in all are settled into a constant; then the nodes
    // with the largest remainders are opened, up to a budget, until the bound
    // proves sg*F < sg or opening cannot help (the bound without any
    // remainder still fails). Every share of a sub-segment is at most its
    // share of the parent segment, so the list stays a bound.
    BlobSegmentBound bound_segment(const Ray& r, Real ta, Real tb, int sg, const BlobSegmentBound* parent,
                                   BlobScratch& sc) const;
    // the bound at the single point r(t) (the side a ray starts on): proved or not, nothing kept
    bool proves_point(const Ray& r, Real t, int sg, BlobScratch& sc) const;
    // sg * w / d^2 at the nearest (the sign sought) or farthest point of the segment
    Real source_share(const Ray& r, Real ta, Real tb, int q, int sg) const;
    // nodes under `root` bounded whole (on_node) or, in opened leaves, sources (on_source)
    template <class OnSource, class OnNode>
    void walk_bound(const Ray& r, Real ta, Real tb, int root, int P, OnSource&& on_source,
                    OnNode&& on_node) const;
    // a leaf's sources (tree order), as bound entries
    template <class OnSource>
    void leaf_sources(const BlobNodeSide& leaf, OnSource&& on_source) const;
    // How much an entry's share can still tighten on sub-segments of [ta, tb]:
    // |w| (1/d_near^2 - 1/d_far^2), for a node at its centroids. It only
    // chooses what to settle: an entry settled at its share stays a bound.
    static Real tightening(const Ray& r, Real ta, Real tb, Vec3 c, Real w);
    // the largest of a few cuts under which the entries' tightenings sum to
    // at most kSettleBudget (the tightenings left in BlobScratch::bound_gain)
    Real settle_cut(const Ray& r, Real ta, Real tb, int P, size_t src0, BlobScratch& sc) const;
    // a bound's running sum, its magnitude (for the rounding margin) and its nodes' remainders
    struct BoundSums {
        Real h = 0, mag = 0, err = 0;
        void add(Real v);
        void add(const BlobBoundItem& it);
        bool proves(int sg) const;
        bool hopeless(int sg) const;
    };
    // source q as an entry of the bound being built: its share, index and sum
    void add_source(const Ray& r, Real ta, Real tb, int q, int sg, BoundSums& sums, BlobScratch& sc) const;
    // entries under the cut into out.settled, the rest compacted in place; the sums of the rest
    BoundSums settle(const Ray& r, Real ta, Real tb, int P, BlobSegmentBound& out, BlobScratch& sc) const;
    // the nodes with the largest remainders opened while that can prove the segment; sums re-summed
    void open_remainders(const Ray& r, Real ta, Real tb, int sg, const BlobSegmentBound& out, BoundSums& sums,
                         BlobScratch& sc) const;

    // The exact field and its first two derivatives along direction d at p,
    // summed over the sources [lo, hi) (tree order): a branch-free loop over
    // the SoA copies, two sources per SSE2 vector with vector extensions.
    struct Taylor { Real f = 0, f1 = 0, f2 = 0, abs = 0; };
    void taylor_range(Vec3 p, Vec3 d, size_t lo, size_t hi, Taylor& out) const;

    // the exact normalised field at p
    Real exact_field(Vec3 p) const;

    // the gradient of the exact normalised field at p
    Vec3 exact_gradient(Vec3 p) const;

    // a node's monopoles with their bounds at p; false if a sign's rho >= kFarOpen D
    bool far_node(Vec3 p, int k, FarTerm& t) const;
    // a leaf's sources summed exactly into t
    void far_leaf(Vec3 p, const TreeNode& leaf, FarTerm& t) const;
    // the sources [lo, hi) (tree order) summed exactly into t
    void far_sum(Vec3 p, int lo, int hi, FarTerm& t) const;
    // node k's sources, if k is a leaf or an inner node over at most kFarSum
    // sources (tree order is contiguous under a node): their range, else false
    bool small_subtree(int k, int& lo, int& hi) const;
    // the O(N) sums (what `needs` asks for), with the rounding allowance if kFarBounds
    FarTerm far_exact(Vec3 p, int needs) const;

    // A window [wa, wb] of the ray near the surface. The sources within
    // kNear (wb - wa) of it (the near list, in the scratch) are summed
    // exactly at every evaluation; the others (the far field) through their
    // Taylor polynomial of degree 2 about an anchor t0, summed exactly once
    // per anchor, with remainder K3 |t - t0|^3 / 6 (K3 bounds |far'''| on the
    // window) plus a rounding allowance E0.
    struct Window {
        Real wa = 0, wb = 0;
        Real t0 = 0, A = 0, B = 0, C = 0, K3 = 0, E0 = 0;
        Real far_estimate = 0;  // rough far field at wa, to place the first anchor
    };

    bool collect_near(const Ray& r, Window& L, BlobScratch& sc, size_t max_near) const;

    // the far field's Taylor coefficients about t0: every source not near
    void anchor(const Ray& r, Window& L, Real t0, const BlobScratch& sc) const;

    // Where the window's crossing is expected: Newton on the near sum plus
    // the far field's estimate at wa (a guide for placing the anchor)
    Real expected_crossing(const Window& L, const BlobScratch& sc) const;

    // the near sum at t, its derivative, and the sum of |terms|
    static void near_value(const BlobScratch& sc, Real t, Real& f, Real& df, Real& mag);

    // F(t) lies within m +- err; dm is the model's derivative
    void model_at(const Window& L, const BlobScratch& sc, Real t, Real& m, Real& dm, Real& err) const;

    // +1: past the surface for sure (sg (F - 1) >= 0), -1: before it, 0: undecided
    int classify(const Window& L, const BlobScratch& sc, Real t, int sg) const;

    // an upper bound of sg F over [a, b] inside the window
    Real window_bound(const Window& L, const BlobScratch& sc, Real a, Real b, int sg) const;

    struct LocalResult { int state; Real t, step; };  // state 1: hit at t; 0: free up to t; -1: gave up

    // [a, b] bounded from `parent`: free, else marched in halves
    LocalResult march_segment(const Ray& r, Real a, Real b, Real t_end, int sg, const BlobSegmentBound& parent,
                              BlobScratch& sc, long& iters, int depth) const;
    // [a, b], which `here` does not prove free: its halves, or below l_loc the window march
    LocalResult march_unproved(const Ray& r, Real a, Real b, Real t_end, int sg, const BlobSegmentBound& here,
                               BlobScratch& sc, long& iters, int depth) const;

    // The march through one window that starts at t (free) after the tree
    // bound failed on [t, t + l_fail].
    LocalResult local_march(const Ray& r, Real t, Real l_fail, Real t_end, int sg, BlobScratch& sc, long& iters) const;

    // The crossing in [a, b] (a before it, b past it) to `tolerance`: Newton
    // on the window model inside the shrinking bracket; once it has
    // converged, two points straddling the estimate close the bracket.
    // Returns a point past the surface within `tolerance` of one before it.
    Real refine(const Ray& r, Window& L, const BlobScratch& sc, Real a, Real b, int sg) const;

    Real l_loc() const { return kLocal * r_min; }
    Real feature_size() const { return std::max(Real(1e-5) * r_min, 4 * tolerance); }

    // The first crossing of F = 1 along the ray in [t, t_end] (header).
    Real intersect_exact(const Ray& r, Real t, Real t_end, bool outside_known, BlobScratch& sc) const;
};

LENTIS_NAMESPACE_END

#include "blob_zones.hpp"
#include "blob_exact.hpp"
#include "blob_far.hpp"
