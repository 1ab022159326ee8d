"""Scene builders for scripts: parameter sweeps and generated geometry.

Every builder returns an ordinary, validated :class:`lentis.Scene`.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from . import _validate as v
from .scene import Blob, Camera, Environment, Material, Plane, PointLight, Scene, Sphere

__all__ = ["random_blob", "random_blobs", "focus_row"]


def random_blob(n: int, seed: int = 0, *, radius: float = 0.25, spacing: float = 4.0,
                jitter: float = 0.6, strength_range: tuple[float, float] = (0.8, 1.2),
                zones: int = 10, method: str = "zones", material: str = "default") -> Blob:
    """A blob of ``n`` sources on a jittered square grid in the plane y = 0.

    Sources sit ``spacing * radius`` apart (grid cell), displaced by up to
    ``jitter`` cells; the sheet layout keeps the summed far field of many
    1/r^2 sources bounded (it grows only like log n), so the blobs stay
    separate shapes at any ``n``.
    """
    n = v.integer(n, "n", lo=1, hi=10_000_000)
    r = v.real(radius, "radius", lo=0, lo_open=True)
    a = v.real(spacing, "spacing", lo=0, lo_open=True) * r
    rng = np.random.default_rng(v.integer(seed, "seed", lo=0))
    side = math.ceil(math.sqrt(n))
    k = np.arange(n)
    ij = np.stack([k % side, k // side], axis=1).astype(float)
    ij += rng.uniform(-0.5, 0.5, size=(n, 2)) * v.real(jitter, "jitter", lo=0, hi=1)
    xz = (ij - (side - 1) / 2) * a
    y = rng.uniform(-0.5, 0.5, size=n) * r
    centers = np.stack([xz[:, 0], y, xz[:, 1]], axis=1)
    lo, hi = strength_range
    strengths = rng.uniform(lo, hi, size=n)
    return Blob(centers=centers, radius=r, strengths=strengths, zones=zones, method=method, material=material)


def random_blobs(n: int, seed: int = 0, *, width: int = 160, height: int = 120, zones: int = 10,
                 method: str = "zones", radius: float = 0.25, spacing: float = 4.0) -> Scene:
    """A field of ``n`` random metaball sources over a floor, seen from above at an angle."""
    blob = random_blob(n, seed, radius=radius, spacing=spacing, zones=zones, method=method, material="blob")
    extent = math.ceil(math.sqrt(n)) * spacing * radius
    d = max(2.5, 0.9 * extent)
    rng = np.random.default_rng(seed + 1)
    hue = rng.uniform(0.2, 0.9, size=3)
    return Scene(
        width=width, height=height,
        camera=Camera(position=(0.0, 0.8 * d, -1.1 * d), look_at=(0.0, 0.0, 0.0), fov=50.0),
        materials={"blob": Material(diffuse=tuple(hue), specular=0.4, shininess=64.0, reflection=0.15),
                   "floor": Material(diffuse=(0.6, 0.6, 0.6))},
        objects=[Plane(point=(0.0, -radius * 1.5, 0.0), material="floor", name="floor"),
                 blob.replace(name="blobs")],
        lights=[PointLight(position=(d, 2 * d, -d), intensity=1.0)],
        environment=Environment.sky(),
    )


def focus_row(count: int = 7, *, spacing: float = 1.0, start: float = 2.0, radius: float = 0.25,
              focal_length_mm: float = 50.0, f_number: float = 2.0, focus_index: int = 2,
              width: int = 480, height: int = 270) -> Scene:
    """A row of spheres receding from a physical thin-lens camera, focused on one of them."""
    count = v.integer(count, "count", lo=1, hi=10_000)
    focus_index = v.integer(focus_index, "focus_index", lo=0, hi=count - 1)
    spheres = [Sphere(center=(0.35 * (1 if k % 2 else -1), radius, -(start + k * spacing)), radius=radius,
                      material="red" if k % 2 else "white", name=f"sphere {k + 1}") for k in range(count)]
    cam = Camera.physical(focal_length_mm, f_number, position=(0.0, 0.6, 0.0), look_at=(0.0, 0.45, -4.0),
                          focus_on=f"sphere {focus_index + 1}")
    return Scene(
        width=width, height=height, camera=cam,
        materials={"floor": Material(diffuse=(0.6, 0.6, 0.6)),
                   "red": Material(diffuse=(0.8, 0.15, 0.1), specular=0.5, shininess=64.0),
                   "white": Material(diffuse=(0.85, 0.85, 0.8), specular=0.5, shininess=64.0)},
        objects=[Plane(point=(0.0, 0.0, 0.0), material="floor", name="floor"), *spheres],
        lights=[PointLight(position=(3.0, 5.0, 2.0), intensity=40.0, falloff="inverse_square")],
        environment=Environment.sky(),
    )
