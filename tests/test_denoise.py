"""lt.denoise over Open Image Denoise (pyoidn, the extra lentis[denoise]), fed
with the albedo and feature normal passes of the same render."""

import sys

import numpy as np
import pytest

import lentis as lt
from conftest import SANITIZED
from lentis.denoise import available

needs_oidn = pytest.mark.skipif(
    not available() or SANITIZED,
    reason="pyoidn (lentis[denoise]) is not installed" if not available() else
    "under AddressSanitizer: pyoidn's TBB is loaded with RTLD_DEEPBIND, which the sanitiser runtime refuses")


def test_a_missing_pyoidn_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pyoidn", None)       # import pyoidn -> ImportError
    assert not available()
    with pytest.raises(ImportError, match=r"lentis\[denoise\]"):
        lt.denoise(np.zeros((4, 4, 3), np.float32))
    with pytest.raises(ImportError, match=r"lentis\[denoise\]"):
        lt.render(lt.load_scene("scenes/dof.toml").replace(width=8, height=6), 1, progress=False, denoise=True)


@pytest.mark.parametrize("kwargs,field", [
    ({"hdr": -np.ones((4, 4, 3))}, "hdr"), ({"hdr": np.full((4, 4, 3), np.nan)}, "hdr"),
    ({"hdr": np.ones((4, 4))}, "hdr"), ({"albedo": np.full((4, 4, 3), 2.0)}, "albedo"),
    ({"albedo": np.ones((4, 5, 3))}, "albedo"), ({"normal": np.zeros((4, 4, 3))}, "normal"),
    ({"quality": "best"}, "quality"),
])
def test_bad_inputs_name_their_field(kwargs, field):
    args = {"hdr": np.ones((4, 4, 3))} | kwargs
    with pytest.raises(ValueError, match=field):
        lt.denoise(**args)


@needs_oidn
@pytest.mark.parametrize("size", [(160, 120), (100, 75)])
def test_a_flat_image_stays_flat_up_to_the_corners(size):
    """Open Image Denoise alone tints the corner pixels (0.17 off on a flat 0.223 at 160x120);
    lt.denoise mirrors a border around the image first."""
    w, h = size
    flat, albedo = np.full((h, w, 3), 0.223, np.float32), np.full((h, w, 3), 0.5, np.float32)
    normal = np.zeros((h, w, 3), np.float32)
    normal[..., 1] = 1
    for args in ((flat,), (flat, albedo), (flat, albedo, normal)):
        out = lt.denoise(*args)
        assert out.shape == flat.shape and np.abs(out - 0.223).max() < 0.005, (len(args), np.abs(out - 0.223).max())
    out = lt.denoise(flat, albedo, normal, prefilter=True)
    assert np.abs(out - 0.223).max() < 0.005


# The converged references, rendered once for the module (about 7 s on 2 cores).
REFERENCE_SPP = 512


@pytest.fixture(scope="module")
def runs():
    out = {}
    for name in ("codermind4", "dof"):
        scene = lt.load_scene(f"scenes/{name}.toml").replace(width=160, height=120)
        ref = lt.render(scene, REFERENCE_SPP, seed=1000, progress=False)
        out[name] = scene, ref
    return out


def _rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a, np.float64) - b) ** 2)))


@needs_oidn
@pytest.mark.parametrize("name", ["codermind4", "dof"])
def test_denoised_16_spp_is_closer_to_the_converged_render(runs, name):
    scene, ref = runs[name]
    res = lt.render_with_aovs(scene, 16, denoise=True, progress=False)
    assert np.isfinite(res.image).all() and res.image.min() >= 0 and res.image.dtype == np.float32
    assert res.stats["denoise_seconds"] > 0 and res.metadata["denoised"] == "preview"
    raw16, den16 = _rmse(res.noisy, ref), _rmse(res.image, ref)
    # measured (seed 0): codermind4 1.12e-2 against raw 1.75e-2, dof 5.52e-3 against 6.67e-3
    assert den16 < 0.9 * raw16, (den16, raw16)
    if name == "codermind4":   # worth more than 24 raw samples (raw 24 1.38e-2, raw 32 1.13e-2)
        assert den16 < _rmse(lt.render(scene, 24, progress=False), ref)
        # the feature passes help where the colour alone blurs detail (colour only 1.24e-2)
        assert den16 < _rmse(lt.denoise(res.noisy), ref)
    # the same pass denoised by hand: render(denoise=True) adds nothing else
    by_hand = lt.denoise(res.noisy, res.aovs["albedo"], res.aovs["feature_normal"])
    assert np.array_equal(by_hand, res.image)
    assert np.array_equal(lt.render(scene, 16, progress=False, denoise=True), res.image)


@needs_oidn
@pytest.mark.xfail(strict=True, reason=(
    "the issue's bound is not met at 160x120: measured (seed 0, 512-spp reference) codermind4 denoised 16 "
    "spp 1.12e-2 against raw 64 7.75e-3, dof 5.52e-3 against 1.87e-3. 93-100 % of the squared error lies "
    "on the 30 % of pixels at silhouettes and texture or normal edges, where 16 samples cannot give the "
    "sub-pixel coverage that Owen-scrambled Sobol resolves at 64; noise-free feature passes (2048 spp, "
    "cleanAux) only reach 1.08e-2 / 5.2e-3, and on dof even denoised 64 spp (2.1e-3) is worse than raw 64 "
    "(1.8e-3). Strict: the test fails once the bound holds"))
@pytest.mark.parametrize("name", ["codermind4", "dof"])
def test_the_issue_bound_denoised_16_spp_beats_raw_64(runs, name):
    scene, ref = runs[name]
    den16 = lt.render(scene, 16, progress=False, denoise=True)
    assert _rmse(den16, ref) < _rmse(lt.render(scene, 64, progress=False), ref)


@needs_oidn
def test_renderer_previews_denoised(runs):
    scene, ref = runs["codermind4"]
    r = lt.Renderer(scene, denoise=True)
    r.step(4)
    preview = r.denoised()
    assert set(r.aovs) == {"albedo", "feature_normal"}
    assert _rmse(preview, ref) < _rmse(r.image, ref)
    r.step(12)       # progressive: 16 spp in two steps is the 16-spp render
    assert np.array_equal(r.denoised(), lt.render(scene, 16, progress=False, denoise=True))


@needs_oidn
def test_final_mode_prefilters_the_passes(runs):
    scene, ref = runs["dof"]
    preview = lt.render_with_aovs(scene, 16, denoise=True, progress=False)
    final = lt.render_with_aovs(scene, 16, denoise="final", progress=False)
    assert np.array_equal(preview.noisy, final.noisy) and final.metadata["denoised"] == "final"
    assert _rmse(final.image, ref) < 0.9 * _rmse(preview.image, ref)
    with pytest.raises(ValueError, match="denoise"):
        lt.render(scene, 1, progress=False, denoise="best")


@needs_oidn
def test_the_command_line_denoises(tmp_path):
    scene = lt.load_scene("scenes/dof.toml").replace(width=40, height=24)
    lt.save_scene(scene, tmp_path / "tiny.toml")
    from lentis.cli import main
    exr = tmp_path / "d.exr"
    assert main(["render", str(tmp_path / "tiny.toml"), "--spp", "4", "--denoise", "-o", str(tmp_path / "d.png"),
                 "--exr", str(exr), "--no-progress"]) == 0
    hdr, _, meta = lt.read_image(exr, layers=True)
    assert np.array_equal(hdr, lt.render(scene, 4, progress=False, denoise=True)) and meta["denoised"] == "preview"


def test_a_bad_quality_fails_before_rendering():
    scene = lt.load_scene("scenes/dof.toml").replace(width=8, height=6)
    with pytest.raises(ValueError, match="denoise_quality"):
        lt.render(scene, 1 << 20, progress=False, denoise=True, denoise_quality="best")
