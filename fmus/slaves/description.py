"""The complete FMI 2.0 co-simulation ``modelDescription.xml`` of a slave.

pythonfmu 0.7.0 writes no units, no ``ModelStructure/InitialUnknowns`` and no output
dependencies, so :meth:`fmus.slaves.base.IwmSlave.to_xml` (called by pythonfmu at build time)
returns :func:`model_description` instead, built from the slave's declared :class:`Var` s.
"""

from __future__ import annotations

import datetime
import uuid
from xml.etree.ElementTree import Element, SubElement

from .units import base_unit_exponents
from .variables import Var

__all__ = ["GENERATION_TOOL", "model_description"]

GENERATION_TOOL = "iwm-cosim fmus/build.py (pythonfmu 0.7.0 runtime)"


def model_description(slave) -> Element:
    """The modelDescription of ``slave`` (an :class:`~fmus.slaves.base.IwmSlave` whose variables
    are declared); the guid is derived from its variable signature, so it changes exactly when
    the interface does."""
    variables = list(slave.declared.values())
    now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
    root = Element(
        "fmiModelDescription",
        dict(
            fmiVersion="2.0",
            modelName=slave.modelName,
            guid="{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "iwm-cosim/" + slave._signature())) + "}",
            description=slave.model_description,
            author=slave.author,
            version=slave.version,
            license=slave.license,
            generationTool=GENERATION_TOOL,
            generationDateAndTime=now,
            variableNamingConvention="structured",
            numberOfEventIndicators="0",
        ),
    )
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
    units = sorted({v.unit for v in variables if v.unit is not None})
    if units:
        defs = SubElement(root, "UnitDefinitions")
        for unit in units:
            u = SubElement(defs, "Unit", dict(name=unit))
            exps = base_unit_exponents(unit)
            SubElement(u, "BaseUnit", {k: str(e) for k, e in exps.items() if e})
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
