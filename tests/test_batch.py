"""Batch rendering (lentis.render_many) and parameter sweeps (lentis.sweep).

Acceptance: a process pool and a local Dask cluster give the images of serial
lentis.render calls bit for bit; a run stopped part way (by a callback, or
killed with SIGKILL) resumes without re-rendering what it finished.
"""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import lentis as lt
from lentis.batch import (BatchResult, Sweep, item_seed, read_manifest, render_many, scene_hash, set_path,
                          sweep)
from lentis.generators import glass_grid, random_blobs

from conftest import REPO

SPP = 4


def blobs(k=4, size=(24, 18), sources=6):
    return [(f"b{i}", random_blobs(sources, seed=i, width=size[0], height=size[1])) for i in range(k)]


def manifest_lines(out):
    return [json.loads(line) for line in (out / "manifest.jsonl").read_text().splitlines() if line.strip()]


def assert_matches_serial(res, items, out, spp=SPP):
    assert len(res) == len(items)
    for (name, scene), entry in zip(items, res):
        assert entry["name"] == name and entry["status"] == "ok"
        ref = lt.render(scene, spp=spp, seed=entry["seed"], threads=1)
        img = lt.read_image(out / entry["outputs"]["exr"])
        assert img.dtype == np.float32 and np.array_equal(img, ref), name


# --------------------------------------------------------------------------
# sweep
# --------------------------------------------------------------------------

def test_sweep_is_the_cartesian_product(codermind4):
    sw = sweep(codermind4, {"camera.aperture": [0.0, 2.5, 5.0]}, width=[64, 128])
    assert isinstance(sw, Sweep) and len(sw) == 6
    assert sw.names[:3] == ["aperture=0.0_width=64", "aperture=0.0_width=128", "aperture=2.5_width=64"]
    for (name, scene), p in zip(sw, sw.params):
        assert scene.camera.aperture == p["camera.aperture"] and scene.width == p["width"]
        assert scene.height == codermind4.height and scene.objects == codermind4.objects
    assert sw[5][0] == "aperture=5.0_width=128" and len(sw[1:3]) == 2
    assert "6 scenes" in repr(sw)
    assert codermind4.camera.aperture == pytest.approx(5.6419, abs=1e-4)   # the base is unchanged


def test_sweep_paths(codermind4):
    sw = sweep(codermind4, {"objects[1].radius": [90.0], 'objects["glass blob"].zones': [20],
                            "materials.glass.ior": [1.5], "lights[-1].intensity": [2.0],
                            "camera.position[2]": [10.0], "objects.0.material": ["glass"]})
    (name, s), = sw
    assert s.objects[1].radius == 90 and s.objects[3].zones == 20 and s.materials["glass"].ior == 1.5
    assert s.lights[1].intensity == 2.0 and s.camera.position == (320.0, 240.0, 10.0)
    assert s.objects[0].material == "glass"
    assert name == "radius=90.0_zones=20_ior=1.5_intensity=2.0_position.2=10.0_material=glass"
    # keyword axes with __ for dots; colliding short labels fall back to the full path
    sw = sweep(codermind4, camera__fov=[60, 90], objects__1__radius=[10.0])
    assert sw.names == ["fov=60_radius=10.0", "fov=90_radius=10.0"]
    sw = sweep(codermind4, {"objects[0].radius": [1.0], "objects[1].radius": [2.0]})
    assert sw.names == ["objects.0.radius=1.0_objects.1.radius=2.0"]
    assert sweep(codermind4, prefix="x_", width=[8]).names == ["x_width=8"]
    # whole objects as values: named by type and a digest of the value
    glass = [lt.Material(ior=n, transmission=1.0) for n in (1.33, 1.5)]
    sw = sweep(codermind4, {"materials.glass": glass})
    assert [s.materials["glass"] for s in sw.scenes] == glass
    assert sw.names[0].startswith("glass=Material-") and sw.names[0] != sw.names[1]
    assert sweep(codermind4).names == ["base"]


def test_set_path_changes_an_object_at_once(codermind4):
    # orthographic needs a film width: both fields change in one validated replace
    s = set_path(codermind4, {"camera.projection": "orthographic", "camera.width": 640.0,
                              "camera.aperture": 0.0})
    assert s.camera.projection == "orthographic" and s.camera.width == 640.0
    with pytest.raises(ValueError, match="camera.width"):
        set_path(codermind4, {"camera.projection": "orthographic"})


@pytest.mark.parametrize("axes,message", [
    ({"camera.apertur": [1]}, "Camera has no field 'apertur'"),
    ({"objects[9].radius": [1]}, r"index out of range \(4 elements\)"),
    ({'objects["nope"].radius': [1]}, "no element named 'nope'"),
    ({"materials.nope.ior": [1]}, "no entry 'nope'"),
    ({"camera..fov": [1]}, "malformed path"),
    ({"3d": [1]}, "malformed path"),
    ({"width": []}, "no values"),
    ({"width": 64}, "must be a list"),
    ({"width": [64, 64]}, "appears twice"),
    ({"camera": [None], "camera.fov": [1]}, "contains another axis|inside another axis"),
    ({"width.x": [1]}, "cannot set a part of a int"),
    ({"camera.fov": [60, 200]}, r"sweep fov=200: camera.fov: must be < 180"),
    ({"camera.aperture": [-1.0]}, "camera.aperture: must be >= 0"),
])
def test_sweep_errors(codermind4, axes, message):
    with pytest.raises(ValueError, match=message):
        sweep(codermind4, axes)


def test_item_seed_and_scene_hash(codermind4):
    assert item_seed(0, "a") == item_seed(0, "a") != item_seed(0, "b") != item_seed(1, "b")
    assert 0 <= item_seed(123, "x") < 2 ** 63
    h = scene_hash(codermind4)
    assert len(h) == 64 and h == scene_hash(lt.load_scene(REPO / "scenes" / "codermind4.toml"))
    assert h != scene_hash(codermind4.replace(width=641))
    # image environments hash by content, not by file name
    img = np.ones((4, 8, 3), np.float32)
    a = codermind4.replace(environment=lt.Environment.latlong(img))
    img2 = img.copy()
    img2[0, 0, 0] = 2
    assert scene_hash(a) == scene_hash(codermind4.replace(environment=lt.Environment.latlong(img.copy())))
    assert scene_hash(a) != scene_hash(codermind4.replace(environment=lt.Environment.latlong(img2)))


# --------------------------------------------------------------------------
# render_many: identical to serial renders
# --------------------------------------------------------------------------

def test_process_pool_matches_serial_render(tmp_path):
    items = blobs(4)
    res = render_many(items, tmp_path, spp=SPP, seed=7, executor="process", workers=2, progress=False)
    assert isinstance(res, BatchResult) and res.rendered == 4 and res.cached == 0
    assert_matches_serial(res, items, tmp_path)
    assert len({e["pid"] for e in res}) <= 2
    for (name, scene), e in zip(items, res):
        assert e["seed"] == item_seed(7, name) and e["spp"] == SPP and e["samples"] == 24 * 18 * SPP
        assert e["scene_hash"] == scene_hash(scene) and e["threads"] == 1
        assert lt.load_scene(tmp_path / e["scene"]) == scene
        png = lt.read_image(tmp_path / e["outputs"]["png"])
        ref = lt.tonemap(lt.read_image(tmp_path / e["outputs"]["exr"]), exposure="auto")
        np.testing.assert_array_equal(np.round(png * 255), np.round(np.clip(ref, 0, 1) * 255))
    assert [e["name"] for e in manifest_lines(tmp_path)] != [] and len(manifest_lines(tmp_path)) == 4
    assert res.samples == 4 * 24 * 18 * SPP and res.samples_per_second > 0 and res.scenes_per_second > 0


def test_default_is_a_thread_pool_in_this_process(tmp_path):
    items = blobs(3)
    res = render_many(items, tmp_path, spp=SPP, seed=5, workers=2, progress=False)
    assert res.rendered == 3 and {e["pid"] for e in res} == {os.getpid()}
    assert_matches_serial(res, items, tmp_path)


def test_default_needs_no_main_guard(tmp_path):
    # the README's "Scripts" block as a plain script: no `if __name__ == "__main__":`
    script = tmp_path / "plain.py"
    script.write_text(textwrap.dedent(f"""
        import lentis as lt
        from lentis.generators import random_blobs
        res = lt.render_many([random_blobs(4, seed=i, width=16, height=12) for i in range(3)],
                             {str(tmp_path / "out")!r}, spp=2, progress=False)
        print(res.rendered)
    """))
    run = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == "3" and run.stderr == ""


def test_dask_cluster_matches_serial_render(tmp_path):
    distributed = pytest.importorskip("distributed")
    items = blobs(4)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=50) as cluster, distributed.Client(cluster) as client:
        res = render_many(items, tmp_path, spp=SPP, seed=3, executor=client, progress=False)
        assert res.rendered == 4
        assert_matches_serial(res, items, tmp_path)
        # the images can also travel back to be written here
        res2 = render_many(items, tmp_path / "client", spp=SPP, seed=3, executor=client, write="client",
                           progress=False)
    for a, b in zip(res, res2):
        assert np.array_equal(lt.read_image(tmp_path / a["outputs"]["exr"]),
                              lt.read_image(tmp_path / "client" / b["outputs"]["exr"]))


def test_thread_pool_client_writes_and_aovs(tmp_path):
    items = [("grid", glass_grid(1, 2, width=20, height=16))] + blobs(2)
    res = render_many(items, tmp_path, spp=2, executor="thread", workers=2, threads=1, write="client",
                      aovs=True, formats=("exr", "hdr", "jpg"), progress=False)
    assert_matches_serial(res, items, tmp_path, spp=2)
    for (name, scene), e in zip(items, res):
        assert set(e["outputs"]) == {"exr", "hdr", "jpg", "aovs"}
        with np.load(tmp_path / e["outputs"]["aovs"]) as z:
            ref = lt.render_aovs(scene)
            for k in ("depth", "normal", "object"):
                np.testing.assert_array_equal(z[k], ref[k])
    # no temporary files are left behind
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_seeds_same_and_explicit(tmp_path):
    scene = random_blobs(4, seed=1, width=16, height=12)
    res = render_many([("x", scene), ("y", scene, 99)], tmp_path, spp=2, seed=5, same_seed=True,
                      executor="serial", progress=False, formats=("exr",))
    assert [e["seed"] for e in res] == [5, 99]
    assert_matches_serial(res, [("x", scene), ("y", scene)], tmp_path, spp=2)
    # plain scenes are named by position; a mapping works too
    res = render_many([scene, scene], tmp_path / "plain", spp=1, executor="serial", progress=False,
                      formats=("exr",))
    assert [e["name"] for e in res] == ["scene0000", "scene0001"] and res[0]["seed"] != res[1]["seed"]
    res = render_many({"m": scene}, tmp_path / "map", spp=1, executor="serial", progress=False, formats=("exr",))
    assert res[0]["name"] == "m"


# --------------------------------------------------------------------------
# resume
# --------------------------------------------------------------------------

def mtimes(out, res, fmt="exr"):
    return {e["name"]: os.stat(out / e["outputs"][fmt]).st_mtime_ns for e in res}


def test_resume_rerenders_only_a_deleted_output(tmp_path):
    items = blobs(4)
    first = render_many(items, tmp_path, spp=SPP, executor="serial", progress=False)
    before = mtimes(tmp_path, first)
    time.sleep(0.01)
    (tmp_path / first[2]["outputs"]["png"]).unlink()
    again = render_many(items, tmp_path, spp=SPP, executor="process", workers=2, progress=False)
    assert again.rendered == 1 and again.cached == 3
    assert [e.get("cached", False) for e in again] == [True, True, False, True]
    after = mtimes(tmp_path, again)
    assert {n for n in before if before[n] != after[n]} == {"b2"}
    lines = manifest_lines(tmp_path)
    assert [e["name"] for e in lines] == [e["name"] for e in first] + ["b2"]
    assert_matches_serial(again, items, tmp_path)
    # nothing to do the third time
    third = render_many(items, tmp_path, spp=SPP, executor="process", progress=False)
    assert third.rendered == 0 and third.cached == 4 and len(manifest_lines(tmp_path)) == 5


def test_resume_rerenders_changed_scenes_and_settings(tmp_path):
    items = blobs(3)
    render_many(items, tmp_path, spp=SPP, executor="serial", progress=False)
    changed = [items[0], (items[1][0], items[1][1].replace(width=20)), items[2]]
    res = render_many(changed, tmp_path, spp=SPP, executor="serial", progress=False)
    assert [e.get("cached", False) for e in res] == [True, False, True]
    assert res[1]["width"] == 20 and lt.read_image(tmp_path / "b1.exr").shape == (18, 20, 3)
    assert render_many(changed, tmp_path, spp=SPP + 1, executor="serial", progress=False).rendered == 3
    assert render_many(changed, tmp_path, spp=SPP + 1, seed=1, executor="serial", progress=False).rendered == 3
    assert render_many(changed, tmp_path, spp=SPP + 1, seed=1, executor="serial", progress=False,
                       tonemap={"exposure": 2.0}).rendered == 3
    # asking for a format not yet written re-renders; resume=False renders everything
    assert render_many(changed, tmp_path, spp=SPP + 1, seed=1, executor="serial", progress=False,
                       tonemap={"exposure": 2.0}, aovs=True).rendered == 3
    assert render_many(changed, tmp_path, spp=SPP + 1, seed=1, executor="serial", progress=False,
                       tonemap={"exposure": 2.0}, aovs=True, resume=False).rendered == 3


def test_resume_after_an_abort(tmp_path):
    items = blobs(6)
    seen = []

    def stop_after_two(entry):
        seen.append(entry["name"])
        if len(seen) == 2:
            raise KeyboardInterrupt("stop")

    with pytest.raises(KeyboardInterrupt):
        render_many(items, tmp_path, spp=SPP, executor="process", workers=2, progress=False,
                    on_item=stop_after_two)
    # the interrupt cancels what has not started; what was running is recorded too
    assert [e["name"] for e in manifest_lines(tmp_path)] == seen and len(seen) >= 2
    done = mtimes(tmp_path, manifest_lines(tmp_path))
    res = render_many(items, tmp_path, spp=SPP, executor="process", workers=2, progress=False)
    assert res.cached == len(seen) and res.rendered == 6 - len(seen)
    assert {e["name"] for e in res if e.get("cached")} == set(seen)
    assert mtimes(tmp_path, [e for e in res if e.get("cached")]) == done
    assert_matches_serial(res, items, tmp_path)


ITEMS = "[(f'k{i}', random_blobs(12, seed=i, width=48, height=36)) for i in range(10)]"
KILL_SCRIPT = f"""
import sys
from lentis.batch import render_many
from lentis.generators import random_blobs

if __name__ == "__main__":
    render_many({ITEMS}, sys.argv[1], spp=48, executor="process", workers=1, progress=False)
"""


def test_resume_after_a_real_kill(tmp_path):
    out = tmp_path / "run"
    script = tmp_path / "run_batch.py"
    script.write_text(textwrap.dedent(KILL_SCRIPT))
    proc = subprocess.Popen([sys.executable, str(script), str(out)], start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    manifest = out / "manifest.jsonl"
    deadline = time.monotonic() + 60
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            if manifest.exists() and len(manifest.read_text().splitlines()) >= 2:
                break
            time.sleep(0.01)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)   # the script and its worker process
        proc.wait()
    assert proc.returncode == -signal.SIGKILL, proc.stderr.read().decode()
    finished = read_manifest(out)
    assert 2 <= len(finished) < 10
    done = mtimes(out, finished.values())
    items = eval(ITEMS, {"random_blobs": random_blobs})
    res = render_many(items, out, spp=48, executor="process", workers=2, progress=False)
    assert {e["name"] for e in res if e.get("cached")} == set(finished)
    assert res.rendered == 10 - len(finished)
    assert mtimes(out, [e for e in res if e["name"] in finished]) == done
    lines = manifest_lines(out)
    assert sorted(e["name"] for e in lines) == sorted(e for e, _ in items)   # each item recorded once
    assert all((out / f"k{i}.exr").exists() and (out / f"k{i}.png").exists() for i in range(10))
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]   # stale temporaries removed
    # a spot check of the images
    assert_matches_serial([res[0], res[-1]], [items[0], items[-1]], out, spp=48)


def test_a_partial_manifest_line_is_ignored(tmp_path):
    items = blobs(2)
    render_many(items, tmp_path, spp=1, executor="serial", progress=False)
    with open(tmp_path / "manifest.jsonl", "a") as f:
        f.write('{"name": "b1", "status": "ok", "scene_ha')   # cut short by a kill
    res = render_many(items, tmp_path, spp=1, executor="serial", progress=False)
    assert res.cached == 2
    res = render_many(items + blobs(3)[2:], tmp_path, spp=1, executor="serial", progress=False)
    assert res.rendered == 1
    lines = (tmp_path / "manifest.jsonl").read_text().splitlines()
    assert lines[-2] == '{"name": "b1", "status": "ok", "scene_ha'   # the cut line stays on its own
    assert json.loads(lines[-1])["name"] == "b2"
    assert set(read_manifest(tmp_path)) == {"b0", "b1", "b2"}


# --------------------------------------------------------------------------
# failures and argument checks
# --------------------------------------------------------------------------

def test_failures_raise_or_are_recorded(tmp_path, monkeypatch):
    import lentis.batch as batch
    real = batch._run_task

    def flaky(task):
        if task["name"] == "b1":
            raise RuntimeError("boom")
        return real(task)

    monkeypatch.setattr(batch, "_run_task", flaky)
    with pytest.raises(RuntimeError, match="boom"):
        render_many(blobs(3), tmp_path / "raise", spp=1, executor="serial", progress=False)
    res = render_many(blobs(3), tmp_path / "rec", spp=1, executor="serial", progress=False, errors="record")
    assert [e["status"] for e in res] == ["ok", "error", "ok"] and "boom" in res[1]["error"]
    assert res.rendered == 2
    monkeypatch.setattr(batch, "_run_task", real)
    res = render_many(blobs(3), tmp_path / "rec", spp=1, executor="serial", progress=False)
    assert res.rendered == 1 and res.cached == 2       # only the failed one again


def test_argument_checks(tmp_path, codermind4):
    s = random_blobs(2, width=8, height=6)
    with pytest.raises(ValueError, match="duplicate name"):
        render_many([("a", s), ("a", s)], tmp_path, progress=False)
    for bad in ("", "../x", ".hidden", "a/b"):
        with pytest.raises(ValueError, match="name"):
            render_many([(bad, s)], tmp_path, progress=False)
    with pytest.raises(TypeError, match="Scene"):
        render_many([("a", "not a scene")], tmp_path, progress=False)
    with pytest.raises(ValueError, match="formats"):
        render_many([s], tmp_path, formats=("gif",), progress=False)
    with pytest.raises(ValueError, match="formats"):
        render_many([s], tmp_path, formats=(), progress=False)
    with pytest.raises(ValueError, match="executor"):
        render_many([s], tmp_path, executor="gpu", progress=False)
    with pytest.raises(ValueError, match="spp"):
        render_many([s], tmp_path, spp=0, progress=False)
    assert render_many([], tmp_path / "none", progress=False) == []
