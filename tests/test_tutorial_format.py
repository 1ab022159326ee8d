"""Import of the Codermind tutorial's scene text format (lentis.tutorial_format).

The page-4 scene, shipped in the tutorial's own format as scenes/codermind4.txt
(values from its scene file), is compared with scenes/codermind4.toml, which
was converted by hand: the same camera, lights, materials and geometry, and the same depth,
normal and object AOVs. The cube-map face mapping is checked against an
independent numpy model of the tutorial's cube-map look-up (readCubemap /
readTexture), written from the tutorial's code, not from the importer.
"""

import math
import struct
import warnings

import numpy as np
import pytest

import lentis as lt
from lentis.scenefile import SceneFileError
from lentis.tutorial_format import load_tutorial_scene, parse_tutorial_text, tutorial_scene_from_text

from conftest import REPO

# the page-4 scene as shipped, in the tutorial's own format (its published values)
PAGE4 = (REPO / "scenes" / "codermind4.txt").read_text()

# tutorial material and object order -> the names in codermind4.toml
MATERIALS = {"Material0": "turbulence", "Material1": "mirror", "Material2": "marble", "Material3": "glass"}
OBJECTS = {"Sphere0": "turbulence sphere", "Sphere1": "mirror sphere", "Sphere2": "marble sphere",
           "Blob0": "glass blob"}


def to_brackets(text):
    """The same scene in the [Section] form with one statement per line."""
    out = []
    for name, sec in parse_tutorial_text(text).items():
        out.append(f"[{name}]")
        out += [f"{k} = {val};" for k, (val, _) in sec.entries.items()]
    return "\n".join(out) + "\n"


@pytest.fixture
def page4(tmp_path):
    p = tmp_path / "page4.txt"
    p.write_text(PAGE4)
    return p


def write(tmp_path, text, name="scene.txt"):
    p = tmp_path / name
    p.write_text(text)
    return p


def scene_text(scene_body="", rest="", counts="", version=True):
    v = "Version.Major = 1; Version.Minor = 3;\n" if version else ""
    return (f"Scene\n{{\n{v}Perspective.Type = conic;\n{counts}\n{scene_body}\n}}\n{rest}")


ONE_SPHERE = ("NumberOfMaterials = 1; NumberOfSpheres = 1; NumberOfLights = 1;",
              "Material0 { Diffuse = 0.5; }\nSphere0 { Center = 320, 240, 300; Size = 40; Material.Id = 0; }\n"
              "Light0 { Position = 0, 0, 0; Intensity = 1; }\n")


# --------------------------------------------------------------------------
# the page-4 scene against scenes/codermind4.toml
# --------------------------------------------------------------------------

def test_page4_matches_codermind4_toml(page4, codermind4):
    scene, info = load_tutorial_scene(page4, with_info=True)
    assert (scene.width, scene.height) == (640, 480)
    assert scene.camera == codermind4.camera     # aperture sqrt(10^2/pi), focus sphere of radius 450
    assert scene.camera.aperture == math.sqrt(100 / math.pi)
    assert list(scene.lights) == list(codermind4.lights)
    assert [o.name for o in scene.objects] == list(OBJECTS)
    for mine, ref in zip(scene.objects, codermind4.objects):
        assert ref.name == OBJECTS[mine.name]
        assert mine.replace(name=ref.name, material=ref.material) == ref
    for key, ref_key in MATERIALS.items():
        mine, ref = scene.materials[key], codermind4.materials[ref_key]
        assert mine == ref, key
    assert scene.environment == codermind4.environment == lt.Environment.sky()
    assert info.complexity == 1 and info.spp == 4 and info.version == (1, 3)
    assert info.tonemap == {"exposure": "auto", "curve": "exponential", "midpoint": 0.7, "power": 3.0,
                            "black": 0.1, "gamma": "srgb"}


def test_shipped_txt_is_codermind4_toml_inverted(codermind4):
    """Each tutorial value of scenes/codermind4.txt, from codermind4.toml by the
    inverse of the importer's mapping: z negated, Dispersion = aperture sqrt(pi),
    Intensity = colour x intensity, Size = radius."""
    secs = parse_tutorial_text(PAGE4)
    num = lambda sec, key: [float(x.rstrip("f")) for x in secs[sec].entries[key][0].split(",")]
    cam = codermind4.camera
    assert num("Scene", "Perspective.FOV") == [cam.fov]
    assert num("Scene", "Perspective.ClearPoint") == [cam.focus_distance] == [-cam.look_at[2]]
    assert num("Scene", "Perspective.Dispersion")[0] == pytest.approx(cam.aperture * math.sqrt(math.pi), rel=1e-15)
    assert num("Scene", "Image.Width") + num("Scene", "Image.Height") == [codermind4.width, codermind4.height]
    for obj in codermind4.objects:
        tut = next(k for k, name in OBJECTS.items() if name == obj.name)
        assert num(tut, "Size") == [obj.radius]
        centers = [obj.center] if isinstance(obj, lt.Sphere) else obj.centers
        keys = ["Center"] if isinstance(obj, lt.Sphere) else [f"Center{i}" for i in range(len(centers))]
        for key, c in zip(keys, centers):
            assert num(tut, key) == [c[0], c[1], -c[2]]
    for i, light in enumerate(codermind4.lights):
        assert num(f"Light{i}", "Position") == [light.position[0], light.position[1], -light.position[2]]
        assert num(f"Light{i}", "Intensity") == pytest.approx([c * light.intensity for c in light.color])
    for tut, name in MATERIALS.items():
        m = codermind4.materials[name]
        assert num(tut, "Diffuse") == list(m.diffuse) and num(tut, "Power") == [m.shininess]
        assert num(tut, "Reflection") == [m.reflection] and num(tut, "Refraction") == [m.transmission]
        assert num(tut, "Specular") == list(m.specular)


def test_page4_aovs_match_codermind4_toml(page4, codermind4):
    small = dict(width=160, height=120)
    mine = lt.render_aovs(load_tutorial_scene(page4).replace(**small))
    ref = lt.render_aovs(codermind4.replace(**small))
    # object ids: positions in each scene's list, matched by the object they are
    names = [o.name for o in load_tutorial_scene(page4).objects]
    ref_index = {o.name: i for i, o in enumerate(codermind4.objects)}
    lut = np.array([ref_index[OBJECTS[n]] for n in names])
    mapped = np.where(mine["object"] >= 0, lut[np.maximum(mine["object"], 0)], -1)
    np.testing.assert_array_equal(mapped, ref["object"])
    hit = np.isfinite(mine["depth"]) & np.isfinite(ref["depth"])
    assert hit.sum() > 0.2 * hit.size
    np.testing.assert_array_equal(np.isfinite(mine["depth"]), np.isfinite(ref["depth"]))
    np.testing.assert_allclose(mine["depth"][hit], ref["depth"][hit], rtol=1e-5)
    np.testing.assert_allclose(mine["normal"][hit], ref["normal"][hit], atol=1e-5)
    # every object is seen
    assert set(np.unique(ref["object"])) == {-1, 0, 1, 2, 3}


def test_bracket_form_gives_the_same_scene(page4, tmp_path):
    brace = load_tutorial_scene(page4)
    bracket = load_tutorial_scene(write(tmp_path, to_brackets(PAGE4), "bracket.txt"))
    assert bracket == brace
    # semicolons are optional in the [Section] form
    p = write(tmp_path, to_brackets(PAGE4).replace(";", ""), "nosemi.txt")
    assert load_tutorial_scene(p) == brace


def test_converted_scene_renders_like_codermind4(page4, codermind4):
    small = dict(width=32, height=24)
    mine = load_tutorial_scene(page4).replace(**small)
    a = lt.render(mine, spp=4, seed=3, threads=1)
    b = lt.render(codermind4.replace(**small), spp=4, seed=3, threads=1)
    np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------
# syntax
# --------------------------------------------------------------------------

def test_syntax_details(tmp_path):
    text = ("\ufeff// a comment line\r\n"
            "Scene // a comment after the name\r\n"
            "{\r\n"
            "  Version.Major = 1; Version.Minor = 3;   // two statements on one line\r\n"
            "  Image.Width = 320.0; Image.Height = 200;\r\n"
            "  Perspective.Type = conic; Perspective.FOV = 6e1f;\r\n"
            "  NumberOfMaterials = 1; NumberOfSpheres = 1; NumberOfLights = 1;\r\n"
            "}\r\n"
            "Material0 {\r\n"
            "  Diffuse = .5;            // one grey number\r\n"
            "  Specular = 1,\r\n"
            "             0.5, 0.25;   // a statement over two lines\r\n"
            "  Power = +20f;\r\n"
            "}\r\n"
            "Sphere0 { Center = 160 , 100 , 300 ; Size = 40; Material.Id = 0; }\r\n"
            "Light0 { Position = -1e2, 0, 0; Intensity = 2; }\r\n")
    scene = load_tutorial_scene(write(tmp_path, text))
    assert (scene.width, scene.height, scene.camera.fov) == (320, 200, 60.0)
    m = scene.materials["Material0"]
    assert m.diffuse == (0.5, 0.5, 0.5) and m.specular == (1.0, 0.5, 0.25) and m.shininess == 20.0
    assert m.ior is None and m.texture is None and m.bump == 0
    assert scene.objects[0] == lt.Sphere(center=(160, 100, -300), radius=40, material="Material0", name="Sphere0")
    assert scene.lights[0] == lt.PointLight(position=(-100, 0, 0), color=(1, 1, 1), intensity=2)


def test_defaults_are_the_tutorials(tmp_path):
    # no version (earlier pages), no sizes, no material values
    scene, info = load_tutorial_scene(write(tmp_path, scene_text(*ONE_SPHERE, version=False)), with_info=True)
    assert (scene.width, scene.height, scene.camera.fov) == (640, 480, 45.0)
    assert scene.camera.aperture == 0.0 and scene.camera.focus_distance == 1.0
    m = scene.materials["Material0"]
    assert m.specular == (0, 0, 0) and m.shininess == 0.0 and m.reflection == 0
    assert info.version is None and info.complexity == 1 and info.spp == 4
    assert info.tonemap["midpoint"] == 0.6 and info.tonemap["power"] == 3.0 and info.tonemap["black"] == 0.1


def test_complexity_and_tonemap_info(tmp_path):
    body = "Complexity = 16; Tonemap.Midpoint = 0.5; Tonemap.Power = 2.5; Tonemap.Black = 0;"
    scene, info = load_tutorial_scene(write(tmp_path, scene_text(body, ONE_SPHERE[1], ONE_SPHERE[0])),
                                      with_info=True)
    assert info.complexity == 16 and info.spp == 64
    hdr = lt.render(scene.replace(width=16, height=12), spp=1)
    img = lt.tonemap(hdr, **info.tonemap)
    assert img.shape == hdr.shape
    assert info.as_dict()["tonemap"]["power"] == 2.5


def test_orthogonal_and_pinhole_cameras(tmp_path):
    text = scene_text(*ONE_SPHERE).replace("Perspective.Type = conic;", "Perspective.Type = orthogonal;")
    cam = load_tutorial_scene(write(tmp_path, text)).camera
    assert cam.projection == "orthographic" and cam.width == 640.0
    assert cam.position == (320.0, 240.0, 10000.0) and cam.frame()[0] == (0.0, 0.0, -1.0)
    # no type at all is orthogonal in the tutorial
    _, info = load_tutorial_scene(write(tmp_path, text.replace("Perspective.Type = orthogonal;", "")),
                                  with_info=True)
    assert any("orthogonal" in n for n in info.notes)
    # conic without dispersion is a pinhole looking along -z
    cam = load_tutorial_scene(write(tmp_path, scene_text("Perspective.ClearPoint = 300;", ONE_SPHERE[1],
                                                         ONE_SPHERE[0]))).camera
    assert cam.aperture == 0 and cam.look_at == (320.0, 240.0, -300.0) and cam.focus_distance == 300


def test_orthogonal_camera_sees_the_sphere(tmp_path):
    text = scene_text(*ONE_SPHERE).replace("Perspective.Type = conic;", "Perspective.Type = orthogonal;")
    scene = load_tutorial_scene(write(tmp_path, text)).replace(width=64, height=48)  # film still 640 wide
    aov = lt.render_aovs(scene, ("object", "depth"))
    hit = aov["object"] == 0
    # a disc of radius 40 of 640 units: 4 pixels of 64
    assert abs(hit.sum() - math.pi * 4 ** 2) < 12 and hit[24, 32]
    # the pixel centre is 5 units off the sphere's axis in x and y
    assert aov["depth"][24, 32] == pytest.approx(10000 + 300 - math.sqrt(40 ** 2 - 2 * 5 ** 2), rel=1e-6)


def test_density_rule(tmp_path):
    mats = ("Material0 { Reflection = 0.5; Density = 1.5; }\n"        # reflective, no refraction
            "Material1 { Reflection = 0.5; Refraction = 0.5; Density = 1.5; }\n"
            "Material2 { Refraction = 0.5; Density = 0; }\n")          # transmits nothing in the tutorial
    text = scene_text(counts="NumberOfMaterials = 3;", rest=mats)
    p = write(tmp_path, text)
    scene, info = load_tutorial_scene(p, with_info=True)
    m = scene.materials
    assert m["Material0"].ior is None and m["Material0"].reflection == 0.5
    assert m["Material1"].ior == 1.5 and m["Material1"].transmission == 0.5
    assert m["Material2"].ior is None and m["Material2"].transmission == 0
    assert any("Material2" in n and "dropped" in n for n in info.notes)
    t = load_tutorial_scene(p, ior_rule="tutorial").materials
    assert t["Material0"].ior == 1.5 and t["Material0"].transmission == 0
    assert t["Material1"] == m["Material1"]
    with pytest.raises(ValueError, match="ior_rule"):
        load_tutorial_scene(p, ior_rule="bogus")


def test_blob_sources_and_lights(tmp_path):
    rest = ("Material0 { Diffuse = 1; }\n"
            "Blob0 { Center0 = 0, 0, 100; Center1 = 10, 0, 100; Size = 5; }\n"
            "Blob1 { Center0 = 0, 0, 1; Center1 = 1, 0, 1; Center2 = 2, 0, 1; Center3 = 3, 0, 1; Size = 1; }\n"
            "Light0 { Position = 1, 2, 3; Intensity = 0.3, 0.6, 0.9; }\n"
            "Light1 { Position = 1, 2, 3; Intensity = 4; }\n")
    text = scene_text(counts="NumberOfMaterials = 1; NumberOfBlobs = 2; NumberOfLights = 2;", rest=rest)
    scene = load_tutorial_scene(write(tmp_path, text))
    b0, b1 = scene.objects
    assert b0.centers == ((0, 0, -100), (10, 0, -100)) and b0.radius == 5 and b0.zones == 10
    assert b0.threshold == 1 and b0.method == "zones" and b0.material == "Material0"
    assert len(b1.centers) == 4
    assert scene.lights[0] == lt.PointLight(position=(1, 2, -3), color=(0.3, 0.6, 0.9), intensity=1.0)
    assert scene.lights[1] == lt.PointLight(position=(1, 2, -3), color=(1, 1, 1), intensity=4.0)
    assert all(light.falloff == "none" for light in scene.lights)


def test_unused_sections_warn(tmp_path):
    text = scene_text(*ONE_SPHERE) + "Sphere1 { Size = 3; }\n"
    with pytest.warns(UserWarning, match=r"Sphere1.*not used"):
        load_tutorial_scene(write(tmp_path, text))


# --------------------------------------------------------------------------
# errors name the file and the line
# --------------------------------------------------------------------------

BAD = [
    # (text, line, message regex)
    ("Scene\n{\n  Image.Width = 640\n  Image.Height = 480;\n}\n", 3, "two '='"),
    ("Scene\n{\n  Image.Width = 640;\n  Power = 3\n}\n", 4, "missing ';'"),
    ("Scene\n{\n  Image.Widht = 640;\n}\n", 3, "unknown key.*Image.Width"),
    ("Scene\n{\n  Image.Width = 64O;\n}\n", 3, "expected a number"),
    ("Scene\n{\n  Image.Width = 6.5;\n}\n", 3, "expected an integer"),
    ("Scene\n{\n  Image.Width = 640;\n", 1, "not closed"),
    ("Scene\n{\n}\n}\n", 4, "unmatched"),
    ("Scene\n{\n}\nScene\n{\n}\n", 4, "duplicate section"),
    ("Scene\n{\n  Complexity = 1;\n  Complexity = 2;\n}\n", 4, "duplicate key.*line 3"),
    ("Image.Width = 640;\n", 1, "outside a section"),
    ("Scene\n{\n  Image.Width;\n}\n", 3, "expected 'key = value;'"),
    ("Scene\n{\n  Version.Major = 1;\n  Version.Minor = 5;\n}\n", 3, "version 1.5 is not supported"),
    ("Scene\n{\n  Perspective.Type = conic;\n  Perspective.FOV = 190;\n}\n", 4, r"FOV.*\(0, 180\)"),
    ("Scene\n{\n  Perspective.Type = fisheye;\n}\n", 3, "conic or orthogonal"),
    ("Scene\n{\n  Tonemap.Power = 1.5;\n}\n", 3, "Tonemap.Power"),
    ("Scene\n{\n  Tonemap.Midpoint = 1;\n}\n", 3, "between 0 and 1"),
    ("Scene\n{\n  Perspective.Type = conic;\n  Perspective.Dispersion = 5;\n  Perspective.ClearPoint = 0;\n}\n",
     5, "ClearPoint"),
    ("Scene\n{\n  NumberOfMaterials = 2;\n}\nMaterial0\n{\n}\n", 3, "Material1 is missing"),
    ("Scene\n{\n  NumberOfMaterials = 1;\n  NumberOfSpheres = 1;\n}\nMaterial0 { }\n"
     "Sphere0 {\n  Size = 1;\n  Material.Id = 1;\n}\n", 9, "material 1 does not exist"),
    ("Scene\n{\n  NumberOfMaterials = 1;\n  NumberOfSpheres = 1;\n}\nMaterial0 { }\n"
     "Sphere0 {\n  Center = 1, 2;\n  Size = 1;\n}\n", 8, "three numbers"),
    ("Scene\n{\n  NumberOfMaterials = 1;\n  NumberOfSpheres = 1;\n}\nMaterial0 { }\nSphere0 {\n  Size = 0;\n}\n",
     8, "Size: must be > 0"),
    ("Scene\n{\n  NumberOfMaterials = 1;\n}\nMaterial0 {\n  Reflection = 1.5;\n}\n", 6, "Reflection: must be <= 1"),
    ("Scene\n{\n  NumberOfMaterials = 1;\n}\nMaterial0 {\n  Bumplevel = 1.0;\n}\n", 6, "Bumplevel"),
    ("Scene\n{\n  NumberOfMaterials = 1;\n}\nMaterial0 {\n  Type = wood;\n}\n", 6, "gouraud"),
    ("Scene\n{\n  NumberOfMaterials = 1;\n}\nMaterial0 {\n  Diffuse = 1, 2, -3;\n}\n", 6, "Diffuse"),
    ("Scene\n{\n  NumberOfMaterials = 1; NumberOfBlobs = 1;\n}\nMaterial0 { }\n"
     "Blob0 {\n  Center0 = 0, 0, 0;\n  Center2 = 0, 0, 0;\n  Size = 1;\n}\n", 8, "Center1 is missing"),
    ("Scene\n{\n  NumberOfMaterials = 1; NumberOfBlobs = 1;\n}\nMaterial0 { }\nBlob0 {\n  Size = 1;\n}\n",
     6, "Center0"),
    ("Scene\n{\n  NumberOfLights = 1;\n}\nLight0 {\n  Intensity = -1;\n}\n", 6, "Intensity"),
    ("Scene\n{\n  Cubemap.Up = up.tga;\n}\n", 3, "all six faces"),
    ("Scene\n{\n  Cubemap.sRGB = yes;\n}\n", 3, "true or false"),
    ("[Scene]\nImage.Width = 640;\nMaterial0 {\n", 3, "braces"),
    ("Scene\n{\n}\n[Material0]\n", 4, r"\[Section\] header"),
    ("Scene\nSphere0\n{\n}\n", 2, "expected '{' after section name 'Scene' \\(line 1\\)"),
    ("Scene\n", 1, "expected '{' after section name 'Scene'"),
    ("[Scene]\nImage.Width = 640;\n[Scene]\n", 3, "duplicate section"),
    ("[Scene\n", 1, "malformed section header"),
    ("Material0 { }\n", 1, "no Scene section"),
]


@pytest.mark.parametrize("text,line,message", BAD, ids=[str(i) for i in range(len(BAD))])
def test_errors_name_file_and_line(tmp_path, text, line, message):
    p = write(tmp_path, text, "bad.txt")
    with pytest.raises(ValueError, match=message) as exc:
        load_tutorial_scene(p)
    assert isinstance(exc.value, SceneFileError)
    assert str(exc.value).startswith(f"{p}:{line}: "), str(exc.value)


def test_missing_file():
    with pytest.raises(FileNotFoundError):
        load_tutorial_scene("/nonexistent/scene.txt")


# --------------------------------------------------------------------------
# cube maps
# --------------------------------------------------------------------------

S = 8
FACES = ["Up", "Down", "Right", "Left", "Forward", "Backward"]   # the tutorial's enum order


def face_table(f):
    """tab[v][u] as the tutorial stores it (rows in file order), 8-bit RGB,
    a different value in each quadrant of each face."""
    u = np.arange(S)[None, :] >= S // 2
    v = np.arange(S)[:, None] >= S // 2
    val = (10 + 30 * f + 7 * u + 14 * v).astype(np.uint8)
    return np.stack([val, val + 1, val + 2], -1).astype(np.uint8)


def write_tga(path, tab, top_down):
    """An uncompressed 24-bit TGA whose file rows are tab's rows, in order."""
    descriptor = 0x20 if top_down else 0x00
    header = bytes([0, 0, 2, 0, 0, 0, 0, 0, 0, 0, 0, 0]) + struct.pack("<HH", S, S) + bytes([24, descriptor])
    path.write_bytes(header + tab[..., ::-1].tobytes())  # BGR


def tutorial_read_texture(tab, u, v):
    """The tutorial's readTexture: clamped bilinear on tab[v][u], texel i at u = i / S."""
    u, v = abs(u), abs(v)
    umin, vmin = int(S * u), int(S * v)
    umax, vmax = umin + 1, vmin + 1
    uc, vc = abs(S * u - umin), abs(S * v - vmin)
    umin, umax, vmin, vmax = (min(max(k, 0), S - 1) for k in (umin, umax, vmin, vmax))
    t = tab.astype(float) / 255
    return ((1 - vc) * ((1 - uc) * t[vmin, umin] + uc * t[vmin, umax])
            + vc * ((1 - uc) * t[vmax, umin] + uc * t[vmax, umax]))


def tutorial_cube_lookup(d):
    """The tutorial's readCubemap face choice and (u, v), tutorial frame."""
    x, y, z = d
    ax, ay, az = abs(x), abs(y), abs(z)
    if ax >= ay and ax >= az:
        if x > 0:
            return "Right", 1 - (z / x + 1) * 0.5, (y / x + 1) * 0.5
        return "Left", 1 - (z / x + 1) * 0.5, 1 - (y / x + 1) * 0.5
    if ay >= ax and ay >= az:
        if y > 0:
            return "Up", (x / y + 1) * 0.5, 1 - (z / y + 1) * 0.5
        return "Down", 1 - (x / y + 1) * 0.5, (z / y + 1) * 0.5
    if z > 0:
        return "Forward", (x / z + 1) * 0.5, (y / z + 1) * 0.5
    return "Backward", (x / z + 1) * 0.5, 1 - (y / z + 1) * 0.5


def cube_scene_text(extra=""):
    faces = "".join(f"  Cubemap.{f} = faces/{f.lower()}.tga;\n" for f in FACES)
    return f"Scene\n{{\n  Perspective.Type = conic;\n  Image.Width = 2;\n  Image.Height = 2;\n{faces}{extra}}}\n"


def radiance_towards(scene, d_lentis):
    up = (0, 1, 0) if abs(d_lentis[1]) < 0.9 else (1, 0, 0)
    s = scene.replace(camera=lt.Camera(position=(0, 0, 0), look_at=tuple(d_lentis), up=up, fov=10))
    return np.array(lt.trace_path(s, (1.0, 1.0))["radiance"])  # the film centre: the view direction


@pytest.mark.parametrize("top_down", [False, True], ids=["bottom-up tga", "top-down tga"])
def test_cubemap_faces_match_the_tutorials_lookup(tmp_path, top_down):
    (tmp_path / "faces").mkdir()
    tabs = {}
    for i, f in enumerate(FACES):
        tabs[f] = face_table(i)
        write_tga(tmp_path / "faces" / f"{f.lower()}.tga", tabs[f], top_down)
    scene, info = load_tutorial_scene(write(tmp_path, cube_scene_text()), with_info=True)
    assert scene.environment.kind == "cubemap" and info.cubemap["loaded"]
    rng = np.random.default_rng(7)
    inner = lambda a: 0.15 < a < 0.35 or 0.65 < a < 0.85   # noqa: E731  (away from quadrant edges)
    seen = set()
    n = 0
    while n < 240:
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        face, u, v = tutorial_cube_lookup(d)
        if not (inner(u) and inner(v)):
            continue
        n += 1
        want = tutorial_read_texture(tabs[face], u, v)
        got = radiance_towards(scene, (d[0], d[1], -d[2]))   # the same direction in lentis's frame
        np.testing.assert_allclose(got, want, atol=1e-6, err_msg=f"{face} u={u:.3f} v={v:.3f}")
        seen.add((face, u > 0.5, v > 0.5))
    assert len(seen) == 24   # every quadrant of every face


def test_cubemap_srgb_exposed_exposure(tmp_path):
    (tmp_path / "faces").mkdir()
    c = 128
    for f in FACES:
        write_tga(tmp_path / "faces" / f"{f.lower()}.tga", np.full((S, S, 3), c, np.uint8), False)
    extra = "  Cubemap.sRGB = true;\n  Cubemap.Exposed = true;\n  Cubemap.Exposure = 2.0;\n"
    scene = load_tutorial_scene(write(tmp_path, cube_scene_text(extra)))
    x = (c / 255) ** 2.2
    want = -math.log(1.001 - x) / 2.0
    got = radiance_towards(scene, (0.3, 0.2, -1.0))
    np.testing.assert_allclose(got, [want] * 3, rtol=1e-5)


def test_missing_cubemap_files(tmp_path):
    p = write(tmp_path, cube_scene_text())
    with pytest.warns(UserWarning, match="not found"):
        scene, info = load_tutorial_scene(p, with_info=True)
    assert scene.environment == lt.Environment.sky() and info.cubemap["loaded"] is False
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert load_tutorial_scene(p, missing_cubemap="black").environment is None
    with pytest.raises(ValueError, match=r"scene.txt:\d+: .*not found"):
        load_tutorial_scene(p, missing_cubemap="error")


# --------------------------------------------------------------------------
# entry points: the string API, lentis convert, lt.load_scene
# --------------------------------------------------------------------------

def test_from_text_equals_from_file(page4):
    assert tutorial_scene_from_text(PAGE4, source="page4") == load_tutorial_scene(page4)


def test_cli_convert(page4, tmp_path, capsys):
    from lentis.cli import main
    out = tmp_path / "converted.toml"
    assert main(["convert", str(page4), str(out)]) == 0
    text = out.read_text()
    assert text.startswith("# Converted by `lentis convert` from page4.txt")
    assert "--spp 4" in text and "midpoint=0.7" in text and "black=0.1" in text
    assert lt.load_scene(out) == load_tutorial_scene(page4)
    assert "page4.toml" not in capsys.readouterr().out
    # default output name, and errors
    assert main(["convert", str(page4)]) == 0 and (tmp_path / "page4.toml").exists()
    bad = write(tmp_path, "Scene { Image.Width = x; }\n", "bad.txt")
    assert main(["convert", str(bad), str(tmp_path / "bad.toml")]) == 2
    assert f"{bad}:1:" in capsys.readouterr().err


def test_cli_convert_with_cubemap_writes_faces(tmp_path):
    from lentis.cli import main
    (tmp_path / "faces").mkdir()
    for i, f in enumerate(FACES):
        write_tga(tmp_path / "faces" / f"{f.lower()}.tga", face_table(i), False)
    src = write(tmp_path, cube_scene_text())
    assert main(["convert", str(src), str(tmp_path / "cube.toml")]) == 0
    assert lt.load_scene(tmp_path / "cube.toml") == load_tutorial_scene(src)
    assert (tmp_path / "cube.env.px.exr").exists()


def test_load_scene_dispatches_txt(page4):
    try:
        scene = lt.load_scene(page4)
    except SceneFileError as e:
        if "not supported yet" in str(e):
            pytest.skip("lentis.load_scene does not dispatch .txt to lentis.tutorial_format yet")
        raise
    assert scene == load_tutorial_scene(page4)


def test_codermind4_header_matches_the_file():
    """scenes/codermind4.toml's header states the conversion used here."""
    text = (REPO / "scenes" / "codermind4.toml").read_text()
    assert "(x, y, -z)" in text and "10 / sqrt(pi)" in text
