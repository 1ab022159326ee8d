"""The lens maths, once: field of view and focal length, f-number and
aperture, the film distance, the circle of confusion and the limits of
depth of field.

The model is the camera's own (docs/conventions.md): a thin lens of radius
``aperture`` (scene units) in the plane through the camera position, focus
plane at ``focus`` along the view axis, film at the focal length. With scene
units in metres and a film ``sensor_width_mm`` wide (36, full frame, unless
said otherwise):

- focal length ``f = sensor_width / (2 tan(fov / 2))`` and back
  ``fov = 2 atan(sensor_width / (2 f))``;
- lens radius ``aperture = f / (2 N)`` for the f-number ``N``;
- a point at depth ``z`` blurs to a circle of diameter
  ``c = D f |z - s| / (z s)`` on the film (``D = 2 aperture``, ``s`` the
  focus distance); in pixels, with the film distance ``d = (W / 2) / tan(fov / 2)``,
  ``2 aperture d |z - s| / (z s)``;
- for a stated circle of confusion ``c`` (a fraction of the film width) the
  hyperfocal distance is ``H = D f / c = f^2 / (N c)``, and the limits of
  acceptable sharpness are ``H s / (H + s)`` and ``H s / (H - s)`` (inf from
  ``s >= H`` on).

:class:`lentis.Camera`, :mod:`lentis.explore` and the command line take these
from here; the tests check them against rendered blur circles.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

__all__ = ["SENSOR_WIDTH_MM", "focal_length_mm", "fov_of_focal_length", "aperture_of_f_number",
           "f_number_of_aperture", "film_distance", "hyperfocal_distance", "dof_limits", "coc_pixels"]

#: The film width (mm) of the photographic terms: 36 mm, full frame.
SENSOR_WIDTH_MM = 36.0


def focal_length_mm(fov: float, sensor_width_mm: float = SENSOR_WIDTH_MM) -> float:
    """Focal length (mm) of a horizontal field of view ``fov`` (degrees) on a sensor this wide."""
    return sensor_width_mm / (2 * math.tan(math.radians(fov) / 2))


def fov_of_focal_length(focal_mm: float, sensor_width_mm: float = SENSOR_WIDTH_MM) -> float:
    """The horizontal field of view (degrees) of a focal length; inverse of :func:`focal_length_mm`."""
    return math.degrees(2 * math.atan(sensor_width_mm / (2 * focal_mm)))


def aperture_of_f_number(focal_mm: float, f_number: float) -> float:
    """Lens radius in metres, ``f / (2 N)``, of a focal length (mm) at an f-number."""
    return (focal_mm / 1000.0) / (2 * f_number)


def f_number_of_aperture(focal_mm: float, aperture: float) -> float:
    """The f-number ``N = f / (2 aperture)`` of a lens radius in metres (inf for a pinhole)."""
    return math.inf if aperture <= 0 else (focal_mm / 1000.0) / (2 * aperture)


def film_distance(fov: float, width: int) -> float:
    """``d = (W / 2) / tan(fov / 2)``: the distance of the film from the pinhole, in pixels."""
    return (width / 2) / math.tan(math.radians(fov) / 2)


def hyperfocal_distance(aperture: float, fov: float, coc_fraction: float) -> float:
    """``H = D f / c`` in scene units: ``aperture`` the lens radius, ``coc_fraction`` = c / film width.

    With scene units in metres this is the photographic ``f^2 / (N c)``.
    """
    if aperture <= 0:
        return 0.0
    return 2 * aperture / (2 * math.tan(math.radians(fov) / 2) * coc_fraction)


def dof_limits(focus: float, aperture: float, fov: float, coc_fraction: float) -> tuple[float, float]:
    """Near and far limits of acceptable sharpness (scene units; far may be inf, pinhole gives (0, inf))."""
    h = hyperfocal_distance(aperture, fov, coc_fraction)
    if h <= 0:
        return 0.0, math.inf
    near = h * focus / (h + focus)
    far = h * focus / (h - focus) if focus < h else math.inf
    return near, far


def coc_pixels(depth: Any, focus: float, aperture: float, fov: float, width: int) -> np.ndarray:
    """Blur-circle diameter in pixels of points at plane depth ``depth`` (inf where depth is not finite)."""
    z = np.asarray(depth, dtype=np.float64)
    d = film_distance(fov, width)
    with np.errstate(invalid="ignore", divide="ignore"):
        c = 2 * aperture * d * np.abs(z - focus) / (z * focus)
    return np.where(np.isfinite(z) & (z > 0), c, np.inf)
