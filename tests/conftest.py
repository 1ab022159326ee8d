"""Shared helpers: the repository root and an independent numpy model of the
camera of docs/conventions.md (frame, film mapping, ray-sphere solve), written from the
document and not from the kernel, so that the tests compare two derivations."""

import os
from pathlib import Path

import numpy as np
import pytest

import lentis as lt

REPO = Path(__file__).resolve().parent.parent

# tools/sanitize.sh runs the suite with AddressSanitizer preloaded: about 3x
# slower, and its redzones and shadow memory inflate what a process holds. The
# few tests that bound a time or a memory use scale or skip by this.
SANITIZED = "libasan" in os.environ.get("LD_PRELOAD", "")
TIME_SCALE = 5.0 if SANITIZED else 1.0
# No test asserts how fast lentis is: speed lives in benchmarks/. A test that
# guards against a hang (a quadratic parser, a read that never ends) waits at
# most LIVENESS seconds, a bound tens of times what the operation takes on any
# CPU lentis runs on, emulated ones included: it tells stuck from slow.
LIVENESS = 60.0 * TIME_SCALE


@pytest.fixture(autouse=True, scope="session")
def suite_precision():
    """The precision "auto" renders the suite's scenes in: LENTIS_PRECISION's
    when it is set (``LENTIS_PRECISION=float pytest`` runs the suite in float),
    else double, the reference whose numerics the analytic tests pin to
    1e-9..1e-12. The float kernel is tested where a test names it:
    tests/test_precision.py (the rule, float against double), the packet and
    instruction-set checks of tests/test_packet.py and tests/test_build.py
    in both precisions. Session-scoped, so that module-scoped fixtures (the
    reference images some tests compare against) render in it too, and set
    in the environment as well, so that the processes tests start (process
    pools, dask workers, the CLI) render in it like the test beside them."""
    if os.environ.get(lt._native.PRECISION_ENV_VAR, "auto").strip().lower() in ("", "auto"):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(lt._native, "AUTO_PRECISION", "double")
            mp.setenv(lt._native.PRECISION_ENV_VAR, "double")
            yield
    else:
        yield


# --------------------------------------------------------------------------
# float tolerances: the one place where a test learns how much looser an
# assert may be when its scene renders with the float kernel
# --------------------------------------------------------------------------

#: float's unit roundoff, half an ulp of 1 (cpp/real.hpp kUnitRoundoff; 2^-53 in double)
U_FLOAT = 2.0 ** -24
#: float's ray offset, relative to the hit's magnitude (cpp/math.hpp kOffsetRel; 2^-32 in double)
OFFSET_FLOAT = 2.0 ** -18

#: What an assert pinned to double's rounding may be off by in float, as a
#: fraction of the magnitude `scale` it is relative to (see :func:`tol`):
FLOAT_TOL = {
    # 8 u = 4.8e-7: a value the kernel forms in a chain of a few rounded
    # operations (k operations err by about k u, pbrt's gamma(k)): a hit
    # point (ray-sphere solve and re-projection, gamma(5)), a normalised
    # normal or direction, a refraction, a shaded colour, a float-rounded
    # parameter (ior, radius, colour: u each) taken up in one of those.
    # Relative to the largest value involved (the scene's magnitude for
    # coordinates); where the test's own formula amplifies rounding (a
    # texel coordinate scaled by the texture's width, noise at the octave's
    # frequency, pow(cos, shininess)), `scale` carries that factor.
    "rounding": 8 * U_FLOAT,
    # 4 offsets = 1.5e-5: a length the kernel measures between ray origins it
    # spawned off surfaces (a chord, a shadow segment): each origin is moved
    # 2^-18 of the hit's magnitude along the normal, so a segment between
    # two spawned points is off by up to two offsets, here with a margin of
    # two for the slant of the segment to the normals. Relative to the hits'
    # magnitude, which the scene's (:func:`magnitude`) bounds.
    "offset": 4 * OFFSET_FLOAT,
}


def rendered_in_float(scene):
    """Whether ``scene`` renders with the float kernel: lt.precision.resolve,
    which honours LENTIS_PRECISION (and suite_precision's double)."""
    return lt.precision.resolve(scene) == "float"


def magnitude(scene):
    """M, the largest coordinate a ray or hit point of ``scene`` carries (the
    scale rule's, lt.precision.scene_extent): what float rounds coordinates
    and offsets rays relative to."""
    return lt.precision.scene_extent(scene)[0]


def tol(double_tol, scene, kind="rounding", scale=1.0):
    """The tolerance of an assert on what ``scene`` renders: ``double_tol``
    (the reference's, unchanged) when it renders in double, else the larger
    of it and FLOAT_TOL[kind] * scale. Scenes that stay double (large extent /
    feature ratios, values beyond 2^60) keep the tight tolerance under
    LENTIS_PRECISION=float."""
    if not rendered_in_float(scene):
        return double_tol
    return max(double_tol, FLOAT_TOL[kind] * scale)


def as_rendered(x, scene):
    """``x`` as the kernel rendering ``scene`` holds it: rounded to float32
    (returned in float64) when it renders in float, else unchanged. For the
    exact comparisons float cannot reproduce: an ior reported back is
    float(1.33) = 1.3300000429, a direction passed in is rounded before the
    kernel looks it up. Scalars give a float, sequences a float64 array."""
    if not rendered_in_float(scene):
        return x
    r = np.asarray(x, dtype=np.float32).astype(np.float64)
    return float(r) if r.ndim == 0 else r


#: The precision of tests that query a blob's own numerics (its march, field
#: and normals, through intersect, intersect_many, field): double whatever
#: the suite's precision. Those compute in double in both kernels
#: (cpp/shapes/blob_model.hpp); a float module only rounds the query's ray
#: and its answer to float, and tests/test_precision.py compares those
#: float answers with the double ones.
BLOB_QUERIES = "double"

#: In float, scale invariance of an image holds to rounding, not bit for bit:
#: float rounds each ray at a scale-dependent place, so a path that grazes a
#: silhouette, or meets a roulette or total-reflection threshold within
#: rounding, can go the other way at another scale. Up to this fraction of
#: the pixels may then differ by up to FLIPPED_MAX (the difference of two
#: nearly equal paths, averaged over the pixel's samples); the rest keep the
#: double tolerance. Measured: 3-6 pixels of 2304 (0.26 %), up to 9e-5.
FLIPPED_FRACTION = 0.01
FLIPPED_MAX = 1e-3


def assert_image_close(img, ref, scene, atol):
    """Images equal within ``atol`` (double), or within it but for a few
    flipped paths (float: FLIPPED_FRACTION, FLIPPED_MAX)."""
    if not rendered_in_float(scene):
        np.testing.assert_allclose(img, ref, atol=atol, rtol=0)
        return
    diff = np.abs(np.asarray(img, np.float64) - np.asarray(ref, np.float64)).max(axis=-1)
    assert (diff > atol).mean() <= FLIPPED_FRACTION, (diff > atol).mean()
    assert diff.max() <= FLIPPED_MAX, diff.max()

def write_scene_file(tmp_path, text, name="s.toml"):
    """A scene file in tmp_path with this text (str) or these bytes."""
    p = tmp_path / name
    if isinstance(text, bytes):
        p.write_bytes(text)
    else:
        p.write_text(text)
    return p


@pytest.fixture
def repo_root():
    return REPO


@pytest.fixture
def codermind4():
    return lt.load_scene(REPO / "scenes" / "codermind4.toml")


def frame(position, look_at, up):
    """(fwd, right, up') of docs/conventions.md, float64."""
    fwd = np.subtract(look_at, position).astype(float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, up)
    right /= np.linalg.norm(right)
    return fwd, right, np.cross(right, fwd)


def film_dirs(cam, width, height, px, py):
    """Unit pinhole directions through film points (px, py) (arrays), (..., 3)."""
    fwd, right, up = frame(cam.position, cam.look_at, cam.up)
    t = np.tan(np.radians(cam.fov) / 2)
    px, py = np.asarray(px, float), np.asarray(py, float)
    sx = (2 * px / width - 1) * t
    sy = (1 - 2 * py / height) * t * (height / width)
    d = sx[..., None] * right + sy[..., None] * up + fwd
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def centre_dirs(scene):
    """Unit directions of every pixel-centre ray, (H, W, 3)."""
    j, i = np.mgrid[0:scene.height, 0:scene.width]
    return film_dirs(scene.camera, scene.width, scene.height, i + 0.5, j + 0.5)


def ray_sphere(o, d, c, r):
    """Smallest t > 0 of |o + t d - c| = r for unit d (arrays (..., 3)); inf on a miss."""
    oc = np.asarray(o, float) - np.asarray(c, float)
    b = np.sum(oc * d, axis=-1)
    cc = np.sum(oc * oc, axis=-1) - r * r
    disc = b * b - cc
    sq = np.sqrt(np.where(disc >= 0, disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t = np.where(t0 > 0, t0, np.where(t1 > 0, t1, np.inf))
    return np.where(disc >= 0, t, np.inf)


def latlong_lookup(img, d):
    """The lat-long lookup of docs/conventions.md for one unit direction d (float64)."""
    H, W = img.shape[:2]
    u = np.arctan2(d[0], -d[2]) / (2 * np.pi)
    u -= np.floor(u)
    v = np.arccos(np.clip(d[1], -1, 1)) / np.pi
    x, y = u * W - 0.5, v * (H - 1)
    x0, y0 = int(np.floor(x)), int(np.floor(y))
    ax, ay = x - x0, y - y0
    xa, xb = x0 % W, (x0 + 1) % W
    ya, yb = min(max(y0, 0), H - 1), min(max(y0 + 1, 0), H - 1)
    im = img.astype(float)
    return ((1 - ay) * ((1 - ax) * im[ya, xa] + ax * im[ya, xb])
            + ay * ((1 - ax) * im[yb, xa] + ax * im[yb, xb]))


def gradient_latlong(h=32, w=64):
    """A smooth, strictly positive, everywhere non-uniform lat-long image."""
    y, x = np.mgrid[0:h, 0:w]
    img = np.stack([0.2 + x / w, 0.3 + y / h, 0.5 + 0.4 * np.sin(2 * np.pi * x / w) * np.cos(np.pi * y / h)],
                   axis=-1)
    return img.astype(np.float32)


def fresnel_textbook(theta_i, n1, n2):
    """(R, T, cos_t) of unpolarised light from the s and p amplitude coefficients
    (Hecht, Optics, 4.4), for incidence angle theta_i below the critical angle."""
    ci = np.cos(theta_i)
    st = n1 / n2 * np.sin(theta_i)
    ct = np.sqrt(1 - st * st)
    rs = (n1 * ci - n2 * ct) / (n1 * ci + n2 * ct)
    rp = (n2 * ci - n1 * ct) / (n2 * ci + n1 * ct)
    ts = 2 * n1 * ci / (n1 * ci + n2 * ct)
    tp = 2 * n1 * ci / (n2 * ci + n1 * ct)
    R = 0.5 * (rs * rs + rp * rp)
    T = (n2 * ct) / (n1 * ci) * 0.5 * (ts * ts + tp * tp)
    return R, T, ct
