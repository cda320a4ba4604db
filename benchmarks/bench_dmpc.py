"""DMPC timing per control period: the four corner QPs over all coordination iterations, on DAQP
(the default) and on OSQP, against the centralised QP of the same cost on OSQP (the reference),
measured side by side on the same states (``python -m benchmarks dmpc``).

States come from a closed-loop run of the linear-car harness (20 m/s, ISO 8608 class B). For each
state the three controllers (each with its own warm start, as in closed loop) solve in turn;
printed: the whole controller call (coordination included) and the solver's own time summed over
the QPs. Target (issue 26): the DMPC call on DAQP at most 1.0x the centralised OSQP call.
"""

from __future__ import annotations

import time

import numpy as np

from fmus.models.dmpc import DmpcParams, vehicle_controller
from fmus.models.road import RoadProfile, RoadSpec
from fmus.models.scenario import Scenario

from .linear_car import dmpc_states

__all__ = ["main"]


def _states(seconds: float) -> list[tuple[np.ndarray, np.ndarray]]:
    ctrl = vehicle_controller()
    road = RoadProfile(RoadSpec(length=40.0 + 20.0 * seconds))
    out = dmpc_states(ctrl, road, Scenario("bench", "constant", 20.0, 20.0, duration=1.0 + seconds))
    return out[int(1.0 / ctrl.params.period) :]  # after the 1 s lead-in


def _solver_time(ctrl) -> float:
    qps = (ctrl._corner_qps or []) + ([ctrl._central_qp] if ctrl._central_qp is not None else [])
    return sum(q.run_time for q in qps)


def main(seconds: float = 4.0) -> dict[str, float]:
    states = _states(seconds)
    dist = vehicle_controller(DmpcParams(qp_solver="daqp"))
    dist_osqp = vehicle_controller(DmpcParams(qp_solver="osqp"))
    cent = vehicle_controller(DmpcParams(mode="centralised"))
    rows = []
    for x0, w in states:
        row = []
        for ctrl in (dist, cent, dist_osqp):
            s0 = _solver_time(ctrl)
            t0 = time.perf_counter()
            sol = ctrl.solve(x0, w)
            t1 = time.perf_counter()
            row += [t1 - t0, _solver_time(ctrl) - s0, sol]
        sd, sc = row[2], row[5]
        rows.append((row[0], row[1], row[3], row[4], sd.iterations, sd.cost / sc.cost, row[6], row[7]))
    a = np.array(rows)
    ms = 1e3

    def stats(col):
        return np.median(a[:, col]) * ms, np.quantile(a[:, col], 0.99) * ms

    p = dist.params
    print(
        f"{len(a)} control periods, N = {p.horizon}, period {p.period * 1e3:g} ms, "
        f"up to {p.coord_iterations} coordination iterations"
    )
    print(f"{'per control period':40s} {'median ms':>10s} {'p99 ms':>10s}")
    for label, col in (
        ("distributed on DAQP, whole call", 0),
        ("distributed on DAQP, DAQP time summed", 1),
        ("distributed on OSQP, whole call", 6),
        ("distributed on OSQP, OSQP time summed", 7),
        ("centralised on OSQP, whole call", 2),
        ("centralised on OSQP, OSQP time", 3),
    ):
        med, p99 = stats(col)
        print(f"{label:40s} {med:10.3f} {p99:10.3f}")
    ratio = np.median(a[:, 0]) / np.median(a[:, 2])
    ratio_osqp = np.median(a[:, 6]) / np.median(a[:, 2])
    print(f"distributed on DAQP / centralised (median whole call): {ratio:.2f}   (target <= 1.0)")
    print(f"distributed on OSQP / centralised (median whole call): {ratio_osqp:.2f}")
    print(
        f"coordination iterations: mean {a[:, 4].mean():.2f}; cost ratio distributed/centralised: median "
        f"{np.median(a[:, 5]):.5f}, max {a[:, 5].max():.4f}"
    )
    return {
        "dist_median_ms": stats(0)[0],
        "dist_p99_ms": stats(0)[1],
        "cent_median_ms": stats(2)[0],
        "ratio": ratio,
        "dist_osqp_median_ms": stats(6)[0],
        "ratio_osqp": ratio_osqp,
    }


if __name__ == "__main__":
    main()
