"""The FMI 3.0 co-simulation FMUs (build/fmus/fmi3/<Name>.fmu, pythonfmu3 runtime) against the
FMI 2.0 ones built from the same slave code (build/fmus/<Name>.fmu): their descriptions say the
same (but the independent variable ``time`` and the display units), they compute the same
outputs, their FMU state replays bit for bit and refuses what is not its own, bad values are
refused naming the variable, and an FMI 2.0 and an FMI 3.0 FMU run side by side in one process."""

from __future__ import annotations

import math
import re
import sys
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
import pythonfmu
import pythonfmu3  # the installed one, before any FMU's bundled copy can shadow it
from conftest import FmuRunner, built_fmu
from fixtures.fmi3_runner import DISCARD, ERROR, OK, Fmi3Runner, status_of
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from lxml import etree
from test_c_host import INPUTS

NAMES = ["PmsmUef", "DpccDrive", "VehicleRoad", "DmpcController", "PidController"]
H = 1e-3  # s
STOP = 1.0  # s, the simulate_fmu runs
REL = 1e-12  # FMI 2.0 against FMI 3.0, relative to each signal's largest magnitude
# Outputs the inputs of INPUTS do not move, by design: eccentricity stays inside the air gap (no
# clamping, no stator-rotor contact), the scenario's speed and steering are constant, every QP solves.
CONSTANT_BY_DESIGN = {
    "PmsmUef": {"clamped"},
    "DpccDrive": set(),
    "VehicleRoad": {"contact_fl", "contact_fr", "contact_rl", "contact_rr", "v_ref", "steer"},
    "DmpcController": {"qp_failures"},
    "PidController": set(),
}

# Display units by their definitions (display value = factor * SI value), independent of
# fmus/slaves/units.py; REQUIRED: the ones an FMI 3.0 FMU must offer wherever the unit occurs.
DISPLAY = {
    ("m", "mm"): 1000.0,
    ("m", "um"): 1e6,
    ("m/s", "km/h"): 3600.0 / 1000.0,  # 3.6
    ("m/s2", "g"): 1.0 / 9.80665,  # standard gravity (3rd CGPM, 1901)
    ("rad", "deg"): 180.0 / math.pi,
    ("rad/s", "rpm"): 60.0 / (2.0 * math.pi),
    ("rad/s", "deg/s"): 180.0 / math.pi,
    ("N", "kN"): 1e-3,
    ("N/m", "N/mm"): 1e-3,
    ("W", "kW"): 1e-3,
}
REQUIRED = {"m": "mm", "m/s": "km/h", "rad": "deg"}
BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")
SCHEMA = Path(fmpy.__file__).parent / "schema" / "fmi3" / "fmi3ModelDescription.xsd"


def fmi3_fmu(name: str) -> Path:
    return built_fmu(name, "3.0")


@pytest.fixture(scope="module")
def unzipped(tmp_path_factory):
    """``unzipped(name)``: the FMI 3.0 FMU ``name`` extracted once for this module."""
    done: dict[str, Path] = {}

    def get(name: str) -> Path:
        if name not in done:
            done[name] = Path(extract(str(fmi3_fmu(name)), str(tmp_path_factory.mktemp(f"fmi3_{name}"))))
        return done[name]

    return get


def model_xml(path: Path) -> etree._Element:
    with zipfile.ZipFile(path) as z:
        return etree.fromstring(z.read("modelDescription.xml"))


def children(node, tag: str | None = None) -> list:
    if node is None:
        return []
    return [c for c in node if isinstance(c.tag, str) and (tag is None or c.tag == tag)]


# -- the inputs: INPUTS of tests/test_c_host.py, each times (1 + 0.5 sin(2 pi f t)), its own f ---------
def input_table(name: str, md, times: np.ndarray) -> dict[str, np.ndarray]:
    """Every input of the FMU at ``times``: those of INPUTS varying, the others at their start."""
    moving = INPUTS[name]
    out, j = {}, 0
    for v in (u for u in md.modelVariables if u.causality == "input"):
        if v.name in moving:
            f = 1.0 + 0.7 * j  # Hz: 1.0, 1.7, 2.4, ... one per input
            out[v.name] = moving[v.name] * (1.0 + 0.5 * np.sin(2.0 * np.pi * f * times))
            j += 1
        else:
            out[v.name] = np.full(len(times), float(v.start), dtype=float)
    assert j == len(moving), f"{name}: INPUTS names inputs the FMU does not have"
    return out


def stepped_inputs(name: str, md, steps: int) -> list[dict[str, float]]:
    """The inputs set before step k (at t = k H), k = 0 .. steps - 1."""
    table = input_table(name, md, np.arange(steps) * H)
    return [{n: float(col[k]) for n, col in table.items()} for k in range(steps)]


def outputs_of(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.causality == "output"]


def run_steps(r, outputs: list[str], inputs: list[dict]) -> np.ndarray:
    rows = []
    for values in inputs:
        r.set(**values)
        r.step(H)
        rows.append(r.get(*outputs))
    return np.array(rows, dtype=float)


# -- 1. validation -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def schema():
    return etree.XMLSchema(etree.parse(str(SCHEMA)))


@pytest.mark.parametrize("name", NAMES)
def test_validates_with_fmpy_and_against_the_fmi3_schema(name, schema):
    from fmpy.validation import validate_fmu

    path = fmi3_fmu(name)
    assert validate_fmu(str(path)) == []
    doc = model_xml(path)
    if not schema.validate(doc):
        pytest.fail(f"{name}: modelDescription.xml is not valid FMI 3.0:\n{schema.error_log}")
    # the schema is strict enough to see a broken description (so the check above means something)
    broken = etree.fromstring(etree.tostring(doc))
    children(broken, "ModelVariables")[0][0].set("causality", "sideways")
    assert not schema.validate(broken)


# -- 2. the FMI 3.0 description says what the FMI 2.0 one does ------------------------------------------
KIND_2TO3 = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
NUMERIC = ("start", "min", "max", "nominal")


def _value(kind: str, key: str, text: str | None):
    if text is None or key not in NUMERIC:
        return text
    if kind in ("Real", "Float64"):
        return float(text)
    if kind in ("Boolean",):
        return text.strip() in ("true", "1")
    return int(text)


def variables2(root) -> list[dict]:
    out = []
    for sv in children(children(root, "ModelVariables")[0], "ScalarVariable"):
        (typ,) = [c for c in children(sv) if c.tag in KIND_2TO3]
        attrs = {**sv.attrib, **typ.attrib}
        v = {k: _value(typ.tag, k, a) for k, a in attrs.items()}
        v["kind"] = KIND_2TO3[typ.tag]
        out.append(v)
    return out


def variables3(root) -> list[dict]:
    out = []
    for el in children(children(root, "ModelVariables")[0]):
        v = {k: _value(el.tag, k, a) for k, a in el.attrib.items()}
        v["kind"] = el.tag
        out.append(v)
    return out


def dependencies2(root, vars2: list[dict]) -> dict[str, list]:
    """(Outputs, InitialUnknowns) of FMI 2.0 by name: [(name, dependencies, kinds)]."""
    ms = children(root, "ModelStructure")[0]
    by_index = {i: v["name"] for i, v in enumerate(vars2, start=1)}
    out = {}
    for group in ("Outputs", "InitialUnknowns"):
        rows = []
        for u in children(next(iter(children(ms, group)), None), "Unknown"):
            deps = u.get("dependencies")
            kinds = u.get("dependenciesKind")
            rows.append(
                (
                    by_index[int(u.get("index"))],
                    None if deps is None else [by_index[int(d)] for d in deps.split()],
                    None if kinds is None else kinds.split(),
                )
            )
        out[group] = rows
    return out


def dependencies3(root, vars3: list[dict]) -> dict[str, list]:
    ms = children(root, "ModelStructure")[0]
    by_vr = {int(v["valueReference"]): v["name"] for v in vars3}
    out = {}
    for group, tag in (("Outputs", "Output"), ("InitialUnknowns", "InitialUnknown")):
        rows = []
        for u in children(ms, tag):
            deps = u.get("dependencies")
            kinds = u.get("dependenciesKind")
            rows.append(
                (
                    by_vr[int(u.get("valueReference"))],
                    None if deps is None else [by_vr[int(d)] for d in deps.split()],
                    None if kinds is None else kinds.split(),
                )
            )
        out[group] = rows
    return out


@pytest.fixture(scope="module", params=NAMES)
def descriptions(request):
    name = request.param
    return name, model_xml(built_fmu(name)), model_xml(fmi3_fmu(name))


def test_the_same_variables_in_the_same_order_but_time(descriptions):
    name, md2, md3 = descriptions
    vars2, vars3 = variables2(md2), variables3(md3)
    rest = [v for v in vars3 if v["name"] != "time"]
    assert [v["name"] for v in rest] == [v["name"] for v in vars2], name
    fields = ("kind", "causality", "variability", "initial", "description", "unit", "start", "min", "max")
    for v2, v3 in zip(vars2, rest, strict=True):
        for f in fields:
            assert v3.get(f) == v2.get(f), (
                f"{name}.{v2['name']}: {f} {v3.get(f)!r} in FMI 3.0, {v2.get(f)!r} in 2.0"
            )
        for f in set(v2) - {"valueReference", "kind"}:  # any further attribute (nominal, ...) too
            assert v3.get(f) == v2[f], f"{name}.{v2['name']}: {f}"
        assert int(v3["valueReference"]) == int(v2["valueReference"]) + 1, f"{name}.{v2['name']}"
    assert len({v["valueReference"] for v in vars3}) == len(vars3), f"{name}: value references repeat"
    for key in ("modelName", "description", "author", "version", "license", "variableNamingConvention"):
        assert md3.get(key) == md2.get(key), f"{name}: {key}"
    (exp2,), (exp3,) = children(md2, "DefaultExperiment"), children(md3, "DefaultExperiment")
    assert {k: float(x) for k, x in exp3.attrib.items()} == {k: float(x) for k, x in exp2.attrib.items()}


def test_time_is_the_only_independent_variable(descriptions):
    name, _, md3 = descriptions
    independent = [v for v in variables3(md3) if v.get("causality") == "independent"]
    assert [v["name"] for v in independent] == ["time"], name
    (t,) = independent
    assert (t["kind"], int(t["valueReference"]), t.get("unit"), t.get("variability")) == (
        "Float64",
        0,
        "s",
        "continuous",
    )
    assert "start" not in t and "initial" not in t  # FMI 3.0: the independent variable has neither


def test_the_same_output_dependencies_by_name(descriptions):
    name, md2, md3 = descriptions
    deps2 = dependencies2(md2, variables2(md2))
    deps3 = dependencies3(md3, variables3(md3))
    assert deps2["Outputs"], name
    assert deps3["Outputs"] == deps2["Outputs"], name
    assert deps3["InitialUnknowns"] == deps2["InitialUnknowns"], name
    ms = children(md3, "ModelStructure")[0]
    others = {c.tag for c in children(ms)} - {"Output", "InitialUnknown"}
    assert not others, f"{name}: ModelStructure also has {others}"  # no states, clocked states, events


def _units(root) -> dict[str, tuple[dict, list[dict]]]:
    out = {}
    for u in children(next(iter(children(root, "UnitDefinitions")), None), "Unit"):
        base = next(iter(children(u, "BaseUnit")), None)
        attrs = {} if base is None else dict(base.attrib)
        exps = {k: int(attrs.pop(k, 0)) for k in BASE_UNITS}
        exps["factor"] = float(attrs.pop("factor", 1.0))
        exps["offset"] = float(attrs.pop("offset", 0.0))
        assert not attrs, f"unit {u.get('name')}: BaseUnit attributes {attrs}"
        out[u.get("name")] = (exps, [dict(d.attrib) for d in children(u, "DisplayUnit")])
    return out


def test_every_unit_is_defined_as_in_fmi2_with_display_units_of_the_right_factor(descriptions):
    name, md2, md3 = descriptions
    units2, units3 = _units(md2), _units(md3)
    used = {v["unit"] for v in variables3(md3) if v.get("unit")}
    assert used - set(units3) == set(), f"{name}: units used but not defined"
    assert set(units3) - set(units2) <= {"s"} <= used, f"{name}: more units than FMI 2.0 but time's"
    assert set(units2) <= set(units3), name
    for unit in units2:
        assert units3[unit][0] == units2[unit][0], f"{name}: BaseUnit of {unit!r}"
    for unit, display in REQUIRED.items():
        if unit in used:
            assert display in [d["name"] for d in units3[unit][1]], f"{name}: {unit!r} has no {display!r}"
    for unit, (_, displays) in units3.items():
        names = [d["name"] for d in displays]
        assert len(set(names)) == len(names), f"{name}: {unit!r} repeats a display unit"
        for d in displays:
            key = (unit, d["name"])
            assert key in DISPLAY, f"{name}: display unit {key} is not one this test knows (add it)"
            factor = float(d.get("factor", 1.0))
            assert factor == pytest.approx(DISPLAY[key], rel=1e-12), f"{name}: {key} factor {factor}"
            assert float(d.get("offset", 0.0)) == 0.0 and d.get("inverse", "false") == "false", key


def test_header_and_capabilities(descriptions):
    name, md2, md3 = descriptions
    assert md3.tag == "fmiModelDescription" and md3.get("fmiVersion") == "3.0"
    token = md3.get("instantiationToken")
    assert token and token.strip() == token, name
    (cs,) = children(md3, "CoSimulation")
    assert cs.get("modelIdentifier") == children(md2, "CoSimulation")[0].get("modelIdentifier") == name
    assert cs.get("canGetAndSetFMUState") == "true" and cs.get("canSerializeFMUState") == "true", name
    for flag in ("hasEventMode", "providesIntermediateUpdate", "canReturnEarlyAfterIntermediateUpdate"):
        assert cs.get(flag, "false") == "false", f"{name}: {flag}"
    variables = children(children(md3, "ModelVariables")[0])
    assert not [v.get("name") for v in variables if v.tag == "Clock" or v.get("clocks")], name
    assert not [v.get("name") for v in variables if v.get("intermediateUpdate", "false") != "false"], name
    # what fmpy reads agrees
    md = read_model_description(str(fmi3_fmu(name)))
    assert md.fmiVersion == "3.0" and md.guid == token
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate


# -- 3. alone in fmpy's simulate_fmu: the FMI 2.0 FMU's outputs -----------------------------------------
@pytest.mark.parametrize("name", NAMES)
def test_alone_in_simulate_fmu_the_outputs_are_those_of_the_fmi2_fmu(name, unzipped, record_property):
    md2 = read_model_description(str(built_fmu(name)))
    outputs = outputs_of(md2)
    times = np.arange(round(STOP / H) + 1) * H
    table = input_table(name, md2, times)
    signal = np.zeros(len(times), dtype=[("time", float)] + [(n, float) for n in table])
    signal["time"] = times
    for n, col in table.items():
        signal[n] = col
    kw = dict(stop_time=STOP, step_size=H, output_interval=H, input=signal, output=outputs)
    r2 = simulate_fmu(str(built_fmu(name)), **kw)
    r3 = simulate_fmu(str(unzipped(name)), **kw)
    assert len(r2) == len(r3) == len(times) and np.array_equal(r2["time"], r3["time"])
    worst, constant = 0.0, set()
    for out in outputs:
        a, b = np.asarray(r2[out], dtype=float), np.asarray(r3[out], dtype=float)
        assert np.isfinite(a).all() and np.isfinite(b).all(), f"{name}.{out}: not finite"
        scale = float(np.max(np.abs(a)))
        diff = float(np.max(np.abs(a - b)))
        rel = diff / scale if scale > 0 else diff
        assert rel <= REL, (
            f"{name}.{out}: FMI 3.0 differs from FMI 2.0 by {rel:.3g} of max |{out}| = {scale:.6g}"
        )
        worst = max(worst, rel)
        if np.ptp(a) == 0:
            constant.add(out)
    # the inputs move the outputs (else the agreement says little)
    assert constant <= CONSTANT_BY_DESIGN[name], f"{name}: outputs that do not move: {constant}"
    assert len(constant) <= len(outputs) // 4, name
    record_property("fmi2_fmi3_worst_relative_difference", worst)
    print(f"{name}: worst FMI 2.0 vs 3.0 relative difference {worst:.3g} over {len(outputs)} outputs")


# -- 4. FMU state ---------------------------------------------------------------------------------------
N_BEFORE, N_REPLAY = 200, 100


@pytest.mark.parametrize("name", NAMES)
def test_a_restored_state_replays_bit_for_bit_in_the_same_and_a_fresh_instance(name, unzipped):
    a = Fmi3Runner(unzipped(name), "a").init()
    fresh = None
    try:
        outputs = outputs_of(a.md)
        inputs = stepped_inputs(name, a.md, N_BEFORE + N_REPLAY)
        run_steps(a, outputs, inputs[:N_BEFORE])
        t, clock = a.time, a.get("time")
        assert clock == pytest.approx(N_BEFORE * H, rel=1e-12)  # `time` is the end of the last step
        state = a.fmu.getFMUState()
        first = run_steps(a, outputs, inputs[N_BEFORE:])
        assert np.isfinite(first).all(), name
        moving = np.ptp(first, axis=0) > 0
        assert moving.sum() >= len(outputs) // 2, f"{name}: only {moving.sum()} outputs move when replayed"

        a.fmu.setFMUState(state)
        a.time = t
        assert a.get("time") == clock
        assert np.array_equal(run_steps(a, outputs, inputs[N_BEFORE:]), first)

        data = a.fmu.serializeFMUState(state)
        a.fmu.freeFMUState(state)
        assert isinstance(data, bytes) and len(data) > 0

        fresh = Fmi3Runner(unzipped(name), "b").init()  # default parameters; the state brings a's
        s = fresh.fmu.deserializeFMUState(data)
        fresh.fmu.setFMUState(s)
        fresh.fmu.freeFMUState(s)
        fresh.time = t
        assert fresh.get("time") == clock
        assert np.array_equal(run_steps(fresh, outputs, inputs[N_BEFORE:]), first)
        assert a.errors() == [] and fresh.errors() == [], a.log() + fresh.log()
    finally:
        a.free()
        if fresh is not None:
            fresh.free()


def _refused(r: Fmi3Runner, data: bytes) -> tuple[bool, str]:
    """Deserializes ``data`` into ``r`` and sets it, then steps: whether some call was refused
    (raised, or the step after it was not OK), and what ``r`` logged as errors."""
    try:
        state = r.fmu.deserializeFMUState(data)
    except FMICallException:
        refused = True
    else:
        refused = status_of(lambda: r.fmu.setFMUState(state)) >= ERROR
        status_of(lambda: r.fmu.freeFMUState(state))
        if not refused:
            refused = status_of(lambda: r.step(H)) >= DISCARD
    return refused, "\n".join(r.errors())


def test_a_state_of_another_fmu_is_refused_naming_it(unzipped):
    pid = Fmi3Runner(unzipped("PidController"), "pid").init()
    try:
        run_steps(pid, outputs_of(pid.md), stepped_inputs("PidController", pid.md, 5))
        state = pid.fmu.getFMUState()
        foreign = pid.fmu.serializeFMUState(state)
        pid.fmu.freeFMUState(state)
    finally:
        pid.free()
    r = Fmi3Runner(unzipped("DmpcController"), "dmpc").init()
    try:
        refused, errors = _refused(r, foreign)
        assert refused, r.log()
        assert re.search(r"fmi3(Set|Deserialize)FMUState", errors), r.log()
        assert re.search("pidcontroller", errors, re.IGNORECASE), f"the other FMU is not named: {errors}"
        assert status_of(lambda: r.step(H)) >= DISCARD  # failed, not half restored
    finally:
        r.free()


@pytest.mark.parametrize("kind", ["garbage", "truncated"])
def test_bytes_that_are_no_state_are_refused_with_a_message(kind, unzipped):
    if kind == "garbage":
        data = b"not a state"
    else:  # a state of this very FMU, cut in half
        other = Fmi3Runner(unzipped("DpccDrive"), "other").init()
        try:
            state = other.fmu.getFMUState()
            data = other.fmu.serializeFMUState(state)
            other.fmu.freeFMUState(state)
        finally:
            other.free()
        data = data[: len(data) // 2]
    r = Fmi3Runner(unzipped("DpccDrive"), "d").init()
    try:
        refused, errors = _refused(r, data)
        assert refused, r.log()
        assert re.search(r"fmi3(Set|Deserialize)FMUState", errors) and "state" in errors, r.log()
        assert status_of(lambda: r.step(H)) >= DISCARD
    finally:
        r.free()


# -- 5. bad values --------------------------------------------------------------------------------------
def _assert_refused(r: Fmi3Runner, name: str, set_it, status: int | None = ERROR) -> None:
    """``set_it()`` is refused: it returns ``status`` (fmi3Error: the native layer turns the slave's
    logged refusal into the call's status; ``None``: not checked), an error naming ``name`` is
    logged, and the next step is not OK."""
    returned = status_of(set_it)
    assert status is None or returned == status, f"returned {returned}, not {status}:\n{r.log()}"
    named = [e for e in r.errors() if f"'{name}'" in e]
    assert named, f"no error naming '{name}':\n{r.log()}"
    assert r.name in named[0], named[0]
    assert status_of(lambda: r.step(H)) >= DISCARD, r.log()


@pytest.mark.parametrize("name", NAMES)
def test_a_nan_input_is_refused_naming_it(name, unzipped):
    r = Fmi3Runner(unzipped(name), "nan_in").init()
    try:
        r.step(H)
        first = sorted(INPUTS[name])[0]
        _assert_refused(r, first, lambda: r.set(**{first: math.nan}))
    finally:
        r.free()


CASES = {
    "infinite input": ("theta_e", math.inf),
    "Float64 parameter after initialization": ("air_gap", 0.0009),
    "Int32 parameter after initialization": ("slots", 54),
    "Boolean parameter after initialization": ("fast_path", False),
    "output": ("force", 1.0),
    "another output": ("eps", 0.5),
    "independent variable": ("time", 0.5),
}


@pytest.mark.parametrize("case", list(CASES))
def test_setting_what_cannot_be_set_is_refused_naming_it(case, unzipped):
    variable, value = CASES[case]
    r = Fmi3Runner(unzipped("PmsmUef"), "uef").init()
    try:
        r.set(**INPUTS["PmsmUef"])
        r.step(H)
        _assert_refused(r, variable, lambda: r.set(**{variable: value}))
    finally:
        r.free()


def test_a_non_finite_parameter_in_initialization_mode_is_refused_naming_it(unzipped):
    r = Fmi3Runner(unzipped("PmsmUef"), "uef")
    try:
        r.fmu.enterInitializationMode(startTime=0.0)
        assert status_of(lambda: r.set(air_gap=math.nan)) == ERROR, r.log()
        _assert_refused(r, "air_gap", lambda: None, status=None)
    finally:
        r.free()


def test_invalid_parameters_make_exit_initialization_mode_an_error(unzipped):
    r = Fmi3Runner(unzipped("PmsmUef"), "uef")
    try:
        r.fmu.enterInitializationMode(startTime=0.0)
        r.set(remanence=-1.0)  # finite, within no declared bound: the model refuses it on exit
        assert status_of(r.fmu.exitInitializationMode) == ERROR, r.log()
        assert any("invalid parameters" in e and "remanence" in e for e in r.errors()), r.log()
    finally:
        r.free()


def test_get_float64_of_an_unknown_value_reference_is_an_error_not_a_crash(unzipped):
    r = Fmi3Runner(unzipped("PmsmUef"), "uef").init()
    try:
        bad = max(r.vr.values()) + 1000
        status = status_of(lambda: r.fmu.getFloat64([bad]))
        logged = [e for e in r.errors() if str(bad) in e]
        assert logged and "fmi3GetFloat64" in logged[0], r.log()
        assert status == ERROR, f"fmi3GetFloat64([{bad}]) returned status {status}, not fmi3Error"
    finally:
        r.free()


# -- 6. an FMI 2.0 and an FMI 3.0 FMU in one process ------------------------------------------------------
def _package(path: Path) -> str:
    """The bundle package an FMU's entry module imports (resources/slavemodule.txt names it)."""
    with zipfile.ZipFile(path) as z:
        module = z.read("resources/slavemodule.txt").decode().strip()
    return re.sub(r"_fmu(\.py)?$", "", module)


def test_fmi2_and_fmi3_pmsm_uef_side_by_side_give_the_same_outputs(unzipped):
    two = FmuRunner(built_fmu("PmsmUef"), "uef2").init()
    three = Fmi3Runner(unzipped("PmsmUef"), "uef3").init()
    try:
        outputs = outputs_of(three.md)
        a, b = [], []
        for values in stepped_inputs("PmsmUef", three.md, 300):
            two.set(**values)
            two.step(H)
            a.append(two.get(*outputs))
            three.set(**values)
            three.step(H)
            b.append(three.get(*outputs))
        a, b = np.array(a, dtype=float), np.array(b, dtype=float)
        assert np.isfinite(a).all() and (np.ptp(a, axis=0) > 0).sum() >= len(outputs) - 1
        assert np.array_equal(a, b)
        assert three.errors() == [], three.log()
    finally:
        two.free()
        three.free()
    # each runs its own bundled code: different packages, each on its own standard's runtime
    pkg2, pkg3 = _package(built_fmu("PmsmUef")), _package(fmi3_fmu("PmsmUef"))
    assert pkg2 != pkg3
    base2, base3 = sys.modules[f"{pkg2}.slaves.base"], sys.modules[f"{pkg3}.slaves.base"]
    slave2, slave3 = base2.IwmSlave, base3.IwmSlave
    assert issubclass(slave2, pythonfmu.Fmi2Slave) and not issubclass(slave2, pythonfmu3.Fmi3Slave)
    assert issubclass(slave3, pythonfmu3.Fmi3Slave) and not issubclass(slave3, pythonfmu.Fmi2Slave)
    assert sys.modules[f"{pkg2}.models.uef"] is not sys.modules[f"{pkg3}.models.uef"]
    assert Path(base2.__file__).resolve() != Path(base3.__file__).resolve()


def test_state_calls_with_null_arguments_are_errors_and_a_freed_state_is_nulled(unzipped):
    """pythonfmu3 dereferences a NULL state argument (a segfault) or hands it to Python (fatal);
    FMI 3.0 also asks fmi3FreeFMUState to set the freed state's pointer to NULL."""
    import ctypes

    r = Fmi3Runner(unzipped("PidController"), "pid").init()
    try:
        f, c = r.fmu._functions, r.fmu.component
        assert f["fmi3GetFMUState"](c, None) == ERROR
        assert f["fmi3SetFMUState"](c, None) == ERROR
        assert f["fmi3SerializedFMUStateSize"](c, None, ctypes.byref(ctypes.c_size_t())) == ERROR
        assert sum("is NULL" in e for e in r.errors()) == 3, r.log()
        state = ctypes.c_void_p()
        assert f["fmi3GetFMUState"](c, ctypes.byref(state)) == OK and state.value
        assert f["fmi3FreeFMUState"](c, ctypes.byref(state)) == OK and state.value is None
        assert f["fmi3FreeFMUState"](c, ctypes.byref(state)) == OK  # a NULL state: nothing to free
    finally:
        r.free()
