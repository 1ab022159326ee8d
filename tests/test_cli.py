"""The ``lentis`` command: render options (lens, sampling, outputs), the default
output name, output checks before any rendering, ``lentis info``, one-line
errors, and ``lentis sweep``."""

import math
import subprocess
import sys
import time

import numpy as np
import pytest

import lentis as lt
from lentis import cli
from lentis.batch import read_manifest
from lentis.cli import main
from lentis.generators import random_blobs

from conftest import REPO

LENTIS = [sys.executable, "-m", "lentis.cli"]


@pytest.fixture
def dof_file(tmp_path):
    """scenes/dof.toml at 40x24 (a 50 mm f/2 lens focused on 'sphere 3')."""
    path = tmp_path / "tiny.toml"
    lt.save_scene(lt.load_scene(REPO / "scenes" / "dof.toml").replace(width=40, height=24), path)
    return path


def rendered(tmp_path, *args):
    """Runs ``lentis render`` with ``--exr`` and returns the linear image it wrote."""
    exr = tmp_path / "check.exr"
    assert main(["render", *map(str, args), "--exr", str(exr), "--no-progress"]) == 0
    return lt.read_image(exr)


def test_version(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--version"])
    assert e.value.code == 0 and capsys.readouterr().out.strip() == f"lentis {lt.__version__}"


def test_default_output_is_the_scene_name(tmp_path, monkeypatch, dof_file):
    monkeypatch.chdir(tmp_path)
    assert main(["render", str(dof_file), "--spp", "1", "--no-progress"]) == 0
    assert (tmp_path / "tiny.png").is_file() and not (tmp_path / "codermind4.png").exists()
    assert lt.read_image(tmp_path / "tiny.png").shape == (24, 40, 3)
    # no scene: the bundled tutorial scene, written as codermind4.png
    assert main(["render", "--width", "16", "--height", "12", "--spp", "1", "--no-progress"]) == 0
    assert lt.read_image(tmp_path / "codermind4.png").shape == (12, 16, 3)


@pytest.mark.parametrize("args, message", [
    (["-o", "out.bmpx"], "unknown image extension '.bmpx'"),
    (["-o", "no/such/folder/out.png"], "folder no/such/folder does not exist"),
    (["-o", "."], "unknown image extension"),
    (["-o", "sub.png"], "is a folder"),
    (["--exr", "hdr.png"], "--exr hdr.png: unknown image extension '.png'"),
    (["--aovs", "depth,emission"], "unknown pass 'emission'"),
    (["--aperture", "0.1", "--f-number", "2"], "not both"),
    (["--focus", "3", "--focus-on", "sphere 1"], "not both"),
    (["--focus-on", "no such sphere"], "--focus-on 'no such sphere': no object of that name in codermind4.toml "
                                       "(named objects: 'turbulence sphere', 'mirror sphere', 'marble sphere', "
                                       "'glass blob')"),
    (["--blades", "2"], "camera.blades"),
    (["--f-number", "0"], "--f-number: must be > 0"),
])
def test_bad_arguments_fail_fast_without_rendering(tmp_path, monkeypatch, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "sub.png").mkdir()
    started = []
    monkeypatch.setattr(lt.Renderer, "step", lambda *a, **k: started.append(1))
    # the full tutorial scene at 640x480 and 256 spp: the error comes before any rendering
    assert main(["render", "--spp", "256", *args]) == 2
    assert not started
    err = capsys.readouterr().err
    assert err.startswith("lentis: error: ") and err.count("\n") == 1 and message in err


def test_errors_are_one_line_without_traceback(tmp_path):
    run = subprocess.run([*LENTIS, "render", str(tmp_path / "missing.toml")], capture_output=True, text=True,
                         cwd=tmp_path, timeout=60)
    assert run.returncode == 2 and run.stdout == ""
    assert run.stderr.startswith("lentis: error: ") and run.stderr.count("\n") == 1
    assert "Traceback" not in run.stderr and "missing.toml" in run.stderr


def test_lens_options_set_the_camera(tmp_path, dof_file):
    base = lt.load_scene(dof_file)
    img = rendered(tmp_path, dof_file, "--spp", 4, "--focal-length", 85, "--f-number", 2.8, "--focus", 3,
                   "--blades", 6, "-o", tmp_path / "a.png")
    fov = math.degrees(2 * math.atan(18 / 85))
    cam = base.camera.replace(fov=fov, aperture=0.085 / (2 * 2.8), focus_distance=3.0, focus_on=None, blades=6)
    assert np.array_equal(img, lt.render(base.replace(camera=cam), spp=4, progress=False))
    img = rendered(tmp_path, dof_file, "--spp", 4, "--aperture", 0.05, "--focus-on", "sphere 1",
                   "-o", tmp_path / "b.png")
    cam = base.camera.replace(aperture=0.05, focus_on="sphere 1")
    assert np.array_equal(img, lt.render(base.replace(camera=cam), spp=4, progress=False))


def test_f_number_alone_uses_the_focal_length_of_the_fov(dof_file):
    args = cli.build_parser().parse_args(["render", "--f-number", "2"])
    cam = lt.load_scene(dof_file).camera           # fov 39.6 deg: 50 mm on 36 mm film, f/2
    assert cli.focal_length_mm(cam.fov) == pytest.approx(50.0, rel=1e-9)
    assert cli.lens_changes(args, cam) == {"aperture": pytest.approx(0.0125, rel=1e-9)}


def test_sampling_options(tmp_path, dof_file, capsys):
    base = lt.load_scene(dof_file)
    one = rendered(tmp_path, dof_file, "--spp", 8, "--seed", 5, "--threads", 1, "-o", tmp_path / "a.png")
    assert "1 threads" in capsys.readouterr().out
    two = rendered(tmp_path, dof_file, "--spp", 8, "--seed", 5, "--threads", 2, "-o", tmp_path / "b.png")
    assert np.array_equal(one, two) and np.array_equal(one, lt.render(base, spp=8, seed=5, progress=False))
    assert not np.array_equal(one, rendered(tmp_path, dof_file, "--spp", 8, "-o", tmp_path / "c.png"))
    capsys.readouterr()
    ada = rendered(tmp_path, dof_file, "--spp", 64, "--tolerance", 0.2, "-o", tmp_path / "d.png")
    ref, stats = lt.render(base, spp=64, tolerance=0.2, progress=False, return_stats=True)
    assert np.array_equal(ada, ref) and stats["spp"].min() < 64      # it did adapt
    assert f"{stats['spp'].mean():.1f} spp (adaptive)" in capsys.readouterr().out


def test_aovs_are_written_as_layers_of_one_exr(tmp_path, dof_file):
    out = tmp_path / "shot.png"
    assert main(["render", str(dof_file), "--spp", "2", "-o", str(out), "--aovs", "--no-progress"]) == 0
    scene = lt.load_scene(dof_file)
    ref = lt.render_with_aovs(scene, 2, ("depth", "normal", "object", "albedo", "feature_normal"), progress=False)
    hdr, layers, meta = lt.read_image(tmp_path / "shot.aovs.exr", layers=True)
    assert np.array_equal(hdr, ref.image) and set(layers) == set(ref.aovs)
    for name, arr in ref.aovs.items():
        assert np.array_equal(layers[name], arr), name
    assert np.isinf(layers["depth"]).any() and layers["object"].dtype == np.int32     # the sky: inf, -1
    assert meta["spp"] == 2 and meta["scene_hash"] == ref.metadata["scene_hash"]
    assert main(["render", str(dof_file), "--spp", "1", "-o", str(tmp_path / "d.png"), "--aovs", "depth",
                 "--exr", str(tmp_path / "d.exr"), "--no-progress"]) == 0
    _, layers, _ = lt.read_image(tmp_path / "d.exr", layers=True)
    assert list(layers) == ["depth"] and not (tmp_path / "d.aovs.exr").exists()
    assert main(["render", str(dof_file), "--aovs", "emission", "-o", str(tmp_path / "e.png")]) == 2


def test_info_speaks_optics(dof_file, capsys):
    assert main(["info", str(dof_file), "--spp", "16"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("tiny.toml: 40x24, 8 objects, 1 lights, 3 materials, environment sky\n")
    assert "fov 39.60 deg (horizontal) = 50.0 mm focal length on 36 mm film" in out
    assert "radius 0.0125 scene units (round) = f/2 if scene units are metres" in out
    depth = lt.load_scene(dof_file).focus_distance()
    assert f"focus: {depth:g} scene units along the view direction (on object 'sphere 3')" in out
    assert "[7] sphere 'sphere 7': center (-0.35, 0.25, -8.0) radius 0.25; material 'white' (opaque)" in out
    assert "[0] point at (3.0, 5.0, 2.0)" in out and "falloff inverse_square" in out
    cost = next(line for line in out.splitlines() if line.startswith("cost: about "))
    seconds = float(cost.split()[2])
    rate = float(cost.split("spp: ")[1].split()[0]) * 1e6
    assert seconds == pytest.approx(40 * 24 * 16 / rate, rel=0.01) and "for 16 spp at 40x24" in cost


def test_info_of_the_tutorial_scene(capsys):
    assert main(["info"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("codermind4.toml: 640x480, 4 objects, 2 lights")
    assert "fov 90.00 deg (horizontal) = 18.0 mm focal length" in out and "(set)" in out
    assert "[3] blob 'glass blob': 3 sources, threshold 1, zones (10 zones); material 'glass' (dielectric ior 2)" in out



def test_cli_sweep_random_blobs(tmp_path, capsys):
    out = tmp_path / "blobs"
    args = ["sweep", "--random-blobs", "3", "--sources", "4", "--size", "16x12", "--spp", "2", "-o", str(out),
            "--workers", "2", "--no-progress"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "3 scenes (3 rendered, 0 already done), 16x12, 2 spp" in text and "scenes/s" in text
    assert sorted(read_manifest(out)) == ["blobs0000", "blobs0001", "blobs0002"]
    assert lt.load_scene(out / "blobs0001.toml") == random_blobs(4, seed=1, width=16, height=12)
    assert main(args) == 0 and "(0 rendered, 3 already done)" in capsys.readouterr().out


def test_cli_sweep_axes(tmp_path, capsys):
    from lentis.cli import parse_axis
    assert parse_axis("camera.fov=30:90:3") == ("camera.fov", [30.0, 60.0, 90.0])
    assert parse_axis("width=16,32") == ("width", [16, 32])
    assert parse_axis("camera.position=[[0,1,2],[3,4,5]]") == ("camera.position", [(0, 1, 2), (3, 4, 5)])
    assert parse_axis("materials.glass.texture=marble,none") == ("materials.glass.texture", ["marble", None])
    with pytest.raises(ValueError):
        parse_axis("width")
    base = tmp_path / "base.toml"
    lt.save_scene(random_blobs(3, width=12, height=9), base)
    out = tmp_path / "axes"
    assert main(["sweep", str(base), "--axis", "camera.fov=40,50", "--axis", "lights[0].intensity=1,2",
                 "--spp", "1", "-o", str(out), "--formats", "exr", "--workers", "1", "--no-progress"]) == 0
    assert sorted(read_manifest(out)) == ["fov=40_intensity=1", "fov=40_intensity=2", "fov=50_intensity=1",
                                          "fov=50_intensity=2"]
    capsys.readouterr()
    assert main(["sweep", str(base), "--axis", "camera.fov=400", "-o", str(out), "--no-progress"]) == 2
    assert "camera.fov" in capsys.readouterr().err
    assert main(["sweep", "-o", str(out), "--no-progress"]) == 2
