"""The scene model: validation with errors naming the field, TOML round
trips, scene-file errors with file and line, and derived camera quantities."""

import dataclasses
import math

import numpy as np
import pytest

import lentis as lt

NAN, INF = float("nan"), float("inf")


# --------------------------------------------------------------------------
# validation: ValueError naming the field
# --------------------------------------------------------------------------

def _one_nan_texel():
    img = np.ones((4, 8, 3), dtype=np.float32)
    img[2, 5, 1] = np.nan
    return img


BAD = [
    # (constructor, field regex)
    (lambda: lt.Sphere(center=(NAN, 0, 0)), r"sphere\.center"),
    (lambda: lt.Sphere(center=(0, INF, 0)), r"sphere\.center"),
    (lambda: lt.Sphere(center=(0, 0)), r"sphere\.center"),
    (lambda: lt.Plane(normal=(0, 0, 0)), r"plane\.normal"),
    (lambda: lt.Plane(point=(0, 0, -INF)), r"plane\.point"),
    (lambda: lt.Camera(position=(NAN, 0, 0)), r"camera\.position"),
    (lambda: lt.PointLight(position=(0, NAN, 0)), r"light\.position"),
    (lambda: lt.Sphere(radius=-1.0), r"sphere\.radius"),
    (lambda: lt.Sphere(radius=0.0), r"sphere\.radius"),
    (lambda: lt.Sphere(radius=NAN), r"sphere\.radius"),
    (lambda: lt.Scene(width=0), r"scene\.width"),
    (lambda: lt.Scene(height=0), r"scene\.height"),
    (lambda: lt.Scene(width=2.5), r"scene\.width"),
    (lambda: lt.Camera(fov=0.0), r"camera\.fov"),
    (lambda: lt.Camera(fov=180.0), r"camera\.fov"),
    (lambda: lt.Camera(fov=-1.0), r"camera\.fov"),
    (lambda: lt.Camera(fov=NAN), r"camera\.fov"),
    (lambda: lt.Camera(aperture=-0.1), r"camera\.aperture"),
    (lambda: lt.Camera(focus_distance=0.0), r"camera\.focus_distance"),
    (lambda: lt.Camera(blades=2), r"camera\.blades"),
    (lambda: lt.Camera(blades=1), r"camera\.blades"),
    (lambda: lt.Camera(look_at=(0, 0, -5)), r"camera\.look_at"),  # == default position
    (lambda: lt.Camera(up=(0, 0, 3)), r"camera\.up"),  # parallel to the view (+z)
    (lambda: lt.Camera(up=(0, 0, -1)), r"camera\.up"),
    (lambda: lt.Camera(projection="fisheye"), r"camera\.projection"),
    (lambda: lt.Camera(projection="orthographic"), r"camera\.width"),
    (lambda: lt.Camera(width=2.0), r"camera\.width"),
    (lambda: lt.Material(ior=0.0), r"material\.ior"),
    (lambda: lt.Material(ior=-1.0), r"material\.ior"),
    (lambda: lt.Material(reflection=1.5), r"material\.reflection"),
    (lambda: lt.Material(reflection=-0.1), r"material\.reflection"),
    (lambda: lt.Material(transmission=1.0), r"material\.transmission"),
    (lambda: lt.Material(absorption=0.5), r"material\.absorption"),
    (lambda: lt.Material(diffuse=(-0.1, 0, 0)), r"material\.diffuse"),
    (lambda: lt.Material(texture="wood"), r"material\.texture"),
    (lambda: lt.Material(bump=1.0), r"material\.bump"),
    (lambda: lt.Scene(objects=[lt.Sphere(material="gold")]), r"objects\[0\]\.material.*gold"),
    (lambda: lt.Scene(objects=[lt.Sphere(), lt.Plane(material="x")], materials={"y": lt.Material()}),
     r"objects\[1\]\.material"),
    (lambda: lt.Scene(objects=[lt.Sphere(name="a"), lt.Sphere(name="a")]), r"objects\[1\]\.name"),
    (lambda: lt.Scene(camera=lt.Camera(focus_on="nobody")), r"camera\.focus_on"),
    (lambda: lt.Scene(camera=lt.Camera(focus_on=(0, 0, -10))), r"camera\.focus_on"),  # behind the camera
    (lambda: lt.Scene(objects=[lt.Sphere(), "sphere"]), r"objects\[1\]"),
    (lambda: lt.Scene(shadows="soft"), r"scene\.shadows"),
    (lambda: lt.Scene(max_depth=0), r"scene\.max_depth"),
    (lambda: lt.Blob(centers=[]), r"blob\.centers"),
    (lambda: lt.Blob(centers=np.zeros((0, 3))), r"blob\.centers"),
    (lambda: lt.Blob(centers=[(0, 0, NAN)]), r"blob\.centers"),
    (lambda: lt.Blob(zones=1), r"blob\.zones"),
    (lambda: lt.Blob(method="marching"), r"blob\.method"),
    (lambda: lt.Blob(strengths=[1.0, 2.0]), r"blob\.strengths"),
    (lambda: lt.Blob(strengths=[-1.0]), r"blob\.strengths"),
    (lambda: lt.Blob(threshold=0.0), r"blob\.threshold"),
    (lambda: lt.PointLight(intensity=-1.0), r"light\.intensity"),
    (lambda: lt.PointLight(falloff="linear"), r"light\.falloff"),
    (lambda: lt.PointLight(color=(1, -1, 1)), r"light\.color"),
    (lambda: lt.Environment.latlong(np.full((4, 8, 3), np.nan, dtype=np.float32)), r"environment\.image"),
    (lambda: lt.Environment.latlong(_one_nan_texel()), r"environment\.image.*1 NaN"),
    (lambda: lt.Environment.latlong(np.zeros((0, 8, 3))), r"environment\.image"),
    (lambda: lt.Environment.latlong(np.zeros((4, 0, 3))), r"environment\.image"),
    (lambda: lt.Environment.latlong(np.zeros((4, 8))), r"environment\.image"),
    (lambda: lt.Environment.latlong(-np.ones((4, 8, 3))), r"environment\.image"),
    (lambda: lt.Environment.cubemap([np.zeros((4, 4, 3))] * 5), r"environment\.faces"),
    (lambda: lt.Environment.cubemap([np.zeros((4, 4, 3))] * 5 + [np.zeros((2, 2, 3))]), r"environment\.faces"),
    (lambda: lt.Environment.cubemap(np.zeros((6, 4, 3, 3))), r"environment\.image"),
    (lambda: lt.Environment.constant(-1.0), r"environment\.color"),
    (lambda: lt.Environment.sky(sun_direction=(0, 0, 0)), r"environment\.sun_direction"),
]


@pytest.mark.parametrize("make,field", BAD, ids=[f"{i}-{f}" for i, (_, f) in enumerate(BAD)])
def test_invalid_values_raise_value_error_naming_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_valid_edge_values_are_accepted():
    # the open and closed ends of the documented ranges
    lt.Camera(fov=1e-6)
    lt.Camera(fov=179.999)
    lt.Camera(blades=3, aperture=0.0)
    lt.Material(reflection=0.0, transmission=1.0, ior=1.0)
    lt.Blob(zones=2)
    lt.Blob(zones=4096)
    lt.Scene(width=1, height=1)
    lt.PointLight(intensity=0.0)
    lt.Blob(centers=[(0, 0, 0), (1, 0, 0)], strengths=[1.0, -0.5])


def test_normalisation_of_fields():
    m = lt.Material(diffuse=0.5, specular=1)
    assert m.diffuse == (0.5, 0.5, 0.5) and m.specular == (1.0, 1.0, 1.0)
    s = lt.Sphere(center=np.array([1, 2, 3]), radius=2)
    assert s.center == (1.0, 2.0, 3.0) and type(s.center[0]) is float and type(s.radius) is float
    # blob sources given as lists stay tuples; given as arrays they stay
    # (read-only float64) arrays, equal in value to the tuple blob (issue 30)
    b = lt.Blob(centers=[[0, 0, 0], [1, 1, 1]], strengths=[1, 2])
    assert b.centers == ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)) and b.strengths == (1.0, 2.0)
    a = lt.Blob(centers=np.array([[0, 0, 0], [1, 1, 1]]), strengths=np.array([1, 2]))
    assert a.centers.dtype == np.float64 and not a.centers.flags.writeable and a.strengths.dtype == np.float64
    assert np.array_equal(a.centers, b.centers) and np.array_equal(a.strengths, b.strengths) and a == b
    # an environment image is read-only (the scene is immutable)
    env = lt.Environment.latlong(np.ones((2, 4, 3)))
    assert env.image.dtype == np.float32 and not env.image.flags.writeable


def test_replace_revalidates():
    cam = lt.Camera()
    with pytest.raises(ValueError, match=r"camera\.fov"):
        cam.replace(fov=200.0)
    with pytest.raises(ValueError, match=r"camera\.fov"):
        dataclasses.replace(cam, fov=0.0)
    with pytest.raises(ValueError, match=r"sphere\.radius"):
        lt.Sphere().replace(radius=-2.0)
    scene = lt.Scene(objects=[lt.Sphere(name="ball")], camera=lt.Camera(focus_on="ball"))
    with pytest.raises(ValueError, match=r"camera\.focus_on"):
        scene.replace(objects=[])  # the focus target disappears
    with pytest.raises(ValueError, match=r"scene\.width"):
        scene.replace(width=-3)
    ok = scene.replace(width=10)
    assert ok.width == 10 and scene.width == 640  # frozen original untouched
    with pytest.raises(dataclasses.FrozenInstanceError):
        scene.width = 3  # type: ignore[misc]


# --------------------------------------------------------------------------
# derived camera quantities
# --------------------------------------------------------------------------

def test_camera_physical():
    cam = lt.Camera.physical(50, 2.8, sensor_width_mm=36, focus_distance=3.0)
    assert cam.fov == pytest.approx(math.degrees(2 * math.atan(36 / (2 * 50))), rel=1e-12)
    assert cam.fov == pytest.approx(39.597752709049864, rel=1e-12)  # the classic 50 mm on full frame
    assert cam.aperture == pytest.approx(0.05 / (2 * 2.8), rel=1e-15)
    assert cam.focus_distance == 3.0
    with pytest.raises(ValueError, match="f_number"):
        lt.Camera.physical(50, 0)
    with pytest.raises(ValueError, match="focal_length_mm"):
        lt.Camera.physical(-50, 2)


def test_focus_distance_resolution():
    pos = np.array([1.0, 2.0, -6.0])
    look = np.array([0.3, 0.0, 0.0])
    fwd = (look - pos) / np.linalg.norm(look - pos)
    p = np.array([2.0, -1.0, 3.0])
    cam = lt.Camera(position=tuple(pos), look_at=tuple(look), focus_on=tuple(p), focus_distance=99.0)
    s = lt.Scene(camera=cam)
    assert s.focus_distance() == pytest.approx(np.dot(p - pos, fwd), rel=1e-12)
    # default: the look distance; explicit focus_distance; named object centre
    assert lt.Scene(camera=cam.replace(focus_on=None, focus_distance=None)).focus_distance() == \
        pytest.approx(np.linalg.norm(look - pos), rel=1e-12)
    assert lt.Scene(camera=cam.replace(focus_on=None)).focus_distance() == 99.0
    blob = lt.Blob(centers=[(0, 0, 0), (2, 0, 2)], name="b")
    s = lt.Scene(camera=cam.replace(focus_on="b"), objects=[lt.Sphere(), blob])
    assert s.focus_distance() == pytest.approx(np.dot(np.array([1.0, 0, 1.0]) - pos, fwd), rel=1e-12)


def test_camera_frame_is_orthonormal_and_right_handed():
    cam = lt.Camera(position=(1, 2, -6), look_at=(0.3, 0, 0), up=(0.1, 1, 0))
    fwd, right, up = (np.array(v) for v in cam.frame())
    for v in (fwd, right, up):
        assert np.linalg.norm(v) == pytest.approx(1, abs=1e-12)
    assert abs(fwd @ right) < 1e-12 and abs(fwd @ up) < 1e-12 and abs(right @ up) < 1e-12
    np.testing.assert_allclose(np.cross(right, fwd), up, atol=1e-12)
    # the docs/conventions.md example: looking along +z with +y up, right is -x (right-handed world)
    f, r, u = lt.Camera().frame()
    np.testing.assert_allclose(r, (-1, 0, 0), atol=1e-15)


# --------------------------------------------------------------------------
# TOML round trip
# --------------------------------------------------------------------------

def _everything(env):
    mats = {
        "glass": lt.Material(diffuse=0.0, specular=(1.2, 1.1, 1.0), shininess=60.0, reflection=0.9,
                             transmission=0.9, ior=1.5, absorption=(0.1, 0.2, 0.3)),
        "marble": lt.Material(diffuse=(0.5, 0.5, 0.5), diffuse2=(0.15, 0.01, 0.15), texture="marble",
                              texture_scale=0.05, bump=0.1, bump_scale=0.3),
        "turb": lt.Material(texture="turbulence", diffuse2=0.1),
        "plain": lt.Material(),
    }
    objs = [
        lt.Sphere(center=(0.1, 0.2, 0.3), radius=1 / 3, material="glass", name="ball"),
        lt.Sphere(),
        lt.Plane(point=(0, -1, 0), normal=(0.0, 1.0, 1e-3), material="marble", name="floor"),
        lt.Blob(centers=[(-1, 0, 0), (1, 0.5, 0)], radius=0.8, strengths=[1.0, -0.25], threshold=0.7,
                zones=12, method="exact", tolerance=1e-7, material="turb", name="blob"),
        lt.Blob(centers=[(0, 3, 0)]),
    ]
    lights = [lt.PointLight(position=(5, 5, -5), color=(0.6, 0.7, 1.0), intensity=2.5, falloff="inverse_square"),
              lt.PointLight()]
    return lt.Scene(width=33, height=17,
                    camera=lt.Camera(position=(0.0, 1.0, -5.0), look_at=(0, 0, 0), up=(0, 1, 0.1), fov=47.5,
                                     aperture=0.05, focus_on="ball", blades=6, blade_rotation=15.0,
                                     aperture_ratio=0.5),
                    materials=mats, objects=objs, lights=lights, environment=env,
                    max_depth=12, rr_depth=4, shadows="transmissive")


ENVS = {
    "none": lambda: None,
    "constant": lambda: lt.Environment.constant((0.1, 0.2, 0.3)),
    "sky": lambda: lt.Environment.sky(zenith=(0, 0, 1), sun_direction=(1, 2, -1), sun_color=(10, 9, 8), sun_size=1.5),
    "latlong": lambda: lt.Environment.latlong(
        (np.random.default_rng(0).random((8, 16, 3)) * 7).astype(np.float32), scale=2.5),
    "cubemap": lambda: lt.Environment.cubemap(
        [np.full((4, 4, 3), k, dtype=np.float32) + np.arange(4)[:, None, None] / 7 for k in range(6)]),
}


@pytest.mark.parametrize("env", list(ENVS))
def test_toml_round_trip(tmp_path, env):
    scene = _everything(ENVS[env]())
    path = tmp_path / "s.toml"
    lt.save_scene(scene, path)
    back = lt.load_scene(path)
    assert back == scene
    # equality really compares content
    assert back != scene.replace(width=34)
    assert back.objects[3].strengths == (1.0, -0.25)
    assert back.camera.focus_on == "ball"
    if env == "latlong":
        assert (tmp_path / "s.env.exr").exists()
        np.testing.assert_array_equal(back.environment.image, scene.environment.image)
    if env == "cubemap":
        assert sorted(p.name for p in tmp_path.glob("s.env.*.exr")) == \
            sorted(f"s.env.{t}.exr" for t in ("px", "nx", "py", "ny", "pz", "nz"))


def test_toml_round_trip_orthographic_and_focus_point(tmp_path):
    cam = lt.Camera(position=(3, 4, 5), look_at=(0, 0, 0), projection="orthographic", width=2.5,
                    focus_on=(0.1, 0.2, 0.3))
    scene = lt.Scene(camera=cam, objects=[lt.Sphere()])
    lt.save_scene(scene, tmp_path / "o.toml")
    assert lt.load_scene(tmp_path / "o.toml") == scene


def test_saved_file_omits_defaults(tmp_path):
    import tomllib
    scene = lt.Scene(objects=[lt.Sphere(radius=2.0), lt.Plane(material="m", name="p")],
                     materials={"m": lt.Material(diffuse=(0.1, 0.2, 0.3))},
                     camera=lt.Camera(fov=30.0))
    path = tmp_path / "d.toml"
    lt.save_scene(scene, path)
    data = tomllib.loads(path.read_text())
    assert data == {
        "camera": {"fov": 30.0},
        "materials": {"m": {"diffuse": [0.1, 0.2, 0.3]}},
        "objects": [{"type": "sphere", "radius": 2.0}, {"type": "plane", "material": "m", "name": "p"}],
    }
    # a default scene is an empty file
    lt.save_scene(lt.Scene(), tmp_path / "empty.toml")
    assert tomllib.loads((tmp_path / "empty.toml").read_text()) == {}
    assert lt.load_scene(tmp_path / "empty.toml") == lt.Scene()


def test_floats_round_trip_exactly(tmp_path):
    vals = [0.1, 1 / 3, math.pi, 1e-300, 5e-324, 1e150, 9.999999999999999e149, 2.0 ** -40]
    objs = [lt.Sphere(center=(v, -v, v * 0.5), radius=max(v, 1e-300)) for v in vals]
    scene = lt.Scene(objects=objs, camera=lt.Camera(fov=math.e * 10))
    lt.save_scene(scene, tmp_path / "f.toml")
    back = lt.load_scene(tmp_path / "f.toml")
    for a, b in zip(back.objects, objs):
        assert a.center == b.center and a.radius == b.radius
    assert back.camera.fov == math.e * 10


# --------------------------------------------------------------------------
# scene-file errors
# --------------------------------------------------------------------------

def _write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_malformed_toml_names_the_file_and_line(tmp_path):
    p = _write(tmp_path, "width = 64\nheight = = 3\n")
    with pytest.raises(ValueError, match=r"bad\.toml") as e:
        lt.load_scene(p)
    assert "line 2" in str(e.value)


def test_unknown_key_names_key_and_line(tmp_path):
    text = "width = 64\n\n[camera]\nfov = 40.0\nzoom = 2.0\n\n[[objects]]\ntype = 'sphere'\n"
    with pytest.raises(ValueError, match=r"bad\.toml:5:.*camera\.zoom.*unknown key"):
        lt.load_scene(_write(tmp_path, text))
    text = ("[[objects]]\ntype = 'sphere'\nradius = 1.0\n\n[[objects]]\ntype = 'plane'\n"
            "normal = [0.0, 1.0, 0.0]\nradius = 3.0\n")
    with pytest.raises(ValueError, match=r"bad\.toml:8:.*objects\[1\]\.radius"):
        lt.load_scene(_write(tmp_path, text))
    with pytest.raises(ValueError, match=r"bad\.toml:2:.*scene\.colour"):
        lt.load_scene(_write(tmp_path, "width = 3\ncolour = 1\n"))


def test_wrong_type_names_the_field_and_line(tmp_path):
    text = "height = 40\n[camera]\nposition = [0.0, 0.0, -5.0]\nfov = 'wide'\n"
    with pytest.raises(ValueError, match=r"bad\.toml:4:.*camera\.fov"):
        lt.load_scene(_write(tmp_path, text))
    text = "[[lights]]\nposition = [0.0, 1.0, 0.0]\n[[lights]]\nintensity = -2.0\n"
    with pytest.raises(ValueError, match=r"bad\.toml:4:.*lights\[1\]\.intensity"):
        lt.load_scene(_write(tmp_path, text))
    text = "[[objects]]\ntype = 'sphere'\nradius = 'big'\n"
    with pytest.raises(ValueError, match=r"bad\.toml:3:.*objects\[0\]\.radius"):
        lt.load_scene(_write(tmp_path, text))
    with pytest.raises(ValueError, match=r"objects\[0\]\.type"):
        lt.load_scene(_write(tmp_path, "[[objects]]\ntype = 'cone'\n"))
    with pytest.raises(ValueError, match=r"scene\.width"):
        lt.load_scene(_write(tmp_path, "width = 'big'\n"))


# Regression test (fixed): scenefile._Ctx.wrap extracts the field key from the message with
# r"^[\w]+(?:\[\d+\])?\.(\w+)", which for a material error
# ("materials.glass: material.ior: ...") yields the material NAME "glass", not
# "ior", so the line is never found and the message has no line number.
def test_material_error_names_the_line(tmp_path):
    text = "[materials.glass]\ndiffuse = 0.0\nior = -1.5\n"
    with pytest.raises(ValueError, match=r"bad\.toml:3:.*materials\.glass.*ior"):
        lt.load_scene(_write(tmp_path, text))


def test_material_error_names_the_field(tmp_path):
    text = "[materials.glass]\ndiffuse = 0.0\nior = -1.5\n"
    with pytest.raises(ValueError, match=r"bad\.toml.*materials\.glass.*material\.ior"):
        lt.load_scene(_write(tmp_path, text))


# Regression test (fixed): an error raised by Scene (here an unknown material of objects[2]) is
# wrapped with no section, so _line_of finds the FIRST "material =" line of
# the file (objects[0]'s, line 3) instead of objects[2]'s (line 9).
def test_unknown_material_points_at_the_right_object(tmp_path):
    text = ("[[objects]]\ntype = 'sphere'\nmaterial = 'm'\n[[objects]]\ntype = 'sphere'\nmaterial = 'm'\n"
            "[[objects]]\ntype = 'sphere'\nmaterial = 'gold'\n[materials.m]\ndiffuse = 0.5\n")
    with pytest.raises(ValueError, match=r"bad\.toml:9:.*objects\[2\]\.material"):
        lt.load_scene(_write(tmp_path, text))


def test_unknown_material_in_file_names_the_object(tmp_path):
    text = "[[objects]]\ntype = 'sphere'\nmaterial = 'gold'\n"
    with pytest.raises(ValueError, match=r"bad\.toml:3:.*objects\[0\]\.material.*gold"):
        lt.load_scene(_write(tmp_path, text))


def test_missing_files(tmp_path):
    with pytest.raises(FileNotFoundError):
        lt.load_scene(tmp_path / "nope.toml")
    text = "[environment]\nkind = 'latlong'\npath = 'missing.exr'\n"
    with pytest.raises(ValueError, match=r"environment\.path.*missing\.exr"):
        lt.load_scene(_write(tmp_path, text))


def test_environment_path_is_relative_to_the_scene_file(tmp_path):
    sub = tmp_path / "sub"
    sub.mkdir()
    img = (np.arange(2 * 4 * 3, dtype=np.float32).reshape(2, 4, 3)) / 10
    lt.write_image(sub / "sky.exr", img)
    p = _write(sub, "[environment]\nkind = 'latlong'\npath = 'sky.exr'\nscale = 2.0\n", "s.toml")
    s = lt.load_scene(p)
    np.testing.assert_array_equal(s.environment.image, img)
    assert s.environment.scale == 2.0
    lt.save_scene(s, sub / "t.toml")
    assert lt.load_scene(sub / "t.toml") == s


# Regression test (fixed): save_scene's docstring says "An image environment is referenced by its
# original file when it came from one", but env_writer (scenefile.py) ignores
# env.path and always writes <stem>.env.exr beside the scene.
def test_save_keeps_the_environment_file_reference(tmp_path):
    img = np.ones((2, 4, 3), dtype=np.float32)
    lt.write_image(tmp_path / "sky.exr", img)
    p = _write(tmp_path, "[environment]\nkind = 'latlong'\npath = 'sky.exr'\n", "s.toml")
    lt.save_scene(lt.load_scene(p), tmp_path / "t.toml")
    assert "sky.exr" in (tmp_path / "t.toml").read_text()
    assert not (tmp_path / "t.env.exr").exists()


def test_codermind4(codermind4):
    s = codermind4
    assert len(s.objects) == 4 and len(s.lights) == 2
    assert (s.width, s.height) == (640, 480)
    assert s.camera.fov == 90.0
    assert s.focus_distance() == 450.0
    assert s.camera.aperture == pytest.approx(10 / math.sqrt(math.pi), rel=1e-15)  # tutorial's 10 x 10 square
    assert [type(o).__name__ for o in s.objects] == ["Sphere", "Sphere", "Sphere", "Blob"]
    assert s.object_named("glass blob").material == "glass"
    assert s.materials["glass"].ior == 2.0
    assert s.environment.kind == "sky"


# --------------------------------------------------------------------------
# the Python API's rough edges (issue 16)
# --------------------------------------------------------------------------

@pytest.mark.parametrize("make,message", [
    (lambda: lt.Sphere(radus=1), "sphere: unknown field 'radus' (did you mean 'radius'?)"),
    (lambda: lt.Camera(fov_deg=40), "camera: unknown field 'fov_deg' (did you mean 'fov'?)"),
    (lambda: lt.Material(difuse=0.5), "material: unknown field 'difuse' (did you mean 'diffuse'?)"),
    (lambda: lt.PointLight(intensty=2), "light: unknown field 'intensty' (did you mean 'intensity'?)"),
    (lambda: lt.Blob(centres=[(0, 0, 0)]), "blob: unknown field 'centres' (did you mean 'centers'?)"),
    (lambda: lt.Plane(norm=(0, 1, 0)), "plane: unknown field 'norm' (did you mean 'normal'?)"),
    (lambda: lt.Environment(paths=("a",) * 6), "environment: unknown field 'paths' (did you mean 'path'?)"),
    (lambda: lt.Scene(widht=4), "scene: unknown field 'widht' (did you mean 'width'?)"),
    (lambda: lt.Sphere().replace(radus=2), "sphere: unknown field 'radus' (did you mean 'radius'?)"),
    (lambda: lt.Sphere(zzz=1), "sphere: unknown field 'zzz'; fields: center, radius, material, name"),
])
def test_unknown_keywords_are_value_errors_with_a_suggestion(make, message):
    with pytest.raises(ValueError) as e:
        make()
    assert str(e.value).startswith(message)


def test_objects_still_pickle_and_copy():
    import copy
    import pickle
    for obj in (lt.Sphere(radius=2), lt.Camera.physical(50, 2), lt.Environment.sky(), lt.Scene(width=4)):
        assert pickle.loads(pickle.dumps(obj)) == obj and copy.deepcopy(obj) == obj


def test_scene_from_dict_is_exported_and_its_example_runs():
    import doctest
    assert lt.scene_from_dict is lt.scenefile.scene_from_dict and "scene_from_dict" in lt.__all__
    runner = doctest.DocTestRunner()
    for test in doctest.DocTestFinder().find(lt.scene_from_dict, "scene_from_dict"):
        runner.run(test)
    assert runner.tries >= 2 and runner.failures == 0


def test_physical_camera_keeps_its_photographic_values(tmp_path):
    cam = lt.Camera.physical(50, 2.0, focus_distance=3.0)
    assert (cam.focal_length_mm, cam.f_number, cam.sensor_width_mm) == (50.0, 2.0, 36.0)
    # an f-stop sweep in one line: the lens radius follows, the field of view stays
    sweep = [cam.with_f_number(n) for n in (2, 4, 8)]
    assert [c.aperture for c in sweep] == [0.05 / 4, 0.05 / 8, 0.05 / 16]
    assert {c.fov for c in sweep} == {cam.fov} and [c.f_number for c in sweep] == [2, 4, 8]
    # a new focal length changes both
    tele = cam.replace(focal_length_mm=100)
    assert tele.fov == pytest.approx(math.degrees(2 * math.atan(0.18)), rel=1e-15) and tele.aperture == 0.025
    # giving fov or aperture directly drops the value it contradicts, never silently overridden
    wide = cam.replace(fov=90)
    assert wide.fov == 90 and wide.focal_length_mm is None and wide.f_number is None
    assert wide.aperture == cam.aperture
    open_ = cam.replace(aperture=0.1)
    assert open_.aperture == 0.1 and open_.f_number is None and open_.focal_length_mm == 50
    # scene files and sweeps keep them
    scene = lt.Scene(width=8, height=6, camera=cam)
    lt.save_scene(scene, tmp_path / "p.toml")
    back = lt.load_scene(tmp_path / "p.toml")
    assert back == scene and back.camera.f_number == 2.0 and back.camera.focal_length_mm == 50.0
    assert lt.scene_from_dict({"camera": {"focal_length_mm": 35, "f_number": 1.4}}).camera.aperture == 0.035 / 2.8
    items = lt.sweep(scene, **{"camera.f_number": [2.8, 5.6]})
    assert [s.camera.aperture for _, s in items] == [0.05 / 5.6, 0.05 / 11.2]
    items = lt.sweep(scene, **{"camera.aperture": [0.01, 0.02]})   # through Camera.replace
    assert [(s.camera.aperture, s.camera.f_number) for _, s in items] == [(0.01, None), (0.02, None)]
    with pytest.raises(ValueError, match="camera.f_number: needs focal_length_mm"):
        lt.Camera(f_number=2)
    with pytest.raises(ValueError, match="camera.f_number: needs focal_length_mm"):
        lt.Camera().with_f_number(2)
    with pytest.raises(ValueError, match="camera.fov: is derived"):
        lt.Camera.physical(50, 2, fov=30)
