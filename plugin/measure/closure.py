"""The lip aperture from the head's own closed lips: a signed gap less the closed zero."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from ..datafiles import bundled

__all__ = ["signed_gap", "closed_zero", "touch_mm"]


def touch_mm() -> float:
    """Lip centres at most this far apart at rest (mm) touch (data/closure.json)."""
    return float(bundled("closure.json", "diviseme.Closure")["touch_mm"])


def signed_gap(upper: np.ndarray, lower: np.ndarray, up: np.ndarray) -> np.ndarray:
    """The distance between the lip centres, negative where the upper lies below the lower
    (lips that overlap); ``upper``/``lower`` are (..., 3) points, in their own units."""
    d = np.asarray(upper, dtype=np.float64) - np.asarray(lower, dtype=np.float64)
    n = np.linalg.norm(d, axis=-1)
    return np.where(d @ up < 0.0, -n, n)


def closed_zero(rest_mm: float, reached_mm: Iterable[float] = ()) -> tuple[float, str]:
    """(zero in mm, how it was found) of a head whose lips' signed gap is ``rest_mm`` at
    rest and ``reached_mm`` with each of its shapes at weight 1."""
    touch = touch_mm()
    if rest_mm <= touch:
        if rest_mm < 0.0:
            return rest_mm, f"the lips overlap by {-rest_mm:.2f} mm at rest: closed is the rest"
        return 0.0, f"the lips touch at rest ({rest_mm:.2f} mm apart): closed is 0 mm"
    low = min([rest_mm, *reached_mm])
    if low <= touch:
        return min(low, 0.0), (f"the lips stand {rest_mm:.2f} mm apart at rest and the shapes "
                               f"close them to {low:.2f} mm: closed is {min(low, 0.0):.2f} mm")
    return low, (f"the lips stand {rest_mm:.2f} mm apart at rest; the shapes bring them to "
                 f"{low:.2f} mm at the least: closed is {low:.2f} mm")
