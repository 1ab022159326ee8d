"""Which precision renders a scene: the kernel's float or its double module.

``Scene.precision`` is "float" (the fast path), "double" (today's numerics,
the reference) or "auto" (the default), which :func:`resolve` turns into one
of the two by the scene's scale:

    M = the largest absolute coordinate a ray or a hit point can carry
    f = the smallest length the scene resolves
    "auto" -> "float" if M <= 2^10 f, else "double"

(:func:`scene_extent` gives (M, f); a scene with no bounded feature, planes
only, takes f = M, and M = 0 is float.) Scenes the float kernel cannot render
at all are double whatever the ratio, and an explicit "float" for them is a
ValueError (:func:`float_unable`): lengths outside 2^-60..2^60, and values
beyond 2^60. Blobs render in both: their marches compute in double in the
float kernel too (cpp/shapes/blob_model.hpp), which returns their hits in
float with an error bound the ray offsets cover.

Why 2^10: a hit point is found with an error of a few units in the last
place of its magnitude, so the kernel moves every ray it spawns off the
surface by a fixed fraction of the hit's magnitude (cpp/math.hpp,
offset_ray_origin): 2^-18 in float (32 float ulps, a few times the error bound
of a re-projected hit point), 2^-32 in double. A feature 2^-10 of the
magnitude is then still 2^8 = 256 offsets across, so a spawned ray neither
re-hits the surface it leaves nor jumps over the far side of a thin shell or
a small sphere; below that, float would skip such features or self-intersect.
Double resolves features down to about 2^-24 of the magnitude (2^8 of its
offsets), so it stays the reference for scenes far from their origin, or
with tiny objects beside large ones. A uniformly scaled scene keeps M / f,
so it resolves the same at every scale.

What counts, per source of coordinates:

* camera: its position; with a lens (aperture > 0) also the focus point
  along the view, through which the lens rays are aimed; an orthographic
  film's corners. The aperture radius is not a feature: blur is no geometry.
* sphere: max |centre component| + radius; feature: its radius.
* plane: max |point component|; no feature (it is unbounded).
* blob: max |source centre component| + its radius of influence, the
  farthest reach of a positive source where the kernel looks for the surface
  (cpp/shapes/blob.hpp, Blob::prepare: R sqrt(N s / T) for "zones" of N
  shells, R sqrt(n+ s / T) for "exact" with n+ positive sources); feature: the
  smallest source sphere R sqrt(|s| / T) (what a source alone would be; the
  Blob's ``radius`` R when all strengths equal the threshold). An exact
  blob's ``tolerance`` is not a feature: the march runs in double, and a hit
  point is moved off the surface by the larger of float's offset and 4
  tolerances.
* light: its position.
* material of an object, with a texture or bump: the noise lattice cell,
  1 / texture_scale or 1 / bump_scale, is a feature (float keeps a position
  within a cell as well as a feature that size).

``LENTIS_PRECISION=float|double`` (lentis._native.AUTO_PRECISION, read at
import) overrides what "auto" resolves to, for running a whole test suite in
one precision; an explicit "float" or "double" is never overridden.
"""

from __future__ import annotations

import math
from typing import Callable, Iterable, Optional

import numpy as np

from . import _native
from . import _validate as v
from .scene import Blob, Camera, Plane, Scene, Sphere

__all__ = ["FLOAT_RATIO", "FLOAT_RANGE", "scene_extent", "float_unable", "scale_precision",
           "auto_precision",
           "resolve", "explain"]

#: "auto" renders in float while M / f is at most this
FLOAT_RATIO = 2.0 ** 10
#: lengths float renders: within 1/FLOAT_RANGE .. FLOAT_RANGE
FLOAT_RANGE = 2.0 ** 60

#: (magnitude, feature or None) of one piece of a scene
Extent = tuple[float, Optional[float]]


def _max_abs(p: Iterable[float]) -> float:
    return max(abs(c) for c in p)


def _camera(cam: Camera, focus_distance: float, aspect: float) -> float:
    """The largest coordinate a camera ray starts from or is aimed at."""
    m = _max_abs(cam.position)
    if cam.projection == "orthographic":
        m += math.hypot(cam.width / 2, cam.width * aspect / 2)  # type: ignore[operator]
    if cam.aperture > 0:
        fwd = cam.frame()[0]
        m = max(m, _max_abs(p + focus_distance * d for p, d in zip(cam.position, fwd)))
    return m


def _sphere(o: Sphere) -> Extent:
    return _max_abs(o.center) + o.radius, o.radius


def _plane(o: Plane) -> Extent:
    return _max_abs(o.point), None


def _blob(o: Blob) -> Extent:
    """The blob's reach (as its kernel bounds it) and its smallest source sphere."""
    s = o.strength_array()
    live = s != 0                                   # the kernel drops null sources
    centers = np.asarray(o.centers, dtype=float)
    if not live.all():  # (masking copies: a million sources' centres are 24 MB)
        s, centers = s[live], centers[live]
    n_pos = int(np.count_nonzero(s > 0))
    spread = o.zones if o.method == "zones" else n_pos
    reach = o.radius * math.sqrt(spread * float(s.max()) / o.threshold)
    magnitude = max(-float(centers.min()), float(centers.max())) + reach
    feature = o.radius * math.sqrt(float(np.abs(s).min()) / o.threshold)
    return magnitude, feature


_SHAPES: dict[type, Callable[..., Extent]] = {Sphere: _sphere, Plane: _plane, Blob: _blob}


def _texture_features(scene: Scene) -> list[float]:
    """The noise lattice cells of the materials that objects use: a texture or
    bump at frequency k has cells 1/k across, and float keeps the position
    within a cell as well as it keeps a feature that size."""
    out = []
    for o in scene.objects:
        m = scene.materials.get(o.material)
        if m is not None and m.texture is not None:
            out.append(1.0 / m.texture_scale)
        if m is not None and m.bump > 0:
            out.append(1.0 / m.bump_scale)
    return out


def scene_extent(scene: Scene) -> tuple[float, float]:
    """(M, f): the scene's magnitude and its smallest feature (module
    docstring); f = M when nothing in the scene is bounded."""
    cam = scene.camera
    magnitudes = [_camera(cam, scene.focus_distance(), scene.height / scene.width)]
    magnitudes += [_max_abs(light.position) for light in scene.lights]
    features = _texture_features(scene)
    for o in scene.objects:
        m, f = _SHAPES[type(o)](o)
        magnitudes.append(m)
        if f is not None:
            features.append(f)
    magnitude = max(magnitudes)
    return magnitude, min(features) if features else magnitude


def float_unable(scene: Scene) -> Optional[str]:
    """Why the float kernel cannot render ``scene`` at all, or None.

    Range: a magnitude above 2^60 or a feature below 2^-60 leaves too little
    of float's exponent range (2^+-126) for the squares and inverse squares
    the kernel forms; an absorption, light power or environment scale above
    2^60 likewise."""
    magnitude, feature = scene_extent(scene)
    if magnitude > FLOAT_RANGE or (0 < feature < 1 / FLOAT_RANGE):
        return f"its lengths ({feature:.3g} to {magnitude:.3g}) are outside 2^-60..2^60, float's safe range"
    big = _largest_value(scene)
    if big > FLOAT_RANGE:
        return f"a material or light value ({big:.3g}) is beyond 2^60, float's safe range"
    return None


def _largest_value(scene: Scene) -> float:
    """The largest absorption coefficient, light power or environment scale:
    values the kernel multiplies by lengths or sums, so float must hold them
    with room to spare."""
    vals = [0.0]
    for m in scene.materials.values():
        vals += [abs(c) for c in m.absorption]
    for light in scene.lights:
        vals += [abs(c) * light.intensity for c in light.color]
    if scene.environment is not None and getattr(scene.environment, "scale", None) is not None:
        vals.append(abs(scene.environment.scale))
    return max(vals)


def scale_precision(scene: Scene) -> str:
    """The scale rule alone: "float" if M <= FLOAT_RATIO * f (or M = 0), else
    "double" (what float's ray offsets resolve, whatever the shapes)."""
    magnitude, feature = scene_extent(scene)
    return "float" if magnitude <= FLOAT_RATIO * feature else "double"


def auto_precision(scene: Scene) -> str:
    """What "auto" picks: "double" where the float kernel cannot render the
    scene (:func:`float_unable`), else the scale rule."""
    return "double" if float_unable(scene) else scale_precision(scene)


def resolve(scene: Scene) -> str:
    """The precision ``scene`` renders in, "float" or "double".

    An explicit ``scene.precision`` is kept; "float" is a ValueError naming
    scene.precision when no float module is built or the float kernel cannot
    render the scene (:func:`float_unable`: lengths beyond float's
    range). "auto" is LENTIS_PRECISION's choice when it names one (float only
    where the float kernel can render the scene), else :func:`auto_precision`,
    and double when no float module is built (like a missing AVX-512 module,
    a build without one still renders everything).
    """
    if scene.precision != "auto":
        if scene.precision not in _native.precisions_built():
            module = _native.MODULES["baseline", scene.precision]
            v.fail("scene.precision", f"{scene.precision!r} needs a {scene.precision} kernel module (lentis.{module}), "
                                      f"which this build does not have (built: {', '.join(_native.precisions_built())})"
                                      "; use 'auto' or 'double'")
        why = float_unable(scene) if scene.precision == "float" else None
        if why:
            v.fail("scene.precision", f"'float' cannot render this scene: {why}; use 'auto' or 'double'")
        return scene.precision
    if "float" not in _native.precisions_built():
        return "double"
    if _native.AUTO_PRECISION == "float":
        return "double" if float_unable(scene) else "float"
    if _native.AUTO_PRECISION == "double":
        return "double"
    return auto_precision(scene)


def explain(scene: Scene) -> str:
    """Why :func:`resolve` gives what it gives, in one line (``lentis info``)."""
    if scene.precision != "auto":
        return f"set by the scene (precision = {scene.precision!r})"
    unable = float_unable(scene)
    if unable:
        return f"auto: double, since {unable}"
    if _native.AUTO_PRECISION != "auto":
        return f"auto, set by {_native.PRECISION_ENV_VAR}={_native.AUTO_PRECISION}"
    magnitude, feature = scene_extent(scene)
    ratio = magnitude / feature if feature > 0 else 0.0
    rule = auto_precision(scene)
    why = (f"auto: largest coordinate {magnitude:.4g} / smallest feature {feature:.4g} = {ratio:.4g} "
           f"{'<=' if rule == 'float' else '>'} 2^10")
    if rule not in _native.precisions_built():
        why += f", which picks {rule}, but this build has no {rule} module"
    return why
