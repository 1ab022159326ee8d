"""The aperture/focus panel: photographic controls over a progressive render.

:func:`explore` builds an ipywidgets panel (standard widgets plus ipyevents
for the click on the image, so it behaves the same in JupyterLab and
Notebook 7) over :class:`lentis.progressive.ProgressiveWorker`.

One camera state, many views. The panel keeps the exact camera
(``state``: lens radius, focus distance, field of view, blades, rotation,
spp) and every widget only *shows* it: each control is discrete (a
selection slider over standard values plus the state's own exact value, an
integer position, or a text box), and a widget value that equals what the
widget shows for the current state changes nothing. So a browser that
rounds a value and sends it back, or a value set from code, starts no render
and no loop; the panel opens on the scene's own camera exactly.

The lens maths (focal length, f-number, circle of confusion, limits of depth
of field) is :mod:`lentis.optics`; this module re-exports its functions.

>>> ex = explore(lt.load_scene("scenes/dof.toml"), physical=True)   # doctest: +SKIP
>>> ex                          # the panel; click the image to focus there
>>> ex.f_number.value = 5.6     # as the slider does; ex.focus.value = 3.0 too
>>> ex.dof_limits()             # (near, far) in scene units
"""

from __future__ import annotations

import html
import json
import math
import threading
from typing import Any, Callable, NamedTuple, Optional, Sequence, Union

import numpy as np

from .io import png_bytes
from .optics import (aperture_of_f_number, coc_pixels, dof_limits, f_number_of_aperture, film_distance,
                     focal_length_mm, fov_of_focal_length, hyperfocal_distance)
from .progressive import ProgressiveWorker, progressive_stages
from .render import Renderer, render_aovs
from .scene import Scene
from .tonemap import auto_exposure, tonemap

__all__ = ["explore", "Explorer", "F_STOPS", "FOCAL_LENGTHS_MM", "focal_length_mm", "fov_of_focal_length",
           "hyperfocal_distance", "dof_limits", "coc_pixels", "plane_depths"]

#: Standard third-stop f-numbers as lenses mark them, f/1.0 to f/22.
F_STOPS = (1.0, 1.1, 1.2, 1.4, 1.6, 1.8, 2.0, 2.2, 2.5, 2.8, 3.2, 3.5, 4.0, 4.5, 5.0, 5.6, 6.3, 7.1, 8.0,
           9.0, 10.0, 11.0, 13.0, 14.0, 16.0, 18.0, 20.0, 22.0)
#: Common prime focal lengths (mm) offered by the focal-length slider.
FOCAL_LENGTHS_MM = (14.0, 18.0, 24.0, 28.0, 35.0, 50.0, 85.0, 105.0, 135.0, 200.0)
FOCUS_POSITIONS = 400       # positions of the coarse (log) focus slider
FINE_STEPS = 50             # the fine focus slider: +-FINE_STEPS steps of FINE_STEP
FINE_STEP = 0.002           # relative focus change per fine step (0.2 %, so +-10 %)
PEAK_COLOUR = np.array([0.2, 1.0, 0.2], dtype=np.float32)


def plane_depths(scene: Scene) -> np.ndarray:
    """Depth along the view axis of each pixel centre's hit (``render_aovs`` depth x cos), inf on a miss."""
    depth = render_aovs(scene, ("depth",))["depth"].astype(np.float64)
    t = (scene.width / 2) / film_distance(scene.camera.fov, scene.width)   # tan(fov / 2)
    j, i = np.mgrid[0:scene.height, 0:scene.width]
    sx = (2 * (i + 0.5) / scene.width - 1) * t
    sy = (1 - 2 * (j + 0.5) / scene.height) * t * scene.height / scene.width
    return depth / np.sqrt(1 + sx * sx + sy * sy)   # fwd . unit ray direction


def _upscale(ldr: np.ndarray, height: int, width: int) -> np.ndarray:
    """A smooth (triangle-filter) resize through OpenImageIO."""
    import OpenImageIO as oiio

    c = ldr.shape[2]
    buf = oiio.ImageBufAlgo.resize(oiio.ImageBuf(np.ascontiguousarray(ldr, dtype=np.float32)),
                                   filtername="triangle", roi=oiio.ROI(0, width, 0, height, 0, 1, 0, c))
    return np.clip(buf.get_pixels(oiio.FLOAT), 0.0, 1.0)


def _settings_key(settings: dict[str, Any]) -> str:
    """The render settings as one attribute value: the panel shows it for the state it wants
    (``lentis-state``) and for the image on display (``lentis-badge``), so that a page, or a
    test in a browser, can tell that the image shown is of the last control state."""
    return html.escape(json.dumps(settings, sort_keys=True))


def _f_label(n: float) -> str:
    return "pinhole" if math.isinf(n) else f"f/{n:.2g}" if n < 10 else f"f/{n:.0f}"


def _mm(f: float) -> str:
    return f"{f:.3g} mm"


def _diameter(a: float) -> str:
    return f"Ø {2 * a:.3g}" if a else "pinhole"


def _degrees(r: float) -> str:
    return f"{r:g}°"


def _fmt(x: float, unit: str) -> str:
    return "∞" if math.isinf(x) else f"{x:.3g} {unit}"


# --------------------------------------------------------------------------
# the panel
# --------------------------------------------------------------------------

class _Control(NamedTuple):
    """A widget, the state change its value means, and the value it shows for the state."""

    widget: Any
    to_state: Callable[[Any], Optional[dict[str, Any]]]
    shown: Callable[[], Any]
    label: Callable[[float], str] = lambda v: f"{v:.6g}"     # for an exact value offered later


def _options(values: Sequence[float], exact: Optional[float], label: Callable[[float], str]) -> list:
    """(label, value) options of ``values`` plus ``exact`` where no value is within 1e-9 of it."""
    vals = sorted(set(values))
    if exact is not None and not any(math.isclose(v, exact, rel_tol=1e-9, abs_tol=1e-300) for v in vals):
        vals = sorted(vals + [exact])
    labels, out = set(), []
    for v in vals:
        text = label(v)
        for digits in (6, 9, 17):            # an exact value next to a standard one gets more digits
            if text not in labels:
                break
            text = f"{label(v)} ({v:.{digits}g})"
        labels.add(text)
        out.append((text, v))
    return out


def _nearest_option(slider: Any, value: float) -> Any:
    """The option value of a selection slider equal to ``value`` (within 1e-9), else None."""
    for _label, v in slider.options:
        if math.isclose(v, value, rel_tol=1e-9, abs_tol=1e-300):
            return v
    return None


class Explorer:
    """The aperture/focus panel; build it with :func:`explore`.

    Widgets (public, so code and tests can drive them as a user would):
    ``f_number`` and ``focal_length`` (``physical=True``; third stops
    f/1.0-f/22 and prime focal lengths, plus the scene's own values),
    ``aperture`` (otherwise: the lens radius, on a ladder of third stops
    around the scene's), ``focus`` (text box: the exact focus distance),
    ``focus_slider`` (coarse, log scale), ``focus_fine`` (+-10 % around the
    value the focus had when it was last set elsewhere), ``focus_object``
    (focus on a named object), ``blades``, ``blade_rotation``, ``exposure``
    (stops; re-tonemaps without rendering), ``spp``, ``peaking`` (overlay
    the pixels whose blur circle is under one pixel), ``denoise`` (show the
    frames denoised by Open Image Denoise; on by default when pyoidn is
    installed, disabled when it is not), ``image`` (click to
    focus there), ``readout`` (f-number, diameter, focal length, focus, depth
    of field), ``badge``, ``status``, ``progress``.

    ``state`` is the exact camera; :meth:`settings` the render settings;
    rendering is :class:`lentis.progressive.ProgressiveWorker` (``worker``),
    whose counters (``started``, ``cancelled``, ``finished``, ``published``)
    and ``history`` the panel exposes. ``hdr`` is the HDR image on display
    (``denoised`` when the toggle is on and the frame was denoised, else
    ``noisy``, the mean of its samples) and ``shown`` its info (stage, size,
    spp, denoised, settings).
    """

    def __init__(self, scene: Scene, *, spp: int = 64, preview_scale: float = 0.25, preview_spp: int = 2,
                 seed: int = 0, threads: Optional[int] = None, sampler: str = "sobol",
                 physical: bool = False, sensor_width_mm: float = 36.0,
                 max_aperture: Optional[float] = None, focus_range: Optional[tuple[float, float]] = None,
                 exposure: Union[float, str] = "auto", coc_mm: float = 0.03, peaking: bool = False,
                 denoise: Optional[bool] = None, autostart: bool = True) -> None:
        _check_arguments(scene, spp, preview_spp, preview_scale, exposure, coc_mm)
        from .denoise import available, require, warm_up

        if denoise:
            require()                    # asked for: a missing pyoidn names the extra now
        self._can_denoise = available()
        denoise = self._can_denoise if denoise is None else bool(denoise)
        self.scene = scene
        self.preview_scale, self.preview_spp = float(preview_scale), preview_spp
        self.base_exposure = exposure
        self.physical, self.sensor_width_mm = physical, float(sensor_width_mm)
        self.coc_mm = float(coc_mm)
        self.unit = "m" if physical else "units"
        Renderer(scene.replace(width=1, height=1), seed=seed, threads=threads, sampler=sampler)  # validate
        cam = scene.camera
        self.state: dict[str, Any] = {
            "aperture": cam.aperture, "focus_distance": scene.focus_distance(), "fov": cam.fov,
            "blades": cam.blades, "blade_rotation": cam.blade_rotation, "spp": spp,
            "focus_on": cam.focus_on if isinstance(cam.focus_on, str) else None}
        self._anchor = self.state["focus_distance"]      # centre of the fine focus slider
        lo, hi = focus_range if focus_range is not None else self._focus_range()
        self._focus_lo = min(lo, self.state["focus_distance"])
        self._focus_hi = max(hi, self.state["focus_distance"], self._focus_lo * 1.01)
        self._syncing = False
        self._show_lock = threading.Lock()
        self._depths: dict[float, np.ndarray] = {}
        self.hdr: Optional[np.ndarray] = None
        self.noisy: Optional[np.ndarray] = None        # the mean of the samples of the frame on display
        self.denoised: Optional[np.ndarray] = None     # that frame denoised, if its stage was
        self._denoising = False
        self.shown: Optional[dict[str, Any]] = None
        self.display: Optional[np.ndarray] = None     # the display image (full size, [0, 1])
        self._progress_sent = -1.0
        self._state_text, self._note = "idle", ""
        self._build_widgets(max_aperture, peaking, spp, denoise)
        self._controls = self._make_controls()
        self._wire()
        self.worker = ProgressiveWorker(seed=seed, threads=threads, sampler=sampler, on_image=self._on_image,
                                        on_progress=self._on_progress, on_state=self._on_state)
        self._sync()
        if denoise:
            warm_up()                    # Open Image Denoise's one-off set-up, off the UI thread
        if autostart:
            self.refresh()

    # -- derived quantities ----------------------------------------------------
    def focal_length_mm(self) -> float:
        """The focal length (mm) of the current field of view on the sensor."""
        return focal_length_mm(self.state["fov"], self.sensor_width_mm)

    def f_number_value(self) -> float:
        """``f / D`` (physical mode: scene units are metres); inf for a pinhole."""
        return f_number_of_aperture(self.focal_length_mm(), self.state["aperture"])

    def dof_limits(self) -> tuple[float, float]:
        """Near and far limits of acceptable sharpness for the circle of confusion ``coc_mm``."""
        s = self.state
        return dof_limits(s["focus_distance"], s["aperture"], s["fov"], self.coc_mm / self.sensor_width_mm)

    @property
    def settings(self) -> dict[str, Any]:
        """The render settings of the current state."""
        return {k: self.state[k] for k in ("aperture", "focus_distance", "fov", "blades", "blade_rotation", "spp")}

    def scene_for(self, settings: Optional[dict[str, Any]] = None, scale: float = 1.0) -> Scene:
        """The scene with the camera of ``settings`` (default: the current state), optionally scaled."""
        s = {**self.settings, **(settings or {})}
        cam = self.scene.camera.replace(aperture=s["aperture"], focus_distance=s["focus_distance"],
                                        focus_on=None, fov=s["fov"], blades=s["blades"],
                                        blade_rotation=s["blade_rotation"])
        if scale == 1.0:
            return self.scene.replace(camera=cam)
        return self.scene.replace(camera=cam, width=max(1, round(self.scene.width * scale)),
                                  height=max(1, round(self.scene.height * scale)))

    def _focus_range(self) -> tuple[float, float]:
        fd = self.state["focus_distance"]
        z = plane_depths(self.scene_for(scale=0.25))
        z = z[np.isfinite(z) & (z > 0)]
        if z.size == 0:
            return fd / 10, fd * 10
        lo = 0.5 * min(fd, float(np.percentile(z, 1)))
        hi = 1.5 * max(fd, float(np.percentile(z, 99)))
        return max(lo, fd * 1e-3), max(hi, lo * 10)

    def _depth_map(self, fov: Optional[float] = None) -> np.ndarray:
        """Plane depths of the full image for a field of view (default: the current one; cached)."""
        fov = self.state["fov"] if fov is None else fov
        if fov not in self._depths:
            self._depths[fov] = plane_depths(self.scene_for({"fov": fov}))
        return self._depths[fov]

    # -- widgets -----------------------------------------------------------------
    def _build_widgets(self, max_aperture: Optional[float], peaking: bool, spp: int, denoise: bool) -> None:
        import ipywidgets as w

        style = {"description_width": "110px"}
        lay = w.Layout(width="400px")

        def sel(name: str, options: list, tip: str) -> Any:
            s = w.SelectionSlider(options=options, description=name, style=style, layout=lay,
                                  tooltip=tip, continuous_update=True)
            s.add_class("lentis-" + name.split()[0].replace("-", ""))
            return s

        st, u = self.state, self.unit
        self.f_number = self.focal_length = self.aperture = None
        if self.physical:
            n0 = self.f_number_value()
            self.f_number = sel("f-number", _options((*F_STOPS, math.inf), n0 if math.isfinite(n0) else None,
                                                     _f_label),
                                "f-number N = focal length / aperture diameter; third stops")
            self.focal_length = sel("focal length",
                                    _options(FOCAL_LENGTHS_MM, self.focal_length_mm(), _mm),
                                    f"focal length on a {self.sensor_width_mm:g} mm wide sensor "
                                    "(sets the field of view; keeps the f-number)")
        else:
            a0 = st["aperture"] if st["aperture"] > 0 else st["focus_distance"] / 40
            top = max_aperture if max_aperture is not None else max(4 * a0, st["focus_distance"] / 20)
            ladder = [0.0] + [a0 * 2 ** (k / 6) for k in range(-30, 31) if a0 * 2 ** (k / 6) <= top * (1 + 1e-9)]
            self.aperture = sel(f"aperture Ø ({u})", _options(ladder, st["aperture"], _diameter),
                                f"lens diameter in scene units ({u}); 2 x camera.aperture (the radius); "
                                "steps of a third stop")
        self._build_focus_widgets(w, style, lay)
        cam = self.scene.camera
        self.blades = sel("blades", [(("round" if b == 0 else str(b)), b) for b in
                                     sorted({0, *range(3, 13), cam.blades})], "aperture blades: 0 is round")
        self.blade_rotation = sel("blade rotation", _options([float(r) for r in range(0, 360, 5)],
                                                             st["blade_rotation"], _degrees),
                                  "rotation of the aperture polygon, degrees counter-clockwise")
        self.exposure = w.FloatSlider(value=0.0, min=-8, max=8, step=0.25, description="exposure (EV)",
                                      style=style, layout=lay, tooltip="stops over the base exposure; "
                                      "re-tonemaps without rendering")
        self.exposure.add_class("lentis-exposure")
        self.spp = sel("samples / pixel", [(str(n), n) for n in sorted({1 << k for k in range(13)} | {spp})],
                       "samples per pixel of the final image")
        self.peaking = w.Checkbox(value=peaking, description="focus peaking", indent=False,
                                  tooltip="mark (green) the pixels whose blur circle is under one pixel")
        self.denoise = w.Checkbox(value=denoise, description="denoise", indent=False, disabled=not self._can_denoise,
                                  tooltip="Open Image Denoise guided by albedo and normal passes of the same "
                                  "samples (off shows the mean of the samples)" if self._can_denoise else
                                  "needs Open Image Denoise: pip install 'lentis[denoise]'")
        self.peaking.add_class("lentis-peaking")
        self.denoise.add_class("lentis-denoise")
        self._build_display_widgets(w)

    def _build_focus_widgets(self, w: Any, style: dict, _lay: Any) -> None:
        u = self.unit
        lay = w.Layout(width="800px")        # a long focus track, like a focus ring
        self.focus = w.FloatText(value=self.state["focus_distance"], description=f"focus ({u})", style=style,
                                 layout=w.Layout(width="300px"),
                                 tooltip=f"focus distance along the view axis, {u}; type a value")
        self.focus.add_class("lentis-focus")
        self.focus_slider = w.IntSlider(value=0, min=0, max=FOCUS_POSITIONS, readout=False,
                                        description="focus (coarse)", style=style, layout=lay,
                                        tooltip=f"focus distance, log scale from {self._focus_lo:.3g} "
                                        f"to {self._focus_hi:.3g} {u}")
        self.focus_slider.add_class("lentis-focusslider")
        self.focus_fine = w.IntSlider(value=0, min=-FINE_STEPS, max=FINE_STEPS, readout=False,
                                      description="focus (fine)", style=style, layout=lay,
                                      tooltip=f"fine focus: ±{FINE_STEPS * FINE_STEP:.0%} around the value "
                                      f"set last, {FINE_STEP:.1%} a step")
        self.focus_fine.add_class("lentis-focusfine")
        names = [o.name for o in self.scene.objects if o.name is not None and type(o).__name__ != "Plane"]
        self.focus_object = w.Dropdown(options=[("(focus distance)", "")] + [(n, n) for n in names],
                                       description="focus on", style=style, layout=w.Layout(width="300px"),
                                       tooltip="focus on a named object (its centre's depth)")
        self.focus_object.add_class("lentis-focusobject")

    def _build_display_widgets(self, w: Any) -> None:
        import ipyevents

        sc = self.scene
        self.image = w.Image(format="png", width=str(sc.width), height=str(sc.height),
                             layout=w.Layout(margin="0"))
        self.image.add_class("lentis-image")
        self.frame = w.Box([self.image], layout=w.Layout(border="2px solid #555", padding="0",
                                                         width="fit-content", margin="2px 0"))
        self._click = ipyevents.Event(source=self.image, watched_events=["click"])
        self._click.on_dom_event(self._on_click)
        self.badge = w.HTML(value="")
        self.readout = w.HTML(value="")
        self.readout.add_class("lentis-readout")
        self.status = w.HTML(value="")
        self.status.add_class("lentis-status")
        self.progress = w.FloatProgress(value=0.0, min=0.0, max=1.0, description=f"0 / {self.state['spp']} spp",
                                        style={"description_width": "110px"}, layout=w.Layout(width="400px"))
        self.progress.add_class("lentis-progress")
        lens = [c for c in (self.f_number, self.focal_length, self.aperture) if c is not None]
        left = w.VBox(lens + [self.focus, self.focus_object])
        right = w.VBox([self.blades, self.blade_rotation, self.exposure, self.spp,
                        w.HBox([self.peaking, self.denoise])])
        self.widget = w.VBox([self.badge, self.frame, self.readout, self.focus_slider, self.focus_fine,
                              w.HBox([left, right]),
                              w.HBox([self.progress, self.status])])
        self.widget.add_class("lentis-explorer")

    # -- one state, shown by every control -------------------------------------------
    def _focus_position(self) -> int:
        lo, hi, z = self._focus_lo, self._focus_hi, self.state["focus_distance"]
        p = round(FOCUS_POSITIONS * math.log(max(z, lo) / lo) / math.log(hi / lo))
        return min(max(p, 0), FOCUS_POSITIONS)

    def _focus_at_position(self, p: int) -> float:
        return self._focus_lo * (self._focus_hi / self._focus_lo) ** (p / FOCUS_POSITIONS)

    def _make_controls(self) -> dict[str, _Control]:
        s = self.state
        c = {
            "focus": _Control(self.focus, lambda v: {"focus_distance": float(v)} if v > 0 else None,
                              lambda: s["focus_distance"]),
            "focus_slider": _Control(self.focus_slider, lambda p: {"focus_distance": self._focus_at_position(p)},
                                     self._focus_position),
            "focus_fine": _Control(self.focus_fine,
                                   lambda k: {"focus_distance": self._anchor * (1 + k * FINE_STEP)},
                                   lambda: min(max(round((s["focus_distance"] / self._anchor - 1) / FINE_STEP),
                                                   -FINE_STEPS), FINE_STEPS)),
            "focus_object": _Control(self.focus_object, self._focus_object_change, lambda: s["focus_on"] or ""),
            "blades": _Control(self.blades, lambda b: {"blades": b}, lambda: s["blades"]),
            "blade_rotation": _Control(self.blade_rotation, lambda r: {"blade_rotation": r},
                                       lambda: s["blade_rotation"], _degrees),
            "spp": _Control(self.spp, lambda n: {"spp": n}, lambda: s["spp"]),
        }
        if self.physical:
            c["f_number"] = _Control(self.f_number, lambda n: {"aperture": aperture_of_f_number(self.focal_length_mm(), n)},
                                     lambda: self.f_number_value(), _f_label)
            c["focal_length"] = _Control(self.focal_length, self._focal_length_change, self.focal_length_mm,
                                         _mm)
        else:
            c["aperture"] = _Control(self.aperture, lambda a: {"aperture": a}, lambda: s["aperture"], _diameter)
        return c

    def _focus_object_change(self, name: str) -> Optional[dict[str, Any]]:
        if not name:
            return {"focus_on": None}
        cam = self.scene.camera.replace(focus_on=name, focus_distance=None)
        return {"focus_distance": self.scene.replace(camera=cam).focus_distance(), "focus_on": name}

    def _focal_length_change(self, f_mm: float) -> dict[str, Any]:
        n = self.f_number_value()
        change: dict[str, Any] = {"fov": fov_of_focal_length(f_mm, self.sensor_width_mm)}
        if math.isfinite(n):
            change["aperture"] = f_mm / 1000 / (2 * n)
        return change

    def _shown_value(self, name: str) -> Any:
        """What the widget ``name`` shows for the current state (an option value for selection sliders)."""
        ctl = self._controls[name]
        v = ctl.shown()
        if hasattr(ctl.widget, "options") and not isinstance(v, str):
            near = _nearest_option(ctl.widget, v)
            if near is None:                     # an exact value set from code: offer it
                was, self._syncing = self._syncing, True
                try:
                    ctl.widget.options = _options([o[1] for o in ctl.widget.options], v, ctl.label)
                finally:
                    self._syncing = was
                near = v
            return near
        return v

    def _wire(self) -> None:
        for name, ctl in self._controls.items():
            ctl.widget.observe(lambda ch, name=name: self._from_widget(name, ch["new"]), names="value")
        self.exposure.observe(lambda _c: self._show(), names="value")
        self.peaking.observe(lambda _c: (self._show(), self._sync()), names="value")
        self.denoise.observe(lambda ch: self._denoise_toggled(ch["new"]), names="value")

    def _denoise_toggled(self, on: bool) -> None:
        """Off: show the mean of the samples at once; on: the denoised frame, rendering again
        with the passes if the newest request has none."""
        if on and not self._denoising:
            self.refresh()
        else:
            self._show()

    def _from_widget(self, name: str, value: Any) -> None:
        """A control moved (user, browser echo or code): change the state only if it means a change."""
        if self._syncing or value is None:
            return
        if value == self._shown_value(name):
            return                               # an echo of what the widget shows: nothing to do
        change = self._controls[name].to_state(value)
        if change is None:                       # invalid input (e.g. a focus <= 0): show the state again
            self._sync()
            return
        self.set(_source=name, **change)

    def set(self, _source: str = "code", **change: Any) -> bool:
        """Change the camera state (keys of :attr:`state`); re-renders only on a real change.

        Returns True when the state changed.
        """
        unknown = set(change) - set(self.state)
        if unknown:
            raise ValueError(f"unknown state key(s) {sorted(unknown)}; allowed: {sorted(self.state)}")
        if "focus_on" in change and "focus_distance" not in change:     # focus on a named object
            change.update(self._focus_object_change(change["focus_on"] or ""))
        new = {**self.state, **change}
        if "focus_distance" in change and new["focus_distance"] != self.state["focus_distance"] \
                and "focus_on" not in change:
            new["focus_on"] = None
        if new == self.state:
            return False
        before = self.settings
        self.state.update(new)
        if _source != "focus_fine":
            self._anchor = self.state["focus_distance"]
        self._sync()
        if self.settings != before:
            self.refresh()
        return True

    def _sync(self) -> None:
        """Show the state in every control and the readout (no control reacts to it)."""
        self._syncing = True
        try:
            for name, ctl in self._controls.items():
                v = self._shown_value(name)
                if ctl.widget.value != v:
                    ctl.widget.value = v
        finally:
            self._syncing = False
        self.readout.value = self._readout_html()

    def _readout_html(self) -> str:
        s, u = self.state, self.unit
        near, far = self.dof_limits()
        d = 2 * s["aperture"]
        data = {"aperture": repr(s["aperture"]), "focus": repr(s["focus_distance"]), "fov": repr(s["fov"]),
                "near": repr(near), "far": repr(far)}
        if self.physical:
            n = self.f_number_value()
            data.update({"f-number": repr(n), "focal-mm": repr(self.focal_length_mm())})
            lens = (f"<b>{_f_label(n)}</b> · Ø {d * 1000:.3g} mm · {self.focal_length_mm():.3g} mm"
                    if math.isfinite(n) else f"<b>pinhole</b> · {self.focal_length_mm():.3g} mm")
        else:
            lens = f"<b>Ø {d:.4g} {u}</b> (lens radius {s['aperture']:.4g})"
        attrs = " ".join(f'data-{k}="{html.escape(v)}"' for k, v in data.items())
        peak = ""
        if self.peaking.value:                   # the overlay's criterion: blur under one pixel
            px = self.sensor_width_mm / self.scene.width
            pn, pf = dof_limits(s["focus_distance"], s["aperture"], s["fov"], 1 / self.scene.width)
            peak = (f'<br><span style="color:#2a2">■</span> peaking: blur under 1 pixel ({px:.3g} mm on the '
                    f'film at this size), from {_fmt(pn, u)} to {_fmt(pf, u)}')
        return (f'<span class="lentis-values" {attrs}>{lens} · focus <b>{s["focus_distance"]:.4g} {u}</b>'
                f'<br>sharp from {_fmt(near, u)} to {_fmt(far, u)} (circle of confusion {self.coc_mm:g} mm '
                f'on a {self.sensor_width_mm:g} mm wide film) · click the image to focus there{peak}</span>')

    # -- click to focus ------------------------------------------------------------
    def focus_at(self, x: float, y: float) -> float:
        """Focus on what pixel (x, y) of the full image sees (x right, y down), as a click does.

        The focus becomes the hit's depth along the view axis (from the depth
        pass). Returns it; ValueError outside the image or where nothing is hit.
        """
        i, j = int(math.floor(x)), int(math.floor(y))
        if not (0 <= i < self.scene.width and 0 <= j < self.scene.height):
            raise ValueError(f"pixel ({x}, {y}) lies outside the {self.scene.width}x{self.scene.height} image")
        z = float(self._depth_map()[j, i])
        if not (math.isfinite(z) and z > 0):
            raise ValueError(f"nothing is hit at pixel ({x}, {y})")
        self.set(_source="click", focus_distance=z)
        return self.state["focus_distance"]

    def _on_click(self, event: dict[str, Any]) -> None:
        try:
            self.focus_at(event.get("dataX", -1), event.get("dataY", -1))
        except ValueError as e:
            self._note = str(e)
            self._show_status()

    # -- rendering -------------------------------------------------------------------
    def refresh(self) -> None:
        """Render the current state (superseding a running render)."""
        settings = self.settings
        self._denoising = bool(self.denoise.value)      # the newest request renders the passes
        stages = progressive_stages(self.scene_for(settings), settings["spp"], self.preview_scale,
                                    self.preview_spp, denoise=self._denoising)
        self.worker.request(stages, {"settings": settings})
        self._show_status()                              # the state it now wants (data-settings)

    def _on_progress(self, done: float, total: int, stage: str) -> None:
        f = done / max(total, 1)
        if abs(f - self._progress_sent) < 0.01 and f < 1:
            return
        self._progress_sent = f
        self.progress.value = f
        self.progress.description = f"{int(done)} / {total} spp"

    def _on_state(self, text: str) -> None:
        self._state_text, self._note = text, ""
        self._show_status()

    def _show_status(self) -> None:
        w, text = self.worker, self._state_text
        shown = "⏳ rendering" if text == "rendering" else html.escape(text)
        note = f" · <i>{html.escape(self._note)}</i>" if self._note else ""
        self.status.value = (f'<span class="lentis-state" data-state="{html.escape(text.split(":")[0])}" '
                             f'data-started="{w.started}" data-cancelled="{w.cancelled}" '
                             f'data-finished="{w.finished}" data-settings="{_settings_key(self.settings)}">'
                             f'{shown}</span> {self._shown_text()}{note}')

    def _shown_text(self) -> str:
        i = self.shown
        if i is None:
            return ""
        return f"· {i['stage']} {i['width']}×{i['height']}, {i['spp']} / {i['spp_total']} spp, {i['seconds']:.2f} s"

    def _on_image(self, _gen: int, hdr: np.ndarray, info: dict[str, Any]) -> None:
        with self._show_lock:
            self.noisy, self.denoised = hdr, info.get("denoised_image")
            self.shown = {k: v for k, v in info.items() if k != "denoised_image"}
        if info["stage"] != "preview":
            self.progress.value = info["spp"] / info["spp_total"]
            self.progress.description = f"{info['spp']} / {info['spp_total']} spp"
        self._show()
        if self.worker.busy:
            self._show_status()

    def exposure_value(self, hdr: Optional[np.ndarray] = None) -> float:
        """The numeric exposure of the display: base (auto or given) times 2**EV."""
        hdr = self.hdr if hdr is None else hdr
        base = (auto_exposure(hdr) if hdr is not None else 1.0) if self.base_exposure == "auto" \
            else float(self.base_exposure)
        return base * 2.0 ** float(self.exposure.value)

    def _show(self) -> None:
        """Tonemap the HDR on display (smoothly upscaled if it is the preview, peaking if on) into the image."""
        with self._show_lock:
            info = self.shown
            if self.noisy is None or info is None:
                return
            on = bool(self.denoise.value) and self.denoised is not None
            hdr = self.hdr = self.denoised if on else self.noisy
            ldr = tonemap(hdr, exposure=self.exposure_value(hdr))
            h, w = self.scene.height, self.scene.width
            if ldr.shape[:2] != (h, w):
                ldr = _upscale(ldr, h, w)
            if self.peaking.value:
                s = info["settings"]
                sharp = coc_pixels(self._depth_map(s["fov"]), s["focus_distance"], s["aperture"], s["fov"], w) < 1
                ldr = np.where(sharp[..., None], 0.4 * ldr + 0.6 * PEAK_COLOUR, ldr)
            self.display = ldr
            self.image.value = png_bytes(ldr)
            self.badge.value = self._badge_html(info, on)

    def _badge_html(self, info: dict[str, Any], denoised: bool) -> str:
        if info["stage"] == "preview":
            style, text = "background:#c60;color:white", (f"PREVIEW · {info['width']}×{info['height']} upscaled"
                                                        f" · {info['spp']} spp")
        elif info["stage"] == "full":
            style, text = "background:#246;color:white", f"refining · {info['spp']} / {info['spp_total']} spp"
        else:
            style, text = "background:#ddd;color:#222", f"final · {info['spp']} spp"
        if denoised:
            text += " · denoised"
        elif self.denoise.value:             # the denoiser warming up, or the passes to be rendered
            text += " · not denoised yet"
        return (f'<span class="lentis-badge" data-stage="{info["stage"]}" data-denoised="{int(denoised)}" '
                f'data-settings="{_settings_key(info["settings"])}" '
                f'style="{style};padding:1px 6px;border-radius:3px;font-size:85%">{text}</span>')

    # -- counters, waiting, closing -------------------------------------------------------
    started = property(lambda self: self.worker.started)
    cancelled = property(lambda self: self.worker.cancelled)
    finished = property(lambda self: self.worker.finished)
    published = property(lambda self: self.worker.published)
    history = property(lambda self: self.worker.history)
    counters = property(lambda self: self.worker.counters)
    busy = property(lambda self: self.worker.busy)

    def wait(self, timeout: Optional[float] = None) -> bool:
        """Wait until the newest render is done; False on timeout; re-raises a worker error."""
        return self.worker.wait(timeout)

    def close(self, timeout: float = 10.0) -> None:
        """Cancel any render, stop the worker thread and close the widgets."""
        self.worker.close(timeout)
        self._click.close()
        for wd in (self.widget, self.frame, self.image, self.badge, self.readout, self.status, self.progress,
                   self.peaking, self.denoise, self.exposure, *(c.widget for c in self._controls.values())):
            wd.close()

    def __enter__(self) -> "Explorer":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _repr_mimebundle_(self, **kw: Any) -> Any:
        return self.widget._repr_mimebundle_(**kw)

    def __repr__(self) -> str:
        s = self.state
        return (f"lentis.explore.Explorer({self.scene.width}x{self.scene.height}, aperture={s['aperture']:.4g}, "
                f"focus={s['focus_distance']:.4g}, fov={s['fov']:.4g}, blades={s['blades']}, spp={s['spp']}, "
                f"started={self.started}, cancelled={self.cancelled}, finished={self.finished})")


def _check_arguments(scene: Any, spp: Any, preview_spp: Any, preview_scale: Any, exposure: Any, coc: Any) -> None:
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a lentis.Scene, got {type(scene).__name__}")
    if scene.camera.projection != "perspective":
        raise ValueError("camera.projection: explore() needs a perspective (thin-lens) camera")
    if not (isinstance(spp, int) and 1 <= spp <= 1 << 20):
        raise ValueError(f"spp must be an integer in [1, 2^20], got {spp!r}")
    if not (isinstance(preview_spp, int) and preview_spp >= 1):
        raise ValueError(f"preview_spp must be an integer >= 1, got {preview_spp!r}")
    if not (isinstance(preview_scale, (int, float)) and 0 < preview_scale <= 1):
        raise ValueError(f"preview_scale must be in (0, 1], got {preview_scale!r}")
    if exposure != "auto" and not (isinstance(exposure, (int, float)) and exposure > 0):
        raise ValueError(f"exposure must be 'auto' or a positive number, got {exposure!r}")
    if not (isinstance(coc, (int, float)) and coc > 0):
        raise ValueError(f"coc_mm must be a positive number, got {coc!r}")


def explore(scene: Scene, **options: Any) -> Explorer:
    """An interactive aperture/focus panel over ``scene``; see :class:`Explorer`.

    Keyword options
    ---------------
    spp : int
        Samples per pixel of the final image (64).
    preview_scale, preview_spp : float, int
        Size factor and samples of the first, quick preview (0.25, 2; a scale of 1 disables it).
    seed, threads, sampler :
        As for :func:`lentis.render`; the final image equals ``lt.render(ex.scene_for(), spp, seed)``.
    physical : bool
        Photographic controls (False): scene units are metres, f-number in
        third stops and focal length (from ``sensor_width_mm``, 36).
    max_aperture : float or None
        Top of the lens-radius ladder without ``physical``.
    focus_range : (float, float) or None
        Range of the coarse focus slider (default: from the depths the camera sees).
    exposure : float or "auto"
        Base exposure; the ``exposure`` slider adds stops to it.
    coc_mm : float
        Circle of confusion for the depth-of-field limits (0.03 mm on the 36 mm sensor).
    peaking : bool
        Start with the focus-peaking overlay on.
    denoise : bool or None
        Start with the denoise toggle on (None: on when Open Image Denoise,
        ``lentis[denoise]``, is installed; True without it: ImportError).
        With it on, the worker also accumulates the albedo and feature
        normal passes (about 1.5-1.9x the render time) and denoises every
        step (:meth:`lentis.Renderer.denoised`); the denoiser's one-off
        set-up runs on a background thread (:func:`lentis.denoise.warm_up`).
    autostart : bool
        Start rendering at once (True).
    """
    return Explorer(scene, **options)
