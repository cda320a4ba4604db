"""Shared test fixtures: paths of the built FMUs, and a test's handle on one FMU instance."""

from __future__ import annotations

import atexit
import math
from pathlib import Path

import pytest
import pythonfmu  # noqa: F401 - the installed one, before any FMU's bundled copy can shadow it
import pythonfmu3  # noqa: F401 - (likewise for the FMI 3.0 FMUs)

ROOT = Path(__file__).resolve().parents[1]
FMU_DIR = ROOT / "build" / "fmus"
FMU3_DIR = FMU_DIR / "fmi3"
SSP_DIR = ROOT / "build" / "ssp"


def built_fmu(name: str, fmi_version: str = "2.0") -> Path:
    """The FMU ``name`` as `make fmus` built it, FMI 2.0 (``build/fmus``) or 3.0 (``build/fmus/fmi3``)."""
    path = (FMU3_DIR if fmi_version == "3.0" else FMU_DIR) / f"{name}.fmu"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `make fmus` (make test does)")
    return path


def fmu_fixtures(name: str, folder: str):
    """A module's ``fmu`` (the built FMU ``name``) and ``unzipdir`` (its extraction in a temporary
    ``folder``) fixtures, both module-scoped: ``fmu, unzipdir = fmu_fixtures("PmsmUef", "pmsm_uef")``."""

    @pytest.fixture(scope="module")
    def fmu():
        return built_fmu(name)

    @pytest.fixture(scope="module")
    def unzipdir(fmu, tmp_path_factory):
        from fmpy import extract

        return extract(str(fmu), str(tmp_path_factory.mktemp(folder)))

    return fmu, unzipdir


def checked_model_description(path: Path):
    """fmpy's model description of the FMU at ``path``, after checking that fmpy validates it, that
    every variable has a description and every Real one a declared unit."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    units = {u.name for u in md.unitDefinitions}
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type == "Real":
            assert v.unit in units, v.name
    return md


@pytest.fixture(scope="module")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """The fixture FMUs of tests/fixtures (Probe, ToyGain, ...), built once per module."""
    from fixtures import sspkit as kit

    return kit.build_all(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def ssp() -> Path:
    """The project's archive as `make ssp` built it (a module's own ``ssp`` fixture overrides)."""
    path = SSP_DIR / "IwmEv.ssp"
    if not path.exists():
        pytest.fail(f"{path} is missing: run `make ssp` (make test does)")
    return path


_FMU_FILES: dict = {}  # (FMU path, extraction folder) -> orchestrator.core.slave.FmuFile, shared
_OWN_FILES: list = []  # every FmuFile extracted to its own temporary folder: removed at exit


@atexit.register
def _remove_extractions() -> None:
    for f in _OWN_FILES:
        f.close()


class FmuRunner:
    """One instance of an FMU in this process: the orchestrator's own :class:`~orchestrator.core.slave.Slave`
    with a test's shorthand (keyword parameters, names instead of value references).

    Instances given the same ``unzipdir`` share one extraction; ``fmu`` is fmpy's ``FMU2Slave``
    for raw FMI calls."""

    def __init__(self, path: Path, instance_name: str = "inst", unzipdir: Path | None = None):
        from orchestrator.core.slave import FmuFile, Slave

        key = (str(path), str(unzipdir))
        if unzipdir is None or key not in _FMU_FILES:
            _FMU_FILES[key] = FmuFile(path, tmpdir=unzipdir)
            if unzipdir is None:
                _OWN_FILES.append(_FMU_FILES[key])
        self.file = _FMU_FILES[key]
        self.md = self.file.md
        self.var = self.file.variables
        self.vr = {name: v.valueReference for name, v in self.var.items()}
        self.slave = Slave(instance_name, self.file)
        self.slave.instantiate()
        self.fmu = self.slave.fmu
        self.time = 0.0

    def init(self, start_time: float = 0.0, **params):
        self.slave.setup(start_time)
        self.set(**params)
        self.slave.exit_initialization(start_time)
        self.time = start_time
        return self

    def set(self, **values):
        self.slave.set_values(list(values.items()), self.time)

    def get(self, *names):
        values = self.slave.get_values(list(names))
        return values[0] if len(names) == 1 else values

    def step(self, h: float):
        """``fmi2DoStep``; a status worse than warning raises SimulationError naming it."""
        self.slave.do_step(self.time, h)
        self.time += h

    def free(self):
        self.slave.free()

    def log(self) -> str:
        """What the FMU logged, one ``[STATUS] message`` line each."""
        return "\n".join(f"[{status.upper()}] {text}" for status, _, text in self.slave.messages)


def discarded_step_log(run: FmuRunner, h: float = 1e-3, nan_output: str | None = None, **inputs) -> str:
    """Sets ``inputs`` on ``run``, checks that ``nan_output`` (if named) reads NaN and that a step of
    ``h`` fails with a discard, frees the instance and returns its log."""
    from orchestrator.core.errors import SimulationError

    try:
        if inputs:
            run.set(**inputs)
        if nan_output is not None:
            assert math.isnan(run.get(nan_output))
        with pytest.raises(SimulationError, match="discard"):
            run.step(h)
    finally:
        run.free()
    return run.log()


def cli(capsys, *argv) -> tuple[int, str, str]:
    """``iwm-cosim ARGV`` in this process: its exit code, stdout and stderr (``capsys``'s)."""
    from orchestrator.cli import main

    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def one_json(out: str) -> dict:
    """The one JSON object a ``--json`` command printed (its only non-empty line)."""
    import json

    lines = [ln for ln in out.splitlines() if ln.strip()]
    assert len(lines) == 1, out
    return json.loads(lines[0])
