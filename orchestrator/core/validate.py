"""``iwm-cosim validate``: SSPs and FMUs checked as the orchestrator would load them.

An SSP (archive, folder or ``.ssd``): every SSD and SSV against the SSP 1.0 schemas, every variant
resolved against its FMUs (connectors, types, units across connections, algebraic loops, step
sizes), every FMU it uses checked like a single FMU, and every scenario parameter set applied to
its component as a run would apply it. An FMU: every member readable, the binary for this
platform, and fmpy's own validation.

fmpy's findings that the orchestrator does not rely on are warnings, not errors: a stock
pythonfmu FMU lists no ``ModelStructure/InitialUnknowns`` (the orchestrator propagates values in
initialization mode instead), and it runs. ``strict`` makes them errors, as for our own FMUs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from orchestrator.core.errors import UserError, one_line
from orchestrator.core.fmufile import TOLERATED
from orchestrator.core.simulation import RunSpec

__all__ = ["Report", "TOLERATED", "validate", "fmu_problems"]


@dataclass
class Report:
    """The outcome for one path: ``errors`` make it invalid, ``warnings`` do not (unless strict)."""

    path: str
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    checked: list[str] = field(default_factory=list)
    variants: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.errors

    def to_json(self) -> dict:
        return {
            "path": self.path,
            "ok": self.ok,
            "errors": self.errors,
            "warnings": self.warnings,
            "checked": self.checked,
            "variants": self.variants,
        }


def fmu_problems(fmu, label: str) -> tuple[list[str], list[str]]:
    """fmpy's validation of an extracted :class:`~orchestrator.core.slave.FmuFile`, as (errors,
    warnings) naming the FMU by ``label``."""
    from fmpy.validation import validate_fmu

    from orchestrator.core.slave import input_aliases

    errors, warnings = [], []
    for problem in validate_fmu(str(fmu.unzipdir)):
        text = f"{label}: {one_line(problem).replace(str(fmu.unzipdir), label)}"
        (warnings if problem.startswith(TOLERATED) else errors).append(text)
    errors += [f"{label}: {problem}" for problem in input_aliases(fmu.md)]
    return errors, warnings


def _validate_fmu(path: str, report: Report) -> None:
    from orchestrator.core.slave import FmuFile

    if not Path(path).exists():
        report.errors.append(f"{path}: no such FMU")
        return
    # a folder, a FIFO or a device is refused by FmuFile (its SspArchive) before it is opened
    f = FmuFile(path, check=False)  # member checks (every member read), DOCTYPE refusal, extraction
    try:
        errors, warnings = fmu_problems(f, path)
    finally:
        f.close()
    report.checked.append(path)
    report.errors += errors
    report.warnings += warnings


def _validate_ssp(path: str, report: Report, spec: RunSpec) -> None:
    from orchestrator.core.execution import Execution
    from orchestrator.core.ssp.parameter_sets import list_scenarios, scenario_binding
    from orchestrator.core.ssp.read import open_ssp, read_system, validate_ssp, variants

    report.checked += validate_ssp(path)
    archive, _ = open_ssp(path)
    scenarios_checked = False
    seen: set[str] = set()
    with archive:
        report.variants = variants(archive)
        for v in report.variants:
            with Execution(
                read_system(archive, v), check=False
            ) as ex:  # fmu_problems lists all  # FMUs, connectors, connections, loops
                for comp in ex.system.components:
                    if comp.source not in seen:  # each FMU file once, as `validate X.fmu` would
                        seen.add(comp.source)
                        errors, warnings = fmu_problems(ex.fmus[comp.name], archive.label(comp.source))
                        report.errors += errors
                        report.warnings += warnings
                        report.checked.append(archive.label(comp.source))
                comp = spec.scenario_component
                if scenarios_checked or comp not in ex.fmus:
                    continue
                # every scenario set against its component: names, types, values, meaning
                for name in list_scenarios(archive):
                    binding = scenario_binding(archive, name)
                    ex.add_parameters(binding, comp)
                    try:
                        spec.scenario_of(ex)
                    except UserError as exc:
                        raise UserError(f"{binding.origin}: {exc}") from None
                scenarios_checked = True


def validate(path: str | Path, *, strict: bool = False, spec: RunSpec | None = None) -> Report:
    """Validate one SSP or FMU (module docstring); never raises for bad input, the report says.
    ``spec``: the runs an SSP is for (a :class:`~orchestrator.core.simulation.RunSpec`): its
    scenarios are applied to its ``scenario_component`` and checked by its ``scenario_of``."""
    report = Report(str(path))
    try:
        if str(path).lower().endswith(".fmu"):
            _validate_fmu(str(path), report)
        else:
            _validate_ssp(str(path), report, RunSpec() if spec is None else spec)
    except UserError as exc:
        report.errors.append(one_line(exc))
    if strict:
        report.errors += report.warnings
        report.warnings = []
    return report
