"""Denoising: error versus time with and without Open Image Denoise.

    python -m benchmarks.denoise            # codermind4, dof and glass at 640x480 (10-15 minutes on 2 cores)

For each scene, renders at several spp raw and denoised (lt.render_with_aovs
with denoise=True: albedo and feature normal from the same pass), measures
RMSE against a converged reference (convergence.reference, cached; corrected
for the reference's own noise) and SSIM (scikit-image, on the linear image
clipped to [0, 1]), and the render and denoise times. Writes
benchmarks/results/denoise.json, denoise.md and denoise.png (error against
time, render plus denoise). Needs the extras
``lentis[bench]`` (pyoidn, scikit-image). Timings come from one run on a
machine that may be shared: compare ratios within the run.
"""

from __future__ import annotations

import json
import os
import platform
import time
from datetime import datetime, timezone

import numpy as np

import lentis as lt
from benchmarks.convergence import OUT, _kernel_digest, _load, corrected, reference, rmse

SCENES = ("codermind4", "dof", "glass")
SIZE = (640, 480)
REF_SPP = 1024
RAW_SPPS = (4, 16, 32, 64, 256)
DENOISED_SPPS = (4, 16, 64, 256)
SEED = 1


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
        res = lt.render_with_aovs(scene, spp, seed=SEED, progress=False, denoise=spp in DENOISED_SPPS)
        raw = res.noisy if res.noisy is not None else res.image
        row = {"spp": spp, "render_s": res.stats["seconds"], "raw_rmse": corrected(rmse(raw, ref), noise),
               "raw_ssim": ssim(raw, ref)}
        if res.noisy is not None:
            row.update(denoised_rmse=corrected(rmse(res.image, ref), noise), denoised_ssim=ssim(res.image, ref),
                       denoise_s=res.stats["denoise_seconds"],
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


def markdown(rec: dict) -> str:
    L = ["# Denoising (Open Image Denoise through pyoidn)", "",
         f"Measured {rec['date']} at {SIZE[0]}x{SIZE[1]}, {rec['cpus']} cores, load {rec['load']} (a machine "
         "shared with other work: timings from one run, compare ratios). RMSE of linear radiance against a "
         f"{REF_SPP}-spp reference, corrected for its noise; SSIM (scikit-image) of the linear image clipped "
         "to [0, 1]. Denoised: `lt.render_with_aovs(..., denoise=True)`, guided by the albedo and feature "
         "normal passes of the same pass (`denoise=True`, 'preview'); colour only: `lt.denoise(raw)`; final: "
         "the passes prefiltered (`denoise='final'`, `lt.denoise(..., prefilter=True)`). Denoise times "
         "are the steady state: the first call of a process also builds Open Image Denoise's device and "
         "filters (" + ", ".join(f"{n} {sc['reference']['first_denoise_s']:.1f} s" for n, sc in rec["scenes"].items())
         + " here, with its prefilters).", "", "![error against time](denoise.png)", ""]
    for name, sc in rec["scenes"].items():
        L += [f"## {name}", "", "| spp | render s | raw RMSE | raw SSIM | denoised RMSE | denoised SSIM | "
              "denoise s | colour-only RMSE | final RMSE | final SSIM | final s |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for r in sc["rows"]:
            d = (f"{r['denoised_rmse']:.3e} | {r['denoised_ssim']:.4f} | {r['denoise_s']:.2f} | "
                 f"{r['colour_only_rmse']:.3e} | {r['final_rmse']:.3e} | {r['final_ssim']:.4f} | "
                 f"{r['final_s']:.2f}") if "denoised_rmse" in r else "| | | | | |"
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
            ax.loglog([r["render_s"] + r[t] for r in dn], [r[f"{key}_rmse"] for r in dn], mark,
                      label=key if key == "final" else "denoised (preview)")
        for r in rows:
            ax.annotate(str(r["spp"]), (r["render_s"], r["raw_rmse"]), fontsize=7)
        ax.set_title(name)
        ax.set_xlabel("seconds (render + denoise)")
        ax.set_ylabel("RMSE")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(OUT / "denoise.png", dpi=110)
    plt.close(fig)


def main() -> dict:
    rec = {"date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), "cpus": len(os.sched_getaffinity(0)),
           "load": _load(), "machine": platform.machine(), "size": list(SIZE), "scenes": {}}
    for name in SCENES:
        sc = measure(name)
        sc["checks"] = checks(sc)
        rec["scenes"][name] = sc
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "denoise.json").write_text(json.dumps(rec, indent=1))
    (OUT / "denoise.md").write_text(markdown(rec))
    plot(rec)
    print(markdown(rec))
    return rec


if __name__ == "__main__":
    main()
