"""The README as a newcomer uses it: every ```python block runs as a script in a
fresh folder (beside a copy of ``scenes/``), and every ``lentis ...`` command line
(in ```sh blocks and in inline code) runs, from that folder too.

The ``lentis render`` commands get ``--width 80 --height 60 --spp 4`` appended
(argparse keeps the last value), so that the suite stays fast; with
``LENTIS_README_FULL=1`` they run exactly as written. Python blocks run as
written: the README keeps them small.
"""

import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import lentis as lt
from lentis.denoise import available as denoise_available

from conftest import REPO

README = (REPO / "README.md").read_text(encoding="utf-8")
FULL = os.environ.get("LENTIS_README_FULL") == "1"
SMALL = ["--width", "80", "--height", "60", "--spp", "4"]
IMAGE = re.compile(r"""["']([\w./-]+\.(?:png|exr|jpg|hdr))["']""")


def fenced(lang):
    return re.findall(rf"^```{lang}\n(.*?)^```", README, flags=re.M | re.S)


def lentis_commands():
    """Every ``lentis`` command of the README, as argument lists after the program name."""
    lines = [seg for block in fenced("sh") for line in block.splitlines() for seg in line.split("&&")]
    lines += re.findall(r"`((?:\.venv/bin/)?lentis [^`]*)`", README)
    cmds = []
    for text in lines:
        words = shlex.split(text.strip())
        if words and words[0] in ("lentis", ".venv/bin/lentis") and words[1:] not in cmds:
            cmds.append(words[1:])
    return cmds


def needs(text):
    """Why a README example cannot run yet (a feature being merged from another branch), or None."""
    if "scene_from_dict" in text and not hasattr(lt, "scene_from_dict"):
        return "lt.scene_from_dict is not exported yet"
    if "focal_length_mm" in text and not hasattr(lt.Camera.physical(50, 2.0), "focal_length_mm"):
        return "Camera.physical does not keep focal_length_mm yet"
    if "codermind4.txt" in text and not (REPO / "scenes" / "codermind4.txt").is_file():
        return "scenes/codermind4.txt is not in the repository yet"
    if "denoise" in text and not denoise_available():
        return "needs Open Image Denoise (pyoidn, the denoise extra; tools/sanitize.sh leaves it out)"
    return None


@pytest.fixture
def folder(tmp_path):
    shutil.copytree(REPO / "scenes", tmp_path / "scenes")
    return tmp_path


def run(args, cwd, timeout=600):
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def test_the_readme_has_what_the_tests_run():
    assert len(fenced("python")) >= 4 and len(lentis_commands()) >= 8
    assert "docs/conventions.md" in README and "DESIGN" + ".md" not in README


@pytest.mark.parametrize("block", fenced("python"), ids=lambda b: b.strip().splitlines()[-1][:40])
def test_python_block_runs_as_a_script(block, folder):
    if needs(block):
        pytest.skip(needs(block))
    script = folder / "example.py"
    script.write_text(block, encoding="utf-8")
    done = run([sys.executable, str(script)], folder)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "Traceback" not in done.stderr and "Error" not in done.stderr
    for name in IMAGE.findall(block):      # every image it names was written
        if not name.startswith("scenes/"):
            assert lt.read_image(folder / name).ndim == 3, name
    for out in re.findall(r"""render_many\([^,]+, ["']([\w/]+)["']""", block):
        assert (folder / out / "manifest.jsonl").is_file()


@pytest.mark.parametrize("args", lentis_commands(), ids=lambda a: " ".join(a)[:50])
def test_lentis_command_runs(args, folder):
    if needs(" ".join(args)):
        pytest.skip(needs(" ".join(args)))
    extra = SMALL if args[:1] == ["render"] and not FULL else []
    done = run([sys.executable, "-m", "lentis.cli", *args, *extra], folder)
    assert done.returncode == 0, done.stderr[-3000:]
    if args[:1] == ["render"]:
        scene = args[1] if len(args) > 1 and not args[1].startswith("-") else "codermind4"
        out = args[args.index("-o") + 1] if "-o" in args else Path(scene).stem + ".png"
        image = lt.read_image(folder / out)           # -o, or the scene's name by default
        assert not extra or image.shape[:2] == (60, 80)
    elif args[:1] == ["sweep"]:
        n = int(args[args.index("--random-blobs") + 1])
        lines = (folder / args[args.index("-o") + 1] / "manifest.jsonl").read_text().splitlines()
        assert len(lines) == n
    elif args[:1] == ["info"]:
        assert "focal length" in done.stdout and "cost: about" in done.stdout
    elif args == ["--version"]:
        assert done.stdout.strip() == f"lentis {lt.__version__}"
    elif args[:1] == ["convert"]:
        assert lt.load_scene(folder / args[2]).width > 0


def test_the_batch_block_runs_in_the_repl(folder):
    # an interactive session has no __main__ file, the case a process pool cannot serve
    block = next(b for b in fenced("python") if "render_many(sweep" in b)
    done = subprocess.run([sys.executable, "-i", "-q"], input=block + "\n", cwd=folder, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr[-3000:]
    assert done.stdout.startswith("6 scenes,")
    assert len((folder / "out" / "focus" / "manifest.jsonl").read_text().splitlines()) == 6
