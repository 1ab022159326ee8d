"""Denoising with Intel Open Image Denoise, through the ``pyoidn`` package.

An optional dependency: ``pip install 'lentis[denoise]'``. :func:`denoise`
takes a linear HDR render and, optionally, its albedo and normal passes
(:func:`lentis.render_with_aovs` traces them from the image's own paths,
so they are blurred by the lens like the image); :func:`lentis.render` and
:class:`lentis.Renderer` call it with ``denoise=True``.

A denoiser trades noise for bias: its output is not the mean of more
samples, and at high sample counts its error against a converged render
levels off (``benchmarks/results/denoise.md`` measures it).
"""

from __future__ import annotations

import threading
from typing import Any, Optional

import numpy as np

from . import _validate as v

__all__ = ["denoise", "available", "warm_up", "QUALITIES"]

#: Open Image Denoise's quality modes.
QUALITIES = ("high", "balanced", "fast")
#: Quality of the prefilter of the albedo and normal: measured on codermind4
#: and dof (320x240, 4 and 16 spp), "fast" gives the final image the error of
#: "high" (within 1 %) in 0.4 times the time (Open Image Denoise 2.5, CPU).
PREFILTER_QUALITY = "fast"
#: Pixels of mirrored border added on every side before filtering (and cut
#: off after): Open Image Denoise's network darkens or tints the pixels at
#: the image's corners (measured: a constant 0.223 image with a constant
#: albedo comes back 0.17 off at the corner of 160x120, 0.04 at 320x240);
#: with 16 mirrored pixels the deviation is under 1e-3, and the RMSE of the
#: denoised 16-spp renders of the tests falls 3-12 %.
BORDER = 16


def available() -> bool:
    """Whether Open Image Denoise (pyoidn) can be imported."""
    try:
        require()
    except ImportError:
        return False
    return True


_warm = threading.Event()
_warm_lock = threading.Lock()
_warm_thread: Optional[threading.Thread] = None


def warm_up() -> threading.Event:
    """Build Open Image Denoise's device and filter on a background thread, once a process.

    The first filter of a process costs a one-off set-up (loading the
    network; 1-4 s measured on a shared 2-core machine), which an
    interactive preview must not spend on its UI thread or in the middle of
    a slider drag. Returns an event that is set when the warm-up is over
    (successful or not: a failure shows again at the next :func:`denoise`).
    """
    global _warm_thread
    with _warm_lock:
        if _warm_thread is None:
            _warm_thread = threading.Thread(target=_warm_run, name="lentis-denoise-warm-up", daemon=True)
            _warm_thread.start()
    return _warm


def _warm_run() -> None:
    try:
        flat = np.full((8, 8, 3), 0.5, np.float32)
        denoise(flat, flat, flat - 0.5)
    except Exception:  # noqa: BLE001 - reported by the caller's own denoise()
        pass
    finally:
        _warm.set()


def require() -> Any:
    """The pyoidn module, or an ImportError that names the extra to install."""
    try:
        import pyoidn
    except ImportError as e:
        raise ImportError("denoising needs Open Image Denoise: pip install 'lentis[denoise]' "
                          f"(the pyoidn package; {e})") from e
    return pyoidn


def _padded(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(np.pad(a, ((BORDER, BORDER), (BORDER, BORDER), (0, 0)), mode="symmetric"))


def _cropped(a: Any) -> np.ndarray:
    return np.asarray(a, dtype=np.float32)[BORDER:-BORDER, BORDER:-BORDER]


def _plane(a: Any, name: str, shape: Optional[tuple[int, ...]], lo: float, hi: float) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[2] != 3 or min(arr.shape[:2]) < 1:
        v.fail(name, f"must have shape (H, W, 3), got {arr.shape}")
    if shape is not None and arr.shape != shape:
        v.fail(name, f"must have the image's shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        v.fail(name, "must be finite (no NaN or inf)")
    # (a mean of unit normals may pass 1 by a rounding error: tolerated and clipped)
    if arr.min() < lo - 1e-4 or arr.max() > hi + 1e-4:
        v.fail(name, f"must lie in [{lo}, {hi}], got [{arr.min():g}, {arr.max():g}]")
    return np.ascontiguousarray(np.clip(arr, lo, hi))


# The prefilter's pyoidn device and its filters by image name, made on first
# use and kept (creating a filter costs more than running it); one at a time.
_prefilters: dict[str, Any] = {}
_lock = threading.Lock()


def _prefiltered(pyoidn: Any, name: str, image: np.ndarray, quality: str) -> np.ndarray:
    """An auxiliary image denoised by itself (Open Image Denoise's prefiltering)."""
    with _lock:
        if "device" not in _prefilters:
            device = pyoidn.Device()
            device.commit()
            _prefilters["device"] = device
        flt, src, out, q = _prefilters.get(name, (None, None, None, None))
        if flt is None or src.shape != image.shape or q != quality:
            # a new filter only for a new size or quality: a commit costs more than a run
            if flt is not None:
                flt.release()
            flt = pyoidn.Filter(_prefilters["device"], "RT")
            src, out = np.empty_like(image), np.empty_like(image)
            flt.set_image(name, src, pyoidn.OIDN_FORMAT_FLOAT3)
            flt.set_image("output", out, pyoidn.OIDN_FORMAT_FLOAT3)
            flt.set_quality({"high": pyoidn.OIDN_QUALITY_HIGH, "balanced": pyoidn.OIDN_QUALITY_BALANCED,
                             "fast": pyoidn.OIDN_QUALITY_FAST}[quality])
            flt.commit()
            _prefilters[name] = (flt, src, out, quality)
        np.copyto(src, image)
        flt.execute()
        result = out.copy()
    return np.ascontiguousarray(np.clip(np.nan_to_num(result), -1.0 if name == "normal" else 0.0, 1.0))


def denoise(hdr: Any, albedo: Any = None, normal: Any = None, quality: str = "high", *,
            prefilter: bool = False) -> np.ndarray:
    """Denoise a linear HDR image with Open Image Denoise's ``RT`` filter.

    Parameters
    ----------
    hdr : array_like, (H, W, 3)
        Linear radiance, finite and >= 0 (a :func:`lentis.render` result).
    albedo : array_like (H, W, 3) in [0, 1], optional
        The ``albedo`` pass of :func:`lentis.render_with_aovs`.
    normal : array_like (H, W, 3) in [-1, 1], optional
        The ``feature_normal`` pass; Open Image Denoise takes a normal only
        together with an albedo.
    quality : {"high", "balanced", "fast"}
    prefilter : bool
        Denoise the albedo and normal first (at :data:`PREFILTER_QUALITY`)
        and pass them as noise-free, Open Image Denoise's advice for final
        frames: a lower error where the passes are noisy (textures blurred
        by the lens), for three to four times the time
        (``benchmarks/results/denoise.md``).

    Returns
    -------
    numpy.ndarray
        float32 (H, W, 3), finite and >= 0 (the network's rare small
        negative outputs are clamped to 0).

    Raises
    ------
    ImportError
        pyoidn is not installed (the message names ``lentis[denoise]``).
    ValueError
        A bad shape or value, a normal without an albedo, or an unknown quality.
    """
    quality = v.choice(quality, "quality", QUALITIES)
    color = _plane(hdr, "hdr", None, 0.0, np.inf)
    aux = {}
    if albedo is not None:
        aux["albedo"] = _plane(albedo, "albedo", color.shape, 0.0, 1.0)
    if normal is not None:
        if albedo is None:
            v.fail("normal", "needs an albedo too (Open Image Denoise takes a normal only with an albedo)")
        aux["normal"] = _plane(normal, "normal", color.shape, -1.0, 1.0)
    pyoidn = require()
    color, aux = _padded(color), {k: _padded(a) for k, a in aux.items()}
    if prefilter:
        aux = {k: _prefiltered(pyoidn, k, a, PREFILTER_QUALITY) for k, a in aux.items()}
    out = pyoidn.denoise(color, aux.get("albedo"), aux.get("normal"), hdr=True, quality=quality,
                         clean_aux=prefilter and bool(aux))
    out = np.nan_to_num(_cropped(out), nan=0.0, posinf=0.0)
    return np.maximum(out, 0.0)
