"""Jupyter helpers: inline display of renders and an interactive lens explorer.

:class:`Image` wraps a linear HDR render and shows itself in a notebook as a
tonemapped PNG; its text form names the shape, samples per pixel and render
time. :func:`explore` builds an ipywidgets panel of camera controls (aperture
or f-number, focus distance, blades, exposure, spp) over an image that is
re-rendered progressively on a background thread, cancelling the running
render whenever a control moves.

PNG encoding goes through OpenImageIO (:func:`lentis.write_image` to a
temporary file whose bytes are read back): OpenImageIO is already a required
dependency, so inline display needs no extra package and shows exactly the
pixels ``lt.write_image("x.png", img)`` would store. Its Python binding has no
in-memory output, and the temporary file costs a few milliseconds for
notebook-sized images. matplotlib is needed only for :func:`plot_row`, and
ipywidgets only for :func:`explore`; both are imported lazily.

>>> import lentis as lt
>>> from lentis.notebook import Image, explore
>>> img = Image.from_render(lt.load_scene("scenes/dof.toml"), spp=16)   # doctest: +SKIP
>>> img                  # shown inline as a PNG; repr: shape, spp, seconds
>>> ex = explore(lt.load_scene("scenes/dof.toml"), physical=True)      # doctest: +SKIP
>>> ex                   # the panel; ex.focus.value = 6.0 re-renders
"""

from __future__ import annotations

import math
import os
import tempfile
import threading
import time
from typing import Any, Optional, Sequence, Union

import numpy as np

from .io import write_image
from .render import Renderer, RenderCancelled, render_aovs
from .scene import Scene
from .tonemap import auto_exposure, tonemap

__all__ = ["Image", "png_bytes", "plot_row", "explore", "Explorer"]


# --------------------------------------------------------------------------
# PNG encoding and the Image wrapper
# --------------------------------------------------------------------------

def png_bytes(ldr: Any) -> bytes:
    """Encode a display image (float in [0, 1], uint8 or uint16; (H, W) or (H, W, C)) as PNG bytes.

    Uses OpenImageIO through :func:`lentis.write_image`, via a temporary file.
    """
    fd, path = tempfile.mkstemp(suffix=".png", prefix="lentis-")
    os.close(fd)
    try:
        write_image(path, ldr)
        with open(path, "rb") as f:
            return f.read()
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass


_TONEMAP_KEYS = ("exposure", "curve", "gamma", "midpoint", "power", "black")


class Image:
    """A linear HDR render that displays itself inline in Jupyter.

    Parameters
    ----------
    hdr : array_like, (H, W, 3) or (H, W, 4)
        Linear radiance, as returned by :func:`lentis.render`.
    spp : int or None
        Samples per pixel it was rendered with (shown in the repr).
    seconds : float or None
        Render time in seconds (shown in the repr).
    exposure : float or "auto"
        Exposure of the inline display; this and the other keywords
        (``curve``, ``gamma``, ``midpoint``, ``power``, ``black``) are the
        defaults of :meth:`tonemapped`, see :func:`lentis.tonemap`.
    title : str or None
        A label for the repr.

    Examples
    --------
    >>> img = Image(lt.render(scene, spp=16), spp=16)   # doctest: +SKIP
    >>> img                                             # a PNG inline
    >>> img.array.shape, img.tonemapped(exposure=2.0).max()  # doctest: +SKIP
    """

    def __init__(self, hdr: Any, spp: Optional[int] = None, seconds: Optional[float] = None,
                 exposure: Union[float, str] = "auto", *, curve: str = "exponential",
                 gamma: Union[str, float, None] = "srgb", midpoint: float = 0.7, power: float = 1.0,
                 black: float = 0.0, title: Optional[str] = None) -> None:
        if isinstance(hdr, Image):
            hdr = hdr.array
        arr = np.asarray(hdr)
        if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
            raise ValueError(f"hdr must have shape (H, W, 3) or (H, W, 4), got shape {arr.shape}")
        arr = np.array(arr, dtype=np.float32)  # a private copy
        arr.setflags(write=False)
        self._array = arr
        if spp is not None and (isinstance(spp, bool) or int(spp) != spp or spp < 1):
            raise ValueError(f"spp must be a positive integer or None, got {spp!r}")
        if seconds is not None and not (isinstance(seconds, (int, float)) and math.isfinite(seconds)
                                        and seconds >= 0):
            raise ValueError(f"seconds must be a finite number >= 0 or None, got {seconds!r}")
        self.spp = None if spp is None else int(spp)
        self.seconds = None if seconds is None else float(seconds)
        self.title = title
        self._tonemap = dict(exposure=exposure, curve=curve, gamma=gamma, midpoint=midpoint,
                             power=power, black=black)
        self.tonemapped()  # validate the display parameters now, not at display time
        self._png: Optional[bytes] = None

    @classmethod
    def from_render(cls, scene: Scene, spp: int = 64, *, seed: int = 0, threads: Optional[int] = None,
                    sampler: str = "sobol", progress: Any = False, **display: Any) -> "Image":
        """Render ``scene`` (like :func:`lentis.render`) and wrap the result with its spp and time."""
        r = Renderer(scene, seed=seed, threads=threads, sampler=sampler)
        t0 = time.perf_counter()
        r.step(spp, progress=progress)
        return cls(r.image, spp=r.spp, seconds=time.perf_counter() - t0, **display)

    # -- data ----------------------------------------------------------------
    @property
    def array(self) -> np.ndarray:
        """The HDR pixels, float32 (H, W, C), read-only."""
        return self._array

    @property
    def shape(self) -> tuple[int, ...]:
        return self._array.shape

    @property
    def height(self) -> int:
        return self._array.shape[0]

    @property
    def width(self) -> int:
        return self._array.shape[1]

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        a = self._array
        if dtype is not None:
            a = a.astype(dtype)
        return a.copy() if copy else a

    def tonemapped(self, **kw: Any) -> np.ndarray:
        """:func:`lentis.tonemap` of the array, float32 in [0, 1]; keywords override the defaults."""
        unknown = set(kw) - set(_TONEMAP_KEYS)
        if unknown:
            raise TypeError(f"unknown tonemap argument(s): {', '.join(sorted(unknown))}")
        return tonemap(self._array, **{**self._tonemap, **kw})

    def exposure_value(self) -> float:
        """The numeric exposure the display uses (resolves ``"auto"``)."""
        e = self._tonemap["exposure"]
        return auto_exposure(self._array, self._tonemap["midpoint"]) if e == "auto" else float(e)

    def png(self, **kw: Any) -> bytes:
        """PNG bytes of :meth:`tonemapped` (8 bit)."""
        if kw:
            return png_bytes(self.tonemapped(**kw))
        if self._png is None:
            self._png = png_bytes(self.tonemapped())
        return self._png

    def save(self, path: Union[str, "os.PathLike[str]"], **kw: Any) -> None:
        """Write the HDR array (.exr, .hdr) or the tonemapped image (other extensions)."""
        ext = os.path.splitext(os.fspath(path))[1].lower()
        write_image(path, self._array if ext in (".exr", ".hdr") else self.tonemapped(**kw))

    # -- display -------------------------------------------------------------
    def _repr_png_(self) -> bytes:
        return self.png()

    def __repr__(self) -> str:
        h, w, c = self._array.shape
        parts = [f"{w}x{h}", f"shape={self._array.shape}"]
        parts.append(f"spp={self.spp}" if self.spp is not None else "spp=?")
        if self.seconds is not None:
            parts.append(f"seconds={self.seconds:.3g}")
        e = self._tonemap["exposure"]
        parts.append(f"exposure={e!r}" if isinstance(e, str) else f"exposure={e:.4g}")
        head = f"{self.title!r}, " if self.title else ""
        return f"lentis.notebook.Image({head}{', '.join(parts)})"


def plot_row(images: Sequence[Any], titles: Optional[Sequence[str]] = None, *, height: float = 2.6,
             suptitle: Optional[str] = None, cmap: str = "viridis", **tonemap_kw: Any) -> Any:
    """A matplotlib figure showing images side by side (HDR arrays or :class:`Image`).

    HDR arrays are tonemapped with ``tonemap_kw`` (default automatic
    exposure); :class:`Image` objects with their own settings overridden by
    ``tonemap_kw``. 2-D arrays are shown as data with ``cmap``. Returns the figure.
    """
    import matplotlib.pyplot as plt

    n = len(images)
    if n == 0:
        raise ValueError("images must not be empty")
    if titles is not None and len(titles) != n:
        raise ValueError(f"titles must have one entry per image ({n}), got {len(titles)}")
    aspect = [np.shape(im)[1] / np.shape(im)[0] for im in images]
    fig, axes = plt.subplots(1, n, figsize=(height * sum(aspect) + 0.1 * n, height + (0.5 if suptitle else 0.3)),
                             squeeze=False, constrained_layout=True)
    for k, (ax, im) in enumerate(zip(axes[0], images)):
        if isinstance(im, Image):
            ax.imshow(im.tonemapped(**tonemap_kw))
        elif np.ndim(im) == 2:
            ax.imshow(im, cmap=cmap)
        else:
            ax.imshow(tonemap(im, **{"exposure": "auto", **tonemap_kw}))
        ax.set_xticks([])
        ax.set_yticks([])
        if titles is not None:
            ax.set_title(titles[k], fontsize=9)
    if suptitle:
        fig.suptitle(suptitle)
    return fig


# --------------------------------------------------------------------------
# the explorer
# --------------------------------------------------------------------------

def _pow2_options(*extra: int) -> list[int]:
    return sorted({1 << k for k in range(13)} | {int(e) for e in extra})


class Explorer:
    """An ipywidgets panel over a progressively re-rendered scene; build it with :func:`explore`.

    Widgets (all public attributes, so code and tests can drive them):
    ``aperture`` (lens radius, scene units), ``f_number`` (only with
    ``physical=True``; sets ``aperture``), ``focus`` (focus-plane distance,
    log scale), ``focus_object`` (focus on a named object: the click-to-focus
    stand-in), ``blades`` (0 = round, 3..12), ``blade_rotation`` (degrees),
    ``exposure`` (stops relative to the base exposure; re-tonemaps without
    re-rendering), ``spp`` (final samples per pixel), ``image``
    (``ipywidgets.Image`` holding PNG bytes), ``status`` and ``progress``.

    Rendering: a request is made whenever a render control changes. One
    daemon worker thread serves the newest request: a preview at
    ``preview_scale`` of the size with ``preview_spp`` samples, then the
    full size, progressively (``preview_spp`` samples, then doubling the
    total until ``spp``), publishing the image after every step. The
    progress callback of :meth:`lentis.Renderer.step` returns True as soon
    as a newer request exists, which cancels the kernel's render
    (:class:`lentis.RenderCancelled`) within about 50 ms; the worker then
    starts on the newest settings. Intermediate requests are never rendered
    (changes coalesce). Stale images are never published.

    Counters: ``started``, ``cancelled`` and ``finished`` count requests
    that began rendering, were abandoned for a newer one, and reached the
    full ``spp``; ``published`` counts images shown. ``hdr`` is the HDR
    array on display and ``shown`` describes it (settings, stage, spp).
    """

    def __init__(self, scene: Scene, *, spp: int = 64, preview_scale: float = 0.25, preview_spp: int = 2,
                 seed: int = 0, threads: Optional[int] = None, sampler: str = "sobol",
                 physical: bool = False, sensor_width_mm: float = 36.0,
                 max_aperture: Optional[float] = None, focus_range: Optional[tuple[float, float]] = None,
                 exposure: Union[float, str] = "auto", autostart: bool = True) -> None:
        import ipywidgets as w

        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a lentis.Scene, got {type(scene).__name__}")
        if scene.camera.projection != "perspective":
            raise ValueError("camera.projection: explore() needs a perspective (thin-lens) camera")
        if not (isinstance(spp, int) and 1 <= spp <= 1 << 20):
            raise ValueError(f"spp must be an integer in [1, 2^20], got {spp!r}")
        if not (isinstance(preview_spp, int) and preview_spp >= 1):
            raise ValueError(f"preview_spp must be an integer >= 1, got {preview_spp!r}")
        if not (isinstance(preview_scale, (int, float)) and 0 < preview_scale <= 1):
            raise ValueError(f"preview_scale must be in (0, 1], got {preview_scale!r}")
        if exposure != "auto" and not (isinstance(exposure, (int, float)) and exposure > 0):
            raise ValueError(f"exposure must be 'auto' or a positive number, got {exposure!r}")
        self.scene = scene
        self.seed, self.threads, self.sampler = seed, threads, sampler
        self.preview_scale, self.preview_spp = float(preview_scale), preview_spp
        self.base_exposure = exposure
        Renderer(scene.replace(width=1, height=1), seed=seed, threads=threads, sampler=sampler)  # validate

        cam = scene.camera
        fd = scene.focus_distance()
        self._focal_mm = sensor_width_mm / (2 * math.tan(math.radians(cam.fov) / 2))
        amax = max_aperture if max_aperture is not None else max(4 * cam.aperture, fd / 20)
        if physical:
            amax = max(amax, self._focal_mm / 1000 / 2)  # room for f/1
        lo, hi = focus_range if focus_range is not None else self._focus_range(fd)
        lo, hi = min(lo, fd), max(hi, fd)
        style = {"description_width": "90px"}
        lay = w.Layout(width="330px")

        self.aperture = w.FloatSlider(value=cam.aperture, min=0.0, max=amax, step=amax / 400,
                                      readout_format=".4g", description="aperture", style=style, layout=lay,
                                      continuous_update=True, tooltip="lens radius, scene units")
        self.f_number: Optional[Any] = None
        if physical:
            n0 = self._n_of(cam.aperture)
            self.f_number = w.FloatLogSlider(value=min(max(n0, 1.0), 64.0), base=2, min=0, max=6, step=1 / 6,
                                             readout_format=".2g", description="f-number", style=style,
                                             layout=lay)
        self.focus = w.FloatLogSlider(value=fd, base=10, min=math.log10(lo), max=math.log10(hi),
                                      step=(math.log10(hi) - math.log10(lo)) / 400, readout_format=".4g",
                                      description="focus", style=style, layout=lay)
        names = [o.name for o in scene.objects if o.name is not None and type(o).__name__ != "Plane"]
        self.focus_object = w.Dropdown(options=[("(slider)", None)] + [(n, n) for n in names], value=None,
                                       description="focus on", style=style, layout=lay)
        self.blades = w.SelectionSlider(options=[0] + list(range(3, 13)) + ([cam.blades] if cam.blades > 12 else []),
                                        value=cam.blades, description="blades", style=style, layout=lay)
        self.blade_rotation = w.FloatSlider(value=cam.blade_rotation % 360, min=0, max=360, step=1,
                                            description="rotation", style=style, layout=lay)
        self.exposure = w.FloatSlider(value=0.0, min=-8, max=8, step=0.25, description="exposure EV",
                                      style=style, layout=lay)
        self.spp = w.SelectionSlider(options=_pow2_options(spp), value=spp, description="spp",
                                     style=style, layout=lay)
        self.image = w.Image(format="png", width=str(scene.width), height=str(scene.height))
        self.status = w.HTML(value="")
        self.progress = w.FloatProgress(value=0.0, min=0.0, max=1.0, layout=w.Layout(width="330px"))

        self._cond = threading.Condition()
        self._show_lock = threading.Lock()
        self._request = 0          # generation of the newest settings
        self._served = 0           # newest generation the worker has finished with
        self._busy = False
        self._closed = False
        self._syncing = False
        self.started = self.cancelled = self.finished = self.published = 0
        self.error: Optional[BaseException] = None
        self.hdr: Optional[np.ndarray] = None
        self.shown: Optional[dict[str, Any]] = None
        self.history: list[dict[str, Any]] = []   # every published image's info (last 1000)
        self._depth: Optional[np.ndarray] = None

        for s in (self.aperture, self.focus, self.blades, self.blade_rotation, self.spp):
            s.observe(self._on_render_control, names="value")
        self.exposure.observe(lambda _c: self._show(), names="value")
        self.focus_object.observe(self._on_focus_object, names="value")
        if self.f_number is not None:
            self.f_number.observe(self._on_f_number, names="value")
            self.aperture.observe(self._on_aperture_for_n, names="value")

        controls = [self.aperture] + ([self.f_number] if self.f_number is not None else []) + \
                   [self.focus, self.focus_object, self.blades, self.blade_rotation, self.exposure, self.spp]
        half = (len(controls) + 1) // 2
        self.widget = w.VBox([self.image,
                              w.HBox([w.VBox(controls[:half]), w.VBox(controls[half:])]),
                              w.HBox([self.progress, self.status])])
        self._thread = threading.Thread(target=self._loop, name="lentis-explore", daemon=True)
        self._thread.start()
        if autostart:
            self.refresh()

    # -- geometry helpers ----------------------------------------------------
    def _n_of(self, aperture: float) -> float:
        return math.inf if aperture <= 0 else self._focal_mm / 1000 / (2 * aperture)

    def _plane_depths(self, scene: Scene) -> np.ndarray:
        """Focus-plane distance (depth along fwd) of the centre ray's hit in each pixel, inf on a miss."""
        depth = render_aovs(scene, ("depth",))["depth"].astype(np.float64)
        cam = scene.camera
        t = math.tan(math.radians(cam.fov) / 2)
        j, i = np.mgrid[0:scene.height, 0:scene.width]
        sx = (2 * (i + 0.5) / scene.width - 1) * t
        sy = (1 - 2 * (j + 0.5) / scene.height) * t * scene.height / scene.width
        cos = 1 / np.sqrt(1 + sx * sx + sy * sy)   # fwd . unit direction
        return depth * cos

    def _focus_range(self, fd: float) -> tuple[float, float]:
        w = max(1, round(self.scene.width * 0.25))
        h = max(1, round(self.scene.height * 0.25))
        z = self._plane_depths(self.scene.replace(width=w, height=h))
        z = z[np.isfinite(z) & (z > 0)]
        if z.size == 0:
            return fd / 10, fd * 10
        lo = 0.5 * min(fd, float(np.percentile(z, 1)))
        hi = 1.5 * max(fd, float(np.percentile(z, 99)))
        return max(lo, fd * 1e-3), max(hi, lo * 10)

    # -- settings ------------------------------------------------------------
    @property
    def settings(self) -> dict[str, Any]:
        """The render settings the controls describe now."""
        return {"aperture": float(self.aperture.value), "focus_distance": float(self.focus.value),
                "blades": int(self.blades.value), "blade_rotation": float(self.blade_rotation.value),
                "spp": int(self.spp.value)}

    def scene_for(self, settings: Optional[dict[str, Any]] = None, scale: float = 1.0) -> Scene:
        """The scene with the camera of ``settings`` (default: the current controls), optionally scaled."""
        s = self.settings if settings is None else {**self.settings, **settings}
        cam = self.scene.camera.replace(aperture=s["aperture"], focus_distance=s["focus_distance"],
                                        focus_on=None, blades=s["blades"], blade_rotation=s["blade_rotation"])
        if scale == 1.0:
            return self.scene.replace(camera=cam)
        return self.scene.replace(camera=cam, width=max(1, round(self.scene.width * scale)),
                                  height=max(1, round(self.scene.height * scale)))

    def exposure_value(self, hdr: Optional[np.ndarray] = None) -> float:
        """The numeric exposure of the display: base (auto or given) times 2**EV."""
        hdr = self.hdr if hdr is None else hdr
        if self.base_exposure == "auto":
            base = auto_exposure(hdr) if hdr is not None else 1.0
        else:
            base = float(self.base_exposure)
        return base * 2.0 ** float(self.exposure.value)

    def focus_at(self, x: float, y: float) -> float:
        """Set the focus to the depth seen at pixel (x, y) of the full image (x right, y down).

        The stand-in for click-to-focus (``ipywidgets.Image`` has no click
        events): returns the new focus distance, or raises ValueError where
        the centre ray hits nothing.
        """
        if self._depth is None:
            self._depth = self._plane_depths(self.scene)
        i, j = int(x), int(y)
        if not (0 <= i < self.scene.width and 0 <= j < self.scene.height):
            raise ValueError(f"pixel ({x}, {y}) lies outside the {self.scene.width}x{self.scene.height} image")
        z = float(self._depth[j, i])
        if not (math.isfinite(z) and z > 0):
            raise ValueError(f"nothing is hit at pixel ({x}, {y})")
        self.focus.value = z
        return float(self.focus.value)

    # -- observers -----------------------------------------------------------
    def _on_render_control(self, _change: Any) -> None:
        if self.focus_object.value is not None and _change.get("owner") is self.focus and not self._syncing:
            self._syncing = True
            try:
                self.focus_object.value = None
            finally:
                self._syncing = False
        self.refresh()

    def _on_focus_object(self, change: Any) -> None:
        name = change["new"]
        if name is None or self._syncing:
            return
        d = self.scene.camera.depth_of(self.scene.object_named(name).centroid())
        if d > 0:
            self._syncing = True
            try:
                self.focus.value = d
            finally:
                self._syncing = False

    def _on_f_number(self, change: Any) -> None:
        if self._syncing:
            return
        self._syncing = True
        try:
            self.aperture.value = self._focal_mm / 1000 / (2 * float(change["new"]))
        finally:
            self._syncing = False

    def _on_aperture_for_n(self, change: Any) -> None:
        if self._syncing or self.f_number is None:
            return
        self._syncing = True
        try:
            self.f_number.value = min(max(self._n_of(float(change["new"])), 1.0), 64.0)
        finally:
            self._syncing = False

    # -- rendering -----------------------------------------------------------
    def refresh(self) -> None:
        """Request a render of the current settings (cancelling the running one)."""
        with self._cond:
            if self._closed:
                raise RuntimeError("this explorer is closed")
            self._request += 1
            self._cond.notify_all()

    def _stale(self, gen: int) -> bool:
        return self._closed or self._request != gen

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._closed and self._served >= self._request:
                    self._cond.wait()
                if self._closed:
                    return
                gen = self._request
                self._busy = True
            try:
                self._render(gen)
            except BaseException as e:  # noqa: BLE001 - reported through .error and wait()
                self.error = e
                self.status.value = f"<b>error</b>: {type(e).__name__}: {e}"
            finally:
                with self._cond:
                    self._busy = False
                    self._served = max(self._served, gen)
                    self._cond.notify_all()

    def _render(self, gen: int) -> None:
        settings = self.settings
        self.started += 1
        t0 = time.perf_counter()

        def cb(done: int, total: int) -> bool:
            self.progress.value = done / max(total, 1)
            return self._stale(gen)

        stages: list[tuple[str, Scene, list[int]]] = []
        total = settings["spp"]
        if self.preview_scale < 1:
            stages.append(("preview", self.scene_for(settings, self.preview_scale), [min(self.preview_spp, total)]))
        steps, done = [], 0
        while done < total:
            k = min(max(done, min(self.preview_spp, total)), total - done)
            steps.append(k)
            done += k
        stages.append(("full", self.scene_for(settings), steps))
        try:
            for stage, sc, steps in stages:
                r = Renderer(sc, seed=self.seed, threads=self.threads, sampler=self.sampler)
                for k in steps:
                    if self._stale(gen):
                        raise RenderCancelled("superseded")
                    self.status.value = f"rendering {stage} {sc.width}x{sc.height}, {r.spp + k} spp ..."
                    r.step(k, progress=cb)
                    final = stage == "full" and r.spp == total
                    info = {"generation": gen, "stage": "final" if final else stage, "width": sc.width,
                            "height": sc.height, "spp": r.spp, "seconds": time.perf_counter() - t0,
                            "settings": dict(settings)}
                    self._publish(gen, r.image, info)
        except RenderCancelled:
            self.cancelled += 1
            return
        self.finished += 1

    def _publish(self, gen: int, hdr: np.ndarray, info: dict[str, Any]) -> None:
        with self._cond:
            if self._stale(gen):
                return
            self.hdr = hdr
            self.shown = info
            self.history.append(info)
            del self.history[:-1000]
            self.published += 1
        self._show()
        s = info["settings"]
        n = f", f/{self._n_of(s['aperture']):.2g}" if self.f_number is not None and s["aperture"] > 0 else ""
        self.status.value = (f"{info['stage']} {info['width']}x{info['height']}, {info['spp']} spp, "
                             f"{info['seconds']:.2f} s &nbsp; aperture {s['aperture']:.4g}{n}, "
                             f"focus {s['focus_distance']:.4g}, blades {s['blades']}")

    def _show(self) -> None:
        """Tonemap the HDR on display with the current exposure into the image widget."""
        with self._show_lock:
            hdr = self.hdr
            if hdr is None:
                return
            self.image.value = png_bytes(tonemap(hdr, exposure=self.exposure_value(hdr)))

    # -- waiting, display, closing -------------------------------------------
    def wait(self, timeout: Optional[float] = None) -> bool:
        """Wait until the newest request is fully rendered (or abandoned); False on timeout.

        Re-raises an exception the worker met.
        """
        with self._cond:
            ok = self._cond.wait_for(lambda: self._closed or (not self._busy and self._served >= self._request),
                                     timeout)
        if self.error is not None:
            err, self.error = self.error, None
            raise err
        return ok

    @property
    def busy(self) -> bool:
        with self._cond:
            return self._busy or self._served < self._request

    @property
    def counters(self) -> dict[str, int]:
        return {"started": self.started, "cancelled": self.cancelled, "finished": self.finished,
                "published": self.published}

    def close(self, timeout: float = 10.0) -> None:
        """Cancel any render, stop the worker thread and close the widgets."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout)
        for wd in (self.widget, self.image, self.status, self.progress, self.aperture, self.f_number,
                   self.focus, self.focus_object, self.blades, self.blade_rotation, self.exposure, self.spp):
            if wd is not None:
                wd.close()

    def __enter__(self) -> "Explorer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _repr_mimebundle_(self, **kw: Any) -> Any:
        return self.widget._repr_mimebundle_(**kw)

    def __repr__(self) -> str:
        s = self.settings
        return (f"lentis.notebook.Explorer({self.scene.width}x{self.scene.height}, aperture={s['aperture']:.4g}, "
                f"focus={s['focus_distance']:.4g}, blades={s['blades']}, spp={s['spp']}, "
                f"started={self.started}, cancelled={self.cancelled}, finished={self.finished})")


def explore(scene: Scene, *, spp: int = 64, preview_scale: float = 0.25, preview_spp: int = 2,
            seed: int = 0, threads: Optional[int] = None, sampler: str = "sobol", physical: bool = False,
            sensor_width_mm: float = 36.0, max_aperture: Optional[float] = None,
            focus_range: Optional[tuple[float, float]] = None, exposure: Union[float, str] = "auto",
            autostart: bool = True) -> Explorer:
    """An interactive depth-of-field panel (ipywidgets) over ``scene``; see :class:`Explorer`.

    Parameters
    ----------
    scene : Scene
        Any scene with a perspective camera.
    spp : int
        Samples per pixel of the final full-size image (the ``spp`` slider's start).
    preview_scale, preview_spp : float, int
        Size factor and samples of the first, quick preview (1 disables it).
    seed, threads, sampler :
        As for :func:`lentis.render`; the final image equals
        ``lt.render(explorer.scene_for(), spp, seed)``.
    physical : bool
        Add an f-number slider (scene units are metres; the focal length is
        derived from the field of view and ``sensor_width_mm``, the inverse of
        :meth:`lentis.Camera.physical`).
    max_aperture : float or None
        Top of the aperture slider (default: the larger of 4x the camera's
        aperture and focus distance / 20).
    focus_range : (float, float) or None
        Focus slider range (default: from the depths the camera sees).
    exposure : float or "auto"
        Base exposure; the ``exposure`` slider adds stops to it.
    autostart : bool
        Start rendering at once.

    Returns
    -------
    Explorer
        Displays as the panel; its widgets, ``wait``, counters and ``hdr`` are public.
    """
    return Explorer(scene, spp=spp, preview_scale=preview_scale, preview_spp=preview_spp, seed=seed,
                    threads=threads, sampler=sampler, physical=physical, sensor_width_mm=sensor_width_mm,
                    max_aperture=max_aperture, focus_range=focus_range, exposure=exposure, autostart=autostart)
