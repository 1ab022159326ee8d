"""Jupyter helpers: inline display of renders and an interactive lens explorer.

:class:`Image` wraps a linear HDR render and shows itself in a notebook as a
tonemapped PNG; its text form names the shape, samples per pixel and render
time. :func:`explore` (from :mod:`lentis.explore`) is the aperture/focus
panel: photographic controls over an image re-rendered progressively on a
background thread (:mod:`lentis.progressive`), with click to focus.

PNG encoding goes through OpenImageIO (:func:`lentis.write_image` to a
temporary file whose bytes are read back): OpenImageIO is already a required
dependency, so inline display needs no extra package and shows exactly the
pixels ``lt.write_image("x.png", img)`` would store. Its Python binding has no
in-memory output, and the temporary file costs a few milliseconds for
notebook-sized images. matplotlib is needed only for :func:`plot_row`, and
ipywidgets and ipyevents only for :func:`explore`; all are imported lazily.

>>> import lentis as lt
>>> from lentis.notebook import Image, explore
>>> img = Image.from_render(lt.load_scene("scenes/dof.toml"), spp=16)   # doctest: +SKIP
>>> img                  # shown inline as a PNG; repr: shape, spp, seconds
>>> ex = explore(lt.load_scene("scenes/dof.toml"), physical=True)      # doctest: +SKIP
>>> ex                   # the panel; click the image to focus, ex.focus.value = 6.0 re-renders
"""

from __future__ import annotations

import math
import os
import time
from typing import Any, Optional, Sequence, Union

import numpy as np

from .explore import Explorer, explore
from .io import png_bytes, write_image
from .render import Renderer
from .scene import Scene
from .tonemap import auto_exposure, tonemap

__all__ = ["Image", "png_bytes", "plot_row", "explore", "Explorer"]


# --------------------------------------------------------------------------
# PNG encoding and the Image wrapper
# --------------------------------------------------------------------------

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
