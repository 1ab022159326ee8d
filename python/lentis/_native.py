"""The kernel module this CPU runs: one build, one module per instruction set.

The build compiles the same C++ sources into ``_core`` (baseline: SSE2 on
x86-64, the only module on other architectures) and ``_core_avx512``
(x86-64-v4: AVX-512 F/BW/DQ/VL). At import the widest module that this CPU
(and its operating system) supports is chosen; ``LENTIS_ISA=baseline|avx512``
forces one, ``auto`` (or unset) chooses. (An AVX2 module measured slower
than the baseline with packets: docs/knobs.md.) All modules compute
bit-identical images (no fused multiply-add is formed by the compiler), so the
choice changes speed only: the AVX-512 module traces the camera paths in
packets of eight (cpp/packet.hpp), the baseline one path at a time, and scenes
with blobs render in the baseline module (core_for).
"""

from __future__ import annotations

import importlib
import importlib.util
import os
import platform
from typing import Any, Dict, List

from . import _core as _baseline

#: instruction sets, narrowest first: (name, module, CPU features it needs)
ISAS = (
    ("baseline", "_core", ()),
    ("avx512", "_core_avx512", ("avx", "avx2", "fma", "bmi2", "avx512f", "avx512bw", "avx512dq", "avx512vl")),
)
ENV_VAR = "LENTIS_ISA"


def _built(module: str) -> bool:
    return module == "_core" or importlib.util.find_spec(f"{__package__}.{module}") is not None


def isas_built() -> List[str]:
    """The instruction sets this build has a module for."""
    return [name for name, module, _ in ISAS if _built(module)]


def isas_supported() -> List[str]:
    """The instruction sets this CPU can run (built or not)."""
    have = _baseline.cpu_features()
    return [name for name, _, needs in ISAS if all(have.get(f, False) for f in needs)]


def _choose(want: str) -> str:
    names = [n for n, _, _ in ISAS]
    if want not in names + ["auto"]:
        raise ValueError(f"{ENV_VAR}={want!r}: must be one of auto, {', '.join(names)}")
    built, runs = isas_built(), isas_supported()
    if want == "auto":
        return [n for n in names if n in built and n in runs][-1]
    if want not in built:
        raise ValueError(f"{ENV_VAR}={want!r}: this build has no {want} module (built: {', '.join(built)})")
    if want not in runs:
        raise ValueError(f"{ENV_VAR}={want!r}: this CPU cannot run it (supported: {', '.join(runs)})")
    return want


class RenderCancelled(RuntimeError):
    """A render stopped by Renderer.cancel(), a progress callback or KeyboardInterrupt."""


def load(isa: str) -> Any:
    """The kernel module of instruction set `isa`."""
    module = importlib.import_module(f"{__package__}.{dict((n, m) for n, m, _ in ISAS)[isa]}")
    module._set_cancelled_type(RenderCancelled)
    return module


_WANT = os.environ.get(ENV_VAR, "auto").strip().lower() or "auto"  # read once, at import
#: whether LENTIS_ISA chose the module
FORCED = _WANT != "auto"
ISA = _choose(_WANT)
core = load(ISA)
_baseline._set_cancelled_type(RenderCancelled)


def core_for(*, blobs: bool) -> Any:
    """The module that renders a scene: the chosen one, except that a scene
    with blobs renders in the baseline module unless LENTIS_ISA forces one.
    Blob marches are per-path code, measured slower in the AVX-512 module
    (benchmarks/results/isa.md: the blobs scene 0.78x, codermind4 0.84x),
    where packets speed up only a blob scene's camera rays, samples,
    environment lookups and its vertices on spheres and planes. Every module
    gives the same bits, so the choice changes speed only."""
    return _baseline if blobs and not FORCED else core


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def build_info() -> Dict[str, Any]:
    """Which kernel runs here, and what it could have been.

    Keys: ``isa`` (the module chosen: "baseline" or "avx512";
    scenes with blobs render in the baseline one unless it is forced, see
    core_for);
    ``kernel`` ("packet": eligible scenes are traced in packets of eight
    paths, the rest one path at a time; "scalar": one path at a time);
    ``precision`` (the precisions the kernel computes in: ["double"]);
    ``isas_built``; ``isas_supported`` (by this CPU); ``forced`` (whether
    LENTIS_ISA chose the module); ``vector_extensions`` (what the module
    was compiled to use); ``cpu`` (its name), ``machine``, ``cpu_features``
    ({extension: bool}); ``compiler``; ``version``.
    """
    from . import __version__
    return {
        "version": __version__,
        "isa": ISA,
        "kernel": "packet" if core.PACKETS else "scalar",
        "precision": ["double"],
        "isas_built": isas_built(),
        "isas_supported": isas_supported(),
        "forced": FORCED,
        "vector_extensions": list(core.VECTOR_EXTENSIONS),
        "cpu": _cpu_name(),
        "machine": platform.machine(),
        "cpu_features": dict(_baseline.cpu_features()),
        "compiler": core.COMPILER,
    }
