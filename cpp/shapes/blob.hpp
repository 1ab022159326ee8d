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
// method "exact": the true field, found by conservative stepping: from a point
// where F < T, a step delta is safe when the upper bound
//   U(delta) = sum_{s>0} w_i/(d_i - delta)^2 + sum_{s<0} w_i/(d_i + delta)^2
// (w_i = s_i R^2) stays below T, because no point within delta of the current
// one can have a larger field. Far groups of sources enter U through their
// bounding sphere and weight sums (a rigorous bound, cheap with the source
// tree); near the surface U is summed source by source. Steps are chosen by
// Newton on U and halved until safe, then the crossing is refined by a
// safeguarded Newton iteration on the exact field to `tolerance`.
// Symmetrically (lower bounds) for rays that start inside. Sheets thinner
// than the tolerance may be missed.
//
// Acceleration: a bounding-sphere tree over the sources (bvh.hpp). For
// "zones" it finds the sources whose outer zone sphere a ray meets, so a ray
// costs what the sources along it cost, not all of them; for "exact" it bounds
// the far field. Exact field values (near the surface, normals) are O(N).
//
// Normals are the normalised gradient of the field being intersected (the
// zone approximation for "zones", the exact field for "exact").
//
// Thread safety: intersect() is const; the per-ray event list lives in a
// caller-owned BlobScratch whose capacity is reused between rays.
#pragma once

#include <vector>

#include "../bvh.hpp"
#include "hit.hpp"

namespace lentis {

enum class BlobMethod : int { Zones = 0, Exact = 1 };

struct BlobEvent {
    double t;
    double a, b, c;  // increments of the quadratic's coefficients at t
};

struct BlobScratch {
    std::vector<BlobEvent> events;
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
        r_min = kInf;
        for (double k : inv_k) if (std::isfinite(k)) r_min = std::min(r_min, 1.0 / std::sqrt(k));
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
        if (tolerance <= 0) {
            double smin = kInf;
            for (double s : strengths) if (s != 0) smin = std::min(smin, std::fabs(s));
            tolerance = 1e-8 * radius * std::sqrt(smin / threshold);
        }
    }

    // Approximate (zones) or exact field divided by the threshold, at p.
    double field(Vec3 p) const {
        double f = 0;
        if (method == BlobMethod::Exact) {
            for (size_t i = 0; i < centers.size(); ++i) f += w[i] / length_sq(p - centers[i]);
            return f;
        }
        tree.query_point(p, [&](int i) { f += zone_value(i, p); });
        return f;
    }

    bool contains(Vec3 p) const { return field(p) > 1.0; }
    double size() const { return std::max(bound_radius, 0.0); }

    // Outward normal: minus the gradient of the field being intersected.
    Vec3 normal(Vec3 p) const {
        Vec3 g;
        auto add = [&](int i) {
            if (strengths[i] == 0) return;
            Vec3 r = p - centers[i];
            double y = inv_k[i] * length_sq(r);
            if (y == 0) return;
            double sg = strengths[i] > 0 ? 1.0 : -1.0;
            double dfdy;  // d(contribution)/dy
            if (method == BlobMethod::Exact) dfdy = -sg / (y * y);
            else {
                int j = zone_of(y);
                if (j < 0) return;
                dfdy = sg * slope[j];
            }
            g += (dfdy * 2 * inv_k[i]) * r;  // dy/dp = 2 inv_k r
        };
        if (method == BlobMethod::Exact) for (size_t i = 0; i < centers.size(); ++i) add(int(i));
        else tree.query_point(p, add);
        return normalize(-g);
    }

    double intersect(const Ray& r, double tmin, double tmax, BlobScratch& scratch) const {
        if (bound_radius < 0) return kInf;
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
                                               : intersect_exact(rr, t_in - shift, t_out - shift);
        return t < kInf ? t + shift : kInf;
    }

    void fill(const Ray& r, double t, Hit& h) const {
        h.p = r.at(t);
        Vec3 n = normal(h.p);
        h.ng = length_sq(n) > 0 ? n : -r.d;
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

    double intersect_zones(const Ray& r, double tmin, double tmax, BlobScratch& scratch) const {
        auto& ev = scratch.events;
        ev.clear();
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
                ev.push_back({t1, -e.a, -e.b, -e.c});
            }
        });
        if (ev.size() < 2) return kInf;
        std::sort(ev.begin(), ev.end(), [](const BlobEvent& x, const BlobEvent& y) { return x.t < y.t; });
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

    // distance from c to the segment [a, b] and to its farthest end
    static void segment_distances(Vec3 c, Vec3 a, Vec3 ab, double& near, double& far) {
        double L2 = length_sq(ab);
        double u = L2 > 0 ? std::min(1.0, std::max(0.0, dot(c - a, ab) / L2)) : 0.0;
        near = length(a + u * ab - c);
        far = std::max(length(a - c), length(a + ab - c));
    }

    // Bound of the exact normalised field over every point of the ray segment
    // [ta, tb]: an upper bound if `up`, else a lower bound. A term w/d^2 is
    // largest at the segment point nearest its source; groups of sources
    // whose centre sphere is small against that distance (pr < theta d)
    // enter through their bounding sphere and weight sums.
    double segment_bound(const Ray& r, double ta, double tb, bool up, double theta) const {
        Vec3 a = r.at(ta), ab = (tb - ta) * r.d;
        double U = 0;
        bool on_segment = false;  // a source on the segment: the bound is infinite
        tree.visit(
            [&](const TreeNode& nd) {
                if (on_segment) return false;
                if (nd.count > 0) return true;  // leaves: source by source
                double dn, df;
                segment_distances(nd.pc, a, ab, dn, df);
                if (!(nd.pr < theta * dn)) return true;  // too close to aggregate: open it
                double closest = dn - nd.pr, farthest = df + nd.pr;
                if (up) {
                    if (nd.wpos > 0) U += nd.wpos / (closest * closest);
                    U -= nd.wneg / (farthest * farthest);
                } else {
                    U += nd.wpos / (farthest * farthest);
                    if (nd.wneg > 0) U -= nd.wneg / (closest * closest);
                }
                return false;
            },
            [&](int i) {
                double wt = w[i];
                if (wt == 0 || on_segment) return;
                double d0, d1;
                segment_distances(centers[i], a, ab, d0, d1);
                double d = ((wt > 0) == up) ? d0 : d1;
                if (d <= 0) { on_segment = true; return; }
                U += wt / (d * d);
            });
        return on_segment ? (up ? kInf : -kInf) : U;
    }

    // exact normalised field and its derivative along the ray at t
    void field_along(const Ray& r, double t, double& f, double& df) const {
        Vec3 p = r.at(t);
        f = 0; df = 0;
        for (size_t i = 0; i < centers.size(); ++i) {
            Vec3 q = p - centers[i];
            double d2 = length_sq(q);
            f += w[i] / d2;
            df += -2 * w[i] * dot(q, r.d) / (d2 * d2);
        }
    }

    // The first crossing of F = T along the ray in [t, t_end]: segments that
    // the far-field bound proves free of the surface are skipped with growing
    // length; where no bound can prove it, the segment shrinks to `feature`
    // and the exact field at its end decides. So the first crossing is found
    // unless the surface dips in and out within less than `feature` (1e-5 of
    // the smallest source radius) along the ray.
    double intersect_exact(const Ray& r, double t, double t_end) const {
        const double tol = tolerance;
        const double feature = std::max(1e-5 * r_min, 4 * tol);
        double f, df;
        field_along(r, t, f, df);
        const bool inside = f > 1.0;  // then look for the exit
        double step = r_min;
        for (int iter = 0; iter < 100000 && t < t_end; ++iter) {
            double tb = std::min(t + step, t_end);
            bool safe = false;
            for (double theta : {0.5, 0.1}) {
                double U = segment_bound(r, t, tb, !inside, theta);
                if (inside ? (U > 1.0) : (U < 1.0)) { safe = true; break; }
            }
            if (safe) { t = tb; step *= 2; continue; }
            if (tb - t > feature) { step = 0.25 * (tb - t); continue; }
            field_along(r, tb, f, df);
            if (inside ? (f <= 1.0) : (f >= 1.0)) return refine(r, t, tb, inside, tol);
            t = tb;
            step *= 2;
        }
        return kInf;
    }

    // Root of field - 1 in [a, b] (no crossing at a, crossed at b): Newton
    // steps kept inside the shrinking bracket, bisection when they leave it.
    double refine(const Ray& r, double a, double b, bool inside, double tol) const {
        double t = 0.5 * (a + b);
        for (int i = 0; i < 200 && (b - a) > tol; ++i) {
            double f, df;
            field_along(r, t, f, df);
            bool past = inside ? (f <= 1.0) : (f >= 1.0);
            if (past) b = t; else a = t;
            double tn = (df != 0) ? t - (f - 1.0) / df : 0.5 * (a + b);
            if (!(tn > a && tn < b)) tn = 0.5 * (a + b);
            if (std::fabs(tn - t) < 0.25 * tol) {
                // converged: make sure the returned point is past the surface
                double fb, dfb;
                double tb = std::min(b, tn + 0.5 * tol);
                field_along(r, tb, fb, dfb);
                if (inside ? (fb <= 1.0) : (fb >= 1.0)) return tb;
                a = std::max(a, tb);
            }
            t = tn;
        }
        return b;
    }
};

}  // namespace lentis
