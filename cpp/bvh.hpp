// bvh.hpp - a bounding-sphere hierarchy over weighted spheres.
//
// Used over blob sources (item sphere = a source's zone of influence, weight
// = its signed strength) and over the scene's bounded primitives. Nodes store
// two bounding spheres: one around the items' spheres (for culling rays) and
// one around the item centres with the sums of positive and negative weights
// (for bounding a 1/r^2 field from far away).
//
// Built once (median split on the widest axis, up to kLeaf items a leaf or
// as many as the caller asks), then read-only: traversals keep their stack
// on the C stack, so queries are thread safe and allocate nothing.
#pragma once

#include <algorithm>
#include <numeric>
#include <vector>

#include "math.hpp"

LENTIS_NAMESPACE_BEGIN

struct TreeNode {
    Vec3 c;          // sphere around the items' spheres
    Real r = 0;
    Vec3 pc;         // sphere around the item centres
    Real pr = 0;
    Real wpos = 0; // sum of positive weights
    Real wneg = 0; // sum of |negative weights|
    int first = 0;   // leaf: items order[first, first + count)
    int count = 0;   // 0 for an inner node
    int right = 0;   // inner node: index of the right child (left is this + 1)
};

class SphereTree {
public:
    static constexpr int kLeaf = 4;
    static constexpr int kMaxDepth = 64;

    std::vector<TreeNode> nodes;
    std::vector<int> order;  // item indices in leaf order

    // `leaf`: the most items a leaf holds
    void build(const std::vector<Vec3>& centers, const std::vector<Real>& radii,
               const std::vector<Real>& weights, int leaf = kLeaf) {
        leaf_ = std::max(1, leaf);
        nodes.clear();
        order.resize(centers.size());
        std::iota(order.begin(), order.end(), 0);
        if (centers.empty()) return;
        nodes.reserve(2 * centers.size() / leaf_ + 2);
        build_node(0, int(centers.size()), centers, radii, weights, 0);
    }

    bool empty() const { return nodes.empty(); }

    // Depth-first walk: descends into every node for which enter(node) is
    // true and calls leaf(item) for the items of the leaves it reaches.
    template <class Enter, class F>
    void visit(Enter&& enter, F&& leaf) const {
        if (nodes.empty()) return;
        int stack[kMaxDepth * 2];
        int sp = 0;
        stack[sp++] = 0;
        while (sp > 0) {
            const int self = stack[--sp];
            const TreeNode& n = nodes[self];
            if (!enter(n)) continue;
            if (n.count > 0) {
                for (int k = n.first; k < n.first + n.count; ++k) leaf(order[k]);
            } else {
                stack[sp++] = n.right;
                stack[sp++] = self + 1;
            }
        }
    }

    // Calls leaf(item) for every item whose sphere the ray segment
    // (tmin, tmax) may meet (node spheres tested; items are the caller's).
    template <class F>
    void traverse(const Ray& ray, Real tmin, Real tmax, F&& leaf) const {
        traverse_shrinking(ray, tmin, &tmax, leaf);
    }

    // As traverse(), but reads *tmax afresh at every node, so a closest-hit
    // query that lowers it as it finds hits skips the subtrees behind them.
    template <class F>
    void traverse_shrinking(const Ray& ray, Real tmin, const Real* tmax, F&& leaf) const {
        visit([&](const TreeNode& n) { return ray_meets_sphere(ray, n.c, n.r, tmin, *tmax); }, leaf);
    }

    // Calls leaf(item) for every item whose sphere contains p.
    template <class F>
    void query_point(Vec3 p, F&& leaf) const {
        visit([&](const TreeNode& n) { return length_sq(p - n.c) <= n.r * n.r; }, leaf);
    }

    static bool ray_meets_sphere(const Ray& r, Vec3 c, Real rad, Real tmin, Real tmax) {
        Vec3 oc = r.o - c;
        Real b = dot(oc, r.d);
        Real disc = rad * rad - length_sq(oc - b * r.d);
        if (disc < 0) return false;
        Real sq = std::sqrt(disc);
        return -b + sq > tmin && -b - sq < tmax;
    }

private:
    int leaf_ = kLeaf;

    int build_node(int lo, int hi, const std::vector<Vec3>& centers, const std::vector<Real>& radii,
                   const std::vector<Real>& weights, int depth) {
        int index = int(nodes.size());
        nodes.emplace_back();
        // bounding boxes of centres and of spheres
        Vec3 blo{kInf, kInf, kInf}, bhi{-kInf, -kInf, -kInf};
        Vec3 plo = blo, phi = bhi;
        Real wpos = 0, wneg = 0;
        for (int k = lo; k < hi; ++k) {
            int i = order[k];
            for (int a = 0; a < 3; ++a) {
                blo[a] = std::min(blo[a], centers[i][a] - radii[i]);
                bhi[a] = std::max(bhi[a], centers[i][a] + radii[i]);
                plo[a] = std::min(plo[a], centers[i][a]);
                phi[a] = std::max(phi[a], centers[i][a]);
            }
            if (weights[i] > 0) wpos += weights[i]; else wneg -= weights[i];
        }
        TreeNode n;
        n.c = 0.5 * (blo + bhi);
        n.pc = 0.5 * (plo + phi);
        for (int k = lo; k < hi; ++k) {
            int i = order[k];
            n.r = std::max(n.r, length(centers[i] - n.c) + radii[i]);
            n.pr = std::max(n.pr, length(centers[i] - n.pc));
        }
        // a hair of slack so that rounding never excludes a point on the boundary
        n.r *= 1 + ulps_of(1e-12); n.pr *= 1 + ulps_of(1e-12);
        n.wpos = wpos; n.wneg = wneg;
        if (hi - lo <= leaf_ || depth >= kMaxDepth - 1) {
            n.first = lo; n.count = hi - lo;
            nodes[index] = n;
            return index;
        }
        Vec3 ext = phi - plo;
        int axis = (ext.x >= ext.y && ext.x >= ext.z) ? 0 : (ext.y >= ext.z ? 1 : 2);
        int mid = (lo + hi) / 2;
        std::nth_element(order.begin() + lo, order.begin() + mid, order.begin() + hi,
                         [&](int a, int b) { return centers[a][axis] < centers[b][axis]; });
        nodes[index] = n;
        build_node(lo, mid, centers, radii, weights, depth + 1);
        int right = build_node(mid, hi, centers, radii, weights, depth + 1);
        nodes[index].right = right;
        return index;
    }
};

LENTIS_NAMESPACE_END
