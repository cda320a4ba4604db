"""Declared FMI variables and the buffer that backs the Real ones.

A :class:`Var` records what pythonfmu 0.7.0 cannot carry (unit, start, input dependencies,
bounds) for the model description. Real inputs, outputs and locals live in one float64 buffer
indexed by value reference (:attr:`fmus.slaves.base.IwmSlave.reals`); the attribute of the same
name is a property onto it (:func:`buffer_property`), so ``fmi2GetReal``/``fmi2SetReal`` over them
are one numpy gather/scatter and a model can write its outputs straight into the buffer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Var", "buffer_property", "zero_of"]


@dataclass
class Var:
    """One declared FMI variable (the information pythonfmu cannot carry)."""

    name: str
    kind: str  # 'Real', 'Integer', 'Boolean'
    causality: str  # 'parameter', 'input', 'output', 'local'
    variability: str
    unit: str | None
    description: str
    start: float | int | bool | None
    depends: tuple[str, ...] | None = None  # inputs an output depends on (None = all inputs)
    minimum: float | None = None
    maximum: float | None = None
    vr: int = -1
    fmi: object = field(default=None, repr=False)


def buffer_property(cls: type, name: str, vr: int) -> None:
    """Make attribute ``name`` of ``cls`` a property onto ``reals[vr]`` (once per class: every
    instance declares the same variables in the same order)."""
    existing = cls.__dict__.get(name)
    if isinstance(existing, property):
        if getattr(existing, "vr", None) != vr:
            raise RuntimeError(f"{cls.__name__}.{name}: value reference {vr} differs between instances")
        return

    def get(self):
        return float(self._reals[vr])

    def put(self, value):
        self._reals[vr] = value

    prop = _RealProperty(get, put, doc=f"Real variable {name!r} (value reference {vr})")
    prop.vr = vr
    setattr(cls, name, prop)


class _RealProperty(property):
    """A property onto the buffer that remembers its value reference."""


def zero_of(kind: str):
    """The zero value of an FMI type ('Real', 'Integer', 'Boolean')."""
    return {"Real": 0.0, "Integer": 0, "Boolean": False}[kind]
