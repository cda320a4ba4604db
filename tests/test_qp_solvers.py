"""The DMPC's corner QPs on DAQP (the default) against OSQP (fmus/models/dense_qp.py, qp.py): the
same QP solutions, the same plans over 800 recorded control periods, the same coupled metrics,
and the FMU's ``qp_solver`` selector."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.linear_car import dmpc_states
from fmus.models.dense_qp import DAQP_PRIMAL_TOL, DenseQp
from fmus.models.dmpc import (
    DMPC_CONTROLLER_PARAMETERS,
    DmpcParams,
    dmpc_params_from_parameters,
    vehicle_controller,
)
from fmus.models.mpc import QP_SOLVERS
from fmus.models.qp import SoftQp
from fmus.models.road import RoadProfile, RoadSpec
from fmus.models.scenario import Scenario

TIGHT = dict(qp_solver="osqp", osqp_eps_abs=1e-9, osqp_eps_rel=1e-9, osqp_max_iter=50_000)


@pytest.fixture(scope="module")
def recorded_states():
    """800 control periods (4 s at 5 ms) of a closed-loop 20 m/s run on an ISO 8608 class B road
    after a 1 s lead-in: the states ``python -m benchmarks dmpc`` times."""
    ctrl = vehicle_controller()
    road = RoadProfile(RoadSpec(length=120.0))
    states = dmpc_states(ctrl, road, Scenario("qp", "constant", 20.0, 20.0, duration=5.0))
    return states[int(1.0 / ctrl.params.period) :]


def _corner_problem(ctrl, corner: int = 0):
    pb = ctrl.problem
    b, z = ctrl._blocks[corner], ctrl._zrows[corner]
    return pb.H[b, b], pb.Zu[z, b], pb.n_con, pb.N, pb.u_bound


def test_a_corner_qp_on_daqp_is_the_qp_osqp_solves_to_its_tight_tolerance():
    ctrl = vehicle_controller()
    h, g, ns, n, bound = _corner_problem(ctrl)
    dense = DenseQp(h, g, ns, n, bound, ctrl.params)
    tight = SoftQp(h, g, ns, n, bound, DmpcParams(**TIGHT))
    rng = np.random.default_rng(7)
    worst, active = 0.0, 0
    for _ in range(200):  # offsets up to ±2.7 (3σ): the soft limits (|z| ≤ 1) often violated
        q, c = rng.normal(size=n) * 3.0, rng.normal(size=g.shape[0]) * 0.9
        dense.resume(), tight.resume()
        (xd, _), (xt, _) = dense.solve(q, c), tight.solve(q, c)
        worst = max(worst, float(np.max(np.abs(xd - xt))))
        active += bool(np.any(dense._lam[n:] != 0.0))  # a soft row or a slack bound is active
        assert np.all(np.abs(xd) <= bound)
    assert worst <= 1e-5  # measured 8e-7 (in units of the normalised force, |ũ| ≤ 10)
    assert active > 100


def test_daqp_refuses_non_finite_data_and_recovers():
    ctrl = vehicle_controller()
    h, g, ns, n, bound = _corner_problem(ctrl)
    qp = DenseQp(h, g, ns, n, bound, ctrl.params)
    q, c = np.ones(n), np.zeros(g.shape[0])
    good, _ = qp.solve(q, c)
    q[3] = np.nan
    assert qp.solve(q, c)[0] is None  # a failure, which the coordination counts
    q[3] = 1.0
    again, _ = qp.solve(q, c)
    np.testing.assert_allclose(again, good, rtol=0, atol=DAQP_PRIMAL_TOL)


def test_dmpc_on_daqp_gives_the_plans_of_the_dmpc_on_tight_osqp_over_800_periods(recorded_states):
    assert len(recorded_states) == 800
    daqp = vehicle_controller(DmpcParams(qp_solver="daqp"))
    tight = vehicle_controller(DmpcParams(**TIGHT))
    default = vehicle_controller(DmpcParams(qp_solver="osqp"))
    d_tight, d_default, scale = [], [], 0.0
    for x0, w in recorded_states:
        a, b, c = daqp.solve(x0, w), tight.solve(x0, w), default.solve(x0, w)
        scale = max(scale, float(np.max(np.abs(a.plan))))
        d_tight.append(float(np.max(np.abs(a.plan - b.plan))))
        d_default.append(float(np.max(np.abs(a.plan - c.plan))))
        assert a.failures == 0
    # each QP exact (DAQP) or nearly (OSQP at 1e-9): the same coordination, the same plans
    assert max(d_tight) <= 1e-6 * scale  # measured 5e-8 of the largest force (850 N)
    # OSQP at its default 1e-4 moves the plans by its tolerance and carries that through the
    # warm starts: typically 1e-4 of the largest force
    assert np.median(d_default) <= 1e-3 * scale


def test_the_fmu_selects_the_corner_qps_solver_by_an_integer():
    p = DMPC_CONTROLLER_PARAMETERS["qp_solver"]
    assert p.kind == "Integer" and p.choices == QP_SOLVERS == ("osqp", "daqp")
    assert p.default == QP_SOLVERS.index(DmpcParams().qp_solver) == 1
    values = {name: q.default for name, q in DMPC_CONTROLLER_PARAMETERS.items()}
    for index, name in enumerate(QP_SOLVERS):
        assert dmpc_params_from_parameters(values | {"qp_solver": index}).qp_solver == name
    with pytest.raises(ValueError, match=r"qp_solver must be 0\.\.1 \(osqp, daqp\), got 2"):
        dmpc_params_from_parameters(values | {"qp_solver": 2})
    with pytest.raises(ValueError, match="qp_solver must be one of osqp, daqp"):
        DmpcParams(qp_solver="proxqp")
    ctrl = vehicle_controller(DmpcParams(qp_solver="osqp"))
    ctrl.solve(np.zeros(22), np.zeros(10))
    assert all(isinstance(q, SoftQp) for q in ctrl._corner_qps)
    ctrl = vehicle_controller()
    ctrl.solve(np.zeros(22), np.zeros(10))
    assert all(isinstance(q, DenseQp) for q in ctrl._corner_qps)


def test_the_coupled_system_on_daqp_gives_the_metrics_of_osqp_within_0_2_points():
    """const_20, the whole FMU system (Gauss-Seidel, 1 ms): the DMPC variant with its corner QPs
    on DAQP (the FMU's default) and on OSQP; each metric's difference as a share of the passive
    car's value, the unit of the README's and the paper's percentage changes."""
    from conftest import SSP_DIR

    from orchestrator.core.simulation import simulate
    from orchestrator.study.scenario_run import ScenarioRun

    spec = ScenarioRun(ssp=SSP_DIR / "IwmEv.ssp", scenario="const_20")
    passive = simulate(spec.replace(variant="Passive")).raise_for_status().metrics
    on = {
        s: simulate(spec.replace(overrides=(f"controller.qp_solver={i}",))) for i, s in enumerate(QP_SOLVERS)
    }
    assert all(r.status == "ok" for r in on.values())
    assert on["daqp"].metrics != on["osqp"].metrics  # the selector reached the FMU
    for key in ("bva_rms", "sd_rms", "tdl_rms", "roll_rms", "pitch_rms", "re_rms"):
        points = 100 * abs(on["daqp"].metrics[key] - on["osqp"].metrics[key]) / passive[key]
        assert points <= 0.2, (key, points)  # measured ≤ 0.03 points


def test_failed_daqp_qps_keep_the_plans_are_counted_and_replay_after_a_restore(recorded_states, monkeypatch):
    from fmus.models import dense_qp
    from fmus.slaves.state import dump_state, load_state

    monkeypatch.setattr(dense_qp, "DAQP_ITER_LIMIT", 2)  # two active-set changes: many QPs fail
    ctrl = vehicle_controller(DmpcParams(sd_max=0.004))
    for x0, w in recorded_states[:25]:
        ctrl.solve(x0, w)
    assert ctrl.qp_failures > 0
    copy = load_state(dump_state(ctrl))
    kept = 0
    for x0, w in recorded_states[25:60]:
        before = ctrl.plan.copy()
        a, b = ctrl.solve(x0, w), copy.solve(x0, w)
        assert np.array_equal(a.plan, b.plan) and (a.failures, a.qp_iterations) == (
            b.failures,
            b.qp_iterations,
        )
        if a.failures == 4 * a.iterations:  # every QP failed: the shifted plan, the safe action
            shifted = np.zeros_like(before)
            for i in range(0, len(before), 10):
                shifted[i : i + 9] = before[i + 1 : i + 10]
            np.testing.assert_array_equal(ctrl.plan, shifted)
            kept += bool(np.any(before != 0.0))
    assert ctrl.qp_failures == copy.qp_failures
    assert kept > 0  # periods where every QP failed and a plan of forces was kept


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_a_period_whose_data_overflow_gives_the_safe_action_and_counts(solver):
    ctrl = vehicle_controller(DmpcParams(qp_solver=solver))
    x0 = np.full(22, 1e-3)
    ctrl.solve(x0, np.zeros(10))
    plan = ctrl.plan.copy()
    sol = ctrl.solve(np.full(22, 1e306), np.zeros(10))  # finite, but the QP data overflow
    assert sol.failures == 4 and ctrl.qp_failures == 4
    assert np.all(np.isfinite(sol.plan)) and np.all(np.abs(sol.plan) <= ctrl.params.u_max)
    expected = np.zeros_like(plan)
    for i in range(0, len(plan), 10):
        expected[i : i + 9] = plan[i + 1 : i + 10]
    np.testing.assert_array_equal(ctrl.plan, expected)
