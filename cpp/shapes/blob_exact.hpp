// blob_exact.hpp - the exact march of Blob (method "exact"): node and segment bounds, the
// window with its Taylor far field, and the crossing (the declarations and their
// derivations are in blob.hpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "blob.hpp"

LENTIS_NAMESPACE_BEGIN

inline Real Blob::near_dist2(const Ray& r, Real ta, Real tb, Vec3 c) {
    Vec3 rel = c - r.o;
    Real u = std::min(tb, std::max(ta, dot(rel, r.d)));
    return length_sq(rel - u * r.d);
}

inline Real Blob::far_dist2(const Ray& r, Real ta, Real tb, Vec3 c) {
    return std::max(length_sq(r.at(ta) - c), length_sq(r.at(tb) - c));
}

inline void Blob::prepare_moments() {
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
            Real W = 0, S2 = 0, rho = 0;
            Vec3 m;
            if (nd.count > 0) {
                auto part = [&](int q) { return s == 0 ? std::max(ew[q], Real(0.0)) : std::max(-ew[q], Real(0.0)); };
                for (int q = nd.first; q < nd.first + nd.count; ++q) {
                    W += part(q); m += part(q) * Vec3{ex[q], ey[q], ez[q]};
                }
                if (W > 0) m = m / W;
                for (int q = nd.first; q < nd.first + nd.count; ++q) {
                    if (part(q) == 0) continue;
                    Real d2 = length_sq(Vec3{ex[q], ey[q], ez[q]} - m);
                    S2 += part(q) * d2; rho = std::max(rho, std::sqrt(d2));
                }
                M.link = nd.first; M.count = short(nd.count);
            } else {
                const BlobNodeSide& L = side[s][k + 1];
                const BlobNodeSide& R = side[s][nd.right];
                W = L.W + R.W;
                if (W > 0) m = (L.W * L.m + R.W * R.m) / W;
                for (const BlobNodeSide* c : {&L, &R}) {
                    if (!(c->W > 0)) continue;
                    Real d2 = length_sq(c->m - m);  // parallel axes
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
            M.S2 = S2 * (1 + ulps_of(1e-12));
            M.rho = rho * (1 + ulps_of(1e-12));
            M.dip = 2 * W * 300 * ulps_of(2.3e-16) * (max_abs(m) + M.rho);
        }
        side[0][k].other = side[1][k].W > 0;
        side[1][k].other = side[0][k].W > 0;
    }
}

inline bool Blob::node_bound(const Ray& r, Real ta, Real tb, int k, int P, BlobBoundItem& it) const {
    const BlobNodeSide& M = side[P][k];
    Real hi = 0, err = 0;
    if (M.W > 0) {  // the terms of the sign sought, from above
        Real D2 = near_dist2(r, ta, tb, M.m), rho = M.rho;
        if (!(rho * rho < kOpen * kOpen * D2)) return false;
        // W/D^2 + g(rho/D) S2/D^4 + dip/D^3, g(q)/D^4 = (3 - 2q)/(D^2 (D - rho)^2)
        Real D = std::sqrt(D2), e2 = sq(D - rho);
        Real den = 1 / (D2 * D * e2);
        err = ((3 * D - 2 * rho) * M.S2 + M.dip * e2) * den;
        hi = M.W * D * e2 * den + err;
    }
    if (M.other) {  // the terms of the other sign, from below
        const BlobNodeSide& O = side[1 - P][k];
        Real Df2 = far_dist2(r, ta, tb, O.m), rho = O.rho;
        Real Df = std::sqrt(Df2);
        Real lo = O.W / sq(Df + rho);
        Real mono_far = O.W / Df2;
        if (rho * rho < kOpen * kOpen * Df2) {
            Real Dn2 = near_dist2(r, ta, tb, O.m);
            if (rho * rho < kOpen * kOpen * Dn2) {
                Real Dn = std::sqrt(Dn2);
                Real g = (3 * Dn - 2 * rho) / (Dn2 * Dn * sq(Dn - rho));  // g(rho/Dn) / Dn^4
                lo = std::max(lo, mono_far - g * O.S2 - O.dip / (Dn2 * Dn));
            }
        }
        hi -= lo; err += mono_far - lo;
    }
    it = {err, hi, k};
    return true;
}

inline void Blob::taylor_range(Vec3 p, Vec3 d, size_t lo, size_t hi, Taylor& out) const {
    size_t i = lo;
#ifdef LENTIS_VECTOR_EXT
    const vsum px = splat_n<vsum>(p.x), py = splat_n<vsum>(p.y), pz = splat_n<vsum>(p.z);
    const vsum dx = splat_n<vsum>(d.x), dy = splat_n<vsum>(d.y), dz = splat_n<vsum>(d.z);
    vsum f = {}, f1 = {}, f2 = {}, ab = {};
    for (; i + kSumLanes <= hi; i += kSumLanes) {
        vsum qx = px - load_n<vsum>(&ex[i]), qy = py - load_n<vsum>(&ey[i]), qz = pz - load_n<vsum>(&ez[i]);
        vsum inv = 1.0 / (qx * qx + qy * qy + qz * qz);
        vsum tau = qx * dx + qy * dy + qz * dz;
        vsum wi = load_n<vsum>(&ew[i]) * inv;
        f += wi;
        f1 -= 2.0 * wi * tau * inv;
        f2 += wi * inv * (8.0 * tau * tau * inv - 2.0);
        ab += load_n<vsum>(&eaw[i]) * inv;
    }
    out.f += hsum(f);
    out.f1 += hsum(f1);
    out.f2 += hsum(f2);
    out.abs += hsum(ab);
#endif
    for (; i < hi; ++i) {
        Real qx = p.x - ex[i], qy = p.y - ey[i], qz = p.z - ez[i];
        Real inv = 1 / (qx * qx + qy * qy + qz * qz);
        Real tau = qx * d.x + qy * d.y + qz * d.z;
        Real wi = ew[i] * inv;
        out.f += wi;
        out.f1 -= 2 * wi * tau * inv;
        out.f2 += wi * inv * (8 * tau * tau * inv - 2);
        out.abs += eaw[i] * inv;
    }
}

inline Real Blob::exact_field(Vec3 p) const {
    const size_t n = ex.size();
    size_t i = 0;
    Real f = 0;
#ifdef LENTIS_VECTOR_EXT
    const vsum px = splat_n<vsum>(p.x), py = splat_n<vsum>(p.y), pz = splat_n<vsum>(p.z);
    vsum acc = {};
    for (; i + kSumLanes <= n; i += kSumLanes) {
        vsum qx = px - load_n<vsum>(&ex[i]), qy = py - load_n<vsum>(&ey[i]), qz = pz - load_n<vsum>(&ez[i]);
        acc += load_n<vsum>(&ew[i]) / (qx * qx + qy * qy + qz * qz);
    }
    f = hsum(acc);
#endif
    for (; i < n; ++i) {
        Real qx = p.x - ex[i], qy = p.y - ey[i], qz = p.z - ez[i];
        f += ew[i] / (qx * qx + qy * qy + qz * qz);
    }
    return f;
}

inline Vec3 Blob::exact_gradient(Vec3 p) const {
    const size_t n = ex.size();
    size_t i = 0;
    Vec3 g;
#ifdef LENTIS_VECTOR_EXT
    const vsum px = splat_n<vsum>(p.x), py = splat_n<vsum>(p.y), pz = splat_n<vsum>(p.z);
    vsum gx = {}, gy = {}, gz = {};
    for (; i + kSumLanes <= n; i += kSumLanes) {
        vsum qx = px - load_n<vsum>(&ex[i]), qy = py - load_n<vsum>(&ey[i]), qz = pz - load_n<vsum>(&ez[i]);
        vsum d2 = qx * qx + qy * qy + qz * qz;
        vsum c = -2.0 * load_n<vsum>(&ew[i]) / (d2 * d2);
        gx += c * qx; gy += c * qy; gz += c * qz;
    }
    g = Vec3{hsum(gx), hsum(gy), hsum(gz)};
#endif
    for (; i < n; ++i) {
        Real qx = p.x - ex[i], qy = p.y - ey[i], qz = p.z - ez[i];
        Real d2 = qx * qx + qy * qy + qz * qz;
        Real c = -2 * ew[i] / (d2 * d2);
        g += Vec3{c * qx, c * qy, c * qz};
    }
    return g;
}

inline bool Blob::collect_near(const Ray& r, Window& L, BlobScratch& sc, size_t max_near) const {
    const Real Rn = kNear * (L.wb - L.wa);
    auto& near = sc.near;
    near.clear();
    Real K3 = 0, est = 0;
    const Vec3 pa = r.at(L.wa);
    if (tree.empty()) return true;
    int stack[SphereTree::kMaxDepth * 2];
    int sp = 0;
    stack[sp++] = 0;
    while (sp > 0) {
        const int k = stack[--sp];
        const TreeNode& nd = tree.nodes[k];
        Real dn = std::sqrt(near_dist2(r, L.wa, L.wb, nd.pc));
        Real dmin = dn - nd.pr;
        if (dmin >= Rn && nd.pr <= Real(0.25) * dn) {  // every source is far: bound the node
            K3 += 24 * (nd.wpos + nd.wneg) / (sq(sq(dmin)) * dmin);
            est += (nd.wpos - nd.wneg) / length_sq(nd.pc - pa);
            continue;
        }
        if (nd.count == 0) { stack[sp++] = nd.right; stack[sp++] = k + 1; continue; }
        for (int q = nd.first; q < nd.first + nd.count; ++q) {
            if (ew[q] == 0) continue;
            Vec3 c{ex[q], ey[q], ez[q]};
            Real d2 = near_dist2(r, L.wa, L.wb, c);
            if (d2 >= Rn * Rn) {
                K3 += 24 * eaw[q] / (sq(d2) * std::sqrt(d2));
                est += ew[q] / length_sq(c - pa);
                continue;
            }
            if (near.size() >= max_near) return false;
            Vec3 rel = c - r.o;
            Real tc = dot(rel, r.d);
            near.push_back({ew[q], tc, length_sq(rel - tc * r.d), q});
        }
    }
    std::sort(near.begin(), near.end(), [](const BlobNear& a, const BlobNear& b) { return a.index < b.index; });
    L.K3 = K3 * (1 + ulps_of(1e-12));
    L.far_estimate = est;
    return true;
}

inline void Blob::anchor(const Ray& r, Window& L, Real t0, const BlobScratch& sc) const {
    Vec3 p = r.at(t0);
    Taylor tf;
    size_t lo = 0;
    for (const auto& nr : sc.near) {
        taylor_range(p, r.d, lo, size_t(nr.index), tf);
        lo = size_t(nr.index) + 1;
    }
    taylor_range(p, r.d, lo, ex.size(), tf);
    L.t0 = t0; L.A = tf.f; L.B = tf.f1; L.C = tf.f2;
    L.E0 = (Real(ex.size()) + 16) * ulps_of(2.3e-16) * tf.abs;
}

inline Real Blob::expected_crossing(const Window& L, const BlobScratch& sc) const {
    Real t = L.wa;
    for (int i = 0; i < 12; ++i) {
        Real f, df, mag;
        near_value(sc, t, f, df, mag);
        f += L.far_estimate - 1;
        if (!(df != 0) || !std::isfinite(f)) break;
        Real tn = t - f / df;
        if (!(tn >= L.wa && tn <= L.wb)) break;
        if (std::fabs(tn - t) < Real(1e-6) * (L.wb - L.wa)) return tn;
        t = tn;
    }
    return t;
}

inline void Blob::near_value(const BlobScratch& sc, Real t, Real& f, Real& df, Real& mag) {
    f = 0; df = 0; mag = 0;
    for (const auto& nr : sc.near) {
        Real u = t - nr.tc, d2 = nr.b2 + u * u;
        Real v = nr.w / d2;
        f += v; mag += std::fabs(v);
        df -= 2 * v * u / d2;
    }
}

inline void Blob::model_at(const Window& L, const BlobScratch& sc, Real t, Real& m, Real& dm, Real& err) const {
    Real fn, dfn, mag;
    near_value(sc, t, fn, dfn, mag);
    Real s = t - L.t0;
    m = fn + L.A + s * (L.B + Real(0.5) * s * L.C);
    dm = dfn + L.B + s * L.C;
    err = L.K3 * sq(s) * std::fabs(s) / 6 + L.E0 +
          ulps_of(Real(1e-14)) * (mag + std::fabs(L.A) + std::fabs(s * L.B) + std::fabs(Real(0.5) * s * s * L.C));
}

inline int Blob::classify(const Window& L, const BlobScratch& sc, Real t, int sg) const {
    Real m, dm, e;
    model_at(L, sc, t, m, dm, e);
    Real v = sg * (m - 1);
    if (v - e >= 0) return 1;
    if (v + e < 0) return -1;
    return 0;
}

inline Real Blob::window_bound(const Window& L, const BlobScratch& sc, Real a, Real b, int sg) const {
    Real u = 0, mag = 0;
    for (const auto& nr : sc.near) {
        Real ws = sg * nr.w;
        Real gap = nr.tc < a ? a - nr.tc : (nr.tc > b ? nr.tc - b : Real(0.0));
        Real d2 = ws > 0 ? nr.b2 + gap * gap : nr.b2 + std::max(sq(a - nr.tc), sq(b - nr.tc));
        Real v = ws / d2;  // +inf for a source of the sign sought on the segment
        u += v; mag += std::fabs(v);
    }
    // the far polynomial's maximum over s in [sa, sb]
    Real sa = a - L.t0, sb = b - L.t0;
    Real A = sg * L.A, B = sg * L.B, C = sg * L.C;
    auto q = [&](Real s) { return A + s * (B + Real(0.5) * s * C); };
    Real qm = std::max(q(sa), q(sb));
    if (C < 0) {
        Real sv = -B / C;
        if (sv > sa && sv < sb) qm = std::max(qm, q(sv));
    }
    Real smax = std::max(std::fabs(sa), std::fabs(sb));
    Real err = L.K3 * sq(smax) * smax / 6 + L.E0 +
                 ulps_of(Real(1e-14)) * (mag + std::fabs(A) + smax * std::fabs(B) + Real(0.5) * smax * smax * std::fabs(C));
    return u + qm + err;
}

inline Blob::LocalResult Blob::local_march(const Ray& r, Real t, Real l_fail, Real t_end, int sg, BlobScratch& sc,
                        long& iters) const {
    const Real feature = feature_size();
    Window L;
    L.wa = t; L.wb = std::min(t_end, t + kWindow * l_loc());
    // shorter windows where the sources crowd (a window of one feature
    // takes whatever the near list is)
    while (!collect_near(r, L, sc, L.wb - L.wa > feature ? size_t(kMaxNear) : ex.size()))
        L.wb = L.wa + std::max(feature, Real(0.25) * (L.wb - L.wa));
    anchor(r, L, expected_crossing(L, sc), sc);
    int anchors = 1;
    Real a = t, l = std::max(feature, Real(0.5) * std::min(l_fail, L.wb - L.wa));
    while (++iters < kMaxIter) {
        if (a >= L.wb) return {0, L.wb, l};
        Real b = std::min(a + l, L.wb);
        Real ub = window_bound(L, sc, a, b, sg);
        if (ub < sg) { a = b; l *= 2; continue; }
        if (b - a > Real(1.01) * feature) {  // (a margin: a + feature - a may round up)
            Real ua = window_bound(L, sc, a, a, sg);
            Real frac = ub > ua ? (sg - ua) / (ub - ua) : Real(0.5);
            // the Taylor remainder is in the way: re-anchor where the
            // surface is expected
            Real s = std::max(std::fabs(b - L.t0), std::fabs(a - L.t0));
            Real rem = L.K3 * s * s * s / 6;
            if (anchors < kMaxAnchors && !(rem < Real(0.25) * (sg - ua))) {
                anchor(r, L, a + std::min(Real(1.0), std::max(Real(0.0), frac)) * (b - a), sc);
                ++anchors;
                continue;
            }
            l = std::max(feature, (b - a) * std::min(Real(0.5), std::max(Real(0.05), Real(0.9) * frac)));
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

inline Real Blob::refine(const Ray& r, Window& L, const BlobScratch& sc, Real a, Real b, int sg) const {
    const Real tol = tolerance;
    int anchors = 0;
    auto decide = [&](Real t) {
        int c = classify(L, sc, t, sg);
        if (c == 0 && anchors < 8) { anchor(r, L, t, sc); ++anchors; c = classify(L, sc, t, sg); }
        return c;  // 0: within rounding of the surface
    };
    Real t = b;
    for (int i = 0; i < 100 && b - a > tol; ++i) {
        Real m, dm, e;
        model_at(L, sc, t, m, dm, e);
        Real tn = (dm != 0 && std::isfinite(m)) ? t - (m - 1) / dm : Real(0.5) * (a + b);
        if (!(tn > a && tn < b)) tn = Real(0.5) * (a + b);
        if (std::fabs(tn - t) < Real(0.25) * tol) {
            Real lo = std::max(a, tn - Real(0.45) * tol), hi = std::min(b, tn + Real(0.45) * tol);
            int cl = lo > a ? decide(lo) : -1, ch = hi < b ? decide(hi) : 1;
            if (cl == 0) return lo;
            if (ch == 0) return hi;
            if (cl > 0) b = lo; else a = lo;
            if (ch > 0) b = std::min(b, hi); else a = std::max(a, hi);
            t = Real(0.5) * (a + b);
            continue;
        }
        int c = decide(tn);
        if (c == 0) return tn;
        if (c > 0) b = tn; else a = tn;
        t = tn;
    }
    return b;
}

inline Real Blob::source_share(const Ray& r, Real ta, Real tb, int q, int sg) const {
    const Vec3 c{ex[q], ey[q], ez[q]};
    const Real ws = sg * ew[q];
    Real d2 = ws > 0 ? near_dist2(r, ta, tb, c) : far_dist2(r, ta, tb, c);
    if (!(d2 > 0)) return ws > 0 ? kInf : Real(0.0);  // on the segment: unbounded, or (other sign) at most 0
    return ws / d2;
}

inline void Blob::add_source(const Ray& r, Real ta, Real tb, int q, int sg, BoundSums& sums,
                             BlobScratch& sc) const {
    const Real v = source_share(r, ta, tb, q, sg);
    sc.bound_src.push_back(q); sc.bound_val.push_back(v); sums.add(v);
}

template <class OnSource, class OnNode>
inline void Blob::walk_bound(const Ray& r, Real ta, Real tb, int root, int P, OnSource&& on_source,
                             OnNode&& on_node) const {
    const std::vector<BlobNodeSide>& S = side[P];
    int stack[SphereTree::kMaxDepth + 4];
    int sp = 0;
    stack[sp++] = root;
    while (sp > 0) {
        const int k = stack[--sp];
        BlobBoundItem it;
        if (node_bound(r, ta, tb, k, P, it)) { on_node(it); continue; }
        const BlobNodeSide& nd = S[k];
        if (nd.count == 0) { stack[sp++] = nd.link; stack[sp++] = k + 1; continue; }
        leaf_sources(nd, on_source);
    }
}

template <class OnSource>
inline void Blob::leaf_sources(const BlobNodeSide& leaf, OnSource&& on_source) const {
    for (int q = leaf.link; q < leaf.link + leaf.count; ++q)
        if (ew[q] != 0) on_source(q);
}

inline Real Blob::tightening(const Ray& r, Real ta, Real tb, Vec3 c, Real w) {
    Real dn = near_dist2(r, ta, tb, c), df = far_dist2(r, ta, tb, c);
    if (!(dn > 0)) return kInf;
    return std::fabs(w) * (1 / dn - 1 / df);
}

inline Real Blob::settle_cut(const Ray& r, Real ta, Real tb, int P, size_t src0, BlobScratch& sc) const {
    static constexpr Real kCuts[] = {1e-2, 1e-3, 1e-4, 1e-5, 1e-6};
    constexpr int n = int(sizeof(kCuts) / sizeof(kCuts[0]));
    Real below[n] = {};
    auto& gain = sc.bound_gain;
    gain.clear();
    auto tally = [&](Real g) {
        gain.push_back(g);
        for (int j = 0; j < n; ++j)
            if (g < kCuts[j]) below[j] += g;
    };
    for (size_t i = src0; i < sc.bound_src.size(); ++i) {
        const int q = sc.bound_src[i];
        tally(tightening(r, ta, tb, Vec3{ex[q], ey[q], ez[q]}, ew[q]));
    }
    // a node's: that of its weights at its centroid (its remainder shrinks too, and is opened if in the way)
    for (const auto& it : sc.bound_items) {
        const BlobNodeSide& M = side[P][it.node];
        const BlobNodeSide& O = side[1 - P][it.node];
        tally(tightening(r, ta, tb, M.m, M.W) + (M.other ? tightening(r, ta, tb, O.m, O.W) : Real(0.0)));
    }
    for (int j = 0; j < n; ++j)
        if (below[j] <= kSettleBudget) return kCuts[j];
    return 0;
}

inline void Blob::BoundSums::add(Real v) { h += v; mag += std::fabs(v); }
inline void Blob::BoundSums::add(const BlobBoundItem& it) { add(it.hi); err += it.err; }
inline bool Blob::BoundSums::proves(int sg) const { return h + ulps_of(1e-13) * mag < sg; }
// opening cannot prove it: the bound without any remainder still fails
inline bool Blob::BoundSums::hopeless(int sg) const { return h - err >= sg; }

inline Blob::BoundSums Blob::settle(const Ray& r, Real ta, Real tb, int P, BlobSegmentBound& out,
                                     BlobScratch& sc) const {
    const Real cut = settle_cut(r, ta, tb, P, out.src0, sc);
    const auto& gain = sc.bound_gain;
    BoundSums kept;
    auto& src = sc.bound_src;
    auto& val = sc.bound_val;
    size_t j = 0;
    for (size_t i = 0; i < val.size(); ++i) {
        if (gain[i] < cut) { out.settled += val[i]; out.settled_abs += std::fabs(val[i]); continue; }
        src[out.src0 + j] = src[out.src0 + i];
        kept.add(val[j++] = val[i]);
    }
    const size_t n_src = val.size();
    src.resize(out.src0 + j);
    val.resize(j);
    auto& items = sc.bound_items;
    j = 0;
    for (size_t i = 0; i < items.size(); ++i) {
        if (gain[n_src + i] < cut) { out.settled += items[i].hi; out.settled_abs += std::fabs(items[i].hi); continue; }
        kept.add(items[j++] = items[i]);
    }
    items.resize(j);
    return kept;
}

inline void Blob::open_remainders(const Ray& r, Real ta, Real tb, int sg, const BlobSegmentBound& out,
                                  BoundSums& sums, BlobScratch& sc) const {
    const int P = sg > 0 ? 0 : 1;
    auto& items = sc.bound_items;
    auto by_err = [](const BlobBoundItem& x, const BlobBoundItem& y) { return x.err < y.err; };
    auto on_source = [&](int q) { add_source(r, ta, tb, q, sg, sums, sc); };
    auto on_node = [&](const BlobBoundItem& it) {
        items.push_back(it); std::push_heap(items.begin(), items.end(), by_err);
        sums.add(it);
    };
    std::make_heap(items.begin(), items.end(), by_err);
    for (int opened = 0; opened < kBudget && !items.empty(); ++opened) {
        if (sums.proves(sg) || sums.hopeless(sg) || items.front().err < kSettle) break;  // (or not worth it)
        std::pop_heap(items.begin(), items.end(), by_err);
        const BlobBoundItem it = items.back();
        items.pop_back();
        sums.h -= it.hi; sums.err -= it.err;
        const BlobNodeSide& nd = side[P][it.node];
        if (nd.count > 0) {
            leaf_sources(nd, on_source);
        } else {
            walk_bound(r, ta, tb, it.node + 1, P, on_source, on_node);
            walk_bound(r, ta, tb, nd.link, P, on_source, on_node);
        }
    }
    // re-sum (the running sums have seen subtractions)
    sums = BoundSums{out.settled, out.settled_abs, 0};
    for (Real v : sc.bound_val) sums.add(v);
    for (const auto& it : items) sums.add(it);
}

inline BlobSegmentBound Blob::bound_segment(const Ray& r, Real ta, Real tb, int sg, const BlobSegmentBound* parent,
                                            BlobScratch& sc) const {
    const int P = sg > 0 ? 0 : 1;
    BlobSegmentBound out;
    BoundSums sums;
    auto& src = sc.bound_src;
    sc.bound_val.clear();
    sc.bound_items.clear();
    out.src0 = src.size();
    auto on_source = [&](int q) { add_source(r, ta, tb, q, sg, sums, sc); };
    auto on_node = [&](const BlobBoundItem& it) { sc.bound_items.push_back(it); sums.add(it); };
    if (parent == nullptr) {
        walk_bound(r, ta, tb, 0, P, on_source, on_node);
    } else {  // the parent's entries, re-bounded on [ta, tb] (a sub-segment: every share only tightens)
        out.settled = parent->settled; out.settled_abs = parent->settled_abs;
        for (size_t i = parent->src0; i < parent->src1; ++i) on_source(int(src[i]));  // a copy: src may grow
        for (size_t i = parent->node0; i < parent->node1; ++i) {
            BlobBoundItem it;
            const int k = sc.bound_node[i];
            if (node_bound(r, ta, tb, k, P, it)) on_node(it);
            else walk_bound(r, ta, tb, k, P, on_source, on_node);
        }
        // (lists this short cost more to settle than settling saves)
        if (sc.bound_val.size() + sc.bound_items.size() > kSettleMin) sums = settle(r, ta, tb, P, out, sc);
        sums.h += out.settled;
        sums.mag += out.settled_abs;
    }
    if (!sums.proves(sg) && !sums.hopeless(sg)) open_remainders(r, ta, tb, sg, out, sums, sc);
    out.src1 = src.size();
    out.node0 = sc.bound_node.size();
    for (const auto& it : sc.bound_items) sc.bound_node.push_back(it.node);
    out.node1 = sc.bound_node.size();
    out.proved = sums.proves(sg);
    return out;
}

inline Blob::LocalResult Blob::march_segment(const Ray& r, Real a, Real b, Real t_end, int sg,
                                             const BlobSegmentBound& parent, BlobScratch& sc, long& iters, int depth) const {
    if (++iters >= kMaxIter) return {-1, a, 0};
    const size_t src_mark = sc.bound_src.size(), node_mark = sc.bound_node.size();
    const BlobSegmentBound here = bound_segment(r, a, b, sg, &parent, sc);
    LocalResult res = here.proved ? LocalResult{0, b, 0} : march_unproved(r, a, b, t_end, sg, here, sc, iters, depth);
    sc.bound_src.resize(src_mark);
    sc.bound_node.resize(node_mark);
    return res;
}

inline Blob::LocalResult Blob::march_unproved(const Ray& r, Real a, Real b, Real t_end, int sg,
                                              const BlobSegmentBound& here, BlobScratch& sc, long& iters, int depth) const {
    if (b - a <= l_loc() || depth >= kMaxSplit) {  // short enough for the window march
        LocalResult res = local_march(r, a, b - a, t_end, sg, sc, iters);
        while (res.state == 0 && res.t < b) {  // (a window shortened where sources crowd)
            if (++iters >= kMaxIter) return {-1, res.t, 0};
            res = local_march(r, res.t, std::max(res.step, l_loc()), t_end, sg, sc, iters);
        }
        return res;
    }
    const Real m = Real(0.5) * (a + b);
    LocalResult res = march_segment(r, a, m, t_end, sg, here, sc, iters, depth + 1);
    if (res.state != 0 || res.t >= b) return res;
    return march_segment(r, res.t, b, t_end, sg, here, sc, iters, depth + 1);
}

inline bool Blob::proves_point(const Ray& r, Real t, int sg, BlobScratch& sc) const {
    const size_t src_mark = sc.bound_src.size(), node_mark = sc.bound_node.size();
    const bool proved = bound_segment(r, t, t, sg, nullptr, sc).proved;
    sc.bound_src.resize(src_mark);
    sc.bound_node.resize(node_mark);
    return proved;
}

inline Real Blob::intersect_exact(const Ray& r, Real t, Real t_end, bool outside_known, BlobScratch& sc) const {
    sc.bound_src.clear();
    sc.bound_node.clear();
    // most misses: F < 1 is proved on the whole span at once
    BlobSegmentBound whole = bound_segment(r, t, t_end, +1, nullptr, sc);
    if (whole.proved) return kInf;
    int sg = +1;
    if (!outside_known && !proves_point(r, t, +1, sc))
        sg = proves_point(r, t, -1, sc) || exact_inside(r.at(t)) ? -1 : +1;
    if (sg < 0) {  // inside: the bounds of -F
        sc.bound_src.clear();
        sc.bound_node.clear();
        whole = bound_segment(r, t, t_end, -1, nullptr, sc);
        if (whole.proved) return kInf;
    }
    long iters = 0;
    LocalResult res = march_unproved(r, t, t_end, t_end, sg, whole, sc, iters, 0);
    if (res.state == 1) return res.t;
    if (res.state < 0) ++sc.unresolved;  // the iteration cap: a miss, but counted
    return kInf;
}

LENTIS_NAMESPACE_END
