"""``iwm-cosim sweep SPEC`` under hostile input: a sweep too large to run, more workers than runs
or cores, a SPEC that is a device, a FIFO or nested too deeply, a SIGTERM while points run, an
FMU that fails. Each: the exit code, the message, the files kept, and nothing left in TMPDIR."""

from __future__ import annotations

import json
import os
import queue
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest
from conftest import cli as _cli
from fixtures import sspkit as kit

from orchestrator.core import sweep as sw
from orchestrator.core.errors import UserError
from orchestrator.core.files import MAX_TEXT_BYTES
from orchestrator.study.scenario_run import ScenarioRun

ROOT = Path(__file__).resolve().parents[1]
WAIT = 60  # s: the longest any child may take (no hang)


@pytest.fixture
def folder(tmp_path, fmus):
    return kit.make_ssp(tmp_path / "sys", fmus, {"SystemStructure": kit.probe_gain_ssd("Limits")})


@pytest.fixture
def tmp(tmp_path, monkeypatch) -> Path:
    """A fresh, empty TMPDIR for this process and its children."""
    path = tmp_path / "tmp"
    path.mkdir()
    monkeypatch.setenv("TMPDIR", str(path))
    monkeypatch.setattr(tempfile, "tempdir", str(path))
    return path


def _spec(tmp_path: Path, ssp: Path | str, grid: str, stop_time: float = 0.01) -> Path:
    spec = tmp_path / "spec.toml"
    spec.write_text(f'ssp = "{ssp}"\nstop_time = {stop_time}\n[grid]\n{grid}\n')
    return spec


def _child(*argv, tmp: Path, timeout: float = WAIT) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", *map(str, argv)],
        env=dict(os.environ, TMPDIR=str(tmp)),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _no_cluster(monkeypatch) -> None:
    import distributed

    def no_cluster(*args, **kwargs):
        raise AssertionError("a Dask cluster was started")

    monkeypatch.setattr(distributed, "LocalCluster", no_cluster)


# -- 1. the number of runs is bounded, counted before anything is built ---------------------------
@pytest.mark.parametrize(
    "axes, values, runs",
    [(8, 10, 10**8), (6, 10, 10**6), (1, 100_001, 100_001)],
    ids=["1e8", "1e6", "just-above"],
)
def test_a_sweep_of_more_than_max_runs_is_refused_by_counting(
    capsys, monkeypatch, tmp_path, tmp, axes, values, runs
):
    _no_cluster(monkeypatch)
    monkeypatch.setattr(sw, "iter_points", None)  # listing the points would fail: they are counted
    grid = "\n".join(f'"g.p{k}" = {list(range(values))}' for k in range(axes))
    spec = _spec(tmp_path, tmp_path / "nowhere.ssp", grid)
    code, out, err = _cli(capsys, "sweep", spec, "--out", tmp_path / "out", "--json")
    assert code == 2, err
    assert f"sweep spec {spec}: {runs} runs" in err and f"more than the {sw.MAX_RUNS} allowed" in err, err
    assert json.loads(out)["status"] == "error"
    assert not (tmp_path / "out").exists()  # refused before the output folder is made
    assert list(tmp.iterdir()) == []


def test_runs_are_points_times_scenarios_times_emc_and_the_limit_itself_is_allowed(tmp_path):
    grid = "\n".join(f'"g.p{k}" = {list(range(10))}' for k in range(5))
    spec = _spec(tmp_path, "x.ssp", grid)
    assert sw.count_runs(sw.read_spec(spec, ScenarioRun)) == sw.MAX_RUNS  # at the limit: read
    spec.write_text(spec.read_text().replace("[grid]", 'scenario = ["a", "b"]\nemc = [true, false]\n[grid]'))
    with pytest.raises(
        UserError, match=r"400000 runs \(100000 points × 2 scenario\(s\) × 2 emc value\(s\)\)"
    ):
        sw.read_spec(spec, ScenarioRun)
    design = tmp_path / "design.json"
    design.write_text(json.dumps({"ssp": "x.ssp", "points": [{"g.gain": 1.0}] * (sw.MAX_RUNS + 1)}))
    with pytest.raises(UserError, match=f"{design}: {sw.MAX_RUNS + 1} runs"):
        sw.read_spec(design, ScenarioRun)
    # a spec made by hand is checked too, before any point is listed
    big = sw.SweepSpec(path="by-hand", grid={f"g.p{k}": list(range(10)) for k in range(8)})
    assert sw.count_runs(big) == 10**8
    for call in (sw.points, sw.check_runs, sw.sweep):
        with pytest.raises(UserError, match="by-hand: 100000000 runs"):
            call(big)


def test_runs_are_handed_to_dask_a_window_at_a_time_and_logged_as_they_finish(tmp_path):
    """:func:`orchestrator.core.sweep._run_all` on a fake client: never more than two runs per worker
    thread submitted at once; each finished run appended to the log (header once, same file);
    a run whose worker crashed is tried once more."""

    class KilledWorker(Exception):
        pass

    class Future:
        def __init__(self, point):
            self.point = point

        def result(self):
            if self.point["values"]["g.gain"] == 3 and not crashed:
                crashed.append(self)
                raise KilledWorker("worker died")
            return {"status": "ok", "metrics": {"bva_rms": self.point["values"]["g.gain"] / 10}}

    class Client:
        def nthreads(self):
            return {"tcp://w1": 1, "tcp://w2": 2}  # 3 threads: at most 6 in flight

        def submit(self, func, spec, point, tmpdir, pure):
            assert func is sw.run_point and tmpdir == "scratch" and pure is False
            assert spec.grid == {} and spec.path == "s"  # a task carries its point, not the whole grid
            fut = Future(point)
            pending.append(fut)
            peak[0] = max(peak[0], len(pending))
            return fut

    class Queue:  # distributed.as_completed: here, first in, first out
        def add(self, fut):
            pass

        def __iter__(self):
            while pending:
                yield pending.pop(0)

    crashed: list = []
    pending: list = []
    peak = [0]
    spec = sw.SweepSpec(path="s", grid={"g.gain": list(range(40))}, run=ScenarioRun())
    rows: dict = {}
    log = sw._Log(tmp_path / "sweep.csv", list(spec.grid), spec.run, rows)
    inode = os.stat(tmp_path / "sweep.csv").st_ino
    seen = []

    def progress(done, total, point):
        lines = (tmp_path / "sweep.csv").read_text().splitlines()
        assert len(lines) == done + 1 and lines[0].startswith("g.gain,emc,scenario,status,bva_rms")
        assert os.stat(tmp_path / "sweep.csv").st_ino == inode  # appended to, not rewritten
        seen.append((done, total, point["values"]["g.gain"]))

    sw._run_all(Client(), Queue(), spec, "scratch", rows, log, progress, 40)
    assert peak[0] == 6 and len(crashed) == 1
    assert [s[0] for s in seen] == list(range(1, 41)) and {s[1] for s in seen} == {40}
    assert sorted(s[2] for s in seen) == list(range(40)) and seen[3][2] == 4  # 3 ran again, later
    assert sorted(rows) == list(range(40)) and rows[7] == {
        "g.gain": 7,
        "emc": True,
        "scenario": "",
        "status": "ok",
        "bva_rms": 0.7,
    }
    import pandas as pd

    logged = pd.read_csv(tmp_path / "sweep.csv")
    assert sorted(logged["run"]) == list(range(40)) and list(logged["g.gain"]) == list(logged["run"])


def test_the_log_gains_a_column_a_row_brings_and_sweep_csv_ends_in_grid_order(capsys, tmp_path, tmp, folder):
    import pandas as pd

    rows: dict = {}
    log = sw._Log(tmp_path / "log.csv", ["g.gain"], ScenarioRun(), rows)
    rows[1] = {"g.gain": 2.0, "emc": True, "scenario": "", "status": "ok", "new_metric": 5.0}
    log.add(1)
    assert list(pd.read_csv(tmp_path / "log.csv").columns[-2:]) == ["new_metric", "run"]
    gone = tmp_path / "gone"  # a folder removed under a running sweep: bad output, not a traceback
    gone.mkdir()
    log = sw._Log(gone / "sweep.csv", ["g.gain"], ScenarioRun(), rows)
    (gone / "sweep.csv").unlink()
    gone.rmdir()
    with pytest.raises(UserError, match=f"--out {gone}: cannot write results: No such file or directory"):
        log.add(1)

    csv = tmp_path / "out" / "sweep.csv"
    seen = []

    def progress(done, total, point):
        seen.append(len(pd.read_csv(csv)))  # the log: one row per finished point

    spec = sw.read_spec(_spec(tmp_path, folder, '"g.gain" = [3.0, 1.0, 2.0]'), ScenarioRun)
    (tmp_path / "out").mkdir()
    result = sw.sweep(spec, workers=1, progress=progress, out_csv=csv)
    assert seen == [1, 2, 3]
    table = pd.read_csv(csv)
    assert list(table["g.gain"]) == [3.0, 1.0, 2.0] and list(table["status"]) == ["ok"] * 3
    assert "run" not in table.columns and [r["g.gain"] for r in result] == [3.0, 1.0, 2.0]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["sweep.csv"]  # no temporary left
    assert list(tmp.iterdir()) == []


# -- 2. local workers: at most one per run and per core -------------------------------------------
def test_local_workers_are_capped_by_runs_and_cores(monkeypatch):
    real = sw._cores
    assert real() == len(os.sched_getaffinity(0))  # this process's cores, not the host's
    monkeypatch.setattr(sw, "_cores", lambda: 2)
    assert sw.local_workers(200, 4) == (2, "--workers 200 capped to 2 (4 runs, 2 cores)")
    assert sw.local_workers(2, 1) == (1, "--workers 2 capped to 1 (1 run, 2 cores)")
    assert sw.local_workers(2, 4) == (2, None) and sw.local_workers(1, 4) == (1, None)
    monkeypatch.setattr(sw, "_cores", real)
    monkeypatch.delattr(os, "sched_getaffinity", raising=False)
    monkeypatch.setattr(os, "cpu_count", lambda: None)
    assert sw._cores() == 1  # unknown: one
    assert sw.local_workers(3, 4) == (1, "--workers 3 capped to 1 (4 runs, 1 core)")
    with pytest.raises(UserError, match="--workers 0: must be at least 1"):
        sw.local_workers(0, 4)


def test_sweep_with_200_workers_says_it_starts_fewer(capsys, monkeypatch, tmp_path, tmp, folder):
    import distributed

    started = []
    real = distributed.LocalCluster

    def spy(*args, **kwargs):
        started.append(kwargs["n_workers"])
        return real(*args, **kwargs)

    monkeypatch.setattr(distributed, "LocalCluster", spy)
    monkeypatch.setattr(sw, "_cores", lambda: 2)
    spec = _spec(tmp_path, folder, '"g.gain" = [1.0, 2.0, 3.0]')
    code, out, err = _cli(capsys, "sweep", spec, "--workers", "200", "--json")
    assert code == 0, err
    assert "iwm-cosim sweep: note: --workers 200 capped to 2 (3 runs, 2 cores)" in err
    assert started == [2]
    assert [p["status"] for p in json.loads(out)["points"]] == ["ok"] * 3
    code, _, err = _cli(capsys, "sweep", spec, "--workers", "0")
    assert code == 2 and "--workers 0: must be at least 1" in err
    assert list(tmp.iterdir()) == []


# -- 3. the SPEC: a bounded regular file, not nested too deeply -----------------------------------
def test_a_spec_that_is_a_device_or_a_fifo_is_refused_without_reading_it(tmp_path, tmp):
    fifo = tmp_path / "spec.toml"
    os.mkfifo(fifo)  # opening it would wait for a writer: the stat says what it is
    for path, kind in [("/dev/zero", "a character device"), (fifo, "a FIFO (named pipe)")]:
        proc = _child("sweep", path, "--out", tmp_path / "out", tmp=tmp)
        assert proc.returncode == 2, proc.stderr
        assert f"iwm-cosim: error: sweep spec {path}: {kind}, not a regular file" in proc.stderr
        assert "internal error" not in proc.stderr
    assert not (tmp_path / "out").exists() and list(tmp.iterdir()) == []


def test_a_spec_too_large_or_nested_too_deeply_is_bad_input(capsys, tmp_path, tmp):
    big = tmp_path / "big.toml"
    with open(big, "wb") as f:
        f.truncate(MAX_TEXT_BYTES + 1)  # sparse: refused by its size, not read
    deep_json = tmp_path / "deep.json"
    deep_json.write_text('{"grid": {"g.gain": ' + "[" * 100_000 + "]" * 100_000 + "}}")
    deep_toml = tmp_path / "deep.toml"
    deep_toml.write_text('[grid]\n"g.gain" = ' + "[" * 100_000 + "]" * 100_000 + "\n")
    cases = [
        (big, f"sweep spec {big}: {MAX_TEXT_BYTES + 1} bytes, more than the {MAX_TEXT_BYTES} allowed"),
        (deep_json, f"sweep spec {deep_json}: not valid JSON: nested too deeply"),
        (deep_toml, f"sweep spec {deep_toml}: not valid TOML: nested too deeply"),
    ]
    for path, message in cases:
        code, out, err = _cli(capsys, "sweep", path, "--out", tmp_path / "out")
        assert code == 2 and message in err and "internal error" not in err, err
    assert not (tmp_path / "out").exists() and list(tmp.iterdir()) == []


# -- 4. SIGTERM: the killed points' temporary folders go with the sweep's scratch folder ----------
@pytest.mark.parametrize("to", ["sweep", "group"])  # group: its workers too (kill -TERM -PGID, timeout)
def test_sigterm_while_points_run_keeps_the_finished_ones_and_leaves_tmpdir_empty(tmp_path, tmp, folder, to):
    """Sent to the whole process group, SIGTERM kills the Dask workers mid-run, before they can
    remove their runs' temporary folders: those are in the sweep's scratch folder, removed."""
    import signal

    import pandas as pd

    gains = [float(g) for g in range(1, 13)]  # enough that some are still to run, however fast
    spec = _spec(tmp_path, folder, f'"g.gain" = {gains}', stop_time=1.0)
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", "sweep", spec, "--workers", "2", "--out", out],
        cwd=ROOT,
        env=dict(os.environ, TMPDIR=str(tmp)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    lines: queue.Queue = queue.Queue()
    reader = threading.Thread(target=lambda: [lines.put(ln) for ln in proc.stderr], daemon=True)
    reader.start()
    err = []
    try:
        deadline = time.monotonic() + WAIT
        while not (err and err[-1].startswith("sweep: 1/12 ")):
            err.append(lines.get(timeout=max(0.1, deadline - time.monotonic())))
        if to == "group":
            os.killpg(proc.pid, signal.SIGTERM)
        else:
            proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=WAIT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    reader.join(timeout=WAIT)
    err += list(lines.queue)
    assert proc.returncode == 130, "".join(err)
    assert any("interrupted; the finished points are in" in ln for ln in err), err
    table = pd.read_csv(out / "sweep.csv")
    assert list(table["g.gain"]) == gains  # in grid order, whole
    statuses = list(table["status"])
    assert "ok" in statuses and "interrupted" in statuses and set(statuses) <= {"ok", "interrupted"}
    assert json.loads((out / "sweep.json").read_text())["status"] == "interrupted"
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv", "sweep.json"]
    deadline = time.monotonic() + 10  # the workers' processes may take a moment to go
    while list(tmp.iterdir()) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert list(tmp.iterdir()) == []


# -- 5. a failing FMU: its own message in the row ---------------------------------------------------
def test_a_point_whose_fmu_fails_carries_the_fmus_message(capsys, tmp_path, tmp, folder):
    import pandas as pd

    spec = _spec(tmp_path, folder, '"p.fail_at" = [0.005, -1.0]')
    code, out, err = _cli(capsys, "sweep", spec, "--workers", "1", "--out", tmp_path / "out", "--json")
    assert code == 1, err
    rows = json.loads(out)["points"]
    assert [r["status"] for r in rows] == ["failed", "ok"]
    assert "injected failure in the step from t=" in rows[0]["error"]
    assert "worker crashed" not in rows[0]["error"] and "error" not in rows[1]
    assert f"point failed: {rows[0]['error']}" in err
    table = pd.read_csv(tmp_path / "out" / "sweep.csv")
    assert list(table["status"]) == ["failed", "ok"] and "injected failure" in table["error"][0]
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["status"] == "failed"
    assert list(tmp.iterdir()) == []
