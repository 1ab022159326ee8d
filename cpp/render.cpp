#include "render.hpp"

#include "layout.hpp"

#include <chrono>

#ifdef LENTIS_VECTOR_EXT
static_assert(lentis::RenderJob::kBatch == lentis::kLanes, "a pixel's batch of samples is one packet");
#endif

LENTIS_NAMESPACE_BEGIN

TiledJob::TiledJob(int width, int height, int threads)
    : width_(width), height_(height), n_threads_(std::max(1, threads)) {
    tiles_x_ = (width + kTile - 1) / kTile;
    n_tiles_ = tiles_x_ * ((height + kTile - 1) / kTile);
}

void TiledJob::start() {
    int n = std::min(n_threads_, std::max(1, n_tiles_));
    running_.store(n);
    threads_.reserve(n);
    for (int i = 0; i < n; ++i) threads_.emplace_back([this] { run(); });
}

bool TiledJob::wait_for(int ms) {
    auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(ms);
    while (running_.load() > 0) {
        if (std::chrono::steady_clock::now() >= until) return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return true;
}

void TiledJob::stop() {
    cancel_.store(true);
    for (auto& t : threads_) if (t.joinable()) t.join();
}

void TiledJob::join() {
    for (auto& t : threads_) if (t.joinable()) t.join();
    threads_.clear();
    if (error_) std::rethrow_exception(error_);
}

bool TiledJob::next_tile(int& x0, int& y0, int& x1, int& y1) {
    int tile = next_.fetch_add(1);
    if (tile >= n_tiles_ || cancelled()) return false;
    x0 = (tile % tiles_x_) * kTile; y0 = (tile / tiles_x_) * kTile;
    x1 = std::min(x0 + kTile, width_); y1 = std::min(y0 + kTile, height_);
    return true;
}

void TiledJob::run() {
    try {
        ThreadScratch scratch;
        work(scratch);
        unresolved_.fetch_add(scratch.unresolved());
        std::lock_guard<std::mutex> lock(counts_mutex_);
        const size_t n = scratch.packets_at.size();
        if (n > packets_at_.size()) {
            packets_at_.resize(n);
            lanes_alive_at_.resize(n);
        }
        for (size_t d = 0; d < n; ++d) {
            packets_at_[d] += scratch.packets_at[d];
            lanes_alive_at_[d] += scratch.lanes_alive_at[d];
        }
    } catch (...) {
        bool expected = false;
        if (has_error_.compare_exchange_strong(expected, true)) error_ = std::current_exception();
        cancel_.store(true);
    }
    running_.fetch_sub(1);
}

RenderJob::RenderJob(const Scene& scene, double* accum, PassSettings settings)
    : TiledJob(scene.camera.width, scene.camera.height, settings.threads), scene_(scene), accum_(accum),
      st_(settings) {
    camera_media_ = media_at(scene_, scene_.camera.position);
    lens_ = scene_.camera.uses_lens();
    packets_ = scene_.options.packets && packets_built();
}

// The radiance of samples [s0, s0 + n) of a pixel, n <= kLanes, in sample order.
void RenderJob::samples(int x, int y, uint32_t s0, int n, PixelKeys& keys, ThreadScratch& scratch,
                        Color* out) const {
    const Camera& cam = scene_.camera;
    const uint64_t pixel = uint64_t(y) * cam.width + x;
    if (packets_) {
        trace_packet(scene_, x, y, s0, n, st_.seed, keys, scratch, camera_media_, out);
        return;
    }
    for (int l = 0; l < n; ++l) {
        Sampler sampler(scene_.options.sampler, st_.seed, pixel, s0 + l, &keys);
        Ray ray = camera_ray(cam, lens_, x, y, sampler);
        out[l] = trace(scene_, ray, sampler, scratch, camera_media_);
    }
}

void RenderJob::work(ThreadScratch& scratch) {
    PixelKeys keys;
    const int W = scene_.camera.width;
    int x0, y0, x1, y1;
    while (next_tile(x0, y0, x1, y1)) {
        for (int y = y0; y < y1 && !cancelled(); ++y) {
            for (int x = x0; x < x1; ++x) {
                const uint64_t pixel = uint64_t(y) * W + x;
                if (st_.active && !st_.active[pixel]) continue;
                PixelSum sum(accum_ + pixel * 3), even = st_.accum_even ? PixelSum(st_.accum_even + pixel * 3) : PixelSum();
                keys.reset(st_.seed, pixel);
                for (uint32_t s0 = st_.sample_begin; s0 < st_.sample_end; s0 += kBatch) {
                    // a cancelled pass is discarded whole, so stop mid-pixel
                    if (s0 > st_.sample_begin && ((s0 - st_.sample_begin) & 63) == 0 && cancelled()) break;
                    const int n = int(std::min<uint32_t>(kBatch, st_.sample_end - s0));
                    Color c[kBatch];
                    samples(x, y, s0, n, keys, scratch, c);
                    for (int l = 0; l < n; ++l) {
                        if (!is_finite(c[l]) || c[l].x < 0 || c[l].y < 0 || c[l].z < 0) {
                            // never expected; counted so that tests can assert none
                            nonfinite_.fetch_add(1);
                            continue;
                        }
                        sum.add(c[l]);
                        if (((s0 + l) & 1) == 0) even.add(c[l]);
                    }
                }
                sum.store(accum_ + pixel * 3);
                if (st_.accum_even) even.store(st_.accum_even + pixel * 3);
            }
        }
        tile_done();
    }
}

uint64_t kernel_layout() { return layout_fingerprint(); }

LENTIS_NAMESPACE_END
