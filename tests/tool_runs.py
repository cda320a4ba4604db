"""Run an SSP in another tool, in its own process (``python tests/tool_runs.py TOOL SSP STOP OUT.npy
[JSON]``), for tests/test_tools.py: libcosim (libcosimpy), Ecos (ecospy) or fmpy's ``simulate_ssp``.
Saves the recorded :data:`SIGNALS` after every macro step (one row per step, time ``k·H``,
k = 1..n) as a NumPy array. Each tool's FMU instances load and are freed here; libcosim's log goes to stdout.
"""

from __future__ import annotations

import json
import sys

import numpy as np

__all__ = ["SIGNALS", "libcosim", "ecos", "fmpy"]

#: vehicle outputs compared (state outputs; ``az`` and ``rcf`` also depend directly on ``f_act_<c>``)
SIGNALS = [
    "vehicle.az",
    "vehicle.rcf",
    "vehicle.ecc_fl",
    "vehicle.ecc_rr",
    "vehicle.zc",
    "vehicle.roll",
    "vehicle.pitch",
]


def libcosim(ssp: str, stop: float, step: float | None = None, signals: list[str] = SIGNALS) -> np.ndarray:
    """libcosim: ``from_ssp_file`` (the step from the OSP annotation unless ``step``, in s). A
    step that libcosim reports failed raises (the row count says which)."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver

    ex = CosimExecution.from_ssp_file(ssp) if step is None else CosimExecution.from_ssp_file(ssp, step)
    obs = CosimObserver.create_last_value()
    ex.add_observer(obs)
    refs = []
    for s in signals:
        inst, var = s.split(".")
        si = ex.slave_index_from_instance_name(inst)
        refs.append((si, next(v.reference for v in ex.slave_variables(si) if v.name.decode() == var)))
    n = round(stop / 1e-3)
    out = np.empty((n, len(signals)))
    for k in range(n):
        if not ex.step():
            raise RuntimeError(f"libcosim reports step {k + 1} failed")
        out[k] = [obs.last_real_values(si, [vr])[0] for si, vr in refs]
    del ex  # frees the instances
    return out


def ecos(
    ssp: str, stop: float, step: float = 1e-3, parameter_set: str | None = None, signals: list[str] = SIGNALS
) -> np.ndarray:
    """Ecos: ``EcosSimulation(step_size, ssp_path)`` then ``init(parameter_set=...)``."""
    from ecospy.EcosSimulation import EcosSimulation

    sim = EcosSimulation(step_size=step, ssp_path=ssp)
    try:
        if not sim.init(parameter_set=parameter_set):
            raise RuntimeError("Ecos init failed")
        n = round(stop / step)
        out = np.empty((n, len(signals)))
        for k in range(n):
            sim.step()
            out[k] = [sim.get_real(s.replace(".", "::")) for s in signals]
        sim.terminate()
    finally:
        sim.free()
    return out


def fmpy(
    ssp: str,
    stop: float,
    step: float | None = None,
    parameters: str | None = None,
    signals: list[str] = SIGNALS,
) -> np.ndarray:
    """fmpy: ``simulate_ssp`` (its own default step unless ``step``), with the parameter set
    ``parameters`` (a member of the archive, read with ``read_ssv``) if given. Column 0 is time."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    pset = read_ssv(ssp, parameters) if parameters else None
    r = simulate_ssp(ssp, stop_time=stop, step_size=step, parameter_set=pset)
    return np.column_stack([r["time"]] + [r[s] for s in signals])


if __name__ == "__main__":
    tool, ssp, stop, out = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4]
    kwargs = json.loads(sys.argv[5]) if len(sys.argv) > 5 else {}
    try:
        np.save(out, globals()[tool](ssp, stop, **kwargs))
        code = 0
    except Exception as exc:  # noqa: BLE001 - the test reads the reason from stderr
        print(f"{tool}: {type(exc).__name__}: {exc}", file=sys.stderr)
        code = 3
    sys.exit(code)
