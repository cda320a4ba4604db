"""Process start to the first macro step: warm caches, cold caches, plain Python, another tree.

``python -m benchmarks startup``; ``python -m benchmarks.bench_startup --baseline DIR`` adds
another checkout of this project (its FMUs and SSP built, e.g. ``git worktree add DIR REV`` then
``make ssp`` there), measured interleaved with this one. Each sample is a fresh process running
``iwm-cosim run --scenario const_20 --stop-time 0.001`` (the DMPC variant: 10 FMU instances, one
macro step); the first macro step is stamped by a wrapper around the Gauss-Seidel algorithm's
``macro_step`` (the process's own code is not changed), the whole process by its exit:

- ``warm``: compiled path, the per-user cache filled (the FMUs' bundled packages copied, their
  kernels compiled and their bytecode written by an earlier run);
- ``plain``: ``IWM_COSIM_PURE=1`` (no numba imported, nothing compiled);
- ``cold``: compiled path with an empty cache folder (``IWM_COSIM_CACHE_DIR`` set to a new
  folder): the one-time cost of copying the bundles and compiling every kernel, once per machine.

Python's bytecode cache is allowed (``PYTHONDONTWRITEBYTECODE`` removed), as on a user's machine.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# Runs in the measured process, inside the tree measured (its own orchestrator first on the path).
DRIVER = """
import os, sys, time
sys.path.insert(0, os.getcwd())
from orchestrator import cli
from orchestrator.core import algorithm
step = algorithm.GaussSeidel.macro_step
def first(self, *args):
    step(self, *args)
    if not getattr(first, "done", False):
        first.done = True
        print(f"FIRST-STEP {time.time():.6f}", file=sys.stderr, flush=True)
algorithm.GaussSeidel.macro_step = first
sys.argv = ["iwm-cosim", "run", "build/ssp/IwmEv.ssp", "--scenario", "const_20", "--stop-time", "0.001",
            "--json"]
code = cli.main()
sys.exit(code)
"""


def _once(env: dict, tree: Path = ROOT) -> tuple[float, float]:
    """(seconds to the first macro step, seconds to the process's exit)."""
    start = time.time()
    proc = subprocess.run([sys.executable, "-c", DRIVER], cwd=tree, env=env, capture_output=True, text=True)
    end = time.time()
    stamps = [ln.split()[1] for ln in proc.stderr.splitlines() if ln.startswith("FIRST-STEP ")]
    if proc.returncode != 0 or not stamps:
        raise RuntimeError(f"{tree}: {proc.stderr[-2000:]}")
    return float(stamps[0]) - start, end - start


def main(rounds: int = 5, baseline: Path | None = None) -> dict[str, float]:
    base = {k: v for k, v in os.environ.items() if k not in ("IWM_COSIM_PURE", "PYTHONDONTWRITEBYTECODE")}
    plain = dict(base, IWM_COSIM_PURE="1")
    kinds = {"warm": (base, ROOT), "plain": (plain, ROOT)}
    if baseline is not None:
        kinds["baseline"] = (base, Path(baseline).resolve())
    for env, tree in kinds.values():
        _once(env, tree)  # fill the default cache (and the trees' bytecode)
    samples: dict[str, list[tuple[float, float]]] = {k: [] for k in kinds}
    for _ in range(rounds):
        for kind, (env, tree) in kinds.items():
            samples[kind].append(_once(env, tree))
    with tempfile.TemporaryDirectory(prefix="iwm_cold_cache_") as tmp:
        cold = _once(dict(base, IWM_COSIM_CACHE_DIR=tmp))
        cold_again = _once(dict(base, IWM_COSIM_CACHE_DIR=tmp))
    first = {k: statistics.median(s[0] for s in v) for k, v in samples.items()}
    whole = {k: statistics.median(s[1] for s in v) for k, v in samples.items()}
    label = {"warm": "compiled, caches warm", "plain": "plain Python", "baseline": f"baseline {baseline}"}
    print(f"process start to first macro step (DMPC variant, 10 instances), median of {rounds} interleaved:")
    for kind in kinds:
        print(f"  {label[kind]:24s} {first[kind]:6.2f} s   (process exit {whole[kind]:.2f} s)")
    again = f"once per machine; the next start: {cold_again[0]:.2f} s"
    print(f"  compiled, cold cache     {cold[0]:6.2f} s   ({again})")
    if baseline is not None:
        print(f"  baseline / warm:  x{first['baseline'] / first['warm']:.2f}")
    return {
        "warm": first["warm"],
        "plain": first["plain"],
        "cold": cold[0],
        **{f"{k}_exit": v for k, v in whole.items()},
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument(
        "--baseline", type=Path, help="another checkout with its SSP built, measured alongside"
    )
    args = parser.parse_args()
    main(args.rounds, args.baseline)
