"""Tests for lentis.io (OpenImageIO-backed image files)."""

import numpy as np
import pytest

oiio = pytest.importorskip("OpenImageIO")

from lentis.io import read_image, write_image  # noqa: E402


def _spec(path):
    inp = oiio.ImageInput.open(str(path))
    assert inp is not None, oiio.geterror()
    try:
        return inp.spec()
    finally:
        inp.close()


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


# --------------------------------------------------------------------------
# float formats
# --------------------------------------------------------------------------

def test_exr_float_roundtrip_exact(tmp_path, rng):
    img = (rng.random((5, 7, 3)) * 20 - 2).astype(np.float32)  # > 1 and < 0
    img[0, 0] = [np.inf, np.nan, 1e30]
    path = tmp_path / "a.exr"
    write_image(path, img)
    back = read_image(path)
    assert back.dtype == np.float32 and back.shape == (5, 7, 3)
    np.testing.assert_array_equal(back, img)  # treats NaN == NaN
    assert _spec(path).format == oiio.FLOAT


def test_exr_half_roundtrip(tmp_path, rng):
    img = (rng.random((5, 7, 3)) * 50 + 1e-2).astype(np.float32)
    path = tmp_path / "h.exr"
    write_image(str(path), img, half=True)
    back = read_image(path)
    assert _spec(path).format == oiio.HALF
    np.testing.assert_allclose(back, img, rtol=1e-3, atol=0)
    assert not np.array_equal(back, img)  # it really was quantised...
    np.testing.assert_array_equal(back, img.astype(np.float16).astype(np.float32))


def test_hdr_roundtrip_rgbe_precision(tmp_path, rng):
    # RGBE shares one 8-bit-mantissa exponent per pixel: the error is bounded
    # relative to the brightest channel of the pixel (<= peak / 128) ...
    base = 10.0 ** rng.uniform(-3, 3, size=(5, 7, 1))
    img = (base * rng.uniform(0.1, 1.0, size=(5, 7, 3))).astype(np.float32)
    path = tmp_path / "r.hdr"
    write_image(path, img)
    back = read_image(path)
    assert back.shape == (5, 7, 3) and back.dtype == np.float32
    peak = img.max(axis=2, keepdims=True)
    assert np.all(np.abs(back - img) <= peak / 128)
    assert not np.array_equal(back, img)
    # ... so near-grey pixels round-trip to ~1 % relative precision
    grey = (base * rng.uniform(0.9, 1.0, size=(5, 7, 3))).astype(np.float32)
    write_image(path, grey)
    np.testing.assert_allclose(read_image(path), grey, rtol=1e-2, atol=0)


def test_hdr_channel_rules(tmp_path):
    grey = np.array([[0.5, 2.0, 8.0]], np.float32)  # (H, W) -> grey RGB
    write_image(tmp_path / "g.hdr", grey)
    back = read_image(tmp_path / "g.hdr")
    assert back.shape == (1, 3, 3)
    np.testing.assert_allclose(back, np.repeat(grey[..., None], 3, axis=2), rtol=1e-2)
    # negative values are clipped (RGBE has no sign bit)
    write_image(tmp_path / "n.hdr", np.array([[[-1.0, 0.5, 2.0]]], np.float32))
    np.testing.assert_allclose(read_image(tmp_path / "n.hdr")[0, 0], [0, 0.5, 2.0], rtol=1e-2)
    # RGBA and non-finite values are refused (they would crash / corrupt)
    with pytest.raises(ValueError, match="image.*4 channels"):
        write_image(tmp_path / "a.hdr", np.ones((2, 2, 4), np.float32))
    with pytest.raises(ValueError, match="image.*non-finite"):
        write_image(tmp_path / "i.hdr", np.array([[[np.inf, 0, 0]]], np.float32))
    assert not (tmp_path / "a.hdr").exists() and not (tmp_path / "i.hdr").exists()


# --------------------------------------------------------------------------
# integer formats
# --------------------------------------------------------------------------

def test_png8_roundtrip(tmp_path, rng):
    q = rng.integers(0, 256, size=(5, 7, 3)).astype(np.uint8)
    q[0, 0] = [0, 128, 255]
    path = tmp_path / "a.png"
    write_image(path, q / 255.0)  # float input, already on the 8-bit grid
    assert _spec(path).format == oiio.UINT8
    back = read_image(path)
    assert back.dtype == np.float32 and back.shape == (5, 7, 3)
    # OIIO converts with k * (1/255): at most one float32 ulp from k / 255
    np.testing.assert_allclose(back, q / 255.0, rtol=0, atol=1e-7)
    np.testing.assert_array_equal(np.round(back * 255).astype(np.uint8), q)
    # uint8 input gives the identical file content
    write_image(tmp_path / "b.png", q)
    np.testing.assert_array_equal(read_image(tmp_path / "b.png"), back)


def test_png16_roundtrip(tmp_path, rng):
    q = rng.integers(0, 65536, size=(5, 7, 4)).astype(np.uint16)
    q[0, 0] = [0, 1, 32768, 65535]
    path = tmp_path / "a.png"
    write_image(path, q / 65535.0, bits=16)
    assert _spec(path).format == oiio.UINT16
    back = read_image(path)
    assert back.shape == (5, 7, 4)
    np.testing.assert_allclose(back, q / 65535.0, rtol=0, atol=1e-7)
    np.testing.assert_array_equal(np.round(back * 65535).astype(np.uint16), q)
    # uint16 input defaults to 16 bits
    write_image(tmp_path / "b.png", q)
    assert _spec(tmp_path / "b.png").format == oiio.UINT16
    np.testing.assert_array_equal(read_image(tmp_path / "b.png"), back)


def test_png_quantises_with_rounding_and_clips(tmp_path):
    img = np.array([[[0.5, 1.0 / 510.0 + 1e-6, 0.2], [2.0, -1.0, 1.0]]], np.float64)
    write_image(tmp_path / "c.png", img)
    codes = np.round(read_image(tmp_path / "c.png") * 255).astype(int)
    assert codes.tolist() == [[[128, 1, 51], [255, 0, 255]]]


def test_png_nan_rejected(tmp_path):
    img = np.full((2, 3, 3), 0.5, np.float32)
    img[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="image contains 1 non-finite"):
        write_image(tmp_path / "n.png", img)
    assert not (tmp_path / "n.png").exists()
    with pytest.raises(ValueError, match="image"):
        write_image(tmp_path / "n.png", np.full((2, 2, 3), np.inf), bits=16)


# --------------------------------------------------------------------------
# layout: shapes and orientation
# --------------------------------------------------------------------------

@pytest.mark.parametrize("ext", [".exr", ".png", ".tif"])
def test_2d_image_reads_back_as_single_channel(tmp_path, ext):
    # non-square with distinct values so a transpose would be caught
    img = (np.arange(4 * 6, dtype=np.float32).reshape(4, 6) / 23.0).astype(np.float32)
    path = tmp_path / f"m{ext}"
    write_image(path, img)
    back = read_image(path)
    assert back.shape == (4, 6, 1)
    atol = 0 if ext != ".png" else 0.5 / 255
    np.testing.assert_allclose(back[..., 0], img, atol=atol, rtol=0)


@pytest.mark.parametrize("ext", [".exr", ".png", ".hdr", ".tif", ".jpg"])
def test_orientation_row0_is_top(tmp_path, ext):
    h, w = 16, 24
    img = np.zeros((h, w, 3), np.float32)
    # 8x8 blocks (JPEG's DCT block size) so the lossy format keeps them clean
    img[:8, :8] = [1, 0, 0]            # top-left red
    img[h - 8:, w - 8:] = [0, 0, 1]    # bottom-right blue
    path = tmp_path / f"o{ext}"
    write_image(path, img)
    spec = _spec(path)
    assert (spec.width, spec.height) == (w, h)
    back = read_image(path)
    assert back.shape == (h, w, 3)
    tol = 0.1 if ext == ".jpg" else 1e-6
    np.testing.assert_allclose(back[0, 0], [1, 0, 0], atol=tol)
    np.testing.assert_allclose(back[h - 1, w - 1], [0, 0, 1], atol=tol)
    np.testing.assert_allclose(back[0, w - 1], [0, 0, 0], atol=tol)
    np.testing.assert_allclose(back[h - 1, 0], [0, 0, 0], atol=tol)


@pytest.mark.parametrize("ext, bits", [(".png", 8), (".png", 16), (".tif", 16), (".exr", None)])
def test_alpha_stored_verbatim(tmp_path, ext, bits):
    # OIIO would (un)premultiply straight-alpha formats by default; colour
    # brighter than alpha must survive unchanged
    img = np.array([[[0.8, 0.4, 0.2, 0.2], [0.6, 0.6, 0.6, 0.0], [1.0, 0.0, 0.0, 1.0]]])
    path = tmp_path / f"alpha{ext}"
    write_image(path, img, bits=bits)
    atol = {8: 0.5 / 255, 16: 0.5 / 65535, None: 1e-7}[bits]
    np.testing.assert_allclose(read_image(path), img, atol=atol, rtol=0)


def test_read_dtype_float64(tmp_path):
    img = np.array([[[0.25, 0.5, 4.0]]], np.float32)
    write_image(tmp_path / "d.exr", img)
    back = read_image(tmp_path / "d.exr", dtype=np.float64)
    assert back.dtype == np.float64
    np.testing.assert_array_equal(back, img)
    with pytest.raises(ValueError, match="dtype"):
        read_image(tmp_path / "d.exr", dtype=np.uint8)


# --------------------------------------------------------------------------
# errors
# --------------------------------------------------------------------------

def test_read_missing_file(tmp_path):
    missing = tmp_path / "nope.exr"
    with pytest.raises(FileNotFoundError, match="nope.exr"):
        read_image(missing)


def test_read_corrupt_file(tmp_path):
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"this is not a png")
    with pytest.raises(OSError, match="bad.png") as info:
        read_image(bad)
    assert not isinstance(info.value, FileNotFoundError)


def test_unknown_extension(tmp_path):
    with pytest.raises(ValueError, match="path"):
        write_image(tmp_path / "x.bmpx", np.zeros((2, 2, 3), np.float32))
    with pytest.raises(ValueError, match="path"):
        write_image(tmp_path / "noext", np.zeros((2, 2, 3), np.float32))


def test_missing_directory(tmp_path):
    target = tmp_path / "no" / "such" / "dir" / "x.png"
    with pytest.raises(OSError, match="does not exist"):
        write_image(target, np.zeros((2, 2, 3), np.float32))


@pytest.mark.parametrize("shape", [(2, 2, 2), (2, 2, 5), (3,), (1, 2, 2, 3), (0, 2, 3), (2, 0)])
def test_bad_image_shape(tmp_path, shape):
    with pytest.raises(ValueError, match="image"):
        write_image(tmp_path / "s.exr", np.zeros(shape, np.float32))


def test_bad_bits_and_half(tmp_path):
    img = np.zeros((2, 2, 3), np.float32)
    with pytest.raises(ValueError, match="bits"):
        write_image(tmp_path / "b.png", img, bits=12)
    with pytest.raises(ValueError, match="bits"):
        write_image(tmp_path / "b.exr", img, bits=16)
    with pytest.raises(ValueError, match="bits"):
        write_image(tmp_path / "b.jpg", img, bits=16)
    with pytest.raises(ValueError, match="half"):
        write_image(tmp_path / "b.png", img, half=True)
    with pytest.raises(ValueError, match="half"):
        write_image(tmp_path / "b.tif", img, half=True)
    with pytest.raises(ValueError, match="image"):
        write_image(tmp_path / "b.png", np.zeros((2, 2, 3), np.int32))


def test_exr_layers_and_metadata_round_trip(tmp_path):
    import lentis as lt
    rng = np.random.default_rng(3)
    img = rng.random((6, 5, 3), dtype=np.float32)
    layers = {"albedo": rng.random((6, 5, 3), dtype=np.float32),
              "normal": rng.uniform(-1, 1, (6, 5, 3)).astype(np.float32),
              "depth": np.where(rng.random((6, 5)) < 0.3, np.inf, 4.0).astype(np.float32),
              "object": rng.integers(-1, 7, (6, 5)).astype(np.int32),
              "mask": rng.random((6, 5), dtype=np.float32)}
    meta = {"spp": 16, "seed": 2 ** 40, "sampler": "sobol", "focus_distance": 4.5, "scene_hash": "ab12"}
    path = tmp_path / "layers.exr"
    lt.write_image(path, img, layers=layers, metadata=meta)
    back, got, got_meta = lt.read_image(path, layers=True)
    assert np.array_equal(back, img) and set(got) == set(layers)
    for name, arr in layers.items():
        assert np.array_equal(got[name], arr) and got[name].dtype == arr.dtype, name
    assert got_meta == {**meta, "seed": str(2 ** 40)}      # EXR ints are 32-bit: a larger one as text
    assert read_image(path).shape == (6, 5, 3 + 3 + 3 + 1 + 1 + 1)   # all channels without layers=True
    with pytest.raises(ValueError, match=r"\.exr"):
        lt.write_image(tmp_path / "x.png", img, layers=layers)
    with pytest.raises(ValueError, match="size"):
        lt.write_image(path, img, layers={"albedo": np.zeros((2, 2, 3))})
    with pytest.raises(ValueError, match="metadata"):
        lt.write_image(path, img, metadata={"camera": [1, 2]})
