"""Tests for lentis.tonemap (pure numpy)."""

import math

import numpy as np
import pytest

from lentis.tonemap import auto_exposure, luminance, to_uint8, to_uint16, tonemap


def _uniform(value, h=3, w=4):
    return np.full((h, w, 3), value, dtype=np.float64)


# --------------------------------------------------------------------------
# luminance / auto exposure
# --------------------------------------------------------------------------

def test_luminance_rec709_weights():
    img = np.array([[[1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 2, 2]]], dtype=np.float32)
    lum = luminance(img)
    assert lum.shape == (1, 4)
    np.testing.assert_allclose(lum[0], [0.2126, 0.7152, 0.0722, 2.0], rtol=1e-12, atol=0)


def test_luminance_ignores_alpha():
    img = np.array([[[1, 0, 0, 0.25]]])
    assert luminance(img)[0, 0] == pytest.approx(0.2126, rel=1e-12)


def test_auto_exposure_known_image():
    img = np.array([[[1, 0, 0], [0, 1, 0]], [[0, 0, 4], [0, 0, 0]]], dtype=np.float64)
    lum = np.array([0.2126, 0.7152, 4 * 0.0722, 0.0])
    rms = math.sqrt(np.mean(lum**2))
    assert auto_exposure(img) == pytest.approx(-math.log(0.3) / rms, rel=1e-12)
    assert auto_exposure(img, midpoint=0.5) == pytest.approx(math.log(2) / rms, rel=1e-12)


def test_auto_exposure_black_image_is_one():
    assert auto_exposure(np.zeros((2, 3, 3))) == 1.0
    # and tonemapping a black image with auto exposure stays black
    out = tonemap(np.zeros((2, 3, 3)), exposure="auto")
    assert np.array_equal(out, np.zeros((2, 3, 3), np.float32))


@pytest.mark.parametrize("grey", [1e-3, 0.18, 1.0, 37.5])
@pytest.mark.parametrize("midpoint", [0.7, 0.5, 0.2])
def test_auto_exposure_uniform_grey_maps_to_midpoint(grey, midpoint):
    img = _uniform(grey)
    out = tonemap(img, exposure="auto", midpoint=midpoint, gamma=None, power=3, black=0.1)
    np.testing.assert_allclose(out, midpoint, atol=1e-6, rtol=0)
    # with the default sRGB encoding it lands on encode(midpoint)
    enc = tonemap(img, exposure="auto", midpoint=midpoint)
    ref = 1.055 * midpoint ** (1 / 2.4) - 0.055
    np.testing.assert_allclose(enc, ref, atol=1e-6, rtol=0)


# --------------------------------------------------------------------------
# exponential curve
# --------------------------------------------------------------------------

@pytest.mark.parametrize(
    "power, black",
    [(1.0, 0.0), (3.0, 0.0), (1.0, 0.5), (2.0, 0.2), (3.0, 0.1), (5.0, 1.0)],
)
@pytest.mark.parametrize("midpoint", [0.7, 0.5, 0.9])
def test_exponential_midpoint_property(power, black, midpoint):
    norm_exp = -math.log(1 - midpoint)
    out = tonemap(_uniform(norm_exp), exposure=1.0, gamma=None,
                  midpoint=midpoint, power=power, black=black)
    np.testing.assert_allclose(out, midpoint, atol=1e-6, rtol=0)
    # same value reached through the exposure instead of the pixel value
    out2 = tonemap(_uniform(1.0), exposure=norm_exp, gamma=None,
                   midpoint=midpoint, power=power, black=black)
    np.testing.assert_allclose(out2, midpoint, atol=1e-6, rtol=0)


def test_exponential_black_zero_is_one_minus_exp():
    x = np.linspace(0, 5, 11)
    img = np.stack([x, x, x], axis=-1)[None]
    for power in (1.0, 3.0):  # power ignored when black == 0
        out = tonemap(img, gamma=None, power=power, black=0.0)
        np.testing.assert_allclose(out[0, :, 1], 1 - np.exp(-x), atol=1e-7)


def test_exponential_tutorial_formula():
    # explicit evaluation of the tutorial's formula for power=3, black=0.1
    midpoint, power, black = 0.7, 3.0, 0.1
    n = -math.log(1 - midpoint)
    s = -(1 + black / n ** (power - 1))
    x = np.array([0.0, 0.05, 0.3, 1.0, 2.5, 10.0])
    expected = 1 - np.exp(s * x**power / (black + x ** (power - 1)))
    img = np.repeat(x[None, :, None], 3, axis=2)
    out = tonemap(img, gamma=None, midpoint=midpoint, power=power, black=black)
    np.testing.assert_allclose(out[0, :, 0], expected, atol=1e-7)
    # the toe is darker than the plain curve below the midpoint, brighter above
    plain = 1 - np.exp(-x)
    assert np.all(out[0, 1:3, 0] < plain[1:3])
    assert np.all(out[0, 4:, 0] > plain[4:] - 1e-7)


# --------------------------------------------------------------------------
# other curves / gamma
# --------------------------------------------------------------------------

def test_reinhard_and_linear_values():
    img = np.array([[[0.0, 1.0, 3.0], [0.25, 2.0, 9.0]]])
    r = tonemap(img, curve="reinhard", gamma=None)
    np.testing.assert_allclose(r, [[[0, 0.5, 0.75], [0.2, 2 / 3, 0.9]]], atol=1e-7)
    lin = tonemap(img, curve="linear", gamma=None, exposure=0.5)
    np.testing.assert_allclose(lin, [[[0, 0.5, 1.0], [0.125, 1.0, 1.0]]], atol=1e-7)


@pytest.mark.parametrize(
    "lin, enc, tol",
    [(0.0, 0.0, 0), (0.0031308, 0.04045, 1e-6), (0.5, 0.735357, 1e-5),
     (0.001, 0.01292, 1e-9), (1.0, 1.0, 1e-7)],
)
def test_srgb_known_values(lin, enc, tol):
    out = tonemap(_uniform(lin, 1, 1), curve="linear", gamma="srgb")
    assert abs(float(out[0, 0, 0]) - enc) <= tol


def test_power_gamma_and_no_gamma():
    img = _uniform(0.5, 1, 2)
    out = tonemap(img, curve="linear", gamma=2.2)
    np.testing.assert_allclose(out, 0.5 ** (1 / 2.2), atol=1e-7)
    for g in (None, 1.0):
        np.testing.assert_allclose(tonemap(img, curve="linear", gamma=g), 0.5, atol=0)


@pytest.mark.parametrize(
    "kwargs",
    [dict(curve="exponential"), dict(curve="exponential", power=3, black=0.1),
     dict(curve="exponential", power=8, black=2.0), dict(curve="reinhard"),
     dict(curve="linear"), dict(curve="linear", gamma=2.2)],
)
def test_monotonic_on_ramp(kwargs):
    x = np.linspace(0.0, 30.0, 2001)
    img = np.repeat(x[None, :, None], 3, axis=2)
    out = tonemap(img, **kwargs)[0, :, 0]
    assert np.all(np.diff(out) >= 0)
    assert out[0] == 0.0
    assert out[-1] > 0.98  # reinhard: 30/31 -> sRGB 0.986


@pytest.mark.parametrize("curve", ["exponential", "reinhard", "linear"])
def test_output_dtype_and_range(curve):
    rng = np.random.default_rng(1)
    img = rng.exponential(3.0, size=(6, 5, 3)) * np.array([1.0, 1e3, 1e-3])
    img[0, 0] = 1e300  # huge but finite: must not produce NaN via inf/inf
    for exposure in (1.0, "auto", 1e10):
        out = tonemap(img, exposure=exposure, curve=curve, power=3, black=0.1)
        assert out.dtype == np.float32
        assert out.shape == img.shape
        assert np.all(np.isfinite(out))
        assert out.min() >= 0.0 and out.max() <= 1.0
        if exposure != "auto":
            assert out[0, 0].tolist() == [1.0, 1.0, 1.0]
        else:  # the huge pixel dominates the RMS: it lands near the top
            assert out[0, 0].min() > 0.9


def test_auto_exposure_huge_values_do_not_overflow():
    img = np.full((2, 2, 3), 1e300)
    assert auto_exposure(img) == pytest.approx(-math.log(0.3) / 1e300, rel=1e-9)


def test_rgba_alpha_passthrough():
    rng = np.random.default_rng(2)
    rgb = rng.random((4, 3, 3)) * 5
    alpha = rng.random((4, 3, 1))
    out = tonemap(np.concatenate([rgb, alpha], axis=2), exposure="auto")
    assert out.shape == (4, 3, 4) and out.dtype == np.float32
    np.testing.assert_array_equal(out[..., 3:], alpha.astype(np.float32))
    np.testing.assert_array_equal(out[..., :3], tonemap(rgb, exposure="auto"))


def test_integer_input_accepted():
    out = tonemap(np.full((1, 1, 3), 2, dtype=np.uint8), curve="linear", gamma=None, exposure=0.25)
    assert out[0, 0].tolist() == [0.5, 0.5, 0.5]


# --------------------------------------------------------------------------
# quantisation
# --------------------------------------------------------------------------

def test_to_uint8_and_uint16():
    v = np.array([0.0, 0.5, 1.0, 1.2, -0.1, 0.2])
    u8 = to_uint8(v)
    assert u8.dtype == np.uint8
    assert u8.tolist() == [0, 128, 255, 255, 0, 51]
    u16 = to_uint16(v)
    assert u16.dtype == np.uint16
    assert u16.tolist() == [0, 32768, 65535, 65535, 0, 13107]
    with pytest.raises(ValueError, match="img"):
        to_uint8(np.array([np.nan]))


# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------

def test_nan_input_reports_pixel_count():
    img = _uniform(0.5)
    img[0, 1, 0] = np.nan
    img[2, 2, :] = np.nan
    img[1, 3, 2] = np.inf
    with pytest.raises(ValueError, match=r"hdr contains 3 non-finite pixel"):
        tonemap(img)
    with pytest.raises(ValueError, match="hdr"):
        auto_exposure(img)


def test_negative_input_rejected():
    img = _uniform(0.5)
    img[0, 0, 1] = -1e-3
    with pytest.raises(ValueError, match="hdr.*negative"):
        tonemap(img)


@pytest.mark.parametrize(
    "shape", [(4, 4), (4, 4, 2), (4, 4, 5), (12,), (1, 4, 4, 3), (0, 4, 3), (4, 0, 3), (0, 0, 4)]
)
def test_bad_shape_rejected(shape):
    with pytest.raises(ValueError, match="hdr"):
        tonemap(np.zeros(shape))


def test_bad_curve():
    with pytest.raises(ValueError, match="curve"):
        tonemap(_uniform(1.0), curve="filmic")
    with pytest.raises(ValueError, match="curve"):
        tonemap(_uniform(1.0), curve=None)


@pytest.mark.parametrize("gamma", ["rec709", "", 0, -2.2, float("nan"), float("inf"), [2.2]])
def test_bad_gamma(gamma):
    with pytest.raises(ValueError, match="gamma"):
        tonemap(_uniform(1.0), gamma=gamma)


@pytest.mark.parametrize("exposure", [0, -1, float("nan"), float("inf"), "bright", None, True])
def test_bad_exposure(exposure):
    with pytest.raises(ValueError, match="exposure"):
        tonemap(_uniform(1.0), exposure=exposure)


@pytest.mark.parametrize("midpoint", [0, 1, 0.0, 1.0, -0.5, 1.5, float("nan")])
def test_bad_midpoint(midpoint):
    with pytest.raises(ValueError, match="midpoint"):
        tonemap(_uniform(1.0), midpoint=midpoint)
    with pytest.raises(ValueError, match="midpoint"):
        auto_exposure(_uniform(1.0), midpoint=midpoint)


@pytest.mark.parametrize("name, value", [("power", 0.5), ("power", float("nan")),
                                         ("black", -0.1), ("black", float("inf"))])
def test_bad_power_black(name, value):
    with pytest.raises(ValueError, match=name):
        tonemap(_uniform(1.0), **{name: value})
