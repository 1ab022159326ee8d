// blob_scratch.hpp - a blob march's per-thread lists (shapes/blob.hpp),
// whose capacity is reused from ray to ray, so that no march allocates after
// warm-up. They live in the blob part of a module (shapes/blob_model.cpp);
// the kernel's ThreadScratch holds them through blob_model::Scratch.
#pragma once

#include <cstddef>
#include <vector>

#include "../real.hpp"

LENTIS_NAMESPACE_BEGIN

// zones: a shell crossing, and the increments of the quadratic's coefficients at it
struct BlobEvent {
    Real t;
    Real a, b, c;
};

// zones: a source whose outer zone sphere the ray meets, seen along the ray
// (y(t) = inv_k (t^2 + 2 bb t + cc), perp2 = cc - bb^2 its closest approach)
struct ZoneSource {
    Real bb, perp2, cc;
    int i;
};

// exact: an entry of a segment bound (a tree node bounded as a whole)
struct BlobBoundItem {
    Real err;  // the bound minus the node's monopole value: what opening may gain
    Real hi;   // the node's share of the bound
    int node;
};

// exact: a segment bound kept as a list (see Blob::bound_segment): its
// entries are ranges of BlobScratch::bound_src / bound_node, and `settled`
// the shares of entries too small to be worth re-bounding on sub-segments
struct BlobSegmentBound {
    size_t src0 = 0, src1 = 0, node0 = 0, node1 = 0;
    Real settled = 0, settled_abs = 0;
    bool proved = false;
};

// exact: a source summed exactly in a window, as seen along the ray
struct BlobNear {
    Real w;   // normalised weight
    Real tc;  // ray parameter of the closest approach
    Real b2;  // squared distance of the closest approach
    int index;  // in tree order
};

struct BlobScratch {
    std::vector<BlobEvent> events;     // zones: shell crossings
    std::vector<Real> knot_sq;         // zones: one source's half chords, sphere by sphere
    std::vector<ZoneSource> met;       // zones: the sources the ray meets
    std::vector<size_t> blocks;        // zones: where each source's sorted crossings start
    std::vector<BlobNear> near;        // exact: the near list of a window
    std::vector<int> bound_src;        // exact: the sources (tree order) of the nested segment bounds, level after level
    std::vector<int> bound_node;       // exact: their nodes bounded whole
    std::vector<Real> bound_val;     // exact: one bound's source shares (parallel to its sources)
    std::vector<Real> bound_gain;    // exact: how much each of its entries can still tighten
    std::vector<BlobBoundItem> bound_items;  // exact: one bound's nodes, a heap by remainder
    long long unresolved = 0;          // exact: rays given up at the iteration cap (returned as misses)
};

LENTIS_NAMESPACE_END
