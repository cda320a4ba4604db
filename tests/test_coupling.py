"""The UEF coupling in any master (docs/design.md §5, docs/model.md "The coupling in any master"):
the vehicle's re-expansion of the UEF, the ordered Jacobi algorithm, the fallbacks and warnings."""

from __future__ import annotations

import logging
import shutil
import zipfile

import numpy as np
import pytest
from conftest import FMU_DIR, ROOT, FmuRunner, built_fmu
from lxml import etree

from fmus.models.motor import MotorGeometry
from fmus.models.uef import UefModel
from fmus.models.vehicle import LinearUef
from fmus.models.vertical import CORNERS
from orchestrator.core import algorithm as algo
from orchestrator.core.pack import pack
from orchestrator.study.coupling import coupling_warnings
from orchestrator.study.scenario_run import prepared, run

GAP = MotorGeometry().air_gap


# -- the re-expansion (fmus.models.vehicle.LinearUef.reexpanded) -------------------------------
def _cubic(rng):
    """A random cubic characteristic on four corners: F and its three derivatives."""
    a0, a2, a3 = (rng.normal(size=4) * s for s in (50.0, 1e9, 3e12))
    a1 = 2.25e6 * (1 + 0.1 * rng.normal(size=4))  # about the real UEF's (below the bearing's)
    return (
        lambda e: a0 + e * (a1 + e * (a2 + e * a3)),
        lambda e: a1 + e * (2 * a2 + 3 * a3 * e),
        lambda e: 2 * a2 + 6 * a3 * e,
        lambda e: 6 * a3 + 0 * e,
    )


def test_reexpansion_is_exact_for_a_cubic_and_the_identity_at_its_own_point():
    rng = np.random.default_rng(3)
    f, k1, k2, k3 = _cubic(rng)
    ev, e0 = rng.uniform(-0.6 * GAP, 0.6 * GAP, (2, 4))
    law = LinearUef.reexpanded(e0, f(ev), k1(ev), k2(ev), k3(ev), ev, GAP)
    scale = np.abs(f(e0)) + np.abs(k1(e0) * GAP)
    np.testing.assert_allclose(law.f0, f(e0), rtol=0, atol=1e-9 * scale.max())
    np.testing.assert_allclose(law.k, k1(e0), rtol=1e-11)
    assert np.array_equal(law.ecc0, e0)
    # at its own point it is the plain interface-Jacobian law, bit for bit
    same = LinearUef.reexpanded(ev, f(ev), k1(ev), k2(ev), k3(ev), ev, GAP)
    assert np.array_equal(same.f0, f(ev)) and np.array_equal(same.k, k1(ev))


@pytest.fixture(scope="module")
def uef():
    """The UEF model on its exact (quadrature) path, whose derivatives are analytic."""
    return UefModel(MotorGeometry(), fast=False)


def _characteristic(model, e):
    r = model.evaluate(e, 40.0, -65.0, 25.0, 1.1)
    return r.force, r.dforce_de, r.d2force_de2, r.d3force_de3


def test_reexpanding_the_real_uef_errs_by_the_fourth_power_of_the_distance(uef):
    ev = 2e-4
    f, k1, k2, k3 = _characteristic(uef, ev)
    errs = []
    for d in (2e-4, 1e-4, 5e-5):
        law = LinearUef.reexpanded(np.full(4, ev + d), f, k1, k2, k3, np.full(4, ev), GAP)
        true_f, true_k = _characteristic(uef, ev + d)[:2]
        errs.append((abs(law.f0[0] - true_f), abs(law.k[0] - true_k)))
    for (ef0, ek0), (ef1, ek1) in zip(errs, errs[1:], strict=False):
        assert 12 < ef0 / ef1 < 20  # O(d^4): 16 per halving
        assert 6 < ek0 / ek1 < 10  # the stiffness O(d^3): 8
    # small against the force itself: 0.2 mm is as far as a Jacobi step moves at resonance
    assert errs[0][0] < 1e-3 * abs(f)


def test_reexpansion_ends_at_the_air_gap(uef):
    inside, edge = 0.9 * GAP, GAP
    # evaluated inside, the vehicle beyond the gap: the force held at the edge, no stiffness
    law = LinearUef.reexpanded(np.full(4, 1.5 * GAP), *_characteristic(uef, inside), np.full(4, inside), GAP)
    f_edge = _characteristic(uef, edge)[0]
    assert law.f0[0] == pytest.approx(f_edge, rel=3e-5) and law.k[0] == 0.0  # O(d^4): 6e-6 at d = 0.1 gap
    # evaluated at the edge (clamped), the vehicle back inside: the inside characteristic
    law = LinearUef.reexpanded(np.full(4, inside), *_characteristic(uef, edge), np.full(4, edge), GAP)
    f_in, k_in = _characteristic(uef, inside)[:2]
    assert law.f0[0] == pytest.approx(f_in, rel=3e-5)  # O(d^4): 8e-6
    assert law.k[0] == pytest.approx(k_in, rel=5e-4)  # O(d^3): 2.3e-4 next to the edge


# -- ordered Jacobi ---------------------------------------------------------------------------
class _Unit:
    def __init__(self, name, multiple, log):
        self.name, self.multiple, self.log = name, multiple, log

    def push(self, t):
        self.log.append(("push", self.name, t))

    def step(self, t, h):
        self.log.append(("step", self.name, t, h))

    def pull(self, t):
        self.log.append(("pull", self.name, t))


def test_ordered_jacobi_steps_all_then_updates_each_input_in_order():
    log: list = []
    a, b = _Unit("a", 1, log), _Unit("b", 2, log)
    alg = algo.make("jacobi-ordered", [a, b])
    alg.macro_step(0, 0.0, 1.0, 3)
    assert log == [
        ("step", "a", 0.0, 1.0), ("step", "b", 0.0, 2.0), ("pull", "a", 1.0), ("pull", "b", 2.0),
        ("push", "a", 1.0), ("pull", "a", 1.0),  # b is not due at step 1: its inputs wait
    ]  # fmt: skip
    log.clear()
    alg.macro_step(1, 1.0, 1.0, 3)
    assert log == [
        ("step", "a", 1.0, 1.0), ("pull", "a", 2.0),
        ("push", "a", 2.0), ("pull", "a", 2.0), ("push", "b", 2.0), ("pull", "b", 2.0),
    ]  # fmt: skip
    log.clear()
    alg.macro_step(2, 2.0, 1.0, 3)  # the last step: b's cut to 1, everything updated at the end
    assert log[:3] == [("step", "a", 2.0, 1.0), ("step", "b", 2.0, 1.0), ("pull", "a", 3.0)]
    assert log[-4:] == [("push", "a", 3.0), ("pull", "a", 3.0), ("push", "b", 3.0), ("pull", "b", 3.0)]
    assert set(algo.ALGORITHMS) == {"gauss-seidel", "jacobi", "jacobi-ordered"}


# -- the VehicleRoad FMU: mode, fallback, warning ---------------------------------------------
def _vehicle_run(fmu, unzipdir, name, *, mode, feed_point: bool, shift: float = 0.0, steps=40):
    """``steps`` macro steps fed a cubic UEF characteristic per corner, evaluated at the vehicle's
    eccentricity at the step's start minus ``shift``; returns the recorded eccentricities."""
    f, k1, k2, k3 = _cubic(np.random.default_rng(7))
    run_ = FmuRunner(fmu, name, unzipdir).init(uef_linearisation=mode)
    try:
        out = []
        for _ in range(steps):
            e = np.array(run_.get(*(f"ecc_{c}" for c in CORNERS)))
            ev = e - shift
            values = {}
            for i, c in enumerate(CORNERS):
                values |= {f"torque_{c}": 20.0, f"f_uef_{c}": f(ev)[i], f"k_uef_{c}": k1(ev)[i]}
                if mode == 1:
                    values |= {f"k1_uef_{c}": k1(ev)[i], f"k2_uef_{c}": k2(ev)[i], f"k3_uef_{c}": k3(ev)[i]}
                    if feed_point:
                        values[f"ecc_uef_{c}"] = ev[i]
            run_.set(**values)
            run_.step(1e-3)
            out.append(e)
        return np.array(out), run_.log()
    finally:
        run_.free()


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    from fmpy import extract

    fmu = built_fmu("VehicleRoad")
    return fmu, extract(str(fmu), str(tmp_path_factory.mktemp("vehicle")))


def test_reexpanded_uef_from_a_stale_point_is_the_uef_at_the_step_start(vehicle):
    fmu, unzipdir = vehicle
    own, _ = _vehicle_run(fmu, unzipdir, "own", mode=0, feed_point=False)
    same, _ = _vehicle_run(fmu, unzipdir, "same", mode=1, feed_point=True)
    assert np.array_equal(own, same)  # evaluated where the vehicle is: the same law, bit for bit
    stale, _ = _vehicle_run(fmu, unzipdir, "stale", mode=1, feed_point=True, shift=1e-4)
    # a cubic characteristic re-expands exactly: only round-off of the larger terms remains
    np.testing.assert_allclose(stale, own, rtol=0, atol=1e-9 * np.abs(own).max())
    wrong, _ = _vehicle_run(fmu, unzipdir, "wrong", mode=0, feed_point=False, shift=1e-4)
    assert np.abs(wrong - own).max() > 1e-3 * np.abs(own).max()  # what mode 0 makes of it


def test_mode_1_without_the_point_falls_back_with_one_warning(vehicle):
    fmu, unzipdir = vehicle
    own, _ = _vehicle_run(fmu, unzipdir, "own", mode=0, feed_point=False)
    fallback, log = _vehicle_run(fmu, unzipdir, "fallback", mode=1, feed_point=False)
    assert np.array_equal(own, fallback)
    for c in CORNERS:
        assert log.count(f"input ecc_uef_{c} was never set") == 1, log


# -- the orchestrator's warnings ----------------------------------------------------------------
@pytest.fixture(scope="module")
def archive(tmp_path_factory):
    for name in ("VehicleRoad", "PmsmUef", "DpccDrive", "DmpcController", "PidController"):
        built_fmu(name)
    return pack(FMU_DIR, tmp_path_factory.mktemp("ssp"), sources=ROOT / "ssp", name="IwmEv.ssp")


def _warnings(ssp, **kw):
    with prepared(ssp, variant="Passive", stop_time=0.02, **kw) as prep:
        return coupling_warnings(prep.execution)


@pytest.mark.parametrize("algorithm", list(algo.ALGORITHMS))
def test_the_projects_ssp_warns_of_nothing_in_any_algorithm(archive, algorithm):
    assert _warnings(archive, algorithm=algorithm) == []
    assert _warnings(archive, algorithm=algorithm, overrides=["vehicle.uef_linearisation=0"]) == (
        []
        if algo.ALGORITHMS[algorithm].fresh
        else _warnings(archive, algorithm="jacobi", overrides=["vehicle.uef_linearisation=0"])
    )


def test_mode_0_under_jacobi_is_named_with_the_fix(archive, caplog):
    with caplog.at_level(logging.WARNING, logger="orchestrator.study.coupling"):
        found = _warnings(archive, algorithm="jacobi", overrides=["vehicle.uef_linearisation=0"])
    assert len(found) == 1 and "uef_linearisation = 0 with algorithm 'jacobi'" in found[0]
    assert "set vehicle.uef_linearisation = 1" in found[0]
    assert any("with algorithm 'jacobi'" in r.getMessage() for r in caplog.records)  # logged by prepared
    assert _warnings(archive, algorithm="jacobi", overrides=["vehicle.uef_linearisation=0"], emc=False) == []
    assert (
        _warnings(archive, algorithm="jacobi", overrides=["vehicle.uef_linearisation=0"], coupling="zoh")
        == []
    )


@pytest.fixture(scope="module")
def unwired(archive, tmp_path_factory):
    """The project's SSP unpacked, without the connections to ``vehicle.ecc_uef_<c>`` and
    ``vehicle.k2_uef_<c>`` in ``Passive.ssd``."""
    folder = tmp_path_factory.mktemp("unwired") / "ssp [x] %#"
    with zipfile.ZipFile(archive) as z:
        z.extractall(folder)
    path = folder / "Passive.ssd"
    tree = etree.parse(str(path))
    for conn in tree.iter("{*}Connection"):
        if conn.get("endConnector", "").startswith(("ecc_uef_", "k2_uef_")):
            conn.getparent().remove(conn)
    for conn in tree.iter("{*}Connector"):
        if conn.get("name", "").startswith(("ecc_uef_", "k2_uef_")):
            conn.getparent().remove(conn)
    path.write_bytes(etree.tostring(tree, xml_declaration=True, encoding="UTF-8"))
    yield folder
    shutil.rmtree(folder, ignore_errors=True)


def test_unconnected_point_is_named_and_the_fmu_falls_back_with_a_warning(unwired, caplog):
    found = _warnings(unwired, algorithm="jacobi")
    assert any(
        "vehicle.ecc_uef_fl, vehicle.ecc_uef_fr, vehicle.ecc_uef_rl, vehicle.ecc_uef_rr are not connected"
        in w
        for w in found
    ), found
    assert any("vehicle.k2_uef_fl" in w and "connect the UEF's dforce_de" in w for w in found), found
    assert [w for w in _warnings(unwired) if "k2_uef" in w] == []  # Gauss-Seidel needs no re-expansion
    with caplog.at_level(logging.WARNING):
        r = run(unwired, variant="Passive", stop_time=0.01, algorithm="jacobi").raise_for_status()
    assert r.steps == 10
    fmu_log = [rec.getMessage() for rec in caplog.records if rec.name == "orchestrator.fmu"]
    assert sum("input ecc_uef_fl was never set" in m for m in fmu_log) == 1, fmu_log


def test_a_restored_state_brings_the_wiring_record_and_no_repeat_warning(vehicle):
    """Input values are state in FMI 2.0: a fresh instance given the state of a wired one
    re-expands as it would (no fallback), and rolling back does not repeat a warning."""
    fmu, unzipdir = vehicle
    f, k1, k2, k3 = _cubic(np.random.default_rng(7))
    a = FmuRunner(fmu, "wired", unzipdir).init(uef_linearisation=1)
    b = FmuRunner(fmu, "fresh", unzipdir).init(uef_linearisation=1)
    try:
        e = np.array(a.get(*(f"ecc_{c}" for c in CORNERS)))
        ev = e - 1e-4  # a stale point: the fallback would give another result
        values = {}
        for i, c in enumerate(CORNERS):
            values |= {
                f"torque_{c}": 20.0,
                f"f_uef_{c}": f(ev)[i],
                f"k_uef_{c}": k1(ev)[i],
                f"ecc_uef_{c}": ev[i],
            }
            values |= {f"k1_uef_{c}": k1(ev)[i], f"k2_uef_{c}": k2(ev)[i], f"k3_uef_{c}": k3(ev)[i]}
        a.set(**values)
        data = a.fmu.serializeFMUstate(state := a.fmu.getFMUstate())
        a.fmu.freeFMUstate(state)
        a.step(1e-3)
        s = b.fmu.deSerializeFMUstate(data)
        b.fmu.setFMUstate(s)
        b.fmu.freeFMUstate(s)
        b.step(1e-3)
        names = [f"ecc_{c}" for c in CORNERS]
        assert a.get(*names) == b.get(*names)
        assert "never set" not in b.log()
    finally:
        a.free()
        b.free()
    c = FmuRunner(fmu, "unwired", unzipdir).init(uef_linearisation=1)
    try:
        state = c.fmu.getFMUstate()
        for _ in range(3):
            c.fmu.setFMUstate(state)
            c.time = 0.0
            c.step(1e-3)
        c.fmu.freeFMUstate(state)
        assert c.log().count("input ecc_uef_fl was never set") == 1
    finally:
        c.free()


def test_a_gap_the_uef_does_not_share_is_named(archive):
    found = _warnings(archive, overrides=["vehicle.gap=0.0007"])
    assert len(found) == 1 and "vehicle.gap = 0.0007 but uef_fl.air_gap = 0.0008" in found[0], found


def test_step_multiples_make_the_coupling_stale_only_where_the_uef_lags_the_vehicle(archive):
    uefs = {f"uef_{c}": 2 for c in CORNERS}
    mode0 = ["vehicle.uef_linearisation=0"]
    assert _warnings(archive, overrides=mode0, multiples={"uef_fl": 2}) != []
    assert _warnings(archive, overrides=mode0, multiples={**uefs, "vehicle": 2}) == []
    assert _warnings(archive, multiples={"uef_fl": 2}) == []  # the SSP's coupling re-expands
