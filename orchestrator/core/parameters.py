"""The parameters of a run, for a user to find (``iwm-cosim params``): every parameter of every
component of an SSP variant, with its FMU's default, the value the run would use and where that
value comes from (a parameter set the SSD binds, the scenario, an override), its unit, declared
range and description. Works on any SSP: it reads the FMUs' model descriptions and the
bindings, as :func:`~orchestrator.core.simulation.prepared` sets them up; nothing is
instantiated.

A parameter is a variable of causality ``parameter`` or ``calculatedParameter`` (the latter
computed by the FMU: its ``value`` is the FMU's start value, if it declares one, and its
``source`` says so); a variable of another causality appears too when a binding, the scenario or
an override sets it.
"""

from __future__ import annotations

from orchestrator.core.errors import UserError, did_you_mean
from orchestrator.core.simulation import RunSpec, prepared
from orchestrator.core.values import coerce

__all__ = ["FMU_DEFAULT", "CALCULATED", "parameter_report", "list_parameters"]

FMU_DEFAULT = "FMU default"  # the source of a value no binding, scenario or override sets
CALCULATED = "calculated by the FMU"  # the source of a calculatedParameter's value
CAUSALITIES = ("parameter", "calculatedParameter")


def parameter_report(spec: RunSpec, component: str | None = None) -> dict:
    """The parameters ``spec`` would run with: ``{"ssp", "variant", "scenario", "components",
    "parameters"}``. ``components`` lists each component shown (``component``, ``fmu``: its
    member in the SSP, ``model``: the FMU's model name); ``parameters`` is
    :func:`list_parameters`'s rows. ``component`` names one component (default: all); an unknown
    one is a :class:`UserError` listing the components and suggesting the closest."""
    spec = spec.resolved()
    with prepared(spec) as prep:
        ex, system = prep.execution, prep.system
        names = [c.name for c in system.components]
        if component is not None and component not in names:
            raise UserError(
                f"{system.label}: no component {component!r} (components: {', '.join(names)})"
                f"{did_you_mean(component, names)}"
            )
        relative = _relative_to(prep.archive)
        components, rows = [], []
        for comp in system.components:
            if component is not None and comp.name != component:
                continue
            fmu = ex.fmus[comp.name]
            components.append({"component": comp.name, "fmu": comp.source, "model": fmu.model_name})
            rows += _rows(comp.name, fmu.md.modelVariables, ex.bound(comp.name), relative)
        return {
            "ssp": str(spec.ssp),
            "variant": prep.variant,
            "scenario": spec.scenario,
            "components": components,
            "parameters": rows,
        }


def list_parameters(spec: RunSpec, component: str | None = None) -> list[dict]:
    """One row per parameter of every component of ``spec``'s variant (or of ``component``), in
    the SSD's component order and each FMU's variable order, with what ``spec`` (its variant,
    scenario and overrides) gives it:

    ``component``, ``name``, ``causality``, ``type`` (Real, Integer, Boolean, String,
    Enumeration), ``unit`` (the variable's, else its declared type's; ``""`` if none),
    ``default`` (the FMU's start value, typed; ``None`` if it has none), ``value`` (the value the
    run would use, typed), ``source`` (where ``value`` comes from: the parameter file or SSD that
    binds it, named inside the SSP, e.g. ``resources/parameters/X.ssv``; the scenario's file;
    ``--set ...``; :data:`FMU_DEFAULT`; :data:`CALCULATED`), ``min``, ``max`` (the variable's,
    else its declared type's; ``None`` if none) and ``description``."""
    return parameter_report(spec, component)["parameters"]


def _relative_to(archive):
    """A function naming a binding's origin inside ``archive`` (its ``archive!`` or ``folder/``
    prefix dropped; any other origin, ``--set ...``, unchanged)."""
    prefix = archive.label("-")[:-1]  # how the archive names a member, less the member's name

    def relative(origin: str) -> str:
        return origin[len(prefix) :] if prefix and origin.startswith(prefix) else origin

    return relative


def _rows(component: str, variables, bound: dict, relative) -> list[dict]:
    rows = []
    for v in variables:
        pv = bound.get(v.name)
        if v.causality not in CAUSALITIES and pv is None:
            continue
        declared = v.declaredType
        default = _typed(v, v.start)
        if pv is not None:
            value, source = pv.value, relative(pv.origin)
        else:
            value, source = default, CALCULATED if v.causality == "calculatedParameter" else FMU_DEFAULT
        rows.append(
            {
                "component": component,
                "name": v.name,
                "causality": v.causality,
                "type": v.type,
                "unit": v.unit or getattr(declared, "unit", None) or "",
                "default": default,
                "value": value,
                "source": source,
                "min": _limit(v, "min"),
                "max": _limit(v, "max"),
                "description": v.description or getattr(declared, "description", None) or "",
            }
        )
    return rows


def _typed(var, raw):
    """A start value from the model description as the variable's Python type (as given if it
    does not parse: the FMU's own problem, not the user's)."""
    if raw is None:
        return None
    try:
        return coerce(var, raw, var.name, "modelDescription")
    except UserError:
        return raw


def _limit(var, attr: str):
    """The variable's ``min`` or ``max``, else its declared type's, as a number (``None``: none)."""
    raw = getattr(var, attr, None)
    if raw is None and var.declaredType is not None:
        raw = getattr(var.declaredType, attr, None)
    if raw is None:
        return None
    try:
        return float(raw) if var.type == "Real" else int(raw)
    except (TypeError, ValueError):
        return raw
