"""Samples per second of this kernel against the kernel of an earlier commit,
both built and run in this one run (the speed targets of the wavefront work
are stated against commit 00db765, the last scalar-only kernel).

The earlier commit is checked out into a temporary git worktree and built
with pip into a temporary folder (no effect on the working tree or its
environment). Each kernel renders each scene from its own commit's scene file
(the scene format gained keys since), in its own Python process, alternating
old and new for `--rounds` rounds; the best time of each is kept. The CPU and
its vector extensions are recorded, and only ratios within the run are
reported. The earlier kernel computes in double only; this one renders each
scene in the precision its ``Scene(precision="auto")`` resolves to (float on
the bundled scenes; lentis.precision) unless ``--precision`` sets what "auto"
resolves to (LENTIS_PRECISION, this kernel only): the report names the
precision and module each scene ran in.

    python -m benchmarks.baseline [--commit 00db765] [--rounds 3] [--precision auto|float|double]

Writes ``benchmarks/results/baseline.md`` and ``baseline.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import sysconfig
import tempfile
from datetime import date
from pathlib import Path

from benchmarks.machine import describe, line

ROOT = Path(__file__).resolve().parent.parent
OUT = Path(__file__).parent / "results"
SCENES = ("codermind4", "dof", "glass")
SIZE, SPP = (320, 240), 16
#: the issue's target for codermind4: this kernel's samples/s over 00db765's,
#: on the AVX2 module (issue 27)
CODERMIND4_TARGET = 2.0
#: where codermind4's time goes, measured (perf record, the AVX2 float module
#: built with symbols, 1 thread, 320x240, 32 spp): why the target is missed
CODERMIND4_PROFILE = (
    "Profile of codermind4 in this kernel (perf with call graphs, AVX2 float module, packets of 8, "
    "1 thread, 320x240, 32 spp, AMD EPYC Zen 3, 2026-12-22, after the zone march's bound; shares of the "
    "render thread's samples): the glass blob is 60 %, of which the double march of the rays its bound "
    "passes 45 % (`Blob::intersect_zones` 36 %: the sources' shell crossings, their merge and the walk "
    "over the segments, for about 0.6 rays a sample, 89 % of them hits; the crossing into the double "
    "Blob with its bounding test 9 %), its hit fill with the true-field and zone normals 11 %, the "
    "bound in float that drops 55 % of the rays reaching it 4 %; the closest hits of the other objects "
    "in lanes and the fills 12 %; Perlin noise (bump, turbulence, marble) 9 %; the Sobol samples 4 %. "
    "The march of a hit ray is one ray at a time in double: reaching 2x needs it in lanes (the rays a "
    "packet sends to the blob in lockstep, each with its own crossings) or several times cheaper.")

# run in a fresh interpreter per kernel: prints samples/s at 1 and 2 threads
PROBE = r"""
import json, sys, time
import lentis as lt
scene = lt.load_scene(sys.argv[1]).replace(width=int(sys.argv[2]), height=int(sys.argv[3]))
spp = int(sys.argv[4])
out = {}
for threads in (1, 2):
    lt.Renderer(scene, threads=threads).step(1)  # warm up
    r = lt.Renderer(scene, threads=threads)
    t0 = time.perf_counter(); r.step(spp); dt = time.perf_counter() - t0
    out[threads] = scene.width * scene.height * spp / dt
core = getattr(r, "_core", None)
# kernels from before the precision knob have no Renderer.precision: they compute in double only
print(json.dumps({"rates": out, "module": lt.__file__, "precision": getattr(r, "precision", "double"),
                  "kernel_module": type(core).__module__ if core is not None else None}))
"""


def build_commit(commit: str, work: Path) -> tuple[Path, Path]:
    """The commit's source tree and a folder its lentis package is installed into."""
    src, site = work / "src", work / "site"
    subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(src), commit],
                   check=True, capture_output=True)
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation",
                    "--target", str(site), str(src)], check=True)
    return src, site


def probe(python_path: str | None, scene_file: Path, precision: str = "auto") -> tuple[dict, dict]:
    """Samples/s at 1 and 2 threads of the lentis in `python_path` (None: this
    environment's, with LENTIS_PRECISION=`precision`), and which precision and
    kernel module it rendered in. The earlier kernel runs with `-S` and the
    environment's site directories on PYTHONPATH: an editable install's import
    hook (a .pth file) would otherwise shadow PYTHONPATH and run this kernel twice."""
    env, flags = dict(os.environ), []
    env.pop("LENTIS_PRECISION", None)
    if python_path:
        sites = {sysconfig.get_paths()[k] for k in ("purelib", "platlib")}
        env["PYTHONPATH"] = os.pathsep.join([python_path, *sorted(sites)])
        flags = ["-S"]
    elif precision != "auto":
        env["LENTIS_PRECISION"] = precision
    res = subprocess.run([sys.executable, *flags, "-c", PROBE, str(scene_file), str(SIZE[0]), str(SIZE[1]),
                          str(SPP)], env=env, check=True, capture_output=True, text=True, cwd=tempfile.gettempdir())
    out = json.loads(res.stdout.strip().splitlines()[-1])
    ran = Path(out["module"]).resolve()
    if python_path and not ran.is_relative_to(Path(python_path).resolve()):
        raise RuntimeError(f"the earlier kernel's probe imported {ran}, not the lentis in {python_path}")
    return ({int(k): v for k, v in out["rates"].items()},
            {"precision": out.get("precision", "double"), "kernel_module": out.get("kernel_module")})


def measure(commit: str, rounds: int, precision: str) -> tuple[dict, dict]:
    """Best samples/s by (scene, old/new, threads), and the precision and module
    each kernel rendered each scene in."""
    best: dict = {}
    ran: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        src, site = build_commit(commit, Path(tmp))
        try:
            for _ in range(rounds):
                for name in SCENES:
                    for which, path, scene_dir in (("old", str(site), src), ("new", None, ROOT)):
                        rate, info = probe(path, scene_dir / "scenes" / f"{name}.toml", precision)
                        ran[name, which] = info
                        for threads, r in rate.items():
                            key = (name, which, threads)
                            best[key] = max(best.get(key, 0.0), r)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(src)], capture_output=True)
    return best, ran


def main(commit: str, rounds: int, precision: str = "auto") -> dict:
    best, ran = measure(commit, rounds, precision)
    rows = [{"scene": n, "threads": t, "old": best[(n, "old", t)], "new": best[(n, "new", t)],
             "ratio": best[(n, "new", t)] / best[(n, "old", t)], "old_precision": ran[n, "old"]["precision"],
             "new_precision": ran[n, "new"]["precision"], "new_module": ran[n, "new"]["kernel_module"]}
            for n in SCENES for t in (1, 2)]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    record = {"date": date.today().isoformat(), "commit": commit, "cpu": describe(),
              "size": SIZE, "spp": SPP, "rounds": rounds, "load_after": load, "precision_option": precision,
              "rows": rows}
    OUT.mkdir(exist_ok=True)
    (OUT / "baseline.json").write_text(json.dumps(record, indent=2))
    cpu = record["cpu"]
    how = ('as "auto" resolves each scene' if precision == "auto"
           else f'with "auto" set to {precision} (LENTIS_PRECISION={precision})')
    lines = [f"# This kernel against commit {commit} ({record['date']})", "",
             f"{line(cpu)}. "
             f"{SIZE[0]}x{SIZE[1]}, {SPP} spp, best of {rounds} alternating rounds, each kernel on its own "
             f"commit's scene file; load average after the run {load:.2f}. "
             f"`python -m benchmarks.baseline" + (f" --precision {precision}" if precision != "auto" else "")
             + "`.", "",
             f"Precision: the old kernel computes in double only; the new one ran {how}: "
             + ", ".join(f"{n} in {ran[n, 'new']['precision']} (`{ran[n, 'new']['kernel_module']}`)" for n in SCENES)
             + ". A ratio therefore includes the gain of float where the new kernel ran in float.", "",
             "| scene | threads | M samples/s, old (double) | M samples/s, new | new precision | new / old |",
             "|---|---:|---:|---:|---|---:|"]
    for r in rows:
        lines.append(f"| {r['scene']} | {r['threads']} | {r['old'] / 1e6:.3f} | {r['new'] / 1e6:.3f} | "
                     f"{r['new_precision']} | {r['ratio']:.2f} |")
    cm4 = next((r for r in rows if r["scene"] == "codermind4" and r["threads"] == 2), None)
    if cm4 is not None and cm4["ratio"] < CODERMIND4_TARGET:
        lines += ["", f"## Why the codermind4 target ({CODERMIND4_TARGET:g}x) is missed", "",
                  f"With 2 threads this kernel is {cm4['ratio']:.2f}x 00db765 on codermind4, "
                  f"{CODERMIND4_TARGET / cm4['ratio']:.1f}x short of the target. " + CODERMIND4_PROFILE]
    (OUT / "baseline.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return record


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--commit", default="00db765", help="the earlier kernel (default 00db765)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--precision", choices=("auto", "float", "double"), default="auto",
                    help='what Scene(precision="auto") resolves to in this kernel (LENTIS_PRECISION); '
                         'default: the rule of lentis.precision')
    a = ap.parse_args()
    main(a.commit, a.rounds, a.precision)
