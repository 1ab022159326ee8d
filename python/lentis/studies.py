"""Studies of the speed-versus-accuracy trade that need no reference image.

:func:`blob_error` measures how far the tutorial's zone-table surface lies
from the true isosurface of the same blob.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Optional

import numpy as np

from . import _validate as v
from .scene import Blob, Scene

__all__ = ["BlobError", "blob_error", "blob_rays", "perlin_noise"]


@dataclass(frozen=True)
class BlobError:
    """Geometric error of a zone-table blob against the exact isosurface.

    ``max``, ``rms`` and ``mean`` are distances along the probe rays, in scene
    units, over the rays that hit both surfaces (a ray that grazes a neck
    present in one surface only can differ by a whole lobe, so ``max`` is
    dominated by such rays). ``surface_max`` and ``surface_rms`` are the
    distances of the zone surface's hit points from the exact isosurface,
    to first order ``|F(p) - T| / |grad F(p)|``. ``mismatch`` is the fraction of
    rays that hit one surface but not the other.
    """

    zones: int
    max: float
    rms: float
    mean: float
    surface_max: float
    surface_rms: float
    mismatch: float
    rays: int
    hits: int

    def relative(self, radius: float) -> "BlobError":
        """The same error with distances divided by ``radius``."""
        return BlobError(self.zones, self.max / radius, self.rms / radius, self.mean / radius,
                         self.surface_max / radius, self.surface_rms / radius,
                         self.mismatch, self.rays, self.hits)


def _extent(blob: Blob) -> tuple[np.ndarray, float]:
    c = np.asarray(blob.centers, dtype=float)
    s = np.abs(blob.strength_array())
    centre = c.mean(axis=0)
    reach = blob.radius * np.sqrt(np.maximum(s, 1e-300) * len(c) / blob.threshold)
    return centre, float(np.max(np.linalg.norm(c - centre, axis=1) + reach))


def blob_rays(blob: Blob, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` rays from a sphere around the blob towards random points inside it."""
    rng = np.random.default_rng(seed)
    centre, r = _extent(blob)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    origins = centre + 3 * r * u
    # aim at the blob's sources, jittered by about one source radius, so that
    # most rays meet the surface
    c = np.asarray(blob.centers, dtype=float)
    targets = c[rng.integers(0, len(c), size=n)] + rng.normal(scale=blob.radius, size=(n, 3))
    return origins, targets - origins


def blob_error(blob: Blob, zones: Optional[int] = None, *, rays: int = 20000, seed: int = 0) -> BlobError:
    """Distance between the zone-table surface of ``blob`` and its exact isosurface.

    Parameters
    ----------
    blob : Blob
        Its centres, strengths, radius and threshold define the field.
    zones : int or None
        Zone count of the approximation (default: ``blob.zones``).
    rays : int
        Number of probe rays, from a sphere around the blob towards its sources.
    seed : int
        Seed of the probe rays.
    """
    from .render import build_core_scene

    if not isinstance(blob, Blob):
        raise TypeError(f"blob must be a lentis.Blob, got {type(blob).__name__}")
    n = v.integer(rays, "rays", lo=1, hi=10_000_000)
    z = blob.zones if zones is None else v.integer(zones, "zones", lo=2, hi=4096)
    o, d = blob_rays(blob, n, seed)
    # distances in the reference precision: the march is double either way,
    # and a float kernel would round the probe rays and the distances to float
    approx = Scene(objects=[blob.replace(zones=z, method="zones", material="default")], precision="double")
    exact = Scene(objects=[blob.replace(method="exact", material="default")], precision="double")
    tz, _ = build_core_scene(approx).intersect_many(o, d)
    te, _, gave_up = build_core_scene(exact).intersect_many(o, d, report=True)
    if gave_up:
        # the reference itself is incomplete on those rays: say so
        warnings.warn(f"blob_error: {gave_up} of {n} probe rays reached the exact blob's iteration cap and "
                      "count as misses of the reference", RuntimeWarning, stacklevel=2)
    both = np.isfinite(tz) & np.isfinite(te)
    one = np.isfinite(tz) ^ np.isfinite(te)
    dist = np.abs(tz[both] - te[both])
    if dist.size == 0:
        nan = float("nan")
        return BlobError(z, nan, nan, nan, nan, nan, float(one.mean()), n, 0)
    hz = np.isfinite(tz)
    dn = d[hz] / np.linalg.norm(d[hz], axis=1, keepdims=True)
    sd = surface_distance(blob, o[hz] + tz[hz, None] * dn)
    return BlobError(z, float(dist.max()), float(np.sqrt(np.mean(dist ** 2))), float(dist.mean()),
                     float(sd.max()), float(np.sqrt(np.mean(sd ** 2))), float(one.mean()), n, int(both.sum()))


def surface_distance(blob: Blob, points: np.ndarray, chunk: int = 4096) -> np.ndarray:
    """First-order distance ``|F(p) - T| / |grad F(p)|`` of points from the exact isosurface."""
    c = np.asarray(blob.centers, dtype=float)
    w = blob.strength_array() * blob.radius ** 2
    out = np.empty(len(points))
    for k in range(0, len(points), chunk):
        p = points[k:k + chunk]
        q = p[:, None, :] - c[None, :, :]                 # (m, n, 3)
        d2 = np.einsum("mnk,mnk->mn", q, q)
        f = (w / d2).sum(axis=1)
        g = (-2 * (w / d2 ** 2)[:, :, None] * q).sum(axis=1)
        out[k:k + chunk] = np.abs(f - blob.threshold) / np.linalg.norm(g, axis=1)
    return out


def perlin_noise(points) -> np.ndarray:
    """Ken Perlin's improved noise (2002) at each row of an (N, 3) array of
    points, exactly as the kernel's textures and bump evaluate it (his
    permutation table and gradient set; values in about [-1, 1], zero on the
    integer lattice)."""
    from . import _core
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        v.fail("points", f"must have shape (N, 3), got {p.shape}")
    if not np.all(np.isfinite(p)):
        v.fail("points", "must be finite")
    return _core.perlin_noise(p)
