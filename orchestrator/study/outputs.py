"""Result folders (``--out DIR``): checked before anything runs, then written so that what is
there can be trusted (``metrics.json`` last and atomically). Every error is a
:class:`~orchestrator.core.errors.UserError` naming the folder."""

from __future__ import annotations

from pathlib import Path

from orchestrator.core.errors import UserError
from orchestrator.core.files import write_atomic
from orchestrator.core.jsonio import save_json
from orchestrator.study.variants import run_title

__all__ = ["write_run", "write_compare", "write_convergence", "title_of"]


def write_run(out: Path, result, summary: dict) -> None:
    """One run's folder: ``recording.parquet``, ``recording.csv`` (units beside it),
    ``traces.png``, then ``metrics.json`` (``summary``) last: a ``metrics.json`` is only there
    once everything it describes is written."""
    from orchestrator.core.observer import write_csv, write_parquet

    try:
        (out / "metrics.json").unlink(missing_ok=True)  # a previous run's must not stand for this one
        write_parquet(result.recording, out / "recording.parquet")
        write_csv(result.recording, out / "recording.csv")
        if len(result.recording.index):
            from orchestrator.study.plots import plot_traces

            plot_traces(result.recording, out / "traces.png", title=title_of(result), window=result.window)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results: {exc}") from None
    save_json(out / "metrics.json", summary)


def write_compare(out: Path, report: dict, recordings: dict, *, overrides=()) -> list[str]:
    """A comparison's folder: ``compare_traces.png`` (the runs' traces, one colour per run; when
    a run recorded anything), ``compare_metrics.png`` (each metric's change against the
    baseline; when there is one), then ``compare.json``. A previous comparison's files are
    removed first. Returns the names written."""
    from orchestrator.study.plots import plot_compare_metrics, plot_compare_traces

    windows = [r["window"] for r in report["runs"] if r.get("window")]
    emc = sorted({r["emc"] for r in report["runs"]}, reverse=True)
    title = " · ".join(
        [report["scenario"], ", ".join(dict.fromkeys(recordings))]
        + ([f"EMC {'on' if emc[0] else 'off'}"] if len(emc) == 1 else [])
        + list(overrides)
    )
    written = []
    try:
        for name in ("compare.json", "compare_traces.png", "compare_metrics.png"):
            (out / name).unlink(missing_ok=True)
        if any(len(df.index) for df in recordings.values()):
            plot_compare_traces(
                recordings, out / "compare_traces.png", title=title, window=windows[0] if windows else None
            )
            written.append("compare_traces.png")
        if report.get("baseline"):
            plot_compare_metrics(report, out / "compare_metrics.png")
            written.append("compare_metrics.png")
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results: {exc}") from None
    save_json(out / "compare.json", report)
    return ["compare.json", *written]


def title_of(result) -> str:
    """The title of a :class:`~orchestrator.core.simulation.RunResult`'s figures."""
    controller = result.provenance.get("controller") or result.variant
    return run_title(controller, result.scenario, result.emc, result.overrides, coupling=result.coupling)


def write_convergence(out: Path, study: dict) -> None:
    """A convergence study's folder: ``convergence.json``, ``convergence.csv`` (one row per run:
    each metric and its relative error) and ``convergence.png``."""
    from orchestrator.study.plots import plot_convergence

    try:
        out.mkdir(parents=True, exist_ok=True)
        save_json(out / "convergence.json", study)
        keys = [k for k in study["reference"] if k != "corners"]
        rows = ["algorithm,coupling,step_s," + ",".join(f"{k},{k}_rel_err" for k in keys)]
        rows.append("reference,,," + ",".join(f"{study['reference'][k]!r}," for k in keys))
        for r in study["runs"]:
            cells = [f"{r['metrics'][k]!r},{r['rel_err'][k]!r}" for k in keys]
            rows.append(f"{r.get('algorithm', '')},{r['coupling']},{r['step']!r}," + ",".join(cells))
        write_atomic(out / "convergence.csv", "\n".join(rows) + "\n")
        plot_convergence(study, out / "convergence.png")
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results: {exc}") from None
