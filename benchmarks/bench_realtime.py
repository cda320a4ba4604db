"""Real-time mode: the DMPC variant on const_20 paced at the wall clock (``iwm-cosim run
--realtime 1``), as a user runs it (``python -m benchmarks realtime [SECONDS]``, default 60 s of
simulated time, so at least 60 s of wall time).

Printed: the macro steps, how many ended after their wall-clock deadline and by how much at most,
the compute time per step (median, p99, max) and the p99 as a fraction of the 1 ms step, and the
factor achieved. Target (issue 26): no late step over 60 s on a quiet machine. The machine's load
average before and after is printed too: a paced run is only as punctual as the machine is quiet.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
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
    return rt


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else 60.0, *(sys.argv[2:3]))
