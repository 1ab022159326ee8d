"""Progress display: one tqdm.auto helper for lt.render (tiles) and
render_many (scenes); with progress="auto" (lt.render's default) a bar appears
only once a render is expected to take over 2 s, judged from its first tiles."""

import numpy as np
import pytest

import lentis as lt
from lentis import _progress
from lentis.generators import random_blobs


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(_progress.time, "perf_counter", c)
    return c


def test_auto_waits_for_a_long_render(clock, capsys):
    p = _progress.TileProgress("auto")
    clock.t += 0.5
    assert p(50, 100) is False and p.bar is None         # 0.5 s for half: about 1 s in all
    clock.t += 0.5
    p(100, 100)
    assert p.bar is None and capsys.readouterr().err == ""
    p = _progress.TileProgress("auto")
    clock.t += 0.1
    p(1, 100)
    assert p.bar is None                                  # too early to judge
    clock.t += 0.3
    p(10, 100)                                            # 0.4 s for 10 %: about 4 s
    assert p.bar is not None and p.expected_seconds(10, 100) == pytest.approx(4.0)
    p(60, 100)
    assert p.bar._bar.n == 60 and p.bar._bar.total == 100
    p.close()
    assert "tile" in capsys.readouterr().err             # a bar was drawn (and cleared: leave=False)


def test_true_shows_a_bar_at_once(clock, capsys):
    p = _progress.TileProgress(True)
    p(3, 12)
    assert p.bar is not None and p.bar._bar.n == 3
    p.close()
    assert "0/12" in capsys.readouterr().err


def test_render_default_is_auto_and_quiet_for_short_renders(capsys):
    s = random_blobs(3, width=16, height=12)
    img = lt.render(s, spp=2)
    assert capsys.readouterr().err == ""
    np.testing.assert_array_equal(img, lt.render(s, spp=2, progress=False))
    with pytest.raises(ValueError, match="progress"):
        lt.render(s, spp=1, progress="sometimes")


def test_render_many_bar_counts_scenes(tmp_path, capsys):
    items = [(f"b{i}", random_blobs(3, seed=i, width=8, height=6)) for i in range(3)]
    lt.render_many(items, tmp_path, spp=1, formats=("exr",))
    err = capsys.readouterr().err
    assert "3/3" in err and "M samples/s" in err and "scene" in err
    lt.render_many(items, tmp_path, spp=1, formats=("exr",), progress=False)
    assert capsys.readouterr().err == ""
