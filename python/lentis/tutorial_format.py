"""Import of the Codermind tutorial's own scene text format (version 1.3).

The tutorial's renderer reads a plain-text scene file made of named sections
holding ``key = value;`` statements, with ``//`` comments::

    Scene
    {
      Version.Major = 1;
      Version.Minor = 3;
      Image.Width = 640;
      Image.Height = 480;
      Perspective.Type = conic;      // conic | orthogonal
      Perspective.FOV = 90.0f;       // horizontal, degrees
      Perspective.ClearPoint = 450.0f;
      Perspective.Dispersion = 10.0f;
      NumberOfMaterials = 1;
      NumberOfSpheres = 1;
      NumberOfLights = 1;
    }
    Material0 { Type = gouraud; Diffuse = 0.8, 0.2, 0.1; Specular = 1.0; Power = 60; }
    Sphere0   { Center = 320.0, 240.0, 400.0; Size = 50.0; Material.Id = 0; }
    Light0    { Position = 0.0, 240.0, 300.0; Intensity = 1.0, 1.0, 1.0; }

That brace form is what the tutorial's files use; an INI-like form with
``[Scene]``, ``[Material0]`` ... headers and the same statements (the
trailing ``;`` optional) is read too. One file uses one form.

Keys (names, defaults and checks are the tutorial's loader's):

``Scene``
    ``Version.Major``/``Version.Minor`` (1.3; a file without them is read as
    1.3, the earlier pages' files use a subset of its keys), ``Image.Width``
    (640), ``Image.Height`` (480), ``Perspective.Type`` (``conic``, else
    orthogonal as in the tutorial, where a missing type means orthogonal),
    ``Perspective.FOV`` (45), ``Perspective.ClearPoint`` (1),
    ``Perspective.Dispersion`` (0), ``Tonemap.Midpoint`` (0.6),
    ``Tonemap.Power`` (3), ``Tonemap.Black`` (0.1), ``Complexity`` (1),
    ``NumberOfMaterials``/``Spheres``/``Blobs``/``Lights`` (0),
    ``Cubemap.Up``/``Down``/``Right``/``Left``/``Forward``/``Backward`` (file
    names), ``Cubemap.Exposed`` (false), ``Cubemap.sRGB`` (false),
    ``Cubemap.Exposure`` (1).
``MaterialN``
    ``Type`` (``gouraud`` | ``turbulence`` | ``marble`` | ``noise``),
    ``Diffuse``, ``Diffuse2``, ``Specular`` (RGB or one grey number, 0),
    ``Power`` (0), ``Reflection`` (0), ``Refraction`` (0), ``Density`` (0),
    ``Bumplevel`` (0; ``Bump`` is accepted as an alias).
``SphereN``
    ``Center``, ``Size`` (the radius), ``Material.Id``.
``BlobN``
    ``Center0``, ``Center1``, ... (the tutorial reads exactly three; here
    every consecutive ``CenterK`` from 0 is a source), ``Size``, ``Material.Id``.
``LightN``
    ``Position``, ``Intensity`` (RGB or grey).

Numbers may carry C's ``f`` suffix (``90.0f``); vectors are ``x, y, z``.
Unknown keys, malformed statements, out-of-range values and missing
sections raise :class:`ValueError` (a :class:`lentis.scenefile.SceneFileError`)
whose message starts with ``file:line``.

Conversion to lentis (the choices of ``scenes/codermind4.toml``)
----------------------------------------------------------------
- Frame: the tutorial's camera sits at (W/2, H/2, 0) looking along +z with y
  up and x to the right, which is left-handed. Every point (x, y, z) becomes
  (x, y, -z) in lentis's right-handed world, so the picture is the
  tutorial's and not its mirror image. Units stay the tutorial's (pixels at
  the focus plane).
- Camera (conic): position (W/2, H/2, 0), ``look_at`` (W/2, H/2, -ClearPoint),
  horizontal ``fov`` = Perspective.FOV. The tutorial offsets the eye by a
  random point of the square [0, D]^2 (D = Dispersion) and aims at the
  point at distance ClearPoint along the pixel's ray; lentis uses a round
  thin lens of the same area, radius D / sqrt(pi), centred on the eye, and
  the same focus sphere (``focus_surface="sphere"``, ``focus_distance`` =
  ClearPoint).
- Camera (orthogonal): an orthographic camera with a film W units wide at
  z = +10000 looking along -z (the tutorial's rays start at z = -10000).
- Materials: Diffuse -> ``diffuse``, Diffuse2 -> ``diffuse2``, Specular ->
  ``specular``, Power -> ``shininess``, Reflection -> ``reflection``,
  Refraction -> ``transmission``; turbulence / marble -> ``texture`` with
  ``texture_scale`` 0.05 (the tutorial's noise frequency); ``noise`` is
  drawn as plain diffuse, as the tutorial's renderer does; Bumplevel ->
  ``bump`` with ``bump_scale`` 0.1. Textured and bumped materials get the
  ``texture_frame`` that flips z back, so the noise is evaluated at the
  tutorial's own coordinates and the patterns land where it draws them.
  Density -> ``ior`` only for a transparent material (Refraction > 0 and
  Density > 0; ``ior_rule="refraction"``, the default). The tutorial also
  applies Fresnel to reflective, non-refracting materials with Density != 0
  (a Density of 1 then cancels their reflection entirely);
  ``ior_rule="tutorial"`` reproduces that (ior = Density whenever Density > 0
  and Reflection or Refraction is non-zero). A Refraction > 0 with Density 0
  transmits nothing in the tutorial and is dropped (a note says so).
- Spheres: Center -> ``center``, Size -> ``radius``. Blobs: the centres,
  Size -> ``radius``, threshold 1 and the tutorial's 10 zones. Object order:
  the spheres, then the blobs; objects are named after their sections
  ("Sphere0", "Blob0"), materials are keyed by theirs ("Material0").
- Lights: Intensity (r, g, b) -> a point light with ``falloff="none"``; a
  grey intensity (k, k, k) becomes ``color`` white with ``intensity`` k, any
  other becomes ``color`` (r, g, b) with ``intensity`` 1.
- Environment: the six cube faces, read relative to the scene file, become
  :meth:`lentis.Environment.cubemap` in OpenGL order (+x, -x, +y, -y, +z, -z)
  = (Right, Left, Up, Down, Backward, Forward) after the z flip, each face
  flipped so that every direction sees the texel the tutorial's look-up
  sees (TGA files stored top-down are detected from their header, as the
  tutorial reads rows in file order). ``Cubemap.sRGB`` decodes texels with
  the tutorial's power 2.2, ``Cubemap.Exposed`` undoes the exposure with its
  ``-ln(1.001 - c)``, and ``Cubemap.Exposure`` E becomes ``scale = 1/E``
  (the tutorial applies these after filtering, lentis per texel). Without
  Cubemap keys, or when a face file is missing (``missing_cubemap="sky"``,
  with a warning), a procedural sky stands in, as in codermind4.toml.

What the Scene cannot hold comes back as :class:`TutorialInfo` from
``load_tutorial_scene(path, with_info=True)``: ``complexity`` (rays per
sub-pixel fragment), ``spp`` = 4 x Complexity (the tutorial traces 2 x 2
fragments per pixel, each with Complexity rays), and ``tonemap``, keyword
arguments for :func:`lentis.tonemap` (exposure "auto", the exponential
curve, Midpoint, Power, Black)::

    scene, info = load_tutorial_scene("scene.txt", with_info=True)
    hdr = lentis.render(scene, spp=info.spp)
    png = lentis.tonemap(hdr, **info.tonemap)

Not reproduced: the tutorial's 2000-unit ray length (its orthogonal mode
sees nothing because of it), its 10-bounce cap without roulette, and its
tonemapping of each fragment before averaging.
"""

from __future__ import annotations

import difflib
import math
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import numpy as np

from ._validate import MAX_RADIANCE, SceneFileError, read_scene_bytes
from .scene import Blob, Camera, Environment, Material, PointLight, Scene, Sphere

__all__ = ["load_tutorial_scene", "tutorial_scene_from_text", "parse_tutorial_text", "TutorialInfo",
           "TutorialSection", "tutorial_to_lentis", "CUBEMAP_FACES"]

PathLike = Union[str, Path]

VERSION = (1, 3)
TEXTURE_SCALE = 0.05   # the tutorial's turbulence/marble noise frequency, level * 0.05 * p
BUMP_SCALE = 0.1       # the tutorial's bump noise frequency, 0.1 * p
ORTHO_DISTANCE = 10000.0
#: the texture frame of imported materials: lentis (x, y, z) is the tutorial's (x, y, -z)
TUTORIAL_TEXTURE_FRAME = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0))

#: tutorial face key -> (lentis OpenGL face index, image flip) after the z flip
CUBEMAP_FACES = {
    "Right": (0, "lr"),     # +x
    "Left": (1, "lr"),      # -x
    "Up": (2, "ud"),        # +y
    "Down": (3, None),      # -y
    "Backward": (4, "lr"),  # tutorial -z = lentis +z
    "Forward": (5, "lr"),   # tutorial +z = lentis -z
}

_INT, _FLOAT, _STR, _BOOL, _VEC, _COLOR = "int", "float", "str", "bool", "vec", "color"

_SCENE_KEYS = {
    "Version.Major": _INT, "Version.Minor": _INT,
    "Image.Width": _INT, "Image.Height": _INT,
    "Perspective.Type": _STR, "Perspective.FOV": _FLOAT,
    "Perspective.ClearPoint": _FLOAT, "Perspective.Dispersion": _FLOAT,
    "Tonemap.Midpoint": _FLOAT, "Tonemap.Power": _FLOAT, "Tonemap.Black": _FLOAT,
    "NumberOfMaterials": _INT, "NumberOfSpheres": _INT, "NumberOfBlobs": _INT, "NumberOfLights": _INT,
    "Complexity": _INT,
    **{f"Cubemap.{f}": _STR for f in CUBEMAP_FACES},
    "Cubemap.Exposed": _BOOL, "Cubemap.sRGB": _BOOL, "Cubemap.Exposure": _FLOAT,
}
_MATERIAL_KEYS = {
    "Type": _STR, "Diffuse": _COLOR, "Diffuse2": _COLOR, "Specular": _COLOR, "Power": _FLOAT,
    "Reflection": _FLOAT, "Refraction": _FLOAT, "Density": _FLOAT, "Bumplevel": _FLOAT, "Bump": _FLOAT,
}
_SPHERE_KEYS = {"Center": _VEC, "Size": _FLOAT, "Material.Id": _INT}
_BLOB_KEYS = {"Size": _FLOAT, "Material.Id": _INT}  # plus Center0, Center1, ...
_LIGHT_KEYS = {"Position": _VEC, "Intensity": _COLOR}
_MATERIAL_TYPES = ("gouraud", "turbulence", "marble", "noise")

_KEY_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_.]*\Z")
_SECTION_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_.]*\Z")
# (\d+(?:\.\d*)? rather than \d+\.?\d*, whose two digit runs backtrack quadratically)
_NUM_RE = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?[fF]?\Z")


# --------------------------------------------------------------------------
# parsing
# --------------------------------------------------------------------------

@dataclass
class TutorialSection:
    """One named section: its statements as text with their line numbers."""

    name: str
    line: int
    entries: dict[str, tuple[str, int]] = field(default_factory=dict)
    source: str = "<string>"

    def error(self, msg: str, key: Optional[str] = None) -> SceneFileError:
        line = self.entries[key][1] if key is not None and key in self.entries else self.line
        where = f"{self.name}.{_clip(key)}" if key is not None else self.name
        return SceneFileError(f"{self.source}:{line}: {where}: {msg}")

    def has(self, key: str) -> bool:
        return key in self.entries

    def line_of(self, key: str) -> int:
        return self.entries[key][1] if key in self.entries else self.line

    def get(self, key: str, kind: str, default: Any = None) -> Any:
        if key not in self.entries:
            return default
        text, _ = self.entries[key]
        try:
            return _convert(text, kind)
        except ValueError as e:
            raise self.error(str(e), key) from None


def _number(text: str) -> float:
    t = text.strip()
    if not _NUM_RE.match(t):
        raise ValueError(f"expected a number, got {_clip(t)!r}")
    x = float(t.rstrip("fF"))
    if not math.isfinite(x):
        raise ValueError(f"must be a finite number, got {_clip(t)!r} (= {x})")
    return x


def _convert(text: str, kind: str) -> Any:
    t = text.strip()
    if kind == _STR:
        return t
    if kind == _BOOL:
        if t.lower() in ("true", "false"):
            return t.lower() == "true"
        raise ValueError(f"expected true or false, got {_clip(t)!r}")
    if kind == _INT:
        v = _number(t)
        if not v.is_integer():
            raise ValueError(f"expected an integer, got {_clip(t)!r}")
        return int(v)
    if kind == _FLOAT:
        return _number(t)
    parts = t.split(",")
    if kind == _COLOR and len(parts) == 1:
        g = _number(parts[0])
        return (g, g, g)
    if len(parts) != 3:
        what = "three numbers r, g, b (or one grey number)" if kind == _COLOR else "three numbers x, y, z"
        raise ValueError(f"expected {what}, got {_clip(t)!r}")
    return tuple(_number(p) for p in parts)


class _Reader:
    """The sections read so far and the statement being read, for both forms.

    Input goes through in one pass of regular-expression tokens (``{``, ``}``,
    ``;`` and the runs of text between them), each piece appended to a list,
    so a file of n characters costs O(n) however long its statements or runs
    of blanks are.
    """

    def __init__(self, source: str) -> None:
        self.source = source
        self.sections: dict[str, TutorialSection] = {}
        self.cur: Optional[TutorialSection] = None
        self.pending: Optional[tuple[str, int]] = None   # a section name awaiting its '{'
        self.parts: list[str] = []                        # the statement's text
        self.line = 0                                     # where its first character is

    def err(self, line: int, msg: str) -> SceneFileError:
        return SceneFileError(f"{self.source}:{line}: {msg}")

    def open_section(self, name: str, line: int) -> TutorialSection:
        if not _SECTION_RE.match(name):
            raise self.err(line, f"malformed section name {_clip(name)!r}")
        if name in self.sections:
            raise self.err(line, f"duplicate section {name!r} (first at line {self.sections[name].line})")
        self.cur = self.sections[name] = TutorialSection(name, line, source=self.source)
        return self.cur

    def statement(self, stmt: str, line: int) -> None:
        s = stmt.strip()
        if not s:
            return
        sec = self.cur
        if sec is None:
            raise self.err(line, f"statement outside a section: {_clip(s)!r}")
        key, eq, value = s.partition("=")
        key, value = key.strip(), value.strip()
        if not eq:
            raise self.err(line, f"malformed line, expected 'key = value;', got {_clip(s)!r}")
        if not _KEY_RE.match(key):
            raise self.err(line, f"malformed key {_clip(key)!r}")
        if not value:
            raise self.err(line, f"{sec.name}.{key}: missing value")
        if "=" in value:
            raise self.err(line, f"malformed line, two '=' in one statement (missing ';'?): {_clip(s)!r}")
        if key in sec.entries:
            raise self.err(line, f"{sec.name}.{key}: duplicate key (first at line {sec.entries[key][1]})")
        sec.entries[key] = (value, line)

    # -- the brace form ----------------------------------------------------
    def text(self, piece: str, n: int) -> None:
        if not self.parts:
            if piece.isspace():
                return
            self.line = n
        self.parts.append(piece)

    def take(self) -> str:
        s = "".join(self.parts).strip()
        self.parts = []
        return s

    def open_brace(self, n: int) -> None:
        if self.cur is not None:
            raise self.err(n, f"nested '{{' inside section {self.cur.name!r} (missing '}}'?)")
        line, name = self.line, self.take()
        if name and self.pending is not None:
            raise self.err(line, f"expected '{{' after section name {self.pending[0]!r} (line {self.pending[1]}), "
                                 f"got {_clip(name)!r}")
        if not name:
            if self.pending is None:
                raise self.err(n, "'{' without a section name")
            name, line = self.pending
        self.pending = None
        self.open_section(name, line)

    def close_brace(self, n: int) -> None:
        if self.cur is None:
            raise self.err(n, "unmatched '}'")
        if self.parts:
            raise self.err(self.line, f"missing ';' after {_clip(self.take())!r}")
        self.cur = None

    def semicolon(self, n: int) -> None:
        line = self.line or n
        stmt = self.take()
        if self.cur is None:
            raise self.err(line, f"statement outside a section: {_clip(stmt)!r}")
        self.statement(stmt, line)

    def end_of_line(self) -> None:
        if not self.parts:
            return
        if self.cur is not None:
            self.parts.append(" ")  # a statement continues on the next line
            return
        line, name = self.line, self.take()
        if self.pending is not None:
            raise self.err(line, f"expected '{{' after section name {self.pending[0]!r} (line {self.pending[1]}), "
                                 f"got {_clip(name)!r}")
        if "=" in name:
            raise self.err(line, f"statement outside a section: {_clip(name)!r}")
        self.pending = (name, line)

    def finish(self) -> None:
        if self.cur is not None:
            if self.parts:
                raise self.err(self.line, f"missing ';' after {_clip(self.take())!r}")
            raise self.err(self.cur.line, f"section {self.cur.name!r} is not closed (missing '}}')")
        if self.pending is not None:
            raise self.err(self.pending[1], f"expected '{{' after section name {self.pending[0]!r}")


_TOKEN_RE = re.compile(r"[{};]|[^{};]+")


def _clip(text: str, n: int = 60) -> str:
    """Text quoted in an error, cut to n characters."""
    return text if len(text) <= n else text[:n] + f"... ({len(text)} characters)"


def _parse_braces(reader: _Reader, lines: list[str]) -> None:
    actions = {"{": reader.open_brace, "}": reader.close_brace, ";": reader.semicolon}
    for n, s in enumerate(lines, 1):
        if not s or s.isspace():
            continue
        if s.lstrip().startswith("["):
            raise reader.err(n, "a [Section] header in a file of Name { ... } blocks (use one form per file)")
        for m in _TOKEN_RE.finditer(s):
            tok = m.group()
            act = actions.get(tok)
            if act is not None:
                act(n)
            else:
                reader.text(tok, n)
        reader.end_of_line()
    reader.finish()


def _parse_brackets(reader: _Reader, lines: list[str]) -> None:
    for n, raw in enumerate(lines, 1):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("["):
            inner = s[1:-1] if s.endswith("]") else None
            if inner is None or "[" in inner or "]" in inner:
                raise reader.err(n, f"malformed section header {_clip(s)!r}")
            reader.open_section(inner.strip(), n)
            continue
        if "{" in s or "}" in s:
            raise reader.err(n, "braces in a file of [Section] headers (use one form per file)")
        for stmt in s.split(";"):
            reader.statement(stmt, n)


def parse_tutorial_text(text: str, source: str = "<string>") -> dict[str, TutorialSection]:
    """Split a tutorial scene text into its sections (no interpretation of keys).

    Accepts the tutorial's ``Name { key = value; ... }`` blocks or
    ``[Name]`` headers followed by ``key = value;`` lines; ``//`` starts a
    comment. Raises :class:`ValueError` with ``source:line`` on malformed
    input. Linear in the length of the text.
    """
    if text.startswith("\ufeff"):
        text = text[1:]
    lines = [raw.split("//", 1)[0] for raw in text.splitlines()]
    first = next((s.strip() for s in lines if s.strip()), None)
    reader = _Reader(source)
    if first is not None:
        (_parse_brackets if first.startswith("[") else _parse_braces)(reader, lines)
    return reader.sections


# --------------------------------------------------------------------------
# conversion
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class TutorialInfo:
    """What a tutorial scene file says that a :class:`lentis.Scene` cannot hold.

    Attributes
    ----------
    complexity : int
        The tutorial's rays per sub-pixel fragment (``Complexity``).
    spp : int
        The tutorial's rays per pixel, 4 x complexity (2 x 2 fragments).
    tonemap : dict
        Keyword arguments for :func:`lentis.tonemap`: ``exposure="auto"``,
        ``curve="exponential"``, ``midpoint``, ``power``, ``black``, ``gamma="srgb"``.
    version : (int, int) or None
        The file's version, None when it states none.
    cubemap : dict or None
        The face files (resolved paths), ``exposed``, ``srgb``, ``exposure``,
        and ``loaded`` (False when a procedural sky stands in).
    notes : tuple of str
        Approximations made in the conversion.
    source : str
    """

    complexity: int = 1
    spp: int = 4
    tonemap: dict = field(default_factory=dict)
    version: Optional[tuple[int, int]] = None
    cubemap: Optional[dict] = None
    notes: tuple[str, ...] = ()
    source: str = "<string>"

    def as_dict(self) -> dict[str, Any]:
        return {"complexity": self.complexity, "spp": self.spp, "tonemap": dict(self.tonemap),
                "version": list(self.version) if self.version else None,
                "cubemap": dict(self.cubemap) if self.cubemap else None,
                "notes": list(self.notes), "source": self.source}


def _to_lentis(p: tuple[float, float, float]) -> tuple[float, float, float]:
    """Tutorial (left-handed, +z forward) point to lentis (right-handed, -z forward)."""
    return (p[0], p[1], -p[2])


def _check_keys(sec: TutorialSection, allowed: dict[str, str], extra: Optional[re.Pattern] = None) -> None:
    for key in sec.entries:
        if key in allowed or (extra is not None and extra.fullmatch(key)):
            continue
        close = difflib.get_close_matches(key, list(allowed), n=1) if len(key) < 100 else []
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise sec.error(f"unknown key (known: {', '.join(allowed)}){hint}", key)


def _tga_top_down(path: Path) -> bool:
    """True when a TGA file stores its rows top first (image descriptor bit 5)."""
    try:
        with open(path, "rb") as f:
            head = f.read(18)
    except OSError:
        return False
    return len(head) == 18 and bool(head[17] & 0x20)


def _cube_face(path: Path) -> np.ndarray:
    """A face as the tutorial addresses it: row 0 of the array is the row the
    tutorial reads last (the top of a bottom-up TGA as displayed)."""
    from .io import read_image
    img = read_image(path)
    if img.shape[2] == 1:
        img = np.repeat(img, 3, axis=2)
    img = img[..., :3]
    if path.suffix.lower() == ".tga" and _tga_top_down(path):
        img = img[::-1]
    return img


def _load_cubemap(scene_sec: TutorialSection, base: Path, notes: list[str],
                  missing_cubemap: str) -> tuple[Optional[Environment], Optional[dict]]:
    keys = [f"Cubemap.{f}" for f in CUBEMAP_FACES]
    given = [k for k in keys if scene_sec.has(k)]
    exposed = scene_sec.get("Cubemap.Exposed", _BOOL, False)
    srgb = scene_sec.get("Cubemap.sRGB", _BOOL, False)
    exposure = scene_sec.get("Cubemap.Exposure", _FLOAT, 1.0)
    if not (exposure > 0 and 1 / exposure <= MAX_RADIANCE):
        raise scene_sec.error(f"must be > 0 and at least {1 / MAX_RADIANCE:g} (the scale 1 / Exposure is at most "
                              f"{MAX_RADIANCE:g}), got {exposure:g}", "Cubemap.Exposure")
    if not given:
        notes.append("no cube map in the file: a procedural sky stands in")
        return Environment.sky(), None
    missing = [k for k in keys if k not in given]
    if missing:
        raise scene_sec.error(f"a cube map needs all six faces, missing {', '.join(missing)}", given[0])
    files = {f: base / scene_sec.get(f"Cubemap.{f}", _STR) for f in CUBEMAP_FACES}
    info = {"faces": {f: str(p) for f, p in files.items()}, "exposed": exposed, "srgb": srgb,
            "exposure": exposure, "loaded": False}
    absent = [f"{f} ({p})" for f, p in files.items() if not p.is_file()]
    if absent:
        msg = f"cube map face files not found: {', '.join(absent)}"
        if missing_cubemap == "error":
            raise scene_sec.error(msg, f"Cubemap.{absent[0].split(' ')[0]}")
        notes.append(msg + ("; a procedural sky stands in" if missing_cubemap == "sky" else "; black background"))
        warnings.warn(f"{scene_sec.source}: {notes[-1]}", stacklevel=3)
        return (Environment.sky() if missing_cubemap == "sky" else None), info
    faces: list[Optional[np.ndarray]] = [None] * 6
    for f, (index, flip) in CUBEMAP_FACES.items():
        try:
            img = _cube_face(files[f]).astype(np.float64)
        except OSError as e:
            raise scene_sec.error(f"cannot read {files[f]}: {e}", f"Cubemap.{f}") from None
        if flip == "lr":
            img = img[:, ::-1]
        elif flip == "ud":
            img = img[::-1]
        faces[index] = img
    shapes = {f.shape for f in faces if f is not None}
    if len(shapes) != 1:
        raise scene_sec.error(f"the six faces must have the same size, got {sorted(shapes)}", "Cubemap.Up")
    cube = np.stack(faces)  # type: ignore[arg-type]
    cube = np.clip(cube, 0.0, None)
    if srgb:
        cube = np.power(cube, 2.2)
    if exposed:
        cube = -np.log(1.001 - np.minimum(cube, 1.0))
    try:
        env = Environment.cubemap(cube.astype(np.float32), scale=1.0 / exposure)
    except ValueError as e:
        raise scene_sec.error(str(e), "Cubemap.Exposure" if "scale" in str(e) else "Cubemap.Up") from None
    info["loaded"] = True
    return env, info


def _material(sec: TutorialSection, notes: list[str], ior_rule: str) -> Material:
    _check_keys(sec, _MATERIAL_KEYS)
    kind = sec.get("Type", _STR, "gouraud")
    if kind not in _MATERIAL_TYPES:
        raise sec.error(f"must be one of {', '.join(_MATERIAL_TYPES)}, got {kind!r}", "Type")
    if sec.has("Bump") and sec.has("Bumplevel"):
        raise sec.error("give Bumplevel or its alias Bump, not both", "Bump")
    bump_key = "Bump" if sec.has("Bump") else "Bumplevel"
    bump = sec.get(bump_key, _FLOAT, 0.0)
    reflection = sec.get("Reflection", _FLOAT, 0.0)
    refraction = sec.get("Refraction", _FLOAT, 0.0)
    density = sec.get("Density", _FLOAT, 0.0)
    kw: dict[str, Any] = {
        "diffuse": sec.get("Diffuse", _COLOR, (0.0, 0.0, 0.0)),
        "diffuse2": sec.get("Diffuse2", _COLOR, (0.0, 0.0, 0.0)),
        "specular": sec.get("Specular", _COLOR, (0.0, 0.0, 0.0)),
        "shininess": sec.get("Power", _FLOAT, 0.0),
        "reflection": reflection,
    }
    if ior_rule == "tutorial":
        dielectric = density > 0 and (reflection != 0 or refraction != 0)
    else:
        dielectric = density > 0 and refraction > 0
    if dielectric:
        kw["ior"] = density
        kw["transmission"] = refraction
    elif refraction > 0:
        notes.append(f"{sec.name}: Refraction {refraction:g} with Density {density:g} transmits nothing "
                     "in the tutorial; dropped")
    if density < 0:
        raise sec.error(f"must be >= 0, got {density:g}", "Density")
    if kind in ("turbulence", "marble"):
        kw["texture"] = kind
        kw["texture_scale"] = TEXTURE_SCALE
    elif kind == "noise":
        notes.append(f"{sec.name}: Type noise is drawn as plain diffuse, as the tutorial's renderer does")
    if bump != 0:
        kw["bump"] = bump
        kw["bump_scale"] = BUMP_SCALE
    if "texture" in kw or "bump" in kw:
        kw["texture_frame"] = TUTORIAL_TEXTURE_FRAME  # noise at the tutorial's own (x, y, z)
    try:
        return Material(**kw)
    except ValueError as e:
        field_to_key = {"diffuse": "Diffuse", "diffuse2": "Diffuse2", "specular": "Specular",
                        "shininess": "Power", "reflection": "Reflection", "transmission": "Refraction",
                        "ior": "Density", "bump": bump_key}
        m = re.match(r"material\.(\w+)", str(e))
        key = field_to_key.get(m.group(1)) if m else None
        raise sec.error(str(e).split(": ", 1)[-1], key) from None


def _material_id(sec: TutorialSection, n_materials: int) -> str:
    mid = sec.get("Material.Id", _INT, 0)
    if not 0 <= mid < n_materials:
        raise sec.error(f"material {mid} does not exist (NumberOfMaterials = {n_materials})", "Material.Id")
    return f"Material{mid}"


def _size(sec: TutorialSection) -> float:
    size = sec.get("Size", _FLOAT, 0.0)
    if not size > 0:
        raise sec.error(f"must be > 0, got {size:g}", "Size")
    return size


def _build(sec: TutorialSection, cls: type, keys: dict[str, str], **kw: Any) -> Any:
    """cls(**kw), its ValueError re-raised at the line of the tutorial key that
    ``keys`` maps the failing lentis field to (``"radius": "Size"``)."""
    try:
        return cls(**kw)
    except ValueError as e:
        msg = str(e)
        m = re.match(r"\w+\.(\w+)", msg)
        key = keys.get(m.group(1)) if m else None
        raise sec.error(msg.split(": ", 1)[-1] if key else msg, key) from None


def _scene_settings(sc: TutorialSection) -> dict[str, Any]:
    """Image size, tonemap, complexity and version of the Scene section, checked as the tutorial does."""
    version = None
    if sc.has("Version.Major") or sc.has("Version.Minor"):
        version = (sc.get("Version.Major", _INT, 0), sc.get("Version.Minor", _INT, 0))
        if version != VERSION:
            raise sc.error(f"scene file version {version[0]}.{version[1]} is not supported "
                           f"(this importer reads version {VERSION[0]}.{VERSION[1]})",
                           "Version.Major" if sc.has("Version.Major") else "Version.Minor")
    out: dict[str, Any] = {"version": version}
    for key, name in (("Image.Width", "width"), ("Image.Height", "height")):
        out[name] = val = sc.get(key, _INT, 640 if name == "width" else 480)
        if not 1 <= val <= 1 << 15:
            raise sc.error(f"must be in [1, 32768], got {val}", key)
    out["midpoint"] = midpoint = sc.get("Tonemap.Midpoint", _FLOAT, 0.6)
    if not 0 < midpoint < 1:
        raise sc.error(f"must be between 0 and 1, got {midpoint:g}", "Tonemap.Midpoint")
    out["power"] = power = sc.get("Tonemap.Power", _FLOAT, 3.0)
    if not power >= 2:
        raise sc.error(f"must be >= 2 (the tutorial's check), got {power:g}", "Tonemap.Power")
    out["black"] = black = sc.get("Tonemap.Black", _FLOAT, 0.1)
    if not black >= 0:
        raise sc.error(f"cannot be negative, got {black:g}", "Tonemap.Black")
    out["complexity"] = complexity = sc.get("Complexity", _INT, 1)
    if not 1 <= complexity <= 1 << 20:
        raise sc.error(f"must be in [1, {1 << 20}], got {complexity}", "Complexity")
    return out


_CAMERA_KEYS = {"fov": "Perspective.FOV", "aperture": "Perspective.Dispersion",
                "focus_distance": "Perspective.ClearPoint", "look_at": "Perspective.ClearPoint",
                "width": "Image.Width"}


def _camera(sc: TutorialSection, width: int, height: int, notes: list[str]) -> Camera:
    ptype = sc.get("Perspective.Type", _STR, None)
    if ptype not in (None, "conic", "orthogonal"):
        raise sc.error(f"must be conic or orthogonal, got {_clip(ptype)!r}", "Perspective.Type")
    eye = (width / 2, height / 2, 0.0)
    if ptype != "conic":
        if ptype is None:
            notes.append("no Perspective.Type: orthogonal, as in the tutorial")
        return _build(sc, Camera, _CAMERA_KEYS, projection="orthographic", width=float(width),
                      position=(eye[0], eye[1], ORTHO_DISTANCE), look_at=(eye[0], eye[1], 0.0))
    fov = sc.get("Perspective.FOV", _FLOAT, 45.0)
    if not 0 < fov < 180:
        raise sc.error(f"must be in (0, 180) degrees, got {fov:g}", "Perspective.FOV")
    clear = sc.get("Perspective.ClearPoint", _FLOAT, 1.0)
    disp = sc.get("Perspective.Dispersion", _FLOAT, 0.0)
    if disp < 0:
        raise sc.error(f"must be >= 0, got {disp:g}", "Perspective.Dispersion")
    if not clear > 0:
        if disp > 0:
            raise sc.error(f"must be > 0 with a Dispersion, got {clear:g}", "Perspective.ClearPoint")
        clear = None
    lens = math.sqrt(disp * disp / math.pi) if disp < 1e150 else disp / math.sqrt(math.pi)  # pi r^2 = D^2
    camera = _build(sc, Camera, _CAMERA_KEYS, position=eye, look_at=_to_lentis((eye[0], eye[1], clear or 1.0)),
                    fov=fov, aperture=lens, focus_distance=clear, focus_surface="sphere")
    if disp > 0:
        notes.append(f"Dispersion {disp:g} (square eye offsets in [0, {disp:g}]^2) -> round lens of "
                     f"equal area, radius {lens:.6g}, centred on the eye; "
                     f"focus sphere of radius {clear:g}, as the tutorial's")
    return camera


def _counts(sc: TutorialSection, sections: dict[str, TutorialSection]) -> dict[str, int]:
    counts = {}
    for kind in ("Materials", "Spheres", "Blobs", "Lights"):
        key = f"NumberOf{kind}"
        n = sc.get(key, _INT, 0)
        if n < 0:
            raise sc.error(f"must be >= 0, got {n}", key)
        name = next((f"{kind[:-1]}{i}" for i in range(n) if f"{kind[:-1]}{i}" not in sections), None)
        if name is not None:
            raise sc.error(f"{key} = {n} but section {name} is missing", key)
        counts[kind] = n
    return counts


def _sphere(sec: TutorialSection, n_materials: int) -> Sphere:
    _check_keys(sec, _SPHERE_KEYS)
    center = sec.get("Center", _VEC, (0.0, 0.0, 0.0))
    return _build(sec, Sphere, {"center": "Center", "radius": "Size"}, center=_to_lentis(center),
                  radius=_size(sec), material=_material_id(sec, n_materials), name=sec.name)


_CENTER_RE = re.compile(r"Center(\d+)")


def _blob(sec: TutorialSection, n_materials: int, notes: list[str]) -> Blob:
    _check_keys(sec, _BLOB_KEYS, extra=_CENTER_RE)
    idx = sorted(int(_CENTER_RE.fullmatch(k).group(1)) for k in sec.entries if _CENTER_RE.fullmatch(k))  # type: ignore[union-attr]
    if not idx:
        raise sec.error("a blob needs at least one source, Center0")
    if idx != list(range(len(idx))):
        gap = next(k for k in range(len(idx) + 1) if k not in idx)
        raise sec.error(f"source centres must be numbered 0, 1, 2, ... without gaps (Center{gap} is missing)",
                        f"Center{idx[-1]}")
    centers = [_to_lentis(sec.get(f"Center{k}", _VEC)) for k in idx]
    if len(centers) != 3:
        notes.append(f"{sec.name}: {len(centers)} sources (the tutorial's renderer always used three, "
                     "missing ones at the origin)")
    try:
        return Blob(centers=centers, radius=_size(sec), zones=10,
                    material=_material_id(sec, n_materials), name=sec.name)
    except ValueError as e:
        m = re.match(r"blob\.centers\[(\d+)\]", str(e))
        key = f"Center{m.group(1)}" if m else ("Size" if str(e).startswith(("blob.radius", "blob.threshold")) else None)
        raise sec.error(str(e).split(": ", 1)[-1] if key else str(e), key) from None


def _light(sec: TutorialSection) -> PointLight:
    _check_keys(sec, _LIGHT_KEYS)
    pos = _to_lentis(sec.get("Position", _VEC, (0.0, 0.0, 0.0)))
    rgb = sec.get("Intensity", _COLOR, (0.0, 0.0, 0.0))
    keys = {"position": "Position", "color": "Intensity", "intensity": "Intensity"}
    if rgb[0] == rgb[1] == rgb[2]:
        return _build(sec, PointLight, keys, position=pos, color=(1.0, 1.0, 1.0), intensity=rgb[0])
    return _build(sec, PointLight, keys, position=pos, color=rgb, intensity=1.0)


def _warn_unused(sections: dict[str, TutorialSection], counts: dict[str, int], source: str,
                 notes: list[str]) -> None:
    known = {"Scene"} | {f"{kind[:-1]}{i}" for kind, n in counts.items() for i in range(n)}
    for name, sec in sections.items():
        if name not in known:
            msg = f"{source}:{sec.line}: section {name!r} is not used (check the NumberOf... counts)"
            notes.append(msg)
            warnings.warn(msg, stacklevel=4)


def tutorial_to_lentis(sections: dict[str, TutorialSection], *, base: Optional[Path] = None,
                       source: str = "<string>", ior_rule: str = "refraction",
                       missing_cubemap: str = "sky") -> tuple[Scene, TutorialInfo]:
    """Convert parsed sections (see :func:`parse_tutorial_text`) to a Scene and its info."""
    if ior_rule not in ("refraction", "tutorial"):
        raise ValueError(f"ior_rule must be 'refraction' or 'tutorial', got {ior_rule!r}")
    if missing_cubemap not in ("sky", "black", "error"):
        raise ValueError(f"missing_cubemap must be 'sky', 'black' or 'error', got {missing_cubemap!r}")
    base = Path(".") if base is None else Path(base)
    notes: list[str] = []
    if "Scene" not in sections:
        raise SceneFileError(f"{source}:1: no Scene section")
    sc = sections["Scene"]
    _check_keys(sc, _SCENE_KEYS)
    settings = _scene_settings(sc)
    width, height = settings["width"], settings["height"]
    camera = _camera(sc, width, height, notes)
    counts = _counts(sc, sections)
    materials = {f"Material{i}": _material(sections[f"Material{i}"], notes, ior_rule)
                 for i in range(counts["Materials"])}
    objects: list[Any] = [_sphere(sections[f"Sphere{i}"], counts["Materials"]) for i in range(counts["Spheres"])]
    objects += [_blob(sections[f"Blob{i}"], counts["Materials"], notes) for i in range(counts["Blobs"])]
    lights = [_light(sections[f"Light{i}"]) for i in range(counts["Lights"])]
    _warn_unused(sections, counts, source, notes)
    env, cube_info = _load_cubemap(sc, base, notes, missing_cubemap)
    try:
        scene = Scene(width=width, height=height, camera=camera, materials=materials, objects=objects,
                      lights=lights, environment=env)
    except ValueError as e:
        raise SceneFileError(f"{source}:{sc.line}: {e}") from None
    info = TutorialInfo(
        complexity=settings["complexity"], spp=4 * settings["complexity"],
        tonemap={"exposure": "auto", "curve": "exponential", "midpoint": settings["midpoint"],
                 "power": settings["power"], "black": settings["black"], "gamma": "srgb"},
        version=settings["version"], cubemap=cube_info, notes=tuple(notes), source=source)
    return scene, info


def tutorial_scene_from_text(text: str, *, source: str = "<string>", base: Optional[PathLike] = None,
                             with_info: bool = False, ior_rule: str = "refraction",
                             missing_cubemap: str = "sky") -> Any:
    """:func:`load_tutorial_scene` for a string; cube map files are read relative to ``base``."""
    sections = parse_tutorial_text(text, source)
    scene, info = tutorial_to_lentis(sections, base=Path(base) if base is not None else Path("."),
                                     source=source, ior_rule=ior_rule, missing_cubemap=missing_cubemap)
    return (scene, info) if with_info else scene


def load_tutorial_scene(path: PathLike, *, with_info: bool = False, ior_rule: str = "refraction",
                        missing_cubemap: str = "sky") -> Any:
    """Read a scene file of the Codermind tutorial (format version 1.3).

    Parameters
    ----------
    path : str or Path
        The tutorial's scene text (``scene.txt``).
    with_info : bool
        Also return a :class:`TutorialInfo` with the recommended ``spp``
        (4 x Complexity) and the ``tonemap`` keyword arguments (Midpoint,
        Power, Black), which a Scene has no field for.
    ior_rule : {"refraction", "tutorial"}
        When Density becomes an ``ior`` (see the module docstring).
    missing_cubemap : {"sky", "black", "error"}
        What stands in for cube-map face files that do not exist.

    Returns
    -------
    Scene, or (Scene, TutorialInfo) with ``with_info``.

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        (:class:`lentis.scenefile.SceneFileError`) a malformed file; the
        message starts with ``path:line``.
    """
    p = Path(path)
    if not p.exists():
        raise FileNotFoundError(f"scene file not found: {p}")
    data = read_scene_bytes(p)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        text = data.decode("latin-1")
    return tutorial_scene_from_text(text, source=str(p), base=p.parent, with_info=with_info,
                                    ior_rule=ior_rule, missing_cubemap=missing_cubemap)
