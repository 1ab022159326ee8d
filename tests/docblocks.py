"""Running the code of a Markdown page as a newcomer would: every ```python
block as a script in a fresh folder (beside a copy of ``scenes/``), every
``lentis ...`` command line (in ```sh blocks and in inline code) from that
folder too. Shared by tests/test_readme.py (README.md) and tests/test_docs.py
(docs/).

The ``lentis render`` commands get ``--width 80 --height 60 --spp 4`` appended
(argparse keeps the last value), so that the suite stays fast; with
``LENTIS_README_FULL=1`` they run exactly as written.
"""

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import lentis as lt
from lentis.denoise import available as denoise_available

FULL = os.environ.get("LENTIS_README_FULL") == "1"
SMALL = ["--width", "80", "--height", "60", "--spp", "4"]
IMAGE = re.compile(r"""["']([\w./-]+\.(?:png|exr|jpg|hdr))["']""")


def fenced(text, lang):
    return re.findall(rf"^```{lang}\n(.*?)^```", text, flags=re.M | re.S)


def lentis_commands(text, inline=True):
    """Every ``lentis`` command of a page, as argument lists after the program name: those of
    its ```sh blocks and, with ``inline``, of its inline code (the README writes whole
    commands there; the docs pages mention options, `lentis render --f-number`)."""
    lines = [seg for block in fenced(text, "sh") for line in block.splitlines() for seg in line.split("&&")]
    if inline:
        lines += re.findall(r"`((?:\.venv/bin/)?lentis [^`]*)`", text)
    cmds = []
    for line in lines:
        words = shlex.split(line.strip())
        if words and words[0] in ("lentis", ".venv/bin/lentis") and words[1:] not in cmds:
            if not any(w.isupper() and w.isalpha() for w in words[1:]):    # placeholders: lentis info SCENE
                cmds.append(words[1:])
    return cmds


def needs(text):
    """Why an example cannot run here, or None."""
    if "denoise" in text and not denoise_available():
        return "needs Open Image Denoise (pyoidn, the denoise extra; tools/sanitize.sh leaves it out)"
    return None


def run(args, cwd, timeout=600):
    return subprocess.run(args, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def check_python_block(block, folder):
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
    return done


def check_lentis_command(args, folder):
    extra = SMALL if args[:1] == ["render"] and not FULL else []
    done = run([sys.executable, "-m", "lentis", *args, *extra], folder)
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
    return done
