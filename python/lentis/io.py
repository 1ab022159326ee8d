"""Image file input/output through OpenImageIO.

``OpenImageIO`` is imported lazily inside the functions, so ``import lentis``
stays cheap and works without it until an image is actually read or written.

Arrays are always ``(H, W, C)`` with row 0 at the *top* of the image and
column 0 at the *left*, matching OpenImageIO's scanline order.

Supported extensions (case-insensitive) and what gets stored:

=================  =========================================================
``.exr``           float32 (default) or half (``half=True``); any values,
                   including > 1, negative, NaN and inf.
``.hdr``           Radiance RGBE (shared 8-bit exponent, ~1 % precision
                   relative to the brightest channel of each pixel). RGB
                   only: 1-channel images are replicated to grey RGB,
                   4-channel images are refused. Negative values are
                   clipped to 0; NaN/inf are refused.
``.png``           8-bit (default) or 16-bit (``bits=16``) integers.
``.tif, .tiff``    float32 for float input (unless ``bits`` is given),
                   8 / 16-bit integers for integer input or ``bits=8|16``.
``.jpg, .jpeg``    8-bit; an alpha channel is dropped by the JPEG writer.
=================  =========================================================

Alpha is stored and returned verbatim: this module never premultiplies or
un-premultiplies. Note that PNG defines *straight* (unassociated) alpha, so
colour written to PNG should not be premultiplied; EXR conventionally holds
premultiplied colour.
"""

from __future__ import annotations

import errno
import os
from typing import Any, Optional, Union

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from .tonemap import quantise

__all__ = ["read_image", "write_image", "png_bytes", "EXTENSIONS"]

PathLike = Union[str, "os.PathLike[str]"]

#: Extensions accepted by :func:`write_image`.
EXTENSIONS = (".exr", ".hdr", ".png", ".tif", ".tiff", ".jpg", ".jpeg")

_FLOAT_FORMATS = (".exr", ".hdr")
_INT_ONLY_FORMATS = (".png", ".jpg", ".jpeg")


def _oiio() -> Any:
    import OpenImageIO as oiio  # lazy: heavy native module

    return oiio


def _check_image(image: ArrayLike) -> np.ndarray:
    """Validate ``image`` and return it as a 3-D ``(H, W, C)`` array."""
    arr = np.asarray(image)
    if not (np.issubdtype(arr.dtype, np.floating) or arr.dtype in (np.uint8, np.uint16)):
        raise ValueError(
            f"image must be a float, uint8 or uint16 array, got dtype {arr.dtype}"
        )
    if arr.ndim == 2:
        arr = arr[:, :, np.newaxis]
    if arr.ndim != 3 or arr.shape[2] not in (1, 3, 4):
        raise ValueError(
            f"image must have shape (H, W) or (H, W, C) with C in (1, 3, 4), "
            f"got shape {np.shape(image)}"
        )
    if arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"image must have H >= 1 and W >= 1, got shape {arr.shape}")
    return arr


def _count_nonfinite(arr: np.ndarray) -> int:
    if not np.issubdtype(arr.dtype, np.floating):
        return 0
    return int(np.count_nonzero(~np.isfinite(arr).all(axis=2)))


def _as_float(arr: np.ndarray) -> np.ndarray:
    """Integer images are normalised to [0, 1]; float images are kept."""
    if arr.dtype == np.uint8:
        return arr / 255.0
    if arr.dtype == np.uint16:
        return arr / 65535.0
    return arr


#: How the passes of :func:`lentis.render_with_aovs` are named as EXR channels.
LAYER_CHANNELS = {"albedo": ("albedo.R", "albedo.G", "albedo.B"), "normal": ("N.X", "N.Y", "N.Z"),
                  "feature_normal": ("feature_normal.X", "feature_normal.Y", "feature_normal.Z"),
                  "depth": ("Z",), "object": ("object",)}
_INT_LAYERS = ("object",)


def _layer_channels(name: str, n: int) -> tuple[str, ...]:
    if name in LAYER_CHANNELS and len(LAYER_CHANNELS[name]) == n:
        return LAYER_CHANNELS[name]
    if n == 1:
        return (name,)
    if n == 3:
        return tuple(f"{name}.{c}" for c in "RGB")
    raise ValueError(f"layers[{name!r}] must have shape (H, W) or (H, W, 3), got {n} channels")


def _with_layers(arr: np.ndarray, layers: dict) -> tuple[np.ndarray, list[str]]:
    """The image and its layers as one float32 (H, W, C) array, and the C channel names."""
    names = list(("R", "G", "B", "A")[:arr.shape[2]] if arr.shape[2] > 1 else ("Y",))
    planes = [_as_float(arr).astype(np.float32)]
    for name, layer in layers.items():
        a = np.asarray(layer)
        if a.ndim == 2:
            a = a[:, :, None]
        if a.ndim != 3 or a.shape[:2] != arr.shape[:2]:
            raise ValueError(f"layers[{name!r}] must have the image's size {arr.shape[:2]}, got {np.shape(layer)}")
        names += _layer_channels(str(name), a.shape[2])
        planes.append(a.astype(np.float32))
    if len(set(names)) != len(names):
        raise ValueError(f"layers give duplicate channel names: {names}")
    return np.concatenate(planes, axis=2), names


def _attribute(key: str, value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (int, np.integer)):
        if not -(1 << 31) <= int(value) < (1 << 31):
            return str(int(value))  # EXR int attributes are 32-bit
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return value
    raise ValueError(f"metadata[{key!r}] must be a str, int or float, got {type(value).__name__}")


def write_image(
    path: PathLike,
    image: ArrayLike,
    *,
    bits: Optional[int] = None,
    half: bool = False,
    layers: Optional[dict] = None,
    metadata: Optional[dict] = None,
) -> None:
    """Write an image; the file format is chosen by the extension of ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its extension selects the format (see the module
        docstring): ``.exr``, ``.hdr``, ``.png``, ``.tif``/``.tiff`` or
        ``.jpg``/``.jpeg``. The parent directory must already exist.
    image : array_like, shape (H, W) or (H, W, C) with C in (1, 3, 4)
        Float (any precision), uint8 or uint16 pixels, row 0 at the top.
        ``(H, W)`` is written as one channel. Integer input written to a float
        format is normalised to [0, 1] (divided by 255 or 65535).
    bits : {None, 8, 16}, optional
        Integer bit depth for ``.png`` and ``.tif``/``.tiff`` (``.jpg`` only
        accepts 8). ``None`` means 16 for uint16 input and 8 otherwise for
        PNG/JPEG; for TIFF it keeps integer input as is and writes float
        input as float. Float values are **clipped to [0, 1]** and then
        rounded to the nearest code (``np.round(v * 255)`` resp. 65535), so
        writing an un-tonemapped HDR image to PNG saturates everything above
        1. Must be ``None`` for ``.exr`` and ``.hdr``.
    half : bool, default False
        Store 16-bit half floats instead of float32 (``.exr`` only; OIIO's
        TIFF writer would silently store float32 anyway). Values are rounded with numpy's float16 conversion;
        magnitudes above 65504 become inf.
    layers : dict, optional
        ``.exr`` only: extra named layers after the image's R, G, B (, A)
        channels, such as the passes of :func:`lentis.render_with_aovs`:
        ``albedo`` as ``albedo.R/G/B``, ``normal`` as ``N.X/Y/Z``,
        ``feature_normal`` as ``feature_normal.X/Y/Z``, ``depth`` as ``Z``,
        ``object`` as ``object`` (ids stored as floats, exact below 2^24);
        any other (H, W) array as one channel of its name and (H, W, 3) as
        ``NAME.R/G/B``. Stored as float32 (half with ``half=True``).
    metadata : dict, optional
        ``.exr`` only: str, int or float values stored as ``lentis:KEY``
        header attributes (:attr:`lentis.RenderResult.metadata`).

    Raises
    ------
    ValueError
        ``path`` has an unsupported extension; ``image`` has a bad shape or
        dtype, or contains NaN/inf while the target is an integer format or
        ``.hdr``, or has 4 channels for ``.hdr``; ``bits`` or ``half`` is
        not valid for the format.
    FileNotFoundError
        The parent directory of ``path`` does not exist (an ``OSError``).
    OSError
        OpenImageIO failed to create, open, write or close the file; the
        message contains OpenImageIO's error text.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in EXTENSIONS:
        raise ValueError(
            f"path {path!r} has unsupported extension {ext!r}; "
            f"expected one of {', '.join(EXTENSIONS)}"
        )
    arr = _check_image(image)
    if not isinstance(half, (bool, np.bool_)):
        raise ValueError(f"half must be a bool, got {half!r}")
    if bits is not None and (isinstance(bits, bool) or bits not in (8, 16)):
        raise ValueError(f"bits must be None, 8 or 16, got {bits!r}")
    out_bits = _stored_bits(ext, arr, bits)
    # (OIIO 3.2's TIFF writer silently promotes half to float, so half is
    # EXR-only.)
    if half and ext != ".exr":
        raise ValueError(f"half=True is only valid for .exr files, not {ext}")
    if (layers or metadata) and ext != ".exr":
        raise ValueError(f"layers and metadata are only written to .exr files, not {ext}")
    oiio = _oiio()
    names: list[str] = []
    if layers:
        arr, names = _with_layers(arr, layers)
    if out_bits is not None:
        _refuse_nonfinite(arr, f"cannot write them to {out_bits}-bit {ext}")
        pixels = quantise(arr, out_bits)
        typedesc = oiio.UINT8 if out_bits == 8 else oiio.UINT16
    else:
        pixels = _float_pixels(arr, ext, half)
        typedesc = oiio.HALF if half else oiio.FLOAT
    # Always hand OIIO a C-contiguous 3-D array: a 2-D array is interpreted
    # differently by ImageOutput.write_image (it came out transposed).
    # C-contiguous AND aligned: OIIO rejects unaligned buffers (as dask's
    # zero-copy deserialisation produces) as "wrong size"
    pixels = np.require(pixels, requirements=("C", "A"))
    parent = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(parent):
        raise FileNotFoundError(
            errno.ENOENT,
            f"cannot write image: directory {parent!r} does not exist",
            path,
        )
    _write_oiio(oiio, path, ext, pixels, typedesc, names, metadata or {})


def _stored_bits(ext: str, arr: np.ndarray, bits: Optional[int]) -> Optional[int]:
    """The integer bit depth stored for ``ext`` (None: float storage)."""
    if ext in _FLOAT_FORMATS:
        if bits is not None:
            raise ValueError(f"bits must be None for {ext} files (float storage), got {bits!r}")
        return None
    if ext in _INT_ONLY_FORMATS:
        out_bits = bits if bits is not None else (16 if arr.dtype == np.uint16 and ext == ".png" else 8)
        if ext in (".jpg", ".jpeg") and out_bits != 8:
            raise ValueError(f"bits must be 8 for JPEG files, got {bits!r}")
        return out_bits
    # tiff: integer input keeps its depth, float input is stored as float
    if bits is not None:
        return bits
    return {np.dtype(np.uint8): 8, np.dtype(np.uint16): 16}.get(arr.dtype)


def _refuse_nonfinite(arr: np.ndarray, why: str) -> None:
    n_bad = _count_nonfinite(arr)
    if n_bad:
        raise ValueError(f"image contains {n_bad} non-finite pixel(s) (NaN or inf); {why}")


def _float_pixels(arr: np.ndarray, ext: str, half: bool) -> np.ndarray:
    """The pixels of a float file: float32, or float16 with ``half``; RGB >= 0 for Radiance .hdr."""
    pixels = _as_float(arr)
    if ext == ".hdr":
        _refuse_nonfinite(pixels, "Radiance .hdr cannot store them")
        # The Radiance writer only handles RGB (other channel counts
        # crash OpenImageIO 3.2 with a segfault), and RGBE has no sign.
        if pixels.shape[2] == 4:
            raise ValueError(
                "image has 4 channels but Radiance .hdr stores RGB only; "
                "pass image[..., :3] or use .exr"
            )
        if pixels.shape[2] == 1:
            pixels = np.repeat(pixels, 3, axis=2)
        pixels = np.maximum(pixels, 0.0)
    if half:
        with np.errstate(over="ignore"):
            return pixels.astype(np.float16)
    return pixels.astype(np.float32, copy=False)


def _write_oiio(oiio: Any, path: str, ext: str, pixels: np.ndarray, typedesc: Any, names: list[str],
                metadata: dict) -> None:
    """Write prepared (H, W, C) pixels with OpenImageIO; OSError with its message on failure."""
    height, width, nchannels = pixels.shape
    out = oiio.ImageOutput.create(path)
    if out is None:
        raise OSError(f"cannot create an image writer for {path!r}: {oiio.geterror()}")
    spec = oiio.ImageSpec(width, height, nchannels, typedesc)
    if names:
        spec.channelnames = tuple(names)
    for key, value in metadata.items():
        spec.attribute(f"lentis:{key}", _attribute(key, value))
    if ext == ".png":
        # PNG alpha is straight (unassociated) by definition. Without this
        # hint OIIO assumes premultiplied input and divides colour by alpha
        # on write; with it, the pixels are stored verbatim.
        spec.attribute("oiio:UnassociatedAlpha", 1)
    if not out.open(path, spec):
        raise OSError(f"cannot open {path!r} for writing: {out.geterror() or oiio.geterror()}")
    try:
        ok = out.write_image(pixels)
        err = "" if ok else (out.geterror() or oiio.geterror())
    finally:
        closed = out.close()
    if not ok:
        raise OSError(f"failed to write pixels to {path!r}: {err}")
    if not closed:
        raise OSError(f"failed to close {path!r}: {out.geterror() or oiio.geterror()}")


def png_bytes(ldr: Any) -> bytes:
    """Encode a display image (float in [0, 1], uint8 or uint16; (H, W) or (H, W, C)) as PNG bytes.

    Uses OpenImageIO through :func:`write_image`, via a temporary file (its
    Python binding has no in-memory output; the file costs a few
    milliseconds for notebook-sized images).
    """
    import tempfile
    fd, path = tempfile.mkstemp(suffix=".png", prefix="lentis-")
    os.close(fd)
    try:
        write_image(path, ldr)
        with open(path, "rb") as f:
            return f.read()
    finally:
        try:
            os.unlink(path)
        except OSError:
            pass


def _check_header(path: str, spec: Any) -> None:
    """Refuse, from the header alone, an image too large to decode (a PNG can
    declare 30000 x 30000 in a few bytes)."""
    from ._validate import SceneFileError, limits
    n = int(spec.width) * int(spec.height)
    if n > limits.image_pixels or spec.width < 1 or spec.height < 1:
        raise SceneFileError(f"{path}: the header declares {spec.width} x {spec.height} pixels; at most "
                             f"{limits.image_pixels} are read (lentis.limits.image_pixels, "
                             "LENTIS_LIMIT_IMAGE_PIXELS)")


def read_image(path: PathLike, *, dtype: DTypeLike = np.float32, layers: bool = False) -> Any:
    """Read an image file into a float array of stored values.

    Parameters
    ----------
    path : str or os.PathLike
        Any file OpenImageIO can read.
    dtype : floating dtype, default numpy.float32
        dtype of the returned array (``float16``, ``float32`` or ``float64``).
    layers : bool, default False
        Return ``(image, layers, metadata)``: the image's own channels (R,
        G, B, A, or Y) as below; the other channels grouped into layers by
        the names :func:`write_image` gives them (``N.X`` -> ``normal``,
        ``Z`` -> ``depth``, ``albedo.R`` -> ``albedo``, ``object`` as int32,
        ...); and the ``lentis:*`` header attributes without the prefix.

    Returns
    -------
    numpy.ndarray, shape (H, W, C)
        Always 3-D, row 0 at the top; one-channel images come back as
        ``(H, W, 1)``. Values are what OpenImageIO gives for a float read of
        the stored data: float files as stored, unsigned integer files
        normalised to [0, 1] (an 8-bit PNG value ``k`` reads as ``k / 255``,
        computed by OIIO as ``k * (1/255)``, which may differ from numpy's
        ``k / 255`` by one float32 ulp). sRGB-encoded files (PNG, JPEG) are
        **not** linearised, and alpha is not premultiplied (files with
        straight alpha, such as PNG, come back as stored). Only the first subimage / highest-resolution
        MIP level is read; for EXR this is the data window.

    Raises
    ------
    FileNotFoundError
        ``path`` does not exist.
    IsADirectoryError
        ``path`` is a directory.
    OSError
        OpenImageIO cannot open or decode the file (message includes its
        error text), or the image is a volume (depth > 1).
    ValueError
        ``dtype`` is not a floating dtype, or (:class:`lentis.SceneFileError`)
        the header declares more than ``lentis.limits.image_pixels`` pixels;
        this is checked before any pixel is decoded.

    """
    path = os.fspath(path)
    out_dtype = np.dtype(dtype)
    if out_dtype.kind != "f":
        raise ValueError(f"dtype must be a floating dtype, got {out_dtype}")
    if not os.path.exists(path):
        raise FileNotFoundError(errno.ENOENT, "no such image file", path)
    if os.path.isdir(path):
        raise IsADirectoryError(errno.EISDIR, "is a directory, not an image file", path)

    oiio = _oiio()
    # Ask readers not to premultiply unassociated-alpha files (PNG, some
    # TIFFs): OIIO does so by default, which would not be "as stored".
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    inp = oiio.ImageInput.open(path, config)
    if inp is None:
        raise OSError(f"cannot open image {path!r}: {oiio.geterror()}")
    try:
        spec = inp.spec()
        if spec.depth > 1:
            raise OSError(f"cannot read {path!r}: volume images (depth {spec.depth}) are not supported")
        _check_header(path, spec)
        pixels = inp.read_image(format=oiio.FLOAT)
        if pixels is None:
            raise OSError(f"cannot read pixels of {path!r}: {inp.geterror() or oiio.geterror()}")
    finally:
        inp.close()
    pixels = np.asarray(pixels).reshape(spec.height, spec.width, spec.nchannels)
    if not layers:
        return pixels.astype(out_dtype, copy=False)
    meta = {a.name[len("lentis:"):]: a.value for a in spec.extra_attribs if a.name.startswith("lentis:")}
    image, found = _split_layers(pixels, list(spec.channelnames))
    return image.astype(out_dtype, copy=False), {
        k: (a.astype(np.int32) if k in _INT_LAYERS else a.astype(out_dtype, copy=False)) for k, a in found.items()}, meta


def _split_layers(pixels: np.ndarray, names: list[str]) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The inverse of :func:`_with_layers`, from the channel names."""
    own = [i for i, n in enumerate(names) if n in ("R", "G", "B", "A", "Y")]
    known = {chans: layer for layer, chans in LAYER_CHANNELS.items()}
    groups: dict[str, list[int]] = {}
    for i, n in enumerate(names):
        if i in own:
            continue
        layer = next((lay for chans, lay in known.items() if n in chans), n.rsplit(".", 1)[0])
        groups.setdefault(layer, []).append(i)
    out = {}
    for layer, idx in groups.items():
        if layer in LAYER_CHANNELS:
            idx = sorted(idx, key=lambda i: LAYER_CHANNELS[layer].index(names[i]))
        else:
            idx = sorted(idx, key=lambda i: "RGBXYZ".find(names[i].rsplit(".", 1)[-1]))
        a = pixels[:, :, idx]
        out[layer] = a[:, :, 0] if len(idx) == 1 else a
    return pixels[:, :, own], out
