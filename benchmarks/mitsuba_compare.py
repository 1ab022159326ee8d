"""lentis against Mitsuba 3: do the conventions agree, and how fast is each?

Three scenes that both renderers express exactly:

* **A**  a dielectric sphere (ior 1.5, Fresnel reflect/transmit; Mitsuba
  ``dielectric``) in a procedural lat-long environment (``envmap`` from the
  same float32 array), pinhole camera (``perspective``, ``fov_axis='x'``),
  box filter;
* **A2** the same through a thin lens (``thinlens``, ``aperture_radius`` =
  lentis ``aperture``, same ``focus_distance``);
* **B**  diffuse spheres under one inverse-square point light (Mitsuba
  ``point`` with intensity pi*I, ``diffuse``), black environment, Mitsuba
  ``direct`` integrator with one emitter sample and no BSDF sample (lentis has
  direct lighting only on diffuse surfaces).

**Agreement** (docs/conventions.md states lentis's conventions are Mitsuba's): each
renderer renders each scene twice with independent seeds. Under the
hypothesis "same expected image", the difference of the two renderers' means
has per-pixel variance ((L1-L2)^2 + (M1-M2)^2) / 4, so the ratio of the
measured RMS difference to that prediction is 1 within a few per cent
(``rms_ratio``); the mean signed difference is tested against its standard
error (``bias_z``). A mismatch of a convention (mirrored image, env map u
origin or half-texel offset, fov axis, light units) shows up as a ratio far
above 1: the *power check* re-renders lentis with each such convention
deliberately broken and reports the ratio it would give.

**Speed** (scenes A and A2 at one resolution): samples per second of lentis
in both of its precisions (float, the headline: what ``Scene(precision="auto")``
resolves to on A and A2; double, the reference precision; each with 2 threads
and 1) and of Mitsuba ``scalar_rgb`` and ``llvm_ad_rgb`` with each of its
samplers (for the LLVM variant the JIT compile is excluded by a warm-up render
and reported separately, also from an empty kernel cache), measured in
interleaved rounds with the load average recorded; then RMSE against a common
converged reference (lentis in double, legitimate once the agreement holds)
versus spp and wall time, interpolated in log-log to a common target RMSE
(time to equal error). Float against double is reported from the same rounds
and curves (the two lentis precisions at the same seeds). The agreement part
renders lentis as "auto" resolves it (float on A and A2; double on B, whose
ground is a sphere of radius 1000 beside spheres of radius 0.5).

**A fair comparison**: Mitsuba runs with each of its samplers, at the sample
count nearest each requested one that the sampler takes as given (Mitsuba's
own rounding decides: ``independent`` any count, ``stratified`` squares,
``multijitter`` counts that split into a near-cubic grid, ``ldsampler``
squares of powers of two, ``orthogonal`` squares of primes; the count each
render really used is read back and recorded). Per scene and variant the
*best* sampler is the one with the shortest time to the target error
(``spp to target`` x pixels / its own samples per second); lentis's
equal-error ratio is taken against that one, and the sampler needing the
fewest samples (lowest error at equal spp) is named too; every lentis figure
names its precision, every Mitsuba one its sampler.

The LLVM variant needs an LLVM that Dr.Jit can drive (on Debian 12
``apt-get install libllvm19``: the distribution's 14 and 15 abort); Dr.Jit
finds ``/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1`` by itself, elsewhere point
``DRJIT_LIBLLVM_PATH`` at the library file (``dpkg -L libllvm19`` lists it).

    python -m benchmarks.mitsuba_compare            # from the repository root
    python -m benchmarks.mitsuba_compare --quick    # small smoke test (output to a temp dir)

Writes ``benchmarks/results/mitsuba.json``, ``mitsuba.md`` and
``mitsuba_*.png`` (side by side: lentis | Mitsuba | difference).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os

# numpy's BLAS worker threads busy-wait after a call and would steal the two
# cores from the renderers being timed; nothing here needs BLAS (and the code
# below avoids it: no @, no polyfit), but a one-thread BLAS makes sure
for _v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
import platform
import resource
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Optional

import numpy as np

import lentis as lt
from lentis import _native
from lentis import precision as lt_precision

from benchmarks.machine import cpu_generation, cpu_info

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results"

VARIANTS = ("scalar_rgb", "llvm_ad_rgb")
MITSUBA_SAMPLERS = ("independent", "stratified", "multijitter", "ldsampler", "orthogonal")
MAX_DEPTH = 32          # lentis Scene.max_depth default; Mitsuba max_depth counts segments the same way
SEEDS = (1, 2)          # the two independent renders of each renderer (agreement)
REF_SEEDS = (10001, 10002)
PASS_RATIO = 1.2        # agreement: rms_ratio below this ...
PASS_Z = 4.0            # ... and |bias_z| below this
# lentis's precisions, the headline first: float (what "auto" resolves to on A
# and A2), then double (the reference precision); a build without float
# modules has double only, which is then the headline
LENTIS_PRECISIONS = tuple(p for p in ("float", "double") if p in _native.precisions_built())
HEADLINE_PRECISION = LENTIS_PRECISIONS[0]
REFERENCE_PRECISION = "double"

FULL = dict(agree_size=(128, 96), agree_spp=1024, speed_size=(320, 240), speed_spp=64, rounds=5,
            curve_spps=(4, 16, 64, 256), ref_spp=4096, cold_compile=True)
QUICK = dict(agree_size=(48, 36), agree_spp=256, speed_size=(96, 72), speed_spp=16, rounds=1,
             curve_spps=(4, 16, 64), ref_spp=512, cold_compile=False)


# --------------------------------------------------------------------------
# small helpers
# --------------------------------------------------------------------------

def have_mitsuba() -> bool:
    try:
        import mitsuba  # noqa: F401
    except ImportError:
        return False
    return True


def _mi():
    import mitsuba as mi
    return mi


def load() -> Optional[list[float]]:
    """1, 5 and 15 minute load averages (other work on the 2 cores slows timings)."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(np.asarray(a, np.float64)))))


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return rms(np.asarray(a, np.float64) - np.asarray(b, np.float64))


def nproc() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


# --------------------------------------------------------------------------
# scenes, described once and translated to both renderers
# --------------------------------------------------------------------------

def env_image(height: int = 128, width: int = 256) -> np.ndarray:
    """A smooth but non-trivial lat-long image, linear float32 (H, W, 3).

    Built on the docs/conventions.md lat-long parametrisation (texel x centre at
    u = (x + 0.5) / W, row y at v = y / (H - 1)): colour gradients in v,
    periodic colour waves in u (no seam) and three Gaussian-lobe bright blobs
    in direction space, with no mirror or rotational symmetry so that a flip or
    shift of either axis changes the image.
    """
    v = (np.arange(height) / (height - 1))[:, None]
    u = ((np.arange(width) + 0.5) / width)[None, :]
    th, ph = v * np.pi, u * 2 * np.pi
    d = np.stack(np.broadcast_arrays(np.sin(ph) * np.sin(th), np.cos(th) + 0 * ph, -np.cos(ph) * np.sin(th)), -1)
    img = np.zeros((height, width, 3))
    img[..., 0] = 0.30 + 0.25 * (1 - v) + 0.15 * np.sin(ph + 0.3)
    img[..., 1] = 0.25 + 0.30 * (1 - v) + 0.10 * np.cos(2 * ph)
    img[..., 2] = 0.20 + 0.50 * (1 - v) ** 2 + 0.10 * np.sin(3 * ph + 1)
    for direction, colour, k in (((0.6, 0.5, 0.62), (4.0, 3.0, 1.5), 40.0),
                                 ((-0.7, 0.2, -0.3), (1.0, 2.5, 4.0), 25.0),
                                 ((0.1, -0.5, 0.85), (3.0, 1.0, 1.0), 60.0),
                                 ((-0.3, 0.15, 0.94), (2.0, 2.0, 3.0), 150.0)):  # in direct view
        c = np.asarray(direction) / math.sqrt(sum(x * x for x in direction))
        img += np.exp(k * ((d * c).sum(axis=-1) - 1))[..., None] * np.asarray(colour)
    return np.ascontiguousarray(img, dtype=np.float32)


CAMERA = dict(position=(0.5, 0.6, -4.0), look_at=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=45.0)
THIN_LENS = dict(aperture=0.12, focus_distance=3.3)   # focus in front of the sphere's centre
B_CAMERA = dict(position=(0.0, 1.2, -6.0), look_at=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=50.0)
B_SPHERES = (  # centre, radius, albedo
    ((0.0, 0.0, 0.0), 1.0, (0.8, 0.6, 0.4)),
    ((-1.9, -0.4, 0.6), 0.6, (0.3, 0.7, 0.35)),
    ((1.7, -0.5, -0.7), 0.5, (0.4, 0.5, 0.9)),
    ((0.0, -1001.0, 0.0), 1000.0, (0.7, 0.7, 0.7)),  # the ground, a huge sphere
)
B_LIGHT = dict(position=(2.5, 4.0, -3.0), intensity=25.0)
SCENES = ("A", "A2", "B")


def _env() -> np.ndarray:
    global _ENV
    try:
        return _ENV
    except NameError:
        _ENV = env_image()
        return _ENV


def lentis_scene(name: str, width: int, height: int, *, env: Optional[np.ndarray] = None,
                 camera: Optional[dict] = None, light_scale: float = 1.0) -> lt.Scene:
    """The lentis side. ``env``/``camera``/``light_scale`` override for the power checks."""
    if name in ("A", "A2"):
        cam = dict(CAMERA, **(THIN_LENS if name == "A2" else {}), **(camera or {}))
        return lt.Scene(width=width, height=height, camera=lt.Camera(**cam),
                        materials={"glass": lt.Material(ior=1.5, reflection=1.0, transmission=1.0)},
                        objects=[lt.Sphere(center=(0, 0, 0), radius=1.0, material="glass")],
                        environment=lt.Environment.latlong(_env() if env is None else env),
                        max_depth=MAX_DEPTH)
    if name == "B":
        cam = dict(B_CAMERA, **(camera or {}))
        mats = {f"m{i}": lt.Material(diffuse=alb) for i, (_, _, alb) in enumerate(B_SPHERES)}
        objs = [lt.Sphere(center=c, radius=r, material=f"m{i}") for i, (c, r, _) in enumerate(B_SPHERES)]
        light = lt.PointLight(position=B_LIGHT["position"], intensity=B_LIGHT["intensity"] * light_scale,
                              falloff="inverse_square")
        return lt.Scene(width=width, height=height, camera=lt.Camera(**cam), materials=mats, objects=objs,
                        lights=[light], environment=None, max_depth=MAX_DEPTH)
    raise ValueError(f"unknown scene {name!r}")


def mitsuba_scene(name: str, width: int, height: int, variant: str, spp: int,
                  sampler: str = "independent") -> Any:
    """The Mitsuba side, loaded in ``variant`` (which this sets), with Mitsuba's ``sampler``."""
    if sampler not in MITSUBA_SAMPLERS:
        raise ValueError(f"sampler: {sampler!r} is not one of {MITSUBA_SAMPLERS}")
    mi = _mi()
    mi.set_variant(variant)
    cam = B_CAMERA if name == "B" else CAMERA
    to_world = mi.ScalarTransform4f().look_at(origin=list(cam["position"]), target=list(cam["look_at"]),
                                              up=list(cam["up"]))
    sensor: dict[str, Any] = {
        "type": "perspective", "fov": cam["fov"], "fov_axis": "x", "to_world": to_world,
        "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
        "sampler": {"type": sampler, "sample_count": spp},
    }
    if name == "A2":
        sensor.update(type="thinlens", aperture_radius=THIN_LENS["aperture"],
                      focus_distance=THIN_LENS["focus_distance"])
    d: dict[str, Any] = {"type": "scene", "sensor": sensor}
    if name in ("A", "A2"):
        # no Russian roulette within max_depth, like lentis (whose roulette
        # weight min(1, throughput) is 1 on a clear dielectric)
        d["integrator"] = {"type": "path", "max_depth": MAX_DEPTH, "rr_depth": MAX_DEPTH}
        d["env"] = {"type": "envmap", "bitmap": mi.Bitmap(_env())}
        d["sphere"] = {"type": "sphere", "center": [0.0, 0.0, 0.0], "radius": 1.0,
                       "bsdf": {"type": "dielectric", "int_ior": 1.5, "ext_ior": 1.0}}
    else:
        d["integrator"] = {"type": "direct", "emitter_samples": 1, "bsdf_samples": 0}
        d["light"] = {"type": "point", "position": list(B_LIGHT["position"]),
                      "intensity": {"type": "rgb", "value": [math.pi * B_LIGHT["intensity"]] * 3}}
        for i, (c, r, alb) in enumerate(B_SPHERES):
            d[f"s{i}"] = {"type": "sphere", "center": list(c), "radius": r,
                          "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": list(alb)}}}
    return mi.load_dict(d)


# --------------------------------------------------------------------------
# timed renders
# --------------------------------------------------------------------------

def cpu_seconds() -> float:
    """User + system CPU time of this process, all threads (the renderers' workers included)."""
    ru = resource.getrusage(resource.RUSAGE_SELF)
    return ru.ru_utime + ru.ru_stime


def render_lentis(scene: lt.Scene, spp: int, seed: int, threads: int = 2, sampler: str = "sobol",
                  precision: Optional[str] = None, isa: Optional[str] = None) -> tuple[np.ndarray, float, float]:
    """(image, wall seconds, CPU seconds) of the render pass and image readout; scene build excluded.

    ``precision`` ("float" or "double") overrides ``scene.precision``; the
    kernel must then render in it (checked). ``isa`` renders in that
    instruction set's module (default: the one lentis chose)."""
    if precision is not None and scene.precision != precision:
        scene = scene.replace(precision=precision)
    with _native.using(isa) if isa else contextlib.nullcontext():
        r = lt.Renderer(scene, seed=seed, threads=threads, sampler=sampler)
    if precision is not None and r.precision != precision:
        raise RuntimeError(f"asked for a {precision} render, the kernel renders in {r.precision}")
    c0, t0 = cpu_seconds(), time.perf_counter()
    r.step(spp)
    img = r.image
    return img, time.perf_counter() - t0, cpu_seconds() - c0


def render_mitsuba(scene: Any, variant: str, spp: int, seed: int, spp_per_call: Optional[int] = None
                   ) -> tuple[np.ndarray, float, float]:
    """(image, wall seconds, CPU seconds) to a numpy array. ``spp_per_call`` splits the
    render into calls of that many spp (seeds seed, seed + 1e6, ...), averaged.

    Raises ValueError if the scene's sampler rounded the count (see ``fitted_spp``)."""
    mi = _mi()
    mi.set_variant(variant)
    k = spp if not spp_per_call or spp_per_call >= spp else spp_per_call
    n = spp // k
    c0, t0 = cpu_seconds(), time.perf_counter()
    acc = None
    for i in range(n):
        img = np.array(mi.render(scene, seed=seed + 1_000_003 * i, spp=k), dtype=np.float64)
        acc = img if acc is None else acc + img
    out = (acc / n)[..., :3].astype(np.float32)
    wall, cpu = time.perf_counter() - t0, cpu_seconds() - c0
    used = scene.sensors()[0].sampler().sample_count()
    if used != k:
        raise ValueError(f"spp: Mitsuba's sampler took {used} samples per pixel, not {k}; use fitted_spp()")
    return out, wall, cpu


_FITTED: dict[tuple[str, int], int] = {}


def fitted_spp(sampler: str, spp: int) -> int:
    """The sample count nearest ``spp`` (by ratio) that Mitsuba's ``sampler`` takes
    without rounding, found with Mitsuba's own rounding rule (``sample_count()``
    of the loaded sampler); lentis's samplers take any count."""
    if sampler not in MITSUBA_SAMPLERS:
        return spp
    key = (sampler, spp)
    if key not in _FITTED:
        mi = _mi()
        if not mi.variant():
            mi.set_variant(VARIANTS[0])
        mi.set_log_level(mi.LogLevel.Error)   # the rounding warnings are the point here
        try:
            def count(n: int) -> int:
                return mi.load_dict({"type": sampler, "sample_count": n}).sample_count()
            up = count(spp)
            down = next((m for m in range(spp, 0, -1) if count(m) == m), up)
        finally:
            mi.set_log_level(mi.LogLevel.Warn)
        _FITTED[key] = down if spp / down <= up / spp else up
    return _FITTED[key]


# --------------------------------------------------------------------------
# agreement
# --------------------------------------------------------------------------

def agreement_stats(L1, L2, M1, M2) -> dict:
    """Statistics of ``mean(L) - mean(M)`` against the noise of the two renderers."""
    L1, L2, M1, M2 = (np.asarray(x, np.float64) for x in (L1, L2, M1, M2))
    Lb, Mb = (L1 + L2) / 2, (M1 + M2) / 2
    d = Lb - Mb
    var_pred = ((L1 - L2) ** 2 + (M1 - M2) ** 2) / 4          # per value, unbiased under H0
    rms_pred = math.sqrt(float(var_pred.mean()))
    mad = lambda a: float(np.mean(np.abs(a)))
    mad_pred = 0.5 * math.hypot(mad(L1 - L2), mad(M1 - M2))   # Gaussian: MAD scales like the std
    # blockwise ratio (8x8 pixel blocks), to see a local mismatch
    H, W = d.shape[:2]
    b = 8
    hb, wb = H // b, W // b
    num = (d[:hb * b, :wb * b] ** 2).reshape(hb, b, wb, b, -1).mean(axis=(1, 3, 4))
    den = var_pred[:hb * b, :wb * b].reshape(hb, b, wb, b, -1).mean(axis=(1, 3, 4))
    with np.errstate(invalid="ignore", divide="ignore"):
        br = np.sqrt(num / den)
    significant = den > 1e-8 * max(float(den.max()), 1e-300)
    bias = float(d.mean())
    bias_se = float(d.std(ddof=1) / math.sqrt(d.size))
    out = {
        "mean_lentis": float(Lb.mean()), "mean_mitsuba": float(Mb.mean()),
        "mad_lentis_lentis": mad(L1 - L2), "mad_mitsuba_mitsuba": mad(M1 - M2),
        "mad_lentis_mitsuba": mad(d), "mad_predicted": mad_pred,
        "mad_ratio": mad(d) / mad_pred if mad_pred > 0 else float("inf"),
        "rms_lentis_lentis": rms(L1 - L2), "rms_mitsuba_mitsuba": rms(M1 - M2),
        "rms_lentis_mitsuba": rms(d), "rms_predicted": rms_pred,
        "rms_ratio": rms(d) / rms_pred if rms_pred > 0 else float("inf"),
        "bias": bias, "bias_se": bias_se, "bias_z": bias / bias_se if bias_se > 0 else 0.0,
        "block_ratio_max": float(np.nanmax(np.where(significant, br, np.nan))) if significant.any() else None,
        "block_ratio_p95": float(np.nanpercentile(np.where(significant, br, np.nan), 95)) if significant.any() else None,
    }
    # noise-free regions (the black background of B) make the prediction 0; a
    # difference there beyond float32 rounding is a mismatch too. A pixel
    # counts as noise-free only if its whole 3x3 neighbourhood, all channels,
    # is (a single noisy value can repeat across seeds by chance)
    vmax = var_pred.max(axis=-1)
    pad = np.pad(vmax, 1, mode="edge")
    hood = np.max([pad[dy:dy + H, dx:dx + W] for dy in range(3) for dx in range(3)], axis=0)
    quiet = np.broadcast_to((hood <= 1e-12)[..., None], d.shape)
    out["max_abs_diff_where_noise_free"] = float(np.abs(d[quiet]).max()) if quiet.any() else 0.0
    out["agree"] = bool(out["rms_ratio"] < PASS_RATIO and abs(out["bias_z"]) < PASS_Z
                        and out["max_abs_diff_where_noise_free"] < 1e-3 * max(float(np.abs(Mb).max()), 1e-6))
    return out


def _half_texel_env(env: np.ndarray) -> np.ndarray:
    """The env as a lookup without the -0.5 texel offset would see it: shifted by half a texel in u."""
    return (0.5 * (env + np.roll(env, -1, axis=1))).astype(np.float32)


def power_checks(name: str, size: tuple[int, int], spp: int, Mb: np.ndarray, M1, M2, L1, L2) -> dict:
    """The agreement ratio lentis would reach with one convention deliberately broken."""
    W, H = size
    env = _env()
    checks: dict[str, dict[str, Any]] = {}
    if name in ("A", "A2"):
        checks["env_half_texel"] = dict(env=_half_texel_env(env))
        checks["env_u_mirrored"] = dict(env=np.ascontiguousarray(env[:, ::-1]))
        checks["env_u_quarter_turn"] = dict(env=np.ascontiguousarray(np.roll(env, env.shape[1] // 4, axis=1)))
        checks["env_v_flipped"] = dict(env=np.ascontiguousarray(env[::-1]))
    cam = B_CAMERA if name == "B" else CAMERA
    t = math.tan(math.radians(cam["fov"]) / 2)
    checks["fov_vertical"] = dict(camera={"fov": math.degrees(2 * math.atan(t * W / H))})
    if name == "B":
        checks["light_intensity_pi"] = dict(light_scale=math.pi)
    out = {}
    for label, kw in checks.items():
        s = lentis_scene(name, W, H, **kw)
        a = render_lentis(s, spp, SEEDS[0])[0]
        b = render_lentis(s, spp, SEEDS[1])[0]
        out[label] = round(agreement_stats(a, b, M1, M2)["rms_ratio"], 2)
    out["image_mirrored_x"] = round(agreement_stats(L1[:, ::-1], L2[:, ::-1], M1, M2)["rms_ratio"], 2)
    out["image_flipped_y"] = round(agreement_stats(L1[::-1], L2[::-1], M1, M2)["rms_ratio"], 2)
    return out


def agreement(size: tuple[int, int], spp: int, *, variants=VARIANTS, scenes=SCENES, power: bool = True,
              png_dir: Optional[Path] = None, log=print) -> dict:
    W, H = size
    res: dict[str, Any] = {"size": [W, H], "spp": spp, "seeds": list(SEEDS), "scenes": {}, "lentis_precision": {}}
    for name in scenes:
        ls = lentis_scene(name, W, H)
        res["lentis_precision"][name] = lt_precision.resolve(ls)   # "auto", as a user's scene renders
        L = [render_lentis(ls, spp, s)[0] for s in SEEDS]
        per: dict[str, Any] = {}
        for variant in variants:
            ms = mitsuba_scene(name, W, H, variant, spp)
            M = [render_mitsuba(ms, variant, spp, s)[0] for s in SEEDS]
            st = agreement_stats(L[0], L[1], M[0], M[1])
            if power and variant == variants[0]:
                st["power_checks_rms_ratio"] = power_checks(name, size, spp, (M[0] + M[1]) / 2, M[0], M[1], L[0], L[1])
            per[variant] = st
            log(f"  agreement {name:2s} {variant:11s} {W}x{H} {spp} spp: rms ratio {st['rms_ratio']:.3f} "
                f"(mad ratio {st['mad_ratio']:.3f}), bias {st['bias']:+.2e} (z {st['bias_z']:+.2f}), "
                f"block max {st['block_ratio_max'] or 0:.2f} -> {'AGREE' if st['agree'] else 'DIFFER'}")
            if "power_checks_rms_ratio" in st:
                log(f"    power check (ratio with a convention broken): {st['power_checks_rms_ratio']}")
            if png_dir is not None and variant == variants[0]:
                save_comparison_png(png_dir / f"mitsuba_{name}.png", L[0], L[1], M[0], M[1])
        res["scenes"][name] = per
    res["all_agree"] = all(st["agree"] for per in res["scenes"].values() for st in per.values())
    return res


def save_comparison_png(path: Path, L1, L2, M1, M2) -> None:
    """lentis | Mitsuba | difference in units of its expected noise.

    The third panel is mean(lentis) - mean(Mitsuba) divided by its predicted
    standard deviation (from the seed-to-seed differences, smoothed over 3x3
    pixels), red where lentis is brighter, blue where Mitsuba is, full scale at
    3 sigma: featureless speckle when the images agree, structure (edges, a
    shifted highlight) when a convention differs.
    """
    L1, L2, M1, M2 = (np.asarray(x, np.float64) for x in (L1, L2, M1, M2))
    L, M = (L1 + L2) / 2, (M1 + M2) / 2
    a = lt.tonemap(L.astype(np.float32))
    b = lt.tonemap(M.astype(np.float32))
    H, W = L.shape[:2]
    var = (((L1 - L2) ** 2 + (M1 - M2) ** 2) / 4).mean(axis=-1)
    pad = np.pad(var, 1, mode="edge")
    var = np.mean([pad[dy:dy + H, dx:dx + W] for dy in range(3) for dx in range(3)], axis=0)
    d = (L - M).mean(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        z = np.where(var > 0, d / np.sqrt(var), np.where(np.abs(d) > 1e-6, np.sign(d) * 3, 0.0))
    zn = np.clip(z / 3, -1, 1)
    diff = np.stack([np.clip(zn, 0, 1), np.zeros_like(zn), np.clip(-zn, 0, 1)], axis=-1)
    gap = np.ones((H, 2, 3))
    img = np.concatenate([a, gap, b, gap, diff], axis=1).astype(np.float32)
    k = max(1, 800 // img.shape[1])  # nearest-neighbour enlargement of small images
    img = np.repeat(np.repeat(img, k, axis=0), k, axis=1)
    path.parent.mkdir(parents=True, exist_ok=True)
    lt.write_image(str(path), img)


# --------------------------------------------------------------------------
# speed
# --------------------------------------------------------------------------

# a renderer is (engine, sampler); its label is "engine_sampler"; a lentis
# engine is "lentis_<precision>_t<threads>" (lentis_engine)
def label(engine: str, sampler: str) -> str:
    return f"{engine}_{sampler}"


def lentis_engine(precision: str, threads: int) -> str:
    return f"lentis_{precision}_t{threads}"


def lentis_label(precision: str = HEADLINE_PRECISION, threads: int = 2, sampler: str = "sobol") -> str:
    return label(lentis_engine(precision, threads), sampler)


def parse_lentis_engine(engine: str) -> tuple[str, int, Optional[str]]:
    """(precision, threads, instruction set or None for the chosen one) of a lentis engine name."""
    engine, _, isa = engine.partition("@")
    _, precision, t = engine.split("_")
    return precision, int(t.removeprefix("t")), isa or None


# every kernel module this CPU runs, the chosen one (lentis._native.ISA) first:
# its engines are the plain lentis_<precision>_t<threads>; another instruction
# set's carry "@<isa>" (rendered through lentis._native.using)
MODULE_ISAS = (_native.ISA,) + tuple(i for i in reversed(_native.runnable()) if i != _native.ISA)


def module_label(isa: str, precision: str, threads: int) -> str:
    """The throughput label of lentis in ``isa``'s module, Sobol."""
    engine = lentis_engine(precision, threads) + ("" if isa == _native.ISA else f"@{isa}")
    return label(engine, "sobol")


MITSUBA = tuple((f"mitsuba_{v}", smp) for v in VARIANTS for smp in MITSUBA_SAMPLERS)
LENTIS = tuple((lentis_engine(p, t) + ("" if isa == _native.ISA else f"@{isa}"), "sobol")
               for isa in MODULE_ISAS for p in LENTIS_PRECISIONS for t in (2, 1)
               if isa in _native.runnable(p))
RENDERERS = LENTIS + MITSUBA                                                     # throughput rounds
CURVE_RENDERERS = tuple((lentis_engine(HEADLINE_PRECISION, 2), smp) for smp in ("sobol", "random")) \
    + tuple((lentis_engine(p, 2), "sobol") for p in LENTIS_PRECISIONS[1:]) + MITSUBA   # error curves
HEAD_T2, HEAD_T1 = lentis_label(threads=2), lentis_label(threads=1)    # the headline lentis (float)
DOUBLE_T2, DOUBLE_T1 = lentis_label(REFERENCE_PRECISION, 2), lentis_label(REFERENCE_PRECISION, 1)
SCALAR_I, LLVM_I = "mitsuba_scalar_rgb_independent", "mitsuba_llvm_ad_rgb_independent"
# the per-sample comparison: against Mitsuba's independent sampler (as before; per-sampler rates reported too)
PER_SAMPLE = (HEAD_T2, HEAD_T1, SCALAR_I, LLVM_I)


def rate_label(lab: str) -> str:
    """The throughput-round label whose samples/s time the curve renderer ``lab``:
    a lentis sampler at its engine's Sobol rate (the rounds time Sobol only)."""
    if lab.startswith("lentis_"):
        return label(lab.rsplit("_", 1)[0], "sobol")
    return lab


class Bench:
    """Holds the scenes of both renderers and times renders of one configuration."""

    def __init__(self, name: str, size: tuple[int, int], log=print):
        self.name, self.size, self.log = name, size, log
        W, H = size
        self.lscene = lentis_scene(name, W, H)
        self.lscenes = {p: self.lscene.replace(precision=p) for p in LENTIS_PRECISIONS}
        self.mscenes: dict[tuple[str, str], Any] = {}
        self.llvm_split: Optional[int] = None   # best spp per mi.render call for llvm independent (None: all at once)
        self.llvm_first: dict[str, dict[int, float]] = {}  # first (compiling) render time by sampler and spp
        self.last_llvm_spp: dict[str, int] = {}            # spp per call of the last llvm render by sampler

    def mscene(self, variant: str, sampler: str = "independent") -> Any:
        if (variant, sampler) not in self.mscenes:
            W, H = self.size
            self.mscenes[variant, sampler] = mitsuba_scene(self.name, W, H, variant, 4, sampler)
        return self.mscenes[variant, sampler]

    def run(self, engine: str, spp: int, seed: int, sampler: str = "sobol") -> tuple[np.ndarray, float, float]:
        """One timed render; for Mitsuba ``spp`` must be one ``sampler`` takes (``fitted_spp``)."""
        if engine.startswith("lentis_"):
            precision, threads, isa = parse_lentis_engine(engine)
            return render_lentis(self.lscenes[precision], spp, seed, threads=threads, sampler=sampler,
                                 precision=precision, isa=isa)
        variant = engine.removeprefix("mitsuba_")
        # splitting into calls keeps the estimator only for independent samples
        # (the stratifying samplers spread their pattern over one call's count)
        split = self.llvm_split if variant == "llvm_ad_rgb" and sampler == "independent" else None
        if variant == "llvm_ad_rgb":
            self.warm(sampler, spp if not split else min(split, spp))
        out = render_mitsuba(self.mscene(variant, sampler), variant, spp, seed, split)
        if variant == "llvm_ad_rgb":
            self.last_llvm_spp[sampler] = spp if not split else min(split, spp)
        return out

    def warm(self, sampler: str, spp_per_call: int) -> None:
        """An untimed render when the spp per call differs from this scene's last one.

        Dr.Jit compiles a kernel per sampler and count; a kernel compiled before
        is not always found again after renders at other counts (seen as cache
        misses in its kernel history), so the warm-up is repeated on each change.
        The first (compiling) time per sampler and count is kept for the report."""
        if self.last_llvm_spp.get(sampler) == spp_per_call:
            return
        _, t, _ = render_mitsuba(self.mscene("llvm_ad_rgb", sampler), "llvm_ad_rgb", spp_per_call, 999)
        self.llvm_first.setdefault(sampler, {}).setdefault(spp_per_call, t)
        self.last_llvm_spp[sampler] = spp_per_call

    def choose_llvm_split(self, spp: int, candidates=(None, 16, 4)) -> dict:
        """Pick the fastest spp per mi.render call for the LLVM variant (after a warm-up of each)."""
        times: dict[str, float] = {}
        for c in candidates:
            if c is not None and c >= spp:
                continue
            self.warm("independent", spp if c is None else c)
            _, t, _ = render_mitsuba(self.mscene("llvm_ad_rgb"), "llvm_ad_rgb", spp, 7, c)
            self.last_llvm_spp["independent"] = spp if c is None else c
            times[str(c or spp)] = t
        best = min(times, key=times.get)
        self.llvm_split = None if int(best) >= spp else int(best)
        return {"seconds_by_spp_per_call": times, "chosen_spp_per_call": int(best)}


def throughput(benches: list[Bench], spp: int, rounds: int, log=print) -> dict:
    """Interleaved timing rounds: samples/s of every renderer on every scene (each
    Mitsuba sampler at its count nearest ``spp``)."""
    rows = []
    for r in range(rounds):
        for b in benches:
            for engine, sampler in (RENDERERS if r % 2 == 0 else tuple(reversed(RENDERERS))):
                n = fitted_spp(sampler, spp)
                ld = load()
                _, t, cpu = b.run(engine, n, seed=100 + r, sampler=sampler)
                W, H = b.size
                sps = W * H * n / t
                rows.append({"scene": b.name, "renderer": label(engine, sampler), "round": r, "spp": n,
                             "seconds": t, "cpu_seconds": cpu, "cores_used": cpu / t, "samples_per_second": sps,
                             "samples_per_cpu_second": W * H * n / cpu if cpu > 0 else None,
                             "load_before": ld, "load_after": load()})
                log(f"  round {r} {b.name:2s} {label(engine, sampler):34s} {n:4d} spp {t:7.2f} s  "
                    f"{sps / 1e6:6.2f} Ms/s  cpu {cpu:6.2f} s ({cpu / t:4.2f} cores)  load {ld}")
    return {"rows": rows, "summary": {b.name: throughput_summary(rows, b.name, rounds) for b in benches}}


# "ratio_lentis_*": the headline lentis (float); "ratio_lentis_double_*": lentis in double;
# "ratio_float_vs_double_*": lentis float over lentis double, same round
RATIOS = {"ratio_lentis_t2_vs_scalar": (HEAD_T2, SCALAR_I), "ratio_lentis_t2_vs_llvm": (HEAD_T2, LLVM_I),
          "ratio_lentis_t2_vs_t1": (HEAD_T2, HEAD_T1), "ratio_lentis_t1_vs_scalar": (HEAD_T1, SCALAR_I),
          "ratio_lentis_double_t2_vs_scalar": (DOUBLE_T2, SCALAR_I),
          "ratio_lentis_double_t2_vs_llvm": (DOUBLE_T2, LLVM_I)}
if "float" in LENTIS_PRECISIONS:
    RATIOS.update(ratio_float_vs_double_t2=(lentis_label("float", 2), DOUBLE_T2),
                  ratio_float_vs_double_t1=(lentis_label("float", 1), DOUBLE_T1))
# every module in every precision: per sample against llvm_ad_rgb, 2 threads / 1
for _isa in MODULE_ISAS:
    for _p in LENTIS_PRECISIONS:
        if _isa in _native.runnable(_p):
            RATIOS[f"ratio_{_isa}_{_p}_t2_vs_llvm"] = (module_label(_isa, _p, 2), LLVM_I)
            RATIOS[f"ratio_{_isa}_{_p}_t2_vs_t1"] = (module_label(_isa, _p, 2), module_label(_isa, _p, 1))


def throughput_summary(rows: list[dict], scene: str, rounds: int) -> dict:
    """Medians over rounds per renderer, and the medians of same-round ratios."""
    s: dict[str, Any] = {}
    for lab in (label(e, smp) for e, smp in RENDERERS):
        sel = [x for x in rows if x["scene"] == scene and x["renderer"] == lab]
        v = [x["samples_per_second"] for x in sel]
        c = [x["samples_per_cpu_second"] for x in sel if x["samples_per_cpu_second"]]
        s[lab] = {"spp": sel[0]["spp"], "median": float(np.median(v)), "max": float(np.max(v)),
                  "min": float(np.min(v)), "per_cpu_second_median": float(np.median(c)) if c else None,
                  "cores_used_median": float(np.median([x["cores_used"] for x in sel]))}

    def ratio(num: str, den: str, key: str = "samples_per_second") -> dict:
        per = []
        for r in range(rounds):
            a = [x for x in rows if x["scene"] == scene and x["round"] == r]
            per.append(next(x[key] for x in a if x["renderer"] == num) / next(x[key] for x in a if x["renderer"] == den))
        return {"median": float(np.median(per)), "per_round": per}
    for key, (num, den) in RATIOS.items():
        s[key] = ratio(num, den)
        s[key + "_per_cpu_second"] = ratio(num, den, "samples_per_cpu_second")
    return s


def kernel_module(scene: lt.Scene, precision: str) -> Any:
    """The kernel module that renders ``scene`` in ``precision`` (lentis._native.core_for)."""
    return _native.core_for(blobs=any(isinstance(o, lt.Blob) for o in scene.objects), precision=precision)


def reference_render(scene: lt.Scene, tag: str, spp: int, cache_dir: Path, precision: str = REFERENCE_PRECISION,
                     log=print) -> tuple[np.ndarray, float, dict]:
    """A converged lentis render in ``precision`` (two independent halves, Sobol):
    (mean image, its RMSE estimate, info). Cached in ``cache_dir``, keyed by the
    precision, the digest of the module that renders it in that precision and
    the scene's content (lentis.render.scene_hash), size, spp and seeds."""
    import hashlib
    from lentis.render import scene_hash
    scene = scene.replace(precision=precision)
    module = kernel_module(scene, precision)
    h = hashlib.sha256(Path(module.__file__).read_bytes())
    h.update(f"{precision}|{scene_hash(scene)}|{scene.width}x{scene.height}|{spp}|{REF_SEEDS}".encode())
    path = cache_dir / f"ref_{tag}_{scene.width}x{scene.height}_{spp}_{precision}_{h.hexdigest()[:12]}.npz"
    info: dict[str, Any] = {"renderer": f"lentis (sobol, {precision}, {module.__name__})", "precision": precision,
                            "spp": spp, "seeds": list(REF_SEEDS), "cached": path.exists()}
    if path.exists():
        with np.load(path) as z:
            a, c, secs = z["a"], z["b"], float(z["seconds"])
    else:
        log(f"  reference {tag}: {scene.width}x{scene.height} at 2 x {spp // 2} spp in {precision} ...")
        t0 = time.perf_counter()
        a, c = (render_lentis(scene, spp // 2, seed, precision=precision)[0] for seed in REF_SEEDS)
        secs = time.perf_counter() - t0
        cache_dir.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, a=a, b=c, seconds=secs)
    info["seconds"] = secs
    ref = 0.5 * (a.astype(np.float64) + c)
    noise = rmse(a, c) / 2
    info["rmse_estimate"] = noise
    return ref, noise, info


def common_reference(b: Bench, spp: int, cache_dir: Path, log=print) -> tuple[np.ndarray, float, dict]:
    """The comparison's common reference: lentis in double (the reference precision)."""
    return reference_render(b.lscene, b.name, spp, cache_dir, REFERENCE_PRECISION, log=log)


def loglog_slope(xs, ys) -> float:
    """Least-squares slope of log y on log x (plain arithmetic, no LAPACK)."""
    x = np.log(np.asarray(xs, float))
    y = np.log(np.maximum(np.asarray(ys, float), 1e-300))
    xm, ym = x.mean(), y.mean()
    return float(((x - xm) * (y - ym)).sum() / ((x - xm) ** 2).sum())


def corrected(e: float, noise: float) -> float:
    return math.sqrt(max(e * e - noise * noise, 0.0))


def loglog_interp(xs, ys, y_target: float) -> tuple[Optional[float], str]:
    """x where the decreasing curve (x, y) reaches y_target, linear in log-log."""
    pts = sorted(zip(xs, ys))
    lx = np.log([p[0] for p in pts])
    ly = np.log([max(p[1], 1e-300) for p in pts])
    t = math.log(y_target)
    for i in range(len(pts) - 1):
        if ly[i] >= t >= ly[i + 1]:
            f = (t - ly[i]) / (ly[i + 1] - ly[i]) if ly[i + 1] != ly[i] else 0.0
            return float(math.exp(lx[i] + f * (lx[i + 1] - lx[i]))), "interpolated"
    i = 0 if t > ly[0] else len(pts) - 2
    s = (ly[i + 1] - ly[i]) / (lx[i + 1] - lx[i])
    if s >= 0:
        return None, "not reached"
    return float(math.exp(lx[i] + (t - ly[i]) / s)), "extrapolated"


def error_curves(benches: list[Bench], spps, ref_spp: int, cache_dir: Path, log=print) -> dict:
    out: dict[str, Any] = {}
    for b in benches:
        ref, noise, info = common_reference(b, ref_spp, cache_dir, log=log)
        mean = float(ref.mean())
        rows = []
        # interleaved: for each spp, every renderer (each at the count nearest spp it takes)
        for spp in spps:
            for engine, sampler in CURVE_RENDERERS:
                n = fitted_spp(sampler, spp)
                ld = load()
                img, t, cpu = b.run(engine, n, seed=SEEDS[0], sampler=sampler)
                e = rmse(img, ref)
                lab = label(engine, sampler)
                rows.append({"renderer": lab, "spp": n, "spp_requested": spp, "seconds": t, "cpu_seconds": cpu,
                             "rmse": e, "rmse_corr": corrected(e, noise), "relative_rmse": corrected(e, noise) / mean,
                             "load": ld})
                log(f"  curve {b.name:2s} {lab:34s} {n:5d} spp  {t:7.2f} s  cpu {cpu:7.2f} s  rmse {e:.3e}")
        out[b.name] = {"reference": info, "reference_mean": mean, "rows": rows, **time_to_target(rows, mean)}
    return out


def time_to_target(rows: list[dict], mean: float) -> dict:
    """spp and curve time of every renderer at a common target RMSE, and the log-log slopes."""
    labels = list(dict.fromkeys(r["renderer"] for r in rows))
    curves = {lab: [r for r in rows if r["renderer"] == lab] for lab in labels}
    # the common target: inside every curve's range if the ranges overlap
    lo = max(min(r["rmse_corr"] for r in c) for c in curves.values())
    hi = min(max(r["rmse_corr"] for r in c) for c in curves.values())
    target = math.sqrt(lo * hi) if lo > 0 and hi > 0 else max(lo, hi)
    tte: dict[str, Any] = {}
    slopes: dict[str, float] = {}
    for lab, c in curves.items():
        t_at, how = loglog_interp([r["seconds"] for r in c], [r["rmse_corr"] for r in c], target)
        s_at, _ = loglog_interp([r["spp"] for r in c], [r["rmse_corr"] for r in c], target)
        tte[lab] = {"seconds": t_at, "spp": s_at, "how": how}
        slopes[lab] = loglog_slope([r["spp"] for r in c], [r["rmse_corr"] for r in c])
    base = tte.get(HEAD_T2, {}).get("seconds")   # "lentis_sobol_speedup": over the headline lentis (float)
    for lab in tte:
        t_at = tte[lab]["seconds"]
        tte[lab]["lentis_sobol_speedup"] = (t_at / base) if (t_at and base) else None
    return {"target_rmse": target, "target_relative_rmse": target / mean, "time_to_target": tte,
            "loglog_slope": slopes}


def add_throughput_times(speed: dict) -> None:
    """Time to target from the load-independent spp to target and each renderer's
    interleaved throughput median (the curves' own timings are single renders, more
    exposed to other work), and the best Mitsuba sampler per scene and variant."""
    W, H = speed["size"]
    for name, c in speed["curves"].items():
        sm = speed["throughput"]["summary"][name]
        for lab, tt in c["time_to_target"].items():
            rate = sm[rate_label(lab)]["median"]   # lentis random at its engine's sobol rate
            tt["seconds_from_throughput"] = tt["spp"] * W * H / rate if tt["spp"] else None
        tte = c["time_to_target"]
        base = tte.get(HEAD_T2, {}).get("seconds_from_throughput")
        double = tte.get(DOUBLE_T2, {}).get("seconds_from_throughput")
        for tt in tte.values():
            v = tt["seconds_from_throughput"]
            tt["lentis_sobol_speedup_from_throughput"] = v / base if (v and base) else None
        c["best_mitsuba"] = {v: best_sampler(tte, v) for v in VARIANTS}
        for best in c["best_mitsuba"].values():   # the same best sampler against lentis in double
            best["ratio_to_lentis_double"] = best["seconds"] / double if (best.get("seconds") and double) else None
        c["float_vs_double"] = float_vs_double(c, sm, speed["curve_spps"])


def float_vs_double(c: dict, sm: dict, spps) -> Optional[dict]:
    """lentis float against lentis double in this run: the same-round samples/s
    ratios, RMSE at equal spp (same seeds, so the same Sobol points) and time to
    the common target error; None without a float module."""
    fl = lentis_label("float", 2)
    if fl not in c["time_to_target"] or fl == DOUBLE_T2:
        return None
    rows = {(r["renderer"], r["spp"]): r for r in c["rows"]}
    tf, td = c["time_to_target"][fl], c["time_to_target"][DOUBLE_T2]
    return {"samples_per_second_ratio_t2": sm["ratio_float_vs_double_t2"]["median"],
            "samples_per_second_ratio_t1": sm["ratio_float_vs_double_t1"]["median"],
            "rmse_ratio_by_spp": {str(n): rows[fl, n]["rmse_corr"] / rows[DOUBLE_T2, n]["rmse_corr"]
                                  for n in spps if rows[DOUBLE_T2, n]["rmse_corr"] > 0},
            "spp_to_target": {"float": tf["spp"], "double": td["spp"]},
            "seconds_to_target": {"float": tf["seconds_from_throughput"], "double": td["seconds_from_throughput"]},
            "double_time_over_float_time": (td["seconds_from_throughput"] / tf["seconds_from_throughput"]
                                            if tf["seconds_from_throughput"] and td["seconds_from_throughput"]
                                            else None)}


def best_sampler(tte: dict, variant: str) -> dict:
    """Mitsuba's best sampler in ``variant``: shortest time to the target error (from
    throughput), and, named too, the one needing the fewest samples (equal-spp error)."""
    cand = {smp: tte[label(f"mitsuba_{variant}", smp)] for smp in MITSUBA_SAMPLERS}
    timed = {smp: tt["seconds_from_throughput"] for smp, tt in cand.items() if tt["seconds_from_throughput"]}
    counted = {smp: tt["spp"] for smp, tt in cand.items() if tt["spp"]}
    if not timed:
        return {"by_time": None, "by_spp": None, "ratio_to_lentis": None}
    by_time = min(timed, key=timed.get)
    return {"by_time": by_time, "by_spp": min(counted, key=counted.get), "seconds": timed[by_time],
            "spp": cand[by_time]["spp"], "ratio_to_lentis": cand[by_time]["lentis_sobol_speedup_from_throughput"],
            "ratio_to_lentis_curve": cand[by_time]["lentis_sobol_speedup"],
            "independent_ratio_to_lentis": cand["independent"]["lentis_sobol_speedup_from_throughput"]}


def cold_compile_seconds(name: str, size: tuple[int, int], spp: int) -> Optional[dict]:
    """First LLVM render in a fresh process with an empty Dr.Jit kernel cache (HOME redirected)."""
    code = (
        "import time, numpy as np, sys\n"
        "sys.path.insert(0, %r)\n"
        "from benchmarks import mitsuba_compare as m\n"
        "t0 = time.perf_counter(); s = m.mitsuba_scene(%r, %d, %d, 'llvm_ad_rgb', %d); t1 = time.perf_counter()\n"
        "a = m.render_mitsuba(s, 'llvm_ad_rgb', %d, 1)[1]\n"
        "b = m.render_mitsuba(s, 'llvm_ad_rgb', %d, 2)[1]\n"
        "print(t1 - t0, a, b)\n" % (str(ROOT), name, size[0], size[1], spp, spp, spp))
    with tempfile.TemporaryDirectory() as home:
        env = dict(os.environ, HOME=home)
        try:
            p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=600,
                               cwd=str(ROOT))
            load_s, first, second = (float(x) for x in p.stdout.split()[-3:])
        except Exception as exc:  # reported, not fatal
            return {"error": f"{type(exc).__name__}: {exc}"}
    return {"scene_load_s": load_s, "first_render_s": first, "second_render_s": second,
            "compile_estimate_s": first - second}


# --------------------------------------------------------------------------
# report
# --------------------------------------------------------------------------

# per-sample targets (issue 27: 1.0x llvm_ad_rgb for the AVX2 and AVX-512 modules, 1.5x the goal
# after it; 2/1 threads 1.85x; the 5x scalar_rgb one is older)
TARGETS = {"ratio_lentis_t2_vs_scalar": 5.0, "ratio_lentis_t2_vs_llvm": 1.0, "ratio_lentis_t2_vs_t1": 1.85}
EQUAL_ERROR_TARGET = 1.0   # Mitsuba llvm_ad_rgb (its best sampler) time to equal error / lentis's (issue 27)


def drjit_llvm_width() -> Optional[int]:
    """Float lanes per instruction in Dr.Jit's LLVM kernels on this CPU, read from the
    IR of a tiny kernel (a fresh process with Dr.Jit's trace log)."""
    code = ("import drjit as dr\ndr.set_log_level(dr.LogLevel.Trace)\n"
            "x = dr.llvm.Float(1, 2, 3) + 1\ndr.eval(x)\n")
    try:
        p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    except (OSError, subprocess.SubprocessError):
        return None
    import re
    m = re.search(r"<(\d+) x float>", p.stdout + p.stderr)
    return int(m.group(1)) if m else None


def machine_info() -> dict:
    mi = _mi()
    import drjit as dr
    cpu, flags = cpu_info()
    llvm = None
    try:
        for line in Path(f"/proc/{os.getpid()}/maps").read_text().splitlines():
            if "libLLVM" in line:
                llvm = line.split()[-1]
                break
    except OSError:
        pass
    build = getattr(lt, "build_info", None)
    return {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "cpu": cpu,
            "cpu_generation": cpu_generation(), "cpu_vector_flags": flags,
            "cores": nproc(), "platform": platform.platform(), "python": platform.python_version(),
            "lentis": getattr(lt, "__version__", None), "lentis_build": build() if callable(build) else None,
            "lentis_precisions": list(LENTIS_PRECISIONS), "lentis_headline_precision": HEADLINE_PRECISION,
            "lentis_auto_precision": {n: lt_precision.resolve(lentis_scene(n, 8, 6)) for n in SCENES},
            "mitsuba": mi.__version__, "drjit": dr.__version__, "drjit_threads": dr.thread_count(),
            "drjit_llvm_float_lanes": drjit_llvm_width(), "libllvm": llvm, "load_start": load()}


def _f(x, spec=".2f"):
    return "n/a" if x is None else format(x, spec)


def write_markdown(res: dict, path: Path) -> None:
    m = res["machine"]
    lanes = m.get("drjit_llvm_float_lanes")
    L = ["# lentis vs Mitsuba 3", "",
         f"Machine: {m['cpu']}{' (' + m['cpu_generation'] + ')' if m.get('cpu_generation') else ''}, {m['cores']} cores, vector extensions "
         f"{', '.join(m.get('cpu_vector_flags') or []) or 'unknown'} (Dr.Jit's LLVM kernels here use "
         f"{lanes or '?'} float32 lanes), {m['platform']}; Python {m['python']}, Mitsuba {m['mitsuba']} "
         f"(Dr.Jit {m['drjit']}, {m['drjit_threads']} threads, LLVM `{m['libllvm']}`)"
         + (f"; lentis build {m['lentis_build']}" if m.get("lentis_build") else "")
         + (f"; lentis precisions run: {', '.join(m['lentis_precisions'])} (headline "
            f"{m['lentis_headline_precision']}; \"auto\" resolves to "
            + ", ".join(f"{k} {v}" for k, v in m["lentis_auto_precision"].items()) + ")"
            if m.get("lentis_precisions") else "") + ". "
         f"Date {m['date']}. Load average at start {m['load_start']}, at end {res.get('load_end')}. "
         f"Mode: {'quick' if res['quick'] else 'full'}. Generated by `python -m benchmarks.mitsuba_compare`. "
         "Ratios are only taken within this one run.", ""]
    L += md_agreement(res["agreement"])
    if "speed" in res:
        L += (md_fair(res) + md_modules(res) + md_precision(res) + md_throughput(res) + md_curves(res["speed"])
              + why_missed(res))
    if res.get("notes"):
        L += ["## Notes", ""] + [f"- {n}" for n in res["notes"]] + [""]
    path.write_text("\n".join(L) + "\n")


def md_agreement(a: dict) -> list[str]:
    L = ["## Agreement of conventions", "",
         f"{a['size'][0]}x{a['size'][1]}, {a['spp']} spp, two seeds per renderer, Mitsuba sampler `independent`; "
         "lentis in the precision \"auto\" resolves each scene to ("
         + ", ".join(f"{n}: {p}" for n, p in a.get("lentis_precision", {}).items()) + "). "
         "`rms ratio` = RMS of mean(lentis) - mean(Mitsuba) over its prediction from the two renderers' own "
         f"seed-to-seed noise (1 = agreement within noise; pass < {PASS_RATIO} and |bias z| < {PASS_Z}).", "",
         "| scene | Mitsuba variant | mean lentis | mean Mitsuba | MAD L-L | MAD M-M | MAD L-M | MAD pred. | "
         "rms ratio | bias z | worst 8x8 block ratio | result |",
         "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for name, per in a["scenes"].items():
        for variant, st in per.items():
            L.append(f"| {name} | {variant} | {st['mean_lentis']:.5f} | {st['mean_mitsuba']:.5f} | "
                     f"{st['mad_lentis_lentis']:.2e} | {st['mad_mitsuba_mitsuba']:.2e} | {st['mad_lentis_mitsuba']:.2e} | "
                     f"{st['mad_predicted']:.2e} | {st['rms_ratio']:.3f} | {st['bias_z']:+.2f} | "
                     f"{_f(st['block_ratio_max'])} | {'agree' if st['agree'] else '**DIFFER**'} |")
    L += ["", "Power check: the rms ratio lentis would give with one convention deliberately broken "
          "(so a mismatch of that kind could not hide in the noise):", ""]
    for name, per in a["scenes"].items():
        pc = next(iter(per.values())).get("power_checks_rms_ratio")
        if pc:
            L.append(f"- {name}: " + ", ".join(f"{k} {v}" for k, v in pc.items()))
    return L + ["", "Images: `mitsuba_A.png`, `mitsuba_A2.png`, `mitsuba_B.png`: lentis | Mitsuba scalar_rgb | "
                "mean(lentis) - mean(Mitsuba) in units of its predicted noise (red: lentis brighter, blue: Mitsuba "
                "brighter, full scale 3 sigma; speckle without structure = agreement).", ""]


def _verdict(value: float, target: float) -> str:
    return "met" if value >= target else f"missed by {target / value:.2f}x"


def _per_scene(sm: dict, key: str) -> str:
    """A same-round ratio's median on every scene, "a / b"."""
    return " / ".join(f"{sm[n][key]['median']:.2f}x" for n in sm)


def headline(res: dict) -> str:
    """The README's headline sentences, from this run's numbers: every lentis
    figure names its precision, every Mitsuba one its sampler."""
    m, s = res["machine"], res["speed"]
    sm, cv = s["throughput"]["summary"], s["curves"]
    W, H = s["size"]
    head, ref = HEADLINE_PRECISION, REFERENCE_PRECISION
    best = {n: c["best_mitsuba"]["llvm_ad_rgb"] for n, c in cv.items()}
    ratios = lambda key: " / ".join(f"{_f(b.get(key))}x" for b in best.values())
    agree = "agree within noise" if res["agreement"]["all_agree"] else "do NOT all agree"
    gen = f" ({m['cpu_generation']})" if m.get("cpu_generation") else ""
    text = (f"Headline numbers (2 cores, one run on an {m['cpu']}{gen} with "
            f"{', '.join(m.get('cpu_vector_flags') or []) or 'unknown vector extensions'}): "
            f"lentis and Mitsuba {m['mitsuba']} render the same images (the three comparison scenes {agree}). "
            f"Per sample, on a glass sphere in a lat-long environment at {W}x{H} and {s['spp']} spp (pinhole / "
            f"thin lens), lentis in {head} (what `precision=\"auto\"` picks there; {_kernel_phrase(head)}) is "
            f"{_per_scene(sm, 'ratio_lentis_t2_vs_scalar')} Mitsuba's `scalar_rgb` and "
            f"{_per_scene(sm, 'ratio_lentis_t2_vs_llvm')} its {m.get('drjit_llvm_float_lanes') or 'SIMD'}-wide "
            "float32 `llvm_ad_rgb`, both with Mitsuba's `independent` sampler")
    if head != ref:
        text += (f" (lentis in {ref}, the reference precision, {_kernel_phrase(ref)}: "
                 f"{_per_scene(sm, 'ratio_lentis_double_t2_vs_scalar')} and "
                 f"{_per_scene(sm, 'ratio_lentis_double_t2_vs_llvm')})")
    text += ("; the other samplers' rates are in the report. To equal error against `llvm_ad_rgb` with its best "
             "sampler per scene (the fastest to the target RMSE among " + ", ".join(MITSUBA_SAMPLERS) + "): "
             + ", ".join(f"`{b['by_time']}` on {n}" for n, b in best.items())
             + f", Mitsuba needs {ratios('ratio_to_lentis')} lentis {head}'s time"
             + (f" and {ratios('ratio_to_lentis_double')} lentis {ref}'s" if head != ref else "")
             + f" (below 1: Mitsuba is the faster; with `independent` alone {ratios('independent_ratio_to_lentis')} "
             f"lentis {head}'s).")
    fvd = [c.get("float_vs_double") for c in cv.values()]
    if all(fvd):
        err = [x for d in fvd for x in d["rmse_ratio_by_spp"].values()]
        text += (" lentis in float renders " + " / ".join(f"{d['samples_per_second_ratio_t2']:.2f}x" for d in fvd)
                 + " the samples/s of lentis in double (2 threads, same rounds), with RMSE float / double "
                 f"{min(err):.3f}-{max(err):.3f} at equal spp and seed, so double needs "
                 + " / ".join(f"{_f(d['double_time_over_float_time'])}x" for d in fvd)
                 + " float's time to the target error.")
    return text


def md_fair(res: dict) -> list[str]:
    """The headline: time to equal error against Mitsuba's best sampler per scene."""
    s = res["speed"]
    head, ref = HEADLINE_PRECISION, REFERENCE_PRECISION
    L = ["## Time to equal error against Mitsuba's best sampler", "", headline(res), "",
         "Mitsuba ran with each of its samplers (" + ", ".join(f"`{x}`" for x in MITSUBA_SAMPLERS) + "), each at "
         "the sample counts nearest " + "/".join(str(n) for n in s["curve_spps"]) + " that it takes without "
         "rounding (" + "; ".join(f"{smp} " + "/".join(str(n) for n in ns) for smp, ns in s["samplers_spp"].items()
                                  if ns != s["curve_spps"]) + "; the others exactly). Per scene and variant the best "
         "sampler is the one with the shortest time to the common target RMSE (spp to target x pixels / that "
         "sampler's own median samples/s); `fewest spp` names the one with the lowest error at equal spp. "
         f"The ratio is Mitsuba's time over lentis's (Owen-scrambled Sobol, 2 threads), lentis in {head} and, "
         f"in its own column, in {ref}: above 1 lentis is faster.", "",
         "| scene | target RMSE | Mitsuba variant | best sampler (time) | fewest spp | Mitsuba spp / s to target | "
         f"lentis {head} spp / s to target | Mitsuba / lentis {head} (target {EQUAL_ERROR_TARGET:g} for llvm) | "
         f"Mitsuba / lentis {ref} | Mitsuba `independent` / lentis {head} |", "|---|" + "---|" * 9]
    for name, c in s["curves"].items():
        lt_ = c["time_to_target"][HEAD_T2]
        for v, best in c["best_mitsuba"].items():
            r = best["ratio_to_lentis"]
            verdict = "" if v != "llvm_ad_rgb" or r is None else f" ({_verdict(r, EQUAL_ERROR_TARGET)})"
            L.append(f"| {name} | {c['target_rmse']:.2e} | {v} | `{best['by_time']}` | `{best['by_spp']}` | "
                     f"{_f(best.get('spp'), '.1f')} / {_f(best.get('seconds'), '.3f')} | "
                     f"{_f(lt_['spp'], '.1f')} / {_f(lt_['seconds_from_throughput'], '.3f')} | "
                     f"{_f(r)}{verdict} | {_f(best.get('ratio_to_lentis_double'))} | "
                     f"{_f(best['independent_ratio_to_lentis'])} |")
    return L + [""]


def md_precision(res: dict) -> list[str]:
    """lentis in float against lentis in double, from this run's rounds and curves."""
    s = res["speed"]
    L = ["## Float against double", ""]
    if "float" not in LENTIS_PRECISIONS:
        return L + ["Not measured: this build has no float kernel modules (lentis._native.precisions_built()), "
                    "so every lentis number here is double precision. Mitsuba's variants compute in float32.", ""]
    spps = "/".join(str(n) for n in s["curve_spps"])
    L += [f"lentis in float ({_kernel_phrase('float')}) against lentis in double ({_kernel_phrase('double')}) "
          f"in this run, {s['size'][0]}x{s['size'][1]}: samples/s are medians over the {s['rounds']} interleaved "
          "rounds above, with the median of the same-round float / double ratios; RMSE against the common double "
          "reference at equal spp, both precisions at the same seed (the same Sobol points, so the ratio isolates "
          "the arithmetic: 1 = float no noisier); time to the common target RMSE = spp to target x pixels / median "
          "samples/s (2 threads). Mitsuba's variants compute in float32. `python -m benchmarks.precision` "
          "measures the same, with an agreement test, on the bundled scenes too.", "",
          f"| scene | float 2 thr | double 2 thr | float / double 2 thr | float 1 thr | double 1 thr | "
          f"float / double 1 thr | RMSE float / double at {spps} spp | spp to target float / double | "
          "time to target float / double | double time / float time |", "|---|" + "---:|" * 10]
    fl2, fl1 = lentis_label("float", 2), lentis_label("float", 1)
    for name, c in s["curves"].items():
        d, sm = c.get("float_vs_double"), s["throughput"]["summary"][name]
        if not d:
            continue
        rate = lambda lab: f"{sm[lab]['median'] / 1e6:.2f} M/s"
        L.append(f"| {name} | {rate(fl2)} | {rate(DOUBLE_T2)} | {d['samples_per_second_ratio_t2']:.2f} | "
                 f"{rate(fl1)} | {rate(DOUBLE_T1)} | {d['samples_per_second_ratio_t1']:.2f} | "
                 + " / ".join(f"{x:.3f}" for x in d["rmse_ratio_by_spp"].values()) + " | "
                 f"{_f(d['spp_to_target']['float'], '.1f')} / {_f(d['spp_to_target']['double'], '.1f')} | "
                 f"{_f(d['seconds_to_target']['float'], '.3f')} / {_f(d['seconds_to_target']['double'], '.3f')} s | "
                 f"{_f(d['double_time_over_float_time'])} |")
    return L + [""]


def md_throughput(res: dict) -> list[str]:
    s, m = res["speed"], res["machine"]
    W, H = s["size"]
    sm_all = s["throughput"]["summary"]
    L = ["## Samples per second", "",
         f"{W}x{H}, {s['spp']} spp per render (each Mitsuba sampler at its nearest count), {s['rounds']} interleaved "
         "rounds (order reversed every other round); median over rounds; ratios are medians of same-round ratios. "
         f"Mitsuba: {m['drjit_threads']} threads; LLVM: JIT warm-up excluded; spp per `mi.render` call chosen as "
         "the fastest of the candidates for `independent`, one call for the stratifying samplers. The per-sample "
         "comparison is against Mitsuba's `independent` sampler (the other samplers' rates: the table below); "
         f"lentis here is its headline precision, {HEADLINE_PRECISION} (lentis in double: \"Float against "
         "double\" above).", "",
         f"| scene | lentis {HEADLINE_PRECISION} 2 thr | lentis {HEADLINE_PRECISION} 1 thr | Mitsuba scalar_rgb | "
         "Mitsuba llvm_ad_rgb | "
         "lentis/scalar (target {:g}) | lentis/llvm (target {:g}) | 2 thr/1 thr (target {:g}) |".format(*TARGETS.values()),
         "|---|---|---|---|---|---|---|---|"]
    for name, sm in sm_all.items():
        cells = [f"{sm[r]['median'] / 1e6:.2f} M/s" for r in PER_SAMPLE]
        rat = [f"{sm[k]['median']:.2f} ({_verdict(sm[k]['median'], t)})" for k, t in TARGETS.items()]
        L.append(f"| {name} | " + " | ".join(cells + rat) + " |")
    L += ["", "The same renders per CPU-second of this process (user + system time of all its threads, "
          "getrusage), which other work on the machine disturbs much less than wall time; in brackets the "
          "cores the renderer actually got (CPU time / wall time):", "",
          f"| scene | lentis {HEADLINE_PRECISION} 2 thr | lentis {HEADLINE_PRECISION} 1 thr | Mitsuba scalar_rgb | "
          "Mitsuba llvm_ad_rgb | lentis/scalar | lentis/llvm | 2 thr/1 thr |", "|---|---|---|---|---|---|---|---|"]
    for name, sm in sm_all.items():
        cells = [f"{_f(sm[r]['per_cpu_second_median'] / 1e6 if sm[r]['per_cpu_second_median'] else None)} M/s "
                 f"({sm[r]['cores_used_median']:.2f})" for r in PER_SAMPLE]
        L.append(f"| {name} | " + " | ".join(cells + [f"{sm[k + '_per_cpu_second']['median']:.2f}" for k in TARGETS])
                 + " |")
    L += ["", "Mitsuba per sampler, M samples/s (spp per render):", "",
          "| scene | variant | " + " | ".join(MITSUBA_SAMPLERS) + " |", "|---|---|" + "---|" * len(MITSUBA_SAMPLERS)]
    for name, sm in sm_all.items():
        for v in VARIANTS:
            L.append(f"| {name} | {v} | " + " | ".join(
                f"{sm[label('mitsuba_' + v, smp)]['median'] / 1e6:.2f} ({sm[label('mitsuba_' + v, smp)]['spp']})"
                for smp in MITSUBA_SAMPLERS) + " |")
    return L + [""] + md_scaling_and_jit(s)


def md_modules(res: dict) -> list[str]:
    """Every kernel module this CPU runs, in both precisions, against llvm_ad_rgb:
    per sample (same rounds) and to equal error (its best sampler; the modules
    of a precision render the same image within noise, so the spp to the
    target is taken from the precision's curve and only the samples/s
    differ)."""
    s = res["speed"]
    W, H = s["size"]
    L = ["## Every kernel module", "",
         "Each kernel module this CPU runs (lentis._native.runnable: the chosen one first), in each precision, "
         "in the same interleaved rounds as above. Per sample: the median of same-round ratios of its samples/s "
         "(2 threads) over Mitsuba `llvm_ad_rgb` with `independent` (target "
         f"{TARGETS['ratio_lentis_t2_vs_llvm']:g}, the goal after it 1.5). To equal error: Mitsuba `llvm_ad_rgb` "
         "with its best sampler, its time to the target RMSE over the module's (the precision's spp to target "
         f"x pixels / the module's median samples/s; target {EQUAL_ERROR_TARGET:g}). Above 1 lentis is faster.",
         "", "| scene | module | traced as | samples/s 2 thr | per sample / llvm | to equal error / llvm best | "
         "2 thr / 1 thr (target 1.85) |", "|---|---|---|---:|---:|---:|---:|"]
    for name, sm in s["throughput"]["summary"].items():
        c = s["curves"][name]
        best = c["best_mitsuba"]["llvm_ad_rgb"]
        for isa in MODULE_ISAS:
            for p in LENTIS_PRECISIONS:
                if isa not in _native.runnable(p):
                    continue
                mod = _native.load(isa, p)
                rate = sm[module_label(isa, p, 2)]["median"]
                spp = c["time_to_target"][lentis_label(p, 2)]["spp"]
                eq = best["seconds"] / (spp * W * H / rate) if (best.get("seconds") and spp) else None
                per, sc = sm[f"ratio_{isa}_{p}_t2_vs_llvm"]["median"], sm[f"ratio_{isa}_{p}_t2_vs_t1"]["median"]
                L.append(f"| {name} | `{mod.__name__.rsplit('.', 1)[-1]}` | "
                         f"{'packets of ' + str(mod.LANES) if mod.PACKETS else 'one path at a time'} | "
                         f"{rate / 1e6:.2f} M/s | {per:.2f} ({_verdict(per, TARGETS['ratio_lentis_t2_vs_llvm'])}) | "
                         f"{_f(eq)}{'' if eq is None else ' (' + _verdict(eq, EQUAL_ERROR_TARGET) + ')'} | "
                         f"{sc:.2f} ({_verdict(sc, 1.85)}) |")
    return L + [""]


def md_scaling_and_jit(s: dict) -> list[str]:
    L = []
    for name, sm in s["throughput"]["summary"].items():
        got = sm[HEAD_T2]["cores_used_median"]
        L += [f"{name}: lentis ({HEADLINE_PRECISION}) with 2 threads got {got:.2f} cores (median); its 2/1-thread "
              "wall ratio "
              f"{sm['ratio_lentis_t2_vs_t1']['median']:.2f} is bounded by that, and CPU time per sample with 2 "
              f"threads is {1 / sm['ratio_lentis_t2_vs_t1_per_cpu_second']['median']:.2f}x that with 1."
              + (" Other work held a core: the scaling figure is the machine's, not lentis's." if got < 1.8 else ""), ""]
    loads = [r["load_before"][0] for r in s["throughput"]["rows"] if r["load_before"]]
    if loads:
        L += [f"1-minute load average during the timing rounds: {min(loads):.2f} .. {max(loads):.2f} "
              "(2 cores; this benchmark's own threads count in it, so ~1-2 is a quiet machine; the cores each "
              "renderer actually got are in brackets above).", ""]
    L += ["LLVM variant, JIT: first render per sampler and spp per call (compiling; a warm disk cache possible): "
          + "; ".join(f"{name}: " + ", ".join(f"{smp} " + "/".join(f"{k} spp {v:.2f} s" for k, v in d.items())
                                              for smp, d in per.items())
                      + f"; `independent` split choice {s['llvm_split'][name]['seconds_by_spp_per_call']}"
                      for name, per in s["llvm_first_render_s"].items()), ""]
    if s.get("cold_compile"):
        L += ["Cold kernel cache (fresh process, empty `~/.drjit`, sampler `independent`): " + "; ".join(
            f"{k}: " + (v["error"] if "error" in v else
                        f"scene load {v['scene_load_s']:.2f} s, first render {v['first_render_s']:.2f} s, "
                        f"second {v['second_render_s']:.2f} s (compile ~{v['compile_estimate_s']:.2f} s)")
            for k, v in s["cold_compile"].items()), ""]
    return L


def plot_curves(speed: dict, path: Path) -> bool:
    """RMSE against time (spp x pixels / median samples/s) per renderer, one panel per scene."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    W, H = speed["size"]
    fig, axes = plt.subplots(1, len(speed["curves"]), figsize=(6 * len(speed["curves"]), 4.2), squeeze=False)
    for ax, (name, c) in zip(axes[0], speed["curves"].items()):
        sm = speed["throughput"]["summary"][name]
        for lab in c["time_to_target"]:
            if "scalar_rgb" in lab and not lab.endswith("independent"):
                continue   # scalar_rgb: only its independent sampler, to keep the plot readable
            rows = [r for r in c["rows"] if r["renderer"] == lab]
            sps = sm[rate_label(lab)]["median"]
            ax.loglog([r["spp"] * W * H / sps for r in rows], [r["rmse_corr"] for r in rows],
                      marker="o" if lab.startswith("lentis") else ".", lw=2 if lab.startswith("lentis") else 1,
                      label=lab.replace("mitsuba_", "").replace("_ad_rgb", ""))
        ax.axhline(c["target_rmse"], color="k", ls=":", lw=0.8)
        ax.set(title=f"{name}: RMSE vs time (spp x pixels / samples per s)", xlabel="seconds",
               ylabel="RMSE vs reference")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def md_curves(s: dict) -> list[str]:
    L = ["## Error versus time", "",
         "RMSE against a common converged reference (lentis Sobol in double, 2 independent halves; its own error "
         "is subtracted in quadrature), per spp (a cell names the count a Mitsuba sampler really used where it "
         "differs from the column's); spp and time to the common target RMSE interpolated in log-log "
         "(extrapolated where flagged). `time (curve)` interpolates the curve renders' own wall times; "
         "`time (spp x throughput)` is spp-to-target x pixels / that renderer's interleaved median samples/s "
         "above (lentis random taken at the sobol throughput of its precision), less exposed to other load. "
         f"A ratio > 1 in the `/ lentis {HEADLINE_PRECISION} sobol` columns means that renderer needs longer than "
         f"lentis in {HEADLINE_PRECISION} (`{HEAD_T2}`); every lentis renderer here rendered the same seed.", ""]
    if s.get("plot"):
        L += [f"Plot: `{s['plot']}` (RMSE against spp x pixels / median samples/s, lentis and every `llvm_ad_rgb` "
              "sampler; `scalar_rgb` with `independent` only; the dotted line is the target RMSE).", ""]
    for name, c in s["curves"].items():
        L += [f"### {name}", "",
              f"Reference {c['reference']['spp']} spp ({_f(c['reference']['seconds'], '.0f')} s), its RMSE "
              f"~{c['reference']['rmse_estimate']:.2e}; target RMSE {c['target_rmse']:.3e} "
              f"({100 * c['target_relative_rmse']:.2f} % of the mean).", "",
              "| renderer | " + " | ".join(f"{spp} spp: s / RMSE" for spp in s["curve_spps"]) +
              f" | log-log slope | spp to target | time to target (curve) | time / lentis {HEADLINE_PRECISION} "
              f"sobol (curve) | time to target (spp x throughput) | time / lentis {HEADLINE_PRECISION} sobol "
              "(throughput) |",
              "|---|" + "---|" * (len(s["curve_spps"]) + 6)]
        for lab, tt in c["time_to_target"].items():
            cells = []
            for spp in s["curve_spps"]:
                r = next(x for x in c["rows"] if x["renderer"] == lab and x.get("spp_requested", x["spp"]) == spp)
                cells.append((f"({r['spp']}) " if r["spp"] != spp else "") + f"{r['seconds']:.2f} / {r['rmse_corr']:.2e}")
            L.append(f"| {lab} | " + " | ".join(cells) + f" | {c['loglog_slope'][lab]:.2f} | "
                     f"{_f(tt['spp'], '.1f')} | {_f(tt['seconds'], '.3f')} s ({tt['how']}) | "
                     f"{_f(tt['lentis_sobol_speedup'])} | {_f(tt.get('seconds_from_throughput'), '.3f')} s | "
                     f"{_f(tt.get('lentis_sobol_speedup_from_throughput'))} |")
        L.append("")
    return L


def _why_table(sm_all: dict) -> list[str]:
    """ns per sample per core of lentis (each precision) and Mitsuba, and the vectorisation gains."""
    precs = LENTIS_PRECISIONS
    L = ["| scene | " + " | ".join(f"lentis {p} ns per sample per core" for p in precs)
         + " | Mitsuba scalar_rgb | Mitsuba llvm_ad_rgb | llvm / scalar (Mitsuba's own vectorisation gain) | "
         f"lentis {HEADLINE_PRECISION} / scalar | lentis {HEADLINE_PRECISION} / llvm needs lentis / scalar of |",
         "|---|" + "---|" * (len(precs) + 5)]
    for name, sm in sm_all.items():
        sc, ll = sm[SCALAR_I]["median"], sm[LLVM_I]["median"]
        ns = [1e9 / sm[lentis_label(p, 1)]["median"] for p in precs] + [2e9 / sc, 2e9 / ll]
        # per core: Mitsuba ran on 2 threads, lentis_*_t1 on 1
        L.append(f"| {name} | " + " | ".join(f"{x:.0f}" for x in ns) + f" | {ll / sc:.2f} | "
                 f"{sm['ratio_lentis_t2_vs_scalar']['median']:.2f} | {TARGETS['ratio_lentis_t2_vs_llvm'] * ll / sc:.2f} |")
    return L


def _why_equal_error(curves: dict) -> list[str]:
    """The time-to-equal-error point of why_missed: which lentis precision, which Mitsuba sampler."""
    head, ref = HEADLINE_PRECISION, REFERENCE_PRECISION
    tte, counts = [], []
    for name, c in curves.items():
        b = c["best_mitsuba"]["llvm_ad_rgb"]
        if b["ratio_to_lentis"]:
            tte.append(f"{name} {b['ratio_to_lentis']:.2f}x with `{b['by_time']}` "
                       f"({_f(b['independent_ratio_to_lentis'])}x with `independent`"
                       + (f"; {_f(b.get('ratio_to_lentis_double'))}x lentis {ref}'s with `{b['by_time']}`)"
                          if head != ref else ")"))
            few = c["time_to_target"][label("mitsuba_llvm_ad_rgb", b["by_spp"])]["spp"]
            mine = c["time_to_target"][HEAD_T2]["spp"]
            counts.append(f"{name}: lentis {head} {_f(mine, '.1f')}, Mitsuba `{b['by_spp']}` {_f(few, '.1f')}"
                          + (f", ratio {few / mine:.2f}" if few and mine else ""))
    if not tte:
        return []
    return [f"- **Time to equal error** (what a user waits for; target: Mitsuba `llvm_ad_rgb` with its best "
            f"sampler needs >= {EQUAL_ERROR_TARGET:g}x lentis {head}'s time): Mitsuba needs " + ", ".join(tte)
            + f" lentis {head}'s time; below 1 Mitsuba is the faster. Samples per pixel to the target error ("
            + "; ".join(counts) + "). The equal-error ratio is the product of Mitsuba's spp to target over "
            "lentis's and lentis's samples/s over Mitsuba's: where Mitsuba's stratifying samplers need about "
            "as many samples as lentis's Sobol sampler, it is close to the per-sample ratio, which the first "
            "point explains."]


def why_missed(res: dict) -> list[str]:
    """The 'by how much and why' of every missed speed target, from this run's numbers."""
    sm_all = res["speed"]["throughput"]["summary"]
    curves = res["speed"]["curves"]
    lanes = res["machine"].get("drjit_llvm_float_lanes") or "several"
    head, ref = HEADLINE_PRECISION, REFERENCE_PRECISION
    L = ["## Why a target is missed", "",
         f"The targets are for lentis in {head} (its headline precision) against Mitsuba with its `independent` "
         "sampler (per sample) and with its best sampler (equal error).", ""]
    missed = [(name, key) for name, sm in sm_all.items() for key, tgt in TARGETS.items() if sm[key]["median"] < tgt]
    missed += [(name, "equal_error") for name, c in curves.items()
               if (c["best_mitsuba"]["llvm_ad_rgb"]["ratio_to_lentis"] or 0) < EQUAL_ERROR_TARGET]
    if not missed:
        return L + ["Every target is met in this run.", ""]
    L += _why_table(sm_all)
    L += ["",
          f"- **Against `llvm_ad_rgb`**: Dr.Jit compiles Mitsuba's path integrator into one {lanes}-wide float32 "
          "kernel for this CPU's widest vectors; the column `llvm / scalar` is what that vectorisation buys "
          f"Mitsuba's own integrator on this machine. lentis ran in {head} ({_kernel_phrase(head)})"
          + (f" and in {ref} ({_kernel_phrase(ref)})" if head != ref else "") + ", so per sample it is compared "
          f"with a renderer whose inner loop does {lanes} float32 samples per instruction through the whole path; "
          "lentis's packets put the camera rays, samples, closest hits, every vertex's events and the "
          "environment lookups in vector lanes, with each lane's media stack, textures and the queries lanes "
          "cannot answer together (the object tree, blobs) lane by lane (cpp/packet.hpp).",
          f"- **Against `scalar_rgb`**, lentis in {head} is faster per sample by the `lentis / scalar` column "
          "(against Mitsuba's float32; lentis in double: the \"Float against double\" table). The packet tracer's "
          "profile on A (perf, AVX2 float module, packets of 8, 1 thread, 320x240, 256 spp, AMD EPYC Zen 3, "
          "2026-12-22, shares of the process's samples): the packet loop 37 % (inlined: the closest hits and "
          "their fill in lanes, each lane's classification of its vertex and its media, the specular vertex "
          "in lanes, the escapes), flat, no line over 3 % of it; the Sobol samples 16 % (vectorised by the "
          "compiler: a chain of dependent integer operations a value, the table lookups as lane inserts); "
          "the per-pixel loop 4.5 %; the vector sphere test 3.7 %; escapes through advance() 3.3 %; the media "
          "stack 2.8 %; the environment's atan2 2.7 %. What is left is per-lane scalar work between the vector "
          "stages: paths kept in structure-of-arrays lanes from the camera to the escape (media included) and "
          "the regeneration of finished lanes are the next steps."]
    return L + _why_equal_error(curves) + [""]


NOTES = [
    "LLVM variant on Debian 12: the distribution's libLLVM 14 and 15 abort at the first kernel with "
    "'LLVM ERROR: Cannot select: fminimum'; `apt-get install libllvm19` (bookworm, 1:19.1.7) fixes it and "
    "Dr.Jit finds /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 by itself (no DRJIT_LIBLLVM_PATH needed; where it "
    "does not, DRJIT_LIBLLVM_PATH names the library file).",
    "Precision: lentis ran in float (its headline precision, what Scene(precision='auto') resolves to on A "
    "and A2) and in double (the reference precision), each timed and on the error curves; the agreement part "
    "renders lentis as 'auto' resolves each scene; the common reference is rendered in double. Mitsuba's "
    "variants here are float32.",
    "Path length for A/A2: max_depth 32 set on both (lentis Scene.max_depth, whose default is larger, and Mitsuba's "
    "path max_depth count path segments the same way; inside a sphere there is no total internal reflection, so "
    "the paths cut at 32 carry a negligible share), Mitsuba "
    "rr_depth 32 (no roulette, like lentis on a clear dielectric). The 1/eta^2 radiance scaling Mitsuba applies "
    "on refraction cancels on every camera path that leaves the sphere again.",
    "Scene B uses Mitsuba's `direct` integrator (emitter_samples 1, bsdf_samples 0): with a single point light "
    "it is deterministic apart from the pixel jitter, like lentis's local shading.",
]


def speed_part(cfg: dict, cache: Path, out: Path) -> dict:
    """Throughput rounds, error curves and JIT timings on scenes A and A2."""
    size, spp = cfg["speed_size"], cfg["speed_spp"]
    benches = [Bench(n, size) for n in ("A", "A2")]
    speed: dict[str, Any] = {"size": list(size), "spp": spp, "rounds": cfg["rounds"],
                             "curve_spps": list(cfg["curve_spps"]), "llvm_split": {}, "llvm_first_render_s": {},
                             "samplers_spp": {smp: [fitted_spp(smp, n) for n in cfg["curve_spps"]]
                                              for smp in MITSUBA_SAMPLERS}}
    print("llvm warm-up and spp-per-call choice:")
    for b in benches:
        speed["llvm_split"][b.name] = b.choose_llvm_split(spp)
        print(f"  {b.name}: {speed['llvm_split'][b.name]}")
    print("throughput:")
    speed["throughput"] = throughput(benches, spp, cfg["rounds"])
    print("error vs time:")
    speed["curves"] = error_curves(benches, cfg["curve_spps"], cfg["ref_spp"], cache)
    for b in benches:
        speed["llvm_first_render_s"][b.name] = {smp: {str(k): v for k, v in d.items()}
                                                for smp, d in b.llvm_first.items()}
    if cfg["cold_compile"]:
        print("cold JIT compile:")
        speed["cold_compile"] = {n: cold_compile_seconds(n, size, spp) for n in ("A", "A2")}
        print(f"  {speed['cold_compile']}")
    add_throughput_times(speed)
    if plot_curves(speed, out / "mitsuba_curves.png"):
        speed["plot"] = "mitsuba_curves.png"
    for name, c in speed["curves"].items():
        print(f"  best Mitsuba sampler {name}: {c['best_mitsuba']}")
    return speed


def _kernel_phrase(precision: str = HEADLINE_PRECISION) -> str:
    """How lentis traced A and A2 in ``precision``: its module and kernel
    (a packet is the module's vector of lanes, cpp/simd.hpp)."""
    mod = _native.core_for(blobs=False, precision=precision)
    if mod.PACKETS:
        return f"module `{mod.__name__.rsplit('.', 1)[-1]}`, {mod.LANES} paths a packet"
    return f"module `{mod.__name__.rsplit('.', 1)[-1]}`, one path at a time"


def main(argv: Optional[list[str]] = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="small sizes and spp; output to a temp dir")
    ap.add_argument("--agreement-only", action="store_true")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default benchmarks/results)")
    args = ap.parse_args(argv)
    if not have_mitsuba():
        print("mitsuba_compare: mitsuba is not installed (pip install mitsuba); skipping.")
        return 0
    cfg = QUICK if args.quick else FULL
    out = args.out or (Path(tempfile.gettempdir()) / "lentis-mitsuba-quick" if args.quick else OUT)
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(tempfile.gettempdir()) / "lentis-mitsuba-cache"
    res: dict[str, Any] = {"quick": args.quick, "config": {k: list(v) if isinstance(v, tuple) else v
                                                           for k, v in cfg.items()}}
    res["machine"] = machine_info()
    print(f"machine: {res['machine']}")
    print("agreement:")
    res["agreement"] = agreement(cfg["agree_size"], cfg["agree_spp"], png_dir=out)
    res["machine"]["libllvm"] = machine_info()["libllvm"]
    if not args.agreement_only:
        res["speed"] = speed_part(cfg, cache, out)
    res["load_end"] = load()
    res["notes"] = NOTES
    (out / "mitsuba.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    write_markdown(res, out / "mitsuba.md")
    print(f"wrote {out / 'mitsuba.json'} and {out / 'mitsuba.md'}")
    return 0 if res["agreement"]["all_agree"] else 1


if __name__ == "__main__":
    sys.exit(main())
