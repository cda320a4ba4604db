"""JSON out, one way for every report (stdout and files): standard JSON only.

Non-finite floats become ``null`` (Python's ``json`` would write the non-standard ``NaN`` and
``Infinity``), numpy scalars and arrays plain numbers and lists, tuples lists, keys strings,
anything else (paths, dataclasses' reprs) its ``str``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from orchestrator.core.errors import UserError

__all__ = ["save_json", "jsonable", "dumps", "write_json"]


def jsonable(x):
    """``x`` with only what standard JSON holds (module docstring)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if hasattr(x, "tolist") and not isinstance(x, str):  # numpy scalars and arrays
        return jsonable(x.tolist())
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if x is None or isinstance(x, bool | int | float | str):
        return x
    return str(x)


def dumps(obj, *, indent: int | None = None) -> str:
    """``obj`` as standard JSON text."""
    return json.dumps(jsonable(obj), indent=indent, allow_nan=False)


def write_json(path: str | Path, obj) -> None:
    """Write ``obj`` to ``path`` atomically (a temporary file in the same folder, then renamed), so
    a reader or an interrupted writer sees the old file or the new one, never half of one.
    Raises ``OSError``."""
    from orchestrator.core.files import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(dumps(obj, indent=1) + "\n")


def save_json(path: Path, obj) -> None:
    """``obj`` as standard JSON in ``path``, atomically (:func:`orchestrator.core.jsonio.write_json`)."""
    try:
        write_json(path, obj)
    except OSError as exc:
        raise UserError(f"--out {path.parent}: cannot write results: {exc}") from None
