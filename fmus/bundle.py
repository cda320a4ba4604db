"""An FMU's bundled package, imported from a stable per-user folder instead of its extraction.

An FMI host extracts an FMU into a new temporary folder at every load, so anything cached beside
the bundled sources -- Python's bytecode, numba's compiled kernels -- would be rebuilt at every
load. The bundle's ``__init__.py`` (written by :mod:`fmus.build`) therefore calls
:func:`relocate`, which copies the package once to ``<cache>/fmu/<package>`` and points the
package's ``__path__`` there; the package name carries the hash of the bundled content, so one
name is one content and the copy never goes stale. Compilation is then paid once per machine.

At every load the copy is checked against the extraction (the trusted copy) by content: the same
set of ``.py`` files, each with the same sha256 (about a millisecond for the 350 kB of an FMU's
sources). A copy that differs -- damaged, edited, incomplete -- is moved aside to
``<cache>/fmu/.<package>.damaged.<id>`` and installed again, with a warning (logger
``iwm_cosim.bundle``) naming it. What is cached inside the copy is checked by its own cache:
Python's bytecode against each source's modification time and size, numba's kernels by their
sealed files (``models/jit.py``).

``<cache>`` is :func:`cache_root`: ``$IWM_COSIM_CACHE_DIR`` if set, else
``$XDG_CACHE_HOME/iwm-cosim`` or ``~/.cache/iwm-cosim`` (``%LOCALAPPDATA%\\iwm-cosim`` on
Windows). Several processes may install the same package at once (the paper study runs two
workers, sweeps many): each copies into its own temporary folder and renames it into place
atomically; a loser of the race uses the winner's copy. If the folder cannot be written, the
package runs from where the host extracted it, with one logged warning.
"""

from __future__ import annotations

import hashlib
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


def _raise(exc: OSError):
    raise exc


def _sources(folder: Path) -> dict[str, str]:
    """The sha256 of every Python source of the package at ``folder``, by relative path (os.walk,
    not walking into ``__pycache__``: this runs at every load)."""
    digests = {}
    for here, subfolders, files in os.walk(folder, onerror=_raise):
        subfolders[:] = [d for d in subfolders if d != "__pycache__"]
        prefix = Path(here).relative_to(folder).as_posix() + "/"
        for file in files:
            if file.endswith(".py"):
                with open(os.path.join(here, file), "rb") as stream:
                    digests[(prefix + file).removeprefix("./")] = hashlib.sha256(stream.read()).hexdigest()
    return digests


def _damage(target: Path, expected: dict[str, str]) -> str:
    """What is wrong with the copy at ``target`` (``""``: it is complete and as expected)."""
    if not (target / _MARKER).is_file():
        return "incomplete"
    try:
        found = _sources(target)
    except OSError as exc:
        return f"unreadable: {exc}"
    differ = sorted(rel for rel in expected.keys() | found.keys() if found.get(rel) != expected.get(rel))
    if not differ:
        return ""
    return f"not as in the FMU: {', '.join(differ[:3])}{', ...' if len(differ) > 3 else ''}"


def relocate(name: str, path: list[str]) -> list[str]:
    """The ``__path__`` package ``name`` (now at ``path``) should import its submodules from:
    its copy under :func:`cache_root` (made if missing, remade if it differs from ``path`` by
    content), or ``path`` unchanged if that folder cannot be used."""
    source = Path(path[0])
    try:
        expected = _sources(source)  # (cache_root may raise OSError too: handled below)
        folder = cache_root() / "fmu"
        target = folder / name
        if _damage(target, expected):
            folder.mkdir(parents=True, exist_ok=True)
            tmp = folder / f".{name}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
            shutil.copytree(source, tmp, ignore=shutil.ignore_patterns("__pycache__"))
            (tmp / _MARKER).write_text("")
            damage = _damage(target, expected) if target.exists() else ""  # (another process may
            if damage:  # have repaired it meanwhile) damaged: out of the way, and said
                aside = folder / f".{name}.damaged.{uuid.uuid4().hex[:8]}"
                try:
                    target.rename(aside)
                except FileNotFoundError:  # another process moved it aside first
                    pass
                else:
                    _LOG.warning(
                        "iwm-cosim: the cached copy %s of an FMU's package is damaged (%s); moved it "
                        "aside to %s and installed it again",
                        target,
                        damage,
                        aside.name,
                    )
            try:
                tmp.rename(target)
            except OSError:  # another process installed it first
                shutil.rmtree(tmp, ignore_errors=True)
            damage = _damage(target, expected)
            if damage:
                raise OSError(f"{target} after installing it: {damage}")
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
