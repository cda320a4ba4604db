"""Real-time mode: the DMPC variant on const_20 paced at the wall clock (``iwm-cosim run
--realtime 1``), as a user runs it (``python -m benchmarks realtime``, or ``python -m
benchmarks.bench_realtime SECONDS``; default 60 s of simulated time, so at least 60 s of wall
time).

Printed: the macro steps, how many ended after their wall-clock deadline and by how much at most,
the compute time per step (median, p99, max) and the p99 as a fraction of the 1 ms step, and the
factor achieved. Target (issue 26): no late step over 60 s on a quiet machine. The machine's load
average before and after is printed too: a paced run is only as punctual as the machine is quiet.

Then why, in two more measurements: the DMPC variant's steps unpaced, each timed (the first after
initialization; the median of the steps that sample the controller, every 5th, against the
others), and the PID variant paced for 5 s with short waits spun on the clock (the default) and
slept (``SPIN_S = 0``), interleaved.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SSP = ROOT / "build" / "ssp" / "IwmEv.ssp"

__all__ = ["main"]


def main(seconds: float = 60.0, variant: str = "Dmpc") -> dict:
    if not SSP.exists():
        print(f"{SSP} is missing: run `make ssp`")
        return {}
    load = os.getloadavg()
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", str(SSP), "--variant", variant]
    cmd += ["--scenario", "const_20", "--stop-time", repr(seconds), "--realtime", "1", "--json"]
    cmd += ["--set", f"vehicle.road_length={20.0 * seconds + 100.0!r}"]  # 20 m/s for the whole run
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise RuntimeError(f"paced run failed ({proc.returncode}): {proc.stderr[-2000:]}")
    rt = json.loads(proc.stdout)["realtime"]
    c = rt["compute_s"]
    print(f"{variant} variant, const_20, {seconds:g} s at x1 (1 ms macro steps); load average "
          f"{load[0]:.2f} before, {os.getloadavg()[0]:.2f} after")  # fmt: skip
    late = rt["late_steps"]
    print(f"  steps {rt['steps']}, late {late} (target 0), max lateness {rt['max_lateness_s'] * 1e3:.3f} ms")
    print(
        f"  compute per step: median {c['median'] * 1e3:.3f} ms, p99 {c['p99'] * 1e3:.3f} ms, max "
        f"{c['max'] * 1e3:.3f} ms; p99 = {rt['compute_fraction_p99'] * 100:.0f} % of the step"
    )
    print(f"  achieved factor x{rt['achieved_factor']:.4f}, wall {rt['wall_s']:.2f} s")
    step_profile()
    spin_or_sleep()
    return rt


def step_profile(steps: int = 3000) -> dict:
    """Each macro step of the DMPC variant timed, unpaced, with the default recording."""
    import numpy as np

    from orchestrator.core.observer import Observer
    from orchestrator.study import metrics as met
    from orchestrator.study.scenario_run import prepared

    with prepared(SSP, variant="SystemStructure", scenario="const_20", stop_time=steps * 1e-3) as prep:
        ex = prep.execution
        observer = Observer(None, default=met.default_signals)
        observer.attach(ex)
        ex.initialize(steps * 1e-3)
        observer.sample(ex.start_time)
        times = np.zeros(steps)
        for k in range(steps):
            t0 = time.perf_counter()
            ex.macro_step(steps)
            observer.sample(ex.time)
            times[k] = time.perf_counter() - t0
    ms = times * 1e3
    sampling, others = ms[5::5], np.delete(ms[1:], np.arange(4, steps - 1, 5))
    print(
        f"DMPC steps unpaced: first {ms[0]:.2f} ms; the controller's sampling steps median "
        f"{np.median(sampling):.2f} ms (p99 {np.percentile(sampling, 99):.2f}), the others "
        f"{np.median(others):.2f} ms (p99 {np.percentile(others, 99):.2f})"
    )
    return {
        "first_ms": ms[0],
        "sampling_ms": float(np.median(sampling)),
        "others_ms": float(np.median(others)),
    }


def spin_or_sleep(seconds: float = 5.0) -> dict:
    """The PID variant paced at x1, short waits spun (the default) against slept."""
    from orchestrator.core import realtime
    from orchestrator.core.simulation import simulate
    from orchestrator.study.scenario_run import ScenarioRun

    spec = ScenarioRun(ssp=SSP, variant="Pid", scenario="const_20", stop_time=seconds, realtime=1.0)
    default, out = realtime.SPIN_S, {}
    try:
        for label, spin in (("spun", default), ("slept", 0.0), ("spun", default), ("slept", 0.0)):
            realtime.SPIN_S = spin
            rt = simulate(spec).realtime
            out.setdefault(label, []).append((rt["late_steps"], rt["compute_s"]["p99"] * 1e3))
    finally:
        realtime.SPIN_S = default
    for label, runs in out.items():
        cells = ", ".join(f"{late} late, p99 {p99:.2f} ms" for late, p99 in runs)
        print(f"PID {seconds:g} s at x1, waits {label}: {cells}")
    return out


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0, *(sys.argv[2:3]))
