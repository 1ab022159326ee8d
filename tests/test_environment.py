"""The cube-map and sky lookups against numpy implementations of their rules.

docs/conventions.md and cpp/environment.hpp's header give the rules: the
cube map's OpenGL faces +x, -x, +y, -y, +z, -z (the major axis, ties going to
x, then y), (s, t) = ((sc / ma + 1) / 2, (tc / ma + 1) / 2), texel
coordinates s S - 0.5, t S - 0.5 clamped to the face, bilinear; the sky's
horizon blended towards the zenith by sqrt(d.y) above the horizon and towards
the ground by min(1, -8 d.y) below it, plus the sun's colour within its disc.
The kernel (environment_many: Environment::eval, whose vector-lane instance
the packet tracer runs, tests/test_packet.py) must agree to rounding.
"""

import numpy as np
import pytest

import lentis as lt
from lentis.render import build_core_scene

from conftest import as_rendered, tol

# the face axes, their edges and corners (exact ties of the face choice),
# and directions just off them on either side
AXES = [(x, y, z) for x in (-1, 0, 1) for y in (-1, 0, 1) for z in (-1, 0, 1) if (x, y, z) != (0, 0, 0)]


def _directions(seed=3, n=3000):
    rng = np.random.default_rng(seed)
    ties = np.array(AXES, float)
    near = np.concatenate([ties + rng.normal(scale=s, size=ties.shape) for s in (1e-9, 1e-4, 1e-2)])
    d = np.concatenate([rng.normal(size=(n, 3)), ties, near])
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def _scene(env):
    return lt.Scene(width=1, height=1, environment=env)


def _lookup(env, d):
    return build_core_scene(_scene(env)).environment_many(d)


def cube_lookup(faces, d, scale=1.0):
    """The cube map's radiance along unit directions d (N, 3), as documented."""
    faces = np.asarray(faces, float)
    S = faces.shape[1]
    x, y, z = d.T
    ax, ay, az = np.abs(d).T
    on_x = (ax >= ay) & (ax >= az)
    on_y = ~on_x & (ay >= az)
    on_z = ~on_x & ~on_y
    # OpenGL's table: (face, sc, tc, ma) per major axis and sign
    table = [(on_x & (x > 0), 0, -z, -y, ax), (on_x & ~(x > 0), 1, z, -y, ax),
             (on_y & (y > 0), 2, x, z, ay), (on_y & ~(y > 0), 3, x, -z, ay),
             (on_z & (z > 0), 4, x, -y, az), (on_z & ~(z > 0), 5, -x, -y, az)]
    face, sc, tc, ma = np.zeros(len(d), int), np.zeros(len(d)), np.zeros(len(d)), np.ones(len(d))
    for m, f, s_, t_, a_ in table:
        face[m], sc[m], tc[m], ma[m] = f, s_[m], t_[m], a_[m]
    fx = np.clip(0.5 * (sc / ma + 1) * S - 0.5, 0, S - 1)
    fy = np.clip(0.5 * (tc / ma + 1) * S - 0.5, 0, S - 1)
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    x1, y1 = np.minimum(x0 + 1, S - 1), np.minimum(y0 + 1, S - 1)
    bx, by = (fx - x0)[:, None], (fy - y0)[:, None]
    t = lambda xi, yi: faces[face, yi, xi]  # noqa: E731  (row = t, column = s)
    return scale * ((1 - by) * ((1 - bx) * t(x0, y0) + bx * t(x1, y0)) + by * ((1 - bx) * t(x0, y1) + bx * t(x1, y1)))


def sky_lookup(env, d):
    """The sky's radiance along unit directions d (N, 3), as documented."""
    z, h, g = (np.array(c, float) for c in (env.zenith, env.horizon, env.ground))
    up = d[:, 1] >= 0
    a = np.where(up, np.sqrt(np.maximum(d[:, 1], 0)), np.minimum(1.0, -8 * d[:, 1]))[:, None]
    c = (1 - a) * h + a * np.where(up[:, None], z, g)
    sun = np.array(env.sun_direction, float)
    sun /= np.linalg.norm(sun)
    cos = d[:, 0] * sun[0] + d[:, 1] * sun[1] + d[:, 2] * sun[2]
    inside = cos >= np.cos(np.radians(env.sun_size))
    return c + np.where(inside[:, None], np.array(env.sun_color, float), 0.0), inside


def test_cube_map_lookup_follows_the_documented_rules_everywhere():
    rng = np.random.default_rng(8)
    faces = [rng.random((8, 8, 3)).astype(np.float32) for _ in range(6)]
    d = _directions()
    scene = _scene(lt.Environment.cubemap(faces, scale=2.5))
    got = _lookup(scene.environment, d)
    # float: the kernel looks up the float-rounded directions (which round
    # the 1e-9 neighbours of a tie onto it), and its texel coordinate is
    # rounded at the face's size S, times texel steps below 1, times 2.5
    want = cube_lookup(faces, as_rendered(d, scene), 2.5)
    np.testing.assert_allclose(got, want, atol=tol(1e-12, scene, scale=len(faces[0]) * 2.5), rtol=0)
    # an edge is a seam (the faces' edge texels differ): the tie rule matters
    e = np.array([1.0, 1.0, 0.0]) / np.sqrt(2)
    off = tol(1e-9, scene)  # off the seam by more than the kernel's rounding
    a, b = _lookup(lt.Environment.cubemap(faces), np.array([e + (0, off, 0), e - (0, off, 0)]))
    assert np.abs(a - b).max() > 0.01


def test_cube_map_face_texels_at_the_face_centres_and_corners():
    # each face holds its index in every texel but one corner: the axes see
    # the face (the four centre texels blend to it exactly), the corner
    # directions the face's clamped corner texel
    S = 4
    faces = np.zeros((6, S, S, 3), np.float32)
    for k in range(6):
        faces[k] = k + 1
        faces[k, 0, 0] = 10 * (k + 1)
    axes = np.array([(1, 0, 0), (-1, 0, 0), (0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], float)
    got = _lookup(lt.Environment.cubemap(faces), axes)
    np.testing.assert_array_equal(got, np.repeat(np.arange(1, 7, dtype=float)[:, None], 3, axis=1))
    # +x face: (s, t) = (0, 0) at sc = -z = -1, tc = -y = -1; the corner (1, 1, 1)
    # ties to x, and (1, 1, 1) has sc = -1, tc = -1 there
    corner = np.array([[1, 1, 1]], float) / np.sqrt(3)
    assert _lookup(lt.Environment.cubemap(faces), corner)[0, 0] == 10.0


@pytest.mark.parametrize("sun", [(0.3, 0.25, 1.0), (0.0, 1.0, 0.0), (-0.5, -0.2, 0.1)])
def test_sky_lookup_follows_the_documented_rules_everywhere(sun):
    env = lt.Environment.sky(zenith=(0.1, 0.3, 0.8), horizon=(0.7, 0.8, 1.0), ground=(0.25, 0.22, 0.2),
                             sun_direction=sun, sun_color=(4.0, 3.0, 2.0), sun_size=15.0)
    scene = _scene(env)
    rng = np.random.default_rng(9)
    s = np.array(sun) / np.linalg.norm(sun)
    around_sun = s + rng.normal(scale=0.2, size=(500, 3))
    horizon = np.concatenate([rng.normal(size=(200, 2)), rng.normal(scale=1e-3, size=(200, 1))], axis=1)[:, [0, 2, 1]]
    d = np.concatenate([_directions(), around_sun, horizon, [[1, 0, 0], [0, 0, -1], [1, -1e-12, 0]]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    want, inside = sky_lookup(env, d)
    # the disc's edge: no direction within rounding of it (where numpy's and
    # the kernel's dot products could round to different sides)
    margin = np.abs(d @ s - np.cos(np.radians(15.0))) > tol(1e-12, scene)
    assert margin.all() and 50 < inside.sum() < len(d) - 50
    assert (d[:, 1] > 0).sum() > 500 and (d[:, 1] < 0).sum() > 500 and (np.abs(d[:, 1]) < 1 / 8).sum() > 200
    # (float: a few roundings of the largest radiance)
    np.testing.assert_allclose(_lookup(env, d), want, atol=tol(1e-12, scene, scale=np.abs(want).max()), rtol=0)
