"""The compiled physics against plain Python (same source, same numbers), the fallback when numba
cannot load, and the per-user cache of the FMU bundles (shared by concurrent processes).

Agreement is asserted to 1e-12 of each signal's own range (it is in fact bit for bit here). No test
times anything.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import ROOT, SSP_DIR, built_fmu

import fmus.models.drive as drive_c
import fmus.models.road as road_c
import fmus.models.scenario as scenario_c
import fmus.models.tyre as tyre_c
import fmus.models.uef as uef_c
import fmus.models.vehicle as vehicle_c
from fmus import bundle
from fmus.models import jit

PLAIN = jit.plain_copy()
REL = 1e-12
ENV = {k: v for k, v in os.environ.items() if k != "IWM_COSIM_PURE"}


def assert_agree(a, b, what: str):
    """|a - b| <= 1e-12 of each column's largest magnitude (a column that is all zero: exactly)."""
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    assert a.shape == b.shape, what
    scale = np.max(np.abs(a), axis=0)
    bad = np.abs(a - b) > REL * scale
    assert not bad.any(), f"{what}: compiled and plain differ, e.g. at {np.argwhere(bad)[0].tolist()}"


def test_the_compiled_path_is_taken_and_the_copy_is_plain():
    assert jit.COMPILED, jit.REASON
    assert not PLAIN.jit.COMPILED
    assert "IWM_COSIM_PURE" in PLAIN.jit.REASON


@pytest.mark.parametrize("scenario, seconds", [("const_20", 2.0), ("fishhook_20", 2.5)])
def test_vehicle_trajectories_agree(scenario, seconds):
    runs = []
    for pkg in (vehicle_c, PLAIN.vehicle):
        road = (road_c if pkg is vehicle_c else PLAIN.road).RoadProfile(
            (road_c if pkg is vehicle_c else PLAIN.road).RoadSpec()
        )
        scen = (scenario_c if pkg is vehicle_c else PLAIN.scenario).PAPER_SCENARIOS[scenario]
        veh = pkg.Vehicle(pkg.VehicleParams(), road, scen)
        k_e = np.full(4, 2.25e6)
        out = np.empty(len(pkg.OUTPUT_NAMES))
        rows = []
        for k in range(round(seconds / 1e-3)):
            e = veh.ecc()
            veh.advance(
                k * 1e-3,
                1e-3,
                np.full(4, 20.0),
                np.full(4, 30.0 * math.sin(k)),
                pkg.LinearUef(k_e * e, k_e, e),
            )
            veh.outputs_into(out, np.zeros(4))
            rows.append(np.concatenate([veh.state, out]))
        runs.append(np.array(rows))
    assert_agree(runs[0], runs[1], f"vehicle, {scenario}")


def test_vehicle_with_a_callable_uef_agrees_with_the_linear_law():
    veh = vehicle_c.Vehicle()
    other = vehicle_c.Vehicle()
    k_e, f0 = np.full(4, 2.0e6), np.array([10.0, -5.0, 3.0, 0.0])
    for k in range(50):
        e = veh.ecc()
        veh.advance(k * 1e-3, 1e-3, np.full(4, 5.0), np.zeros(4), vehicle_c.LinearUef(f0, k_e, e))
        other.advance(k * 1e-3, 1e-3, np.full(4, 5.0), np.zeros(4), lambda t, x, e=e: f0 + k_e * (x - e))
    assert_agree(veh.state, other.state, "linear law in the kernel against the same law as a callable")


def test_drive_agrees():
    runs = []
    for pkg in (drive_c, PLAIN.drive):
        rows = []
        for params in (pkg.DriveParams(), pkg.DriveParams(predictor="euler", l_ctrl_factor=0.8)):
            d = pkg.DpccDriveModel(params, theta_e=0.4)
            for k in range(1500):
                t = k * 1e-3
                v = min(t, 3.0)
                d.advance(t, 1e-3, v + 0.2, v, v / 0.3)
                o = d.outputs
                rows.append([*o.__dict__.values(), d.x_int, d.d_hat.real, d.d_hat.imag])
        runs.append(np.array(rows))
    assert_agree(runs[0], runs[1], "drive")


def test_uef_fast_path_agrees():
    models = (uef_c.UefModel(), PLAIN.uef.UefModel())
    rng = np.random.default_rng(3)
    rows = [[], []]
    for _ in range(300):
        point = (rng.uniform(-0.9e-3, 0.9e-3), *rng.uniform(-120, 120, 3), rng.uniform(0, 2 * np.pi))
        for j, m in enumerate(models):
            rows[j].append(m.evaluate(*point)[:4])
    assert_agree(rows[0], rows[1], "UEF")


def test_tyre_and_road_kernels_agree():
    rng = np.random.default_rng(5)
    k, a, fz = rng.uniform(-0.3, 0.3, 500), rng.uniform(-0.3, 0.3, 500), rng.uniform(-500, 6000, 500)
    f_c = tyre_c.tyre_forces(k, a, fz, tyre_c.MagicFormula())
    f_p = PLAIN.tyre.tyre_forces(k, a, fz, PLAIN.tyre.MagicFormula())
    assert_agree(np.column_stack(f_c), np.column_stack(f_p), "tyre forces")
    rc, rp = road_c.RoadProfile(road_c.RoadSpec()), PLAIN.road.RoadProfile(PLAIN.road.RoadSpec())
    s = rng.uniform(-2.0, 300.0, 200)
    assert_agree(
        [np.concatenate(rc.corner_heights(x, 1.77)) for x in s],
        [np.concatenate(rp.corner_heights(x, 1.77)) for x in s],
        "road",
    )


def _run_cli(tmp: Path, pure: bool) -> pd.DataFrame:
    env = dict(ENV, IWM_COSIM_PURE="1") if pure else ENV
    out = tmp / ("pure" if pure else "compiled")
    ssp = str(SSP_DIR / "IwmEv.ssp")
    cmd = [sys.executable, "-m", "orchestrator.cli", "run", ssp, "--scenario", "const_20"]
    cmd += ["--stop-time", "0.25", "--out", str(out), "--json"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return pd.read_parquet(out / "recording.parquet")


def test_short_coupled_run_agrees(tmp_path):
    """The whole DMPC system, 250 macro steps, every FMU compiled against every FMU plain."""
    a, b = _run_cli(tmp_path, False), _run_cli(tmp_path, True)
    assert list(a.columns) == list(b.columns) and len(a) == len(b) == 251
    assert_agree(a.to_numpy(), b.to_numpy(), "coupled run (recorded signals)")


FAKE_NUMBA = "raise ImportError('numba made unavailable for this test')\n"
RUN_UEF = textwrap.dedent(
    """
    import os, sys
    import numpy as np
    from fmpy import simulate_fmu
    ecc = np.array([(0.0, 0.0), (0.01, 0.3e-3)], dtype=[("time", float), ("ecc", float)])
    r = simulate_fmu(sys.argv[1], stop_time=0.01, step_size=1e-3, input=ecc, output=["force", "stiffness"])
    print("FORCE", repr(float(r["force"][-1])), repr(float(r["stiffness"][-1])), flush=True)
    """
)


def _uef_in_subprocess(tmp: Path, extra_env: dict) -> subprocess.CompletedProcess:
    script = tmp / "run_uef.py"
    script.write_text(RUN_UEF)
    env = dict(ENV, **extra_env)
    return subprocess.run(
        [sys.executable, str(script), str(built_fmu("PmsmUef"))],
        cwd=tmp, env=env, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip


def _force(proc: subprocess.CompletedProcess) -> tuple[float, float]:
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("FORCE"))
    return float(line.split()[1]), float(line.split()[2])


def test_fmu_falls_back_to_plain_python_and_says_why(tmp_path):
    fake = tmp_path / "fake"
    (fake / "numba").mkdir(parents=True)
    (fake / "numba" / "__init__.py").write_text(FAKE_NUMBA)
    proc = _uef_in_subprocess(tmp_path, {"PYTHONPATH": str(fake)})
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stderr.count("compiled physics unavailable") == 1, proc.stderr
    assert "numba made unavailable for this test" in proc.stderr
    normal = _uef_in_subprocess(tmp_path, {})
    assert normal.returncode == 0, normal.stderr[-2000:]
    assert "unavailable" not in normal.stderr
    f_plain, f_compiled = _force(proc), _force(normal)
    assert f_plain == pytest.approx(f_compiled, rel=REL)


def test_concurrent_cold_cache_fill(tmp_path):
    """Two processes load the same FMU into an empty cache at once: both run, same numbers, and
    the cache holds one complete copy with its compiled kernels."""
    cache = tmp_path / "cache"
    script = tmp_path / "run_uef.py"
    script.write_text(RUN_UEF)
    env = dict(ENV, IWM_COSIM_CACHE_DIR=str(cache))
    cmd = [sys.executable, str(script), str(built_fmu("PmsmUef"))]
    pipe = subprocess.PIPE
    procs = [
        subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=pipe, stderr=pipe, text=True) for _ in range(2)
    ]
    results = [p.communicate(timeout=600) for p in procs]
    for p, (_, err) in zip(procs, results, strict=True):
        assert p.returncode == 0, err[-2000:]
    forces = [_force(subprocess.CompletedProcess([], 0, out, err)) for out, err in results]
    assert forces[0] == forces[1]
    installed = [d for d in (cache / "fmu").iterdir() if not d.name.startswith(".")]
    assert len(installed) == 1 and (installed[0] / ".complete").exists()
    assert list((installed[0] / "models" / "__pycache__").glob("fastpath.uef_fast-*.nbi"))
    assert not [d for d in (cache / "fmu").iterdir() if d.name.startswith(".") and ".damaged." not in d.name]


def _package(folder: Path) -> Path:
    pkg = folder / "iwm_demo_0123456789"
    (pkg / "models").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "models" / "a.py").write_text("X = 1\n")
    return pkg


def test_relocate_installs_once_and_repairs_a_damaged_copy(tmp_path, monkeypatch):
    monkeypatch.setenv("IWM_COSIM_CACHE_DIR", str(tmp_path / "cache"))
    pkg = _package(tmp_path / "src")
    target = Path(bundle.relocate(pkg.name, [str(pkg)])[0])
    assert target == tmp_path / "cache" / "fmu" / pkg.name
    assert (target / "models" / "a.py").read_text() == "X = 1\n"
    (target / "models" / "a.py").unlink()  # damaged
    assert bundle.relocate(pkg.name, [str(pkg)]) == [str(target)]
    assert (target / "models" / "a.py").exists()


def test_relocate_falls_back_when_the_cache_cannot_be_written(tmp_path, monkeypatch, caplog):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("IWM_COSIM_CACHE_DIR", str(blocker))
    monkeypatch.setattr(bundle._LOG, "iwm_warned", False, raising=False)
    pkg = _package(tmp_path / "src")
    assert bundle.relocate(pkg.name, [str(pkg)]) == [str(pkg)]
    assert "cannot use the cache folder" in caplog.text


def test_stale_kernel_caches_are_dropped_when_a_source_changes(tmp_path):
    (tmp_path / "a.py").write_text("A = 1\n")
    cache = tmp_path / "__pycache__"
    jit._refresh_cache(tmp_path)
    (cache / "a.f-1.py311.nbi").write_text("x")
    jit._refresh_cache(tmp_path)  # unchanged sources: kept
    assert (cache / "a.f-1.py311.nbi").exists()
    (tmp_path / "b.py").write_text("B = 2\n")  # another file of the folder changed
    jit._refresh_cache(tmp_path)
    assert not (cache / "a.f-1.py311.nbi").exists()


def test_cache_root_default_and_override(monkeypatch, tmp_path):
    monkeypatch.delenv("IWM_COSIM_CACHE_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert bundle.cache_root() == tmp_path / "xdg" / "iwm-cosim"
    monkeypatch.setenv("IWM_COSIM_CACHE_DIR", str(tmp_path / "mine"))
    assert bundle.cache_root() == tmp_path / "mine"


def test_fmus_require_the_compiler():
    import zipfile

    for name in ("VehicleRoad", "DpccDrive", "PmsmUef", "DmpcController", "PidController"):
        text = zipfile.ZipFile(built_fmu(name)).read("resources/requirements.txt").decode()
        assert "numba" in text and "llvmlite" in text, name


FIRST_STEP_MODULES = textwrap.dedent(
    """
    import os, sys
    from orchestrator.core import algorithm
    from orchestrator.study import scenario_run as runs
    seen = {}
    step = algorithm.GaussSeidel.macro_step
    def first(self, *args):
        step(self, *args)
        seen.setdefault("heavy", sorted(m for m in ("pandas", "matplotlib") if m in sys.modules))
    algorithm.GaussSeidel.macro_step = first
    runs.run(sys.argv[1], scenario="const_20", stop_time=0.002)
    print("HEAVY", ",".join(seen["heavy"]) or "-", flush=True)
    """
)


def test_first_macro_step_without_pandas_or_matplotlib(tmp_path):
    """Start-up: pandas (≈0.4 s to import) and matplotlib are for results, imported after the
    stepping starts; a module that imports them at its top would show here."""
    script = tmp_path / "first_step.py"
    script.write_text(FIRST_STEP_MODULES)
    cmd = [sys.executable, str(script), str(SSP_DIR / "IwmEv.ssp")]
    proc = subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "HEAVY -" in proc.stdout.splitlines(), proc.stdout
