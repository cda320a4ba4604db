"""A scalar root by bisection to the last float, for the few set-up constants that need one.

scipy.optimize (brentq) used to do this; importing it costs about 0.4 s of every FMU's start-up,
more than all the model set-up it served. Bisection to adjacent floats is exact to the float grid
(up to the rounding of ``f`` itself), where brentq stopped within its 2e-12 tolerance.
"""

from __future__ import annotations

import math
from collections.abc import Callable

__all__ = ["bisect_root"]


def bisect_root(f: Callable[[float], float], a: float, b: float) -> float:
    """The root of ``f`` in ``[a, b]`` (``f(a)`` and ``f(b)`` of opposite signs, or one zero):
    the end of the last bracket ``[lo, hi]`` of adjacent floats where ``|f|`` is smaller."""
    lo, hi = float(a), float(b)
    f_lo, f_hi = f(lo), f(hi)
    if f_lo == 0.0:
        return lo
    if f_hi == 0.0:
        return hi
    if not (math.isfinite(f_lo) and math.isfinite(f_hi)) or (f_lo > 0.0) == (f_hi > 0.0):
        raise ValueError(f"f({lo!r}) = {f_lo!r} and f({hi!r}) = {f_hi!r} do not bracket a root")
    while True:
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:  # adjacent floats
            return lo if abs(f_lo) <= abs(f_hi) else hi
        f_mid = f(mid)
        if f_mid == 0.0:
            return mid
        if (f_mid > 0.0) == (f_lo > 0.0):
            lo, f_lo = mid, f_mid
        else:
            hi, f_hi = mid, f_mid
