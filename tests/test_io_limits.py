"""What the tool reads and writes, under hostile conditions (the probe's rows 5, 11-14, 19): a
device or a FIFO given as an input is refused by name before it is opened; a full, closed or
broken stdout ends the command in one line; paths that are not UTF-8 are refused before the run;
every output file is whole or absent; matplotlib leaves nothing in TMPDIR.

Each command runs in a child process (a hang fails on the timeout instead of hanging the suite)
whose TMPDIR is a fresh folder, checked empty afterwards."""

from __future__ import annotations

import errno
import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path
from types import SimpleNamespace

import pytest
from fixtures import sspkit as kit

from orchestrator.core.errors import SspError, UserError
from orchestrator.core.ssp.read import Limits, SspArchive

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT = 120  # s: every command here ends in seconds, or it hangs
ENOSPC = os.strerror(errno.ENOSPC)  # "No space left on device"


@pytest.fixture
def folder(tmp_path, fmus):
    return kit.make_ssp(tmp_path / "sys", fmus, {"SystemStructure": kit.probe_gain_ssd("IoLimits")})


@pytest.fixture
def tmpdir_(tmp_path):
    """A fresh TMPDIR for the child."""
    path = tmp_path / "tmpdir"
    path.mkdir()
    return path


def _env(tmpdir: Path | str, **changes) -> dict:
    env = dict(os.environ, TMPDIR=str(tmpdir))
    for k, v in changes.items():
        if v is None:
            env.pop(k, None)
        else:
            env[k] = str(v)
    return env


def _cli(*args, tmpdir, env=None, **kwargs) -> subprocess.CompletedProcess:
    """``iwm-cosim args`` in a child process (stdout and stderr captured unless given)."""
    kwargs.setdefault("stdout", subprocess.PIPE)
    kwargs.setdefault("stderr", subprocess.PIPE)
    return subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", *args],
        env=env or _env(tmpdir),
        timeout=TIMEOUT,
        cwd=ROOT,
        **kwargs,
    )


def _err(proc) -> str:
    return proc.stderr.decode("utf-8", "replace")


def _clean(err: str) -> None:
    """No traceback, no internal error, nothing printed at the interpreter's exit."""
    assert "Traceback" not in err and "internal error" not in err and "Exception ignored" not in err, err


# -- row 5: a device or a FIFO as an input ---------------------------------------------------------
@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "pipe.ssp"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize(
    ("command", "source"),
    [(c, s) for c in ("run", "validate", "scenarios") for s in ("/dev/zero", "fifo")]
    + [(c, "IWM_COSIM_SSP=/dev/zero") for c in ("run", "scenarios")],  # validate has no default
)
def test_a_device_or_a_fifo_as_the_ssp_is_refused_by_name_before_it_is_read(tmpdir_, fifo, command, source):
    env = _env(tmpdir_)
    if source.startswith("IWM_COSIM_SSP="):
        env["IWM_COSIM_SSP"], args, named = "/dev/zero", [command], "/dev/zero"
    else:
        named = "/dev/zero" if source == "/dev/zero" else str(fifo)
        args = [command, named]
    proc = _cli(*args, tmpdir=tmpdir_, env=env)  # was: 23.8 GB read from /dev/zero, a FIFO blocked
    err = _err(proc)
    assert proc.returncode == 2, err
    kind = "a character device" if named == "/dev/zero" else "a FIFO (named pipe)"
    assert f"{named}: {kind}, not a regular file" in err
    _clean(err)
    assert list(tmpdir_.iterdir()) == []


@pytest.mark.parametrize("command", ["run", "validate"])
def test_a_fifo_ssd_in_a_folder_ssp_is_refused_without_blocking(tmpdir_, folder, command):
    ssd = folder / "SystemStructure.ssd"
    ssd.unlink()
    os.mkfifo(ssd)
    proc = _cli(command, str(folder), tmpdir=tmpdir_)
    err = _err(proc)
    assert proc.returncode == 2, err
    assert f"{ssd}: a FIFO (named pipe), not a regular file" in err
    _clean(err)
    assert list(tmpdir_.iterdir()) == []


def test_a_fifo_fmu_is_refused_by_validate_and_inside_a_folder_ssp(tmp_path, folder):
    from orchestrator.core.validate import validate

    fmu = tmp_path / "x.fmu"
    os.mkfifo(fmu)
    report = validate(fmu)
    assert report.errors == [f"{fmu}: a FIFO (named pipe), not a regular file"]
    member = folder / "resources" / "ToyGain.fmu"
    member.unlink()
    os.mkfifo(member)
    with SspArchive(folder) as archive:
        with pytest.raises(SspError, match=r"ToyGain\.fmu: a FIFO \(named pipe\), not a regular file"):
            archive.file("resources/ToyGain.fmu", tmp_path)
        with pytest.raises(SspError, match=r"ToyGain\.fmu: a FIFO \(named pipe\), not a regular file"):
            archive.read("resources/ToyGain.fmu")


def test_an_archive_larger_than_its_limit_is_refused_before_it_is_opened(tmp_path):
    path = tmp_path / "big.ssp"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("SystemStructure.ssd", b" " * 4000)
    size = path.stat().st_size
    with pytest.raises(SspError, match=rf"big\.ssp: {size} bytes, more than the 1000 allowed"):
        SspArchive(path, limits=Limits(max_total_bytes=1000))


def test_pack_and_read_recording_refuse_a_fifo(tmp_path):
    from orchestrator.core.observer import read_recording
    from orchestrator.core.pack import pack

    sources = tmp_path / "sources"
    sources.mkdir()
    os.mkfifo(sources / "SystemStructure.ssd")
    with pytest.raises(UserError, match=r"SystemStructure\.ssd: a FIFO \(named pipe\), not a regular file"):
        pack(tmp_path / "fmus", tmp_path / "out", sources=sources, name="IwmEv.ssp")
    assert not (tmp_path / "out").exists()
    (tmp_path / "rec.csv").write_text("time,a\n0.0,1.0\n")
    os.mkfifo(tmp_path / "rec.units.json")
    with pytest.raises(UserError, match=r"rec\.units\.json: a FIFO \(named pipe\), not a regular file"):
        read_recording(tmp_path / "rec.csv")


# -- row 11: stdout full, closed or a closed pipe --------------------------------------------------
def _run_args(folder: Path, out: Path) -> list[str]:
    return ["run", str(folder), "--record", "g.y", "--out", str(out), "--json"]


def _kept(out: Path) -> None:
    """What --out holds after stdout failed: the whole run, metrics.json last."""
    assert json.loads((out / "metrics.json").read_text())["status"] == "ok"
    assert (out / "recording.csv").is_file() and (out / "traces.png").is_file()


@pytest.mark.skipif(
    not os.path.exists("/dev/full"),
    reason="a full stdout needs /dev/full, a Linux device every write to fails with ENOSPC "
    "(the closed-stdout test below covers a failing stdout on any system)",
)
@pytest.mark.parametrize("command", ["run", "scenarios", "scenarios --json"])
def test_a_full_stdout_is_one_line_on_stderr_and_exit_1(tmp_path, tmpdir_, folder, command):
    out = tmp_path / "out"
    args = _run_args(folder, out) if command == "run" else [*command.split(), str(folder)]
    with open("/dev/full", "w") as full:
        proc = _cli(*args, tmpdir=tmpdir_, stdout=full)
    err = _err(proc)
    assert proc.returncode == 1, err  # was: "internal error" and two tracebacks
    assert f"iwm-cosim: error: cannot write to stdout: {ENOSPC}" in err
    _clean(err)
    if command == "run":
        _kept(out)
    assert list(tmpdir_.iterdir()) == []


@pytest.mark.parametrize("command", ["run", "scenarios"])
def test_a_closed_stdout_is_one_line_on_stderr_and_exit_1(tmp_path, tmpdir_, folder, command):
    out = tmp_path / "out"
    args = _run_args(folder, out) if command == "run" else [command, str(folder)]
    # `iwm-cosim ... >&-`: the child starts with file descriptor 1 closed
    script = 'exec "$@" >&-'
    proc = subprocess.run(
        ["sh", "-c", script, "sh", sys.executable, "-m", "orchestrator.cli", *args],
        env=_env(tmpdir_),
        stderr=subprocess.PIPE,
        timeout=TIMEOUT,
        cwd=ROOT,
    )
    err = _err(proc)
    assert proc.returncode == 1, err
    assert "iwm-cosim: error: cannot write to stdout: it is closed" in err
    _clean(err)
    if command == "run":
        _kept(out)
    assert list(tmpdir_.iterdir()) == []


def test_a_closed_pipe_on_stdout_is_one_line_on_stderr_and_exit_1(tmpdir_, folder):
    read_end, write_end = os.pipe()
    os.close(read_end)  # the reader is gone before the child writes: EPIPE
    try:
        proc = _cli("scenarios", "--json", str(folder), tmpdir=tmpdir_, stdout=write_end)
    finally:
        os.close(write_end)
    err = _err(proc)
    assert proc.returncode == 1, err
    assert f"iwm-cosim: error: cannot write to stdout: {os.strerror(errno.EPIPE)}" in err
    _clean(err)


# -- rows 12 and 13: paths that are not UTF-8 ------------------------------------------------------
@pytest.mark.parametrize("command", ["run", "export", "container"])
def test_an_out_path_that_is_not_utf8_is_refused_before_the_run(tmp_path, tmpdir_, folder, command):
    raw = (
        os.fsencode(tmp_path)
        + {"run": b"/out\xff", "export": b"/x\xff.ssp", "container": b"/x\xff.fmu"}[command]
    )
    proc = _cli(command, str(folder), "--out", os.fsdecode(raw), tmpdir=tmpdir_)
    err = _err(proc)
    assert proc.returncode == 2, err  # was: the run, then "internal error UnicodeEncodeError"
    assert f"--out {raw!r}: the path is not valid UTF-8" in err
    assert "starting" not in err  # nothing ran
    _clean(err)
    assert not os.path.lexists(raw)
    assert list(tmpdir_.iterdir()) == []


def test_a_tmpdir_that_is_not_utf8_is_named_before_any_fmu_is_extracted(tmp_path, ssp):
    raw = os.fsencode(tmp_path) + b"/tmp\xff"
    os.mkdir(raw)
    proc = _cli("run", str(ssp), "--stop-time", "0.01", tmpdir=os.fsdecode(raw))
    err = _err(proc)
    assert proc.returncode == 2, err
    assert f"TMPDIR {raw!r}: not valid UTF-8" in err and "set TMPDIR to another folder" in err
    assert "VehicleRoad" not in err and "modelDescription" not in err  # was: blamed on the FMU
    _clean(err)
    assert os.listdir(raw) == []


# -- row 14: outputs whole or absent ---------------------------------------------------------------
def _fills_up_after(monkeypatch, cls, name: str, calls: int, where: Path, partial=None):
    """``cls.name`` fails with ENOSPC from its ``calls + 1``-th call on a file in ``where`` (after
    ``partial(self_or_path)`` wrote part of it), as on a full disk; elsewhere it works."""
    original = getattr(cls, name)
    count = {"n": 0}

    def failing(self, *args, **kwargs):
        target = self if isinstance(self, Path) else getattr(self, "filename", None) or args[0]
        if target is not None and Path(str(target)).parent == where:
            count["n"] += 1
            if count["n"] > calls:
                if partial is not None:
                    partial(self, *args)
                raise OSError(errno.ENOSPC, ENOSPC)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(cls, name, failing)
    return count


def test_a_full_disk_leaves_no_truncated_container_at_out(monkeypatch, tmp_path, ssp):
    from orchestrator.study.system_fmu import build_container

    where = tmp_path / "out"
    where.mkdir()
    out = where / "System.fmu"
    out.write_bytes(b"the previous FMU")
    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))  # the build's temporary folders
    # the third member written beside --out fills the disk (the first two are on it)
    count = _fills_up_after(monkeypatch, zipfile.ZipFile, "writestr", 2, where)
    with pytest.raises(UserError) as info:
        build_container(ssp, out=out)
    assert count["n"] == 3  # it failed writing beside --out, part of the FMU written
    assert str(info.value) == f"--out {out}: cannot write the FMU: {ENOSPC}"
    assert list(where.iterdir()) == [out] and out.read_bytes() == b"the previous FMU"  # no temp file
    assert list(tmp.iterdir()) == []


RUN_FILES = ["recording.parquet", "recording.csv", "recording.units.json", "traces.png"]  # in write order


@pytest.mark.parametrize("failing", RUN_FILES)
def test_a_full_disk_while_writing_a_run_leaves_no_partial_file_and_no_ok_metrics(
    monkeypatch, tmp_path, failing
):
    import matplotlib.figure
    import pandas as pd
    import pyarrow.parquet

    from orchestrator.study.outputs import write_run

    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text('{"status": "ok"}')  # a previous run's
    df = pd.DataFrame({"g.y": [0.0, 1.0, 2.0]}, index=pd.Index([0.0, 0.1, 0.2], name="time"))
    df.attrs["units"] = {"g.y": "m", "time": "s"}
    result = SimpleNamespace(
        recording=df,
        variant="SystemStructure",
        scenario=None,
        window=None,
        provenance={},
        emc=True,
        overrides=(),
        coupling="jacobian",
    )

    def half(_self, where, *args):  # part of the file is on the disk when it fills up
        Path(where).write_bytes(b"time,g.y\n0.0,")

    if failing == "recording.parquet":

        def write_table(table, where, **kwargs):
            half(table, where)
            raise OSError(errno.ENOSPC, ENOSPC)

        monkeypatch.setattr(pyarrow.parquet, "write_table", write_table)
    elif failing == "recording.csv":
        _fills_up_after(monkeypatch, pd.DataFrame, "to_csv", 0, out, partial=half)
    elif failing == "recording.units.json":
        _fills_up_after(monkeypatch, Path, "write_text", 0, out, partial=lambda p, *a: half(None, p))
    else:
        _fills_up_after(monkeypatch, matplotlib.figure.Figure, "savefig", 0, out, partial=half)
    with pytest.raises(UserError) as info:
        write_run(out, result, {"status": "ok"})
    assert str(info.value) == f"--out {out}: cannot write results: [Errno {errno.ENOSPC}] {ENOSPC}"
    names = sorted(p.name for p in out.iterdir())
    assert failing not in names and not [n for n in names if n.startswith(".")], names  # no temp file
    assert "metrics.json" not in names  # nothing claims the run's results are there
    assert names == sorted(RUN_FILES[: RUN_FILES.index(failing)])  # what was written before is whole


def test_an_atomic_write_that_fails_keeps_the_previous_file(monkeypatch, tmp_path):
    from orchestrator.core.files import write_atomic

    path = tmp_path / "report.md"
    path.write_text("previous")
    original = Path.write_text

    def write_text(self, data, *args, **kwargs):
        original(self, data[:3], *args, **kwargs)
        raise OSError(errno.ENOSPC, ENOSPC)

    monkeypatch.setattr(Path, "write_text", write_text)
    with pytest.raises(OSError, match=ENOSPC):
        write_atomic(path, "the new report")
    assert list(tmp_path.iterdir()) == [path] and path.read_text() == "previous"


# -- row 19: matplotlib with a home it cannot write -----------------------------------------------
@pytest.mark.parametrize("cache", ["writable", "none"])
def test_plotting_with_an_unwritable_home_leaves_nothing_in_tmpdir(tmp_path, tmpdir_, folder, cache):
    blocker = tmp_path / "file"
    blocker.write_text("a file, so no folder can be made under it (also as root)")
    changes = {k: None for k in ("XDG_CONFIG_HOME", "XDG_CACHE_HOME", "MPLCONFIGDIR", "IWM_COSIM_CACHE_DIR")}
    changes["HOME"] = blocker / "home"
    if cache == "writable":
        changes["IWM_COSIM_CACHE_DIR"] = tmp_path / "cache"
    out = tmp_path / "out"
    proc = _cli(
        "run", str(folder), "--record", "g.y", "--out", str(out), tmpdir=tmpdir_, env=_env(tmpdir_, **changes)
    )
    err = _err(proc)
    assert proc.returncode == 0, err
    assert (out / "traces.png").stat().st_size > 0
    assert "Matplotlib created a temporary cache directory" not in err  # matplotlib's own fallback
    assert list(tmpdir_.iterdir()) == []  # was: a matplotlib-* folder left behind
    if cache == "writable":
        assert (tmp_path / "cache" / "matplotlib").is_dir()
