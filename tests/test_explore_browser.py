"""The explore panel in a real browser: JupyterLab on 127.0.0.1, driven by Selenium over the
system's Chromium (``.ci/run`` installs chromium and chromium-driver when they are missing).

A notebook calls ``explore`` on scenes/dof.toml at 320x180; the test checks that the readouts
at start are the scene's camera, that f-number and aperture diameter agree, that a click on a
sphere focuses at its depth (within 1 %), and that after dragging each slider the panel
settles: the image on display is the final stage of the last control state (the badge's
``data-settings`` equal the state's), no render is left running (every render started has
finished or was cancelled) and nothing renders on afterwards. No assert is on a duration: the
tests wait for those events with a generous liveness timeout (LIVENESS), which also covers a
cold first start on a slow or emulated CPU. How long a settle takes is a benchmark figure
(``benchmarks/explore_settle.py``, named with its CPU), printed here for the log only. It
screenshots the panel into the test's tmp folder, and into docs/explore_panel.png when
LENTIS_SCREENSHOT is set.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import lentis as lt

from conftest import SANITIZED

REPO = Path(__file__).resolve().parent.parent
W, H, SPP = 320, 180, 16
LIVENESS = 120.0    # seconds to wait for an event before the panel counts as stuck (not a speed bound)

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
pytestmark = [
    pytest.mark.skipif(CHROMIUM is None or CHROMEDRIVER is None,
                       reason="needs the system's chromium and chromedriver (apt-get install chromium "
                              "chromium-driver; .ci/run does it)"),
    # under tools/sanitize.sh chromedriver inherits the ASan preload and aborts
    # at start (its shadow memory range is taken); the panel's Python is tested
    # by tests/test_explore.py there
    pytest.mark.skipif(SANITIZED, reason="chromedriver cannot start with libasan preloaded"),
]
selenium = pytest.importorskip("selenium", reason="needs selenium (pip install '.[test]')")
pytest.importorskip("jupyterlab", reason="needs jupyterlab (pip install '.[test]')")
pytest.importorskip("ipyevents", reason="needs ipyevents (pip install '.[test]')")

from selenium import webdriver  # noqa: E402
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.common.keys import Keys  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402


def _scene():
    return lt.load_scene(REPO / "scenes" / "dof.toml").replace(width=W, height=H)


def _notebook(path: Path) -> None:
    code = (f"import lentis as lt\nfrom lentis.notebook import explore\n"
            f"scene = lt.load_scene({str(REPO / 'scenes' / 'dof.toml')!r}).replace(width={W}, height={H})\n"
            f"ex = explore(scene, spp={SPP}, physical=True, threads=2)\nex")
    nb = {"cells": [{"cell_type": "code", "execution_count": None, "id": "panel", "metadata": {},
                     "outputs": [], "source": code}],
          "metadata": {"kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"}},
          "nbformat": 4, "nbformat_minor": 5}
    path.write_text(json.dumps(nb))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """JupyterLab serving a tmp folder with the panel notebook; killed (process group) at the end."""
    root = tmp_path_factory.mktemp("lab")
    _notebook(root / "panel.ipynb")
    settings = root / ".settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)
    (settings / "notification.jupyterlab-settings").write_text('{"fetchNews": "false"}')
    port = _free_port()
    cmd = [sys.executable, "-m", "jupyterlab", "--no-browser", "--ip=127.0.0.1", f"--port={port}",
           "--IdentityProvider.token=", "--ServerApp.password=", f"--ServerApp.root_dir={root}",
           f"--LabApp.user_settings_dir={root / '.settings'}", f"--LabApp.workspaces_dir={root / '.ws'}"]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-root")
    env = {**os.environ, "JUPYTER_CONFIG_DIR": str(root / ".jupyter"),
           "JUPYTER_RUNTIME_DIR": str(root / ".runtime"), "PYTHONUNBUFFERED": "1"}
    log = open(root / "lab.log", "wb")
    proc = subprocess.Popen(cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        url = f"http://127.0.0.1:{port}"
        deadline = time.monotonic() + LIVENESS
        while True:
            try:
                urllib.request.urlopen(url + "/api/status", timeout=1).read()
                break
            except OSError:
                if proc.poll() is not None or time.monotonic() > deadline:
                    raise RuntimeError("JupyterLab did not start:\n" + (root / "lab.log").read_text()[-3000:])
                time.sleep(0.2)
        yield url, root
    finally:
        for sig in (signal.SIGTERM, signal.SIGKILL):
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(5)
                break
            except subprocess.TimeoutExpired:
                continue
        log.close()


@pytest.fixture(scope="module")
def browser(lab):
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--window-size=1300,1100", "--force-device-scale-factor=1"):
        opts.add_argument(a)
    drv = webdriver.Chrome(service=webdriver.ChromeService(executable_path=CHROMEDRIVER), options=opts)
    try:
        yield drv
    finally:
        drv.quit()


@pytest.fixture(scope="module")
def panel(lab, browser):
    """The notebook opened and run; returns the panel's root element."""
    url, _root = lab
    browser.get(url + "/lab/tree/panel.ipynb")
    wait = WebDriverWait(browser, LIVENESS)
    # the kernel is connected once the status bar reads "... | Idle"
    wait.until(lambda d: "| Idle" in d.find_element(By.ID, "jp-main-statusbar").text)
    cell = wait.until(lambda d: d.find_element(By.CSS_SELECTOR, ".jp-Notebook .jp-Cell .cm-content"))
    ActionChains(browser).click(cell).key_down(Keys.SHIFT).send_keys(Keys.ENTER).key_up(Keys.SHIFT).perform()
    root = wait.until(lambda d: d.find_element(By.CSS_SELECTOR, ".lentis-explorer"))
    browser.execute_script("arguments[0].scrollIntoView({block: 'start'})", root)
    _settle(browser, time.monotonic())
    return root


# --------------------------------------------------------------------------
# reading the panel
# --------------------------------------------------------------------------

_READ = """
const q = (s) => document.querySelector(s);
const attrs = (el) => { const o = {}; if (el) for (const a of el.attributes) o[a.name] = a.value; return o; };
const v = q('.lentis-values'), st = q('.lentis-state'), b = q('.lentis-badge'), img = q('.lentis-image');
return {values: attrs(v), text: v ? v.innerText : '', state: attrs(st), badge: attrs(b),
        src: img ? img.src.length + ':' + img.src.slice(-64) : null};
"""


def _read(drv) -> dict:
    """The panel's readouts in one script (the HTML widgets replace their elements on every change)."""
    return drv.execute_script(_READ)


def _values(drv) -> dict:
    r = _read(drv)
    out = {k[5:]: float(v) for k, v in r["values"].items() if k.startswith("data-")}
    out["text"] = r["text"]
    return out


def _state(drv) -> dict:
    r = _read(drv)
    st = r["state"]
    return {"state": st.get("data-state"), "started": int(st.get("data-started", 0)),
            "cancelled": int(st.get("data-cancelled", 0)), "finished": int(st.get("data-finished", 0)),
            "wanted": st.get("data-settings"), "shown": r["badge"].get("data-settings"),
            "stage": r["badge"].get("data-stage"), "denoised": r["badge"].get("data-denoised"), "src": r["src"]}


def _settled(s: dict) -> bool:
    """The panel is settled: idle, showing the final stage of the state it wants, no render running."""
    return (s["state"] == "idle" and s["stage"] == "final" and s["wanted"] is not None
            and s["shown"] == s["wanted"] and s["started"] == s["finished"] + s["cancelled"])


def _settle(drv, t_release: float, limit: float = LIVENESS) -> float:
    """Wait until the panel is settled (_settled) and stays so for 0.5 s with the same image;
    returns the seconds from ``t_release`` to the last image change, for the log only."""
    last_src, last_change, deadline = None, time.monotonic(), time.monotonic() + limit
    calm_since = None
    while time.monotonic() < deadline:
        s = _state(drv)
        if s["src"] != last_src or not _settled(s):
            if s["src"] != last_src:
                last_src, last_change = s["src"], time.monotonic()
            calm_since = None
        elif calm_since is None:
            calm_since = time.monotonic()
        elif time.monotonic() - calm_since > 0.5:
            return last_change - t_release
        time.sleep(0.05)
    raise AssertionError(f"the panel did not settle (liveness timeout {limit:.0f} s): {_state(drv)}")


def _agree(v: dict) -> None:
    """f-number, diameter and focal length: exact values and the shown text agree."""
    assert v["f-number"] == pytest.approx(v["focal-mm"] / 1000 / (2 * v["aperture"]), rel=1e-9)
    m = re.search(r"(?:f/([\d.]+)) · Ø ([\d.]+) mm · ([\d.]+) mm", v["text"])
    assert m, v["text"]
    n, d, f = map(float, m.groups())
    assert f / n == pytest.approx(d, rel=0.01), v["text"]       # shown to 2-3 digits
    assert n == pytest.approx(v["f-number"], rel=0.03) and d == pytest.approx(2000 * v["aperture"], rel=0.005)


def _slider_readout(drv, cls: str) -> str:
    return drv.find_element(By.CSS_SELECTOR, f".{cls} .widget-readout").text


def _selected(drv) -> str:
    """The text the "focus on" dropdown shows (ipywidgets writes spaces as no-break spaces)."""
    select = drv.find_element(By.CSS_SELECTOR, ".lentis-focusobject select")
    return drv.execute_script("return arguments[0].selectedOptions[0].text", select).replace("\xa0", " ")


def _pixel_of(scene, point):
    cam = scene.camera
    fwd, right, up = cam.frame()
    rel = np.subtract(point, cam.position)
    d = (scene.width / 2) / math.tan(math.radians(cam.fov) / 2)
    z = np.dot(rel, fwd)
    return scene.width / 2 + d * np.dot(rel, right) / z, scene.height / 2 - d * np.dot(rel, up) / z


def _sphere_depth(scene, pixel, center, radius):
    """Depth along the view axis of the ray through ``pixel`` (x, y) hitting the sphere (analytic)."""
    cam = scene.camera
    fwd, right, up = cam.frame()
    t = math.tan(math.radians(cam.fov) / 2)
    sx = (2 * pixel[0] / scene.width - 1) * t
    sy = (1 - 2 * pixel[1] / scene.height) * t * scene.height / scene.width
    u = np.add(np.add(fwd, np.multiply(sx, right)), np.multiply(sy, up))
    u = u / np.linalg.norm(u)
    oc = np.subtract(cam.position, center)
    b = np.dot(oc, u)
    dist = -b - math.sqrt(b * b - (np.dot(oc, oc) - radius * radius))
    return dist * np.dot(u, fwd)


# --------------------------------------------------------------------------
# the tests (in order: start, screenshot, click, drags)
# --------------------------------------------------------------------------

def test_readouts_at_start_are_the_scene_camera(browser, panel):
    scene = _scene()
    v = _values(browser)
    assert v["aperture"] == scene.camera.aperture and v["focus"] == scene.focus_distance()
    assert v["fov"] == scene.camera.fov
    _agree(v)
    assert _slider_readout(browser, "lentis-fnumber") == "f/2"
    assert _slider_readout(browser, "lentis-focal") == "50 mm"
    focus_box = browser.find_element(By.CSS_SELECTOR, ".lentis-focus input")
    assert float(focus_box.get_attribute("value")) == scene.focus_distance()
    assert _selected(browser) == "sphere 3"
    assert _state(browser)["started"] == 1          # showing the panel started no other render


def test_screenshot_of_the_panel(browser, panel, tmp_path):
    """The panel as it opens (the README's picture), then with focus peaking on."""
    plain = tmp_path / "explore_panel.png"
    assert browser.find_element(By.CSS_SELECTOR, ".lentis-explorer").screenshot(str(plain))
    if os.environ.get("LENTIS_SCREENSHOT"):
        shutil.copyfile(plain, REPO / "docs" / "explore_panel.png")
    box = browser.find_element(By.CSS_SELECTOR, ".lentis-peaking input")
    src = _state(browser)["src"]
    box.click()
    _wait_for(browser, lambda s: s["src"] != src)
    time.sleep(0.3)
    shot = tmp_path / "explore_panel_peaking.png"
    assert browser.find_element(By.CSS_SELECTOR, ".lentis-explorer").screenshot(str(shot))
    assert "peaking: blur under 1 pixel" in _values(browser)["text"]
    box.click()
    png = lt.read_image(shot)
    assert png.shape[1] >= W and png.shape[0] >= H and png.std() > 0.05
    # the peaking overlay's green is in the picture
    green = (png[..., 1] > 0.8) & (png[..., 0] < 0.6) & (png[..., 2] < 0.6)
    assert green.sum() > 100
    assert _state(browser)["started"] == 1            # peaking re-tonemaps, it does not render


def test_click_focuses_on_the_object_under_the_cursor(browser, panel):
    scene = _scene()
    sphere = scene.object_named("sphere 1")
    x, y = _pixel_of(scene, sphere.center)
    i, j = int(x), int(y)
    img = browser.find_element(By.CSS_SELECTOR, ".lentis-image")
    t0 = time.monotonic()
    ActionChains(browser).move_to_element_with_offset(img, i + 0.5 - img.size["width"] / 2,
                                                      j + 0.5 - img.size["height"] / 2).click().perform()
    expected = _sphere_depth(scene, (i + 0.5, j + 0.5), sphere.center, sphere.radius)
    deadline = time.monotonic() + LIVENESS
    while _values(browser)["focus"] == scene.focus_distance() and time.monotonic() < deadline:
        time.sleep(0.05)
    got = _values(browser)["focus"]
    print(f"click at pixel ({i}, {j}) on sphere 1: focus {got:.6g} m, analytic hit depth {expected:.6g} m")
    assert got == pytest.approx(expected, rel=0.01), (got, expected)
    _settle(browser, t0)
    assert _selected(browser) == "(focus distance)"


def _wait_for(drv, pred, limit=LIVENESS) -> dict:
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        s = _state(drv)
        if pred(s):
            return s
        time.sleep(0.05)
    raise AssertionError(f"the panel did not reach the state (liveness timeout {limit:.0f} s): {_state(drv)}")


def test_the_denoise_toggle_switches_between_denoised_and_raw(browser, panel):
    """pyoidn is installed (the test extra): the toggle starts on and the final frame is denoised;
    off shows the raw mean at once and on the denoised frame again, neither renders; a slider drag
    with it on still settles on a denoised frame, and nothing loops afterwards."""
    box = browser.find_element(By.CSS_SELECTOR, ".lentis-denoise input")
    assert box.is_selected() and box.is_enabled()
    s0 = _state(browser)
    assert s0["denoised"] == "1" and s0["stage"] == "final" and s0["state"] == "idle"
    box.click()
    off = _wait_for(browser, lambda s: s["denoised"] == "0")
    assert off["src"] != s0["src"] and off["started"] == s0["started"]
    box.click()
    on = _wait_for(browser, lambda s: s["denoised"] == "1")
    assert on["src"] != off["src"] and on["started"] == s0["started"]     # the same frame, not re-rendered
    handle = browser.find_element(By.CSS_SELECTOR, ".lentis-focusfine .noUi-handle")
    chain = ActionChains(browser).click_and_hold(handle)
    for _ in range(8):
        chain.move_by_offset(5, 0).pause(0.06)
    chain.release().perform()
    took = _settle(browser, time.monotonic())
    after = _state(browser)
    print(f"denoised drag: settled {took:.2f} s after release, {after['started'] - on['started']} renders")
    assert _settled(after) and after["denoised"] == "1" and after["started"] > on["started"]
    time.sleep(0.5)
    assert _state(browser)["started"] == after["started"] and _state(browser)["state"] == "idle"


SLIDERS = [("lentis-fnumber", 70), ("lentis-fnumber", -40), ("lentis-focal", 60), ("lentis-focusslider", -50),
           ("lentis-focusfine", 40), ("lentis-blades", 50), ("lentis-blade", 60), ("lentis-exposure", 30),
           ("lentis-samples", -40)]


@pytest.mark.parametrize("cls,dx", SLIDERS)
def test_dragging_a_slider_settles(browser, panel, cls, dx):
    before = _values(browser)
    shown_before = browser.find_elements(By.CSS_SELECTOR, f".{cls} .widget-readout")
    shown_before = shown_before[0].text if shown_before and shown_before[0].text else None
    handle = browser.find_element(By.CSS_SELECTOR, f".{cls} .noUi-handle")
    chain = ActionChains(browser).click_and_hold(handle)
    for _ in range(8):                               # a slow drag: many intermediate values
        chain.move_by_offset(dx / 8, 0).pause(0.06)
    chain.release().perform()
    t_release = time.monotonic()
    took = _settle(browser, t_release)
    print(f"{cls} {dx:+d} px: settled {took:.2f} s after release (for the log; not asserted)")
    after = _values(browser)
    _agree(after)
    started = _state(browser)["started"]
    time.sleep(0.5)                                  # and it stays settled: no loop renders on
    assert _state(browser)["started"] == started and _state(browser)["state"] == "idle"
    if shown_before is not None:                     # the drag moved the slider
        assert _slider_readout(browser, cls) != shown_before
    if cls == "lentis-fnumber":
        assert after["f-number"] != before["f-number"]
        assert _slider_readout(browser, cls) in after["text"]
    if cls.startswith("lentis-focus"):
        assert after["focus"] != before["focus"]


