"""lentis: a physically minded ray tracer.

Thin-lens depth of field, metaball isosurfaces by the zone-table march and
Fresnel dielectrics, traced by a multithreaded C++ kernel; scenes are Python
dataclasses or TOML files, renders are float32 numpy arrays of linear light.

>>> import lentis as lt
>>> scene = lt.load_scene("scenes/codermind4.toml")          # doctest: +SKIP
>>> hdr = lt.render(scene, spp=64)                          # doctest: +SKIP
>>> lt.write_image("out.png", lt.tonemap(hdr, exposure="auto"))  # doctest: +SKIP
"""


from . import scene as _scene
from .scene import *  # noqa: F403 - Camera, Material, PointLight, Environment, Scene and every shape (SHAPES)
from .render import Renderer, RenderCancelled, RenderResult, render, render_aovs, render_with_aovs, trace_path
from .denoise import denoise
from .tonemap import auto_exposure, luminance, tonemap
from .io import read_image, write_image
from .scenefile import load_scene, save_scene
from .scenefile import scene_from_dict
from ._validate import SceneFileError, limits
from .batch import BatchResult, Sweep, render_many, sweep
from .tutorial_format import load_tutorial_scene
from . import generators, precision, studies
from ._native import build_info
from ._version import __version__


__all__ = [
    *_scene.__all__,
    "Renderer", "RenderCancelled", "render", "render_aovs", "render_with_aovs", "RenderResult",
    "denoise", "trace_path",
    "tonemap", "auto_exposure", "luminance", "read_image", "write_image",
    "load_scene", "save_scene", "load_tutorial_scene", "scene_from_dict", "SceneFileError", "limits",
    "render_many", "sweep", "Sweep", "BatchResult", "generators", "precision", "studies",
    "build_info",
]
