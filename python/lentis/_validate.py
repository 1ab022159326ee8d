"""Field validation shared by every scene dataclass and the scene loader.

Each checker takes the value and the dotted name of the field it belongs to
(``"camera.fov"``, ``"objects[2].radius"``) and either returns the normalised
value or raises :class:`ValueError` whose message starts with that name and
states the allowed range.
"""

from __future__ import annotations

import math
import numbers
from typing import Any, Optional, Sequence

import numpy as np

Vec3 = tuple[float, float, float]


def fail(field: str, message: str) -> None:
    raise ValueError(f"{field}: {message}")


def real(value: Any, field: str, *, lo: Optional[float] = None, hi: Optional[float] = None,
         lo_open: bool = False, hi_open: bool = False) -> float:
    """A finite real number, optionally within [lo, hi] (or open ends)."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        fail(field, f"must be a number, got {type(value).__name__} {value!r}")
    v = float(value)
    if not math.isfinite(v):
        fail(field, f"must be finite, got {v}")
    if lo is not None and (v < lo or (lo_open and v == lo)):
        fail(field, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
    if hi is not None and (v > hi or (hi_open and v == hi)):
        fail(field, f"must be {'<' if hi_open else '<='} {hi:g}, got {v:g}")
    return v


def integer(value: Any, field: str, *, lo: Optional[int] = None, hi: Optional[int] = None) -> int:
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        if isinstance(value, (float, np.floating)) and float(value).is_integer():
            value = int(value)
        else:
            fail(field, f"must be an integer, got {value!r}")
    v = int(value)
    if lo is not None and v < lo:
        fail(field, f"must be >= {lo}, got {v}")
    if hi is not None and v > hi:
        fail(field, f"must be <= {hi}, got {v}")
    return v


def vec3(value: Any, field: str, *, nonzero: bool = False) -> Vec3:
    """Three finite numbers as a tuple of floats."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
        fail(field, f"must be three numbers (x, y, z), got {value!r}")
    if len(value) != 3:
        fail(field, f"must have 3 components, got {len(value)}")
    v = tuple(real(c, f"{field}[{i}]") for i, c in enumerate(value))
    if nonzero and v == (0.0, 0.0, 0.0):
        fail(field, "must be a non-zero vector")
    return v  # type: ignore[return-value]


def color(value: Any, field: str) -> Vec3:
    """An RGB triple (or one number for grey) of finite non-negative values."""
    if isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, bool):
        value = (value, value, value)
    v = vec3(value, field)
    if min(v) < 0:
        fail(field, f"components must be >= 0, got {v}")
    return v


def choice(value: Any, field: str, options: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in options:
        fail(field, f"must be one of {', '.join(repr(o) for o in options)}, got {value!r}")
    return value


def name(value: Any, field: str) -> Optional[str]:
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        fail(field, f"must be a non-empty string, got {value!r}")
    return value


def unit(v: Vec3) -> Vec3:
    """v / |v|, with |v| from math.hypot (no overflow or underflow of the squares)."""
    n = math.hypot(*v)
    return (v[0] / n, v[1] / n, v[2] / n)


#: Largest radiance-carrying value (light power, environment radiance): far
#: below float32's 3.4e38, so that sums of samples and the float32 image stay finite.
MAX_RADIANCE = 1e30
