"""Samples per second per scene, thread scaling, image-size and spp scaling,
and the zone-count knob (image error against the exact blob versus time).

    python -m benchmarks.throughput [--quick]

Ratios are measured within this one run; absolute numbers depend on the
machine and on its load, which is recorded with every row.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

import lentis as lt

from benchmarks.machine import describe

ROOT = Path(__file__).resolve().parent.parent
OUT = Path(__file__).parent / "results"
SCENES = ("codermind4", "dof", "glass", "blobs")


def load(name: str, width: int, height: int) -> lt.Scene:
    return lt.load_scene(ROOT / "scenes" / f"{name}.toml").replace(width=width, height=height)


def measure(scene: lt.Scene, spp: int, threads: int, repeats: int = 2, **kw) -> dict:
    best = None
    for _ in range(repeats):
        r = lt.Renderer(scene, threads=threads, **kw)
        t0 = time.perf_counter()
        r.step(spp)
        dt = time.perf_counter() - t0
        if best is None or dt < best:
            best = dt
    n = scene.width * scene.height * spp
    return {"seconds": best, "samples_per_second": n / best, "load": os.getloadavg()[0]}


def api_overhead(width: int = 640, height: int = 480) -> dict:
    """lt.render's time over the kernel's own render pass at 1 spp on a large
    uniform image: what the Python side adds (it once sorted H*W rows per step,
    6.2 s against the kernel's 0.36 s at 2000 x 1500)."""
    from lentis.render import build_core_scene
    scene = lt.Scene(width=width, height=height, environment=lt.Environment.constant(0.5))
    buf = np.zeros((height, width, 3))
    cs = build_core_scene(scene)
    t0 = time.perf_counter()
    cs.render_pass(buf, sample_begin=0, sample_end=1, seed=0, threads=2)
    kernel = time.perf_counter() - t0
    t0 = time.perf_counter()
    lt.render(scene, spp=1, threads=2, progress=False)
    api = time.perf_counter() - t0
    return {"width": width, "height": height, "kernel_seconds": kernel, "api_seconds": api,
            "api_over_kernel": api / kernel}


def main(quick: bool = False) -> dict:
    w, h = (80, 60) if quick else (160, 120)
    spp = 4 if quick else 16
    rows = []
    for name in SCENES:
        scene = load(name, w, h)
        lt.render(scene, spp=1)  # warm up
        for threads in (1, 2):
            m = measure(scene, spp, threads)
            rows.append({"scene": name, "threads": threads, "width": w, "height": h, "spp": spp, **m})
            print(f"{name:11s} {threads} thread(s): {m['samples_per_second'] / 1e6:6.3f} M samples/s")
    scaling = {}
    for name in SCENES:
        one = next(r for r in rows if r["scene"] == name and r["threads"] == 1)
        two = next(r for r in rows if r["scene"] == name and r["threads"] == 2)
        scaling[name] = two["samples_per_second"] / one["samples_per_second"]
    sizes = []
    for (sw, sh) in ((80, 60), (160, 120), (320, 240)) + (() if quick else ((640, 480),)):
        m = measure(load("codermind4", sw, sh), 2 if quick else 4, 2, repeats=1)
        sizes.append({"width": sw, "height": sh, **m})
    spps = []
    for s in (1, 4, 16) + (() if quick else (64,)):
        m = measure(load("codermind4", w, h), s, 2, repeats=1)
        spps.append({"spp": s, **m})
    # zones knob on the blobs scene: image error against the exact method
    blobs = load("blobs", w, h)
    blob_i = next(i for i, o in enumerate(blobs.objects) if isinstance(o, lt.Blob))

    def with_blob(**changes):
        objs = list(blobs.objects)
        objs[blob_i] = objs[blob_i].replace(**changes)
        return blobs.replace(objects=objs)

    ref_spp = 16 if quick else 64
    ref = lt.render(with_blob(method="exact"), spp=ref_spp, seed=1)
    zones = []
    for z in (4, 10, 16, 32, 64):
        sc = with_blob(zones=z)
        t0 = time.perf_counter()
        img = lt.render(sc, spp=ref_spp, seed=1)
        dt = time.perf_counter() - t0
        zones.append({"zones": z, "seconds": dt, "rmse_vs_exact": float(np.sqrt(np.mean((img - ref) ** 2))),
                      "load": os.getloadavg()[0]})
    t0 = time.perf_counter()
    lt.render(with_blob(method="exact"), spp=ref_spp, seed=1)
    zones.append({"zones": "exact", "seconds": time.perf_counter() - t0, "rmse_vs_exact": 0.0,
                  "load": os.getloadavg()[0]})
    record = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
              "machine": {"uname_m": platform.machine(), "nproc": os.cpu_count(), "cpu": describe()},
              "quick": quick, "api_overhead": api_overhead(), "scenes": rows, "thread_scaling": scaling, "image_size": sizes, "spp": spps,
              "zones": zones, "zones_spp": ref_spp}
    OUT.mkdir(exist_ok=True)
    if not quick:
        (OUT / "throughput.json").write_text(json.dumps(record, indent=2))
    return record


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    main(ap.parse_args().quick)
