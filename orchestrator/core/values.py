"""Values given to FMU variables: a :class:`ParameterValue` with where it came from, and
:func:`coerce`, a value (text from an SSV or ``--set``, or a number) as the variable's type (SSP's names),
checked against the variable's declared range."""

from __future__ import annotations

import math

from orchestrator.core.errors import UserError

__all__ = ["ParameterValue", "coerce", "INT32_MIN", "INT32_MAX"]


class ParameterValue:
    """A value to apply to ``component.variable`` in initialization mode; ``origin`` names where
    it came from (an SSV file, ``--set ...``) in errors."""

    __slots__ = ("component", "variable", "value", "origin")

    def __init__(self, component: str, variable: str, value, origin: str):
        self.component, self.variable, self.value, self.origin = component, variable, value, origin

    def __repr__(self):
        return f"ParameterValue({self.component}.{self.variable}={self.value!r} from {self.origin})"


INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1  # an FMI 2.0 Integer is a C int, FMI 3.0's an Int32


def check_bounds(var, v, full: str, origin: str):
    """``v`` checked against the variable's declared ``min``/``max`` (FMI: outside is an error)."""
    for attr, ok in (("min", lambda lim: v >= lim), ("max", lambda lim: v <= lim)):
        raw = getattr(var, attr, None)
        if raw is None:
            continue
        try:
            lim = float(raw)
        except (TypeError, ValueError):
            continue
        if not ok(lim):
            raise UserError(f"{origin}: {full}: {v!r} is outside the FMU's declared range ({attr}={raw})")
    return v


def coerce(var, value, full: str, origin: str):
    """``value`` as the Python type of FMU variable ``var`` (strings are parsed)."""
    kind = var.type
    try:
        if kind == "Real":
            v = float(value)
            if not math.isfinite(v):
                raise ValueError
            return check_bounds(var, v, full, origin)
        if kind in ("Integer", "Enumeration"):
            if isinstance(value, str):
                v = int(value.strip())
            elif isinstance(value, int):
                v = int(value)
            else:
                f = float(value)
                if f != int(f):
                    raise ValueError
                v = int(f)
            if not INT32_MIN <= v <= INT32_MAX:
                raise UserError(
                    f"{origin}: {full}: {value!r} is outside the range of a 32-bit FMI {kind} "
                    f"({INT32_MIN}..{INT32_MAX}); it would wrap to another value"
                )
            return check_bounds(var, v, full, origin)
        if kind == "Boolean":
            if isinstance(value, str):
                if value.strip().lower() not in ("true", "false", "1", "0"):
                    raise ValueError
                return value.strip().lower() in ("true", "1")
            if isinstance(value, bool) or value in (0, 1):
                return bool(value)
            raise ValueError
        if kind == "String":
            return str(value)
    except (TypeError, ValueError, OverflowError):
        raise UserError(f"{origin}: {full}: {value!r} is not a valid {kind} value") from None
    raise UserError(
        f"{origin}: {full} is an FMI 3.0 {kind}, which iwm-cosim does not set (it sets Real/Float64, "
        "Integer/Int32, Enumeration, Boolean and String variables)"
    )
