"""``iwm-cosim export``: one variant, one scenario and ``--set`` overrides as a ready-to-run,
single-system SSP for other SSP tools (libcosim, Ecos, fmpy's ``simulate_ssp``).

Other tools cannot select our variants or scenarios: Ecos and fmpy read ``SystemStructure.ssd``
only, and nothing binds ``resources/scenarios/*.ssv``. The exported archive therefore holds
one ``SystemStructure.ssd`` (the variant's components, connectors, connections, units, order
and step; the stop time is the scenario's duration), the FMUs it uses, and the parameters in the
forms the tools apply (measured in tests/test_tools.py):

- ``resources/parameters/<component>.ssv``, one per component, bound at component level: every
  value the variant's bindings, the scenario and the overrides give it (libcosim and
  ``iwm-cosim`` apply these). Every one of these parameter sets is named :data:`PARAMETER_SET`,
  so Ecos, which applies only the sets named in ``init(parameter_set=...)``, applies all of them
  with ``init(parameter_set="export")``.
- :data:`FMPY_SET` (not bound, so no tool applies it twice): the same values as
  ``component.parameter`` names, for fmpy's ``simulate_ssp(..., parameter_set=read_ssv(...))``,
  which applies no binding itself. fmpy 0.3.32 sets a Boolean to true whatever its value, so
  false Booleans are left out (they keep the FMU's start value; one whose start is true is
  said on ``note``).

Nothing else is read from the source SSP by the tools: the archive is self-contained. It is
checked as ``iwm-cosim`` reads it (schemas, every binding resolved against the FMUs) before it
replaces ``out`` atomically.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from orchestrator.core.errors import UserError
from orchestrator.core.files import utf8_path
from orchestrator.core.provenance import portable, provenance
from orchestrator.core.simulation import RunSpec, prepared
from orchestrator.core.ssp.write import Binding, Comp, Conn, ssd_xml, ssv_xml

__all__ = ["export", "PARAMETER_SET", "FMPY_SET", "EXPORT_VARIANT"]

PARAMETER_SET = "export"  # the name of every exported parameter set (Ecos selects sets by name)
FMPY_SET = "resources/fmpy_parameters.ssv"
EXPORT_VARIANT = "SystemStructure"  # the one SSD Ecos and fmpy read
TOOL = "iwm-cosim orchestrator/core/export.py"


def _parameters(ex, component: str) -> list[tuple]:
    """``(name, type, value, unit)`` of every bound value of ``component``."""
    variables = ex.fmus[component].variables
    return [
        (name, variables[name].type, value, variables[name].unit)
        for name, value in ex.bound_values(component).items()
    ]


def export(spec: RunSpec, out: str | Path, *, note: Callable[[str], None] | None = None) -> dict:
    """Write the single-system archive ``out`` (a ``.ssp`` path) for the run ``spec``: its
    variant with its scenario and overrides (``comp.param=value``, as ``iwm-cosim run --set``)
    applied. Returns a summary (``out``, ``variant``, ``scenario``, ``overrides``, ``stop_time``
    and ``step_size`` in s, ``components``). Raises :class:`UserError` (bad input, named)."""
    from orchestrator.core.archive import write_zip
    from orchestrator.core.ssp.read import read_system, validate_ssp

    out = utf8_path(out, "--out")
    if out.suffix.lower() != ".ssp":
        raise UserError(f"--out {out}: the exported archive must be a .ssp file")
    if out.is_dir():
        raise UserError(f"--out {out}: is a folder, give the .ssp file to write")
    with prepared(spec) as prep:
        system, ex = prep.system, prep.execution
        members: dict[str, bytes] = {}
        comps, fmpy_params = [], []
        source = (
            f"{Path(str(system.archive.path)).name}!{prep.variant}.ssd"  # no local path: same bytes anywhere
        )
        for comp in system.components:
            params = _parameters(ex, comp.name)
            bindings = []
            if params:
                member = f"resources/parameters/{comp.name}.ssv"
                members[member] = ssv_xml(
                    PARAMETER_SET,
                    params,
                    description=f"{comp.name} ({ex.fmus[comp.name].model_name}): its bindings in "
                    f"{source}, the scenario and the overrides",
                    units={u: system.units[u] for u in {p[3] for p in params if p[3]} if u in system.units},
                )
                bindings.append(Binding(source=member))
            for name, kind, value, unit in params:
                if kind == "Boolean" and not value:
                    start = ex.fmus[comp.name].variables[name].start
                    if note and str(start).strip().lower() in ("true", "1"):
                        note(f"{comp.name}.{name}=false cannot be given to fmpy (it sets every Boolean true)")
                    continue
                fmpy_params.append((f"{comp.name}.{name}", kind, value, unit))
            members.setdefault(
                comp.source, system.archive.read(comp.source, system.archive.limits.max_member_bytes)
            )
            comps.append(
                Comp(
                    comp.name,
                    comp.source,
                    [(c.name, c.kind, c.type, c.unit) for c in comp.connectors.values()],
                    bindings,
                    step_size_hint=comp.step_size_hint,
                )
            )
        members[FMPY_SET] = ssv_xml(
            PARAMETER_SET,
            fmpy_params,
            description="Every exported parameter as component.parameter, for fmpy's simulate_ssp",
            units={u: system.units[u] for u in {p[3] for p in fmpy_params if p[3]} if u in system.units},
        )
        conns = [
            Conn(
                k.start_element,
                k.start_connector,
                k.end_element,
                k.end_connector,
                factor=None if k.factor == 1.0 else k.factor,
                offset=None if k.offset == 0.0 else k.offset,
            )
            for k in system.connections
        ]
        what = ", ".join(
            [f"variant {prep.variant}", f"scenario {spec.scenario or '(the SSD defaults)'}"]
            + [f"--set {o}" for o in spec.overrides]
        )
        members[f"{EXPORT_VARIANT}.ssd"] = ssd_xml(
            system.name or prep.variant,  # its own name: the source variant's (either selects it)
            comps,
            conns,
            system_name=system.name,
            description=f"Exported from {Path(str(system.archive.path)).name}: {what}",
            units=system.units,
            start_time=ex.start_time,
            stop_time=prep.stop_time,
            step_size=ex.step_size,
            generation_tool=TOOL,
            order=system.order,
            provenance=portable(provenance(spec.resolved(), prep, step_size=ex.step_size)),
        )
        summary = {
            "out": str(out),
            "variant": prep.variant,
            "scenario": spec.scenario,
            "overrides": list(spec.overrides),
            "stop_time": prep.stop_time,
            "step_size": ex.step_size,
            "components": [c.name for c in system.components],
        }
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=".exporting-", suffix=".ssp")
        os.close(fd)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot be written ({exc})") from None
    try:
        write_zip(tmp, members)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp's file is private; an archive is not
        validate_ssp(tmp)  # every SSD/SSV against the SSP 1.0 schemas, every binding resolved
        from orchestrator.core.execution import Execution

        check = read_system(tmp, EXPORT_VARIANT)
        with check.archive:
            Execution(check).close()  # the bindings' names and types against the FMUs
        os.replace(tmp, out)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot be written ({exc})") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return summary
