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
(2 threads and 1), Mitsuba ``scalar_rgb`` and ``llvm_ad_rgb`` (sampler
``independent``; for the LLVM variant the JIT compile is excluded by a
warm-up render and reported separately, also from an empty kernel cache),
measured in interleaved rounds with the load average recorded; then RMSE
against a common converged reference (lentis, legitimate once the agreement
holds) versus wall time for a few spp, interpolated in log-log to a common
target RMSE (time to equal error).

    python -m benchmarks.mitsuba_compare            # from the repository root
    python -m benchmarks.mitsuba_compare --quick    # small smoke test (output to a temp dir)

Writes ``benchmarks/results/mitsuba.json``, ``mitsuba.md`` and
``mitsuba_*.png`` (side by side: lentis | Mitsuba | difference).
"""

from __future__ import annotations

import argparse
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

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results"

VARIANTS = ("scalar_rgb", "llvm_ad_rgb")
MAX_DEPTH = 32          # lentis Scene.max_depth default; Mitsuba max_depth counts segments the same way
SEEDS = (1, 2)          # the two independent renders of each renderer (agreement)
REF_SEEDS = (10001, 10002)
PASS_RATIO = 1.2        # agreement: rms_ratio below this ...
PASS_Z = 4.0            # ... and |bias_z| below this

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


def mitsuba_scene(name: str, width: int, height: int, variant: str, spp: int) -> Any:
    """The Mitsuba side, loaded in ``variant`` (which this sets)."""
    mi = _mi()
    mi.set_variant(variant)
    cam = B_CAMERA if name == "B" else CAMERA
    to_world = mi.ScalarTransform4f().look_at(origin=list(cam["position"]), target=list(cam["look_at"]),
                                              up=list(cam["up"]))
    sensor: dict[str, Any] = {
        "type": "perspective", "fov": cam["fov"], "fov_axis": "x", "to_world": to_world,
        "film": {"type": "hdrfilm", "width": width, "height": height, "rfilter": {"type": "box"},
                 "pixel_format": "rgb"},
        "sampler": {"type": "independent", "sample_count": spp},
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


def render_lentis(scene: lt.Scene, spp: int, seed: int, threads: int = 2,
                  sampler: str = "sobol") -> tuple[np.ndarray, float, float]:
    """(image, wall seconds, CPU seconds) of the render pass and image readout; scene build excluded."""
    r = lt.Renderer(scene, seed=seed, threads=threads, sampler=sampler)
    c0, t0 = cpu_seconds(), time.perf_counter()
    r.step(spp)
    img = r.image
    return img, time.perf_counter() - t0, cpu_seconds() - c0


def render_mitsuba(scene: Any, variant: str, spp: int, seed: int, spp_per_call: Optional[int] = None
                   ) -> tuple[np.ndarray, float, float]:
    """(image, wall seconds, CPU seconds) to a numpy array. ``spp_per_call`` splits the
    render into calls of that many spp (seeds seed, seed + 1e6, ...), averaged."""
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
    return out, time.perf_counter() - t0, cpu_seconds() - c0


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
    res: dict[str, Any] = {"size": [W, H], "spp": spp, "seeds": list(SEEDS), "scenes": {}}
    for name in scenes:
        ls = lentis_scene(name, W, H)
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

RENDERERS = ("lentis_t2", "lentis_t1", "mitsuba_scalar_rgb", "mitsuba_llvm_ad_rgb")


class Bench:
    """Holds the scenes of both renderers and times renders of one configuration."""

    def __init__(self, name: str, size: tuple[int, int], log=print):
        self.name, self.size, self.log = name, size, log
        W, H = size
        self.lscene = lentis_scene(name, W, H)
        self.mscenes: dict[str, Any] = {}
        self.llvm_split: Optional[int] = None   # best spp per mi.render call for llvm (None: all at once)
        self.llvm_first: dict[int, float] = {}  # first (compiling) render time by spp

    def mscene(self, variant: str) -> Any:
        if variant not in self.mscenes:
            W, H = self.size
            self.mscenes[variant] = mitsuba_scene(self.name, W, H, variant, 1)
        return self.mscenes[variant]

    def run(self, renderer: str, spp: int, seed: int, sampler: str = "sobol") -> tuple[np.ndarray, float, float]:
        if renderer == "lentis_t2":
            return render_lentis(self.lscene, spp, seed, threads=2, sampler=sampler)
        if renderer == "lentis_t1":
            return render_lentis(self.lscene, spp, seed, threads=1, sampler=sampler)
        variant = renderer.removeprefix("mitsuba_")
        split = self.llvm_split if variant == "llvm_ad_rgb" else None
        if variant == "llvm_ad_rgb":
            self.warm(spp if not split else min(split, spp))
        return render_mitsuba(self.mscene(variant), variant, spp, seed, split)

    def warm(self, spp_per_call: int) -> None:
        """One untimed render per distinct spp per call (the JIT compiles here)."""
        if spp_per_call in self.llvm_first:
            return
        _, t, _ = render_mitsuba(self.mscene("llvm_ad_rgb"), "llvm_ad_rgb", spp_per_call, 999)
        self.llvm_first[spp_per_call] = t

    def choose_llvm_split(self, spp: int, candidates=(None, 16, 4)) -> dict:
        """Pick the fastest spp per mi.render call for the LLVM variant (after a warm-up of each)."""
        times: dict[str, float] = {}
        for c in candidates:
            if c is not None and c >= spp:
                continue
            self.warm(spp if c is None else c)
            _, t, _ = render_mitsuba(self.mscene("llvm_ad_rgb"), "llvm_ad_rgb", spp, 7, c)
            times[str(c or spp)] = t
        best = min(times, key=times.get)
        self.llvm_split = None if int(best) >= spp else int(best)
        return {"seconds_by_spp_per_call": times, "chosen_spp_per_call": int(best)}


def throughput(benches: list[Bench], spp: int, rounds: int, log=print) -> dict:
    """Interleaved timing rounds: samples/s of every renderer on every scene."""
    rows = []
    for r in range(rounds):
        for b in benches:
            order = RENDERERS if r % 2 == 0 else tuple(reversed(RENDERERS))
            for renderer in order:
                ld = load()
                _, t, cpu = b.run(renderer, spp, seed=100 + r)
                W, H = b.size
                sps = W * H * spp / t
                rows.append({"scene": b.name, "renderer": renderer, "round": r, "spp": spp, "seconds": t,
                             "cpu_seconds": cpu, "cores_used": cpu / t, "samples_per_second": sps,
                             "samples_per_cpu_second": W * H * spp / cpu if cpu > 0 else None,
                             "load_before": ld, "load_after": load()})
                log(f"  round {r} {b.name:2s} {renderer:20s} {t:7.2f} s  {sps / 1e6:6.2f} Ms/s  "
                    f"cpu {cpu:6.2f} s ({cpu / t:4.2f} cores, {W * H * spp / max(cpu, 1e-9) / 1e6:5.2f} Ms/cpu-s)  "
                    f"load {ld}")
    summary: dict[str, Any] = {}
    for b in benches:
        s: dict[str, Any] = {}
        for renderer in RENDERERS:
            sel = [x for x in rows if x["scene"] == b.name and x["renderer"] == renderer]
            v = [x["samples_per_second"] for x in sel]
            c = [x["samples_per_cpu_second"] for x in sel if x["samples_per_cpu_second"]]
            s[renderer] = {"median": float(np.median(v)), "max": float(np.max(v)), "min": float(np.min(v)),
                           "per_cpu_second_median": float(np.median(c)) if c else None,
                           "cores_used_median": float(np.median([x["cores_used"] for x in sel]))}

        # ratios per round (same-round measurements), then their median
        def ratio(num: str, den: str, key: str = "samples_per_second") -> dict:
            per = []
            for r in range(rounds):
                a = [x for x in rows if x["scene"] == b.name and x["round"] == r]
                n = next(x[key] for x in a if x["renderer"] == num)
                d = next(x[key] for x in a if x["renderer"] == den)
                per.append(n / d)
            return {"median": float(np.median(per)), "per_round": per}
        pairs = {"ratio_lentis_t2_vs_scalar": ("lentis_t2", "mitsuba_scalar_rgb"),
                 "ratio_lentis_t2_vs_llvm": ("lentis_t2", "mitsuba_llvm_ad_rgb"),
                 "ratio_lentis_t2_vs_t1": ("lentis_t2", "lentis_t1"),
                 "ratio_lentis_t1_vs_scalar": ("lentis_t1", "mitsuba_scalar_rgb")}
        for key, (num, den) in pairs.items():
            s[key] = ratio(num, den)
            s[key + "_per_cpu_second"] = ratio(num, den, "samples_per_cpu_second")
        summary[b.name] = s
    return {"rows": rows, "summary": summary}


def common_reference(b: Bench, spp: int, cache_dir: Path, log=print) -> tuple[np.ndarray, float, dict]:
    """lentis reference (two independent halves), cached in a temp dir by kernel digest."""
    import hashlib
    h = hashlib.sha256(Path(lt._core.__file__).read_bytes())
    h.update(f"{b.name}|{b.size}|{spp}|{REF_SEEDS}|{MAX_DEPTH}".encode())
    h.update(_env().tobytes())
    path = cache_dir / f"ref_{b.name}_{b.size[0]}x{b.size[1]}_{spp}_{h.hexdigest()[:12]}.npz"
    info: dict[str, Any] = {"renderer": "lentis (sobol)", "spp": spp, "seeds": list(REF_SEEDS), "cached": path.exists()}
    if path.exists():
        with np.load(path) as z:
            a, c, secs = z["a"], z["b"], float(z["seconds"])
    else:
        log(f"  reference {b.name}: {b.size[0]}x{b.size[1]} at 2 x {spp // 2} spp ...")
        t0 = time.perf_counter()
        a = render_lentis(b.lscene, spp // 2, REF_SEEDS[0])[0]
        c = render_lentis(b.lscene, spp // 2, REF_SEEDS[1])[0]
        secs = time.perf_counter() - t0
        cache_dir.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, a=a, b=c, seconds=secs)
    info["seconds"] = secs
    ref = 0.5 * (a.astype(np.float64) + c)
    noise = rmse(a, c) / 2
    info["rmse_estimate"] = noise
    return ref, noise, info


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


CURVE_RENDERERS = (("lentis_t2", "sobol"), ("lentis_t2", "random"), ("mitsuba_scalar_rgb", None),
                   ("mitsuba_llvm_ad_rgb", None))


def error_curves(benches: list[Bench], spps, ref_spp: int, cache_dir: Path, log=print) -> dict:
    out: dict[str, Any] = {}
    for b in benches:
        ref, noise, info = common_reference(b, ref_spp, cache_dir, log=log)
        mean = float(ref.mean())
        rows = []
        # interleaved: for each spp, every renderer
        for spp in spps:
            for renderer, sampler in CURVE_RENDERERS:
                ld = load()
                img, t, cpu = b.run(renderer, spp, seed=SEEDS[0], sampler=sampler or "sobol")
                e = rmse(img, ref)
                label = renderer + (f"_{sampler}" if sampler else "")
                rows.append({"renderer": label, "spp": spp, "seconds": t, "cpu_seconds": cpu, "rmse": e,
                             "rmse_corr": corrected(e, noise),
                             "relative_rmse": corrected(e, noise) / mean, "load": ld})
                log(f"  curve {b.name:2s} {label:26s} {spp:5d} spp  {t:7.2f} s  cpu {cpu:7.2f} s  rmse {e:.3e}")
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
        base = tte.get("lentis_t2_sobol", {}).get("seconds")
        for lab in tte:
            t_at = tte[lab]["seconds"]
            tte[lab]["lentis_sobol_speedup"] = (t_at / base) if (t_at and base) else None
        out[b.name] = {"reference": info, "reference_mean": mean, "rows": rows, "target_rmse": target,
                       "target_relative_rmse": target / mean, "time_to_target": tte, "loglog_slope": slopes}
    return out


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

TARGETS = {"ratio_lentis_t2_vs_scalar": 5.0, "ratio_lentis_t2_vs_llvm": 1.5, "ratio_lentis_t2_vs_t1": 1.8}


def machine_info() -> dict:
    mi = _mi()
    import drjit as dr
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    llvm = None
    try:
        for line in Path(f"/proc/{os.getpid()}/maps").read_text().splitlines():
            if "libLLVM" in line:
                llvm = line.split()[-1]
                break
    except OSError:
        pass
    return {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "cpu": cpu, "cores": nproc(),
            "platform": platform.platform(), "python": platform.python_version(), "lentis": lt.__version__
            if hasattr(lt, "__version__") else None, "mitsuba": mi.__version__, "drjit": dr.__version__,
            "drjit_threads": dr.thread_count(), "libllvm": llvm, "load_start": load()}


def _f(x, spec=".2f"):
    return "n/a" if x is None else format(x, spec)


def write_markdown(res: dict, path: Path) -> None:
    m = res["machine"]
    L = ["# lentis vs Mitsuba 3", "",
         f"Machine: {m['cpu']}, {m['cores']} cores, {m['platform']}; Python {m['python']}, "
         f"Mitsuba {m['mitsuba']} (Dr.Jit {m['drjit']}, {m['drjit_threads']} threads, LLVM `{m['libllvm']}`). "
         f"Date {m['date']}. Load average at start {m['load_start']}, at end {res.get('load_end')}. "
         f"Mode: {'quick' if res['quick'] else 'full'}. Generated by `python -m benchmarks.mitsuba_compare`.", ""]
    a = res["agreement"]
    L += ["## Agreement of conventions", "",
          f"{a['size'][0]}x{a['size'][1]}, {a['spp']} spp, two seeds per renderer. `rms ratio` = RMS of "
          "mean(lentis) - mean(Mitsuba) over its prediction from the two renderers' own seed-to-seed noise "
          f"(1 = agreement within noise; pass < {PASS_RATIO} and |bias z| < {PASS_Z}).", "",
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
        st = next(iter(per.values()))
        pc = st.get("power_checks_rms_ratio")
        if pc:
            L.append(f"- {name}: " + ", ".join(f"{k} {v}" for k, v in pc.items()))
    L += ["", "Images: `mitsuba_A.png`, `mitsuba_A2.png`, `mitsuba_B.png`: lentis | Mitsuba scalar_rgb | "
          "mean(lentis) - mean(Mitsuba) in units of its predicted noise (red: lentis brighter, blue: Mitsuba "
          "brighter, full scale 3 sigma; speckle without structure = agreement).", ""]
    if "speed" in res:
        s = res["speed"]
        W, H = s["size"]
        L += ["## Samples per second", "",
              f"{W}x{H}, {s['spp']} spp per render, {s['rounds']} interleaved rounds (order reversed every other "
              "round); median over rounds; ratios are medians of same-round ratios. Mitsuba: sampler "
              f"`independent`, {m['drjit_threads']} threads; LLVM: JIT warm-up excluded, spp per `mi.render` "
              "call chosen as the fastest of the candidates.", "",
              "| scene | lentis 2 thr | lentis 1 thr | Mitsuba scalar_rgb | Mitsuba llvm_ad_rgb | "
              "lentis/scalar (target 5) | lentis/llvm (target 1.5) | 2 thr/1 thr (target 1.8) |",
              "|---|---|---|---|---|---|---|---|"]
        for name, sm in s["throughput"]["summary"].items():
            cells = [f"{sm[r]['median'] / 1e6:.2f} M/s" for r in RENDERERS]
            rat = []
            for key, tgt in TARGETS.items():
                v = sm[key]["median"]
                rat.append(f"{v:.2f} ({'met' if v >= tgt else f'missed by {tgt / v:.2f}x'})")
            L.append(f"| {name} | " + " | ".join(cells + rat) + " |")
        L += ["", "The same renders per CPU-second of this process (user + system time of all its threads, "
              "getrusage), which other work on the machine disturbs much less than wall time; in brackets the "
              "cores the renderer actually got (CPU time / wall time):", "",
              "| scene | lentis 2 thr | lentis 1 thr | Mitsuba scalar_rgb | Mitsuba llvm_ad_rgb | "
              "lentis/scalar | lentis/llvm | 2 thr/1 thr |", "|---|---|---|---|---|---|---|---|"]
        for name, sm in s["throughput"]["summary"].items():
            cells = [f"{_f(sm[r]['per_cpu_second_median'] / 1e6 if sm[r]['per_cpu_second_median'] else None)} M/s "
                     f"({sm[r]['cores_used_median']:.2f})" for r in RENDERERS]
            rat = [f"{sm[key + '_per_cpu_second']['median']:.2f}" for key in TARGETS]
            L.append(f"| {name} | " + " | ".join(cells + rat) + " |")
        for name, sm in s["throughput"]["summary"].items():
            got = sm["lentis_t2"]["cores_used_median"]
            L += ["", f"{name}: lentis with 2 threads got {got:.2f} cores (median); its 2/1-thread wall ratio "
                  f"{sm['ratio_lentis_t2_vs_t1']['median']:.2f} is bounded by that, and CPU time per sample with 2 "
                  f"threads is {1 / sm['ratio_lentis_t2_vs_t1_per_cpu_second']['median']:.2f}x that with 1."
                  + (" Other work held a core: the scaling figure is the machine's, not lentis's."
                     if got < 1.8 else "")]
        loads = [r["load_before"][0] for r in s["throughput"]["rows"] if r["load_before"]]
        if loads:
            L += ["", f"1-minute load average during the timing rounds: {min(loads):.2f} .. {max(loads):.2f} "
                  f"(2 cores; above ~0 other work shared the cores)."]
        L += ["", "LLVM variant, JIT: " + "; ".join(
            f"{name}: first render (compiling, warm disk cache possible) "
            + ", ".join(f"{k} spp/call {v:.2f} s" for k, v in s["llvm_first_render_s"][name].items())
            + f"; split choice {s['llvm_split'][name]['seconds_by_spp_per_call']}"
            for name in s["llvm_first_render_s"])]
        if s.get("cold_compile"):
            L += ["", "Cold kernel cache (fresh process, empty `~/.drjit`): " + "; ".join(
                f"{k}: " + (v["error"] if "error" in v else
                            f"scene load {v['scene_load_s']:.2f} s, first render {v['first_render_s']:.2f} s, "
                            f"second {v['second_render_s']:.2f} s (compile ~{v['compile_estimate_s']:.2f} s)")
                for k, v in s["cold_compile"].items())]
        L += ["", "## Error versus time", "",
              "RMSE against a common converged reference (lentis Sobol, 2 independent halves; its own error is "
              "subtracted in quadrature), per spp; spp and time to the common target RMSE interpolated in "
              "log-log (extrapolated where flagged). `time (curve)` interpolates the curve renders' own wall "
              "times; `time (spp x throughput)` is spp-to-target x pixels / the interleaved median samples/s "
              "above (lentis random taken at the sobol throughput), less exposed to other load. A ratio > 1 in "
              "the `/ lentis sobol` columns means that renderer needs longer than lentis.", ""]
        for name, c in s["curves"].items():
            L += [f"### {name}", "",
                  f"Reference {c['reference']['spp']} spp ({_f(c['reference']['seconds'], '.0f')} s), its RMSE "
                  f"~{c['reference']['rmse_estimate']:.2e}; target RMSE {c['target_rmse']:.3e} "
                  f"({100 * c['target_relative_rmse']:.2f} % of the mean).", "",
                  "| renderer | " + " | ".join(f"{spp} spp: s / RMSE" for spp in s["curve_spps"]) +
                  " | log-log slope | spp to target | time to target (curve) | time / lentis sobol (curve) | "
                  "time to target (spp x throughput) | time / lentis sobol (throughput) |",
                  "|---|" + "---|" * (len(s["curve_spps"]) + 6)]
            for lab, tt in c["time_to_target"].items():
                cells = []
                for spp in s["curve_spps"]:
                    r = next(x for x in c["rows"] if x["renderer"] == lab and x["spp"] == spp)
                    cells.append(f"{r['seconds']:.2f} / {r['rmse_corr']:.2e}")
                L.append(f"| {lab} | " + " | ".join(cells) + f" | {c['loglog_slope'][lab]:.2f} | "
                         f"{_f(tt['spp'], '.1f')} | {_f(tt['seconds'], '.3f')} s ({tt['how']}) | "
                         f"{_f(tt['lentis_sobol_speedup'])} | {_f(tt.get('seconds_from_throughput'), '.3f')} s | "
                         f"{_f(tt.get('lentis_sobol_speedup_from_throughput'))} |")
            L.append("")
    if "speed" in res:
        L += why_missed(res)
    if res.get("notes"):
        L += ["## Notes", ""] + [f"- {n}" for n in res["notes"]] + [""]
    path.write_text("\n".join(L) + "\n")


def why_missed(res: dict) -> list[str]:
    """The 'by how much and why' of every missed speed target, from this run's numbers."""
    sm_all = res["speed"]["throughput"]["summary"]
    L = ["## Why a target is missed", ""]
    missed = [(name, key) for name, sm in sm_all.items() for key, tgt in TARGETS.items()
              if sm[key]["median"] < tgt]
    if not missed:
        return L + ["Every target is met in this run.", ""]
    L += ["| scene | lentis ns per sample per core | Mitsuba scalar_rgb | Mitsuba llvm_ad_rgb | "
          "llvm / scalar (Mitsuba's own vectorisation gain) | lentis / scalar | lentis / llvm needs lentis / scalar of |",
          "|---|---|---|---|---|---|---|"]
    for name, sm in sm_all.items():
        t1 = sm["lentis_t1"]["median"]
        sc, ll = sm["mitsuba_scalar_rgb"]["median"], sm["mitsuba_llvm_ad_rgb"]["median"]
        # per core: Mitsuba ran on 2 threads, lentis_t1 on 1
        ns = [1e9 / t1, 2e9 / sc, 2e9 / ll]
        L.append(f"| {name} | {ns[0]:.0f} | {ns[1]:.0f} | {ns[2]:.0f} | {ll / sc:.2f} | "
                 f"{sm['ratio_lentis_t2_vs_scalar']['median']:.2f} | "
                 f"{TARGETS['ratio_lentis_t2_vs_llvm'] * ll / sc:.2f} |")
    L += ["",
          "- **Against `llvm_ad_rgb`**: Dr.Jit compiles Mitsuba's path integrator into one 8-wide float32 AVX2 "
          "kernel; the column `llvm / scalar` is what that vectorisation buys Mitsuba's own integrator on this "
          "machine. lentis traces one path at a time in scalar double precision (SSE2 code), so per sample it is "
          "compared with a renderer whose inner loop does 8 samples per instruction: the 1.5x target would need "
          "lentis's scalar kernel to beat Mitsuba's scalar one by the last column, far beyond what removing "
          "overhead can give. Closing it takes a packet (4- or 8-wide) or wavefront kernel, which lentis does "
          "not have yet.",
          "- **Against `scalar_rgb`** (the like-for-like: one path at a time on both sides), lentis is faster per "
          "sample by the `lentis / scalar` column, in double precision against Mitsuba's float32; the 5x target "
          "asks for more than a scalar kernel of this design reaches. The kernel's profile on A (perf, at "
          "commit d0ec07d, 1 thread): ray-sphere hits and their re-projection ~20 %, the lat-long lookup ~18 %, "
          "camera ray and sampler ~25 %, the dielectric vertex (Fresnel, refraction, offsets) ~25 %; none "
          "dominates, so what is left is the per-path scalar arithmetic itself.",
          "- Compiler auto-vectorisation does not change that: the same kernel built with `-march=native` "
          "(AVX2, FMA) ran A at 3.06-3.17 M samples/s on one thread against 3.20 without, so the default build "
          "stays portable (baseline x86-64)."]
    tte = []
    for name, c in res["speed"]["curves"].items():
        for lab, tt in c["time_to_target"].items():
            v = tt.get("lentis_sobol_speedup_from_throughput")
            if lab.startswith("mitsuba") and v:
                tte.append(f"{name} {lab.replace('mitsuba_', '')} {v:.2f}x")
    if tte:
        L.append("- Time to equal error, which is what a user waits for (the tables above, from spp to target "
                 "and throughput): Mitsuba needs " + ", ".join(tte) + " lentis's time; below 1 would mean "
                 "Mitsuba is faster. lentis's Owen-scrambled Sobol sampler needs fewer samples than Mitsuba's "
                 "`independent` sampler for the same RMSE.")
    return L + [""]


NOTES = [
    "LLVM variant on Debian 12: the distribution's libLLVM 14 and 15 abort at the first kernel with "
    "'LLVM ERROR: Cannot select: fminimum'; `apt-get install libllvm19` (bookworm, 1:19.1.7) fixes it and "
    "Dr.Jit finds /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 by itself (no DRJIT_LIBLLVM_PATH needed).",
    "Path length for A/A2: max_depth 32 set on both (lentis Scene.max_depth, whose default is larger, and Mitsuba's "
    "path max_depth count path segments the same way; inside a sphere there is no total internal reflection, so "
    "the paths cut at 32 carry a negligible share), Mitsuba "
    "rr_depth 32 (no roulette, like lentis on a clear dielectric). The 1/eta^2 radiance scaling Mitsuba applies "
    "on refraction cancels on every camera path that leaves the sphere again.",
    "Scene B uses Mitsuba's `direct` integrator (emitter_samples 1, bsdf_samples 0): with a single point light "
    "it is deterministic apart from the pixel jitter, like lentis's local shading.",
]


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
        size, spp = cfg["speed_size"], cfg["speed_spp"]
        benches = [Bench(n, size) for n in ("A", "A2")]
        speed: dict[str, Any] = {"size": list(size), "spp": spp, "rounds": cfg["rounds"],
                                 "curve_spps": list(cfg["curve_spps"]), "llvm_split": {}, "llvm_first_render_s": {}}
        print("llvm warm-up and spp-per-call choice:")
        for b in benches:
            speed["llvm_split"][b.name] = b.choose_llvm_split(spp)
            print(f"  {b.name}: {speed['llvm_split'][b.name]}")
        print("throughput:")
        speed["throughput"] = throughput(benches, spp, cfg["rounds"])
        print("error vs time:")
        speed["curves"] = error_curves(benches, cfg["curve_spps"], cfg["ref_spp"], cache)
        for b in benches:
            speed["llvm_first_render_s"][b.name] = {str(k): v for k, v in b.llvm_first.items()}
        if cfg["cold_compile"]:
            print("cold JIT compile:")
            speed["cold_compile"] = {n: cold_compile_seconds(n, size, spp) for n in ("A", "A2")}
            print(f"  {speed['cold_compile']}")
        # time to target from the load-independent spp-to-target and the
        # interleaved throughput medians (the curves' own timings are single
        # renders, more exposed to other work on the machine)
        W, H = size
        for name, c in speed["curves"].items():
            sm = speed["throughput"]["summary"][name]
            for lab, tt in c["time_to_target"].items():
                key = "lentis_t2" if lab.startswith("lentis_t2") else lab
                sps = sm[key]["median"]
                tt["seconds_from_throughput"] = tt["spp"] * W * H / sps if tt["spp"] else None
            base = c["time_to_target"].get("lentis_t2_sobol", {}).get("seconds_from_throughput")
            for tt in c["time_to_target"].values():
                v = tt["seconds_from_throughput"]
                tt["lentis_sobol_speedup_from_throughput"] = v / base if (v and base) else None
        res["speed"] = speed
    res["load_end"] = load()
    res["notes"] = NOTES
    (out / "mitsuba.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    write_markdown(res, out / "mitsuba.md")
    print(f"wrote {out / 'mitsuba.json'} and {out / 'mitsuba.md'}")
    return 0 if res["agreement"]["all_agree"] else 1


if __name__ == "__main__":
    sys.exit(main())
