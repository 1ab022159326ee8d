#!/usr/bin/env bash
# tools/sanitize.sh - build lentis's kernel modules (_core and, on x86-64,
# _core_avx2 and _core_avx512) with AddressSanitizer + UBSan into a separate
# venv and run the test suite under the sanitisers. The tests run the module
# lentis._native picks for this CPU (LENTIS_ISA=baseline|avx2|avx512 picks
# another; the packet tracer runs in every float module and the wider double
# ones).
#
# usage: tools/sanitize.sh [VENV_DIR] [-- PYTEST_ARGS...]
#   VENV_DIR     where the sanitised venv goes (default /tmp/lentis-asan-venv);
#                it is reused when it exists (delete it to force a clean build)
#   PYTEST_ARGS  passed to pytest (default: the whole tests/ directory, -q)
# env:
#   LENTIS_ASAN_BUILD_DIR  CMake build dir (default VENV_DIR/build), kept
#                          outside the source tree so that it never touches the
#                          editable build in build/{wheel_tag}
#   LENTIS_ASAN_REBUILD=1  reinstall lentis into the venv even if it exists
#
# Exit status: non-zero when the build fails, when any test fails, or when any
# sanitiser report was written (even from a subprocess, or one that a test
# caught): reports go to log files under VENV_DIR/reports, which are checked
# after the run and printed.
#
# How: the extension is compiled with -fsanitize=address,undefined
# -fno-sanitize-recover=undefined (CMake option LENTIS_SANITIZE=ON), so any
# UB aborts. The Python interpreter is not instrumented, so libasan must be
# loaded first: LD_PRELOAD=$(gcc -print-file-name=libasan.so). Leak detection
# is off (CPython does not free everything at exit, by design); libstdc++ is
# preloaded too (see below);
# PYTHONMALLOC=malloc routes Python's small-object allocations through malloc
# so that ASan sees them too.
#
# Runtime, measured on the project's 2-core machine while other jobs ran
# (load average 5-8): creating the venv and the sanitised build took 2-6 min
# (121 s and 368 s in two runs; the compile of the three translation units
# dominates), reusing the venv 0 s; the whole suite (783 tests) ran in 192 s
# under ASan + UBSan, about 3x its uninstrumented time. So one CI job fits
# in ~10 min from scratch, ~4 min with a cached venv. For a shorter job pass a
# subset, e.g. `tools/sanitize.sh -- -q tests/test_optics.py tests/test_extremes.py`.
#
# Self-check: a test that overflows a malloc'd buffer through ctypes makes
# this script print the AddressSanitizer report and exit 3.
set -euo pipefail

here=$(cd "$(dirname "$0")/.." && pwd)
venv=/tmp/lentis-asan-venv
if [ $# -gt 0 ] && [ "$1" != "--" ]; then venv=$1; shift; fi
if [ $# -gt 0 ] && [ "$1" = "--" ]; then shift; fi
pytest_args=("$@")
# a test running longer than 5 min (a hang) dumps every thread's Python stack
if [ ${#pytest_args[@]} -eq 0 ]; then pytest_args=(-q -rfEX -o faulthandler_timeout=300 "$here/tests"); fi

build_dir=${LENTIS_ASAN_BUILD_DIR:-$venv/build}
reports=$venv/reports
t0=$(date +%s)

libasan=$(gcc -print-file-name=libasan.so)
if [ ! -e "$libasan" ] || [ "$libasan" = "libasan.so" ]; then
  echo "sanitize: libasan.so not found (gcc -print-file-name=libasan.so gave '$libasan')" >&2
  exit 2
fi
libasan=$(readlink -f "$libasan")
# libstdc++ must be loaded at start-up too: the interpreter does not link it,
# and ASan's __cxa_throw interceptor, resolved when libasan initialises, would
# otherwise be null ("CHECK failed: asan_interceptors.cpp:320
# real___cxa_throw != 0") at the first C++ exception (GCC 12's libasan)
libstdcxx=$(readlink -f "$(g++ -print-file-name=libstdc++.so)")

if [ ! -x "$venv/bin/python" ]; then
  echo "sanitize: creating $venv"
  python3 -m venv "$venv"
  LENTIS_ASAN_REBUILD=1
fi
py=$venv/bin/python

find_core() { find "$venv/lib" -path '*site-packages/lentis/_core*.so' 2>/dev/null | head -1; }
if [ "${LENTIS_ASAN_REBUILD:-0}" = 1 ] || [ -z "$(find_core)" ]; then
  echo "sanitize: building lentis with LENTIS_SANITIZE=ON (build dir $build_dir)"
  "$py" -m pip install -q --upgrade pip >/dev/null 2>&1 || true
  # a regular (non-editable) install: the venv gets its own copy of the package
  # and of the sanitised _core, independent of the source tree's editable build
  "$py" -m pip install -q \
    -C cmake.define.LENTIS_SANITIZE=ON \
    -C cmake.build-type=RelWithDebInfo \
    -C build-dir="$build_dir" \
    "$here[test]"
fi

# Open Image Denoise (pyoidn, a test extra) cannot load under the sanitiser
# runtime: it dlopens its TBB binding with RTLD_DEEPBIND, which ASan refuses
# (google/sanitizers#611) by aborting the process. Without it the denoise
# tests skip, as on any machine without the extra; the kernel is all tested.
"$py" -m pip uninstall -y -q pyoidn >/dev/null 2>&1 || true

# the installed extensions must really be instrumented
# (located by path: importing an ASan build without libasan preloaded aborts)
core=$(find_core)
for so in $(find "$venv/lib" -path '*site-packages/lentis/_core*.so' 2>/dev/null); do
  # (ldd's output taken whole: under pipefail, grep -q quitting at the first
  # match can leave ldd killed by SIGPIPE and fail the pipe on a good build)
  if ! grep -q libasan <<<"$(ldd "$so")"; then
    echo "sanitize: $so is not linked against libasan; is LENTIS_SANITIZE honoured?" >&2
    exit 2
  fi
done
if [ -z "$core" ]; then echo "sanitize: no extension was installed" >&2; exit 2; fi
echo "sanitize: extensions $(find "$venv/lib" -path '*site-packages/lentis/_core*.so' | xargs -n1 basename | tr '\n' ' ')"
t_build=$(( $(date +%s) - t0 ))

rm -rf "$reports"; mkdir -p "$reports"
export LD_PRELOAD="$libasan $libstdcxx"
export ASAN_OPTIONS="detect_leaks=0:halt_on_error=1:abort_on_error=1:log_path=$reports/asan"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:log_path=$reports/ubsan"
export PYTHONMALLOC=malloc
export PYTHONFAULTHANDLER=1
# the tests must import the sanitised copy, never the source tree's
unset PYTHONPATH

cd "$here"
t1=$(date +%s)
set +e
"$py" -m pytest -p no:cacheprovider "${pytest_args[@]}" 2>&1 | tee "$reports/pytest.log"
rc=${PIPESTATUS[0]}
set -e
t_test=$(( $(date +%s) - t1 ))

found=0
for f in "$reports"/asan* "$reports"/ubsan*; do
  [ -e "$f" ] || continue
  found=1
  echo "===== sanitiser report: $f ====="
  cat "$f"
done
if grep -Eq "ERROR: AddressSanitizer|runtime error:|UndefinedBehaviorSanitizer" "$reports/pytest.log"; then
  found=1
fi

echo "sanitize: build/setup ${t_build} s, tests ${t_test} s, pytest exit ${rc}, sanitiser reports: $([ $found = 1 ] && echo YES || echo none)"
if [ $found = 1 ]; then exit 3; fi
exit "$rc"
