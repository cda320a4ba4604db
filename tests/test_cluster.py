"""``iwm-cosim sweep --scheduler`` on a real Dask cluster: a ``dask scheduler`` and two
``dask worker`` processes (``--nthreads 1``) started on localhost with the venv's ``dask`` command;
a sweep through the CLI, then one in which a worker process is killed (SIGKILL) mid-sweep.
Nothing is left running afterwards (checked)."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fixtures import sspkit as kit
from fixtures.sspkit import Comp, Conn

from orchestrator.core.ssp.write import ssd_xml

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
DASK = Path(sys.executable).with_name("dask")
WAIT = 180.0  # s, generous: a loaded 2-core machine


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for(what: str, ok, procs, timeout: float = WAIT):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = ok()
        if value:
            return value
        dead = [p.args for p in procs if p.poll() is not None]
        assert not dead, f"{dead} exited while waiting for {what}"
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture(scope="module")
def ssp(tmp_path_factory):
    """A small SSP of the fixture FMUs (a probe feeding a gain), no scenario: any stop time."""
    fmus = kit.build_all(tmp_path_factory.mktemp("fmus"))
    comps = [
        Comp("p", "resources/Probe.fmu", [("y", "output", "Real", "m")]),
        Comp("g", "resources/ToyGain.fmu", [("u", "input", "Real", "m"), ("y", "output", "Real", "m")]),
    ]
    ssd = ssd_xml(
        "Cluster", comps, [Conn("p", "y", "g", "u")], step_size=1e-3, units=kit.UNITS, stop_time=0.3
    )
    return kit.make_ssp(tmp_path_factory.mktemp("ssp") / "sys", fmus, {"SystemStructure": ssd})


@pytest.fixture
def cluster(tmp_path):
    """(scheduler address, {worker pid: Popen}) of a scheduler and two single-thread workers;
    every process they started is gone afterwards."""
    import psutil
    from distributed import Client

    env = dict(os.environ)
    scheduler_file = tmp_path / "scheduler.json"
    port = _free_port()
    procs = [
        subprocess.Popen(
            [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard",
             "--scheduler-file", str(scheduler_file)],
            cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
        )
    ]  # fmt: skip
    tree: set = set()
    try:
        _wait_for("the scheduler file", scheduler_file.exists, procs)
        address = json.loads(scheduler_file.read_text())["address"]
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [str(DASK), "worker", "--scheduler-file", str(scheduler_file), "--nthreads", "1",
                     "--no-nanny", "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}",
                     "--local-directory", str(tmp_path / f"w{i}")],
                    cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                )
            )  # fmt: skip
        with Client(address, timeout="60s") as client:
            client.wait_for_workers(2, timeout=WAIT)
        tree = {psutil.Process(p.pid) for p in procs}
        for p in list(tree):
            tree |= set(p.children(recursive=True))
        yield address, {p.pid: p for p in procs[1:]}
    finally:
        for group in (procs[1:], procs[:1]):  # the workers first: they say goodbye to the scheduler
            for p in group:
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)
            for p in group:
                try:
                    p.wait(timeout=60)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait(timeout=30)
        _, alive = psutil.wait_procs(list(tree), timeout=30)
        for p in alive:
            p.kill()
        assert not alive, f"left running: {alive}"


def _spec(tmp_path: Path, ssp: Path, gains: list[float], stop_time: float) -> Path:
    spec = tmp_path / "spec.toml"
    spec.write_text(f'ssp = "{ssp}"\nstop_time = {stop_time}\n[grid]\n"g.gain" = {gains}\n')
    return spec


def _sweep(spec: Path, address: str, out: Path, tmp_path: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", "sweep", str(spec), "--scheduler", address,
         "--out", str(out), "--json"],
        cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def test_a_sweep_runs_on_a_scheduler_and_two_workers(cluster, ssp, tmp_path):
    from distributed import Client

    address, workers = cluster
    gains = [0.5, 1.0, 2.0, 4.0]
    proc = _sweep(_spec(tmp_path, ssp, gains, 0.3), address, tmp_path / "out", tmp_path)
    out, err = proc.communicate(timeout=WAIT)
    assert proc.returncode == 0, err
    report = json.loads(out)
    assert [p["g.gain"] for p in report["points"]] == gains
    assert [p["status"] for p in report["points"]] == ["ok"] * 4
    with Client(address, timeout="60s") as client:  # the points ran on the cluster's workers
        assert len(client.scheduler_info()["workers"]) == 2
        prefixes = client.run_on_scheduler(lambda dask_scheduler: sorted(dask_scheduler.task_prefixes))
    assert "run_point" in prefixes


def test_a_worker_killed_mid_sweep_loses_no_point(cluster, ssp, tmp_path):
    import pandas as pd
    from distributed import Client

    address, workers = cluster
    gains = [float(g) for g in range(1, 9)]
    out = tmp_path / "out"
    proc = _sweep(_spec(tmp_path, ssp, gains, 4.0), address, out, tmp_path)
    try:
        with Client(address, timeout="60s") as client:
            pids = client.run(os.getpid)  # worker address -> process id

            def busy_worker():  # a worker running a point, once a first point has finished
                csv = out / "sweep.csv"
                if not (csv.exists() and "ok" in set(pd.read_csv(csv)["status"])):
                    return None
                for addr, tasks in client.processing().items():
                    if tasks and pids.get(addr) in workers:
                        return pids[addr]
                return None

            pid = _wait_for("a worker running a point after a finished one", busy_worker, [proc])
        os.kill(pid, signal.SIGKILL)
        stdout, err = proc.communicate(timeout=WAIT)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert workers[pid].wait(timeout=30) == -signal.SIGKILL
    print(f"killed worker {pid}; statuses {list(pd.read_csv(out / 'sweep.csv')['status'])}")
    rows = json.loads(stdout)["points"]
    table = pd.read_csv(out / "sweep.csv")
    assert list(table["g.gain"]) == gains and [r["g.gain"] for r in rows] == gains
    statuses = list(table["status"])
    assert set(statuses) <= {"ok", "failed"} and statuses.count("ok") >= len(gains) - 1, statuses
    # every point finished: retried on the surviving worker, or marked failed with the reason
    assert proc.returncode == (0 if statuses == ["ok"] * len(gains) else 1), err
    for r in rows:
        if r["status"] == "failed":
            assert "worker" in r["error"], r
