"""Plotting writes PNGs without touching the caller's matplotlib state (backend, open figures)."""

from __future__ import annotations

import matplotlib
import numpy as np
import pandas as pd
import pytest

from orchestrator.study.plots import plot_convergence, plot_traces


def _recording() -> pd.DataFrame:
    t = np.linspace(0.0, 1.0, 101)
    df = pd.DataFrame({"vehicle.az": np.sin(9 * t), "vehicle.roll": 1e-3 * t}, index=pd.Index(t, name="time"))
    df.attrs["units"] = {"time": "s", "vehicle.az": "m/s2", "vehicle.roll": "rad"}
    return df


def test_plots_keep_the_callers_backend_and_leave_no_figure_open(tmp_path):
    import matplotlib.pyplot as plt

    before = matplotlib.get_backend()
    try:
        matplotlib.use("svg")  # as a notebook or GUI user's own choice would be
        n_open = len(plt.get_fignums())
        traces = plot_traces(_recording(), tmp_path / "traces.png", title="t")
        study = {
            "variant": "Passive",
            "scenario": "const_20",
            "reference": {"re_rms": 1.8e-4},
            "runs": [
                {"coupling": c, "step": h, "metrics": {"re_rms": 1.8e-4 * (1 - e)}, "max_abs_rel_err": e}
                for c, e0 in (("jacobian", 1e-4), ("zoh", 2e-2))
                for h, e in ((1e-3, e0), (5e-4, e0 / 2))
            ],
        }
        conv = plot_convergence(study, tmp_path / "conv.png")
        assert matplotlib.get_backend() == "svg"
        assert len(plt.get_fignums()) == n_open
    finally:
        matplotlib.use(before)
    for path in (traces, conv):
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


# -- the figures, from small synthetic inputs: what a reader sees, read off the Figure's objects ------
CORNER_NAMES = ["FL", "FR", "RL", "RR"]


def _full_recording(n: int = 201, scale: float = 1.0, steer: bool = True) -> pd.DataFrame:
    """Every signal the traces group, plus one they do not know (``motor_fl.torque``)."""
    t = np.linspace(0.0, 2.0, n)
    cols, units = {}, {"time": "s"}

    def add(name, values, unit):
        cols[name], units[name] = scale * np.asarray(values, dtype=float), unit

    add("vehicle.az", np.sin(9 * t), "m/s2")
    add("vehicle.roll", 1e-3 * np.sin(2 * t), "rad")
    add("vehicle.pitch", 2e-3 * np.cos(2 * t), "rad")
    add("vehicle.yaw_rate", 0.2 * np.tanh(t - 1), "rad/s")
    add("vehicle.sideslip", 0.01 * np.sin(3 * t), "rad")
    add("vehicle.rcf", 0.3 * t, "1")
    add("vehicle.vx", 20 + 0.01 * np.sin(t), "m/s")
    add("vehicle.v_ref", np.full_like(t, 20.0), "m/s")
    add("vehicle.steer", 0.02 * (t > 1) if steer else 0 * t, "rad")
    for i, c in enumerate(("fl", "fr", "rl", "rr")):
        add(f"vehicle.susp_defl_{c}", 0.01 * np.sin((5 + i) * t), "m")
        add(f"vehicle.tire_load_{c}", 500 * np.sin((7 + i) * t), "N")
        add(f"vehicle.ecc_{c}", 4e-4 * np.sin((11 + i) * t), "m")
        add(f"uef_{c}.force", 1500 * np.sin((11 + i) * t), "N")
    add("motor_fl.torque", 100 * t, "N.m")
    df = pd.DataFrame(cols, index=pd.Index(t, name="time"))
    df.attrs["units"] = units
    return df


def _axes(fig):
    return [ax for ax in fig.axes if ax.get_visible()]


def _panel(fig, words: str):
    found = [ax for ax in _axes(fig) if words in ax.get_title(loc="left")]
    assert len(found) == 1, [ax.get_title(loc="left") for ax in _axes(fig)]
    return found[0]


def _legend_texts(ax) -> list[str]:
    legend = ax.get_legend()
    return [] if legend is None else [t.get_text() for t in legend.get_texts()]


def _all_legend_texts(fig) -> list[str]:
    out = [t for ax in fig.axes for t in _legend_texts(ax)]
    return out + [t.get_text() for leg in fig.legends for t in leg.get_texts()]


def _line(ax, label: str):
    found = [ln for ln in ax.get_lines() if ln.get_label() == label]
    assert len(found) == 1, [ln.get_label() for ln in ax.get_lines()]
    return found[0]


def _window_spans(ax) -> list[tuple[float, float]]:
    spans = [p.get_bbox() for p in ax.patches if p.get_gid() == "rms_window"]
    return [(b.x0, b.x1) for b in spans]


def _assert_legends_outside_the_axes(fig) -> None:
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)
    assert legends
    for legend in legends:
        box = legend.get_window_extent(renderer)
        for ax in _axes(fig):
            assert not box.overlaps(ax.get_window_extent(renderer)), (_legend_texts(ax), ax.get_title())
        assert fig.bbox.x0 - 1 <= box.x0 and box.x1 <= fig.bbox.x1 + 1  # not clipped by the canvas
        assert fig.bbox.y0 - 1 <= box.y0 and box.y1 <= fig.bbox.y1 + 1


def test_traces_name_the_corners_and_show_eccentricity_in_mm():
    from orchestrator.study.plots import traces_figure

    df = _full_recording()
    fig = traces_figure(df, title="DMPC / fishhook_20")
    ecc = _panel(fig, "relative eccentricity")
    assert "[mm]" in ecc.get_ylabel()
    assert _legend_texts(ecc) == CORNER_NAMES
    for name in CORNER_NAMES:
        np.testing.assert_allclose(_line(ecc, name).get_ydata(), 1e3 * df[f"vehicle.ecc_{name.lower()}"])
        np.testing.assert_allclose(_line(ecc, name).get_xdata(), df.index)
    for words in ("suspension deflection", "tyre dynamic load", "UEF"):
        assert _legend_texts(_panel(fig, words)) == CORNER_NAMES
    susp = _panel(fig, "suspension deflection")
    assert "[mm]" in susp.get_ylabel()
    np.testing.assert_allclose(_line(susp, "RL").get_ydata(), 1e3 * df["vehicle.susp_defl_rl"])
    assert "[N]" in _panel(fig, "tyre dynamic load").get_ylabel()
    assert "m/s" in _panel(fig, "body vertical acceleration").get_ylabel()
    texts = _all_legend_texts(fig)
    assert not [t for t in texts if "vehicle." in t or "uef_" in t or "." in t], texts
    # every line is labelled, in its panel's legend (single-signal panels too)
    for ax in _axes(fig):
        assert ax.get_ylabel().count("[") == 1, ax.get_ylabel()  # one unit per panel
        for line in ax.get_lines():
            assert not line.get_label().startswith("_") and line.get_label() in _legend_texts(ax)
    assert fig.get_suptitle() == "DMPC / fishhook_20"


def test_traces_keep_yaw_rate_and_sideslip_apart_each_with_its_unit():
    from orchestrator.study.plots import traces_figure

    df = _full_recording()
    fig = traces_figure(df)

    def holder(column):
        found = [
            ax
            for ax in _axes(fig)
            for ln in ax.get_lines()
            if len(ln.get_ydata()) == len(df) and np.allclose(ln.get_ydata(), df[column])
        ]
        assert len(found) == 1, column
        return found[0]

    yaw, beta = holder("vehicle.yaw_rate"), holder("vehicle.sideslip")
    assert yaw is not beta
    assert "[rad/s]" in yaw.get_ylabel() and "[rad]" in beta.get_ylabel()
    assert holder("vehicle.roll") is holder("vehicle.pitch")  # may share [rad]
    assert "[rad]" in holder("vehicle.roll").get_ylabel()
    assert "[–]" in holder("vehicle.rcf").get_ylabel() or "[1]" in holder("vehicle.rcf").get_ylabel()


def test_traces_have_speed_and_steering_panels_only_with_their_columns():
    from orchestrator.study.plots import traces_figure

    df = _full_recording()
    fig = traces_figure(df)
    speed = _panel(fig, "speed")
    assert "[m/s]" in speed.get_ylabel()
    assert len(speed.get_lines()) == 2 and all(_legend_texts(speed))
    np.testing.assert_allclose(speed.get_lines()[0].get_ydata(), df["vehicle.vx"])
    steer = _panel(fig, "steering")
    assert "[deg]" in steer.get_ylabel()
    np.testing.assert_allclose(steer.get_lines()[0].get_ydata(), np.degrees(df["vehicle.steer"]))
    titles = [ax.get_title(loc="left") for ax in _axes(fig)]
    assert titles[:2] == [speed.get_title(loc="left"), steer.get_title(loc="left")]
    for words in ("body vertical acceleration", "suspension deflection", "tyre dynamic load", "UEF"):
        assert any(words in t for t in titles), titles
    # an unknown column gets its own panel, with its unit
    assert "[N.m]" in _panel(fig, "motor_fl.torque").get_ylabel()

    bare = df[["vehicle.az", "vehicle.roll"]].copy()
    bare.attrs["units"] = df.attrs["units"]
    titles = [ax.get_title(loc="left") for ax in _axes(traces_figure(bare))]
    assert len(titles) == 2 and not [t for t in titles if "speed" in t or "steer" in t]


def test_traces_panels_are_capped():
    from orchestrator.study.plots import MAX_PANELS, traces_figure

    t = np.linspace(0, 1, 11)
    df = pd.DataFrame({f"x{i}.y": t * i for i in range(MAX_PANELS + 5)}, index=t)
    assert len(_axes(traces_figure(df))) == MAX_PANELS


def test_traces_shade_the_rms_window_on_every_panel_and_say_so_once():
    from orchestrator.study.plots import traces_figure

    df = _full_recording()
    fig = traces_figure(df, window=(0.5, 1.5))
    for ax in _axes(fig):
        assert _window_spans(ax) == [pytest.approx((0.5, 1.5))], ax.get_title(loc="left")
    assert _all_legend_texts(fig).count("RMS window") == 1
    # a window beyond the recording is clipped to it: the time axis stays the recording's
    fig = traces_figure(df, window=(1.0, 10.0))
    for ax in _axes(fig):
        assert _window_spans(ax) == [pytest.approx((1.0, 2.0))]
        assert ax.get_xlim() == pytest.approx((0.0, 2.0))
    assert not any(_window_spans(ax) for ax in _axes(traces_figure(df)))


def test_traces_legends_stand_outside_the_axes():
    from orchestrator.study.plots import traces_figure

    _assert_legends_outside_the_axes(traces_figure(_full_recording(), title="t", window=(0.5, 1.5)))


def _three_runs() -> dict:
    return {
        "passive": _full_recording(),
        "PID": _full_recording(scale=0.8),
        "DMPC": _full_recording(scale=0.5),
    }


def test_compare_traces_one_colour_per_run_one_legend_outside_window_shaded():
    from orchestrator.study.plots import compare_traces_figure

    runs = _three_runs()
    fig = compare_traces_figure(runs, title="const_20", window=(0.5, 1.5))
    titles = [ax.get_title(loc="left") for ax in _axes(fig)]
    for words in ("body vertical acceleration", "roll", "pitch", "suspension deflection, FL"):
        assert any(words in t for t in titles), titles
    ecc = _panel(fig, "relative eccentricity, FL")
    assert "[mm]" in ecc.get_ylabel()
    for label, df in runs.items():
        np.testing.assert_allclose(_line(ecc, label).get_ydata(), 1e3 * df["vehicle.ecc_fl"])
    assert "[N]" in _panel(fig, "tyre dynamic load, FL").get_ylabel()
    for ax in _axes(fig):
        assert [ln.get_label() for ln in ax.get_lines()] == list(runs)
        colours = [ln.get_color() for ln in ax.get_lines()]
        assert len(set(colours)) == 3 and colours == [ln.get_color() for ln in _axes(fig)[0].get_lines()]
        assert _window_spans(ax) == [pytest.approx((0.5, 1.5))]
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)
    assert len(legends) == 1
    texts = [t.get_text() for t in legends[0].get_texts()]
    assert [t for t in texts if t in runs] == list(runs) and "RMS window" in texts
    assert not [t for t in _all_legend_texts(fig) if "vehicle." in t]
    _assert_legends_outside_the_axes(fig)
    # the lateral signals join when a run steers (a fishhook), not otherwise
    assert any("yaw rate" in t for t in titles)
    calm = {k: _full_recording(steer=False) for k in ("a", "b")}
    assert not any("yaw rate" in ax.get_title(loc="left") for ax in _axes(compare_traces_figure(calm)))


def _report(with_pct: bool = True) -> dict:
    runs = [
        {"variant": "Passive", "emc": True, "status": "ok", "metrics": {"bva_rms": 0.64, "sd_rms": 0.0050}},
        {
            "variant": "Pid",
            "label": "PID",
            "emc": True,
            "status": "ok",
            "metrics": {"bva_rms": 0.57, "sd_rms": 0.0044},
        },
        {
            "variant": "SystemStructure",
            "emc": True,
            "status": "ok",
            "metrics": {"bva_rms": 0.50, "sd_rms": 0.0030},
        },
        {"variant": "Lqr", "emc": True, "status": "failed", "metrics": {}},
    ]
    if with_pct:
        for r in runs[:3]:
            base = runs[0]["metrics"]
            r["change_pct"] = {k: 100 * (v - base[k]) / base[k] for k, v in r["metrics"].items()}
        runs[1]["change_pct"]["bva_rms"] = -10.4
    return {
        "scenario": "const_20",
        "baseline": {"variant": "Passive", "emc": True},
        "runs": runs,
        "units": {"bva_rms": "m/s2", "sd_rms": "m"},
    }


def test_compare_metrics_bars_are_the_per_cent_changes_against_the_baseline():
    from orchestrator.study.metrics import METRICS
    from orchestrator.study.plots import compare_metrics_figure

    report = _report()
    fig = compare_metrics_figure(report)
    (ax,) = _axes(fig)
    assert ax.get_ylabel() == "change against Passive [%]"
    bars = {c.get_label(): [p.get_height() for p in c.patches] for c in ax.containers}
    runs = report["runs"]
    assert bars == {  # the baseline's own bars (all 0) and the failed run's (none) left out
        "PID": [runs[1]["change_pct"]["bva_rms"], runs[1]["change_pct"]["sd_rms"]],
        "SystemStructure": [runs[2]["change_pct"]["bva_rms"], runs[2]["change_pct"]["sd_rms"]],
    }
    ticks = [t.get_text().replace("\n", " ") for t in ax.get_xticklabels()]
    assert [t.split(" RMS")[0] for t in ticks] == [METRICS["bva_rms"].label, METRICS["sd_rms"].label]
    assert not [t for t in ticks if "_rms" in t]
    assert any(np.allclose(ln.get_ydata(), 0.0) for ln in ax.get_lines())  # the zero line
    assert "-10.4" in [t.get_text() for t in ax.texts]  # the values written on the bars
    assert "Lqr" in fig.get_suptitle() and "const_20" in fig.get_suptitle()
    _assert_legends_outside_the_axes(fig)


def test_compare_metrics_without_changes_shows_the_values_with_their_units():
    from orchestrator.study.plots import compare_metrics_figure

    report = _report(with_pct=False)
    fig = compare_metrics_figure(report)
    bva, sd = (_panel(fig, "Body acceleration"), _panel(fig, "Suspension deflection"))
    assert "m/s" in bva.get_ylabel() and "[cm]" in sd.get_ylabel()
    heights = [p.get_height() for c in sd.containers for p in c.patches]
    np.testing.assert_allclose(heights, [100 * r["metrics"]["sd_rms"] for r in report["runs"][:3]])
    names = [t.get_text() for t in bva.get_xticklabels()]
    assert names[:3] == ["Passive", "PID", "SystemStructure"]


def _sweep_rows() -> list[dict]:
    rows = []
    for n0 in (16e-6, 64e-6):
        for q in (1000.0, 10.0, 100.0):  # not in order: the lines are drawn in x order
            failed = (q, n0) == (100.0, 64e-6)
            row = {"controller.q_re": q, "vehicle.road_gd_n0": n0, "emc": True, "scenario": "const_20"}
            row["status"] = "failed" if failed else "ok"
            if not failed:
                row.update(bva_rms=0.5 + q / 1e4 + n0 * 1e3, re_rms=1e-4 * (1 + q / 1e3))
            rows.append(row)
    return rows


def test_sweep_lines_are_the_rows_values_failed_points_left_out():
    from orchestrator.study.plots import sweep_figure

    rows = _sweep_rows()
    params = ["controller.q_re", "vehicle.road_gd_n0"]
    fig = sweep_figure(rows, params, {"bva_rms": "m/s2", "re_rms": "m"})
    bva = [ax for ax in _axes(fig) if "Body acceleration" in ax.get_ylabel()][0]
    re = [ax for ax in _axes(fig) if "Relative eccentricity" in ax.get_ylabel()][0]
    assert "m/s" in bva.get_ylabel() and "[mm]" in re.get_ylabel()
    assert bva.get_xlabel() == "controller.q_re" and bva.get_xscale() == "log"  # 10 .. 1000
    for n0, qs in ((16e-6, [10.0, 100.0, 1000.0]), (64e-6, [10.0, 1000.0])):
        line = _line(bva, f"{n0:g}")
        assert list(line.get_xdata()) == qs
        expected = {r["controller.q_re"]: r for r in rows if r["vehicle.road_gd_n0"] == n0}
        np.testing.assert_allclose(line.get_ydata(), [expected[q]["bva_rms"] for q in qs])
        np.testing.assert_allclose(
            _line(re, f"{n0:g}").get_ydata(), [1e3 * expected[q]["re_rms"] for q in qs]
        )
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    assert len(legends) == 1 and legends[0].get_title().get_text() == "vehicle.road_gd_n0"
    assert "1 of 6" in fig.get_suptitle()
    _assert_legends_outside_the_axes(fig)


def test_sweep_series_per_emc_and_linear_x_for_a_narrow_range():
    from orchestrator.study.plots import sweep_figure

    rows = [
        {"k": k, "emc": emc, "scenario": "const_20", "status": "ok", "bva_rms": k * (2 if emc else 1)}
        for emc in (True, False)
        for k in (1.0, 2.0, 4.0)
    ]
    fig = sweep_figure(rows, ["k"], {"bva_rms": "m/s2"})
    (ax,) = _axes(fig)
    assert ax.get_xscale() == "linear"
    assert sorted(ln.get_label() for ln in ax.get_lines()) == ["EMC off", "EMC on"]
    np.testing.assert_allclose(_line(ax, "EMC on").get_ydata(), [2.0, 4.0, 8.0])
    assert "failed" not in fig.get_suptitle()


def test_a_design_sweep_is_points_against_its_first_parameter_not_a_line_per_point():
    from orchestrator.study.plots import sweep_figure

    rng = np.random.default_rng(3)
    rows = [
        {"a": float(a), "b": float(b), "c": float(c), "status": "ok", "bva_rms": float(a + b)}
        for a, b, c in rng.uniform(1.0, 2.0, size=(40, 3))
    ]
    fig = sweep_figure(rows, ["a", "b", "c"], {"bva_rms": "m/s2"}, design=True)
    (ax,) = _axes(fig)
    (line,) = ax.get_lines()  # one series, not one per value of b and c
    assert line.get_linestyle() == "None" and len(line.get_xdata()) == 40
    np.testing.assert_allclose(sorted(line.get_xdata()), sorted(r["a"] for r in rows))
    assert "40 points of a design, against a" in fig.get_suptitle()


def test_every_plot_writes_a_png(tmp_path):
    from orchestrator.study import plots

    written = [
        plots.plot_traces(_full_recording(), tmp_path / "traces.png", title="t", window=(0.5, 1.5)),
        plots.plot_compare_traces(_three_runs(), tmp_path / "compare_traces.png", window=(0.5, 1.5)),
        plots.plot_compare_metrics(_report(), tmp_path / "compare_metrics.png"),
        plots.plot_compare_metrics(_report(with_pct=False), tmp_path / "compare_values.png"),
        plots.plot_sweep(_sweep_rows(), ["controller.q_re"], {"bva_rms": "m/s2"}, tmp_path / "sweep.png"),
    ]
    names = ("traces", "compare_traces", "compare_metrics", "compare_values", "sweep")
    for name, path in zip(names, written, strict=True):
        assert path == tmp_path / f"{name}.png"
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
