"""The scene model: typed, validated, immutable dataclasses.

Every dataclass validates on construction and raises :class:`ValueError`
naming the offending field; :func:`dataclasses.replace` (or the
``replace`` method) re-validates. A scene states only what it uses: every
field has a default, and :func:`lentis.save_scene` writes only what differs
from it.

Conventions (see docs/conventions.md): right-handed world, +y up, scene units are the
user's. The camera looks from ``position`` to ``look_at``; ``fov`` is the
horizontal field of view in degrees; ``aperture`` is the lens radius in scene
units (0 = pinhole); the focus surface is the plane at ``focus_distance``
along the viewing direction.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping, Optional, Sequence, Union

import numpy as np

from . import _kernel_args as kargs
from . import _validate as v
from . import optics
from ._validate import Vec3

# the camera, materials, lights and scene; every registered shape is added
# at the end of this module (SHAPES)
__all__ = ["Camera", "Material", "PointLight", "Environment", "Scene", "SHAPES"]

#: Smallest field of view, degrees: at 1e-9 the rays through neighbouring
#: pixels of a 32768-pixel film differ by tan(fov/2) * 2 / 32768 = 5e-16,
#: two units in the last place of a unit direction; below it they coincide.
MIN_FOV = 1e-9


class _Fields:
    """Keywords that are not fields raise ValueError "sphere: unknown field 'radus'
    (did you mean 'radius'?)" instead of the bare TypeError of ``__init__``."""

    _kind = ""

    def __new__(cls, *args: Any, **kwargs: Any):
        names = v.field_names(cls)  # type: ignore[arg-type]
        kind = cls._kind or cls.__name__.lower()
        if len(args) > len(names):
            v.fail(kind, f"takes at most {len(names)} positional values ({', '.join(names)}), got {len(args)}")
        v.check_keywords(kind, names, kwargs)
        return super().__new__(cls)


class _Replace(_Fields):
    def replace(self, **changes: Any):
        """A copy with some fields changed, validated like a new instance."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


# --------------------------------------------------------------------------
# camera
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class Camera(_Replace):
    """A perspective (pinhole or thin-lens) or orthographic camera.

    Parameters
    ----------
    position, look_at, up : (3,) float
        Eye point, a point it looks at, and the up hint (not parallel to the
        viewing direction).
    fov : float
        Horizontal field of view in degrees, 0 < fov < 180 (perspective).
    aperture : float
        Lens radius in scene units; 0 is a pinhole.
    focus_distance : float or None
        Distance of the focus plane along the viewing direction; None means
        ``|look_at - position|``. Ignored when ``focus_on`` is given.
    focus_on : (3,) float or str or None
        Focus on a point (its depth along the viewing direction) or on the
        object with that ``name`` (its centre); resolved by :class:`Scene`.
    blades : int
        0 for a round aperture, >= 3 for a regular polygon (bokeh shape).
    blade_rotation : float
        Rotation of the polygon in degrees, counter-clockwise from +right.
    aperture_ratio : float
        Anamorphic squeeze: the lens extends ``aperture * aperture_ratio``
        along the vertical.
    projection : {"perspective", "orthographic"}
    width : float or None
        Film width in scene units (orthographic only, required there).
    focus_surface : {"plane", "sphere"}
        Where the rays through the lens converge: the plane at
        ``focus_distance`` along the viewing direction (a real lens), or the
        sphere of radius ``focus_distance`` about the lens centre, along each
        pinhole ray (the Codermind tutorial's camera).
    focal_length_mm, f_number : float or None
        The photographic description (see :meth:`physical`): when
        ``focal_length_mm`` is set, ``fov`` is derived from it and
        ``sensor_width_mm``; when ``f_number`` is set too, so is ``aperture``
        (scene units = metres). ``replace(f_number=4)`` is then an f-stop
        change and ``replace(fov=...)`` or ``replace(aperture=...)`` drops the
        photographic value it overrides.
    sensor_width_mm : float
        Film width for ``focal_length_mm`` (36, full frame).
    """

    position: Vec3 = (0.0, 0.0, -5.0)
    look_at: Vec3 = (0.0, 0.0, 0.0)
    up: Vec3 = (0.0, 1.0, 0.0)
    fov: float = 60.0
    aperture: float = 0.0
    focus_distance: Optional[float] = None
    focus_on: Union[Vec3, str, None] = None
    blades: int = 0
    blade_rotation: float = 0.0
    aperture_ratio: float = 1.0
    projection: str = "perspective"
    width: Optional[float] = None
    focal_length_mm: Optional[float] = None
    f_number: Optional[float] = None
    sensor_width_mm: float = 36.0
    focus_surface: str = "plane"

    def __post_init__(self) -> None:
        _set(self, "position", v.point(self.position, "camera.position"))
        _set(self, "look_at", v.point(self.look_at, "camera.look_at"))
        _set(self, "up", v.vec3(self.up, "camera.up", nonzero=True))
        self._photographic()
        d = tuple(a - b for a, b in zip(self.look_at, self.position))
        dist = math.sqrt(sum(c * c for c in d))
        if not dist > 0:
            v.fail("camera.look_at", "must differ from camera.position")
        fwd = v.unit(d)  # type: ignore[arg-type]
        up = v.unit(self.up)
        if abs(sum(a * b for a, b in zip(fwd, up))) > 1 - 1e-12:
            v.fail("camera.up", "must not be parallel to the viewing direction")
        fov = v.real(self.fov, "camera.fov", lo=0, hi=180, lo_open=True, hi_open=True)
        if fov < MIN_FOV:
            v.fail("camera.fov", f"must be >= {MIN_FOV:g} degrees (below it neighbouring pixels of a 32768-pixel "
                                 f"film see the same double-precision ray), got {fov:g}")
        _set(self, "fov", fov)
        _set(self, "aperture", v.coord(self.aperture, "camera.aperture", lo=0))
        if self.focus_distance is not None:
            _set(self, "focus_distance", v.coord(self.focus_distance, "camera.focus_distance", lo=0, lo_open=True))
        if self.focus_on is not None and not isinstance(self.focus_on, str):
            _set(self, "focus_on", v.vec3(self.focus_on, "camera.focus_on"))
        elif isinstance(self.focus_on, str):
            v.name(self.focus_on, "camera.focus_on")
        b = v.integer(self.blades, "camera.blades", lo=0, hi=64)
        if b in (1, 2):
            v.fail("camera.blades", f"must be 0 (round) or >= 3, got {b}")
        _set(self, "blades", b)
        _set(self, "blade_rotation", v.real(self.blade_rotation, "camera.blade_rotation"))
        _set(self, "aperture_ratio", v.real(self.aperture_ratio, "camera.aperture_ratio", lo=0, lo_open=True))
        v.choice(self.projection, "camera.projection", ("perspective", "orthographic"))
        if self.projection == "orthographic":
            if self.width is None:
                v.fail("camera.width", "is required for an orthographic camera (film width in scene units)")
            _set(self, "width", v.coord(self.width, "camera.width", lo=0, lo_open=True))
        elif self.width is not None:
            v.fail("camera.width", "applies only to projection='orthographic'")
        v.choice(self.focus_surface, "camera.focus_surface", FOCUS_SURFACES)
        self._check_frame()

    def _photographic(self) -> None:
        """fov and aperture from focal_length_mm, f_number and sensor_width_mm, when given."""
        s = v.real(self.sensor_width_mm, "camera.sensor_width_mm", lo=0, lo_open=True)
        _set(self, "sensor_width_mm", s)
        if self.focal_length_mm is None:
            if self.f_number is not None:
                v.fail("camera.f_number", "needs focal_length_mm (the lens radius is focal_length / (2 N))")
            return
        f = v.real(self.focal_length_mm, "camera.focal_length_mm", lo=0, lo_open=True)
        _set(self, "focal_length_mm", f)
        _set(self, "fov", optics.fov_of_focal_length(f, s))
        if self.f_number is not None:
            n = v.real(self.f_number, "camera.f_number", lo=0, lo_open=True)
            _set(self, "f_number", n)
            _set(self, "aperture", optics.aperture_of_f_number(f, n))

    def _check_frame(self) -> None:
        try:
            frame = self.frame()
        except ValueError:
            frame = None
        ok = frame is not None and all(abs(math.fsum(a * a for a in e) - 1) < 1e-12 for e in frame) and all(
            abs(math.fsum(a * b for a, b in zip(frame[i], frame[j]))) < 1e-12 for i, j in ((0, 1), (0, 2), (1, 2)))
        if not ok:
            v.fail("camera.up", f"gives no orthonormal camera frame with the viewing direction "
                                f"(up = {self.up}, frame = {frame})")

    def replace(self, **changes: Any) -> "Camera":
        """A copy with some fields changed; a new ``fov`` (``aperture``) drops the
        ``focal_length_mm`` (``f_number``) it would contradict, unless given too."""
        if "fov" in changes and "focal_length_mm" not in changes:
            changes["focal_length_mm"] = None
            if "f_number" not in changes and self.f_number is not None:
                changes.setdefault("aperture", self.aperture)
                changes["f_number"] = None
        if "aperture" in changes and "f_number" not in changes:
            changes["f_number"] = None
        return dataclasses.replace(self, **changes)

    def with_f_number(self, f_number: float) -> "Camera":
        """The same lens at another f-number (needs ``focal_length_mm``)."""
        if self.focal_length_mm is None:
            v.fail("camera.f_number", "needs focal_length_mm: build the camera with Camera.physical")
        return self.replace(f_number=f_number)

    # -- derived quantities ------------------------------------------------
    def frame(self) -> tuple[Vec3, Vec3, Vec3]:
        """The orthonormal (fwd, right, up') frame of docs/conventions.md.

        Plain float arithmetic (no numpy linear algebra, whose BLAS worker
        threads would otherwise spin beside the render threads).
        """
        def cross(a: Vec3, b: Vec3) -> Vec3:
            return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])

        fwd = v.unit(tuple(a - b for a, b in zip(self.look_at, self.position)))  # type: ignore[arg-type]
        right = v.unit(cross(fwd, self.up))
        return fwd, right, cross(right, fwd)

    @property
    def look_distance(self) -> float:
        return math.dist(self.look_at, self.position)

    def depth_of(self, point: Sequence[float]) -> float:
        """Distance of a point from the camera along the viewing direction."""
        fwd = self.frame()[0]
        return sum((p - c) * f for p, c, f in zip(point, self.position, fwd))

    def pixels_per_unit_tan(self, width: int) -> float:
        """d = (W/2) / tan(fov/2): the film distance in pixels (:func:`lentis.optics.film_distance`)."""
        return optics.film_distance(self.fov, width)

    @classmethod
    def physical(cls, focal_length_mm: float, f_number: float, *, sensor_width_mm: float = optics.SENSOR_WIDTH_MM,
                 focus_distance: Optional[float] = None, **kwargs: Any) -> "Camera":
        """A thin-lens camera from photographic parameters (scene units = metres).

        ``fov = 2 atan(sensor_width / (2 focal_length))`` and the lens radius
        is ``focal_length / (2 N)``; ``focus_distance`` is in metres. The
        camera keeps ``focal_length_mm`` and ``f_number``, so an f-stop sweep
        is one line::

            cam = Camera.physical(50, 2.0, focus_distance=3.0)
            cams = [cam.with_f_number(n) for n in (2, 2.8, 4, 5.6)]
        """
        for k in ("fov", "aperture"):
            if k in kwargs:
                v.fail(f"camera.{k}", "is derived from focal_length_mm and f_number in Camera.physical")
        return cls(focal_length_mm=focal_length_mm, f_number=f_number, sensor_width_mm=sensor_width_mm,
                   focus_distance=focus_distance, **kwargs)


# --------------------------------------------------------------------------
# materials
# --------------------------------------------------------------------------

TEXTURES = ("turbulence", "marble")
FOCUS_SURFACES = ("plane", "sphere")
IDENTITY_FRAME = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True)
class Material(_Replace):
    """Surface appearance.

    Opaque when ``ior`` is None: Lambert (``diffuse``) and Blinn-Phong
    (``specular``, ``shininess``) shading under the point lights plus a mirror
    reflection weighted by ``reflection``. With ``ior`` set the surface is a
    dielectric interface: with the exact Fresnel reflectance F it reflects
    with probability ``reflection * F``, transmits with
    ``transmission * (1 - F)`` and is shaded locally with the rest.

    Parameters
    ----------
    diffuse : RGB
        Lambert albedo (or the first texture colour).
    specular : float or RGB
        Blinn-Phong weight.
    shininess : float
        Blinn-Phong exponent.
    reflection, transmission : float in [0, 1]
    ior : float > 0 or None
        Index of refraction of the inside of the object.
    absorption : RGB
        Beer-Lambert absorption coefficient inside, per scene unit (requires ior).
    texture : {None, "turbulence", "marble"}
        Procedural blend of ``diffuse`` and ``diffuse2`` by Perlin noise.
    texture_scale : float
        Noise frequency, per scene unit.
    bump : float in [0, 1)
        Noise bump strength: n' = normalize((1 - bump) n + bump noise).
    bump_scale : float
        Bump noise frequency, per scene unit.
    texture_frame : three orthonormal (3,) rows
        The frame texture and bump noise are evaluated in: the texture point
        of a world point p is (rows[0] . p, rows[1] . p, rows[2] . p). The
        tutorial importer flips z here, so patterns land where the
        tutorial's left-handed frame puts them.
    """

    diffuse: Vec3 = (0.8, 0.8, 0.8)
    specular: Vec3 = (0.0, 0.0, 0.0)
    shininess: float = 32.0
    reflection: float = 0.0
    transmission: float = 0.0
    ior: Optional[float] = None
    absorption: Vec3 = (0.0, 0.0, 0.0)
    texture: Optional[str] = None
    diffuse2: Vec3 = (0.0, 0.0, 0.0)
    texture_scale: float = 1.0
    bump: float = 0.0
    bump_scale: float = 1.0
    texture_frame: tuple[Vec3, Vec3, Vec3] = IDENTITY_FRAME

    def __post_init__(self) -> None:
        _set(self, "diffuse", v.color(self.diffuse, "material.diffuse", hi=v.MAX_RADIANCE))
        _set(self, "specular", v.color(self.specular, "material.specular", hi=v.MAX_RADIANCE))
        _set(self, "shininess", v.real(self.shininess, "material.shininess", lo=0))
        _set(self, "reflection", v.real(self.reflection, "material.reflection", lo=0, hi=1))
        _set(self, "transmission", v.real(self.transmission, "material.transmission", lo=0, hi=1))
        if self.ior is not None:
            _set(self, "ior", v.real(self.ior, "material.ior", lo=0, lo_open=True))
        elif self.transmission > 0:
            v.fail("material.transmission", "needs an ior (a transparent material is a dielectric)")
        _set(self, "absorption", v.color(self.absorption, "material.absorption"))
        if self.ior is None and max(self.absorption) > 0:
            v.fail("material.absorption", "needs an ior (absorption happens inside a dielectric)")
        if self.texture is not None:
            v.choice(self.texture, "material.texture", TEXTURES)
        _set(self, "diffuse2", v.color(self.diffuse2, "material.diffuse2", hi=v.MAX_RADIANCE))
        _set(self, "texture_scale", v.real(self.texture_scale, "material.texture_scale", lo=0, lo_open=True))
        _set(self, "bump", v.real(self.bump, "material.bump", lo=0, hi=1, hi_open=True))
        _set(self, "bump_scale", v.real(self.bump_scale, "material.bump_scale", lo=0, lo_open=True))
        _set(self, "texture_frame", _orthonormal_rows(self.texture_frame, "material.texture_frame"))


def _orthonormal_rows(value: Any, field: str) -> tuple[Vec3, Vec3, Vec3]:
    """Three (3,) rows that are orthonormal to 1e-9."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        v.fail(field, "must be three (x, y, z) rows")
    rows = tuple(v.vec3(r, field) for r in value)
    for i in range(3):
        for j in range(3):
            d = sum(a * b for a, b in zip(rows[i], rows[j]))
            if abs(d - (i == j)) > 1e-9:
                v.fail(field, f"rows must be orthonormal (row {i} . row {j} = {d:.12g})")
    return rows  # type: ignore[return-value]


# --------------------------------------------------------------------------
# shapes: a registry
# --------------------------------------------------------------------------

#: Every shape, by its file-format type name (``type = "sphere"`` in a TOML
#: scene), in the order defined: the one list that scene files, the kernel
#: translation, the precision rule and ``lentis info`` read.
SHAPES: dict[str, type] = {}


class Shape(_Replace):
    """The base of the shape dataclasses; defining a subclass registers it in
    :data:`SHAPES`. A shape states, beside its validated fields (which must
    include ``material`` and ``name``):

    - ``type_name``: its name in scene files;
    - :meth:`add_to`: its kernel call (``cpp/bindings.cpp``, the kernel's
      shape table in ``cpp/scene.hpp``);
    - :meth:`extent`: its largest coordinate and smallest feature, for the
      precision rule (:func:`lentis.precision.scene_extent`);
    - :meth:`describe`: its geometry in a line, for ``lentis info``;
    - :meth:`centroid`: the point ``Camera(focus_on=name)`` focuses on.
    """

    type_name: ClassVar[str] = ""
    material: str
    name: Optional[str]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.type_name or cls.type_name in SHAPES:
            raise TypeError(f"shape {cls.__name__}: needs a type_name of its own, got {cls.type_name!r}")
        SHAPES[cls.type_name] = cls

    def add_to(self, cs: Any, **ids: int) -> None:
        """Add this shape to kernel scene ``cs`` (``ids``: ``material`` and ``object_id``)."""
        raise NotImplementedError

    def extent(self) -> tuple[float, Optional[float]]:
        """(largest absolute coordinate it reaches, smallest feature size or None if unbounded)."""
        raise NotImplementedError

    def describe(self) -> str:
        raise NotImplementedError

    def centroid(self) -> Vec3:
        raise NotImplementedError


def _max_abs(p: Any) -> float:
    return max(abs(float(c)) for c in p)


@dataclass(frozen=True)
class Sphere(Shape):
    """A sphere of ``radius`` around ``center``."""

    type_name: ClassVar[str] = "sphere"

    center: Vec3 = (0.0, 0.0, 0.0)
    radius: float = 1.0
    material: str = "default"
    name: Optional[str] = None

    def __post_init__(self) -> None:
        _set(self, "center", v.point(self.center, "sphere.center"))
        _set(self, "radius", v.coord(self.radius, "sphere.radius", lo=0, lo_open=True))
        v.name(self.material, "sphere.material")
        v.name(self.name, "sphere.name")

    def add_to(self, cs: Any, **ids: int) -> None:
        cs.add_sphere(center=self.center, radius=self.radius, **ids)

    def extent(self) -> tuple[float, Optional[float]]:
        return _max_abs(self.center) + self.radius, self.radius

    def describe(self) -> str:
        return f"center {tuple(round(c, 4) for c in self.center)} radius {self.radius:g}"

    def centroid(self) -> Vec3:
        return self.center


@dataclass(frozen=True)
class Plane(Shape):
    """The infinite plane through ``point`` with unit ``normal`` (normalised here)."""

    type_name: ClassVar[str] = "plane"

    point: Vec3 = (0.0, 0.0, 0.0)
    normal: Vec3 = (0.0, 1.0, 0.0)
    material: str = "default"
    name: Optional[str] = None

    def __post_init__(self) -> None:
        _set(self, "point", v.point(self.point, "plane.point"))
        _set(self, "normal", v.unit(v.vec3(self.normal, "plane.normal", nonzero=True)))
        v.name(self.material, "plane.material")
        v.name(self.name, "plane.name")

    def add_to(self, cs: Any, **ids: int) -> None:
        cs.add_plane(point=self.point, normal=kargs.direction(self.normal), **ids)

    def extent(self) -> tuple[float, Optional[float]]:
        return _max_abs(self.point), None

    def describe(self) -> str:
        return f"point {tuple(round(c, 4) for c in self.point)} normal {tuple(round(c, 4) for c in self.normal)}"

    def centroid(self) -> Vec3:
        return self.point


BLOB_METHODS = ("zones", "exact")


@dataclass(frozen=True)
class Blob(Shape):
    """An isosurface ``sum_i s_i R^2 / |p - c_i|^2 = threshold`` (metaballs).

    Parameters
    ----------
    centers : (N, 3) float array, or a list of (x, y, z) points
        Source positions, N >= 1 (up to ``lentis.limits.sources``, ten
        million, where memory suffices). A numpy array is kept as a read-only
        float64 array and handed to the kernel without per-source Python
        objects; a list is kept as a tuple of tuples, as before.
    radius : float
        R: one source of strength ``threshold`` alone is a sphere of radius R.
    strengths : (N,) float array or list, one float for all, or None
        s_i (default all 1); negative strengths subtract.
    threshold : float > 0
    zones : int in [2, 4096]
        Number of shells of the tutorial's zone table (10 in the tutorial).
    method : {"zones", "exact"}
        "zones" intersects the piecewise-quadratic approximation;
        "exact" finds the true isosurface to ``tolerance``.
    tolerance : float or None
        Distance tolerance of "exact" (default 1e-8 of the smallest source
        radius R sqrt(|s|/threshold), that radius floored at 1e-6 of the largest).
    points : str or None
        The particle file the sources were read from, an absolute path
        (:meth:`from_points`, a scene file's ``points = "..."``):
        :func:`lentis.save_scene` writes it, relative to the scene file,
        instead of the centres (and of array strengths, taken as the file's).

    Equality and hashing compare the values (arrays and tuples alike).
    """

    centers: Union[tuple[Vec3, ...], np.ndarray] = ((0.0, 0.0, 0.0),)
    radius: float = 1.0
    strengths: Union[tuple[float, ...], np.ndarray, float, None] = None
    threshold: float = 1.0
    zones: int = 10
    method: str = "zones"
    tolerance: Optional[float] = None
    material: str = "default"
    name: Optional[str] = None
    points: Optional[str] = None

    def __post_init__(self) -> None:
        c = self.centers
        if isinstance(c, (str, bytes, Mapping)) or not hasattr(c, "__len__") or len(c) == 0:
            v.fail("blob.centers", "must be a non-empty list of (x, y, z) points")
        v.check_sources(len(c), "blob.centers")
        arrays = isinstance(c, np.ndarray)
        ca = v.source_array(c, "blob.centers", 3)
        _set(self, "centers", ca if arrays else tuple(map(tuple, ca.tolist())))
        _set(self, "radius", v.coord(self.radius, "blob.radius", lo=0, lo_open=True))
        s = self.strengths
        if s is not None:
            if isinstance(s, (numbers.Real, np.floating, np.integer)) and not isinstance(s, bool):
                s = v.real(s, "blob.strengths", lo=0, lo_open=True)
            else:
                if isinstance(s, (str, bytes, Mapping)) or not hasattr(s, "__len__") or len(s) != len(ca):
                    v.fail("blob.strengths", f"must have one value per centre ({len(ca)})")
                sa = v.source_array(s, "blob.strengths", None)
                if not (sa > 0).any():
                    v.fail("blob.strengths", "at least one strength must be > 0")
                s = sa if isinstance(s, np.ndarray) else tuple(sa.tolist())
            _set(self, "strengths", s)
        _set(self, "threshold", v.real(self.threshold, "blob.threshold", lo=0, lo_open=True))
        self._check_extent()
        _set(self, "zones", v.integer(self.zones, "blob.zones", lo=2, hi=4096))
        v.choice(self.method, "blob.method", BLOB_METHODS)
        if self.tolerance is not None:
            _set(self, "tolerance", v.real(self.tolerance, "blob.tolerance", lo=0, lo_open=True))
        v.name(self.material, "blob.material")
        v.name(self.name, "blob.name")
        if self.points is not None:
            _set(self, "points", v.name(str(self.points) if isinstance(self.points, Path) else self.points,
                                        "blob.points"))

    @classmethod
    def from_points(cls, source: Any, *, strengths: Any = None, **fields: Any) -> "Blob":
        """A blob whose sources are particles: an (N, 3) array (or (N, 4), the
        fourth column the strengths), or a particle file (``.npy``, ``.npz``,
        ``.csv``, ``.ply``; :func:`lentis.particles.load_points`). ``strengths``
        given here override the file's; other keywords are Blob fields."""
        from .particles import load_points, split_columns
        if isinstance(source, (str, Path)):
            centers, file_strengths = load_points(source)
            fields.setdefault("points", str(Path(source).resolve()))
        else:
            centers, file_strengths = split_columns(np.asarray(source), "points")
        if strengths is None:
            strengths = file_strengths
        return cls(centers=centers, strengths=strengths, **fields)

    def _check_extent(self) -> None:
        """The largest source's sphere, R sqrt(max s / threshold), within MAX_COORDINATE."""
        s_max = float(np.abs(self.strength_array()).max())
        extent = self.radius * math.sqrt(s_max) / math.sqrt(self.threshold)
        if not extent <= v.MAX_COORDINATE:
            v.fail("blob.threshold", f"gives a source of radius R sqrt(s / threshold) = {extent:g}, beyond "
                                     f"{v.MAX_COORDINATE:g} (the range double precision can intersect)")

    def center_array(self) -> np.ndarray:
        """The centres as a read-only (N, 3) float64 array (no copy for array blobs)."""
        c = self.centers
        if isinstance(c, np.ndarray):
            return c
        a = np.array(c, dtype=np.float64)
        a.setflags(write=False)
        return a

    def strength_array(self) -> np.ndarray:
        """s_i as an (N,) float64 array."""
        s, n = self.strengths, len(self.centers)
        if s is None:
            return np.ones(n)
        if isinstance(s, float):
            return np.full(n, s)
        return s if isinstance(s, np.ndarray) else np.asarray(s, dtype=float)

    def centroid(self) -> Vec3:
        return tuple(np.mean(self.center_array(), axis=0).tolist())  # type: ignore[return-value]

    # Values, not identities: numpy arrays make the generated __eq__ raise
    def _key(self) -> tuple:
        out = []
        for f in dataclasses.fields(self):
            x = getattr(self, f.name)
            if f.name == "centers":
                x = self.center_array()
            elif f.name == "strengths" and x is not None and not isinstance(x, float):
                x = self.strength_array()
            out.append(("array", x.shape, x.tobytes()) if isinstance(x, np.ndarray) else x)
        return tuple(out)

    def __eq__(self, other: object) -> bool:
        if other.__class__ is not self.__class__:
            return NotImplemented
        return self is other or self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(self._key())

    # -- the registry entry (Shape) --------------------------------------------
    type_name: ClassVar[str] = "blob"

    def add_to(self, cs: Any, **ids: int) -> None:
        cs.add_blob(centers=np.asarray(self.centers, dtype=np.float64), strengths=self.strength_array(),
                    radius=self.radius, threshold=self.threshold, zones=self.zones,
                    method=kargs.enum(cs, "BlobMethod")[self.method], tolerance=self.tolerance or 0.0, **ids)

    def extent(self) -> tuple[float, Optional[float]]:
        """The blob's reach (as its kernel bounds it: cpp/shapes/blob.hpp, Blob::prepare)
        and its smallest source sphere."""
        s = self.strength_array()
        live = s != 0                                   # the kernel drops null sources
        centers = np.asarray(self.centers, dtype=float)
        if not live.all():  # (masking copies: a million sources' centres are 24 MB)
            s, centers = s[live], centers[live]
        n_pos = int(np.count_nonzero(s > 0))
        spread = self.zones if self.method == "zones" else n_pos
        reach = self.radius * math.sqrt(spread * float(s.max()) / self.threshold)
        magnitude = max(-float(centers.min()), float(centers.max())) + reach
        feature = self.radius * math.sqrt(float(np.abs(s).min()) / self.threshold)
        return magnitude, feature

    def describe(self) -> str:
        return f"{len(self.centers)} sources, threshold {self.threshold:g}, {self.method}" + (
            f" ({self.zones} zones)" if self.method == "zones" else "")


# --------------------------------------------------------------------------
# lights
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class PointLight(_Replace):
    """A point light adding ``albedo color intensity max(0, n.l) g(r)`` (Lambert)
    and the matching Blinn-Phong term, with g = 1 (``falloff="none"``, as in the
    tutorial) or 1/r^2 (``"inverse_square"``)."""

    _kind = "light"

    position: Vec3 = (0.0, 10.0, 0.0)
    color: Vec3 = (1.0, 1.0, 1.0)
    intensity: float = 1.0
    falloff: str = "none"

    def __post_init__(self) -> None:
        _set(self, "position", v.point(self.position, "light.position"))
        _set(self, "color", v.color(self.color, "light.color", hi=v.MAX_RADIANCE))
        _set(self, "intensity", v.real(self.intensity, "light.intensity", lo=0, hi=v.MAX_RADIANCE))
        if max(self.color) * self.intensity > v.MAX_RADIANCE:
            v.fail("light.intensity", f"color * intensity must be <= {v.MAX_RADIANCE:g}")
        v.choice(self.falloff, "light.falloff", ("none", "inverse_square"))


# --------------------------------------------------------------------------
# environment
# --------------------------------------------------------------------------

ENV_KINDS = ("constant", "latlong", "cubemap", "sky")


@dataclass(frozen=True, eq=False)
class Environment(_Fields):
    """Radiance arriving from infinity; build with the class methods.

    ``constant(color)``; ``latlong(array_or_path, scale=1)`` an equirectangular
    image (H, W, 3) in linear light; ``cubemap(faces, scale=1)`` six square
    images in the OpenGL order +x, -x, +y, -y, +z, -z; ``sky(...)`` a
    procedural zenith-horizon gradient with an optional sun disc.
    """

    kind: str = "constant"
    color: Vec3 = (0.0, 0.0, 0.0)
    image: Optional[np.ndarray] = None        # latlong (H, W, 3) or cube (6, S, S, 3), float32
    path: Union[str, tuple[str, ...], None] = None  # where the image came from, for save_scene
    scale: float = 1.0
    zenith: Vec3 = (0.1, 0.3, 0.8)
    horizon: Vec3 = (0.7, 0.8, 1.0)
    ground: Vec3 = (0.25, 0.22, 0.2)
    sun_direction: Optional[Vec3] = None
    sun_color: Vec3 = (0.0, 0.0, 0.0)
    sun_size: float = 0.5                       # angular radius, degrees

    def __post_init__(self) -> None:
        v.choice(self.kind, "environment.kind", ENV_KINDS)
        _set(self, "color", v.color(self.color, "environment.color"))
        _set(self, "scale", v.real(self.scale, "environment.scale", lo=0, hi=v.MAX_RADIANCE))
        for f in ("zenith", "horizon", "ground", "sun_color"):
            _set(self, f, v.color(getattr(self, f), f"environment.{f}"))
        for f in ("color", "zenith", "horizon", "ground", "sun_color"):
            if max(getattr(self, f)) > v.MAX_RADIANCE:
                v.fail(f"environment.{f}", f"radiance must be <= {v.MAX_RADIANCE:g}")
        if self.sun_direction is not None:
            _set(self, "sun_direction", v.vec3(self.sun_direction, "environment.sun_direction", nonzero=True))
        _set(self, "sun_size", v.real(self.sun_size, "environment.sun_size", lo=0, hi=90))
        self._check_path()
        if self.kind in ("latlong", "cubemap"):
            img = self.image
            if img is None:
                v.fail("environment.image", f"a {self.kind} environment needs an image")
            img = np.ascontiguousarray(img, dtype=np.float32)
            if self.kind == "latlong":
                if img.ndim != 3 or img.shape[2] not in (3, 4) or img.shape[0] < 1 or img.shape[1] < 1:
                    v.fail("environment.image", f"must have shape (H, W, 3) with H, W >= 1, got {img.shape}")
                img = np.ascontiguousarray(img[:, :, :3])
            else:
                if img.ndim != 4 or img.shape[0] != 6 or img.shape[1] != img.shape[2] or img.shape[3] < 3 \
                        or img.shape[1] < 1:
                    v.fail("environment.image", f"cube map faces must be 6 square images (6, S, S, 3), got {img.shape}")
                img = np.ascontiguousarray(img[..., :3])
            bad = int(np.count_nonzero(~np.isfinite(img)))
            if bad:
                v.fail("environment.image", f"has {bad} NaN or infinite texel values")
            if img.min() < 0:
                v.fail("environment.image", "texels must be >= 0 (linear radiance)")
            if float(img.max()) * self.scale > v.MAX_RADIANCE:
                v.fail("environment.image", f"texel radiance (times scale) must be <= {v.MAX_RADIANCE:g}")
            img.setflags(write=False)
            _set(self, "image", img)

    def _check_path(self) -> None:
        p = self.path
        if p is None:
            return
        if self.kind not in ("latlong", "cubemap"):
            v.fail("environment.path", f"applies only to latlong and cubemap environments, not {self.kind!r}")
        ok = isinstance(p, str) if self.kind == "latlong" else (
            isinstance(p, tuple) and len(p) == 6 and all(isinstance(q, str) for q in p))
        if not ok:
            v.fail("environment.path", f"must be {'a file name' if self.kind == 'latlong' else 'six file names'}, "
                                       f"got {p!r}")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Environment):
            return NotImplemented
        for f in dataclasses.fields(self):
            if f.name == "path":  # provenance, not content
                continue
            a, b = getattr(self, f.name), getattr(other, f.name)
            if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
                if a is None or b is None or a.shape != b.shape or not np.array_equal(a, b):
                    return False
            elif a != b:
                return False
        return True

    __hash__ = None  # type: ignore[assignment]

    @classmethod
    def constant(cls, color: Union[float, Sequence[float]] = 1.0) -> "Environment":
        return cls(kind="constant", color=color)  # type: ignore[arg-type]

    @classmethod
    def latlong(cls, image: Union[np.ndarray, str, Path], scale: float = 1.0) -> "Environment":
        path = None
        if isinstance(image, (str, Path)):
            from .io import read_image
            path = str(image)
            image = read_image(image)
        return cls(kind="latlong", image=image, path=path, scale=scale)

    @classmethod
    def cubemap(cls, faces: Union[np.ndarray, Sequence[Union[np.ndarray, str, Path]]],
                scale: float = 1.0) -> "Environment":
        path = None
        if not isinstance(faces, np.ndarray):
            if len(faces) != 6:
                v.fail("environment.faces", f"a cube map needs 6 faces (+x, -x, +y, -y, +z, -z), got {len(faces)}")
            if all(isinstance(f, (str, Path)) for f in faces):
                path = tuple(str(f) for f in faces)
            from .io import read_image
            arrs = [read_image(f) if isinstance(f, (str, Path)) else np.asarray(f, dtype=np.float32) for f in faces]
            shapes = {a.shape for a in arrs}
            if len(shapes) != 1:
                v.fail("environment.faces", f"faces differ in shape: {sorted(shapes)}")
            faces = np.stack([a[..., :3] for a in arrs])
        return cls(kind="cubemap", image=faces, path=path, scale=scale)

    @classmethod
    def sky(cls, zenith: Optional[Sequence[float]] = None, horizon: Optional[Sequence[float]] = None,
            ground: Optional[Sequence[float]] = None, sun_direction: Optional[Sequence[float]] = None,
            sun_color: Union[float, Sequence[float], None] = None, sun_size: Optional[float] = None) -> "Environment":
        """The procedural sky; a field left as None takes its default, the
        Environment field's (the one place it is written)."""
        given = dict(zenith=zenith, horizon=horizon, ground=ground, sun_direction=sun_direction,
                     sun_color=sun_color, sun_size=sun_size)
        return cls(kind="sky", **{k: x for k, x in given.items() if x is not None})  # type: ignore[arg-type]


# --------------------------------------------------------------------------
# scene
# --------------------------------------------------------------------------

SAMPLERS = ("sobol", "random")
SHADOWS = ("opaque", "transmissive")
#: The values of ``Scene.precision``: "auto" (lentis.precision: float unless
#: the scene's scale needs double) or one of the kernel's precisions
#: (``lentis._native.PRECISIONS``, the C++ ``Real`` of a module).
PRECISION_CHOICES = ("auto", "float", "double")


@dataclass(frozen=True, eq=False)
class Scene(_Replace):
    """Everything a render needs.

    Parameters
    ----------
    width, height : int >= 1
        Image size in pixels.
    camera : Camera
    materials : dict[str, Material]
        Named materials; an object naming "default" without defining it gets
        ``Material()``.
    objects : list of shapes (:data:`SHAPES`: Sphere, Plane, Blob)
        Object ids (the ``object`` AOV) are positions in this list.
    lights : list of PointLight
    environment : Environment or None
        None is black.
    max_depth : int
        Hard cap on path vertices. Russian roulette on the throughput ends
        most paths earlier, but lossless glass keeps a throughput of 1, so
        the cap is what ends those; at 1024 its bias on the tutorial's glass
        blob is 2e-4 of the radiance (benchmarks/results/depth_bias.md).
    rr_depth : int
        Depth from which Russian roulette on the throughput starts.
    shadows : {"opaque", "transmissive"}
        Opaque (the tutorial's) or attenuated by dielectrics' transmission and
        absorption, without refraction of the shadow ray (no caustics).
    precision : {"auto", "float", "double"}
        The arithmetic of the kernel module that renders the scene. "double"
        is the reference and resolves features down to about 2^-24 of the
        scene's largest coordinate; "float" is the fast path, sound while the
        smallest feature (sphere radius, blob source radius, 2^10 blob
        tolerances) is at least 2^-10 of it; "auto" picks float when that
        holds and double otherwise (:func:`lentis.precision.resolve` states
        the rule and why). ``LENTIS_PRECISION=float|double`` overrides what
        "auto" picks, never an explicit value. Rendering with "float" needs
        the single-precision kernel module; without it that is a ValueError
        naming scene.precision, while "auto" falls back to double.
    """

    width: int = 640
    height: int = 480
    camera: Camera = field(default_factory=Camera)
    materials: Mapping[str, Material] = field(default_factory=dict)
    objects: Sequence[Shape] = field(default_factory=tuple)
    lights: Sequence[PointLight] = field(default_factory=tuple)
    environment: Optional[Environment] = None
    max_depth: int = 1024
    rr_depth: int = 8
    shadows: str = "opaque"
    precision: str = "auto"

    def __post_init__(self) -> None:
        _set(self, "width", v.integer(self.width, "scene.width", lo=1, hi=1 << 15))
        _set(self, "height", v.integer(self.height, "scene.height", lo=1, hi=1 << 15))
        if self.width * self.height > v.limits.pixels:
            v.fail("scene.width", f"{self.width} x {self.height} = {self.width * self.height} pixels, over the "
                                  f"limit of {v.limits.pixels} (lentis.limits.pixels, LENTIS_LIMIT_PIXELS)")
        if not isinstance(self.camera, Camera):
            v.fail("scene.camera", f"must be a lentis.Camera, got {type(self.camera).__name__}")
        if not isinstance(self.materials, Mapping):
            v.fail("scene.materials", "must be a dict of name -> Material")
        mats = dict(self.materials)
        for k, m in mats.items():
            v.name(k, "scene.materials key")
            if not isinstance(m, Material):
                v.fail(f"materials.{k}", f"must be a lentis.Material, got {type(m).__name__}")
        _set(self, "materials", mats)
        objs = tuple(self.objects)
        names: set[str] = set()
        for i, o in enumerate(objs):
            if not isinstance(o, Shape):
                kinds = ", ".join(c.__name__ for c in SHAPES.values())
                v.fail(f"objects[{i}]", f"must be a shape ({kinds}), got {type(o).__name__}")
            if o.material not in mats and o.material != "default":
                known = ", ".join(repr(k) for k in mats) or "none defined"
                v.fail(f"objects[{i}].material", f"unknown material {o.material!r} (known: {known})")
            if o.name is not None:
                if o.name in names:
                    v.fail(f"objects[{i}].name", f"duplicate object name {o.name!r}")
                names.add(o.name)
        _set(self, "objects", objs)
        lights = tuple(self.lights)
        for i, light in enumerate(lights):
            if not isinstance(light, PointLight):
                v.fail(f"lights[{i}]", f"must be a lentis.PointLight, got {type(light).__name__}")
        _set(self, "lights", lights)
        self._check_totals()
        if self.environment is not None and not isinstance(self.environment, Environment):
            v.fail("scene.environment", "must be a lentis.Environment or None")
        _set(self, "max_depth", v.integer(self.max_depth, "scene.max_depth", lo=1, hi=1 << 16))
        _set(self, "rr_depth", v.integer(self.rr_depth, "scene.rr_depth", lo=1, hi=1 << 16))
        v.choice(self.shadows, "scene.shadows", SHADOWS)
        v.choice(self.precision, "scene.precision", PRECISION_CHOICES)
        cam = self.camera
        if isinstance(cam.focus_on, str) and cam.focus_on not in names:
            v.fail("camera.focus_on", f"no object is named {cam.focus_on!r}")
        # the focus plane must lie in front of the camera
        self.focus_distance()

    def _check_totals(self) -> None:
        """Limits over the whole scene: metaball sources, and radiance that stays
        finite (every shading term is an albedo times a light's power, summed
        over the lights, along at most max_depth mirror bounces of weight <= 1)."""
        sources = sum(len(o.centers) for o in self.objects if isinstance(o, Blob))
        if sources > v.limits.sources:
            v.fail("scene.objects", f"{sources} metaball sources in all, over the limit of {v.limits.sources} "
                                    "(lentis.limits.sources, LENTIS_LIMIT_SOURCES)")
        power = math.fsum(max(light.color) * light.intensity for light in self.lights)
        if not power:
            return
        albedo = max(max(*m.diffuse, *m.diffuse2, *m.specular)
                     for m in (self.material_of(o) for o in self.objects)) if self.objects else 0.0
        if albedo * power > v.MAX_RADIANCE:
            v.fail("scene.lights", f"the largest material colour ({albedo:g}) times the lights' total power "
                                   f"({power:g}) must be <= {v.MAX_RADIANCE:g}, so that radiance stays finite")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Scene):
            return NotImplemented
        return all(getattr(self, f.name) == getattr(other, f.name) for f in dataclasses.fields(self))

    __hash__ = None  # type: ignore[assignment]

    def object_named(self, name: str) -> Shape:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(name)

    def material_of(self, obj: Shape) -> Material:
        return self.materials.get(obj.material, Material())

    def focus_distance(self) -> float:
        """The focus plane's distance along the viewing direction."""
        cam = self.camera
        if cam.focus_on is None:
            return cam.focus_distance if cam.focus_distance is not None else cam.look_distance
        point = cam.focus_on if not isinstance(cam.focus_on, str) else self.object_named(cam.focus_on).centroid()
        d = cam.depth_of(point)
        if not d > 0:
            v.fail("camera.focus_on", f"the focus point lies behind the camera (depth {d:g})")
        return d


__all__ += [cls.__name__ for cls in SHAPES.values()]
