"""The zone march's culling tree (cpp/shapes/blob_boxes.hpp) never drops a
source a ray meets: the first zone-surface crossing of many rays through deep
trees, on axis-aligned and grazing rays and far from the origin, against an
independent numpy evaluation of the zone field along each ray.

The zone field is rebuilt here from the tutorial's construction (knots y = N/k
with values k/N, k = 2..N, zero from y = N outwards, the innermost piece
extended linearly; docs/conventions.md), not from the kernel's table.
"""

import numpy as np
import pytest

import lentis as lt
from lentis.render import build_core_scene


def zone_g(y, n):
    """The tutorial's piecewise-linear stand-in for 1/y with n zones."""
    ky = n / np.arange(1, n + 1)                       # y at the knots, decreasing: n, n/2, ..., 1
    kv = np.r_[0.0, np.arange(2, n + 1) / n]           # values 0, 2/n, ..., 1
    y = np.asarray(y, dtype=np.float64)
    out = np.zeros_like(y)
    inside = y < n
    # np.interp wants increasing abscissae; below y = 1 the last piece extends linearly
    out[inside] = np.interp(y[inside], ky[::-1], kv[::-1])
    low = inside & (y < 1)
    slope = (kv[-1] - kv[-2]) / (ky[-1] - ky[-2])
    out[low] = kv[-1] + slope * (y[low] - 1)
    return out


def first_crossing(c, s, R, T, n, o, d, length, steps):
    """First sample of the ray o + t d, t in [0, length], where the zone field
    minus T changes sign from its value at t = 0 (numpy, sources near the ray only)."""
    rel = c - o
    tc = rel @ d
    miss2 = np.sum((rel - tc[:, None] * d) ** 2, axis=1)
    reach2 = n * np.abs(s) * R * R / T
    near = miss2 < reach2 * (1 + 1e-9)
    t = np.linspace(0.0, length, steps)
    if not near.any():
        return np.inf, t[1] - t[0]
    p = o + t[:, None] * d
    q = p[:, None, :] - c[near][None]
    y = np.sum(q * q, axis=2) * T / (np.abs(s[near]) * R * R)
    f = np.sum(np.sign(s[near]) * zone_g(y, n), axis=1) - 1.0
    first = np.nonzero(np.sign(f) != np.sign(f[0]))[0]
    return (t[first[0]] if len(first) else np.inf), t[1] - t[0]


def check(blob, o, d, length, steps=20000):
    cs = build_core_scene(lt.Scene(objects=[blob], precision="double"))
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    t, _ = cs.intersect_many(o, d)
    c = np.asarray(blob.centers, dtype=np.float64)
    s = np.broadcast_to(np.asarray(1.0 if blob.strengths is None else blob.strengths, dtype=np.float64), (len(c),))
    found = 0
    for i in range(len(o)):
        tb, h = first_crossing(c, s, blob.radius, blob.threshold, blob.zones, o[i], d[i], length, steps)
        if np.isfinite(tb):
            found += 1
            # a source dropped by the culling shows as a missed or a late hit
            assert t[i] <= tb + 1e-9 * length, (i, t[i], tb)
            assert t[i] >= tb - h - 1e-9 * length, (i, t[i], tb)
    return found


@pytest.mark.parametrize("offset", [0.0, 1e4])
def test_zone_hits_through_a_deep_tree_match_the_numpy_field(offset):
    rng = np.random.default_rng(3)
    n = 3000
    c = rng.normal(size=(n, 3))
    c *= (rng.uniform(0, 1, size=(n, 1)) ** (1 / 3)) / np.linalg.norm(c, axis=1, keepdims=True)
    c += offset
    s = rng.choice([1.0, 1.0, 1.0, -0.5], size=n)
    blob = lt.Blob(centers=c, strengths=s, radius=0.03, zones=10)
    m = 240
    target = c[rng.integers(0, n, size=m)] + rng.normal(size=(m, 3)) * 0.02
    dirs = rng.normal(size=(m, 3))
    # axis-aligned and two-axis rays: zero direction components
    axes = np.eye(3)
    dirs[:60] = axes[np.arange(60) % 3] * rng.choice([-1.0, 1.0], size=(60, 1))
    dirs[60:90, rng.integers(0, 3)] = 0.0
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    o = target - 2.5 * dirs
    o[:10] = c[:10] + 0.001  # starting inside a source
    found = check(blob, o, dirs, length=5.0)
    assert found > m // 3  # most rays meet the surface


def test_rays_along_box_faces_are_not_culled():
    """Sources on a lattice: rays running exactly along the faces and edges of
    the leaves' boxes (tangent to the zone spheres' bounds) still find the
    surface where the numpy field says it is."""
    g = np.arange(8, dtype=np.float64)
    c = np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    R = 0.2
    blob = lt.Blob(centers=c, radius=R, zones=10)
    reach = R * np.sqrt(10)
    rows = []
    for k in range(8):
        for off in (0.0, R * 0.999, reach * (1 - 1e-12), reach * (1 + 1e-9)):
            rows.append(((-3.0, k + off, 3.0), (1.0, 0.0, 0.0)))
            rows.append(((3.0 + off, -3.0, k), (0.0, 1.0, 0.0)))
            rows.append(((k, 3.0, -3.0 - off), (0.0, 0.0, 1.0)))
    o = np.array([r[0] for r in rows])
    d = np.array([r[1] for r in rows])
    found = check(blob, o, d, length=14.0, steps=40000)
    assert found >= 3 * 8 * 2
