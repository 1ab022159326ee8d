"""Procedural textures: Ken Perlin's improved noise against an independent
numpy implementation, the tutorial's unclamped turbulence blend, and the
texture frame."""

from __future__ import annotations

import numpy as np
import pytest

import lentis as lt
from lentis.studies import perlin_noise

from conftest import tol

# Ken Perlin's permutation (reference implementation of improved noise, 2002)
PERM = np.array([
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30, 69, 142, 8, 99,
    37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94, 252, 219, 203, 117, 35, 11, 32,
    57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171, 168, 68, 175, 74, 165, 71, 134, 139, 48, 27,
    166, 77, 146, 158, 231, 83, 111, 229, 122, 60, 211, 133, 230, 220, 105, 92, 41, 55, 46, 245, 40, 244, 102,
    143, 54, 65, 25, 63, 161, 1, 216, 80, 73, 209, 76, 132, 187, 208, 89, 18, 169, 200, 196, 135, 130, 116,
    188, 159, 86, 164, 100, 109, 198, 173, 186, 3, 64, 52, 217, 226, 250, 124, 123, 5, 202, 38, 147, 118, 126,
    255, 82, 85, 212, 207, 206, 59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213, 119, 248, 152,
    2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43, 172, 9, 129, 22, 39, 253, 19, 98, 108, 110, 79, 113,
    224, 232, 178, 185, 112, 104, 218, 246, 97, 228, 251, 34, 242, 193, 238, 210, 144, 12, 191, 179, 162, 241,
    81, 51, 145, 235, 249, 14, 239, 107, 49, 192, 214, 31, 181, 199, 106, 157, 184, 84, 204, 176, 115, 121,
    50, 45, 127, 4, 150, 254, 138, 236, 205, 93, 222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215,
    61, 156, 180])
P = np.concatenate([PERM, PERM])


def _grad(h, x, y, z):
    """The paper's listing: u = h<8||h==12||h==13 ? x : y, v = h<4||h==12||h==13 ? y : z."""
    h = h & 15
    pair = (h == 12) | (h == 13)
    u = np.where((h < 8) | pair, x, y)
    v = np.where((h < 4) | pair, y, z)
    return np.where(h & 1, -u, u) + np.where(h & 2, -v, v)


def reference_noise(p: np.ndarray) -> np.ndarray:
    x, y, z = p[:, 0].copy(), p[:, 1].copy(), p[:, 2].copy()
    fx, fy, fz = np.floor(x), np.floor(y), np.floor(z)
    X, Y, Z = (fx.astype(np.int64) & 255), (fy.astype(np.int64) & 255), (fz.astype(np.int64) & 255)
    x, y, z = x - fx, y - fy, z - fz
    fade = lambda t: t * t * t * (t * (t * 6 - 15) + 10)  # noqa: E731
    lerp = lambda t, a, b: a + t * (b - a)  # noqa: E731
    u, v, w = fade(x), fade(y), fade(z)
    A = P[X] + Y; AA = P[A] + Z; AB = P[A + 1] + Z  # noqa: E702
    B = P[X + 1] + Y; BA = P[B] + Z; BB = P[B + 1] + Z  # noqa: E702
    return lerp(w, lerp(v, lerp(u, _grad(P[AA], x, y, z), _grad(P[BA], x - 1, y, z)),
                        lerp(u, _grad(P[AB], x, y - 1, z), _grad(P[BB], x - 1, y - 1, z))),
                lerp(v, lerp(u, _grad(P[AA + 1], x, y, z - 1), _grad(P[BA + 1], x - 1, y, z - 1)),
                        lerp(u, _grad(P[AB + 1], x, y - 1, z - 1), _grad(P[BB + 1], x - 1, y - 1, z - 1))))


def test_permutation_is_perlins():
    assert sorted(PERM.tolist()) == list(range(256))


def test_noise_equals_perlins_reference_at_10000_points():
    rng = np.random.default_rng(11)
    pts = np.concatenate([rng.uniform(-300, 300, size=(5000, 3)),        # many lattice cells, negatives
                          rng.uniform(-2, 2, size=(4000, 3)),            # near the origin
                          np.round(rng.uniform(-50, 50, size=(1000, 3)) * 4) / 4])  # on lattice planes
    got, want = perlin_noise(pts), reference_noise(pts)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert np.abs(want).max() > 0.5  # not a degenerate comparison
    # zero on the integer lattice
    lattice = rng.integers(-1000, 1000, size=(100, 3)).astype(float)
    assert np.all(perlin_noise(lattice) == 0.0)


def test_turbulence_is_the_tutorial_sum_in_every_kernel_module():
    """Levels 1-9 of |noise(level f q)| / level; the AVX-512 module takes eight levels in
    vector lanes. Every module gives the sum to 1e-12, and an unfused one the baseline's
    bits (coordinates past 2^51, where the lattice index leaves the integer path, go
    through the scalar sum in every module)."""
    from lentis import _native
    rng = np.random.default_rng(12)
    pts = np.concatenate([rng.uniform(-40, 40, size=(3000, 3)), rng.uniform(-1, 1, size=(500, 3)),
                          [[3e14, -2.0, 1.0], [1e17, 5.0, -7.0]]])
    freq = 1.7
    want = sum(np.abs(reference_noise(level * freq * pts)) / level for level in range(1, 10))
    got = {isa: _native.load(isa).turbulence(pts, freq)
           for isa in _native.isas_built() if isa in _native.isas_supported()}
    for isa, g in got.items():
        np.testing.assert_allclose(g[:-1], want[:-1], rtol=0, atol=1e-12, err_msg=isa)
        if not _native.load(isa).FUSED:           # (the fused modules round their own way)
            assert g.tobytes() == got["baseline"].tobytes(), isa
    assert want.max() > 1.0  # the sum passes 1 (the tutorial extrapolates)


def test_noise_rejects_bad_points():
    with pytest.raises(ValueError, match="points"):
        perlin_noise(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="points"):
        perlin_noise([[0.0, np.nan, 0.0]])


CARD_Z = 2.3


def _flat_card(material: lt.Material, width=48, height=36):
    """A plane z = CARD_Z facing the camera, lit by a light at the eye, so a
    pixel's radiance is albedo * (n . l) at its hit point."""
    cam = lt.Camera(position=(0.0, 0.0, CARD_Z - 10.0), look_at=(0.0, 0.0, CARD_Z), fov=30)
    return lt.Scene(width=width, height=height, camera=cam, materials={"card": material},
                    objects=[lt.Plane((0, 0, CARD_Z), (0, 0, -1), "card")],
                    lights=[lt.PointLight(cam.position, intensity=1.0)])


def _centre_paths(scene, n, seed=0):
    """Radiance and hit point of the centre rays of n random pixels."""
    rng = np.random.default_rng(seed)
    out = []
    for i, j in zip(rng.integers(0, scene.width, n), rng.integers(0, scene.height, n)):
        path = lt.trace_path(scene, (i + 0.5, j + 0.5))
        (vert,) = path["vertices"]
        assert vert["event"] == "shade"
        out.append((np.array(path["radiance"]), np.array(vert["point"]), np.array(vert["normal"])))
    return out


def _turbulence(q, freq):
    return sum(np.abs(reference_noise(level * freq * q)) / level for level in range(1, 10))


@pytest.mark.parametrize("frame", [lt.scene.IDENTITY_FRAME, ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0))])
def test_turbulence_is_the_tutorials_unclamped_blend(frame):
    d1, d2 = (0.9, 0.6, 0.0), (0.2, 0.1, 0.7)
    mat = lt.Material(diffuse=d1, diffuse2=d2, texture="turbulence", texture_scale=2.1, texture_frame=frame)
    scene = _flat_card(mat)
    paths = _centre_paths(scene, 300)
    pts = np.array([p for _, p, _ in paths])
    w = _turbulence(pts @ np.array(frame).T, 2.1)
    assert (w > 1).mean() > 0.02  # the tutorial's extrapolated range is exercised
    assert (w * np.array(d1)[2] + (1 - w) * np.array(d2)[2] < 0).any()  # and the floor at 0
    light = np.array(scene.lights[0].position)
    # float: each octave's lattice point level * 2.1 * q is rounded at its
    # magnitude, and the 1 / level weights sum that over the nine octaves to
    # 9 * 2.1 * |q| times the rounding, which w carries times |d1 - d2| <= 0.7
    atol = tol(1e-12, scene, scale=9 * 2.1 * np.abs(pts).max() * 0.7)
    for (L, p, n), wk in zip(paths, w):
        l = (light - p) / np.linalg.norm(light - p)
        want = np.maximum(0.0, wk * np.array(d1) + (1 - wk) * np.array(d2)) * np.dot(n, l)
        np.testing.assert_allclose(L, want, rtol=1e-9, atol=atol)


def test_texture_frame_mirrors_the_pattern():
    """Flipping z in the frame evaluates the texture at (x, y, -z): a card at
    z = +c with the flip shows the pattern a card at z = -c shows without."""
    mat = lt.Material(diffuse=(1, 1, 1), diffuse2=(0, 0, 0), texture="marble", texture_scale=0.8)
    flip = mat.replace(texture_frame=((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, -1.0)))

    def card_at(z, m):
        cam = lt.Camera(position=(0.0, 0.0, z - 10.0), look_at=(0.0, 0.0, z), fov=30)
        return lt.Scene(width=40, height=30, camera=cam, materials={"card": m},
                        objects=[lt.Plane((0, 0, z), (0, 0, -1), "card")],
                        lights=[lt.PointLight((0.0, 0.0, z - 10.0), intensity=1.0)])

    a = lt.render(card_at(-1.3, mat), spp=4, seed=2)
    b = lt.render(card_at(1.3, flip), spp=4, seed=2)
    c = lt.render(card_at(1.3, mat), spp=4, seed=2)
    np.testing.assert_allclose(a, b, atol=1e-5)
    assert np.abs(a - c).mean() > 0.05  # without the flip the pattern differs


def test_texture_frame_must_be_orthonormal():
    with pytest.raises(ValueError, match="material.texture_frame"):
        lt.Material(texture_frame=((1, 0, 0), (0, 2, 0), (0, 0, 1)))
    with pytest.raises(ValueError, match="material.texture_frame"):
        lt.Material(texture_frame=((1, 0, 0), (0, 1, 0)))
