"""Files the tool reads and writes: an input is read only if it is a regular file of bounded
size (a device, a FIFO or a runaway file is refused by name before a byte is read), and an output
appears only once it is whole (written to a temporary file beside it, then renamed).
"""

from __future__ import annotations

import os
import stat
import tempfile
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from orchestrator.core.errors import UserError

__all__ = [
    "out_dir",
    "MAX_TEXT_BYTES",
    "regular_file",
    "read_limited",
    "atomic_path",
    "write_atomic",
    "utf8_path",
    "check_tmpdir",
]

MAX_TEXT_BYTES = 16 * 2**20  # a spec, an SSD or an SSV: far above any real one

_KINDS = {
    stat.S_IFDIR: "a folder",
    stat.S_IFCHR: "a character device",
    stat.S_IFBLK: "a block device",
    stat.S_IFIFO: "a FIFO (named pipe)",
    stat.S_IFSOCK: "a socket",
}


def regular_file(path: str | Path, label: str, limit: int, *, error: type[UserError] = UserError) -> int:
    """The size of ``path`` in bytes, after checking (without opening it: a FIFO would block)
    that it is a regular file of at most ``limit`` bytes; else ``error`` naming ``label``."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise error(f"{label}: cannot read: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        kind = _KINDS.get(stat.S_IFMT(st.st_mode), "not a regular file")
        raise error(f"{label}: {kind}, not a regular file")
    if st.st_size > limit:
        raise error(f"{label}: {st.st_size} bytes, more than the {limit} allowed")
    return st.st_size


def read_limited(
    path: str | Path, label: str, limit: int = MAX_TEXT_BYTES, *, error: type[UserError] = UserError
) -> bytes:
    """The bytes of regular file ``path``, at most ``limit`` of them (:func:`regular_file`; a
    file that grows while it is read is refused too)."""
    regular_file(path, label, limit, error=error)
    try:
        with open(path, "rb") as f:
            data = f.read(limit + 1)
    except OSError as exc:
        raise error(f"{label}: cannot read: {exc.strerror or exc}") from None
    if len(data) > limit:
        raise error(f"{label}: more than the {limit} bytes allowed")
    return data


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` to write to; renamed to ``path`` when the block ends
    without an exception, removed otherwise. A reader, a full disk or a signal never leaves a
    truncated ``path``: it is the previous file or the whole new one."""
    path = Path(path)
    # the suffix kept last: writers that choose a format by it (matplotlib, pandas) still can
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp{path.suffix}")
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        try:
            tmp.unlink(missing_ok=True)
        except OSError:
            pass


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """``data`` (text as UTF-8) in ``path``, whole or not at all (:func:`atomic_path`). Raises
    ``OSError``."""
    path = Path(path)
    with atomic_path(path) as tmp:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            tmp.write_text(data, encoding="utf-8")
    return path


def utf8_path(path: str | Path, label: str) -> Path:
    """``path``, refused (a :class:`UserError` naming ``label``) unless it is valid UTF-8: a byte
    that is not (a lone surrogate in Python's str) passes every file system call, but fails
    wherever the path is encoded as UTF-8 (pyarrow's writers, a line printed on stdout), so only
    once the work is done."""
    try:
        str(path).encode("utf-8")
    except UnicodeEncodeError:
        raise UserError(
            f"{label} {os.fsencode(str(path))!r}: the path is not valid UTF-8, which the results "
            "cannot be written to; give another path"
        ) from None
    return Path(path)


def check_tmpdir() -> Path:
    """The temporary folder (:func:`tempfile.gettempdir`: ``$TMPDIR``, else ``/tmp``, ...), checked
    before any FMU is extracted to it: a writable folder whose path is valid UTF-8 (pythonfmu's
    FMUs and fmpy take it as UTF-8 text). Else a :class:`UserError` naming TMPDIR."""
    label = "TMPDIR" if os.environ.get("TMPDIR") else "the temporary folder"
    try:
        folder = tempfile.gettempdir()
    except OSError as exc:  # no candidate folder is writable
        raise UserError(
            f"{label}: no usable temporary folder ({exc}); set TMPDIR to a writable folder"
        ) from None
    try:
        folder.encode("utf-8")
    except UnicodeEncodeError:
        raise UserError(
            f"{label} {os.fsencode(folder)!r}: not valid UTF-8, which pythonfmu FMUs cannot be "
            "extracted to; set TMPDIR to another folder"
        ) from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UserError(f"{label} {folder}: not writable; set TMPDIR to a writable folder")
    return Path(folder)


def out_dir(path: str | Path) -> Path:
    """``path`` created and checked writable, before anything runs: an unusable folder is bad
    input, not a finished run's results thrown away."""
    out = utf8_path(path, "--out")  # else pyarrow and the JSON would fail once the run is done
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".iwm_write_check_"):
            pass
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write results there: {exc.strerror or exc}") from None
    return out
