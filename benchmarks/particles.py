"""The particle scene (lentis.generators.splash_scene) at 10^4, 10^5 and 10^6
particles: build time and peak memory of the blob from a numpy array
(dataclass and kernel scene), and render time at 640x480, 16 spp.

Each size is built in a fresh Python process, so that its peak memory is its
own: the peak RSS growth of building the dataclass and the kernel scene,
over the RSS with the particle array already made, per source. The render
uses every core (the machine is named in the results; it may be shared).

    python -m benchmarks.particles [--sizes 10000,100000,1000000] [--spp 16,16,16] [--no-render]

--spp gives the samples per pixel of each size's render; where it is below
16 the table also states the 16-spp time scaled from it (render time is
linear in spp: every sample is an independent path), marked as scaled.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from datetime import date
from pathlib import Path

OUT = Path(__file__).parent / "results"
SIZES = (10_000, 100_000, 1_000_000)


def cpu_model() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        for line in out.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    import platform
    return platform.processor() or platform.machine()


def kernel_module() -> str:
    """The kernel module lt.build_info() reports running: its instruction set, kernel and SIMD."""
    import lentis as lt
    info = lt.build_info()
    return (f"{info.get('isa')} ({info.get('kernel')} kernel, vector extensions "
            f"{', '.join(info.get('vector_extensions') or []) or 'none'}; built: {', '.join(info.get('isas_built', []))})")


def _rss() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _peak() -> int:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmHWM")


def _reset_peak() -> None:
    with open("/proc/self/clear_refs", "w") as f:  # resets VmHWM to the current RSS (Linux >= 4.0)
        f.write("5")


def build_one(n: int, method: str, render: bool, spp: int, threads) -> dict:
    """Run in a child process: build (timed, peak memory) and optionally render."""
    import lentis as lt
    from lentis.generators import splash_blob, splash_particles, splash_scene
    from lentis.render import build_core_scene

    t0 = time.perf_counter()
    p = splash_particles(n, seed=0)
    t_gen = time.perf_counter() - t0
    _reset_peak()
    base = _rss()
    t0 = time.perf_counter()
    blob = splash_blob(n, method=method, particles=p)  # lt.Blob(centers=p, ...) and its radius rule
    scene = splash_scene(blob=blob)
    t_dataclass = time.perf_counter() - t0  # (the Blob and the Scene holding it)
    t1 = time.perf_counter()
    cs = build_core_scene(scene)
    t_kernel = time.perf_counter() - t1
    peak = _peak() - base
    row = {"particles": n, "method": method, "generate_s": t_gen, "dataclass_s": t_dataclass,
           "kernel_scene_s": t_kernel, "build_s": t_dataclass + t_kernel, "peak_bytes": peak,
           "peak_bytes_per_source": peak / n}
    del cs
    if render:
        t0 = time.perf_counter()
        img = lt.render(scene, spp=spp, seed=0, threads=threads)
        row["render_s"] = time.perf_counter() - t0
        row["spp"] = spp
        row["size"] = [scene.width, scene.height]
        if n == SIZES[0] or os.environ.get("LENTIS_BENCH_SAVE_IMAGE"):
            lt.write_image(OUT / f"particles_{n}.png", lt.tonemap(img))
    return row


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default=",".join(map(str, SIZES)))
    ap.add_argument("--spp", default="16", help="samples per pixel, one value or one per size")
    ap.add_argument("--method", default="zones")
    ap.add_argument("--no-render", action="store_true")
    ap.add_argument("--child", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        print(json.dumps(build_one(args.child, args.method, not args.no_render, int(args.spp), None)))
        return {}
    rows = []
    sizes = [int(x) for x in args.sizes.split(",")]
    spps = [int(x) for x in args.spp.split(",")]
    spps = spps * len(sizes) if len(spps) == 1 else spps
    for n, spp in zip(sizes, spps):
        cmd = [sys.executable, "-m", "benchmarks.particles", "--child", str(n), "--spp", str(spp),
               "--method", args.method] + (["--no-render"] if args.no_render else [])
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=Path(__file__).parent.parent)
        row = json.loads(out.stdout.strip().splitlines()[-1])
        rows.append(row)
        print(f"{n:8d} build {row['build_s']:.3f} s (dataclass {row['dataclass_s']:.3f}, kernel "
              f"{row['kernel_scene_s']:.3f}), peak {row['peak_bytes_per_source']:.0f} B/source"
              + (f", render {row['render_s']:.1f} s" if "render_s" in row else ""))
    record = {"date": date.today().isoformat(), "cpu": cpu_model(), "cores": os.cpu_count(),
              "module": kernel_module(), "method": args.method, "rows": rows}
    OUT.mkdir(exist_ok=True)
    (OUT / "particles.json").write_text(json.dumps(record, indent=2))
    for r in rows:
        if "render_s" in r:
            r["render_16spp_s"] = r["render_s"] * 16 / r["spp"]
    lines = [f"# The particle scene ({record['date']})", "",
             f"CPU: {record['cpu']}, {record['cores']} cores (shared with other work while measured); "
             f"kernel module {record['module']}. Splash of "
             "`lentis.generators.splash_particles`, "
             f"method {args.method}, sources of 1.2 particle spacings at threshold 4 (splash_blob). Build: `lt.Blob(centers=<array>)` plus the kernel scene, in a "
             "fresh process; peak: RSS growth over the process with the particle array made. "
             "Render: 640x480, all cores, at the spp given; the 16-spp column is that time times 16 / spp "
             "(scaled, not measured, where spp < 16).", "",
             "| particles | build (s) | dataclass (s) | kernel scene (s) | peak memory (MB) | bytes / source "
             "| render (s) | at spp | 16 spp (s) |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['particles']:,} | {r['build_s']:.3f} | {r['dataclass_s']:.3f} | {r['kernel_scene_s']:.3f} "
                     f"| {r['peak_bytes'] / 1e6:.1f} | {r['peak_bytes_per_source']:.0f} "
                     f"| {r.get('render_s', float('nan')):.1f} | {r.get('spp', '')} "
                     f"| {r.get('render_16spp_s', float('nan')):.1f}{'' if r.get('spp', 16) >= 16 else ' (scaled)'} |")
    (OUT / "particles.md").write_text("\n".join(lines) + "\n")
    return record


if __name__ == "__main__":
    main()
