"""The linear full car in closed loop: the tuning and test harness of the controllers (not an FMU).

- :func:`simulate_linear`, a closed-loop harness: a linear plant discretised exactly at a fixed
  step, with a sampled controller in the loop;
- :func:`car_plant`, :func:`simulate_car`: the shared linear vertical model
  (``fmus.models.vertical.linear_model``) with the UEF as a linear negative stiffness, driving a
  scenario on a road with a sampled controller;
- :func:`car_metrics`: a run's RMS metrics, by the study's rule
  (:func:`orchestrator.study.metrics.compute_metrics`);
- :func:`dmpc_states`: the DMPC's states and disturbances at every sample of a closed-loop run.

Used by the benchmarks and the tests only: everything in ``fmus/models`` is bundled into every FMU,
and no FMU runs this harness.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fmus.models.control import LinearPlant, Measurement, SampleHold, zoh
from fmus.models.vertical import OUTPUTS

__all__ = [
    "UEF_STIFFNESS",
    "CarRun",
    "car_metrics",
    "car_plant",
    "dmpc_states",
    "simulate_car",
    "simulate_linear",
]

UEF_STIFFNESS = 2.25e6  # N/m, the UEF's slope near zero eccentricity (docs/design.md §12)


def simulate_linear(
    plant: LinearPlant,
    controller: Callable[[np.ndarray, np.ndarray, float], np.ndarray] | None,
    w: np.ndarray,
    dt: float,
    period: float,
    *,
    delay_steps: int = 1,
    x0: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Closed loop of a linear plant and a sampled controller, exact ZOH at ``dt`` (s).

    ``w``: (n_steps, n_w) disturbances, held over each step. ``controller(x, w_k, t) -> u`` is
    called at every sample instant ``k·period`` with the plant state and disturbance at that
    instant; its output is applied ``delay_steps`` plant steps later (1 = the one-macro-step
    delay of an FMU that computes in ``doStep``) and held until the next sample's output arrives.
    ``controller=None`` runs the passive plant (``u = 0``).

    Returns ``x`` (n_steps+1, n), ``u`` (n_steps, m) applied inputs, ``y`` (n_steps, p) outputs
    at the start of each step (with the input applied over that step), ``t`` (n_steps+1,).
    """
    w = np.asarray(w, dtype=float)
    n_steps = w.shape[0]
    n, m = plant.B.shape
    ad, bd = zoh(plant.A, np.hstack([plant.B, plant.Bw]), dt)
    bu, bw = bd[:, :m], bd[:, m:]
    x = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float).copy()
    clock = SampleHold(period)
    xs = np.empty((n_steps + 1, n))
    us = np.zeros((n_steps, m))
    ys = np.empty((n_steps, plant.C.shape[0]))
    xs[0] = x
    u_now = np.zeros(m)
    pending: list[tuple[int, np.ndarray]] = []  # (step index from which it applies, u)
    for k in range(n_steps):
        t = k * dt
        if controller is not None and clock.due(t, dt):
            pending.append((k + delay_steps, np.asarray(controller(x, w[k], t), dtype=float)))
        while pending and pending[0][0] <= k:
            u_now = pending.pop(0)[1]
        us[k] = u_now
        ys[k] = plant.C @ x + plant.D @ u_now + plant.Ew @ w[k]
        x = ad @ x + bu @ u_now + bw @ w[k]
        xs[k + 1] = x
    return {"x": xs, "u": us, "y": ys, "t": np.arange(n_steps + 1) * dt}


# -- the linear full car in closed loop ----------------------------------------------------------


def car_plant(k_uef: float = UEF_STIFFNESS, vehicle=None) -> tuple[LinearPlant, object]:
    """The shared linear vertical model (``fmus.models.vertical.linear_model``) with the UEF as a
    linear negative stiffness, ``f_uef = k_uef·(z_s − z_r)``, closed inside the plant.

    Returns the plant (inputs f_act; disturbances ``[z_g(4), a_x, a_y]``; outputs those of the
    linear model) and the linear model itself.
    """
    from fmus.models.vertical import linear_model

    lin = linear_model(vehicle)
    a, c = np.array(lin.A), np.array(lin.C)
    for i in range(4):
        xs = lin.corner_states(i)
        ecc = np.zeros(a.shape[0])  # the corner's relative eccentricity z_s − z_r
        ecc[xs.start + 1], ecc[xs.start + 3] = 1.0, -1.0
        a += k_uef * np.outer(lin.B_w[:, 4 + i], ecc)
        c += k_uef * np.outer(lin.E_w[:, 4 + i], ecc)
    keep = [0, 1, 2, 3, 8, 9]
    plant = LinearPlant(
        a, np.array(lin.B), np.array(lin.B_w)[:, keep], c, np.array(lin.D), np.array(lin.E_w)[:, keep]
    )
    return plant, lin


@dataclass(frozen=True)
class CarRun:
    """One closed-loop run of :func:`simulate_car`: time (s), outputs ``y`` (the linear model's
    OUTPUTS), applied forces ``u`` (N), states ``x``, and the steps of the analysis window."""

    t: np.ndarray
    y: np.ndarray
    u: np.ndarray
    x: np.ndarray
    window: slice
    k_t: np.ndarray


def simulate_car(
    controller: Callable[[Measurement, float], np.ndarray] | None,
    road,
    scenario,
    *,
    dt: float = 1e-3,
    period: float = 5e-3,
    k_uef: float = UEF_STIFFNESS,
    vehicle=None,
) -> CarRun:
    """The linear car (:func:`car_plant`) driving ``scenario`` on ``road`` with a sampled controller.

    ``road``: a ``RoadProfile``; ``scenario``: a ``fmus.models.scenario.Scenario`` (speed,
    distance, acceleration and analysis window; straight driving). The road is sampled along the
    travelled distance (front axle at ``scenario.distance(t)``, rear axle a wheelbase behind) and
    held over each step; the body gets ``a_x = dv/dt`` and the stators the links' load transfer of
    the longitudinal ground force ``m·a_x`` (``B_ground``), which the controller does not model.
    ``controller(meas, lookahead) -> f_act`` is called every ``period`` with what the FMU would get
    (``f_uef = k_uef·ecc``) and ``lookahead = dt``: its output applies one step later, as an FMU
    that computes in ``doStep``. ``controller=None``: passive.
    """
    plant, lin = car_plant(k_uef, vehicle)
    p = lin.params
    n_steps = int(round(scenario.duration / dt))
    t = np.arange(n_steps) * dt
    a_x = np.asarray(scenario.speed_rate(t), dtype=float)
    s = np.asarray(scenario.distance(t), dtype=float)
    zg = np.array([road.corner_heights(float(sk), p.wheelbase)[0] for sk in s])
    w = np.column_stack([zg, a_x, np.zeros(n_steps), p.m_total * a_x])
    plant = LinearPlant(
        plant.A,
        plant.B,
        np.hstack([plant.Bw, np.asarray(lin.B_ground)[:, :1]]),
        plant.C,
        plant.D,
        np.hstack([plant.Ew, np.zeros((plant.C.shape[0], 1))]),
    )
    ecc_rows = np.zeros((4, plant.A.shape[0]))
    for i in range(4):
        ecc_rows[i, 4 * i + 1], ecc_rows[i, 4 * i + 3] = 1.0, -1.0

    law = None
    if controller is not None:

        def law(x, wk, tk):
            meas = Measurement.from_vectors(x, np.concatenate([wk[:4], k_uef * (ecc_rows @ x), wk[4:6]]))
            return controller(meas, dt)

    out = simulate_linear(plant, law, w, dt, period, delay_steps=1)
    t0, t1 = scenario.analysis_window()
    window = slice(int(round(t0 / dt)), min(n_steps, int(round(t1 / dt))))
    return CarRun(t, out["y"], out["u"], out["x"], window, np.asarray(p.k_t))


def car_metrics(run: CarRun) -> dict[str, float]:
    """The study's metrics (:mod:`orchestrator.study.metrics`, its :func:`rms`) over the run's
    window (SI): ``bva_rms`` body vertical acceleration (m/s²), ``sd_rms`` suspension deflection,
    ``re_rms`` relative eccentricity (m), ``tdl_rms`` tyre dynamic load (N), the four corners
    pooled (the RMS of all four corners' samples together); ``pitch_rms``, ``roll_rms`` (rad);
    ``f_rms`` active force (N, pooled alike), ``f_max`` its largest magnitude; plus ``*_fl``
    front-left values."""
    from orchestrator.study.metrics import rms

    y = run.y[run.window]
    u = run.u[run.window]
    # OUTPUTS: per corner [susp_defl, ecc, tyre_defl], then az, pitch, roll
    sd, re, td = y[:, 0:12:3], y[:, 1:12:3], y[:, 2:12:3] * run.k_t
    return {
        "bva_rms": rms(y[:, OUTPUTS.index("az")]),
        "sd_rms": rms(sd),
        "tdl_rms": rms(td),
        "roll_rms": rms(y[:, OUTPUTS.index("roll")]),
        "pitch_rms": rms(y[:, OUTPUTS.index("pitch")]),
        "re_rms": rms(re),
        "f_rms": rms(u),
        "f_max": float(np.max(np.abs(u))) if u.size else 0.0,
        "sd_fl": rms(sd[:, 0]),
        "tdl_fl": rms(td[:, 0]),
        "re_fl": rms(re[:, 0]),
    }


def dmpc_states(ctrl, road, scenario) -> list[tuple[np.ndarray, np.ndarray]]:
    """The controller vectors ``(x0, w)`` the DMPC ``ctrl`` (``fmus.models.dmpc.vehicle_controller``)
    solves for at every sample of a closed-loop :func:`simulate_car` run (``x0`` predicted over the
    lookahead from the held move, as in the FMU), in sample order; deterministic."""
    out = []

    def law(meas, look):
        x0, w = ctrl.vectors(meas)
        x0 = ctrl.predict(x0, ctrl.u_held, w, look)
        out.append((x0, w))
        sol = ctrl.solve(x0, w)
        ctrl.u_held = sol.u
        return sol.u

    simulate_car(law, road, scenario)
    return out
