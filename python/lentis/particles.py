"""Particle files as blob sources: ``.npy``, ``.npz``, CSV and PLY point clouds.

A particle set is N positions and, optionally, N strengths (a per-particle
weight: the s_i of the blob field). :func:`load_points` reads them as float64
arrays without per-particle Python objects; :meth:`lentis.Blob.from_points`
and a scene file's ``points = "file"`` (resolved beside the scene file) build a
blob from them.

Layouts
-------
``.npy``
    An (N, 3) array of positions, or (N, 4) with the strengths last.
``.npz``
    Positions under ``centers``, ``points``, ``positions`` or ``x`` (the first
    present; or the only array of the archive), strengths under ``strengths``
    (optional). Loaded without pickles.
``.csv`` / ``.txt``
    Comma-separated numbers, three or four columns, with an optional header
    line naming them (``x,y,z`` and a fourth ``strength`` / ``s`` / ``w``).
``.ply``
    The ``vertex`` element's ``x``, ``y``, ``z`` properties (ASCII or binary,
    read with ``plyfile``), and its ``strength`` (or ``s``, ``weight``) if present.
"""

from __future__ import annotations

from pathlib import Path
from typing import Optional, Union

import numpy as np

__all__ = ["load_points", "save_points", "split_columns", "PARTICLE_SUFFIXES"]

PARTICLE_SUFFIXES = (".npy", ".npz", ".csv", ".txt", ".ply")
_NPZ_CENTERS = ("centers", "points", "positions", "x")
_STRENGTH_NAMES = ("strength", "strengths", "s", "w", "weight")

PathLike = Union[str, Path]


def _fail(where: str, message: str) -> None:
    raise ValueError(f"{where}: {message}")


def split_columns(a: np.ndarray, where: str) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """An (N, 3) array as positions, an (N, 4) one as positions and strengths."""
    if a.ndim != 2 or a.shape[1] not in (3, 4) or a.shape[0] == 0:
        _fail(where, f"particles must be an (N, 3) or (N, 4) array of numbers (N >= 1), got shape {a.shape}")
    if a.dtype.kind not in "iuf":
        _fail(where, f"particles must be numbers, got dtype {a.dtype}")
    if a.shape[1] == 4:
        return a[:, :3], a[:, 3]
    return a, None


def load_points(path: PathLike) -> tuple[np.ndarray, Optional[np.ndarray]]:
    """Positions (N, 3) and strengths (N,) or None from a particle file.

    Raises FileNotFoundError for a missing file and ValueError naming the
    file for one that is not a particle set. The values are checked when the
    blob is built (finite, in range), which names the bad particle's index.
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such particle file")
    suffix = p.suffix.lower()
    where = str(p)
    try:
        if suffix == ".npy":
            return split_columns(np.load(p, allow_pickle=False), where)
        if suffix == ".npz":
            return _load_npz(p, where)
        if suffix in (".csv", ".txt"):
            return _load_csv(p, where)
        if suffix == ".ply":
            return _load_ply(p, where)
    except (OSError, EOFError) as e:  # a damaged file: say which
        if isinstance(e, FileNotFoundError):
            raise
        _fail(where, f"cannot read the particles: {e}")
    _fail(where, f"unknown particle file type {suffix!r} (one of {', '.join(PARTICLE_SUFFIXES)})")
    raise AssertionError  # unreachable


def _load_npz(p: Path, where: str) -> tuple[np.ndarray, Optional[np.ndarray]]:
    with np.load(p, allow_pickle=False) as z:
        names = list(z.files)
        key = next((k for k in _NPZ_CENTERS if k in names), names[0] if len(names) == 1 else None)
        if key is None:
            _fail(where, f"no positions: expected an array named one of {', '.join(_NPZ_CENTERS)}, "
                         f"found {', '.join(names) or 'none'}")
        centers, strengths = split_columns(z[key], f"{where}[{key}]")
        skey = next((k for k in _STRENGTH_NAMES if k in names and k != key), None)
        if skey is not None:
            strengths = z[skey]
            if strengths.shape != (len(centers),):
                _fail(f"{where}[{skey}]", f"must have shape ({len(centers)},), got {strengths.shape}")
    return centers, strengths


def _load_csv(p: Path, where: str) -> tuple[np.ndarray, Optional[np.ndarray]]:
    with open(p, encoding="utf-8") as f:
        first = f.readline()
    head = [h.strip().lower() for h in first.split(",")]
    try:
        [float(h) for h in head]
        skip = 0
    except ValueError:  # a header line
        skip = 1
        if len(head) not in (3, 4) or head[:3] != ["x", "y", "z"] or (len(head) == 4 and head[3] not in _STRENGTH_NAMES):
            _fail(f"{where}:1", f"header must be x,y,z or x,y,z,strength, got {first.strip()!r}")
    try:
        a = np.loadtxt(p, delimiter=",", skiprows=skip, ndmin=2, dtype=np.float64, encoding="utf-8")
    except ValueError as e:
        _fail(where, f"not comma-separated numbers in 3 or 4 columns: {e}")
    return split_columns(a, where)


def _load_ply(p: Path, where: str) -> tuple[np.ndarray, Optional[np.ndarray]]:
    from plyfile import PlyData, PlyParseError

    try:
        ply = PlyData.read(str(p))
    except (PlyParseError, ValueError, TypeError) as e:
        _fail(where, f"not a PLY file: {e}")
    if "vertex" not in [el.name for el in ply.elements]:
        _fail(where, "a PLY point cloud needs a 'vertex' element")
    vert = ply["vertex"].data
    names = vert.dtype.names or ()
    missing = [k for k in "xyz" if k not in names]
    if missing:
        _fail(where, f"the vertex element has no {', '.join(missing)} (properties: {', '.join(names)})")
    if len(vert) == 0:
        _fail(where, "the vertex element is empty")
    centers = np.empty((len(vert), 3))
    for i, k in enumerate("xyz"):
        centers[:, i] = vert[k]
    skey = next((k for k in _STRENGTH_NAMES if k in names), None)
    strengths = np.asarray(vert[skey], dtype=np.float64) if skey else None
    return centers, strengths


def save_points(path: PathLike, centers: np.ndarray, strengths: Optional[np.ndarray] = None) -> Path:
    """Write a particle set in the format its suffix names (the layouts of
    :func:`load_points`), e.g. a generator's output for a scene file."""
    p = Path(path)
    c = np.ascontiguousarray(centers, dtype=np.float64)
    s = None if strengths is None else np.ascontiguousarray(strengths, dtype=np.float64)
    suffix = p.suffix.lower()
    if suffix == ".npy":
        np.save(p, c if s is None else np.column_stack([c, s]))
    elif suffix == ".npz":
        np.savez_compressed(p, centers=c, **({} if s is None else {"strengths": s}))
    elif suffix in (".csv", ".txt"):
        cols = c if s is None else np.column_stack([c, s])
        np.savetxt(p, cols, delimiter=",", header="x,y,z" + ("" if s is None else ",strength"), comments="",
                   fmt="%.17g")
    elif suffix == ".ply":
        from plyfile import PlyData, PlyElement
        fields = [("x", "f8"), ("y", "f8"), ("z", "f8")] + ([] if s is None else [("strength", "f8")])
        v = np.empty(len(c), dtype=fields)
        v["x"], v["y"], v["z"] = c[:, 0], c[:, 1], c[:, 2]
        if s is not None:
            v["strength"] = s
        PlyData([PlyElement.describe(v, "vertex")]).write(str(p))
    else:
        _fail(str(p), f"unknown particle file type {suffix!r} (one of {', '.join(PARTICLE_SUFFIXES)})")
    return p
