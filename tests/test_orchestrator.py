"""The master algorithm with fixture FMUs: parameters, initialization, Gauss-Seidel and Jacobi,
multi-rate, recording, failures and teardown."""

from __future__ import annotations

import gc
import math
import sys

import numpy as np
import pytest
from fixtures import sspkit as kit
from fixtures.sspkit import Binding, Comp, Conn

from orchestrator.core import algorithm as algo
from orchestrator.core.errors import SimulationError, UserError
from orchestrator.core.execution import Execution
from orchestrator.core.manipulator import HoldInputs, SetValues
from orchestrator.core.observer import Observer, read_recording, write_csv, write_parquet
from orchestrator.core.ssp.read import read_system
from orchestrator.core.ssp.write import ssd_xml, ssv_xml
from orchestrator.study.scenario_run import run

H = 1e-3


def live_probes() -> set:
    gc.collect()  # slaves hold reference cycles; a freed instance is collected here
    return set(sys.modules["iwm_fixture_registry"].live) if "iwm_fixture_registry" in sys.modules else set()


def chain_ssd(*, probe_params=(), gain=3.0, factor=None, offset=None, sink_hint=None, stop=0.05) -> bytes:
    """src (Probe: y = gain*t) -> g (ToyGain: y = gain*u, feedthrough) -> sink (Probe: u)."""
    comps = [
        Comp(
            "src",
            "resources/Probe.fmu",
            [("y", "output", "Real", "m")],
            [Binding(parameters=list(probe_params))],
        ),
        Comp(
            "g",
            "resources/ToyGain.fmu",
            [("u", "input", "Real", "m"), ("y", "output", "Real", "m")],
            [Binding(parameters=[("gain", "Real", gain, None)])],
        ),
        Comp("sink", "resources/Probe.fmu", [("u", "input", "Real", "m")], step_size_hint=sink_hint),
    ]
    conns = [Conn("src", "y", "g", "u", factor=factor, offset=offset), Conn("g", "y", "sink", "u")]
    return ssd_xml("Chain", comps, conns, stop_time=stop, step_size=H, units=kit.UNITS)


@pytest.fixture
def chain(tmp_path, fmus):
    def make(**kw):
        return kit.make_ssp(tmp_path / "chain", fmus, {"SystemStructure": chain_ssd(**kw)})

    return make


@pytest.fixture
def osc(tmp_path, fmus):
    return kit.make_ssp(tmp_path / "osc", fmus, {"SystemStructure": kit.oscillator_ssd()})


# -- parameters ---------------------------------------------------------------------------------
def test_bound_values_reach_the_fmus_with_ssp_precedence(tmp_path, fmus):
    files = {
        "resources/p.ssv": ssv_xml(
            "p", [("gain", "Real", 2.5, "1"), ("count", "Integer", 11, None), ("flag", "Boolean", True, None)]
        ),
        "resources/sys.ssv": ssv_xml("sys", [("p.offset", "Real", 7.0, None), ("gain", "Real", 9.0, None)]),
    }
    comps = [
        Comp(
            "p",
            "resources/Probe.fmu",
            bindings=[Binding(source="resources/p.ssv"), Binding(parameters=[("offset", "Real", 1.0, None)])],
        ),
        Comp("q", "resources/Probe.fmu"),
    ]
    ssd = ssd_xml(
        "Params",
        comps,
        [],
        system_bindings=[Binding(source="resources/sys.ssv", prefix="")],
        stop_time=0.01,
        step_size=H,
    )
    folder = kit.make_ssp(tmp_path / "params", fmus, {"SystemStructure": ssd}, files)
    # system-level names are comp.var; 'gain' alone names no component
    with pytest.raises(UserError, match=r"sys\.ssv: unknown parameter 'gain': no component 'gain'"):
        Execution(read_system(folder))
    (folder / "resources/sys.ssv").write_bytes(ssv_xml("sys", [("p.offset", "Real", 7.0, None)]))
    with Execution(read_system(folder)) as ex:
        ex.add_parameters(_binding(), "q")
        ex.initialize(0.01)
        # component-level: the SSV, then the inline value; the system level takes precedence
        assert ex.get("p", "gain") == 2.5
        assert ex.get("p", "offset") == 7.0
        assert ex.get("p", "count") == 11 and ex.get("p", "flag") is True
        assert ex.get("q", "gain") == -4.0
        assert ex.parameter_values("p")["offset"] == 7.0
        assert ex.parameter_values("q")["fail_at"] == -1.0  # start value from the modelDescription


def _binding():
    from orchestrator.core.ssp.read import Parameter, ParameterBinding

    return ParameterBinding("extra.ssv", [Parameter("gain", "Real", -4.0)])


def test_unknown_parameter_names_the_ssv_and_the_name(tmp_path, fmus):
    files = {"resources/p.ssv": ssv_xml("p", [("gain", "Real", 1.0, None), ("gane", "Real", 2.0, None)])}
    ssd = ssd_xml("P", [Comp("p", "resources/Probe.fmu", bindings=[Binding(source="resources/p.ssv")])], [])
    folder = kit.make_ssp(tmp_path / "u", fmus, {"SystemStructure": ssd}, files)
    with pytest.raises(UserError, match=r"p\.ssv: unknown parameter p\.gane: Probe has no variable 'gane'"):
        Execution(read_system(folder))


def test_parameter_type_unit_and_causality_are_checked(tmp_path, fmus):
    ssd = ssd_xml("P", [Comp("p", "resources/Probe.fmu")], [], stop_time=0.01, step_size=H)
    folder = kit.make_ssp(tmp_path / "t", fmus, {"SystemStructure": ssd})
    from orchestrator.core.ssp.read import Parameter, ParameterBinding

    with Execution(read_system(folder)) as ex:
        with pytest.raises(UserError, match=r"x\.ssv: p\.count: 2\.5 is not a valid Integer value"):
            ex.add_parameters(ParameterBinding("x.ssv", [Parameter("count", "Real", 2.5)]), "p")
        with pytest.raises(UserError, match=r"x\.ssv: p\.fail_at is given in 'ms' but the FMU's unit is 's'"):
            ex.add_parameters(ParameterBinding("x.ssv", [Parameter("fail_at", "Real", 2.0, "ms")]), "p")
        with pytest.raises(UserError, match=r"x\.ssv: p\.y is a continuous output, it cannot be set"):
            ex.add_parameters(ParameterBinding("x.ssv", [Parameter("y", "Real", 2.0)]), "p")
        with pytest.raises(UserError, match=r"--set nope\.gain=1: no component 'nope'"):
            SetValues(["nope.gain=1"]).apply(ex)
        with pytest.raises(UserError, match=r"--set p\.gian=1: unknown parameter p\.gian"):
            SetValues(["p.gian=1"]).apply(ex)
        with pytest.raises(UserError, match=r"--set p\.gain=abc: p\.gain: 'abc' is not a valid Real value"):
            SetValues(["p.gain=abc"]).apply(ex)
        with pytest.raises(UserError, match=r"--set 'p\.gain': expected COMPONENT\.PARAMETER=VALUE"):
            SetValues(["p.gain"])
        SetValues(["p.gain=4", "p.flag=true", "p.count=5"]).apply(ex)
        ex.initialize(0.01)
        assert (ex.get("p", "gain"), ex.get("p", "flag"), ex.get("p", "count")) == (4.0, True, 5)


# -- connections --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda s: s.replace(b'endElement="sink" endConnector="u"', b'endElement="sink" endConnector="v"'),
            r"connection g\.y -> sink\.v: component 'sink' has no connector 'v'",
        ),
        (
            lambda s: s.replace(b'endElement="sink"', b'endElement="sunk"'),
            r"connection g\.y -> sunk\.u: no component 'sunk'",
        ),
        (
            lambda s: b'<ssd:Connector name="w"'.join(s.rsplit(b'<ssd:Connector name="u"', 1)),
            r"component 'sink' \(Probe\): connector 'w' is not a variable of",
        ),
        (
            lambda s: s.replace(b'<ssc:Real unit="m"/>', b'<ssc:Real unit="mm"/>', 1),
            r"component 'src' \(Probe\): connector 'y' has unit 'mm' but the FMU's is 'm'",
        ),
        (
            lambda s: s.replace(b'name="y" kind="output"', b'name="y" kind="input"', 1),
            r"component 'src' \(Probe\): connector 'y' is an input but the FMU's is output",
        ),
    ],
)
def test_dangling_or_inconsistent_connection_names_component_and_connector(tmp_path, fmus, change, message):
    folder = kit.make_ssp(tmp_path / "d", fmus, {"SystemStructure": change(chain_ssd())})
    with pytest.raises(UserError, match=message):
        Execution(read_system(folder))


def test_input_connected_twice_is_rejected(tmp_path, fmus):
    ssd = chain_ssd().replace(
        b"</ssd:Connections>",
        b'<ssd:Connection startElement="src" startConnector="y" endElement="sink" endConnector="u"/>'
        b"</ssd:Connections>",
    )
    folder = kit.make_ssp(tmp_path / "twice", fmus, {"SystemStructure": ssd})
    with pytest.raises(
        UserError, match=r"input sink\.u is connected twice \(g\.y -> sink\.u and src\.y -> sink\.u\)"
    ):
        Execution(read_system(folder))


def test_algebraic_loop_is_reported_by_name(tmp_path, fmus):
    comps = [
        Comp(
            "a",
            "resources/ToyGain.fmu",
            [("u", "input", "Real", "m"), ("y", "output", "Real", "m"), ("x", "output", "Real", "m")],
        ),
        Comp(
            "b",
            "resources/ToyGain.fmu",
            [("u", "input", "Real", "m"), ("y", "output", "Real", "m"), ("x", "output", "Real", "m")],
        ),
    ]
    loop = ssd_xml("Loop", comps, [Conn("a", "y", "b", "u"), Conn("b", "y", "a", "u")])
    folder = kit.make_ssp(tmp_path / "loop", fmus, {"SystemStructure": loop})
    with pytest.raises(
        UserError,
        match=r"algebraic loop \(direct feedthrough all round\): a\.y -> b\.u -> b\.y -> a\.u -> a\.y",
    ):
        Execution(read_system(folder))
    # through a state output (x has no feedthrough) the same cycle is fine
    ok = ssd_xml("NoLoop", comps, [Conn("a", "y", "b", "u"), Conn("b", "x", "a", "u")])
    (folder / "SystemStructure.ssd").write_bytes(ok)
    with Execution(read_system(folder)) as ex:
        assert ex.order == ["a", "b"]


def test_inputs_equal_transformed_outputs_at_t0(chain):
    folder = chain(probe_params=[("offset", "Real", 1.5, None)], factor=2.0, offset=-0.25)
    with Execution(read_system(folder)) as ex:
        ex.initialize(0.05)
        for conn, a, ac, b, bc in ex.connections:
            assert ex.get(b, bc) == conn.factor * ex.get(a, ac) + conn.offset, conn.label
        assert ex.get("g", "u") == 2.0 * 1.5 - 0.25
        assert ex.get("sink", "u") == 3.0 * ex.get("g", "u")


def test_initialization_that_does_not_settle_is_an_error(chain):
    with Execution(read_system(chain()), max_init_passes=1) as ex:
        with pytest.raises(
            SimulationError,
            match=r"initialization \(in initialization mode\) did not converge in 1 passes: "
            r"src\.y -> g\.u still changes",
        ):
            ex.initialize(0.05)


# -- algorithms ---------------------------------------------------------------------------------
def test_gauss_seidel_consumer_sees_feedthrough_of_the_same_step_jacobi_a_step_later(chain):
    folder = chain(gain=3.0, stop=0.02)
    signals = ["src.y", "g.y", "sink.u_step"]
    gs = run(folder, signals=signals).raise_for_status()
    assert gs.order == ["src", "g", "sink"]
    y, u = gs.recording["src.y"].to_numpy(), gs.recording["sink.u_step"].to_numpy()
    # in step k src steps to t_{k+1} first, g passes 3*y(t_{k+1}) through, sink steps with it
    np.testing.assert_array_equal(u[1:], 3.0 * y[1:])
    ja = run(folder, signals=signals, algorithm="jacobi").raise_for_status()
    y, u = ja.recording["src.y"].to_numpy(), ja.recording["sink.u_step"].to_numpy()
    # Jacobi: sink gets g's output at t_k, which g computed from src at t_{k-1}
    np.testing.assert_array_equal(u[2:], 3.0 * y[:-2])
    jo = run(folder, signals=signals, algorithm="jacobi-ordered").raise_for_status()
    assert jo.order == ["src", "g", "sink"]
    y, u = jo.recording["src.y"].to_numpy(), jo.recording["sink.u_step"].to_numpy()
    # ordered Jacobi: at t_k g's input is set from src(t_k) and re-read before sink's is set
    np.testing.assert_array_equal(u[1:], 3.0 * y[:-1])


def _osc_error(folder, h: float, algorithm: str) -> tuple[np.ndarray, float]:
    r = run(
        folder, step_size=h, algorithm=algorithm, signals=["a.x", "b.x"], stop_time=2.0
    ).raise_for_status()
    xa, xb = kit.two_mass_exact(r.recording.index.to_numpy())
    err = max(np.max(np.abs(r.recording["a.x"] - xa)), np.max(np.abs(r.recording["b.x"] - xb)))
    return r.recording.to_numpy(), float(err)


def test_jacobi_and_gauss_seidel_converge_to_the_closed_form_and_each_other(osc):
    errs, gaps = {}, []
    for h in (4e-3, 2e-3, 1e-3):
        gs, errs[("gs", h)] = _osc_error(osc, h, "gauss-seidel")
        ja, errs[("ja", h)] = _osc_error(osc, h, "jacobi")
        _, errs[("jo", h)] = _osc_error(osc, h, "jacobi-ordered")
        gaps.append(float(np.max(np.abs(gs - ja))))
    for alg in ("gs", "ja", "jo"):
        e = [errs[(alg, h)] for h in (4e-3, 2e-3, 1e-3)]
        assert e[0] > e[1] > e[2], (alg, e)
        assert 1.6 < e[0] / e[1] < 2.5 and 1.6 < e[1] / e[2] < 2.5, (alg, e)  # first order in H
    assert gaps[0] > gaps[1] > gaps[2]
    assert errs[("gs", 1e-3)] < 2e-3 * kit.OSC["x0_a"]  # 0.14 mm of a 100 mm swing
    assert errs[("gs", 1e-3)] < errs[("ja", 1e-3)]  # the feedthrough force is fresher


def test_multi_rate_component_steps_every_fifth_step_with_a_fivefold_step(chain):
    folder = chain(sink_hint=5 * H, stop=0.023)  # 23 steps: the last slow step is cut to 3 H
    r = run(folder, signals=["src.steps", "sink.steps", "sink.last_t", "sink.last_h", "sink.u_step", "g.y"])
    r.raise_for_status()
    df = r.recording.iloc[1:]  # after macro steps k = 0 .. 22
    k = np.arange(23)
    np.testing.assert_array_equal(df["src.steps"], k + 1)
    np.testing.assert_array_equal(df["sink.steps"], k // 5 + 1)
    np.testing.assert_array_equal(df["sink.last_t"], (k // 5 * 5) * H)
    np.testing.assert_array_equal(df["sink.last_h"], np.where(k >= 20, 3 * H, 5 * H))
    # its input is set only when it steps: what it saw is g.y at the start of its steps
    starts = df["sink.u_step"].to_numpy()
    assert np.all(starts[k % 5 != 0] == starts[(k // 5) * 5][k % 5 != 0])
    # the same with an explicit multiple, no annotation
    r2 = run(chain(stop=0.01), multiples={"sink": 5}, signals=["sink.steps"]).raise_for_status()
    np.testing.assert_array_equal(r2.recording["sink.steps"].iloc[1:], np.arange(10) // 5 + 1)


def test_step_multiple_must_be_whole(chain):
    with pytest.raises(
        UserError, match=r"osp:StepSizeHint 0\.0025 s is not a whole number of 0\.001 s macro steps"
    ):
        Execution(read_system(chain(sink_hint=2.5 * H)))
    with pytest.raises(
        UserError, match=r"run length \(stop time 0\.0105 s\) 0\.0105 s is not a whole number"
    ):
        run(chain(), stop_time=0.0105)


def test_repeated_run_is_bit_identical(osc):
    a = run(osc, signals=["a.x", "b.x", "b.f_out"], stop_time=0.5).raise_for_status().recording
    b = run(osc, signals=["a.x", "b.x", "b.f_out"], stop_time=0.5).raise_for_status().recording
    assert a.to_numpy().tobytes() == b.to_numpy().tobytes()
    assert a.index.to_numpy().tobytes() == b.index.to_numpy().tobytes()


def test_hold_inputs_overrides_a_connection(osc):
    with Execution(read_system(osc)) as ex:
        HoldInputs({"b.x_ref": 0.0}).apply(ex)
        ex.initialize(2.0)
        assert ex.get("b", "x_ref") == 0.0 and ex.get("a", "x") == 0.1
        ex.run(0.01)
        assert ex.get("b", "x_ref") == 0.0
    with Execution(read_system(osc)) as ex, pytest.raises(UserError, match=r"hold: b\.x is not a Real input"):
        HoldInputs({"b.x": 0.0}).apply(ex)


def test_gauss_seidel_order_for_the_project_wiring():
    corners = ("fl", "fr", "rl", "rr")
    links, ft = [], {"vehicle": {}, "controller": {}}
    for c in corners:
        links += [algo.Link("vehicle", f"ecc_{c}", f"uef_{c}", "ecc")]
        links += [algo.Link(f"drive_{c}", s, f"uef_{c}", s) for s in ("i_a", "i_b", "i_c", "theta_e")]
        links += [
            algo.Link(f"uef_{c}", "force", "vehicle", f"f_uef_{c}"),
            algo.Link(f"uef_{c}", "stiffness", "vehicle", f"k_uef_{c}"),
        ]
        links += [
            algo.Link(f"uef_{c}", "force", "controller", f"f_uef_{c}"),
            algo.Link(f"drive_{c}", "torque", "vehicle", f"torque_{c}"),
        ]
        links += [
            algo.Link("vehicle", s, f"drive_{c}", t)
            for s, t in (("v_ref", "v_ref"), ("vx", "vx"), (f"omega_{c}", "omega"))
        ]
        links += [
            algo.Link("vehicle", f"{s}_{c}", "controller", f"{s}_{c}")
            for s in ("zs", "vzs", "zr", "vzr", "zg")
        ]
        links += [algo.Link("controller", f"f_act_{c}", "vehicle", f"f_act_{c}")]
        ft[f"uef_{c}"] = {o: {"ecc", "i_a", "i_b", "i_c", "theta_e"} for o in ("force", "stiffness")}
        ft[f"drive_{c}"] = {"torque": set()}
        ft["controller"][f"f_act_{c}"] = {f"f_uef_{c}", f"zs_{c}"}
    names = ["vehicle", *(f"uef_{c}" for c in corners), *(f"drive_{c}" for c in corners), "controller"]
    order = algo.order(names, links, ft)
    assert algo.find_algebraic_loop(links, ft) is None
    pos = {n: i for i, n in enumerate(order)}
    for c in corners:
        assert pos[f"drive_{c}"] < pos[f"uef_{c}"] < pos["controller"] < pos["vehicle"], order
    assert order[-2:] == ["controller", "vehicle"]


# -- failures and teardown ----------------------------------------------------------------------
def test_failing_fmu_is_named_with_its_reason_partial_results_kept_all_freed(chain):
    folder = chain(probe_params=[("fail_at", "Real", 0.0105, None)], stop=0.05)
    before = live_probes()
    r = run(folder, signals=["src.y", "g.y", "sink.steps"])
    assert r.status == "failed"
    assert r.error == (
        "src (Probe): fmi2DoStep returned discard at t=0.01 s: "
        "step at t=0.01 s failed: RuntimeError: injected failure in the step from t=0.01 s"
    )
    assert r.exception.instance == "src" and r.exception.time == pytest.approx(0.01)
    np.testing.assert_allclose(r.recording.index, np.arange(11) * H)  # t0 .. t10 kept
    assert r.steps == 10 and r.metrics == {}
    assert live_probes() == before
    with pytest.raises(SimulationError, match="injected failure"):
        r.raise_for_status()


def test_every_instance_is_freed_after_failure_and_after_errors(chain):
    folder = chain(probe_params=[("fail_at", "Real", 0.0, None)])
    ex = Execution(read_system(folder))
    with ex, pytest.raises(SimulationError, match="src"):
        ex.run(0.05)
    assert ex.closed and all(s.freed for s in ex.slaves.values()) and len(ex.slaves) == 3
    assert {"src", "sink"}.isdisjoint(live_probes())
    ex.close()  # idempotent


def test_invalid_parameter_is_bad_input_naming_the_component_the_reason_and_the_sources(osc):
    """A value the FMU rejects when it builds its model is the user's error (exit 2), reported with
    the FMU's own reason and where the component's parameters came from."""
    with pytest.raises(UserError) as err:
        run(osc, overrides=["b.m=-1"], stop_time=0.01)
    msg = str(err.value)
    assert msg.startswith(
        "b (OscMass): rejected at initialization: invalid parameters: ValueError: m and k must be "
        "positive, got m=-1.0, k=2.0 (parameters from --set b.m=-1, "
    )
    assert "inline parameters of 'b'" in msg


def test_non_finite_value_on_a_connection_names_both_ends_and_the_time(chain):
    folder = chain(probe_params=[("nan_at", "Real", 0.004, None)])
    r = run(folder, signals=["src.y"])
    assert r.status == "failed"
    # src steps first: it reaches t=0.004 with y = NaN, passed to g in the step from 0.003
    assert r.error == "non-finite value nan on connection src.y -> g.u, passed at t=0.003 s"
    assert r.recording.index[-1] == pytest.approx(0.003)


# -- recording ----------------------------------------------------------------------------------
def test_recording_units_interval_and_writers(osc, tmp_path):
    r = run(osc, signals=["a.x", "b.f_out"], interval=5 * H, stop_time=0.1).raise_for_status()
    df = r.recording
    assert list(df.columns) == ["a.x", "b.f_out"] and df.index.name == "time"
    np.testing.assert_allclose(df.index, np.arange(21) * 5 * H)
    assert df.attrs["units"] == {"time": "s", "a.x": "m", "b.f_out": "N"}
    for path in (write_parquet(df, tmp_path / "r.parquet"), write_csv(df, tmp_path / "r.csv")):
        back = read_recording(path)
        assert back.attrs["units"] == df.attrs["units"]
        np.testing.assert_array_equal(back.to_numpy(), df.to_numpy())  # %.17g keeps every bit
        np.testing.assert_array_equal(back.index.to_numpy(), df.index.to_numpy())
    import pyarrow.parquet as pq

    schema = pq.read_schema(tmp_path / "r.parquet")
    assert schema.field("b.f_out").metadata[b"unit"] == b"N"
    assert (tmp_path / "r.units.json").exists()


def test_recording_defaults_and_bad_signals(osc):
    r = run(osc, stop_time=0.002).raise_for_status()  # no vehicle: every Real output
    assert list(r.recording.columns) == ["a.x", "a.v", "a.f_out", "b.x", "b.v", "b.f_out"]
    with pytest.raises(UserError, match=r"recording: signal 'a\.q': OscMass has no variable 'q'"):
        run(osc, signals=["a.q"], stop_time=0.002)
    with pytest.raises(UserError, match=r"recording interval 0\.0015 s is not a whole number"):
        run(osc, interval=1.5e-3, stop_time=0.003)
    ex = Execution(read_system(osc))
    with ex, pytest.raises(UserError, match=r"signal 'c\.x': no component 'c'"):
        Observer(["c.x"]).attach(ex)


def test_run_defaults_come_from_the_ssd(osc):
    with Execution(read_system(osc)) as ex:
        assert (ex.start_time, ex.step_size, ex.multiples) == (0.0, 1e-3, {"a": 1, "b": 1})
    with pytest.raises(UserError, match="unknown algorithm 'newton'"):
        Execution(read_system(osc), algorithm="newton")
    assert math.isclose(run(osc, stop_time=0.004).recording.index[-1], 0.004)


def test_declared_execution_order_is_honoured_and_checked_against_feedthrough():
    links = [algo.Link("a", "y", "b", "u"), algo.Link("b", "y", "c", "u"), algo.Link("c", "y", "a", "u")]
    ft = {"b": {"y": {"u"}}}  # b passes its input through: b must come before c
    assert algo.order(["a", "b", "c"], links, ft, given=["b", "c", "a"]) == ["b", "c", "a"]
    with pytest.raises(UserError, match=r"puts c before b, but b\.y -> c\.u is direct feedthrough"):
        algo.order(["a", "b", "c"], links, ft, given=["a", "c", "b"])
    with pytest.raises(UserError, match="does not list each component once"):
        algo.order(["a", "b", "c"], links, ft, given=["a", "b"])
