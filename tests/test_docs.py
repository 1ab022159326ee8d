"""The documentation lives in the repository and cannot go stale: the API
reference is built from the docstrings with pdoc (into a temporary folder),
every public name appears in it, the guides exist and name only files that
exist, and no tracked file points to a document outside the repository."""

import re
import subprocess
import warnings

import pytest

import lentis as lt

from conftest import REPO

pdoc = pytest.importorskip("pdoc")

MODULES = ["lentis", "lentis.batch", "lentis.cli", "lentis.generators", "lentis.io", "lentis.render",
           "lentis.scene", "lentis.scenefile", "lentis.tonemap", "lentis.tutorial_format", "lentis.studies",
           "lentis.precision"]


@pytest.fixture(scope="module")
def api(tmp_path_factory):
    out = tmp_path_factory.mktemp("api")
    with warnings.catch_warnings():
        # "lentis" already brings the submodules it exports under the same name (render, ...)
        warnings.filterwarnings("ignore", message=".*has already been added", category=UserWarning)
        pdoc.pdoc(*MODULES, output_directory=out)
    return out


def test_api_reference_has_every_public_name(api):
    page = (api / "lentis.html").read_text(encoding="utf-8")
    missing = [name for name in lt.__all__ if f'id="{name}"' not in page and f"lentis/{name}.html" not in page]
    assert not missing, missing
    # the docstrings themselves are there, not only the names
    assert "Render a scene to a float32" in (api / "lentis" / "render.html").read_text(encoding="utf-8")
    assert "Render many scenes in parallel" in (api / "lentis" / "batch.html").read_text(encoding="utf-8")
    for mod in MODULES[1:]:
        assert (api / "lentis" / f"{mod.split('.')[1]}.html").is_file(), mod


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


@pytest.mark.parametrize("doc", ["README.md", "docs/conventions.md", "docs/knobs.md"])
def test_guides_name_only_files_that_exist(doc):
    text = (REPO / doc).read_text(encoding="utf-8")
    base = (REPO / doc).parent
    links = re.findall(r"\]\(([^)#]+)\)", text)
    paths = re.findall(r"`((?:scenes|benchmarks|tests|docs|notebooks|cpp|tools)/[\w./-]+)`", text)
    assert links or paths
    pending = {"scenes/codermind4.txt"}          # the tutorial-format scene, merged from its own branch
    missing = [p for p in links if not (base / p).exists()] + [p for p in paths if not (REPO / p).exists()
                                                                and p not in pending]
    assert not missing, missing


def test_conventions_state_the_formulas_the_tests_use():
    text = (REPO / "docs" / "conventions.md").read_text(encoding="utf-8")
    for formula in ["fwd   = normalize(look_at - position)", "right = normalize(cross(fwd, up))",
                    "up'   = cross(right, fwd)",
                    "d = (2 px / W - 1) tan(fov/2) right + (1 - 2 py / H) tan(fov/2) (H / W) up' + fwd",
                    "u = atan2(d.x, -d.z) / 2pi", "v = acos(d.y) / pi", "+x, -x, +y, -y, +z, -z",
                    "F(p) = sum_i s_i R^2 / |p - c_i|^2", "reflection * F", "transmission * (1 - F)"]:
        assert formula in text, formula
