"""``iwm-cosim run --realtime [FACTOR]``, ``--realtime-strict`` and ``--stream udp://HOST:PORT``:
the pacing's schedule and statistics (a fake clock, then real runs), a controller too slow for
the wall clock, and the UDP stream checked against the recording.

No test asserts that anything is fast: only the lower bounds the pacing itself implies (a run
paced at ×f takes at least its simulated time over f), so that a slow machine passes too."""

from __future__ import annotations

import json
import math
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import SSP_DIR
from conftest import cli as _cli
from conftest import one_json as _one_json
from fixtures.user_controller import controller_variant, edited_skyhook

from orchestrator.core import interrupts, realtime
from orchestrator.core.errors import SimulationError, UserError
from orchestrator.core.observer import read_recording
from orchestrator.core.provenance import portable, rerun_spec
from orchestrator.core.realtime import Pacer
from orchestrator.core.simulation import simulate
from orchestrator.core.stream import MAX_DATAGRAM, UdpStream, parse_url
from orchestrator.study.scenario_run import ScenarioRun

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
H = 1e-3
BASE = ["--variant", "Pid", "--scenario", "const_20"]


# -- the pacer on a fake clock ----------------------------------------------------------------------
class FakeClock:
    """A wall clock that moves only when slept on, worked on (:meth:`work`) or read (by 1 µs, so
    that the pacer's last spin ends)."""

    def __init__(self):
        self.now = 100.0
        self.slept: list[float] = []

    def __call__(self) -> float:
        self.now += 1e-6
        return self.now

    def sleep(self, s: float) -> None:
        assert 0 <= s <= realtime.SLICE_S
        self.slept.append(s)
        self.now += s

    def work(self, s: float) -> None:
        self.now += s


def _paced(computes, factor=1.0, strict=False, h=H):
    """Run a pacer over steps that take ``computes`` s each; returns (pacer, clock, the wall
    times the steps started at, relative to w0)."""
    clock = FakeClock()
    pacer = Pacer(factor, strict, clock=clock, sleep=clock.sleep)
    pacer.start(0.0, h, len(computes))
    starts = []
    for k, c in enumerate(computes):
        pacer.wait(k)
        starts.append(clock.now - pacer.w0)
        clock.work(c)
        pacer.done(k)
    return pacer, clock, starts


def test_steps_start_on_the_schedule_and_only_a_late_step_is_counted():
    computes = [0.0004] * 5 + [0.0035] + [0.0004] * 10
    pacer, clock, starts = _paced(computes)
    for k, s in enumerate(starts):
        assert s >= k * H - 1e-12  # never before its start on the schedule
    s = pacer.stats()
    # step 5 runs from 5 to 8.5 ms, 2.5 ms after its deadline (6 ms); 6 to 9 start at once, each
    # as the one before ends, and end 1.9, 1.3, 0.7 and 0.1 ms late; 10 starts at 10.1 ms (at
    # once) and ends in time, at 10.5 ms; 11 waits for its start, at 11 ms: back on the schedule
    assert s["late_steps"] == 5 and s["steps"] == 16
    assert s["max_lateness_s"] == pytest.approx(0.0025, abs=2e-5)
    for k in range(6, 11):  # at once: no wait, and no burst faster than the steps themselves
        assert starts[k] == pytest.approx(starts[k - 1] + computes[k - 1], abs=1e-5)
    assert starts[11] == pytest.approx(11 * H, abs=1e-5)
    assert s["compute_s"]["max"] == pytest.approx(0.0035, abs=1e-5)
    assert s["compute_s"]["median"] == pytest.approx(0.0004, abs=1e-5)
    assert s["compute_s"]["median"] <= s["compute_s"]["p99"] <= s["compute_s"]["max"]
    assert s["compute_fraction_p99"] == pytest.approx(s["compute_s"]["p99"] / H)
    assert s["achieved_factor"] == pytest.approx(16 * H / s["wall_s"])
    assert s["factor"] == 1.0 and s["strict"] is False
    json.dumps(s)  # JSON-ready


def test_a_faster_factor_shortens_the_schedule():
    pacer, _, starts = _paced([0.0001] * 20, factor=4.0)
    assert starts[-1] >= 19 * H / 4 - 1e-12 and pacer.stats()["late_steps"] == 0
    assert pacer.stats()["achieved_factor"] == pytest.approx(4.0, rel=0.1)


def test_strict_raises_at_the_first_late_step():
    with pytest.raises(SimulationError, match=r"--realtime-strict") as info:
        _paced([0.0004] * 3 + [0.002] + [0.0004] * 3, strict=True)
    text = str(info.value)
    assert "macro step 4 (t=0.003 s" in text and "ms after its deadline" in text
    assert info.value.time == pytest.approx(0.003)


def test_a_long_wait_sleeps_in_slices_and_hears_ctrl_c():
    clock = FakeClock()
    pacer = Pacer(0.001, clock=clock, sleep=clock.sleep)  # a 1 ms step takes 1 s of wall time
    pacer.start(0.0, H, 10)
    pacer.wait(0)
    pacer.done(0)

    def sleep(s):
        clock.sleep(s)
        if len(clock.slept) == 3:
            interrupts._state["signal"] = signal.SIGINT  # what the handler records

    pacer._sleep = sleep
    try:
        with pytest.raises(KeyboardInterrupt):
            pacer.wait(1)
    finally:
        interrupts.reset()
    assert len(clock.slept) == 3 and max(clock.slept) <= realtime.SLICE_S


@pytest.mark.parametrize("factor", [0, -1, math.inf, math.nan, True, "1"])
def test_the_factor_must_be_a_finite_positive_number(factor):
    with pytest.raises(UserError, match="realtime"):
        Pacer(factor)
    with pytest.raises(UserError, match="realtime"):
        ScenarioRun(realtime=factor)


def test_the_spec_checks_the_options():
    assert ScenarioRun(realtime=2).realtime == 2.0
    with pytest.raises(UserError, match="--realtime-strict"):
        ScenarioRun(realtime_strict=True)
    with pytest.raises(UserError, match="realtime_strict"):
        ScenarioRun(realtime=1.0, realtime_strict="yes")
    assert ScenarioRun(realtime=1.0, realtime_strict=True).replace(realtime=2.0).realtime_strict


# -- the stream's URL and datagram ------------------------------------------------------------------
@pytest.mark.parametrize(
    "url, host, port",
    [
        ("udp://127.0.0.1:5005", "127.0.0.1", 5005),
        ("udp://[::1]:9", "::1", 9),
        ("udp://localhost:1/", "localhost", 1),
    ],
)
def test_stream_urls(url, host, port):
    assert parse_url(url) == (host, port)


@pytest.mark.parametrize(
    "url, why",
    [
        ("http://x:1", "scheme"),
        ("udp://127.0.0.1", "no port"),
        ("udp://127.0.0.1:0", "port 0"),
        ("udp://127.0.0.1:99999", "port"),
        ("udp://:5", "no host"),
        ("udp://h:5/path", "only a host and a port"),
        ("udp://h:x", "port"),
    ],
)
def test_bad_stream_urls_are_refused_by_name(url, why):
    with pytest.raises(UserError, match="--stream") as info:
        parse_url(url)
    assert why in str(info.value) and repr(url) in str(info.value)


def test_a_datagram_too_large_is_refused_before_the_run():
    names = [f"comp.signal_{i:05d}" for i in range(3000)]
    with UdpStream("udp://127.0.0.1:9") as stream, pytest.raises(UserError) as info:
        stream.begin(names, ["m"] * len(names))
    text = str(info.value)
    assert "--stream" in text and "3000 signals" in text and "--record" in text
    assert str(MAX_DATAGRAM) in text


def _receiver():
    """A UDP socket on 127.0.0.1 and a thread that collects what it receives: (port, datagrams,
    stop), ``stop()`` ends the thread once the socket has been quiet for 0.3 s."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 * 2**20)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.3)
    got: list[bytes] = []
    done = threading.Event()

    def loop():
        while True:
            try:
                got.append(sock.recv(2**16))
            except TimeoutError:
                if done.is_set():
                    return

    thread = threading.Thread(target=loop, daemon=True)
    thread.start()

    def stop():
        done.set()
        thread.join(30)
        sock.close()

    return sock.getsockname()[1], got, stop


def test_a_datagram_reads_back_exactly_with_non_finite_values_as_null():
    port, got, stop = _receiver()
    try:
        with UdpStream(f"udp://127.0.0.1:{port}") as stream:
            stream.begin(["a.x", "b.y", "b.z"], ["m", "", "N"])
            stream.sample(0.1, np.array([0.1 + 0.2, math.nan, -math.inf]))
            stream.sample(0.2, np.array([math.inf, 5e-324, -0.0]))
            assert stream.stats() == {
                "url": f"udp://127.0.0.1:{port}",
                "address": f"127.0.0.1:{port}",
                "sent": 2,
                "errors": 0,
                "bytes": stream.bytes,
            }
    finally:
        stop()
    first, second = (json.loads(d.decode("utf-8")) for d in got)
    assert first == {
        "format": "iwm-cosim.stream",
        "version": 1,
        "seq": 0,
        "time": 0.1,
        "names": ["a.x", "b.y", "b.z"],
        "units": ["m", "", "N"],
        "values": [0.30000000000000004, None, None],
    }
    assert second["seq"] == 1 and second["values"][0] is None and second["values"][1:] == [5e-324, -0.0]


# -- real runs --------------------------------------------------------------------------------------
@pytest.mark.parametrize("factor", [1.0, 4.0])
def test_a_paced_run_keeps_to_the_wall_clock_and_says_how(capsys, ssp, factor):
    args = ["run", ssp, *BASE, "--stop-time", "2", "--realtime", str(factor), "--json"]
    start = time.perf_counter()
    code, out, err = _cli(capsys, *args)
    wall = time.perf_counter() - start
    assert code == 0, err
    assert wall >= 2.0 / factor
    summary = _one_json(out)
    s = summary["realtime"]
    assert set(s) == {
        "factor",
        "strict",
        "steps",
        "late_steps",
        "max_lateness_s",
        "compute_s",
        "compute_fraction_p99",
        "achieved_factor",
        "wall_s",
    }
    assert s["factor"] == factor and s["strict"] is False and summary["stream"] is None
    assert s["steps"] == summary["steps"] == 2000 and 0 <= s["late_steps"] <= s["steps"]
    assert s["wall_s"] >= 1999 * H / factor  # the last step starts no earlier than its time
    c = s["compute_s"]
    assert 0 < c["median"] <= c["p99"] <= c["max"]
    assert s["compute_fraction_p99"] == pytest.approx(c["p99"] / (H / factor))
    assert s["achieved_factor"] <= factor * (1 + 2 / s["steps"])
    assert s["max_lateness_s"] >= 0 and (s["late_steps"] > 0) == (s["max_lateness_s"] > 0)
    assert f"real time ×{factor:g}: 2000 steps, " in err and "compute per step median" in err
    assert "--realtime" not in summary["provenance"]["command"]  # a repeat need not wait
    assert summary["provenance"]["spec"]["realtime"] == factor


# A user's controller (the README's skyhook example) that sleeps sleep_s in every do_step from
# simulated time sleep_from on: too slow for a 1 ms step at the wall clock.
_SLEEP = """        if self.sleep_s > 0 and current_time >= self.sleep_from - 1e-9:
            import time

            time.sleep(self.sleep_s)
"""


_REGISTERS = """        self.sleep_s, self.sleep_from = 0.0, 0.0
        self.register_variable(Real("sleep_s", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, description="sleep per step [s]"))
        self.register_variable(Real("sleep_from", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, description="sleeping from [s]"))
"""


@pytest.fixture(scope="module")
def slow(tmp_path_factory) -> Path:
    """The SSP as a folder with a variant ``Slow``: PID's wiring around the slow controller."""
    source = edited_skyhook("SlowController", _REGISTERS, _SLEEP)
    return controller_variant(
        SSP_DIR / "IwmEv.ssp", tmp_path_factory.mktemp("slow"), "SlowController", "Slow", source
    )


SLOW = ["--variant", "Slow", "--scenario", "const_20", "--set", "controller.sleep_s=0.003"]


def test_a_controller_too_slow_for_the_wall_clock_is_counted_late_and_the_run_goes_on(capsys, slow):
    args = ["run", slow, *SLOW, "--stop-time", "0.2", "--realtime", "--json"]
    code, out, err = _cli(capsys, *args)
    assert code == 0, err
    summary = _one_json(out)
    s = summary["realtime"]
    assert summary["status"] == "ok" and summary["steps"] == s["steps"] == 200
    # every step sleeps 3 ms for 1 ms of the wall clock: each ends after its deadline, the last
    # at least 200 * (3 - 1) ms late
    assert s["late_steps"] == 200 and s["max_lateness_s"] >= 0.4
    assert s["compute_s"]["median"] >= 0.003 and s["achieved_factor"] < 1
    assert "200 steps late: the run fell behind" in err


def test_strict_real_time_fails_the_run_and_keeps_what_was_recorded(capsys, slow, tmp_path):
    out = tmp_path / "out"
    args = ["run", slow, *SLOW, "--set", "controller.sleep_from=0.05", "--stop-time", "0.2"]
    code, stdout, err = _cli(capsys, *args, "--realtime", "--realtime-strict", "--out", out, "--json")
    assert code == 1, err
    summary = _one_json(stdout)
    assert summary["status"] == "failed"
    assert "ms after its deadline" in summary["error"] and "--realtime-strict" in summary["error"]
    assert "simulation failed: real time: macro step" in err
    s = summary["realtime"]
    assert s["strict"] is True and s["late_steps"] == 1 and s["max_lateness_s"] > 0
    # the first sleeping step (t = 0.05 s) cannot end in time: the run stops there at the latest
    assert 1 <= summary["steps"] == s["steps"] <= 51
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["status"] == "failed" and metrics["realtime"] == s
    df = read_recording(out / "recording.parquet")
    assert len(df) == summary["steps"] + 1  # t = 0 and every step up to the late one
    assert df.index[-1] == pytest.approx(summary["steps"] * H)


def _datagrams(got: list[bytes]) -> list[dict]:
    return [json.loads(d.decode("utf-8")) for d in got]


def _check_stream(messages: list[dict], df) -> None:
    assert [m["seq"] for m in messages] == list(range(len(df)))
    assert {(m["format"], m["version"]) for m in messages} == {("iwm-cosim.stream", 1)}
    for m in messages:
        assert m["names"] == list(df.columns)
        assert m["units"] == [df.attrs["units"][c] for c in df.columns]
    assert [m["time"] for m in messages] == list(df.index)
    values = np.array([[np.nan if v is None else v for v in m["values"]] for m in messages])
    np.testing.assert_array_equal(values, df.to_numpy())  # bit for bit (repr round-trips)


def test_a_paced_stream_sends_every_sample_in_order_with_the_recording_s_values(ssp):
    port, got, stop = _receiver()
    url = f"udp://127.0.0.1:{port}"
    try:
        result = simulate(
            ScenarioRun(ssp=ssp, variant="Pid", scenario="const_20", stop_time=0.3, realtime=1.0, stream=url)
        )
    finally:
        stop()
    assert result.status == "ok", result.error
    df = result.recording
    assert len(df) == 301 and len(df.columns) >= 20
    expected = {"url": url, "address": f"127.0.0.1:{port}", "sent": 301, "errors": 0}
    assert result.stream == expected | {"bytes": sum(map(len, got))}
    assert result.summary()["stream"] == result.stream and result.spec.stream == url
    _check_stream(_datagrams(got), df)
    # pacing and streaming change no number: the same recording and metrics as a flat-out run,
    # which is also what the record repeats
    plain = simulate(ScenarioRun(ssp=ssp, variant="Pid", scenario="const_20", stop_time=0.3))
    assert plain.recording.equals(df) and plain.metrics == result.metrics
    again = rerun_spec(result.provenance, ScenarioRun)
    assert (again.realtime, again.realtime_strict, again.stream) == (None, False, None)
    assert result.provenance["spec"]["realtime"] == 1.0
    assert "stream" not in portable(result.provenance)["spec"]


def test_a_stream_with_a_longer_interval_sends_one_datagram_per_interval(capsys, ssp, tmp_path):
    port, got, stop = _receiver()
    url = f"udp://127.0.0.1:{port}"
    out = tmp_path / "out"
    try:
        code, stdout, err = _cli(
            capsys,
            "run",
            ssp,
            *BASE,
            "--stop-time",
            "0.3",
            "--interval",
            "0.01",
            "--stream",
            url,
            "--out",
            out,
        )
    finally:
        stop()
    assert code == 0, err
    df = read_recording(out / "recording.parquet")
    assert len(df) == 300 // 10 + 1
    _check_stream(_datagrams(got), df)
    assert f"streamed 31 datagrams to {url} (127.0.0.1:{port}; 0 send errors)" in err
    assert json.loads((out / "metrics.json").read_text())["realtime"] is None


def test_a_stream_nobody_listens_to_changes_nothing(ssp):
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    spec = ScenarioRun(ssp=ssp, variant="Pid", scenario="const_20", stop_time=1.2)
    plain = simulate(spec)
    streamed = simulate(spec.replace(stream=f"udp://127.0.0.1:{port}"))
    assert plain.status == streamed.status == "ok"
    assert streamed.metrics == plain.metrics and streamed.metrics
    assert streamed.recording.equals(plain.recording)
    s = streamed.stream
    assert s["sent"] + s["errors"] == len(streamed.recording) == 1201
    assert plain.stream is None and plain.realtime is None


@pytest.mark.parametrize(
    "argv, named",
    [
        (["--stream", "http://x:1"], "--stream"),
        (["--stream", "udp://127.0.0.1"], "--stream"),
        (["--stream", "udp://127.0.0.1:99999"], "--stream"),
        (["--stream", "udp://no-such-host.invalid:9"], "--stream"),
        (["--realtime", "0"], "--realtime"),
        (["--realtime", "-1"], "--realtime"),
        (["--realtime", "fast"], "--realtime"),
        (["--realtime-strict"], "--realtime-strict"),
    ],
)
def test_bad_realtime_and_stream_options_are_bad_input(capsys, ssp, argv, named):
    code, out, err = _cli(capsys, "run", ssp, *BASE, "--stop-time", "0.01", *argv, "--json")
    assert code == 2, err
    assert named in err and named in _one_json(out)["error"]
    assert err.count("\n") == 1  # one line


# -- the FMUs' warm-up step in initialization (fmus/slaves/base.py IwmSlave._warm_up) -------------
_STEPS: dict = {}  # slave class -> the times its (patched) step ran at


def _slave_run(cls, warm: bool, steps: int = 60, setup=None):
    """``steps`` steps of slave ``cls`` (no FMI around it) with varying inputs: its Real outputs
    per step, how often ``step`` ran in initialization, and its log. ``setup(slave)`` runs first
    (e.g. sets parameters)."""
    s = cls(instance_name="x")
    s.warm_up = warm
    if setup is not None:
        setup(s)
    calls = _STEPS[cls]
    calls.clear()
    ins = [v for v in s.declared.values() if v.causality == "input" and v.kind == "Real"]
    outs = [v.vr for v in s.declared.values() if v.causality == "output" and v.kind == "Real"]
    s.setup_experiment(0.0, None, None)
    s.enter_initialization_mode()
    s.exit_initialization_mode()
    in_init = len(calls)
    assert s.failure is None, s.failure
    rows = []
    for k in range(steps):
        values = [(v.start or 0.0) + 1e-3 * math.sin(0.3 * k + i) for i, v in enumerate(ins)]
        s.set_real([v.vr for v in ins], values)
        assert s.do_step(k * 1e-3, 1e-3), s.failure
        rows.append(s.get_real(outs))
    return np.array(rows), in_init, list(s.log_queue)


_SETUPS = {
    "qp_solver=0": lambda s: setattr(s, "qp_solver", 0),
    "centralised": lambda s: setattr(s, "centralised", True),
    "unpicklable": lambda s: setattr(s, "lock", threading.Lock()),  # no state: no warm-up
}


@pytest.mark.parametrize(
    "name, setup",
    [(n, None) for n in ("DmpcController", "PidController", "VehicleRoad", "PmsmUef", "DpccDrive")]
    + [("DmpcController", k) for k in _SETUPS],
)
def test_the_warm_up_step_in_initialization_is_undone_bit_for_bit(name, setup, monkeypatch):
    import importlib

    module = {"DmpcController": "dmpc_controller", "PidController": "pid_controller",
              "VehicleRoad": "vehicle_road", "PmsmUef": "pmsm_uef",
              "DpccDrive": "dpcc_drive"}[name]  # fmt: skip
    cls = getattr(importlib.import_module(f"fmus.slaves.{module}"), name)
    step, calls = cls.step, _STEPS.setdefault(cls, [])

    def counted(self, t, h):
        calls.append(t)
        return step(self, t, h)

    monkeypatch.setattr(cls, "step", counted)
    warm, warm_calls, warm_log = _slave_run(cls, True, setup=_SETUPS.get(setup))
    cold, cold_calls, cold_log = _slave_run(cls, False, setup=_SETUPS.get(setup))
    # the warm-up ran once, in initialization; not where the state cannot be taken, silently
    assert (warm_calls, cold_calls) == (0 if setup == "unpicklable" else 1, 0)
    assert np.array_equal(warm, cold) and np.any(warm != warm[0])  # the same outputs, bit for bit
    assert [m.msg for m in warm_log] == [m.msg for m in cold_log]  # its messages dropped


# -- what the README shows -------------------------------------------------------------------------
README = (ROOT / "README.md").read_text()


def test_the_readme_s_summary_line_is_the_one_a_paced_run_prints():
    line = next(x for x in README.splitlines() if x.startswith("iwm-cosim run: real time ×"))
    pattern = (
        r"real time ×(\S+): (\d+) steps, (\d+) (?:late|steps? late: the run fell behind) \(max lateness "
        r"(\S+) ms\), compute per step median "
        r"(\S+) ms, p99 (\S+) ms, max (\S+) ms \(p99 (\d+) % of the step\), achieved ×(\S+)$"
    )
    factor, steps, late, lateness, med, p99, mx, frac, achieved = map(
        float, re.search(pattern, line).groups()
    )
    stats = {
        "factor": factor, "steps": int(steps), "late_steps": int(late), "max_lateness_s": lateness / 1e3,
        "compute_s": {"median": med / 1e3, "p99": p99 / 1e3, "max": mx / 1e3},
        "compute_fraction_p99": frac / 100, "achieved_factor": achieved,
    }  # fmt: skip
    assert "iwm-cosim run: " + realtime.summary_line(stats) == line
    assert frac == pytest.approx(100 * p99 / (1e3 * H / factor), abs=0.5)  # consistent in itself


def _udp_bound(port: int) -> bool:
    """A UDP socket of this machine is bound to 127.0.0.1:``port`` (Linux's /proc/net/udp: the
    FMUs are linux64, so every test of a run runs on Linux)."""
    rows = Path("/proc/net/udp").read_text().splitlines()[1:]
    return any(r.split()[1] == f"0100007F:{port:04X}" for r in rows)


def test_the_readme_s_stream_receiver_follows_a_run(ssp, tmp_path):
    code = README.split("<!-- stream-receiver -->\n```python\n", 1)[1].split(
        "```\n<!-- /stream-receiver -->"
    )[0]
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    assert code.count("5005") == 2
    script = tmp_path / "receiver.py"
    script.write_text(code.replace("5005", str(port)))
    receiver = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 60.0  # the receiver's socket is bound before the run sends
        while not _udp_bound(port) and time.monotonic() < deadline and receiver.poll() is None:
            time.sleep(0.05)
        run = subprocess.run(
            [sys.executable, "-m", "orchestrator.cli", "run", ssp, *BASE, "--stop-time", "0.05",
             "--stream", f"udp://127.0.0.1:{port}", "--out", str(tmp_path / "out")],
            cwd=ROOT, capture_output=True, text=True, timeout=300,
        )  # fmt: skip
        out, _ = receiver.communicate(timeout=60)
    finally:
        receiver.kill()
    assert run.returncode == 0, run.stderr
    df = read_recording(tmp_path / "out" / "recording.parquet")
    lines = [x.split() for x in out.splitlines()]
    assert [int(x[0]) for x in lines] == list(range(len(df))) == list(range(51))
    assert [float(x[1]) for x in lines] == list(df.index)
    assert [float(x[2]) for x in lines] == list(df["vehicle.az"])


def test_a_name_with_an_ipv4_and_an_ipv6_address_streams_to_the_ipv4_one(monkeypatch):
    def both(host, port, type=0):  # ::1 first, as a dual-stack resolver answers for localhost
        return [
            (socket.AF_INET6, socket.SOCK_DGRAM, 17, "", ("::1", port, 0, 0)),
            (socket.AF_INET, socket.SOCK_DGRAM, 17, "", ("127.0.0.1", port)),
        ]

    monkeypatch.setattr(socket, "getaddrinfo", both)
    with UdpStream("udp://localhost:9") as stream:
        assert stream.stats()["address"] == "127.0.0.1:9"
