"""Property-based tests (hypothesis): random valid small scenes render to
finite, non-negative, deterministic images, identical for any thread count;
a random invalid value in any one field raises ValueError naming the field.

Examples are derandomised (the same set every run, so CI is reproducible) and
no example database is written."""

import math

import numpy as np
import pytest

hypothesis = pytest.importorskip("hypothesis")
from hypothesis import HealthCheck, assume, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

import lentis as lt  # noqa: E402

from conftest import tol  # noqa: E402

SETTINGS = dict(deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

unit = st.floats(0.0, 1.0)
coord = st.floats(-2.0, 2.0)
vec = st.tuples(coord, coord, coord)
rgb = st.tuples(unit, unit, unit)


def nonzero_vec():
    return st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
        lambda v: math.sqrt(sum(c * c for c in v)) > 1e-3)


@st.composite
def materials(draw):
    kind = draw(st.sampled_from(["diffuse", "mirror", "textured", "dielectric", "absorbing"]))
    common = dict(diffuse=draw(rgb), specular=draw(st.floats(0, 1.5)), shininess=draw(st.floats(0, 200)))
    if kind == "diffuse":
        return lt.Material(**common)
    if kind == "mirror":
        return lt.Material(**common, reflection=draw(unit), bump=draw(st.floats(0, 0.5)),
                           bump_scale=draw(st.floats(0.1, 10)))
    if kind == "textured":
        return lt.Material(**common, texture=draw(st.sampled_from(["turbulence", "marble"])),
                           diffuse2=draw(rgb), texture_scale=draw(st.floats(0.05, 20)), reflection=draw(unit))
    ior = draw(st.one_of(st.floats(1.0, 3.0), st.floats(0.3, 1.0), st.sampled_from([1.0, 1.5, 2.4])))
    m = dict(common, ior=ior, reflection=draw(unit), transmission=draw(unit))
    if kind == "absorbing":
        m["absorption"] = draw(st.tuples(st.floats(0, 3), st.floats(0, 3), st.floats(0, 3)))
    return lt.Material(**m)


@st.composite
def shapes(draw, material):
    kind = draw(st.sampled_from(["sphere", "sphere", "plane", "blob"]))
    if kind == "sphere":
        return lt.Sphere(center=draw(vec), radius=draw(st.floats(0.05, 1.5)), material=material)
    if kind == "plane":
        return lt.Plane(point=(0.0, draw(st.floats(-2, -0.5)), 0.0), normal=draw(nonzero_vec()), material=material)
    n = draw(st.integers(1, 4))
    centers = draw(st.lists(vec, min_size=n, max_size=n))
    strengths = draw(st.lists(st.floats(-1.0, 2.0), min_size=n, max_size=n))
    assume(any(s > 0 for s in strengths))
    return lt.Blob(centers=centers, radius=draw(st.floats(0.2, 1.2)), strengths=strengths,
                   threshold=draw(st.floats(0.2, 2.0)), zones=draw(st.integers(2, 40)),
                   method=draw(st.sampled_from(["zones", "exact"])), material=material)


@st.composite
def environments(draw):
    kind = draw(st.sampled_from([None, "constant", "sky", "latlong", "cubemap"]))
    if kind is None:
        return None
    if kind == "constant":
        return lt.Environment.constant(draw(rgb))
    if kind == "sky":
        sun = draw(st.one_of(st.none(), nonzero_vec()))
        return lt.Environment.sky(sun_direction=sun, sun_color=draw(st.floats(0, 5)),
                                  sun_size=draw(st.floats(0.1, 20)))
    seed = draw(st.integers(0, 1000))
    rng = np.random.default_rng(seed)
    if kind == "latlong":
        h, w = draw(st.integers(1, 6)), draw(st.integers(1, 8))
        return lt.Environment.latlong(rng.uniform(0, 2, size=(h, w, 3)).astype(np.float32),
                                      scale=draw(st.floats(0, 2)))
    s = draw(st.integers(1, 4))
    return lt.Environment.cubemap(rng.uniform(0, 2, size=(6, s, s, 3)).astype(np.float32))


@st.composite
def scenes(draw):
    n_mat = draw(st.integers(1, 4))
    mats = {f"m{i}": draw(materials()) for i in range(n_mat)}
    n_obj = draw(st.integers(2, 6))
    objs = [draw(shapes(draw(st.sampled_from(sorted(mats))))) for _ in range(n_obj)]
    # the camera on a sphere of radius 2.5..7 around the origin (possibly inside an object)
    direction = np.array(draw(nonzero_vec()))
    pos = tuple(direction / np.linalg.norm(direction) * draw(st.floats(2.5, 7.0)))
    look = draw(st.tuples(st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5)))
    fwd = np.subtract(look, pos)
    fwd /= np.linalg.norm(fwd)
    assume(abs(fwd[1]) < 0.99)  # up = +y must not be parallel to the view
    cam = lt.Camera(position=pos, look_at=look, fov=draw(st.floats(10, 150)),
                    aperture=draw(st.one_of(st.just(0.0), st.floats(0, 0.3))),
                    blades=draw(st.sampled_from([0, 0, 3, 5, 8])), blade_rotation=draw(st.floats(0, 90)))
    lights = [lt.PointLight(position=draw(st.tuples(st.floats(-5, 5), st.floats(0, 6), st.floats(-5, 5))),
                            color=draw(rgb), intensity=draw(st.floats(0, 5)),
                            falloff=draw(st.sampled_from(["none", "inverse_square"])))
              for _ in range(draw(st.integers(0, 2)))]
    return lt.Scene(width=8, height=6, camera=cam, materials=mats, objects=objs, lights=lights,
                    environment=draw(environments()), max_depth=draw(st.integers(1, 32)),
                    rr_depth=draw(st.integers(1, 10)), shadows=draw(st.sampled_from(["opaque", "transmissive"])))


@settings(max_examples=60, **SETTINGS)
@given(scene=scenes(), seed=st.integers(0, 2**32), sampler=st.sampled_from(["sobol", "random"]))
def test_random_valid_scene_renders_finite_and_deterministic(scene, seed, sampler):
    r = lt.Renderer(scene, seed=seed, threads=2, sampler=sampler).step(2)
    img = r.image
    assert r.nonfinite == 0
    assert img.shape == (6, 8, 3) and img.dtype == np.float32
    assert np.isfinite(img).all() and img.min() >= 0
    again = lt.render(scene, spp=2, seed=seed, threads=2, sampler=sampler)
    np.testing.assert_array_equal(again, img)
    single = lt.render(scene, spp=2, seed=seed, threads=1, sampler=sampler)
    np.testing.assert_array_equal(single, img)
    if scene.environment is None and not scene.lights:
        assert np.all(img == 0)  # no light source at all: black


@settings(max_examples=25, **SETTINGS)
@given(scene=scenes(), px=st.floats(0, 7.999), py=st.floats(0, 5.999), sample=st.integers(0, 1000))
def test_random_scene_paths_and_aovs_are_sane(scene, px, py, sample):
    p = lt.trace_path(scene, (px, py), sample=sample)
    assert all(math.isfinite(c) and c >= 0 for c in p["radiance"])
    v = p["vertices"]
    assert 1 <= len(v) <= scene.max_depth
    for w in v:
        assert w["event"] in ("escape", "reflect", "transmit", "shade", "mirror", "terminate")
        assert w["n1"] > 0 and w["n2"] > 0 and 0 <= w["fresnel"] <= 1
        assert all(math.isfinite(c) and c >= 0 for c in w["throughput"])
        if w["event"] != "escape":
            assert 0 <= w["object"] < len(scene.objects) and w["t"] > 0
            assert abs(math.sqrt(sum(c * c for c in w["normal"])) - 1) < tol(1e-9, scene)
    aov = lt.render_aovs(scene)
    hit = aov["object"] >= 0
    assert np.all(aov["object"] < len(scene.objects))
    # >= 0: a camera lying on a plane (found by hypothesis: a plane through the
    # camera with normal (0, 1e-119, 1)) hits it at t ~ 1e-118, 0 in float32
    assert np.all(aov["depth"][hit] >= 0) and np.all(np.isinf(aov["depth"][~hit]))
    np.testing.assert_allclose(np.linalg.norm(aov["normal"][hit], axis=-1), 1.0, atol=1e-5)


# --------------------------------------------------------------------------
# invalid values
# --------------------------------------------------------------------------

NAN, INF = float("nan"), float("inf")
NOT_A_NUMBER = st.sampled_from([NAN, INF, -INF, "1.0", None, [1.0], True])


def below(lo, open_=False):
    """Numbers below the range [lo, ...) (or (lo, ...) when open_)."""
    s = st.floats(max_value=lo, exclude_max=not open_, allow_nan=False, allow_infinity=False, min_value=-1e300)
    if not open_:
        s = s.filter(lambda x: x < lo)  # -0.0 == 0 is inside [0, ...)
    return st.one_of(s, NOT_A_NUMBER)


def above(hi, open_=False):
    s = st.floats(min_value=hi, exclude_min=not open_, allow_nan=False, allow_infinity=False, max_value=1e300)
    return st.one_of(s, NOT_A_NUMBER)


BAD_VEC = st.one_of(
    st.tuples(st.sampled_from([NAN, INF, -INF]), coord, coord).flatmap(lambda t: st.permutations(t).map(tuple)),
    st.lists(coord, min_size=0, max_size=5).filter(lambda v: len(v) != 3), st.sampled_from(["xyz", 3.0, None]))
# (a single number is a grey colour, so BAD_VEC's bare 3.0 is not a bad colour)
BAD_COLOR = st.one_of(BAD_VEC.filter(lambda v: not isinstance(v, float)), st.tuples(st.floats(-1e6, -1e-12), unit, unit).flatmap(
    lambda t: st.permutations(t).map(tuple)), st.floats(-1e6, -1e-12))

# (constructor, field, message prefix, strategy of invalid values, valid
# keyword arguments the constructor needs)
INVALID = [
    (lt.Camera, "fov", "camera.fov", st.one_of(below(0, True), above(180, True)), {}),
    (lt.Camera, "aperture", "camera.aperture", below(0), {}),
    (lt.Camera, "focus_distance", "camera.focus_distance", below(0, True).filter(lambda x: x is not None), {}),
    (lt.Camera, "blades", "camera.blades", st.one_of(st.integers(-100, -1), st.just(1), st.just(2),
                                                     st.integers(65, 10**6), st.floats(0.1, 2.9)), {}),
    (lt.Camera, "position", "camera.position", BAD_VEC, {}),
    (lt.Camera, "up", "camera.up", st.one_of(BAD_VEC, st.just((0.0, 0.0, 0.0))), {}),
    (lt.Camera, "aperture_ratio", "camera.aperture_ratio", below(0, True), {}),
    (lt.Material, "diffuse", "material.diffuse", BAD_COLOR, {}),
    (lt.Material, "specular", "material.specular", BAD_COLOR, {}),
    (lt.Material, "shininess", "material.shininess", below(0), {}),
    (lt.Material, "reflection", "material.reflection", st.one_of(below(0), above(1)), {}),
    (lt.Material, "transmission", "material.transmission", st.one_of(below(0), above(1)), {"ior": 1.5}),
    (lt.Material, "ior", "material.ior", below(0, True).filter(lambda x: x is not None), {}),
    (lt.Material, "absorption", "material.absorption", BAD_COLOR, {"ior": 1.5}),
    (lt.Material, "bump", "material.bump", st.one_of(below(0), above(1, True)), {}),
    (lt.Material, "texture_scale", "material.texture_scale", below(0, True), {}),
    (lt.Sphere, "radius", "sphere.radius", below(0, True), {}),
    (lt.Sphere, "center", "sphere.center", BAD_VEC, {}),
    (lt.Plane, "normal", "plane.normal", st.one_of(BAD_VEC, st.just((0.0, 0.0, 0.0))), {}),
    (lt.Plane, "point", "plane.point", BAD_VEC, {}),
    (lt.Blob, "radius", "blob.radius", below(0, True), {}),
    (lt.Blob, "threshold", "blob.threshold", below(0, True), {}),
    (lt.Blob, "zones", "blob.zones", st.one_of(st.integers(-10, 1), st.integers(4097, 10**9),
                                               st.floats(2.1, 9.9).filter(lambda x: not x.is_integer())), {}),
    (lt.Blob, "tolerance", "blob.tolerance", below(0, True).filter(lambda x: x is not None), {}),
    (lt.PointLight, "intensity", "light.intensity", below(0), {}),
    (lt.PointLight, "color", "light.color", BAD_COLOR, {}),
    (lt.PointLight, "position", "light.position", BAD_VEC, {}),
    (lt.Scene, "width", "scene.width", st.one_of(st.integers(-10, 0), st.integers(32769, 10**9),
                                                  st.floats(1.5, 9.5).filter(lambda x: not x.is_integer())), {}),
    (lt.Scene, "max_depth", "scene.max_depth", st.one_of(st.integers(-10, 0), st.integers(65537, 10**9)), {}),
    (lt.Scene, "rr_depth", "scene.rr_depth", st.one_of(st.integers(-10, 0), st.integers(65537, 10**9)), {}),
]


@settings(max_examples=150, **SETTINGS)
@given(case=st.sampled_from(INVALID), data=st.data())
def test_random_invalid_value_raises_value_error_naming_the_field(case, data):
    cls, field, prefix, bad, extra = case
    value = data.draw(bad, label=f"{cls.__name__}.{field}")
    with pytest.raises(ValueError) as e:
        cls(**extra, **{field: value})
    assert str(e.value).startswith(prefix), (value, str(e.value))


@settings(max_examples=25, **SETTINGS)
@given(scene=scenes(), which=st.sampled_from(["camera.fov", "material.ior", "object.radius", "light.intensity",
                                              "scene.width", "environment.color"]),
       value=st.one_of(st.sampled_from([NAN, INF, -1.0, 0.0]), st.floats(-1e9, -1e-9)))
def test_invalid_value_in_a_valid_scene_is_rejected(scene, which, value):
    # replace() re-validates: one bad field in an otherwise valid scene
    assume(not (value == 0.0 and which in ("light.intensity", "environment.color")))  # 0 is valid there
    with pytest.raises(ValueError) as e:
        if which == "camera.fov":
            scene.replace(camera=scene.camera.replace(fov=value))
        elif which == "material.ior":
            k = sorted(scene.materials)[0]
            scene.replace(materials={**scene.materials, k: scene.materials[k].replace(ior=value)})
        elif which == "object.radius":
            scene.replace(objects=[lt.Sphere(radius=value), *scene.objects])
        elif which == "light.intensity":
            scene.replace(lights=[lt.PointLight(intensity=value)])
        elif which == "scene.width":
            scene.replace(width=value)
        else:
            scene.replace(environment=lt.Environment.constant(value))
    assert str(e.value).startswith(which.replace("object.", "sphere.")), str(e.value)
