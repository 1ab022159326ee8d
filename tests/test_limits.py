"""Size limits (lentis.limits): file size before reading, non-regular files,
metaball sources, pixels, image headers before decoding, and the memory a
render needs, refused before allocation (issue 17, finding 3)."""

import os
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

import lentis as lt
from lentis import _validate

from conftest import LIVENESS, REPO, SANITIZED


def test_defaults_are_generous_and_stated():
    lim = _validate.Limits()
    assert lim.file_bytes == 32 << 20 and lim.sources == 10_000_000
    assert lim.pixels == 1 << 28 and lim.image_pixels == 1 << 27 and lim.memory_bytes is None
    # every shipped scene is far inside them
    for p in (REPO / "scenes").glob("*.toml"):
        assert p.stat().st_size < lim.file_bytes / 1000
    assert lim.memory() > 0


def test_scene_file_over_the_size_limit_is_refused_before_reading(tmp_path, monkeypatch):
    p = tmp_path / "big.toml"
    p.write_text("width = 64\n" + "# padding\n" * 200)
    monkeypatch.setattr(lt.limits, "file_bytes", 1000)
    with pytest.raises(lt.SceneFileError, match=r"big\.toml: the file is 2011 bytes, over the limit of 1000"):
        lt.load_scene(p)
    t = tmp_path / "big.txt"
    t.write_text((REPO / "scenes" / "codermind4.txt").read_text())
    with pytest.raises(lt.SceneFileError, match=r"big\.txt: the file is \d+ bytes, over the limit"):
        lt.load_scene(t)
    monkeypatch.setattr(lt.limits, "file_bytes", 1 << 20)
    assert lt.load_scene(p).width == 64


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="needs /dev/zero")
@pytest.mark.parametrize("suffix", [".toml", ".txt"])
def test_symlink_to_dev_zero_is_not_read(tmp_path, suffix):
    link = tmp_path / f"zero{suffix}"
    link.symlink_to("/dev/zero")
    t0 = time.perf_counter()
    with pytest.raises(lt.SceneFileError, match="not a regular file"):
        lt.load_scene(link)
    assert time.perf_counter() - t0 < LIVENESS       # refused, not read (which never ends)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_fifo_is_not_read(tmp_path):
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    with pytest.raises(lt.SceneFileError, match="not a regular file"):
        lt.load_scene(fifo)   # would block forever if opened


def test_source_count_limit(monkeypatch):
    monkeypatch.setattr(lt.limits, "sources", 10)
    lt.Blob(centers=[(i, 0, 0) for i in range(10)])
    with pytest.raises(ValueError, match=r"blob\.centers: 11 sources, over the limit of 10"):
        lt.Blob(centers=[(i, 0, 0) for i in range(11)])
    blobs = [lt.Blob(centers=[(i, j, 0) for i in range(6)]) for j in range(2)]
    with pytest.raises(ValueError, match=r"scene\.objects: 12 metaball sources in all, over the limit of 10"):
        lt.Scene(objects=blobs)


def test_source_limit_is_checked_before_each_source(monkeypatch):
    """1,310,720 sources took 13.5 s to load; the count is refused before validating any:
    a bad value among them is not what the error names."""
    monkeypatch.setattr(lt.limits, "sources", 1000)
    centers = np.zeros((1_310_720, 3))
    centers[5, 1] = np.nan
    with pytest.raises(ValueError, match="1310720 sources") as e:
        lt.Blob(centers=centers)
    assert "finite" not in str(e.value)


def test_pixel_limit():
    with pytest.raises(ValueError, match=r"scene\.width: 32768 x 32768 = 1073741824 pixels, over the limit"):
        lt.Scene(width=32768, height=32768)
    assert lt.Scene(width=16384, height=16384).width == 16384    # = the limit


def test_memory_is_refused_before_allocation(monkeypatch):
    scene = lt.Scene(width=640, height=480)
    monkeypatch.setattr(lt.limits, "memory_bytes", 10 << 20)
    with pytest.raises(ValueError, match=r"a 640 x 480 render: needs about 0\.0343 GiB, more than the 0\.00977 GiB"):
        lt.Renderer(scene)
    with pytest.raises(ValueError, match="AOVs: needs about"):
        lt.render_aovs(lt.Scene(width=1024, height=1024))
    monkeypatch.setattr(lt.limits, "memory_bytes", 64 << 20)
    assert lt.render(scene.replace(width=64, height=48), spp=1).shape == (48, 64, 3)


def test_the_largest_scene_is_refused_by_memory_not_by_numpy(monkeypatch):
    """16384 x 16384 passes the pixel limit; its 30 GiB are refused by the estimate."""
    monkeypatch.setattr(lt.limits, "memory_bytes", 8 << 30)
    with pytest.raises(ValueError, match=r"16384 x 16384 render: needs about 30 GiB"):
        lt.Renderer(lt.Scene(width=16384, height=16384))


MEASURE = """
    import lentis as lt, numpy as np
    def peak():
        return int(open("/proc/self/status").read().split("VmHWM:")[1].split()[0]) * 1024
    scene = lt.Scene(width=1024, height=1024, objects=[lt.Sphere()])
    p0 = peak()
    r = lt.Renderer(scene, threads=1)
    r.step(1)
    img = r.image
    print((peak() - p0) / (1024 * 1024))
"""


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs /proc")
@pytest.mark.skipif(SANITIZED, reason="AddressSanitizer's redzones inflate the peak memory")
def test_the_memory_estimate_covers_what_a_render_uses():
    """RENDER_BYTES_PER_PIXEL is not an underestimate (measured 114 at 2048 x 2048)."""
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(MEASURE)], capture_output=True, text=True,
                         check=True).stdout
    per_pixel = float(out)
    assert 60 < per_pixel <= _validate.RENDER_BYTES_PER_PIXEL


ZONE_MEMORY = """
    import lentis as lt, numpy as np
    from lentis.render import build_core_scene
    def peak():
        return int(open("/proc/self/status").read().split("VmHWM:")[1].split()[0]) * 1024
    n = 3000
    c = np.zeros((n, 3)); c[:, 0] = np.linspace(-1, 1, n); c[:, 1] = 0.3
    cs = build_core_scene(lt.Scene(objects=[lt.Blob(centers=c, radius=0.02, zones=4096)], precision="double"))
    p0 = peak()
    t, _ = cs.intersect_many(np.array([[-3.0, 0.0, 0.0]]), np.array([[1.0, 0.0, 0.0]]))
    print(float(t[0]), (peak() - p0) / (1024 * 1024))
"""


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs /proc")
@pytest.mark.skipif(SANITIZED, reason="AddressSanitizer's redzones inflate the peak memory")
def test_a_zone_march_holds_what_its_ray_crosses_not_every_shell_of_every_source():
    """A ray past 3000 sources of 4096 zones, 0.3 from their line: it meets
    their outer spheres (radius 1.28) but crosses a few hundred shells each;
    the march's list holds those, not 2 x 4095 a source (800 MB)."""
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(ZONE_MEMORY)], capture_output=True, text=True,
                         check=True).stdout.split()
    assert float(out[0]) > 0 and float(out[1]) < 100


def test_limits_from_the_environment():
    code = "import lentis as lt; print(lt.limits.sources, lt.limits.file_bytes)"
    env = {**os.environ, "LENTIS_LIMIT_SOURCES": "5", "LENTIS_LIMIT_FILE_BYTES": "1e6"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    assert out.stdout.split() == ["5", "1000000"]
    env["LENTIS_LIMIT_SOURCES"] = "many"
    bad = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert bad.returncode != 0 and "LENTIS_LIMIT_SOURCES: must be a number, got 'many'" in bad.stderr


def _exr(path, w, h):
    lt.write_image(path, np.random.default_rng(0).random((h, w, 3), np.float32))


def test_image_header_checked_before_decoding(tmp_path, monkeypatch):
    """A header declaring more than limits.image_pixels is refused before the
    pixels are read: a file whose pixel data is cut off gives the limit's
    error, not the decoder's."""
    p = tmp_path / "env.exr"
    _exr(p, 64, 32)
    data = p.read_bytes()
    cut = tmp_path / "cut.exr"
    cut.write_bytes(data[:len(data) * 2 // 3])
    with pytest.raises(OSError):
        lt.read_image(cut)   # the decoder's error, with the default limit
    monkeypatch.setattr(lt.limits, "image_pixels", 1000)
    with pytest.raises(lt.SceneFileError, match=r"cut\.exr: the header declares 64 x 32 pixels; at most 1000"):
        lt.read_image(cut)
    scene = tmp_path / "s.toml"
    scene.write_text("[environment]\nkind = 'latlong'\npath = 'env.exr'\n")
    with pytest.raises(lt.SceneFileError, match=r"s\.toml:3: environment\.path: .*64 x 32 pixels"):
        lt.load_scene(scene)
    monkeypatch.setattr(lt.limits, "image_pixels", 64 * 32)
    assert lt.load_scene(scene).environment.image.shape == (32, 64, 3)


def test_png_header_declaring_30000_squared(tmp_path):
    """The issue's PNG: 30000 x 30000 in a 57-byte file; refused without an allocation."""
    import struct
    import zlib

    def chunk(tag, body):
        return struct.pack(">I", len(body)) + tag + body + struct.pack(">I", zlib.crc32(tag + body))
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", 30000, 30000, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(b"")) + chunk(b"IEND", b""))
    (tmp_path / "huge.png").write_bytes(png)
    (tmp_path / "s.toml").write_text("[environment]\nkind = 'latlong'\npath = 'huge.png'\n")
    with pytest.raises((ValueError, OSError), match="huge.png"):
        lt.load_scene(tmp_path / "s.toml")
