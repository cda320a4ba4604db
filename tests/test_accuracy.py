"""Every master within 1 % of the monolithic reference (docs/model.md, "The coupling in any
master"): our three algorithms; libcosim, Ecos and fmpy's ``simulate_ssp`` on an exported archive;
the container FMU in fmpy.

The case is the PID car through the 0-5 m/s acceleration, where the motor's 2·f_e force sweeps
through the stator-rotor mode and the fl eccentricity reaches the air gap: where the timing of
the UEF coupling matters most (the const_20 and DMPC cases are in the study of
benchmarks/study_algorithms.py; test_reference.py checks the default system on const_20).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from test_tools import run_tool

from orchestrator.core.algorithm import ALGORITHMS
from orchestrator.study import metrics as met
from orchestrator.study.convergence import reference_run, relative_errors, worst_corner
from orchestrator.study.scenario_run import run

pytestmark = pytest.mark.slow

CASE = dict(variant="Pid", scenario="accel_0_5")
TARGET = 0.01  # the README's and the bar: every RMS metric, pooled and per corner
SIGNALS = met.metric_signals() + ["vehicle.vzr_fl"]
POINTWISE = ("vehicle.ecc_fl", "vehicle.vzr_fl", "vehicle.az")
FIRST = 1.0  # s: the pointwise comparison's span (the table)


@pytest.fixture(scope="module")
def reference(ssp):
    return {emc: reference_run(ssp, emc=emc, **CASE) for emc in (True, False)}


@pytest.fixture(scope="module")
def runs(ssp):
    """Each algorithm with the SSP's coupling, EMC on and off; and with ``uef_linearisation = 0``
    (the coupling before the UEF reported where it evaluated), EMC on."""
    out = {}
    for algorithm in ALGORITHMS:
        for mode, emc in ((1, True), (1, False), (0, True)):
            out[(algorithm, mode, emc)] = run(
                ssp,
                algorithm=algorithm,
                emc=emc,
                overrides=[f"vehicle.uef_linearisation={mode}"],
                signals=SIGNALS,
                **CASE,
            ).raise_for_status()
    return out


def _within(metrics: dict, ref: dict, what: str) -> dict:
    err = relative_errors(metrics, ref)
    for key in met.METRIC_KEYS:
        assert abs(err[key]) < TARGET, (what, key, err[key])
    assert worst_corner(err) < TARGET, (what, err["corners"])
    return err


def test_every_algorithm_within_one_percent_on_every_metric_and_the_emc_effect(runs, reference):
    ref_effect = reference[True]["metrics"]["re_rms"] / reference[False]["metrics"]["re_rms"]
    for algorithm in ALGORITHMS:
        on, off = runs[(algorithm, 1, True)], runs[(algorithm, 1, False)]
        _within(on.metrics, reference[True]["metrics"], algorithm)
        _within(off.metrics, reference[False]["metrics"], f"{algorithm}, EMC off")
        effect = on.metrics["re_rms"] / off.metrics["re_rms"]  # the paper's RE with / without UEF
        assert abs(effect / ref_effect - 1) < TARGET, (algorithm, effect, ref_effect)


def test_the_coupling_before_understated_the_eccentricity_by_a_third_in_jacobi(runs, reference):
    err = relative_errors(runs[("jacobi", 0, True)].metrics, reference[True]["metrics"])
    assert err["re_rms"] < -0.25 and err["bva_rms"] < -0.10  # measured: -33 % and -15 %


@pytest.mark.parametrize("algorithm", [a for a in ALGORITHMS if ALGORITHMS[a].fresh])
def test_where_the_uef_is_evaluated_at_the_step_start_nothing_changes_bit_for_bit(runs, algorithm):
    """Gauss-Seidel and ordered Jacobi evaluate the UEF at the vehicle's eccentricity at its step's
    start, so the re-expansion is the identity: the result is the earlier coupling's, bit for bit
    (so the paper's tables, run with Gauss-Seidel, do not move)."""
    a, b = runs[(algorithm, 1, True)].recording, runs[(algorithm, 0, True)].recording
    assert np.array_equal(a.to_numpy(), b.to_numpy())


# The largest pointwise error over the first second, % of the signal's largest magnitude (the
# issue's table, ecc_fl / vzr_fl / az; default road seed), as docs/model.md states it.
POINTWISE_TABLE = {
    ("gauss-seidel", 1): (1.23, 3.84, 4.33),
    ("jacobi", 1): (14.5, 41.6, 49.3),
    ("jacobi-ordered", 1): (8.61, 24.4, 28.1),
    ("jacobi", 0): (15.5, 37.6, 44.1),
}


def test_pointwise_errors_are_the_tables(runs, reference):
    """Pointwise the masters still differ: each samples the drive's angle and currents at another
    time (Jacobi two steps before Gauss-Seidel), a delay of the motor's rotating force that moves
    the response's phase, not its RMS (the metrics above), and the coupling does not change it."""
    ref = reference[True]["recording"].loc[:FIRST]
    for (algorithm, mode), stated in POINTWISE_TABLE.items():
        rec = runs[(algorithm, mode, True)].recording.loc[:FIRST]
        for s, value in zip(POINTWISE, stated, strict=True):
            got = 100 * float(np.max(np.abs(rec[s] - ref[s])) / np.max(np.abs(ref[s])))
            assert got == pytest.approx(value, rel=0.05), (algorithm, mode, s, got)


def _metrics(rows: np.ndarray, names: list[str], reference: dict) -> dict:
    """The metrics of a tool's recording (row k at k·H, k = 1..n) over the reference's window."""
    times = np.arange(1, len(rows) + 1) * 1e-3
    df = pd.DataFrame(rows, columns=names, index=pd.Index(times, name="time"))
    return met.compute_metrics(df, reference["window"])


@pytest.fixture(scope="module")
def exported(ssp, tmp_path_factory):
    from orchestrator.core.export import export
    from orchestrator.study.scenario_run import ScenarioRun

    return export(ScenarioRun(ssp, **CASE), tmp_path_factory.mktemp("exported") / "accel.ssp")["out"]


def test_libcosim_on_an_exported_archive_within_one_percent(exported, reference, tmp_path):
    stop = float(reference[True]["recording"].index[-1])
    rows = run_tool("libcosim", exported, stop, tmp_path, signals=met.metric_signals())
    _within(_metrics(rows, met.metric_signals(), reference[True]), reference[True]["metrics"], "libcosim")


def test_ecos_on_an_exported_archive_within_one_percent(exported, reference, tmp_path):
    """Ecos reads az before the step's new controller forces are set (README, the tools table):
    percents pointwise, nothing in the RMS metrics."""
    stop = float(reference[True]["recording"].index[-1])
    rows = run_tool("ecos", exported, stop, tmp_path, parameter_set="export", signals=met.metric_signals())
    _within(_metrics(rows, met.metric_signals(), reference[True]), reference[True]["metrics"], "Ecos")


def test_fmpy_simulate_ssp_on_an_exported_archive_within_one_percent(exported, reference, tmp_path):
    """fmpy starts every connector at 0 and labels a row with its step's start (README)."""
    stop = float(reference[True]["recording"].index[-1])
    params = "resources/fmpy_parameters.ssv"
    rows = run_tool(
        "fmpy", exported, stop, tmp_path, step=1e-3, parameters=params, signals=met.metric_signals()
    )
    df = pd.DataFrame(
        rows[:, 1:], columns=met.metric_signals(), index=pd.Index(rows[:, 0] + 1e-3, name="time")
    )
    _within(met.compute_metrics(df, reference[True]["window"]), reference[True]["metrics"], "fmpy")


def test_the_container_fmu_in_fmpy_within_one_percent(ssp, reference, tmp_path):
    from fmpy import simulate_fmu

    from orchestrator.study.system_fmu import build_container

    info = build_container(ssp, out=tmp_path / "Accel.fmu", **CASE)
    stop = float(reference[True]["recording"].index[-1])
    r = simulate_fmu(str(info.path), stop_time=stop, output_interval=1e-3, output=met.metric_signals())
    df = pd.DataFrame({s: r[s] for s in met.metric_signals()}, index=pd.Index(r["time"], name="time"))
    _within(met.compute_metrics(df, reference[True]["window"]), reference[True]["metrics"], "container")
