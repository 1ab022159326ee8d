"""Optics checks against analytic values: hit distances, the blob radius,
Fresnel and Snell, total internal reflection, invisibility at ior 1, the white
furnace, point lights, shadows, mirrors, determinism and the thin lens.

Every expected value is derived here independently of the kernel (docs/conventions.md's
film mapping and textbook formulas in numpy float64)."""

import math

import numpy as np
import pytest

import lentis as lt
from lentis.render import build_core_scene

from conftest import (BLOB_QUERIES, assert_image_close, fresnel_textbook, centre_dirs, film_dirs, frame, gradient_latlong, latlong_lookup, magnitude,
                      ray_sphere, tol)

BLACK = lt.Environment.constant(0.0)


# --------------------------------------------------------------------------
# 1-2. hit distances of the depth / normal / object AOVs
# --------------------------------------------------------------------------

def _oblique_camera(**kw):
    return lt.Camera(position=(1.0, 2.0, -6.0), look_at=(0.3, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=50.0, **kw)


def test_sphere_depth_normal_object_aovs_match_analytic():
    spheres = [((0.5, 0.2, 0.3), 1.2), ((-1.5, -0.5, 1.0), 0.7), ((2.2, 1.0, -1.0), 0.4)]
    scene = lt.Scene(width=48, height=32, camera=_oblique_camera(),
                     objects=[lt.Sphere(c, r) for c, r in spheres])
    aov = lt.render_aovs(scene)
    d = centre_dirs(scene)
    o = np.array(scene.camera.position)
    ts = np.stack([ray_sphere(o, d, c, r) for c, r in spheres])
    best = np.argmin(ts, axis=0)
    t = np.min(ts, axis=0)
    hit = np.isfinite(t)
    # the scene must exercise hits on every sphere and misses
    assert set(np.unique(best[hit])) == {0, 1, 2}
    assert 0 < hit.sum() < hit.size
    assert aov["depth"].dtype == np.float32 and aov["normal"].dtype == np.float32
    assert aov["object"].dtype == np.int32
    np.testing.assert_array_equal(aov["object"], np.where(hit, best, -1))
    np.testing.assert_allclose(aov["depth"][hit], t[hit], rtol=1e-5, atol=0)
    assert np.all(np.isposinf(aov["depth"][~hit]))
    p = o + t[..., None] * d
    centres = np.array([c for c, _ in spheres])[best]
    radii = np.array([r for _, r in spheres])[best]
    n = (p - centres) / radii[..., None]
    # (float: the hit point's rounding at the scene's magnitude, over the radius)
    np.testing.assert_allclose(aov["normal"][hit], n[hit], atol=tol(2e-6, scene, scale=magnitude(scene) / radii.min()),
                               rtol=0)
    np.testing.assert_array_equal(aov["normal"][~hit], 0.0)


def test_plane_depth_and_normal_aovs_match_analytic():
    planes = [((0.0, -1.0, 0.0), (0.0, 1.0, 0.0)), ((0.0, 0.0, 4.0), (0.3, 0.2, -1.0))]
    scene = lt.Scene(width=40, height=30, camera=_oblique_camera(),
                     objects=[lt.Plane(p, n) for p, n in planes])
    aov = lt.render_aovs(scene)
    d = centre_dirs(scene)
    o = np.array(scene.camera.position)
    ts = []
    for p0, n in planes:
        n = np.array(n) / np.linalg.norm(n)
        t = np.dot(np.array(p0) - o, n) / (d @ n)
        ts.append(np.where(t > 0, t, np.inf))
    ts = np.stack(ts)
    best, t = np.argmin(ts, axis=0), np.min(ts, axis=0)
    hit = np.isfinite(t)
    assert set(np.unique(best[hit])) == {0, 1}
    np.testing.assert_array_equal(aov["object"], np.where(hit, best, -1))
    np.testing.assert_allclose(aov["depth"][hit], t[hit], rtol=1e-5)
    normals = np.array([np.array(n) / np.linalg.norm(n) for _, n in planes])
    # the geometric normal as given (normalised), not face-forwarded
    np.testing.assert_allclose(aov["normal"][hit], normals[best][hit], atol=1e-7)


def test_orthographic_depth_is_distance_from_the_film_plane():
    # an orthographic camera facing a plane at distance 4: every ray travels 4
    cam = lt.Camera(position=(0.0, 0.0, -4.0), look_at=(0.0, 0.0, 0.0), projection="orthographic", width=3.0)
    scene = lt.Scene(width=16, height=12, camera=cam,
                     objects=[lt.Plane((0.0, 0.0, 0.0), (0.0, 0.0, -1.0)), lt.Sphere((0.0, 0.0, -1.0), 0.5)])
    aov = lt.render_aovs(scene)
    fwd, right, up = frame(cam.position, cam.look_at, cam.up)
    j, i = np.mgrid[0:12, 0:16]
    o = (np.array(cam.position) + ((i + 0.5) / 16 - 0.5)[..., None] * 3.0 * right
         + (0.5 - (j + 0.5) / 12)[..., None] * (3.0 * 12 / 16) * up)
    ts = ray_sphere(o, np.broadcast_to(fwd, o.shape), (0.0, 0.0, -1.0), 0.5)
    expect = np.where(np.isfinite(ts), ts, 4.0)
    assert np.isfinite(ts).any() and not np.isfinite(ts).all()
    np.testing.assert_allclose(aov["depth"], expect, rtol=1e-6)
    np.testing.assert_array_equal(aov["object"], np.where(np.isfinite(ts), 1, 0))


# --------------------------------------------------------------------------
# 3. blobs: one source is a sphere of radius R sqrt(s / T)
# --------------------------------------------------------------------------

def _blob_rays(rng, c, radius, n):
    """Rays from outside (distance 5 radius) aimed at points within 0.7 radius of c."""
    for _ in range(n):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        o = c + 5 * radius * u
        target = c + rng.uniform(-0.4, 0.4, size=3) * radius
        yield o, target - o


@pytest.mark.parametrize("method,rtol", [("zones", 1e-9), ("exact", 1.5e-8)])
@pytest.mark.parametrize("s,T", [(1.0, 1.0), (2.0, 0.5), (0.3, 2.0)])
def test_one_source_blob_is_a_sphere(method, rtol, s, T):
    # zones: the table passes through (y=1, 1) exactly (blob.hpp); exact: the
    # default tolerance is 1e-8 R sqrt(s / T), so the radius holds to ~1e-8.
    rng = np.random.default_rng(7)
    c = np.array([0.3, -0.2, 0.5])
    R = 0.7
    expect = R * math.sqrt(s / T)
    scene = lt.Scene(objects=[lt.Blob(centers=[tuple(c)], radius=R, strengths=[s], threshold=T, method=method)],
                     precision=BLOB_QUERIES)
    cs = build_core_scene(scene)
    for o, d in _blob_rays(rng, c, expect, 100):
        hit = cs.intersect(tuple(o), tuple(d))
        assert hit is not None
        t, obj, p, n = hit
        p, n = np.array(p), np.array(n)
        assert obj == 0
        dist = np.linalg.norm(p - c)
        assert dist == pytest.approx(expect, rel=rtol)
        np.testing.assert_allclose(n, (p - c) / dist, atol=1e-12)
        # t is the distance along the unit ray to the reported point
        np.testing.assert_allclose(o + t * d / np.linalg.norm(d), p, atol=1e-12 * (1 + np.abs(p).max()) * 10)


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_one_source_blob_seen_from_inside(method):
    rng = np.random.default_rng(3)
    c = np.array([1.0, 2.0, 3.0])
    R = 2.0
    cs = build_core_scene(lt.Scene(precision=BLOB_QUERIES,
                                   objects=[lt.Blob(centers=[tuple(c)], radius=R, method=method)]))
    for _ in range(50):
        o = c + rng.uniform(-0.5, 0.5, size=3)
        d = rng.normal(size=3)
        t, _, p, n = cs.intersect(tuple(o), tuple(d))
        dist = np.linalg.norm(np.array(p) - c)
        assert dist == pytest.approx(R, rel=2e-8)
        # outward normal even when hit from inside
        np.testing.assert_allclose(n, (np.array(p) - c) / dist, atol=1e-12)


def test_exact_blob_respects_a_stated_tolerance():
    R, tol = 1.0, 1e-3
    cs = build_core_scene(lt.Scene(precision=BLOB_QUERIES, objects=[lt.Blob(radius=R, method="exact", tolerance=tol)]))
    rng = np.random.default_rng(5)
    for o, d in _blob_rays(rng, np.zeros(3), R, 50):
        dist = np.linalg.norm(cs.intersect(tuple(o), tuple(d))[2])
        # within the tolerance (measured along the ray, so also radially)
        assert abs(dist - R) <= tol


def test_two_source_exact_blob_on_the_axis():
    # sources at +-a on x, s = 1, T = 1: on the axis outside the pair the surface
    # solves R^2/(x-a)^2 + R^2/(x+a)^2 = 1; find the root in numpy and compare
    a, R = 1.0, 0.9
    cs = build_core_scene(lt.Scene(precision=BLOB_QUERIES,
                                   objects=[lt.Blob(centers=[(-a, 0, 0), (a, 0, 0)], radius=R, method="exact")]))
    lo, hi = a + 1e-9, 10.0
    f = lambda x: R**2 / (x - a) ** 2 + R**2 / (x + a) ** 2 - 1  # noqa: E731
    for _ in range(200):
        m = 0.5 * (lo + hi)
        lo, hi = (m, hi) if f(m) > 0 else (lo, m)
    x_surf = 0.5 * (lo + hi)
    t, _, p, n = cs.intersect((10.0, 0.0, 0.0), (-1.0, 0.0, 0.0))
    assert p[0] == pytest.approx(x_surf, rel=1e-7)
    np.testing.assert_allclose(n, (1, 0, 0), atol=1e-12)
    # the pair is symmetric
    t2, _, p2, _ = cs.intersect((-10.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert p2[0] == pytest.approx(-x_surf, rel=1e-7)


def test_blob_field_values():
    rng = np.random.default_rng(11)
    centers = rng.normal(size=(3, 3))
    s = np.array([1.0, 0.5, -0.3])
    R, T = 0.8, 1.3
    ex = build_core_scene(lt.Scene(precision=BLOB_QUERIES, objects=[lt.Blob(centers=centers, radius=R, strengths=s, threshold=T,
                                                    method="exact")]))
    for _ in range(20):
        p = rng.normal(size=3) * 2
        expect = np.sum(s * R**2 / np.sum((p - centers) ** 2, axis=1))
        assert ex.field(0, tuple(p)) == pytest.approx(expect, rel=1e-12)
    # the zone table's knots lie on 1/y: at |p - c| = R sqrt(N / k) (one source,
    # s = T = 1) the zone field equals the exact one, k / N; zero outside y = N
    N = 10
    zo = build_core_scene(lt.Scene(precision=BLOB_QUERIES, objects=[lt.Blob(radius=R, zones=N, method="zones")]))
    for k in range(2, N + 1):
        p = (R * math.sqrt(N / k), 0.0, 0.0)
        assert zo.field(0, p) == pytest.approx(k / N, rel=1e-12)
    assert zo.field(0, (R * math.sqrt(N) * 1.0001, 0, 0)) == 0.0
    # between knots the table is linear in y = |p - c|^2 / R^2
    y0, y1 = N / 3, N / 2
    ym = 0.5 * (y0 + y1)
    assert zo.field(0, (R * math.sqrt(ym), 0, 0)) == pytest.approx(0.5 * (3 / N + 2 / N), rel=1e-12)


# --------------------------------------------------------------------------
# 4-5. invisibility at ior 1 and the white furnace
# --------------------------------------------------------------------------

def _backdrop_scene(objects, shadows):
    # no partial mirror: that is a random choice per vertex, and the ghosts'
    # vertices would shift which sample dimension makes it; the back wall is
    # a perfect mirror (always followed), so it shows the environment
    mats = {"floor": lt.Material(diffuse=(0.6, 0.5, 0.4), specular=0.3, shininess=20),
            "wall": lt.Material(diffuse=(0.6, 0.5, 0.4), reflection=1.0),
            "ghost": lt.Material(ior=1.0, reflection=0.0, transmission=1.0)}
    return lt.Scene(width=32, height=24,
                    camera=lt.Camera(position=(0.5, 1.0, -4.0), look_at=(0.0, 0.0, 0.0), fov=60),
                    materials=mats,
                    objects=[lt.Plane((0, -1, 0), (0, 1, 0), "floor"),
                             lt.Plane((0, 0, 3), (0, 0, -1), "wall")] + objects,
                    lights=[lt.PointLight((1.0, 3.0, -2.0), intensity=1.5)],
                    environment=lt.Environment.latlong(gradient_latlong()), shadows=shadows,
                    # the ghosts add path vertices; with Russian roulette from a
                    # low depth the deeper paths would be rouletted (unbiased
                    # but different noise), so keep every path deterministic
                    rr_depth=64)


@pytest.mark.parametrize("shadows", ["transmissive", "opaque"])
def test_index_matched_sphere_is_invisible(shadows):
    ghost = [lt.Sphere((0.0, 0.0, 0.0), 1.0, "ghost"), lt.Sphere((-1.2, 0.3, 1.0), 0.6, "ghost")]
    lights = None
    if shadows == "opaque":
        # opaque shadow rays are blocked by any object (the tutorial's rule,
        # documented on Scene.shadows), so light the scene from the env only
        lights = []
    base = _backdrop_scene([], shadows)
    with_ghost = _backdrop_scene(ghost, shadows)
    if lights is not None:
        base, with_ghost = base.replace(lights=lights), with_ghost.replace(lights=lights)
    aov = lt.render_aovs(with_ghost)
    assert np.isin(aov["object"], [2, 3]).sum() > 50  # the ghosts cover much of the image
    a = lt.render(base, spp=4, seed=3, threads=2)
    b = lt.render(with_ghost, spp=4, seed=3, threads=2)
    assert a.max() > 0.1
    np.testing.assert_allclose(b, a, atol=1e-5, rtol=0)


def test_index_matched_sphere_casts_an_opaque_shadow():
    # the documented flip side of shadows="opaque": any object blocks a shadow ray
    ghost = [lt.Sphere((0.0, 0.0, 0.0), 1.0, "ghost")]
    a = lt.render(_backdrop_scene([], "opaque"), spp=2, seed=3, threads=2)
    b = lt.render(_backdrop_scene(ghost, "opaque"), spp=2, seed=3, threads=2)
    assert np.all(b <= a + 1e-6) and (a - b).max() > 0.1


def _furnace(ior, position, look_at=(0.0, 0.0, 0.0)):
    return lt.Scene(width=32, height=24, camera=lt.Camera(position=position, look_at=look_at, fov=70),
                    materials={"glass": lt.Material(ior=ior, reflection=1.0, transmission=1.0)},
                    objects=[lt.Sphere((0.0, 0.0, 0.0), 1.0, "glass")],
                    environment=lt.Environment.constant(1.0))


@pytest.mark.parametrize("ior", [1.01, 1.5, 3.0])
@pytest.mark.parametrize("where", ["outside", "centre", "inside off-centre"])
def test_white_furnace(ior, where):
    # reflect with probability F and transmit with 1 - F, each with weight 1:
    # every path carries exactly 1 to the constant environment unless it is
    # trapped for max_depth vertices. From outside and from the centre no ray
    # is trapped (a sphere keeps the incidence angle along a path). Inside, at
    # distance a < R / n from the centre, sin(theta) <= a / R < 1 / n: no TIR.
    if where == "outside":
        scene = _furnace(ior, (0.3, 0.4, -3.0))
    elif where == "centre":
        scene = _furnace(ior, (0.0, 0.0, 0.0), look_at=(0.2, 0.1, 1.0))
    else:
        a = 0.9 / ior
        scene = _furnace(ior, (a, 0.0, 0.0), look_at=(a, 0.3, 1.0))
    if where == "outside":
        assert (lt.render_aovs(scene)["object"] == 0).mean() > 0.2
    r = lt.Renderer(scene, seed=1, threads=2).step(16)
    img = r.image
    assert r.nonfinite == 0
    np.testing.assert_allclose(img, 1.0, atol=1e-6, rtol=0)


def test_furnace_trapped_path_is_cut_at_max_depth():
    # camera inside at a > R / n: TIR rays circulate forever and reach the cap,
    # which (as documented) adds nothing: those pixels are darker, others are 1
    # (ior 3, a = 0.8: rays within asin((1/3) / 0.8) = 24.6 deg of the radial
    # direction escape, those beyond 35 deg at the image edge cannot)
    scene = _furnace(3.0, (0.8, 0.0, 0.0), look_at=(0.0, 0.0, 0.0)).replace(max_depth=16)
    img = lt.render(scene, spp=4, threads=2)
    assert img[12, 16].tolist() == [1.0, 1.0, 1.0]
    assert img[12, 0].tolist() == [0.0, 0.0, 0.0] and img[12, -1].tolist() == [0.0, 0.0, 0.0]


# --------------------------------------------------------------------------
# 6. Fresnel
# --------------------------------------------------------------------------



@pytest.mark.parametrize("n", [1.33, 1.5, 2.4])
def test_fresnel_normal_incidence(n):
    expect = ((n - 1) / (n + 1)) ** 2
    F, ct = lt._core.fresnel(1.0, 1.0, n)
    assert F == pytest.approx(expect, rel=1e-12, abs=0)
    assert ct == 1.0
    F, ct = lt._core.fresnel(1.0, n, 1.0)
    assert F == pytest.approx(expect, rel=1e-12, abs=0)


@pytest.mark.parametrize("deg,n1,n2", [(deg, n1, n2) for deg in (30.0, 60.0, 85.0)
                                       for n1, n2 in ((1.0, 1.5), (1.0, 1.33), (1.5, 1.0), (1.33, 2.4), (2.4, 1.33))
                                       if math.sin(math.radians(deg)) < n2 / n1])  # below any critical angle
def test_fresnel_oblique_and_energy(deg, n1, n2):
    th = math.radians(deg)
    R, T, ct = fresnel_textbook(th, n1, n2)
    F, ct_k = lt._core.fresnel(math.cos(th), n1, n2)
    assert F == pytest.approx(R, rel=1e-12, abs=1e-15)
    assert ct_k == pytest.approx(ct, rel=1e-12)
    # energy: R from the kernel plus T from the transmission amplitudes is 1
    assert F + T == pytest.approx(1.0, abs=1e-12)


def test_fresnel_known_values():
    # water at normal incidence reflects 2.0 %; glass 1.5 at 45 degrees 5.0 %
    assert lt._core.fresnel(1.0, 1.0, 1.333)[0] == pytest.approx(0.02037, abs=1e-5)
    assert lt._core.fresnel(math.cos(math.radians(45)), 1.0, 1.5)[0] == pytest.approx(0.0502, abs=1e-4)
    # Brewster angle: Rp = 0, so F = Rs / 2 with Rs = ((n^2 - 1) / (n^2 + 1))^2
    n = 1.5
    F, _ = lt._core.fresnel(math.cos(math.atan(n)), 1.0, n)
    assert F == pytest.approx(0.5 * ((n * n - 1) / (n * n + 1)) ** 2, rel=1e-12)
    # grazing incidence reflects everything; equal indices (almost) nothing
    assert lt._core.fresnel(0.0, 1.0, 1.5)[0] == 1.0
    for c in (1e-3, 0.3, 0.7, 1.0):
        F, ct = lt._core.fresnel(c, 1.5, 1.5)
        assert F < 1e-20 and ct == pytest.approx(c, abs=1e-12)


# Regression test (fixed): cpp/material.hpp fresnel_dielectric: with n1 == n2 and cos_i below
# ~1e-8 (cos_i^2 lost against 1), sin2_t = eta^2 (1 - cos_i^2) rounds to
# exactly 1 and the `sin2_t >= 1` test reports total internal reflection,
# F = 1, although the header promises 0 at n1 == n2. In a render an
# index-matched (invisible) object then shades a tangent ray locally instead
# of transmitting it (see the next test).
def test_fresnel_equal_indices_at_grazing_incidence():
    for c in (0.0, 1e-9):
        assert lt._core.fresnel(c, 1.5, 1.5)[0] == 0.0
        assert lt._core.fresnel(c, 1.0, 1.0)[0] == 0.0


# Regression test (fixed): consequence of the above: a ray tangent to an ior-1 sphere is shaded
# (event "shade", radiance 0 here) instead of passing through (radiance 1).
def test_index_matched_sphere_is_invisible_to_tangent_rays():
    scene = lt.Scene(width=1, height=1, camera=lt.Camera(position=(0, 1, -5), look_at=(0, 1, 0), fov=1e-3),
                     materials={"ghost": lt.Material(ior=1.0, reflection=0.0, transmission=1.0)},
                     objects=[lt.Sphere((0, 0, 0), 1.0, "ghost")], environment=lt.Environment.constant(1.0))
    path = lt.trace_path(scene, (0.5, 0.5))
    assert path["vertices"][0]["t"] == 5.0  # the ray does touch the sphere
    assert path["radiance"] == (1.0, 1.0, 1.0)


def test_fresnel_reciprocity():
    # F(theta_i, n1 -> n2) == F(theta_t, n2 -> n1)
    for deg in (10, 35, 70):
        ci = math.cos(math.radians(deg))
        F1, ct = lt._core.fresnel(ci, 1.0, 1.7)
        F2, ci_back = lt._core.fresnel(ct, 1.7, 1.0)
        assert F2 == pytest.approx(F1, rel=1e-10)
        assert ci_back == pytest.approx(ci, rel=1e-12)


def test_total_internal_reflection_threshold():
    crit = math.asin(1 / 1.5)
    for eps in (1e-9, 1e-6, 1e-3, 0.3):
        F, ct = lt._core.fresnel(math.cos(crit + eps), 1.5, 1.0)
        assert F == 1.0 and ct == 0.0
    for eps in (1e-6, 1e-3):
        F, ct = lt._core.fresnel(math.cos(crit - eps), 1.5, 1.0)
        assert 0 < F < 1 and ct > 0
        R, _, ct_ref = fresnel_textbook(crit - eps, 1.5, 1.0)
        assert F == pytest.approx(R, rel=1e-9)
    # no TIR going into the denser medium, even at grazing angles
    F, ct = lt._core.fresnel(math.cos(math.radians(89.9)), 1.0, 1.5)
    assert F < 1 and ct == pytest.approx(math.sqrt(1 - (math.sin(math.radians(89.9)) / 1.5) ** 2), rel=1e-12)


@pytest.mark.parametrize("args", [(1.5, 1.0, 1.5), (-0.1, 1.0, 1.5), (0.5, 0.0, 1.5), (0.5, 1.0, -1.0),
                                  (float("nan"), 1.0, 1.5), (0.5, float("inf"), 1.5)])
def test_fresnel_rejects_bad_input(args):
    with pytest.raises(ValueError):
        lt._core.fresnel(*args)


# --------------------------------------------------------------------------
# 7-8. TIR and Snell along traced paths
# --------------------------------------------------------------------------

def _inside_glass(offset, R=10.0, ior=1.5, max_depth=32):
    # camera at distance `offset` from the centre of a big glass sphere,
    # looking perpendicular to the radius: incidence sin(theta) = offset / R
    return lt.Scene(width=1, height=1,
                    camera=lt.Camera(position=(0.0, 0.0, offset), look_at=(1.0, 0.0, offset), fov=1.0),
                    materials={"glass": lt.Material(ior=ior, reflection=1.0, transmission=1.0)},
                    objects=[lt.Sphere((0.0, 0.0, 0.0), R, "glass")],
                    environment=lt.Environment.constant(1.0), max_depth=max_depth)


def test_tir_in_a_traced_path():
    R = 10.0
    scene = _inside_glass(9.0, R=R, max_depth=6)  # sin 0.9 > 1 / 1.5
    path = lt.trace_path(scene, (0.5, 0.5))
    v = path["vertices"]
    v0 = v[0]
    p = np.array([math.sqrt(R * R - 81.0), 0.0, 9.0])
    np.testing.assert_allclose(v0["direction"], (1, 0, 0), atol=1e-15)
    np.testing.assert_allclose(v0["point"], p, atol=1e-12)
    np.testing.assert_allclose(v0["normal"], -p / R, atol=1e-12)  # face-forwarded: inward
    assert v0["t"] == pytest.approx(p[0], rel=tol(1e-12, scene))
    assert (v0["event"], v0["n1"], v0["n2"], v0["fresnel"]) == ("reflect", 1.5, 1.0, 1.0)
    # mirror law
    d, n = np.array(v0["direction"]), np.array(v0["normal"])
    np.testing.assert_allclose(v[1]["direction"], d - 2 * np.dot(d, n) * n, atol=tol(1e-12, scene))
    # the chord keeps its angle: trapped by TIR until the depth cap, which adds nothing
    assert len(v) == 6
    # (each bounce's ray offset, 2^-32 of the scene scale, moves the chord
    # inwards: cos_i grows by 2^-32 tan^2 relative per bounce, ~1e-9 after
    # the 5 bounces; float's offsets are 2^-18)
    rel = tol(1e-7, scene, "offset", scale=len(v) * 0.81 / 0.19)
    for w in v:
        assert w["event"] == "reflect" and w["fresnel"] == 1.0
        cos_i = -np.dot(w["direction"], w["normal"])
        assert cos_i == pytest.approx(math.sqrt(1 - 0.81), rel=rel)
    assert path["radiance"] == (0.0, 0.0, 0.0)


def _fresnel_condition(cos_i, n1, n2):
    """|d ln F / d cos_i|: the relative error of F per absolute error of cos_i
    (which float rounds to a few u), large near grazing and critical angles."""
    h = 1e-7
    F0, F1 = (fresnel_textbook(math.acos(c), n1, n2)[0] for c in (cos_i, cos_i - h))
    return abs(math.log(F1 / F0)) / h


def test_just_below_critical_angle_transmits():
    sin_t = 1 / 1.5 - 0.01
    scene = _inside_glass(10.0 * sin_t)
    seen = set()
    for k in range(32):
        v0 = lt.trace_path(scene, (0.5, 0.5), sample=k)["vertices"][0]
        ci = -np.dot(v0["direction"], v0["normal"])
        assert ci == pytest.approx(math.sqrt(1 - sin_t**2), rel=tol(1e-9, scene))
        R, _, _ = fresnel_textbook(math.asin(sin_t), 1.5, 1.0)
        rel = tol(1e-9, scene, scale=_fresnel_condition(math.sqrt(1 - sin_t**2), 1.5, 1.0))  # 51 here
        assert v0["fresnel"] == pytest.approx(R, rel=rel) and R < 1
        seen.add(v0["event"])
    assert seen <= {"reflect", "transmit"} and "transmit" in seen


def _glass_sphere_scene(ior=1.5):
    return lt.Scene(width=64, height=64, camera=lt.Camera(position=(0.0, 0.0, -5.0), look_at=(0, 0, 0), fov=30),
                    materials={"glass": lt.Material(ior=ior, reflection=1.0, transmission=1.0)},
                    objects=[lt.Sphere((0.0, 0.0, 0.0), 1.0, "glass")],
                    environment=lt.Environment.constant(0.5))


def _first_transmitting(scene, pixel):
    for k in range(64):
        path = lt.trace_path(scene, pixel, seed=2, sample=k)
        if path["vertices"][0]["event"] == "transmit":
            return path
    raise AssertionError("no transmitting sample found")


def _angle_sin(d, n):
    return np.linalg.norm(np.cross(d, n))


@pytest.mark.parametrize("px", [33.5, 40.5, 47.5, 52.5])
def test_snell_along_a_traced_path(px):
    ior = 1.5
    scene = _glass_sphere_scene(ior)
    path = _first_transmitting(scene, (px, 20.5))
    v = path["vertices"]
    v0 = v[0]
    d0 = film_dirs(scene.camera, 64, 64, px, 20.5)
    # float: rounding of directions (unit), of the hit point and so of the
    # kernel's normal against this one at the scene's magnitude M; the exit
    # vertex sees the chord moved by the entry's ray offset (at the unit
    # sphere's magnitude 1), sin_i outside it ior times that
    M = magnitude(scene)
    np.testing.assert_allclose(v0["direction"], d0, atol=tol(1e-12, scene))
    t = ray_sphere(np.array(scene.camera.position), d0, (0, 0, 0), 1.0)
    p = np.array(scene.camera.position) + t * d0
    np.testing.assert_allclose(v0["point"], p, atol=tol(1e-12, scene, scale=M))
    n = p  # outward normal of the unit sphere, facing the camera on entry
    np.testing.assert_allclose(v0["normal"], n, atol=tol(1e-12, scene, scale=M))
    assert (v0["n1"], v0["n2"]) == (1.0, ior)
    sin_i = _angle_sin(d0, n)
    R, _, _ = fresnel_textbook(math.asin(sin_i), 1.0, ior)
    assert v0["fresnel"] == pytest.approx(R, rel=tol(1e-9, scene, scale=M * _fresnel_condition(n @ -d0, 1.0, ior)))
    d1 = np.array(v[1]["direction"])
    assert np.dot(d1, n) < 0  # into the sphere
    assert np.dot(d1, np.cross(d0, n)) == pytest.approx(0, abs=tol(1e-12, scene))  # in the plane of incidence
    assert 1.0 * sin_i == pytest.approx(ior * _angle_sin(d1, n), rel=tol(1e-9, scene, scale=M), abs=1e-12)
    # the exit: glass to air with the same angle as inside (chord symmetry)
    v1 = v[1]
    assert (v1["n1"], v1["n2"]) == (ior, 1.0)
    assert _angle_sin(d1, np.array(v1["normal"])) == pytest.approx(sin_i / ior, rel=1e-9,
                                                                   abs=tol(1e-12, scene, "offset"))
    if v1["event"] == "transmit":
        d2 = np.array(v[2]["direction"])
        assert _angle_sin(d2, np.array(v1["normal"])) == pytest.approx(sin_i, rel=1e-9,
                                                                       abs=tol(1e-12, scene, "offset", scale=ior))


def test_fresnel_branch_frequencies():
    # with reflection = transmission = 1 the first event reflects with probability F
    scene = _glass_sphere_scene(2.4).replace(width=8, height=8)
    F = None
    n_reflect, n = 0, 2000
    for k in range(n):
        v0 = lt.trace_path(scene, (5.9, 4.0), seed=9, sample=k)["vertices"][0]
        F = v0["fresnel"]
        n_reflect += v0["event"] == "reflect"
    assert 0.1 < F < 0.5
    sigma = math.sqrt(F * (1 - F) / n)
    assert abs(n_reflect / n - F) < 5 * sigma


# --------------------------------------------------------------------------
# 9. determinism
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def busy_scene():
    mats = {"glass": lt.Material(ior=1.5, reflection=1.0, transmission=1.0, absorption=(0.1, 0.2, 0.0)),
            "floor": lt.Material(diffuse=(0.7, 0.6, 0.5), texture="marble", diffuse2=(0.1, 0.2, 0.3)),
            "gel": lt.Material(ior=1.33, reflection=0.8, transmission=0.9, diffuse=(0.2, 0.5, 0.2),
                               specular=0.5)}
    return lt.Scene(width=40, height=30,
                    camera=lt.Camera(position=(0, 1, -5), look_at=(0, 0, 0), fov=50, aperture=0.15, blades=6),
                    materials=mats,
                    objects=[lt.Sphere((-0.8, 0, 0), 0.8, "glass"), lt.Plane((0, -1, 0), (0, 1, 0), "floor"),
                             lt.Blob(centers=[(0.8, 0, 0.5), (1.4, 0.4, 0.5)], radius=0.6, material="gel")],
                    lights=[lt.PointLight((2, 4, -3), intensity=1.2)],
                    environment=lt.Environment.sky(sun_direction=(1, 1, -1), sun_color=5.0, sun_size=5.0))


def test_same_seed_same_image_for_any_thread_count(busy_scene):
    a = lt.render(busy_scene, spp=4, seed=5, threads=1)
    b = lt.render(busy_scene, spp=4, seed=5, threads=2)
    c = lt.render(busy_scene, spp=4, seed=5, threads=3)
    assert np.array_equal(a, b) and np.array_equal(a, c)
    d = lt.render(busy_scene, spp=4, seed=6, threads=2)
    assert not np.array_equal(a, d)
    assert np.abs(a - d).mean() > 1e-3


def test_progressive_steps_equal_one_render(busy_scene):
    r = lt.Renderer(busy_scene, seed=4, threads=2)
    r.step(3)
    r.step(5)
    assert r.spp == 8
    assert np.array_equal(r.image, lt.render(busy_scene, spp=8, seed=4, threads=2))


@pytest.mark.parametrize("sampler", ["random", "sobol"])
def test_samplers_are_deterministic(busy_scene, sampler):
    a = lt.render(busy_scene, spp=3, seed=1, threads=1, sampler=sampler)
    b = lt.render(busy_scene, spp=3, seed=1, threads=2, sampler=sampler)
    assert np.array_equal(a, b)
    other = "sobol" if sampler == "random" else "random"
    c = lt.render(busy_scene, spp=3, seed=1, threads=2, sampler=other)
    assert not np.array_equal(a, c)


def test_samplers_agree_on_the_mean(busy_scene):
    # two unbiased estimators of the same image: their means agree
    scene = busy_scene.replace(width=16, height=12)
    a = lt.render(scene, spp=64, seed=1, threads=2, sampler="random")
    b = lt.render(scene, spp=64, seed=2, threads=2, sampler="sobol")
    assert abs(a.mean() - b.mean()) < 0.02 * a.mean()


# --------------------------------------------------------------------------
# 10. thin lens sanity
# --------------------------------------------------------------------------

def test_aperture_zero_ignores_focus_and_blades(busy_scene):
    pin = busy_scene.replace(camera=busy_scene.camera.replace(aperture=0.0))
    a = lt.render(pin, spp=2, threads=2)
    for cam in (pin.camera.replace(focus_distance=1.0), pin.camera.replace(focus_distance=50.0, blades=5)):
        assert np.array_equal(a, lt.render(pin.replace(camera=cam), spp=2, threads=2))
    # and a vanishing lens tends to the pinhole
    tiny = lt.render(pin.replace(camera=pin.camera.replace(aperture=1e-9)), spp=2, threads=2)
    assert np.abs(tiny - a).mean() < 1e-5


def _dot_scene(z, aperture):
    return lt.Scene(width=48, height=48,
                    camera=lt.Camera(position=(0, 0, -5), look_at=(0, 0, 0), fov=12.0, aperture=aperture,
                                     focus_distance=5.0),
                    materials={"white": lt.Material(diffuse=1.0)},
                    objects=[lt.Sphere((0.0, 0.0, z), 0.05, "white")],
                    lights=[lt.PointLight((0, 0, -5))])


def _spread(img):
    w = img.sum(axis=2)
    j, i = np.mgrid[0:w.shape[0], 0:w.shape[1]]
    m = w.sum()
    ci, cj = (w * i).sum() / m, (w * j).sum() / m
    return math.sqrt((w * ((i - ci) ** 2 + (j - cj) ** 2)).sum() / m), m


def test_depth_of_field_blurs_only_out_of_focus():
    # A lens point a shifts the image of a point at depth z by a (1/f - 1/z) in
    # film tan units (the ray from a through the point meets the focus plane
    # at a + (x - a) f / z). A round lens of radius A blurs by a uniform disc of
    # radius c = A |1/f - 1/z|, whose RMS radius c / sqrt(2) adds in quadrature
    # to the pinhole image's RMS radius.
    A, f = 0.15, 5.0
    px_per_tan = 48 / (2 * math.tan(math.radians(6.0)))
    for z_obj in (0.0, -2.0):
        pin_r, pin_e = _spread(lt.render(_dot_scene(z_obj, 0.0), spp=32, threads=2))
        dof_r, dof_e = _spread(lt.render(_dot_scene(z_obj, A), spp=32, threads=2))
        # the lens redistributes light, it does not create or destroy it
        assert dof_e == pytest.approx(pin_e, rel=0.05)
        depth = z_obj + 5.0
        c = A * abs(1 / f - 1 / depth) * px_per_tan
        assert dof_r == pytest.approx(math.hypot(pin_r, c / math.sqrt(2)), rel=0.05)
        if z_obj == -2.0:
            assert dof_r > 1.5 * pin_r  # a real blur, not a rounding effect


# --------------------------------------------------------------------------
# 11-13. point lights, Blinn-Phong, shadows, mirrors
# --------------------------------------------------------------------------

ALBEDO = np.array([0.3, 0.5, 0.7])
LCOLOR = np.array([1.0, 0.5, 0.25])


def _lit_plane(light_pos, falloff, camera=None, mat=None, objects=(), shadows="opaque"):
    camera = camera or lt.Camera(position=(0, 5, 0), look_at=(0, 0, 0), up=(0, 0, -1), fov=0.5)
    mat = mat or lt.Material(diffuse=tuple(ALBEDO))
    return lt.Scene(width=5, height=5, camera=camera,
                    materials={"m": mat, "glass": lt.Material(ior=1.5, transmission=0.5)},
                    objects=[lt.Plane((0, 0, 0), (0, 1, 0), "m"), *objects],
                    lights=[lt.PointLight(light_pos, color=tuple(LCOLOR), intensity=2.0, falloff=falloff)],
                    environment=BLACK, shadows=shadows)


def _centre(scene, spp=16):
    # the centre pixel's centre ray of a 5 x 5 image is the optical axis
    return lt.render(scene, spp=spp, threads=2)[2, 2].astype(float)


@pytest.mark.parametrize("h", [1.0, 2.0, 3.5])
def test_lambert_normal_incidence(h):
    L = _centre(_lit_plane((0, h, 0), "none"))
    np.testing.assert_allclose(L, ALBEDO * LCOLOR * 2.0, rtol=1e-4)
    L = _centre(_lit_plane((0, h, 0), "inverse_square"))
    np.testing.assert_allclose(L, ALBEDO * LCOLOR * 2.0 / h**2, rtol=1e-4)


def test_lambert_cosine_law():
    h, dx = 2.0, 1.5
    r = math.hypot(h, dx)
    L = _centre(_lit_plane((dx, h, 0), "none"))
    np.testing.assert_allclose(L, ALBEDO * LCOLOR * 2.0 * h / r, rtol=1e-4)
    L = _centre(_lit_plane((dx, h, 0), "inverse_square"))
    np.testing.assert_allclose(L, ALBEDO * LCOLOR * 2.0 * h / r**3, rtol=1e-4)
    # a light below the surface adds nothing
    assert np.all(_centre(_lit_plane((0, -1, 0), "none")) == 0)


def _specular_view(light_pos, shininess=50.0):
    cam = lt.Camera(position=(-3, 3, 0), look_at=(0, 0, 0), fov=0.5)
    mat = lt.Material(diffuse=0.0, specular=(0.6, 0.4, 0.2), shininess=shininess)
    return _lit_plane(light_pos, "none", camera=cam, mat=mat)


def test_blinn_phong_mirror_configuration():
    # l and v symmetric about n: h = n, n.h = 1, so the highlight is specular * I
    L = _centre(_specular_view((6, 6, 0)))
    np.testing.assert_allclose(L, np.array([0.6, 0.4, 0.2]) * LCOLOR * 2.0, rtol=1e-4)


def test_blinn_phong_off_mirror():
    light = np.array([2.0, 4.0, 1.0])
    s = 20.0
    v = np.array([-3.0, 3.0, 0.0]) / np.linalg.norm([-3.0, 3.0, 0.0])
    l = light / np.linalg.norm(light)
    hv = (l + v) / np.linalg.norm(l + v)
    expect = np.array([0.6, 0.4, 0.2]) * LCOLOR * 2.0 * hv[1] ** s
    assert 0.05 < hv[1] ** s < 0.9
    np.testing.assert_allclose(_centre(_specular_view(tuple(light), s)), expect, rtol=1e-3)


def test_hard_shadow():
    light = (5.0, 5.0, 0.0)
    cam = lt.Camera(position=(-3, 4, 0.2), look_at=(0, 0, 0), fov=0.5)
    blocker = lt.Sphere((2.5, 2.5, 0.0), 0.5)
    lit = _centre(_lit_plane(light, "none", camera=cam))
    expect = ALBEDO * LCOLOR * 2.0 * 5.0 / math.hypot(5.0, 5.0)
    np.testing.assert_allclose(lit, expect, rtol=1e-4)
    shadowed = lt.render(_lit_plane(light, "none", camera=cam, objects=[blocker]), spp=4, threads=2)
    assert np.all(shadowed[2, 2] == 0.0)
    # a transmissive shadow through a dielectric of transmission 0.5 halves the light
    glass = lt.Sphere((2.5, 2.5, 0.0), 0.5, "glass")
    half = _centre(_lit_plane(light, "none", camera=cam, objects=[glass], shadows="transmissive"))
    np.testing.assert_allclose(half, 0.5 * expect, rtol=1e-4)
    # in opaque mode any object blocks
    opaque = _centre(_lit_plane(light, "none", camera=cam, objects=[glass], shadows="opaque"))
    assert np.all(opaque == 0.0)


@pytest.mark.parametrize("refl", [1.0, 0.5, 0.25])
def test_mirror_reflects_the_environment(refl):
    c = np.array([0.2, 0.4, 0.6])
    scene = lt.Scene(width=16, height=12, camera=lt.Camera(position=(0, 3, -1), look_at=(0, 0, 0), fov=40),
                     materials={"mirror": lt.Material(diffuse=0.0, reflection=refl)},
                     objects=[lt.Plane((0, 0, 0), (0, 1, 0), "mirror")],
                     environment=lt.Environment.constant(tuple(c)))
    assert np.all(lt.render_aovs(scene)["object"] == 0)
    img = lt.render(scene, spp=4, threads=2)
    np.testing.assert_allclose(img, np.broadcast_to(refl * c, img.shape), rtol=1e-6)


def _page4_mirror(reflection):
    """A sphere, diffuse 0 and specular 1.2, under a point light, in a
    constant environment of 0.5 (with no shadow caster anywhere)."""
    return lt.Scene(width=32, height=24, camera=lt.Camera(position=(0, 0, -4), look_at=(0, 0, 0), fov=40),
                    materials={"m": lt.Material(diffuse=0.0, specular=1.2, shininess=8, reflection=reflection)},
                    objects=[lt.Sphere((0, 0, 0), 1.0, "m")],
                    lights=[lt.PointLight((2.0, 3.0, -4.0), intensity=1.0)],
                    environment=lt.Environment.constant(0.5))


def test_perfect_mirror_shows_only_what_it_reflects():
    # the page-4 rule: reflection is the probability of following the
    # mirror, so reflection 1 never shades locally: no highlight
    scene = _page4_mirror(1.0)
    assert (lt.render_aovs(scene)["object"] == 0).sum() > 150
    img = lt.render(scene, spp=16, seed=4)
    assert np.all(img == np.float32(0.5))


def test_partial_mirror_mixes_reflection_and_local_shading():
    # E = r * env + (1 - r) * local; local is Blinn-Phong alone (diffuse 0),
    # computed here in numpy at the pixel centres of pixels inside the disc
    r = 0.3
    scene = _page4_mirror(r)
    d = centre_dirs(scene)
    o = np.array(scene.camera.position)
    t = ray_sphere(o, d, (0, 0, 0), 1.0)
    inside = np.isfinite(t)
    for ax in (0, 1):
        for sh in (-1, 1):
            inside &= np.roll(np.isfinite(t), sh, axis=ax)  # whole pixels only
    p = o + t[inside][:, None] * d[inside]
    n = p  # unit sphere at the origin
    light = np.array(scene.lights[0].position)
    l = (light - p) / np.linalg.norm(light - p, axis=1)[:, None]
    h = l - d[inside]
    h /= np.linalg.norm(h, axis=1)[:, None]
    lit = np.sum(n * l, axis=1) > 0
    local = np.where(lit, 1.2 * np.maximum(0.0, np.sum(n * h, axis=1)) ** 8, 0.0)
    assert local.max() > 0.5  # the highlight is in view
    img = lt.render(scene, spp=256, seed=5, threads=2)[..., 0][inside]
    want = r * 0.5 + (1 - r) * local
    # the pixel mean is over a jittered pixel area, the reference at its
    # centre: compared over all inner pixels, within the roulette's noise
    noise = np.sqrt(r * (1 - r) / 256) * np.abs(0.5 - local)
    assert abs(img.mean() - want.mean()) < 4 * np.sqrt(np.sum(noise ** 2)) / len(img) + 2e-3
    # the old rule (local + r * mirror) is far outside that
    assert abs(img.mean() - (r * 0.5 + local).mean()) > 0.05


def test_mirror_reflection_direction():
    # a 1-pixel narrow camera looking down at a mirror sees the environment
    # along the mirrored direction (dx, -dy, dz)
    img = gradient_latlong()
    cam = lt.Camera(position=(0, 2, 0), look_at=(1.0, 0.0, -0.5), fov=1e-3)
    scene = lt.Scene(width=1, height=1, camera=cam,
                     materials={"mirror": lt.Material(diffuse=0.0, reflection=1.0)},
                     objects=[lt.Plane((0, 0, 0), (0, 1, 0), "mirror")],
                     environment=lt.Environment.latlong(img))
    d, _, _ = frame(cam.position, cam.look_at, cam.up)
    expect = latlong_lookup(img, d * np.array([1, -1, 1]))
    np.testing.assert_allclose(lt.render(scene, spp=1)[0, 0], expect, rtol=1e-4)


# --------------------------------------------------------------------------
# Beer-Lambert absorption and Russian roulette
# --------------------------------------------------------------------------

SIGMA = np.array([0.1, 0.5, 1.2])


def test_absorption_along_a_camera_ray():
    # an index-matched absorbing ball: the axial ray crosses a chord of 2R
    R, c = 0.8, np.array([1.0, 2.0, 3.0])
    scene = lt.Scene(width=1, height=1, camera=lt.Camera(position=(0, 0, -5), look_at=(0, 0, 0), fov=1e-3),
                     materials={"ink": lt.Material(ior=1.0, transmission=1.0, absorption=tuple(SIGMA))},
                     objects=[lt.Sphere((0, 0, 0), R, "ink")], environment=lt.Environment.constant(tuple(c)))
    np.testing.assert_allclose(lt.render(scene, spp=2)[0, 0], c * np.exp(-2 * R * SIGMA), rtol=1e-5)
    # from inside, at the centre, only R is crossed
    inside = scene.replace(camera=lt.Camera(position=(0, 0, 0), look_at=(0.3, 0.2, 1.0), fov=1e-3))
    np.testing.assert_allclose(lt.render(inside, spp=2)[0, 0], c * np.exp(-R * SIGMA), rtol=1e-5)


def test_absorption_in_transmissive_shadows():
    # light straight above the centre pixel's hit point; an absorbing ball of
    # transmission 0.8 centred on the shadow ray: factor 0.8 exp(-sigma 2 r)
    r = 0.5
    mat = lt.Material(ior=1.0, transmission=0.8, absorption=tuple(SIGMA))
    base = _lit_plane((0, 4, 0), "none", camera=lt.Camera(position=(-3, 0.5, 0.3), look_at=(0, 0, 0), fov=0.5))
    unshadowed = _centre(base)
    np.testing.assert_allclose(unshadowed, ALBEDO * LCOLOR * 2.0, rtol=1e-4)
    scene = base.replace(materials={**base.materials, "ink": mat}, objects=[*base.objects, lt.Sphere((0, 2, 0), r, "ink")],
                         shadows="transmissive")
    np.testing.assert_allclose(_centre(scene), unshadowed * 0.8 * np.exp(-2 * r * SIGMA), rtol=1e-3)


def test_russian_roulette_is_unbiased():
    # a half mirror with roulette from the first vertex: the path survives
    # with probability q = 0.5 and weight 1 / q, so every sample is 0 or c and
    # the mean is 0.5 c
    c = np.array([0.2, 0.4, 0.6])
    scene = lt.Scene(width=16, height=12, camera=lt.Camera(position=(0, 3, -1), look_at=(0, 0, 0), fov=40),
                     materials={"mirror": lt.Material(diffuse=0.0, reflection=0.5)},
                     objects=[lt.Plane((0, 0, 0), (0, 1, 0), "mirror")],
                     environment=lt.Environment.constant(tuple(c)), rr_depth=1)
    spp = 32
    img = lt.render(scene, spp=spp, threads=2).astype(float)
    k = img / c * spp  # number of surviving samples per pixel
    np.testing.assert_allclose(k, np.round(k), atol=1e-3)
    assert k.min() < spp and k.max() > 0  # roulette really happened
    n = img.shape[0] * img.shape[1] * spp
    assert img.mean(axis=(0, 1)) == pytest.approx(0.5 * c, rel=4 * 0.5 / math.sqrt(n) / 0.5)


# --------------------------------------------------------------------------
# many-source blobs: the reported hit is the first crossing of the field
# --------------------------------------------------------------------------

def _np_blob_field(points, centers, s, R, T, method, N):
    """F(p) of docs/conventions.md (exact) or the tutorial's zone table (knots (N/k, k/N),
    k = 2..N, and (N, 0); linear in y between knots, extended below y = 1)."""
    d2 = np.sum((points[:, None, :] - centers[None]) ** 2, axis=-1)
    y = d2 * T / (np.abs(s) * R * R)
    if method == "exact":
        g = 1 / y
    else:
        ys = np.array([N / k for k in range(N, 0, -1)])       # 1, N/(N-1), ..., N
        vs = np.array([k / N for k in range(N, 1, -1)] + [0.0])
        slope0 = (vs[1] - vs[0]) / (ys[1] - ys[0])
        g = np.where(y < 1, vs[0] + slope0 * (y - 1), np.interp(y, ys, vs, right=0.0))
    return T * np.sum(np.sign(s) * g, axis=1)


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_blob_hit_is_the_first_crossing(method):
    rng = np.random.default_rng(21)
    hits = misses = 0
    for _ in range(12):
        n = int(rng.integers(1, 5))
        centers = rng.normal(size=(n, 3)) * 0.8
        s = rng.uniform(0.3, 1.5, size=n)
        if n > 2:
            s[-1] = -rng.uniform(0.1, 0.5)
        R, T, N = rng.uniform(0.5, 1.0), rng.uniform(0.5, 1.5), int(rng.integers(2, 20))
        cs = build_core_scene(lt.Scene(precision=BLOB_QUERIES, objects=[lt.Blob(centers=centers, radius=R, strengths=s, threshold=T,
                                                        method=method, zones=N)]))
        for _ in range(10):
            u = rng.normal(size=3)
            o = 6 * u / np.linalg.norm(u)
            d = -o + rng.normal(size=3)
            d /= np.linalg.norm(d)
            hit = cs.intersect(tuple(o), tuple(d))
            t_end = hit[0] if hit else 12.0
            ts = np.linspace(0, t_end, 3000)[:-1]
            f = _np_blob_field(o + ts[:, None] * d, centers, s, R, T, method, N)
            assert f.max() < T  # nothing crossed before the reported hit (or at all)
            if hit:
                hits += 1
                fh = _np_blob_field(np.array([hit[2]]), centers, s, R, T, method, N)[0]
                if method == "zones":
                    assert fh == pytest.approx(T, rel=1e-9)
                else:
                    # found from outside, reported just past the surface, within the tolerance
                    before = _np_blob_field(np.array([o + (hit[0] - 1e-6) * d]), centers, s, R, T, method, N)[0]
                    assert before < T <= fh * (1 + 1e-12)
            else:
                misses += 1
    assert hits > 20 and misses > 5


@pytest.mark.parametrize("method", ["zones", "exact"])
@pytest.mark.parametrize("position", [(0.0, 0.3, -4.0), (0.0, 0.0, 0.0)])
def test_white_furnace_one_source_blob(method, position):
    # a one-source blob is a sphere, so the furnace argument holds; from its
    # centre the camera must also be found inside the blob's medium
    scene = lt.Scene(width=24, height=16,
                     camera=lt.Camera(position=position, look_at=(0.1, 0.2, 1.0) if position == (0, 0, 0) else (0, 0, 0),
                                      fov=70),
                     materials={"glass": lt.Material(ior=1.5, reflection=1.0, transmission=1.0)},
                     objects=[lt.Blob(centers=[(0.0, 0.0, 0.0)], radius=1.0, material="glass", method=method)],
                     environment=lt.Environment.constant(1.0))
    if position == (0.0, 0.0, 0.0):
        v0 = lt.trace_path(scene, (12.0, 8.0))["vertices"][0]
        assert (v0["n1"], v0["n2"]) == (1.5, 1.0)
    np.testing.assert_allclose(lt.render(scene, spp=8, threads=2), 1.0, atol=1e-6, rtol=0)


@pytest.mark.parametrize("k", [1e-4, 1e5])
@pytest.mark.parametrize("method", ["zones", "exact"])
def test_scene_scale_does_not_change_the_image(k, method):
    # math.hpp: "the same image for a scene scaled by 1e-4 or 1e5" (lights
    # without falloff, no textures or absorption, which carry a length unit)
    def scene(k):
        mats = {"glass": lt.Material(ior=1.5, reflection=1.0, transmission=1.0),
                "floor": lt.Material(diffuse=(0.7, 0.6, 0.5), reflection=0.3, specular=0.4),
                "gel": lt.Material(ior=1.33, reflection=0.8, transmission=0.9, diffuse=(0.2, 0.5, 0.2))}
        return lt.Scene(width=32, height=24,
                        camera=lt.Camera(position=(0, k, -5 * k), look_at=(0, 0, 0), fov=50, aperture=0.15 * k),
                        materials=mats,
                        objects=[lt.Sphere((-0.8 * k, 0, 0), 0.8 * k, "glass"),
                                 lt.Plane((0, -k, 0), (0, 1, 0), "floor"),
                                 lt.Blob(centers=[(0.8 * k, 0, 0.5 * k), (1.4 * k, 0.4 * k, 0.5 * k)], radius=0.6 * k,
                                         material="gel", method=method)],
                        lights=[lt.PointLight((2 * k, 4 * k, -3 * k), intensity=1.2)],
                        environment=lt.Environment.sky())
    ref = lt.render(scene(1.0), spp=4, threads=2)
    assert_image_close(lt.render(scene(k), spp=4, threads=2), ref, scene(k), atol=1e-5)
