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
#include <mutex>
#include <thread>
#include <vector>

#include "integrator.hpp"
#include "packet.hpp"

LENTIS_NAMESPACE_BEGIN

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

// Tiles of 8x8 pixels: small enough that the threads stay balanced when an
// adaptive pass leaves only a few pixels active, large enough to be cheap.
constexpr int kTile = 8;

// The camera ray of a sample (camera_sample's dimensions; the film point
// fixed at the pixel centre when !jitter). Every pass uses this one
// sequence, so their samples are the same.
inline Ray camera_ray(const Camera& cam, bool lens, int x, int y, Sampler& sampler, bool jitter = true) {
    const CameraSample<Real> c = camera_sample(sampler, lens);
    const Real fx = jitter ? c.film_x : Real(0.5), fy = jitter ? c.film_y : Real(0.5);
    return cam.generate(x + fx, y + fy, c.lens_u, c.lens_v);
}

// The worker threads of a tiled pass: tile counter, progress, cancellation
// and the first worker exception. A job derives from it, implements work()
// (one worker thread's loop over next_tile()) and calls stop() in its own
// destructor, before its members go.
class TiledJob {
public:
    TiledJob(int width, int height, int threads);
    virtual ~TiledJob() { stop(); }
    TiledJob(const TiledJob&) = delete;
    TiledJob& operator=(const TiledJob&) = delete;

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
    // by depth, the packets that reached it and their live lanes (ThreadScratch::count_packet),
    // every worker's summed; read after join
    const std::vector<int64_t>& packets_at() const { return packets_at_; }
    const std::vector<int64_t>& lanes_alive_at() const { return lanes_alive_at_; }

protected:
    virtual void work(ThreadScratch& scratch) = 0;
    // The next tile's pixel range [x0, x1) x [y0, y1); false when none is left or cancelled.
    bool next_tile(int& x0, int& y0, int& x1, int& y1);
    void tile_done() { done_.fetch_add(1); }
    bool cancelled() const { return cancel_.load(std::memory_order_relaxed); }
    void stop();  // cancels and joins, without rethrowing
    std::atomic<int64_t> nonfinite_{0};

private:
    void run();
    int width_, height_, n_threads_, tiles_x_, n_tiles_;
    std::atomic<int> next_{0}, done_{0}, running_{0};
    std::atomic<bool> cancel_{false};
    std::atomic<int64_t> unresolved_{0};
    std::mutex counts_mutex_;
    std::vector<int64_t> packets_at_, lanes_alive_at_;
    std::vector<std::thread> threads_;
    std::exception_ptr error_;
    std::atomic<bool> has_error_{false};
};

// A pixel's sum of sample radiances, in double whatever Real is, continued
// from the sum already in the pass's buffer (`a`) and stored back: the
// samples are added one by one in sample order whatever the passes, so a
// pass of 4 and two of 2 (each started from the other's sum) give the same
// bits. (Summing a pass on its own and adding that to the buffer groups the
// samples by pass, and a double sum of float radiances rounds where their
// magnitudes differ by more than 2^29: one pixel of codermind4 in float.)
struct PixelSum {
    double r = 0, g = 0, b = 0;
    PixelSum() = default;
    explicit PixelSum(const double* a) : r(a[0]), g(a[1]), b(a[2]) {}
    void add(Color c) { r += c.x; g += c.y; b += c.z; }
    void store(double* a) const { a[0] = r; a[1] = g; a[2] = b; }
};

class RenderJob : public TiledJob {
public:
    RenderJob(const Scene& scene, double* accum, PassSettings settings);
    ~RenderJob() override { stop(); }
    // whether the pass traces packets of samples (packet.hpp) or one path at a time
    bool packets() const { return packets_; }
    // a pixel's samples are traced this many at a time (a packet's lanes)
    static constexpr int kBatch = kLanes;

private:
    void work(ThreadScratch& scratch) override;
    void samples(int x, int y, uint32_t s0, int n, PixelKeys& keys, ThreadScratch& scratch, Color* out) const;
    const Scene& scene_;
    double* accum_;
    PassSettings st_;
    MediumStack camera_media_;
    bool lens_ = false, packets_ = false;
};

LENTIS_NAMESPACE_END
