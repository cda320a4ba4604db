"""The DpccDrive FMU: a complete model description, and the same results as the model object."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import FmuRunner, checked_model_description, discarded_step_log, fmu_fixtures

from fmus.models.drive import DRIVE_PARAMETERS as PARAMETERS
from fmus.models.drive import DpccDriveModel, DriveParams
from fmus.slaves.dpcc_drive import OUTPUTS

R_WHEEL = 0.3
M_QUARTER = 878.0 / 4
H = 1e-3

fmu, unzipdir = fmu_fixtures("DpccDrive", "dpcc")


def test_model_description_is_complete(fmu):
    md = checked_model_description(fmu)
    var = {v.name: v for v in md.modelVariables}
    expected_in = {"v_ref": "m/s", "vx": "m/s", "omega": "rad/s"}
    expected_out = {"torque": "N.m", "theta_e": "rad", "u_d": "V", "u_q": "V"}
    expected_out |= {n: "A" for n in ("i_a", "i_b", "i_c", "i_d", "i_q")}
    for name, unit in expected_in.items():
        assert (var[name].causality, var[name].unit) == ("input", unit)
    for name, unit in expected_out.items():
        assert (var[name].causality, var[name].unit) == ("output", unit)
    # outputs are the state at the communication point: no direct feedthrough
    for unknown in md.outputs:
        assert unknown.dependencies == [], unknown.variable.name
    params = {v.name for v in md.modelVariables if v.causality == "parameter"}
    assert params == set(PARAMETERS) | {"start_steady", "torque_init", "theta_e0"}
    assert var["psi_f"].start is not None and float(var["psi_f"].start) == pytest.approx(DriveParams().psi_f)


def test_slave_exposes_every_drive_parameter_but_the_predictor_choice():
    from dataclasses import fields

    assert set(PARAMETERS) | {"predictor"} == {f.name for f in fields(DriveParams)}


def _point_mass_run(steppers, n):
    """Step drives (callables (t, v_ref, vx, omega) -> torque) each on its own quarter car."""
    v = [0.0] * len(steppers)
    log = [[] for _ in steppers]
    for k in range(n):
        t = k * H
        v_ref = min(t, 5.0)
        for j, step in enumerate(steppers):
            torque, outs = step(t, v_ref, v[j], v[j] / R_WHEEL)
            v[j] += (torque / R_WHEEL - 30.0 * math.tanh(v[j] / 0.05)) / M_QUARTER * H
            log[j].append(outs)
    return [np.array(x) for x in log]


def _model_stepper(**params):
    torque_init = params.pop("torque_init", 0.0)
    steady = params.pop("start_steady", True)
    model = DpccDriveModel(DriveParams(**params), torque=None if steady else torque_init)
    names = list(OUTPUTS)

    def step(t, v_ref, vx, omega):
        model.advance(t, H, v_ref, vx, omega)
        out = model.outputs
        return out.torque, [getattr(out, n) for n in names]

    return step


def _fmu_stepper(run, **params):
    run.init(**params)
    names = list(OUTPUTS)

    def step(t, v_ref, vx, omega):
        run.set(v_ref=v_ref, vx=vx, omega=omega)
        run.step(H)
        values = run.get(*names)
        return values[0], values

    return step


def test_fmu_equals_the_model_object_and_instances_are_independent(fmu, unzipdir):
    a = FmuRunner(fmu, "drive_fl", unzipdir)
    b = FmuRunner(fmu, "drive_fr", unzipdir)
    try:
        other = dict(v_dc=300.0, start_steady=False, torque_init=5.0, kp_speed=900.0)
        log = _point_mass_run(
            [_fmu_stepper(a), _fmu_stepper(b, **other), _model_stepper(), _model_stepper(**other)], 1500
        )
    finally:
        a.free()
        b.free()
    np.testing.assert_allclose(log[0], log[2], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(log[1], log[3], rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(log[0] - log[1])) > 1.0  # the two instances did not share state
    assert np.max(log[0][:, 0]) > 10.0  # and the drive did drive


def test_initial_outputs_follow_the_parameters(fmu, unzipdir):
    run = FmuRunner(fmu, "init", unzipdir)
    try:
        run.slave.setup(0.0)
        run.set(start_steady=False, torque_init=40.0, theta_e0=1.0)
        assert run.get("torque") == pytest.approx(40.0)  # provisional, already in init mode
        run.slave.exit_initialization(0.0)
        torque, i_q, theta = run.get("torque", "i_q", "theta_e")
        assert torque == pytest.approx(40.0)
        assert i_q == pytest.approx(40.0 / DriveParams().kt)
        assert theta == pytest.approx(1.0)
    finally:
        run.free()


def test_invalid_parameter_is_reported_and_discards_the_step(fmu, unzipdir):
    log = discarded_step_log(FmuRunner(fmu, "bad", unzipdir).init(v_dc=-1.0), H)
    assert "invalid parameters: ValueError: v_dc must be positive" in log
