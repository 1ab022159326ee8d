"""The blob's far-field evaluation through the source tree (cpp/shapes/blob_far.hpp):
its stated error bounds hold against the O(N) sums (numpy, independent) on
random signed clouds, it meets the accuracy it is asked for, and the shading
normals of large blobs stay the true field's gradient within the stated 1e-3 rad."""

import numpy as np
import pytest

import lentis as lt
from lentis.render import build_core_scene

from conftest import centre_dirs


def core(blob):
    return build_core_scene(lt.Scene(objects=[blob], precision="double"))


def true_field(c, w, p):
    """F, grad F and the sums of |terms| at one point (numpy, O(N))."""
    q = p[None, :] - c
    r2 = np.sum(q * q, axis=1)
    f = np.sum(w / r2)
    g = np.sum((-2 * w / r2 ** 2)[:, None] * q, axis=0)
    return f, g, np.sum(np.abs(w) / r2), np.sum(2 * np.abs(w) / r2 ** 1.5)


def signed_cloud(seed, n):
    """n sources in a clumpy cloud (a few Gaussian clusters and a uniform
    background), a third of them negative, strengths spread over a decade."""
    rng = np.random.default_rng(seed)
    k = rng.integers(2, 6)
    centres = rng.uniform(-1, 1, size=(k, 3))
    which = rng.integers(0, k + 1, size=n)
    c = np.where((which < k)[:, None], centres[np.minimum(which, k - 1)] + rng.normal(size=(n, 3)) * 0.15,
                 rng.uniform(-1.2, 1.2, size=(n, 3)))
    s = rng.uniform(0.3, 3.0, size=n) * np.where(rng.uniform(size=n) < 1 / 3, -1.0, 1.0)
    s[0] = abs(s[0])
    return c, s


def probe_points(rng, c, m):
    """Points at all distances: next to sources, inside the cloud, outside it, far away."""
    near = c[rng.integers(0, len(c), m)] + rng.normal(size=(m, 3)) * 0.02
    inside = rng.uniform(-1, 1, size=(m, 3))
    out = rng.normal(size=(m, 3))
    out *= (rng.uniform(1.5, 30, size=(m, 1))) / np.linalg.norm(out, axis=1, keepdims=True)
    return np.concatenate([near, inside, out])


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("method", ["zones", "exact"])
def test_far_field_bounds_hold_against_the_direct_sum(seed, method):
    # (the tree answers from 8,192 sources: Blob::kFarMin; from 65,536 its
    # halves are built on two threads: SphereTree::kParallelMin)
    n = [20_000, 30_000, 17_000, 45_000, 70_000][seed]
    c, s = signed_cloud(seed, n)
    R, T = 0.05, 1.3
    blob = lt.Blob(centers=c, strengths=s, radius=R, threshold=T, method=method)
    cs = core(blob)
    w = s * R ** 2  # the field before the threshold: cs.far_field reports F, not F / T
    rng = np.random.default_rng(50 + seed)
    used_tree = 0
    for p in probe_points(rng, c, 8):
        f_true, g_true, f_mag, g_mag = true_field(c, w, p)
        # numpy's own rounding of the sums it is compared with
        f_slack, g_slack = 1e-14 * f_mag, 1e-14 * g_mag
        for rel in (1e-1, 1e-3, 1e-6):
            for gradient in (True, False):
                r = cs.far_field(blob=0, point=tuple(p), rel=rel, gradient=gradient)
                g = np.array(r["g"])
                assert abs(r["f"] - f_true) <= r["f_err"] + f_slack, (p, rel, r)
                assert np.linalg.norm(g - g_true) <= r["g_err"] + g_slack, (p, rel, r)
                # what was asked for is delivered (the O(N) fallback is exact to rounding)
                if gradient:
                    assert r["g_err"] <= rel * np.linalg.norm(g) + 1e-12 * g_mag
                else:
                    assert r["f_err"] <= rel * f_mag * (1 + 1e-9) + 1e-12 * f_mag
                used_tree += not r["exact"]
    assert used_tree > 0  # the tree answered some of them (not only the O(N) fallback)


def test_far_field_bound_is_a_bound_not_a_guess():
    """Far from a tight cluster the monopole is accurate, and the bound is
    within a few orders of the true error (it is rigorous, not loose by
    construction): the bound of the field error shrinks like (rho / D)^2."""
    rng = np.random.default_rng(9)
    n = 20_000
    c = rng.normal(size=(n, 3)) * 0.1
    s = rng.uniform(0.5, 1.5, size=n) * np.where(rng.uniform(size=n) < 0.3, -1.0, 1.0)
    s[0] = 1.0
    blob = lt.Blob(centers=c, strengths=s, radius=0.02)
    cs = core(blob)
    w = s * 0.02 ** 2
    errs = []
    for D in (2.0, 4.0, 8.0):
        p = np.array([D, 0.3 * D, -0.2 * D])
        r = cs.far_field(blob=0, point=tuple(p), rel=0.5, gradient=False)
        f_true = true_field(c, w, p)[0]
        assert not r["exact"] and r["visits"] >= 1
        assert abs(r["f"] - f_true) <= r["f_err"]
        errs.append(r["f_err"] / np.sum(np.abs(w)) * np.linalg.norm(p) ** 2)  # relative to the monopole
    # second order in rho / D: doubling D divides the relative bound by about 4
    assert errs[1] < errs[0] / 3 and errs[2] < errs[1] / 3


@pytest.mark.parametrize("method", ["zones", "exact"])
def test_large_blob_shading_normals_are_the_true_gradient(method):
    """A 20,000-source signed cloud (the tree answers the normals): the normal
    AOV is the normalised true gradient at the hit within the stated 1e-3 rad
    (Blob::kNormalRel; blobs under 8,192 sources are summed exactly)."""
    rng = np.random.default_rng(4)
    n = 20_000
    c = rng.normal(size=(n, 3)) * 0.5
    s = rng.uniform(0.5, 1.5, size=n) * np.where(rng.uniform(size=n) < 0.2, -0.5, 1.0)
    s[0] = 1.0
    R = 0.6 / np.sqrt(n)
    blob = lt.Blob(centers=c, strengths=s, radius=R, method=method, material="default")
    scene = lt.Scene(width=24, height=18, precision="double",
                     camera=lt.Camera(position=(0.3, 0.5, -4), look_at=(0, 0, 0), fov=40), objects=[blob])
    d = centre_dirs(scene).reshape(-1, 3)
    o = np.broadcast_to(np.array(scene.camera.position), d.shape)
    th, _ = build_core_scene(scene).intersect_many(o, d)
    hit = np.isfinite(th)
    assert hit.sum() > 40
    p = o[hit] + th[hit, None] * d[hit]
    aov = lt.render_aovs(scene, ("normal",))
    got = aov["normal"].reshape(-1, 3)[hit].astype(np.float64)
    w = s * R ** 2
    want = np.array([-true_field(c, w, q)[1] for q in p])
    want /= np.linalg.norm(want, axis=1, keepdims=True)
    ang = np.arccos(np.clip(np.sum(want * got, axis=1) / np.linalg.norm(got, axis=1), -1, 1))
    assert ang.max() < 1e-3, ang.max()
