"""Camera and depth-of-field checks: the thin-lens circle of confusion, sharp
focus on the focus PLANE, polygonal and anamorphic bokeh, the photographic
camera, the orthographic camera, the samplers and progressive / adaptive
sampling.

Expected values come from docs/conventions.md and thin-lens geometry, derived here in
numpy float64 and not read back from the kernel:

* frame: fwd = normalize(look_at - position), right = normalize(fwd x up),
  up' = right x fwd; film point (px, py) -> direction
  (2 px/W - 1) t right + (1 - 2 py/H) t (H/W) up' + fwd with t = tan(fov/2);
  so a point at depth z along fwd projects to px = W/2 (1 + x_r / (z t)),
  py = H/2 (1 - x_u / (z t H/W)), i.e. d = (W/2) / t film pixels per unit tan.
* thin lens: the ray from lens point a (in the right/up' plane) aims at the
  point where the pinhole ray meets the focus plane at depth f. Solving for
  the film point that sees a world point P at depth z through lens point a
  gives  film(P, a) = film(P) + a (1/f - 1/z) d  (pixels, in right/up'
  components; image column grows with +right, image ROW with -up'). A point
  off the focus plane is spread over the lens shape scaled by
  |1/f - 1/z| d: the circle of confusion of radius
  R = aperture |z - f| / (z f) d, upright for z > f and point-inverted for
  z < f, at the same size anywhere on the film (a focus plane, not a sphere).

The dot scenes are a small black sphere (radiance 0: diffuse 0, no lights)
before a constant environment of 1, so O = 1 - image is the occluded
"energy": the sphere's pinhole image convolved with the lens image and the
pixel box.
"""

import math
from pathlib import Path

import numpy as np
import pytest

import lentis as lt
from conftest import film_dirs, magnitude, tol

REPO = Path(__file__).resolve().parent.parent
ENV1 = lt.Environment.constant(1.0)
BLACK = {"black": lt.Material(diffuse=(0.0, 0.0, 0.0))}


# --------------------------------------------------------------------------
# independent camera model (docs/conventions.md)
# --------------------------------------------------------------------------

def _frame(cam):
    fwd = np.subtract(cam.look_at, cam.position).astype(float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(cam.up, float))
    right /= np.linalg.norm(right)
    return fwd, right, np.cross(right, fwd)


def _film_scale(cam, width):
    """d = (W/2) / tan(fov/2): film pixels per unit of tan."""
    return (width / 2) / math.tan(math.radians(cam.fov) / 2)


def _point_at(cam, width, height, px, py, z):
    """The world point at depth z (along fwd) seen through film point (px, py)."""
    fwd, right, up = _frame(cam)
    t = math.tan(math.radians(cam.fov) / 2)
    sx = (2 * px / width - 1) * t
    sy = (1 - 2 * py / height) * t * height / width
    return tuple(np.asarray(cam.position, float) + z * (sx * right + sy * up + fwd))


def _project(cam, width, height, p):
    """(px, py, depth) of world point p through the pinhole."""
    fwd, right, up = _frame(cam)
    q = np.subtract(p, cam.position).astype(float)
    z = float(q @ fwd)
    t = math.tan(math.radians(cam.fov) / 2)
    px = width / 2 * (1 + (q @ right) / (z * t))
    py = height / 2 * (1 - (q @ up) / (z * t * height / width))
    return px, py, z


def _coc_radius(aperture, z, f, d):
    return aperture * abs(z - f) / (z * f) * d


def _sphere_image_axes(cam, width, height, centre, radius):
    """Semi-axes (radial, tangential), in pixels, of the pinhole image of a
    sphere: the tangent cone of half-angle alpha = asin(r / D) around a
    direction at angle theta from fwd cuts the film plane in an ellipse with
    radial semi-axis (tan(theta + alpha) - tan(theta - alpha)) / 2 and
    tangential semi-axis ~ tan(alpha) / cos(theta) (exact on the axis)."""
    fwd = _frame(cam)[0]
    q = np.subtract(centre, cam.position).astype(float)
    D = float(np.linalg.norm(q))
    alpha = math.asin(radius / D)
    theta = math.acos(min(1.0, float(q @ fwd) / D))
    d = _film_scale(cam, width)
    a = d * (math.tan(theta + alpha) - math.tan(theta - alpha)) / 2
    b = d * math.tan(alpha) / math.cos(theta)
    return a, b


def _dot_scene(cam, width, height, centre, radius, name=None):
    return lt.Scene(width=width, height=height, camera=cam, materials=BLACK,
                    objects=[lt.Sphere(centre, radius, "black", name=name)], environment=ENV1)


def _occlusion(img):
    img = np.asarray(img, dtype=np.float64)
    # a grey scene: the three channels agree
    assert np.array_equal(img[..., 0], img[..., 1]) and np.array_equal(img[..., 0], img[..., 2])
    return 1.0 - img[..., 0]


def _moments(O):
    """Total, centroid (film px, py) and central second moments of O; pixel
    (i, j) stands at its centre (i + 0.5, j + 0.5)."""
    h, w = O.shape
    y, x = np.mgrid[0:h, 0:w] + 0.5
    m = O.sum()
    cx, cy = (O * x).sum() / m, (O * y).sum() / m
    vxx = (O * (x - cx) ** 2).sum() / m
    vyy = (O * (y - cy) ** 2).sum() / m
    return m, cx, cy, vxx, vyy


def _block_fraction(O, px, py):
    """Share of O inside the 3x3 pixels around the pixel containing film point (px, py)."""
    i, j = int(math.floor(px)), int(math.floor(py))
    return O[j - 1:j + 2, i - 1:i + 2].sum() / O.sum()


# --------------------------------------------------------------------------
# 1. circle of confusion
# --------------------------------------------------------------------------

COC_W = 129
COC_F = 5.0
COC_APERTURE = 0.5


def _coc_camera(kind):
    if kind == "axial":
        return lt.Camera(position=(0, 0, 0), look_at=(0, 0, -1), fov=30.0, aperture=COC_APERTURE,
                         focus_distance=COC_F)
    # an oblique frame with a tilted up hint: depth is along fwd, not along -z
    return lt.Camera(position=(0.5, 1.0, 2.0), look_at=(0.2, 0.3, -3.0), up=(0.1, 1.0, 0.05), fov=30.0,
                     aperture=COC_APERTURE, focus_distance=COC_F)


@pytest.mark.parametrize("kind,film,z", [
    ("axial", (64.5, 64.5), 3.0),     # in front of the focus plane, R = 16.0 px
    ("axial", (64.5, 64.5), 12.0),    # behind it, R = 14.0 px
    ("oblique", (96.3, 41.7), 3.2),   # off-axis (9 degrees), in front, R = 13.5 px
    ("oblique", (35.2, 88.9), 11.0),  # off-axis (9 degrees), behind, R = 13.1 px
])
def test_circle_of_confusion_radius(kind, film, z):
    cam = _coc_camera(kind)
    W = H = COC_W
    d = _film_scale(cam, W)
    # sphere image radius ~2 px (its correction is ~1 % of E[r^2])
    rs = 2.0 * z / d
    centre = _point_at(cam, W, H, film[0], film[1], z)
    assert _project(cam, W, H, centre)[2] == pytest.approx(z)
    img = lt.render(_dot_scene(cam, W, H, centre, rs), spp=128, seed=1, threads=2)
    O = _occlusion(img)
    assert O.min() >= 0
    m, cx, cy, vxx, vyy = _moments(O)
    a, b = _sphere_image_axes(cam, W, H, centre, rs)
    # the lens moves light around, the total is the sphere's pinhole image area
    assert m == pytest.approx(math.pi * a * b, rel=0.05)      # within 2.5 % when written
    # the lens image is centred (the disc has zero mean), so O is centred on
    # the sphere's projection
    assert math.hypot(cx - film[0], cy - film[1]) < 0.5       # < 0.3 px when written
    # E[r^2] = R^2 / 2 (uniform disc) + (a^2 + b^2) / 4 (uniform elliptic
    # sphere image) + 2 / 12 (box pixel, 1/12 per axis)
    R_pred = _coc_radius(COC_APERTURE, z, COC_F, d)
    R_meas = math.sqrt(2 * (vxx + vyy - (a * a + b * b) / 4 - 1 / 6))
    assert R_meas / R_pred - 1 == pytest.approx(0, abs=0.05), (R_meas, R_pred)   # < 1 % when written
    # round: both axes carry half of it
    assert vxx == pytest.approx(vyy, rel=0.1)                 # < 5 % when written
    # and nothing outside the predicted support (disc + sphere image + pixel)
    y, x = np.mgrid[0:H, 0:W] + 0.5
    outside = np.hypot(x - film[0], y - film[1]) > R_pred + max(a, b) + 1.5
    assert O[outside].max() == 0


# --------------------------------------------------------------------------
# 2. a point on the focus plane stays sharp
# --------------------------------------------------------------------------

SHARP_W, SHARP_H = 96, 64   # not square: the H/W factor of the film mapping matters


def _sharp_camera(**kw):
    base = dict(position=(1.0, 2.0, -6.0), look_at=(0.3, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=40.0,
                aperture=2.0)
    base.update(kw)
    return lt.Camera(**base)


# near a corner of the film, 16.7 degrees off-axis, in the middle of no pixel
SHARP_FILM = (14.3, 52.6)
SHARP_F = 5.0


def _sharp_fraction(cam, z, spp=64):
    """Render a tiny sphere at depth z seen through SHARP_FILM; return the
    share of its occlusion in the 3x3 block around the predicted pixel."""
    centre = _point_at(cam, SHARP_W, SHARP_H, *SHARP_FILM, z)
    rs = 0.45 * z / _film_scale(cam, SHARP_W)     # image radius 0.45 px
    scene = _dot_scene(cam, SHARP_W, SHARP_H, centre, rs)
    O = _occlusion(lt.render(scene, spp=spp, seed=2, threads=2))
    return _block_fraction(O, *SHARP_FILM), O


@pytest.mark.parametrize("focus", ["distance", "look_at", "point"])
def test_point_on_focus_plane_is_sharp(focus):
    # The 3x3 criterion: a point exactly on the focus plane maps to one film
    # point for every lens sample (film(P, a) = film(P)), so its image is the
    # sphere's pinhole image, a 0.45 px disc, plus the lens blur of the
    # sphere's own depth extent (+-r_s: 0.07 px here): all of it lies inside
    # the 3x3 pixels around the predicted pixel (whose edges are >= 1.3 px
    # from the film point). We ask for 97 %, and the next test shows that a
    # focus error of 4 % of the distance already fails it.
    cam = _sharp_camera()
    fwd = _frame(cam)[0]
    if focus == "distance":
        cam = cam.replace(focus_distance=SHARP_F)
    elif focus == "look_at":
        # focus_distance None: the plane through look_at
        cam = cam.replace(look_at=tuple(np.asarray(cam.position) + SHARP_F * fwd))
    else:
        # any point on the plane, far off the axis; focus_distance is overridden
        p = _point_at(cam, SHARP_W, SHARP_H, 80.0, 3.0, SHARP_F)
        cam = cam.replace(focus_on=p, focus_distance=1.0)
    frac, O = _sharp_fraction(cam, SHARP_F)
    assert frac > 0.97, frac


def test_sharpness_criterion_sees_small_focus_errors():
    # A camera focusing on the SPHERE of radius f around its position, rather
    # than the plane, would focus this ray (16.7 degrees off-axis) at depth
    # f cos(theta) = 0.958 f: a 2.3 px disc of confusion. Rendering with that
    # focus plane shows the 3x3 criterion of the test above rejects it.
    cam = _sharp_camera()
    px, py = SHARP_FILM
    t = math.tan(math.radians(cam.fov) / 2)
    tan_theta = math.hypot((2 * px / SHARP_W - 1) * t, (1 - 2 * py / SHARP_H) * t * SHARP_H / SHARP_W)
    cos_theta = 1 / math.sqrt(1 + tan_theta ** 2)
    assert math.degrees(math.acos(cos_theta)) == pytest.approx(16.7, abs=0.1)
    d = _film_scale(cam, SHARP_W)
    f_sphere = SHARP_F * cos_theta
    assert _coc_radius(cam.aperture, SHARP_F, f_sphere, d) == pytest.approx(2.3, abs=0.05)
    frac, _ = _sharp_fraction(cam.replace(focus_distance=f_sphere), SHARP_F)
    assert frac < 0.8, frac
    # well off focus: the disc of confusion, R = 8.8 px; a uniform disc of
    # radius R puts about 9 / (pi R^2) in the 3x3 block
    R = _coc_radius(cam.aperture, SHARP_F, 6.0, d)
    assert R == pytest.approx(8.8, abs=0.05)
    frac, _ = _sharp_fraction(cam.replace(focus_distance=6.0), SHARP_F)
    assert frac < 2 * 9 / (math.pi * R * R), frac


# --------------------------------------------------------------------------
# 3. polygonal and anamorphic bokeh
# --------------------------------------------------------------------------

BOKEH_W = 72
BOKEH_F = 5.0
BOKEH_R = 24.0     # bokeh circumradius, pixels
BOKEH_RIMG = 3.0   # sphere image radius, pixels
NBINS = 180        # 2-degree angular bins


def _bokeh(z, spp=256, **camkw):
    cam = lt.Camera(position=(0, 0, 0), look_at=(0, 0, -1), fov=30.0, focus_distance=BOKEH_F)
    d = _film_scale(cam, BOKEH_W)
    aperture = BOKEH_R / (abs(z - BOKEH_F) / (z * BOKEH_F) * d)
    cam = cam.replace(aperture=aperture, **camkw)
    scene = _dot_scene(cam, BOKEH_W, BOKEH_W, (0.0, 0.0, -z), BOKEH_RIMG * z / d)
    return _occlusion(lt.render(scene, spp=spp, seed=3, threads=2))


def _smooth_circular(p, sigma_deg):
    k = np.fft.rfftfreq(len(p), d=360.0 / len(p))      # cycles per degree
    return np.fft.irfft(np.fft.rfft(p) * np.exp(-2 * (np.pi * k * sigma_deg) ** 2), len(p))


def _peaks(p):
    """Local maxima of a circular profile: (angle in degrees, prominence)."""
    n = len(p)
    out = []
    for k in range(n):
        a, b, c = p[k - 1], p[k], p[(k + 1) % n]
        if not (b > a and b >= c):
            continue
        lows = []
        for step in (1, -1):
            lo, j = b, k
            for _ in range(n - 1):
                j = (j + step) % n
                if p[j] > b:
                    break
                lo = min(lo, p[j])
            lows.append(lo)
        off = 0.5 * (a - c) / (a - 2 * b + c)           # parabolic refinement
        out.append((((k + 0.5 + off) * 360.0 / n) % 360.0, b - max(lows)))
    return out


def _wrap(x, period=360.0):
    return (x + period / 2) % period - period / 2


@pytest.mark.parametrize("blades,rotation", [(3, 10.0), (5, 25.0), (6, 7.0)])
@pytest.mark.parametrize("z", [3.0, 12.0])
def test_polygonal_bokeh_orientation(blades, rotation, z):
    # Lens vertex k sits at angle rotation + 360 k / N in (right, up'); the
    # image of a point at depth z is shifted by a (1/f - 1/z) d, so the
    # bokeh's vertices point the same way behind the focus plane and the
    # opposite way (+180 degrees) in front of it. Image angles are measured
    # with x = column (+right) and y = -row (+up'). Odd N tell the two apart.
    N = blades
    O = _bokeh(z, blades=N, blade_rotation=rotation)
    h, w = O.shape
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    m = O.sum()
    dx = xx - (O * xx).sum() / m
    dy = -(yy - (O * yy).sum() / m)
    r = np.hypot(dx, dy)
    phi = np.degrees(np.arctan2(dy, dx)) % 360.0
    vertices = (rotation + (180.0 if z < BOKEH_F else 0.0) + 360.0 * np.arange(N) / N) % 360.0

    # the lens polygon is sampled uniformly, with its vertices on the circle
    # of radius `aperture`: a uniform regular N-gon of circumradius R has
    # E[r^2] = R^2 (1 + 2 cos^2(pi / N)) / 6 (R^2 / 4 for the triangle, R^2 / 2
    # for the disc), plus r_img^2 / 2 for the sphere image and 1/6 for the box
    er2 = (O * r * r).sum() / m - BOKEH_RIMG ** 2 / 2 - 1 / 6
    assert er2 == pytest.approx(BOKEH_R ** 2 * (1 + 2 * math.cos(math.pi / N) ** 2) / 6, rel=0.04)

    # (a) the bokeh boundary: threshold O at half its interior plateau (the
    # level where a straight edge of the lens polygon lands after blurring by
    # the sphere image), take each 2-degree bin's boundary radius from its
    # area (r_b^2 / 2 * dphi = pixels in the bin) and smooth it (sigma 8 deg).
    plateau = np.median(O[r < 0.3 * BOKEH_R])
    mask = O > 0.5 * plateau
    bins = (phi / 360.0 * NBINS).astype(int) % NBINS
    count = np.bincount(bins[mask], minlength=NBINS)
    profile = _smooth_circular(np.sqrt(2 * count / (2 * np.pi / NBINS)), 8.0)
    span = profile.max() - profile.min()
    # the vertex / edge-middle contrast is R (1 - cos(pi/N)): 3.2 px even for
    # a hexagon, against noise wiggles of ~0.1 px
    assert span > 0.5 * BOKEH_R * (1 - math.cos(math.pi / N))
    peaks = [a for a, prom in _peaks(profile) if prom > 0.2 * span]
    assert len(peaks) == N, (peaks, vertices)
    # each peak near its own vertex; 8 degrees separates the correct
    # orientation from its mirror image (rotation -> -rotation: 20, 22 and 14
    # degrees off for N = 3, 5, 6) and from the 180-degree inversion for odd
    # N (60 and 36 degrees off); single peaks of a noisy profile are good to
    # a few degrees
    err = np.abs(_wrap(np.subtract.outer(np.asarray(peaks), vertices)))
    nearest = err.argmin(axis=1)
    assert sorted(nearest) == list(range(N)), (peaks, vertices)
    assert err.min(axis=1).max() < 8.0, (peaks, vertices)

    # (b) the polygon's orientation from the N-th complex moment
    # sum O (dx + i dy)^N, whose argument is N times the vertex angle (mod 360)
    # for an N-fold symmetric shape: all of the image, no threshold, no bins
    zc = dx + 1j * dy
    muN = (O * zc ** N).sum()
    # clearly N-fold (>= 0.2 when written; a round lens gives < 0.03) and not
    # of another low order
    assert abs(muN) > 0.1 * (O * r ** N).sum()
    for M in range(3, 7):
        if M % N:
            assert abs((O * zc ** M).sum()) < 0.06 * (O * r ** M).sum(), M
    angle = math.degrees(np.angle(muN)) / N
    assert abs(_wrap(angle - vertices[0], 360.0 / N)) < 2.0, (angle, vertices[0])


def test_round_bokeh_has_no_polygon():
    # the round lens: no angular harmonic of low order stands out (< 0.03
    # when written, from noise and the pixel grid; polygons give >= 0.2)
    O = _bokeh(3.0, spp=128)
    h, w = O.shape
    yy, xx = np.mgrid[0:h, 0:w] + 0.5
    m = O.sum()
    zc = (xx - (O * xx).sum() / m) - 1j * (yy - (O * yy).sum() / m)
    for N in (3, 4, 5, 6):
        assert abs((O * zc ** N).sum()) < 0.06 * (O * np.abs(zc) ** N).sum(), N


def test_aperture_ratio_squeezes_vertically():
    # lens (aperture lx, aperture * ratio * ly): the disc of confusion is an
    # ellipse with the vertical semi-axis ratio * R, so its vertical second
    # moment is ratio^2 times the horizontal one (uniform ellipse: a^2 / 4
    # and b^2 / 4), after removing the sphere image (r_img^2 / 4 per axis) and
    # the box pixel (1/12 per axis)
    ratio, z = 0.5, 3.0
    O = _bokeh(z, aperture_ratio=ratio)
    _, cx, cy, vxx, vyy = _moments(O)
    corr = BOKEH_RIMG ** 2 / 4 + 1 / 12
    sx, sy = vxx - corr, vyy - corr
    assert sy / sx == pytest.approx(ratio ** 2, rel=0.05)
    assert math.sqrt(4 * sx) == pytest.approx(BOKEH_R, rel=0.05)
    assert (cx, cy) == pytest.approx((BOKEH_W / 2, BOKEH_W / 2), abs=0.3)


# --------------------------------------------------------------------------
# 4. the photographic camera and focus_on
# --------------------------------------------------------------------------

def test_physical_camera_parameters():
    cam = lt.Camera.physical(50, 2.8)
    assert cam.fov == pytest.approx(math.degrees(2 * math.atan(36 / (2 * 50))), rel=1e-12)
    assert cam.fov == pytest.approx(39.5977527, abs=1e-6)
    assert cam.aperture == pytest.approx(0.050 / (2 * 2.8), rel=1e-12)    # lens radius, metres
    cam = lt.Camera.physical(35, 1.4, sensor_width_mm=23.5, focus_distance=2.5,
                             position=(0, 1, 0), look_at=(0, 1, -1))
    assert cam.fov == pytest.approx(math.degrees(2 * math.atan(23.5 / 70)), rel=1e-12)
    assert cam.aperture == pytest.approx(0.035 / 2.8, rel=1e-12)
    assert cam.focus_distance == 2.5 and cam.position == (0, 1, 0)
    for bad in (dict(focal_length_mm=0, f_number=2), dict(focal_length_mm=50, f_number=-1)):
        with pytest.raises(ValueError):
            lt.Camera.physical(**bad)


def _named_objects(cam):
    return lt.Scene(width=8, height=8, camera=cam, materials=BLACK,
                    objects=[lt.Sphere((0.3, -0.2, -2.0), 0.1, "black", name="near"),
                             lt.Blob(centers=[(1.0, 0.0, -7.0), (-1.0, 1.0, -9.0)], radius=0.5,
                                     material="black", name="far"),
                             lt.Sphere((-0.5, 0.4, -4.5), 0.2, "black", name="mid")],
                    environment=ENV1)


def test_focus_on_point_and_name_give_depth_along_fwd():
    base = dict(position=(0.4, 0.3, 0.5), look_at=(0.1, 0.0, -3.0), up=(0.0, 1.0, 0.2))
    fwd = _frame(lt.Camera(**base))[0]
    pos = np.array(base["position"])
    p = (1.5, -0.7, -6.0)
    s = _named_objects(lt.Camera(**base, focus_on=p, focus_distance=99.0))
    assert s.focus_distance() == pytest.approx(float((np.subtract(p, pos)) @ fwd), rel=1e-12)
    # a depth, not a distance
    assert s.focus_distance() < np.linalg.norm(np.subtract(p, pos))
    for name, c in (("near", (0.3, -0.2, -2.0)), ("mid", (-0.5, 0.4, -4.5)),
                    ("far", (0.0, 0.5, -8.0))):       # a blob: the mean of its centres
        s = _named_objects(lt.Camera(**base, focus_on=name))
        assert s.focus_distance() == pytest.approx(float(np.subtract(c, pos) @ fwd), rel=1e-12), name
    s = _named_objects(lt.Camera(**base))
    assert s.focus_distance() == pytest.approx(np.linalg.norm(np.subtract(base["look_at"], pos)))
    with pytest.raises(ValueError, match="camera.focus_on"):
        _named_objects(lt.Camera(**base, focus_on="nobody"))
    with pytest.raises(ValueError, match="camera.focus_on"):
        _named_objects(lt.Camera(**base, focus_on=(0.4, 0.3, 3.0)))    # behind the camera


def test_physical_camera_focused_on_named_sphere_keeps_it_sharp():
    # 200 mm f/2 on 36 mm: fov 10.3 degrees, lens radius 5 cm; the target at
    # 3 m depth, off-axis. Focused on it: sharp (see test 2); focused at 1.5 m:
    # R = 0.05 * 1.5 / (3 * 1.5) * d = 8.9 px.
    W, H = 96, 64
    cam = lt.Camera.physical(200, 2, position=(0.0, 1.5, 0.0), look_at=(0.0, 1.4, -3.0))
    film = (30.4, 20.7)
    z = 3.0
    centre = _point_at(cam, W, H, *film, z)
    d = _film_scale(cam, W)
    rs = 0.45 * z / d
    distractor = lt.Sphere(_point_at(cam, W, H, 80.0, 50.0, 1.5), 0.45 * 1.5 / d, "black", name="other")

    def block(camera):
        scene = lt.Scene(width=W, height=H, camera=camera, materials=BLACK,
                         objects=[lt.Sphere(centre, rs, "black", name="target"), distractor], environment=ENV1)
        O = _occlusion(lt.render(scene, spp=64, seed=4, threads=2))
        O[40:, 60:] = 0      # ignore the distractor
        return _block_fraction(O, *film)

    assert block(cam.replace(focus_on="target")) > 0.97
    R = _coc_radius(cam.aperture, z, 1.5, d)
    assert R == pytest.approx(8.9, abs=0.1)
    assert block(cam.replace(focus_on="other")) < 3 * 9 / (math.pi * R * R)


# --------------------------------------------------------------------------
# 5. orthographic camera
# --------------------------------------------------------------------------

def _ortho(**kw):
    base = dict(position=(1.0, 2.0, -3.0), look_at=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0),
                projection="orthographic", width=4.0)
    base.update(kw)
    return lt.Camera(**base)


def test_orthographic_depth_of_perpendicular_plane_is_constant():
    cam = _ortho()
    fwd = _frame(cam)[0]
    t = 6.5
    plane = lt.Plane(tuple(np.asarray(cam.position) + t * fwd + 3.0 * _frame(cam)[1]), tuple(-fwd))
    aov = lt.render_aovs(lt.Scene(width=40, height=30, camera=cam, objects=[plane]))
    assert np.all(aov["object"] == 0)
    np.testing.assert_allclose(aov["depth"], t, rtol=1e-6)
    # every ray is parallel to fwd: the normal faces back along it everywhere
    np.testing.assert_allclose(aov["normal"], np.broadcast_to(-fwd, aov["normal"].shape), atol=1e-6)


@pytest.mark.parametrize("W,H,offset", [(80, 60, (0.0, 0.0)), (81, 61, (0.0, 0.0)), (80, 60, (0.6, 0.3))])
def test_orthographic_sphere_width_and_depth(W, H, offset):
    cam = _ortho()
    fwd, right, up = _frame(cam)
    dist = 8.0
    ox, oy = offset                     # along right and up', scene units
    centre = np.asarray(cam.position) + dist * fwd + ox * right + oy * up
    aov = lt.render_aovs(lt.Scene(width=W, height=H, camera=cam, objects=[lt.Sphere(tuple(centre), 1.0)]))
    # radius 1 on a 4-unit film: the diameter spans W / 2 pixels along the
    # row through the centre (the middle row, or higher up for oy > 0)
    row = aov["object"][int((0.5 - oy / (4.0 * H / W)) * H)]
    assert abs(int((row == 0).sum()) - W / 2) <= 2
    # the exact hit set and depths of the parallel projection: pixel centre
    # (i + 0.5, j + 0.5) is the film offset (x, y) in units along (right,
    # up'), the ray hits at depth dist - sqrt(1 - (x - ox)^2 - (y - oy)^2)
    j, i = np.mgrid[0:H, 0:W]
    x = ((i + 0.5) / W - 0.5) * 4.0
    y = (0.5 - (j + 0.5) / H) * 4.0 * H / W
    rho2 = (x - ox) ** 2 + (y - oy) ** 2
    hit = rho2 < 1
    sure = np.abs(rho2 - 1) > 1e-6
    np.testing.assert_array_equal((aov["object"] == 0)[sure], hit[sure])
    np.testing.assert_allclose(aov["depth"][hit & sure], dist - np.sqrt(1 - rho2[hit & sure]), rtol=1e-5)
    assert np.all(np.isposinf(aov["depth"][~hit & sure]))


def test_orthographic_render_is_parallel():
    # parallel rays: a black sphere of radius 1 hides a disc of area pi
    # (scene units^2) of the environment, whatever its distance
    cam = _ortho(width=4.0)
    fwd = _frame(cam)[0]
    scene = _dot_scene(cam, 80, 60, tuple(np.asarray(cam.position) + 5.0 * fwd), 1.0)
    O = _occlusion(lt.render(scene, spp=16, threads=2))
    # pixel area (4/80)^2 units^2: the disc of area pi covers pi / 0.0025 px^2
    assert O.sum() == pytest.approx(math.pi / (4.0 / 80) ** 2, rel=0.01)


def test_orthographic_requires_width():
    with pytest.raises(ValueError, match=r"camera\.width"):
        lt.Camera(projection="orthographic")
    with pytest.raises(ValueError, match=r"camera\.width"):
        lt.Camera(projection="orthographic", width=0.0)
    with pytest.raises(ValueError, match=r"camera\.width"):
        lt.Camera(projection="perspective", width=2.0)
    with pytest.raises(ValueError, match=r"camera\.projection"):
        lt.Camera(projection="fisheye")


# --------------------------------------------------------------------------
# 6. samplers
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def dof_small():
    return lt.load_scene(REPO / "scenes" / "dof.toml").replace(width=64, height=36)


@pytest.mark.parametrize("sampler", ["sobol", "random"])
def test_samplers_deterministic_and_seeded(dof_small, sampler):
    scene = dof_small.replace(width=32, height=18)
    a = lt.render(scene, spp=8, seed=11, threads=1, sampler=sampler)
    b = lt.render(scene, spp=8, seed=11, threads=2, sampler=sampler)
    assert np.array_equal(a, b)
    c = lt.render(scene, spp=8, seed=12, threads=2, sampler=sampler)
    assert not np.array_equal(a, c)
    # different seeds differ by noise, not by a handful of pixels
    assert np.mean(np.any(a != c, axis=2)) > 0.5


def _edge_scene(axis, edge_px, W=16, H=32):
    """A pinhole view of a black tilted plane whose image is the half of the
    film beyond a straight line: the plane's vanishing line. With normal
    n = cos(b) fwd + sin(b) e (e = right or up') through a point ahead on
    the axis, the ray along d = s e + ... + fwd hits it iff d.n > 0, i.e.
    s > -cot(b): a straight film edge at s_edge = -cot(b); the film beyond
    edge_px (right of it, or below it) is black."""
    cam = lt.Camera(position=(0, 0, 0), look_at=(0, 0, -1), fov=40.0)
    fwd, right, up = _frame(cam)
    t = math.tan(math.radians(cam.fov) / 2)
    if axis == "x":
        e, s_edge = right, (2 * edge_px / W - 1) * t
    else:
        # along -up' (film y grows downwards), so that s_edge < 0 here too
        e, s_edge = -up, -(1 - 2 * edge_px / H) * t * H / W
    assert s_edge < 0
    b = math.atan(-1 / s_edge)
    n = math.cos(b) * fwd + math.sin(b) * e
    return lt.Scene(width=W, height=H, camera=cam, materials=BLACK,
                    objects=[lt.Plane(tuple(2.0 * fwd), tuple(n), "black")], environment=ENV1)


@pytest.mark.parametrize("axis", ["x", "y"])
def test_sobol_film_samples_are_stratified(axis):
    # An edge through film coordinate 5.3 (column or row 5): the pixel's
    # exact value is 0.3 (the share of it on the environment side). The film
    # dimensions of every pixel's first 2^m Owen-scrambled Sobol samples
    # are a (0, m, 1)-net in each coordinate, one sample in each 1/2^m
    # stratum, so the estimate is within 1/2^m of 0.3; independent samples
    # miss by ~sqrt(0.21 / n) and exceed that bound in some of the 32 rows
    # with overwhelming probability.
    W, H = (16, 32) if axis == "x" else (32, 16)
    scene = _edge_scene(axis, 5.3, W, H)
    for n in (16, 64, 256):
        img = lt.render(scene, spp=n, seed=5, threads=2)[..., 0].astype(float)
        line = img[:, 5] if axis == "x" else img[5, :]
        assert np.abs(line - 0.3).max() <= 1 / n + 1e-6, (n, line)
        # the pixels away from the edge are exact
        before = img[:, :5] if axis == "x" else img[:5, :]
        after = img[:, 6:] if axis == "x" else img[6:, :]
        assert np.all(before == 1.0) and np.all(after == 0.0)
        rnd = lt.render(scene, spp=n, seed=5, threads=2, sampler="random")[..., 0].astype(float)
        rline = rnd[:, 5] if axis == "x" else rnd[5, :]
        assert np.abs(rline - 0.3).max() > 1 / n
        assert abs(rline.mean() - 0.3) < 4 * math.sqrt(0.21 / n / len(rline))


def _rmse(a, b):
    return float(np.sqrt(np.mean((np.asarray(a, float) - b) ** 2)))


@pytest.fixture(scope="module")
def dof_reference(dof_small):
    # a different seed from every test render, so its own error is independent
    return lt.render(dof_small, spp=1024, seed=1000, threads=2).astype(np.float64)


def test_error_falls_with_spp_and_sobol_beats_random(dof_small, dof_reference):
    rmse = {s: [_rmse(lt.render(dof_small, spp=n, seed=7, threads=2, sampler=s), dof_reference)
                for n in (16, 64, 256)] for s in ("sobol", "random")}
    for s, e in rmse.items():
        assert e[0] > e[1] > e[2], (s, e)
    # independent samples: error ~ n^(-1/2) (slope over 16 -> 256, -0.47 to
    # -0.56 over seeds when written)
    slope = {s: math.log(e[2] / e[0]) / math.log(16) for s, e in rmse.items()}
    assert -0.65 < slope["random"] < -0.35, slope
    # stratified samples do better at every count (their slope, -0.6 to -0.7
    # when written, is not asserted: at 256 spp the sobol error nears the
    # reference's own)
    assert all(a < b for a, b in zip(rmse["sobol"], rmse["random"])), rmse
    ratio = rmse["sobol"][1] / rmse["random"][1]
    assert ratio < 0.75, (ratio, rmse)     # 0.35 - 0.42 over seeds when written


# --------------------------------------------------------------------------
# 7. progressive and adaptive sampling
# --------------------------------------------------------------------------

@pytest.fixture(scope="module")
def cm4_small():
    return lt.load_scene(REPO / "scenes" / "codermind4.toml").replace(width=80, height=60)


@pytest.mark.parametrize("sampler", ["sobol", "random"])
def test_progressive_steps_equal_single_render(cm4_small, sampler):
    scene = cm4_small.replace(width=40, height=30)
    r = lt.Renderer(scene, seed=9, threads=2, sampler=sampler)
    r.step(8)
    first = r.image.copy()
    r.step(8)
    assert r.spp == 16 and np.all(r.pixel_spp == 16)
    assert np.array_equal(r.image, lt.render(scene, spp=16, seed=9, threads=2, sampler=sampler))
    assert np.array_equal(first, lt.render(scene, spp=8, seed=9, threads=2, sampler=sampler))


def test_adaptive_sampling_bounds_determinism_and_gain(cm4_small):
    tol, max_spp, min_spp = 0.1, 512, 16
    scene = cm4_small
    npix = scene.width * scene.height
    a = lt.Renderer(scene, seed=3, threads=2).adapt(tol, max_spp, min_spp=min_spp)
    # deterministic, whatever the thread count, and render(tolerance=...) is
    # the same thing
    img, stats = lt.render(scene, spp=max_spp, seed=3, threads=1, tolerance=tol, min_spp=min_spp,
                           return_stats=True)
    assert np.array_equal(img, a.image) and np.array_equal(stats["spp"], a.pixel_spp)
    spp = a.pixel_spp
    assert spp.min() >= min_spp and spp.max() <= max_spp
    # it did adapt: some pixels stopped at min_spp, some went to the cap
    assert (spp == min_spp).any() and (spp == max_spp).any()
    # every pixel that stopped short of the cap met the tolerance
    err = a.error()
    assert np.all(err[spp < max_spp] <= tol)

    # against a converged reference (another seed), adaptive sampling beats
    # uniform sampling given at least as many samples in total
    ref = lt.render(scene, spp=512, seed=1001, threads=2).astype(np.float64)
    budget = int(spp.sum())
    uniform_spp = -(-budget // npix)            # ceil: the uniform render gets >= the budget
    uni = lt.render(scene, spp=uniform_spp, seed=3, threads=2)
    e_adapt, e_uni = _rmse(a.image, ref), _rmse(uni, ref)
    assert e_adapt < 0.85 * e_uni, (e_adapt, e_uni, budget / npix)   # ~0.64 when written


# --------------------------------------------------------------------------
# the focus surface: plane (a real lens) or sphere (the tutorial's camera)
# --------------------------------------------------------------------------

@pytest.mark.parametrize("surface", ["plane", "sphere"])
def test_circle_of_confusion_off_axis_for_both_focus_surfaces(surface):
    """Every lens ray through an off-axis film point meets the pinhole ray on
    the focus surface, and crosses a plane at depth z (along fwd) offset from
    the pinhole ray by a (1 - z / z_f): the lens point a scaled by the
    thin-lens factor, z_f the depth where that pixel is in focus (fd on the
    plane, fd cos(theta) on the sphere)."""
    fd, A = 7.0, 0.4
    cam = lt.Camera(position=(0.3, 0.2, -5.0), look_at=(0.1, -0.2, 2.0), up=(0.1, 1.0, 0.0), fov=70,
                    aperture=A, focus_distance=fd, focus_surface=surface)
    scene = lt.Scene(width=64, height=48, camera=cam)
    fwd, right, up = (np.array(v) for v in cam.frame())
    pos = np.array(cam.position)
    px, py = 57.3, 6.1  # near a corner: theta about 34 degrees
    d_pin = film_dirs(cam, 64, 48, np.array(px), np.array(py)).reshape(3)
    cos_theta = float(d_pin @ fwd)
    assert cos_theta < 0.85  # far enough off axis that the two surfaces differ by 15%
    z_f = fd if surface == "plane" else fd * cos_theta
    focus_point = pos + (z_f / cos_theta) * d_pin
    # float: the lens point is rounded at the scene's magnitude M, the ray's
    # direction to a few u, which its points multiply by their distance
    M = magnitude(scene)
    far = M + 1.7 * z_f / cos_theta
    for sample in range(24):
        (v0, *_) = lt.trace_path(scene, (px, py), seed=3, sample=sample)["vertices"]
        o, d = np.array(v0["origin"]), np.array(v0["direction"])
        a = o - pos
        assert abs(a @ fwd) < tol(1e-12, scene, scale=M) and np.linalg.norm(a) <= A * (1 + tol(1e-12, scene))
        # it passes through the focus point
        s = (focus_point - o) @ d
        assert np.linalg.norm(o + s * d - focus_point) < tol(1e-9 * fd, scene, scale=far)
        for z in (0.5 * z_f, 1.7 * z_f):
            cross = o + ((z - a @ fwd) / (d @ fwd)) * d
            pin = pos + (z / cos_theta) * d_pin
            np.testing.assert_allclose(cross - pin, a * (1 - z / z_f), atol=tol(1e-9 * fd, scene, scale=far))


def test_focus_surface_is_validated():
    with pytest.raises(ValueError, match="camera.focus_surface"):
        lt.Camera(focus_surface="cylinder")
