"""The ``lentis`` command.

``lentis render [SCENE.toml] -o OUT.png --spp N --seed S [--exr OUT.exr]``
renders a scene file (default: the bundled tutorial scene ``codermind4``),
tonemaps it with the tutorial's exponential curve and automatic exposure, and
writes the image through OpenImageIO. A progress bar shows on a terminal.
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
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    import lentis as lt

    args = build_parser().parse_args(argv)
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
