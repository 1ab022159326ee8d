"""The kernel modules per instruction set against each other, in one run.

Each module the CPU runs (lentis._native: baseline SSE2, AVX2, AVX-512), in
each precision built, renders the Mitsuba comparison's scenes A and A2 (a glass sphere in a
lat-long environment, pinhole and thin lens: packets in the wider modules),
the bundled scenes (codermind4, dof, glass and blobs: also in packets there,
each lane asking the scene for its closest hit where it has blobs or more
than eight bounded objects; blobs only in double) and casts rays at the same-shape exact-blob cloud
of blob_scaling, in its own Python process (LENTIS_ISA),
alternating modules for `--rounds` rounds and keeping the least CPU time of
each (one thread, so the other core's load matters little). Images are
hashed: the modules that do not fuse multiply-adds must give the baseline's
bits (the fused ones agree within noise: tests/test_build.py). Lane
occupancy: on A and codermind4 (320x240, 16 spp, each module's own
packets), by depth, the packets still running and their live lanes.

    python -m benchmarks.isa [--rounds 3]

Writes ``benchmarks/results/isa.md`` and ``isa.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from datetime import date
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
OUT = Path(__file__).parent / "results"

PROBE = r"""
import hashlib, json, sys, time
import numpy as np
import lentis as lt
sys.path.insert(0, sys.argv[1])
from benchmarks.blob_scaling import cloud_rays
from lentis.generators import random_cloud
from lentis.render import build_core_scene
from benchmarks.mitsuba_compare import lentis_scene
out = {"isa": lt.build_info()["isa"], "rows": {}, "occupancy": {}}
def cpu(f):
    f(); t0 = time.process_time(); r = f(); return time.process_time() - t0, r
scenes = [(n, lentis_scene(n, 160, 120)) for n in ("A", "A2")]
scenes += [(n, lt.load_scene(f"{sys.argv[1]}/scenes/{n}.toml").replace(width=160, height=120))
           for n in ("codermind4", "dof", "glass", "blobs")]
for name, sc in scenes:
    for precision in lt.build_info()["precisions_built"]:
        if precision == "float" and lt.precision.float_unable(sc):
            continue
        s = sc.replace(precision=precision)
        dt, (img, st) = cpu(lambda: lt.render(s, spp=16, threads=1, progress=False, return_stats=True))
        out["rows"][f"{name} {precision}"] = {"us_per_sample": dt / (160 * 120 * 16) * 1e6, "kernel": st["kernel"],
                                               "hash": hashlib.sha1(img.tobytes()).hexdigest()[:12]}
o, d = cloud_rays(1000, 7)
for n in (100, 1000, 10000):
    cs = build_core_scene(lt.Scene(objects=[random_cloud(n, seed=1, method="exact").replace(material="default")]))
    dt, (t, _) = cpu(lambda: cs.intersect_many(o, d))
    out["rows"][f"exact cloud {n}"] = {"us_per_sample": dt / len(o) * 1e6, "kernel": "rays",
                                       "hash": hashlib.sha1(np.nan_to_num(t, posinf=-1).tobytes()).hexdigest()[:12]}
def occupancy(sc, precision):
    cs = build_core_scene(sc.replace(width=320, height=240, precision=precision))
    buf = np.zeros((240, 320, 3))
    st = cs.render_pass(buf, sample_begin=0, sample_end=16, seed=0, threads=1)
    P, A = st["packets_at_depth"], st["lanes_alive_at_depth"]
    mod = sys.modules[type(cs).__module__]
    return {"module": mod.__name__, "lanes": mod.LANES, "packets_at_depth": P, "lanes_alive_at_depth": A}
for name, sc in scenes:
    if name in ("A", "codermind4"):
        for precision in lt.build_info()["precisions_built"]:
            if not (precision == "float" and lt.precision.float_unable(sc)):
                out["occupancy"][f"{name} {precision}"] = occupancy(sc, precision)
out["fused"] = {p: sys.modules[type(build_core_scene(scenes[0][1].replace(precision=p))).__module__].FUSED
                for p in lt.build_info()["precisions_built"]}
print(json.dumps(out))
"""


def probe(isa: str) -> dict:
    env = dict(os.environ, LENTIS_ISA=isa)
    out = subprocess.run([sys.executable, "-c", PROBE, str(ROOT)], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(rounds: int = 3) -> dict:
    from lentis import _native
    from benchmarks.machine import describe, line
    isas = [i for i in _native.isas_built() if i in _native.isas_supported()]
    best: dict = {}
    occupancy: dict = {}
    fused: dict = {}
    for _ in range(rounds):
        for isa in isas:
            got = probe(isa)
            occupancy[isa], fused[isa] = got["occupancy"], got["fused"]
            for name, row in got["rows"].items():
                cur = best.setdefault(isa, {}).get(name)
                if cur is None or row["us_per_sample"] < cur["us_per_sample"]:
                    best[isa][name] = row
    cpu = describe()
    res = {"date": str(date.today()), "cpu": cpu, "rounds": rounds, "isas": isas, "best": best,
           "occupancy": occupancy, "fused": fused}
    OUT.mkdir(exist_ok=True)
    (OUT / "isa.json").write_text(json.dumps(res, indent=1))
    names = list(best[isas[0]])
    L = [f"# Kernel modules per instruction set ({res['date']})", "",
         f"{line(cpu)}; one thread, least CPU time of "
         f"{rounds} alternating rounds. Scenes: 160x120, 16 spp, µs per sample; exact cloud: 1,000 rays, "
         "µs per ray.", "",
         "| scene | " + " | ".join(isas) + " | " + " | ".join(f"{i} / baseline" for i in isas[1:])
         + " | traced as (" + ", ".join(isas) + ") | bits of the baseline |",
         "|---|" + "---:|" * (2 * len(isas) - 1) + "---|---|"]
    for n in names:
        t = [best[i][n]["us_per_sample"] for i in isas]
        prec = n.rsplit(" ", 1)[-1]
        bits = [("same" if best[i][n]["hash"] == best[isas[0]][n]["hash"]
                 else "differ (fused)" if fused[i].get(prec, True) else "DIFFER") for i in isas[1:]]
        L.append(f"| {n} | " + " | ".join(f"{x:.3f}" for x in t) + " | "
                 + " | ".join(f"{t[0] / x:.2f}x" for x in t[1:]) + " | "
                 + ", ".join(best[i][n]["kernel"] for i in isas) + f" | {', '.join(bits) or '-'} |")
    L += ["", "Speed-ups are baseline time / module time (µs per sample, or per ray for the cloud). \"packet\": "
          "the camera paths traced as many at a time as the module's vector holds (four floats or two doubles for "
          "SSE2, twice that for AVX2, four times for AVX-512; two-lane modules do not trace packets) with the camera rays, samples, closest hits, specular "
          "vertices, local shading with its shadow rays and one environment lookup per packet in vector lanes "
          "(cpp/packet.hpp); \"scalar\": one path at a time, where only the 64-byte "
          "sums over exact-blob sources are vector code, so the wider modules gain little there. Each module is "
          "forced here (LENTIS_ISA); by default a scene with blobs renders in the widest module up to AVX2 "
          "(lentis._native.core_for), the others in the widest."]
    L += ["", "## Lane occupancy", "",
          "By depth (path vertex), on 320x240 at 16 spp, one render in each module that traces packets: the "
          "share of the packets still running, and the live lanes of those as a share of their lanes (a "
          "packet runs until its last lane's path ends).", "",
          "| scene | module | lanes | " + " | ".join(f"depth {d}" for d in range(8)) + " |",
          "|---|---|---:|" + "---|" * 8]
    for isa in isas:
        for key, o in occupancy[isa].items():
            P, A = o["packets_at_depth"], o["lanes_alive_at_depth"]
            if not P:
                continue
            cells = [f"{P[d] / P[0]:.0%} / {A[d] / (P[d] * o['lanes']):.0%}" if d < len(P) else "-" for d in range(8)]
            L.append(f"| {key} | `{o['module'].rsplit('.', 1)[-1]}` | {o['lanes']} | " + " | ".join(cells) + " |")
    (OUT / "isa.md").write_text("\n".join(L) + "\n")
    print("\n".join(L))
    return res


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=3)
    main(ap.parse_args().rounds)
