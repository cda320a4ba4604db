"""An FMU's bundled package, imported from a stable per-user folder instead of its extraction.

An FMI host extracts an FMU into a new temporary folder at every load, so anything cached beside
the bundled sources -- Python's bytecode, numba's compiled kernels -- would be rebuilt at every
load. The bundle's ``__init__.py`` (written by :mod:`fmus.build`) therefore calls
:func:`relocate`, which copies the package once to ``<cache>/fmu/<package>`` and points the
package's ``__path__`` there; the package name carries the hash of the bundled content, so one
name is one content and the copy never goes stale. Compilation is then paid once per machine.

``<cache>`` is :func:`cache_root`: ``$IWM_COSIM_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/iwm-cosim`` or ``~/.cache/iwm-cosim`` (``%LOCALAPPDATA%\\iwm-cosim`` on
Windows). Several processes may install the same package at once (the paper study runs two
workers, sweeps many): each copies into its own temporary folder and renames it into place
atomically; a loser of the race uses the winner's copy. If the folder cannot be written, the
package runs from where the host extracted it, with one logged warning.
"""

from __future__ import annotations

import logging
import os
import shutil
import sys
import uuid
from pathlib import Path

__all__ = ["cache_root", "relocate"]

_LOG = logging.getLogger("iwm_cosim.bundle")
_MARKER = ".complete"


def cache_root() -> Path:
    """The per-user cache folder of iwm-cosim (see the module docstring)."""
    explicit = os.environ.get("IWM_COSIM_CACHE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    if sys.platform == "win32" and os.environ.get("LOCALAPPDATA"):
        return Path(os.environ["LOCALAPPDATA"]) / "iwm-cosim"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    root = Path(base) / "iwm-cosim"
    if not root.is_absolute():  # no home folder known: do not write beside the working directory
        raise OSError(f"no absolute cache folder ({root}); set IWM_COSIM_CACHE_DIR")
    return root


def _sources(folder: Path) -> dict[str, int]:
    return {
        p.relative_to(folder).as_posix(): p.stat().st_size
        for p in folder.rglob("*.py")
        if "__pycache__" not in p.parts
    }


def _installed(target: Path, expected: dict[str, int]) -> bool:
    if not (target / _MARKER).is_file():
        return False
    try:
        return all((target / rel).stat().st_size == size for rel, size in expected.items())
    except OSError:
        return False


def relocate(name: str, path: list[str]) -> list[str]:
    """The ``__path__`` package ``name`` (now at ``path``) should import its submodules from:
    its copy under :func:`cache_root` (made if missing or damaged), or ``path`` unchanged if that
    folder cannot be used."""
    source = Path(path[0])
    try:
        expected = _sources(source)  # (cache_root may raise OSError too: handled below)
        folder = cache_root() / "fmu"
        target = folder / name
        if not _installed(target, expected):
            folder.mkdir(parents=True, exist_ok=True)
            tmp = folder / f".{name}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
            shutil.copytree(source, tmp, ignore=shutil.ignore_patterns("__pycache__"))
            (tmp / _MARKER).write_text("")
            if target.exists() and not _installed(target, expected):  # damaged: out of the way
                target.rename(folder / f".{name}.damaged.{uuid.uuid4().hex[:8]}")
            try:
                tmp.rename(target)
            except OSError:  # another process installed it first
                shutil.rmtree(tmp, ignore_errors=True)
            if not _installed(target, expected):
                raise OSError(f"{target} is incomplete after installing it")
        return [str(target)]
    except OSError as exc:
        if not getattr(_LOG, "iwm_warned", False):
            _LOG.iwm_warned = True
            _LOG.warning(
                "iwm-cosim: cannot use the cache folder for %s (%s); running from %s, so compiled "
                "kernels are rebuilt at every load (set IWM_COSIM_CACHE_DIR to a writable folder)",
                name,
                exc,
                source,
            )
        return list(path)
