"""Fresnel dielectrics, nested media, Beer-Lambert
absorption, the bias of the max_depth cap and transmissive shadows.

Expected values are derived here, independently of the kernel: the Fresnel
table from the textbook s/p amplitude coefficients in numpy, Snell's law from
the vertices' normals and directions, chord lengths from ray-sphere algebra,
and the mean radiance of a stochastic path from its geometric series."""

import math

import numpy as np
import pytest

import lentis as lt

from conftest import as_rendered, fresnel_textbook, REPO, film_dirs, magnitude, tol

ENV1 = lt.Environment.constant(1.0)

# Reflection 0 and transmission 1: an interface transmits with probability
# 1 - F and shades locally (black: no lights) with F. trace_path follows one
# sample; the paths below are checked event by event (a shading event would
# fail the sequence, and with F <= 0.04 at these angles sample 0 transmits).
GLASS = lt.Material(ior=1.5, reflection=0.0, transmission=1.0)
WATER = lt.Material(ior=1.33, reflection=0.0, transmission=1.0)
AIR = lt.Material(ior=1.0, reflection=0.0, transmission=1.0)


# --------------------------------------------------------------------------
# Fresnel table
# --------------------------------------------------------------------------



FRESNEL_CASES = [(deg, n1, n2) for deg in (0.0, 30.0, 60.0, 85.0) for n in (1.33, 1.5, 2.4)
                 for n1, n2 in ((1.0, n), (n, 1.0))]


@pytest.mark.parametrize("deg,n1,n2", FRESNEL_CASES)
def test_fresnel_table(deg, n1, n2):
    th = np.radians(deg)
    F, ct_k = lt._core.fresnel(float(np.cos(th)), n1, n2)
    if n1 / n2 * np.sin(th) > 1:  # past the critical angle: total internal reflection
        assert (F, ct_k) == (1.0, 0.0)
        return
    R, T, ct = fresnel_textbook(th, n1, n2)
    assert abs(F - R) <= 1e-14  # the acceptance bar is 1e-6; the kernel is exact to rounding
    assert abs(ct_k - ct) <= 1e-14
    assert abs(F + T - 1.0) <= 1e-12  # kernel R + textbook T: energy is conserved


def test_fresnel_table_covers_tir():
    tir = [c for c in FRESNEL_CASES if c[1] / c[2] * math.sin(math.radians(c[0])) > 1]
    # 60 and 85 degrees out of every n; 30 degrees out of 2.4
    assert sorted(tir) == sorted([(60.0, n, 1.0) for n in (1.33, 1.5, 2.4)]
                                 + [(85.0, n, 1.0) for n in (1.33, 1.5, 2.4)] + [(30.0, 2.4, 1.0)])


# --------------------------------------------------------------------------
# nested media along traced paths
# --------------------------------------------------------------------------

def _axial_scene(objects, materials, y=0.3, position=None, look_at=None, **kw):
    """1x1 image, tiny fov: the film centre ray runs along +z at height y."""
    pos = position if position is not None else (0.0, y, -6.0)
    at = look_at if look_at is not None else (pos[0], pos[1], 0.0)
    return lt.Scene(width=1, height=1, camera=lt.Camera(position=pos, look_at=at, fov=1e-3),
                    materials=materials, objects=objects, environment=ENV1, **kw)


def _sin(d, n):
    return float(np.linalg.norm(np.cross(d, n)))


def _check_path(scene, objects, events, indices):
    """Events, (n1, n2) per vertex, hit points on the named objects, Snell's
    law n1 sin_i = n2 sin_t at every transmission (from the vertex normal and
    the next vertex's direction), the plane of incidence, and that the indices
    chain: the far side of one interface is the near side of the next.
    (In float the indices come back float-rounded and the geometry holds to
    float's rounding: as_rendered, tol.)"""
    path = lt.trace_path(scene, (0.5, 0.5))
    v = path["vertices"]
    assert [w["event"] for w in v] == events
    got = [(w["n1"], w["n2"]) for w in v[:-1]]
    assert got == [tuple(as_rendered(ns, scene)) for ns in indices]
    for w in v[:-1]:
        sph = objects[w["object"]]
        assert np.linalg.norm(np.subtract(w["point"], sph.center)) == pytest.approx(sph.radius, rel=tol(1e-12, scene))
    for k, w in enumerate(v[:-1]):
        d0, n = np.array(w["direction"]), np.array(w["normal"])
        d1 = np.array(v[k + 1]["direction"])
        assert np.dot(d0, n) < 0  # face-forwarded: against the incoming ray
        if w["event"] == "transmit":
            assert np.dot(d1, n) < 0  # continues to the far side
            assert w["n1"] * _sin(d0, n) == pytest.approx(w["n2"] * _sin(d1, n), abs=tol(1e-9, scene))
            # the vector form: tangential components scale by n1 / n2, same side
            np.testing.assert_allclose(w["n1"] * (d0 - np.dot(d0, n) * n), w["n2"] * (d1 - np.dot(d1, n) * n),
                                       atol=tol(1e-9, scene), rtol=0)
        # refraction and reflection stay in the plane of incidence
        assert abs(np.dot(d1, np.cross(d0, n))) < tol(1e-12, scene)
    for k in range(len(v) - 2):
        w, nxt = v[k], v[k + 1]
        here = w["n2"] if w["event"] == "transmit" else w["n1"]
        assert nxt["n1"] == here, f"vertex {k + 1} starts in n={nxt['n1']}, but the ray is in n={here}"
    assert path["radiance"] == (1.0, 1.0, 1.0)
    return path


def test_air_bubble_in_glass():
    objs = [lt.Sphere((0, 0, 0), 2.0, "glass"), lt.Sphere((0, 0, 0), 0.8, "air")]
    path = _check_path(_axial_scene(objs, {"glass": GLASS, "air": AIR}), objs, ["transmit"] * 4 + ["escape"],
                       [(1.0, 1.5), (1.5, 1.0), (1.0, 1.5), (1.5, 1.0)])
    assert [w["object"] for w in path["vertices"]] == [0, 1, 1, 0, -1]
    # a bubble diverges: the ray bends away from the axis inside it
    d = [w["direction"][1] for w in path["vertices"]]
    assert d[0] == 0 and d[1] < 0 < d[2]


def test_water_in_glass():
    objs = [lt.Sphere((0, 0, 0), 2.0, "glass"), lt.Sphere((0, 0, 0), 0.8, "water")]
    _check_path(_axial_scene(objs, {"glass": GLASS, "water": WATER}), objs, ["transmit"] * 4 + ["escape"],
                [(1.0, 1.5), (1.5, 1.33), (1.33, 1.5), (1.5, 1.0)])


def test_glass_in_water():
    objs = [lt.Sphere((0, 0, 0), 2.0, "water"), lt.Sphere((0, 0, 0), 0.8, "glass")]
    _check_path(_axial_scene(objs, {"glass": GLASS, "water": WATER}), objs, ["transmit"] * 4 + ["escape"],
                [(1.0, 1.33), (1.33, 1.5), (1.5, 1.33), (1.33, 1.0)])


def test_three_levels_of_nesting():
    # glass > water > air bubble, concentric, off-axis ray
    objs = [lt.Sphere((0, 0, 0), 2.0, "glass"), lt.Sphere((0, 0, 0), 1.2, "water"),
            lt.Sphere((0, 0, 0), 0.6, "air")]
    scene = _axial_scene(objs, {"glass": GLASS, "water": WATER, "air": AIR}, y=0.2)
    _check_path(scene, objs, ["transmit"] * 6 + ["escape"],
                [(1.0, 1.5), (1.5, 1.33), (1.33, 1.0), (1.0, 1.33), (1.33, 1.5), (1.5, 1.0)])


def test_camera_inside_glass():
    objs = [lt.Sphere((0, 0, 0), 2.0, "glass")]
    scene = _axial_scene(objs, {"glass": GLASS}, position=(0.1, 0.2, 0.0), look_at=(0.4, 0.5, 1.0))
    _check_path(scene, objs, ["transmit", "escape"], [(1.5, 1.0)])


def test_camera_inside_a_bubble_inside_glass():
    objs = [lt.Sphere((0, 0, 0), 2.0, "glass"), lt.Sphere((0.1, 0, 0), 0.8, "air")]
    scene = _axial_scene(objs, {"glass": GLASS, "air": AIR}, position=(0.1, 0.2, 0.0), look_at=(0.3, 0.4, 1.0))
    path = _check_path(scene, objs, ["transmit", "transmit", "escape"], [(1.0, 1.5), (1.5, 1.0)])
    assert [w["object"] for w in path["vertices"]] == [1, 0, -1]


def test_tir_inside_nested_media():
    # water (1.33) to glass (1.5) cannot reflect totally, glass to water can:
    # a ray inside a glass ball nested in water, hitting the ball's surface at
    # 70 degrees (> asin(1.33 / 1.5) = 62.5), is reflected with F = 1
    objs = [lt.Sphere((0, 0, 0), 5.0, "water"), lt.Sphere((0, 0, 0), 1.0, "glass")]
    off = math.sin(math.radians(70.0))
    mirror_glass = lt.Material(ior=1.5, reflection=1.0, transmission=1.0)  # TIR needs reflection > 0
    scene = _axial_scene(objs, {"glass": mirror_glass, "water": WATER}, position=(0.0, off, 0.0),
                         look_at=(0.0, off, 1.0), max_depth=3)
    v = lt.trace_path(scene, (0.5, 0.5))["vertices"]
    assert v[0]["object"] == 1 and (v[0]["n1"], v[0]["n2"]) == tuple(as_rendered((1.5, 1.33), scene))
    assert v[0]["event"] == "reflect" and v[0]["fresnel"] == 1.0
    assert -np.dot(v[0]["direction"], v[0]["normal"]) == pytest.approx(math.cos(math.radians(70.0)),
                                                                        rel=tol(1e-9, scene))


# Regression test (fixed): cpp/integrator.cpp trace(), lines 120-121: on leaving an object the
# indices are n1 = mat.ior and n2 = media.ior_outside(obj), which is right only
# when the object is the innermost medium (the top of the stack). Where two
# dielectrics overlap, the ray that entered glass and then water is, by the
# stack's own rule (absorption uses media.top()), in water; when it then
# leaves the glass it is still in water, so the interface should be 1.33 ->
# 1.33 (no refraction), but the kernel refracts it as glass -> air
# (1.5 -> 1.0): the indices do not chain (1.5 -> 1.33, then 1.5 -> 1.0).
# Fix: n1 = media.ior() always; n2 = the top of the stack after the event
# (copy the stack, push or remove obj, take .ior()).
def test_overlapping_spheres_indices_chain():
    objs = [lt.Sphere((0, 0, -0.5), 1.0, "glass"), lt.Sphere((0, 0, 0.5), 1.0, "water")]
    _check_path(_axial_scene(objs, {"glass": GLASS, "water": WATER}), objs, ["transmit"] * 4 + ["escape"],
                [(1.0, 1.5), (1.5, 1.33), (1.33, 1.33), (1.33, 1.0)])


# --------------------------------------------------------------------------
# Beer-Lambert
# --------------------------------------------------------------------------

@pytest.mark.parametrize("sigma", [(0.0, 0.05, 0.3), (1.0, 2.0, 4.0), (10.0, 20.0, 40.0)])
def test_beer_lambert_on_chords(sigma):
    # ior 1, reflection 0, transmission 1: F = 0 exactly, every path crosses;
    # at several film points the radiance is exp(-sigma * chord)
    r, c = 0.75, np.array([0.1, -0.2, 0.3])
    reach = np.abs(c).max() + r  # the magnitude of the hit points
    sigma = np.array(sigma)
    scene = lt.Scene(width=8, height=8, camera=lt.Camera(position=(0, 0, -4), look_at=(0, 0, 0), fov=25),
                     materials={"ink": lt.Material(ior=1.0, transmission=1.0, absorption=tuple(sigma))},
                     objects=[lt.Sphere(tuple(c), r, "ink")], environment=ENV1)
    n = 0
    for px, py in ((4.0, 4.0), (4.9, 3.3), (2.2, 5.1), (6.0, 4.4), (0.5, 0.5)):
        d = film_dirs(scene.camera, 8, 8, px, py)
        o = np.array(scene.camera.position)
        oc = o - c
        b = np.dot(oc, d)
        disc = b * b - (np.dot(oc, oc) - r * r)
        chord = 2 * math.sqrt(disc) if disc > 0 else 0.0
        n += chord > 0
        L = np.array(lt.trace_path(scene, (px, py))["radiance"])
        if chord == 0:
            assert L.tolist() == [1.0, 1.0, 1.0]
            continue
        # compared in the exponent: the chord the kernel absorbed over equals
        # the analytic one to 1e-8 scene units (its ray offsets are 2^-32 of
        # the scene scale per interface; in float 2^-18 of the hits' magnitude)
        pos = sigma > 0
        np.testing.assert_allclose(-np.log(L[pos]) / sigma[pos], chord, atol=tol(1e-8, scene, "offset", scale=reach),
                                   rtol=0)
        assert np.all(L[~pos] == 1.0)
    assert n >= 4
    # the render (jittered over a pixel) agrees at the centre pixel's middle
    img = lt.render(scene.replace(width=1, height=1, camera=scene.camera.replace(fov=1e-4)), spp=4)
    L0 = np.exp(-sigma * 2 * math.sqrt(r * r - (c[0] ** 2 + c[1] ** 2)))
    # (float: the chord's offsets as above, times sigma in the exponent)
    np.testing.assert_allclose(img[0, 0], L0, rtol=tol(1e-5, scene, "offset", scale=sigma.max() * reach), atol=1e-30)


def _axial_absorber(sigma, reflection, r=0.5):
    return lt.Scene(width=1, height=1, camera=lt.Camera(position=(0, 0, -5), look_at=(0, 0, 0), fov=1e-4),
                    materials={"g": lt.Material(ior=1.5, reflection=reflection, transmission=1.0,
                                                absorption=tuple(sigma), diffuse=0.8)},
                    objects=[lt.Sphere((0, 0, 0), r, "g")], environment=ENV1)


def _axial_expectation(sigma, r, reflection):
    """Mean and variance of one sample on the axis of an absorbing glass ball.

    F = ((n - 1) / (n + 1))^2 at every (normal) interface, a = exp(-2 r sigma)
    per crossing. reflection = 1: reflect at the front (env, 1) with F; else
    k internal reflections then exit, value a^(k+1), probability
    (1 - F)^2 F^k: mean F + (1 - F)^2 a / (1 - F a). reflection = 0: the F
    branch shades locally (no lights: 0), mean (1 - F)^2 a."""
    F = ((1.5 - 1) / (1.5 + 1)) ** 2
    a = np.exp(-2 * r * np.asarray(sigma))
    if reflection == 1.0:
        m1 = F + (1 - F) ** 2 * a / (1 - F * a)
        m2 = F + (1 - F) ** 2 * a * a / (1 - F * a * a)
    else:
        m1 = (1 - F) ** 2 * a
        m2 = (1 - F) ** 2 * a * a
    return m1, m2 - m1 * m1


@pytest.mark.parametrize("reflection", [1.0, 0.0])
@pytest.mark.parametrize("sampler", ["random", "sobol"])
def test_beer_lambert_with_fresnel_on_the_axis(reflection, sampler):
    sigma, r, spp = (0.1, 0.8, 2.5), 0.5, 1 << 15
    mean, var = _axial_expectation(sigma, r, reflection)
    img = lt.render(_axial_absorber(sigma, reflection, r), spp=spp, seed=7, sampler=sampler)[0, 0]
    se = np.sqrt(var / spp)
    if sampler == "random":
        # independent samples: within 4.5 standard errors, per channel
        assert np.all(np.abs(img - mean) < 4.5 * se + 1e-7), (img, mean, se)
    else:
        # scrambled Sobol stratifies the branch choices: much better than iid
        np.testing.assert_allclose(img, mean, atol=1e-3, rtol=0)


def test_internal_reflections_are_what_adds_up():
    # the geometric series differs from the single-pass (1 - F)^2 a: the test
    # above would notice a kernel that dropped internal reflections
    m1, _ = _axial_expectation((0.1, 0.8, 2.5), 0.5, 1.0)
    F = 0.04
    single = F + (1 - F) ** 2 * np.exp(-np.array((0.1, 0.8, 2.5)))
    assert m1[0] - single[0] > 0.02 and m1[1] - single[1] > 5e-3


# --------------------------------------------------------------------------
# the max_depth cap: bias in a white furnace
# --------------------------------------------------------------------------

def _blob_furnace(codermind4, max_depth, width=48, height=36):
    """The codermind4 glass blob (ior 2) with reflection = transmission = 1 in
    a constant environment 1, no lights: every path that escapes carries 1."""
    blob = codermind4.object_named("glass blob")
    return codermind4.replace(width=width, height=height, camera=codermind4.camera.replace(aperture=0.0),
                              materials={"glass": lt.Material(ior=2.0, reflection=1.0, transmission=1.0)},
                              objects=[blob], lights=[], environment=ENV1,
                              max_depth=max_depth, rr_depth=1 << 16)


@pytest.fixture(scope="module")
def codermind4_module():
    return lt.load_scene(REPO / "scenes" / "codermind4.toml")


@pytest.fixture(scope="module")
def depth_deficits(codermind4_module):
    mask = lt.render_aovs(_blob_furnace(codermind4_module, 32), ("object",))["object"] == 0
    assert mask.sum() > 200
    out = {}
    for D in (4, 8, 16, 32, lt.Scene().max_depth):
        r = lt.Renderer(_blob_furnace(codermind4_module, D), seed=3, threads=2).step(8)
        assert r.nonfinite == 0
        img = r.image
        near = mask.copy()  # pixels whose area the blob may cover in part
        for ax in (0, 1):
            for sh in (-1, 1):
                near |= np.roll(mask, sh, axis=ax)
        assert np.all(img[~near] == 1.0)  # rays that miss see the environment
        assert np.all((img >= 0) & (img <= 1))
        out[D] = 1.0 - float(img[mask].mean())
    return out


def test_max_depth_deficit_falls_monotonically(depth_deficits):
    d = [depth_deficits[D] for D in sorted(depth_deficits)]
    # the same seed gives the same path prefixes, so the set of paths still
    # trapped at a larger cap is a subset: the deficit can only fall
    assert all(b < a for a, b in zip(d, d[1:])), d
    assert d[0] > 0.05  # at 4 vertices many paths are still inside


# Regression test (fixed): integrator.cpp trace() ends every path at
# max_depth vertices and adds nothing for it. In a lossless dielectric the
# throughput stays 1, so Russian roulette (on throughput) never ends a path,
# and TIR keeps paths in the codermind4 blob (ior 2, critical angle 30 deg)
# for long: the measured mean deficit over the blob's pixels at the default
# max_depth 32 is 1.1e-2 here (48x36, 8 spp) and 1.3e-2 in
# benchmarks/results/depth_bias.md (64x48, 64 spp), >10x the 1e-3 bar; the
# cap must be 128 to meet it. Fix: past rr_depth, roulette on depth as well as throughput (survive
# with q = min(1, max_comp(beta)) * 0.95 past max_depth, weight 1/q), keeping
# only a far guard (e.g. 4096) that truncates with negligible probability.
def test_max_depth_default_deficit_below_1e3(codermind4_module):
    # A path trapped past the cap adds 0 instead of 1, so the deficit counts
    # trapped paths: at the default cap about 2.5e-4 of them (343 blob
    # pixels, 32 spp, three seeds: 0 to 5.5e-4), which 8 spp (2,744 paths,
    # under one expected) cannot tell from 1e-3: 3 trapped paths in a module
    # that rounds differently (the sanitised build) gave 1.1e-3. At 128 spp
    # (about 44,000 paths, 11 expected) the standard error is about 8e-5.
    assert lt.Scene().max_depth == 1024
    mask = lt.render_aovs(_blob_furnace(codermind4_module, 32), ("object",))["object"] == 0
    img = lt.Renderer(_blob_furnace(codermind4_module, lt.Scene().max_depth), seed=3, threads=2).step(128).image
    n_paths = int(mask.sum()) * 128
    deficit = 1.0 - float(img[mask].mean())
    assert n_paths > 30_000 and 0 <= deficit < 1e-3


# --------------------------------------------------------------------------
# transmissive shadows
# --------------------------------------------------------------------------

LIGHT = np.array([0.0, 4.0, 0.0])


def _shadow_scene(objects, materials, shadows):
    mats = {"floor": lt.Material(diffuse=0.5), **materials}
    return lt.Scene(width=1, height=1,
                    camera=lt.Camera(position=(-3, 0.5, 0.3), look_at=(0, 0, 0), fov=0.01),
                    materials=mats, objects=[lt.Plane((0, 0, 0), (0, 1, 0), "floor"), *objects],
                    lights=[lt.PointLight(tuple(LIGHT), intensity=1.0)], shadows=shadows)


def _lit(scene):
    """(radiance, shaded point) of the film-centre path (deterministic: a diffuse floor)."""
    p = lt.trace_path(scene, (0.5, 0.5))
    v = p["vertices"]
    assert v[0]["object"] == 0 and v[0]["event"] == "shade"
    return np.array(p["radiance"]), np.array(v[0]["point"])


def _chord(p, q, c, r):
    """Length of the segment p -> q inside the sphere (c, r)."""
    d = (q - p) / np.linalg.norm(q - p)
    L = np.linalg.norm(q - p)
    oc = p - np.asarray(c)
    b = np.dot(oc, d)
    disc = b * b - (np.dot(oc, oc) - r * r)
    if disc <= 0:
        return 0.0
    t0, t1 = -b - math.sqrt(disc), -b + math.sqrt(disc)
    return max(0.0, min(t1, L) - max(t0, 0.0))


SIG = np.array([0.2, 0.7, 1.5])
INK = lt.Material(ior=1.5, transmission=0.8, reflection=0.3, absorption=tuple(SIG))
CLEAR = lt.Material(ior=1.5, transmission=0.9, reflection=0.3)


def test_opaque_shadows_block_glass_fully():
    base, _ = _lit(_shadow_scene([], {}, "opaque"))
    assert base.min() > 0.4
    for mat in (INK, CLEAR, lt.Material(ior=1.0, transmission=1.0)):
        L, _ = _lit(_shadow_scene([lt.Sphere((0.3, 2, 0), 1.0, "g")], {"g": mat}, "opaque"))
        assert L.tolist() == [0.0, 0.0, 0.0]


def _shadow_rtol(scene):
    """1e-7; in float, the absorbed chord is off by float's ray offsets
    (tol "offset"), which exp(-SIG chord) turns into SIG.max() times that."""
    return tol(1e-7, scene, "offset", scale=SIG.max() * magnitude(scene))


@pytest.mark.parametrize("centre", [(0.0, 2.0, 0.0), (0.3, 2.0, 0.0), (0.6, 2.2, -0.5), (0.0, 2.0, 0.95)])
def test_transmissive_shadow_chord(centre):
    r = 1.0
    base, p0 = _lit(_shadow_scene([], {}, "transmissive"))
    scene = _shadow_scene([lt.Sphere(centre, r, "ink")], {"ink": INK}, "transmissive")
    L, p = _lit(scene)
    np.testing.assert_array_equal(p, p0)
    chord = _chord(p, LIGHT, centre, r)
    assert chord > 0.2
    # (the kernel's chord differs by its ray offsets, ~1e-9 of the scene scale)
    np.testing.assert_allclose(L, base * 0.8 * np.exp(-SIG * chord), rtol=_shadow_rtol(scene))


def test_transmissive_shadow_two_spheres_multiply():
    objs = [lt.Sphere((0.2, 1.2, 0), 0.5, "ink"), lt.Sphere((-0.1, 2.9, 0.1), 0.6, "clear")]
    base, _ = _lit(_shadow_scene([], {}, "transmissive"))
    scene = _shadow_scene(objs, {"ink": INK, "clear": CLEAR}, "transmissive")
    L, p = _lit(scene)
    c1 = _chord(p, LIGHT, (0.2, 1.2, 0), 0.5)
    assert c1 > 0.5 and _chord(p, LIGHT, (-0.1, 2.9, 0.1), 0.6) > 0.5
    np.testing.assert_allclose(L, base * 0.8 * 0.9 * np.exp(-SIG * c1), rtol=_shadow_rtol(scene))


def test_transmissive_shadow_zero_transmission_blocks():
    mat = lt.Material(ior=1.5, transmission=0.0, reflection=1.0)
    L, _ = _lit(_shadow_scene([lt.Sphere((0, 2, 0), 1.0, "g")], {"g": mat}, "transmissive"))
    assert L.tolist() == [0.0, 0.0, 0.0]


# Regression test (fixed): cpp/integrator.cpp shadow_transmittance(), lines 30-31: Beer-Lambert is
# applied only when the shadow ray EXITS an object, over h.t, the distance
# since the previous hit. For nested media that is only the last segment: a
# shadow ray crossing an absorbing ball with a clear ball inside gets
# exp(-sigma * 0.5) instead of exp(-sigma * (2 - 1)) here (the outer medium's
# segment before the inner ball is lost), unlike camera paths, which absorb
# every segment in the innermost medium. Fix: track the media along the shadow
# ray (start from the shading point's stack), multiply by exp(-t * sigma_top)
# for every segment, including the last one up to the light, push on entry
# and remove on exit.
def test_transmissive_shadow_nested_absorber():
    objs = [lt.Sphere((0, 2, 0), 1.0, "ink"), lt.Sphere((0, 2, 0), 0.5, "clear")]
    base, _ = _lit(_shadow_scene([], {}, "transmissive"))
    scene = _shadow_scene(objs, {"ink": INK, "clear": CLEAR}, "transmissive")
    L, p = _lit(scene)
    inner = _chord(p, LIGHT, (0, 2, 0), 0.5)
    outer = _chord(p, LIGHT, (0, 2, 0), 1.0) - inner  # the innermost medium absorbs
    np.testing.assert_allclose(L, base * 0.8 * 0.9 * np.exp(-SIG * outer), rtol=_shadow_rtol(scene))


# Regression test (fixed): same cause (integrator.cpp:30-31 and the early `return tr` when nothing
# is hit before the light): a light INSIDE an absorbing dielectric is
# attenuated by `transmission` only; the chord from the entry point to the
# light is never absorbed.
def test_transmissive_shadow_light_inside_absorber():
    base, _ = _lit(_shadow_scene([], {}, "transmissive"))
    scene = _shadow_scene([lt.Sphere((0, 3, 0), 1.5, "ink")], {"ink": INK}, "transmissive")
    L, p = _lit(scene)
    inside = _chord(p, LIGHT, (0, 3, 0), 1.5)
    assert inside == pytest.approx(4.0 - 1.5, abs=0.01)  # from y = 1.5 up to the light at y = 4
    np.testing.assert_allclose(L, base * 0.8 * np.exp(-SIG * inside), rtol=_shadow_rtol(scene))
