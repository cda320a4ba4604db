"""Parameter sweeps on Dask (``iwm-cosim sweep SPEC``).

A SPEC is a TOML or JSON file::

    ssp = "build/ssp/IwmEv.ssp"        # optional (default: orchestrator.runs.default_ssp())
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

Every point is one :func:`orchestrator.runs.run` on a Dask worker (each worker process loads
its own FMUs), per scenario and ``emc`` value. The results table has one row per run, in order
(emc, scenario, point) whatever the scheduling: the swept values, ``emc``, ``scenario``,
``status`` and every metric (SI units). Needs the ``sweep`` extra
(``pip install 'iwm-cosim[sweep]'``).
"""

from __future__ import annotations

import itertools
import json
import logging
import math
import os
import tempfile
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from .errors import UserError, one_line

__all__ = ["SweepSpec", "read_spec", "points", "run_point", "check_spec", "row", "write_csv", "sweep"]

_KEYS = {"ssp", "variant", "scenario", "stop_time", "step", "emc", "set", "grid", "points"}


@dataclass(frozen=True)
class SweepSpec:
    """A parsed SPEC (see the module docstring)."""

    path: str
    grid: dict[str, list]  # name -> values; with ``design`` the values of every point, in order
    ssp: str | None = None  # None: orchestrator.runs.default_ssp()
    variant: str | None = None
    scenarios: tuple[str | None, ...] = (None,)  # None: the SSD's default scenario
    design: bool = False  # True: ``grid`` lists points (``[[points]]``), not axes of a product
    stop_time: float | None = None
    step: float | None = None
    emc: tuple[bool, ...] = (True,)
    fixed: tuple[str, ...] = field(default=())


def read_spec(path: str | Path) -> SweepSpec:
    """Parse and check a SPEC file; errors name the file and the entry."""
    p = Path(path)
    try:
        text = p.read_bytes()
    except OSError as exc:
        raise UserError(f"sweep spec {p}: cannot read: {exc.strerror}") from None
    try:
        data = json.loads(text) if p.suffix.lower() == ".json" else tomllib.loads(text.decode())
    except (ValueError, UnicodeDecodeError) as exc:
        raise UserError(
            f"sweep spec {p}: not valid {'JSON' if p.suffix == '.json' else 'TOML'}: {exc}"
        ) from None
    if not isinstance(data, dict):
        raise UserError(f"sweep spec {p}: the top level must be a table")
    unknown = sorted(set(data) - _KEYS)
    if unknown:
        raise UserError(f"sweep spec {p}: unknown key(s) {unknown}; allowed: {sorted(_KEYS)}")
    grid = _swept(p, data)
    emc = data.get("emc", True)
    emc = tuple(emc) if isinstance(emc, list) else (emc,)
    if not emc or not all(isinstance(e, bool) for e in emc):
        raise UserError(f"sweep spec {p}: emc must be true, false or a list of them")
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
    scenarios = data.get("scenario")
    scenarios = tuple(scenarios) if isinstance(scenarios, list) else (scenarios,)
    if not scenarios or not all(s is None or isinstance(s, str) for s in scenarios):
        raise UserError(f"sweep spec {p}: scenario must be a name or a non-empty list of names")
    if len(set(scenarios)) != len(scenarios):
        raise UserError(f"sweep spec {p}: scenario lists {list(scenarios)} with a repeat")
    ssp = data.get("ssp")
    if ssp is None:
        from .runs import default_ssp

        ssp = str(default_ssp())
    if not Path(ssp).is_absolute() and not Path(ssp).exists() and (p.parent / ssp).exists():
        ssp = str(p.parent / ssp)  # relative to the spec when it is not relative to the cwd
    return SweepSpec(
        path=str(p),
        grid={k: list(v) for k, v in grid.items()},
        ssp=ssp,
        variant=data.get("variant"),
        scenarios=scenarios,
        design="points" in data,
        stop_time=data.get("stop_time"),
        step=data.get("step"),
        emc=emc,
        fixed=tuple(fixed),
    )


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


def points(spec: SweepSpec) -> list[dict]:
    """The runs in order: ``{"emc": bool, "scenario": name or None, "values": {name: value}}``."""
    names = list(spec.grid)
    if spec.design:
        combos = list(zip(*(spec.grid[n] for n in names), strict=True))
    else:
        combos = list(itertools.product(*(spec.grid[n] for n in names)))
    return [
        {"emc": emc, "scenario": scenario, "values": dict(zip(names, combo, strict=True))}
        for emc in spec.emc
        for scenario in spec.scenarios
        for combo in combos
    ]


def run_point(spec: SweepSpec, point: dict) -> dict:
    """One point (on a worker): the run's status, error and metrics (no recording). Never raises:
    bad input is status ``error``, any other exception ``failed`` with its type and message."""
    from .runs import run

    overrides = list(spec.fixed) + _overrides(point)
    try:
        r = run(
            spec.ssp,
            variant=spec.variant,
            scenario=point["scenario"],
            overrides=overrides,
            stop_time=spec.stop_time,
            step_size=spec.step,
            emc=point["emc"],
        )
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


def _overrides(point: dict) -> list[str]:
    return [f"{n}={v!r}" for n, v in point["values"].items()]


def check_spec(spec: SweepSpec) -> None:
    """What every point shares, checked before any worker starts (a :class:`UserError` naming it):
    the SSP, variant and scenario, the fixed overrides, the stop time and step, and every grid
    value's name and type. Reads the SSP and its FMUs; instantiates nothing."""
    from .manipulator import SetValues
    from .runs import prepared

    for scenario in spec.scenarios:
        with prepared(
            spec.ssp,
            variant=spec.variant,
            scenario=scenario,
            overrides=list(spec.fixed),
            stop_time=spec.stop_time,
            step_size=spec.step,
        ) as prep:
            prep.require_window(f"sweep spec {spec.path}" + (f", scenario {scenario}" if scenario else ""))
            for name, values in spec.grid.items():
                SetValues([f"{name}={v!r}" for v in values]).apply(prep.execution)


def row(point: dict, result: dict | None) -> dict:
    """The results-table row of ``point``: its swept values, ``emc``, ``scenario`` (empty: the
    SSD's default), ``status``, the metrics and,
    for a point that did not succeed, ``error``. ``None``: not finished (status ``pending``)."""
    res = result or {"status": "pending", "metrics": {}}
    out = {
        **point["values"],
        "emc": point["emc"],
        "scenario": point["scenario"] or "",
        "status": res["status"],
    }
    out.update({k: v for k, v in res.get("metrics", {}).items() if k != "corners"})
    if res.get("window"):
        out["window_start"], out["window_end"] = (float(t) for t in res["window"])
    if res.get("window_note"):
        out["window_note"] = res["window_note"]
    if res.get("error"):
        out["error"] = res["error"]
    return out


def write_csv(path: Path, rows: list[dict]) -> None:
    """Write ``rows`` to ``path`` atomically (a temporary file in the same folder, then renamed):
    a reader, or a sweep killed while writing, sees the previous table or the new one."""
    import pandas as pd

    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pd.DataFrame(rows).to_csv(tmp, index=False)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _quiet_dask_logs() -> None:
    """Dask's INFO lines (cluster start and stop) are not the tool's: WARNING and above only."""
    names = ["distributed"] + [n for n in logging.root.manager.loggerDict if n.startswith("distributed.")]
    for name in names:
        logger = logging.getLogger(name)
        if logger.getEffectiveLevel() < logging.WARNING:
            logger.setLevel(logging.WARNING)


def sweep(
    spec: SweepSpec,
    *,
    scheduler: str | None = None,
    workers: int = 2,
    progress: Callable[[int, int, dict], None] | None = None,
    out_csv: str | Path | None = None,
) -> list[dict]:
    """Run every point on Dask: on the scheduler at ``scheduler`` (an address), else on a local
    cluster of ``workers`` processes. Returns one row per point, in grid order.

    A point that fails (bad parameter value, failed simulation, any exception, a worker that
    crashed running it) is a row with its ``status`` and ``error``; the sweep goes on. With
    ``out_csv``, the table is rewritten atomically each time a point finishes (unfinished points
    have status ``pending``), so an interrupted sweep (``KeyboardInterrupt``, raised again after
    the table is written with the unfinished points marked ``interrupted``) keeps every finished
    point. Errors that every point would share are raised first, before any worker starts
    (:func:`check_spec`).
    """
    try:
        import dask
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise UserError("sweep needs Dask: pip install 'iwm-cosim[sweep]'") from None
    todo = points(spec)
    if scheduler is None and workers < 1:
        raise UserError(f"--workers {workers}: must be at least 1")
    check_spec(spec)
    out_csv = Path(out_csv) if out_csv is not None else None
    results: dict[int, dict] = {}

    def table(unfinished: str = "pending") -> list[dict]:
        return [row(pt, results.get(i, {"status": unfinished, "metrics": {}})) for i, pt in enumerate(todo)]

    def save(unfinished: str = "pending") -> None:
        if out_csv is not None:
            write_csv(out_csv, table(unfinished))

    _quiet_dask_logs()
    save()
    cluster = None
    scratch = tempfile.TemporaryDirectory(prefix="iwm_dask_")  # instead of ./dask-scratch-space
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
                    cluster = LocalCluster(
                        n_workers=workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        local_directory=scratch.name,
                    )
                    client = Client(cluster)
                else:
                    try:
                        client = Client(scheduler, timeout="10s")
                    except OSError as exc:
                        raise UserError(f"--scheduler {scheduler}: cannot connect: {exc}") from None
                with client:
                    futures = {client.submit(run_point, spec, pt, pure=False): i for i, pt in enumerate(todo)}
                    retried: set[int] = set()
                    done = 0
                    queue = as_completed(futures)
                    for fut in queue:
                        i = futures.pop(fut)
                        try:
                            results[i] = fut.result()
                        except Exception as exc:  # noqa: BLE001 - KilledWorker (a crash), lost data, ...
                            crashed = type(exc).__name__ == "KilledWorker"
                            if crashed and i not in retried:  # it may have been a bystander: once more
                                retried.add(i)
                                again = client.submit(run_point, spec, todo[i], pure=False)
                                futures[again] = i
                                queue.add(again)
                                continue
                            what = "its worker crashed, twice" if crashed else "it raised"
                            results[i] = {
                                "status": "failed",
                                "error": one_line(f"{what} ({type(exc).__name__}: {exc})"),
                                "metrics": {},
                            }
                        done += 1
                        save()
                        if progress is not None:
                            progress(done, len(todo), todo[i])
            except BaseException:
                save("interrupted")
                raise
            finally:
                if cluster is not None:
                    cluster.close()  # still under the settings: its scratch space is ours
    finally:
        scratch.cleanup()
    return table()
