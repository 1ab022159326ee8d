"""Tone mapping: turn linear high-dynamic-range radiance into displayable values.

The default operator is the exponential curve with automatic exposure from the
Codermind ray tracing tutorial (part 4, "HDR / exposure"). Everything here is
plain numpy and works on ``(H, W, 3)`` RGB or ``(H, W, 4)`` RGBA arrays of
linear light, as produced by the renderer.

Pipeline of :func:`tonemap`::

    x   = exposure * hdr                  (per channel, linear light)
    out = curve(x)                        (exponential / reinhard / linear)
    out = encode(clip(out, 0, 1), gamma)  (sRGB OETF, power law, or none)

Examples
--------
>>> import numpy as np
>>> from lentis.tonemap import tonemap, to_uint8
>>> hdr = np.full((2, 2, 3), 5.0)
>>> ldr = tonemap(hdr, exposure="auto", gamma=None)
>>> bool(np.allclose(ldr, 0.7))
True
>>> to_uint8(ldr)[0, 0].tolist()
[178, 178, 178]
"""

from __future__ import annotations

import math
import numbers
from typing import Optional, Union

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "luminance",
    "auto_exposure",
    "tonemap",
    "to_uint8",
    "to_uint16",
    "CURVES",
]

#: Names accepted by the ``curve`` argument of :func:`tonemap`.
CURVES = ("exponential", "reinhard", "linear")

# Rec. 709 / sRGB primaries, D65 white.
_REC709 = np.array([0.2126, 0.7152, 0.0722])

# sRGB OETF constants (IEC 61966-2-1).
_SRGB_THRESHOLD = 0.0031308
_SRGB_LINEAR_SLOPE = 12.92
_SRGB_A = 0.055
_SRGB_GAMMA = 2.4


# --------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------

def _is_real(value: object) -> bool:
    """True for real numbers (numpy scalars included), False for bools."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def _check_hdr(hdr: ArrayLike) -> NDArray[np.float64]:
    """Validate an HDR image and return it as a float64 array.

    Raises
    ------
    ValueError
        If the shape is not ``(H, W, 3)`` / ``(H, W, 4)`` with ``H, W >= 1``,
        the dtype is not numeric, or any value is non-finite or negative.
    """
    arr = np.asarray(hdr)
    if arr.dtype == np.bool_ or not (
        np.issubdtype(arr.dtype, np.integer) or np.issubdtype(arr.dtype, np.floating)
    ):
        raise ValueError(f"hdr must be a real numeric array, got dtype {arr.dtype}")
    if arr.ndim != 3 or arr.shape[2] not in (3, 4):
        raise ValueError(
            f"hdr must have shape (H, W, 3) or (H, W, 4), got shape {arr.shape}"
        )
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"hdr must have H >= 1 and W >= 1, got shape {arr.shape}")
    arr = arr.astype(np.float64, copy=False)

    bad = ~np.isfinite(arr).all(axis=2)
    n_bad = int(np.count_nonzero(bad))
    if n_bad:
        first = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValueError(
            f"hdr contains {n_bad} non-finite pixel(s) (NaN or inf) out of "
            f"{bad.size}; first at (row, col) = {first}"
        )
    neg = (arr < 0).any(axis=2)
    n_neg = int(np.count_nonzero(neg))
    if n_neg:
        first = tuple(int(i) for i in np.argwhere(neg)[0])
        raise ValueError(
            f"hdr contains {n_neg} pixel(s) with negative values out of "
            f"{neg.size}; first at (row, col) = {first}"
        )
    return arr


def _check_midpoint(midpoint: float) -> float:
    if not _is_real(midpoint) or not math.isfinite(midpoint) or not 0.0 < midpoint < 1.0:
        raise ValueError(f"midpoint must be a float in the open interval (0, 1), got {midpoint!r}")
    return float(midpoint)


def _check_param(name: str, value: float, minimum: float) -> float:
    if not _is_real(value) or not math.isfinite(value) or value < minimum:
        raise ValueError(f"{name} must be a finite float >= {minimum}, got {value!r}")
    return float(value)


def _check_gamma(gamma: Union[str, float, None]) -> Union[str, float, None]:
    """Normalise ``gamma`` to ``"srgb"``, ``None`` (no encoding) or a float."""
    if gamma is None:
        return None
    if isinstance(gamma, str):
        if gamma.lower() == "srgb":
            return "srgb"
        raise ValueError(f"gamma must be 'srgb', a positive float or None, got {gamma!r}")
    if not _is_real(gamma) or not math.isfinite(gamma) or gamma <= 0:
        raise ValueError(f"gamma must be 'srgb', a positive float or None, got {gamma!r}")
    return None if float(gamma) == 1.0 else float(gamma)


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------

def luminance(hdr: ArrayLike) -> NDArray[np.float64]:
    """Rec. 709 relative luminance of a linear RGB image.

    Parameters
    ----------
    hdr : array_like, shape (H, W, 3) or (H, W, 4)
        Linear-light RGB(A) image, finite and non-negative. An alpha channel
        is ignored.

    Returns
    -------
    numpy.ndarray, shape (H, W), float64
        ``0.2126 R + 0.7152 G + 0.0722 B``.

    Raises
    ------
    ValueError
        If ``hdr`` has the wrong shape or contains NaN, inf or negative values.
    """
    arr = _check_hdr(hdr)
    return arr[..., :3] @ _REC709


def auto_exposure(hdr: ArrayLike, midpoint: float = 0.7) -> float:
    """Automatic exposure from the RMS luminance (Codermind tutorial).

    The exposure is chosen so that a pixel whose channels equal the RMS
    luminance of the image lands on ``midpoint`` after the exponential curve::

        exposure = -ln(1 - midpoint) / sqrt(mean(luminance(hdr) ** 2))

    Parameters
    ----------
    hdr : array_like, shape (H, W, 3) or (H, W, 4)
        Linear-light RGB(A) image, finite and non-negative.
    midpoint : float, default 0.7
        Target display value of the RMS luminance, in the open interval (0, 1).

    Returns
    -------
    float
        The exposure multiplier (positive). An all-black image (RMS luminance
        0) returns ``1.0``.

    Raises
    ------
    ValueError
        If ``midpoint`` is not in (0, 1) or ``hdr`` is invalid.
    """
    midpoint = _check_midpoint(midpoint)
    lum = luminance(hdr)
    peak = float(lum.max())
    if peak == 0.0:
        return 1.0
    # Scale by the peak so squaring cannot overflow for huge radiances.
    rms = peak * math.sqrt(float(np.mean(np.square(lum / peak))))
    return -math.log1p(-midpoint) / rms


def _srgb_oetf(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """Exact piecewise sRGB encoding of values in [0, 1]."""
    return np.where(
        v < _SRGB_THRESHOLD,
        _SRGB_LINEAR_SLOPE * v,
        (1.0 + _SRGB_A) * np.power(v, 1.0 / _SRGB_GAMMA) - _SRGB_A,
    )


def tonemap(
    hdr: ArrayLike,
    exposure: Union[float, str] = 1.0,
    curve: str = "exponential",
    gamma: Union[str, float, None] = "srgb",
    midpoint: float = 0.7,
    power: float = 1.0,
    black: float = 0.0,
) -> NDArray[np.float32]:
    """Map a linear HDR image to display values in [0, 1].

    Parameters
    ----------
    hdr : array_like, shape (H, W, 3) or (H, W, 4)
        Linear-light RGB image with ``H, W >= 1``; values must be finite and
        non-negative. For RGBA input the RGB channels are tone mapped and the
        alpha channel is passed through unchanged (clipped to [0, 1]).
    exposure : float or "auto", default 1.0
        Linear multiplier applied to every channel before the curve: a
        positive finite float, or ``"auto"`` for
        ``auto_exposure(hdr, midpoint)``.
    curve : {"exponential", "reinhard", "linear"}, default "exponential"
        Tone curve applied per channel to ``x = exposure * hdr``:

        * ``"exponential"`` -- the tutorial's curve. With
          ``n = -ln(1 - midpoint)``:

          - ``black == 0``: ``1 - exp(-x)`` (``power`` is ignored),
          - ``black > 0``: ``1 - exp(s * x**power / (black + x**(power - 1)))``
            with ``s = -(1 + black / n**(power - 1))``.

          In both cases a channel value ``x == n`` maps exactly to
          ``midpoint``, for any ``power >= 1`` and ``black >= 0`` (at
          ``x = n`` the exponent equals ``-n``). Hence with
          ``exposure="auto"`` a uniform grey image maps to ``midpoint``
          (before gamma encoding). ``power > 1`` with ``black > 0`` darkens
          the toe (deeper shadows) while keeping the midpoint fixed.
        * ``"reinhard"`` -- ``x / (1 + x)``.
        * ``"linear"`` -- ``clip(x, 0, 1)``.
    gamma : "srgb", float or None, default "srgb"
        Display encoding applied after the curve: ``"srgb"`` is the exact
        piecewise sRGB OETF (``12.92 v`` below 0.0031308, else
        ``1.055 v**(1/2.4) - 0.055``); a positive float ``g`` gives
        ``v**(1/g)``; ``None`` or ``1.0`` leaves values linear.
    midpoint : float, default 0.7
        Display value, in (0, 1), of the exponential curve's anchor and the
        target of automatic exposure. Unused by "reinhard"/"linear" with a
        numeric exposure, but still validated.
    power : float, default 1.0
        Toe exponent of the exponential curve, ``>= 1`` (tutorial uses 3).
    black : float, default 0.0
        Black-level term of the exponential curve, ``>= 0`` (tutorial uses
        0.1). ``0`` selects the plain ``1 - exp(-x)`` curve.

    Returns
    -------
    numpy.ndarray, shape like ``hdr``, float32
        Display values clipped to [0, 1].

    Raises
    ------
    ValueError
        Naming the offending parameter: ``hdr`` (shape, size, NaN/inf --
        the message gives the number of non-finite pixels -- or negative
        values), ``exposure``, ``curve``, ``gamma``, ``midpoint``, ``power``
        or ``black``.
    """
    arr = _check_hdr(hdr)
    midpoint = _check_midpoint(midpoint)
    power = _check_param("power", power, 1.0)
    black = _check_param("black", black, 0.0)
    gamma = _check_gamma(gamma)
    if not isinstance(curve, str) or curve not in CURVES:
        raise ValueError(f"curve must be one of {CURVES}, got {curve!r}")

    exposure_value = _exposure_value(arr, exposure, midpoint)
    rgb = arr[..., :3]
    with np.errstate(over="ignore"):
        x = exposure_value * rgb
    # A huge (finite) image times a huge exposure may overflow; saturate
    # instead so the curves below never see inf (which would give inf/inf).
    x = np.minimum(x, np.finfo(np.float64).max)
    out = _curve(x, curve, midpoint, power, black)
    out = np.clip(out, 0.0, 1.0)
    if gamma == "srgb":
        out = _srgb_oetf(out)
    elif gamma is not None:
        out = np.power(out, 1.0 / gamma)
    out = np.clip(out, 0.0, 1.0)

    if arr.shape[2] == 4:
        out = np.concatenate([out, np.clip(arr[..., 3:], 0.0, 1.0)], axis=2)
    return out.astype(np.float32)


def _exposure_value(arr: np.ndarray, exposure: Union[float, str], midpoint: float) -> float:
    """``exposure`` checked, with "auto" resolved to :func:`auto_exposure`."""
    if isinstance(exposure, str):
        if exposure != "auto":
            raise ValueError(
                f"exposure must be a positive finite float or 'auto', got {exposure!r}"
            )
        return auto_exposure(arr, midpoint)
    if not _is_real(exposure) or not math.isfinite(exposure) or exposure <= 0:
        raise ValueError(
            f"exposure must be a positive finite float or 'auto', got {exposure!r}"
        )
    return float(exposure)


def _curve(x: np.ndarray, curve: str, midpoint: float, power: float, black: float) -> np.ndarray:
    """The tone curve of :func:`tonemap` on exposed linear values ``x >= 0`` (not yet clipped)."""
    if curve == "exponential":
        norm_exp = -math.log1p(-midpoint)
        if black == 0.0:
            return -np.expm1(-x)
        # x**p / (b + x**(p-1)) == x / (1 + b * x**(1-p)) for x > 0, and
        # the latter cannot overflow to inf/inf. x == 0 gives 0/inf = 0.
        # s uses the same n**(1-p) so that x == n cancels to -n exactly.
        q = norm_exp ** (1.0 - power)
        s = -(1.0 + black * q)
        # Overflow only ever pushes the exponent to -inf, i.e. out -> 1.
        with np.errstate(divide="ignore", over="ignore"):
            t = x / (1.0 + black * np.power(x, 1.0 - power))
            return -np.expm1(s * t)
    if curve == "reinhard":
        return x / (1.0 + x)
    return x  # linear


_INTEGER_DEPTHS = {np.dtype(np.uint8): 8, np.dtype(np.uint16): 16}


def quantise(img: ArrayLike, bits: int) -> np.ndarray:
    """The one quantiser: a [0, 1] image to ``bits`` (8 or 16) with rounding.

    Values outside [0, 1] are clipped; NaN or inf raise ValueError. An
    integer image (uint8 or uint16) counts as its value over its maximum, so
    it passes unchanged at its own depth and is rescaled to the other.
    """
    dtype = np.uint8 if bits == 8 else np.uint16
    arr = np.asarray(img)
    own = _INTEGER_DEPTHS.get(arr.dtype)
    if own == bits:
        return arr
    arr = arr / float((1 << own) - 1) if own else np.asarray(arr, dtype=np.float64)
    n_bad = int(np.count_nonzero(~np.isfinite(arr)))
    if n_bad:
        raise ValueError(f"img contains {n_bad} non-finite value(s) (NaN or inf)")
    return np.round(np.clip(arr, 0.0, 1.0) * ((1 << bits) - 1)).astype(dtype)


def to_uint8(img: ArrayLike) -> NDArray[np.uint8]:
    """Quantise a [0, 1] image to 8 bits with rounding.

    Parameters
    ----------
    img : array_like
        Display values, any shape; values outside [0, 1] are clipped.

    Returns
    -------
    numpy.ndarray, uint8
        ``np.round(clip(img, 0, 1) * 255)`` (ties round to even).

    Raises
    ------
    ValueError
        If ``img`` contains NaN or inf.
    """
    return quantise(img, 8)


def to_uint16(img: ArrayLike) -> NDArray[np.uint16]:
    """Quantise a [0, 1] image to 16 bits with rounding.

    Parameters
    ----------
    img : array_like
        Display values, any shape; values outside [0, 1] are clipped.

    Returns
    -------
    numpy.ndarray, uint16
        ``np.round(clip(img, 0, 1) * 65535)`` (ties round to even).

    Raises
    ------
    ValueError
        If ``img`` contains NaN or inf.
    """
    return quantise(img, 16)
