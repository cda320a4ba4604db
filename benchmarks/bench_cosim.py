"""The whole coupled system per macro step: compiled, plain Python and the FMI call floor.

``python -m benchmarks cosim``. The DMPC variant (10 FMU instances) on const_20, as ``iwm-cosim
run`` runs it (Gauss-Seidel at 1 ms, the default recording), in three kinds of worker process,
interleaved in rounds so that machine load affects all alike:

- ``compiled``: the FMUs of build/ssp/IwmEv.ssp with their kernels compiled (the default);
- ``osqp``: the same with the DMPC's corner QPs on OSQP (``controller.qp_solver=0``);
- ``plain``: the same build with ``IWM_COSIM_PURE=1`` (every FMU runs plain Python);
- ``floor``: the same SSD, master and recording with every FMU replaced by a *mirror*: a
  trivial pythonfmu FMU on the same slave base, declaring the same variables (names, types, units,
  causalities) and doing nothing in doStep. Its cost is the FMI floor: master, pythonfmu's C++
  layer, the slave base's get/set.

Marginal cost per macro step = wall time of macro steps 500..2500 / 2000 (start-up and the first
steps excluded). Real-time factor = 1 ms / marginal cost. Targets (issue 26): compiled at most 2x
the floor, and at least 2.5x faster than real time. ``python -m benchmarks.bench_cosim
--per-unit`` adds one timed run of each of compiled and floor with every unit's push, step and
pull timed (where the time above the floor goes).
"""

from __future__ import annotations

import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SSP = ROOT / "build" / "ssp" / "IwmEv.ssp"
H = 1e-3
FIRST, LAST = 500, 2500
ROUNDS = 3

MIRROR = '''"""Mirror of {model}: the same variables, no model (benchmarks/bench_cosim.py)."""
from .base import IwmSlave

VARIABLES = {variables!r}


class {model}(IwmSlave):
    model_name = "{model}"
    model_description = "Mirror of {model} for the FMI call floor: same variables, no model"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name, kind, causality, unit, start in VARIABLES:
            self.declare(name, causality, unit, "mirrored variable", start=start, kind=kind,
                         depends=[] if causality == "output" else None)

    def step(self, current_time, step_size):
        pass
'''


def _mirror_ssp(folder: Path) -> Path:
    """A copy of the SSP whose FMUs are mirrors (same variables, no model)."""
    from fmpy import read_model_description

    from fmus.build import FmuSpec, build_fmu

    unpacked = folder / "mirror"
    with zipfile.ZipFile(SSP) as zf:
        zf.extractall(unpacked)
    sources = folder / "slaves"
    sources.mkdir()
    for fmu in sorted((unpacked / "resources").glob("*.fmu")):
        md = read_model_description(str(fmu))
        variables = []
        for v in md.modelVariables:
            start = v.start
            if v.causality in ("parameter", "input"):
                start = {"Real": float, "Integer": int, "Boolean": lambda s: s in ("true", "1", True)}[
                    v.type
                ](start if start is not None else 0)
            elif v.causality != "output":
                continue
            variables.append((v.name, v.type, v.causality, v.unit if v.type == "Real" else None, start))
        module = f"mirror_{md.modelName.lower()}"
        (sources / f"{module}.py").write_text(MIRROR.format(model=md.modelName, variables=variables))
        built = build_fmu(FmuSpec(md.modelName, module, md.modelName, sources), folder / "built")
        shutil.copy(built, fmu)
    return unpacked


def _timed(unit, totals: dict) -> None:
    """Wrap a unit's push, step and pull with timers adding into ``totals[(name, phase)]``."""
    for phase in ("push", "step", "pull"):
        call = getattr(unit, phase)
        key = (unit.slave.name, phase)
        totals[key] = 0.0

        def timed(*args, _call=call, _key=key):
            start = time.perf_counter()
            _call(*args)
            totals[_key] += time.perf_counter() - start

        setattr(unit, phase, timed)


def worker(ssp: str, per_unit: bool = False, overrides: tuple = ()) -> None:
    """Run the DMPC variant on const_20 and print the marginal wall time per macro step (JSON);
    ``per_unit``: also each unit's push, step and pull per macro step (the timers add to both)."""
    from orchestrator.core.observer import Observer
    from orchestrator.study import metrics as met
    from orchestrator.study.scenario_run import prepared

    stamps, totals = {}, {}

    options = dict(variant="SystemStructure", scenario="const_20", stop_time=LAST * H, overrides=overrides)
    with prepared(ssp, **options) as prep:

        def progress(k, n, t):
            if k in (FIRST, LAST):
                stamps[k] = time.perf_counter()
            if k == FIRST and per_unit:
                for unit in prep.execution.units:
                    _timed(unit, totals)

        observer = Observer(None, default=met.default_signals)
        prep.execution.run(LAST * H, observer=observer, progress=progress, progress_every=FIRST)
    steps = LAST - FIRST
    units = {f"{name}.{phase}": v / steps for (name, phase), v in totals.items()}
    print(json.dumps({"step_s": (stamps[LAST] - stamps[FIRST]) / steps, "units": units}), flush=True)


def _measure(kind: str, ssp: Path, per_unit: bool = False):
    """The marginal seconds per macro step; with ``per_unit`` the worker's whole JSON."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "IWM_COSIM_PURE"}
    if kind == "plain":
        env["IWM_COSIM_PURE"] = "1"
    overrides = ("controller.qp_solver=0",) if kind == "osqp" else ()
    code = f"import benchmarks.bench_cosim as b; b.worker({str(ssp)!r}, {per_unit!r}, {overrides!r})"
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{kind} worker failed: {proc.stderr[-2000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    return result if per_unit else result["step_s"]


def per_unit_table(mirror: Path) -> None:
    """Each unit's push, step and pull per macro step, compiled against its mirror (one run each)."""
    real, floor = _measure("compiled", SSP, True), _measure("floor", mirror, True)
    print("per unit and macro step, µs (compiled / mirror; the timers add ≈1-2 µs per call):")
    names = sorted({k.rsplit(".", 1)[0] for k in real["units"]})
    for name in names:
        us = {k: {ph: r["units"][f"{name}.{ph}"] * 1e6 for ph in ("push", "step", "pull")}
              for k, r in (("real", real), ("floor", floor))}  # fmt: skip
        cells = [f"{ph} {us['real'][ph]:6.1f} / {us['floor'][ph]:5.1f}" for ph in ("push", "step", "pull")]
        print(f"  {name:12s} " + "   ".join(cells))
    total = {k: sum(r["units"].values()) * 1e6 for k, r in (("real", real), ("floor", floor))}
    print(f"  all units    {total['real']:.0f} / {total['floor']:.0f}")


def main(rounds: int = ROUNDS, per_unit: bool = False) -> dict[str, float]:
    if not SSP.exists():
        print(f"{SSP} is missing: run `make ssp`")
        return {}
    with tempfile.TemporaryDirectory(prefix="iwm_bench_cosim_") as tmp:
        mirror = _mirror_ssp(Path(tmp))
        _measure("compiled", SSP)  # kernels loaded (or compiled) once before timing
        samples: dict[str, list[float]] = {"compiled": [], "osqp": [], "plain": [], "floor": []}
        for _ in range(rounds):
            for kind in samples:
                samples[kind].append(_measure(kind, mirror if kind == "floor" else SSP))
        if per_unit:
            per_unit_table(mirror)
    med = {k: statistics.median(v) for k, v in samples.items()}
    print(f"DMPC variant (10 instances), const_20, 1 ms macro steps; median of {rounds} interleaved rounds")
    for kind, label in (("plain", "plain Python (IWM_COSIM_PURE=1)"), ("compiled", "compiled"),
                        ("osqp", "compiled, corner QPs on OSQP"),
                        ("floor", "FMI call floor (mirror FMUs)")):  # fmt: skip
        print(
            f"  {label:34s} {med[kind] * 1e3:7.3f} ms per macro step   real-time factor {H / med[kind]:5.2f}"
        )
    print(f"  plain / compiled:  x{med['plain'] / med['compiled']:.2f}")
    print(f"  compiled / floor:  x{med['compiled'] / med['floor']:.2f}   (target <= 2)")
    print(f"  OSQP / DAQP corner QPs:  x{med['osqp'] / med['compiled']:.2f}")
    print(f"  compiled real-time factor {H / med['compiled']:.2f}   (target >= 2.5)")
    return med


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=ROUNDS)
    parser.add_argument("--per-unit", action="store_true", help="also each unit's push/step/pull")
    args = parser.parse_args()
    main(args.rounds, args.per_unit)
