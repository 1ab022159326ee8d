"""Scene builders for scripts: parameter sweeps and generated geometry.

Every builder returns an ordinary, validated :class:`lentis.Scene`.
"""

from __future__ import annotations

import math
from typing import Optional, Sequence

import numpy as np

from . import _validate as v
from .optics import film_distance
from .scene import Blob, Camera, Environment, Material, Plane, PointLight, Scene, Sphere

__all__ = ["random_blob", "random_blobs", "focus_row", "glass_grid", "splash_particles", "splash_blob", "splash_scene"]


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


def random_cloud(n: int, seed: int = 0, *, radius: float = 0.25, method: str = "zones", zones: int = 10,
                 material: str = "default") -> Blob:
    """A blob of ``n`` unit-strength sources uniform in the unit ball, each of
    radius ``radius / sqrt(n)``: the summed cross-section n pi r^2 stays the
    same, so the shape and the fraction of rays that hit stay alike as ``n``
    grows (the cloud of the blob-scaling benchmark).
    """
    n = v.integer(n, "n", lo=1, hi=10_000_000)
    r = v.real(radius, "radius", lo=0, lo_open=True)
    rng = np.random.default_rng(v.integer(seed, "seed", lo=0))
    p = rng.normal(size=(n, 3))
    p *= (rng.uniform(0, 1, size=(n, 1)) ** (1 / 3)) / np.linalg.norm(p, axis=1, keepdims=True)
    return Blob(centers=p, radius=r / math.sqrt(n), zones=zones, method=method, material=material)


def splash_particles(n: int, seed: int = 0, *, time: float = 0.4, column_radius: float = 0.22,
                     column_height: float = 0.9, drop: float = 0.35, steps: int = 48,
                     gravity: float = 9.81) -> np.ndarray:
    """Positions (n, 3) of a column of water particles that fell onto the floor
    y = 0, ``time`` seconds after release: a deterministic ballistic model of a
    splash (same n and seed, same bits).

    The column (radius ``column_radius``, height ``column_height``, its foot
    ``drop`` above the floor) is released at rest and falls under gravity,
    every particle integrated exactly between events (semi-implicit Euler in
    ``steps`` steps). A particle reaching the floor keeps its energy as a
    splash does to first order: its downward speed u turns into an outward
    radial speed of u (0.6..1.1, the sheet) and a rebound of u (0..0.45, the
    crown and droplets), so the particles that land first form the sheet
    racing outward and lift its rim; sliding particles lose speed to
    friction (rate 1.5 / s). What the model leaves out (pressure between
    particles, surface tension) would smooth the sheet; the isosurface does
    that in the render.
    """
    n = v.integer(n, "n", lo=1, hi=10_000_000)
    t_end = v.real(time, "time", lo=0)
    steps = v.integer(steps, "steps", lo=1, hi=100_000)
    a = v.real(column_radius, "column_radius", lo=0, lo_open=True)
    h = v.real(column_height, "column_height", lo=0, lo_open=True)
    y0 = v.real(drop, "drop", lo=0)
    g = v.real(gravity, "gravity", lo=0)
    rng = np.random.default_rng(v.integer(seed, "seed", lo=0))
    r = a * np.sqrt(rng.uniform(0, 1, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    pos = np.stack([r * np.cos(phi), y0 + h * rng.uniform(0, 1, n), r * np.sin(phi)], axis=1)
    vel = np.zeros((n, 3))
    spread = rng.uniform(0.6, 1.1, n)
    bounce = rng.uniform(0.0, 0.45, n) ** 2 / 0.45
    # outward direction: from the axis (a random one for particles on it)
    out = pos[:, [0, 2]] / np.maximum(r, 1e-12)[:, None]
    dt = t_end / steps
    for _ in range(steps):
        vel[:, 1] -= g * dt
        pos += vel * dt
        hit = pos[:, 1] < 0
        if hit.any():
            u = -vel[hit, 1]
            vel[hit, 0] += out[hit, 0] * u * spread[hit]
            vel[hit, 2] += out[hit, 1] * u * spread[hit]
            vel[hit, 1] = u * bounce[hit]
            pos[hit, 1] = -pos[hit, 1] * bounce[hit]
        sliding = pos[:, 1] <= 1e-9
        vel[sliding, 0] *= 1 - 1.5 * dt
        vel[sliding, 2] *= 1 - 1.5 * dt
    pos[:, 1] = np.maximum(pos[:, 1], 0.0)
    return pos


def splash_blob(n: int, seed: int = 0, *, spacings: float = 1.2, threshold: float = 4.0, method: str = "zones",
                zones: int = 10, material: str = "water", particles: Optional[np.ndarray] = None,
                **motion) -> Blob:
    """The splash of :func:`splash_particles` as a blob of unit sources whose
    radius is ``spacings`` times the particles' spacing in the column,
    (pi a^2 h / n)^(1/3), at ``threshold`` (a lone droplet is a sphere of
    radius R / sqrt(threshold)). With zones each source's field ends at
    sqrt(zones) R, a compact kernel, so the surface is a density estimate
    that keeps its shape from 10^4 to 10^7 particles while its detail gets
    finer (the exact field's 1/r^2 tails would sum to more as n grows).
    ``particles`` (n, 3) are used instead of simulating them again."""
    n = v.integer(n, "n", lo=1, hi=10_000_000)
    a = motion.get("column_radius", 0.22)
    h = motion.get("column_height", 0.9)
    spacing = (math.pi * a * a * h / n) ** (1 / 3)
    p = splash_particles(n, seed, **motion) if particles is None else particles
    k = v.real(spacings, "spacings", lo=0, lo_open=True)
    return Blob(centers=p, radius=k * spacing, threshold=threshold, zones=zones, method=method, material=material,
                name="splash")


def splash_scene(n: int = 20_000, seed: int = 0, *, width: int = 640, height: int = 480, method: str = "zones",
                 zones: int = 10, blob: Optional[Blob] = None) -> Scene:
    """A water splash (:func:`splash_blob`) on a grey floor under a sky, seen
    from slightly above: the particle scene of the benchmarks."""
    b = blob if blob is not None else splash_blob(n, seed, method=method, zones=zones)
    return Scene(
        width=width, height=height,
        camera=Camera(position=(0.0, 0.9, -2.4), look_at=(0.0, 0.12, 0.0), fov=45.0),
        materials={"water": Material(diffuse=(0.0, 0.0, 0.0), specular=0.6, shininess=300.0, reflection=1.0,
                                     transmission=1.0, ior=1.33, absorption=(0.35, 0.08, 0.04)),
                   "floor": Material(diffuse=(0.55, 0.55, 0.52))},
        objects=[Plane(point=(0.0, 0.0, 0.0), material="floor", name="floor"), b],
        lights=[PointLight(position=(2.0, 4.0, -3.0), intensity=1.0)],
        environment=Environment.sky(),
        shadows="transmissive",
    )


def _framing_camera(points: np.ndarray, margin: float, d: float, width: int, height: int,
                    fov: float = 50.0) -> Camera:
    """The camera at (0, 0.8 d, -1.1 d) looking at the origin, moved back until
    every point (with ``margin`` around it) projects inside the image."""
    t = 1 / film_distance(fov, 2)   # tan(fov / 2): the film's half width at unit distance
    for _ in range(200):
        cam = Camera(position=(0.0, 0.8 * d, -1.1 * d), look_at=(0.0, 0.0, 0.0), fov=fov)
        fwd, right, up = (np.array(x) for x in cam.frame())
        rel = points - np.array(cam.position)
        z = rel @ fwd - margin
        if z.min() > 0:
            sx = (np.abs(rel @ right) + margin) / (z * t)
            sy = (np.abs(rel @ up) + margin) / (z * t * height / width)
            if max(sx.max(), sy.max()) <= 1.0:
                return cam
        d *= 1.05
    return cam


def random_blobs(n: int, seed: int = 0, *, width: int = 160, height: int = 120, zones: int = 10,
                 method: str = "zones", radius: float = 0.25, spacing: float = 4.0) -> Scene:
    """A field of ``n`` random metaball sources over a floor, seen from above at an angle.

    The camera looks down at the origin from the direction (0, 0.8, -1.1),
    far enough back that every source (with one radius around it) is in the
    frame whatever ``n`` and the aspect ratio.
    """
    blob = random_blob(n, seed, radius=radius, spacing=spacing, zones=zones, method=method, material="blob")
    extent = math.ceil(math.sqrt(n)) * spacing * radius
    camera = _framing_camera(np.asarray(blob.centers), blob.radius, max(2.5, 0.9 * extent), width, height)
    d = float(np.linalg.norm(camera.position)) / math.hypot(0.8, 1.1)
    rng = np.random.default_rng(seed + 1)
    hue = rng.uniform(0.2, 0.9, size=3)
    return Scene(
        width=width, height=height,
        camera=camera,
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


def _axis_values(spec, count: int, field: str, lo: float, lo_open: bool = False) -> list[float]:
    """``(start, stop)`` spread evenly over ``count`` steps, or ``count`` explicit values."""
    if isinstance(spec, (int, float, np.integer, np.floating)) and not isinstance(spec, bool):
        vals = [float(spec)] * count
    else:
        seq = list(spec)
        if len(seq) == 2 and count != 2:
            vals = np.linspace(float(seq[0]), float(seq[1]), count).tolist() if count > 1 else [float(seq[0])]
        elif len(seq) == count:
            vals = [float(x) for x in seq]
        else:
            v.fail(field, f"must be a number, a (start, stop) pair or {count} values, got {len(seq)} values")
    return [v.real(x, f"{field}[{i}]", lo=lo, lo_open=lo_open) for i, x in enumerate(vals)]


def glass_grid(rows: int = 3, cols: int = 4, *, ior=(1.2, 2.0), absorption=(0.0, 2.0),
               absorption_color: Sequence[float] = (0.1, 0.5, 1.0), radius: float = 0.4,
               spacing: float = 1.0, reflection: float = 1.0, transmission: float = 1.0,
               width: int = 320, height: int = 240, fov: float = 45.0,
               environment: Optional[Environment] = None) -> Scene:
    """A ``rows`` x ``cols`` grid of glass spheres in front of a marbled backdrop.

    The index of refraction varies along the columns (left to right) and the
    Beer-Lambert absorption along the rows (top to bottom), so one image
    compares both. ``ior`` and ``absorption`` are each a number, a
    ``(start, stop)`` pair spread evenly over the columns / rows, or one
    value per column / row; a row's absorption coefficient (per scene unit)
    multiplies ``absorption_color``, the RGB shape of the absorption (the
    default absorbs red least, so thick glass turns red-orange).

    Sphere (i, j) (row i from the top, column j from the left) is named
    ``"glass i,j"``, sits at ``x = (j - (cols-1)/2) * spacing``,
    ``y = ((rows-1)/2 - i) * spacing``, z = 0, and uses material
    ``"glass_i_j"``. The camera looks along -z (so +x is to the right) from far
    enough to frame the grid; a backdrop plane with a marble texture stands
    behind it, a point light above left.
    """
    rows = v.integer(rows, "rows", lo=1, hi=1000)
    cols = v.integer(cols, "cols", lo=1, hi=1000)
    r = v.real(radius, "radius", lo=0, lo_open=True)
    a = v.real(spacing, "spacing", lo=0, lo_open=True)
    if a < 2 * r:
        v.fail("spacing", f"must be >= 2 * radius ({2 * r:g}) so the spheres do not overlap, got {a:g}")
    iors = _axis_values(ior, cols, "ior", lo=0, lo_open=True)
    absorb = _axis_values(absorption, rows, "absorption", lo=0)
    tint = v.color(absorption_color, "absorption_color")
    fov = v.real(fov, "fov", lo=0, hi=180, lo_open=True, hi_open=True)
    # distance that frames the grid (plus a margin of one spacing) in both directions
    half_w = (cols - 1) / 2 * a + a
    half_h = (rows - 1) / 2 * a + a
    t = 1 / film_distance(fov, 2)   # tan(fov / 2): the film's half width at unit distance
    dist = max(half_w / t, half_h / (t * height / width))
    materials = {"backdrop": Material(diffuse=(0.85, 0.85, 0.8), diffuse2=(0.1, 0.1, 0.15), texture="marble",
                                      texture_scale=2.0 / a)}
    objects: list = []
    for i in range(rows):
        for j in range(cols):
            key = f"glass_{i}_{j}"
            materials[key] = Material(diffuse=(0.0, 0.0, 0.0), specular=0.5, shininess=200.0,
                                      reflection=reflection, transmission=transmission, ior=iors[j],
                                      absorption=tuple(absorb[i] * c for c in tint))
            objects.append(Sphere(center=((j - (cols - 1) / 2) * a, ((rows - 1) / 2 - i) * a, 0.0), radius=r,
                                  material=key, name=f"glass {i},{j}"))
    objects.append(Plane(point=(0.0, 0.0, -2.0 * a), normal=(0.0, 0.0, 1.0), material="backdrop",
                         name="backdrop"))
    return Scene(
        width=width, height=height,
        camera=Camera(position=(0.0, 0.0, dist), look_at=(0.0, 0.0, 0.0), fov=fov),
        materials=materials, objects=objects,
        lights=[PointLight(position=(-dist, dist, dist), intensity=1.0)],
        environment=environment if environment is not None else Environment.sky(),
        shadows="transmissive",
    )
