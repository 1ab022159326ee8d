"""The manifest of a batch (``manifest.jsonl`` in its output folder): one
JSON object per finished item, appended and fsync'ed as each finishes, the
last entry of a name winning; and the records (size, SHA-256) of the files
an entry names, which resume checks before it skips an item. The fields of
an entry are listed in :mod:`lentis.batch`.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Union

__all__ = ["MANIFEST", "read_manifest"]

PathLike = Union[str, "os.PathLike[str]"]

MANIFEST = "manifest.jsonl"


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
