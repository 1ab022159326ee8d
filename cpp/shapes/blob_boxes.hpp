// blob_boxes.hpp - the zone march's ray culling: a 4-wide tree of axis-aligned
// boxes around the sources' outer zone spheres (used by blob_zones.hpp).
//
// Why boxes, four a node. A ray that misses a same-shape cloud (radius ~
// 1/sqrt(N)) still has to be shown to miss every source near its path, so it
// crosses about N^(1/3) leaves whatever the tree; what a tree decides is how
// many nodes around them it opens. The bounding-sphere tree (bvh.hpp) opened
// too many: a sphere around a box of sources has 1.6x its mean cross-section
// (a cube of side a: pi 3a^2/4 against 3a^2/2), and that looseness is paid at
// every level. Boxes are the tightest volume a slab test reads, and four
// children a node halve the levels (the stack traffic and the dependent
// loads) for the same culling. The tree is the sphere tree's own binary tree
// collapsed (each node takes its grandchildren), so leaves and their source
// order are the sphere tree's: the zone march sees the same sources in the
// same order, and its events, hence its bits, are those of the sphere tree.
//
// The boxes and the slab tests are in float, four children per SSE vector:
// half the bytes of double boxes (with leaves of 4, ~11 bytes a source for
// the tree) and a quarter of the slab instructions of scalar double code.
//
// Rigour (a box must never cull a sphere the ray meets). The exact test: the
// ray o + t d meets the box [lo, hi] in [tmin, tmax] iff the slab intervals
// [(lo_a - o_a) / d_a, (hi_a - o_a) / d_a] (ordered) and [tmin, tmax]
// overlap. The boxes are grown by delta on every side (in double) and then
// rounded outwards to float, so the float box contains the grown box. The
// computed slab end is fl(fl(lo_a - fl(o_a)) * inv_a), inv_a = fl(fl(1 /
// d_a)) (reciprocal in double, then rounded): with u = 2^-24 and to first
// order, it is (lo_a - o_a) / d_a + (o_a - fl(o_a)) / d_a + 3u (lo_a -
// fl(o_a)) / d_a, within 4u (|lo_a| + |o_a|) / |d_a| of the exact end (one
// more u for the reciprocal). Growing the box by delta lengthens the exact
// interval by delta / |d_a| at each end, so delta >= 4u (|lo_a| + |o_a|)
// keeps every exact crossing inside the computed interval. The march
// re-origins rays on the blob's bounding sphere (blob.hpp), so |o_a| <= scale
// = max_abs(bound centre) + bound radius; each box is grown by delta = 1e-6
// (|box|_inf + scale) (4u = 2.4e-7: a factor 4 to spare, which also covers
// the double rounding of c -+ r). [tmin, tmax] is rounded outwards.
// A reciprocal larger than 1e30 (a zero or tiny direction component) is
// clamped to 1e30 with its sign, so that no 0 * inf makes a NaN and the
// products stay finite or +-inf: where the ray lies inside the grown slab by
// >= delta / 2 the interval still reaches |t| >= 1e30 delta / 2, beyond any t
// the other axes allow (|t| <= 4 scale, some |d_a| >= 1/sqrt(3)), and a
// component under 1e-30 moves the ray by less than 4e-30 scale << delta over
// that range. Blobs whose scale or boxes exceed 1e30 (float's range, with a
// margin) build no boxes and use the sphere tree (empty()).
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include "../bvh.hpp"

LENTIS_NAMESPACE_BEGIN

class BlobBoxTree {
public:
    typedef float V4 __attribute__((vector_size(16)));
    struct alignas(64) Node {
        V4 lo[3], hi[3];          // the children's boxes, axis-major (one slab test per axis for all four)
        int child[4];             // inner: node index; leaf: first source in tree order
        int count[4];             // -1 empty slot, 0 inner node, > 0 a leaf of that many sources
    };

    std::vector<Node> nodes;

    bool empty() const { return nodes.empty(); }

    // Over `tree` (its leaves in tree order), each source i of radius r(i); `scale` as in the header.
    // The boxes are made as the nodes are (depth first, a node's box the
    // union of its slots'), with no array of them: the nodes alone are the
    // memory (~11 bytes a source with leaves of 4).
    template <class Radius>
    void build(const SphereTree& tree, const std::vector<Vec3>& centers, Radius&& radius, Real scale) {
        nodes = std::vector<Node>();
        if (tree.empty()) return;
        bool ok = true;
        Box box;
        if (tree.nodes[0].count > 0) {  // a single leaf
            nodes.emplace_back();
            init(nodes[0]);
            box = leaf_box(tree, centers, radius, 0);
            set(nodes[0], 0, tree.nodes[0], box, scale, ok);
        } else {
            nodes.reserve(size_t(count(tree, 0)));
            collapse(tree, centers, radius, scale, 0, box, ok);
        }
        if (!ok) nodes = std::vector<Node>();  // (float's range: the sphere tree answers)
    }

    // Calls leaf(q) for the tree-order index q of every source whose box the
    // ray segment (tmin, tmax) may meet, in the sphere tree's depth-first order.
    template <class F>
    void traverse(const Ray& ray, Real tmin, Real tmax, F&& leaf) const {
        if (nodes.empty()) return;
        const Real o[3] = {ray.o.x, ray.o.y, ray.o.z}, d[3] = {ray.d.x, ray.d.y, ray.d.z};
        V4 ov[3], iv[3];
        for (int a = 0; a < 3; ++a) {
            Real inv = d[a] != 0 ? 1 / d[a] : std::copysign(Real(1e30), d[a]);
            inv = std::max(Real(-1e30), std::min(Real(1e30), inv));
            const float of = float(o[a]), inf = float(inv);
            ov[a] = V4{of, of, of, of};
            iv[a] = V4{inf, inf, inf, inf};
        }
        const float t0 = down(tmin), t1 = up(tmax);
        const V4 tmin4 = {t0, t0, t0, t0}, tmax4 = {t1, t1, t1, t1};
        // the stack holds slots (a node, or a leaf's range of sources) and
        // every node's slots are pushed last-first, so leaves are reached in
        // the binary tree's depth-first order
        struct Slot { int child, count; };
        Slot stack[4 * SphereTree::kMaxDepth];
        int sp = 0;
        stack[sp++] = {0, 0};
        while (sp > 0) {
            const Slot s = stack[--sp];
            if (s.count > 0) {
                for (int q = s.child; q < s.child + s.count; ++q) leaf(q);
                continue;
            }
            const Node& n = nodes[s.child];
            V4 tn = tmin4, tf = tmax4;
            for (int a = 0; a < 3; ++a) {
                const V4 u = (n.lo[a] - ov[a]) * iv[a], v = (n.hi[a] - ov[a]) * iv[a];
                const V4 lo = u < v ? u : v, hi = u < v ? v : u;
                tn = tn < lo ? lo : tn;
                tf = hi < tf ? hi : tf;
            }
            const auto meets = tn <= tf;
            for (int c = 3; c >= 0; --c)
                if (n.count[c] >= 0 && meets[c]) stack[sp++] = {n.child[c], n.count[c]};
        }
    }

private:
    // x rounded to float downwards / upwards (so the float interval contains x)
    static float down(Real x) {
        float f = float(x);
        return Real(f) > x ? std::nextafter(f, -HUGE_VALF) : f;
    }
    static float up(Real x) {
        float f = float(x);
        return Real(f) < x ? std::nextafter(f, HUGE_VALF) : f;
    }

    struct Box { Real lo[3] = {kInf, kInf, kInf}, hi[3] = {-kInf, -kInf, -kInf}; };

    static void init(Node& n) {
        for (int c = 0; c < 4; ++c) {
            n.count[c] = -1;
            n.child[c] = 0;
            for (int a = 0; a < 3; ++a) { n.lo[a][c] = 0; n.hi[a][c] = 0; }  // (empty slots are skipped by count)
        }
    }
    template <class Radius>
    static Box leaf_box(const SphereTree& tree, const std::vector<Vec3>& centers, Radius& radius, int k) {
        Box b;
        const TreeNode& nd = tree.nodes[k];
        for (int q = nd.first; q < nd.first + nd.count; ++q) {
            const int i = tree.order[q];
            const Real r = radius(i);
            for (int a = 0; a < 3; ++a) {
                b.lo[a] = std::min(b.lo[a], centers[i][a] - r);
                b.hi[a] = std::max(b.hi[a], centers[i][a] + r);
            }
        }
        return b;
    }
    // slot c of n: binary node nd with box b, grown by delta (header) and rounded outwards
    static void set(Node& n, int c, const TreeNode& nd, const Box& b, Real scale, bool& ok) {
        Real mag = 0;
        for (int a = 0; a < 3; ++a) mag = std::max({mag, std::fabs(b.lo[a]), std::fabs(b.hi[a])});
        const Real delta = Real(1e-6) * (mag + scale);
        if (!(mag + scale + delta < Real(1e30))) ok = false;
        for (int a = 0; a < 3; ++a) { n.lo[a][c] = down(b.lo[a] - delta); n.hi[a][c] = up(b.hi[a] + delta); }
        n.count[c] = nd.count > 0 ? nd.count : 0;
        n.child[c] = nd.count > 0 ? nd.first : -1;  // (inner: linked by collapse)
    }
    // binary inner node k's slots: its grandchildren (a child that is a leaf stays one slot)
    static int kids_of(const SphereTree& tree, int k, int kids[4]) {
        int nk = 0;
        for (int ch : {k + 1, tree.nodes[k].right}) {
            const TreeNode& c = tree.nodes[ch];
            if (c.count > 0) { kids[nk++] = ch; continue; }
            kids[nk++] = ch + 1;
            kids[nk++] = c.right;
        }
        return nk;
    }
    // the 4-wide nodes collapse(k) makes
    static long count(const SphereTree& tree, int k) {
        int kids[4];
        const int nk = kids_of(tree, k, kids);
        long n = 1;
        for (int i = 0; i < nk; ++i)
            if (tree.nodes[kids[i]].count == 0) n += count(tree, kids[i]);
        return n;
    }
    // The 4-wide node of binary inner node k, appended depth first, with its
    // subtree; returns its index, and its box (unioned, not grown) in `box`.
    template <class Radius>
    int collapse(const SphereTree& tree, const std::vector<Vec3>& centers, Radius& radius, Real scale, int k,
                 Box& box, bool& ok) {
        int kids[4];
        const int nk = kids_of(tree, k, kids);
        const int self = int(nodes.size());
        nodes.emplace_back();
        init(nodes[self]);
        box = Box{};
        for (int i = 0; i < nk; ++i) {
            const TreeNode& nd = tree.nodes[kids[i]];
            Box b;
            int idx = -1;
            if (nd.count > 0) b = leaf_box(tree, centers, radius, kids[i]);
            else idx = collapse(tree, centers, radius, scale, kids[i], b, ok);
            set(nodes[self], i, nd, b, scale, ok);
            if (idx >= 0) nodes[self].child[i] = idx;
            for (int a = 0; a < 3; ++a) {
                box.lo[a] = std::min(box.lo[a], b.lo[a]);
                box.hi[a] = std::max(box.hi[a], b.hi[a]);
            }
        }
        return self;
    }
};

LENTIS_NAMESPACE_END
