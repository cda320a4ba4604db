"""The controller-tuning driver (benchmarks/tune_dmpc.py) on synthetic results: its objective, its
Pareto filter, its search and its report; the co-simulations themselves are the sweep's (tested in
test_cli and test_cluster)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from benchmarks import tune_dmpc as td
from benchmarks.study_controllers import KEYS, TARGETS


def reductions_meeting(offset: float) -> dict:
    return {scen: {k: t + offset for k, t in targets.items()} for scen, targets in TARGETS.items()}


def test_shortfall_counts_missed_points_and_losses_to_the_pid():
    assert td.shortfall(reductions_meeting(0.0), None) == 0.0
    assert td.shortfall(reductions_meeting(1.0), reductions_meeting(0.0)) == 0.0
    red = reductions_meeting(0.0)
    red["accel_0_5"]["roll_rms"] -= 4.0  # 4 points short of the target ...
    pid = reductions_meeting(0.0)
    pid["const_20"]["bva_rms"] += 2.5  # ... and 2.5 points worse than the PID elsewhere
    # roll: 4 short of the target and 4 below the PID (which meets it); bva: 2.5 below the PID
    assert td.shortfall(red, pid) == pytest.approx(4.0 + 4.0 + 2.5)
    assert td.shortfall(red, None) == pytest.approx(4.0)


def test_pid_distance_is_zero_on_the_papers_pid_column():
    assert td.pid_distance(dict(td.PID_TARGET)) == 0.0
    off = {**td.PID_TARGET, "roll_rms": td.PID_TARGET["roll_rms"] + 3.0}
    assert td.pid_distance(off) == pytest.approx(9.0)
    assert td.PID_TARGET["roll_rms"] == pytest.approx(100 * (1 - 0.0038 / 0.0054))  # Table 2, not rounded


def test_pareto_mask_keeps_exactly_the_non_dominated_points():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(200, 2))
    keep = td.pareto_mask(pts)
    for i, p in enumerate(pts):
        dominated = any(np.all(q >= p) and np.any(q > p) for q in pts)
        assert keep[i] == (not dominated)
    assert td.pareto_mask(np.array([[1.0, 1.0], [1.0, 1.0]])).all()  # equal points dominate nothing


def test_the_global_design_is_deterministic_log_uniform_and_starts_at_the_defaults():
    defaults = {"controller.ref_acc": 0.84, "controller.ref_roll": 0.008}
    a = td.sobol(tuple(defaults), defaults, 64, seed=7)
    assert a == td.sobol(tuple(defaults), defaults, 64, seed=7) and a[0] == defaults
    ratios = np.log([[p[k] / defaults[k] for k in defaults] for p in a[1:]]) / np.log(td.SPAN)
    assert ratios.min() >= -1 and ratios.max() <= 1
    assert np.all(np.abs(ratios.mean(axis=0)) < 0.1)  # balanced around the defaults


class FakeTuner:
    """Co-simulations replaced by a smooth function with its optimum at ``ref_acc = 2``."""

    def __init__(self):
        self.calls = []

    def sweep(self, name, variant, design, **kw):
        self.calls.append(name)
        return [{"const_20": {"x": np.log(p["controller.ref_acc"] / 2.0) ** 2}} for p in design]


def test_pattern_search_walks_to_the_optimum_and_refines_its_step():
    tuner = FakeTuner()
    start = {"controller.ref_acc": 0.5}
    best, score, log = td.pattern_search(
        tuner, "t", "V", start, np.log(0.25) ** 2, lambda r: r["const_20"]["x"], rounds=4
    )
    assert best["controller.ref_acc"] == pytest.approx(2.0) and score == pytest.approx(0.0, abs=1e-12)
    assert [entry["improved"] for entry in log] == [True, True, False, False]
    assert log[-1]["factor"] < log[0]["factor"]


def test_the_report_tables_and_figure(tmp_path):
    from benchmarks.tune_report import worst_misses, write_report

    rng = np.random.default_rng(0)
    metrics = {scen: dict.fromkeys(KEYS, 1.0) for scen in TARGETS}
    red = reductions_meeting(-1.0)
    seeds = {
        s: {"passive": metrics, "pid_red": reductions_meeting(-5.0), "dmpc_red": red, "shortfall": 12.0}
        for s in (1, 2, 3)
    }
    report = {
        "runs": 10,
        "wall_s": 1.0,
        "batches": [{"name": "x", "runs": 10, "wall_s": 1.0}],
        "pid": {"parameters": {"controller.kp_heave": 1.0}, "distance": 2.0},
        "dmpc": {"parameters": {"controller.ref_acc": 1.0}, "shortfall": 12.0, "default_shortfall": 20.0},
        "seeds": seeds,
        "centralised": [
            {
                "reductions": {
                    scen: {k: float(rng.normal(t, 5)) for k, t in TARGETS[scen].items()} for scen in TARGETS
                }
            }
            for _ in range(30)
        ],
    }
    write_report(report, tmp_path)
    text = (tmp_path / "tuning.md").read_text()
    assert text.count("| Body acceleration (m/s²) |") == 2 and "shortfall 12.0" in text
    assert (tmp_path / "pareto.png").stat().st_size > 10_000
    assert len(worst_misses(red)) == 12 and worst_misses(reductions_meeting(0.0)) == []


# -- the centralised MPC's reach (benchmarks/reach_mpc.py) ---------------------------------------


def test_reach_cube_maps_to_the_documented_ranges_and_the_centre_to_the_defaults():
    from benchmarks import reach_mpc as rm
    from benchmarks.study_cosim_controllers import default_value

    centre = rm.decode(rm.encode_defaults())
    for name in rm.DIMENSIONS:
        assert centre[f"controller.{name}"] == pytest.approx(default_value(name), rel=1e-12)
    lo, hi = rm.decode(np.zeros(len(rm.DIMENSIONS))), rm.decode(np.ones(len(rm.DIMENSIONS)))
    for name in rm.REFS:
        k = f"controller.{name}"
        assert lo[k] == pytest.approx(default_value(name) / rm.REF_SPAN)
        assert hi[k] == pytest.approx(default_value(name) * rm.REF_SPAN)
    assert (lo["controller.horizon"], hi["controller.horizon"]) == (6, 16)
    assert (lo["controller.period"], hi["controller.period"]) == (0.003, 0.008)
    assert (lo["controller.fast_filter"], hi["controller.fast_filter"]) == (0.0, 1.0)
    with pytest.raises(ValueError, match="unit cube"):
        rm.decode(np.full(len(rm.DIMENSIONS), 1.5))


def test_worst_margin_names_the_binding_metric():
    from benchmarks import reach_mpc as rm

    red = reductions_meeting(2.0)["const_20"]
    assert rm.worst_margin(red, "const_20") == pytest.approx(2.0)
    red["re_rms"] -= 5.0
    assert rm.worst_margin(red, "const_20") == pytest.approx(-3.0)
    assert rm.binding(red, "const_20") == "re_rms"
    assert rm.worst_margin(red, "const_20", skip="re_rms") == pytest.approx(2.0)
    assert rm.worst_margin(red, "const_20", band=3.0) == pytest.approx(0.0)


def test_coordinate_search_climbs_to_the_optimum_and_halves_its_step():
    from benchmarks import reach_mpc as rm

    target = np.array([0.75, 0.25, 0.5])

    def evaluate(moves, _round):
        return [-float(np.sum((np.asarray(v) - target) ** 2)) for v in moves]

    u0 = np.full(3, 0.5)
    u, score, log = rm.coordinate_search(evaluate, u0, evaluate([u0], 0)[0], rounds=8)
    assert np.allclose(u, target) and score == pytest.approx(0.0, abs=1e-12)
    assert log[0]["improved"] and not log[-1]["improved"] and log[-1]["step"] < log[0]["step"]
    assert all(0.0 <= x <= 1.0 for x in u)


def test_reach_pipeline_keeps_failed_runs_out_and_writes_its_report(tmp_path, monkeypatch):
    """The whole driver on a fake sweep: one run per batch fails (left out, not fatal); the best
    point is the one the fake's optimum favours; report and figure written."""
    from benchmarks import reach_mpc as rm

    class Fake(td.Tuner):
        def sweep(self, name, variant, design, *, seed=1, fixed=(), scenarios=td.SCENARIOS, failures="raise"):
            assert variant == "Passive" or (fixed == ("controller.centralised=true",) and failures == "skip")
            out = []
            for j, d in enumerate(design):
                if variant == "Passive":
                    out.append({s: dict.fromkeys(KEYS, 1.0) for s in scenarios})
                    continue
                # better the smaller ref_re (a larger RE weight), and worse with ref_acc
                x = d["controller.ref_re"] / 1.5e-3 + 0.2 * d["controller.ref_acc"] / 0.84
                out.append({} if j == 1 else {s: {k: 0.5 + 0.1 * x for k in KEYS} for s in scenarios})
            self.runs += len(design) * len(scenarios)
            return out

    monkeypatch.setattr(rm, "Tuner", Fake)
    assert rm.main(["--out", str(tmp_path), "--samples", "8", "--rounds", "2"]) == 0
    report = json.loads((tmp_path / "reach.json").read_text())
    for scen in TARGETS:
        b = report["best"][scen]
        assert b["worst_margin"] >= b["global_best"]
        assert b["parameters"]["controller.ref_re"] == pytest.approx(1.5e-3 / rm.REF_SPAN)
    assert (tmp_path / "reach.png").stat().st_size > 10_000
    assert "| const_20, seed 2 (targets − 3) |" in (tmp_path / "reach.md").read_text()
    # go on with one table's search: its log grows, the other's stays, runs add up
    more = tmp_path / "more"
    argv = ["--out", str(more), "--samples", "8", "--rounds", "1", "--scenarios", "const_20"]
    first = str(tmp_path / "reach.json")
    assert rm.main([*argv, "--resume", first, "--compare", first]) == 0
    again = json.loads((more / "reach.json").read_text())
    assert len(again["best"]["const_20"]["search"]) == len(report["best"]["const_20"]["search"]) + 1
    assert again["best"]["accel_0_5"] == report["best"]["accel_0_5"]
    assert again["runs"] > report["runs"] and len(again["points"]) > len(report["points"])
    table = (more / "reach.md").read_text()
    assert "| const_20 | re_rms | +5.0 |" in table and (more / "reach.png").stat().st_size > 10_000


def test_band_rms_splits_a_sum_of_sines_by_frequency_and_keeps_parseval():
    from benchmarks.study_pitch_seeds import BANDS, band_rms

    dt, n = 1e-3, 9000  # 9 s: the const_20 window at 1 ms
    t = np.arange(n) * dt
    x = 2.0e-3 * np.sin(2 * np.pi * (1 / 3) * t) + 0.5e-3 * np.sin(2 * np.pi * 4.0 * t + 0.3)
    low, high = band_rms(x, dt, (0.0, 1.2, 500.0))
    assert low == pytest.approx(2.0e-3 / np.sqrt(2), rel=1e-9)  # whole periods: no leakage
    assert high == pytest.approx(0.5e-3 / np.sqrt(2), rel=1e-9)
    bands = band_rms(x, dt, BANDS)
    assert np.sum(bands**2) == pytest.approx(np.mean(x**2), rel=1e-12)
    assert bands[1] == pytest.approx(low, rel=1e-9) and bands[BANDS.index(3.0)] == pytest.approx(
        high, rel=1e-9
    )
    # the Nyquist bin (odd sample count too) is counted once, in the last band
    y = np.cos(np.pi * np.arange(9001))
    assert np.sum(band_rms(y, dt, BANDS) ** 2) == pytest.approx(np.mean(y**2), rel=1e-12)
