"""Process start to the first macro step: warm caches, cold caches, and plain Python.

``python -m benchmarks startup``. Wall time of ``iwm-cosim run --scenario const_20 --stop-time
0.001`` (the DMPC variant: 10 FMU instances, one macro step), each in a fresh process:

- ``warm``: compiled path, the per-user cache filled (the FMUs' bundled packages copied, their
  kernels compiled and their bytecode written by an earlier run);
- ``plain``: ``IWM_COSIM_PURE=1`` (no numba imported, nothing compiled);
- ``cold``: compiled path with an empty cache folder (``IWM_COSIM_CACHE_DIR`` set to a new
  folder): the one-time cost of copying the bundles and compiling every kernel, once per machine.

Python's bytecode cache is allowed (``PYTHONDONTWRITEBYTECODE`` removed), as on a user's machine.
"""

from __future__ import annotations

import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SSP = ROOT / "build" / "ssp" / "IwmEv.ssp"
CMD = [
    sys.executable,
    "-m",
    "orchestrator.cli",
    "run",
    str(SSP),
    "--scenario",
    "const_20",
    "--stop-time",
    "0.001",
]


def _once(env: dict) -> float:
    start = time.perf_counter()
    proc = subprocess.run(CMD + ["--json"], cwd=ROOT, env=env, capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    return elapsed


def main(rounds: int = 5) -> dict[str, float]:
    base = {k: v for k, v in os.environ.items() if k not in ("IWM_COSIM_PURE", "PYTHONDONTWRITEBYTECODE")}
    plain = dict(base, IWM_COSIM_PURE="1")
    _once(base)  # fill the default cache
    _once(plain)
    warm, pure = [], []
    for _ in range(rounds):
        warm.append(_once(base))
        pure.append(_once(plain))
    with tempfile.TemporaryDirectory(prefix="iwm_cold_cache_") as tmp:
        cold = _once(dict(base, IWM_COSIM_CACHE_DIR=tmp))
        cold_again = _once(dict(base, IWM_COSIM_CACHE_DIR=tmp))
    result = {"warm": statistics.median(warm), "plain": statistics.median(pure), "cold": cold}
    print(f"process start to first macro step (DMPC variant, 10 instances), median of {rounds}:")
    print(f"  compiled, caches warm   {result['warm']:6.2f} s")
    print(f"  plain Python            {result['plain']:6.2f} s")
    print(f"  compiled, cold cache    {cold:6.2f} s   (once per machine; the next start: {cold_again:.2f} s)")
    return result


if __name__ == "__main__":
    main()
