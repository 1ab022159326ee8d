"""The render API: outputs, argument errors, progress, cancellation and
interruption, and the environment conventions of docs/conventions.md."""

import _thread
import math
import os
import threading
import time

import numpy as np
import pytest

import lentis as lt

from conftest import LIVENESS, latlong_lookup, tol


def _os_threads():
    return len(os.listdir("/proc/self/task"))


@pytest.fixture
def small(codermind4):
    return codermind4.replace(width=32, height=24)


# --------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------

def test_render_output_contract(small):
    r = lt.Renderer(small, seed=0, threads=2).step(2)
    img = r.image
    assert img.dtype == np.float32 and img.shape == (24, 32, 3)
    assert img.flags.c_contiguous
    assert np.all(np.isfinite(img)) and img.min() >= 0
    assert img.max() > 0.05  # something is lit
    assert r.nonfinite == 0 and r.spp == 2
    np.testing.assert_array_equal(img, lt.render(small, spp=2, seed=0, threads=2))


def test_render_aovs_contract(small):
    aov = lt.render_aovs(small)
    assert set(aov) == {"depth", "normal", "object"}
    assert aov["depth"].shape == (24, 32) and aov["depth"].dtype == np.float32
    assert aov["normal"].shape == (24, 32, 3) and aov["normal"].dtype == np.float32
    assert aov["object"].shape == (24, 32) and aov["object"].dtype == np.int32
    hit = aov["object"] >= 0
    assert hit.any() and (~hit).any()
    assert set(np.unique(aov["object"])) <= {-1, 0, 1, 2, 3}
    np.testing.assert_allclose(np.linalg.norm(aov["normal"][hit], axis=-1), 1.0, atol=1e-5)
    assert np.all(np.isinf(aov["depth"][~hit])) and np.all(aov["depth"][hit] > 0)
    assert list(lt.render_aovs(small, ("object",))) == ["object"]
    assert list(lt.render_aovs(small, "depth")) == ["depth"]
    with pytest.raises(ValueError, match="aovs"):
        lt.render_aovs(small, ("depth", "emission"))


@pytest.mark.parametrize("kwargs,field", [
    ({"spp": 0}, "spp"), ({"spp": -4}, "spp"), ({"spp": 1.5}, "spp"),
    ({"threads": 0}, "threads"), ({"seed": -1}, "seed"), ({"sampler": "foo"}, "sampler"),
    ({"progress": "yes"}, "progress"),
])
def test_render_argument_errors(small, kwargs, field):
    with pytest.raises(ValueError, match=field):
        lt.render(small, **{"spp": 1, "threads": 2, **kwargs})


def test_other_argument_errors(small):
    with pytest.raises(TypeError):
        lt.render("scene.toml", spp=1)
    with pytest.raises(ValueError, match="pixel"):
        lt.trace_path(small, (32.0, 0.0))  # off the film
    with pytest.raises(ValueError, match="seed"):
        lt.trace_path(small, (1.0, 1.0), seed=-1)
    with pytest.raises(ValueError, match="sampler"):
        lt.Renderer(small, sampler="halton")


# --------------------------------------------------------------------------
# progress, cancellation, interruption
# --------------------------------------------------------------------------

def test_progress_callback(small):
    calls = []

    def cb(done, total):
        calls.append((done, total))

    img = lt.render(small, spp=2, threads=2, progress=cb)
    assert calls
    total = math.ceil(32 / 8) * math.ceil(24 / 8)  # 8 x 8 tiles (cpp/render.hpp kTile)
    assert all(t == total for _, t in calls)
    dones = [d for d, _ in calls]
    assert dones == sorted(dones) and 0 <= dones[0] and dones[-1] == total
    # a progress callback does not change the image
    np.testing.assert_array_equal(img, lt.render(small, spp=2, threads=2))


def test_progress_true_is_accepted(small):
    np.testing.assert_array_equal(lt.render(small, spp=1, threads=2, progress=True),
                                  lt.render(small, spp=1, threads=2))


def test_cancel_from_callback_leaves_the_image(small):
    base = _os_threads()
    r = lt.Renderer(small, seed=1, threads=2).step(2)
    before = r.image.copy()
    with pytest.raises(lt.RenderCancelled):
        r.step(64, progress=lambda done, total: True)
    assert r.spp == 2
    np.testing.assert_array_equal(r.image, before)
    assert _os_threads() == base
    # the renderer is still usable, and consistent
    r.step(2)
    np.testing.assert_array_equal(r.image, lt.render(small, spp=4, seed=1, threads=2))


@pytest.mark.parametrize("precision", ["float", "double"])
def test_passes_continue_each_pixels_sum_in_sample_order(small, precision):
    # cpp/render.hpp PixelSum: a pass adds its samples one by one to the sums
    # already in the buffer, so passes of 1, 2 and 3 samples give the bits of
    # one pass of 6 (grouped by pass, the double sums of float radiances of
    # very different magnitudes round differently)
    from lentis.render import build_core_scene
    cs = build_core_scene(small.replace(precision=precision), "sobol")
    shape = (small.height, small.width, 3)
    whole, even_whole = np.zeros(shape), np.zeros(shape)
    cs.render_pass(whole, sample_begin=0, sample_end=6, seed=1, threads=2, accum_even=even_whole)
    parts, even_parts = np.zeros(shape), np.zeros(shape)
    for b, e in ((0, 1), (1, 3), (3, 6)):
        cs.render_pass(parts, sample_begin=b, sample_end=e, seed=1, threads=2, accum_even=even_parts)
    assert whole.any() and parts.tobytes() == whole.tobytes() and even_parts.tobytes() == even_whole.tobytes()


def test_exception_in_callback_propagates(small):
    base = _os_threads()

    def cb(done, total):
        raise ZeroDivisionError("boom")

    with pytest.raises(ZeroDivisionError, match="boom"):
        lt.render(small, spp=4, threads=2, progress=cb)
    assert _os_threads() == base


def _wait_threads(target, timeout=1.0):
    t_end = time.perf_counter() + timeout
    while _os_threads() > target and time.perf_counter() < t_end:
        time.sleep(0.01)
    return _os_threads()


def test_keyboard_interrupt_stops_the_render(codermind4):
    scene = codermind4.replace(width=320, height=240)
    py_threads = threading.active_count()
    stamp = {}

    def interrupt():
        stamp["t"] = time.perf_counter()
        _thread.interrupt_main()

    timer = threading.Timer(0.5, interrupt)
    r = lt.Renderer(scene, threads=2)
    base = _os_threads()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            r.step(4096)  # minutes of work
        latency = time.perf_counter() - stamp["t"]
    finally:
        timer.cancel()
        timer.join()
    assert latency < LIVENESS     # stopped, not run to the end (minutes)
    assert r.spp == 0 and not r.image.any()  # nothing of the interrupted step is kept
    assert threading.active_count() == py_threads
    assert _wait_threads(base) == base  # the C++ workers are gone too


def _heavy_pixel(codermind4):
    # one pixel looking at the glass blob: every sample is a multi-bounce path
    return codermind4.replace(width=1, height=1, camera=codermind4.camera.replace(look_at=(250.0, 140.0, -400.0)))


# Regression test (fixed): cpp/render.cpp RenderJob::worker checks cancel_ only between pixel rows
# of a tile; a pixel's whole sample loop (up to spp = 2^24 samples) runs to
# the end, so KeyboardInterrupt or a cancelling progress callback waits for
# up to 16 pixels x spp samples per thread (minutes at high spp). Suggested
# fix: also test cancel_ inside the sample loop (say every 64 samples) and
# drop the unfinished pixel -- a cancelled pass is discarded anyway.
def test_keyboard_interrupt_is_prompt_at_high_spp(codermind4):
    scene = _heavy_pixel(codermind4)
    lt.render(scene, spp=1024, threads=1)  # warm up
    t0 = time.perf_counter()
    lt.render(scene, spp=16384, threads=1)
    per_sample = (time.perf_counter() - t0) / 16384
    spp = int(min(1 << 24, max(4096, 2.5 / per_sample)))  # about 2.5 s of work in one pixel
    stamp = {}

    def interrupt():
        stamp["t"] = time.perf_counter()
        _thread.interrupt_main()

    timer = threading.Timer(0.3, interrupt)
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            lt.render(scene, spp=spp, threads=1)
        latency = time.perf_counter() - stamp["t"]
    finally:
        timer.cancel()
        timer.join()
    # relative to this CPU's own speed: the interrupt lands inside the pixel's
    # sample loop, well before the end of its work (once it waited for all of it)
    assert latency < 0.5 * (spp * per_sample - 0.3), (latency, spp * per_sample)


# --------------------------------------------------------------------------
# environments (docs/conventions.md conventions)
# --------------------------------------------------------------------------

def _looking(d, env, fov=1e-4):
    d = np.asarray(d, float)
    up = (0.0, 1.0, 0.0) if abs(d[1]) < 0.9 * np.linalg.norm(d) else (1.0, 0.0, 0.0)
    cam = lt.Camera(position=(0.0, 0.0, 0.0), look_at=tuple(d), up=up, fov=fov)
    return lt.Scene(width=1, height=1, camera=cam, environment=env)


def _seen(d, env):
    return lt.render(_looking(d, env), spp=1, threads=1)[0, 0].astype(float)


@pytest.fixture(scope="module")
def coded_latlong():
    H, W = 9, 16
    y, x = np.mgrid[0:H, 0:W]
    rnd = np.random.default_rng(2).random((H, W))
    return np.stack([x, y, rnd], axis=-1).astype(np.float32)  # R = column, G = row


LATLONG_DIRS = [
    (0, 0, -1),   # u = 0: the seam between the last and the first column
    (0, 0, 1),    # u = 1/2
    (1, 0, 0),    # u = 1/4
    (-1, 0, 0),   # u = 3/4
    (0.3, 0.8, -0.2), (0.5, -0.6, 0.4), (-0.2, 0.1, 0.9), (0.05, 0.99, 0.1), (0.0, -0.7, -0.7),
]


@pytest.mark.parametrize("d", LATLONG_DIRS)
def test_latlong_lookup_follows_design(coded_latlong, d):
    d = np.asarray(d, float) / np.linalg.norm(d)
    expect = latlong_lookup(coded_latlong, d)
    got = _seen(d, lt.Environment.latlong(coded_latlong))
    np.testing.assert_allclose(got, expect, atol=2e-3, rtol=0)


def test_latlong_kernel_matches_design_formula_everywhere(coded_latlong):
    # the kernel's lat-long lookup (fast polynomial atan2, truncating floor)
    # against the docs/conventions.md formula in numpy's float64 atan2/arccos, over
    # random directions plus the poles, the seam (both signed zeros) and axes
    from lentis.render import build_core_scene
    rng = np.random.default_rng(7)
    d = rng.normal(size=(4000, 3))
    special = [(0, 1, 0), (0, -1, 0), (0, 0, -1), (-0.0, 0, -1), (1e-300, 0, -1), (-1e-300, 0, -1),
               (1, 0, 0), (-1, 0, 0), (0, 0, 1), (1e-9, 1, 0), (0.3, -0.999, 1e-12)]
    d = np.concatenate([d, np.array(special, float)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    scene = lt.Scene(width=1, height=1, environment=lt.Environment.latlong(coded_latlong))
    core = build_core_scene(scene)
    got = core.environment_many(d)
    expect = np.array([latlong_lookup(coded_latlong, x) for x in d])
    # 2.2e-11 rad of atan2 error is ~1e-10 texel: far below 1e-8 of a value.
    # In float (u, v) are rounded to a few u, the texel coordinate u W to W
    # times that, and the values step by up to their maximum between texels
    # (R = column: 15 across the seam)
    W = coded_latlong.shape[1]
    np.testing.assert_allclose(got, expect, atol=tol(1e-8, scene, scale=W * coded_latlong.max()), rtol=0)
    with pytest.raises(ValueError, match="finite"):
        core.environment_many(np.array([[np.nan, 0.0, 1.0]]))
    with pytest.raises(ValueError, match="non-zero"):
        core.environment_many(np.zeros((1, 3)))


def test_latlong_landmarks(coded_latlong):
    # hand-computed texel coordinates: x = u W - 0.5, y = v (H - 1)
    env = lt.Environment.latlong(coded_latlong)
    H, W = coded_latlong.shape[:2]
    # +x: u = 1/4 -> x = 3.5; horizon v = 1/2 -> y = 4 (a row centre)
    got = _seen((1, 0, 0), env)
    assert got[0] == pytest.approx(3.5, abs=1e-3) and got[1] == pytest.approx(4.0, abs=1e-3)
    # +z: u = 1/2 -> x = 7.5
    assert _seen((0, 0, 1), env)[0] == pytest.approx(7.5, abs=1e-3)
    # -z: x = -0.5, the periodic blend of the last column (15) and the first (0)
    assert _seen((0, 0, -1), env)[0] == pytest.approx(0.5 * (W - 1), abs=1e-2)
    # straight up is row 0, straight down row H - 1 (clamped)
    assert _seen((1e-9, 1, 0), env)[1] == pytest.approx(0.0, abs=1e-3)
    assert _seen((1e-9, -1, 0), env)[1] == pytest.approx(H - 1, abs=1e-3)
    # 45 degrees up: v = 1/4 -> y = 2
    assert _seen((0, 1, 1), env)[1] == pytest.approx(2.0, abs=1e-3)


def test_latlong_scale(coded_latlong):
    d = (0.3, 0.2, 0.5)
    a = _seen(d, lt.Environment.latlong(coded_latlong))
    b = _seen(d, lt.Environment.latlong(coded_latlong, scale=2.5))
    np.testing.assert_allclose(b, 2.5 * a, rtol=1e-6)


FACE_AXES = [(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)]


def test_cubemap_face_order():
    # OpenGL order +x, -x, +y, -y, +z, -z, each a distinct constant colour
    colours = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [0, 1, 1], [1, 0, 1]], dtype=np.float32)
    faces = [np.broadcast_to(c, (4, 4, 3)).copy() for c in colours]
    env = lt.Environment.cubemap(faces)
    for axis, c in zip(FACE_AXES, colours):
        np.testing.assert_array_equal(_seen(axis, env), c)


def _gl_cube(d):
    """Face and (s, t) of the OpenGL cube-map specification (table 8.19)."""
    x, y, z = d
    ax = np.abs(d)
    if ax[0] >= ax[1] and ax[0] >= ax[2]:
        face, sc, tc, ma = (0, -z, -y, ax[0]) if x > 0 else (1, z, -y, ax[0])
    elif ax[1] >= ax[2]:
        face, sc, tc, ma = (2, x, z, ax[1]) if y > 0 else (3, x, -z, ax[1])
    else:
        face, sc, tc, ma = (4, x, -y, ax[2]) if z > 0 else (5, -x, -y, ax[2])
    return face, 0.5 * (sc / ma + 1), 0.5 * (tc / ma + 1)


@pytest.mark.parametrize("d", [(1, 0.3, -0.2), (-1, -0.4, 0.5), (0.2, 1, 0.6), (-0.3, -1, 0.2),
                               (0.45, -0.3, 1), (-0.1, 0.25, -1)])
def test_cubemap_st_orientation(d):
    # texel (col, row) of each face holds (s, t) of its centre: s = (col + .5) / S
    # increasing with the column, t = (row + .5) / S increasing downwards;
    # bilinear interpolation of that linear ramp returns (s, t) exactly
    S = 8
    row, col = np.mgrid[0:S, 0:S]
    faces = [np.stack([(col + 0.5) / S, (row + 0.5) / S, np.full((S, S), k / 10)], axis=-1).astype(np.float32)
             for k in range(6)]
    env = lt.Environment.cubemap(faces)
    d = np.asarray(d, float) / np.linalg.norm(d)
    face, s, t = _gl_cube(d)
    got = _seen(d, env)
    assert got[2] == pytest.approx(face / 10, abs=1e-6)
    assert got[0] == pytest.approx(s, abs=1e-4) and got[1] == pytest.approx(t, abs=1e-4)


def test_cubemap_pz_face_gradient_direction():
    # on the +z face s grows with +x, t grows with -y (OpenGL)
    S = 16
    row, col = np.mgrid[0:S, 0:S]
    faces = [np.zeros((S, S, 3), np.float32) for _ in range(6)]
    faces[4] = np.stack([col, row, np.zeros((S, S))], axis=-1).astype(np.float32)
    env = lt.Environment.cubemap(faces)
    centre, right, up = _seen((0, 0, 1), env), _seen((0.3, 0, 1), env), _seen((0, 0.3, 1), env)
    assert right[0] > centre[0] + 1 and abs(right[1] - centre[1]) < 1e-3
    assert up[1] < centre[1] - 1 and abs(up[0] - centre[0]) < 1e-3


def test_constant_environment_exact():
    c = (0.125, 0.7, 3.5)
    scene = lt.Scene(width=17, height=9, camera=lt.Camera(fov=120), environment=lt.Environment.constant(c))
    img = lt.render(scene, spp=3, threads=2)
    np.testing.assert_array_equal(img, np.broadcast_to(np.array(c, np.float32), img.shape))
    # no environment is black
    assert not lt.render(scene.replace(environment=None), spp=1, threads=2).any()


def test_sky_environment_is_finite_and_positive():
    env = lt.Environment.sky(sun_direction=(0, 1, 0), sun_color=(5, 5, 5), sun_size=10.0)
    up = _seen((1e-6, 1, 0), env)
    down = _seen((0.001, -1, 0), env)
    assert np.all(up > 5) and np.all(down < 1)  # the sun is overhead
    np.testing.assert_allclose(down, (0.25, 0.22, 0.2), rtol=1e-5)  # the ground colour
