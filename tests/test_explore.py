"""lentis.notebook without a browser: the Image wrapper's rich display, and the
explore() panel driven through its widget values (re-rendering, progressive
preview, cancellation of a running render, exposure without re-render,
f-number and focus helpers)."""

import time
from pathlib import Path

import numpy as np
import pytest

import lentis as lt

pytest.importorskip("ipywidgets")
from lentis.notebook import Explorer, Image, explore, png_bytes  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
WAIT = 60.0


def _dof(width=96, height=54):
    return lt.load_scene(REPO / "scenes" / "dof.toml").replace(width=width, height=height)


def _decode(png, tmp_path, name="x.png"):
    p = tmp_path / name
    p.write_bytes(png)
    return lt.read_image(p)


@pytest.fixture
def explorer():
    made = []

    def make(scene=None, **kw):
        kw.setdefault("spp", 8)
        kw.setdefault("threads", 2)
        kw.setdefault("denoise", False)      # the tests of the denoise toggle turn it on
        ex = explore(scene or _dof(), **kw)
        made.append(ex)
        return ex

    yield make
    for ex in made:
        ex.close()


# --------------------------------------------------------------------------
# Image
# --------------------------------------------------------------------------

def test_image_repr_and_png(tmp_path):
    hdr = lt.render(_dof(48, 27), spp=4)
    img = Image(hdr, spp=4, seconds=0.123)
    r = repr(img)
    assert "48x27" in r and "(27, 48, 3)" in r and "spp=4" in r and "seconds=0.123" in r
    png = img._repr_png_()
    assert png.startswith(PNG_SIGNATURE)
    back = _decode(png, tmp_path)
    assert back.shape == (27, 48, 3)
    expected = np.round(lt.tonemap(hdr, exposure="auto") * 255) / 255
    assert np.allclose(back, expected, atol=1 / 255 + 1e-6)
    assert img.png() is png                      # cached
    assert np.array_equal(img.array, hdr) and not img.array.flags.writeable
    assert np.array_equal(np.asarray(img), hdr)
    assert np.array_equal(img.tonemapped(exposure=2.0, curve="linear"),
                          lt.tonemap(hdr, exposure=2.0, curve="linear"))
    assert img.exposure_value() == pytest.approx(lt.auto_exposure(hdr))


def test_image_from_render_and_save(tmp_path):
    scene = _dof(32, 18)
    img = Image.from_render(scene, spp=4, seed=3)
    assert img.spp == 4 and img.seconds > 0
    assert np.array_equal(img.array, lt.render(scene, spp=4, seed=3))
    img.save(tmp_path / "a.exr")
    assert np.array_equal(lt.read_image(tmp_path / "a.exr"), img.array)
    img.save(tmp_path / "a.png")
    assert _decode((tmp_path / "a.png").read_bytes(), tmp_path, "b.png").shape == (18, 32, 3)
    assert "spp=?" in repr(Image(img.array))


@pytest.mark.parametrize("bad", [np.zeros((4, 4)), np.zeros((4, 4, 2)), np.zeros((0, 4, 3))])
def test_image_rejects_bad_shapes(bad):
    with pytest.raises(ValueError, match="shape"):
        Image(bad)


def test_image_rejects_bad_display_arguments():
    with pytest.raises(ValueError, match="exposure"):
        Image(np.ones((2, 2, 3)), exposure=-1.0)
    with pytest.raises(ValueError, match="spp"):
        Image(np.ones((2, 2, 3)), spp=0)
    with pytest.raises(TypeError, match="unknown"):
        Image(np.ones((2, 2, 3))).tonemapped(colour="red")


def test_png_bytes_of_uint8(tmp_path):
    a = np.arange(2 * 3 * 3, dtype=np.uint8).reshape(2, 3, 3) * 10
    back = _decode(png_bytes(a), tmp_path)
    assert np.array_equal(np.round(back * 255).astype(np.uint8), a)


# --------------------------------------------------------------------------
# explore
# --------------------------------------------------------------------------

def test_explore_widgets_and_first_render(explorer):
    ex = explorer()
    assert isinstance(ex, Explorer)
    for name in ("aperture", "focus", "blades", "exposure", "spp", "image"):
        assert getattr(ex, name) is not None
    assert ex.wait(WAIT)
    assert ex.counters == {"started": 1, "cancelled": 0, "finished": 1, "published": ex.published}
    stages = [h["stage"] for h in ex.history]
    assert stages[0] == "preview" and stages[-1] == "final"
    assert ex.history[0]["width"] == round(96 * 0.25)
    assert bytes(ex.image.value).startswith(PNG_SIGNATURE)
    # the final image is the direct render of the same settings
    assert ex.scene_for().focus_distance() == pytest.approx(_dof().focus_distance())
    assert np.array_equal(ex.hdr, lt.render(ex.scene_for(), spp=8, seed=0))
    # the panel displays as a widget
    bundle = ex._repr_mimebundle_()
    assert "application/vnd.jupyter.widget-view+json" in (bundle[0] if isinstance(bundle, tuple) else bundle)


def test_moving_focus_changes_the_image(explorer, tmp_path):
    ex = explorer()
    assert ex.wait(WAIT)
    png_a, hdr_a = bytes(ex.image.value), ex.hdr
    n_before = len(ex.history)
    ex.focus.value = 2.0                  # the nearest sphere instead of the third
    # the preview of the new focus appears first, at a quarter of the size
    deadline = time.monotonic() + WAIT
    while len(ex.history) == n_before and time.monotonic() < deadline:
        time.sleep(0.005)
    first = ex.history[n_before]
    assert first["stage"] == "preview" and first["settings"]["focus_distance"] == 2.0
    assert ex.wait(WAIT)
    png_b, hdr_b = bytes(ex.image.value), ex.hdr
    assert png_a != png_b
    assert np.abs(hdr_a - hdr_b).mean() > 1e-3
    assert ex.shown["stage"] == "final" and ex.shown["settings"]["focus_distance"] == 2.0
    # each matches a direct render with those settings
    direct_b = lt.render(ex.scene_for({"focus_distance": 2.0}), spp=8)
    assert np.array_equal(hdr_b, direct_b)
    assert np.array_equal(hdr_a, lt.render(ex.scene_for({"focus_distance": _dof().focus_distance()}), spp=8))
    # and the displayed PNG is that render, tonemapped
    shown = _decode(png_b, tmp_path)
    assert np.allclose(shown, lt.tonemap(direct_b, exposure="auto"), atol=1 / 255 + 1e-6)


def test_moving_a_slider_cancels_the_running_render(explorer):
    # a final render of minutes, so that it is surely running when the slider moves
    ex = explorer(_dof(160, 90), spp=4096)
    deadline = time.monotonic() + WAIT
    while not (ex.started == 1 and ex.published >= 2) and time.monotonic() < deadline:
        time.sleep(0.005)
    assert ex.busy and ex.cancelled == 0
    ex.focus.value = 3.0
    while ex.cancelled < 1 and time.monotonic() < deadline:
        time.sleep(0.002)
    assert ex.cancelled == 1 and ex.finished == 0     # cancelled, not run to its end (minutes)
    # the next render (focus 3, still 4096 spp) is cancelled in turn by the spp slider
    while ex.started < 2 and time.monotonic() < deadline:
        time.sleep(0.002)
    ex.blades.value = 6
    ex.spp.value = 4
    assert ex.wait(WAIT)
    assert ex.cancelled >= 2 and ex.finished == 1 and ex.started == ex.cancelled + ex.finished
    final = {"aperture": ex.aperture.value, "focus_distance": 3.0, "fov": _dof().camera.fov, "blades": 6,
             "blade_rotation": 0.0, "spp": 4}
    assert ex.shown["stage"] == "final" and ex.shown["settings"] == final
    assert np.array_equal(ex.hdr, lt.render(ex.scene_for(final), spp=4, seed=0))
    # no image of a superseded request was published after its successor began
    gens = [h["generation"] for h in ex.history]
    assert gens == sorted(gens)


def test_exposure_retonemaps_without_rendering(explorer):
    ex = explorer()
    assert ex.wait(WAIT)
    started, png = ex.started, bytes(ex.image.value)
    ex.exposure.value = 2.0
    assert ex.wait(WAIT)
    assert ex.started == started
    assert bytes(ex.image.value) != png
    assert ex.exposure_value() == pytest.approx(4 * lt.auto_exposure(ex.hdr))


def test_f_number_sets_the_aperture(explorer):
    ex = explorer(physical=True, autostart=False)
    assert ex.f_number.value == 2.0 and ex.focal_length.value == 50.0   # the scene's 50 mm f/2
    assert ex.state["aperture"] == 0.0125                               # exactly the scene's lens
    assert ex.f_number.options[0] == ("f/1", 1.0) and ex.f_number.options[-2] == ("f/22", 22.0)
    assert ex.f_number.options[-1][0] == "pinhole" and len(ex.f_number.options) == 29
    ex.f_number.value = 8.0
    assert ex.state["aperture"] == pytest.approx(0.050 / (2 * 8.0), rel=1e-12)
    assert ex.f_number_value() == pytest.approx(8.0, rel=1e-12)
    # a longer lens keeps the f-number: the diameter grows, the field of view narrows
    ex.focal_length.value = 85.0
    assert ex.f_number.value == 8.0 and ex.state["aperture"] == pytest.approx(0.085 / 16, rel=1e-12)
    assert ex.state["fov"] == pytest.approx(lt.Camera.physical(85, 8).fov)
    assert 'data-f-number="8.0"' in ex.readout.value and "f/8</b> · Ø 10.6 mm · 85 mm" in ex.readout.value
    # one finished render, of the last state; the first change's render may have begun before the
    # second change arrived (a loaded machine), and then it was cancelled
    assert ex.wait(WAIT) and ex.finished == 1 and ex.started == ex.cancelled + 1 <= 2
    assert ex.shown["settings"]["aperture"] == pytest.approx(0.085 / 16, rel=1e-12)
    assert np.array_equal(ex.hdr, lt.render(_dof().replace(camera=_dof().camera.replace(
        fov=ex.state["fov"], aperture=ex.state["aperture"], focus_on=None,
        focus_distance=_dof().focus_distance())), spp=8))


def test_focus_object_and_focus_at(explorer):
    ex = explorer(autostart=False)
    ex.focus_object.value = "sphere 6"
    expected = ex.scene.camera.depth_of(ex.scene.object_named("sphere 6").center)
    assert ex.focus.value == pytest.approx(expected)
    # the floor at the bottom centre of the image
    z = ex.focus_at(48, 50)
    aov = lt.render_aovs(ex.scene, ("depth",))["depth"][50, 48]
    assert 0 < z < aov and ex.focus_object.value == "" and ex.state["focus_on"] is None
    with pytest.raises(ValueError, match="outside"):
        ex.focus_at(500, 0)
    with pytest.raises(ValueError, match="nothing"):
        ex.focus_at(48, 0)                # the sky
    assert ex.wait(WAIT)
    assert ex.shown["settings"]["focus_distance"] == pytest.approx(z)


def test_click_focuses_at_the_depth_along_the_view_axis(explorer):
    ex = explorer(autostart=False)
    cam = ex.scene.camera
    fwd, right, up = cam.frame()
    depth = lt.render_aovs(ex.scene, ("depth",))["depth"]
    t = np.tan(np.radians(cam.fov) / 2)
    for x, y in ((20.3, 30.7), (48.0, 50.0), (70.5, 25.5)):
        # ipyevents reports the click in image pixels as dataX, dataY
        ex._on_click({"type": "click", "dataX": x, "dataY": y})
        i, j = int(x), int(y)
        sx, sy = (2 * (i + 0.5) / 96 - 1) * t, (1 - 2 * (j + 0.5) / 54) * t * 54 / 96
        d = np.add(np.add(fwd, np.multiply(sx, right)), np.multiply(sy, up))
        hit = np.add(cam.position, depth[j, i] * d / np.linalg.norm(d))
        assert ex.state["focus_distance"] == pytest.approx(cam.depth_of(hit), rel=1e-6)
        assert ex.focus.value == ex.state["focus_distance"]
    ex._on_click({"type": "click", "dataX": 48, "dataY": 0})          # the sky: a message, no change
    assert "nothing" in ex.status.value and ex.state["focus_distance"] == pytest.approx(cam.depth_of(hit))


def test_close_stops_the_worker(explorer):
    ex = explorer(_dof(160, 90), spp=4096)
    time.sleep(0.3)
    ex.close()
    assert not ex.worker.alive and ex.finished == 0     # the render of minutes was cancelled, not waited for
    with pytest.raises(RuntimeError, match="closed"):
        ex.refresh()


def test_explore_rejects_bad_arguments():
    with pytest.raises(TypeError):
        explore("scenes/dof.toml")
    with pytest.raises(ValueError, match="spp"):
        explore(_dof(), spp=0)
    with pytest.raises(ValueError, match="preview_scale"):
        explore(_dof(), preview_scale=2)
    ortho = _dof().replace(camera=lt.Camera(projection="orthographic", width=2.0))
    with pytest.raises(ValueError, match="perspective"):
        explore(ortho)


# --------------------------------------------------------------------------
# one camera state: exact at open, no write-back loop
# --------------------------------------------------------------------------

def _browser_value(widget):
    """What a browser sends back for a widget's value: rounded to its step, 4 digits in a text box."""
    import ipywidgets as w

    if isinstance(widget, w.SelectionSlider) or isinstance(widget, w.Dropdown):
        return {"index": widget.index}
    if isinstance(widget, w.FloatText):
        return {"value": float(f"{widget.value:.4g}")}
    if isinstance(widget, w.FloatSlider):
        return {"value": widget.min + round((widget.value - widget.min) / widget.step) * widget.step}
    return {"value": int(round(widget.value))}


def _echo_all(ex):
    for ctl in ex._controls.values():
        ctl.widget.set_state(_browser_value(ctl.widget))


def test_panel_opens_on_the_scene_camera_exactly(explorer):
    scene = _dof()
    ex = explorer(physical=True)
    cam = scene.camera
    assert ex.state == {"aperture": cam.aperture, "focus_distance": scene.focus_distance(), "fov": cam.fov,
                        "blades": 0, "blade_rotation": 0.0, "spp": 8, "focus_on": "sphere 3"}
    assert ex.focus_object.value == "sphere 3" and ex.focus_object.label == "sphere 3"
    assert ex.focus.value == scene.focus_distance()
    assert f'data-aperture="{cam.aperture!r}"' in ex.readout.value
    assert f'data-focus="{scene.focus_distance()!r}"' in ex.readout.value
    assert ex.wait(WAIT)
    assert np.array_equal(ex.hdr, lt.render(scene, spp=8))          # the scene's own image
    for ctl in ex._controls.values():            # every control resends what it shows: no change
        ctl.widget.set_state({"index": ctl.widget.index} if hasattr(ctl.widget, "index")
                             else {"value": ctl.widget.value})
    assert ex.wait(WAIT) and ex.started == 1 and ex.state["focus_on"] == "sphere 3"


def test_codermind_physical_keeps_its_exact_camera(explorer):
    scene = lt.load_scene(REPO / "scenes" / "codermind4.toml").replace(width=64, height=48)
    ex = explorer(scene, physical=True, autostart=False)
    assert ex.state["aperture"] == scene.camera.aperture
    assert ex.state["focus_distance"] == scene.focus_distance()
    n = ex.f_number_value()
    assert ex.f_number.value == n and ex.f_number.label == f"f/{n:.2g}"   # its own (odd) f-number, offered
    assert ex.focus.value == scene.focus_distance()


def test_rounded_echoes_never_loop(explorer):
    """A browser that rounds each value to its widget's step and sends it back: renders stay bounded."""
    ex = explorer(physical=True, spp=4)
    assert ex.wait(WAIT)
    for _ in range(20):
        _echo_all(ex)
    assert ex.wait(WAIT)
    # the 4-digit text box is the only lossy echo: it changes the focus once, then it is a fixed point
    assert ex.started <= 2
    assert ex.state["aperture"] == 0.0125


def test_a_drag_settles_on_its_last_value(explorer):
    ex = explorer(physical=True, spp=4)
    stops = [v for _label, v in ex.f_number.options]
    path = list(range(6, 20)) + list(range(20, 3, -1))
    for k in path:                                # a drag: one index after another, each echoed back
        ex.f_number.set_state({"index": k})
        _echo_all(ex)
    assert ex.wait(WAIT)
    assert ex.f_number.value == stops[path[-1]]
    assert ex.f_number_value() == pytest.approx(stops[path[-1]], rel=1e-12)
    assert ex.started <= len(path) + 3 and ex.finished >= 1 and not ex.busy
    assert ex.shown["stage"] == "final" and ex.shown["settings"] == ex.settings


def test_a_value_set_from_code_renders_once(explorer):
    ex = explorer(spp=4)
    assert ex.wait(WAIT)
    ex.focus.value = 3.0
    assert ex.wait(WAIT) and ex.started == 2
    assert ex.focus_fine.value == 0 and ex.focus_slider.value == ex._focus_position()
    assert abs(ex._focus_at_position(ex.focus_slider.value) / 3.0 - 1) < 0.02
    ex.focus.value = 3.0                          # the same value: nothing
    ex.focus.value = -1.0                         # invalid: shown back as the state
    assert ex.focus.value == 3.0 and ex.wait(WAIT) and ex.started == 2


def test_fine_focus_moves_around_the_value_set_last(explorer):
    ex = explorer(autostart=False)
    ex.focus.value = 4.0
    ex.focus_fine.value = 10
    assert ex.state["focus_distance"] == pytest.approx(4.0 * 1.02)
    ex.focus_fine.value = -25
    assert ex.state["focus_distance"] == pytest.approx(4.0 * 0.95)
    coarse = ex.focus_slider.value
    assert abs(ex._focus_at_position(coarse) / 3.8 - 1) < 0.02
    ex.focus_slider.value = coarse + 40           # the coarse slider re-centres the fine one
    assert ex.focus_fine.value == 0 and ex.state["focus_distance"] == ex._focus_at_position(coarse + 40)


# --------------------------------------------------------------------------
# depth of field, peaking, preview display
# --------------------------------------------------------------------------

def test_dof_limits_follow_the_thin_lens_formulas():
    from lentis.explore import coc_pixels, dof_limits, hyperfocal_distance

    fov = lt.Camera.physical(50, 2.0).fov
    h = hyperfocal_distance(0.0125, fov, 0.03 / 36)
    assert h == pytest.approx(0.050 ** 2 / (2.0 * 0.03e-3), rel=1e-9)     # f^2 / (N c) = 41.67 m
    near, far = dof_limits(4.0, 0.0125, fov, 0.03 / 36)
    assert near == pytest.approx(h * 4 / (h + 4)) and far == pytest.approx(h * 4 / (h - 4))
    assert (near, far) == pytest.approx((3.6496, 4.4248), abs=1e-4)
    assert dof_limits(50.0, 0.0125, fov, 0.03 / 36)[1] == float("inf")   # beyond the hyperfocal distance
    # at the limits the blur circle is the stated one: 0.03 mm of 36 mm is 0.4 px of 480
    c = coc_pixels([near, far, 4.0, np.inf], 4.0, 0.0125, fov, 480)
    assert c[:2] == pytest.approx([0.4, 0.4], rel=1e-9) and c[2] == 0 and c[3] == np.inf


def test_explorer_readout_states_the_dof(explorer):
    ex = explorer(physical=True, autostart=False)
    near, far = ex.dof_limits()
    assert f'data-near="{near!r}"' in ex.readout.value and f"sharp from {near:.3g} m to {far:.3g} m" in ex.readout.value
    assert "circle of confusion 0.03 mm" in ex.readout.value


def test_focus_peaking_marks_the_sharp_pixels(explorer):
    ex = explorer(_dof(240, 135), peaking=True, spp=1, preview_scale=1, autostart=False)
    ex.aperture.value = 0.025                     # f/1: sphere 7 (8 m) blurs over 2 px, sphere 1 (2 m) over 4
    assert ex.wait(WAIT)
    plain = lt.tonemap(ex.hdr, exposure="auto")
    marked = np.any(np.abs(ex.display - plain) > 1e-3, axis=2)
    obj = lt.render_aovs(ex.scene, ("object",))["object"]
    names = [o.name for o in ex.scene.objects]
    on = {n: marked[obj == names.index(n)].mean() for n in ("sphere 3", "sphere 1", "sphere 7")}
    assert on["sphere 3"] > 0.3 and on["sphere 1"] == 0 and on["sphere 7"] == 0, on
    assert not marked[obj == -1].any()            # the sky is never "sharp"
    from lentis.explore import dof_limits

    near, far = dof_limits(ex.state["focus_distance"], 0.025, ex.state["fov"], 1 / 240)  # the 1-pixel limits
    assert f"from {near:.3g} units to {far:.3g} units" in ex.readout.value
    ex.peaking.value = False
    assert np.allclose(ex.display, plain)


def test_preview_is_upscaled_smoothly_and_badged(explorer):
    ex = explorer(spp=4, autostart=False)
    small = lt.render(ex.scene_for(scale=0.25), spp=2)
    ex.noisy, ex.shown = small, {"stage": "preview", "width": 24, "height": 14, "spp": 2, "spp_total": 4,
                                "seconds": 0.0, "settings": ex.settings}
    ex._show()
    assert ex.display.shape == (54, 96, 3)
    assert "PREVIEW" in ex.badge.value and "24×14" in ex.badge.value
    # smooth: neighbouring pixels differ far less than in a nearest-neighbour (block) upscale
    blocks = np.repeat(np.repeat(lt.tonemap(small, exposure="auto"), 4, 0), 4, 1)[:54, :96]
    assert np.abs(np.diff(ex.display, axis=1)).max() < 0.6 * np.abs(np.diff(blocks, axis=1)).max()


def test_progress_counts_samples_of_the_whole_render(explorer):
    ex = explorer(spp=8)
    seen = []
    ex.progress.observe(lambda c: seen.append(c["new"]), names="value")
    assert ex.wait(WAIT)
    assert ex.progress.value == 1.0 and ex.progress.description == "8 / 8 spp"
    assert seen == sorted(seen)                    # it only grows during one render
    assert "final" in ex.badge.value and 'data-state="idle"' in ex.status.value


# --------------------------------------------------------------------------
# the widget-free worker
# --------------------------------------------------------------------------

def test_progressive_worker_without_widgets():
    from lentis.progressive import ProgressiveWorker, progressive_stages, progressive_steps

    assert progressive_steps(64, 2) == (2, 2, 4, 8, 16, 32)
    assert progressive_steps(5, 8) == (5,)
    scene = _dof(48, 27)
    images, progress, states = [], [], []
    w = ProgressiveWorker(threads=2, on_image=lambda g, hdr, info: images.append((info["stage"], hdr)),
                          on_progress=lambda d, t, s: progress.append((d, t)), on_state=states.append)
    try:
        w.request(progressive_stages(scene, 8, 0.5, 2), {"settings": {"tag": 1}})
        assert w.wait(WAIT)
        assert [s for s, _ in images] == ["preview", "full", "full", "final"]
        assert images[0][1].shape == (14, 24, 3)
        assert np.array_equal(images[-1][1], lt.render(scene, spp=8))
        assert progress[-1] == (8, 8) and all(t == 8 for _d, t in progress)
        assert states[0] == "rendering" and states[-1] == "idle"
        assert w.counters == {"started": 1, "cancelled": 0, "finished": 1, "published": 4}
        assert w.history[-1]["settings"] == {"tag": 1}
        with pytest.raises(ValueError, match="stages"):
            w.request([])
    finally:
        w.close()
    assert not w.alive


def test_set_from_code_offers_an_exact_value(explorer):
    ex = explorer(physical=True, spp=2)
    assert ex.wait(WAIT)
    assert ex.set(aperture=0.013) and not ex.set(aperture=0.013)     # the second is no change
    assert ex.f_number.value == pytest.approx(0.05 / 0.026) and ex.f_number.label == "f/1.9"
    assert len(ex.f_number.options) == 30 and ex.state["aperture"] == 0.013
    ex.set(focus_on="sphere 2")
    assert ex.focus_object.value == "sphere 2"
    assert ex.state["focus_distance"] == ex.scene.camera.depth_of(ex.scene.object_named("sphere 2").center)
    assert ex.wait(WAIT) and ex.started <= 3 and ex.shown["settings"] == ex.settings   # requests coalesce
    with pytest.raises(ValueError, match="unknown state key"):
        ex.set(focal=3)


# --------------------------------------------------------------------------
# the denoise toggle
# --------------------------------------------------------------------------

def _oidn():
    from lentis.denoise import available
    if not available():
        pytest.skip("pyoidn (lentis[denoise]) is not installed")


def test_the_denoise_toggle_shows_the_denoised_or_the_raw_frame(explorer):
    _oidn()
    ex = explorer(spp=8, denoise=True)
    assert ex.wait(WAIT)
    assert ex.shown["stage"] == "final" and ex.shown["denoised"]
    # the frame on display is lt.denoise of the accumulated passes: the one-pass denoised render
    res = lt.render_with_aovs(ex.scene_for(), 8, seed=0, denoise=True, progress=False)
    assert np.array_equal(ex.noisy, res.noisy) and np.array_equal(ex.hdr, res.image)
    assert np.array_equal(ex.display, lt.tonemap(res.image, exposure=lt.auto_exposure(res.image)))
    assert 'data-denoised="1"' in ex.badge.value and "denoised" in ex.badge.value
    assert all("denoised_image" not in h for h in ex.history)       # no images kept in the history
    started = ex.started
    ex.denoise.value = False                 # off: the mean of the samples at once, no render
    assert ex.hdr is ex.noisy and 'data-denoised="0"' in ex.badge.value
    assert np.array_equal(ex.display, lt.tonemap(res.noisy, exposure=lt.auto_exposure(res.noisy)))
    ex.denoise.value = True                  # on again: this frame was denoised, still no render
    assert np.array_equal(ex.hdr, res.image) and ex.started == started and not ex.busy
    assert np.array_equal(res.image, lt.denoise(res.noisy, res.aovs["albedo"], res.aovs["feature_normal"]))
    # and closer to a converged render than the mean of its samples
    ref = lt.render(ex.scene_for(), 256, seed=99, progress=False).astype(np.float64)
    rmse = lambda im: float(np.sqrt(np.mean((im - ref) ** 2)))          # noqa: E731
    assert rmse(res.image) < 0.9 * rmse(res.noisy), (rmse(res.image), rmse(res.noisy))


def test_turning_denoise_on_renders_the_passes_and_keeps_following_the_controls(explorer):
    _oidn()
    ex = explorer(spp=4)                     # the fixture starts it off
    assert ex.wait(WAIT) and not ex.shown["denoised"] and ex.denoised is None
    ex.denoise.value = True                  # the frame has no passes: one new render
    assert ex.wait(WAIT) and ex.started == 2 and ex.shown["denoised"]
    ex.set(focus_distance=2.0)               # a control moved with denoise on: denoised again
    assert ex.wait(WAIT) and ex.started == 3 and ex.shown["denoised"]
    assert ex.shown["settings"]["focus_distance"] == 2.0
    assert np.array_equal(ex.hdr, lt.render(ex.scene_for(), 4, seed=0, denoise=True, progress=False))
    ex.set(focus_distance=3.0)
    ex.denoise.value = False                 # a render without the passes starts ...
    ex.set(focus_distance=2.5)
    ex.denoise.value = True                  # ... and turning denoise on before its first image re-renders
    assert ex.wait(WAIT) and ex.shown["denoised"] and ex.shown["settings"]["focus_distance"] == 2.5


def test_the_worker_never_waits_on_a_cold_denoiser_except_for_the_last_step(monkeypatch):
    """Until Open Image Denoise's set-up is done, steps are published raw; the last step waits for
    it, and a newer request still cancels that wait (no hang, no blocked drag)."""
    _oidn()
    import importlib
    import threading

    from lentis.progressive import ProgressiveWorker, progressive_stages

    dn = importlib.import_module("lentis.denoise")      # (lt.denoise is the function)
    cold = threading.Event()
    monkeypatch.setattr(dn, "_warm", cold)
    monkeypatch.setattr(dn, "_warm_thread", threading.current_thread())    # "started": never set by itself
    scene = _dof(48, 27)
    infos = []
    w = ProgressiveWorker(threads=2, on_image=lambda g, hdr, info: infos.append(info))
    try:
        first = w.request(progressive_stages(scene, 8, 0.5, 2, denoise=True))
        deadline = time.monotonic() + WAIT
        while len(infos) < 3 and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)
        assert [i["stage"] for i in infos] == ["preview", "full", "full"] and not any(i["denoised"] for i in infos)
        assert w.busy                            # the last step waits for the denoiser
        second = w.request(progressive_stages(scene, 4, 1, 4, denoise=True))
        deadline = time.monotonic() + WAIT
        while w.cancelled == 0 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert w.cancelled == 1 and all(i["generation"] == first for i in infos)
        cold.set()                               # warm: the newer request's last step is denoised
        assert w.wait(WAIT)
        last = infos[-1]
        assert last["generation"] == second and last["stage"] == "final" and last["denoised"]
        assert np.array_equal(last["denoised_image"], lt.render(scene, 4, seed=0, denoise=True, progress=False))
    finally:
        w.close()


def test_without_pyoidn_the_toggle_is_off_and_disabled(monkeypatch, explorer):
    import sys
    monkeypatch.setitem(sys.modules, "pyoidn", None)
    ex = explorer(spp=1, denoise=None, autostart=False)
    assert ex.denoise.value is False and ex.denoise.disabled and "lentis[denoise]" in ex.denoise.tooltip
    with pytest.raises(ImportError, match=r"lentis\[denoise\]"):
        explore(_dof(), denoise=True, autostart=False)
