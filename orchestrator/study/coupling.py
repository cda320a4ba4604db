"""The UEF coupling of a prepared system: the paper's EMC switch (:class:`NoEmc`), the plain
zero-order hold (:class:`ZohCoupling`), and checks of the coupling's wiring: whether the vehicle
gets the UEF at its own eccentricity at the step's start in the algorithm that will run (docs/design.md §5).

The vehicle applies ``f_k + k_k·(ecc(t) − ecc_k)`` over a macro step, ``f_k`` and ``k_k`` the UEF's
force and stiffness at its eccentricity ``ecc_k`` at the step's start. Gauss-Seidel and ordered
Jacobi masters evaluate the UEF there; a Jacobi master a step earlier. With ``uef_linearisation = 1`` the
vehicle re-expands the UEF from where it was evaluated (``ecc_uef_<c>``, connected to the UEF's
``ecc_eval``) with its derivatives (``k1_uef_<c>``..``k3_uef_<c>``): right in any master. With 0
it takes ``f_uef``/``k_uef`` as they are. Whatever is missing runs (one step stale in the
stiffest loop of the system, or re-expanded only linearly) and is worth a warning.
"""

from __future__ import annotations

import logging
import re

from orchestrator.core.algorithm import ALGORITHMS
from orchestrator.core.errors import UserError
from orchestrator.core.manipulator import HoldInputs

__all__ = ["EMC_INPUT", "NoEmc", "ZohCoupling", "coupling_warnings", "warn_coupling"]

log = logging.getLogger("orchestrator.study.coupling")

VEHICLE = "vehicle"
MODE = "uef_linearisation"
EMC_INPUT = re.compile(r"(f|k|k1|k2|k3)_uef_(fl|fr|rl|rr)")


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


def coupling_warnings(execution) -> list[str]:
    """What is wrong with the UEF coupling of ``execution`` (before initialization), as messages
    naming the inputs; empty when the vehicle gets the UEF at its step's start, or when no UEF
    stiffness (``k_uef_<c>`` or ``k1_uef_<c>``) reaches the vehicle (EMC off, ``--coupling zoh``,
    a system without the UEF)."""
    if VEHICLE not in execution.fmus or MODE not in execution.fmus[VEHICLE].variables:
        return []
    inputs = execution.inputs(VEHICLE)
    corners = sorted(
        {
            n.split("_uef_", 1)[1]
            for n in inputs
            if n.startswith(("k_uef_", "k1_uef_")) and execution.feed(VEHICLE, n) == "connected"
        },
        key=lambda c: inputs.index(f"k_uef_{c}") if f"k_uef_{c}" in inputs else 0,
    )
    if not corners:
        return []
    # Gauss-Seidel and ordered Jacobi evaluate the UEF at the vehicle's eccentricity at the start
    # of its step; Jacobi a step earlier; any of them, when the UEF steps less often than the
    # vehicle, at an earlier step's
    m = execution.multiples
    held = [c for c in corners if m.get(VEHICLE, 1) % m.get(f"uef_{c}", 1) != 0]
    stale = not ALGORITHMS[execution.algorithm_name].fresh or bool(held)
    algorithm = f"algorithm {execution.algorithm_name!r}"

    def missing(base: str) -> list[str]:
        return [f"{VEHICLE}.{base}_{c}" for c in corners if execution.feed(VEHICLE, f"{base}_{c}") is None]

    def listed(names: list[str]) -> str:
        return f"{', '.join(names)} {'is' if len(names) == 1 else 'are'} not connected"

    params = execution.parameter_values(VEHICLE)
    mode = params.get(MODE)
    out = []
    if mode == 1:
        gaps = {
            c: execution.parameter_values(f"uef_{c}").get("air_gap")
            for c in corners
            if f"uef_{c}" in execution.fmus
        }
        differ = [
            f"uef_{c}.air_gap = {g!r}" for c, g in gaps.items() if g is not None and g != params.get("gap")
        ]
        if differ:
            out.append(
                f"{VEHICLE}.gap = {params.get('gap')!r} but {', '.join(differ)}: the vehicle ends the "
                "UEF's characteristic at its own gap when it re-expands; give both the same air gap"
            )
        loose = missing("ecc_uef")
        if loose and stale:
            out.append(
                f"{VEHICLE}.{MODE} = 1 but {listed(loose)}: the vehicle takes the UEF there as "
                "evaluated at its own eccentricity at the step's start; connect the UEF's ecc_eval to it"
            )
        flat = missing("k1_uef") + missing("k2_uef") + missing("k3_uef")
        if flat and stale:
            out.append(
                f"{listed(flat)} ({algorithm}): the vehicle re-expands the UEF from where it was "
                "evaluated only as far as those derivatives reach; connect the UEF's dforce_de, "
                "d2force_de2 and d3force_de3 to k1_uef_<c>, k2_uef_<c> and k3_uef_<c>"
            )
        return out
    if stale:
        hint = "connect uef_<c>.ecc_eval -> vehicle.ecc_uef_<c> and set vehicle.uef_linearisation = 1"
        if not all(f"ecc_uef_{c}" in inputs for c in corners):
            hint = "use a VehicleRoad FMU with ecc_uef_<c> inputs"
        out.append(
            f"{VEHICLE}.{MODE} = 0 with {algorithm}: the vehicle takes the UEF as evaluated at its "
            "eccentricity at the step's start, but this master evaluates it a step earlier, so the "
            f"coupling lags a step in the stator-rotor loop (docs/model.md, 'The coupling in any "
            f"master'); {hint}"
        )
    return out


def warn_coupling(execution) -> list[str]:
    """Log :func:`coupling_warnings` as warnings; returns them."""
    found = coupling_warnings(execution)
    for message in found:
        log.warning("%s: %s", execution.system.label, message)
    return found
