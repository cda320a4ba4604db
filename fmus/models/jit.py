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

The cache heals itself: every file numba writes for a kernel (``*.nbi`` index, ``*.nbc`` data)
is sealed with a sha256 of its name and content, checked on the bytes numba reads before anything
is unpickled. A file that fails the check -- damaged, truncated, empty, altered, written by plain
numba, or another file under its name -- is removed and its kernel compiled and cached again; the
first such file in a folder is reported by a warning (logger ``iwm_cosim.jit``, once per folder
and process) naming the folder, any further one at debug level. As a safety net, an entry that
passes the check but still cannot be loaded is dropped the same way (its kernel's index), and a
kernel whose cache cannot be written runs uncached: a bad cache never makes a call fail.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import logging
import os
import pickle
from pathlib import Path

import numpy as np

__all__ = ["COMPILED", "REASON", "elementwise", "kernel", "plain_copy", "pure_requested", "view"]

_LOG = logging.getLogger("iwm_cosim.jit")
_HERE = Path(__file__).resolve().parent
_STAMP = "iwm_kernels.stamp"
_SEAL = b"iwm-cosim sha256\n"  # a sealed cache file: this, the 32-byte digest, numba's bytes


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


def _seal(name: str, payload: bytes) -> bytes:
    return _SEAL + hashlib.sha256(name.encode() + b"\0" + payload).digest() + payload


def _unseal(name: str, raw: bytes) -> tuple[bytes | None, str]:
    """The payload of the sealed cache file ``name`` read as ``raw``, or None and why not."""
    head = len(_SEAL) + 32
    if not raw:
        return None, "empty"
    if not raw.startswith(_SEAL) or len(raw) < head:
        return None, "no iwm-cosim seal"
    payload = raw[head:]
    if hashlib.sha256(name.encode() + b"\0" + payload).digest() != raw[len(_SEAL) : head]:
        return None, "content differs from its sha256 seal"
    return payload, ""


def _discard(path: Path, reason: str) -> None:
    """Remove the damaged cache file ``path`` (if it can be) and report it: a warning naming the
    folder, once per folder and process (the logger is shared by every bundled copy), else debug."""
    with contextlib.suppress(OSError):
        path.unlink()
    reported = getattr(_LOG, "iwm_damaged", None)
    if reported is None:
        reported = _LOG.iwm_damaged = set()
    first = str(path.parent) not in reported
    reported.add(str(path.parent))
    _LOG.log(
        logging.WARNING if first else logging.DEBUG,
        "iwm-cosim: damaged compiled-kernel cache in %s: %s (%s) was removed; its kernel is compiled "
        "and cached again%s",
        path.parent,
        path.name,
        reason,
        " (further damaged files there are logged at debug level)" if first else "",
    )


def _healing_cache():
    """numba's per-kernel disk cache with sealed files (see the module docstring), or None if this
    numba's caching internals are not the ones it builds on (then kernels are compiled uncached)."""
    try:
        from numba.core.caching import FunctionCache, IndexDataCacheFile
    except ImportError:
        return None
    if not all(hasattr(IndexDataCacheFile, a) for a in ("_load_index", "_load_data", "_open_for_write")):
        return None

    class SealedFiles(IndexDataCacheFile):
        """numba's index and data files, each read through :func:`_unseal` and written sealed."""

        def _payload(self, path) -> bytes | None:
            path = Path(path)
            try:
                raw = path.read_bytes()
            except FileNotFoundError:
                return None
            payload, reason = _unseal(path.name, raw)
            if payload is None:
                _discard(path, reason)
            return payload

        def _load_index(self):  # numba's own, on the checked bytes
            payload = self._payload(self._index_path)
            if payload is None:
                return {}
            stream = io.BytesIO(payload)
            if pickle.load(stream) != self._version:
                return {}
            stamp, overloads = pickle.loads(stream.read())
            return overloads if stamp == self._source_stamp else {}

        def _load_data(self, name):
            payload = self._payload(self._data_path(name))
            if payload is None:  # numba's load takes an OSError for a miss: the kernel is compiled
                raise FileNotFoundError(self._data_path(name))
            return pickle.loads(payload)

        @contextlib.contextmanager
        def _open_for_write(self, filepath):  # numba writes into a buffer, stored sealed
            buffer = io.BytesIO()
            yield buffer
            with super()._open_for_write(filepath) as stream:  # numba's: a temporary file, renamed
                stream.write(_seal(Path(filepath).name, buffer.getvalue()))

    class HealingCache(FunctionCache):
        """numba's cache of one kernel, on sealed files; a failure to load is a miss, a failure
        to save leaves the kernel uncached."""

        def __init__(self, py_func):
            super().__init__(py_func)
            plain = self._cache_file
            self._cache_file = SealedFiles(plain._cache_path, self._impl.filename_base, plain._source_stamp)

        def load_overload(self, sig, target_context):
            try:
                return super().load_overload(sig, target_context)
            except Exception as exc:  # noqa: BLE001 - sealed as written, yet not loadable: compile it
                _discard(Path(self._cache_file._index_path), f"cannot be loaded: {type(exc).__name__}: {exc}")
                return None

        def save_overload(self, sig, data):
            try:
                super().save_overload(sig, data)
            except Exception as exc:  # noqa: BLE001 - e.g. the folder turned read-only
                self.disable()
                _warn_once(f"iwm-cosim: cannot cache a kernel in {self.cache_path} ({exc}); it runs uncached")

    return HealingCache


_numba, REASON = _load_numba()
COMPILED = _numba is not None
if COMPILED and not os.environ.get("NUMBA_CACHE_DIR"):
    _refresh_cache(_HERE)
_CACHE = _healing_cache() if COMPILED else None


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
        if _CACHE is None:
            raise RuntimeError(f"numba {_numba.__version__}'s cache is not the one iwm-cosim can check")
        dispatcher = _numba.njit(cache=True, error_model="python")(fn)
        dispatcher._cache = _CACHE(dispatcher.py_func)  # numba's enable_caching, with sealed files
        return dispatcher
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
