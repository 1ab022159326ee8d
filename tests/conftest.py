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


@pytest.fixture(autouse=True)
def suite_precision(monkeypatch):
    """The precision "auto" renders the suite's scenes in: LENTIS_PRECISION's
    when it is set (``LENTIS_PRECISION=float pytest`` runs the suite in float),
    else double, the reference whose numerics the analytic tests pin to
    1e-9..1e-12. The float kernel is tested where a test names it:
    tests/test_precision.py (the rule, float against double), the packet and
    instruction-set bit checks of tests/test_packet.py and tests/test_build.py
    in both precisions."""
    if os.environ.get(lt._native.PRECISION_ENV_VAR, "auto").strip().lower() in ("", "auto"):
        monkeypatch.setattr(lt._native, "AUTO_PRECISION", "double")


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
