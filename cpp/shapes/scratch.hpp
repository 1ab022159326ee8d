// scratch.hpp - per-thread mutable state of the ray queries: lists whose
// capacity is reused from ray to ray, so that no query allocates after
// warm-up. Every shape's intersect() takes the ThreadScratch; only blobs use it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "../real.hpp"
#include "blob_model.hpp"

LENTIS_NAMESPACE_BEGIN

// zones: a shell crossing, and the increments of the quadratic's coefficients at it
struct BlobEvent {
    Real t;
    Real a, b, c;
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
    std::vector<BlobEvent> exits;      // zones: one source's exit crossings
    std::vector<size_t> blocks;        // zones: where each source's sorted crossings start
    std::vector<BlobNear> near;        // exact: the near list of a window
    std::vector<int> bound_src;        // exact: the sources (tree order) of the nested segment bounds, level after level
    std::vector<int> bound_node;       // exact: their nodes bounded whole
    std::vector<Real> bound_val;     // exact: one bound's source shares (parallel to its sources)
    std::vector<Real> bound_gain;    // exact: how much each of its entries can still tighten
    std::vector<BlobBoundItem> bound_items;  // exact: one bound's nodes, a heap by remainder
    long long unresolved = 0;          // exact: rays given up at the iteration cap (returned as misses)
};

struct ThreadScratch {
#if LENTIS_DOUBLE
    BlobScratch blob;
    long long unresolved() const { return blob.unresolved; }
#else
    blob_model::ScratchPtr blob = blob_model::make_scratch();  // the double Blob's (shapes/blob_float.hpp)
    long long unresolved() const { return blob_model::unresolved(*blob); }
#endif
    // The packet tracer's lane occupancy (packet.cpp): by depth, the packets
    // that reached it and their live lanes summed.
    std::vector<int64_t> packets_at, lanes_alive_at;
    void count_packet(int depth, int alive) {
        if (depth >= int(packets_at.size())) {
            packets_at.resize(depth + 1);
            lanes_alive_at.resize(depth + 1);
        }
        ++packets_at[depth];
        lanes_alive_at[depth] += alive;
    }
};

LENTIS_NAMESPACE_END
