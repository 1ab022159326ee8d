"""Regenerate the type stubs of the kernel modules (python/lentis/_core*.pyi)
with pybind11-stubgen, or check them (``--check``: exit 1 when they differ).

Every kernel module binds the same API from the same cpp/bindings.cpp, so the
stubs are generated from the modules every CPU can import, the baseline ones
(``_core``, ``_core_f32``); ``_core.pyi`` holds the stub, and every other
module whose generated stub is the same is a one-line stub that re-exports it
(the wider modules of each precision have the stub of its baseline module). The module constants that depend on the build
(ISA, COMPILER, VECTOR_EXTENSIONS, PACKETS, PRECISION) keep their types and
lose their values, so the stubs do not depend on the machine that made them.

    python tools/stubs.py            # write python/lentis/_core*.pyi
    python tools/stubs.py --check    # compare (tests/test_stubs.py)
"""

import argparse
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "python" / "lentis"
#: stub file -> the module it is generated from
STUBS = {"_core": "_core", "_core_avx2": "_core", "_core_avx512": "_core",
         "_core_f32": "_core_f32", "_core_avx2_f32": "_core_f32", "_core_avx512_f32": "_core_f32"}
CONSTANT = re.compile(r"^([A-Z][A-Z0-9_]*): ([\w\[\], ]+) = .*$", re.M)


def generate(module: str) -> str:
    """The stub text of lentis.<module>, from pybind11-stubgen."""
    with tempfile.TemporaryDirectory() as out:
        subprocess.run([sys.executable, "-m", "pybind11_stubgen", f"lentis.{module}", "-o", out],
                       check=True, capture_output=True, text=True)
        text = (Path(out) / "lentis" / f"{module}.pyi").read_text(encoding="utf-8")
    return CONSTANT.sub(r"\1: \2", text)


ALIAS = "# The same bindings as lentis._core (tools/stubs.py).\nfrom ._core import *\n"


def stubs() -> dict:
    made = {m: generate(m) for m in sorted(set(STUBS.values()))}
    out = {}
    for name, source in STUBS.items():
        full = made[source]
        out[name] = full if name == "_core" or full != made["_core"] else ALIAS
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--check", action="store_true", help="compare with the files instead of writing them")
    args = p.parse_args(argv)
    stale = []
    for name, text in stubs().items():
        path = PACKAGE / f"{name}.pyi"
        if args.check:
            if not path.is_file() or path.read_text(encoding="utf-8") != text:
                stale.append(path.name)
        else:
            path.write_text(text, encoding="utf-8")
    if stale:
        print("stale stubs (run python tools/stubs.py):", ", ".join(stale), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
