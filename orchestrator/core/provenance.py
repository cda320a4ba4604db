"""How a result was made: the run's options as it ran them, the SSP's path and content hash, the
variant's own name, and the tool's and its libraries' versions. Every result carries it
(``metrics.json``, ``--json``, a sweep's and a comparison's reports), so that a number can be
traced to what produced it and run again (:func:`rerun_spec`)."""

from __future__ import annotations

import dataclasses
import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path

from orchestrator.core.errors import UserError
from orchestrator.core.jsonio import jsonable

__all__ = ["provenance", "portable", "tool_versions", "rerun_spec"]

TOOL = "iwm-cosim"
_PROJECT = Path(__file__).resolve().parents[2]


@functools.cache
def tool_versions() -> dict:
    """``{"tool", "version", "commit", "dirty", "python", "fmpy", "pythonfmu", "pythonfmu3"}`` of
    this process; ``commit`` is the git commit of the project folder when it is a git checkout (``dirty``: its
    tracked files differ from that commit), else ``None``."""
    out = {"tool": TOOL, "python": platform.python_version()}
    for key, dist in (
        ("version", TOOL),
        ("fmpy", "fmpy"),
        ("pythonfmu", "pythonfmu"),
        ("pythonfmu3", "pythonfmu3"),
    ):
        try:
            out[key] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[key] = None
    out["commit"] = out["dirty"] = None
    if (_PROJECT / ".git").exists():
        try:
            done = subprocess.run(
                ["git", "-C", str(_PROJECT), "rev-parse", "HEAD"],
                capture_output=True,
                text=True,
                timeout=10,
                check=False,
            )
            if done.returncode == 0:
                out["commit"] = done.stdout.strip() or None
                status = subprocess.run(
                    ["git", "-C", str(_PROJECT), "status", "--porcelain", "--untracked-files=no"],
                    capture_output=True,
                    text=True,
                    timeout=30,
                    check=False,
                )
                out["dirty"] = bool(status.stdout.strip()) if status.returncode == 0 else None
        except (OSError, subprocess.SubprocessError):  # no git: the version still says which release
            pass
    return out


#: RunSpec fields that say how a run was watched, not what it computes (pacing, streaming): a
#: record keeps them, a repeat (:func:`rerun_spec`) and an export (:func:`portable`) do not.
WATCH_FIELDS = ("realtime", "realtime_strict", "stream")


def provenance(spec, prep, *, step_size: float) -> dict:
    """The record of one run of ``spec`` as :func:`~orchestrator.core.simulation.prepared` set it
    up (``prep``), JSON-ready: ``spec`` (every field, with the SSP's absolute path and the stop
    time and macro step the run used, so :func:`rerun_spec` repeats it even where the spec left
    them to the SSP or the scenario), ``ssp_sha256`` (:meth:`~orchestrator.core.archive.Archive.sha256`),
    ``variant`` and ``variant_name`` (the file and the SSD's own name), what
    :meth:`RunSpec.describe` says of the system, ``exported_from`` (an exported SSD's own record,
    if any) and :func:`tool_versions`."""
    fields = {f.name: getattr(spec, f.name) for f in dataclasses.fields(spec)}
    fields["ssp"] = str(Path(spec.ssp if spec.ssp is not None else prep.archive.path).absolute())
    fields["variant"] = prep.variant
    fields["stop_time"] = prep.stop_time
    fields["step_size"] = step_size
    if fields.get("multiples") is not None:
        fields["multiples"] = dict(fields["multiples"])
    out = {
        "spec": fields,
        "ssp_sha256": prep.archive.sha256(),
        "variant": prep.variant,
        "variant_name": prep.system.name or prep.variant,
        **spec.describe(prep.execution),
    }
    if prep.system.provenance is not None:
        out["exported_from"] = prep.system.provenance
    out.update(tool_versions())
    return jsonable(out)


def portable(record: dict) -> dict:
    """What of a run's ``record`` an exported archive keeps: the same on every machine, in any
    folder and at any commit of one release (the SSP by name and hash, not by path; the tool's
    version, not the interpreter's or the commit), so that exporting the same case twice gives
    the same bytes and an archive that is shared shows no local path."""
    spec = {k: v for k, v in record["spec"].items() if k not in WATCH_FIELDS}
    spec["ssp"] = Path(spec["ssp"]).name
    keep = ("ssp_sha256", "variant", "variant_name", "controller", "components", "tool", "version")
    return {"spec": spec, **{k: record[k] for k in keep if k in record}}


def rerun_spec(record: dict, spec_class, *, check: bool = True):
    """The ``spec_class`` instance that repeats the run a result's ``provenance`` describes
    (``record`` is that provenance, or a summary holding it). Raises :class:`UserError` when it
    is neither, names a field ``spec_class`` does not have, or (``check``) when the SSP at the
    recorded path is no longer the one recorded (its hash differs). The repeat is neither paced
    nor streamed (:data:`WATCH_FIELDS`): the same numbers, without the wait."""
    record = record.get("provenance", record) if isinstance(record, dict) else None
    if not isinstance(record, dict) or not isinstance(record.get("spec"), dict):
        raise UserError("not a result's record: no provenance.spec object in it")
    fields = {k: v for k, v in record["spec"].items() if k not in WATCH_FIELDS}  # flat out, unheard
    known = {f.name for f in dataclasses.fields(spec_class)}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise UserError(f"the record has fields {spec_class.__name__} does not: {', '.join(unknown)}")
    for name in ("overrides", "signals"):
        if fields.get(name) is not None:
            fields[name] = tuple(fields[name])
    if check and record.get("ssp_sha256") and fields.get("ssp"):
        from orchestrator.core.ssp.read import open_ssp

        archive, _ = open_ssp(fields["ssp"])
        with archive:
            now = archive.sha256()
        if now != record["ssp_sha256"]:
            raise UserError(
                f"{fields['ssp']}: not the SSP the record was made with (sha256 {now[:12]}, recorded "
                f"{record['ssp_sha256'][:12]}); rerun_spec(..., check=False) runs it anyway"
            )
    return spec_class(**fields)
