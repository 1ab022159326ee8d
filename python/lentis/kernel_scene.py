"""The translation of a validated :class:`lentis.Scene` into the kernel's
``Scene`` (``cpp/scene.hpp``, bound in ``cpp/bindings.cpp``), of the kernel
module that renders it: the camera, the materials, every shape through its
own kernel call (:meth:`lentis.scene.Shape.add_to`), the lights, the
environment and the options. Rendering is :mod:`lentis.render`.
"""

from __future__ import annotations

import math
import sys
from typing import Any

from . import _kernel_args as k
from . import _native
from . import _validate as v
from . import precision as _precision
from .scene import Blob, Material, Scene, SAMPLERS

__all__ = ["build_core_scene", "kernel_precision"]


def build_core_scene(scene: Scene, sampler: str = "sobol") -> Any:
    """Translate a validated :class:`Scene` into the kernel's ``Scene``, of the
    kernel module that renders it: ``lentis._native.core_for`` in the scene's
    precision (:func:`lentis.precision.resolve`; :func:`kernel_precision`
    says which one a kernel scene computes in)."""
    v.choice(sampler, "sampler", SAMPLERS)
    cs = _native.core_for(blobs=any(isinstance(o, Blob) for o in scene.objects),
                          precision=_precision.resolve(scene)).Scene()
    _set_camera(cs, scene)
    index: dict[str, int] = {}
    for i, o in enumerate(scene.objects):
        if o.material not in index:
            index[o.material] = _add_material(cs, scene.materials.get(o.material) or Material())
        o.add_to(cs, material=index[o.material], object_id=i)
    for light in scene.lights:
        cs.add_light(position=light.position, power=tuple(c * light.intensity for c in light.color),
                     inverse_square=light.falloff == "inverse_square")
    if scene.environment is not None:
        _set_environment(cs, scene.environment)
    cs.set_options(max_depth=scene.max_depth, rr_depth=scene.rr_depth,
                   sampler=k.enum(cs, "SamplerKind")[sampler],
                   shadows=k.enum(cs, "ShadowMode")[scene.shadows])
    return cs


def kernel_precision(cs: Any) -> str:
    """"float" or "double": the precision of the module that made kernel scene
    `cs` (its ``PRECISION``; modules built before there were float ones are double)."""
    return str(getattr(sys.modules[type(cs).__module__], "PRECISION", "double"))


def _set_camera(cs: Any, scene: Scene) -> None:
    cam = scene.camera
    fwd, right, up = cam.frame()
    cs.set_camera(position=cam.position, fwd=fwd, right=right, up=up, width=scene.width, height=scene.height,
                  projection=k.enum(cs, "Projection")[cam.projection],
                  tan_half_fov=math.tan(math.radians(cam.fov) / 2), ortho_width=cam.width or 1.0,
                  aperture=cam.aperture, aperture_ratio=cam.aperture_ratio,
                  focus_distance=scene.focus_distance(),
                  focus_surface=k.enum(cs, "FocusSurface")[cam.focus_surface],
                  blades=cam.blades, blade_rotation=math.radians(cam.blade_rotation))


def _add_material(cs: Any, m: Material) -> int:
    return cs.add_material(
        diffuse=m.diffuse, diffuse2=m.diffuse2, texture=k.enum(cs, "TextureKind")[m.texture or "none"],
        texture_scale=m.texture_scale, texture_frame=m.texture_frame, bump=m.bump,
        bump_scale=m.bump_scale, specular=m.specular, shininess=m.shininess, reflection=m.reflection,
        transmission=m.transmission, ior=m.ior or 0.0, absorption=m.absorption)


def _set_environment(cs: Any, env: Any) -> None:
    if env.kind == "constant":
        cs.set_environment_constant(color=env.color)
    elif env.kind in ("latlong", "cubemap"):
        cs.set_environment_image(image=env.image, cubemap=env.kind == "cubemap", scale=env.scale)
    elif env.kind == "sky":
        sun = k.direction(env.sun_direction or (0.0, 1.0, 0.0))
        sun_color = env.sun_color if env.sun_direction is not None else (0.0, 0.0, 0.0)
        cs.set_environment_sky(zenith=env.zenith, horizon=env.horizon, ground=env.ground, sun_direction=sun,
                               sun_color=sun_color, sun_cos=math.cos(math.radians(env.sun_size)))
