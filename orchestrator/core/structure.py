"""The system structure (libcosim's ``system_structure``): an SSD variant's components with their
FMU files, the checked connections, the execution order, the macro step and each component's step
multiple. Everything here only reads and checks, so a bad SSP fails before any FMU is
instantiated: connectors against the FMUs' variables (causality, type, unit), units defined twice,
connections (direction, type, units, an input fed twice), algebraic loops, step sizes."""

from __future__ import annotations

import math
from pathlib import Path

from orchestrator.core import algorithm as algo
from orchestrator.core.errors import UserError
from orchestrator.core.fmufile import FmuFile
from orchestrator.core.ssp.read import System

__all__ = ["SystemStructure", "unit_key"]

KINDS = {
    "input": "input",
    "output": "output",
    "parameter": "parameter",
    "calculatedParameter": "calculatedParameter",
}


class SystemStructure:
    """The checked structure of ``system`` (its FMU files extracted under ``tmpdir``).

    Attributes: ``fmus`` (component -> :class:`~orchestrator.core.slave.FmuFile`, shared per
    source), ``connections`` (``(Connection, producer, output, consumer, input)``), ``links``,
    ``feedthrough``, ``order`` (the execution order), ``start_time``, ``step_size`` (s) and
    ``multiples`` (component -> step multiple). Arguments as :class:`~orchestrator.core.execution.Execution`.
    """

    def __init__(
        self,
        system: System,
        tmpdir: Path,
        *,
        algorithm: str,
        step_size: float | None = None,
        start_time: float | None = None,
        multiples: dict[str, int] | None = None,
        check: bool = True,
    ):
        self.system = system
        self.algorithm_name = algorithm
        self._tmpdir = Path(tmpdir)
        self._check_fmus = check  # FmuFile's model description checks (validate lists them itself)
        self.fmus: dict[str, FmuFile] = {}
        self.fmu_files: list[FmuFile] = []  # each file once, in the order loaded
        try:
            self._load()
            self._check_connections()
            self.start_time = float(start_time if start_time is not None else system.start_time or 0.0)
            self.step_size = self._choose_step(step_size)
            self.multiples = self._choose_multiples(multiples or {})
        except BaseException:
            self.close()
            raise

    def _load(self) -> None:
        by_source: dict[str, FmuFile] = {}
        for comp in self.system.components:
            if "." in comp.name:
                raise UserError(f"{self.system.label}: component name {comp.name!r} must not contain '.'")
            if comp.source not in by_source:
                tmp = self._tmpdir / f"fmu{len(by_source)}"
                path = self.system.archive.file(comp.source, tmp / "file")
                by_source[comp.source] = FmuFile(
                    path,
                    label=self.system.archive.label(comp.source),
                    tmpdir=tmp / "x",
                    check=self._check_fmus,
                )
                self.fmu_files.append(by_source[comp.source])
                self._check_units(by_source[comp.source])
            fmu = by_source[comp.source]
            self.fmus[comp.name] = fmu
            for c in comp.connectors.values():
                var = fmu.variables.get(c.name)
                where = f"{self.system.label}: component {comp.name!r} ({fmu.model_name})"
                if var is None:
                    raise UserError(f"{where}: connector {c.name!r} is not a variable of {fmu.label}")
                if c.kind in KINDS and var.causality != c.kind:
                    raise UserError(
                        f"{where}: connector {c.name!r} is an {c.kind} but the FMU's is {var.causality}"
                    )
                if c.type is not None and c.type != var.type:
                    raise UserError(
                        f"{where}: connector {c.name!r} is ssc:{c.type} but the FMU's is "
                        f"{_fmi_type(fmu, c.name)}"
                    )
                if c.unit and var.unit and c.unit != var.unit:
                    raise UserError(
                        f"{where}: connector {c.name!r} has unit {c.unit!r} but the FMU's is {var.unit!r}"
                    )

    def _check_units(self, fmu: FmuFile) -> None:
        """A unit the SSD and the FMU both define must mean the same in both: connections are
        checked by unit (``_same_unit``), so a redefined ``m`` would connect metres to seconds."""
        for u in fmu.md.unitDefinitions:
            # an FMU unit without a BaseUnit says nothing of what it is (FMI 2.0): nothing to compare
            if u.name in self.system.units and u.baseUnit is not None:
                ssd, own = unit_key(self.system.units[u.name]), unit_key(u.baseUnit)
                if ssd != own:
                    raise UserError(
                        f"{self.system.label}: unit {u.name!r} is {_unit_text(ssd)} in the SSD's Units "
                        f"but {_unit_text(own)} in {fmu.label}: one name, two units"
                    )

    def _check_connections(self) -> None:
        label = self.system.label
        comps = {c.name: c for c in self.system.components}
        self.connections = []  # (Connection, producer, output, consumer, input)
        feeding: dict[tuple[str, str], str] = {}
        for conn in self.system.connections:
            ends = []
            for elem, cname in (
                (conn.start_element, conn.start_connector),
                (conn.end_element, conn.end_connector),
            ):
                if elem not in comps:
                    raise UserError(f"{label}: connection {conn.label}: no component {elem!r}")
                if cname not in comps[elem].connectors:
                    raise UserError(
                        f"{label}: connection {conn.label}: component {elem!r} has no connector {cname!r}"
                    )
                ends.append((elem, cname, self.fmus[elem].variables[cname]))
            (a, ac, av), (b, bc, bv) = ends
            if av.causality == "input" and bv.causality == "output":  # start/end carry no direction
                (a, ac, av), (b, bc, bv) = (b, bc, bv), (a, ac, av)
            if av.causality != "output" or bv.causality != "input":
                raise UserError(
                    f"{label}: connection {conn.label}: connects {av.causality} {a}.{ac} to "
                    f"{bv.causality} {b}.{bc}; only output -> input connections are supported"
                )
            if av.type != "Real" or bv.type != "Real":
                raise UserError(f"{label}: connection {conn.label}: only Real connections are supported")
            au = av.unit or comps[a].connectors[ac].unit
            bu = bv.unit or comps[b].connectors[bc].unit
            if not _same_unit(au, bu, self.system.units):
                raise UserError(
                    f"{label}: connection {conn.label}: connects {a}.{ac} [{au}] to {b}.{bc} [{bu}]: "
                    "the units differ (the orchestrator converts no units; a LinearTransformation "
                    "scales the value, not its unit)"
                )
            if (b, bc) in feeding:
                raise UserError(
                    f"{label}: input {b}.{bc} is connected twice ({feeding[(b, bc)]} and {conn.label})"
                )
            feeding[(b, bc)] = conn.label
            self.connections.append((conn, a, ac, b, bc))
        self.links = [algo.Link(a, ac, b, bc) for _, a, ac, b, bc in self.connections]
        self.feedthrough = {name: fmu.feedthrough() for name, fmu in self.fmus.items()}
        loop = algo.find_algebraic_loop(self.links, self.feedthrough)
        if loop:
            raise UserError(f"{label}: algebraic loop (direct feedthrough all round): {' -> '.join(loop)}")
        names = [c.name for c in self.system.components]
        self.order = (
            algo.order(names, self.links, self.feedthrough, self.system.order)
            if algo.ALGORITHMS[self.algorithm_name].ordered
            else names
        )

    def _choose_step(self, step_size: float | None) -> float:
        if step_size is None:
            step_size = self.system.step_size
        if step_size is None:
            steps = []
            for f in self.fmu_files:
                raw = f.md.defaultExperiment.stepSize if f.md.defaultExperiment is not None else None
                if raw is None:
                    continue
                try:
                    value = float(raw)
                except ValueError:
                    value = math.nan
                if not (value > 0 and math.isfinite(value)):
                    raise UserError(
                        f"{f.label}: modelDescription.xml DefaultExperiment stepSize={raw!r} is not a "
                        "positive finite number"
                    )
                steps.append(value)
            step_size = min(steps) if steps else 1e-3
        step_size = float(step_size)
        if not (step_size > 0 and math.isfinite(step_size)):
            raise UserError(f"macro step {step_size!r} s must be a positive number")
        return step_size

    def _choose_multiples(self, explicit: dict[str, int]) -> dict[str, int]:
        unknown = sorted(set(explicit) - set(self.fmus))
        if unknown:
            raise UserError(f"step multiple for unknown component(s) {unknown}")
        out = {}
        for comp in self.system.components:
            if comp.name in explicit:
                m = explicit[comp.name]
                if not isinstance(m, int) or m < 1:
                    raise UserError(
                        f"component {comp.name!r}: step multiple {m!r} must be a positive integer"
                    )
            elif comp.step_size_hint is not None:
                m = self.whole_steps(comp.step_size_hint, f"component {comp.name!r}: osp:StepSizeHint")
            else:
                m = 1
            out[comp.name] = m
        return out

    def whole_steps(self, duration: float, what: str) -> int:
        n = duration / self.step_size
        m = round(n)
        if m < 1 or abs(n - m) > 1e-9 * max(1.0, n):
            raise UserError(
                f"{what} {duration!r} s is not a whole number of {self.step_size!r} s macro steps"
            )
        return m

    def close(self) -> None:
        """Remove the extracted FMU files; never raises."""
        for f in self.fmu_files:
            f.close()


def _same_unit(a: str | None, b: str | None, units: dict[str, dict]) -> bool:
    """Whether unit names ``a`` and ``b`` are the same unit: equal names, or both defined in the
    SSD's ``Units`` with the same base-unit exponents, factor and offset. A missing unit (``None``
    or ``""``) says nothing and matches anything."""
    if not a or not b or a == b:
        return True
    if a not in units or b not in units:
        return False
    return unit_key(units[a]) == unit_key(units[b])


_BASE = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def _unit_text(key: dict[str, float]) -> str:
    """A :func:`unit_key` for a message: ``kg·m·s^-2``, ``factor 0.001``, or ``1``."""
    parts = [k if v == 1 else f"{k}^{v:g}" for k, v in key.items() if k in _BASE]
    parts += [f"{k} {v:g}" for k, v in key.items() if k not in _BASE]
    return "·".join(parts) if parts else "1 (dimensionless)"


def unit_key(definition) -> dict[str, float]:
    """A unit's definition, comparable: base-unit exponents, factor and offset that differ from
    the defaults, from an SSD's ``ssc:BaseUnit`` attributes (a dict) or an FMU's fmpy
    ``BaseUnit``."""
    if definition is None:
        definition = {}
    elif not isinstance(definition, dict):
        definition = {k: getattr(definition, k) for k in (*_BASE, "factor", "offset")}
    out = {k: float(v) for k, v in definition.items()}
    return {k: v for k, v in out.items() if v != (1.0 if k == "factor" else 0.0)}


def _fmi_type(fmu: FmuFile, name: str) -> str:
    """Variable ``name``'s type as its FMU's standard names it (FMI 3.0's Float64 is SSP's Real)."""
    own, ssp = fmu.fmi_types[name], fmu.variables[name].type
    return own if own == ssp else f"{own} (ssc:{ssp})"
