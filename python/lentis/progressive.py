"""A widget-free progressive render worker: newest request wins, stale renders are cancelled.

:class:`ProgressiveWorker` owns one daemon thread. :meth:`~ProgressiveWorker.request`
hands it a list of :class:`Stage` (for example a quarter-size preview, then
the full image in doubling sample steps); the thread renders the newest
request stage by stage and calls ``on_image`` after every step. The progress
callback of :meth:`lentis.Renderer.step` returns True as soon as a newer
request exists, which cancels the running kernel render
(:class:`lentis.RenderCancelled`) within about 50 ms; intermediate requests
are never rendered and no image of a superseded request is published.

It knows nothing about widgets: :class:`lentis.explore.Explorer` is one
front end, and a script can drive it directly.

>>> w = ProgressiveWorker(on_image=lambda gen, hdr, info: print(info["stage"], info["spp"]))  # doctest: +SKIP
>>> w.request(progressive_stages(scene, spp=16, preview_scale=0.25, preview_spp=2))          # doctest: +SKIP
>>> w.wait(60); w.close()                                                                     # doctest: +SKIP
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from typing import Any, Callable, Optional, Sequence

import numpy as np

from .render import Renderer, RenderCancelled
from .scene import Scene

__all__ = ["Stage", "ProgressiveWorker", "progressive_steps", "progressive_stages"]


@dataclass(frozen=True)
class Stage:
    """One stage of a request: ``name`` ("preview" or "full"), its scene, its sample steps and
    whether its images are also denoised (guided by the albedo and feature normal of the same samples)."""

    name: str
    scene: Scene
    steps: tuple[int, ...]
    denoise: bool = False


def progressive_steps(total: int, first: int) -> tuple[int, ...]:
    """Sample steps that reach ``total``: ``first``, then doubling the running total."""
    steps, done = [], 0
    while done < total:
        k = min(max(done, min(first, total)), total - done)
        steps.append(k)
        done += k
    return tuple(steps)


def progressive_stages(scene: Scene, spp: int, preview_scale: float, preview_spp: int,
                       denoise: bool = False) -> list[Stage]:
    """A preview at ``preview_scale`` with ``preview_spp`` samples (none when the scale is 1),
    then the full image in :func:`progressive_steps` up to ``spp``; every stage denoised if asked."""
    stages = []
    if preview_scale < 1:
        w = max(1, round(scene.width * preview_scale))
        h = max(1, round(scene.height * preview_scale))
        stages.append(Stage("preview", scene.replace(width=w, height=h), (min(preview_spp, spp),), denoise))
    stages.append(Stage("full", scene, progressive_steps(spp, preview_spp), denoise))
    return stages


def _ignore(*_a: Any) -> None:
    return None


class ProgressiveWorker:
    """Render the newest request progressively on a background thread.

    Callbacks (all called from the worker thread):
    ``on_image(generation, hdr, info)`` after every step of the newest request
    (``info``: generation, stage ("preview", "full" or "final" for the last
    step), width, height, spp, spp_total, seconds, ``denoised`` and the
    request's ``meta``); ``hdr`` is always the mean of the samples, and for a
    stage with ``denoise`` the callback's ``info`` also holds the denoised
    image as ``denoised_image`` (:meth:`lentis.Renderer.denoised`; not kept in
    ``history``). Open Image Denoise's one-off set-up runs on its own thread
    (:func:`lentis.denoise.warm_up`): until it is done the steps are published
    undenoised (``denoised`` False), and the last step waits for it (a newer
    request still cancels the wait);
    ``on_progress(samples_done, samples_total, stage)`` about every 50 ms,
    counting the full image's samples (the preview reports 0 of the total);
    ``on_state(text)`` with "rendering" or "idle".

    Counters: ``started``, ``cancelled``, ``finished`` (requests that began,
    were superseded, reached their last step) and ``published`` (images
    passed to ``on_image``); ``history`` keeps the last 1000 ``info`` dicts.
    """

    def __init__(self, *, seed: int = 0, threads: Optional[int] = None, sampler: str = "sobol",
                 on_image: Callable[[int, np.ndarray, dict[str, Any]], Any] = _ignore,
                 on_progress: Callable[[float, int, str], Any] = _ignore,
                 on_state: Callable[[str], Any] = _ignore) -> None:
        self.seed, self.threads, self.sampler = seed, threads, sampler
        self.on_image, self.on_progress, self.on_state = on_image, on_progress, on_state
        self._cond = threading.Condition()
        self._request = 0          # generation of the newest request
        self._served = 0           # newest generation the worker has finished with
        self._job: Optional[tuple[list[Stage], Any]] = None
        self._busy = False
        self._closed = False
        self.started = self.cancelled = self.finished = self.published = 0
        self.error: Optional[BaseException] = None
        self.history: list[dict[str, Any]] = []
        self._thread = threading.Thread(target=self._loop, name="lentis-progressive", daemon=True)
        self._thread.start()

    # -- requests ------------------------------------------------------------
    def request(self, stages: Sequence[Stage], meta: Optional[dict[str, Any]] = None) -> int:
        """Render ``stages`` (superseding any running request); returns its generation.

        ``meta`` is merged into the ``info`` of every image of this request.
        """
        if not stages:
            raise ValueError("stages must not be empty")
        with self._cond:
            if self._closed:
                raise RuntimeError("this explorer is closed")
            self._request += 1
            self._job = (list(stages), meta)
            self._cond.notify_all()
            return self._request

    def stale(self, gen: int) -> bool:
        """True when request ``gen`` has been superseded (or the worker closed)."""
        return self._closed or self._request != gen

    def _loop(self) -> None:
        while True:
            with self._cond:
                while not self._closed and self._served >= self._request:
                    self._cond.wait()
                if self._closed:
                    return
                gen, (stages, meta) = self._request, self._job  # type: ignore[misc]
                self._busy = True
            self.on_state("rendering")
            try:
                self._render(gen, stages, meta)
            except BaseException as e:  # noqa: BLE001 - reported through .error and wait()
                self.error = e
            finally:
                with self._cond:
                    self._busy = False
                    self._served = max(self._served, gen)
                    idle = self._served >= self._request
                    self._cond.notify_all()
                if idle:
                    e = self.error
                    self.on_state("idle" if e is None else f"error: {type(e).__name__}: {e}")

    def _render(self, gen: int, stages: list[Stage], meta: Optional[dict[str, Any]]) -> None:
        self.started += 1
        t0 = time.perf_counter()
        total = sum(stages[-1].steps)
        try:
            for st in stages:
                r = Renderer(st.scene, seed=self.seed, threads=self.threads, sampler=self.sampler,
                             denoise=st.denoise)
                for n, k in enumerate(st.steps):
                    base = r.spp if st.name == "full" else 0

                    def cb(done: int, tiles: int, base: int = base, k: int = k, st: Stage = st) -> bool:
                        self.on_progress(base + k * done / max(tiles, 1) if st.name == "full" else 0, total, st.name)
                        return self.stale(gen)

                    if self.stale(gen):
                        raise RenderCancelled("superseded")
                    r.step(k, progress=cb)
                    last = st is stages[-1] and n == len(st.steps) - 1
                    denoised = self._denoised(gen, r, last) if st.denoise else None
                    info = {"generation": gen, "stage": "final" if last else st.name, "width": st.scene.width,
                            "height": st.scene.height, "spp": r.spp, "spp_total": total,
                            "seconds": time.perf_counter() - t0, "denoised": denoised is not None, **(meta or {})}
                    self._publish(gen, r.image, info, denoised)
        except RenderCancelled:
            self.cancelled += 1
            return
        self.finished += 1

    def _denoised(self, gen: int, r: Renderer, last: bool) -> Optional[np.ndarray]:
        """``r``'s image denoised; None while the denoiser warms up, except for the last step, which waits."""
        from .denoise import warm_up

        ready = warm_up()
        if not ready.is_set() and not last:
            return None
        while not ready.wait(0.05):
            if self.stale(gen):
                raise RenderCancelled("superseded")
        if self.stale(gen):                          # a denoise cannot be cancelled: skip it
            raise RenderCancelled("superseded")
        return r.denoised()

    def _publish(self, gen: int, hdr: np.ndarray, info: dict[str, Any], denoised: Optional[np.ndarray]) -> None:
        with self._cond:
            if self.stale(gen):
                return
            self.history.append(info)
            del self.history[:-1000]
            self.published += 1
        self.on_image(gen, hdr, info if denoised is None else {**info, "denoised_image": denoised})

    # -- waiting and closing -------------------------------------------------
    def wait(self, timeout: Optional[float] = None) -> bool:
        """Wait until the newest request is fully rendered (or abandoned); False on timeout.

        Re-raises an exception the worker met.
        """
        with self._cond:
            ok = self._cond.wait_for(lambda: self._closed or (not self._busy and self._served >= self._request),
                                     timeout)
        if self.error is not None:
            err, self.error = self.error, None
            raise err
        return ok

    @property
    def busy(self) -> bool:
        with self._cond:
            return self._busy or self._served < self._request

    @property
    def counters(self) -> dict[str, int]:
        return {"started": self.started, "cancelled": self.cancelled, "finished": self.finished,
                "published": self.published}

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def close(self, timeout: float = 10.0) -> None:
        """Cancel any render and stop the thread."""
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        self._thread.join(timeout)
