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
    t0 = time.monotonic()
    ex.focus.value = 3.0
    while ex.cancelled < 1 and time.monotonic() < deadline:
        time.sleep(0.002)
    latency = time.monotonic() - t0
    assert ex.cancelled == 1 and latency < 2.0, latency
    # the next render (focus 3, still 4096 spp) is cancelled in turn by the spp slider
    while ex.started < 2 and time.monotonic() < deadline:
        time.sleep(0.002)
    ex.blades.value = 6
    ex.spp.value = 4
    assert ex.wait(WAIT)
    assert ex.cancelled >= 2 and ex.finished == 1 and ex.started == ex.cancelled + ex.finished
    final = {"aperture": ex.aperture.value, "focus_distance": 3.0, "blades": 6, "blade_rotation": 0.0, "spp": 4}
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
    assert ex.f_number.value == pytest.approx(2.0)             # the scene's 50 mm f/2
    ex.f_number.value = 8.0
    assert ex.aperture.value == pytest.approx(0.050 / (2 * 8.0))
    ex.aperture.value = 0.025
    assert ex.f_number.value == pytest.approx(1.0)
    assert ex.wait(WAIT)
    assert ex.shown["settings"]["aperture"] == pytest.approx(0.025)


def test_focus_object_and_focus_at(explorer):
    ex = explorer(autostart=False)
    ex.focus_object.value = "sphere 6"
    expected = ex.scene.camera.depth_of(ex.scene.object_named("sphere 6").center)
    assert ex.focus.value == pytest.approx(expected)
    # the floor at the bottom centre of the image
    z = ex.focus_at(48, 50)
    aov = lt.render_aovs(ex.scene, ("depth",))["depth"][50, 48]
    assert 0 < z < aov and ex.focus_object.value is None
    with pytest.raises(ValueError, match="outside"):
        ex.focus_at(500, 0)
    with pytest.raises(ValueError, match="nothing"):
        ex.focus_at(48, 0)                # the sky
    assert ex.wait(WAIT)
    assert ex.shown["settings"]["focus_distance"] == pytest.approx(z)


def test_close_stops_the_worker(explorer):
    ex = explorer(_dof(160, 90), spp=4096)
    time.sleep(0.3)
    t0 = time.monotonic()
    ex.close()
    assert not ex._thread.is_alive() and time.monotonic() - t0 < 5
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
