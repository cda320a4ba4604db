"""Writing SSP 1.0 documents: SSD systems and SSV parameter sets, deterministic byte for byte
(no timestamps), so generated files can be committed and checked for staleness.

Plain data in, bytes out; :mod:`orchestrator.study.sspgen` builds the project's files with these, the
tests build their fixture systems with them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lxml import etree

from orchestrator.core.ssp.read import NS, ORDER_ANNOTATION, OSP_ANNOTATION, PROVENANCE_ANNOTATION

__all__ = ["Conn", "Comp", "Binding", "ssd_xml", "ssv_xml", "format_value"]

_SSD, _SSC, _SSV, _OSP, _IWM = (f"{{{NS[k]}}}" for k in ("ssd", "ssc", "ssv", "osp", "iwm"))
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def format_value(kind: str, value) -> str:
    if kind == "Real":
        return repr(float(value))
    if kind == "Boolean":
        return "true" if value else "false"
    if kind == "Integer":
        return str(int(value))
    return str(value)


@dataclass
class Binding:
    """A parameter binding: an SSV ``source`` or inline ``parameters`` ``(name, type, value, unit)``."""

    source: str | None = None
    parameters: list[tuple] | None = None
    prefix: str = ""
    name: str = "inline"


@dataclass
class Comp:
    """A component: ``connectors`` are ``(name, kind, type, unit)``."""

    name: str
    source: str
    connectors: list[tuple] = field(default_factory=list)
    bindings: list[Binding] = field(default_factory=list)
    step_size_hint: float | None = None
    description: str | None = None


@dataclass
class Conn:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float | None = None
    offset: float | None = None


def _parameters(parent, params) -> None:
    ps = etree.SubElement(parent, _SSV + "Parameters")
    for name, kind, value, unit, *rest in params:
        p = etree.SubElement(ps, _SSV + "Parameter", name=name)
        if rest and rest[0]:
            p.set("description", rest[0])
        attrs = {"value": format_value(kind, value)}
        if unit and kind == "Real":
            attrs["unit"] = unit
        etree.SubElement(p, _SSV + kind, attrs)


def ssv_xml(
    name: str, parameters: list[tuple], *, description: str | None = None, units: dict | None = None
) -> bytes:
    """An SSV parameter set; ``parameters`` are ``(name, type, value, unit[, description])``."""
    root = etree.Element(
        _SSV + "ParameterSet", nsmap={"ssv": NS["ssv"], "ssc": NS["ssc"]}, version="1.0", name=name
    )
    if description:
        root.set("description", description)
    _parameters(root, parameters)
    if units:
        _units(root, _SSV, units)
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")


def _units(parent, ns: str, units: dict) -> None:
    us = etree.SubElement(parent, ns + "Units")
    for name in sorted(units):
        u = etree.SubElement(us, _SSC + "Unit", name=name)
        exps = units[name]
        etree.SubElement(u, _SSC + "BaseUnit", {k: str(exps[k]) for k in BASE_UNITS if exps.get(k)})


def _osp(parent):
    anns = etree.SubElement(parent, _SSD + "Annotations")
    ann = etree.SubElement(anns, _SSC + "Annotation", type=OSP_ANNOTATION)
    return ann


def _bindings(parent, bindings: list[Binding]) -> None:
    if not bindings:
        return
    pbs = etree.SubElement(parent, _SSD + "ParameterBindings")
    for b in bindings:
        attrs = {}
        if b.source is not None:
            attrs["source"] = b.source
        if b.prefix:
            attrs["prefix"] = b.prefix
        pb = etree.SubElement(pbs, _SSD + "ParameterBinding", attrs)
        if b.parameters is not None:
            pv = etree.SubElement(pb, _SSD + "ParameterValues")
            ps = etree.SubElement(pv, _SSV + "ParameterSet", version="1.0", name=b.name)
            _parameters(ps, b.parameters)


def ssd_xml(
    name: str,
    components: list[Comp],
    connections: list[Conn],
    *,
    system_name: str | None = None,
    description: str | None = None,
    system_bindings: list[Binding] = (),
    units: dict | None = None,
    start_time: float | None = None,
    stop_time: float | None = None,
    step_size: float | None = None,
    generation_tool: str | None = None,
    order: list[str] | None = None,
    provenance: dict | None = None,
) -> bytes:
    """An SSD with one system of FMU components (see :class:`Comp`, :class:`Conn`); ``units``
    maps unit names to base-unit exponents; ``step_size`` becomes an OSP FixedStepAlgorithm;
    ``order`` a system-level ExecutionOrder annotation (the Gauss-Seidel order); ``provenance``
    a Provenance annotation holding it as JSON (how an exported SSD was made)."""
    nsmap = {"ssd": NS["ssd"], "ssc": NS["ssc"], "ssv": NS["ssv"]}
    if order is not None or provenance is not None:
        nsmap["iwm"] = NS["iwm"]
    if step_size is not None or any(c.step_size_hint for c in components):
        nsmap["osp"] = NS["osp"]
    root = etree.Element(_SSD + "SystemStructureDescription", nsmap=nsmap, version="1.0", name=name)
    if description:
        root.set("description", description)
    if generation_tool:
        root.set("generationTool", generation_tool)
    system = etree.SubElement(root, _SSD + "System", name=system_name or name)
    _bindings(system, list(system_bindings))
    elements = etree.SubElement(system, _SSD + "Elements")
    for c in components:
        attrs = {"name": c.name, "type": "application/x-fmu-sharedlibrary", "source": c.source}
        if c.description:
            attrs["description"] = c.description
        el = etree.SubElement(elements, _SSD + "Component", attrs)
        if c.connectors:
            cs = etree.SubElement(el, _SSD + "Connectors")
            for cname, kind, ctype, unit in c.connectors:
                ce = etree.SubElement(cs, _SSD + "Connector", name=cname, kind=kind)
                etree.SubElement(ce, _SSC + (ctype or "Real"), {"unit": unit} if unit else {})
        _bindings(el, c.bindings)
        if c.step_size_hint is not None:
            ann = _osp(el)
            etree.SubElement(ann, _OSP + "StepSizeHint", value=repr(float(c.step_size_hint)))
    if connections:
        cs = etree.SubElement(system, _SSD + "Connections")
        for k in connections:
            ce = etree.SubElement(
                cs,
                _SSD + "Connection",
                startElement=k.start_element,
                startConnector=k.start_connector,
                endElement=k.end_element,
                endConnector=k.end_connector,
            )
            if k.factor is not None or k.offset is not None:
                attrs = {}
                if k.factor is not None:
                    attrs["factor"] = repr(float(k.factor))
                if k.offset is not None:
                    attrs["offset"] = repr(float(k.offset))
                etree.SubElement(ce, _SSC + "LinearTransformation", attrs)
    if order is not None or provenance is not None:
        anns = etree.SubElement(system, _SSD + "Annotations")
    if order is not None:
        ann = etree.SubElement(anns, _SSC + "Annotation", type=ORDER_ANNOTATION)
        seq = etree.SubElement(ann, _IWM + "ExecutionOrder")
        for name in order:
            etree.SubElement(seq, _IWM + "Component", name=name)
    if provenance is not None:
        from orchestrator.core.jsonio import dumps

        ann = etree.SubElement(anns, _SSC + "Annotation", type=PROVENANCE_ANNOTATION)
        etree.SubElement(ann, _IWM + "Provenance").text = dumps(provenance, indent=1)
    if units:
        _units(root, _SSD, units)
    if start_time is not None or stop_time is not None or step_size is not None:
        attrs = {}
        if start_time is not None:
            attrs["startTime"] = repr(float(start_time))
        if stop_time is not None:
            attrs["stopTime"] = repr(float(stop_time))
        exp = etree.SubElement(root, _SSD + "DefaultExperiment", attrs)
        if step_size is not None:
            ann = _osp(exp)
            alg = etree.SubElement(ann, _OSP + "Algorithm")
            etree.SubElement(alg, _OSP + "FixedStepAlgorithm", baseStepSize=repr(float(step_size)))
    return etree.tostring(root, pretty_print=True, xml_declaration=True, encoding="UTF-8")
