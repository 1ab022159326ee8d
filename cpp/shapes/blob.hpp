// blob.hpp - isosurfaces of a sum of 1/r^2 point potentials (metaballs).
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
//    opening cannot (the bound without any remainder still fails). The
//    cost depends on how close the segment passes to sources, not on N.
//  * The march tries the whole span first (most misses end there), then
//    segments that double when proved free and shrink 4x when not, down to
//    2 r_min (r_min the smallest source radius R sqrt(|s|/T), floored at
//    1e-6 of the largest: see prepare()).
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
//  Cost (benchmarks/blob_scaling.py, a jittered sheet, where the summed far
//  field is ~0.4 of the threshold): a miss costs 1-3 segment bounds of
//  O(100) nodes; a hit ~15 segment bounds, one window with 1-2 O(N) passes,
//  and the O(N) normal. No step can fail to make progress (every iteration
//  advances by at least `feature` or shrinks a step that has a floor); a
//  cap of 1e6 iterations remains, and a ray that reaches it is returned as
//  a miss and counted in BlobScratch::unresolved.
//
// Acceleration: a bounding-sphere tree over the sources (bvh.hpp). For
// "zones" it finds the sources whose outer zone sphere a ray meets, so a ray
// costs what the sources along it cost, not all of them; for "exact" it
// carries the moments above. Exact field values and normals are O(N) SoA
// loops.
//
// Two normals (docs/conventions.md). The SHADING normal is the normalised
// gradient of the TRUE field at the hit point for both methods, as the
// tutorial computes it whatever found the hit, so refraction through a zone
// blob is smooth across its shells. The GEOMETRIC normal is that of the
// surface intersected (the zone approximation's gradient for "zones"): ray
// offsets and the side a ray leaves on use it, so a spawned ray starts on the
// side of the surface it actually hit.
// The shading normal is an O(N) SIMD sum over all sources (exact_gradient),
// not a sum through the source tree. Per source the gradient is -2 w h(q),
// h(q) = q / |q|^4; a node's monopole about its centroid is exact to first
// order, and |d^2 h / de^2| = |q|^-5 |-8 cos(a) e - 4 q^ + 24 cos^2(a) q^| <=
// 28 / |q|^5 bounds the rest by 28 S2 / (D - rho)^5. On a 10,000-source sheet
// that bound came to 1.5e-3 of |grad F| at opening angle 0.2 (3e-5 rad
// measured); the 1e-6 rad the normals promise needs an angle near 0.01,
// where the tree visits about every source: the plain loop is cheaper.
//
// Thread safety: intersect() is const; the per-ray lists (zone events, the
// exact method's node heap and near list) live in a caller-owned BlobScratch
// whose capacity is reused between rays: no allocation per ray after warm-up.
#pragma once

#include <vector>

#include "../bvh.hpp"
#include "hit.hpp"
#include "scratch.hpp"

namespace lentis {

enum class BlobMethod : int { Zones = 0, Exact = 1 };

// exact: one sign's weights (0 positive, 1 negative, as magnitudes) of a
// tree node, with what a traversal needs on one cache line
struct alignas(64) BlobNodeSide {
    Vec3 m;             // weight centroid
    double W = 0;       // weight sum
    double S2 = 0;      // sum |w| |c - m|^2
    double rho = 0;     // bound of |c - m|
    double dip = 0;     // bound of the dipole moment about the rounded centroid
    int link = 0;       // inner node: right child; leaf: first source (tree order)
    int count = 0;      // leaf: number of sources; 0 for an inner node
    bool other = false; // the node has weights of the other sign too
};

struct Blob {
    std::vector<Vec3> centers;
    std::vector<double> strengths;  // s_i
    double radius = 1;              // R
    double threshold = 1;           // T
    int zones = 10;                 // N
    BlobMethod method = BlobMethod::Zones;
    double tolerance = 0;           // exact: absolute distance tolerance
    int material = 0;
    int object_id = 0;

    // derived by prepare()
    std::vector<double> knot_y;     // y at sphere j, j = 0..N-2 (N/(j+1))
    std::vector<double> slope, icept;  // g_N = slope_j y + icept_j inside sphere j
    std::vector<double> inv_k;      // per source T/(|s_i| R^2): y = inv_k |p-c|^2
    std::vector<double> w;          // per source s_i R^2 / T (normalised weight)
    SphereTree tree;                // over sources: outer zone spheres (zones) or points (exact)
    Vec3 bound_center;
    double bound_radius = 0;        // sphere containing every zone / bracket sphere
    double scale = 0;
    double r_min = kInf;            // smallest source sphere radius R sqrt(|s|/T)
    int n_pos = 0;
    std::vector<BlobNodeSide> side[2];          // exact: per sign, per tree node
    std::vector<double> ex, ey, ez, ew, eaw;    // exact: centres, w, |w| in tree order (SoA)

    // exact: tuning of the march (see the header); none affects rigour
    static constexpr double kOpen = 0.7;     // a node is bounded whole if rho < kOpen * distance
    static constexpr int kBudget = 48;       // node openings per segment bound
    static constexpr double kSettle = 2e-5;  // nodes with smaller remainders are never opened
    static constexpr double kLocal = 2.0;    // window march below segments of kLocal * r_min
    static constexpr double kWindow = 2.0;   // window length, in units of kLocal * r_min
    static constexpr double kNear = 8.0;     // near list radius, in window lengths
    static constexpr int kMaxNear = 64;      // longest near list before the window is shortened
    static constexpr int kMaxAnchors = 6;    // Taylor anchors per window before falling to feature steps
    static constexpr long kMaxIter = 1000000;
    static constexpr double kResolve = 1e-6; // floor of r_min, relative to the largest source radius

    void prepare() {
        const int N = zones;
        knot_y.assign(N - 1, 0);
        slope.assign(N - 1, 0);
        icept.assign(N - 1, 0);
        // knot values: v(y_0 = N) = 0, v(y_j = N/(j+1)) = (j+1)/N for j >= 1
        auto ky = [N](int j) { return double(N) / (j + 1); };
        auto kv = [N](int j) { return j == 0 ? 0.0 : double(j + 1) / N; };
        for (int j = 0; j < N - 1; ++j) {
            knot_y[j] = ky(j);
            double y0 = ky(j), y1 = ky(j + 1), v0 = kv(j), v1 = kv(j + 1);
            slope[j] = (v1 - v0) / (y1 - y0);
            icept[j] = v0 - slope[j] * y0;
        }
        const size_t n = centers.size();
        inv_k.resize(n);
        w.resize(n);
        n_pos = 0;
        double rr = radius * radius;
        for (size_t i = 0; i < n; ++i) {
            double s = std::fabs(strengths[i]);
            inv_k[i] = s > 0 ? threshold / (s * rr) : kInf;
            w[i] = strengths[i] * rr / threshold;
            if (strengths[i] > 0) ++n_pos;
        }
        // Bounding sphere of the region where the surface can be. Zones: the
        // outer knot spheres of the positive sources (outside them the
        // approximate field of positive sources is zero). Exact: F >= T needs
        // some positive source with s_i R^2/d^2 >= T / n_pos.
        std::vector<double> reach(n, 0.0), tree_r(n, 0.0);
        for (size_t i = 0; i < n; ++i) {
            if (strengths[i] == 0) continue;
            if (method == BlobMethod::Zones) tree_r[i] = std::sqrt(N / inv_k[i]);
            if (strengths[i] > 0)
                reach[i] = method == BlobMethod::Zones ? tree_r[i] : std::sqrt(double(n_pos) / inv_k[i]);
        }
        tree.build(centers, tree_r, w);
        prepare_moments();  // both methods: shading normals use the true field
        // r_min sets the exact march's step scale and the default tolerance.
        // It is floored at kResolve of the largest source radius: a source of
        // strength 1e-300 next to ones of strength 1 (a sphere 1e-150 as
        // large) would otherwise shrink every step to nothing and run the
        // march into its iteration cap. Its field still enters every bound;
        // only surface pieces thinner than the feature size below are not
        // resolved (as stated there).
        r_min = kInf;
        double r_max = 0;
        for (double k : inv_k)
            if (std::isfinite(k)) {
                r_min = std::min(r_min, 1.0 / std::sqrt(k));
                r_max = std::max(r_max, 1.0 / std::sqrt(k));
            }
        if (r_max > 0) r_min = std::max(r_min, kResolve * r_max);
        if (n_pos == 0) { bound_radius = -1; return; }
        Vec3 lo{kInf, kInf, kInf}, hi{-kInf, -kInf, -kInf};
        for (size_t i = 0; i < n; ++i) {
            if (strengths[i] <= 0) continue;
            for (int a = 0; a < 3; ++a) {
                lo[a] = std::min(lo[a], centers[i][a] - reach[i]);
                hi[a] = std::max(hi[a], centers[i][a] + reach[i]);
            }
        }
        bound_center = 0.5 * (lo + hi);
        bound_radius = 0;
        for (size_t i = 0; i < n; ++i)
            if (strengths[i] > 0)
                bound_radius = std::max(bound_radius, length(centers[i] - bound_center) + reach[i]);
        bound_radius *= 1 + 1e-9;  // margin over the rounding of the entry point
        scale = max_abs(bound_center) + bound_radius;
        if (tolerance <= 0) tolerance = 1e-8 * (std::isfinite(r_min) ? r_min : radius);
    }

    // Approximate (zones) or exact field divided by the threshold, at p.
    double field(Vec3 p) const {
        if (method == BlobMethod::Exact) return exact_field(p);
        double f = 0;
        tree.query_point(p, [&](int i) { f += zone_value(i, p); });
        return f;
    }

    bool contains(Vec3 p) const { return field(p) > 1.0; }
    double size() const { return std::max(bound_radius, 0.0); }

    // Outward geometric normal: minus the gradient of the field being
    // intersected (the zone approximation for "zones"), the normal of the
    // surface the hit lies on, which ray offsets and sidedness use.
    Vec3 zone_normal(Vec3 p) const {
        Vec3 g;
        auto add = [&](int i) {
            if (strengths[i] == 0) return;
            Vec3 r = p - centers[i];
            double y = inv_k[i] * length_sq(r);
            if (y == 0) return;
            double sg = strengths[i] > 0 ? 1.0 : -1.0;
            int j = zone_of(y);
            if (j < 0) return;
            double dfdy = sg * slope[j];     // d(contribution)/dy
            g += (dfdy * 2 * inv_k[i]) * r;  // dy/dp = 2 inv_k r
        };
        tree.query_point(p, add);
        return normalize(-g);
    }

    // Outward shading normal: minus the gradient of the TRUE field, for both
    // methods (the tutorial's n ~ sum_i s_i R^2 (p - c_i) / |p - c_i|^4).
    // Summed over every source (the SoA loop of exact_gradient), so it is
    // the true gradient to rounding; see the header for why not a tree sum.
    Vec3 shading_normal(Vec3 p) const { return normalize(-exact_gradient(p)); }

    bool bounding_sphere(Vec3& c, double& r) const {
        c = bound_center;
        r = std::max(bound_radius, 0.0);
        return true;
    }

    double intersect(const Ray& r, double tmin, double tmax, ThreadScratch& thread) const {
        if (bound_radius < 0) return kInf;
        BlobScratch& scratch = thread.blob;
        // reject rays that miss the bounding sphere
        Vec3 oc = r.o - bound_center;
        double b = dot(oc, r.d);
        double disc = bound_radius * bound_radius - length_sq(oc - b * r.d);
        if (disc < 0) return kInf;
        double sq = std::sqrt(disc);
        double t_in = std::max(tmin, -b - sq), t_out = std::min(tmax, -b + sq);
        if (t_in >= t_out) return kInf;
        // Re-origin the ray at the bounding sphere when it starts outside:
        // the shell quadratics are then built from distances of the order of
        // the blob, not of the camera distance (whose square would swamp them).
        double shift = std::max(0.0, -b - sq);
        Ray rr{shift > 0 ? r.at(shift) : r.o, r.d};
        double t = method == BlobMethod::Zones ? intersect_zones(rr, tmin - shift, tmax - shift, scratch)
                                               : intersect_exact(rr, t_in - shift, t_out - shift, shift > 0 && tmin <= shift, scratch);
        return t < kInf ? t + shift : kInf;
    }

    // The hit at t: the geometric normal of the surface intersected, and the
    // shading normal of the true field (the same vector for "exact").
    void fill(const Ray& r, double t, Hit& h) const {
        h.p = r.at(t);
        Vec3 ns = shading_normal(h.p);
        Vec3 ng = method == BlobMethod::Exact ? ns : zone_normal(h.p);
        h.ng = length_sq(ng) > 0 ? ng : -r.d;
        h.ns = length_sq(ns) > 0 ? ns : h.ng;
        h.scale = scale;
        h.err = method == BlobMethod::Exact ? tolerance : 0.0;
    }

private:
    // innermost zone sphere containing normalised radius y, or -1 outside all
    int zone_of(double y) const {
        if (!(y < knot_y[0])) return -1;
        // knot_y is decreasing: find the last j with y < knot_y[j]
        int lo = 0, hi = int(knot_y.size()) - 1;
        while (lo < hi) {
            int mid = (lo + hi + 1) / 2;
            if (y < knot_y[mid]) lo = mid; else hi = mid - 1;
        }
        return lo;
    }

    double zone_value(int i, Vec3 p) const {
        if (strengths[i] == 0) return 0;
        double y = inv_k[i] * length_sq(p - centers[i]);
        int j = zone_of(y);
        if (j < 0) return 0;
        return (strengths[i] > 0 ? 1.0 : -1.0) * (slope[j] * y + icept[j]);
    }

    // Crossings of one source's shells come out sorted: entries move inwards
    // (t0 grows from shell to shell), exits outwards. So each source adds a
    // sorted block, and a few blocks are merged (linear each) rather than
    // sorted (a tenth of codermind4's time went to the sort).
    double intersect_zones(const Ray& r, double tmin, double tmax, BlobScratch& scratch) const {
        auto& ev = scratch.events;
        auto& ex = scratch.exits;
        ev.clear();
        scratch.blocks.clear();
        tree.traverse(r, tmin, tmax, [&](int i) {
            double s = strengths[i];
            if (s == 0) return;
            double sg = s > 0 ? 1.0 : -1.0, k = inv_k[i];
            Vec3 oc = r.o - centers[i];
            double bb = dot(oc, r.d);               // t of closest approach is -bb
            double perp2 = length_sq(oc - bb * r.d); // squared miss distance
            double cc = length_sq(oc);
            // y(t) = k (t^2 + 2 bb t + cc)
            double prev_slope = 0, prev_icept = 0;
            const size_t start = ev.size();
            ex.clear();
            for (size_t j = 0; j < knot_y.size(); ++j) {
                double r2 = knot_y[j] / k;
                double disc = r2 - perp2;
                if (disc < 0) break;  // inner spheres are missed too
                double sq = std::sqrt(disc);
                double t0 = -bb - sq, t1 = -bb + sq;
                double ds = sg * (slope[j] - prev_slope), di = sg * (icept[j] - prev_icept);
                prev_slope = slope[j]; prev_icept = icept[j];
                if (t1 <= tmin || t0 >= tmax) continue;
                // contribution increment ds * y(t) + di as a quadratic in t
                BlobEvent e{t0, ds * k, ds * k * 2 * bb, ds * k * cc + di};
                ev.push_back(e);
                ex.push_back({t1, -e.a, -e.b, -e.c});
            }
            ev.insert(ev.end(), ex.rbegin(), ex.rend());
            if (ev.size() > start) scratch.blocks.push_back(start);
        });
        if (ev.size() < 2) return kInf;
        sort_blocks(scratch);
        double A = 0, B = 0, C = -1.0;  // field - 1
        for (size_t e = 0; e + 1 < ev.size(); ++e) {
            A += ev[e].a; B += ev[e].b; C += ev[e].c;
            if (ev[e].t >= tmax) break;
            double lo = std::max(ev[e].t, tmin), hi = std::min(ev[e + 1].t, tmax);
            if (!(lo < hi)) continue;
            double t = smallest_root_in(A, B, C, lo, hi, tmin);
            if (t < kInf) return t;
        }
        return kInf;
    }

    // Sorts scratch.events by t, given that each block (from scratch.blocks[k]
    // to the next) is sorted: merged pairwise into scratch.merged when there
    // are few blocks, sorted whole otherwise. No allocation once the buffers
    // have grown.
    static void sort_blocks(BlobScratch& sc) {
        auto& ev = sc.events;
        auto by_t = [](const BlobEvent& x, const BlobEvent& y) { return x.t < y.t; };
        const size_t nb = sc.blocks.size();
        if (nb <= 1) return;
        if (nb > 8) { std::sort(ev.begin(), ev.end(), by_t); return; }
        for (size_t k = 1; k < nb; ++k) {
            const size_t mid = sc.blocks[k], end = k + 1 < nb ? sc.blocks[k + 1] : ev.size();
            sc.merged.resize(end);
            std::merge(ev.begin(), ev.begin() + mid, ev.begin() + mid, ev.begin() + end, sc.merged.begin(), by_t);
            std::copy(sc.merged.begin(), sc.merged.begin() + end, ev.begin());
        }
    }

    // Smallest root of A t^2 + B t + C in [lo, hi] and > tmin, or kInf. The
    // quadratic is re-centred at lo to keep the coefficients well scaled.
    static double smallest_root_in(double A, double B, double C, double lo, double hi, double tmin) {
        // p(lo + u) = A u^2 + (2 A lo + B) u + (A lo^2 + B lo + C)
        double b = 2 * A * lo + B, c = (A * lo + B) * lo + C;
        double wd = hi - lo;
        double roots[2];
        int n = 0;
        if (A == 0 || std::fabs(A) * wd < 1e-12 * std::fabs(b)) {
            if (b != 0) roots[n++] = -c / b;
        } else {
            double disc = b * b - 4 * A * c;
            if (disc < 0) return kInf;
            double q = -0.5 * (b + std::copysign(std::sqrt(disc), b));
            double u0 = q / A, u1 = (q != 0) ? c / q : 0.0;
            if (u0 > u1) std::swap(u0, u1);
            roots[n++] = u0; roots[n++] = u1;
        }
        // a root on a shell boundary (the surface passing through a knot) may
        // round to just outside both neighbouring intervals: accept roots a
        // hair outside and clamp them in
        const double eps = 1e-12 * (std::fabs(lo) + wd);
        for (int i = 0; i < n; ++i)
            if (roots[i] >= -eps && roots[i] <= wd + eps) {
                double t = lo + std::min(std::max(roots[i], 0.0), wd);
                if (t > tmin) return t;
            }
        return kInf;
    }

    // ---------------------------------------------------------------- exact

    static double sq(double x) { return x * x; }

    // squared distances from c to the nearest and to the farthest point of
    // the ray segment r(t), t in [ta, tb]
    static double near_dist2(const Ray& r, double ta, double tb, Vec3 c) {
        Vec3 rel = c - r.o;
        double u = std::min(tb, std::max(ta, dot(rel, r.d)));
        return length_sq(rel - u * r.d);
    }
    static double far_dist2(const Ray& r, double ta, double tb, Vec3 c) {
        return std::max(length_sq(r.at(ta) - c), length_sq(r.at(tb) - c));
    }

    // Sources in tree (leaf) order, SoA, and per node and sign the moments,
    // bottom-up (children have larger indices than their parent).
    void prepare_moments() {
        const size_t n = centers.size();
        ex.resize(n); ey.resize(n); ez.resize(n); ew.resize(n); eaw.resize(n);
        for (size_t q = 0; q < n; ++q) {
            int i = tree.order[q];
            ex[q] = centers[i].x; ey[q] = centers[i].y; ez[q] = centers[i].z;
            ew[q] = w[i]; eaw[q] = std::fabs(w[i]);
        }
        const int nn = int(tree.nodes.size());
        for (auto& s : side) s.assign(nn, BlobNodeSide{});
        for (int k = nn - 1; k >= 0; --k) {
            const TreeNode& nd = tree.nodes[k];
            for (int s = 0; s < 2; ++s) {
                BlobNodeSide& M = side[s][k];
                double W = 0, S2 = 0, rho = 0;
                Vec3 m;
                if (nd.count > 0) {
                    auto part = [&](int q) { return s == 0 ? std::max(ew[q], 0.0) : std::max(-ew[q], 0.0); };
                    for (int q = nd.first; q < nd.first + nd.count; ++q) {
                        W += part(q); m += part(q) * Vec3{ex[q], ey[q], ez[q]};
                    }
                    if (W > 0) m = m / W;
                    for (int q = nd.first; q < nd.first + nd.count; ++q) {
                        if (part(q) == 0) continue;
                        double d2 = length_sq(Vec3{ex[q], ey[q], ez[q]} - m);
                        S2 += part(q) * d2; rho = std::max(rho, std::sqrt(d2));
                    }
                    M.link = nd.first; M.count = nd.count;
                } else {
                    const BlobNodeSide& L = side[s][k + 1];
                    const BlobNodeSide& R = side[s][nd.right];
                    W = L.W + R.W;
                    if (W > 0) m = (L.W * L.m + R.W * R.m) / W;
                    for (const BlobNodeSide* c : {&L, &R}) {
                        if (!(c->W > 0)) continue;
                        double d2 = length_sq(c->m - m);  // parallel axes
                        S2 += c->S2 + c->W * d2;
                        rho = std::max(rho, std::sqrt(d2) + c->rho);
                    }
                    M.link = nd.right; M.count = 0;
                }
                // margins for rounding: the second moment and the radius
                // inflated, and the dipole moment about the rounded centroid
                // (zero in exact arithmetic) bounded by W |m_exact - m|, with
                // |m_exact - m| a few eps per tree level times the coordinates
                M.W = W; M.m = m;
                M.S2 = S2 * (1 + 1e-12);
                M.rho = rho * (1 + 1e-12);
                M.dip = 2 * W * 300 * 2.3e-16 * (max_abs(m) + M.rho);
            }
            side[0][k].other = side[1][k].W > 0;
            side[1][k].other = side[0][k].W > 0;
        }
    }

    // One node's share of an upper bound of sg*F over the ray segment
    // [ta, tb] (P: the side of the sign sought); false if the node is too
    // close to the segment to be bounded as a whole, and must be opened.
    // Derivation in the header.
    bool node_bound(const Ray& r, double ta, double tb, int k, int P, BlobBoundItem& it) const {
        const BlobNodeSide& M = side[P][k];
        double hi = 0, err = 0;
        if (M.W > 0) {  // the terms of the sign sought, from above
            double D2 = near_dist2(r, ta, tb, M.m), rho = M.rho;
            if (!(rho * rho < kOpen * kOpen * D2)) return false;
            // W/D^2 + g(rho/D) S2/D^4 + dip/D^3, g(q)/D^4 = (3 - 2q)/(D^2 (D - rho)^2)
            double D = std::sqrt(D2), e2 = sq(D - rho);
            double den = 1 / (D2 * D * e2);
            err = ((3 * D - 2 * rho) * M.S2 + M.dip * e2) * den;
            hi = M.W * D * e2 * den + err;
        }
        if (M.other) {  // the terms of the other sign, from below
            const BlobNodeSide& O = side[1 - P][k];
            double Df2 = far_dist2(r, ta, tb, O.m), rho = O.rho;
            double Df = std::sqrt(Df2);
            double lo = O.W / sq(Df + rho);
            double mono_far = O.W / Df2;
            if (rho * rho < kOpen * kOpen * Df2) {
                double Dn2 = near_dist2(r, ta, tb, O.m);
                if (rho * rho < kOpen * kOpen * Dn2) {
                    double Dn = std::sqrt(Dn2);
                    double g = (3 * Dn - 2 * rho) / (Dn2 * Dn * sq(Dn - rho));  // g(rho/Dn) / Dn^4
                    lo = std::max(lo, mono_far - g * O.S2 - O.dip / (Dn2 * Dn));
                }
            }
            hi -= lo; err += mono_far - lo;
        }
        it = {err, hi, k};
        return true;
    }

    // Is sg*F < sg (F < 1 for sg = +1, F > 1 for sg = -1) at every point of
    // the ray segment [ta, tb]? Nodes enter through their centroid bounds;
    // those with the largest remainders are opened first, up to a budget,
    // until the bound proves it or opening cannot help (the bound without
    // any remainder still fails). Sources in opened leaves enter exactly:
    // w/d_near^2 for the sign sought, w/d_far^2 for the other.
    bool tree_proves(const Ray& r, double ta, double tb, int sg, BlobScratch& sc) const {
        const int P = sg > 0 ? 0 : 1;
        const std::vector<BlobNodeSide>& S = side[P];
        auto& heap = sc.heap;
        heap.clear();
        auto by_err = [](const BlobBoundItem& x, const BlobBoundItem& y) { return x.err < y.err; };
        double H = 0, E = 0, exact = 0, exact_abs = 0;
        double settled = 0, settled_abs = 0;  // nodes whose remainder is too small to be worth opening
        bool blocked = false;
        auto add_leaf = [&](int first, int count) {
            for (int q = first; q < first + count; ++q) {
                double ws = sg * ew[q];
                if (ws == 0) continue;
                Vec3 c{ex[q], ey[q], ez[q]};
                double d2 = ws > 0 ? near_dist2(r, ta, tb, c) : far_dist2(r, ta, tb, c);
                if (!(d2 > 0)) { blocked = true; return; }  // a source on the segment
                exact += ws / d2; exact_abs += std::fabs(ws) / d2;
            }
        };
        auto expand = [&](int root) {
            int stack[SphereTree::kMaxDepth + 4];
            int sp = 0;
            stack[sp++] = root;
            while (sp > 0 && !blocked) {
                const int k = stack[--sp];
                BlobBoundItem it;
                if (node_bound(r, ta, tb, k, P, it)) {
                    E += it.err;
                    if (it.err < kSettle) { settled += it.hi; settled_abs += std::fabs(it.hi); continue; }
                    heap.push_back(it);
                    std::push_heap(heap.begin(), heap.end(), by_err);
                    H += it.hi;
                    continue;
                }
                const BlobNodeSide& nd = S[k];
                if (nd.count > 0) add_leaf(nd.link, nd.count);
                else { stack[sp++] = nd.link; stack[sp++] = k + 1; }
            }
        };
        expand(0);
        for (int opened = 0; !blocked && !(exact + settled + H < sg) && !heap.empty() && opened < kBudget; ++opened) {
            if (exact + settled + H - E >= sg) break;  // remainders are not what is in the way
            std::pop_heap(heap.begin(), heap.end(), by_err);
            const BlobBoundItem it = heap.back();
            heap.pop_back();
            H -= it.hi; E -= it.err;
            const BlobNodeSide& nd = S[it.node];
            if (nd.count > 0) add_leaf(nd.link, nd.count);
            else { expand(it.node + 1); expand(nd.link); }
        }
        if (blocked) return false;
        // re-sum (the running sum has seen subtractions), with a rounding margin
        double h = exact + settled, mag = exact_abs + settled_abs;
        for (const auto& it : heap) { h += it.hi; mag += std::fabs(it.hi); }
        return h + 1e-13 * mag < sg;
    }

#if defined(__GNUC__) || defined(__clang__)
    // Two doubles per SSE2 register (GCC/Clang vector extensions), for the
    // O(N) loops over the SoA source copies below; load2 reads two adjacent
    // (unaligned) values.
    typedef double v2d __attribute__((vector_size(16)));
    static v2d load2(const double* a) { v2d v; __builtin_memcpy(&v, a, sizeof v); return v; }
#endif

    // The exact field and its first two derivatives along direction d at p,
    // summed over the sources [lo, hi) (tree order): a branch-free loop over
    // the SoA copies, two sources per SSE2 vector with vector extensions.
    struct Taylor { double f = 0, f1 = 0, f2 = 0, abs = 0; };
    void taylor_range(Vec3 p, Vec3 d, size_t lo, size_t hi, Taylor& out) const {
        size_t i = lo;
#if defined(__GNUC__) || defined(__clang__)
        const v2d px = {p.x, p.x}, py = {p.y, p.y}, pz = {p.z, p.z};
        const v2d dx = {d.x, d.x}, dy = {d.y, d.y}, dz = {d.z, d.z};
        const v2d two = {2, 2}, eight = {8, 8}, one = {1, 1};
        v2d f[2] = {}, f1[2] = {}, f2[2] = {}, ab[2] = {};
        for (; i + 4 <= hi; i += 4) {
            for (int k = 0; k < 2; ++k) {
                const size_t j = i + 2 * k;
                v2d qx = px - load2(&ex[j]), qy = py - load2(&ey[j]), qz = pz - load2(&ez[j]);
                v2d inv = one / (qx * qx + qy * qy + qz * qz);
                v2d tau = qx * dx + qy * dy + qz * dz;
                v2d wi = load2(&ew[j]) * inv;
                f[k] += wi;
                f1[k] -= two * wi * tau * inv;
                f2[k] += wi * inv * (eight * tau * tau * inv - two);
                ab[k] += load2(&eaw[j]) * inv;
            }
        }
        out.f += (f[0][0] + f[0][1]) + (f[1][0] + f[1][1]);
        out.f1 += (f1[0][0] + f1[0][1]) + (f1[1][0] + f1[1][1]);
        out.f2 += (f2[0][0] + f2[0][1]) + (f2[1][0] + f2[1][1]);
        out.abs += (ab[0][0] + ab[0][1]) + (ab[1][0] + ab[1][1]);
#endif
        for (; i < hi; ++i) {
            double qx = p.x - ex[i], qy = p.y - ey[i], qz = p.z - ez[i];
            double inv = 1 / (qx * qx + qy * qy + qz * qz);
            double tau = qx * d.x + qy * d.y + qz * d.z;
            double wi = ew[i] * inv;
            out.f += wi;
            out.f1 -= 2 * wi * tau * inv;
            out.f2 += wi * inv * (8 * tau * tau * inv - 2);
            out.abs += eaw[i] * inv;
        }
    }

    // the exact normalised field at p
    double exact_field(Vec3 p) const {
        const size_t n = ex.size();
        size_t i = 0;
        double f = 0;
#if defined(__GNUC__) || defined(__clang__)
        const v2d px = {p.x, p.x}, py = {p.y, p.y}, pz = {p.z, p.z};
        v2d acc[2] = {};
        for (; i + 4 <= n; i += 4)
            for (int k = 0; k < 2; ++k) {
                const size_t j = i + 2 * k;
                v2d qx = px - load2(&ex[j]), qy = py - load2(&ey[j]), qz = pz - load2(&ez[j]);
                acc[k] += load2(&ew[j]) / (qx * qx + qy * qy + qz * qz);
            }
        f = (acc[0][0] + acc[0][1]) + (acc[1][0] + acc[1][1]);
#endif
        for (; i < n; ++i) {
            double qx = p.x - ex[i], qy = p.y - ey[i], qz = p.z - ez[i];
            f += ew[i] / (qx * qx + qy * qy + qz * qz);
        }
        return f;
    }

    // the gradient of the exact normalised field at p
    Vec3 exact_gradient(Vec3 p) const {
        const size_t n = ex.size();
        size_t i = 0;
        Vec3 g;
#if defined(__GNUC__) || defined(__clang__)
        const v2d px = {p.x, p.x}, py = {p.y, p.y}, pz = {p.z, p.z}, m2 = {-2, -2};
        v2d gx = {}, gy = {}, gz = {};
        for (; i + 2 <= n; i += 2) {
            v2d qx = px - load2(&ex[i]), qy = py - load2(&ey[i]), qz = pz - load2(&ez[i]);
            v2d d2 = qx * qx + qy * qy + qz * qz;
            v2d c = m2 * load2(&ew[i]) / (d2 * d2);
            gx += c * qx; gy += c * qy; gz += c * qz;
        }
        g = Vec3{gx[0] + gx[1], gy[0] + gy[1], gz[0] + gz[1]};
#endif
        for (; i < n; ++i) {
            double qx = p.x - ex[i], qy = p.y - ey[i], qz = p.z - ez[i];
            double d2 = qx * qx + qy * qy + qz * qz;
            double c = -2 * ew[i] / (d2 * d2);
            g += Vec3{c * qx, c * qy, c * qz};
        }
        return g;
    }

    // A window [wa, wb] of the ray near the surface. The sources within
    // kNear (wb - wa) of it (the near list, in the scratch) are summed
    // exactly at every evaluation; the others (the far field) through their
    // Taylor polynomial of degree 2 about an anchor t0, summed exactly once
    // per anchor, with remainder K3 |t - t0|^3 / 6 (K3 bounds |far'''| on the
    // window) plus a rounding allowance E0.
    struct Window {
        double wa = 0, wb = 0;
        double t0 = 0, A = 0, B = 0, C = 0, K3 = 0, E0 = 0;
        double far_estimate = 0;  // rough far field at wa, to place the first anchor
    };

    bool collect_near(const Ray& r, Window& L, BlobScratch& sc, size_t max_near) const {
        const double Rn = kNear * (L.wb - L.wa);
        auto& near = sc.near;
        near.clear();
        double K3 = 0, est = 0;
        const Vec3 pa = r.at(L.wa);
        if (tree.empty()) return true;
        int stack[SphereTree::kMaxDepth * 2];
        int sp = 0;
        stack[sp++] = 0;
        while (sp > 0) {
            const int k = stack[--sp];
            const TreeNode& nd = tree.nodes[k];
            double dn = std::sqrt(near_dist2(r, L.wa, L.wb, nd.pc));
            double dmin = dn - nd.pr;
            if (dmin >= Rn && nd.pr <= 0.25 * dn) {  // every source is far: bound the node
                K3 += 24 * (nd.wpos + nd.wneg) / (sq(sq(dmin)) * dmin);
                est += (nd.wpos - nd.wneg) / length_sq(nd.pc - pa);
                continue;
            }
            if (nd.count == 0) { stack[sp++] = nd.right; stack[sp++] = k + 1; continue; }
            for (int q = nd.first; q < nd.first + nd.count; ++q) {
                if (ew[q] == 0) continue;
                Vec3 c{ex[q], ey[q], ez[q]};
                double d2 = near_dist2(r, L.wa, L.wb, c);
                if (d2 >= Rn * Rn) {
                    K3 += 24 * eaw[q] / (sq(d2) * std::sqrt(d2));
                    est += ew[q] / length_sq(c - pa);
                    continue;
                }
                if (near.size() >= max_near) return false;
                Vec3 rel = c - r.o;
                double tc = dot(rel, r.d);
                near.push_back({ew[q], tc, length_sq(rel - tc * r.d), q});
            }
        }
        std::sort(near.begin(), near.end(), [](const BlobNear& a, const BlobNear& b) { return a.index < b.index; });
        L.K3 = K3 * (1 + 1e-12);
        L.far_estimate = est;
        return true;
    }

    // the far field's Taylor coefficients about t0: every source not near
    void anchor(const Ray& r, Window& L, double t0, const BlobScratch& sc) const {
        Vec3 p = r.at(t0);
        Taylor tf;
        size_t lo = 0;
        for (const auto& nr : sc.near) {
            taylor_range(p, r.d, lo, size_t(nr.index), tf);
            lo = size_t(nr.index) + 1;
        }
        taylor_range(p, r.d, lo, ex.size(), tf);
        L.t0 = t0; L.A = tf.f; L.B = tf.f1; L.C = tf.f2;
        L.E0 = (double(ex.size()) + 16) * 2.3e-16 * tf.abs;
    }

    // Where the window's crossing is expected: Newton on the near sum plus
    // the far field's estimate at wa (a guide for placing the anchor)
    double expected_crossing(const Window& L, const BlobScratch& sc) const {
        double t = L.wa;
        for (int i = 0; i < 12; ++i) {
            double f, df, mag;
            near_value(sc, t, f, df, mag);
            f += L.far_estimate - 1;
            if (!(df != 0) || !std::isfinite(f)) break;
            double tn = t - f / df;
            if (!(tn >= L.wa && tn <= L.wb)) break;
            if (std::fabs(tn - t) < 1e-6 * (L.wb - L.wa)) return tn;
            t = tn;
        }
        return t;
    }

    // the near sum at t, its derivative, and the sum of |terms|
    static void near_value(const BlobScratch& sc, double t, double& f, double& df, double& mag) {
        f = 0; df = 0; mag = 0;
        for (const auto& nr : sc.near) {
            double u = t - nr.tc, d2 = nr.b2 + u * u;
            double v = nr.w / d2;
            f += v; mag += std::fabs(v);
            df -= 2 * v * u / d2;
        }
    }

    // F(t) lies within m +- err; dm is the model's derivative
    void model_at(const Window& L, const BlobScratch& sc, double t, double& m, double& dm, double& err) const {
        double fn, dfn, mag;
        near_value(sc, t, fn, dfn, mag);
        double s = t - L.t0;
        m = fn + L.A + s * (L.B + 0.5 * s * L.C);
        dm = dfn + L.B + s * L.C;
        err = L.K3 * sq(s) * std::fabs(s) / 6 + L.E0 +
              1e-14 * (mag + std::fabs(L.A) + std::fabs(s * L.B) + std::fabs(0.5 * s * s * L.C));
    }

    // +1: past the surface for sure (sg (F - 1) >= 0), -1: before it, 0: undecided
    int classify(const Window& L, const BlobScratch& sc, double t, int sg) const {
        double m, dm, e;
        model_at(L, sc, t, m, dm, e);
        double v = sg * (m - 1);
        if (v - e >= 0) return 1;
        if (v + e < 0) return -1;
        return 0;
    }

    // an upper bound of sg F over [a, b] inside the window
    double window_bound(const Window& L, const BlobScratch& sc, double a, double b, int sg) const {
        double u = 0, mag = 0;
        for (const auto& nr : sc.near) {
            double ws = sg * nr.w;
            double gap = nr.tc < a ? a - nr.tc : (nr.tc > b ? nr.tc - b : 0.0);
            double d2 = ws > 0 ? nr.b2 + gap * gap : nr.b2 + std::max(sq(a - nr.tc), sq(b - nr.tc));
            double v = ws / d2;  // +inf for a source of the sign sought on the segment
            u += v; mag += std::fabs(v);
        }
        // the far polynomial's maximum over s in [sa, sb]
        double sa = a - L.t0, sb = b - L.t0;
        double A = sg * L.A, B = sg * L.B, C = sg * L.C;
        auto q = [&](double s) { return A + s * (B + 0.5 * s * C); };
        double qm = std::max(q(sa), q(sb));
        if (C < 0) {
            double sv = -B / C;
            if (sv > sa && sv < sb) qm = std::max(qm, q(sv));
        }
        double smax = std::max(std::fabs(sa), std::fabs(sb));
        double err = L.K3 * sq(smax) * smax / 6 + L.E0 +
                     1e-14 * (mag + std::fabs(A) + smax * std::fabs(B) + 0.5 * smax * smax * std::fabs(C));
        return u + qm + err;
    }

    struct LocalResult { int state; double t, step; };  // state 1: hit at t; 0: free up to t; -1: gave up

    // The march through one window that starts at t (free) after the tree
    // bound failed on [t, t + l_fail].
    LocalResult local_march(const Ray& r, double t, double l_fail, double t_end, int sg, BlobScratch& sc,
                            long& iters) const {
        const double feature = feature_size();
        Window L;
        L.wa = t; L.wb = std::min(t_end, t + kWindow * l_loc());
        // shorter windows where the sources crowd (a window of one feature
        // takes whatever the near list is)
        while (!collect_near(r, L, sc, L.wb - L.wa > feature ? size_t(kMaxNear) : ex.size()))
            L.wb = L.wa + std::max(feature, 0.25 * (L.wb - L.wa));
        anchor(r, L, expected_crossing(L, sc), sc);
        int anchors = 1;
        double a = t, l = std::max(feature, 0.5 * std::min(l_fail, L.wb - L.wa));
        while (++iters < kMaxIter) {
            if (a >= L.wb) return {0, L.wb, l};
            double b = std::min(a + l, L.wb);
            double ub = window_bound(L, sc, a, b, sg);
            if (ub < sg) { a = b; l *= 2; continue; }
            if (b - a > 1.01 * feature) {  // (a margin: a + feature - a may round up)
                double ua = window_bound(L, sc, a, a, sg);
                double frac = ub > ua ? (sg - ua) / (ub - ua) : 0.5;
                // the Taylor remainder is in the way: re-anchor where the
                // surface is expected
                double s = std::max(std::fabs(b - L.t0), std::fabs(a - L.t0));
                double rem = L.K3 * s * s * s / 6;
                if (anchors < kMaxAnchors && !(rem < 0.25 * (sg - ua))) {
                    anchor(r, L, a + std::min(1.0, std::max(0.0, frac)) * (b - a), sc);
                    ++anchors;
                    continue;
                }
                l = std::max(feature, (b - a) * std::min(0.5, std::max(0.05, 0.9 * frac)));
                continue;
            }
            // a feature-sized step that no bound proves free: the value at b decides
            int c = classify(L, sc, b, sg);
            if (c == 0) { anchor(r, L, b, sc); ++anchors; c = classify(L, sc, b, sg); }
            // (still undecided with the anchor at b: on the surface to rounding)
            if (c >= 0) return {1, refine(r, L, sc, a, b, sg), 0};
            a = b;
            l *= 2;
        }
        return {-1, a, l};
    }

    // The crossing in [a, b] (a before it, b past it) to `tolerance`: Newton
    // on the window model inside the shrinking bracket; once it has
    // converged, two points straddling the estimate close the bracket.
    // Returns a point past the surface within `tolerance` of one before it.
    double refine(const Ray& r, Window& L, const BlobScratch& sc, double a, double b, int sg) const {
        const double tol = tolerance;
        int anchors = 0;
        auto decide = [&](double t) {
            int c = classify(L, sc, t, sg);
            if (c == 0 && anchors < 8) { anchor(r, L, t, sc); ++anchors; c = classify(L, sc, t, sg); }
            return c;  // 0: within rounding of the surface
        };
        double t = b;
        for (int i = 0; i < 100 && b - a > tol; ++i) {
            double m, dm, e;
            model_at(L, sc, t, m, dm, e);
            double tn = (dm != 0 && std::isfinite(m)) ? t - (m - 1) / dm : 0.5 * (a + b);
            if (!(tn > a && tn < b)) tn = 0.5 * (a + b);
            if (std::fabs(tn - t) < 0.25 * tol) {
                double lo = std::max(a, tn - 0.45 * tol), hi = std::min(b, tn + 0.45 * tol);
                int cl = lo > a ? decide(lo) : -1, ch = hi < b ? decide(hi) : 1;
                if (cl == 0) return lo;
                if (ch == 0) return hi;
                if (cl > 0) b = lo; else a = lo;
                if (ch > 0) b = std::min(b, hi); else a = std::max(a, hi);
                t = 0.5 * (a + b);
                continue;
            }
            int c = decide(tn);
            if (c == 0) return tn;
            if (c > 0) b = tn; else a = tn;
            t = tn;
        }
        return b;
    }

    double l_loc() const { return kLocal * r_min; }
    double feature_size() const { return std::max(1e-5 * r_min, 4 * tolerance); }

    // The first crossing of F = 1 along the ray in [t, t_end] (header).
    double intersect_exact(const Ray& r, double t, double t_end, bool outside_known, BlobScratch& sc) const {
        int sg;
        // most misses: F < 1 is proved on the whole span at once
        if (!outside_known && tree_proves(r, t, t_end, +1, sc)) return kInf;
        if (outside_known || tree_proves(r, t, t, +1, sc)) sg = +1;
        else if (tree_proves(r, t, t, -1, sc)) sg = -1;
        else sg = exact_field(r.at(t)) > 1.0 ? -1 : +1;
        double step = t_end - t;  // misses are often proved free in one segment
        long iters = 0;
        while (t < t_end) {
            if (++iters >= kMaxIter) break;
            double tb = std::min(t + step, t_end);
            if (tree_proves(r, t, tb, sg, sc)) { t = tb; step *= 2; continue; }
            if (tb - t > l_loc()) { step = 0.25 * (tb - t); continue; }
            LocalResult res = local_march(r, t, tb - t, t_end, sg, sc, iters);
            if (res.state == 1) return res.t;
            if (res.state < 0) break;
            t = res.t;
            step = std::max(res.step, l_loc());
        }
        if (t < t_end) ++sc.unresolved;  // the iteration cap: a miss, but counted
        return kInf;
    }
};

}  // namespace lentis
