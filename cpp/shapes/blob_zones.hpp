// blob_zones.hpp - the zone-table march of Blob (method "zones") (the declarations and their
// derivations are in blob.hpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <vector>

#include "blob.hpp"

LENTIS_NAMESPACE_BEGIN

inline int Blob::zone_of(Real y) const {
    if (!(y < knot_y[0])) return -1;
    // knot_y is decreasing: find the last j with y < knot_y[j]
    int lo = 0, hi = int(knot_y.size()) - 1;
    while (lo < hi) {
        int mid = (lo + hi + 1) / 2;
        if (y < knot_y[mid]) lo = mid; else hi = mid - 1;
    }
    return lo;
}

inline Real Blob::zone_value(int i, Vec3 p) const {
    Real y = inv_k[i] * length_sq(p - centers[i]);
    int j = zone_of(y);
    if (j < 0) return 0;
    return (strengths[i] > 0 ? Real(1) : Real(-1)) * (slope[j] * y + icept[j]);
}

inline Real Blob::intersect_zones(const Ray& r, Real tmin, Real tmax, BlobScratch& scratch) const {
    auto& ev = scratch.events;
    auto& exits = scratch.exits;
    ev.clear();
    scratch.blocks.clear();
    auto add = [&](int i) {
        Real s = strengths[i];
        Real sg = s > 0 ? 1.0 : -1.0, k = inv_k[i];
        Vec3 oc = r.o - centers[i];
        Real bb = dot(oc, r.d);               // t of closest approach is -bb
        Real perp2 = length_sq(oc - bb * r.d); // squared miss distance
        Real cc = length_sq(oc);
        // y(t) = k (t^2 + 2 bb t + cc)
        Real prev_slope = 0, prev_icept = 0;
        const size_t start = ev.size();
        exits.clear();
        for (size_t j = 0; j < knot_y.size(); ++j) {
            Real r2 = knot_y[j] / k;
            Real disc = r2 - perp2;
            if (disc < 0) break;  // inner spheres are missed too
            Real sq = std::sqrt(disc);
            Real t0 = -bb - sq, t1 = -bb + sq;
            Real ds = sg * (slope[j] - prev_slope), di = sg * (icept[j] - prev_icept);
            prev_slope = slope[j]; prev_icept = icept[j];
            if (t1 <= tmin || t0 >= tmax) continue;
            // contribution increment ds * y(t) + di as a quadratic in t
            BlobEvent e{t0, ds * k, ds * k * 2 * bb, ds * k * cc + di};
            ev.push_back(e);
            exits.push_back({t1, -e.a, -e.b, -e.c});
        }
        ev.insert(ev.end(), exits.rbegin(), exits.rend());
        if (ev.size() > start) scratch.blocks.push_back(start);
    };
    // the sources whose outer zone box the ray may meet, in the sphere tree's
    // order (blobs too large for float boxes: through the sphere tree itself)
    // A source of a leaf the ray reaches is first tested on the tree-order
    // copies (ex, ey, ez, eaw: contiguous, where centers[i] is a random
    // access): a ray that passes its centre farther than the outer zone sphere
    // (perp2 > N / inv_k = N |w|) adds no crossing in add() either. perp2 is
    // computed as add() computes it, from the same doubles; N |w| and N /
    // inv_k differ by a few ulps, so only sources past it by a relative 1e-12
    // are skipped here, and add() decides the rest.
    const Real reach2 = Real(zones) * (1 + ulps_of(1e-12));
    if (!boxes.empty())
        boxes.traverse(r, tmin, tmax, [&](int q) {
            const Vec3 oc = r.o - Vec3{ex[q], ey[q], ez[q]};
            const Real bb = dot(oc, r.d);
            if (length_sq(oc - bb * r.d) > reach2 * eaw[q]) return;
            add(tree.order[q]);
        });
    else tree.traverse(r, tmin, tmax, add);
    if (ev.size() < 2) return kInf;
    const auto& blocks = scratch.blocks;
    const size_t nb = blocks.size();
    if (nb > kMergeBlocks) {
        // many sources: one sort (not stable; ties between sources are
        // crossings at the same t, whose order changes no segment)
        std::sort(ev.begin(), ev.end(), [](const BlobEvent& x, const BlobEvent& y) { return x.t < y.t; });
        size_t i = 0;
        return walk_zones(ev, tmin, tmax, [&] { return i < ev.size() ? i++ : SIZE_MAX; });
    }
    // few sources: merge the blocks' heads on the fly, ties to the lower
    // block (the order of a stable merge)
    size_t head[kMergeBlocks], end[kMergeBlocks];
    for (size_t b = 0; b < nb; ++b) {
        head[b] = blocks[b];
        end[b] = b + 1 < nb ? blocks[b + 1] : ev.size();
    }
    return walk_zones(ev, tmin, tmax, [&] {
        size_t best = SIZE_MAX, from = 0;
        for (size_t b = 0; b < nb; ++b)
            if (head[b] < end[b] && (best == SIZE_MAX || ev[head[b]].t < ev[best].t)) { best = head[b]; from = b; }
        if (best != SIZE_MAX) ++head[from];
        return best;
    });
}

template <class Next>
inline Real Blob::walk_zones(const std::vector<BlobEvent>& ev, Real tmin, Real tmax, Next&& next) {
    Real A = 0, B = 0, C = -1.0;  // field - 1
    for (size_t e = next(), f; e != SIZE_MAX; e = f) {
        A += ev[e].a; B += ev[e].b; C += ev[e].c;
        if (ev[e].t >= tmax) break;
        f = next();
        if (f == SIZE_MAX) break;
        Real lo = std::max(ev[e].t, tmin), hi = std::min(ev[f].t, tmax);
        if (!(lo < hi)) continue;
        Real t = smallest_root_in(A, B, C, lo, hi, tmin);
        if (t < kInf) return t;
    }
    return kInf;
}

inline Real Blob::smallest_root_in(Real A, Real B, Real C, Real lo, Real hi, Real tmin) {
    // p(lo + u) = A u^2 + (2 A lo + B) u + (A lo^2 + B lo + C)
    Real b = 2 * A * lo + B, c = (A * lo + B) * lo + C;
    Real wd = hi - lo;
    Real roots[2];
    int n = 0;
    if (A == 0 || std::fabs(A) * wd < ulps_of(1e-12) * std::fabs(b)) {
        if (b != 0) roots[n++] = -c / b;
    } else {
        Real disc = b * b - 4 * A * c;
        if (disc < 0) return kInf;
        Real q = -Real(0.5) * (b + std::copysign(std::sqrt(disc), b));
        Real u0 = q / A, u1 = (q != 0) ? c / q : Real(0.0);
        if (u0 > u1) std::swap(u0, u1);
        roots[n++] = u0; roots[n++] = u1;
    }
    // a root on a shell boundary (the surface passing through a knot) may
    // round to just outside both neighbouring intervals: accept roots a
    // hair outside and clamp them in
    const Real eps = ulps_of(1e-12) * (std::fabs(lo) + wd);
    for (int i = 0; i < n; ++i)
        if (roots[i] >= -eps && roots[i] <= wd + eps) {
            Real t = lo + std::min(std::max(roots[i], Real(0.0)), wd);
            if (t > tmin) return t;
        }
    return kInf;
}

LENTIS_NAMESPACE_END
