"""Small conversions of validated values into the kernel's arguments, shared
by the shape dataclasses' kernel calls (lentis.scene) and the kernel-scene
translation (lentis.kernel_scene). No lentis imports: a leaf module."""

from __future__ import annotations

import math
import sys
from typing import Any, Sequence


def enum(cs: Any, name: str) -> Any:
    """The members of enum `name` of the kernel module that made `cs` (each
    kernel module binds its own enum types)."""
    return getattr(sys.modules[type(cs).__module__], name).__members__


def direction(v: Sequence[float]) -> tuple[float, ...]:
    """A direction the kernel normalises, scaled by a power of two to a largest
    component in [0.5, 1): exactly the same unit vector (scaling by 2^k is
    exact), and one that float holds however long the given vector is."""
    m = max(abs(c) for c in v)
    if not (0 < m < math.inf):
        return tuple(v)
    e = math.frexp(m)[1]
    return tuple(math.ldexp(c, -e) for c in v)
