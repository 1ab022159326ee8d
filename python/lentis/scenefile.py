"""TOML scene files: :func:`load_scene` and :func:`save_scene`.

A scene file states only what differs from the defaults::

    width = 640
    height = 480
    precision = "double"     # auto (default) | float | double: lentis.precision

    [camera]
    position = [0.0, 1.0, -5.0]
    fov = 60.0
    aperture = 0.05

    [materials.glass]
    ior = 1.5
    transmission = 1.0
    reflection = 1.0

    [[objects]]
    type = "sphere"          # sphere | plane | blob
    center = [0.0, 0.0, 0.0]
    radius = 1.0
    material = "glass"

    [[lights]]
    position = [5.0, 5.0, -5.0]

    [environment]
    kind = "sky"             # constant | latlong | cubemap | sky
    # latlong: path = "sky.exr" (relative to this file), cubemap: paths = [6 files]

Saving then loading gives back an equal :class:`Scene` (floats are written
with their shortest exact representation). An environment image given as an
array is written beside the scene file as OpenEXR (float32, lossless).
Errors name the file, the field and, where it can be found, the line.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import re
import sys
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from . import _validate as v
from ._validate import SceneFileError
from .scene import SHAPES, Blob, Camera, Environment, Material, PointLight, Scene

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["load_scene", "save_scene", "scene_to_dict", "scene_from_dict", "scene_hash", "SceneFileError"]

PathLike = Union[str, Path]

_SHAPES = SHAPES  # file-format type name -> shape dataclass
#: the Scene's own values, top-level keys of a scene file
_TOP_KEYS = ("width", "height", "max_depth", "rr_depth", "shadows", "precision")
_SCENE_KEYS = {"camera", "materials", "objects", "lights", "environment", *_TOP_KEYS}
_ENV_KEYS = {"kind", "color", "path", "paths", "scale", "zenith", "horizon", "ground",
             "sun_direction", "sun_color", "sun_size"}


def _fields(cls: type) -> set[str]:
    return {f.name for f in dataclasses.fields(cls)}


def _line_of(text: Optional[str], key: str, after: Optional[str] = None, nth: int = 0) -> Optional[int]:
    """Best-effort line number of `key = ...` (after the nth header `after`)."""
    if text is None:
        return None
    lines = text.splitlines()
    start = 0
    if after is not None:
        hdr = re.compile(r"^\s*\[+\s*" + re.escape(after) + r"\s*\]+\s*(#.*)?$")
        hits = [i for i, ln in enumerate(lines) if hdr.match(ln)]
        if len(hits) > nth:
            start = hits[nth] + 1
    pat = re.compile(r"^\s*[\"']?" + re.escape(key) + r"[\"']?\s*=")
    for i in range(start, len(lines)):
        if i > start and after is not None and lines[i].lstrip().startswith("["):
            break
        if pat.match(lines[i]):
            return i + 1
    return None


class _Ctx:
    def __init__(self, source: str, text: Optional[str], base: Path) -> None:
        self.source, self.text, self.base = source, text, base

    def error(self, field: str, msg: str, key: Optional[str] = None, section: Optional[str] = None,
              nth: int = 0) -> SceneFileError:
        line = _line_of(self.text, key, section, nth) if key else None
        where = f"{self.source}:{line}" if line else self.source
        return SceneFileError(f"{where}: {field}: {msg}")

    def wrap(self, exc: ValueError, key: Optional[str] = None, section: Optional[str] = None,
             nth: int = 0, inner: Optional[str] = None) -> SceneFileError:
        """`exc` with the file and line of the field it names prepended.

        `inner` is the message of the dataclass's own error, whose leading
        field path (``material.ior: ...``) names the key to look up; scene
        level errors name ``objects[i].key`` or ``lights[i].key`` themselves.
        """
        msg = str(exc)
        field_key = key
        if field_key is None and section is None:
            m = re.match(r"^(objects|lights)\[(\d+)\]\.(\w+)", msg)
            if m:
                section, nth, field_key = m.group(1), int(m.group(2)), m.group(3)
        if field_key is None:
            m = re.match(r"^([\w.\[\]]+):", inner if inner is not None else msg)
            field_key = re.sub(r"\[\d+\]$", "", m.group(1).split(".")[-1]) if m else None
        line = _line_of(self.text, field_key, section, nth) if field_key else None
        where = f"{self.source}:{line}" if line else self.source
        return SceneFileError(f"{where}: {msg}")


def _check_keys(ctx: _Ctx, data: Any, allowed: set[str], where: str, section: Optional[str], nth: int = 0) -> None:
    if not isinstance(data, dict):
        raise ctx.error(where, f"must be a table, got {type(data).__name__}")
    for k in data:
        if k not in allowed:
            raise ctx.error(f"{where}.{k}", f"unknown key (allowed: {', '.join(sorted(allowed))})",
                            key=k, section=section, nth=nth)


def _materials(ctx: _Ctx, mats_data: Any) -> dict[str, Material]:
    if not isinstance(mats_data, dict):
        raise ctx.error("materials", "must be a table of named materials")
    materials = {}
    for name, md in mats_data.items():
        _check_keys(ctx, md, _fields(Material), f"materials.{name}", f"materials.{name}")
        try:
            materials[name] = Material(**md)
        except ValueError as e:
            raise ctx.wrap(ValueError(f"materials.{name}: {e}"), section=f"materials.{name}",
                           inner=str(e)) from None
    return materials


def _objects(ctx: _Ctx, obj_list: Any) -> list[Any]:
    objects = []
    if not isinstance(obj_list, list):
        raise ctx.error("objects", "must be an array of tables ([[objects]])")
    for i, od in enumerate(obj_list):
        if not isinstance(od, dict):
            raise ctx.error(f"objects[{i}]", "must be a table")
        od = dict(od)
        kind = od.pop("type", None)
        if not isinstance(kind, str) or kind not in _SHAPES:
            raise ctx.error(f"objects[{i}].type", f"must be one of {', '.join(_SHAPES)}, got {kind!r}",
                            key="type", section="objects", nth=i)
        cls = _SHAPES[kind]
        _check_keys(ctx, od, _fields(cls), f"objects[{i}]", "objects", nth=i)
        if cls is Blob and "points" in od:
            od = _blob_points(ctx, od, i)
        try:
            objects.append(cls(**od))
        except ValueError as e:
            raise ctx.wrap(ValueError(f"objects[{i}].{str(e).split('.', 1)[-1]}"), section="objects",
                           nth=i, inner=str(e)) from None
    return objects


def _blob_points(ctx: _Ctx, od: dict, i: int) -> dict:
    """A blob's ``points = "file"`` (beside the scene file): its centres and,
    unless the table gives them, its strengths, from the particle file."""
    from .particles import load_points

    name = od["points"]
    err = dict(key="points", section="objects", nth=i)
    if "centers" in od:
        raise ctx.error(f"objects[{i}].points", "give either points (a particle file) or centers, not both", **err)
    if not isinstance(name, str) or not name:
        raise ctx.error(f"objects[{i}].points", f"must be a particle file name, got {name!r}", **err)
    path = (ctx.base / name).resolve()
    try:
        centers, strengths = load_points(path)
    except (OSError, ValueError) as e:
        raise ctx.error(f"objects[{i}].points", str(e), **err) from None
    out = dict(od, centers=centers, points=str(path))
    if "strengths" not in od and strengths is not None:
        out["strengths"] = strengths
    return out


def _lights(ctx: _Ctx, light_list: Any) -> list[PointLight]:
    lights = []
    if not isinstance(light_list, list):
        raise ctx.error("lights", "must be an array of tables ([[lights]])")
    for i, ld in enumerate(light_list):
        _check_keys(ctx, ld, _fields(PointLight), f"lights[{i}]", "lights", nth=i)
        try:
            lights.append(PointLight(**ld))
        except ValueError as e:
            raise ctx.wrap(ValueError(f"lights[{i}].{str(e).split('.', 1)[-1]}"), section="lights",
                           nth=i, inner=str(e)) from None
    return lights


def scene_from_dict(data: dict[str, Any], *, source: str = "<dict>", text: Optional[str] = None,
                    base: Optional[Path] = None) -> Scene:
    """Build a :class:`Scene` from a dict of the scene file's structure.

    The dict holds what a TOML scene file holds (see the module docstring):
    only what differs from the defaults, objects tagged with ``type``. It is
    the inverse of :func:`scene_to_dict`, and errors are
    :class:`SceneFileError` naming ``source`` and the field::

        >>> import lentis as lt
        >>> scene = lt.scene_from_dict({
        ...     "width": 64, "height": 48,
        ...     "camera": {"position": [0, 1, -5], "fov": 50},
        ...     "materials": {"red": {"diffuse": [0.8, 0.1, 0.1]}},
        ...     "objects": [{"type": "sphere", "center": [0, 1, 0], "material": "red"},
        ...                 {"type": "plane"}],
        ...     "lights": [{"position": [5, 5, -5]}],
        ...     "environment": {"kind": "sky"},
        ... })
        >>> scene.objects[0].material, scene.camera.fov
        ('red', 50.0)

    Image environments (``path``, ``paths``) are read relative to ``base``.
    """
    ctx = _Ctx(source, text, base or Path("."))
    _check_keys(ctx, data, _SCENE_KEYS, "scene", None)
    top = {k: data[k] for k in _TOP_KEYS if k in data}

    cam_data = data.get("camera", {})
    _check_keys(ctx, cam_data, _fields(Camera), "camera", "camera")
    try:
        camera = Camera(**cam_data)
    except (ValueError, TypeError) as e:
        raise ctx.wrap(ValueError(str(e)), section="camera") from None

    materials = _materials(ctx, data.get("materials", {}))
    objects = _objects(ctx, data.get("objects", []))
    lights = _lights(ctx, data.get("lights", []))
    env = _environment(ctx, data["environment"]) if "environment" in data else None

    try:
        return Scene(camera=camera, materials=materials, objects=objects, lights=lights,
                     environment=env, **top)
    except ValueError as e:
        raise ctx.wrap(e) from None


def _image_files(ctx: _Ctx, ed: dict, key: str, count: int) -> list[Path]:
    """The environment's image file(s) named by ``key``, resolved and checked to exist."""
    names = ed.pop(key, None)
    if count == 1:
        names = [names] if isinstance(names, str) else None
    if not isinstance(names, list) or len(names) != count or not all(isinstance(n, str) and n for n in names):
        need = 'path = "image" (a file name)' if count == 1 else "6 face files (+x, -x, +y, -y, +z, -z)"
        raise ctx.error(f"environment.{key}", f"a {'latlong' if count == 1 else 'cubemap'} needs {need}",
                        key=key, section="environment")
    files = [ctx.base / n for n in names]
    for f in files:
        if not f.exists():
            raise ctx.error(f"environment.{key}", f"file not found: {f}", key=key, section="environment")
    return files


def _environment(ctx: _Ctx, data: Any) -> Environment:
    _check_keys(ctx, data, _ENV_KEYS, "environment", "environment")
    ed = dict(data)
    kind = ed.pop("kind", "constant")
    try:
        if kind == "latlong" or kind == "cubemap":
            scale = ed.pop("scale", 1.0)
            key = "path" if kind == "latlong" else "paths"
            files = _image_files(ctx, ed, key, 1 if kind == "latlong" else 6)
            try:
                env = (Environment.latlong(files[0], scale=scale) if kind == "latlong"
                       else Environment.cubemap(files, scale=scale))
            except ValueError as e:  # the image's own (its header) or the scale's
                field = "environment.scale" if str(e).startswith("environment.scale") else f"environment.{key}"
                raise ctx.error(field, str(e).split(": ", 1)[-1] if field.endswith("scale") else str(e),
                                key=field.split(".")[1], section="environment") from None
            if ed:
                raise ctx.error("environment", f"keys {sorted(ed)} do not apply to kind {kind!r}",
                                key=sorted(ed)[0], section="environment")
            return env
        for k in ("path", "paths"):
            if k in ed:
                raise ctx.error(f"environment.{k}", f"applies only to kind 'latlong' or 'cubemap', not {kind!r}",
                                key=k, section="environment")
        return Environment(kind=kind, **ed)
    except SceneFileError:
        raise
    except ValueError as e:
        raise ctx.wrap(e, section="environment") from None


def load_scene(path: PathLike) -> Scene:
    """Read a scene file; errors name the file, the field and the line.

    ``.toml`` files are lentis scenes; ``.txt`` files are read as the
    Codermind tutorial's own scene format (:mod:`lentis.tutorial_format`).
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"scene file not found: {p}")
    if p.suffix.lower() == ".txt":
        from .tutorial_format import load_tutorial_scene
        return load_tutorial_scene(p)
    raw = v.read_scene_bytes(p)
    try:
        text = raw.decode("utf-8-sig")  # a byte-order mark is allowed
    except UnicodeDecodeError as e:
        line = raw[:e.start].count(b"\n") + 1
        raise SceneFileError(f"{p}:{line}: not UTF-8 text (byte {e.start}): {e.reason}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise SceneFileError(f"{p}: malformed TOML: {e}") from None
    except RecursionError:
        raise SceneFileError(f"{p}: malformed TOML: arrays or tables nested too deeply") from None
    return scene_from_dict(data, source=str(p), text=text, base=p.parent)


def _changed(obj: Any, skip: tuple[str, ...] = ()) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        if f.name in skip:
            continue
        value = getattr(obj, f.name)
        default = f.default if f.default is not dataclasses.MISSING else (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else dataclasses.MISSING)  # type: ignore[misc]
        if value is None or (not isinstance(value, np.ndarray) and value == default):
            continue
        out[f.name] = _plain(value)
    return out


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, tuple):
        return [_plain(x) for x in value]
    return value


def scene_to_dict(scene: Scene, *, env_writer: Any = None, base: Optional[Path] = None) -> dict[str, Any]:
    """The TOML structure of a scene, holding only non-default values."""
    d: dict[str, Any] = {}
    for k in _TOP_KEYS:
        f = next(x for x in dataclasses.fields(Scene) if x.name == k)
        if getattr(scene, k) != f.default:
            d[k] = getattr(scene, k)
    cam = _changed(scene.camera)
    if cam:
        d["camera"] = cam
    if scene.materials:
        d["materials"] = {k: _changed(m) for k, m in scene.materials.items()}
    if scene.objects:
        objs = []
        for o in scene.objects:
            # a blob read from a particle file names the file (relative to
            # the new scene file) instead of listing its centres; array
            # strengths are taken as the file's
            skip = ("centers", "points") + (("strengths",) if isinstance(o.strengths, np.ndarray) else ()) \
                if isinstance(o, Blob) and o.points is not None else ()
            od = {"type": o.type_name, **_changed(o, skip=skip)}
            if skip:
                od["points"] = o.points if base is None else os.path.relpath(o.points, base)
            objs.append(od)
        d["objects"] = objs
    if scene.lights:
        d["lights"] = [_changed(light) for light in scene.lights]
    env = scene.environment
    if env is not None:
        ed: dict[str, Any] = {"kind": env.kind}
        if env.kind in ("latlong", "cubemap"):
            if env_writer is None:
                raise ValueError("environment.image: an image environment needs a file to be saved with")
            ed.update(env_writer(env))
            if env.scale != 1.0:
                ed["scale"] = env.scale
        else:
            ed.update(_changed(env, skip=("kind", "image", "path", "scale")))
        d["environment"] = ed
    return d


def _image_digest(env: Environment) -> dict[str, Any]:
    img = np.ascontiguousarray(env.image, dtype=np.float32)
    h = hashlib.sha256(repr(img.shape).encode())
    h.update(img.tobytes())
    return {"image_sha256": h.hexdigest()}


def scene_hash(scene: Scene) -> str:
    """SHA-256 of a scene's content (64 hex digits): its TOML structure
    (:func:`scene_to_dict`) as canonical JSON, with environment images hashed
    by value (shape and texels) rather than by file name. The one scene hash:
    batch manifests, render metadata and benchmark caches all use it."""
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a lentis.Scene, got {type(scene).__name__}")
    d = scene_to_dict(scene, env_writer=_image_digest)
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def save_scene(scene: Scene, path: PathLike) -> None:
    """Write a scene as TOML, only the values that differ from the defaults.

    An image environment is referenced by its original file when it came
    from one, else written beside the scene as ``<stem>.env.exr`` (latlong) or
    ``<stem>.env.<face>.exr`` (cube map faces px, nx, py, ny, pz, nz).
    """
    import tomli_w

    p = Path(path)
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a lentis.Scene, got {type(scene).__name__}")

    def env_writer(env: Environment) -> dict[str, Any]:
        from .io import write_image
        if env.path is not None:
            # came from files: reference them, relative to the new scene file
            rel = [os.path.relpath(Path(q).resolve(), p.parent.resolve()) for q in
                   ([env.path] if isinstance(env.path, str) else env.path)]
            return {"path": rel[0]} if env.kind == "latlong" else {"paths": rel}
        if env.kind == "latlong":
            out = p.with_name(p.stem + ".env.exr")
            write_image(out, env.image)
            return {"path": out.name}
        names = []
        for face, tag in zip(env.image, ("px", "nx", "py", "ny", "pz", "nz")):
            out = p.with_name(f"{p.stem}.env.{tag}.exr")
            write_image(out, face)
            names.append(out.name)
        return {"paths": names}

    data = scene_to_dict(scene, env_writer=env_writer, base=p.parent.resolve())
    p.write_text(tomli_w.dumps(data), encoding="utf-8")
