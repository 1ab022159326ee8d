// scratch.hpp - per-thread mutable state of the ray queries and the tracers:
// lists whose capacity is reused from ray to ray, so that no query allocates
// after warm-up. Every shape's intersect() takes the ThreadScratch; only
// blobs use it (their lists: shapes/blob_scratch.hpp).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "../real.hpp"
#include "blob_model.hpp"

LENTIS_NAMESPACE_BEGIN

struct ThreadScratch {
    blob_model::ScratchPtr blob = blob_model::make_scratch();  // the blob march's lists (shapes/blob_shape.hpp)
    long long unresolved() const { return blob_model::unresolved(*blob); }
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
