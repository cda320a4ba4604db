"""Checked, read-only access to the members of a zip archive or a folder: an SSP (``.ssp`` or
unpacked), an FMU. Members are checked before anything reads them (no absolute or ``..`` paths,
drive letters, backslashes, symbolic links, encrypted or oversized members, too many members),
reads are bounded, and XML is parsed with entities, DTDs and network access off
(:func:`parse_xml`). Every error is an :class:`~orchestrator.core.errors.SspError` naming the
archive and the member."""

from __future__ import annotations

import lzma
import posixpath
import stat
import zipfile
import zlib
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlsplit

from lxml import etree

from orchestrator.core.errors import SspError
from orchestrator.core.files import MAX_TEXT_BYTES, read_limited, regular_file

__all__ = ["Archive", "Limits", "DEFAULT_LIMITS", "parse_xml", "write_zip"]

_EPOCH = (1980, 1, 1, 0, 0, 0)  # every member's time stamp: the same members give the same bytes


@dataclass(frozen=True)
class Limits:
    """What an archive may contain before it is rejected as hostile."""

    max_members: int = 4096
    max_member_bytes: int = 256 * 2**20  # one FMU
    max_total_bytes: int = 1024 * 2**20
    max_xml_bytes: int = MAX_TEXT_BYTES


DEFAULT_LIMITS = Limits()
# What reading a corrupt member raises: a bad CRC or header (BadZipFile), a corrupt deflate stream
# (zlib.error), a truncated one (EOFError), corrupt LZMA or bzip2 data (LZMAError, OSError).
_READ_ERRORS = (
    zipfile.BadZipFile,
    zlib.error,
    lzma.LZMAError,
    EOFError,
    OSError,
    RuntimeError,
    NotImplementedError,
    ValueError,
)

# Entities, DTDs and the network are off; documents with a DOCTYPE are refused outright.
_PARSER = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False, huge_tree=False)


def parse_xml(data: bytes, label: str) -> etree._Element:
    """Parse ``data`` (named ``label`` in errors) safely; reject DOCTYPE and ENTITY declarations."""
    if b"<!DOCTYPE" in data or b"<!ENTITY" in data:
        raise SspError(f"{label}: DOCTYPE and ENTITY declarations are not allowed")
    try:
        root = etree.fromstring(data, _PARSER)
    except etree.XMLSyntaxError as exc:
        raise SspError(f"{label}: not well-formed XML: {exc}") from None
    if root.getroottree().docinfo.doctype:
        raise SspError(f"{label}: DOCTYPE declarations are not allowed")
    return root


def _check_member_name(name: str, label: str) -> str:
    bad = (
        not name
        or name.startswith("/")
        or "\\" in name
        or "\x00" in name
        or ":" in name.split("/")[0]
        or any(part in ("", ".", "..") for part in name.rstrip("/").split("/"))
    )
    if bad:
        raise SspError(f"{label}: illegal member name {name!r} (absolute, drive, backslash or '..' path)")
    return name


class Archive:
    """Read-only, checked access to the files of a zip archive (an ``.ssp``, an ``.fmu``) or a folder.

    Args:
        path: the ``.ssp`` file or the unpacked folder.
        limits: size and count limits (:class:`Limits`).
        label: how the archive is named in messages (default: its path), e.g. the member name of
            an FMU in an SSP rather than the temporary copy it is read from.
    """

    def __init__(self, path: str | Path, *, limits: Limits = DEFAULT_LIMITS, label: str | None = None):
        self.path = Path(path)
        self.name = label or str(self.path)
        self.limits = limits
        self._zip: zipfile.ZipFile | None = None
        if not self.path.exists():
            raise SspError(f"{self.name}: no such SSP file or folder")
        if self.path.is_dir():
            self._root = self.path.resolve()
            self._members = self._scan_folder()
        else:
            # a device, a FIFO or a socket is refused before it is opened (a FIFO would block,
            # /dev/zero never end), and so is a file larger than everything it may hold
            regular_file(self.path, self.name, limits.max_total_bytes, error=SspError)
            try:
                self._zip = zipfile.ZipFile(self.path)
            except (zipfile.BadZipFile, OSError, ValueError, EOFError) as exc:
                kind = "an FMU" if self.name.lower().endswith(".fmu") else "an SSP archive"
                raise SspError(f"{self.name}: not {kind} ({exc})") from None
            self._members = self._scan_zip()

    # -- scanning ------------------------------------------------------------------------------
    def _scan_zip(self) -> dict[str, zipfile.ZipInfo]:
        infos = self._zip.infolist()
        if len(infos) > self.limits.max_members:
            raise SspError(f"{self.name}: {len(infos)} members, more than {self.limits.max_members}")
        members: dict[str, zipfile.ZipInfo] = {}
        total = 0
        for info in infos:
            name = _check_member_name(info.filename, self.name)
            if name.endswith("/"):
                continue
            if stat.S_ISLNK(info.external_attr >> 16):
                raise SspError(f"{self.name}: member {name!r} is a symbolic link")
            if info.flag_bits & 0x1:
                raise SspError(f"{self.name}: member {name!r} is encrypted")
            if name in members:
                raise SspError(f"{self.name}: member {name!r} appears twice")
            if info.file_size > self.limits.max_member_bytes:
                raise SspError(
                    f"{self.name}: member {name!r} is {info.file_size} bytes, "
                    f"more than {self.limits.max_member_bytes}"
                )
            total += info.file_size
            if total > self.limits.max_total_bytes:
                raise SspError(f"{self.name}: members total more than {self.limits.max_total_bytes} bytes")
            members[name] = info
        return members

    def _scan_folder(self) -> dict[str, Path]:
        members: dict[str, Path] = {}
        for p in sorted(self._root.rglob("*")):
            if len(members) >= self.limits.max_members:
                raise SspError(f"{self.name}: more than {self.limits.max_members} files")
            if p.is_symlink() and not p.exists():  # dangling: an editor's lock file, say
                continue
            if not p.is_dir():  # a FIFO or a device too: reading it is refused by name
                members[p.relative_to(self._root).as_posix()] = p
        return members

    # -- access --------------------------------------------------------------------------------
    def names(self) -> list[str]:
        """All member names (relative POSIX paths), sorted."""
        return sorted(self._members)

    def __contains__(self, name: str) -> bool:
        return name in self._members

    def label(self, name: str) -> str:
        """How member ``name`` is named in messages."""
        return f"{self.name}!{name}" if self._zip is not None else str(Path(self.name) / name)

    def _folder_file(self, name: str) -> Path:
        p = (self._root / name).resolve()
        if not p.is_relative_to(self._root):
            raise SspError(f"{self.label(name)}: resolves outside the SSP folder (symbolic link?)")
        return p

    def read(self, name: str, limit: int | None = None) -> bytes:
        """The bytes of member ``name`` (at most ``limit``, default ``limits.max_xml_bytes``)."""
        limit = self.limits.max_xml_bytes if limit is None else limit
        if name not in self._members:
            raise SspError(f"{self.label(name)}: not found")
        if self._zip is None:
            return read_limited(self._folder_file(name), self.label(name), limit, error=SspError)
        try:
            with self._zip.open(self._members[name]) as f:
                data = f.read(limit + 1)
        except _READ_ERRORS as exc:
            raise SspError(f"{self.label(name)}: cannot be read ({exc})") from None
        if len(data) > limit:
            raise SspError(f"{self.label(name)}: larger than {limit} bytes")
        return data

    def file(self, name: str, tmpdir: Path) -> Path:
        """A filesystem path holding member ``name``: the file itself in a folder, a checked
        copy under ``tmpdir`` for an archive."""
        if name not in self._members:
            raise SspError(f"{self.label(name)}: not found")
        if self._zip is None:
            path = self._folder_file(name)
            regular_file(path, self.label(name), self.limits.max_member_bytes, error=SspError)
            return path
        dest = Path(tmpdir) / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        limit = self.limits.max_member_bytes
        try:
            with self._zip.open(self._members[name]) as src, open(dest, "wb") as dst:
                copied = 0
                while chunk := src.read(1 << 20):
                    copied += len(chunk)
                    if copied > limit:
                        raise SspError(f"{self.label(name)}: larger than {limit} bytes")
                    dst.write(chunk)
        except _READ_ERRORS as exc:
            raise SspError(f"{self.label(name)}: cannot be read ({exc})") from None
        return dest

    def resolve(self, uri: str, label: str, what: str) -> str:
        """The member a relative URI in a root-level SSD points to (``what`` names it in errors)."""
        parts = urlsplit(uri)
        if parts.scheme or parts.netloc or parts.query or parts.fragment:
            raise SspError(f"{label}: {what} {uri!r}: only relative references into the SSP are supported")
        path = unquote(parts.path)
        norm = posixpath.normpath(path) if path else ""
        if not norm or norm.startswith(("/", "../")) or norm == ".." or "\\" in norm:
            raise SspError(f"{label}: {what} {uri!r} points outside the SSP")
        if norm not in self._members:
            raise SspError(f"{label}: {what} {uri!r} not found in {self.name}")
        return norm

    def sha256(self) -> str:
        """The content hash (hex) a result records of what it ran: of the zip file's bytes, or,
        for a folder, of the name, length and bytes of each file an SSP holds (the root's
        ``.ssd`` files and everything under ``resources/``) in name order, so that a copy of the
        folder hashes the same and results written beside them do not count. A zip of the
        folder hashes otherwise: the two are different artefacts."""
        import hashlib

        def stream(path: Path) -> None:
            with open(path, "rb") as f:
                for chunk in iter(lambda: f.read(1 << 20), b""):
                    h.update(chunk)

        h = hashlib.sha256()
        if self._zip is not None:
            stream(self.path)
            return h.hexdigest()
        for name in self.names():
            if not (("/" not in name and name.lower().endswith(".ssd")) or name.startswith("resources/")):
                continue
            path = self._folder_file(name)
            regular_file(path, self.label(name), self.limits.max_member_bytes, error=SspError)
            h.update(f"{name}\0{path.stat().st_size}\0".encode())
            stream(path)
        return h.hexdigest()

    def close(self) -> None:
        if self._zip is not None:
            self._zip.close()
            self._zip = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __repr__(self):
        return f"{type(self).__name__}({str(self.path)!r})"


def write_zip(path: str | Path, members: dict[str, bytes]) -> None:
    """Write ``members`` (archive name -> bytes) to the zip ``path``: sorted, deflated, dated
    1980-01-01, so the same members give the same bytes."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for arcname in sorted(members):
            info = zipfile.ZipInfo(arcname, date_time=_EPOCH)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = 0o644 << 16
            zf.writestr(info, members[arcname])
