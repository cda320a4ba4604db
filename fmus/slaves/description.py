"""The complete co-simulation ``modelDescription.xml`` of a slave, FMI 2.0 or FMI 3.0.

pythonfmu 0.7.0 writes no units, no ``ModelStructure/InitialUnknowns`` and no output
dependencies, and pythonfmu3 0.3.4 no dependencies either, so
:meth:`fmus.slaves.base.IwmSlave.to_xml` (called by the runtime's builder) returns
:func:`model_description` instead: both standards' descriptions are written from the one list of
the slave's declared :class:`Var` s, so the FMI 2.0 and FMI 3.0 FMUs of a model cannot differ in
a variable, unit, causality, bound or dependency. FMI 3.0 adds the independent variable ``time``
(declared by the slave layer) and display units (:data:`~fmus.slaves.units.DISPLAY_UNITS`).
"""

from __future__ import annotations

import datetime
import uuid
from xml.etree.ElementTree import Element, SubElement

from .fmi import FMI_VERSION, TYPES
from .units import DISPLAY_UNITS, base_unit_exponents
from .variables import Var

__all__ = ["GENERATION_TOOL", "model_description", "token"]

GENERATION_TOOL = "iwm-cosim fmus/build.py (pythonfmu 0.7.0 runtime)"
GENERATION_TOOL_3 = "iwm-cosim fmus/build.py (pythonfmu3 0.3.4 runtime)"


def token(slave) -> str:
    """The guid (FMI 2.0) or instantiationToken (FMI 3.0): derived from the variable signature,
    so it changes exactly when the interface does."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "iwm-cosim/" + slave._signature())) + "}"


def model_description(slave) -> Element:
    """The modelDescription of ``slave`` (an :class:`~fmus.slaves.base.IwmSlave` whose variables
    are declared), for the standard its slave layer serves."""
    return _description_3(slave) if FMI_VERSION == "3.0" else _description_2(slave)


def _description_2(slave) -> Element:
    variables = list(slave.declared.values())
    root = _root(slave, fmiVersion="2.0", guid=token(slave), generationTool=GENERATION_TOOL)
    root.set("numberOfEventIndicators", "0")
    SubElement(
        root,
        "CoSimulation",
        dict(
            modelIdentifier=slave.modelName,
            needsExecutionTool="true",
            canHandleVariableCommunicationStepSize="true",
            canInterpolateInputs="false",
            canBeInstantiatedOnlyOncePerProcess="false",
            canNotUseMemoryManagementFunctions="true",
            canGetAndSetFMUstate="true",
            canSerializeFMUstate="true",
        ),
    )
    _units_categories_experiment(root, slave, variables, display=False)
    mv = SubElement(root, "ModelVariables")
    index = {}
    for i, v in enumerate(sorted(variables, key=lambda v: v.vr), start=1):
        index[v.name] = i
        attrs = dict(
            name=v.name,
            valueReference=str(v.vr),
            description=v.description,
            causality=v.causality,
            variability=v.variability,
        )
        initial = _initial(v)
        if initial:
            attrs["initial"] = initial
        sv = SubElement(mv, "ScalarVariable", attrs)
        tattrs = {}
        if v.unit is not None:
            tattrs["unit"] = v.unit
        if v.minimum is not None:
            tattrs["min"] = _format(v.kind, v.minimum)
        if v.maximum is not None:
            tattrs["max"] = _format(v.kind, v.maximum)
        if initial in ("exact", "approx") or v.causality == "input":
            tattrs["start"] = _format(v.kind, v.start)
        SubElement(sv, v.kind, tattrs)
    inputs = [v for v in variables if v.causality == "input"]
    params = [v for v in variables if v.causality == "parameter"]
    ms = SubElement(root, "ModelStructure")
    outputs = sorted((v for v in variables if v.causality == "output"), key=lambda v: v.vr)
    if outputs:
        node = SubElement(ms, "Outputs")
        for v in outputs:
            deps = _dependencies(v, inputs)
            SubElement(node, "Unknown", _unknown(index[v.name], [index[d] for d in deps]))
        init = [v for v in outputs if _initial(v) == "calculated"]
        if init:
            node = SubElement(ms, "InitialUnknowns")
            for v in init:
                deps = [index[d] for d in _dependencies(v, inputs)]
                deps += [index[p.name] for p in params]
                SubElement(node, "Unknown", _unknown(index[v.name], sorted(deps)))
    return root


def _description_3(slave) -> Element:
    """FMI 3.0: the same variables as :func:`_description_2`, each an element of its type (Float64,
    Int32, Boolean) with its attributes on it; ModelStructure refers by value reference."""
    variables = sorted(slave.declared.values(), key=lambda v: v.vr)
    root = _root(slave, fmiVersion="3.0", instantiationToken=token(slave), generationTool=GENERATION_TOOL_3)
    SubElement(
        root,
        "CoSimulation",
        dict(
            modelIdentifier=slave.modelName,
            needsExecutionTool="true",
            canBeInstantiatedOnlyOncePerProcess="false",
            canGetAndSetFMUState="true",
            canSerializeFMUState="true",
            canHandleVariableCommunicationStepSize="true",
            providesIntermediateUpdate="false",
            canReturnEarlyAfterIntermediateUpdate="false",
            hasEventMode="false",
        ),
    )
    _units_categories_experiment(root, slave, variables, display=True)
    mv = SubElement(root, "ModelVariables")
    for v in variables:
        attrs = dict(
            name=v.name,
            valueReference=str(v.vr),
            description=v.description,
            causality=v.causality,
            variability=v.variability,
        )
        initial = _initial(v)
        if initial:
            attrs["initial"] = initial
        if v.unit is not None:
            attrs["unit"] = v.unit
        if v.minimum is not None:
            attrs["min"] = _format(v.kind, v.minimum)
        if v.maximum is not None:
            attrs["max"] = _format(v.kind, v.maximum)
        if initial in ("exact", "approx") or v.causality == "input":
            attrs["start"] = _format(v.kind, v.start)
        SubElement(mv, TYPES[v.kind], attrs)
    inputs = [v for v in variables if v.causality == "input"]
    params = [v for v in variables if v.causality == "parameter"]
    by_name = {v.name: v.vr for v in variables}
    ms = SubElement(root, "ModelStructure")
    outputs = [v for v in variables if v.causality == "output"]
    for v in outputs:
        deps = [by_name[d] for d in _dependencies(v, inputs)]
        SubElement(ms, "Output", _unknown3(v.vr, deps))
    for v in outputs:
        if _initial(v) == "calculated":
            deps = [by_name[d] for d in _dependencies(v, inputs)] + [p.vr for p in params]
            SubElement(ms, "InitialUnknown", _unknown3(v.vr, sorted(deps)))
    return root


def _root(slave, **attrs) -> Element:
    """The ``fmiModelDescription`` element: ``attrs`` (the standard's own) and what both have."""
    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    common = dict(
        modelName=slave.modelName,
        description=slave.model_description,
        author=slave.author,
        version=slave.version,
        license=slave.license,
        generationDateAndTime=now,
        variableNamingConvention="structured",
    )
    return Element("fmiModelDescription", {**attrs, **common})


def _units_categories_experiment(root: Element, slave, variables: list[Var], *, display: bool) -> None:
    """UnitDefinitions (with the display units if ``display``), LogCategories, DefaultExperiment."""
    units = sorted({v.unit for v in variables if v.unit is not None})
    if units:
        defs = SubElement(root, "UnitDefinitions")
        for unit in units:
            u = SubElement(defs, "Unit", dict(name=unit))
            exps = base_unit_exponents(unit)
            SubElement(u, "BaseUnit", {k: str(e) for k, e in exps.items() if e})
            for name, factor, offset in DISPLAY_UNITS.get(unit, ()) if display else ():
                attrs = dict(name=name, factor=repr(float(factor)))
                if offset:
                    attrs["offset"] = repr(float(offset))
                SubElement(u, "DisplayUnit", attrs)
    cats = SubElement(root, "LogCategories")
    for name, text in slave.log_categories.items():
        SubElement(cats, "Category", dict(name=name, description=text))
    SubElement(
        root,
        "DefaultExperiment",
        dict(
            startTime=repr(float(slave.default_start)),
            stopTime=repr(float(slave.default_stop)),
            stepSize=repr(float(slave.default_step)),
        ),
    )


def _unknown3(vr: int, deps: list[int]) -> dict:
    attrs = {"valueReference": str(vr), "dependencies": " ".join(str(d) for d in deps)}
    if deps:
        attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
    return attrs


def _dependencies(var: Var, inputs: list[Var]) -> list[str]:
    if var.depends is None:
        return [i.name for i in inputs]
    known = {i.name for i in inputs}
    unknown = [d for d in var.depends if d not in known]
    if unknown:
        raise ValueError(f"output {var.name!r} depends on undeclared inputs {unknown}")
    return list(var.depends)


def _initial(v: Var) -> str | None:
    if v.causality == "parameter":
        return "exact"
    if v.causality == "output":
        return "calculated"
    if v.causality == "local":
        return "calculated"
    return None


def _format(kind: str, value) -> str:
    if kind == "Real":
        return repr(float(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return str(int(value))


def _unknown(index: int, deps: list[int]) -> dict:
    attrs = {"index": str(index), "dependencies": " ".join(str(d) for d in deps)}
    if deps:
        attrs["dependenciesKind"] = " ".join("dependent" for _ in deps)
    return attrs
