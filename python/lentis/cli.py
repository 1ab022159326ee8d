"""The ``lentis`` command.

``lentis render [SCENE.toml] -o OUT.png --spp N --seed S [--exr OUT.exr]``
renders a scene file (default: the bundled tutorial scene ``codermind4``),
tonemaps it with the tutorial's exponential curve and automatic exposure, and
writes the image through OpenImageIO. A progress bar shows on a terminal.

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
import sys
import time
from importlib import resources
from pathlib import Path
from typing import Optional, Sequence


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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lentis", description="lentis ray tracer")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render", help="render a TOML scene to an image")
    r.add_argument("scene", nargs="?", default=None,
                   help="scene file (default: the tutorial scene codermind4)")
    r.add_argument("-o", "--output", default="codermind4.png", help="tonemapped image (png, jpg, tif, exr)")
    r.add_argument("--exr", default=None, help="also write the linear HDR image as OpenEXR")
    r.add_argument("--spp", type=int, default=64, help="samples per pixel (default 64)")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--threads", type=int, default=None, help="worker threads (default: all cores)")
    r.add_argument("--sampler", choices=("sobol", "random"), default="sobol")
    r.add_argument("--width", type=int, default=None, help="override the scene's image width")
    r.add_argument("--height", type=int, default=None, help="override the scene's image height")
    r.add_argument("--exposure", type=_exposure, default="auto", help="'auto' (tutorial) or a factor")
    r.add_argument("--curve", choices=("exponential", "reinhard", "linear"), default="exponential")
    r.add_argument("--gamma", type=_gamma, default="srgb", help="'srgb', 'none' or a power")
    r.add_argument("--no-progress", action="store_true", help="no progress bar")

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
    w.add_argument("--workers", type=int, default=None, help="worker processes (default: cores / threads)")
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
    import lentis as lt
    if path.suffix.lower() == ".txt":
        from .tutorial_format import load_tutorial_scene
        return load_tutorial_scene(path)
    return lt.load_scene(path)


def _convert(args) -> int:
    import lentis as lt
    from .tutorial_format import load_tutorial_scene

    src = Path(args.scene)
    out = Path(args.output) if args.output else src.with_suffix(".toml")
    if out.resolve() == src.resolve():
        print(f"lentis: error: output {out} would overwrite the input", file=sys.stderr)
        return 2
    try:
        import warnings
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the notes are printed below
            scene, info = load_tutorial_scene(src, with_info=True, ior_rule=args.ior_rule,
                                              missing_cubemap=args.missing_cubemap)
        lt.save_scene(scene, out)
    except (ValueError, OSError) as e:
        print(f"lentis: error: {e}", file=sys.stderr)
        return 2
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


def _sweep(args) -> int:
    from .batch import render_many, sweep

    try:
        if args.random_blobs is not None:
            if args.scene is not None or args.axis:
                raise ValueError("--random-blobs takes no base scene and no --axis")
            if args.random_blobs < 1:
                raise ValueError("--random-blobs must be >= 1")
            from .generators import random_blobs
            w, h = args.size or (160, 120)
            width = max(4, len(str(args.random_blobs - 1)))
            items = [(f"blobs{i:0{width}d}", random_blobs(args.sources, seed=i, width=w, height=h))
                     for i in range(args.random_blobs)]
        else:
            if args.scene is None:
                raise ValueError("give a base scene with --axis, or --random-blobs N")
            base = _load_any(Path(args.scene))
            if args.size:
                base = base.replace(width=args.size[0], height=args.size[1])
            axes = dict(parse_axis(a) for a in args.axis)
            items = sweep(base, axes)
        formats = tuple(f.strip() for f in args.formats.split(",") if f.strip())
        executor = "process"
        cluster = client = None
        if args.scheduler or args.dask_local:
            try:
                from distributed import Client, LocalCluster
            except ImportError:
                raise ValueError("--scheduler/--dask-local need dask.distributed: "
                                 "pip install 'dask[distributed]'") from None
            if args.scheduler:
                client = Client(args.scheduler)
            else:
                cluster = LocalCluster(n_workers=args.dask_local, threads_per_worker=args.threads,
                                       processes=True)
                client = Client(cluster)
            executor = client
        try:
            res = render_many(items, args.output, spp=args.spp, seed=args.seed, executor=executor,
                              workers=args.workers, threads=args.threads, resume=not args.no_resume,
                              progress=not args.no_progress and sys.stderr.isatty(), aovs=args.aovs,
                              formats=formats, same_seed=args.same_seed)
        finally:
            if client is not None:
                client.close()
            if cluster is not None:
                cluster.close()
    except (ValueError, OSError) as e:
        print(f"lentis: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("lentis: interrupted (re-run the same command to resume)", file=sys.stderr)
        return 130
    sizes = sorted({(e["width"], e["height"]) for e in res})
    size = ", ".join(f"{a}x{b}" for a, b in sizes)
    print(f"{len(res)} scenes ({res.rendered} rendered, {res.cached} already done), {size}, {args.spp} spp "
          f"in {res.seconds:.2f} s: {res.scenes_per_second:.2f} scenes/s, "
          f"{res.samples_per_second / 1e6:.2f} M samples/s -> {res.manifest}")
    return 0


def main(argv: Optional[Sequence[str]] = None) -> int:
    import lentis as lt

    args = build_parser().parse_args(argv)
    if args.command == "convert":
        return _convert(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "render":
        path = Path(args.scene) if args.scene else default_scene_path()
        try:
            scene = lt.load_scene(path)
            changes = {k: getattr(args, k) for k in ("width", "height") if getattr(args, k) is not None}
            if changes:
                scene = scene.replace(**changes)
            renderer = lt.Renderer(scene, seed=args.seed, threads=args.threads, sampler=args.sampler)
            t0 = time.perf_counter()
            renderer.step(args.spp, progress=not args.no_progress and sys.stderr.isatty())
            seconds = time.perf_counter() - t0
            hdr = renderer.image
            if args.exr:
                lt.write_image(args.exr, hdr)
            img = lt.tonemap(hdr, exposure=args.exposure, curve=args.curve, gamma=args.gamma)
            lt.write_image(args.output, img)
        except (ValueError, OSError) as e:
            print(f"lentis: error: {e}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("lentis: interrupted", file=sys.stderr)
            return 130
        n = scene.width * scene.height * args.spp
        print(f"{path.name}: {scene.width}x{scene.height}, {args.spp} spp in {seconds:.2f} s "
              f"({n / seconds / 1e6:.2f} M samples/s, {renderer.threads} threads) -> {args.output}"
              + (f", {args.exr}" if args.exr else ""))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
