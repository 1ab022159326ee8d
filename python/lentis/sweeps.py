"""Parameter sweeps: dotted paths into a scene (``camera.aperture``,
``objects[1].radius``, ``materials.glass.ior``), :func:`set_path` to change
values there (validated, one ``replace`` per object), and :func:`sweep`, the
cartesian product of values over a base scene as named scenes
(:class:`Sweep`), which :func:`lentis.render_many` renders.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import re
from collections.abc import Mapping, Sequence
from typing import Any, Iterable, Optional

import numpy as np

from .scene import Scene

__all__ = ["sweep", "Sweep", "set_path"]


_TOKEN = re.compile(r"""\.?([A-Za-z_]\w*)|\.(\d+)|\[\s*(-?\d+)\s*\]|\[\s*(['"])(.*?)\4\s*\]""")


def _parse_path(path: str) -> tuple[tuple[str, Any], ...]:
    """``"objects[1].radius"`` -> (("attr", "objects"), ("index", 1), ("attr", "radius")).

    Components: ``.name`` (a field, or a key of ``materials``), ``[i]`` or
    ``.i`` (a list index, negative from the end), ``["name"]`` (a material
    key, or the object named so in ``objects``).
    """
    if not isinstance(path, str) or not path:
        raise ValueError(f"sweep axis: a path must be a non-empty string, got {path!r}")
    tokens = []
    pos = 0
    while pos < len(path):
        m = _TOKEN.match(path, pos)
        if not m or (pos == 0 and not m.group(1)) or (pos > 0 and m.group(1) and path[pos] != "."):
            raise ValueError(f"sweep axis {path!r}: malformed path at {path[pos:]!r} "
                             "(use e.g. camera.aperture, objects[1].radius, materials.glass.ior)")
        if m.group(1):
            tokens.append(("attr", m.group(1)))
        elif m.group(2) is not None:
            tokens.append(("index", int(m.group(2))))
        elif m.group(3) is not None:
            tokens.append(("index", int(m.group(3))))
        else:
            tokens.append(("key", m.group(5)))
        pos = m.end()
    return tuple(tokens)


_LEAF = object()


def _apply(obj: Any, tree: dict, where: str) -> Any:
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        names = [f.name for f in dataclasses.fields(obj)]
        changes = {}
        for (kind, key), sub in tree.items():
            if kind != "attr" or key not in names:
                what = f"[{key!r}]" if kind != "attr" else f".{key}"
                raise ValueError(f"sweep axis {where}{what}: {type(obj).__name__} has no field "
                                 f"{key!r} (fields: {', '.join(names)})")
            changes[key] = sub[_LEAF] if _LEAF in sub else _apply(getattr(obj, key), sub, f"{where}.{key}".lstrip("."))
        return obj.replace(**changes) if hasattr(obj, "replace") else dataclasses.replace(obj, **changes)
    if isinstance(obj, Mapping):
        new = dict(obj)
        for (kind, key), sub in tree.items():
            if kind == "index" or key not in new:
                known = ", ".join(repr(k) for k in new) or "none"
                raise ValueError(f"sweep axis {where}: no entry {key!r} (known: {known})")
            new[key] = sub[_LEAF] if _LEAF in sub else _apply(new[key], sub, f"{where}.{key}")
        return new
    if isinstance(obj, (tuple, list)):
        new_list = list(obj)
        for (kind, key), sub in tree.items():
            if kind != "index":  # an element by its name
                hits = [i for i, o in enumerate(new_list) if getattr(o, "name", None) == key]
                if not hits:
                    raise ValueError(f"sweep axis {where}: no element named {key!r}")
                i = hits[0]
            else:
                i = key
                if not -len(new_list) <= i < len(new_list):
                    raise ValueError(f"sweep axis {where}[{i}]: index out of range ({len(new_list)} elements)")
            new_list[i] = sub[_LEAF] if _LEAF in sub else _apply(new_list[i], sub, f"{where}[{key}]")
        return tuple(new_list)
    raise ValueError(f"sweep axis {where}: cannot set a part of a {type(obj).__name__}")


def set_path(scene: Scene, changes: Mapping[str, Any]) -> Scene:
    """A copy of ``scene`` with the values at dotted paths changed, validated.

    Changes to fields of the same object are applied together (one
    ``replace`` per object), so e.g. ``camera.projection`` and
    ``camera.width`` can change at once.

    >>> set_path(scene, {"camera.aperture": 0.1, "objects[1].radius": 2.0})  # doctest: +SKIP
    """
    tree: dict = {}
    for path, value in changes.items():
        tokens = _parse_path(path)
        node = tree
        for i, tok in enumerate(tokens):
            if _LEAF in node:
                raise ValueError(f"sweep axis {path!r} lies inside another axis")
            node = node.setdefault(tok, {})
        if node:
            raise ValueError(f"sweep axis {path!r} contains another axis")
        node[_LEAF] = value
    return _apply(scene, tree, "")


def _fmt_value(x: Any) -> str:
    if isinstance(x, (bool, np.bool_)):
        return "true" if x else "false"
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, (float, np.floating)):
        return repr(float(x))
    if isinstance(x, str):
        return x
    if isinstance(x, (tuple, list, np.ndarray)):
        return ",".join(_fmt_value(y) for y in x)
    if x is None:
        return "none"
    # objects (a Material, an Environment): their type and a digest of their value
    return f"{type(x).__name__}-{hashlib.sha1(repr(x).encode()).hexdigest()[:8]}"


def _safe(text: str) -> str:
    return re.sub(r"[^\w.,+=-]+", "-", text).strip("-") or "-"


def _path_label(path: str) -> str:
    return _safe(re.sub(r"""\[\s*(['"]?)(.*?)\1\s*\]""", r".\2", path))


def _axis_labels(paths: list[str]) -> dict[str, str]:
    """Short labels for names: the last field of each path ("aperture",
    "radius", "position.1"), or the whole path where those would collide."""
    full = {p: _path_label(p) for p in paths}
    short = {}
    for p, lab in full.items():
        parts = lab.split(".")
        k = len(parts) - 1
        while k > 0 and parts[k].lstrip("-").isdigit():
            k -= 1
        short[p] = ".".join(parts[k:])
    if len(set(short.values())) == len(short):
        return short
    return full


class Sweep(Sequence):
    """The items of a parameter sweep: ``(name, scene)`` pairs, with the values behind each.

    Attributes
    ----------
    base : Scene
    axes : dict[str, list]
        Path -> values, in the order given (the first axis varies slowest).
    names, scenes : list
    params : list[dict]
        Path -> value of each item.
    """

    def __init__(self, base: Scene, axes: dict[str, list], names: list[str], scenes: list[Scene],
                 params: list[dict]) -> None:
        self.base, self.axes = base, axes
        self.names, self.scenes, self.params = names, scenes, params

    def __len__(self) -> int:
        return len(self.scenes)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            return [(n, s) for n, s in zip(self.names[i], self.scenes[i])]
        return (self.names[i], self.scenes[i])

    def __repr__(self) -> str:
        axes = ", ".join(f"{k}: {len(vals)}" for k, vals in self.axes.items())
        return f"Sweep({len(self)} scenes; {axes})"


def sweep(base: Scene, axes: Optional[Mapping[str, Sequence[Any]]] = None, /, *, prefix: str = "",
          **more_axes: Sequence[Any]) -> Sweep:
    """The cartesian product of parameter values over ``base``, as named scenes.

    Parameters
    ----------
    base : Scene
    axes : mapping, optional
        Dotted path -> list of values: ``"camera.aperture"``,
        ``"camera.focus_distance"``, ``"objects[1].radius"`` (or
        ``objects["glass blob"].radius`` by object name),
        ``"materials.glass.ior"``, ``"width"``, ``"lights[0].position"``,
        ``"camera.position[1]"``.
    prefix : str
        Prepended to every name.
    **more_axes
        More axes as keywords, ``__`` standing for ``.`` (``camera__aperture=[...]``);
        a dotted name works through ``**{"camera.aperture": [...]}``.

    Returns
    -------
    Sweep
        A sequence of ``(name, scene)``; the name encodes the values,
        ``aperture=0.5_width=320`` (the last field of each path, or the
        whole path, ``camera.aperture=0.5``, when those would collide). Every scene is built with
        ``replace`` and validated; an invalid combination raises
        ``ValueError`` naming it.
    """
    if not isinstance(base, Scene):
        raise TypeError(f"base must be a lentis.Scene, got {type(base).__name__}")
    all_axes: dict[str, list] = {}
    for source in (axes or {}), {k.replace("__", "."): val for k, val in more_axes.items()}:
        for path, values in source.items():
            if path in all_axes:
                raise ValueError(f"sweep axis {path!r} given twice")
            if isinstance(values, (str, bytes)) or not isinstance(values, Iterable):
                raise ValueError(f"sweep axis {path!r}: values must be a list, got {values!r}")
            vals = list(values)
            if not vals:
                raise ValueError(f"sweep axis {path!r}: no values")
            labels = [_fmt_value(x) for x in vals]
            if len(set(labels)) != len(labels):
                dup = next(lb for lb in labels if labels.count(lb) > 1)
                raise ValueError(f"sweep axis {path!r}: value {dup} appears twice")
            _parse_path(path)
            all_axes[path] = vals
    names, scenes, params = [], [], []
    keys = list(all_axes)
    labels = _axis_labels(keys)
    for combo in itertools.product(*(all_axes[k] for k in keys)):
        p = dict(zip(keys, combo))
        name = "_".join(f"{labels[k]}={_safe(_fmt_value(x))}" for k, x in p.items()) or "base"
        name = prefix + name
        if len(name) > 160:
            name = name[:140] + "-" + hashlib.sha1(name.encode()).hexdigest()[:12]
        try:
            scene = set_path(base, p) if p else base
        except ValueError as e:
            msg = str(e)
            raise ValueError(msg if msg.startswith("sweep axis") else f"sweep {name}: {msg}") from None
        names.append(name)
        scenes.append(scene)
        params.append(p)
    return Sweep(base, all_axes, names, scenes, params)
