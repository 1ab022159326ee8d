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
    // knot_y is decreasing: the last j with y < knot_y[j]. With knot_y[j] =
    // N / (j + 1) that is j = ceil(N / y) - 2 in exact arithmetic; the
    // estimate floor(N / y) - 1 differs by at most one (the roundings of N /
    // y and of the knots, and y on a knot), which the comparisons with the
    // knots themselves then settle.
    const int last = int(knot_y.size()) - 1;
    const Real q = Real(zones) / y;  // > 1 (y < N), inf at y = 0
    int j = q > Real(last + 1) ? last : int(q) - 1;
    if (j < 0) j = 0;
    if (j < last && y < knot_y[j + 1]) ++j;
    if (j > 0 && !(y < knot_y[j])) --j;
    return j;
}

inline Real Blob::zone_g(Real y) const {
    const int j = zone_of(y);
    return j < 0 ? Real(0) : slope[j] * y + icept[j];
}

inline Real Blob::zone_value(int i, Vec3 p) const {
    return (strengths[i] > 0 ? Real(1) : Real(-1)) * zone_g(inv_k[i] * length_sq(p - centers[i]));
}

inline Real Blob::intersect_zones(const Ray& r, Real tmin, Real tmax, BlobScratch& scratch) const {
    auto& ev = scratch.events;
    auto& met = scratch.met;
    met.clear();
    scratch.blocks.clear();
    // The sources whose outer zone sphere the ray meets, in the sphere tree's
    // order, with their closest approach (blobs too large for float boxes:
    // through the sphere tree itself). A source of a leaf the ray reaches is
    // tested on the tree-order copies (ex, ey, ez, eaw: contiguous, where
    // centers[i] is a random access): a ray that passes its centre farther
    // than the outer zone sphere (perp2 > N / inv_k = N |w|) crosses none of
    // its shells. N |w| and N / inv_k differ by a few ulps, so only sources
    // past it by a relative 1e-12 are dropped here; the shells decide the rest.
    const Real reach2 = Real(zones) * (1 + ulps_of(1e-12));
    auto meet = [&](int i, Vec3 oc, Real aw) {
        const Real bb = dot(oc, r.d);  // t of closest approach is -bb
        const Real perp2 = length_sq(oc - bb * r.d);
        if (perp2 > reach2 * aw) return;
        met.push_back({bb, perp2, length_sq(oc), i});
    };
    // (a handful of sources are all tested in tree order, the order the
    // boxes reach them in: the boxes' set-up costs more than they cull)
    if (centers.size() <= kDirectSources)
        for (size_t q = 0; q < centers.size(); ++q) meet(tree.order[q], r.o - Vec3{ex[q], ey[q], ez[q]}, eaw[q]);
    else if (!boxes.empty())
        boxes.traverse(r, tmin, tmax, [&](int q) { meet(tree.order[q], r.o - Vec3{ex[q], ey[q], ez[q]}, eaw[q]); });
    else
        tree.traverse(r, tmin, tmax, [&](int i) { meet(i, r.o - centers[i], Real(1) / inv_k[i]); });
    // A bound first. g_N decreases in y, so a positive source's approximate
    // share over [tmin, tmax] is largest where y(t) = k ((t + bb)^2 + perp2)
    // is smallest, at t* (the closest approach clamped into the range);
    // negative sources only lower the field. If the sum of those largest
    // shares stays below 1 no t reaches the surface, and the ray is a miss
    // without crossings (most rays that enter the bound: shadow rays past
    // the glass, rays through its outer shells). The shares are g_N on the
    // zone containing y*, linear in y there; the margin 1e-9 is far above
    // the rounding of the walk's quadratics (relative ~1e-15 of the y of the
    // outer shells, <= N), so no root the walk finds is dropped.
    Real upper = 0;
    for (const ZoneSource& m : met) {
        if (strengths[m.i] < 0) continue;
        const Real ts = std::min(std::max(-m.bb, tmin), tmax);
        upper += zone_g(inv_k[m.i] * (sq(ts + m.bb) + m.perp2));
    }
    if (upper < 1 - Real(1e-9)) return kInf;
    // Each source's crossings as a sorted block: the entries inwards (t0
    // grows from sphere to sphere), then the exits outwards, each with the
    // increments of the quadratic's coefficients it brings: inside sphere j
    // the share is sg (slope_j y + icept_j), y = k (t^2 + 2 bb t + cc).
    // (ev's size is a capacity, n the crossings in it. A few sources' fit
    // in 2 (N - 1) each; more are counted first, since a ray along a line of
    // many sources can cross 10^7 shells, and the list is then made that
    // long at once, not grown by copies.)
    scratch.knot_sq.resize(knot_pad.size());
    Real* half = scratch.knot_sq.data();  // (a source's half chords)
    size_t need = 2 * knot_y.size() * met.size();
    if (met.size() > kMergeBlocks) {
        need = 0;
        for (const ZoneSource& m : met) need += 2 * crossed_knots(m, tmin, tmax, half);
    }
    if (ev.size() < need) {
        std::vector<BlobEvent>().swap(ev);
        ev.resize(need);
    }
    size_t n = 0;
    for (const ZoneSource& m : met) {
        const size_t J = crossed_knots(m, tmin, tmax, half);
        if (J == 0) continue;
        const int i = m.i;
        const Real sg = strengths[i] > 0 ? 1.0 : -1.0, k = inv_k[i];
        const size_t start = n;
        n += 2 * J;
        BlobEvent* out = ev.data() + start;
        for (size_t j = 0; j < J; ++j) {
            const Real ds = sg * dslope[j], di = sg * dicept[j];
            const Real a = ds * k, b = a * 2 * m.bb, c = a * m.cc + di;
            out[j] = {-m.bb - half[j], a, b, c};
            out[2 * J - 1 - j] = {-m.bb + half[j], -a, -b, -c};
        }
        scratch.blocks.push_back(start);
    }
    if (n < 2) return kInf;
    const auto& blocks = scratch.blocks;
    const size_t nb = blocks.size();
    if (nb > kMergeBlocks) {
        // many sources: one sort (not stable; ties between sources are
        // crossings at the same t, whose order changes no segment)
        std::sort(ev.begin(), ev.begin() + n, [](const BlobEvent& x, const BlobEvent& y) { return x.t < y.t; });
        size_t i = 0;
        return walk_zones(ev, tmin, tmax, [&] { return i < n ? i++ : SIZE_MAX; });
    }
    // few sources: merge the blocks' heads on the fly, ties to the lower
    // block (the order of a stable merge); each head's t is kept beside it
    // (inf once its block is done), so a step reads no event but the one taken
    size_t head[kMergeBlocks], end[kMergeBlocks];
    Real ht[kMergeBlocks];
    for (size_t b = 0; b < nb; ++b) {
        head[b] = blocks[b];
        end[b] = b + 1 < nb ? blocks[b + 1] : n;
        ht[b] = ev[head[b]].t;
    }
    return walk_zones(ev, tmin, tmax, [&] {
        size_t from = 0;
        for (size_t b = 1; b < nb; ++b)
            if (ht[b] < ht[from]) from = b;
        if (!(ht[from] < kInf)) return SIZE_MAX;
        const size_t e = head[from]++;
        ht[from] = head[from] < end[from] ? ev[head[from]].t : kInf;
        return e;
    });
}

inline size_t Blob::crossed_knots(const ZoneSource& m, Real tmin, Real tmax, Real* sq) const {
    const size_t nk = knot_y.size();
#if LENTIS_VECTOR_EXT
    constexpr int L = kKnotLanes;
    const vreal k = splat_n(inv_k[m.i]), perp2 = splat_n(m.perp2), tc = splat_n(-m.bb);
    const vreal lo = splat_n(tmin), hi = splat_n(tmax), zero = splat_n(Real(0));
    for (size_t j0 = 0; j0 < nk; j0 += L) {
        const vreal disc = load_n(&knot_pad[j0]) / k - perp2;
        const vreal h = sqrt_n(max_n(disc, zero));
        __builtin_memcpy(sq + j0, &h, sizeof h);
        const vmask in = (disc >= zero) & (tc + h > lo) & (tc - h < hi);
        for (int l = 0; l < L; ++l)
            if (!in[l]) return std::min(nk, j0 + l);
    }
    return nk;
#else
    for (size_t j = 0; j < nk; ++j) {
        const Real disc = knot_y[j] / inv_k[m.i] - m.perp2;
        if (disc < 0) return j;
        sq[j] = std::sqrt(disc);
        if (-m.bb + sq[j] <= tmin || -m.bb - sq[j] >= tmax) return j;
    }
    return nk;
#endif
}

template <class Next>
inline Real Blob::walk_zones(const std::vector<BlobEvent>& ev, Real tmin, Real tmax, Next&& next) {
    Real A = 0, B = 0, C = -1.0;  // field - 1
    // A segment is solved only where it may hold a root. Written about its
    // start lo, p(lo + u) = A u^2 + b u + c on [0, wd], with p(wd) = ph. A
    // root needs a sign change between c and ph, or an extremum inside of
    // the other sign: A c > 0 (a minimum of a positive p, a maximum of a
    // negative one), the vertex -b / 2A in (0, wd) (A b < 0, |b| < 2 |A| wd)
    // and b^2 >= 4 A c. The field is continuous across a crossing, but its
    // two quadratics round differently there, so a sign change between the
    // previous segment's end and this one's start (the surface through a
    // knot) is solved too. Every other segment is one the solve would reject
    // (its roots, if any, lie outside it by more than the solve's hair),
    // and the walk costs one square root a segment only where the surface is.
    Real prev = kInf;  // p at the previous segment's end (none yet)
    for (size_t e = next(), f; e != SIZE_MAX; e = f) {
        A += ev[e].a; B += ev[e].b; C += ev[e].c;
        if (ev[e].t >= tmax) break;
        f = next();
        if (f == SIZE_MAX) break;
        Real lo = std::max(ev[e].t, tmin), hi = std::min(ev[f].t, tmax);
        if (!(lo < hi)) continue;
        const Real b = 2 * A * lo + B, c = (A * lo + B) * lo + C, wd = hi - lo;
        const Real ph = c + wd * (b + A * wd);
        if (prev == kInf) prev = c;
        const bool neg = c < 0 && ph < 0 && prev < 0, pos = c > 0 && ph > 0 && prev > 0;
        prev = ph;
        if ((neg || pos) &&
            !(A * c > 0 && A * b < 0 && std::fabs(b) <= 2 * std::fabs(A) * wd * (1 + ulps_of(1e-12)) &&
              b * b >= 4 * A * c * (1 - ulps_of(1e-12))))
            continue;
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
