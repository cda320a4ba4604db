"""Recording: chosen signals sampled at a fixed interval into a pandas DataFrame with units,
and the CSV and Parquet writers.

A recording is a DataFrame whose index is ``time`` (s) and whose columns are named
``instance.variable``; ``df.attrs["units"]`` maps every column and ``time`` to its unit (the
FMU's declared unit, ``""`` where it declares none). The first row is the state after
initialization (``t0``), then one row at the end of every recording interval: what each FMU
reports after the macro step (for a direct-feedthrough FMU, its outputs for the inputs it was
given during that step).

On disk: Parquet keeps the units in the schema metadata (key ``units``, a JSON object) and in
each field's metadata (key ``unit``); CSV has one header line of column names and a companion
``<name>.units.json`` with the same JSON object. :func:`read_recording` restores either.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from orchestrator.core.errors import UserError
from orchestrator.core.files import atomic_path, read_limited, regular_file, write_atomic

if TYPE_CHECKING:  # pandas costs 0.4 s to import: only where a DataFrame is made or read
    import pandas as pd

__all__ = ["Observer", "write_parquet", "write_csv", "read_recording", "UNITS_KEY", "analysis_window"]

UNITS_KEY = "units"
MAX_RECORDING_BYTES = 4 * 2**30  # far above any run of ours (10 s at 1 ms: a few MB)


class Observer:
    """Records ``signals`` (``instance.variable`` names, Real) every ``interval`` seconds.

    Args:
        signals: what to record; ``None`` records ``default`` (a callable of the execution
            returning names, see :func:`orchestrator.study.metrics.default_signals`) or, without it,
            every connected or Real output.
        interval: recording interval in s, a whole number of macro steps (default: the step).
        default: the callable giving the default signals.
        sinks: objects told of every sample as it is taken (a live stream,
            :class:`orchestrator.core.stream.UdpStream`): ``sink.begin(names, units)`` when the
            signals are resolved (it may refuse them with a :class:`UserError`), then
            ``sink.sample(t, row)`` after each sample (``row``: the values in :attr:`signals`'
            order, a float array the sink must not change or keep).
    """

    def __init__(
        self,
        signals: list[str] | None = None,
        *,
        interval: float | None = None,
        default=None,
        sinks=(),
    ):
        self.signals = list(signals) if signals is not None else None
        self.interval = interval
        self.default = default
        self.sinks = list(sinks)
        self.every = 1
        self.units: dict[str, str] = {}
        self._groups: list = []
        self._from_master: tuple[np.ndarray, np.ndarray] | None = None
        self._rows: list[np.ndarray] = []
        self._times: list[float] = []
        self._execution = None

    def attach(self, execution) -> None:
        """Resolve the signals against ``execution`` (errors name the unknown signal)."""
        if self.signals is None:
            if self.default is not None:
                self.signals = list(self.default(execution))
            if not self.signals:
                self.signals = [
                    f"{c}.{v.name}"
                    for c, f in execution.fmus.items()
                    for v in f.md.modelVariables
                    if v.causality == "output" and v.type == "Real"
                ]
        if not self.signals:
            raise UserError("recording: no signals given (expected INSTANCE.VARIABLE, ...)")
        if len(set(self.signals)) != len(self.signals):
            raise UserError("recording: a signal is listed twice")
        groups: dict[str, list[str]] = {}
        self.units = {"time": "s"}
        for sig in self.signals:
            comp, _, name = sig.partition(".")
            if not name:
                raise UserError(f"recording: signal {sig!r}: expected INSTANCE.VARIABLE")
            if comp not in execution.fmus:
                raise UserError(f"recording: signal {sig!r}: no component {comp!r}")
            var = execution.fmus[comp].variables.get(name)
            if var is None:
                raise UserError(
                    f"recording: signal {sig!r}: {execution.fmus[comp].model_name} has no variable {name!r}"
                )
            if var.type != "Real":
                raise UserError(f"recording: signal {sig!r} is not a Real variable")
            groups.setdefault(comp, []).append(name)
            self.units[sig] = var.unit or ""
        # columns grouped per instance so each sample is one fmi2GetReal per instance
        self.signals = [f"{c}.{n}" for c, names in groups.items() for n in names]
        self._group_names = groups
        self._groups = []
        self._from_master = None
        self.every = (
            1
            if self.interval is None
            else execution.structure.whole_steps(self.interval, "recording interval")
        )
        self._execution = execution
        self._rows, self._times = [], []
        for sink in self.sinks:
            sink.begin(list(self.signals), [self.units[s] for s in self.signals])

    def sample(self, t: float) -> None:
        """Record the current values (after initialization). A connected output is taken from
        the master's output vector, which holds it since the unit's own step (the same value a
        get would return now); the others with one batched get per instance."""
        if self._from_master is None:
            ex = self._execution
            connected = ex.output_index()
            pos, idx, i = [], [], 0
            for comp, names in self._group_names.items():
                rest = []
                for name in names:
                    if (comp, name) in connected:
                        pos.append(i)
                        idx.append(connected[(comp, name)])
                    else:
                        rest.append((i, name))
                    i += 1
                if rest:
                    buf = ex.slaves[comp].real_buffer([name for _, name in rest])
                    self._groups.append((ex.slaves[comp], buf, np.array([j for j, _ in rest], dtype=np.intp)))
            self._from_master = (np.array(pos, dtype=np.intp), np.array(idx, dtype=np.intp))
        row = np.empty(len(self.signals))
        pos, idx = self._from_master
        if len(pos):
            row[pos] = self._execution.g[idx]
        for slave, buf, at in self._groups:
            slave.get(buf, t)
            row[at] = buf.values
        self._rows.append(row)
        self._times.append(t)
        for sink in self.sinks:
            sink.sample(t, row)

    def to_dataframe(self) -> pd.DataFrame:
        """What was recorded so far (also after a failure)."""
        import pandas as pd

        data = np.vstack(self._rows) if self._rows else np.zeros((0, len(self.signals or [])))
        df = pd.DataFrame(data, index=pd.Index(self._times, name="time", dtype=float), columns=self.signals)
        df.attrs[UNITS_KEY] = dict(self.units)
        return df


def write_parquet(df: pd.DataFrame, path: str | Path) -> Path:
    """Write ``df`` to Parquet with its units in the schema and field metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    units = df.attrs.get(UNITS_KEY, {})
    table = pa.Table.from_pandas(df, preserve_index=True)
    fields = [f.with_metadata({"unit": units.get(f.name, "")}) for f in table.schema]
    meta = dict(table.schema.metadata or {})
    meta[UNITS_KEY.encode()] = json.dumps(units).encode()
    table = table.cast(pa.schema(fields, metadata=meta))
    path = Path(path)
    with atomic_path(path) as tmp:  # whole or not at all (a full disk leaves no partial file)
        pq.write_table(table, tmp)
    return path


def write_csv(df: pd.DataFrame, path: str | Path) -> Path:
    """Write ``df`` to CSV (full float precision) and its units to ``<path stem>.units.json``."""
    path = Path(path)
    with atomic_path(path) as tmp:  # whole or not at all (a full disk leaves no partial file)
        df.to_csv(tmp)  # shortest repr that reads back to the same float
    write_atomic(path.with_suffix(".units.json"), json.dumps(df.attrs.get(UNITS_KEY, {}), indent=1) + "\n")
    return path


def read_recording(path: str | Path) -> pd.DataFrame:
    """Read a recording written by :func:`write_parquet` or :func:`write_csv`, units included."""
    path = Path(path)
    regular_file(path, str(path), MAX_RECORDING_BYTES)  # not a FIFO or a device, not unbounded
    if path.suffix == ".parquet":
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        df = table.to_pandas()
        meta = table.schema.metadata or {}
        df.attrs[UNITS_KEY] = json.loads(meta.get(UNITS_KEY.encode(), b"{}"))
        return df
    import pandas as pd

    df = pd.read_csv(path, index_col="time")
    units = path.with_suffix(".units.json")
    df.attrs[UNITS_KEY] = json.loads(read_limited(units, str(units))) if units.exists() else {}
    return df


def analysis_window(
    df: pd.DataFrame, scenario_window: tuple[float, float] | None
) -> tuple[tuple[float, float] | None, str | None]:
    """The window (s) the metrics of recording ``df`` use, and a note where it is not
    ``scenario_window`` (the scenario's RMS window; ``None``: no scenario, the whole recording).

    The window is ``None`` (no metrics) when nothing was recorded or when the recording ends
    before the scenario's window opens."""
    if len(df.index) == 0:
        return None, "nothing was recorded: no metrics"
    lo, hi = float(df.index[0]), float(df.index[-1])
    if scenario_window is None:
        return (lo, hi), None
    a, b = float(scenario_window[0]), float(scenario_window[1])
    t0, t1 = max(lo, a), min(hi, b)
    if not t0 < t1:
        return None, (
            f"the run ({lo:g}-{hi:g} s) ends before the scenario's RMS window ({a:g}-{b:g} s) opens: "
            "no metrics"
        )
    tol = 1e-9 * max(1.0, abs(b))
    if t0 > a + tol or t1 < b - tol:
        return (t0, t1), (
            f"metrics over {t0:g}-{t1:g} s, the part of the scenario's RMS window ({a:g}-{b:g} s) "
            "that the run covers"
        )
    return (t0, t1), None
