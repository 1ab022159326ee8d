"""The kernel module this CPU runs: one build, one module per instruction set
and precision.

The build compiles the same C++ sources into ``_core`` (baseline: SSE2 on
x86-64, the only module on other architectures), ``_core_avx2`` (x86-64-v3:
AVX2, FMA) and ``_core_avx512`` (x86-64-v4: AVX-512 F/BW/DQ/VL), in double
precision, and, where built, into ``_core_f32``, ``_core_avx2_f32`` and
``_core_avx512_f32`` with ``Real = float`` (MODULES; each module says its
own ``PRECISION``). At import the widest instruction set that this CPU (and
its operating system) supports is chosen; ``LENTIS_ISA=baseline|avx2|avx512``
forces one, ``auto`` (or unset) chooses. The modules' images agree within
noise, not to the bit (the AVX2 and AVX-512 modules fuse multiply-adds,
the baseline does not: tests/test_build.py checks each against the
baseline double one), so the choice of instruction set changes speed, not
the image: a module whose vector holds four lanes or more traces the camera
paths in packets as wide as its vector (four to sixteen paths:
cpp/packet.hpp), the baseline double module one path at a time, and scenes
with blobs render in a module no wider than AVX2 (core_for).

Which precision renders a scene is the scene's (``Scene.precision``, resolved
by lentis.precision); ``LENTIS_PRECISION=auto|float|double``, read here once
at import, overrides what "auto" resolves to (AUTO_PRECISION), so that a whole
test suite can run in one precision. A precision whose modules are not built
is treated like a missing ``_core_avx512``: "auto" then renders in double.
"""

from __future__ import annotations

import contextlib
import functools
import importlib
import importlib.util
import os
import platform
from typing import Any, Dict, Iterator, List, Optional

from . import _core as _baseline

#: instruction sets, narrowest first: (name, module, the CPU level it needs).
#: The level is the one the module is compiled for (``-march=x86-64-v4``), as
#: the compiler's ``__builtin_cpu_supports`` names it: the exact feature set,
#: checked against the operating system's XSAVE state, so a module is never
#: imported on a CPU that could fault in its static initialisers.
ISAS = (
    ("baseline", "_core", None),
    ("avx2", "_core_avx2", "x86-64-v3"),
    ("avx512", "_core_avx512", "x86-64-v4"),
)
ENV_VAR = "LENTIS_ISA"
#: the kernel's precisions, the reference first: the C++ ``Real`` type of a module
PRECISIONS = ("double", "float")
PRECISION_ENV_VAR = "LENTIS_PRECISION"
#: module names by (instruction set, precision): a float module is its double one's name + "_f32"
MODULES = {(name, p): module + ("_f32" if p == "float" else "") for name, module, _ in ISAS for p in PRECISIONS}


@functools.lru_cache(maxsize=None)
def _built(module: str) -> bool:
    """Whether the module is installed (asked once per process: build_core_scene asks often)."""
    return module == "_core" or importlib.util.find_spec(f"{__package__}.{module}") is not None


def isas_built(precision: str = "double") -> List[str]:
    """The instruction sets this build has a module of `precision` for."""
    return [name for name, _, _ in ISAS if _built(MODULES[name, precision])]


def precisions_built() -> List[str]:
    """The precisions this build has a module for ("double" always: ``_core``);
    a precision counts when its baseline module is built, which every CPU runs."""
    return [p for p in PRECISIONS if _built(MODULES["baseline", p])]


@functools.lru_cache(maxsize=None)
def _cpu_levels() -> frozenset:
    """The CPU levels this CPU and its OS support, from the baseline module (which every CPU runs)."""
    return frozenset(k for k, v in _baseline.cpu_features().items() if v)


def isas_supported() -> List[str]:
    """The instruction sets this CPU can run (built or not)."""
    have = _cpu_levels()
    return [name for name, _, needs in ISAS if needs is None or needs in have]


def runnable(precision: str = "double") -> List[str]:
    """The instruction sets both built (in `precision`) and runnable on this CPU:
    the only ones lentis ever imports."""
    supported = isas_supported()
    return [name for name in isas_built(precision) if name in supported]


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
    """A render stopped by its progress callback returning True (Renderer.step) or by KeyboardInterrupt."""


def _choose_precision(want: str) -> str:
    """LENTIS_PRECISION's value, checked as LENTIS_ISA's is: a name, and built."""
    if want not in ("auto",) + PRECISIONS:
        raise ValueError(f"{PRECISION_ENV_VAR}={want!r}: must be one of auto, {', '.join(PRECISIONS)}")
    if want != "auto" and want not in precisions_built():
        raise ValueError(f"{PRECISION_ENV_VAR}={want!r}: this build has no {want} module "
                         f"(built: {', '.join(precisions_built())})")
    return want


@functools.lru_cache(maxsize=None)
def load(isa: str, precision: str = "double") -> Any:
    """The kernel module of instruction set `isa` and `precision`, its
    cancellation raising RenderCancelled (set up once per module)."""
    names = [n for n, _, _ in ISAS]
    if isa not in names or precision not in PRECISIONS:
        raise ValueError(f"no kernel module for instruction set {isa!r} and precision {precision!r} "
                         f"(instruction sets: {', '.join(names)}; precisions: {', '.join(PRECISIONS)})")
    if isa not in isas_supported():
        # checked before import: a module's static initialisers already run its
        # instructions, so importing one this CPU lacks kills the process
        raise ValueError(f"the {isa} kernel module needs a CPU with {dict((n, l) for n, _, l in ISAS)[isa]}; "
                         f"this one ({_cpu_name()}) supports: {', '.join(isas_supported())}")
    if isa not in isas_built(precision):
        raise ValueError(f"this build has no {precision}-precision {isa} module "
                         f"(built: {', '.join(isas_built(precision))})")
    module = importlib.import_module(f"{__package__}.{MODULES[isa, precision]}")
    module._set_cancelled_type(RenderCancelled)
    return module


_WANT = os.environ.get(ENV_VAR, "auto").strip().lower() or "auto"  # read once, at import
#: whether LENTIS_ISA chose the module
FORCED = _WANT != "auto"
ISA = _choose(_WANT)
core = load(ISA)
_baseline._set_cancelled_type(RenderCancelled)
#: what Scene(precision="auto") resolves to: "auto" (the rule of lentis.precision),
#: or "float" / "double" as LENTIS_PRECISION says (read once, at import)
AUTO_PRECISION = _choose_precision(os.environ.get(PRECISION_ENV_VAR, "auto").strip().lower() or "auto")


_USING: Optional[str] = None  # the instruction set of a `using` block


@contextlib.contextmanager
def using(isa: str) -> Iterator[None]:
    """Within the block, kernel scenes are built in instruction set `isa`'s
    modules, as if LENTIS_ISA named it (so that a benchmark compares modules
    in one process: benchmarks/mitsuba_compare.py). A scene keeps the module
    it was built in. ValueError if this build or CPU lacks `isa`."""
    global _USING
    for p in precisions_built():
        if isa in isas_built(p):
            load(isa, p)  # (checks the CPU)
    if isa not in isas_built():
        raise ValueError(f"this build has no {isa} module (built: {', '.join(isas_built())})")
    before, _USING = _USING, isa
    try:
        yield
    finally:
        _USING = before


#: the widest instruction set a scene with blobs renders in by default.
#: Blob marches are per-path code (cpp/shapes/blob_model.hpp), in the
#: AVX-512 module measured slower than in the baseline one (on a Xeon: the
#: blobs scene 0.78x, codermind4 0.84x), in the AVX2 module faster (AMD EPYC
#: Zen 1: blobs 1.04x / 1.11x, codermind4 1.11x / 1.46x, double / float;
#: Zen 3: 1.03x / 1.03x and 1.07x / 1.03x; benchmarks/results/isa.md), and
#: a CPU that runs AVX-512 runs AVX2 too.
BLOB_ISA = "avx2"


def core_for(*, blobs: bool, precision: str = "double") -> Any:
    """The module that renders a scene in `precision` ("double" or "float"):
    the chosen instruction set's, except that a scene with blobs renders in
    an instruction set no wider than BLOB_ISA (why there) unless LENTIS_ISA
    forces one. Every module of a precision renders the same image within
    noise, so the choice changes speed only; hence a float build without
    the chosen instruction set's float module renders in the baseline one,
    unless LENTIS_ISA forced that set. A precision with no module at all is
    a ValueError (lentis.precision.resolve turns "auto" into a built one
    first)."""
    if precision not in precisions_built():
        raise ValueError(f"precision {precision!r}: this build has no {precision} module "
                         f"(built: {', '.join(precisions_built())})")
    forced = FORCED or _USING is not None
    isa = _USING or ISA
    if blobs and not forced:
        names = [n for n, _, _ in ISAS]
        isa = names[min(names.index(isa), names.index(BLOB_ISA))]
    if isa not in isas_built(precision):
        if forced:
            why = f"{ENV_VAR}={_WANT!r}" if _USING is None else f"using({isa!r})"
            raise ValueError(f"{why}: this build has no {precision}-precision {isa} module "
                             f"(built: {', '.join(isas_built(precision))})")
        isa = "baseline"
    return load(isa, precision)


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

    Keys: ``isa`` (the module chosen: "baseline", "avx2" or "avx512";
    scenes with blobs render in the baseline one unless it is forced, see
    core_for);
    ``kernel`` (of the chosen double module: "packet", eligible scenes are
    traced in packets as wide as the module's vector, the rest one path at
    a time; "scalar", one path at a time) and ``kernels`` (the same by
    precision, of the modules in ``modules``);
    ``precision`` and ``precisions_built`` (the same list: the precisions
    this build has kernel modules for, ["double"] or ["double", "float"];
    which one renders a scene is the scene's, see lentis.precision);
    ``auto_precision`` (what Scene(precision="auto") resolves to: "auto",
    the rule, unless LENTIS_PRECISION names "float" or "double");
    ``isas_built`` (of the double modules); ``isas_supported`` (by this
    CPU); ``forced`` (whether LENTIS_ISA chose the module);
    ``vector_extensions`` (what the module was compiled to use); ``cpu``
    (its model name), ``cpu_extensions`` (the vector extensions and x86-64
    levels it and its OS support), ``cpu_features`` ({extension: bool}),
    ``machine``; ``modules`` ({precision: the kernel module that renders a
    scene without blobs in it}); ``compiler``; ``version``.
    """
    from ._version import __version__
    return {
        "version": __version__,
        "isa": ISA,
        "kernel": "packet" if core.PACKETS else "scalar",
        "kernels": {p: "packet" if core_for(blobs=False, precision=p).PACKETS else "scalar"
                    for p in precisions_built()},
        "precision": precisions_built(),
        "precisions_built": precisions_built(),
        "auto_precision": AUTO_PRECISION,
        "isas_built": isas_built(),
        "isas_supported": isas_supported(),
        "forced": FORCED,
        "vector_extensions": list(core.VECTOR_EXTENSIONS),
        "cpu": _cpu_name(),
        "machine": platform.machine(),
        "cpu_extensions": sorted(_cpu_levels()),
        "cpu_features": dict(_baseline.cpu_features()),
        "modules": {p: core_for(blobs=False, precision=p).__name__ for p in precisions_built()},
        "compiler": core.COMPILER,
    }
