"""A user's failing controller never crashes a run, and a signal at any moment keeps what was
recorded (issue 24): each case through the command line, as a user meets it, asserting the exit
code, the message, the files kept and an empty TMPDIR after."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest
from conftest import SSP_DIR
from fixtures import sspkit as kit
from fixtures.user_controller import controller_variant, edited_skyhook
from test_hostile_inputs import _ssd

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent

# The README's skyhook example with a failure switch: fail_mode 1 raises, 2 runs out of memory,
# 3 blocks (sleeps) in do_step from fail_at on.
_SWITCH = """        if current_time >= self.fail_at - 1e-9 and self.fail_mode:
            if self.fail_mode == 1:
                raise RuntimeError("the user's controller gave up")
            if self.fail_mode == 2:
                raise MemoryError("the user's controller ran out of memory")
            import time

            time.sleep(600)
"""


_REGISTERS = """        self.fail_mode, self.fail_at = 0, 0.0
        self.register_variable(Integer("fail_mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed, description="failure switch"))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed, description="failure time [s]"))
"""


@pytest.fixture(scope="module")
def failing(tmp_path_factory) -> Path:
    """The SSP as a folder with a variant ``Failing``: PID's wiring around the failing controller."""
    source = edited_skyhook("FailingController", _REGISTERS, _SWITCH, integer=True)
    return controller_variant(
        SSP_DIR / "IwmEv.ssp", tmp_path_factory.mktemp("failing"), "FailingController", "Failing", source
    )


def _start(args: list, tmp: Path, **env) -> subprocess.Popen:
    tmp.mkdir(parents=True, exist_ok=True)
    return subprocess.Popen(
        [sys.executable, "-m", "orchestrator.cli", *map(str, args)],
        cwd=ROOT,
        env=dict(os.environ, TMPDIR=str(tmp), **env),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(proc: subprocess.Popen, err: str = "", timeout: float = 300) -> tuple[int, str, str]:
    try:
        out, rest = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
    return proc.returncode, out, err + rest


def _cli(args: list, tmp: Path, **env) -> tuple[int, str, str]:
    return _finish(_start(args, tmp, **env))


def _signal_at(
    proc: subprocess.Popen, marker: str, sig: int, *, delay: float = 0.0, again: float | None = None
):
    """Read stderr until a line containing ``marker``, send ``sig`` (``delay`` s later; once more
    ``again`` s after that); returns the stderr read so far."""
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if marker in line:
            time.sleep(delay)
            proc.send_signal(sig)
            if again is not None:
                time.sleep(again)
                proc.send_signal(sig)
            return "".join(seen)
    raise AssertionError(f"no line with {marker!r} on stderr: {''.join(seen)}")


def _assert_clean(tmp: Path) -> None:
    left = sorted(p.name for p in tmp.iterdir())
    assert not left, f"left in TMPDIR: {left}"


def _recorded(out: Path) -> tuple[dict, int]:
    import pandas as pd

    metrics = json.loads((out / "metrics.json").read_text())
    rows = len(pd.read_parquet(out / "recording.parquet"))
    assert len(pd.read_csv(out / "recording.csv")) == rows
    return metrics, rows


# -- row 1: a failing user FMU ends the run as a failed simulation ------------------------------------
@pytest.mark.parametrize(
    "mode, message",
    [
        (1, 'RuntimeError("the user\'s controller gave up")'),
        (2, "MemoryError(\"the user's controller ran out"),
    ],
)
def test_a_raising_plain_pythonfmu_controller_is_a_failed_simulation(failing, tmp_path, mode, message):
    out = tmp_path / "out"
    args = ["run", failing, "--variant", "Failing", "--scenario", "const_20", "--stop-time", "0.3"]
    args += ["--set", f"controller.fail_mode={mode}", "--set", "controller.fail_at=0.2"]
    code, stdout, err = _cli([*args, "--out", out, "--json"], tmp_path / "tmp")
    assert code == 1, err
    assert "Segmentation fault" not in err and "Traceback" not in err
    summary = json.loads(stdout)
    assert summary["status"] == "failed" and message in summary["error"], summary
    assert "controller (FailingController): fmi2DoStep returned fatal at t=0.2 s" in summary["error"]
    assert "simulation failed: controller (FailingController): fmi2DoStep returned fatal" in err
    metrics, rows = _recorded(out)
    assert metrics["status"] == "failed" and metrics["steps"] == 200
    assert rows == 201  # t = 0 and every step up to the failure
    _assert_clean(tmp_path / "tmp")


def _start_blocking(failing: Path, tmp_path: Path) -> tuple[subprocess.Popen, Path]:
    """A 2 s run whose controller blocks in do_step from t = 1.4 s, and its --out folder."""
    out = tmp_path / "out"
    args = ["run", failing, "--variant", "Failing", "--scenario", "const_20", "--stop-time", "2"]
    args += ["--set", "controller.fail_mode=3", "--set", "controller.fail_at=1.4", "--out", out]
    return _start(args, tmp_path / "tmp"), out


def test_sigterm_while_a_user_do_step_blocks_stops_the_run_within_the_grace(failing, tmp_path):
    from orchestrator.core.interrupts import GRACE_S

    proc, out = _start_blocking(failing, tmp_path)
    # the progress line of step 1400, then the FMU's do_step at t=1.4 s blocks: a second later
    err = _signal_at(proc, "70 %", signal.SIGTERM, delay=1.0)
    start = time.monotonic()
    code, _, err = _finish(proc, err, timeout=120)
    assert code == 130, err
    assert time.monotonic() - start < GRACE_S + 60  # the grace, plus writing, not the FMU's 600 s sleep
    assert f"no macro step ended within {GRACE_S:g} s: stopping at once" in err
    assert "Segmentation fault" not in err and "Traceback" not in err
    metrics, rows = _recorded(out)
    assert metrics["status"] == "interrupted" and rows == 1401


def test_recording_a_variable_the_user_fmu_lacks_is_bad_input(failing, tmp_path):
    args = ["run", failing, "--variant", "Failing", "--stop-time", "0.01", "--record", "controller.nothing"]
    code, _, err = _cli(args, tmp_path / "tmp")
    assert code == 2 and "signal 'controller.nothing': FailingController has no variable 'nothing'" in err
    _assert_clean(tmp_path / "tmp")


# -- rows 2-4: a signal at any phase of a run ------------------------------------------------------------
PHASES = {  # marker on stderr -> (delay after it in s, whether the run had finished)
    "start-up": ("starting 10 FMU instances", 0.2, False),
    "instantiating": ("starting 10 FMU instances", 0.9, False),
    "stepping": ("20 %", 0.0, False),
    "after the last step": ("100 %", 0.0, True),
    "writing": ("writing the results to", 0.0, True),
}


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("phase", list(PHASES))
def test_a_signal_at_any_phase_exits_130_and_writes_what_was_recorded(ssp, tmp_path, phase, sig):
    marker, delay, finished = PHASES[phase]
    out = tmp_path / "out"
    args = ["run", ssp, "--scenario", "const_20", "--stop-time", "2.5", "--out", out, "--json"]
    proc = _start(args, tmp_path / "tmp")
    err = _signal_at(proc, marker, sig, delay=delay)
    code, stdout, err = _finish(proc, err)
    assert code == 130, err
    assert "Segmentation fault" not in err and "Traceback" not in err and "Exception ignored" not in err
    name = signal.Signals(sig).name
    assert f"{name} received" in err
    metrics, rows = _recorded(out)
    assert json.loads(stdout)["status"] == metrics["status"]
    if finished:  # complete results, and the exit code says a signal came
        assert metrics["status"] == "ok" and rows == 2501
        assert f"{name} received after the work was done: its results are whole" in err
    else:
        steps = metrics["steps"]
        # (start-up's signals land within about a second of the start line: in instantiation,
        # initialization or, on a fast machine, the first steps -- clean in each)
        assert metrics["status"] == "interrupted" and steps < 2500 and (steps > 0 or phase != "stepping")
        # t = 0 and every step taken; before initialization ended nothing, after it t = 0
        assert rows == steps + 1 if steps else rows in (0, 1)
        assert "interrupted at t=" in err
    _assert_clean(tmp_path / "tmp")


@pytest.mark.slow
def test_sigint_while_the_kernels_compile_is_not_swallowed(ssp, tmp_path):
    """With an empty cache the FMUs compile their numba kernels at instantiation (seconds): a
    Ctrl-C there used to be raised inside llvmlite's __del__, swallowed, and the run went on."""
    out = tmp_path / "out"
    args = ["run", ssp, "--scenario", "const_20", "--stop-time", "1.2", "--out", out]
    proc = _start(args, tmp_path / "tmp", IWM_COSIM_CACHE_DIR=str(tmp_path / "cache"))
    err = _signal_at(proc, "starting 10 FMU instances", signal.SIGINT, delay=1.0)
    code, _, err = _finish(proc, err)
    assert code == 130, err
    assert "Exception ignored" not in err and "Traceback" not in err
    metrics, _ = _recorded(out)
    assert metrics["status"] == "interrupted"
    _assert_clean(tmp_path / "tmp")


def test_a_second_signal_stops_at_once_and_says_so(failing, tmp_path):
    proc, out = _start_blocking(failing, tmp_path)
    err = _signal_at(proc, "70 %", signal.SIGINT, delay=1.0, again=0.5)
    code, _, err = _finish(proc, err, timeout=120)
    assert code == 130 and "second interrupt: stopping at once" in err, err
    assert "no macro step ended" not in err
    metrics, rows = _recorded(out)
    assert metrics["status"] == "interrupted" and rows == 1401
    _assert_clean(tmp_path / "tmp")


def test_progress_names_the_phases(ssp, tmp_path):
    out = tmp_path / "out"
    code, _, err = _cli(
        ["run", ssp, "--scenario", "const_20", "--stop-time", "1", "--out", out], tmp_path / "t"
    )
    assert code == 0, err
    lines = [ln for ln in err.splitlines() if ln.startswith("run: ")]
    assert lines[0] == "run: starting 10 FMU instances" and lines[-1] == f"run: writing the results to {out}"
    assert re.match(r"run: 100 %  t=1 s  1000/1000 steps", lines[-2]), lines


# -- row 10: steps that would run until killed are bad input, before anything runs ---------------------
@pytest.mark.parametrize(
    "option, message",
    [
        (
            ["--reference-step", "1e-300"],
            "--reference-step 1e-300 s: 1.5e+300 steps over the 1.5 s run, more than 1e+09",
        ),
        (["--steps", "1e-300"], "--steps 1e-300 s: 1.5e+300 steps over the 1.5 s run, more than 1e+09"),
        (
            ["--reference-step", "3e-4"],
            "--reference-step 0.0003 s does not divide the recording interval 0.001 s",
        ),
        (["--steps", "1e-3,7e-4"], "--steps 0.0007 s does not divide the recording interval 0.001 s"),
    ],
)
def test_convergence_steps_that_cannot_end_well_are_bad_input(ssp, tmp_path, option, message):
    args = ["convergence", ssp, "--scenario", "const_20", "--stop-time", "1.5", *option]
    code, _, err = _cli(args, tmp_path / "tmp")
    assert code == 2 and message in err, err
    assert "reference:" not in err  # refused before the reference ran
    _assert_clean(tmp_path / "tmp")


# -- rows 17-18: run holds FMUs to what validate checks --------------------------------------------------
@pytest.fixture(scope="module")
def fixture_fmus(tmp_path_factory) -> dict[str, Path]:
    return kit.build_all(tmp_path_factory.mktemp("fixture_fmus"))


def _system(tmp_path: Path, fmus: dict[str, Path], edit=None, ssd: bytes | None = None) -> tuple[Path, Path]:
    """The probe -> gain system, its ToyGain's model description changed by ``edit``: the
    folder and that ToyGain.fmu."""
    if edit is not None:
        fmus = dict(fmus, ToyGain=_edited_fmu(fmus["ToyGain"], tmp_path / "ToyGain.fmu", edit))
    folder = kit.make_ssp(tmp_path / "sys", fmus, {"SystemStructure": ssd or _ssd()})
    return folder, fmus["ToyGain"]


def _edited_fmu(source: Path, dest: Path, edit) -> Path:
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                text = data.decode()
                changed = edit(text)
                assert changed != text
                data = changed.encode()
            zout.writestr(info, data)
    return dest


_EXTRA_OUTPUT = (
    "\t</ModelVariables>",
    '\t\t<ScalarVariable name="z" valueReference="9" causality="output" variability="continuous" '
    'initial="calculated">\n\t\t\t<Real unit="m"/>\n\t\t</ScalarVariable>\n\t</ModelVariables>',
)
LIES = {
    "an output not in ModelStructure": (
        lambda md: md.replace(*_EXTRA_OUTPUT),
        'ModelStructure/Outputs must have exactly one entry for each variable with causality="output"',
    ),
    "an output with an input's valueReference": (
        lambda md: md.replace('name="y" valueReference="3"', 'name="y" valueReference="2"'),
        "input 'u' shares Real valueReference 2 with 'y' (output): setting the input would set them too",
    ),
}


@pytest.mark.parametrize("lie", list(LIES))
def test_a_lying_model_description_is_refused_by_run_as_by_validate(tmp_path, fixture_fmus, lie):
    edit, message = LIES[lie]
    folder, toygain = _system(tmp_path, fixture_fmus, edit)
    for command in (["validate", folder], ["validate", toygain], ["run", folder]):
        code, _, err = _cli(command, tmp_path / "tmp")
        assert code == 2, (command, err)
        assert message in err and "ToyGain.fmu" in err, (command, err)
    _assert_clean(tmp_path / "tmp")


def test_an_ssd_that_redefines_a_unit_of_its_fmus_is_refused_by_name(tmp_path, fixture_fmus):
    ssd = (
        _ssd()
        .decode()
        .replace(
            '<ssc:Unit name="m">\n      <ssc:BaseUnit m="1"', '<ssc:Unit name="m">\n      <ssc:BaseUnit s="1"'
        )
    )
    assert 'name="m">\n      <ssc:BaseUnit s="1"' in ssd
    folder, _ = _system(tmp_path, fixture_fmus, ssd=ssd.encode())
    for command in ("validate", "run"):
        code, _, err = _cli([command, folder], tmp_path / "tmp")
        assert code == 2, err
        assert "unit 'm' is s in the SSD's Units but m in " in err, err
        assert "one name, two units" in err
    _assert_clean(tmp_path / "tmp")


# -- row 8: a sweep's worker runs point after point in bounded memory ------------------------------------
_MAPS = """
import sys
from orchestrator import run
from orchestrator.core.slave import share_extractions
if sys.argv[2] == "shared":
    share_extractions(sys.argv[3])
counts = []
for _ in range(8):
    assert run(sys.argv[1], stop_time=0.01).status == "ok"
    counts.append(sum(1 for _ in open("/proc/self/maps")))
print(counts)
"""


@pytest.mark.skipif(
    not Path("/proc/self/maps").exists(),
    reason="counts the process's mapped files in /proc/self/maps, which only Linux has "
    "(the FMUs' binaries are linux64 anyway)",
)
def test_shared_extractions_load_each_fmu_binary_once_per_process(tmp_path, fixture_fmus):
    """Without sharing, every run maps its FMUs' binaries anew (pythonfmu's are never unloaded);
    a sweep's workers share one extraction per FMU, so their mappings stop growing."""
    folder, _ = _system(tmp_path, fixture_fmus)
    counts = {}
    for mode in ("shared", "apart"):
        proc = subprocess.run(
            [sys.executable, "-c", _MAPS, str(folder), mode, str(tmp_path / "shared")],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=300,
            env=dict(os.environ, TMPDIR=str(tmp_path)),
        )
        assert proc.returncode == 0, proc.stderr
        counts[mode] = json.loads(proc.stdout)
    assert counts["shared"][-1] - counts["shared"][1] <= 2, counts  # after the first run, (almost) nothing
    assert counts["apart"][-1] - counts["apart"][1] >= 6, counts  # what sharing prevents
    assert len(list((tmp_path / "shared").iterdir())) == 2  # one extraction per FMU (Probe, ToyGain)


# -- row 1: after a failure, only the FMI calls the standard allows ---------------------------------------
class _Recorder:
    """Stands in for fmpy's FMU2Slave: records the calls Slave.free makes."""

    def __init__(self, calls: list, name: str):
        self.calls, self.name = calls, name

    def terminate(self):
        self.calls.append((self.name, "fmi2Terminate"))

    def freeInstance(self):
        self.calls.append((self.name, "fmi2FreeInstance"))


@pytest.mark.parametrize(
    "status, expected",
    [
        (
            0,
            [
                ("a", "fmi2Terminate"),
                ("a", "fmi2FreeInstance"),
                ("b", "fmi2Terminate"),
                ("b", "fmi2FreeInstance"),
            ],
        ),
        (
            2,
            [
                ("a", "fmi2Terminate"),
                ("a", "fmi2FreeInstance"),
                ("b", "fmi2Terminate"),
                ("b", "fmi2FreeInstance"),
            ],
        ),
        (3, [("a", "fmi2FreeInstance"), ("b", "fmi2Terminate"), ("b", "fmi2FreeInstance")]),
        (4, []),  # fatal: no call on any instance of that FMU
    ],
    ids=["ok", "discard", "error", "fatal"],
)
def test_free_after_a_failure_makes_only_the_calls_fmi_allows(status, expected):
    from fmpy.fmi1 import FMICallException

    from orchestrator.core.slave import Slave

    class File:  # the FmuFile both instances share
        model_name, fatal = "Toy", False

    calls: list = []
    a, b = Slave("a", File()), Slave("b", File.__new__(File))
    b.fmu_file = a.fmu_file
    for s in (a, b):
        s.fmu, s.instantiated, s.initialized = _Recorder(calls, s.name), True, True
    if status:
        a._fail(FMICallException("fmi2DoStep", status), "fmi2DoStep", 0.1)
    a.free()
    b.free()
    a.free()  # twice: nothing more
    assert calls == expected
    assert a.freed and b.freed


def test_the_limits_the_docs_state_are_the_codes():
    """README and docs/design.md state the limits in words; the tests above exercise the constants."""
    from orchestrator.core.archive import DEFAULT_LIMITS
    from orchestrator.core.execution import Execution
    from orchestrator.core.files import MAX_TEXT_BYTES
    from orchestrator.core.interrupts import GRACE_S
    from orchestrator.core.sweep import MAX_RUNS

    readme = (ROOT / "README.md").read_text()
    design = " ".join((ROOT / "docs/design.md").read_text().split())
    assert (MAX_RUNS, GRACE_S, Execution.MAX_STEPS) == (100_000, 5.0, 10**9)
    assert (DEFAULT_LIMITS.max_total_bytes, DEFAULT_LIMITS.max_member_bytes) == (2**30, 256 * 2**20)
    assert DEFAULT_LIMITS.max_xml_bytes == MAX_TEXT_BYTES == 16 * 2**20
    runs = f"A sweep runs at most {MAX_RUNS:,} runs".replace(",", " ")
    assert runs in readme and runs in design
    assert (
        f"is stopped {GRACE_S:g} s later" in readme and f"no step end answers within {GRACE_S:g} s" in design
    )
    gib, mib = DEFAULT_LIMITS.max_total_bytes // 2**30, DEFAULT_LIMITS.max_member_bytes // 2**20
    assert f"an archive above {gib} GiB" in readme
    text_mib = MAX_TEXT_BYTES // 2**20
    sizes = (
        f"an archive is at most {gib} GiB, a member {mib} MiB, an XML document or a sweep spec {text_mib} MiB"
    )
    assert sizes in design
    assert f"more than 10{'⁰¹²³⁴⁵⁶⁷⁸⁹'[round(math.log10(Execution.MAX_STEPS))]} steps" in design


# -- the checks accept what FMI allows ------------------------------------------------------------------
ALLOWED = {
    "an input aliased with a local (a Modelica export's gain.u)": lambda md: md.replace(
        "\t</ModelVariables>",
        '\t\t<ScalarVariable name="gain_u" valueReference="2" causality="local" variability="continuous">'
        '\n\t\t\t<Real unit="m"/>\n\t\t</ScalarVariable>\n\t</ModelVariables>',
    ),
    "a unit without a BaseUnit (no relation to SI given)": lambda md: md.replace(
        '<Unit name="m">\n\t\t\t<BaseUnit m="1"/>\n\t\t</Unit>', '<Unit name="m"/>'
    ),
}


@pytest.mark.parametrize("case", list(ALLOWED))
def test_what_fmi_allows_still_runs(tmp_path, fixture_fmus, case):
    folder, _ = _system(tmp_path, fixture_fmus, ALLOWED[case])
    for command in (["validate", folder], ["run", folder]):
        code, _, err = _cli(command, tmp_path / "tmp")
        assert code == 0, (command, err)
    _assert_clean(tmp_path / "tmp")


def test_validate_lists_every_problem_of_every_fmu_in_an_ssp(tmp_path, fixture_fmus):
    def both(md: str) -> str:
        return LIES["an output with an input's valueReference"][0](
            LIES["an output not in ModelStructure"][0](md)
        )

    folder, _ = _system(tmp_path, fixture_fmus, both)
    code, stdout, err = _cli(["validate", folder, "--json"], tmp_path / "tmp")
    assert code == 2, err
    errors = json.loads(stdout)["results"][0]["errors"]
    assert any(LIES["an output not in ModelStructure"][1] in e for e in errors), errors
    assert any(LIES["an output with an input's valueReference"][1] in e for e in errors), errors
    assert not any("more: iwm-cosim validate lists them" in e for e in errors)


# -- an isolated run, Ctrl-C in its terminal: the child gets one interrupt, from its parent ---------------
_ISOLATED = """
import sys
from orchestrator import run
from orchestrator.core.errors import RunInterrupted

def progress(k, n, t):
    if k >= 200:
        print("stepping", flush=True)

try:
    r = run(sys.argv[1], variant="Pid", scenario="const_20", stop_time=3.0, isolated=True, progress=progress)
    print("finished", r.status)
except RunInterrupted as exc:
    print("interrupted", exc.result.status, exc.result.steps, len(exc.result.recording), flush=True)
"""


@pytest.mark.slow
def test_ctrl_c_to_the_terminal_group_of_an_isolated_run_returns_the_partial_result(ssp, tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-c", _ISOLATED, str(ssp)],
        cwd=ROOT,
        env=dict(os.environ, TMPDIR=str(tmp_path)),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's job
    )
    try:
        for line in proc.stdout:
            if line.startswith("stepping"):
                os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
                break
        out, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    assert "Traceback" not in err and "second interrupt" not in err, err
    kind, status, steps, rows = out.split()[-4:]
    assert kind == "interrupted" and status == "interrupted" and 200 <= int(steps) < 3000
    assert int(rows) == int(steps) + 1
    _assert_clean(tmp_path)
