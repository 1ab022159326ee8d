"""The one progress display of lentis: a ``tqdm.auto`` bar (a widget in
Jupyter, a text bar on a terminal), used by :func:`lentis.render` (tiles) and
:func:`lentis.render_many` (scenes).

:class:`TileProgress` is the callback :meth:`lentis.Renderer.step` hands to
the kernel. With ``when="auto"`` it shows a bar only for a render expected
to take longer than :data:`AUTO_SECONDS`, the expectation being the time of
the tiles done so far scaled to all tiles, so a short render prints nothing.
"""

from __future__ import annotations

import time
from typing import Any, Optional

from tqdm.auto import tqdm

#: A render expected to take longer than this (seconds) shows a bar with ``progress="auto"``.
AUTO_SECONDS = 2.0
#: Time (seconds) before the first estimate is trusted.
_WARMUP = 0.25


class Bar:
    """A tqdm bar over ``total`` units; ``update`` adds done units."""

    def __init__(self, total: int, *, unit: str, initial: int = 0, desc: str = "lentis",
                 leave: bool = True) -> None:
        self._bar = tqdm(total=total, initial=initial, unit=unit, desc=desc, leave=leave, dynamic_ncols=True)

    def update(self, n: int = 1, postfix: Optional[str] = None) -> None:
        if postfix is not None:
            self._bar.set_postfix_str(postfix, refresh=False)
        self._bar.update(n)

    def close(self) -> None:
        self._bar.close()


class TileProgress:
    """A progress callback ``(tiles_done, tiles_total) -> False`` for the kernel.

    ``when`` is True (a bar from the start) or "auto" (a bar once the
    render is expected to take more than :data:`AUTO_SECONDS`).
    """

    def __init__(self, when: Any = True) -> None:
        self.auto = when == "auto"
        self.t0 = time.perf_counter()
        self.done = 0
        self.bar: Optional[Bar] = None

    def expected_seconds(self, done: int, total: int) -> float:
        """Elapsed time scaled from ``done`` tiles to ``total``."""
        elapsed = time.perf_counter() - self.t0
        return elapsed * total / done if done > 0 else float("inf")

    def __call__(self, done: int, total: int) -> bool:
        if self.bar is None and (not self.auto or (time.perf_counter() - self.t0 > _WARMUP and
                                                   self.expected_seconds(done, total) > AUTO_SECONDS)):
            self.bar = Bar(total, unit="tile", initial=self.done, leave=False)
        if self.bar is not None:
            self.bar.update(done - self.done)
        self.done = done
        return False

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
