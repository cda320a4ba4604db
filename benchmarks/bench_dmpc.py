"""DMPC timing per control period: the four corner QPs over all coordination iterations against the
centralised QP of the same cost, measured side by side on the same states (``python -m benchmarks dmpc``).

States come from a closed-loop run of the linear-car harness (20 m/s, ISO 8608 class B). For each
state both controllers (each with its own warm start, as in closed loop) solve in turn; printed:
the whole controller call (coordination included) and OSQP's own solve time summed over the QPs.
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


def _osqp_time(ctrl) -> float:
    qps = (ctrl._corner_qps or []) + ([ctrl._central_qp] if ctrl._central_qp is not None else [])
    return sum(q.run_time for q in qps)


def main(seconds: float = 4.0) -> dict[str, float]:
    states = _states(seconds)
    dist = vehicle_controller()
    cent = vehicle_controller(DmpcParams(mode="centralised"))
    rows = []
    for x0, w in states:
        o0 = _osqp_time(dist)
        t0 = time.perf_counter()
        sd = dist.solve(x0, w)
        t1 = time.perf_counter()
        o1, c0 = _osqp_time(dist), _osqp_time(cent)
        t2 = time.perf_counter()
        sc = cent.solve(x0, w)
        t3 = time.perf_counter()
        rows.append((t1 - t0, o1 - o0, t3 - t2, _osqp_time(cent) - c0, sd.iterations, sd.cost / sc.cost))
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
        ("distributed, 4 corners, whole call", 0),
        ("distributed, OSQP time summed", 1),
        ("centralised, whole call", 2),
        ("centralised, OSQP time", 3),
    ):
        med, p99 = stats(col)
        print(f"{label:40s} {med:10.3f} {p99:10.3f}")
    ratio = np.median(a[:, 0]) / np.median(a[:, 2])
    print(f"distributed / centralised (median whole call): {ratio:.2f}")
    print(
        f"coordination iterations: mean {a[:, 4].mean():.2f}; cost ratio distributed/centralised: median "
        f"{np.median(a[:, 5]):.5f}, max {a[:, 5].max():.4f}"
    )
    return {
        "dist_median_ms": stats(0)[0],
        "dist_p99_ms": stats(0)[1],
        "cent_median_ms": stats(2)[0],
        "ratio": ratio,
    }


if __name__ == "__main__":
    main()
