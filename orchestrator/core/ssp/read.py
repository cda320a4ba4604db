"""Reading and validating SSP 1.0: ``.ssp`` archives, unpacked folders and variant ``.ssd`` files.

fmpy's SSP reader (:mod:`fmpy.ssp.ssd`) does the schema validation (``validate_tree`` with the
SSP 1.0 XSDs it ships), the structure (``handle_system``) and the parameter sets (``read_ssv``).
What it does not do is written here:

- safe access: archive members and folder files are checked before anything reads them (no
  absolute or ``..`` paths, drive letters, backslashes, symbolic links, encrypted or oversized
  members, too many members); XML is parsed with entities, DTDs and network access off, and any
  ``DOCTYPE``/``ENTITY`` declaration is rejected;
- folders and variants: fmpy reads ``SystemStructure.ssd`` from a zip only; here any root-level
  ``NAME.ssd`` of an archive or folder is a variant;
- what ``handle_system`` skips: connector types and units, ``ssc:LinearTransformation`` on
  connections (fmpy looks for it in the wrong namespace), inline ``ssv:ParameterSet`` validation
  (the SSD schema takes it laxly), ``DefaultExperiment`` and the OSP step-size annotations
  (``osp:FixedStepAlgorithm baseStepSize`` on the experiment, ``osp:StepSizeHint value`` on a
  component);
- a clear error for what the orchestrator does not support (nested systems, system-level
  connections, parameter mappings, signal dictionaries, non-linear transformations).

Every error is an :class:`~orchestrator.core.errors.SspError` whose one-line message names the file
and the element or parameter.
"""

from __future__ import annotations

import io
import math
import zipfile
from dataclasses import dataclass, field
from pathlib import Path

from fmpy.ssp import ssd as fmpy_ssd
from lxml import etree

from orchestrator.core.archive import Archive, Limits, parse_xml
from orchestrator.core.errors import SspError

__all__ = [
    "Limits",
    "SspArchive",
    "Connector",
    "Parameter",
    "ParameterBinding",
    "Component",
    "Connection",
    "System",
    "open_ssp",
    "read_system",
    "read_parameter_set",
    "variants",
    "variant_names",
    "resolve_variant",
    "validate_ssp",
    "validate_document",
    "parse_xml",
]

NS = dict(
    fmpy_ssd.ns,
    osp="http://opensimulationplatform.com/SSP/OSPAnnotations",
    iwm="https://iwm-cosim.org/SSP/ExecutionOrder",
)
OSP_ANNOTATION = "com.opensimulationplatform"
# System-level annotation: the Gauss-Seidel order, <iwm:ExecutionOrder><iwm:Component name=.../>
ORDER_ANNOTATION = "org.iwm-cosim.ExecutionOrder"
# System-level annotation of an exported SSD: how it was made, <iwm:Provenance> holding a JSON object
PROVENANCE_ANNOTATION = "org.iwm-cosim.Provenance"
MAX_PROVENANCE_CHARS = 1 << 20
SCHEMAS = {"SSD": "SystemStructureDescription.xsd", "SSV": "SystemStructureParameterValues.xsd"}
ROOTS = {"SSD": f"{{{NS['ssd']}}}SystemStructureDescription", "SSV": f"{{{NS['ssv']}}}ParameterSet"}
DEFAULT_VARIANT = "SystemStructure"
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1  # an FMI 2.0 Integer is a C int


def validate_document(data: bytes, label: str) -> str:
    """Parse and validate one SSD or SSV document (kind from ``label``'s suffix); returns the kind."""
    kind = label.rsplit(".", 1)[-1].upper()
    if kind not in SCHEMAS:
        raise SspError(f"{label}: not an .ssd or .ssv file")
    _validate(parse_xml(data, label), kind, label)
    return kind


def _validate(element: etree._Element, kind: str, label: str) -> None:
    """Validate against the SSP 1.0 schema of ``kind`` ('SSD' or 'SSV') with fmpy's validator."""
    if element.tag != ROOTS[kind]:
        raise SspError(f"{label}: not an SSP 1.0 {kind} (root element {element.tag!r})")
    try:
        fmpy_ssd.validate_tree(element, SCHEMAS[kind])
    except Exception as exc:  # noqa: BLE001 - fmpy raises a bare Exception listing the schema errors
        lines = [ln for ln in str(exc).splitlines()[1:] if ln.strip()]
        first = lines[0] if lines else str(exc)
        more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
        raise SspError(f"{label}: not a valid SSP 1.0 {kind}: {first}{more}") from None


class SspArchive(Archive):
    """An SSP: a ``.ssp`` zip archive or an unpacked folder (:class:`~orchestrator.core.archive.Archive`)."""


# -- the system description ------------------------------------------------------------------------
@dataclass
class Connector:
    """A connector of a component: ``kind`` input/output/parameter/...; ``type`` Real/Integer/..."""

    name: str
    kind: str
    type: str | None = None
    unit: str | None = None


@dataclass
class Parameter:
    """One value of a parameter set: ``value`` is already converted to int/float/bool/str."""

    name: str
    type: str
    value: object
    unit: str | None = None


@dataclass
class ParameterBinding:
    """A parameter set bound to a component or the system; ``origin`` names it in errors."""

    origin: str
    parameters: list[Parameter]
    prefix: str = ""


@dataclass
class Component:
    name: str
    source: str  # member name of the FMU in the archive
    connectors: dict[str, Connector] = field(default_factory=dict)
    bindings: list[ParameterBinding] = field(default_factory=list)
    step_size_hint: float | None = None


@dataclass
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    factor: float = 1.0
    offset: float = 0.0

    @property
    def label(self) -> str:
        start, end = self.start_element or "(system)", self.end_element or "(system)"
        return f"{start}.{self.start_connector} -> {end}.{self.end_connector}"


@dataclass
class System:
    """One SSD variant, resolved against its archive. ``label`` names the SSD file in errors."""

    archive: SspArchive
    variant: str
    label: str
    name: str
    components: list[Component]
    connections: list[Connection]
    bindings: list[ParameterBinding]
    start_time: float | None = None
    stop_time: float | None = None
    step_size: float | None = None
    units: dict[str, dict[str, float]] = field(default_factory=dict)
    order: list[str] | None = None  # Gauss-Seidel order from the ExecutionOrder annotation
    provenance: dict | None = None  # how an exported SSD was made (its Provenance annotation)

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)


def open_ssp(path: str | Path, variant: str | None = None) -> tuple[SspArchive, str]:
    """The archive and variant for ``path``: a ``.ssp`` file, a folder, or a ``NAME.ssd`` file
    (whose folder is the archive and ``NAME`` the variant unless ``variant`` is given)."""
    p = Path(path)
    if p.suffix.lower() == ".ssd" and p.is_file():
        return SspArchive(p.parent), variant or p.stem
    return SspArchive(p), variant or DEFAULT_VARIANT


def variants(archive: SspArchive) -> list[str]:
    """The variant names: every root-level ``NAME.ssd``, ``SystemStructure`` first."""
    names = sorted(n[:-4] for n in archive.names() if "/" not in n and n.endswith(".ssd"))
    return sorted(names, key=lambda n: n != DEFAULT_VARIANT)


def variant_names(archive: SspArchive) -> dict[str, str]:
    """Each variant (``NAME`` of ``NAME.ssd``, as :func:`variants`) and the name its SSD gives
    itself (the ``SystemStructureDescription``'s ``name``; ``NAME`` when it has none). The
    default variant must be the file ``SystemStructure.ssd`` for other SSP tools; its own name
    can say what it is."""
    out = {}
    for v in variants(archive):
        member = f"{v}.ssd"
        own = parse_xml(archive.read(member), archive.label(member)).get("name")
        out[v] = own.strip() if own and own.strip() else v
    return out


def resolve_variant(archive: SspArchive, name: str) -> str:
    """The variant called ``name``: the file ``NAME.ssd``, else the one SSD whose own name is
    ``name`` (case-insensitively). Raises :class:`SspError` listing the variants."""
    if f"{name}.ssd" in archive:
        return name
    names = variant_names(archive)
    hits = [v for v, own in names.items() if own.lower() == name.lower() or v.lower() == name.lower()]
    if len(hits) == 1:
        return hits[0]
    owns = list(names.values())
    listed = ", ".join(  # an own name shown where it selects the variant: its own, and unique
        f"{v} ({own})" if own != v and owns.count(own) == 1 and own not in names else v
        for v, own in names.items()
    )
    raise SspError(f"{archive.path}: no variant {name!r} ({name}.ssd); variants: {listed or 'none'}")


def _convert(kind: str, raw: str, label: str, name: str):
    try:
        if kind == "Real":
            value = float(raw)
            if value != value or value in (float("inf"), float("-inf")):
                raise ValueError("not finite")
            return value
        if kind == "Integer":
            value = int(raw)
            if not INT32_MIN <= value <= INT32_MAX:
                raise SspError(
                    f"{label}: parameter {name!r}: Integer value {raw!r} is outside the 32-bit range "
                    f"of an FMI 2.0 Integer ({INT32_MIN}..{INT32_MAX})"
                )
            return value
        if kind == "Boolean":
            return raw.strip() in ("true", "1")
        if kind in ("String", "Enumeration"):
            return raw
    except ValueError:
        raise SspError(f"{label}: parameter {name!r}: {kind} value {raw!r} is not allowed") from None
    raise SspError(f"{label}: parameter {name!r}: type {kind} is not supported")


def _parameters(parameter_set, label: str) -> list[Parameter]:
    out, seen = [], set()
    for p in parameter_set.parameters:
        if p.type is None:
            raise SspError(f"{label}: parameter {p.name!r} has no value")
        if p.name in seen:
            raise SspError(f"{label}: parameter {p.name!r} is given twice")
        seen.add(p.name)
        out.append(Parameter(p.name, p.type, _convert(p.type, p.value, label, p.name), p.unit))
    return out


def read_parameter_set(archive: SspArchive, name: str) -> ParameterBinding:
    """Read and validate the SSV member ``name`` (with fmpy's ``read_ssv``)."""
    label = archive.label(name)
    root = parse_xml(archive.read(name), label)
    _validate(root, "SSV", label)
    return ParameterBinding(label, _parameters(fmpy_ssd._get_parameter_set(root), label))


def _osp_annotations(element, path: str):
    for a in element.findall(f"{path}/ssc:Annotation", NS):
        if a.get("type") == OSP_ANNOTATION:
            yield a


def _number_attr(el, attr: str, label: str, what: str, default: float | None = None) -> float | None:
    """A finite number from attribute ``attr`` of ``el`` (``default`` when absent). The schemas
    type these attributes xs:double, which admits NaN and INF: refused here, naming the element."""
    raw = el.get(attr)
    if raw is None:
        return default
    try:
        value = float(raw)
    except ValueError:
        raise SspError(f"{label}: {what}: {attr}={raw!r} is not a number") from None
    if not math.isfinite(value):
        raise SspError(f"{label}: {what}: {attr}={raw!r} must be a finite number")
    return value


def _float_attr(el, attr: str, label: str, what: str) -> float:
    try:
        value = float(el.get(attr))
    except (TypeError, ValueError):
        raise SspError(f"{label}: {what}: {attr}={el.get(attr)!r} is not a number") from None
    if not value > 0 or value == float("inf"):
        raise SspError(f"{label}: {what}: {attr}={value!r} must be a positive finite number")
    return value


def read_system(path: str | Path | SspArchive, variant: str | None = None) -> System:
    """Read, validate and resolve one SSD variant of an SSP archive, folder or ``.ssd`` file.

    Args:
        path: ``.ssp`` file, unpacked folder, ``NAME.ssd`` file, or an open :class:`SspArchive`.
        variant: ``NAME`` selects ``NAME.ssd`` at the archive's root (default ``SystemStructure``,
            or the ``.ssd`` file's own name).
    """
    if isinstance(path, SspArchive):
        archive, variant = path, variant or DEFAULT_VARIANT
    else:
        archive, variant = open_ssp(path, variant)
    variant = resolve_variant(archive, variant)
    ssd_name = f"{variant}.ssd"
    label = archive.label(ssd_name)
    root = parse_xml(archive.read(ssd_name), label)
    _validate(root, "SSD", label)
    system_el = root.find("ssd:System", NS)
    _reject_unsupported(system_el, label)

    # Referenced SSVs are checked here, then handed to fmpy's reader through an in-memory archive
    # that holds only checked XML under normalised names.
    ssv_members: dict[str, bytes] = {}
    for b in system_el.iter(f"{{{NS['ssd']}}}ParameterBinding"):
        owner = b.getparent().getparent()
        where = f"binding of {owner.get('name')!r}"
        if b.get("type", "application/x-ssp-parameter-set") != "application/x-ssp-parameter-set":
            raise SspError(f"{label}: {where}: parameter source type {b.get('type')!r} is not supported")
        if b.get("sourceBase", "SSD") != "SSD":
            raise SspError(f"{label}: {where}: sourceBase={b.get('sourceBase')!r} is not supported")
        inline = b.findall("ssd:ParameterValues/ssv:ParameterSet", NS)
        for ps in inline:
            _validate(ps, "SSV", f"{label} ({where}, inline ParameterSet)")
        if b.get("source") is not None:
            member = archive.resolve(b.get("source"), label, f"{where}: parameter source")
            ssv_root = parse_xml(archive.read(member), archive.label(member))
            _validate(ssv_root, "SSV", archive.label(member))
            ssv_members[member] = etree.tostring(ssv_root)
            b.set("source", member)
        elif not inline:
            raise SspError(f"{label}: {where}: a ParameterBinding needs a source or inline ParameterValues")
    memzip = io.BytesIO()
    with zipfile.ZipFile(memzip, "w") as zf:
        for name, data in ssv_members.items():
            zf.writestr(name, data)
    parsed = fmpy_ssd.handle_system(system_el, filename=memzip)

    components = []
    seen = set()
    comp_els = system_el.findall("ssd:Elements/ssd:Component", NS)
    for comp_el, comp in zip(comp_els, (e for e in parsed.elements), strict=True):
        what = f"component {comp.name!r}"
        if comp.name in seen:
            raise SspError(f"{label}: {what} is defined twice")
        seen.add(comp.name)
        ctype = comp_el.get("type")
        if ctype not in (None, "application/x-fmu-sharedlibrary"):
            raise SspError(f"{label}: {what}: type {ctype!r} is not supported (FMUs only)")
        source = archive.resolve(comp.source, label, f"{what}: source")
        if not source.lower().endswith(".fmu"):
            raise SspError(f"{label}: {what}: source {comp.source!r} is not an FMU")
        connectors = {}
        for c_el in comp_el.findall("ssd:Connectors/ssd:Connector", NS):
            name = c_el.get("name")
            if name in connectors:
                raise SspError(f"{label}: {what}: connector {name!r} is declared twice")
            ctype_el = next((ch for ch in c_el if etree.QName(ch).namespace == NS["ssc"]), None)
            ctyp = etree.QName(ctype_el).localname if ctype_el is not None else None
            unit = ctype_el.get("unit") if ctype_el is not None else None
            connectors[name] = Connector(name, c_el.get("kind"), ctyp, unit)
        hint = None
        for a in _osp_annotations(comp_el, "ssd:Annotations"):
            h = a.find("osp:StepSizeHint", NS)
            if h is not None:
                hint = _float_attr(h, "value", label, f"{what}: osp:StepSizeHint")
        bindings = _bindings(comp_el, comp, archive, label)
        components.append(Component(comp.name, source, connectors, bindings, hint))

    connections = []
    conn_els = system_el.findall("ssd:Connections/ssd:Connection", NS)
    for c_el in conn_els:
        conn = Connection(
            c_el.get("startElement"),
            c_el.get("startConnector"),
            c_el.get("endElement"),
            c_el.get("endConnector"),
        )
        if conn.start_element is None or conn.end_element is None:
            raise SspError(f"{label}: connection {conn.label}: system-level connectors are not supported")
        lt = c_el.find("ssc:LinearTransformation", NS)
        if lt is not None:
            what = f"connection {conn.label}: ssc:LinearTransformation"
            conn.factor = _number_attr(lt, "factor", label, what, 1.0)
            conn.offset = _number_attr(lt, "offset", label, what, 0.0)
        for other in ("BooleanMappingTransformation", "IntegerMappingTransformation"):
            if c_el.find(f"ssc:{other}", NS) is not None:
                raise SspError(f"{label}: connection {conn.label}: ssc:{other} is not supported")
        if c_el.find("ssc:EnumerationMappingTransformation", NS) is not None:
            raise SspError(f"{label}: connection {conn.label}: enumeration mappings are not supported")
        connections.append(conn)

    system = System(
        archive=archive,
        variant=variant,
        label=label,
        name=root.get("name"),
        components=components,
        connections=connections,
        bindings=_bindings(system_el, parsed, archive, label),
    )
    for a in system_el.findall("ssd:Annotations/ssc:Annotation", NS):
        if a.get("type") == ORDER_ANNOTATION:
            names = [c.get("name") for c in a.findall("iwm:ExecutionOrder/iwm:Component", NS)]
            if sorted(map(str, names)) != sorted(c.name for c in components):
                raise SspError(
                    f"{label}: {ORDER_ANNOTATION} annotation lists {names}, not each component once"
                )
            system.order = names
        elif a.get("type") == PROVENANCE_ANNOTATION:
            system.provenance = _provenance(a, label)
    exp = root.find("ssd:DefaultExperiment", NS)
    if exp is not None:
        system.start_time = _number_attr(exp, "startTime", label, "DefaultExperiment")
        system.stop_time = _number_attr(exp, "stopTime", label, "DefaultExperiment")
        if system.stop_time is not None and not system.stop_time > (system.start_time or 0.0):
            raise SspError(
                f"{label}: DefaultExperiment: stopTime={exp.get('stopTime')!r} must be after "
                f"startTime={exp.get('startTime', '0')!r}"
            )
        for a in _osp_annotations(exp, "ssd:Annotations"):
            fs = a.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
            if fs is not None:
                system.step_size = _float_attr(fs, "baseStepSize", label, "osp:FixedStepAlgorithm")
    for u in root.findall("ssd:Units/ssc:Unit", NS):
        bu = u.find("ssc:BaseUnit", NS)
        what = f"unit {u.get('name')!r}: ssc:BaseUnit"
        for attr in bu.attrib if bu is not None else {}:
            _number_attr(bu, attr, label, what)
        system.units[u.get("name")] = dict(bu.attrib) if bu is not None else {}
    return system


def _provenance(annotation, label: str) -> dict:
    """The JSON object of a Provenance annotation (an error naming the SSD if it is not one)."""
    import json

    el = annotation.find("iwm:Provenance", NS)
    text = (el.text or "") if el is not None else ""
    if len(text) > MAX_PROVENANCE_CHARS:
        raise SspError(f"{label}: {PROVENANCE_ANNOTATION} annotation: over {MAX_PROVENANCE_CHARS} characters")
    try:
        value = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise SspError(f"{label}: {PROVENANCE_ANNOTATION} annotation: not a JSON object ({exc})") from None
    if not isinstance(value, dict):
        raise SspError(f"{label}: {PROVENANCE_ANNOTATION} annotation: not a JSON object")
    return value


def _reject_unsupported(system_el, label: str) -> None:
    if system_el.find("ssd:Elements/ssd:System", NS) is not None:
        raise SspError(f"{label}: nested systems are not supported")
    if system_el.find("ssd:Elements/ssd:SignalDictionaryReference", NS) is not None:
        raise SspError(f"{label}: signal dictionary references are not supported")
    if system_el.find("ssd:SignalDictionaries", NS) is not None:
        raise SspError(f"{label}: signal dictionaries are not supported")
    if next(system_el.iter(f"{{{NS['ssd']}}}ParameterMapping"), None) is not None:
        raise SspError(f"{label}: parameter mappings (ssd:ParameterMapping) are not supported")


def _bindings(element_el, parsed, archive: SspArchive, label: str) -> list[ParameterBinding]:
    """The bindings of one element in document order, each a list of typed parameters."""
    out = []
    binding_els = element_el.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS)
    for b_el, b in zip(binding_els, parsed.parameterBindings, strict=True):
        origin = archive.label(b.source) if b.source else f"{label} (inline parameters of {parsed.name!r})"
        params = []
        for ps in b.parameterValues:
            params += _parameters(ps, origin)
        out.append(ParameterBinding(origin, params, b_el.get("prefix", "")))
    return out


def validate_ssp(path: str | Path) -> list[str]:
    """Validate every ``.ssd`` and ``.ssv`` of an SSP archive or folder against the SSP 1.0
    schemas, and resolve every variant. Returns the checked files; raises :class:`SspError`."""
    archive, _ = open_ssp(path)
    checked = []
    with archive:
        for name in archive.names():
            if name.rsplit(".", 1)[-1].upper() in SCHEMAS:
                validate_document(archive.read(name), archive.label(name))
                checked.append(archive.label(name))
        for v in variants(archive):
            read_system(archive, v)
    if not any(c.endswith(".ssd") for c in checked):
        raise SspError(f"{path}: no .ssd file at the root")
    return checked
