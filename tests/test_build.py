"""One build, one kernel module per instruction set (lentis._native).

The modules compile the same sources for SSE2 and x86-64-v4 (AVX-512) with no fused multiply-add formed by the compiler, so
each must give the same bits, packets or not; the widest one the CPU runs is
chosen at import unless LENTIS_ISA forces one.
"""

import os
import platform
import subprocess
import sys

import numpy as np
import pytest

import lentis as lt
from conftest import LIVENESS, REPO
from lentis import _native
from lentis.generators import random_blob

RUNNABLE = [isa for isa in _native.isas_built() if isa in _native.isas_supported()]
SCENES = os.path.join(os.path.dirname(__file__), "..", "scenes")


def _scenes():
    cm4 = lt.load_scene(os.path.join(SCENES, "codermind4.toml")).replace(width=40, height=30)
    glass = lt.load_scene(os.path.join(SCENES, "glass.toml")).replace(width=40, height=30)
    blob = lt.Scene(width=24, height=16, objects=[random_blob(40, seed=3, method="exact", spacing=1.5),
                                                  lt.Plane(point=(0, -3, 0), normal=(0, 1, 0))],
                    environment=lt.Environment.constant(0.3))
    # glass without its fifth sphere: few enough objects for packets (in its
    # sky with a sun, and in a cube map: both looked up in vector lanes)
    glass = glass.replace(objects=glass.objects[:5])
    faces = [np.random.default_rng(k).random((8, 8, 3)).astype(np.float32) for k in range(6)]
    return {"codermind4": cm4, "exact blob": blob, "glass": glass,
            "glass, cube map": glass.replace(environment=lt.Environment.cubemap(faces))}


def _scenes_in(precision):
    """The scenes in `precision`, those that precision renders (float: no blobs)."""
    return {k: s.replace(precision=precision) for k, s in _scenes().items()
            if precision == "double" or not lt.precision.float_unable(s)}


def _render_in(isa, precision, scene, seed):
    with _native.using(isa):
        return lt.render(scene.replace(precision=precision), spp=9, seed=seed, threads=2,
                         progress=False).astype(np.float64)


@pytest.mark.parametrize("isa", RUNNABLE)
@pytest.mark.parametrize("precision", _native.precisions_built())
def test_every_module_agrees_with_the_double_reference_within_noise(isa, precision):
    """Modules need not give the same bits (the AVX2 and AVX-512 ones fuse
    multiply-adds, float rounds differently), but each must render the image
    of the baseline double module, the unfused one-path-at-a-time reference:
    at independent seeds the difference of the means is noise (the Mitsuba
    comparison's statistic: |bias| < 4 standard errors, RMS ratio < 1.2),
    and at the same seeds (the same samples) the two part only where
    rounding flips a choice, far less than the noise."""
    from benchmarks.mitsuba_compare import agreement_stats
    for name, scene in _scenes_in(precision).items():
        ref = [_render_in("baseline", "double", scene, s) for s in (1, 2, 3, 4)]
        got = [_render_in(isa, precision, scene, s) for s in (3, 4)]
        st = agreement_stats(got[0], got[1], ref[0], ref[1])
        assert abs(st["bias_z"]) < 4 and st["rms_ratio"] < 1.2, (isa, precision, name, st)
        noise = np.sqrt(np.mean(((ref[0] - ref[1]) / 2) ** 2))      # one mean-of-two's noise
        same = np.sqrt(np.mean(((got[0] + got[1]) / 2 - (ref[2] + ref[3]) / 2) ** 2))
        assert same < 0.25 * noise, (isa, precision, name, same / noise)
        assert np.isfinite(got[0]).all() and got[0].max() > 0


@pytest.mark.parametrize("isa", RUNNABLE)
@pytest.mark.parametrize("precision", _native.precisions_built())
def test_every_module_gives_the_same_bits_for_any_thread_count(isa, precision):
    """Within one module the image depends on the scene, spp and seed only:
    not on the threads, nor so on the order in which tiles are taken."""
    for name, scene in _scenes_in(precision).items():
        with _native.using(isa):
            imgs = [lt.render(scene, spp=5, seed=7, threads=t, progress=False) for t in (1, 2, 3)]
        assert imgs[0].tobytes() == imgs[1].tobytes() == imgs[2].tobytes(), (isa, name)


@pytest.mark.parametrize("isa", RUNNABLE)
@pytest.mark.parametrize("precision", _native.precisions_built())
def test_a_packet_is_as_wide_as_the_modules_vector(isa, precision):
    """cpp/simd.hpp: 16 bytes a vector for the baseline, 32 for AVX2, 64 for
    AVX-512; a module traces packets when its vector holds four lanes."""
    if isa not in _native.isas_built(precision):
        pytest.skip(f"no {precision} {isa} module")
    core = _native.load(isa, precision)
    lanes = {"baseline": 16, "avx2": 32, "avx512": 64}[isa] // (8 if precision == "double" else 4)
    assert core.PACKETS == (lanes >= 4)
    assert core.LANES == (lanes if lanes >= 4 else 1)
    assert core.FUSED == (isa != "baseline")            # FMA: x86-64-v3 and v4 only


def test_render_stats_say_how_the_paths_were_traced():
    scene = lt.Scene(width=4, height=3, objects=[lt.Sphere(center=(0, 0, 0), radius=1.0)])
    from lentis.precision import resolve
    kernel = lt.build_info()["kernels"][resolve(scene)]
    assert lt.render(scene, spp=8, progress=False, return_stats=True)[1]["kernel"] == kernel
    # the AOV pass traces one path at a time
    res = lt.render_with_aovs(scene, 8, aovs=("albedo",), progress=False)
    assert res.stats["kernel"] == "scalar"


def test_scenes_with_blobs_render_in_a_module_no_wider_than_avx2():
    from lentis.render import build_core_scene
    spheres, blob = _scenes()["glass"], _scenes()["exact blob"]
    from lentis.precision import resolve
    module = lambda scene: type(build_core_scene(scene)).__module__
    assert module(spheres) == f"lentis.{_native.MODULES[_native.ISA, resolve(spheres)]}"
    isa = _native.ISA
    if not lt.build_info()["forced"] and isa == "avx512":
        isa = "avx2" if "avx2" in _native.isas_built(resolve(blob)) else "baseline"
    assert module(blob) == f"lentis.{_native.MODULES[isa, resolve(blob)]}"


def test_an_avx512_cpu_renders_blobs_in_the_avx2_module(monkeypatch):
    # the rule on an AVX-512 CPU, wherever the suite runs: blob scenes go to
    # the AVX2 module (a CPU with AVX-512 runs it), others stay in AVX-512's
    if "avx2" not in _native.runnable():
        pytest.skip("this CPU runs no AVX2 module")
    monkeypatch.setattr(_native, "ISA", "avx512")
    monkeypatch.setattr(_native, "FORCED", False)
    assert _native.core_for(blobs=True).__name__ == "lentis._core_avx2"
    monkeypatch.setattr(_native, "ISA", "avx2")
    assert _native.core_for(blobs=True).__name__ == "lentis._core_avx2"
    monkeypatch.setattr(_native, "ISA", "baseline")
    assert _native.core_for(blobs=True).__name__ == "lentis._core"


@pytest.mark.parametrize("scene", ["glass", "exact blob"])
def test_a_cancelled_render_raises_lentis_render_cancelled_in_every_module(scene):
    r = lt.Renderer(_scenes()[scene], threads=2)
    with pytest.raises(lt.RenderCancelled, match="render cancelled"):
        r.step(64, progress=lambda done, total: True)
    assert issubclass(lt.RenderCancelled, RuntimeError) and r.spp == 0


def _import_with(isa):
    env = dict(os.environ, LENTIS_ISA=isa)
    code = "import lentis as lt, json; print(json.dumps(lt.build_info()))"
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)


def test_lentis_isa_forces_a_module():
    out = _import_with("baseline")
    assert out.returncode == 0, out.stderr
    assert '"isa": "baseline"' in out.stdout and '"forced": true' in out.stdout
    assert '"kernel": "scalar"' in out.stdout


def test_a_bad_lentis_isa_is_a_clear_error():
    out = _import_with("avx1024")
    assert out.returncode != 0
    assert "ValueError: LENTIS_ISA='avx1024': must be one of auto, baseline, avx2, avx512" in out.stderr


# The -march of every module (the x86-64 level it is compiled for; none for the baseline).
MODULE_FLAGS = {name: [f"-march={level}"] if level else [] for name, _, level in _native.ISAS}


@pytest.mark.skipif(platform.machine().lower() not in ("x86_64", "amd64"), reason="x86-64 modules")
@pytest.mark.parametrize("isa", sorted(MODULE_FLAGS))
@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_kernel_types_have_the_bindings_layout_under_every_modules_flags(isa, precision):
    """bindings.cpp is compiled once per precision, for the baseline, and
    linked into every module of that precision (cpp/layout.hpp): the kernel's
    types must have one layout under each module's -march. The baseline
    module's layout fingerprint must hold, as a static_assert, when the
    kernel's headers are compiled with each module's flags (compiled only, so
    this CPU need not run them)."""
    core = _native.load("baseline", precision)
    src = REPO / "cpp" / "layout.hpp"
    code = f'#include "{src}"\nstatic_assert(lentis::layout_fingerprint() == {core.LAYOUT}ull, "layout");\n'
    cxx = os.environ.get("CXX", "c++")
    r = subprocess.run([cxx, "-std=c++17", "-fsyntax-only", f"-DLENTIS_REAL={precision}", f"-I{REPO / 'cpp'}",
                        *MODULE_FLAGS[isa], "-x", "c++", "-"], input=code, capture_output=True, text=True,
                       timeout=LIVENESS)
    assert r.returncode == 0, r.stderr[-2000:]
