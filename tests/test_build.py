"""What the build is for: lt.build_info() and the portable-build promise."""

import platform

import pytest

import lentis as lt


def test_build_info_describes_the_kernel_that_runs():
    info = lt.build_info()
    _, stats = lt.render(lt.Scene(width=2, height=2), spp=1, progress=False, return_stats=True)
    assert info["kernel"] == stats["kernel"] == "scalar"
    assert info["precision"] == ["double"]
    assert info["version"] == lt.__version__
    assert isinstance(info["cpu"], str) and info["cpu"]
    assert info["compiler"].split()[0] in ("gcc", "clang", "unknown")


def test_an_x86_64_build_runs_on_any_x86_64_cpu():
    # compiled for SSE2 only (no -march=native), whatever CPU built it
    if platform.machine().lower() not in ("x86_64", "amd64"):
        pytest.skip("the SSE2 baseline is x86-64's")
    info = lt.build_info()
    assert info["vector_extensions"] == ["sse2"]
    assert info["cpu_features"]["sse2"] is True
    # the features are read from the CPU, not assumed: AVX-512 implies AVX2
    f = info["cpu_features"]
    assert not f["avx512f"] or (f["avx2"] and f["avx"])
