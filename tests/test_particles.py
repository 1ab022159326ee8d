"""Blobs from numpy arrays and particle files (issue 30): vectorised
validation naming the bad source, value equality and hashing with arrays,
Blob.from_points, .npy/.npz/CSV/PLY, scene files naming a particle file,
limits by memory, and the splash generator."""

import numpy as np
import pytest

import lentis as lt
from lentis import particles
from lentis import _validate as v
from lentis.generators import splash_blob, splash_particles, splash_scene
from lentis.render import build_core_scene

from conftest import write_scene_file

NAN = float("nan")


def cloud(n=50, seed=0):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(n, 3)), rng.uniform(0.5, 1.5, size=n)


def test_arrays_are_kept_as_read_only_float64_copies():
    c, s = cloud()
    b = lt.Blob(centers=c, strengths=s, radius=0.3)
    assert isinstance(b.centers, np.ndarray) and b.centers.dtype == np.float64 and b.centers.shape == (50, 3)
    assert not b.centers.flags.writeable and not np.shares_memory(b.centers, c)
    c[0] = 99.0  # the caller's array is not the blob's
    assert b.centers[0, 0] != 99.0
    assert np.array_equal(b.strength_array(), s)
    # integer arrays are taken as numbers
    assert lt.Blob(centers=np.zeros((2, 3), dtype=np.int32)).centers.dtype == np.float64


def test_lists_keep_the_tuple_api():
    b = lt.Blob(centers=[(0, 0, 0), (1, 1, 1)], strengths=[1, 2])
    assert b.centers == ((0.0, 0.0, 0.0), (1.0, 1.0, 1.0)) and b.strengths == (1.0, 2.0)


def test_scalar_strength():
    c, _ = cloud(10)
    b = lt.Blob(centers=c, strengths=2.0)
    assert np.array_equal(b.strength_array(), np.full(10, 2.0))
    with pytest.raises(ValueError, match=r"blob\.strengths.*> 0"):
        lt.Blob(centers=c, strengths=-1.0)


@pytest.mark.parametrize("bad,field", [
    (lambda c: c.__setitem__((7, 1), NAN), r"blob\.centers\[7\]\[1\]: must be finite, got nan"),
    (lambda c: c.__setitem__((3, 2), np.inf), r"blob\.centers\[3\]\[2\]: must be finite"),
    (lambda c: c.__setitem__((5, 0), 1e200), r"blob\.centers\[5\]\[0\]: must be within"),
])
def test_a_bad_source_is_named_by_its_index(bad, field):
    c, s = cloud()
    bad(c)
    with pytest.raises(ValueError, match=field):
        lt.Blob(centers=c, strengths=s)


def test_bad_shapes_and_strengths_are_named():
    c, s = cloud()
    with pytest.raises(ValueError, match=r"blob\.centers: must have shape \(N, 3\), got \(50, 2\)"):
        lt.Blob(centers=c[:, :2])
    with pytest.raises(ValueError, match=r"blob\.centers: must be an array of numbers"):
        lt.Blob(centers=c.astype(str))
    with pytest.raises(ValueError, match=r"blob\.strengths: must have one value per centre \(50\)"):
        lt.Blob(centers=c, strengths=s[:10])
    s[12] = NAN
    with pytest.raises(ValueError, match=r"blob\.strengths\[12\]: must be finite"):
        lt.Blob(centers=c, strengths=s)
    with pytest.raises(ValueError, match=r"blob\.strengths: at least one strength must be > 0"):
        lt.Blob(centers=c, strengths=-np.ones(50))
    with pytest.raises(ValueError, match=r"blob\.centers\[1\]"):
        lt.Blob(centers=[(0, 0, 0), ("a", 0, 0)])


def test_equality_hash_and_repr_with_arrays():
    c, s = cloud()
    a = lt.Blob(centers=c, strengths=s, radius=0.3)
    b = lt.Blob(centers=c.copy(), strengths=s.copy(), radius=0.3)
    assert a == b and hash(a) == hash(b) and len({a, b}) == 1
    assert a != a.replace(radius=0.31)
    assert a != lt.Blob(centers=c + 1e-12, strengths=s, radius=0.3)
    # values, not containers: the tuple blob with the same sources is equal
    t = lt.Blob(centers=[tuple(x) for x in c.tolist()], strengths=s.tolist(), radius=0.3)
    assert t == a and hash(t) == hash(a)
    assert "Blob(centers=array(" in repr(a)
    # -0.0 and 0.0 are one value
    assert lt.Blob(centers=np.array([[-0.0, 0, 0]])) == lt.Blob(centers=[(0.0, 0.0, 0.0)])
    assert hash(lt.Blob(centers=np.array([[-0.0, 0, 0]]))) == hash(lt.Blob(centers=[(0.0, 0.0, 0.0)]))
    scene = lt.Scene(objects=[a])
    assert scene == lt.Scene(objects=[b])


def test_the_kernel_gets_the_arrays():
    c, s = cloud(200)
    blob = lt.Blob(centers=c, strengths=s, radius=0.2, method="exact")
    cs = build_core_scene(lt.Scene(objects=[blob], precision="double"))
    p = np.array([0.1, 0.2, 0.3])
    want = np.sum(s * 0.04 / np.sum((p - c) ** 2, axis=1))
    assert cs.field(0, tuple(p)) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("suffix", [".npy", ".npz", ".csv", ".ply"])
@pytest.mark.parametrize("with_strengths", [False, True])
def test_particle_files_round_trip(tmp_path, suffix, with_strengths):
    c, s = cloud(30, seed=2)
    path = particles.save_points(tmp_path / f"p{suffix}", c, s if with_strengths else None)
    got_c, got_s = particles.load_points(path)
    np.testing.assert_array_equal(got_c, c)
    if with_strengths:
        np.testing.assert_array_equal(got_s, s)
    else:
        assert got_s is None
    b = lt.Blob.from_points(path, radius=0.2)
    assert b.points == str(path.resolve()) and np.array_equal(b.centers, c)
    assert np.array_equal(b.strength_array(), s if with_strengths else np.ones(30))


def test_from_points_takes_arrays_and_overrides():
    c, s = cloud(20)
    b = lt.Blob.from_points(np.column_stack([c, s]), radius=0.1)
    assert np.array_equal(b.strength_array(), s) and b.points is None
    b = lt.Blob.from_points(c, strengths=3.0, method="exact")
    assert b.strengths == 3.0 and b.method == "exact"
    with pytest.raises(ValueError, match=r"\(N, 3\) or \(N, 4\)"):
        lt.Blob.from_points(np.zeros((4, 5)))


def _npz_without_positions(path):
    np.savez(path, foo=np.zeros((3, 3)), bar=np.zeros(3))


@pytest.mark.parametrize("name,content,error,match", [
    ("none.npy", None, FileNotFoundError, "no such particle file"),
    ("x.xyz", "1 2 3\n", ValueError, r"x\.xyz: unknown particle file type"),
    ("h.csv", "a,b,c\n1,2,3\n", ValueError, r"h\.csv:1: header must be x,y,z"),
    ("n.csv", "1,2,3\n4,5\n", ValueError, r"n\.csv: not comma-separated numbers"),
    ("bad.ply", "not a ply\n", ValueError, r"bad\.ply: not a PLY file"),
    ("z.npz", _npz_without_positions, ValueError, r"z\.npz: no positions"),
])
def test_bad_particle_files_are_named(tmp_path, name, content, error, match):
    path = tmp_path / name
    if callable(content):
        content(path)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(error, match=match):
        particles.load_points(path)


def test_a_bad_particle_in_a_file_is_named_by_its_index(tmp_path):
    np.save(tmp_path / "nan.npy", np.array([[0, 0, 0], [0, NAN, 0]]))
    with pytest.raises(ValueError, match=r"blob\.centers\[1\]\[1\]: must be finite"):
        lt.Blob.from_points(tmp_path / "nan.npy")


def test_scene_files_name_particle_files(tmp_path):
    c, s = cloud(40, seed=5)
    particles.save_points(tmp_path / "drops.npz", c, s)
    path = write_scene_file(tmp_path, "[[objects]]\ntype = 'blob'\npoints = 'drops.npz'\nradius = 0.2\n")
    scene = lt.load_scene(path)
    b = scene.objects[0]
    assert np.array_equal(b.centers, c) and np.array_equal(b.strength_array(), s) and b.radius == 0.2
    # saved elsewhere, the file is named relative to the new scene file, and loads back equal
    (tmp_path / "sub").mkdir()
    out = tmp_path / "sub" / "again.toml"
    lt.save_scene(scene, out)
    text = out.read_text()
    assert "../drops.npz" in text and "centers" not in text
    assert lt.load_scene(out) == scene
    # the table's strengths override the file's
    path = write_scene_file(tmp_path, "[[objects]]\ntype = 'blob'\npoints = 'drops.npz'\nstrengths = 2.0\n", "t.toml")
    assert lt.load_scene(path).objects[0].strengths == 2.0


@pytest.mark.parametrize("text,match", [
    ("[[objects]]\ntype = 'blob'\npoints = 'missing.npy'\n", r"s\.toml:3: objects\[0\]\.points: .*no such particle file"),
    ("[[objects]]\ntype = 'blob'\nradius = 1.0\npoints = 3\n", r"s\.toml:4: objects\[0\]\.points: must be a particle file"),
    ("[[objects]]\ntype = 'blob'\ncenters = [[0.0, 0.0, 0.0]]\npoints = 'a.npy'\n", r"s\.toml:4: .*either points"),
])
def test_scene_file_particle_errors_name_file_and_line(tmp_path, text, match):
    with pytest.raises(lt.SceneFileError, match=match):
        lt.load_scene(write_scene_file(tmp_path, text))


def test_saving_an_array_blob_without_a_file_lists_its_centres(tmp_path):
    c, s = cloud(5)
    scene = lt.Scene(objects=[lt.Blob(centers=c, strengths=s)])
    lt.save_scene(scene, tmp_path / "a.toml")
    assert lt.load_scene(tmp_path / "a.toml") == scene


def test_limits_by_count_and_memory(monkeypatch):
    assert v.limits.sources >= 10_000_000
    monkeypatch.setattr(v.limits, "sources", 10)
    with pytest.raises(ValueError, match=r"blob\.centers: 11 sources, over the limit of 10"):
        lt.Blob(centers=np.zeros((11, 3)))
    monkeypatch.setattr(v.limits, "sources", 10_000_000)
    monkeypatch.setattr(v.limits, "memory_bytes", 1000 * v.BLOB_BYTES_PER_SOURCE)
    lt.Blob(centers=np.zeros((1000, 3)))
    with pytest.raises(ValueError, match=rf"blob\.centers: 1001 sources need .* \({v.BLOB_BYTES_PER_SOURCE} "
                                         r"bytes a source\)"):
        lt.Blob(centers=np.zeros((1001, 3)))


def test_splash_is_deterministic_and_plausible():
    a, b = splash_particles(5000, seed=3), splash_particles(5000, seed=3)
    assert np.array_equal(a, b) and not np.array_equal(a, splash_particles(5000, seed=4))
    assert a.shape == (5000, 3) and np.isfinite(a).all()
    assert a[:, 1].min() >= 0  # nothing below the floor
    r = np.hypot(a[:, 0], a[:, 2])
    # the part that landed spread out beyond the column; the part still falling did not
    assert r.max() > 2 * 0.22 and np.mean(r < 0.22) > 0.2
    # no particle gains energy at the floor: none rises above where it was released
    assert a[:, 1].max() <= 0.35 + 0.9
    blob = splash_blob(2000, seed=1)
    assert len(blob.centers) == 2000 and blob.radius == pytest.approx(1.2 * (np.pi * 0.22 ** 2 * 0.9 / 2000) ** (1 / 3))
    scene = splash_scene(blob=blob, width=32, height=24)
    img = lt.render(scene, spp=1)
    assert np.isfinite(img).all()
