"""Time per 1 ms macro step of the drive: the model's ``advance`` and the FMU's doStep, side by side.

``python -m benchmarks drive``. The FMU part uses build/fmus/DpccDrive.fmu (``make fmus``).
"""

from __future__ import annotations

import time
from pathlib import Path

from fmus.models.drive import DpccDriveModel, DriveParams

from .raw_fmu import initialised_slave

__all__ = ["main"]

H = 1e-3
STEPS = 3000
FMU = Path(__file__).resolve().parents[1] / "build" / "fmus" / "DpccDrive.fmu"


def _inputs(k: int) -> tuple[float, float, float, float]:
    t = k * H
    v = min(t, 5.0)  # accelerating at 1 m/s2, as in the 0-5 m/s scenario
    return t, v, v - 0.002, (v - 0.002) / 0.3


def _time_model(read_outputs: bool) -> float:
    drive = DpccDriveModel(DriveParams())
    start = time.perf_counter()
    for k in range(STEPS):
        t, v_ref, vx, omega = _inputs(k)
        drive.advance(t, H, v_ref, vx, omega)
        if read_outputs:
            drive.outputs  # noqa: B018 - the FMU computes its outputs when they are read
    return (time.perf_counter() - start) / STEPS


def _time_fmu() -> tuple[float, float]:
    """(time per full macro step with set/doStep/get, time of doStep alone), s."""
    with initialised_slave(FMU) as (fmu, _md, vr):
        ins = [vr[n] for n in ("v_ref", "vx", "omega")]
        outs = [vr[n] for n in ("torque", "i_a", "i_b", "i_c", "theta_e", "i_d", "i_q", "u_d", "u_q")]
        fmu.setReal(ins, [0.0, 0.0, 0.0])
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=H)  # kernels loaded (or compiled)
        in_step = 0.0
        start = time.perf_counter()
        for k in range(1, STEPS):
            t, v_ref, vx, omega = _inputs(k)
            fmu.setReal(ins, [v_ref, vx, omega])
            s = time.perf_counter()
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
            in_step += time.perf_counter() - s
            fmu.getReal(outs)
        total = (time.perf_counter() - start) / (STEPS - 1)
    return total, in_step / (STEPS - 1)


def main() -> None:
    if not FMU.exists():
        print(f"model advance, 1 ms macro step (10 control periods): {_time_model(False) * 1e6:.1f} us")
        print(f"FMU not built ({FMU}); run `make fmus` for the side-by-side FMU timing")
        return
    total, step = _time_fmu()
    advance, with_outputs = _time_model(False), _time_model(True)
    print("per 1 ms macro step (10 control periods of 0.1 ms), measured side by side:")
    print(f"  model advance                     {advance * 1e6:8.1f} us")
    print(f"  FMU doStep                        {step * 1e6:8.1f} us   ({step / advance:.2f} x advance)")
    print(f"  model advance + outputs           {with_outputs * 1e6:8.1f} us")
    print(f"  FMU setReal + doStep + getReal    {total * 1e6:8.1f} us   ({total / with_outputs:.2f} x)")


if __name__ == "__main__":
    main()
