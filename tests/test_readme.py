"""The README as a newcomer uses it: short, with the two set-up commands that
.ci/run parses, and every ```python block and ``lentis ...`` command in it
running as written (tests/docblocks.py says how)."""

import json
import re
import shutil
import subprocess
import sys

import pytest

from conftest import REPO
from docblocks import check_lentis_command, check_python_block, fenced, lentis_commands, needs

README = (REPO / "README.md").read_text(encoding="utf-8")


@pytest.fixture
def folder(tmp_path):
    shutil.copytree(REPO / "scenes", tmp_path / "scenes")
    return tmp_path


def test_the_readme_is_a_front_page():
    assert len(README.splitlines()) <= 150
    assert len(fenced(README, "python")) == 1 and len(lentis_commands(README)) >= 2
    assert "docs/conventions.md" in README and "DESIGN" + ".md" not in README
    for link in ("docs/guide/index.md", "docs/knobs.md", "docs/api.md", "benchmarks/REPORT.md",
                 "CONTRIBUTING.md", "CHANGELOG.md"):
        assert f"]({link})" in README, link


def test_the_set_up_commands_are_kept_as_ci_reads_them():
    for marker, command in (("install-command", ".venv/bin/pip install . && .venv/bin/lentis render"),
                            ("test-command", '.venv/bin/pip install ".[test]" && .venv/bin/python -m pytest -q')):
        block = re.search(rf"<!-- {marker} -->\n```sh\n(.*?)\n```", README, re.S)
        assert block and command in block.group(1), marker


def test_the_speed_headline_is_the_benchmarks_and_names_its_cpu():
    # one headline, not a table: the per-sample ratios of the committed
    # Mitsuba comparison (A, then A2: median of same-round ratios), on its CPU
    section = README.split("## Speed", 1)[1].split("\n## ", 1)[0]
    result = json.loads((REPO / "benchmarks" / "results" / "mitsuba.json").read_text())
    machine, summary = result["machine"], result["speed"]["throughput"]["summary"]
    assert f"{machine['cpu']} (" in section and machine["cpu_generation"] in section
    assert "benchmarks/REPORT.md" in section
    stated = [float(x) for x in re.findall(r"(\d\.\d+)x", section)]
    assert stated == [round(summary[n]["ratio_lentis_t2_vs_llvm"]["median"], 2) for n in ("A", "A2")]


@pytest.mark.parametrize("block", fenced(README, "python"), ids=lambda b: b.strip().splitlines()[-1][:40])
def test_python_block_runs_as_a_script(block, folder):
    if needs(block):
        pytest.skip(needs(block))
    check_python_block(block, folder)


@pytest.mark.parametrize("args", lentis_commands(README), ids=lambda a: " ".join(a)[:50])
def test_lentis_command_runs(args, folder):
    if needs(" ".join(args)):
        pytest.skip(needs(" ".join(args)))
    check_lentis_command(args, folder)


def test_python_dash_m_lentis_is_the_command_line(folder):
    done = subprocess.run([sys.executable, "-m", "lentis", "--version"], cwd=folder, capture_output=True, text=True)
    import lentis
    assert done.returncode == 0 and done.stdout.strip() == f"lentis {lentis.__version__}"
