"""The whole coupled system per macro step: compiled, plain Python and the FMI call floor.

``python -m benchmarks cosim``. The DMPC variant (10 FMU instances) on const_20, as ``iwm-cosim
run`` runs it (Gauss-Seidel at 1 ms, the default recording), in three kinds of worker process,
interleaved in rounds so that machine load affects all alike:

- ``compiled``: the FMUs of build/ssp/IwmEv.ssp with their kernels compiled (the default);
- ``plain``: the same build with ``IWM_COSIM_PURE=1`` (every FMU runs plain Python);
- ``floor``: the same SSD, master and recording with every FMU replaced by a *mirror*: a
  trivial pythonfmu FMU on the same slave base, declaring the same variables (names, types, units,
  causalities) and doing nothing in doStep. Its cost is the FMI floor: master, pythonfmu's C++
  layer, the slave base's get/set.

Marginal cost per macro step = wall time of macro steps 500..2500 / 2000 (start-up and the first
steps excluded). Real-time factor = 1 ms / marginal cost.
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


def worker(ssp: str) -> None:
    """Run the DMPC variant on const_20 and print the marginal wall time per macro step (JSON)."""
    from orchestrator import metrics as met
    from orchestrator.observer import Observer
    from orchestrator.runs import prepared

    stamps = {}

    def progress(k, n, t):
        if k in (FIRST, LAST):
            stamps[k] = time.perf_counter()

    with prepared(ssp, variant="SystemStructure", scenario="const_20", stop_time=LAST * H) as prep:
        observer = Observer(None, default=met.default_signals)
        prep.execution.run(LAST * H, observer=observer, progress=progress, progress_every=FIRST)
    print(json.dumps({"step_s": (stamps[LAST] - stamps[FIRST]) / (LAST - FIRST)}), flush=True)
    import os

    os._exit(0)  # pythonfmu's exit-time teardown is unsafe (README)


def _measure(kind: str, ssp: Path) -> float:
    import os

    env = {k: v for k, v in os.environ.items() if k != "IWM_COSIM_PURE"}
    if kind == "plain":
        env["IWM_COSIM_PURE"] = "1"
    code = f"import benchmarks.bench_cosim as b; b.worker({str(ssp)!r})"
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{kind} worker failed: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])["step_s"]


def main(rounds: int = ROUNDS) -> dict[str, float]:
    if not SSP.exists():
        print(f"{SSP} is missing: run `make ssp`")
        return {}
    with tempfile.TemporaryDirectory(prefix="iwm_bench_cosim_") as tmp:
        mirror = _mirror_ssp(Path(tmp))
        _measure("compiled", SSP)  # kernels loaded (or compiled) once before timing
        samples: dict[str, list[float]] = {"compiled": [], "plain": [], "floor": []}
        for _ in range(rounds):
            for kind in samples:
                samples[kind].append(_measure(kind, mirror if kind == "floor" else SSP))
    med = {k: statistics.median(v) for k, v in samples.items()}
    print(f"DMPC variant (10 instances), const_20, 1 ms macro steps; median of {rounds} interleaved rounds")
    for kind, label in (("plain", "plain Python (IWM_COSIM_PURE=1)"), ("compiled", "compiled"),
                        ("floor", "FMI call floor (mirror FMUs)")):  # fmt: skip
        print(
            f"  {label:34s} {med[kind] * 1e3:7.3f} ms per macro step   real-time factor {H / med[kind]:5.2f}"
        )
    print(f"  plain / compiled:  x{med['plain'] / med['compiled']:.2f}")
    print(f"  compiled / floor:  x{med['compiled'] / med['floor']:.2f}")
    return med


if __name__ == "__main__":
    main()
