"""Hot paths of the road and tyre models, per call for 4 wheels (``python -m benchmarks road_tyre``).

The vehicle calls them at every Runge–Kutta stage: ~16 000 calls per simulated second at
0.25 ms RK4 steps, so the last column is the cost per simulated second. These are the public
array functions (a kernel call per wheel from Python); inside the vehicle the same kernels run
compiled without those calls (``bench_vehicle``).
"""

from __future__ import annotations

import timeit

import numpy as np

from fmus.models.road import RoadProfile, RoadSpec
from fmus.models.tyre import MagicFormula, slip, transient_slip_rates, tyre_forces

CALLS_PER_SIM_SECOND = 16_000


def _time(fn, number: int = 20_000, repeat: int = 5) -> float:
    """Best-of-``repeat`` time per call, s."""
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number


def main() -> None:
    road = RoadProfile(RoadSpec())
    mf = MagicFormula()
    wheelbase = 0.795 + 0.975
    kappa = np.array([0.01, 0.012, 0.009, 0.011])
    alpha = np.array([-0.02, -0.018, -0.01, -0.012])
    fz = np.array([2400.0, 2250.0, 1900.0, 2050.0])
    vx = np.full(4, 20.0)
    vy = np.array([0.3, 0.3, -0.1, -0.1])
    omega = np.full(4, 20.2 / 0.3)
    s = iter(np.linspace(10.0, 290.0, 10**7).tolist())

    rows = [
        ("RoadProfile.corner_heights", _time(lambda: road.corner_heights(next(s), wheelbase))),
        ("tyre_forces (4 wheels)", _time(lambda: tyre_forces(kappa, alpha, fz, mf))),
        ("slip (4 wheels)", _time(lambda: slip(vx, vy, omega, 0.3))),
        (
            "transient_slip_rates (4 wheels)",
            _time(lambda: transient_slip_rates(kappa, alpha, vx, vy, omega, 0.3, mf)),
        ),
    ]
    print(f"{'call':42s} {'µs/call':>9s} {'ms per simulated s':>19s}")
    for name, t in rows:
        print(f"{name:42s} {t * 1e6:9.2f} {t * CALLS_PER_SIM_SECOND * 1e3:19.1f}")
    build = _time(lambda: RoadProfile(RoadSpec()), number=3, repeat=3)
    print(f"RoadProfile(RoadSpec()) build (300 m, 0.02 m grid): {build * 1e3:.1f} ms")


if __name__ == "__main__":
    main()
