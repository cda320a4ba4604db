"""The monolithic reference and the convergence study: the co-simulation's own error."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import FMU_DIR, ROOT, built_fmu

from orchestrator.core.algorithm import ALGORITHMS
from orchestrator.core.pack import pack
from orchestrator.study.convergence import convergence, reference_run, relative_errors
from orchestrator.study.metrics import METRIC_KEYS
from orchestrator.study.scenario_run import run

CONST_20_TEST = 3.0  # s of const_20 (the test length); the RMS window is then 1-3 s


@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    for name in ("VehicleRoad", "PmsmUef", "DpccDrive", "DmpcController", "PidController"):
        built_fmu(name)
    return pack(FMU_DIR, tmp_path_factory.mktemp("ssp"), sources=ROOT / "ssp", name="IwmEv.ssp")


@pytest.mark.slow
def test_reference_agrees_with_itself_at_half_its_step(archive):
    common = dict(variant="Passive", scenario="const_20", stop_time=1.4)  # RMS window 1-1.4 s
    coarse = reference_run(archive, step=1e-4, **common)
    fine = reference_run(archive, step=5e-5, **common)
    err = relative_errors(coarse["metrics"], fine["metrics"])
    for key in METRIC_KEYS:  # measured: 3.0e-5 (pitch, the smallest RMS here) down to 1e-9 (tdl)
        assert abs(err[key]) < 4e-5, (key, err[key])  # the README says 4e-5; the co-simulation: 0.35 %
    # and the recording has the orchestrator's columns, units and sample times
    df = coarse["recording"]
    assert df.attrs["units"]["vehicle.ecc_fl"] == "m" and df.attrs["units"]["uef_fl.force"] == "N"
    np.testing.assert_allclose(df.index.to_numpy(), np.arange(1401) * 1e-3, rtol=0, atol=1e-12 * df.index[-1])


@pytest.mark.slow
def test_reference_couples_the_uef_and_the_emc_switch_removes_it(archive):
    common = dict(variant="Passive", scenario="const_20", stop_time=1.3)  # RMS window 1-1.3 s
    on = reference_run(archive, **common)
    off = reference_run(archive, emc=False, **common)
    # the UEF softens the bearing: more eccentricity with EMC, and the UEF is computed either way
    assert on["metrics"]["re_rms"] > 1.5 * off["metrics"]["re_rms"]
    assert np.sqrt(np.mean(off["recording"]["uef_fl.force"] ** 2)) > 10.0


@pytest.fixture(scope="module")
def study(archive):
    """The default system (DMPC) at the default macro step, every algorithm and both couplings,
    against the reference."""
    return convergence(archive, scenario="const_20", stop_time=CONST_20_TEST, steps=[1e-3])


@pytest.mark.slow
def test_default_step_reproduces_the_reference_within_the_readmes_0_35_percent(study):
    assert study["default_step"] == 1e-3
    runs = [r for r in study["runs"] if r["coupling"] == "jacobian"]
    assert sorted(r["algorithm"] for r in runs) == sorted(ALGORITHMS)
    for jac in runs:  # README: within 0.35 % on every metric with Gauss-Seidel, 1 % with the others
        bound = 0.0035 if jac["algorithm"] == "gauss-seidel" else 0.01
        for key in METRIC_KEYS:
            assert abs(jac["rel_err"][key]) < bound, (jac["algorithm"], key, jac["rel_err"][key])
        for corner, errs in jac["rel_err"]["corners"].items():
            for key, e in errs.items():
                assert abs(e) < bound, (jac["algorithm"], corner, key, e)


@pytest.mark.slow
def test_interface_jacobian_beats_the_zero_order_hold_on_eccentricity(study):
    by = {r["coupling"]: r for r in study["runs"] if r["algorithm"] == "gauss-seidel"}
    jac, zoh = abs(by["jacobian"]["rel_err"]["re_rms"]), abs(by["zoh"]["rel_err"]["re_rms"])
    assert zoh > 3 * jac and zoh > 0.01  # the ZOH's numerical damping is real and large
    assert by["zoh"]["metrics"]["re_rms"] < study["reference"]["re_rms"]  # it understates RE


@pytest.mark.slow
def test_study_numbers_come_from_the_runs(study):
    ref = study["reference"]
    for r in study["runs"]:
        for key in METRIC_KEYS:
            assert r["rel_err"][key] == pytest.approx((r["metrics"][key] - ref[key]) / ref[key], rel=1e-12)
        assert math.isclose(r["max_abs_rel_err"], max(abs(r["rel_err"][k]) for k in METRIC_KEYS))
        worst = r["max_abs_rel_err_metric"]  # the metric the console's line names
        assert abs(r["rel_err"][worst]) == r["max_abs_rel_err"]
    assert study["runs"][0]["metrics"] != study["runs"][1]["metrics"]
    assert study["controller"] == "DMPC" and study["provenance"]["spec"]["scenario"] == "const_20"


def test_zoh_coupling_is_what_a_tool_ignoring_k_uef_gets(archive):
    """``coupling='zoh'`` is the same as holding the vehicle's k_uef inputs at zero."""
    common = dict(variant="Passive", scenario="const_20", stop_time=0.1)
    zoh = run(archive, coupling="zoh", signals=["vehicle.ecc_fl", "vehicle.k_uef_fl"], **common)
    jac = run(archive, signals=["vehicle.ecc_fl", "vehicle.k_uef_fl"], **common)
    assert np.all(zoh.recording["vehicle.k_uef_fl"] == 0.0)
    assert np.all(jac.recording["vehicle.k_uef_fl"].iloc[1:] > 1e6)
    assert not np.array_equal(zoh.recording["vehicle.ecc_fl"], jac.recording["vehicle.ecc_fl"])
