"""The packet tracer (cpp/packet.hpp) against one path at a time.

Every lane of a packet computes what trace() computes, so on every scene
the packets take (cameras, samplers, environments, materials, lights and
media) the two trace the same paths, in every module that traces packets:
to the bit where the module does not fuse multiply-adds (the baseline float
one, four lanes), and where it does (AVX2, AVX-512: the compiler fuses the
lane code and the scalar code apart) within rounding, their difference a
small fraction of the noise.
"""

import numpy as np
import pytest

import lentis as lt
from lentis import _native
from lentis.render import build_core_scene

from conftest import gradient_latlong

#: (instruction set, precision) of every module here that traces packets
PACKET_MODULES = [(isa, p) for p in _native.precisions_built() for isa in _native.runnable(p)
                  if _native.load(isa, p).PACKETS]
MODULE_IDS = [f"{isa}-{p}" for isa, p in PACKET_MODULES]
pytestmark = pytest.mark.skipif(not PACKET_MODULES, reason="no module here traces packets")

GLASS = lt.Material(ior=1.5, reflection=1.0, transmission=1.0)
TINTED = lt.Material(ior=1.33, reflection=1.0, transmission=1.0, absorption=(0.4, 0.1, 0.0))
MIRROR = lt.Material(diffuse=(0.1, 0.1, 0.1), reflection=0.7, specular=(0.5, 0.5, 0.5))
MARBLE = lt.Material(diffuse=(0.9, 0.8, 0.7), diffuse2=(0.2, 0.3, 0.5), texture="marble", bump=0.3)
CAM = lt.Camera(position=(0, 0.5, -6), look_at=(0, 0, 0), fov=50)


def _scene(**kw):
    base = dict(width=24, height=18, camera=CAM,
                materials={"glass": GLASS, "tinted": TINTED, "mirror": MIRROR, "marble": MARBLE},
                objects=[lt.Sphere(center=(-1.2, 0, 0), radius=1.0, material="glass"),
                         lt.Sphere(center=(1.2, 0, 0.5), radius=0.9, material="mirror"),
                         lt.Sphere(center=(0, 0, 0), radius=0.4, material="tinted"),
                         lt.Plane(point=(0, -1, 0), normal=(0, 1, 0), material="marble")],
                lights=[lt.PointLight(position=(3, 4, -3), color=(1, 1, 1), intensity=30)],
                environment=lt.Environment.latlong(gradient_latlong()))
    base.update(kw)
    return lt.Scene(**base)


def _cube_faces(size=16, seed=4):
    """Six faces of random texels: every bilinear weight and every face shows."""
    rng = np.random.default_rng(seed)
    return [(0.05 + rng.random((size, size, 3))).astype(np.float32) for _ in range(6)]


CUBE = lt.Environment.cubemap(_cube_faces(), scale=1.5)
# a sun low over the horizon, large enough to cover many pixels
SUNNY = lt.Environment.sky(sun_direction=(0.3, 0.25, 1.0), sun_color=(4.0, 3.0, 2.0), sun_size=12.0)

CASES = {
    "pinhole, lat-long": _scene(),
    "thin lens": _scene(camera=CAM.replace(aperture=0.3, focus_distance=6)),
    "blades, focus sphere": _scene(camera=CAM.replace(aperture=0.3, blades=5, focus_surface="sphere")),
    "orthographic": _scene(camera=CAM.replace(projection="orthographic", width=6.0)),
    "sky, transmissive shadows": _scene(environment=lt.Environment.sky(), shadows="transmissive"),
    "constant, no lights": _scene(environment=lt.Environment.constant(0.4), lights=[]),
    "no environment": _scene(environment=None),
    "cube map": _scene(environment=CUBE),
    "cube map, thin lens": _scene(environment=CUBE, camera=CAM.replace(aperture=0.3, focus_distance=6)),
    "sky with a sun": _scene(environment=SUNNY, camera=CAM.replace(look_at=(0, 0.5, 0), fov=90)),
    "camera inside glass": _scene(camera=CAM.replace(position=(-1.2, 0, 0.2), look_at=(2, 0, 3))),
    "nested media": _scene(objects=[lt.Sphere(center=(0, 0, 0), radius=1.5, material="glass"),
                                    lt.Sphere(center=(0, 0, 0), radius=0.7, material="tinted")]),
    # the specular vertex in lanes: index-matched and denser glass, a glass
    # plane, perfect and partial mirrors, roulette from the first vertex on
    # throughputs that absorption lowered in every channel
    "specular lanes": _scene(
        materials={"glass": GLASS, "tinted": TINTED, "mirror": MIRROR, "marble": MARBLE,
                   "matched": lt.Material(ior=1.0, reflection=1.0, transmission=1.0),
                   "dense": lt.Material(ior=2.4, reflection=0.8, transmission=0.9, diffuse=(0.2, 0.2, 0.2)),
                   "perfect": lt.Material(reflection=1.0),
                   "smoky": lt.Material(ior=1.4, reflection=1.0, transmission=1.0, absorption=(0.5, 0.8, 1.2))},
        objects=[lt.Sphere(center=(-1.2, 0, 0), radius=1.0, material="dense"),
                 lt.Sphere(center=(1.2, 0, 0.5), radius=0.9, material="perfect"),
                 lt.Sphere(center=(0, 0.2, -1), radius=0.5, material="matched"),
                 lt.Sphere(center=(0, -0.4, 0.5), radius=0.4, material="smoky"),
                 lt.Plane(point=(0, -1, 0), normal=(0, 1, 0), material="glass"),
                 lt.Plane(point=(0, 0, 4), normal=(0, 0, -1), material="mirror")],
        rr_depth=1),
    # local shading in lanes: Lambert with and without Blinn-Phong, a
    # texture without bump, lights at either falloff, one under the floor
    # and one inside a sphere, spheres shadowing the floor and each other
    "shading lanes": _scene(
        materials={"glass": GLASS, "mirror": MIRROR,
                   "matte": lt.Material(diffuse=(0.7, 0.6, 0.5)),
                   "shiny": lt.Material(diffuse=(0.2, 0.5, 0.8), specular=(0.6, 0.6, 0.6), shininess=20),
                   "checker": lt.Material(diffuse=(0.9, 0.8, 0.7), diffuse2=(0.2, 0.3, 0.5), texture="marble")},
        objects=[lt.Sphere(center=(-1.2, 0, 0), radius=1.0, material="matte"),
                 lt.Sphere(center=(1.2, 0, 0.5), radius=0.9, material="shiny"),
                 lt.Sphere(center=(0.1, 1.3, -0.4), radius=0.35, material="mirror"),
                 lt.Sphere(center=(0.2, -0.6, -1.4), radius=0.3, material="glass"),
                 lt.Plane(point=(0, -1, 0), normal=(0, 1, 0), material="checker")],
        lights=[lt.PointLight(position=(3, 4, -3), intensity=30),
                lt.PointLight(position=(-2, 3, -4), color=(1.0, 0.5, 0.2), intensity=20, falloff="inverse_square"),
                lt.PointLight(position=(0, -3, 0), intensity=10),
                lt.PointLight(position=(-1.2, 0, 0), intensity=10)]),
}


def _pass(scene, packets, module, sampler="sobol", begin=3, end=22, mask=None, seed=11):
    """One render pass of `scene` in `module` (instruction set, precision), with or without packets."""
    isa, precision = module
    with _native.using(isa):
        cs = build_core_scene(scene.replace(precision=precision), sampler)
    assert type(cs).__module__ == f"lentis.{_native.MODULES[module]}"
    cs.packets = packets
    buf = np.zeros((scene.height, scene.width, 3))
    even = np.zeros_like(buf)
    stats = cs.render_pass(buf, sample_begin=begin, sample_end=end, seed=seed, threads=2, active=mask,
                           accum_even=even)
    return buf, even, stats


def _assert_same_paths(scene, module, sampler="sobol", **kw):
    """Packets against one path at a time in `module`: the same bits where it
    does not fuse multiply-adds; where it does, the same paths within
    rounding: the RMS difference under a tenth of the seed-to-seed noise of
    one render (measured on CASES in the AVX2 modules: at most 0.04, most
    below 1e-5) and the means within 1e-3. Returns the packets' image."""
    a, ae, sa = _pass(scene, True, module, sampler, **kw)
    b, be, sb = _pass(scene, False, module, sampler, **kw)
    assert sa["packets"] and not sb["packets"]
    assert np.isfinite(a).all() and sa["nonfinite"] == 0
    if not _native.load(*module).FUSED:
        assert a.tobytes() == b.tobytes() and ae.tobytes() == be.tobytes()
        return a
    c, _, _ = _pass(scene, False, module, sampler, **dict(kw, seed=12))
    # (a floor of rounding for images without noise: an environment seen along one direction)
    tol = max(0.1 * np.sqrt(np.mean((b - c) ** 2)), 1e-5 * np.abs(b).max())
    assert np.sqrt(np.mean((a - b) ** 2)) <= tol, (module, np.sqrt(np.mean((a - b) ** 2)), tol)
    assert abs(a.sum() - b.sum()) <= 1e-3 * abs(b.sum())
    assert np.sqrt(np.mean((ae - be) ** 2)) <= tol
    return a


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("sampler", ["sobol", "random"])
@pytest.mark.parametrize("module", PACKET_MODULES, ids=MODULE_IDS)
def test_packets_trace_the_paths_of_one_path_at_a_time(name, sampler, module):
    # four to sixteen lanes (cpp/simd.hpp): every lane traces trace()'s path in its own precision
    a = _assert_same_paths(CASES[name], module, sampler)
    assert a.max() > 0


@pytest.mark.parametrize("module", PACKET_MODULES, ids=MODULE_IDS)
def test_packets_under_an_adaptive_mask_and_odd_sample_ranges(module):
    scene = CASES["thin lens"]
    mask = (np.random.default_rng(2).random((scene.height, scene.width)) < 0.4).astype(np.uint8)
    for begin, end in ((0, 1), (5, 6), (7, 30)):
        a = _assert_same_paths(scene, module, begin=begin, end=end, mask=mask)
        assert (a[mask == 0] == 0).all() and a[mask == 1].max() > 0


@pytest.mark.parametrize("method", ["zones", "exact"])
@pytest.mark.parametrize("module", PACKET_MODULES, ids=MODULE_IDS)
def test_packets_whose_lanes_ask_the_scene(method, module):
    # blobs (a float module takes a small zone blob's bound in lanes and its
    # march lane by lane), and more bounded objects than are tested in list
    # order (each lane's closest hit is Scene::intersect's, the object
    # tree). Blob scenes render in a module no wider than AVX2 by default
    # (lentis._native.core_for); here in each packet module.
    blob = _scene(objects=[lt.Blob(centers=[(0, 0, 0), (1, 0, 0)], radius=0.8, method=method, material="glass"),
                           lt.Plane(point=(0, -1, 0), normal=(0, 1, 0), material="marble")])
    crowd = _scene(objects=[lt.Sphere(center=(0.6 * i - 3, 0, 0), radius=0.3, material=m)
                            for i, m in enumerate(["glass", "mirror", "tinted"] * 4)])
    for scene in (blob, crowd):
        assert _assert_same_paths(scene, module).max() > 0


# Environments seen directly: no objects, so every camera ray escapes at
# once. Wide-angle pinholes at the origin towards opposite cube corners see
# three faces each, with their edges and the corner; orthographic cameras
# send every ray along one exact direction: the axes (face centres), the
# edges (|d.x| = |d.y| and the like: the ties of the face choice) and the
# corners, and for the sky the horizon (d.y = 0) and the poles.
ORIGIN = (0.0, 0.0, 0.0)
TIES = [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)]
SUN_LOW = (0.3, 0.25, 1.0)


def _wide(look_at, fov=150):
    return lt.Camera(position=ORIGIN, look_at=look_at, fov=fov)


def _along(d):
    up = (1, 0, 0) if d[0] == 0 and d[2] == 0 else (0, 1, 0)
    return lt.Camera(position=ORIGIN, look_at=d, up=up, projection="orthographic", width=1.0)


def _seen_directly(env, cam, size=(16, 12)):
    return lt.Scene(width=size[0], height=size[1], camera=cam, objects=[], lights=[], environment=env)


def _centre_directions(scene):
    """Unit directions of the pinhole rays through the pixel centres (camera.hpp's film_direction)."""
    fwd, right, up = (np.array(v) for v in scene.camera.frame())
    t = np.tan(np.radians(scene.camera.fov) / 2)
    py, px = np.mgrid[0:scene.height, 0:scene.width] + 0.5
    sx = (2 * px / scene.width - 1) * t
    sy = (1 - 2 * py / scene.height) * t * scene.height / scene.width
    d = sx[..., None] * right + sy[..., None] * up + fwd
    return (d / np.linalg.norm(d, axis=-1, keepdims=True)).reshape(-1, 3)


def _assert_packets_match(scene, module):
    a = _assert_same_paths(scene, module, begin=0, end=9)
    assert a.min() > 0
    return a


@pytest.mark.parametrize("module", PACKET_MODULES, ids=MODULE_IDS)
def test_cube_map_lanes_trace_the_paths_of_one_path_at_a_time_on_every_face(module):
    wide = [_seen_directly(CUBE, _wide(c)) for c in ((1, 1, 1), (-1, -1, -1))]
    d = np.concatenate([_centre_directions(s) for s in wide])
    major = np.abs(d).argmax(axis=1)
    faces = 2 * major + (d[np.arange(len(d)), major] < 0)
    assert set(faces.tolist()) == set(range(6))       # the two views see all six faces
    for scene in wide:
        _assert_packets_match(scene, module)
    for t in TIES:
        img = _assert_packets_match(_seen_directly(CUBE, _along(t), size=(4, 3)), module)
        assert (img == img[0, 0]).all()               # one direction: one colour


@pytest.mark.parametrize("module", PACKET_MODULES, ids=MODULE_IDS)
def test_sky_lanes_trace_the_paths_of_one_path_at_a_time_around_the_horizon_and_sun(module):
    wide = _seen_directly(SUNNY, _wide((0, 0, 1), fov=120), size=(32, 24))
    d = _centre_directions(wide)
    sun = np.array(SUN_LOW) / np.linalg.norm(SUN_LOW)
    in_disc = d @ sun >= np.cos(np.radians(SUNNY.sun_size))
    assert (d[:, 1] > 0).any() and (d[:, 1] < 0).any() and 10 < in_disc.sum() < len(d) - 10
    img = _assert_packets_match(wide, module)
    assert img.max() > SUNNY.sun_color[0]              # the disc is in the image
    for t in [(0, 0, 1), (1, 0, 0), (0, 1, 0), (0, -1, 0), (1, -1, 0), (0, 1, 1), SUN_LOW]:
        _assert_packets_match(_seen_directly(SUNNY, _along(t), size=(4, 3)), module)
