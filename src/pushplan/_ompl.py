"""Small helpers shared by the code that drives OMPL's Python bindings."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from typing import Any


@contextlib.contextmanager
def quiet(ou: Any) -> Iterator[None]:
    """OMPL's log silenced (it would report every invalid propagation and the reseeding), then restored."""
    level = ou.getLogLevel()
    ou.setLogLevel(ou.LOG_NONE)
    try:
        yield
    finally:
        ou.setLogLevel(level)


def bounds(ob: Any, low: list[float], high: list[float]) -> Any:
    """`ob.RealVectorBounds` from lists of lower and upper bounds."""
    result = ob.RealVectorBounds(len(low))
    for i, (lo, hi) in enumerate(zip(low, high, strict=True)):
        result.setLow(i, lo)
        result.setHigh(i, hi)
    return result
