"""Blob cost versus number of sources, both methods.

Rays are shot from above at random points of a sheet of n sources
(lentis.generators.random_blob, grid spacing 8 source radii so that the sources
stay separate shapes), one thread, through the kernel's batch intersection;
the time per ray is the median of several repeats. Hits and misses cost
very differently for the exact method (a hit needs the crossing located on
the true field, a miss usually one bound over the whole ray), so the rays
that hit and those that miss are also timed separately.

A second family keeps the shape: the same-shape cloud (random_cloud: n
unit sources uniform in the unit ball, radius 0.25 / sqrt(n), so the
summed cross-section and the hit fraction stay alike) at 100, 1,000 and
10,000 sources, rays from a distance at random points of its disc.

Also reported: how many rays the exact method and zones at 64 zones agree
on (hit or miss), and, where both hit, the largest distance between their
hits in source radii. Zones truncate each source's field at sqrt(zones)
source radii; in a sheet the truncated tails add up (the summed far field
grows like log n), so the zone surface is smaller than the exact one and
misses some of its hits at large n - an error of the approximation, which
tests/test_blob.py checks against a brute-force sampling of the exact field.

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
from lentis.generators import random_blob, random_cloud

OUT = Path(__file__).parent / "results"
SPACING = 8.0
SIZES = (1, 10, 100, 1000, 10000)
CLOUD_SIZES = (100, 1000, 10000)


def rays_at(blob: lt.Blob, n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    c = np.asarray(blob.centers)
    lo, hi = c.min(axis=0), c.max(axis=0)
    target = rng.uniform(lo, hi, size=(n, 3))
    target[:, 1] = 0.0
    origin = target + np.array([0.3, 1.0, -0.4]) * (blob.radius * 20)
    return origin, target - origin


def cloud_rays(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Rays from 10 units away at random points of the cloud's disc (radius 1.1)."""
    rng = np.random.default_rng(seed)
    a, r = rng.uniform(0, 2 * np.pi, n), np.sqrt(rng.uniform(0, 1, n)) * 1.1
    target = np.stack([r * np.cos(a), r * np.sin(a), np.zeros(n)], axis=1)
    origin = target + np.array([0.3, 0.2, -1.0]) * 10
    return origin, target - origin


def median_time(cs, o: np.ndarray, d: np.ndarray, repeats: int) -> tuple[float, np.ndarray]:
    """Median seconds per ray of intersect_many over `repeats` runs, and the distances."""
    if len(o) == 0:
        return float("nan"), np.empty(0)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        t, _ = cs.intersect_many(o, d)
        times.append(time.perf_counter() - t0)
    return float(np.median(times)) / len(o), t


def measure(blob: lt.Blob, n_rays: int, repeats: int = 5, rays=None) -> dict:
    cs = build_core_scene(lt.Scene(objects=[blob.replace(material="default")]))
    o, d = rays(n_rays, 7) if rays is not None else rays_at(blob, n_rays, 7)
    cs.intersect_many(o[:64], d[:64])  # warm up
    tpr, t = median_time(cs, o, d, repeats)
    hit = np.isfinite(t)
    t_hit, _ = median_time(cs, o[hit], d[hit], repeats)
    t_miss, _ = median_time(cs, o[~hit], d[~hit], repeats)
    return {"us_per_ray": tpr * 1e6, "hit_fraction": float(hit.mean()), "us_per_hit": t_hit * 1e6,
            "us_per_miss": t_miss * 1e6, "t": t}


def main() -> dict:
    rows = []
    for n in SIZES:
        per_method = {}
        for method in ("zones", "exact"):
            blob = random_blob(n, seed=1, method=method, spacing=SPACING)
            t0 = time.perf_counter()
            build_core_scene(lt.Scene(objects=[blob.replace(material="default")]))
            build = time.perf_counter() - t0
            rays = 20000 if method == "zones" else 4000
            m = measure(blob, rays)
            per_method[method] = m
            rows.append({"sources": n, "method": method, "us_per_ray": m["us_per_ray"],
                         "us_per_hit": m["us_per_hit"], "us_per_miss": m["us_per_miss"],
                         "hit_fraction": m["hit_fraction"], "build_s": build, "rays": rays})
            print(f"{n:6d} {method:6s} {m['us_per_ray']:9.2f} us/ray  (hit {m['us_per_hit']:8.2f}, "
                  f"miss {m['us_per_miss']:7.2f})  hits {m['hit_fraction']:.3f}  build {build:.3f} s")
        # exact against zones at 64 zones, on the exact rows' rays
        blob = random_blob(n, seed=1, method="zones", zones=64, spacing=SPACING)
        cs = build_core_scene(lt.Scene(objects=[blob.replace(material="default")]))
        o, d = rays_at(blob, rays, 7)
        tz, _ = cs.intersect_many(o, d)
        te = per_method["exact"]["t"]
        both = np.isfinite(te) & np.isfinite(tz)
        agree = float((np.isfinite(te) == np.isfinite(tz)).mean())
        dmax = float(np.abs(te[both] - tz[both]).max() / blob.radius) if both.any() else float("nan")
        rows[-1].update({"agree_with_zones64": agree, "max_distance_vs_zones64_R": dmax,
                         "zones64_hit_fraction": float(np.isfinite(tz).mean())})
        print(f"{'':6s} exact vs zones=64: agree on {agree:.4f} of rays, max |t_exact - t_zones| {dmax:.3f} R")
    base = {m: next(r["us_per_ray"] for r in rows if r["method"] == m and r["sources"] == 1)
            for m in ("zones", "exact")}
    for r in rows:
        r["relative_to_1"] = r["us_per_ray"] / base[r["method"]]
    cloud = measure_cloud()
    images = measure_cloud_images()
    from benchmarks.particles import cpu_model, kernel_module
    record = {"date": date.today().isoformat(), "machine": platform.machine(), "cpu": cpu_model(),
              "module": kernel_module(),
              "processor": platform.processor(), "threads": 1, "rows": rows, "cloud": cloud,
              "cloud_images": images}
    OUT.mkdir(exist_ok=True)
    (OUT / "blob_scaling.json").write_text(json.dumps(record, indent=2))
    lines = [f"# Blob cost versus sources ({record['date']}, {record['machine']}, 1 thread)", "",
             f"CPU: {record['cpu']}; kernel module {record['module']}; the machine was "
             "shared with other work (ratios are within one run).", "",
             "Zones: 20000 rays per row, exact: 4000; times are medians of 5 repeats on a shared machine.",
             "",
             "| sources | method | us / ray | us / hit ray | us / missed ray | x (1 source) | hit fraction "
             "| agrees with zones=64 | max dist. to zones=64 (R) |",
             "|---:|---|---:|---:|---:|---:|---:|---:|---:|"]
    for r in rows:
        extra = (f"{r['agree_with_zones64']:.4f} | {r['max_distance_vs_zones64_R']:.3f}"
                 if "agree_with_zones64" in r else " | ")
        lines.append(f"| {r['sources']} | {r['method']} | {r['us_per_ray']:.2f} | {r['us_per_hit']:.2f} "
                     f"| {r['us_per_miss']:.2f} | {r['relative_to_1']:.1f} | {r['hit_fraction']:.3f} | {extra} |")
    lines += ["", "Same-shape cloud (radius 0.25 / sqrt(n), 4000 rays per row):", "",
              "| sources | method | us / ray | us / hit ray | us / missed ray | x (100 sources) | hit fraction |",
              "|---:|---|---:|---:|---:|---:|---:|"]
    for r in cloud:
        lines.append(f"| {r['sources']} | {r['method']} | {r['us_per_ray']:.2f} | {r['us_per_hit']:.2f} "
                     f"| {r['us_per_miss']:.2f} | {r['relative_to_100']:.1f} | {r['hit_fraction']:.3f} |")
    lines += ["", f"Same-shape cloud, whole image ({IMAGE_SIZE[0]}x{IMAGE_SIZE[1]}, {IMAGE_SPP} spp, one thread: "
              "camera rays, shading normals, shadow rays, and the kernel scene's build; median of "
              f"{images[0]['repeats']} repeats interleaved over the rows; wall time and the process's CPU time):", "",
              "| sources | method | image, wall (s) | x (100 sources) | image, CPU (s) | x (100 sources) |",
              "|---:|---|---:|---:|---:|---:|"]
    for r in images:
        lines.append(f"| {r['sources']} | {r['method']} | {r['image_s']:.3f} | {r['relative_to_100']:.2f} "
                     f"| {r['image_cpu_s']:.3f} | {r['cpu_relative_to_100']:.2f} |")
    (OUT / "blob_scaling.md").write_text("\n".join(lines) + "\n")
    plot(rows)
    return record


def measure_cloud() -> list:
    """The same-shape cloud at CLOUD_SIZES, both methods; times relative to 100 sources."""
    rows = []
    for n in CLOUD_SIZES:
        for method in ("zones", "exact"):
            m = measure(random_cloud(n, seed=1, method=method), 4000, rays=cloud_rays)
            rows.append({"sources": n, "method": method, "us_per_ray": m["us_per_ray"],
                         "us_per_hit": m["us_per_hit"], "us_per_miss": m["us_per_miss"],
                         "hit_fraction": m["hit_fraction"]})
            print(f"cloud {n:6d} {method:6s} {m['us_per_ray']:9.2f} us/ray  (hit {m['us_per_hit']:8.2f}, "
                  f"miss {m['us_per_miss']:7.2f})  hits {m['hit_fraction']:.3f}")
    for r in rows:
        first = next(x for x in rows if x["method"] == r["method"])
        r["relative_to_100"] = r["us_per_ray"] / first["us_per_ray"]
    return rows


IMAGE_SIZE = (160, 120)
IMAGE_SPP = 4


def cloud_scene(n: int, method: str) -> lt.Scene:
    """The same-shape cloud seen along the rays of cloud_rays, framed by the
    image (its disc fills the frame's height), diffuse under one point light."""
    blob = random_cloud(n, seed=1, method=method, material="blob")
    return lt.Scene(width=IMAGE_SIZE[0], height=IMAGE_SIZE[1],
                    camera=lt.Camera(position=(3.0, 2.0, -10.0), look_at=(0.0, 0.0, 0.0), fov=16.0),
                    materials={"blob": lt.Material(diffuse=(0.8, 0.5, 0.3), specular=0.3, shininess=40.0)},
                    objects=[blob], lights=[lt.PointLight(position=(6.0, 8.0, -8.0))],
                    environment=lt.Environment.constant((0.2, 0.25, 0.3)), precision="double")


def measure_cloud_images(repeats: int = 5) -> list:
    """Render time of the same-shape cloud's image (IMAGE_SIZE, IMAGE_SPP spp,
    one thread, camera rays and shadow rays): the acceptance's per-image cost.
    The repeats are interleaved over the sizes and methods (a shared machine's
    load then falls on all of them alike), and both the wall time and the
    process's CPU time are kept (one render thread: CPU time leaves out the
    time the machine gave to other work)."""
    scenes = {(n, m): cloud_scene(n, m) for n in CLOUD_SIZES for m in ("zones", "exact")}
    for scene in scenes.values():
        lt.render(scene.replace(width=16, height=12), spp=1, threads=1)  # warm up
    wall = {k: [] for k in scenes}
    cpu = {k: [] for k in scenes}
    for _ in range(repeats):
        for k, scene in scenes.items():
            t0, c0 = time.perf_counter(), time.process_time()
            lt.render(scene, spp=IMAGE_SPP, threads=1)
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    rows = []
    for (n, method) in scenes:
        rows.append({"sources": n, "method": method, "image_s": float(np.median(wall[(n, method)])),
                     "image_cpu_s": float(np.median(cpu[(n, method)])), "repeats": repeats})
        print(f"cloud image {n:6d} {method:6s} {rows[-1]['image_s']:.3f} s wall, "
              f"{rows[-1]['image_cpu_s']:.3f} s CPU")
    for r in rows:
        first = next(x for x in rows if x["method"] == r["method"])
        r["relative_to_100"] = r["image_s"] / first["image_s"]
        r["cpu_relative_to_100"] = r["image_cpu_s"] / first["image_cpu_s"]
    return rows


def plot(rows: list) -> None:
    """Time per ray against sources, both methods, with linear growth for scale
    (also redrawn from the JSON by benchmarks/run.py --reuse)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return
    fig, ax = plt.subplots(figsize=(5, 3.8))
    for m, marker in (("zones", "o"), ("exact", "s")):
        rs = [r for r in rows if r["method"] == m]
        ax.loglog([r["sources"] for r in rs], [r["us_per_ray"] for r in rs], marker=marker, label=m)
    xs = [1, 10000]
    base = [r for r in rows if r["method"] == "zones"][0]["us_per_ray"]
    ax.loglog(xs, [base * x for x in xs], "k:", label="linear growth")
    ax.set_xlabel("sources")
    ax.set_ylabel("time per ray (us)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(OUT / "blob_scaling.png", dpi=110)
    plt.close(fig)


if __name__ == "__main__":
    main()
