"""The kernel modules' type stubs are what pybind11-stubgen makes of the
modules built now (tools/stubs.py), and the package says it is typed."""

import subprocess
import sys

import pytest

from conftest import REPO

pytest.importorskip("pybind11_stubgen")


def test_the_stubs_match_the_bindings():
    done = subprocess.run([sys.executable, str(REPO / "tools" / "stubs.py"), "--check"], capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]


def test_the_stubs_declare_the_kernel_api():
    text = (REPO / "python" / "lentis" / "_core.pyi").read_text(encoding="utf-8")
    for name in ("class Scene", "def render_pass(", "def add_sphere(", "def cpu_features(", "PRECISION: str"):
        assert name in text, name
    assert "gcc" not in text and "baseline'" not in text       # nothing of the machine that made them
    assert (REPO / "python" / "lentis" / "py.typed").is_file()
    for other in ("_core_f32", "_core_avx2", "_core_avx2_f32", "_core_avx512", "_core_avx512_f32"):     # one API: they re-export it
        assert "from ._core import *" in (REPO / "python" / "lentis" / f"{other}.pyi").read_text(), other
