"""lentis and Mitsuba 3 render the same images (docs/conventions.md: the conventions are Mitsuba's).

Runs only where mitsuba is installed (it is not in the ``test`` extra). Small
and fast: 48x36 pixels, 256 spp per render, two seeds per renderer, Mitsuba's
``scalar_rgb`` variant. The statistic (see benchmarks/mitsuba_compare.py) is the
RMS of mean(lentis) - mean(Mitsuba) over its prediction from each renderer's
own seed-to-seed noise: 1 when the expected images are the same. The last
tests check how the benchmark runs each Mitsuba sampler at a count it takes
unrounded and which sampler it names the best.
"""

import sys
from pathlib import Path

import numpy as np
import pytest

mi = pytest.importorskip("mitsuba")

REPO = Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:
    sys.path.insert(0, str(REPO))

from benchmarks import mitsuba_compare as mc  # noqa: E402

SIZE = (48, 36)
SPP = 256
VARIANT = "scalar_rgb"

if VARIANT not in mi.variants():
    pytest.skip(f"mitsuba variant {VARIANT} not available", allow_module_level=True)


def renders(name):
    W, H = SIZE
    ls = mc.lentis_scene(name, W, H)
    L = [mc.render_lentis(ls, SPP, s, threads=2)[0] for s in mc.SEEDS]
    ms = mc.mitsuba_scene(name, W, H, VARIANT, SPP)
    M = [mc.render_mitsuba(ms, VARIANT, SPP, s)[0] for s in mc.SEEDS]
    return L, M


@pytest.fixture(scope="module")
def scene_a():
    return renders("A")


@pytest.fixture(scope="module")
def scene_b():
    return renders("B")


def _check(L, M):
    assert L[0].shape == M[0].shape == (SIZE[1], SIZE[0], 3)
    assert all(np.isfinite(x).all() for x in L + M)
    st = mc.agreement_stats(L[0], L[1], M[0], M[1])
    msg = (f"rms ratio {st['rms_ratio']:.3f}, bias z {st['bias_z']:+.2f}, means {st['mean_lentis']:.5f} / "
           f"{st['mean_mitsuba']:.5f}, noise-free max diff {st['max_abs_diff_where_noise_free']:.2e}")
    assert st["agree"], msg
    return st


def test_dielectric_sphere_in_latlong_environment_agrees(scene_a):
    L, M = scene_a
    st = _check(L, M)
    # the images are not trivially equal: a real signal with real noise
    assert st["mean_mitsuba"] > 0.1 and st["rms_lentis_lentis"] > 0


def test_point_light_on_diffuse_spheres_agrees(scene_b):
    L, M = scene_b
    st = _check(L, M)
    assert st["mean_mitsuba"] > 0.05


def test_statistic_detects_a_mirrored_environment(scene_a):
    """The agreement test has power: a lentis render with the env map's u axis
    mirrored (a convention error) is flagged."""
    _, M = scene_a
    W, H = SIZE
    env = mc.env_image()
    s = mc.lentis_scene("A", W, H, env=np.ascontiguousarray(env[:, ::-1]))
    L = [mc.render_lentis(s, SPP, seed)[0] for seed in mc.SEEDS]
    st = mc.agreement_stats(L[0], L[1], M[0], M[1])
    assert not st["agree"] and st["rms_ratio"] > 5


def test_statistic_detects_mitsuba_light_units(scene_b):
    """Mitsuba's point light with intensity I (not pi*I) is pi times too dark: flagged."""
    L, M = scene_b
    st = mc.agreement_stats(L[0], L[1], M[0] / np.pi, M[1] / np.pi)
    assert not st["agree"]


def test_fitted_spp_is_a_count_each_mitsuba_sampler_takes_unrounded():
    """The fair comparison runs every Mitsuba sampler at the count nearest the
    requested one that it takes as given (orthogonal: squares of primes)."""
    for sampler in mc.MITSUBA_SAMPLERS:
        for spp in (4, 16, 64):
            n = mc.fitted_spp(sampler, spp)
            assert mi.load_dict({"type": sampler, "sample_count": n}).sample_count() == n
            assert max(n / spp, spp / n) < 1.6
    assert [mc.fitted_spp("independent", n) for n in (4, 16, 64, 256)] == [4, 16, 64, 256]
    assert [mc.fitted_spp("orthogonal", n) for n in (4, 16, 64, 256)] == [4, 25, 49, 289]


def test_render_refuses_a_count_the_sampler_would_round():
    W, H = SIZE
    scene = mc.mitsuba_scene("A", W, H, VARIANT, 4, sampler="orthogonal")
    with pytest.raises(ValueError, match="spp"):
        mc.render_mitsuba(scene, VARIANT, 16, 1)
    img = mc.render_mitsuba(scene, VARIANT, 25, 1)[0]
    assert img.shape == (H, W, 3) and img.mean() > 0.1
    with pytest.raises(ValueError, match="sampler"):
        mc.mitsuba_scene("A", W, H, VARIANT, 4, sampler="sobol")


def test_best_sampler_is_the_fastest_to_the_target_error():
    """Named by time to the target (its own throughput), with the fewest-spp one named too."""
    def tt(spp, seconds, ratio):
        return {"spp": spp, "seconds": seconds, "seconds_from_throughput": seconds,
                "lentis_sobol_speedup": ratio, "lentis_sobol_speedup_from_throughput": ratio}
    tte = {mc.label("mitsuba_llvm_ad_rgb", s): tt(40.0, 1.0, 4.0) for s in mc.MITSUBA_SAMPLERS}
    tte[mc.label("mitsuba_llvm_ad_rgb", "multijitter")] = tt(12.0, 0.3, 1.2)
    tte[mc.label("mitsuba_llvm_ad_rgb", "orthogonal")] = tt(11.0, 0.5, 2.0)
    best = mc.best_sampler(tte, "llvm_ad_rgb")
    assert best["by_time"] == "multijitter" and best["by_spp"] == "orthogonal"
    assert best["ratio_to_lentis"] == 1.2 and best["independent_ratio_to_lentis"] == 4.0
