"""What the SSP's variants are to a user: the controller each holds, by the name the paper gives
it (``DMPC``, ``PID``, ``passive``), for every title, table and record.

The default variant is the file ``SystemStructure.ssd`` (what SSP tools load unless told
otherwise); its SSD names itself ``Dmpc``, and either name selects it
(:func:`orchestrator.core.ssp.read.resolve_variant`)."""

from __future__ import annotations

__all__ = [
    "CONTROLLER",
    "CONTROLLER_LABELS",
    "controller_label",
    "components_of",
    "in_paper_order",
    "run_title",
]

CONTROLLER = "controller"  # the component that is the active suspension's controller
#: the controller FMUs' model names -> the paper's names; another FMU is called by its model name
CONTROLLER_LABELS = {"DmpcController": "DMPC", "PidController": "PID"}
PASSIVE = "passive"
#: the order the paper shows the shipped variants in; any other after them
PAPER_ORDER = ("Passive", "Pid", "SystemStructure")


def in_paper_order(variants: list[str]) -> list[str]:
    """``variants`` (file names) as the paper orders them: passive, PID, DMPC, then the rest."""
    return sorted(variants, key=lambda v: PAPER_ORDER.index(v) if v in PAPER_ORDER else len(PAPER_ORDER))


def components_of(execution) -> dict[str, str]:
    """Each component of ``execution`` and its FMU's model name, in the SSD's order."""
    return {name: fmu.model_name for name, fmu in execution.fmus.items()}


def controller_label(components: dict[str, str]) -> str:
    """The controller of a system whose components are ``components`` (name -> model name):
    ``DMPC``, ``PID``, another controller FMU's model name, or ``passive`` when there is none."""
    model = components.get(CONTROLLER)
    if model is None:
        return PASSIVE
    return CONTROLLER_LABELS.get(model, model)


def run_title(
    controller: str, scenario: str | None, emc: bool, overrides=(), *, coupling: str = "jacobian"
) -> str:
    """A run's title: ``DMPC · const_20 · EMC on`` and every override (``controller.q_re=2000``)."""
    parts = [controller, scenario or "(no scenario)", f"EMC {'on' if emc else 'off'}"]
    if coupling != "jacobian":
        parts.append(f"{coupling} coupling")
    return " · ".join(parts + list(overrides))
