"""Error versus samples (and time) for the two samplers, and what adaptive sampling saves.

For the depth-of-field scene and the tutorial's page-4 scene, at a reduced
size, a converged reference is rendered once and cached under
``benchmarks/cache/`` (keyed by the scene file, the size, the reference spp
and the compiled kernel, so a rebuilt kernel or an edited scene gets a new
one). The reference is the mean of two independent half-references (sobol,
different seeds); half their RMSE difference estimates the reference's own
error, which is subtracted in quadrature (``rmse_corr``) since the test
renders use other seeds and so have independent errors.

Then, for spp in 4, 16, 64, 256 and both samplers: RMSE against the
reference, relative error (RMSE / mean of the reference), wall time and
samples per second, and the least-squares slope of log RMSE versus log spp
(-0.5 is plain Monte Carlo). Finally, adaptive sampling (``Renderer.adapt``)
on codermind4 for several tolerances: total samples, RMSE, and the uniform
(sobol) spp that reaches the same RMSE, interpolated in log-log on the
uniform curve (which is extended to 1024 spp for this), giving the sample
saving ratio.

    python -m benchmarks.convergence            # from the repository root
    python -m benchmarks.convergence --quick    # smaller, for a smoke test (output in the cache)

Writes ``benchmarks/results/convergence.json`` and ``convergence.md``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import platform
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import lentis as lt

from benchmarks.machine import describe

ROOT = Path(__file__).resolve().parent.parent
CACHE = ROOT / "benchmarks" / "cache"
OUT = ROOT / "benchmarks" / "results"

SPPS = (4, 16, 64, 256)
EXTRA_UNIFORM = (512, 1024)          # codermind4, sobol: the range adaptive results fall in
SAMPLERS = ("sobol", "random")
TOLERANCES = (0.4, 0.2, 0.1, 0.05, 0.025)
ADAPT_MAX_SPP = 1024
ADAPT_MIN_SPP = 16
SEED = 1                             # the measured renders
REF_SEEDS = (10001, 10002)           # the two half-references
THREADS = None                       # None: every available core


def _nproc() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _load() -> list[float] | None:
    """1, 5 and 15 minute load averages: other work on the machine slows the timings."""
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _kernel_digest() -> str:
    h = hashlib.sha256()
    h.update(Path(lt._core.__file__).read_bytes())
    return h.hexdigest()[:12]


def rmse(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - b) ** 2)))


def reference(name: str, scene: lt.Scene, spp: int, *, kernel: str, log=print) -> tuple[np.ndarray, float, dict]:
    """(reference image, estimate of its RMSE, info), cached."""
    text = (ROOT / "scenes" / f"{name}.toml").read_bytes()
    key = hashlib.sha256(b"|".join([text, f"{scene.width}x{scene.height}|{spp}|{REF_SEEDS}".encode(),
                                    kernel.encode()])).hexdigest()[:16]
    path = CACHE / f"{name}_{scene.width}x{scene.height}_{spp}spp_{key}.npz"
    info = {"spp": spp, "seeds": list(REF_SEEDS), "cache": str(path.relative_to(ROOT)), "cached": path.exists()}
    if path.exists():
        with np.load(path) as z:
            a, b = z["a"], z["b"]
            info["seconds"] = float(z["seconds"]) if "seconds" in z.files else None
        log(f"  reference {name}: cached {path.name}")
    else:
        log(f"  reference {name}: rendering {scene.width}x{scene.height} at 2 x {spp // 2} spp ...")
        t0 = time.perf_counter()
        a = lt.render(scene, spp=spp // 2, seed=REF_SEEDS[0], threads=THREADS)
        b = lt.render(scene, spp=spp // 2, seed=REF_SEEDS[1], threads=THREADS)
        seconds = time.perf_counter() - t0
        info["seconds"] = seconds
        CACHE.mkdir(parents=True, exist_ok=True)
        # references of an older kernel or scene file for the same size and spp are stale
        for old in CACHE.glob(f"{name}_{scene.width}x{scene.height}_{spp}spp_*.npz"):
            old.unlink()
        np.savez_compressed(path, a=a, b=b, seconds=seconds)
        log(f"    {seconds:.1f} s")
    a64, b64 = a.astype(np.float64), b.astype(np.float64)
    ref = 0.5 * (a64 + b64)
    # (a - b) / 2 has the variance of the mean's error
    noise = rmse(a64, b64) / 2
    info["rmse_estimate"] = noise
    info["mean"] = float(ref.mean())
    return ref, noise, info


def corrected(e: float, noise: float) -> float:
    return math.sqrt(max(e * e - noise * noise, 0.0))


def slope(spps, errs) -> float:
    x, y = np.log(np.asarray(spps, float)), np.log(np.asarray(errs, float))
    return float(np.polyfit(x, y, 1)[0])


def uniform_equivalent(curve: list[tuple[int, float]], target: float) -> tuple[float | None, str]:
    """spp at which the uniform curve (spp, rmse), decreasing, reaches `target`,
    by linear interpolation in log-log; extrapolated by the end slope (and
    flagged) outside the measured range."""
    pts = sorted(curve)
    xs = np.log([p[0] for p in pts])
    ys = np.log([max(p[1], 1e-300) for p in pts])
    t = math.log(target)
    for i in range(len(pts) - 1):
        if ys[i] >= t >= ys[i + 1]:
            f = (t - ys[i]) / (ys[i + 1] - ys[i]) if ys[i + 1] != ys[i] else 0.0
            return float(math.exp(xs[i] + f * (xs[i + 1] - xs[i]))), "interpolated"
    i = 0 if t > ys[0] else len(pts) - 2
    s = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
    if s >= 0:
        return None, "not reached"
    return float(math.exp(xs[i] + (t - ys[i]) / s)), "extrapolated"


def uniform_sweep(name: str, scene: lt.Scene, ref: np.ndarray, noise: float, spps, samplers, log=print) -> list[dict]:
    rows = []
    npix = scene.width * scene.height
    mean = float(ref.mean())
    for sampler in samplers:
        for spp in spps:
            t0 = time.perf_counter()
            img, stats = lt.render(scene, spp=spp, seed=SEED, threads=THREADS, sampler=sampler,
                                   return_stats=True)
            wall = time.perf_counter() - t0
            e = rmse(img, ref)
            row = {"scene": name, "sampler": sampler, "spp": spp, "rmse": e, "rmse_corr": corrected(e, noise),
                   "relative_error": e / mean, "relative_error_corr": corrected(e, noise) / mean,
                   "wall_s": wall, "kernel_s": float(stats["seconds"]),
                   "samples_per_second": spp * npix / wall, "kernel_samples_per_second": float(stats["samples_per_second"]),
                   "near_reference_noise": e < 2 * noise}
            rows.append(row)
            log(f"  {name:10s} {sampler:6s} {spp:5d} spp  rmse {e:.3e} (corr {row['rmse_corr']:.3e})  "
                f"rel {row['relative_error']:.4f}  {wall:6.2f} s  {row['samples_per_second'] / 1e6:5.2f} Ms/s")
    return rows


def adaptive_sweep(scene: lt.Scene, ref: np.ndarray, noise: float, uniform_rows: list[dict], log=print) -> list[dict]:
    npix = scene.width * scene.height
    curve = [(r["spp"], r["rmse_corr"]) for r in uniform_rows if r["sampler"] == "sobol"]
    walls = {r["spp"]: r["wall_s"] for r in uniform_rows if r["sampler"] == "sobol"}
    rows = []
    for tol in TOLERANCES:
        t0 = time.perf_counter()
        r = lt.Renderer(scene, seed=SEED, threads=THREADS).adapt(tol, ADAPT_MAX_SPP, min_spp=ADAPT_MIN_SPP)
        wall = time.perf_counter() - t0
        total = int(r.pixel_spp.sum())
        e = rmse(r.image, ref)
        ec = corrected(e, noise)
        equiv, how = uniform_equivalent(curve, ec) if ec > 0 else (None, "below reference noise")
        # uniform wall time at the equivalent spp, interpolated in log-log like the error
        equiv_wall = None
        if equiv is not None:
            ws = sorted(walls.items())
            equiv_wall = float(np.exp(np.interp(math.log(equiv), np.log([w[0] for w in ws]),
                                                np.log([w[1] for w in ws]))))
        row = {"tolerance": tol, "max_spp": ADAPT_MAX_SPP, "min_spp": ADAPT_MIN_SPP,
               "total_samples": total, "mean_spp": total / npix,
               "share_at_min": float((r.pixel_spp == ADAPT_MIN_SPP).mean()),
               "share_at_max": float((r.pixel_spp == ADAPT_MAX_SPP).mean()),
               "rmse": e, "rmse_corr": ec, "relative_error": e / float(ref.mean()),
               "uniform_equivalent_spp": equiv, "equivalent_how": how,
               "sample_saving": (equiv / (total / npix)) if equiv else None,
               "wall_s": wall, "uniform_equivalent_wall_s": equiv_wall,
               "time_saving": (equiv_wall / wall) if equiv_wall else None}
        rows.append(row)
        eq = f"{equiv:7.1f} ({how})" if equiv else how
        log(f"  tol {tol:<6} mean spp {total / npix:7.1f}  rmse {e:.3e} (corr {ec:.3e})  uniform equiv {eq}  "
            f"saving {row['sample_saving'] or float('nan'):.2f}x  {wall:.2f} s")
    return rows


def _fmt(x, spec=".3e"):
    return "-" if x is None else format(x, spec)


def markdown(record: dict) -> str:
    m = record["machine"]
    lines = [f"# Convergence: error versus samples, samplers and adaptive sampling", "",
             f"{record['date']}, `uname -m` = {m['uname_m']}, nproc = {m['nproc']}, threads = {m['threads']}, "
             f"lentis {record['lentis']}, kernel {record['kernel']}; total run {record['run_seconds']:.0f} s; "
             f"load average (1, 5, 15 min) {m.get('load_average_start')} at the start, "
             f"{m.get('load_average_end')} at the end (timings are slower when it exceeds the core count).", "",
             "RMSE over all pixels and channels of linear radiance against the reference; `corr` subtracts the "
             "reference's own estimated error in quadrature; relative error = RMSE / mean of the reference. "
             "Wall time includes the Python side; samples/s = spp x pixels / wall time.", "",
             "## References", "",
             "| scene | size | spp | mean | own RMSE (est.) | render s |", "|---|---|---:|---:|---:|---:|"]
    for name, s in record["scenes"].items():
        ref = s["reference"]
        lines.append(f"| {name} | {s['width']}x{s['height']} | {ref['spp']} | {ref['mean']:.4f} | "
                     f"{ref['rmse_estimate']:.2e} | {_fmt(ref.get('seconds'), '.1f')} |")
    for name, s in record["scenes"].items():
        lines += ["", f"## Uniform sampling: {name} ({s['width']}x{s['height']})", "",
                  "| sampler | spp | RMSE | RMSE corr | rel. error | wall s | Msamples/s |",
                  "|---|---:|---:|---:|---:|---:|---:|"]
        for r in s["uniform"]:
            flag = " *" if r["near_reference_noise"] else ""
            lines.append(f"| {r['sampler']} | {r['spp']} | {r['rmse']:.3e} | {r['rmse_corr']:.3e}{flag} | "
                         f"{r['relative_error']:.4f} | {r['wall_s']:.2f} | {r['samples_per_second'] / 1e6:.2f} |")
    lines += ["", "## Log-log slope of RMSE versus spp (4 to 256)", "",
              "| scene | sampler | slope | slope (corr) |", "|---|---|---:|---:|"]
    for name, s in record["scenes"].items():
        for sampler, sl in s["slopes"].items():
            lines.append(f"| {name} | {sampler} | {sl['raw']:.3f} | {sl['corr']:.3f} |")
    ad = record["adaptive"]
    lines += ["", f"## Adaptive sampling: codermind4 ({ad['width']}x{ad['height']}, sobol, "
                  f"min_spp {ADAPT_MIN_SPP}, max_spp {ADAPT_MAX_SPP})", "",
              "Uniform equivalent: the uniform sobol spp with the same corrected RMSE (log-log interpolation over "
              "4 to 1024 spp); saving = that spp / the adaptive mean spp; time saving likewise with wall times.", "",
              "| tolerance | mean spp | at min / max | total samples | RMSE | RMSE corr | uniform equiv. spp | "
              "sample saving | wall s | time saving |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in ad["rows"]:
        eq = _fmt(r["uniform_equivalent_spp"], ".1f") + ("" if r["equivalent_how"] == "interpolated"
                                                         else f" ({r['equivalent_how']})")
        lines.append(f"| {r['tolerance']} | {r['mean_spp']:.1f} | {r['share_at_min']:.0%} / {r['share_at_max']:.0%} | "
                     f"{r['total_samples']:,} | {r['rmse']:.3e} | {r['rmse_corr']:.3e} | {eq} | "
                     f"{_fmt(r['sample_saving'], '.2f')}x | {r['wall_s']:.2f} | {_fmt(r['time_saving'], '.2f')}x |")
    if any(r["near_reference_noise"] for s in record["scenes"].values() for r in s["uniform"]):
        lines += ["", "\\* RMSE below twice the reference's own error: the corrected value is uncertain."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small images and reference, for a smoke test")
    ap.add_argument("--ref-spp", type=int, default=None, help="reference spp (default 4096; quick 512)")
    ap.add_argument("--threads", type=int, default=None)
    args = ap.parse_args(argv)
    t_start = time.perf_counter()
    sizes = {"dof": (192, 108), "codermind4": (160, 120)}
    if args.quick:
        sizes = {"dof": (64, 36), "codermind4": (40, 30)}
    ref_spp = args.ref_spp or (512 if args.quick else 4096)
    kernel = _kernel_digest()
    global THREADS
    THREADS = args.threads
    record = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "machine": {"uname_m": platform.machine(), "nproc": _nproc(), "threads": args.threads or _nproc(),
                          "processor": platform.processor(), "python": sys.version.split()[0],
                          "load_average_start": _load(), "cpu": describe()},
              "lentis": lt.__version__, "kernel": kernel, "quick": args.quick, "scenes": {}}
    for name, (w, h) in sizes.items():
        print(f"{name} at {w}x{h}")
        scene = lt.load_scene(ROOT / "scenes" / f"{name}.toml").replace(width=w, height=h)
        ref, noise, info = reference(name, scene, ref_spp, kernel=kernel)
        print(f"  reference own RMSE ~ {noise:.2e}, mean {info['mean']:.4f}")
        rows = uniform_sweep(name, scene, ref, noise, SPPS, SAMPLERS)
        slopes = {s: {"raw": slope(SPPS, [r["rmse"] for r in rows if r["sampler"] == s]),
                      "corr": slope(SPPS, [r["rmse_corr"] for r in rows if r["sampler"] == s])} for s in SAMPLERS}
        for s, sl in slopes.items():
            print(f"  slope {s}: {sl['raw']:.3f} (corrected {sl['corr']:.3f})")
        record["scenes"][name] = {"width": w, "height": h, "reference": info, "uniform": rows, "slopes": slopes}
        if name == "codermind4":
            extra = uniform_sweep(name, scene, ref, noise, EXTRA_UNIFORM, ("sobol",))
            print("adaptive sampling, codermind4")
            adaptive = adaptive_sweep(scene, ref, noise, rows + extra)
            record["adaptive"] = {"width": w, "height": h, "uniform_extra": extra, "rows": adaptive}
    record["run_seconds"] = time.perf_counter() - t_start
    record["machine"]["load_average_end"] = _load()
    # a smoke test's numbers are not results: they go to the (git-ignored) cache
    out = CACHE / "quick" if args.quick else OUT
    out.mkdir(parents=True, exist_ok=True)
    (out / "convergence.json").write_text(json.dumps(record, indent=2) + "\n")
    (out / "convergence.md").write_text(markdown(record))
    print(f"wrote {out / 'convergence.json'} and convergence.md ({record['run_seconds']:.0f} s)")
    return record


if __name__ == "__main__":
    main()
