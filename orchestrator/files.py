"""Files the tool reads and writes: an input is read only if it is a regular file of bounded
size (a device, a FIFO or a runaway file is refused by name before a byte is read), and an output
appears only once it is whole (written to a temporary file beside it, then renamed).
"""

from __future__ import annotations

import os
import stat
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from .errors import UserError

__all__ = ["MAX_TEXT_BYTES", "regular_file", "read_limited", "atomic_path"]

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
