"""lentis as users get it: ``python -m build`` makes the sdist and then a
wheel from that sdist (so the sdist holds all the wheel needs); the wheel,
installed into a fresh virtual environment, renders a scene from the command
line with its bundled scene files, and ships py.typed and the kernel stubs.

This compiles the kernel modules once more from scratch (about 2.5 minutes of
the suite on 2 idle cores). The fresh environment reuses this one's
dependencies (numpy, OpenImageIO, ...) through a .pth file instead of
downloading them; lentis itself comes only from the wheel."""

import site
import subprocess
import sys
import sysconfig
import tarfile
import zipfile
from pathlib import Path

import pytest

from conftest import REPO

pytest.importorskip("build")
pytest.importorskip("scikit_build_core")


def run(args, **kw):
    done = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=1800, **kw)
    assert done.returncode == 0, (args, done.stdout[-2000:], done.stderr[-4000:])
    return done


@pytest.fixture(scope="module")
def dist(tmp_path_factory):
    out = tmp_path_factory.mktemp("dist")
    run([sys.executable, "-m", "build", "--no-isolation", "--outdir", out, REPO])   # sdist, then wheel from it
    return out


def test_the_sdist_holds_the_sources(dist):
    sdist, = dist.glob("lentis-*.tar.gz")
    names = {n.split("/", 1)[1] for n in tarfile.open(sdist).getnames() if "/" in n}
    for f in ("CMakeLists.txt", "pyproject.toml", "cpp/bindings.cpp", "cpp/shapes/blob.hpp",
              "python/lentis/__init__.py", "scenes/codermind4.toml", "README.md"):
        assert f in names, f
    assert not any(n.startswith((".venv/", "build/")) for n in names)


def test_the_wheel_installs_into_a_fresh_environment_and_renders(dist, tmp_path):
    wheel, = dist.glob("lentis-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert {"lentis/py.typed", "lentis/_core.pyi", "lentis/data/codermind4.toml"} <= set(names)
    assert any(n.startswith("lentis/_core.") and n.endswith((".so", ".pyd")) for n in names)
    env = tmp_path / "env"
    run([sys.executable, "-m", "venv", "--without-pip", env])
    python = env / ("Scripts/python.exe" if sys.platform == "win32" else "bin/python")
    run([sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "--no-index", "-q", wheel])
    purelib = Path(run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip())
    deps = [p for p in site.getsitepackages() + [sysconfig.get_paths()["purelib"]] if Path(p).is_dir()]
    (purelib / "deps-of-the-test-environment.pth").write_text("\n".join(deps) + "\n")
    where = run([python, "-c", "import lentis; print(lentis.__file__)"], cwd=tmp_path).stdout.strip()
    assert Path(where).is_relative_to(env), where
    done = run([python, "-m", "lentis", "render", "--width", "32", "--height", "24", "--spp", "2", "-o", "out.png"],
               cwd=tmp_path)
    check = run([python, "-c", "import lentis as lt; im = lt.read_image('out.png'); print(im.shape, float(im.mean()))"],
                cwd=tmp_path)
    shape, mean = check.stdout.split(")")
    assert shape == "(24, 32, 3" and 0.0 < float(mean) < 1.0, done.stderr
