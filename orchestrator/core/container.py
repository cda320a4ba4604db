"""The whole coupled system as one FMI 2.0 co-simulation FMU, built with fmu-manipulation-toolbox.

:func:`build_container` reads an SSP variant with the orchestrator's own set-up
(:func:`orchestrator.core.simulation.prepared`: the SSD's parameter bindings, the scenario,
``--set`` overrides), and gives fmu-manipulation-toolbox's :class:`FMUContainer` one embedded FMU per
component (named after it), every connection of the SSD as a link, the resolved parameter values
as start values (the container sets them on its embedded FMUs before initialization), the SSD's
macro step as its internal step and the scenario's duration as its default stop time.

The container exposes, as outputs named ``<component>.<variable>`` like the orchestrator's
recordings, what its caller chooses (default every output; the paper's system FMU,
:mod:`orchestrator.study.system_fmu`, chooses its own). It has no inputs. The toolbox writes no
units and names its internal link variables ``<component>.<output>`` too, which would clash with
the exposed outputs; so its
``modelDescription.xml`` is then completed: link variables renamed ``link.<component>.<output>``,
every Real given the unit its embedded FMU declares, with those ``UnitDefinitions``.

Scheduling (fmu-manipulation-toolbox 2.0, not sequential): at every internal step the container
sets the inputs of all embedded FMUs from the outputs at the step's start, steps them all, then
reads all outputs: a Jacobi master, as ``iwm-cosim run --algorithm jacobi``.
"""

from __future__ import annotations

import hashlib
import logging
import shutil
import tempfile
import uuid
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from orchestrator.core.errors import UserError
from orchestrator.core.files import atomic_path, out_dir, utf8_path
from orchestrator.core.simulation import RunSpec, prepared

__all__ = ["ContainerInfo", "all_outputs", "build_container"]

LINK_PREFIX = "link."  # the toolbox's link variables, renamed away from the exposed outputs


@dataclass
class ContainerInfo:
    """What :func:`build_container` built: the FMU's path, the variant and scenario, the step
    (s) and default stop time (s), the exposed outputs (``comp.var`` -> unit, ``None`` if the
    embedded FMU declares none) and the start values (``comp.var`` -> value) it applies."""

    path: Path
    variant: str
    scenario: str | None
    step_size: float
    stop_time: float
    outputs: dict[str, str | None] = field(default_factory=dict)
    start_values: dict[str, object] = field(default_factory=dict)
    links: int = 0

    def summary(self) -> dict:
        return {
            "fmu": str(self.path),
            "variant": self.variant,
            "scenario": self.scenario,
            "step_size": self.step_size,
            "stop_time": self.stop_time,
            "outputs": len(self.outputs),
            "links": self.links,
            "start_values": len(self.start_values),
        }


def all_outputs(component: str, model_variables) -> list[str]:
    """Every output of every component: what the container exposes unless told otherwise."""
    return [v.name for v in model_variables if v.causality == "output"]


def _start_text(value) -> str | bool:
    """A start value as fmu-manipulation-toolbox takes it: a bool, or text; Reals in their
    shortest round-trip form, so the container applies exactly the orchestrator's value."""
    if isinstance(value, bool):
        return value
    if isinstance(value, float):
        return repr(value)
    return str(value)


def build_container(
    spec: RunSpec,
    *,
    out: str | Path,
    name: str = "System",
    exposed: Callable[[str, list], list[str]] = all_outputs,
) -> ContainerInfo:
    """Build the container FMU of the run ``spec`` (its variant, scenario, overrides, step and
    stop time) at ``out`` (a ``.fmu`` path).

    Args:
        spec: the run; ``step_size`` is the internal step (default the SSD's), ``stop_time`` the
            FMU's default stop time (default the scenario's duration, else the SSD's).
        out: the FMU to write (its folder is created).
        name: the FMU's ``modelIdentifier``.
        exposed: ``exposed(component, model_variables)``, the variables of a component the
            container exposes as outputs ``<component>.<variable>`` (default every output).

    Raises:
        UserError: bad input, or a system the container cannot represent (a connection with a
            ``LinearTransformation``), named in the message.
    """
    try:
        from fmu_manipulation_toolbox.container import FMUContainer, FMUContainerError
    except ImportError:
        raise UserError(
            "the container needs fmu-manipulation-toolbox: pip install 'iwm-cosim[test]' "
            "(or pip install fmu-manipulation-toolbox)"
        ) from None

    out = utf8_path(out, "--out")
    if out.suffix.lower() != ".fmu":
        raise UserError(f"--out {out}: the container is an FMU; give a path ending in .fmu")
    out_dir(out.parent)  # an unwritable folder is refused before anything is built
    with (
        prepared(spec) as prep,
        tempfile.TemporaryDirectory(prefix="iwm_container_") as tmp,
    ):
        ex = prep.execution
        work = Path(tmp)
        sources: dict[str, Path] = {}  # one copy of each FMU file, shared by its instances
        for comp in prep.system.components:
            if comp.source not in sources:
                sources[comp.source] = shutil.copy(ex.fmus[comp.name].path, work / Path(comp.source).name)
        info = ContainerInfo(
            path=out,
            variant=prep.variant,
            scenario=spec.scenario,
            step_size=ex.step_size,
            stop_time=prep.stop_time,
        )
        origin: dict[str, tuple[str, str]] = {}  # container variable -> (component, variable)
        try:
            container = FMUContainer(name, work, fmi_version=2)
            for comp in prep.system.components:
                container.get_fmu(sources[comp.source].name, name=f"{comp.name}.fmu")
            for conn, a, ac, b, bc in ex.connections:
                if conn.factor != 1.0 or conn.offset != 0.0:
                    raise UserError(
                        f"{prep.system.label}: connection {conn.label} has a LinearTransformation, "
                        "which fmu-manipulation-toolbox's links cannot apply"
                    )
                container.add_link(f"{a}.fmu", ac, f"{b}.fmu", bc)
            for link in container.links.values():
                comp, var = Path(link.cport_from.fmu.name).stem, link.cport_from.port.name
                link.name = f"{LINK_PREFIX}{comp}.{var}"
                origin[link.name] = (comp, var)
            for comp in prep.system.components:
                for var in exposed(comp.name, ex.fmus[comp.name].md.modelVariables):
                    name = f"{comp.name}.{var}"
                    container.add_output(f"{comp.name}.fmu", var, name)
                    origin[name] = (comp.name, var)
                    info.outputs[name] = ex.fmus[comp.name].variables[var].unit
            for comp in prep.system.components:
                for var, value in ex.bound_values(comp.name).items():
                    container.add_start_value(f"{comp.name}.fmu", var, _start_text(value))
                    info.start_values[f"{comp.name}.{var}"] = value
            container.start_time = ex.start_time
            container.stop_time = prep.stop_time
            info.links = sum(len(link.cport_to_list) for link in container.links.values())
            with _quiet_toolbox():
                container.make_fmu(out.name, step_size=ex.step_size)
        except FMUContainerError as exc:
            raise UserError(f"fmu-manipulation-toolbox: {exc.reason}") from None
        members = _complete(work / out.name, origin, ex.fmus, prep, info)
        try:  # whole or not at all: a full disk leaves no truncated FMU at --out
            out.parent.mkdir(parents=True, exist_ok=True)
            with atomic_path(out) as tmp, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as zf:
                for name, data in members.items():
                    zf.writestr(name, data)
        except OSError as exc:
            raise UserError(f"--out {out}: cannot write the FMU: {exc.strerror or exc}") from None
    return info


class _quiet_toolbox(logging.Filter):
    """While the toolbox builds, drop its "... is not connected" lines: every output the SSD
    leaves unconnected (the drives' diagnostics, most of the controller's) and every input it
    leaves at its start value (the Passive variant's ``vehicle.f_act_<c>``) is so by design."""

    def filter(self, record: logging.LogRecord) -> bool:
        return "is not connected" not in record.getMessage()

    def __enter__(self):
        logging.getLogger("fmu_manipulation_toolbox").addFilter(self)

    def __exit__(self, *exc):
        logging.getLogger("fmu_manipulation_toolbox").removeFilter(self)


def _complete(
    fmu: Path, origin: dict[str, tuple[str, str]], fmus: dict, prep, info: ContainerInfo
) -> dict[str, bytes]:
    """The members of the toolbox's FMU ``fmu`` (name -> bytes) with its ``modelDescription.xml``
    completed: units from the embedded FMUs (and their ``UnitDefinitions``), a description saying
    what the container is."""
    with zipfile.ZipFile(fmu) as zf:
        members = {i.filename: zf.read(i) for i in zf.infolist()}
    root = etree.fromstring(members["modelDescription.xml"], etree.XMLParser(remove_blank_text=True))
    used: set[str] = set()
    for sv in root.iter("ScalarVariable"):
        if sv.get("name") == "time" and not sv.get("description"):
            sv.set("description", "Simulation time")
        src = origin.get(sv.get("name"))
        real = sv.find("Real")
        if src is None or real is None:
            continue
        var = fmus[src[0]].variables[src[1]]
        if var.unit:
            real.set("unit", var.unit)
            used.add(var.unit)
    xmls = {f.unzipdir / "modelDescription.xml" for f in fmus.values()}
    definitions = _unit_definitions(sorted(xmls), used)
    if definitions is not None:
        root.find("CoSimulation").addnext(definitions)
    # the toolbox writes a random guid and the user's name: a guid from the content instead, so
    # the same system gives the same FMU identity
    root.set("author", "iwm-cosim")
    digest = hashlib.sha256(members["resources/container.txt"])
    for sv in root.iter("ScalarVariable"):
        digest.update(etree.tostring(sv))
    root.set("guid", "{" + str(uuid.uuid5(uuid.NAMESPACE_URL, "iwm-cosim:" + digest.hexdigest())) + "}")
    what = f"variant {info.variant}" + (f", scenario {info.scenario}" if info.scenario else "")
    root.set(
        "description",
        f"iwm-cosim: the coupled in-wheel-motor EV system ({what}) as one FMU: "
        f"{', '.join(c.name for c in prep.system.components)}",
    )
    members["modelDescription.xml"] = etree.tostring(
        root, xml_declaration=True, encoding="UTF-8", pretty_print=True
    )
    return members


def _unit_definitions(xmls: list[Path], used: set[str]):
    """A ``UnitDefinitions`` element with each used unit as the embedded FMUs define it (copied
    from the first FMU that defines it), or ``None``."""
    units = {}
    for xml in xmls:
        tree = etree.parse(str(xml), etree.XMLParser(remove_blank_text=True))
        for unit in tree.getroot().iterfind("UnitDefinitions/Unit"):
            if unit.get("name") in used:
                units.setdefault(unit.get("name"), unit)
    if not units:
        return None
    elem = etree.Element("UnitDefinitions")
    for name in sorted(units):
        elem.append(units[name])
    return elem
