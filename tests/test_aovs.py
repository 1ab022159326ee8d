"""AOVs through the lens (lt.render_aovs with spp, lt.render_with_aovs) and the
denoiser's feature passes: albedo and feature_normal follow the specular chain."""

import sys

import numpy as np
import pytest

import lentis as lt
from lentis import _core


def _dof(aperture=None, w=64, h=48):
    scene = lt.load_scene("scenes/dof.toml").replace(width=w, height=h)
    return scene if aperture is None else scene.replace(camera=scene.camera.replace(aperture=aperture))


def _assert_the_render(img, ref, scene):
    """The AOV pass traces one path at a time, the render in packets where its
    module has them: the same bits, unless the module also fuses
    multiply-adds (the compiler fuses the two tracers' code apart); then the
    same paths within rounding: at most 1 % of the values off by more than
    1e-5 relative (measured on dof in float: 0.6 % off, by at most 2e-7),
    the means within 1e-5."""
    from lentis.render import build_core_scene
    core = sys.modules[type(build_core_scene(scene)).__module__]
    if not (core.FUSED and core.PACKETS):
        assert np.array_equal(img, ref)
        return
    off = ~np.isclose(img, ref, rtol=1e-5, atol=1e-7)
    assert off.mean() <= 0.01 and abs(img.mean() - ref.mean()) <= 1e-5 * abs(ref.mean())


def test_the_image_of_the_aov_pass_is_the_render():
    scene = _dof()
    res = lt.render_with_aovs(scene, 8, ("albedo", "depth"), seed=3, threads=2, progress=False)
    _assert_the_render(res.image, lt.render(scene, 8, seed=3, threads=2, progress=False), scene)
    assert res.noisy is None and set(res.aovs) == {"albedo", "depth"}
    one = lt.render_aovs(scene, lt.render.__globals__["AOVS"], spp=8, seed=3, threads=1)
    three = lt.render_aovs(scene, lt.render.__globals__["AOVS"], spp=8, seed=3, threads=3)
    for name in one:                               # any thread count: the same passes
        assert np.array_equal(one[name], three[name]), name
    assert np.array_equal(one["albedo"], res.aovs["albedo"])


def test_a_centred_sample_at_aperture_0_is_the_centre_ray():
    scene = _dof(aperture=0.0)
    names = ("depth", "normal", "object", "albedo", "feature_normal")
    centre = lt.render_aovs(scene, names, seed=5)
    one = lt.render_aovs(scene, names, spp=1, seed=5, jitter=False)
    for name in names:
        assert np.array_equal(centre[name], one[name]), name
    jittered = lt.render_aovs(scene, ("albedo",), spp=1, seed=5)["albedo"]
    assert not np.array_equal(jittered, centre["albedo"])   # the film jitter moves the sample


def _gradient_energy(a):
    a = a.mean(axis=-1) if a.ndim == 3 else a
    return float(np.mean(np.diff(a, axis=0) ** 2) + np.mean(np.diff(a, axis=1) ** 2))


def test_the_albedo_is_blurred_by_the_lens_like_the_image():
    image, albedo, centre = [], [], []
    for ap in (0.0, 0.03, 0.1):
        res = lt.render_with_aovs(_dof(ap), 64, ("albedo",), threads=2, progress=False)
        image.append(_gradient_energy(res.image))
        albedo.append(_gradient_energy(res.aovs["albedo"]))
        centre.append(_gradient_energy(lt.render_aovs(_dof(ap), "albedo")["albedo"]))
    assert image[0] > image[1] > image[2] and albedo[0] > albedo[1] > albedo[2]
    assert albedo[2] < 0.6 * albedo[0] and image[2] < 0.6 * image[0]
    # the two fall alike (within a factor 2 of each other at the widest aperture)
    assert 0.5 < (albedo[2] / albedo[0]) / (image[2] / image[0]) < 2.0
    assert centre[0] == centre[1] == centre[2]        # one pinhole ray: sharp whatever the lens


def _one_sphere(material, env=(0.2, 0.4, 0.6)):
    cam = lt.Camera(position=(0, 0, 5), look_at=(0, 0, 0), fov=20)
    return lt.Scene(width=21, height=21, camera=cam, objects=[lt.Sphere((0, 0, 0), 1.0, material="m")],
                    materials={"m": material}, environment=lt.Environment(kind="constant", color=env),
                    lights=[lt.PointLight((3, 3, 5))])


def test_albedo_follows_mirrors_and_glass_to_what_they_show():
    env = np.array([0.2, 0.4, 0.6])
    diffuse = np.array([0.3, 0.5, 0.7])
    names = ("albedo", "feature_normal", "normal")
    a = lt.render_aovs(_one_sphere(lt.Material(diffuse=tuple(diffuse))), names)
    np.testing.assert_allclose(a["albedo"][10, 10], diffuse, rtol=1e-6)
    np.testing.assert_allclose(a["albedo"][0, 0], env, rtol=1e-6)            # the environment
    np.testing.assert_allclose(a["feature_normal"][10, 10], (0, 0, 1), atol=1e-6)
    assert np.array_equal(a["feature_normal"][0, 0], np.zeros(3))
    # a partial mirror: the exact blend, no sampling noise
    a = lt.render_aovs(_one_sphere(lt.Material(diffuse=tuple(diffuse), reflection=0.25)), names, spp=4)
    np.testing.assert_allclose(a["albedo"][10, 10], 0.75 * diffuse + 0.25 * env, rtol=1e-5)
    # a perfect mirror shows the environment, with no normal of its own
    a = lt.render_aovs(_one_sphere(lt.Material(reflection=1.0)), names)
    np.testing.assert_allclose(a["albedo"][10, 10], env, rtol=1e-6)
    np.testing.assert_allclose(a["feature_normal"][10, 10], 0, atol=1e-12)
    np.testing.assert_allclose(a["normal"][10, 10], (0, 0, 1), atol=1e-6)   # the first-hit normal stays
    # glass: Fresnel blend of the reflected environment and (past the first
    # dielectric vertex) Open Image Denoise's fallback albedo of 1
    a = lt.render_aovs(_one_sphere(lt.Material(ior=1.5, reflection=1.0, transmission=1.0)), names)
    F = _core.fresnel(1.0, 1.0, 1.5)[0]
    np.testing.assert_allclose(a["albedo"][10, 10], F * env + (1 - F), rtol=1e-4)


def test_depth_with_samples_is_the_mean_over_hits():
    scene = _one_sphere(lt.Material())
    a = lt.render_aovs(scene, ("depth", "object"), spp=16)
    centre = lt.render_aovs(scene, ("depth", "object"))
    assert np.array_equal(a["object"], centre["object"])            # ids: the centre ray's
    assert a["depth"][10, 10] == pytest.approx(4.0, rel=1e-3) and np.isinf(a["depth"][0, 0])
    edge = np.isfinite(a["depth"]) & (centre["object"] < 0)        # partly covered pixels
    assert edge.any() and np.all(a["depth"][edge] > 4.0) and np.all(a["depth"][edge] < 5.0)


def test_bad_aov_requests_fail_clearly():
    with pytest.raises(ValueError, match="aovs"):
        lt.render_with_aovs(_dof(), 1, ("emission",), progress=False)
    with pytest.raises(ValueError, match="spp"):
        lt.render_aovs(_dof(), "albedo", spp=0)


def test_adaptive_sampling_averages_each_pixel_over_its_own_samples():
    scene = _dof()
    res = lt.render_with_aovs(scene, 64, ("albedo", "depth"), tolerance=0.2, progress=False)
    ref, stats = lt.render(scene, 64, tolerance=0.2, progress=False, return_stats=True)
    _assert_the_render(res.image, ref, scene)
    assert stats["spp"].min() < stats["spp"].max()
    assert np.array_equal(res.stats["spp"], stats["spp"])
    assert res.aovs["albedo"].min() >= 0 and res.aovs["albedo"].max() <= 1     # means, not sums
    full = lt.render_aovs(scene, ("albedo",), spp=64)["albedo"]
    done = res.stats["spp"] == 64                   # pixels that took every sample agree
    assert np.array_equal(res.aovs["albedo"][done], full[done])
