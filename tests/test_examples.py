"""The README's worked example of a controller of one's own (examples/skyhook), run as written."""

from __future__ import annotations

import json
import re
import shlex
import subprocess
from pathlib import Path

from conftest import SSP_DIR
from test_readme import _lines, _shell

ROOT = Path(__file__).resolve().parents[1]


def _readme_block(heading: str) -> str:
    """The first fenced code block after ``heading`` in README.md."""
    text = (ROOT / "README.md").read_text()
    after = text[text.index(heading) :]
    return re.search(r"```\n(.*?)```", after, flags=re.S).group(1)


def run_readme_block(
    heading: str, tmp_path: Path, last: str, *, short: bool = True
) -> subprocess.CompletedProcess:
    """The README block after ``heading``, its last line ``last`` read back as JSON into
    compare.json (``short``: a 2.5 s run), run as a user types it from the project folder."""
    lines = _lines(_readme_block(heading))
    assert lines[-1] == last, lines[-1]
    # shortened (the scenario's RMS window opens at 1 s) and read back as JSON
    lines[-1] += (" --stop-time 2.5" if short else "") + " --json > compare.json"
    for name in ("build", "examples"):  # the README's lines run from the project folder
        (tmp_path / name).symlink_to(ROOT / name)
    return _shell(tmp_path, "\n".join(lines), timeout=900)


def test_skyhook_example_builds_validates_and_beats_passive(tmp_path):
    assert (SSP_DIR / "IwmEv.ssp").exists()
    last = "iwm-cosim compare . --scenario const_20 --variants Passive,Pid,Dmpc,Skyhook"
    proc = run_readme_block("A worked example, `examples/skyhook/`", tmp_path, last, short=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ok: ." in proc.stdout and "Skyhook" in proc.stdout  # validate listed the new variant
    assert "ok: resources/SkyhookController.fmu (1 file(s) valid; 1 warning(s))" in proc.stdout
    # the FMU alone and inside the SSP: the same finding, a warning both times
    warnings = [ln for ln in proc.stderr.splitlines() if "warning:" in ln and "InitialUnknowns" in ln]
    assert len(warnings) == 2 and "resources/SkyhookController.fmu" in warnings[1], proc.stderr
    fmu = tmp_path / "mine" / "resources" / "SkyhookController.fmu"
    assert fmu.is_file()
    report = json.loads((tmp_path / "mine" / "compare.json").read_text())
    runs = {r["variant"]: r for r in report["runs"]}
    assert set(runs) == {"Passive", "Pid", "SystemStructure", "Skyhook"}
    assert all(r["status"] == "ok" for r in runs.values())
    sky, passive = runs["Skyhook"]["metrics"], runs["Passive"]["metrics"]
    # a skyhook damps the body: less body acceleration and pitch than passive, and it really
    # acted (a controller whose forces never reached the vehicle would match passive exactly)
    assert sky["bva_rms"] < 0.95 * passive["bva_rms"]
    assert sky["pitch_rms"] < 0.95 * passive["pitch_rms"]
    strict = _shell(tmp_path, f"iwm-cosim validate --strict {shlex.quote(str(fmu))}")
    assert strict.returncode == 2 and "InitialUnknowns" in strict.stderr
    _check_the_skyhook_table(report)


def _check_the_skyhook_table(report: dict) -> None:
    """README's table of the four controllers: passive's values and the others' changes, each
    to ±0.06 points (the table rounds to 0.1)."""
    text = (ROOT / "README.md").read_text()
    table = text[text.index("<!-- skyhook-table -->") : text.index("<!-- /skyhook-table -->")]
    rows = [
        ln.strip("|").split("|") for ln in table.splitlines() if ln.startswith("| ") and "metric" not in ln
    ]
    keys = ["bva_rms", "sd_rms", "tdl_rms", "roll_rms", "pitch_rms", "re_rms"]
    scale = {
        "bva_rms": 1.0,
        "sd_rms": 100.0,
        "tdl_rms": 1.0,
        "roll_rms": 1.0,
        "pitch_rms": 1.0,
        "re_rms": 1e3,
    }
    runs = {r["variant"]: r for r in report["runs"]}
    assert len(rows) == len(keys)
    for key, cells in zip(keys, rows, strict=True):
        passive, *changes = (c.strip() for c in cells[1:])
        stated = float(passive.split()[0])
        measured = runs["Passive"]["metrics"][key] * scale[key]
        digits = len(passive.split()[0].split(".")[-1]) if "." in passive.split()[0] else 0
        assert abs(measured - stated) <= 0.6 * 10**-digits, (key, measured, passive)
        for variant, cell in zip(("Pid", "SystemStructure", "Skyhook"), changes, strict=True):
            pct = float(cell.replace("−", "-").replace("%", "").strip())
            assert abs(runs[variant]["change_pct"][key] - pct) <= 0.06, (key, variant, cell)
