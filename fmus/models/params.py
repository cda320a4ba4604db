"""Parameter tables of the FMUs and the field validation of the parameter dataclasses.

No FMI here: a :class:`Param` says what an FMU parameter is (name, FMI type, unit, description,
start) and which field of the model's parameter dataclass it sets; each FMU has one table,
declared next to its model, from which its slave declares the FMI parameters
(:meth:`fmus.slaves.base.IwmSlave.declare_parameters`) and its ``*_from_parameters`` builds the
model (:func:`fields_from_parameters`), so the two cannot disagree.

Every parameter dataclass checks its fields in ``__post_init__`` with :func:`check_fields` and a
:class:`Rule` per field; a :class:`Bounds` is shared by the rule and the table's ``range``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from .corners import CORNERS

__all__ = [
    "Bounds",
    "NON_NEGATIVE",
    "POSITIVE",
    "Param",
    "Rule",
    "as_tuple",
    "check_fields",
    "check_value",
    "fields_from_parameters",
    "parameter_defaults",
    "table",
]


@dataclass(frozen=True)
class Bounds:
    """An interval of allowed values; ``None`` is unbounded on that side."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def __contains__(self, value) -> bool:
        lo_ok = self.lo is None or (value > self.lo if self.lo_open else value >= self.lo)
        return bool(lo_ok and (self.hi is None or (value < self.hi if self.hi_open else value <= self.hi)))

    def __str__(self) -> str:
        if self.lo is None and self.hi is None:
            return "any finite value"
        if self.hi is None:
            if self.lo == 0:
                return "positive" if self.lo_open else "non-negative"
            return f"{'>' if self.lo_open else '>='} {self.lo:g}"
        if self.lo is None:
            return f"{'<' if self.hi_open else '<='} {self.hi:g}"
        return f"in {'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}{')' if self.hi_open else ']'}"


POSITIVE = Bounds(0.0, lo_open=True)
NON_NEGATIVE = Bounds(0.0)


@dataclass(frozen=True)
class Rule:
    """What one field must hold: a finite real number (``integer``: an integral number, not a
    bool; ``whole`` also takes an integral-valued float) within ``bounds``. ``count``: a sequence
    of that many such values; ``corners``: one value or four (stored as a read-only array in
    CORNERS order). ``convert`` stores the value as float (int for integers); ``text`` says
    what the value must be where the bounds alone do not (the error message)."""

    bounds: Bounds = Bounds()
    integer: bool = False
    whole: bool = False
    count: int | None = None
    corners: bool = False
    convert: bool = False
    text: str | None = None


def _number(name: str, value, rule: Rule):
    """One checked number (converted if the rule says so)."""
    if rule.integer:
        ok = isinstance(value, numbers.Integral) or (
            rule.whole and isinstance(value, numbers.Real) and math.isfinite(value) and value == int(value)
        )
        if isinstance(value, bool) or not ok:
            raise ValueError(f"{name} must be {rule.text or 'an integer'}, got {value!r}")
    elif isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be {rule.text or 'a real number'}, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be {rule.text or 'finite'}, got {value!r}")
    if value not in rule.bounds:
        raise ValueError(f"{name} must be {rule.text or rule.bounds}, got {value!r}")
    if rule.convert or rule.whole:
        return int(value) if rule.integer else float(value)
    return value


def check_value(name: str, value, rule: Rule):
    """``value`` checked against ``rule`` (ValueError naming ``name`` and the value), converted."""
    if rule.corners:
        arr = np.array(np.broadcast_to(np.asarray(value, dtype=float), (4,)))
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name} must be finite, got {value!r}")
        if not all(v in rule.bounds for v in arr):
            raise ValueError(f"{name} must be {rule.text or rule.bounds}, got {arr!r}")
        arr.setflags(write=False)
        return arr
    if rule.count is not None:
        if isinstance(value, str) or not hasattr(value, "__len__") or len(value) != rule.count:
            raise ValueError(f"{name} must be {rule.count} values, got {value!r}")
        each = rule.text or rule.bounds
        for v in value:
            try:
                _number(name, v, rule)
            except ValueError:
                raise ValueError(
                    f"{name} must be {rule.count} values, each {each} and finite, got {value!r}"
                ) from None
        return value
    return _number(name, value, rule)


def check_fields(obj, rules: Mapping[str, Rule]) -> None:
    """Check the fields ``rules`` names on the (frozen) dataclass ``obj``, storing converted
    values: what every parameter dataclass's ``__post_init__`` calls."""
    for name, rule in rules.items():
        value = getattr(obj, name)
        checked = check_value(name, value, rule)
        if checked is not value:
            object.__setattr__(obj, name, checked)


@dataclass(frozen=True)
class Param:
    """One FMU parameter.

    name: the FMI variable. field: the model dataclass field it sets, a dotted path into nested
    dataclasses (``vertical.m_c``) with, for a tuple or per-corner field, the entries it sets
    (``q_body[0]``, ``vertical.k_s[fl,fr]``); ``None`` when the FMU's builder reads it itself.
    kind: FMI type 'Real', 'Integer' or 'Boolean'. unit: FMI unit (None: none). description:
    FMI description. default: FMI start. range: allowed values (the model's validation
    decides; this says where). choices: for an Integer or Boolean that selects one of named
    options, the option of each value (0, 1, ... or False, True).
    """

    name: str
    field: str | None
    kind: str
    unit: str | None
    description: str
    default: object
    range: Bounds | None = None
    choices: tuple | None = None

    def __post_init__(self):
        if self.kind not in ("Real", "Integer", "Boolean"):
            raise ValueError(
                f"parameter {self.name!r}: kind must be Real, Integer or Boolean, got {self.kind!r}"
            )


def table(*params: Param) -> dict[str, Param]:
    """An FMU's parameter table: its parameters by name, in declaration order."""
    out: dict[str, Param] = {}
    for p in params:
        if p.name in out:
            raise ValueError(f"parameter {p.name!r} twice in one table")
        out[p.name] = p
    return out


def parameter_defaults(params: Mapping[str, Param]) -> dict[str, object]:
    """The default (FMI start) of every parameter of a table."""
    return {name: p.default for name, p in params.items()}


def _flat(p: Param, value):
    """The value an FMU parameter gives its field: Real as float, Integer as int (when
    integral), Boolean as bool, the option of a choice; a bool stays a bool where a number is
    expected, so the dataclass's check refuses it."""
    if p.choices is not None:
        index = int(bool(value)) if p.kind == "Boolean" else value
        if (
            isinstance(index, bool)
            or not isinstance(index, numbers.Integral)
            or not 0 <= index < len(p.choices)
        ):
            raise ValueError(
                f"{p.name} must be 0..{len(p.choices) - 1} ({', '.join(map(str, p.choices))}), got {value!r}"
            )
        return p.choices[int(index)]
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return bool(value) if p.kind == "Boolean" else value
    if p.kind == "Real":
        return float(value)
    if p.kind == "Integer":
        return int(value) if math.isfinite(value) and value == int(value) else value
    return bool(value)


def fields_from_parameters(params: Mapping[str, Param], values: Mapping[str, object]) -> dict:
    """The model's keyword arguments from flat parameter ``values`` (every parameter of the table
    with a field; KeyError naming a missing one): nested dicts for dotted fields, and for indexed
    fields a dict index -> value, which the caller turns into its tuple or array. An index is a
    number or a corner's name (``k_s[fl,fr]``: :data:`~fmus.models.corners.CORNERS`)."""
    out: dict = {}
    for p in params.values():
        if p.field is None:
            continue
        value = _flat(p, values[p.name])
        path, _, index = p.field.partition("[")
        *outer, leaf = path.split(".")
        node = out
        for key in outer:
            node = node.setdefault(key, {})
        if index:
            slots = node.setdefault(leaf, {})
            for key in index.rstrip("]").split(","):
                slots[CORNERS.index(key) if key in CORNERS else int(key)] = value
        else:
            node[leaf] = value
    return out


def as_tuple(slots: Mapping[int, object], n: int) -> tuple:
    """The tuple of ``n`` entries :func:`fields_from_parameters` gave an indexed field."""
    missing = [i for i in range(n) if i not in slots]
    if missing:
        raise KeyError(f"entries {missing} of an indexed parameter field are not set")
    return tuple(slots[i] for i in range(n))
