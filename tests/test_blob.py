"""Blobs: the zone table, the exact isosurface, and the error between them.

Expected values come from the field's definition F(p) = sum_i s_i R^2/|p-c_i|^2
(docs/conventions.md) and from the tutorial's published zone-table construction,
re-implemented here independently of the kernel.
"""

import math

import numpy as np
import pytest

import lentis as lt
from lentis.render import build_core_scene
from lentis.studies import blob_error, surface_distance

from conftest import centre_dirs, magnitude, tol


def core(*objects, **kw):
    """The kernel scene of these objects, for queries (intersect_many, field).
    In double whatever the suite's precision: a blob's march, field and normals
    compute in double in both kernels (cpp/shapes/blob_model.hpp), and these
    tests pin them to 1e-7..1e-12, which a float module's query would round
    away (its rays and distances are float). The float kernel's blob hits are
    compared with the double ones in tests/test_precision.py."""
    kw.setdefault("precision", "double")
    return build_core_scene(lt.Scene(objects=list(objects), **kw))


def tutorial_table(n):
    """initBlobZones() of the tutorial, generalised from fCoef = 10/k to n/k."""
    coef = [n / k for k in range(1, n + 1)]
    gamma, beta = [], []
    last_gamma = last_beta = last_inv = 0.0
    for i in range(n - 1):
        inv = 1.0 / coef[i + 1]
        temp = (last_inv - inv) / (coef[i] - coef[i + 1])
        gamma.append(temp - last_gamma)
        last_gamma = temp
        beta.append(inv - last_gamma * coef[i + 1] - last_beta)
        last_beta = beta[-1] + last_beta
        last_inv = inv
    # the tutorial stores increments; the kernel stores the cumulative line
    return coef[:-1], np.cumsum(gamma), np.cumsum(beta)


TUTORIAL_COEF_10 = [10.0, 5.0, 3.33333, 2.5, 2.0, 1.66667, 1.42857, 1.25, 1.1111]


def test_zone_table_reproduces_the_tutorial():
    knots, slope, icept = lt._core.zone_table(10)
    np.testing.assert_allclose(knots, TUTORIAL_COEF_10, rtol=1e-4)  # its printed constants
    coef, gamma, beta = tutorial_table(10)
    np.testing.assert_allclose(knots, coef, rtol=1e-14)
    np.testing.assert_allclose(slope, gamma, rtol=1e-12)
    np.testing.assert_allclose(icept, beta, rtol=1e-12)


@pytest.mark.parametrize("n", [2, 3, 10, 17, 64, 256])
def test_zone_table_interpolates_inverse_square(n):
    knots, slope, icept = (np.array(a) for a in lt._core.zone_table(n))
    # each line passes through the knots (N/k, k/N) of 1/y (and (N, 0) outside)
    vals = np.r_[0.0, 1.0 / knots[1:]]
    np.testing.assert_allclose(slope * knots + icept, vals, rtol=1e-12, atol=1e-15)
    inner = np.r_[knots[1:], 1.0]
    np.testing.assert_allclose(slope * inner + icept, 1.0 / inner, rtol=1e-12)


def random_rays(rng, n, centre, r_out, spread=None):
    """Rays from a sphere of radius r_out towards points in a cube of side `spread`."""
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    o = centre + r_out * u
    spread = 0.2 * r_out if spread is None else spread
    target = centre + rng.uniform(-0.5, 0.5, size=(n, 3)) * spread
    return o, target - o


@pytest.mark.parametrize("method,rtol", [("zones", 1e-10), ("exact", 1e-7)])
@pytest.mark.parametrize("s,T", [(1.0, 1.0), (2.0, 0.5), (0.3, 1.7)])
def test_single_source_is_a_sphere(method, rtol, s, T):
    R = 0.8
    c = np.array([0.3, -0.2, 1.1])
    blob = lt.Blob(centers=[tuple(c)], radius=R, strengths=[s], threshold=T, method=method)
    expected = R * math.sqrt(s / T)
    o, d = random_rays(np.random.default_rng(1), 300, c, 5.0, spread=expected)
    t, obj = core(blob).intersect_many(o, d)
    assert np.all(obj == 0)
    p = o + t[:, None] * d / np.linalg.norm(d, axis=1, keepdims=True)
    np.testing.assert_allclose(np.linalg.norm(p - c, axis=1), expected, rtol=rtol)
    # the normal is the radial direction
    hit = core(blob).intersect(tuple(o[0]), tuple(d[0]))
    np.testing.assert_allclose(hit[3], (np.array(hit[2]) - c) / expected, atol=1e-9)


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_ray_from_inside_finds_the_exit(method):
    blob = lt.Blob(centers=[(0, 0, 0)], radius=1.0, method=method)
    hit = core(blob).intersect((0.2, 0.1, 0.0), (0, 0, 1))
    assert hit is not None
    assert hit[0] == pytest.approx(math.sqrt(1 - 0.05), rel=1e-7)


def two_sources(D, R=1.0, T=1.0):
    return lt.Blob(centers=[(-D / 2, 0, 0), (D / 2, 0, 0)], radius=R, threshold=T, method="exact")


@pytest.mark.parametrize("T", [1.0, 0.7])
def test_two_sources_merge_exactly_at_the_midpoint_threshold(T):
    # F(midpoint) = 2 R^2 / (D/2)^2 = 8 R^2 / D^2: the surface joins when F >= T
    R = 1.0
    D_crit = math.sqrt(8 / T) * R
    for D, joined in ((D_crit * (1 - 1e-4), True), (D_crit * (1 + 1e-4), False)):
        cs = core(two_sources(D, R, T))
        assert (cs.field(0, (0, 0, 0)) >= T) == joined
        # a ray across the waist, perpendicular to the axis, meets it only if joined
        hit = cs.intersect((0.0, -10.0, 0.0), (0, 1, 0))
        assert (hit is not None) == joined
        # the field along the axis between the sources has its minimum at the midpoint
        xs = np.linspace(-D / 2 + 0.05, D / 2 - 0.05, 201)
        f = [cs.field(0, (x, 0, 0)) for x in xs]
        assert int(np.argmin(f)) == 100


def test_exact_field_matches_the_definition():
    rng = np.random.default_rng(3)
    c = rng.normal(size=(12, 3))
    s = rng.uniform(-0.5, 2.0, size=12)
    s[0] = 1.0
    blob = lt.Blob(centers=c, radius=0.7, strengths=s, threshold=1.3, method="exact")
    cs = core(blob)
    for p in rng.normal(size=(20, 3)) * 2:
        expected = float(np.sum(s * 0.49 / np.sum((p - c) ** 2, axis=1)))
        assert cs.field(0, tuple(p)) == pytest.approx(expected, rel=1e-12)


def test_exact_hits_lie_on_the_isosurface_with_many_signed_sources():
    rng = np.random.default_rng(4)
    c = rng.uniform(-2, 2, size=(40, 3))
    s = np.where(rng.uniform(size=40) < 0.2, -0.5, 1.0)
    blob = lt.Blob(centers=c, radius=0.6, strengths=s, method="exact")
    o, d = random_rays(rng, 400, np.zeros(3), 12.0)
    t, _ = core(blob).intersect_many(o, d)
    hit = np.isfinite(t)
    assert hit.mean() > 0.3
    p = o[hit] + t[hit, None] * d[hit] / np.linalg.norm(d[hit], axis=1, keepdims=True)
    assert surface_distance(blob, p).max() < 1e-6 * 0.6


def test_zone_error_falls_monotonically_with_zones(codermind4):
    blob = codermind4.object_named("glass blob")
    errors = [blob_error(blob, z, rays=3000).relative(blob.radius) for z in (4, 10, 16, 32, 64)]
    rms = [e.rms for e in errors]
    surf = [e.surface_max for e in errors]
    assert all(a > b for a, b in zip(rms, rms[1:])), rms
    assert all(a > b for a, b in zip(surf, surf[1:])), surf
    assert surf[-1] < 0.01  # 64 zones: within 1 % of R everywhere probed
    # the tutorial's 10 zones: the surface is off by ~10-25 % of R in places
    assert 0.05 < surf[1] < 0.5


def test_zone_normals_are_the_gradient_of_the_zone_field():
    blob = lt.Blob(centers=[(-0.6, 0, 0), (0.6, 0.2, 0)], radius=0.8, zones=10)
    cs = core(blob)
    rng = np.random.default_rng(5)
    o, d = random_rays(rng, 50, np.zeros(3), 6.0)
    h = 1e-6
    checked = 0
    for oi, di in zip(o, d):
        hit = cs.intersect(tuple(oi), tuple(di))
        if hit is None:
            continue
        p = np.array(hit[2])
        g = np.array([(cs.field(0, tuple(p + h * e)) - cs.field(0, tuple(p - h * e))) / (2 * h)
                      for e in np.eye(3)])
        n = -g / np.linalg.norm(g)
        if np.allclose(n, hit[3], atol=1e-4):
            checked += 1
    # central differences across a shell boundary disagree; all others must match
    assert checked >= 0.9 * 50 * 0.5


def _true_gradient(c, w, p):
    """Gradient of F = sum w / |p - c|^2 at points p (numpy, independent)."""
    q = p[:, None, :] - c[None, :, :]
    r2 = np.sum(q * q, axis=-1)
    return np.sum((-2 * w / r2 ** 2)[..., None] * q, axis=1)


def _centre_hits(scene):
    """Double-precision hit points of the pixel-centre rays (conftest's
    independent camera model), through the kernel's batch intersection."""
    d = centre_dirs(scene).reshape(-1, 3)
    o = np.broadcast_to(np.array(scene.camera.position), d.shape)
    th, _ = build_core_scene(scene.replace(precision="double")).intersect_many(o, d)   # as core()
    return o + th[:, None] * d, np.isfinite(th)


@pytest.mark.parametrize("seed", range(6))
def test_shading_normal_is_the_true_field_gradient(seed):
    """The normal AOV of zone (4..64) and exact blobs with signed strengths
    is the normalised gradient of the TRUE field at the hit, within 1e-6 rad."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 9))
    centers = rng.uniform(-1, 1, size=(n, 3))
    strengths = rng.uniform(0.5, 1.5, size=n) * np.where(rng.uniform(size=n) < 0.25, -0.4, 1.0)
    strengths[0] = abs(strengths[0])
    method = "exact" if seed % 3 == 2 else "zones"
    zones = int(rng.choice([4, 7, 10, 23, 64]))
    blob = lt.Blob(centers=centers, strengths=strengths, radius=0.9, zones=zones, method=method,
                   material="default")
    scene = lt.Scene(width=40, height=30, camera=lt.Camera(position=(0.4, 0.9, -6), look_at=(0, 0, 0), fov=45),
                     objects=[blob])
    p, hit = _centre_hits(scene)
    aov = lt.render_aovs(scene, ("normal", "object"))
    assert np.array_equal(aov["object"].reshape(-1) == 0, hit)
    assert hit.sum() > 50
    g = _true_gradient(np.asarray(blob.centers), np.asarray(blob.strength_array()) * 0.81, p[hit])
    want = -g / np.linalg.norm(g, axis=1)[:, None]
    got = aov["normal"].reshape(-1, 3)[hit].astype(np.float64)
    ang = np.arccos(np.clip(np.sum(want * got, axis=1) / np.linalg.norm(got, axis=1), -1, 1))
    # in float the kernel's hit is the double one only to float's rounding of
    # its distance, a few u M along the ray (u = 2^-24, M the scene's
    # magnitude), and there the normal has turned by that times the surface's
    # curvature (up to about 4 per unit length on these sources)
    assert ang.max() < tol(1e-6, scene, "rounding", scale=4 * magnitude(scene)), (method, zones, ang.max())


def _neck_sweep(zones, n=400):
    """Hit points and AOV normals of a row of rays across the neck of two
    sources, looking along +z (orthographic), 0.35 R off the axis."""
    blob = lt.Blob(centers=[(-0.75, 0, 0), (0.75, 0, 0)], radius=1.0, zones=zones, material="default")
    cam = lt.Camera(projection="orthographic", width=2.0, position=(0, 0.35, -5), look_at=(0, 0.35, 0))
    scene = lt.Scene(width=n, height=1, camera=cam, objects=[blob])
    return blob, lt.render_aovs(scene, ("normal", "object"))


def _largest_to_median_jump(normals):
    ang = np.arccos(np.clip(np.sum(normals[1:] * normals[:-1], axis=1), -1, 1))
    return ang.max() / np.median(ang)


@pytest.mark.parametrize("zones", [6, 10, 64])
def test_zone_blob_normals_are_smooth_across_the_neck(zones):
    blob, aov = _neck_sweep(zones)
    assert np.all(aov["object"] == 0)  # the whole sweep is on the blob
    assert _largest_to_median_jump(aov["normal"][0].astype(np.float64)) <= 3.0
    # control: the zone field's own gradient at the same points steps at the
    # shells, which this statistic catches
    knot_y, slope, _ = lt._core.zone_table(zones)
    cs = build_core_scene(lt.Scene(objects=[blob]))
    xs = (np.arange(400) + 0.5) / 400 * 2 - 1
    o = np.stack([xs, np.full_like(xs, 0.35), np.full_like(xs, -5.0)], axis=1)
    t, _ = cs.intersect_many(o, np.tile([0.0, 0.0, 1.0], (400, 1)))
    p = o + t[:, None] * np.array([0.0, 0.0, 1.0])
    g = np.zeros_like(p)
    for c in np.asarray(blob.centers):
        q = p - c
        y = np.sum(q * q, axis=1)  # radius 1, strength 1, threshold 1
        j = np.array([np.max(np.nonzero(yy < np.asarray(knot_y))[0], initial=-1) for yy in y])
        g += np.where(j[:, None] >= 0, (np.asarray(slope)[j] * 2)[:, None] * q, 0.0)
    zone_n = -g / np.linalg.norm(g, axis=1)[:, None]
    assert _largest_to_median_jump(zone_n) > 3.0


def test_coincident_and_nearly_coincident_centres():
    for eps in (0.0, 1e-12, 1e-6):
        blob = lt.Blob(centers=[(0, 0, 0), (eps, 0, 0)], radius=1.0, method="exact")
        hit = core(blob).intersect((0.0, 0.0, -5.0), (0, 0, 1))
        # two coincident unit sources are one source of strength 2: radius sqrt(2)
        assert hit[0] == pytest.approx(5 - math.sqrt(2), rel=1e-6)
        blobz = blob.replace(method="zones")
        hitz = core(blobz).intersect((0.0, 0.0, -5.0), (0, 0, 1))
        assert np.isfinite(hitz[0]) and 5 - 1.5 < hitz[0] < 5 - 1.3


@pytest.mark.parametrize("method", ["zones", "exact"])
@pytest.mark.parametrize("scale", [1e-6, 1e6])
def test_tiny_and_huge_radius_give_finite_images(method, scale):
    blob = lt.Blob(centers=[(-0.6 * scale, 0, 0), (0.6 * scale, 0, 0)], radius=0.8 * scale, method=method)
    scene = lt.Scene(width=24, height=16, camera=lt.Camera(position=(0, 0, -5 * scale), look_at=(0, 0, 0)),
                     objects=[blob], lights=[lt.PointLight(position=(3 * scale, 3 * scale, -5 * scale))],
                     environment=lt.Environment.constant(0.25))
    r = lt.Renderer(scene).step(2)
    img = r.image
    assert np.isfinite(img).all() and r.nonfinite == 0
    obj = lt.render_aovs(scene, ("object",))["object"]
    assert obj[8, 12] == 0 and obj[0, 0] == -1
    assert img[8, 12, 0] > 0.25  # lit, brighter than the background


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_camera_inside_a_glass_blob(method):
    glass = lt.Material(ior=1.5, reflection=1.0, transmission=1.0)
    blob = lt.Blob(centers=[(0, 0, 0), (0.5, 0, 0)], radius=1.0, method=method, material="glass")
    scene = lt.Scene(width=16, height=12, camera=lt.Camera(position=(0.2, 0, 0), look_at=(0.2, 0, 1)),
                     materials={"glass": glass}, objects=[blob], environment=lt.Environment.constant(1.0))
    r = lt.Renderer(scene).step(8)
    # white furnace from inside: every path weight is 1
    assert r.nonfinite == 0
    np.testing.assert_allclose(r.image, 1.0, atol=1e-6)


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_grazing_rays_hit_or_miss_sensibly(method):
    blob = lt.Blob(centers=[(0, 0, 0)], radius=1.0, method=method)
    cs = core(blob)
    for off, expect in ((1 - 1e-9, True), (1 - 1e-6, True), (1 + 1e-9, False), (1 + 1e-6, False)):
        hit = cs.intersect((off, 0.0, -3.0), (0, 0, 1))
        assert (hit is not None) == expect, off
        if hit is not None:
            assert np.isfinite(hit[0]) and 2.9 < hit[0] < 3.0


# --- exact method: rigour against brute force, and the large sheet ---------

def _field(c, w, p):
    """Normalised exact field sum w_i / |p - c_i|^2 at points p (m, 3)."""
    q = p[:, None, :] - c[None]
    with np.errstate(divide="ignore"):  # samples on a source centre: +-inf, as the field
        return (w / np.einsum("mnk,mnk->mn", q, q)).sum(axis=1)


def _brute_first_crossing(c, w, o, d, length, h, inside):
    """First crossing along o + t d, t in [0, length], sampled every h and
    bisected on the exact field; and the length of the crossed run sampled."""
    ts = np.arange(0.0, length, h)
    f = _field(c, w, o + ts[:, None] * d)
    past = f <= 1 if inside else f >= 1
    k = np.flatnonzero(past)
    if not k.size:
        return math.inf, 0.0
    k = int(k[0])
    if k == 0:
        return 0.0, math.inf
    a, b = ts[k - 1], ts[k]
    for _ in range(60):
        m = 0.5 * (a + b)
        fm = _field(c, w, (o + m * d)[None])[0]
        if (fm <= 1) if inside else (fm >= 1):
            b = m
        else:
            a = m
    rest = np.flatnonzero(~past[k:])
    return b, (rest[0] * h if rest.size else math.inf)


def _check_against_brute_force(blob, o, d, length, h):
    c = np.asarray(blob.centers, float)
    s = blob.strength_array()
    w = s * blob.radius ** 2 / blob.threshold
    tol = 1e-8 * blob.radius * math.sqrt(np.abs(s).min() / blob.threshold)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    te, _ = core(blob).intersect_many(o, d)
    for i in range(len(o)):
        inside = _field(c, w, o[i][None])[0] > 1
        tb, _ = _brute_first_crossing(c, w, o[i], d[i], length, h, inside)
        if math.isfinite(tb):
            # the exact method never reports a sampled crossing late or missing
            assert te[i] <= tb + 2 * tol, (i, te[i], tb)
        if math.isfinite(te[i]) and te[i] < tb - 2 * tol:
            # an earlier crossing the sampling stepped over: it must be real,
            # the returned point just past the surface
            fe = _field(c, w, (o[i] + te[i] * d[i])[None])[0]
            assert (fe <= 1 + 1e-9) if inside else (fe >= 1 - 1e-9), (i, te[i], fe)
        if math.isfinite(te[i]) and math.isfinite(tb):
            assert abs(te[i] - tb) <= 2 * tol or te[i] < tb, (i, te[i], tb)
    return te


def _signed_cluster(rng, n, scale):
    """n sources around the origin at `scale`, ~25 % of them negative (the
    first positive), as centres and strengths."""
    c = rng.normal(size=(n, 3)) * scale
    s = rng.uniform(0.3, 2.0, size=n)
    neg = rng.uniform(size=n) < 0.25
    s[neg] *= -rng.uniform(0.2, 1.0, size=neg.sum())
    s[0] = abs(s[0]) + 0.5
    return c, s


def _rays_out_and_in(rng, c, scale, m, reach):
    """m rays at a cluster: from `reach` scales away towards a random
    source, the first three from inside, next to one."""
    u = rng.normal(size=(m, 3))
    o = c.mean(axis=0) + reach * scale * u / np.linalg.norm(u, axis=1, keepdims=True)
    target = c[rng.integers(0, len(c), size=m)] + rng.normal(size=(m, 3)) * 0.5 * scale
    o[:3] = target[:3] + rng.normal(size=(3, 3)) * 0.1 * scale  # inside, near a source
    target[:3] = o[:3] + rng.normal(size=(3, 3))
    return o, target - o


def _zone_field(c, s, radius, threshold, n, p):
    """The zone approximation's field at points p (m, 3), from its
    definition (docs/conventions.md): per source sign(s) g_n(y), y = T |p -
    c|^2 / (|s| R^2), g_n the line through (n/k, k/n) for k = 2..n and (n, 0),
    zero for y >= n and extended linearly below y = 1."""
    q = p[:, None, :] - c[None]
    y = threshold * np.einsum("mnk,mnk->mn", q, q) / (np.abs(s) * radius ** 2)
    ky = n / np.arange(n, 0, -1)                        # 1, n/(n-1), ..., n (increasing)
    kv = np.r_[np.arange(n, 1, -1) / n, 0.0]            # 1, (n-1)/n, ..., 2/n, 0
    g = np.interp(y, ky, kv, right=0.0)
    below = y < 1
    g[below] = 1 + (y[below] - 1) * (kv[1] - kv[0]) / (ky[1] - ky[0])
    return (np.sign(s) * g).sum(axis=1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_zone_first_hit_matches_brute_force_with_signed_sources(seed):
    # the zone march against its own field sampled densely and bisected:
    # clusters of 2..30 signed sources (through the direct loop, the boxes,
    # the merge of up to 8 sources' crossings and the sort of more), 3..37
    # zones, rays from outside and from inside. The march's root is never
    # late, never missing, and where it is earlier than the sampling it is a
    # real crossing (the field 1 there).
    rng = np.random.default_rng(300 + seed)
    for _ in range(5):
        n = int(rng.integers(2, 31))
        zones = int(rng.choice([3, 10, 37]))
        scale = 10.0 ** rng.uniform(-2, 2)
        c, s = _signed_cluster(rng, n, scale)
        T = rng.uniform(0.5, 2.0)
        blob = lt.Blob(centers=c, radius=0.7 * scale, strengths=s, threshold=T, zones=zones)
        m = 12
        o, d = _rays_out_and_in(rng, c, scale, m, 8)
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        te, _ = core(blob).intersect_many(o, d)
        h, length, tol = 1e-3 * scale, 18 * scale, 1e-9 * scale
        ts = np.arange(0.0, length, h)
        for i in range(m):
            f = _zone_field(c, s, blob.radius, T, zones, o[i] + ts[:, None] * d[i]) - 1
            k = np.flatnonzero(np.sign(f[1:]) != np.sign(f[:-1]))
            tb = math.inf
            if k.size:
                a, b = ts[k[0]], ts[k[0] + 1]
                fa = f[k[0]]
                for _ in range(80):
                    mid = 0.5 * (a + b)
                    fm = _zone_field(c, s, blob.radius, T, zones, (o[i] + mid * d[i])[None])[0] - 1
                    a, b, fa = (mid, b, fm) if np.sign(fm) == np.sign(fa) else (a, mid, fa)
                tb = 0.5 * (a + b)
            if math.isfinite(tb):
                assert te[i] <= tb + tol, (i, te[i], tb)
            if math.isfinite(te[i]) and not abs(te[i] - tb) <= tol:
                fe = _zone_field(c, s, blob.radius, T, zones, (o[i] + te[i] * d[i])[None])[0]
                assert abs(fe - 1) <= 1e-9, (i, te[i], tb, fe)


@pytest.mark.parametrize("zones", [2, 10, 64])
def test_zone_rays_just_past_a_sphere_miss_and_just_inside_hit(zones):
    # A single source is exactly the sphere y = 1 for any number of zones.
    # Rays passing its centre at (1 +- 1e-7) R: the outer ones miss (the
    # march's bound of the field along the ray, 1 - 2e-7 (n-1)/n, is below
    # 1), the inner ones hit, where the sphere is.
    rng = np.random.default_rng(zones)
    R, centre = 3.0, np.array([0.5, -1.0, 2.0])
    blob = lt.Blob(centers=[centre.tolist()], radius=R, zones=zones)
    u = rng.normal(size=(40, 3))
    d = u / np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(d, rng.normal(size=(40, 3)))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    for rel, hits in ((1 + 1e-7, False), (1 - 1e-7, True)):
        o = centre + rel * R * v - 20 * d
        t, _ = core(blob).intersect_many(o, d)
        if hits:
            expect = 20 - R * math.sqrt(1 - rel * rel)
            assert np.allclose(t, expect, rtol=0, atol=1e-9 * 20), (t - expect)
        else:
            assert np.all(np.isinf(t)), t


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_exact_first_hit_matches_brute_force_with_signed_sources(seed):
    # random clusters with ~25 % negative sources, at scales 1e-3 .. 1e3,
    # rays from outside and from inside (starting next to a source)
    rng = np.random.default_rng(100 + seed)
    for _ in range(4):
        n = int(rng.integers(2, 16))
        scale = 10.0 ** rng.uniform(-3, 3)
        c, s = _signed_cluster(rng, n, scale)
        blob = lt.Blob(centers=c, radius=0.7 * scale, strengths=s, threshold=rng.uniform(0.5, 2.0),
                       method="exact")
        o, d = _rays_out_and_in(rng, c, scale, 10, 6)
        _check_against_brute_force(blob, o, d, 14 * scale, 2e-4 * scale)


@pytest.mark.parametrize("seed", [0, 1])
def test_exact_first_hit_matches_brute_force_in_a_deep_source_tree(seed):
    # 200 signed sources (a 13-leaf tree): the segment bounds of the march are
    # re-bounded lists of nodes and sources, settled and opened as the
    # segments halve; rays cross the cloud, four start inside it
    rng = np.random.default_rng(200 + seed)
    n = 200
    c = rng.normal(size=(n, 3))
    c *= rng.uniform(0, 1, size=(n, 1)) ** (1 / 3) / np.linalg.norm(c, axis=1, keepdims=True)
    s = rng.uniform(0.5, 2.0, size=n)
    neg = rng.uniform(size=n) < 0.2
    s[neg] *= -rng.uniform(0.2, 1.0, size=neg.sum())
    blob = lt.Blob(centers=c, radius=0.6 / math.sqrt(n), strengths=s, method="exact")  # far field ~0.5
    m = 12
    u = rng.normal(size=(m, 3))
    o = 1.3 * u / np.linalg.norm(u, axis=1, keepdims=True)
    target = c[rng.integers(0, n, size=m)] + rng.normal(size=(m, 3)) * 0.02
    inside = np.flatnonzero(s > 0)[:4]
    o[:4] = c[inside] + rng.normal(size=(4, 3)) * 0.002
    te = _check_against_brute_force(blob, o, target - o, 2.6, 2.5e-4)
    assert np.isfinite(te).sum() >= m // 2  # most rays aimed at a source hit


def test_exact_finds_a_thin_neck_and_a_negative_dimple():
    # two unit sources just closer than the merging distance: a neck of
    # radius ~ D sqrt(eps) at the midpoint; rays across the waist at offsets
    # inside and outside the neck
    D = math.sqrt(8.0) * (1 - 1e-4)
    neck = lt.Blob(centers=[(-D / 2, 0, 0), (D / 2, 0, 0)], radius=1.0, method="exact")
    off = np.linspace(-0.03, 0.03, 25)  # the neck radius is sqrt(2 - D^2/4) ~ 0.02
    o = np.stack([np.zeros_like(off), np.full_like(off, -3.0), off], axis=1)
    d = np.tile([0.0, 1.0, 0.0], (len(off), 1))
    te = _check_against_brute_force(neck, o, d, 6.0, 1e-4)
    assert np.isfinite(te).sum() >= 3 and not np.isfinite(te).all()  # the neck is hit, but only near the axis
    # a negative source just under the surface of a positive one: a dimple
    dimple = lt.Blob(centers=[(0, 0, 0), (0, 0, -1.1)], radius=1.0, strengths=[1.5, -0.05], method="exact")
    xs = np.linspace(-0.4, 0.4, 21)
    o = np.stack([xs, np.zeros_like(xs), np.full_like(xs, -4.0)], axis=1)
    d = np.tile([0.0, 0.0, 1.0], (len(xs), 1))
    te = _check_against_brute_force(dimple, o, d, 8.0, 1e-4)
    assert np.isfinite(te).all()


def test_exact_agrees_with_64_zones_on_a_sheet_of_10000_sources():
    # the benchmark's sheet (benchmarks/blob_scaling.py): the old exact march
    # hit its iteration cap here and reported every ray as a miss
    from lentis.generators import random_blob
    blob = random_blob(10_000, seed=1, method="exact", spacing=8)
    R = blob.radius
    rng = np.random.default_rng(7)
    c = np.asarray(blob.centers)
    target = rng.uniform(c.min(axis=0), c.max(axis=0), size=(1500, 3))
    target[:, 1] = 0.0
    o = target + np.array([0.3, 1.0, -0.4]) * (20 * R)
    d = target - o
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    te, _ = core(blob).intersect_many(o, d)
    tz, _ = core(blob.replace(method="zones", zones=64)).intersect_many(o, d)
    he, hz = np.isfinite(te), np.isfinite(tz)
    assert he.mean() > 0.05 and hz.mean() > 0.04
    # zones cut each source's field off at 8 R; in a sheet the cut tails add
    # up (~0.3 of the threshold here), so the zone surface lies inside the
    # exact one, by ~0.3 R: it misses some exact hits and hits later. Hit or
    # miss still agrees on nearly all rays, and the exact hit comes first
    assert (he == hz).mean() > 0.95
    assert (hz & ~he).mean() < 0.005
    both = he & hz
    dt = (tz[both] - te[both]) / R
    assert np.all(dt > -1e-6) and np.median(dt) < 0.5
    # where they disagree, the exact answer is the true field's: exact hits
    # are on the surface, exact misses stay below the threshold along the ray
    w = blob.strength_array() * R ** 2 / blob.threshold
    for i in np.flatnonzero(he & ~hz)[:10]:
        p = o[i] + te[i] * d[i]
        assert abs(_field(c, w, p[None])[0] - 1) < 1e-6
    for i in np.flatnonzero(hz & ~he)[:5]:
        ts = np.linspace(tz[i] - 2 * R, tz[i] + 2 * R, 801)
        assert _field(c, w, o[i] + ts[:, None] * d[i]).max() < 1


def test_exact_blob_render_is_the_same_for_any_thread_count():
    # the exact method's per-ray lists live in per-thread scratch buffers that
    # are reused from ray to ray: nothing of one ray may leak into the next,
    # or the image would depend on which thread traced which tile
    scene = lt.generators.random_blobs(300, seed=3, width=40, height=30, method="exact")
    a, stats = lt.render(scene, spp=2, seed=1, threads=1, return_stats=True)
    assert stats["unresolved"] == 0 and stats["nonfinite"] == 0  # no ray gave up at the iteration cap
    b = lt.render(scene, spp=2, seed=1, threads=2)
    c = lt.render(scene, spp=2, seed=1, threads=3)
    assert np.array_equal(a, b) and np.array_equal(a, c)
    aov = lt.render_aovs(scene)
    assert np.isfinite(a).all() and (aov["object"] == 1).mean() > 0.05  # objects: floor, blobs


def test_rays_given_up_by_the_kernel_are_reported_not_silent():
    # the cap is unreachable in practice, so the kernel's report is faked at
    # the boundary: a pass that says 3 rays were given up must warn and count
    scene = lt.Scene(width=4, height=3, objects=[lt.Blob(centers=[(0, 0, 0)], radius=1.0, method="exact")])
    r = lt.Renderer(scene, threads=1)
    real = r._core

    class Reporting:
        def __getattr__(self, name):
            return getattr(real, name)

        def render_pass(self, *args, **kwargs):
            stats = dict(real.render_pass(*args, **kwargs))
            assert stats["unresolved"] == 0
            stats["unresolved"] = 3
            return stats

    r._core = Reporting()
    with pytest.warns(RuntimeWarning, match="3 rays reached the exact blob's iteration cap"):
        r.step(2)
    assert r.unresolved == 3


def test_a_negligible_source_does_not_stall_the_exact_march():
    # found by the property test once rays that give up were reported: a
    # source of strength -2.2e-308 has a sphere 1e-154 as large as the others,
    # and the march's step scale (the smallest source radius) shrank to it, so
    # rays ran into the iteration cap and became misses. The step scale is now
    # floored at 1e-6 of the largest source radius.
    blob = lt.Blob(centers=[(1.448, 0.0, 1.1), (0.1243, -0.4346, 0.0), (0.0722, 0.0, -1.0389),
                            (-0.3333, 0.5306, 1.6559)], radius=0.7886,
                   strengths=[1.506, 1.431, 1.623, -2.2250738585072014e-308], threshold=1.591, method="exact")
    cam = lt.Camera(position=(-3.15, 0.537, 0.812), look_at=(-0.158, 0.126, 0.0), fov=37.7, aperture=0.2325)
    scene = lt.Scene(width=8, height=6, camera=cam, objects=[blob],
                     lights=[lt.PointLight((1.0, 4.0, -2.0), intensity=1.0)])
    img, stats = lt.render(scene, spp=2, seed=31, threads=1, return_stats=True)
    assert stats["unresolved"] == 0
    assert (lt.render_aovs(scene)["object"] == 0).mean() > 0.5
    # the default tolerance follows the floored scale, not the 1e-162 the
    # negligible source alone would give
    t, _, gave_up = build_core_scene(scene).intersect_many(np.array([cam.position]), np.array([[3.15, -0.5, -0.4]]),
                                                           report=True)
    assert np.isfinite(t).all() and gave_up == 0
