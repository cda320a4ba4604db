"""FMU state on every FMU (fmi2GetFMUstate/SetFMUstate/SerializeFMUstate, fmus/slaves/state.py):
a restored state replays the same steps bit for bit, in the same instance and in a fresh one; a
foreign or corrupt state is refused; and the coupled DMPC system rolls back through the
orchestrator (Execution.save_state/restore_state)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SSP_DIR, FmuRunner, built_fmu

from fmus.slaves.state import dump_state, load_state
from orchestrator.core.errors import SimulationError

H = 1e-3  # s
N, M = 25, 40  # steps before the snapshot, steps replayed (8 DMPC/PID samples of 5 ms)

# inputs that make every FMU's state move (SI); the controllers get a seeded random walk
INPUTS = {
    "PmsmUef": {"ecc": 2e-4, "i_a": 40.0, "i_b": -20.0, "i_c": -20.0, "theta_e": 0.3},
    "DpccDrive": {"v_ref": 20.0, "vx": 19.5, "omega": 19.5 / 0.3},
    "VehicleRoad": {"torque_fl": 80.0, "torque_fr": 80.0, "f_act_fl": 300.0, "f_uef_rl": -50.0},
}
FMUS = ["PmsmUef", "DpccDrive", "VehicleRoad", "PidController", "DmpcController"]


def _inputs(r: FmuRunner, name: str, steps: int) -> list[dict]:
    """The input values for each of ``steps`` steps (the same sequence on every replay)."""
    if name in INPUTS:
        base = INPUTS[name]
        return [{k: v * (1.0 + 0.01 * np.sin(0.3 * k_)) for k, v in base.items()} for k_ in range(steps)]
    names = [v.name for v in r.md.modelVariables if v.causality == "input"]
    rng = np.random.default_rng(7)
    walk = np.cumsum(rng.standard_normal((steps, len(names))), axis=0)
    scale = np.array([1e3 if n.startswith("f_uef") else 1e-3 for n in names])
    return [dict(zip(names, (row * scale).tolist(), strict=True)) for row in walk]


def _run(r: FmuRunner, outputs: list[str], inputs: list[dict]) -> np.ndarray:
    rows = []
    for values in inputs:
        r.set(**values)
        r.step(H)
        rows.append(r.get(*outputs))
    return np.array(rows, dtype=float)


@pytest.fixture(scope="module", params=FMUS)
def started(request, tmp_path_factory):
    """An instance of the FMU after N steps, its outputs and the next M steps' inputs."""
    name = request.param
    r = FmuRunner(built_fmu(name), "a", unzipdir=tmp_path_factory.mktemp(name))
    r.init()
    outputs = [v.name for v in r.md.modelVariables if v.causality == "output"]
    inputs = _inputs(r, name, N + M)
    _run(r, outputs, inputs[:N])
    yield name, r, outputs, inputs[N:]
    r.free()


def test_every_fmu_declares_the_capabilities_design_md_states():
    from fmpy import read_model_description

    for name in FMUS:
        cs = read_model_description(str(built_fmu(name))).coSimulation
        assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate, name
        assert cs.canNotUseMemoryManagementFunctions and cs.canHandleVariableCommunicationStepSize, name
        assert not cs.canInterpolateInputs, name


def test_a_restored_state_replays_bit_for_bit_in_the_same_and_a_fresh_instance(started, tmp_path):
    name, r, outputs, inputs = started
    t = r.time
    state = r.fmu.getFMUstate()
    first = _run(r, outputs, inputs)
    moving = np.ptp(first, axis=0) > 0
    assert moving.any(), f"{name}: no output moved over the replayed steps"

    r.fmu.setFMUstate(state)
    r.time = t
    assert np.array_equal(_run(r, outputs, inputs), first, equal_nan=True)

    data = r.fmu.serializeFMUstate(state)
    assert len(data) > 0
    r.fmu.freeFMUstate(state)
    restored = r.fmu.deSerializeFMUstate(data)
    r.fmu.setFMUstate(restored)
    r.time = t
    assert np.array_equal(_run(r, outputs, inputs), first, equal_nan=True)
    r.fmu.freeFMUstate(restored)

    fresh = FmuRunner(built_fmu(name), "b")
    try:
        fresh.init()  # default parameters; the state brings the original's
        s = fresh.fmu.deSerializeFMUstate(data)
        fresh.fmu.setFMUstate(s)
        fresh.fmu.freeFMUstate(s)
        fresh.time = t
        again = fresh.fmu.getFMUstate()  # a state of a restored instance: its views still views
        assert np.array_equal(_run(fresh, outputs, inputs), first, equal_nan=True)
        fresh.fmu.setFMUstate(again)
        fresh.fmu.freeFMUstate(again)
        fresh.time = t
        assert np.array_equal(_run(fresh, outputs, inputs), first, equal_nan=True)
        assert "error" not in fresh.log().lower()
    finally:
        fresh.free()


def test_views_stay_views_through_states_of_restored_objects():
    """dump_state keeps numpy views aliased to their array, also in the state of an object that
    was itself restored from one (the DMPC's corner QPs keep their data as rows of one array)."""
    root = np.arange(20.0).reshape(4, 5)
    obj = {"root": root, "row": root[1], "column": root[:, 2], "part": root[1][2:4]}
    for generation in range(3):
        obj = load_state(dump_state(obj))
        obj["root"][1, 2] = -1.0 - generation
        assert obj["row"][2] == obj["column"][1] == obj["part"][0] == -1.0 - generation


def test_the_restored_state_is_the_snapshot_not_the_instance_since():
    """Outputs after a restore are those at the snapshot, not the ones the instance reached."""
    r = FmuRunner(built_fmu("VehicleRoad"), "c")
    try:
        r.init()
        for _ in range(20):
            r.step(H)
        at = r.get("distance", "zs_fl")
        state = r.fmu.getFMUstate()
        for _ in range(20):
            r.step(H)
        assert r.get("distance") > at[0]
        r.fmu.setFMUstate(state)
        assert r.get("distance", "zs_fl") == at
        r.fmu.freeFMUstate(state)
    finally:
        r.free()


def test_a_state_of_another_fmu_or_corrupt_bytes_is_refused_naming_why(tmp_path):
    pid = FmuRunner(built_fmu("PidController"), "pid").init()
    state = pid.slave.get_state()
    foreign = pid.slave.serialize_state(state)
    pid.slave.free_state(state)
    pid.free()
    for data, reason in (
        (foreign, "fmi2SetFMUstate: the state is one of another FMU"),
        (b"not a state", "11 bytes that are not a serialized iwm-cosim FMU state"),
    ):
        r = FmuRunner(built_fmu("DpccDrive"), "d").init()
        try:
            with pytest.raises(SimulationError, match=reason):
                r.slave.set_state(r.slave.deserialize_state(data))
            with pytest.raises(SimulationError, match="fmi2DoStep returned discard"):
                r.step(H)  # the instance is failed, not silently half-restored
        finally:
            r.free()


@pytest.mark.parametrize("archive", ["IwmEv.ssp", "IwmEv3.ssp"], ids=["fmi2", "fmi3"])
def test_the_coupled_dmpc_system_rolls_back_bit_for_bit_through_the_orchestrator(archive):
    from orchestrator.core.observer import Observer
    from orchestrator.study.scenario_run import prepared

    stop = 0.06  # s; the snapshot at 0.02 s, 8 DMPC samples replayed
    with prepared(SSP_DIR / archive, variant="SystemStructure", stop_time=stop) as prep:
        ex = prep.execution
        assert {f.model_name for f in ex.fmus.values()} >= {"DmpcController", "VehicleRoad"}
        n = ex.steps_for(stop)
        ex.initialize(stop)
        flags = []  # noSetFMUStatePriorToCurrentPoint of each of the controller's steps
        ctrl = ex.slaves["controller"]
        step = ctrl._c_step
        ctrl._c_step = lambda c, t, h, no_prior, *out: (
            flags.append(bool(no_prior)) or step(c, t, h, no_prior, *out)
        )
        for _ in range(n // 3):
            ex.macro_step(n)
        t, state = ex.time, ex.save_state()
        assert flags and all(flags)  # no state held: none will be set
        flags.clear()

        def record() -> np.ndarray:
            obs = Observer()  # every connected or Real output of every instance
            obs.attach(ex)
            while ex.steps_done < n:
                ex.macro_step(n)
                obs.sample(ex.time)
            return obs.to_dataframe()

        first = record()
        ex.restore_state(state)
        assert ex.time == t
        again = record()
        assert flags and not any(flags)  # a state held: the steps may be rolled back
        ex.free_state(state)
        ex.macro_step(n + 1)
        assert flags[-1]
    assert len(first) == n - n // 3 and len(first.columns) > 100
    assert first.index.equals(again.index)
    assert np.array_equal(first.to_numpy(), again.to_numpy(), equal_nan=True)
    f_act = first["controller.f_act_fl"].to_numpy()
    assert np.ptp(f_act) > 0  # the controller acted during the replayed steps
