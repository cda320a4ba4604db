"""DMPC model (fmus/models/dmpc.py): discretisation, QP against independent solutions, coordination,
constraints, safe action, closed loop in the linear-car harness."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are
from scipy.signal import cont2discrete

from benchmarks.linear_car import car_metrics, car_plant, dmpc_states, simulate_car
from fmus.models import jit
from fmus.models.control import Measurement, zoh
from fmus.models.dmpc import (
    CoupledSystem,
    DmpcController,
    DmpcParams,
    coupled_system,
    dare,
    fast_mode_filter,
    vehicle_controller,
)
from fmus.models.mpc import QP_SOLVERS
from fmus.models.road import RoadProfile, RoadSpec
from fmus.models.scenario import Scenario
from fmus.models.vertical import linear_model
from fmus.slaves.state import dump_state, load_state

# -- helpers ---------------------------------------------------------------------------------------


def random_system(rng, m=4, n=4, n5=6, nw=2, nw5=2, p=3, p5=3) -> CoupledSystem:
    """A random stable system with the block structure of eq. 29: A = −S + K with S block-diagonal
    positive definite and K skew with only corner-body blocks, so A + Aᵀ ≺ 0."""

    def spd(k, lo, hi):
        q, _ = np.linalg.qr(rng.standard_normal((k, k)))
        return q @ np.diag(rng.uniform(lo, hi, k)) @ q.T

    def skew(k, s):
        w = rng.standard_normal((k, k)) * s
        return w - w.T

    k = rng.standard_normal((m, n, n5)) * 10
    d5 = np.zeros((m, p5))
    d5[:, 0] = rng.standard_normal(m) * 0.3  # feedthrough only into a body output, as z̈_c
    return CoupledSystem(
        A_i=np.array([-spd(n, 1, 40) + skew(n, 60) for _ in range(m)]),
        A_i5=k,
        B_i=rng.standard_normal((m, n)),
        B_wi=rng.standard_normal((m, n, nw)),
        A_5=-spd(n5, 0.5, 10) + skew(n5, 10),
        A_5i=-np.transpose(k, (0, 2, 1)),
        B_5i=rng.standard_normal((m, n5)) * 0.3,
        B_w5=rng.standard_normal((n5, nw5)),
        C_i=rng.standard_normal((m, p, n)),
        C_i5=rng.standard_normal((m, p, n5)) * 0.5,
        D_i=np.zeros((m, p)),
        E_wi=rng.standard_normal((m, p, nw)) * 0.3,
        C_5=rng.standard_normal((p5, n5)),
        C_5i=rng.standard_normal((m, p5, n)) * 0.3,
        D_5i=d5,
        E_w5=np.zeros((p5, nw5)),
    )


LOOSE = dict(u_max=1e9, sd_max=1e9, tdl_max=1e12)  # no bound can be active
TIGHT_QP = dict(osqp_eps_abs=1e-9, osqp_eps_rel=1e-9, osqp_max_iter=50000)


def dp_plan(ctrl: DmpcController, x0: np.ndarray, w: np.ndarray) -> np.ndarray:
    """The unconstrained finite-horizon LQ optimum by dynamic programming (backward Riccati
    recursion on [x; w], w constant), independent of the condensed QP. Returns (M, N) forces in N.

    Discretisation by scipy's cont2discrete, terminal weight from scipy's DARE when it solves
    (else the project's doubling solver, itself checked against the Riccati residual below),
    terminal equilibrium from the continuous model."""
    prm, plant = ctrl.params, ctrl.plant
    nx, m = plant.B.shape
    nw = plant.Bw.shape[1]
    ad, bd_all, *_ = cont2discrete(
        (plant.A, np.hstack([plant.B, plant.Bw]), np.eye(nx), np.zeros((nx, m + nw))), prm.period, "zoh"
    )
    bd, bwd = bd_all[:, :m], bd_all[:, m:]
    msys = ctrl.system.M
    y_ref = np.concatenate([np.tile(prm.y_ref_corner, msys), prm.y_ref_body])
    wy = np.concatenate(
        [np.tile(np.array(prm.q_corner) * prm.omega_corner, msys), np.array(prm.q_body) * prm.omega_body]
    )
    wu = np.full(m, prm.r_corner * prm.omega_corner)
    c = plant.C / y_ref[:, None]
    d = plant.D * prm.u_ref / y_ref[:, None]
    e = plant.Ew / y_ref[:, None]
    b = bd * prm.u_ref
    q, s, r = c.T @ np.diag(wy) @ c, c.T @ np.diag(wy) @ d, d.T @ np.diag(wy) @ d + np.diag(wu)
    try:
        p_term = solve_discrete_are(ad, b, q, r, s=s)
    except (ValueError, np.linalg.LinAlgError):
        p_term = dare(ad, b, q, r, s)
    road = np.zeros(nw)
    road[0 : msys * ctrl.system.nw : ctrl.system.nw] = 1.0  # z_g of each corner
    x_ss_map = -np.linalg.solve(plant.A, plant.Bw * road)  # continuous equilibrium on the road
    # augmented state z = [x; w]
    a_h = np.block([[ad, bwd], [np.zeros((nw, nx)), np.eye(nw)]])
    b_h = np.vstack([b, np.zeros((nw, m))])
    c_h = np.hstack([c, e])
    t = np.hstack([np.eye(nx), -x_ss_map])
    p_k = t.T @ p_term @ t
    gains = []
    for _ in range(prm.horizon):
        qxx = c_h.T @ np.diag(wy) @ c_h + a_h.T @ p_k @ a_h
        quu = d.T @ np.diag(wy) @ d + np.diag(wu) + b_h.T @ p_k @ b_h
        qux = d.T @ np.diag(wy) @ c_h + b_h.T @ p_k @ a_h
        k = np.linalg.solve(quu, qux)
        p_k = qxx - qux.T @ k
        p_k = 0.5 * (p_k + p_k.T)
        gains.append(k)
    z = np.concatenate([x0, w])
    plan = []
    for k in reversed(gains):
        u = -k @ z
        plan.append(u * prm.u_ref)
        z = a_h @ z + b_h @ u
    return np.array(plan).T


def short_run_states(n_samples: int = 60):
    """Controller states and disturbances of a short closed-loop 20 m/s run (deterministic)."""
    road = RoadProfile(RoadSpec(length=120.0))
    scenario = Scenario("short", "constant", 20.0, 20.0, duration=1.0 + n_samples * 5e-3)
    return dmpc_states(vehicle_controller(), road, scenario)[-n_samples:]


@pytest.fixture(scope="module")
def states():
    return short_run_states()


# -- discretisation and model ----------------------------------------------------------------------


def test_zoh_equals_scipy_and_is_stable_where_euler_is_not():
    rng = np.random.default_rng(3)
    a, b = rng.standard_normal((5, 5)), rng.standard_normal((5, 2))
    ad, bd = zoh(a, b, 0.01)
    ad2, bd2, *_ = cont2discrete((a, b, np.eye(5), np.zeros((5, 2))), 0.01, "zoh")
    np.testing.assert_allclose(ad, ad2, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(bd, bd2, rtol=1e-12, atol=1e-14)
    # the vehicle with the UEF stiffness, at the 5 ms period: the paper's I + τA diverges
    ctrl = vehicle_controller()
    tau = ctrl.params.period
    assert max(abs(np.linalg.eigvals(np.eye(22) + tau * ctrl.plant.A))) > 1.5
    assert max(abs(np.linalg.eigvals(ctrl.problem.ad))) < 1.0


def test_decomposition_reassembles_the_shared_linear_model():
    lin = linear_model()
    full = coupled_system(lin).full()
    for mine, theirs in ((full.A, lin.A), (full.B, lin.B), (full.C, lin.C), (full.D, lin.D)):
        np.testing.assert_array_equal(mine, theirs)
    perm = [i + 4 * k for i in range(4) for k in range(2)] + [8, 9]  # corner-major [z_g, f_uef] per corner
    np.testing.assert_array_equal(full.Bw, np.asarray(lin.B_w)[:, perm])
    np.testing.assert_array_equal(full.Ew, np.asarray(lin.E_w)[:, perm])


def test_uef_linearisation_reproduces_the_plant_derivative():
    """The prediction model (UEF stiffness in A, F_u shifted) gives the same ẋ as the linear model
    fed the UEF ``f0 + k_e·(ecc − ecc0)`` at any state."""
    k_e = 2.25e6
    ctrl = vehicle_controller(DmpcParams(k_uef=k_e, uef_residual=True))
    lin = linear_model()
    rng = np.random.default_rng(7)
    x = rng.standard_normal(22) * 1e-3
    zg, f0, axy = rng.standard_normal(4) * 1e-2, rng.standard_normal(4) * 100, rng.standard_normal(2)
    meas = Measurement.from_vectors(x, np.concatenate([zg, f0, axy]))
    x_m, w_m = ctrl.vectors(meas)
    ecc = x[1:16:4] - x[3:16:4]
    xdot_ctrl = ctrl.plant.A @ x_m + ctrl.plant.Bw @ w_m
    np.testing.assert_allclose(
        xdot_ctrl, lin.A @ x + lin.B_w @ np.concatenate([zg, f0, axy]), rtol=1e-9, atol=1e-9
    )
    # and at a moved state the stiffness acts: f_uef = f0 + k_e·(ecc(x2) − ecc(x))
    x2 = x + rng.standard_normal(22) * 1e-4
    ecc2 = x2[1:16:4] - x2[3:16:4]
    f2 = f0 + k_e * (ecc2 - ecc)
    np.testing.assert_allclose(
        ctrl.plant.A @ x2 + ctrl.plant.Bw @ w_m,
        lin.A @ x2 + lin.B_w @ np.concatenate([zg, f2, axy]),
        rtol=1e-9,
        atol=1e-6,
    )
    # the harness plant closes the same loop (f_uef = k_e·ecc)
    plant, _ = car_plant(k_e)
    np.testing.assert_allclose(plant.A, ctrl.plant.A, rtol=1e-12, atol=1e-9)


def test_doubling_dare_solves_the_riccati_equation():
    ctrl = vehicle_controller()
    pb, prm = ctrl.problem, ctrl.params
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((6, 6)) * 0.35, rng.standard_normal((6, 2))
    c, d = rng.standard_normal((3, 6)), rng.standard_normal((3, 2))
    q, s, r = c.T @ c, c.T @ d, d.T @ d + np.eye(2)
    np.testing.assert_allclose(dare(a, b, q, r, s), solve_discrete_are(a, b, q, r, s=s), rtol=1e-9, atol=1e-9)
    # on the vehicle (where QZ can fail): the residual of the equation vanishes, the loop is stable
    p = pb.P
    bn = pb.bd * prm.u_ref
    plant = ctrl.plant
    y_ref = np.concatenate([np.tile(prm.y_ref_corner, 4), prm.y_ref_body])
    wy = np.concatenate(
        [np.tile(np.array(prm.q_corner) * prm.omega_corner, 4), np.array(prm.q_body) * prm.omega_body]
    )
    cn, dn = plant.C / y_ref[:, None], plant.D * prm.u_ref / y_ref[:, None]
    q, s = cn.T @ np.diag(wy) @ cn, cn.T @ np.diag(wy) @ dn
    r = dn.T @ np.diag(wy) @ dn + prm.r_corner * prm.omega_corner * np.eye(4)
    gain = np.linalg.solve(bn.T @ p @ bn + r, bn.T @ p @ pb.ad + s.T)
    residual = pb.ad.T @ p @ pb.ad - p - (pb.ad.T @ p @ bn + s) @ gain + q
    assert np.max(np.abs(residual)) <= 1e-8 * np.max(np.abs(p))
    assert max(abs(np.linalg.eigvals(pb.ad - bn @ gain))) < 1.0


# -- the QP against independent solutions ----------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1])
def test_unconstrained_qp_equals_closed_form_lq_random_system(seed):
    rng = np.random.default_rng(seed)
    params = DmpcParams(
        y_ref_body=(1.0, 1.0, 1.0),
        y_ref_corner=(1.0, 1.0, 1.0),
        u_ref=1.0,
        k_uef=0.0,
        horizon=6,
        **LOOSE,
        **TIGHT_QP,
    )
    ctrl = DmpcController(random_system(rng), params, tyre_stiffness=1.0)
    x0, w = rng.standard_normal(22), rng.standard_normal(10)
    expected = dp_plan(ctrl, x0, w)
    scale = np.max(np.abs(expected))
    central = ctrl.solve(x0, w, mode="centralised")
    np.testing.assert_allclose(central.plan, expected, atol=1e-5 * scale)
    ctrl = DmpcController(ctrl.base_system, replace(params, coord_tol=0.0), tyre_stiffness=1.0)
    dist = ctrl.solve(x0, w, mode="distributed", iterations=3000)
    np.testing.assert_allclose(dist.plan, expected, atol=1e-4 * scale)


def test_unconstrained_qp_equals_closed_form_lq_vehicle(states):
    ctrl = vehicle_controller(DmpcParams(**LOOSE, **TIGHT_QP))
    for x0, w in states[::20]:
        expected = dp_plan(ctrl, x0, w)
        ctrl.reset()
        got = ctrl.solve(x0, w, mode="centralised").plan
        np.testing.assert_allclose(got, expected, atol=1e-5 * np.max(np.abs(expected)))
        gains = ctrl.unconstrained_gains()
        np.testing.assert_allclose(
            -gains[0] @ x0 - gains[1] @ w, expected[:, 0], atol=1e-6 * np.max(np.abs(expected))
        )


@pytest.mark.parametrize("mode", ["centralised", "distributed"])
def test_force_bound_holds_and_is_active(states, mode):
    """A tight |F_a| ≤ u_max binds; no force exceeds it; the centralised solution satisfies the
    box-constrained KKT conditions of the condensed problem."""
    u_max = 60.0
    ctrl = vehicle_controller(
        DmpcParams(
            u_max=u_max, sd_max=1.0, tdl_max=1e5, osqp_eps_abs=1e-7, osqp_eps_rel=1e-7, osqp_max_iter=50_000
        )
    )
    active = 0
    for x0, w in states:
        sol = ctrl.solve(x0, w, mode=mode)
        assert np.all(np.abs(sol.plan) <= u_max)
        active += int(np.sum(np.isclose(np.abs(sol.plan), u_max, rtol=1e-6)))
        if mode == "centralised":
            pb = ctrl.problem
            u = ctrl.plan
            grad = pb.H @ u + pb.gradient(x0, w)
            inner = np.abs(u) < pb.u_bound * (1 - 1e-6)
            assert np.max(np.abs(grad[inner]), initial=0.0) <= 2e-3 * max(1.0, np.max(np.abs(grad)))
            # at an active bound the gradient points outwards (descent would leave the box)
            assert np.all(grad[~inner] * np.sign(u[~inner]) <= 1e-3 * max(1.0, np.max(np.abs(grad))))
    assert active > len(states)  # the bound really binds


def test_soft_deflection_limit_reduces_the_predicted_violation(states):
    # The force bound is loosened so that it does not decide the test: at 2000 N it is active
    # when halving this state's worst deflection, and then caps what any SD penalty can remove.
    loose = vehicle_controller(DmpcParams(sd_max=1.0, u_max=1e5))
    x0, w = max(states, key=lambda s: float(np.max(np.abs(loose.problem.constraint_offset(s[0], s[1])))))
    free = loose.solve(x0, w, mode="centralised")
    pb = loose.problem

    def worst_sd(ctrl, sol):  # predicted |z_b − z_s| over the horizon, m, by simulating the plan
        ad, bd, bwd = pb.ad, pb.bd, pb.bwd
        x, out = x0.copy(), []
        for j in range(pb.N):
            x = ad @ x + bd @ sol.plan[:, j] + bwd @ w
            out.append(ctrl.plant.C[[0, 3, 6, 9]] @ x)
        return np.max(np.abs(out))

    sd_free = worst_sd(loose, free)
    limit = 0.5 * sd_free
    tight = vehicle_controller(DmpcParams(sd_max=limit, u_max=1e5))
    sd_tight = worst_sd(tight, tight.solve(x0, w, mode="centralised"))
    assert sd_tight < sd_free
    assert sd_tight - limit < 0.25 * (sd_free - limit)  # most of the violation is removed


# -- coordination ----------------------------------------------------------------------------------


def test_plain_jacobi_diverges_and_the_relaxed_exchange_contracts():
    ctrl = vehicle_controller()
    h = ctrl.problem.H
    d = np.zeros_like(h)
    for b in ctrl._blocks:
        d[b, b] = h[b, b]
    plain = np.eye(h.shape[0]) - np.linalg.solve(d, h)  # ũ ← ũ + (ũ* − ũ), unconstrained
    assert max(abs(np.linalg.eigvals(plain))) > 1.0
    lo, hi = ctrl.jacobi_spectrum
    assert hi > 2.0  # why plain Jacobi diverges: some direction is seen by all corners at once
    assert ctrl.contraction < 1.0


def test_distributed_iteration_converges_monotonically_to_the_centralised_plan(states):
    ctrl = vehicle_controller(
        DmpcParams(coord_tol=0.0, osqp_eps_abs=1e-8, osqp_eps_rel=1e-8, osqp_max_iter=20000)
    )
    x0, w = states[30]
    central = ctrl.solve(x0, w, mode="centralised")
    costs, errors = [], []
    for k in (1, 2, 4, 8, 16, 64, 400):
        ctrl.reset()  # same cold start each time: cost after k iterations
        sol = ctrl.solve(x0, w, iterations=k)
        costs.append(sol.cost)
        errors.append(np.max(np.abs(sol.plan - central.plan)))
    assert all(b <= a * (1 + 1e-9) for a, b in zip(costs, costs[1:], strict=False))
    assert costs[-1] == pytest.approx(central.cost, rel=1e-6)
    assert errors[-1] < 1e-3 * np.max(np.abs(central.plan))


def test_distributed_cost_within_5_percent_of_centralised(states):
    dist = vehicle_controller()
    cent = vehicle_controller(DmpcParams(mode="centralised"))
    ratios = []
    for x0, w in states:
        jd, jc = dist.solve(x0, w).cost, cent.solve(x0, w).cost
        assert jd >= jc * (1 - 1e-3)  # the centralised QP is the optimum (up to its tolerance)
        ratios.append(jd / jc)
    assert max(ratios) <= 1.05


# -- safe action, determinism, parameters ----------------------------------------------------------


def test_failed_qps_give_the_shifted_plan_and_are_counted(states):
    x0, w = states[10]
    ctrl = vehicle_controller(DmpcParams(qp_solver="osqp", osqp_max_iter=1, coord_iterations=3))
    plan = np.linspace(-1.0, 1.0, 40)  # a known previous plan (normalised, corner-major)
    ctrl.plan = plan.copy()
    sol = ctrl.solve(x0, w)
    expected = np.zeros((4, 10))
    expected[:, :-1] = plan.reshape(4, 10)[:, 1:]
    np.testing.assert_allclose(sol.plan, expected * ctrl.params.u_ref)
    assert sol.failures >= 4 and ctrl.qp_failures == sol.failures
    # a non-finite measurement: the shifted plan again, counted, no NaN
    bad = Measurement.from_vectors(np.full(22, np.nan), np.zeros(10))
    u = ctrl.control(bad)
    assert np.all(np.isfinite(u)) and ctrl.qp_failures == sol.failures + 1
    np.testing.assert_allclose(u, expected[:, 1] * ctrl.params.u_ref)


def test_same_inputs_give_bit_identical_outputs(states):
    a, b = vehicle_controller(), vehicle_controller()
    for x0, w in states[:20]:
        sa, sb = a.solve(x0, w), b.solve(x0, w)
        assert (
            np.array_equal(sa.plan, sb.plan) and sa.cost == sb.cost and sa.qp_iterations == sb.qp_iterations
        )


# the hot path (compiled kernels, OSQP's extension called directly) against what it must equal
FAILING = dict(qp_solver="osqp", osqp_max_iter=40, sd_max=0.004)  # some OSQP QPs fail, soft limits active


def _run(ctrl, states):
    out = [ctrl.solve(x0, w) for x0, w in states]
    return (
        np.array([s.plan for s in out]),
        np.array([s.cost for s in out]),
        [(s.iterations, s.qp_iterations, s.failures) for s in out],
    )


@pytest.mark.parametrize("mode", ["distributed", "centralised"])
def test_compiled_and_plain_python_controllers_agree(states, mode):
    plain = jit.plain_copy().dmpc  # the same source as plain Python (IWM_COSIM_PURE=1)
    for extra in ({}, FAILING):
        a = _run(vehicle_controller(DmpcParams(mode=mode, **extra)), states)
        b = _run(plain.vehicle_controller(plain.DmpcParams(mode=mode, **extra)), states)
        assert a[2] == b[2]  # the same OSQP iterations, coordination iterations and failures
        assert np.max(np.abs(a[0] - b[0])) <= 1e-12 * np.max(np.abs(a[0]))
        np.testing.assert_allclose(a[1], b[1], rtol=1e-12, atol=0)
        if extra:
            assert sum(f for *_, f in a[2]) > 0


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_a_restored_controller_continues_bit_for_bit_beside_the_original(states, solver):
    # an FMU state (of a restored controller): OSQP and DAQP are rebuilt from their setup data (and
    # DAQP's active set), the corner QPs' data stay rows of the stacked arrays, the original's
    # workspace stays its own. OSQP with failing QPs; DAQP with its soft limits active.
    ctrl = vehicle_controller(DmpcParams(**(FAILING | {"qp_solver": solver})))
    _run(ctrl, states[:25])
    copy = load_state(dump_state(load_state(dump_state(ctrl))))
    for x0, w in states[25:]:
        sa, sb = ctrl.solve(x0, w), copy.solve(x0, w)
        assert np.array_equal(sa.plan, sb.plan) and sa.cost == sb.cost
        assert (sa.qp_iterations, sa.failures) == (sb.qp_iterations, sb.failures)
    assert ctrl.qp_failures == copy.qp_failures
    assert ctrl.qp_failures > 0 or solver == "daqp"


def test_the_cost_equals_the_predicted_outputs_weighted(states):
    """J from the period's data (one compiled call) against eq. 32 evaluated on the predicted
    outputs, terminal deviation and soft-limit violations directly."""
    ctrl = vehicle_controller(DmpcParams(sd_max=0.004))
    pb, prm = ctrl.problem, ctrl.params
    r_weight = np.diag(pb.H - pb.Yu.T @ (pb.y_weight[:, None] * pb.Yu) - pb.Tu.T @ pb.P @ pb.Tu)
    violated = 0
    for x0, w in states[::6]:
        sol = ctrl.solve(x0, w)
        plan = ctrl.plan
        g, z0, free = pb.period_data(x0, w)
        assert np.array_equal(g, pb.gradient(x0, w)) and np.array_equal(z0, pb.constraint_offset(x0, w))
        assert free == pb.free_cost(x0, w)
        y = pb.Yx @ x0 + pb.Yw @ w + pb.Yu @ plan
        t = pb.Tx @ x0 + pb.Tw @ w + pb.Tu @ plan
        z = (pb.Zx @ x0 + pb.Zw @ w + pb.Zu @ plan).reshape(-1, pb.N)
        s = np.maximum(0.0, np.max(np.abs(z), axis=1) - 1.0)
        violated += bool(s.any())
        j = y @ (pb.y_weight * y) + plan @ (r_weight * plan) + t @ pb.P @ t
        j += prm.soft_quadratic * s @ s + 2 * prm.soft_linear * s.sum()
        assert sol.cost == pytest.approx(j, rel=1e-9) and sol.cost == ctrl.cost(plan, x0, w)
    assert violated > 0


def test_parameters_are_validated():
    with pytest.raises(TypeError):
        DmpcParams(horizn=5)
    for bad in (
        dict(period=0.0),
        dict(horizon=0),
        dict(u_max=-1.0),
        dict(terminal="x"),
        dict(mode="x"),
        dict(fast_mode_filter=1.5),
        dict(fast_mode_filter=-0.1),
        dict(fast_mode_cutoff=0.0),
        dict(fast_mode_cutoff=math.inf),
    ):
        with pytest.raises(ValueError):
            DmpcParams(**bad)
    with pytest.raises(ValueError):
        replace(DmpcParams(), y_ref_body=(1.0, 0.0, 1.0))


# -- fast-mode measurement filter ------------------------------------------------------------------


@pytest.fixture(scope="module")
def vehicle_filter():
    ctrl = vehicle_controller()
    return ctrl, fast_mode_filter(ctrl.plant, ctrl.params.fast_mode_cutoff)


def test_fast_filter_projects_on_the_four_stator_rotor_modes(vehicle_filter):
    ctrl, f = vehicle_filter
    a = ctrl.plant.A
    lam, vec = np.linalg.eig(a)
    fast = np.abs(lam) > 2 * math.pi * ctrl.params.fast_mode_cutoff
    assert f.n_fast == 8 == int(fast.sum())  # four lightly damped complex pairs
    freq = np.abs(lam[fast]) / (2 * math.pi)
    assert np.all((freq > 50) & (freq < 120)), freq  # the ≈69 Hz stator-rotor modes, nothing else
    scale = np.linalg.norm(f.P)
    assert np.allclose(f.P @ f.P, f.P, atol=1e-9 * scale)
    assert np.allclose(f.P @ a, a @ f.P, atol=1e-9 * scale * np.linalg.norm(a))
    # eigenvectors: kept whole on the fast modes, annihilated on the slow ones
    assert np.allclose(f.P @ vec[:, fast], vec[:, fast], atol=1e-8)
    assert np.allclose(f.P @ vec[:, ~fast], 0.0, atol=1e-8)


def _term_scale(f, x, u, w) -> np.ndarray:
    """Per state, the size of the terms the filter sums (|P||x| + |Ru||u| + |Rw||w|): the scale
    of its round-off where they cancel, whatever BLAS kernel the machine picks."""
    return np.abs(f.P) @ np.abs(x) + np.abs(f.Ru) @ np.abs(u) + np.abs(f.Rw) @ np.abs(w)


def test_fast_filter_keeps_equilibria_and_slow_part_and_is_off_at_zero(vehicle_filter):
    ctrl, f = vehicle_filter
    plant = ctrl.plant
    rng = np.random.default_rng(11)
    u, w = rng.standard_normal(plant.B.shape[1]) * 500, rng.standard_normal(plant.Bw.shape[1]) * 1e-2
    x_eq = -np.linalg.solve(plant.A, plant.B @ u + plant.Bw @ w)
    tol_eq = 1e-10 * _term_scale(f, x_eq, u, w)  # the terms cancel: P x_eq = -(Ru u + Rw w)
    assert np.all(tol_eq < 1e-3 * np.max(np.abs(x_eq)))  # still far below the state's own size
    for gamma in (0.3, 0.9, 1.0):
        assert np.all(np.abs(f.apply(x_eq, u, w, gamma) - x_eq) <= gamma * tol_eq)
    x = x_eq + rng.standard_normal(plant.A.shape[0]) * 1e-3
    slow = np.eye(plant.A.shape[0]) - f.P
    full = f.apply(x, u, w, 1.0)
    scale = _term_scale(f, x, u, w)
    # the slow modes untouched: (I - P)(P x + Ru u + Rw w) = 0
    assert np.all(np.abs(slow @ full - slow @ x) <= 1e-10 * (np.abs(slow) @ (np.abs(x) + scale)))
    # the fast part at its quasi-static value
    assert np.all(np.abs(f.P @ (full - x_eq)) <= 1e-10 * (np.abs(f.P) @ (np.abs(full) + np.abs(x_eq))))
    # linear in γ
    assert np.all(np.abs(f.apply(x, u, w, 0.4) - (x + 0.4 * (full - x))) <= 1e-12 * (np.abs(x) + scale))
    assert f.apply(x, u, w, 0.0) is x


@pytest.mark.parametrize("gamma", [0.0, 0.5, 1.0])
def test_controller_ignores_stator_rotor_ringing_in_proportion_to_gamma(gamma):
    """A measured state = road equilibrium + ringing of a stator-rotor mode (0.1 mm of
    eccentricity): with γ = 1 the controller acts as if it did not ring, with γ = 0 it answers the
    ringing, in between with (1 − γ) of that answer (checked on the centralised QP, which is
    linear in the state while no bound is active; the distributed iteration is not exactly)."""
    ref = vehicle_controller()
    plant = ref.plant
    lam, vec = np.linalg.eig(plant.A)
    fast = np.flatnonzero(np.abs(lam) > 2 * math.pi * ref.params.fast_mode_cutoff)
    ring = np.real(vec[:, fast[0]] * (1 + 1j))
    ecc = ring[1:16:4] - ring[3:16:4]  # z_s − z_r per corner
    ring *= 1e-4 / np.max(np.abs(ecc))
    w_meas = np.concatenate([[0.01, -0.005, 0.003, 0.0], np.zeros(4), [0.5, 0.0]])
    _, w = ref.vectors(Measurement.from_vectors(np.zeros(22), w_meas))
    x_eq = -np.linalg.solve(plant.A, plant.Bw @ w)  # forces start at 0

    def forces(g, x):
        ctrl = vehicle_controller(DmpcParams(**TIGHT_QP, fast_mode_filter=g, mode="centralised"))
        return ctrl.control(Measurement.from_vectors(x, w_meas))

    calm = forces(gamma, x_eq)
    answer = forces(0.0, x_eq + ring) - forces(0.0, x_eq)
    assert np.max(np.abs(answer)) > 5.0  # N: unfiltered, the ringing moves the forces
    moved = forces(gamma, x_eq + ring) - calm
    assert np.allclose(moved, (1 - gamma) * answer, atol=1e-3 * np.max(np.abs(answer))), (moved, answer)
    if gamma == 1.0:  # nor does the distributed controller
        a, b = (vehicle_controller(DmpcParams(fast_mode_filter=1.0)) for _ in range(2))
        a_f = a.control(Measurement.from_vectors(x_eq + ring, w_meas))
        b_f = b.control(Measurement.from_vectors(x_eq, w_meas))
        assert np.max(np.abs(a_f - b_f)) < 1e-3 * np.max(np.abs(answer))


def test_fast_filter_is_identity_without_fast_modes():
    rng = np.random.default_rng(5)
    plant = random_system(rng).full()
    f = fast_mode_filter(plant, cutoff_hz=1e6)
    x = rng.standard_normal(plant.A.shape[0])
    assert f.n_fast == 0
    assert np.array_equal(f.apply(x, np.ones(plant.B.shape[1]), np.ones(plant.Bw.shape[1]), 1.0), x)


# -- closed loop -----------------------------------------------------------------------------------


def test_closed_loop_lowers_body_acceleration_and_eccentricity():
    road = RoadProfile(RoadSpec(length=120.0))
    scenario = Scenario("short", "constant", 20.0, 20.0, duration=3.0)  # metrics over [1, 3] s
    passive = car_metrics(simulate_car(None, road, scenario))
    ctrl = vehicle_controller()
    active = car_metrics(simulate_car(ctrl.control, road, scenario))
    assert active["bva_rms"] < 0.95 * passive["bva_rms"]
    assert active["re_rms"] < passive["re_rms"]
    assert active["f_max"] <= ctrl.params.u_max
    assert ctrl.qp_failures == 0
    assert math.isfinite(active["sd_rms"])


def test_measured_uef_is_used_only_as_a_residual_on_request():
    """By default the plan depends on the UEF only through the model's negative stiffness (the
    measured f_uef, aliased 2·f_e content included, is ignored); with ``uef_residual`` it moves."""
    rng = np.random.default_rng(3)
    x = rng.standard_normal(22) * 1e-3
    zg, axy = rng.standard_normal(4) * 1e-2, np.zeros(2)
    forces = [np.zeros(4), np.array([300.0, -200.0, 150.0, -250.0])]
    for residual, should_move in ((False, False), (True, True)):
        plans = []
        for f in forces:
            ctrl = vehicle_controller(DmpcParams(uef_residual=residual))
            plans.append(ctrl.control(Measurement.from_vectors(x, np.concatenate([zg, f, axy]))))
        moved = np.max(np.abs(plans[1] - plans[0]))
        assert (moved > 1.0) == should_move, (residual, moved)


def test_bad_fmu_parameter_value_names_the_fmu_parameter():
    from fmus.models.dmpc import DMPC_PARAMETERS, dmpc_params_from_parameters
    from fmus.slaves.dmpc_controller import PARAMETERS as _PARAMS

    assert set(_PARAMS) == set(DMPC_PARAMETERS)
    good = {}
    d = DmpcParams()
    for name, (field, _kind) in DMPC_PARAMETERS.items():
        value = getattr(d, field[0])[field[1]] if isinstance(field, tuple) else getattr(d, field)
        selectors = {"mode": d.mode == "centralised", "terminal": d.terminal == "lqr"}
        selectors["qp_solver"] = QP_SOLVERS.index(d.qp_solver)
        good[name] = selectors.get(field, value)
    assert dmpc_params_from_parameters(good) == replace(d, osqp_eps_rel=d.osqp_eps_abs)
    for name, bad, field in (("fast_filter", 2.0, "fast_mode_filter"), ("horizon", 0, "horizon")):
        with pytest.raises(ValueError, match=rf"{field}.*\(FMU parameter {name}\)$"):
            dmpc_params_from_parameters(good | {name: bad})


def test_a_ctrl_c_that_osqp_took_for_itself_is_passed_on_to_the_host(monkeypatch):
    """OSQP handles SIGINT while it solves and ends the solve 'interrupted': the user's Ctrl-C
    must still reach the host (the orchestrator acts on it between steps), not vanish."""
    import signal
    from types import SimpleNamespace

    from fmus.models import qp

    solver = qp.SoftQp(np.eye(2), np.ones((1, 2)), 1, 1, 1.0, DmpcParams())
    solver.q[:] = 1.0
    assert solver.solve_prepared()[0] is not None  # a real solve first
    seen = []
    previous = signal.signal(signal.SIGINT, lambda s, f: seen.append(s))
    try:
        solver._info = SimpleNamespace(status_val=int(qp.osqp.SolverStatus.OSQP_SIGINT), run_time=0.0, iter=3)
        solver._core = SimpleNamespace(update_data_vec=lambda *a: None, solve=lambda: None)
        x, iters = solver.solve_prepared()
        assert seen == [signal.SIGINT] and x is None and iters == 3
        solver._info.status_val = int(qp.osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
        solver.solve_prepared()
        assert seen == [signal.SIGINT]  # a solve that was not interrupted raises nothing
    finally:
        signal.signal(signal.SIGINT, previous)
