"""The machine a benchmark ran on, named the same way in every report.

Every speed number lentis publishes names its CPU: the model, the vector
extensions it and its operating system support, and the kernel module that
rendered. All three come from ``lt.build_info()``, the package's own answer
(the baseline module asks the CPU with the compiler's ``__builtin_cpu_supports``),
so a report and the module choice never disagree about what the CPU has.
"""

from __future__ import annotations

import os
import platform

import lentis as lt

#: the extensions worth naming in a report, narrowest first
VECTOR_EXTENSIONS = ("sse2", "sse4.2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512dq", "avx512vl")


def cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def cpu_info() -> tuple[str, list[str]]:
    """The CPU's model name and the vector extensions (of VECTOR_EXTENSIONS) it supports."""
    info = lt.build_info()
    have = set(info.get("cpu_extensions", ()))
    return info["cpu"], [f for f in VECTOR_EXTENSIONS if f in have]


def cpu_generation() -> str | None:
    """The CPU's family and model numbers ("family 25 model 1"), which tell its
    generation where a virtual machine's model name does not ("AMD EPYC" is
    Zen 1 as family 23 model 1, Zen 3 as family 25 model 1); None off Linux."""
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            fields = {}
            for row in f:
                if not row.strip():
                    break
                key, _, value = row.partition(":")
                fields[key.strip()] = value.strip()
    except OSError:
        return None
    if "cpu family" not in fields or "model" not in fields:
        return None
    return f"family {fields['cpu family']} model {fields['model']}"


def describe() -> dict:
    """The CPU (model, vector extensions, x86-64 level), the cores and the modules that render."""
    info = lt.build_info()
    model, ext = cpu_info()
    levels = [lvl for lvl in ("x86-64-v2", "x86-64-v3", "x86-64-v4") if lvl in info.get("cpu_extensions", ())]
    return {"model": model, "generation": cpu_generation(), "vector_extensions": ext, "level": levels[-1] if levels else None,
            "cores": cores(), "machine": platform.machine(), "isa": info["isa"],
            "modules": info.get("modules", {}), "isas_supported": info["isas_supported"]}


def line(m: dict | None = None) -> str:
    """One sentence for a report: 'CPU: <model> (<extensions>), N cores; kernel: <modules>'."""
    m = describe() if m is None else m
    mods = ", ".join(f"{p} {name.rsplit('.', 1)[-1]}" for p, name in m.get("modules", {}).items())
    gen = f"{m['generation']}; " if m.get("generation") else ""
    return (f"CPU: {m['model']} ({gen}{', '.join(m['vector_extensions']) or 'no vector extensions found'}"
            f"{'; ' + m['level'] if m.get('level') else ''}), {m['cores']} cores; kernel modules: {mods or m['isa']}")
