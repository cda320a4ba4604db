"""Overrides applied to an :class:`~orchestrator.core.execution.Execution` before it initializes:
parameter values (``--set comp.param=value``) and inputs held at a constant. (A study adds
its own: the paper's EMC switch is :class:`orchestrator.study.coupling.NoEmc`.)

A manipulator has one method, ``apply(execution)``.
"""

from __future__ import annotations

from orchestrator.core.errors import UserError

__all__ = ["SetValues", "HoldInputs", "parse_assignment", "apply_all"]


def parse_assignment(text: str) -> tuple[str, str, str]:
    """``'comp.param=value'`` -> ``(comp, param, value)`` (value still a string)."""
    target, sep, value = text.partition("=")
    comp, dot, name = target.strip().partition(".")
    if not sep or not dot or not comp or not name or not value.strip():
        raise UserError(f"--set {text!r}: expected COMPONENT.PARAMETER=VALUE")
    return comp, name.strip(), value.strip()


class SetValues:
    """Parameter overrides from ``comp.param=value`` strings, applied after every binding and the
    scenario; an unknown component or parameter is an error naming it."""

    def __init__(self, assignments: list[str], *, origin: str = "--set"):
        self.assignments = [(text, parse_assignment(text)) for text in assignments]
        self.origin = origin  # where the assignments come from, in errors: "--set", a spec file

    def apply(self, execution) -> None:
        for text, (comp, name, value) in self.assignments:
            execution.set_parameter(comp, name, value, f"{self.origin} {text}")


class HoldInputs:
    """Hold inputs at constant values (``{'comp.input': value}``), overriding their connections."""

    def __init__(self, values: dict[str, float], *, origin: str = "hold"):
        self.values = dict(values)
        self.origin = origin

    def apply(self, execution) -> None:
        for target, value in self.values.items():
            comp, _, name = target.partition(".")
            execution.hold(comp, name, value, self.origin)


def apply_all(execution, manipulators) -> None:
    for m in manipulators:
        m.apply(execution)
