// aovs.hpp - arbitrary output variables (AOVs): depth, normal, object and the
// denoiser's feature passes, albedo and the feature normal.
//
// Two ways to get them:
// - centre_aovs: one pinhole ray through each pixel centre (depth, normal,
//   object as before; albedo and feature normal from that ray's chain);
// - AovJob: a render pass that traces exactly the camera rays and paths of
//   RenderJob (camera_ray: 0-1 film, 2-3 lens, then the path), adds their
//   radiance to the same accumulation buffer, bit-identical to RenderJob
//   where its module does not both trace packets and fuse multiply-adds
//   (there, within rounding: tests/test_aovs.py),
//   and adds each sample's features to an AOV buffer, so the feature passes
//   are blurred by the lens and anti-aliased like the image.
//
// Features of a camera ray: a walk of its specular chain (aovs.cpp,
// ChainWalk), without shadow rays. Each vertex adds the share of the ray
// that the material shades locally (1 - P_r - P_t of the roulette) times the
// material's albedo there, clamped to [0, 1], and times its face-forwarded
// shading normal (bump included); the rest follows the mirror and the
// refraction, so the passes are the Fresnel blend of the reflected and
// transmitted surfaces that Open Image Denoise recommends (split at the
// first dielectric vertex; past it, albedo 1 for the dielectric's share). A share that
// escapes adds the environment radiance clamped to [0, 1] (and no normal).
// The walk does not use the radiance path's samples: the image's noise
// (which branch a path took) is not copied into the features, which a
// denoiser would otherwise keep as detail. Where the radiance path's first
// vertex already ends the walk (an escape, or a surface with no mirror or
// refraction: most pixels), its recorded vertex gives the same features
// without a second trace.
#pragma once

#include <cstdint>
#include <vector>

#include "render.hpp"

LENTIS_NAMESPACE_BEGIN

// Channels of the AOV accumulation buffer, per pixel (sums over samples).
enum AovChannel : int {
    kAovAlbedo = 0,       // 3: albedo of the path's first locally shaded vertex
    kAovFeatureNormal = 3,  // 3: its shading normal
    kAovNormal = 6,       // 3: outward shading normal at the first hit (0 on a miss)
    kAovDepth = 9,        // 1: distance from the camera position to the first hit (hits only)
    kAovHits = 10,        // 1: samples whose first segment hit something
    kAovChannels = 11
};

struct AovSettings {
    uint32_t sample_begin = 0, sample_end = 1;
    uint64_t seed = 0;
    int threads = 1;
    bool jitter = true;     // false: every film point at the pixel centre
    bool first_normal = true;  // the first-hit normal channels are wanted
    const uint8_t* active = nullptr;  // as PassSettings::active
    double* accum_even = nullptr;     // as PassSettings::accum_even
};

class AovJob : public TiledJob {
public:
    // accum: H*W*3 radiance sums (as RenderJob); aov: H*W*kAovChannels sums
    AovJob(const Scene& scene, double* accum, double* aov, AovSettings settings);
    ~AovJob() override { stop(); }

private:
    void work(ThreadScratch& scratch) override;
    void sample_pixel(int x, int y, ThreadScratch& scratch, PixelKeys& keys, std::vector<PathVertex>& rec);
    const Scene& scene_;
    double* accum_;
    double* aov_;
    AovSettings st_;
    MediumStack camera_media_;
    std::vector<int> material_of_object_;
};

// The centre-ray AOVs of every pixel. depth (H*W), normal (H*W*3) and object
// (H*W) are always written; albedo and feature_normal (H*W*3 each) only when
// not null (the centre ray's chain walk).
void centre_aovs(const Scene& scene, float* depth, float* normal, int32_t* object,
                 float* albedo, float* feature_normal);

LENTIS_NAMESPACE_END
