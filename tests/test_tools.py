"""Our SSP in other FMI tools: libcosim (libcosimpy), Ecos (ecospy) and fmpy's ``simulate_ssp``,
on archives written by ``iwm-cosim export``; every row of the README's tool table is asserted
here ("Using the SSP in other tools").

Each tool runs in its own process (tests/tool_runs.py). The reference is ``iwm-cosim run
--algorithm jacobi --coupling jacobian`` on the original SSP with the same variant, scenario and
``--set``. Runs are 1 s of simulated time (0.2-0.3 s where only a behaviour is shown). Errors
are compared per signal, scaled by the signal's largest magnitude in the reference.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import ecospy  # noqa: F401 - the test extra has both; a missing tool fails here, it is not skipped
import libcosimpy  # noqa: F401
import numpy as np
import pytest
from tool_runs import SIGNALS

ROOT = Path(__file__).resolve().parents[1]
RUNNER = ROOT / "tests" / "tool_runs.py"
README = (ROOT / "README.md").read_text()
VARIANTS = ("SystemStructure", "Pid", "Passive")
STOP = 1.0  # s
# The perturbed case: another scenario and a heavier body, so a tool that drops a binding fails.
SCENARIO, OVERRIDES = "const_10", ["vehicle.m_c=900"]
FEEDTHROUGH = ["vehicle.az", "vehicle.rcf"]  # they depend directly on f_act_<c>
STATES = [s for s in SIGNALS if s not in FEEDTHROUGH]
MATCH = 1e-9  # the brief's bar: the same numbers up to round-off accumulated over 1000 steps
# Ecos's feedthrough outputs against iwm-cosim Jacobi, as the README's tool table states them,
# each within ECOS_TOLERANCE of itself (relative; the README says so beside the figures).
ECOS_FEEDTHROUGH = {
    ("Pid", "vehicle.az"): 0.023,
    ("SystemStructure", "vehicle.az"): 0.035,
    ("Pid", "vehicle.rcf"): 0.016,
    ("SystemStructure", "vehicle.rcf"): 0.314,
}
ECOS_TOLERANCE = 0.03


@pytest.fixture(scope="module")
def exported(ssp, tmp_path_factory):
    """The perturbed case of every variant, exported."""
    from orchestrator.core.export import export
    from orchestrator.study.scenario_run import ScenarioRun

    out = tmp_path_factory.mktemp("exported")
    return {
        v: Path(
            export(ScenarioRun(ssp, variant=v, scenario=SCENARIO, overrides=OVERRIDES), out / f"{v}.ssp")[
                "out"
            ]
        )
        for v in VARIANTS
    }


_OURS: dict = {}


def ours(ssp, variant, perturbed=True, stop=STOP, **kwargs) -> np.ndarray:
    """``iwm-cosim run --algorithm jacobi``: the recorded SIGNALS after each step (rows k = 1..n)."""
    from orchestrator import run

    extra = list(kwargs.pop("overrides", []))
    key = (str(ssp), variant, perturbed, stop, tuple(extra), tuple(sorted(kwargs.items())))
    if key not in _OURS:
        r = run(
            ssp,
            variant=variant,
            scenario=SCENARIO if perturbed else None,
            overrides=(OVERRIDES if perturbed else []) + extra,
            stop_time=stop,
            algorithm="jacobi",
            signals=SIGNALS,
            isolated=True,
            **kwargs,
        ).raise_for_status()
        _OURS[key] = r.recording[SIGNALS].to_numpy()[1:]
    return _OURS[key]


def tool(name: str, path, stop: float, tmp_path: Path, **kwargs) -> subprocess.CompletedProcess:
    out = tmp_path / f"{name}_{len(list(tmp_path.glob('*.npy')))}.npy"
    proc = subprocess.run(
        [sys.executable, str(RUNNER), name, str(path), repr(stop), str(out), json.dumps(kwargs)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    proc.result = np.load(out) if proc.returncode == 0 else None
    return proc


def run_tool(name, path, stop, tmp_path, **kwargs) -> np.ndarray:
    proc = tool(name, path, stop, tmp_path, **kwargs)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.result


def rel(a: np.ndarray, b: np.ndarray, signals=SIGNALS) -> dict[str, float]:
    """Per signal: max |a − b| over the run, divided by max |b|."""
    cols = [SIGNALS.index(s) for s in signals]
    n = min(len(a), len(b))
    a, b = a[:n, cols], b[:n, cols]
    scale = np.abs(b).max(axis=0)
    assert (scale > 0).all() and np.isfinite(a).all()
    return dict(zip(signals, (np.abs(a - b).max(axis=0) / scale).tolist(), strict=True))


ECOS_TBB_CHECK = """
import sys
import ecospy.lib
maps = [line.split()[-1] for line in open("/proc/self/maps") if "libtbb.so.12" in line]
print(sys.prefix, ecospy.lib.EcosLib.version(), *sorted(set(maps)))
"""


@pytest.mark.skipif(
    not sys.platform.startswith("linux"),
    reason="the hook, the tbb dependency and this check (/proc/self/maps) are for ecospy's Linux libecosc.so",
)
def test_ecos_loads_the_environments_tbb_whatever_the_system_has(tmp_path):
    """ecospy's libecosc.so needs libtbb.so.12 and does not ship it: the `tbb` wheel's copy in the
    environment is loaded when ecospy is imported (tests/site/), so no system TBB is needed. A
    broken libtbb.so.12 first on LD_LIBRARY_PATH stands in for whatever the system has: the
    linker would take it (and fail) if the environment's copy were not already loaded."""
    decoy = tmp_path / "decoy"
    decoy.mkdir()
    (decoy / "libtbb.so.12").write_bytes(b"not a library")
    env = dict(os.environ, LD_LIBRARY_PATH=str(decoy))
    proc = subprocess.run(
        [sys.executable, "-c", ECOS_TBB_CHECK], capture_output=True, text=True, env=env, timeout=120
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    prefix, version, *loaded = proc.stdout.split()
    assert version == "v0.7.2"
    assert len(loaded) == 1 and Path(loaded[0]).parent == Path(prefix) / "lib", loaded


def test_the_export_runs_in_iwm_cosim_as_the_original_with_its_options(ssp, exported):
    """The exported archive carries the variant's bindings, the scenario and the overrides."""
    a = ours(exported["Passive"], "SystemStructure", perturbed=False)
    b = ours(ssp, "Passive")
    assert max(rel(a, b).values()) < 1e-12
    # ...and the perturbation matters (so the comparisons below would see a dropped binding)
    assert min(rel(ours(ssp, "Passive", perturbed=False), b, STATES).values()) > 1e-2


@pytest.mark.parametrize("variant", VARIANTS)
def test_libcosim_applies_every_binding_and_matches_iwm_cosim_jacobi(variant, ssp, exported, tmp_path):
    """libcosim: the exported archive's bindings, the 1 ms step of the OSP annotation, and the
    interface-Jacobian coupling (it passes k_uef): iwm-cosim's Jacobi numbers."""
    errors = rel(run_tool("libcosim", exported[variant], STOP, tmp_path), ours(ssp, variant))
    assert max(errors.values()) < MATCH, errors


def test_libcosim_runs_a_variant_ssd_of_the_shipped_archive(ssp, tmp_path):
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(tmp_path / "ssp")
    got = run_tool("libcosim", tmp_path / "ssp" / "Passive.ssd", 0.2, tmp_path)
    errors = rel(got, ours(ssp, "Passive", perturbed=False))
    assert max(errors.values()) < MATCH, errors


@pytest.mark.parametrize("variant", VARIANTS)
def test_ecos_with_parameter_set_export_matches_iwm_cosim_jacobi(variant, ssp, exported, tmp_path):
    """Ecos with ``init(parameter_set="export")``: every exported set applied; the states are
    iwm-cosim's Jacobi numbers. ``az`` and ``rcf`` (direct feedthrough from ``f_act_<c>``) are
    read before Ecos passes the step's new controller forces, so with a controller they differ,
    by the README's figures."""
    got = run_tool("ecos", exported[variant], STOP, tmp_path, parameter_set="export")
    ref = ours(ssp, variant)
    errors = rel(got, ref, STATES)
    assert max(errors.values()) < MATCH, errors
    off = rel(got, ref, FEEDTHROUGH)
    for signal in FEEDTHROUGH:
        if variant == "Passive":
            assert off[signal] < MATCH, off
        else:
            stated = ECOS_FEEDTHROUGH[variant, signal]
            assert off[signal] == pytest.approx(stated, rel=ECOS_TOLERANCE), (signal, off)


def test_the_readme_states_ecos_feedthrough_figures_as_asserted():
    row = next(ln for ln in README.splitlines() if ln.startswith("| against iwm-cosim Jacobi"))
    f = {key: f"{100 * value:.1f} %" for key, value in ECOS_FEEDTHROUGH.items()}
    stated = (
        f"`az` {f['Pid', 'vehicle.az']} (PID), {f['SystemStructure', 'vehicle.az']} (DMPC), "
        f"`rcf` {f['Pid', 'vehicle.rcf']} (PID), {f['SystemStructure', 'vehicle.rcf']} (DMPC) off "
        f"(±{100 * ECOS_TOLERANCE:.0f} % of each figure"
    )
    assert stated in row, (stated, row)


def test_ecos_without_the_named_set_applies_no_binding(ssp, exported, tmp_path):
    """No ``parameter_set``, or a name no set has (accepted silently): the FMUs' own defaults,
    i.e. the vehicle's default scenario (const_20) and no override."""
    # the FMUs' own defaults include the vehicle's uef_linearisation = 0 (the SSP sets 1)
    unperturbed = ours(ssp, "Passive", perturbed=False, stop=0.3, overrides=["vehicle.uef_linearisation=0"])
    for name in (None, "no-such-set"):
        got = run_tool("ecos", exported["Passive"], 0.3, tmp_path, parameter_set=name)
        errors = rel(got, unperturbed)
        assert max(errors.values()) < MATCH, (name, errors)


def test_ecos_takes_the_step_from_its_caller(ssp, exported, tmp_path):
    got = run_tool("ecos", exported["Passive"], 0.2, tmp_path, step=2e-3, parameter_set="export")
    errors = rel(got, ours(ssp, "Passive", stop=0.2, step_size=2e-3))
    assert max(errors.values()) < MATCH, errors


def test_ecos_refuses_a_variant_ssd_path(ssp, tmp_path):
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(tmp_path / "ssp")
    proc = tool("ecos", tmp_path / "ssp" / "Passive.ssd", 0.01, tmp_path)
    assert proc.returncode == 3 and "Failed to unzip contents" in proc.stderr, proc.stderr[-2000:]


def test_fmpy_refuses_a_variant_ssd_path(ssp, tmp_path):
    with zipfile.ZipFile(ssp) as zf:
        zf.extractall(tmp_path / "ssp")
    proc = tool("fmpy", tmp_path / "ssp" / "Passive.ssd", 0.01, tmp_path, step=1e-3)
    assert proc.returncode == 3 and "BadZipFile" in proc.stderr, proc.stderr[-2000:]


def test_fmpy_runs_passive_with_the_exported_parameter_set_but_starts_from_zero(ssp, exported, tmp_path):
    """fmpy's simulate_ssp applies no binding; it applies the ``parameter_set`` it is given (the
    export's ``resources/fmpy_parameters.ssv``). It starts every connector at 0, so the first step
    sees zero inputs (the drives a zero speed and reference): its trajectory is not iwm-cosim's."""
    from orchestrator.core.export import FMPY_SET

    got = run_tool("fmpy", exported["Passive"], 0.3, tmp_path, step=1e-3, parameters=FMPY_SET)[:, 1:]
    bare = run_tool("fmpy", exported["Passive"], 0.3, tmp_path, step=1e-3)[:, 1:]  # no parameter_set
    assert min(rel(got, bare, STATES).values()) > 1e-2  # the set is applied: another scenario
    applied = rel(got, ours(ssp, "Passive", stop=0.3))
    unapplied = rel(got, ours(ssp, "Passive", perturbed=False, stop=0.3))
    assert applied["vehicle.roll"] < unapplied["vehicle.roll"] / 5, (applied, unapplied)
    assert max(applied.values()) > 1.0, applied  # O(1) off: the zero start (README: more than its own scale)


@pytest.mark.parametrize("variant", ["SystemStructure", "Pid"])
def test_fmpy_runs_the_controller_variants_and_defaults_to_a_hundredth_of_the_stop_time(
    variant, exported, tmp_path
):
    from orchestrator.core.export import FMPY_SET

    got = run_tool("fmpy", exported[variant], 0.1, tmp_path, parameters=FMPY_SET)
    assert np.isfinite(got).all()
    assert np.allclose(np.diff(got[:, 0]), 1e-3)  # stop_time * 1e-2: 1 ms here, 10 ms for 1 s


def test_the_export_command_writes_a_valid_archive_and_refuses_bad_input(ssp, tmp_path):
    from orchestrator.cli import main
    from orchestrator.core.ssp.read import read_system, validate_ssp, variants

    out = tmp_path / "x.ssp"
    code = main(["export", str(ssp), "--variant", "Pid", "--scenario", "accel_0_5", "--out", str(out)])
    assert code == 0
    validate_ssp(out)
    system = read_system(out)
    assert variants(system.archive) == ["SystemStructure"]
    vehicle = system.component("vehicle")
    values = {p.name: p.value for b in vehicle.bindings for p in b.parameters}
    assert values["v_start"] == 0.0 and values["v_end"] == 5.0 and values["m_c"] == 720.0
    system.archive.close()
    assert main(["export", str(ssp), "--set", "vehicle.nope=1", "--out", str(tmp_path / "y.ssp")]) == 2
    assert main(["export", str(ssp), "--scenario", "nope", "--out", str(tmp_path / "y.ssp")]) == 2
    assert main(["export", str(ssp), "--out", str(tmp_path / "y.zip")]) == 2
    assert not (tmp_path / "y.ssp").exists() and not list(tmp_path.glob(".exporting-*"))


@pytest.mark.slow
def test_the_readme_export_commands_and_tool_calls_run_as_written(ssp, tmp_path):
    from test_readme import _block_starting, _lines, _python, _shell

    (tmp_path / "build").symlink_to(ROOT / "build")
    commands = _lines(_block_starting("iwm-cosim export --variant Pid"))
    assert [c.split()[1] for c in commands] == ["export", "export", "run"]
    proc = _shell(tmp_path, "\n".join(commands).replace("--stop-time 1", "--stop-time 0.05"))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(proc.stdout.splitlines()[-1])["status"] == "ok"
    code = _block_starting("from libcosimpy", "python")
    assert code.count("1.0") == 2 and code.count("ex.step(1000)") == 1
    code = (
        code.replace("1.0", "0.05").replace("ex.step(1000)", "ex.step(50)")
    ) + "\nprint('az', az_libcosim, az_ecos, az_fmpy)"
    proc = _python(tmp_path, code)
    assert proc.returncode == 0, proc.stderr[-2000:]
    az = [float(x) for x in proc.stdout.split("az ")[-1].split()]
    # each tool's reading of the same output after 50 steps: a value of the car's, not a default
    assert len(az) == 3 and np.isfinite(az).all() and all(0 < abs(a) < 20 for a in az), az
    # libcosim's is iwm-cosim's under the same (Jacobi) master, at the same instant
    from orchestrator import run

    mine = run(tmp_path / "pid_accel.ssp", stop_time=0.05, algorithm="jacobi", signals=["vehicle.az"])
    assert az[0] == pytest.approx(float(mine.recording["vehicle.az"].iloc[-1]), rel=1e-9, abs=1e-12)


# -- what the tools do with an FMU's values and failures: two Probe fixtures, src.y -> dst.u ----
PROBE_SIGNALS = ["src.y", "dst.u_step", "dst.last_t"]
OFFSET = 5.0  # src.y = OFFSET + t, so a first step that sees 0 instead of 5 is told apart


@pytest.fixture(scope="module")
def probes(tmp_path_factory):
    """Archives ``plain`` and ``failing`` (dst raises in the step ending after 3.5 ms); every
    value in sets named ``export`` (what Ecos needs) and an fmpy parameter set."""
    from fixtures import sspkit as kit

    from fmus.build import build_fmu
    from orchestrator.core.ssp.write import Binding, Comp, Conn, ssd_xml, ssv_xml

    tmp = tmp_path_factory.mktemp("probes")
    fmus = {"Probe": build_fmu(kit.SPECS["Probe"], tmp / "fmus")}

    def system(fail_at: float) -> bytes:
        src = Binding(name="export", parameters=[("offset", "Real", OFFSET, "1")])
        dst = Binding(name="export", parameters=[("fail_at", "Real", fail_at, "s")])
        comps = [
            Comp("src", "resources/Probe.fmu", [("y", "output", "Real", "m")], [src]),
            Comp(
                "dst",
                "resources/Probe.fmu",
                [
                    ("u", "input", "Real", "m"),
                    ("u_step", "output", "Real", "m"),
                    ("last_t", "output", "Real", "s"),
                ],
                [dst],
            ),
        ]
        return ssd_xml(
            "Probes", comps, [Conn("src", "y", "dst", "u")], stop_time=0.01, step_size=1e-3, units=kit.UNITS
        )

    fmpy_set = ssv_xml("fmpy", [("src.offset", "Real", OFFSET, "1")])
    out = {}
    for name, fail_at in (("plain", -1.0), ("failing", 0.0035)):
        folder = kit.make_ssp(
            tmp / name, fmus, {"SystemStructure": system(fail_at)}, {"resources/fmpy.ssv": fmpy_set}
        )
        out[name] = kit.zip_folder(folder, tmp / f"{name}.ssp")
    return out


def test_fmpy_starts_every_connection_at_zero_and_labels_a_row_with_its_steps_start(probes, tmp_path):
    kw = {"step": 1e-3, "parameters": "resources/fmpy.ssv", "signals": PROBE_SIGNALS}
    t, src_y, dst_u, dst_t = run_tool("fmpy", probes["plain"], 0.005, tmp_path, **kw).T
    assert t[0] == 0.0 and dst_t[0] == 0.0  # the row of the step from 0 ...
    assert src_y[0] == pytest.approx(OFFSET + 1e-3, rel=1e-12)  # ... holds the values at its end
    assert dst_u[0] == 0.0  # the first step saw 0, not src.y(0) = 5: every connector starts at 0
    assert dst_u[1] == pytest.approx(OFFSET + 1e-3, rel=1e-12)  # then the previous step's output
    # libcosim (and Ecos) hand the initial output over: the first step sees src.y(0) = 5
    first = run_tool("libcosim", probes["plain"], 0.002, tmp_path, signals=PROBE_SIGNALS)
    assert first[0, 1] == pytest.approx(OFFSET, rel=1e-12)
    ecos = run_tool("ecos", probes["plain"], 0.002, tmp_path, parameter_set="export", signals=PROBE_SIGNALS)
    assert ecos[0, 1] == pytest.approx(OFFSET, rel=1e-12)


def test_ecos_goes_on_after_an_fmu_fails_and_libcosim_stops(probes, tmp_path):
    """dst's doStep fails in the step from 3 ms: Ecos's step() returns as before and dst's outputs
    read NaN from then on (its API reports nothing; whether the FMU's own message reaches Ecos's
    asynchronous log is not asserted); libcosim's step() reports the failure."""
    kw = {"signals": PROBE_SIGNALS}
    proc = tool("ecos", probes["failing"], 0.006, tmp_path, parameter_set="export", **kw)
    assert proc.returncode == 0, proc.stderr[-2000:]
    got = proc.result
    assert np.isfinite(got[:3]).all() and np.isnan(got[3:, 1:]).all()  # dst: NaN after the failure
    assert np.allclose(got[3:, 0], OFFSET + 1e-3 * np.arange(4, 7))  # src goes on
    failed = tool("libcosim", probes["failing"], 0.006, tmp_path, **kw)
    assert failed.returncode == 3 and "step 4 failed" in failed.stderr, failed.stderr[-2000:]


def test_fmpy_sets_a_false_boolean_of_a_parameter_set_true(tmp_path):
    """README: "fmpy 0.3.32 sets every Boolean true" (so the export leaves false Booleans out):
    ``read_ssv`` keeps the literal, and ``set_value`` passes ``literal != 0.0``."""
    from types import SimpleNamespace

    from fmpy.ssp.simulation import set_value
    from fmpy.ssp.ssd import read_ssv

    ssv = tmp_path / "flags.ssv"
    ssv.write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
        'version="1.0" name="flags"><ssv:Parameters>'
        '<ssv:Parameter name="c.off"><ssv:Boolean value="false"/></ssv:Parameter>'
        '<ssv:Parameter name="c.on"><ssv:Boolean value="true"/></ssv:Parameter>'
        "</ssv:Parameters></ssv:ParameterSet>"
    )
    calls = []
    fmu = SimpleNamespace(setBoolean=lambda vr, values: calls.append((vr, values)))
    component = SimpleNamespace(
        fmu=fmu,
        variables={
            "off": SimpleNamespace(valueReference=1, type="Boolean"),
            "on": SimpleNamespace(valueReference=2, type="Boolean"),
        },
    )
    for p in read_ssv(str(ssv)).parameters:
        set_value(component, p.name.split(".", 1)[1], p.value)
    assert calls == [([1], [True]), ([2], [True])]
