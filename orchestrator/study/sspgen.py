"""Generate the project's SSP sources in ``ssp/`` from the FMUs' modelDescriptions and the
wiring rules of docs/design.md §4 (``python -m orchestrator.study.sspgen [--fmus build/fmus] [--out ssp]``).

What it writes (deterministic bytes, so the committed files can be checked for staleness):

- ``SystemStructure.ssd`` (DMPC), ``Pid.ssd``, ``Passive.ssd``: components ``vehicle``,
  ``uef_fl..uef_rr``, ``drive_fl..drive_rr`` (four instances of one FMU file each) and, except
  in ``Passive``, ``controller``; every input and output declared as a typed connector with its
  unit; SSD ``Units`` with base-unit exponents; a ``DefaultExperiment`` (start 0, stop = the
  vehicle's default scenario duration) with an OSP ``FixedStepAlgorithm`` step. The variants
  differ only in the controller component's ``source`` (Passive: no controller component and no
  controller connections). A variant whose FMU is missing is skipped (and said so).
- ``resources/parameters/<Model>.ssv``: every parameter of each FMU with its default (the FMUs
  implement Tables A1–A3 as their start values), bound at component level; the vehicle's
  scenario parameters are left to the scenario sets. One value differs from its FMU's default,
  because the SSD wires what it needs (:data:`SYSTEM_SETTINGS`): the vehicle's
  ``uef_linearisation = 1``.
- ``resources/scenarios/<name>.ssv``: the paper's 13 scenarios
  (:data:`fmus.models.scenario.PAPER_SCENARIOS` via ``scenario_to_parameters``), applied to
  ``vehicle`` by the orchestrator (``iwm-cosim export`` bakes one into an archive for other
  tools). Nothing needs system-level connectors, so other SSP tools run the SSDs as they are
  (with the vehicle's default scenario).

Wiring, per corner ``c``: ``vehicle.ecc_c -> uef_c.ecc``; ``drive_c.{i_a,i_b,i_c,theta_e} ->
uef_c``; ``uef_c.{force,stiffness,ecc_eval} -> vehicle.{f_uef_c,k_uef_c,ecc_uef_c}``; ``uef_c.force ->
controller.f_uef_c``; ``drive_c.torque -> vehicle.torque_c``; ``vehicle.{v_ref,vx,omega_c} ->
drive_c.{v_ref,vx,omega}``; every other controller input from the vehicle output of the same
name; ``controller.f_act_c -> vehicle.f_act_c``. In ``Passive`` the vehicle's ``f_act_c`` are
no connectors but an inline binding of 0 (``passive_tie_off``): every declared input is fed.
A name the FMUs do not have is an error: the generator never writes a dangling connection.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

from fmus.models.corners import CORNER_NAMES, CORNERS
from orchestrator.core.ssp.write import BASE_UNITS, Binding, Comp, Conn, ssd_xml, ssv_xml

__all__ = ["CORNERS", "VARIANTS", "generate", "write", "main"]

ROOT = Path(__file__).resolve().parents[2]
VEHICLE, UEF, DRIVE = "VehicleRoad", "PmsmUef", "DpccDrive"
#: variant -> controller FMU (None: passive)
VARIANTS = {"SystemStructure": "DmpcController", "Pid": "PidController", "Passive": None}
# the name each SSD gives itself: the default variant's file must be SystemStructure.ssd (what
# SSP tools load), its own name says what it is, and either selects it
SSD_NAMES = {"SystemStructure": "Dmpc"}
DESCRIPTIONS = {
    "SystemStructure": "In-wheel-motor EV with the distributed MPC active suspension",
    "Pid": "In-wheel-motor EV with the PID active suspension",
    "Passive": "In-wheel-motor EV with the passive suspension (no controller)",
}
TOOL = "iwm-cosim orchestrator/study/sspgen.py"
#: parameters the SSP sets off their FMU's default, because the SSD's wiring provides for them:
#: the vehicle linearises the UEF about the ecc_eval the UEF reports (exact in any master)
SYSTEM_SETTINGS = {VEHICLE: {"uef_linearisation": 1}}
TIE_OFF = "passive_tie_off"  # the Passive variant's inline binding of the vehicle's f_act_<c> = 0


class GenerationError(Exception):
    pass


@dataclass
class _Fmu:
    model: str
    md: object

    @property
    def variables(self):
        return {v.name: v for v in self.md.modelVariables}

    def names(self, causality: str) -> list[str]:
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def connectors(self) -> list[tuple]:
        return [
            (v.name, v.causality, v.type, v.unit)
            for v in self.md.modelVariables
            if v.causality in ("input", "output") and v.type == "Real"
        ]

    def require(self, name: str, causality: str) -> str:
        v = self.variables.get(name)
        if v is None or v.causality != causality:
            raise GenerationError(
                f"{self.model}.fmu has no {causality} {name!r} (the wiring of docs/design.md §4 needs it)"
            )
        return name


def _load(fmus: Path) -> dict[str, _Fmu]:
    from fmpy import read_model_description

    out = {}
    for model in (VEHICLE, UEF, DRIVE, *(m for m in VARIANTS.values() if m)):
        path = fmus / f"{model}.fmu"
        if path.exists():
            out[model] = _Fmu(model, read_model_description(str(path)))
    return out


def _scenario_keys() -> list[str]:
    from fmus.models.scenario import PAPER_SCENARIOS, scenario_to_parameters

    return list(scenario_to_parameters(next(iter(PAPER_SCENARIOS.values()))))


def _value(v):
    """A modelDescription start value as its Python type."""
    if v.type == "Real":
        return float(v.start)
    if v.type in ("Integer", "Enumeration"):
        return int(v.start)
    if v.type == "Boolean":
        return str(v.start).strip().lower() in ("true", "1")
    return str(v.start)


def _units(fmus: list[_Fmu], names: set[str]) -> dict[str, dict[str, int]]:
    out = {}
    for f in fmus:
        for u in f.md.unitDefinitions:
            if u.name in names and u.baseUnit is not None:
                out[u.name] = {k: int(getattr(u.baseUnit, k)) for k in BASE_UNITS if getattr(u.baseUnit, k)}
    missing = names - set(out)
    if missing:
        raise GenerationError(f"units without a definition in the FMUs: {sorted(missing)}")
    return out


def _parameter_set(f: _Fmu, exclude: set[str]) -> bytes:
    settings = SYSTEM_SETTINGS.get(f.model, {})
    for name in settings:
        f.require(name, "parameter")
    params = [
        (v.name, v.type, settings.get(v.name, _value(v)), v.unit, v.description)
        for v in f.md.modelVariables
        if v.causality == "parameter" and v.start is not None and v.name not in exclude
    ]
    units = _units([f], {p[3] for p in params if p[3]})
    return ssv_xml(
        f.model,
        params,
        description=f"Default parameters of {f.model} ({f.md.description})",
        units=units,
    )


def _tie_off(veh: _Fmu) -> list[tuple]:
    """Without a controller, the vehicle's ``f_act_<c>`` inputs are not connectors of the SSD
    (a declared input nothing feeds breaks other tools: fmpy 0.3.32's ``simulate_ssp`` feeds it
    another connector's value) and are bound to an explicit 0 instead."""
    return [(n, "Real", 0.0, veh.variables[n].unit) for n in veh.names("input") if n.startswith("f_act_")]


def _components(fmus: dict[str, _Fmu], controller: str | None) -> list[Comp]:
    def comp(name, model, description, drop=(), extra=()):
        f = fmus[model]
        return Comp(
            name,
            f"resources/{model}.fmu",
            [c for c in f.connectors() if c[0] not in drop],
            [Binding(source=f"resources/parameters/{model}.ssv"), *extra],
            description=description,
        )

    veh = fmus[VEHICLE]
    tie = [] if controller else _tie_off(veh)
    comps = [
        comp(
            "vehicle",
            VEHICLE,
            "Vehicle, tyres, road and driving scenario",
            drop={t[0] for t in tie},
            extra=[Binding(parameters=tie, name=TIE_OFF)] if tie else [],
        )
    ]
    comps += [comp(f"uef_{c}", UEF, f"Air-gap field and UEF of the {CORNER_NAMES[c]} motor") for c in CORNERS]
    comps += [comp(f"drive_{c}", DRIVE, f"DPCC drive of the {CORNER_NAMES[c]} motor") for c in CORNERS]
    if controller:
        comps.append(comp("controller", controller, "Active suspension controller"))
    return comps


def _connections(fmus: dict[str, _Fmu], controller: str | None) -> list[Conn]:
    veh, uef, drv = fmus[VEHICLE], fmus[UEF], fmus[DRIVE]
    conns: list[Conn] = []

    def link(a: str, fa: _Fmu, ac: str, b: str, fb: _Fmu, bc: str):
        conns.append(Conn(a, fa.require(ac, "output"), b, fb.require(bc, "input")))

    for c in CORNERS:
        u, d = f"uef_{c}", f"drive_{c}"
        link("vehicle", veh, f"ecc_{c}", u, uef, "ecc")
        for s in ("i_a", "i_b", "i_c", "theta_e"):
            link(d, drv, s, u, uef, s)
        link(u, uef, "force", "vehicle", veh, f"f_uef_{c}")
        link(u, uef, "stiffness", "vehicle", veh, f"k_uef_{c}")
        link(u, uef, "dforce_de", "vehicle", veh, f"k1_uef_{c}")
        link(u, uef, "d2force_de2", "vehicle", veh, f"k2_uef_{c}")
        link(u, uef, "d3force_de3", "vehicle", veh, f"k3_uef_{c}")
        link(u, uef, "ecc_eval", "vehicle", veh, f"ecc_uef_{c}")
        link(d, drv, "torque", "vehicle", veh, f"torque_{c}")
        link("vehicle", veh, "v_ref", d, drv, "v_ref")
        link("vehicle", veh, "vx", d, drv, "vx")
        link("vehicle", veh, f"omega_{c}", d, drv, "omega")
    if controller:
        ctl = fmus[controller]
        for name in ctl.names("input"):
            corner = next((c for c in CORNERS if name == f"f_uef_{c}"), None)
            if corner:
                link(f"uef_{corner}", uef, "force", "controller", ctl, name)
            else:
                link("vehicle", veh, name, "controller", ctl, name)
        for c in CORNERS:
            link("controller", ctl, f"f_act_{c}", "vehicle", veh, f"f_act_{c}")
    # every input of the drives and UEFs, and of the vehicle but f_act in Passive, is fed
    fed = {(k.end_element, k.end_connector) for k in conns}
    expect = [("vehicle", n) for n in veh.names("input") if controller or not n.startswith("f_act_")]
    expect += [(f"uef_{c}", n) for c in CORNERS for n in uef.names("input")]
    expect += [(f"drive_{c}", n) for c in CORNERS for n in drv.names("input")]
    missing = [f"{a}.{n}" for a, n in expect if (a, n) not in fed]
    if missing:
        raise GenerationError(f"inputs the wiring rules leave unconnected: {missing}")
    return conns


def _step_size(fmus: list[_Fmu]) -> float:
    steps = [
        float(f.md.defaultExperiment.stepSize)
        for f in fmus
        if f.md.defaultExperiment and f.md.defaultExperiment.stepSize
    ]
    return min(steps) if steps else 1e-3


def generate(fmus_dir: str | Path) -> tuple[dict[str, bytes], dict[str, list[str]]]:
    """The files (relative path -> bytes) and the skipped variants (variant -> missing FMUs)."""
    from fmus.models.scenario import PAPER_SCENARIOS, scenario_to_parameters

    fmus = _load(Path(fmus_dir))
    base_missing = [m for m in (VEHICLE, UEF, DRIVE) if m not in fmus]
    files: dict[str, bytes] = {}
    skipped: dict[str, list[str]] = {}
    scenario_keys = _scenario_keys()
    if base_missing:
        return files, {v: base_missing + ([c] if c and c not in fmus else []) for v, c in VARIANTS.items()}
    veh = fmus[VEHICLE]
    for key in scenario_keys:
        veh.require(key, "parameter")
    duration = float(veh.variables["duration"].start)
    for model, f in fmus.items():
        files[f"resources/parameters/{model}.ssv"] = _parameter_set(
            f, set(scenario_keys) if model == VEHICLE else set()
        )
    for name, scenario in PAPER_SCENARIOS.items():
        values = scenario_to_parameters(scenario)
        params = [(k, veh.variables[k].type, values[k], veh.variables[k].unit, None) for k in scenario_keys]
        units = _units([veh], {p[3] for p in params if p[3]})
        files[f"resources/scenarios/{name}.ssv"] = ssv_xml(
            name,
            params,
            description=f"Paper scenario {name}: {scenario.kind}, "
            f"{scenario.v_start:g} -> {scenario.v_end:g} m/s, {scenario.duration:g} s",
            units=units,
        )
    for variant, controller in VARIANTS.items():
        if controller and controller not in fmus:
            skipped[variant] = [controller]
            continue
        used = [fmus[m] for m in (VEHICLE, UEF, DRIVE, controller) if m]
        comps = _components(fmus, controller)
        conns = _connections(fmus, controller)
        units = _units(used, {c[3] for comp in comps for c in comp.connectors if c[3]})
        files[f"{variant}.ssd"] = ssd_xml(
            SSD_NAMES.get(variant, variant),
            comps,
            conns,
            system_name="IwmEv",
            description=DESCRIPTIONS[variant],
            units=units,
            start_time=0.0,
            stop_time=duration,
            step_size=_step_size(used),
            generation_tool=TOOL,
            order=_order(comps),
        )
    return files, skipped


def _order(comps: list[Comp]) -> list[str]:
    """The Gauss-Seidel order our SSDs declare: each corner's drive then its UEF (the UEF needs
    the currents), then the controller (it samples the vehicle's state at the sample instant and
    its forces act from there, as a sampled controller does), the vehicle last."""
    names = [c.name for c in comps]
    drives_uefs = [n for c in CORNERS for n in (f"drive_{c}", f"uef_{c}") if n in names]
    rest = [n for n in ("controller", "vehicle") if n in names]
    return drives_uefs + rest


def _generated(out: Path) -> list[Path]:
    """The files in ``out`` the generator owns (and so may remove)."""
    return sorted(
        [*out.glob("*.ssd"), *out.glob("resources/parameters/*.ssv"), *out.glob("resources/scenarios/*.ssv")]
    )


def write(files: dict[str, bytes], out: str | Path) -> list[str]:
    """Write ``files`` under ``out``, removing generated files no longer produced; returns the
    paths that changed."""
    out = Path(out)
    changed = []
    for path in _generated(out):
        rel = path.relative_to(out).as_posix()
        if rel not in files:
            path.unlink()
            changed.append(rel)
    for rel, data in sorted(files.items()):
        path = out / rel
        if not path.exists() or path.read_bytes() != data:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_bytes(data)
            changed.append(rel)
    return changed


def stale(files: dict[str, bytes], out: str | Path) -> list[str]:
    """The files under ``out`` that differ from ``files`` (missing, changed or extra)."""
    out = Path(out)
    have = {p.relative_to(out).as_posix(): p.read_bytes() for p in _generated(out)}
    return sorted(k for k in set(have) | set(files) if have.get(k) != files.get(k))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m orchestrator.study.sspgen", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--fmus", default=str(ROOT / "build" / "fmus"), help="folder of the built FMUs")
    parser.add_argument(
        "--out", default=str(ROOT / "ssp"), help="SSP source folder (default: the repo's ssp/)"
    )
    parser.add_argument("--check", action="store_true", help="only report stale files (exit 1 if any)")
    args = parser.parse_args(argv)
    try:
        files, skipped = generate(args.fmus)
    except GenerationError as exc:
        print(f"sspgen: error: {exc}", file=sys.stderr)
        return 2
    for variant, missing in skipped.items():
        print(
            f"sspgen: skipped {variant}.ssd: missing {', '.join(f'{m}.fmu' for m in missing)}",
            file=sys.stderr,
        )
    if not files:
        print(f"sspgen: error: nothing to generate from {args.fmus}", file=sys.stderr)
        return 2
    if args.check:
        bad = stale(files, args.out)
        for rel in bad:
            print(f"sspgen: stale: {rel}", file=sys.stderr)
        return 1 if bad else 0
    for rel in write(files, args.out):
        print(rel)
    return 0


if __name__ == "__main__":
    sys.exit(main())
