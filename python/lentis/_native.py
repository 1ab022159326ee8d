"""What the kernel module is built for, and what the CPU it runs on has.

The kernel is built once, for the baseline instruction set of its target
(SSE2 on x86-64; no -march=native), so one build runs on any CPU of its
architecture. It traces one scalar double-precision path at a time.
"""

from __future__ import annotations

import platform
from typing import Any, Dict

from . import _core

#: how the kernel traces (reported by build_info and in render stats)
KERNEL = "scalar"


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
    """Which kernel runs here.

    Keys: ``version``; ``kernel`` (how it traces: "scalar", one path at a
    time); ``precision`` (the precisions it computes in: ["double"]);
    ``vector_extensions`` (what the module was compiled to use, e.g.
    ["sse2"]); ``cpu`` (the CPU's name), ``machine``, ``cpu_features``
    ({extension: bool} of this CPU and operating system, on x86-64);
    ``compiler``.
    """
    from . import __version__
    return {
        "version": __version__,
        "kernel": KERNEL,
        "precision": ["double"],
        "vector_extensions": list(_core.VECTOR_EXTENSIONS),
        "cpu": _cpu_name(),
        "machine": platform.machine(),
        "cpu_features": dict(_core.cpu_features()),
        "compiler": _core.COMPILER,
    }
