"""Pack an SSP archive from a folder of SSP sources (root-level ``*.ssd`` variants and
``resources/**/*.ssv``) and a folder of built FMUs (``python -m orchestrator.core.pack --sources
ssp --fmus build/fmus --name IwmEv.ssp --out build/ssp``, as ``make ssp`` does).

The archive holds the variant SSDs at its root and the SSVs and FMUs under ``resources/``.
A variant whose FMUs are not in ``--fmus`` is left out (and said so on stderr). Members are
sorted and time-stamped 1980-01-01, so the same inputs give the same bytes. The packed archive
is then checked as the orchestrator reads it: every SSD/SSV against the SSP 1.0 schemas, and
every variant against its FMUs (connectors, connections, parameter names), so stale sources
fail here with the file and name.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from orchestrator.core.archive import write_zip
from orchestrator.core.errors import UserError
from orchestrator.core.files import read_limited

__all__ = ["pack", "main"]


def _sources(sources: Path) -> tuple[dict[str, Path], dict[str, Path]]:
    ssds = {p.stem: p for p in sorted(sources.glob("*.ssd"))}
    ssvs = {p.relative_to(sources).as_posix(): p for p in sorted(sources.glob("resources/**/*.ssv"))}
    return ssds, ssvs


def _fmu_sources(ssd: Path) -> list[str]:
    from orchestrator.core.ssp.read import NS, parse_xml

    root = parse_xml(read_limited(ssd, str(ssd)), str(ssd))
    return sorted({c.get("source") for c in root.iter(f"{{{NS['ssd']}}}Component")})


def pack(fmus: str | Path, out: str | Path, *, sources: str | Path, name: str = "System.ssp") -> Path:
    """Pack and check the archive ``out/name``; returns its path. Raises :class:`UserError`."""
    from orchestrator.core.archive import DEFAULT_LIMITS
    from orchestrator.core.execution import Execution
    from orchestrator.core.ssp.read import read_system, validate_ssp

    fmus, out, sources = Path(fmus), Path(out), Path(sources)
    ssds, ssvs = _sources(sources)
    if not ssds:
        raise UserError(f"{sources}: no .ssd sources (generate them: python -m orchestrator.study.sspgen)")
    members: dict[str, Path] = {}
    for variant, ssd in ssds.items():
        needed = _fmu_sources(ssd)
        missing = [s for s in needed if not (fmus / Path(s).name).exists()]
        if missing:
            print(
                f"pack: skipped {variant}: {', '.join(Path(m).name for m in missing)} not in {fmus}",
                file=sys.stderr,
            )
            continue
        members[f"{variant}.ssd"] = ssd
        for s in needed:
            members[s] = fmus / Path(s).name
    if not members:
        raise UserError(f"{fmus}: no variant has all its FMUs")
    members.update(ssvs)
    data = {k: read_limited(p, str(p), DEFAULT_LIMITS.max_member_bytes) for k, p in members.items()}
    target = out / name
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out, prefix=".packing-", suffix=".ssp")
        os.close(fd)
    except OSError as exc:
        raise UserError(f"--out {out}: cannot write {name}: {exc.strerror or exc}") from None
    try:
        try:
            write_zip(tmp, data)
        except OSError as exc:  # a full disk: the partial archive is removed below
            raise UserError(f"--out {out}: cannot write {name}: {exc.strerror or exc}") from None
        validate_ssp(tmp)
        for variant in sorted(v[:-4] for v in members if v.endswith(".ssd")):
            Execution(read_system(tmp, variant)).close()
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m orchestrator.core.pack", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--fmus", default="build/fmus", help="folder of the built FMUs (default build/fmus)")
    parser.add_argument("--out", default="build/ssp", help="output folder (default build/ssp)")
    parser.add_argument("--sources", required=True, help="folder of the SSP sources")
    parser.add_argument("--name", default="System.ssp", help="the archive's file name (default System.ssp)")
    args = parser.parse_args(argv)
    try:
        path = pack(args.fmus, args.out, sources=args.sources, name=args.name)
    except UserError as exc:
        print(f"pack: error: {str(exc).splitlines()[0]}", file=sys.stderr)
        return 2
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
