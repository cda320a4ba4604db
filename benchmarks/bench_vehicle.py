"""The vehicle per 1 ms macro step, compiled against plain Python, side by side in one process.

``python -m benchmarks vehicle``. The plain-Python path is a second copy of ``fmus.models``
imported with ``IWM_COSIM_PURE=1`` (:func:`fmus.models.jit.plain_copy`): same source, same
numbers (checked here over 10 s of const_20 and fishhook_20), interleaved in rounds so machine
load affects both alike. The FMU part uses build/fmus/VehicleRoad.fmu (``make fmus``). CPU time
(``time.process_time``), so a busy machine inflates it less than wall time.
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np

import fmus.models as compiled
import fmus.models.road
import fmus.models.scenario
import fmus.models.vehicle  # noqa: F401 - the compiled copy's submodules
from fmus.models import jit
from fmus.models.vertical import CORNERS

from .raw_fmu import initialised_slave

__all__ = ["main"]

H = 1e-3
FMU = Path(__file__).resolve().parents[1] / "build" / "fmus" / "VehicleRoad.fmu"
TORQUE = np.full(4, 20.0)
K_UEF = np.full(4, 2.25e6)


def _vehicle(pkg, scenario: str):
    v, r, s = pkg.vehicle, pkg.road, pkg.scenario
    return v.Vehicle(
        v.VehicleParams(), r.RoadProfile(r.RoadSpec(road_class="B")), s.PAPER_SCENARIOS[scenario]
    )


def _run(pkg, scenario: str, steps: int, record: bool = False):
    """CPU s per step of advance (with the FMU's interface-Jacobian UEF law) + outputs; states."""
    veh = _vehicle(pkg, scenario)
    f_act, out = np.zeros(4), np.empty(len(pkg.vehicle.OUTPUT_NAMES))
    states = []
    start = time.process_time()
    for k in range(steps):
        e = veh.ecc()
        veh.advance(k * H, H, TORQUE, f_act, pkg.vehicle.LinearUef(K_UEF * e, K_UEF, e))
        veh.outputs_into(out, f_act)
        if record:
            states.append(veh.state)
    return (time.process_time() - start) / steps, np.array(states)


def _time_fmu(steps: int) -> float:
    with initialised_slave(FMU) as (fmu, md, vr):
        ins = [vr[f"{b}_{c}"] for b in ("torque", "f_uef", "k_uef", "f_act") for c in CORNERS]
        outs = [v.valueReference for v in md.modelVariables if v.causality == "output"]
        values = [20.0] * 4 + [0.0] * 12
        fmu.setReal(ins, values)
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=H)  # kernels loaded (or compiled)
        fmu.getReal(outs)
        start = time.process_time()
        for k in range(1, steps + 1):
            fmu.setReal(ins, values)
            fmu.doStep(currentCommunicationPoint=k * H, communicationStepSize=H)
            fmu.getReal(outs)
        total = (time.process_time() - start) / steps
    return total


def main(rounds: int = 5) -> dict[str, float]:
    plain = jit.plain_copy()
    path = "numba" if jit.COMPILED else jit.REASON
    print(f"vehicle per 1 ms macro step (16 right-hand sides); compiled path: {path}")
    # same numbers: 10 s of each scenario on both paths
    for scenario in ("const_20", "fishhook_20"):
        _, a = _run(compiled, scenario, 10_000, record=True)
        _, b = _run(plain, scenario, 10_000, record=True)
        scale = np.maximum(np.max(np.abs(a), axis=0), np.finfo(float).tiny)
        rel = float(np.max(np.abs(a - b) / scale))
        print(f"  {scenario}: 10 s compiled vs plain, max |difference| / max |state| = {rel:.3g}"
              f" (bit-identical: {np.array_equal(a, b)})")  # fmt: skip
    times = {(p, s): [] for p in ("compiled", "plain") for s in ("const_20", "fishhook_20")}
    for _ in range(rounds):
        for scenario in ("const_20", "fishhook_20"):
            times[("compiled", scenario)].append(_run(compiled, scenario, 2000)[0])
            times[("plain", scenario)].append(_run(plain, scenario, 200)[0])
    med = {k: statistics.median(v) for k, v in times.items()}
    result = {}
    for scenario in ("const_20", "fishhook_20"):
        c, p = med[("compiled", scenario)], med[("plain", scenario)]
        result[scenario] = p / c
        print(
            f"  {scenario}: advance + outputs  compiled {c * 1e6:8.1f} us CPU   plain {p * 1e6:8.1f} us CPU"
            f"   plain/compiled x{p / c:.1f}"
        )
    if FMU.exists():
        fmu = _time_fmu(2000)
        c = med[("compiled", "const_20")]
        print(
            f"  FMU set/doStep/get all outputs, const_20: {fmu * 1e6:8.1f} us CPU (x{fmu / c:.2f} of model)"
        )
    else:
        print(f"FMU not built ({FMU}); run `make fmus` for the FMU timing")
    return result


if __name__ == "__main__":
    main()
