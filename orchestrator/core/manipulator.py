"""Overrides applied to an :class:`~orchestrator.core.execution.Execution` before it initializes:
parameter values (``--set comp.param=value``), inputs held at a constant, and the EMC switch.

A manipulator has one method, ``apply(execution)``.
"""

from __future__ import annotations

import re

from orchestrator.core.errors import UserError

__all__ = ["SetValues", "HoldInputs", "NoEmc", "ZohCoupling", "parse_assignment", "apply_all", "EMC_INPUT"]

EMC_INPUT = re.compile(r"(f|k|k1|k2|k3)_uef_(fl|fr|rl|rr)")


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

    def __init__(self, assignments: list[str]):
        self.assignments = [(text, parse_assignment(text)) for text in assignments]

    def apply(self, execution) -> None:
        for text, (comp, name, value) in self.assignments:
            execution.set_parameter(comp, name, value, f"--set {text}")


class HoldInputs:
    """Hold inputs at constant values (``{'comp.input': value}``), overriding their connections."""

    def __init__(self, values: dict[str, float], *, origin: str = "hold"):
        self.values = dict(values)
        self.origin = origin

    def apply(self, execution) -> None:
        for target, value in self.values.items():
            comp, _, name = target.partition(".")
            execution.hold(comp, name, value, self.origin)


class NoEmc:
    """The paper's "without UEF": the UEF is fed back as zero. Every ``f_uef_<c>``, ``k_uef_<c>``
    and ``k1_uef_<c>``..``k3_uef_<c>`` input of ``vehicle`` and of ``controller`` (if present) is
    held at 0 (so the vehicle's UEF law is exactly zero whatever ``ecc_uef_<c>`` is); the UEF
    FMUs still run, so the UEF is computed from the road-induced eccentricity and recorded."""

    components = ("vehicle", "controller")

    def targets(self, execution) -> list[str]:
        return [
            f"{comp}.{name}"
            for comp in self.components
            if comp in execution.fmus
            for name in execution.inputs(comp)
            if EMC_INPUT.fullmatch(name)
        ]

    def apply(self, execution) -> None:
        targets = self.targets(execution)
        if not any(t.startswith("vehicle.") for t in targets):
            raise UserError("--no-emc: the system has no vehicle with f_uef_<c>/k_uef_<c> inputs")
        HoldInputs(dict.fromkeys(targets, 0.0), origin="--no-emc").apply(execution)


class ZohCoupling:
    """The plain zero-order-hold coupling: the vehicle's ``k_uef_<c>`` inputs held at 0, so the
    UEF is constant over each macro step instead of following ``stiffness·(ecc − ecc_k)``. What a
    tool that ignores ``k_uef`` does; the convergence study compares it with the default."""

    def apply(self, execution) -> None:
        if "vehicle" not in execution.fmus:
            raise UserError("--coupling zoh: the system has no vehicle component")
        stiff = ("k_uef_", "k1_uef_", "k2_uef_", "k3_uef_")
        targets = [f"vehicle.{n}" for n in execution.inputs("vehicle") if n.startswith(stiff)]
        if not targets:
            raise UserError("--coupling zoh: the vehicle has no k_uef_<c> inputs")
        HoldInputs(dict.fromkeys(targets, 0.0), origin="zoh coupling").apply(execution)


def apply_all(execution, manipulators) -> None:
    for m in manipulators:
        m.apply(execution)
