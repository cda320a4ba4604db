"""``make run`` (the paper study, ``iwm-cosim paper``) compiled against plain Python.

``python -m benchmarks paper``. Wall time of the whole study (54 co-simulations, two workers) in
a fresh process each, compiled first and then with ``IWM_COSIM_PURE=1``, and the largest relative
difference between the two runs' tables (``tables.json``: every metric of every run). Takes a few
minutes (the plain-Python study is the slow part).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _numbers(node, prefix=""):
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _numbers(v, f"{prefix}/{k}")
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _numbers(v, f"{prefix}/{i}")
    elif isinstance(node, int | float) and not isinstance(node, bool):
        yield prefix, float(node)


def max_relative_difference(a: dict, b: dict) -> tuple[float, str]:
    """Largest |x - y| / max(|x|, |y|) over the numbers two tables.json share, timings left out
    (and where)."""
    nb = dict(_numbers(b))
    worst, where = 0.0, ""
    for key, x in _numbers(a):
        y = nb.get(key)
        if y is None or "wall" in key:  # timings are not results
            continue
        scale = max(abs(x), abs(y))
        rel = abs(x - y) / scale if scale > 0 else 0.0
        if rel > worst:
            worst, where = rel, key
    return worst, where


def _study(out: Path, pure: bool) -> float:
    env = {k: v for k, v in os.environ.items() if k != "IWM_COSIM_PURE"}
    if pure:
        env["IWM_COSIM_PURE"] = "1"
    start = time.perf_counter()
    cmd = [sys.executable, "-m", "orchestrator.cli", "paper", "--out", str(out), "--json"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(proc.stderr[-2000:])
    return time.perf_counter() - start


def main() -> dict[str, float]:
    with tempfile.TemporaryDirectory(prefix="iwm_bench_paper_") as tmp:
        tmp = Path(tmp)
        compiled = _study(tmp / "compiled", False)
        plain = _study(tmp / "plain", True)
        a = json.loads((tmp / "compiled" / "tables.json").read_text())
        b = json.loads((tmp / "plain" / "tables.json").read_text())
    rel, where = max_relative_difference(a, b)
    print("the paper study (iwm-cosim paper: 54 co-simulations, 2 workers), wall time:")
    print(f"  compiled        {compiled:7.1f} s")
    print(f"  plain Python    {plain:7.1f} s   (x{plain / compiled:.2f})")
    print(f"  tables, compiled vs plain: largest relative difference {rel:.3g} {where}")
    return {"compiled_s": compiled, "plain_s": plain, "tables_rel": rel}


if __name__ == "__main__":
    main()
