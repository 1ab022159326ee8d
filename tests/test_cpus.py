"""lentis on the x86-64 CPUs people have, checked under user-mode emulation.

One build carries a kernel module per instruction set (lentis._native.ISAS);
lentis imports only the modules that this CPU runs, checked before import,
since a module's static initialisers already execute its instructions (an
AVX-512 module imported on an AVX2 CPU dies with "Illegal instruction").

Here the venv's Python runs under ``qemu-x86_64 -cpu NAME`` (Debian's
qemu-user; its TCG emulates up to AVX2, not AVX-512) as CPUs without AVX-512
and without AVX2. Under each, lentis must import, report the CPU in
``lt.build_info()``, import no module the CPU lacks, render every benchmark
scene to the same bits as the same module run natively, and pass a fast
subset of the kernel tests. ``.ci/run`` installs qemu-user; where CI=true and
it is missing, these tests fail instead of skipping.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import lentis as lt
from lentis import _native

from conftest import REPO, SANITIZED

QEMU = shutil.which("qemu-x86_64")
# the emulated CPUs: name -> (the x86-64 level it has, the instruction sets lentis may run there)
CPUS = {
    "Nehalem": ("x86-64-v2", ("baseline",)),            # SSE4.2, no AVX
    "Haswell": ("x86-64-v3", ("baseline", "avx2")),     # AVX2 + FMA, no AVX-512
}
X86 = platform.machine().lower() in ("x86_64", "amd64") and sys.platform.startswith("linux")

pytestmark = [
    pytest.mark.skipif(not X86, reason="user-mode emulation of x86-64 CPUs: an x86-64 Linux host"),
    pytest.mark.skipif(SANITIZED, reason="qemu-user cannot run a process with libasan preloaded"),
]


def _qemu() -> str:
    if QEMU is None:
        if os.environ.get("CI"):
            pytest.fail("qemu-x86_64 is missing: .ci/run installs Debian's qemu-user")
        pytest.skip("needs qemu-x86_64 (apt-get install qemu-user; .ci/run does it)")
    return QEMU


# The probe: import, build_info, one small render per benchmark scene and
# precision, and which kernel modules were imported. With a plan file it
# renders each image in the module the plan names (the native replay).
PROBE = r"""
import importlib, json, sys
from pathlib import Path
import numpy as np
sys.path.insert(0, sys.argv[1])
import lentis as lt
from lentis import _native
from lentis.render import build_core_scene
from benchmarks.mitsuba_compare import lentis_scene
out = Path(sys.argv[2])
plan = json.loads(Path(sys.argv[3]).read_text()) if len(sys.argv) > 3 else None
W, H, SPP = 24, 18, 3
scenes = {n: lentis_scene(n, W, H) for n in ("A", "A2", "B")}
scenes.update({n: lt.load_scene(Path(sys.argv[1]) / "scenes" / f"{n}.toml").replace(width=W, height=H)
               for n in ("codermind4", "dof", "glass", "blobs")})
info = lt.build_info()
ran = {}
for name, scene in scenes.items():
    for p in _native.precisions_built():
        key = f"{name}-{p}"
        s = scene.replace(precision=p)
        if plan is not None:
            isa = plan[key]
            _native.core_for = lambda blobs, precision, isa=isa: _native.load(isa, precision)
        ran[key] = next(i for i, _, _ in _native.ISAS
                        if _native.MODULES[i, p] == type(build_core_scene(s)).__module__.split(".")[-1])
        np.save(out / f"{key}.npy", lt.render(s, spp=SPP, seed=7, threads=2, progress=False))
loaded = sorted(m.split(".")[-1] for m in sys.modules if m.startswith("lentis._core"))
(out / "probe.json").write_text(json.dumps({"info": info, "ran": ran, "loaded": loaded}))
"""


def _modules_of(isas) -> set:
    """The kernel module names of these instruction sets, in every precision."""
    return {_native.MODULES[i, p] for i in isas for p in _native.PRECISIONS}


def _env() -> dict:
    return {k: v for k, v in os.environ.items() if k != "LENTIS_ISA"}


def _probe_cmd(out: Path, plan: dict | None = None) -> list:
    out.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-c", PROBE, str(REPO), str(out)]
    if plan is not None:
        (out / "plan.json").write_text(json.dumps(plan))
        cmd.append(str(out / "plan.json"))
    return cmd


# the kernel tests run under emulation: modules, precision, packets. Left out:
# the tests that start a Python of their own (it would run natively, not
# emulated) and the CLI's.
KERNEL_TESTS = ["tests/test_build.py", "tests/test_packet.py", "tests/test_precision.py"]
KERNEL_SUBSET = "not isa_forces and not bad_lentis_isa and not read_at_import and not cli"


class _Run:
    """A process started now and read when asked (the emulations run side by side)."""

    def __init__(self, cmd: list, cwd: Path, log: Path, **env):
        self.log = log
        self.fh = open(log, "w")
        self.proc = subprocess.Popen(cmd, cwd=cwd, env={**_env(), **env}, stdout=self.fh,
                                     stderr=subprocess.STDOUT, text=True)

    def result(self) -> tuple[int, str]:
        rc = self.proc.wait()
        self.fh.close()
        text = "\n".join(x for x in self.log.read_text().splitlines() if "TCG doesn't support" not in x)
        return rc, text


@pytest.fixture(scope="module")
def emulations(tmp_path_factory):
    """For each emulated CPU, the probe and the kernel tests, all started at once."""
    qemu = _qemu()
    runs = {}
    for cpu in CPUS:
        out = tmp_path_factory.mktemp(f"cpu-{cpu}")
        runs[cpu] = {"out": out,
                     "probe": _Run([qemu, "-cpu", cpu, *_probe_cmd(out)], out, out / "probe.log"),
                     "tests": _Run([qemu, "-cpu", cpu, sys.executable, "-m", "pytest", "-q", "-x",
                                    "-p", "no:cacheprovider", "-k", KERNEL_SUBSET, *KERNEL_TESTS],
                                   REPO, out / "tests.log")}
    yield runs
    for r in runs.values():
        for key in ("probe", "tests"):
            if r[key].proc.poll() is None:
                r[key].proc.kill()
            r[key].result()


@pytest.fixture(scope="module", params=list(CPUS))
def emulated(request, emulations):
    cpu = request.param
    r = emulations[cpu]
    rc, log = r["probe"].result()
    assert rc == 0, f"{cpu}: the probe exited {rc}\n{log[-3000:]}"
    return cpu, r["out"], json.loads((r["out"] / "probe.json").read_text())


def test_lentis_imports_and_names_the_emulated_cpu(emulated):
    cpu, _, got = emulated
    level, isas = CPUS[cpu]
    info = got["info"]
    assert level in info["cpu_extensions"]
    higher = {"x86-64-v2": ("x86-64-v3", "x86-64-v4"), "x86-64-v3": ("x86-64-v4",)}[level]
    assert not set(higher) & set(info["cpu_extensions"]), info["cpu_extensions"]
    assert info["isas_supported"] == [i for i in isas if i in {n for n, _, _ in _native.ISAS}]
    assert info["isa"] == [i for i in info["isas_built"] if i in info["isas_supported"]][-1]
    assert info["cpu"] and info["modules"]["double"].startswith("lentis._core")


def test_no_module_the_cpu_lacks_is_imported(emulated):
    cpu, _, got = emulated
    supported = set(got["info"]["isas_supported"])
    allowed = _modules_of(supported)
    assert got["loaded"] and set(got["loaded"]) <= allowed, (cpu, got["loaded"])
    assert set(got["ran"].values()) <= supported


def test_emulated_images_are_the_native_module_bits(emulated, tmp_path):
    """Each image the emulated CPU rendered, rendered again natively by the same module
    (the plan), gives the same bits: the emulation changes the CPU, not the arithmetic."""
    cpu, out, got = emulated
    runs_here = set(_native.isas_supported())
    plan = {k: isa for k, isa in got["ran"].items() if isa in runs_here}
    assert plan, "this CPU runs none of the modules the emulated one ran"
    run = subprocess.run(_probe_cmd(tmp_path, plan), capture_output=True, text=True, env=_env(), cwd=tmp_path)
    assert run.returncode == 0, run.stderr[-3000:]
    for key in plan:
        em, nat = np.load(out / f"{key}.npy"), np.load(tmp_path / f"{key}.npy")
        assert np.isfinite(em).all() and em.max() > 0, key
        assert em.tobytes() == nat.tobytes(), f"{cpu}: {key} ({plan[key]}) differs from the native render"


@pytest.mark.parametrize("cpu", list(CPUS))
def test_kernel_tests_pass_under_emulation(cpu, emulations):
    rc, log = emulations[cpu]["tests"].result()
    tail = log[-3000:]
    assert rc == 0, f"{cpu}: pytest exited {rc}\n{tail}"
    assert " passed" in log and " failed" not in log, tail


def test_a_module_this_cpu_refuses_is_never_imported(monkeypatch):
    """The check comes before the import: with the CPU said to support only the
    baseline, asking for any other module is a ValueError and imports nothing."""
    others = [n for n, _, _ in _native.ISAS if n != "baseline"]
    monkeypatch.setattr(_native, "isas_supported", lambda: ["baseline"])
    before = set(sys.modules)
    for isa in others:
        for p in _native.PRECISIONS:
            with pytest.raises(ValueError, match=f"the {isa} kernel module needs a CPU with x86-64-v"):
                _native.load.__wrapped__(isa, p)
    assert not {m for m in set(sys.modules) - before if m.startswith("lentis._core")}


def test_lentis_isa_naming_a_module_the_cpu_lacks_is_a_value_error(tmp_path):
    unsupported = [n for n, _, _ in _native.ISAS if n not in _native.isas_supported()]
    if not unsupported:
        pytest.skip("this CPU runs every instruction set lentis has")
    for isa in unsupported:
        run = subprocess.run([sys.executable, "-c", "import lentis"], capture_output=True, text=True,
                             env={**os.environ, "LENTIS_ISA": isa}, cwd=tmp_path)
        assert run.returncode == 1 and "ValueError" in run.stderr, run.stderr[-2000:]
        assert f"LENTIS_ISA={isa!r}" in run.stderr


def test_imported_modules_are_all_supported_here():
    """After this suite has rendered in every precision, no module of an instruction
    set this CPU lacks is in sys.modules."""
    for p in _native.precisions_built():
        lt.render(lt.Scene(width=4, height=3, precision=p), spp=1, progress=False)
    supported = set(_native.isas_supported())
    loaded = {m.split(".")[-1] for m in sys.modules if m.startswith("lentis._core")}
    allowed = _modules_of(supported)
    assert loaded and loaded <= allowed, loaded
