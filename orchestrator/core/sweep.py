"""Parameter sweeps on Dask (``iwm-cosim sweep SPEC``).

A SPEC is a TOML or JSON file::

    ssp = "build/ssp/IwmEv.ssp"        # optional (default: orchestrator.study.scenario_run.default_ssp())
    variant = "SystemStructure"        # optional
    scenario = "const_20"              # optional; or a list: every point runs in each
    stop_time = 3.0                    # optional, s
    step = 1e-3                        # optional, s
    emc = [true, false]                # optional: a bool or a list of bools (default true)
    set = ["vehicle.road_seed=2"]      # optional: fixed overrides for every point

    [grid]                             # the swept parameters: the Cartesian product is run
    "controller.q_re" = [100, 500, 1000]
    "vehicle.road_gd_n0" = [16e-6, 64e-6]

or, instead of ``[grid]``, an explicit list of points (a random or quasi-random design), each
giving the same parameters::

    [[points]]
    "controller.ref_acc" = 0.5
    "controller.ref_roll" = 0.01
    [[points]]
    "controller.ref_acc" = 1.2
    "controller.ref_roll" = 0.004

Every point is one :func:`orchestrator.study.scenario_run.run` on a Dask worker (each worker process loads
its own FMUs), per scenario and ``emc`` value. The results table has one row per run, in order
(emc, scenario, point) whatever the scheduling: the swept values, ``emc``, ``scenario``,
``status`` and every metric (SI units). Needs the ``sweep`` extra
(``pip install 'iwm-cosim[sweep]'``).

Limits: a SPEC is read only if it is a regular file of at most
:data:`orchestrator.core.files.MAX_TEXT_BYTES` (a device or a FIFO is refused by name, a table nested
too deeply is bad input), and a sweep has at most :data:`MAX_RUNS` runs (points × scenarios ×
``emc`` values, counted before anything is built). A local cluster has at most one worker per
run and per CPU core (:func:`local_workers`); at most two runs per worker thread are handed to
Dask at a time, more as they finish. While the sweep runs, its CSV table is a log, one row
appended per finished run (in the order they finish, with its grid-order index in the ``run``
column); at the end, or on an interrupt, it is replaced by the whole table in grid order.
"""

from __future__ import annotations

import csv
import itertools
import json
import logging
import math
import os
import tempfile
import tomllib
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from orchestrator.core.errors import UserError, one_line
from orchestrator.core.files import atomic_path, read_limited
from orchestrator.core.manipulator import SetValues
from orchestrator.core.provenance import provenance
from orchestrator.core.simulation import RunSpec, prepared, simulate

__all__ = [
    "MAX_RUNS",
    "SweepSpec",
    "read_spec",
    "count_runs",
    "check_runs",
    "points",
    "iter_points",
    "local_workers",
    "point_run",
    "run_point",
    "check_spec",
    "row",
    "sweep_provenance",
    "write_csv",
    "sweep",
]

MAX_RUNS = 100_000  # runs (points × scenarios × emc values) in one sweep
_IN_FLIGHT_PER_THREAD = 2  # runs handed to Dask at a time, per worker thread

_KEYS = {"ssp", "variant", "stop_time", "step", "set", "grid", "points"}  # and the spec class's sweep_axes


@dataclass(frozen=True)
class SweepSpec:
    """A parsed SPEC (see the module docstring): the swept parameters, the run every point
    starts from, and the values of the run's :attr:`~RunSpec.sweep_axes` that every point is run
    with (an axis not listed: the run's own value)."""

    path: str
    grid: dict[str, list]  # name -> values; with ``design`` the values of every point, in order
    design: bool = False  # True: ``grid`` lists points (``[[points]]``), not axes of a product
    run: RunSpec = field(default_factory=RunSpec)  # ssp, variant, stop time, step, fixed overrides
    axes: dict[str, tuple] = field(default_factory=dict)  # e.g. {"scenario": ("const_5", "const_20")}

    def axis(self, name: str) -> tuple:
        """The values of axis ``name`` every point is run with."""
        return self.axes.get(name, (getattr(self.run, name),))


def read_spec(path: str | Path, run: type[RunSpec] = RunSpec) -> SweepSpec:
    """Parse and check a SPEC file whose runs are ``run`` specifications (a
    :class:`~orchestrator.core.simulation.RunSpec` class); errors name the file and the entry.
    A SPEC that is not a regular file of bounded size, is nested too deeply, or has more than
    :data:`MAX_RUNS` runs is a :class:`UserError` too."""
    p = Path(path)
    text = read_limited(p, f"sweep spec {p}")  # a device, a FIFO or a runaway file: refused by name
    kind = "JSON" if p.suffix.lower() == ".json" else "TOML"
    try:
        data = json.loads(text) if kind == "JSON" else tomllib.loads(text.decode())
    except RecursionError:
        raise UserError(f"sweep spec {p}: not valid {kind}: nested too deeply") from None
    except (ValueError, UnicodeDecodeError) as exc:
        raise UserError(f"sweep spec {p}: not valid {kind}: {exc}") from None
    if not isinstance(data, dict):
        raise UserError(f"sweep spec {p}: the top level must be a table")
    keys = _KEYS | set(run.sweep_axes)
    unknown = sorted(set(data) - keys)
    if unknown:
        raise UserError(f"sweep spec {p}: unknown key(s) {unknown}; allowed: {sorted(keys)}")
    grid = _swept(p, data)
    fixed = data.get("set", [])
    if not isinstance(fixed, list) or not all(isinstance(s, str) for s in fixed):
        raise UserError(f"sweep spec {p}: set must be a list of 'component.parameter=value' strings")
    for key in ("stop_time", "step"):
        v = data.get(key)
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | float) or not v > 0):
            raise UserError(f"sweep spec {p}: {key} must be a positive number, got {v!r}")
    for key in ("ssp", "variant"):
        if key in data and not isinstance(data[key], str):
            raise UserError(f"sweep spec {p}: {key} must be a string")
    try:
        base = run(variant=data.get("variant"), stop_time=data.get("stop_time"), step_size=data.get("step"))
        base = base.replace(overrides=tuple(fixed))
        axes = {name: _axis(p, base, name, data[name]) for name in run.sweep_axes if name in data}
        ssp = data.get("ssp")
        ssp = str(base.default_ssp()) if ssp is None else ssp
    except UserError as exc:
        raise UserError(f"sweep spec {p}: {exc}") from None
    if not Path(ssp).is_absolute() and not Path(ssp).exists() and (p.parent / ssp).exists():
        ssp = str(p.parent / ssp)  # relative to the spec when it is not relative to the cwd
    spec = SweepSpec(
        path=str(p),
        grid={k: list(v) for k, v in grid.items()},
        design="points" in data,
        run=base.replace(ssp=ssp),
        axes=axes,
    )
    check_runs(spec)
    return spec


def _axis(p: Path, base: RunSpec, name: str, value) -> tuple:
    """The values of axis ``name`` (one value or a non-empty list without repeats), each checked
    as the run's field."""
    values = tuple(value) if isinstance(value, list) else (value,)
    if not values:
        raise UserError(f"{name} must be a value or a non-empty list of them")
    if len(set(map(repr, values))) != len(values):
        raise UserError(f"{name} lists {list(values)} with a repeat")
    for v in values:
        base.replace(**{name: v})
    return values


def _swept(p: Path, data: dict) -> dict[str, list]:
    """The swept parameters of a spec: ``[grid]`` (name -> values) or ``[[points]]`` (as name ->
    the value of each point), checked."""
    if ("grid" in data) == ("points" in data):
        raise UserError(
            f"sweep spec {p}: needs either a non-empty [grid] of 'component.parameter' = [values] "
            "or a list of [[points]]"
        )
    if "grid" in data:
        grid = data["grid"]
        if not isinstance(grid, dict) or not grid:
            raise UserError(f"sweep spec {p}: needs a non-empty [grid] of 'component.parameter' = [values]")
        for name, values in grid.items():
            if not isinstance(values, list) or not values:
                raise UserError(f"sweep spec {p}: grid entry {name!r} must be a non-empty list")
        where = "grid entry"
    else:
        design = data["points"]
        if not isinstance(design, list) or not design or not all(isinstance(d, dict) and d for d in design):
            raise UserError(f"sweep spec {p}: points must be a non-empty list of tables of parameter values")
        names = list(design[0])
        for k, d in enumerate(design, 1):
            if set(d) != set(names):
                raise UserError(
                    f"sweep spec {p}: point {k} sets {sorted(d)}, point 1 {sorted(names)}: every point "
                    "must set the same parameters"
                )
        grid = {n: [d[n] for d in design] for n in names}
        where = "points entry"
    for name, values in grid.items():
        comp, dot, param = name.partition(".")
        if not (comp and dot and param):
            raise UserError(f"sweep spec {p}: {where} {name!r} is not 'component.parameter'")
        for v in values:
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise UserError(f"sweep spec {p}: {where} {name!r} has a non-numeric value {v!r}")
    return grid


def _combos(spec: SweepSpec) -> int:
    """How many points (sets of swept values) ``spec`` has, counted, not listed."""
    if spec.design:
        return min((len(v) for v in spec.grid.values()), default=0)
    return math.prod(len(v) for v in spec.grid.values())


def count_runs(spec: SweepSpec) -> int:
    """How many runs ``spec`` makes (points × the values of each axis), without listing them."""
    return _combos(spec) * math.prod(len(spec.axis(n)) for n in spec.run.sweep_axes)


def check_runs(spec: SweepSpec) -> int:
    """:func:`count_runs`, or a :class:`UserError` naming the spec when it is above :data:`MAX_RUNS`."""
    n = count_runs(spec)
    if n > MAX_RUNS:
        per_axis = " × ".join(
            f"{len(spec.axis(a))} {a}(s)" if a == "scenario" else f"{len(spec.axis(a))} {a} value(s)"
            for a in reversed(spec.run.sweep_axes)
        )
        raise UserError(
            f"sweep spec {spec.path}: {n} runs ({_combos(spec)} points × {per_axis}), more than the "
            f"{MAX_RUNS} allowed: split it into several sweeps"
        )
    return n


def iter_points(spec: SweepSpec) -> Iterator[dict]:
    """The runs of :func:`points`, one at a time, in the same order (nothing listed up front)."""
    names = list(spec.grid)
    axes = spec.run.sweep_axes
    for settings in itertools.product(*(spec.axis(a) for a in axes)):
        if spec.design:
            combos = zip(*(spec.grid[n] for n in names), strict=True)
        else:
            combos = itertools.product(*(spec.grid[n] for n in names))
        for combo in combos:
            yield {**dict(zip(axes, settings, strict=True)), "values": dict(zip(names, combo, strict=True))}


def points(spec: SweepSpec) -> list[dict]:
    """The runs in order: ``{<axis>: value, ..., "values": {name: value}}``, the axes outermost
    first (e.g. ``{"emc": bool, "scenario": name or None, "values": ...}``; at most
    :data:`MAX_RUNS`: :func:`check_runs` first)."""
    check_runs(spec)
    return list(iter_points(spec))


def _cores() -> int:
    """The cores this process may run on (its CPU affinity: a container's or a batch job's
    share, not the host's count)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def local_workers(requested: int, runs: int) -> tuple[int, str | None]:
    """The number of worker processes of a local cluster for ``runs`` runs: ``requested``, at most
    one per run and one per CPU core; and a note saying so when it is fewer than ``requested``
    (else ``None``). ``requested`` below 1 is a :class:`UserError`."""
    if requested < 1:
        raise UserError(f"--workers {requested}: must be at least 1")
    cores = _cores()
    n = max(1, min(requested, runs, cores))
    if n == requested:
        return n, None
    return n, (
        f"--workers {requested} capped to {n} ({runs} run{'s' * (runs != 1)}, "
        f"{cores} core{'s' * (cores != 1)})"
    )


def point_run(spec: SweepSpec, point: dict) -> RunSpec:
    """The run of ``point``: the spec's run with the point's axis values, and its swept values
    as overrides after the fixed ones."""
    axes = {a: point[a] for a in spec.run.sweep_axes if a in point}
    return spec.run.replace(**axes, overrides=spec.run.overrides + tuple(_overrides(point)))


def run_point(spec: SweepSpec, point: dict, tmpdir: str | None = None) -> dict:
    """One point (on a worker): the run's status, error and metrics (no recording). Never raises:
    bad input is status ``error``, any other exception ``failed`` with its type and message.

    ``tmpdir``: the worker process's temporary folder from now on (the sweep's scratch folder on
    a local cluster, removed with it: what a killed worker leaves goes with it)."""
    if tmpdir is not None and tempfile.tempdir != tmpdir:
        os.makedirs(tmpdir, exist_ok=True)
        tempfile.tempdir = tmpdir
    try:
        _share_extractions()
        r = simulate(point_run(spec, point))
    except UserError as exc:
        return {"status": "error", "error": one_line(exc), "metrics": {}}
    except Exception as exc:  # noqa: BLE001 - one point's failure must not end the sweep
        return {"status": "failed", "error": one_line(f"{type(exc).__name__}: {exc}"), "metrics": {}}
    return {
        "status": r.status,
        "error": r.error,
        "metrics": r.metrics,
        "wall_s": r.wall_s,
        "window": r.window,
        "window_note": r.window_note,
    }


_SHARED_ROOT: list[str] = []


def _share_extractions() -> None:
    """A worker runs point after point: its FMUs extracted once per process, so that their
    binaries load once and its memory stays bounded (:func:`orchestrator.core.slave.share_extractions`),
    in a folder removed when the worker exits (or with the sweep's scratch folder, if killed)."""
    if _SHARED_ROOT:
        return
    try:  # on a Dask worker only: a caller's own process keeps one extraction per run
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return
    import atexit
    import shutil

    from orchestrator.core.slave import share_extractions

    root = tempfile.mkdtemp(prefix="iwm_fmus_")
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    share_extractions(root)
    _SHARED_ROOT.append(root)


def _overrides(point: dict) -> list[str]:
    return [f"{n}={v!r}" for n, v in point["values"].items()]


def check_spec(spec: SweepSpec) -> None:
    """What every point shares, checked before any worker starts (a :class:`UserError` naming it):
    the SSP, variant and scenario, the fixed overrides, the stop time and step, and every grid
    value's name and type. Reads the SSP and its FMUs; instantiates nothing."""
    for scenario in spec.axis("scenario"):
        where = f"sweep spec {spec.path}"
        with prepared(spec.run.replace(scenario=scenario), origin=f"{where}: set") as prep:
            prep.require_window(where + (f", scenario {scenario}" if scenario else ""))
            entry = "points" if spec.design else "grid"
            for name, values in spec.grid.items():
                SetValues([f"{name}={v!r}" for v in values], origin=f"{where}: {entry}").apply(prep.execution)


def sweep_provenance(spec: SweepSpec) -> dict:
    """How a sweep is made (:func:`orchestrator.core.provenance.provenance` of the run every
    point starts from, its SSP hashed), with the swept ``grid`` and the ``axes``."""
    base = spec.run.resolved()
    where = f"sweep spec {spec.path}"
    try:
        with prepared(base, origin=f"{where}: set") as prep:
            record = provenance(base, prep, step_size=prep.execution.step_size)
    except UserError as exc:  # its ssp, variant or scenario: the spec's, said so
        if str(exc).startswith(where):
            raise
        raise UserError(f"{where}: {exc}") from None
    return {"sweep_spec": str(Path(spec.path).absolute()), **record, "grid": spec.grid, "axes": spec.axes}


def row(point: dict, result: dict | None) -> dict:
    """The results-table row of ``point``: its swept values, its axis values (``scenario``
    empty: the SSD's default), ``status``, the metrics and, for a point that did not succeed,
    ``error``. ``None``: not finished (status ``pending``)."""
    res = result or {"status": "pending", "metrics": {}}
    axes = {k: "" if v is None else v for k, v in point.items() if k != "values"}
    out = {**point["values"], **axes, "status": res["status"]}
    out.update({k: v for k, v in res.get("metrics", {}).items() if k != "corners"})
    if res.get("window"):
        out["window_start"], out["window_end"] = (float(t) for t in res["window"])
    if res.get("window_note"):
        out["window_note"] = res["window_note"]
    if res.get("error"):
        out["error"] = res["error"]
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    """Write ``rows`` to ``path`` atomically (:func:`orchestrator.core.files.atomic_path`): a reader,
    or a sweep killed while writing, sees the previous table or the new one."""
    import pandas as pd

    with atomic_path(path) as tmp:
        pd.DataFrame(rows).to_csv(tmp, index=False)


class _Log:
    """A sweep's CSV table while it runs: the header written once, then one row appended per
    finished run, in the order they finish, its index in grid order in the ``run`` column. The
    header has every column a row can have (the swept names, ``emc``, ``scenario``, ``status``,
    the metrics, the window, ``error``); a row with one more (a metric not foreseen) rewrites
    the log with it, once per new column. ``rows``: the finished rows by index, in the order they
    finished (the sweep's own dict, not a copy)."""

    def __init__(self, path: Path, names: list[str], run: RunSpec, rows: dict[int, dict]):
        self.path = path
        self.columns = [*names, *run.sweep_axes, "status", *run.metric_units]
        self.columns += ["window_start", "window_end", "window_note", "error", "run"]
        self.rows = rows
        self._rewrite()

    def _rewrite(self) -> None:
        known = set(self.columns)
        new = list(dict.fromkeys(k for r in self.rows.values() for k in r if k not in known))
        self.columns[-1:-1] = new  # before "run"
        with _writing(self.path), atomic_path(self.path) as tmp, open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, self.columns)
            writer.writeheader()
            writer.writerows({**r, "run": i} for i, r in self.rows.items())

    def add(self, index: int) -> None:
        """Log the row of run ``index`` (already in ``rows``)."""
        if any(k not in self.columns for k in self.rows[index]):
            self._rewrite()
            return
        with _writing(self.path), open(self.path, "a", newline="") as f:
            csv.DictWriter(f, self.columns).writerow({**self.rows[index], "run": index})


@contextmanager
def _writing(path: Path) -> Iterator[None]:
    """An ``OSError`` writing the sweep's table (a full disk, a folder gone) as bad output."""
    try:
        yield
    except OSError as exc:
        raise UserError(f"--out {path.parent}: cannot write results: {exc.strerror or exc}") from None


def _quiet_dask_logs() -> None:
    """Dask's INFO lines (cluster start and stop) are not the tool's: WARNING and above only."""
    names = ["distributed"] + [n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]
    for name in names:
        logger = logging.getLogger(name)
        if logger.getEffectiveLevel() < logging.WARNING:
            logger.setLevel(logging.WARNING)


def _run_all(client, queue, spec: SweepSpec, tmpdir, rows: dict, log, progress, total: int) -> None:
    """Every run of ``spec`` on ``client``, at most two per worker thread submitted at a time
    (``queue``: an empty ``distributed.as_completed``); each finished run's row into ``rows``
    (and ``log``), then ``progress``. A run whose worker crashed is tried once more."""
    todo = enumerate(iter_points(spec))
    shared = replace(spec, grid={})  # what every run needs: not the grid, which each point would carry
    running: dict = {}  # future -> (index, point)
    retried: set[int] = set()
    done = 0

    def submit(i: int, pt: dict) -> None:
        fut = client.submit(run_point, shared, pt, tmpdir, pure=False)
        running[fut] = (i, pt)
        queue.add(fut)

    def top_up() -> None:
        window = _IN_FLIGHT_PER_THREAD * max(1, sum(client.nthreads().values()))
        while len(running) < window:
            nxt = next(todo, None)
            if nxt is None:
                return
            submit(*nxt)

    top_up()
    for fut in queue:
        i, pt = running.pop(fut)
        try:
            result = fut.result()
        except Exception as exc:  # noqa: BLE001 - KilledWorker (a crash), lost data, ...
            crashed = type(exc).__name__ == "KilledWorker"
            if crashed and i not in retried:  # it may have been a bystander: once more
                retried.add(i)
                submit(i, pt)
                continue
            what = "its worker crashed, twice" if crashed else "it raised"
            error = one_line(f"{what} ({type(exc).__name__}: {exc})")
            result = {"status": "failed", "error": error, "metrics": {}}
        rows[i] = row(pt, result)
        if log is not None:
            log.add(i)
        done += 1
        if progress is not None:
            progress(done, total, pt)
        top_up()


def sweep(
    spec: SweepSpec,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    progress: Callable[[int, int, dict], None] | None = None,
    out_csv: str | Path | None = None,
) -> list[dict]:
    """Run every point on Dask: on the scheduler at ``scheduler`` (an address), else on a local
    cluster of ``workers`` processes (at most one per run and per CPU core:
    :func:`local_workers`). Returns one row per point, in grid order.

    At most :data:`MAX_RUNS` runs (a :class:`UserError` before anything starts), handed to Dask
    a few at a time (two per worker thread; more as they finish), so an interrupt is acted on
    at once. A point that fails (bad parameter value, failed simulation, any exception, a worker
    that crashed running it) is a row with its ``status`` and ``error``; the sweep goes on. With
    ``out_csv``, each finished point's row is appended to it as it finishes (the ``_Log``: order
    of completion, grid-order index in column ``run``); at the end the whole table replaces it,
    in grid order, atomically. An interrupted sweep (``KeyboardInterrupt``, raised again after
    that table is written with the unfinished points marked ``interrupted``) keeps every
    finished point. Errors that every point would share are raised first, before any worker
    starts (:func:`check_spec`). On a local cluster, the workers' temporary files (the runs'
    extraction folders) are in the sweep's scratch folder, removed at the end even if a worker
    was killed.
    """
    try:
        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UserError("sweep needs Dask: pip install 'iwm-cosim[sweep]'") from None
    total = check_runs(spec)  # counted: nothing listed yet
    if scheduler is None:
        workers, _ = local_workers(workers, total)
    check_spec(spec)
    out_csv = Path(out_csv) if out_csv is not None else None
    rows: dict[int, dict] = {}  # the finished points' rows by index, in the order they finished

    def table(unfinished: str = "pending") -> list[dict]:
        stub = {"status": unfinished, "metrics": {}}
        return [rows.get(i) or row(pt, stub) for i, pt in enumerate(iter_points(spec))]

    def save(unfinished: str = "pending") -> None:
        if out_csv is not None:
            with _writing(out_csv):
                write_csv(out_csv, table(unfinished))

    _quiet_dask_logs()
    log = _Log(out_csv, list(spec.grid), spec.run, rows) if out_csv is not None else None
    cluster = None
    scratch = tempfile.TemporaryDirectory(prefix="iwm_dask_")  # instead of ./dask-scratch-space
    # the workers' own temporary folder: what a worker killed mid-run leaves goes with the scratch
    worker_tmp = os.path.join(scratch.name, "tmp") if scheduler is None else None
    try:
        # A point that crashes its worker is tried once more (by the loop below), not on every
        # worker; one task per worker thread at a time, so a crash takes no bystander with it.
        settings = {
            "distributed.scheduler.allowed-failures": 0,
            "distributed.scheduler.worker-saturation": 1.0,
            "temporary-directory": scratch.name,
        }
        with dask.config.set(settings):
            try:
                if scheduler is None:
                    os.mkdir(worker_tmp)  # before the workers start: a missing TMPDIR is ignored
                    cluster = LocalCluster(
                        n_workers=workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        local_directory=scratch.name,
                        env={"TMPDIR": worker_tmp},
                    )
                    client = Client(cluster)
                else:
                    try:
                        client = Client(scheduler, timeout="10s")
                    except OSError as exc:
                        raise UserError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
                with client:
                    queue = as_completed(loop=client.loop)
                    _run_all(client, queue, spec, worker_tmp, rows, log, progress, total)
                save()  # the whole table, in grid order
            except BaseException:
                try:
                    save("interrupted")
                except UserError:
                    pass  # the exception being raised says more
                raise
            finally:
                if cluster is not None:
                    cluster.close()  # still under the settings: its scratch space is ours
    finally:
        scratch.cleanup()
    return table()
