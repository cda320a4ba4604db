"""One source, two speeds: the hot physics kernels, compiled by numba or run as plain Python.

A *kernel* is a plain function over floats, ints and numpy arrays, decorated with
:func:`kernel`. The decorator returns ``numba.njit(cache=True)`` of it (strict IEEE arithmetic:
no fastmath, no parallel reductions, so compiled and plain Python give the same numbers) or, on
the plain-Python path, the function itself. The same source runs both ways; there is no second
copy of any equation.

The plain-Python path is taken when

- the environment variable ``IWM_COSIM_PURE`` is set to anything but ``""``/``"0"`` (the
  reference and fallback; read once, when this module is imported), or
- numba (or llvmlite) cannot be imported: then one warning is logged (logger
  ``iwm_cosim.jit``; once per process, however many FMUs bundle this module) and the model runs
  as plain Python. :data:`REASON` says why; :data:`COMPILED` says which path is taken.

Compiled code is cached on disk by numba (``cache=True``), in ``__pycache__`` beside the source
(or under ``NUMBA_CACHE_DIR`` when set). numba checks only each kernel's own source file, but a
kernel inlines the kernels it calls from other files, so this module keeps a stamp of the whole
folder's sources in ``__pycache__/iwm_kernels.stamp`` and drops the folder's numba cache files
when any source changed. The FMUs import their bundled copy from a stable per-user folder keyed
by its content hash (``fmus/bundle.py``), so compilation is paid once per machine.
"""

from __future__ import annotations

import hashlib
import logging
import os
from pathlib import Path

import numpy as np

__all__ = ["COMPILED", "REASON", "elementwise", "kernel", "plain_copy", "pure_requested", "view"]

_LOG = logging.getLogger("iwm_cosim.jit")
_HERE = Path(__file__).resolve().parent
_STAMP = "iwm_kernels.stamp"


def pure_requested() -> bool:
    """True when ``IWM_COSIM_PURE`` asks for the plain-Python path."""
    return os.environ.get("IWM_COSIM_PURE", "").strip() not in ("", "0")


def _warn_once(message: str) -> None:
    # the logging module is shared by every FMU's bundled copy of this module: one warning per process
    if not getattr(_LOG, "iwm_warned", False):
        _LOG.iwm_warned = True
        _LOG.warning(message)


def _load_numba():
    if pure_requested():
        return None, "IWM_COSIM_PURE is set: plain Python by request"
    try:
        import numba
    except Exception as exc:  # noqa: BLE001 - any failure to load means: run as plain Python
        reason = f"numba cannot be imported ({type(exc).__name__}: {exc}); running as plain Python"
        _warn_once(f"iwm-cosim compiled physics unavailable: {reason}")
        return None, reason
    return numba, None


def _sources_digest(folder: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _refresh_cache(folder: Path) -> None:
    """Drop the folder's numba cache files if any source of the folder changed since they were
    written (the stamp is replaced atomically; a concurrent process doing the same is harmless)."""
    cache = folder / "__pycache__"
    stamp = cache / _STAMP
    digest = _sources_digest(folder)
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:
        cache.mkdir(exist_ok=True)
        for path in cache.iterdir():
            if path.suffix in (".nbi", ".nbc"):
                path.unlink(missing_ok=True)
        tmp = cache / f"{_STAMP}.{os.getpid()}.tmp"
        tmp.write_text(digest)
        os.replace(tmp, stamp)
    except OSError:  # read-only tree: numba then caches elsewhere or not at all
        pass


_numba, REASON = _load_numba()
COMPILED = _numba is not None
if COMPILED and not os.environ.get("NUMBA_CACHE_DIR"):
    _refresh_cache(_HERE)


def kernel(fn):
    """Compile ``fn`` with numba (cached on disk) or, on the plain-Python path, return it as is.

    Kernels take float64 scalars, ints and C-contiguous float64 arrays (always the same types at
    a call site: each new type signature is a new compilation), index arrays element by element
    (``a[i, j]``, 1-D slices only, so that a memoryview works as well, see :func:`view`) and
    report errors by return codes; their Python callers raise the exceptions with messages.
    """
    if not COMPILED:
        return fn
    try:
        return _numba.njit(cache=True, error_model="python")(fn)
    except Exception as exc:  # noqa: BLE001 - e.g. no writable cache location: compile uncached
        _warn_once(f"iwm-cosim: numba cannot cache {fn.__qualname__} ({exc}); compiling it per process")
        return _numba.njit(error_model="python")(fn)


def view(array: np.ndarray):
    """What a model passes to its kernels for ``array``: the array itself when compiled, a
    memoryview of it on the plain-Python path -- the same values, but element access gives Python
    floats, where numpy scalars would make plain Python several times slower."""
    return array if COMPILED else memoryview(array)


def elementwise(fn, n_out: int, *args):
    """Apply a scalar kernel to broadcast array arguments: ``n_out`` float arrays of the broadcast
    shape (one array when ``n_out`` is 1). For the models' public array functions, not hot paths."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in args))
    columns = [a.ravel().tolist() for a in arrays]
    rows = [fn(*values) for values in zip(*columns, strict=True)]
    shape = arrays[0].shape
    if n_out == 1:
        return np.array(rows, dtype=float).reshape(shape)
    return tuple(np.array([r[i] for r in rows], dtype=float).reshape(shape) for i in range(n_out))


def plain_copy(name: str = "iwm_plain_models"):
    """A second copy of this package, imported under ``name`` on the plain-Python path (as with
    ``IWM_COSIM_PURE=1``), for comparing the two paths side by side in one process (tests,
    benchmarks). Build model objects from each copy's own classes."""
    import importlib
    import importlib.util
    import sys

    if name in sys.modules:
        return sys.modules[name]
    previous = os.environ.get("IWM_COSIM_PURE")
    os.environ["IWM_COSIM_PURE"] = "1"
    try:
        spec = importlib.util.spec_from_file_location(
            name, _HERE / "__init__.py", submodule_search_locations=[str(_HERE)]
        )
        package = importlib.util.module_from_spec(spec)
        sys.modules[name] = package
        spec.loader.exec_module(package)
        for path in sorted(_HERE.glob("*.py")):
            if path.stem != "__init__":
                importlib.import_module(f"{name}.{path.stem}")
    finally:
        if previous is None:
            os.environ.pop("IWM_COSIM_PURE", None)
        else:
            os.environ["IWM_COSIM_PURE"] = previous
    return package
