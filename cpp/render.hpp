// render.hpp - tiles, threads, progress and cancellation.
//
// A render pass adds samples [sample_begin, sample_end) of every pixel into a
// caller-owned accumulation buffer of H*W*3 doubles (sums, not means). Each
// pixel is rendered whole by one thread, its samples summed in index order,
// and every sample depends only on (seed, pixel, sample index, dimension), so
// the result is bit-identical for any thread count or tile order.
#pragma once

#include <atomic>
#include <cstdint>
#include <exception>
#include <thread>
#include <vector>

#include "integrator.hpp"

namespace lentis {

struct PassSettings {
    uint32_t sample_begin = 0, sample_end = 1;
    uint64_t seed = 0;
    int threads = 1;
    // adaptive sampling: pixels whose mask entry is 0 are skipped (may be null)
    const uint8_t* active = nullptr;
    // when not null, also receives the sum of the even-indexed samples, from
    // which the per-pixel error of the mean is estimated
    double* accum_even = nullptr;
};

class RenderJob {
public:
    RenderJob(const Scene& scene, double* accum, PassSettings settings);
    ~RenderJob();
    RenderJob(const RenderJob&) = delete;
    RenderJob& operator=(const RenderJob&) = delete;

    void start();
    // Waits up to `ms` milliseconds; true when every worker has finished.
    bool wait_for(int ms);
    void cancel() { cancel_.store(true); }
    void join();  // joins the workers and rethrows a worker's exception
    int tiles_done() const { return done_.load(); }
    int tiles_total() const { return n_tiles_; }
    int64_t nonfinite() const { return nonfinite_.load(); }
    // rays that an exact blob gave up on (its iteration cap) and treated as misses
    int64_t unresolved() const { return unresolved_.load(); }

private:
    void worker();
    const Scene& scene_;
    double* accum_;
    PassSettings st_;
    MediumStack camera_media_;
    int tiles_x_ = 0, n_tiles_ = 0;
    std::atomic<int> next_{0}, done_{0}, running_{0};
    std::atomic<bool> cancel_{false};
    std::atomic<int64_t> nonfinite_{0}, unresolved_{0};
    std::vector<std::thread> threads_;
    std::exception_ptr error_;
    std::atomic<bool> has_error_{false};
};

// Tiles of 8x8 pixels: small enough that the threads stay balanced when an
// adaptive pass leaves only a few pixels active, large enough to be cheap.
constexpr int kTile = 8;

}  // namespace lentis
