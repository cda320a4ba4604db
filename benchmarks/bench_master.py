"""Per-macro-step overhead of the orchestrator's master, batched against per-variable get/set.

A ring of N ``Wide`` fixture FMUs (eight lags each, every output connected to the next FMU's
input: 8·N connections), Gauss-Seidel at 1 ms. Measured side by side in one run, interleaved:

- ``doStep only``: the FMUs' own fmi2DoStep calls, nothing else;
- ``FMI floor``: doStep plus one bare fmi2SetReal and fmi2GetReal per FMU (what any batched
  master must call; the FMU's own get/set work is in here);
- ``batched``: the master's macro step with one fmi2SetReal and one fmi2GetReal per FMU over
  precomputed value-reference arrays;
- ``per-variable``: the same macro step with one get/set call per variable.

Master overhead = macro step − doStep only; of that, macro step − FMI floor is the master's
own Python/numpy work (gather, transform, finiteness check). Absolute times are for information; the ratio is
the result.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
N_FMUS = 10
STEPS = 400
ROUNDS = 5


def _system(folder: Path, n: int) -> Path:
    from fmus.build import FmuSpec, build_fmu
    from orchestrator.core.ssp.write import Comp, Conn, ssd_xml

    res = folder / "resources"
    res.mkdir(parents=True)
    build_fmu(FmuSpec("Wide", "wide", "Wide", ROOT / "tests" / "fixtures"), res)
    io = [(f"u{i}", "input", "Real", "1") for i in range(8)] + [
        (f"y{i}", "output", "Real", "1") for i in range(8)
    ]
    comps = [Comp(f"w{j}", "resources/Wide.fmu", io) for j in range(n)]
    conns = [Conn(f"w{j}", f"y{i}", f"w{(j + 1) % n}", f"u{i}") for j in range(n) for i in range(8)]
    (folder / "SystemStructure.ssd").write_bytes(ssd_xml("Ring", comps, conns, stop_time=1e3, step_size=1e-3))
    return folder


def _per_step(fn, steps: int) -> float:
    start = time.perf_counter()
    for k in range(steps):
        fn(k)
    return (time.perf_counter() - start) / steps


def _floor(ex, t: float, h: float) -> None:
    for u in ex.units:
        s = u.slave
        s.fmu.fmi2SetReal(s.fmu.component, u.in_buf._vr_c, len(u.in_buf), u.in_buf._ptr)
        s.fmu.fmi2DoStep(s.fmu.component, t, h, 1)
        s.fmu.fmi2GetReal(s.fmu.component, u.out_buf._vr_c, len(u.out_buf), u.out_buf._ptr)


def main() -> None:
    from orchestrator.core.execution import Execution
    from orchestrator.core.ssp.read import read_system

    with tempfile.TemporaryDirectory() as tmp:
        folder = _system(Path(tmp) / "ring", N_FMUS)
        runs = {}
        for batched in (True, False):
            ex = Execution(read_system(folder), batched=batched)
            ex.initialize(1e3)
            runs[batched] = ex
        try:
            samples = {"doStep only": [], "FMI floor": [], "batched": [], "per-variable": []}
            h = 1e-3
            for _ in range(ROUNDS):
                ex = runs[True]
                samples["doStep only"].append(
                    _per_step(lambda k, ex=ex: [u.step(k * h, h) for u in ex.units], STEPS)
                )
                samples["FMI floor"].append(_per_step(lambda k, ex=ex: _floor(ex, k * h, h), STEPS))
                for batched, key in ((True, "batched"), (False, "per-variable")):
                    ex = runs[batched]
                    alg = ex._algorithm
                    samples[key].append(
                        _per_step(lambda k, alg=alg: alg.macro_step(k, k * h, h, 10**9), STEPS)
                    )
        finally:
            for ex in runs.values():
                ex.close()
    med = {k: statistics.median(v) * 1e6 for k, v in samples.items()}
    n_vars = 8 * N_FMUS
    print(f"{N_FMUS} Wide FMUs, {n_vars} connections, Gauss-Seidel, median of {ROUNDS}x{STEPS} macro steps")
    for key, us in med.items():
        print(f"  {key:13s} {us:8.1f} us/step")
    over_b = med["batched"] - med["doStep only"]
    over_v = med["per-variable"] - med["doStep only"]
    print(
        f"  master overhead: batched {over_b:.1f} us/step ({over_b / N_FMUS:.1f} us per FMU), "
        f"per-variable {over_v:.1f} us/step ({over_v / N_FMUS:.1f} us per FMU)"
    )
    own = med["batched"] - med["FMI floor"]
    print(
        f"  of the batched overhead, the master's own Python/numpy work: {own:.1f} us/step "
        f"({own / N_FMUS:.1f} us per FMU); the rest is the FMUs' get/set"
    )
    print(f"  ratio per-variable/batched overhead: {over_v / over_b:.2f}x")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
