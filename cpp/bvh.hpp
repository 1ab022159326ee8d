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
#include <exception>
#include <numeric>
#include <thread>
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
        const size_t n = centers.size();
        order.resize(n);
        if (n == 0) return;
        // The split works on the items themselves, moved into tree order as
        // it goes (contiguous reads at every level; through the index array
        // a million sources took 2.5 s, mostly cache misses).
        std::vector<BuildItem> items(n);
        for (size_t i = 0; i < n; ++i) items[i] = {centers[i], radii[i], weights[i], int(i)};
        nodes.reserve(2 * n / leaf_ + 2);
        build_root(items);
        for (size_t k = 0; k < n; ++k) order[k] = items[k].index;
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
    // trees this large build their two halves on two threads
    static constexpr size_t kParallelMin = 1 << 16;

    struct BuildItem {
        Vec3 c;
        Real r, w;
        int index;
    };

    // The root, then its two subtrees, the right one on a second thread when
    // the tree is large: it is built into a vector of its own and appended,
    // its links shifted, so the nodes are those of the one-thread build
    // (same splits, same order: the same tree, bit for bit).
    void build_root(std::vector<BuildItem>& items) {
        const int n = int(items.size());
        if (size_t(n) < kParallelMin) { build_node(items, 0, n, 0, nodes); return; }
        int mid = 0;
        if (!make_node(items, 0, n, 0, nodes, mid)) return;
        std::vector<TreeNode> right_nodes;
        right_nodes.reserve(2 * (n - mid) / leaf_ + 2);
        bool threaded = false;
        std::exception_ptr failed;  // (an exception may not leave a thread: it would abort the process)
        std::thread worker;
        try {
            worker = std::thread([&] {
                try {
                    build_node(items, mid, n, 1, right_nodes);
                } catch (...) {
                    failed = std::current_exception();
                }
            });
            threaded = true;
        } catch (...) {  // no thread to be had: build it here
        }
        try {
            build_node(items, 0, mid, 1, nodes);
        } catch (...) {
            if (threaded) worker.join();
            throw;
        }
        if (threaded) worker.join();
        else build_node(items, mid, n, 1, right_nodes);
        if (failed) std::rethrow_exception(failed);  // (out of memory: a Python MemoryError, not an abort)
        const int offset = int(nodes.size());
        nodes[0].right = offset;
        for (TreeNode& nd : right_nodes) {
            if (nd.count == 0) nd.right += offset;
            nodes.push_back(nd);
        }
    }

    // The node over items [lo, hi) appended to `out`; true (with the split
    // `mid`, the items partitioned around it) if it is an inner node.
    bool make_node(std::vector<BuildItem>& items, int lo, int hi, int depth, std::vector<TreeNode>& out,
                   int& mid) const {
        // bounding boxes of centres and of spheres
        Vec3 blo{kInf, kInf, kInf}, bhi{-kInf, -kInf, -kInf};
        Vec3 plo = blo, phi = bhi;
        Real wpos = 0, wneg = 0;
        for (int k = lo; k < hi; ++k) {
            const BuildItem& it = items[k];
            blo.x = std::min(blo.x, it.c.x - it.r); bhi.x = std::max(bhi.x, it.c.x + it.r);
            blo.y = std::min(blo.y, it.c.y - it.r); bhi.y = std::max(bhi.y, it.c.y + it.r);
            blo.z = std::min(blo.z, it.c.z - it.r); bhi.z = std::max(bhi.z, it.c.z + it.r);
            plo.x = std::min(plo.x, it.c.x); phi.x = std::max(phi.x, it.c.x);
            plo.y = std::min(plo.y, it.c.y); phi.y = std::max(phi.y, it.c.y);
            plo.z = std::min(plo.z, it.c.z); phi.z = std::max(phi.z, it.c.z);
            if (it.w > 0) wpos += it.w; else wneg -= it.w;
        }
        TreeNode n;
        n.c = 0.5 * (blo + bhi);
        n.pc = 0.5 * (plo + phi);
        Real pr2 = 0;  // (squared: sqrt is monotonic, so one root gives the largest distance)
        for (int k = lo; k < hi; ++k) {
            const BuildItem& it = items[k];
            n.r = std::max(n.r, length(it.c - n.c) + it.r);
            pr2 = std::max(pr2, length_sq(it.c - n.pc));
        }
        // a hair of slack so that rounding never excludes a point on the boundary
        n.r *= 1 + ulps_of(1e-12);
        n.pr = std::sqrt(pr2) * (1 + ulps_of(1e-12));
        n.wpos = wpos; n.wneg = wneg;
        if (hi - lo <= leaf_ || depth >= kMaxDepth - 1) {
            n.first = lo; n.count = hi - lo;
            out.push_back(n);
            return false;
        }
        out.push_back(n);
        const Vec3 ext = phi - plo;
        const int axis = (ext.x >= ext.y && ext.x >= ext.z) ? 0 : (ext.y >= ext.z ? 1 : 2);
        mid = (lo + hi) / 2;
        const Real Vec3::*a = axis == 0 ? &Vec3::x : (axis == 1 ? &Vec3::y : &Vec3::z);
        std::nth_element(items.begin() + lo, items.begin() + mid, items.begin() + hi,
                         [a](const BuildItem& p, const BuildItem& q) { return p.c.*a < q.c.*a; });
        return true;
    }

    // The subtree over items [lo, hi), depth first into `out` (left child next, right linked).
    int build_node(std::vector<BuildItem>& items, int lo, int hi, int depth, std::vector<TreeNode>& out) const {
        const int index = int(out.size());
        int mid = 0;
        if (!make_node(items, lo, hi, depth, out, mid)) return index;
        build_node(items, lo, mid, depth + 1, out);
        const int right = build_node(items, mid, hi, depth + 1, out);
        out[index].right = right;
        return index;
    }
};

LENTIS_NAMESPACE_END
