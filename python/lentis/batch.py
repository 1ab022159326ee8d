"""Batch rendering and parameter sweeps.

:func:`sweep` builds the cartesian product of parameter values over a base
scene, every variant made with ``dataclasses.replace`` and therefore
validated; :func:`render_many` renders a list of scenes in parallel on a
thread pool (the kernel releases the GIL; or in worker processes, or on a Dask
cluster), writes each image as it finishes and keeps a manifest so that an
interrupted run resumes where it stopped::

    import lentis as lt
    base = lt.load_scene("scenes/dof.toml")
    runs = lt.sweep(base, **{"camera.aperture": [0.0, 0.01, 0.02], "width": [160, 320]})
    done = lt.render_many(runs, "out/dof", spp=64)          # all cores, one thread each
    print(done.scenes_per_second, done.samples_per_second)

Output directory layout, one set per item ``NAME``: ``NAME.toml`` (the scene,
:func:`lentis.save_scene`), ``NAME.exr`` (linear float32 HDR), ``NAME.png``
(tonemapped, :func:`lentis.tonemap` with ``tonemap`` keyword arguments,
default automatic exposure), ``NAME.aovs.npz`` (``aovs=True``: depth,
normal and object arrays of :func:`lentis.render_aovs`), and
``manifest.jsonl``: one JSON object per finished item, appended (and
fsync'ed) as each item finishes, with ``name``, ``status``, ``scene`` (the
TOML file), ``scene_hash`` (:func:`scene_hash`), ``seed``, ``spp``,
``sampler``, ``width``, ``height``, ``samples``, ``seconds`` (render time in
the worker), ``precision`` (the kernel's that rendered it, "float" or
"double": :attr:`lentis.Renderer.precision`), ``threads``, ``outputs`` (format -> file, relative to the
directory), ``files`` (format -> ``bytes`` and ``sha256`` of the file
written), ``tonemap``, ``finished`` (UTC, ISO 8601), ``host``, ``pid`` and
``lentis`` (version). The last entry of a name wins.

Resume: with ``resume=True`` an item is skipped when its last manifest entry
is ``"ok"``, has the same scene hash, spp, seed, sampler (and tonemap, when
an 8-bit format is asked for) and all the requested output files exist with
the size and SHA-256 recorded (a truncated or replaced file is rendered again).
Images are written under a temporary name and renamed, and an entry is
appended only after its files are complete, so a killed run leaves no entry
for a half-written image. On KeyboardInterrupt the items not started are
cancelled and those already running are waited for and recorded before the
interrupt propagates. Worker processes end with their parent: they ask
Linux for SIGKILL at its death (``prctl(PR_SET_PDEATHSIG)``) and, on every
platform, a thread in each watches the parent's pid.

Seeds: an item's seed is :func:`item_seed` ``(seed, name)``, a 63-bit hash of
the base seed and the item's name, so it does not depend on the item's
position, the executor or the number of workers; ``same_seed=True`` uses
``seed`` itself for every item (correlated noise across a sweep), and an item
given as ``(name, scene, seed)`` has its own. Since a render depends only on
the scene, spp, seed and sampler, a batch gives the images of serial
:func:`lentis.render` calls bit for bit.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import datetime as _dt
import glob as _glob
import hashlib
import itertools
import json
import multiprocessing
import os
import re
import socket
import sys
import threading
import time
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Optional, Union

import numpy as np

from . import _validate as v
from ._progress import Bar
from .render import available_cores
from .scene import Environment, Scene, SAMPLERS

__all__ = ["render_many", "sweep", "Sweep", "BatchResult", "item_seed", "scene_hash", "set_path",
           "read_manifest"]

PathLike = Union[str, "os.PathLike[str]"]

_HDR_FORMATS = ("exr", "hdr")
_LDR_FORMATS = ("png", "jpg")
FORMATS = _HDR_FORMATS + _LDR_FORMATS
MANIFEST = "manifest.jsonl"


# --------------------------------------------------------------------------
# seeds and hashes
# --------------------------------------------------------------------------

def item_seed(seed: int, name: str) -> int:
    """The seed of item ``name`` in a batch with base seed ``seed`` (63 bits, deterministic)."""
    seed = v.integer(seed, "seed", lo=0, hi=(1 << 64) - 1)
    h = hashlib.blake2b(f"{seed}\0{name}".encode("utf-8"), digest_size=8).digest()
    return int.from_bytes(h, "little") >> 1


def _image_digest(env: Environment) -> dict[str, Any]:
    img = np.ascontiguousarray(env.image, dtype=np.float32)
    h = hashlib.sha256(repr(img.shape).encode())
    h.update(img.tobytes())
    return {"image_sha256": h.hexdigest()}


def scene_hash(scene: Scene) -> str:
    """SHA-256 of a scene's content (hex): its TOML structure as canonical JSON,
    with environment images hashed by value rather than by file name."""
    from .scenefile import scene_to_dict
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a lentis.Scene, got {type(scene).__name__}")
    d = scene_to_dict(scene, env_writer=_image_digest)
    text = json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


# --------------------------------------------------------------------------
# dotted paths and sweeps
# --------------------------------------------------------------------------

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


# --------------------------------------------------------------------------
# manifest
# --------------------------------------------------------------------------

def read_manifest(path: PathLike) -> dict[str, dict]:
    """The last entry of each name in a manifest (JSON lines); malformed lines are skipped."""
    p = Path(path)
    if p.is_dir():
        p = p / MANIFEST
    out: dict[str, dict] = {}
    if not p.exists():
        return out
    with open(p, "r", encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line:
                continue
            try:
                e = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut short by a kill
            if isinstance(e, dict) and isinstance(e.get("name"), str):
                out[e["name"]] = e
    return out


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _file_records(out: Path, outputs: Mapping[str, str]) -> dict[str, dict]:
    """Size and SHA-256 of each output file, for the manifest (resume checks them)."""
    return {k: {"bytes": (out / f).stat().st_size, "sha256": _sha256(out / f)} for k, f in outputs.items()}


def _outputs_intact(out: Path, entry: Mapping[str, Any], wanted: Sequence[str]) -> bool:
    """Every wanted output of a manifest entry exists with the size and checksum it records."""
    outputs, files = entry.get("outputs"), entry.get("files")
    if not isinstance(outputs, dict) or not isinstance(files, dict):
        return False
    for k in wanted:
        rec, name = files.get(k), outputs.get(k)
        if not isinstance(rec, dict) or not isinstance(name, str):
            return False
        p = out / name
        try:
            if not p.is_file() or p.stat().st_size != rec.get("bytes") or _sha256(p) != rec.get("sha256"):
                return False
        except OSError:
            return False
    return True


class _Manifest:
    def __init__(self, path: Path) -> None:
        self.path = path
        if path.exists() and path.stat().st_size > 0:
            with open(path, "rb") as f:
                f.seek(-1, os.SEEK_END)
                if f.read(1) != b"\n":  # a partial last line from a killed run
                    with open(path, "ab") as g:
                        g.write(b"\n")

    def append(self, entry: dict) -> None:
        line = json.dumps(entry, sort_keys=True) + "\n"
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(line)
            f.flush()
            os.fsync(f.fileno())


# --------------------------------------------------------------------------
# worker processes that cannot outlive their parent
# --------------------------------------------------------------------------

_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _worker_init(parent_pid: int) -> None:
    """Initializer of the process pool's workers: end when the parent process ends.

    On Linux the kernel sends SIGKILL at the parent's death (PR_SET_PDEATHSIG;
    the spawning thread is the one calling render_many, alive as long as the
    pool). Everywhere, a daemon thread polls the parent pid twice a second
    (the kernel releases the GIL, so it runs during a render) and exits the
    process once the worker has been re-parented.
    """
    if sys.platform.startswith("linux"):
        try:
            import ctypes
            import signal
            ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent_pid:  # the parent died before the prctl
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent_pid,), name="lentis-parent-watch", daemon=True).start()


def _watch_parent(parent_pid: int, interval: float = 0.5) -> None:
    while os.getppid() == parent_pid:
        time.sleep(interval)
    os._exit(1)


# --------------------------------------------------------------------------
# the work of one item (runs in the worker)
# --------------------------------------------------------------------------

def _write_outputs(out_dir: str, name: str, hdr: np.ndarray, aov: Optional[dict], formats: Sequence[str],
                   tonemap: dict) -> dict[str, str]:
    from .io import write_image
    from .tonemap import tonemap as tonemap_fn
    d = Path(out_dir)
    # arrays deserialised zero-copy (Dask, pickle 5) may be unaligned, which
    # OpenImageIO refuses ("buffer is wrong size"): give it an aligned copy
    hdr = np.require(hdr, dtype=np.float32, requirements=("C", "A"))
    tag = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
    outputs: dict[str, str] = {}
    ldr = None
    for fmt in formats:
        final = d / f"{name}.{fmt}"
        tmp = d / f".{name}.tmp-{tag}.{fmt}"
        if fmt in _HDR_FORMATS:
            write_image(tmp, hdr)
        else:
            if ldr is None:
                clean = np.where(np.isfinite(hdr), hdr, 0.0).clip(0.0, None)
                ldr = tonemap_fn(clean, **tonemap)
            write_image(tmp, ldr)
        os.replace(tmp, final)
        outputs[fmt] = final.name
    if aov is not None:
        final = d / f"{name}.aovs.npz"
        tmp = d / f".{name}.tmp-{tag}.npz"
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **aov)
        os.replace(tmp, final)
        outputs["aovs"] = final.name
    return outputs


def _run_task(task: dict) -> dict:
    """Render one item; runs in a worker process (or thread, or Dask worker)."""
    from .render import Renderer, render_aovs
    scene: Scene = task["scene"]
    t0 = time.perf_counter()
    if task["write"] == "worker":  # the scene file beside its images
        from .scenefile import save_scene
        save_scene(scene, Path(task["out_dir"]) / f"{task['name']}.toml")
    r = Renderer(scene, seed=task["seed"], threads=task["threads"], sampler=task["sampler"])
    r.step(task["spp"])
    hdr = r.image
    aov = render_aovs(scene, task["aovs"]) if task["aovs"] else None
    result = {"name": task["name"], "seconds": r.seconds, "nonfinite": int(r.nonfinite), "precision": r.precision,
              "host": socket.gethostname(), "pid": os.getpid()}
    if task["write"] == "worker":
        result["outputs"] = _write_outputs(task["out_dir"], task["name"], hdr, aov, task["formats"],
                                           task["tonemap"])
    else:
        result["hdr"], result["aov"] = hdr, aov
    result["wall_seconds"] = time.perf_counter() - t0
    return result


# --------------------------------------------------------------------------
# render_many
# --------------------------------------------------------------------------

class BatchResult(list):
    """The manifest entries of a batch, in item order (a list of dicts).

    Entries of items skipped by resume carry ``"cached": True``. Attributes:
    ``rendered`` and ``cached`` (counts), ``seconds`` (wall time of the
    batch), ``samples`` (samples rendered in this run),
    ``scenes_per_second`` and ``samples_per_second`` (of this run's
    renders, over the wall time), ``out_dir`` and ``manifest`` (paths).
    """

    rendered: int = 0
    cached: int = 0
    seconds: float = 0.0
    samples: int = 0
    out_dir: Optional[Path] = None
    manifest: Optional[Path] = None

    @property
    def scenes_per_second(self) -> float:
        return self.rendered / self.seconds if self.seconds > 0 else 0.0

    @property
    def samples_per_second(self) -> float:
        return self.samples / self.seconds if self.seconds > 0 else 0.0


def _check_name(name: Any, i: int) -> str:
    if not isinstance(name, str) or not name:
        raise ValueError(f"items[{i}]: the name must be a non-empty string, got {name!r}")
    if "/" in name or "\\" in name or "\0" in name or name.startswith(".") or len(name) > 200:
        raise ValueError(f"items[{i}]: name {name!r} cannot be a file name (no '/', '\\', leading '.', "
                         "at most 200 characters)")
    return name


def _normalise_items(items: Any) -> list[tuple[str, Scene, Optional[int]]]:
    if isinstance(items, Scene):
        items = [items]
    elif isinstance(items, Mapping):
        items = list(items.items())
    items = list(items)
    width = max(4, len(str(len(items) - 1)))
    out = []
    names: set[str] = set()
    for i, it in enumerate(items):
        explicit = None
        if isinstance(it, Scene):
            name, scene = f"scene{i:0{width}d}", it
        elif isinstance(it, tuple) and len(it) in (2, 3):
            name, scene = it[0], it[1]
            if len(it) == 3:
                explicit = v.integer(it[2], f"items[{i}] seed", lo=0, hi=(1 << 64) - 1)
        else:
            raise TypeError(f"items[{i}]: expected a Scene, (name, scene) or (name, scene, seed), "
                            f"got {type(it).__name__}")
        name = _check_name(name, i)
        if not isinstance(scene, Scene):
            raise TypeError(f"items[{i}] ({name}): expected a lentis.Scene, got {type(scene).__name__}")
        if name in names:
            raise ValueError(f"items[{i}]: duplicate name {name!r}")
        names.add(name)
        out.append((name, scene, explicit))
    return out


def _is_dask_client(obj: Any) -> bool:
    return type(obj).__module__.startswith("distributed") and hasattr(obj, "submit") and hasattr(obj, "gather")


# --------------------------------------------------------------------------
# render_many: settings, planning and the cache check, the recorder, the executors
# --------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class _Settings:
    """The validated settings shared by every item of a batch."""

    spp: int
    seed: int
    threads: int
    sampler: str
    formats: tuple[str, ...]
    aovs: tuple[str, ...]
    tonemap: dict
    same_seed: bool
    write: str

    @property
    def wanted_outputs(self) -> list[str]:
        return list(self.formats) + (["aovs"] if self.aovs else [])

    @property
    def uses_ldr(self) -> bool:
        return any(f in _LDR_FORMATS for f in self.formats)


def _settings(spp: int, seed: int, threads: int, sampler: str, formats: Any, aovs: Any,
              tonemap: Optional[Mapping[str, Any]], same_seed: bool, write: str) -> _Settings:
    if isinstance(formats, str):
        formats = (formats,)
    formats = tuple(formats)
    for f in formats:
        v.choice(f, "formats", FORMATS)
    if len(set(formats)) != len(formats):
        v.fail("formats", f"lists a format twice: {formats}")
    if aovs is True:
        from .render import AOVS
        aov_list: tuple[str, ...] = tuple(AOVS)
    elif not aovs:
        aov_list = ()
    else:
        aov_list = (aovs,) if isinstance(aovs, str) else tuple(aovs)
    if not formats and not aov_list:
        v.fail("formats", "nothing to write: give at least one format or aovs")
    return _Settings(spp=v.integer(spp, "spp", lo=1, hi=1 << 24), seed=v.integer(seed, "seed", lo=0, hi=(1 << 64) - 1),
                     threads=v.integer(threads, "threads", lo=1, hi=1024),
                     sampler=v.choice(sampler, "sampler", SAMPLERS), formats=formats, aovs=aov_list,
                     tonemap=dict(tonemap) if tonemap is not None else {"exposure": "auto"},
                     same_seed=bool(same_seed), write=v.choice(write, "write", ("worker", "client")))


def _is_cached(e: Optional[dict], task: dict, st: _Settings, out: Path) -> bool:
    """Whether the last manifest entry ``e`` of an item already holds what ``task`` would make."""
    return (e is not None and e.get("status") == "ok" and e.get("scene_hash") == task["hash"]
            and e.get("spp") == st.spp and e.get("seed") == task["seed"] and e.get("sampler") == st.sampler
            and (not st.uses_ldr or e.get("tonemap") == st.tonemap)
            and _outputs_intact(out, e, st.wanted_outputs))


def _plan(norm: list, out: Path, st: _Settings, previous: dict, result: "BatchResult") -> list[tuple[int, dict]]:
    """The tasks still to render; items the manifest already holds go into ``result``."""
    tasks: list[tuple[int, dict]] = []
    for i, (name, scene, explicit) in enumerate(norm):
        s = explicit if explicit is not None else (st.seed if st.same_seed else item_seed(st.seed, name))
        task = {"name": name, "scene": scene, "seed": s, "spp": st.spp, "threads": st.threads,
                "sampler": st.sampler, "aovs": st.aovs, "formats": st.formats, "tonemap": st.tonemap,
                "out_dir": str(out.resolve()), "write": st.write, "hash": scene_hash(scene)}
        if _is_cached(previous.get(name), task, st, out):
            result[i] = {**previous[name], "cached": True}
            result.cached += 1
        else:
            tasks.append((i, task))
    for _, task in tasks:  # temporaries left by a killed run
        for stale in out.glob(f".{_glob.escape(task['name'])}.tmp-*"):
            try:
                stale.unlink()
            except OSError:
                pass
    return tasks


class _Recorder:
    """Writes the manifest entry of each finished item, advances the bar, tells the caller."""

    def __init__(self, out: Path, st: _Settings, result: "BatchResult", progress: Any,
                 on_item: Optional[Callable[[dict], Any]]) -> None:
        from . import __version__
        self.out, self.st, self.result, self.on_item, self.version = out, st, result, on_item, __version__
        self.manifest = _Manifest(out / MANIFEST)
        self.bar = Bar(len(result), unit="scene", initial=result.cached) if progress else None
        self.t0 = time.perf_counter()

    def entry(self, task: dict, res: Optional[dict], exc: Optional[BaseException]) -> dict:
        scene, st = task["scene"], self.st
        entry = {"name": task["name"], "scene": f"{task['name']}.toml", "scene_hash": task["hash"],
                 "seed": task["seed"], "spp": st.spp, "sampler": st.sampler, "threads": st.threads,
                 "width": scene.width, "height": scene.height,
                 "samples": scene.width * scene.height * st.spp, "tonemap": st.tonemap, "lentis": self.version,
                 "finished": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="milliseconds")}
        if exc is not None:
            entry.update(status="error", error=f"{type(exc).__name__}: {exc}")
            return entry
        assert res is not None
        outputs = res.get("outputs")
        if outputs is None:  # write="client": the images came back here
            from .scenefile import save_scene
            save_scene(scene, self.out / f"{task['name']}.toml")
            outputs = _write_outputs(str(self.out), task["name"], res["hdr"], res["aov"], st.formats, st.tonemap)
        entry.update(status="ok", seconds=res["seconds"], wall_seconds=res["wall_seconds"],
                     nonfinite=res["nonfinite"], precision=res["precision"], host=res["host"], pid=res["pid"],
                     outputs=outputs,
                     files=_file_records(self.out, outputs))
        return entry

    def __call__(self, i: int, task: dict, res: Optional[dict], exc: Optional[BaseException]) -> None:
        entry = self.entry(task, res, exc)
        if entry["status"] == "ok":
            self.result.rendered += 1
            self.result.samples += entry["samples"]
        self.manifest.append(entry)
        self.result[i] = entry
        if self.bar is not None:
            dt = time.perf_counter() - self.t0
            self.bar.update(1, f"{self.result.samples / dt / 1e6 if dt > 0 else 0.0:.2f} M samples/s")
        if self.on_item is not None:
            self.on_item(entry)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


Outcome = tuple[int, dict, Optional[dict], Optional[BaseException]]


def _serial(tasks: list) -> Iterator[Outcome]:
    for i, task in tasks:
        try:
            res, exc = _run_task(task), None
        except Exception as e:  # noqa: BLE001 - passed on to the loop, which raises or records it
            res, exc = None, e
        yield i, task, res, exc


def _pooled(pool: cf.Executor, tasks: list, own: bool) -> Iterator[Outcome]:
    """Items as they finish. On an interrupt (raised here while waiting, or
    thrown in by the consumer) the items not started are cancelled, the
    running ones waited for, and every finished one not yet handed over is
    yielded before the interrupt goes on, so no written image is left out of
    the manifest."""
    futures: dict = {}
    handed: set = set()
    try:
        for i, task in tasks:
            futures[pool.submit(_run_task, task)] = (i, task)
        try:
            for fut in cf.as_completed(futures):
                i, task = futures[fut]
                handed.add(fut)
                exc = fut.exception()
                yield i, task, (fut.result() if exc is None else None), exc
        except KeyboardInterrupt:
            yield from _finished_after_interrupt(futures, handed)
            raise
    finally:
        for fut in futures:
            fut.cancel()
        if own:
            pool.shutdown(wait=True, cancel_futures=True)


def _finished_after_interrupt(futures: Mapping[Any, tuple[int, dict]], handed: set) -> Iterator[Outcome]:
    for fut in futures:
        fut.cancel()
    for fut, (i, task) in futures.items():
        if fut in handed or fut.cancelled():
            continue
        try:
            res = fut.result()
        except BaseException:  # noqa: BLE001 - interrupted or failed too: nothing to record
            continue
        yield i, task, res, None


def _dask(client: Any, tasks: list) -> Iterator[Outcome]:
    from distributed import as_completed
    futures = {}
    try:
        for i, task in tasks:
            key = f"lentis-render-{_safe(task['name'])[:60]}-{uuid.uuid4().hex[:8]}"
            futures[client.submit(_run_task, task, key=key, pure=False)] = (i, task)
        for fut in as_completed(list(futures)):
            i, task = futures[fut]
            exc = fut.exception() if fut.status == "error" else None
            yield i, task, (fut.result() if exc is None else None), exc
    finally:
        pending = [f for f in futures if not f.done()]
        if pending:
            client.cancel(pending)


EXECUTORS = ("thread", "process", "serial")


def _outcomes(executor: Any, tasks: list, workers: Optional[int], threads: int) -> Iterator[Outcome]:
    """The finished items, in the order they finish, on the executor asked for."""
    if isinstance(executor, str):
        v.choice(executor, "executor", EXECUTORS)
        if executor == "serial":
            return _serial(tasks)
        n = workers if workers is not None else max(1, available_cores() // threads)
        n = max(1, min(v.integer(n, "workers", lo=1, hi=4096), len(tasks)))
        if executor == "thread":
            return _pooled(cf.ThreadPoolExecutor(max_workers=n), tasks, own=True)
        spawn = multiprocessing.get_context("spawn")
        return _pooled(cf.ProcessPoolExecutor(max_workers=n, mp_context=spawn, initializer=_worker_init,
                                              initargs=(os.getpid(),)), tasks, own=True)
    if _is_dask_client(executor):
        return _dask(executor, tasks)
    if isinstance(executor, cf.Executor):
        return _pooled(executor, tasks, own=False)
    raise TypeError(f"executor must be 'thread', 'process', 'serial', a dask.distributed.Client "
                    f"or a concurrent.futures.Executor, got {executor!r}")


def _consume(outcomes: Iterator[Outcome], recorder: "_Recorder", errors: str) -> None:
    """Record each outcome in the order the executor hands them over."""
    for i, task, res, exc in outcomes:
        if exc is not None and errors == "raise":
            raise exc
        try:
            recorder(i, task, res, exc)
        except KeyboardInterrupt:
            for rest in _handed_over(outcomes):
                recorder(*rest)
            raise


def _handed_over(outcomes: Iterator[Outcome]) -> Iterator[Outcome]:
    """After an interrupt while recording: what else the executor finished
    (thrown into _pooled, which cancels, waits and hands those over)."""
    if not hasattr(outcomes, "throw"):
        return
    try:
        yield outcomes.throw(KeyboardInterrupt)
        yield from outcomes
    except (KeyboardInterrupt, StopIteration):
        return


def render_many(items: Any, out_dir: PathLike, *, spp: int = 64, seed: int = 0,
                executor: Any = "thread", workers: Optional[int] = None, threads: int = 1,
                resume: bool = True, progress: Any = True, aovs: Union[bool, Sequence[str]] = False,
                formats: Sequence[str] = ("exr", "png"), tonemap: Optional[Mapping[str, Any]] = None,
                sampler: str = "sobol", same_seed: bool = False, write: str = "worker",
                errors: str = "raise", on_item: Optional[Callable[[dict], Any]] = None) -> BatchResult:
    """Render many scenes in parallel, writing images and a resumable manifest.

    Parameters
    ----------
    items : Sweep, sequence or mapping
        Scenes (named ``scene0000``, ... by position), ``(name, scene)`` or
        ``(name, scene, seed)`` tuples, a ``{name: scene}`` mapping, or a
        :class:`Sweep`. Names become file names.
    out_dir : path
        Created if needed; see the module docstring for its contents.
    spp : int
        Samples per pixel of every item.
    seed : int
        Base seed; item seeds are :func:`item_seed` ``(seed, name)`` unless
        ``same_seed`` or given per item.
    executor : {"thread", "process", "serial"}, a ``dask.distributed.Client`` or a ``concurrent.futures.Executor``
        "thread" (default): a thread pool in this process; the kernel
        releases the GIL, so it renders on every core, and it needs no
        ``if __name__ == "__main__":`` guard (it works the same from a
        script, a notebook and the REPL). "process": a local
        ``ProcessPoolExecutor`` of spawned processes (a script calling
        this needs that guard, as for any spawned multiprocessing).
        "serial": one item after another here. With a Dask client the
        items run on its cluster (lentis must be importable on the workers;
        with ``write="worker"`` they need ``out_dir`` on a shared file
        system). An executor you pass is not shut down.
    workers : int or None
        Pool size for "thread"/"process" (default: cores // threads).
    threads : int
        Render threads per item (default 1: the parallelism is across items).
    resume : bool
        Skip items already finished with the same scene and settings.
    progress : bool
        A tqdm progress bar (scenes, M samples/s).
    aovs : bool or sequence of str
        Also save :func:`lentis.render_aovs` (all, or these) as ``NAME.aovs.npz``.
    formats : sequence of {"exr", "hdr", "png", "jpg"}
        HDR formats hold the linear image, 8-bit ones the tonemapped one.
    tonemap : dict or None
        Keyword arguments of :func:`lentis.tonemap` for the 8-bit images
        (default ``{"exposure": "auto"}``).
    sampler : {"sobol", "random"}
    same_seed : bool
        Use ``seed`` itself for every item.
    write : {"worker", "client"}
        Who writes the image files: the worker (no image travels back) or
        this process (for a cluster without a shared file system).
    errors : {"raise", "record"}
        On a failed item, stop and raise (after cancelling what has not
        started), or record a ``"status": "error"`` entry and go on.
    on_item : callable or None
        Called with each new manifest entry after it is written; an
        exception it raises stops the batch like a failure (pending items
        are cancelled) and propagates.

    Returns
    -------
    BatchResult
        The manifest entries in item order, with throughput attributes.
    """
    t_start = time.perf_counter()
    st = _settings(spp, seed, threads, sampler, formats, aovs, tonemap, same_seed, write)
    v.choice(errors, "errors", ("raise", "record"))
    norm = _normalise_items(items)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = BatchResult([None] * len(norm))
    result.out_dir, result.manifest = out, out / MANIFEST
    previous = read_manifest(result.manifest) if resume else {}
    tasks = _plan(norm, out, st, previous, result)
    recorder = _Recorder(out, st, result, progress, on_item)
    try:
        if tasks:
            with contextlib.closing(_outcomes(executor, tasks, workers, st.threads)) as outcomes:
                _consume(outcomes, recorder, errors)
    finally:
        recorder.close()
    result.seconds = time.perf_counter() - t_start
    return result
