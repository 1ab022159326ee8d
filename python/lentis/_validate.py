"""Field validation shared by every scene dataclass and the scene loader.

Each checker takes the value and the dotted name of the field it belongs to
(``"camera.fov"``, ``"objects[2].radius"``) and either returns the normalised
value or raises :class:`ValueError` whose message starts with that name and
states the allowed range.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import os
import stat
from pathlib import Path
from typing import Any, Iterable, Optional, Sequence

import numpy as np

Vec3 = tuple[float, float, float]


class SceneFileError(ValueError):
    """A scene that cannot be built: the message starts with ``file:line:`` (for
    files) and names the field (``camera.fov``, ``Sphere0.Size``)."""


def fail(field: str, message: str) -> None:
    raise ValueError(f"{field}: {message}")


def check_keywords(kind: str, allowed: Iterable[str], given: Iterable[str]) -> None:
    """ValueError "kind: unknown field 'radus' (did you mean 'radius'?)" for a
    keyword that is not a field (instead of the bare TypeError of __init__)."""
    allowed = list(allowed)
    for key in given:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            fail(kind, f"unknown field {key!r}{hint}; fields: {', '.join(allowed)}")


def field_names(cls: type) -> list[str]:
    return [f.name for f in dataclasses.fields(cls) if f.init]


def real(value: Any, field: str, *, lo: Optional[float] = None, hi: Optional[float] = None,
         lo_open: bool = False, hi_open: bool = False) -> float:
    """A finite real number, optionally within [lo, hi] (or open ends)."""
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        fail(field, f"must be a number, got {type(value).__name__} {value!r}")
    try:
        v = float(value)
    except OverflowError:
        fail(field, f"must be finite, got an integer of {len(str(abs(int(value))))} digits")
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


def color(value: Any, field: str, *, hi: Optional[float] = None) -> Vec3:
    """An RGB triple (or one number for grey) of finite non-negative values (at most hi)."""
    if isinstance(value, (numbers.Real, np.floating, np.integer)) and not isinstance(value, bool):
        value = (value, value, value)
    v = vec3(value, field)
    if min(v) < 0:
        fail(field, f"components must be >= 0, got {v}")
    if hi is not None and max(v) > hi:
        fail(field, f"components must be <= {hi:g} (radiance stays finite in float32), got {max(v):g}")
    return v


def choice(value: Any, field: str, options: Sequence[str]) -> str:
    if not isinstance(value, str) or value not in options:  # (an unhashable value is not a str)
        fail(field, f"must be one of {', '.join(repr(o) for o in options)}, got {value!r}")
    return value


def name(value: Any, field: str) -> Optional[str]:
    if value is None:
        return None
    if not isinstance(value, str) or not value:
        fail(field, f"must be a non-empty string, got {value!r}")
    return value


def unit(v: Vec3) -> Vec3:
    """v / |v|, scaled by its largest component first so that denormal or huge
    vectors normalise as exactly as unit-sized ones (math.hypot alone rounds
    the length of a denormal vector to a few representable values)."""
    m = max(abs(c) for c in v)
    if not (m > 0 and math.isfinite(m)):
        raise ValueError(f"cannot normalise the vector {tuple(v)}")
    s = tuple(c / m for c in v)
    n = math.hypot(*s)
    return (s[0] / n, s[1] / n, s[2] / n)


#: Largest coordinate, radius or extent (blob, aperture, distance) of a scene.
#: The kernel squares differences of coordinates: |o - c|^2 over three axes
#: reaches 12 L^2 for |coordinates| <= L, which overflows DBL_MAX = 1.8e308 at
#: L = sqrt(1.8e308 / 12) = 3.9e153 (measured: a sphere of radius 1e154 around
#: the camera, or a blob of that radius, is no longer hit). 1e150 keeps three
#: decimal orders of margin for the products that follow.
MAX_COORDINATE = 1e150


def coord(value: Any, field: str, *, lo: Optional[float] = None, lo_open: bool = False) -> float:
    """A finite number within +-MAX_COORDINATE (a length or a coordinate)."""
    x = real(value, field, lo=lo, lo_open=lo_open)
    if abs(x) > MAX_COORDINATE:
        fail(field, f"must be within +-{MAX_COORDINATE:g} (the range in which double precision "
                    f"can intersect: squares of coordinates must stay finite), got {x:g}")
    return x


def point(value: Any, field: str) -> Vec3:
    """A position: three numbers within +-MAX_COORDINATE."""
    p = vec3(value, field)
    for i, c in enumerate(p):
        coord(c, f"{field}[{i}]")
    return p


def source_array(value: Any, field: str, columns: Optional[int]) -> np.ndarray:
    """Blob sources as a float64 array, validated vectorised: shape (N, columns)
    (or (N,) for ``columns=None``), numbers, finite, within +-MAX_COORDINATE.
    Errors name the field and, for a bad value, its index
    (``blob.centers[12][1]: must be finite, got nan``)."""
    shape = "(N, 3)" if columns == 3 else f"(N, {columns})" if columns else "(N,)"
    if isinstance(value, np.ndarray):
        if value.dtype.kind not in "iuf":
            fail(field, f"must be an array of numbers of shape {shape}, got dtype {value.dtype}")
        a = value
    else:
        try:
            a = np.asarray(value)
        except (ValueError, TypeError):  # ragged: find the bad entry the slow way
            a = None
        if a is None or a.dtype.kind not in "iuf":
            _first_bad(value, field, columns)
            fail(field, f"must be numbers of shape {shape}")
    if (columns and (a.ndim != 2 or a.shape[1] != columns)) or (not columns and a.ndim != 1):
        fail(field, f"must have shape {shape}, got {a.shape}")
    with np.errstate(over="ignore", invalid="ignore"):
        a = np.array(a, dtype=np.float64, order="C", copy=True)
    ok = np.isfinite(a)
    if not ok.all():
        i = np.unravel_index(int(np.argmin(ok)), a.shape)
        fail(field + "".join(f"[{k}]" for k in i), f"must be finite, got {a[i]}")
    big = np.abs(a) > MAX_COORDINATE
    if big.any():
        i = np.unravel_index(int(np.argmax(big)), a.shape)
        fail(field + "".join(f"[{k}]" for k in i),
             f"must be within +-{MAX_COORDINATE:g} (the range in which double precision can intersect: "
             f"squares of coordinates must stay finite), got {a[i]:g}")
    a += 0.0  # -0.0 as 0.0: equal values hash alike
    a.setflags(write=False)
    return a


def _first_bad(value: Any, field: str, columns: Optional[int]) -> None:
    """The per-entry message for a list numpy cannot read as numbers."""
    for i, x in enumerate(value):
        (vec3 if columns else real)(x, f"{field}[{i}]")


#: Largest radiance-carrying value (light power, environment radiance): far
#: below float32's 3.4e38, so that sums of samples and the float32 image stay finite.
MAX_RADIANCE = 1e30


# --------------------------------------------------------------------------
# size limits
# --------------------------------------------------------------------------

@dataclasses.dataclass
class Limits:
    """Size limits on what a scene, a scene file or a render may ask for.

    The defaults are generous (far beyond the shipped scenes and benchmarks)
    and meant only to turn a hostile or mistaken input into a clear error
    instead of minutes of work or an allocation failure. Change them on
    ``lentis.limits`` (``lentis.limits.sources = 10**6``) or before import
    through the environment, ``LENTIS_LIMIT_<FIELD>`` (``LENTIS_LIMIT_SOURCES=1000000``).

    Attributes
    ----------
    file_bytes : int
        Largest scene file (TOML or tutorial text) read, 32 MiB; checked before reading.
    sources : int
        Most metaball sources in one blob, ten million; a blob is also refused
        when its sources would need more memory than the machine has
        (:data:`BLOB_BYTES_PER_SOURCE` a source, checked on construction).
    pixels : int
        Most pixels of one image, 2^28 (16384 x 16384).
    image_pixels : int
        Most texels of one environment image file, 2^27 (a 16384 x 8192
        latlong); checked from the file's header, before its pixels are decoded.
    memory_bytes : int or None
        Memory a render may use; None is the machine's physical memory (or
        the address-space limit, if lower). A render whose estimate
        (:data:`RENDER_BYTES_PER_PIXEL` per pixel) exceeds it is refused
        before anything is allocated.
    """

    file_bytes: int = 32 << 20
    sources: int = 10_000_000
    pixels: int = 1 << 28
    image_pixels: int = 1 << 27
    memory_bytes: Optional[int] = None

    @classmethod
    def from_environment(cls) -> "Limits":
        changes = {}
        for f in dataclasses.fields(cls):
            var = f"LENTIS_LIMIT_{f.name.upper()}"
            text = os.environ.get(var)
            if text:
                try:
                    number = float(text)
                except ValueError:
                    fail(var, f"must be a number, got {text!r}")
                changes[f.name] = integer(number, var, lo=1)
        return cls(**changes)

    def memory(self) -> int:
        """Bytes a render may use (``memory_bytes``, else what the machine has)."""
        if self.memory_bytes is not None:
            return int(self.memory_bytes)
        total = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 1 << 62
        try:
            import resource
            soft = resource.getrlimit(resource.RLIMIT_AS)[0]
            if soft != resource.RLIM_INFINITY:
                total = min(total, soft)
        except (ImportError, OSError, ValueError):
            pass
        return int(total)


limits = Limits.from_environment()

#: Bytes a render allocates per pixel: peak RSS growth of Renderer.step(1) and
#: .image on a 2048 x 2048 image, measured 114 (float64 sums of all and of the
#: even samples, their per-step buffers, int64 sample counts, the float32
#: image); render_aovs measured 20 (depth, normal, object).
RENDER_BYTES_PER_PIXEL = 120
AOV_BYTES_PER_PIXEL = 24


#: Bytes a blob source costs at its peak, from the dataclass to the prepared
#: kernel scene: the dataclass's float64 copies (centres 24, strengths 8), the
#: bindings' hand-over (32), the kernel's centres, strengths, weights and
#: per-source scales (48), its tree-ordered SoA copies (40), the tree (nodes
#: of both sizes, per-sign moments) and the build's temporaries. Measured peak
#: RSS growth on a million sources: see benchmarks/results/particles.md.
BLOB_BYTES_PER_SOURCE = 300


def check_sources(n: int, field: str) -> None:
    """ValueError naming ``field`` when ``n`` blob sources are over
    ``limits.sources`` or need more memory than a render may use."""
    if n > limits.sources:
        fail(field, f"{n} sources, over the limit of {limits.sources} (lentis.limits.sources, LENTIS_LIMIT_SOURCES)")
    need, have = n * BLOB_BYTES_PER_SOURCE, limits.memory()
    if need > have:
        fail(field, f"{n} sources need about {need / 2**30:.3g} GiB ({BLOB_BYTES_PER_SOURCE} bytes a source), "
                    f"more than the {have / 2**30:.3g} GiB this machine has (lentis.limits.memory_bytes)")


def check_memory(nbytes: int, what: str) -> None:
    """ValueError naming ``what`` when ``nbytes`` exceed the memory a render may use."""
    have = limits.memory()
    if nbytes > have:
        fail(what, f"needs about {nbytes / 2**30:.3g} GiB, more than the {have / 2**30:.3g} GiB this machine "
                   "has (lentis.limits.memory_bytes); render a smaller image")


def read_scene_bytes(path: Path) -> bytes:
    """A scene file's bytes, refusing non-regular files (a FIFO, /dev/zero)
    and files over ``limits.file_bytes`` before reading them."""
    st = os.stat(path)  # follows symlinks: a link to /dev/zero is a character device
    if stat.S_ISDIR(st.st_mode):
        raise IsADirectoryError(f"{path}: is a directory, not a scene file")
    if not stat.S_ISREG(st.st_mode):
        raise SceneFileError(f"{path}: not a regular file (a device, FIFO or socket cannot be a scene file)")
    cap = limits.file_bytes
    if st.st_size > cap:
        raise SceneFileError(f"{path}: the file is {st.st_size} bytes, over the limit of {cap} "
                             "(lentis.limits.file_bytes, LENTIS_LIMIT_FILE_BYTES)")
    with open(path, "rb") as f:
        data = f.read(cap + 1)
    if len(data) > cap:
        raise SceneFileError(f"{path}: the file grew over the limit of {cap} bytes while being read")
    return data
