"""README.md as a user reads it: its commands and Python snippets run as written (shortened to a
second or so of simulated time), and the files, modules and targets it names exist."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
from conftest import SSP_DIR

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
BIN = Path(sys.executable).parent
SHORT = "1.2"  # s: every scenario's RMS window is open by then but fishhook_20's


def _blocks(lang: str = "") -> list[str]:
    """The fenced code blocks opened with ```` ```lang ````, in order."""
    blocks, current = [], None
    for line in README.splitlines(keepends=True):
        if line.startswith("```"):
            if current is None:
                current = [] if line.strip() == f"```{lang}" else False
            else:
                if current is not False:
                    blocks.append("".join(current))
                current = None
        elif isinstance(current, list):
            current.append(line)
    return blocks


def _block_starting(text: str, lang: str = "") -> str:
    (block,) = [b for b in _blocks(lang) if b.lstrip().startswith(text)]
    return block


def _lines(block: str) -> list[str]:
    """The block's command lines, comments dropped, continuations joined."""
    joined = block.replace("\\\n", " ")
    return [ln.split("  #", 1)[0].strip() for ln in joined.splitlines() if ln.split("  #", 1)[0].strip()]


def _shell(tmp_path: Path, script: str, timeout: float = 1200) -> subprocess.CompletedProcess:
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ['PATH']}")
    return subprocess.run(
        ["bash", "-euo", "pipefail", "-c", script],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


@pytest.fixture
def workdir(tmp_path):
    """A folder where the README's relative paths (build/...) work, as in the project folder."""
    assert (SSP_DIR / "IwmEv.ssp").exists()
    (tmp_path / "build").symlink_to(ROOT / "build")
    return tmp_path


def _python(workdir: Path, code: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", code], cwd=workdir, capture_output=True, text=True, timeout=900
    )


def test_the_fmi3_snippets_run_as_written_and_both_builds_agree(workdir):
    text = README[README.index("## FMI 3.0") : README.index("## The command line")]
    lines = _lines(_block_starting("iwm-cosim validate --strict build/fmus/fmi3/VehicleRoad.fmu"))
    assert lines == [
        "iwm-cosim validate --strict build/fmus/fmi3/VehicleRoad.fmu",
        "iwm-cosim run build/ssp/IwmEv3.ssp --scenario const_20",
    ]
    proc = _shell(workdir, lines[0] + "\n" + lines[1] + " --stop-time 0.2")  # (the first 0.2 s of the run)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "ok:" in proc.stdout and "const_20" in proc.stdout
    code = _block_starting('# the UEF ramp of "Using the FMUs in another tool"', "python")
    assert code in text
    proc = _python(workdir, code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [ln.split() for ln in proc.stdout.splitlines() if ln.startswith("build/")]
    assert [r[0] for r in rows] == ["build/fmus/PmsmUef.fmu", "build/fmus/fmi3/PmsmUef.fmu"]
    assert rows[0][1] == rows[1][1]  # the same number, every digit printed
    stated = float(re.search(r"# N: ([0-9.]+) at e = 0.5 mm, the same number from both", code).group(1))
    assert abs(float(rows[0][1]) - stated) <= 0.6


@pytest.mark.slow
def test_the_quick_start_runs_as_written_and_prints_what_it_says(workdir):
    lines = _lines(_block_starting("make ssp"))
    assert lines[0] == "make ssp" and len(lines) == 3  # make ssp: done by this suite's set-up
    (workdir / ".venv").symlink_to(Path(sys.executable).parents[1])
    proc = _shell(workdir, "\n".join(lines[1:]))
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = README[README.index("## Quick start") : README.index("## Two commands")]
    assert "DMPC (SystemStructure) / const_20 / EMC on: ok, 10000 steps of 0.001 s" in proc.stdout
    assert "metrics over 1-10 s" in text and "  metrics over 1-10 s" in proc.stdout
    first = json.loads((workdir / "results/first/metrics.json").read_text())
    stated = float(re.search(r"`bva_rms`, ([0-9.]+) m/s²", text).group(1))
    assert abs(first["metrics"]["bva_rms"] - stated) <= 0.6e-4  # the README gives 4 decimals
    printed = float(re.search(r"^  bva_rms +([0-9.]+) m/s2$", proc.stdout, re.M).group(1))
    assert abs(printed - stated) <= 0.6e-4  # and it is what is printed
    assert first["provenance"]["controller"] == "DMPC" and first["provenance"]["command"]
    for name in ("traces.png", "recording.parquet", "recording.csv", "recording.units.json"):
        assert name in text and (workdir / "results/first" / name).is_file(), name
    report = json.loads((workdir / "results/compare/compare.json").read_text())
    dmpc = next(r for r in report["runs"] if r["label"] == "DMPC")["change_pct"]
    bva, roll = (
        float(x.replace("−", "-"))
        for x in re.search(r"DMPC: (\S+) % body acceleration, (\S+) % roll", text).groups()
    )
    assert abs(dmpc["bva_rms"] - bva) <= 0.06 and abs(dmpc["roll_rms"] - roll) <= 0.06
    for name in ("compare.json", "compare_traces.png", "compare_metrics.png"):
        assert name in text and (workdir / "results/compare" / name).is_file(), name


def test_the_fmpy_snippet_runs_and_gives_the_uef(workdir):
    code = _block_starting("import numpy as np", "python")
    proc = _python(workdir, code + "\nprint(float(r['stiffness'][0]))")
    assert proc.returncode == 0, proc.stderr[-2000:]
    force_0, force_end, k0 = map(float, proc.stdout.split()[-3:])
    # 0.5 mm at the end of the ramp: the order of the UEF at its ≈2.3 MN/m stiffness
    assert 1.5e6 < k0 < 3.5e6
    stated = re.search(r"# N: ([0-9.]+) at e = 0, ([0-9.]+) at e = 0.5 mm", code).groups()
    assert abs(force_0 - float(stated[0])) <= 0.006 and abs(force_end - float(stated[1])) <= 0.6
    # the four warnings the README explains, for the inputs the snippet does not give
    warned = re.findall(r'missing input for variable "(\w+)"', proc.stdout + proc.stderr)
    assert sorted(warned) == ["i_a", "i_b", "i_c", "theta_e"]
    assert all(f"`{n}`" in README or f'"{n}"' in README for n in warned)


@pytest.mark.slow
def test_the_python_api_snippets_run_as_written(workdir):
    code = _block_starting("from orchestrator import run", "python")
    code += "\n" + _block_starting('r = run("build/ssp/IwmEv.ssp", scenario="const_20"', "python")
    assert code.count("stop_time=3.0") == 2
    code = code.replace("stop_time=3.0", f"stop_time={SHORT}")
    code += "\nprint(type(r.recording).__name__, r.window, az.name, r.recording.attrs['units']['vehicle.az'])"
    proc = _python(workdir, code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split()[-1] == "m/s2" and "DataFrame (1.0, 1.2) vehicle.az" in proc.stdout


def test_the_core_snippet_runs_any_ssp_without_the_study(workdir):
    code = _block_starting("from orchestrator import RunSpec, simulate", "python")
    code += "\nimport sys; print(len(r.recording), r.metrics, r.status,"
    code += " sorted(m for m in sys.modules if m.startswith('orchestrator.study')))"
    proc = _python(workdir, code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert proc.stdout.split("\n")[-2] == "101 {} ok []"  # 0 to 0.1 s at 1 ms; the study never loaded


@pytest.mark.slow
def test_the_command_line_examples_run_as_written(workdir):
    lines = _lines(_block_starting("iwm-cosim run --scenario accel_0_5"))
    assert len(lines) == 6 and all(ln.startswith("iwm-cosim ") for ln in lines)
    spec = tomllib.loads(_block_starting('scenario = "const_20"', "toml"))
    spec["stop_time"] = float(SHORT)  # and one value per grid entry: two points, EMC on and off
    spec["grid"] = {k: v[:1] for k, v in spec["grid"].items()}
    grid = "".join(f'"{k}" = {v}\n' for k, v in spec["grid"].items())
    head = f'scenario = "{spec["scenario"]}"\nstop_time = {spec["stop_time"]}\nemc = [true, false]\n'
    (workdir / "sweep.toml").write_text(f"{head}[grid]\n{grid}")
    script = []
    for ln in lines:
        command = ln.split()[1]
        script.append(ln + (f" --stop-time {SHORT}" if command in ("run", "compare", "convergence") else ""))
    script[1] += " > passive.json"
    proc = _shell(workdir, "\n".join(script))
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert json.loads((workdir / "passive.json").read_text())["status"] == "ok"
    for path in (
        "out/accel/metrics.json",
        "out/accel/traces.png",
        "out/conv/convergence.json",
        "out/sweep/sweep.csv",
    ):
        assert (workdir / path).is_file(), path
    sweep = json.loads((workdir / "out/sweep/sweep.json").read_text())
    assert [p["status"] for p in sweep["points"]] == ["ok", "ok"]


def test_the_modules_targets_and_folders_it_names_exist():
    studies = _lines(_block_starting("make bench"))
    for ln in studies[1:]:
        module = ln.split()[2]
        assert (ROOT / (module.replace(".", "/") + ".py")).is_file(), module
    makefile = (ROOT / "Makefile").read_text()
    for target in re.findall(r"`make ([\w-]+)`", README):
        assert re.search(rf"^{target}:", makefile, flags=re.M), f"README names `make {target}`"
    for ln in _lines(_block_starting("orchestrator/core/")):
        first = ln.split()[0]
        if "/" in first:
            assert (ROOT / first).exists(), first


def test_every_path_the_docs_cite_exists():
    """A path in backquotes in README.md or docs/*.md (``fmus/models/vehicle.py``,
    ``docs/design.md``, ``benchmarks/...``) names a file or folder of the repository."""
    cited = re.compile(r"`((?:fmus|orchestrator|tests|benchmarks|docs|ssp|examples)/[\w./-]*)`")
    missing = []
    for doc in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for path in cited.findall(doc.read_text()):
            if any(ch in path for ch in "<*") or path.endswith("/"):
                path = path.split("<")[0].split("*")[0].rstrip("/") or path
            if not (ROOT / path).exists():
                missing.append(f"{doc.name}: {path}")
    assert not missing, missing
    assert "DESIGN.md" not in README and not any(
        "DESIGN.md" in p.read_text() for p in (ROOT / "docs").glob("*.md")
    )
