"""Hostile inputs (issue 13): each test builds its own bad input and checks the project's standard
for bad input: exit 2 with a one-line message naming the file, element or variable, no crash, no
silent garbage, nothing left behind."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest
from fixtures import sspkit as kit
from fixtures.sspkit import Binding, Comp, Conn

from orchestrator import run
from orchestrator.cli import main
from orchestrator.errors import SspError, UserError
from orchestrator.slave import resource_location
from orchestrator.ssp import read_system
from orchestrator.sspwrite import ssd_xml

ROOT = Path(__file__).resolve().parents[1]
H = 1e-3


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return kit.build_all(tmp_path_factory.mktemp("fmus"))


def _ssd(src_unit="m", dst_unit="m", factor=None, offset=None, **extra) -> bytes:
    comps = [
        Comp("p", "resources/Probe.fmu", [("y", "output", "Real", src_unit)]),
        Comp("g", "resources/ToyGain.fmu", [("u", "input", "Real", dst_unit), ("y", "output", "Real", "m")]),
    ]
    extra.setdefault("stop_time", 0.01)
    conns = [Conn("p", "y", "g", "u", factor=factor, offset=offset)]
    return ssd_xml("Hostile", comps, conns, step_size=H, units=kit.UNITS, **extra)


@pytest.fixture
def folder(tmp_path, fmus):
    return kit.make_ssp(tmp_path / "sys", fmus, {"SystemStructure": _ssd()})


def _cli(capsys, *argv) -> tuple[int, str, str]:
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# -- 1. any legal extraction path ----------------------------------------------------------------
UNSAFE = "a[1] =%#?;é(x)!,+'@&$"


def test_resource_location_is_the_plain_path_for_pythonfmu_and_a_uri_for_others(tmp_path):
    folder = tmp_path / UNSAFE
    loc = resource_location(folder, pythonfmu=True)
    assert loc == "file://" + str(folder / "resources")  # pythonfmu strips file:// and decodes only %20
    assert resource_location(folder, pythonfmu=False) == (folder / "resources").as_uri()
    assert "%5B" in resource_location(folder, pythonfmu=False)
    with pytest.raises(UserError, match=r"b%20c.*contains '%20'"):
        resource_location(tmp_path / "b%20c", pythonfmu=True)


def _run_in_child(ssp: Path, tmpdir: Path, *args: str) -> subprocess.CompletedProcess:
    """The command line in a child process whose TMPDIR is ``tmpdir`` (a crash is its exit code)."""
    env = dict(os.environ, TMPDIR=str(tmpdir))
    return subprocess.run(
        [sys.executable, "-m", "orchestrator.cli", *args, str(ssp)],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


def test_fmus_load_when_the_temporary_folder_has_uri_special_characters(tmp_path, folder):
    tmpdir = tmp_path / UNSAFE
    tmpdir.mkdir()
    proc = _run_in_child(folder, tmpdir, "run", "--json", "--record", "g.y")
    assert proc.returncode == 0, (proc.returncode, proc.stderr)  # was -11 (SIGSEGV), nothing on stderr
    report = json.loads(proc.stdout)
    assert report["status"] == "ok" and report["steps"] == 10
    assert list(tmpdir.iterdir()) == []  # the extraction folder is removed


def test_a_temporary_folder_pythonfmu_cannot_be_told_is_refused_by_name(tmp_path, folder):
    tmpdir = tmp_path / "b%20c"
    tmpdir.mkdir()
    proc = _run_in_child(folder, tmpdir, "run")
    assert proc.returncode == 2, proc.stderr
    assert "b%20c" in proc.stderr and "'%20'" in proc.stderr and "TMPDIR" in proc.stderr
    assert list(tmpdir.iterdir()) == []


# -- 3. corrupt compressed data --------------------------------------------------------------------
def _corrupt(archive: Path, member: str) -> Path:
    """Overwrite the deflate data of ``member`` in place (headers intact): 0xff starts a block of
    the reserved type, so zlib fails on it."""
    with zipfile.ZipFile(archive) as zf:
        info = zf.getinfo(member)
        assert info.compress_type == zipfile.ZIP_DEFLATED and info.compress_size > 8
    data = bytearray(archive.read_bytes())
    head = info.header_offset
    name_len = int.from_bytes(data[head + 26 : head + 28], "little")
    extra_len = int.from_bytes(data[head + 28 : head + 30], "little")
    start = head + 30 + name_len + extra_len
    data[start : start + 8] = b"\xff" * 8
    archive.write_bytes(bytes(data))
    return archive


def test_corrupt_ssd_in_an_archive_is_bad_input_naming_the_member(capsys, tmp_path, folder):
    ssp = _corrupt(kit.zip_folder(folder, tmp_path / "sys.ssp"), "SystemStructure.ssd")
    for cmd in ("validate", "run"):
        code, _, err = _cli(capsys, cmd, ssp)
        assert code == 2, err
        assert f"{ssp}!SystemStructure.ssd: cannot be read" in err and "internal error" not in err


def test_corrupt_member_inside_an_fmu_is_bad_input_naming_fmu_and_member(capsys, tmp_path, fmus, folder):
    fmu = folder / "resources" / "ToyGain.fmu"
    with zipfile.ZipFile(fmus["ToyGain"]) as zin, zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as zout:
        for name in zin.namelist():  # pythonfmu stores the members; deflate them to corrupt one
            zout.writestr(name, zin.read(name))
        binary = next(n for n in zin.namelist() if n.startswith("binaries/linux64/"))
    bad = _corrupt(fmu, binary)
    ssp = kit.zip_folder(folder, tmp_path / "sys.ssp")
    code, _, err = _cli(capsys, "run", ssp)
    assert code == 2 and f"{ssp}!resources/ToyGain.fmu!{binary}: cannot be read" in err, err
    # validate: the FMU alone, the SSP folder, and a good path after them are all reported
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    tempfile.tempdir = str(tmp)
    try:
        code, out, err = _cli(capsys, "validate", bad, folder, fmus["Probe"])
    finally:
        tempfile.tempdir = None
    assert code == 2
    assert f"{bad}!{binary}: cannot be read" in err
    assert f"{folder / 'resources' / 'ToyGain.fmu'}!{binary}: cannot be read" in err
    assert f"ok: {fmus['Probe']}" in out
    assert list(tmp.iterdir()) == []  # no extraction folder left behind


def test_an_fmu_that_is_not_a_zip_is_named_by_its_member_not_a_temporary_copy(capsys, tmp_path, folder):
    (folder / "resources" / "ToyGain.fmu").write_bytes(b"PK\x03\x04 not really")
    ssp = kit.zip_folder(folder, tmp_path / "sys.ssp")
    code, _, err = _cli(capsys, "run", ssp)
    assert code == 2 and f"{ssp}!resources/ToyGain.fmu: not an FMU" in err, err
    assert "iwm_exec_" not in err


# -- 4. units across connections -----------------------------------------------------------------
def test_a_connection_between_different_units_is_bad_input(capsys, tmp_path, fmus):
    folder = kit.make_ssp(tmp_path / "u", fmus, {"SystemStructure": _ssd(src_unit="m", dst_unit="m")})
    # the connectors agree with their FMUs; the FMUs' units differ across the connection
    text = (folder / "SystemStructure.ssd").read_text()
    text = text.replace(
        'startConnector="y" endElement="g" endConnector="u"',
        'startConnector="last_h" endElement="g" endConnector="u"',
    )
    text = text.replace(
        '<ssd:Connector name="y" kind="output">', '<ssd:Connector name="last_h" kind="output">', 1
    )
    text = text.replace('<ssc:Real unit="m"/>', '<ssc:Real unit="s"/>', 1)
    (folder / "SystemStructure.ssd").write_text(text)
    for cmd in ("validate", "run"):
        code, _, err = _cli(capsys, cmd, folder)
        assert code == 2, err
        assert "connection p.last_h -> g.u: connects p.last_h [s] to g.u [m]: the units differ" in err


def test_units_with_other_names_but_the_same_definition_connect():
    from orchestrator.execution import _same_unit

    units = dict(kit.UNITS, metre={"m": "1", "factor": "1"}, mm={"m": "1", "factor": "0.001"})
    assert _same_unit("m", "metre", units) and not _same_unit("m", "mm", units)
    assert not _same_unit("m", "s", units) and not _same_unit("m", "furlong", units)
    assert _same_unit("m", None, units) and _same_unit("", "s", units)


# -- 5. non-finite numbers in the SSD ------------------------------------------------------------------
@pytest.mark.parametrize(
    "change, message",
    [
        (
            ('startTime="0.0"', 'startTime="NaN"'),
            "DefaultExperiment: startTime='NaN' must be a finite number",
        ),
        (
            ('startTime="0.0"', 'startTime="-INF"'),
            "DefaultExperiment: startTime='-INF' must be a finite number",
        ),
        (('stopTime="0.01"', 'stopTime="NaN"'), "DefaultExperiment: stopTime='NaN' must be a finite number"),
        (('stopTime="0.01"', 'stopTime="-1"'), "DefaultExperiment: stopTime='-1' must be after startTime"),
        (('factor="2.0"', 'factor="NaN"'), "connection p.y -> g.u: ssc:LinearTransformation: factor='NaN'"),
        (('offset="0.5"', 'offset="INF"'), "connection p.y -> g.u: ssc:LinearTransformation: offset='INF'"),
        (('<ssc:BaseUnit m="1"', '<ssc:BaseUnit m="1" factor="NaN"'), "unit 'm': ssc:BaseUnit: factor='NaN'"),
    ],
)
def test_non_finite_numbers_in_the_ssd_are_refused_by_element(capsys, tmp_path, fmus, change, message):
    ssd = _ssd(factor=2.0, offset=0.5, start_time=0.0).decode()
    assert change[0] in ssd, ssd
    folder = kit.make_ssp(tmp_path / "n", fmus, {"SystemStructure": ssd.replace(*change, 1).encode()})
    with pytest.raises(
        SspError, match="SystemStructure.ssd: " + message.replace("(", r"\(").replace(".", r"\.")
    ):
        read_system(folder)
    for cmd in ("validate", "run"):
        code, _, err = _cli(capsys, cmd, folder)
        assert code == 2 and message in err, err


@pytest.mark.filterwarnings("ignore:overflow encountered:RuntimeWarning")
def test_a_transformation_that_overflows_a_finite_output_is_named(tmp_path, fmus):
    folder = kit.make_ssp(tmp_path / "o", fmus, {"SystemStructure": _ssd(factor=1e308)})
    r = run(folder, overrides=["p.offset=10"], signals=["g.y"])
    assert r.status == "failed" and r.steps == 0
    assert "connection p.y -> g.u" in r.error and "LinearTransformation (factor 1e+308" in r.error


# -- 6. integers beyond 32 bits ------------------------------------------------------------------------
@pytest.mark.parametrize("value", ["99999999999999", "2147483648", "-2147483649"])
def test_integer_parameters_beyond_32_bits_are_bad_input(capsys, folder, value):
    code, _, err = _cli(capsys, "run", folder, "--set", f"p.count={value}")
    assert code == 2 and f"--set p.count={value}: p.count: {value!r}" in err
    assert "outside the range of an FMI 2.0 Integer (-2147483648..2147483647)" in err


def test_integer_values_beyond_32_bits_in_an_ssv_are_refused_by_the_schema(tmp_path, fmus):
    from orchestrator.sspwrite import ssv_xml

    files = {"resources/p.ssv": ssv_xml("p", [("count", "Integer", 2**40, None)])}
    comps = [
        Comp("p", "resources/Probe.fmu", [("y", "output", "Real", "m")], [Binding(source="resources/p.ssv")]),
        Comp("g", "resources/ToyGain.fmu", [("u", "input", "Real", "m")]),
    ]
    ssd = ssd_xml("I", comps, [Conn("p", "y", "g", "u")], stop_time=0.01, step_size=H, units=kit.UNITS)
    folder = kit.make_ssp(tmp_path / "i", fmus, {"SystemStructure": ssd}, files)
    with pytest.raises(SspError, match=r"p\.ssv: not a valid SSP 1\.0 SSV: .*'1099511627776' .*xs:int"):
        read_system(folder)


def test_the_largest_32_bit_integer_is_passed_unchanged(folder):
    from orchestrator.scenarios import prepared

    with prepared(folder, overrides=["p.count=2147483647"], stop_time=0.001) as prep:
        prep.execution.initialize(0.001)
        assert prep.execution.get("p", "count") == 2147483647
