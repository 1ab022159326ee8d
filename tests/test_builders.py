"""Scene builders (lentis.generators) and the copy API used by sweeps (Scene.replace, pickling)."""

import math
import pickle

import numpy as np
import pytest

import lentis as lt
from lentis.generators import focus_row, glass_grid, random_blob, random_blobs

from conftest import film_dirs, gradient_latlong


def project(scene, point):
    """Pixel (column, row) of a world point through the pinhole of docs/conventions.md."""
    cam = scene.camera
    fwd, right, up = (np.array(x) for x in cam.frame())
    d = np.subtract(point, cam.position)
    z = d @ fwd
    t = math.tan(math.radians(cam.fov) / 2)
    sx, sy = (d @ right) / (z * t), (d @ up) / (z * t * scene.height / scene.width)
    return (sx + 1) / 2 * scene.width, (1 - sy) / 2 * scene.height


# --------------------------------------------------------------------------
# random_blob(s)
# --------------------------------------------------------------------------

def test_random_blob_is_deterministic_and_sized():
    a, b, c = random_blob(25, seed=4), random_blob(25, seed=4), random_blob(25, seed=5)
    assert a == b and a != c
    assert len(a.centers) == 25 and len(a.strengths) == 25
    assert all(0.8 <= s <= 1.2 for s in a.strengths)
    xyz = np.array(a.centers)
    assert np.abs(xyz[:, 1]).max() <= 0.5 * a.radius
    # sources at least (1 - jitter) grid cells apart: separate shapes
    dist = np.linalg.norm(xyz[:, None, [0, 2]] - xyz[None, :, [0, 2]], axis=-1) + np.eye(25) * 1e9
    assert dist.min() >= (1 - 0.6) * 4.0 * a.radius - 1e-12


@pytest.mark.parametrize("n", [1, 7, 200])
def test_random_blobs_scene_frames_its_blob(n):
    scene = random_blobs(n, seed=2, width=80, height=60)
    assert scene == random_blobs(n, seed=2, width=80, height=60)
    assert scene != random_blobs(n, seed=3, width=80, height=60)
    assert [o.name for o in scene.objects] == ["floor", "blobs"]
    blob = scene.object_named("blobs")
    assert len(blob.centers) == n and blob.material == "blob"
    cols, rows = zip(*(project(scene, c) for c in blob.centers))
    assert min(cols) > -2 and max(cols) < scene.width + 2, "sources leave the frame sideways"
    assert min(rows) > -2 and max(rows) < scene.height + 2
    obj = lt.render_aovs(scene, "object")["object"]
    assert (obj == 1).sum() > 0.02 * obj.size       # the blob is seen
    assert (obj == 0).any()                          # and the floor
    img = lt.render(scene.replace(width=20, height=15), spp=2, threads=1)
    assert np.isfinite(img).all() and img.max() > 0


def test_random_blobs_method_and_zones():
    s = random_blobs(4, seed=0, zones=20, method="exact")
    assert s.object_named("blobs").zones == 20 and s.object_named("blobs").method == "exact"
    with pytest.raises(ValueError, match="n"):
        random_blobs(0)


# --------------------------------------------------------------------------
# focus_row
# --------------------------------------------------------------------------

def test_focus_row_focuses_on_the_chosen_sphere():
    s = focus_row(5, focus_index=3)
    spheres = [o for o in s.objects if isinstance(o, lt.Sphere)]
    assert len(spheres) == 5 and spheres[3].name == "sphere 4"
    assert s.focus_distance() == pytest.approx(s.camera.depth_of(spheres[3].center))
    assert s.camera.aperture == pytest.approx(0.050 / (2 * 2.0))
    depths = [s.camera.depth_of(o.center) for o in spheres]
    assert depths == sorted(depths)
    with pytest.raises(ValueError, match="focus_index"):
        focus_row(3, focus_index=3)


# --------------------------------------------------------------------------
# glass_grid
# --------------------------------------------------------------------------

def test_glass_grid_layout_and_materials():
    s = glass_grid(3, 4, ior=(1.2, 1.8), absorption=(0.0, 1.0), absorption_color=(0.2, 0.4, 1.0))
    glass = [o for o in s.objects if isinstance(o, lt.Sphere)]
    assert len(glass) == 12 and s.objects[-1].name == "backdrop"
    for o in glass:
        i, j = map(int, o.name.split()[1].split(","))
        m = s.material_of(o)
        assert o.material == f"glass_{i}_{j}"
        assert m.ior == pytest.approx(1.2 + 0.2 * j)             # along the columns
        assert m.absorption == pytest.approx((0.2 * i / 2, 0.4 * i / 2, 1.0 * i / 2))   # along the rows
        assert m.transmission == 1.0 and m.reflection == 1.0 and m.diffuse == (0, 0, 0)
    # column j left of column j+1, row i above row i+1, in the image
    centre = {o.name: project(s, o.center) for o in glass}
    assert centre["glass 0,0"][0] < centre["glass 0,1"][0] and centre["glass 0,0"][1] < centre["glass 1,0"][1]


def test_glass_grid_every_sphere_is_seen_where_it_should_be():
    s = glass_grid(2, 3, width=120, height=90)
    obj = lt.render_aovs(s, "object")["object"]
    for k, o in enumerate(s.objects[:-1]):
        col, row = project(s, o.center)
        assert obj[int(row), int(col)] == k, o.name
    assert (obj == len(s.objects) - 1).any()     # the backdrop behind
    assert (obj != -1).all()                     # the backdrop fills the frame


def test_glass_grid_explicit_values_and_errors():
    s = glass_grid(1, 3, ior=[1.33, 1.5, 2.4], absorption=0.5)
    assert [s.materials[f"glass_0_{j}"].ior for j in range(3)] == [1.33, 1.5, 2.4]
    assert s.materials["glass_0_0"].absorption == pytest.approx((0.05, 0.25, 0.5))
    one = glass_grid(1, 1, ior=(1.5, 2.0))
    assert one.materials["glass_0_0"].ior == 1.5
    with pytest.raises(ValueError, match="spacing"):
        glass_grid(spacing=0.5, radius=0.4)
    with pytest.raises(ValueError, match="ior"):
        glass_grid(1, 3, ior=[1.2, 1.3, 1.4, 1.5])
    with pytest.raises(ValueError, match=r"ior\[0\]"):
        glass_grid(1, 2, ior=(0.0, 1.5))


def test_glass_grid_renders_finite():
    img = lt.render(glass_grid(2, 2, width=24, height=18), spp=2, threads=1)
    assert np.isfinite(img).all() and img.max() > 0


# --------------------------------------------------------------------------
# Scene.replace: copies that re-validate
# --------------------------------------------------------------------------

def test_replace_revalidates(codermind4):
    with pytest.raises(ValueError, match=r"^scene\.width"):
        codermind4.replace(width=0)
    with pytest.raises(ValueError, match=r"^camera\.fov"):
        codermind4.camera.replace(fov=180)
    with pytest.raises(ValueError, match=r"^camera\.aperture"):
        codermind4.replace(camera=codermind4.camera.replace(aperture=-1))
    with pytest.raises(ValueError, match=r"objects\[0\]\.material"):
        codermind4.replace(materials={})
    with pytest.raises(ValueError, match="transmission"):
        codermind4.materials["glass"].replace(ior=None)
    with pytest.raises(ValueError, match="camera.focus_on"):
        codermind4.replace(camera=codermind4.camera.replace(focus_on="no such object"))
    # the focus plane must stay in front of the camera
    with pytest.raises(ValueError, match="behind the camera"):
        codermind4.replace(camera=codermind4.camera.replace(focus_on=(320.0, 240.0, 100.0)))


def test_replace_copies_and_normalises(codermind4):
    s = codermind4.replace(width=160, height=120)
    assert (s.width, s.height) == (160, 120) and (codermind4.width, codermind4.height) == (640, 480)
    assert s.camera is codermind4.camera and s != codermind4
    assert s.replace(width=640, height=480) == codermind4
    # lists become tuples, numpy values become floats: the copy is as validated as the original
    t = codermind4.replace(objects=list(codermind4.objects), lights=[codermind4.lights[0]])
    assert isinstance(t.objects, tuple) and len(t.lights) == 1
    c = codermind4.camera.replace(position=np.array([320, 240, 10]))
    assert c.position == (320.0, 240.0, 10.0) and all(type(x) is float for x in c.position)
    b = codermind4.objects[3].replace(centers=[[0, 0, 0], [0, 0, 0]])
    assert b.centers == ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    # blob sources given as an array stay a read-only float64 array (issue 30), equal in value
    a = codermind4.objects[3].replace(centers=np.zeros((2, 3), dtype=np.int64))
    assert a.centers.dtype == np.float64 and not a.centers.flags.writeable and a == b


# --------------------------------------------------------------------------
# pickling: scenes travel to worker processes
# --------------------------------------------------------------------------

def cube_faces():
    rng = np.random.default_rng(0)
    return rng.uniform(0.1, 2.0, size=(6, 4, 4, 3)).astype(np.float32)


@pytest.mark.parametrize("env", [None, "sky", "latlong", "cubemap", "constant"])
def test_scenes_pickle_round_trip(codermind4, env):
    envs = {None: None, "sky": lt.Environment.sky(sun_direction=(0, 1, 1), sun_color=3.0),
            "latlong": lt.Environment.latlong(gradient_latlong(), scale=2.0),
            "cubemap": lt.Environment.cubemap(cube_faces()), "constant": lt.Environment.constant(0.3)}
    s = codermind4.replace(width=24, height=18, environment=envs[env])
    for protocol in (2, pickle.HIGHEST_PROTOCOL):
        t = pickle.loads(pickle.dumps(s, protocol=protocol))
        assert t == s and t is not s
        assert type(t.objects) is tuple and type(t.materials) is dict
    t = pickle.loads(pickle.dumps(s))
    np.testing.assert_array_equal(lt.render(t, spp=2, seed=5, threads=1), lt.render(s, spp=2, seed=5, threads=1))


def test_unpickled_environment_image_is_equal(codermind4):
    env = lt.Environment.latlong(gradient_latlong())
    t = pickle.loads(pickle.dumps(env))
    assert t == env and t.image.dtype == np.float32 and t.image.shape == env.image.shape


def test_conftest_film_model_agrees_with_project(codermind4):
    # the projection helper above inverts the docs/conventions.md film mapping of conftest
    d = film_dirs(codermind4.camera, codermind4.width, codermind4.height, np.array(100.5), np.array(40.5))
    col, row = project(codermind4, np.add(codermind4.camera.position, 300 * d))
    assert (col, row) == pytest.approx((100.5, 40.5))
