"""Hostile inputs: nothing a scene file, a Python value or an interrupt can do
leaves a crash, a wrong image or garbage behind (issue 17).

The corpus mutates the shipped scenes (every TOML scene and the tutorial's
scenes/codermind4.txt) with hypothesis: a value replaced by NaN, inf, 1e308,
denormals, huge integers, strings, lists or tables, keys deleted, misspelt or
added, the tutorial text cut, doubled or given hostile numbers. Every case
must either raise a ValueError subclass or give a finite, non-negative 8x6
image at 1 spp, within 2 s (a bound far above the ~10 ms a case takes, so
that only a pathological case, like the quadratic parser or the 2.3-s
denormal-threshold blob of the issue, fails it).
"""

import math
import os
import sys
import threading
import time

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lentis as lt
from lentis.tutorial_format import tutorial_scene_from_text

from conftest import LIVENESS, REPO, write_scene_file

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

TOML_SCENES = sorted((REPO / "scenes").glob("*.toml"))
TUTORIAL_TEXT = (REPO / "scenes" / "codermind4.txt").read_text()
CASE_SECONDS = LIVENESS  # a hostile case that takes longer is stuck (the speed of each case is not asserted)

HOSTILE_VALUES = [math.nan, math.inf, -math.inf, 1e308, -1e308, 1.7976931348623157e308, 5e-324, -5e-324,
                  1e-300, 1e200, 1e151, 10**400, -10**400, 2**63, -(2**63), 0, -1, 0.0, -0.0, 1e30,
                  "x", "", "sphere", True, [], [1.0, 2.0], [[1.0, 2.0, 3.0]], [5e-324] * 3, [1e300] * 3,
                  {}, {"a": 1}]
# values in range, so that many mutants render and the images are checked too
PLAUSIBLE_VALUES = [0.5, 1.0, 2, 3.0, 1e-6, 1e6, 1e29, 1e-12, 1e120, [0.0, 1.0, 0.0], [1e-300, 1.0, 0.0],
                    [1e29, 1e29, 1e29], "zones", "exact"]
HOSTILE_TEXT = ["1e999", "-1e999", "nan", "inf", "1e200", "1e308", "5e-324", "-1", "0", "1" * 5000,
                "1,2", "1,2,3,4", "", "x", "1e-300", "0.0f", "99999999999999999999", "1e150",
                "0.5", "2", "1e-6", "1e6", "1e29", "3.0f"]


def _paths(node, prefix=()):
    """Every (path, value) in a parsed TOML tree, containers included."""
    yield prefix, node
    if isinstance(node, dict):
        for k, sub in node.items():
            yield from _paths(sub, prefix + (k,))
    elif isinstance(node, list):
        for i, sub in enumerate(node):
            yield from _paths(sub, prefix + (i,))


def _parent(tree, path):
    for k in path[:-1]:
        tree = tree[k]
    return tree


@st.composite
def mutatedwrite_scene_file(draw):
    path = draw(st.sampled_from(TOML_SCENES))
    tree = tomllib.loads(path.read_text())
    for _ in range(draw(st.integers(1, 2))):
        paths = [p for p, _ in _paths(tree) if p]
        target = draw(st.sampled_from(paths))
        parent = _parent(tree, target)
        op = draw(st.sampled_from(["value"] * 6 + ["delete", "typo", "add"]))
        key = target[-1]
        if op == "delete":
            del parent[key]
        elif op == "typo" and isinstance(key, str):
            parent[key[:-1] + "x"] = parent.pop(key)
        elif op == "add" and isinstance(parent, dict):
            parent[draw(st.sampled_from(["paths", "path", "radus", "type", "kind", "zones"]))] = \
                draw(st.sampled_from(HOSTILE_VALUES))
        else:
            parent[key] = draw(st.sampled_from(HOSTILE_VALUES + PLAUSIBLE_VALUES * 2))
    return path.name, tree


@st.composite
def mutated_tutorial(draw):
    text = TUTORIAL_TEXT
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["number", "number", "number", "cut", "drop", "double", "insert"]))
        n = len(text)
        if op == "number":
            starts = [i for i in range(1, n) if text[i].isdigit() and not text[i - 1].isalnum()
                      and text[i - 1] not in ".-"]
            i = draw(st.sampled_from(starts)) if starts else 0
            j = i
            while j < n and (text[j].isalnum() or text[j] in ".-+"):
                j += 1
            text = text[:i] + draw(st.sampled_from(HOSTILE_TEXT)) + text[j:]
        elif op == "cut":
            text = text[:draw(st.integers(0, n))]
        elif op == "drop":
            i = draw(st.integers(0, max(0, n - 1)))
            text = text[:i] + text[i + 1:]
        elif op == "double":
            lines = text.splitlines(keepends=True) or [""]
            i = draw(st.integers(0, len(lines) - 1))
            text = "".join(lines[:i + 1] + lines[i:])
        else:
            i = draw(st.integers(0, n))
            text = text[:i] + draw(st.sampled_from([";", "{", "}", "=", " = ;", "[Scene]", "\ufeff",
                                                     "NumberOfBlobs = 2;", "Cubemap.Exposure = 0;"])) + text[i:]
    return text


def _render_small(scene):
    small = scene.replace(width=8, height=6)
    img = lt.render(small, spp=1, threads=1)
    assert img.shape == (6, 8, 3)
    assert np.isfinite(img).all() and (img >= 0).all()


def _check_case(build):
    t0 = time.perf_counter()
    try:
        scene = build()
    except ValueError:
        pass
    else:
        _render_small(scene)
    seconds = time.perf_counter() - t0
    assert seconds < CASE_SECONDS, f"{seconds:.2f} s"


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(case=mutatedwrite_scene_file())
def test_corpus_mutatedwrite_scene_file(tmp_path_factory, case):
    name, tree = case
    try:
        text = tomli_w.dumps(tree)
    except (TypeError, ValueError, OverflowError):  # not expressible as TOML: the dict path alone
        _check_case(lambda: lt.scene_from_dict(tree, source=name))
        return
    p = tmp_path_factory.mktemp("corpus") / name
    p.write_text(text)
    _check_case(lambda: lt.load_scene(p))


@settings(max_examples=300, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(text=mutated_tutorial())
def test_corpus_mutated_tutorial(text):
    _check_case(lambda: tutorial_scene_from_text(text, source="codermind4.txt"))


# --------------------------------------------------------------------------
# the cases, finding by finding
# --------------------------------------------------------------------------

@pytest.mark.parametrize("text,field", [
    ("[[objects]]\ntype = ['sphere']\n", r"s\.toml:2: objects\[0\]\.type"),
    ("[[objects]]\ntype = []\n", r"s\.toml:2: objects\[0\]\.type"),
    ("[[objects]]\ntype = {}\n", r"s\.toml:2: objects\[0\]\.type"),
    ("[environment]\nkind = 'latlong'\npath = 5\n", r"s\.toml:3: environment\.path"),
    ("[environment]\nkind = 'latlong'\npath = ['a.exr']\n", r"s\.toml:3: environment\.path"),
    ("[environment]\nkind = 'constant'\npaths = ['a']\n", r"s\.toml:3: environment\.paths: applies only"),
    ("[environment]\nkind = 'sky'\npath = 'sky.exr'\n", r"s\.toml:3: environment\.path: applies only"),
    ("[environment]\nkind = 'cubemap'\npaths = [1, 2, 3, 4, 5, 6]\n", r"s\.toml:3: environment\.paths"),
    ("width = " + "[" * 5000 + "]" * 5000 + "\n", r"s\.toml: malformed TOML"),
    ("[camera]\nfov = " + str(10**400) + "\n", r"s\.toml:2: camera\.fov: must be finite"),
    ("[[lights]]\nintensity = " + str(10**400) + "\n", r"s\.toml:2: lights\[0\]\.intensity"),
    ("[[objects]]\ntype = 'sphere'\nradius = " + str(10**400) + "\n", r"s\.toml:3: objects\[0\]\.radius"),
    ("[materials.m]\ndiffuse = 1e300\n", r"s\.toml:2: materials\.m: material\.diffuse: components must be <= 1e\+30"),
])
def test_malformed_files_raise_scene_file_errors(tmp_path, text, field):
    """Finding 4 (and 5's radiance): SceneFileError with file:line and the field, never TypeError."""
    with pytest.raises(lt.SceneFileError, match=field):
        lt.load_scene(write_scene_file(tmp_path, text))


def test_every_numeric_field_names_itself_for_a_huge_integer():
    """Finding 4: 10**400 in a numeric field is an error naming the field, not an OverflowError."""
    huge = 10**400
    for cls in (lt.Camera, lt.Material, lt.Sphere, lt.Plane, lt.Blob, lt.PointLight):
        import dataclasses
        for f in dataclasses.fields(cls):
            default = getattr(cls(), f.name)
            if isinstance(default, bool) or not isinstance(default, (int, float)) or f.name == "_kind":
                continue
            with pytest.raises(ValueError, match=rf"\.{f.name}: must be"):
                cls(**{f.name: huge})


def test_bom_is_accepted(tmp_path):
    """Finding 7: a UTF-8 byte-order mark is not "malformed"."""
    text = (REPO / "scenes" / "dof.toml").read_text()
    assert lt.load_scene(write_scene_file(tmp_path, b"\xef\xbb\xbf" + text.encode())) == lt.load_scene(REPO / "scenes" / "dof.toml")


@pytest.mark.parametrize("make,field", [
    (lambda: lt.Material(diffuse=1e300), "material.diffuse"),
    (lambda: lt.Material(specular=(0, 1e300, 0)), "material.specular"),
    (lambda: lt.Material(diffuse2=1e31), "material.diffuse2"),
    (lambda: lt.Camera(fov=5e-324), "camera.fov"),
    (lambda: lt.Camera(fov=1e-10), "camera.fov"),
    (lambda: lt.Sphere(radius=1e151), "sphere.radius"),
    (lambda: lt.Sphere(center=(0, -2e150, 0)), "sphere.center"),
    (lambda: lt.Blob(radius=1e151), "blob.radius"),
    (lambda: lt.Blob(threshold=5e-324), "blob.threshold"),
    (lambda: lt.Blob(centers=[(0, 0, 1e200)]), "blob.centers"),
    (lambda: lt.PointLight(position=(0, 1e151, 0)), "light.position"),
    (lambda: lt.Camera(aperture=1e200), "camera.aperture"),
    (lambda: lt.Scene(objects=[lt.Sphere(material="m")], materials={"m": lt.Material(diffuse=1e20)},
                      lights=[lt.PointLight(intensity=1e20)]), "scene.lights"),
    (lambda: lt.Environment.sky(sun_direction=(0, 1, 0)).replace(path="x") if hasattr(lt.Environment, "replace")
     else lt.Environment(kind="sky", path="x"), "environment.path"),
])
def test_silent_wrong_results_are_refused(make, field):
    """Finding 5: values that gave inf pixels, vanishing spheres or render-time failures
    fail at construction with the field's name."""
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make()


def test_scale_limit_is_where_double_precision_still_intersects():
    """Finding 5: at the stated limit (1e150) a sphere around the camera is still
    hit by every pixel; the measured failure was at 1e154."""
    from lentis._validate import MAX_COORDINATE
    for r in (MAX_COORDINATE, MAX_COORDINATE / 3):
        for obj in (lt.Sphere(radius=r, material="black"), lt.Blob(radius=r, material="black")):
            scene = lt.Scene(width=8, height=6, objects=[obj], materials={"black": lt.Material(diffuse=0)},
                             camera=lt.Camera(position=(0, 0, 0), look_at=(0, 0, -1)),
                             environment=lt.Environment.constant(1.0))
            assert (lt.render_aovs(scene, "object")["object"] == 0).all()
            assert lt.render(scene, spp=1).max() == 0     # the black inside, not the white sky


def test_denormal_up_vector_gives_an_orthonormal_frame():
    """Finding 5: an up vector of denormals was normalised to (-1, 1, 0)-like non-unit vectors."""
    cam = lt.Camera(position=(0, 0, 0), look_at=(0, 0, -1), up=(5e-324, 5e-324, 0))
    fwd, right, up = cam.frame()
    for e in (fwd, right, up):
        assert math.fsum(c * c for c in e) == pytest.approx(1, abs=1e-15)
    assert right == pytest.approx((math.sqrt(0.5), -math.sqrt(0.5), 0), abs=1e-15)


def test_renderer_steps_from_two_threads_add_up():
    """Finding 5: two threads stepping one Renderer both count their samples."""
    scene = lt.Scene(width=24, height=16, objects=[lt.Sphere()], lights=[lt.PointLight()])
    ref = lt.Renderer(scene, threads=1).step(8).step(8).image
    for _ in range(3):
        r = lt.Renderer(scene, threads=1)
        ts = [threading.Thread(target=r.step, args=(8,)) for _ in range(2)]
        for t in ts:
            t.start()
        for t in ts:
            t.join()
        assert r.spp == 16
        np.testing.assert_array_equal(r.image, ref)


def test_renderer_step_from_its_own_progress_callback_is_an_error():
    r = lt.Renderer(lt.Scene(width=64, height=48, objects=[lt.Sphere()]), threads=1)
    errors = []

    def again(done, total):
        try:
            r.step(1)
        except ValueError as e:
            errors.append(str(e))
        return False
    r.step(1, progress=again)
    assert errors and errors[0].startswith("Renderer.step: called from inside a step") and r.spp == 1


@pytest.mark.parametrize("stmt,key", [
    ("Tonemap.Power = 1e999;", r":\d+: Scene\.Tonemap\.Power: must be a finite number"),
    ("Cubemap.Exposure = 0;", r":\d+: Scene\.Cubemap\.Exposure: must be > 0"),
    ("Cubemap.Exposure = 1e-300;", r":\d+: Scene\.Cubemap\.Exposure"),
    ("Perspective.ClearPoint = 1e200;", r":\d+: Scene\.Perspective\.ClearPoint"),
    ("Perspective.Dispersion = 1e200;", r":\d+: Scene\.Perspective\.Dispersion"),
])
def test_tutorial_scene_values_are_checked_at_their_line(stmt, key):
    """Findings 5 and 7: accepted silently or reported without file:line or at the wrong key."""
    old = next((ln for ln in TUTORIAL_TEXT.splitlines() if ln.strip().startswith(stmt.split(" =")[0] + " ")), None)
    text = TUTORIAL_TEXT.replace(old, "  " + stmt) if old else TUTORIAL_TEXT.replace(
        "  Complexity = 1;", "  Complexity = 1;\n  " + stmt)
    with pytest.raises(lt.SceneFileError, match="codermind4.txt" + key) as e:
        tutorial_scene_from_text(text, source="codermind4.txt")
    line = int(str(e.value).split(":")[1])
    assert stmt in text.splitlines()[line - 1]


@pytest.mark.parametrize("old,new,key", [
    ("Size = 50.0; Material.Id = 0;", "Size = 1e999; Material.Id = 0;", "Sphere0.Size"),
    ("Center = 400.0, 290.0, 320.0;", "Center = 400.0, 1e200, 320.0;", "Sphere0.Center"),
    ("Position = 0.0, 240.0, 300.0;", "Position = 0.0, 1e999, 300.0;", "Light0.Position"),
    ("Position = 0.0, 240.0, 300.0;", "Position = 0.0, 1e200, 300.0;", "Light0.Position"),
    ("Center1 = 400.0, 290.0, 480.0;", "Center1 = 400.0, 290.0, -1e160;", "Blob0.Center1"),
])
def test_tutorial_object_values_are_reported_at_their_key(old, new, key):
    assert old in TUTORIAL_TEXT
    text = TUTORIAL_TEXT.replace(old, new, 1)
    with pytest.raises(lt.SceneFileError, match=r"codermind4\.txt:\d+: " + key.replace(".", r"\.")) as e:
        tutorial_scene_from_text(text, source="codermind4.txt")
    line = int(str(e.value).split(":")[1])
    assert new.split(";")[0].split("=")[1].strip().split(",")[0] in text.splitlines()[line - 1]


@pytest.mark.parametrize("text,match", [
    ("Scene { Image.Width = " + "1" * 5_000_000 + "; }", "Image.Width: must be a finite number"),
    ("Scene { Image.Width = " + "1" * 5_000_000 + "x; }", "Image.Width: expected a number"),
    ("Scene\n{\n  Image.Width = 64" + " " * 200_000 + "\n" * 200_000 + "; Nope = 1; }", "Scene.Nope: unknown key"),
    ("Scene { A" + "." * 2_000_000 + " = 1; }", r"Scene\.A\.{59}\.\.\. \(2000001 characters\): unknown key"),
    ("[Scene" + " " * 1_000_000 + "\n", "malformed section header"),
])
def test_tutorial_parser_is_linear(text, match):
    """Finding 2: one statement of n digits took 0.16 s at 100k and 1.99 s at
    400k; 5 MB ran 813 s. Linear now (0.3 s measured for these 5 MB);
    LIVENESS tells a return of the quadratic parse (minutes) from a slow machine."""
    t0 = time.perf_counter()
    with pytest.raises(lt.SceneFileError, match=match) as e:
        tutorial_scene_from_text(text)
    assert time.perf_counter() - t0 < LIVENESS
    assert len(str(e.value)) < 600     # the error quotes the value cut short


def test_exact_blob_with_a_denormal_threshold_is_refused_quickly():
    """Finding 7: threshold 5e-324 took 2.3 s for 8x6 pixels; now its extent is refused by
    the dataclass, before anything is built or marched."""
    with pytest.raises(ValueError, match="blob.threshold"):
        lt.Blob(method="exact", threshold=5e-324)


def _components(scene):
    """(name, dataclass, put) for every part of a scene; put(new) is the scene with it replaced."""
    def at(seq, i):
        return lambda x: tuple(x if j == i else p for j, p in enumerate(seq))
    yield "camera", scene.camera, lambda x: scene.replace(camera=x)
    for i, o in enumerate(scene.objects):
        yield f"objects[{i}]", o, (lambda put: lambda x: scene.replace(objects=put(x)))(at(scene.objects, i))
    for k, m in scene.materials.items():
        yield f"materials.{k}", m, (lambda k: lambda x: scene.replace(materials={**scene.materials, k: x}))(k)
    for i, light in enumerate(scene.lights):
        yield f"lights[{i}]", light, (lambda put: lambda x: scene.replace(lights=put(x)))(at(scene.lights, i))
    if scene.environment is not None:
        yield "environment", scene.environment, lambda x: scene.replace(environment=x)


@pytest.mark.parametrize("name", ["blobs.toml", "glass.toml"])
def test_every_field_with_every_hostile_value(name):
    """Finding 4 and 5, exhaustively: each field of each part of a shipped scene
    set to each hostile value either raises ValueError or renders finitely."""
    import dataclasses
    base = lt.load_scene(REPO / "scenes" / name).replace(width=8, height=6)
    tried = rendered = 0
    for where, obj, put in _components(base):
        for f in dataclasses.fields(obj):
            for value in HOSTILE_VALUES + PLAUSIBLE_VALUES:
                tried += 1
                try:
                    scene = put(dataclasses.replace(obj, **{f.name: value}))
                except ValueError:
                    continue
                img = lt.render(scene, spp=1, threads=1)
                assert np.isfinite(img).all() and (img >= 0).all(), (where, f.name, value)
                rendered += 1
    assert tried > 1000 and rendered > 50


# --------------------------------------------------------------------------
# findings 1 and 6: kills, interrupts and resume
# --------------------------------------------------------------------------

def _sweep_command(out, n=12, size="96x72", spp=256):
    """A real `lentis sweep` over process workers (threads, the default, cannot
    leave orphans)."""
    import shutil
    import subprocess
    exe = shutil.which("lentis", path=os.path.dirname(sys.executable))
    cmd = [exe] if exe else [sys.executable, "-m", "lentis.cli"]
    cmd += ["sweep", "--random-blobs", str(n), "--sources", "16", "--size", size, "--spp", str(spp),
            "-o", str(out), "--workers", "2", "--no-progress", "--formats", "exr", "--executor", "process"]
    return cmd


def _descendants(psutil, pid):
    return [p for p in psutil.Process(pid).children(recursive=True)]


def _alive(procs):
    import psutil
    out = []
    for p in procs:
        try:
            if p.is_running() and p.status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def test_sigkill_of_a_sweep_leaves_no_worker_alive(tmp_path):
    """Finding 1: SIGKILL of the parent of `lentis sweep --workers 2` left both
    workers and the resource tracker running in 6 of 6 trials."""
    import signal
    import subprocess
    psutil = pytest.importorskip("psutil")
    proc = subprocess.Popen(_sweep_command(tmp_path / "out"), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        kids = []
        while time.monotonic() < deadline and proc.poll() is None:
            kids = _descendants(psutil, proc.pid)
            workers = [k for k in kids if "resource_tracker" not in " ".join(k.cmdline())]
            if len(workers) >= 2 and any(k.cpu_percent(interval=0.05) > 0 for k in workers):
                break
            time.sleep(0.05)
        assert proc.poll() is None and len(kids) >= 2, "the sweep did not start two workers"
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        t_kill = time.monotonic()
        while _alive(kids) and time.monotonic() - t_kill < 5:
            time.sleep(0.05)
        left = _alive(kids)
        assert not left, [(p.pid, p.cmdline()) for p in left]
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)   # whatever is left of the session
        except ProcessLookupError:
            pass
        proc.wait()


def _watcher_threads():
    import threading
    return sorted(t.name for t in threading.enumerate() if t.daemon)


def test_pool_workers_watch_their_parent():
    """Each worker of executor="process" runs the thread that ends it with its
    parent (multiprocessing's parent sentinel, lentis.executors.worker_init);
    the SIGKILL test above checks that it does."""
    import concurrent.futures as cf
    import multiprocessing
    from lentis import executors
    with cf.ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"),
                                initializer=executors.worker_init) as pool:
        names = pool.submit(_watcher_threads).result(timeout=120)
    assert "lentis-parent-watch" in names
    executors.worker_init()              # in a process that is no multiprocessing child: nothing
    assert "lentis-parent-watch" not in _watcher_threads()


def test_sigint_records_every_item_that_finished(tmp_path):
    """Finding 6: after SIGINT, items finished after the signal were written but
    not recorded (13 EXRs, 8 manifest lines). SIGINT to the parent alone: the
    running items finish and must all be in the manifest."""
    import signal
    import subprocess
    from lentis.batch import read_manifest
    out = tmp_path / "out"
    proc = subprocess.Popen(_sweep_command(out, n=16, size="64x48", spp=64), start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    manifest = out / "manifest.jsonl"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if manifest.exists() and manifest.read_text().count("\n") >= 2:
            break
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGINT)
    try:
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    written = {p.stem for p in out.glob("*.exr")}
    recorded = {k for k, e in read_manifest(out).items() if e["status"] == "ok"}
    assert written == recorded and len(recorded) >= 2
    if proc.returncode != 0:   # interrupted before the end (not just finished first)
        assert proc.returncode == 130 and len(recorded) < 16, proc.stderr.read().decode()


def test_resume_rerenders_a_truncated_or_altered_output(tmp_path):
    """Finding 6: an EXR truncated to 100 bytes with its manifest line intact was reported as done."""
    from lentis.batch import read_manifest, render_many
    from lentis.generators import random_blobs
    items = [(f"b{i}", random_blobs(4, seed=i, width=16, height=12)) for i in range(3)]
    first = render_many(items, tmp_path, spp=2, executor="serial", progress=False)
    e = read_manifest(tmp_path)["b1"]
    exr = tmp_path / e["outputs"]["exr"]
    good, pixels = exr.read_bytes(), lt.read_image(exr)
    assert e["files"]["exr"] == {"bytes": len(good), "sha256": __import__("hashlib").sha256(good).hexdigest()}
    exr.write_bytes(good[:100])
    res = render_many(items, tmp_path, spp=2, executor="serial", progress=False)
    assert res.rendered == 1 and res.cached == 2 and not res[1].get("cached")
    np.testing.assert_array_equal(lt.read_image(exr), pixels)     # rendered again, bit for bit
    flipped = bytearray(good)
    flipped[-1] ^= 1
    exr.write_bytes(bytes(flipped))      # same size, other content
    assert render_many(items, tmp_path, spp=2, executor="serial", progress=False).rendered == 1
    assert render_many(items, tmp_path, spp=2, executor="serial", progress=False).rendered == 0
    assert first.rendered == 3


@pytest.mark.parametrize("text", [
    "[[objects]]\ntype = ['sphere']\n",
    "[environment]\nkind = 'latlong'\npath = 5\n",
    "[camera]\nfov = " + str(10**400) + "\n",
    "[materials.m]\ndiffuse = 1e300\n",
    "width = " + "[" * 5000 + "]" * 5000 + "\n",
])
def test_cli_prints_one_line(tmp_path, capsys, text):
    """Finding 4: the CLI printed tracebacks; now one `lentis: error: file:line: field: ...` line."""
    from lentis.cli import main
    p = write_scene_file(tmp_path, text)
    assert main(["render", str(p), "-o", str(tmp_path / "x.png"), "--spp", "1", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"lentis: error: {p}"), err
    assert not (tmp_path / "x.png").exists()
