"""A damaged cache heals itself, naming its folder, and never makes a call fail.

numba's compiled-kernel files (``*.nbi``/``*.nbc``) are sealed with a sha256 of their name and
content, checked before numba unpickles them (fmus/models/jit.py): each way of damaging one is
removed, rebuilt and reported by one warning naming the folder, and a later run loads the rebuilt
files without a warning. An FMU's cached package is checked against the extraction by content
(fmus/bundle.py): a same-size edit is moved aside and installed again, with a warning.

Kernel tests run a small kernel module, added to a copy of fmus/models, in fresh processes. The
end-to-end test builds the VehicleRoad FMU into its own folder (not build/).
"""

from __future__ import annotations

import json
import logging
import os
import pickle
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numba
import pytest
from conftest import ROOT

from fmus import bundle
from fmus.build import FMUS, _bundle_files, bundle_name
from fmus.models import jit

ENV = {k: v for k, v in os.environ.items() if k not in ("IWM_COSIM_PURE", "NUMBA_CACHE_DIR")}
WARNING = "damaged compiled-kernel cache in"

TOY = textwrap.dedent(
    """
    from .jit import kernel


    @kernel
    def inner(x):
        return 3.0 * x + 1.0


    @kernel
    def outer(x, n):
        s = 0.0
        for i in range(n):
            s += inner(x + i)
        return s


    @kernel
    def other(x):
        return x * x - 2.0
    """
)
RUN_TOY = textwrap.dedent(
    """
    import json, sys
    sys.path.insert(0, sys.argv[1])
    from kpkg import toy
    kernels = (toy.outer, toy.inner, toy.other)
    values = [toy.outer(0.5, 3), toy.inner(2.0), toy.other(1.5)]
    hits = {k.__name__: sum(k.stats.cache_hits.values()) for k in kernels}
    print("RESULT", json.dumps({"values": values, "hits": hits}), flush=True)
    """
)


def _toy_package(folder: Path) -> Path:
    """``folder/kpkg``: a copy of fmus/models (its jit.py, without caches) with the toy kernels."""
    shutil.copytree(ROOT / "fmus" / "models", folder / "kpkg", ignore=shutil.ignore_patterns("__pycache__"))
    (folder / "kpkg" / "toy.py").write_text(TOY)
    (folder / "run_toy.py").write_text(RUN_TOY)
    return folder


def _run_toy(folder: Path, env: dict | None = None) -> tuple[dict, str]:
    proc = subprocess.run(
        [sys.executable, str(folder / "run_toy.py"), str(folder)],
        cwd=folder, env=env or ENV, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    line = next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT "))
    return json.loads(line.removeprefix("RESULT ")), proc.stderr


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """The toy package with its kernels compiled and cached, and the first run's result."""
    folder = _toy_package(tmp_path_factory.mktemp("warm"))
    result, err = _run_toy(folder)
    assert WARNING not in err, err
    return folder, result


def _one(folder: Path, pattern: str) -> Path:
    (path,) = folder.glob(pattern)
    return path


def _flip(data: bytes) -> bytes:
    middle = len(data) // 2
    return data[:middle] + bytes([data[middle] ^ 0xFF]) + data[middle + 1 :]


def _unloadable(path: Path, data: bytes) -> bytes:
    """A file sealed as this cache writes it whose numba content cannot be loaded."""
    if path.suffix == ".nbi":  # numba's version, then bytes that are no index
        return jit._seal(path.name, pickle.dumps(numba.__version__) + b"\0no index")
    return jit._seal(path.name, pickle.dumps(("no", "compile", "result")))


# Each damage, given the file, its bytes and another kernel's file of the same kind: the new bytes.
DAMAGE = {
    "random bytes": lambda path, data, other: os.urandom(len(data)),
    "truncated": lambda path, data, other: data[: len(data) // 2],
    "zero-length": lambda path, data, other: b"",
    "one byte altered": lambda path, data, other: _flip(data),
    "another kernel's file": lambda path, data, other: other.read_bytes(),
    "unsealed (plain numba)": lambda path, data, other: jit._unseal(path.name, data)[0],
    "sealed but not loadable": lambda path, data, other: _unloadable(path, data),
}


@pytest.mark.parametrize("damage", list(DAMAGE))
def test_a_damaged_kernel_cache_file_is_rebuilt_with_a_warning_naming_the_folder(warm, tmp_path, damage):
    """One .nbc (inner's) and one .nbi (outer's) damaged: the next run gives the same numbers, warns
    once naming the folder and rebuilds them (the intact kernel still loads from the cache); the
    run after loads every kernel from the cache, without a warning."""
    source, first = warm
    folder = tmp_path / "case"
    shutil.copytree(source, folder)  # (copy2 keeps the times numba's own source stamp compares)
    cache = folder / "kpkg" / "__pycache__"
    damaged = [_one(cache, "toy.inner-*.1.nbc"), _one(cache, "toy.outer-*.nbi")]
    others = [_one(cache, "toy.other-*.1.nbc"), _one(cache, "toy.other-*.nbi")]
    for path, other in zip(damaged, others, strict=True):
        path.write_bytes(DAMAGE[damage](path, path.read_bytes(), other))

    second, err = _run_toy(folder)
    assert second["values"] == first["values"]
    assert err.count(WARNING) == 1 and f"{WARNING} {cache}:" in err, err
    assert second["hits"]["other"] == 1 and second["hits"]["outer"] == 0, second  # only damage rebuilt
    for path in damaged:
        assert jit._unseal(path.name, path.read_bytes())[0], f"{path.name} was not rebuilt"

    third, err = _run_toy(folder)
    assert WARNING not in err, err
    assert third["values"] == first["values"]
    assert third["hits"] == {"outer": 1, "inner": 1, "other": 1}, third  # the rebuilt files load


def test_a_damaged_file_under_numba_cache_dir_heals_too(tmp_path):
    folder = _toy_package(tmp_path / "pkg")
    env = dict(ENV, NUMBA_CACHE_DIR=str(tmp_path / "numba"))
    first, _ = _run_toy(folder, env)
    data = _one(tmp_path / "numba", "**/toy.inner-*.1.nbc")
    data.write_bytes(os.urandom(data.stat().st_size))
    second, err = _run_toy(folder, env)
    assert second["values"] == first["values"]
    assert f"{WARNING} {data.parent}:" in err, err
    third, err = _run_toy(folder, env)
    assert WARNING not in err and third["hits"]["inner"] == 1, (third, err)


def test_the_seal_binds_name_and_content():
    sealed = jit._seal("k-1.py311.1.nbc", b"payload")
    assert jit._unseal("k-1.py311.1.nbc", sealed) == (b"payload", "")
    assert jit._unseal("k-1.py311.2.nbc", sealed)[0] is None  # another file's name
    assert jit._unseal("k-1.py311.1.nbc", sealed[:-1] + b"P")[0] is None
    assert jit._unseal("k-1.py311.1.nbc", sealed[:20]) == (None, "no iwm-cosim seal")
    assert jit._unseal("k-1.py311.1.nbc", b"") == (None, "empty")


# -- the FMU's cached package (fmus/bundle.py) ---------------------------------------------------
@pytest.fixture
def vehicle_bundle(tmp_path, monkeypatch, caplog):
    """The VehicleRoad bundle's package as a host extracts it, and its installed copy."""
    monkeypatch.setenv("IWM_COSIM_CACHE_DIR", str(tmp_path / "cache"))
    caplog.set_level(logging.WARNING, logger="iwm_cosim.bundle")
    spec = FMUS["VehicleRoad"]
    source = tmp_path / "extracted" / bundle_name(spec)
    for rel, src in _bundle_files(spec).items():
        (source / rel).parent.mkdir(parents=True, exist_ok=True)
        (source / rel).write_bytes(src.encode() if isinstance(src, str) else src.read_bytes())
    target = Path(bundle.relocate(source.name, [str(source)])[0])
    assert target == tmp_path / "cache" / "fmu" / source.name
    assert not caplog.records  # a first installation is no damage
    return source, target


def _edited(text: bytes) -> bytes:
    at = text.index(b"0.5")  # a number, as an attacker or a bad disk would change it
    return text[:at] + b"0.6" + text[at + 3 :]


def _same_size_edit(target: Path) -> None:
    path = target / "models" / "vehicle.py"
    stat = path.stat()
    path.write_bytes(_edited(path.read_bytes()))
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns))  # same size, same time


def _shadowing_package(target: Path) -> None:  # a package models/vehicle/ is imported before vehicle.py
    (target / "models" / "vehicle").mkdir()
    (target / "models" / "vehicle" / "__init__.py").write_text("raise SystemExit('not the FMU')\n")


BUNDLE_DAMAGE = {
    "same-size edit of vehicle.py": _same_size_edit,
    "an added module": _shadowing_package,
    "a missing source": lambda target: (target / "models" / "tyre.py").unlink(),
    "no completion marker": lambda target: (target / ".complete").unlink(),
}


@pytest.mark.parametrize("damage", list(BUNDLE_DAMAGE))
def test_a_cached_package_differing_by_content_is_reinstalled_with_a_warning(vehicle_bundle, caplog, damage):
    source, target = vehicle_bundle
    BUNDLE_DAMAGE[damage](target)
    assert bundle.relocate(source.name, [str(source)]) == [str(target)]
    assert bundle._sources(target) == bundle._sources(source)
    assert (target / "models" / "vehicle.py").read_bytes() == (source / "models" / "vehicle.py").read_bytes()
    (warning,) = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert str(target) in warning.getMessage() and "damaged" in warning.getMessage()
    (aside,) = target.parent.glob(f".{source.name}.damaged.*")
    assert aside.name in warning.getMessage()
    if damage.startswith("same-size"):
        assert "(not as in the FMU: models/vehicle.py)" in warning.getMessage()
        kept = (aside / "models" / "vehicle.py").read_bytes()  # the damaged copy, kept for a look
        assert kept == _edited((source / "models" / "vehicle.py").read_bytes())


def test_an_intact_cached_package_is_used_as_it_is(vehicle_bundle, caplog):
    source, target = vehicle_bundle
    (target / "models" / "__pycache__").mkdir()
    (target / "models" / "__pycache__" / "vehicle.kept-1.py311.nbi").write_bytes(b"cached")
    assert bundle.relocate(source.name, [str(source)]) == [str(target)]
    assert (target / "models" / "__pycache__" / "vehicle.kept-1.py311.nbi").exists()
    assert not list(target.parent.glob(".*")) and not caplog.records


# -- end to end: the VehicleRoad FMU, loaded by fmpy -------------------------------------------------
RUN_FMU = textwrap.dedent(
    """
    import sys
    from fmpy import simulate_fmu
    names = ["vx", "ecc_fl", "zc", "pitch"]
    r = simulate_fmu(sys.argv[1], stop_time=0.003, step_size=1e-3, output=names)
    print("RESULT", repr([float(r[n][-1]) for n in names]), flush=True)
    """
)


@pytest.fixture(scope="module")
def vehicle_fmu(tmp_path_factory) -> Path:
    """VehicleRoad built from this tree into a folder of this module's own."""
    out = tmp_path_factory.mktemp("fmus")
    cmd = [sys.executable, "-m", "fmus.build", "VehicleRoad", "--out", str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return out / "VehicleRoad.fmu"


def _run_fmu(fmu: Path, folder: Path, cache: Path) -> tuple[str, str]:
    script = folder / "run_fmu.py"
    script.write_text(RUN_FMU)
    env = dict(ENV, IWM_COSIM_CACHE_DIR=str(cache))
    proc = subprocess.run(
        [sys.executable, str(script), str(fmu)],
        cwd=folder, env=env, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return next(ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")), proc.stderr


@pytest.mark.slow
def test_the_vehicle_fmu_heals_a_damaged_kernel_cache(vehicle_fmu, tmp_path):
    cache = tmp_path / "cache"
    first, err = _run_fmu(vehicle_fmu, tmp_path, cache)
    assert WARNING not in err, err
    (installed,) = [d for d in (cache / "fmu").iterdir() if not d.name.startswith(".")]
    kernels = installed / "models" / "__pycache__"
    damaged = _one(kernels, "vehicle_kernels._advance-*.1.nbc")  # the kernel the model calls at each step
    damaged.write_bytes(os.urandom(damaged.stat().st_size))
    second, err = _run_fmu(vehicle_fmu, tmp_path, cache)
    assert second == first
    assert f"{WARNING} {kernels}: {damaged.name}" in err, err
    assert jit._unseal(damaged.name, damaged.read_bytes())[0], "the damaged file was not rebuilt"
