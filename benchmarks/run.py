"""Run every benchmark and write benchmarks/REPORT.md with its plots.

    python benchmarks/run.py            # run everything (about 20-30 minutes on 2 cores)
    python benchmarks/run.py --reuse    # only rebuild the report from results/*.json

Each part writes its own JSON record under benchmarks/results/; references
are rendered once and cached under benchmarks/cache/ (git-ignored).
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import re
import subprocess
import sys
from datetime import datetime, timezone
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results"
sys.path.insert(0, str(ROOT))

from benchmarks.machine import line  # noqa: E402

PARTS = ("convergence", "throughput", "blob_scaling", "depth_bias", "mitsuba_compare", "denoise", "isa", "precision")


def run_parts(parts) -> None:
    for name in parts:
        try:
            mod = importlib.import_module(f"benchmarks.{name}")
        except ImportError as e:
            print(f"[skip] {name}: {e}")
            continue
        print(f"== {name}")
        mod.main()


def load(name: str):
    p = RESULTS / f"{name}.json"
    return json.loads(p.read_text()) if p.exists() else None


def plots(conv, thr, blob) -> list[str]:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    made = []
    if conv:
        fig, axes = plt.subplots(1, len(conv["scenes"]), figsize=(5 * len(conv["scenes"]), 3.8))
        for ax, (name, sc) in zip(list(axes), conv["scenes"].items()):
            for sampler, marker in (("sobol", "o"), ("random", "s")):
                rows = [r for r in sc["uniform"] if r["sampler"] == sampler]
                ax.loglog([r["wall_s"] for r in rows], [r["rmse_corr"] for r in rows], marker=marker,
                          label=f"{sampler} (RMSE ~ spp^{sc['slopes'][sampler]['corr']:.2f})")
                for r in rows:
                    ax.annotate(f"{r['spp']}", (r["wall_s"], r["rmse_corr"]), fontsize=7,
                                textcoords="offset points", xytext=(3, 3))
            if name == "codermind4" and conv.get("adaptive"):
                ad = conv["adaptive"]["rows"]
                ax.loglog([r["wall_s"] for r in ad], [r["rmse_corr"] for r in ad], marker="^",
                          label="adaptive (sobol)")
            ax.set_title(f"{name} {sc['width']}x{sc['height']}")
            ax.set_xlabel("wall time (s)")
            ax.set_ylabel("RMSE vs reference")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        fig.tight_layout()
        fig.savefig(RESULTS / "error_vs_time.png", dpi=110)
        made.append("error_vs_time.png")
    if blob:
        from benchmarks.blob_scaling import plot as plot_blob_scaling  # the part draws its own figure
        plot_blob_scaling(blob["rows"])
        made.append("blob_scaling.png")
    if thr:
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
        z = [r for r in thr["zones"] if r["zones"] != "exact"]
        axes[0].loglog([r["seconds"] for r in z], [max(r["rmse_vs_exact"], 1e-6) for r in z], marker="o")
        for r in z:
            axes[0].annotate(f"{r['zones']} zones", (r["seconds"], r["rmse_vs_exact"]), fontsize=7,
                             textcoords="offset points", xytext=(3, 3))
        ex = next(r for r in thr["zones"] if r["zones"] == "exact")
        axes[0].axvline(ex["seconds"], color="k", ls=":", label=f"exact: {ex['seconds']:.1f} s")
        axes[0].set_xlabel("render time (s)")
        axes[0].set_ylabel("image RMSE vs exact blob")
        axes[0].set_title(f"blobs: zones knob ({thr['zones_spp']} spp)")
        axes[0].legend(fontsize=8)
        axes[0].grid(True, which="both", alpha=0.3)
        px = [r["width"] * r["height"] for r in thr["image_size"]]
        axes[1].loglog(px, [r["seconds"] for r in thr["image_size"]], marker="o", label="image size (4 spp)")
        axes[1].set_xlabel("pixels")
        axes[1].set_ylabel("seconds")
        axes[1].grid(True, which="both", alpha=0.3)
        axes[1].set_title("codermind4: time vs image size")
        fig.tight_layout()
        fig.savefig(RESULTS / "knobs.png", dpi=110)
        made.append("knobs.png")
    return made


def time_to_error(rows, target):
    """Interpolated (log-log) wall time at which RMSE reaches `target`."""
    import math
    rows = sorted(rows, key=lambda r: r["wall_s"])
    for a, b in zip(rows, rows[1:]):
        if a["rmse_corr"] >= target >= b["rmse_corr"] and a["rmse_corr"] > b["rmse_corr"]:
            f = (math.log(a["rmse_corr"]) - math.log(target)) / (math.log(a["rmse_corr"]) - math.log(b["rmse_corr"]))
            return math.exp(math.log(a["wall_s"]) + f * (math.log(b["wall_s"]) - math.log(a["wall_s"])))
    return None


def measured_on(rec: dict) -> str:
    """The CPU a part's record names (benchmarks/machine.py), or that it names none."""
    machine = rec.get("machine")
    m = rec.get("cpu") or (machine.get("cpu") if isinstance(machine, dict) else None)
    if isinstance(m, dict) and "model" in m:
        return line(m)
    if isinstance(m, str) and m:          # older records: the model name and /proc/cpuinfo's flags
        return f"CPU: {m} ({', '.join(rec.get('cpu_vector_flags') or []) or 'extensions not recorded'})"
    return "CPU not recorded in this part"


def report() -> None:
    conv, thr, blob = load("convergence"), load("throughput"), load("blob_scaling")
    made = plots(conv, thr, blob)
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    L = ["# lentis benchmark report", "",
         f"Generated {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')} by `python benchmarks/run.py` "
         f"at commit {rev or '?'}, on {line()}, Python {platform.python_version()}. Each part below names "
         "the CPU it was measured on (the parts may come from different runs and machines). Other processes "
         "may have shared the cores: each part records the load average, and ratios are always taken within "
         "one run.", ""]
    if conv:
        L += ["## Error against a converged reference versus time", "",
              f"Measured {conv['date']} ({measured_on(conv)}). References: mean of two independent high-spp renders; `RMSE corr` subtracts "
              "the reference's own error in quadrature.", "", "![error vs time](results/error_vs_time.png)", ""]
        L += ["| scene | sampler | spp | RMSE | relative error | wall s | M samples/s |", "|---|---|---:|---:|---:|---:|---:|"]
        for name, sc in conv["scenes"].items():
            for r in sc["uniform"]:
                L.append(f"| {name} | {r['sampler']} | {r['spp']} | {r['rmse_corr']:.2e} | {r['relative_error_corr']:.4f} "
                         f"| {r['wall_s']:.2f} | {r['samples_per_second'] / 1e6:.2f} |")
        L += ["", "Time to reach a target relative error (interpolated in log-log):", "",
              "| scene | target rel. error | sobol s | random s |", "|---|---:|---:|---:|"]
        for name, sc in conv["scenes"].items():
            mean = sc["reference"]["mean"]
            for rel in (0.02, 0.01):
                t = {s: time_to_error([r for r in sc["uniform"] if r["sampler"] == s], rel * mean)
                     for s in ("sobol", "random")}
                fmt = lambda x: f"{x:.2f}" if x else "beyond range"
                L.append(f"| {name} | {rel} | {fmt(t['sobol'])} | {fmt(t['random'])} |")
        if conv.get("adaptive"):
            L += ["", "Adaptive sampling on codermind4 (Sobol, per-pixel error estimate from the even/all sample means):", "",
                  "| tolerance | mean spp | RMSE | uniform spp for same RMSE | sample saving | time saving |",
                  "|---:|---:|---:|---:|---:|---:|"]
            for r in conv["adaptive"]["rows"]:
                L.append(f"| {r['tolerance']} | {r['mean_spp']:.1f} | {r['rmse_corr']:.2e} | {r['uniform_equivalent_spp']:.0f} "
                         f"| {r['sample_saving']:.2f}x | {r['time_saving']:.2f}x |")
            L += ["", "The time saving is smaller than the sample saving because the pixels that keep sampling are "
                  "the expensive ones (glass, depth-of-field edges)."]
        L.append("")
    if thr:
        L += ["## Throughput and scaling", "", f"Measured {thr['date']} ({measured_on(thr)}).", "",
              "| scene | threads | M samples/s | load |", "|---|---:|---:|---:|"]
        for r in thr["scenes"]:
            L.append(f"| {r['scene']} | {r['threads']} | {r['samples_per_second'] / 1e6:.3f} | {r['load']:.1f} |")
        L += ["", "2 threads / 1 thread: " + ", ".join(f"{k} {v:.2f}x" for k, v in thr["thread_scaling"].items()), ""]
        if max(r["load"] for r in thr["scenes"]) > 1.5 and min(thr["thread_scaling"].values()) < 1.8:
            L += ["The load average above shows other work holding a core during this part, which caps the "
                  "2-thread figure; the Mitsuba comparison below, measured with both cores free, has lentis "
                  "at 1.98-1.99x with 2 threads.", ""]
        L += [
              "![knobs](results/knobs.png)", "",
              "| zones | render s | image RMSE vs exact |", "|---|---:|---:|"]
        for r in thr["zones"]:
            L.append(f"| {r['zones']} | {r['seconds']:.2f} | {r['rmse_vs_exact']:.4f} |")
        L += ["", "| image | seconds (4 spp, 2 threads) |", "|---|---:|"]
        for r in thr["image_size"]:
            L.append(f"| {r['width']}x{r['height']} | {r['seconds']:.2f} |")
        L += ["", "| spp | seconds |", "|---:|---:|"]
        for r in thr["spp"]:
            L.append(f"| {r['spp']} | {r['seconds']:.2f} |")
        L.append("")
    if blob:
        L += ["## Blob cost versus number of sources", "", f"Measured {blob['date']} ({measured_on(blob)}), one thread.", "",
              "![blob scaling](results/blob_scaling.png)", "",
              "| sources | method | us / ray | x (1 source) | hit fraction |", "|---:|---|---:|---:|---:|"]
        for r in blob["rows"]:
            L.append(f"| {r['sources']} | {r['method']} | {r['us_per_ray']:.2f} | {r['relative_to_1']:.1f} | {r['hit_fraction']:.2f} |")
        L.append("")
    for name, title in (("depth_bias", "Bias of the path-depth cap"), ("baseline", "This kernel against commit 00db765"),
                        ("mitsuba", "Mitsuba 3 comparison"), ("denoise", "Denoising"),
                        ("isa", "Kernel modules per instruction set"),
                        ("precision", "Precision: lentis in float against lentis in double")):
        md = RESULTS / f"{name}.md"
        if md.exists():
            text = md.read_text().strip().splitlines()
            if text and text[0].startswith("#"):
                text = text[1:]
            # images beside the part's .md are under results/ from the report
            text = [re.sub(r"\]\((?!results/|https?:)([^)]+\.png)\)", r"](results/\1)", t) for t in text]
            L += [f"## {title}", ""] + text + [""]
    (HERE / "REPORT.md").write_text("\n".join(L) + "\n")
    print(f"wrote {HERE / 'REPORT.md'} and {', '.join(made)}")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reuse", action="store_true", help="only rebuild the report from existing results")
    ap.add_argument("--parts", nargs="*", default=list(PARTS), help=f"subset of {PARTS}")
    args = ap.parse_args()
    if not args.reuse:
        run_parts(args.parts)
    report()
