"""Execute every notebook in notebooks/ with nbclient and check what it produced.

Each notebook runs in a fresh ``python3`` kernel of *this* interpreter (a
kernelspec written to a temporary JUPYTER_PATH, so a user's own "python3"
kernelspec cannot substitute another Python), with the working directory
notebooks/ and the notebooks' default (small) SCALE and SPP. The executed
copy is written to a temporary directory, read back, and must hold
matplotlib / Image figures (image/png outputs) and no error outputs.

A separate test checks, in a live kernel, that ``lt.render(progress=True)``
shows a tqdm bar and that interrupting the kernel (the notebook's stop
button, SIGINT) stops a long render cleanly: KeyboardInterrupt in that cell,
the Renderer's image unchanged, and the kernel alive for the next cell.
"""

import json
import os
import sys
import threading
import time
from pathlib import Path

import pytest

from conftest import LIVENESS

nbformat = pytest.importorskip("nbformat")
nbclient = pytest.importorskip("nbclient")
pytest.importorskip("ipykernel")
pytest.importorskip("matplotlib")
pytest.importorskip("ipywidgets")

REPO = Path(__file__).resolve().parent.parent
NB_DIR = REPO / "notebooks"
NOTEBOOKS = sorted(NB_DIR.glob("*.ipynb"))
EXPECTED = {"aperture_focus", "blobs", "fresnel", "speed_accuracy"}
CELL_TIMEOUT = 180            # seconds per cell (the defaults take a few)
MIN_FIGURES = {"aperture_focus": 5, "blobs": 4, "fresnel": 5, "speed_accuracy": 3}


@pytest.fixture(scope="module")
def kernel_env(tmp_path_factory):
    """A python3 kernelspec for sys.executable, first on JUPYTER_PATH; the
    notebooks' own environment variables cleared (defaults, no figure files)."""
    root = tmp_path_factory.mktemp("jupyter")
    spec = root / "kernels" / "python3"
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "Python 3 (lentis tests)", "language": "python"}))
    saved = dict(os.environ)
    os.environ["JUPYTER_PATH"] = str(root) + os.pathsep + os.environ.get("JUPYTER_PATH", "")
    os.environ["MPLBACKEND"] = "module://matplotlib_inline.backend_inline"
    for k in ("LENTIS_NB_SCALE", "LENTIS_NB_SPP", "LENTIS_NB_FIGURES", "LENTIS_NB_LIVE"):
        os.environ.pop(k, None)
    yield
    os.environ.clear()
    os.environ.update(saved)


def _client(nb, **kw):
    return nbclient.NotebookClient(nb, kernel_name="python3", timeout=CELL_TIMEOUT,
                                   resources={"metadata": {"path": str(NB_DIR)}}, **kw)


def _outputs(nb):
    for i, cell in enumerate(nb.cells):
        for out in cell.get("outputs", []):
            yield i, out


def test_the_notebooks_are_there():
    assert {p.stem for p in NOTEBOOKS} == EXPECTED


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_stored_without_outputs_and_with_parameters_first(path):
    nb = nbformat.read(path, as_version=4)
    nbformat.validate(nb)
    assert nb.metadata["kernelspec"]["name"] == "python3"
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None, "clear the outputs before committing"
    first = next(c for c in nb.cells if c.cell_type == "code")
    assert "SCALE =" in first.source and "SPP =" in first.source
    assert "parameters" in first.metadata.get("tags", [])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_executes(path, kernel_env, tmp_path):
    nb = nbformat.read(path, as_version=4)
    t0 = time.perf_counter()
    _client(nb).execute()            # raises CellExecutionError on the first failing cell
    elapsed = time.perf_counter() - t0
    out = tmp_path / path.name
    nbformat.write(nb, out)
    done = nbformat.read(out, as_version=4)
    errors = [(i, o.get("ename"), o.get("evalue")) for i, o in _outputs(done) if o.output_type == "error"]
    assert not errors
    pngs = [i for i, o in _outputs(done) if "image/png" in o.get("data", {})]
    assert len(pngs) >= MIN_FIGURES[path.stem], f"only {len(pngs)} image/png outputs"
    # every code cell ran
    assert all(c.execution_count for c in done.cells if c.cell_type == "code")
    # no stderr tracebacks or warnings from lentis itself
    stderr = "".join(o.get("text", "") for _, o in _outputs(done) if o.get("name") == "stderr")
    assert "Traceback" not in stderr
    print(f"{path.name}: {elapsed:.1f} s, {len(pngs)} figures")


PROGRESS_NB = [
    # 0: setup
    """import time
import numpy as np
import lentis as lt
scene = lt.load_scene("../scenes/dof.toml").replace(width=64, height=36)
r = lt.Renderer(scene, threads=2)
r.step(1)
before = r.image.copy()""",
    # 1: a progress bar in the notebook
    """img = lt.render(scene, spp=16, progress=True)
print("rendered", img.shape)""",
    # 2: a render of hours, interrupted by the test
    """t0 = time.perf_counter()
r.step(1 << 20, progress=True)""",
    # 3: the kernel survived, the renderer's image is untouched
    """print("alive", f"{time.perf_counter() - t0:.2f}", r.spp, np.array_equal(r.image, before))
r.step(1)
print("still renders", r.spp)""",
]


def test_progress_bar_and_interrupt(kernel_env):
    from nbformat.v4 import new_code_cell, new_notebook

    nb = new_notebook(cells=[new_code_cell(s) for s in PROGRESS_NB])
    nb.cells[2].metadata["tags"] = ["raises-exception"]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    client = _client(nb)
    with client.setup_kernel():
        client.execute_cell(nb.cells[0], 0)
        client.execute_cell(nb.cells[1], 1)

        def interrupt():
            # the notebook's stop button: the kernel manager sends SIGINT
            from jupyter_core.utils import run_sync
            run_sync(client.km.interrupt_kernel)()

        timer = threading.Timer(1.0, interrupt)
        t0 = time.perf_counter()
        timer.start()
        try:
            client.execute_cell(nb.cells[2], 2)
        finally:
            timer.cancel()
        stopped_after = time.perf_counter() - t0
        client.execute_cell(nb.cells[3], 3)

    # the bar: tqdm.auto picks the notebook (ipywidgets) bar in a kernel
    bar = [o for o in nb.cells[1].outputs
           if "application/vnd.jupyter.widget-view+json" in o.get("data", {}) or o.get("name") == "stderr"]
    assert bar, nb.cells[1].outputs
    assert any("rendered (36, 64, 3)" in o.get("text", "") for o in nb.cells[1].outputs)
    errs = [o for o in nb.cells[2].outputs if o.output_type == "error"]
    assert [e.ename for e in errs] == ["KeyboardInterrupt"], nb.cells[2].outputs
    assert stopped_after < LIVENESS, f"the interrupted render took {stopped_after:.1f} s to stop"
    text = "".join(o.get("text", "") for o in nb.cells[3].outputs)
    assert "alive" in text and text.split("\n")[0].endswith(" 1 True"), text
    assert "still renders 2" in text
