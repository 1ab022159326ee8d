"""Rendering: the bridge from the scene dataclasses to the C++ kernel.

:func:`render` returns a float32 ``(H, W, 3)`` array of linear radiance, the
plain mean of ``spp`` jittered samples per pixel (box filter). The sample of
(seed, pixel, sample index, dimension) is fixed, so the same scene, spp and
seed give the same image for any thread count. :class:`Renderer` accumulates
passes progressively; ``render`` is one ``Renderer.step``.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import threading
import time
import warnings
from typing import Any, Callable, Optional, Sequence, Union

import numpy as np

from . import _core
from . import _validate as v
from ._progress import TileProgress
from .scene import Blob, Material, Plane, Scene, Sphere, SAMPLERS

__all__ = ["render", "render_aovs", "Renderer", "trace_path", "RenderCancelled", "build_core_scene"]

RenderCancelled = _core.RenderCancelled



def build_core_scene(scene: Scene, sampler: str = "sobol") -> Any:
    """Translate a validated :class:`Scene` into the kernel's ``_core.Scene``."""
    v.choice(sampler, "sampler", SAMPLERS)
    cs = _core.Scene()
    _set_camera(cs, scene)
    index: dict[str, int] = {}
    for i, o in enumerate(scene.objects):
        if o.material not in index:
            index[o.material] = _add_material(cs, scene.materials.get(o.material) or Material())
        _ADD_SHAPE[type(o)](cs, o, material=index[o.material], object_id=i)
    for light in scene.lights:
        cs.add_light(position=light.position, power=tuple(c * light.intensity for c in light.color),
                     inverse_square=light.falloff == "inverse_square")
    if scene.environment is not None:
        _set_environment(cs, scene.environment)
    cs.set_options(max_depth=scene.max_depth, rr_depth=scene.rr_depth,
                   sampler=_core.SamplerKind.__members__[sampler],
                   shadows=_core.ShadowMode.__members__[scene.shadows])
    return cs


def _set_camera(cs: Any, scene: Scene) -> None:
    cam = scene.camera
    fwd, right, up = cam.frame()
    cs.set_camera(position=cam.position, fwd=fwd, right=right, up=up, width=scene.width, height=scene.height,
                  projection=_core.Projection.__members__[cam.projection],
                  tan_half_fov=math.tan(math.radians(cam.fov) / 2), ortho_width=cam.width or 1.0,
                  aperture=cam.aperture, aperture_ratio=cam.aperture_ratio,
                  focus_distance=scene.focus_distance(),
                  focus_surface=_core.FocusSurface.__members__[cam.focus_surface],
                  blades=cam.blades, blade_rotation=math.radians(cam.blade_rotation))


def _add_material(cs: Any, m: Material) -> int:
    return cs.add_material(
        diffuse=m.diffuse, diffuse2=m.diffuse2, texture=_core.TextureKind.__members__[m.texture or "none"],
        texture_scale=m.texture_scale, texture_frame=m.texture_frame, bump=m.bump,
        bump_scale=m.bump_scale, specular=m.specular, shininess=m.shininess, reflection=m.reflection,
        transmission=m.transmission, ior=m.ior or 0.0, absorption=m.absorption)


# one kernel call per shape dataclass (the kernel's shape table: cpp/scene.hpp)
_ADD_SHAPE: dict[type, Callable[..., None]] = {
    Sphere: lambda cs, o, **ids: cs.add_sphere(center=o.center, radius=o.radius, **ids),
    Plane: lambda cs, o, **ids: cs.add_plane(point=o.point, normal=o.normal, **ids),
    Blob: lambda cs, o, **ids: cs.add_blob(
        centers=np.asarray(o.centers, dtype=np.float64), strengths=o.strength_array(), radius=o.radius,
        threshold=o.threshold, zones=o.zones, method=_core.BlobMethod.__members__[o.method],
        tolerance=o.tolerance or 0.0, **ids),
}


def _set_environment(cs: Any, env: Any) -> None:
    if env.kind == "constant":
        cs.set_environment_constant(color=env.color)
    elif env.kind in ("latlong", "cubemap"):
        cs.set_environment_image(image=env.image, cubemap=env.kind == "cubemap", scale=env.scale)
    elif env.kind == "sky":
        sun = env.sun_direction or (0.0, 1.0, 0.0)
        sun_color = env.sun_color if env.sun_direction is not None else (0.0, 0.0, 0.0)
        cs.set_environment_sky(zenith=env.zenith, horizon=env.horizon, ground=env.ground, sun_direction=sun,
                               sun_color=sun_color, sun_cos=math.cos(math.radians(env.sun_size)))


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

    Attributes
    ----------
    nonfinite : int
        Samples discarded as non-finite or negative (never expected).
    unresolved : int
        Rays (camera, secondary or shadow) that an exact blob gave up on at
        its iteration cap and treated as misses (never expected either; a
        RuntimeWarning says so when it happens).

    Examples
    --------
    >>> r = Renderer(scene)             # doctest: +SKIP
    >>> r.step(4); preview = r.image    # doctest: +SKIP
    >>> r.step(60); final = r.image     # 64 spp, identical to render(scene, 64)
    """

    def __init__(self, scene: Scene, *, seed: int = 0, threads: Optional[int] = None,
                 sampler: str = "sobol") -> None:
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a lentis.Scene, got {type(scene).__name__}")
        self.scene = scene
        self.seed = v.integer(seed, "seed", lo=0, hi=(1 << 64) - 1)
        self.threads = _threads(threads)
        self.sampler = v.choice(sampler, "sampler", SAMPLERS)
        v.check_memory(scene.width * scene.height * v.RENDER_BYTES_PER_PIXEL,
                       f"a {scene.width} x {scene.height} render")
        # one step at a time: steps from two threads would both read the
        # sample counts before either adds its samples
        self._lock = threading.Lock()
        self._owner: Optional[int] = None
        self._core = build_core_scene(scene, sampler)
        shape = (scene.height, scene.width, 3)
        self._sum = np.zeros(shape, dtype=np.float64)
        self._even = np.zeros(shape, dtype=np.float64)
        #: samples taken so far in each pixel, int64 (H, W)
        self.pixel_spp = np.zeros(shape[:2], dtype=np.int64)
        self.seconds = 0.0
        self.nonfinite = 0
        self.unresolved = 0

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
        buf = np.zeros_like(self._sum)
        even = np.zeros_like(self._even)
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
                stats = self._core.render_pass(buf, int(c), int(c + k), self.seed, self.threads, cb,
                                               active, even)
                self.nonfinite += int(stats["nonfinite"])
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
        self._sum += buf
        self._even += even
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
    def samples_per_second(self) -> float:
        total = float(self.pixel_spp.sum())
        return total / self.seconds if self.seconds > 0 else 0.0


def render(scene: Scene, spp: int = 64, seed: int = 0, threads: Optional[int] = None,
           progress: Union[bool, str, Callable[[int, int], Any]] = "auto", *, sampler: str = "sobol",
           tolerance: Optional[float] = None, min_spp: int = 16,
           return_stats: bool = False) -> Any:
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
        ``unresolved`` (see :class:`Renderer`) and
        ``samples_per_second``.

    Returns
    -------
    numpy.ndarray, or (numpy.ndarray, dict) with ``return_stats``
        float32, shape (height, width, 3), row 0 at the top.
    """
    r = Renderer(scene, seed=seed, threads=threads, sampler=sampler)
    if tolerance is None:
        r.step(spp, progress=progress)
    else:
        r.adapt(tolerance, spp, min_spp=min(min_spp, spp), progress=progress)
    if not return_stats:
        return r.image
    return r.image, {"spp": r.pixel_spp.copy(), "error": r.error(), "seconds": r.seconds,
                     "samples_per_second": r.samples_per_second, "nonfinite": r.nonfinite,
                     "unresolved": r.unresolved}


AOVS = ("depth", "normal", "object")


def render_aovs(scene: Scene, aovs: Sequence[str] = AOVS) -> dict[str, np.ndarray]:
    """Arbitrary output variables from one pinhole ray through each pixel centre.

    ``depth``: float32 (H, W), distance from the camera position along the unit
    centre ray (``inf`` where nothing is hit); ``normal``: float32 (H, W, 3),
    outward unit geometric normal (0 on a miss); ``object``: int32 (H, W),
    index into ``scene.objects`` (-1 on a miss).
    """
    if isinstance(aovs, str):
        aovs = (aovs,)
    for a in aovs:
        v.choice(a, "aovs", AOVS)
    v.check_memory(scene.width * scene.height * v.AOV_BYTES_PER_PIXEL, f"{scene.width} x {scene.height} AOVs")
    depth, normal, obj = build_core_scene(scene).render_aovs()
    out = {"depth": depth, "normal": normal, "object": obj}
    return {a: out[a] for a in aovs}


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
