"""The documentation lives in the repository and cannot go stale: Sphinx (with
MyST for the Markdown pages and autodoc for the docstrings) builds it with
warnings as errors, every public name has its entry in the API reference,
every code block of every page runs (tests/docblocks.py), every page names
only files that exist, every speed figure names the CPU it was measured on,
and no tracked file points to a document outside the repository."""

import re
import shutil
import subprocess
import sys

import pytest

import lentis as lt

from conftest import REPO
from docblocks import check_lentis_command, check_python_block, fenced, lentis_commands, needs

pytest.importorskip("sphinx")
pytest.importorskip("myst_parser")

DOCS = REPO / "docs"
PAGES = sorted(p for p in DOCS.rglob("*.md") if "_build" not in p.parts)
GUIDE = ["scenes", "camera", "materials", "blobs", "rendering", "denoising", "batches", "cli", "notebooks"]
CPU = re.compile(r"Xeon|EPYC|Ryzen|Core i\d|Apple M\d|Graviton|Neoverse")
SPEED = re.compile(r"\d\.\d+x\b|µs|M samples/s|\d+\.\d+ s\b")


def rel(p):
    return str(p.relative_to(REPO))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("html")
    done = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-E", "-q", "-b", "html",
                           str(DOCS), str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-5000:]
    return out


def test_the_docs_build_with_warnings_as_errors(built):
    for page in ["index", "api", "conventions", "knobs", *(f"guide/{g}" for g in ["index", *GUIDE])]:
        assert (built / f"{page}.html").is_file(), page
    assert "Render a scene to a float32" in (built / "api.html").read_text(encoding="utf-8")


def test_api_reference_has_every_public_name(built):
    page = (built / "api.html").read_text(encoding="utf-8")
    missing = [name for name in lt.__all__
               if f'id="module-lentis.{name}"' not in page and not re.search(rf'id="lentis\.[\w.]*\.{name}"', page)]
    assert not missing, missing
    for mod in ["sweeps", "manifest", "executors", "optics", "kernel_scene", "batch", "render", "scene"]:
        assert f'id="module-lentis.{mod}"' in page, mod


def test_the_guide_covers_what_it_promises():
    assert [p.stem for p in sorted((DOCS / "guide").glob("*.md")) if p.stem != "index"] == sorted(GUIDE)
    toc = (DOCS / "index.md").read_text(encoding="utf-8")
    for g in GUIDE:
        assert f"guide/{g}" in toc, g


BLOCKS = [(rel(p), b) for p in PAGES for b in fenced(p.read_text(encoding="utf-8"), "python")]
COMMANDS = [(rel(p), c) for p in PAGES for c in lentis_commands(p.read_text(encoding="utf-8"), inline=False)]


@pytest.fixture
def folder(tmp_path):
    shutil.copytree(REPO / "scenes", tmp_path / "scenes")
    return tmp_path


def test_the_pages_have_code_that_runs():
    assert len(BLOCKS) >= 10 and len(COMMANDS) >= 8
    assert {page for page, _ in BLOCKS} >= {f"docs/guide/{g}.md" for g in GUIDE[:7]}


@pytest.mark.parametrize("page,block", BLOCKS, ids=[f"{p}:{b.strip().splitlines()[-1][:30]}" for p, b in BLOCKS])
def test_python_block_runs_as_a_script(page, block, folder):
    if needs(block):
        pytest.skip(needs(block))
    check_python_block(block, folder)


@pytest.mark.parametrize("page,args", COMMANDS, ids=[f"{p}:{' '.join(a)[:40]}" for p, a in COMMANDS])
def test_lentis_command_runs(page, args, folder):
    if needs(" ".join(args)):
        pytest.skip(needs(" ".join(args)))
    check_lentis_command(args, folder)


def test_the_batch_block_runs_in_the_repl(folder):
    # an interactive session has no __main__ file, the case a process pool cannot serve
    block = next(b for _, b in BLOCKS if "render_many(sweep" in b)
    done = subprocess.run([sys.executable, "-i", "-q"], input=block + "\n", cwd=folder, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr[-3000:]
    assert done.stdout.startswith("6 scenes,")
    assert len((folder / "out" / "focus" / "manifest.jsonl").read_text().splitlines()) == 6


def tracked_files():
    names = subprocess.run(["git", "ls-files"], cwd=REPO, capture_output=True, text=True, check=True).stdout
    return [REPO / n for n in names.splitlines() if (REPO / n).is_file()]


def test_no_tracked_file_mentions_a_design_document_outside_the_repository():
    needle = "DESIGN" + ".md"          # spelled in two parts so that this file does not match itself
    hits = []
    for path in tracked_files():
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue                   # images and other binary files
        hits += [f"{path.relative_to(REPO)}:{i}" for i, line in enumerate(text.splitlines(), 1) if needle in line]
    assert not hits, hits


@pytest.mark.parametrize("doc", ["README.md", "CONTRIBUTING.md", "CHANGELOG.md", *map(rel, PAGES)])
def test_pages_name_only_files_that_exist(doc):
    text = (REPO / doc).read_text(encoding="utf-8")
    base = (REPO / doc).parent
    links = [p for p in re.findall(r"\]\(([^)#]+)\)", text) if "://" not in p]
    paths = re.findall(r"`((?:scenes|benchmarks|tests|docs|notebooks|cpp|tools|python)/[\w./-]+)`", text)
    missing = [p for p in links if not (base / p).exists()] + [p for p in paths if not (REPO / p).exists()]
    assert not missing, missing


@pytest.mark.parametrize("doc", ["README.md", *map(rel, PAGES)])
def test_every_speed_figure_names_its_cpu(doc):
    """A page with measured speeds names the CPU in its opening or in the section of the figures."""
    prose = re.sub(r"(?ms)^```.*?^```", "", (REPO / doc).read_text(encoding="utf-8"))   # not the code
    sections = re.split(r"(?m)^#+ ", prose)
    opening = sections[0] + (sections[1] if len(sections) > 1 else "")
    bad = [s.splitlines()[0] for s in sections[1:] if SPEED.search(s) and not CPU.search(s) and not CPU.search(opening)]
    assert not bad, bad


def test_the_speed_check_sees_speeds():
    assert SPEED.search("1.35x the baseline") and SPEED.search("0.41 µs") and not SPEED.search("over 2 s")


def test_conventions_state_the_formulas_the_tests_use():
    text = (DOCS / "conventions.md").read_text(encoding="utf-8")
    for formula in ["fwd   = normalize(look_at - position)", "right = normalize(cross(fwd, up))",
                    "up'   = cross(right, fwd)",
                    "d = (2 px / W - 1) tan(fov/2) right + (1 - 2 py / H) tan(fov/2) (H / W) up' + fwd",
                    "u = atan2(d.x, -d.z) / 2pi", "v = acos(d.y) / pi", "+x, -x, +y, -y, +z, -z",
                    "F(p) = sum_i s_i R^2 / |p - c_i|^2", "reflection * F", "transmission * (1 - F)"]:
        assert formula in text, formula
