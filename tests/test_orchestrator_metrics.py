"""Metric definitions on synthetic recordings with known RMS values."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.core.observer import read_recording, write_csv
from orchestrator.study.metrics import (
    METRIC_KEYS,
    METRIC_UNITS,
    analysis_window,
    compute_metrics,
    percent_change,
)

T = np.round(np.arange(0, 2.0 + 1e-9, 1e-3), 12)
CORNERS = ("fl", "fr", "rl", "rr")


def _recording() -> pd.DataFrame:
    w = 2 * math.pi * 5.0  # 5 Hz: whole periods in [0, 2] and [1, 2]
    cols = {
        "vehicle.az": 2.0 * np.sin(w * T),
        "vehicle.roll": np.full_like(T, 0.01),
        "vehicle.pitch": -0.02 * np.cos(w * T),
    }
    for i, c in enumerate(CORNERS):
        cols[f"vehicle.susp_defl_{c}"] = (i + 1) * 1e-3 * np.sin(w * T)
        cols[f"vehicle.tire_load_{c}"] = np.full_like(T, 100.0 * (i + 1))
        cols[f"vehicle.ecc_{c}"] = np.where(T >= 1.0, 1e-4, 0.0)  # only inside the window
    cols["vehicle.yaw_rate"] = np.full_like(T, 0.3)
    cols["vehicle.sideslip"] = np.full_like(T, -0.04)
    cols["vehicle.rcf"] = np.where(T > 1.5, -0.7, 0.2)
    return pd.DataFrame(cols, index=pd.Index(T, name="time"))


def test_rms_definitions_pooled_corners_and_window():
    m = compute_metrics(_recording(), (1.0, 2.0))
    assert m["bva_rms"] == pytest.approx(2.0 / math.sqrt(2), rel=1e-3)
    assert m["roll_rms"] == pytest.approx(0.01) and m["pitch_rms"] == pytest.approx(
        0.02 / math.sqrt(2), rel=1e-3
    )
    for i, c in enumerate(CORNERS):
        assert m["corners"][c]["sd_rms"] == pytest.approx((i + 1) * 1e-3 / math.sqrt(2), rel=1e-3)
        assert m["corners"][c]["tdl_rms"] == pytest.approx(100.0 * (i + 1))
    # pooled = sqrt(mean of the corners' mean squares)
    assert m["tdl_rms"] == pytest.approx(100.0 * math.sqrt((1 + 4 + 9 + 16) / 4))
    assert m["re_rms"] == pytest.approx(1e-4)  # the window excludes the zeros before t = 1 s
    assert "yaw_rate_rms" not in m and "rcf_max" not in m
    whole = compute_metrics(_recording())
    assert whole["re_rms"] == pytest.approx(1e-4 * math.sqrt(1001 / 2001))


def test_fishhook_metrics():
    m = compute_metrics(_recording(), (1.0, 2.0), fishhook=True)
    assert m["yaw_rate_rms"] == pytest.approx(0.3) and m["sideslip_rms"] == pytest.approx(0.04)
    assert m["rcf_max"] == pytest.approx(0.7)  # the largest |rcf|
    assert list(m)[:6] == ["bva_rms", "sd_rms", "tdl_rms", "roll_rms", "pitch_rms", "re_rms"]


def test_the_window_used_is_the_scenarios_or_said_otherwise():
    df = _recording()  # 0-2 s
    assert analysis_window(df, (0.5, 1.5)) == ((0.5, 1.5), None)  # the scenario's: no note
    assert analysis_window(df, None) == ((0.0, 2.0), None)  # no scenario: the whole recording
    window, note = analysis_window(df, (0.5, 10.0))  # a run shorter than the scenario
    assert window == (0.5, 2.0) and "0.5-2 s" in note and "0.5-10 s" in note
    for late in ((2.0, 10.0), (5.0, 10.0)):  # ends when (or before) the window opens: no metrics
        window, note = analysis_window(df, late)
        assert window is None and "no metrics" in note and f"{late[0]:g}-{late[1]:g} s" in note
    assert analysis_window(df.iloc[:0], (1.0, 2.0)) == (None, "nothing was recorded: no metrics")


def test_every_metric_has_a_unit():
    assert set(METRIC_KEYS) | {"yaw_rate_rms", "sideslip_rms", "rcf_max"} == set(METRIC_UNITS)
    assert METRIC_UNITS["bva_rms"] == "m/s2" and METRIC_UNITS["re_rms"] == "m"


def test_csv_recordings_use_the_shortest_exact_numbers(tmp_path):
    t = np.round(np.arange(0, 0.01, 1e-3), 12)
    df = pd.DataFrame(
        {"vehicle.az": 2e-4 * np.ones_like(t), "x": 1.0 / 3.0 + t}, index=pd.Index(t, name="time")
    )
    df.attrs["units"] = {"time": "s", "vehicle.az": "m/s2", "x": ""}
    write_csv(df, tmp_path / "r.csv")
    text = (tmp_path / "r.csv").read_text()
    assert ",0.0002," in text and "0.00020000000000000001" not in text
    back = read_recording(tmp_path / "r.csv")
    assert np.array_equal(back.to_numpy(), df.to_numpy()) and np.array_equal(back.index, df.index)
    assert back.attrs["units"] == df.attrs["units"]


def test_percent_change_against_a_baseline():
    base = {"bva_rms": 2.0, "re_rms": 0.0, "corners": {"fl": {"sd_rms": 4.0}}}
    m = {"bva_rms": 1.5, "re_rms": 1.0, "corners": {"fl": {"sd_rms": 5.0}}, "extra": 1.0}
    assert percent_change(m, base) == {"bva_rms": -25.0, "re_rms": None, "corners": {"fl": {"sd_rms": 25.0}}}


def test_json_out_is_standard_json_whatever_the_numbers():
    import json

    from orchestrator.core.jsonio import dumps

    obj = {"a": math.inf, "b": (np.float64(-math.inf), np.nan), 3: np.array([1.5, 2.0]), "p": Path("x/y")}
    text = dumps(obj)
    assert "Infinity" not in text and "NaN" not in text
    assert json.loads(text) == {"a": None, "b": [None, None], "3": [1.5, 2.0], "p": "x/y"}
