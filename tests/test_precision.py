"""Scene.precision: the rule of lentis.precision ("auto" is float while the
scene's largest coordinate M is at most 2^10 its smallest feature f), explicit
values and LENTIS_PRECISION, validation and scene files, build_info, and the
precision that ran named in the stats, the metadata and the CLI. Tests that
need the single-precision kernel module skip without it."""

import importlib.util
import math
import os
import subprocess
import sys

import numpy as np
import pytest

import lentis as lt
from lentis import _native
from lentis import precision as P
from lentis.render import build_core_scene
from lentis.cli import main
from lentis.render import build_core_scene, image_metadata, kernel_precision

from conftest import REPO

FLOAT_BUILT = "float" in _native.precisions_built()
needs_float = pytest.mark.skipif(not FLOAT_BUILT, reason="the float kernel module lentis._core_f32 is not built")
SCALES = [1e-4, 1e-2, 1.0, 1e3, 1e5]


def _matrix_scene(k, method="zones", shift=(0.0, 0.0, 0.0), blob=True):
    """tests/test_optics.py's scale-invariance scene at scale k, moved by shift
    (without its blob: spheres and planes only, which float renders)."""
    def at(*p):
        return tuple(k * c + s for c, s in zip(p, shift))
    mats = {"glass": lt.Material(ior=1.5, reflection=1.0, transmission=1.0),
            "floor": lt.Material(diffuse=(0.7, 0.6, 0.5), reflection=0.3, specular=0.4)}
    return lt.Scene(width=32, height=24,
                    camera=lt.Camera(position=at(0, 1, -5), look_at=at(0, 0, 0), fov=50, aperture=0.15 * k),
                    materials=mats,
                    objects=[lt.Sphere(at(-0.8, 0, 0), 0.8 * k, "glass"),
                             lt.Plane(at(0, -1, 0), (0, 1, 0), "floor"),
                             lt.Blob(centers=[at(0.8, 0, 0.5), at(1.4, 0.4, 0.5)], radius=0.6 * k,
                                     material="glass", method=method)][:3 if blob else 2],
                    lights=[lt.PointLight(at(2, 4, -3), intensity=1.2)],
                    environment=lt.Environment.sky())


def _unit(*objects, **kw):
    """A camera 5 units from the origin, looking at it, with these objects."""
    return lt.Scene(width=8, height=6, camera=lt.Camera(position=(0, 0, -5), look_at=(0, 0, 0)),
                    objects=list(objects), **kw)


@pytest.fixture(autouse=True)
def the_rule(monkeypatch):
    """"auto" means the rule here, also in a suite run under LENTIS_PRECISION
    (the tests of the variable set it themselves)."""
    monkeypatch.setattr(_native, "AUTO_PRECISION", "auto")


@pytest.fixture
def float_built(monkeypatch):
    """resolve() as on a build with a float module (the rule alone, no kernel call)."""
    monkeypatch.setattr(_native, "precisions_built", lambda: ["double", "float"])


@pytest.fixture
def double_only(monkeypatch):
    monkeypatch.setattr(_native, "precisions_built", lambda: ["double"])


# --------------------------------------------------------------------------
# the rule
# --------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["zones", "exact"])
@pytest.mark.parametrize("k", SCALES)
def test_uniformly_scaled_scenes_keep_their_ratio_and_resolve_to_float(k, method, float_built):
    # M: the camera's max |component| 5k (its focus point is the look_at, the
    # origin); the sphere 1.6k, the blob 1.4k + its reach 0.6k sqrt(10) (zones)
    # or 0.6k sqrt(2) (exact, two sources), the light 4k. f: the blob's 0.6k.
    magnitude, feature = P.scene_extent(_matrix_scene(k, method))
    assert magnitude == pytest.approx(5 * k, rel=1e-12) and feature == pytest.approx(0.6 * k, rel=1e-12)
    assert magnitude / feature == pytest.approx(5 / 0.6, rel=1e-12)
    # the scale rule picks float, blob and all (its march is double in either kernel)
    assert P.scale_precision(_matrix_scene(k, method)) == "float"
    assert P.resolve(_matrix_scene(k, method)) == "float"
    spheres = _matrix_scene(k, method, blob=False)
    assert P.scene_extent(spheres) == (pytest.approx(5 * k, rel=1e-12), pytest.approx(0.8 * k, rel=1e-12))
    assert P.resolve(spheres) == "float"


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_a_scene_moved_1e5_away_from_the_size_of_its_features_needs_double(method, float_built):
    scene = _matrix_scene(1.0, method, shift=(1e5, 0.0, 0.0))
    magnitude, feature = P.scene_extent(scene)
    assert magnitude == pytest.approx(1e5 + 1.4 + 0.6 * math.sqrt(10 if method == "zones" else 2), rel=1e-12)
    assert feature == pytest.approx(0.6) and magnitude / feature > 1e5
    assert P.scale_precision(scene) == "double" == P.resolve(scene)
    assert P.resolve(_matrix_scene(1.0, method, shift=(1e5, 0.0, 0.0), blob=False)) == "double"
    # 1e2 away is still float: M / f = (100 + 3.3) / 0.6 = 172
    assert P.scale_precision(_matrix_scene(1.0, method, shift=(1e2, 0.0, 0.0))) == "float"


def test_a_tiny_sphere_beside_a_unit_scene_needs_double(float_built):
    assert P.resolve(_unit(lt.Sphere((0, 0, 0), 1.0), lt.Sphere((1.5, 0, 0), 1e-4))) == "double"
    assert P.scene_extent(_unit(lt.Sphere((0, 0, 0), 1.0), lt.Sphere((1.5, 0, 0), 1e-4))) == (5.0, 1e-4)
    assert P.resolve(_unit(lt.Sphere((0, 0, 0), 1.0), lt.Sphere((1.5, 0, 0), 1e-2))) == "float"


def test_the_boundary_is_m_equal_to_2_to_the_10_times_f(float_built):
    # M = 5 (the camera); a sphere at the origin of radius 5 / 2^10 is exactly on it
    r = 5.0 / 1024
    assert P.scene_extent(_unit(lt.Sphere((0, 0, 0), r))) == (5.0, r)
    assert P.resolve(_unit(lt.Sphere((0, 0, 0), r))) == "float"
    assert P.resolve(_unit(lt.Sphere((0, 0, 0), r * (1 - 2 ** -20)))) == "double"
    # a sphere far out counts with its radius: max |centre| + r
    assert P.scene_extent(_unit(lt.Sphere((0, -3000.0, 7.0), 2.0)))[0] == 3002.0


def test_a_blob_tolerance_is_no_feature(float_built):
    # the exact march runs in double in both kernels: a tolerance far below
    # float's resolution of the scene leaves the scale rule alone
    blob = lt.Blob(centers=[(0, 0, 0)], radius=1.0, method="exact")
    for tol in (None, 1e-8, 1e-14):
        assert P.scene_extent(_unit(blob.replace(tolerance=tol))) == (5.0, 1.0)
        assert P.resolve(_unit(blob.replace(tolerance=tol))) == "float"


def test_a_blob_feature_is_its_smallest_source_sphere(float_built):
    # R sqrt(|s| / T): a threshold of 1e6 makes a unit-R source a sphere of 1e-3
    small = lt.Blob(centers=[(0, 0, 0)], radius=1.0, threshold=1e6)
    assert P.scene_extent(_unit(small))[1] == pytest.approx(1e-3, rel=1e-12)
    assert P.scale_precision(_unit(small)) == "double"
    weak = lt.Blob(centers=[(0, 0, 0), (1, 0, 0)], radius=0.5, strengths=(1.0, -1e-8))
    assert P.scene_extent(_unit(weak))[1] == pytest.approx(0.5e-4, rel=1e-12)
    assert P.scale_precision(_unit(weak)) == "double"
    # a null source is dropped by the kernel and is no feature; its centre is no coordinate
    null = lt.Blob(centers=[(0, 0, 0), (400, 0, 0)], radius=0.5, strengths=(1.0, 0.0))
    assert P.scene_extent(_unit(null)) == (5.0, 0.5)


def test_a_blob_reaches_as_far_as_its_kernel_looks_for_the_surface(float_built):
    # zones: outer knot sphere R sqrt(N s / T); exact: R sqrt(n+ s / T)
    zones = lt.Blob(centers=[(100.0, 0, 0)], radius=2.0, zones=16, strengths=(4.0,))
    assert P.scene_extent(_unit(zones))[0] == pytest.approx(100 + 2 * math.sqrt(16 * 4), rel=1e-12)
    exact = lt.Blob(centers=[(100.0, 0, 0), (0, 0, 0), (0, 1, 0)], radius=2.0, strengths=(4.0, 1.0, -1.0),
                    method="exact")
    assert P.scene_extent(_unit(exact))[0] == pytest.approx(100 + 2 * math.sqrt(2 * 4), rel=1e-12)


def test_planes_only_and_empty_scenes_resolve_to_float(float_built):
    planes = _unit(lt.Plane((0, -1e6, 0), (0, 1, 0)), lt.Plane((3e5, 0, 0), (1, 0, 0)))
    assert P.scene_extent(planes) == (1e6, 1e6) and P.resolve(planes) == "float"
    at_origin = lt.Scene(camera=lt.Camera(position=(0, 0, 0), look_at=(0, 0, 1)), objects=[lt.Plane()])
    assert P.scene_extent(at_origin) == (0.0, 0.0) and P.resolve(at_origin) == "float"
    assert P.resolve(lt.Scene()) == "float"


def test_lights_and_the_lens_focus_carry_coordinates_and_the_aperture_is_no_feature(float_built):
    sphere = lt.Sphere((0, 0, 0), 1.0)
    assert P.resolve(_unit(sphere, lights=[lt.PointLight((0, 2e4, 0))])) == "double"
    assert P.scene_extent(_unit(sphere, lights=[lt.PointLight((0, 2e4, 0))]))[0] == 2e4
    # a lens focused 1e5 away aims its rays through that point; a pinhole computes no focus point
    far = lt.Camera(position=(0, 0, -5), look_at=(0, 0, 0), focus_distance=1e5 + 5)
    assert P.resolve(_unit(sphere).replace(camera=far)) == "float"
    assert P.scene_extent(_unit(sphere).replace(camera=far.replace(aperture=0.1)))[0] == pytest.approx(1e5)
    assert P.resolve(_unit(sphere).replace(camera=far.replace(aperture=0.1))) == "double"
    # a lens radius of 1e-6 blurs; it is not a length the scene resolves
    assert P.resolve(_unit(sphere).replace(camera=lt.Camera(position=(0, 0, -5), aperture=1e-6))) == "float"
    # an orthographic film spreads the ray origins over its width
    ortho = lt.Camera(position=(0, 0, -5), projection="orthographic", width=4e3)
    assert P.scene_extent(_unit(sphere).replace(camera=ortho, width=8, height=6))[0] == pytest.approx(5 + 2500)


# --------------------------------------------------------------------------
# explicit values, LENTIS_PRECISION, a build without float
# --------------------------------------------------------------------------

def test_explicit_precision_is_kept(float_built):
    fine, tiny = _unit(lt.Sphere((0, 0, 0), 1.0)), _unit(lt.Sphere((0, 0, 0), 1e-6))
    assert P.resolve(fine.replace(precision="double")) == "double"
    assert P.resolve(tiny.replace(precision="float")) == "float"
    assert (P.resolve(fine), P.resolve(tiny)) == ("float", "double")


def test_lentis_precision_overrides_auto_only(float_built, monkeypatch):
    fine, tiny = _unit(lt.Sphere((0, 0, 0), 1.0)), _unit(lt.Sphere((0, 0, 0), 1e-6))
    monkeypatch.setattr(_native, "AUTO_PRECISION", "double")
    assert P.resolve(fine) == "double" and P.resolve(fine.replace(precision="float")) == "float"
    assert "LENTIS_PRECISION=double" in P.explain(fine)
    monkeypatch.setattr(_native, "AUTO_PRECISION", "float")
    assert P.resolve(tiny) == "float" and P.resolve(tiny.replace(precision="double")) == "double"
    assert lt.build_info()["auto_precision"] == "float"


def test_without_a_float_module_auto_is_double_and_float_is_a_clear_error(double_only):
    fine = _unit(lt.Sphere((0, 0, 0), 1.0))
    assert P.auto_precision(fine) == "float" and P.resolve(fine) == "double"
    assert "no float module" in P.explain(fine)
    with pytest.raises(ValueError, match=r"^scene\.precision: 'float' needs a float kernel module "
                                         r"\(lentis\._core_f32\).*built: double"):
        P.resolve(fine.replace(precision="float"))
    with pytest.raises(ValueError, match=r"scene\.precision"):
        lt.render(fine.replace(precision="float"), spp=1, progress=False)
    assert P.resolve(fine.replace(precision="double")) == "double"


def test_lentis_precision_is_checked_like_lentis_isa(double_only):
    assert _native._choose_precision("auto") == "auto" and _native._choose_precision("double") == "double"
    with pytest.raises(ValueError, match=r"^LENTIS_PRECISION='half': must be one of auto, double, float$"):
        _native._choose_precision("half")
    with pytest.raises(ValueError, match=r"^LENTIS_PRECISION='float': this build has no float module"):
        _native._choose_precision("float")


def test_lentis_precision_is_read_at_import():
    def run(value):
        env = dict(os.environ, LENTIS_PRECISION=value)
        code = "import lentis as lt; print(lt.build_info()['auto_precision'])"
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    ok, bad = run(" Double "), run("quad")
    assert ok.returncode == 0 and ok.stdout.strip() == "double", ok.stderr
    assert bad.returncode != 0 and "ValueError: LENTIS_PRECISION='quad': must be one of auto, double, float" \
        in bad.stderr


# --------------------------------------------------------------------------
# the field: validation, scene files, hash
# --------------------------------------------------------------------------

@pytest.mark.parametrize("value", ["single", "Float", "", None, 32, ("float",)])
def test_a_bad_precision_names_the_field(value):
    with pytest.raises(ValueError, match=r"^scene\.precision: must be one of 'auto', 'float', 'double'"):
        lt.Scene(precision=value)
    with pytest.raises(ValueError, match=r"scene\.precision"):
        lt.Scene().replace(precision=value)


def test_precision_round_trips_through_scene_files(tmp_path):
    assert lt.Scene().precision == "auto"
    for value in ("float", "double"):
        scene = _unit(lt.Sphere((0, 0, 0), 1.0), precision=value)
        lt.save_scene(scene, tmp_path / f"{value}.toml")
        text = (tmp_path / f"{value}.toml").read_text()
        assert f'precision = "{value}"' in text
        back = lt.load_scene(tmp_path / f"{value}.toml")
        assert back == scene and back.precision == value
    lt.save_scene(_unit(lt.Sphere((0, 0, 0), 1.0)), tmp_path / "auto.toml")
    assert "precision" not in (tmp_path / "auto.toml").read_text()      # the default is not written
    assert lt.scene_from_dict({"precision": "double"}).precision == "double"


def test_a_bad_precision_in_a_scene_file_names_file_line_and_field(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text('width = 8\nheight = 6\nprecision = "half"\n\n[camera]\nfov = 40\n')
    with pytest.raises(lt.SceneFileError, match=r"bad\.toml:3: scene\.precision: must be one of"):
        lt.load_scene(path)
    path.write_text('width = 8\n\n[camera]\nprecision = "float"\n')      # not a camera key
    with pytest.raises(lt.SceneFileError, match=r"bad\.toml:4: camera\.precision: unknown key"):
        lt.load_scene(path)


def test_tutorial_scenes_stay_auto():
    assert lt.load_tutorial_scene(REPO / "scenes" / "codermind4.txt").precision == "auto"


def test_precision_is_part_of_the_scene_hash():
    from lentis.batch import scene_hash as batch_hash
    from lentis.render import scene_hash
    scene = _unit(lt.Sphere((0, 0, 0), 1.0))
    hashes = {scene_hash(scene.replace(precision=p)) for p in ("auto", "float", "double")}
    assert len(hashes) == 3
    assert len({batch_hash(scene.replace(precision=p)) for p in ("auto", "float", "double")}) == 3


# --------------------------------------------------------------------------
# build_info, and what ran
# --------------------------------------------------------------------------

def test_build_info_lists_the_precisions_built():
    info = lt.build_info()
    assert info["precision"] == info["precisions_built"] == _native.precisions_built()
    assert info["precision"][0] == "double"
    assert ("float" in info["precision"]) == (importlib.util.find_spec("lentis._core_f32") is not None)
    assert info["auto_precision"] == _native.AUTO_PRECISION in ("auto", "float", "double")
    for key in ("isa", "kernel", "kernels", "isas_built", "isas_supported", "forced", "compiler", "version"):
        assert key in info, key
    assert _native.MODULES == {("baseline", "double"): "_core", ("avx2", "double"): "_core_avx2",
                               ("avx512", "double"): "_core_avx512", ("baseline", "float"): "_core_f32",
                               ("avx2", "float"): "_core_avx2_f32", ("avx512", "float"): "_core_avx512_f32"}


def test_every_query_builds_its_kernel_scene_in_the_resolved_precision(float_built, monkeypatch):
    # the kernel call is stubbed with the double module: this checks what is asked for
    asked = []

    def core_for(*, blobs, precision):
        asked.append(precision)
        return _native.load("baseline")
    monkeypatch.setattr(_native, "core_for", core_for)
    fine = _unit(lt.Sphere((0, 0, 0), 1.0))
    tiny = _unit(lt.Sphere((0, 0, 0), 1.0), lt.Sphere((0, 1.2, 0), 1e-4))
    lt.trace_path(fine, (4.0, 3.0))
    lt.render_aovs(tiny)
    lt.Renderer(fine.replace(precision="double"))
    lt.render(tiny.replace(precision="float"), spp=1, progress=False)
    lt.render_aovs(fine, spp=1)
    lt.studies.blob_error(lt.Blob(centers=[(0, 0, 0), (1.2, 0, 0)], radius=1.0), rays=16)
    # (the blob study: its zones and exact scenes, in double, the reference)
    assert asked == ["float", "double", "double", "float", "float", "double", "double"]


def test_stats_and_metadata_name_the_precision_that_ran(tmp_path):
    scene = _unit(lt.Sphere((0, 0, 0), 1.0), environment=lt.Environment.constant(0.5))
    for value in ("auto", "double") + (("float",) if FLOAT_BUILT else ()):
        s = scene.replace(precision=value)
        ran = P.resolve(s)
        r = lt.Renderer(s)
        assert r.precision == ran == kernel_precision(r._core)
        assert getattr(sys.modules[type(r._core).__module__], "PRECISION", "double") == ran
        img, stats = lt.render(s, spp=2, progress=False, return_stats=True)
        assert stats["precision"] == ran and stats["kernel"] in ("packet", "scalar")
        res = lt.render_with_aovs(s, 2, ("depth",), progress=False)
        assert res.stats["precision"] == ran
        assert res.metadata["kernel_precision"] == ran and res.metadata["precision"] == "float32"
        lt.write_image(tmp_path / "m.exr", res.image, layers=res.aovs, metadata=res.metadata)
        assert lt.read_image(tmp_path / "m.exr", layers=True)[2]["kernel_precision"] == ran
    assert lt.render(scene.replace(precision="double"), spp=2, progress=False, return_stats=True)[1][
        "precision"] == "double"
    assert lt.render_with_aovs(scene, 1, (), progress=False).metadata["kernel_precision"] == \
        image_metadata(scene, spp=1, seed=0, sampler="sobol")["kernel_precision"] == P.resolve(scene)


def test_the_batch_manifest_names_the_precision(tmp_path):
    scene = _unit(lt.Sphere((0, 0, 0), 1.0), precision="double")
    res = lt.render_many([("a", scene)], tmp_path, spp=1, formats=("exr",), progress=False)
    assert [e["precision"] for e in res] == ["double"]


def test_cli_precision_option(tmp_path, capsys):
    path = tmp_path / "s.toml"
    lt.save_scene(_unit(lt.Sphere((0, 0, 0), 1.0), environment=lt.Environment.constant(0.5)), path)
    exr = tmp_path / "s.exr"
    assert main(["render", str(path), "--spp", "1", "-o", str(tmp_path / "s.png"), "--aovs", "depth",
                 "--exr", str(exr), "--precision", "double", "--no-progress"]) == 0
    assert "double precision" in capsys.readouterr().out
    assert lt.read_image(exr, layers=True)[2]["kernel_precision"] == "double"
    code = main(["render", str(path), "--spp", "1", "-o", str(tmp_path / "f.png"), "--precision", "float",
                 "--no-progress"])
    out, err = capsys.readouterr()
    if FLOAT_BUILT:
        assert code == 0 and "float precision" in out
    else:
        assert code == 2 and "lentis: error: scene.precision: 'float' needs a float kernel module" in err
    with pytest.raises(SystemExit):
        main(["render", str(path), "--precision", "half"])
    assert "invalid choice: 'half'" in capsys.readouterr().err


def test_cli_info_says_which_precision_and_why(tmp_path, capsys):
    path = tmp_path / "s.toml"
    lt.save_scene(_unit(lt.Sphere((0, 0, 0), 1.0), lt.Sphere((0, 2, 0), 1e-4)), path)
    assert main(["info", str(path), "--spp", "1"]) == 0
    line = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("precision: "))
    assert line == "precision: double (auto: largest coordinate 5 / smallest feature 0.0001 = 5e+04 > 2^10)"


# --------------------------------------------------------------------------
# the float kernel (skips until lentis._core_f32 is built)
# --------------------------------------------------------------------------

@needs_float
def test_the_float_modules_say_so():
    # every module this CPU runs (importing one it lacks would kill the process: test_cpus.py)
    for isa in _native.runnable("float"):
        assert _native.load(isa, "float").PRECISION == "float"
    for isa in _native.runnable("double"):
        assert getattr(_native.load(isa, "double"), "PRECISION", "double") == "double"
    spheres = _unit(lt.Sphere((0, 0, 0), 1.0))
    assert type(build_core_scene(spheres.replace(precision="float"))).__module__.endswith("_f32")
    assert not type(build_core_scene(spheres.replace(precision="double"))).__module__.endswith("_f32")


@needs_float
def test_auto_renders_fine_scenes_in_float_and_far_ones_in_double():
    fine = _matrix_scene(1.0, blob=False).replace(width=8, height=6)
    far = _matrix_scene(1.0, shift=(1e5, 0, 0), blob=False).replace(width=8, height=6)
    assert lt.Renderer(fine).precision == "float" and lt.Renderer(far).precision == "double"
    assert lt.render(fine, spp=1, progress=False, return_stats=True)[1]["precision"] == "float"


@needs_float
def test_float_and_double_see_the_same_geometry():
    # centre-ray AOVs, nothing random: object ids agree everywhere but a few
    # silhouette pixels, depths to float accuracy (a few ulps: measured 2e-6)
    scene = _matrix_scene(1.0, blob=False).replace(width=64, height=48)
    f = lt.render_aovs(scene.replace(precision="float"))
    d = lt.render_aovs(scene.replace(precision="double"))
    same = f["object"] == d["object"]
    assert same.mean() > 0.98
    hit = same & np.isfinite(d["depth"])
    rel = np.abs(f["depth"][hit] - d["depth"][hit]) / d["depth"][hit]
    assert hit.sum() > 2000 and rel.max() < 1e-5
    img_f = lt.render(scene.replace(precision="float"), spp=16, progress=False)
    img_d = lt.render(scene.replace(precision="double"), spp=16, progress=False)
    assert abs(img_f.mean() - img_d.mean()) < 0.01 * img_d.mean()


@needs_float
@pytest.mark.parametrize("method", ["zones", "exact"])
def test_float_and_double_see_the_same_blob(method):
    # The march is the double kernel's in both (cpp/shapes/blob_model.hpp):
    # the float kernel only rounds its ray and the hit. Centre-ray AOVs: the
    # same object nearly everywhere, depths and normals to float's rounding.
    scene = _matrix_scene(1.0, method).replace(width=64, height=48)
    f = lt.render_aovs(scene.replace(precision="float"))
    d = lt.render_aovs(scene.replace(precision="double"))
    same = f["object"] == d["object"]
    on_blob = same & (d["object"] == 2)
    assert same.mean() > 0.98 and on_blob.sum() > 300
    rel = np.abs(f["depth"][on_blob] - d["depth"][on_blob]) / d["depth"][on_blob]
    assert rel.max() < 1e-5
    assert np.abs(f["normal"][on_blob] - d["normal"][on_blob]).max() < 1e-4


@needs_float
@pytest.mark.parametrize("zones", [2, 10, 64])
def test_a_float_module_drops_no_ray_that_meets_a_small_zone_blob(zones):
    # A float module tells rays past a small zone blob so before the double
    # march, by the march's bound in float with a margin of 1e-4 of the
    # threshold (cpp/shapes/blob_shape.hpp). A single source is the sphere of
    # radius R: rays passing its centre at (1 - 1e-4) R reach a field of
    # 1 + 2e-4 (n-1)/n and hit where the sphere is; at (1 + 1e-3) R they miss.
    # On a signed cluster of up to 8 sources, the float module hits every
    # ray the double kernel hits, at the same t to float's rounding.
    rng = np.random.default_rng(zones)
    R, centre = 3.0, np.array([0.5, -1.0, 2.0])
    cores = {p: build_core_scene(lt.Scene(objects=[lt.Blob(centers=[centre.tolist()], radius=R, zones=zones)],
                                          precision=p)) for p in ("float", "double")}
    u = rng.normal(size=(200, 3))
    d = u / np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(d, rng.normal(size=(200, 3)))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for rel, hits in ((1 - 1e-4, True), (1 + 1e-3, False)):
        o = centre + rel * R * v - 20 * d
        t, _ = cores["float"].intersect_many(o, d)
        if hits:
            assert np.allclose(t, 20 - R * math.sqrt(1 - rel * rel), rtol=1e-5)
        else:
            assert np.all(np.isinf(t))
    for n in (3, 8):
        c = rng.normal(size=(n, 3))
        s = rng.uniform(0.3, 2.0, size=n)
        s[1] = -0.5
        blob = lt.Blob(centers=c, strengths=s, radius=0.8, zones=zones)
        dd = d.repeat(2, axis=0)
        o = c[rng.integers(0, n, len(dd))] + rng.normal(size=(len(dd), 3)) - 6 * dd
        tf, td = (build_core_scene(lt.Scene(objects=[blob], precision=p)).intersect_many(o, dd)[0]
                  for p in ("float", "double"))
        hit = np.isfinite(td)
        assert hit.sum() > 100 and np.isfinite(tf[hit]).mean() > 0.99
        both = hit & np.isfinite(tf)
        assert np.allclose(tf[both], td[both], rtol=1e-4)


@needs_float
def test_a_glass_blob_in_float_is_the_double_image_within_noise():
    # The first float blob (marched in float) made codermind4's glass blob
    # 0.16% darker, 4.7 standard errors off. Here the glass blob of the scale
    # matrix renders in both precisions at the same two seeds, so the same
    # samples: float and double paths part only where rounding flips a choice
    # (a roulette, a silhouette), and the images differ by a small fraction of
    # the noise (the seed-to-seed scatter). Measured: bias 0.02 standard
    # errors, RMS difference 0.02 of the noise; the old float march's 0.16%
    # would be 3.4 standard errors.
    scene = _matrix_scene(1.0, "zones").replace(width=48, height=36)
    imgs = {p: [lt.render(scene.replace(precision=p), spp=32, seed=s, progress=False).astype(np.float64)
                for s in (1, 2)] for p in ("float", "double")}
    f, d = (np.mean(imgs[p], axis=0) for p in ("float", "double"))
    noise = np.sqrt(sum(((a - b) / 2) ** 2 for a, b in (imgs["float"], imgs["double"])))  # per pixel, of f - d
    sigma = np.sqrt((noise ** 2).mean())
    z = (f - d).mean() / (sigma / np.sqrt(f.size))
    assert abs(z) < 1, z                                                 # no bias
    assert np.sqrt(((f - d) ** 2).mean()) < 0.25 * sigma                # far less apart than noise


@needs_float
def test_the_float_module_marches_a_blob_in_double():
    core = _native.load("baseline", "float")
    cs = core.Scene()
    cs.add_material(diffuse=(1, 1, 1), diffuse2=(1, 1, 1), texture=core.TextureKind.none,
                    texture_scale=1, texture_frame=((1, 0, 0), (0, 1, 0), (0, 0, 1)), bump=0, bump_scale=1,
                    specular=(0, 0, 0), shininess=1, reflection=0, transmission=0, ior=0, absorption=(0, 0, 0))
    # a strength float cannot hold is the double march's business: accepted, and
    # a sphere of radius R sqrt(s / T) = 1 whatever the scale of s and T
    cs.add_blob(centers=np.zeros((1, 3)), strengths=np.array([1e-300]), radius=1.0, threshold=1e-300, zones=8,
                method=core.BlobMethod.zones, tolerance=0.0, material=0, object_id=0)
    assert cs.field(0, (0.5, 0.0, 0.0)) == pytest.approx(4e-300, rel=1e-12)     # s R^2 / r^2, in double
    # lengths must still fit float, the precision of the hits
    with pytest.raises(ValueError, match=r"blob\.centers.*float"):
        cs.add_blob(centers=np.full((1, 3), 1e300), strengths=np.ones(1), radius=1.0, threshold=1.0, zones=8,
                    method=core.BlobMethod.zones, tolerance=0.0, material=0, object_id=0)
    with pytest.raises(ValueError, match=r"blob\.radius.*float"):
        cs.add_blob(centers=np.zeros((1, 3)), strengths=np.ones(1), radius=1e-300, threshold=1.0, zones=8,
                    method=core.BlobMethod.zones, tolerance=0.0, material=0, object_id=0)


@pytest.mark.parametrize("k", [2.0 ** 61, 2.0 ** -61])
def test_lengths_beyond_float_range_are_double(k, float_built):
    scene = _unit(lt.Sphere((0, 0, 0), 1.0)).replace(camera=lt.Camera(position=(0, 0, -5 * k), look_at=(0, 0, 0)))
    scene = scene.replace(objects=[lt.Sphere((0, 0, 0), k)])
    assert P.scale_precision(scene) == "float" and P.resolve(scene) == "double"


def test_a_texture_lattice_cell_is_a_feature(float_built):
    fine = _unit(lt.Sphere((0, 0, 0), 1.0, "m"), materials={"m": lt.Material(texture="marble", texture_scale=1.0)})
    assert P.scene_extent(fine) == (5.0, 1.0) and P.resolve(fine) == "float"
    dense = fine.replace(materials={"m": lt.Material(texture="marble", texture_scale=1e4)})
    assert P.scene_extent(dense)[1] == pytest.approx(1e-4) and P.resolve(dense) == "double"
    bumpy = fine.replace(materials={"m": lt.Material(bump=0.2, bump_scale=1e4)})
    assert P.resolve(bumpy) == "double"


def test_material_and_light_values_beyond_float_range_are_double(float_built):
    fine = _unit(lt.Sphere((0, 0, 0), 1.0, "ink"), materials={"ink": lt.Material(ior=1.5, transmission=1.0, absorption=(1.0, 2.0, 3.0))})
    assert P.resolve(fine) == "float"
    inky = fine.replace(materials={"ink": lt.Material(ior=1.5, transmission=1.0, absorption=(1e300, 0.0, 0.0))})
    assert P.resolve(inky) == "double" and "1e+300" in P.float_unable(inky)
    bright = fine.replace(lights=[lt.PointLight((0, 3, 0), intensity=1e30)])
    assert P.resolve(bright) == "double"


@needs_float
def test_long_directions_are_the_same_unit_vector_in_float():
    # the sun and a plane normal 1e300 long: scaled by a power of two before
    # the kernel normalises them, so float holds them and double's bits stay
    sky = lt.Environment.sky(sun_direction=(1e300, 1e300, 0.0))
    scene = _unit(lt.Plane((0, -1, 0), (0.0, 1e300, 0.0)), environment=sky)
    ref = _unit(lt.Plane((0, -1, 0), (0.0, 1.0, 0.0)), environment=lt.Environment.sky(sun_direction=(1.0, 1.0, 0.0)))
    for p in ("float", "double"):
        a = lt.render(scene.replace(precision=p), spp=2, progress=False)
        b = lt.render(ref.replace(precision=p), spp=2, progress=False)
        assert a.tobytes() == b.tobytes()
