// blob_far.hpp - far-field evaluation of a blob's TRUE field and its gradient
// through the source tree (Barnes-Hut with a rigorous error bound), for the
// shading normal of both methods and the exact method's classification of a
// ray's start point (declarations in blob.hpp).
//
// Field phi(q) = 1 / |q|^2 per unit weight, q = p - c; F(p) = sum_i w_i phi(p - c_i).
//
// Derivative bound. Along a line, 1 / |q + s e|^2 = 1 / (r^2 + 2 s r cos + s^2)
// = r^-2 sum_n U_n(-cos) (s / r)^n (r = |q|, cos = q^.e; the generating
// function of the Chebyshev polynomials of the second kind), so the k-th
// derivative along one unit direction is k! U_k(-cos) / r^(k+2), and
// |U_k| <= k + 1 on [-1, 1]. D^k phi(q) is a symmetric k-linear form, and on a
// real inner-product space the norm of a symmetric form is its largest value
// on a single unit direction (Banach 1938), so for any unit e_1..e_k
//     |D^k phi(q)[e_1, ..., e_k]| <= k! (k + 1) / |q|^(k+2).            (1)
//
// Monopole about the weight centroid, per sign. For the sources of one sign
// of a tree node (the magnitudes w_i > 0 of side[s]: sum W, centroid m,
// S2 = sum w_i |u_i|^2 with u_i = c_i - m, rho >= |u_i|), and p at D = |p - m|
// > rho, Taylor in u about Q = p - m gives for any function psi of q
//     sum w_i psi(Q - u_i) = W psi(Q) - D psi(Q)[sum w_i u_i]
//                            + sum w_i D^2 psi(xi_i)[u_i, u_i] / 2,
// xi_i on the segment Q..Q - u_i, so |xi_i| >= D - rho. The first-order term
// vanishes at the exact centroid; about the rounded one it is bounded by
// dip / 2 = |sum w_i u_i| (BlobNodeSide::dip holds twice that bound). With (1):
//   * the field (psi = phi): |F_node - W / D^2| <= g(rho / D) S2 / D^4 + dip / D^3,
//     g(x) = (3 - 2x) / (1 - x)^2 (the sharper series bound of blob.hpp's
//     header, which needs only |U_n| <= n + 1 summed from n = 2);
//   * the gradient, per unit direction v (psi = D phi[v], whose second
//     derivative is a 3-form of D^3 phi: 3! 4 / |xi|^5 by (1)). With the
//     remainder in integral form, int_0^1 (1 - s) D^2 psi(Q - s u)[u, u] ds,
//     and |Q - s u| >= D - s rho, each source's remainder is at most
//     24 |u|^2 J(rho / D) / D^5 with
//       J(x) = int_0^1 (1 - s) (1 - x s)^-5 ds = (1 + 2y + 3y^2) / (12 y^3),  y = 1 - x
//     (J(0) = 1/2; 1.83 at x = 1/2, where the cruder (1/2) (1 - x)^-5 is 16),
//     so for the vector, with e = D - rho:
//       |grad F_node - (-2 W Q / D^4)| <= 2 S2 (1 + 2y + 3y^2) / (e^3 D^2) + 3 dip / D^4
//     (D^2 phi bounds the dipole term: 2! 3 / D^4 times dip / 2). The same
//     integral form for the field gives back g above: 6 int (1 - s)
//     (1 - x s)^-4 ds = (1 + 2y) / y^2 = g(x).
// The two signs of a node are bounded separately and their bounds added,
// so the bound holds for signed clouds whatever cancels between the signs.
//
// Adaptive opening. The root's children are visited first; a node is
// bounded whole when both signs satisfy rho < kFarOpen D, else opened (its
// children visited; a leaf's sources, or those of a node over at most
// kFarSum, summed exactly). The nodes bounded
// whole wait in a heap by their bound, and the largest is opened until the
// caller's request is met (the gradient within `rel` of its own magnitude,
// or the field decided against the surface), or until the visits would cost
// more than the O(N) sum, which then answers (exact to rounding). So the
// result always satisfies the request: the tree only decides the cost.
//
// Rounding. The monopoles and the leaf sums round like any sum of the same
// terms: a recursive sum of m terms is within (m - 1) u sum |term| of the
// sum of the computed terms, and each term (a few operations) within ~5u of
// its own value, so an allowance (m + 16) u sum |term| (u = 2^-53, inflated)
// is added to each bound, m counting the node visits plus the sources summed
// exactly (each adds at most one term), as the O(N) sums' (N + 16) u sum |term|.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "blob.hpp"

LENTIS_NAMESPACE_BEGIN

// One node's (or the exact leaf sums') share of F and grad F, with bounds
inline void Blob::FarTerm::add(const FarTerm& o) {
    f += o.f; g += o.g; f_err += o.f_err; g_err += o.g_err; f_mag += o.f_mag; g_mag += o.g_mag;
}

inline bool Blob::far_node(Vec3 p, int k, FarTerm& t) const {
    t = FarTerm{};
    for (int s = 0; s < 2; ++s) {
        const BlobNodeSide& M = side[s][k];
        if (!(M.W > 0)) continue;
        const Vec3 q = p - M.m;
        const Real D2 = length_sq(q);
        if (!(M.rho * M.rho < kFarOpen * kFarOpen * D2)) return false;
        const Real D = std::sqrt(D2), e = D - M.rho, sgn = s == 0 ? Real(1.0) : Real(-1.0);
        const Real inv2 = 1 / D2;
        const Real fv = M.W * inv2, gv = 2 * fv * inv2;  // |monopole field|, |monopole gradient| / D
        t.f += sgn * fv;
        t.g += (-sgn * gv) * q;
        t.f_mag += fv;
        t.g_mag += gv * D;
        t.f_err += (3 * D - 2 * M.rho) * M.S2 / (D2 * D * e * e) + M.dip * inv2 / D;
        const Real y = e / D;
        t.g_err += 2 * M.S2 * (1 + y * (2 + 3 * y)) * inv2 / (e * e * e) + 3 * M.dip * inv2 * inv2;
    }
    return true;
}

inline void Blob::far_leaf(Vec3 p, const TreeNode& leaf, FarTerm& t) const {
    far_sum(p, leaf.first, leaf.first + leaf.count, t);
}

inline void Blob::far_sum(Vec3 p, int lo, int hi, FarTerm& t) const {
    for (int q = lo; q < hi; ++q) {
        const Real qx = p.x - ex[q], qy = p.y - ey[q], qz = p.z - ez[q];
        const Real inv = 1 / (qx * qx + qy * qy + qz * qz);
        const Real fv = ew[q] * inv, c = -2 * fv * inv;
        t.f += fv;
        t.g += Vec3{c * qx, c * qy, c * qz};
        t.f_mag += std::fabs(fv);
        t.g_mag += std::fabs(c) * std::sqrt(qx * qx + qy * qy + qz * qz);
    }
}

inline bool Blob::small_subtree(int k, int& lo, int& hi) const {
    // the leftmost and the rightmost leaf under k, a few levels down at most
    // (leaves of >= 4 sources: kFarSum = 16 is within 2 levels)
    int a = k, b = k;
    for (int depth = 0; tree.nodes[a].count == 0; ++depth) {
        if (depth == 3) return false;
        a = a + 1;
    }
    for (int depth = 0; tree.nodes[b].count == 0; ++depth) {
        if (depth == 3) return false;
        b = tree.nodes[b].right;
    }
    lo = tree.nodes[a].first;
    hi = tree.nodes[b].first + tree.nodes[b].count;
    return hi - lo <= kFarSum || k == a;
}

inline Blob::FarTerm Blob::far_exact(Vec3 p, int needs) const {
    FarTerm t;
    t.exact = true;
    if (needs & kFarF) t.f = exact_field(p);
    if (needs & kFarG) t.g = exact_gradient(p);
    if (!(needs & kFarBounds)) return t;  // (the callers that only use the value: exact to rounding)
    // the rounding allowance (N + 16) u sum |term|, from one more pass for the magnitudes
    Real fm = 0, gm = 0;
    for (size_t q = 0; q < ex.size(); ++q) {
        const Real qx = p.x - ex[q], qy = p.y - ey[q], qz = p.z - ez[q];
        const Real d2 = qx * qx + qy * qy + qz * qz;
        const Real v = eaw[q] / d2;
        fm += v;
        gm += 2 * v / std::sqrt(d2);
    }
    const Real a = (Real(ex.size()) + 16) * ulps_of(Real(2.3e-16));
    t.f_err = a * fm;
    t.g_err = a * gm;
    t.f_mag = fm;
    t.g_mag = gm;
    return t;
}

template <class Done>
inline Blob::FarTerm Blob::far_field(Vec3 p, Done&& done) const {
    const size_t n = ex.size();
    if (n <= size_t(kFarMin) || tree.empty()) return far_exact(p, done.needs);
    // Every node bounded whole keeps its term (in `terms`, thread-local so
    // that its capacity is reused and no call allocates after warm-up); the
    // heap orders their indices by key. A node opened is marked (node -1),
    // and the result is the sum of the terms still live plus the leaves' exact
    // sums: summed from its parts, never through subtractions, and no term
    // computed twice (its recomputation was two thirds of the node visits).
    struct Item { Real key; int index; };
    struct Kept { FarTerm t; int node; };
    thread_local std::vector<Kept> terms;
    terms.clear();
    Item heap[kFarHeap];  // (trivial: not initialised)
    int hn = 0;
    auto by_key = [](const Item& a, const Item& b) { return a.key < b.key; };
    FarTerm leaves;       // exact sums of opened leaves
    FarTerm run;          // running total of the heap's terms (for the stopping test only)
    long visits = 0;   // node visits, a summed source counting 1/4 (the cost, against the budget)
    long summed = 0;   // sources summed exactly (terms of the result, for the rounding allowance)
    const long budget = long(n / kFarCost);
    bool overflow = false;
    auto sum_small = [&](int k) {  // a leaf, or a node over <= kFarSum sources: summed exactly
        int lo, hi;
        if (!small_subtree(k, lo, hi)) return false;
        far_sum(p, lo, hi, leaves);
        visits += (hi - lo) / 4;
        summed += hi - lo;
        return true;
    };
    auto visit = [&](int root) {  // bound `root` whole, or open it down to nodes that can be
        int stack[SphereTree::kMaxDepth + 4];
        int sp = 0;
        stack[sp++] = root;
        while (sp > 0) {
            const int k = stack[--sp];
            if (++visits > budget) return;  // the O(N) sum is cheaper from here
            const TreeNode& nd = tree.nodes[k];
            FarTerm t;
            if (far_node(p, k, t)) {
                if (hn == kFarHeap) { overflow = true; return; }
                heap[hn++] = {done.key(t), int(terms.size())};
                std::push_heap(heap, heap + hn, by_key);
                terms.push_back({t, k});
                run.add(t);
                continue;
            }
            if (sum_small(k)) continue;
            stack[sp++] = nd.right;
            stack[sp++] = k + 1;
        }
    };
    const Real allow = ulps_of(Real(2.3e-16));  // the rounding allowance per term (header)
    visit(0);
    while (!overflow && visits <= budget) {  // (visits > budget: visit() stopped short)
        FarTerm now = run;
        now.add(leaves);
        now.f_err += (Real(visits + summed) + 16) * allow * now.f_mag;
        now.g_err += (Real(visits + summed) + 16) * allow * now.g_mag;
        if (hn == 0 || done(now)) break;
        std::pop_heap(heap, heap + hn, by_key);
        Kept& top = terms[size_t(heap[--hn].index)];
        const FarTerm& t = top.t;
        run.f -= t.f; run.g = run.g - t.g; run.f_err -= t.f_err; run.g_err -= t.g_err;
        run.f_mag -= t.f_mag; run.g_mag -= t.g_mag;
        const int k = top.node;
        top.node = -1;  // opened: no longer part of the result
        const TreeNode& nd = tree.nodes[k];
        if (sum_small(k)) continue;
        visit(k + 1);
        if (!overflow && visits <= budget) visit(nd.right);
    }
    if (overflow || visits > budget) return far_exact(p, done.needs);
    FarTerm out = leaves;
    for (const Kept& kt : terms)
        if (kt.node >= 0) out.add(kt.t);
    out.f_err += (Real(visits + summed) + 16) * allow * out.f_mag;
    out.g_err += (Real(visits + summed) + 16) * allow * out.g_mag;
    out.visits = int(visits);
    return out;
}

// What a far_field call asks for: `needs` says what the O(N) fallback must
// compute; key() orders the heap; operator() says when to stop.
// the gradient within rel of its magnitude: |g~ - g| <= g_err <= rel (|g~| - g_err)
struct BlobFarGradient {
    Real rel;
    int needs = Blob::kFarG;
    Real key(const Blob::FarTerm& t) const { return t.g_err; }
    bool operator()(const Blob::FarTerm& t) const { return t.g_err <= rel * (length(t.g) - t.g_err); }
};
// the field decided against the surface: |F~ - 1| > f_err
struct BlobFarDecide {
    int needs = Blob::kFarF;
    Real key(const Blob::FarTerm& t) const { return t.f_err; }
    bool operator()(const Blob::FarTerm& t) const { return std::fabs(t.f - 1) > t.f_err; }
};
// the field within rel of its magnitude (tests and the benchmark)
struct BlobFarValue {
    Real rel;
    int needs = Blob::kFarF | Blob::kFarG | Blob::kFarBounds;
    Real key(const Blob::FarTerm& t) const { return t.f_err; }
    bool operator()(const Blob::FarTerm& t) const { return t.f_err <= rel * t.f_mag; }
};

inline Vec3 Blob::shading_normal(Vec3 p) const {
    return normalize(-far_field(p, BlobFarGradient{kNormalRel}).g);
}

inline blob_model::Far Blob::far_query(Vec3 p, double rel, bool gradient) const {
    const int all = kFarF | kFarG | kFarBounds;
    const FarTerm t = gradient ? far_field(p, BlobFarGradient{Real(rel), all}) : far_field(p, BlobFarValue{Real(rel), all});
    return {t.f, {t.g.x, t.g.y, t.g.z}, t.f_err, t.g_err, t.visits, t.exact};
}

inline bool Blob::exact_inside(Vec3 p) const {
    const FarTerm t = far_field(p, BlobFarDecide{});
    if (t.exact || std::fabs(t.f - 1) > t.f_err) return t.f > 1;
    return exact_field(p) > 1;
}

LENTIS_NAMESPACE_END
