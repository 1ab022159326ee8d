"""Rendering: the bridge from the scene dataclasses to the C++ kernel.

:func:`render` returns a float32 ``(H, W, 3)`` array of linear radiance, the
plain mean of ``spp`` jittered samples per pixel (box filter). The sample of
(seed, pixel, sample index, dimension) is fixed, so the same scene, spp and
seed give the same image for any thread count. :class:`Renderer` accumulates
passes progressively; ``render`` is one ``Renderer.step``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import threading
import time
import warnings
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np

from . import _native
from . import _validate as v
from . import precision as _precision
from ._progress import TileProgress
from .kernel_scene import build_core_scene, kernel_precision
from .scene import Scene, SAMPLERS
from .scenefile import scene_hash

__all__ = ["render", "render_aovs", "render_with_aovs", "RenderResult", "Renderer", "trace_path", "RenderCancelled",
           "image_metadata"]
# build_core_scene and kernel_precision (lentis.kernel_scene) and scene_hash
# (lentis.scenefile) stay importable from here, where they used to live

RenderCancelled = _native.RenderCancelled



def available_cores() -> int:
    """The cores this process may run on (its CPU affinity), at least 1."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def _threads(threads: Optional[int]) -> int:
    if threads is None:
        return available_cores()
    return v.integer(threads, "threads", lo=1, hi=1024)


class Renderer:
    """Progressive renderer: each :meth:`step` adds samples to a running mean.

    Parameters
    ----------
    scene : Scene
    seed : int
        Seed of the sample stream; sample k of a pixel is the same whether it
        is rendered in one step or many.
    threads : int or None
        Worker threads (None: all available cores). The image does not depend on it.
    sampler : {"sobol", "random"}
        Owen-scrambled Sobol (default) or independent uniform samples.
    aovs : sequence of str
        Passes to accumulate with the image, from the same samples (see
        :func:`render_aovs`; read them with :attr:`aovs`). The image does
        not change.
    denoise : bool
        Also accumulate the denoiser's passes, for :meth:`denoised` previews.
    jitter : bool
        False puts every film point at the pixel centre (no anti-aliasing;
        for comparisons with the centre-ray AOVs).

    Attributes
    ----------
    nonfinite : int
        Samples discarded as non-finite or negative (never expected).
    unresolved : int
        Rays (camera, secondary or shadow) that an exact blob gave up on at
        its iteration cap and treated as misses (never expected either; a
        RuntimeWarning says so when it happens).
    kernel : str
        How the last pass traced its camera paths: "packet" (eight paths of
        a pixel in lockstep, cpp/packet.hpp) or "scalar" (one at a time);
        the same image either way.
    precision : str
        The precision the kernel renders this scene in, "float" or "double"
        (``scene.precision`` resolved: :func:`lentis.precision.resolve`).

    Examples
    --------
    >>> r = Renderer(scene)             # doctest: +SKIP
    >>> r.step(4); preview = r.image    # doctest: +SKIP
    >>> r.step(60); final = r.image     # 64 spp, identical to render(scene, 64)
    >>> r = Renderer(scene, denoise=True); r.step(4)  # doctest: +SKIP
    >>> preview = r.denoised()          # 4 spp, denoised (lentis[denoise])  # doctest: +SKIP
    """

    def __init__(self, scene: Scene, *, seed: int = 0, threads: Optional[int] = None,
                 sampler: str = "sobol", aovs: Sequence[str] = (), denoise: bool = False,
                 jitter: bool = True) -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a lentis.Scene, got {type(scene).__name__}")
        self.scene = scene
        self.seed = v.integer(seed, "seed", lo=0, hi=(1 << 64) - 1)
        self.threads = _threads(threads)
        self.sampler = v.choice(sampler, "sampler", SAMPLERS)
        names = _aov_names(aovs) + (DENOISE_AOVS if denoise else ())
        #: the passes accumulated with the image
        self.aov_names = tuple(dict.fromkeys(names))
        self.jitter = bool(jitter)
        with_aovs = bool(self.aov_names) or not self.jitter
        # with AOVs: their running sums and a step's (float64, cpp/aovs.hpp channels)
        v.check_memory(scene.width * scene.height * (v.RENDER_BYTES_PER_PIXEL + (16 * _CHANNELS if with_aovs else 0)),
                       f"a {scene.width} x {scene.height} render")
        # one step at a time: steps from two threads would both read the
        # sample counts before either adds its samples
        self._lock = threading.Lock()
        self._owner: Optional[int] = None
        self._core = build_core_scene(scene, sampler)
        self.precision = kernel_precision(self._core)
        shape = (scene.height, scene.width, 3)
        self._sum = np.zeros(shape, dtype=np.float64)
        self._even = np.zeros(shape, dtype=np.float64)
        #: samples taken so far in each pixel, int64 (H, W)
        self.pixel_spp = np.zeros(shape[:2], dtype=np.int64)
        self.seconds = 0.0
        self.nonfinite = 0
        self.unresolved = 0
        self.kernel = "scalar"  # how the last pass traced its camera paths ("packet" or "scalar")
        # the kernel's AOV sums (cpp/aovs.hpp), when any pass or jitter=False asks for them
        self._aov = np.zeros(shape[:2] + (_CHANNELS,), dtype=np.float64) if with_aovs else None

    @contextlib.contextmanager
    def _exclusive(self) -> Any:
        """Holds the step lock; steps from other threads wait, a step from the
        same thread (its own progress callback) is a clear error, not a deadlock."""
        if self._owner == threading.get_ident():
            v.fail("Renderer.step", "called from inside a step of the same Renderer (its progress callback)")
        with self._lock:
            self._owner = threading.get_ident()
            try:
                yield
            finally:
                self._owner = None

    @property
    def spp(self) -> int:
        """Samples per pixel so far (the largest count when sampling was adaptive)."""
        return int(self.pixel_spp.max())

    def _pass(self, counts: np.ndarray, add: np.ndarray, progress: Any) -> None:
        """Adds add[p] samples to every pixel p, grouped by current count."""
        bar = None
        cb: Any = None
        if progress is True or progress == "auto":
            bar = cb = TileProgress(progress)
        elif callable(progress):
            cb = progress
        elif progress is not False and progress is not None:
            v.fail("progress", "must be True, False, 'auto' or a callable(done, total)")
        # the kernel continues each pixel's sums from these copies (sample by
        # sample, so that passes add up to one render to the bit)
        buf = self._sum.copy()
        even = self._even.copy()
        aov = None if self._aov is None else self._aov.copy()
        t0 = time.perf_counter()
        try:
            c0, k0 = int(counts.flat[0]), int(add.flat[0])
            if (counts == c0).all() and (add == k0).all():
                groups = [(c0, k0)] if k0 > 0 else []  # the uniform case: one pass, no mask
            else:
                key = counts.astype(np.int64) * (1 << 32) + add
                groups = [(int(g >> 32), int(g & 0xFFFFFFFF)) for g in np.unique(key[add > 0])]
            for c, k in groups:
                mask = (counts == c) & (add == k)
                active = None if mask.all() else np.ascontiguousarray(mask, dtype=np.uint8)
                if aov is None:
                    stats = self._core.render_pass(buf, sample_begin=int(c), sample_end=int(c + k),
                                                   seed=self.seed, threads=self.threads, progress=cb,
                                                   active=active, accum_even=even)
                else:
                    stats = self._core.render_aov_pass(buf, aov, sample_begin=int(c), sample_end=int(c + k),
                                                       seed=self.seed, threads=self.threads, jitter=self.jitter,
                                                       first_normal="normal" in self.aov_names, progress=cb, active=active, accum_even=even)
                self.nonfinite += int(stats["nonfinite"])
                self.kernel = "packet" if stats.get("packets") else "scalar"
                if stats["unresolved"]:
                    self.unresolved += int(stats["unresolved"])
                    warnings.warn(f"{stats['unresolved']} rays reached the exact blob's iteration cap and "
                                  "were treated as misses; the image may miss parts of the surface",
                                  RuntimeWarning, stacklevel=3)
        finally:
            if bar is not None:
                bar.close()
        # only a completed step changes the image
        self.seconds += time.perf_counter() - t0
        self._sum[...] = buf
        self._even[...] = even
        if aov is not None:
            self._aov[...] = aov
        self.pixel_spp += add

    def step(self, spp: int = 1, *, progress: Union[bool, str, Callable[[int, int], Any]] = False) -> "Renderer":
        """Render ``spp`` more samples in every pixel and add them to the mean.

        ``progress`` is True for a progress bar (``tqdm.auto``: a widget in
        Jupyter, text on a terminal), "auto" for a bar only when the step is
        expected to take over 2 s (estimated from the first tiles), or a callable
        ``f(tiles_done, tiles_total)`` called about every 50 ms from the
        calling thread; a callable returning True cancels the render
        (:class:`RenderCancelled`), as does KeyboardInterrupt, and the
        accumulated image is then left as it was before the step.
        """
        spp = v.integer(spp, "spp", lo=1, hi=1 << 24)
        with self._exclusive():
            if self.spp + spp >= 1 << 32:
                v.fail("spp", "total samples per pixel must stay below 2^32")
            self._pass(self.pixel_spp, np.full_like(self.pixel_spp, spp), progress)
        return self

    def error(self, floor: float = 0.1) -> np.ndarray:
        """Estimated relative standard error of each pixel's luminance, float64 (H, W).

        The mean of all n samples is compared with the mean of the even-indexed
        ones: their difference has the variance of the full mean, so it
        estimates its standard error without assuming independent samples (it
        holds for the scrambled Sobol sampler too). It is divided by the pixel
        luminance, floored at ``floor`` times the image's mean luminance so
        that near-black pixels are not chased, and then maximised over each
        3x3 neighbourhood, since a single difference is a noisy estimate.
        Pixels with fewer than 2 samples get ``inf``.
        """
        n = self.pixel_spp
        w = np.array([0.2126, 0.7152, 0.0722])
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = (self._sum @ w) / n
            ne = (n + 1) // 2
            mean_even = (self._even @ w) / ne
            lum_floor = floor * float(np.nanmean(mean)) if np.isfinite(mean).any() else 0.0
            err = np.abs(mean - mean_even) / np.maximum(mean, max(lum_floor, 1e-300))
        err = np.where(n >= 2, err, np.inf)
        padded = np.pad(err, 1, mode="edge")
        h, wd = err.shape
        out = err.copy()
        for dy in range(3):
            for dx in range(3):
                np.maximum(out, padded[dy:dy + h, dx:dx + wd], out=out)
        return out

    def adapt(self, tolerance: float, max_spp: int, *, min_spp: int = 16,
              progress: Union[bool, str, Callable[[int, int], Any]] = False) -> "Renderer":
        """Adaptive sampling: sample until each pixel's :meth:`error` is below ``tolerance``.

        Every pixel first gets ``min_spp`` samples; then, in rounds, each pixel
        whose estimated relative error exceeds ``tolerance`` doubles its sample
        count, up to ``max_spp``. Pixels that have converged stop, the saving
        the tutorial hoped for from "a heuristic to eliminate some of the
        additional rays on pixels that do not benefit".
        """
        tol = v.real(tolerance, "tolerance", lo=0, lo_open=True)
        max_spp = v.integer(max_spp, "max_spp", lo=2, hi=1 << 24)
        min_spp = v.integer(min_spp, "min_spp", lo=2, hi=max_spp)
        with self._exclusive():
            if self.spp < min_spp:
                self._pass(self.pixel_spp, np.maximum(min_spp - self.pixel_spp, 0), progress)
            while True:
                active = (self.error() > tol) & (self.pixel_spp < max_spp)
                if not active.any():
                    return self
                add = np.where(active, np.minimum(self.pixel_spp, max_spp - self.pixel_spp), 0)
                self._pass(self.pixel_spp, add, progress)

    @property
    def image(self) -> np.ndarray:
        """The current mean, float32 (H, W, 3) linear radiance."""
        n = np.maximum(self.pixel_spp, 1)[..., None]
        return (self._sum / n).astype(np.float32)

    @property
    def aovs(self) -> dict[str, np.ndarray]:
        """The current means of the passes in :attr:`aov_names` (see :func:`render_aovs`)."""
        out: dict[str, np.ndarray] = {}
        if self._aov is None:
            return out
        n = np.maximum(self.pixel_spp, 1)[..., None]
        a = self._aov
        for name, sl in (("albedo", _ALBEDO), ("feature_normal", _FNORMAL), ("normal", _NORMAL)):
            if name in self.aov_names:
                out[name] = (a[..., sl] / n).astype(np.float32)
        if "depth" in self.aov_names:
            with np.errstate(invalid="ignore", divide="ignore"):
                out["depth"] = np.where(a[..., _HITS] > 0, a[..., _DEPTH] / a[..., _HITS], np.inf).astype(np.float32)
        if "object" in self.aov_names:
            out["object"] = self._core.render_aovs(features=False)[2]
        return {k: out[k] for k in self.aov_names}

    def denoised(self, quality: str = "high", *, prefilter: bool = False) -> np.ndarray:
        """The current image denoised (:func:`lentis.denoise`), guided by the
        albedo and feature normal passes when this Renderer accumulates them
        (``denoise=True``), else by the colour alone."""
        from .denoise import denoise
        a = self.aovs
        return denoise(self.image, a.get("albedo"), a.get("feature_normal") if "albedo" in a else None,
                       quality=quality, prefilter=prefilter)

    @property
    def samples_per_second(self) -> float:
        total = float(self.pixel_spp.sum())
        return total / self.seconds if self.seconds > 0 else 0.0


#: The passes of :func:`render_aovs` and :func:`render_with_aovs`.
AOVS = ("depth", "normal", "object", "albedo", "feature_normal")
#: The passes :func:`render_aovs` returns by default (the cheap first-hit ones).
GEOMETRY_AOVS = ("depth", "normal", "object")
#: The passes the denoiser uses (:func:`lentis.denoise`).
DENOISE_AOVS = ("albedo", "feature_normal")
#: ``denoise=`` modes: True is "preview".
DENOISE_MODES = ("preview", "final")
# channels of the kernel's AOV sums (cpp/aovs.hpp)
_ALBEDO, _FNORMAL, _NORMAL, _DEPTH, _HITS, _CHANNELS = slice(0, 3), slice(3, 6), slice(6, 9), 9, 10, 11


def _aov_names(aovs: Union[str, Sequence[str]]) -> tuple[str, ...]:
    names = (aovs,) if isinstance(aovs, str) else tuple(aovs)
    for a in names:
        v.choice(a, "aovs", AOVS)
    return names


@dataclasses.dataclass
class RenderResult:
    """What :func:`render_with_aovs` returns.

    Attributes
    ----------
    image : numpy.ndarray
        float32 (H, W, 3) linear radiance: the denoised image when the
        render was denoised, else the mean of the samples.
    aovs : dict
        The requested passes (see :func:`render_aovs`), through the lens.
    stats : dict
        As ``render(..., return_stats=True)``, plus ``denoise_seconds``
        when denoised.
    noisy : numpy.ndarray or None
        The mean of the samples when ``image`` is denoised, else None.
    metadata : dict
        lentis version, spp, seed, sampler, precision (of the pixels),
        kernel_precision (of the kernel that ran), camera and scene hash,
        for :func:`lentis.write_image` (``metadata=``).
    """

    image: np.ndarray
    aovs: dict
    stats: dict
    noisy: Optional[np.ndarray]
    metadata: dict


def _run(scene: Scene, spp: int, seed: int, threads: Optional[int], progress: Any, sampler: str,
         tolerance: Optional[float], min_spp: int, aovs: Sequence[str], denoise: Union[bool, str],
         denoise_quality: str, metadata: bool) -> RenderResult:
    """The one render behind :func:`render` and :func:`render_with_aovs`; the
    metadata (which hashes the scene) only when asked for, as
    :func:`render_with_aovs` does."""
    names = _aov_names(aovs)
    if denoise is not False:
        v.choice("preview" if denoise is True else denoise, "denoise", DENOISE_MODES)
        from .denoise import QUALITIES, require
        v.choice(denoise_quality, "denoise_quality", QUALITIES)   # before the render, not after
        require()
    prefilter = denoise == "final"
    denoise = denoise is not False
    r = Renderer(scene, seed=seed, threads=threads, sampler=sampler,
                 aovs=tuple(dict.fromkeys(names + (DENOISE_AOVS if denoise else ()))))
    if tolerance is None:
        r.step(spp, progress=progress)
    else:
        r.adapt(tolerance, spp, min_spp=min(min_spp, spp), progress=progress)
    stats = {"spp": r.pixel_spp.copy(), "error": r.error(), "seconds": r.seconds,
             "samples_per_second": r.samples_per_second, "nonfinite": r.nonfinite,
             "unresolved": r.unresolved, "kernel": r.kernel, "precision": r.precision}
    image, noisy = r.image, None
    if denoise:
        t0 = time.perf_counter()
        image, noisy = r.denoised(denoise_quality, prefilter=prefilter), image
        stats["denoise_seconds"] = time.perf_counter() - t0
    all_aovs = r.aovs
    meta = image_metadata(scene, spp=r.spp, seed=r.seed, sampler=r.sampler,
                          denoised=("final" if prefilter else "preview") if denoise else "no",
                          kernel_precision=r.precision) if metadata else {}
    return RenderResult(image, {a: all_aovs[a] for a in names}, stats, noisy, meta)


def render(scene: Scene, spp: int = 64, seed: int = 0, threads: Optional[int] = None,
           progress: Union[bool, str, Callable[[int, int], Any]] = "auto", *, sampler: str = "sobol",
           tolerance: Optional[float] = None, min_spp: int = 16,
           return_stats: bool = False, denoise: Union[bool, str] = False, denoise_quality: str = "high") -> Any:
    """Render a scene to a float32 ``(H, W, 3)`` array of linear radiance.

    Parameters
    ----------
    scene : Scene
    spp : int
        Samples per pixel (jittered over the pixel and the lens); with
        ``tolerance``, the most any pixel may take.
    seed : int
        Seed; same scene, spp and seed give the same image whatever ``threads``.
    threads : int or None
        Worker threads; None uses every available core.
    progress : bool, "auto" or callable
        "auto" (default): a progress bar for a render expected to take over
        2 s; True: always; False: never; or a callback, see :meth:`Renderer.step`.
    sampler : {"sobol", "random"}
    tolerance : float or None
        Adaptive sampling to this relative error per pixel (see
        :meth:`Renderer.adapt`), starting from ``min_spp``.
    return_stats : bool
        Also return a dict with ``spp`` (per-pixel sample counts, (H, W)),
        ``error`` (the per-pixel error estimate), ``seconds``, ``nonfinite``,
        ``unresolved`` (see :class:`Renderer`), ``kernel`` ("packet" when
        the camera paths were traced in packets, as wide as the module's vector, else "scalar";
        :func:`lentis.build_info`), ``precision`` (the kernel's, "float" or
        "double": :attr:`Renderer.precision`) and
        ``samples_per_second`` (and ``denoise_seconds`` when denoised).
    denoise : bool or {"preview", "final"}
        Denoise the result with Open Image Denoise (:func:`lentis.denoise`,
        the extra ``lentis[denoise]``), guided by the albedo and feature
        normal passes, which the same pass traces along the image's camera
        rays (no second render). True or "preview": the passes as they are;
        "final": the passes denoised first (``prefilter=True``), a lower
        error for three to four times the denoising time. The denoiser is
        not unbiased: see ``benchmarks/results/denoise.md`` for its error floor.
    denoise_quality : {"high", "balanced", "fast"}
        Open Image Denoise's quality mode.

    Returns
    -------
    numpy.ndarray, or (numpy.ndarray, dict) with ``return_stats``
        float32, shape (height, width, 3), row 0 at the top.
        :func:`render_with_aovs` returns the passes as well.
    """
    res = _run(scene, spp, seed, threads, progress, sampler, tolerance, min_spp, (), denoise, denoise_quality,
               metadata=False)
    return (res.image, res.stats) if return_stats else res.image


def render_with_aovs(scene: Scene, spp: int = 64, aovs: Union[str, Sequence[str]] = DENOISE_AOVS,
                     seed: int = 0, threads: Optional[int] = None,
                     progress: Union[bool, str, Callable[[int, int], Any]] = "auto", *,
                     sampler: str = "sobol", tolerance: Optional[float] = None, min_spp: int = 16,
                     denoise: Union[bool, str] = False, denoise_quality: str = "high") -> RenderResult:
    """Render the image and its AOVs in one pass; returns a :class:`RenderResult`.

    The image is the one :func:`render` gives for the same arguments (bit
    for bit when not denoised); each AOV is averaged over the same samples,
    so it is blurred by the lens and anti-aliased like the image (see
    :func:`render_aovs` for the passes and what their averages mean).

    >>> res = lt.render_with_aovs(scene, 16, denoise=True)         # doctest: +SKIP
    >>> lt.write_image("shot.exr", res.image, layers=res.aovs, metadata=res.metadata)  # doctest: +SKIP
    """
    return _run(scene, spp, seed, threads, progress, sampler, tolerance, min_spp, aovs, denoise, denoise_quality,
                metadata=True)


def render_aovs(scene: Scene, aovs: Union[str, Sequence[str]] = GEOMETRY_AOVS, spp: Optional[int] = None,
                seed: int = 0, *, jitter: bool = True, threads: Optional[int] = None,
                sampler: str = "sobol") -> dict[str, np.ndarray]:
    """Arbitrary output variables (AOVs), from the pixel centre or through the lens.

    With ``spp`` None, one pinhole ray through each pixel centre: ``depth``,
    float32 (H, W), distance from the camera position along the unit centre
    ray (``inf`` where nothing is hit); ``normal``, float32 (H, W, 3),
    outward unit shading normal at the hit (0 on a miss); ``object``, int32
    (H, W), index into ``scene.objects`` (-1 on a miss); ``albedo``, float32
    (H, W, 3) in [0, 1], and ``feature_normal``, float32 (H, W, 3) in [-1, 1]:
    the denoiser's features, from a walk of the ray's specular chain (no
    shadow rays, nothing random). Each surface adds its albedo (the
    material's diffuse colour or texture, clamped to [0, 1]) and its
    face-forwarded shading normal (bump included), weighted by the share of
    the ray it shades locally (``1 - P_r - P_t`` of the material's roulette);
    the rest follows the mirror and the refraction, both at the first
    dielectric surface, and past it (inside glass) counts as albedo 1, Open
    Image Denoise's fallback; a share that escapes adds the environment's
    radiance clamped to [0, 1] and no normal. This is the Fresnel blend of
    the reflected and transmitted surfaces Open Image Denoise recommends.

    With ``spp=N``, each pass is the mean over the ``N`` samples that
    :func:`render` takes (the same film, lens and path samples, so the
    passes are blurred by depth of field and anti-aliased like the image;
    this costs about as much as the render: use :func:`render_with_aovs` to
    get both from one pass; ``seed`` and ``sampler`` choose those samples).
    ``albedo``, ``feature_normal`` and ``normal`` are plain means (misses
    count as 0, so normals are not renormalised);
    ``depth`` is the mean distance over the samples that hit something
    (``inf`` when none did); ``object`` stays the centre ray's, since ids
    cannot be averaged. ``jitter=False`` puts every film point at the pixel
    centre (the lens is still sampled): at ``aperture=0`` and ``spp=1`` the
    passes then equal the centre-ray ones.
    """
    names = _aov_names(aovs)
    v.check_memory(scene.width * scene.height * v.AOV_BYTES_PER_PIXEL, f"{scene.width} x {scene.height} AOVs")
    if spp is None:
        features = any(a in DENOISE_AOVS for a in names)
        depth, normal, obj, albedo, fnormal = build_core_scene(scene, sampler).render_aovs(features=features)
        out = {"depth": depth, "normal": normal, "object": obj, "albedo": albedo, "feature_normal": fnormal}
        return {a: out[a] for a in names}
    r = Renderer(scene, seed=seed, threads=threads, sampler=sampler, aovs=names, jitter=jitter)
    r.step(spp)
    return r.aovs


def image_metadata(scene: Scene, *, spp: int, seed: int, sampler: str, denoised: str = "no",
                   kernel_precision: Optional[str] = None) -> dict[str, Any]:
    """What a render file records about how it was made (``lentis:*`` EXR attributes).

    ``precision`` is the pixels' format ("float32"); ``kernel_precision`` the
    arithmetic of the kernel that rendered them, "float" or "double" (None:
    the scene's, :func:`lentis.precision.resolve`).
    """
    import json
    from ._version import __version__
    cam = scene.camera
    kernel_precision = _precision.resolve(scene) if kernel_precision is None else kernel_precision
    return {"version": __version__, "spp": int(spp), "seed": int(seed), "sampler": sampler,
            "precision": "float32", "kernel_precision": kernel_precision, "denoised": denoised,
            "camera": json.dumps(dataclasses.asdict(cam), sort_keys=True, default=str),
            "focus_distance": float(scene.focus_distance()), "scene_hash": scene_hash(scene)}


def trace_path(scene: Scene, pixel: tuple[float, float], *, seed: int = 0, sample: int = 0,
               sampler: str = "sobol") -> dict[str, Any]:
    """Trace one camera path and return its vertices, for debugging and optics checks.

    ``pixel`` is a film point (x, y) in pixels (x right, y down; the pixel
    centre of (i, j) is (i + 0.5, j + 0.5)). Returns ``{"radiance": (r, g, b),
    "vertices": [...]}``; each vertex has the incoming ray (``origin``,
    ``direction``), ``t``, ``point``, face-forwarded ``normal``, ``object``,
    ``event`` (reflect, transmit, shade, mirror, escape, terminate), the
    indices ``n1`` (incoming side) and ``n2`` (far side), ``fresnel`` and the
    ``throughput`` after the vertex.
    """
    px, py = (v.real(c, f"pixel[{i}]") for i, c in enumerate(pixel))
    L, verts = build_core_scene(scene, sampler).trace_path(px, py, v.integer(seed, "seed", lo=0),
                                                          v.integer(sample, "sample", lo=0))
    return {"radiance": L, "vertices": list(verts)}
