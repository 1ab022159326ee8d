"""Blob cost versus number of sources, both methods.

Rays are shot from above at random points of a sheet of n sources
(lentis.scenes.random_blob, grid spacing 8 source radii so that the sources
stay separate shapes), one thread, through the kernel's batch intersection;
the time per ray is the median of several repeats.

    python -m benchmarks.blob_scaling
"""

from __future__ import annotations

import json
import platform
import time
from datetime import date
from pathlib import Path

import numpy as np

import lentis as lt
from lentis.render import build_core_scene
from lentis.scenes import random_blob

OUT = Path(__file__).parent / "results"
SPACING = 8.0


def rays_at(blob: lt.Blob, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    c = np.asarray(blob.centers)
    lo, hi = c.min(axis=0), c.max(axis=0)
    target = rng.uniform(lo, hi, size=(n, 3))
    target[:, 1] = 0.0
    origin = target + np.array([0.3, 1.0, -0.4]) * (blob.radius * 20)
    return origin, target - origin


def time_per_ray(blob: lt.Blob, n_rays: int, repeats: int = 3) -> tuple[float, float]:
    cs = build_core_scene(lt.Scene(objects=[blob.replace(material="default")]))
    o, d = rays_at(blob, n_rays, 7)
    cs.intersect_many(o[:64], d[:64])  # warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        t, _ = cs.intersect_many(o, d)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) / n_rays, float(np.isfinite(t).mean())


def main() -> dict:
    rows = []
    for n in (1, 10, 100, 1000, 10000):
        for method in ("zones", "exact"):
            blob = random_blob(n, seed=1, method=method, spacing=SPACING)
            t0 = time.perf_counter()
            build_core_scene(lt.Scene(objects=[blob.replace(material="default")]))
            build = time.perf_counter() - t0
            rays = 20000 if method == "zones" else {1: 4000, 10: 4000, 100: 2000, 1000: 200}.get(n, 20)
            tpr, hit = time_per_ray(blob, rays)
            rows.append({"sources": n, "method": method, "us_per_ray": tpr * 1e6, "hit_fraction": hit,
                         "build_s": build, "rays": rays})
            print(f"{n:6d} {method:6s} {tpr * 1e6:9.2f} us/ray  hits {hit:.2f}  build {build:.3f} s")
    base = {m: next(r["us_per_ray"] for r in rows if r["method"] == m and r["sources"] == 1)
            for m in ("zones", "exact")}
    for r in rows:
        r["relative_to_1"] = r["us_per_ray"] / base[r["method"]]
    record = {"date": date.today().isoformat(), "machine": platform.machine(),
              "processor": platform.processor(), "threads": 1, "rows": rows}
    OUT.mkdir(exist_ok=True)
    (OUT / "blob_scaling.json").write_text(json.dumps(record, indent=2))
    lines = [f"# Blob cost versus sources ({record['date']}, {record['machine']}, 1 thread)", "",
             "| sources | method | us / ray | x (1 source) | hit fraction |", "|---:|---|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['sources']} | {r['method']} | {r['us_per_ray']:.2f} | {r['relative_to_1']:.1f} "
                     f"| {r['hit_fraction']:.2f} |")
    (OUT / "blob_scaling.md").write_text("\n".join(lines) + "\n")
    return record


if __name__ == "__main__":
    main()
