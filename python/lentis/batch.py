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
interrupt propagates. Worker processes end with their parent
(:mod:`lentis.executors`). The parts: :mod:`lentis.sweeps` (paths and
sweeps), :mod:`lentis.manifest` (the manifest and its file records),
:mod:`lentis.executors` (where items run), and this module (what an item
renders and writes, and :func:`render_many`).

Seeds: an item's seed is :func:`item_seed` ``(seed, name)``, a 63-bit hash of
the base seed and the item's name, so it does not depend on the item's
position, the executor or the number of workers; ``same_seed=True`` uses
``seed`` itself for every item (correlated noise across a sweep), and an item
given as ``(name, scene, seed)`` has its own. Since a render depends only on
the scene, spp, seed and sampler, a batch gives the images of serial
:func:`lentis.render` calls bit for bit.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as _dt
import glob as _glob
import hashlib
import os
import socket
import time
import uuid
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Callable, Optional, Union

import numpy as np

from . import _validate as v
from ._progress import Bar
from .executors import consume, outcomes
from .manifest import MANIFEST, _file_records, _Manifest, _outputs_intact, read_manifest
from .scene import Scene, SAMPLERS
from .scenefile import scene_hash
from .sweeps import Sweep, set_path, sweep

__all__ = ["render_many", "sweep", "Sweep", "BatchResult", "item_seed", "scene_hash", "set_path",
           "read_manifest"]

PathLike = Union[str, "os.PathLike[str]"]

_HDR_FORMATS = ("exr", "hdr")
_LDR_FORMATS = ("png", "jpg")
FORMATS = _HDR_FORMATS + _LDR_FORMATS


# --------------------------------------------------------------------------
# seeds and hashes
# --------------------------------------------------------------------------

def item_seed(seed: int, name: str) -> int:
    """The seed of item ``name`` in a batch with base seed ``seed`` (63 bits, deterministic)."""
    seed = v.integer(seed, "seed", lo=0, hi=(1 << 64) - 1)
    h = hashlib.blake2b(f"{seed}\0{name}".encode("utf-8"), digest_size=8).digest()
    return int.from_bytes(h, "little") >> 1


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
        from ._version import __version__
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
            with contextlib.closing(outcomes(executor, _run_task, tasks, workers, st.threads)) as done:
                consume(done, recorder, errors)
    finally:
        recorder.close()
    result.seconds = time.perf_counter() - t_start
    return result
