"""Bias of the max_depth cap in a white furnace, and what a higher cap costs.

A lossless dielectric (reflection = transmission = 1, no absorption) in a
constant environment 1 with no lights: every path that escapes carries
exactly 1 (each Fresnel branch has weight 1), so the expected pixel value is
1 and the mean deficit 1 - mean over the object's pixels is the fraction of
paths still inside when the cap ends them. Throughput stays 1, so Russian
roulette (on throughput) never ends such a path: rr_depth is set out of reach
and only the cap acts.

Scenes:
  codermind4 blob  the tutorial's three-source glass blob, ior 2 (critical
                   angle 30 deg), from the tutorial's camera (pinhole)
  two-source blob  two merged sources, ior 1.5, seen obliquely
  sphere, inside   camera inside a glass sphere (ior 1.5) off-centre at
                   0.9 R > R/n: a sphere keeps the incidence angle, so rays
                   beyond the critical angle are trapped forever (deficit
                   independent of the cap, time proportional to it: the
                   worst case; 32x24 pixels)

The same seed is used at every cap, so path prefixes agree and the deficit
can only fall as the cap grows.

    python -m benchmarks.depth_bias          # writes results/depth_bias.md
"""

from __future__ import annotations

import platform
import time
from datetime import date
from pathlib import Path

import numpy as np

import lentis as lt

from benchmarks.machine import line

OUT = Path(__file__).parent / "results"
REPO = Path(__file__).resolve().parent.parent
DEPTHS = (4, 8, 16, 32, 64, 128, 256, 512, 1024)
ENV1 = lt.Environment.constant(1.0)


def codermind4_blob(width: int = 64, height: int = 48) -> lt.Scene:
    cm = lt.load_scene(REPO / "scenes" / "codermind4.toml")
    return cm.replace(width=width, height=height, camera=cm.camera.replace(aperture=0.0),
                      materials={"glass": lt.Material(ior=2.0, reflection=1.0, transmission=1.0)},
                      objects=[cm.object_named("glass blob")], lights=[], environment=ENV1)


def two_source_blob(width: int = 64, height: int = 48) -> lt.Scene:
    return lt.Scene(width=width, height=height,
                    camera=lt.Camera(position=(0.5, 1.5, -4.0), look_at=(0.0, 0.0, 0.0), fov=45),
                    materials={"glass": lt.Material(ior=1.5, reflection=1.0, transmission=1.0)},
                    objects=[lt.Blob(centers=[(-0.5, 0, 0), (0.5, 0, 0)], radius=0.8, material="glass")],
                    environment=ENV1)


def sphere_inside(width: int = 32, height: int = 24) -> lt.Scene:
    return lt.Scene(width=width, height=height,
                    camera=lt.Camera(position=(0.9, 0.0, 0.0), look_at=(0.9, 0.0, 1.0), fov=90),
                    materials={"glass": lt.Material(ior=1.5, reflection=1.0, transmission=1.0)},
                    objects=[lt.Sphere((0, 0, 0), 1.0, "glass")], environment=ENV1)


SCENES = {"codermind4 blob": codermind4_blob, "two-source blob": two_source_blob, "sphere, inside": sphere_inside}


def measure(scene: lt.Scene, spp: int, threads: int = 2, seed: int = 3) -> list[dict]:
    obj = lt.render_aovs(scene, ("object",))["object"]
    mask = obj >= 0
    rows = []
    for D in DEPTHS:
        s = scene.replace(max_depth=D, rr_depth=1 << 16)
        r = lt.Renderer(s, seed=seed, threads=threads)
        t0 = time.perf_counter()
        r.step(spp)
        dt = time.perf_counter() - t0
        img = r.image.astype(np.float64)[..., 0]
        n = int(mask.sum()) * spp
        deficit = 1.0 - float(img[mask].mean())
        rows.append({"max_depth": D, "deficit": deficit, "deficit_image": 1.0 - float(img.mean()),
                     "stderr": float(np.sqrt(max(deficit * (1 - deficit), 0.0) / n)),
                     "seconds": dt, "nonfinite": r.nonfinite, "pixels": int(mask.sum())})
    return rows


def main(spp: int = 64) -> dict:
    results = {name: measure(make(), spp) for name, make in SCENES.items()}
    lines = [f"# Bias of the max_depth cap (white furnace, {date.today()}, {platform.machine()}, 2 threads)", "",
             line() + ".", "",
             "Lossless dielectric (reflection = transmission = 1) in a constant environment 1, no lights: "
             "the expected value is 1, the deficit `1 - mean` over the object's pixels is the fraction of "
             f"paths that the cap cut. 64x48 pixels (the sphere: 32x24), {spp} spp, rr_depth out of reach "
             "(throughput stays 1, so roulette never acts), same seed at every cap. "
             "`python -m benchmarks.depth_bias`. Times are wall-clock seconds of one render on a shared "
             "2-core machine (other jobs were running: compare within a column, not across runs).", ""]
    for name, rows in results.items():
        lines += [f"## {name} ({rows[0]['pixels']} object pixels)", "",
                  "| max_depth | deficit (object pixels) | +- 1 s.e. | deficit (whole image) | seconds |",
                  "|---:|---:|---:|---:|---:|"]
        for r in rows:
            lines.append(f"| {r['max_depth']} | {r['deficit']:.2e} | {r['stderr']:.1e} | "
                         f"{r['deficit_image']:.2e} | {r['seconds']:.3f} |")
            assert r["nonfinite"] == 0
        lines.append("")
    cm = {r["max_depth"]: r["deficit"] for r in results["codermind4 blob"]}
    tm = {name: {r["max_depth"]: r["seconds"] for r in rows} for name, rows in results.items()}
    two = {r["max_depth"]: r["deficit"] for r in results["two-source blob"]}
    first_ok = next((D for D in DEPTHS if cm[D] < 1e-3), None)
    default = lt.Scene().max_depth
    lines += ["## Reading", "",
              f"- At max_depth 32 (the cap lentis had before this measurement) the codermind4 blob (ior 2, "
              f"critical angle 30 deg) loses {cm[32]:.1%} of its light, {cm[32] / 1e-3:.0f}x the 1e-3 bar; the "
              f"first cap below the bar is {first_ok}. The two-source blob (ior 1.5) loses {two[32]:.1e} at 32. "
              "The deficit halves per doubling of the cap at first (paths that undergo TIR for a while, then "
              "leave), then falls faster.",
              f"- Cost: where paths do leave, a higher cap is nearly free (codermind4 blob: "
              f"{tm['codermind4 blob'][default] / tm['codermind4 blob'][32]:.1f}x the time of cap 32 at cap "
              f"{default}); where they are trapped forever the time grows with the cap (sphere: "
              f"{tm['sphere, inside'][default] / tm['sphere, inside'][32]:.1f}x) and no cap removes the deficit "
              "(the physics of a perfect sphere: those pixels are black).",
              "- Blob shading normals are the gradient of the true field (in both methods); with them more "
              f"paths stay in the codermind4 blob by total internal reflection than with the zone field's "
              f"normals, which had a deficit of 2.0e-04 at 256: now {cm[256]:.1e} at 256.",
              f"- So the default is now {default}"
              + (f" (codermind4 blob deficit {cm[default]:.1e})" if default in cm else "")
              + ": it meets the bar on these scenes at a small cost, while a camera inside a sphere pays the "
              "full cap on every trapped path. An unbiased alternative to the hard cut: past rr_depth, "
              "roulette on depth too (survive with q < 1, weight 1/q), keeping only a far guard against "
              "endless TIR.", ""]
    OUT.mkdir(exist_ok=True)
    (OUT / "depth_bias.md").write_text("\n".join(lines))
    print("\n".join(lines))
    return results


if __name__ == "__main__":
    main()
