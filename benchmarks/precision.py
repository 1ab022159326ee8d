"""lentis in float against lentis in double: speed, agreement and error.

The kernel is built in two precisions (lentis._native): ``_core``,
``_core_avx2`` and ``_core_avx512`` compute in double, the reference; their
``_f32`` builds in float, the fast path (twice the lanes a vector). ``Scene(precision="auto")`` picks float unless the scene's scale
needs double (lentis.precision). Here each scene (the Mitsuba comparison's A
and A2, and scenes/codermind4, dof, glass, blobs) renders in both, forced with
``scene.replace(precision=...)``:

* **speed**: samples/s in float and in double, with 2 threads and with 1, in
  interleaved rounds (the scenes interleave, and the order of the two
  precisions alternates every round); the ratio float / double of each round
  and its median.
* **agreement** ("within noise"): each precision at N spp with two independent
  seeds (double 1, 2; float 3, 4); the difference of the float and double means
  is compared with the noise predicted from each side's seed-to-seed
  difference, with the Mitsuba comparison's statistic (``agreement_stats`` of
  benchmarks/mitsuba_compare.py): the bias (mean difference) and its standard
  error, ``rms_ratio`` (RMS difference over its noise prediction: 1 = pure
  noise), the worst 8x8-block ratio. Verdict "agrees": |bias| < 4 standard
  errors and rms_ratio < 1.2. Two controls beside it: double against double
  (double also at the float's seeds 3, 4: the statistic's own scatter on the
  scene), and float against double at the same seeds (their mean difference
  and how far apart the images are, against one render's noise).
* **error**: RMSE against a converged double reference (two independent
  halves; its own error subtracted in quadrature) at a few spp, float and
  double at the same seed (the same Sobol points, so their ratio isolates the
  arithmetic: 1 = float no noisier), and the RMS of their difference; the
  spp to a common target RMSE (double's at the largest spp; float's from its
  RMSE there and the log-log slope of double's curve) and the time to it =
  spp x pixels / median samples/s of the speed rounds (2 threads): time to
  equal error, double over float, which is the speed ratio when the errors at
  equal spp are equal.

    python -m benchmarks.precision            # about 5 minutes on 2 free cores
    python -m benchmarks.precision --quick    # seconds; output to a temp dir

Writes ``benchmarks/results/precision.json`` and ``precision.md``; the
references are cached in the temp dir (lentis-precision-cache), keyed by the
double module's digest and the scene.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import tempfile
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Optional

import numpy as np

import lentis as lt
from lentis import precision as lt_precision

from benchmarks.mitsuba_compare import (PASS_RATIO, PASS_Z, _f, agreement_stats, corrected, cpu_info,
                                        kernel_module, lentis_scene, load, loglog_slope, nproc,
                                        reference_render, render_lentis, rmse)

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results"
SCENES = ("A", "A2", "codermind4", "dof", "glass", "blobs")
PRECISIONS = ("float", "double")
THREADS = (2, 1)
AGREE_SEEDS = {"double": (1, 2), "float": (3, 4)}   # four independent renders
CURVE_SEED = 5                                     # the same for both precisions (paired)
NOMINAL_SLOPE = -0.5                               # RMSE ~ spp^-0.5 where a curve gives no slope

FULL = dict(size=(320, 240), speed_spp=16, rounds=3, agree_spp=64, curve_spps=(4, 16, 64), ref_spp=512)
QUICK = dict(size=(48, 36), speed_spp=4, rounds=2, agree_spp=16, curve_spps=(4, 16), ref_spp=128)


def scenes(size: tuple[int, int]) -> tuple[dict[str, lt.Scene], dict[str, str]]:
    """The benchmark's scenes at ``size``, as "auto" leaves them, that float
    renders; and the others with the reason (lentis.precision.float_unable:
    none of these; blobs render in both, their marches in double)."""
    W, H = size
    out = {n: lentis_scene(n, W, H) for n in ("A", "A2")}
    for n in SCENES[2:]:
        out[n] = lt.load_scene(ROOT / "scenes" / f"{n}.toml").replace(width=W, height=H)
    double_only = {n: lt_precision.float_unable(sc) for n, sc in out.items() if lt_precision.float_unable(sc)}
    return {n: sc for n, sc in out.items() if n not in double_only}, double_only


def kernels(scs: dict[str, lt.Scene]) -> dict:
    """Per scene: what "auto" resolves to and why, and per precision the module
    and tracer that render it (a 1-spp render each, which also warms them up)."""
    out = {}
    for name, sc in scs.items():
        row: dict[str, Any] = {"auto": lt_precision.resolve(sc), "why": lt_precision.explain(sc)}
        for p in PRECISIONS:
            r = lt.Renderer(sc.replace(precision=p), threads=1)
            r.step(1)
            if r.precision != p:
                raise RuntimeError(f"{name}: asked for {p}, the kernel rendered in {r.precision}")
            row[p] = {"module": kernel_module(sc, p).__name__, "kernel": r.kernel, "precision": r.precision}
        out[name] = row
    return out


def speed(scs: dict[str, lt.Scene], spp: int, rounds: int, log=print) -> dict:
    """Interleaved rounds: samples/s of each scene in each precision, 2 threads and 1."""
    W, H = next(iter(scs.values())).width, next(iter(scs.values())).height
    rows = []
    for r in range(rounds):
        order = PRECISIONS if r % 2 == 0 else PRECISIONS[::-1]
        for name, sc in scs.items():
            for threads in THREADS:
                for p in order:
                    ld = load()
                    _, t, cpu = render_lentis(sc, spp, seed=100 + r, threads=threads, precision=p)
                    rows.append({"scene": name, "precision": p, "threads": threads, "round": r, "spp": spp,
                                 "seconds": t, "cpu_seconds": cpu, "cores_used": cpu / t,
                                 "samples_per_second": W * H * spp / t, "load_before": ld})
                    log(f"  round {r} {name:10s} {p:6s} {threads} thr  {t:6.2f} s  "
                        f"{W * H * spp / t / 1e6:6.2f} Ms/s  ({cpu / t:.2f} cores)  load {ld}")
    summary = {name: {str(t): speed_summary(rows, name, t, rounds) for t in THREADS} for name in scs}
    return {"size": [W, H], "spp": spp, "rounds": rounds, "rows": rows, "summary": summary}


def speed_summary(rows: list[dict], scene: str, threads: int, rounds: int) -> dict:
    """Median samples/s per precision, and the float / double ratio of each round."""
    sel = {(x["precision"], x["round"]): x for x in rows if x["scene"] == scene and x["threads"] == threads}
    out: dict[str, Any] = {}
    for p in PRECISIONS:
        v = [sel[p, r]["samples_per_second"] for r in range(rounds)]
        out[p] = {"median": float(np.median(v)), "min": float(min(v)), "max": float(max(v)),
                  "cores_used_median": float(np.median([sel[p, r]["cores_used"] for r in range(rounds)]))}
    per = [sel["float", r]["samples_per_second"] / sel["double", r]["samples_per_second"] for r in range(rounds)]
    out["ratio_float_vs_double"] = {"median": float(np.median(per)), "per_round": per}
    return out


def agreement(scs: dict[str, lt.Scene], spp: int, log=print) -> dict:
    """Float against double within noise (two independent seeds each), with two
    controls: double against double at the float's seeds (what the statistic
    gives for pure noise on this scene), and float against double at the same
    seeds (the arithmetic's own share: 0 = the same image)."""
    out = {}
    for name, sc in scs.items():
        F = [render_lentis(sc, spp, s, precision="float")[0] for s in AGREE_SEEDS["float"]]
        D = [render_lentis(sc, spp, s, precision="double")[0] for s in AGREE_SEEDS["double"] + AGREE_SEEDS["float"]]
        st = agreement_stats(F[0], F[1], D[0], D[1])
        null = agreement_stats(D[2], D[3], D[0], D[1])
        mean = st["mean_mitsuba"]          # agreement_stats' second side: double here
        row = {"mean_float": st["mean_lentis"], "mean_double": mean,
               "relative_bias": st["bias"] / mean, "relative_bias_se": st["bias_se"] / mean,
               "bias_sigma": st["bias_z"], "detectable_relative_bias": PASS_Z * st["bias_se"] / mean,
               "rms_ratio": st["rms_ratio"], "mad_ratio": st["mad_ratio"],
               "block_ratio_max": st["block_ratio_max"], "block_ratio_p95": st["block_ratio_p95"],
               "max_abs_diff_where_noise_free": st["max_abs_diff_where_noise_free"], "stats": st,
               "control_double_vs_double": {k: null[k] for k in ("rms_ratio", "bias_z", "block_ratio_max")},
               "same_seed": same_seed(F, D[2:], mean)}
        row["agrees"] = bool(abs(row["bias_sigma"]) < PASS_Z and row["rms_ratio"] < PASS_RATIO)
        out[name] = row
        log(f"  agreement {name:10s} {spp} spp: means {row['mean_float']:.5f} / {mean:.5f}, bias "
            f"{100 * row['relative_bias']:+.3f} % ({row['bias_sigma']:+.2f} sigma), rms ratio "
            f"{row['rms_ratio']:.3f} -> {'agrees' if row['agrees'] else 'DIFFERS'}; control double/double rms "
            f"{null['rms_ratio']:.3f} ({null['bias_z']:+.2f} sigma); same seeds: float - double "
            f"{100 * row['same_seed']['relative_difference']:+.3f} %, {row['same_seed']['rms_over_noise']:.3f} "
            "of one render's noise")
    return out


def same_seed(F: list, D: list, mean: float) -> dict:
    """Float against double rendered at the same seeds: their relative mean
    difference, and the RMS of their difference over one render's noise
    (rms(D1 - D2) / sqrt 2): 0 = identical images, sqrt 2 = independent ones."""
    noise = rmse(D[0], D[1]) / np.sqrt(2)
    diff = float(np.sqrt(np.mean([rmse(f, d) ** 2 for f, d in zip(F, D)])))
    rel = (float(np.mean([f.mean() for f in F], dtype=np.float64)) - float(np.mean([d.mean() for d in D]))) / mean
    return {"relative_difference": rel, "rms_difference": diff, "rms_over_noise": diff / noise if noise > 0 else None}


def errors(scs: dict[str, lt.Scene], spps, ref_spp: int, cache: Path, rates: dict, log=print) -> dict:
    """RMSE of float and double against a converged double reference at equal
    spp (same seed), and the time to a common target error from ``rates``
    (samples/s by scene and precision)."""
    out = {}
    for name, sc in scs.items():
        ref, noise, info = reference_render(sc, name, ref_spp, cache, "double", log=log)
        rows = []
        for spp in spps:
            img = {p: render_lentis(sc, spp, CURVE_SEED, precision=p)[0] for p in PRECISIONS}
            e = {p: corrected(rmse(img[p], ref), noise) for p in PRECISIONS}
            rows.append({"spp": spp, "rmse_float": e["float"], "rmse_double": e["double"],
                         "ratio": e["float"] / e["double"] if e["double"] > 0 else None,
                         "rms_float_minus_double": rmse(img["float"], img["double"])})
            log(f"  error {name:10s} {spp:4d} spp: RMSE float {e['float']:.3e}, double {e['double']:.3e} "
                f"(x{rows[-1]['ratio'] or float('nan'):.3f}); float - double {rows[-1]['rms_float_minus_double']:.1e}")
        out[name] = {"reference": info, "reference_mean": float(ref.mean()), "rows": rows,
                     **equal_error(rows, sc.width * sc.height, rates[name])}
    return out


def equal_error(rows: list[dict], pixels: int, rates: dict) -> dict:
    """spp and time of each precision to the target error: double's RMSE e_d at
    the largest spp N. Float needs N (e_f / e_d)^(1 / |slope|) spp, with e_f its
    RMSE at N and the slope of double's log-log curve (NOMINAL_SLOPE, Monte
    Carlo's, where the curve does not fall: a few fireflies at low spp), so
    double time / float time = speed ratio x (e_d / e_f)^(1 / |slope|)."""
    n, e_f, e_d = rows[-1]["spp"], rows[-1]["rmse_float"], rows[-1]["rmse_double"]
    slope = loglog_slope([r["spp"] for r in rows], [r["rmse_double"] for r in rows]) if len(rows) > 1 else 0.0
    how = "double's curve"
    if not slope < -0.1:
        slope, how = NOMINAL_SLOPE, "nominal (double's curve does not fall)"
    spp = {"double": float(n), "float": n * (e_f / e_d) ** (1 / -slope) if e_d > 0 and e_f > 0 else None}
    secs = {p: spp[p] * pixels / rates[p] if spp[p] else None for p in PRECISIONS}
    return {"target_rmse": e_d, "slope": slope, "slope_from": how, "spp_to_target": spp, "seconds_to_target": secs,
            "double_time_over_float_time": secs["double"] / secs["float"] if secs["float"] else None,
            "speed_ratio": rates["float"] / rates["double"]}


def machine() -> dict:
    cpu, flags = cpu_info()
    info = lt.build_info()
    return {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "cpu": cpu,
            "cpu_vector_flags": flags, "cores": nproc(), "platform": platform.platform(),
            "python": platform.python_version(), "lentis": info["version"], "isa": info["isa"],
            "module_vector_extensions": info.get("vector_extensions"), "precisions_built": info.get("precisions_built"),
            "load_start": load()}


def md_speed(res: dict) -> list[str]:
    s = res["speed"]
    L = ["## Speed", "",
         f"{s['size'][0]}x{s['size'][1]}, {s['spp']} spp a render, {s['rounds']} interleaved rounds (scenes in turn, "
         "the two precisions' order alternating every round); samples/s by wall time, median over the rounds; the "
         "ratio is float / double within each round (above 1: float is faster), and its median. In brackets the "
         "cores each render got (CPU time / wall time): below the thread count, other work shared the machine.", "",
         "| scene | threads | float M samples/s | double M samples/s | float / double per round | median |",
         "|---|---:|---:|---:|---|---:|"]
    for name, per in s["summary"].items():
        for t, x in per.items():
            r = x["ratio_float_vs_double"]
            L.append(f"| {name} | {t} | {x['float']['median'] / 1e6:.2f} ({x['float']['cores_used_median']:.2f}) | "
                     f"{x['double']['median'] / 1e6:.2f} ({x['double']['cores_used_median']:.2f}) | "
                     + ", ".join(f"{v:.2f}" for v in r["per_round"]) + f" | **{r['median']:.2f}** |")
    return L + [""]


def md_agreement(res: dict) -> list[str]:
    a = res["agreement"]
    spp, W, H = res["config"]["agree_spp"], *res["config"]["size"]
    L = ["## Agreement (within noise)", "",
         f"{W}x{H}, {spp} spp, two independent seeds per precision (double {AGREE_SEEDS['double']}, float "
         f"{AGREE_SEEDS['float']}). The difference d of the float and double means is compared with the noise "
         "predicted from each side's half-difference, per value ((F1 - F2)^2 + (D1 - D2)^2) / 4, with the "
         "statistic of the Mitsuba comparison (`agreement_stats`, benchmarks/mitsuba_compare.py): bias = mean(d), "
         "relative to the double mean, with its standard error sigma; `rms ratio` = RMS(d) over its prediction "
         "(1 = pure noise); `detectable` = the relative bias that would reach 4 sigma; `worst block` = the largest "
         f"8x8-pixel-block rms ratio. **Rule: \"agrees\" when |bias| < {PASS_Z:g} sigma and rms ratio < "
         f"{PASS_RATIO:g}.** Two controls, not part of the rule: `control` is the same statistic for double "
         f"against double (seeds {AGREE_SEEDS['float']} against {AGREE_SEEDS['double']}), what pure noise gives "
         "on this scene (with two renders a side the ratio itself scatters, most on scenes whose noise is "
         "heavy-tailed); `same seeds` compares float and double rendered at the same seeds "
         f"{AGREE_SEEDS['float']} (the same Sobol points): their relative mean difference, and the RMS of "
         "their difference over one render's noise (0 = the same image, 1.41 = as different as independent "
         "renders; a large value: the two precisions' paths often part ways, at a different roulette or march "
         "decision).", "",
         "| scene | mean float | mean double | relative bias | sigma | bias / sigma | detectable | rms ratio | "
         "worst block | verdict | control: rms ratio, bias / sigma | same seeds: difference, RMS / noise |",
         "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---|---|"]
    for name, r in a.items():
        c, ss = r["control_double_vs_double"], r["same_seed"]
        L.append(f"| {name} | {r['mean_float']:.5f} | {r['mean_double']:.5f} | {100 * r['relative_bias']:+.3f} % | "
                 f"{100 * r['relative_bias_se']:.3f} % | {r['bias_sigma']:+.2f} | "
                 f"{100 * r['detectable_relative_bias']:.2f} % | {r['rms_ratio']:.3f} | {_f(r['block_ratio_max'])} | "
                 f"{'agrees' if r['agrees'] else '**differs**'} | {c['rms_ratio']:.3f}, {c['bias_z']:+.2f} | "
                 f"{100 * ss['relative_difference']:+.3f} %, {_f(ss['rms_over_noise'], '.3f')} |")
    return L + [""]


def md_errors(res: dict) -> list[str]:
    e, spps = res["errors"], res["config"]["curve_spps"]
    first = next(iter(e.values()))["reference"]
    L = ["## Error against a converged double reference", "",
         f"Reference: double, {first['spp']} spp in two independent halves (seeds {first['seeds']}), its own "
         "error subtracted in quadrature. Float and double render the same seed "
         f"({CURVE_SEED}: the same Sobol points), so `float / double` isolates the arithmetic (1 = float no "
         "noisier); `float - double` is the RMS of the difference of those two images, the arithmetic's own "
         "share, against the RMSE.", "",
         "| scene | " + " | ".join(f"{n} spp: RMSE float / double (ratio) | float - double" for n in spps) + " |",
         "|---|" + "---|---:|" * len(spps)]
    for name, c in e.items():
        cells = [f"{r['rmse_float']:.3e} / {r['rmse_double']:.3e} ({_f(r['ratio'], '.3f')}) | "
                 f"{r['rms_float_minus_double']:.1e}" for r in c["rows"]]
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    L += ["", f"Time to equal error: the target is double's RMSE e_d at {spps[-1]} spp (N); float needs "
          "N (e_f / e_d)^(1 / |slope|) spp to reach it, e_f its RMSE at N, with the log-log slope of double's curve "
          f"over {'/'.join(map(str, spps))} spp ({NOMINAL_SLOPE:g} where that curve does not fall, flagged); time = "
          "spp x pixels / median samples/s with 2 threads (speed table). So `double time / float time` = speed "
          "ratio x (e_d / e_f)^(1 / |slope|): the speed ratio when float is no noisier.", "",
          "| scene | target RMSE | slope | spp to target float / double | time to target float / double | "
          "double time / float time | median samples/s float / double (2 thr) |", "|---|---:|---:|---|---|---:|---:|"]
    for name, c in e.items():
        n, t = c["spp_to_target"], c["seconds_to_target"]
        flag = "" if c["slope_from"] == "double's curve" else " (nominal)"
        L.append(f"| {name} | {c['target_rmse']:.3e} | {c['slope']:.2f}{flag} | {_f(n['float'], '.1f')} / "
                 f"{_f(n['double'], '.1f')} | {_f(t['float'], '.3f')} / {_f(t['double'], '.3f')} s | "
                 f"**{_f(c['double_time_over_float_time'])}** | {c['speed_ratio']:.2f} |")
    return L + [""]


def md_kernels(res: dict) -> list[str]:
    L = ["| scene | \"auto\" resolves to | why | float: module, tracer | double: module, tracer |",
         "|---|---|---|---|---|"]
    for name, k in res["kernels"].items():
        L.append(f"| {name} | {k['auto']} | {k['why']} | `{k['float']['module']}`, {k['float']['kernel']} | "
                 f"`{k['double']['module']}`, {k['double']['kernel']} |")
    return L + [""]


def write_markdown(res: dict, path: Path) -> None:
    m = res["machine"]
    cmd = "python -m benchmarks.precision" + (" --quick" if res["quick"] else "")
    L = [f"# Float against double ({m['date'][:10]})", "",
         f"Machine: {m['cpu']}, {m['cores']} cores, vector extensions {', '.join(m['cpu_vector_flags']) or 'unknown'}; "
         f"lentis {m['lentis']}, instruction set `{m['isa']}` (module compiled for "
         f"{', '.join(m['module_vector_extensions'] or []) or '?'}), precisions built "
         f"{', '.join(m['precisions_built'] or [])}; {m['platform']}, Python {m['python']}. Load average at start "
         f"{m['load_start']}, at end {res.get('load_end')} (2 cores: ~1-2 is this benchmark alone). Mode: "
         f"{'quick' if res['quick'] else 'full'}. Generated by `{cmd}`; ratios are taken within this one run.", "",
         "Each scene renders in float and in double (`scene.replace(precision=...)`); what \"auto\" picks and the "
         "module and tracer of each (scenes with blobs render in the widest module up to AVX2: "
         "lentis._native.core_for; their blob marches compute in double in both precisions, "
         "cpp/shapes/blob_model.hpp):", ""]
    L += md_kernels(res)
    if res.get("double_only"):
        L += ["Not measured in float, since the float kernel does not render them: "
              + "; ".join(f"{n} ({why})" for n, why in res["double_only"].items()) + ".", ""]
    L += md_speed(res) + md_agreement(res) + md_errors(res)
    path.write_text("\n".join(L) + "\n")


def main(argv: Optional[list[str]] = None) -> dict:
    """Run the benchmark (``argv``: its command-line arguments; None: the defaults)."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes and spp; output to a temp dir")
    ap.add_argument("--out", type=Path, default=None, help="output directory (default benchmarks/results)")
    args = ap.parse_args([] if argv is None else argv)
    cfg = QUICK if args.quick else FULL
    out = args.out or (Path(tempfile.gettempdir()) / "lentis-precision-quick" if args.quick else OUT)
    out.mkdir(parents=True, exist_ok=True)
    cache = Path(tempfile.gettempdir()) / "lentis-precision-cache"
    res: dict[str, Any] = {"quick": args.quick, "machine": machine(),
                           "config": {k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()}}
    m = res["machine"]
    print(f"machine: {m['cpu']} ({', '.join(m['cpu_vector_flags'])}), {m['cores']} cores, module {m['isa']}")
    scs, res["double_only"] = scenes(cfg["size"])
    res["kernels"] = kernels(scs)
    print("speed:")
    res["speed"] = speed(scs, cfg["speed_spp"], cfg["rounds"])
    print("agreement:")
    res["agreement"] = agreement(scs, cfg["agree_spp"])
    print("error against a double reference:")
    rates = {n: {p: per["2"][p]["median"] for p in PRECISIONS} for n, per in res["speed"]["summary"].items()}
    res["errors"] = errors(scs, cfg["curve_spps"], cfg["ref_spp"], cache, rates)
    for name, c in res["errors"].items():
        print(f"  {name:10s} time to equal error double / float {_f(c['double_time_over_float_time'])}x "
              f"(samples/s ratio {c['speed_ratio']:.2f}x; float spp to target {_f(c['spp_to_target']['float'], '.1f')} "
              f"vs {_f(c['spp_to_target']['double'], '.1f')})")
    res["load_end"] = load()
    (out / "precision.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    write_markdown(res, out / "precision.md")
    print(f"wrote {out / 'precision.json'} and {out / 'precision.md'}")
    return res


if __name__ == "__main__":
    main(sys.argv[1:])
