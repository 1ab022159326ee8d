"""Denoising: error versus time with and without Open Image Denoise.

    python -m benchmarks.denoise                    # every part (20-25 minutes on 2 cores)
    python -m benchmarks.denoise --part scenes      # codermind4, dof and glass at 640x480
    python -m benchmarks.denoise --part mitsuba     # time to equal error against Mitsuba (3-4 minutes)
    python -m benchmarks.denoise --part diagnosis   # why 16 denoised < 64 raw fails at 160x120 (2 minutes)

For each scene, renders at several spp raw and denoised (lt.render_with_aovs
with denoise=True: albedo and feature normal from the same pass), measures
RMSE against a converged reference (convergence.reference, cached; corrected
for the reference's own noise) and SSIM (scikit-image, on the linear image
clipped to [0, 1]), and the render and denoise times. Writes
benchmarks/results/denoise.json, denoise.md and denoise.png (error against
time, render plus denoise). Needs the extras
``lentis[bench]`` (pyoidn, scikit-image). Timings come from one run on a
machine that may be shared: compare ratios within the run.

The Mitsuba part (needs ``pip install mitsuba``, also in ``lentis[bench]``):
Mitsuba 3 cannot render codermind4, dof or glass as they are (blobs,
procedural textures, Phong highlights and point lights on shiny surfaces
have no exact Mitsuba equivalent), so the time to equal error is measured on
the scenes that :mod:`benchmarks.mitsuba_compare` builds in both renderers
and shows to agree within noise: A (a glass sphere in a lat-long
environment, pinhole) and A2 (the same through a thin lens), at 320x240.
Every curve is RMSE against one converged lentis reference (corrected for
its noise) against wall time (median of interleaved repeats): lentis raw, lentis
denoised (``render_with_aovs(denoise=True)``: the feature passes and Open
Image Denoise included in the time) and final (``denoise="final"``), and
Mitsuba ``llvm_ad_rgb`` with each of its samplers (JIT compile excluded by
a warm-up render, as in mitsuba_compare). The targets are the errors of the
denoised lentis renders; for each, the time every curve needs to reach it
(log-log interpolation, extrapolation flagged) and Mitsuba's best sampler
(the shortest time). Mitsuba has no CPU denoiser, so its curves are raw.

The diagnosis part splits the error of the 16-spp renders at the test size
(160x120) by pixel kind (edges against flat areas) and by the denoiser's
inputs (no mirrored border, colour only, passes of more samples, noise-free
passes), in linear and tonemapped RMSE.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import lentis as lt

from benchmarks.machine import describe, line
from benchmarks.convergence import OUT, _kernel_digest, _load, corrected, reference, rmse

SCENES = ("codermind4", "dof", "glass")
SIZE = (640, 480)
REF_SPP = 1024
RAW_SPPS = (4, 16, 32, 64, 256)
DENOISED_SPPS = (4, 16, 64, 256)
SEED = 1

MITSUBA_SCENES = ("A", "A2")
MITSUBA_SIZE = (320, 240)
MITSUBA_REF_SPP = 2048
MITSUBA_SPPS = (4, 16, 64, 256)          # raw curves (Mitsuba: the nearest count each sampler takes)
MITSUBA_DENOISED_SPPS = (4, 16, 64)
REPEATS = 5                              # timed renders per point, in interleaved rounds: the median


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    from skimage.metrics import structural_similarity
    return float(structural_similarity(np.clip(a, 0, 1), np.clip(b, 0, 1), channel_axis=-1, data_range=1.0))


def measure(name: str) -> dict:
    scene = lt.load_scene(f"scenes/{name}.toml").replace(width=SIZE[0], height=SIZE[1])
    ref, noise, info = reference(name, scene, REF_SPP, kernel=_kernel_digest())
    # Open Image Denoise builds its device and filters on the first call (a
    # one-off cost, timed here); the rows time the steady state
    warm = lt.render_with_aovs(scene, 1, progress=False)
    t0 = time.perf_counter()
    lt.denoise(warm.image, warm.aovs["albedo"], warm.aovs["feature_normal"], prefilter=True)
    info["first_denoise_s"] = time.perf_counter() - t0
    rows = []
    for spp in sorted(set(RAW_SPPS) | set(DENOISED_SPPS)):
        # the raw curve is timed without the feature passes (a plain render), the denoised one with them
        t0 = time.perf_counter()
        raw = lt.render(scene, spp, seed=SEED, progress=False)
        row = {"spp": spp, "render_s": time.perf_counter() - t0, "raw_rmse": corrected(rmse(raw, ref), noise),
               "raw_ssim": ssim(raw, ref)}
        if spp in DENOISED_SPPS:
            res = lt.render_with_aovs(scene, spp, seed=SEED, progress=False, denoise=True)
            assert np.array_equal(res.noisy, raw), "the pass with AOVs must trace the plain render's samples"
            row.update(aov_render_s=res.stats["seconds"], denoised_rmse=corrected(rmse(res.image, ref), noise),
                       denoised_ssim=ssim(res.image, ref), denoise_s=res.stats["denoise_seconds"],
                       colour_only_rmse=corrected(rmse(lt.denoise(raw), ref), noise))
            t0 = time.perf_counter()
            final = lt.denoise(raw, res.aovs["albedo"], res.aovs["feature_normal"], prefilter=True)
            row.update(final_s=time.perf_counter() - t0, final_rmse=corrected(rmse(final, ref), noise),
                       final_ssim=ssim(final, ref))
        print(f"  {name} {spp:4d} spp: " + ", ".join(f"{k} {v:.4g}" for k, v in row.items() if k != "spp"))
        rows.append(row)
    return {"reference": info, "rows": rows}


def checks(sc: dict) -> dict:
    """The issue's targets, for the preview ("denoised") and the final mode."""
    by = {r["spp"]: r for r in sc["rows"]}
    out = {}
    for mode in ("denoised", "final"):
        out[mode] = {"16 spp RMSE <= raw 64 spp": by[16][f"{mode}_rmse"] <= by[64]["raw_rmse"],
                     "4 spp RMSE <= raw 32 spp": by[4][f"{mode}_rmse"] <= by[32]["raw_rmse"],
                     "denoise step <= 0.5 x the 16-spp render":
                         by[16]["denoise_s" if mode == "denoised" else "final_s"] <= 0.5 * by[16]["render_s"]}
    return out


def _wall(fn):
    """A render timed by wall clock: (image, seconds)."""
    def run():
        t0 = time.perf_counter()
        img = fn()
        return img, time.perf_counter() - t0
    return run


def _jobs(scene: lt.Scene, bench) -> list[tuple[str, int, object]]:
    """(curve, spp, render returning (image, seconds)) of every point: lentis raw (Sobol, 2
    threads), denoised and final (feature passes and denoising included in the time), Mitsuba
    llvm_ad_rgb with each sampler at the nearest count it takes (its JIT warm-up render untimed,
    as :meth:`benchmarks.mitsuba_compare.Bench.run` times it)."""
    from benchmarks import mitsuba_compare as mc

    jobs = [("lentis raw", n, _wall(lambda n=n: lt.render(scene, n, seed=SEED, threads=2, progress=False)))
            for n in MITSUBA_SPPS]
    for key, mode in (("lentis denoised", True), ("lentis final", "final")):
        jobs += [(key, n, _wall(lambda n=n, mode=mode: lt.render_with_aovs(
            scene, n, seed=SEED, threads=2, progress=False, denoise=mode).image)) for n in MITSUBA_DENOISED_SPPS]
    for smp in mc.MITSUBA_SAMPLERS:
        for n in (mc.fitted_spp(smp, k) for k in MITSUBA_SPPS):
            jobs.append((f"mitsuba llvm {smp}", n, lambda n=n, smp=smp:
                         bench.run("mitsuba_llvm_ad_rgb", n, seed=mc.SEEDS[0], sampler=smp)[:2]))
    return jobs


def _curves(jobs, err) -> dict:
    """Rows (spp, median seconds, RMSE) per curve; the repeats run in interleaved rounds (order
    reversed every other round), so a change of the machine's load hits every curve alike."""
    times: dict[int, list[float]] = {}
    images: dict[int, np.ndarray] = {}
    for rnd in range(REPEATS):
        for i in (range(len(jobs)) if rnd % 2 == 0 else reversed(range(len(jobs)))):
            images[i], t = jobs[i][2]()
            times.setdefault(i, []).append(t)
    curves: dict = {}
    for i, (key, n, _fn) in enumerate(jobs):
        curves.setdefault(key, []).append({"spp": n, "seconds": float(np.median(times[i])), "rmse": err(images[i])})
    return curves


def time_to_equal_error(curves: dict) -> list[dict]:
    """For each denoised lentis render's error: every curve's time to it and Mitsuba's best sampler."""
    from benchmarks.mitsuba_compare import loglog_interp

    out = []
    for row in curves["lentis denoised"]:
        at = {}
        for key, rows in curves.items():
            t, how = loglog_interp([r["seconds"] for r in rows], [r["rmse"] for r in rows], row["rmse"])
            at[key] = {"seconds": t, "how": how}
        at["lentis denoised"] = {"seconds": row["seconds"], "how": "measured"}
        mits = {k: v["seconds"] for k, v in at.items() if k.startswith("mitsuba") and v["seconds"]}
        best = min(mits, key=mits.get) if mits else None
        out.append({"target_rmse": row["rmse"], "denoised_spp": row["spp"], "seconds": at,
                    "best_mitsuba": best, "best_mitsuba_seconds": mits.get(best),
                    "mitsuba_over_lentis_denoised": mits[best] / row["seconds"] if best else None})
    return out


def mitsuba_part() -> dict:
    """Scenes A and A2 of mitsuba_compare: lentis raw / denoised / final against Mitsuba llvm_ad_rgb."""
    from benchmarks import mitsuba_compare as mc

    if not mc.have_mitsuba():
        print("denoise: mitsuba is not installed (pip install mitsuba); the Mitsuba part is skipped")
        return {}
    import mitsuba

    rec = {"size": list(MITSUBA_SIZE), "ref_spp": MITSUBA_REF_SPP, "repeats": REPEATS, "load_start": _load(),
           "mitsuba": mitsuba.__version__, "scenes": {}}
    for name in MITSUBA_SCENES:
        bench = mc.Bench(name, MITSUBA_SIZE)
        ref, noise, info = mc.common_reference(bench, MITSUBA_REF_SPP, Path(tempfile.gettempdir()) /
                                               "lentis-mitsuba-cache")
        err = lambda img: corrected(rmse(img, ref), noise)          # noqa: E731
        warm = lt.render_with_aovs(bench.lscene, 1, progress=False)  # Open Image Denoise's one-off set-up
        lt.denoise(warm.image, warm.aovs["albedo"], warm.aovs["feature_normal"], prefilter=True)
        curves = _curves(_jobs(bench.lscene, bench), err)
        for key, rows in curves.items():
            print(f"  {name} {key}: " + ", ".join(f"{r['spp']} spp {r['seconds']:.3f} s {r['rmse']:.3e}"
                                                 for r in rows))
        rec["scenes"][name] = {"reference": {**info, "rmse_estimate": noise}, "curves": curves,
                               "equal_error": time_to_equal_error(curves)}
    rec["load_end"] = _load()
    return rec


def markdown_mitsuba(m: dict) -> list[str]:
    W, H = m["size"]
    L = [f"## Time to equal error against Mitsuba 3 (`llvm_ad_rgb`, its best sampler)", "",
         f"Mitsuba {m['mitsuba']} cannot render codermind4, dof or glass as they are (blobs, procedural "
         "textures, Phong highlights and point lights on shiny surfaces have no exact Mitsuba equivalent), so "
         "this part uses the scenes that `benchmarks/mitsuba_compare.py` builds in both renderers and shows "
         "to agree within noise: **A** (a glass sphere in a lat-long environment, pinhole) and **A2** (the "
         f"same through a thin lens), at {W}x{H}. RMSE against one lentis reference ({m['ref_spp']} spp, "
         f"its noise subtracted) against wall time, the median of {m['repeats']} renders in interleaved rounds (2 threads; Mitsuba's "
         "JIT compile excluded by a warm-up render; lentis denoised includes the feature passes and Open "
         "Image Denoise). Mitsuba has no CPU denoiser: its curves are raw. The targets are the errors of the "
         "denoised lentis renders at 4, 16 and 64 spp; each column is the time that curve needs to reach "
         f"the target (log-log interpolation; *ext.* = extrapolated). Load average {m['load_start']} at "
         f"the start, {m['load_end']} at the end (a machine shared with other work: compare within a row).",
         "", "![error against time, with Mitsuba](denoise_mitsuba.png)", ""]
    for name, sc in m["scenes"].items():
        keys = list(sc["curves"])
        L += [f"### {name}", "", "| target RMSE (lentis denoised spp) | " + " | ".join(keys)
              + " | best Mitsuba | Mitsuba best / lentis denoised |", "|---|" + "---:|" * (len(keys) + 2)]
        for e in sc["equal_error"]:
            cells = []
            for k in keys:
                v = e["seconds"][k]
                cells.append("not reached" if v["seconds"] is None else
                             f"{v['seconds']:.3f}" + (" *ext.*" if v["how"] == "extrapolated" else ""))
            ratio = e["mitsuba_over_lentis_denoised"]
            L.append(f"| {e['target_rmse']:.3e} ({e['denoised_spp']}) | " + " | ".join(cells)
                     + f" | {e['best_mitsuba'] or '-'} | " + (f"**{ratio:.2f}x**" if ratio else "-") + " |")
        L.append("")
    return L


def plot_mitsuba(m: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(m["scenes"]), figsize=(5.5 * len(m["scenes"]), 4), squeeze=False)
    for ax, (name, sc) in zip(axes[0], m["scenes"].items()):
        best = {e["best_mitsuba"] for e in sc["equal_error"]}
        for key, rows in sc["curves"].items():
            lentis = key.startswith("lentis")
            if not lentis and key not in best and not key.endswith("independent"):
                continue              # Mitsuba: its independent sampler and the best ones
            ax.loglog([r["seconds"] for r in rows], [r["rmse"] for r in rows], "o-" if lentis else ".--",
                      lw=2 if lentis else 1, label=key)
        ax.set(title=f"{name} ({m['size'][0]}x{m['size'][1]})", xlabel="wall seconds", ylabel="RMSE")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "denoise_mitsuba.png", dpi=110)
    plt.close(fig)


DIAG_SIZE = (160, 120)                   # the acceptance test's size
DIAG_REF_SPP = 2048
DIAG_SEEDS = (1, 2, 3)


def _edges(ref: np.ndarray, albedo: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Pixels at silhouettes and texture, normal or shading edges (of converged images), grown by one pixel."""
    g = lambda x: np.hypot(*np.gradient(np.asarray(x, np.float64).mean(-1)))    # noqa: E731
    e = (g(albedo) > 0.05) | (g(normal) > 0.1) | (g(ref) > 0.05 * ref.mean())
    p = np.pad(e, 1)
    return np.any([p[1 + dy:p.shape[0] - 1 + dy, 1 + dx:p.shape[1] - 1 + dx]
                   for dy in (-1, 0, 1) for dx in (-1, 0, 1)], axis=0)


def _variants(res16, res64, clean: dict) -> dict:
    """The 16-spp image denoised in each way the diagnosis compares (and raw 16 / 64)."""
    import pyoidn

    n16, a16, f16 = res16.noisy, res16.aovs["albedo"], res16.aovs["feature_normal"]
    return {"raw 16": n16, "raw 64": res64.image, "denoised 16": res16.image,
            "denoised 16, no mirrored border": pyoidn.denoise(n16, a16, f16, hdr=True),
            "colour only 16": lt.denoise(n16), "albedo only 16": lt.denoise(n16, a16),
            "final 16 (passes prefiltered)": lt.denoise(n16, a16, f16, prefilter=True),
            "16, passes of 64 spp": lt.denoise(n16, res64.aovs["albedo"], res64.aovs["feature_normal"]),
            f"16, noise-free passes ({DIAG_REF_SPP} spp, cleanAux)":
                lt.denoise(n16, clean["albedo"], clean["feature_normal"], prefilter=True),
            "denoised 64": lt.denoise(res64.image, res64.aovs["albedo"], res64.aovs["feature_normal"])}


def diagnose_scene(name: str) -> dict:
    scene = lt.load_scene(f"scenes/{name}.toml").replace(width=DIAG_SIZE[0], height=DIAG_SIZE[1])
    halves = [lt.render_with_aovs(scene, DIAG_REF_SPP // 2, seed=s, progress=False) for s in (10001, 10002)]
    ref = (halves[0].image.astype(np.float64) + halves[1].image) / 2
    noise = rmse(halves[0].image, halves[1].image) / 2
    clean = {k: ((halves[0].aovs[k] + halves[1].aovs[k]) / 2).astype(np.float32) for k in halves[0].aovs}
    edge = _edges(ref, clean["albedo"], clean["feature_normal"])
    exposure = lt.auto_exposure(ref.astype(np.float32))
    ref_tm = lt.tonemap(ref.astype(np.float32), exposure=exposure)
    per: dict = {}
    for seed in DIAG_SEEDS:
        res16 = lt.render_with_aovs(scene, 16, seed=seed, progress=False, denoise=True)
        res64 = lt.render_with_aovs(scene, 64, seed=seed, progress=False)
        for key, img in _variants(res16, res64, clean).items():
            d2 = ((np.asarray(img, np.float64) - ref) ** 2).mean(-1)
            top = np.sort(d2.ravel())[::-1]
            per.setdefault(key, []).append({
                "rmse": corrected(float(np.sqrt(d2.mean())), noise),
                "rmse_tonemapped": rmse(lt.tonemap(np.asarray(img, np.float32), exposure=exposure), ref_tm),
                "rmse_edges": float(np.sqrt(d2[edge].mean())), "rmse_flat": float(np.sqrt(d2[~edge].mean())),
                "edge_share": float(d2[edge].sum() / d2.sum()),
                "top1pct_share": float(top[:top.size // 100].sum() / top.sum())})
    rows = {k: {m: float(np.mean([x[m] for x in v])) for m in v[0]} for k, v in per.items()}
    return {"reference_rmse": noise, "edge_fraction": float(edge.mean()), "rows": rows,
            "reference_above_1": float((ref.max(-1) > 1).mean())}


def diagnose() -> dict:
    """Why denoised 16 spp misses raw 64 spp at 160x120: the error split by pixel kind and by input."""
    return {"size": list(DIAG_SIZE), "ref_spp": DIAG_REF_SPP, "seeds": list(DIAG_SEEDS), "load_start": _load(),
            "scenes": {n: diagnose_scene(n) for n in ("codermind4", "dof")}, "load_end": _load()}


def markdown_diagnosis(d: dict) -> list[str]:
    W, H = d["size"]
    L = [f"## Why denoised 16 spp misses raw 64 spp at {W}x{H}", "",
         f"`python -m benchmarks.denoise --part diagnosis`: codermind4 and dof at {W}x{H} (the acceptance "
         f"test's size), a {d['ref_spp']}-spp reference from two halves (its noise subtracted from `RMSE`), "
         f"means over seeds {d['seeds']}. `edges`: pixels at silhouettes and texture, normal or shading "
         "edges of the converged images, grown by one pixel; `edge share`: their part of the squared "
         "error; `top 1 %`: the part of the worst 1 % of pixels; `tonemapped`: RMSE after the display "
         "tonemap (auto exposure of the reference).", ""]
    for name, sc in d["scenes"].items():
        L += [f"### {name}", "", f"Edge pixels {sc['edge_fraction']:.0%} of the image; reference RMSE "
              f"{sc['reference_rmse']:.1e}; pixels above 1 in the reference {sc['reference_above_1']:.2%}.", "",
              "| image | RMSE | tonemapped | edges | flat | edge share | top 1 % |", "|---|---:|---:|---:|---:|---:|---:|"]
        for k, r in sc["rows"].items():
            L.append(f"| {k} | {r['rmse']:.3e} | {r['rmse_tonemapped']:.3e} | {r['rmse_edges']:.3e} | "
                     f"{r['rmse_flat']:.3e} | {r['edge_share']:.0%} | {r['top1pct_share']:.0%} |")
        L.append("")
    return L


def markdown(rec: dict) -> str:
    L = ["# Denoising (Open Image Denoise through pyoidn)", "",
         f"Measured {rec['date']} at {SIZE[0]}x{SIZE[1]} ({line(rec['cpu']) if rec.get('cpu') else 'CPU not recorded'}), "
         f"{rec['cpus']} cores, load {rec['load']}"
         + (f" at the start, {rec['load_end']} at the end" if rec.get("load_end") else "") + " (a machine "
         "shared with other work: timings from one run, compare ratios). RMSE of linear radiance against a "
         f"{REF_SPP}-spp reference, corrected for its noise; SSIM (scikit-image) of the linear image clipped "
         "to [0, 1]. Raw: a plain `lt.render` (its time without the feature passes). "
         "Denoised: `lt.render_with_aovs(..., denoise=True)` (the same samples, plus the passes), guided by the albedo and feature "
         "normal passes of the same pass (`denoise=True`, 'preview'); colour only: `lt.denoise(raw)`; final: "
         "the passes prefiltered (`denoise='final'`, `lt.denoise(..., prefilter=True)`). Denoise times "
         "are the steady state: the first call of a process also builds Open Image Denoise's device and "
         "filters (" + ", ".join(f"{n} {sc['reference']['first_denoise_s']:.1f} s" for n, sc in rec["scenes"].items())
         + " here, with its prefilters).", "", "![error against time](denoise.png)", ""]
    for name, sc in rec["scenes"].items():
        L += [f"## {name}", "", "| spp | render s | raw RMSE | raw SSIM | render s with the passes | denoised RMSE | "
              "denoised SSIM | denoise s | colour-only RMSE | final RMSE | final SSIM | final s |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in sc["rows"]:
            d = (f"{r.get('aov_render_s', r['render_s']):.2f} | {r['denoised_rmse']:.3e} | {r['denoised_ssim']:.4f} | "
                 f"{r['denoise_s']:.2f} | "
                 f"{r['colour_only_rmse']:.3e} | {r['final_rmse']:.3e} | {r['final_ssim']:.4f} | "
                 f"{r['final_s']:.2f}") if "denoised_rmse" in r else "| | | | | | |"
            L.append(f"| {r['spp']} | {r['render_s']:.2f} | {r['raw_rmse']:.3e} | {r['raw_ssim']:.4f} | {d} |")
        L.append("")
        for mode, label in (("denoised", "Preview (`denoise=True`)"), ("final", "Final (`denoise='final'`)")):
            L.append(f"- {label}: " + "; ".join(f"{k}: **{'met' if ok else 'missed'}**"
                                                 for k, ok in sc["checks"][mode].items()) + ".")
        L.append("")
    L += ["Reading: the denoised error at high spp is the denoiser's bias floor: it does not fall like "
          "the raw error, so the gain shrinks as spp grows and reverses where the raw error falls fast "
          "(Owen-scrambled Sobol on smooth surfaces, dof). The feature passes are averaged over the "
          "image's own lens samples, so where a texture is blurred by the lens they are as noisy as the "
          "image, and unfiltered they can do worse than the colour alone (dof); prefiltering them "
          "(`denoise='final'`) fixes that for three to four times the denoising time.", ""]
    if rec.get("mitsuba"):
        L += markdown_mitsuba(rec["mitsuba"])
    if rec.get("diagnosis"):
        L += markdown_diagnosis(rec["diagnosis"])
    return "\n".join(L) + "\n"


def plot(rec: dict) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(rec["scenes"]), figsize=(4.5 * len(rec["scenes"]), 3.6))
    for ax, (name, sc) in zip(list(axes), rec["scenes"].items()):
        rows = sc["rows"]
        ax.loglog([r["render_s"] for r in rows], [r["raw_rmse"] for r in rows], "o-", label="raw")
        for key, t, mark in (("denoised", "denoise_s", "s-"), ("final", "final_s", "^-")):
            dn = [r for r in rows if f"{key}_rmse" in r]
            ax.loglog([r.get("aov_render_s", r["render_s"]) + r[t] for r in dn], [r[f"{key}_rmse"] for r in dn], mark,
                      label=key if key == "final" else "denoised (preview)")
        for r in rows:
            ax.annotate(str(r["spp"]), (r["render_s"], r["raw_rmse"]), fontsize=7)
        ax.set_title(name)
        ax.set_xlabel("seconds (render [+ passes + denoise])")
        ax.set_ylabel("RMSE")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "denoise.png", dpi=110)
    plt.close(fig)


def scenes_part() -> dict:
    rec = {"date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "cpus": len(os.sched_getaffinity(0)),
           "load": _load(), "machine": platform.machine(), "cpu": describe(), "size": list(SIZE), "scenes": {}}
    for name in SCENES:
        sc = measure(name)
        sc["checks"] = checks(sc)
        rec["scenes"][name] = sc
    rec["load_end"] = _load()
    return rec


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--part", choices=("all", "scenes", "mitsuba", "diagnosis"), default="all",
                    help="what to re-measure; the other parts are kept from benchmarks/results/denoise.json")
    args = ap.parse_args([] if argv is None else argv)      # (benchmarks.run calls main())
    path = OUT / "denoise.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    parts = {"mitsuba": mitsuba_part, "diagnosis": diagnose}
    rec = scenes_part() if args.part in ("all", "scenes") else \
        {k: v for k, v in old.items() if k not in parts}
    for key, run in parts.items():
        value = run() if args.part in ("all", key) else old.get(key)
        if value:
            rec[key] = value
    mits = rec.get("mitsuba")
    OUT.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rec, indent=1))
    (OUT / "denoise.md").write_text(markdown(rec))
    plot(rec)
    if mits:
        plot_mitsuba(mits)
    print(markdown(rec))
    return rec


if __name__ == "__main__":
    main(sys.argv[1:])
