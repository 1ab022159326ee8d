"""Extreme inputs. Every case asserts a property (finite and
non-negative output, the expected hit or miss, an analytic value, the expected
error and its message), not merely that nothing crashed.

Memory of the largest case: a Renderer keeps two float64 accumulation buffers
(sum and even-sample sum), 2 x H x W x 3 x 8 bytes, and a step allocates two
more of the same size while it runs: 2000 x 1500 is 144 MB held, 288 MB at the
peak of a step, plus the float32 image (36 MB) and the int64 sample counts
(24 MB)."""

import math
import re

import numpy as np
import pytest

import lentis as lt
from lentis.render import build_core_scene

from conftest import BLOB_QUERIES, as_rendered, assert_image_close, film_dirs, gradient_latlong, ray_sphere, tol, write_scene_file

NAN, INF = float("nan"), float("inf")
GLASS = lt.Material(ior=1.5, reflection=1.0, transmission=1.0)


def _render(scene, spp=2, **kw):
    """Render and check the universal properties: finite, non-negative, no
    sample dropped as non-finite by the kernel."""
    r = lt.Renderer(scene, threads=2, **kw).step(spp)
    img = r.image
    assert img.shape == (scene.height, scene.width, 3) and img.dtype == np.float32
    assert r.nonfinite == 0
    assert np.isfinite(img).all() and img.min() >= 0
    return img


def _cam(**kw):
    return lt.Camera(**{"position": (0.0, 0.0, -5.0), "look_at": (0.0, 0.0, 0.0), **kw})


# --------------------------------------------------------------------------
# scene scale
# --------------------------------------------------------------------------

def _scaled_scene(k, method="zones"):
    """The same scene in units k times smaller: lengths x k, absorption and
    texture frequencies / k, inverse-square intensities x k^2."""
    mats = {"glass": lt.Material(ior=1.5, reflection=1.0, transmission=1.0, absorption=(0.3 / k, 0.1 / k, 0.0)),
            "floor": lt.Material(diffuse=(0.7, 0.6, 0.5), reflection=0.3, specular=0.4, texture="marble",
                                 diffuse2=(0.1, 0.2, 0.3), texture_scale=0.7 / k),
            "gel": lt.Material(ior=1.33, reflection=0.8, transmission=0.9, diffuse=(0.2, 0.5, 0.2))}
    return lt.Scene(width=32, height=24,
                    camera=lt.Camera(position=(0, k, -5 * k), look_at=(0, 0, 0), fov=50, aperture=0.1 * k),
                    materials=mats,
                    objects=[lt.Sphere((-0.8 * k, 0, 0), 0.8 * k, "glass"),
                             lt.Plane((0, -k, 0), (0, 1, 0), "floor"),
                             lt.Blob(centers=[(0.8 * k, 0, 0.5 * k), (1.4 * k, 0.4 * k, 0.5 * k)], radius=0.6 * k,
                                     material="gel", method=method)],
                    lights=[lt.PointLight((2 * k, 4 * k, -3 * k), intensity=1.2),
                            lt.PointLight((-3 * k, 3 * k, -2 * k), intensity=9.0 * k * k, falloff="inverse_square")],
                    environment=lt.Environment.sky(), shadows="transmissive")


@pytest.fixture(scope="module")
def scale_reference():
    return {m: (lt.render(_scaled_scene(1.0, m), spp=2, threads=2), lt.render_aovs(_scaled_scene(1.0, m)))
            for m in ("zones", "exact")}


@pytest.mark.parametrize("k", [1e-6, 2.0 ** -20, 1e-3, 1e3, 2.0 ** 20, 1e6])
@pytest.mark.parametrize("method", ["zones", "exact"])
def test_scene_scale(k, method, scale_reference):
    ref_img, ref_aov = scale_reference[method]
    scene = _scaled_scene(k, method)
    img = _render(scene)
    assert_image_close(img, ref_img, scene, atol=1e-5)
    aov = lt.render_aovs(scene)
    np.testing.assert_array_equal(aov["object"], ref_aov["object"])
    hit = np.isfinite(ref_aov["depth"])
    assert hit.mean() > 0.5
    assert np.all(np.isinf(aov["depth"][~hit]))
    if math.log2(k).is_integer():
        # a power-of-two scale is exact in binary floating point: every
        # distance scales bit for bit
        np.testing.assert_array_equal(aov["depth"], ref_aov["depth"] * np.float32(k))
    else:
        # (in float: a depth is the distance of two rounded points of the
        # scene's magnitude M, and these run down to M / 4)
        np.testing.assert_allclose(aov["depth"][hit], ref_aov["depth"][hit] * k, rtol=tol(2e-7, scene, scale=4))
    # (a normal: the hit's rounding, relative to the feature size f, times
    # the curvature, up to about 4 / f on these shapes)
    m, f = lt.precision.scene_extent(scene)
    np.testing.assert_allclose(aov["normal"], ref_aov["normal"], atol=tol(1e-6, scene, scale=4 * m / f))


# --------------------------------------------------------------------------
# field of view, aperture, focus
# --------------------------------------------------------------------------

def _sphere_and_floor(**cam):
    return lt.Scene(width=33, height=25, camera=_cam(**cam),
                    objects=[lt.Sphere((0, 0, 0), 1.0), lt.Plane((0, -1, 0), (0, 1, 0))],
                    lights=[lt.PointLight((3, 3, -3))], environment=lt.Environment.sky())


def test_fov_near_zero():
    scene = _sphere_and_floor(fov=1e-3)
    img = _render(scene)
    aov = lt.render_aovs(scene)
    # the film spans 5 tan(5e-4 deg) = 4e-5 units: every pixel sees the sphere's front
    assert np.all(aov["object"] == 0)
    np.testing.assert_allclose(aov["depth"], 4.0, rtol=1e-7)
    np.testing.assert_allclose(aov["normal"], np.broadcast_to([0, 0, -1], aov["normal"].shape), atol=1e-4)
    assert img.std(axis=(0, 1)).max() < 1e-3 * img.mean()


def test_fov_near_180():
    scene = _sphere_and_floor(fov=179.9)
    img = _render(scene)
    aov = lt.render_aovs(scene)
    # independent model of the film mapping at the extreme (tan(89.95 deg) =
    # 1146): the sphere, else the floor y = -1 for rays going down, else nothing
    j, i = np.mgrid[0:25, 0:33]
    d = film_dirs(scene.camera, 33, 25, i + 0.5, j + 0.5)
    o = np.array(scene.camera.position)
    t_s = ray_sphere(o, d, (0, 0, 0), 1.0)
    with np.errstate(divide="ignore"):
        t_f = np.where(d[..., 1] < 0, (-1 - o[1]) / d[..., 1], np.inf)
    expect = np.where(np.isfinite(t_s), 0, np.where(np.isfinite(t_f), 1, -1))
    np.testing.assert_array_equal(aov["object"], expect)
    assert aov["object"][12, 16] == 0 and (expect == 1).sum() > 300 and (expect == -1).sum() > 300
    np.testing.assert_allclose(aov["depth"], np.minimum(t_s, t_f).astype(np.float32), rtol=1e-6)
    assert img.max() > 0.1


@pytest.mark.parametrize("aperture", [0.0, 1e-9])
def test_pinhole_limit_of_the_lens(aperture):
    pin = _render(_sphere_and_floor(fov=40))
    img = _render(_sphere_and_floor(fov=40, aperture=aperture, blades=5))
    # a 1e-9 lens moves every ray by < 1e-9 rad: the pinhole image
    np.testing.assert_allclose(img, pin, atol=1e-6, rtol=0)


def test_aperture_larger_than_the_scene():
    pin = _render(_sphere_and_floor(fov=40), spp=16)
    img = _render(_sphere_and_floor(fov=40, aperture=100.0), spp=16)
    # everything is defocused: a 100-unit lens averages the whole scene
    assert img.std(axis=(0, 1)).max() < 0.5 * pin.std(axis=(0, 1)).min()
    assert img.max() < 1.5  # the sky and the lit floor are <= 1 + shading


def test_environment_through_any_lens():
    # a constant environment is exactly itself through any lens and focus
    for ap, fd in ((0.0, None), (1e-9, 1e-9), (0.5, 1e-9), (0.5, 1e12), (1e6, 1e12), (1e6, 1e-9)):
        scene = lt.Scene(width=5, height=3, camera=_cam(fov=60, aperture=ap, focus_distance=fd),
                         environment=lt.Environment.constant((0.25, 0.5, 2.0)))
        img = _render(scene)
        assert np.all(img == np.float32([0.25, 0.5, 2.0]))


def test_focus_at_infinity_keeps_the_environment_sharp():
    env = lt.Environment.latlong(gradient_latlong())
    pin = _render(lt.Scene(width=16, height=12, camera=_cam(fov=60), environment=env), spp=4)
    far = _render(lt.Scene(width=16, height=12, camera=_cam(fov=60, aperture=0.5, focus_distance=1e12),
                           environment=env), spp=4)
    # rays differ from the pinhole's by aperture / focus = 5e-13 rad
    np.testing.assert_allclose(far, pin, atol=1e-6, rtol=0)


def test_focus_at_zero_plus_looks_along_the_lens_plane():
    # focus 1e-9: each ray points from its lens point through a focus point
    # 1e-9 ahead, i.e. (nearly) within the lens plane, away from the axis; the
    # image no longer depends on the pixel. The sky (a function of d.y) is then
    # the mean over a circle of the xy-plane, the same in every pixel.
    scene = lt.Scene(width=8, height=6, camera=_cam(fov=60, aperture=0.5, focus_distance=1e-9),
                     environment=lt.Environment.sky())
    img = _render(scene, spp=256)
    mean = img.mean(axis=(0, 1))
    assert np.all(np.abs(img - mean) < 0.02 * mean)
    # the circle of directions (cos a, sin a, 0): sky mean over it
    a = (np.arange(20000) + 0.5) / 20000 * 2 * np.pi
    dy = np.sin(a)
    sky = lt.Environment.sky()
    z, h, g = (np.array(x) for x in (sky.zenith, sky.horizon, sky.ground))
    up = np.sqrt(np.clip(dy, 0, None))[:, None]
    down = np.minimum(1.0, -dy * 8)[:, None]
    col = np.where(dy[:, None] >= 0, (1 - up) * h + up * z, (1 - down) * h + down * g)
    np.testing.assert_allclose(mean, col.mean(axis=0), rtol=0.01)


# --------------------------------------------------------------------------
# samples and image sizes
# --------------------------------------------------------------------------

def test_one_sample_and_many_samples():
    scene = lt.Scene(width=2, height=2, camera=_cam(fov=30), objects=[lt.Sphere((0, 0, 0), 1.0)],
                     lights=[lt.PointLight((3, 3, -3))], environment=lt.Environment.constant(0.3))
    one = _render(scene, spp=1)
    r = lt.Renderer(scene, threads=2).step(4096)
    assert r.spp == 4096 and np.all(r.pixel_spp == 4096) and r.nonfinite == 0
    many = r.image
    half = _render(scene, spp=1024)
    # converged: 4096 and 1024 samples agree far better than 1 sample does
    assert np.abs(many - half).max() < 0.01
    assert np.abs(one - many).max() > np.abs(many - half).max()  # 1 spp is (visibly) noisy
    assert np.all(many > 0) and np.all(many < 1.5)


@pytest.mark.parametrize("w,h", [(1, 1), (1, 17), (17, 1), (17, 9)])
def test_image_shapes_hit_where_expected(w, h):
    scene = lt.Scene(width=w, height=h, camera=_cam(fov=40), objects=[lt.Sphere((0.2, 0.1, 0), 1.0)],
                     environment=lt.Environment.constant(0.5))
    img = _render(scene)
    aov = lt.render_aovs(scene)
    j, i = np.mgrid[0:h, 0:w]
    d = film_dirs(scene.camera, w, h, i + 0.5, j + 0.5)
    t = ray_sphere(np.array(scene.camera.position), d, (0.2, 0.1, 0), 1.0)
    np.testing.assert_array_equal(aov["object"], np.where(np.isfinite(t), 0, -1))
    np.testing.assert_allclose(aov["depth"], t.astype(np.float32), rtol=1e-6)
    # a pixel whose corners all miss sees only the environment, one whose
    # corners all hit only the unlit (black) sphere
    corners = [ray_sphere(np.array(scene.camera.position), film_dirs(scene.camera, w, h, i + a, j + b),
                          (0.2, 0.1, 0), 1.0) for a in (0, 1) for b in (0, 1)]
    miss = np.all([np.isinf(c) for c in corners], axis=0) & np.isinf(t)
    inside = np.all([np.isfinite(c) for c in corners], axis=0) & np.isfinite(t)
    assert miss.any() or inside.any() or w * h == 1
    assert np.all(img[miss] == np.float32(0.5)) and np.all(img[inside] == 0.0)


def test_large_image_one_sample():
    # 2000 x 1500 at 1 spp through the kernel's render pass (the public API
    # adds the Python overhead measured in the next test)
    scene = lt.Scene(width=2000, height=1500, camera=_cam(fov=60),
                     environment=lt.Environment.constant((0.25, 0.5, 0.75)))
    buf = np.zeros((1500, 2000, 3))
    stats = build_core_scene(scene).render_pass(buf, sample_begin=0, sample_end=1, seed=0, threads=2)
    assert stats["nonfinite"] == 0
    assert np.all(buf == [0.25, 0.5, 0.75])


# Regression (fixed; its speed is measured by benchmarks/throughput.py's
# api_overhead, not asserted here): Renderer._pass sorted H*W rows with
# np.unique on every step, 2000 x 1500 at 1 spp took 6.2 s where the kernel
# took 0.36 s. What stays a test is the answer on a large uniform image.
def test_render_of_a_large_uniform_image():
    scene = lt.Scene(width=640, height=480, camera=_cam(fov=60), environment=lt.Environment.constant(0.5))
    img = lt.render(scene, spp=1, threads=2)
    assert img.shape == (480, 640, 3) and np.all(img == 0.5)


# --------------------------------------------------------------------------
# grazing rays
# --------------------------------------------------------------------------

def _core(*objects):
    return build_core_scene(lt.Scene(objects=list(objects)))


def _blob_core(*objects):
    """For queries of a blob's own numerics: conftest.BLOB_QUERIES."""
    return build_core_scene(lt.Scene(objects=list(objects), precision=BLOB_QUERIES))


def test_grazing_sphere():
    scene = lt.Scene(objects=[lt.Sphere((0, 0, 0), 1.0)])
    cs = build_core_scene(scene)
    # 1e-12 and one double ulp off the tangent, and one float ulp; float
    # rounds the first two to 1.0, the tangent ray itself (checked below)
    inside = [off for off in (1 - 1e-12, np.nextafter(1.0, 0.0), 1 - 2.0 ** -24, 0.5) if as_rendered(off, scene) != 1]
    outside = [off for off in (1 + 1e-12, np.nextafter(1.0, 2.0), 1 + 2.0 ** -23) if as_rendered(off, scene) != 1]
    assert len(inside) >= 2 and len(outside) >= 1
    for off in inside:
        hit = cs.intersect((off, 0.0, -3.0), (0, 0, 1))
        assert hit is not None
        assert hit[0] == pytest.approx(3 - math.sqrt(1 - off * off), abs=tol(1e-12, scene, scale=3.0))
        assert np.linalg.norm(hit[2]) == pytest.approx(1.0, abs=tol(1e-15, scene))
    for off in outside:
        assert cs.intersect((off, 0.0, -3.0), (0, 0, 1)) is None
    # exactly tangent: a (double) root at the tangent point, or a miss; never junk
    hit = cs.intersect((1.0, 0.0, -3.0), (0, 0, 1))
    assert hit is None or (hit[0] == 3.0 and hit[2] == (1.0, 0.0, 0.0))


def test_grazing_plane():
    scene = lt.Scene(objects=[lt.Plane((0, -2, 0), (0, 1, 0))])
    cs = build_core_scene(scene)
    assert cs.intersect((0, -2, -3), (0, 0, 1)) is None  # within the plane, parallel
    assert cs.intersect((0, -1.5, -3), (0, 0, 1)) is None  # parallel above it
    for tilt in (1e-12, 1e-6):
        hit = cs.intersect((0, -1.5, -3), (0, -tilt, 1))
        assert hit is not None
        # (float: t ~ 1 / tilt carries the rounding of tilt and of the solve)
        assert hit[0] == pytest.approx(0.5 * math.sqrt(1 + tilt * tilt) / tilt, rel=tol(1e-9, scene))
        assert hit[2][1] == -2.0  # projected onto the plane
    assert cs.intersect((0, -1.5, -3), (0, 1e-12, 1)) is None  # leaving it


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_grazing_blob(method):
    cs = _blob_core(lt.Blob(centers=[(0, 0, 0)], radius=1.0, method=method))
    for off in (1 + 1e-12, 1.0 + 1e-9):
        assert cs.intersect((off, 0.0, -3.0), (0, 0, 1)) is None
    for off in (1.0, 1 - 1e-12):
        hit = cs.intersect((off, 0.0, -3.0), (0, 0, 1))
        # chords below the exact method's feature size (1e-5 R) may be missed
        # (documented in blob.hpp); a reported hit is on the surface
        if hit is not None:
            assert hit[0] == pytest.approx(3.0, abs=1e-5) and np.linalg.norm(hit[2]) == pytest.approx(1.0, abs=1e-9)
        elif method == "zones":
            assert off == 1.0
    hit = cs.intersect((1 - 1e-9, 0.0, -3.0), (0, 0, 1))  # chord 9e-5 > feature
    assert hit is not None


# Regression test (fixed): cpp/integrator.cpp trace(): `entering = dot(r.d, h.ng) < 0` classifies
# a hit with dot == 0 (a ray exactly tangent to a sphere, which Sphere::intersect
# reports as a double root) as LEAVING the glass: n1 = 1.5, n2 = 1, TIR, and
# the reflected ray (still tangent) is offset by offset_ray_origin to the -ng
# side (`dot(w, ng) > 0` is false), i.e. INSIDE the sphere, where it is then
# trapped by TIR at grazing incidence until max_depth: radiance 0 instead of
# 1 in a furnace. Fix: treat dot(r.d, h.ng) == 0 as a touch that does not
# interact (continue the ray unchanged past h.p), or decide entering from the
# medium stack (media.find(obj) < 0) and offset each branch to the side it
# goes to (reflection: +ng_f, transmission: -ng_f) instead of from dot(dir, ng).
TANGENT = [(shape, x) for shape in ("sphere", "blob-zones", "blob-exact")
           for x in (1.0, 1 - 1e-12, float(np.nextafter(1.0, 0.0)), 1 - 1e-9)]


@pytest.mark.parametrize("shape,x", [
    pytest.param(*c)
    if c == ("sphere", 1.0) else c for c in TANGENT])
def test_tangent_camera_rays_through_glass(shape, x):
    # the film-centre ray is (nearly) tangent to a glass sphere / one-source blob
    obj = (lt.Sphere((0, 0, 0), 1.0, "glass") if shape == "sphere"
           else lt.Blob(centers=[(0, 0, 0)], radius=1.0, method=shape.split("-")[1], material="glass"))
    scene = lt.Scene(width=1, height=1, camera=lt.Camera(position=(x, 0, -5), look_at=(x, 0, 0), fov=1e-6),
                     materials={"glass": GLASS}, objects=[obj], environment=lt.Environment.constant(1.0))
    img = _render(scene, spp=16)
    np.testing.assert_allclose(img, 1.0, atol=1e-6)
    for k in range(4):
        p = lt.trace_path(scene, (0.5, 0.5), sample=k)
        assert p["vertices"][-1]["event"] == "escape"
        assert p["radiance"] == (1.0, 1.0, 1.0)  # a furnace: whatever the branch, 1
        v0 = p["vertices"][0]
        if v0["event"] != "escape":
            assert (v0["n1"], v0["n2"]) == (1.0, 1.5)  # met from outside


# --------------------------------------------------------------------------
# TIR, depth limits, indices
# --------------------------------------------------------------------------

def _trapped(max_depth=32, absorption=0.0, rr_depth=8):
    # camera inside a glass sphere at 0.95 R looking perpendicular to the
    # radius: sin(theta) = 0.95 > 1/1.5, TIR at every bounce, forever
    return lt.Scene(width=3, height=3, camera=lt.Camera(position=(0, 0, 0.95), look_at=(1, 0, 0.95), fov=2),
                    materials={"g": lt.Material(ior=1.5, reflection=1.0, transmission=1.0, absorption=absorption)},
                    objects=[lt.Sphere((0, 0, 0), 1.0, "g")], environment=lt.Environment.constant(1.0),
                    max_depth=max_depth, rr_depth=rr_depth)


def test_tir_chain_is_cut_at_the_default_depth():
    scene = _trapped()
    p = lt.trace_path(scene, (1.5, 1.5))
    assert len(p["vertices"]) == 32
    assert all(v["event"] == "reflect" and v["fresnel"] == 1.0 for v in p["vertices"])
    assert p["radiance"] == (0.0, 0.0, 0.0)
    assert np.all(_render(scene, spp=8) == 0.0)


def test_deepest_allowed_cap_terminates():
    p = lt.trace_path(_trapped(max_depth=1 << 12), (1.5, 1.5))
    assert len(p["vertices"]) == 1 << 12 and p["radiance"] == (0.0, 0.0, 0.0)
    # 65536 vertices (the largest max_depth allowed) per sample: ends, black
    assert np.all(_render(_trapped(max_depth=1 << 16).replace(width=1, height=1), spp=2) == 0.0)


def test_tir_with_absorption_and_roulette():
    # absorption lets Russian roulette end the trapped paths: still 0, finite
    scene = _trapped(max_depth=1 << 12, absorption=0.5, rr_depth=2)
    p = lt.trace_path(scene, (1.5, 1.5))
    assert p["vertices"][-1]["event"] == "terminate" and len(p["vertices"]) < 1 << 12
    assert np.all(_render(scene, spp=8) == 0.0)


@pytest.mark.parametrize("ior", [1 + 1e-9, 1.0001, 1.5, 3.0, 10.0, 0.5])
def test_furnace_over_the_ior_range(ior):
    scene = lt.Scene(width=16, height=12, camera=lt.Camera(position=(0.2, 0.1, -3), look_at=(0, 0, 0), fov=60),
                     materials={"g": lt.Material(ior=ior, reflection=1.0, transmission=1.0)},
                     objects=[lt.Sphere((0, 0, 0), 1.0, "g")], environment=lt.Environment.constant(1.0))
    assert (lt.render_aovs(scene)["object"] == 0).mean() > 0.3
    img = _render(scene, spp=8)
    # from outside nothing is trapped in a sphere, except (ior 10, internal F
    # = 0.67 at every bounce) the few paths still inside after 32 vertices
    np.testing.assert_allclose(img, 1.0, atol=1e-4 if ior == 10.0 else 1e-6)


def test_nearly_index_matched_sphere_is_invisible():
    env = lt.Environment.latlong(gradient_latlong())
    base = lt.Scene(width=16, height=12, camera=_cam(fov=50), environment=env)
    ghost = base.replace(materials={"g": lt.Material(ior=1 + 1e-9, transmission=1.0)},
                         objects=[lt.Sphere((0, 0, 0), 1.5, "g")])
    np.testing.assert_allclose(_render(ghost, spp=4), _render(base, spp=4), atol=1e-6)


# --------------------------------------------------------------------------
# blobs: coincident sources, extreme thresholds
# --------------------------------------------------------------------------

@pytest.mark.parametrize("method", ["zones", "exact"])
@pytest.mark.parametrize("eps", [0.0, 1e-12, 1e-6])
def test_coincident_blob_sources(method, eps):
    blob = lt.Blob(centers=[(0, 0, 0), (eps, 0, 0), (0, eps, 0)], radius=1.0, method=method, material="glass")
    # three coincident unit sources: F = 3/r^2 = 1 at r = sqrt(3) (exact); the
    # zone table's g(y) = 1/3 lies between knots, so zones is near, not at, it
    hit = _core(blob.replace(material="default")).intersect((0.0, 0.0, -5.0), (0, 0, 1))
    tol = 1e-6 if method == "exact" else 0.05
    assert hit[0] == pytest.approx(5 - math.sqrt(3), abs=tol)
    scene = lt.Scene(width=12, height=9, camera=_cam(fov=60), materials={"glass": GLASS}, objects=[blob],
                     environment=lt.Environment.constant(1.0))
    assert (lt.render_aovs(scene)["object"] == 0).mean() > 0.3
    img = _render(scene, spp=4)
    # a (near-)sphere traps no path seen from outside: a white furnace
    np.testing.assert_allclose(img, 1.0, atol=1e-6 if eps == 0 else 1e-3)


def test_two_coincident_sources_zones_is_exactly_sqrt2():
    # with N even (>= 4) the zone table has the knot (y = N/k = 2, g = k/N = 1/2), so two
    # coincident unit sources give exactly the sphere of radius sqrt(2)
    for zones in (4, 10, 64):
        blob = lt.Blob(centers=[(0, 0, 0), (0, 0, 0)], radius=1.0, zones=zones)
        hit = _blob_core(blob).intersect((0.0, 0.0, -5.0), (0, 0, 1))
        assert hit[0] == pytest.approx(5 - math.sqrt(2), abs=1e-12)


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_blob_threshold_near_zero_is_huge(method):
    # T = 1e-12: one unit source is a sphere of radius 1e6 around the camera
    blob = lt.Blob(centers=[(0, 0, 0)], radius=1.0, threshold=1e-12, method=method, material="ink")
    scene = lt.Scene(width=1, height=1, camera=lt.Camera(position=(0, 0, -5), look_at=(0, 0, 0), fov=1e-3),
                     materials={"ink": lt.Material(ior=1.0, transmission=1.0, absorption=1e-6)},
                     objects=[blob], environment=lt.Environment.constant(1.0))
    hit = _core(blob.replace(material="default")).intersect((0.0, 0.0, -5.0), (0, 0, 1))
    assert hit[0] == pytest.approx(1e6 + 5, rel=1e-9)
    p = lt.trace_path(scene, (0.5, 0.5))
    assert (p["vertices"][0]["n1"], p["vertices"][0]["event"]) == (1.0, "transmit")
    assert p["radiance"][0] == pytest.approx(math.exp(-1e-6 * (1e6 + 5)), rel=1e-6)
    assert lt.render_aovs(scene)["depth"][0, 0] == pytest.approx(1e6 + 5, rel=1e-7)


def _far_blob_scene(method, distance, threshold):
    # an index-matched absorbing one-source blob of radius r = 1/sqrt(T) at
    # `distance` from the camera; the film-centre ray passes 0.3 r from its centre
    r = 1 / math.sqrt(threshold)
    blob = lt.Blob(centers=[(0, 0, 0)], radius=1.0, threshold=threshold, method=method, material="ink")
    scene = lt.Scene(width=1, height=1,
                     camera=lt.Camera(position=(0, 0.3 * r, -distance), look_at=(0, 0.3 * r, 0), fov=1e-3),
                     materials={"ink": lt.Material(ior=1.0, transmission=1.0, absorption=0.25 / r)},
                     objects=[blob], environment=lt.Environment.constant(1.0))
    return scene, r


# Regression test (fixed): cpp/shapes/blob.hpp intersect_zones(): the per-source quadratic
# y(t) = k (t^2 + 2 bb t + cc) is built from cc = |o - c|^2 relative to the ray
# ORIGIN, so with the camera D source radii away the field - 1 is the
# difference of terms of size (D/R)^2 and the root loses ~1e-16 (D/R)^2 of R:
# at D/R = 5e6 (threshold 1e12 seen from 5 units, or a unit blob seen from
# 5e6) the hit is 3.5e-3 R short of the surface, far beyond the ray offset
# (2^-32 of the scene scale), so the continuation ray hits the same surface
# again: two "transmit" entries push the medium twice, one exit pops it once,
# and the path escapes "inside" the absorbing blob: radiance 0 instead of
# exp(-0.5). Fix: re-origin the ray at the blob's bounding-sphere entry
# (Ray{r.at(t_in), r.d}, then add t_in back) in Blob::intersect, and build the
# event coefficients from perp2 and (t - t_closest) as Sphere::intersect does.
@pytest.mark.parametrize("method,distance,threshold", [
    pytest.param("zones", 5.0, 1e12),
    pytest.param("exact", 5.0, 1e12),
    pytest.param("zones", 1e5, 1.0),
    # Regression test (fixed): cpp/shapes/blob.hpp prepare()/intersect(): for "exact" with one
    # positive source the bounding sphere IS the surface (reach = R), widened
    # only by 1e-12 relative; from 1e5 radii away the ray-sphere solve for
    # [t_in, t_out] has an absolute error ~1e-16 * 1e5 > 1e-12 R, the march
    # starts past the surface ("inside") and never sees a crossing inside the
    # window: the blob is missed entirely. Fix: widen the bound by an amount
    # that covers the solve's error (e.g. 1e-9 (|o - c| + R)), or re-origin the
    # ray near the blob as above.
    pytest.param("exact", 1e5, 1.0),
    ("exact", 1e3, 1.0), ("zones", 1e3, 1.0),
])
def test_small_blob_far_from_the_camera(method, distance, threshold):
    scene, r = _far_blob_scene(method, distance, threshold)
    hit = _blob_core(scene.objects[0].replace(material="default")).intersect(scene.camera.position, (0, 0, 1))
    half = math.sqrt(1 - 0.09) * r  # half the chord
    assert hit is not None and hit[0] == pytest.approx(distance - half, abs=1e-6 * r)
    # The far field is what the scale rule is for: the path renders in the
    # precision the rule gives (double from M / f > 2^10: 1e5 and 1e12 here),
    # whatever LENTIS_PRECISION says. In float (1e3) the chord between the two
    # spawned origins is off by up to the "offset" bound of M, and the
    # transmittance by sigma times that.
    scene = scene.replace(precision=lt.precision.auto_precision(scene))
    p = lt.trace_path(scene, (0.5, 0.5))
    assert [v["event"] for v in p["vertices"]] == ["transmit", "transmit", "escape"]
    sigma = 0.25 / r
    assert p["radiance"][0] == pytest.approx(math.exp(-sigma * 2 * half),
                                             rel=tol(1e-5, scene, "offset", scale=sigma * distance))


# --------------------------------------------------------------------------
# cameras inside things
# --------------------------------------------------------------------------

@pytest.mark.parametrize("shape", ["sphere", "blob"])
def test_camera_inside_an_opaque_object(shape):
    obj = lt.Sphere((0, 0, 0), 2.0) if shape == "sphere" else lt.Blob(centers=[(0, 0, 0), (0.5, 0, 0)], radius=1.5)
    lit_inside = lt.Scene(width=8, height=6, camera=lt.Camera(position=(0, 0, 0), look_at=(0, 0, 1), fov=90),
                          objects=[obj], lights=[lt.PointLight((0.1, 0.2, 0.0))], environment=lt.Environment.constant(1.0))
    img = _render(lit_inside)
    assert np.all(lt.render_aovs(lit_inside)["object"] == 0)
    assert img.min() > 0.05  # the inner wall faces the light (face-forwarded normal)
    dark = lit_inside.replace(lights=[lt.PointLight((0, 0, -10))])
    assert np.all(_render(dark) == 0.0)  # the object itself shadows a light outside; no sky inside


def test_camera_inside_a_glass_half_space():
    # under a water surface (plane y = 0, inside = below), looking straight
    # up from depth h: transmit with 1 - F at normal incidence, the F branch
    # reflects down into endless absorbing water (0)
    h, sigma = 2.0, np.array([0.05, 0.2, 0.6])
    water = lt.Material(ior=1.33, reflection=1.0, transmission=1.0, absorption=tuple(sigma))
    scene = lt.Scene(width=1, height=1, camera=lt.Camera(position=(0, -h, 0), look_at=(0, 0, 0), up=(0, 0, 1), fov=1e-3),
                     materials={"water": water}, objects=[lt.Plane((0, 0, 0), (0, 1, 0), "water")],
                     environment=lt.Environment.constant(1.0))
    v0 = lt.trace_path(scene, (0.5, 0.5))["vertices"][0]
    assert (v0["n1"], v0["n2"]) == (as_rendered(1.33, scene), 1.0)
    assert v0["t"] == pytest.approx(h, rel=tol(1e-12, scene))
    F = ((1.33 - 1) / (1.33 + 1)) ** 2
    img = _render(scene, spp=4096)[0, 0]
    np.testing.assert_allclose(img, (1 - F) * np.exp(-sigma * h), atol=2e-3)


# --------------------------------------------------------------------------
# lights
# --------------------------------------------------------------------------

def _floor_under(objects, materials=None, light=(0, 1, 0), shadows="opaque", intensity=1.0, env=None):
    return lt.Scene(width=12, height=9, camera=lt.Camera(position=(0, 3, -4), look_at=(0, 0, 0), fov=60),
                    materials=materials or {}, objects=[lt.Plane((0, 0, 0), (0, 1, 0)), *objects],
                    lights=[lt.PointLight(light, intensity=intensity)], environment=env, shadows=shadows)


def test_light_inside_an_opaque_sphere_is_fully_shadowed():
    assert _render(_floor_under([])).min() > 0.05
    for shadows in ("opaque", "transmissive"):
        img = _render(_floor_under([lt.Sphere((0, 1, 0), 0.5)], shadows=shadows))
        assert np.all(img == 0.0)


def test_light_inside_a_glass_sphere():
    glass = {"g": lt.Material(ior=1.5, reflection=0.2, transmission=0.7)}
    base = lt.trace_path(_floor_under([]), (6.5, 7.5))["radiance"]
    assert min(base) > 0.1
    objs = [lt.Sphere((0, 1, 0), 0.5, "g")]
    assert lt.trace_path(_floor_under(objs, glass), (6.5, 7.5))["radiance"] == (0.0, 0.0, 0.0)
    scene = _floor_under(objs, glass, shadows="transmissive")
    L = lt.trace_path(scene, (6.5, 7.5))["radiance"]
    np.testing.assert_allclose(L, 0.7 * np.array(base), rtol=tol(1e-12, scene))  # one entry, no absorption
    _render(_floor_under(objs, glass, shadows="transmissive"))


def test_zero_and_huge_intensity_scale_linearly():
    objs = [lt.Sphere((0, 0.5, 0), 0.5, "shiny")]
    mats = {"shiny": lt.Material(specular=0.5, shininess=20)}
    scene = _floor_under(objs, mats, light=(1, 2, -1))
    one = _render(scene)
    assert one.max() > 0.1
    zero = _render(_floor_under(objs, mats, light=(1, 2, -1), intensity=0.0))
    assert np.all(zero == 0.0)
    huge = _render(_floor_under(objs, mats, light=(1, 2, -1), intensity=1e30))
    # a light power beyond 2^60 keeps "auto" in double, so in a float run
    # `one` is float's image against double's: pow(cos, 20) multiplies
    # cos's rounding by the shininess
    np.testing.assert_allclose(huge, one * np.float32(1e30), rtol=tol(1e-6, scene, scale=20))


# A sample is accumulated in float64 and the image is cast to float32, which
# overflows to inf above 3.4e38, though every input is finite and in range.
# Regression test (fixed): python/lentis/render.py Renderer.image: `(self._sum / n).astype(np.float32)`
# turns radiance above float32's range (a valid Environment.constant(1e39), or
# a light of intensity 1e30 and colour 1e9) into inf (with only a numpy
# RuntimeWarning); the kernel's non-finite counter stays 0. Fix: reject
# radiance-carrying inputs above a stated bound (e.g. environment.color,
# image x scale, light color x intensity <= 1e30) with a ValueError naming the
# field, or clip the float32 image to its max and report it.
@pytest.mark.filterwarnings("ignore:overflow encountered in cast")
def test_radiance_beyond_float32_is_not_inf():
    try:
        scene = lt.Scene(width=2, height=2, camera=_cam(), environment=lt.Environment.constant(1e39))
        img = lt.render(scene, spp=1)
    except ValueError as e:
        assert "environment" in str(e)
        return
    assert np.isfinite(img).all()


# --------------------------------------------------------------------------
# empty scenes and environments
# --------------------------------------------------------------------------

def test_empty_scene():
    black = lt.Scene(width=7, height=5, camera=_cam())
    assert np.all(_render(black) == 0.0)
    aov = lt.render_aovs(black)
    assert np.all(aov["object"] == -1) and np.all(np.isinf(aov["depth"])) and np.all(aov["normal"] == 0)
    const = black.replace(environment=lt.Environment.constant((0.1, 0.2, 0.3)))
    assert np.all(_render(const) == np.float32([0.1, 0.2, 0.3]))
    # a lat-long of one texel is that texel everywhere
    one = black.replace(environment=lt.Environment.latlong(np.full((1, 1, 3), 0.7, np.float32)))
    # (float: exactly in double; in float bilinear weights that sum to 1 to rounding)
    np.testing.assert_allclose(_render(one), np.float32(0.7), rtol=tol(0.0, one), atol=0)
    # lights with nothing to light add nothing
    assert np.all(_render(black.replace(lights=[lt.PointLight((0, 0, 0), intensity=1e30)])) == 0.0)


def _bad_texels(kind, value):
    if kind == "latlong":
        img = np.ones((4, 8, 3), np.float32)
        img[1, 2, 0] = value
        return lambda: lt.Environment.latlong(img)
    faces = np.ones((6, 4, 4, 3), np.float32)
    faces[3, 1, 2, 2] = value
    return lambda: lt.Environment.cubemap(faces)


@pytest.mark.parametrize("kind", ["latlong", "cubemap"])
@pytest.mark.parametrize("value,message", [(NAN, "NaN or infinite"), (INF, "NaN or infinite"),
                                           (-INF, "NaN or infinite"), (-1e-3, ">= 0")])
def test_environment_bad_texels(kind, value, message):
    with pytest.raises(ValueError, match=r"environment\.image.*" + re.escape(message)):
        _bad_texels(kind, value)()


@pytest.mark.parametrize("make", [
    lambda: lt.Environment.latlong(np.zeros((0, 0, 3), np.float32)),
    lambda: lt.Environment.latlong(np.zeros((1, 0, 3), np.float32)),
    lambda: lt.Environment.latlong(np.zeros((4, 8, 2), np.float32)),
    lambda: lt.Environment.latlong(np.zeros((8, 3), np.float32)),
    lambda: lt.Environment.cubemap(np.zeros((6, 0, 0, 3), np.float32)),
    lambda: lt.Environment.cubemap(np.zeros((5, 4, 4, 3), np.float32)),
    lambda: lt.Environment(kind="latlong"),
])
def test_environment_bad_shapes(make):
    with pytest.raises(ValueError, match=r"environment\.image.*(shape|\(H, W, 3\)|\(6, S, S, 3\)|needs an image)"):
        make()


# --------------------------------------------------------------------------
# bad input: the field and the allowed range
# --------------------------------------------------------------------------

BAD = [
    # (constructor, field, text stating the allowed range or rule)
    (lambda: lt.Camera(fov=180.0), "camera.fov", "< 180"),
    (lambda: lt.Camera(fov=400.0), "camera.fov", "< 180"),
    (lambda: lt.Camera(fov=0.0), "camera.fov", "> 0"),
    (lambda: lt.Camera(fov=NAN), "camera.fov", "finite"),
    (lambda: lt.Camera(fov="wide"), "camera.fov", "number"),
    (lambda: lt.Camera(aperture=-1e-12), "camera.aperture", ">= 0"),
    (lambda: lt.Camera(aperture=INF), "camera.aperture", "finite"),
    (lambda: lt.Camera(focus_distance=0.0), "camera.focus_distance", "> 0"),
    (lambda: lt.Camera(focus_distance=-INF), "camera.focus_distance", "finite"),
    (lambda: lt.Camera(blades=2), "camera.blades", ">= 3"),
    (lambda: lt.Camera(blades=65), "camera.blades", "<= 64"),
    (lambda: lt.Camera(blades=-1), "camera.blades", ">= 0"),
    (lambda: lt.Camera(blades=3.5), "camera.blades", "integer"),
    (lambda: lt.Camera(blade_rotation=INF), "camera.blade_rotation", "finite"),
    (lambda: lt.Camera(aperture_ratio=0.0), "camera.aperture_ratio", "> 0"),
    (lambda: lt.Camera(projection="fisheye"), "camera.projection", "'perspective', 'orthographic'"),
    (lambda: lt.Camera(projection="orthographic", width=-1.0), "camera.width", "> 0"),
    (lambda: lt.Camera(up=(0, 0, 0)), "camera.up", "non-zero"),
    (lambda: lt.Camera(up=(0, 0, 1)), "camera.up", "parallel"),
    (lambda: lt.Camera(position=(0, 0, 0), look_at=(0, 0, 0)), "camera.look_at", "differ"),
    (lambda: lt.Camera(position=(1, 2)), "camera.position", "3 components"),
    (lambda: lt.Camera(focus_on=""), "camera.focus_on", "non-empty"),
    (lambda: lt.Material(diffuse=(0.5, -0.1, 0.5)), "material.diffuse", ">= 0"),
    (lambda: lt.Material(diffuse2=-1.0), "material.diffuse2", ">= 0"),
    (lambda: lt.Material(specular=(NAN, 0, 0)), "material.specular", "finite"),
    (lambda: lt.Material(shininess=-1.0), "material.shininess", ">= 0"),
    (lambda: lt.Material(reflection=1.01), "material.reflection", "<= 1"),
    (lambda: lt.Material(reflection=-0.01), "material.reflection", ">= 0"),
    (lambda: lt.Material(ior=1.5, transmission=1.01), "material.transmission", "<= 1"),
    (lambda: lt.Material(transmission=0.5), "material.transmission", "needs an ior"),
    (lambda: lt.Material(ior=0.0), "material.ior", "> 0"),
    (lambda: lt.Material(ior=INF), "material.ior", "finite"),
    (lambda: lt.Material(ior=1.5, absorption=(0, 0, -1)), "material.absorption", ">= 0"),
    (lambda: lt.Material(absorption=1.0), "material.absorption", "needs an ior"),
    (lambda: lt.Material(texture="wood"), "material.texture", "'turbulence', 'marble'"),
    (lambda: lt.Material(texture_scale=0.0), "material.texture_scale", "> 0"),
    (lambda: lt.Material(bump=1.0), "material.bump", "< 1"),
    (lambda: lt.Material(bump=-0.5), "material.bump", ">= 0"),
    (lambda: lt.Material(bump_scale=-1.0), "material.bump_scale", "> 0"),
    (lambda: lt.Sphere(radius=0.0), "sphere.radius", "> 0"),
    (lambda: lt.Sphere(radius=INF), "sphere.radius", "finite"),
    (lambda: lt.Sphere(center=(0, NAN, 0)), "sphere.center", "finite"),
    (lambda: lt.Sphere(material=""), "sphere.material", "non-empty"),
    (lambda: lt.Sphere(name=7), "sphere.name", "non-empty string"),
    (lambda: lt.Plane(normal=(0, 0, 0)), "plane.normal", "non-zero"),
    (lambda: lt.Plane(point=(INF, 0, 0)), "plane.point", "finite"),
    (lambda: lt.Blob(centers=[]), "blob.centers", "non-empty"),
    (lambda: lt.Blob(centers=np.zeros((3, 2))), "blob.centers", "(N, 3)"),
    (lambda: lt.Blob(radius=-1.0), "blob.radius", "> 0"),
    (lambda: lt.Blob(strengths=[1.0, 1.0]), "blob.strengths", "one value per centre (1)"),
    (lambda: lt.Blob(strengths=[0.0]), "blob.strengths", "> 0"),
    (lambda: lt.Blob(strengths=[NAN]), "blob.strengths", "finite"),
    (lambda: lt.Blob(threshold=-1.0), "blob.threshold", "> 0"),
    (lambda: lt.Blob(zones=1), "blob.zones", ">= 2"),
    (lambda: lt.Blob(zones=4097), "blob.zones", "<= 4096"),
    (lambda: lt.Blob(method="marching"), "blob.method", "'zones', 'exact'"),
    (lambda: lt.Blob(tolerance=0.0), "blob.tolerance", "> 0"),
    (lambda: lt.PointLight(intensity=-1.0), "light.intensity", ">= 0"),
    (lambda: lt.PointLight(intensity=INF), "light.intensity", "finite"),
    (lambda: lt.PointLight(color=(1, 1, -1)), "light.color", ">= 0"),
    (lambda: lt.PointLight(position=(0, 0, NAN)), "light.position", "finite"),
    (lambda: lt.PointLight(falloff="linear"), "light.falloff", "'none', 'inverse_square'"),
    (lambda: lt.Scene(width=0), "scene.width", ">= 1"),
    (lambda: lt.Scene(height=(1 << 15) + 1), "scene.height", "<= 32768"),
    (lambda: lt.Scene(max_depth=0), "scene.max_depth", ">= 1"),
    (lambda: lt.Scene(max_depth=(1 << 16) + 1), "scene.max_depth", "<= 65536"),
    (lambda: lt.Scene(rr_depth=0), "scene.rr_depth", ">= 1"),
    (lambda: lt.Scene(shadows="soft"), "scene.shadows", "'opaque', 'transmissive'"),
    (lambda: lt.Scene(camera="camera"), "scene.camera", "lentis.Camera"),
    (lambda: lt.Scene(environment="sky"), "scene.environment", "lentis.Environment or None"),
    (lambda: lt.Scene(materials={"m": 1}), "materials.m", "lentis.Material"),
    (lambda: lt.Scene(lights=[lt.Sphere()]), "lights[0]", "PointLight"),
    (lambda: lt.Scene(objects=[lt.Sphere(material="gold")]), "objects[0].material", "unknown material 'gold'"),
    (lambda: lt.Environment(kind="hdr"), "environment.kind", "'constant', 'latlong', 'cubemap', 'sky'"),
    (lambda: lt.Environment.constant(-0.1), "environment.color", ">= 0"),
    (lambda: lt.Environment.latlong(np.ones((2, 4, 3)), scale=-1.0), "environment.scale", ">= 0"),
    (lambda: lt.Environment.sky(sun_size=90.5), "environment.sun_size", "<= 90"),
    (lambda: lt.Environment.sky(ground=(0, -1, 0)), "environment.ground", ">= 0"),
    (lambda: lt.Environment.sky(sun_direction=(0, 0, 0)), "environment.sun_direction", "non-zero"),
    (lambda: lt.Environment.cubemap([np.ones((2, 2, 3))] * 4), "environment.faces", "6 faces"),
]


@pytest.mark.parametrize("make,field,rule", BAD, ids=[f"{f}:{r}" for _, f, r in BAD])
def test_bad_value_names_field_and_range(make, field, rule):
    with pytest.raises(ValueError) as e:
        make()
    msg = str(e.value)
    assert msg.startswith(field), msg
    assert rule in msg, msg


@pytest.mark.parametrize("kwargs,field,rule", [
    ({"spp": 0}, "spp", ">= 1"), ({"spp": 1 << 25}, "spp", "<="), ({"threads": 0}, "threads", ">= 1"),
    ({"seed": -1}, "seed", ">= 0"), ({"sampler": "halton"}, "sampler", "'sobol', 'random'"),
    ({"tolerance": 0.0}, "tolerance", "> 0"), ({"tolerance": NAN}, "tolerance", "finite"),
])
def test_bad_render_arguments(kwargs, field, rule):
    scene = lt.Scene(width=2, height=2)
    with pytest.raises(ValueError) as e:
        lt.render(scene, **{"spp": 1, **kwargs})
    assert str(e.value).startswith(field) and rule in str(e.value), str(e.value)


# The validators accept any finite value, so every finite input must either
# render finitely or raise ValueError, whatever its magnitude.
# Regression test (fixed): python/lentis/_validate.py unit(): n = sqrt(x^2 + y^2 + z^2) underflows
# to 0 for components below ~1e-162 and overflows to inf above ~1.3e154, then
# divides by it: Camera(up=(0, 1e-200, 0)) raises ZeroDivisionError (not
# ValueError), and a camera 1e200 units from its look_at passes validation but
# Scene() / Camera.frame() raise ZeroDivisionError (fwd becomes 0). Fix:
# n = math.hypot(*v) (exact scaling, no overflow) and fail with ValueError when
# n == 0 or the result is not finite.
@pytest.mark.parametrize("make", [
    lambda: lt.Camera(up=(0.0, 1e-200, 0.0)),
    lambda: lt.Scene(width=3, height=3, camera=lt.Camera(position=(0, 0, -1e200), look_at=(0, 0, 0)),
                     objects=[lt.Sphere((0, 0, 0), 1e199)]),
], ids=["tiny-up", "huge-distance"])
def test_extreme_magnitudes_render_or_raise_value_error(make):
    try:
        scene = make()
    except ValueError:
        return
    if isinstance(scene, lt.Scene):
        assert np.isfinite(lt.render(scene, spp=1)).all()


# Regression test (fixed): python/lentis/scene.py Plane: the docstring says the normal is
# "normalised here", but __post_init__ only checks it is not (0, 0, 0);
# cpp/bindings.cpp add_plane normalises with length_sq, which underflows
# (|n| < ~1e-154) or overflows (|n| > ~1e154), and rejects at RENDER time
# with "plane.normal must be non-zero", a message that names no range and
# contradicts the accepted value. Fix: normalise in Plane.__post_init__ via
# math.hypot (store the unit normal), so the kernel always gets a unit vector.
@pytest.mark.parametrize("n", [1e-200, 1e200])
def test_plane_normal_of_any_magnitude(n):
    scene = lt.Scene(width=3, height=3, camera=lt.Camera(position=(0, 1, -3), look_at=(0, 0, 0)),
                     objects=[lt.Plane((0, 0, 0), (0, n, 0))])
    aov = lt.render_aovs(scene)
    assert np.all(aov["object"][2] == 0)


# --------------------------------------------------------------------------
# scene files: malformed TOML, unknown keys, wrong types, missing files
# --------------------------------------------------------------------------

@pytest.mark.parametrize("text,pattern", [
    ("width = 3\nwidth = 4\n", r"s\.toml: malformed TOML.*line 2"),
    ("[camera]\nfov = 40.0\n[camera]\nfov = 50.0\n", r"s\.toml: malformed TOML.*line 3"),
    ("width = [1, 2\n", r"s\.toml: malformed TOML"),
    ("camera = 3\n", r"s\.toml.*camera: must be a table"),
    ("objects = 3\n", r"s\.toml.*objects: must be an array of tables"),
    ("objects = [1]\n", r"s\.toml.*objects\[0\]: must be a table"),
    ("[[objects]]\nradius = 2.0\n", r"s\.toml.*objects\[0\]\.type: must be one of sphere, plane, blob"),
    ("[[objects]]\ntype = 3\n", r"s\.toml:2: objects\[0\]\.type"),
    ("lights = 'x'\n", r"s\.toml.*lights: must be an array of tables"),
    ("[[lights]]\nposition = 'x'\n", r"s\.toml:2: lights\[0\]\.position: must be three numbers"),
    ("[materials]\nglass = 3\n", r"s\.toml.*materials\.glass: must be a table"),
    ("materials = 3\n", r"s\.toml.*materials: must be a table"),
    ("[camera]\nposition = [0.0, 0.0]\n", r"s\.toml:2: camera\.position: must have 3 components"),
    ("[camera]\nfov = 190.0\n", r"s\.toml:2: camera\.fov: must be < 180"),
    ("[[objects]]\ntype = 'blob'\ncenters = [[0.0, 0.0]]\n", r"s\.toml:3: objects\[0\]\.centers"),
    ("[[objects]]\ntype = 'sphere'\ncolour = 1\n", r"s\.toml:3: objects\[0\]\.colour: unknown key"),
    ("[environment]\nkind = 'sky'\nsun = 1\n", r"s\.toml:3: environment\.sun: unknown key"),
    ("[environment]\nkind = 3\n", r"s\.toml:2: environment\.kind: must be one of"),
    ("[environment]\nkind = 'latlong'\n", r"s\.toml.*environment\.path"),
    ("[environment]\nkind = 'cubemap'\npaths = ['a.exr']\n", r"s\.toml:3: environment\.paths.*6 face files"),
    ("[environment]\nkind = 'latlong'\npath = 'nope.exr'\n", r"s\.toml:3: environment\.path: file not found.*nope\.exr"),
    ("shadows = 'soft'\n", r"s\.toml:1: scene\.shadows: must be one of 'opaque', 'transmissive'"),
    ("max_depth = 2.5\n", r"s\.toml:1: scene\.max_depth: must be an integer"),
    ("[camera]\nfocus_on = 'nobody'\n", r"s\.toml:2: camera\.focus_on: no object is named 'nobody'"),
])
def test_scene_file_errors_name_file_field_and_line(tmp_path, text, pattern):
    with pytest.raises(ValueError, match=pattern):
        lt.load_scene(write_scene_file(tmp_path, text))


def test_scene_file_missing_or_not_a_file(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nope\.toml"):
        lt.load_scene(tmp_path / "nope.toml")
    with pytest.raises(OSError, match=re.escape(str(tmp_path))):
        lt.load_scene(tmp_path)


def test_scene_file_with_a_corrupt_environment_image(tmp_path):
    (tmp_path / "bad.exr").write_bytes(b"not an exr file")
    with pytest.raises(OSError, match=r"bad\.exr"):
        lt.load_scene(write_scene_file(tmp_path, "[environment]\nkind = 'latlong'\npath = 'bad.exr'\n"))


# Regression test (fixed): python/lentis/scenefile.py load_scene(): p.read_text(encoding="utf-8")
# is outside the try block, so a file that is not UTF-8 raises a bare
# UnicodeDecodeError naming neither the file nor the line. Fix: catch
# UnicodeDecodeError and raise SceneFileError(f"{p}:{line}: not UTF-8 text ...")
# with line = data[:e.start].count(b"\n") + 1.
def test_scene_file_not_utf8_names_the_file(tmp_path):
    with pytest.raises(ValueError, match=r"s\.toml:2"):
        lt.load_scene(write_scene_file(tmp_path, b"width = 3\n# caf\xe9\n"))


# Regression test (fixed): python/lentis/scenefile.py scene_from_dict(): `ed = dict(data["environment"])`
# runs before _check_keys verifies that [environment] is a table, so
# `environment = 3` raises TypeError("'int' object is not iterable"), naming
# neither the file nor the field (`environment = "sky"` raises ValueError from
# dict() with no file either). Fix: call _check_keys(ctx, data["environment"],
# ...) before dict(), as is done for camera.
@pytest.mark.parametrize("value", ["3", "'sky'"])
def test_scene_file_environment_not_a_table(tmp_path, value):
    with pytest.raises(ValueError, match=r"s\.toml.*environment: must be a table"):
        lt.load_scene(write_scene_file(tmp_path, f"environment = {value}\n"))
