"""Plotting writes PNGs without touching the caller's matplotlib state (backend, open figures)."""

from __future__ import annotations

import matplotlib
import numpy as np
import pandas as pd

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
