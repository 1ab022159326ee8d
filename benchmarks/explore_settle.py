"""How long the explore panel takes to settle after a control moves.

The browser tests (tests/test_explore_browser.py) assert that the panel
settles: the image on display is the final stage of the last control state and
no render is left running. How long that takes depends on the CPU, so it is a
figure here, named with its CPU, and never a bound in a test.

This drives the panel's Python side without a browser, as the notebook does:
``explore(scenes/dof.toml at 320x180, spp=16, physical=True)`` with the
denoiser off and on, then a series of control changes like a slow drag
(several values 60 ms apart); the time is from the last change to the final
image of the last state. Median and max of `--rounds` drags per control.

    python -m benchmarks.explore_settle [--rounds 5]

Writes ``benchmarks/results/explore_settle.md`` and ``.json``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from datetime import datetime, timezone
from pathlib import Path

import lentis as lt
from lentis.notebook import explore

from benchmarks.machine import describe, line

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "benchmarks" / "results"
W, H, SPP = 320, 180, 16
STEPS = 8           # values per drag, as the browser test's drags
PAUSE = 0.06        # seconds between them


def _drags(ex) -> dict:
    """control name -> a function setting its k-th value of a drag."""
    f0, n0 = ex.state["focus_distance"], ex.f_number_value()
    return {"focus": lambda k: ex.set(focus_distance=f0 * (1 + 0.02 * (k + 1))),
            "f-number": lambda k: ex.set(aperture=ex.focal_length_mm() / 1000 / (2 * n0 * 2 ** (0.25 * (k + 1)))),
            "blades": lambda k: ex.set(blades=3 + (k % 5))}


def _settle(ex, drag) -> float:
    for k in range(STEPS):
        drag(k)
        time.sleep(PAUSE)
    t_last = time.monotonic()
    if not ex.wait(600):
        raise RuntimeError("the panel did not settle in 600 s")
    want = ex.settings
    assert ex.shown["settings"] == want and ex.shown["stage"] == "final"
    return time.monotonic() - t_last


def main(rounds: int = 5) -> dict:
    scene = lt.load_scene(ROOT / "scenes" / "dof.toml").replace(width=W, height=H)
    rec = {"date": datetime.now(timezone.utc).isoformat(timespec="seconds"), "cpu": describe(),
           "size": [W, H], "spp": SPP, "rounds": rounds, "rows": []}
    for denoise in (False, True):
        ex = explore(scene, spp=SPP, physical=True, threads=2, denoise=denoise)
        try:
            ex.wait(600)
            for name, drag in _drags(ex).items():
                times = [_settle(ex, drag) for _ in range(rounds)]
                rec["rows"].append({"control": name, "denoise": denoise, "median_s": statistics.median(times),
                                    "max_s": max(times)})
                print(f"{name:9s} denoise={denoise!s:5s} median {statistics.median(times):.2f} s "
                      f"max {max(times):.2f} s")
        finally:
            ex.close()
    OUT.mkdir(exist_ok=True)
    (OUT / "explore_settle.json").write_text(json.dumps(rec, indent=1))
    L = [f"# Explore panel: seconds from the last control change to the settled image ({rec['date'][:10]})", "",
         f"{line(rec['cpu'])}. scenes/dof.toml at {W}x{H}, {SPP} spp, 2 threads, drags of {STEPS} values "
         f"{PAUSE * 1000:.0f} ms apart, {rounds} drags per control; the panel's Python side without a browser "
         "(`python -m benchmarks.explore_settle`).", "",
         "| control | denoise | median s | max s |", "|---|---|---:|---:|"]
    L += [f"| {r['control']} | {'on' if r['denoise'] else 'off'} | {r['median_s']:.2f} | {r['max_s']:.2f} |"
          for r in rec["rows"]]
    (OUT / "explore_settle.md").write_text("\n".join(L) + "\n")
    return rec


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=5)
    main(ap.parse_args().rounds)
