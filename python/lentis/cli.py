"""The ``lentis`` command.

``lentis render [SCENE] [-o OUT.png] [--spp N] [--seed S] [--exr OUT.exr] [--aovs] [--denoise]``
renders a scene file (default: the bundled tutorial scene ``codermind4``),
tonemaps it with the tutorial's exponential curve and automatic exposure, and
writes the image through OpenImageIO (default ``SCENE-stem.png`` in the
current folder). Lens options (``--aperture``, ``--focal-length``,
``--f-number``, ``--focus``, ``--focus-on NAME``, ``--blades``) override the
scene's camera, ``--width``, ``--height`` and ``--precision`` its own values;
``--tolerance`` samples adaptively; ``--denoise`` runs Open Image Denoise;
``--aovs`` writes the AOV passes as layers of one EXR. Every output path is
checked before rendering. A progress bar shows on a terminal for renders
expected to take over 2 s.

``lentis info [SCENE]`` prints the image size, the camera in photographic
terms (fov, focal length on 36 mm film, f-number, focus distance), the
objects and lights, the precision the scene renders in and why, and the
cost of a render estimated from a short probe.

Errors (bad options, files, scene values) print one line ``lentis: error:
...`` and exit with status 2, as argparse does for a malformed command line.

``lentis convert SCENE.txt [OUT.toml]`` converts a scene file of the
Codermind tutorial's text format (see :mod:`lentis.tutorial_format`) to
TOML; what a Scene cannot hold (Complexity, Tonemap.*) goes into a comment
at the top of the file and is printed.

``lentis sweep`` renders many scenes in parallel with
:func:`lentis.render_many` (progress bar, resumable manifest), either a
sweep over a base scene, ``lentis sweep SCENE.toml --axis camera.aperture=0,2,4
--axis width=160,320 -o out/dof``, or generated random-blob scenes,
``lentis sweep --random-blobs 200 --size 64x48 --spp 4 -o out/blobs``.
"""

from __future__ import annotations

import argparse
import contextlib
import inspect
import os
import sys
import warnings
from importlib import resources
from pathlib import Path
from typing import Optional, Sequence

from . import _validate as v
from . import optics
from .scene import PRECISION_CHOICES


def default_scene_path() -> Path:
    """scenes/codermind4.toml: the installed copy, or the source tree's."""
    installed = Path(str(resources.files("lentis"))) / "data" / "codermind4.toml"
    if installed.exists():
        return installed
    return Path(__file__).resolve().parents[2] / "scenes" / "codermind4.toml"


def _exposure(text: str):
    if text == "auto":
        return "auto"
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"exposure must be 'auto' or a positive number, got {text!r}") from None
    return value


def _gamma(text: str):
    if text in ("srgb", "none"):
        return None if text == "none" else "srgb"
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"gamma must be 'srgb', 'none' or a number, got {text!r}") from None


class CliError(ValueError):
    """A bad command line: printed as one ``lentis: error: ...`` line, exit status 2."""


def _version() -> str:
    from ._version import __version__
    return f"lentis {__version__}"


def _default_spp() -> int:
    """lentis.render's default spp, the default of ``render --spp`` and ``info --spp``."""
    from .render import render
    return int(inspect.signature(render).parameters["spp"].default)


def _render_parser(sub) -> None:
    r = sub.add_parser("render", help="render a scene file to an image",
                       description="Render a scene file (TOML, or the tutorial's .txt) and write it tonemapped. "
                                   "Lens options set the scene's camera; photographic ones assume scene units "
                                   "are metres and a 36 mm wide film.")
    r.add_argument("scene", nargs="?", default=None,
                   help="scene file (default: the tutorial scene codermind4)")
    r.add_argument("-o", "--output", default=None,
                   help="tonemapped image, .png .jpg .tif .exr .hdr (default: SCENE's name with .png, "
                        "in the current folder)")
    r.add_argument("--exr", default=None, help="also write the linear HDR image as OpenEXR")
    r.add_argument("--aovs", nargs="?", const="depth,normal,object,albedo,feature_normal", default=None,
                   metavar="LIST",
                   help="also write the linear image with AOV layers (lentis.render_with_aovs, through the "
                        "lens) and render metadata as one EXR: the --exr file, else OUTPUT-stem.aovs.exr; "
                        "passes depth (Z, inf on a miss), normal (N), object (index, -1 on a miss), albedo, "
                        "feature_normal; default all")
    r.add_argument("--denoise", nargs="?", const="preview", default=None, choices=("preview", "final"),
                   help="denoise with Open Image Denoise guided by albedo and normal passes "
                        "(pip install 'lentis[denoise]'); 'final' prefilters the passes (slower, "
                        "lower error); default preview")
    r.add_argument("--spp", type=int, default=_default_spp(),
                   help="samples per pixel (default %(default)s; the most with --tolerance)")
    r.add_argument("--tolerance", type=float, default=None, metavar="REL",
                   help="adaptive sampling to this relative error per pixel (lentis.render tolerance)")
    r.add_argument("--seed", type=int, default=0, help="seed of the sample stream (default 0)")
    r.add_argument("--threads", type=int, default=None, help="render threads (default: all cores)")
    r.add_argument("--sampler", choices=("sobol", "random"), default="sobol")
    r.add_argument("--width", type=int, default=None, help="override the scene's image width")
    r.add_argument("--height", type=int, default=None, help="override the scene's image height")
    r.add_argument("--precision", choices=PRECISION_CHOICES, default=None,
                   help="override the scene's precision: the kernel's float (fast) or double (reference) "
                        "module, or auto: float unless the scene's scale needs double (lentis.precision)")
    lens = r.add_argument_group("lens (override the scene's camera)")
    lens.add_argument("--aperture", type=float, default=None, metavar="R",
                      help="lens radius in scene units (0: pinhole)")
    lens.add_argument("--focal-length", type=float, default=None, metavar="MM",
                      help="focal length in mm on a 36 mm wide film: sets the horizontal fov")
    lens.add_argument("--f-number", type=float, default=None, metavar="N",
                      help="f-number: lens radius = focal length / (2 N), in metres, with --focal-length "
                           "or the focal length of the scene's fov")
    lens.add_argument("--focus", type=float, default=None, metavar="DIST",
                      help="focus distance along the view direction, in scene units")
    lens.add_argument("--focus-on", default=None, metavar="NAME", help="focus on the object of this name")
    lens.add_argument("--blades", type=int, default=None, help="aperture blades (0: round, >= 3: polygon)")
    tm = r.add_argument_group("tonemapping")
    tm.add_argument("--exposure", type=_exposure, default="auto", help="'auto' (tutorial) or a factor")
    tm.add_argument("--curve", choices=("exponential", "reinhard", "linear"), default="exponential")
    tm.add_argument("--gamma", type=_gamma, default="srgb", help="'srgb', 'none' or a power")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lentis", description="lentis ray tracer")
    p.add_argument("--version", action="version", version=_version())
    sub = p.add_subparsers(dest="command", required=True)
    _render_parser(sub)

    i = sub.add_parser("info", help="what a scene holds (camera in photographic terms) and what it costs")
    i.add_argument("scene", nargs="?", default=None, help="scene file (default: the tutorial scene codermind4)")
    i.add_argument("--spp", type=int, default=_default_spp(),
                   help="samples per pixel of the cost estimate (default %(default)s)")
    i.add_argument("--threads", type=int, default=None, help="threads of the probe render (default: all cores)")

    c = sub.add_parser("convert", help="convert a tutorial scene text file (scene.txt) to TOML")
    c.add_argument("scene", help="the tutorial's scene file (format version 1.3)")
    c.add_argument("output", nargs="?", default=None, help="TOML file (default: SCENE with .toml)")
    c.add_argument("--ior-rule", choices=("refraction", "tutorial"), default="refraction",
                   help="when Density becomes an ior (see lentis.tutorial_format)")
    c.add_argument("--missing-cubemap", choices=("sky", "black", "error"), default="sky",
                   help="what replaces cube-map faces that are not found (default: a procedural sky)")

    w = sub.add_parser("sweep", help="render many scenes in parallel (a parameter sweep or random blobs)")
    w.add_argument("scene", nargs="?", default=None, help="base scene (.toml or the tutorial's .txt)")
    w.add_argument("--axis", action="append", default=[], metavar="PATH=VALUES",
                   help="a sweep axis, e.g. camera.aperture=0,2.5,5 or width=160,320 or "
                        "camera.fov=30:90:5 (5 values from 30 to 90) or a JSON list; repeatable")
    w.add_argument("--random-blobs", type=int, default=None, metavar="N",
                   help="render N random-blob scenes (lentis.generators.random_blobs, seeds 0..N-1)")
    w.add_argument("--sources", type=int, default=16, help="metaball sources per random-blob scene (16)")
    w.add_argument("--size", type=_size, default=None, metavar="WxH", help="image size of every scene")
    w.add_argument("-o", "--output", default="sweep", help="output directory (default ./sweep)")
    w.add_argument("--spp", type=int, default=16, help="samples per pixel (default 16)")
    w.add_argument("--seed", type=int, default=0, help="base seed (item seeds derive from it and the name)")
    w.add_argument("--same-seed", action="store_true", help="use the base seed for every item")
    w.add_argument("--workers", type=int, default=None, help="parallel renders (default: cores / threads)")
    w.add_argument("--executor", choices=("thread", "process"), default="thread",
                   help="run the renders in threads of this process (default) or in worker processes")
    w.add_argument("--threads", type=int, default=1, help="render threads per worker (default 1)")
    w.add_argument("--scheduler", default=None, metavar="ADDRESS", help="a Dask scheduler to run on")
    w.add_argument("--dask-local", type=int, default=None, metavar="N",
                   help="start a local Dask cluster of N worker processes")
    w.add_argument("--formats", default="exr,png", help="comma-separated: exr, hdr, png, jpg (default exr,png)")
    w.add_argument("--aovs", action="store_true", help="also save depth/normal/object AOVs (.aovs.npz)")
    w.add_argument("--no-resume", action="store_true", help="re-render items already in the manifest")
    w.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def _size(text: str):
    try:
        w, h = text.lower().split("x")
        w, h = int(w), int(h)
        if w < 1 or h < 1:
            raise ValueError
    except ValueError:
        raise argparse.ArgumentTypeError(f"size must be WIDTHxHEIGHT, e.g. 64x48, got {text!r}") from None
    return w, h


def _axis_value(text: str):
    t = text.strip()
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    return t


def parse_axis(text: str):
    """``PATH=v1,v2,...`` | ``PATH=start:stop:count`` | ``PATH=[json list]`` -> (path, values)."""
    import json

    import numpy as np

    path, sep, values = text.partition("=")
    path, values = path.strip(), values.strip()
    if not sep or not path or not values:
        raise ValueError(f"--axis must be PATH=VALUES, got {text!r}")
    if values.startswith("["):
        try:
            vals = json.loads(values)
        except json.JSONDecodeError as e:
            raise ValueError(f"--axis {path}: malformed JSON list: {e}") from None
        if not isinstance(vals, list):
            raise ValueError(f"--axis {path}: expected a JSON list")
        return path, [tuple(x) if isinstance(x, list) else x for x in vals]
    if values.count(":") == 2 and "," not in values:
        a, b, n = values.split(":")
        try:
            lo, hi, count = float(a), float(b), int(n)
        except ValueError:
            raise ValueError(f"--axis {path}: start:stop:count needs two numbers and an integer") from None
        if count < 1:
            raise ValueError(f"--axis {path}: count must be >= 1")
        return path, [float(x) for x in np.linspace(lo, hi, count)]
    return path, [_axis_value(x) for x in values.split(",")]


def _load_any(path: Path):
    from .scenefile import load_scene
    if path.suffix.lower() == ".txt":
        from .tutorial_format import load_tutorial_scene
        return load_tutorial_scene(path)
    return load_scene(path)


def _convert(args) -> int:
    from .scenefile import save_scene
    from .tutorial_format import load_tutorial_scene

    src = Path(args.scene)
    out = Path(args.output) if args.output else src.with_suffix(".toml")
    if out.resolve() == src.resolve():
        raise CliError(f"output {out} would overwrite the input")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the notes are printed below
        scene, info = load_tutorial_scene(src, with_info=True, ior_rule=args.ior_rule,
                                          missing_cubemap=args.missing_cubemap)
    save_scene(scene, out)
    t = info.tonemap
    header = [
        f"# Converted by `lentis convert` from {src.name} (the Codermind tutorial's scene format"
        + (f" {info.version[0]}.{info.version[1]})." if info.version else ")."),
        "# Tutorial frame (x, y, z) -> lentis (x, y, -z); see lentis.tutorial_format for the mapping.",
        f"# Complexity = {info.complexity}: the tutorial traced {info.spp} rays per pixel "
        f"(render with --spp {info.spp} or more).",
        f"# Tonemap: lentis.tonemap(hdr, exposure=\"auto\", curve=\"exponential\", midpoint={t['midpoint']!r}, "
        f"power={t['power']!r}, black={t['black']!r})",
    ]
    header += [f"# Note: {n}" for n in info.notes]
    out.write_text("\n".join(header) + "\n\n" + out.read_text(encoding="utf-8"), encoding="utf-8")
    print(f"{src} -> {out}: {scene.width}x{scene.height}, {len(scene.objects)} objects, "
          f"{len(scene.lights)} lights; spp {info.spp}, tonemap midpoint {t['midpoint']:g} "
          f"power {t['power']:g} black {t['black']:g}")
    for n in info.notes:
        print(f"  note: {n}")
    return 0


def _sweep_items(args):
    from .batch import sweep
    if args.random_blobs is not None:
        if args.scene is not None or args.axis:
            raise CliError("--random-blobs takes no base scene and no --axis")
        if args.random_blobs < 1:
            raise CliError("--random-blobs must be >= 1")
        from .generators import random_blobs
        w, h = args.size or (160, 120)
        width = max(4, len(str(args.random_blobs - 1)))
        return [(f"blobs{i:0{width}d}", random_blobs(args.sources, seed=i, width=w, height=h))
                for i in range(args.random_blobs)]
    if args.scene is None:
        raise CliError("give a base scene with --axis, or --random-blobs N")
    base = _load_any(Path(args.scene))
    if args.size:
        base = base.replace(width=args.size[0], height=args.size[1])
    return sweep(base, dict(parse_axis(a) for a in args.axis))


@contextlib.contextmanager
def _executor(args):
    """--executor's pool (threads by default), or a Dask client for --scheduler / --dask-local."""
    if not (args.scheduler or args.dask_local):
        yield args.executor
        return
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise CliError("--scheduler/--dask-local need dask.distributed: pip install 'dask[distributed]'") from None
    if args.scheduler:
        with Client(args.scheduler) as client:
            yield client
        return
    with LocalCluster(n_workers=args.dask_local, threads_per_worker=args.threads, processes=True) as cluster, \
            Client(cluster) as client:
        yield client


def _sweep(args) -> int:
    from .batch import render_many

    items = _sweep_items(args)
    formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
    with _executor(args) as executor:
        res = render_many(items, args.output, spp=args.spp, seed=args.seed, executor=executor,
                          workers=args.workers, threads=args.threads, resume=not args.no_resume,
                          progress=not args.no_progress and sys.stderr.isatty(), aovs=args.aovs,
                          formats=formats, same_seed=args.same_seed)
    sizes = sorted({(e["width"], e["height"]) for e in res})
    size = ", ".join(f"{a}x{b}" for a, b in sizes)
    print(f"{len(res)} scenes ({res.rendered} rendered, {res.cached} already done), {size}, {args.spp} spp "
          f"in {res.seconds:.2f} s: {res.scenes_per_second:.2f} scenes/s, "
          f"{res.samples_per_second / 1e6:.2f} M samples/s -> {res.manifest}")
    return 0


# --------------------------------------------------------------------------
# lentis render
# --------------------------------------------------------------------------

def _film_width_mm() -> float:
    """The film width of the photographic terms (36 mm, :data:`lentis.optics.SENSOR_WIDTH_MM`)."""
    return optics.SENSOR_WIDTH_MM


def focal_length_mm(fov: float) -> float:
    """The focal length (mm) that gives a horizontal ``fov`` (degrees) on the 36 mm film."""
    return optics.focal_length_mm(fov)


def check_output(path: Path, what: str, extensions: Sequence[str]) -> Path:
    """Fail (:class:`CliError`) unless ``path`` has one of ``extensions`` and can be written."""
    ext = path.suffix.lower()
    if ext not in extensions:
        raise CliError(f"{what} {path}: unknown image extension {path.suffix or '(none)'!r} "
                       f"(use one of {', '.join(extensions)})")
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise CliError(f"{what} {path}: folder {folder} does not exist")
    if path.is_dir():
        raise CliError(f"{what} {path} is a folder")
    if not os.access(folder, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise CliError(f"{what} {path}: not writable")
    return path


def _outputs(args, scene_path: Path) -> dict[str, Path]:
    """The files to write, checked before rendering: "image", "exr" and one per AOV."""
    from .io import EXTENSIONS
    from .render import AOVS
    image = Path(args.output) if args.output else Path(scene_path.stem + ".png")
    out = {"image": check_output(image, "output", EXTENSIONS)}
    if args.exr:
        out["exr"] = check_output(Path(args.exr), "--exr", (".exr",))
    if args.aovs is not None:
        for name in (a.strip() for a in args.aovs.split(",") if a.strip()):
            if name not in AOVS:
                raise CliError(f"--aovs: unknown pass {name!r} (passes: {', '.join(AOVS)})")
        if "exr" not in out:
            out["aovs"] = check_output(image.with_name(f"{image.stem}.aovs.exr"), "--aovs", (".exr",))
    if scene_path.resolve() in {p.resolve() for p in out.values()}:
        raise CliError(f"output would overwrite the scene file {scene_path}")
    return out


def lens_changes(args, camera) -> dict:
    """Camera fields set by --aperture, --focal-length, --f-number, --focus, --focus-on, --blades."""
    changes: dict = {}
    if args.focal_length is not None:
        f = v.real(args.focal_length, "--focal-length", lo=0, lo_open=True)
        changes["fov"] = optics.fov_of_focal_length(f)
    if args.f_number is not None:
        if args.aperture is not None:
            raise CliError("give --aperture or --f-number, not both")
        n = v.real(args.f_number, "--f-number", lo=0, lo_open=True)
        f = args.focal_length if args.focal_length is not None else focal_length_mm(camera.fov)
        changes["aperture"] = optics.aperture_of_f_number(f, n)
    elif args.aperture is not None:
        changes["aperture"] = args.aperture
    if args.focus is not None and args.focus_on is not None:
        raise CliError("give --focus or --focus-on, not both")
    if args.focus is not None:
        changes.update(focus_distance=args.focus, focus_on=None)
    if args.focus_on is not None:
        changes["focus_on"] = args.focus_on
    if args.blades is not None:
        changes["blades"] = args.blades
    return changes


def _load_for_render(args):
    """The scene with the command line's size, precision and lens applied, and its path."""
    path = Path(args.scene) if args.scene else default_scene_path()
    scene = _load_any(path)
    changes = {k: getattr(args, k) for k in ("width", "height", "precision")
               if getattr(args, k, None) is not None}
    lens = lens_changes(args, scene.camera) if hasattr(args, "aperture") else {}
    names = [o.name for o in scene.objects if o.name]
    if lens.get("focus_on") is not None and lens["focus_on"] not in names:
        raise CliError(f"--focus-on {lens['focus_on']!r}: no object of that name in {path.name} "
                       f"(named objects: {', '.join(map(repr, names)) or 'none'})")
    if lens:
        changes["camera"] = scene.camera.replace(**lens)
    return (scene.replace(**changes) if changes else scene), path


def _render(args) -> int:
    from .render import render_with_aovs
    from .tonemap import tonemap
    from .io import write_image
    from .render import available_cores

    scene, path = _load_for_render(args)
    outputs = _outputs(args, path)
    progress = "auto" if not args.no_progress and sys.stderr.isatty() else False
    if args.denoise is not None:
        from .denoise import require
        try:
            require()
        except ImportError as e:
            raise CliError(str(e)) from None
    aovs = [a.strip() for a in args.aovs.split(",") if a.strip()] if args.aovs is not None else []
    res = render_with_aovs(scene, args.spp, aovs, args.seed, args.threads, progress, sampler=args.sampler,
                              tolerance=args.tolerance, denoise=args.denoise or False)
    hdr, stats = res.image, res.stats
    layered = outputs.get("aovs", outputs.get("exr"))
    if "exr" in outputs or aovs:
        write_image(layered, hdr, layers=res.aovs or None, metadata=res.metadata)
    img = tonemap(hdr, exposure=args.exposure, curve=args.curve, gamma=args.gamma)
    write_image(outputs["image"], img)
    spp = f"{stats['spp'].mean():.1f} spp (adaptive)" if args.tolerance else f"{args.spp} spp"
    threads = args.threads or available_cores()
    print(f"{path.name}: {scene.width}x{scene.height}, {spp} in {stats['seconds']:.2f} s "
          f"({stats['samples_per_second'] / 1e6:.2f} M samples/s, {threads} threads, "
          f"{stats['precision']} precision) -> "
          + ", ".join(str(p) for p in outputs.values()))
    return 0


# --------------------------------------------------------------------------
# lentis info
# --------------------------------------------------------------------------

def describe_camera(scene) -> list[str]:
    """The camera in photographic terms (36 mm film; f-number for scene units in metres)."""
    cam = scene.camera
    if cam.projection == "orthographic":
        return [f"camera: orthographic, film {cam.width:g} scene units wide"]
    f = focal_length_mm(cam.fov)
    lines = [f"camera: fov {cam.fov:.2f} deg (horizontal) = {f:.1f} mm focal length on "
             f"{_film_width_mm():g} mm film"]
    if cam.aperture > 0:
        n = optics.f_number_of_aperture(f, cam.aperture)
        shape = "round" if cam.blades == 0 else f"{cam.blades} blades"
        lines.append(f"lens: radius {cam.aperture:g} scene units ({shape}) = f/{n:.3g} if scene units are metres")
    else:
        lines.append("lens: pinhole (aperture 0), everything sharp")
    source = (f"on object {cam.focus_on!r}" if isinstance(cam.focus_on, str) else
              "on a point" if cam.focus_on is not None else
              "set" if cam.focus_distance is not None else "at look_at")
    lines.append(f"focus: {scene.focus_distance():g} scene units along the view direction ({source})")
    return lines


def _describe_object(i: int, o, scene) -> str:
    kind = o.type_name
    name = f" {o.name!r}" if o.name else ""
    geo = o.describe()
    m = scene.material_of(o)
    look = f"dielectric ior {m.ior:g}" if m.ior is not None else "opaque"
    return f"  [{i}] {kind}{name}: {geo}; material {o.material!r} ({look})"


def probe_cost(scene, spp: int, threads: Optional[int], min_seconds: float = 0.2) -> tuple[float, str]:
    """(estimated seconds for ``spp`` at full size, description of the probe): a quarter-size
    render, its samples doubled until it has taken ``min_seconds``."""
    from .render import Renderer
    w = max(8, scene.width // 4)
    h = max(8, round(w * scene.height / scene.width))
    r = Renderer(scene.replace(width=w, height=h), seed=0, threads=threads)
    k = 1
    while r.seconds < min_seconds and r.spp < 1024:
        r.step(k)
        k = r.spp
    rate = r.samples_per_second
    return scene.width * scene.height * spp / rate, (
        f"probe {w}x{h} at {r.spp} spp: {rate / 1e6:.4g} M samples/s on {r.threads} threads")


def _info(args) -> int:
    from . import precision
    path = Path(args.scene) if args.scene else default_scene_path()
    scene = _load_any(path)
    env = scene.environment.kind if scene.environment is not None else "none (black)"
    lines = [f"{path.name}: {scene.width}x{scene.height}, {len(scene.objects)} objects, "
             f"{len(scene.lights)} lights, {len(scene.materials)} materials, environment {env}"]
    lines += describe_camera(scene)
    lines.append("objects:")
    lines += [_describe_object(i, o, scene) for i, o in enumerate(scene.objects)]
    lines.append("lights:")
    lines += [f"  [{i}] point at {tuple(round(c, 4) for c in li.position)}, color {li.color}, "
              f"intensity {li.intensity:g}, falloff {li.falloff}" for i, li in enumerate(scene.lights)]
    lines.append(f"precision: {precision.resolve(scene)} ({precision.explain(scene)})")
    seconds, probe = probe_cost(scene, v.integer(args.spp, "--spp", lo=1), args.threads)
    lines.append(f"cost: about {seconds:.3g} s for {args.spp} spp at {scene.width}x{scene.height} ({probe})")
    print("\n".join(lines))
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    """The ``lentis`` command; returns the exit status (2 on any error, printed as one line)."""
    args = build_parser().parse_args(argv)
    command = {"render": _render, "info": _info, "convert": _convert, "sweep": _sweep}[args.command]
    try:
        return command(args)
    except (ValueError, OSError) as e:
        print(f"lentis: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lentis: interrupted" + (" (re-run the same command to resume)" if args.command == "sweep" else ""),
              file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
